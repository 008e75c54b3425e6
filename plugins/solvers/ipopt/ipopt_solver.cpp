// ipopt — diffusolve solver plugin wrapping Ipopt 3.11 (interior point, MUMPS).
//
// Solves P_y of a ds::Task as the Ipopt TNLP
//   min J(x; y)  s.t.  lower <= x <= upper,  [g; h](x; y) in [-inf, 0]^mi x [0, 0]^me
// with exact first derivatives from the task, sparse end to end: the structure of
// jacobian_sparsity() (asked once per solve; ds::AutoDiffTask computes it once per option
// setting) goes to Ipopt as triplets, and each Jacobian is task.constraint_jacobian_values, the
// values in that pattern (no m x n matrix anywhere). Second derivatives: a limited-memory
// quasi-Newton approximation by default (option hessian_approximation=limited-memory); with
// hessian_approximation=exact the task's lagrangian_hessian_values (lower triangle in the order
// of hessian_sparsity()), and a task without an exact Hessian yields kError.
//
// Evaluation: eval_g asks the task for values only (task.constraints; line-search trial points
// need no Jacobian), eval_jac_g for the Jacobian values (whose g, h then serve a later eval_g at
// the same x); both are cached per x, the objective value and gradient the same way.
// SolveResult::jacobian_evaluations counts the Jacobians. The multiplier estimate of
// warm_multipliers=estimate works on the sparse rows too (O(nnz + n) memory).
// Exceptions thrown by the task never reach Ipopt: the callback returns false and the solve
// reports kError with the task's message.
//
// Every solve builds its own IpoptApplication (all state lives in solve(), which is const). No
// output unless print_level > 0; the banner is suppressed (sb=yes); ipopt.opt is never read.
// Not thread-safe: MUMPS in Ipopt 3.11 crashes when used from several threads.
//
// Options (see plugins/solvers/README.md): Ipopt's own options of the same names, plus
// `profile` = auto|cold|warm. "warm" starts the barrier close to the boundary (mu_init 1e-6,
// bound/slack push and frac 1e-6); "auto" picks warm when the generator claims near-optimal
// guesses (ctx.hint == kNearOptimal), cold otherwise. Explicitly set options win over a profile.
// newton, newton_iterations, newton_active_tol: the Newton polish first (diffusolve/newton.hpp;
// off by default). Its wall time comes before Ipopt's own CPU-time limit.
//
// Example:
//   auto ipopt = ds::load_solver("ipopt");
//   ipopt->set_option("tol", "1e-6");
//   ds::SolveResult r = ipopt->solve(task, y, x0, ds::SolveContext{});
#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <istream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/newton.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/solver.hpp"

namespace {

using Ipopt::Index;
using Ipopt::Number;

constexpr double kInfBound = 1e19;  // Ipopt's nlp_lower_bound_inf default (magnitude)

const char* status_name(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level:
      return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected:
      return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates:
      return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop:
      return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found:
      return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed:
      return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation:
      return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded:
      return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition:
      return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option:
      return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected:
      return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception:
      return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown:
      return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory:
      return "Insufficient_Memory";
    case Ipopt::Internal_Error:
      return "Internal_Error";
  }
  return "Unknown_Status";
}

ds::SolveStatus map_status(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return ds::SolveStatus::kConverged;
    case Ipopt::Solved_To_Acceptable_Level:
      return ds::SolveStatus::kAcceptable;
    case Ipopt::Infeasible_Problem_Detected:
      return ds::SolveStatus::kInfeasible;
    case Ipopt::Maximum_Iterations_Exceeded:
      return ds::SolveStatus::kIterationLimit;
    case Ipopt::Maximum_CpuTime_Exceeded:
      return ds::SolveStatus::kTimeLimit;
    case Ipopt::Restoration_Failed:
    case Ipopt::Error_In_Step_Computation:
    case Ipopt::Invalid_Number_Detected:
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return ds::SolveStatus::kNumericalError;
    default:
      return ds::SolveStatus::kError;
  }
}

/// The TNLP view of (task, y). Lives for one solve only.
class TaskNlp final : public Ipopt::TNLP {
 public:
  TaskNlp(const ds::Task& task, const ds::Vec& y, const ds::Vec& x0, bool exact_hessian,
          double mu_init, double estimate_active_tol, double hessian_prox)
      : task_(task),
        y_(y),
        x0_(x0),
        exact_hessian_(exact_hessian),
        mu_init_(mu_init),
        estimate_active_tol_(estimate_active_tol),
        hessian_prox_(hessian_prox),
        n_(task.num_variables()),
        mi_(task.num_inequalities()),
        me_(task.num_equalities()),
        x_final_(x0) {}

  // --- results, read by the solver after OptimizeTNLP ---
  const ds::Vec& x_final() const { return x_final_; }
  bool finalized() const { return finalized_; }
  double final_objective() const { return obj_final_; }
  int last_iter() const { return last_iter_; }
  int evaluations() const { return evaluations_; }
  int jacobian_evaluations() const { return jacobian_evaluations_; }
  bool failed() const { return !error_.empty(); }
  const std::string& error() const { return error_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    return guard("jacobian_sparsity", [&] {
      n = n_;
      m = mi_ + me_;
      jac_nz_ = task_.jacobian_sparsity();
      for (const auto& [r, c] : jac_nz_)
        if (r < 0 || r >= m || c < 0 || c >= n)
          throw ds::InvalidInput("task '" + task_.name() + "': jacobian_sparsity() entry (" +
                                 std::to_string(r) + ", " + std::to_string(c) + ") outside the " +
                                 std::to_string(m) + " x " + std::to_string(n) + " Jacobian");
      nnz_jac_g = static_cast<Index>(jac_nz_.size());
      nnz_h_lag = 0;
      if (exact_hessian_) {
        hess_nz_ = task_.hessian_sparsity();
        for (const auto& [r, c] : hess_nz_)
          if (r < c || r >= n || c < 0)
            throw ds::InvalidInput("task '" + task_.name() +
                                   "': hessian_sparsity() entry not in the lower triangle");
        task_hess_nnz_ = hess_nz_.size();
        if (hessian_prox_ > 0.0) {  // the proximal term needs every diagonal entry
          diag_pos_.assign(static_cast<std::size_t>(n_), -1);
          for (std::size_t k = 0; k < hess_nz_.size(); ++k)
            if (hess_nz_[k].first == hess_nz_[k].second)
              diag_pos_[static_cast<std::size_t>(hess_nz_[k].first)] = static_cast<int>(k);
          for (int i = 0; i < n_; ++i)
            if (diag_pos_[static_cast<std::size_t>(i)] < 0) {
              diag_pos_[static_cast<std::size_t>(i)] = static_cast<int>(hess_nz_.size());
              hess_nz_.emplace_back(i, i);
            }
        }
        nnz_h_lag = static_cast<Index>(hess_nz_.size());
      }
      index_style = TNLP::C_STYLE;
    });
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    const ds::Vec& lo = task_.lower_bounds();
    const ds::Vec& hi = task_.upper_bounds();
    for (Index i = 0; i < n; ++i) {
      x_l[i] = lo[i];
      x_u[i] = hi[i];
    }
    for (Index j = 0; j < m; ++j) {
      g_l[j] = j < mi_ ? -kInfBound : 0.0;
      g_u[j] = 0.0;
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U,
                          Index m, bool init_lambda, Number* lambda) override {
    const ds::Vec& lo = task_.lower_bounds();
    const ds::Vec& hi = task_.upper_bounds();
    if (init_x)
      for (Index i = 0; i < n; ++i) x[i] = std::clamp(x0_[i], lo[i], hi[i]);
    if (estimate_active_tol_ >= 0.0 && (init_z || init_lambda))
      return guard("multiplier estimate", [&] {
        estimate_multipliers(z_L, z_U, lambda);
        return true;
      });
    if (init_z) {
      // No multipliers are known: start on the central path of the initial barrier parameter.
      for (Index i = 0; i < n; ++i) {
        const double xi = std::clamp(x0_[i], lo[i], hi[i]);
        z_L[i] = mu_init_ / std::max(xi - lo[i], 1e-8);
        z_U[i] = mu_init_ / std::max(hi[i] - xi, 1e-8);
      }
    }
    if (init_lambda)
      for (Index j = 0; j < m; ++j) lambda[j] = 0.0;
    return true;
  }

  bool eval_f(Index n, const Number* x, bool new_x, Number& obj_value) override {
    return guard("objective", [&] {
      ++evaluations_;
      if (grad_valid_ && same(x, grad_x_)) {
        obj_value = grad_f_;
        return;
      }
      obj_value = task_.objective(map(x), y_);
    });
  }

  bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad_f) override {
    return guard("objective_gradient", [&] {
      update_gradient(x);
      std::copy(grad_.data(), grad_.data() + n, grad_f);
    });
  }

  // Values only: Ipopt evaluates g at every line-search trial point but the Jacobian only at
  // accepted ones. A Jacobian already computed at x serves its values.
  bool eval_g(Index n, const Number* x, bool new_x, Index m, Number* g) override {
    return guard("constraints", [&] {
      const bool from_jac = jac_valid_ && same(x, jac_x_);
      if (!from_jac && !(val_valid_ && same(x, val_x_))) {
        val_valid_ = false;
        val_x_ = map(x);
        task_.constraints(val_x_, y_, vg_, vh_);
        if (vg_.size() != mi_ || vh_.size() != me_)
          throw ds::InvalidInput("constraints returned arrays of the wrong size");
        val_valid_ = true;
      }
      const ds::Vec& gv = from_jac ? g_ : vg_;
      const ds::Vec& hv = from_jac ? h_ : vh_;
      for (Index j = 0; j < mi_; ++j) g[j] = gv[j];
      for (Index j = 0; j < me_; ++j) g[mi_ + j] = hv[j];
    });
  }

  bool eval_jac_g(Index n, const Number* x, bool new_x, Index m, Index nele_jac, Index* iRow,
                  Index* jCol, Number* values) override {
    if (values == nullptr) {
      for (Index k = 0; k < nele_jac; ++k) {
        iRow[k] = jac_nz_[k].first;
        jCol[k] = jac_nz_[k].second;
      }
      return true;
    }
    return guard("constraint_jacobian", [&] {
      update_jacobian(x);
      std::copy(jac_values_.data(), jac_values_.data() + nele_jac, values);
    });
  }

  bool eval_h(Index n, const Number* x, bool new_x, Number obj_factor, Index m,
              const Number* lambda, bool new_lambda, Index nele_hess, Index* iRow, Index* jCol,
              Number* values) override {
    if (!exact_hessian_) return false;
    if (values == nullptr) {
      for (Index k = 0; k < nele_hess; ++k) {
        iRow[k] = hess_nz_[k].first;
        jCol[k] = hess_nz_[k].second;
      }
      return true;
    }
    return guard("lagrangian_hessian", [&] {
      ds::Vec lg(mi_), lh(me_);
      for (Index j = 0; j < mi_; ++j) lg[j] = lambda[j];
      for (Index j = 0; j < me_; ++j) lh[j] = lambda[mi_ + j];
      task_.lagrangian_hessian_values(map(x), y_, obj_factor, lg, lh, hess_values_);
      if (hess_values_.size() != static_cast<Eigen::Index>(task_hess_nnz_))
        throw ds::InvalidInput("lagrangian_hessian_values returned " +
                               std::to_string(hess_values_.size()) + " values, expected " +
                               std::to_string(task_hess_nnz_) +
                               " (one per hessian_sparsity() entry)");
      std::copy(hess_values_.data(), hess_values_.data() + task_hess_nnz_, values);
      std::fill(values + task_hess_nnz_, values + nele_hess, 0.0);
      if (hessian_prox_ > 0.0) {
        const double delta = hessian_prox_ * free_lagrangian_gradient_norm(x, obj_factor, lambda);
        for (int pos : diag_pos_) values[pos] += delta;
      }
    });
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*,
                         const Number*, Index, const Number*, const Number*, Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    if (x != nullptr) x_final_ = map(x);
    obj_final_ = obj_value;
    finalized_ = true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number, Number, Number, Number,
                             Number, Number, Number, Number, Index, const Ipopt::IpoptData*,
                             Ipopt::IpoptCalculatedQuantities*) override {
    last_iter_ = iter;
    return error_.empty();
  }

 private:
  ds::Vec map(const Number* x) const { return Eigen::Map<const ds::Vec>(x, n_); }
  bool same(const Number* x, const ds::Vec& v) const {
    return v.size() == n_ && (n_ == 0 || std::memcmp(x, v.data(), sizeof(double) * n_) == 0);
  }

  void update_gradient(const Number* x) {
    if (grad_valid_ && same(x, grad_x_)) return;
    grad_valid_ = false;
    grad_x_ = map(x);
    grad_f_ = task_.objective_gradient(grad_x_, y_, grad_);
    if (grad_.size() != n_) throw ds::InvalidInput("objective gradient has the wrong size");
    grad_valid_ = true;
  }

  void update_jacobian(const Number* x) {
    if (jac_valid_ && same(x, jac_x_)) return;
    jac_valid_ = false;
    jac_x_ = map(x);
    ++jacobian_evaluations_;
    task_.constraint_jacobian_values(jac_x_, y_, g_, h_, jac_values_);
    if (g_.size() != mi_ || h_.size() != me_ ||
        jac_values_.size() != static_cast<Eigen::Index>(jac_nz_.size()))
      throw ds::InvalidInput("constraint_jacobian_values returned " +
                             std::to_string(jac_values_.size()) + " values, expected " +
                             std::to_string(jac_nz_.size()) +
                             " (one per jacobian_sparsity() entry), or g / h of the wrong size");
    jac_valid_ = true;
  }

  /// Runs a task evaluation; an exception is recorded (first one wins) and turned into `false`.
  template <class F>
  bool guard(const char* what, F&& f) {
    if (!error_.empty()) return false;
    try {
      f();
      return true;
    } catch (const std::exception& e) {
      error_ = std::string("task evaluation failed in ") + what + ": " + e.what();
    } catch (...) {
      error_ = std::string("task evaluation failed in ") + what + ": unknown exception";
    }
    return false;
  }

  // Least-squares multiplier estimate at the (clipped) start: nonnegative multipliers of the
  // nearly active inequalities (g_i >= -estimate_active_tol_) and of the bounds the start sits
  // on, free multipliers of the equalities, minimising the stationarity residual
  // || grad J + Jac^T lambda - z_L + z_U || by projected coordinate descent. The bounds the
  // start sits on keep their estimates; the other bound multipliers start on the central path of
  // mu_init.
  // Columns are sparse (a Jacobian row's entries, or one +-1 for a bound): O(nnz + n) memory.
  // One piece on purpose: the columns, the residual and the descent share their index maps.
  void estimate_multipliers(Number* z_l, Number* z_u, Number* lambda) const {
    const ds::Vec& lo = task_.lower_bounds();
    const ds::Vec& hi = task_.upper_bounds();
    const ds::Vec xc = x0_.cwiseMax(lo).cwiseMin(hi);
    ds::Vec grad, g, h, jv;
    task_.objective_gradient(xc, y_, grad);
    task_.constraint_jacobian_values(xc, y_, g, h, jv);
    if (jv.size() != static_cast<Eigen::Index>(jac_nz_.size()))
      throw ds::InvalidInput("constraint_jacobian_values returned " + std::to_string(jv.size()) +
                             " values, expected " + std::to_string(jac_nz_.size()));
    // Jacobian rows as CSR (the pattern need not be sorted).
    const int m = mi_ + me_;
    std::vector<int> ptr(m + 1, 0), idx(jac_nz_.size());
    std::vector<double> val(jac_nz_.size());
    for (const auto& e : jac_nz_) ++ptr[e.first + 1];
    for (int r = 0; r < m; ++r) ptr[r + 1] += ptr[r];
    {
      std::vector<int> fill(ptr.begin(), ptr.end() - 1);
      for (std::size_t k = 0; k < jac_nz_.size(); ++k) {
        const int at = fill[jac_nz_[k].first]++;
        idx[at] = jac_nz_[k].second;
        val[at] = jv[static_cast<Eigen::Index>(k)];
      }
    }
    struct Column {
      int kind, index;  // 0 inequality, 1 equality, 2 lower bound, 3 upper bound
    };
    std::vector<Column> cols;
    for (int i = 0; i < mi_; ++i)
      if (g[i] >= -estimate_active_tol_) cols.push_back({0, i});
    for (int j = 0; j < me_; ++j) cols.push_back({1, j});
    for (int v = 0; v < n_; ++v) {
      const double tol = 1e-6 * std::max(1.0, hi[v] - lo[v]);
      if (xc[v] - lo[v] <= tol) cols.push_back({2, v});
      if (hi[v] - xc[v] <= tol) cols.push_back({3, v});
    }
    // Column k: entries [begin, end) of idx/val for a Jacobian row, or the unit entry of a bound.
    const auto for_each_entry = [&](const Column& c, auto&& f) {
      if (c.kind >= 2) {
        f(c.index, c.kind == 2 ? -1.0 : 1.0);
        return;
      }
      const int r = c.kind == 0 ? c.index : mi_ + c.index;
      for (int q = ptr[r]; q < ptr[r + 1]; ++q) f(idx[q], val[q]);
    };
    std::vector<double> norm2, w(cols.size(), 0.0);
    for (const auto& c : cols) {
      double s2 = 0.0;
      for_each_entry(c, [&](int, double a) { s2 += a * a; });
      norm2.push_back(s2);
    }
    ds::Vec res = grad;
    for (int sweep = 0; sweep < 300; ++sweep) {
      double change = 0.0;
      for (std::size_t k = 0; k < cols.size(); ++k) {
        if (norm2[k] <= 0.0) continue;
        double dot = 0.0;
        for_each_entry(cols[k], [&](int i, double a) { dot += a * res[i]; });
        double wn = w[k] - dot / norm2[k];
        if (cols[k].kind != 1) wn = std::max(0.0, wn);
        const double d = wn - w[k];
        if (d != 0.0) {
          for_each_entry(cols[k], [&](int i, double a) { res[i] += d * a; });
          w[k] = wn;
          change = std::max(change, std::abs(d));
        }
      }
      if (change < 1e-12) break;
    }
    for (int j = 0; j < mi_ + me_; ++j) lambda[j] = 0.0;
    for (int v = 0; v < n_; ++v) {
      z_l[v] = mu_init_ / std::max(xc[v] - lo[v], 1e-8);
      z_u[v] = mu_init_ / std::max(hi[v] - xc[v], 1e-8);
    }
    for (std::size_t k = 0; k < cols.size(); ++k) {
      const Column& c = cols[k];
      if (c.kind == 0) lambda[c.index] = w[k];
      if (c.kind == 1) lambda[mi_ + c.index] = w[k];
      // A bound the start sits on: its estimate. The central-path value mu_init / 1e-8 there is
      // 100 at mu_init 1e-6, far above a true multiplier, and threw Ipopt off the optimum.
      if (c.kind == 2) z_l[c.index] = w[k];
      if (c.kind == 3) z_u[c.index] = w[k];
    }
  }

  /// ||obj_factor grad J + Jac^T lambda||_inf over the variables off their bounds (by 1e-4 of
  /// their range): the stationarity residual the proximal term is scaled by (the bound
  /// multipliers are not passed to eval_h, so the variables on a bound are left out).
  double free_lagrangian_gradient_norm(const Number* x, Number obj_factor, const Number* lambda) {
    update_gradient(x);  // both cached: Ipopt evaluated them at this x before the Hessian
    update_jacobian(x);
    ds::Vec gl = obj_factor * grad_;
    for (std::size_t k = 0; k < jac_nz_.size(); ++k)
      gl[jac_nz_[k].second] += lambda[jac_nz_[k].first] * jac_values_[static_cast<Eigen::Index>(k)];
    const ds::Vec& lo = task_.lower_bounds();
    const ds::Vec& hi = task_.upper_bounds();
    double r = 0.0;
    for (int i = 0; i < n_; ++i) {
      const double tol = 1e-4 * (hi[i] - lo[i]);
      if (x[i] - lo[i] > tol && hi[i] - x[i] > tol) r = std::max(r, std::abs(gl[i]));
    }
    return r;
  }

  const ds::Task& task_;
  const ds::Vec& y_;
  const ds::Vec& x0_;
  const bool exact_hessian_;
  const double mu_init_;
  const double estimate_active_tol_;  // < 0: no multiplier estimate
  const double hessian_prox_;         // 0: no proximal term
  std::size_t task_hess_nnz_ = 0;     // the task's entries, before the added diagonal ones
  std::vector<int> diag_pos_;         // hessian_prox: where (i, i) is in hess_nz_
  const int n_, mi_, me_;

  std::vector<std::pair<int, int>> jac_nz_, hess_nz_;
  bool jac_valid_ = false, grad_valid_ = false, val_valid_ = false;
  ds::Vec jac_x_, g_, h_, grad_x_, grad_, val_x_, vg_, vh_;
  ds::Vec jac_values_, hess_values_;  // in the order of jac_nz_, hess_nz_
  double grad_f_ = 0.0;

  ds::Vec x_final_;
  double obj_final_ = 0.0;
  bool finalized_ = false;
  int last_iter_ = 0;
  int evaluations_ = 0;
  int jacobian_evaluations_ = 0;
  std::string error_;
};

// The option table: one entry per option (data; its length is the number of options).
std::vector<ds::OptionSpec> ipopt_specs() {
  using T = ds::OptionType;
  const double big = 1e300;
  std::vector<ds::OptionSpec> specs{
      {"tol",
       T::kDouble,
       "1e-8",
       "desired convergence tolerance (relative, scaled NLP)",
       {},
       0,
       big},
      {"constr_viol_tol",
       T::kDouble,
       "1e-6",
       "absolute tolerance on the constraint violation for convergence",
       {},
       0,
       big},
      {"acceptable_tol",
       T::kDouble,
       "1e-6",
       "'acceptable' convergence tolerance (kAcceptable after acceptable_iter such iterations)",
       {},
       0,
       big},
      {"max_iter",
       T::kInt,
       "3000",
       "maximum number of iterations (-> kIterationLimit)",
       {},
       0,
       2147483647.0},
      {"hessian_approximation",
       T::kString,
       "limited-memory",
       "limited-memory: L-BFGS quasi-Newton; exact: the task's lagrangian_hessian (kError if the "
       "task has none)",
       {"limited-memory", "exact"}},
      {"limited_memory_max_history",
       T::kInt,
       "30",
       "number of most recent iterations kept by the L-BFGS approximation",
       {},
       0,
       2147483647.0},
      {"limited_memory_aug_solver",
       T::kString,
       "extended",
       "how the augmented system with the L-BFGS matrix is solved",
       {"sherman-morrison", "extended"}},
      {"mu_strategy",
       T::kString,
       "adaptive",
       "barrier parameter update: monotone (Fiacco-McCormick) or adaptive (default: on two_car "
       "from uniform starts, 85% vs 23% verified optima with the L-BFGS Hessian)",
       {"monotone", "adaptive"}},
      {"mu_init", T::kDouble, "0.1", "initial barrier parameter (profile warm: 1e-6)", {}, 0, big},
      {"bound_push",
       T::kDouble,
       "1e-2",
       "absolute push of the initial point into the box (profile warm: 1e-6)",
       {},
       0,
       big},
      {"bound_frac",
       T::kDouble,
       "1e-2",
       "relative push of the initial point into the box, <= 0.5 (profile warm: 1e-6)",
       {},
       0,
       0.5},
      {"slack_bound_push",
       T::kDouble,
       "1e-2",
       "absolute push of the initial slacks off their bounds (profile warm: 1e-6)",
       {},
       0,
       big},
      {"slack_bound_frac",
       T::kDouble,
       "1e-2",
       "relative push of the initial slacks off their bounds, <= 0.5 (profile warm: 1e-6)",
       {},
       0,
       0.5},
      {"warm_start_init_point",
       T::kString,
       "no",
       "yes: Ipopt's warm-start initialisation (bound multipliers start at mu_init / distance to "
       "the bound, constraint multipliers at 0)",
       {"no", "yes"}},
      {"nlp_scaling_method",
       T::kString,
       "gradient-based",
       "problem scaling: gradient-based or none",
       {"gradient-based", "none"}},
      {"linear_solver", T::kString, "mumps",
       "linear solver passed to Ipopt (the Debian build has only mumps)"},
      {"print_level",
       T::kInt,
       "0",
       "Ipopt output verbosity to stdout, 0 = silent, up to 12",
       {},
       0,
       12},
      {"warm_multipliers",
       T::kString,
       "none",
       "estimate: start Ipopt from least-squares multiplier estimates at x0 (nonnegative on the "
       "nearly active inequalities and bounds) with warm_start_init_point=yes and warm-start "
       "pushes 1e-9; none: multipliers start at 0 / on the central path",
       {"none", "estimate"}},
      {"warm_active_tol",
       T::kDouble,
       "0.05",
       "warm_multipliers=estimate: inequalities with g_i >= -warm_active_tol count as nearly "
       "active",
       {},
       0,
       big},
      {"hessian_prox",
       T::kDouble,
       "0",
       "hessian_approximation=exact: add hessian_prox * ||grad_x L||_inf (over the variables off "
       "their bounds) to the Hessian's diagonal, a Levenberg-Marquardt term that vanishes at a "
       "KKT point and shortens Newton steps where the curvature misleads them (cr3bp's coast "
       "controls: plugins/solvers/README.md); 0: none",
       {},
       0,
       big},
      {"profile",
       T::kString,
       "auto",
       "cold: the values above; warm: warm-start profile (mu_init 1e-6, bound_push/bound_frac/"
       "slack_bound_push/slack_bound_frac 1e-6); auto: warm when the start hint is near-optimal, "
       "else cold. Explicitly set options override the profile",
       {"auto", "cold", "warm"}},
  };
  for (ds::OptionSpec& o : ds::newton_options()) specs.push_back(std::move(o));
  return specs;
}

class IpoptSolver final : public ds::Solver {
 public:
  IpoptSolver() { options_ = ds::OptionSet(ipopt_specs()); }

  std::string name() const override { return "ipopt"; }
  bool thread_safe() const override { return false; }

  ds::SolveResult solve(const ds::Task& task, const ds::Vec& y, const ds::Vec& x0,
                        const ds::SolveContext& ctx) const override {
    const auto t0 = std::chrono::steady_clock::now();
    ds::check_point(task, x0, "initial guess");
    task.check_condition(y);
    ds::SolveResult r;
    r.x = x0.cwiseMax(task.lower_bounds()).cwiseMin(task.upper_bounds());
    const auto finish = [&](ds::SolveResult& res) -> ds::SolveResult {
      res.wall_time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return res;
    };
    const Settings st = settings(ctx);
    if (st.exact && !task.has_lagrangian_hessian()) {
      r.status = ds::SolveStatus::kError;
      r.solver_message = "hessian_approximation=exact requested, but task '" + task.name() +
                         "' provides no exact Hessian of the Lagrangian (lagrangian_hessian)";
      return finish(r);
    }
    // newton=first: a converged polish is the solve; otherwise Ipopt from the guess.
    ds::NewtonResult polish;
    const bool newton = ds::newton_first(options_);
    if (newton) {
      if (std::optional<ds::SolveResult> pr = ds::newton_first_solve(
              task, y, x0,
              ds::newton_settings(options_, options_.get_double("constr_viol_tol"),
                                  ctx.time_limit_s),
              polish))
        return finish(*pr);
    }
    // Declared before `app`, whose journal writes into it.
    IpoptErrors errors;
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = new Ipopt::IpoptApplication(false);
    errors.attach(*app, options_.get_int("print_level"));
    if (!configure(*app, st, ctx, errors, r)) return finish(r);

    Ipopt::SmartPtr<TaskNlp> nlp =
        new TaskNlp(task, y, x0, st.exact, std::stod(st.values.at("mu_init")),
                    st.estimate ? st.active_tol : -1.0, st.exact ? st.hessian_prox : 0.0);
    Ipopt::ApplicationReturnStatus status = Ipopt::Solve_Succeeded;
    try {
      status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(Ipopt::GetRawPtr(nlp)));
    } catch (const std::exception& e) {
      status = Ipopt::NonIpopt_Exception_Thrown;
      r.solver_message = e.what();
    } catch (...) {
      status = Ipopt::Unrecoverable_Exception;
    }
    r.solver_code = static_cast<int>(status);
    if (nlp->finalized()) r.x = nlp->x_final();
    r.evaluations = nlp->evaluations();
    r.jacobian_evaluations = nlp->jacobian_evaluations();
    r.iterations = nlp->last_iter();
    if (Ipopt::IsValid(app->Statistics())) r.iterations = app->Statistics()->IterationCount();
    describe_outcome(status, *nlp, st, errors, r);
    evaluate_final_point(task, y, nlp->final_objective(), r);
    if (newton) ds::add_polish(r, polish);
    return finish(r);
  }

 private:
  /// The option values of one solve: the declared values, then the profile for those not set
  /// explicitly; warm_multipliers, warm_active_tol and hessian_prox are ours, the rest go to
  /// Ipopt.
  struct Settings {
    std::map<std::string, std::string> values;
    bool exact = false, estimate = false;
    double active_tol = 0.0;
    double hessian_prox = 0.0;
  };
  Settings settings(const ds::SolveContext& ctx) const {
    Settings st;
    std::map<std::string, std::string>& values = st.values;
    values = options_.values();
    values.erase("profile");
    for (const ds::OptionSpec& o : ds::newton_options()) values.erase(o.name);  // ours
    const std::string profile = options_.get_string("profile");
    const bool warm =
        profile == "warm" || (profile == "auto" && ctx.hint == ds::StartHint::kNearOptimal);
    if (warm) {
      const std::map<std::string, std::string> warm_profile = {
          {"mu_init", "1e-6"},          {"bound_push", "1e-6"},
          {"bound_frac", "1e-6"},       {"slack_bound_push", "1e-6"},
          {"slack_bound_frac", "1e-6"}, {"warm_multipliers", "estimate"},
      };
      for (const auto& [k, v] : warm_profile)
        if (!options_.is_set(k)) values[k] = v;
    }
    st.exact = values.at("hessian_approximation") == "exact";
    st.estimate = values.at("warm_multipliers") == "estimate";
    st.active_tol = std::stod(values.at("warm_active_tol"));
    st.hessian_prox = std::stod(values.at("hessian_prox"));
    values.erase("warm_multipliers");
    values.erase("warm_active_tol");
    values.erase("hessian_prox");
    if (st.estimate) {
      // Ipopt's warm-start initialisation with the estimated multipliers, barely pushed.
      values["warm_start_init_point"] = "yes";
      for (const char* k :
           {"warm_start_bound_push", "warm_start_bound_frac", "warm_start_slack_bound_push",
            "warm_start_slack_bound_frac", "warm_start_mult_bound_push"})
        if (!values.count(k)) values[k] = "1e-9";  // numeric, see configure()
    }
    return st;
  }

  /// No console journal unless output is wanted: nothing is printed, not even option errors.
  /// Ipopt's error messages (e.g. "Selected linear solver MA27 not available") are captured
  /// and appended to solver_message (said()).
  struct IpoptErrors {
    std::ostringstream text;
    Ipopt::SmartPtr<Ipopt::StreamJournal> journal;
    void attach(Ipopt::IpoptApplication& app, long long print_level) {
      journal = new Ipopt::StreamJournal("diffusolve_errors", Ipopt::J_ERROR);
      journal->SetOutputStream(&text);
      app.Jnlst()->AddJournal(Ipopt::GetRawPtr(journal));
      if (print_level > 0)
        app.Jnlst()->AddFileJournal("console", "stdout",
                                    static_cast<Ipopt::EJournalLevel>(print_level));
    }
    /// " (Ipopt: what it said)", whitespace collapsed, at most 600 characters; empty if nothing.
    std::string said() const {
      std::string out;
      for (char c : text.str()) {
        const bool space = c == '\n' || c == '\t' || c == ' ';
        if (space && (out.empty() || out.back() == ' ')) continue;
        out += space ? ' ' : c;
      }
      while (!out.empty() && out.back() == ' ') out.pop_back();
      if (out.size() > 600) out = out.substr(0, 600) + "...";
      return out.empty() ? out : " (Ipopt: " + out + ")";
    }
  };

  /// Passes the settings and the time limit to Ipopt and initialises it. False (r filled with
  /// the error) when Ipopt rejects an option or fails to initialise.
  bool configure(Ipopt::IpoptApplication& app, const Settings& st, const ds::SolveContext& ctx,
                 const IpoptErrors& errors, ds::SolveResult& r) const {
    std::vector<std::string> rejected;
    const auto set = [&](const std::string& key, const std::string& value) {
      const ds::OptionType type = key.rfind("warm_start_", 0) == 0 && key != "warm_start_init_point"
                                      ? ds::OptionType::kDouble
                                      : spec_type(key);
      bool ok = false;
      if (type == ds::OptionType::kInt)
        ok = app.Options()->SetIntegerValue(key, static_cast<Index>(std::stoll(value)));
      else if (type == ds::OptionType::kDouble)
        ok = app.Options()->SetNumericValue(key, std::stod(value));
      else
        ok = app.Options()->SetStringValue(key, value);
      if (!ok) rejected.push_back(key + "=" + value);
    };
    for (const auto& [k, v] : st.values) set(k, v);
    if (ctx.time_limit_s > 0) {
      if (!app.Options()->SetNumericValue("max_cpu_time", ctx.time_limit_s))
        rejected.push_back("max_cpu_time=" + std::to_string(ctx.time_limit_s));
    }
    app.Options()->SetStringValue("sb", "yes");  // banner off (undocumented in 3.11)
    if (!rejected.empty()) {
      r.status = ds::SolveStatus::kError;
      r.solver_code = static_cast<int>(Ipopt::Invalid_Option);
      std::string list;
      for (const auto& s : rejected) list += (list.empty() ? "" : ", ") + s;
      r.solver_message = "Ipopt rejected option(s): " + list + errors.said();
      return false;
    }
    std::istringstream no_options_file;  // never read ./ipopt.opt
    const Ipopt::ApplicationReturnStatus status = app.Initialize(no_options_file);
    if (status != Ipopt::Solve_Succeeded) {
      r.status = ds::SolveStatus::kError;
      r.solver_code = static_cast<int>(status);
      r.solver_message =
          std::string("Ipopt initialisation failed: ") + status_name(status) + errors.said();
      return false;
    }
    return true;
  }

  /// r.status and r.solver_message from Ipopt's return status and the NLP's own errors.
  static void describe_outcome(Ipopt::ApplicationReturnStatus status, const TaskNlp& nlp,
                               const Settings& st, const IpoptErrors& errors, ds::SolveResult& r) {
    if (nlp.failed()) {
      r.status = ds::SolveStatus::kError;
      r.solver_message = nlp.error() + " (Ipopt: " + status_name(status) + ")";
      return;
    }
    r.status = map_status(status);
    if (r.solver_message.empty())
      r.solver_message = status_name(status);
    else
      r.solver_message = std::string(status_name(status)) + ": " + r.solver_message;
    if (r.status == ds::SolveStatus::kError) r.solver_message += errors.said();
    // Ipopt explains an unusable option value only at a verbose print level.
    if (status == Ipopt::Invalid_Option) {
      const std::string& ls = st.values.at("linear_solver");
      r.solver_message += ls != "mumps" ? " (linear_solver=" + ls +
                                              " is not available in this Ipopt build; the Debian "
                                              "build provides only mumps)"
                                        : " (an option value is not usable in this Ipopt build)";
    }
  }

  /// Objective and violation at the final point, evaluated here (not in Ipopt's scaling);
  /// `ipopt_objective` stands when the task cannot be evaluated there.
  static void evaluate_final_point(const ds::Task& task, const ds::Vec& y, double ipopt_objective,
                                   ds::SolveResult& r) {
    r.objective = ipopt_objective;
    try {
      ds::Vec g, h;
      task.constraints(r.x, y, g, h);
      double viol = 0.0;
      for (int i = 0; i < g.size(); ++i) viol = std::max(viol, std::max(g[i], 0.0));
      for (int j = 0; j < h.size(); ++j) viol = std::max(viol, std::abs(h[j]));
      if (!g.allFinite() || !h.allFinite()) viol = std::numeric_limits<double>::infinity();
      r.max_violation = viol;
      r.objective = task.objective(r.x, y);
    } catch (const std::exception& e) {
      r.max_violation = std::numeric_limits<double>::infinity();
      if (r.status != ds::SolveStatus::kError) {
        r.status = ds::SolveStatus::kError;
        r.solver_message += std::string("; task evaluation at the final point failed: ") + e.what();
      }
    }
  }

  ds::OptionType spec_type(const std::string& key) const {
    for (const auto& s : options_.specs())
      if (s.name == key) return s.type;
    return ds::OptionType::kString;
  }
};

}  // namespace

DS_SOLVER_PLUGIN(IpoptSolver, "ipopt",
                 "Ipopt 3.11 interior-point NLP solver (MUMPS, L-BFGS or exact Hessian)")
