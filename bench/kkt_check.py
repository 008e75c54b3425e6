#!/usr/bin/env python3
"""Is each verified optimum of a run a KKT point? (issue 41: SLSQP's "converged" is not a KKT
certificate, and a Newton-type method cannot stop at once where stationarity fails.)

For every successful record of `dsrun ... --out DIR` (DIR/records.jsonl), fits multipliers by
least squares on the nearly active set (inequalities g_i > -ACTIVE_TOL with lambda >= 0, bounds
within 1e-6 of the range with z >= 0, equalities free) and prints the stationarity residual
max |grad J + J_act^T lambda| with the signs enforced ("signed") and without ("unsigned"), then
how many records exceed TOL.
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/kkt_check.py TASK DIR/records.jsonl
         [ACTIVE_TOL (1e-4)] [TOL (1e-4)]
"""
import json
import sys

import numpy as np
from scipy.optimize import lsq_linear

import diffusolve


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    task = diffusolve.Task(sys.argv[1])
    active_tol = float(sys.argv[3]) if len(sys.argv) > 3 else 1e-4
    tol = float(sys.argv[4]) if len(sys.argv) > 4 else 1e-4
    lo, hi = np.asarray(task.lower), np.asarray(task.upper)
    rng = hi - lo
    n = lo.size
    recs = [json.loads(l) for l in open(sys.argv[2])]
    bad = total = 0
    for r in (r for r in recs if r["success"]):
        x, y = np.array(r["x"]), np.array(r["y"])
        g, h = (np.asarray(v) for v in task.constraints(x, y))
        jac = np.asarray(task.constraint_jacobian(x, y))  # rows: g then h
        grad = np.asarray(task.objective_gradient(x, y))
        mi, me = g.size, h.size
        ag = np.where(g > -active_tol)[0]
        al = np.where(x - lo <= 1e-6 * rng)[0]
        au = np.where(hi - x <= 1e-6 * rng)[0]
        eye = np.eye(n)
        a = np.vstack([jac[mi:mi + me], jac[:mi][ag], -eye[al], eye[au]])
        lb = np.r_[np.full(me, -np.inf), np.zeros(len(ag) + len(al) + len(au))]
        sol = lsq_linear(a.T, -grad, bounds=(lb, np.inf), lsmr_tol="auto", tol=1e-14, max_iter=5000)
        signed = np.abs(a.T @ sol.x + grad).max()
        free = np.linalg.lstsq(a.T, -grad, rcond=None)[0]
        unsigned = np.abs(a.T @ free + grad).max()
        total += 1
        bad += signed > tol
        print("record %3d  J* %.6f  stationarity signed %.1e  unsigned %.1e  (%d active rows, %d bounds)"
              % (r["index"], r["objective"], signed, unsigned, len(ag), len(al) + len(au)))
    print("%d of %d verified optima have a signed stationarity residual above %g" % (bad, total, tol))


if __name__ == "__main__":
    main()
