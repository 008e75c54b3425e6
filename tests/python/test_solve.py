"""diffusolve.solve: a local optimum from a guess, verified by core; errors; the GIL released."""
import threading
import time

import numpy as np
import pytest

import diffusolve


@pytest.fixture(scope="module")
def start(two_car):
    """A condition and a guess near a shipped optimum of it."""
    d = diffusolve.open_dataset("two_car/train.h5")
    return d.y[0], d.x[0], d.objective[0]


def test_solve_converges_to_a_verified_optimum(two_car, start):
    y, x_opt, j_opt = start
    r = diffusolve.solve(two_car, x_opt, y)
    assert r.status == "converged" and r.feasible and r.success and r.solver == "ipopt"
    assert r.x.shape == (81,) and r.objective == pytest.approx(two_car.objective(r.x, y))
    assert r.iterations > 0 and r.solve_time_s > 0 and r.max_violation <= 1e-5
    assert two_car.verify(r.x, y)["feasible"]
    slsqp = diffusolve.solve("two_car", x_opt, y, solver="slsqp")
    assert slsqp.solver == "slsqp" and slsqp.feasible
    assert slsqp.objective == pytest.approx(j_opt, rel=1e-6)  # from the optimum it stays there
    stopped = diffusolve.solve(two_car, (two_car.lower + two_car.upper) / 2, y, "ipopt", max_iter=2)
    assert stopped.status == "iteration_limit" and stopped.iterations == 2 and not stopped.success
    assert "ipopt" in repr(r) and "converged" in repr(r)


def test_bad_input_raises(two_car, start):
    y, x, _ = start
    with pytest.raises(ValueError, match=r"x given to solve of task 'two_car' has shape \(3,\)"):
        diffusolve.solve(two_car, x[:3], y)
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="x0 given to solve"):
        diffusolve.solve(two_car, bad, y)
    with pytest.raises(ValueError, match="y given to solve"):
        diffusolve.solve(two_car, x, y[:2])
    with pytest.raises(ValueError):
        diffusolve.solve(two_car, x, two_car.condition_upper + 5)
    with pytest.raises(ValueError, match="unknown option 'tolerance'"):
        diffusolve.solve(two_car, x, y, "ipopt", tolerance=1e-3)
    with pytest.raises(diffusolve.PluginError, match="no solver plugin named 'snopt'"):
        diffusolve.solve(two_car, x, y, "snopt")
    with pytest.raises(TypeError, match="diffusolve.Task or a task name"):
        diffusolve.solve(42, x, y)


def test_the_gil_is_released_while_solving(two_car, start):
    y, _, _ = start
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    x0 = (two_car.lower + two_car.upper) / 2
    thread = threading.Thread(target=count)
    t0 = time.monotonic()
    thread.start()
    r = diffusolve.solve(two_car, x0, y, "ipopt", hessian_approximation="exact")
    t1 = time.monotonic()
    done.set()
    thread.join()
    assert r.solve_time_s > 0.05
    during = [t for t in ticks if t0 + 0.02 < t < t1 - 0.02]
    assert len(during) >= 0.1 * (t1 - t0 - 0.04) / 0.005, (len(during), t1 - t0)
