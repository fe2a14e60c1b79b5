"""The whole-vehicle CVT powertrain as one Model (seeds 001 and 004, DESIGN.md section 4).

Engine (torque map, Pade dead time and lag, inertia; seed 004 eq. 1) -> launch device (torque
converter with lock-up clutch, seed 004 eqs. 2-4, or dry clutch with torsional damper, seed 001
eqs. 4-9) -> control-oriented push-belt variator (traction curve, shift dynamics; DESIGN.md) ->
final drive with efficiency -> wheels with Pacejka tyre and relaxation-length slip (seed 004
eq. 6) -> vehicle with road loads (seed 001 eqs. 62-68).  The hydraulic unit (valves,
clamping forces, pump on the engine shaft) actuates the variator.  This module only composes
the components' formulas; every formula lives in its component module.

Inputs: ``throttle``, ``brake`` (both [0, 1]), ``primary_pressure_command``,
``secondary_pressure_command`` [Pa], ``lockup_command`` [0, 1] (torque converter) or
``clutch_command`` [0, 1] (dry clutch), ``grade`` [rad].  Every power flow is an output
(``*_power`` and ``*_loss``) so that energy balances and KPIs can be computed by name.
"""

from __future__ import annotations

import math

from . import geometry
from ._math import backend
from .components import clutch as dry_clutch
from .components import driveline, engine, hydraulics, torque_converter, vehicle
from .components import variator as var
from .model import Model, ModelBuilder
from .presets import PassengerCar
from .units import KMH, RPM

LAUNCH_DEVICES = ("torque_converter", "dry_clutch")


class Powertrain:
    """A built powertrain: ``.model`` (a :class:`~cvt_casadi.model.Model`) and its parameters.

    Parameters
    ----------
    params : PassengerCar
        Whole-vehicle parameter bundle (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    initial_speed : float
        Vehicle speed at t = 0 [m/s] (0: standing with the engine at idle).
    initial_ratio : float, optional
        Variator ratio at t = 0 (default: the lowest gear, ``i_max``).
    """

    def __init__(self, params: PassengerCar, launch: str = "torque_converter", *,
                 initial_speed: float = 0.0, initial_ratio: float | None = None):
        if launch not in LAUNCH_DEVICES:
            raise ValueError(f"launch = {launch!r} is not allowed: must be one of "
                             f"{list(LAUNCH_DEVICES)}")
        if not (math.isfinite(initial_speed) and 0.0 <= initial_speed <= 70.0):
            raise ValueError(f"initial_speed = {initial_speed!r} m/s is out of range: must be "
                             "within [0, 70]")
        i_min, i_max = params.variator.ratio_limits
        ratio = i_max if initial_ratio is None else float(initial_ratio)
        if not i_min <= ratio <= i_max:
            raise ValueError(f"initial_ratio = {initial_ratio!r} is out of range: must be within "
                             f"[{i_min:.4g}, {i_max:.4g}]")
        self.params, self.launch = params, launch
        self.model = _build(params, launch, initial_speed, ratio)

    def __repr__(self) -> str:
        return f"Powertrain(launch={self.launch!r}, {self.model!r})"


def _build(c: PassengerCar, launch: str, v0: float, ratio0: float) -> Model:
    eng, tc, cl = c.engine, c.torque_converter, c.clutch
    hyd, vp, dl = c.hydraulics, c.vehicle, c.driveline
    i0, r_w = dl.final_drive_ratio, vp.wheel_radius
    b = ModelBuilder(f"cvt_powertrain_{launch}")

    # -- start values: rolling at v0 without slip, engine at least at idle -----------------------
    w_wheel0 = v0 / r_w
    w_sec0 = i0 * w_wheel0
    w_prim0 = max(ratio0 * w_sec0, eng.idle_speed) if launch == "dry_clutch" else ratio0 * w_sec0
    w_eng0 = max(w_prim0, eng.idle_speed)
    t_idle = -float(engine.motoring_torque(eng.idle_speed, eng))

    # -- states ---------------------------------------------------------------------------------
    w_e = b.state("engine_speed", "rad/s", nominal=300.0, start=w_eng0,
                  description="crankshaft (with impeller or clutch housing)")
    x_d = b.state("engine_torque_delay_state", "N m", nominal=100.0, start=t_idle,
                  description="Pade(1,1) state of the dead time (seed 004 eq. 1)")
    t_e = b.state("engine_torque", "N m", nominal=100.0, start=t_idle,
                  description="delivered engine torque after dead time and lag")
    w_p = b.state("primary_speed", "rad/s", nominal=300.0, start=w_prim0,
                  description="primary pulley (turbine or damper output) speed")
    i = b.state("ratio", "-", nominal=1.0, start=ratio0, description="geometric ratio R_s / R_p")
    w_w = b.state("wheel_speed", "rad/s", nominal=30.0, start=w_wheel0,
                  description="driven wheels (secondary pulley rigidly via the final drive)")
    v = b.state("vehicle_speed", "m/s", nominal=20.0, start=v0)
    kappa = b.state("tyre_slip", "-", nominal=0.01, start=0.0,
                    description="relaxation-length longitudinal slip state")
    p_p = b.state("primary_pressure", "Pa", nominal=1e6, start=1e5)
    p_s = b.state("secondary_pressure", "Pa", nominal=1e6, start=1e5)

    # -- inputs ---------------------------------------------------------------------------------
    throttle = b.input("throttle", "-", default=0.0, bounds=(0.0, 1.0))
    brake = b.input("brake", "-", default=0.0, bounds=(0.0, 1.0))
    p_pc = b.input("primary_pressure_command", "Pa", nominal=1e6, default=1e5,
                   bounds=(-1e7, 1e8), description="saturated by the valve to [0, p_max]")
    p_sc = b.input("secondary_pressure_command", "Pa", nominal=1e6, default=1e5,
                   bounds=(-1e7, 1e8), description="saturated by the valve to [0, p_max]")
    grade = b.input("grade", "rad", default=0.0, bounds=(-0.35, 0.35),
                    description="road angle, > 0 uphill")

    m = backend(w_e)

    # -- engine (seed 004 eq. 1) -----------------------------------------------------------------
    t_steady = engine.steady_torque(throttle, w_e, eng)
    d_delay, d_torque = engine.torque_dynamics(x_d, t_e, t_steady, eng)
    b.ode("engine_torque_delay_state", d_delay)
    b.ode("engine_torque", d_torque)

    # -- hydraulics and clamping forces ----------------------------------------------------------
    b.ode("primary_pressure", hydraulics.pressure_rate(p_p, p_pc, hyd.primary_valve_time_constant,
                                                       hyd))
    b.ode("secondary_pressure",
          hydraulics.pressure_rate(p_s, p_sc, hyd.secondary_valve_time_constant, hyd))
    w_s = driveline.final_drive_input_speed(w_w, dl)
    f_p = hydraulics.clamping_force(p_p, hyd.primary_piston_area,
                                    hyd.primary_centrifugal_coefficient, w_p, 0.0)
    f_s = hydraulics.clamping_force(p_s, hyd.secondary_piston_area,
                                    hyd.secondary_centrifugal_coefficient, w_s,
                                    hyd.secondary_spring_force)
    p_line = hydraulics.line_pressure(p_p, p_s, hyd)
    t_pump = hydraulics.pump_torque(p_line, w_e, hyd)

    # -- variator (control-oriented, DESIGN.md section 4) ---------------------------------------
    vpar = c.variator
    r_p, r_s = geometry.radii_from_ratio(i, vpar.belt_length, vpar.center_distance)
    nu = var.slip(w_p, w_s, i, vpar)
    lam = var.traction_coefficient(nu, i, vpar)
    t_belt = var.belt_torque(lam, f_s, r_p, vpar)
    t_cap = var.torque_capacity(f_s, r_p, vpar)
    tau = t_belt / t_cap
    b.ode("ratio", var.shift_rate(i, w_p, f_p, f_s, tau, vpar))

    # -- launch device ----------------------------------------------------------------------------
    j_engine = eng.inertia
    if launch == "torque_converter":
        u_lu = b.input("lockup_command", "-", default=0.0, bounds=(0.0, 1.0))
        t_imp, t_tur = torque_converter.converter_torques(w_e, w_p, tc)
        t_lu = torque_converter.lockup_torque(u_lu, w_e - w_p, tc)
        j_engine += tc.impeller_inertia
        j_primary = tc.turbine_inertia + vpar.primary_inertia
        engine_side_load = t_imp + t_lu
        primary_drive = t_tur + t_lu
        launch_losses = {"converter_loss": t_imp * w_e - t_tur * w_p,
                         "lockup_loss": t_lu * (w_e - w_p)}
        b.output("converter_speed_ratio", torque_converter.speed_ratio(w_e, w_p, tc), "-",
                 description="SR = w_turbine / w_impeller")
        b.output("converter_torque_ratio",
                 torque_converter.torque_ratio(torque_converter.speed_ratio(w_e, w_p, tc), tc),
                 "-")
        b.output("turbine_torque", t_tur, "N m", nominal=100.0)
        b.output("lockup_torque", t_lu, "N m", nominal=100.0)
        stored_launch = 0.0
    else:
        u_cl = b.input("clutch_command", "-", default=1.0, bounds=(0.0, 1.0))
        w_d = b.state("clutch_disc_speed", "rad/s", nominal=300.0, start=w_prim0)
        th_d = b.state("damper_deflection", "rad", nominal=0.05, start=0.0)
        t_cl = dry_clutch.clutch_friction_torque(w_e - w_d, u_cl * cl.max_normal_force, cl)
        t_dmp = dry_clutch.damper_torque(th_d, w_d - w_p, cl)
        b.ode("clutch_disc_speed", (t_cl - t_dmp) / cl.disc_inertia)
        b.ode("damper_deflection", w_d - w_p)
        j_primary = vpar.primary_inertia
        engine_side_load = t_cl
        primary_drive = t_dmp
        t_spring = dry_clutch.damper_spring_torque(th_d, cl)
        launch_losses = {"clutch_loss": t_cl * (w_e - w_d),
                         "damper_loss": (t_dmp - t_spring) * (w_d - w_p)}
        stored_launch = 0.5 * cl.disc_inertia * w_d**2
        b.output("clutch_torque", t_cl, "N m", nominal=100.0)
        b.output("damper_spring_power", t_spring * (w_d - w_p), "W", nominal=1e3,
                 description="power into the damper springs (stored energy rate)")

    b.ode("engine_speed", (t_e - engine_side_load - t_pump) / j_engine)
    b.ode("primary_speed", (primary_drive - t_belt) / j_primary)

    # -- final drive, wheels, tyre, vehicle (seeds 001, 004) -----------------------------------
    t_sec = i * t_belt
    t_wheel = driveline.final_drive_torque(t_sec, w_s, dl, c.driveline_loss)
    f_z = vehicle.normal_load(grade, vp, c.tyre)
    kappa_dot = vehicle.slip_rate(kappa, w_w, v, r_w, c.tyre)
    f_x = vehicle.tyre_force(kappa, kappa_dot, f_z, c.tyre)  # with carcass damping
    # brakes: the front share acts on the driven wheels, the rest on the (undriven) rear
    # axle, whose wheels roll without slip and act as a force on the body
    share = c.brakes.front_brake_share
    t_brake = share * vehicle.brake_torque(brake, w_w, c.brakes)
    f_brake_rear = (1.0 - share) * vehicle.brake_torque(brake, v / r_w, c.brakes) / r_w
    j_wheel = dl.wheel_inertia + vpar.secondary_inertia * i0**2
    b.ode("wheel_speed", (t_wheel - f_x * r_w - t_brake) / j_wheel)
    b.ode("tyre_slip", kappa_dot)
    f_aero = vehicle.aerodynamic_drag(v, vp, c.road)
    f_roll = vehicle.rolling_resistance(v, grade, vp, c.road)
    f_grade = vehicle.grade_force(grade, vp)
    b.ode("vehicle_speed", (f_x - f_brake_rear - f_aero - f_roll - f_grade) / vp.mass)

    # -- outputs ----------------------------------------------------------------------------------
    fuel = engine.fuel_rate(t_e, w_e, eng)
    out = {
        "vehicle_speed_kmh": (v / KMH, "km/h"),
        "engine_speed_rpm": (w_e / RPM, "rpm"),
        "secondary_speed": (w_s, "rad/s"),
        "engine_torque_steady": (t_steady, "N m"),
        "primary_radius": (r_p, "m"), "secondary_radius": (r_s, "m"),
        "variator_slip": (nu, "-"), "traction_coefficient": (lam, "-"),
        "primary_torque": (t_belt, "N m"), "torque_capacity": (t_cap, "N m"),
        "torque_ratio": (tau, "-"),
        "primary_clamping_force": (f_p, "N"), "secondary_clamping_force": (f_s, "N"),
        "equilibrium_primary_force": (var.thrust_ratio(i, tau, vpar) * f_s, "N"),
        "line_pressure": (p_line, "Pa"), "pump_torque": (t_pump, "N m"),
        "wheel_torque": (t_wheel, "N m"), "tractive_force": (f_x, "N"),
        "brake_torque": (t_brake, "N m"), "road_load": (f_aero + f_roll + f_grade, "N"),
        "fuel_rate": (fuel, "kg/s"),
        "fuel_power": (fuel * eng.fuel_lower_heating_value, "W"),
        "engine_power": (t_e * w_e, "W"),
        "pump_power": (t_pump * w_e, "W"),
        "variator_input_power": (t_belt * w_p, "W"),
        "variator_output_power": (t_sec * w_s, "W"),
        "variator_slip_loss": (t_belt * (w_p - i * w_s), "W"),
        "final_drive_loss": (t_sec * w_s - t_wheel * w_w, "W"),
        "wheel_power": (t_wheel * w_w, "W"),
        "tyre_slip_loss": (f_x * (w_w * r_w - v), "W"),
        "rear_brake_force": (f_brake_rear, "N"),
        "brake_loss": (t_brake * w_w + f_brake_rear * v, "W"),
        "aerodynamic_loss": (f_aero * v, "W"),
        "rolling_loss": (f_roll * v, "W"),
        "grade_power": (f_grade * v, "W"),
        "tractive_power": (f_x * v, "W"),
    }
    for name, expr in launch_losses.items():
        out[name] = (expr, "W")
    kinetic = (0.5 * j_engine * w_e**2 + 0.5 * j_primary * w_p**2 + 0.5 * j_wheel * w_w**2
               + 0.5 * vp.mass * v**2 + stored_launch)
    out["kinetic_energy"] = (kinetic, "J")
    out["variator_efficiency"] = (t_sec * w_s / m.fmax(t_belt * w_p, 1.0), "-")
    for name, (expr, unit) in out.items():
        b.output(name, expr, unit)
    return b.build()


def energy_balance_terms(launch: str) -> dict[str, list[str]]:
    """Names of the powertrain's power outputs grouped for an energy balance.

    ``source``: engine brake power; ``losses``: every dissipation and the work against the road
    (grade work included: it raises potential energy); ``stored``: the stored-energy rates not
    in ``kinetic_energy``.  ``engine_power - sum(losses) - sum(stored) = d(kinetic_energy)/dt``.
    """
    launch_terms = (["converter_loss", "lockup_loss"] if launch == "torque_converter"
                    else ["clutch_loss", "damper_loss"])
    losses = ["pump_power", *launch_terms, "variator_slip_loss", "final_drive_loss",
              "tyre_slip_loss", "brake_loss", "aerodynamic_loss", "rolling_loss", "grade_power"]
    stored = [] if launch == "torque_converter" else ["damper_spring_power"]
    return {"source": ["engine_power"], "losses": losses, "stored": stored}

