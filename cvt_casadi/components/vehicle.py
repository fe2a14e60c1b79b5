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

from .._math import backend, smooth_abs
from ..model import Model, ModelBuilder, ModelError
from ..parameters.road import (
    STANDARD_GRAVITY,
    BrakeParams,
    RoadLoadParams,
    TyreParams,
)
from ..parameters.vehicle import DrivelineParams, VehicleParams
from ..units import KMH

SPEED_NOMINAL = 30.0  # m/s
WHEEL_SPEED_NOMINAL = 100.0  # rad/s
FORCE_NOMINAL = 1.0e3  # N
TORQUE_NOMINAL = 300.0  # N m at the wheels
POWER_NOMINAL = 3.0e4  # W
MAX_GRADE = 0.5  # rad, about 55 % grade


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
    """Steady value of the slip state ``(w r - v) / |v|`` (``|v|`` smoothed) [-]."""
    return (wheel_speed * wheel_radius - vehicle_speed) / smooth_abs(vehicle_speed,
                                                                     tyre.slip_speed_width)


def normal_load(grade: Any, vehicle: VehicleParams, tyre: TyreParams) -> Any:
    """Static normal load on the driven axle ``share m g cos(theta)`` [N]."""
    m = backend(grade)
    return tyre.driven_axle_load_share * vehicle.mass * STANDARD_GRAVITY * m.cos(grade)


# -- road loads --------------------------------------------------------------------------------
def aerodynamic_drag(speed: Any, vehicle: VehicleParams,
                     road: RoadLoadParams | None = None) -> Any:
    """Aerodynamic drag ``0.5 rho C_d A v |v|`` (seed 001 eq. 62), ``|v|`` smoothed [N]."""
    road = road or RoadLoadParams()
    return (0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area
            * speed * smooth_abs(speed, road.sign_speed_width))


def rolling_resistance(speed: Any, grade: Any, vehicle: VehicleParams,
                       road: RoadLoadParams | None = None) -> Any:
    """Rolling resistance ``f m g cos(theta) tanh(v / v_0)`` (seed 001 eq. 63) [N]."""
    road = road or RoadLoadParams()
    m = backend(speed, grade)
    return (vehicle.rolling_resistance_coefficient * vehicle.mass * STANDARD_GRAVITY
            * m.cos(grade) * m.tanh(speed / road.sign_speed_width))


def grade_force(grade: Any, vehicle: VehicleParams) -> Any:
    """Grade resistance ``m g sin(theta)`` (seed 001 eq. 64), ``theta`` > 0 uphill [N]."""
    m = backend(grade)
    return vehicle.mass * STANDARD_GRAVITY * m.sin(grade)


def road_load(speed: Any, grade: Any, vehicle: VehicleParams,
              road: RoadLoadParams | None = None) -> Any:
    """Total road load: drag + rolling resistance + grade resistance [N] (seed 001 eq. 66
    without the inertia term, which the model's states carry)."""
    return (aerodynamic_drag(speed, vehicle, road) + rolling_resistance(speed, grade, vehicle, road)
            + grade_force(grade, vehicle))


# -- brakes ------------------------------------------------------------------------------------
def brake_torque(command: Any, wheel_speed: Any, brakes: BrakeParams) -> Any:
    """Total brake torque ``b T_max tanh(w / w_b)`` opposing the wheel speed [N m].

    Parameters
    ----------
    command : float or casadi expression
        Brake command in ``[0, 1]`` (fraction of ``max_brake_torque``).
    wheel_speed : float or casadi expression
        Wheel speed [rad/s].
    brakes : BrakeParams
        ``max_brake_torque``, ``brake_speed_width``.
    """
    m = backend(command, wheel_speed)
    return command * brakes.max_brake_torque * m.tanh(wheel_speed / brakes.brake_speed_width)


# -- model -------------------------------------------------------------------------------------
def _parameter_views(b: ModelBuilder, sets: tuple, symbolic: tuple[str, ...]) -> list:
    fields = {name: k for k, obj in enumerate(sets) for name, meta in obj.field_info().items()
              if "low" in meta}
    unknown = [name for name in symbolic if name not in fields]
    if unknown:
        raise ModelError(f"model '{b.name}': {unknown} are not numeric fields of "
                         f"{[type(s).__name__ for s in sets]}; valid fields: {sorted(fields)}")
    return [b.parameters_from(obj, [n for n in symbolic if fields[n] == k])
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
        ``wheel_drive_torque`` [N m], ``brake_command`` [-], ``grade`` [rad]; outputs
        ``tractive_force``, ``road_load``, ``vehicle_speed_kmh`` and the others listed in the
        code (forces, powers, energy).
    """
    if not (math.isfinite(initial_speed) and abs(initial_speed) <= 100.0):
        raise ValueError(f"initial_speed = {initial_speed!r} m/s is out of range: must be "
                         "within [-100, 100]")
    road = road or RoadLoadParams()
    b = ModelBuilder(name, symbol_type)
    veh, dl, ty, br, rd = _parameter_views(b, (vehicle, driveline, tyre, brakes, road), symbolic)
    r = veh.wheel_radius
    w = b.state("wheel_speed", "rad/s", nominal=WHEEL_SPEED_NOMINAL,
                start=initial_speed / vehicle.wheel_radius, description="driven wheel speed")
    v = b.state("vehicle_speed", "m/s", nominal=SPEED_NOMINAL, start=initial_speed,
                description="vehicle speed")
    s = b.state("tyre_slip", "-", nominal=0.01, start=0.0,
                description="relaxation-length slip state, (w r - v) / |v| when steady")
    torque = b.input("wheel_drive_torque", "N m", nominal=TORQUE_NOMINAL,
                     description="drive torque at the driven wheels (after the final drive)")
    command = b.input("brake_command", "-", bounds=(0.0, 1.0),
                      description="brake command, fraction of the maximum brake torque")
    grade = b.input("grade", "rad", nominal=0.05, bounds=(-MAX_GRADE, MAX_GRADE),
                    description="road grade angle, positive uphill")

    load = normal_load(grade, veh, ty)
    s_dot = slip_rate(s, w, v, r, ty)
    f_x = tyre_force(s, s_dot, load, ty)
    t_front = br.front_brake_share * brake_torque(command, w, br)
    f_rear = (1.0 - br.front_brake_share) * brake_torque(command, v / r, br) / r
    drag = aerodynamic_drag(v, veh, rd)
    rolling = rolling_resistance(v, grade, veh, rd)
    climbing = grade_force(grade, veh)
    resistance = drag + rolling + climbing
    accel = (f_x - f_rear - resistance) / veh.mass

    b.ode("wheel_speed", (torque - t_front - r * f_x) / dl.wheel_inertia)
    b.ode("vehicle_speed", accel)
    b.ode("tyre_slip", s_dot)

    b.output("tractive_force", f_x, "N", nominal=FORCE_NOMINAL,
             description="longitudinal force of the driven tyres")
    b.output("normal_load", load, "N", nominal=1e4, description="driven-axle normal load")
    b.output("road_load", resistance, "N", nominal=FORCE_NOMINAL,
             description="drag + rolling resistance + grade force")
    b.output("aerodynamic_drag", drag, "N", nominal=FORCE_NOMINAL)
    b.output("rolling_resistance", rolling, "N", nominal=FORCE_NOMINAL)
    b.output("grade_force", climbing, "N", nominal=FORCE_NOMINAL)
    b.output("front_brake_torque", t_front, "N m", nominal=TORQUE_NOMINAL,
             description="brake torque on the driven wheel")
    b.output("rear_brake_force", f_rear, "N", nominal=FORCE_NOMINAL,
             description="rear brake force on the body")
    b.output("acceleration", accel, "m/s^2", description="dv/dt")
    b.output("vehicle_speed_kmh", v / KMH, "km/h", nominal=100.0)
    b.output("slip_speed", w * r - v, "m/s", nominal=0.1, description="w r - v")
    b.output("drive_power", torque * w, "W", nominal=POWER_NOMINAL, description="T w")
    b.output("brake_power", t_front * w + f_rear * v, "W", nominal=POWER_NOMINAL,
             description="power dissipated in the brakes")
    b.output("tyre_power", f_x * (w * r - v), "W", nominal=1e3,
             description="power into the tyre: slip loss plus rate of elastic energy")
    b.output("road_load_power", resistance * v, "W", nominal=POWER_NOMINAL,
             description="F_road v")
    b.output("kinetic_energy", 0.5 * veh.mass * v * v + 0.5 * dl.wheel_inertia * w * w, "J",
             nominal=1e5, description="translational + rotational kinetic energy")
    return b.build()
