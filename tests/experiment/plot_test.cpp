// The trajectory plot's choice of solutions (diffusolve/experiment/svg_plot.hpp): one drawing
// per optimum, "the same solution" being ds::SolutionMetric, as everywhere else.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "diffusolve/experiment/svg_plot.hpp"

namespace {

using nlohmann::json;

json header(bool with_box) {
  json h = {
      {"type", "header"},
      {"task", "toy"},
      {"state_names", {"px", "py"}},
      {"paths", json::array({{{"label", "p"}, {"columns", {0, 1}}}})},
      {"scenes",
       json::array({{{"dims", 2}, {"title", "t"}, {"axis_unit", "m"}, {"items", json::array()}}})},
      {"conditions", 1}};
  if (with_box) h["lower"] = {0.0, 0.0}, h["upper"] = {10.0, 10.0};
  return h;
}

json solve(int index, double objective, double x0, double x1) {
  return {{"type", "solve"},
          {"index", index},
          {"condition", 0},
          {"success", true},
          {"objective", objective},
          {"x", {x0, x1}},
          {"solution", {{"times", {0.0, 1.0}}, {"states", {{0.0, 0.0}, {x0, x1}}}}}};
}

// The count in the title line: "condition 0, N distinct verified solution(s)".
std::string title_count(const std::string& svg) {
  const auto at = svg.find("condition 0, ");
  EXPECT_NE(at, std::string::npos) << svg.substr(0, 400);
  if (at == std::string::npos) return "";
  return svg.substr(at + 13, svg.find(" verified", at) - at - 13);
}

TEST(Plot, DrawsOneSolutionPerOptimumByTheSolutionMetric) {
  ds::PlotOptions opt;
  opt.raw = false;
  // 0 and 1: the same point (within 1e-4 of the range) with objectives 1e-3 apart;
  // 2 and 3: other points with exactly 0's objective (two optima of the same cost).
  const std::vector<json> solves = {solve(0, 1.0, 2.0, 3.0), solve(1, 1.001, 2.0 + 5e-4, 3.0),
                                    solve(2, 1.0, 7.0, 3.0), solve(3, 1.0, 9.0, 9.0)};
  EXPECT_EQ(title_count(ds::render_svg(header(true), solves, opt)), "3 distinct");
  opt.dedupe = false;
  EXPECT_EQ(title_count(ds::render_svg(header(true), solves, opt)), "4");
  // A file without the box (written before it was saved): every solution.
  opt.dedupe = true;
  EXPECT_EQ(title_count(ds::render_svg(header(false), solves, opt)), "4");
  opt.max_paths = 1;
  EXPECT_EQ(title_count(ds::render_svg(header(true), solves, opt)), "1 distinct");
}

}  // namespace
