"""diffusolve from Python: trajectory tasks, solvers, and the benchmark protocol.

The C++ library behind `dsrun`, as a Python package (docs/python.md):

  Task(name_or_path, **options)   a task plugin: dimensions, bounds, J, g, h and their exact
                                  derivatives, conditions, core's verification;
                                  task.torch_violation(x, y) for PyTorch (needs torch)
  solve(task, x0, y, solver=None, **solver_options) -> SolveResult
  run(task, generator, samples=600, seed=1, ...) -> RunResult
                                  the benchmark of `dsrun run`: generator is a plugin name
                                  ("uniform", "nearest", "cdm") or a Python callable
                                  gen(y, count, seed) -> ndarray (count, n), scored by the same
                                  protocol
  open_dataset(path) -> Dataset   a solution dataset's arrays (x, y, objective, verified, ...)
  PluginError                     a plugin not found or refused (ValueError: bad input)

Plugins given by name are found as dsrun finds them: $DIFFUSOLVE_PLUGIN_PATH first, then this
package's own plugin directory (appended to DIFFUSOLVE_PLUGIN_PATH at import, so that the
worker processes and the plugins that load others see it too), then the install directory.

Example:
    import diffusolve, numpy as np
    task = diffusolve.Task("two_car")
    def gen(y, count, seed):
        rng = np.random.default_rng(seed)
        return rng.uniform(task.lower, task.upper, size=(count, task.n))
    result = diffusolve.run(task, gen, samples=40, seed=1)
    print(result.summary["feasible_optimal_ratio"])
"""

import os as _os

from . import _paths


def _append_env_path(variable, directory):
    if not _os.path.isdir(directory):
        return
    parts = [p for p in _os.environ.get(variable, "").split(":") if p]
    if directory not in parts:
        _os.environ[variable] = ":".join(parts + [directory])


_append_env_path("DIFFUSOLVE_PLUGIN_PATH", _paths.plugin_dir)
_append_env_path("DIFFUSOLVE_DATA_PATH", _paths.data_dir)

from ._core import (  # noqa: E402
    Dataset,
    PluginError,
    SolveResult,
    Task,
    data_search_path,
    find_data_file,
    git_revision,
    list_plugins,
    open_dataset,
    plugin_search_path,
    solve,
    version,
)
from ._run import RunInterrupted, RunResult, run  # noqa: E402
from ._torch import torch_violation as _torch_violation  # noqa: E402

Task.torch_violation = _torch_violation

#: Solver status names by code (Dataset.status, ds::SolveStatus).
STATUS_NAMES = ("converged", "acceptable", "infeasible", "iteration_limit", "time_limit",
                "numerical_error", "error", "crashed", "timed_out", "not_solved")

__version__ = version()

__all__ = ["Task", "SolveResult", "Dataset", "PluginError", "RunResult", "RunInterrupted",
           "solve", "run", "open_dataset", "list_plugins", "plugin_search_path",
           "data_search_path", "find_data_file", "version", "git_revision", "STATUS_NAMES"]
