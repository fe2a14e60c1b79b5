"""Key performance indicators of a drive-cycle run."""

from __future__ import annotations

from typing import Any

import numpy as np

from cvt_casadi.components.engine import fuel_consumption_l_per_100km
from cvt_casadi.model import Model, with_integrals
from cvt_casadi.parameters.engine import EngineParams
from cvt_casadi.powertrain import energy_balance_terms
from cvt_casadi.results import SimResult
from cvt_casadi.units import KMH, RPM

#: Integrated signals the KPIs need: ``{state: signal}``.
KPI_INTEGRALS = {
    "fuel_mass": "fuel_rate", "distance": "vehicle_speed",
    "pump_energy": "pump_power", "variator_input_energy": "variator_input_power",
    "variator_output_energy": "variator_output_power", "slip_energy": "variator_slip_loss",
    "fuel_energy": "fuel_power", "engine_energy": "engine_power",
}
#: the clamping figures of issue 12's table (keys of :func:`cycle_kpis`)
CLAMPING_KPIS = ("clamping_force_mean_kn", "primary_force_mean_kn", "pump_energy_kj",
                 "slip_energy_kj", "variator_torque_loss_kj", "variator_loss_kj",
                 "fuel_l_per_100km", "time_above_capacity_s", "speed_error_rms_kmh")
DRIVING_SPEED = 0.5  # m/s: samples above this count as driving for the slip statistics


_STATE_OF_SIGNAL = {signal: state for state, signal in KPI_INTEGRALS.items()}


def energy_state(signal: str) -> str:
    """Name of the integrator state that holds the time integral of ``signal``.

    Parameters
    ----------
    signal : str
        A power signal name.
    """
    return _STATE_OF_SIGNAL.get(signal, f"{signal}_energy")


def with_kpi_integrals(model: Model, launch: str) -> Model:
    """``model`` plus one integrator state per KPI signal and energy-balance term.

    Parameters
    ----------
    model : Model
        A closed loop of the Powertrain.
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the powertrain.
    """
    terms = energy_balance_terms(launch)
    extra = {energy_state(name): name for name in terms["losses"] + terms["stored"]
             if name not in _STATE_OF_SIGNAL}
    return with_integrals(model, {**KPI_INTEGRALS, **extra}, nominal=1e5)


def energy_balance(res: SimResult, launch: str) -> dict[str, float]:
    """Engine work minus every loss minus the change in stored energy, over the run [J].

    Returns the terms, the residual and the residual relative to the positive engine work
    (``relative_residual``).

    Parameters
    ----------
    res : SimResult
        A simulation result.
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the powertrain.
    """
    terms = energy_balance_terms(launch)
    losses = {n: res.final(energy_state(n)) for n in terms["losses"]}
    stored = {n: res.final(energy_state(n)) for n in terms["stored"]}
    kinetic = res["kinetic_energy"][-1] - res["kinetic_energy"][0]
    source = res.final("engine_energy")
    residual = source - sum(losses.values()) - sum(stored.values()) - kinetic
    scale = max(abs(source), sum(abs(v) for v in losses.values()))
    return {"engine_energy": source, **{f"{k}_energy": v for k, v in losses.items()},
            "kinetic_energy_change": kinetic, "residual": residual,
            "relative_residual": residual / scale}


def time_above_capacity(res: SimResult) -> float:
    """Time [s] with the belt torque above the capacity of either pulley.

    Counted on the run's output grid (``res.t``) with the left-point rule: a sample with
    ``max(|primary_torque_ratio|, |secondary_torque_ratio|) > 1`` counts for the interval
    to the next sample.  The grid is the caller's (``run_cycle``'s ``output_step``, 1 s by
    default), so excursions shorter than a grid step may be missed or over-counted.

    Parameters
    ----------
    res : SimResult
        A simulation result.
    """
    worst = np.maximum(np.abs(res["primary_torque_ratio"]),
                       np.abs(res["secondary_torque_ratio"]))
    return float(np.sum(np.diff(res.t) * (worst[:-1] > 1.0)))


def cycle_kpis(res: SimResult, engine_params: EngineParams) -> dict[str, Any]:
    """Speed tracking, fuel, efficiency, slip, clamping, limits and lock-up figures of a run.

    ``variator_efficiency`` is the variator output over input energy (every variator loss:
    slip and torque losses).  The limit figures are maxima over the output grid:
    ``max_engine_speed_rpm``, ``max_engine_power_kw``, ``max_ratio_rate_per_s`` (of
    ``|shift_rate|``), and ``time_above_capacity_s`` (:func:`time_above_capacity`).
    Clamping: ``clamping_force_mean_kn`` (mean secondary force), ``primary_force_mean_kn``,
    ``pump_energy_kj`` and ``variator_loss_kj`` (slip + torque losses).

    Parameters
    ----------
    res : SimResult
        A run of a model made with :func:`with_kpi_integrals` (states ``fuel_mass``,
        ``distance``, ...) and the baseline controller's signals.
    engine_params : EngineParams
        Engine parameters (fuel density for the volume figures).
    """
    t = res.t
    error = res["reference_speed"] - res["vehicle_speed"]
    distance = res.final("distance")
    fuel = res.final("fuel_mass")
    driving = res["vehicle_speed"] > DRIVING_SPEED
    slip = np.abs(res["variator_slip"][driving]) if np.any(driving) else np.zeros(1)
    ratio_error = (res["target_ratio"] - res["ratio"])[driving] if np.any(driving) else [0.0]
    dt = np.diff(t)
    kpis: dict[str, Any] = {
        "duration_s": float(t[-1] - t[0]),
        "distance_km": distance / 1e3,
        "speed_error_rms_kmh": float(np.sqrt(np.mean(error**2)) / KMH),
        "speed_error_max_kmh": float(np.max(np.abs(error)) / KMH),
        "fuel_g": fuel * 1e3,
        "fuel_l_per_100km": fuel_consumption_l_per_100km(fuel, distance, engine_params)
        if distance > 0
        else float("nan"),
        "fuel_g_per_km": fuel * 1e3 / (distance / 1e3) if distance > 0 else float("nan"),
        "variator_efficiency": (res.final("variator_output_energy")
                                / res.final("variator_input_energy")),
        "slip_mean_percent": float(np.mean(slip) * 100),
        "slip_p95_percent": float(np.percentile(slip, 95) * 100),
        "slip_max_percent": float(np.max(slip) * 100),
        "slip_energy_kj": res.final("slip_energy") / 1e3,
        "variator_torque_loss_kj": res.final(energy_state("variator_torque_loss")) / 1e3,
        "time_above_capacity_s": time_above_capacity(res),
        "max_engine_speed_rpm": float(np.max(res["engine_speed"]) / RPM),
        "max_engine_power_kw": float(np.max(res["engine_power"]) / 1e3),
        "max_ratio_rate_per_s": float(np.max(np.abs(res["shift_rate"]))),
        "pump_energy_kj": res.final("pump_energy") / 1e3,
        "variator_loss_kj": (res.final("slip_energy")
                             + res.final(energy_state("variator_torque_loss"))) / 1e3,
        "clamping_force_mean_kn": float(np.mean(res["secondary_force"]) / 1e3),
        "primary_force_mean_kn": float(np.mean(res["primary_force"]) / 1e3),
        "ratio_error_rms": float(np.sqrt(np.mean(np.square(ratio_error)))),
        "engine_energy_kj": res.final("engine_energy") / 1e3,
        "fuel_energy_kj": res.final("fuel_energy") / 1e3,
    }
    if "lockup_engaged" in res:
        locked = res["lockup_engaged"] > 0.5
        kpis["lockup_time_s"] = float(np.sum(dt * locked[:-1]))
        kpis["lockup_time_percent"] = 100 * kpis["lockup_time_s"] / kpis["duration_s"]
    return kpis
