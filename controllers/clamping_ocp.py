"""Drive-cycle clamping OCP: the least-loss clamping any causal strategy could reach.

A windowed direct optimal control problem (:class:`cvt_casadi.ocp.OCP`, direct collocation by
default, RK4 multiple shooting as an option) over a whole drive cycle.  It chooses both valve
pressure commands so that the energy of the pump, the belt slip and the variator torque losses
is minimal, subject to

* no macro-slip at either pulley: ``primary_torque_ratio`` and ``secondary_torque_ratio``
  within ``+-1 / margin`` (``margin_kind="capacity"``, default margin 1.1), or the traction
  usage of both pulleys (``traction_usage`` and ``primary_traction_usage``) below
  ``1 / margin`` (``margin_kind="traction_peak"``).  With the CMM shift law the torque ratios
  also stay inside the CMM table's range less 0.02
  (:func:`controllers.nmpc.torque_ratio_window`: the prediction model's shift law is valid
  there only); all these are soft constraints with an exact L1 penalty (equal to the hard
  optimum wherever that is feasible, the violation reported where it is not);
* the ratio within ``+-ratio_band`` of the reference run's ratio (soft, exact penalty) and a
  small tracking cost, so the engine operating points and the trace following stay those of
  the reference run; the reference and the ratio itself kept two end-stop widths inside the
  ratio limits (:func:`ratio_range`; at standstill, where the ratio cannot move, the
  reference run's ratio on the stop is a constant penalty the controls do not change);
* the hydraulic limits: commands within
  :func:`~cvt_casadi.components.hydraulics.pressure_command_limits` less five saturation
  widths at each end (off the valve's smooth saturation knee, as the NMPC), pressures
  ``>= 0`` (state bounds of the vocabulary).  No command slew bound: the valves are
  modelled as first-order lags without a slew limit (the hydraulics' docstring), the lag is
  in the prediction model, and the NMPC's assumed 200 MPa/s would allow 20 MPa per 0.1 s
  sample, more than the valve range (it could not bind).

Prediction model: :func:`cvt_casadi.prediction.ratio_prediction_model` (variator with
quasi-static slip, hydraulics, final drive; the CMM table replaced by its smooth surrogate as
in the NMPC) composed with two derived outputs (``ratio_error`` against the previewed
``target_ratio``, ``primary_traction_usage``).  The exogenous trace per stage comes from a
reference run of the whole closed loop with the safety-factor clamping
(:func:`controllers.closed_loop.run_cycle` with ``output_step=dt``): wheel speed and
acceleration, engine speed, the ratio, and the torque the launch device delivers to the
primary shaft (turbine + lock-up clutch torque, or the clutch damper torque).  That torque is
measured after the engine-side inertias (their inertia torque in the shifts is in it), so the
prediction model's ``upstream_inertia`` is the inertia downstream of the launch device only
(primary pulley, plus the turbine with the converter); the engine's inertia torque is exact as
long as the ratio follows the reference (it does, within the band).  (Taking the downstream
inertia's torque from the reference run's primary acceleration instead moved the optimum of a
60 s window by 0.03 %.)

Windows: ``window`` seconds with ``overlap``; each window starts from the previous window's
predicted state at the end of its non-overlapping part; the NLP is built once (the window's
trace enters as NLP parameters) and every window is warm-started from the previous solution
shifted by the window advance (its new tail from the reference run).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from cvt_casadi import signals
from cvt_casadi.components import hydraulics as hyd
from cvt_casadi.components import variator as var
from cvt_casadi.cycles import DriveCycle
from cvt_casadi.discretize import discretize
from cvt_casadi.model import Model, compose
from cvt_casadi.ocp import OCP, TRANSCRIPTIONS, MPCStep
from cvt_casadi.parameters import check_integer
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.prediction import ratio_prediction_model, upstream_inertia
from cvt_casadi.presets import PassengerCar
from cvt_casadi.simulate import TimeSeries

from .nmpc import torque_ratio_window

LAUNCHES = ("torque_converter", "dry_clutch")
MARGIN_KINDS = ("capacity", "traction_peak")
#: the controls (model inputs the OCP chooses)
ACTUATED = ("primary_pressure_command", "secondary_pressure_command")
#: the losses the OCP minimises (each [W], integrated over the cycle)
LOSS_TERMS = ("pump_power", "variator_slip_loss", "variator_torque_loss")
#: inputs of the prediction model given per stage from the reference run
TRACE_INPUTS = ("wheel_speed", "wheel_acceleration", "engine_speed", "input_torque")


class ClampingOCPError(RuntimeError):
    """A window's NLP failed; ``result`` holds the windows solved before it.

    Parameters
    ----------
    message : str
        What went wrong.
    result : ClampingOCPResult, optional
        The windows solved before the failure.
    """

    def __init__(self, message: str, result: ClampingOCPResult | None = None):
        super().__init__(message)
        self.result = result


@dataclasses.dataclass(frozen=True)
class ClampingOCPSettings:
    """Settings of the drive-cycle clamping OCP.

    Attributes
    ----------
    dt : float
        Sample time [s] (controls held over each sample).
    window, overlap : float
        Window length and overlap [s]; the window advances by ``window - overlap``.
    margin : float
        Margin on the capacity (``|tau| <= 1 / margin``) or the traction peak [-], >= 1.
    margin_kind : {"capacity", "traction_peak"}
    ratio_band : float
        Admissible ``|ratio - reference ratio|`` [-].
    ratio_weight : float
        Tracking weight on ``(ratio - reference)^2`` [kJ/s], in the cost's units (kJ).
    effort_weight : float
        Weight on ``(p_cmd / 1 MPa)^2`` per second [kJ/s]: regularises the standstill, where
        the losses do not depend on the pressure that is not the line pressure.
    soft_weight : float
        Exact penalty on a constraint violation [kJ/s] per unit of the signal's nominal.
    transcription : {"collocation", "multiple_shooting"}
        Direct collocation (Radau, ``degree`` points per sample; default: the same optimum as
        RK4 multiple shooting with 12.5 ms sub-steps within 0.01 % on a 20 s window, at a
        ninth of the build time and a seventh of the solve time) or RK4 multiple shooting.
    degree : int
        Collocation degree.
    substep : float
        RK4 sub-step [s] of multiple shooting (``round(dt / substep)`` sub-steps per sample;
        the lag states have time constants of 20-40 ms).
    shift_rate_lag : float
        Lag of the inertia shift rate in the prediction model [s].
    max_iter : int
        Ipopt iterations per window.
    time_limit : float
        Ipopt CPU-time limit per window [s].
    prediction_shift_law : str
        Shift law of the prediction model when the car's is the CMM table (its smooth
        surrogate, as the NMPC).
    ratio_range_constraint : bool
        Hard-bound the ratio two end-stop widths inside its limits (:func:`ratio_range`).
    cmm_table_range : bool
        Keep both torque ratios inside the CMM table's range less 0.02 (where the
        surrogate is fitted; -0.48 ... 0.78 on the car, inside the 1/1.1 margin on the drive
        side).  False: the margin alone (the surrogate extrapolated beyond the table).
    """

    dt: float = 0.1
    window: float = 60.0
    overlap: float = 15.0
    margin: float = 1.1
    margin_kind: str = "capacity"
    ratio_band: float = 0.02
    ratio_weight: float = 10.0
    effort_weight: float = 1e-4
    soft_weight: float = 1e3
    transcription: str = "collocation"
    degree: int = 3
    substep: float = 0.0125
    shift_rate_lag: float = 0.02
    max_iter: int = 500
    time_limit: float = 120.0
    prediction_shift_law: str = "cmm_smooth"
    ratio_range_constraint: bool = True
    cmm_table_range: bool = True

    def __post_init__(self) -> None:
        def positive(name: str, value: Any, high: float = math.inf) -> None:
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and 0 < value <= high):
                raise ValueError(f"ClampingOCPSettings.{name} = {value!r} is out of range: "
                                 f"must be within (0, {high:g}]")

        positive("dt", self.dt, 1.0)
        positive("window", self.window, 600.0)
        if not (isinstance(self.overlap, (int, float)) and 0 <= self.overlap < self.window):
            raise ValueError(f"ClampingOCPSettings.overlap = {self.overlap!r} s is out of "
                             f"range: must be within [0, window = {self.window!r} s)")
        steps = self.window / self.dt
        if abs(steps - round(steps)) > 1e-6 or not 1 <= round(steps) <= 1000:
            raise ValueError(f"ClampingOCPSettings.window = {self.window!r} s is out of range: "
                             f"must be a whole multiple of dt = {self.dt!r} s with at most "
                             "1000 samples")
        advance = (self.window - self.overlap) / self.dt
        if abs(advance - round(advance)) > 1e-6:
            raise ValueError(f"ClampingOCPSettings.overlap = {self.overlap!r} s is out of "
                             f"range: window - overlap must be a whole multiple of dt = "
                             f"{self.dt!r} s")
        if not (isinstance(self.margin, (int, float)) and 1.0 <= self.margin <= 3.0):
            raise ValueError(f"ClampingOCPSettings.margin = {self.margin!r} is out of range: "
                             "must be within [1, 3]")
        if self.margin_kind not in MARGIN_KINDS:
            raise ValueError(f"ClampingOCPSettings.margin_kind = {self.margin_kind!r} is not "
                             f"allowed: must be one of {list(MARGIN_KINDS)}")
        positive("ratio_band", self.ratio_band, 0.5)
        positive("soft_weight", self.soft_weight, 1e8)
        positive("substep", self.substep, self.dt)
        positive("shift_rate_lag", self.shift_rate_lag, 1.0)
        positive("time_limit", self.time_limit, 1e5)
        for name in ("ratio_weight", "effort_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"ClampingOCPSettings.{name} = {value!r} is out of range: "
                                 "must be >= 0")
        if self.transcription not in TRANSCRIPTIONS:
            raise ValueError(f"ClampingOCPSettings.transcription = {self.transcription!r} is "
                             f"not allowed: must be one of {list(TRANSCRIPTIONS)}")
        check_integer("ClampingOCPSettings.degree", self.degree, 1, 9)
        check_integer("ClampingOCPSettings.max_iter", self.max_iter, 1, 10000)

    @property
    def horizon(self) -> int:
        """Samples per window."""
        return round(self.window / self.dt)

    @property
    def advance(self) -> int:
        """Samples a window advances (its non-overlapping part)."""
        return round((self.window - self.overlap) / self.dt)

    @property
    def substeps(self) -> int:
        """RK4 sub-steps per sample."""
        return max(1, round(self.dt / self.substep))


def check_launch(launch: Any) -> str:
    """``launch`` if it is a launch device name, else a ValueError naming it.

    Parameters
    ----------
    launch : object
        The launch device name to check.
    """
    if launch not in LAUNCHES:
        raise ValueError(f"launch = {launch!r} is not allowed: must be one of {list(LAUNCHES)}")
    return launch


# -- the exogenous trace ---------------------------------------------------------------------
@dataclasses.dataclass
class CycleTrace:
    """The reference run sampled at ``dt`` (arrays of ``len(t)``, SI units).

    ``input_torque`` is the torque the launch device delivers to the primary shaft [N m];
    ``primary_pressure_command`` / ``secondary_pressure_command`` and the pressures and
    forces are the safety-factor run's.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s].
    wheel_speed : numpy.ndarray
        Wheel speed [rad/s].
    wheel_acceleration : numpy.ndarray
        Wheel acceleration [rad/s^2].
    engine_speed : numpy.ndarray
        Engine speed [rad/s].
    input_torque : numpy.ndarray
        Torque the launch device delivers to the primary shaft [N m].
    ratio : numpy.ndarray
        Geometric ratio [-].
    shift_rate : numpy.ndarray
        Ratio rate ``di/dt`` [1/s].
    primary_pressure, secondary_pressure : numpy.ndarray
        Cylinder pressures of the safety-factor run [Pa].
    primary_pressure_command, secondary_pressure_command : numpy.ndarray
        Pressure commands of the safety-factor run [Pa].
    secondary_force : numpy.ndarray
        Secondary clamping force of the safety-factor run [N].
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the run.
    """

    t: np.ndarray
    wheel_speed: np.ndarray
    wheel_acceleration: np.ndarray
    engine_speed: np.ndarray
    input_torque: np.ndarray
    ratio: np.ndarray
    shift_rate: np.ndarray
    primary_pressure: np.ndarray
    secondary_pressure: np.ndarray
    primary_pressure_command: np.ndarray
    secondary_pressure_command: np.ndarray
    secondary_force: np.ndarray
    launch: str

    @property
    def dt(self) -> float:
        """Sample time [s]."""
        return float(self.t[1] - self.t[0])

    @classmethod
    def from_result(cls, res: Any, launch: str) -> CycleTrace:
        """From a run of the closed loop (a :class:`~cvt_casadi.results.SimResult` or a
        mapping of arrays with ``"t"``) on an equidistant grid."""
        check_launch(launch)

        def get(name: str) -> np.ndarray:
            return np.asarray(res[name], float)

        t = np.asarray(res.t if hasattr(res, "t") else res["t"], float)
        if t.size < 3 or np.ptp(np.diff(t)) > 1e-9 * max(1.0, t[-1]):
            raise ValueError("CycleTrace: the run's output grid must be equidistant with at "
                             f"least 3 samples; got {t.size} samples")
        if launch == "torque_converter":
            torque = get("turbine_torque") + get("lockup_torque")
        else:
            torque = get("clutch_damper_torque")
        wheel = get("wheel_speed")
        return cls(t=t, wheel_speed=wheel, wheel_acceleration=np.gradient(wheel, t),
                   engine_speed=get("engine_speed"), input_torque=torque,
                   ratio=get("ratio"),
                   shift_rate=get("shift_rate"), primary_pressure=get("primary_pressure"),
                   secondary_pressure=get("secondary_pressure"),
                   primary_pressure_command=get("primary_pressure_command"),
                   secondary_pressure_command=get("secondary_pressure_command"),
                   secondary_force=get("secondary_force"), launch=launch)

    def window(self, start: int, n: int) -> CycleTrace:
        """Samples ``start .. start + n`` (``n + 1``), the last sample held beyond the end."""
        idx = np.minimum(np.arange(start, start + n + 1), len(self.t) - 1)
        fields = {f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)
                  if f.name not in ("launch",)}
        fields["t"] = self.t[0] + (start + np.arange(n + 1)) * self.dt
        return CycleTrace(**fields, launch=self.launch)


def reference_run(powertrain: Powertrain, cycle: DriveCycle | str, dt: float,
                  settings: Any = None) -> Any:
    """The safety-factor closed loop over ``cycle`` on a ``dt`` grid
    (:func:`controllers.closed_loop.run_cycle`).

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one (:func:`cvt_casadi.cycles.load`).
    dt : float
        Sample time of the trace [s].
    settings : BaselineSettings, optional
        Settings of the closed loop (default: the safety-factor baseline).
    """
    from .closed_loop import run_cycle

    return run_cycle(powertrain, cycle, settings=settings, output_step=dt)


# -- the prediction model and the OCP --------------------------------------------------------
def clamping_prediction_model(params: PassengerCar, launch: str,
                              settings: ClampingOCPSettings | None = None) -> Model:
    """:func:`~cvt_casadi.prediction.ratio_prediction_model` plus ``ratio_error`` (ratio
    minus the previewed input ``target_ratio``) and ``primary_traction_usage``
    (:func:`~cvt_casadi.components.variator.traction_usage` of the primary's traction
    coefficient).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    settings : ClampingOCPSettings, optional
        Settings of the OCP (default ``ClampingOCPSettings()``).
    """
    s = settings or ClampingOCPSettings()
    check_launch(launch)
    if params.variator.shift_law == "cmm" and s.prediction_shift_law != "cmm":
        params = params.replace(variator=params.variator.replace(
            shift_law=s.prediction_shift_law))
    base = ratio_prediction_model(params, launch=launch, shift_rate_lag=s.shift_rate_lag)
    b = signals.model_builder("clamping_ocp_terms")
    ratio = b.input("measured_ratio")
    target = b.input("target_ratio")
    lam_p = b.input("measured_primary_traction_coefficient")
    b.output("ratio_error", ratio - target)
    b.output("primary_traction_usage", var.traction_usage(lam_p, ratio, params.variator))
    return compose("clamping_ocp_prediction", [base, b.build()],
                   {"measured_ratio": "ratio",
                    "measured_primary_traction_coefficient": "primary_traction_coefficient"},
                   keep_connected_inputs=False)


def ratio_range(params: PassengerCar) -> tuple[float, float]:
    """Ratio range of the OCP [-]: the ratio limits less two end-stop widths each side.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    """
    i_min, i_max = params.variator.ratio_limits
    margin = 2.0 * params.variator.ratio_stop_width
    return float(i_min + margin), float(i_max - margin)


def clamping_ocp(params: PassengerCar, launch: str,
                 settings: ClampingOCPSettings | None = None) -> OCP:
    """The clamping OCP of one window (see the module docstring).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    settings : ClampingOCPSettings, optional
        Settings of the OCP (default ``ClampingOCPSettings()``).
    """
    s = settings or ClampingOCPSettings()
    model = clamping_prediction_model(params, launch, s)
    ocp = OCP(model, horizon=s.horizon, dt=s.dt, transcription=s.transcription,
              method="rk4", substeps=s.substeps, degree=s.degree)
    h = params.hydraulics
    low, high = hyd.pressure_command_limits(h)
    inset = 5.0 * h.pressure_width
    for name in ACTUATED:  # effort weight per (p / nominal)^2: nominal 1 MPa
        ocp.control(name, lower=low + inset, upper=high - inset,
                    weight=s.effort_weight * (model.signal(name).nominal / 1e6) ** 2)
    for name in LOSS_TERMS:  # cost in kJ
        ocp.minimize(name, model.signal(name).nominal / 1e3)
    if s.ratio_weight:
        ocp.track("ratio", s.ratio_weight * model.signal("ratio").nominal ** 2)
    # off the ratio end stops (two stop widths inside, as the NMPC's reference): at a stop a
    # low primary force makes the stop's fade-out a stiff mode (the free shift rate times
    # tanh((i_max - i) / width)) whose collocation equations stalled Ipopt
    if s.ratio_range_constraint:  # NLP variable bounds: Ipopt's iterates stay off the stops
        ocp.bound("ratio", lower=ratio_range(params)[0], upper=ratio_range(params)[1])
    nominal_error = model.signal("ratio_error").nominal
    ocp.constrain("ratio_error", lower=-s.ratio_band, upper=s.ratio_band,
                  soft=s.soft_weight * nominal_error)
    if s.margin_kind == "capacity":
        tau_low, tau_high = (torque_ratio_window(params, s.margin) if s.cmm_table_range
                             else (-1.0 / s.margin, 1.0 / s.margin))
    else:  # the traction peaks bound; the torque ratios stay where the shift law is valid
        tau_low, tau_high = (torque_ratio_window(params, 1.0) if s.cmm_table_range
                             else (-1.0, 1.0))
        for name in ("traction_usage", "primary_traction_usage"):
            ocp.constrain(name, upper=1.0 / s.margin,
                          soft=s.soft_weight * model.signal(name).nominal)
    for name in ("primary_torque_ratio", "secondary_torque_ratio"):
        ocp.constrain(name, lower=tau_low, upper=tau_high,
                      soft=s.soft_weight * model.signal(name).nominal)
    return ocp


# -- the result ------------------------------------------------------------------------------
@dataclasses.dataclass
class WindowStats:
    """One window's solve: start time [s], Ipopt status and iterations, wall time [s], cost
    [kJ], whether it was retried from the reference guess and whether the iterate was kept
    without Ipopt's success (``hit_limit``: an iteration or time limit with a feasible
    iterate).

    Parameters
    ----------
    start : float
        Start time of the window [s].
    status : str
        Ipopt's return status.
    iterations : int
        Ipopt iterations.
    wall_time : float
        Wall time of the solve [s].
    cost : float
        Optimal cost of the window [kJ].
    success : bool
        Whether Ipopt reported success.
    retried : bool
        Whether the window was solved again from the reference guess.
    hit_limit : bool
        Whether the iterate was kept at an iteration or time limit (feasible, no success).
    """

    start: float
    status: str
    iterations: int
    wall_time: float
    cost: float
    success: bool
    retried: bool = False
    hit_limit: bool = False


@dataclasses.dataclass
class ClampingOCPResult:
    """The cycle OCP's optimum on the sample grid (nodes ``t``, ``len(t) = M + 1``).

    Attributes
    ----------
    t : numpy.ndarray
        Node times [s].
    states : dict
        Prediction-model states at the nodes (``ratio``, the pressures [Pa], ...).
    commands : dict
        Pressure commands per sample [Pa] (``M`` values, held over ``[t_k, t_k+1)``).
    outputs : dict
        Prediction-model outputs per sample at ``(x_k, u_k)`` (``M`` values): forces [N],
        losses [W], torque ratios, traction usages, ...
    reference_ratio : numpy.ndarray
        The reference run's ratio at the nodes [-].
    energies_kj : dict
        Predicted pump, slip and torque-loss energy and their sum (``total``) [kJ].
    max_torque_ratio : dict
        Largest ``|primary_torque_ratio|``, ``|secondary_torque_ratio|`` and traction
        usages over the samples 1..M-1 (sample 0 is the cycle's given start).
    max_ratio_deviation : float
        Largest ``|ratio - target|`` over the nodes 1..M [-] (the target: the reference run's
        ratio inside :func:`ratio_range`).
    windows : list of WindowStats
    n_variables, n_constraints : int
        Size of one window's NLP.
    build_time, wall_time : float
        NLP build time and total wall time of the solves [s].
    settings : ClampingOCPSettings
    launch : {"torque_converter", "dry_clutch"}
        Launch device of the problem.
    """

    t: np.ndarray
    states: dict[str, np.ndarray]
    commands: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    reference_ratio: np.ndarray
    energies_kj: dict[str, float]
    max_torque_ratio: dict[str, float]
    max_ratio_deviation: float
    windows: list[WindowStats]
    n_variables: int
    n_constraints: int
    build_time: float
    wall_time: float
    settings: ClampingOCPSettings
    launch: str

    @property
    def primary_force(self) -> np.ndarray:
        """Primary clamping force per sample [N]."""
        return self.outputs["primary_force"]

    @property
    def secondary_force(self) -> np.ndarray:
        """Secondary clamping force per sample [N]."""
        return self.outputs["secondary_force"]

    @property
    def iterations(self) -> int:
        """Ipopt iterations over all windows."""
        return int(sum(w.iterations for w in self.windows))

    @property
    def failed_windows(self) -> int:
        """Windows without Ipopt's success (kept at a limit)."""
        return sum(not w.success for w in self.windows)

    def secondary_force_schedule(self, params: PassengerCar, guard: int = 0) -> TimeSeries:
        """The secondary force the optimal *command* gives at the sample's secondary speed
        [N], held over each sample: the force request a replay in the full model applies
        (the valve lag then acts on it as in the prediction).  ``guard``: the largest of the
        ``guard`` samples before and after each one (a guard against the full loop's shifts
        and torque steps coming earlier or later than the reference run's)."""
        check_integer("guard", guard, 0, 50)
        h = params.hydraulics
        w_s = self.outputs["secondary_speed"]
        force = hyd.clamping_force(self.commands["secondary_pressure_command"],
                                   h.secondary_piston_area,
                                   h.secondary_centrifugal_coefficient, w_s,
                                   h.secondary_spring_force)
        force = np.asarray(force, float)
        if guard:
            padded = np.pad(force, guard, mode="edge")
            force = np.lib.stride_tricks.sliding_window_view(padded, 2 * guard + 1).max(axis=1)
        return TimeSeries(self.t[:-1], force, "previous")

    def summary(self) -> dict[str, Any]:
        """The figures as a flat JSON-able dict."""
        return {"launch": self.launch, "dt_s": self.settings.dt,
                "window_s": self.settings.window, "overlap_s": self.settings.overlap,
                "margin_kind": self.settings.margin_kind, "windows": len(self.windows),
                "failed_windows": self.failed_windows,
                "retried_windows": sum(w.retried for w in self.windows),
                "iterations": self.iterations, "n_variables": self.n_variables,
                "n_constraints": self.n_constraints, "build_time_s": self.build_time,
                "wall_time_s": self.wall_time,
                "secondary_force_mean_kn": float(np.mean(self.secondary_force) / 1e3),
                "primary_force_mean_kn": float(np.mean(self.primary_force) / 1e3),
                **{f"{k}_energy_kj": v for k, v in self.energies_kj.items()},
                **{f"max_{k}": v for k, v in self.max_torque_ratio.items()},
                "max_ratio_deviation": self.max_ratio_deviation}


# -- the solver ------------------------------------------------------------------------------
#: Ipopt options of a window (a long horizon from a good primal guess, exact Hessian)
IPOPT_OPTIONS = {
    "ipopt.warm_start_init_point": "no",
    "ipopt.mu_init": 1e-2,
    "ipopt.mu_strategy": "adaptive",
    "ipopt.tol": 1e-6,
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_iter": 5,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


class ClampingCycleOCP:
    """The windowed cycle OCP, its NLP built once.

    Parameters
    ----------
    params : PassengerCar
        The car (the prediction model's parameters).
    launch : {"torque_converter", "dry_clutch"}
    settings : ClampingOCPSettings, optional
    """

    def __init__(self, params: PassengerCar, launch: str,
                 settings: ClampingOCPSettings | None = None):
        check_launch(launch)
        self.params, self.launch = params, launch
        self.settings = s = settings or ClampingOCPSettings()
        self.ocp = clamping_ocp(params, launch, s)
        self.model = self.ocp.model
        t0 = time.perf_counter()
        options = dict(IPOPT_OPTIONS)
        options["ipopt.max_iter"] = s.max_iter
        options["ipopt.max_cpu_time"] = s.time_limit
        self.mpc: MPCStep = self.ocp.build("ipopt", hessian="exact", options=options)
        self.build_time = time.perf_counter() - t0
        self.nlp = self.mpc.nlp
        m = self.model
        self._state_names = m.names("state")
        self._ratio_range = ratio_range(params) if s.ratio_range_constraint else (
            -math.inf, math.inf)
        self._params = m.vector("parameter", {
            "upstream_inertia": upstream_inertia(params, launch, 0.0),
            "shift_rate_lag": s.shift_rate_lag})
        self._rk4_step = discretize(m, s.dt, "rk4", substeps=max(1, round(s.dt / 0.0125)),
                                    name="clamping_ocp_rk4").expand()
        lo = np.array([c.lower for c in self.ocp.controls])
        hi = np.array([c.upper for c in self.ocp.controls])
        self._u_bounds = (lo, hi)

    @property
    def n_variables(self) -> int:
        """Variables of one window's NLP."""
        return int(self.nlp.n_w)

    @property
    def n_constraints(self) -> int:
        """Constraints of one window's NLP."""
        return int(self.nlp.n_g)

    # -- per-window data ------------------------------------------------------------------
    def _previews(self, w: CycleTrace) -> tuple[dict, dict]:
        N = self.settings.horizon
        previews = {n: getattr(w, n)[:N] for n in TRACE_INPUTS}
        target = np.clip(w.ratio, *self._ratio_range)
        previews["target_ratio"] = target[:N]
        return previews, {"ratio": target}

    def _reference_state(self, w: CycleTrace) -> np.ndarray:
        """Reference states at the window's nodes (nx, N + 1)."""
        values = {"ratio": np.clip(w.ratio, *self._ratio_range),
                  "primary_pressure": np.maximum(w.primary_pressure, 0.0),
                  "secondary_pressure": np.maximum(w.secondary_pressure, 0.0),
                  "inertia_shift_rate": np.clip(w.shift_rate, -40.0, 40.0)}
        return np.vstack([values[n] for n in self._state_names])

    def _reference_commands(self, w: CycleTrace) -> np.ndarray:
        """The reference run's commands, inside the control bounds (nc, N + 1)."""
        lo, hi = self._u_bounds
        u = np.vstack([w.primary_pressure_command, w.secondary_pressure_command])
        return np.clip(u, lo[:, None], hi[:, None])

    def _guess(self, xs: np.ndarray, us: np.ndarray, u_before: np.ndarray) -> np.ndarray:
        """Primal vector (scaled) from state nodes (nx, N + 1), controls (nc, N) and the
        control before the window."""
        nlp, N = self.nlp, self.settings.horizon
        u_prev = np.column_stack([u_before, us])  # u_{k-1} for k = 0..N
        X = np.vstack([xs / nlp.x_nom[:, None], u_prev / nlp.c_nom[:, None]])
        degree = nlp.n_coll // max(nlp.nx, 1)  # collocation states: the interval's start
        U = np.vstack([us / nlp.c_nom[:, None], np.zeros((nlp.n_soft, N)),
                       np.tile(X[:nlp.nx, :N], (degree, 1))])
        parts = []
        for k in range(N):  # a stage-ordered concatenation (no numerics per stage)
            parts += [X[:, k], U[:, k]]
        parts.append(X[:, N])
        return np.concatenate(parts)

    def _full_inputs(self, us: np.ndarray, previews: Mapping[str, np.ndarray]) -> np.ndarray:
        """Model input matrix (nu, N) from the controls and the previews."""
        m = self.model
        u = np.zeros((m.nu, us.shape[1]))
        for j, c in enumerate(self.ocp.controls):
            u[m.index(c.name, "input"), :] = us[j]
        for name, values in previews.items():
            u[m.index(name, "input"), :] = values
        return u

    def evaluate(self, trace: CycleTrace, commands: np.ndarray | None = None,
                 x0: np.ndarray | None = None) -> dict[str, Any]:
        """Simulate the prediction model over the whole ``trace`` under ``commands``
        (nc, M) from ``x0`` (default: the reference run's commands, inside the control
        bounds, and its start state): the cost terms of that point of the NLP.  The
        simulation is explicit RK4 with 12.5 ms sub-steps (a Newton solve of the collocation
        equations per sample can fail where a command is far from the optimum; RK4 and the
        collocation agree to 0.01 % in the cost on a 20 s window).  Returns the states (by
        name, M + 1), the outputs (by name, M), the energies [kJ], the largest torque ratios
        and ratio deviation (samples 1..M-1)."""
        M = len(trace.t) - 1
        w = trace.window(0, M)
        us = self._reference_commands(w)[:, :M] if commands is None else np.asarray(
            commands, float)
        x_start = self._reference_state(w)[:, 0] if x0 is None else np.asarray(x0, float)
        previews = self._all_previews(w, M)
        u_full = self._full_inputs(us, previews)
        p = np.tile(self._params[:, None], (1, M))
        xs_next, _ = self._rk4_step.mapaccum(M)(x_start, u_full, p)
        xs = np.column_stack([x_start, np.array(xs_next)])
        if not np.all(np.isfinite(xs)):
            k = int(np.argmax(~np.all(np.isfinite(xs), axis=0)))
            raise RuntimeError(f"ClampingCycleOCP.evaluate: the prediction model's state is "
                               f"not finite at t = {w.t[k]:g} s (sample {k}) under the given "
                               "commands")
        return self._figures(w, xs, us)

    def _all_previews(self, w: CycleTrace, M: int) -> dict[str, np.ndarray]:
        previews = {n: getattr(w, n)[:M] for n in TRACE_INPUTS}
        previews["target_ratio"] = np.clip(w.ratio[:M], *self._ratio_range)
        return previews

    def _figures(self, w: CycleTrace, xs: np.ndarray, us: np.ndarray) -> dict[str, Any]:
        """Outputs at ``(x_k, u_k)``, energies, maxima of a trajectory on ``w``'s grid."""
        m, dt = self.model, self.settings.dt
        M = us.shape[1]
        u_full = self._full_inputs(us, self._all_previews(w, M))
        y = np.array(m.output_function.map(M)(xs[:, :M], np.zeros((0, M)), u_full,
                                              np.tile(self._params[:, None], (1, M))))
        outputs = {n: y[m.index(n, "output")] for n in m.names("output")}
        energies = {n: float(dt * np.sum(outputs[n]) / 1e3) for n in LOSS_TERMS}
        energies["total"] = sum(energies.values())
        # over the samples the constraints act on (the first state is given)
        maxima = {n: float(np.max(np.abs(outputs[n][1:]))) for n in
                  ("primary_torque_ratio", "secondary_torque_ratio", "traction_usage",
                   "primary_traction_usage")}
        states = {n: xs[j] for j, n in enumerate(self._state_names)}
        target = np.clip(w.ratio[:M + 1], *self._ratio_range)  # what the band is about
        deviation = float(np.max(np.abs(states["ratio"][1:] - target[1:])))
        return {"states": states, "outputs": outputs, "energies_kj": energies,
                "max_torque_ratio": maxima, "max_ratio_deviation": deviation}

    # -- the cycle --------------------------------------------------------------------------
    def solve(self, trace: CycleTrace, *, progress: Any = None) -> ClampingOCPResult:
        """Solve the OCP window by window over the whole ``trace``.

        Raises
        ------
        ValueError
            If the trace's sample time is not the settings' ``dt`` or the trace is shorter
            than one sample.
        ClampingOCPError
            If a window fails twice (warm-started, then from the reference guess) without a
            feasible iterate; ``error.result`` holds the windows before it.
        """
        s = self.settings
        if trace.launch != self.launch:
            raise ValueError(f"trace.launch = {trace.launch!r} is not allowed: the OCP is "
                             f"built for launch = {self.launch!r}")
        if abs(trace.dt - s.dt) > 1e-9:
            raise ValueError(f"trace dt = {trace.dt!r} s is not allowed: must equal the "
                             f"settings' dt = {s.dt!r} s")
        N, A, nlp = s.horizon, s.advance, self.nlp
        M = len(trace.t) - 1
        nx, nc = nlp.nx, nlp.nc
        xs_all = np.zeros((nx, M + 1))
        us_all = np.zeros((nc, M))
        windows: list[WindowStats] = []
        x0 = self._reference_state(trace.window(0, 1))[:, 0]
        u_before = self._reference_commands(trace.window(0, 1))[:, 0]
        w_prev: np.ndarray | None = None
        start, t_wall = 0, time.perf_counter()
        while True:
            w = trace.window(start, N)
            previews, refs = self._previews(w)
            P = nlp.parameter_vector(x0, u_before, previews, refs, self._params)
            ref_x, ref_u = self._reference_state(w), self._reference_commands(w)[:, :N]
            ref_x[:, 0] = x0
            guess = self._guess(ref_x, ref_u, u_before)
            if w_prev is not None:  # the previous optimum shifted by the advance
                stage = nlp.stage_x + nlp.stage_u
                keep = (N - A) * stage + nlp.stage_x
                guess[:keep] = w_prev[A * stage:A * stage + keep]
                guess[:nlp.stage_x] = np.concatenate([x0 / nlp.x_nom, u_before / nlp.c_nom])
            sol, stats = self._solve_nlp(guess, P, w.t[0])
            if not stats.success and w_prev is not None:  # retry from the reference guess
                sol2, stats2 = self._solve_nlp(self._guess(ref_x, ref_u, u_before), P, w.t[0])
                stats2.retried = True
                stats2.wall_time += stats.wall_time
                stats2.iterations += stats.iterations
                sol, stats = sol2, stats2
            windows.append(stats)
            if sol is None:
                partial = self._result(trace, xs_all[:, :start + 1], us_all[:, :start],
                                       windows, t_wall) if start > 0 else None
                raise ClampingOCPError(
                    f"clamping OCP: window {len(windows)} starting at t = {w.t[0]:g} s "
                    f"({self.launch}) failed: Ipopt status '{stats.status}' after "
                    f"{stats.iterations} iterations without a feasible iterate; the windows "
                    "before it are in error.result", partial)
            xs, us = nlp.unpack(sol)
            last = start + N >= M
            n_keep = M - start if last else A
            xs_all[:, start:start + n_keep + 1] = xs[:, :n_keep + 1]
            us_all[:, start:start + n_keep] = us[:, :n_keep]
            if progress is not None:
                progress(float(w.t[n_keep]), float(trace.t[-1]))
            if last:
                break
            x0, u_before, w_prev = xs[:, A], us[:, A - 1], sol
            start += A
        return self._result(trace, xs_all, us_all, windows, t_wall)

    def _solve_nlp(self, guess: np.ndarray, P: np.ndarray, t_start: float
                   ) -> tuple[np.ndarray | None, WindowStats]:
        nlp = self.nlp
        t0 = time.perf_counter()
        sol = self.mpc.solver(x0=np.clip(guess, nlp.lbx, nlp.ubx), p=P, lbx=nlp.lbx,
                              ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        wall = time.perf_counter() - t0
        st = self.mpc.solver.stats()
        status = str(st.get("return_status", ""))
        success = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        w = np.array(sol["x"]).ravel()
        iters = int(st.get("iter_count", 0))
        stats = WindowStats(float(t_start), status, iters, wall, float(sol["f"]), success)
        if not np.all(np.isfinite(w)):
            return None, stats
        if not success:  # an iteration / time limit: keep a feasible iterate
            g = np.array(sol["g"]).ravel()
            violation = max(float(np.max(np.maximum(nlp.lbg - g, 0.0))),
                            float(np.max(np.maximum(g - nlp.ubg, 0.0))))
            if violation > 1e-6:
                return None, stats
            stats.hit_limit = True
        return w, stats

    def _result(self, trace: CycleTrace, xs: np.ndarray, us: np.ndarray,
                windows: list[WindowStats], t_wall: float) -> ClampingOCPResult:
        M = us.shape[1]
        w = trace.window(0, M)
        fig = self._figures(w, xs, us)
        commands = {c.name: us[j] for j, c in enumerate(self.ocp.controls)}
        return ClampingOCPResult(
            t=w.t[:M + 1], states=fig["states"], commands=commands, outputs=fig["outputs"],
            reference_ratio=w.ratio[:M + 1], energies_kj=fig["energies_kj"],
            max_torque_ratio=fig["max_torque_ratio"],
            max_ratio_deviation=fig["max_ratio_deviation"], windows=windows,
            n_variables=self.n_variables, n_constraints=self.n_constraints,
            build_time=self.build_time, wall_time=time.perf_counter() - t_wall,
            settings=self.settings, launch=self.launch)


def optimal_cycle_clamping(powertrain: Powertrain, cycle: DriveCycle | str = "wltc_class3b",
                           settings: ClampingOCPSettings | None = None, *,
                           reference: Any = None, progress: Any = None) -> ClampingOCPResult:
    """The reference run (unless given) and the windowed OCP over ``cycle``.

    Parameters
    ----------
    powertrain : Powertrain
        The car and its launch device (the reference run's plant).
    cycle : DriveCycle or str
    settings : ClampingOCPSettings, optional
    reference : SimResult, optional
        A safety-factor run of ``powertrain`` on ``cycle`` with ``output_step = dt``.
    progress : callable, optional
        ``progress(t_reached, t_end)`` after each window.
    """
    s = settings or ClampingOCPSettings()
    launch = check_launch(powertrain.launch)
    solver = ClampingCycleOCP(powertrain.params, launch, s)  # errors before any run
    res = reference if reference is not None else reference_run(powertrain, cycle, s.dt)
    return solver.solve(CycleTrace.from_result(res, launch), progress=progress)


def ocp_size_and_time(launch: str = "torque_converter", cycle: DriveCycle | str = "wltc_class3b",
                      settings: ClampingOCPSettings | None = None,
                      params: PassengerCar | None = None) -> dict[str, Any]:
    """Size of one window's NLP, Ipopt iterations and wall times of the whole cycle OCP
    (for ``benchmarks/bench_clamping.py``): the result's :meth:`~ClampingOCPResult.summary`
    plus the reference run's wall time [s].

    Parameters
    ----------
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one (:func:`cvt_casadi.cycles.load`).
    settings : ClampingOCPSettings, optional
        Settings of the OCP (default ``ClampingOCPSettings()``).
    params : PassengerCar, optional
        The car's parameter sets (default: :func:`cvt_casadi.presets.passenger_car`).
    """
    from cvt_casadi import presets

    check_launch(launch)
    s = settings or ClampingOCPSettings()
    pt = Powertrain(params or presets.passenger_car(), launch)
    t0 = time.perf_counter()
    res = reference_run(pt, cycle, s.dt)
    t_ref = time.perf_counter() - t0
    out = optimal_cycle_clamping(pt, cycle, s, reference=res)
    return {**out.summary(), "reference_run_s": t_ref}


def replay(powertrain: Powertrain, result: ClampingOCPResult,
           cycle: DriveCycle | str = "wltc_class3b", *, output_step: float = 0.05,
           model: Any = None, guard: int = 0) -> Any:
    """The OCP's secondary force schedule in the full closed loop
    (``BaselineSettings(clamping_strategy="schedule")``: the ratio PI and its downshift
    assist stay, the primary floor is the margin's capacity requirement) over ``cycle``.

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    result : ClampingOCPResult
        The cycle OCP's optimum (:func:`optimal_cycle_clamping`).
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one (:func:`cvt_casadi.cycles.load`).
    output_step : float
        Spacing of the output grid [s].
    model : Model, optional
        The closed loop to run (default: built from ``powertrain`` with the schedule strategy).
    guard : int
        Samples before and after each sample whose largest force is scheduled (0: none).
    """
    from .closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle

    if powertrain.launch != result.launch:
        raise ValueError(f"powertrain.launch = {powertrain.launch!r} is not allowed: the OCP "
                         f"result is for launch = {result.launch!r}")
    if not output_step > 0:
        raise ValueError(f"output_step = {output_step!r} s is out of range: must be > 0")
    model = model or closed_loop_with_kpis(powertrain,
                                           BaselineSettings(clamping_strategy="schedule"))
    schedule = result.secondary_force_schedule(powertrain.params, guard)
    return run_cycle(powertrain, cycle, output_step=output_step, model=model,
                     inputs={"secondary_force_schedule": schedule})


def replay_kpis(powertrain: Powertrain, result: ClampingOCPResult,
                cycle: DriveCycle | str = "wltc_class3b", *,
                output_step: float = 0.05, guard: int = 0) -> dict[str, float]:
    """The issue's table row of the replay (:data:`~controllers.kpi.CLAMPING_KPIS` of
    :func:`controllers.kpi.cycle_kpis`) and its wall time ``replay_wall_s`` [s].

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    result : ClampingOCPResult
        The cycle OCP's optimum (:func:`optimal_cycle_clamping`).
    cycle : DriveCycle or str
        Drive cycle, or the name of a stored one (:func:`cvt_casadi.cycles.load`).
    output_step : float
        Spacing of the output grid [s].
    guard : int
        Samples before and after each sample whose largest force is scheduled (0: none).
    """
    from .kpi import CLAMPING_KPIS, cycle_kpis

    t0 = time.perf_counter()
    res = replay(powertrain, result, cycle, output_step=output_step, guard=guard)
    kpis = cycle_kpis(res, powertrain.params.engine)
    return {**{k: float(kpis[k]) for k in CLAMPING_KPIS},
            "replay_wall_s": time.perf_counter() - t0}


def benchmark_figures(params: PassengerCar, launch: str = "torque_converter", *,
                      t_end: float | None = None, cycle: str = "wltc_class3b",
                      settings: ClampingOCPSettings | None = None) -> dict[str, Any]:
    """The OCP's figures for ``benchmarks/bench_clamping.py`` on ``cycle`` (its first
    ``t_end`` seconds if given): NLP size of one window (``ocp_variables``,
    ``ocp_constraints``), Ipopt iterations, windows failed / retried / kept at a limit, the
    build, solve and reference-run wall times (``ocp_wall_s``: build + solves) [s].

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    t_end : float, optional
        End time [s] (default: the whole cycle).
    cycle : str
        Name of a stored drive cycle.
    settings : ClampingOCPSettings, optional
        Settings of the OCP (default ``ClampingOCPSettings()``).
    """
    from cvt_casadi import cycles

    check_launch(launch)
    s = settings or ClampingOCPSettings()
    trace_cycle = cycles.load(cycle)
    if t_end is not None:
        if not (math.isfinite(t_end) and s.dt < t_end <= trace_cycle.duration):
            raise ValueError(f"t_end = {t_end!r} s is out of range: must be within "
                             f"(dt = {s.dt:g}, {trace_cycle.duration:g}]")
        trace_cycle = trace_cycle.slice(0.0, t_end)
    t0 = time.perf_counter()
    solver = ClampingCycleOCP(params, launch, s)
    pt = Powertrain(params, launch)
    t1 = time.perf_counter()
    res = reference_run(pt, trace_cycle, s.dt)
    t_ref = time.perf_counter() - t1
    out = solver.solve(CycleTrace.from_result(res, launch))
    summary = out.summary()
    return {"ocp_cycle": cycle, "ocp_duration_s": float(out.t[-1] - out.t[0]),
            "ocp_variables": out.n_variables, "ocp_constraints": out.n_constraints,
            "ocp_windows": summary["windows"], "ocp_failed_windows": summary["failed_windows"],
            "ocp_retried_windows": summary["retried_windows"],
            "ocp_windows_at_limit": sum(w.hit_limit for w in out.windows),
            "ocp_iterations": out.iterations,
            "ocp_iterations_max_window": max(w.iterations for w in out.windows),
            "ocp_build_s": out.build_time, "ocp_solve_s": out.wall_time,
            "ocp_wall_s": out.build_time + out.wall_time, "ocp_reference_run_s": t_ref,
            "ocp_total_s": time.perf_counter() - t0,
            "ocp_predicted_loss_kj": out.energies_kj["total"],
            "ocp_secondary_force_mean_kn": summary["secondary_force_mean_kn"]}
