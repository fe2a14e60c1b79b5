"""Baseline closed loop: driver, OOL ratio strategy, PI ratio control, clamping, lock-up.

Everything is symbolic: the controller is a :class:`~cvt_casadi.model.Model` composed with the
plant (:class:`~cvt_casadi.powertrain.Powertrain`), so a whole drive cycle is one integrator
run.  The controller reads plant signals (``measured_*`` inputs) and writes the plant's command
inputs; it uses only the components' formulas (engine map inverse, thrust ratio, clamping law,
converter curves), never a re-typed copy of the physics.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi import cycles as cycle_data
from cvt_casadi import signals
from cvt_casadi._math import smooth_abs, smooth_clamp, smooth_max, smooth_step
from cvt_casadi.components import engine, hydraulics, torque_converter
from cvt_casadi.components import variator as var
from cvt_casadi.components.operating_line import ool_speed_function
from cvt_casadi.model import Model, ParameterView, compose, numeric_parameters
from cvt_casadi.parameters import Parameters, quantity
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.prediction import upstream_inertia
from cvt_casadi.results import SimResult
from cvt_casadi.simulate import TimeSeries, simulate
from cvt_casadi.units import RPM

from .clamping import (
    ClampingSettings,
    clamping_torque,
    primary_force_floor,
    secondary_force_command,
)
from .driver import DriverGains, force_demand
from .fuzzy import FuzzyRatioSettings
from .lean_clamping import (
    OptimalClampingLoop,
    engagement_share,
    lean_torque_estimates,
    optimal_secondary_force,
    peak_hold,
)
from .lockup import LockupSettings, add_lockup_logic
from .optimal_clamping import OptimalClampingSettings
from .pi import (
    RatioPIGains,
    equilibrium_force,
    primary_force_command,
    primary_radius,
    proportional_force_gain,
    torque_ratio,
)
from .strategies import StrategySettings, target_engine_speed, target_ratio


@dataclasses.dataclass(frozen=True)
class EngineControlSettings(Parameters):
    """Torque-based engine control, idle governor and dry-clutch launch."""

    drivetrain_efficiency: float = quantity("-", low=0.1, high=1.0, default=0.9,
                                            description="assumed for the torque demand")
    idle_speed_gain: float = quantity("s/rad", low=0.0, low_inclusive=True, default=0.02,
                                      description="idle governor throttle per rad/s")
    idle_throttle: float = quantity("-", low=0.0, high=0.5, low_inclusive=True, default=0.02,
                                    description="idle governor feedforward")
    throttle_width: float = quantity("-", low=0.0, high=0.1, default=0.01,
                                     description="smoothing of the throttle limits")
    launch_speed: float = quantity("rad/s", low=0.0, default=1100 * RPM,
                                   description="dry clutch: engine speed at half engagement")
    launch_width: float = quantity("rad/s", low=0.0, default=150 * RPM,
                                   description="dry clutch: engagement speed band")


RATIO_LAWS = ("pi", "fuzzy", "lqr")
#: clamping strategies: the safety factor (:mod:`controllers.clamping`), the minimal-loss
#: map (:mod:`controllers.clamping_map`) with the inertia-torque feedforward and the slip
#: feedback, or a secondary force schedule given as the input ``secondary_force_schedule``
#: (e.g. a cycle OCP's trajectory, :mod:`controllers.clamping_ocp`)
CLAMPING_STRATEGIES = ("safety_factor", "optimal", "schedule")


#: setting groups of :class:`BaselineSettings` whose fields may be symbolic parameters
SYMBOLIC_SETTINGS = ("strategy", "clamping")


#: plant signals the baseline controller reads (as inputs ``measured_<name>``)
MEASURED = ("vehicle_speed", "engine_speed", "primary_speed", "secondary_speed", "ratio",
            "engine_torque", "primary_force", "secondary_force", "pump_torque")


@dataclasses.dataclass(frozen=True)
class BaselineSettings:
    """All settings of the baseline controller (defaults are tuned for the seed 004 car).

    ``ratio_law`` picks the ratio controller: ``"pi"`` (:mod:`controllers.pi`), ``"fuzzy"``
    (seed 004's fuzzy controller, :mod:`controllers.fuzzy`, on the error and its filtered
    rate) or ``"lqr"`` (the ratio and integral gains of a continuous LQR designed on the
    variator at 10 kW (:func:`controllers.sampled.design_lqr`), scheduled over the ratio and
    scaled with the primary speed like the PI).

    Parameters
    ----------
    ratio_law : {"pi", "fuzzy", "lqr"}
        Ratio controller.
    driver : DriverGains
        Gains of the driver model.
    strategy : StrategySettings
        Target-ratio strategy (optimal operating line).
    ratio : RatioPIGains
        Gains of the PI ratio controller.
    clamping : ClampingSettings
        Safety-factor clamping.
    lockup : LockupSettings
        Lock-up logic thresholds.
    engine : EngineControlSettings
        Engine torque control settings.
    fuzzy : FuzzyRatioSettings
        Fuzzy ratio controller (``ratio_law="fuzzy"``).
    fuzzy_force_span : float
        Primary-force span of the fuzzy output [N].
    fuzzy_rate_filter : float
        Time constant of the error-rate filter [s].
    lqr_schedule : tuple of float
        Design ratios of the scheduled LQR [-].
    clamping_strategy : str
        One of :data:`CLAMPING_STRATEGIES`.
    optimal_clamping : OptimalClampingSettings
        Margin of the minimal-loss map (``"optimal"``) and of the primary floor
        (``"optimal"``, ``"schedule"``).
    optimal_loop : OptimalClampingLoop
        The causal minimal-loss strategy's settings.
    symbolic : tuple of str
        Settings kept as symbolic parameters of the controller Model, named ``"<set>.<field>"``
        with a set of :data:`SYMBOLIC_SETTINGS` (e.g. ``("clamping.safety_factor",)``); plant
        parameters held symbolic by the Powertrain are followed by the controller's estimates.
    """

    ratio_law: str = "pi"
    driver: DriverGains = dataclasses.field(default_factory=DriverGains)
    strategy: StrategySettings = dataclasses.field(default_factory=StrategySettings)
    ratio: RatioPIGains = dataclasses.field(default_factory=RatioPIGains)
    clamping: ClampingSettings = dataclasses.field(default_factory=ClampingSettings)
    lockup: LockupSettings = dataclasses.field(default_factory=LockupSettings)
    engine: EngineControlSettings = dataclasses.field(default_factory=EngineControlSettings)
    fuzzy: FuzzyRatioSettings = dataclasses.field(default_factory=FuzzyRatioSettings)
    fuzzy_force_span: float = 6e3  #: N: primary-force span of the fuzzy output
    fuzzy_rate_filter: float = 0.05  #: s: time constant of the error-rate filter
    lqr_schedule: tuple[float, ...] = (0.5, 0.8, 1.2, 1.7, 2.3)  #: design ratios
    #: one of :data:`CLAMPING_STRATEGIES`
    clamping_strategy: str = "safety_factor"
    #: margin of the minimal-loss map ("optimal") and of the primary floor ("optimal",
    #: "schedule")
    optimal_clamping: OptimalClampingSettings = dataclasses.field(
        default_factory=OptimalClampingSettings)
    optimal_loop: OptimalClampingLoop = dataclasses.field(default_factory=OptimalClampingLoop)
    #: settings kept as symbolic parameters of the controller Model, named
    #: ``"<set>.<field>"`` with a set of :data:`SYMBOLIC_SETTINGS` (e.g.
    #: ``("clamping.safety_factor", "strategy.power_margin")``): simulations and sensitivities
    #: vary them without rebuilding.  A plant parameter (a set of
    #: :data:`cvt_casadi.powertrain.PARAMETER_SETS`, e.g. ``"driveline.final_drive_ratio"``)
    #: that the Powertrain holds symbolic makes the controller's own knowledge of it (its
    #: feedforward, torque and inertia estimates) follow the plant's parameter in
    #: :func:`baseline_closed_loop`.  The default () keeps every setting a number and the
    #: controller on the numeric car.
    symbolic: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from cvt_casadi.powertrain import PARAMETER_SETS, split_symbolic

        split_symbolic(tuple(self.symbolic), SYMBOLIC_SETTINGS + PARAMETER_SETS)
        if self.ratio_law not in RATIO_LAWS:
            raise ValueError(f"BaselineSettings.ratio_law = {self.ratio_law!r} is not allowed: "
                             f"must be one of {list(RATIO_LAWS)}")
        if self.clamping_strategy not in CLAMPING_STRATEGIES:
            raise ValueError(f"BaselineSettings.clamping_strategy = "
                             f"{self.clamping_strategy!r} is not allowed: must be one of "
                             f"{list(CLAMPING_STRATEGIES)}")


def _lqr_ratio_gains(variator: Any, schedule: tuple[float, ...]) -> tuple:
    """Ratio and integral force gains of continuous LQR designs, and their primary speeds."""
    from cvt_casadi.scenarios import variator_on_power_source

    from .sampled import design_lqr

    plant = variator_on_power_source(variator)
    k_ratio, k_int, speeds = [], [], []
    for r in schedule:
        d = design_lqr(plant, r, None, fixed={"secondary_force": 1.2e4})
        k_ratio.append(d.gain[0, plant.index("ratio", "state")])
        k_int.append(d.gain[0, -1])
        speeds.append(d.op.x["primary_speed"])
    return np.array(k_ratio), np.array(k_int), np.array(speeds)


def _clip01(x: Any, width: float) -> Any:
    return smooth_clamp(x, 0.0, 1.0, width)


def _symbolic_settings(b: Any, s: BaselineSettings) -> BaselineSettings:
    """``s`` with the groups named in ``s.symbolic`` replaced by parameter views of ``b``
    (parameters ``"<set>.<field>"``, their ranges from the field declarations)."""
    from cvt_casadi.powertrain import split_symbolic

    names = tuple(n for n in s.symbolic if n.partition(".")[0] in SYMBOLIC_SETTINGS)
    fields = split_symbolic(names, SYMBOLIC_SETTINGS)
    views = {group: b.parameters_from(getattr(s, group), chosen, prefix=f"{group}.")
             for group, chosen in fields.items() if chosen}
    return dataclasses.replace(s, **views) if views else s


#: prefix of the controller's parameters that copy plant parameters (tied in the closed loop)
KNOWLEDGE_PREFIX = "controller."


class _CarKnowledge:
    """The car as the controller sees it: parameter views of ``b`` for the plant fields
    named in ``symbolic`` (parameters ``"controller.<set>.<field>"``), numbers otherwise."""

    def __init__(self, b: Any, car: Any, symbolic: tuple[str, ...]):
        from cvt_casadi.powertrain import PARAMETER_SETS, split_symbolic

        names = tuple(n for n in symbolic if n.partition(".")[0] in PARAMETER_SETS)
        self._car = car
        self._views = {group: b.parameters_from(getattr(car, group), fields,
                                                prefix=f"{KNOWLEDGE_PREFIX}{group}.")
                       for group, fields in split_symbolic(names).items() if fields}

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return self._views[name] if name in self._views else getattr(self._car, name)


def _replace_setting(settings: Any, **changes: float) -> Any:
    """``dataclasses.replace`` of a settings group that may be a ParameterView: the changed
    fields become numbers, the other symbolic fields stay symbols."""
    if not isinstance(settings, ParameterView):
        return dataclasses.replace(settings, **changes)
    numeric = dataclasses.replace(numeric_parameters(settings), **changes)
    return ParameterView(numeric, {k: v for k, v in settings._symbols.items()
                                   if k not in changes})


def baseline_controller(powertrain: Powertrain, settings: BaselineSettings | None = None
                        ) -> Model:
    """The baseline controller as a Model (inputs: references and ``measured_*`` signals).

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    settings : BaselineSettings, optional
        Settings of the controller (default ``BaselineSettings()``).
    """
    s = settings or BaselineSettings()
    c, launch = powertrain.params, powertrain.launch
    vpar, hyd, eng = c.variator, c.hydraulics, c.engine
    b = signals.model_builder(f"baseline_controller_{launch}")
    s = _symbolic_settings(b, s)
    if any(n.partition(".")[0] not in SYMBOLIC_SETTINGS for n in s.symbolic):
        c = _CarKnowledge(b, c, s.symbolic)
        vpar, hyd, eng = c.variator, c.hydraulics, c.engine
    v_ref = b.input("reference_speed")
    a_ref = b.input("reference_acceleration")
    meas = {n: b.input(f"measured_{n}") for n in MEASURED}
    v, w_e, w_p = meas["vehicle_speed"], meas["engine_speed"], meas["primary_speed"]
    w_s, ratio, t_e = meas["secondary_speed"], meas["ratio"], meas["engine_torque"]

    # driver (PI + feedforward) with a clamped integrator (anti-windup)
    e_int = b.state("speed_error_integral", "m", nominal=1.0)
    limit = s.driver.integral_limit
    error = v_ref - v
    # stop integrating once |e_int| passes 0.9 limit in the direction of the error; the
    # smooth sign keeps the full integration rate near zero error
    error_sign = error / smooth_abs(error, 0.01)
    b.ode("speed_error_integral",
          error * (1.0 - smooth_step(e_int * error_sign - 0.9 * limit, 0.02 * limit)))
    f_dem = force_demand(v_ref, a_ref, v, e_int, c, s.driver)

    # launch-device torque multiplication seen by the controller, and the share of the
    # engine-side inertia coupled to the primary shaft (lock-up or clutch engagement)
    if launch == "torque_converter":
        sr = torque_converter.speed_ratio(w_e, w_p, c.torque_converter)
        tr = torque_converter.torque_ratio(sr, c.torque_converter)
        engaged = add_lockup_logic(b, sr, v, s.lockup)
        b.output("lockup_request", engaged, "-")
        multiplication = tr + engaged * (1.0 - tr)
    else:
        engaged = smooth_step(w_e - s.engine.launch_speed, s.engine.launch_width / 4.0)
        b.output("clutch_request", engaged, "-")
        multiplication = 1.0
    inertia_up = upstream_inertia(c, launch, engaged)

    # engine torque demand -> throttle (inverse torque map), idle governor
    i0, r_w = c.driveline.final_drive_ratio, c.vehicle.wheel_radius
    drive = s.engine.drivetrain_efficiency * i0 * ratio * multiplication
    t_dem = f_dem * r_w / drive + meas["pump_torque"]
    # the inverse map is defined between the motoring and the full-load torque: clip first
    t_low = engine.motoring_torque(w_e, eng) + 0.5
    t_high = engine.full_load_torque(w_e, eng) - 0.5
    t_dem = smooth_clamp(t_dem, t_low, t_high, 1.0)
    th_torque = engine.throttle_for_torque(t_dem, w_e, eng)
    th_idle = s.engine.idle_throttle + s.engine.idle_speed_gain * (eng.idle_speed - w_e)
    width = s.engine.throttle_width
    throttle = _clip01(smooth_max(th_torque, th_idle, width), width)
    brake = _clip01(-f_dem * r_w / c.brakes.max_brake_torque, width)
    b.output("throttle_request", throttle, "-")
    b.output("brake_request", brake, "-")
    b.output("force_demand", f_dem, "N", nominal=1e3)

    # ratio strategy (OOL) and PI ratio control on the primary force
    # the OOL target speed is steep near full load: follow a low-passed power demand so
    # small driver corrections do not swing the engine speed (and the ratio) back and forth
    power = b.state("power_demand_filtered", "W", nominal=1e4,
                    description="low-passed wheel power demand")
    b.ode("power_demand_filtered", (f_dem * v - power) / s.strategy.power_filter_time)
    w_target = target_engine_speed(power, ool_speed_function(eng), s.strategy)
    i_target = target_ratio(w_target, w_s, vpar.ratio_limits, s.strategy)
    t_prim = t_e * multiplication
    f_p, f_s = meas["primary_force"], meas["secondary_force"]
    r_p = primary_radius(ratio, vpar)  # once: every formula below takes it
    tau_est = torque_ratio(t_prim, f_s, r_p, vpar)
    f_eq = equilibrium_force(ratio, tau_est, f_s, vpar)
    kappa = f_eq / f_s

    # clamping torque: engine torque after the launch device plus the inertia torque of the
    # upstream shafts, -J_in dw_p/dt with dw_p/dt = w_s di/dt + i dw_s/dt (no slip); di/dt
    # from the variator's shift law at the measured forces, dw_s/dt from the reference
    # acceleration
    shift_estimate = var.shift_rate(ratio, w_p, f_p, f_s, tau_est, vpar)
    dw_p = shift_estimate * w_s + ratio * a_ref * i0 / r_w
    t_safe = clamping_torque(t_prim, inertia_up, dw_p, s.clamping)
    t_clamp, engaging = t_safe, 0.0
    if s.clamping_strategy != "safety_factor":  # engine-shaft balance, measured speeds
        lean_torques = lean_torque_estimates(b, powertrain, s.optimal_loop, meas,
                                             multiplication, shift_estimate,
                                             engine.steady_torque(throttle, w_e, eng))
        width = s.clamping.torque_width
        t_clamp = smooth_abs(lean_torques[0], width)
        for other in lean_torques[1:]:
            t_clamp = smooth_max(t_clamp, smooth_abs(other, width), width)
    if s.clamping_strategy == "optimal":  # a share of the safety-factor law while engaging
        engaging = engagement_share(b, s.optimal_loop, engaged, w_e, w_p)
        t_clamp = peak_hold(b, "clamping_torque_held", t_clamp, "N m", 100.0, s.optimal_loop)
    b.output("clamping_torque_estimate", t_clamp, "N m", nominal=100.0)

    # primary floor: its own capacity requirement, never below the centrifugal force
    f_p_centrifugal = hydraulics.clamping_force(0.0, hyd.primary_piston_area,
                                                hyd.primary_centrifugal_coefficient, w_p, 0.0)
    floor_law = s.clamping
    if s.clamping_strategy != "safety_factor":  # the margin's requirement, no floors
        floor_law = _replace_setting(
            s.clamping, safety_factor=s.optimal_clamping.margin, min_force=0.0,
            primary_min_force=s.optimal_loop.primary_reserve)
    f_p_floor = primary_force_floor(t_clamp, r_p, vpar, floor_law, f_p_centrifugal)
    if s.clamping_strategy == "optimal":
        f_p_floor = smooth_max(f_p_floor, engaging * primary_force_floor(
            t_safe, r_p, vpar, s.clamping, f_p_centrifugal), 200.0)
    error = i_target - ratio
    if s.ratio_law == "fuzzy":
        from .fuzzy import fuzzy_function

        e_filt = b.state("ratio_error_filtered", "-", description="low-passed ratio error")
        rate = (error - e_filt) / s.fuzzy_rate_filter
        b.ode("ratio_error_filtered", rate)
        f_p_cmd = f_eq - s.fuzzy_force_span * fuzzy_function(s.fuzzy)(error, rate)
    else:
        r_int = b.state("ratio_error_integral", "s", nominal=1.0)
        if s.ratio_law == "pi":
            k_force = proportional_force_gain(
                w_p, vpar, s.ratio, ratio=ratio, primary_force=f_eq,
                secondary_force=f_s, torque_ratio=tau_est)
            f_p_cmd = primary_force_command(i_target, ratio, r_int, f_eq, k_force, s.ratio)
        else:  # lqr: LQR ratio and integral gains, scheduled over ratio and primary speed
            k_r, k_i, w_design = _lqr_ratio_gains(vpar, s.lqr_schedule)
            grid = [list(s.lqr_schedule)]
            scale = cs.interpolant("w_design", "linear", grid, w_design)(ratio) / smooth_abs(
                w_p, s.ratio.speed_floor)
            k_force = cs.interpolant("k_ratio", "linear", grid, k_r)(ratio) * scale
            k_int = cs.interpolant("k_int", "linear", grid, k_i)(ratio) * scale
            f_p_cmd = f_eq + k_force * error + k_int * r_int  # u = u_eq - K (x - x_ref)
            k_force = -k_force
        floored = smooth_max(f_p_cmd, f_p_floor, 200.0)
        p_sat_force = hydraulics.clamping_force(
            hydraulics.saturated_command(hydraulics.pressure_for_force(
                floored, hyd.primary_piston_area, hyd.primary_centrifugal_coefficient, w_p,
                0.0), hyd), hyd.primary_piston_area, hyd.primary_centrifugal_coefficient, w_p,
            0.0)
        # back-calculation anti-windup: the force the valve cannot deliver or the floor does
        # not allow, in ratio units (divided by the proportional gain), pulls the integral back
        unmet = (p_sat_force - f_p_cmd) / k_force
        b.ode("ratio_error_integral", error - s.ratio.anti_windup * unmet)
    f_p_out = smooth_max(f_p_cmd, f_p_floor, 200.0)
    p_p_cmd = hydraulics.pressure_for_force(f_p_out, hyd.primary_piston_area,
                                            hyd.primary_centrifugal_coefficient, w_p, 0.0)
    b.output("target_engine_speed", w_target, "rad/s", nominal=300.0)
    b.output("target_ratio", i_target, "-")
    b.output("primary_force_floor", f_p_floor, "N", nominal=1e4)
    b.output("primary_force_request", f_p_out, "N", nominal=1e4)
    b.output("primary_pressure_request", p_p_cmd, "Pa", nominal=1e6)

    # secondary: sized for the weaker pulley (min(1, kappa)) on the clamping torque
    # downshift assist: where the ratio loop asks for less primary force than the floor,
    # raise the secondary force so that kappa F_s - F_p keeps the requested imbalance
    f_s_shift = (f_p_floor + (f_eq - f_p_cmd)) / kappa
    if s.clamping_strategy == "safety_factor":
        f_s_safe = secondary_force_command(t_clamp, r_p, vpar, s.clamping, kappa)
    elif s.clamping_strategy == "optimal":
        f_s_safe = smooth_max(peak_hold(
            b, "secondary_force_held",
            optimal_secondary_force(powertrain, s.optimal_clamping, s.optimal_loop,
                                    *lean_torques, ratio, w_p, w_s, f_p, f_s),
            "N", 1e4, s.optimal_loop),
            engaging * secondary_force_command(t_safe, r_p, vpar, s.clamping, kappa), 200.0)
    else:
        f_s_safe = b.input("secondary_force_schedule", default=1e4)
    f_s_cmd = smooth_max(f_s_safe, f_s_shift, 200.0)
    b.output("secondary_force_request", f_s_cmd, "N", nominal=1e4)
    b.output("secondary_pressure_request",
             hydraulics.pressure_for_force(f_s_cmd, hyd.secondary_piston_area,
                                           hyd.secondary_centrifugal_coefficient, w_s,
                                           hyd.secondary_spring_force), "Pa", nominal=1e6)
    return b.build()


#: plant inputs the baseline leaves to an external sampled controller (``external_pressure``)
PRESSURE_COMMANDS = ("primary_pressure_command", "secondary_pressure_command")


def baseline_closed_loop(powertrain: Powertrain, settings: BaselineSettings | None = None,
                         *, external_pressure: bool = False) -> Model:
    """Plant and baseline controller composed into one Model (inputs: references, grade).

    Parameters
    ----------
    powertrain : Powertrain
        The plant.
    settings : BaselineSettings, optional
        Baseline controller settings.
    external_pressure : bool
        False: the baseline drives the valves (``primary_pressure_command`` and
        ``secondary_pressure_command`` follow its ``*_pressure_request`` outputs).  True: the
        two commands stay free inputs for an external sampled controller
        (:func:`run_cycle_sampled`); driver, strategy, lock-up, throttle and brake stay
        inside, and the baseline's ``primary_pressure_request``,
        ``secondary_pressure_request``, ``target_ratio``, ``target_engine_speed`` and
        ``clamping_torque_estimate`` stay outputs it can measure (and fall back to).
    """
    if not isinstance(external_pressure, bool):
        raise ValueError(f"external_pressure = {external_pressure!r} is not allowed: must be "
                         "True or False")
    controller = baseline_controller(powertrain, settings)
    known = [n for n in (settings.symbolic if settings else ())
             if n.partition(".")[0] not in SYMBOLIC_SETTINGS]
    missing = [n for n in known if n not in powertrain.model.names("parameter")]
    if missing:
        raise ValueError(f"BaselineSettings.symbolic names plant parameters {missing} that the "
                         f"Powertrain does not hold symbolic (its symbolic = "
                         f"{list(powertrain.symbolic)}): build it with symbolic=(...) too")
    connections = {f"measured_{n}": n for n in MEASURED}
    connections.update(throttle="throttle_request", brake="brake_request")
    if not external_pressure:
        connections.update(primary_pressure_command="primary_pressure_request",
                           secondary_pressure_command="secondary_pressure_request")
    if powertrain.launch == "torque_converter":
        connections["lockup_command"] = "lockup_request"
    else:
        connections["clutch_command"] = "clutch_request"
    loop = compose(f"closed_loop_{powertrain.launch}", [powertrain.model, controller],
                   connections)
    if not known:
        return loop
    from cvt_casadi.sensitivity import tie_parameters

    return tie_parameters(loop, {f"{KNOWLEDGE_PREFIX}{n}": n for n in known})


def closed_loop_with_kpis(powertrain: Powertrain, settings: BaselineSettings | None = None,
                          *, external_pressure: bool = False) -> Model:
    """:func:`baseline_closed_loop` with the integrals the KPIs and energy balance use.

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    settings : BaselineSettings, optional
        Settings of the controller (default ``BaselineSettings()``).
    external_pressure : bool
        Leave the pressure commands as inputs (for an external sampled controller).
    """
    from .kpi import with_kpi_integrals

    return with_kpi_integrals(
        baseline_closed_loop(powertrain, settings, external_pressure=external_pressure),
        powertrain.launch)


def reference_inputs(cycle: cycle_data.DriveCycle) -> dict[str, TimeSeries]:
    """Reference speed and acceleration of a cycle as continuous piecewise-linear series.

    The acceleration is the central-difference derivative at the samples, linear between them
    (continuous, so the integrator never restarts on it).

    Parameters
    ----------
    cycle : DriveCycle
        The drive cycle.
    """
    return {"reference_speed": TimeSeries(cycle.time, cycle.speed),
            "reference_acceleration": TimeSeries(cycle.time,
                                                 np.gradient(cycle.speed, cycle.time))}


def run_cycle(powertrain: Powertrain, cycle: cycle_data.DriveCycle | str, *,
              settings: BaselineSettings | None = None, output_step: float = 1.0,
              rtol: float = 1e-5, atol: float = 1e-5, grade: Any = 0.0,
              model: Model | None = None, progress: Any = None,
              inputs: dict[str, Any] | None = None) -> SimResult:
    """Simulate the baseline closed loop over a drive cycle in one integrator run.

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its initial state: standing, engine at idle).
    cycle : DriveCycle or str
        A cycle or the name of a packaged one (``cvt_casadi.cycles.names()``).  A trace beyond
        the car's speed or power envelope is simulated after a
        :class:`~controllers.feasibility.CycleFeasibilityWarning` that says where.
    output_step : float
        Output grid step [s].
    grade : float or TimeSeries
        Road grade [rad].
    model : Model, optional
        A prebuilt closed loop (default: :func:`baseline_closed_loop` with the KPI integrals
        of :func:`controllers.kpi.with_kpi_integrals`); build it once to reuse across runs.
    progress : callable, optional
        ``progress(t_reached, t_end)``, called by :func:`cvt_casadi.simulate` between its
        integrator calls (None: silent).
    inputs : dict, optional
        Further inputs of the closed loop by name (numbers or TimeSeries), e.g.
        ``secondary_force_schedule`` with ``clamping_strategy="schedule"``.
    settings : BaselineSettings, optional
        Settings of the controller (default ``BaselineSettings()``).
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.
    """
    import warnings

    from .feasibility import CycleFeasibilityWarning, check_cycle

    if isinstance(cycle, str):
        cycle = cycle_data.load(cycle)
    if not output_step > 0:
        raise ValueError(f"output_step = {output_step!r} s is out of range: must be > 0")
    for message in check_cycle(powertrain.params, cycle, powertrain.launch):
        warnings.warn(message, CycleFeasibilityWarning, stacklevel=2)
    model = model or closed_loop_with_kpis(powertrain, settings)
    n = round(cycle.duration / output_step)
    t = np.linspace(cycle.time[0], cycle.time[0] + n * output_step, n + 1)
    given = dict(reference_inputs(cycle), grade=grade)
    clash = sorted(set(given) & set(inputs or {}))
    if clash:
        raise ValueError(f"inputs {clash} are set by run_cycle (the cycle's reference and "
                         "grade=); pass the grade as grade=")
    res = simulate(model, t, inputs={**given, **(inputs or {})}, rtol=rtol, atol=atol,
                   progress=progress)
    res.cycle = cycle
    return res


def run_cycle_sampled(powertrain: Powertrain, cycle: cycle_data.DriveCycle | str,
                      controller: Any, *, settings: BaselineSettings | None = None,
                      output_step: float | None = None, rtol: float = 1e-5, atol: float = 1e-5,
                      noise_std: Any = None, delay_steps: int = 0, progress: Any = None,
                      model: Model | None = None, grade: Any = 0.0) -> SimResult:
    """The drive cycle with the valves driven by an external sampled controller.

    The plant is :func:`closed_loop_with_kpis` with ``external_pressure=True`` (driver,
    strategy, lock-up, throttle and brake continuous inside); ``controller`` (a
    :class:`~controllers.sampled.stepwise.SampledController` actuating
    ``primary_pressure_command`` and ``secondary_pressure_command``) runs at its ``dt`` by
    :func:`~controllers.sampled.stepwise.run_stepwise`.  The cycle's reference speed and
    acceleration are exogenous inputs (sampled at the sample times, held over each sample);
    the controller's preview is the reference speed (name ``"reference_speed"``) at
    ``t + j dt``.  Before its first (delayed) command arrives the valves get the baseline's
    requests at the initial state.

    Parameters
    ----------
    powertrain : Powertrain
        The plant (standing, engine at idle).  Parameter mismatch: pass a Powertrain built
        with other parameters than the controller's design.
    cycle : DriveCycle or str
        A cycle or the name of a packaged one (re-based to start at t = 0 for the run; the
        result's times are the cycle's).
    controller : SampledController
        The valve controller.
    settings : BaselineSettings, optional
        Settings of the baseline (driver, strategy, ...).
    noise_std, delay_steps, progress
        As :func:`~controllers.sampled.stepwise.run_stepwise`.
    model : Model, optional
        A prebuilt plant (``closed_loop_with_kpis(..., external_pressure=True)``).
    grade : float or TimeSeries
        Road grade [rad] (an exogenous input, sampled at the sample times).
    output_step : float, optional
        Keep every ``output_step / dt``-th sample [s] (a whole multiple of ``dt``); None: all.
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.

    Returns
    -------
    SimResult
        As :func:`~controllers.sampled.stepwise.run_stepwise` (``res.meta`` with the
        controller timing), with the KPI integrals, so :func:`controllers.kpi.cycle_kpis`
        works on it; ``res.cycle`` is the cycle.
    """
    import warnings

    from .feasibility import CycleFeasibilityWarning, check_cycle
    from .sampled.stepwise import run_stepwise

    if isinstance(cycle, str):
        cycle = cycle_data.load(cycle)
    dt = float(controller.dt)
    keep = 1
    if output_step is not None:
        ratio = output_step / dt if output_step > 0 else math.nan
        if not (math.isfinite(ratio) and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"output_step = {output_step!r} s is out of range: must be a "
                             f"whole multiple of the controller's dt = {dt:g} s")
        keep = round(ratio)
    missing = [n for n in PRESSURE_COMMANDS if n not in controller.actuated]
    if missing:
        raise ValueError(f"run_cycle_sampled: controller '{controller.name}' must actuate "
                         f"{list(PRESSURE_COMMANDS)}; it does not actuate {missing}")
    for message in check_cycle(powertrain.params, cycle, powertrain.launch):
        warnings.warn(message, CycleFeasibilityWarning, stacklevel=2)
    t0 = float(cycle.time[0])
    run_trace = cycle if t0 == 0.0 else cycle.slice(t0, float(cycle.time[-1]))
    model = model or closed_loop_with_kpis(powertrain, settings, external_pressure=True)
    exogenous: dict[str, Any] = dict(reference_inputs(run_trace), grade=grade)
    # the valves before the first command: the baseline's requests at the initial state
    at_start = model.evaluate(u={n: float(s(0.0)) if callable(s) else float(s)
                                 for n, s in exogenous.items()})
    start = {cmd: at_start[cmd.replace("_command", "_request")] for cmd in PRESSURE_COMMANDS}
    res = run_stepwise(model, controller, {"reference_speed": exogenous["reference_speed"]},
                       run_trace.duration, inputs=start, noise_std=noise_std,
                       delay_steps=delay_steps, rtol=rtol, atol=atol, exogenous=exogenous,
                       progress=progress)
    meta = res.meta
    if keep > 1 or t0 != 0.0:
        idx = np.arange(0, len(res.t), keep)
        res = SimResult(res.t[idx] + t0, {n: res[n][idx] for n in res.names}, res.units,
                        res.kinds, res.model_name, res.stats)
        res.meta = meta
    res.cycle = cycle
    return res
