"""Benchmark: the step-by-step sampled-data harness against the mapaccum one, side by side.

The PI ratio loop of ``tests/test_sampled.py`` on the bench variator
(``scenarios.variator_on_power_source``, Ide shift law, ratio steps 1.0 -> 0.7 -> 1.5 -> 2.1
-> 0.6, 10.5 s at dt = 10 ms, noise 1e-3 on the ratio, actuator delay 2 samples) is run by

* ``mapaccum``: :func:`controllers.sampled.run` (one ``Function.mapaccum`` call),
* ``stepwise``: :func:`controllers.sampled.run_stepwise` on ``as_sampled`` of the same
  controller (a Python loop: one controller call and one ``Simulator.step`` per sample),

each ``--repeats`` times (build included, as a user calls them); medians, the ratio
stepwise / mapaccum, the harness overhead per sample (stepwise wall time minus its plant and
controller time, per sample; it includes building the Simulator and assembling the result,
spread over the samples), the controller's median and p99 time per call, and the largest
difference between the two results relative to each signal's scale.

Run: ``python benchmarks/bench_stepwise.py [--repeats 5] [--quick]``.
"""

from __future__ import annotations

import json
import statistics
import sys
import time

import numpy as np
from _common import environment, parse_run_options

from controllers.pi import RatioPIGains
from controllers.sampled import as_sampled, pi_controller, run, run_stepwise
from cvt_casadi import TimeSeries, presets, scenarios
from cvt_casadi.linearize import operating_point

DT = 0.01
STEPS = TimeSeries([0, 0.5, 3, 5.5, 8], [1.0, 0.7, 1.5, 2.1, 0.6], "previous")


def main(argv=None) -> dict:
    _, repeats = parse_run_options(__doc__, argv, repeats=5, quick_repeats=2,
                                   repeats_help="timed runs per harness (default 5)",
                                   quick_help="2 repeats")
    params = presets.passenger_car().variator.replace(shift_law="ide")
    plant = scenarios.variator_on_power_source(params, initial_ratio=1.0)
    w_s = (10e3 / 0.2) ** 0.5
    op = operating_point(plant, {"ratio": 1.0, "secondary_force": 1.2e4},
                         guess={"primary_speed": w_s, "secondary_speed": w_s,
                                "primary_force": 1.2e4})
    ctrl = pi_controller(params, DT, RatioPIGains(bandwidth=5.0, integral_corner=1.5))
    kw = dict(x0=op.x, inputs=op.u, delay_steps=2, noise_std={"ratio": 1e-3}, seed=7)
    times = {"mapaccum": [], "stepwise": []}
    overhead, ctrl_median, ctrl_p99 = [], [], []
    res = {}
    for _ in range(repeats):
        for name in times:
            tic = time.perf_counter()
            if name == "mapaccum":
                res[name] = run(plant, ctrl, STEPS, 10.5, **kw)
            else:
                res[name] = run_stepwise(plant, as_sampled(ctrl), STEPS, 10.5, **kw)
            times[name].append(time.perf_counter() - tic)
        meta = res["stepwise"].meta
        n = meta["samples"]
        spent = meta["plant_time_s"] + float(np.sum(res["stepwise"]["controller_wall_time"][:-1]))
        overhead.append((meta["wall_time_s"] - spent) / n)
        ctrl_median.append(meta["controller_time_median_s"])
        ctrl_p99.append(meta["controller_time_p99_s"])
    diff = max(float(np.max(np.abs(res["stepwise"][k] - res["mapaccum"][k]))
                   / max(1.0, float(np.max(np.abs(res["mapaccum"][k])))))
               for k in res["mapaccum"].names)
    median = {k: statistics.median(v) for k, v in times.items()}
    out = {
        "benchmark": "stepwise_harness", "samples": res["stepwise"].meta["samples"], "dt": DT,
        "repeats": repeats,
        "mapaccum_median_s": median["mapaccum"], "stepwise_median_s": median["stepwise"],
        "stepwise_over_mapaccum": median["stepwise"] / median["mapaccum"],
        "stepwise_per_sample_ms": 1e3 * median["stepwise"] / res["stepwise"].meta["samples"],
        "harness_overhead_per_sample_us": 1e6 * statistics.median(overhead),
        "controller_median_us": 1e6 * statistics.median(ctrl_median),
        "controller_p99_us": 1e6 * statistics.median(ctrl_p99),
        "max_scaled_difference": diff,
        "environment": environment(),
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
