"""Pulley and belt geometry of a two-pulley metal push-belt CVT.

Conventions (project design brief): pulley ``p`` is the primary (driver), ``s`` the
secondary (driven); ``a`` is the centre distance and ``R_p``, ``R_s`` the pitch radii.
With ``d = R_s - R_p`` and ``phi = asin(d / a)`` the wrap angles are
``alpha_p = pi - 2 phi`` and ``alpha_s = pi + 2 phi``, the belt pitch length is

    L = pi (R_p + R_s) + 2 d phi + 2 sqrt(a^2 - d^2)            (seed 001, eq. 48; seed 000)

and the geometric ratio is ``i = R_s / R_p`` (low gear ``i > 1``, overdrive ``i < 1``).
All quantities are SI (m, rad).

Every public function accepts floats, NumPy arrays and CasADi ``SX``/``MX``/``DM``
(see :mod:`cvt_casadi._math`).  Numeric arguments are validated and a ``ValueError``
names the offending quantity, its value and the allowed range; symbolic arguments are
not checked.  The inverse problems (radii from ratio, one radius from the other) are
solved by Newton's method: to convergence for numeric input, with a fixed number of
steps for symbolic input so that the result is an explicit, differentiable expression.

Fit check
---------
Radii are accepted only if the pitch circles do not overlap, ``R_p + R_s < a``.  This is
the physical limit (two real sheaves cannot interpenetrate; the pitch circles lie inside
the sheave rims) and, for positive radii, it implies the weaker mathematical condition
``|R_s - R_p| < a`` that the formula for ``L`` needs (``asin`` and ``sqrt`` domains).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi._math import backend, is_symbolic

Value = float | np.ndarray | cs.SX | cs.MX | cs.DM
"""A quantity that may be a float, a NumPy array or a CasADi expression."""

RATIO_NEWTON_STEPS = 2
"""Newton steps of :func:`radii_from_ratio` for symbolic input (radii from the ratio).

Measured from the closed-form first guess (:func:`_small_angle_guess`) against the
converged numeric solution, on the domain ratio 0.1 .. 10 (the car's 0.44 .. 2.44 and
beyond) with belt lengths 0.97 .. 1.03 times those of ``presets.passenger_car()``
(a = 0.15 m) and ``presets.bhate2009()`` (a = 0.5 m): max radius error after 1 step
1.0e-9 m (relative 1.1e-8, car at the ends of the ratio span), after 2 steps at
round-off (< 1e-16 m).  The whole mathematical domain (ratio 0.05 .. 20, belt length
from ``2 a`` up to touching pitch circles) needs 3 steps (relative error 1.9e-11 after
2): pass ``newton_steps`` there.  Tests: ``tests/test_geometry_newton.py``.
"""

RADIUS_NEWTON_STEPS = 2
"""Newton steps of :func:`secondary_radius` / :func:`primary_radius` for symbolic input.

On the domain of :data:`RATIO_NEWTON_STEPS` (the radius given is one of the radii for
ratio 0.1 .. 10): max radius error after 1 step 1.5e-8 m (relative 1.7e-6), after 2
steps 9.2e-16 m (relative 1.0e-13).  The whole mathematical domain needs 4 steps
(relative error 5.6e-11 after 3).
"""

_RELATIVE_TOLERANCE = 1e-14  # numeric convergence: |residual| < tol * L
_MAX_NUMERIC_ITERATIONS = 50  # numeric iteration cap (convergence needs <= ~6)


# --------------------------------------------------------------------------- validation
def _numeric(value: Any) -> np.ndarray | None:
    """Return ``value`` as a float array, or None if it is a CasADi object (not checked)."""
    if is_symbolic(value):
        return None
    return np.asarray(value, dtype=float)


def _require(name: str, value: Any, ok: Any, requirement: str, unit: str = "m") -> None:
    """Raise ``ValueError`` for the first element of ``value`` where ``ok`` is False.

    ``ok`` is a boolean array (broadcast against ``value``); NaN must already give False.
    """
    ok = np.asarray(ok, dtype=bool)
    if ok.all():
        return
    values = np.broadcast_to(np.asarray(value, dtype=float), np.broadcast(value, ok).shape)
    bad = values[~np.broadcast_to(ok, values.shape)].flat[0]
    units = f" {unit}" if unit else ""
    raise ValueError(f"{name} = {bad:.10g}{units} is out of range: {requirement}")


def _check_positive(name: str, value: Any, unit: str = "m") -> None:
    """Check that a numeric ``value`` is finite and > 0 (symbolic values pass)."""
    x = _numeric(value)
    if x is not None:
        _require(name, x, np.isfinite(x) & (x > 0.0), "must be finite and > 0", unit)


def _check_finite(name: str, value: Any, unit: str = "m") -> None:
    """Check that a numeric ``value`` is finite (symbolic values pass)."""
    x = _numeric(value)
    if x is not None:
        _require(name, x, np.isfinite(x), "must be finite", unit)


def _all_numeric(*args: Any) -> bool:
    return not is_symbolic(*args)


def _check_radii(r_p: Any, r_s: Any, center_distance: Any) -> None:
    """Positive finite radii and centre distance, and non-overlapping pitch circles."""
    _check_positive("center_distance", center_distance)
    _check_positive("r_p", r_p)
    _check_positive("r_s", r_s)
    if _all_numeric(r_p, r_s, center_distance):
        total = np.asarray(r_p, dtype=float) + np.asarray(r_s, dtype=float)
        a = np.asarray(center_distance, dtype=float)
        _require("r_p + r_s", total, total < a,
                 f"must be < center_distance = {np.max(a):.10g} m "
                 "(the pulleys' pitch circles would overlap)")


def _check_length_between(length: Any, lower: Any, upper: Any, context: str) -> None:
    """Check ``lower < belt_length < upper`` (numeric only); ``context`` explains the bounds."""
    if not _all_numeric(length, lower, upper):
        return
    x = np.asarray(length, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    ok_lo = np.broadcast_to(x > lo, np.broadcast(x, lo, hi).shape)
    ok_hi = np.broadcast_to(x < hi, ok_lo.shape)
    bounds = f"must be in ({np.min(lo):.10g}, {np.max(hi):.10g}) m"
    _require("belt_length", x, ok_lo, f"{bounds}, too short {context}")
    _require("belt_length", x, ok_hi, f"{bounds}, too long {context}")


def _check_belt_length(length: Any, center_distance: Any) -> None:
    """Positive finite belt length and centre distance, ``2 a < L < 2 pi a``.

    ``2 a`` is the length around two points (zero radii) and ``2 pi a`` the supremum of
    ``L`` over all non-overlapping pulleys (pitch circles touching, one radius -> 0).
    """
    _check_positive("center_distance", center_distance)
    _check_positive("belt_length", length)
    a = _numeric(center_distance)
    if a is not None:
        _check_length_between(length, 2.0 * a, 2.0 * math.pi * a,
                              "for this center_distance (2 a < L < 2 pi a)")


# --------------------------------------------------------------------------- formulas
def _half_angle(r_p: Value, r_s: Value, center_distance: Value) -> Value:
    """Belt-strand inclination ``phi = asin((R_s - R_p) / a)`` [rad] (seed 001, eqs. 48-50)."""
    m = backend(r_p, r_s, center_distance)
    return m.asin((r_s - r_p) / center_distance)


def _belt_length_unchecked(r_p: Value, r_s: Value, center_distance: Value) -> Value:
    # Seed 001 eq. 48 / seed 000: L = pi (R_p + R_s) + 2 d phi + 2 sqrt(a^2 - d^2).
    m = backend(r_p, r_s, center_distance)
    d = r_s - r_p
    phi = _half_angle(r_p, r_s, center_distance)
    return m.pi * (r_p + r_s) + 2.0 * d * phi + 2.0 * m.sqrt(center_distance**2 - d * d)


def _wrap_angles_unchecked(r_p: Value, r_s: Value, center_distance: Value) -> tuple:
    phi = _half_angle(r_p, r_s, center_distance)
    return math.pi - 2.0 * phi, math.pi + 2.0 * phi


def wrap_angles(r_p: Value, r_s: Value, center_distance: Value) -> tuple[Value, Value]:
    """Wrap angles of the belt on the primary and secondary pulley.

    ``alpha_p = pi - 2 phi`` and ``alpha_s = pi + 2 phi`` with
    ``phi = asin((R_s - R_p) / a)`` (seed 001, eqs. 48-50; seed 000).

    Parameters
    ----------
    r_p, r_s : float, array or CasADi expression
        Primary and secondary pitch radius [m], ``> 0`` with ``r_p + r_s < center_distance``.
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m], ``> 0``.

    Returns
    -------
    alpha_p, alpha_s : same type as the inputs
        Wrap angles [rad]; ``alpha_p + alpha_s = 2 pi``.

    Raises
    ------
    ValueError
        For numeric input out of range (see the module docstring for the fit check).
    """
    _check_radii(r_p, r_s, center_distance)
    return _wrap_angles_unchecked(r_p, r_s, center_distance)


def belt_length(r_p: Value, r_s: Value, center_distance: Value) -> Value:
    """Belt pitch length for the given pitch radii and centre distance.

    ``L = pi (R_p + R_s) + 2 d phi + 2 sqrt(a^2 - d^2)``, ``d = R_s - R_p``,
    ``phi = asin(d / a)`` (seed 001, eq. 48; seed 000).

    Parameters
    ----------
    r_p, r_s : float, array or CasADi expression
        Primary and secondary pitch radius [m], ``> 0`` with ``r_p + r_s < center_distance``.
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m], ``> 0``.

    Returns
    -------
    L : same type as the inputs
        Belt pitch length [m].

    Raises
    ------
    ValueError
        For numeric input out of range.
    """
    _check_radii(r_p, r_s, center_distance)
    return _belt_length_unchecked(r_p, r_s, center_distance)


def belt_length_gradient(r_p: Value, r_s: Value, center_distance: Value) -> tuple[Value, Value]:
    """Partial derivatives ``(dL/dR_p, dL/dR_s)`` of the belt pitch length [m/m = 1].

    Differentiating seed 001 eq. 48, the ``d/sqrt(a^2 - d^2)`` terms of ``d(2 d phi)`` and
    ``d(2 sqrt(a^2 - d^2))`` cancel and ``dL/dd = 2 phi``, so the gradient equals the wrap
    angles: ``dL/dR_p = pi - 2 phi = alpha_p`` and ``dL/dR_s = pi + 2 phi = alpha_s``
    (seed 000, basis of eq. 6).  This function returns :func:`wrap_angles`.

    Parameters
    ----------
    r_p, r_s : float, array or CasADi expression
        Primary and secondary pitch radius [m].
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m].

    Returns
    -------
    dL_dr_p, dL_dr_s : same type as the inputs
        ``alpha_p`` and ``alpha_s`` [rad, i.e. m of belt per m of radius].
    """
    return wrap_angles(r_p, r_s, center_distance)


def secondary_radius_rate(r_p_dot: Value, r_p: Value, r_s: Value,
                          center_distance: Value) -> Value:
    """Rate of the secondary radius that keeps the belt length constant.

    ``dL = alpha_p dR_p + alpha_s dR_s = 0`` gives
    ``dR_s/dt = -(alpha_p / alpha_s) dR_p/dt`` (seed 000, eq. 6).

    Parameters
    ----------
    r_p_dot : float, array or CasADi expression
        Rate of change of the primary pitch radius [m/s], any finite sign.
    r_p, r_s : float, array or CasADi expression
        Current primary and secondary pitch radius [m].
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m].

    Returns
    -------
    r_s_dot : same type as the inputs
        Rate of change of the secondary pitch radius [m/s].
    """
    _check_finite("r_p_dot", r_p_dot, "m/s")
    alpha_p, alpha_s = wrap_angles(r_p, r_s, center_distance)
    return -(alpha_p / alpha_s) * r_p_dot


def ratio_from_radii(r_p: Value, r_s: Value) -> Value:
    """Geometric ratio ``i = R_s / R_p`` [-] (low gear ``i > 1``, overdrive ``i < 1``).

    Parameters
    ----------
    r_p, r_s : float, array or CasADi expression
        Primary and secondary pitch radius [m], finite and ``> 0``.

    Returns
    -------
    ratio : same type as the inputs
    """
    _check_positive("r_p", r_p)
    _check_positive("r_s", r_s)
    return r_s / r_p


def sheave_stroke(r: Value, r_min: Value, sheave_half_angle: Value) -> Value:
    """Axial travel of the movable sheave from the ``r_min`` stop to pitch radius ``r``.

    ``x = 2 tan(beta) (R - R_min)``: with one movable sheave of half-angle ``beta`` the
    belt moves radially by ``dR`` when the gap widens by ``2 tan(beta) dR``
    (project design brief).

    Parameters
    ----------
    r : float, array or CasADi expression
        Pitch radius [m], ``r >= r_min``.
    r_min : float, array or CasADi expression
        Pitch radius at zero stroke (sheaves against the stop) [m], ``> 0``.
    sheave_half_angle : float, array or CasADi expression
        Sheave half-angle ``beta`` [rad], ``0 < beta < pi/2`` (typically 11 deg).

    Returns
    -------
    x : same type as the inputs
        Sheave stroke [m].
    """
    _check_positive("r", r)
    _check_positive("r_min", r_min)
    beta = _numeric(sheave_half_angle)
    if beta is not None:
        _require("sheave_half_angle", beta, (beta > 0.0) & (beta < 0.5 * math.pi),
                 "must be in (0, pi/2) rad", "rad")
    if _all_numeric(r, r_min):
        _require("r", r, np.asarray(r, dtype=float) >= np.asarray(r_min, dtype=float),
                 f"must be >= r_min = {np.min(r_min):.10g} m")
    m = backend(r, r_min, sheave_half_angle)
    return 2.0 * m.tan(sheave_half_angle) * (r - r_min)


# --------------------------------------------------------------------------- inverse problems
def _newton(residual_and_slope: Callable[[Value], tuple[Value, Value]], x0: Value,
            length: Value, newton_steps: int | None, symbolic: bool,
            default_steps: int) -> Value:
    """Newton iteration ``x <- x - g(x) / g'(x)`` for a residual in metres of belt.

    All residuals used here are increasing and convex and every initial guess lies at or
    to the right of the root, so the iterates decrease monotonically to the root and
    never leave the domain.  Symbolic input (or an explicit ``newton_steps``): exactly
    that many steps (``default_steps`` if ``newton_steps`` is None).  Numeric input:
    iterate until ``|g| < 1e-14 L`` everywhere.
    """
    if newton_steps is not None or symbolic:
        steps = default_steps if newton_steps is None else newton_steps
        if not isinstance(steps, (int, np.integer)) or isinstance(steps, bool) or steps < 1:
            raise ValueError(f"newton_steps = {steps!r} is out of range: "
                             "must be an integer >= 1")
        x = x0
        for _ in range(steps):
            g, slope = residual_and_slope(x)
            x = x - g / slope
        return x
    x = x0
    tolerance = _RELATIVE_TOLERANCE * np.abs(length)
    for _ in range(_MAX_NUMERIC_ITERATIONS):
        g, slope = residual_and_slope(x)
        if np.all(np.abs(g) < tolerance):
            return x
        x = x - g / slope
    raise RuntimeError(f"Newton iteration did not converge in {_MAX_NUMERIC_ITERATIONS} "
                       f"iterations (max |residual| = {np.max(np.abs(g)):.3g} m)")


def _positive_quadratic_root(curvature: Value, slope: Value, offset: Value) -> Value:
    """Root of ``curvature x^2 + slope x = offset`` with ``slope > 0``, cancellation-free.

    ``x = 2 offset / (slope + sqrt(slope^2 + 4 curvature offset))``; valid at zero curvature.
    """
    m = backend(curvature, slope, offset)
    return 2.0 * offset / (slope + m.sqrt(slope * slope + 4.0 * curvature * offset))


def _small_angle_guess(slope: Value, spread: Value, offset: Value, a: Value) -> Value:
    """Closed-form first guess ``x >= x*`` for ``pi``-type belt-length equations.

    Both inverse problems reduce to ``slope x + 2 a f(d / a) - 2 a = offset`` with
    ``d = spread x`` and ``f(s) = s asin(s) + sqrt(1 - s^2)``.  ``f' = asin``,
    ``f'' = 1 / sqrt(1 - s^2)``: every Taylor coefficient of ``f`` is positive, so each
    truncation ``f ~ 1 + s^2/2 + s^4/24`` is a lower bound and its root lies at or right
    of the true root ``x*``.  The quadratic truncation is solved in closed form; one
    Newton step on the (convex, increasing) quartic truncation from that root stays
    right of the quartic root, so the guess ``x`` satisfies ``x >= x*`` and its error is
    of order ``s^6`` instead of ``s^4`` (max radius error 3.4e-7 m instead of 1.5e-5 m
    over the car's ratio range 0.44 .. 2.44).
    """
    c2 = spread * spread / a  # 2 a * (s^2 / 2) = d^2 / a
    c4 = c2 * c2 / (12.0 * a)  # 2 a * (s^4 / 24) = d^4 / (12 a^3)
    x = _positive_quadratic_root(c2, slope, offset)
    x2 = x * x
    return x - c4 * x2 * x2 / (slope + 2.0 * c2 * x + 4.0 * c4 * x2 * x)


def _other_radius(r_known: Value, length: Value, center_distance: Value,
                  newton_steps: int | None) -> Value:
    """Radius of one pulley given the other's radius and the belt length (unchecked).

    ``L`` is symmetric in ``R_p`` and ``R_s`` (``d phi`` is even in ``d``), so the same
    solver serves both pulleys.  With ``u = x - r_known`` the residual is
    ``g(x) = L(r_known, x) - L`` with slope ``pi + 2 asin(u / a)`` (the wrap angle on the
    unknown pulley, seed 000) and ``g'' = 2 / (a cos phi) > 0``.  The initial guess
    (:func:`_small_angle_guess` with ``d = u``) solves the small-angle expansion
    ``L ~ pi (2 r_known + u) + 2 a + u^2 / a + u^4 / (12 a^3)``, a lower bound of ``L``,
    so the guess is at or right of the root.
    It is capped at the touching radius ``a - r_known`` (where ``g > 0`` for valid ``L``).
    """
    m = backend(r_known, length, center_distance)
    a = center_distance
    u0 = _small_angle_guess(m.pi, 1.0, length - 2.0 * a - 2.0 * m.pi * r_known, a)
    x0 = m.fmin(r_known + u0, a - r_known)

    def residual_and_slope(x: Value) -> tuple[Value, Value]:
        residual = _belt_length_unchecked(r_known, x, a) - length
        return residual, m.pi + 2.0 * m.asin((x - r_known) / a)

    return _newton(residual_and_slope, x0, length, newton_steps,
                   is_symbolic(r_known, length, center_distance), RADIUS_NEWTON_STEPS)


def _solve_other_radius(known_name: str, r_known: Value, length: Value,
                        center_distance: Value, newton_steps: int | None) -> Value:
    """Validate and solve for the radius of the pulley opposite to ``known_name``."""
    _check_belt_length(length, center_distance)
    _check_positive(known_name, r_known)
    if _all_numeric(r_known, center_distance):
        _require(known_name, r_known,
                 np.asarray(r_known, dtype=float) < np.asarray(center_distance, dtype=float),
                 f"must be < center_distance = {np.max(center_distance):.10g} m")
        # L increases with the unknown radius (slope = wrap angle > 0): the solution lies
        # between the lengths for a vanishing radius and for touching pitch circles.
        _check_length_between(
            length,
            _belt_length_unchecked(r_known, np.zeros_like(r_known, dtype=float),
                                   center_distance),
            _belt_length_unchecked(r_known, center_distance - np.asarray(r_known),
                                   center_distance),
            f"for {known_name} = {np.max(r_known):.10g} m and this center_distance "
            "(between a vanishing other radius and touching pitch circles)")
    return _other_radius(r_known, length, center_distance, newton_steps)


def secondary_radius(r_p: Value, belt_length: Value, center_distance: Value,
                     newton_steps: int | None = None) -> Value:
    """Secondary pitch radius ``R_s`` that closes a belt of length ``L`` around ``R_p``.

    Solves ``L(R_p, R_s) = L`` (seed 001, eq. 48) for ``R_s`` by Newton's method.

    Parameters
    ----------
    r_p : float, array or CasADi expression
        Primary pitch radius [m], ``0 < r_p < center_distance``.
    belt_length : float, array or CasADi expression
        Belt pitch length [m]; must admit ``0 < R_s < a - R_p``.
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m], ``> 0``.
    newton_steps : int, optional
        Fixed number of Newton steps.  Default: iterate to ``|residual| < 1e-14 L`` for
        numeric input, :data:`RADIUS_NEWTON_STEPS` for symbolic input.

    Returns
    -------
    r_s : same type as the inputs
        Secondary pitch radius [m].

    Raises
    ------
    ValueError
        For numeric input out of range.
    RuntimeError
        If the numeric iteration does not converge (not expected for valid input).
    """
    return _solve_other_radius("r_p", r_p, belt_length, center_distance, newton_steps)


def primary_radius(r_s: Value, belt_length: Value, center_distance: Value,
                   newton_steps: int | None = None) -> Value:
    """Primary pitch radius ``R_p`` that closes a belt of length ``L`` around ``R_s``.

    Solves ``L(R_p, R_s) = L`` (seed 001, eq. 48) for ``R_p``; see
    :func:`secondary_radius` (``L`` is symmetric in the two radii).

    Parameters
    ----------
    r_s : float, array or CasADi expression
        Secondary pitch radius [m], ``0 < r_s < center_distance``.
    belt_length : float, array or CasADi expression
        Belt pitch length [m]; must admit ``0 < R_p < a - R_s``.
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m], ``> 0``.
    newton_steps : int, optional
        As in :func:`secondary_radius`.

    Returns
    -------
    r_p : same type as the inputs
        Primary pitch radius [m].
    """
    return _solve_other_radius("r_s", r_s, belt_length, center_distance, newton_steps)


def radii_from_ratio(ratio: Value, belt_length: Value, center_distance: Value,
                     newton_steps: int | None = None) -> tuple[Value, Value]:
    """Pitch radii for a geometric ratio ``i`` and belt length ``L``.

    Solves ``L(R_p, i R_p) = L`` for ``R_p`` (seed 001, eqs. 48-50), then ``R_s = i R_p``.
    Along the ratio line the residual has slope ``alpha_p + i alpha_s`` and curvature
    ``2 (i - 1)^2 / (a cos phi) >= 0``.  The initial guess (:func:`_small_angle_guess`
    with ``d = (i - 1) R_p``) solves the small-angle expansion
    ``L ~ pi (1 + i) R_p + 2 a + d^2 / a + d^4 / (12 a^3)`` (a lower bound of ``L``, so
    the guess is at or right of the root), capped at the touching radius
    ``a / (1 + i)``; Newton then decreases monotonically to the root.

    Parameters
    ----------
    ratio : float, array or CasADi expression
        Geometric ratio ``R_s / R_p`` [-], ``> 0``.
    belt_length : float, array or CasADi expression
        Belt pitch length [m], between ``2 a`` and the length at which the pitch circles
        touch for this ratio.
    center_distance : float, array or CasADi expression
        Distance between the pulley axes [m], ``> 0``.
    newton_steps : int, optional
        Fixed number of Newton steps.  Default: iterate to ``|residual| < 1e-14 L`` for
        numeric input (vectorised over arrays), :data:`RATIO_NEWTON_STEPS` for symbolic
        input (differentiable; round-off accuracy on the domain documented there).

    Returns
    -------
    r_p, r_s : same type as the inputs
        Primary and secondary pitch radius [m].

    Raises
    ------
    ValueError
        For numeric input out of range.
    RuntimeError
        If the numeric iteration does not converge (not expected for valid input).
    """
    _check_belt_length(belt_length, center_distance)
    _check_positive("ratio", ratio, "")
    m = backend(ratio, belt_length, center_distance)
    a = center_distance
    r_touch = a / (1.0 + ratio)  # R_p at which R_p + R_s = a (pitch circles touch)
    if _all_numeric(ratio, belt_length, center_distance):
        _check_length_between(
            belt_length, 2.0 * np.asarray(a, dtype=float),
            _belt_length_unchecked(r_touch, ratio * r_touch, a),
            f"for ratio = {np.max(ratio):.10g} and this center_distance "
            "(between zero radii and touching pitch circles)")
    r0 = _small_angle_guess(m.pi * (1.0 + ratio), ratio - 1.0, belt_length - 2.0 * a, a)
    r0 = m.fmin(r0, r_touch)

    def residual_and_slope(r_p: Value) -> tuple[Value, Value]:
        r_s = ratio * r_p
        alpha_p, alpha_s = _wrap_angles_unchecked(r_p, r_s, a)
        return _belt_length_unchecked(r_p, r_s, a) - belt_length, alpha_p + ratio * alpha_s

    r_p = _newton(residual_and_slope, r0, belt_length, newton_steps,
                  is_symbolic(ratio, belt_length, center_distance), RATIO_NEWTON_STEPS)
    return r_p, ratio * r_p


# --------------------------------------------------------------------------- ratio range
def _limit_ratio(known: str, r_known_min: float, other: str, r_other_max: float,
                 length: float, a: float) -> tuple[float, float]:
    """Radii ``(r_known, r_other)`` at the end of the range where ``r_known`` is smallest.

    Along a constant-length path the other radius decreases as the known one grows, so the
    extreme is the known pulley at its minimum, unless the other pulley would then exceed
    its maximum; then the other pulley sits at its maximum instead.  ``known`` and
    ``other`` are ``"p"`` or ``"s"`` (used in error messages).
    """
    r_other = _solve_other_radius(f"r_{known}_min", r_known_min, length, a, None)
    if r_other <= r_other_max:
        return r_known_min, r_other
    return _solve_other_radius(f"r_{other}_max", r_other_max, length, a, None), r_other_max


def _ratio_range_numeric(length: float, a: float, r_p_min: float, r_s_min: float,
                         r_p_max: float, r_s_max: float) -> tuple[float, float]:
    _check_belt_length(length, a)
    for pulley, r_min, r_max in (("p", r_p_min, r_p_max), ("s", r_s_min, r_s_max)):
        _check_positive(f"r_{pulley}_min", r_min)
        _require(f"r_{pulley}_max", r_max, (r_max > r_min) & ~np.isnan(r_max),
                 f"must be > r_{pulley}_min = {r_min:.10g} m")
    r_p_lo, r_s_hi = _limit_ratio("p", r_p_min, "s", r_s_max, length, a)
    r_s_lo, r_p_hi = _limit_ratio("s", r_s_min, "p", r_p_max, length, a)
    i_min, i_max = r_s_lo / r_p_hi, r_s_hi / r_p_lo
    if not i_min < i_max:
        raise ValueError(f"ratio range [{i_min:.10g}, {i_max:.10g}] is empty: the radius "
                         f"limits are incompatible with belt_length = {length:.10g} m and "
                         f"center_distance = {a:.10g} m")
    return float(i_min), float(i_max)


def ratio_range(belt_length: Value, center_distance: Value, r_p_min: Value, r_s_min: Value,
                r_p_max: Value = math.inf, r_s_max: Value = math.inf) -> tuple[Value, Value]:
    """Admissible range ``(i_min, i_max)`` of the geometric ratio ``R_s / R_p``.

    Along the constant-length path ``R_s`` decreases as ``R_p`` grows (seed 000, eq. 6),
    so the ratio decreases monotonically with ``R_p``:

    * ``i_max`` (low gear): primary at ``r_p_min``, unless the secondary then exceeds
      ``r_s_max``, in which case the secondary is at ``r_s_max``;
    * ``i_min`` (overdrive): secondary at ``r_s_min``, unless the primary then exceeds
      ``r_p_max``, in which case the primary is at ``r_p_max``.

    Parameters
    ----------
    belt_length : float or CasADi expression
        Belt pitch length [m].
    center_distance : float or CasADi expression
        Distance between the pulley axes [m].
    r_p_min, r_s_min : float or CasADi expression
        Minimum pitch radii [m], ``> 0``.
    r_p_max, r_s_max : float or CasADi expression, optional
        Maximum pitch radii [m], ``> r_min`` (default: unlimited).

    Returns
    -------
    i_min, i_max : float (numeric input; arrays broadcast element-wise) or CasADi expression
        Smallest (overdrive) and largest (low gear) geometric ratio [-].

    Raises
    ------
    ValueError
        For numeric input out of range, or if the range is empty (``i_min >= i_max``).

    Notes
    -----
    With symbolic input the two candidates at each end are combined with ``fmin``; a
    finite maximum radius must then be attainable for the given belt length.
    """
    args = (belt_length, center_distance, r_p_min, r_s_min, r_p_max, r_s_max)
    if _all_numeric(*args):
        if all(np.ndim(x) == 0 for x in args):
            return _ratio_range_numeric(*(float(x) for x in args))
        i_min, i_max = np.vectorize(_ratio_range_numeric, otypes=[float, float])(*args)
        return i_min, i_max
    m = backend(*args)
    steps = RADIUS_NEWTON_STEPS
    i_max = _other_radius(r_p_min, belt_length, center_distance, steps) / r_p_min
    i_min = r_s_min / _other_radius(r_s_min, belt_length, center_distance, steps)
    if is_symbolic(r_s_max) or math.isfinite(r_s_max):
        r_p_at_max = _other_radius(r_s_max, belt_length, center_distance, steps)
        i_max = m.fmin(i_max, r_s_max / r_p_at_max)
    if is_symbolic(r_p_max) or math.isfinite(r_p_max):
        r_s_at_max = _other_radius(r_p_max, belt_length, center_distance, steps)
        i_min = m.fmax(i_min, r_s_at_max / r_p_max)
    return i_min, i_max
