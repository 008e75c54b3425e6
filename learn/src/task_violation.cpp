#include "diffusolve/learn/task_violation.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace ds {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

/// Forward: V per row and, saved for the backward, dV/dx per row.
struct ViolationFunction : torch::autograd::Function<ViolationFunction> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& y,
                               const Task* task, const std::vector<std::pair<int, int>>* nz) {
    const auto b = x.size(0);
    const int n = task->num_variables(), k = task->num_conditions();
    const int mg = task->num_inequalities();
    torch::Tensor xc = x.detach().contiguous(), yc = y.detach().contiguous();
    torch::Tensor v = torch::empty({b}, x.options());
    torch::Tensor dv = torch::zeros({b, n}, x.options());
    const double* xp = xc.data_ptr<double>();
    const double* yp = yc.data_ptr<double>();
    double* vp = v.data_ptr<double>();
    double* dp = dv.data_ptr<double>();
    const auto rows = [&](std::int64_t begin, std::int64_t end) {
      Vec xv(n), yv(k), g, h, values;
      for (std::int64_t r = begin; r < end; ++r) {
        xv = Eigen::Map<const Vec>(xp + r * n, n);
        yv = Eigen::Map<const Vec>(yp + r * k, k);
        double total = std::numeric_limits<double>::quiet_NaN();
        try {
          task->constraint_jacobian_values(xv, yv, g, h, values);
          total = g.cwiseMax(0.0).sum() + h.cwiseAbs().sum();
        } catch (const std::exception&) {
          // A guess the task cannot evaluate (e.g. a rollout through a primary): NaN, no gradient.
        }
        vp[r] = std::isfinite(total) ? total : std::numeric_limits<double>::quiet_NaN();
        if (!std::isfinite(total)) continue;
        double* row = dp + r * n;
        for (std::size_t q = 0; q < nz->size(); ++q) {
          const auto [c, col] = (*nz)[q];
          const double hc = c < mg ? 0.0 : h[c - mg];
          const double s = c < mg ? (g[c] > 0 ? 1.0 : 0.0) : (hc > 0 ? 1.0 : hc < 0 ? -1.0 : 0.0);
          if (s != 0) row[col] += s * values[static_cast<Eigen::Index>(q)];
        }
        bool finite = true;
        for (int i = 0; i < n && finite; ++i) finite = std::isfinite(row[i]);
        if (!finite) {
          vp[r] = std::numeric_limits<double>::quiet_NaN();
          std::fill(row, row + n, 0.0);
        }
      }
    };
    // Rows are independent and a task's const members may run concurrently (task.hpp), so the
    // rows are shared out over LibTorch's thread count (`dsrun train --threads`). Plain threads:
    // at::parallel_for runs serially in a translation unit built without OpenMP.
    const std::int64_t threads = std::clamp<std::int64_t>(torch::get_num_threads(), 1, b);
    if (threads <= 1) {
      rows(0, b);
    } else {
      std::vector<std::thread> pool;
      std::vector<std::exception_ptr> failed(static_cast<std::size_t>(threads));
      const std::int64_t chunk = (b + threads - 1) / threads;
      for (std::int64_t t = 0; t < threads; ++t)
        pool.emplace_back([&, t] {
          try {
            rows(t * chunk, std::min(b, (t + 1) * chunk));
          } catch (...) {
            failed[static_cast<std::size_t>(t)] = std::current_exception();
          }
        });
      for (auto& th : pool) th.join();
      for (const auto& e : failed)
        if (e) std::rethrow_exception(e);
    }
    ctx->saved_data["dv"] = dv;
    return v;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_out) {
    const torch::Tensor dv = ctx->saved_data["dv"].toTensor();
    // A NaN row's incoming gradient is 0 when the caller left it out; its dv row is 0 either way.
    const torch::Tensor go = torch::nan_to_num(grad_out[0], 0.0).unsqueeze(1);
    return {go * dv, torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

std::vector<double> violation_row_probabilities(const std::vector<double>& weights,
                                                double expected_rows) {
  if (!(expected_rows > 0) || !std::isfinite(expected_rows))
    throw std::invalid_argument("violation_row_probabilities: expected_rows must be > 0, got " +
                                std::to_string(expected_rows));
  double positive = 0;
  for (double w : weights) {
    if (!(w >= 0) || !std::isfinite(w))
      throw std::invalid_argument(
          "violation_row_probabilities: a weight must be finite and "
          ">= 0, got " +
          std::to_string(w));
    if (w > 0) ++positive;
  }
  std::vector<double> p(weights.size(), 0.0);
  if (positive == 0) return p;
  const double target = std::min(expected_rows, positive);
  // Water filling: the rows capped at 1 are fixed, c spreads the rest over the others; each pass
  // caps at least one more row or stops, so at most one pass per row. (A row that c brings to
  // within rounding of 1 is capped: its p is then exactly 1.)
  std::vector<bool> capped(weights.size(), false);
  double c = 0;
  for (std::size_t pass = 0; pass <= weights.size(); ++pass) {
    double free_weight = 0, fixed = 0;
    for (std::size_t i = 0; i < weights.size(); ++i) {
      if (capped[i])
        fixed += 1;
      else
        free_weight += weights[i];
    }
    c = free_weight > 0 ? (target - fixed) / free_weight : 0;
    bool more = false;
    for (std::size_t i = 0; i < weights.size(); ++i)
      if (!capped[i] && weights[i] > 0 && c * weights[i] >= 1 - 1e-12) capped[i] = more = true;
    if (!more) break;
  }
  for (std::size_t i = 0; i < weights.size(); ++i)
    p[i] = capped[i] ? 1.0 : std::min(1.0, c * weights[i]);
  return p;
}

TaskViolation::TaskViolation(const Task& task) : task_(task), nz_(task.jacobian_sparsity()) {}

torch::Tensor TaskViolation::operator()(const torch::Tensor& x, const torch::Tensor& y) const {
  const int n = task_.num_variables(), k = task_.num_conditions();
  if (x.dim() != 2 || x.size(1) != n || y.dim() != 2 || y.size(1) != k || y.size(0) != x.size(0) ||
      x.scalar_type() != torch::kFloat64 || y.scalar_type() != torch::kFloat64 ||
      !x.device().is_cpu() || !y.device().is_cpu())
    throw std::invalid_argument("TaskViolation " + task_.name() + ": expected float64 CPU x (B, " +
                                std::to_string(n) + ") and y (B, " + std::to_string(k) + ")");
  return ViolationFunction::apply(x, y, &task_, &nz_);
}

}  // namespace ds
