"""NMPC ratio tracking: time per closed-loop step by solver, horizon and sample time.

Run as ``python benchmarks/bench_nmpc.py [--quick] [--jit] [--t-end S]``; prints JSON.  Every
configuration runs the same closed loop: the car on the dynamometer over the ratio-step
sequence 1.0 -> 0.7 -> 1.5 -> 2.1 -> 0.6 (:mod:`controllers.ratio_steps`, noise and one sample
of actuator delay), the NMPC of :mod:`controllers.nmpc` on both valves.  Per configuration:
build time, median / p99 wall time of the solver step, median / max iterations, failures
(shifted plan or safe law applied), the ratio IAE and the samples above capacity.  Grid: the
horizon N = 20, 30 at dt = 10, 20 ms for Ipopt, the SQP real-time iteration (qrqp; OSQP and
HPIPM as listed) and fatrop (``--quick``: N = 30, dt = 10 ms only); ``--jit`` adds Ipopt with the
NLP's Functions compiled by the system C compiler (CasADi ``jit``, -O1).  The do-mpc column is
filled by ``benchmarks/_do_mpc_ratio.py`` when do-mpc is installed (``pip install
".[bench]"``).  A configuration that cannot be built or run is reported with its error.
``headline``: the N = 30, dt = 10 ms figures (keys named by issue 11; the RTI figures are those
of the fastest QP solver whose RTI holds the belt, ``rti_qpsol``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import environment


def _configurations(quick: bool, jit: bool) -> list[dict]:
    grid = [(30, 0.01)] if quick else [(20, 0.01), (30, 0.01), (20, 0.02), (30, 0.02)]
    out = []
    for horizon, dt in grid:
        for solver, qpsol in (("ipopt", None), ("sqp_rti", "qrqp"), ("sqp_rti", "osqp"),
                              ("sqp_rti", "hpipm"), ("fatrop", None)):
            out.append({"solver": solver, "qpsol": qpsol, "horizon": horizon, "dt": dt,
                        "jit": False})
        if jit and (horizon, dt) == (30, 0.01):
            out.append({"solver": "ipopt", "qpsol": None, "horizon": horizon, "dt": dt,
                        "jit": True})
    return out


def _run(config: dict, t_end: float) -> dict:
    from controllers.nmpc import RatioNMPC, RatioNMPCSettings
    from controllers.ratio_steps import dyno_car, ratio_step_kpis, run_ratio_steps
    from cvt_casadi import presets

    params = presets.passenger_car()
    car, start = dyno_car(params)
    substeps = max(1, round(config["dt"] / 0.01))  # RK4 sub-steps of 10 ms (the lag state)
    settings = RatioNMPCSettings(horizon=config["horizon"], dt=config["dt"],
                                 solver=config["solver"], qpsol=config["qpsol"] or "qrqp",
                                 substeps=substeps, jit=config["jit"],
                                 delay_steps=1)
    t0 = time.perf_counter()
    ctrl = RatioNMPC(params, settings)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run_ratio_steps(car, start, ctrl, t_end=t_end)
    run_wall = time.perf_counter() - t0
    kpis = ratio_step_kpis(res, preview=config["horizon"] * config["dt"])
    wall = res["controller_wall_time"][:-1] * 1e3
    iters = res["controller_iterations"][:-1]
    return {**config, "build_s": build, "run_wall_s": run_wall,
            "median_ms": float(np.median(wall)), "p99_ms": float(np.percentile(wall, 99)),
            "median_iterations": float(np.median(iters)), "max_iterations": float(np.max(iters)),
            "steps": int(ctrl.counters["steps"]), "failures": int(ctrl.counters["failures"]),
            "fallback_law": int(ctrl.counters["fallback_law"]),
            "ratio_iae": kpis["ratio_iae"],
            "samples_above_capacity": kpis["samples_above_capacity"],
            "max_torque_ratio": kpis["max_torque_ratio"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 30, dt = 10 ms only")
    parser.add_argument("--jit", action="store_true", help="add Ipopt with jit (slow build)")
    parser.add_argument("--t-end", type=float, default=10.5, help="run length [s]")
    args = parser.parse_args(argv)
    if not 0.1 < args.t_end <= 10.5:
        parser.error(f"--t-end = {args.t_end} s is out of range: must be within (0.1, 10.5]")
    rows = []
    for config in _configurations(args.quick, args.jit):
        try:
            rows.append(_run(config, args.t_end))
        except Exception as err:  # a configuration that cannot be built or run: reported
            rows.append({**config, "error": f"{type(err).__name__}: {str(err)[:300]}"})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    do_mpc = None
    try:
        from _do_mpc_ratio import do_mpc_row  # benchmark-only dependency
    except ImportError as err:
        do_mpc = {"error": f"do-mpc comparison unavailable: {err}"}
    else:
        try:
            do_mpc = do_mpc_row(horizon=30, dt=0.01, t_end=args.t_end)
        except Exception as err:
            do_mpc = {"error": f"{type(err).__name__}: {str(err)[:300]}"}

    def pick(solver: str, qpsol: str | None = None) -> dict:
        for row in rows:
            if (row["solver"], row["qpsol"], row["horizon"], row["dt"], row["jit"]) == (
                    solver, qpsol, 30, 0.01, False) and "error" not in row:
                return row
        return {}

    ipopt = pick("ipopt")
    # the RTI headline: the fastest QP solver whose RTI holds the belt (no sample above capacity)
    holding = [pick("sqp_rti", q) for q in ("qrqp", "osqp")]
    holding = [r for r in holding if r and r["samples_above_capacity"] == 0]
    rti = min(holding, key=lambda r: r["median_ms"]) if holding else {}
    headline = {"ipopt_median_ms": ipopt.get("median_ms"), "ipopt_p99_ms": ipopt.get("p99_ms"),
                "rti_median_ms": rti.get("median_ms"), "rti_p99_ms": rti.get("p99_ms"),
                "rti_qpsol": rti.get("qpsol"),
                "do_mpc_median_ms": (do_mpc or {}).get("median_ms"),
                "speedup_vs_do_mpc": (do_mpc["median_ms"] / ipopt["median_ms"]
                                      if do_mpc and "median_ms" in do_mpc and ipopt else None)}
    print(json.dumps({"benchmark": "nmpc", "environment": environment(), "t_end_s": args.t_end,
                      "headline": headline, "configurations": rows, "do_mpc": do_mpc},
                     indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
