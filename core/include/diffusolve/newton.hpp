// diffusolve/newton.hpp — a Newton polish of a good guess: active-set Newton steps on the KKT
// system of P_y with the task's exact Lagrangian Hessian, for guesses already near a local
// optimum (a learned generator's, a lookup's, a perturbed optimum). From there the solvers'
// own methods spend most of their iterations rebuilding what Newton has at once: SLSQP its BFGS
// matrix from the identity, Ipopt its barrier path (issue 41).
//
// One step, at x with the working set W (every equality, the inequalities taken as active) and
// the variables held at a bound B:
//   [ H_FF + delta I   A_WF^T ] [ d_F ]     [ grad J_F ]
//   [ A_WF              0     ] [ lam ] = - [ c_W      ]      F = the free variables,
// H = the task's lagrangian_hessian at the current multipliers (sigma 1), A the constraint
// Jacobian. The most wrong-signed multiplier (an inequality's or a held bound's) leaves the set
// and the system is solved again with the same H, one at a time; inequalities violated after a
// step, and variables a step takes out of the box, join it. Where H lacks curvature (a step
// longer than max_step of the ranges) a proximal term rho |J| sum (d_i / range_i)^2 is added and
// raised tenfold until the step is short (Levenberg-Marquardt), lowered after full steps. The
// step is halved (up to 8 times) until the l1 merit J + nu V decreases or the violation V
// halves; none accepted ends the polish, unconverged. Converged: max violation <=
// feasibility_tol, stationarity max_j |dL/dx_j| range_j <= stationarity_tol max(1, |J|) over
// the free variables (whatever H and rho), every multiplier of the set of the right sign. The
// point is not trusted beyond that: the framework's verify() checks every solution as it checks
// any solver's.
//
// The solver plugins' option `newton` (slsqp, ipopt): `first` polishes every guess first and
// runs the solver itself only when the polish does not converge (from the original guess;
// the polish's iterations are counted in the solve's).
//
// Example:
//   ds::Vec x = guess;
//   ds::NewtonResult r = ds::newton_polish(task, y, x, ds::NewtonSettings{});
//   if (r.converged) { /* x is a KKT point to r.max_violation, r.iterations Hessians */ }
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/types.hpp"

namespace ds {

struct NewtonSettings {
  int max_iterations = 10;   ///< Newton steps (Hessian evaluations) at most
  double active_tol = 0.02;  ///< the working set at the guess: bounds within this share
                             ///< of the range, inequalities with g_i >= -active_tol *
                             ///< sum_j |dg_i/dx_j| range_j
  double max_step = 0.1;     ///< a step longer than this share of the ranges starts shortened
  double dual_regularization = 1e-8;  ///< -eps |a_i|^2 on the constraint diagonal of the
                                      ///< multiplier estimate (1e-6 of it in the steps)
  double feasibility_tol = 1e-8;      ///< max(max g+, max |h|) at convergence (task units)
  double stationarity_tol = 1e-7;     ///< max_j |dL/dx_j| range_j <= this max(1, |J|) at
                                      ///< convergence (free variables)
  double multiplier_tol = 1e-10;      ///< a multiplier below -multiplier_tol has the wrong sign
  double time_limit_s = 0.0;          ///< wall-time limit (0: none)
};

struct NewtonResult {
  bool converged = false;
  int iterations = 0;            ///< Newton steps taken (each one Hessian)
  int evaluations = 0;           ///< objective evaluations (line-search trials included)
  int jacobian_evaluations = 0;  ///< constraint Jacobians
  double objective = 0.0;        ///< J at the returned x
  double max_violation = 0.0;    ///< max(max g+, max |h|) at the returned x
  int active_inequalities = 0;   ///< inequalities in the final set
  std::string message;           ///< why it stopped
};

/// Polishes x (size n; clipped to the task's box first) by at most settings.max_iterations
/// Newton steps at condition y. Needs task.has_lagrangian_hessian() (InvalidInput otherwise).
/// Throws whatever the task throws; a non-finite value or step ends the polish unconverged.
NewtonResult newton_polish(const Task& task, const Vec& y, Vec& x, const NewtonSettings& settings);

/// The solver plugins' options of the polish: "newton" (off | first), "newton_iterations",
/// "newton_active_tol"; one definition for every solver that offers it.
std::vector<OptionSpec> newton_options();
/// True when the options ask for the polish first ("newton=first").
bool newton_first(const OptionSet& options);
/// The settings those options give (feasibility_tol: the solver's own, passed in).
NewtonSettings newton_settings(const OptionSet& options, double feasibility_tol,
                               double time_limit_s);

/// A solver's newton=first: polishes x0 and returns the solve's result (kConverged, the polish's
/// counts, "newton polish converged ...") when the polish converged; otherwise nothing, with
/// `polish` saying why (a task without an exact Hessian or a polish that threw included) for
/// add_polish(). Never throws for what the task throws.
std::optional<SolveResult> newton_first_solve(const Task& task, const Vec& y, const Vec& x0,
                                              const NewtonSettings& settings, NewtonResult& polish);
/// Adds an unconverged polish's iterations and evaluations to the solver's result, and says in
/// its message that the polish ran first.
void add_polish(SolveResult& r, const NewtonResult& polish);

}  // namespace ds
