// diffusolve/learn/task_violation.hpp — the constraint violation V(x, y) of cdm's loss from
// the task plugin itself: its double-precision constraints and sparse constraint Jacobian, as a
// LibTorch autograd function. No LibTorch companion is needed, the constraints are exactly the
// solver's (cr3bp: the adaptive integrator, not a fixed-step rollout), and a row costs one
// Task::constraint_jacobian_values. bench/results/violation_source.txt (bench/violation_source.sh):
// a cr3bp cdm epoch of 256-row batches takes 0.30 s this way against 4.73 s through the
// companion's 40-step RK4 tensor rollout; two_car and quadrotor within 20% of the companion.
#pragma once

#include <torch/torch.h>

#include <utility>
#include <vector>

#include "diffusolve/task.hpp"

namespace ds {

/// V = sum relu(g) + sum |h| per row of x (B, n) and y (B, k) (float64, CPU), shape (B). Its
/// gradient with respect to x is J_g^T 1[g > 0] + J_h^T sign(h) per row (a subgradient where
/// some g = 0 or h = 0); y gets none. Rows are evaluated one after the other. A row whose
/// evaluation throws or gives a non-finite V gets V = NaN and a zero gradient, so a caller can
/// leave it out (index_select) without a NaN reaching any other gradient.
///
/// Example (cdm's L_vio):
///   ds::TaskViolation v(task);                          // caches the Jacobian's structure
///   torch::Tensor vx = v(x_hat, y);                     // (B), differentiable in x_hat
///   (w * vx).sum().backward();
class TaskViolation {
 public:
  explicit TaskViolation(const Task& task);
  torch::Tensor operator()(const torch::Tensor& x, const torch::Tensor& y) const;

 private:
  const Task& task_;
  std::vector<std::pair<int, int>> nz_;
};

}  // namespace ds
