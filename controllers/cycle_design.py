"""Differentiable drive cycles and an Ipopt design example (issue 14, item 3).

The baseline closed loop (:func:`controllers.closed_loop.baseline_closed_loop`) is built with
chosen plant parameters (``Powertrain(symbolic=...)``) and controller settings
(``BaselineSettings(symbolic=...)``) as symbolic Model parameters; the cycle KPIs are final
values of integral states (fuel mass, distance, slip energy, the integral of the squared
speed error), so :mod:`cvt_casadi.sensitivity` gives their exact gradients by CVODES forward
sensitivities through one run (events included).

:func:`optimise_design` lets Ipopt choose the final drive ratio and two ratio-strategy
settings that minimise the cycle fuel consumption subject to a 0-100 km/h time limit; the
0-100 time is the crossing of 100 km/h in a full-throttle launch with the same parameters,
differentiated by the implicit function theorem at the crossing.  :func:`check_by_simulation`
re-runs the optimum with plain :func:`~controllers.closed_loop.run_cycle` (numeric parameters,
the library's KPI model) and compares.

``python -m controllers.cycle_design`` runs the example and prints JSON.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi import cycles as cycle_data
from cvt_casadi import signals
from cvt_casadi.components.engine import fuel_consumption_l_per_100km
from cvt_casadi.model import Model, with_integrals
from cvt_casadi.powertrain import PARAMETER_SETS, Powertrain
from cvt_casadi.presets import PassengerCar, passenger_car
from cvt_casadi.sensitivity import SensitivityAnalysis, crossing_sensitivities, with_integrands
from cvt_casadi.units import KMH, RPM

from .closed_loop import SYMBOLIC_SETTINGS, BaselineSettings, reference_inputs, run_cycle
from .kpi import cycle_kpis

#: parameters of the KPI sensitivities: final drive ratio, vehicle mass, clamping safety
#: factor and a ratio-strategy setting
KPI_PARAMETERS = ("driveline.final_drive_ratio", "vehicle.mass", "clamping.safety_factor",
                  "strategy.power_margin")
#: integral states of the differentiable KPIs (nominals chosen for the integrator scaling)
KPI_STATES = ("fuel_mass", "distance", "slip_energy", "speed_error_square_integral")
#: design variables of :func:`optimise_design`: ``(low, high, reason)``
DESIGN_BOUNDS: dict[str, tuple[float, float, str]] = {
    "driveline.final_drive_ratio": (
        3.5, 7.0, "final drives of CVT passenger cars lie within about 3.5-7; the variator "
        "spread (0.43-2.3) times i0 must keep launch torque and cruise speed"),
    "strategy.min_engine_speed": (
        1000 * RPM, 1800 * RPM, "below 1000 rpm the engine lugs (idle is 800 rpm, NVH); "
        "above 1800 rpm the floor is of no use for fuel"),
    "strategy.power_margin": (
        1.0, 1.5, "below 1 the operating line point lacks the demanded power; above 1.5 "
        "the engine is held far above the operating line"),
}
#: 0-100 km/h limit of the example [s]: 0.3 s quicker than the car's 18.3 s (Ipopt buys the
#: acceleration with a shorter final drive, 17.6 s at the bound 7.0, and wins fuel back by
#: the strategy settings)
ZERO_TO_HUNDRED_LIMIT = 18.0
#: 0-100 km/h launch: the driver is asked for 100 km/h per second up to 180 km/h (floors it)
LAUNCH_DURATION = 30.0


def design_model(parameters: Sequence[str] = KPI_PARAMETERS, *,
                 car: PassengerCar | None = None, launch: str = "torque_converter"
                 ) -> tuple[Model, Powertrain]:
    """The baseline closed loop with ``parameters`` symbolic and the KPI integral states.

    Parameters
    ----------
    parameters : sequence of str
        ``"<set>.<field>"`` names: plant sets of :data:`cvt_casadi.powertrain.PARAMETER_SETS`
        become Powertrain parameters (which the controller's feedforward and estimates
        follow too), :data:`controllers.closed_loop.SYMBOLIC_SETTINGS` groups become
        controller parameters.
    car : PassengerCar, optional
        Vehicle parameters (default :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device.

    Returns
    -------
    (Model, Powertrain)
        The closed loop with states ``fuel_mass`` [kg], ``distance`` [m], ``slip_energy``
        [J] and ``speed_error_square_integral`` [m^2/s] (time integral of the squared
        reference-minus-vehicle speed), and its plant.
    """
    names = tuple(parameters)
    plant = tuple(n for n in names if n.partition(".")[0] in PARAMETER_SETS)
    powertrain = Powertrain(car or passenger_car(), launch, symbolic=plant)
    from .closed_loop import baseline_closed_loop

    # the controller knows the car it drives: its copies of the plant parameters are tied
    # to the plant's (the design changes the car and the controller's calibration together)
    loop = baseline_closed_loop(powertrain, BaselineSettings(symbolic=names))
    # one nominal per integral: fuel ~0.1-1 kg, distance and slip energy ~1e3-1e4
    loop = with_integrals(loop, {"fuel_mass": "fuel_rate"}, nominal=0.1)
    loop = with_integrals(loop, {"distance": "vehicle_speed"}, nominal=1e3)
    loop = with_integrals(loop, {"slip_energy": "variator_slip_loss"}, nominal=1e3)
    error = loop.symbol("reference_speed") - loop.symbol("vehicle_speed")
    entry = signals.spec("speed_error_square_integral")  # unit from the vocabulary
    model = with_integrands(loop, {entry.name: (error**2, entry.unit)}, nominal=entry.nominal)
    return model, powertrain


def cycle_grid(cycle: cycle_data.DriveCycle, step: float = 1.0) -> np.ndarray:
    """Output grid of a cycle run [s]: ``step`` apart from its start (as ``run_cycle``).

    Parameters
    ----------
    cycle : DriveCycle
        The drive cycle.
    step : float
        Spacing of the grid [s].
    """
    n = round(cycle.duration / step)
    return np.linspace(cycle.time[0], cycle.time[0] + n * step, n + 1)


def cycle_kpi_sensitivities(analysis: SensitivityAnalysis, cycle: cycle_data.DriveCycle,
                            values: Mapping[str, float] | None = None, *,
                            car: PassengerCar | None = None) -> dict[str, Any]:
    """Cycle KPIs and their gradients w.r.t. the analysis' parameters.

    Parameters
    ----------
    analysis : SensitivityAnalysis
        On a :func:`design_model`.
    cycle : DriveCycle
        The drive cycle (output grid 1 s).
    values : mapping, optional
        Parameter values by name (defaults: the model's).
    car : PassengerCar, optional
        For the fuel density (default :func:`~cvt_casadi.presets.passenger_car`).

    Returns
    -------
    dict
        ``kpis``: ``fuel_kg``, ``fuel_l_per_100km``, ``slip_energy_kj``,
        ``speed_error_rms_kmh`` (the continuous RMS ``sqrt(int e^2 dt / T)``);
        ``gradients``: per KPI ``{parameter: d KPI / d parameter}``; ``seconds``.
    """
    engine = (car or passenger_car()).engine
    start = time.perf_counter()
    s = analysis.run(cycle_grid(cycle), reference_inputs(cycle), outputs=KPI_STATES,
                     params=values)
    fuel, distance, slip, square = s.values
    j_fuel, j_dist, j_slip, j_square = s.jacobian
    duration = s.time - float(cycle.time[0])
    l100 = float(fuel_consumption_l_per_100km(fuel, distance, engine))
    rms = math.sqrt(square / duration)
    grads = {
        "fuel_kg": j_fuel,
        "fuel_l_per_100km": l100 * (j_fuel / fuel - j_dist / distance),
        "slip_energy_kj": j_slip / 1e3,
        "speed_error_rms_kmh": j_square / (2.0 * rms * duration) / KMH,
    }
    return {"kpis": {"fuel_kg": float(fuel), "fuel_l_per_100km": l100,
                     "slip_energy_kj": float(slip) / 1e3, "speed_error_rms_kmh": rms / KMH,
                     "distance_km": float(distance) / 1e3},
            "gradients": {k: dict(zip(analysis.parameters, map(float, g), strict=True))
                          for k, g in grads.items()},
            "seconds": time.perf_counter() - start}


def launch_cycle() -> cycle_data.DriveCycle:
    """The full-throttle launch: a reference of 100 km/h per second up to 180 km/h."""
    t = np.arange(0.0, LAUNCH_DURATION + 0.01, 1.0)
    return cycle_data.from_arrays(t, np.minimum(t * 100.0, 180.0), unit="km/h",
                                  name="full_throttle_launch")


def zero_to_hundred(analysis: SensitivityAnalysis, values: Mapping[str, float] | None = None
                    ) -> dict[str, Any]:
    """0-100 km/h time [s] of the full-throttle launch and its parameter gradient.

    The crossing of ``vehicle_speed = 100 km/h`` (:func:`launch_cycle`), located by Newton's
    method on plain runs and differentiated at the crossing
    (:func:`cvt_casadi.sensitivity.crossing_sensitivities`).

    Parameters
    ----------
    analysis : SensitivityAnalysis
        The sensitivity analysis of the launch model (:func:`launch_cycle`).
    values : mapping of str to float, optional
        Design parameter values [SI] by name (default: the model's).
    """
    cycle = launch_cycle()
    out = crossing_sensitivities(analysis, np.arange(0.0, LAUNCH_DURATION + 1e-9, 0.5),
                                 reference_inputs(cycle), signal="vehicle_speed",
                                 level=100.0 * KMH, params=values)
    out.pop("sensitivities")
    return out


class _Evaluator:
    """Fuel and 0-100 time with gradients at scaled design points (cached per point)."""

    def __init__(self, cycle: cycle_data.DriveCycle, parameters: tuple[str, ...],
                 nominal: np.ndarray, rtol: float, atol: float, car: PassengerCar,
                 launch: str):
        model, _ = design_model(parameters, car=car, launch=launch)
        self.analysis = SensitivityAnalysis(model, parameters, rtol=rtol, atol=atol)
        self.cycle, self.parameters, self.nominal, self.car = cycle, parameters, nominal, car
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.history: list[dict[str, Any]] = []

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).ravel()
        key = x.tobytes()
        if key not in self._cache:
            values = dict(zip(self.parameters, map(float, x * self.nominal), strict=True))
            kpi = cycle_kpi_sensitivities(self.analysis, self.cycle, values, car=self.car)
            launch = zero_to_hundred(self.analysis, values)
            f = np.array([kpi["kpis"]["fuel_l_per_100km"], launch["time"]])
            jac = np.array([[kpi["gradients"]["fuel_l_per_100km"][n] for n in self.parameters],
                            [launch["gradient"][n] for n in self.parameters]]) * self.nominal
            self._cache[key] = (f, jac)
            self.history.append({"values": values, "fuel_l_per_100km": float(f[0]),
                                 "zero_to_hundred_s": float(f[1])})
        return self._cache[key]


class _Jacobian(cs.Callback):
    def __init__(self, evaluator: _Evaluator, n: int):
        cs.Callback.__init__(self)
        self.evaluator, self.n = evaluator, n
        self.construct("design_kpis_jacobian", {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(self.n, 1) if i == 0 else cs.Sparsity.dense(2, 1)

    def get_sparsity_out(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(2, self.n)

    def eval(self, arg: list) -> list:
        return [cs.DM(self.evaluator(np.array(arg[0]))[1])]


class _Kpis(cs.Callback):
    """``x (scaled design) -> [fuel L/100 km, 0-100 time s]`` with exact Jacobian."""

    def __init__(self, evaluator: _Evaluator, n: int):
        cs.Callback.__init__(self)
        self.evaluator, self.n = evaluator, n
        self._jacobians: list[_Jacobian] = []  # CasADi keeps only a reference: hold them
        self.construct("design_kpis", {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(2, 1)

    def eval(self, arg: list) -> list:
        return [cs.DM(self.evaluator(np.array(arg[0]))[0])]

    def has_jacobian(self, *args: Any) -> bool:
        return True

    def get_jacobian(self, name: str, inames: list, onames: list, opts: dict) -> cs.Function:
        self._jacobians.append(_Jacobian(self.evaluator, self.n))
        return self._jacobians[-1]


def optimise_design(cycle: cycle_data.DriveCycle | str = "wltc_class3b", *,
                    zero_to_hundred_limit: float | None = None,
                    bounds: Mapping[str, tuple[float, float, str]] | None = None,
                    car: PassengerCar | None = None, launch: str = "torque_converter",
                    rtol: float = 1e-6, atol: float = 1e-6, max_iter: int = 15,
                    tol: float = 1e-4) -> dict[str, Any]:
    """Ipopt: final drive ratio and two strategy settings for least fuel, 0-100 time limited.

    Parameters
    ----------
    cycle : DriveCycle or str
        The fuel cycle (a packaged name or a cycle).
    zero_to_hundred_limit : float, optional
        Largest 0-100 km/h time [s]; default: the initial design's time (the optimum must
        accelerate at least as well as the car does now).
    bounds : mapping, optional
        ``{parameter: (low, high, reason)}``, default :data:`DESIGN_BOUNDS`; the start is
        the car's value, clipped into the bounds.
    car : PassengerCar, optional
        Vehicle (default :func:`~cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device.
    max_iter : int
        Ipopt iterations at most.
    tol : float
        Ipopt's convergence tolerance [-] (on the scaled problem).
    rtol : float
        Relative integrator tolerance [-] [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.

    Returns
    -------
    dict
        ``initial`` and ``optimum`` (values, fuel [L/100 km], 0-100 time [s]), ``limit_s``,
        ``bounds``, ``ipopt`` (status, iterations, evaluations), ``seconds``.
    """
    if isinstance(cycle, str):
        cycle = cycle_data.load(cycle)
    bounds = dict(bounds or DESIGN_BOUNDS)
    car = car or passenger_car()
    names = tuple(bounds)
    lo = np.array([bounds[n][0] for n in names])
    hi = np.array([bounds[n][1] for n in names])
    bad = [n for n, a, b in zip(names, lo, hi, strict=True) if not (math.isfinite(a)
                                                                      and math.isfinite(b)
                                                                      and a < b)]
    if bad:
        raise ValueError(f"bounds of {bad} must be finite with low < high; got "
                         f"{ {n: bounds[n][:2] for n in bad} }")
    model, _ = design_model(names, car=car, launch=launch)
    start = np.clip(np.array([model.signal(n).value for n in names]), lo, hi)
    nominal = np.abs(start)
    evaluator = _Evaluator(cycle, names, nominal, rtol, atol, car, launch)
    t0 = time.perf_counter()
    f0, _ = evaluator(start / nominal)
    limit = float(f0[1]) if zero_to_hundred_limit is None else float(zero_to_hundred_limit)
    if not (math.isfinite(limit) and limit > 0):
        raise ValueError(f"zero_to_hundred_limit = {zero_to_hundred_limit!r} s is out of "
                         "range: must be finite and > 0")
    kpis = _Kpis(evaluator, len(names))
    x = cs.MX.sym("x", len(names))
    y = kpis(x)
    solver = cs.nlpsol("cycle_design", "ipopt", {"x": x, "f": y[0], "g": y[1]},
                       {"ipopt.hessian_approximation": "limited-memory",
                        "ipopt.max_iter": int(max_iter), "ipopt.tol": tol,
                        "ipopt.acceptable_tol": 10 * tol, "ipopt.print_level": 0,
                        "ipopt.sb": "yes",
                        "print_time": False})
    sol = solver(x0=start / nominal, lbx=lo / nominal, ubx=hi / nominal, lbg=-np.inf,
                 ubg=limit)
    stats = solver.stats()
    x_opt = np.array(sol["x"]).ravel()
    f_opt, _ = evaluator(x_opt)
    return {
        "cycle": cycle.name, "cycle_duration_s": float(cycle.duration),
        "limit_s": limit,
        "bounds": {n: {"low": bounds[n][0], "high": bounds[n][1], "reason": bounds[n][2]}
                   for n in names},
        "initial": {"values": dict(zip(names, map(float, start), strict=True)),
                    "fuel_l_per_100km": float(f0[0]), "zero_to_hundred_s": float(f0[1])},
        "optimum": {"values": dict(zip(names, map(float, x_opt * nominal), strict=True)),
                    "fuel_l_per_100km": float(f_opt[0]), "zero_to_hundred_s": float(f_opt[1])},
        "ipopt": {"status": stats["return_status"], "success": bool(stats["success"]),
                  "iterations": int(stats["iter_count"]),
                  "evaluations": len(evaluator.history)},
        "seconds": time.perf_counter() - t0,
    }


def numeric_design(values: Mapping[str, float], car: PassengerCar | None = None
                   ) -> tuple[PassengerCar, BaselineSettings]:
    """The car and the baseline settings with ``values`` as plain numbers (no symbols).

    Parameters
    ----------
    values : mapping of str to float
        Design parameter values [SI] by name (``"<set>.<field>"``).
    car : PassengerCar, optional
        The car (default :func:`cvt_casadi.presets.passenger_car`).
    """
    car = car or passenger_car()
    settings = BaselineSettings()
    for name, value in values.items():
        group, _, field = name.partition(".")
        if group in PARAMETER_SETS:
            car = dataclasses.replace(car, **{group: getattr(car, group).replace(
                **{field: float(value)})})
        elif group in SYMBOLIC_SETTINGS:
            settings = dataclasses.replace(settings, **{group: dataclasses.replace(
                getattr(settings, group), **{field: float(value)})})
        else:
            raise ValueError(f"design parameter {name!r} is not allowed: write "
                             f"'<set>.<field>' with a set in "
                             f"{list(PARAMETER_SETS) + list(SYMBOLIC_SETTINGS)}")
    return car, settings


def check_by_simulation(values: Mapping[str, float],
                        cycle: cycle_data.DriveCycle | str = "wltc_class3b", *,
                        car: PassengerCar | None = None, launch: str = "torque_converter",
                        rtol: float = 1e-6, atol: float = 1e-6) -> dict[str, float]:
    """Fuel and 0-100 time of a design by plain :func:`run_cycle` runs (numeric parameters,
    the library's KPI model and :func:`controllers.kpi.cycle_kpis`).

    The 0-100 time is interpolated on a 0.01 s output grid of the launch run.

    Parameters
    ----------
    values : mapping of str to float
        Design parameter values [SI] by name (``"<set>.<field>"``).
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one.
    car : PassengerCar, optional
        The car (default :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.
    """
    import warnings

    from .feasibility import CycleFeasibilityWarning

    car, settings = numeric_design(values, car)
    powertrain = Powertrain(car, launch)
    res = run_cycle(powertrain, cycle, settings=settings, rtol=rtol, atol=atol)
    kpis = cycle_kpis(res, car.engine)
    with warnings.catch_warnings():  # the launch asks for more than the car can: on purpose
        warnings.simplefilter("ignore", CycleFeasibilityWarning)
        run = run_cycle(powertrain, launch_cycle(), settings=settings, output_step=0.01,
                        rtol=rtol, atol=atol)
    speed = run["vehicle_speed"]
    j = int(np.argmax(speed >= 100.0 * KMH))
    t100 = float(run.t[j - 1] + (100.0 * KMH - speed[j - 1]) * (run.t[j] - run.t[j - 1])
                 / (speed[j] - speed[j - 1]))
    return {"fuel_l_per_100km": float(kpis["fuel_l_per_100km"]), "zero_to_hundred_s": t100,
            "speed_error_rms_kmh": float(kpis["speed_error_rms_kmh"])}


def main(cycle: str = "wltc_class3b", duration: float | None = None) -> dict[str, Any]:
    """Run the design example and its check; return the JSON-ready report.

    Parameters
    ----------
    cycle : str
        Name of a stored drive cycle.
    duration : float, optional
        Length of the cycle run [s] (default: the whole cycle).
    """
    trace = cycle_data.load(cycle)
    if duration is not None and duration < trace.duration:
        trace = trace.slice(float(trace.time[0]), float(trace.time[0]) + duration)
    design = optimise_design(trace, zero_to_hundred_limit=ZERO_TO_HUNDRED_LIMIT)
    check = check_by_simulation(design["optimum"]["values"], trace)
    opt = design["optimum"]
    design["check_by_simulation"] = {
        **check,
        "fuel_relative_difference": check["fuel_l_per_100km"] / opt["fuel_l_per_100km"] - 1,
        "zero_to_hundred_difference_s": check["zero_to_hundred_s"] - opt["zero_to_hundred_s"],
    }
    return design


if __name__ == "__main__":
    import sys

    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else None
    print(json.dumps(main(duration=seconds), indent=2))
