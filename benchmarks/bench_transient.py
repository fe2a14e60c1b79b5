"""Benchmark: the repaired transient variator against the thesis algorithm (Bhate 2009).

What is compared
----------------
The case is the default run of the thesis (seed 000, chapter 4 / Appendix B):
:func:`cvt_casadi.presets.bhate2009`, constant driven axial force ``Fz2 = 30 kN``,
``T_in = 200 N m``, ``T_load = 100 N m``, 0.1 s.  Two routes integrate it:

* ``ours``: :func:`cvt_casadi.components.variator_transient.transient_variator_model` in mode
  ``"secondary_force"``, integrated by :func:`cvt_casadi.simulate` (CVODES with zero-crossing
  events) at ``rtol = atol = 1e-6`` on an output grid of 1e-3 s (``timing_dense_output``:
  1e-4 s; events are located exactly whatever the grid).  The model is built once,
  outside the timed region; the build is timed on its own.
* ``thesis``: the MATLAB listing re-implemented in ``benchmarks/thesis_bhate2009.py``
  (:func:`run_thesis_algorithm`: explicit Euler, ``dt = 1e-5 s``, one
  :func:`scipy.optimize.fsolve` for ``r2_dot`` per step).  It ends early where the listing's
  loop condition fails; its wall time is that of the run it actually makes.

The JSON object has these sections:

* ``timing``: medians over ``--repeats`` runs (alternating routes, after one warm-up run
  each), the wall-time ratio ``thesis / ours`` (aim: >= 100) and the same ratio per second of
  simulated time (the thesis run may stop before ``t_end``).  ``ours_fixed_cost_median_s``
  is the median time of a :func:`simulate` call over one output interval: the per-call cost
  that does not grow with the simulated time (integrators are cached per model and grid).
* ``self_convergence``: our model at ``rtol = atol = 1e-6`` and ``1e-9`` against a reference
  at ``1e-11``: max relative difference ``|a - ref| / |ref|`` of the radii and speeds on the
  output grid, the event lists ``(name, time)`` at every tolerance and the max time
  difference of matching events (the k-th occurrence of the same name).
* ``key_figures``: the thesis algorithm and our model side by side on the thesis case, plus
  our model on :func:`cvt_casadi.presets.push_belt_transient` for reference: run length and
  why it ended, ratio ``r2 / r1`` at 0, 10, 20, 50, 100 ms, max ``|r2_dot|`` and ``|Fz1|``,
  ranges of ``T1, T2, Q1, Q2, w1, w2, v1, v2``, the initial values, the first time
  ``|r2_dot| > 0.05 m/s`` and the start of the forced steady state (our ``*_radius_min/max``
  events; the thesis' ``phase == 2``).  The thesis entry also carries the ``fsolve``
  statistics of :func:`thesis_bhate2009.summarize`.
* ``operating_regime``: the wall time of a 10 x 10 map over (``T_in``, ``T_load``) with
  ``cvt_casadi.operating_regime`` (aim: under 2 minutes on this 2-core machine), or
  ``"not available"`` while that function does not exist.

How to run
----------
From the repository root, with the package installed::

    python benchmarks/bench_transient.py              # full run: 0.1 s, 3 repeats
    python benchmarks/bench_transient.py --repeats 5
    python benchmarks/bench_transient.py --quick      # smoke test

``--quick``: 1 repeat, 0.02 s of simulated time for both routes, reference at ``1e-9``
(no ``1e-11`` run), no regime map.  One JSON object is printed to stdout (CasADi's warnings
go to stderr).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from _common import environment, parse_run_options

import cvt_casadi
from cvt_casadi import SimResult, SimulationError, presets, simulate
from cvt_casadi.components.variator_transient import transient_variator_model
from cvt_casadi.simulate import shared_simulator


def _load_thesis_module():
    """``benchmarks/thesis_bhate2009.py``, imported from this script's folder."""
    path = Path(__file__).resolve().with_name("thesis_bhate2009.py")
    spec = importlib.util.spec_from_file_location("thesis_bhate2009", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("thesis_bhate2009", module)
    spec.loader.exec_module(module)
    return module


thesis = _load_thesis_module()

MODE = "secondary_force"
T_END = 0.1  # s, the thesis default tf
T_END_QUICK = 0.02  # s
OUTPUT_STEP = 1e-3  # s, our output grid (the resolution of the thesis' figures)
DENSE_OUTPUT_STEP = 1e-4  # s, a ten times denser grid, also timed
THESIS_DT = 1e-5  # s, the listing's fixed step
TOLERANCE = 1e-6  # rtol = atol of the timed run
CONVERGENCE_TOLERANCES = (1e-6, 1e-9)
REFERENCE_TOLERANCE = 1e-11
REFERENCE_TOLERANCE_QUICK = 1e-9
RATIO_TIMES_MS = (0, 10, 20, 50, 100)
SHIFT_SPEED = 0.05  # m/s: |r2_dot| above this counts as the first radius movement
# JSON key (kept from the thesis' driver/driven wording) -> our signal name
RADII = {"driver_radius": "primary_radius", "driven_radius": "secondary_radius"}
SPEEDS = {"driver_speed": "primary_speed", "driven_speed": "secondary_speed"}
SIDES = {"driver": "primary", "driven": "secondary"}  # JSON key -> our signal prefix
REGIME_INPUT_TORQUES = (50.0, 250.0)  # N m, endpoints of the 10-value T_in axis
REGIME_LOAD_TORQUES = (25.0, 200.0)  # N m, endpoints of the 10-value T_load axis
REGIME_SIZE = 10
REGIME_BUDGET_S = 60.0
WRAP_NODES = (8, 16, 32, 64)

# our signal name for each MATLAB name of the thesis listing
OUR_NAMES = {
    "r1": "primary_radius", "r2": "secondary_radius", "r2dot": "secondary_radial_speed",
    "Fz1": "primary_force",
    "T1": "primary_band_tension", "T2": "secondary_band_tension",
    "Q1": "primary_element_compression", "Q2": "secondary_element_compression",
    "w1": "primary_speed", "w2": "secondary_speed",
    "v1": "primary_slip_parameter", "v2": "secondary_slip_parameter",
}
RANGE_KEYS = ("T1", "T2", "Q1", "Q2", "w1", "w2", "v1", "v2")
INITIAL_KEYS = ("r2dot", "Fz1", "T1", "T2", "Q1", "Q2", "w1", "w2", "v1", "v2")


# --------------------------------------------------------------------------- runs


def output_grid(t_end: float, step: float = OUTPUT_STEP) -> np.ndarray:
    """Our output times ``0, step, ..., t_end``."""
    return np.linspace(0.0, t_end, round(t_end / step) + 1)


def build_model(preset, closure: str = "belt", mode: str = MODE) -> cvt_casadi.Model:
    """The transient variator of ``preset`` (mode ``"secondary_force"`` by default)."""
    return transient_variator_model(preset.variator, preset.case, mode, closure=closure)


def run_ours(model, t: np.ndarray, tol: float, compiled: bool = False,
             inputs: dict | None = None) -> tuple[SimResult, str | None]:
    """One run (``compiled``: generated C right-hand side); on failure its partial result."""
    try:
        if compiled:
            sim = shared_simulator(model, rtol=tol, atol=tol, compiled=True)
            return sim.run(t, inputs or {}), None
        return simulate(model, t, inputs=inputs, rtol=tol, atol=tol), None
    except SimulationError as err:
        return err.partial, str(err)


def run_thesis(t_end: float) -> dict[str, Any]:
    """The thesis algorithm on its default case."""
    return thesis.run_thesis_algorithm(t_end=t_end, dt=THESIS_DT)


def timed(fn, *args) -> tuple[float, Any]:
    """Wall time of one call and its result."""
    start = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - start, out


# --------------------------------------------------------------------------- sections


def timing_section(t_end: float, repeats: int, step: float = OUTPUT_STEP,
                   closure: str = "belt", compiled: bool = False) -> dict[str, Any]:
    """Build time, simulate time and thesis time (medians) and their ratio."""
    preset = presets.bhate2009()
    build_times = [timed(build_model, preset, closure)[0] for _ in range(repeats)]
    model = build_model(preset, closure)
    t = output_grid(t_end, step)
    t_short = output_grid(step, step)
    run_ours(model, t, TOLERANCE, compiled)  # warm-up (and the compilation, if any)
    run_ours(model, t_short, TOLERANCE, compiled)
    run_thesis(min(t_end, 1e-3))
    ours, fixed, theirs = [], [], []
    for _ in range(repeats):
        dt, (res, error) = timed(run_ours, model, t, TOLERANCE, compiled)
        ours.append(dt)
        fixed.append(timed(run_ours, model, t_short, TOLERANCE, compiled)[0])
        dt, out = timed(run_thesis, t_end)
        theirs.append(dt)
    ours_median, thesis_median = statistics.median(ours), statistics.median(theirs)
    ours_reached = float(res.t[-1]) if res is not None and len(res.t) else 0.0
    thesis_reached = float(out["stopped_at"])
    per_second = None
    if ours_reached > 0 and thesis_reached > 0:
        per_second = (thesis_median / thesis_reached) / (ours_median / ours_reached)
    return {
        "closure": closure,
        "compiled_rhs": compiled,
        "t_end_s": t_end,
        "rtol": TOLERANCE,
        "atol": TOLERANCE,
        "output_step_s": step,
        "thesis_dt_s": THESIS_DT,
        "repeats": repeats,
        "ours_build_median_s": statistics.median(build_times),
        "ours_simulate_median_s": ours_median,
        "ours_fixed_cost_median_s": statistics.median(fixed),
        "thesis_median_s": thesis_median,
        "ratio_thesis_over_ours": thesis_median / ours_median,
        "ratio_thesis_over_ours_incl_build":
            thesis_median / (ours_median + statistics.median(build_times)),
        "ours_reached_s": ours_reached,
        "thesis_reached_s": thesis_reached,
        "ratio_per_simulated_second": per_second,
        "aim_ratio": 100.0,
        "aim_met": thesis_median / ours_median >= 100.0,
        "ours_runs_s": ours,
        "ours_fixed_cost_runs_s": fixed,
        "thesis_runs_s": theirs,
        "ours_build_runs_s": build_times,
        "ours_solver_stats": dict(res.stats) if res is not None else None,
        "ours_solver_stats_note": "as reported by simulate(); CVODES' counters restart at "
                                  "each event, so these cover the stretch after the last one",
        "ours_error": error,
        "thesis_n_steps": int(out["n_steps"]),
    }


def event_list(res: SimResult | None) -> list[list]:
    """``[[name, time], ...]`` of a run's events, in order."""
    return [] if res is None else [[e["name"], float(e["time"])] for e in res.events]


def match_events(events: list[list], reference: list[list]) -> dict[str, Any]:
    """Max time difference of the k-th occurrence of each event name in both lists."""
    def by_name(evs):
        out = defaultdict(list)
        for name, t in evs:
            out[name].append(t)
        return out

    a, b = by_name(events), by_name(reference)
    diffs, unmatched = [], []
    for name in sorted(set(a) | set(b)):
        n = min(len(a[name]), len(b[name]))
        diffs += [abs(x - y) for x, y in zip(a[name][:n], b[name][:n], strict=True)]
        if len(a[name]) != len(b[name]):
            unmatched.append({"name": name, "count": len(a[name]), "reference": len(b[name])})
    return {"n_matched": len(diffs), "max_time_difference_s": max(diffs) if diffs else None,
            "count_mismatches": unmatched}


def max_rel_difference(res: SimResult, ref: SimResult, names: dict[str, str]) -> dict:
    """Max ``|a - ref| / |ref|`` per signal on the common part of the output grids.

    ``names`` maps the JSON key to the signal name.
    """
    n = min(len(res.t), len(ref.t))
    out = {}
    for key, name in names.items():
        a, b = res[name][:n], ref[name][:n]
        out[key] = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
    out["max"] = max(out.values())
    return out


def convergence_section(t_end: float, reference_tol: float, closure: str = "belt"
                        ) -> dict[str, Any]:
    """Our model at the tolerances of :data:`CONVERGENCE_TOLERANCES` against a reference."""
    preset = presets.bhate2009()
    model = build_model(preset, closure)
    t = output_grid(t_end)
    ref, ref_error = run_ours(model, t, reference_tol)
    ref_events = event_list(ref)
    rows = []
    for tol in CONVERGENCE_TOLERANCES:
        if tol <= reference_tol:
            continue
        res, error = run_ours(model, t, tol)
        events = event_list(res)
        rows.append({
            "rtol": tol, "atol": tol, "status": res.status, "t_end_reached_s": float(res.t[-1]),
            "error": error,
            "radii_max_rel_difference": max_rel_difference(res, ref, RADII),
            "speeds_max_rel_difference": max_rel_difference(res, ref, SPEEDS),
            "events": events,
            "events_vs_reference": match_events(events, ref_events),
        })
    return {
        "closure": closure,
        "t_end_s": t_end,
        "reference_rtol": reference_tol,
        "reference_status": ref.status,
        "reference_t_end_reached_s": float(ref.t[-1]),
        "reference_error": ref_error,
        "reference_events": ref_events,
        "runs": rows,
    }


def _range(a: np.ndarray) -> list[float]:
    return [float(np.nanmin(a)), float(np.nanmax(a))]


def _first_time(mask: np.ndarray, t: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else None


def _ratios(t: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> dict[str, float | None]:
    """``r2 / r1`` at the times of :data:`RATIO_TIMES_MS` that the run reached."""
    out = {}
    for ms in RATIO_TIMES_MS:
        tq = ms * 1e-3
        if tq > t[-1] + 1e-9:
            out[f"{ms}ms"] = None
            continue
        i = int(np.argmin(np.abs(t - tq)))
        out[f"{ms}ms"] = float(r2[i] / r1[i])
    return out


def figures(t: np.ndarray, get, forced_steady_from: float | None) -> dict[str, Any]:
    """Key figures common to both routes; ``get(matlab_name)`` returns the array."""
    r2dot = get("r2dot")
    return {
        "ratio_r2_over_r1": _ratios(t, get("r1"), get("r2")),
        "final_ratio": float(get("r2")[-1] / get("r1")[-1]),
        "max_abs_r2dot_m_s": float(np.nanmax(np.abs(r2dot))),
        "max_abs_Fz1_N": float(np.nanmax(np.abs(get("Fz1")))),
        "ranges": {k: _range(get(k)) for k in RANGE_KEYS},
        "initial": {k: float(get(k)[0]) for k in INITIAL_KEYS},
        "first_radius_movement_s": _first_time(np.abs(r2dot) > SHIFT_SPEED, t),
        "forced_steady_state_from_s": forced_steady_from,
    }


def thesis_figures(out: dict[str, Any]) -> dict[str, Any]:
    """Key figures of a run of the thesis algorithm."""
    t = out["time"]
    steady = _first_time(out["phase"] == thesis.PHASE_STEADY, t)
    summary = thesis.summarize(out)
    return {
        "route": "thesis algorithm (explicit Euler, dt = 1e-5 s, fsolve per step)",
        "stop_reason": out["stop_reason"],
        "stopped_at_s": float(out["stopped_at"]),
        "n_steps": int(out["n_steps"]),
        **figures(t, lambda k: out[k], steady),
        "steady_trigger": summary["steady_trigger"],
        "fsolve": summary["fsolve"],
    }


def our_figures(preset, label: str, t_end: float) -> dict[str, Any]:
    """Key figures of the tracked-element closure on ``preset`` at ``rtol = atol = 1e-6``."""
    model = build_model(preset, "tracked_element")
    res, error = run_ours(model, output_grid(t_end), TOLERANCE)
    limits = [e for e in res.events if e["name"].endswith(("_radius_min", "_radius_max"))]
    steady = float(limits[0]["time"]) if limits else None
    counts: dict[str, int] = defaultdict(int)
    for e in res.events:
        counts[e["name"]] += 1
    return {
        "route": f"ours: {label}, mode {MODE!r}, rtol = atol = {TOLERANCE:g}",
        "status": res.status,
        "t_end_reached_s": float(res.t[-1]),
        "termination": (None if res.termination is None
                        else {"name": res.termination["name"],
                              "time": float(res.termination["time"])}),
        "error": error,
        **figures(res.t, lambda k: res[OUR_NAMES[k]], steady),
        "forced_steady_state_event": limits[0]["name"] if limits else None,
        "event_counts": dict(counts),
        "final_slope_angle_rad": {key: float(res[f"{side}_slope_angle"][-1])
                                  for key, side in SIDES.items()},
        "min_lambda_2": {key: float(np.min(res[f"{side}_lambda_2"]))
                         for key, side in SIDES.items()},
        "min_normal_force_N": {key: float(np.min(res[f"{side}_normal_force"]))
                               for key, side in SIDES.items()},
        "wedge_margin": float(preset.variator.wedge_margin),
    }


def belt_figures(preset, label: str, t_end: float) -> dict[str, Any]:
    """Key figures of the belt closure on ``preset`` (mode ``"secondary_force"``)."""
    model = build_model(preset, "belt")
    t = output_grid(t_end)
    res, error = run_ours(model, t, TOLERANCE)
    limits = [e for e in res.events if e["name"].endswith(("_radius_min", "_radius_max"))]
    r2dot = res["secondary_radial_speed"]
    thrust = res["primary_force"] / res["secondary_force"]
    return {
        "route": f"ours, belt closure: {label}, mode {MODE!r}, rtol = atol = {TOLERANCE:g}",
        "status": res.status,
        "t_end_reached_s": float(res.t[-1]),
        "error": error,
        "ratio_r2_over_r1": _ratios(res.t, res["primary_radius"], res["secondary_radius"]),
        "final_ratio": float(res.final("ratio")),
        "max_abs_r2dot_m_s": float(np.max(np.abs(r2dot))),
        "first_radius_movement_s": _first_time(np.abs(r2dot) > SHIFT_SPEED, res.t),
        "forced_steady_state_from_s": float(limits[0]["time"]) if limits else None,
        "held_primary_force_N": float(res["primary_force"][0]),
        "thrust_ratio_Fp_over_Fs_range": _range(thrust),
        "ranges": {k: _range(res[k]) for k in (
            "primary_speed", "secondary_speed", "belt_speed", "primary_tangential_slip",
            "secondary_tangential_slip", "primary_friction_torque",
            "secondary_friction_torque", "band_tension", "primary_min_pressure",
            "secondary_min_pressure")},
        "secondary_speed_gain_rpm": float((res["secondary_speed"][-1]
                                           - res["secondary_speed"][0]) * 30.0 / math.pi),
        "power_balance_max_relative_residual": _power_residual(res),
        "events": event_list(res),
    }


def _power_residual(res: SimResult) -> float:
    """``max |residual| / (input + actuator power)`` over a run of the belt closure."""
    supplied = np.asarray(res["input_power"]) + np.asarray(res["actuator_power"])
    return float(np.max(np.abs(res["power_balance_residual"]) / np.abs(supplied)))


def tracked_element_power(res: SimResult, preset) -> float:
    """The power balance of the tracked-element closure, ``max |residual| / input`` [-].

    Input ``T_in w1`` (the forces' work on the sheaves is left out: the closure has no
    consistent sheave power), output ``T_load w2``, kinetic energy of both pulleys.
    """
    p = preset.variator
    w1, w2 = np.asarray(res["primary_speed"]), np.asarray(res["secondary_speed"])
    t_in = preset.case.input_torque
    t_load = preset.case.load_torque
    kinetic = np.gradient(0.5 * p.primary_inertia * w1**2 + 0.5 * p.secondary_inertia * w2**2,
                          res.t)
    supplied = t_in * w1
    return float(np.max(np.abs(supplied - t_load * w2 - kinetic) / supplied))


def power_balance_section(t_end: float) -> dict[str, Any]:
    """The power balance of the belt closure in every mode and both presets."""
    from cvt_casadi.components.variator_transient import MODES

    rows = []
    for label, preset in (("bhate2009", presets.bhate2009()),
                          ("push_belt_transient", presets.push_belt_transient())):
        for mode in MODES:
            res, error = run_ours(build_model(preset, "belt", mode), output_grid(t_end),
                                  TOLERANCE)
            rows.append({"preset": label, "mode": mode, "status": res.status, "error": error,
                         "max_relative_residual": _power_residual(res),
                         "mean_dissipated_W": float(np.mean(res["dissipated_power"])),
                         "mean_input_W": float(np.mean(res["input_power"]))})
        old, error = run_ours(build_model(preset, "tracked_element"), output_grid(t_end),
                              TOLERANCE)
        rows.append({"preset": label, "mode": MODE, "closure": "tracked_element",
                     "status": old.status, "error": error,
                     "max_relative_unaccounted_power": tracked_element_power(old, preset)})
    belt = [r["max_relative_residual"] for r in rows if "max_relative_residual" in r]
    return {"t_end_s": t_end, "rows": rows,
            "power_balance_max_relative_residual": max(belt)}


def wrap_node_section(t_end: float) -> dict[str, Any]:
    """Convergence of the belt closure in ``wrap_nodes`` (push-belt preset, rtol 1e-9)."""
    preset = presets.push_belt_transient()
    finals = {}
    for n in WRAP_NODES:
        changed = presets.Bhate2009(variator=preset.variator.replace(wrap_nodes=n),
                                    case=preset.case)
        res, _ = run_ours(build_model(changed, "belt"), output_grid(t_end), 1e-9)
        finals[n] = {k: float(res.final(k)) for k in (
            "ratio", "secondary_speed", "primary_friction_torque", "primary_radial_speed")}
    ref = finals[WRAP_NODES[-1]]
    return {"nodes": list(WRAP_NODES), "finals": {str(n): v for n, v in finals.items()},
            "max_rel_difference_to_finest": {
                str(n): max(abs(v[k] / ref[k] - 1.0) for k in v)
                for n, v in finals.items() if n != WRAP_NODES[-1]}}


def key_figures_section(t_end: float) -> dict[str, Any]:
    """Thesis algorithm and both closures side by side, on both presets."""
    return {
        "t_end_s": t_end,
        "thesis": thesis_figures(run_thesis(t_end)),
        "ours": belt_figures(presets.bhate2009(), "presets.bhate2009()", t_end),
        "ours_push_belt": belt_figures(presets.push_belt_transient(),
                                       "presets.push_belt_transient()", t_end),
        "tracked_element": our_figures(presets.bhate2009(), "presets.bhate2009()", t_end),
        "tracked_element_push_belt": our_figures(presets.push_belt_transient(),
                                                 "presets.push_belt_transient()", t_end),
    }


# --------------------------------------------------------------------------- regime map


def call_operating_regime(params, case, input_torques: np.ndarray, load_torques: np.ndarray,
                          duration: float):
    """The one call of ``cvt_casadi.operating_regime`` (adjust here if its signature moves)."""
    return cvt_casadi.operating_regime(params, case, input_torques=input_torques,
                                       load_torques=load_torques, duration=duration)


def regime_section(duration: float) -> dict[str, Any] | str:
    """Wall time of the 10 x 10 (``T_in``, ``T_load``) map, or ``"not available"``."""
    if not hasattr(cvt_casadi, "operating_regime"):
        return "not available"
    preset = presets.push_belt_transient()
    input_torques = np.linspace(*REGIME_INPUT_TORQUES, REGIME_SIZE)
    load_torques = np.linspace(*REGIME_LOAD_TORQUES, REGIME_SIZE)
    wall, result = timed(call_operating_regime, preset.variator, preset.case, input_torques,
                         load_torques, duration)
    return {
        "preset": "presets.push_belt_transient(), belt closure",
        "input_torques_Nm": input_torques.tolist(),
        "load_torques_Nm": load_torques.tolist(),
        "duration_s": duration,
        "wall_time_s": wall,
        "budget_s": REGIME_BUDGET_S,
        "aim_met": wall < REGIME_BUDGET_S,
        "result_type": type(result).__name__,
        "cpus": os.cpu_count(),
        "summary": summarize_regime(result),
    }


def summarize_regime(result) -> dict[str, Any] | None:
    """Counts of an :class:`OperatingRegime` result (``None`` if its layout is unknown)."""
    try:
        transmits = np.asarray(result.transmits, dtype=bool)
        min_force = np.asarray(result.min_force, dtype=float)
        max_force = np.asarray(result.max_force, dtype=float)
        values = [p.value for p in result.sweep.ok]
        runs = sum(int(v["runs"]) for v in values if isinstance(v, dict) and "runs" in v)
        finite = np.isfinite(min_force) & np.isfinite(max_force)
        return {
            "points": int(transmits.size),
            "points_transmitting": int(transmits.sum()),
            "points_failed": len(result.failed),
            "simulate_runs": runs,
            "min_force_range_N": _range(min_force[finite]) if finite.any() else None,
            "max_force_range_N": _range(max_force[finite]) if finite.any() else None,
        }
    except (AttributeError, TypeError, ValueError, KeyError):
        return None


# --------------------------------------------------------------------------- main


def _jsonable(obj: Any) -> Any:
    """Plain-Python copy of ``obj`` (NaN and inf as None, numpy scalars as Python)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _power(t_end: float) -> dict[str, Any]:
    section = power_balance_section(t_end)
    return {"power_balance_max_relative_residual":
            section["power_balance_max_relative_residual"], "power_balance": section}


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark, print the JSON object and return it."""
    args, repeats = parse_run_options(
        __doc__, argv, repeats=3, quick_repeats=1,
        repeats_help="timed runs per route (default 3; 1 with --quick)",
        quick_help="smoke test: 0.02 s, 1 repeat, reference 1e-9, no regime map")
    t_end = T_END_QUICK if args.quick else T_END
    reference_tol = REFERENCE_TOLERANCE_QUICK if args.quick else REFERENCE_TOLERANCE

    result = {
        "benchmark": "transient_variator_vs_thesis",
        "quick": args.quick,
        "case": "presets.bhate2009() (thesis default: Fz2 = 30 kN, T_in = 200 N m, "
                "T_load = 100 N m)",
        "timing": timing_section(t_end, repeats),
        "timing_compiled": timing_section(t_end, repeats, compiled=True),
        "timing_dense_output": timing_section(t_end, repeats, DENSE_OUTPUT_STEP),
        "timing_tracked_element": timing_section(t_end, repeats, closure="tracked_element"),
        "self_convergence": convergence_section(t_end, reference_tol),
        "wrap_node_convergence": wrap_node_section(t_end),
        **_power(t_end),
        "key_figures": key_figures_section(t_end),
        "operating_regime": ("skipped (--quick)" if args.quick else regime_section(T_END)),
        **environment(),
    }
    result = _jsonable(result)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
