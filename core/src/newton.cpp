// Active-set Newton polish of a guess on the KKT system of P_y (see newton.hpp).
#include "diffusolve/newton.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <optional>
#include <string>

namespace ds {
namespace {

/// One point of the polish: values, and (after full()) the derivatives.
struct Point {
  Vec x, g, h, grad;
  RowMat jac;
  double f = 0.0;
  double vmax = 0.0;  ///< max(max g+, max |h|)
  double v1 = 0.0;    ///< sum g+ + sum |h|, the merit's term
  bool finite() const { return std::isfinite(f) && std::isfinite(vmax) && std::isfinite(v1); }
};

void violations(Point& p) {
  p.vmax = p.v1 = 0.0;
  for (Eigen::Index i = 0; i < p.g.size(); ++i) {
    p.vmax = std::max(p.vmax, p.g[i]);
    p.v1 += std::max(0.0, p.g[i]);
  }
  for (Eigen::Index j = 0; j < p.h.size(); ++j) {
    p.vmax = std::max(p.vmax, std::abs(p.h[j]));
    p.v1 += std::abs(p.h[j]);
  }
  if (!std::isfinite(p.v1)) p.vmax = p.v1 = std::numeric_limits<double>::infinity();
}

/// The working set and the step of one KKT solve.
struct Step {
  Vec d;                      ///< the step, size n (held variables: onto their bound)
  Vec lambda;                 ///< multipliers of `rows`
  std::vector<int> rows;      ///< constraint rows of the set (inequalities first, then m_i + j)
  double scaled = 0.0;        ///< max |d_i| / range_i
  double stationarity = 0.0;  ///< max |dL/dx_j| range_j over the free variables
};

class Polisher {
 public:
  Polisher(const Task& task, const Vec& y, const NewtonSettings& s)
      : task_(task),
        y_(y),
        s_(s),
        n_(task.num_variables()),
        mi_(task.num_inequalities()),
        me_(task.num_equalities()),
        lo_(task.lower_bounds()),
        hi_(task.upper_bounds()),
        scale_(Vec::Ones(n_)),
        active_(static_cast<std::size_t>(mi_), 0),
        held_(static_cast<std::size_t>(n_), 0) {
    for (int j = 0; j < n_; ++j) {
      const double r = hi_[j] - lo_[j];
      if (std::isfinite(r) && r > 0) scale_[j] = r;
    }
  }

  bool full(Point& p) {
    p.f = task_.objective_gradient(p.x, y_, p.grad);
    task_.constraint_jacobian(p.x, y_, p.g, p.h, p.jac);
    ++res_.evaluations;
    ++res_.jacobian_evaluations;
    violations(p);
    return p.finite() && p.grad.allFinite() && p.jac.allFinite();
  }

  bool values(Point& p) {
    p.f = task_.objective(p.x, y_);
    task_.constraints(p.x, y_, p.g, p.h);
    ++res_.evaluations;
    violations(p);
    return p.finite();
  }

  /// Solves the KKT system at p with Hessian H (dropping wrong-signed multipliers); false when
  /// no consistent set is found or the solve is not finite.
  bool solve(const Point& p, const Mat& hess, Step& st, bool estimate = false, double rho = 0) {
    std::vector<char> released(static_cast<std::size_t>(n_), 0);
    for (int pass = 0; pass < 4 * (n_ + mi_) + 16; ++pass) {
      std::vector<int> free;
      for (int j = 0; j < n_; ++j)
        if (held_[static_cast<std::size_t>(j)] == 0) free.push_back(j);
      st.rows.clear();
      for (int i = 0; i < mi_; ++i)
        if (active_[static_cast<std::size_t>(i)]) st.rows.push_back(i);
      for (int j = 0; j < me_; ++j) st.rows.push_back(mi_ + j);
      const auto nf = static_cast<Eigen::Index>(free.size());
      const auto nw = static_cast<Eigen::Index>(st.rows.size());
      Vec db = Vec::Zero(n_);
      for (int j = 0; j < n_; ++j) {
        const int hj = held_[static_cast<std::size_t>(j)];
        if (hj != 0) db[j] = (hj < 0 ? lo_[j] : hi_[j]) - p.x[j];
      }
      const Vec hdb = hess * db;
      Mat k = Mat::Zero(nf + nw, nf + nw);
      Vec rhs(nf + nw);
      const double delta = 1e-10 * std::max(1.0, hess.diagonal().cwiseAbs().maxCoeff());
      for (Eigen::Index a = 0; a < nf; ++a) {
        for (Eigen::Index b = 0; b < nf; ++b) k(a, b) = hess(free[a], free[b]);
        // The proximal term rho |J| (d_i / range_i)^2: curvature where H has none (two_car's
        // optima are not isolated), so the step stays finite and short there.
        k(a, a) += delta + rho * std::max(1.0, std::abs(p.f)) / (scale_[free[a]] * scale_[free[a]]);
        rhs[a] = -(p.grad[free[a]] + hdb[free[a]]);
      }
      for (Eigen::Index r = 0; r < nw; ++r) {
        const int row = st.rows[static_cast<std::size_t>(r)];
        const double c = row < mi_ ? p.g[row] : p.h[row - mi_];
        for (Eigen::Index a = 0; a < nf; ++a) k(nf + r, a) = k(a, nf + r) = p.jac(row, free[a]);
        // Dependent rows (more candidates than free variables) share their multiplier instead
        // of splitting it into huge opposite ones: a regularised least-squares estimate. The
        // Newton steps keep 1e-6 of it, which leaves their fixed point at the KKT point.
        const double eps = estimate ? s_.dual_regularization : 1e-6 * s_.dual_regularization;
        k(nf + r, nf + r) = -eps * std::max(1.0, p.jac.row(row).squaredNorm());
        // The estimate (H = I) asks for no step towards the rows: least-squares multipliers.
        rhs[nf + r] = estimate ? 0.0 : -(c + p.jac.row(row).dot(db));
      }
      const Vec sol = nf + nw > 0 ? Vec(k.partialPivLu().solve(rhs)) : Vec();  // all held: d = db
      if (!sol.allFinite()) return false;
      st.d = db;
      for (Eigen::Index a = 0; a < nf; ++a) st.d[free[a]] = sol[a];
      st.lambda = sol.tail(nw);
      // The most wrong-signed multiplier leaves the set, one per pass (dropping all at once
      // drops active ones whose multipliers only looked wrong beside the others), compared in
      // the objective's units: lambda_i * sum_j |dg_i/dx_j| range_j and z_j * range_j. A violated
      // inequality stays (its step goes to g = 0 whatever its multiplier says).
      Vec lag = p.grad + hess * st.d;
      for (Eigen::Index r = 0; r < nw; ++r)
        lag += st.lambda[r] * p.jac.row(st.rows[static_cast<std::size_t>(r)]).transpose();
      const double floor = -s_.multiplier_tol * std::max(1.0, std::abs(p.f));
      double worst = floor;
      int drop_row = -1, release = -1;
      for (Eigen::Index r = 0; r < nw; ++r) {
        const int row = st.rows[static_cast<std::size_t>(r)];
        if (row >= mi_ || p.g[row] > s_.feasibility_tol) continue;
        const double v = st.lambda[r] * p.jac.row(row).cwiseAbs().dot(scale_);
        if (v < worst) worst = v, drop_row = row, release = -1;
      }
      for (int j = 0; j < n_; ++j) {
        const int hj = held_[static_cast<std::size_t>(j)];
        const double v = (hj < 0 ? lag[j] : -lag[j]) * scale_[j];
        if (hj != 0 && v < worst) worst = v, release = j, drop_row = -1;
      }
      bool dropped = drop_row >= 0 || release >= 0;
      if (drop_row >= 0) active_[static_cast<std::size_t>(drop_row)] = 0;
      if (release >= 0) {
        held_[static_cast<std::size_t>(release)] = 0;
        released[static_cast<std::size_t>(release)] = 1;
      }
      // Free variables the step takes out of the box are held at that bound (not those
      // released in this call: no cycling).
      const double scaled = st.d.cwiseQuotient(scale_).cwiseAbs().maxCoeff();
      const double t = std::min(1.0, s_.max_step / std::max(scaled, 1e-300));
      if (!dropped && !estimate)
        for (int j = 0; j < n_; ++j) {
          const auto u = static_cast<std::size_t>(j);
          if (held_[u] != 0 || released[u]) continue;
          const double xn = p.x[j] + t * st.d[j];
          if (xn < lo_[j] || xn > hi_[j]) {
            held_[u] = xn < lo_[j] ? -1 : 1;
            dropped = true;
          }
        }
      if (!dropped) {
        st.scaled = scaled;
        // Stationarity at p with these multipliers, independent of H and the proximal term:
        // max over free variables of |dJ/dx_j + sum lambda_i dc_i/dx_j| * range_j.
        const Vec r = lag - hess * st.d;
        st.stationarity = 0.0;
        for (Eigen::Index a = 0; a < nf; ++a)
          st.stationarity = std::max(st.stationarity, std::abs(r[free[a]]) * scale_[free[a]]);
        return true;
      }
    }
    return false;
  }

  NewtonResult run(Vec& x) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    Point p;
    p.x = x.cwiseMax(lo_).cwiseMin(hi_);
    x = p.x;
    if (!full(p)) return finish(p, x, "the guess has a non-finite value or derivative");
    // Candidates: the inequalities a move of every variable by active_tol of its range could
    // reach (to first order); the multipliers' signs then drop those that are not active.
    for (int i = 0; i < mi_; ++i) {
      const double reach = s_.active_tol * p.jac.row(i).cwiseAbs().dot(scale_);
      active_[static_cast<std::size_t>(i)] = p.g[i] >= -reach ? 1 : 0;
    }
    for (int j = 0; j < n_; ++j) {
      const double eps = s_.active_tol * scale_[j];
      const bool at_lo = p.x[j] <= lo_[j] + eps, at_hi = p.x[j] >= hi_[j] - eps;
      held_[static_cast<std::size_t>(j)] = at_lo && at_hi ? 0 : at_lo ? -1 : at_hi ? 1 : 0;
    }
    // First multipliers: the least-squares estimate on the set (H = I in the KKT system),
    // inequalities' clipped at 0.
    Vec lam_g = Vec::Zero(mi_), lam_h = Vec::Zero(me_);
    Step st;
    if (!solve(p, Mat::Identity(n_, n_), st, true))
      return finish(p, x, "no consistent working set at the guess");
    take_multipliers(st, lam_g, lam_h);
    Mat hess;
    bool have_hess = false;
    double nu = 0.0, rho = 0.0;
    for (;;) {
      // Converged at p? Any nonsingular H tells (a vanishing step solves the KKT conditions),
      // so the last Hessian serves and a converged polish costs no extra one.
      if (have_hess && solve(p, hess, st, false, rho) && converged(p, st))
        return finish(p, x, "converged", true);
      if (res_.iterations >= s_.max_iterations) return finish(p, x, "iteration limit");
      if (s_.time_limit_s > 0 &&
          std::chrono::duration<double>(clock::now() - t0).count() > s_.time_limit_s)
        return finish(p, x, "time limit");
      task_.lagrangian_hessian(p.x, y_, 1.0, lam_g, lam_h, hess);
      ++res_.iterations;
      have_hess = true;
      if (!hess.allFinite()) return finish(p, x, "non-finite Hessian");
      if (!solve(p, hess, st, false, rho)) return finish(p, x, "no consistent working set");
      // A step longer than max_step says H lacks curvature there: more proximal weight
      // (Levenberg-Marquardt), solved again with the same Hessian.
      while (st.scaled > s_.max_step && rho < 1e6) {
        rho = std::max(10 * rho, 1e-6);
        if (!solve(p, hess, st, false, rho)) return finish(p, x, "no consistent working set");
      }
      take_multipliers(st, lam_g, lam_h);
      if (converged(p, st)) return finish(p, x, "converged", true);
      // Line search on the l1 merit J + nu V (or halving V).
      nu = std::max(nu, 1.5 * (st.lambda.size() ? st.lambda.cwiseAbs().maxCoeff() : 0.0));
      const double phi = p.f + nu * p.v1;
      Point q;
      bool accepted = false;
      // A good guess needs no long step: longer ones start at max_step (scaled).
      double t = std::min(1.0, s_.max_step / std::max(st.scaled, 1e-300));
      for (int k = 0; k <= 8 && !accepted; ++k, t *= 0.5) {
        q.x = (p.x + t * st.d).cwiseMax(lo_).cwiseMin(hi_);
        if (!values(q)) continue;
        // Near convergence the merit's change is rounding: a small full step is taken.
        accepted = q.f + nu * q.v1 < phi || (q.v1 < 0.5 * p.v1 && p.vmax > s_.feasibility_tol) ||
                   (k == 0 && t == 1.0 && st.scaled <= 1e-6);
      }
      if (!accepted) return finish(p, x, "line search failed");
      if (!full(q)) return finish(p, x, "non-finite derivative after a step");
      if (t == 1.0) rho = rho > 1e-6 ? rho / 10 : 0.0;  // a full step: towards plain Newton
      // The set grows by what the step violated and the bounds it reached.
      for (int i = 0; i < mi_; ++i)
        if (q.g[i] > s_.feasibility_tol) active_[static_cast<std::size_t>(i)] = 1;
      for (int j = 0; j < n_; ++j) {
        const double eps = 1e-12 * scale_[j];
        if (q.x[j] <= lo_[j] + eps && st.d[j] < 0) held_[static_cast<std::size_t>(j)] = -1;
        if (q.x[j] >= hi_[j] - eps && st.d[j] > 0) held_[static_cast<std::size_t>(j)] = 1;
      }
      p = std::move(q);
    }
  }

 private:
  /// Feasible to feasibility_tol and stationary to stationarity_tol (relative to max(1, |J|)),
  /// every multiplier of the set of the right sign (solve() ensures that).
  bool converged(const Point& p, const Step& st) const {
    return p.vmax <= s_.feasibility_tol &&
           st.stationarity <= s_.stationarity_tol * std::max(1.0, std::abs(p.f));
  }

  void take_multipliers(const Step& st, Vec& lam_g, Vec& lam_h) const {
    lam_g.setZero();
    lam_h.setZero();
    for (std::size_t r = 0; r < st.rows.size(); ++r) {
      const int row = st.rows[r];
      const double l = st.lambda[static_cast<Eigen::Index>(r)];
      if (row < mi_)
        lam_g[row] = std::max(0.0, l);
      else
        lam_h[row - mi_] = l;
    }
  }

  NewtonResult finish(const Point& p, Vec& x, const char* why, bool converged = false) {
    x = p.x;
    res_.converged = converged;
    res_.objective = p.f;
    res_.max_violation = p.vmax;
    res_.active_inequalities =
        static_cast<int>(std::count(active_.begin(), active_.end(), static_cast<char>(1)));
    res_.message = why;
    return res_;
  }

  const Task& task_;
  const Vec& y_;
  const NewtonSettings& s_;
  const int n_, mi_, me_;
  const Vec lo_, hi_;
  Vec scale_;
  std::vector<char> active_;  ///< per inequality: in the working set
  std::vector<int> held_;     ///< per variable: -1 held at lower, +1 at upper, 0 free
  NewtonResult res_;
};

}  // namespace

NewtonResult newton_polish(const Task& task, const Vec& y, Vec& x, const NewtonSettings& settings) {
  if (!task.has_lagrangian_hessian())
    throw InvalidInput("newton polish: task '" + task.name() +
                       "' has no exact Lagrangian Hessian (has_lagrangian_hessian() is false)");
  check_point(task, x, "newton polish");
  return Polisher(task, y, settings).run(x);
}

std::vector<OptionSpec> newton_options() {
  return {{"newton",
           OptionType::kString,
           "off",
           "first: polish every guess with active-set Newton steps on the KKT system with the "
           "task's exact Hessian (diffusolve/newton.hpp) and run this solver only where the "
           "polish does not converge, from the original guess (the polish's steps counted in "
           "the solve's iterations); off: never",
           {"off", "first"}},
          {"newton_iterations",
           OptionType::kInt,
           "10",
           "newton=first: Newton steps (Hessians) at most before the solver takes over",
           {},
           1,
           1000},
          {"newton_active_tol",
           OptionType::kDouble,
           "0.02",
           "newton=first: the working set at the guess: the bounds within this share of their "
           "variable's range, and the inequalities a move of every variable by this share of "
           "its range could reach (to first order); the multipliers' signs drop the inactive "
           "ones",
           {},
           0,
           1}};
}

std::optional<SolveResult> newton_first_solve(const Task& task, const Vec& y, const Vec& x0,
                                              const NewtonSettings& settings,
                                              NewtonResult& polish) {
  const auto t0 = std::chrono::steady_clock::now();
  polish = NewtonResult{};
  if (!task.has_lagrangian_hessian()) {
    polish.message = "skipped: the task has no exact Hessian";
    return std::nullopt;
  }
  Vec x = x0;
  try {
    polish = newton_polish(task, y, x, settings);
  } catch (const std::exception& e) {
    polish.converged = false;
    polish.message = std::string("stopped by the task: ") + e.what();
  }
  if (!polish.converged) return std::nullopt;
  SolveResult r;
  r.status = SolveStatus::kConverged;
  r.x = x;
  r.objective = polish.objective;
  r.max_violation = polish.max_violation;
  r.iterations = polish.iterations;
  r.evaluations = polish.evaluations;
  r.jacobian_evaluations = polish.jacobian_evaluations;
  r.solver_message = "newton polish converged in " + std::to_string(polish.iterations) +
                     " step(s), " + std::to_string(polish.active_inequalities) +
                     " active inequalities";
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

void add_polish(SolveResult& r, const NewtonResult& polish) {
  r.iterations += polish.iterations;
  r.evaluations += polish.evaluations;
  r.jacobian_evaluations += polish.jacobian_evaluations;
  r.solver_message += " (after a newton polish that did not converge: " + polish.message + ", " +
                      std::to_string(polish.iterations) + " step(s))";
}

bool newton_first(const OptionSet& options) {
  return options.get_string("newton") == "first";
}

NewtonSettings newton_settings(const OptionSet& options, double feasibility_tol,
                               double time_limit_s) {
  NewtonSettings s;
  s.max_iterations = static_cast<int>(options.get_int("newton_iterations"));
  s.active_tol = options.get_double("newton_active_tol");
  s.feasibility_tol = feasibility_tol;
  s.time_limit_s = time_limit_s;
  return s;
}

}  // namespace ds
