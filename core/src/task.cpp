#include "diffusolve/task.hpp"

#include <cmath>
#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace ds {

std::vector<Vec> Task::test_conditions(int count) const {
  if (count <= 0) count = spec().protocol_conditions;
  Rng rng(spec().protocol_seed);
  std::vector<Vec> out;
  out.reserve(count);
  for (int i = 0; i < count; ++i) out.push_back(sample_condition(rng));
  return out;
}

void Task::check_condition(const Vec& y) const {
  const TaskSpec& s = spec();
  if (y.size() != s.num_conditions) {
    std::ostringstream os;
    os << "condition for task '" << s.name << "' has " << y.size() << " values, expected "
       << s.num_conditions;
    if (!s.condition_names.empty()) {
      os << " (";
      for (std::size_t i = 0; i < s.condition_names.size(); ++i)
        os << (i ? "," : "") << s.condition_names[i];
      os << ")";
    }
    throw InvalidInput(os.str());
  }
  for (int i = 0; i < y.size(); ++i) {
    const std::string label =
        i < static_cast<int>(s.condition_names.size()) ? s.condition_names[i] : std::to_string(i);
    if (!std::isfinite(y[i]))
      throw InvalidInput("condition entry " + label + " of task '" + s.name +
                         "' is not finite (got " + std::to_string(y[i]) + ")");
    if (s.condition_lower.size() == y.size() &&
        (y[i] < s.condition_lower[i] || y[i] > s.condition_upper[i])) {
      std::ostringstream os;
      os << "condition entry " << label << " of task '" << s.name << "' is " << y[i]
         << ", expected a value in [" << s.condition_lower[i] << ", " << s.condition_upper[i]
         << "]";
      throw InvalidInput(os.str());
    }
  }
  if (const auto* rules = capability<ConditionRules>(*this)) {
    const std::string why = rules->condition_violation(y);
    if (!why.empty()) throw InvalidInput("condition for task '" + s.name + "' is invalid: " + why);
  }
}

namespace {
// Each dense/sparse default calls the other one; a task that overrides neither would recurse.
// The flags (per thread, per kind) turn that into a clear error.
struct Reentry {
  bool& flag;
  explicit Reentry(bool& f) : flag(f) { flag = true; }
  ~Reentry() { flag = false; }
  Reentry(const Reentry&) = delete;
  Reentry& operator=(const Reentry&) = delete;
};
thread_local bool in_jacobian_default = false;
thread_local bool in_hessian_default = false;

// The sparse defaults' gather: checks that `dense`, as `producer` returned it, is rows x cols,
// then asks for the pattern and copies the entries at its positions, in order, into values.
template <class Dense>
void gather_dense(const Task& task, const char* producer, const Dense& dense, int rows, int cols,
                  std::vector<std::pair<int, int>> (Task::*pattern)() const, Vec& values) {
  if (dense.rows() != rows || dense.cols() != cols)
    throw InvalidInput("task '" + task.name() + "': " + producer + " returned a " +
                       std::to_string(dense.rows()) + " x " + std::to_string(dense.cols()) +
                       " matrix, expected " + std::to_string(rows) + " x " + std::to_string(cols));
  const std::vector<std::pair<int, int>> nz = (task.*pattern)();
  values.resize(static_cast<Eigen::Index>(nz.size()));
  for (std::size_t k = 0; k < nz.size(); ++k) values[k] = dense(nz[k].first, nz[k].second);
}

// The dense defaults' check before their scatter: `producer` returned one value per entry of
// the pattern (`pattern` names it in the message).
void check_value_count(const Task& task, const char* producer, const char* pattern,
                       const Vec& values, std::size_t entries) {
  if (values.size() != static_cast<Eigen::Index>(entries))
    throw InvalidInput("task '" + task.name() + "': " + producer + " returned " +
                       std::to_string(values.size()) + " values, expected " +
                       std::to_string(entries) + " (one per " + pattern + "() entry)");
}
}  // namespace

std::vector<std::pair<int, int>> Task::jacobian_sparsity() const {
  std::vector<std::pair<int, int>> nz;
  const int m = num_constraints(), n = num_variables();
  nz.reserve(static_cast<std::size_t>(m) * n);
  for (int r = 0; r < m; ++r)
    for (int c = 0; c < n; ++c) nz.emplace_back(r, c);
  return nz;
}

void Task::constraint_jacobian(const Vec& x, const Vec& y, Vec& g, Vec& h, RowMat& jac) const {
  if (in_jacobian_default)
    throw InvalidInput("task '" + name() +
                       "' implements neither constraint_jacobian nor constraint_jacobian_values");
  Reentry guard(in_jacobian_default);
  Vec values;
  constraint_jacobian_values(x, y, g, h, values);
  const std::vector<std::pair<int, int>> nz = jacobian_sparsity();
  check_value_count(*this, "constraint_jacobian_values", "jacobian_sparsity", values, nz.size());
  jac.setZero(num_constraints(), num_variables());
  for (std::size_t k = 0; k < nz.size(); ++k) jac(nz[k].first, nz[k].second) = values[k];
}

void Task::constraint_jacobian_values(const Vec& x, const Vec& y, Vec& g, Vec& h,
                                      Vec& values) const {
  if (in_jacobian_default)
    throw InvalidInput("task '" + name() +
                       "' implements neither constraint_jacobian nor constraint_jacobian_values");
  Reentry guard(in_jacobian_default);
  thread_local RowMat jac;  // kept: a fresh m x n matrix per call costs its page faults
  constraint_jacobian(x, y, g, h, jac);
  gather_dense(*this, "constraint_jacobian", jac, num_constraints(), num_variables(),
               &Task::jacobian_sparsity, values);
}

void Task::lagrangian_hessian(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                              const Vec& lambda_h, Mat& hess) const {
  if (in_hessian_default || !has_lagrangian_hessian())
    throw InvalidInput("task '" + name() + "' provides no exact Hessian of the Lagrangian");
  Reentry guard(in_hessian_default);
  Vec values;
  lagrangian_hessian_values(x, y, sigma, lambda_g, lambda_h, values);
  const std::vector<std::pair<int, int>> nz = hessian_sparsity();
  check_value_count(*this, "lagrangian_hessian_values", "hessian_sparsity", values, nz.size());
  hess.setZero(num_variables(), num_variables());
  for (std::size_t k = 0; k < nz.size(); ++k) {
    hess(nz[k].first, nz[k].second) = values[k];
    hess(nz[k].second, nz[k].first) = values[k];
  }
}

std::vector<std::pair<int, int>> Task::hessian_sparsity() const {
  std::vector<std::pair<int, int>> nz;
  const int n = num_variables();
  for (int r = 0; r < n; ++r)
    for (int c = 0; c <= r; ++c) nz.emplace_back(r, c);
  return nz;
}

void Task::lagrangian_hessian_values(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                                     const Vec& lambda_h, Vec& values) const {
  if (in_hessian_default || !has_lagrangian_hessian())
    throw InvalidInput("task '" + name() + "' provides no exact Hessian of the Lagrangian");
  Reentry guard(in_hessian_default);
  thread_local Mat hess;  // kept, as the Jacobian above
  lagrangian_hessian(x, y, sigma, lambda_g, lambda_h, hess);
  gather_dense(*this, "lagrangian_hessian", hess, num_variables(), num_variables(),
               &Task::hessian_sparsity, values);
}

std::vector<std::string> TaskCapabilities::names() const {
  std::vector<std::string> out;
  const std::pair<bool, const char*> all[] = {{rollout, "rollout"},
                                              {scene, "scene"},
                                              {diagnostics, "diagnostics"},
                                              {condition_rules, "condition_rules"},
                                              {exact_hessian, "exact_hessian"},
                                              {sequence_layout, "sequence_layout"}};
  for (const auto& [has, name] : all)
    if (has) out.emplace_back(name);
  return out;
}

TaskCapabilities Task::capabilities() const {
  TaskCapabilities c;
  c.rollout = capability<Rollout>(*this) != nullptr;
  c.scene = capability<SceneView>(*this) != nullptr;
  c.diagnostics = capability<Diagnostics>(*this) != nullptr;
  c.condition_rules = capability<ConditionRules>(*this) != nullptr;
  c.exact_hessian = has_lagrangian_hessian();
  c.sequence_layout = spec().sequence_steps > 0;
  return c;
}

Trajectory Task::rollout(const Vec& x, const Vec& y) const {
  const auto* r = capability<Rollout>(*this);
  return r ? r->rollout(x, y) : Trajectory{};
}

Scene Task::scene(const Vec& y) const {
  const auto* s = capability<SceneView>(*this);
  return s ? s->scene(y) : Scene{};
}

std::map<std::string, double> Task::diagnostics(const Vec& x, const Vec& y) const {
  const auto* d = capability<Diagnostics>(*this);
  return d ? d->diagnostics(x, y) : std::map<std::string, double>{};
}

Vec Task::sample_condition(Rng& rng) const {
  const TaskSpec& s = spec();
  return sample_by_rejection(*this, rng, [&s](Rng& r, Vec& y) {
    for (int i = 0; i < s.num_conditions; ++i)
      y[i] = r.uniform(s.condition_lower[i], s.condition_upper[i]);
  });
}

Vec sample_by_rejection(const Task& task, Rng& rng, const std::function<void(Rng&, Vec&)>& draw) {
  const auto* rules = capability<ConditionRules>(task);
  Vec y(task.num_conditions());
  for (int attempt = 0; attempt < 1000000; ++attempt) {
    draw(rng, y);
    if (rules == nullptr || rules->condition_violation(y).empty()) return y;
  }
  throw InvalidInput("task '" + task.name() +
                     "': rejection sampling of a condition failed (10^6 draws, none satisfied "
                     "the task's condition rules)");
}

void check_point(const Task& task, const Vec& x, const std::string& what) {
  if (x.size() != task.num_variables())
    throw InvalidInput(what + " for task '" + task.name() + "' has " + std::to_string(x.size()) +
                       " values, expected " + std::to_string(task.num_variables()));
  for (int i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]))
      throw InvalidInput(what + " entry " + std::to_string(i) + " is not finite");
}

void check_condition_size(const Task& task, const Vec& y, const std::string& what) {
  if (y.size() != task.num_conditions())
    throw InvalidInput("condition given to " + what + " of task '" + task.name() + "' has " +
                       std::to_string(y.size()) + " values, expected " +
                       std::to_string(task.num_conditions()));
}

void check_inputs(const Task& task, const Vec& x, const Vec& y, const std::string& what) {
  check_point(task, x, "x given to " + what);
  check_condition_size(task, y, what);
}

std::string format_number(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

void check_sequence_layout(const TaskSpec& spec) {
  if (spec.sequence_steps <= 0) return;
  const std::string who = "task '" + spec.name + "': sequence layout (offset " +
                          std::to_string(spec.sequence_offset) + ", steps " +
                          std::to_string(spec.sequence_steps) + ", width " +
                          std::to_string(spec.sequence_width) + ", step stride " +
                          std::to_string(spec.sequence_step_stride) + ", control stride " +
                          std::to_string(spec.sequence_control_stride) + ")";
  if (spec.sequence_width <= 0 || spec.sequence_offset < 0 || spec.sequence_step_stride < 0 ||
      spec.sequence_control_stride < 0)
    throw InvalidInput(who + ": width must be > 0, offset and strides >= 0");
  const int n = spec.num_variables;
  if (spec.sequence_offset + spec.sequence_steps * spec.sequence_width != n)
    throw InvalidInput(who + ": offset + steps x width must equal n = " + std::to_string(n));
  std::vector<char> seen(static_cast<std::size_t>(n), 0);
  for (int s = 0; s < spec.sequence_steps; ++s)
    for (int j = 0; j < spec.sequence_width; ++j) {
      const int i = sequence_index(spec, s, j);
      if (i < spec.sequence_offset || i >= n || seen[static_cast<std::size_t>(i)])
        throw InvalidInput(who + ": control " + std::to_string(j) + " of step " +
                           std::to_string(s) + " maps to x[" + std::to_string(i) +
                           "], outside x[offset .. n) or already taken by another control");
      seen[static_cast<std::size_t>(i)] = 1;
    }
}

}  // namespace ds
