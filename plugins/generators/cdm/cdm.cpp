// Generator plugin "cdm": the constrained diffusion model (DiffuSolve+): dm plus the violation
// loss through the task's own constraint templates on tensors.
#include "diffusolve/learn/diffusion_generator.hpp"
#include "diffusolve/plugin.hpp"

namespace {
class Cdm final : public ds::learn::DiffusionGenerator {
 public:
  Cdm() : DiffusionGenerator(true) {}
};
}  // namespace

DS_GENERATOR_PLUGIN(Cdm, "cdm", "constrained diffusion model (DiffuSolve+), LibTorch")
