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

/// cdm's subsampled L_vio (`--generator-opt violation_rows=f`): the probability with which each
/// row's V is computed, given the rows' weights w_i >= 0 (the violation schedule's) and the
/// expected number of rows to compute. p_i = min(1, c w_i), with c such that sum p_i equals
/// `expected_rows` (or the number of rows with w_i > 0, if fewer): rows with the largest weights
/// are always computed, the others in proportion to their weight, and a row of weight 0 never.
/// Drawing row i with probability p_i and weighting its V by w_i / p_i estimates sum w_i V_i
/// without bias (a Poisson sample), at sum p_i evaluations instead of one per row. Throws
/// std::invalid_argument for a negative or non-finite weight or expected_rows <= 0.
///
/// Example (inverse_k weights of 4 rows at noise levels 1, 2, 10, 100; 2 rows expected):
///   auto p = ds::violation_row_probabilities({1.0, 0.5, 0.1, 0.01}, 2.0);
///   // p = {1, 0.82, 0.16, 0.016}: c = 1.64 (up to rounding)
std::vector<double> violation_row_probabilities(const std::vector<double>& weights,
                                                double expected_rows);

}  // namespace ds
