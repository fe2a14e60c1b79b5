"""Discrete ratio controllers for the sampled-data harness: PI, fuzzy, LQR, gain-scheduled LQR.

* :func:`pi_controller`: the PI ratio law of :mod:`controllers.pi` with anti-windup;
* :func:`fuzzy_controller`: seed 004's fuzzy controller (:mod:`controllers.fuzzy`);
* :func:`design_lqr` / :func:`lqr_controller`: LQR with integral action designed with
  python-control on the exact linearisation of the plant;
* :func:`gain_scheduled_lqr`: LQR gains and operating points interpolated over the ratio.

Actuator limits come from the hydraulics parameters (:func:`actuator_limits`, one place):
clamping forces from the cylinder areas, the maximum pressure and the spring, pressure commands
from the valve range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi.components.hydraulics import pressure_command_limits
from cvt_casadi.linearize import OperatingPoint, linearize, operating_point
from cvt_casadi.model import Model
from cvt_casadi.parameters import VariatorParams
from cvt_casadi.parameters.hydraulics import HydraulicsParams, passenger_car_hydraulics

from ..pi import (
    RatioPIGains,
    equilibrium_force,
    primary_force_command,
    primary_radius,
    proportional_force_gain,
    torque_ratio,
)
from .harness import DiscreteController, check_dt

#: hydraulics whose limits the controllers use unless told otherwise (the seed 004 car's)
DEFAULT_HYDRAULICS = passenger_car_hydraulics()


def actuator_limits(actuated: Sequence[str], hydraulics: HydraulicsParams | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits of each actuated input from the hydraulics parameters.

    ``primary_force``/``secondary_force`` [N]: the static cylinder force range
    (:attr:`~cvt_casadi.parameters.hydraulics.HydraulicsParams.primary_force_limits`,
    ``secondary_force_limits``); ``*_pressure_command`` [Pa]: the valve range
    (:func:`cvt_casadi.components.hydraulics.pressure_command_limits`).  These are the
    only actuator limits of the library (the vocabulary bounds of the force signals are
    the physical ``F >= 0``), so controllers and optimisers read their lbu/ubu here.

    Parameters
    ----------
    actuated : sequence of str
        Names of the actuated plant inputs.
    hydraulics : HydraulicsParams, optional
        Hydraulics whose pressure range limits the actuated inputs (default: unlimited forces).
    """
    h = hydraulics or DEFAULT_HYDRAULICS
    command = pressure_command_limits(h)
    table = {"primary_force": h.primary_force_limits,
             "secondary_force": h.secondary_force_limits,
             "primary_pressure_command": command,
             "secondary_pressure_command": command}
    unknown = [n for n in actuated if n not in table]
    if unknown:
        raise ValueError(f"actuator_limits: no limits known for {unknown}; known: {list(table)}")
    lo, hi = zip(*(table[n] for n in actuated), strict=True)
    return np.array(lo), np.array(hi)


def pi_controller(variator: VariatorParams, dt: float, gains: RatioPIGains | None = None, *,
                  hydraulics: HydraulicsParams | None = None) -> DiscreteController:
    """Discrete PI ratio controller on the primary force with back-calculation anti-windup.

    The law of :func:`controllers.pi.primary_force_command` (thrust-ratio feedforward from
    the measured primary torque and secondary force, gain scheduled with ``1 / (k w_p)``),
    integrated with forward Euler at ``dt``; the command is clipped to the primary cylinder's
    force range (:func:`actuator_limits` of ``hydraulics``) and the integrator is pulled back
    by the clipped part.

    Parameters
    ----------
    variator : VariatorParams
        Variator parameters.
    dt : float
        Sample time [s].
    gains : RatioPIGains, optional
        PI gains (default ``RatioPIGains()``).
    hydraulics : HydraulicsParams, optional
        Hydraulics whose pressure range limits the actuated inputs (default: unlimited forces).
    """
    dt = check_dt(dt)
    g = gains or RatioPIGains()
    xc, y, r = cs.SX.sym("xc"), cs.SX.sym("y", 4), cs.SX.sym("r")
    ratio, w_p, t_p, f_s = y[0], y[1], y[2], y[3]
    error = r - ratio
    tau = torque_ratio(t_p, f_s, primary_radius(ratio, variator), variator)
    f_eq = equilibrium_force(ratio, tau, f_s, variator)
    k = proportional_force_gain(w_p, variator, g, ratio=ratio, primary_force=f_eq,
                                secondary_force=f_s, torque_ratio=tau)
    u_raw = primary_force_command(r, ratio, xc, f_eq, k, g)
    lo, hi = actuator_limits(("primary_force",), hydraulics)
    u = cs.fmin(cs.fmax(u_raw, lo[0]), hi[0])
    # back-calculation: the clipped force in ratio units feeds back into the integrator
    xc_next = xc + dt * (error - g.anti_windup * (u - u_raw) / k)
    step = cs.Function("pi_step", [xc, y, r], [xc_next, u], ["xc", "y", "r"], ["xc_next", "u"])
    return DiscreteController("pi", ("ratio", "primary_speed", "primary_torque",
                                     "secondary_force"), ("primary_force",),
                              ("pi_integral",), np.zeros(1), step, dt)


def fuzzy_controller(variator: VariatorParams, dt: float, settings: Any = None, *,
                     force_span: float = 6e3, rate_filter: float = 0.05,
                     hydraulics: HydraulicsParams | None = None) -> DiscreteController:
    """The fuzzy ratio controller of seed 004 (section 3.5.2) on the primary force.

    Inputs: ratio error ``e = r - i`` and its rate, taken from a first-order filter of the
    error (time constant ``rate_filter`` [s]; an unfiltered backward difference makes the loop
    gain independent of ``dt`` and the force chatters every sample).  The normalised output
    ``u`` of :func:`controllers.fuzzy.fuzzy_output` (the valve duty about its hold value)
    moves the primary force from the thrust-ratio feedforward by ``-force_span u`` [N]
    (``u > 0``: ratio below target, less primary force downshifts).

    Parameters
    ----------
    variator : VariatorParams
        Variator parameters.
    dt : float
        Sample time [s].
    settings : FuzzyRatioSettings, optional
        Fuzzy controller settings (default ``FuzzyRatioSettings()``).
    force_span : float
        Primary-force span of the fuzzy output [N].
    rate_filter : float
        Time constant of the error-rate filter [s].
    hydraulics : HydraulicsParams, optional
        Hydraulics whose pressure range limits the actuated inputs (default: unlimited forces).
    """
    from ..fuzzy import FuzzyRatioSettings, fuzzy_function

    dt = check_dt(dt)
    if not rate_filter >= dt:
        raise ValueError(f"rate_filter = {rate_filter!r} s is out of range: must be >= dt = "
                         f"{dt:g} s")
    fuzzy = fuzzy_function(settings or FuzzyRatioSettings())
    xc, y, r = cs.SX.sym("xc"), cs.SX.sym("y", 4), cs.SX.sym("r")
    ratio, t_p, f_s = y[0], y[2], y[3]
    error = r - ratio
    rate = (error - xc) / rate_filter
    tau = torque_ratio(t_p, f_s, primary_radius(ratio, variator), variator)
    u = equilibrium_force(ratio, tau, f_s, variator) - force_span * fuzzy(error, rate)
    lo, hi = actuator_limits(("primary_force",), hydraulics)
    u = cs.fmin(cs.fmax(u, lo[0]), hi[0])
    step = cs.Function("fuzzy_step", [xc, y, r], [xc + dt * rate, u], ["xc", "y", "r"],
                       ["xc_next", "u"])
    return DiscreteController("fuzzy", ("ratio", "primary_speed", "primary_torque",
                                        "secondary_force"), ("primary_force",),
                              ("fuzzy_filtered_error",), np.zeros(1), step, dt)


@dataclasses.dataclass(frozen=True)
class LQRDesign:
    """An LQR-with-integral-action design at one operating point.

    Parameters
    ----------
    op : OperatingPoint
        The design point.
    gain : numpy.ndarray
        State-feedback gain [SI] (actuated inputs per state and integral).
    closed_loop_poles : numpy.ndarray
        Closed-loop poles [-] (discrete; [1/s] for a continuous design).
    dt : float, optional
        Sample time of the design [s] (None: continuous).
    """

    op: OperatingPoint
    gain: np.ndarray  #: (nu, nx + 1): state deviations and the integrated ratio error
    closed_loop_poles: np.ndarray  #: poles of the augmented closed loop (discrete if dt)
    dt: float | None = None  #: sample time of the design [s]; None: continuous design


def _ratio_point(plant: Model, ratio: float, fixed: Mapping[str, float]) -> OperatingPoint:
    """Steady state at ``ratio``; guess: start values with the primary side (and a locked
    engine) at ``ratio`` times the secondary speed (a state, or an output of the inputs)."""
    guess = {n: plant.signal(n).value for n in plant.names("state")}
    if "secondary_speed" in guess:
        speed = guess["secondary_speed"]
    else:
        inputs = {n: v for n, v in fixed.items() if plant.signal(n).kind == "input"}
        speed = plant.evaluate(u=inputs).get("secondary_speed", 200.0)
    guess.update(ratio=ratio, primary_speed=ratio * speed)
    if "engine_speed" in guess:
        guess["engine_speed"] = ratio * speed
    return operating_point(plant, {"ratio": ratio, **fixed}, guess=guess)


def design_lqr(plant: Model, ratio: float, dt: float | None, *, fixed: Mapping[str, float],
               actuated: Sequence[str] = ("primary_force",), q_ratio: float = 1.0,
               q_integral: float = 50.0, r_force: float = 1e-9,
               q_speed: float = 1e-8) -> LQRDesign:
    """LQR with integral action on the ratio, designed at the steady state ``ratio``.

    The plant is linearised exactly (:func:`cvt_casadi.linearize`), discretised with a zero-
    order hold at ``dt`` and augmented with ``q_{k+1} = q_k + dt (ratio_k - r)``;
    ``control.dlqr`` gives the gain (``dt=None``: continuous design with ``dq/dt = ratio - r``
    and ``control.lqr``; the poles are then continuous).  Weights: ``q_ratio`` on the ratio
    deviation, ``q_speed`` on every other state, ``q_integral`` on ``q`` and ``r_force``
    [1/N^2] on the force.

    Parameters
    ----------
    plant : Model
        The plant model.
    ratio : float
        Design ratio [-].
    dt : float or None
        Sample time [s] (None: continuous design).
    fixed : mapping of str to float
        Signals held at the operating points, by name [SI].
    actuated : sequence of str
        Names of the actuated plant inputs.
    q_ratio : float
        Weight on the ratio deviation [-].
    q_integral : float
        Weight on the integral state [1/s^2].
    r_force : float
        Weight on the force [1/N^2].
    q_speed : float
        Weight on every other state [SI].
    """
    import control

    op = _ratio_point(plant, ratio, fixed)
    sys = linearize(plant, op, inputs=list(actuated), outputs=["ratio"],
                    dt=None if dt is None else check_dt(dt))
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    n = a.shape[0]
    i_ratio = plant.index("ratio", "state")
    q = np.diag([q_ratio if k == i_ratio else q_speed for k in range(n)] + [q_integral])
    b_aug = np.vstack([b, np.zeros((1, b.shape[1]))])
    if dt is None:  # continuous design: dq/dt = ratio - r
        a_aug = np.block([[a, np.zeros((n, 1))], [np.eye(n)[i_ratio][None, :], np.zeros((1, 1))]])
        gain, _, poles = control.lqr(a_aug, b_aug, q, r_force * np.eye(b.shape[1]))
    else:
        a_aug = np.block([[a, np.zeros((n, 1))], [dt * np.eye(n)[i_ratio][None, :], np.eye(1)]])
        gain, _, poles = control.dlqr(a_aug, b_aug, q, r_force * np.eye(b.shape[1]))
    return LQRDesign(op, np.asarray(gain), np.asarray(poles), dt)


def _lqr_step(plant: Model, actuated: Sequence[str], dt: float, x_op, u_op, gain,
              hydraulics: HydraulicsParams | None = None) -> cs.Function:
    """``(q, y, r) -> (q_next, u)``; ``y`` = the plant's states; symbolic design data allowed.

    The commands are clipped to :func:`actuator_limits`; the integrator holds while a command
    is clipped (conditional integration, so it does not wind up).
    """
    n = plant.nx
    i_ratio = plant.index("ratio", "state")
    q, y, r = cs.SX.sym("q"), cs.SX.sym("y", n), cs.SX.sym("r")
    x_op, u_op, gain = x_op(y, r), u_op(y, r), gain(y, r)
    dx = y - x_op
    u_raw = u_op - gain[:, :n] @ dx - gain[:, n] * q
    lo, hi = actuator_limits(actuated, hydraulics)
    u = cs.fmin(cs.fmax(u_raw, lo), hi)
    free = cs.if_else(cs.norm_inf(u - u_raw) > 0, 0.0, 1.0)
    q_next = q + free * dt * (y[i_ratio] - r)
    return cs.Function("lqr_step", [q, y, r], [q_next, u], ["xc", "y", "r"], ["xc_next", "u"])


def lqr_controller(plant: Model, design: LQRDesign, dt: float,
                   actuated: Sequence[str] = ("primary_force",), *,
                   hydraulics: HydraulicsParams | None = None) -> DiscreteController:
    """A single-point LQR: the design's operating point, shifted to the reference ratio.

    Parameters
    ----------
    plant : Model
        The plant model.
    design : LQRDesign
        The design (:func:`design_lqr`).
    dt : float
        Sample time [s].
    actuated : sequence of str
        Names of the actuated plant inputs.
    hydraulics : HydraulicsParams, optional
        Hydraulics whose pressure range limits the actuated inputs (default: unlimited forces).

    Raises
    ------
    ValueError
        ``dt`` is not the sample time the design was made for.
    """
    dt = check_dt(dt)
    if design.dt is None or not math.isclose(design.dt, dt, rel_tol=1e-9):
        raise ValueError(f"dt = {dt!r} s does not match the design's sample time "
                         f"dt = {design.dt!r} s: design_lqr(..., dt={dt!r}) for this controller")
    x_op = design.op.vectors(plant)[0]
    u_op = np.array([design.op.u[n] for n in actuated])
    i_ratio = plant.index("ratio", "state")

    def xop(y, r):
        shift = np.zeros(plant.nx)
        shift[i_ratio] = 1.0
        return cs.DM(x_op) + (r - x_op[i_ratio]) * cs.DM(shift)

    step = _lqr_step(plant, actuated, dt, xop, lambda y, r: cs.DM(u_op),
                     lambda y, r: cs.DM(design.gain), hydraulics)
    return DiscreteController("lqr", tuple(plant.names("state")), tuple(actuated), ("lqr_q",),
                              np.zeros(1), step, dt)


def gain_scheduled_lqr(plant: Model, ratios: Sequence[float], dt: float, *,
                       fixed: Mapping[str, float], actuated: Sequence[str] = ("primary_force",),
                       hydraulics: HydraulicsParams | None = None,
                       **weights: float) -> DiscreteController:
    """LQR designs at several ratios, interpolated linearly over the measured ratio.

    The operating point (states and force) is interpolated over the reference ratio, the gain
    over the measured ratio (the schedule follows the plant).

    Parameters
    ----------
    plant : Model
        The plant model.
    ratios : sequence of float
        Design ratios [-].
    dt : float
        Sample time [s].
    fixed : mapping of str to float
        Signals held at the operating points, by name [SI].
    actuated : sequence of str
        Names of the actuated plant inputs.
    hydraulics : HydraulicsParams, optional
        Hydraulics whose pressure range limits the actuated inputs (default: unlimited forces).
    weights : float
        Weights of :func:`design_lqr` [SI].
    """
    ratios = np.sort(np.asarray(ratios, dtype=float))
    if ratios.size < 2:
        raise ValueError(f"ratios = {ratios.tolist()} must hold at least 2 design points")
    designs = [design_lqr(plant, r, dt, fixed=fixed, actuated=actuated, **weights)
               for r in ratios]
    grid = [ratios.tolist()]
    x_ops = np.array([d.op.vectors(plant)[0] for d in designs])
    u_ops = np.array([[d.op.u[n] for n in actuated] for d in designs])
    gains = np.array([d.gain.ravel(order="F") for d in designs])  # column-major, as reshape
    nu, n = len(actuated), plant.nx
    x_tab = cs.interpolant("x_op", "linear", grid, x_ops.T.ravel(order="F"))
    u_tab = cs.interpolant("u_op", "linear", grid, u_ops.T.ravel(order="F"))
    k_tab = cs.interpolant("gain", "linear", grid, gains.T.ravel(order="F"))
    i_ratio = plant.index("ratio", "state")

    def clip(v):
        return cs.fmin(cs.fmax(v, ratios[0]), ratios[-1])

    step = _lqr_step(plant, actuated, dt, lambda y, r: x_tab(clip(r)),
                     lambda y, r: u_tab(clip(r)),
                     lambda y, r: cs.reshape(k_tab(clip(y[i_ratio])), nu, n + 1), hydraulics)
    return DiscreteController("gs_lqr", tuple(plant.names("state")), tuple(actuated),
                              ("gs_lqr_q",), np.zeros(1), step, check_dt(dt))


