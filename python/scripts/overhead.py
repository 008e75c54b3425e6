#!/usr/bin/env python3
"""The wall time of diffusolve.run against dsrun on the same run (docs/python.md).

    PYTHONPATH=build/python /usr/bin/python3 python/scripts/overhead.py [--samples 200] [--repeats 1]

Runs `dsrun --task two_car --generator uniform --samples 200 --seed 1` and the same run through
diffusolve.run (the plugin, and a Python callable returning the plugin's guesses), in an
order that alternates between repeats, and prints each median wall time (the dsrun process from
start to exit; the Python call from entry to return) and the Python path's cost against dsrun.
"""
import argparse
import pathlib
import statistics
import subprocess
import time

import numpy as np

import diffusolve
from diffusolve import _paths


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="two_car")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--dsrun", default=str(pathlib.Path(_paths.plugin_dir).parent / "dsrun"))
    args = ap.parse_args()
    task = diffusolve.Task(args.task)

    # The callable returns the uniform plugin's own guesses (taken from a raw-only run), so that
    # the three runs solve the same guesses and differ only in the path.
    raw = diffusolve.run(task, "uniform", samples=args.samples, seed=1, raw_only=True)
    guesses = {}
    for r in raw.records:
        guesses.setdefault(tuple(r["y"]), []).append(r["x0"])

    def uniform(y, count, seed):
        return np.array(guesses[tuple(y)][:count])

    times = {"dsrun": [], "diffusolve.run (plugin)": [], "diffusolve.run (callable)": []}
    results = {}
    def cli():
        subprocess.run([args.dsrun, "--task", args.task, "--generator", "uniform", "--samples",
                        str(args.samples), "--seed", "1", "--quiet"], check=True)

    runs = [("dsrun", cli),
            ("diffusolve.run (plugin)", lambda: diffusolve.run(args.task, "uniform",
                                                               samples=args.samples, seed=1)),
            ("diffusolve.run (callable)", lambda: diffusolve.run(args.task, uniform,
                                                                 samples=args.samples, seed=1))]
    for i in range(args.repeats):
        for key, fn in (runs if i % 2 == 0 else runs[::-1]):  # alternating order against drift
            t0 = time.monotonic()
            out = fn()
            times[key].append(time.monotonic() - t0)
            if out is not None:
                results[key] = out
    base = statistics.median(times["dsrun"])
    print("%s, %d guesses, seed 1, %d repeat(s), median wall time:" % (args.task, args.samples,
                                                                       args.repeats))
    for key, ts in times.items():
        t = statistics.median(ts)
        extra = "" if key == "dsrun" else "  %+.1f%% against dsrun" % (100 * (t / base - 1))
        ok = results[key].summary["successes"] if key in results else None
        print("  %-26s %7.2f s%s%s" % (key, t, extra, "" if ok is None else
                                        "  (%d successes)" % ok))


if __name__ == "__main__":
    main()
