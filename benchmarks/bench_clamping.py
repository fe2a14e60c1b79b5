"""Benchmark: minimal-loss clamping (issue 12) -- steady solves, maps, cycle OCP, closed loop.

* ``steady``: one solve of :class:`controllers.optimal_clamping.SteadyClamping` warm-started
  from the previous solution along a torque ramp (``steady_solve_warm_median_ms``) and started
  from the margin law (``steady_solve_cold_median_ms``), medians over the solves of
  ``--repeats`` ramps; the Ipopt iterations of both.
* ``map``: the 20 x 20 x 10 map of :func:`controllers.clamping_map.clamping_map` (one mapped
  ``nlpsol`` call, serial; ``map_20x20x10_s``, median over ``--repeats``), with the issue's
  prototype comparison on its 112-point grid (mean secondary force against the safety factor
  with and without its 4 kN floor, pump power, slip loss, net saving [W]).
* ``ocp``: the drive-cycle clamping OCP (:mod:`controllers.clamping_ocp`) on the WLTC with the
  torque converter: variables and constraints of one window, Ipopt iterations, wall time
  (``ocp_wall_s``; aim under 600 s), the windows that failed.  ``--quick``: the first 120 s.
* ``closed_loop``: the WLTC closed loop with the safety factor and with the optimal strategy
  (torque converter): model build and run wall times, medians over ``--cycle-repeats``, and
  ``optimal_over_safety_factor`` (> 1: the optimal strategy is slower).

Run: ``python benchmarks/bench_clamping.py [--repeats 3] [--cycle-repeats 2] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np
from _common import environment

from controllers.clamping import ClampingSettings
from controllers.clamping_map import clamping_map, default_grid
from controllers.optimal_clamping import SteadyClamping
from cvt_casadi import presets
from cvt_casadi.units import RPM


def _steady(car, repeats: int) -> dict:
    problem = SteadyClamping(car)
    torques = np.linspace(20.0, 140.0, 50)
    warm, cold, it_warm, it_cold = [], [], [], []
    for _ in range(repeats):
        problem.solve(torques[0], 1.0, 2500 * RPM)  # start of the ramp
        for t in torques[1:]:
            sol = problem.solve(t, 1.0, 2500 * RPM)
            warm.append(sol.wall_time)
            it_warm.append(int(sol.iterations[0]))
            sol = problem.solve(t, 1.0, 2500 * RPM,
                                warm=problem.guess(t, 1.0, 2500 * RPM).ravel())
            cold.append(sol.wall_time)
            it_cold.append(int(sol.iterations[0]))
    return {"steady_solve_warm_median_ms": 1e3 * statistics.median(warm),
            "steady_solve_cold_median_ms": 1e3 * statistics.median(cold),
            "steady_iterations_warm_median": statistics.median(it_warm),
            "steady_iterations_cold_median": statistics.median(it_cold)}


def _map(car, repeats: int) -> dict:
    walls = []
    for _ in range(repeats):
        tic = time.perf_counter()
        cmap = clamping_map(car, grid=default_grid(car, n_torque=20, n_ratio=20, n_speed=10))
        walls.append(time.perf_counter() - tic)
    problem = SteadyClamping(car)
    t, i, w = (a.ravel() for a in np.meshgrid(np.linspace(20, 140, 7),
                                              np.linspace(0.45, 2.4, 8),
                                              np.array([2000, 3000]) * RPM, indexing="ij"))
    sol = problem.solve_grid(t, i, w)
    sf = problem.safety_factor_forces(t, i, w)
    sf_terms = problem.terms_at(sf, t, i, w)
    no_floor = problem.safety_factor_forces(t, i, w, ClampingSettings(min_force=0.0))
    sf_loss = sf_terms["pump_power"] + sf_terms["slip_loss"] + sf_terms["torque_loss"]
    return {"map_20x20x10_s": statistics.median(walls), "map_points": int(cmap.success.size),
            "map_points_failed": int((~cmap.success).sum()),
            "prototype_points": int(t.size),
            "prototype_secondary_force_vs_safety_factor": float(
                sol.secondary_force.mean() / sf[1].mean()),
            "prototype_secondary_force_vs_safety_factor_without_floor": float(
                sol.secondary_force.mean() / no_floor[1].mean()),
            "prototype_pump_power_vs_safety_factor": float(
                sol.terms["pump_power"].mean() / sf_terms["pump_power"].mean()),
            "prototype_slip_loss_change_w": float(
                sol.terms["slip_loss"].mean() - sf_terms["slip_loss"].mean()),
            "prototype_net_saving_w": float((sf_loss - sol.loss_power).mean())}


def _ocp(car, quick: bool) -> dict:
    from controllers.clamping_ocp import benchmark_figures

    return benchmark_figures(car, "torque_converter", t_end=120.0 if quick else None)


def _closed_loop(car, repeats: int) -> dict:
    from controllers.closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle
    from controllers.kpi import cycle_kpis
    from cvt_casadi.powertrain import Powertrain

    powertrain = Powertrain(car, "torque_converter")
    out: dict = {}
    for strategy in ("safety_factor", "optimal"):
        tic = time.perf_counter()
        model = closed_loop_with_kpis(powertrain, BaselineSettings(clamping_strategy=strategy))
        build = time.perf_counter() - tic
        walls = []
        for _ in range(repeats):
            tic = time.perf_counter()
            res = run_cycle(powertrain, "wltc_class3b", model=model, output_step=0.05)
            walls.append(time.perf_counter() - tic)
        kpis = cycle_kpis(res, car.engine)
        out[f"closed_loop_wltc_{strategy}_build_s"] = build
        out[f"closed_loop_wltc_{strategy}_s"] = statistics.median(walls)
        out[f"closed_loop_wltc_{strategy}_time_above_capacity_s"] = kpis[
            "time_above_capacity_s"]
    out["optimal_over_safety_factor"] = (out["closed_loop_wltc_optimal_s"]
                                         / out["closed_loop_wltc_safety_factor_s"])
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3,
                        help="ramps of steady solves and map solves (medians)")
    parser.add_argument("--cycle-repeats", type=int, default=2,
                        help="closed-loop WLTC runs per strategy (median)")
    parser.add_argument("--quick", action="store_true",
                        help="one repeat, the OCP on the first 120 s only")
    parser.add_argument("--skip", nargs="*", default=[], choices=("steady", "map", "ocp",
                                                                   "closed_loop"),
                        help="parts to leave out")
    args = parser.parse_args(argv)
    for name in ("repeats", "cycle_repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} = {getattr(args, name)} must be >= 1")
    repeats = 1 if args.quick else args.repeats
    car = presets.passenger_car()
    result: dict = {"benchmark": "clamping", "quick": args.quick, "repeats": repeats,
                    "environment": environment()}
    if "steady" not in args.skip:
        result["steady"] = _steady(car, repeats)
    if "map" not in args.skip:
        result["map"] = _map(car, repeats)
    if "ocp" not in args.skip:
        result["ocp"] = _ocp(car, args.quick)
    if "closed_loop" not in args.skip:
        result["closed_loop"] = _closed_loop(car, 1 if args.quick else args.cycle_repeats)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
