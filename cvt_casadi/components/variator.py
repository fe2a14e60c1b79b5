"""Control-oriented push-belt variator (DESIGN.md section 4; seeds 001, 003, 004).

States: geometric ratio ``i = R_s / R_p``, primary speed ``w_p``, secondary speed ``w_s``.
Inputs: clamping forces ``F_p``, ``F_s`` [N], input torque on the primary shaft ``T_in`` and
load torque on the secondary shaft ``T_out`` [N m].

* Slip ``nu = 1 - i w_s / w_p`` (seed 001 eq. 34 in this project's ratio convention).
* Traction curve ``lambda(nu) = T_p cos(beta) / (2 F_s R_p)`` (seed 001 eq. 33, Fig. 12 after
  Bonsen et al.): smooth, odd, linear in micro-slip, peak at a ratio-dependent slip, a
  plateau in macro-slip, written as a magic formula ``D sin(C atan(B nu))``.
* Torque capacity at both pulleys (:func:`torque_capacity`), referred to the primary shaft:
  ``T_cap,j = 2 mu F_j R_p / cos(beta)`` for ``j = p, s``; the weaker pulley binds
  (:func:`binding_force`, a smooth minimum of ``F_p`` and ``F_s``).  Torque ratios
  ``tau_j = T_p / T_cap,j`` and ``tau = T_p / min(T_cap,p, T_cap,s)`` (output
  ``torque_ratio``).  ``mu`` is the rated friction coefficient used for clamping (DESIGN.md:
  about 0.09); the traction curve's peak may lie slightly above it, so a torque ratio can
  exceed 1 near gross slip.
* Slip and traction are decided at the secondary (Bonsen's form: the measured traction curve
  is defined with ``F_s``), and the thrust-ratio/shift law takes the secondary torque ratio
  ``tau_s = lambda / mu``; the primary's traction coefficient is ``lambda F_s / F_p``.
* Torque losses (:func:`loss_torques`): clamping-force-proportional sliding losses per
  pulley (segment-pulley and band-segment sliding, bearings under the belt load), a
  torque-proportional part and viscous drag, on the shafts through the assembly.
* Shaft dynamics ``J_p dw_p/dt = T_in - T_p - T_loss,p``, ``J_s dw_s/dt = i T_p - T_loss,s -
  T_out`` (seed 001 eqs. 36-40, seed 004 eq. 5 with the loss torques in place of the lumped
  efficiency); the belt slip power is ``P_slip = T_p (w_p - i w_s) = T_p w_p nu``.
* Shift dynamics: Ide-type ``di/dt = -k w_p (F_p - kappa F_s)`` or the CMM creep-mode law
  ``di/dt = -k_c w_p ln(F_p / (kappa F_s))`` (seed 003 ch. 2: in creep mode the force ratio
  is set by the shift rate and the belt speed), with the thrust ratio
  ``kappa(i, tau) = i^(c tau)`` (a documented fit, see :func:`thrust_ratio`).
* Smooth end stops hold the ratio inside the admissible range from the geometry.

Smoothing widths (all in :class:`~cvt_casadi.parameters.VariatorParams`):
``slip_speed_width`` regularises ``|w_p|`` (slip and shift rate are regular at standstill),
``ratio_stop_width`` is the ratio distance over which the end stops act,
``shift_direction_width`` blends the up/down end-stop factors, ``force_floor`` keeps the
logarithm of the creep law finite at zero force.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import geometry, signals
from .._math import backend, smooth_abs, smooth_max, smooth_step
from ..assembly import Assembly
from ..model import Model, numeric_parameters
from ..parameters import VariatorParams

FORCE_NOMINAL = 1.0e4  # N, default clamping force of the bench
#: shift laws read from the CMM table: its B-spline, or its smooth polynomial surrogate
CMM_LAWS = ("cmm", "cmm_smooth")


def _quadratic_in_log_ratio(ratio: Any, anchors: tuple, values: tuple) -> Any:
    """Lagrange interpolation through three ``(ln(anchor), value)`` points."""
    m = backend(ratio)
    s = m.log(ratio)
    s0, s1, s2 = (math.log(a) for a in anchors)
    v0, v1, v2 = values
    return (v0 * (s - s1) * (s - s2) / ((s0 - s1) * (s0 - s2))
            + v1 * (s - s0) * (s - s2) / ((s1 - s0) * (s1 - s2))
            + v2 * (s - s0) * (s - s1) / ((s2 - s0) * (s2 - s1)))


def traction_peak(ratio: Any, params: VariatorParams) -> tuple[Any, Any]:
    """Peak traction coefficient and the slip at the peak at ``ratio``.

    Quadratic interpolation in ``ln(ratio)`` through the three anchors of
    ``params.traction_anchor_ratios`` (seed 001 Fig. 12: low, medium, overdrive).

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    """
    peak = _quadratic_in_log_ratio(ratio, params.traction_anchor_ratios, params.traction_peaks)
    slip = _quadratic_in_log_ratio(ratio, params.traction_anchor_ratios,
                                   params.traction_peak_slips)
    return peak, slip


def traction_coefficient(slip: Any, ratio: Any, params: VariatorParams) -> Any:
    """Traction coefficient ``lambda(nu) = T_p cos(beta) / (2 F_s R_p)`` [-].

    Magic formula ``D sin(C atan(B nu))`` with ``D`` the peak, ``C = traction_shape`` and
    ``B = tan(pi / (2 C)) / nu_peak`` so the maximum ``D`` lies at ``nu_peak``.  Odd in
    ``nu``; tends to ``D sin(C pi / 2)`` in macro-slip.

    Parameters
    ----------
    slip : float, array or casadi expression
        Variator slip ``nu`` [-].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    """
    shape = params.traction_shape
    m = backend(slip, ratio, shape)
    peak, peak_slip = traction_peak(ratio, params)
    stiffness = m.tan(math.pi / (2.0 * shape)) / peak_slip
    return peak * m.sin(shape * m.atan(stiffness * slip))


def micro_slip(traction: Any, ratio: Any, params: VariatorParams,
               usage_limit: float = 0.999) -> Any:
    """Slip on the micro-slip branch that gives ``traction``: inverse of
    :func:`traction_coefficient` [-].

    ``nu = tan(asin(lambda / D) / C) / B`` (same ``D``, ``C``, ``B`` as the magic formula).
    ``lambda / D`` is clamped to ``+-usage_limit`` first, so the result stays finite at and
    beyond the peak, where the rising branch ends (there it returns about the peak slip and no
    longer inverts the curve: a caller must keep ``|lambda| < D``, e.g. by a traction
    margin); inside it is the exact inverse.

    Parameters
    ----------
    traction : float, array or casadi expression
        Traction coefficient ``lambda`` [-].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    usage_limit : float
        Largest ``|lambda| / D`` inverted [-], below 1.
    """
    shape = params.traction_shape
    m = backend(traction, ratio, shape)
    peak, peak_slip = traction_peak(ratio, params)
    stiffness = m.tan(math.pi / (2.0 * shape)) / peak_slip
    usage = m.fmin(m.fmax(traction / peak, -usage_limit), usage_limit)
    return m.tan(m.asin(usage) / shape) / stiffness


def belt_torque(traction: Any, secondary_force: Any, primary_radius: Any,
                params: VariatorParams) -> Any:
    """Belt torque on the primary pulley ``T_p = 2 lambda F_s R_p / cos(beta)`` [N m].

    Seed 001 eq. 33 solved for ``T_p``; ``traction`` is ``lambda`` [-], ``secondary_force``
    ``F_s`` [N], ``primary_radius`` ``R_p`` [m].

    Parameters
    ----------
    traction : float, array or casadi expression
        Traction coefficient ``lambda`` [-].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    params : VariatorParams
        Variator parameters.
    """
    m = backend(traction, secondary_force, primary_radius)
    return 2.0 * traction * secondary_force * primary_radius / m.cos(params.sheave_half_angle)


def torque_capacity(force: Any, primary_radius: Any, params: VariatorParams) -> Any:
    """Torque capacity of a pulley clamped with ``force``, referred to the primary shaft [N m].

    ``T_cap,j = 2 mu F_j R_p / cos(beta)`` for either pulley ``j``.  Derivation: the belt
    transmits the same tension difference ``dS`` on both pulleys (one continuous belt, no
    loss in the strands), so the primary torque is ``T_p = dS R_p`` and the secondary torque
    ``T_s = dS R_s = i T_p``.  At gross slip all the friction of pulley ``j`` acts
    tangentially; with the axial balance of the wrap (the normal forces on the two sheave
    flanks, inclined by ``beta``, carry ``F_j``) the friction integrated over the wrap
    gives ``dS_max,j = 2 mu F_j / cos(beta)`` (seed 001 eq. 33 with ``lambda = mu``, the
    form DESIGN.md uses at the secondary).  Pulley ``j`` thus holds
    ``T_j <= dS_max,j R_j``; referred to the primary shaft (divide the secondary torque by
    ``i = R_s / R_p``) both capacities read ``dS_max,j R_p``.  With ``force = F_s`` it is
    the secondary (DESIGN.md) capacity.

    Parameters
    ----------
    force : float, array or casadi expression
        Clamping force of the pulley [N].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    params : VariatorParams
        Variator parameters.
    """
    return belt_torque(params.friction_coefficient, force, primary_radius, params)


def binding_force(primary_force: Any, secondary_force: Any, params: VariatorParams) -> Any:
    """Clamping force of the weaker pulley, a smooth ``min(F_p, F_s)`` [N].

    ``0.5 (F_p + F_s - sqrt((F_p - F_s)^2 + w^2))`` with ``w = capacity_force_width``: never
    above either force, ``w / 2`` below both when they are equal and within
    ``w^2 / (4 |F_p - F_s|)`` of the smaller one otherwise.

    Parameters
    ----------
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    params : VariatorParams
        Variator parameters.
    """
    return -smooth_max(-primary_force, -secondary_force, params.capacity_force_width)


def _positive_force(force: Any, params: VariatorParams) -> Any:
    """``0.5 (F + sqrt(F^2 + F_0^2))``: a force kept positive (``F_0 = force_floor``) for the
    torque-ratio denominators; within ``F_0^2 / (4 F)`` of ``F`` for ``F >> F_0``."""
    return 0.5 * (force + smooth_abs(force, params.force_floor))


def torque_ratios(traction: Any, primary_force: Any, secondary_force: Any,
                  params: VariatorParams) -> tuple[Any, Any, Any]:
    """Torque ratios ``(tau_p, tau_s, tau)`` = ``T_p`` over the primary, the secondary and the
    binding capacity [-].

    With ``T_p = 2 lambda F_s R_p / cos(beta)`` (``traction`` = ``lambda``):
    ``tau_s = lambda / mu``, ``tau_p = lambda F_s / (mu F_p)`` and
    ``tau = lambda F_s / (mu min(F_p, F_s))`` (smooth minimum :func:`binding_force`); the
    denominators are kept positive over ``force_floor`` so the ratios stay finite at zero
    force.

    Parameters
    ----------
    traction : float, array or casadi expression
        Traction coefficient ``lambda`` [-].
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    params : VariatorParams
        Variator parameters.
    """
    mu = params.friction_coefficient
    tau_s = traction / mu
    tau_p = tau_s * secondary_force / _positive_force(primary_force, params)
    bind = binding_force(primary_force, secondary_force, params)
    tau = tau_s * secondary_force / _positive_force(bind, params)
    return tau_p, tau_s, tau


def loss_torques(ratio: Any, primary_force: Any, secondary_force: Any, primary_torque: Any,
                 primary_speed: Any, secondary_speed: Any, primary_radius: Any,
                 secondary_radius: Any, params: VariatorParams) -> tuple[Any, Any]:
    """Loss torques of the variator on the primary and the secondary shaft [N m].

    Each is a drag that opposes its shaft's rotation (the sign of ``w`` is smoothed over
    ``slip_speed_width``), so the dissipated power ``T_loss,p w_p + T_loss,s w_s`` is never
    negative.  Per pulley ``j`` (on its own shaft):

    ``T_loss,j = [zeta (1 + k_i ln^2 i) F_j R_j / cos(beta)] sgn(w_j) + c_v w_j``,

    plus ``c_T |T_p| sgn(w_p)`` on the primary (``|T_p|`` smoothed over 1 N m).  Sources and
    reasoning:

    * the sliding losses in a push belt (segment-pulley radial sliding, band-segment and
      band-band sliding) and the bearing losses under the belt load scale with the normal
      forces, i.e. with the clamping force, and with the sliding speeds, i.e. with the belt
      speed ``w_j R_j``; measured torque losses of push-belt variators grow with the clamping
      force and are large relative to the transmitted torque at part load (Micklem et al.,
      Proc. IMechE D 210 (1996) 57-62: belt torque loss, pump and slip are the main losses;
      Akehurst et al., Proc. IMechE D 218 (2004), loss mechanisms of the pushing metal
      V-belt; Narita & Priest, Proc. IMechE J 221 (2007): losses from segment-pulley,
      segment-band and band-band sliding, efficiency lower in overdrive and at low load,
      measured at 10.5-34.6 kN and ratios 2.36-0.44).  Written as ``zeta F_j R_j / cos(beta)``
      the loss is a fraction ``zeta`` of a friction "capacity" like :func:`torque_capacity`,
      so referred to the primary it is ``zeta R_p (F_p + F_s) / cos(beta)`` and the relative
      loss ``zeta (1 + F_p/F_s) / (2 mu tau_s)`` is independent of the size of the pulleys:
      the efficiency falls as the clamping force rises for a given torque (the trade-off
      clamping optimisation needs) and is low at low torque ratio;
    * ``k_i ln^2 i``: the band-segment speed mismatch (and so that sliding loss) grows
      towards both ends of the ratio range (Narita & Priest; Akehurst et al.);
    * ``c_T |T_p|``: losses proportional to the transmitted torque (segment compression and
      gaps, strand tension);
    * ``c_v w_j``: seal and oil drag of each shaft.

    ``zeta``, ``k_i``, ``c_T``, ``c_v`` are the fields ``loss_friction_coefficient``,
    ``loss_ratio_sensitivity``, ``loss_torque_fraction``, ``loss_drag_coefficient``.

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    primary_torque : float, array or casadi expression
        Belt torque on the primary ``T_p`` [N m].
    primary_speed : float, array or casadi expression
        Primary pulley speed ``w_p`` [rad/s].
    secondary_speed : float, array or casadi expression
        Secondary pulley speed ``w_s`` [rad/s].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    secondary_radius : float, array or casadi expression
        Secondary running radius ``R_s`` [m].
    params : VariatorParams
        Variator parameters.
    """
    m = backend(ratio, primary_force, secondary_force, primary_torque)
    log_i = m.log(ratio)
    sliding = (params.loss_friction_coefficient
               * (1.0 + params.loss_ratio_sensitivity * log_i * log_i)
               / m.cos(params.sheave_half_angle))
    width, drag = params.slip_speed_width, params.loss_drag_coefficient
    coulomb_p = (sliding * primary_force * primary_radius
                 + params.loss_torque_fraction * smooth_abs(primary_torque, 1.0))
    coulomb_s = sliding * secondary_force * secondary_radius
    return (coulomb_p * m.tanh(primary_speed / width) + drag * primary_speed,
            coulomb_s * m.tanh(secondary_speed / width) + drag * secondary_speed)


def clamping_force_for_torque(torque: Any, primary_radius: Any, safety_factor: float,
                              params: VariatorParams, torque_width: float = 0.5) -> Any:
    """Secondary clamping force of the conventional strategy [N].

    ``F_s = S_f |T_p| cos(beta) / (2 mu R_p)`` (DESIGN.md section 4; seed 004 section 3.5.2:
    clamping from engine torque and ratio).  ``|T_p|`` is smoothed with ``torque_width``
    [N m] so the law is differentiable.

    Parameters
    ----------
    torque : float, array or casadi expression
        Primary torque to be held [N m].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    safety_factor : float
        Safety factor ``S_f`` [-].
    params : VariatorParams
        Variator parameters.
    torque_width : float
        Smoothing width of ``|T_p|`` [N m].
    """
    m = backend(torque, primary_radius)
    return (safety_factor * smooth_abs(torque, torque_width) * m.cos(params.sheave_half_angle)
            / (2.0 * params.friction_coefficient * primary_radius))


def _cmm_table(ratio: Any, torque_ratio: Any, params: VariatorParams) -> tuple[Any, Any]:
    """``(ln kappa, k_c)`` from the CMM table's B-spline (one call), on any backend."""
    from . import variator_cmm_table as table

    table.check_geometry(params.belt_length, params.center_distance,
                         params.friction_coefficient, params.sheave_half_angle)
    if params.shift_law == "cmm_smooth":  # explicit polynomial surrogate of the table
        return table.smooth_table(ratio, torque_ratio)
    func = table.combined_interpolant()
    if backend(ratio, torque_ratio).symbolic:
        out = func(ratio, torque_ratio)
        return out[0], out[1]
    r, t = np.broadcast_arrays(np.asarray(ratio, float), np.asarray(torque_ratio, float))
    values = np.asarray(func.map(max(r.size, 1))(r.ravel(), t.ravel()))
    first, second = values[0].reshape(r.shape), values[1].reshape(r.shape)
    if r.ndim == 0:
        return float(first), float(second)
    return first, second


def thrust_ratio(ratio: Any, torque_ratio: Any, params: VariatorParams) -> Any:
    """Equilibrium thrust ratio ``kappa = F_p / F_s`` at steady ratio [-].

    ``shift_law = "cmm_smooth"``: the table's smooth polynomial surrogate
    (:func:`cvt_casadi.components.variator_cmm_table.smooth_table`, for prediction models).
    ``shift_law = "cmm"``: the CMM wrap-arc model (seed 003 ch. 2,
    :mod:`cvt_casadi.components.variator_cmm`), tabulated on the car's geometry and read
    through a cubic B-spline of ``ln kappa(i, tau)``
    (:func:`cvt_casadi.components.variator_cmm_table.interpolants`; clamped at the table's
    edges).  Otherwise the fit ``kappa = i^(c tau) = exp(c tau ln i)`` with
    ``c = thrust_ratio_coefficient``: ``kappa = 1`` without load and at ``i = 1``; with load
    it rises in low (``i > 1``) and falls in overdrive (the CMM table instead rises with
    load at every ratio and is not 1 without load off ``i = 1``); reversing the torque
    inverts it, ``kappa(i, -tau) = 1 / kappa(i, tau)`` (driver and driven swap roles).

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` (secondary, ``lambda / mu``) [-].
    params : VariatorParams
        Variator parameters.
    """
    m = backend(ratio, torque_ratio)
    if params.shift_law in CMM_LAWS:
        return m.exp(_cmm_table(ratio, torque_ratio, params)[0])
    return m.exp(params.thrust_ratio_coefficient * torque_ratio * m.log(ratio))


def slip(primary_speed: Any, secondary_speed: Any, ratio: Any, params: VariatorParams) -> Any:
    """Variator slip ``nu = (w_p - i w_s) / |w_p|`` [-], with ``|w_p|`` smoothed.

    Parameters
    ----------
    primary_speed : float, array or casadi expression
        Primary pulley speed ``w_p`` [rad/s].
    secondary_speed : float, array or casadi expression
        Secondary pulley speed ``w_s`` [rad/s].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    """
    return (primary_speed - ratio * secondary_speed) / smooth_abs(primary_speed,
                                                                  params.slip_speed_width)


def _end_stops(ratio: Any, rate: Any, params: VariatorParams) -> Any:
    """Scale a free shift rate so the ratio stays in ``params.ratio_limits``.

    Downshifts (``rate > 0``) fade out at ``i_max`` and upshifts at ``i_min`` over
    ``ratio_stop_width``; beyond a stop the factor changes sign and drives the ratio back.
    """
    m = backend(ratio, rate)
    i_min, i_max = params.ratio_limits
    width = params.ratio_stop_width
    toward_high = m.tanh((i_max - ratio) / width)
    toward_low = m.tanh((ratio - i_min) / width)
    up = smooth_step(rate, params.shift_direction_width)
    return rate * (up * toward_high + (1.0 - up) * toward_low)


def shift_law(ratio: Any, primary_force: Any, secondary_force: Any, torque_ratio: Any,
              params: VariatorParams, speed: Any = 1.0) -> Any:
    """Free shift rate ``di/dt`` [1/s] at the (smoothed) primary speed ``speed``, no end stops.

    ``"ide"``: ``-k |w_p| (F_p - kappa F_s)``; ``"cmm_creep"``:
    ``-k_c |w_p| ln((F_p + F_0) / (kappa F_s + F_0))``; ``"cmm"``: the same logarithmic
    creep law (Carbone et al. 2007) with ``k_c(i, tau)`` and ``kappa(i, tau)`` derived from the
    CMM model (:func:`cvt_casadi.components.variator_cmm.creep_gain`, tabulated) instead of
    ``creep_shift_gain`` and the fit.  More primary force than the
    equilibrium value ``kappa F_s`` upshifts (the ratio falls).  With the default
    ``speed = 1`` it is the rate per unit primary speed [1/rad].

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` (secondary, ``lambda / mu``) [-].
    params : VariatorParams
        Variator parameters.
    speed : float, array or casadi expression
        Primary speed, smoothed ``|w_p|`` [rad/s] (default 1: the rate per unit speed).
    """
    m = backend(ratio, primary_force, secondary_force)
    if params.shift_law in CMM_LAWS:  # one table call gives kappa and the creep gain
        log_kappa, gain = _cmm_table(ratio, torque_ratio, params)
        floor = params.force_floor
        equilibrium = m.exp(log_kappa) * secondary_force
        return -gain * speed * m.log((primary_force + floor) / (equilibrium + floor))
    equilibrium = thrust_ratio(ratio, torque_ratio, params) * secondary_force
    if params.shift_law == "ide":
        return -params.shift_gain * speed * (primary_force - equilibrium)
    floor = params.force_floor
    return -params.creep_shift_gain * speed * m.log((primary_force + floor)
                                                    / (equilibrium + floor))


def shift_rate(ratio: Any, primary_speed: Any, primary_force: Any, secondary_force: Any,
               torque_ratio: Any, params: VariatorParams) -> Any:
    """Rate of change of the geometric ratio ``di/dt`` [1/s], end stops included.

    :func:`shift_law` at ``|w_p|`` (smoothed), scaled by the end stops.

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    primary_speed : float, array or casadi expression
        Primary pulley speed ``w_p`` [rad/s].
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` (secondary, ``lambda / mu``) [-].
    params : VariatorParams
        Variator parameters.
    """
    speed = smooth_abs(primary_speed, params.slip_speed_width)
    free = shift_law(ratio, primary_force, secondary_force, torque_ratio, params, speed)
    return _end_stops(ratio, free, params)


def add_ratio_state(asm: Assembly, p: Any, initial_ratio: float = 1.0) -> Any:
    """Declare the state ``ratio`` bounded by the geometry's ratio limits; return its symbol.

    The admissible range is the geometric one widened by the reach of the smooth end stops (a
    state may pass a stop by a few ``ratio_stop_width`` before the stop drives it back).

    Parameters
    ----------
    asm : Assembly
        The assembly the variator is added to.
    p : VariatorParams or parameter view
        Variator parameters, numeric or a parameter view with symbolic fields.
    initial_ratio : float
        Start value of the ratio state [-].
    """
    numeric = numeric_parameters(p)
    i_min, i_max = numeric.ratio_limits
    if not i_min <= initial_ratio <= i_max:
        raise ValueError(f"initial_ratio = {initial_ratio!r} is out of range: must be within "
                         f"the admissible ratio range [{i_min:.6g}, {i_max:.6g}]")
    reach = 5.0 * numeric.ratio_stop_width
    return asm.state("ratio", start=initial_ratio, bounds=(i_min - reach, i_max + reach))


def traction_usage(traction: Any, ratio: Any, params: VariatorParams) -> Any:
    """Share of the traction peak in use ``|lambda| / lambda_peak(i)`` [-].

    Below 1 the belt works on the rising (micro-slip) branch of the traction curve; 1 is the
    peak, beyond which macro-slip runs away.  ``|lambda|`` is smoothed over 1e-4.

    Parameters
    ----------
    traction : float, array or casadi expression
        Traction coefficient ``lambda`` [-].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    """
    return smooth_abs(traction, 1e-4) / traction_peak(ratio, params)[0]


def slip_margin(slip_value: Any, ratio: Any, params: VariatorParams) -> Any:
    """Slip margin to the traction peak ``1 - |nu| / nu_peak(i)`` [-].

    Positive on the micro-slip branch, zero at the peak, negative in macro-slip (where the
    traction coefficient alone, on its plateau, would not tell).  ``|nu|`` smoothed over 1e-5.

    Parameters
    ----------
    slip_value : float, array or casadi expression
        Variator slip ``nu`` [-].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    params : VariatorParams
        Variator parameters.
    """
    return 1.0 - smooth_abs(slip_value, 1e-5) / traction_peak(ratio, params)[1]


def _publish_belt(asm: Assembly, p: Any, ratio: Any, w_p: Any, w_s: Any, f_p: Any, f_s: Any,
                  r_p: Any, r_s: Any, lam: Any, t_p: Any, tau: tuple, rate: Any,
                  losses: tuple) -> None:
    """Outputs common to the dynamic-slip and the quasi-static variator."""
    tau_p, tau_s, tau_bind = tau
    loss_p, loss_s = losses
    kappa = thrust_ratio(ratio, tau_s, p)
    input_power = (t_p + loss_p) * w_p
    output_power = (ratio * t_p - loss_s) * w_s
    asm.output("traction_coefficient", lam)
    asm.output("secondary_traction_coefficient", lam)
    asm.output("primary_traction_coefficient", lam * f_s / _positive_force(f_p, p))
    asm.output("traction_usage", traction_usage(lam, ratio, p))
    asm.output("primary_radius", r_p)
    asm.output("secondary_radius", r_s)
    asm.output("primary_torque", t_p)
    asm.output("secondary_torque", ratio * t_p)
    asm.output("primary_torque_capacity", torque_capacity(f_p, r_p, p))
    asm.output("secondary_torque_capacity", torque_capacity(f_s, r_p, p))
    asm.output("torque_capacity", torque_capacity(binding_force(f_p, f_s, p), r_p, p))
    asm.output("primary_torque_ratio", tau_p)
    asm.output("secondary_torque_ratio", tau_s)
    asm.output("torque_ratio", tau_bind)
    asm.output("thrust_ratio", kappa)
    asm.output("equilibrium_primary_force", kappa * f_s)
    asm.output("shift_rate", rate)
    asm.output("primary_loss_torque", loss_p)
    asm.output("secondary_loss_torque", loss_s)
    asm.output("variator_input_power", input_power)
    asm.output("variator_output_power", output_power)
    asm.output("variator_torque_loss", loss_p * w_p + loss_s * w_s)
    m = backend(w_p)
    asm.output("variator_efficiency", output_power / m.fmax(input_power, 1.0))


def add_variator(asm: Assembly, p: Any, *, primary: str = "primary_speed",
                 secondary: str = "secondary_speed", initial_ratio: float = 1.0) -> None:
    """Submodel: the control-oriented variator between shafts ``primary`` and ``secondary``.

    Reads the clamping forces ``primary_force`` and ``secondary_force`` [N] (inputs of a bench,
    or outputs of the hydraulics submodel) from the assembly; declares the state ``ratio``
    (:func:`add_ratio_state`); puts the belt torque ``-T_p`` on the primary
    shaft and ``i T_p`` on the secondary (seed 001 eqs. 36-40), the loss torques of
    :func:`loss_torques` against each shaft's rotation and the pulley inertias on both.
    Power outputs: ``variator_input_power = (T_p + T_loss,p) w_p`` (shaft power into the
    primary), ``variator_output_power = (i T_p - T_loss,s) w_s``; their difference is
    ``variator_slip_loss + variator_torque_loss``.  ``p`` is a
    :class:`~cvt_casadi.parameters.VariatorParams` or a parameter view of one (symbolic
    fields).

    Parameters
    ----------
    asm : Assembly
        The assembly the variator is added to.
    p : VariatorParams or parameter view
        Variator parameters, numeric or a parameter view with symbolic fields.
    primary, secondary : str
        Names of the primary and secondary shafts (speed signals).
    initial_ratio : float
        Start value of the ratio state [-].
    """
    ratio = add_ratio_state(asm, p, initial_ratio)
    w_p, w_s = asm.speed(primary), asm.speed(secondary)
    f_p, f_s = asm["primary_force"], asm["secondary_force"]

    r_p, r_s = geometry.radii_from_ratio(ratio, p.belt_length, p.center_distance)
    nu = slip(w_p, w_s, ratio, p)
    lam = traction_coefficient(nu, ratio, p)  # Bonsen's form: defined with F_s
    t_p = belt_torque(lam, f_s, r_p, p)
    taus = torque_ratios(lam, f_p, f_s, p)
    rate = shift_rate(ratio, w_p, f_p, f_s, taus[1], p)
    losses = loss_torques(ratio, f_p, f_s, t_p, w_p, w_s, r_p, r_s, p)
    asm.ode("ratio", rate)
    asm.inertia(primary, p.primary_inertia)
    asm.inertia(secondary, p.secondary_inertia)
    asm.torque(primary, -t_p - losses[0])
    asm.torque(secondary, ratio * t_p - losses[1])
    asm.output("variator_slip", nu)
    asm.output("slip_margin", slip_margin(nu, ratio, p))
    asm.output("variator_slip_loss", t_p * (w_p - ratio * w_s))
    _publish_belt(asm, p, ratio, w_p, w_s, f_p, f_s, r_p, r_s, lam, t_p, taus, rate, losses)


def quasi_static_belt_torque(input_torque: Any, ratio: Any, secondary_speed: Any,
                             secondary_acceleration: Any, primary_force: Any,
                             secondary_force: Any, primary_radius: Any, secondary_radius: Any,
                             upstream_inertia: Any, params: VariatorParams,
                             inertia_shift_rate: Any) -> tuple:
    """Belt torque, torque ratios, shift rate and losses of a variator without slip dynamics.

    With the slip mode taken as infinitely fast (its eigenvalues are -9e3 ... -2.5e4 1/s), the
    belt runs at the slip its traction curve needs, ``w_p = i w_s``, and the primary shaft's
    torque balance (seed 001 eq. 36 with the loss torque) gives the belt torque

    ``T_p = T_in - T_loss,p - J_up [r w_s + i dw_s/dt]``,

    ``J_up`` the inertia turning with the primary (pulley, turbine and, locked, the engine) and
    ``r`` the shift rate its inertia torque follows (``inertia_shift_rate``).  With ``r = di/dt``
    the balance is implicit: ``T_p`` sets ``tau_s``, the CMM thrust ratio moves strongly with
    ``tau`` (d ln kappa / d tau about 0.6), so the shift rate moves with ``T_p``, and the loop
    gain ``J_up w_s (d(di/dt)/d tau) / T_cap`` is about 1 on the car with the engine coupled: a
    substitution does not converge.  :func:`add_quasi_static_variator` therefore makes ``r`` a
    state lagging ``di/dt`` (a singular perturbation of the implicit loop; the lag is its
    ``shift_rate_lag``).  The loss's ``c_T |T_p|`` term is taken at ``T_in`` (``c_T`` about 1 %).

    Parameters
    ----------
    input_torque : float, array or casadi expression
        Torque the launch device delivers to the primary shaft ``T_in`` [N m].
    ratio : float, array or casadi expression
        Geometric ratio ``i = R_s / R_p`` [-].
    secondary_speed : float, array or casadi expression
        Secondary pulley speed ``w_s`` [rad/s].
    secondary_acceleration : float, array or casadi expression
        Secondary acceleration ``dw_s/dt`` [rad/s^2].
    primary_force : float, array or casadi expression
        Primary clamping force ``F_p`` [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force ``F_s`` [N].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    secondary_radius : float, array or casadi expression
        Secondary running radius ``R_s`` [m].
    upstream_inertia : float, array or casadi expression
        Inertia turning with the primary ``J_up`` [kg m^2].
    params : VariatorParams
        Variator parameters.
    inertia_shift_rate : float, array or casadi expression
        Shift rate ``r`` the inertia torque follows [1/s].

    Returns
    -------
    tuple
        ``(T_p, (tau_p, tau_s, tau), di/dt, (T_loss,p, T_loss,s), lambda)``.
    """
    p = params
    w_s = secondary_speed
    w_p = ratio * w_s
    unit_torque = belt_torque(1.0, _positive_force(secondary_force, p), primary_radius, p)
    loss_in = loss_torques(ratio, primary_force, secondary_force, input_torque, w_p, w_s,
                           primary_radius, secondary_radius, p)[0]
    t_p = input_torque - loss_in - upstream_inertia * (inertia_shift_rate * w_s
                                                       + ratio * secondary_acceleration)
    lam = t_p / unit_torque
    taus = torque_ratios(lam, primary_force, secondary_force, p)
    rate = shift_rate(ratio, w_p, primary_force, secondary_force, taus[1], p)
    losses = loss_torques(ratio, primary_force, secondary_force, t_p, w_p, w_s,
                          primary_radius, secondary_radius, p)
    return t_p, taus, rate, losses, lam


def add_quasi_static_variator(asm: Assembly, p: Any, *, input_torque: Any,
                              upstream_inertia: Any, secondary_acceleration: Any = 0.0,
                              shift_rate_lag: Any = 0.02, primary: str = "primary_speed",
                              secondary: str = "secondary_speed") -> None:
    """Submodel: the variator with quasi-static slip (a reduced model for prediction).

    The state ``ratio`` (:func:`add_ratio_state`) and the primary shaft, geared to the
    secondary by the ratio (``asm.gear(primary, to=secondary, ratio=asm["ratio"])``), are
    declared by the caller before the hydraulics.  The belt torque follows from the primary
    torque balance (:func:`quasi_static_belt_torque`) with ``input_torque`` [N m] the torque
    the launch device delivers to the primary shaft, ``upstream_inertia`` [kg m^2] and the
    secondary acceleration [rad/s^2]; the shift law, capacities, torque ratios and losses are
    the dynamic variator's formulas, published under the same names; the slip outputs
    (``variator_slip``, ``slip_margin``, ``variator_slip_loss = T_p w_p nu``) take the slip
    on the micro-slip branch that the belt torque needs (:func:`micro_slip`).  The
    state ``inertia_shift_rate`` [1/s] follows the shift rate with the time constant
    ``shift_rate_lag`` [s]: ``d r / dt = (di/dt - r) / shift_rate_lag`` (see
    :func:`quasi_static_belt_torque` for why the inertia torque cannot take ``di/dt`` itself).

    Parameters
    ----------
    asm : Assembly
        The assembly the variator is added to.
    p : VariatorParams or parameter view
        Variator parameters, numeric or a parameter view with symbolic fields.
    input_torque : float or casadi expression
        Torque the launch device delivers to the primary shaft [N m].
    upstream_inertia : float or casadi expression
        Inertia turning with the primary (pulley, turbine, coupled engine) [kg m^2].
    secondary_acceleration : float or casadi expression
        Secondary acceleration ``dw_s/dt`` [rad/s^2].
    shift_rate_lag : float or casadi expression
        Time constant of the state ``inertia_shift_rate`` [s].
    primary, secondary : str
        Names of the primary and secondary shafts (speed signals).
    """
    ratio = asm["ratio"]
    w_p, w_s = asm.speed(primary), asm.speed(secondary)
    f_p, f_s = asm["primary_force"], asm["secondary_force"]
    r_p, r_s = geometry.radii_from_ratio(ratio, p.belt_length, p.center_distance)
    lagged = asm.state("inertia_shift_rate", start=0.0)
    t_p, taus, rate, losses, lam = quasi_static_belt_torque(
        input_torque, ratio, w_s, secondary_acceleration, f_p, f_s, r_p, r_s,
        upstream_inertia, p, lagged)
    asm.ode("ratio", rate)
    asm.ode("inertia_shift_rate", (rate - lagged) / shift_rate_lag)
    # the secondary's share reaches the wheel (the primary's balance is inside T_p)
    asm.torque(secondary, ratio * t_p - losses[1])
    # the slip the traction curve needs (micro-slip branch) and the power it dissipates
    nu = micro_slip(lam, ratio, p)
    asm.output("variator_slip", nu)
    asm.output("slip_margin", slip_margin(nu, ratio, p))
    asm.output("variator_slip_loss", t_p * w_p * nu)
    _publish_belt(asm, p, ratio, w_p, w_s, f_p, f_s, r_p, r_s, lam, t_p, taus, rate, losses)


def variator_model(params: VariatorParams, *, symbolic: tuple[str, ...] = (),
                   name: str = "variator", symbol_type: str = "SX",
                   initial_ratio: float = 1.0, initial_speed: float = 200.0) -> Model:
    """Build the control-oriented variator bench as a :class:`~cvt_casadi.model.Model`.

    Parameters
    ----------
    params : VariatorParams
        Numeric parameters.
    symbolic : tuple of str
        Parameter fields that become model parameters (e.g. ``("friction_coefficient",)``),
        so simulations and optimisers can vary them without rebuilding.  The ratio limits
        always use the numeric geometry.
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    initial_ratio : float
        Start value of the ratio state [-].
    initial_speed : float
        Start value of both shaft speeds [rad/s] (primary; the secondary starts at
        ``w_p / i``, i.e. without slip).

    Returns
    -------
    Model
        States ``ratio``, ``primary_speed``, ``secondary_speed``; inputs ``primary_force``,
        ``secondary_force`` [N], ``input_torque``, ``load_torque`` [N m]; the outputs of
        :func:`add_variator` plus ``input_power``, ``output_power`` [W].
    """
    asm = signals.assembly(name, symbol_type)
    p = asm.parameters(params, symbolic)
    w_p = asm.shaft("primary_speed", start=initial_speed)
    w_s = asm.shaft("secondary_speed", start=initial_speed / initial_ratio)
    asm.input("primary_force", default=FORCE_NOMINAL)
    asm.input("secondary_force", default=FORCE_NOMINAL)
    t_in = asm.input("input_torque")
    t_out = asm.input("load_torque")
    asm.torque("primary_speed", t_in)
    asm.torque("secondary_speed", -t_out)
    add_variator(asm, p, initial_ratio=initial_ratio)
    asm.output("input_power", t_in * w_p)
    asm.output("output_power", t_out * w_s)
    return asm.build()
