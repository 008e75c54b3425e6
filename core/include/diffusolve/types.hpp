// diffusolve/types.hpp — value types shared by tasks, solvers, generators and the pipeline.
//
// Everything here is plain data: vectors are Eigen::VectorXd (units are the task's own, see the
// task's documentation), times are wall-clock seconds.
//
// Example:
//   ds::SolveResult r = solver.solve(task, y, x0, ds::SolveContext{});
//   if (r.status == ds::SolveStatus::kConverged) { use(r.x, r.objective); }
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ds {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;  // column-major
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Thrown for misuse and bad input (a value out of range, a wrong dimension, an unknown name).
/// The message always names the input and says what was expected.
class InvalidInput : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Outcome of one solve. The first five are the solver's own claims; core's verification
/// (verify.hpp) decides independently whether the point is feasible.
enum class SolveStatus : int {
  kConverged = 0,       ///< KKT conditions met to the solver's tolerance
  kAcceptable = 1,      ///< met only to the solver's looser "acceptable" tolerance
  kInfeasible = 2,      ///< solver reports (local) infeasibility
  kIterationLimit = 3,  ///< iteration or evaluation limit reached
  kTimeLimit = 4,       ///< solver's own time limit reached
  kNumericalError = 5,  ///< NaN/Inf, restoration failure, search direction failure
  kError = 6,           ///< any other solver failure (exception in the task, bad options, ...)
  kCrashed = 7,         ///< the worker process died (signal) during the solve
  kTimedOut = 8,        ///< the worker exceeded the hard cut-off and was killed
};

/// Stable lower-case name of a status ("converged", "infeasible", ...), used in records.
std::string_view to_string(SolveStatus s);
/// Inverse of to_string; throws InvalidInput on an unknown name.
SolveStatus solve_status_from_string(std::string_view s);

/// What a solver returns. `x` always has the task's dimension (the last iterate on failure).
struct SolveResult {
  SolveStatus status = SolveStatus::kError;
  Vec x;                       ///< final point
  double objective = 0.0;      ///< J(x; y) at the final point
  double max_violation = 0.0;  ///< solver's own max constraint violation (its scaling)
  int iterations = 0;          ///< major iterations
  int evaluations = 0;         ///< objective evaluations, where the solver reports them
  double wall_time_s = 0.0;    ///< wall time of the solve call
  int solver_code = 0;         ///< the solver's native return code
  std::string solver_message;  ///< the solver's native status text
};

/// What a generator knows about the quality of its guesses; solvers may pick a warm-start
/// profile from it (issue: solvers that profit from a good initial guess).
enum class StartHint : int {
  kUnknown = 0,      ///< no claim (e.g. uniform in the box)
  kNearOptimal = 1,  ///< the guesses are expected to be close to local optima
};
std::string_view to_string(StartHint h);

/// Per-solve context handed to Solver::solve.
struct SolveContext {
  double time_limit_s = 0.0;  ///< solver-side time limit in seconds; 0 = none
  StartHint hint = StartHint::kUnknown;
};

/// A state trajectory for plotting: `states` has one row per time point.
struct Trajectory {
  Vec times;                             ///< time of each row (task's time unit)
  Mat states;                            ///< rows = time points, cols = state_names
  std::vector<std::string> state_names;  ///< e.g. {"car1.px", "car1.py", ...}
};

}  // namespace ds
