"""Transient belt-element variator of seed 000 (Bhate 2009, after Srivastava & Haque), repaired.

The seed's physics is kept: per pulley ``j`` (1 = primary/driver, 2 = secondary/driven) the
belt radius ``r_j``, pulley speed ``w_j``, slip parameter ``v_j`` (belt angular speed / pulley
speed), the tracked element's angle ``theta_j`` on the wrap, band tension ``T_j`` and element
compression ``Q_j``, integrated along the element path (``dT/dt = dT/dtheta * theta_dot``);
the sliding angle ``psi_j`` of the sliding velocity ``(r_dot, r w (v - 1))``, the slope angle
``phi_j = atan(r_dot / (r v w))``, the sliding-plane sheave angle
``beta_s = atan(tan(beta) cos(psi))``, the coefficients ``lambda_j1``, ``lambda_j2``, the normal
force per radian ``dN_j`` and the band-element normal force ``dF_j`` (seed 000, chapter 2,
eqs. 1-15, and the MATLAB code of Appendix B: ``transt.m``).

What is repaired (see the transient-model issue; each point is marked ``REPAIR`` below):

1. The radial balance is Newton's radial law *with* the radial acceleration: the belt's radial
   speed is a state, ``m r r_ddot = -f`` with
   ``f = T - Q - 2 dN lambda_2 - m (V^2 + r_dot^2)``, ``m = rho_b + rho_e``; no root-find per
   step.  The other radius follows from constant belt length, ``r1_dot = -r2_dot alpha2 /
   alpha1`` (seed 000 eq. 6).
2. The axial force acts through the movable sheave: mass ``M_s``, an equivalent viscous
   resistance ``c_s`` (oil flow and seals) and a first-order actuator lag.  The sheave stroke
   ``x = 2 tan(beta) (r - r_min)`` ties sheave and belt, so the sheave's inertia adds to the
   belt's and ``c_s`` bounds the shift speed.
3. Entry continuity, the thesis' own hypothesis (chapter 2): when the element leaves a wrap the
   next one enters with the band tension and element compression of the element leaving the
   other pulley at that instant (extrapolated along that wrap with the current gradient),
   instead of the code's cumulative reset ``T1 += dT2 alpha2``.
4. The band-element friction direction comes from the relative band/element speed: the band
   pack runs at one speed, ``band_offset`` above the element pitch line, so it slides on the
   saddles in opposite directions on the two pulleys (this reproduces the code's
   ``sign(r2 - r1)`` rule where the belt speeds are equal, and vanishes at ratio 1).
5. Coulomb stick/slip is regularised: the friction direction cosines are
   ``(r_dot, s) / sqrt(r_dot^2 + s^2 + eps^2)`` with ``eps = sliding_speed_width``;
   ``tanh(Delta / band_sliding_width)`` for the band.  ``T, Q >= 0`` are smooth floors of
   width ``force_floor_width`` (the code's saturation at 10 N).
6. Guards with clear status: terminal events for loss of transmission (a pulley below
   ``speed_floor`` or a slip parameter leaving ``slip_parameter_band``, the code's loop
   condition ``w > 0, v > 0``), for loss of flank contact (a normal force ``dN`` reaching
   zero: a sheave cannot pull the belt) and for self-locking
   (``lambda_2`` below ``self_locking_margin``); the radius limits
   (``1.1 r_min``, ``0.9 r_max``) start the forced steady state (radii frozen) by an event.

Signal names follow :mod:`cvt_casadi.signals`: pulley 1 (the thesis' driver) is the
``primary``, pulley 2 (driven) the ``secondary``; ``ratio`` is the geometric ratio
``G = r2 / r1``, ``speed_ratio`` is ``w1 / w2``; ``<side>_force_command`` is the commanded
axial force, ``<side>_actuator_force`` the force at the sheave after the actuator lag (a
state) and ``<side>_force`` the axial force on the sheave ``Fz`` (an output, computed or
applied).

Modes: ``"secondary_force"`` (Mode B, chapter 4, the appendix code: ``Fz2``, ``T_in``,
``T_load`` given, ``Fz1`` computed from the primary's quasi-static radial balance),
``"primary_speed"`` (Mode A, chapter 3: ``w1`` prescribed, the primary torque balance is
algebraic and gives ``dN1``; both axial forces are outputs) and ``"forces"`` (both axial
forces are inputs; the two radial balances are coupled by the belt-length constraint force).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as cs

from .. import geometry, signals
from .._math import backend, smooth_abs, smooth_step
from ..model import Model
from ..parameters import TransientCase, TransientVariatorParams
from .transient_common import CLOSURES, MODES, check_inputs  # noqa: F401 (MODES re-exported)
from .variator_belt import belt_variator_model

SHIFT_SPEED_THRESHOLD = 0.05  # m/s: |r_dot| above this counts as "shift" in the phase output
_RATE_WIDTH = 1.0  # N/s: smoothing of the sign of T/Q rates in the floors
_INITIAL_ELEMENT_ANGLE = 1e-3  # rad, as the thesis' theta(1) = 1e-3


@dataclass
class PulleyState:
    """Kinematic and contact quantities of one pulley (all floats or all CasADi).

    Attributes
    ----------
    belt_speed : float or casadi expression
        Belt speed ``r v w`` [m/s].
    sliding_speed_tangential : float or casadi expression
        Tangential sliding speed ``r w (v - 1)`` [m/s].
    cos_psi, sin_psi : float or casadi expression
        Regularised direction cosines of the sliding velocity [-].
    psi : float or casadi expression
        Sliding angle [rad].
    phi : float or casadi expression
        Slope angle ``atan(r_dot / (r v w))`` [rad].
    beta_s : float or casadi expression
        Sheave angle in the sliding plane [rad].
    lambda_1, lambda_2 : float or casadi expression
        Coefficients of the tangential and radial balances [-].
    axial_factor : float or casadi expression
        ``cos(beta) + mu_b sin(beta_s)`` of eq. 12 [-].
    """

    belt_speed: Any
    sliding_speed_tangential: Any
    cos_psi: Any
    sin_psi: Any
    psi: Any
    phi: Any
    beta_s: Any
    lambda_1: Any
    lambda_2: Any
    axial_factor: Any


def pulley_state(radius: Any, radial_speed: Any, slip_parameter: Any, speed: Any,
                 params: TransientVariatorParams) -> PulleyState:
    """Sliding geometry and the coefficients ``lambda_1``, ``lambda_2`` of one pulley.

    Seed 000 ``transt.m``: ``psi = myangle(r_dot, r w (v - 1))``,
    ``phi = atan(r_dot / (r v w))``, ``beta_s = atan(tan(beta) cos(psi))``,
    ``lambda_1 = sin(beta) sin(phi) - mu_b cos(beta_s) sin(phi + psi)``,
    ``lambda_2 = sin(beta) cos(phi) - mu_b cos(beta_s) cos(phi + psi)``; the axial factor
    ``cos(beta) + mu_b sin(beta_s)`` of eq. 12.  REPAIR 5: the direction cosines of the
    sliding velocity are regularised with ``sliding_speed_width``.

    Parameters
    ----------
    radius : float or casadi expression
        Belt pitch radius ``r`` [m].
    radial_speed : float or casadi expression
        ``r_dot`` [m/s].
    slip_parameter : float or casadi expression
        ``v``, belt angular speed / pulley speed [-].
    speed : float or casadi expression
        Pulley speed ``w`` [rad/s].
    params : TransientVariatorParams
        Friction pair, groove and regularisation.
    """
    m = backend(radius, radial_speed, slip_parameter, speed)
    beta, mu = params.sheave_half_angle, params.pulley_friction_coefficient
    belt_speed = radius * slip_parameter * speed
    tangential = radius * speed * (slip_parameter - 1.0)
    norm = m.sqrt(radial_speed**2 + tangential**2 + params.sliding_speed_width**2)
    cos_psi, sin_psi = radial_speed / norm, tangential / norm
    psi = m.atan2(tangential, radial_speed)
    phi = m.atan(radial_speed / belt_speed)
    beta_s = m.atan(math.tan(beta) * cos_psi)
    sin_phi_psi = m.sin(phi) * cos_psi + m.cos(phi) * sin_psi
    cos_phi_psi = m.cos(phi) * cos_psi - m.sin(phi) * sin_psi
    lambda_1 = math.sin(beta) * m.sin(phi) - mu * m.cos(beta_s) * sin_phi_psi
    lambda_2 = math.sin(beta) * m.cos(phi) - mu * m.cos(beta_s) * cos_phi_psi
    axial = math.cos(beta) + mu * m.sin(beta_s)
    return PulleyState(belt_speed, tangential, cos_psi, sin_psi, psi, phi, beta_s, lambda_1,
                       lambda_2, axial)


def radial_residual(tension: Any, compression: Any, normal_force: Any, state: PulleyState,
                    radial_speed: Any, params: TransientVariatorParams) -> Any:
    """Radial force balance per radian without the radial acceleration, ``f`` [N].

    ``f = T - Q - 2 dN lambda_2 - (rho_b + rho_e)((r v w)^2 + r_dot^2)`` (seed 000 ``r2dot.m``
    and the ``dN1`` line of ``transt.m``).  The belt accelerates radially by ``-f / (m r)``.

    Parameters
    ----------
    tension, compression : float or casadi expression
        Band tension ``T`` and element compression ``Q`` [N].
    normal_force : float or casadi expression
        Normal force per radian ``dN`` [N].
    state : PulleyState
        The pulley's sliding geometry.
    radial_speed : float or casadi expression
        ``r_dot`` [m/s].
    params : TransientVariatorParams
        Masses per length.
    """
    m_belt = params.band_mass_per_length + params.element_mass_per_length
    return (tension - compression - 2.0 * normal_force * state.lambda_2
            - m_belt * (state.belt_speed**2 + radial_speed**2))


def friction_torque(radius: Any, wrap: Any, normal_force: Any, state: PulleyState,
                    params: TransientVariatorParams) -> Any:
    """Belt friction torque on a pulley ``2 mu_b r alpha cos(beta_s) sin(psi) dN`` [N m].

    Seed 000 eq. 13 (``w1dot``/``w2dot`` lines of ``transt.m``), uniform pressure on the wrap.

    Parameters
    ----------
    radius : float or casadi expression
        Belt pitch radius [m].
    wrap : float or casadi expression
        Wrap angle [rad].
    normal_force : float or casadi expression
        Normal force per radian ``dN`` [N].
    state : PulleyState
        The pulley's sliding geometry.
    params : TransientVariatorParams
        Friction pair.
    """
    m = backend(radius, normal_force)
    return (2.0 * params.pulley_friction_coefficient * radius * wrap * m.cos(state.beta_s)
            * state.sin_psi * normal_force)


def band_element_force(compression: Any, normal_force: Any, state: PulleyState,
                       radial_speed: Any, params: TransientVariatorParams) -> Any:
    """Normal force per radian between band pack and elements ``dF`` [N] (``transt.m``).

    Parameters
    ----------
    compression : float or casadi expression
        Element compression ``Q`` [N].
    normal_force : float or casadi expression
        Normal force per radian ``dN`` [N].
    state : PulleyState
        The pulley's sliding geometry.
    radial_speed : float or casadi expression
        ``r_dot`` [m/s].
    params : TransientVariatorParams
        Element mass per length.
    """
    return (params.element_mass_per_length * (state.belt_speed**2 + radial_speed**2)
            + 2.0 * normal_force * state.lambda_2 + compression)


def band_sliding_directions(belt_speed_1: Any, belt_speed_2: Any, r1: Any, r2: Any,
                            params: TransientVariatorParams) -> tuple[Any, Any]:
    """Regularised direction of the band's sliding on the element saddles, per pulley.

    REPAIR 4: the saddle speed on pulley ``j`` is ``V_j (1 + delta / r_j)``; the band runs at
    the mean saddle speed; ``tanh((V_band - saddle_j) / band_sliding_width)``.

    Parameters
    ----------
    belt_speed_1, belt_speed_2 : float or casadi expression
        Belt speeds on the two pulleys [m/s].
    r1, r2 : float or casadi expression
        Belt pitch radii [m].
    params : TransientVariatorParams
        Band offset and sliding width.
    """
    m = backend(belt_speed_1, r1)
    delta, width = params.band_offset, params.band_sliding_width
    saddle_1 = belt_speed_1 * (1.0 + delta / r1)
    saddle_2 = belt_speed_2 * (1.0 + delta / r2)
    band = 0.5 * (saddle_1 + saddle_2)
    return m.tanh((band - saddle_1) / width), m.tanh((band - saddle_2) / width)


def wrap_gradients(normal_force: Any, state: PulleyState, band_force: Any, direction: Any,
                   params: TransientVariatorParams) -> tuple[Any, Any]:
    """``dT/dtheta`` and ``dQ/dtheta`` along the wrap [N/rad] (seed 000 ``transt.m``).

    ``dT/dtheta = mu_a |dF| d``, ``dQ/dtheta = -2 dN lambda_1 - mu_a |dF| d`` with ``d`` the
    band sliding direction (REPAIR 4).

    Parameters
    ----------
    normal_force : float or casadi expression
        Normal force per radian ``dN`` [N].
    state : PulleyState
        The pulley's sliding geometry.
    band_force : float or casadi expression
        Band-element normal force per radian ``dF`` [N].
    direction : float or casadi expression
        Band sliding direction in ``[-1, 1]`` [-].
    params : TransientVariatorParams
        Band friction coefficient.
    """
    friction = params.band_friction_coefficient * smooth_abs(band_force, 1.0) * direction
    return friction, -2.0 * normal_force * state.lambda_1 - friction


def _floored_rate(rate: Any, value: Any, params: TransientVariatorParams) -> Any:
    """A rate that cannot drive ``value`` below zero (smooth floor, REPAIR 5)."""
    m = backend(rate, value)
    up = smooth_step(rate, _RATE_WIDTH)
    return rate * (up + (1.0 - up) * m.tanh(m.fmax(value, 0.0) / params.force_floor_width))


def initial_state(params: TransientVariatorParams, case: TransientCase,
                  mode: str = "secondary_force") -> dict[str, float]:
    """Consistent start values of all states for ``case`` (seed 000 ``main.m``).

    Both belt speeds are equal (``w1 = r2 w2 / r1``, or ``w2 = r1 w1 / r2`` when the primary
    speed is prescribed); the secondary band tension follows from the secondary radial balance
    ``T2 = Q2 + 2 lambda_22 dN2 + m ((r2 v2 w2)^2 + r2_dot^2)`` with
    ``dN2 = Fz2 / (alpha2 (cos(beta) + mu_b sin(beta_s2)))``; ``T1 = tension_ratio T2``,
    ``Q1 = compression_ratio Q2``; in the force-input mode the primary force is the one that
    holds the primary's radial balance.

    Parameters
    ----------
    params : TransientVariatorParams
        Variator data.
    case : TransientCase
        Initial conditions and loading.
    mode : {"secondary_force", "primary_speed", "forces"}
        Which quantities are prescribed.

    Returns
    -------
    dict
        Start value of every state by name (SI units).
    """
    r1, r2 = case.primary_radius, case.secondary_radius
    alpha1, alpha2 = geometry.wrap_angles(r1, r2, params.center_distance)
    r2dot = case.secondary_radial_velocity
    r1dot = -r2dot * alpha2 / alpha1
    v = case.slip_parameter
    if mode == "primary_speed":
        w1 = case.primary_speed
        w2 = r1 * w1 / r2
    else:
        w2 = case.secondary_speed
        w1 = r2 * w2 / r1
    s2 = pulley_state(r2, r2dot, v, w2, params)
    dn2 = case.secondary_force / (alpha2 * s2.axial_factor)
    t2 = float(-radial_residual(0.0, case.secondary_compression, dn2, s2, r2dot, params))
    t1, q1 = case.tension_ratio * t2, case.compression_ratio * case.secondary_compression
    state = {"primary_radius": r1, "secondary_radius": r2, "secondary_speed": w2,
             "primary_slip_parameter": v, "secondary_slip_parameter": v,
             "primary_element_angle": _INITIAL_ELEMENT_ANGLE,
             "secondary_element_angle": _INITIAL_ELEMENT_ANGLE,
             "primary_band_tension": t1, "primary_element_compression": q1,
             "secondary_band_tension": t2,
             "secondary_element_compression": case.secondary_compression,
             "forced_steady_state": 0.0}
    if mode == "primary_speed":
        state["primary_radial_speed"] = r1dot
    else:
        state.update(secondary_radial_speed=r2dot, primary_speed=w1,
                     secondary_actuator_force=case.secondary_force)
    if mode == "forces":
        s1 = pulley_state(r1, r1dot, v, w1, params)
        dn1 = radial_residual(t1, q1, 0.0, s1, r1dot, params) / (2.0 * s1.lambda_2)
        state["primary_actuator_force"] = float(dn1 * alpha1 * s1.axial_factor)
    return {k: float(val) for k, val in state.items()}


def transient_variator_model(params: TransientVariatorParams, case: TransientCase,
                             mode: str = "secondary_force", *, closure: str = "belt",
                             name: str | None = None, symbol_type: str = "SX") -> Model:
    """Build the transient belt-element variator as a :class:`~cvt_casadi.model.Model`.

    ``closure="belt"`` (default) is the power-conserving model of
    :mod:`~cvt_casadi.components.variator_belt` (belt momentum, distributed CMM wrap, creep
    shift); ``"tracked_element"`` is seed 000's closure (one tracked element, kinematic belt
    speeds) with the repairs listed in this module's docstring, kept for comparison.

    Parameters
    ----------
    params : TransientVariatorParams
        Geometry, materials, sheave and regularisation data.
    case : TransientCase
        Initial conditions and the default loading (inputs keep these as defaults).
    mode : {"secondary_force", "primary_speed", "forces"}
        Which quantities are prescribed (see the module docstring).
    closure : {"belt", "tracked_element"}
        The model of the belt (see above).
    name : str, optional
        Model name (default ``"transient_variator_<mode>"``, ``"belt_variator_<mode>"``).
    symbol_type : {"SX", "MX"}
        CasADi symbol class (the belt closure is built with SX).

    Returns
    -------
    Model
        With zero-crossing events for the wrap exits, the radius limits and the guards.

    Raises
    ------
    ValueError
        Unknown mode, a self-locking wedge, or initial radii outside the limits.
    """
    if closure not in CLOSURES:
        raise ValueError(f"closure = {closure!r} is not allowed: must be one of {list(CLOSURES)}")
    if closure == "belt":
        return belt_variator_model(params, case, mode, name=name)
    check_inputs(params, case, mode)
    p = params
    a, beta = p.center_distance, p.sheave_half_angle
    m_belt = p.band_mass_per_length + p.element_mass_per_length
    m_radial = p.radial_inertia_factor * m_belt  # mass in the m r r_ddot terms only
    stroke = 2.0 * math.tan(beta)  # sheave stroke per unit radius change
    # units, nominals and descriptions come from the vocabulary (cvt_casadi.signals)
    b = signals.model_builder(name or f"transient_variator_{mode}", symbol_type)

    start = initial_state(p, case, mode)

    # -- states (seed 000 symbols: r, r_dot, w, v, theta, T, Q; 1 primary, 2 secondary) ---
    r1 = b.state("primary_radius", start=start["primary_radius"])
    r2 = b.state("secondary_radius", start=start["secondary_radius"])
    m = backend(r1)  # CasADi elementary functions
    if mode == "primary_speed":
        r1dot = b.state("primary_radial_speed", start=start["primary_radial_speed"])
    else:
        r2dot = b.state("secondary_radial_speed", start=start["secondary_radial_speed"])
    if mode != "primary_speed":
        w1 = b.state("primary_speed", start=start["primary_speed"])
    w2 = b.state("secondary_speed", start=start["secondary_speed"])
    v1 = b.state("primary_slip_parameter", start=start["primary_slip_parameter"])
    v2 = b.state("secondary_slip_parameter", start=start["secondary_slip_parameter"])
    th1 = b.state("primary_element_angle", start=start["primary_element_angle"])
    th2 = b.state("secondary_element_angle", start=start["secondary_element_angle"])
    t1 = b.state("primary_band_tension", start=start["primary_band_tension"])
    q1 = b.state("primary_element_compression", start=start["primary_element_compression"])
    t2 = b.state("secondary_band_tension", start=start["secondary_band_tension"])
    q2 = b.state("secondary_element_compression",
                 start=start["secondary_element_compression"])
    locked = b.state("forced_steady_state", start=0.0)

    # -- inputs ---------------------------------------------------------------------------
    t_in = b.input("input_torque", default=case.input_torque,
                   description="T_in on the primary pulley")
    t_load = b.input("load_torque", default=case.load_torque,
                     description="T_load on the secondary pulley")
    force_bounds = (0.0, 1e7)
    actuators = {}
    if mode in ("secondary_force", "forces"):
        actuators[2] = b.input("secondary_force_command", default=case.secondary_force,
                               bounds=force_bounds,
                               description="Fz2 commanded (before the actuator lag)")
    if mode == "forces":
        actuators[1] = b.input("primary_force_command", default=start["primary_actuator_force"],
                               bounds=force_bounds,
                               description="Fz1 commanded (before the actuator lag)")
    if mode == "primary_speed":
        w1 = b.input("primary_speed", default=case.primary_speed, bounds=(0.0, 2e3),
                     description="w1: prescribed primary pulley speed")
    forces = {}
    for j, command in actuators.items():
        side = "secondary" if j == 2 else "primary"
        forces[j] = b.state(f"{side}_actuator_force", start=start[f"{side}_actuator_force"])
        b.ode(f"{side}_actuator_force", (command - forces[j]) / p.actuator_time_constant)

    # -- geometry and kinematics ------------------------------------------------------------
    alpha1, alpha2 = geometry.wrap_angles(r1, r2, a)
    d = r2 - r1
    root = m.sqrt(a * a - d * d)
    free = 1.0 - locked
    if mode == "primary_speed":
        ratio_rate = alpha1 / alpha2  # r2_dot = -ratio_rate r1_dot
        r2dot = -ratio_rate * r1dot
    else:
        ratio_rate = alpha2 / alpha1  # r1_dot = -ratio_rate r2_dot
        r1dot = -ratio_rate * r2dot
    phi_dot = (r2dot - r1dot) / root  # d/dt asin(d/a)
    s1 = pulley_state(r1, r1dot, v1, w1, p)
    s2 = pulley_state(r2, r2dot, v2, w2, p)

    # -- radial dynamics and normal forces (REPAIR 1, 2) --------------------------------------
    c_s, m_s = p.sheave_damping, p.sheave_mass
    if mode == "secondary_force":
        # primary in quasi-static radial balance: f1(dN1) = 0 (seed 000 transt.m, dN1 line)
        dn1 = radial_residual(t1, q1, 0.0, s1, r1dot, p) / (2.0 * s1.lambda_2)
        k2 = 2.0 * s2.lambda_2 / (alpha2 * s2.axial_factor)
        rhs = (-radial_residual(t2, q2, 0.0, s2, r2dot, p)
               + k2 * (forces[2] - c_s * stroke * r2dot))
        r2ddot = free * rhs / (m_radial * r2 + k2 * m_s * stroke)
        dn2 = (forces[2] - m_s * stroke * r2ddot - c_s * stroke * r2dot) / (
            alpha2 * s2.axial_factor)
        g_dot = 4.0 * math.pi * phi_dot / alpha1**2
        r1ddot = -ratio_rate * r2ddot - g_dot * r2dot
        b.ode("secondary_radial_speed", r2ddot)
    elif mode == "forces":
        g_dot = 4.0 * math.pi * phi_dot / alpha1**2
        e1 = m_s * stroke * ratio_rate / (alpha1 * s1.axial_factor)
        e2 = m_s * stroke / (alpha2 * s2.axial_factor)
        n1 = (forces[1] - c_s * stroke * r1dot + m_s * stroke * g_dot * r2dot) / (
            alpha1 * s1.axial_factor)
        n2 = (forces[2] - c_s * stroke * r2dot) / (alpha2 * s2.axial_factor)
        p1 = radial_residual(t1, q1, 0.0, s1, r1dot, p)
        p2 = radial_residual(t2, q2, 0.0, s2, r2dot, p)
        num = (p2 - 2.0 * s2.lambda_2 * n2 - p1 + 2.0 * s1.lambda_2 * n1
               + m_radial * r1 * g_dot * r2dot)
        den = (m_radial * r1 * ratio_rate + m_radial * r2 + 2.0 * s1.lambda_2 * e1
               + 2.0 * s2.lambda_2 * e2)
        r2ddot = -free * num / den
        dn1 = n1 + e1 * r2ddot
        dn2 = n2 - e2 * r2ddot
        r1ddot = -ratio_rate * r2ddot - g_dot * r2dot
        b.ode("secondary_radial_speed", r2ddot)
    else:  # primary_speed: dN1 from the primary torque balance with w1 prescribed
        torque_per_dn1 = friction_torque(r1, alpha1, 1.0, s1, p)
        dn1 = -t_in / torque_per_dn1
        r1ddot = -free * radial_residual(t1, q1, dn1, s1, r1dot, p) / (m_radial * r1)
        dn2 = radial_residual(t2, q2, 0.0, s2, r2dot, p) / (2.0 * s2.lambda_2)
        h_dot = -4.0 * math.pi * phi_dot / alpha2**2
        r2ddot = -ratio_rate * r1ddot - h_dot * r1dot
        b.ode("primary_radial_speed", r1ddot)
    fz1 = alpha1 * s1.axial_factor * dn1 + m_s * stroke * r1ddot + c_s * stroke * r1dot
    fz2 = alpha2 * s2.axial_factor * dn2 + m_s * stroke * r2ddot + c_s * stroke * r2dot

    b.ode("primary_radius", free * r1dot)
    b.ode("secondary_radius", free * r2dot)
    b.ode("forced_steady_state", 0.0 * locked)

    # -- pulley speeds and slip parameters (seed 000 eqs. 13, 14) ------------------------------
    tau1 = friction_torque(r1, alpha1, dn1, s1, p)
    tau2 = friction_torque(r2, alpha2, dn2, s2, p)
    w2dot = (-t_load + tau2) / p.secondary_inertia
    if mode == "primary_speed":
        w1dot = 0.0 * w1  # prescribed speed (its own acceleration is neglected)
    else:
        w1dot = (t_in + tau1) / p.primary_inertia
        b.ode("primary_speed", w1dot)
    b.ode("secondary_speed", w2dot)
    v1dot = -(r1dot * v1 * w1 + r1 * v1 * w1dot) / (r1 * w1)
    v2dot = -(r2dot * v2 * w2 + r2 * v2 * w2dot) / (r2 * w2)
    b.ode("primary_slip_parameter", v1dot)
    b.ode("secondary_slip_parameter", v2dot)

    # -- element path: angle, tension, compression ---------------------------------------------
    th1dot, th2dot = v1 * w1, v2 * w2
    b.ode("primary_element_angle", th1dot)
    b.ode("secondary_element_angle", th2dot)
    dir1, dir2 = band_sliding_directions(s1.belt_speed, s2.belt_speed, r1, r2, p)
    df1 = band_element_force(q1, dn1, s1, r1dot, p)
    df2 = band_element_force(q2, dn2, s2, r2dot, p)
    dt1, dq1 = wrap_gradients(dn1, s1, df1, dir1, p)
    dt2, dq2 = wrap_gradients(dn2, s2, df2, dir2, p)
    b.ode("primary_band_tension", _floored_rate(dt1 * th1dot, t1, p))
    b.ode("primary_element_compression", _floored_rate(dq1 * th1dot, q1, p))
    b.ode("secondary_band_tension", _floored_rate(dt2 * th2dot, t2, p))
    b.ode("secondary_element_compression", _floored_rate(dq2 * th2dot, q2, p))

    # -- events: wrap exits with entry continuity (REPAIR 3), limits, guards (REPAIR 6) -------
    def entry(value, gradient, wrap, angle):
        return m.fmax(value + gradient * (wrap - angle), 0.0)

    wraps = {"primary": (alpha1, th1, t1, q1, dt1, dq1),
             "secondary": (alpha2, th2, t2, q2, dt2, dq2)}
    for side, other, leave, enter in (("primary", "secondary", "Q", "P with the values at S"),
                                      ("secondary", "primary", "S", "R with the values at Q")):
        wrap, angle = wraps[side][:2]
        o_wrap, o_angle, o_tension, o_compression, o_dt, o_dq = wraps[other]
        b.event(f"{side}_exit", wrap - angle,
                {f"{side}_element_angle": 0.0 * angle,
                 f"{side}_band_tension": entry(o_tension, o_dt, o_wrap, o_angle),
                 f"{side}_element_compression": entry(o_compression, o_dq, o_wrap, o_angle)},
                description=f"element leaves the {side} wrap at {leave}; the next enters at "
                            f"{enter}")
    radial_state = ("primary_radial_speed" if mode == "primary_speed"
                    else "secondary_radial_speed")
    lock = {"forced_steady_state": 1.0 + 0.0 * locked, radial_state: 0.0 * r1}
    lo = p.lower_limit_factor * p.min_radius
    hi = p.upper_limit_factor * p.max_radius
    for label, radius in (("primary", r1), ("secondary", r2)):
        b.event(f"{label}_radius_min", radius - lo + locked, lock,
                description=f"{label} radius reaches {p.lower_limit_factor:g} r_min")
        b.event(f"{label}_radius_max", hi - radius + locked, lock,
                description=f"{label} radius reaches {p.upper_limit_factor:g} r_max")
    v_lo, v_hi = p.slip_parameter_band
    guards = {"secondary_pulley_stalled": w2 - p.speed_floor,
              "primary_gross_slip_low": v1 - v_lo, "primary_gross_slip_high": v_hi - v1,
              "secondary_gross_slip_low": v2 - v_lo, "secondary_gross_slip_high": v_hi - v2,
              "primary_self_locking": s1.lambda_2 - p.self_locking_margin,
              "secondary_self_locking": s2.lambda_2 - p.self_locking_margin,
              # unilateral flank contact: a sheave cannot pull the belt (dN >= 0)
              "primary_contact_lost": dn1, "secondary_contact_lost": dn2}
    if mode != "primary_speed":
        guards["primary_pulley_stalled"] = w1 - p.speed_floor
    for label, indicator in guards.items():
        b.event(label, indicator, terminal=True,
                description="guard: wedge self-locking" if "locking" in label
                else "guard: belt left the sheave flanks (dN < 0)" if "contact" in label
                else "guard: transmission lost")

    # -- outputs -------------------------------------------------------------------------------
    if mode == "primary_speed":
        b.output("secondary_radial_speed", r2dot)
    else:
        b.output("primary_radial_speed", r1dot)
    b.output("ratio", r2 / r1)
    b.output("speed_ratio", w1 / w2)
    b.output("primary_wrap_angle", alpha1)
    b.output("secondary_wrap_angle", alpha2)
    b.output("belt_length", geometry.belt_length(r1, r2, a))
    b.output("primary_belt_speed", s1.belt_speed)
    b.output("secondary_belt_speed", s2.belt_speed)
    b.output("primary_force", fz1,
             description="Fz1: axial force on the primary sheave (computed or applied)")
    b.output("secondary_force", fz2,
             description="Fz2: axial force on the secondary sheave (computed or applied)")
    b.output("primary_normal_force", dn1)
    b.output("secondary_normal_force", dn2)
    b.output("primary_sliding_angle", cs.fmod(s1.psi + 2.0 * math.pi, 2.0 * math.pi))
    b.output("secondary_sliding_angle", cs.fmod(s2.psi + 2.0 * math.pi, 2.0 * math.pi))
    b.output("primary_slope_angle", s1.phi)
    b.output("secondary_slope_angle", s2.phi)
    b.output("primary_lambda_2", s1.lambda_2)
    b.output("secondary_lambda_2", s2.lambda_2)
    b.output("primary_friction_torque", tau1)
    b.output("secondary_friction_torque", tau2)
    b.output("primary_belt_acceleration", v1dot * w1 + v1 * w1dot)
    b.output("secondary_belt_acceleration", v2dot * w2 + v2 * w2dot)
    b.output("primary_belt_acceleration_uncoupled", v1 * w1dot)
    b.output("secondary_belt_acceleration_uncoupled", v2 * w2dot)
    b.output("primary_tension_gradient", dt1)
    b.output("secondary_tension_gradient", dt2)
    b.output("primary_compression_gradient", dq1)
    b.output("secondary_compression_gradient", dq2)
    shifting = cs.fabs(r2dot) > SHIFT_SPEED_THRESHOLD
    b.output("phase", cs.if_else(locked > 0.5, 2.0, cs.if_else(shifting, 1.0, 0.0)))
    return b.build()
