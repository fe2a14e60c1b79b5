"""Hydraulic actuation of the variator (seed 004 section 3.5.1, Fig. 2a; DESIGN.md section 4).

States: primary and secondary cylinder pressures ``p_p``, ``p_s`` [Pa].  Inputs: pressure
commands of the ratio control valve (primary) and the clamping-force control valve
(secondary), pulley speeds (centrifugal oil pressure) and the engine speed (pump).

* Valves: first-order lag ``tau dp/dt = sat(p_cmd) - p`` (seed 004 keeps both valves of the
  AMESim unit; their dynamics are lumped into one time constant each).  ``sat`` is a smooth
  saturation to ``[0, p_max]`` that stays strictly inside the interval, so a pressure that
  starts inside stays inside.
* Clamping force ``F = p A + c w^2 + F_spring`` (DESIGN.md section 4): piston force,
  centrifugal pressure of the rotating oil (``c`` from
  :func:`~cvt_casadi.parameters.hydraulics.centrifugal_coefficient`), return spring (secondary
  only; its stroke dependence is neglected).
* Line pressure: the regulator keeps ``p_line = max(p_p, p_s) + margin``, bounded by the
  relief valve at ``p_max`` (both smoothed).
* Pump: fixed displacement ``V`` on the engine shaft.  Torque
  ``T = V p_line / eta_m + T_drag sign(w_e)``, power ``P = T w_e``, delivered hydraulic power
  ``P_h = eta_v V w_e p_line <= P`` (for ``w_e >= 0``; the engine does not run backwards).
  The flow beyond the cylinders' demand is spilled by the regulator: the pump power is set by
  the line pressure, which is what clamping-force optimisation saves.

Smoothing widths (in :class:`~cvt_casadi.parameters.hydraulics.HydraulicsParams`):
``pressure_width`` for the saturation and the maximum, ``pump_speed_width`` for the sign of
the engine speed in the drag torque.
"""

from __future__ import annotations

from typing import Any

from .. import signals
from .._math import backend, smooth_clamp, smooth_max
from ..assembly import Assembly
from ..model import Model, numeric_parameters
from ..parameters.hydraulics import HydraulicsParams


def pressure_command_limits(params: HydraulicsParams) -> tuple[Any, Any]:
    """Range ``(low, high)`` [Pa] of each valve's pressure command: ``(0, max_pressure)``.

    Both valves (ratio control, primary; clamping-force control, secondary) saturate their
    command to the same interval (:func:`saturated_command`), so this is the admissible
    range of ``primary_pressure_command`` and ``secondary_pressure_command`` for
    controllers and optimisers (lbu/ubu).  ``HydraulicsParams`` models each valve as a
    first-order lag (``*_valve_time_constant``) without a slew-rate limit, so there is no
    pressure-rate limit to report: the pressure rate follows from :func:`pressure_rate`.

    Parameters
    ----------
    params : HydraulicsParams
        Hydraulics parameters (a parameter view with a symbolic ``max_pressure`` gives a
        symbolic upper limit).

    Returns
    -------
    low, high : float or casadi expression
        ``0.0`` and ``max_pressure`` [Pa].
    """
    return 0.0, params.max_pressure


def saturated_command(command: Any, p: HydraulicsParams) -> Any:
    """Pressure command smoothly saturated to :func:`pressure_command_limits` [Pa].

    Parameters
    ----------
    command : float, array or casadi expression
        Pressure command [Pa]; any value.
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    low, high = pressure_command_limits(p)
    return smooth_clamp(command, low, high, p.pressure_width)


def pressure_rate(pressure: Any, command: Any, time_constant: Any, p: HydraulicsParams) -> Any:
    """Rate of a cylinder pressure behind its control valve, ``dp/dt`` [Pa/s].

    ``(sat(command) - pressure) / time_constant`` (first-order valve, see module docstring).

    Parameters
    ----------
    pressure : float or casadi expression
        Cylinder pressure [Pa].
    command : float or casadi expression
        Pressure command [Pa]; any value, saturated to ``[0, max_pressure]``.
    time_constant : float or casadi expression
        Valve time constant [s].
    p : HydraulicsParams
        Parameters (``max_pressure``, ``pressure_width``).
    """
    return (saturated_command(command, p) - pressure) / time_constant


def clamping_force(pressure: Any, area: Any, centrifugal_coefficient: Any, speed: Any,
                   spring_force: Any = 0.0) -> Any:
    """Axial clamping force of a pulley cylinder ``F = p A + c w^2 + F_spring`` [N].

    Parameters
    ----------
    pressure : float or casadi expression
        Cylinder pressure [Pa] (relative to the supply at the shaft axis).
    area : float or casadi expression
        Piston area [m^2].
    centrifugal_coefficient : float or casadi expression
        ``c`` [N s^2/rad^2] of the rotating oil.
    speed : float or casadi expression
        Pulley speed [rad/s].
    spring_force : float or casadi expression
        Return-spring force [N].
    """
    return pressure * area + centrifugal_coefficient * speed * speed + spring_force


def pressure_for_force(force: Any, area: Any, centrifugal_coefficient: Any, speed: Any,
                       spring_force: Any = 0.0) -> Any:
    """Cylinder pressure that gives the clamping force ``force``: inverse of
    :func:`clamping_force`, ``p = (F - c w^2 - F_spring) / A`` [Pa] (not saturated).

    Parameters
    ----------
    force : float, array or casadi expression
        Clamping force wanted [N].
    area : float, array or casadi expression
        Piston area [m^2].
    centrifugal_coefficient : float, array or casadi expression
        ``c`` [N s^2/rad^2] of the rotating oil.
    speed : float, array or casadi expression
        Pulley speed [rad/s].
    spring_force : float, array or casadi expression
        Return-spring force [N].
    """
    return (force - centrifugal_coefficient * speed * speed - spring_force) / area


def line_pressure(primary_pressure: Any, secondary_pressure: Any, p: HydraulicsParams) -> Any:
    """Line pressure ``min(max(p_p, p_s) + margin, p_max)``, smoothed [Pa].

    The smooth maximum ``0.5 (p_p + p_s + sqrt((p_p - p_s)^2 + w^2))`` is never below the
    larger pressure; the result is smoothly clamped to ``[0, max_pressure]``.

    Parameters
    ----------
    primary_pressure, secondary_pressure : float, array or casadi expression
        Primary and secondary cylinder pressure [Pa].
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    larger = smooth_max(primary_pressure, secondary_pressure, p.pressure_width)
    return smooth_clamp(larger + p.line_pressure_margin, 0.0, p.max_pressure, p.pressure_width)


def pump_flow(engine_speed: Any, p: HydraulicsParams) -> Any:
    """Delivered pump flow ``Q = eta_v V w_e`` [m^3/s].

    Parameters
    ----------
    engine_speed : float, array or casadi expression
        Engine (pump shaft) speed [rad/s].
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    return p.pump_volumetric_efficiency * p.pump_displacement * engine_speed


def pump_torque(line_pressure: Any, engine_speed: Any, p: HydraulicsParams) -> Any:
    """Pump torque drawn from the engine ``T = V p_line / eta_m + T_drag tanh(w_e / w_0)``
    [N m] (``w_0 = pump_speed_width``).

    Parameters
    ----------
    line_pressure : float, array or casadi expression
        Line pressure [Pa].
    engine_speed : float, array or casadi expression
        Engine (pump shaft) speed [rad/s].
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    m = backend(line_pressure, engine_speed)
    return (p.pump_displacement * line_pressure / p.pump_mechanical_efficiency
            + p.pump_drag_torque * m.tanh(engine_speed / p.pump_speed_width))


def pump_power(line_pressure: Any, engine_speed: Any, p: HydraulicsParams) -> Any:
    """Mechanical pump power taken from the engine ``T w_e`` [W].

    Parameters
    ----------
    line_pressure : float, array or casadi expression
        Line pressure [Pa].
    engine_speed : float, array or casadi expression
        Engine (pump shaft) speed [rad/s].
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    return pump_torque(line_pressure, engine_speed, p) * engine_speed


def pump_hydraulic_power(line_pressure: Any, engine_speed: Any, p: HydraulicsParams) -> Any:
    """Hydraulic power delivered at line pressure ``p_line Q`` [W]; ``<= pump_power`` for
    ``w_e >= 0`` (efficiency ``eta_v eta_m`` without drag).

    Parameters
    ----------
    line_pressure : float, array or casadi expression
        Line pressure [Pa].
    engine_speed : float, array or casadi expression
        Engine (pump shaft) speed [rad/s].
    p : HydraulicsParams
        Hydraulic actuation parameters.
    """
    return line_pressure * pump_flow(engine_speed, p)


def add_hydraulics(asm: Assembly, p: Any, *, primary: str = "primary_speed",
                   secondary: str = "secondary_speed", pump: str = "engine_speed",
                   initial_pressures: tuple[float, float] = (0.0, 0.0),
                   default_command: float = 0.0) -> None:
    """Submodel: valves, cylinders and pump (seed 004 section 3.5.1).

    Declares the pressure states and the command inputs ``primary_pressure_command``,
    ``secondary_pressure_command`` [Pa] (any value, saturated by the valve), publishes the
    clamping forces ``primary_force``/``secondary_force`` [N] (centrifugal terms at the
    speeds of shafts ``primary``/``secondary``), the line pressure and the pump torque and
    power, and puts the pump torque on shaft ``pump``.

    Parameters
    ----------
    asm : Assembly
        The assembly the hydraulics are added to.
    p : HydraulicsParams or parameter view
        Hydraulic parameters, numeric or a parameter view with symbolic fields.
    primary, secondary : str
        Names of the pulley shafts (speed signals) for the centrifugal pressure.
    pump : str
        Name of the shaft that drives the pump.
    initial_pressures : tuple of float
        Start values of the primary and secondary cylinder pressure [Pa, Pa].
    default_command : float
        Default value of both pressure-command inputs [Pa].
    """
    numeric = numeric_parameters(p)
    for label, value in zip(("primary", "secondary"), initial_pressures, strict=True):
        if not 0.0 <= value <= numeric.max_pressure:
            raise ValueError(f"initial {label} pressure = {value!r} Pa is out of range: must "
                             f"be within [0, max_pressure = {numeric.max_pressure:g}]")
    p_p = asm.state("primary_pressure", start=initial_pressures[0])
    p_s = asm.state("secondary_pressure", start=initial_pressures[1])
    command_bounds = (-10.0 * numeric.max_pressure, 10.0 * numeric.max_pressure)
    cmd_p = asm.input("primary_pressure_command", default=default_command,
                      bounds=command_bounds)
    cmd_s = asm.input("secondary_pressure_command", default=default_command,
                      bounds=command_bounds)
    asm.ode("primary_pressure", pressure_rate(p_p, cmd_p, p.primary_valve_time_constant, p))
    asm.ode("secondary_pressure",
            pressure_rate(p_s, cmd_s, p.secondary_valve_time_constant, p))
    w_e = asm.speed(pump)
    asm.output("primary_force", clamping_force(p_p, p.primary_piston_area,
                                               p.primary_centrifugal_coefficient,
                                               asm.speed(primary)))
    asm.output("secondary_force", clamping_force(p_s, p.secondary_piston_area,
                                                 p.secondary_centrifugal_coefficient,
                                                 asm.speed(secondary), p.secondary_spring_force))
    p_line = line_pressure(p_p, p_s, p)
    t_pump = pump_torque(p_line, w_e, p)
    asm.torque(pump, -t_pump)
    asm.output("line_pressure", p_line)
    asm.output("pump_torque", t_pump)
    asm.output("pump_power", t_pump * w_e)
    asm.output("pump_hydraulic_power", pump_hydraulic_power(p_line, w_e, p))


def hydraulics_model(params: HydraulicsParams, *, symbolic: tuple[str, ...] = (),
                     name: str = "hydraulics", symbol_type: str = "SX",
                     initial_primary_pressure: float = 0.0,
                     initial_secondary_pressure: float = 0.0) -> Model:
    """Build the hydraulic actuation alone as a :class:`~cvt_casadi.model.Model`.

    Parameters
    ----------
    params : HydraulicsParams
        Numeric parameters.
    symbolic : tuple of str
        Fields of ``params`` that become model parameters (e.g. ``("max_pressure",)``).
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    initial_primary_pressure, initial_secondary_pressure : float
        Start values of the pressure states [Pa], within ``[0, max_pressure]``.

    Returns
    -------
    Model
        States ``primary_pressure``, ``secondary_pressure`` [Pa]; inputs
        ``primary_pressure_command``, ``secondary_pressure_command`` [Pa] (saturated
        smoothly), the shaft speeds ``primary_speed``, ``secondary_speed``, ``engine_speed``
        [rad/s]; the outputs of :func:`add_hydraulics`.
    """
    asm = signals.assembly(name, symbol_type)
    p = asm.parameters(params, symbolic)
    for shaft in ("primary_speed", "secondary_speed", "engine_speed"):
        asm.driven_shaft(shaft)
    add_hydraulics(asm, p, initial_pressures=(initial_primary_pressure,
                                              initial_secondary_pressure))
    return asm.build()
