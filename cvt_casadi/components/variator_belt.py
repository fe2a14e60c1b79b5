"""Transient push-belt variator, belt closure: belt momentum, a distributed wrap, creep shift.

The pulley, belt and actuator quantities, the modes and the guards are those of seed 000
(Bhate 2009, chapters 2-4); the wrap is the CMM arc of seed 003 (Diepstraten 2007 after
Carbone, Mangialardi and Mantriota, chapter 2) in transient form.  It replaces the seed's
closure (one tracked element whose ``T``, ``Q`` drive the whole wrap, the belt speeds kept
kinematic by eq. 14), which does not conserve power
(:mod:`~cvt_casadi.components.variator_transient` keeps it as the ``"tracked_element"``
closure for comparison).

Belt longitudinal dynamics
    The belt (band pack and elements, inextensible, mass ``sigma = rho_b + rho_e`` per
    length) runs at one speed ``V``, a state.  On each wrap the belt pull ``F = T - Q`` obeys
    the tangential balance of a belt element of mass ``sigma R dtheta``,
    ``dF/dtheta = k(theta) (F - sigma V^2) + sigma R dV/dt`` with ``k`` the friction rate of
    seed 003 eq. 2.26 (the ratio of seed 000's ``lambda_1`` and ``lambda_2`` at zero slope
    angle), and a free strand of length ``L_f`` adds ``sigma L_f dV/dt``.  Going once round
    the loop (primary entry P, exit Q, secondary entry R, exit S) the pull must come back to
    its value: that closure *is* the belt's momentum balance ``sigma L dV/dt = sum of the
    friction forces``, and together with the secondary's axial balance (its clamping force
    sets the level of ``F``) it gives ``dV/dt`` and the entry pulls in closed form.  The pulley
    torques are ``R (F_exit - F_entry - sigma R alpha dV/dt)``: they follow from the pull
    distribution, so power is conserved up to the friction work the model computes.

Distributed wrap (seed 003 eqs. 2.25-2.30)
    Each wrap is a uniform grid of ``wrap_nodes`` intervals.  At node ``theta`` the sliding
    velocity per ``omega R`` is ``v_r = w + d sin(theta - theta_c)``, ``v_t = u - w theta + d
    (cos(theta - theta_c) - cos(theta_c))`` (``u`` the tangential slip at the entry from
    ``V``, ``w = R_dot / (omega R)`` the shift speed, ``d = a Delta`` the Sattler pulley
    deformation), the Coulomb friction is regularised by ``sliding_speed_width``
    (``(v_r, v_t) / sqrt(v_r^2 + v_t^2 + eps^2)``), the side pressure is ``p R = (F - sigma
    V^2) Q / (2 (Q sin(b) - mu cos(psi)))`` (eq. 2.27, radial balance) and the axial force is
    its integral with ``cos(b) + mu tan(b) cos(psi) / Q``.  The pull grows along the wrap by
    the exact exponential of the trapezoidal ``k`` per interval (second order in the grid).
    The wedge centre ``theta_c`` of each pulley is a state that follows the direction of the
    pressure resultant (eq. 2.28) within ``wedge_lag_angle`` of pulley rotation (an
    assumption: with the thesis' friction the fixed point has several roots, and the lag picks
    a stable one).  A front of the deformation sliding is smoothed over
    ``sliding_front_width`` of wrap (a grid-independent regularisation).

Shift speed from physics (seed 003, creep mode)
    There is no damper and no belt radial inertia: the primary's radial speed is a state
    driven by the axial balance of the primary sheave with its mass, ``M_s 2 tan(b)
    R1_ddot = Fz1 - S1``, with ``S1`` the axial force the primary wrap needs at its sliding
    field.  The sheave mass only sets a microsecond time scale; the shift speed is that at
    which the primary wrap needs the primary's force, the CMM creep law in transient form:
    with deformable pulleys the sliding angle varies over the wrap and the shift speed follows
    from the force balance (seed 003
    ch. 2-3; Carbone et al., Mech. Mach. Theory 42 (2007) 409-428).  The constant belt length
    gives ``alpha_p R_p_dot + alpha_s R_s_dot = 0``.  The deformation sliding dissipates; the
    work comes from the pulleys as a drag torque (the tangential component of the normal force
    on the deformed sheave, of order ``Delta``, which the CMM equations drop), so that the
    power balance closes: ``deformation_torque = -(deformation sliding power) / omega``.

Band and elements
    Band and elements share the belt speed (seed 000's assumption: the band offset is
    neglected, ``band_offset`` is not used here); the band tension is uniform and the elements
    carry the rest, ``Q = T - F >= 0``; ``T`` is the largest pull on the loop, so the element
    string has its gaps (``Q = 0``) where the pull is highest (the classical push-belt picture).

Modes (inputs as in seed 000)
    ``"forces"``: both axial force commands, ``T_in`` and ``T_load``; ``"secondary_force"``
    (Mode B): ``Fz2`` commanded, the primary force held at the value that gives the case's
    initial shift speed (``TransientCase.secondary_radial_velocity``); ``"primary_speed"``
    (Mode A): ``w1`` prescribed, the torque ``T_in`` that holds it is an output, primary force
    as Mode B.  Every axial force is a commanded force ``>= 0`` through the actuator lag.

Guards (terminal events): a pulley stalled (below ``stall_speed``), gross slip (``|u|`` beyond
``gross_slip_limit``), lost flank contact (the smallest pressure on a wrap reaching zero),
self-locking (``Q sin(b) - mu cos(psi)`` below ``self_locking_margin`` anywhere on a wrap).
The radius limits start the forced steady state (``w = 0``, the end stop takes the rest of the
primary force).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import casadi as cs
import numpy as np

from .. import geometry, signals
from .._math import smooth_abs
from ..model import Model
from ..parameters import TransientCase, TransientVariatorParams
from .transient_common import check_inputs
from .variator_cmm import sattler_factor, sliding_field, wrap_laws

SIDES = ("primary", "secondary")
SHIFT_SPEED_THRESHOLD = 0.05  # m/s: |R_s dot| above this counts as "shift" in the phase output
SURFACE_FLOOR = 0.05  # m/s: floor of the surface speed in the slip normalisation
#: parameter name of the primary force held in Modes A and B
HELD_FORCE = "case.primary_force"


def surface_speed(speed: Any, radius: Any) -> Any:
    """Pulley surface speed ``|w R|`` floored at :data:`SURFACE_FLOOR` [m/s] (smoothly).

    The slip, the shift speed and the regularisation are per surface speed; the floor keeps
    them finite when a pulley stops (beyond the stall guard), and changes nothing measurable
    above it (relative ``(floor / w R)^2 / 2``, 3e-5 at 7 m/s).

    Parameters
    ----------
    speed : float or casadi expression
        Pulley speed [rad/s].
    radius : float or casadi expression
        Belt pitch radius [m].
    """
    return smooth_abs(speed * radius, SURFACE_FLOOR)


def _trapezoid(values: Any, step: Any) -> Any:
    """Trapezoidal integral of node values on a uniform grid of spacing ``step``."""
    n = values.shape[0]
    return step * (cs.sum1(values) - 0.5 * (values[0] + values[n - 1]))


def pulley_wrap(radius: Any, speed: Any, belt_speed: Any, shift: Any, theta_c: Any,
                wrap: Any, params: TransientVariatorParams) -> dict[str, Any]:
    """Sliding field and wrap laws of one pulley on the node grid (seed 003 eqs. 2.25-2.30).

    Parameters
    ----------
    radius, speed : expression
        Pitch radius ``R`` [m] and pulley speed ``omega`` [rad/s].
    belt_speed : expression
        Belt speed ``V`` [m/s].
    shift : expression
        Shift speed ``w = R_dot / (omega R)`` [-].
    theta_c : expression
        Centre of the wedge expansion [rad] (measured from the wrap entry).
    wrap : expression
        Wrap angle ``alpha`` [rad].
    params : TransientVariatorParams
        Friction pair, groove, deformation and grid.

    Returns
    -------
    dict
        Node vectors ``theta``, ``cos``, ``sin`` (regularised direction cosines), ``q``,
        ``rate``, ``pressure`` (``p R`` per unit ``F - sigma V^2``), ``axial``, ``wedge``,
        ``growth`` (pull per unit entry value) and ``inertia`` (pull per unit ``sigma R
        dV/dt``), the deformation sliding ``v_r_def``, ``v_t_def``, the sliding ``v_r``,
        ``v_t`` [-], the grid step ``step`` [rad] and the entry slip ``slip`` [-].
    """
    mu, beta = params.pulley_friction_coefficient, params.sheave_half_angle
    n = int(params.wrap_nodes)
    theta = wrap * cs.DM(np.linspace(0.0, 1.0, n + 1))
    step = wrap / n
    surface = surface_speed(speed, radius)
    slip = (belt_speed - speed * radius) / surface
    d = sattler_factor(beta) * params.deformation_amplitude
    # eq. 2.29's -w theta: an inextensible belt on a growing arc slows down along it by
    # R_dot theta (belt_speed is the speed where it enters this wrap)
    v_r, v_t = sliding_field(theta, theta_c, slip, shift, d)
    v_r_def, v_t_def = sliding_field(theta, theta_c, 0.0, 0.0, d)
    # regularisation: the sliding speed width, and a front of the deformation sliding spread
    # over sliding_front_width of wrap (grid-independent, so the grid converges to one model)
    eps2 = ((params.sliding_speed_width / surface) ** 2
            + (params.sliding_front_width * d) ** 2)
    norm = cs.sqrt(v_r**2 + v_t**2 + eps2)
    cos_psi, sin_psi = v_r / norm, v_t / norm
    laws = wrap_laws(cos_psi, sin_psi, mu, beta)
    # exact growth of F - sigma V^2 per interval for the trapezoidal rate (second order)
    log_gain = step * 0.5 * (laws.rate[:-1] + laws.rate[1:])
    growth = cs.exp(cs.vertcat(0.0, cs.cumsum(log_gain)))
    gain = cs.exp(log_gain)
    inertia = growth * cs.vertcat(0.0, cs.cumsum(step * 0.5 * (1.0 + gain) / growth[1:]))
    return {"theta": theta, "cos": cos_psi, "sin": sin_psi, "q": laws.sliding_plane,
            "rate": laws.rate, "pressure": laws.pressure, "axial": laws.axial,
            "wedge": laws.wedge,
            "growth": growth, "inertia": inertia, "v_r": v_r, "v_t": v_t,
            "v_r_def": v_r_def, "v_t_def": v_t_def, "step": step, "slip": slip}


def wedge_centre(w: dict[str, Any]) -> Any:
    """Direction of the pressure resultant, ``atan2(int p sin, int p cos)`` [rad] (eq. 2.28).

    The pressure shape is that of the homogeneous pull (``growth``): ``theta_c`` does not
    depend on the pull's level.

    Parameters
    ----------
    w : dict
        A wrap of :func:`pulley_wrap`.
    """
    shape = w["pressure"] * w["growth"]
    middle = 0.5 * w["step"] * (w["theta"].shape[0] - 1)  # half the wrap: no branch cut on it
    rel = w["theta"] - middle
    return middle + cs.atan2(_trapezoid(shape * cs.sin(rel), w["step"]),
                             _trapezoid(shape * cs.cos(rel), w["step"]))


def _sliding_power(w: dict[str, Any], normal: Any, surface: Any, v_r: Any, v_t: Any,
                   params: TransientVariatorParams) -> Any:
    """Friction power on the wrap for the sliding ``(v_r, v_t)`` [W] (both sheaves).

    Per side the friction is ``mu N`` along the sliding in the sheave surface: tangential
    ``mu N sin(psi) / Q``, meridional ``mu N cos(psi) / (Q cos(b))``; the meridional sliding
    speed is ``v_r omega R / cos(b)``.
    """
    mu, beta = params.pulley_friction_coefficient, params.sheave_half_angle
    density = (2.0 * mu * normal * surface / w["q"]
               * (w["sin"] * v_t + w["cos"] * v_r / math.cos(beta) ** 2))
    return _trapezoid(density, w["step"])


def equations(params: TransientVariatorParams, mode: str, x: dict[str, Any],
              u: dict[str, Any]) -> dict[str, Any]:
    """All quantities of the belt closure at one instant (symbols or numbers).

    Parameters
    ----------
    params : TransientVariatorParams
        Variator data.
    mode : {"secondary_force", "primary_speed", "forces"}
        Which quantities are prescribed.
    x : dict
        States: ``primary_radius``, ``secondary_radius`` [m], ``primary_speed`` (not in
        ``"primary_speed"`` mode, where it is an input) and ``secondary_speed`` [rad/s],
        ``belt_speed`` [m/s], ``primary_radial_speed`` [m/s], the wedge centres
        ``<side>_wedge_centre`` [rad], ``forced_steady_state`` [-].
    u : dict
        Inputs (``input_torque``, ``load_torque`` [N m], ``primary_speed`` [rad/s] in
        ``"primary_speed"`` mode) and the applied axial forces ``primary_force``,
        ``secondary_force`` [N].

    Returns
    -------
    dict
        Derivatives (``d_<state>``), the node vectors of both wraps (``wraps``) and every
        output of the model.
    """
    p = params
    r1, r2 = x["primary_radius"], x["secondary_radius"]
    w1 = u["primary_speed"] if mode == "primary_speed" else x["primary_speed"]
    w2, v = x["secondary_speed"], x["belt_speed"]
    locked = x["forced_steady_state"]
    fz1, fz2 = u["primary_force"], u["secondary_force"]
    sigma = p.band_mass_per_length + p.element_mass_per_length
    a = p.center_distance
    stroke = 2.0 * math.tan(p.sheave_half_angle)  # sheave travel per unit radius
    alpha1, alpha2 = geometry.wrap_angles(r1, r2, a)
    strand = cs.sqrt(a * a - (r2 - r1) ** 2)
    length = alpha1 * r1 + alpha2 * r2 + 2.0 * strand  # == geometry.belt_length
    r1dot = x["primary_radial_speed"]
    shift1 = r1dot / surface_speed(w1, r1)
    r2dot = -alpha1 / alpha2 * r1dot  # constant belt length
    shift2 = r2dot / surface_speed(w2, r2)
    # belt speed: v on the strand S -> P; the wraps' growth slows it on the way round
    # (inextensible belt): v - alpha1 r1_dot on the strand Q -> R, back to v at P
    wp = pulley_wrap(r1, w1, v, shift1, x["primary_wedge_centre"], alpha1, p)
    ws = pulley_wrap(r2, w2, v - alpha1 * r1dot, shift2, x["secondary_wedge_centre"], alpha2, p)

    # -- loop closure (belt momentum) and the secondary's axial balance: dV/dt, entry pulls
    def end(vec):
        return vec[vec.shape[0] - 1]

    a1, a2 = end(wp["growth"]), end(ws["growth"])
    m1 = sigma * (r1 * end(wp["inertia"]) + strand)  # pull gained per dV/dt, P -> R
    m2 = sigma * (r2 * end(ws["inertia"]) + strand)  # R -> P
    axial1 = wp["pressure"] * wp["axial"]
    axial2 = ws["pressure"] * ws["axial"]
    sa2 = _trapezoid(axial2 * ws["growth"], ws["step"])
    sb2 = sigma * r2 * _trapezoid(axial2 * ws["inertia"], ws["step"])
    open_loop = 1.0 - a1 * a2
    vdot = fz2 * open_loop / (sa2 * (a1 * m2 + m1) + sb2 * open_loop)
    g_r = (fz2 - sb2 * vdot) / sa2
    g_p = a2 * g_r + m2 * vdot
    g1 = wp["growth"] * g_p + wp["inertia"] * sigma * r1 * vdot
    g2 = ws["growth"] * g_r + ws["inertia"] * sigma * r2 * vdot
    normal1, normal2 = wp["pressure"] * g1, ws["pressure"] * g2
    demand1 = _trapezoid(axial1 * g1, wp["step"])
    demand2 = _trapezoid(axial2 * g2, ws["step"])  # == fz2 by construction

    # -- pulley torques from the pull distribution, sliding and deformation losses ---------
    tau1 = r1 * (end(g1) - g1[0] - sigma * r1 * alpha1 * vdot)
    tau2 = r2 * (end(g2) - g2[0] - sigma * r2 * alpha2 * vdot)
    s1, s2 = w1 * r1, w2 * r2
    loss1 = _sliding_power(wp, normal1, s1, wp["v_r"], wp["v_t"], p)
    loss2 = _sliding_power(ws, normal2, s2, ws["v_r"], ws["v_t"], p)
    def1 = _sliding_power(wp, normal1, s1, wp["v_r_def"], wp["v_t_def"], p)
    def2 = _sliding_power(ws, normal2, s2, ws["v_r_def"], ws["v_t_def"], p)
    # drag torque = -(deformation sliding power) / w, floored near a standing pulley
    drag1 = -def1 * w1 * r1**2 / surface_speed(w1, r1) ** 2
    drag2 = -def2 * w2 * r2**2 / surface_speed(w2, r2) ** 2
    t_load = u["load_torque"]
    w2dot = (-t_load + tau2 + drag2) / p.secondary_inertia
    if mode == "primary_speed":
        t_in = -(tau1 + drag1)  # the drive holds w1
        w1dot = 0.0 * w1
        kinetic_rate = p.secondary_inertia * w2 * w2dot
    else:
        t_in = u["input_torque"]
        w1dot = (t_in + tau1 + drag1) / p.primary_inertia
        kinetic_rate = (p.primary_inertia * w1 * w1dot + p.secondary_inertia * w2 * w2dot)
    r1ddot = (1.0 - locked) * (fz1 - demand1) / (p.sheave_mass * stroke)
    kinetic_rate = (kinetic_rate + sigma * length * v * vdot
                    + p.sheave_mass * stroke**2 * r1dot * r1ddot)
    actuator_power = fz1 * stroke * r1dot + fz2 * stroke * r2dot
    input_power, output_power = t_in * w1, t_load * w2
    dissipated = loss1 + loss2
    tension = cs.mmax(cs.vertcat(g1, g2)) + sigma * v * v  # uniform band tension T
    out = {
        "d_primary_radial_speed": r1ddot, "d_primary_radius": r1dot,
        "d_secondary_radius": r2dot, "d_primary_speed": w1dot, "d_secondary_speed": w2dot,
        "d_belt_speed": vdot,
        "d_primary_wedge_centre": (w1 * (wedge_centre(wp) - x["primary_wedge_centre"])
                                   / p.wedge_lag_angle),
        "d_secondary_wedge_centre": (w2 * (wedge_centre(ws) - x["secondary_wedge_centre"])
                                     / p.wedge_lag_angle),
        "wraps": {"primary": (wp, g1, normal1), "secondary": (ws, g2, normal2)},
        "ratio": r2 / r1, "speed_ratio": w1 / w2, "belt_length": length,
        "primary_wrap_angle": alpha1, "secondary_wrap_angle": alpha2,
        "input_torque": t_in, "belt_tangential_acceleration": vdot,
        "band_tension": tension,
        "input_power": input_power, "output_power": output_power,
        "dissipated_power": dissipated, "kinetic_energy_rate": kinetic_rate,
        "actuator_power": actuator_power,
        "power_balance_residual": (input_power + actuator_power - output_power - dissipated
                                   - kinetic_rate),
    }
    sides = {"primary": (wp, g1, normal1, tau1, drag1, loss1, def1, r1dot, shift1, fz1,
                         demand1),
             "secondary": (ws, g2, normal2, tau2, drag2, loss2, def2, r2dot, shift2, fz2,
                           demand2)}
    for side, (w, g, normal, tau, drag, loss, dloss, rdot, shift, fz, demand) in sides.items():
        out.update({
            f"{side}_radial_speed": rdot, f"{side}_shift_speed": shift,
            f"{side}_tangential_slip": w["slip"], f"{side}_slip_parameter": 1.0 + w["slip"],
            f"{side}_entry_pull": g[0] + sigma * v * v,
            f"{side}_exit_pull": end(g) + sigma * v * v,
            f"{side}_friction_torque": tau, f"{side}_deformation_torque": drag,
            f"{side}_sliding_loss": loss, f"{side}_deformation_loss": dloss,
            f"{side}_force": fz, f"{side}_axial_force_demand": demand,
            f"{side}_normal_force": _trapezoid(normal, w["step"]) / end(w["theta"]),
            f"{side}_min_pressure": cs.mmin(normal),
            f"{side}_min_wedge": cs.mmin(w["wedge"]),
        })
    return out


def _initial_speeds(case: TransientCase, mode: str) -> tuple[float, float, float]:
    """``(w1, w2, V)`` at ``t = 0``: equal belt speeds on both pulleys, slip parameter ``v``."""
    r1, r2, v = case.primary_radius, case.secondary_radius, case.slip_parameter
    if mode == "primary_speed":
        w1 = case.primary_speed
        w2 = r1 * w1 / r2
    else:
        w2 = case.secondary_speed
        w1 = r2 * w2 / r1
    return w1, w2, v * w2 * r2


_STATE_KEYS = ("primary_radius", "secondary_radius", "primary_speed", "secondary_speed",
               "belt_speed", "forced_steady_state", "primary_radial_speed",
               "primary_wedge_centre", "secondary_wedge_centre")
_INPUT_KEYS = ("input_torque", "load_torque", "primary_speed", "primary_force",
               "secondary_force")


@functools.lru_cache(maxsize=16)
def _centre_map(params: TransientVariatorParams, mode: str) -> Any:
    """``(states, inputs) -> (pressure resultants [rad], primary force demand [N])``."""
    xs = cs.SX.sym("x", len(_STATE_KEYS))
    us = cs.SX.sym("u", len(_INPUT_KEYS))
    eq = equations(params, mode, dict(zip(_STATE_KEYS, cs.vertsplit(xs), strict=True)),
                   dict(zip(_INPUT_KEYS, cs.vertsplit(us), strict=True)))
    centres = cs.vertcat(*(wedge_centre(eq["wraps"][side][0]) for side in SIDES))
    return cs.Function("wedge_centre_map", [cs.vertcat(xs, us)],
                       [centres, eq["primary_axial_force_demand"]])


#: length of the settling run of :func:`_settle` [s] (the slip and sheave transients of the
#: belt closure decay within microseconds)
SETTLE_TIME = 5e-3
#: largest residual of a Newton solution on the slow manifold (slip rates [1/s], angles
#: [rad], sheave acceleration [m/s^2])
MANIFOLD_TOLERANCE = 1e-6


@functools.lru_cache(maxsize=16)
def _settle_integrator(params: TransientVariatorParams, mode: str) -> tuple[Any, list[str]]:
    """CVODES over :data:`SETTLE_TIME` of the belt closure's own equations, built once.

    States: those of the model without the actuator lags (forces are parameters).
    """
    names = [k for k in _STATE_KEYS if k != "forced_steady_state"
             and not (mode == "primary_speed" and k == "primary_speed")]
    xs, us = cs.SX.sym("x", len(names)), cs.SX.sym("u", len(_INPUT_KEYS))
    x = {**dict(zip(names, cs.vertsplit(xs), strict=True)), "forced_steady_state": 0.0}
    u = dict(zip(_INPUT_KEYS, cs.vertsplit(us), strict=True))
    eq = equations(params, mode, x, u)
    ode = cs.vertcat(*(eq[f"d_{k}"] for k in names))
    integ = cs.integrator("settle", "cvodes", {"x": xs, "p": us, "ode": ode}, 0.0,
                          SETTLE_TIME, {"abstol": 1e-8, "reltol": 1e-6,
                                        "max_num_steps": 100_000})
    return integ, names


_SETTLED = ("belt_speed", "free_speed", "primary_wedge_centre", "secondary_wedge_centre",
            "primary_radial_speed")
_FIXED = ("primary_radius", "secondary_radius", "fixed_speed", "input_torque", "load_torque",
          "primary_force", "secondary_force")


@functools.lru_cache(maxsize=16)
def _manifold_newton(params: TransientVariatorParams, mode: str) -> Any:
    """Newton on the slow manifold, built once: ``(guess, fixed) -> unknowns``.

    Unknowns :data:`_SETTLED` (``free_speed``: ``w1``, or ``w2`` when ``w1`` is prescribed),
    fixed values :data:`_FIXED`; equations: both slips ``u_j`` stationary, the wedge centres
    at the pressure resultants (eq. 2.28), no sheave acceleration.
    """
    y, q = cs.SX.sym("y", len(_SETTLED)), cs.SX.sym("q", len(_FIXED))
    yy = dict(zip(_SETTLED, cs.vertsplit(y), strict=True))
    qq = dict(zip(_FIXED, cs.vertsplit(q), strict=True))
    free, fixed = _free_fixed(mode)
    x = {"primary_radius": qq["primary_radius"], "secondary_radius": qq["secondary_radius"],
         f"{free}_speed": yy["free_speed"], f"{fixed}_speed": qq["fixed_speed"],
         "forced_steady_state": 0.0, **{k: yy[k] for k in _SETTLED if k != "free_speed"}}
    u = {k: qq[k] for k in ("input_torque", "load_torque", "primary_force", "secondary_force")}
    u["primary_speed"] = x["primary_speed"]
    eq = equations(params, mode, x, u)
    res = []
    for side in SIDES:
        speed, radius = x[f"{side}_speed"], x[f"{side}_radius"]
        surface = speed * radius
        rate = 0.0 if (side == "primary" and mode == "primary_speed") else eq[f"d_{side}_speed"]
        surface_rate = rate * radius + speed * eq[f"d_{side}_radius"]
        res.append((eq["d_belt_speed"] * surface - x["belt_speed"] * surface_rate) / surface**2)
    for side in SIDES:
        res.append(x[f"{side}_wedge_centre"] - wedge_centre(eq["wraps"][side][0]))
    res.append(eq["d_primary_radial_speed"])
    residual = cs.Function("residual", [y, q], [cs.vertcat(*res)])
    return (cs.rootfinder("slow_manifold", "newton", residual,
                          {"error_on_fail": False, "abstol": 1e-12, "max_iter": 30}), residual)


def _free_fixed(mode: str) -> tuple[str, str]:
    """The pulley whose speed is free in the settling and the one whose speed is kept."""
    return ("secondary", "primary") if mode == "primary_speed" else ("primary", "secondary")


def _settle(params: TransientVariatorParams, mode: str, x: dict[str, float],
            u: dict[str, float]) -> dict[str, float]:
    """Put the fast variables on their slow manifold at the given forces.

    First Newton on the slow-manifold equations (:func:`_manifold_newton`) from zero slip;
    where that does not converge, the model's own equations run for :data:`SETTLE_TIME` from
    the case's state and the belt speed, the primary radial speed and the wedge centres are
    taken from the end of that run (then polished by Newton),
    with the pulley speeds and radii of the case: the belt speed keeps the settled slip of
    the pulley whose speed is fixed (``w2``, or ``w1`` when it is prescribed) and the other
    pulley's speed the settled slip of that pulley.
    """
    free, fixed = _free_fixed(mode)
    direct = _newton_on_manifold(params, mode, x, u, {
        "belt_speed": x[f"{fixed}_speed"] * x[f"{fixed}_radius"],
        f"{free}_speed": x[f"{fixed}_speed"] * x[f"{fixed}_radius"] / x[f"{free}_radius"]})
    if direct is not None:  # Newton from zero slip converged: no settling run needed
        return direct
    integ, names = _settle_integrator(params, mode)
    values = {**x, **u}
    try:
        end = np.asarray(integ(x0=[values[k] for k in names],
                               p=[values[k] for k in _INPUT_KEYS])["xf"]).ravel()
    except RuntimeError as err:
        raise ValueError(f"initial_conditions(settled=True): the settling run failed ({err}); "
                         "use settled=False to start from the case's state") from err
    after = dict(zip(names, end, strict=True))
    if mode == "primary_speed":
        after["primary_speed"] = u["primary_speed"]

    def slip(side: str) -> float:
        return after["belt_speed"] / (after[f"{side}_speed"] * after[f"{side}_radius"]) - 1.0

    belt = (1.0 + slip(fixed)) * x[f"{fixed}_speed"] * x[f"{fixed}_radius"]
    found = {"belt_speed": belt,
             f"{free}_speed": belt / ((1.0 + slip(free)) * x[f"{free}_radius"]),
             **{k: float(after[k]) for k in ("primary_radial_speed", "primary_wedge_centre",
                                              "secondary_wedge_centre")}}
    if not all(np.isfinite(list(found.values()))):
        raise ValueError("initial_conditions(settled=True): the settling run ended in "
                         f"non-finite values {found}; use settled=False")
    # polish on the slow manifold by Newton from there (kept only if it converged nearby)
    return _newton_on_manifold(params, mode, x, u, found) or found


def _newton_on_manifold(params: TransientVariatorParams, mode: str, x: dict[str, float],
                        u: dict[str, float], guess: dict[str, float]) -> dict[str, float] | None:
    """Newton on the slow manifold from ``guess`` (over ``x``); None unless it converged.

    Converged means: finite, the residual below :data:`MANIFOLD_TOLERANCE` and the speeds
    within 5 % of the guess (not another branch).
    """
    free, fixed = _free_fixed(mode)
    values = {**x, **u, **guess, "free_speed": guess.get(f"{free}_speed", x[f"{free}_speed"]),
              "fixed_speed": x[f"{fixed}_speed"]}
    start = np.array([values[k] for k in _SETTLED])
    fixed_values = [values[k] for k in _FIXED]
    solver, residual = _manifold_newton(params, mode)
    sol = np.asarray(solver(start, fixed_values)).ravel()
    if not np.all(np.isfinite(sol)):
        return None
    worst = float(np.max(np.abs(np.asarray(residual(sol, fixed_values)))))
    near = np.all(np.abs(sol[:2] - start[:2]) <= 0.05 * np.abs(start[:2]))
    inside = all(0.0 <= sol[i] <= float(a) for i, a in zip(
        (2, 3), geometry.wrap_angles(x["primary_radius"], x["secondary_radius"],
                                     params.center_distance), strict=True))
    if not (worst < MANIFOLD_TOLERANCE and near and inside):
        return None
    found = dict(zip(_SETTLED, (float(v) for v in sol), strict=True))
    found[f"{free}_speed"] = found.pop("free_speed")
    return found


def initial_conditions(params: TransientVariatorParams, case: TransientCase,
                       mode: str = "secondary_force", *, settled: bool = True,
                       primary_force: float | None = None, iterations: int = 60
                       ) -> dict[str, float]:
    """Start values of the states and the held primary force.

    Both pulleys start at the same belt speed (``w1 r1 = w2 r2``, seed 000's ``main.m``) and
    the primary's radial speed is the case's, ``r1_dot = -(alpha2 / alpha1) r2_dot``; the
    wedge centres are first found by fixed-point iteration of eq. 2.28 (it contracts).  With
    ``settled`` the fast variables (belt speed and slips, primary radial speed, wedge
    centres) are then put on the slow manifold at the same forces (:func:`_settle`), so the
    run starts without the microsecond slip transient; otherwise it starts from the case's
    state.
    ``primary_force`` is the axial force the primary wrap needs in the case's state (belt
    speed ``v w2 r2`` with the case's slip parameter ``v`` and radial velocity, seed 000's
    ``main.m``), unless ``primary_force`` [N] gives it; Modes A and B hold it, Mode
    ``"forces"`` uses it as the default command.

    Parameters
    ----------
    params : TransientVariatorParams
        Variator data.
    case : TransientCase
        Initial conditions and loading.
    mode : {"secondary_force", "primary_speed", "forces"}
        Which quantities are prescribed.
    settled : bool
        Start on the slow manifold (see above).
    primary_force : float, optional
        Held primary axial force [N] (default: what the wrap needs in the case's state).
    iterations : int
        Fixed-point iterations of eq. 2.28 for the wedge centres.

    Returns
    -------
    dict
        States and ``primary_force`` [N].

    Raises
    ------
    ValueError
        Bad inputs (see :func:`~cvt_casadi.components.variator_transient.check_inputs`), a
        start at which the primary needs no positive axial force, or no settled start.
    """
    check_inputs(params, case, mode)
    r1, r2 = case.primary_radius, case.secondary_radius
    w1, w2, v = _initial_speeds(case, mode)
    alpha1, alpha2 = geometry.wrap_angles(r1, r2, params.center_distance)
    x = {"primary_radius": r1, "secondary_radius": r2, "primary_speed": w1,
         "secondary_speed": w2, "belt_speed": v, "forced_steady_state": 0.0,
         "primary_radial_speed": float(-alpha2 / alpha1 * case.secondary_radial_velocity),
         "primary_wedge_centre": 0.5 * float(alpha1),
         "secondary_wedge_centre": 0.5 * float(alpha2)}
    u = {"input_torque": case.input_torque, "load_torque": case.load_torque,
         "primary_speed": w1, "primary_force": 1.0, "secondary_force": case.secondary_force}
    centres = _centre_map(params, mode)
    values = [x[k] for k in _STATE_KEYS] + [u[k] for k in _INPUT_KEYS]
    for _ in range(iterations):  # the fixed point of eq. 2.28 (it contracts)
        new, demand = (np.asarray(v).ravel() for v in centres(values))
        values[_STATE_KEYS.index("primary_wedge_centre")] = new[0]
        values[_STATE_KEYS.index("secondary_wedge_centre")] = new[1]
    x.update(primary_wedge_centre=float(new[0]), secondary_wedge_centre=float(new[1]))
    u["primary_force"] = (float(centres(values)[1]) if primary_force is None
                          else float(primary_force))
    demand = u["primary_force"]
    if not demand > 0.0:
        raise ValueError(f"TransientCase: the primary wrap needs an axial force of {demand:.4g} N "
                         "at the initial state (must be > 0): the secondary_force or the "
                         "initial radial velocity is out of range")
    if settled:
        x.update(_settle(params, mode, x, u))
    return {**x, "primary_force": demand,
            "primary_actuator_force": demand, "secondary_actuator_force": case.secondary_force}


def belt_variator_model(params: TransientVariatorParams, case: TransientCase,
                        mode: str = "secondary_force", *, name: str | None = None,
                        settled: bool = True) -> Model:
    """Build the belt closure of the transient variator as a :class:`~cvt_casadi.model.Model`.

    Parameters
    ----------
    params : TransientVariatorParams
        Geometry, materials, deformation ``deformation_amplitude``, grid ``wrap_nodes`` and
        regularisation data.
    case : TransientCase
        Initial conditions and the default loading (inputs keep these as defaults).
    mode : {"secondary_force", "primary_speed", "forces"}
        Which quantities are prescribed (see the module docstring).
    name : str, optional
        Model name (default ``"belt_variator_<mode>"``).
    settled : bool
        Start on the slow manifold (see :func:`initial_conditions`).

    Returns
    -------
    Model
        An ODE model (CVODES) with the radius-limit events and the terminal guards.

    Raises
    ------
    ValueError
        Unknown mode, a self-locking wedge, initial radii outside the limits, or an initial
        state at which the primary wrap needs no positive axial force.
    """
    p = params
    start = initial_conditions(p, case, mode, settled=settled)
    b = signals.model_builder(name or f"belt_variator_{mode}", "SX")
    x = {k: b.state(k, start=start[k]) for k in ("primary_radius", "secondary_radius")}
    if mode != "primary_speed":
        x["primary_speed"] = b.state("primary_speed", start=start["primary_speed"])
    for k in ("secondary_speed", "belt_speed", "primary_radial_speed", "primary_wedge_centre",
              "secondary_wedge_centre"):
        x[k] = b.state(k, start=start[k])
    x["forced_steady_state"] = b.state("forced_steady_state", start=0.0)
    u: dict[str, Any] = {}
    if mode != "primary_speed":
        u["input_torque"] = b.input("input_torque", default=case.input_torque,
                                    description="T_in on the primary pulley")
    else:
        u["primary_speed"] = b.input("primary_speed", default=case.primary_speed,
                                     bounds=(0.0, 2e3),
                                     description="w1: prescribed primary pulley speed")
    u["load_torque"] = b.input("load_torque", default=case.load_torque,
                               description="T_load on the secondary pulley")
    force_bounds = (0.0, 1e7)
    commands = {"secondary": b.input("secondary_force_command", default=case.secondary_force,
                                     bounds=force_bounds,
                                     description="Fz2 commanded (before the actuator lag)")}
    if mode == "forces":
        commands["primary"] = b.input("primary_force_command",
                                      default=start["primary_force"], bounds=force_bounds,
                                      description="Fz1 commanded (before the actuator lag)")
        u["primary_force"] = None
    else:  # held (Modes A and B); a parameter, so one model serves every case
        u["primary_force"] = b.parameter(
            HELD_FORCE, start["primary_force"], "N", bounds=(0.0, math.inf),
            description="primary axial force held in Modes A and B (initial_conditions)")
    for side, command in commands.items():
        force = b.state(f"{side}_actuator_force", start=start[f"{side}_actuator_force"])
        b.ode(f"{side}_actuator_force", (command - force) / p.actuator_time_constant)
        u[f"{side}_force"] = force
    eq = equations(p, mode, x, u)
    for k in x:
        if k == "forced_steady_state":
            b.ode(k, 0.0 * x[k])
        else:
            b.ode(k, eq[f"d_{k}"])

    locked = x["forced_steady_state"]
    lo = p.lower_limit_factor * p.min_radius
    hi = p.upper_limit_factor * p.max_radius
    lock = {"forced_steady_state": 1.0 + 0.0 * locked, "primary_radial_speed": 0.0 * locked}
    for side in SIDES:
        radius = x[f"{side}_radius"]
        b.event(f"{side}_radius_min", radius - lo + locked, lock,
                description=f"{side} radius reaches {p.lower_limit_factor:g} r_min")
        b.event(f"{side}_radius_max", hi - radius + locked, lock,
                description=f"{side} radius reaches {p.upper_limit_factor:g} r_max")
    limit = p.gross_slip_limit
    guards = {"secondary_pulley_stalled": x["secondary_speed"] - p.stall_speed}
    if mode != "primary_speed":
        guards["primary_pulley_stalled"] = x["primary_speed"] - p.stall_speed
    for side in SIDES:
        slip = eq[f"{side}_tangential_slip"]
        guards.update({f"{side}_gross_slip_low": slip + limit,
                       f"{side}_gross_slip_high": limit - slip,
                       f"{side}_self_locking": eq[f"{side}_min_wedge"] - p.self_locking_margin,
                       f"{side}_contact_lost": eq[f"{side}_min_pressure"]})
    for label, indicator in guards.items():
        b.event(label, indicator, terminal=True,
                description="guard: wedge self-locking" if "locking" in label
                else "guard: belt left the sheave flanks (p < 0 on the wrap)"
                if "contact" in label else "guard: transmission lost")

    skip = {"wraps", "primary_min_wedge", "secondary_min_wedge"}
    for key, value in eq.items():
        if key.startswith("d_") or key in skip or key in x:
            continue
        if key == "input_torque" and mode != "primary_speed":
            continue
        b.output(key, value)
    shifting = cs.fabs(eq["secondary_radial_speed"]) > SHIFT_SPEED_THRESHOLD
    b.output("phase", cs.if_else(locked > 0.5, 2.0, cs.if_else(shifting, 1.0, 0.0)))
    return b.build()


def wrap_profiles(params: TransientVariatorParams, mode: str, state: dict[str, float],
                  inputs: dict[str, float]) -> dict[str, dict[str, np.ndarray]]:
    """Distributions along both wraps at one instant (for plots).

    Parameters
    ----------
    params : TransientVariatorParams
        Variator data.
    mode : str
        The model's mode.
    state : dict
        States by name (e.g. one row of a result) [SI].
    inputs : dict
        ``input_torque``/``primary_speed``, ``load_torque`` [N m, rad/s] and the applied axial
        forces ``primary_force``, ``secondary_force`` [N].

    Returns
    -------
    dict
        Per side: ``theta`` [rad], ``pull`` ``F = T - Q`` [N], ``band_tension`` ``T`` [N],
        ``compression`` ``Q`` [N], ``pressure`` (normal force per radian per sheave) [N],
        ``friction`` (tangential friction on the belt per radian, both sheaves) [N] and
        ``sliding_angle`` [rad].
    """
    eq = equations(params, mode, state, inputs)
    sigma = params.band_mass_per_length + params.element_mass_per_length
    tension = float(eq["band_tension"])
    out = {}
    for side, (w, g, normal) in eq["wraps"].items():
        pull = np.asarray(cs.DM(g)).ravel() + sigma * state["belt_speed"] ** 2
        friction = (2.0 * params.pulley_friction_coefficient * np.asarray(cs.DM(normal))
                    * np.asarray(cs.DM(w["sin"] / w["q"]))).ravel()
        out[side] = {"theta": np.asarray(cs.DM(w["theta"])).ravel(), "pull": pull,
                     "band_tension": np.full_like(pull, tension),
                     "compression": tension - pull,
                     "pressure": np.asarray(cs.DM(normal)).ravel(),
                     "friction": -friction,
                     "sliding_angle": np.arctan2(np.asarray(cs.DM(w["v_t"])).ravel(),
                                                 np.asarray(cs.DM(w["v_r"])).ravel())}
    return out
