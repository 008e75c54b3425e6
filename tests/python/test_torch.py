"""Task.torch_violation: V(x, y) differentiable in PyTorch. SKIPPED where torch is missing."""
import numpy as np
import pytest

import diffusolve
from conftest import SHIPPED_TASKS


def random_points(task, rows, seed):
    rng = np.random.default_rng(seed)
    y = task.sample_conditions(rows, seed=seed)
    return rng.uniform(task.lower, task.upper, size=(rows, task.n)), y


@pytest.mark.parametrize("name", SHIPPED_TASKS)
def test_gradient_matches_central_differences(torch, name):
    """The issue's check: 1e-6 relative, on every shipped task."""
    task = diffusolve.Task(name)
    x, y = random_points(task, 2, seed=3)
    xt = torch.tensor(x, dtype=torch.float64, requires_grad=True)
    yt = torch.tensor(y, dtype=torch.float64)
    v = task.torch_violation(xt, yt)
    assert v.shape == (2,) and v.dtype == torch.float64 and torch.all(v > 0)
    (v * torch.tensor([1.0, 2.0], dtype=torch.float64)).sum().backward()
    grad = xt.grad.numpy()
    eps = 1e-6 * (task.upper - task.lower)
    for b, weight in ((0, 1.0), (1, 2.0)):
        # Every coordinate's central difference in one batched call: rows x + eps e_i, x - eps e_i.
        plus = x[b] + np.diag(eps)
        minus = x[b] - np.diag(eps)
        yy = torch.tensor(np.tile(y[b], (task.n, 1)))
        vp = task.torch_violation(torch.tensor(plus), yy).numpy()
        vm = task.torch_violation(torch.tensor(minus), yy).numpy()
        fd = weight * (vp - vm) / (2 * eps)
        scale = np.abs(grad[b]).max()
        assert scale > 0
        worst = np.abs(fd - grad[b]).max() / scale
        assert worst <= 1e-6, (name, b, worst, int(np.abs(fd - grad[b]).argmax()))


def test_value_dtype_device_and_shapes(torch, two_car):
    t = two_car
    x, y = random_points(t, 3, seed=1)
    v = t.torch_violation(torch.tensor(x), torch.tensor(y))
    for b in range(3):
        assert v[b].item() == pytest.approx(t.verify(x[b], y[b])["violation"], rel=1e-12)
    x32 = torch.tensor(x, dtype=torch.float32, requires_grad=True)
    v32 = t.torch_violation(x32, torch.tensor(y[0]))  # one condition (k,) for every row
    assert v32.dtype == torch.float32 and v32.shape == (3,)
    v32.sum().backward()
    assert x32.grad.dtype == torch.float32 and torch.all(torch.isfinite(x32.grad))
    np.testing.assert_allclose(v32.detach().numpy()[0], v[0].item(), rtol=1e-5)
    with pytest.raises(ValueError, match=r"x given to torch_violation of task 'two_car' has shape "
                                         r"\(3, 80\), expected \(B, 81\)"):
        t.torch_violation(torch.zeros(3, 80), torch.tensor(y))
    with pytest.raises(ValueError, match=r"y given to torch_violation"):
        t.torch_violation(torch.tensor(x), torch.zeros(2, 6))
    with pytest.raises(TypeError, match="torch tensors"):
        t.torch_violation(x, y)
    assert "autograd.Function" in diffusolve.Task.torch_violation.__doc__


def test_gradient_descent_on_v_reaches_feasibility(torch, two_car):
    """What a PyTorch user trains with: steps on V make guesses feasible (V drops to ~0)."""
    t = two_car
    x, y = random_points(t, 4, seed=9)
    xt = torch.tensor(x, requires_grad=True)
    yt = torch.tensor(y)
    lo, hi = torch.tensor(t.lower), torch.tensor(t.upper)
    opt = torch.optim.Adam([xt], lr=0.02)
    first = t.torch_violation(xt, yt).detach()
    for _ in range(300):
        opt.zero_grad()
        t.torch_violation(xt, yt).sum().backward()
        opt.step()
        with torch.no_grad():
            xt.copy_(torch.max(torch.min(xt, hi), lo))
    last = t.torch_violation(xt, yt).detach()
    assert torch.all(last < 0.05 * first), (first, last)
