"""Torque-shock robustness of the clamping strategies (issue 12 item 4).

The safety factor of the conventional clamping law (:mod:`controllers.clamping`) exists for
torque the estimate does not see.  Each shock here is a short run of the full symbolic closed
loop (plant :class:`~cvt_casadi.powertrain.Powertrain` + baseline controller,
:func:`~controllers.closed_loop.closed_loop_with_kpis`) from a settled operating state, on a
fine output grid (default 2 ms) so the excursions above the belt's torque capacity are
resolved:

``tip_in``
    Cruise (default 50 km/h, level), then the driver's reference acceleration steps from 0 to
    ``size`` [m/s^2] (default 1) and stays there for ``duration`` [s] (the reference speed
    ramps with it): the driver's wheel-force demand, and so the engine torque demand, step up
    by ``(m + m_eq) size``.
``kick_down``
    Cruise (default 50 km/h, level, the ratio near overdrive), then a reference acceleration
    of ``size`` (default 5 m/s^2) beyond what the car can do: the demand saturates at full
    load and the OOL strategy asks for the highest engine speed, so the ratio controller
    downshifts as fast as it can (about 3 1/s).  The upstream inertia torque of that shift,
    ``J_in dw_p/dt``, exceeds the engine torque: the belt torque reverses (the wheels speed
    the engine side up) while the primary force is lowered to downshift.
``road_bump``
    Climbing (default 50 km/h on a 6 % grade: a steady, high belt torque), then the wheel hops
    after a bump: the driven axle's normal load drops to ``size`` (default 0.1) times its
    static value for ``duration`` (default 40 ms) and comes back.  Plausibility: the unsprung
    mass on the tyre's vertical stiffness has its wheel-hop mode at about 10-15 Hz, so after a
    bump crest the wheel unloads for roughly half a period, 30-50 ms.  While unloaded the tyre
    force collapses (``D = mu N``), the drive torque spins the wheel up; when the load returns
    the tyre re-grips and decelerates the wheel and everything geared to it, the engine side
    through the belt: a short, large load-torque pulse at the tyre.  The landing overshoot of
    the load (above its static value) is not modelled (the load share is bounded to [0, 1]);
    it would make the re-grip harder.
``low_mu_patch``
    Climbing as for the bump, then a patch of ice or wet paint: the tyre's peak friction
    coefficient drops to ``size`` (default 0.1) for ``duration`` (default 0.5 s) and returns
    to its nominal value.  The tyre force falls below the drive force, the wheel spins up (the
    driver's speed PI even adds demand as the car slows), and the re-grip on dry asphalt
    stops the spinning wheel, engine and primary in a few tens of milliseconds: the classic
    belt-slip shock.  The model has one (lumped) driven wheel, so a mu-split is not possible.

Bump and patch need a tyre parameter that changes during the run; the model's parameters are
constant within an integrator run, so these two run in three segments (before, during, after)
with the parameter (``tyre.driven_axle_load_share`` or ``tyre.peak_friction_coefficient``,
symbolic in the closed loop built here) changed between segments and the whole state carried
over exactly: no component change.  Tip-in and kick-down are one :func:`~cvt_casadi.simulate`
each.  Every shock run starts from the end of a settling run (``settle_time``, default 10 s) at
the operating state, started from the no-slip speeds at the strategy's target ratio.

:func:`run_shock` runs one shock, :func:`shock_metrics` gives its figures (both torque ratios,
time above capacity, slip energy, slip, macro-slip time, peak secondary force),
:func:`shock_figure` the time traces, :func:`compare` the table over shocks and strategies;
``python -m controllers.shocks`` prints it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cvt_casadi.components import vehicle as veh
from cvt_casadi.components.operating_line import ool_speed_function
from cvt_casadi.model import Model
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.results import SimResult
from cvt_casadi.simulate import TimeSeries, simulate
from cvt_casadi.units import KMH, RPM

from .clamping import ClampingSettings
from .closed_loop import BaselineSettings, closed_loop_with_kpis
from .kpi import time_above_capacity
from .strategies import target_engine_speed, target_ratio

#: tyre parameters kept symbolic in the shock closed loop (changed between segments)
SHOCK_PARAMETERS = ("tyre.peak_friction_coefficient", "tyre.driven_axle_load_share")
SHOCK_TIME = 0.5  #: s: time of the shock in a shock run (steady before it)
RECOVERY_TIME = 1.5  #: s: run after the end of a bump or patch
MAX_OUTPUT_STEP = 5e-3  #: s: coarsest grid that resolves a shock


@dataclasses.dataclass(frozen=True)
class ShockSpec:
    """One shock: what ``size`` and ``duration`` mean, defaults and allowed ranges.

    Parameters
    ----------
    name : str
        Shock name.
    size_meaning : str
        What ``size`` is.
    size_unit : str
        Unit of ``size``.
    size : float
        Default size [SI] (in ``size_unit``).
    size_range : tuple of float
        Allowed sizes [SI].
    duration : float
        Default duration [s].
    duration_range : tuple of float
        Allowed durations [s].
    speed : float
        Default operating speed [m/s].
    grade : float
        Default operating grade [rad].
    signal : str
        The shock input as a signal of the run (for the figure).
    parameter : str, optional
        Tyre parameter changed during the shock (segmented run).
    """

    name: str
    size_meaning: str
    size_unit: str
    size: float
    size_range: tuple[float, float]
    duration: float
    duration_range: tuple[float, float]
    speed: float  #: m/s: default operating speed
    grade: float  #: rad: default operating grade
    signal: str  #: the shock input as a signal of the run (for the figure)
    parameter: str | None = None  #: tyre parameter changed during the shock (segmented run)


_GRADE_6 = math.atan(0.06)
_SPECS = (
    ShockSpec("tip_in", "reference acceleration step", "m/s^2", 1.0, (0.1, 3.0), 2.5,
              (0.1, 10.0), 50 * KMH, 0.0, "reference_acceleration"),
    ShockSpec("kick_down", "reference acceleration (beyond full power)", "m/s^2", 5.0,
              (2.0, 10.0), 2.5, (0.1, 10.0), 50 * KMH, 0.0, "reference_acceleration"),
    ShockSpec("road_bump", "normal load during the hop / static load", "-", 0.1, (0.0, 0.9),
              0.04, (0.005, 0.2), 50 * KMH, _GRADE_6, "normal_load",
              "tyre.driven_axle_load_share"),
    ShockSpec("low_mu_patch", "tyre peak friction coefficient on the patch", "-", 0.1,
              (0.02, 0.9), 0.5, (0.02, 3.0), 50 * KMH, _GRADE_6,
              "tyre.peak_friction_coefficient", "tyre.peak_friction_coefficient"),
)
#: the shock scenarios, by name
SHOCK_SPECS: dict[str, ShockSpec] = {s.name: s for s in _SPECS}
#: names of the shocks
SHOCKS = tuple(SHOCK_SPECS)


def strategy_settings(name: str) -> BaselineSettings:
    """Baseline settings of a clamping strategy by name (:func:`strategies`).

    Parameters
    ----------
    name : str
        Strategy name (:func:`strategies`).
    """
    table = strategies()
    if name not in table:
        raise ValueError(f"strategy = {name!r} is not allowed: must be one of {list(table)}")
    return table[name]


def strategies() -> dict[str, BaselineSettings]:
    """The clamping strategies compared: ``safety_factor`` (S_f = 1.3, 4 kN floor), ``lean``
    (S_f = 1.1, no secondary floor: a minimal-margin law without the optimal strategy's
    estimates) and ``optimal`` (``clamping_strategy="optimal"``)."""
    table = {"safety_factor": BaselineSettings(),
             "lean": BaselineSettings(clamping=ClampingSettings(safety_factor=1.1,
                                                                min_force=0.0))}
    table["optimal"] = BaselineSettings(clamping_strategy="optimal")
    return table


def _check_range(label: str, value: Any, unit: str, bounds: tuple[float, float],
                 what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    lo, hi = bounds
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"{label} = {value!r} {unit} is out of range for {what}: must be "
                         f"within [{lo:g}, {hi:g}]")
    return x


def _cruise_ratio(params: Any, settings: BaselineSettings, speed: float, grade: float) -> float:
    """The strategy's target ratio at the steady road load (start of the settling run)."""
    c = params
    power = float(veh.road_load(speed, grade, c.vehicle, c.road)) * speed
    w_target = target_engine_speed(power, ool_speed_function(c.engine), settings.strategy)
    w_s = speed / c.vehicle.wheel_radius * c.driveline.final_drive_ratio
    return float(target_ratio(float(w_target), w_s, c.variator.ratio_limits, settings.strategy))


_MODELS: dict[Any, tuple[Powertrain, Model]] = {}
_MODEL_CACHE_SIZE = 16


def shock_model(powertrain: Powertrain, settings: BaselineSettings, speed: float,
                grade: float = 0.0) -> tuple[Powertrain, Model]:
    """The closed loop the shocks run on (cached): ``powertrain``'s parameters and launch
    device, rolling at ``speed`` [m/s] at the strategy's target ratio, the tyre parameters of
    :data:`SHOCK_PARAMETERS` symbolic.

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    settings : BaselineSettings
        Settings of the controller.
    speed : float
        Operating speed [m/s].
    grade : float
        Operating grade [rad].
    """
    symbolic = tuple(dict.fromkeys(powertrain.symbolic + SHOCK_PARAMETERS))
    ratio = _cruise_ratio(powertrain.params, settings, speed, grade)
    key: Any = (powertrain.params, powertrain.launch, symbolic, speed, ratio, settings)
    try:
        hit = _MODELS.get(key)
    except TypeError:  # unhashable settings: no cache
        key, hit = None, None
    if hit is not None:
        return hit
    plant = Powertrain(powertrain.params, powertrain.launch, initial_speed=speed,
                       initial_ratio=ratio, symbolic=symbolic)
    built = (plant, closed_loop_with_kpis(plant, settings))
    if key is not None:
        while len(_MODELS) >= _MODEL_CACHE_SIZE:
            _MODELS.pop(next(iter(_MODELS)))
        _MODELS[key] = built
    return built


def _grid(t0: float, t1: float, step: float) -> np.ndarray:
    n = max(1, round((t1 - t0) / step))
    return np.linspace(t0, t1, n + 1)


def _final_state(model: Model, res: SimResult) -> dict[str, float]:
    return {n: float(res[n][-1]) for n in model.names("state")}


def _join(parts: Sequence[SimResult]) -> SimResult:
    """Segments end to end (each boundary kept twice: before and after the parameter step)."""
    first = parts[0]
    joined = SimResult(np.concatenate([p.t for p in parts]),
                       {n: np.concatenate([p[n] for p in parts]) for n in first.names},
                       first.units, first.kinds, first.model_name,
                       {"segments": [p.stats for p in parts]})
    return joined


def run_shock(name: str, powertrain: Powertrain, settings: BaselineSettings | None = None, *,
              size: float | None = None, duration: float | None = None,
              speed: float | None = None, grade: float | None = None,
              output_step: float = 2e-3, settle_time: float = 10.0, rtol: float = 1e-6,
              atol: float = 1e-6) -> SimResult:
    """One torque shock on the closed loop (plant + baseline controller), see the module text.

    Parameters
    ----------
    name : str
        One of :data:`SHOCKS`.
    powertrain : Powertrain
        Parameters and launch device of the plant (``road="vehicle"``); its start state is
        not used: the run is rebuilt rolling at ``speed`` with the tyre parameters of
        :data:`SHOCK_PARAMETERS` symbolic (:func:`shock_model`).
    settings : BaselineSettings, optional
        The controller (its ``clamping`` is the strategy under test).
    duration : float, optional
        Duration of the shock [s] (tip-in and kick-down: how long the demand is held, the
        run ends then; bump and patch: the hop or patch length, then 1.5 s of recovery).
    speed : float, optional
        Operating (reference) speed before the shock [m/s], within [5, 45].
    grade : float, optional
        Road grade during the run [rad], within [-0.1, 0.15].
    output_step : float
        Output grid step [s], within (0, 5e-3]: resolves the shock.
    settle_time : float
        Length of the settling run at the operating state before the shock run [s],
        within [1, 30].
    size : float, optional
        Size of the shock [SI], in its ``size_unit`` (:data:`SHOCK_SPECS`: meaning, unit,
        default, range).
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.

    Returns
    -------
    SimResult
        The shock run on ``t`` in ``[0, SHOCK_TIME + duration (+ RECOVERY_TIME)]``, the
        shock starting at :data:`SHOCK_TIME`; ``res.meta`` holds the shock's name, size,
        duration, start and end time, speed, grade and input signal.
    """
    if name not in SHOCK_SPECS:
        raise ValueError(f"shock name = {name!r} is not allowed: must be one of {list(SHOCKS)}")
    spec = SHOCK_SPECS[name]
    if not isinstance(powertrain, Powertrain) or powertrain.road != "vehicle":
        raise ValueError(f"powertrain = {powertrain!r} is not allowed: must be a Powertrain "
                         "with road='vehicle' (the shocks act at the tyre)")
    what = f"shock '{name}'"
    size = _check_range("size", spec.size if size is None else size, spec.size_unit,
                        spec.size_range, f"{what} ({spec.size_meaning})")
    duration = _check_range("duration", spec.duration if duration is None else duration, "s",
                            spec.duration_range, what)
    speed = _check_range("speed", spec.speed if speed is None else speed, "m/s", (5.0, 45.0),
                         what)
    grade = _check_range("grade", spec.grade if grade is None else grade, "rad", (-0.1, 0.15),
                         what)
    _check_range("output_step", output_step, "s", (1e-5, MAX_OUTPUT_STEP), what)
    _check_range("settle_time", settle_time, "s", (1.0, 30.0), what)
    settings = settings or BaselineSettings()
    plant, model = shock_model(powertrain, settings, speed, grade)
    tyre = plant.params.tyre
    nominal = {"tyre.peak_friction_coefficient": tyre.peak_friction_coefficient,
               "tyre.driven_axle_load_share": tyre.driven_axle_load_share}
    steady = {"reference_speed": speed, "reference_acceleration": 0.0, "grade": grade}
    settle = simulate(model, _grid(0.0, settle_time, 0.01), inputs=steady, params=nominal,
                      rtol=rtol, atol=atol)
    x0 = _final_state(model, settle)
    t_on = SHOCK_TIME
    t_off = t_on + duration
    meta = {"shock": name, "size": size, "size_unit": spec.size_unit, "duration": duration,
            "shock_start": t_on, "shock_end": t_off, "speed": speed, "grade": grade,
            "signal": spec.signal, "launch": plant.launch}
    if spec.parameter is None:  # a driver demand step: one run
        t = _grid(0.0, t_off, output_step)
        inputs = {"reference_acceleration": TimeSeries([0.0, t_on], [0.0, size], "previous"),
                  "reference_speed": TimeSeries([0.0, t_on, t_off],
                                                [speed, speed, speed + size * duration]),
                  "grade": grade}
        res = simulate(model, t, inputs=inputs, x0=x0, params=nominal, rtol=rtol, atol=atol)
    else:  # a tyre parameter changed during the shock: three segments, state carried over
        shocked = dict(nominal)
        if name == "road_bump":
            # the share is bounded away from 0: a full lift-off keeps 1e-6 of the load
            shocked[spec.parameter] = max(size, 1e-6) * nominal[spec.parameter]
        else:
            shocked[spec.parameter] = size
        t_end = t_off + RECOVERY_TIME
        parts, x = [], x0
        for a, b, p in ((0.0, t_on, nominal), (t_on, t_off, shocked), (t_off, t_end, nominal)):
            part = simulate(model, _grid(a, b, output_step), inputs=steady, x0=x, params=p,
                            rtol=rtol, atol=atol)
            x = _final_state(model, part)
            parts.append(part)
        res = _join(parts)
    res.meta = meta
    return res


def shock_metrics(res: SimResult) -> dict[str, float]:
    """Figures of a shock run.

    ``max_primary_torque_ratio`` and ``max_secondary_torque_ratio`` (max ``|tau_p|``,
    ``|tau_s|``), ``time_above_capacity_s`` (:func:`controllers.kpi.time_above_capacity` on
    the run's grid, left-point rule), ``slip_energy_j`` (trapezoidal integral of
    ``variator_slip_loss``), ``max_slip`` (max ``|variator_slip|``), ``macro_slip_time_s``
    (time with ``slip_margin < 0``: beyond the traction peak, left-point rule),
    ``min_slip_margin`` and ``peak_secondary_force_n``.

    Parameters
    ----------
    res : SimResult
        A shock run (:func:`run_shock`).

    Raises
    ------
    ValueError
        If the grid is coarser than :data:`MAX_OUTPUT_STEP` (it would not resolve a shock)
        or a needed signal is missing or not finite.
    """
    needed = ("primary_torque_ratio", "secondary_torque_ratio", "variator_slip_loss",
              "variator_slip", "slip_margin", "secondary_force")
    missing = [n for n in needed if n not in res]
    if missing:
        raise ValueError(f"shock_metrics: the result lacks the signals {missing}")
    t = res.t
    if t.size < 2:
        raise ValueError(f"shock_metrics: the result has {t.size} samples: must be >= 2")
    step = float(np.max(np.diff(t)))
    if not step <= MAX_OUTPUT_STEP:
        raise ValueError(f"shock_metrics: output step = {step:g} s is out of range: must be "
                         f"<= {MAX_OUTPUT_STEP:g} s to resolve a shock")
    for n in needed:
        if not np.all(np.isfinite(res[n])):
            raise ValueError(f"shock_metrics: signal '{n}' has non-finite samples")
    dt = np.diff(t)
    loss = res["variator_slip_loss"]
    return {
        "max_primary_torque_ratio": float(np.max(np.abs(res["primary_torque_ratio"]))),
        "max_secondary_torque_ratio": float(np.max(np.abs(res["secondary_torque_ratio"]))),
        "time_above_capacity_s": time_above_capacity(res),
        "slip_energy_j": float(np.sum(0.5 * (loss[1:] + loss[:-1]) * dt)),
        "max_slip": float(np.max(np.abs(res["variator_slip"]))),
        "macro_slip_time_s": float(np.sum(dt * (res["slip_margin"][:-1] < 0.0))),
        "min_slip_margin": float(np.min(res["slip_margin"])),
        "peak_secondary_force_n": float(np.max(res["secondary_force"])),
    }


def _shock_input(res: SimResult) -> tuple[np.ndarray, str]:
    signal = getattr(res, "meta", {}).get("signal", "reference_acceleration")
    if signal == "reference_acceleration":
        return res[signal], "reference acceleration [m/s^2]"
    if signal == "normal_load":
        return res[signal] / 1e3, "driven-axle load [kN]"
    return res[signal], "tyre peak friction [-]"


def shock_figure(results: SimResult | Mapping[str, SimResult], title: str = "") -> Any:
    """Time traces of shock runs (one or several strategies overlaid).

    Panels: the shock input, both torque ratios (``|tau| = 1`` is the capacity), the belt
    slip, both clamping forces, the engine and belt (primary) torques, the engine speed.
    ``results``: a SimResult or ``{label: SimResult}`` on the same shock.  Returns a
    matplotlib Figure.

    Parameters
    ----------
    results : SimResult or mapping of str to SimResult
        One run or several, by strategy.
    title : str
        Figure title.
    """
    import matplotlib.pyplot as plt

    runs = {"": results} if isinstance(results, SimResult) else dict(results)
    if not runs:
        raise ValueError("shock_figure: results is empty: give at least one SimResult")
    fig, axes = plt.subplots(6, 1, sharex=True, figsize=(9, 13))
    for k, (label, res) in enumerate(runs.items()):
        color = f"C{k}"
        tag = f"{label} " if label else ""
        shock, ylabel = _shock_input(res)
        axes[0].plot(res.t, shock, color, lw=1.0, label=label or None)
        axes[0].set_ylabel(ylabel)
        axes[1].plot(res.t, res["primary_torque_ratio"], color, lw=1.0,
                     label=f"{tag}primary")
        axes[1].plot(res.t, res["secondary_torque_ratio"], color, lw=1.0, ls="--",
                     label=f"{tag}secondary")
        axes[2].plot(res.t, res["variator_slip"] * 100, color, lw=1.0)
        axes[3].plot(res.t, res["primary_force"] / 1e3, color, lw=1.0, label=f"{tag}primary")
        axes[3].plot(res.t, res["secondary_force"] / 1e3, color, lw=1.0, ls="--",
                     label=f"{tag}secondary")
        axes[4].plot(res.t, res["engine_torque"], color, lw=1.0, label=f"{tag}engine")
        axes[4].plot(res.t, res["primary_torque"], color, lw=1.0, ls="--", label=f"{tag}belt")
        axes[5].plot(res.t, res["engine_speed"] / RPM, color, lw=1.0)
    axes[1].axhline(1.0, color="k", lw=0.6)
    axes[1].set_ylabel("torque ratio T / T_cap [-]")
    axes[2].set_ylabel("belt slip [%]")
    axes[3].set_ylabel("clamping force [kN]")
    axes[4].set_ylabel("torque [N m]")
    axes[5].set_ylabel("engine speed [rpm]")
    axes[5].set_xlabel("time [s]")
    for ax in axes[1], axes[3], axes[4]:
        ax.legend(fontsize="small", ncol=2)
    if any(runs):
        axes[0].legend(fontsize="small")
    fig.suptitle(title or "torque shock")
    fig.tight_layout()
    return fig


def compare(powertrain: Powertrain, shocks: Sequence[str] = SHOCKS,
            settings: Mapping[str, BaselineSettings] | None = None,
            **kwargs: Any) -> dict[str, dict[str, dict[str, float]]]:
    """:func:`shock_metrics` of every shock under every strategy: ``{shock: {strategy:
    metrics}}`` (``settings``: ``{label: BaselineSettings}``, default :func:`strategies`;
    ``kwargs`` go to :func:`run_shock`).

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    shocks : sequence of str
        Shock names.
    settings : mapping of str to BaselineSettings, optional
        Strategies by name (default :func:`strategies`).
    kwargs
        Passed to :func:`run_shock`.
    """
    table = dict(settings or strategies())
    return {shock: {label: shock_metrics(run_shock(shock, powertrain, s, **kwargs))
                    for label, s in table.items()} for shock in shocks}


def format_table(table: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """The :func:`compare` table as Markdown.

    Parameters
    ----------
    table : mapping
        The :func:`compare` table.
    """
    lines = ["| shock | strategy | max tau_p | max tau_s | above capacity [ms] | "
             "macro-slip [ms] | slip energy [J] | max slip [%] | peak F_s [kN] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for shock, rows in table.items():
        for label, m in rows.items():
            lines.append(
                f"| {shock} | {label} | {m['max_primary_torque_ratio']:.3f} | "
                f"{m['max_secondary_torque_ratio']:.3f} | {1e3 * m['time_above_capacity_s']:.0f}"
                f" | {1e3 * m['macro_slip_time_s']:.0f} | {m['slip_energy_j']:.1f} | "
                f"{100 * m['max_slip']:.2f} | {m['peak_secondary_force_n'] / 1e3:.1f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m controllers.shocks [--launch ...] [--figures DIR] [--json FILE]``.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``).
    """
    import argparse
    import json
    from pathlib import Path

    from cvt_casadi.powertrain import LAUNCH_DEVICES
    from cvt_casadi.presets import passenger_car

    parser = argparse.ArgumentParser(prog="python -m controllers.shocks",
                                     description="torque shocks x clamping strategies")
    parser.add_argument("--launch", choices=LAUNCH_DEVICES, action="append")
    parser.add_argument("--shock", choices=SHOCKS, action="append")
    parser.add_argument("--figures", type=Path, help="directory for one PNG per shock")
    parser.add_argument("--json", type=Path, help="write the tables as JSON")
    args = parser.parse_args(argv)
    out: dict[str, Any] = {}
    for launch in args.launch or LAUNCH_DEVICES:
        pt = Powertrain(passenger_car(), launch)
        table: dict[str, dict[str, dict[str, float]]] = {}
        for shock in args.shock or SHOCKS:
            runs = {label: run_shock(shock, pt, s) for label, s in strategies().items()}
            table[shock] = {label: shock_metrics(r) for label, r in runs.items()}
            if args.figures:
                import matplotlib

                matplotlib.use("Agg")
                import matplotlib.pyplot as plt

                args.figures.mkdir(parents=True, exist_ok=True)
                fig = shock_figure(runs, f"{launch}: {shock}")
                fig.savefig(args.figures / f"shock_{launch}_{shock}.png", dpi=110)
                plt.close(fig)
        out[launch] = table
        print(f"\n### {launch}\n\n{format_table(table)}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
