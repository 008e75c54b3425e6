// slsqp — diffusolve solver plugin wrapping NLopt 2.7's LD_SLSQP (Kraft's sequential least
// squares quadratic programming, dense, quasi-Newton BFGS Hessian).
//
// Solves P_y of a ds::Task: box bounds from the task, the objective with its exact gradient, the
// inequalities g <= 0 as one vector ("m") constraint and the equalities h = 0 as another (only
// when the task has any). NLopt's m-constraint gradient layout is m x n row-major, the same as
// the task's RowMat Jacobian, whose g rows come first. One task.constraint_jacobian call per point
// serves both constraint callbacks (cached per x).
//
// NLopt 2.7.1 SLSQP bug: it returns XTOL_REACHED / FTOL_REACHED (success codes) at points that
// violate the constraints. This plugin never trusts the status alone: after a success code it
// checks max(max g+, max |h|) <= feasibility_tol itself, restarts from the final point up to
// `restarts` times if that fails, and reports kInfeasible (never kConverged) if it still fails.
// Each restart first runs a feasibility phase (SLSQP with J = 0; option restart_phase), from
// the final point, and from the second restart on from the final point pulled halfway to the
// centre of the box: restarting the same problem from the same point mostly reproduces the
// same false convergence (cr3bp: 140 of 600 cdm guesses ended at |u| up to sqrt(3) on every
// segment, the box corners, with 2 plain restarts).
//
// NLopt does not expose SLSQP's major iterations, so SolveResult::iterations counts objective
// evaluations (the same number as SolveResult::evaluations), summed over restarts.
//
// Exceptions thrown by the task inside a callback stop NLopt (nlopt::forced_stop) and the solve
// reports kError with the task's message. thread_safe(): NLopt keeps all state in the nlopt::opt
// object, which lives inside solve().
//
// Size: SLSQP is dense (O(n^2) workspace, O(n^3) per QP). Tasks with more than max_variables
// (default 1000) variables are refused up front with kError and a message saying so and naming
// ipopt; `dsrun info --solver slsqp` shows the limit. A refusal, not a warning: at n = 5,000 the
// workspace alone is ~1 GB (NLopt's len_w, m = 4,000), and a worker killed by its memory or time
// cut-off explains nothing.
//
// Options (see plugins/solvers/README.md): ftol_rel, xtol_rel, maxeval, constraint_tol, scaling,
// feasibility_tol, restarts, restart_phase, max_variables, profile (auto|cold|warm: warm sets
// ftol_rel and xtol_rel to 1e-8, measured on two_car's warm-start curve: fewer evaluations to the
// same optima; auto = warm when ctx.hint == kNearOptimal). Explicitly set options override the
// profile. newton, newton_iterations, newton_active_tol: the Newton polish first
// (diffusolve/newton.hpp; off by default). Its wall time comes before SLSQP's own time limit.
//
// Example:
//   auto slsqp = ds::load_solver("slsqp");
//   slsqp->set_option("maxeval", "500");
//   ds::SolveResult r = slsqp->solve(task, y, x0, ds::SolveContext{});
#include <nlopt.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <exception>
#include <limits>
#include <new>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "diffusolve/newton.hpp"
#include "diffusolve/plugin.hpp"
#include "diffusolve/solver.hpp"

namespace {

const char* result_name(nlopt::result r) {
  switch (r) {
    case nlopt::FAILURE:
      return "FAILURE";
    case nlopt::INVALID_ARGS:
      return "INVALID_ARGS";
    case nlopt::OUT_OF_MEMORY:
      return "OUT_OF_MEMORY";
    case nlopt::ROUNDOFF_LIMITED:
      return "ROUNDOFF_LIMITED";
    case nlopt::FORCED_STOP:
      return "FORCED_STOP";
    case nlopt::SUCCESS:
      return "SUCCESS";
    case nlopt::STOPVAL_REACHED:
      return "STOPVAL_REACHED";
    case nlopt::FTOL_REACHED:
      return "FTOL_REACHED";
    case nlopt::XTOL_REACHED:
      return "XTOL_REACHED";
    case nlopt::MAXEVAL_REACHED:
      return "MAXEVAL_REACHED";
    case nlopt::MAXTIME_REACHED:
      return "MAXTIME_REACHED";
    default:
      return "UNKNOWN";
  }
}

bool is_success(nlopt::result r) {
  return r == nlopt::SUCCESS || r == nlopt::STOPVAL_REACHED || r == nlopt::FTOL_REACHED ||
         r == nlopt::XTOL_REACHED;
}

/// Per-solve evaluation state shared by the NLopt callbacks.
/// CPU seconds of the calling thread: the time limit counts CPU time, as Ipopt's max_cpu_time
/// does, so a solve that a loaded machine leaves waiting is not cut off for it.
double thread_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Problem {
  Problem(const ds::Task& t, const ds::Vec& cond)
      : task(t), y(cond), n(t.num_variables()), mi(t.num_inequalities()), me(t.num_equalities()) {}

  const ds::Task& task;
  const ds::Vec& y;
  int n, mi, me;
  int evaluations = 0;
  int jacobian_evaluations = 0;  // constraint Jacobians computed (NLopt asked for gradients)
  std::string error;             // first task exception, if any
  double cpu_deadline = 0.0;     // thread_cpu_seconds() at which the run stops (0: none)
  bool out_of_time = false;      // the run stopped at cpu_deadline

  // Called at every objective evaluation (NLopt's own maxtime counts wall-clock time).
  void check_time() {
    if (cpu_deadline > 0 && thread_cpu_seconds() > cpu_deadline) {
      out_of_time = true;
      throw nlopt::forced_stop();
    }
  }

  // Constraint cache (values and, when computed, the Jacobian) at cx.
  std::vector<double> cx;
  bool have_values = false, have_jac = false;
  ds::Vec g, h;
  ds::RowMat jac;

  // Variable scaling (option scaling=box): NLopt works on z with x = off + scl * z.
  ds::Vec off, scl;

  ds::Vec map(const double* z) const {
    return off + scl.cwiseProduct(Eigen::Map<const ds::Vec>(z, n));
  }

  [[noreturn]] void fail(const char* what, const std::string& message) {
    if (error.empty()) error = std::string("task evaluation failed in ") + what + ": " + message;
    throw nlopt::forced_stop();
  }

  template <class F>
  void guard(const char* what, F&& f) {
    try {
      f();
    } catch (const nlopt::forced_stop&) {
      throw;
    } catch (const std::exception& e) {
      fail(what, e.what());
    } catch (...) {
      fail(what, "unknown exception");
    }
  }

  void update_constraints(const double* x, bool need_jac) {
    const bool same = !cx.empty() && std::memcmp(x, cx.data(), sizeof(double) * n) == 0;
    if (same && have_values && (have_jac || !need_jac)) return;
    have_values = have_jac = false;
    cx.assign(x, x + n);
    const ds::Vec xv = map(x);
    if (need_jac) {
      ++jacobian_evaluations;
      guard("constraint_jacobian", [&] { task.constraint_jacobian(xv, y, g, h, jac); });
      if (jac.rows() != mi + me || jac.cols() != n)
        fail("constraint_jacobian", "Jacobian has the wrong size");
      have_jac = true;
    } else {
      guard("constraints", [&] { task.constraints(xv, y, g, h); });
    }
    if (g.size() != mi || h.size() != me) fail("constraints", "g or h has the wrong size");
    have_values = true;
  }
};

// The feasibility phase's objective: J = 0 (counted as an evaluation like the real one).
double zero_objective_cb(unsigned n, const double*, double* grad, void* data) {
  static_cast<Problem*>(data)->check_time();
  ++static_cast<Problem*>(data)->evaluations;
  if (grad) std::fill(grad, grad + n, 0.0);
  return 0.0;
}

double objective_cb(unsigned n, const double* x, double* grad, void* data) {
  auto& p = *static_cast<Problem*>(data);
  p.check_time();
  ++p.evaluations;
  double f = 0.0;
  p.guard(grad ? "objective_gradient" : "objective", [&] {
    const ds::Vec xv = p.map(x);
    if (grad) {
      ds::Vec gr;
      f = p.task.objective_gradient(xv, p.y, gr);
      if (gr.size() != static_cast<int>(n)) throw ds::InvalidInput("gradient has the wrong size");
      for (unsigned i = 0; i < n; ++i) grad[i] = gr[i] * p.scl[i];
    } else {
      f = p.task.objective(xv, p.y);
    }
  });
  return f;
}

// NLopt mconstraint callback for the rows [first, first + m) of c = [g; h]: values from
// `values`, gradients (m x n, row-major) from the cached Jacobian.
void constraint_rows(Problem& p, const ds::Vec& values, int first, unsigned m, double* result,
                     unsigned n, double* grad) {
  for (unsigned i = 0; i < m; ++i) result[i] = values[i];
  if (grad)
    for (unsigned i = 0; i < m; ++i)
      for (unsigned j = 0; j < n; ++j) grad[i * n + j] = p.jac(first + i, j) * p.scl[j];
}

void inequality_cb(unsigned m, double* result, unsigned n, const double* x, double* grad,
                   void* data) {
  auto& p = *static_cast<Problem*>(data);
  p.update_constraints(x, grad != nullptr);
  constraint_rows(p, p.g, 0, m, result, n, grad);
}

void equality_cb(unsigned m, double* result, unsigned n, const double* x, double* grad,
                 void* data) {
  auto& p = *static_cast<Problem*>(data);
  p.update_constraints(x, grad != nullptr);
  constraint_rows(p, p.h, p.mi, m, result, n, grad);
}

// The option table: one entry per option (data; its length is the number of options).
std::vector<ds::OptionSpec> slsqp_specs() {
  using T = ds::OptionType;
  const double big = 1e300;
  std::vector<ds::OptionSpec> specs{
      {"ftol_rel",
       T::kDouble,
       "1e-10",
       "stop when the objective changes by less than this, relative (profile warm: 1e-8)",
       {},
       0,
       big},
      {"xtol_rel",
       T::kDouble,
       "1e-10",
       "stop when x changes by less than this, relative (profile warm: 1e-8)",
       {},
       0,
       big},
      {"maxeval",
       T::kInt,
       "3000",
       "maximum number of objective evaluations, over all restarts (-> kIterationLimit)",
       {},
       1,
       2147483647.0},
      {"constraint_tol",
       T::kDouble,
       "1e-8",
       "NLopt's tolerance on each constraint (g <= tol, |h| <= tol)",
       {},
       0,
       big},
      {"feasibility_tol",
       T::kDouble,
       "1e-6",
       "the plugin's own check after NLopt reports success: max(g+, |h|) <= feasibility_tol, "
       "otherwise restart or report kInfeasible",
       {},
       0,
       big},
      {"restarts",
       T::kInt,
       "2",
       "restarts from the final point when NLopt reports success at an infeasible point",
       {},
       0,
       1000},
      {"scaling",
       T::kString,
       "none",
       "none: NLopt sees x as it is; box: every variable with finite bounds is mapped to [0, 1] "
       "by its bounds (SLSQP has no scaling of its own; tolerances then apply to the scaled "
       "variables)",
       {"none", "box"}},
      {"restart_phase",
       T::kString,
       "feasibility",
       "what a restart after a false convergence (success code at an infeasible point) does "
       "first: feasibility = one SLSQP run with J = 0 (it only restores the constraints) from "
       "the final point, from the second restart on from the final point pulled halfway to the "
       "centre of the box, then the real problem from there; none = the real problem again "
       "from the final point",
       {"feasibility", "none"}},
      {"max_variables",
       T::kInt,
       "1000",
       "largest task (number of variables n) slsqp accepts; larger tasks are refused with "
       "kError and a message, before any work. SLSQP is dense (O(n^2) memory: NLopt's "
       "workspace alone is ~80 MB at n = 1,000 with m = 500 rows, ~1 GB at n = 5,000 with "
       "m = 4,000; O(n^3) time per iteration): use ipopt for large sparse tasks. 0 = no limit",
       {},
       0,
       2147483647.0},
      {"profile",
       T::kString,
       "auto",
       "cold: the values above; warm: ftol_rel = xtol_rel = 1e-8; auto: warm when the start "
       "hint is near-optimal, else cold. Explicitly set options override the profile",
       {"auto", "cold", "warm"}},
  };
  for (ds::OptionSpec& o : ds::newton_options()) specs.push_back(std::move(o));
  return specs;
}

class SlsqpSolver final : public ds::Solver {
 public:
  SlsqpSolver() { options_ = ds::OptionSet(slsqp_specs()); }

  std::string name() const override { return "slsqp"; }
  bool thread_safe() const override { return true; }

  ds::SolveResult solve(const ds::Task& task, const ds::Vec& y, const ds::Vec& x0,
                        const ds::SolveContext& ctx) const override {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const double cpu0 = thread_cpu_seconds();
    const auto elapsed = [&] { return std::chrono::duration<double>(clock::now() - t0).count(); };
    ds::check_point(task, x0, "initial guess");
    task.check_condition(y);
    const long long max_variables = options_.get_int("max_variables");
    if (max_variables > 0 && task.num_variables() > max_variables) {
      ds::SolveResult refused = refusal(task, x0, max_variables);
      refused.wall_time_s = elapsed();
      return refused;
    }
    const Settings st = settings(ctx);
    // newton=first: a converged polish is the solve; otherwise SLSQP from the guess.
    ds::NewtonResult polish;
    const bool newton = ds::newton_first(options_);
    if (newton) {
      if (std::optional<ds::SolveResult> pr = ds::newton_first_solve(
              task, y, x0, ds::newton_settings(options_, st.feasibility_tol, ctx.time_limit_s),
              polish)) {
        pr->wall_time_s = elapsed();
        return *pr;
      }
    }
    Session ses(task, y, x0, st, ctx, cpu0, options_.get_string("scaling") == "box");
    int restarts_done = 0, feasibility_phases = 0;
    double violation = std::numeric_limits<double>::infinity();
    for (long long attempt = 0;; ++attempt) {
      // A restart after a false convergence: first the feasibility phase (restart_phase).
      if (attempt > 0 && st.feasibility_restart) {
        // The first restart's phase starts at the false convergence itself; later ones at that
        // point pulled halfway to the centre of the box: SLSQP stalls at such points (often box
        // corners), and restarting there mostly reproduces the stall (bench/slsqp_restarts.sh;
        // pulling on every restart measured no better than this).
        if (attempt > 1) ses.pull_to_centre();
        if (!ses.run(true) || !ses.p.error.empty()) break;
        ++feasibility_phases;
      }
      if (!ses.run(false) || !ses.p.error.empty()) break;
      violation = max_violation(task, y, ses.x, &ses.message);
      if (!is_success(ses.code) || violation <= st.feasibility_tol || attempt >= st.restarts) break;
      ++restarts_done;
    }

    const int n = task.num_variables();
    ds::SolveResult r;
    r.x = Eigen::Map<const ds::Vec>(ses.x.data(), n);
    r.solver_code = static_cast<int>(ses.code);
    r.evaluations = ses.p.evaluations;
    r.jacobian_evaluations = ses.p.jacobian_evaluations;
    r.iterations = ses.p.evaluations;
    std::ostringstream os;
    os << result_name(ses.code);
    if (!ses.p.error.empty()) {
      r.status = ds::SolveStatus::kError;
      os << ": " << ses.p.error;
    } else {
      violation = max_violation(task, y, ses.x, &ses.message);
      r.status = status_of(ses.code, violation, st.feasibility_tol, ses.message);
      if (r.status == ds::SolveStatus::kInfeasible)
        os << " at an infeasible point (max violation " << violation << " > feasibility_tol "
           << st.feasibility_tol << " after " << restarts_done
           << " restart(s)); treated as infeasible";
      if (!ses.message.empty()) os << ": " << ses.message;
      if (restarts_done > 0 && r.status == ds::SolveStatus::kConverged)
        os << " (after " << restarts_done << " restart(s), " << feasibility_phases
           << " with a feasibility phase)";
    }
    r.solver_message = os.str();
    r.max_violation = violation;
    try {
      r.objective = task.objective(r.x, y);
    } catch (const std::exception& e) {
      r.objective = std::numeric_limits<double>::quiet_NaN();
      if (r.status != ds::SolveStatus::kError) {
        r.status = ds::SolveStatus::kError;
        r.solver_message += std::string("; objective at the final point failed: ") + e.what();
      }
    }
    if (newton) ds::add_polish(r, polish);
    r.wall_time_s = elapsed();
    return r;
  }

 private:
  /// The options of one solve, the profile applied (warm: ftol_rel = xtol_rel = 1e-8 unless set).
  struct Settings {
    double ftol_rel = 0, xtol_rel = 0, constraint_tol = 0, feasibility_tol = 0;
    long long maxeval = 0, restarts = 0;
    bool feasibility_restart = false;
  };
  Settings settings(const ds::SolveContext& ctx) const {
    const std::string profile = options_.get_string("profile");
    const bool warm =
        profile == "warm" || (profile == "auto" && ctx.hint == ds::StartHint::kNearOptimal);
    const auto value = [&](const char* name, double warm_value) {
      return warm && !options_.is_set(name) ? warm_value : options_.get_double(name);
    };
    Settings st;
    st.ftol_rel = value("ftol_rel", 1e-8);
    st.xtol_rel = value("xtol_rel", 1e-8);
    st.maxeval = options_.get_int("maxeval");
    st.constraint_tol = options_.get_double("constraint_tol");
    st.feasibility_tol = options_.get_double("feasibility_tol");
    st.restarts = options_.get_int("restarts");
    st.feasibility_restart = options_.get_string("restart_phase") == "feasibility";
    return st;
  }

  /// Refused, not warned: SLSQP's workspace is O(n^2) doubles and each QP costs O(n^3) (NLopt's
  /// workspace formula: ~1 GB at n = 5,000, m = 4,000); a worker that runs into its memory or
  /// time cut-off explains nothing.
  static ds::SolveResult refusal(const ds::Task& task, const ds::Vec& x0, long long max_variables) {
    ds::SolveResult refused;
    refused.status = ds::SolveStatus::kError;
    refused.x = x0.cwiseMax(task.lower_bounds()).cwiseMin(task.upper_bounds());
    refused.solver_message =
        "slsqp refuses task '" + task.name() +
        "' with n = " + std::to_string(task.num_variables()) +
        " variables: above max_variables = " + std::to_string(max_variables) +
        " (SLSQP is dense: O(n^2) memory, O(n^3) time per iteration); use ipopt, which takes "
        "the sparse Jacobian and Hessian, or raise --solver-opt max_variables=N";
    return refused;
  }

  /// One solve's NLopt state: the problem in NLopt's variables, the current point x (in the
  /// task's units, updated by every run), the last run's result code and message.
  struct Session {
    Session(const ds::Task& task, const ds::Vec& y, const ds::Vec& x0, const Settings& s,
            const ds::SolveContext& c, double cpu_start, bool box_scaling)
        : st(s),
          ctx(c),
          cpu0(cpu_start),
          p(task, y),
          lo(task.lower_bounds()),
          hi(task.upper_bounds()),
          n(task.num_variables()),
          x(static_cast<std::size_t>(n)) {
      for (int i = 0; i < n; ++i) x[i] = std::clamp(x0[i], lo[i], hi[i]);
      // NLopt's view of the variables: x itself, or each variable with finite bounds mapped to
      // [0, 1] (scaling=box).
      p.off = ds::Vec::Zero(n);
      p.scl = ds::Vec::Ones(n);
      if (box_scaling)
        for (int i = 0; i < n; ++i)
          if (std::isfinite(lo[i]) && std::isfinite(hi[i]) && hi[i] > lo[i]) {
            p.off[i] = lo[i];
            p.scl[i] = hi[i] - lo[i];
          }
      zlo = (lo - p.off).cwiseQuotient(p.scl);
      zhi = (hi - p.off).cwiseQuotient(p.scl);
    }

    /// x pulled halfway to the centre of the box.
    void pull_to_centre() {
      for (int i = 0; i < n; ++i) x[i] = 0.5 * (x[i] + 0.5 * (lo[i] + hi[i]));
    }

    /// One NLopt run from x (updated in place). zero_objective: the feasibility phase, which
    /// minimises nothing (J = 0) under the same constraints, so SLSQP only restores
    /// feasibility. Returns false when the budget or the time is spent before it could start.
    bool run(bool zero_objective) {
      const long long budget = st.maxeval - p.evaluations;
      if (budget <= 0) {
        code = nlopt::MAXEVAL_REACHED;
        return false;
      }
      double remaining_time = 0.0;
      if (ctx.time_limit_s > 0) {
        remaining_time = ctx.time_limit_s - (thread_cpu_seconds() - cpu0);
        if (remaining_time <= 0) {
          code = nlopt::MAXTIME_REACHED;
          return false;
        }
      }
      message.clear();
      std::vector<double> x_run(n);
      for (int i = 0; i < n; ++i)
        x_run[i] = std::clamp((x[i] - p.off[i]) / p.scl[i], zlo[i], zhi[i]);
      try {
        code = optimize(zero_objective, budget, remaining_time, x_run);
      } catch (const nlopt::roundoff_limited&) {
        code = nlopt::ROUNDOFF_LIMITED;
      } catch (const nlopt::forced_stop&) {
        code = p.out_of_time ? nlopt::MAXTIME_REACHED : nlopt::FORCED_STOP;
      } catch (const std::bad_alloc&) {
        code = nlopt::OUT_OF_MEMORY;
      } catch (const std::invalid_argument& e) {
        code = nlopt::INVALID_ARGS;
        message = e.what();
      } catch (const std::exception& e) {
        code = nlopt::FAILURE;
        message = e.what();
      }
      // NLopt leaves the best point it found in x_run, also when it throws.
      if (static_cast<int>(x_run.size()) == n) {
        const ds::Vec xv = p.map(x_run.data());
        for (int i = 0; i < n; ++i) x[i] = std::clamp(xv[i], lo[i], hi[i]);
      }
      return true;
    }

    nlopt::result optimize(bool zero_objective, long long budget, double remaining_time,
                           std::vector<double>& x_run) {
      const int mi = p.mi, me = p.me;
      nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(n));
      opt.set_lower_bounds(std::vector<double>(zlo.data(), zlo.data() + n));
      opt.set_upper_bounds(std::vector<double>(zhi.data(), zhi.data() + n));
      opt.set_min_objective(zero_objective ? &zero_objective_cb : &objective_cb, &p);
      if (mi > 0)
        opt.add_inequality_mconstraint(&inequality_cb, &p,
                                       std::vector<double>(mi, st.constraint_tol));
      if (me > 0)
        opt.add_equality_mconstraint(&equality_cb, &p, std::vector<double>(me, st.constraint_tol));
      // J = 0 never changes: the feasibility phase stops on x (or on SLSQP's own test).
      opt.set_ftol_rel(zero_objective ? 0.0 : st.ftol_rel);
      opt.set_xtol_rel(st.xtol_rel);
      opt.set_maxeval(static_cast<int>(std::min<long long>(budget, 2147483647LL)));
      p.cpu_deadline = remaining_time > 0 ? thread_cpu_seconds() + remaining_time : 0.0;
      p.out_of_time = false;
      double f = 0.0;
      return opt.optimize(x_run, f);
    }

    const Settings& st;
    const ds::SolveContext& ctx;
    double cpu0;
    Problem p;
    ds::Vec lo, hi, zlo, zhi;
    int n;
    std::vector<double> x;
    nlopt::result code = nlopt::FAILURE;
    std::string message;
  };

  /// The status of a solve that raised no task error: NLopt's code, and for a success code the
  /// feasibility post-check (NLopt 2.7.1's SLSQP claims convergence at infeasible points).
  static ds::SolveStatus status_of(nlopt::result code, double violation, double feasibility_tol,
                                   const std::string& message) {
    switch (code) {
      case nlopt::SUCCESS:
      case nlopt::STOPVAL_REACHED:
      case nlopt::FTOL_REACHED:
      case nlopt::XTOL_REACHED:
        return violation <= feasibility_tol ? ds::SolveStatus::kConverged
                                            : ds::SolveStatus::kInfeasible;
      case nlopt::MAXEVAL_REACHED:
        return ds::SolveStatus::kIterationLimit;
      case nlopt::MAXTIME_REACHED:
        return ds::SolveStatus::kTimeLimit;
      case nlopt::ROUNDOFF_LIMITED:
        return ds::SolveStatus::kNumericalError;
      case nlopt::FAILURE:
        // NLopt 2.7.1's SLSQP reports its own iteration cap (set to maxeval) as a generic
        // failure with this text: it is the iteration limit.
        return message.find("more than iter SQP iterations") != std::string::npos
                   ? ds::SolveStatus::kIterationLimit
                   : ds::SolveStatus::kError;
      default:
        return ds::SolveStatus::kError;
    }
  }

  /// max(max g+, max |h|) at x; infinity when not finite or when the task throws (message set).
  static double max_violation(const ds::Task& task, const ds::Vec& y, const std::vector<double>& x,
                              std::string* message) {
    try {
      ds::Vec g, h;
      task.constraints(Eigen::Map<const ds::Vec>(x.data(), static_cast<int>(x.size())), y, g, h);
      if (!g.allFinite() || !h.allFinite()) return std::numeric_limits<double>::infinity();
      double v = 0.0;
      for (int i = 0; i < g.size(); ++i) v = std::max(v, g[i]);
      for (int j = 0; j < h.size(); ++j) v = std::max(v, std::abs(h[j]));
      return v;
    } catch (const std::exception& e) {
      if (message) *message = std::string("constraints at the final point failed: ") + e.what();
      return std::numeric_limits<double>::infinity();
    }
  }
};

}  // namespace

DS_SOLVER_PLUGIN(SlsqpSolver, "slsqp",
                 "NLopt 2.7 SLSQP (dense sequential quadratic programming, feasibility post-check; "
                 "refuses tasks above max_variables = 1000 variables by default)")
