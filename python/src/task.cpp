// diffusolve.Task, diffusolve.solve and the batched violation behind Task.torch_violation.
#include <cmath>
#include <limits>
#include <mutex>

#include "blas.hpp"
#include "common.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/verify.hpp"

namespace dspy {

namespace {

/// Solvers that are not thread-safe (Ipopt + MUMPS) run one at a time, whichever Python thread
/// calls solve().
std::mutex& unsafe_solver_mutex() {
  static std::mutex m;
  return m;
}

const ds::Task& t(const TaskHandle& h) {
  return *h.task;
}

std::string in_task(const TaskHandle& h, const std::string& what) {
  return what + " of task '" + h.task->name() + "'";
}

ds::Vec x_of(const TaskHandle& h, const py::object& x, const std::string& what) {
  return to_vec(x, h.task->num_variables(), "x given to " + in_task(h, what));
}
ds::Vec y_of(const TaskHandle& h, const py::object& y, const std::string& what) {
  return to_vec(y, h.task->num_conditions(), "y given to " + in_task(h, what));
}

/// "auto" -> dense below this many variables, sparse at or above.
constexpr int kDenseMaxVariables = 1000;

std::string resolve_format(const std::string& format, int n, const char* what) {
  if (format == "auto") return n < kDenseMaxVariables ? "dense" : "csr";
  if (format == "dense" || format == "csr" || format == "triplets") return format;
  throw ds::InvalidInput(std::string(what) + ": format '" + format +
                         "', expected auto, dense, csr or triplets");
}

py::array_t<int> int_array(const std::vector<int>& v) {
  py::array_t<int> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

/// (rows, cols, values) as a scipy.sparse CSR matrix (duplicates summed), or the triplets.
py::object sparse_result(const std::vector<int>& rows, const std::vector<int>& cols,
                         const ds::Vec& values, int m, int n, const std::string& format) {
  py::tuple triplets = py::make_tuple(int_array(rows), int_array(cols), to_array(values));
  if (format == "triplets") return triplets;
  py::module_ sparse = py::module_::import("scipy.sparse");
  return sparse.attr("csr_matrix")(
      py::make_tuple(triplets[2], py::make_tuple(triplets[0], triplets[1])),
      py::arg("shape") = py::make_tuple(m, n));
}

struct PySolveResult {
  std::string solver;
  ds::SolveResult r;
  ds::Verification v;
};

py::dict verification_dict(const ds::Verification& v) {
  py::dict d;
  d["feasible"] = v.feasible;
  d["finite"] = v.finite;
  d["in_bounds"] = v.in_bounds;
  d["max_violation"] = v.max_violation;
  d["violation"] = v.violation;
  d["max_bound_violation"] = v.max_bound_violation;
  d["objective"] = v.objective;
  return d;
}

}  // namespace

std::shared_ptr<TaskHandle> load_task_handle(const std::string& name_or_path,
                                             const py::dict& options) {
  auto h = std::make_shared<TaskHandle>();
  h->task = ds::load_task(name_or_path, &h->info);
  ds::apply_options(*h->task, option_assignments(options), "task '" + h->task->name() + "' option");
  return h;
}

std::shared_ptr<TaskHandle> task_from(const py::handle& task_or_name) {
  if (py::isinstance<TaskHandle>(task_or_name))
    return task_or_name.cast<std::shared_ptr<TaskHandle>>();
  if (py::isinstance<py::str>(task_or_name))
    return load_task_handle(task_or_name.cast<std::string>(), py::dict());
  if (py::hasattr(task_or_name, "__fspath__"))
    return load_task_handle(py::str(task_or_name.attr("__fspath__")()).cast<std::string>(),
                            py::dict());
  throw py::type_error("expected a diffusolve.Task or a task name or path, got a " +
                       py::str(task_or_name.get_type().attr("__name__")).cast<std::string>());
}

void bind_task(py::module_& m) {
  py::class_<TaskHandle, std::shared_ptr<TaskHandle>> cls(m, "Task", R"doc(
A trajectory task P_y: minimise J(x; y) subject to g(x; y) <= 0, h(x; y) = 0, lower <= x <= upper.

Task(name_or_path, **options) loads a task plugin as dsrun does: a name ("two_car") is looked up
on the plugin search path ($DIFFUSOLVE_PLUGIN_PATH, then this package's plugin directory, then
the install directory), anything with a '/' is a path (plugins/libtwo_car.so). Keyword arguments
are the task's options (dsrun --task-opt NAME=VALUE), e.g. Task("two_car", substeps=2).

x is a 1-D array of n values (the decision vector), y of k values (the condition). Every
function checks the sizes and raises ValueError naming the input otherwise. Units are the
task's own (dsrun info --task NAME).

Raises diffusolve.PluginError when the plugin cannot be found or is refused, ValueError for an
unknown option or a bad option value.

Example:
    task = diffusolve.Task("two_car")
    y = task.sample_conditions(1, seed=3)[0]
    x = (task.lower + task.upper) / 2
    g, h = task.constraints(x, y)
)doc");
  cls.def(py::init([](const std::string& name_or_path, const py::kwargs& options) {
            return load_task_handle(name_or_path, options);
          }),
          py::arg("name_or_path"))
      .def_property_readonly(
          "name", [](const TaskHandle& h) { return t(h).name(); }, "The task's name.")
      .def_property_readonly(
          "description", [](const TaskHandle& h) { return t(h).spec().description; },
          "One paragraph on the task.")
      .def_property_readonly(
          "path", [](const TaskHandle& h) { return h.info.path; }, "The plugin file loaded.")
      .def_property_readonly(
          "n", [](const TaskHandle& h) { return t(h).num_variables(); },
          "Number of variables (size of x).")
      .def_property_readonly(
          "k", [](const TaskHandle& h) { return t(h).num_conditions(); },
          "Number of condition values (size of y).")
      .def_property_readonly(
          "num_inequalities", [](const TaskHandle& h) { return t(h).num_inequalities(); },
          "Rows of g (g <= 0).")
      .def_property_readonly(
          "num_equalities", [](const TaskHandle& h) { return t(h).num_equalities(); },
          "Rows of h (h = 0).")
      .def_property_readonly(
          "lower", [](const TaskHandle& h) { return to_array(t(h).spec().lower); },
          "Lower bounds of x (n,).")
      .def_property_readonly(
          "upper", [](const TaskHandle& h) { return to_array(t(h).spec().upper); },
          "Upper bounds of x (n,).")
      .def_property_readonly(
          "condition_lower",
          [](const TaskHandle& h) { return to_array(t(h).spec().condition_lower); },
          "Lower corner of the condition box (k,).")
      .def_property_readonly(
          "condition_upper",
          [](const TaskHandle& h) { return to_array(t(h).spec().condition_upper); },
          "Upper corner of the condition box (k,).")
      .def_property_readonly(
          "variable_names", [](const TaskHandle& h) { return t(h).spec().variable_names; },
          "Names of the n variables (may be empty).")
      .def_property_readonly(
          "condition_names", [](const TaskHandle& h) { return t(h).spec().condition_names; },
          "Names of the k condition values (may be empty).")
      .def_property_readonly(
          "options", [](const TaskHandle& h) { return options_dict(t(h).options()); },
          "The task's options NAME -> value (as text).")
      .def_property_readonly(
          "capabilities", [](const TaskHandle& h) { return t(h).capabilities().names(); },
          "What the task offers beyond the NLP: rollout, scene, diagnostics, condition_rules, "
          "exact_hessian, sequence_layout.")
      .def_property_readonly(
          "has_lagrangian_hessian",
          [](const TaskHandle& h) { return t(h).has_lagrangian_hessian(); },
          "True when lagrangian_hessian is available (exact second derivatives).")
      .def_property_readonly(
          "protocol",
          [](const TaskHandle& h) {
            const ds::TaskSpec& s = t(h).spec();
            py::dict d;
            d["conditions"] = s.protocol_conditions;
            d["seed"] = s.protocol_seed;
            d["solver"] = ds::protocol_solver(s);
            d["solver_options"] = s.protocol_solver_options;
            d["time_limit_s"] = s.protocol_time_limit;
            d["objective_threshold"] = s.objective_threshold;
            return d;
          },
          "The task's benchmark protocol: number and seed of the test conditions, solver, its "
          "options and per-solve time limit (0: none), the training-data filter J <= threshold.")
      .def(
          "set_options",
          [](TaskHandle& h, const py::kwargs& options) {
            ds::apply_options(*h.task, option_assignments(options),
                              "task '" + h.task->name() + "' option");
          },
          "Sets options (NAME=value keywords); dimensions may change (e.g. substeps). Raises "
          "ValueError for an unknown option or a bad value.")
      .def(
          "objective",
          [](const TaskHandle& h, const py::object& x, const py::object& y) {
            const ds::Vec xv = x_of(h, x, "objective"), yv = y_of(h, y, "objective");
            py::gil_scoped_release release;
            return t(h).objective(xv, yv);
          },
          py::arg("x"), py::arg("y"), "J(x; y), a float.")
      .def(
          "objective_gradient",
          [](const TaskHandle& h, const py::object& x, const py::object& y) {
            const ds::Vec xv = x_of(h, x, "objective_gradient"),
                          yv = y_of(h, y, "objective_gradient");
            ds::Vec grad;
            {
              py::gil_scoped_release release;
              t(h).objective_gradient(xv, yv, grad);
            }
            return to_array(grad);
          },
          py::arg("x"), py::arg("y"), "The gradient of J with respect to x, (n,), exact.")
      .def(
          "constraints",
          [](const TaskHandle& h, const py::object& x, const py::object& y) {
            const ds::Vec xv = x_of(h, x, "constraints"), yv = y_of(h, y, "constraints");
            ds::Vec g, hv;
            {
              py::gil_scoped_release release;
              t(h).constraints(xv, yv, g, hv);
            }
            return py::make_tuple(to_array(g), to_array(hv));
          },
          py::arg("x"), py::arg("y"),
          "(g, h): the inequalities g (num_inequalities,), feasible where g <= 0, and the "
          "equalities h (num_equalities,), feasible where h = 0.")
      .def(
          "jacobian_sparsity",
          [](const TaskHandle& h) {
            std::vector<std::pair<int, int>> nz;
            {
              py::gil_scoped_release release;
              nz = t(h).jacobian_sparsity();
            }
            std::vector<int> rows, cols;
            for (const auto& [r, c] : nz) rows.push_back(r), cols.push_back(c);
            return py::make_tuple(int_array(rows), int_array(cols));
          },
          "(rows, cols): the structurally non-zero entries of the Jacobian of [g; h], row-major.")
      .def(
          "constraint_jacobian",
          [](const TaskHandle& h, const py::object& x, const py::object& y,
             const std::string& format) -> py::object {
            const ds::Vec xv = x_of(h, x, "constraint_jacobian"),
                          yv = y_of(h, y, "constraint_jacobian");
            const ds::Task& task = t(h);
            const std::string f =
                resolve_format(format, task.num_variables(), "constraint_jacobian");
            ds::Vec g, hv;
            if (f == "dense") {
              ds::RowMat jac;
              {
                py::gil_scoped_release release;
                task.constraint_jacobian(xv, yv, g, hv, jac);
              }
              return to_array(jac);
            }
            std::vector<std::pair<int, int>> nz;
            ds::Vec values;
            {
              py::gil_scoped_release release;
              nz = task.jacobian_sparsity();
              task.constraint_jacobian_values(xv, yv, g, hv, values);
            }
            std::vector<int> rows, cols;
            for (const auto& [r, c] : nz) rows.push_back(r), cols.push_back(c);
            return sparse_result(rows, cols, values, task.num_constraints(), task.num_variables(),
                                 f);
          },
          py::arg("x"), py::arg("y"), py::arg("format") = "auto",
          R"doc(The Jacobian of c = [g; h] (rows: the inequalities, then the equalities) at x, exact.

format: "dense" an ndarray (m, n); "csr" a scipy.sparse.csr_matrix (m, n); "triplets" a tuple
(rows, cols, values) in jacobian_sparsity() order; "auto" (default) dense below 1000 variables,
CSR from 1000 on.)doc")
      .def(
          "lagrangian_hessian",
          [](const TaskHandle& h, const py::object& x, const py::object& y,
             const py::object& lambda_g, const py::object& lambda_h, double sigma,
             const std::string& format) -> py::object {
            const ds::Task& task = t(h);
            const ds::Vec xv = x_of(h, x, "lagrangian_hessian"),
                          yv = y_of(h, y, "lagrangian_hessian");
            const ds::Vec lg = to_vec(lambda_g, task.num_inequalities(),
                                      "lambda_g given to " + in_task(h, "lagrangian_hessian"));
            const ds::Vec lh = to_vec(lambda_h, task.num_equalities(),
                                      "lambda_h given to " + in_task(h, "lagrangian_hessian"));
            if (!task.has_lagrangian_hessian())
              throw ds::InvalidInput("task '" + task.name() + "' has no exact Hessian");
            const std::string f =
                resolve_format(format, task.num_variables(), "lagrangian_hessian");
            if (f == "dense") {
              ds::Mat hess;
              {
                py::gil_scoped_release release;
                task.lagrangian_hessian(xv, yv, sigma, lg, lh, hess);
              }
              return to_array(hess);
            }
            std::vector<std::pair<int, int>> nz;
            ds::Vec values;
            {
              py::gil_scoped_release release;
              nz = task.hessian_sparsity();
              task.lagrangian_hessian_values(xv, yv, sigma, lg, lh, values);
            }
            std::vector<int> rows, cols;
            ds::Vec vals(static_cast<Eigen::Index>(2 * nz.size()));
            Eigen::Index k = 0;
            for (std::size_t i = 0; i < nz.size(); ++i) {
              const auto [r, c] = nz[i];
              rows.push_back(r), cols.push_back(c),
                  vals[k++] = values[static_cast<Eigen::Index>(i)];
              if (f == "csr" && r != c)
                rows.push_back(c), cols.push_back(r),
                    vals[k++] = values[static_cast<Eigen::Index>(i)];
            }
            vals.conservativeResize(k);
            return sparse_result(rows, cols, vals, task.num_variables(), task.num_variables(), f);
          },
          py::arg("x"), py::arg("y"), py::arg("lambda_g"), py::arg("lambda_h"),
          py::arg("sigma") = 1.0, py::arg("format") = "auto",
          R"doc(H = sigma * d2J + sum_i lambda_g[i] d2g_i + sum_j lambda_h[j] d2h_j at x, exact.

format: "dense" an ndarray (n, n), symmetric; "csr" a scipy.sparse.csr_matrix, symmetric;
"triplets" (rows, cols, values) of the lower triangle (row >= col); "auto" (default) dense below
1000 variables. Raises ValueError when the task has no exact Hessian (has_lagrangian_hessian).)doc")
      .def(
          "sample_conditions",
          [](const TaskHandle& h, int count, std::uint64_t seed) {
            if (count < 0)
              throw ds::InvalidInput("sample_conditions: count " + std::to_string(count) +
                                     ", expected >= 0");
            const ds::Task& task = t(h);
            ds::RowMat out(count, task.num_conditions());
            {
              py::gil_scoped_release release;
              ds::Rng rng(seed);
              for (int i = 0; i < count; ++i) out.row(i) = task.sample_condition(rng).transpose();
            }
            return to_array(out);
          },
          py::arg("count"), py::arg("seed") = 1,
          "count conditions drawn from the task's distribution with ds::Rng(seed), (count, k); "
          "deterministic for a seed.")
      .def(
          "test_conditions",
          [](const TaskHandle& h, int count) {
            if (count < 0)
              throw ds::InvalidInput("test_conditions: count " + std::to_string(count) +
                                     ", expected >= 0");
            const ds::Task& task = t(h);
            const std::vector<ds::Vec> c = task.test_conditions(count);
            ds::RowMat out(static_cast<Eigen::Index>(c.size()), task.num_conditions());
            for (std::size_t i = 0; i < c.size(); ++i)
              out.row(static_cast<Eigen::Index>(i)) = c[i].transpose();
            return to_array(out);
          },
          py::arg("count") = 0,
          "The protocol's test conditions (what run() and dsrun use by default), (count, k); "
          "count 0: the task's protocol number.")
      .def(
          "check_condition",
          [](const TaskHandle& h, const py::object& y) {
            t(h).check_condition(y_of(h, y, "check_condition"));
          },
          py::arg("y"),
          "Raises ValueError naming the entry when y is not finite, lies outside the condition "
          "box or breaks the task's condition rules.")
      .def(
          "verify",
          [](const TaskHandle& h, const py::object& x, const py::object& y, double feas_tol,
             double bound_tol) {
            const ds::Vec xv = x_of(h, x, "verify"), yv = y_of(h, y, "verify");
            ds::VerifyOptions o;
            o.constraint_tol = feas_tol;
            o.bound_tol = bound_tol;
            ds::Verification v;
            {
              py::gil_scoped_release release;
              v = ds::verify(t(h), yv, xv, o);
            }
            return verification_dict(v);
          },
          py::arg("x"), py::arg("y"), py::arg("feas_tol") = ds::kDefaultFeasTol,
          py::arg("bound_tol") = ds::VerifyOptions{}.bound_tol,
          R"doc(Core's own verdict on x, independent of any solver (diffusolve/verify.hpp), as a dict:
feasible (finite, in bounds within bound_tol of each range, and max_violation <= feas_tol),
finite, in_bounds, max_violation = max(max g+, max |h|), violation V = sum max(g, 0) + sum |h|,
max_bound_violation, objective.)doc")
      .def(
          "diagnostics",
          [](const TaskHandle& h, const py::object& x, const py::object& y) {
            const ds::Vec xv = x_of(h, x, "diagnostics"), yv = y_of(h, y, "diagnostics");
            return t(h).diagnostics(xv, yv);
          },
          py::arg("x"), py::arg("y"),
          "The task's per-solution figures (e.g. clearance) as a dict; empty without the "
          "diagnostics capability.")
      .def(
          "_violation_batch",
          [](const TaskHandle& h, const py::object& x, const py::object& y) {
            const ds::Task& task = t(h);
            const ds::Mat xs = to_mat(x, task.num_variables(), "x given to torch_violation");
            const ds::Mat ys = to_mat(y, task.num_conditions(), "y given to torch_violation");
            if (xs.rows() != ys.rows())
              throw ds::InvalidInput("torch_violation: x has " + std::to_string(xs.rows()) +
                                     " rows, y " + std::to_string(ys.rows()));
            ds::Vec v(xs.rows());
            ds::RowMat grad = ds::RowMat::Zero(xs.rows(), task.num_variables());
            {
              py::gil_scoped_release release;
              const auto nz = task.jacobian_sparsity();
              const int ni = task.num_inequalities();
              ds::Vec g, hv, values;
              for (Eigen::Index b = 0; b < xs.rows(); ++b) {
                try {
                  task.constraint_jacobian_values(xs.row(b).transpose(), ys.row(b).transpose(), g,
                                                  hv, values);
                  double vb = 0;
                  for (Eigen::Index i = 0; i < g.size(); ++i) vb += std::max(g[i], 0.0);
                  for (Eigen::Index j = 0; j < hv.size(); ++j) vb += std::abs(hv[j]);
                  if (!std::isfinite(vb)) throw std::runtime_error("non-finite");
                  v[b] = vb;
                  for (std::size_t e = 0; e < nz.size(); ++e) {
                    const auto [r, c] = nz[e];
                    const double s = r < ni
                                         ? (g[r] > 0 ? 1.0 : 0.0)
                                         : (hv[r - ni] > 0 ? 1.0 : (hv[r - ni] < 0 ? -1.0 : 0.0));
                    if (s != 0) grad(b, c) += s * values[static_cast<Eigen::Index>(e)];
                  }
                } catch (const std::exception&) {
                  v[b] = std::numeric_limits<double>::quiet_NaN();
                  grad.row(b).setZero();
                }
              }
            }
            return py::make_tuple(to_array(v), to_array(grad));
          },
          py::arg("x"), py::arg("y"),
          "(V (B,), dV/dx (B, n)) for rows of x (B, n) and y (B, k), float64: the work of "
          "torch_violation.")
      .def("__repr__", [](const TaskHandle& h) {
        const ds::Task& task = t(h);
        return "<diffusolve.Task '" + task.name() + "' n=" + std::to_string(task.num_variables()) +
               " k=" + std::to_string(task.num_conditions()) +
               " inequalities=" + std::to_string(task.num_inequalities()) +
               " equalities=" + std::to_string(task.num_equalities()) + ">";
      });

  py::class_<PySolveResult>(m, "SolveResult",
                            "What solve() returns: the solver's point and claims, and core's "
                            "verification of the point.")
      .def_property_readonly(
          "x", [](const PySolveResult& s) { return to_array(s.r.x); },
          "The final point (n,) (the last iterate when the solve failed).")
      .def_property_readonly(
          "objective", [](const PySolveResult& s) { return s.r.objective; }, "J at x.")
      .def_property_readonly(
          "status", [](const PySolveResult& s) { return std::string(ds::to_string(s.r.status)); },
          "The solver's status: converged, acceptable, infeasible, iteration_limit, time_limit, "
          "numerical_error, error.")
      .def_property_readonly(
          "iterations", [](const PySolveResult& s) { return s.r.iterations; }, "Major iterations.")
      .def_property_readonly(
          "evaluations", [](const PySolveResult& s) { return s.r.evaluations; },
          "Objective evaluations (where the solver reports them).")
      .def_property_readonly(
          "feasible", [](const PySolveResult& s) { return s.v.feasible; },
          "Core's verdict on x (Task.verify at the solve's feas_tol), not the solver's claim.")
      .def_property_readonly(
          "success", [](const PySolveResult& s) { return ds::is_success(s.r.status, s.v); },
          "converged AND feasible: a verified local optimum (a record's 'success').")
      .def_property_readonly(
          "max_violation", [](const PySolveResult& s) { return s.v.max_violation; },
          "Core's max(max g+, max |h|) at x.")
      .def_property_readonly(
          "violation", [](const PySolveResult& s) { return s.v.violation; },
          "Core's V = sum max(g, 0) + sum |h| at x.")
      .def_property_readonly(
          "solve_time_s", [](const PySolveResult& s) { return s.r.wall_time_s; },
          "Wall time of the solve, s.")
      .def_property_readonly(
          "solver", [](const PySolveResult& s) { return s.solver; }, "The solver's name.")
      .def_property_readonly(
          "solver_code", [](const PySolveResult& s) { return s.r.solver_code; },
          "The solver's native return code.")
      .def_property_readonly(
          "solver_message", [](const PySolveResult& s) { return s.r.solver_message; },
          "The solver's native status text.")
      .def("__repr__", [](const PySolveResult& s) {
        return "<diffusolve.SolveResult " + s.solver + " " +
               std::string(ds::to_string(s.r.status)) +
               " objective=" + ds::format_number(s.r.objective) +
               " feasible=" + (s.v.feasible ? "True" : "False") +
               " iterations=" + std::to_string(s.r.iterations) +
               " solve_time_s=" + ds::format_number(s.r.wall_time_s) + ">";
      });

  m.def(
      "solve",
      [](const py::object& task_or_name, const py::object& x0, const py::object& y,
         const py::object& solver, double time_limit, double feas_tol,
         const py::kwargs& solver_options) {
        const std::shared_ptr<TaskHandle> h = task_from(task_or_name);
        const ds::Task& task = t(*h);
        const ds::Vec xv = x_of(*h, x0, "solve");
        const ds::Vec yv = y_of(*h, y, "solve");
        task.check_condition(yv);
        ds::check_point(task, xv, "x0 given to solve");
        if (!(time_limit >= 0) || !std::isfinite(time_limit))
          throw ds::InvalidInput("solve: time_limit " + std::to_string(time_limit) +
                                 ", expected a number of seconds >= 0 (0: none)");
        const bool protocol = solver.is_none();
        PySolveResult out;
        const std::string name =
            protocol ? ds::protocol_solver(task.spec()) : py::str(solver).cast<std::string>();
        ds::PluginDescription info;
        std::shared_ptr<ds::Solver> s = ds::load_solver(name, &info);
        if (protocol)
          ds::apply_options(*s, task.spec().protocol_solver_options,
                            "task '" + task.name() + "': protocol solver option");
        ds::apply_options(*s, option_assignments(solver_options),
                          "solver '" + s->name() + "' option");
        out.solver = s->name();
        ds::SolveContext ctx;
        ctx.time_limit_s = time_limit;
        ds::VerifyOptions vo;
        vo.constraint_tol = feas_tol;
        {
          py::gil_scoped_release release;
          std::unique_lock<std::mutex> lock(unsafe_solver_mutex(), std::defer_lock);
          if (!s->thread_safe()) lock.lock();
          const SolveBlasThreads blas;  // dsrun's BLAS threads (blas.hpp)
          out.r = s->solve(task, yv, xv, ctx);
          out.v = ds::verify(task, yv, out.r.x, vo);
        }
        return out;
      },
      py::arg("task"), py::arg("x0"), py::arg("y"), py::arg("solver") = py::none(),
      py::arg("time_limit") = 0.0, py::arg("feas_tol") = ds::kDefaultFeasTol, R"doc(
Refines the initial guess x0 (n,) for condition y (k,) into a local optimum, in this process
(the GIL is released while it runs).

task is a diffusolve.Task or a task name. solver is a solver plugin name or path ("ipopt",
"slsqp"); None (the default) is the task's protocol solver with the task's protocol options
(what dsrun uses without --solver: ipopt with hessian_approximation=exact for two_car). Other
keyword arguments are solver options (dsrun --solver-opt), e.g. solve(task, x0, y, "ipopt",
tol=1e-10, max_iter=500). time_limit: seconds (0: none). feas_tol: core's verification tolerance.

Returns a SolveResult (x, objective, status, iterations, feasible, solve_time_s, ...). Raises
ValueError for a wrong-size or non-finite x0, a y outside the condition box or an unknown
option; diffusolve.PluginError for a solver that cannot be loaded. Expected failures
(infeasible, iteration limit) are statuses, not exceptions.)doc");
}

}  // namespace dspy
