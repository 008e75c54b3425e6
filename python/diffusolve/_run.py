"""diffusolve.run: the benchmark of `dsrun run`, for plugin and Python generators."""

import inspect
import json
import os
import shlex
import sys

from . import _core


class RunResult:
    """What run() returns.

    summary       a dict with the keys of summary.json (feasible_optimal_ratio, time_s,
                  solve_time_s, vendi_solutions, violation_raw, status_counts, failures,
                  conditions, provenance, ...); "interrupted": True when Ctrl-C stopped the run
    records       a list of dicts with the keys of records.jsonl (index, condition, sample, y,
                  status, success, feasible, objective, violation, raw_violation, iterations,
                  solve_time_s, sample_time_s, x0, x, ...), in index order: one per solve done
    records_path  OUT/records.jsonl, or "" when run() was given no out directory
    interrupted   True when the run was stopped before every solve was done
    workers       the number of worker processes used
    """

    def __init__(self, raw):
        self.summary = json.loads(raw["summary"])
        self.records = json.loads(raw["records"])
        self.records_path = raw["records_path"]
        self.interrupted = bool(raw["interrupted"])
        self.workers = raw["workers"]

    def __repr__(self):
        s = self.summary
        return ("<diffusolve.RunResult %s / %s / %s: %d of %d successes (%.1f%%), %d records%s>"
                % (s["task"], s["generator"], s["solver"], s["successes"], s["samples"],
                   100.0 * s["feasible_optimal_ratio"], len(self.records),
                   ", interrupted" if self.interrupted else ""))


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run: the solves in flight were killed, those done are kept.

    `result` is the RunResult of the solves done (summary["interrupted"] is True), and the
    out directory, when one was given, holds them too (records.jsonl, summary.json).
    """

    def __init__(self, message, result):
        super().__init__(message)
        self.result = result


def _describe_callable(fn):
    target = fn
    while hasattr(target, "func") and not hasattr(target, "__code__"):  # functools.partial
        target = target.func
    qualname = getattr(target, "__qualname__", None) or type(target).__qualname__
    module = getattr(target, "__module__", None) or type(target).__module__
    try:
        source = inspect.getsourcefile(target) or ""
    except TypeError:
        try:
            source = inspect.getsourcefile(type(target)) or ""
        except TypeError:
            source = ""
    try:
        line = inspect.getsourcelines(target)[1]
    except (OSError, TypeError):
        line = 0
    if source and not os.path.isfile(source):
        source = ""  # "<stdin>", "<string>": no file to name and hash
    where = " (%s:%d)" % (source, line) if source else ""
    return qualname, "Python callable %s.%s%s" % (module, qualname, where), source


def run(task, generator, samples=600, seed=1, conditions=None, solver=None, jobs=None, *,
        test_conditions=0, time_limit=None, hard_timeout=None, feas_tol=_core.DEFAULT_FEAS_TOL,
        solver_options=None, generator_options=None, out=None, raw_only=False,
        in_process=False, save_trajectories=False, progress=None, name=None, hint="none"):
    """Runs the benchmark of `dsrun run`: generate, solve, verify, summarise.

    task       a diffusolve.Task, or a task name or path
    generator  a generator plugin's name or path ("uniform", "nearest", "cdm", a mixture
               "uniform:0.3,nearest:0.7"), or a Python callable gen(y, count, seed) returning
               an array (count, n) of finite guesses for condition y (an ndarray (k,)); seed is
               the condition's derived seed, as a plugin gets it
    samples    initial guesses over all conditions (spread round-robin)
    seed       the run's seed (each condition's generator seed is derived from it)
    conditions an array (C, k) of conditions; None: the task's protocol test conditions
               (test_conditions of them; 0: the task's number)
    solver     a solver plugin name or path; None: the task's protocol solver and its options
    jobs       worker processes (None: every core)
    time_limit per-solve limit, s (None: the task's protocol limit); hard_timeout: kill a solve
               after this many s (None: 1.5 x time limit + 1)
    feas_tol   core's verification tolerance
    solver_options, generator_options   dicts NAME -> value (dsrun --solver-opt, --generator-opt;
               e.g. {"data": "two_car/train.h5"} for nearest, {"model": F} for dm and cdm)
    out        a directory for records.jsonl and summary.json (as dsrun run --out)
    raw_only   only verify the raw guesses (no solver: dsrun --raw-only)
    in_process solve in this process (debugging; no crash isolation)
    save_trajectories  also OUT/trajectories.jsonl (needs out)
    progress   a callable progress(done, total, successes), called as each solve completes
    name       a callable generator's name in the summary and provenance (default
               "python:<qualname>")
    hint       a callable's guesses are "none" (default) or "near_optimal" (the solvers then use
               their warm-start profile, as --generator-opt hint=near_optimal does for `file`)

    A callable is scored by the same protocol as a plugin: it is called in this process once per
    condition (with the GIL; the sampling time is measured around the call), its guesses are
    solved in forked worker processes as every run's are (the GIL is released while they run),
    the records have the same schema, and the provenance names it (module, name, source file
    and its SHA-256). The same guesses give the same records as `dsrun run --generator file`.

    Returns a RunResult (summary, records). Raises ValueError for bad settings, a wrong-size
    condition, an unknown option, or a callable returning the wrong shape or a non-finite
    value; the callable's own exception as it raised it (with a note naming the call);
    diffusolve.PluginError for a plugin that cannot be loaded. Ctrl-C kills the solves in flight
    and raises RunInterrupted (a KeyboardInterrupt) whose `result` holds the solves done.
    Guesses are all generated before the first solve (as dsrun does), so an exception from the
    generator comes before any solve.
    """
    gen_name, provenance, source = "", "", ""
    if not isinstance(generator, str):
        if not callable(generator):
            raise TypeError("generator: expected a plugin name or a callable gen(y, count, seed), "
                            "got a %s" % type(generator).__name__)
        qualname, provenance, source = _describe_callable(generator)
        gen_name = name if name is not None else "python:" + qualname
    elif name is not None:
        raise ValueError("name is for a callable generator; a plugin is named by itself")
    raw = _core._run(
        task, generator, int(samples), int(seed), conditions, int(test_conditions), solver,
        dict(solver_options or {}), dict(generator_options or {}),
        0 if jobs is None else int(jobs),
        -1.0 if time_limit is None else float(time_limit),
        -1.0 if hard_timeout is None else float(hard_timeout),
        float(feas_tol), bool(raw_only), bool(in_process), "" if out is None else str(out),
        bool(save_trajectories), progress, gen_name, hint, source, provenance,
        shlex.join([sys.executable] + sys.argv) + " (diffusolve.run)")
    result = RunResult(raw)
    error = raw["error"]
    if error is not None:
        done = "%d of %d solves done" % (len(result.records), int(samples))
        where = " (and in %s)" % result.records_path if result.records_path else ""
        if isinstance(error, KeyboardInterrupt):
            raise RunInterrupted("diffusolve.run interrupted: %s; they are in .result%s"
                                 % (done, where), result) from error
        error.result = result
        if hasattr(error, "add_note"):
            error.add_note("diffusolve.run stopped: %s; they are in .result%s" % (done, where))
        raise error
    return result
