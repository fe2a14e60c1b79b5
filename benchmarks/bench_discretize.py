"""Benchmark: discrete-time step Functions of ``cvt_casadi.discretize``, method by method.

For the whole vehicle (``Powertrain(passenger_car(), initial_speed=15, initial_ratio=0.9)``,
constant throttle and pressure commands) and the bench variator
(``scenarios.variator_on_power_source``), at the NMPC sample time dt = 10 ms, each method

* ``rk4`` with 1, 10 and 90 sub-steps (90 is what the stiff slip mode needs for stability at
  10 ms: h |lambda| < 2.8 with lambda down to -2.5e4 1/s),
* ``collocation`` Radau IIA and Gauss-Legendre of degree 3 (one interval, Newton inside),
* ``cvodes`` (one SUNDIALS step, rtol = atol = 1e-8)

is timed for: building the Function, one call (median over a loop of calls), a mapped batch of
1000 steps serially (``F.map(1000)``) and on two threads (``F.map(1000, "thread", 2)``), and the
error of one step against ``simulate`` (rtol 1e-12) relative to the nominals.  Medians over
``--repeats``; ratios are to the cvodes step of the same plant (> 1: slower than cvodes) and
thread / serial.

``closed_loop_wltc``: the baseline closed loop over the WLTC class 3b (torque converter) with
this tree, and with ``--before PATH`` also with another checkout of the project (e.g. the
commit before the plant-interface refactor: ``git worktree add /tmp/before 187f9e3``), each in
its own Python process, model build once, the run timed ``--cycle-repeats`` times; medians and
``after_over_before`` side by side.

Run: ``python benchmarks/bench_discretize.py [--repeats 5] [--quick] [--before PATH]``.
"""

from __future__ import annotations

import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np
from _common import environment, median_time, parse_run_options

import cvt_casadi as cc
from cvt_casadi import presets, scenarios
from cvt_casadi.powertrain import Powertrain

DT = 0.01
BATCH = 1000
METHODS = {
    "rk4_1": ("rk4", {"substeps": 1}),
    "rk4_10": ("rk4", {"substeps": 10}),
    "rk4_90": ("rk4", {"substeps": 90}),
    "radau3": ("collocation", {"degree": 3, "scheme": "radau"}),
    "legendre3": ("collocation", {"degree": 3, "scheme": "legendre"}),
    "cvodes": ("cvodes", {}),
}


def _plants() -> dict:
    car = presets.passenger_car()
    vehicle = Powertrain(car, initial_speed=15.0, initial_ratio=0.9).model
    bench = scenarios.variator_on_power_source(car.variator, initial_ratio=1.2)
    return {
        "vehicle": (vehicle, {"throttle": 0.25, "primary_pressure_command": 1.1e6,
                              "secondary_pressure_command": 1.5e6, "lockup_command": 1.0}),
        "bench_variator": (bench, {"primary_force": 1.15e4, "secondary_force": 1.0e4}),
    }


def _plant_block(model, inputs: dict, repeats: int) -> dict:
    u = model.vector("input", inputs)
    p = model.default_vector("parameter")
    nominal = model.nominal_vector("state")
    # start on the slow manifold (0.3 s after the start), as a sampled-data loop would
    settled = cc.simulate(model, [0.0, 0.3], inputs=inputs, rtol=1e-12, atol=1e-12)
    x0 = np.array([settled[n][-1] for n in model.names("state")])
    ref = cc.simulate(model, [0.0, DT], inputs=inputs, x0=x0, rtol=1e-12, atol=1e-12)
    x_ref = np.array([ref[n][-1] for n in model.names("state")])
    rng = np.random.default_rng(0)
    X = x0[:, None] * (1.0 + 1e-3 * rng.standard_normal((model.nx, BATCH)))
    U = np.repeat(u[:, None], BATCH, axis=1)
    P = np.repeat(p[:, None], BATCH, axis=1)
    out = {}
    for label, (method, kw) in METHODS.items():
        builds = []
        for _ in range(repeats):
            start = time.perf_counter()
            F = cc.discretize(model, DT, method, **kw)
            builds.append(time.perf_counter() - start)
        x_next = np.array(F(x0, u, p)[0]).ravel()
        serial, threaded = F.map(BATCH), F.map(BATCH, "thread", 2)
        serial(X, U, P)  # warm-up (allocations)
        threaded(X, U, P)
        row = {
            "build_s": statistics.median(builds),
            "call_us": 1e6 * median_time(lambda F=F: F(x0, u, p), repeats, inner=50),
            "map_serial_ms": 1e3 * median_time(lambda f=serial: f(X, U, P), repeats),
            "map_thread2_ms": 1e3 * median_time(lambda f=threaded: f(X, U, P), repeats),
            "error_vs_simulate": float(np.max(np.abs(x_next - x_ref) / nominal)),
        }
        row["thread2_over_serial"] = row["map_thread2_ms"] / row["map_serial_ms"]
        out[label] = row
    base = out["cvodes"]
    for row in out.values():
        row["call_over_cvodes"] = row["call_us"] / base["call_us"]
        row["map_serial_over_cvodes"] = row["map_serial_ms"] / base["map_serial_ms"]
    return {"model": repr(model), "methods": out}


_CYCLE_TIMER = """
import json, time
from cvt_casadi import presets
from cvt_casadi.powertrain import Powertrain
from controllers.closed_loop import closed_loop_with_kpis, run_cycle
from controllers.kpi import cycle_kpis
car = presets.passenger_car()
plant = Powertrain(car)
t0 = time.perf_counter()
model = closed_loop_with_kpis(plant)
build = time.perf_counter() - t0
runs = []
for _ in range({repeats}):
    t0 = time.perf_counter()
    res = run_cycle(plant, "wltc_class3b", model=model)
    runs.append(time.perf_counter() - t0)
kpis = cycle_kpis(res, car.engine)
print(json.dumps({{"build_s": build, "runs_s": runs,
                  "fuel_l_per_100km": kpis["fuel_l_per_100km"],
                  "speed_error_rms_kmh": kpis["speed_error_rms_kmh"]}}))
"""


def _time_cycle(tree: pathlib.Path, repeats: int) -> dict:
    """WLTC closed-loop timings of the project checkout at ``tree`` (own process)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", _CYCLE_TIMER.format(repeats=repeats)],
                         cwd=tree, env=env, capture_output=True, text=True, check=True)
    data = json.loads(out.stdout.strip().splitlines()[-1])
    data["median_s"] = statistics.median(data["runs_s"])
    data["tree"] = str(tree)
    return data


def _closed_loop_wltc(before: str | None, repeats: int) -> dict:
    after = _time_cycle(pathlib.Path(__file__).resolve().parents[1], repeats)
    block = {"after": after}
    if before:
        block["before"] = _time_cycle(pathlib.Path(before).resolve(), repeats)
        block["after_over_before"] = after["median_s"] / block["before"]["median_s"]
    return block


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print the JSON object."""
    argv = list(sys.argv[1:] if argv is None else argv)
    before, cycle_repeats = None, 3
    for flag in ("--before", "--cycle-repeats"):
        if flag in argv:
            k = argv.index(flag)
            if k + 1 >= len(argv):
                raise SystemExit(f"{flag} needs a value")
            value = argv.pop(k + 1)
            argv.pop(k)
            if flag == "--before":
                before = value
            else:
                cycle_repeats = int(value)
                if cycle_repeats < 1:
                    raise SystemExit(f"--cycle-repeats = {cycle_repeats} must be >= 1")
    _, repeats = parse_run_options(__doc__, argv, repeats=5, quick_repeats=1,
                                   repeats_help="repeats per timing (median reported)",
                                   quick_help="one repeat (a smoke run)")
    result = {"benchmark": "discretize", "dt_s": DT, "batch": BATCH, "repeats": repeats,
              "environment": environment(),
              "plants": {name: _plant_block(model, inputs, repeats)
                         for name, (model, inputs) in _plants().items()},
              "closed_loop_wltc": _closed_loop_wltc(before, 1 if "--quick" in argv
                                                    else cycle_repeats)}
    json.dump(result, sys.stdout, indent=2)
    print()
    return result


if __name__ == "__main__":
    main()
