// Test-only task plugin "toy": minimise (x0 - y0)^2 + (x1 - 1)^2 s.t. x0 + x1 <= 3 (inactive at the
// optimum), box [0,2]^2. Option `fault` makes it misbehave on purpose: its evaluation throws
// ("throw"), returns NaN ("nan") or Inf ("inf"), segfaults ("segv") or hangs ("hang") when x0 >= 1
// (`fault_on` x) or, for every evaluation of a condition, when y0 >= 1 (`fault_on` condition).
//
// The same object builds the faulty plugins of the reliability tests
// (tests/plugins/CMakeLists.txt): libfaulty_throw.so, libfaulty_nan.so, ... are tasks
// "faulty_throw", ... with that fault on by default on the conditions y0 >= 1, and otherwise
// exactly "toy": on the conditions y0 < 1 their results must equal toy's, solve by solve. Each
// plugin links this file's object (compiled once) with its own toy_variant.cpp, which names it.
#include <csignal>
#include <limits>
#include <stdexcept>
#include <thread>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace toy {
// This plugin's name and default fault (toy_variant.cpp).
extern const char* const kName;
extern const char* const kFault;
extern const char* const kFaultOn;
}  // namespace toy

namespace {

ds::TaskSpec toy_spec() {
  ds::TaskSpec s;
  s.name = toy::kName;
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
                               toy::kFault,
                               "misbehave (see fault_on)",
                               {"none", "throw", "nan", "inf", "segv", "hang"}},
                              {"fault_on",
                               ds::OptionType::kString,
                               toy::kFaultOn,
                               "x: when x0 >= 1; condition: on the conditions y0 >= 1",
                               {"x", "condition"}}});
  }
  template <typename T, typename P>
  T objective(const T* x, const P* y) const {
    const T j = (x[0] - y[0]) * (x[0] - y[0]) + (x[1] - 1.0) * (x[1] - 1.0);
    return j + poison(ds::value_of(x[0]), ds::value_of(y[0]));
  }
  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    (void)h;
    g[0] = x[0] + x[1] - 3.0 + poison(ds::value_of(x[0]), ds::value_of(y[0]));
  }

 private:
  // 0, or NaN / Inf for the faults that return values; the other faults never return.
  double poison(double x0, double y0) const {
    const bool on = options_.get_string("fault_on") == "condition" ? y0 >= 1.0 : x0 >= 1.0;
    if (!on) return 0.0;
    const std::string f = options_.get_string("fault");
    if (f == "throw")
      throw std::runtime_error(std::string(toy::kName) + ": evaluation failed on purpose");
    if (f == "nan") return std::numeric_limits<double>::quiet_NaN();
    if (f == "inf") return std::numeric_limits<double>::infinity();
    if (f == "segv") std::raise(SIGSEGV);
    if (f == "hang")
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
    return 0.0;
  }
};

}  // namespace

DS_TASK_PLUGIN(Toy, toy::kName, "2-D quadratic test task")
