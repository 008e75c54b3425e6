// Test-only task plugin "toy": minimise (x0 - y0)^2 + (x1 - 1)^2 s.t. x0 + x1 <= 3 (inactive at the
// optimum), box [0,2]^2. Option `fault` makes it misbehave on purpose for the pipeline tests: when
// x0 >= 1 the evaluation throws ("throw"), returns NaN ("nan"), segfaults ("segv") or hangs
// ("hang").
#include <csignal>
#include <limits>
#include <stdexcept>
#include <thread>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace {

ds::TaskSpec toy_spec() {
  ds::TaskSpec s;
  s.name = "toy";
  s.description = "2-D quadratic with one linear inequality (tests)";
  s.num_variables = 2;
  s.num_conditions = 1;
  s.num_inequalities = 1;
  s.lower = ds::Vec::Zero(2);
  s.upper = ds::Vec::Constant(2, 2.0);
  s.condition_lower = ds::Vec::Constant(1, -1.0);
  s.condition_upper = ds::Vec::Constant(1, 2.0);
  s.protocol_conditions = 3;
  return s;
}

class Toy final : public ds::AutoDiffTask<Toy> {
 public:
  Toy() : AutoDiffTask(toy_spec()) {
    options_ = ds::OptionSet({{"fault",
                               ds::OptionType::kString,
                               "none",
                               "misbehave when x0 >= 1",
                               {"none", "throw", "nan", "segv", "hang"}}});
  }
  template <typename T, typename P>
  T objective(const T* x, const P* y) const {
    return (x[0] - y[0]) * (x[0] - y[0]) + (x[1] - 1.0) * (x[1] - 1.0);
  }
  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    (void)y;
    (void)h;
    fault(ds::value_of(x[0]));
    g[0] = x[0] + x[1] - 3.0;
  }
  ds::Vec sample_condition(ds::Rng& rng) const override {
    return ds::Vec::Constant(1, rng.uniform(-1.0, 2.0));
  }

 private:
  void fault(double x0) const {
    if (x0 < 1.0) return;
    const std::string f = options_.get_string("fault");
    if (f == "throw") throw std::runtime_error("toy: evaluation failed on purpose");
    if (f == "segv") std::raise(SIGSEGV);
    if (f == "hang")
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
  }
};

}  // namespace

DS_TASK_PLUGIN(Toy, "toy", "2-D quadratic test task")
