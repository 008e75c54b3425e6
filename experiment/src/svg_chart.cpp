#include "diffusolve/experiment/svg_chart.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

namespace ds {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  double map(double v, double p0, double p1) const {
    const double t = log ? (std::log10(v) - lo) / (hi - lo) : (v - lo) / (hi - lo);
    return p0 + (p1 - p0) * t;
  }
  bool ok(double v) const { return std::isfinite(v) && (!log || v > 0); }
  /// Tick values (in data units) and their labels.
  std::vector<double> ticks() const {
    std::vector<double> out;
    if (log) {
      const int k0 = static_cast<int>(std::floor(lo)), k1 = static_cast<int>(std::ceil(hi));
      const bool fine = k1 - k0 <= 2;
      for (int k = k0; k <= k1; ++k)
        for (double m : fine ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
          const double v = m * std::pow(10.0, k);
          if (std::log10(v) >= lo - 1e-9 && std::log10(v) <= hi + 1e-9) out.push_back(v);
        }
      return out;
    }
    const double span = hi - lo, raw = span / 5, mag = std::pow(10, std::floor(std::log10(raw)));
    double step = mag;
    for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
      if (m * mag >= raw) {
        step = m * mag;
        break;
      }
    for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step)
      out.push_back(std::abs(v) < 1e-12 * span ? 0.0 : v);
    return out;
  }
};

Axis make_axis(std::vector<double> values, bool log, bool from_zero) {
  Axis a;
  a.log = log;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : values)
    if (a.ok(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = log ? 1 : 0, hi = log ? 10 : 1;
  if (log) {
    lo = std::log10(lo), hi = std::log10(hi);
    if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  } else {
    if (from_zero) lo = std::min(lo, 0.0);
    if (hi - lo < 1e-12) hi = lo + 1;
    hi += 0.05 * (hi - lo);
  }
  a.lo = lo, a.hi = hi;
  return a;
}

}  // namespace

std::string svg_escape(const std::string& text) {
  std::string o;
  for (char c : text) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '\'')
      o += "&#39;";
    else
      o += c;
  }
  return o;
}

std::string chart_colour(int i) {
  static const char* palette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                  "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};
  return palette[static_cast<unsigned>(i) % 8];
}

std::string line_chart(const std::vector<ChartSeries>& series, const ChartOptions& o) {
  const double W = o.width, H = o.height, L = 72, R = 200, T = 36, B = o.note.empty() ? 48 : 62;
  std::vector<double> xs, ys;
  for (const auto& s : series) {
    xs.insert(xs.end(), s.x.begin(), s.x.end());
    ys.insert(ys.end(), s.y.begin(), s.y.end());
  }
  const Axis ax = make_axis(xs, o.logx, false), ay = make_axis(ys, o.logy, o.y_from_zero);
  const double x0 = L, x1 = W - R, y0 = H - B, y1 = T;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
    << "' viewBox='0 0 " << W << " " << H << "' font-family='sans-serif' font-size='12'>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n"
    << "<text x='" << L << "' y='22' font-size='14'>" << svg_escape(o.title) << "</text>\n";
  for (double v : ax.ticks()) {
    const double px = ax.map(v, x0, x1);
    s << "<line x1='" << px << "' x2='" << px << "' y1='" << y1 << "' y2='" << y0
      << "' stroke='#eee'/><text x='" << px << "' y='" << y0 + 16 << "' text-anchor='middle'>"
      << num(v) << "</text>\n";
  }
  for (double v : ay.ticks()) {
    const double py = ay.map(v, y0, y1);
    s << "<line x1='" << x0 << "' x2='" << x1 << "' y1='" << py << "' y2='" << py
      << "' stroke='#eee'/><text x='" << x0 - 6 << "' y='" << py + 4 << "' text-anchor='end'>"
      << num(v) << "</text>\n";
  }
  s << "<rect x='" << x0 << "' y='" << y1 << "' width='" << x1 - x0 << "' height='" << y0 - y1
    << "' fill='none' stroke='#888'/>\n"
    << "<text x='" << (x0 + x1) / 2 << "' y='" << y0 + 34 << "' text-anchor='middle'>"
    << svg_escape(o.xlabel) << (o.logx ? " (log scale)" : "") << "</text>\n"
    << "<text transform='translate(16," << (y0 + y1) / 2 << ") rotate(-90)' text-anchor='middle'>"
    << svg_escape(o.ylabel) << (o.logy ? " (log scale)" : "") << "</text>\n";
  s << "<clipPath id='plot'><rect x='" << x0 << "' y='" << y1 << "' width='" << x1 - x0
    << "' height='" << y0 - y1 << "'/></clipPath>\n<g clip-path='url(#plot)'>\n";
  int legend = 0;
  std::ostringstream leg;
  for (std::size_t i = 0; i < series.size(); ++i) {
    const ChartSeries& c = series[i];
    const std::string col = c.colour.empty() ? chart_colour(static_cast<int>(i)) : c.colour;
    std::string pts;
    const auto add = [&](double x, double y) {
      if (!ax.ok(x) || !ay.ok(y)) return;
      pts += num(ax.map(x, x0, x1)) + "," + num(ay.map(y, y0, y1)) + " ";
    };
    if (c.step) {
      for (std::size_t k = 0; k < c.y.size() && k + 1 < c.x.size(); ++k) {
        add(c.x[k], c.y[k]);
        add(c.x[k + 1], c.y[k]);
      }
    } else {
      for (std::size_t k = 0; k < c.x.size() && k < c.y.size(); ++k) add(c.x[k], c.y[k]);
    }
    if (!pts.empty())
      s << "<polyline fill='none' stroke='" << col << "' stroke-width='1.8'"
        << (c.dashed ? " stroke-dasharray='6,4'" : "") << " points='" << pts << "'/>\n";
    const double ly = y1 + 14 + 16 * legend++;
    leg << "<line x1='" << x1 + 10 << "' x2='" << x1 + 34 << "' y1='" << ly - 4 << "' y2='"
        << ly - 4 << "' stroke='" << col << "' stroke-width='2.5'"
        << (c.dashed ? " stroke-dasharray='6,4'" : "") << "/><text x='" << x1 + 40 << "' y='" << ly
        << "'>" << svg_escape(c.label) << "</text>\n";
  }
  s << "</g>\n" << leg.str();
  if (!o.note.empty())
    s << "<text x='8' y='" << H - 8 << "' font-size='10' fill='#555'>" << svg_escape(o.note)
      << "</text>\n";
  s << "</svg>\n";
  return s.str();
}

std::string loss_chart(const std::string& csv_path, const std::string& title) {
  std::ifstream in(csv_path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) names.push_back(c);
  }
  std::vector<std::vector<double>> cols(names.size());
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    for (std::size_t i = 0; i < names.size() && std::getline(ss, c, ','); ++i)
      cols[i].push_back(std::strtod(c.c_str(), nullptr));
  }
  std::vector<ChartSeries> series;
  for (std::size_t c = 2; c < names.size() && !cols[0].empty(); ++c)
    if (names[c].ends_with("_loss"))  // the loss terms and the validation loss
      series.push_back({names[c], cols[0], cols[c]});
  ChartOptions o;
  o.title = title;
  o.xlabel = "epoch";
  o.ylabel = "loss";
  o.logy = true;
  return line_chart(series, o);
}

}  // namespace ds
