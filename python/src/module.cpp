// diffusolve._core — the pybind11 extension behind the Python package `diffusolve`
// (python/diffusolve/__init__.py re-exports it; docs/python.md). This file: the module, the
// mapping of C++ exceptions to Python ones, and the conversions every binding uses.
#include <cmath>
#include <sstream>

#include "blas.hpp"
#include "common.hpp"
#include "diffusolve/experiment/run.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/verify.hpp"

namespace dspy {

namespace {

py::array_t<double, py::array::c_style | py::array::forcecast> numeric_array(
    const py::handle& obj, const std::string& what) {
  auto arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!arr)
    throw ds::InvalidInput(what + " is a " + std::string(py::str(obj.get_type().attr("__name__"))) +
                           ", expected an array of numbers");
  return arr;
}

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i)
    s += (i ? ", " : "") + std::to_string(a.shape(i)) + (a.ndim() == 1 ? "," : "");
  return s + ")";
}

const char* code_name(ds::PluginErrorCode c) {
  switch (c) {
    case ds::PluginErrorCode::kNotFound:
      return "not_found";
    case ds::PluginErrorCode::kNotLoadable:
      return "not_loadable";
    case ds::PluginErrorCode::kNoEntry:
      return "no_entry";
    case ds::PluginErrorCode::kAbiMismatch:
      return "abi_mismatch";
    case ds::PluginErrorCode::kWrongKind:
      return "wrong_kind";
    case ds::PluginErrorCode::kCreateFailed:
      return "create_failed";
    case ds::PluginErrorCode::kUnsafeFile:
      return "unsafe_file";
  }
  return "unknown";
}

}  // namespace

ds::Vec to_vec(const py::handle& obj, Eigen::Index size, const std::string& what) {
  const auto arr = numeric_array(obj, what);
  if (arr.ndim() != 1 || arr.shape(0) != size)
    throw ds::InvalidInput(what + " has shape " + shape_text(arr) + ", expected (" +
                           std::to_string(size) + ",)");
  return Eigen::Map<const ds::Vec>(arr.data(), size);
}

ds::Mat to_mat(const py::handle& obj, Eigen::Index cols, const std::string& what) {
  const auto arr = numeric_array(obj, what);
  if (arr.ndim() != 2 || arr.shape(1) != cols)
    throw ds::InvalidInput(what + " has shape " + shape_text(arr) + ", expected (rows, " +
                           std::to_string(cols) + ")");
  return Eigen::Map<const ds::RowMat>(arr.data(), arr.shape(0), cols);
}

py::array_t<double> to_array(const ds::Vec& v) {
  py::array_t<double> a(v.size());
  if (v.size() > 0) std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

py::array_t<double> to_array(const ds::RowMat& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  if (m.size() > 0) std::copy(m.data(), m.data() + m.size(), a.mutable_data());
  return a;
}

py::array_t<double> to_array(const ds::Mat& m) {
  return to_array(ds::RowMat(m));
}

std::string option_text(const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::float_>(value)) return py::repr(value).cast<std::string>();
  return py::str(value).cast<std::string>();
}

std::vector<std::string> option_assignments(const py::dict& options) {
  std::vector<std::string> out;
  for (const auto& [k, v] : options)
    out.push_back(py::str(k).cast<std::string>() + "=" + option_text(v));
  return out;
}

py::dict options_dict(const ds::OptionSet& options) {
  py::dict d;
  for (const auto& [k, v] : options.values()) d[py::str(k)] = v;
  return d;
}

std::string vec_text(const ds::Vec& v) {
  std::string s = "(";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + ds::format_number(v[i]);
  return s + ")";
}

}  // namespace dspy

PYBIND11_MODULE(_core, m) {
  namespace py = pybind11;
  m.doc() = "The C++ extension of the package diffusolve (import diffusolve, not this module).";
  // The one feasibility tolerance of verification (ds::kDefaultFeasTol), the Python defaults'.
  m.attr("DEFAULT_FEAS_TOL") = ds::kDefaultFeasTol;

  static py::exception<ds::PluginError> plugin_error(m, "PluginError", PyExc_RuntimeError);
  plugin_error.doc() =
      "A plugin (task, solver or generator) was not found or was refused: not loadable, no entry "
      "symbol, another ABI version, the wrong kind, unsafe file permissions, or its creation "
      "failed. The message names the plugin and every path tried; `code` says which "
      "(not_found, not_loadable, no_entry, abi_mismatch, wrong_kind, create_failed, "
      "unsafe_file).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ds::PluginError& e) {
      py::object err = py::handle(plugin_error.ptr())(e.what());
      err.attr("code") = dspy::code_name(e.code());
      PyErr_SetObject(plugin_error.ptr(), err.ptr());
    } catch (const ds::InvalidInput& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def("version", &ds::version, "diffusolve's version, e.g. '0.1.0'.");
  m.def("git_revision", &ds::git_revision, "The git revision the module was built from.");
  m.def("plugin_search_path", &ds::plugin_search_path,
        "The directories searched for plugins given by name, in order (existing ones only): "
        "$DIFFUSOLVE_PLUGIN_PATH (the package appends its own plugin directory), then the "
        "install directory.");
  m.def("data_search_path", &ds::data_search_path,
        "The directories searched for shipped data (datasets, models), in order.");
  m.def("find_data_file", &ds::find_data_file, py::arg("relative"),
        "The path of a shipped data file (e.g. 'two_car/train.h5') on the data search path; "
        "'' when absent.");
  m.def(
      "list_plugins",
      [] {
        std::vector<std::string> errors;
        py::list out;
        for (const auto& d : ds::discover_plugins(&errors)) {
          py::dict e;
          e["kind"] = std::string(ds::to_string(d.kind));
          e["name"] = d.name;
          e["path"] = d.path;
          e["description"] = d.description;
          out.append(e);
        }
        return out;
      },
      "Every plugin on the search path, as dicts with kind, name, path and description (what "
      "`dsrun list` prints).");

  dspy::init_blas_threads();
  dspy::bind_task(m);
  dspy::bind_run(m);
  dspy::bind_dataset(m);
}
