"""Benchmark: the cost of one KPI gradient (forward sensitivities) against one simulation.

What is compared
----------------
The model is :func:`controllers.cycle_design.design_model`: the baseline closed loop of the
passenger car (torque converter, lock-up events) with the design parameters symbolic and the
KPI integral states (fuel, distance, slip energy, squared speed error).  Over the same drive
cycle piece and tolerances (``rtol = atol = 1e-6`` by default, the design example's):

* ``simulation_s``: one plain run, :meth:`cvt_casadi.Simulator.run` (the analysis' own
  Simulator, so the integrators are built once, outside the timing);
* ``gradient_s``: one :meth:`cvt_casadi.sensitivity.SensitivityAnalysis.run`: the plain run
  (for the event times) and the sensitivity pass (CVODES forward sensitivities in all
  parameter directions, chained over the grid, event jumps), values and Jacobian of the four
  KPI states at the final time;
* ``gradient_over_simulation``: their ratio; ``sensitivity_pass_s``: the pass alone (median
  of the runs' ``stats["sensitivity_s"]``).

Both are medians over ``--repeats`` runs after one warm-up run each (the first calls build
the integrators and the derivative integrators).  The comparison is made for 1, 2 and 4
parameters (:data:`controllers.cycle_design.KPI_PARAMETERS`), so the growth with the number
of directions shows.  One gradient gives the whole Jacobian; central finite differences
would need ``2 n`` simulations (``fd_gradient_over_simulation = 2 n``) at much tighter
tolerances to reach 1e-4 (see tests/test_cycle_design.py).

Usage: ``python benchmarks/bench_sensitivity.py [--repeats N] [--quick] [--duration S]``
(``--quick``: 60 s of WLTC, 1 repeat).  Prints JSON.
"""

from __future__ import annotations

import json
import statistics

from _common import environment, median_time

from controllers import cycle_design as cd
from controllers.closed_loop import reference_inputs
from cvt_casadi import cycles
from cvt_casadi.sensitivity import SensitivityAnalysis


def bench(duration: float, repeats: int, tol: float = 1e-6) -> dict:
    trace = cycles.load("wltc_class3b")
    if duration < trace.duration:
        trace = trace.slice(0.0, duration)
    t, inputs = cd.cycle_grid(trace), reference_inputs(trace)
    rows = []
    for count in (1, 2, 4):
        names = cd.KPI_PARAMETERS[:count]
        model, _ = cd.design_model(names)
        analysis = SensitivityAnalysis(model, names, rtol=tol, atol=tol)
        sim = analysis.simulator
        sim.run(t, inputs)  # warm-up: builds the integrators
        analysis.run(t, inputs, outputs=cd.KPI_STATES)
        simulation = median_time(lambda sim=sim: sim.run(t, inputs), repeats)
        passes = []

        def gradient(analysis=analysis, passes=passes):
            passes.append(analysis.run(t, inputs, outputs=cd.KPI_STATES).stats)

        gradient_s = median_time(gradient, repeats)
        rows.append({
            "parameters": list(names), "n_parameters": count,
            "simulation_s": simulation, "gradient_s": gradient_s,
            "gradient_over_simulation": gradient_s / simulation,
            "sensitivity_pass_s": statistics.median(p["sensitivity_s"] for p in passes),
            "sensitivity_calls": passes[-1]["sensitivity_calls"],
            "events": passes[-1]["events"],
            "fd_gradient_over_simulation": 2 * count,
        })
    return {"benchmark": "sensitivity", "cycle": "wltc_class3b", "duration_s": trace.duration,
            "rtol": tol, "atol": tol, "repeats": repeats, "states": model.nx,
            "results": rows, "environment": environment()}


def main(argv=None) -> dict:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="60 s of WLTC, 1 repeat")
    parser.add_argument("--duration", type=float, default=300.0,
                        help="seconds of WLTC class 3b from its start (default 300)")
    args = parser.parse_args(argv)
    repeats, duration = (1, 60.0) if args.quick else (args.repeats, args.duration)
    if repeats < 1 or not duration > 0:
        parser.error("--repeats must be >= 1 and --duration > 0")
    out = bench(duration, repeats)
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
