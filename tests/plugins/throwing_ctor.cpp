// Test-only: a task plugin whose constructor throws; the loader must report it, not crash.
#include <stdexcept>

#include "diffusolve/plugin.hpp"
#include "diffusolve/task.hpp"

namespace {
class Throwing : public ds::Task {
 public:
  Throwing() { throw std::runtime_error("missing data file 'tables.bin'"); }
  const ds::TaskSpec& spec() const override { return spec_; }
  ds::Vec sample_condition(ds::Rng&) const override { return {}; }
  double objective(const ds::Vec&, const ds::Vec&) const override { return 0; }
  double objective_gradient(const ds::Vec&, const ds::Vec&, ds::Vec&) const override { return 0; }
  void constraints(const ds::Vec&, const ds::Vec&, ds::Vec&, ds::Vec&) const override {}
  void constraint_jacobian(const ds::Vec&, const ds::Vec&, ds::Vec&, ds::Vec&,
                           ds::RowMat&) const override {}

 private:
  ds::TaskSpec spec_;
};
}  // namespace

DS_TASK_PLUGIN(Throwing, "throwing_ctor", "constructor throws")
