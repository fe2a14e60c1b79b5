"""Vehicle body, driven wheel with a relaxation-length tyre, brakes and road loads
(seed 001 eqs. 62-68, seed 004 eq. 6; DESIGN.md section 4).

States: driven-wheel speed ``w`` [rad/s], vehicle speed ``v`` [m/s], tyre slip ``s`` [-].
Inputs: drive torque at the driven wheels ``T`` [N m] (after the final drive, see
:mod:`cvt_casadi.components.driveline`), brake command ``b`` in ``[0, 1]``, grade angle
``theta`` [rad] (positive uphill).

* Wheel: ``J_w dw/dt = T - T_b,front - r F_x``; all wheel inertia (``DrivelineParams
  .wheel_inertia``) is lumped on the driven wheel speed (seed 001: "described with a single
  inertia Jw"; the rear wheels roll without slip, so their inertia acts the same way).
* Body: ``m dv/dt = F_x - F_b,rear - F_road``.
* Tyre (seed 004 eq. 6): ``F_x = D sin(C atan(B s - E (B s - atan(B s))))`` with
  ``D = mu N``, ``N`` the static driven-axle load ``share m g cos(theta)`` (no load transfer).
  The slip is a relaxation-length state, ``sigma ds/dt = (w r - v) - |v| s`` with
  ``|v| ~ sqrt(v^2 + v_s^2)`` (``v_s = slip_speed_width``): in steady rolling
  ``s = (w r - v) / |v|`` (positive when driving, the project's convention); at standstill
  the equation stays regular and the tyre acts as a longitudinal spring (stiffness
  ``B C D / sigma``).  Carcass damping adds ``k sigma ds/dt`` to the force (zero in steady
  rolling): without it the wheel-tyre mode at standstill (about 16 Hz for the preset) would be
  damped only by ``v_s / (2 sigma)`` and ring for seconds after every torque step.
  Artefact of the regularisation: a tyre force at rest needs ``w r = v_s s``, so a wheel
  holding the car on a grade creeps at a few mm/s while the car stands still.
* Road loads (seed 001 eqs. 62-64): drag ``0.5 rho C_d A v |v|``, rolling resistance
  ``f m g cos(theta) sign(v)``, grade ``m g sin(theta)``; ``|v|`` and ``sign(v)`` smoothed
  with ``RoadLoadParams.sign_speed_width``.
* Brakes: ``T_b = b T_max tanh(w / w_b)`` (``w_b = brake_speed_width``): the front share acts
  on the driven wheel (through its tyre), the rear share as a force ``T_b,rear / r`` on the
  body (rear tyres rolling without slip).  The smooth sign cannot hold the car at rest on a
  grade: near rest the brakes act as a viscous damper ``b T_max / (r^2 w_b)``, so the car
  rolls back slowly (about 3 cm/s at full brake on 10 % with the preset values).
"""

from __future__ import annotations

import math
from typing import Any

from .. import signals
from .._math import backend, smooth_abs
from ..assembly import Assembly
from ..model import Model, ModelError
from ..parameters.road import (
    STANDARD_GRAVITY,
    BrakeParams,
    RoadLoadParams,
    TyreParams,
)
from ..parameters.vehicle import DrivelineParams, VehicleParams


# -- tyre --------------------------------------------------------------------------------------
def pacejka_force(slip: Any, normal_load: Any, tyre: TyreParams) -> Any:
    """Longitudinal tyre force (seed 004 eq. 6) [N].

    ``F_x = D sin(C atan(B s - E (B s - atan(B s))))``, ``D = mu N``; odd in ``s``, zero at
    zero slip, peak ``D`` at :func:`pacejka_peak_slip`.

    Parameters
    ----------
    slip : float or casadi expression
        Longitudinal slip ``s`` [-].
    normal_load : float or casadi expression
        Normal load ``N`` on the tyre(s) [N].
    tyre : TyreParams
        Magic-formula coefficients.
    """
    m = backend(slip, normal_load)
    bs = tyre.stiffness_factor * slip
    phi = bs - tyre.curvature_factor * (bs - m.atan(bs))
    return tyre.peak_friction_coefficient * normal_load * m.sin(tyre.shape_factor * m.atan(phi))


def tyre_force(slip: Any, slip_derivative: Any, normal_load: Any, tyre: TyreParams) -> Any:
    """Tyre force with carcass damping ``F_MF(s) + k sigma ds/dt`` [N].

    Parameters
    ----------
    slip : float or casadi expression
        Slip state ``s`` [-].
    slip_derivative : float or casadi expression
        ``ds/dt`` from :func:`slip_rate` [1/s]; ``sigma ds/dt`` is the rate of the tread
        deflection, so ``k sigma ds/dt`` is the carcass damper force.
    normal_load : float or casadi expression
        Normal load [N].
    tyre : TyreParams
        Magic-formula coefficients, ``relaxation_length``, ``carcass_damping``.
    """
    return (pacejka_force(slip, normal_load, tyre)
            + tyre.carcass_damping * tyre.relaxation_length * slip_derivative)


def pacejka_peak_slip(tyre: TyreParams) -> float:
    """Slip at the peak of :func:`pacejka_force` [-] (numeric parameters only).

    The peak is where ``C atan(phi) = pi / 2``, i.e. ``(1 - E) x + E atan(x) = tan(pi / (2C))``
    with ``x = B s``; the left side increases in ``x`` for ``E <= 1``.  ``E = 0`` gives the
    closed form ``s = tan(pi / (2C)) / B``; otherwise the root is found by bisection.

    Parameters
    ----------
    tyre : TyreParams
        Magic-formula coefficients and slip-state data of the tyre.
    """
    b, c, e = tyre.stiffness_factor, tyre.shape_factor, tyre.curvature_factor
    target = math.tan(math.pi / (2.0 * c))

    def residual(x: float) -> float:
        return (1.0 - e) * x + e * math.atan(x) - target

    low, high = 0.0, 1.0
    while residual(high) < 0.0:
        high *= 2.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if residual(mid) < 0.0 else (low, mid)
    return 0.5 * (low + high) / b


def slip_rate(slip: Any, wheel_speed: Any, vehicle_speed: Any, wheel_radius: Any,
              tyre: TyreParams) -> Any:
    """Rate of the relaxation-length slip state ``ds/dt`` [1/s].

    ``((w r - v) - |v| s) / sigma`` with ``|v|`` smoothed by ``tyre.slip_speed_width``.

    Parameters
    ----------
    slip : float or casadi expression
        Slip state ``s`` [-].
    wheel_speed : float or casadi expression
        Wheel speed ``w`` [rad/s].
    vehicle_speed : float or casadi expression
        Vehicle (hub) speed ``v`` [m/s].
    wheel_radius : float or casadi expression
        Rolling radius ``r`` [m].
    tyre : TyreParams
        ``relaxation_length``, ``slip_speed_width``.
    """
    speed = smooth_abs(vehicle_speed, tyre.slip_speed_width)
    return (wheel_speed * wheel_radius - vehicle_speed - speed * slip) / tyre.relaxation_length


def steady_slip(wheel_speed: Any, vehicle_speed: Any, wheel_radius: Any,
                tyre: TyreParams) -> Any:
    """Steady value of the slip state ``(w r - v) / |v|`` (``|v|`` smoothed) [-].

    Parameters
    ----------
    wheel_speed : float, array or casadi expression
        Wheel speed ``w`` [rad/s].
    vehicle_speed : float, array or casadi expression
        Vehicle (hub) speed ``v`` [m/s].
    wheel_radius : float, array or casadi expression
        Rolling radius ``r`` [m].
    tyre : TyreParams
        Magic-formula coefficients and slip-state data of the tyre.
    """
    return (wheel_speed * wheel_radius - vehicle_speed) / smooth_abs(vehicle_speed,
                                                                     tyre.slip_speed_width)


def normal_load(grade: Any, vehicle: VehicleParams, tyre: TyreParams) -> Any:
    """Static normal load on the driven axle ``share m g cos(theta)`` [N].

    Parameters
    ----------
    grade : float, array or casadi expression
        Road grade angle ``theta`` [rad], positive uphill.
    vehicle : VehicleParams
        Vehicle body parameters (mass, drag, rolling resistance, wheel radius).
    tyre : TyreParams
        Magic-formula coefficients and slip-state data of the tyre.
    """
    m = backend(grade)
    return tyre.driven_axle_load_share * vehicle.mass * STANDARD_GRAVITY * m.cos(grade)


# -- road loads --------------------------------------------------------------------------------
def aerodynamic_drag(speed: Any, vehicle: VehicleParams,
                     road: RoadLoadParams | None = None) -> Any:
    """Aerodynamic drag ``0.5 rho C_d A v |v|`` (seed 001 eq. 62), ``|v|`` smoothed [N].

    Parameters
    ----------
    speed : float, array or casadi expression
        Vehicle speed ``v`` [m/s].
    vehicle : VehicleParams
        Vehicle body parameters (mass, drag, rolling resistance, wheel radius).
    road : RoadLoadParams, optional
        Smoothing width of ``|v|`` and ``sign(v)`` (the default settings if omitted).
    """
    road = road or RoadLoadParams()
    return (0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area
            * speed * smooth_abs(speed, road.sign_speed_width))


def rolling_resistance(speed: Any, grade: Any, vehicle: VehicleParams,
                       road: RoadLoadParams | None = None) -> Any:
    """Rolling resistance ``f m g cos(theta) tanh(v / v_0)`` (seed 001 eq. 63) [N].

    Parameters
    ----------
    speed : float, array or casadi expression
        Vehicle speed ``v`` [m/s].
    grade : float, array or casadi expression
        Road grade angle ``theta`` [rad], positive uphill.
    vehicle : VehicleParams
        Vehicle body parameters (mass, drag, rolling resistance, wheel radius).
    road : RoadLoadParams, optional
        Smoothing width of ``|v|`` and ``sign(v)`` (the default settings if omitted).
    """
    road = road or RoadLoadParams()
    m = backend(speed, grade)
    return (vehicle.rolling_resistance_coefficient * vehicle.mass * STANDARD_GRAVITY
            * m.cos(grade) * m.tanh(speed / road.sign_speed_width))


def grade_force(grade: Any, vehicle: VehicleParams) -> Any:
    """Grade resistance ``m g sin(theta)`` (seed 001 eq. 64), ``theta`` > 0 uphill [N].

    Parameters
    ----------
    grade : float, array or casadi expression
        Road grade angle ``theta`` [rad], positive uphill.
    vehicle : VehicleParams
        Vehicle body parameters (mass, drag, rolling resistance, wheel radius).
    """
    m = backend(grade)
    return vehicle.mass * STANDARD_GRAVITY * m.sin(grade)


def road_load(speed: Any, grade: Any, vehicle: VehicleParams,
              road: RoadLoadParams | None = None) -> Any:
    """Total road load: drag + rolling resistance + grade resistance [N] (seed 001 eq. 66
    without the inertia term, which the model's states carry).

    Parameters
    ----------
    speed : float, array or casadi expression
        Vehicle speed ``v`` [m/s].
    grade : float, array or casadi expression
        Road grade angle ``theta`` [rad], positive uphill.
    vehicle : VehicleParams
        Vehicle body parameters (mass, drag, rolling resistance, wheel radius).
    road : RoadLoadParams, optional
        Smoothing width of ``|v|`` and ``sign(v)`` (the default settings if omitted).
    """
    return (aerodynamic_drag(speed, vehicle, road) + rolling_resistance(speed, grade, vehicle, road)
            + grade_force(grade, vehicle))


# -- brakes ------------------------------------------------------------------------------------
def brake_torque(command: Any, wheel_speed: Any, brakes: BrakeParams) -> Any:
    """Total brake torque ``b T_max tanh(w / w_b)`` opposing the wheel speed [N m].

    Parameters
    ----------
    wheel_speed : float or casadi expression
        Wheel speed [rad/s].
    brakes : BrakeParams
        ``max_brake_torque``, ``brake_speed_width``.
    command : float or casadi expression
        Brake command [-] in ``[0, 1]`` (fraction of ``max_brake_torque``).
    """
    m = backend(command, wheel_speed)
    return command * brakes.max_brake_torque * m.tanh(wheel_speed / brakes.brake_speed_width)


# -- submodel and model -------------------------------------------------------------------------
def add_vehicle(asm: Assembly, vehicle: Any, driveline: Any, tyre: Any, brakes: Any, road: Any,
                *, wheel: str = "wheel_speed", initial_speed: float = 0.0) -> None:
    """Submodel: driven wheel, tyre, brakes and the vehicle body with road loads.

    Puts the wheel inertia, the tyre force ``-F_x r`` and the front (driven-axle) brake torque
    on shaft ``wheel``; declares the states ``vehicle_speed`` and ``tyre_slip`` (relaxation
    length) and the inputs ``brake`` [-] and ``grade`` [rad].  The rear wheels roll without
    slip: their brake share acts as a force on the body (seed 004 eq. 6, seed 001 eqs. 62-68).

    Parameters
    ----------
    asm : Assembly
        The assembly the vehicle is added to.
    vehicle : VehicleParams or parameter view
        Vehicle body parameters, numeric or a parameter view with symbolic fields.
    driveline : DrivelineParams or parameter view
        Wheel inertia (lumped on the driven wheel).
    tyre : TyreParams or parameter view
        Tyre parameters.
    brakes : BrakeParams or parameter view
        Brake torque and its front share.
    road : RoadLoadParams or parameter view
        Smoothing width of ``|v|`` and ``sign(v)`` in the road loads.
    wheel : str
        Name of the driven-wheel shaft (speed signal).
    initial_speed : float
        Start value of the vehicle speed [m/s].
    """
    r = vehicle.wheel_radius
    w = asm.speed(wheel)
    v = asm.state("vehicle_speed", start=initial_speed)
    s = asm.state("tyre_slip", start=0.0)
    command = asm.input("brake")
    grade = asm.input("grade")
    load = normal_load(grade, vehicle, tyre)
    s_dot = slip_rate(s, w, v, r, tyre)
    f_x = tyre_force(s, s_dot, load, tyre)  # with carcass damping
    share = brakes.front_brake_share
    t_front = share * brake_torque(command, w, brakes)
    f_rear = (1.0 - share) * brake_torque(command, v / r, brakes) / r
    drag = aerodynamic_drag(v, vehicle, road)
    rolling = rolling_resistance(v, grade, vehicle, road)
    climbing = grade_force(grade, vehicle)
    resistance = drag + rolling + climbing
    accel = (f_x - f_rear - resistance) / vehicle.mass
    asm.inertia(wheel, driveline.wheel_inertia)
    asm.torque(wheel, -(f_x * r + t_front))
    asm.ode("vehicle_speed", accel)
    asm.ode("tyre_slip", s_dot)
    asm.kinetic_energy(0.5 * vehicle.mass * v * v)

    asm.output("tractive_force", f_x)
    asm.output("normal_load", load)
    asm.output("road_load", resistance)
    asm.output("aerodynamic_drag", drag)
    asm.output("rolling_resistance", rolling)
    asm.output("grade_force", climbing)
    asm.output("front_brake_torque", t_front)
    asm.output("rear_brake_force", f_rear)
    asm.output("acceleration", accel)
    asm.output("slip_speed", w * r - v)
    asm.output("tyre_slip_loss", f_x * (w * r - v))
    asm.output("brake_loss", t_front * w + f_rear * v)
    asm.output("aerodynamic_loss", drag * v)
    asm.output("rolling_loss", rolling * v)
    asm.output("grade_power", climbing * v)
    asm.output("tractive_power", f_x * v)
    asm.output("road_load_power", resistance * v)


def _parameter_views(asm: Assembly, sets: tuple, symbolic: tuple[str, ...]) -> list:
    fields = {name: k for k, obj in enumerate(sets) for name, meta in obj.field_info().items()
              if "low" in meta}
    unknown = [name for name in symbolic if name not in fields]
    if unknown:
        raise ModelError(f"model '{asm.name}': {unknown} are not numeric fields of "
                         f"{[type(s).__name__ for s in sets]}; valid fields: {sorted(fields)}")
    return [asm.parameters(obj, [n for n in symbolic if fields[n] == k])
            for k, obj in enumerate(sets)]


def vehicle_model(vehicle: VehicleParams, driveline: DrivelineParams, tyre: TyreParams,
                  brakes: BrakeParams, road: RoadLoadParams | None = None, *,
                  symbolic: tuple[str, ...] = (), name: str = "vehicle",
                  symbol_type: str = "SX", initial_speed: float = 0.0) -> Model:
    """Build the longitudinal vehicle as a :class:`~cvt_casadi.model.Model`.

    Parameters
    ----------
    vehicle : VehicleParams
        Mass, aerodynamic and rolling-resistance coefficients, wheel radius.
    driveline : DrivelineParams
        Only ``wheel_inertia`` is used here (the final drive acts on the drive torque before
        it reaches this model, see :func:`~cvt_casadi.components.driveline.final_drive_torque`).
    tyre : TyreParams
        Driven-axle tyre.
    brakes : BrakeParams
        Brakes.
    road : RoadLoadParams, optional
        Smoothing of the road loads (default settings if omitted).
    symbolic : tuple of str
        Fields of any of the parameter sets that become model parameters (names are unique
        across the sets), e.g. ``("mass", "peak_friction_coefficient")``.
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    initial_speed : float
        Start vehicle speed [m/s]; the wheel starts rolling at ``v / r`` with zero slip.

    Returns
    -------
    Model
        States ``wheel_speed``, ``vehicle_speed``, ``tyre_slip``; inputs
        ``wheel_drive_torque`` [N m], ``brake`` [-], ``grade`` [rad]; the outputs of
        :func:`add_vehicle` plus ``wheel_power`` and ``kinetic_energy``.
    """
    if not (math.isfinite(initial_speed) and abs(initial_speed) <= 100.0):
        raise ValueError(f"initial_speed = {initial_speed!r} m/s is out of range: must be "
                         "within [-100, 100]")
    road = road or RoadLoadParams()
    asm = signals.assembly(name, symbol_type)
    veh, dl, ty, br, rd = _parameter_views(asm, (vehicle, driveline, tyre, brakes, road),
                                           symbolic)
    w = asm.shaft("wheel_speed", start=initial_speed / vehicle.wheel_radius)
    torque = asm.input("wheel_drive_torque")
    asm.torque("wheel_speed", torque)
    add_vehicle(asm, veh, dl, ty, br, rd, initial_speed=initial_speed)
    asm.output("wheel_power", torque * w)
    return asm.build()
