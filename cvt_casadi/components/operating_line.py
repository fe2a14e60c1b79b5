"""Optimal operating line of the engine (seed 000 Fig. 4): calibration from the fuel map.

The minimum-fuel engine speed for each brake power, computed from the engine component's fuel
map (:mod:`cvt_casadi.components.engine`) by bounded scalar minimisation
(:func:`optimal_operating_line`), and fitted by a smooth monotone spline usable in CasADi
(:func:`ool_speed_function`).  This is calibration on top of the physics, not physics: the
engine module does not depend on it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import casadi as cs
import numpy as np
from scipy.interpolate import BSpline, PPoly
from scipy.optimize import brentq, lsq_linear, minimize, minimize_scalar

from .._math import backend
from ..parameters.engine import EngineParams
from .engine import fuel_rate, full_load_torque


class OperatingLine(NamedTuple):
    """Optimal operating line: arrays of equal length, one point per power.

    Parameters
    ----------
    power : numpy.ndarray
        Brake power [W].
    speed : numpy.ndarray
        Minimum-fuel engine speed [rad/s].
    torque : numpy.ndarray
        Brake torque [N m].
    fuel_rate : numpy.ndarray
        Fuel mass flow [kg/s].
    """

    power: np.ndarray  #: brake power [W]
    speed: np.ndarray  #: engine speed [rad/s]
    torque: np.ndarray  #: brake torque [N m]
    fuel_rate: np.ndarray  #: fuel mass flow [kg/s]


def _speed_window(power: float, params: EngineParams, min_speed: float) -> tuple[float, float]:
    """Speeds where ``power`` is reachable: ``T_full(w) w >= power``, ``min_speed <= w <= max``."""

    def margin(w: float) -> float:
        return float(full_load_torque(w, params)) * w - power

    peak_speed = max(min_speed, params.rated_speed)  # full-load power falls above rated speed
    peak = margin(peak_speed) + power
    if power > peak * (1.0 + 1e-12):
        raise ValueError(f"power = {power!r} W is out of range: must be 0 <= value <= {peak:g} "
                         "(the full-load power available above min_speed)")
    if margin(peak_speed) <= 0.0:  # the maximum itself: a single admissible speed
        return peak_speed, peak_speed
    low = min_speed if margin(min_speed) >= 0.0 else brentq(margin, min_speed, peak_speed,
                                                            xtol=1e-10)
    high = (params.max_speed if margin(params.max_speed) >= 0.0
            else brentq(margin, peak_speed, params.max_speed, xtol=1e-10))
    return float(low), float(high)


def _best_speed(power: float, params: EngineParams, low: float, high: float,
                grid: int) -> float:
    """Speed in ``[low, high]`` of minimum fuel rate at constant ``power`` (grid + Brent)."""
    if high - low < 1e-9:
        return low
    speeds = np.linspace(low, high, grid)
    fuel = fuel_rate(power / speeds, speeds, params)
    k = int(np.argmin(fuel))
    lo, hi = speeds[max(k - 1, 0)], speeds[min(k + 1, grid - 1)]
    res = minimize_scalar(lambda w: float(fuel_rate(power / w, w, params)), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-7})
    return float(res.x) if res.fun <= fuel[k] else float(speeds[k])


def optimal_operating_line(params: EngineParams, powers: Any = None, n: int = 60, *,
                           min_speed: float | None = None, grid: int = 241) -> OperatingLine:
    """Minimum-fuel engine speed for each brake power, computed from the fuel map.

    For each power ``P`` the fuel rate ``m_f(P / w, w)`` is minimised over the speeds where
    ``P`` is reachable (``P / w <= T_full(w)``, ``min_speed <= w <= max_speed``): a grid of
    ``grid`` speeds finds the global basin, a bounded Brent search refines it.

    Parameters
    ----------
    params : EngineParams
        Engine parameters.
    powers : array_like, optional
        Brake powers [W] in ``[0, rated_power]``; default ``n`` points from 0 to rated power.
    n : int
        Number of default powers.
    min_speed : float, optional
        Lowest admissible speed [rad/s] (e.g. a drivability floor); default idle speed.
    grid : int
        Size of the coarse speed grid per power.

    Returns
    -------
    OperatingLine
        ``(power [W], speed [rad/s], torque [N m], fuel_rate [kg/s])``.
    """
    floor = params.idle_speed if min_speed is None else float(min_speed)
    if not params.idle_speed <= floor < params.max_speed:
        raise ValueError(f"min_speed = {min_speed!r} rad/s is out of range: must be idle_speed "
                         f"<= value < max_speed ({params.idle_speed:g} <= value < "
                         f"{params.max_speed:g})")
    if powers is None:
        if n < 2:
            raise ValueError(f"n = {n!r} is out of range: must be >= 2")
        powers = np.linspace(0.0, params.rated_power, n)
    powers = np.atleast_1d(np.asarray(powers, dtype=float))
    if powers.ndim != 1 or not np.all(np.isfinite(powers)) or np.any(powers < 0):
        raise ValueError("powers must be a 1-D array of finite values >= 0 W")
    speeds = np.array([_best_speed(float(pw), params, *_speed_window(float(pw), params, floor),
                                   grid) for pw in powers])
    torques = powers / speeds
    return OperatingLine(powers, speeds, torques, np.asarray(fuel_rate(torques, speeds, params)))


@dataclasses.dataclass(frozen=True)
class OperatingLineSpeed:
    """Smooth, non-decreasing target speed ``w(P)`` [rad/s] along the optimal operating line.

    A cubic spline in truncated-power form ``w = c(s) + sum_k d_k max(s - s_k, 0)^3`` of the
    stretched power coordinate ``s = (sqrt(1 + delta) - sqrt(1 + delta - x)) /
    (sqrt(1 + delta) - sqrt(delta))``, ``x = P / max_power`` clamped to [0, 1].  The stretch
    follows the square-root rise of the speed where the line meets the top of the full-load
    power curve (``dP/dw = 0`` at rated speed); ``delta`` keeps its slope finite.  Twice
    continuously differentiable in ``(0, max_power)``; evaluates on floats, arrays and CasADi
    symbols alike.

    Parameters
    ----------
    max_power : float
        Power at ``x = 1`` [W].
    stretch : float
        ``delta`` of the stretched coordinate [-].
    polynomial : tuple of float
        Cubic coefficients ``c0 .. c3`` in ``s`` on the first interval [rad/s].
    knots : tuple of float
        Interior knots ``s_k`` [-].
    jumps : tuple of float
        Truncated-power coefficients ``d_k`` [rad/s].
    """

    max_power: float  #: power at x = 1 [W]
    stretch: float  #: delta [-]
    polynomial: tuple[float, float, float, float]  #: cubic c0..c3 in s on the first interval
    knots: tuple[float, ...]  #: interior knots s_k [-]
    jumps: tuple[float, ...]  #: d_k [rad/s]

    def coordinate(self, power: Any) -> Any:
        """Stretched power coordinate ``s`` [-] in [0, 1]."""
        m = backend(power)
        x = m.fmin(m.fmax(power / self.max_power, 0.0), 1.0)
        top = math.sqrt(1.0 + self.stretch)
        return (top - m.sqrt(1.0 + self.stretch - x)) / (top - math.sqrt(self.stretch))

    def __call__(self, power: Any) -> Any:
        """Target engine speed [rad/s] at brake ``power`` [W]."""
        m = backend(power)
        s = self.coordinate(power)
        c0, c1, c2, c3 = self.polynomial
        out = c0 + s * (c1 + s * (c2 + s * c3))
        for knot, jump in zip(self.knots, self.jumps, strict=True):
            out = out + jump * m.fmax(s - knot, 0.0) ** 3
        return out

    def function(self, name: str = "ool_speed") -> cs.Function:
        """The same curve as a ``casadi.Function`` ``power [W] -> speed [rad/s]``."""
        power = cs.SX.sym("power")
        return cs.Function(name, [power], [self(power)], ["power"], ["speed"])


def _monotone_constrained_fit(basis: np.ndarray, target: np.ndarray, low: np.ndarray,
                              high: np.ndarray) -> np.ndarray:
    """B-spline coefficients: least squares with non-decreasing coefficients, low <= fit <= high.

    Coefficients ``c = L d`` (``L`` lower-triangular ones), increments ``d[1:] >= 0``; the
    box-constrained least-squares solution starts an SLSQP solve with the speed window.
    """
    n = basis.shape[1]
    design = basis @ np.tril(np.ones((n, n)))
    lower = np.r_[-np.inf, np.zeros(n - 1)]
    start = lsq_linear(design, target, bounds=(lower, np.inf), method="bvls", tol=1e-12).x
    scale = float(np.max(np.abs(target)))

    def objective(d):
        r = (design @ d - target) / scale
        return 0.5 * float(r @ r), design.T @ r / scale

    constraints = [{"type": "ineq", "fun": lambda d: (design @ d - low) / scale,
                    "jac": lambda d: design / scale},
                   {"type": "ineq", "fun": lambda d: (high - design @ d) / scale,
                    "jac": lambda d: -design / scale}]
    res = minimize(objective, start, jac=True, method="SLSQP", constraints=constraints,
                   bounds=[(None, None)] + [(0.0, None)] * (n - 1),
                   options={"maxiter": 500, "ftol": 1e-14})
    if not res.success:
        raise RuntimeError(f"operating-line fit failed: {res.message}")
    return np.tril(np.ones((n, n))) @ res.x


def ool_speed_function(params: EngineParams, *, n: int = 120, n_knots: int = 12,
                       stretch: float = 1e-3, min_speed: float | None = None,
                       tolerance: float = 0.5) -> OperatingLineSpeed:
    """Smooth monotone fit ``speed(power)`` of :func:`optimal_operating_line`.

    Least-squares cubic B-spline in the stretched coordinate of :class:`OperatingLineSpeed`
    (``n_knots`` uniform interior knots) fitted to the operating line at ``n`` powers, with
    non-decreasing coefficients (so the spline is non-decreasing) and, at every fitted power,
    the speed inside the window where that power is reachable (``P / w <= T_full(w)``, idle
    or ``min_speed`` to ``max_speed``) with a margin ``tolerance`` [rad/s].  Powers outside
    ``[0, rated_power]`` are clamped.

    Parameters
    ----------
    params : EngineParams
        Engine parameters.
    n : int
        Number of powers the line is computed at.
    n_knots : int
        Number of uniform interior knots.
    stretch : float
        ``delta`` of the stretched power coordinate [-].
    min_speed : float, optional
        Lowest speed of the window [rad/s] (default: idle).
    tolerance : float
        Margin of the fitted speed inside the reachable window [rad/s].
    """
    if n_knots < 1:
        raise ValueError(f"n_knots = {n_knots!r} is out of range: must be >= 1")
    if not 0.0 < stretch <= 1.0:
        raise ValueError(f"stretch = {stretch!r} is out of range: must be 0 < value <= 1")
    floor = params.idle_speed if min_speed is None else float(min_speed)
    line = optimal_operating_line(params, n=n, min_speed=floor)
    window = np.array([_speed_window(float(pw), params, floor) for pw in line.power])
    curve = OperatingLineSpeed(float(params.rated_power), float(stretch), (0.0,) * 4, (), ())
    s = np.clip(np.asarray(curve.coordinate(line.power)), 0.0, 1.0)
    knots = np.concatenate([np.zeros(4), np.linspace(0, 1, n_knots + 2)[1:-1], np.ones(4)])
    basis = BSpline.design_matrix(s, knots, 3).toarray()
    margin = np.minimum(tolerance, 0.5 * (window[:, 1] - window[:, 0]))
    coefficients = _monotone_constrained_fit(basis, np.asarray(line.speed),
                                             window[:, 0] + margin, window[:, 1] - margin)
    pp = PPoly.from_spline(BSpline(knots, coefficients, 3))
    breaks, coef = pp.x, pp.c  # coef[j, i] multiplies (s - breaks[i])^(3 - j) on interval i
    first = int(np.searchsorted(breaks, 0.0, side="right")) - 1
    c3, c2, c1, c0 = (float(v) for v in coef[:, first])
    inner = [i for i, b in enumerate(breaks) if 0.0 < b < 1.0]
    return dataclasses.replace(curve, polynomial=(c0, c1, c2, c3),
                               knots=tuple(float(breaks[i]) for i in inner),
                               jumps=tuple(float(coef[0, i] - coef[0, i - 1]) for i in inner))


