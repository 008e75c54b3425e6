"""Task.torch_violation: the constraint violation V(x, y) as a differentiable PyTorch function."""

_function = None


def _violation_function():
    global _function
    if _function is not None:
        return _function
    import torch
    from torch.autograd.function import once_differentiable

    class TaskViolation(torch.autograd.Function):
        @staticmethod
        def forward(ctx, x, y, task):
            xd = x.detach().to(device="cpu", dtype=torch.float64).contiguous().numpy()
            yd = y.detach().to(device="cpu", dtype=torch.float64).contiguous().numpy()
            v, grad = task._violation_batch(xd, yd)
            ctx.save_for_backward(torch.from_numpy(grad))
            ctx.x_dtype, ctx.x_device = x.dtype, x.device
            return torch.from_numpy(v).to(dtype=x.dtype, device=x.device)

        @staticmethod
        @once_differentiable
        def backward(ctx, grad_v):
            (grad,) = ctx.saved_tensors
            g = grad_v.detach().to(device="cpu", dtype=torch.float64)[:, None] * grad
            return g.to(dtype=ctx.x_dtype, device=ctx.x_device), None, None

    _function = TaskViolation
    return _function


def torch_violation(self, x, y):
    """V(x, y) = sum max(g, 0) + sum |h| per row, differentiable in x (needs torch).

    x: a tensor (B, n), float64 or float32, any device; y: (B, k) or (k,) (one condition for
    every row). Returns a tensor (B,) of x's dtype and device. Its gradient with respect to x is
    J_g^T 1[g > 0] + J_h^T sign(h) per row (a subgradient where some g = 0 or h = 0); y gets no
    gradient.

    How: a torch.autograd.Function that evaluates the task plugin's own double-precision
    constraints and exact sparse constraint Jacobian (one Task.constraint_jacobian per row, the
    GIL released), the same V and gradient as the cdm generator's training loss
    (learn/include/diffusolve/learn/task_violation.hpp). It does not call the task's LibTorch
    companion (plugins/lib<task>.torch.so): passing tensors between python3-torch and the
    LibTorch the plugins link would tie the module to one torch build and a torch translation
    unit, and the exact constraints are what the solver sees (cr3bp's companion is a fixed-step
    RK4 approximation). float32 inputs are evaluated in float64 and rounded back. A row whose
    evaluation fails or is not finite gets V = NaN and a zero gradient.

    Example:
        x = model(noise, y)                      # (B, n), requires grad
        loss = task.torch_violation(x, y).mean()
        loss.backward()
    """
    try:
        import torch
    except ImportError as e:
        raise ImportError("Task.torch_violation needs PyTorch (Debian: apt-get install "
                          "python3-torch)") from e
    if not isinstance(x, torch.Tensor) or not isinstance(y, torch.Tensor):
        raise TypeError("torch_violation: x and y must be torch tensors, got %s and %s"
                        % (type(x).__name__, type(y).__name__))
    if x.dim() != 2 or x.shape[1] != self.n:
        raise ValueError("x given to torch_violation of task '%s' has shape %s, expected (B, %d)"
                         % (self.name, tuple(x.shape), self.n))
    if y.dim() == 1:
        y = y.unsqueeze(0).expand(x.shape[0], -1)
    if y.dim() != 2 or y.shape[1] != self.k or y.shape[0] != x.shape[0]:
        raise ValueError("y given to torch_violation of task '%s' has shape %s, expected (%d, %d) "
                         "or (%d,)" % (self.name, tuple(y.shape), x.shape[0], self.k, self.k))
    return _violation_function().apply(x, y, self)
