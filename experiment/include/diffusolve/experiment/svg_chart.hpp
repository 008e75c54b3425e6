// Line charts and step histograms as standalone SVG documents (bench report figures, training
// loss curves). No dependencies beyond the STL.
//
// Example:
//   ds::ChartSeries s{"uniform", {0.1, 0.2, 0.4}, {3, 5, 2}};
//   ds::ChartOptions o;
//   o.title = "time to solution";  o.xlabel = "s";  o.logx = true;
//   std::string svg = ds::line_chart({s}, o);
#pragma once

#include <string>
#include <vector>

namespace ds {

struct ChartSeries {
  std::string label;
  std::vector<double> x;  ///< step series: the bin edges (y.size() + 1 of them)
  std::vector<double> y;
  bool step = false;  ///< draw y[i] as a flat step over [x[i], x[i+1]] (histograms)
  bool dashed = false;
  std::string colour;  ///< empty: the palette's colour for the series' position
};

struct ChartOptions {
  std::string title, xlabel, ylabel;
  std::string note;  ///< small print under the chart (provenance)
  bool logx = false, logy = false;
  double width = 800, height = 440;
  bool y_from_zero = true;  ///< linear y axes start at 0
};

/// Text escaped for SVG element content and single-quoted attributes (< > & ').
std::string svg_escape(const std::string& text);

/// The palette colour of the i-th series (also used for legends elsewhere).
std::string chart_colour(int i);

/// Renders the series; points that are not finite (or <= 0 on a log axis) are left out.
std::string line_chart(const std::vector<ChartSeries>& series, const ChartOptions& options);

/// The loss curves of a training run's MODEL.loss.csv (`dsrun train`: columns epoch, ..., and
/// every column named *_loss) as a log-scale line chart over epochs. An unreadable or empty file
/// gives a chart without series.
std::string loss_chart(const std::string& csv_path, const std::string& title);

}  // namespace ds
