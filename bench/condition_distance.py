#!/usr/bin/env python3
"""How far a sweep's test conditions are from a dataset's conditions: per test condition, the
Euclidean distance in y scaled to [0, 1] over the dataset's condition box (the metric of the
generator `nearest`) to the nearest dataset condition. 0 would mean the test condition is in the set.
Usage: bench/condition_distance.py SWEEP_OUT TASK DATASET.h5
e.g.   /usr/bin/python3 bench/condition_distance.py /tmp/bench-two_car two_car data/two_car/train.h5
"""
import glob, json, sys
import h5py
import numpy as np

out, task, data = sys.argv[1:4]
f = h5py.File(data, "r")
c = f["conditions"][:]
lo, hi = f["bounds/condition_lower"][:], f["bounds/condition_upper"][:]
scale = np.where(hi > lo, hi - lo, 1.0)
ys = {}
for p in glob.glob(f"{out}/cells/{task}/*/uniform/seed-*/records.jsonl"):
    for line in open(p):
        r = json.loads(line)
        ys[tuple(r["y"])] = 1
d = sorted(float(np.min(np.linalg.norm((c - np.array(y)) / scale, axis=1))) for y in ys)
print(f"sweep {out}, task {task}, dataset {data} ({len(c)} conditions): {len(d)} test conditions")
print("nearest dataset condition, scaled distance: min %.3f, median %.3f, max %.3f" % (d[0], d[len(d) // 2], d[-1]))
