"""diffusolve.run: plugin and Python generators scored by dsrun's protocol; errors; Ctrl-C."""
import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import diffusolve


def read_records(path):
    with open(path) as f:
        return sorted((json.loads(line) for line in f if line.strip()), key=lambda r: r["index"])


def test_callable_gives_the_records_dsrun_gives_from_the_same_guess_file(two_car, dsrun, tmp_path):
    """The issue's check: a callable returning a guess file's rows == `--generator file`."""
    h5py = pytest.importorskip("h5py")
    t = two_car
    conditions = t.test_conditions(4)
    per = 3
    rng = np.random.default_rng(11)
    x0 = rng.uniform(t.lower, t.upper, size=(4 * per, t.n))
    ys = np.repeat(conditions, per, axis=0)
    guesses = tmp_path / "guesses.h5"
    with h5py.File(guesses, "w") as f:
        f["x0"] = x0
        f["y"] = ys
    cli = tmp_path / "cli"
    subprocess.run([dsrun, "--task", "two_car", "--generator", "file", "--generator-opt",
                    "path=%s" % guesses, "--samples", str(4 * per), "--conditions", "4",
                    "--seed", "1", "-j", "2", "--out", str(cli), "--quiet"], check=True)

    def from_file(y, count, seed):  # the file generator's rule: the first rows made for y
        rows = np.flatnonzero(np.all(np.isclose(ys, y, rtol=1e-9, atol=0), axis=1))
        return x0[rows[:count]]

    py = tmp_path / "py"
    result = diffusolve.run(t, from_file, samples=4 * per, seed=1, test_conditions=4, jobs=2,
                            out=py)
    cli_records = read_records(cli / "records.jsonl")
    assert len(cli_records) == len(result.records) == 4 * per
    assert result.records == read_records(py / "records.jsonl")
    for a, b in zip(cli_records, result.records):
        assert a.keys() == b.keys()
        assert (a["index"], a["condition"], a["sample"], a["status"], a["success"]) == \
            (b["index"], b["condition"], b["sample"], b["status"], b["success"])
        assert a["x0"] == b["x0"] and a["y"] == b["y"]
        np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-12)
        assert abs(a["objective"] - b["objective"]) <= 1e-12
    assert sum(r["success"] for r in result.records) >= 1
    cli_summary = json.loads((cli / "summary.json").read_text())
    py_summary = json.loads((py / "summary.json").read_text())
    assert cli_summary.keys() == result.summary.keys() == py_summary.keys()
    assert cli_summary["provenance"].keys() == result.summary["provenance"].keys()
    for key in ["samples", "successes", "feasible_optimal_ratio", "best_objective", "seed",
                "conditions", "solver", "status_counts", "vendi_solutions"]:
        assert cli_summary[key] == result.summary[key], key
    assert result.summary["generator"] == "python:test_callable_gives_the_records_dsrun_gives_" \
        "from_the_same_guess_file.<locals>.from_file"
    gen = result.summary["provenance"]["plugins"]["generator"]
    assert gen["path"] == __file__ and len(gen["sha256"]) == 64
    assert "from_file" in result.summary["provenance"]["generator_provenance"]
    assert all(r["sample_time_s"] > 0 for r in result.records)


def test_plugin_generators_conditions_and_progress(two_car, tmp_path):
    y = two_car.sample_conditions(2, seed=4)
    calls = []
    r = diffusolve.run(two_car, "uniform", samples=5, seed=3, conditions=y, jobs=2,
                       progress=lambda done, total, ok: calls.append((done, total)))
    assert r.summary["generator"] == "uniform" and r.summary["conditions"] == 2
    assert [c[0] for c in calls] == [1, 2, 3, 4, 5] and all(c[1] == 5 for c in calls)
    assert [rec["index"] for rec in r.records] == list(range(5))
    assert [rec["condition"] for rec in r.records] == [0, 0, 0, 1, 1]
    np.testing.assert_array_equal(r.records[4]["y"], y[1])
    assert not r.interrupted and r.records_path == "" and r.workers == 2
    assert sum(r.summary["status_counts"].values()) == 5
    raw = diffusolve.run("two_car", "uniform", samples=4, seed=3, conditions=y, raw_only=True,
                         in_process=True)
    assert raw.summary["raw_only"] and {rec["status"] for rec in raw.records} == {"not_solved"}
    # The same guesses: condition 0's first two and condition 1's two (5 samples: 3 + 2).
    np.testing.assert_array_equal([rec["x0"] for rec in raw.records],
                                  [r.records[i]["x0"] for i in (0, 1, 3, 4)])
    near = diffusolve.run(two_car, "nearest", samples=2, seed=1, conditions=y[:1], jobs=1,
                          generator_options={"pool": 10})
    assert near.summary["generator"] == "nearest" and near.records[0]["raw_violation"] < 1
    mix = diffusolve.run(two_car, "uniform:0.5,nearest:0.5", samples=2, conditions=y[:1], jobs=1)
    assert len(mix.records) == 2


def test_bad_input_and_failing_callables(two_car):
    t = two_car
    y = t.sample_conditions(2, seed=4)

    def shape(y_, count, seed):
        return np.zeros((count, t.n - 1))
    with pytest.raises(ValueError, match=r"generator 'python:.*shape' called with y = .* returned "
                                         r"an array of shape \(1, 80\), expected \(1, 81\)"):
        diffusolve.run(t, shape, samples=2, conditions=y)

    def nan(y_, count, seed):
        out = np.tile(t.lower, (count, 1))
        out[0, 5] = np.nan
        return out
    with pytest.raises(ValueError, match=r"returned nan at row 0, column 5"):
        diffusolve.run(t, nan, samples=2, conditions=y)
    with pytest.raises(ValueError, match=r"returned a str"):
        diffusolve.run(t, lambda y_, c, s: "guesses", samples=2, conditions=y)

    def raises(y_, count, seed):
        raise ZeroDivisionError("my generator failed")
    with pytest.raises(ZeroDivisionError, match="my generator failed") as e:
        diffusolve.run(t, raises, samples=2, conditions=y)
    assert "python:test_bad_input_and_failing_callables.<locals>.raises" in e.value.__notes__[0]
    # A list of lists is an array too.
    ok = diffusolve.run(t, lambda y_, c, s: [list(t.lower)] * c, samples=2, conditions=y,
                        raw_only=True)
    assert len(ok.records) == 2
    with pytest.raises(TypeError, match="plugin name or a callable"):
        diffusolve.run(t, 42, samples=2)
    with pytest.raises(ValueError, match="--samples 0: expected at least 1"):
        diffusolve.run(t, "uniform", samples=0)
    with pytest.raises(ValueError, match=r"conditions\[0\]"):
        diffusolve.run(t, "uniform", samples=2, conditions=[t.condition_upper + 3])
    with pytest.raises(ValueError, match=r"conditions has shape \(2, 5\)"):
        diffusolve.run(t, "uniform", samples=2, conditions=np.zeros((2, 5)))
    with pytest.raises(ValueError, match="unknown option 'widht'"):
        diffusolve.run(t, "uniform", samples=2, generator_options={"widht": 2})
    with pytest.raises(ValueError, match="callable generator takes none"):
        diffusolve.run(t, nan, samples=2, generator_options={"data": "x"})
    with pytest.raises(diffusolve.PluginError, match="no generator plugin named 'unifrom'"):
        diffusolve.run(t, "unifrom", samples=2)


def test_progress_raising_stops_the_run_and_keeps_the_records_done(two_car, tmp_path):
    def progress(done, total, ok):
        if done == 2:
            raise RuntimeError("enough")
    with pytest.raises(RuntimeError, match="enough") as e:
        diffusolve.run(two_car, "uniform", samples=12, seed=1, jobs=1, out=tmp_path,
                       progress=progress)
    result = e.value.result
    assert result.interrupted and result.summary["interrupted"]
    assert len(result.records) == 2 and result.summary["samples"] == 2
    assert read_records(tmp_path / "records.jsonl") == result.records
    assert json.loads((tmp_path / "summary.json").read_text())["interrupted"]
    assert "2 of 12 solves done" in e.value.__notes__[-1]


SCRIPT = textwrap.dedent("""
    import json, sys, diffusolve
    out, slow = sys.argv[1], sys.argv[2] == "slow"
    # slow: solves that cannot finish (a tolerance no solve meets, no iteration limit)
    opts = {"tol": 1e-300, "acceptable_tol": 1e-300, "max_iter": 10**7} if slow else {}
    print("started", flush=True)
    try:
        diffusolve.run("two_car", "uniform", samples=40, seed=1, jobs=1, out=out,
                       solver="ipopt", solver_options=opts)
        print(json.dumps({"finished": True}))
    except KeyboardInterrupt as e:
        r = e.result
        print(json.dumps({"type": type(e).__name__, "message": str(e), "records": len(r.records),
                          "interrupted": r.interrupted, "summary": r.summary["interrupted"],
                          "indices": [x["index"] for x in r.records]}))
""")


def interrupt(tmp_path, slow, when, delay):
    """Runs SCRIPT, sends SIGINT once when() holds (+ delay); its last line and the wait."""
    p = subprocess.Popen([sys.executable, "-c", SCRIPT, str(tmp_path), "slow" if slow else ""],
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 120
        while not when() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(delay)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=60)
        return json.loads(out.strip().splitlines()[-1]), time.monotonic() - sent
    finally:
        if p.poll() is None:  # not stopped by the signal: end it (its workers die with it)
            p.kill()
            p.wait()


def test_ctrl_c_kills_the_solves_in_flight_and_keeps_those_done(tmp_path):
    records = pathlib.Path(tmp_path) / "records.jsonl"

    def two_done():
        return records.exists() and len(records.read_text().splitlines()) >= 2
    info, waited = interrupt(tmp_path, slow=False, when=two_done, delay=0.3)
    assert info["type"] == "RunInterrupted" and info["interrupted"] and info["summary"]
    assert 2 <= info["records"] < 40 and "of 40 solves done" in info["message"]
    assert sorted(r["index"] for r in read_records(records)) == info["indices"]
    assert json.loads((tmp_path / "summary.json").read_text())["interrupted"]
    # A solve that would never end is killed at once: the run does not wait for a result.
    slow_dir = tmp_path / "slow"
    slow_dir.mkdir()
    # (after 1.5 s the pool is solving: the signal reaches the pool, not the generation)
    info, waited = interrupt(slow_dir, slow=True, when=lambda: (slow_dir / "records.jsonl").exists(),
                             delay=1.5)
    assert info["type"] == "RunInterrupted" and info["records"] == 0
    assert waited < 5, waited


def test_the_gil_is_released_during_a_run(two_car):
    import threading
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)
    thread = threading.Thread(target=count)
    thread.start()
    t0 = time.monotonic()
    diffusolve.run(two_car, "uniform", samples=4, seed=2, jobs=2,
                   conditions=two_car.sample_conditions(2, seed=1))
    t1 = time.monotonic()
    done.set()
    thread.join()
    during = [t for t in ticks if t0 + 0.05 < t < t1 - 0.05]
    assert t1 - t0 > 0.3 and len(during) >= 0.1 * (t1 - t0 - 0.1) / 0.005
