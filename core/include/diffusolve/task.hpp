// diffusolve/task.hpp — the abstract parametric trajectory problem P_y.
//
//   minimise    J(x; y)
//   subject to  g(x; y) <= 0   (num_inequalities() rows)
//               h(x; y)  = 0   (num_equalities() rows)
//               lower <= x <= upper
//
// x is the decision vector (dimension n = num_variables()), y the condition (dimension
// k = num_conditions(), e.g. obstacle centres and radii). Units are the task's own and are
// documented by each task plugin (README next to it and `dsrun info --task NAME`).
//
// Task authors normally do not implement this interface by hand: they write their math once,
// generic in the scalar type, and derive from ds::AutoDiffTask (autodiff_task.hpp), which fills in
// exact derivatives. See examples/out_of_tree_task/ for a complete plugin.
//
// A task is three things:
//   - the NLP: TaskSpec's dimensions, bounds and names, and the evaluation members of Task;
//   - the protocol, as data: TaskSpec's protocol_* fields (test conditions, their seed, the
//     training threshold, the protocol solver and its time limit), the condition box, and the
//     condition distribution (sample_condition; default: uniform in the box, rejecting what the
//     task's ConditionRules refuse);
//   - optional capabilities, each an interface of its own that a task derives from when it has
//     it: Rollout (state trajectories for plots), SceneView (obstacles, bodies), Diagnostics
//     (figures recorded next to each solve), ConditionRules (conditions valid beyond the box).
//     The framework detects them (ds::capability<C>(task), Task::capabilities(); `dsrun info`
//     lists them); Task::rollout / scene / diagnostics answer empty without them. The sequence
//     layout (TaskSpec::sequence_*) and exact Hessians (has_lagrangian_hessian) are detected too.
//
// Thread safety: every const member must be safe to call concurrently (no hidden mutable state).
// Options are set before solving starts.
//
// Example (the framework's view of a task):
//   const ds::Task& task = *loaded;
//   ds::Rng rng(1);
//   ds::Vec y = task.sample_condition(rng);
//   ds::Vec g, h;
//   task.constraints(x, y, g, h);          // g.size() == task.num_inequalities()
#pragma once

#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/options.hpp"
#include "diffusolve/rng.hpp"
#include "diffusolve/types.hpp"

namespace ds {

/// Static description of a task: dimensions, bounds, names and protocol defaults.
struct TaskSpec {
  std::string name;
  std::string description;
  int num_variables = 0;
  int num_conditions = 0;
  int num_inequalities = 0;
  int num_equalities = 0;
  Vec lower, upper;                          ///< box of x (finite: generators sample it)
  Vec condition_lower, condition_upper;      ///< box of y
  std::vector<std::string> variable_names;   ///< optional, size n
  std::vector<std::string> condition_names;  ///< optional, size k
  int protocol_conditions = 20;              ///< default number of test conditions
  std::uint64_t protocol_seed = 20250101;    ///< seed of the default test conditions
  double objective_threshold = 1e300;        ///< training-data filter (keep J <= threshold)
  /// The protocol's solver and per-solve time limit [s], used by `dsrun` (run, collect) when
  /// --solver / --time-limit are not given. Empty / 0: ipopt, no limit (ds::protocol_solver,
  /// ds::protocol_time_limit below resolve them, the one place that does).
  std::string protocol_solver;
  double protocol_time_limit = 0.0;
  /// The protocol solver's options, "NAME=VALUE" as given to --solver-opt. They are applied
  /// when the solver is not named (`dsrun` without --solver, a sweep's "protocol"), before the
  /// user's --solver-opt, which take precedence; a solver named with --solver runs at its
  /// plugin's defaults. Example (two_car): protocol_solver = "ipopt",
  /// protocol_solver_options = {"hessian_approximation=exact"}.
  std::vector<std::string> protocol_solver_options;
  /// Layout of x for sequence models (cvae-lstm): x[0 .. sequence_offset) are the non-control
  /// variables (e.g. t_f); control j < sequence_width of step s < sequence_steps is
  /// x[sequence_index(spec, s, j)] = x[sequence_offset + s * step stride + j * control stride].
  /// The strides default (0) to the interleaved layout: step stride = sequence_width, control
  /// stride = 1 (two_car: a1_s, omega1_s, a2_s, omega2_s at 1 + 4 s + j). A task that stores
  /// its controls in blocks (quadrotor: ax_s at 1 + s, ay_s at 81 + s, az_s at 161 + s) sets
  /// sequence_step_stride = 1 and sequence_control_stride = sequence_steps. The controls must
  /// cover x[sequence_offset .. n) exactly once (checked by check_sequence_layout).
  /// sequence_steps = 0: no such structure.
  int sequence_offset = 0, sequence_steps = 0, sequence_width = 0;
  int sequence_step_stride = 0;     ///< 0: sequence_width (interleaved)
  int sequence_control_stride = 0;  ///< 0: 1 (interleaved)
};

/// The solver of the protocol when none is named (--solver, a sweep's "protocol"): the task's
/// protocol_solver, else kDefaultSolver. Example: ds::protocol_solver(task.spec()) == "slsqp"
/// for cr3bp.
inline constexpr const char* kDefaultSolver = "ipopt";
inline std::string protocol_solver(const TaskSpec& spec) {
  return spec.protocol_solver.empty() ? std::string(kDefaultSolver) : spec.protocol_solver;
}
/// The per-solve time limit [s]: `given` when it is set (>= 0), else the task's
/// protocol_time_limit (0: no limit). Example: ds::protocol_time_limit(spec, -1) == 60 for cr3bp.
inline double protocol_time_limit(const TaskSpec& spec, double given) {
  return given >= 0 ? given : spec.protocol_time_limit;
}

/// Index in x of control j of step s under spec's sequence layout (see TaskSpec::sequence_*).
/// Example: for quadrotor, sequence_index(spec, 5, 2) == 161 + 5 (az_5).
inline int sequence_index(const TaskSpec& spec, int step, int control) {
  const int step_stride =
      spec.sequence_step_stride > 0 ? spec.sequence_step_stride : spec.sequence_width;
  const int control_stride = spec.sequence_control_stride > 0 ? spec.sequence_control_stride : 1;
  return spec.sequence_offset + step * step_stride + control * control_stride;
}

/// Throws InvalidInput naming the task when spec declares a sequence layout whose control
/// indices are not a permutation of x[sequence_offset .. n). No-op when sequence_steps == 0.
void check_sequence_layout(const TaskSpec& spec);

/// Capability: the state trajectory of a solution, for plots (`paths` names the position
/// columns). Example: class MyTask final : public ds::AutoDiffTask<MyTask>, public ds::Rollout.
class Rollout {
 public:
  virtual ~Rollout() = default;
  virtual Trajectory rollout(const Vec& x, const Vec& y) const = 0;
};

/// Capability: the static picture of condition y (obstacles, goals, bodies, orbits).
class SceneView {
 public:
  virtual ~SceneView() = default;
  virtual Scene scene(const Vec& y) const = 0;
};

/// Capability: extra per-solution figures recorded next to each solve (e.g. clearance).
class Diagnostics {
 public:
  virtual ~Diagnostics() = default;
  virtual std::map<std::string, double> diagnostics(const Vec& x, const Vec& y) const = 0;
};

/// Capability: rules a condition must satisfy beyond its box (e.g. obstacles that do not cover
/// the start). Task::check_condition refuses a condition that breaks them, and the default
/// sample_condition draws uniformly in the box until one satisfies them.
class ConditionRules {
 public:
  virtual ~ConditionRules() = default;
  /// Why y (of size k, inside the box) is not a valid condition; empty when it is.
  virtual std::string condition_violation(const Vec& y) const = 0;
};

/// What a task offers beyond the NLP, as detected (Task::capabilities()).
struct TaskCapabilities {
  bool rollout = false, scene = false, diagnostics = false, condition_rules = false;
  bool exact_hessian = false;    ///< has_lagrangian_hessian()
  bool sequence_layout = false;  ///< TaskSpec::sequence_steps > 0
  /// The names of those present, in the order above ("rollout", "scene", ...).
  std::vector<std::string> names() const;
};

class Task : public Configurable {
 public:
  ~Task() override = default;

  /// Dimensions, bounds and names. Valid after construction and after every options change.
  virtual const TaskSpec& spec() const = 0;
  const std::string& name() const { return spec().name; }
  int num_variables() const { return spec().num_variables; }
  int num_conditions() const { return spec().num_conditions; }
  int num_inequalities() const { return spec().num_inequalities; }
  int num_equalities() const { return spec().num_equalities; }
  int num_constraints() const { return num_inequalities() + num_equalities(); }
  const Vec& lower_bounds() const { return spec().lower; }
  const Vec& upper_bounds() const { return spec().upper; }

  /// Draws one condition y from the task's distribution (deterministic for a given rng state).
  /// Default: each entry uniform in the condition box, in order, drawn again (up to 10^6 times)
  /// while the task's ConditionRules refuse it.
  virtual Vec sample_condition(Rng& rng) const;
  /// The protocol's unseen test conditions: `count` conditions sampled with protocol_seed
  /// (count <= 0: protocol_conditions). Tasks with a fixed test grid override this.
  virtual std::vector<Vec> test_conditions(int count = 0) const;
  /// The task's fixed data-collection grid (`dsrun collect --grid`), e.g. cr3bp's 12 thrust
  /// values. Default: empty (collections sample their conditions with sample_condition).
  virtual std::vector<Vec> collection_conditions() const { return {}; }
  /// Throws InvalidInput naming the offending entry when y has the wrong size, is not finite,
  /// lies outside the condition box, or breaks the task's ConditionRules.
  void check_condition(const Vec& y) const;

  /// J(x; y).
  virtual double objective(const Vec& x, const Vec& y) const = 0;
  /// J and its gradient (size n).
  virtual double objective_gradient(const Vec& x, const Vec& y, Vec& grad) const = 0;
  /// g (size num_inequalities) and h (size num_equalities).
  virtual void constraints(const Vec& x, const Vec& y, Vec& g, Vec& h) const = 0;
  /// g, h and the dense Jacobian of c = [g; h] (rows: inequalities first), exact. An m x n
  /// matrix: meant for small tasks and dense solvers (SLSQP). Default: scattered from
  /// constraint_jacobian_values (a task implements at least one of the two).
  virtual void constraint_jacobian(const Vec& x, const Vec& y, Vec& g, Vec& h, RowMat& jac) const;
  /// Structurally non-zero (row, col) entries of the Jacobian of [g; h], row-major order, unique
  /// (diffusolve/sparsity.hpp checks it). Default: all m x n entries. ds::AutoDiffTask finds
  /// the pattern by a structural probe, once per option setting.
  virtual std::vector<std::pair<int, int>> jacobian_sparsity() const;
  /// The sparse path: g, h and the Jacobian of [g; h] as `values`, one per entry of
  /// jacobian_sparsity() in its order (triplet form: values[k] = d c[r] / d x[c] for
  /// (r, c) = jacobian_sparsity()[k]). Costs what the structure costs in ds::AutoDiffTask
  /// (compressed by column colouring). Default: the dense constraint_jacobian, gathered.
  ///
  /// Example (a solver that takes triplets, e.g. Ipopt):
  ///   const auto nz = task.jacobian_sparsity();     // once per solve
  ///   ds::Vec g, h, v;
  ///   task.constraint_jacobian_values(x, y, g, h, v);  // v.size() == nz.size()
  virtual void constraint_jacobian_values(const Vec& x, const Vec& y, Vec& g, Vec& h,
                                          Vec& values) const;

  /// True when lagrangian_hessian is available (exact second derivatives).
  virtual bool has_lagrangian_hessian() const { return false; }
  /// H = sigma * d2J + sum_i lambda_g[i] d2g_i + sum_j lambda_h[j] d2h_j (dense, symmetric n x n).
  /// Default: scattered from lagrangian_hessian_values (a task with has_lagrangian_hessian()
  /// implements at least one of the two); throws InvalidInput when there is no exact Hessian.
  virtual void lagrangian_hessian(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                                  const Vec& lambda_h, Mat& hess) const;
  /// Structurally non-zero lower-triangle (row >= col) entries of the Hessian, row-major, unique.
  /// Default: all.
  virtual std::vector<std::pair<int, int>> hessian_sparsity() const;
  /// The sparse path: the lower triangle of H as values, one per entry of hessian_sparsity()
  /// in its order. Default: the dense lagrangian_hessian, gathered.
  virtual void lagrangian_hessian_values(const Vec& x, const Vec& y, double sigma,
                                         const Vec& lambda_g, const Vec& lambda_h,
                                         Vec& values) const;

  /// The capabilities this task has (detected from the interfaces it derives from).
  TaskCapabilities capabilities() const;
  /// The Rollout capability's trajectory; empty when the task has none.
  Trajectory rollout(const Vec& x, const Vec& y) const;
  /// The SceneView capability's scene; empty when the task has none.
  Scene scene(const Vec& y) const;
  /// The Diagnostics capability's figures; empty when the task has none.
  std::map<std::string, double> diagnostics(const Vec& x, const Vec& y) const;
};

/// The task's capability C (Rollout, SceneView, Diagnostics, ConditionRules), nullptr when it
/// has none. Example: if (const auto* r = ds::capability<ds::Rollout>(task)) r->rollout(x, y);
template <class C>
const C* capability(const Task& task) {
  return dynamic_cast<const C*>(&task);
}

/// Throws InvalidInput unless x has size n and is finite. `what` names the input in the message.
void check_point(const Task& task, const Vec& x, const std::string& what);

/// Throws InvalidInput unless y has k = num_conditions() values (its entries are not checked).
/// `what` names the caller: "condition given to <what> of task 'NAME' has 5 values, expected 6".
/// Example: ds::check_condition_size(*this, y, "scene");  // in a task's SceneView::scene
void check_condition_size(const Task& task, const Vec& y, const std::string& what);

/// The input checks of a capability that takes a solution (Rollout, Diagnostics): x as
/// check_point names "x given to <what>", then y as check_condition_size. Bounds and
/// ConditionRules are not checked: any finite x and y of the right sizes pass.
/// Example: ds::check_inputs(*this, x, y, "rollout");  // in a task's Rollout::rollout
void check_inputs(const Task& task, const Vec& x, const Vec& y, const std::string& what);

/// Rejection sampling of a condition: draw(rng, y) fills y (k values, in the task's units) and
/// is called again, up to 10^6 times, while the task's ConditionRules refuse y. Returns the
/// first y they accept (the first draw when the task has no ConditionRules); throws
/// InvalidInput naming the task when none passes. Task::sample_condition's default is this with
/// a uniform draw in the condition box; a task with a distribution of its own passes its draw.
/// Example (in a task's sample_condition override):
///   return ds::sample_by_rejection(*this, rng, [](ds::Rng& r, ds::Vec& y) {
///     y[0] = r.uniform(-2.0, 2.0);
///     y[1] = 1.0 + 0.5 * y[0];
///   });
Vec sample_by_rejection(const Task& task, Rng& rng, const std::function<void(Rng&, Vec&)>& draw);

/// v as text for messages, with up to 10 significant digits as std::ostream writes them
/// (0.1, 1.234567891, 1e-07); in v's units. Task plugins quote values in their condition rules.
/// Example: "radius " + ds::format_number(r) + ", expected <= 2"
std::string format_number(double v);

}  // namespace ds
