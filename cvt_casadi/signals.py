"""One vocabulary of physical signals: name, SI unit, nominal scale, description, bounds.

Every model the library builds (the components, the bench variator, the transient variator,
the Powertrain and every sub-assembly, the controllers) declares its signals by these names, so
a state, input or output means the same thing with the same unit in every model, in every
result, plot, linear model and optimisation problem.  :class:`~cvt_casadi.model.ModelBuilder`
takes this table as its ``vocabulary``: unit and description come from here, the nominal and
the bounds are the defaults (a model may narrow the bounds, e.g. the ratio limits of its own
geometry, or give another nominal where its operating range differs).

Conventions (DESIGN.md section 3): primary ``p`` = driver (engine side), secondary ``s`` =
driven (wheel side); geometric ratio ``i = R_s / R_p``; slip ``nu = 1 - i w_s / w_p``.  Units
are SI only (rad/s, m/s, N, N m, Pa, W, J, kg, s); rpm, km/h and bar exist only at the edges
(plots, CLI, reports), through :mod:`cvt_casadi.units`.

Generic names are reused by sub-assemblies: ``kinetic_energy`` is the kinetic energy of
whatever the model contains; ``input_torque``/``load_torque`` drive/load the primary/secondary
shaft of a variator bench.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping

from .assembly import Assembly
from .model import INTEGRAL_UNITS, ModelBuilder

INF = math.inf


@dataclasses.dataclass(frozen=True)
class SignalSpec:
    """A physical signal of the vocabulary.

    Attributes
    ----------
    name : str
        Signal name (unique in the vocabulary).
    unit : str
        SI unit (``"-"`` for dimensionless).
    nominal : float
        Typical magnitude [SI] (integrator and NLP scaling), > 0.
    description : str
        One-line meaning.
    bounds : tuple of float
        Physically admissible interval [SI] (``(-inf, inf)`` if physics gives none).
    """

    name: str
    unit: str
    nominal: float
    description: str
    bounds: tuple[float, float] = (-INF, INF)


_NONNEG = (0.0, INF)
_UNIT = (0.0, 1.0)
#: admissible shaft speed [rad/s]: 19 000 rpm either way, well above any passenger-car CVT
#: shaft (push-belt variators are rated to about 7000 rpm input; engines to 6000-8000 rpm), so
#: a state or operating point beyond it is a runaway, not a drive
_SHAFT = (-2000.0, 2000.0)

# (name, unit, nominal, description[, bounds]) -- grouped by component
_TABLE: tuple[tuple, ...] = (
    # -- shafts and speeds ------------------------------------------------------------------
    ("engine_speed", "rad/s", 300.0, "crankshaft speed w_e (with impeller or clutch housing)",
     _SHAFT),
    ("primary_speed", "rad/s", 300.0, "primary (driver) pulley speed w_p", _SHAFT),
    ("secondary_speed", "rad/s", 300.0, "secondary (driven) pulley speed w_s", _SHAFT),
    ("wheel_speed", "rad/s", 30.0, "driven wheel speed"),
    ("wheel_acceleration", "rad/s^2", 10.0, "d(wheel_speed)/dt (prediction models)"),
    ("vehicle_speed", "m/s", 20.0, "vehicle speed"),
    ("clutch_disc_speed", "rad/s", 300.0, "dry-clutch disc speed", _SHAFT),
    ("impeller_speed", "rad/s", 300.0, "torque-converter impeller speed (engine side)", _SHAFT),
    ("turbine_speed", "rad/s", 300.0, "torque-converter turbine speed (transmission side)", _SHAFT),
    ("clutch_engine_speed", "rad/s", 300.0, "flywheel (engine side) speed of the dry clutch"),
    ("clutch_transmission_speed", "rad/s", 300.0, "transmission input shaft speed"),
    ("source_speed", "rad/s", 300.0, "speed of the shaft a power source drives"),
    ("load_speed", "rad/s", 300.0, "speed of the shaft a brake loads"),
    ("kinetic_energy", "J", 1e5, "kinetic energy of every inertia in the model"),
    ("speed_ratio", "-", 1.0, "speed ratio i_w = w_p / w_s"),
    # -- engine (seeds 001, 004) --------------------------------------------------------------
    ("throttle", "-", 1.0, "throttle opening alpha", _UNIT),
    ("engine_torque", "N m", 100.0,
     "delivered brake torque T_e (seed 004 eq. 1, full-load clip and rev limiter applied)"),
    ("engine_torque_lagged", "N m", 100.0, "lag state: T_s after the dead time and the lag"),
    ("engine_fuel_cut_factor", "-", 1.0, "rev limiter: 1 fuelled, 0 fuel cut above max_speed"),
    ("engine_torque_delay_state", "N m", 100.0, "Pade(1,1) state of the dead time (seed 004)"),
    ("engine_torque_steady", "N m", 100.0, "steady torque T_s(alpha, w_e) of the map"),
    ("engine_torque_delayed", "N m", 100.0, "Pade(1,1) output: T_s after the dead time"),
    ("engine_full_load_torque", "N m", 100.0, "full-load torque at the current speed"),
    ("engine_load_fraction", "-", 1.0, "T_e / T_full(w_e)"),
    ("engine_load_torque", "N m", 100.0, "load torque on the crankshaft (engine alone)"),
    ("engine_power", "W", 3e4, "brake power T_e w_e"),
    ("engine_efficiency", "-", 0.3, "brake efficiency T_e w_e / (m_f LHV)"),
    ("fuel_rate", "kg/s", 1e-3, "fuel mass flow (Willans map)", _NONNEG),
    ("fuel_power", "W", 3e4, "fuel mass flow times the lower heating value"),
    ("bsfc", "kg/J", 7e-8, "brake-specific fuel consumption (power smoothed near zero)"),
    # -- torque converter and lock-up (seed 004) ----------------------------------------------
    ("lockup_command", "-", 1.0, "lock-up clutch apply command (0 open, 1 full)", _UNIT),
    ("converter_speed_ratio", "-", 1.0, "SR = w_turbine / w_impeller"),
    ("converter_torque_ratio", "-", 1.0, "TR = T_turbine / T_impeller"),
    ("converter_slip", "-", 1.0, "s = (w_i - w_t) / max(|w_i|, |w_t|)"),
    ("impeller_torque", "N m", 100.0, "hydrodynamic torque loading the impeller"),
    ("turbine_torque", "N m", 100.0, "hydrodynamic torque driving the turbine"),
    ("lockup_torque", "N m", 100.0, "lock-up clutch torque, impeller to turbine"),
    ("lockup_slip_speed", "rad/s", 10.0, "w_impeller - w_turbine"),
    ("converter_loss", "W", 3e3, "hydrodynamic loss T_i w_i - T_t w_t"),
    ("lockup_loss", "W", 3e3, "lock-up friction loss T_lu (w_i - w_t)"),
    ("impeller_drive_torque", "N m", 100.0, "torque driving the impeller (converter alone)"),
    ("turbine_load_torque", "N m", 100.0, "load on the turbine shaft (converter alone)"),
    # -- dry clutch with torsional damper (seed 001) ------------------------------------------
    ("clutch_command", "-", 1.0, "clutch clamp force, fraction of the maximum (1: closed)", _UNIT),
    ("damper_deflection", "rad", 0.05, "damper deflection theta_disc - theta_transmission"),
    ("clutch_torque", "N m", 100.0, "friction torque, engine to disc (load on the engine)"),
    ("clutch_damper_torque", "N m", 100.0, "damper torque driving the transmission input"),
    ("damper_spring_torque", "N m", 100.0, "elastic part of the damper torque"),
    ("damper_stiffness", "N m/rad", 1e3, "tangent stiffness k(theta_d)"),
    ("clutch_slip_speed", "rad/s", 10.0, "w_engine - w_disc"),
    ("clutch_normal_force", "N", 1e3, "clutch clamp force F_n", _NONNEG),
    ("clutch_loss", "W", 3e3, "clutch friction loss T_cl (w_e - w_disc)"),
    ("damper_loss", "W", 1e2, "damper dissipation"),
    ("damper_spring_power", "W", 1e3, "power into the damper springs (stored-energy rate)"),
    # -- hydraulics (seed 004) ----------------------------------------------------------------
    ("primary_pressure", "Pa", 1e6, "primary cylinder pressure", _NONNEG),
    ("secondary_pressure", "Pa", 1e6, "secondary cylinder pressure", _NONNEG),
    ("primary_pressure_command", "Pa", 1e6, "ratio control valve command (saturated by the valve)"),
    ("secondary_pressure_command", "Pa", 1e6,
     "clamping-force control valve command (saturated by the valve)"),
    ("line_pressure", "Pa", 1e6, "pump delivery pressure", _NONNEG),
    ("pump_torque", "N m", 5.0, "pump torque drawn from the engine"),
    ("pump_power", "W", 1e3, "mechanical pump power T_pump w_e"),
    ("pump_hydraulic_power", "W", 1e3, "p_line x delivered flow"),
    # -- variator (control-oriented; DESIGN.md section 4, seeds 001, 003, 004) ----------------
    ("ratio", "-", 1.0, "geometric ratio i = R_s / R_p", (0.0, INF)),
    # clamping forces are compressive (F >= 0, the physical bound); their actuator range is
    # HydraulicsParams.primary/secondary_force_limits (controllers.sampled.actuator_limits)
    ("primary_force", "N", 1e4, "primary clamping (axial) force F_p", _NONNEG),
    ("secondary_force", "N", 1e4, "secondary clamping (axial) force F_s", _NONNEG),
    ("input_torque", "N m", 100.0, "torque driving the primary shaft (variator bench)"),
    ("load_torque", "N m", 100.0, "load torque on the secondary shaft (variator bench)"),
    ("variator_slip", "-", 0.01, "nu = 1 - i w_s / w_p"),
    ("traction_coefficient", "-", 0.1,
     "lambda = T_p cos(beta) / (2 F_s R_p), Bonsen's form: sets the slip"),
    ("primary_traction_coefficient", "-", 0.1, "lambda_p = T_p cos(beta) / (2 F_p R_p)"),
    ("secondary_traction_coefficient", "-", 0.1, "lambda_s = T_p cos(beta) / (2 F_s R_p)"),
    ("primary_radius", "m", 0.05, "running radius R_p of the belt on the primary", _NONNEG),
    ("secondary_radius", "m", 0.05, "running radius R_s of the belt on the secondary", _NONNEG),
    ("primary_torque", "N m", 100.0, "belt torque on the primary pulley T_p"),
    ("secondary_torque", "N m", 100.0, "belt torque on the secondary pulley i T_p"),
    ("primary_torque_capacity", "N m", 100.0,
     "primary pulley capacity 2 mu F_p R_p / cos(beta) (primary shaft)"),
    ("secondary_torque_capacity", "N m", 100.0,
     "secondary pulley capacity 2 mu F_s R_p / cos(beta) (referred to the primary shaft)"),
    ("torque_capacity", "N m", 100.0,
     "binding capacity 2 mu min(F_p, F_s) R_p / cos(beta) (smooth min; primary shaft)"),
    ("primary_torque_ratio", "-", 1.0, "tau_p = T_p / primary_torque_capacity"),
    ("secondary_torque_ratio", "-", 1.0,
     "tau_s = T_p / secondary_torque_capacity (input of the thrust-ratio law)"),
    ("torque_ratio", "-", 1.0, "tau = T_p / torque_capacity: the weaker pulley binds"),
    ("thrust_ratio", "-", 1.0, "kappa: F_p / F_s that holds the ratio"),
    ("equilibrium_primary_force", "N", 1e4, "kappa F_s: primary force holding the ratio"),
    ("shift_rate", "1/s", 1.0, "d(ratio)/dt"),
    ("inertia_shift_rate", "1/s", 1.0,
     "shift rate the upstream inertia torque follows (quasi-static variator, lagged)",
     (-50.0, 50.0)),
    ("input_power", "W", 3e4, "T_in w_p (variator bench)"),
    ("output_power", "W", 3e4, "T_out w_s (variator bench)"),
    ("primary_loss_torque", "N m", 1.0, "variator loss torque against the primary shaft"),
    ("secondary_loss_torque", "N m", 1.0, "variator loss torque against the secondary shaft"),
    ("variator_input_power", "W", 3e4, "shaft power into the primary (T_p + T_loss,p) w_p"),
    ("variator_output_power", "W", 3e4,
     "shaft power out of the secondary (i T_p - T_loss,s) w_s"),
    ("variator_slip_loss", "W", 3e2, "belt slip loss T_p (w_p - i w_s)"),
    ("variator_torque_loss", "W", 3e2,
     "variator torque losses T_loss,p w_p + T_loss,s w_s (sliding, bearings, drag)"),
    ("traction_usage", "-", 0.5,
     "|lambda| / lambda_peak(i): share of the traction peak in use (1 = peak)", _NONNEG),
    ("primary_traction_usage", "-", 0.5,
     "|lambda_p| / lambda_peak(i): share of the traction peak in use at the primary", _NONNEG),
    ("slip_margin", "-", 0.5, "1 - |nu| / nu_peak(i): > 0 on the micro-slip branch"),
    ("variator_efficiency", "-", 1.0,
     "variator output / input power, all losses (input floored at 1 W)"),
    ("source_torque", "N m", 100.0, "torque of a constant-power source"),
    ("load_torque_out", "N m", 100.0, "brake torque c w of a viscous brake"),
    # -- final drive, wheels, tyre, road loads, brakes (seeds 001, 004) -----------------------
    ("wheel_drive_torque", "N m", 300.0, "drive torque at the driven wheels (vehicle alone)"),
    ("wheel_torque", "N m", 300.0, "final-drive output torque on the driven wheels"),
    ("wheel_power", "W", 3e4, "power delivered to the driven wheels"),
    ("final_drive_loss", "W", 3e2, "final drive and differential loss"),
    ("tyre_slip", "-", 0.01, "relaxation-length longitudinal slip state"),
    ("brake", "-", 1.0, "brake command, fraction of the maximum brake torque", _UNIT),
    ("grade", "rad", 0.05, "road grade angle, positive uphill", (-0.35, 0.35)),
    ("tractive_force", "N", 1e3, "longitudinal force of the driven tyres"),
    ("normal_load", "N", 1e4, "driven-axle normal load", _NONNEG),
    ("road_load", "N", 1e3, "aerodynamic drag + rolling resistance + grade force"),
    ("aerodynamic_drag", "N", 1e3, "aerodynamic drag force"),
    ("rolling_resistance", "N", 1e3, "rolling resistance force"),
    ("grade_force", "N", 1e3, "grade force m g sin(grade)"),
    ("front_brake_torque", "N m", 300.0, "brake torque on the driven (front) wheels"),
    ("rear_brake_force", "N", 1e3, "rear brake force on the body"),
    ("acceleration", "m/s^2", 1.0, "dv/dt"),
    ("slip_speed", "m/s", 0.1, "tyre slip speed w r - v"),
    ("tyre_slip_loss", "W", 1e3, "power into the tyre: slip loss plus elastic-energy rate"),
    ("brake_loss", "W", 3e4, "power dissipated in the brakes"),
    ("aerodynamic_loss", "W", 1e4, "aerodynamic drag power"),
    ("rolling_loss", "W", 1e3, "rolling resistance power"),
    ("grade_power", "W", 1e4, "power against the grade (potential-energy rate)"),
    ("tractive_power", "W", 3e4, "tractive force times vehicle speed"),
    ("road_load_power", "W", 3e4, "road load times vehicle speed"),
)

_CONTROL: tuple[tuple, ...] = (
    # -- controllers (controllers/) -----------------------------------------------------------
    ("primary_force_command", "N", 1e4, "primary clamping-force command"),
    ("secondary_force_command", "N", 1e4, "secondary clamping-force command"),
    ("clamping_torque_estimate", "N m", 100.0, "clamping: |torque| the forces are sized for"),
    ("secondary_force_schedule", "N", 1e4,
     "clamping: secondary force given over time (e.g. a cycle OCP's trajectory)"),
    ("primary_force_floor", "N", 1e4, "clamping: lowest primary force the ratio loop may ask"),
    ("reference_speed", "m/s", 20.0, "drive-cycle reference vehicle speed"),
    ("reference_acceleration", "m/s^2", 1.0, "drive-cycle reference acceleration"),
    ("speed_error_integral", "m", 1.0, "driver: integral of the speed error"),
    ("speed_error_square_integral", "m^2/s", 1.0,
     "time integral of the squared speed error (reference minus vehicle speed)"),
    ("force_demand", "N", 1e3, "driver: tractive force demand"),
    ("power_demand_filtered", "W", 1e4, "strategy: low-passed wheel power demand"),
    ("shift_rate_filtered", "1/s", 1.0, "clamping: low-passed shift-rate estimate"),
    ("secondary_force_held", "N", 1e4, "clamping: peak-hold of the secondary force request"),
    ("clamping_torque_held", "N m", 100.0, "clamping: peak-hold of the clamping torque"),
    ("launch_engaging", "-", 1.0,
     "clamping: share of the safety-factor law while the launch device engages (held)"),
    ("engine_speed_filtered", "rad/s", 100.0,
     "clamping: low-passed engine speed (for its derivative)"),
    ("secondary_speed_filtered", "rad/s", 100.0,
     "clamping: low-passed secondary speed (for its derivative)"),
    ("target_engine_speed", "rad/s", 300.0, "strategy: engine speed on the operating line"),
    ("target_ratio", "-", 1.0, "strategy: ratio target"),
    ("ratio_error", "-", 0.01, "ratio minus its target (clamping OCP: the ratio band)"),
    ("ratio_error_integral", "s", 1.0, "ratio controller: integral of the ratio error"),
    ("ratio_error_filtered", "-", 1.0, "fuzzy ratio controller: low-passed ratio error"),
    ("lockup_engaged", "-", 1.0, "lock-up logic: 1 while the clutch is commanded closed"),
    ("lockup_apply", "-", 1.0, "lock-up logic: apply pressure, fraction of full"),
    ("distance", "m", 1e5, "travelled distance"),
    ("fuel_mass", "kg", 1.0, "burnt fuel mass"),
    ("slip_energy", "J", 1e5, "time integral of variator_slip_loss"),
)

# Transient belt-element variator (seed 000, components/variator_transient.py); per pulley
# ``<side>_<quantity>`` with side ``primary`` (driver, pulley 1) or ``secondary`` (driven, 2).
_TRANSIENT_PER_PULLEY: tuple[tuple, ...] = (
    ("radial_speed", "m/s", 0.1, "radial belt speed r_dot (belt radial inertia)"),
    ("slip_parameter", "-", 1.0, "v: belt angular speed / pulley speed"),
    ("element_angle", "rad", 1.0, "angle theta of the tracked element on the wrap"),
    ("band_tension", "N", 1e4, "band tension T"),
    ("element_compression", "N", 1e4, "element compression Q"),
    ("actuator_force", "N", 1e4, "axial force at the sheave after the actuator lag"),
    ("wrap_angle", "rad", 1.0, "wrap angle alpha"),
    ("belt_speed", "m/s", 10.0, "belt speed r v w"),
    ("normal_force", "N", 1e4, "normal force dN per radian"),
    ("sliding_angle", "rad", 1.0, "sliding angle psi in [0, 2 pi)"),
    ("slope_angle", "rad", 1.0, "slope angle phi = atan(r_dot / (r v w))"),
    ("lambda_2", "-", 1.0, "lambda_2 coefficient of the radial balance"),
    ("friction_torque", "N m", 100.0, "friction torque of the wrap on the pulley"),
    ("belt_acceleration", "rad/s^2", 1.0, "d(v w)/dt with belt-pulley inertial coupling"),
    ("belt_acceleration_uncoupled", "rad/s^2", 1.0, "v dw/dt without inertial coupling"),
    ("tension_gradient", "N/rad", 1.0, "dT/dtheta"),
    ("compression_gradient", "N/rad", 1.0, "dQ/dtheta"),
    # belt closure (components/variator_belt.py)
    ("shift_speed", "-", 0.01, "w = R_dot / (omega R): shift speed per pulley surface speed"),
    ("wedge_centre", "rad", 1.0, "theta_c: centre of the Sattler wedge expansion"),
    ("tangential_slip", "-", 0.01, "u = (V - omega R) / (omega R) at the wrap entry"),
    ("entry_pull", "N", 1e4, "belt pull F = T - Q where the belt enters the wrap"),
    ("exit_pull", "N", 1e4, "belt pull F = T - Q where the belt leaves the wrap"),
    ("sliding_loss", "W", 1e3, "belt-pulley friction power on the wrap"),
    ("deformation_loss", "W", 1e2, "part of the sliding loss due to the pulley deformation"),
    ("deformation_torque", "N m", 1.0, "drag torque of the deformation sliding on the pulley"),
    ("min_pressure", "N", 1e4, "smallest normal force per radian on the wrap"),
    ("axial_force_demand", "N", 1e4, "axial force the wrap needs at the current state"),
)
_TRANSIENT: tuple[tuple, ...] = (
    ("belt_length", "m", 1.0, "belt pitch length from the radii"),
    ("forced_steady_state", "-", 1.0, "1 after a radius limit: radii frozen"),
    ("phase", "-", 1.0, "0 lag/stick, 1 shift, 2 forced steady state"),
    ("belt_speed", "m/s", 10.0, "belt speed V (belt closure: one speed for band and elements)"),
    ("band_tension", "N", 1e4, "uniform band tension T (belt closure)"),
    ("belt_tangential_acceleration", "m/s^2", 100.0, "dV/dt of the belt (belt closure)"),
    ("dissipated_power", "W", 1e3, "power dissipated by friction in the variator"),
    ("kinetic_energy_rate", "W", 1e3, "d/dt of the kinetic energy of pulleys and belt"),
    ("actuator_power", "W", 1e2, "power of the axial forces on the moving sheaves"),
    ("power_balance_residual", "W", 1e2,
     "input + actuator - output - dissipated power - d(kinetic energy)/dt"),
    *((f"{side}_{q}", unit, nominal, f"{side}: {text}")
      for side in ("primary", "secondary")
      for q, unit, nominal, text in _TRANSIENT_PER_PULLEY),
)


def _build(rows) -> dict[str, SignalSpec]:
    table: dict[str, SignalSpec] = {}
    for row in rows:
        spec = SignalSpec(*row)
        table[spec.name] = spec
    return table


#: the vocabulary: every signal name of the library's models -> its :class:`SignalSpec`
VOCABULARY: Mapping[str, SignalSpec] = _build((*_TABLE, *_CONTROL, *_TRANSIENT))



def _derived(name: str) -> SignalSpec | None:
    """Entries derived by rule from a base name (measurements, requests, integrals)."""
    if name.startswith("measured_"):
        base = lookup(name.removeprefix("measured_"))
        return base and dataclasses.replace(base, name=name,
                                            description=f"measured {base.description}")
    if name.endswith("_request"):
        stem = name.removesuffix("_request")
        base = lookup(stem) or lookup(f"{stem}_command")
        return base and dataclasses.replace(base, name=name,
                                            description=f"controller request: {base.description}")
    if name.endswith("_energy"):  # the time integral of a power (a loss or a flow) [J]
        stem = name.removesuffix("_energy")
        for candidate in (f"{stem}_loss", f"{stem}_power", stem):
            base = lookup(candidate)
            if base is not None and base.unit == "W":
                return SignalSpec(name, INTEGRAL_UNITS["W"], 1e5,
                                  f"time integral of {base.name}")
    return None


def lookup(name: str) -> SignalSpec | None:
    """The vocabulary entry of ``name`` (also the derived ``measured_*``, ``*_request``
    and ``*_energy`` names), or None.

    Parameters
    ----------
    name : str
        Signal name.
    """
    return VOCABULARY.get(name) or _derived(name)


def spec(name: str) -> SignalSpec:
    """The vocabulary entry of ``name``; the error suggests close names.

    Parameters
    ----------
    name : str
        Signal name.
    """
    found = lookup(name)
    if found is None:
        close = difflib.get_close_matches(name, list(VOCABULARY), n=5)
        raise KeyError(f"'{name}' is not in the signal vocabulary (cvt_casadi.signals); "
                       f"close names: {close}")
    return found



def model_builder(name: str, symbol_type: str = "SX") -> ModelBuilder:
    """A :class:`~cvt_casadi.model.ModelBuilder` that declares signals from this vocabulary.

    Parameters
    ----------
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    """
    return ModelBuilder(name, symbol_type, vocabulary=lookup)


def assembly(name: str, symbol_type: str = "SX") -> Assembly:
    """An :class:`~cvt_casadi.assembly.Assembly` that declares signals from this vocabulary.

    Parameters
    ----------
    name : str
        Assembly (model) name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    """
    return Assembly(name, symbol_type, vocabulary=lookup)
