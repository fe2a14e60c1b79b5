"""Benchmark: :func:`cvt_casadi.simulate` (CVODES) against SciPy's BDF on the same model.

What is compared
----------------
The plant is the passenger-car push-belt variator (:func:`cvt_casadi.presets.passenger_car`)
driving a viscous load ``T_load = c w_s`` on its secondary shaft, joined with
:func:`cvt_casadi.compose`.  It is driven for 20 s by a constant input torque (50 N m) and
piecewise-linear secondary- and primary-force profiles (:class:`cvt_casadi.TimeSeries`) that
shift the ratio from 1.6 to the overdrive end stop, across the whole range to the low end stop
and back to overdrive.  The output grid is 0.01 s (2001 points).

Two routes integrate the same physics:

* ``casadi_cvodes``: one call of :func:`cvt_casadi.simulate` as a user would make it (it builds
  its CVODES integrator inside the call, so that cost is timed).  Its ``atol`` applies to the
  states scaled by their nominal values.
* ``scipy_bdf``: one call of :func:`scipy.integrate.solve_ivp` with ``method="BDF"``.  The
  right-hand side evaluates the model's own compiled ``dae_function`` and the Jacobian
  (``jac=``) the ``ode_x`` block of its ``jacobian_function``, with the inputs interpolated at
  ``t`` by :func:`numpy.interp` on the same breakpoints.  It uses the same ``rtol``, the
  absolute tolerance ``atol * nominal`` per state (the scaled CasADi setting in physical units)
  and ``t_eval`` = the same output grid.

Each route runs once to warm up (the model's Functions are compiled lazily on first use), then
``--repeats`` times (default 5), alternating; the median wall time of each is reported with the
speed-up ``scipy / casadi``.  Accuracy is reported as the deviation between the two solutions
on the grid, and as each one's deviation from a tight-tolerance CasADi reference
(``rtol = atol = 1e-12``; its own error is estimated by its distance from a run at ``1e-11``),
so it is visible which route is the more accurate one.  Relative deviations are
``|a - b| / |b|`` (the states stay well away from zero on this run).

Tolerance levels: ``rtol = atol = 1e-6`` and, as a second row, ``1e-8``.

How to run
----------
From the repository root, with the package installed::

    python benchmarks/bench_simulate.py              # full run: 20 s, 5 repeats
    python benchmarks/bench_simulate.py --repeats 9
    python benchmarks/bench_simulate.py --quick      # smoke test: 5 s, 2 repeats

One JSON object is printed to stdout.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np
from _common import environment, parse_run_options
from scipy.integrate import solve_ivp

from cvt_casadi import Model, ModelBuilder, TimeSeries, compose, presets, simulate
from cvt_casadi.components.variator import variator_model

STATES = ("ratio", "primary_speed", "secondary_speed")
TOLERANCES = (1e-6, 1e-8)
REFERENCE_TOLERANCE = 1e-12
OUTPUT_STEP = 0.01  # s
INPUT_TORQUE = 50.0  # N m
LOAD_COEFFICIENT = 0.5  # N m s/rad: T_load = c w_s
INITIAL_RATIO = 1.6
INITIAL_SPEED = 250.0  # rad/s, primary; about the steady speed at 1.6 with this load

# Force profiles (breakpoints [s], values [N]), piecewise linear.  From t = 2 s the primary
# force is well above its equilibrium value kappa F_s (upshift to the overdrive stop); from
# 7 s it falls and the secondary force rises (downshift across the range to the low stop);
# from 13 s both reverse (upshift back to overdrive).
SECONDARY_FORCE = ([0.0, 7.0, 9.0, 13.0, 15.0, 20.0], [2.0e4, 2.0e4, 2.5e4, 2.5e4, 2.0e4, 2.0e4])
PRIMARY_FORCE = ([0.0, 1.0, 2.0, 7.0, 9.0, 13.0, 15.0, 20.0],
                 [2.16e4, 2.16e4, 2.5e4, 2.5e4, 1.4e4, 1.4e4, 3.0e4, 3.0e4])


def viscous_load(coefficient: float, name: str = "load") -> Model:
    """A load torque proportional to the speed driving it: ``T = c w``."""
    b = ModelBuilder(name)
    w = b.input("load_speed", "rad/s", nominal=300.0)
    b.output("load_torque_out", coefficient * w, "N m")
    return b.build()


def build_plant() -> Model:
    """Passenger-car variator composed with the viscous load on the secondary shaft."""
    variator = variator_model(presets.passenger_car().variator, initial_ratio=INITIAL_RATIO,
                              initial_speed=INITIAL_SPEED)
    return compose("loaded_variator", [variator, viscous_load(LOAD_COEFFICIENT)],
                   {"load_torque": "load_torque_out", "load_speed": "secondary_speed"})


def input_breakpoints() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Breakpoints of every input of the plant, by input name."""
    return {
        "primary_force": tuple(np.asarray(v, dtype=float) for v in PRIMARY_FORCE),
        "secondary_force": tuple(np.asarray(v, dtype=float) for v in SECONDARY_FORCE),
        "input_torque": (np.array([0.0]), np.array([INPUT_TORQUE])),
    }


def run_casadi(model: Model, t: np.ndarray, breakpoints: dict, tol: float) -> tuple:
    """One user-level :func:`simulate` call; returns (states on the grid, stats)."""
    inputs = {name: TimeSeries(*bp) for name, bp in breakpoints.items()}
    res = simulate(model, t, inputs=inputs, rtol=tol, atol=tol)
    return np.array([res[name] for name in STATES]), dict(res.stats)


def run_scipy(model: Model, t: np.ndarray, breakpoints: dict, tol: float) -> tuple:
    """One :func:`solve_ivp` BDF call on the model's compiled Functions; (states, stats)."""
    dae, jac_fn = model.dae_function, model.jacobian_function
    z, p = np.zeros(model.nz), model.vector("parameter")
    series = [breakpoints[name] for name in model.names("input")]
    x0 = model.vector("state")
    atol = tol * model.nominal_vector("state")

    def inputs_at(time_: float) -> np.ndarray:
        return np.array([np.interp(time_, times, values) for times, values in series])

    def rhs(time_: float, x: np.ndarray) -> np.ndarray:
        ode, _ = dae(x, z, inputs_at(time_), p)
        return ode.full().ravel()

    def jac(time_: float, x: np.ndarray) -> np.ndarray:
        return jac_fn(x=x, z=z, u=inputs_at(time_), p=p)["ode_x"].full()

    sol = solve_ivp(rhs, (t[0], t[-1]), x0, method="BDF", t_eval=t, rtol=tol, atol=atol,
                    jac=jac)
    if not sol.success:
        raise RuntimeError(f"solve_ivp (BDF) failed: {sol.message}")
    names = [model.names("state").index(name) for name in STATES]
    return sol.y[names], {"nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": int(sol.nlu)}


def timed(fn, *args) -> tuple[float, tuple]:
    """Wall time of one call and its result."""
    start = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - start, out


def deviations(a: np.ndarray, b: np.ndarray) -> tuple[dict[str, float], float]:
    """Max absolute deviation per state and max relative deviation ``|a - b| / |b|``."""
    diff = np.abs(a - b)
    absolute = {name: float(diff[k].max()) for k, name in enumerate(STATES)}
    return absolute, float((diff / np.abs(b)).max())


def run_case(model: Model, t: np.ndarray, breakpoints: dict, tol: float, repeats: int,
             reference: np.ndarray) -> dict:
    """Warm up, time both routes ``repeats`` times (alternating) and compare them."""
    run_casadi(model, t, breakpoints, tol)
    run_scipy(model, t, breakpoints, tol)
    casadi_times, scipy_times = [], []
    for _ in range(repeats):
        dt, (x_cas, cas_stats) = timed(run_casadi, model, t, breakpoints, tol)
        casadi_times.append(dt)
        dt, (x_sci, sci_stats) = timed(run_scipy, model, t, breakpoints, tol)
        scipy_times.append(dt)
    casadi_median = statistics.median(casadi_times)
    scipy_median = statistics.median(scipy_times)
    dev_abs, dev_rel = deviations(x_sci, x_cas)
    cas_ref_abs, cas_ref_rel = deviations(x_cas, reference)
    sci_ref_abs, sci_ref_rel = deviations(x_sci, reference)
    return {
        "rtol": tol,
        "atol": tol,
        "scipy_atol_per_state": dict(zip(STATES, (tol * model.nominal_vector("state")).tolist(),
                                         strict=True)),
        "casadi_cvodes_median_s": casadi_median,
        "scipy_bdf_median_s": scipy_median,
        "speedup": scipy_median / casadi_median,
        "max_abs_deviation": dev_abs,
        "max_rel_deviation": dev_rel,
        "casadi_vs_reference": {"max_abs_deviation": cas_ref_abs,
                                "max_rel_deviation": cas_ref_rel},
        "scipy_vs_reference": {"max_abs_deviation": sci_ref_abs,
                               "max_rel_deviation": sci_ref_rel},
        "casadi_runs_s": casadi_times,
        "scipy_runs_s": scipy_times,
        "casadi_stats": cas_stats,
        "scipy_stats": sci_stats,
    }


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark, print the JSON object and return it."""
    args, repeats = parse_run_options(
        __doc__, argv, repeats=5, quick_repeats=2,
        repeats_help="timed runs per route and tolerance (default 5; 2 with --quick)",
        quick_help="smoke test: 5 s of simulated time and 2 repeats")
    t_end = 5.0 if args.quick else 20.0
    t = np.linspace(0.0, t_end, round(t_end / OUTPUT_STEP) + 1)

    model = build_plant()
    breakpoints = input_breakpoints()
    reference, _ = run_casadi(model, t, breakpoints, REFERENCE_TOLERANCE)
    # error estimate of the reference: its distance from a run 10x less tight
    reference_check, _ = deviations(run_casadi(model, t, breakpoints,
                                               10.0 * REFERENCE_TOLERANCE)[0], reference)
    cases = [run_case(model, t, breakpoints, tol, repeats, reference) for tol in TOLERANCES]
    ratio = reference[STATES.index("ratio")]
    result = {
        "benchmark": "simulate_variator",
        "t_end_s": t_end,
        "n_output": int(t.size),
        "output_step_s": OUTPUT_STEP,
        "rtol": TOLERANCES[0],
        "atol": TOLERANCES[0],
        "repeats": repeats,
        "reference_rtol": REFERENCE_TOLERANCE,
        "reference_vs_rtol_1e-11_max_abs_deviation": reference_check,
        "plant": {
            "model": repr(model),
            "input_torque_Nm": INPUT_TORQUE,
            "load_coefficient_Nms": LOAD_COEFFICIENT,
            "secondary_force_N": {"t": SECONDARY_FORCE[0], "value": SECONDARY_FORCE[1]},
            "primary_force_N": {"t": PRIMARY_FORCE[0], "value": PRIMARY_FORCE[1]},
            "ratio_range_reached": [float(ratio.min()), float(ratio.max())],
            "ratio_limits": list(presets.passenger_car().variator.ratio_limits),
        },
        "cases": cases,
        **environment(),
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
