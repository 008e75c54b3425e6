// Generator plugin "dm": the conditional diffusion model (DiffuSolve); see
// learn/include/diffusolve/learn/diffusion_generator.hpp.
#include "diffusolve/learn/diffusion_generator.hpp"
#include "diffusolve/plugin.hpp"

namespace {
class Dm final : public ds::learn::DiffusionGenerator {
 public:
  Dm() : DiffusionGenerator(false) {}
};
}  // namespace

DS_GENERATOR_PLUGIN(Dm, "dm", "conditional diffusion model (DiffuSolve), LibTorch")
