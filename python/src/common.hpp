// The Python module's shared pieces (python/src): conversions between numpy arrays and Eigen,
// option dictionaries, the Task handle. Everything here runs with the GIL held.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/types.hpp"

namespace dspy {

namespace py = pybind11;

/// A loaded task plugin (diffusolve.Task): the object and the file it came from.
struct TaskHandle {
  std::shared_ptr<ds::Task> task;
  ds::PluginDescription info;
};

/// A diffusolve.Task, or a task name / path loaded with ds::load_task.
std::shared_ptr<TaskHandle> task_from(const py::handle& task_or_name);
/// Loads a task by name or path and applies its options (a dict NAME -> value).
std::shared_ptr<TaskHandle> load_task_handle(const std::string& name_or_path,
                                             const py::dict& options);

/// A 1-D array of `size` float64 values; throws ds::InvalidInput naming `what` ("x given to
/// objective of task 'two_car'") for another shape or a value that is not a number.
ds::Vec to_vec(const py::handle& obj, Eigen::Index size, const std::string& what);
/// A 2-D array with `cols` columns (any number of rows), as above.
ds::Mat to_mat(const py::handle& obj, Eigen::Index cols, const std::string& what);
/// Copies into a new numpy array: (size,) and (rows, cols).
py::array_t<double> to_array(const ds::Vec& v);
py::array_t<double> to_array(const ds::Mat& m);
py::array_t<double> to_array(const ds::RowMat& m);

/// A Python value as option text: bool -> true/false, float -> repr (round trip), else str().
std::string option_text(const py::handle& value);
/// NAME=VALUE assignments from a dict, in its order.
std::vector<std::string> option_assignments(const py::dict& options);
/// Current option values NAME -> text.
py::dict options_dict(const ds::OptionSet& options);

/// The values of v for messages: "(1, 2.5, 3)".
std::string vec_text(const ds::Vec& v);

void bind_task(py::module_& m);
void bind_run(py::module_& m);
void bind_dataset(py::module_& m);

}  // namespace dspy
