"""Spark-ignition engine: torque map, torque dynamics, inertia, fuel map, optimal operating line.

DESIGN.md section 4 (seeds 001, 004).  All formulas evaluate on floats, NumPy arrays and CasADi
``SX``/``MX`` (through :func:`cvt_casadi._math.backend`).

* Full-load torque ``T_full(w)``: a smooth parametric curve through the preset's anchors
  (seed 004 Appendix A: 56 kW, 115 N m), see :func:`full_load_torque`.
* Motoring torque at closed throttle ``T_mot(w) = -(c0 sgn(w) + c1 w + c2 w |w|) < 0``
  (friction and pumping drag), see :func:`motoring_torque`.
* Steady torque ``T_s(a, w) = T_mot + g(a) (T_full - T_mot)`` with the throttle
  characteristic ``g(a) = (1 - e^(-k a)) / (1 - e^(-k))`` (replaces the map of seed 004 Fig. 1b
  and the polynomial fit of seed 001 Fig. 5).
* Torque dynamics, seed 004 eq. 1: ``T_e = e^(-tau s) T_s / (k_tau s + 1)``; the dead time is a
  first-order Pade approximation ``e^(-tau s) ~ (1 - tau s / 2) / (1 + tau s / 2)`` in series
  with the lag, see :func:`torque_dynamics`.
* Engine limits (:func:`delivered_torque`): the lagged torque is clipped smoothly to the
  full-load torque at the current speed, so the delivered power never exceeds the full-load
  curve (the Pade(1,1) dead time overshoots after a throttle step, so a lag on the load
  fraction alone would not bound it); a smooth rev limiter (fuel cut) fades the torque to
  the motoring torque over ``rev_limiter_band`` below ``max_speed``.
* Inertia (seed 001 eq. 1, seed 004 eq. 5): ``J_e dw/dt = T_e - T_load``.
* Fuel (Willans form): fuel power ``m_f LHV = (T + T_fr) w (1 + E(x)) / eta_i(w)`` with the
  friction torque ``T_fr = -T_mot``, the load fraction ``x = T / T_full`` and a full-load
  enrichment ``E``; this gives an efficiency island and the steep BSFC rise at low load.
* Optimal operating line (seed 000 Fig. 4): minimum fuel rate for each power, computed from
  the fuel map (:func:`optimal_operating_line`) and fitted by a smooth monotone spline usable
  in CasADi (:func:`ool_speed_function`).

Smoothing widths (fields of :class:`~cvt_casadi.parameters.engine.EngineParams`):
``motoring_speed_width`` smooths ``sgn(w)`` and ``|w|`` near standstill, ``fuel_cut_width``
smooths ``max(T + T_fr, 0)`` (the fuel cut in motoring), ``enrichment_width`` the onset of the
enrichment, ``bsfc_power_width`` the power in the BSFC output of :func:`engine_model`,
``full_load_clip_width`` the full-load clip of :func:`delivered_torque`.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from .. import signals
from .._math import backend, smooth_abs
from ..assembly import Assembly
from ..model import Model, numeric_parameters
from ..parameters.engine import FULL_LOAD_FIELDS, EngineParams

G_PER_KWH = 3.6e9  # g/kWh per kg/J

DELAY_STATE = "engine_torque_delay_state"
LAG_STATE = "engine_torque_lagged"
TORQUE = "engine_torque"  # output: the delivered torque (limits applied)



def _softplus(x: Any, width: float) -> Any:
    """``width ln(1 + e^(x / width))`` written without overflow; a smooth ``max(x, 0)``."""
    m = backend(x)
    z = x / width
    return width * (m.fmax(z, 0.0) + m.log1p(m.exp(-m.fabs(z))))


# -- full-load curve shape ------------------------------------------------------------------
# T_full(w) = T_max - A h(u) - D o(u),  u = beta (w - w_T) / w_T,
# h(u) = sqrt(1 + u^2) - 1 (even: parabola near w_T, linear far away),
# o(u) = u - atan(u)        (odd: skews the curve, zero slope and curvature at w_T).
# T_full'(w_T) = 0, so T_max is attained at w_T; (A, D) follow linearly from the two rated-power
# conditions T_full(w_P) = P_max / w_P and d(T_full w)/dw (w_P) = 0, and beta from the idle
# anchor T_full(w_idle) = T_idle (a scalar root).


def _h(u):
    return np.sqrt(1.0 + u * u) - 1.0


def _dh(u):
    return u / np.sqrt(1.0 + u * u)


def _o(u):
    return u - np.arctan(u)


def _do(u):
    return u * u / (1.0 + u * u)


def _amplitudes(p: EngineParams, beta: float) -> tuple[float, float]:
    """``(A, D)`` meeting the rated-power conditions for a given ``beta``."""
    w_t, w_p = p.max_torque_speed, p.rated_speed
    t_p = p.rated_power / w_p
    u = beta * (w_p - w_t) / w_t
    matrix = np.array([[_h(u), _o(u)], [beta / w_t * _dh(u), beta / w_t * _do(u)]])
    a, d = np.linalg.solve(matrix, [p.max_torque - t_p, t_p / w_p])
    return float(a), float(d)


def _shape_torque(p: EngineParams, speed, beta: float, a: float, d: float):
    return _full_load_curve(np.asarray(speed, dtype=float), p, a, d, beta)


@functools.lru_cache(maxsize=256)
def full_load_shape(p: EngineParams) -> tuple[float, float, float]:
    """Shape coefficients ``(A, D, beta)`` of the full-load curve [N m, N m, -].

    Raises ``ValueError`` if no curve of the family meets the anchors with a single torque
    maximum at ``max_torque_speed`` and a single power maximum at ``rated_speed`` on
    ``[idle_speed, max_speed]``.

    Parameters
    ----------
    p : EngineParams
        Engine parameters (numeric).
    """
    owner = type(p).__name__

    def idle_error(beta: float) -> float:
        a, d = _amplitudes(p, beta)
        return float(_shape_torque(p, p.idle_speed, beta, a, d)) - p.idle_full_load_torque

    betas = np.geomspace(1e-3, 1e3, 121)
    errors = np.array([idle_error(b) for b in betas])
    change = np.nonzero(np.sign(errors[:-1]) != np.sign(errors[1:]))[0]
    if change.size == 0:
        raise ValueError(
            f"{owner}.idle_full_load_torque = {p.idle_full_load_torque!r} N m is out of range: "
            f"with these rated-power and maximum-torque anchors the full-load curve reaches "
            f"{min(errors.min(), 0) + p.idle_full_load_torque:g} to "
            f"{errors.max() + p.idle_full_load_torque:g} N m at idle_speed")
    k = int(change[0])
    beta = float(brentq(idle_error, betas[k], betas[k + 1], xtol=1e-14, rtol=1e-14))
    a, d = _amplitudes(p, beta)
    speed = np.linspace(p.idle_speed, p.max_speed, 4001)
    torque = _shape_torque(p, speed, beta, a, d)
    power = torque * speed
    below = speed < p.max_torque_speed
    rising = speed < p.rated_speed
    ok = (a > abs(d) and np.all(torque > 0)
          and np.all(np.diff(torque)[below[1:]] > 0) and np.all(np.diff(torque)[~below[:-1]] < 0)
          and np.all(np.diff(power)[rising[1:]] > 0)
          and np.all(np.diff(power)[~rising[:-1]] < 0))
    if not ok:
        raise ValueError(
            f"{owner}: no single-peaked full-load curve meets rated_power = {p.rated_power:g} W "
            f"at rated_speed = {p.rated_speed:g} rad/s, max_torque = {p.max_torque:g} N m at "
            f"max_torque_speed = {p.max_torque_speed:g} rad/s and idle_full_load_torque = "
            f"{p.idle_full_load_torque:g} N m on [idle_speed, max_speed]")
    return a, d, beta


# -- steady torque ------------------------------------------------------------------------------
def _full_load_curve(speed: Any, p: EngineParams, a: float, d: float, beta: float) -> Any:
    """``T_max - A (sqrt(1 + u^2) - 1) - D (u - atan(u))``, ``u = beta (w - w_T) / w_T``."""
    m = backend(speed)
    u = beta * (speed - p.max_torque_speed) / p.max_torque_speed
    return p.max_torque - a * (m.sqrt(1.0 + u * u) - 1.0) - d * (u - m.atan(u))


def full_load_torque(speed: Any, params: EngineParams) -> Any:
    """Full-load (wide-open-throttle) torque ``T_full(w)`` [N m] at ``speed`` [rad/s].

    ``T_full = T_max - A (sqrt(1 + u^2) - 1) - D (u - atan(u))`` with
    ``u = beta (w - w_T) / w_T``: a single maximum ``T_max`` at ``w_T`` (``max_torque_speed``),
    maximum power ``rated_power`` at ``rated_speed`` and ``idle_full_load_torque`` at idle;
    ``A``, ``D``, ``beta`` are solved from these anchors (:func:`full_load_shape`).  Smooth
    (C-infinity) in ``w``.

    Parameters
    ----------
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    p = numeric_parameters(params)
    a, d, beta = full_load_shape(p)
    return _full_load_curve(speed, p, a, d, beta)


def motoring_torque(speed: Any, params: EngineParams) -> Any:
    """Closed-throttle (motoring) torque ``-(c0 sgn(w) + c1 w + c2 w |w|)`` [N m].

    Negative for ``w > 0``: friction and pumping drag.  ``sgn`` and ``|w|`` are smoothed over
    ``motoring_speed_width`` so the drag is odd and regular through standstill.

    Parameters
    ----------
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(speed, params.motoring_torque_constant, params.motoring_torque_linear,
                params.motoring_torque_quadratic)
    width = params.motoring_speed_width
    return -(params.motoring_torque_constant * m.tanh(speed / width)
             + params.motoring_torque_linear * speed
             + params.motoring_torque_quadratic * speed * smooth_abs(speed, width))


def friction_torque(speed: Any, params: EngineParams) -> Any:
    """Friction and pumping torque ``T_fr = -T_mot(w)`` [N m] (positive when turning).

    Parameters
    ----------
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    return -motoring_torque(speed, params)


def throttle_characteristic(throttle: Any, params: EngineParams) -> Any:
    """Normalised torque ``g(a) = (1 - e^(-k a)) / (1 - e^(-k))`` [-] at throttle ``a`` [-].

    ``g(0) = 0``, ``g(1) = 1``, strictly increasing; ``k = throttle_progressivity`` (``k -> 0``
    gives ``g = a``).

    Parameters
    ----------
    throttle : float, array or casadi expression
        Throttle position [-], in ``[0, 1]``.
    params : EngineParams
        Engine parameters.
    """
    m = backend(throttle, params.throttle_progressivity)
    k = params.throttle_progressivity
    return (1.0 - m.exp(-k * throttle)) / (1.0 - m.exp(-k))


def steady_torque(throttle: Any, speed: Any, params: EngineParams) -> Any:
    """Steady brake torque ``T_s(a, w) = T_mot + g(a) (T_full - T_mot)`` [N m].

    ``throttle`` in [0, 1]: 0 gives the motoring torque, 1 the full-load torque.  This is the
    ``T_s(alpha, w_e)`` of seed 004 eq. 1.

    Parameters
    ----------
    throttle : float, array or casadi expression
        Throttle position [-], in ``[0, 1]``.
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    t_mot = motoring_torque(speed, params)
    return t_mot + throttle_characteristic(throttle, params) * (
        full_load_torque(speed, params) - t_mot)


def throttle_for_torque(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Throttle [-] that gives the steady ``torque`` [N m] at ``speed`` (inverse of T_s).

    ``a = -ln(1 - g (1 - e^(-k))) / k`` with ``g = (T - T_mot) / (T_full - T_mot)``; a torque
    between the motoring and the full-load torque gives ``a`` in [0, 1] (no clipping).

    Parameters
    ----------
    torque : float, array or casadi expression
        Steady brake torque wanted [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(torque, speed, params.throttle_progressivity)
    t_mot = motoring_torque(speed, params)
    g = (torque - t_mot) / (full_load_torque(speed, params) - t_mot)
    k = params.throttle_progressivity
    return -m.log(1.0 - g * (1.0 - m.exp(-k))) / k


def engine_power(torque: Any, speed: Any) -> Any:
    """Brake power ``P = T w`` [W] from torque [N m] and speed [rad/s].

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    """
    return torque * speed


# -- fuel map -----------------------------------------------------------------------------------
def indicated_efficiency(speed: Any, params: EngineParams) -> Any:
    """Indicated efficiency ``eta_i = eta_peak / (1 + k_eta ln^2(|w| / w_eta))`` [-].

    Peaks at ``efficiency_peak_speed`` (heat losses lower it at low speed, charge-exchange and
    combustion-duration losses at high speed); positive for every speed.

    Parameters
    ----------
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(speed, params.peak_indicated_efficiency, params.efficiency_peak_speed,
                params.efficiency_speed_curvature)
    log_ratio = m.log(smooth_abs(speed, params.motoring_speed_width)
                      / params.efficiency_peak_speed)
    return params.peak_indicated_efficiency / (
        1.0 + params.efficiency_speed_curvature * log_ratio * log_ratio)


def enrichment_factor(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Full-load enrichment ``1 + E(x)`` [-], ``E = gain softplus(x - x_on)``, ``x = T/T_full``.

    Extra fuel of rich mixture near full load (component protection and maximum torque), which
    pushes the BSFC minimum below full load; smooth over ``enrichment_width``.

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    load = torque / full_load_torque(speed, params)
    return 1.0 + params.enrichment_gain * _softplus(load - params.enrichment_onset_load,
                                                    params.enrichment_width)


def fuel_rate(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Fuel mass flow [kg/s] at brake ``torque`` [N m] and ``speed`` [rad/s] (Willans form).

    ``m_f = max(T + T_fr(w), 0) |w| (1 + E) / (eta_i(w) LHV)``: the indicated power over the
    indicated efficiency, with ``max(., 0)`` smoothed over ``fuel_cut_width`` (fuel cut in
    motoring, where ``T = T_mot = -T_fr``) and ``|w|`` over ``motoring_speed_width``.
    Always positive; practically zero at closed throttle.

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(torque, speed, params.fuel_lower_heating_value)
    indicated = torque + friction_torque(speed, params)
    eps = params.fuel_cut_width
    positive = 0.5 * (indicated + m.sqrt(indicated * indicated + eps * eps))
    fuel_power = (positive * smooth_abs(speed, params.motoring_speed_width)
                  * enrichment_factor(torque, speed, params)
                  / indicated_efficiency(speed, params))
    return fuel_power / params.fuel_lower_heating_value


def bsfc(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Brake-specific fuel consumption ``m_f / (T w)`` [kg/J]; meaningful for ``T w > 0``.

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    return fuel_rate(torque, speed, params) / engine_power(torque, speed)


def bsfc_g_per_kwh(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Brake-specific fuel consumption [g/kWh] (the plotting unit of :func:`bsfc`).

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    return G_PER_KWH * bsfc(torque, speed, params)


def brake_efficiency(torque: Any, speed: Any, params: EngineParams) -> Any:
    """Brake efficiency ``T w / (m_f LHV)`` [-].

    Parameters
    ----------
    torque : float, array or casadi expression
        Brake torque [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    return engine_power(torque, speed) / (fuel_rate(torque, speed, params)
                                          * params.fuel_lower_heating_value)


def fuel_consumption_l_per_100km(fuel_mass: Any, distance: Any, params: EngineParams) -> Any:
    """Fuel consumption [L/100 km] from burnt fuel mass [kg] over ``distance`` [m].

    Parameters
    ----------
    fuel_mass : float, array or casadi expression
        Burnt fuel mass [kg].
    distance : float, array or casadi expression
        Distance driven [m], ``> 0``.
    params : EngineParams
        Engine parameters.
    """
    return fuel_mass / params.fuel_density * 1e3 / (distance / 1e5)


# -- torque dynamics (seed 004 eq. 1) -----------------------------------------------------------
def delayed_torque(delay_state: Any, steady: Any) -> Any:
    """Output of the Pade(1,1) dead time: ``T_d = 2 x_d - T_s`` [N m].

    ``e^(-tau s) ~ (1 - tau s/2) / (1 + tau s/2) = -1 + 2 / (1 + tau s/2)``, so with the state
    ``x_d = T_s / (1 + tau s/2)`` the delayed torque is ``2 x_d - T_s``; it jumps by ``-dT_s``
    at a step (the non-minimum-phase zero of the Pade approximation).

    Parameters
    ----------
    delay_state : float, array or casadi expression
        Pade state ``x_d`` (``engine_torque_delay_state``) [N m].
    steady : float, array or casadi expression
        Steady torque ``T_s`` entering the dead time [N m].
    """
    return 2.0 * delay_state - steady


def torque_dynamics(delay_state: Any, torque: Any, steady: Any,
                    params: EngineParams) -> tuple[Any, Any]:
    """Derivatives of seed 004 eq. 1 ``T_e = e^(-tau s) T_s / (k_tau s + 1)``.

    Pade(1,1) for the dead time in series with the first-order lag, in state-space form:

    * ``dx_d/dt = (2 / tau) (T_s - x_d)``  (state ``engine_torque_delay_state``),
    * ``dT_l/dt = (2 x_d - T_s - T_l) / k_tau``  (state ``engine_torque_lagged``).

    ``T_l`` is the lagged torque before the engine limits (:func:`delivered_torque`).  At
    steady state ``x_d = T_l = T_s``.

    Parameters
    ----------
    delay_state : float, array or casadi expression
        Pade state ``x_d`` (``engine_torque_delay_state``) [N m].
    torque : float, array or casadi expression
        Lagged torque ``T_l`` (``engine_torque_lagged``) [N m].
    steady : float, array or casadi expression
        Steady torque ``T_s`` from the map [N m].
    params : EngineParams
        Engine parameters.

    Returns
    -------
    tuple
        ``(dx_d/dt [N m/s], dT_l/dt [N m/s])``.
    """
    d_delay = 2.0 / params.dead_time * (steady - delay_state)
    d_torque = (delayed_torque(delay_state, steady) - torque) / params.lag_time_constant
    return d_delay, d_torque


def fuel_cut_factor(speed: Any, params: EngineParams) -> Any:
    """Rev-limiter factor [-]: 1 fuelled, 0 fuel cut (a smooth cut, no hysteresis).

    ``0.5 (1 - tanh((w - w_c) / (b / 6)))`` with ``w_c = max_speed - b / 2`` and
    ``b = rev_limiter_band``: 0.9975 at ``max_speed - b``, 0.0025 at ``max_speed``.  A smooth
    cut rather than an event with a hysteresis state: it acts on the delivered torque (a fuel
    cut takes effect within a combustion cycle, far faster than the manifold lag), so the
    limited speed is a first-order equilibrium below ``max_speed`` without chattering, and
    the model stays differentiable for linearisation, discretisation and optimisation.

    Parameters
    ----------
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(speed)
    band = params.rev_limiter_band
    return 0.5 * (1.0 - m.tanh((speed - (params.max_speed - 0.5 * band)) / (band / 6.0)))


def delivered_torque(lagged: Any, speed: Any, params: EngineParams) -> Any:
    """Delivered brake torque ``T_e`` [N m] from the lagged torque ``T_l`` [N m].

    ``T_e = T_mot + c(w) (T_c - T_mot)`` with the rev-limiter factor ``c = fuel_cut_factor(w)``
    in [0, 1] and the full-load clip ``T_c`` of the excess ``d = T_l - (T_full - e)`` over a
    knee ``e = full_load_clip_width`` below the full-load torque: ``T_c = T_l`` for
    ``d <= 0`` (exact below the knee), ``T_l - d^2 / (4 e)`` for ``0 < d < 2 e`` and
    ``T_full`` beyond (continuous with its first derivative; ``T_full - e / 4`` at
    ``T_l = T_full``).  ``T_c - T_full = -(d - 2 e)^2 / (4 e) <= 0`` on the blend, so
    ``T_e <= T_full(w)`` and the power ``T_e w`` never exceeds the full-load power at that
    speed (``w > 0``).

    Parameters
    ----------
    lagged : float, array or casadi expression
        Lagged torque ``T_l`` before the engine limits [N m].
    speed : float, array or casadi expression
        Engine (crankshaft) speed [rad/s].
    params : EngineParams
        Engine parameters.
    """
    m = backend(lagged, speed)
    t_full = full_load_torque(speed, params)
    t_mot = motoring_torque(speed, params)
    knee = params.full_load_clip_width
    excess = m.fmax(lagged - (t_full - knee), 0.0)
    blend = m.fmin(excess, 2.0 * knee)
    clipped = lagged - blend * blend / (4.0 * knee) - (excess - blend)
    return clipped - (1.0 - fuel_cut_factor(speed, params)) * (clipped - t_mot)



# -- submodel and standalone model ------------------------------------------------------------
def add_engine(asm: Assembly, p: Any, *, shaft: str = "engine_speed",
               initial_torque: float = 0.0, initial_throttle: float = 0.0) -> None:
    """Submodel: the engine on ``shaft`` (seed 004 eq. 1, seed 001 eq. 1).

    Declares the input ``throttle`` and the torque states (Pade dead time and lag, starting at
    ``initial_torque`` [N m]), puts the delivered torque ``T_e`` (:func:`delivered_torque`:
    full-load clip and rev limiter, output ``engine_torque``) and the inertia ``J_e`` on the
    shaft and publishes the map, power and fuel outputs.  ``p`` is an
    :class:`~cvt_casadi.parameters.engine.EngineParams` or a parameter view of one.

    Parameters
    ----------
    asm : Assembly
        The assembly the engine is added to.
    p : EngineParams or parameter view
        Engine parameters, numeric or a parameter view with symbolic fields.
    shaft : str
        Name of the shaft (speed signal) the engine drives.
    initial_torque : float
        Start value of both torque states [N m].
    initial_throttle : float
        Default value of the ``throttle`` input [-].
    """
    w = asm.speed(shaft)
    x_d = asm.state(DELAY_STATE, start=initial_torque)
    t_lag = asm.state(LAG_STATE, start=initial_torque)
    throttle = asm.input("throttle", default=initial_throttle)
    t_s = steady_torque(throttle, w, p)
    d_delay, d_lag = torque_dynamics(x_d, t_lag, t_s, p)
    asm.ode(DELAY_STATE, d_delay)
    asm.ode(LAG_STATE, d_lag)
    t_e = asm.output(TORQUE, delivered_torque(t_lag, w, p))
    asm.inertia(shaft, p.inertia)
    asm.torque(shaft, t_e)

    power = engine_power(t_e, w)
    m_f = fuel_rate(t_e, w, p)
    asm.output("engine_torque_steady", t_s)
    asm.output("engine_torque_delayed", delayed_torque(x_d, t_s))
    asm.output("engine_fuel_cut_factor", fuel_cut_factor(w, p))
    asm.output("engine_full_load_torque", full_load_torque(w, p))
    asm.output("engine_load_fraction", t_e / full_load_torque(w, p))
    asm.output("engine_power", power)
    asm.output("fuel_rate", m_f)
    asm.output("fuel_power", m_f * p.fuel_lower_heating_value)
    smooth_power = 0.5 * (power + backend(power).sqrt(power * power
                                                      + p.bsfc_power_width**2))
    asm.output("bsfc", m_f / smooth_power)
    asm.output("engine_efficiency", power / (m_f * p.fuel_lower_heating_value))


def check_symbolic_fields(symbolic: tuple[str, ...]) -> None:
    """Refuse symbolic full-load anchors (their curve shape is solved numerically).

    Parameters
    ----------
    symbolic : tuple of str
        Engine fields requested as symbolic parameters.
    """
    fixed = sorted(set(symbolic) & set(FULL_LOAD_FIELDS))
    if fixed:
        raise ValueError(f"symbolic = {fixed} is not allowed: the full-load anchors "
                         f"{list(FULL_LOAD_FIELDS)} fix a numerically solved curve shape")


def engine_model(params: EngineParams, *, initial_speed: float | None = None,
                 initial_throttle: float = 0.0, symbolic: tuple[str, ...] = (),
                 name: str = "engine", symbol_type: str = "SX") -> Model:
    """Build the engine alone as a :class:`~cvt_casadi.model.Model`.

    Parameters
    ----------
    params : EngineParams
        Numeric parameters.
    initial_speed : float, optional
        Start value of the engine speed [rad/s]; default ``params.idle_speed``.
    initial_throttle : float
        Default of the throttle input [-]; the torque states start at the steady torque of
        this throttle at ``initial_speed`` (equilibrium of the torque dynamics).
    symbolic : tuple of str
        Fields that become model parameters (e.g. ``("inertia", "dead_time")``); the
        full-load anchors (``FULL_LOAD_FIELDS``) cannot, their shape is solved numerically.
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.

    Returns
    -------
    Model
        States ``engine_speed`` [rad/s], ``engine_torque_delay_state`` [N m] (Pade state),
        ``engine_torque_lagged`` [N m] (lagged torque, before the limits); inputs
        ``throttle`` [-] in [0, 1] and ``engine_load_torque`` [N m]; the outputs of
        :func:`add_engine` (``engine_torque``: the delivered torque).
    """
    speed0 = params.idle_speed if initial_speed is None else float(initial_speed)
    if not (math.isfinite(speed0) and 0.0 <= speed0 <= params.max_speed):
        raise ValueError(f"initial_speed = {initial_speed!r} rad/s is out of range: must be "
                         f"0 <= value <= max_speed ({params.max_speed:g})")
    if not 0.0 <= initial_throttle <= 1.0:
        raise ValueError(f"initial_throttle = {initial_throttle!r} is out of range: must be "
                         "0 <= value <= 1")
    check_symbolic_fields(symbolic)
    torque0 = float(steady_torque(initial_throttle, speed0, params))
    asm = signals.assembly(name, symbol_type)
    p = asm.parameters(params, symbolic)
    asm.shaft("engine_speed", start=speed0)
    add_engine(asm, p, initial_torque=torque0, initial_throttle=initial_throttle)
    asm.torque("engine_speed", -asm.input("engine_load_torque"))
    return asm.build()
