// An experiment through the library, not the command line: uniform guesses on a task, solved by
// its protocol solver, verified; records.jsonl and summary.json in OUT (the same files, keys and
// provenance as `dsrun run --out OUT`), then the distinct optima of the first condition.
//   experiment_library TASK [SAMPLES] [OUT]      e.g. experiment_library two_car 40 run
#include <cstdio>
#include <cstdlib>
#include <string>

#include "diffusolve/experiment/records.hpp"
#include "diffusolve/experiment/run.hpp"

int main(int argc, char** argv) try {
  ds::PluginChoice choice;
  choice.task = argc > 1 ? argv[1] : "two_car";  // a plugin name or path
  ds::RunSettings settings;
  settings.samples = argc > 2 ? std::atoi(argv[2]) : 40;
  settings.out_dir = argc > 3 ? argv[3] : "experiment-out";
  const ds::Plugins plugins = ds::load_plugins(choice);
  const ds::RunOutcome out = ds::run(plugins, settings);
  const ds::ExperimentSummary& s = out.result.summary;
  std::printf("%s: %d of %d verified, median time to solution %.3g s, best J %.6g\n",
              plugins.task->name().c_str(), s.successes, s.samples, s.time_s.median,
              s.best_objective);
  // Read the records back through the one record reader, as any later analysis would.
  const ds::Mat sols = [&] {
    ds::Mat m(0, plugins.task->num_variables());
    for (const ds::ExperimentRecord& r : ds::read_records(out.records_path))
      if (r.success && r.condition == 0)
        m.conservativeResize(m.rows() + 1, Eigen::NoChange), m.row(m.rows() - 1) = r.job.result.x;
    return m;
  }();
  const auto same = ds::solution_metric(plugins.task->lower_bounds(), plugins.task->upper_bounds());
  std::printf("condition 0: %d distinct optima; files in %s\n",
              static_cast<int>(ds::distinct_rows(sols, same).rows()), settings.out_dir.c_str());
  return s.successes > 0 ? 0 : 1;
} catch (const std::exception& e) {
  std::fprintf(stderr, "experiment_library: %s\n", e.what());
  return 2;
}
