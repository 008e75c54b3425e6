#include "diffusolve/experiment/svg_plot.hpp"

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/svg_chart.hpp"
#include "diffusolve/metrics.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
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

/// Where a panel draws: the projection of a view into a w x h rectangle at (x0, y0), fitted to
/// the scene and the solutions' paths.
struct Frame {
  const View& view;
  Box box;
  double scale = 1, ox = 0, oy = 0;
  std::pair<double, double> project(const P3& p) const { return {dot(view.a, p), dot(view.b, p)}; }
  double X(double u) const { return ox + (u - box.u0) * scale; }
  double Y(double v) const { return oy - (v - box.v0) * scale; }
};

/// A path's point of row r of a trajectory's states.
P3 path_point(const json& path, const json& row) {
  P3 p{0, 0, 0};
  for (std::size_t k = 0; k < path["columns"].size() && k < 3; ++k)
    p[k] = row[path["columns"][k].get<int>()].get<double>();
  return p;
}

Frame fit_frame(const View& view, const json& scene, const json& paths,
                const std::vector<const json*>& sols, double x0, double y0, double w, double h) {
  Frame f{view, Box{}};
  for (const auto& it : scene["items"]) {
    if (it["kind"] == "polyline") {
      for (const auto& p : it["points"]) {
        auto [u, v] = f.project(point3(p));
        f.box.add(u, v);
      }
    } else {
      auto [u, v] = f.project(point3(it["centre"]));
      f.box.add(u, v, it.value("radius", 0.0));
    }
  }
  for (const json* s : sols)
    for (const auto& row : (*s)["solution"]["states"])
      for (const auto& path : paths) {
        auto [u, v] = f.project(path_point(path, row));
        f.box.add(u, v);
      }
  Box& box = f.box;
  if (!std::isfinite(box.u0)) box = Box{0, 1, 0, 1};
  const double pad = 0.05 * std::max(box.u1 - box.u0, box.v1 - box.v0) + 1e-9;
  box.u0 -= pad, box.u1 += pad, box.v0 -= pad, box.v1 += pad;
  f.scale = std::min((w - 60) / (box.u1 - box.u0), (h - 50) / (box.v1 - box.v0));
  f.ox = x0 + 45;
  f.oy = y0 + h - 30;
  return f;
}

/// Frame, ticks, labels and the clip path everything inside is drawn with; returns its id.
int draw_axes(std::ostringstream& os, const Frame& f, const json& scene, double x0, double y0,
              double w) {
  static int clip_id = 0;
  const int cid = ++clip_id;
  const Box& box = f.box;
  os << "<clipPath id='clip" << cid << "'><rect x='" << f.X(box.u0) << "' y='" << f.Y(box.v1)
     << "' width='" << (box.u1 - box.u0) * f.scale << "' height='" << (box.v1 - box.v0) * f.scale
     << "'/></clipPath>\n";
  os << "<rect x='" << f.X(box.u0) << "' y='" << f.Y(box.v1) << "' width='"
     << (box.u1 - box.u0) * f.scale << "' height='" << (box.v1 - box.v0) * f.scale
     << "' fill='white' stroke='#999'/>\n";
  const auto nice_step = [](double span) {
    const double raw = span / 5, mag = std::pow(10, std::floor(std::log10(raw)));
    for (double m : {1.0, 2.0, 5.0, 10.0})
      if (m * mag >= raw) return m * mag;
    return 10 * mag;
  };
  const double su = nice_step(box.u1 - box.u0), sv = nice_step(box.v1 - box.v0);
  for (double u = std::ceil(box.u0 / su) * su; u <= box.u1; u += su)
    os << "<line x1='" << f.X(u) << "' y1='" << f.Y(box.v0) << "' x2='" << f.X(u) << "' y2='"
       << f.Y(box.v0) + 4 << "' stroke='#666'/><text x='" << f.X(u) << "' y='" << f.Y(box.v0) + 16
       << "' font-size='10' text-anchor='middle'>" << (std::abs(u) < 1e-9 * su ? 0.0 : u)
       << "</text>\n";
  for (double v = std::ceil(box.v0 / sv) * sv; v <= box.v1; v += sv)
    os << "<line x1='" << f.X(box.u0) - 4 << "' y1='" << f.Y(v) << "' x2='" << f.X(box.u0)
       << "' y2='" << f.Y(v) << "' stroke='#666'/><text x='" << f.X(box.u0) - 6 << "' y='"
       << f.Y(v) + 3 << "' font-size='10' text-anchor='end'>" << (std::abs(v) < 1e-9 * sv ? 0.0 : v)
       << "</text>\n";
  os << "<text x='" << x0 + w / 2 << "' y='" << y0 + 14 << "' font-size='12' text-anchor='middle'>"
     << svg_escape(f.view.name) << " [" << svg_escape(scene.value("axis_unit", "")) << "]</text>\n";
  return cid;
}

void draw_scene(std::ostringstream& os, const Frame& f, const json& scene) {
  for (const auto& it : scene["items"]) {
    const std::string kind = it["kind"], role = it.value("role", "");
    if (kind == "polyline") {
      os << "<polyline fill='none' stroke='" << stroke_for(role) << "' stroke-width='"
         << (role == "start" ? 0.7 : 1.5) << "' points='";
      for (const auto& p : it["points"]) {
        auto [u, v] = f.project(point3(p));
        os << f.X(u) << "," << f.Y(v) << " ";
      }
      os << "'><title>" << svg_escape(it.value("label", "")) << "</title></polyline>\n";
      continue;
    }
    auto [u, v] = f.project(point3(it["centre"]));
    const double r = it.value("radius", 0.0) * f.scale;
    if (kind == "point" || r < 2.5) {
      os << "<circle cx='" << f.X(u) << "' cy='" << f.Y(v) << "' r='3.5' fill='" << fill_for(role)
         << "'/><text x='" << f.X(u) + 5 << "' y='" << f.Y(v) - 5 << "' font-size='10'>"
         << svg_escape(it.value("label", "")) << "</text>\n";
    } else {
      const bool goal = role == "goal";
      os << "<circle cx='" << f.X(u) << "' cy='" << f.Y(v) << "' r='" << r << "' fill='"
         << fill_for(role) << "' fill-opacity='" << (goal ? 0.35 : (kind == "sphere" ? 0.45 : 0.6))
         << "' stroke='#555'><title>" << svg_escape(it.value("label", "")) << "</title></circle>\n";
    }
  }
}

/// "x,y " of the rows of one path of a trajectory in panel coordinates, for the rows where
/// `keep(r)` holds; a point within 0.4 px of the last one written is left out (a rollout has far
/// more rows than the panel has pixels), the last of a run never.
std::vector<std::string> screen_runs(const Frame& f, const json& path, const json& states,
                                     const std::function<bool(std::size_t)>& keep) {
  std::vector<std::string> runs;
  std::string run;
  double lx = 0, ly = 0;
  for (std::size_t r = 0; r < states.size(); ++r) {
    const bool on = keep(r);
    if (on) {
      auto [u, v] = f.project(path_point(path, states[r]));
      const double x = f.X(u), y = f.Y(v);
      const bool last = r + 1 == states.size() || !keep(r + 1);
      if (run.empty() || last || std::hypot(x - lx, y - ly) >= 0.4) {
        std::ostringstream pt;
        pt << x << "," << y << " ";
        run += pt.str();
        lx = x, ly = y;
      }
    }
    if ((!on || r + 1 == states.size()) && !run.empty()) {
      runs.push_back(std::move(run));
      run.clear();
    }
  }
  return runs;
}

/// One trajectory, a polyline per path; emphasised rows (e.g. thrust arcs) thicker on top.
void draw_trajectory(std::ostringstream& os, const Frame& f, const json& paths, const json& traj,
                     bool dashed, double opacity) {
  const auto& states = traj["states"];
  const json emph = traj.value("emphasis", json::array());
  int pi = 0;
  for (const auto& path : paths) {
    const std::string colour = kPathColours[pi++ % 8];
    std::string pts;
    for (const auto& run : screen_runs(f, path, states, [](std::size_t) { return true; }))
      pts += run;
    os << "<polyline fill='none' stroke='" << colour << "' stroke-width='" << (dashed ? 1 : 1.6)
       << "' stroke-opacity='" << opacity << "'" << (dashed ? " stroke-dasharray='4,3'" : "")
       << " points='" << pts << "'/>\n";
    if (dashed || emph.size() != states.size()) continue;
    const auto on = [&](std::size_t r) { return emph[r].get<double>() > 0.5; };
    for (const auto& seg : screen_runs(f, path, states, on))
      os << "<polyline fill='none' stroke='#e65100' stroke-width='3' stroke-opacity='0.8' "
            "points='"
         << seg << "'/>\n";
  }
}

/// One colour per path (agent), solid = verified solution, dashed = raw sample.
void draw_legend(std::ostringstream& os, const json& paths, double x0, double y0, double w) {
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

// One panel: a projection of the scene and paths into a w x h rectangle at (x0, y0).
void panel(std::ostringstream& os, const View& view, const json& header,
           const std::vector<const json*>& sols, const std::vector<const json*>& raws, double x0,
           double y0, double w, double h) {
  const json& scene = header["scenes"].at(0);
  const json& paths = header["paths"];
  const Frame f = fit_frame(view, scene, paths, sols, x0, y0, w, h);
  const int cid = draw_axes(os, f, scene, x0, y0, w);
  os << "<g clip-path='url(#clip" << cid << ")'>\n";
  draw_scene(os, f, scene);
  for (const json* r : raws) draw_trajectory(os, f, paths, (*r)["raw"], true, 0.4);
  for (const json* s : sols) draw_trajectory(os, f, paths, (*s)["solution"], false, 0.85);
  os << "</g>\n";
  draw_legend(os, paths, x0, y0, w);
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
  // One solution per optimum: "the same solution" is ds::SolutionMetric over the header's box
  // (files written before the box and x were saved are drawn without de-duplication).
  const bool dedupe = opt.dedupe && header.contains("lower") && header.contains("upper");
  const SolutionMetric same =
      dedupe ? solution_metric(vec_from_json(header, "lower", "trajectories header"),
                               vec_from_json(header, "upper", "trajectories header"))
             : SolutionMetric{};
  std::vector<const json*> kept;
  std::vector<Vec> kept_x;
  for (const json* s : sols) {
    Vec x = vec_from_json(*s, "x", "trajectories line");
    bool dup = false;
    if (dedupe && x.size() == same.inverse_range.size())
      for (const Vec& k : kept_x) dup = dup || (k.size() == x.size() && same(k, x));
    if (!dup) kept.push_back(s), kept_x.push_back(std::move(x));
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
     << ": condition " << opt.condition << ", " << kept.size() << (dedupe ? " distinct" : "")
     << " verified solution(s)"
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
