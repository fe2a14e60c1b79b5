"""The whole-vehicle CVT powertrain as one Model (seeds 001 and 004, DESIGN.md section 4).

Engine (torque map, Pade dead time and lag, inertia; seed 004 eq. 1) -> launch device (torque
converter with lock-up clutch, seed 004 eqs. 2-4, or dry clutch with torsional damper, seed 001
eqs. 4-9) -> control-oriented push-belt variator (traction curve, shift dynamics; DESIGN.md) ->
final drive with efficiency -> wheels with Pacejka tyre and relaxation-length slip (seed 004
eq. 6) -> vehicle with road loads (seed 001 eqs. 62-68).  The hydraulic unit (valves,
clamping forces, pump on the engine shaft) actuates the variator.  This module only composes
the components' formulas; every formula lives in its component module.

The Powertrain is the list of component submodels on three shafts (engine, primary,
wheel; the secondary is geared to the wheel by the final drive) assembled by
:class:`~cvt_casadi.assembly.Assembly`, which lumps the inertias; see :func:`_build`.

Inputs: ``throttle``, ``brake`` (both [0, 1]), ``primary_pressure_command``,
``secondary_pressure_command`` [Pa], ``lockup_command`` [0, 1] (torque converter) or
``clutch_command`` [0, 1] (dry clutch), ``grade`` [rad].  Every power flow is an output
(``*_power`` and ``*_loss``) so that energy balances and KPIs can be computed by name.
"""

from __future__ import annotations

import math

from . import signals
from .components import clutch as dry_clutch
from .components import driveline, engine, hydraulics, torque_converter, vehicle
from .components import variator as var
from .model import Model
from .presets import PassengerCar

LAUNCH_DEVICES = ("torque_converter", "dry_clutch")
#: what the wheels drive: the vehicle on the road, or a chassis dynamometer that imposes the
#: wheel speed (input ``wheel_speed``: the car at a held speed, e.g. for ratio-step tests)
ROADS = ("vehicle", "dyno")


#: parameter sets of :class:`~cvt_casadi.presets.PassengerCar` that may hold symbolic fields
PARAMETER_SETS = ("engine", "torque_converter", "clutch", "hydraulics", "variator", "driveline",
                  "driveline_loss", "vehicle", "tyre", "brakes", "road")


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
        Variator ratio at t = 0 [-] (default: the lowest gear, ``i_max``).
    symbolic : tuple of str
        Parameters kept as CasADi symbols, named ``"<set>.<field>"`` with a set of
        :data:`PARAMETER_SETS` (e.g. ``("vehicle.mass", "variator.friction_coefficient")``):
        the built model takes them as parameters, so simulations, linearisations, operating
        points, discretisations and optimisers vary them without rebuilding.  Start values
        and the ratio limits use the numeric values.
    road : {"vehicle", "dyno"}
        ``"vehicle"``: wheels, tyre, brakes and the vehicle body with road loads;
        ``"dyno"``: the same driveline on a chassis dynamometer, the wheel speed an input
        (``wheel_speed`` [rad/s], default from ``initial_speed``).
    """

    def __init__(self, params: PassengerCar, launch: str = "torque_converter", *,
                 initial_speed: float = 0.0, initial_ratio: float | None = None,
                 symbolic: tuple[str, ...] = (), road: str = "vehicle"):
        if launch not in LAUNCH_DEVICES:
            raise ValueError(f"launch = {launch!r} is not allowed: must be one of "
                             f"{list(LAUNCH_DEVICES)}")
        if not (math.isfinite(initial_speed) and 0.0 <= initial_speed <= 70.0):
            raise ValueError(f"initial_speed = {initial_speed!r} m/s is out of range: must be "
                             "within [0, 70]")
        if road not in ROADS:
            raise ValueError(f"road = {road!r} is not allowed: must be one of {list(ROADS)}")
        i_min, i_max = params.variator.ratio_limits
        ratio = i_max if initial_ratio is None else float(initial_ratio)
        if not i_min <= ratio <= i_max:
            raise ValueError(f"initial_ratio = {initial_ratio!r} is out of range: must be within "
                             f"[{i_min:.4g}, {i_max:.4g}]")
        self.params, self.launch, self.road = params, launch, road
        self.symbolic = tuple(symbolic)
        self.model = _build(params, launch, initial_speed, ratio, split_symbolic(symbolic),
                            road)

    def __repr__(self) -> str:
        return f"Powertrain(launch={self.launch!r}, {self.model!r})"


def split_symbolic(symbolic: tuple[str, ...],
                   sets: tuple[str, ...] = PARAMETER_SETS) -> dict[str, list[str]]:
    """``("vehicle.mass", ...)`` -> ``{"vehicle": ["mass"], ...}`` over ``sets``, names checked
    (the ``symbolic=`` argument of the Powertrain and of its sub-assemblies).

    Parameters
    ----------
    symbolic : tuple of str
        Dotted names ``"<set>.<field>"`` of the parameters to make symbolic.
    sets : tuple of str
        The parameter sets a name may start with.
    """
    fields: dict[str, list[str]] = {name: [] for name in sets}
    for item in symbolic:
        set_name, _, field = str(item).partition(".")
        if set_name not in fields or not field:
            raise ValueError(f"symbolic parameter {item!r} is not allowed: write "
                             f"'<set>.<field>' with a set in {list(sets)}")
        fields[set_name].append(field)
    return fields


def _build(c: PassengerCar, launch: str, v0: float, ratio0: float,
           symbolic: dict[str, list[str]], road: str) -> Model:
    """Engine -> launch device -> variator -> final drive -> wheel and vehicle, with the
    hydraulics actuating the variator and loading the engine (DESIGN.md section 4)."""
    eng = c.engine
    engine.check_symbolic_fields(tuple(symbolic["engine"]))
    asm = signals.assembly(f"cvt_powertrain_{launch}" + ("_dyno" if road == "dyno" else ""))
    p = {name: asm.parameters(getattr(c, name), symbolic[name], prefix=f"{name}.")
         for name in PARAMETER_SETS}

    # start: rolling at v0 without slip, engine at least at idle
    w_wheel0 = v0 / c.vehicle.wheel_radius
    w_sec0 = c.driveline.final_drive_ratio * w_wheel0
    # the primary turns with the wheels (no belt slip at the start; the dry clutch's disc
    # rests with the primary, the clutch slips against the idling engine)
    w_prim0 = ratio0 * w_sec0
    asm.shaft("engine_speed", start=max(w_prim0, eng.idle_speed))
    asm.shaft("primary_speed", start=w_prim0)
    if road == "dyno":
        asm.driven_shaft("wheel_speed", default=w_wheel0)
    else:
        asm.shaft("wheel_speed", start=w_wheel0)

    driveline.add_final_drive(asm, p["driveline"], p["driveline_loss"])  # secondary -> wheel
    engine.add_engine(asm, p["engine"],
                      initial_torque=-float(engine.motoring_torque(eng.idle_speed, eng)))
    if launch == "torque_converter":
        torque_converter.add_torque_converter(asm, p["torque_converter"],
                                              impeller="engine_speed", turbine="primary_speed")
    else:
        dry_clutch.add_dry_clutch(asm, p["clutch"], initial_disc_speed=w_prim0)
    hydraulics.add_hydraulics(asm, p["hydraulics"], initial_pressures=(1e5, 1e5),
                              default_command=1e5)
    var.add_variator(asm, p["variator"], initial_ratio=ratio0)
    if road == "vehicle":
        vehicle.add_vehicle(asm, p["vehicle"], p["driveline"], p["tyre"], p["brakes"],
                            p["road"], initial_speed=v0)
    return asm.build()


def energy_balance_terms(launch: str) -> dict[str, list[str]]:
    """Names of the powertrain's power outputs grouped for an energy balance.

    ``source``: engine brake power; ``losses``: every dissipation and the work against the road
    (grade work included: it raises potential energy); ``stored``: the stored-energy rates not
    in ``kinetic_energy``.  ``engine_power - sum(losses) - sum(stored) = d(kinetic_energy)/dt``.

    Parameters
    ----------
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the powertrain.
    """
    launch_terms = (["converter_loss", "lockup_loss"] if launch == "torque_converter"
                    else ["clutch_loss", "damper_loss"])
    losses = ["pump_power", *launch_terms, "variator_slip_loss", "variator_torque_loss",
              "final_drive_loss", "tyre_slip_loss", "brake_loss", "aerodynamic_loss",
              "rolling_loss", "grade_power"]
    stored = [] if launch == "torque_converter" else ["damper_spring_power"]
    return {"source": ["engine_power"], "losses": losses, "stored": stored}

