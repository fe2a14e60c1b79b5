"""Clamping strategies side by side on a drive cycle, and the sensitivity to their settings.

:func:`compare_strategies` runs the closed loop with each clamping strategy and returns the
issue 12 table (:data:`controllers.kpi.CLAMPING_KPIS` and more); :func:`sensitivity` moves
one setting of the optimal strategy (an assumed value) and reports how far the table moves.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi import cycles as cycle_data
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.presets import PassengerCar

from .closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle
from .kpi import cycle_kpis
from .lean_clamping import OptimalClampingLoop
from .optimal_clamping import OptimalClampingSettings


def _cycle(cycle: Any, t_end: float | None) -> cycle_data.DriveCycle:
    trace = cycle_data.load(cycle) if isinstance(cycle, str) else cycle
    if t_end is not None:
        trace = trace.slice(float(trace.time[0]), float(t_end))
    return trace


def run_strategy(params: PassengerCar, launch: str, settings: BaselineSettings,
                 cycle: Any = "wltc_class3b", *, t_end: float | None = None,
                 output_step: float = 0.05, inputs: dict | None = None) -> dict[str, float]:
    """KPIs (:func:`controllers.kpi.cycle_kpis`) of one closed-loop run, with
    ``pump_and_variator_loss_kj`` and the wall time of build and run.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    settings : BaselineSettings
        Settings of the closed loop.
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one.
    t_end : float, optional
        End time [s] (default: the whole cycle).
    output_step : float
        Spacing of the output grid [s].
    inputs : dict, optional
        Extra inputs of the closed loop by name (:func:`controllers.closed_loop.run_cycle`).
    """
    import time

    powertrain = Powertrain(params, launch)
    tic = time.perf_counter()
    model = closed_loop_with_kpis(powertrain, settings)
    built = time.perf_counter()
    res = run_cycle(powertrain, _cycle(cycle, t_end), model=model, output_step=output_step,
                    inputs=inputs)
    kpis = cycle_kpis(res, params.engine)
    kpis["pump_and_variator_loss_kj"] = kpis["pump_energy_kj"] + kpis["variator_loss_kj"]
    kpis["build_s"], kpis["run_s"] = built - tic, time.perf_counter() - built
    return kpis


def compare_strategies(params: PassengerCar, launch: str, cycle: Any = "wltc_class3b", *,
                       t_end: float | None = None, output_step: float = 0.05,
                       margin_kinds: tuple[str, ...] = ("capacity",)) -> dict[str, dict]:
    """The safety factor and the optimal strategy (one row per margin kind) on one cycle.

    Returns ``{row: kpis}`` with rows ``"safety_factor"`` and ``"optimal"`` (and
    ``"optimal_traction_peak"`` if asked), each with ``*_vs_safety_factor`` ratios of the
    mean secondary force and of the pump + variator loss energy.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one.
    t_end : float, optional
        End time [s] (default: the whole cycle).
    output_step : float
        Spacing of the output grid [s].
    margin_kinds : tuple of str
        Margin kinds of the optimal strategy, one row each (``"capacity"``,
        ``"traction_peak"``).
    """
    rows = {"safety_factor": BaselineSettings()}
    for kind in margin_kinds:
        name = "optimal" if kind == "capacity" else f"optimal_{kind}"
        rows[name] = BaselineSettings(clamping_strategy="optimal",
                                      optimal_clamping=OptimalClampingSettings(
                                          margin_kind=kind))
    table = {name: run_strategy(params, launch, s, cycle, t_end=t_end,
                                output_step=output_step) for name, s in rows.items()}
    base = table["safety_factor"]
    for kpis in table.values():
        kpis["clamping_force_vs_safety_factor"] = (kpis["clamping_force_mean_kn"]
                                                   / base["clamping_force_mean_kn"])
        kpis["loss_energy_vs_safety_factor"] = (kpis["pump_and_variator_loss_kj"]
                                                / base["pump_and_variator_loss_kj"])
    return table


def sensitivity(params: PassengerCar, launch: str, field: str, values: tuple[float, ...],
                cycle: Any = "wltc_class3b", *, t_end: float | None = None,
                output_step: float = 0.05) -> dict[float, dict]:
    """The optimal strategy's KPIs with one setting moved.

    ``field``: ``"margin"`` (:class:`~controllers.optimal_clamping.OptimalClampingSettings`)
    or a field of :class:`~controllers.lean_clamping.OptimalClampingLoop`.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    field : str
        The setting moved: ``"margin"`` or a field of
        :class:`~controllers.lean_clamping.OptimalClampingLoop`.
    values : tuple of float
        Its values [SI].
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one.
    t_end : float, optional
        End time [s] (default: the whole cycle).
    output_step : float
        Spacing of the output grid [s].
    """
    loop_fields = {f.name for f in dataclasses.fields(OptimalClampingLoop)}
    if field != "margin" and field not in loop_fields:
        raise ValueError(f"field = {field!r} is not allowed: must be 'margin' or one of "
                         f"{sorted(loop_fields)}")
    out = {}
    for value in values:
        if field == "margin":
            settings = BaselineSettings(clamping_strategy="optimal",
                                        optimal_clamping=OptimalClampingSettings(margin=value))
        else:
            settings = BaselineSettings(clamping_strategy="optimal",
                                        optimal_loop=OptimalClampingLoop(**{field: value}))
        out[value] = run_strategy(params, launch, settings, cycle, t_end=t_end,
                                  output_step=output_step)
    return out
