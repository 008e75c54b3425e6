"""Compares two diffusolve datasets with h5py: same attempts (job, condition, guess, seed, x,
objective, violation, status, iterations, verified) and conditions. Solver wall time may differ.
Usage: compare_datasets.py A.h5 B.h5  (exit 0 when equal, 1 with the first difference)."""
import sys

import h5py
import numpy as np

a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
for f in (a, b):
    assert f.attrs["schema"] in (b"diffusolve-dataset", "diffusolve-dataset"), f.filename
    assert int(f.attrs["schema_version"]) == 1
for key in ("task", "num_variables", "num_conditions", "seed", "collection_key"):
    if a.attrs[key] != b.attrs[key]:
        sys.exit(f"attribute {key} differs: {a.attrs[key]!r} vs {b.attrs[key]!r}")
if not np.array_equal(a["conditions"][:], b["conditions"][:]):
    sys.exit("conditions differ")
nan_ok = {"x", "objective", "max_violation"}
for key in ("job", "condition", "guess", "guess_seed", "x", "objective", "max_violation",
            "status", "iterations", "verified"):
    u, v = a["attempts/" + key][:], b["attempts/" + key][:]
    if u.shape != v.shape:
        sys.exit(f"attempts/{key}: shapes {u.shape} vs {v.shape}")
    if not np.array_equal(u, v, equal_nan=key in nan_ok):
        bad = np.flatnonzero(~np.isclose(u, v, rtol=0, atol=0, equal_nan=key in nan_ok).reshape(len(u), -1).all(axis=1))
        sys.exit(f"attempts/{key} differs at rows {bad[:5]}")
jobs = a["attempts/job"][:]
if len(np.unique(jobs)) != len(jobs):
    sys.exit("duplicate jobs")
print(f"equal: {len(jobs)} attempts, {int(a['attempts/verified'][:].sum())} verified")
