"""Ready-made runs of the library's models (used by the CLI, notebooks and benchmarks)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .components.load import viscous_load_model
from .components.variator import variator_model
from .model import Model, compose
from .parameters import VariatorParams
from .results import SimResult
from .simulate import TimeSeries, simulate

SCENARIO_PARAMETERS = ("power", "brake_coefficient")
"""Scenario parameters that ``symbolic=`` accepts besides the ``VariatorParams`` fields:
``power`` [W] of the constant-power source, ``brake_coefficient`` [N m s/rad] of the
viscous brake (both allowed in [0, inf) as model parameters)."""


def _split_symbolic(symbolic: tuple[str, ...] | list[str],
                    scenario: tuple[str, ...]) -> tuple[set[str], tuple[str, ...]]:
    """Split ``symbolic`` into the scenario's own names and ``VariatorParams`` fields.

    Raises ``ValueError`` naming the first unknown name (neither a scenario parameter of
    this scenario nor a numeric field of :class:`VariatorParams`) and listing the valid ones.
    """
    if isinstance(symbolic, str):
        raise ValueError(f"symbolic = {symbolic!r} is out of range: must be a tuple of names, "
                         f"e.g. ({symbolic!r},)")
    fields = sorted(k for k, v in VariatorParams.field_info().items() if "low" in v)
    own, variator = set(), []
    for name in symbolic:
        if name in scenario:
            own.add(name)
        elif name in fields:
            variator.append(name)
        else:
            raise ValueError(f"symbolic name {name!r} is out of range: must be one of the "
                             f"scenario parameters {list(scenario)} or a VariatorParams field "
                             f"{fields}")
    return own, tuple(variator)


def on_brake(variator: Model, brake_coefficient: float, hold_ratio: bool, *,
             symbolic: bool = False) -> Model:
    """A built variator Model driving a viscous brake ``T = c w_s``.

    With ``hold_ratio`` the primary force input is replaced by the equilibrium force
    ``kappa(i, tau) F_s`` (output ``equilibrium_primary_force``), so the ratio stays put.
    With ``symbolic`` the brake coefficient is the model parameter ``brake_coefficient``.

    Parameters
    ----------
    variator : Model
        A built variator model (:func:`cvt_casadi.components.variator.variator_model`).
    brake_coefficient : float
        Viscous brake coefficient ``c`` of ``T = c w_s`` [N m s/rad].
    hold_ratio : bool
        Replace the primary force input by the equilibrium force (the ratio stays put).
    symbolic : bool
        Make ``brake_coefficient`` a model parameter.
    """
    connections = {"load_torque": "load_torque_out", "load_speed": "secondary_speed"}
    if hold_ratio:
        connections["primary_force"] = "equilibrium_primary_force"
    return compose(f"{variator.name}_on_brake",
                   [variator, viscous_load_model(brake_coefficient, symbolic=symbolic)],
                   connections)


def variator_on_brake(params: VariatorParams, *, brake_coefficient: float,
                      hold_ratio: bool, initial_ratio: float = 1.0,
                      initial_speed: float = 250.0,
                      symbolic: tuple[str, ...] = ()) -> Model:
    """Build the variator from ``params`` and put it on a viscous brake (see :func:`on_brake`).

    ``symbolic`` names model parameters: ``"brake_coefficient"`` and/or fields of
    ``VariatorParams`` (forwarded to :func:`variator_model`).

    Parameters
    ----------
    params : VariatorParams
        Variator parameters.
    brake_coefficient : float
        Viscous brake coefficient ``c`` of ``T = c w_s`` [N m s/rad].
    hold_ratio : bool
        Replace the primary force input by the equilibrium force (the ratio stays put).
    initial_ratio : float
        Start value of the ratio [-].
    initial_speed : float
        Start value of the primary speed [rad/s].
    symbolic : tuple of str
        Model parameters: ``"brake_coefficient"`` and/or fields of ``VariatorParams``.
    """
    own, fields = _split_symbolic(symbolic, ("brake_coefficient",))
    model = variator_model(params, initial_ratio=initial_ratio, initial_speed=initial_speed,
                           symbolic=fields)
    return on_brake(model, brake_coefficient, hold_ratio,
                    symbolic="brake_coefficient" in own)


def variator_on_power_source(params: VariatorParams, *, power: float = 10e3,
                             brake_coefficient: float = 0.2, initial_ratio: float = 1.0,
                             name: str = "variator_on_power_source",
                             symbolic: tuple[str, ...] = ()) -> Model:
    """The variator between a constant-power source and a viscous brake.

    The source delivers ``T_in = P / |w_p|`` (an engine held on a power level by its own
    governor), the brake ``T_out = c w_s``; the secondary then runs at ``sqrt(i P_out / c)``
    whatever the ratio, so ratio steps move the primary speed as in a car at constant power.
    Inputs left: ``primary_force``, ``secondary_force``.

    Parameters
    ----------
    params : VariatorParams
        Numeric variator parameters.
    power : float
        Source power ``P`` [W], > 0 (the value of the parameter ``power`` if symbolic).
    brake_coefficient : float
        Brake coefficient ``c`` [N m s/rad], > 0.
    initial_ratio : float
        Start ratio [-]; the shafts start at the no-slip speeds of the numeric ``P`` and ``c``.
    name : str
        Model name.
    symbolic : tuple of str
        Names that become model parameters (varied without rebuilding): ``"power"``,
        ``"brake_coefficient"`` (see :data:`SCENARIO_PARAMETERS`) and fields of
        ``VariatorParams`` such as ``"friction_coefficient"`` (forwarded to
        :func:`variator_model`).
    """
    from . import signals
    from ._math import smooth_abs

    own, fields = _split_symbolic(symbolic, SCENARIO_PARAMETERS)
    for label, value, unit in (("power", power, "W"),
                               ("brake_coefficient", brake_coefficient, "N m s/rad")):
        if not value > 0:
            raise ValueError(f"{label} = {value!r} {unit} is out of range: must be > 0")
    src = signals.model_builder("power_source")
    p_source = (src.parameter("power", power, "W", bounds=(0.0, np.inf),
                              description="constant source power P")
                if "power" in own else power)
    speed = src.input("source_speed", "rad/s", nominal=300.0)
    src.output("source_torque", p_source / smooth_abs(speed, 10.0), "N m", nominal=100.0,
               description="P / |w_p| (|w_p| smoothed over 10 rad/s)")
    w_s = (power / brake_coefficient) ** 0.5
    variator = variator_model(params, initial_ratio=initial_ratio,
                              initial_speed=initial_ratio * w_s, symbolic=fields)
    brake = viscous_load_model(brake_coefficient, symbolic="brake_coefficient" in own)
    return compose(name, [variator, brake, src.build()],
                   {"load_torque": "load_torque_out", "load_speed": "secondary_speed",
                    "input_torque": "source_torque", "source_speed": "primary_speed"})


def clamping_force_step(params: VariatorParams, *, input_torque: float = 60.0,
                        force_before: float = 1.5e4, force_after: float = 7.0e3,
                        step_time: float = 1.0, duration: float = 3.0,
                        ratio: float = 1.0, rtol: float = 1e-8,
                        symbolic: tuple[str, ...] = ()) -> SimResult:
    """Secondary clamping-force step at constant input torque, ratio held.

    The brake is sized so the secondary runs at about 250 rad/s / ratio; the run starts from
    the no-slip speeds and settles before the step.  ``symbolic`` is forwarded to
    :func:`variator_on_brake` (the parameters keep their numeric values in this run).

    Parameters
    ----------
    params : VariatorParams
        Variator parameters.
    input_torque : float
        Constant input torque [N m].
    force_before, force_after : float
        Secondary clamping force before and after the step [N].
    step_time : float
        Time of the step [s].
    duration : float
        End time of the run [s].
    ratio : float
        Held ratio [-].
    rtol : float
        Relative integrator tolerance [-].
    symbolic : tuple of str
        Forwarded to :func:`variator_on_brake`.
    """
    speed = 250.0
    model = variator_on_brake(params, brake_coefficient=input_torque * ratio**2 / speed,
                              hold_ratio=True, initial_ratio=ratio, initial_speed=speed,
                              symbolic=symbolic)
    t = np.linspace(0.0, duration, round(duration * 200) + 1)
    force = TimeSeries([0.0, step_time], [force_before, force_after], "previous")
    return simulate(model, t, inputs={"input_torque": input_torque, "secondary_force": force},
                    rtol=rtol, atol=rtol)


def typical_operating_conditions() -> tuple[Any, TimeSeries]:
    """Seed 004's "typical cycle conditions" (section 4, Fig. 3b) as a trace and a grade.

    Start-up and acceleration to 80 km/h (the ratio from its maximum to its minimum), constant
    speed, throttle off to 40 km/h (the primary drains, the ratio rises), acceleration again to
    70 km/h, a rise of the driving resistance (a 6 % grade from 85 to 105 s: the secondary
    pressure must rise to transfer the torque) and the stop.  The seed gives no numbers for the
    trace: speeds and times are chosen here to pass through each condition (neutral is not
    modelled).  Returns ``(DriveCycle, grade [rad] as a TimeSeries)``.
    """
    import math

    from .cycles import DriveCycle

    kmh = 1.0 / 3.6
    time = [0.0, 3.0, 23.0, 40.0, 52.0, 62.0, 75.0, 110.0, 125.0, 130.0]
    speed = [0.0, 0.0, 80.0, 80.0, 40.0, 40.0, 70.0, 70.0, 0.0, 0.0]
    cycle = DriveCycle("seed004_typical", time, [v * kmh for v in speed],
                       "seed 004 section 4 (trace chosen here)")
    slope = math.atan(0.06)
    grade = TimeSeries([0.0, 85.0, 90.0, 100.0, 105.0, 130.0],
                       [0.0, 0.0, slope, slope, 0.0, 0.0])
    return cycle, grade
