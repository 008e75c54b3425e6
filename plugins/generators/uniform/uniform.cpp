// uniform — the baseline generator: initial guesses uniform in the task's box.
//
// generate(task, y, count, seed) returns a count x n matrix; entry (r, i) is
// Rng(seed).uniform(lower_i, upper_i), drawn row by row and, within a row, variable by variable,
// so the result depends only on the seed and the task's bounds (not on y, nor on the platform).
#include <cmath>
#include <string>

#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"

namespace {

class Uniform final : public ds::Generator {
 public:
  std::string name() const override { return "uniform"; }

  void prepare(const ds::Task& task) override { check_bounds(task); }

  ds::Mat generate(const ds::Task& task, const ds::Vec& /*y*/, int count,
                   std::uint64_t seed) override {
    if (count < 0)
      throw ds::InvalidInput("generator 'uniform': count must be >= 0, got " +
                             std::to_string(count));
    check_bounds(task);
    const ds::Vec& lo = task.lower_bounds();
    const ds::Vec& hi = task.upper_bounds();
    const int n = task.num_variables();
    ds::Mat out(count, n);
    ds::Rng rng(seed);
    for (int r = 0; r < count; ++r)
      for (int i = 0; i < n; ++i) out(r, i) = rng.uniform(lo[i], hi[i]);
    return out;
  }

  ds::StartHint hint() const override { return ds::StartHint::kUnknown; }

 private:
  static void check_bounds(const ds::Task& task) {
    const ds::Vec& lo = task.lower_bounds();
    const ds::Vec& hi = task.upper_bounds();
    const int n = task.num_variables();
    if (lo.size() != n || hi.size() != n)
      throw ds::InvalidInput("generator 'uniform': task '" + task.name() + "' has " +
                             std::to_string(lo.size()) + " lower and " + std::to_string(hi.size()) +
                             " upper bounds, expected " + std::to_string(n));
    const auto& names = task.spec().variable_names;
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(lo[i]) && std::isfinite(hi[i]) && lo[i] <= hi[i]) continue;
      const std::string label = i < static_cast<int>(names.size())
                                    ? names[i] + " (index " + std::to_string(i) + ")"
                                    : "index " + std::to_string(i);
      throw ds::InvalidInput("generator 'uniform': variable " + label + " of task '" + task.name() +
                             "' has bounds [" + std::to_string(lo[i]) + ", " +
                             std::to_string(hi[i]) +
                             "], expected finite bounds with lower <= upper");
    }
  }
};

}  // namespace

DS_GENERATOR_PLUGIN(Uniform, "uniform", "Initial guesses uniform in the task's box (baseline)")
