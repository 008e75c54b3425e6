#!/usr/bin/env python3
"""Train a small PyTorch generator on two_car's solutions and benchmark it like ours.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/train_and_benchmark.py

A conditional MLP x = f(y, z) (z ~ N(0, I) noise, so that one condition gets many different
guesses) learns from data/two_car/train.h5, the shipped verified optima, for about a minute:
each step draws 8 noise vectors per condition and fits the closest of the 8 predictions to the
optimum (a winner-takes-all loss, which keeps the modes apart instead of averaging them), plus a
small weight on the task's constraint violation V of those predictions through
task.torch_violation (differentiable in x). Then diffusolve.run scores it as a Python callable
by the protocol that scores our own generators (the task's test conditions, its solver, core's
verification) next to the `nearest` and `uniform` plugins, and prints the table.
"""
import argparse
import time

import numpy as np
import torch

import diffusolve


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train-seconds", type=float, default=60.0)
    ap.add_argument("--samples", type=int, default=60, help="guesses per generator (20 conditions)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    args = ap.parse_args()
    torch.manual_seed(0)

    task = diffusolve.Task("two_car")
    data = diffusolve.open_dataset("two_car/train.h5")
    lo, hi = torch.tensor(task.lower), torch.tensor(task.upper)
    ylo, yhi = torch.tensor(task.condition_lower), torch.tensor(task.condition_upper)
    # Everything in [-1, 1]: x over the variable box, y over the condition box.
    xs = (2 * (torch.tensor(data.x[data.verified]) - lo) / (hi - lo) - 1).float()
    ys = (2 * (torch.tensor(data.y[data.verified]) - ylo) / (yhi - ylo) - 1).float()
    print("training on %d verified optima of %s for %.0f s" % (len(xs), task.name,
                                                               args.train_seconds))

    noise, width, k = 16, 256, 8
    model = torch.nn.Sequential(
        torch.nn.Linear(task.k + noise, width), torch.nn.SiLU(),
        torch.nn.Linear(width, width), torch.nn.SiLU(),
        torch.nn.Linear(width, width), torch.nn.SiLU(),
        torch.nn.Linear(width, task.n), torch.nn.Tanh())
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    batch, v_rows, v_weight = 256, 32, 1e-3
    start, step = time.monotonic(), 0
    while time.monotonic() - start < args.train_seconds:
        idx = torch.randint(len(xs), (batch,))
        y, x = ys[idx], xs[idx]
        z = torch.randn(batch, k, noise)
        pred = model(torch.cat([y[:, None, :].expand(-1, k, -1), z], dim=2))  # (batch, k, n)
        err = ((pred - x[:, None, :]) ** 2).mean(dim=2)
        best = pred[torch.arange(batch), err.argmin(dim=1)]
        fit = err.min(dim=1).values.mean()
        # V of the winners, in the task's units (float64 through the task plugin).
        xb = lo + (best[:v_rows].double() + 1) / 2 * (hi - lo)
        yb = ylo + (y[:v_rows].double() + 1) / 2 * (yhi - ylo)
        violation = task.torch_violation(xb, yb).mean()
        loss = fit + v_weight * violation.float()
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        if step % 500 == 0:
            print("  step %5d  %5.1f s  fit %.5f  V %.4f" % (step, time.monotonic() - start,
                                                          fit.item(), violation.item()))
    model.eval()

    def mlp(y, count, seed):
        """count guesses for condition y: the MLP at count noise draws of this seed."""
        g = torch.Generator().manual_seed(seed)
        yn = (2 * (torch.tensor(y) - ylo) / (yhi - ylo) - 1).float()
        with torch.no_grad():
            out = model(torch.cat([yn.expand(count, -1), torch.randn(count, noise, generator=g)],
                                  dim=1))
        return (lo + (out.double() + 1) / 2 * (hi - lo)).numpy()

    rows = []
    for name, generator in (("mlp (Python)", mlp), ("nearest", "nearest"), ("uniform", "uniform")):
        t0 = time.monotonic()
        r = diffusolve.run(task, generator, samples=args.samples, seed=1, jobs=args.jobs)
        rows.append((name, r.summary, time.monotonic() - t0))

    print("\n%s, %d guesses over %d test conditions, solver %s\n" % (
        task.name, args.samples, rows[0][1]["conditions"], rows[0][1]["solver"]))
    head = ("generator", "success", "time/success", "solve median", "raw V median", "raw feas.",
            "Vendi sol.", "best J", "run")
    print("%-13s %9s %12s %12s %12s %9s %10s %8s %6s" % head)
    for name, s, wall in rows:
        print("%-13s %8.1f%% %11.3fs %11.3fs %12.3g %8.1f%% %10.2f %8.3f %5.0fs" % (
            name, 100 * s["feasible_optimal_ratio"], s["time_s"]["median"] or float("nan"),
            s["solve_time_s"]["median"] or float("nan"), s["violation_raw"]["median"],
            100 * s["feasible_ratio_raw"], s["vendi_solutions"], s["best_objective"] or np.nan,
            wall))
    print("\n(time/success: sampling + solving of a successful guess, median; raw V: the "
          "constraint violation of the guesses before solving; docs/protocol.md)")


if __name__ == "__main__":
    main()
