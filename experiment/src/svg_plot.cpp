#include "diffusolve/experiment/svg_plot.hpp"

#include "diffusolve/experiment/svg_chart.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace ds {
namespace {

using nlohmann::json;
using P3 = std::array<double, 3>;

struct View {
  std::string name;
  // Orthographic projection: u = a . p, v = b . p
  P3 a, b;
};

const char* kPathColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                              "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

struct Box {
  double u0 = std::numeric_limits<double>::infinity(), u1 = -u0, v0 = u0, v1 = -u0;
  void add(double u, double v, double r = 0) {
    u0 = std::min(u0, u - r);
    u1 = std::max(u1, u + r);
    v0 = std::min(v0, v - r);
    v1 = std::max(v1, v + r);
  }
};

P3 point3(const json& c) {
  P3 p{0, 0, 0};
  for (std::size_t i = 0; i < std::min<std::size_t>(3, c.size()); ++i) p[i] = c[i].get<double>();
  return p;
}

double dot(const P3& a, const P3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

std::string fill_for(const std::string& role) {
  if (role == "obstacle") return "#9e9e9e";
  if (role == "goal") return "#4caf50";
  if (role == "start") return "#000000";
  if (role == "body") return "#5d8aa8";
  if (role == "lagrange") return "#000000";
  return "none";
}

std::string stroke_for(const std::string& role) {
  if (role == "orbit") return "#2e7d32";
  if (role == "manifold") return "#66bb6a";
  if (role == "start") return "#b0b0b0";
  return "#333333";
}

// One panel: a projection of the scene and paths into a w x h rectangle at (x0, y0).
void panel(std::ostringstream& os, const View& view, const json& header,
           const std::vector<const json*>& sols, const std::vector<const json*>& raws, double x0,
           double y0, double w, double h) {
  const json& scene = header["scenes"].at(0);
  const auto proj = [&](const P3& p) {
    return std::pair<double, double>{dot(view.a, p), dot(view.b, p)};
  };
  Box box;
  for (const auto& it : scene["items"]) {
    const std::string kind = it["kind"];
    if (kind == "polyline") {
      for (const auto& p : it["points"]) {
        auto [u, v] = proj(point3(p));
        box.add(u, v);
      }
    } else {
      auto [u, v] = proj(point3(it["centre"]));
      box.add(u, v, it.value("radius", 0.0));
    }
  }
  const auto& paths = header["paths"];
  auto add_traj = [&](const json& traj) {
    for (const auto& row : traj["states"]) {
      for (const auto& path : paths) {
        P3 p{0, 0, 0};
        for (std::size_t k = 0; k < path["columns"].size() && k < 3; ++k)
          p[k] = row[path["columns"][k].get<int>()].get<double>();
        auto [u, v] = proj(p);
        box.add(u, v);
      }
    }
  };
  for (const json* s : sols) add_traj((*s)["solution"]);
  if (!std::isfinite(box.u0)) box = Box{0, 1, 0, 1};
  const double pad = 0.05 * std::max(box.u1 - box.u0, box.v1 - box.v0) + 1e-9;
  box.u0 -= pad, box.u1 += pad, box.v0 -= pad, box.v1 += pad;
  const double scale = std::min((w - 60) / (box.u1 - box.u0), (h - 50) / (box.v1 - box.v0));
  const double ox = x0 + 45, oy = y0 + h - 30;
  const auto X = [&](double u) { return ox + (u - box.u0) * scale; };
  const auto Y = [&](double v) { return oy - (v - box.v0) * scale; };

  // Frame, ticks and labels; everything drawn inside is clipped to the frame.
  static int clip_id = 0;
  const int cid = ++clip_id;
  os << "<clipPath id='clip" << cid << "'><rect x='" << X(box.u0) << "' y='" << Y(box.v1)
     << "' width='" << (box.u1 - box.u0) * scale << "' height='" << (box.v1 - box.v0) * scale
     << "'/></clipPath>\n";
  os << "<rect x='" << X(box.u0) << "' y='" << Y(box.v1) << "' width='" << (box.u1 - box.u0) * scale
     << "' height='" << (box.v1 - box.v0) * scale << "' fill='white' stroke='#999'/>\n";
  const auto nice_step = [](double span) {
    const double raw = span / 5, mag = std::pow(10, std::floor(std::log10(raw)));
    for (double m : {1.0, 2.0, 5.0, 10.0})
      if (m * mag >= raw) return m * mag;
    return 10 * mag;
  };
  const double su = nice_step(box.u1 - box.u0), sv = nice_step(box.v1 - box.v0);
  for (double u = std::ceil(box.u0 / su) * su; u <= box.u1; u += su)
    os << "<line x1='" << X(u) << "' y1='" << Y(box.v0) << "' x2='" << X(u) << "' y2='"
       << Y(box.v0) + 4 << "' stroke='#666'/><text x='" << X(u) << "' y='" << Y(box.v0) + 16
       << "' font-size='10' text-anchor='middle'>" << (std::abs(u) < 1e-9 * su ? 0.0 : u)
       << "</text>\n";
  for (double v = std::ceil(box.v0 / sv) * sv; v <= box.v1; v += sv)
    os << "<line x1='" << X(box.u0) - 4 << "' y1='" << Y(v) << "' x2='" << X(box.u0) << "' y2='"
       << Y(v) << "' stroke='#666'/><text x='" << X(box.u0) - 6 << "' y='" << Y(v) + 3
       << "' font-size='10' text-anchor='end'>" << (std::abs(v) < 1e-9 * sv ? 0.0 : v)
       << "</text>\n";
  os << "<text x='" << x0 + w / 2 << "' y='" << y0 + 14 << "' font-size='12' text-anchor='middle'>"
     << svg_escape(view.name) << " [" << svg_escape(scene.value("axis_unit", "")) << "]</text>\n";

  os << "<g clip-path='url(#clip" << cid << ")'>\n";
  // Scene items.
  for (const auto& it : scene["items"]) {
    const std::string kind = it["kind"], role = it.value("role", "");
    if (kind == "polyline") {
      os << "<polyline fill='none' stroke='" << stroke_for(role) << "' stroke-width='"
         << (role == "start" ? 0.7 : 1.5) << "' points='";
      for (const auto& p : it["points"]) {
        auto [u, v] = proj(point3(p));
        os << X(u) << "," << Y(v) << " ";
      }
      os << "'><title>" << svg_escape(it.value("label", "")) << "</title></polyline>\n";
      continue;
    }
    auto [u, v] = proj(point3(it["centre"]));
    const double r = it.value("radius", 0.0) * scale;
    if (kind == "point" || r < 2.5) {
      os << "<circle cx='" << X(u) << "' cy='" << Y(v) << "' r='3.5' fill='" << fill_for(role)
         << "'/><text x='" << X(u) + 5 << "' y='" << Y(v) - 5 << "' font-size='10'>"
         << svg_escape(it.value("label", "")) << "</text>\n";
    } else {
      const bool goal = role == "goal";
      os << "<circle cx='" << X(u) << "' cy='" << Y(v) << "' r='" << r << "' fill='"
         << fill_for(role) << "' fill-opacity='" << (goal ? 0.35 : (kind == "sphere" ? 0.45 : 0.6))
         << "' stroke='#555'><title>" << svg_escape(it.value("label", "")) << "</title></circle>\n";
    }
  }

  // Raw samples (dashed, light), then solutions.
  auto draw = [&](const json& traj, int colour_base, bool dashed, double opacity) {
    const auto& states = traj["states"];
    const json emph = traj.value("emphasis", json::array());
    int pi = 0;
    for (const auto& path : paths) {
      const std::string colour = kPathColours[(colour_base + pi++) % 8];
      // "u,v " of row r of this path in panel coordinates.
      const auto screen = [&](std::size_t r) {
        P3 p{0, 0, 0};
        for (std::size_t k = 0; k < path["columns"].size() && k < 3; ++k)
          p[k] = states[r][path["columns"][k].get<int>()].get<double>();
        auto [u, v] = proj(p);
        std::ostringstream pt;
        pt << X(u) << "," << Y(v) << " ";
        return pt.str();
      };
      std::string pts;
      for (std::size_t r = 0; r < states.size(); ++r) pts += screen(r);
      os << "<polyline fill='none' stroke='" << colour << "' stroke-width='" << (dashed ? 1 : 1.6)
         << "' stroke-opacity='" << opacity << "'" << (dashed ? " stroke-dasharray='4,3'" : "")
         << " points='" << pts << "'/>\n";
      // Emphasised rows (e.g. thrust arcs) drawn thicker on top.
      if (!dashed && emph.size() == states.size()) {
        std::string seg;
        for (std::size_t r = 0; r < states.size(); ++r) {
          const bool on = emph[r].get<double>() > 0.5;
          if (on) seg += screen(r);
          if ((!on || r + 1 == states.size()) && !seg.empty()) {
            os << "<polyline fill='none' stroke='#e65100' stroke-width='3' stroke-opacity='0.8' "
                  "points='"
               << seg << "'/>\n";
            seg.clear();
          }
        }
      }
    }
  };
  for (const json* r : raws) draw((*r)["raw"], 0, true, 0.4);
  for (const json* s : sols) draw((*s)["solution"], 0, false, 0.85);
  os << "</g>\n";
  // Legend: one colour per path (agent), solid = verified solution, dashed = raw sample.
  double ly = y0 + 30;
  int pi = 0;
  for (const auto& path : paths) {
    os << "<line x1='" << x0 + w - 130 << "' y1='" << ly << "' x2='" << x0 + w - 105 << "' y2='"
       << ly << "' stroke='" << kPathColours[pi++ % 8] << "' stroke-width='2'/><text x='"
       << x0 + w - 100 << "' y='" << ly + 4 << "' font-size='11'>"
       << svg_escape(path.value("label", "")) << "</text>\n";
    ly += 15;
  }
}

}  // namespace

std::string render_svg(const json& header, const std::vector<json>& solves,
                       const PlotOptions& opt) {
  if (!header.contains("scenes") || !header.contains("paths"))
    throw std::runtime_error("trajectories file has no header with scenes and paths");
  if (header["paths"].empty())
    throw std::runtime_error("task '" + header.value("task", std::string("?")) +
                             "' gives no trajectory paths to draw");
  json hdr = header;
  const auto& scenes = header["scenes"];
  if (opt.condition < 0 || opt.condition >= static_cast<int>(scenes.size()))
    throw std::runtime_error("condition " + std::to_string(opt.condition) +
                             " not in the file (it has " + std::to_string(scenes.size()) + ")");
  hdr["scenes"] = json::array({scenes[opt.condition]});
  // Successful solutions of the condition, best objective first, then their raw samples.
  std::vector<const json*> sols, raws;
  for (const auto& s : solves)
    if (s.value("condition", -1) == opt.condition && s.value("success", false)) sols.push_back(&s);
  std::sort(sols.begin(), sols.end(), [](const json* a, const json* b) {
    return (*a).value("objective", 0.0) < (*b).value("objective", 0.0);
  });
  std::vector<const json*> kept;
  for (const json* s : sols) {
    bool dup = false;
    for (const json* k : kept)
      dup = dup || (opt.dedupe &&
                    std::abs((*k).value("objective", 0.0) - (*s).value("objective", 0.0)) < 1e-6);
    if (!dup) kept.push_back(s);
    if (static_cast<int>(kept.size()) >= opt.max_paths) break;
  }
  if (opt.raw && opt.all_raw) {
    for (const auto& s : solves)
      if (s.value("condition", -1) == opt.condition && s.contains("raw")) raws.push_back(&s);
  } else if (opt.raw) {
    for (const json* s : kept)
      if (s->contains("raw")) raws.push_back(s);
  }

  const int dims = scenes[opt.condition].value("dims", 2);
  std::vector<View> views;
  if (dims == 2) {
    views.push_back({"x-y", {1, 0, 0}, {0, 1, 0}});
  } else {
    views.push_back({"x-y (top)", {1, 0, 0}, {0, 1, 0}});
    views.push_back({"x-z (side)", {1, 0, 0}, {0, 0, 1}});
    const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
    views.push_back({"isometric", {c, -c, 0}, {-s * 0.7, -s * 0.7, 0.8}});
  }
  const double pw = dims == 2 ? 640 : 480, ph = dims == 2 ? 640 : 480;
  const double W = pw * views.size(), H = ph + 60;
  std::ostringstream os;
  os.precision(5);
  os << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
     << "' viewBox='0 0 " << W << " " << H
     << "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='#fafafa'/>\n";
  os << "<text x='10' y='18' font-size='14'>" << svg_escape(header.value("task", std::string()))
     << ": condition " << opt.condition << ", " << kept.size() << " distinct verified solution(s)"
     << (opt.raw ? (opt.all_raw
                        ? " (solid) and " + std::to_string(raws.size()) + " raw samples (dashed)"
                        : std::string(" (solid) and their raw samples (dashed)"))
                 : std::string())
     << "</text>\n";
  if (!opt.title.empty())
    os << "<text x='10' y='" << H - 8 << "' font-size='10' fill='#555'>" << svg_escape(opt.title)
       << "</text>\n";
  for (std::size_t i = 0; i < views.size(); ++i)
    panel(os, views[i], hdr, kept, raws, pw * i, 24, pw, ph);
  os << "</svg>\n";
  return os.str();
}

}  // namespace ds
