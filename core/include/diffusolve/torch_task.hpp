// diffusolve/torch_task.hpp — a task's own constraint templates on LibTorch tensors (batched,
// reverse-mode autograd): the violation V(x, y) of the constrained diffusion model's loss.
//
// Include this only in LibTorch translation units (it pulls in <torch/torch.h>). Task authors
// never include it: `diffusolve_add_plugin(... KIND task TORCH)` compiles the task's source a
// second time with DS_TORCH_COMPANION defined, and DS_TASK_PLUGIN then emits this companion's
// entry point instead of the plugin's. The companion `lib<name>.torch.so` lives beside the
// plugin; generators that need V (cdm) load it with ds::load_torch_task (learn library).
//
// The instantiation is T = P = torch::Tensor, each x[i], y[j] a column of shape (B): one call
// evaluates the task's templates for the whole batch, and autograd differentiates through them.
// A task whose `constraints` branches on values (cr3bp's adaptive integrator) provides
//
//   template <typename T, typename P> void batched_constraints(const T*, const P*, T*, T*) const;
//
// (cr3bp: the fixed-step RK4 rollout), which the companion then uses instead.
//
// Cost: the column instantiation runs every operation of the templates on a (B) tensor, so a
// batch costs (number of scalar operations) tensor operations, ~10 us each on a CPU: fine for
// n ~ 100, not for n ~ 5,000 (cartpole_collocation: bench/results/sparse/torch.txt). A task with
// thousands of variables provides instead
//
//   template <class Tensor> void tensor_constraints(const Tensor& x, const Tensor& y, Tensor& g,
//                                                   Tensor& h) const;
//
// on the whole (B, n) and (B, k) tensors (g: (B, inequalities), h: (B, equalities)), written with
// tensor methods only (x.slice, x.select, copy_, ...: the template must compile, uninstantiated,
// without LibTorch), which the companion then uses: a collocation task's nodes become one strided
// view per state component, and a batch costs a few dozen tensor operations at any N
// (examples/cartpole_collocation).
//
// Example (what the cdm generator does):
//   std::unique_ptr<ds::TorchTask> t = ...;             // from the companion's entry point
//   torch::Tensor x = ..., y = ...;                     // (B, n), (B, k), requires_grad on x
//   torch::Tensor v = t->violation(x, y);               // (B)
//   v.mean().backward();                                // dV/dx through the task's own code
#pragma once

#include <torch/torch.h>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/plugin.hpp"

namespace ds {

/// A constant with the batch shape (and dtype, device) of `like`.
template <>
struct ScalarOps<at::Tensor> {
  static at::Tensor constant(double value, const at::Tensor& like) {
    return at::full_like(like, value);
  }
};

/// Batched tensors have no single value: code that needs one (step-size control) cannot run on
/// them; such tasks provide batched_constraints (see above).
inline double value_of(const at::Tensor&) {
  throw std::logic_error(
      "ds::value_of on a batched tensor: this task's constraints branch on values; give it a "
      "branch-free batched_constraints template for LibTorch");
}

/// The companion's interface: the task (for its options and dimensions) plus batched
/// constraints on tensors.
class TorchTask {
 public:
  virtual ~TorchTask() = default;
  /// The task itself (set the same options as the plugin the data came from).
  virtual Task& task() = 0;
  /// x: (B, n), y: (B, k), same dtype and device. g: (B, inequalities), h: (B, equalities).
  virtual void constraints(const torch::Tensor& x, const torch::Tensor& y, torch::Tensor& g,
                           torch::Tensor& h) const = 0;
  /// V = sum relu(g) + sum |h| per row, shape (B).
  torch::Tensor violation(const torch::Tensor& x, const torch::Tensor& y) const {
    torch::Tensor g, h;
    constraints(x, y, g, h);
    torch::Tensor v = torch::zeros({x.size(0)}, x.options());
    if (g.numel() > 0) v = v + torch::relu(g).sum(1);
    if (h.numel() > 0) v = v + h.abs().sum(1);
    return v;
  }
};

namespace detail {

template <class C>
class TorchTaskAdapter final : public TorchTask {
 public:
  Task& task() override { return task_; }
  void constraints(const torch::Tensor& x, const torch::Tensor& y, torch::Tensor& g,
                   torch::Tensor& h) const override {
    const int n = task_.num_variables(), k = task_.num_conditions();
    if (x.dim() != 2 || x.size(1) != n || y.dim() != 2 || y.size(1) != k || y.size(0) != x.size(0))
      throw std::invalid_argument("TorchTask " + task_.name() + ": expected x (B, " +
                                  std::to_string(n) + ") and y (B, " + std::to_string(k) + ")");
    if constexpr (requires(const C& c, const at::Tensor& a, at::Tensor& b) {
                    c.tensor_constraints(a, a, b, b);
                  }) {
      task_.tensor_constraints(x, y, g, h);  // whole-batch tensors, no unbinding
      return;
    }
    std::vector<at::Tensor> xs = x.unbind(1), ys = y.unbind(1);
    std::vector<at::Tensor> gs(static_cast<std::size_t>(task_.num_inequalities()));
    std::vector<at::Tensor> hs(static_cast<std::size_t>(task_.num_equalities()));
    if constexpr (requires(const C& c, const at::Tensor* a, at::Tensor* b) {
                    c.template batched_constraints<at::Tensor, at::Tensor>(a, a, b, b);
                  })
      task_.template batched_constraints<at::Tensor, at::Tensor>(xs.data(), ys.data(), gs.data(),
                                                                 hs.data());
    else
      task_.template constraints<at::Tensor, at::Tensor>(xs.data(), ys.data(), gs.data(),
                                                         hs.data());
    const auto b = x.size(0);
    g = gs.empty() ? torch::zeros({b, 0}, x.options()) : torch::stack(gs, 1);
    h = hs.empty() ? torch::zeros({b, 0}, x.options()) : torch::stack(hs, 1);
  }

 private:
  C task_;
};

}  // namespace detail
}  // namespace ds

/// The ABI guard of a LibTorch companion, derived at build time: the plugins' guard
/// (DS_PLUGIN_ABI_GUARD: headers, compiler, standard library, Eigen, C++ standard) and the
/// LibTorch version, since the companion passes tensors across the boundary.
#define DS_TORCH_ABI_GUARD                                                            \
  DS_PLUGIN_ABI_GUARD ";torch=" DS_DETAIL_STR(TORCH_VERSION_MAJOR) "." DS_DETAIL_STR( \
      TORCH_VERSION_MINOR) "." DS_DETAIL_STR(TORCH_VERSION_PATCH)

// The companion's entry points: diffusolve_torch_abi() returns DS_PLUGIN_ABI_VERSION,
// diffusolve_torch_abi_guard() DS_TORCH_ABI_GUARD (the loader compares both before creating
// anything); diffusolve_torch_task(error, size) creates the adapter (nullptr and a message on
// failure).
#define DS_DETAIL_TORCH_COMPANION(CLASS)                                                       \
  extern "C" __attribute__((visibility("default"))) std::uint32_t diffusolve_torch_abi() {     \
    return DS_PLUGIN_ABI_VERSION;                                                              \
  }                                                                                            \
  extern "C" __attribute__((visibility("default"))) const char* diffusolve_torch_abi_guard() { \
    return DS_TORCH_ABI_GUARD;                                                                 \
  }                                                                                            \
  extern "C" __attribute__((visibility("default"))) ds::TorchTask* diffusolve_torch_task(      \
      char* error, std::size_t size) noexcept {                                                \
    try {                                                                                      \
      return new ds::detail::TorchTaskAdapter<CLASS>();                                        \
    } catch (const std::exception& e) {                                                        \
      if (error != nullptr && size > 0) std::snprintf(error, size, "%s", e.what());            \
    } catch (...) {                                                                            \
      if (error != nullptr && size > 0) std::snprintf(error, size, "unknown exception");       \
    }                                                                                          \
    return nullptr;                                                                            \
  }
