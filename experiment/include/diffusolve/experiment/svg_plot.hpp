// SVG figures of trajectories and task scenes (dsrun plot). No dependencies beyond the STL.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace ds {

struct PlotOptions {
  int condition = 0;     ///< which condition's solves to draw
  int max_paths = 8;     ///< at most this many solutions (distinct, best first)
  bool raw = true;       ///< also draw the raw samples (dashed)
  bool all_raw = false;  ///< draw the raw sample of every solve of the condition, not only of the
                         ///< drawn solutions (failed ones too)
  /// Draw one of the solutions that are the same (ds::SolutionMetric over the header's "lower" /
  /// "upper", on the lines' "x"); false, or a file without them: every solution given.
  bool dedupe = true;
  std::string title;  ///< extra title text (provenance)
};

/// Renders the header (scene, state names, paths) and solve lines of a trajectories file into
/// an SVG document. Throws std::runtime_error naming what is missing.
std::string render_svg(const nlohmann::json& header, const std::vector<nlohmann::json>& solves,
                       const PlotOptions& options);

}  // namespace ds
