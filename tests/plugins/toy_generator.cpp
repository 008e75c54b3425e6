// Test-only generator plugin "toy_near": every guess is the centre of the task's box, with the
// near-optimal start hint (the collection tests check that a mixture solves each guess with its
// own component's hint).
#include "diffusolve/generator.hpp"
#include "diffusolve/plugin.hpp"

namespace {
class ToyNear final : public ds::Generator {
 public:
  std::string name() const override { return "toy_near"; }
  ds::Mat generate(const ds::Task& task, const ds::Vec&, int count, std::uint64_t) override {
    const ds::Vec centre = 0.5 * (task.lower_bounds() + task.upper_bounds());
    return centre.transpose().replicate(count, 1);
  }
  ds::StartHint hint() const override { return ds::StartHint::kNearOptimal; }
};
}  // namespace

DS_GENERATOR_PLUGIN(ToyNear, "toy_near", "test only: the box centre, claimed near-optimal")
