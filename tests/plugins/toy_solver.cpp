// Test-only solver plugin "toy": projected gradient descent with a quadratic penalty, enough
// to drive the pipeline tests without Ipopt. Evaluates the task's constraints (so task faults
// surface during the solve). Reports kConverged when the step becomes tiny.
#include <algorithm>

#include "diffusolve/plugin.hpp"
#include "diffusolve/solver.hpp"

namespace {
class ToySolver final : public ds::Solver {
 public:
  ToySolver() {
    options_ =
        ds::OptionSet({{"max_iter", ds::OptionType::kInt, "2000", "iteration limit", {}, 1, 1e9},
                       {"report_hint",
                        ds::OptionType::kInt,
                        "0",
                        "1: report the start hint as the iteration count (tests)",
                        {},
                        0,
                        1}});
  }
#ifdef TOY_SOLVER_GARBAGE
  std::string name() const override {
    return "garbage";
  }
#else
  std::string name() const override {
    return "toy";
  }
#endif
  ds::SolveResult solve(const ds::Task& task, const ds::Vec& y, const ds::Vec& x0,
                        const ds::SolveContext& ctx) const override {
    ds::SolveResult r;
    ds::Vec x = x0.cwiseMax(task.lower_bounds()).cwiseMin(task.upper_bounds());
    const long long max_iter = options_.get_int("max_iter");
    ds::Vec grad, g, h;
    ds::RowMat jac;
    r.status = ds::SolveStatus::kIterationLimit;
    for (r.iterations = 0; r.iterations < max_iter; ++r.iterations) {
      task.objective_gradient(x, y, grad);
      task.constraint_jacobian(x, y, g, h, jac);
      for (int i = 0; i < g.size(); ++i)
        if (g[i] > 0) grad += 20.0 * g[i] * jac.row(i).transpose();
      const ds::Vec next =
          (x - 0.02 * grad).cwiseMax(task.lower_bounds()).cwiseMin(task.upper_bounds());
      const double step = (next - x).norm();
      x = next;
      if (step < 1e-12) {
        r.status = ds::SolveStatus::kConverged;
        break;
      }
    }
    r.x = x;
    r.objective = task.objective(x, y);
    if (options_.get_int("report_hint") == 1) r.iterations = static_cast<int>(ctx.hint);
#ifdef TOY_SOLVER_GARBAGE
    if (y[0] >= 1.5) {
      r.status = ds::SolveStatus::kConverged;
      r.x.resize(0);
    } else if (y[0] >= 1.0) {
      r.status = static_cast<ds::SolveStatus>(42);
    }
#endif
    return r;
  }
};
}  // namespace

#ifdef TOY_SOLVER_GARBAGE
DS_SOLVER_PLUGIN(ToySolver, "garbage", "test solver returning garbage on y0 >= 1")
#else
DS_SOLVER_PLUGIN(ToySolver, "toy", "projected-gradient test solver")
#endif
