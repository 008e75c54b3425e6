"""diffusolve.Task: loading, dimensions, evaluations and their exact derivatives, errors."""
import os
import shutil

import numpy as np
import pytest

import diffusolve
from conftest import BUILD_DIR


def midpoint(task):
    return (task.lower + task.upper) / 2


def test_dimensions_bounds_names_protocol(two_car):
    t = two_car
    assert (t.name, t.n, t.k, t.num_inequalities, t.num_equalities) == ("two_car", 81, 6, 142, 0)
    assert t.lower.shape == t.upper.shape == (81,) and np.all(t.lower < t.upper)
    assert t.condition_lower.shape == t.condition_upper.shape == (6,)
    assert len(t.variable_names) == 81 and t.variable_names[0] == "t_f"
    assert t.condition_names == ["ox1", "oy1", "ox2", "oy2", "r1", "r2"]
    assert t.options == {"substeps": "1"}
    assert "exact_hessian" in t.capabilities and t.has_lagrangian_hessian
    assert t.protocol["solver"] == "ipopt" and t.protocol["conditions"] == 20
    assert t.path == str(BUILD_DIR / "plugins" / "libtwo_car.so")
    assert "two_car" in repr(t) and "n=81" in repr(t)
    assert "Task(name_or_path" in diffusolve.Task.__doc__


def test_options_change_dimensions():
    t = diffusolve.Task("two_car", substeps=2)
    assert t.options["substeps"] == "2" and t.num_inequalities == 142 + 140
    t.set_options(substeps=1)
    assert t.num_inequalities == 142


def test_found_like_dsrun_by_name_file_name_path_and_search_path(tmp_path, monkeypatch):
    plugin = BUILD_DIR / "plugins" / "libtwo_car.so"
    for spec in ["two_car", "libtwo_car.so", str(plugin)]:
        assert diffusolve.Task(spec).path == str(plugin)
    # $DIFFUSOLVE_PLUGIN_PATH comes first, as for dsrun.
    shutil.copy(plugin, tmp_path / "libmy_task.so")
    monkeypatch.setenv("DIFFUSOLVE_PLUGIN_PATH",
                       str(tmp_path) + ":" + os.environ["DIFFUSOLVE_PLUGIN_PATH"])
    assert diffusolve.Task("my_task").path == str(tmp_path / "libmy_task.so")
    assert str(tmp_path) == diffusolve.plugin_search_path()[0]


def test_refused_plugins_raise_plugin_error(tmp_path):
    with pytest.raises(diffusolve.PluginError, match="no task plugin named 'no_such_task'") as e:
        diffusolve.Task("no_such_task")
    assert e.value.code == "not_found" and isinstance(e.value, RuntimeError)
    assert str(BUILD_DIR / "plugins" / "libno_such_task.so") in str(e.value)
    junk = tmp_path / "libjunk.so"
    junk.write_bytes(b"not an ELF file")
    with pytest.raises(diffusolve.PluginError) as e:
        diffusolve.Task(str(junk))
    assert e.value.code == "not_loadable" and str(junk) in str(e.value)
    with pytest.raises(diffusolve.PluginError) as e:  # a solver is not a task
        diffusolve.Task(str(BUILD_DIR / "plugins" / "libsolver_ipopt.so"))
    assert e.value.code == "wrong_kind"


def test_bad_input_raises_value_error_naming_it(two_car):
    t, x, y = two_car, midpoint(two_car), two_car.condition_lower
    with pytest.raises(ValueError, match=r"x given to objective of task 'two_car' has shape "
                                         r"\(80,\), expected \(81,\)"):
        t.objective(x[:-1], y)
    with pytest.raises(ValueError, match=r"y given to constraints of task 'two_car' has shape "
                                         r"\(7,\), expected \(6,\)"):
        t.constraints(x, np.zeros(7))
    with pytest.raises(ValueError, match=r"has shape \(1, 81\), expected \(81,\)"):
        t.objective_gradient(x[None, :], y)
    with pytest.raises(ValueError, match="x given to verify .* is a str"):
        t.verify("abc", y)
    with pytest.raises(ValueError, match="unknown option 'speed'.*known options: substeps"):
        diffusolve.Task("two_car", speed=3)
    with pytest.raises(ValueError, match="substeps=0"):
        diffusolve.Task("two_car", substeps=0)
    with pytest.raises(ValueError, match="format 'coo'"):
        t.constraint_jacobian(x, y, format="coo")
    with pytest.raises(ValueError, match="lambda_g given to lagrangian_hessian"):
        t.lagrangian_hessian(x, y, np.zeros(3), np.zeros(0))
    with pytest.raises(ValueError, match="outside|box|expected"):
        t.check_condition(t.condition_upper + 1)


def central_jacobian(f, x, eps=1e-6):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_derivatives_are_exact(two_car):
    t = two_car
    rng = np.random.default_rng(5)
    y = t.sample_conditions(1, seed=2)[0]
    x = rng.uniform(t.lower, t.upper)
    grad = t.objective_gradient(x, y)
    np.testing.assert_allclose(grad, central_jacobian(lambda v: np.array(t.objective(v, y)), x),
                               atol=1e-7)
    jac = t.constraint_jacobian(x, y)
    assert jac.shape == (142, 81)
    g_of = lambda v: t.constraints(v, y)[0]  # noqa: E731
    np.testing.assert_allclose(jac, central_jacobian(g_of, x), atol=1e-6 * max(1, abs(jac).max()))
    csr = t.constraint_jacobian(x, y, format="csr")
    np.testing.assert_array_equal(csr.toarray(), jac)
    rows, cols, values = t.constraint_jacobian(x, y, format="triplets")
    dense = np.zeros_like(jac)
    dense[rows, cols] = values
    np.testing.assert_array_equal(dense, jac)
    r2, c2 = t.jacobian_sparsity()
    np.testing.assert_array_equal(r2, rows)
    np.testing.assert_array_equal(c2, cols)
    # The Hessian of the Lagrangian against differences of its gradient.
    lg = rng.uniform(0, 1, t.num_inequalities)
    lag_grad = lambda v: (2.0 * t.objective_gradient(v, y)  # noqa: E731
                          + t.constraint_jacobian(v, y).T @ lg)
    hess = t.lagrangian_hessian(x, y, lg, np.zeros(0), sigma=2.0)
    np.testing.assert_allclose(hess, hess.T)
    np.testing.assert_allclose(hess, central_jacobian(lag_grad, x),
                               atol=1e-5 * max(1, abs(hess).max()))
    np.testing.assert_allclose(
        t.lagrangian_hessian(x, y, lg, np.zeros(0), sigma=2.0, format="csr").toarray(), hess)


def test_constraints_verify_and_conditions(two_car):
    t = two_car
    a, b = t.sample_conditions(5, seed=7), t.sample_conditions(5, seed=7)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (5, 6) and not np.array_equal(a, t.sample_conditions(5, seed=8))
    assert np.all(a >= t.condition_lower) and np.all(a <= t.condition_upper)
    for y in a:
        t.check_condition(y)
    assert t.test_conditions().shape == (20, 6) and t.test_conditions(3).shape == (3, 6)
    x, y = midpoint(t), a[0]
    g, h = t.constraints(x, y)
    assert g.shape == (142,) and h.shape == (0,)
    v = t.verify(x, y)
    assert v["violation"] == pytest.approx(np.maximum(g, 0).sum())
    assert v["max_violation"] == pytest.approx(max(g.max(), 0))
    assert v["objective"] == t.objective(x, y) and v["in_bounds"] and v["finite"]
    assert v["feasible"] == (v["max_violation"] <= 1e-5)
    assert not t.verify(t.upper + 1, y)["in_bounds"]
    assert set(t.diagnostics(x, y)) != set()
