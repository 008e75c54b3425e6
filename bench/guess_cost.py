#!/usr/bin/env python3
"""What a guess costs the solver: its distance to the optimum it reaches, or its infeasibility?

Reads the records of `dsrun ... --out DIR` runs and prints, per run over its verified solves:
the median distance from the guess x0 to the solution x* (RMS over the variables of
|x0 - x*| / range, range = the box of the dataset's bounds), the raw violation V of the guesses
(mean and median over all of them), the solver's median iterations, and Spearman's rank
correlation of the iterations with the distance and with V, per guess (each run alone, then all
runs pooled). Issue 40's diagnostic: on two_car the learned guesses start as far from their optima
as nearest's, and what separates their iterations is their V.
Usage: bench/guess_cost.py BOUNDS.h5 DIR [DIR ...]   (BOUNDS.h5: a dataset of the runs' task)
e.g.   /usr/bin/python3 bench/guess_cost.py data/two_car/train.h5 /tmp/run-nearest /tmp/run-cdm
"""
import json
import os
import sys

import h5py
import numpy as np


def ranks(a):
    """Ranks 0..n-1 with ties averaged."""
    order = np.argsort(a, kind="mergesort")
    r = np.empty(len(a))
    r[order] = np.arange(len(a))
    for v in np.unique(a):
        m = a == v
        if m.sum() > 1:
            r[m] = r[m].mean()
    return r


def spearman(a, b):
    if len(a) < 3:
        return float("nan")
    return float(np.corrcoef(ranks(np.asarray(a, float)), ranks(np.asarray(b, float)))[0, 1])


def load(d, rng):
    summary = json.load(open(os.path.join(d, "summary.json")))
    recs = [json.loads(l) for l in open(os.path.join(d, "records.jsonl"))]
    v_all = np.array([r["raw_violation"] for r in recs], float)
    ok = [r for r in recs if r.get("success")]
    x0 = np.array([r["x0"] for r in ok], float)
    x = np.array([r["x"] for r in ok], float)
    dist = np.sqrt((((x0 - x) / rng) ** 2).mean(1))
    it = np.array([r["iterations"] for r in ok], float)
    v = np.array([r["raw_violation"] for r in ok], float)
    p = summary["provenance"]
    opts = p.get("generator_options", {})
    label = summary["generator"] + (" " + os.path.basename(opts["model"]) if opts.get("model") else "")
    return label, p.get("git_revision", "?"), len(recs), dist, it, v, v_all


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    b = h5py.File(sys.argv[1], "r")["bounds"]
    rng = b["upper"][:] - b["lower"][:]
    rng[rng <= 0] = 1.0
    runs = [load(d, rng) for d in sys.argv[2:]]
    print("%-24s %9s %7s %11s %9s %9s %9s %13s %11s" % ("run", "revision", "ok/all", "dist median",
          "V mean", "V median", "iter med", "rho(iter,d)", "rho(iter,V)"))
    for label, rev, n, dist, it, v, v_all in runs:
        print("%-24s %9s %7s %11.4f %9.3f %9.3f %9.1f %13.2f %11.2f" % (label, rev[:9], "%d/%d" % (len(it), n),
              np.median(dist), v_all.mean(), np.median(v_all), np.median(it), spearman(it, dist), spearman(it, v)))
    d = np.concatenate([r[3] for r in runs]); it = np.concatenate([r[4] for r in runs])
    v = np.concatenate([r[5] for r in runs])
    print("pooled over the %d verified solves: rho(iterations, distance) %.2f, rho(iterations, V) %.2f"
          % (len(it), spearman(it, d), spearman(it, v)))


if __name__ == "__main__":
    main()
