"""diffusolve.open_dataset: a solution dataset's arrays and attributes; bad files refused."""
import numpy as np
import pytest

import diffusolve
from conftest import SOURCE_DIR


def test_shipped_dataset_by_name_and_path():
    d = diffusolve.open_dataset("two_car/train.h5")
    assert d.path == str(SOURCE_DIR / "data" / "two_car" / "train.h5")
    n = len(d)
    assert n > 1000 and d.x.shape == (n, 81) and d.y.shape == (n, 6)
    for a in (d.objective, d.verified, d.condition, d.guess, d.max_violation, d.status,
              d.iterations, d.time_s, d.proposer, d.job):
        assert a.shape == (n,)
    assert d.verified.dtype == np.bool_ and d.verified.all()  # a training set: verified only
    np.testing.assert_array_equal(d.y, d.conditions[d.condition])
    md = d.metadata
    assert md["task"] == "two_car" and md["n"] == 81 and md["k"] == 6 and md["kind"] == "training"
    assert isinstance(md["solver_options"], dict) and md["lower"].shape == (81,)
    assert diffusolve.STATUS_NAMES[int(d.status[0])] == "converged"
    assert np.all(d.objective <= 12 + 1e-9)  # the task's training filter J <= 12
    same = diffusolve.open_dataset(d.path, task="two_car")
    np.testing.assert_array_equal(same.x, d.x)
    assert "two_car" in repr(d)


def test_bad_files_raise_value_error(tmp_path):
    with pytest.raises(ValueError, match="nope.h5"):
        diffusolve.open_dataset(str(tmp_path / "nope.h5"))
    src = SOURCE_DIR / "data" / "two_car" / "train.h5"
    cut = tmp_path / "cut.h5"
    cut.write_bytes(src.read_bytes()[:100000])
    with pytest.raises(ValueError, match="cut.h5"):
        diffusolve.open_dataset(str(cut))
    with pytest.raises(ValueError, match="quadrotor"):
        diffusolve.open_dataset(str(src), task="quadrotor")
