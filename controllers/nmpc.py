"""Ratio-tracking NMPC of the push-belt CVT on the plant's own components.

Prediction model: :func:`cvt_casadi.prediction.ratio_prediction_model`, the variator with
quasi-static slip, the hydraulics and the final drive of the car (the same component formulas
as the plant, the stiff slip mode replaced by its steady state).  The OCP
(:class:`cvt_casadi.ocp.OCP`, addressed by signal name):

* controls: ``primary_pressure_command`` and ``secondary_pressure_command`` within the valve
  range ``[0, max_pressure]`` and a slew-rate bound ``pressure_rate`` (an **assumption**: no
  valve slew rate is given in the seeds; 50 MPa/s lets a valve cross its range in 0.11 s, about
  three of its time constants);
* costs: ratio error over the previewed reference; pressure effort and rate; the clamping
  losses ``pump_power + variator_torque_loss`` integrated over the horizon;
* constraints (soft, exact L1 penalty): belt torque below the capacity of both pulleys with
  the margin ``capacity_margin`` (``tau_p, tau_s <= 1 / margin``: no macro-slip), the primary
  (engine, locked) speed within ``[idle, max_engine_speed_fraction * max_speed]``; the ratio
  within its geometric bounds (state bounds).

The reference preview is the strategy's target ratio held over the horizon (``preview="hold"``)
or, on a drive cycle, the target engine speed over the secondary speed the cycle's known future
speed gives (``preview="cycle"``).  Infeasible references are clipped to the ratio range that
the ratio limits and the engine-speed bounds allow at the measured speed.

Robustness: a failed or timed-out solve (not ``Solve_Succeeded`` / ``Solved_To_Acceptable_Level``)
applies the next control of the last successful plan (shifted), and after ``horizon`` failures
in a row the safe fallback law (:func:`fallback_pressures`: the 1.3 safety-factor clamping of
:mod:`controllers.clamping` and the ratio-holding primary force ``kappa F_s``); every failure and
fallback is counted in :attr:`RatioNMPC.counters` and reported per step in ``last_stats``.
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
from cvt_casadi.ocp import OCP, MPCStep
from cvt_casadi.prediction import ratio_prediction_model, upstream_inertia
from cvt_casadi.presets import PassengerCar

from .clamping import ClampingSettings, secondary_force_command
from .pi import equilibrium_force, primary_radius, torque_ratio

PREVIEWS = ("hold", "cycle")

#: plant signals the NMPC measures (y order)
MEASURED = ("ratio", "primary_pressure", "secondary_pressure", "secondary_speed",
            "primary_speed", "engine_speed", "engine_torque", "pump_torque")
ACTUATED = ("primary_pressure_command", "secondary_pressure_command")


@dataclasses.dataclass(frozen=True)
class RatioNMPCSettings:
    """Settings of the ratio-tracking NMPC (weights per second of horizon).

    Weights: ``ratio_weight`` on ``(i - i_ref)^2``, ``effort_weight`` on ``(p / 1 MPa)^2``,
    ``rate_weight`` on ``(dp/dt / (1 MPa/s))^2``, ``loss_weight`` on
    ``(P_pump + P_loss,var) / 1 kW``, ``soft_weight`` on a constraint violation (units of the
    signal's nominal).
    """

    horizon: int = 20
    dt: float = 0.02
    solver: str = "ipopt"
    qpsol: str = "qrqp"
    hessian: str = "gauss_newton"
    transcription: str = "multiple_shooting"
    method: str = "rk4"
    substeps: int = 1
    ratio_weight: float = 100.0
    terminal_weight: float = 1.0
    effort_weight: float = 1e-3
    rate_weight: float = 1e-5
    loss_weight: float = 0.05
    soft_weight: float = 1e4
    capacity_margin: float = 1.1
    pressure_rate: float = 50e6  # Pa/s, assumption (see the module docstring)
    max_engine_speed_fraction: float = 0.97
    preview: str = "hold"
    max_iter: int = 50
    time_limit: float = 0.2
    jit: bool = False
    launch: str = "torque_converter"

    def __post_init__(self) -> None:
        if self.preview not in PREVIEWS:
            raise ValueError(f"preview = {self.preview!r} is not allowed: must be one of "
                             f"{list(PREVIEWS)}")
        if not (math.isfinite(self.capacity_margin) and self.capacity_margin >= 1.0):
            raise ValueError(f"capacity_margin = {self.capacity_margin!r} is out of range: "
                             "must be >= 1")
        if not 0.5 <= self.max_engine_speed_fraction <= 1.0:
            raise ValueError(f"max_engine_speed_fraction = {self.max_engine_speed_fraction!r} "
                             "is out of range: must be within [0.5, 1]")


def ratio_ocp(params: PassengerCar, settings: RatioNMPCSettings | None = None,
              symbolic: tuple[str, ...] = ()) -> OCP:
    """The ratio-tracking OCP on the prediction model (see the module docstring)."""
    s = settings or RatioNMPCSettings()
    model = ratio_prediction_model(params, launch=s.launch, symbolic=symbolic)
    ocp = OCP(model, horizon=s.horizon, dt=s.dt, transcription=s.transcription,
              method=s.method, substeps=s.substeps)
    p_max = params.hydraulics.max_pressure
    for name in ACTUATED:
        ocp.control(name, lower=0.0, upper=p_max, rate=s.pressure_rate,
                    weight=s.effort_weight, rate_weight=s.rate_weight)
    ocp.track("ratio", s.ratio_weight, terminal_weight=s.terminal_weight)
    if s.loss_weight:
        for name in ("pump_power", "variator_torque_loss"):
            ocp.minimize(name, s.loss_weight * model.signal(name).nominal / 1e3)
    for name in ("primary_torque_ratio", "secondary_torque_ratio"):
        ocp.constrain(name, lower=-1.0 / s.capacity_margin, upper=1.0 / s.capacity_margin,
                      soft=s.soft_weight)
    eng = params.engine
    ocp.constrain("primary_speed", lower=eng.idle_speed,
                  upper=s.max_engine_speed_fraction * eng.max_speed,
                  soft=s.soft_weight / 100.0)
    return ocp


def fallback_pressures(params: PassengerCar, ratio: float, primary_speed: float,
                       secondary_speed: float, input_torque: float,
                       clamping: ClampingSettings | None = None) -> np.ndarray:
    """Safe pressures that hold the ratio: ``F_s`` of the safety-factor law (the weaker pulley)
    and ``F_p = kappa(i, tau) F_s`` [Pa], from the components' formulas."""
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
    reference : str
        Name of the previewed reference the harness supplies (``"reference"``: the target
        ratio; with ``preview="cycle"`` also ``"reference_speed"`` [m/s] and
        ``"target_engine_speed"`` [rad/s] measured).
    """

    name = "nmpc"
    actuated = ACTUATED

    def __init__(self, params: PassengerCar, settings: RatioNMPCSettings | None = None):
        self.params = params
        self.settings = s = settings or RatioNMPCSettings()
        self.dt = s.dt
        self.ocp = ratio_ocp(params, s)
        t0 = time.perf_counter()
        self.mpc: MPCStep = self.ocp.build(s.solver, qpsol=s.qpsol, hessian=s.hessian,
                                           jit=s.jit, max_iter=s.max_iter,
                                           time_limit=s.time_limit if s.solver == "ipopt"
                                           else None)
        self.build_seconds = time.perf_counter() - t0
        self.model = self.ocp.model
        self.measured = MEASURED + (("target_engine_speed",) if s.preview == "cycle" else ())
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
        self.counters = {"steps": 0, "failures": 0, "shifted_plan": 0, "fallback_law": 0}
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
        low = np.maximum(i_min, c.engine.idle_speed / w)
        high = np.minimum(i_max, s.max_engine_speed_fraction * c.engine.max_speed / w)
        return np.minimum(low, high), high

    def step(self, t: float, y: np.ndarray, preview: Mapping[str, np.ndarray] | np.ndarray
             ) -> np.ndarray:
        """One sample: measurements ``y`` (``measured`` order), reference preview."""
        s, c = self.settings, self.params
        meas = dict(zip(self.measured, np.asarray(y, float).ravel(), strict=True))
        N = s.horizon
        ref = self._reference(meas, preview)
        w_s = meas["secondary_speed"]
        torque, engaged = self._input_torque(meas)
        wheel = w_s / self._i0
        wheel_preview: Any = wheel
        if s.preview == "cycle" and isinstance(preview, Mapping) and "reference_speed" in preview:
            v_future = np.asarray(preview["reference_speed"], float)[:N]
            wheel_preview = np.maximum(v_future / self._r_w, 0.0)
            wheel_preview = wheel_preview - wheel_preview[0] + wheel  # anchored at the plant
        accel = np.gradient(np.broadcast_to(wheel_preview, (N,)).astype(float), s.dt) \
            if np.ndim(wheel_preview) else 0.0
        x0 = np.array([meas["ratio"], max(meas["primary_pressure"], 0.0),
                       max(meas["secondary_pressure"], 0.0)])
        if self._u_prev is None:
            self._u_prev = x0[1:].copy()
        p = np.array([upstream_inertia(c, s.launch, engaged)])
        t0 = time.perf_counter()
        sol = self.mpc.solve(x0, self._u_prev, {"wheel_speed": wheel_preview,
                                                "wheel_acceleration": accel,
                                                "engine_speed": meas["engine_speed"],
                                                "input_torque": torque},
                             {"ratio": ref}, p)
        wall = time.perf_counter() - t0
        self.counters["steps"] += 1
        mode = 0
        if sol.success:
            u = sol.u0
            self._plan, self._plan_age = sol.u_plan, 0
            self.last_solution = sol
        else:
            self.counters["failures"] += 1
            self.mpc.reset()
            self._plan_age += 1
            if self._plan is not None and self._plan_age < N:
                u, mode = self._plan[:, self._plan_age], 1
                self.counters["shifted_plan"] += 1
            else:
                u = fallback_pressures(c, meas["ratio"], meas["primary_speed"], w_s, torque)
                mode = 2
                self.counters["fallback_law"] += 1
        u = np.clip(u, 0.0, c.hydraulics.max_pressure)
        self._u_prev = u.copy()
        self.last_stats = {"wall_time_s": wall, "iterations": float(sol.iterations),
                           "success": float(sol.success), "fallback": float(mode),
                           "reference_clipped": float(self._clipped)}
        return u

    def _reference(self, meas: Mapping[str, float], preview: Any) -> np.ndarray:
        """Target-ratio preview (N + 1 samples), clipped to the feasible window."""
        s = self.settings
        N = s.horizon
        w_s = meas["secondary_speed"]
        if s.preview == "cycle" and isinstance(preview, Mapping) and "reference_speed" in preview:
            v_future = np.asarray(preview["reference_speed"], float)[:N + 1]
            w_future = np.maximum(v_future / self._r_w * self._i0, 1.0)
            w_future = w_future - w_future[0] + max(w_s, 1.0)
            ref = meas["target_engine_speed"] / np.maximum(w_future, 1.0)
            window = self._ratio_window(w_future)
        else:
            raw = preview["reference"] if isinstance(preview, Mapping) else preview
            raw = np.asarray(raw, float).ravel()
            ref = np.resize(raw, N + 1) if raw.size != N + 1 else raw
            if s.preview == "hold":
                ref = np.full(N + 1, ref[0]) if raw.size == 1 else ref
            window = self._ratio_window(np.full(N + 1, w_s))
        clipped = np.clip(ref, *window)
        self._clipped = bool(np.any(np.abs(clipped - ref) > 1e-9))
        return clipped
