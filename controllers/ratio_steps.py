"""Ratio-step comparison of the ratio controllers on the whole car (same plant, noise, delay).

Plant: the seed 004 car on a chassis dynamometer at 50 km/h (:class:`~cvt_casadi.powertrain.
Powertrain` with ``road="dyno"``), converter locked, throttle held, the friction coefficient a
symbolic parameter so the plant can differ from the controllers' design value (mismatch).
Reference: the ratio-step sequence 1.0 -> 0.7 -> 1.5 -> 2.1 -> 0.6 of ``tests/test_sampled.py``.
The classical laws (PI, fuzzy, LQR, gain-scheduled LQR of :mod:`controllers.sampled`) drive the
primary valve with the secondary pressure held (their design); the NMPC drives both valves.
:func:`ratio_step_kpis` gives the table of the issue: ratio IAE / RMS, overshoot, settling,
actuator effort and rate, max torque ratio, slip and pump energy, solver failures, time per step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from cvt_casadi import TimeSeries
from cvt_casadi.linearize import operating_point
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.presets import PassengerCar
from cvt_casadi.results import SimResult

from .sampled import metrics

STEP_TIMES = (0.0, 0.5, 3.0, 5.5, 8.0)
STEP_RATIOS = (1.0, 0.7, 1.5, 2.1, 0.6)
STEP_SEQUENCE = TimeSeries(list(STEP_TIMES), list(STEP_RATIOS), "previous")
RUN_LENGTH = 10.5  # s
SPEED = 50.0 / 3.6  # m/s, dynamometer
HELD = {"lockup_command": 1.0, "throttle": 0.2, "secondary_pressure_command": 1.5e6}
#: measurement noise (1 sigma) of the comparison: ratio sensor, pressure sensors, speeds
NOISE = {"ratio": 0.003, "primary_pressure": 2e4, "secondary_pressure": 2e4,
         "primary_speed": 0.5, "secondary_speed": 0.5, "engine_speed": 0.5}


def dyno_car(params: PassengerCar) -> tuple[Any, Any]:
    """The car on the dynamometer (friction coefficient symbolic) and its start point at
    ratio 1 (an :class:`~cvt_casadi.linearize.OperatingPoint`).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    """
    car = Powertrain(params, "torque_converter", initial_speed=SPEED, initial_ratio=1.0,
                     road="dyno", symbolic=("variator.friction_coefficient",)).model
    w_s = SPEED / params.vehicle.wheel_radius * params.driveline.final_drive_ratio
    fixed = {"wheel_speed": SPEED / params.vehicle.wheel_radius, **HELD}
    start = operating_point(car, {"ratio": 1.0, **fixed},
                            guess={"primary_speed": w_s, "engine_speed": w_s})
    return car, start


def classical_controllers(params: PassengerCar, car: Any, dt: float) -> dict[str, Any]:
    """PI, fuzzy, LQR and gain-scheduled LQR on the primary valve, as sampled controllers.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    car : Model
        The car on the dynamometer (:func:`dyno_car`).
    dt : float
        Sample time [s].
    """
    from .pi import RatioPIGains
    from .sampled import (
        as_sampled,
        design_lqr,
        fuzzy_controller,
        gain_scheduled_lqr,
        lqr_controller,
        pi_controller,
        pressure_actuated,
    )

    hyd, var = params.hydraulics, params.variator
    fixed = {"wheel_speed": SPEED / params.vehicle.wheel_radius, **HELD}
    act = ("primary_pressure_command",)
    weights = {"r_force": 1e-9 * hyd.primary_piston_area**2, "q_speed": 1e-14,
               "q_integral": 20.0}  # as tests/test_sampled_vehicle.py
    pi = pressure_actuated(pi_controller(var, dt, RatioPIGains(bandwidth=5.0,
                                                               integral_corner=1.5),
                                         hydraulics=hyd), hyd)
    fuzzy = pressure_actuated(fuzzy_controller(var, dt, hydraulics=hyd), hyd)
    lqr = lqr_controller(car, design_lqr(car, 1.0, dt, fixed=fixed, actuated=act, **weights),
                         dt, actuated=act, hydraulics=hyd)
    gs = gain_scheduled_lqr(car, [0.6, 0.9, 1.3, 1.7, 2.1], dt, fixed=fixed, actuated=act,
                            hydraulics=hyd, **weights)
    return {"pi": as_sampled(pi), "fuzzy": as_sampled(fuzzy), "lqr": as_sampled(lqr),
            "gs_lqr": as_sampled(gs)}


def run_ratio_steps(car: Any, start: Any, controller: Any, *, t_end: float = RUN_LENGTH,
                    noise: Mapping[str, float] | None = None, delay_steps: int = 1,
                    friction_coefficient: float = 0.09, seed: int = 0) -> SimResult:
    """One controller on the step sequence (noise on the signals it measures, actuator delay,
    the plant's friction coefficient).

    Parameters
    ----------
    car : Model
        The car on the dynamometer (:func:`dyno_car`).
    start : OperatingPoint
        Start point (:func:`dyno_car`).
    controller : SampledController
        The controller under test.
    t_end : float
        End time [s].
    noise : mapping of str to float, optional
        Standard deviation of the noise on each measured signal [SI] (default :data:`NOISE`).
    delay_steps : int
        Actuator delay in samples.
    friction_coefficient : float
        Friction coefficient of the plant [-].
    seed : int
        Seed of the noise.
    """
    from .sampled import run_stepwise

    noise = NOISE if noise is None else noise
    measured = [n for n in noise if n in controller.measured]
    return run_stepwise(car, controller, STEP_SEQUENCE, t_end, x0=start.x, inputs=start.u,
                        noise_std={n: noise[n] for n in measured}, delay_steps=delay_steps,
                        seed=seed, rtol=1e-7, atol=1e-7,
                        params={"variator.friction_coefficient": friction_coefficient})


def ratio_step_kpis(res: SimResult, *, preview: float = 0.0) -> dict[str, float]:
    """KPIs of one ratio-step run (see the module docstring).

    Parameters
    ----------
    res : SimResult
        A simulation result.
    preview : float
        Preview horizon of the controller [s] (:func:`controllers.sampled.metrics.step_metrics`).
    """
    dt = float(res.t[1] - res.t[0])
    steps = metrics.step_metrics(res, band=0.05, preview=preview)
    whole = metrics.run_metrics(res)
    cmds = ("primary_pressure_command", "secondary_pressure_command")
    effort = float(np.mean([np.mean(np.abs(res[n])) for n in cmds]))
    rate = float(max(np.max(np.abs(np.diff(res[n]))) / dt for n in cmds))
    out = {"ratio_iae": whole["iae"], "ratio_rms": whole["rms"],
           "max_overshoot": max(m["overshoot"] for m in steps),
           "max_settling_time_s": max(m["settling_time"] for m in steps),
           "all_settled": float(all(m["settled"] for m in steps)),
           "mean_pressure_command_mpa": effort / 1e6,
           "max_pressure_rate_mpa_per_s": rate / 1e6,
           "max_torque_ratio": float(max(np.max(res["primary_torque_ratio"]),
                                         np.max(res["secondary_torque_ratio"]))),
           "samples_above_capacity": int(np.sum(np.maximum(res["primary_torque_ratio"],
                                                           res["secondary_torque_ratio"]) > 1.0)),
           "slip_energy_j": float(np.sum(res["variator_slip_loss"][:-1]) * dt),
           "pump_energy_j": float(np.sum(res["pump_power"][:-1]) * dt)}
    meta = getattr(res, "meta", {}) or {}
    for key in ("controller_time_median_s", "controller_time_p99_s", "failures", "fallbacks"):
        if key in meta:
            out[key] = float(meta[key])
    if "controller_success" in res:
        out["solver_failures"] = int(np.sum(res["controller_success"] < 0.5))
        out["median_iterations"] = float(np.median(res["controller_iterations"]))
    out["median_step_ms"] = 1e3 * float(np.median(res["controller_wall_time"]))
    out["p99_step_ms"] = 1e3 * float(np.percentile(res["controller_wall_time"], 99))
    return out
