#!/usr/bin/env python3
"""How far a method's guesses start from the optima they reach, and what the solver pays for it.

Reads the cells of a `dsrun bench` sweep (OUT/cells/TASK/SOLVER/METHOD/seed-*/records.jsonl) and
prints, per method over all seeds' verified solves: the distance from the guess x0 to the
solution x* (RMS over the variables of |x0 - x*| / range, range = the task's box from the
dataset's bounds), its q25 and median, the median distance from the guess to the nearest
optimum of the dataset (any condition; over at most 400 guesses: a guess nearer its x* than
that copies no training optimum), and the solver's evaluations (q25, median). Then, for
the optima reached from uniform starts, the distance to the nearest optimum of the dataset
(any condition): where the closest training optimum lies, the start a nearest-neighbour lookup
in the training set would give (compare with bench/warm_start_curve.sh's cost per distance).
Usage: bench/guess_distance.py SWEEP_OUT TASK SOLVER BOUNDS.h5   (the bounds of a dataset of TASK)
e.g.   /usr/bin/python3 bench/guess_distance.py /tmp/bench-cr3bp cr3bp slsqp data/cr3bp/train.h5
"""
import glob
import json
import os
import sys

import h5py
import numpy as np


def nearest(solutions, data, rng):
    """RMS-over-range distance of each solution to the nearest x of the dataset's attempts."""
    f = h5py.File(data, "r")
    a = f["attempts"]
    keep = a["verified"][:].astype(bool)
    t = a["x"][:][keep].astype(float) / rng
    out = []
    for x in np.asarray(solutions) / rng:  # one at a time: (optima x dataset x n) is large
        out.append(np.sqrt(np.mean((t - x) ** 2, axis=1)).min())
    return np.array(out), len(t)


def main(out, task, solver, bounds):
    b = h5py.File(bounds, "r")["bounds"]
    rng = b["upper"][:] - b["lower"][:]
    rng[~(rng > 0)] = 1.0
    uniform = []
    base = os.path.join(out, "cells", task, solver)
    print("sweep %s, task %s, solver %s: verified solves of every seed" % (out, task, solver))
    print("%-16s %6s %12s %14s %14s %12s %14s" % ("method", "solves", "dist q25", "dist median",
                                                   "to-data median", "evals q25", "evals median"))
    for method in sorted(os.listdir(base)):
        dist, evals, guesses = [], [], []
        for f in sorted(glob.glob(os.path.join(base, method, "seed-*", "records.jsonl"))):
            for line in open(f):
                r = json.loads(line)
                if not r["success"]:
                    continue
                x0 = np.array([np.nan if v is None else v for v in r["x0"]], dtype=float)
                x = np.array([np.nan if v is None else v for v in r["x"]], dtype=float)
                dist.append(np.sqrt(np.mean(((x0 - x) / rng) ** 2)))
                guesses.append(x0)
                evals.append(r["evaluations"])
                if method == "uniform":
                    uniform.append(x)
        if not dist:
            continue
        d, e = np.array(dist), np.array(evals)
        step = -(-len(guesses) // 400)  # at most 400
        to_data, _ = nearest(guesses[::step], bounds, rng)
        print("%-16s %6d %12.4f %14.4f %14.4f %12.0f %14.0f" % (
            method, len(d), np.quantile(d, 0.25), np.median(d), np.nanmedian(to_data),
            np.quantile(e, 0.25), np.median(e)))
    if uniform:
        d, rows = nearest(uniform, bounds, rng)
        print("nearest optimum of %s (%d verified rows, any condition) to the %d optima reached "
              "from uniform: q25 %.4f, median %.4f, q75 %.4f" % (bounds, rows, len(d),
                                                                 *np.quantile(d, [0.25, 0.5, 0.75])))


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(*sys.argv[1:])
