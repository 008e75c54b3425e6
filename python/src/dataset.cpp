// diffusolve.open_dataset: a solution dataset (HDF5, dataset/README.md) as numpy arrays.
#include "diffusolve/dataset.hpp"
#include "common.hpp"
#include "diffusolve/files.hpp"

namespace dspy {

namespace {

struct PyDataset {
  std::string path;
  py::object x, y, objective, verified, condition, guess, max_violation, status, iterations, time_s,
      proposer, job, conditions;
  py::dict metadata;
  py::ssize_t size = 0;
};

template <class T, class F>
py::array_t<T> column(const ds::Dataset& d, F get) {
  py::array_t<T> a(static_cast<py::ssize_t>(d.attempts.size()));
  T* out = a.mutable_data();
  for (std::size_t i = 0; i < d.attempts.size(); ++i) out[i] = static_cast<T>(get(d.attempts[i]));
  return a;
}

py::object json_object(const std::string& text) {
  return py::module_::import("json").attr("loads")(text.empty() ? std::string("{}") : text);
}

}  // namespace

void bind_dataset(py::module_& m) {
  py::class_<PyDataset>(m, "Dataset", R"doc(
A solution dataset (what dsrun collect writes and dsrun train learns from), read by
open_dataset(). One row per solve attempt, as numpy arrays:
  x (N, n) the solver's final point, y (N, k) its condition, objective (N,), verified (N,) bool
  (converged and accepted by core's verification), condition (N,) row of `conditions`, guess (N,),
  max_violation (N,), status (N,) int (STATUS_NAMES[code]), iterations (N,), time_s (N,) solver
  wall time, proposer (N,) mixture component, job (N,);
conditions (C, k) the collection's conditions, and metadata: a dict of the file's attributes
(task, n, k, bounds, kind, seed, solver, generator, their options as dicts, git_revision, ...).
)doc")
      .def_readonly("path", &PyDataset::path, "The file read.")
      .def_readonly("x", &PyDataset::x, "Final points (N, n), float64.")
      .def_readonly("y", &PyDataset::y, "Each attempt's condition (N, k).")
      .def_readonly("objective", &PyDataset::objective, "J at x (N,); NaN where not evaluated.")
      .def_readonly("verified", &PyDataset::verified,
                    "(N,) bool: converged AND accepted by core's verification.")
      .def_readonly("condition", &PyDataset::condition, "(N,) row of `conditions`.")
      .def_readonly("guess", &PyDataset::guess, "(N,) index of the guess within its condition.")
      .def_readonly("max_violation", &PyDataset::max_violation,
                    "(N,) max constraint / bound violation at x.")
      .def_readonly("status", &PyDataset::status,
                    "(N,) solver status codes; diffusolve.STATUS_NAMES[code] names them.")
      .def_readonly("iterations", &PyDataset::iterations, "(N,) solver iterations.")
      .def_readonly("time_s", &PyDataset::time_s, "(N,) solver wall time, s.")
      .def_readonly("proposer", &PyDataset::proposer,
                    "(N,) which mixture component proposed the guess (0 for one generator).")
      .def_readonly("job", &PyDataset::job, "(N,) condition * guesses_per_condition + guess.")
      .def_readonly("conditions", &PyDataset::conditions, "The collection's conditions (C, k).")
      .def_readonly("metadata", &PyDataset::metadata, "The file's attributes as a dict.")
      .def("__len__", [](const PyDataset& d) { return d.size; })
      .def("__repr__", [](const PyDataset& d) {
        return "<diffusolve.Dataset " + d.path + ": " + std::to_string(d.size) + " attempts of " +
               py::str(d.metadata["task"]).cast<std::string>() + ">";
      });

  m.def(
      "open_dataset",
      [](const std::string& path, const std::string& task) {
        // A shipped file by its relative name ("two_car/train.h5") when no such path exists.
        std::string file = path;
        if (!ds::file_exists(file)) {
          const std::string found = ds::find_data_file(path);
          if (!found.empty()) file = found;
        }
        ds::Dataset d;
        {
          py::gil_scoped_release release;
          d = ds::read_dataset(file, task);
        }
        const ds::DatasetInfo& info = d.info;
        PyDataset out;
        out.path = file;
        out.size = static_cast<py::ssize_t>(d.attempts.size());
        const Eigen::Index n = info.num_variables, k = info.num_conditions;
        ds::RowMat x(static_cast<Eigen::Index>(d.attempts.size()), n);
        ds::RowMat y(static_cast<Eigen::Index>(d.attempts.size()), k);
        for (std::size_t i = 0; i < d.attempts.size(); ++i) {
          const ds::Attempt& a = d.attempts[i];
          x.row(static_cast<Eigen::Index>(i)) = a.x.transpose();
          y.row(static_cast<Eigen::Index>(i)) =
              d.conditions.at(static_cast<std::size_t>(a.condition)).transpose();
        }
        ds::RowMat c(static_cast<Eigen::Index>(d.conditions.size()), k);
        for (std::size_t i = 0; i < d.conditions.size(); ++i)
          c.row(static_cast<Eigen::Index>(i)) = d.conditions[i].transpose();
        out.x = to_array(x);
        out.y = to_array(y);
        out.conditions = to_array(c);
        out.objective = column<double>(d, [](const ds::Attempt& a) { return a.objective; });
        out.verified = column<bool>(d, [](const ds::Attempt& a) { return a.verified; });
        out.condition = column<std::int32_t>(d, [](const ds::Attempt& a) { return a.condition; });
        out.guess = column<std::int32_t>(d, [](const ds::Attempt& a) { return a.guess; });
        out.max_violation = column<double>(d, [](const ds::Attempt& a) { return a.max_violation; });
        out.status = column<std::int8_t>(d, [](const ds::Attempt& a) { return a.status; });
        out.iterations = column<std::int32_t>(d, [](const ds::Attempt& a) { return a.iterations; });
        out.time_s = column<double>(d, [](const ds::Attempt& a) { return a.time_s; });
        out.proposer = column<std::int8_t>(d, [](const ds::Attempt& a) { return a.proposer; });
        out.job = column<std::uint64_t>(d, [](const ds::Attempt& a) { return a.job; });
        py::dict md;
        md["task"] = info.task;
        md["n"] = info.num_variables;
        md["k"] = info.num_conditions;
        md["lower"] = to_array(info.lower);
        md["upper"] = to_array(info.upper);
        md["condition_lower"] = to_array(info.condition_lower);
        md["condition_upper"] = to_array(info.condition_upper);
        md["kind"] = info.kind;
        md["seed"] = info.seed;
        md["guesses_per_condition"] = info.guesses_per_condition;
        md["solver"] = info.solver;
        md["generator"] = info.generator;
        md["solver_options"] = json_object(info.solver_options);
        md["task_options"] = json_object(info.task_options);
        md["generator_options"] = json_object(info.generator_options);
        md["collection_key"] = info.collection_key;
        md["git_revision"] = info.git_revision;
        md["created_utc"] = info.created_utc;
        md["command"] = info.command;
        md["machine"] = info.machine;
        md["filter"] = info.filter;
        md["source_sha256"] = info.source_sha256;
        md["shard_index"] = info.shard_index;
        md["shard_count"] = info.shard_count;
        md["time_limit_s"] = info.time_limit_s;
        md["feas_tol"] = info.feas_tol;
        out.metadata = md;
        return out;
      },
      py::arg("path"), py::arg("task") = "", R"doc(
Reads a solution dataset (HDF5, dataset/README.md) into a diffusolve.Dataset of numpy arrays
(x, y, objective, verified, ..., metadata). path is a file, or a shipped file's name on the
data search path ("two_car/train.h5"). task, when given, must be the file's task. Raises
ValueError naming the file for a missing, damaged (the integrity seal is checked first) or
foreign file.

Example:
    d = diffusolve.open_dataset("two_car/train.h5")
    x_ok, y_ok = d.x[d.verified], d.y[d.verified]
)doc");
}

}  // namespace dspy
