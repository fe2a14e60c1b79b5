"""Figures of a drive-cycle run (used by the CLI and the notebooks)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cvt_casadi.components.engine_plots import plot_fuel_map
from cvt_casadi.presets import PassengerCar
from cvt_casadi.results import SimResult
from cvt_casadi.units import KMH, RPM

#: Slip range always shown [%]: the normal operating band (micro-slip of 0...2 %).
SLIP_AXIS_MIN_RANGE = (-1.0, 3.0)


def slip_axis_limits(slip_percent: np.ndarray) -> tuple[float, float]:
    """Slip axis limits [%]: at least :data:`SLIP_AXIS_MIN_RANGE`, widened to show every
    finite sample (the KPI table's maximum slip is never clipped), with a 5 % margin.

    Parameters
    ----------
    slip_percent : numpy.ndarray
        Variator slip [%].
    """
    finite = np.asarray(slip_percent, dtype=float)
    finite = finite[np.isfinite(finite)]
    lo, hi = SLIP_AXIS_MIN_RANGE
    if finite.size:
        lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
    pad = 0.05 * (hi - lo)
    return lo - pad if lo < SLIP_AXIS_MIN_RANGE[0] else lo, (
        hi + pad if hi > SLIP_AXIS_MIN_RANGE[1] else hi)


def cycle_figures(res: SimResult, params: PassengerCar, title: str = "") -> dict[str, Any]:
    """Speed trace, ratio, engine operating points on the BSFC map, slip, hydraulics.

    Returns ``{file_stem: matplotlib Figure}``.

    Parameters
    ----------
    res : SimResult
        A simulation result.
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    title : str
        Title of the figures.
    """
    import matplotlib.pyplot as plt

    t = res.t
    figs: dict[str, Any] = {}
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(10, 5.5),
                                   gridspec_kw={"height_ratios": [3, 1]})
    ax1.plot(t, res["reference_speed"] / KMH, "k", lw=1.0, label="cycle")
    ax1.plot(t, res["vehicle_speed"] / KMH, "C1", lw=1.0, label="vehicle")
    ax1.set_ylabel("speed [km/h]")
    ax1.legend()
    ax2.plot(t, (res["reference_speed"] - res["vehicle_speed"]) / KMH, "C3", lw=0.8)
    ax2.set_ylabel("error [km/h]")
    ax2.set_xlabel("time [s]")
    fig.suptitle(f"{title} speed trace")
    figs["speed"] = fig

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(10, 5.5))
    ax1.plot(t, res["target_ratio"], "k", lw=0.8, label="target")
    ax1.plot(t, res["ratio"], "C0", lw=1.0, label="ratio")
    ax1.set_ylabel("geometric ratio [-]")
    ax1.legend()
    ax2.plot(t, res["engine_speed"] / RPM, "C2", lw=0.8, label="engine")
    ax2.plot(t, res["target_engine_speed"] / RPM, "k", lw=0.6, label="target (OOL)")
    ax2.set_ylabel("speed [rpm]")
    ax2.set_xlabel("time [s]")
    ax2.legend()
    fig.suptitle(f"{title} ratio and engine speed")
    figs["ratio"] = fig

    fig, ax = plt.subplots(figsize=(8, 6))
    plot_fuel_map(params.engine, ax=ax)
    firing = res["engine_torque"] > 0
    ax.scatter(res["engine_speed"][firing] / RPM, res["engine_torque"][firing], s=4,
               c="C3", alpha=0.5, label="operating points")
    ax.legend(loc="lower right", fontsize="small")
    ax.set_title(f"{title} engine operating points on the BSFC map [g/kWh]")
    figs["engine_map"] = fig

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(10, 5.5))
    slip = res["variator_slip"] * 100
    ax1.plot(t, slip, "C4", lw=0.8)
    ax1.set_ylabel("variator slip [%]")
    ax1.set_ylim(*slip_axis_limits(slip))
    ax2.plot(t, res["torque_ratio"], "C5", lw=0.8)
    ax2.set_ylabel("torque ratio T_p / T_max [-]")
    ax2.set_xlabel("time [s]")
    fig.suptitle(f"{title} belt slip and torque ratio")
    figs["slip"] = fig

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(10, 5.5))
    for name, label in (("primary_pressure", "primary"), ("secondary_pressure", "secondary"),
                        ("line_pressure", "line")):
        ax1.plot(t, res[name] / 1e5, lw=0.8, label=label)
    ax1.set_ylabel("pressure [bar]")
    ax1.legend()
    for name, label in (("primary_force", "primary"), ("secondary_force", "secondary")):
        ax2.plot(t, res[name] / 1e3, lw=0.8, label=label)
    ax2.set_ylabel("clamping force [kN]")
    ax2.set_xlabel("time [s]")
    ax2.legend()
    fig.suptitle(f"{title} hydraulics")
    figs["hydraulics"] = fig
    for f in figs.values():
        f.tight_layout()
    return figs
