"""Ratio-tracking NMPC of the push-belt CVT on the plant's own components.

Prediction model: :func:`cvt_casadi.prediction.ratio_prediction_model`, the variator with
quasi-static slip, the hydraulics and the final drive of the car (the same component formulas
as the plant, the stiff slip mode replaced by its steady state).  The OCP
(:class:`cvt_casadi.ocp.OCP`, addressed by signal name):

* controls: ``primary_pressure_command`` and ``secondary_pressure_command`` within the valve
  range ``[0, max_pressure]`` (5 saturation widths inside) and a slew-rate bound
  ``pressure_rate`` (an **assumption**: no valve slew rate is given in the seeds; 200 MPa/s, a
  command crossing the valve range in 28 ms, about one valve time constant; the classical laws
  of the ratio-step comparison command up to 130-475 MPa/s unbounded);
* costs: ratio error over the previewed reference; pressure effort and rate; the clamping
  losses ``pump_power + variator_torque_loss`` integrated over the horizon;
* constraints (soft, exact L1 penalty): belt torque below the capacity of both pulleys with
  the margin ``capacity_margin`` (``tau_p, tau_s <= 1 / margin``: no macro-slip), the primary
  (engine, locked) speed within ``[idle, max_engine_speed_fraction * max_speed]``; the ratio
  within its geometric bounds (state bounds).

The reference preview (``preview="future"``) is the known future reference (ratio steps), or on a
drive cycle the strategy's target engine speed over the secondary speed the cycle's known future
speed gives; ``preview="hold"`` holds the present target over the horizon.  Infeasible
references are clipped to the ratio range that the ratio limits and the engine-speed bounds
allow at the measured speed.

Robustness: a failed or timed-out solve (not ``Solve_Succeeded`` / ``Solved_To_Acceptable_Level``)
applies the next control of the last successful plan (shifted; where it clamps the secondary
less than the safe law does, both forces are raised by one factor, keeping the force ratio), and
after ``horizon`` failures in a row the safe law
(:func:`fallback_pressures`: the 1.3 safety-factor clamping of :mod:`controllers.clamping` and
the ratio-holding primary force ``kappa F_s``; on a drive cycle the baseline controller's
requests); every failure and fallback is counted in :attr:`RatioNMPC.counters` and reported
per step in ``last_stats``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from cvt_casadi.components import hydraulics as hyd
from cvt_casadi.components import torque_converter
from cvt_casadi.components.variator import CMM_LAWS
from cvt_casadi.ocp import OCP, MPCStep
from cvt_casadi.parameters import check_integer
from cvt_casadi.prediction import ratio_prediction_model, upstream_inertia
from cvt_casadi.presets import PassengerCar

from .clamping import ClampingSettings, secondary_force_command
from .pi import equilibrium_force, primary_radius, torque_ratio

PREVIEWS = ("hold", "future")

#: plant signals the NMPC measures (y order)
MEASURED = ("ratio", "shift_rate", "primary_pressure", "secondary_pressure",
            "secondary_speed", "primary_speed", "engine_speed", "engine_torque", "pump_torque")
ACTUATED = ("primary_pressure_command", "secondary_pressure_command")
#: loss outputs in the cost.  The pump power is left out: it follows the line pressure, a smooth
#: maximum of the two cylinder pressures (width 20 kPa) whose kink at p_p = p_s is where the
#: loss-optimal clamping sits, and its curvature stalled Ipopt (50 iterations without
#: convergence in every sample of the ratio-step run, against 3-4 without it); the clamping-force
#: proportional variator loss and the pressure-effort term stand for it.
LOSS_SIGNALS = ("variator_torque_loss",)


@dataclasses.dataclass(frozen=True)
class RatioNMPCSettings:
    """Settings of the ratio-tracking NMPC (weights per second of horizon).

    Weights: ``ratio_weight`` on ``(i - i_ref)^2``, ``effort_weight`` on ``(p / 1 MPa)^2``,
    ``rate_weight`` on ``(dp/dt / (1 MPa/s))^2``, ``loss_weight`` on
    ``(P_pump + P_loss,var) / 1 kW``, ``soft_weight`` on a constraint violation (units of the
    signal's nominal).

    Parameters
    ----------
    horizon : int
        Number of intervals of the horizon.
    dt : float
        Sample time [s].
    solver : {"ipopt", "sqp_rti", "fatrop"}
        NLP solver (:class:`cvt_casadi.ocp.MPCStep`).
    qpsol : str
        QP solver of ``"sqp_rti"``.
    hessian : {"gauss_newton", "exact"}
        Hessian of the Lagrangian.
    regularization : float
        Regularisation of the Gauss-Newton Hessian [-].
    transcription : {"multiple_shooting", "collocation"}
        Transcription of the OCP.
    method : {"rk4", "collocation", "cvodes"}
        Step Function of multiple shooting.
    substeps : int
        Sub-steps per interval.
    ratio_weight : float
        Weight on ``(i - i_ref)^2`` per second [1/s].
    terminal_weight : float
        Weight on the ratio error at the horizon's end [-].
    effort_weight : float
        Weight on ``(p / 1 MPa)^2`` per second [1/s].
    rate_weight : float
        Weight on ``(dp/dt / (1 MPa/s))^2`` per second [1/s].
    loss_weight : float
        Weight on ``(P_pump + P_loss,var) / 1 kW`` per second [1/s].
    soft_weight : float
        Weight on a constraint violation per second [1/s] (units of the signal's nominal).
    capacity_margin : float
        Margin on the torque capacity of both pulleys [-], ``>= 1``.
    pressure_rate : float
        Bound on the pressure-command rate [Pa/s].
    max_shift_rate : float
        Soft bound on ``|di/dt|`` [1/s].
    shift_rate_lag : float
        Lag of the inertia shift rate in the prediction model [s].
    delay_steps : int
        Actuator delay the controller compensates, in samples.
    max_engine_speed_fraction : float
        Upper bound of the engine speed as a fraction of ``max_speed`` [-].
    preview : {"future", "hold"}
        Reference preview: the known future reference, or the present target held.
    max_iter : int
        Iteration limit of the solver per sample.
    time_limit : float
        Ipopt's time limit per sample [s].
    jit : bool
        Compile the NLP's Functions with the system C compiler.
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the prediction model.
    min_secondary_speed : float
        Secondary speed above which the NMPC acts on a drive cycle [rad/s].
    prediction_shift_law : str
        Shift law of the prediction model when the car's is the CMM table.
    """

    horizon: int = 20
    dt: float = 0.02
    solver: str = "ipopt"
    qpsol: str = "qrqp"
    hessian: str = "gauss_newton"
    regularization: float = 1e-3
    transcription: str = "multiple_shooting"
    method: str = "rk4"
    substeps: int = 4  # RK4 sub-steps of 5 ms: the lag state's eigenvalue is about -200 1/s
    ratio_weight: float = 100.0
    terminal_weight: float = 1.0
    effort_weight: float = 1e-4
    rate_weight: float = 1e-5
    loss_weight: float = 0.0
    soft_weight: float = 1e4
    capacity_margin: float = 1.1
    pressure_rate: float = 200e6  # Pa/s, assumption (see the module docstring)
    max_shift_rate: float = 3.0  # 1/s, |di/dt| bound (soft): drivability, inertia torque
    shift_rate_lag: float = 0.01  # s, lag of the inertia shift rate (prediction model)
    delay_steps: int = 1  # actuator delay [samples] the controller compensates
    max_engine_speed_fraction: float = 0.97
    preview: str = "future"
    max_iter: int = 50
    time_limit: float = 0.2
    jit: bool = False
    launch: str = "torque_converter"
    #: on a drive cycle the NMPC acts above this secondary speed with the launch device
    #: engaged; below it (standstill, launch) the baseline controller's requests are applied
    min_secondary_speed: float = 60.0  # rad/s (about 12 km/h with the car's final drive)
    #: shift law of the prediction model when the car's is the CMM table: its smooth surrogate
    #: (the B-spline through the table's scatter stalled Ipopt in ~45-70 % of the samples)
    prediction_shift_law: str = "cmm_smooth"

    def __post_init__(self) -> None:
        if self.preview not in PREVIEWS:
            raise ValueError(f"preview = {self.preview!r} is not allowed: must be one of "
                             f"{list(PREVIEWS)}")
        if not (math.isfinite(self.capacity_margin) and self.capacity_margin >= 1.0):
            raise ValueError(f"capacity_margin = {self.capacity_margin!r} is out of range: "
                             "must be >= 1")
        check_integer("delay_steps", self.delay_steps, 0, 10)
        if not (math.isfinite(self.max_shift_rate) and self.max_shift_rate > 0):
            raise ValueError(f"max_shift_rate = {self.max_shift_rate!r} 1/s is out of range: "
                             "must be > 0")
        if not 0.5 <= self.max_engine_speed_fraction <= 1.0:
            raise ValueError(f"max_engine_speed_fraction = {self.max_engine_speed_fraction!r} "
                             "is out of range: must be within [0.5, 1]")


#: the drive-cycle settings (``cvt-casadi cycle NAME --controller nmpc``): a 0.1 s sample and a
#: 0.8 s horizon (the strategy's targets move slowly), RK4 sub-steps of 12.5 ms (with the
#: inertia shift rate lagged by 20 ms: stable)
CYCLE_SETTINGS = RatioNMPCSettings(dt=0.1, horizon=8, substeps=8, delay_steps=0,
                                   shift_rate_lag=0.02)


def torque_ratio_window(params: PassengerCar, margin: float) -> tuple[float, float]:
    """Admissible torque ratio at both pulleys: ``|tau| <= 1 / margin``, and with the CMM shift
    law inside the table's torque-ratio range less 0.02 (the table is clamped beyond it, a kink
    that stalls Newton steps; its range, -0.5..0.8, is inside the gross-slip limits).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    margin : float
        Capacity margin [-], ``>= 1``.
    """
    low, high = -1.0 / margin, 1.0 / margin
    if params.variator.shift_law in CMM_LAWS:
        from cvt_casadi.components.variator_cmm_table import TORQUE_RATIO_GRID

        low, high = max(low, TORQUE_RATIO_GRID[0] + 0.02), min(high, TORQUE_RATIO_GRID[1] - 0.02)
    return low, high


def ratio_ocp(params: PassengerCar, settings: RatioNMPCSettings | None = None,
              symbolic: tuple[str, ...] = ()) -> OCP:
    """The ratio-tracking OCP on the prediction model (see the module docstring).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    settings : RatioNMPCSettings, optional
        Settings (default ``RatioNMPCSettings()``).
    symbolic : tuple of str
        Car parameters that stay symbolic in the prediction model (model mismatch studies).
    """
    s = settings or RatioNMPCSettings()
    if params.variator.shift_law == "cmm" and s.prediction_shift_law != "cmm":
        params = params.replace(variator=params.variator.replace(
            shift_law=s.prediction_shift_law))
    model = ratio_prediction_model(params, launch=s.launch, symbolic=symbolic)
    ocp = OCP(model, horizon=s.horizon, dt=s.dt, transcription=s.transcription,
              method=s.method, substeps=s.substeps)
    p_max = params.hydraulics.max_pressure
    # 5 saturation widths inside the valve range: the command stays off the valve's smooth
    # saturation knee (its curvature would stall the Newton steps)
    inset = 5.0 * params.hydraulics.pressure_width
    for name in ACTUATED:
        ocp.control(name, lower=inset, upper=p_max - inset, rate=s.pressure_rate,
                    weight=s.effort_weight, rate_weight=s.rate_weight)
    ocp.track("ratio", s.ratio_weight, terminal_weight=s.terminal_weight)
    if s.loss_weight:  # clamping losses (see LOSS_SIGNALS)
        for name in LOSS_SIGNALS:
            ocp.minimize(name, s.loss_weight * model.signal(name).nominal / 1e3)
    low, high = torque_ratio_window(params, s.capacity_margin)
    for name in ("primary_torque_ratio", "secondary_torque_ratio"):
        ocp.constrain(name, lower=low, upper=high, soft=s.soft_weight)
    ocp.constrain("shift_rate", lower=-s.max_shift_rate, upper=s.max_shift_rate,
                  soft=s.soft_weight / 100.0)
    eng = params.engine
    ocp.constrain("primary_speed", lower=eng.idle_speed,
                  upper=s.max_engine_speed_fraction * eng.max_speed,
                  soft=s.soft_weight / 100.0)
    return ocp


def fallback_pressures(params: PassengerCar, ratio: float, primary_speed: float,
                       secondary_speed: float, input_torque: float,
                       clamping: ClampingSettings | None = None) -> np.ndarray:
    """Safe pressures that hold the ratio: ``F_s`` of the safety-factor law (the weaker pulley)
    and ``F_p = kappa(i, tau) F_s`` [Pa], from the components' formulas.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    ratio : float
        Geometric ratio [-].
    primary_speed, secondary_speed : float
        Pulley speeds [rad/s].
    input_torque : float
        Torque on the primary shaft [N m].
    clamping : ClampingSettings, optional
        Safety-factor clamping (default ``ClampingSettings()``).
    """
    c = params
    v, h = c.variator, c.hydraulics
    settings = clamping or ClampingSettings()
    r_p = float(primary_radius(ratio, v))
    f_s = float(secondary_force_command(input_torque, r_p, v, settings, 1.0))
    tau = float(torque_ratio(input_torque, f_s, r_p, v))
    f_p = float(equilibrium_force(ratio, tau, f_s, v))
    if f_p < f_s:  # the primary binds: raise both so it holds S_f |T| too
        f_s, f_p = f_s * f_s / f_p, f_s
    p_p = hyd.pressure_for_force(f_p, h.primary_piston_area, h.primary_centrifugal_coefficient,
                                 primary_speed, 0.0)
    p_s = hyd.pressure_for_force(f_s, h.secondary_piston_area,
                                 h.secondary_centrifugal_coefficient, secondary_speed,
                                 h.secondary_spring_force)
    return np.clip([p_p, p_s], 0.0, h.max_pressure)


class RatioNMPC:
    """The ratio-tracking NMPC as a sampled controller (``step(t, y, preview) -> u``).

    Parameters
    ----------
    params : PassengerCar
        The car the controller is designed for (the plant may differ: model mismatch).
    settings : RatioNMPCSettings, optional
    cycle : bool
        On a drive cycle (:func:`controllers.closed_loop.run_cycle_sampled`): the strategy's
        ``target_ratio`` and ``target_engine_speed`` are measured and the cycle's
        ``reference_speed`` previewed; otherwise the previewed ``reference`` is the target ratio.
    """

    name = "nmpc"
    actuated = ACTUATED

    def __init__(self, params: PassengerCar, settings: RatioNMPCSettings | None = None, *,
                 cycle: bool = False):
        self.params = params
        self.settings = s = settings or RatioNMPCSettings()
        self.dt = s.dt
        self.ocp = ratio_ocp(params, s)
        t0 = time.perf_counter()
        self.mpc: MPCStep = self.ocp.build(s.solver, qpsol=s.qpsol, hessian=s.hessian,
                                           jit=s.jit,
                                           max_iter=None if s.solver == "sqp_rti" else s.max_iter,
                                           regularization=s.regularization,
                                           time_limit=s.time_limit if s.solver == "ipopt"
                                           else None)
        self.build_seconds = time.perf_counter() - t0
        self.model = self.ocp.model
        self._model_step = self.mpc.nlp.step_function  # the OCP's own discretisation
        self.cycle = cycle
        # on a drive cycle: the strategy's targets are measured, the cycle's speed previewed
        self.measured = MEASURED + (("target_ratio", "target_engine_speed",
                                     "primary_pressure_request", "secondary_pressure_request")
                                    if cycle else ())
        self.references = ("reference_speed",) if cycle else ("reference",)
        self.preview_samples = s.horizon + 1
        self._i0 = params.driveline.final_drive_ratio
        self._r_w = params.vehicle.wheel_radius
        self.reset()

    def reset(self) -> None:
        """Forget warm start, plan, previous command and counters."""
        self.mpc.reset()
        self._plan: np.ndarray | None = None
        self._plan_age = 0
        self._u_prev: np.ndarray | None = None
        self._pending: list[np.ndarray] = []
        self.counters = {"steps": 0, "failures": 0, "shifted_plan": 0, "fallback_law": 0,
                         "baseline": 0}
        self.last_stats: dict[str, float] = {}
        self.last_solution = None

    # -- measurements -> prediction inputs ---------------------------------------------------
    def _input_torque(self, y: Mapping[str, float]) -> tuple[float, bool]:
        """Torque into the primary shaft [N m] and whether the launch device is engaged."""
        c, s = self.params, self.settings
        torque = y["engine_torque"] - y["pump_torque"]
        if s.launch == "torque_converter":
            sr = float(torque_converter.speed_ratio(y["engine_speed"], y["primary_speed"],
                                                    c.torque_converter))
            engaged = sr > 0.97
            if not engaged:
                torque *= float(torque_converter.torque_ratio(sr, c.torque_converter))
        else:
            engaged = abs(y["engine_speed"] - y["primary_speed"]) < 5.0
        return torque, engaged

    def _ratio_window(self, secondary_speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ratio range the ratio limits and the engine-speed bounds allow [-]."""
        c, s = self.params, self.settings
        i_min, i_max = c.variator.ratio_limits
        w = np.maximum(np.abs(secondary_speed), 1.0)
        # two end-stop widths inside the geometric limits: the smooth end stops act there
        margin = 2.0 * c.variator.ratio_stop_width
        low = np.maximum(i_min + margin, c.engine.idle_speed / w)
        high = np.minimum(i_max - margin,
                          s.max_engine_speed_fraction * c.engine.max_speed / w)
        return np.minimum(low, high), high

    def step(self, t: float, y: np.ndarray, preview: Any) -> np.ndarray:
        """One sample: measurements ``y`` (``measured`` order) and the reference preview
        (array ``(len(references), preview_samples)`` or a mapping by name) -> pressure
        commands [Pa]."""
        s, c = self.settings, self.params
        meas = dict(zip(self.measured, np.asarray(y, float).ravel(), strict=True))
        if not isinstance(preview, Mapping):
            rows = np.atleast_2d(np.asarray(preview, float))
            preview = dict(zip(self.references, rows, strict=True))
        N = s.horizon
        w_s = meas["secondary_speed"]
        w_future = self._secondary_speed_preview(w_s, preview)
        ref = self._reference(meas, preview, w_future)
        torque, engaged = self._input_torque(meas)
        if self.cycle and (w_s < s.min_secondary_speed or not engaged):
            return self._baseline(meas)
        wheel = w_future[:N] / self._i0
        accel = np.gradient(w_future, s.dt)[:N] / self._i0
        x0 = self.model.vector("state", {
            "ratio": meas["ratio"], "primary_pressure": max(meas["primary_pressure"], 0.0),
            "secondary_pressure": max(meas["secondary_pressure"], 0.0),
            "inertia_shift_rate": float(np.clip(meas["shift_rate"], -40.0, 40.0))},
            check_bounds=False)
        if self._u_prev is None:
            self._u_prev = np.array([x0[self.model.index("primary_pressure")],
                                     x0[self.model.index("secondary_pressure")]])
            self._pending = [self._u_prev.copy() for _ in range(s.delay_steps)]
        p = self.model.vector("parameter",
                              {"upstream_inertia": upstream_inertia(c, s.launch, float(engaged)),
                               "shift_rate_lag": s.shift_rate_lag})
        # actuator delay: the commands already sent act before this one does; predict the
        # state at the time it takes effect with the prediction model's own step
        preview_inputs = {"wheel_speed": wheel, "wheel_acceleration": accel,
                          "engine_speed": meas["engine_speed"], "input_torque": torque}
        for j, pending in enumerate(self._pending):
            u_full = self.model.vector("input", {
                "wheel_speed": float(wheel[min(j, N - 1)]),
                "wheel_acceleration": float(accel[min(j, N - 1)]),
                "engine_speed": meas["engine_speed"], "input_torque": torque,
                "primary_pressure_command": pending[0],
                "secondary_pressure_command": pending[1]}, check_bounds=False)
            x0 = np.array(self._model_step(x0, u_full, p)[0]).ravel()
        sol = self.mpc.solve(x0, self._u_prev, preview_inputs, {"ratio": ref}, p)
        self.counters["steps"] += 1
        mode = 0
        if sol.success:
            u = sol.u0
            self._plan, self._plan_age = sol.u_plan, 0
            self.last_solution = sol
        else:  # the shifted previous plan, then the safe law
            self.counters["failures"] += 1
            self.mpc.reset()
            self._plan_age += 1
            # the safe law: on a cycle the baseline's requests, else the safety-factor law
            safe = (np.array([meas["primary_pressure_request"],
                              meas["secondary_pressure_request"]]) if self.cycle
                    else fallback_pressures(c, meas["ratio"], meas["primary_speed"], w_s,
                                            torque))
            # the shifted plan; where it clamps the secondary less than the safe law (the plan
            # does not know a torque that rose since it was made) both of its forces are raised
            # by the same factor, so the force ratio and with it the shift are kept
            if self._plan is not None and self._plan_age < N:
                u = self._raised_to(self._plan[:, self._plan_age], safe[1], meas)
                mode = 1
                self.counters["shifted_plan"] += 1
            else:
                u, mode = safe, 2
                self.counters["fallback_law"] += 1
        u = np.clip(u, 0.0, c.hydraulics.max_pressure)
        self._u_prev = u.copy()
        if self._pending:
            self._pending = [*self._pending[1:], u.copy()]
        self.last_stats = {"wall_time_s": sol.wall_time, "iterations": float(sol.iterations),
                           "success": float(sol.success), "fallback": float(mode),
                           "reference_clipped": float(self._clipped)}
        return u

    def _raised_to(self, u: np.ndarray, safe_secondary: float, meas: Mapping[str, float]
                   ) -> np.ndarray:
        """Pressures ``u`` with both clamping forces scaled up so the secondary's reaches the
        safe law's (the force ratio kept); unchanged where the plan clamps enough."""
        if u[1] >= safe_secondary:
            return u
        h = self.params.hydraulics
        w_p, w_s = meas["primary_speed"], meas["secondary_speed"]
        f_p = hyd.clamping_force(u[0], h.primary_piston_area, h.primary_centrifugal_coefficient,
                                 w_p, 0.0)
        f_s = hyd.clamping_force(u[1], h.secondary_piston_area,
                                 h.secondary_centrifugal_coefficient, w_s, h.secondary_spring_force)
        f_s_safe = hyd.clamping_force(safe_secondary, h.secondary_piston_area,
                                      h.secondary_centrifugal_coefficient, w_s,
                                      h.secondary_spring_force)
        scale = f_s_safe / max(f_s, 1.0)
        p_p = hyd.pressure_for_force(scale * f_p, h.primary_piston_area,
                                     h.primary_centrifugal_coefficient, w_p, 0.0)
        return np.clip([p_p, safe_secondary], 0.0, h.max_pressure)

    def _baseline(self, meas: Mapping[str, float]) -> np.ndarray:
        """Outside the NMPC's region (cycle: launch, standstill): the baseline's requests."""
        u = np.clip([meas["primary_pressure_request"], meas["secondary_pressure_request"]],
                    0.0, self.params.hydraulics.max_pressure)
        self.mpc.reset()
        self._u_prev, self._plan = u.copy(), None
        self._pending = [u.copy() for _ in range(self.settings.delay_steps)]
        self.counters["baseline"] += 1
        self.last_stats = {"wall_time_s": 0.0, "iterations": 0.0, "success": 1.0,
                           "fallback": 3.0, "reference_clipped": 0.0}
        return u

    def _secondary_speed_preview(self, w_s: float, preview: Mapping[str, Any]) -> np.ndarray:
        """Secondary speed over the horizon (N + 1 samples) [rad/s]: the measured one held, or
        on a cycle with ``preview="future"`` the cycle's future speed anchored at it."""
        n = self.settings.horizon + 1
        if self.cycle and self.settings.preview == "future":
            v = np.resize(np.asarray(preview["reference_speed"], float), n)
            w = v / self._r_w * self._i0
            return np.maximum(w - w[0] + w_s, 0.0)
        return np.full(n, w_s)

    def _reference(self, meas: Mapping[str, float], preview: Mapping[str, Any],
                   w_future: np.ndarray) -> np.ndarray:
        """Target-ratio preview (N + 1 samples), clipped to the feasible window.

        Bench / step tests: the ``"reference"`` preview (``"future"``) or its first value held
        (``"hold"``).  Drive cycle: the strategy's target ratio held (``"hold"``), or its target
        engine speed over the future secondary speed (``"future"``).
        """
        s = self.settings
        n = s.horizon + 1
        if self.cycle:
            if s.preview == "future":
                ref = meas["target_engine_speed"] / np.maximum(w_future, 1.0)
            else:
                ref = np.full(n, meas["target_ratio"])
        else:
            raw = np.resize(np.asarray(preview["reference"], float), n)
            ref = raw if s.preview == "future" else np.full(n, raw[0])
        clipped = np.clip(ref, *self._ratio_window(w_future))
        self._clipped = bool(np.any(np.abs(clipped - ref) > 1e-9))
        return clipped


def example_step_arguments(ctrl: RatioNMPC, *, ratio: float = 1.0, pressure: float = 1.5e6,
                           reference_ratio: float = 1.1, wheel_speed: float = 100.0,
                           engine_speed: float = 250.0, input_torque: float = 100.0
                           ) -> tuple[list, np.ndarray]:
    """Cold-start arguments ``[x0, u_prev, preview, p, warm]`` of ``ctrl.mpc.function`` at one
    operating point with constant previews (ratio [-], both pressures and commands [Pa],
    wheel speed [rad/s], engine speed [rad/s], input torque [N m], reference ratio [-]), and
    the NLP parameter vector ``P`` they make: for tests and benchmarks of the step Function
    (e.g. its generated C).

    Parameters
    ----------
    ctrl : RatioNMPC
        The controller.
    ratio : float
        Geometric ratio of the state [-].
    pressure : float
        Both cylinder pressures and commands [Pa].
    reference_ratio : float
        Previewed reference ratio [-].
    wheel_speed : float
        Previewed wheel speed [rad/s].
    engine_speed : float
        Engine speed [rad/s].
    input_torque : float
        Previewed input torque [N m].
    """
    nlp, m = ctrl.mpc.nlp, ctrl.model
    x0 = m.vector("state", {"ratio": ratio, "primary_pressure": pressure,
                            "secondary_pressure": pressure})
    u_prev = np.array([pressure, pressure])
    p = m.default_vector("parameter")
    P = nlp.parameter_vector(x0, u_prev, {"wheel_speed": wheel_speed, "wheel_acceleration": 0.0,
                                          "engine_speed": engine_speed,
                                          "input_torque": input_torque},
                             {"ratio": reference_ratio}, p)
    preview = P[nlp.nx + nlp.nc:P.size - m.np]
    warm = np.concatenate([nlp.initial_guess(x0, u_prev), np.zeros(nlp.n_g),
                           np.zeros(nlp.n_w)])
    return [x0, u_prev, preview, p, warm], P
