"""Benchmark: linearisation at many operating points, one mapped call vs a python-control loop.

The plant is the passenger-car variator on a viscous brake
(:func:`cvt_casadi.scenarios.variator_on_brake`).  ``N`` operating points (ratio from i_min to
i_max, brake-consistent speeds; the points need not be steady for a Jacobian comparison) are
linearised

* ``mapped``: :func:`cvt_casadi.linearize_batch`, one ``Function.map`` call of the model's exact
  Jacobian Function (algebraic elimination included);
* ``loop``: a Python loop of ``control.linearize`` on :func:`cvt_casadi.to_nlsys` (finite
  differences of the same CasADi Functions, one python-control call per point).

Prints JSON: medians over ``--repeats``, the ratio, and the max relative difference of the
A matrices (python-control's forward differences with ``eps = 1e-8``).  Run:
``python benchmarks/bench_linearize.py [--points 1000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import control
import numpy as np
from _common import environment

from cvt_casadi import linearize_batch, presets, scenarios, to_nlsys


def _points(model, n: int) -> tuple[np.ndarray, np.ndarray]:
    i_min, i_max = presets.passenger_car().variator.ratio_limits
    ratio = np.linspace(i_min + 0.01, i_max - 0.01, n)
    w_s = ratio * 50.0 / 0.2
    x = np.column_stack([ratio, ratio * w_s * 1.002, w_s])
    u = np.column_stack([np.full(n, 1.2e4), np.full(n, 1.2e4), np.full(n, 50.0)])
    return x, u


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print the JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    if args.points < 1 or args.repeats < 1:
        parser.error("--points and --repeats must be >= 1")
    model = scenarios.variator_on_brake(presets.passenger_car().variator,
                                        brake_coefficient=0.2, hold_ratio=False)
    x, u = _points(model, args.points)
    nlsys = to_nlsys(model)
    linearize_batch(model, x[:2], u[:2])  # warm-up (Function construction)
    mapped, loop = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        batch = linearize_batch(model, x, u)
        mapped.append(time.perf_counter() - start)
        start = time.perf_counter()
        fd = [control.linearize(nlsys, x[k], u[k], eps=1e-8).A for k in range(args.points)]
        loop.append(time.perf_counter() - start)
    rel = max(float(np.max(np.abs(batch["A"][k] - fd[k])) / np.max(np.abs(batch["A"][k])))
              for k in range(args.points))
    result = {
        "benchmark": "linearize_batch_vs_control_loop", "points": args.points,
        "repeats": args.repeats, "mapped_median_s": statistics.median(mapped),
        "loop_median_s": statistics.median(loop),
        "speedup": statistics.median(loop) / statistics.median(mapped),
        "max_rel_difference_A": rel, "mapped_runs_s": mapped, "loop_runs_s": loop,
        "control": control.__version__, **environment(),
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
