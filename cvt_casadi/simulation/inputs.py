"""Inputs of a simulation: :class:`TimeSeries`, input specifications and the validated plan.

Everything here runs before any solver: a bad grid, tolerance or input raises ``ValueError``
(or ``KeyError`` for an unknown name) naming the culprit.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..model import Model

__all__ = ["MAX_GRID_POINTS", "Plan", "TimeSeries", "as_series", "check_grid_size",
           "check_max_num_steps", "check_time_grid", "check_tolerance"]

#: Largest number of time points (output grid plus input breakpoints) a run accepts; a larger
#: grid is refused with a ``ValueError`` before any array of that size is allocated.
MAX_GRID_POINTS = 10_000_000

_INTERPOLATIONS = ("linear", "previous")


class TimeSeries:
    """A scalar input signal given at breakpoints.

    Parameters
    ----------
    times : array_like
        Strictly increasing breakpoints [s].
    values : array_like
        Values at the breakpoints [SI] (same length as ``times``).
    interpolation : {"linear", "previous"}
        ``"linear"``: piecewise linear between breakpoints; ``"previous"``: each value is held
        until the next breakpoint (zero-order hold, steps at the breakpoints). Before the first
        breakpoint the first value holds, after the last the last value holds.
    """

    def __init__(self, times: Any, values: Any, interpolation: str = "linear"):
        times = np.atleast_1d(np.asarray(times, dtype=float))
        values = np.atleast_1d(np.asarray(values, dtype=float))
        if times.ndim != 1 or times.shape != values.shape or times.size == 0:
            raise ValueError(
                f"TimeSeries: times and values must be 1-D of equal, non-zero length; "
                f"got shapes {times.shape} and {values.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ValueError("TimeSeries: times and values must be finite")
        if np.any(np.diff(times) <= 0):
            k = int(np.argmax(np.diff(times) <= 0))
            raise ValueError(
                f"TimeSeries: times must be strictly increasing; times[{k}] = {times[k]} "
                f">= times[{k + 1}] = {times[k + 1]}")
        if interpolation not in _INTERPOLATIONS:
            raise ValueError(f"TimeSeries: interpolation = {interpolation!r} is not allowed: "
                             f"must be one of {list(_INTERPOLATIONS)}")
        self.times, self.values, self.interpolation = times, values, interpolation

    @classmethod
    def constant(cls, value: float) -> TimeSeries:
        """A signal that keeps ``value`` for all time."""
        return cls([0.0], [value])

    def __call__(self, t: Any) -> np.ndarray:
        """Value at ``t`` (right-continuous at steps)."""
        t = np.asarray(t, dtype=float)
        if self.interpolation == "linear":
            return np.interp(t, self.times, self.values)
        idx = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1)
        return self.values[idx]

    def step_times(self) -> np.ndarray:
        """Breakpoints where a held (``"previous"``) series changes value [s]; none if linear."""
        if self.interpolation != "previous":
            return np.zeros(0)
        return self.times[1:][np.diff(self.values) != 0.0]

    def interval_coefficients(self, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Value at the start and slope on each interval ``[knots[k], knots[k+1]]``."""
        start = self(knots[:-1])
        if self.interpolation == "previous":
            return start, np.zeros_like(start)
        end = np.interp(knots[1:], self.times, self.values)
        return start, (end - start) / np.diff(knots)


def as_series(name: str, spec: Any, t: np.ndarray) -> TimeSeries:
    """The :class:`TimeSeries` of input ``name`` from a user specification.

    ``spec`` is a number (constant), an array of ``len(t)`` values (piecewise linear on
    ``t``), a ``(times, values[, interpolation])`` tuple or a :class:`TimeSeries`.  Errors
    (wrong shape, NaN, infinity) name the input.

    Parameters
    ----------
    name : str
        Input name (for error messages).
    spec : float, array, tuple or TimeSeries
        The user's specification, in the input's unit [SI].
    t : numpy.ndarray
        Output grid [s].
    """
    if isinstance(spec, TimeSeries):
        return spec
    try:
        if isinstance(spec, tuple) and len(spec) in (2, 3) and np.ndim(spec[0]) == 1:
            return TimeSeries(*spec)
        arr = np.asarray(spec, dtype=float)
        if arr.ndim == 0:
            if not math.isfinite(float(arr)):
                raise ValueError(f"value {float(arr)!r} is not finite")
            return TimeSeries.constant(float(arr))
        if arr.shape == t.shape:
            if not np.all(np.isfinite(arr)):
                k = int(np.argmax(~np.isfinite(arr)))
                raise ValueError(f"value {arr[k]!r} at t[{k}] = {t[k]:g} s is not finite")
            return TimeSeries(t, arr)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"input '{name}': {exc}") from None
    raise ValueError(
        f"input '{name}': expected a number, an array of len(t) = {t.size} values, a "
        f"(times, values[, interpolation]) tuple or a TimeSeries; got shape {arr.shape}")


def check_grid_size(name: str, size: int) -> None:
    """Refuse a grid of more than :data:`MAX_GRID_POINTS` points (before allocating it).

    Parameters
    ----------
    name : str
        What the grid is, for the error message.
    size : int
        Number of points.
    """
    if size > MAX_GRID_POINTS:
        raise ValueError(
            f"{name} has {size} time points: more than the limit of {MAX_GRID_POINTS} "
            "(cvt_casadi.simulation.inputs.MAX_GRID_POINTS); use a coarser output grid or a "
            "shorter run")


def check_time_grid(t: Any) -> np.ndarray:
    """``t`` as a float array: 1-D, at least 2 finite, strictly increasing points, not too many.

    Parameters
    ----------
    t : array_like
        Output times [s].
    """
    size = t.size if isinstance(t, np.ndarray) else (len(t) if hasattr(t, "__len__") else 1)
    check_grid_size("t", int(size))  # before any conversion or copy
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least 2 time points; got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise ValueError(f"t must contain only finite values; t[{k}] = {t[k]!r}")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"t must be strictly increasing; t[{k}] = {t[k]} >= t[{k + 1}] = "
                         f"{t[k + 1]}")
    return t


def check_max_num_steps(value: Any) -> int:
    """``max_num_steps`` as an int >= 1.

    Parameters
    ----------
    value : object
        The requested ``max_num_steps``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(value)) or int(value) != value or value < 1:
        raise ValueError(f"max_num_steps = {value!r} is out of range: must be an integer >= 1")
    return int(value)


def check_tolerance(name: str, value: float) -> float:
    """A solver tolerance: finite, ``0 < value < 1``.

    Parameters
    ----------
    name : str
        ``"rtol"`` or ``"atol"``, for the error message.
    value : float
        The tolerance [-].
    """
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is out of range: must be a number, "
                         f"0 < {name} < 1") from None
    if not (math.isfinite(value) and 0 < value < 1):
        raise ValueError(f"{name} = {value!r} is out of range: must be 0 < {name} < 1")
    return value


class Plan:
    """Everything a run needs, validated: grid, numeric vectors, input coefficients.

    Parameters
    ----------
    model : Model
        The model to run.
    t : array_like
        Output times [s].
    inputs : mapping, optional
        Input specifications by name (see :func:`as_series`).
    x0 : mapping or sequence, optional
        Initial states [SI] by name, or a full vector.
    z0 : mapping, optional
        Guesses of the algebraic variables [SI] by name.
    params : mapping, optional
        Parameter values [SI] by name.
    sample_step : float, optional
        Largest step between event-indicator samples [s].
    """

    def __init__(self, model: Model, t: Any, inputs: Mapping[str, Any] | None,
                 x0: Mapping[str, float] | Sequence[float] | None,
                 z0: Mapping[str, float] | None, params: Mapping[str, float] | None,
                 sample_step: float | None = None):
        self.t = check_time_grid(t)
        self.x0 = (model.vector("state", x0) if x0 is None or isinstance(x0, Mapping)
                   else self._array_x0(model, x0))
        self.z_guess = model.vector("algebraic", z0)
        self.p = model.vector("parameter", params)
        unknown = sorted(set(inputs or {}) - set(model.names("input")))
        if unknown:
            raise KeyError(f"model '{model.name}' has no input(s) {unknown}; inputs: "
                           f"{model.names('input')}")
        self.series = {}
        for sig in model.inputs:
            spec = (inputs or {}).get(sig.name, sig.value)
            series = as_series(sig.name, spec, self.t)
            for v in (series.values.min(), series.values.max()):
                sig.check(v)
            self.series[sig.name] = series
        inner = [s.times[(s.times > self.t[0]) & (s.times < self.t[-1])]
                 for s in self.series.values()]
        if sample_step is not None:
            # event samples: every multiple of sample_step inside the run (absolute times, so
            # they do not depend on the output grid)
            span = (self.t[-1] - self.t[0]) / sample_step
            check_grid_size("t (with the input breakpoints and event samples inside it)",
                            self.t.size + sum(i.size for i in inner) + int(min(span, 1e12)))
            first = math.floor(self.t[0] / sample_step) + 1
            last = math.ceil(self.t[-1] / sample_step)
            samples = np.arange(first, last) * sample_step
            inner.append(samples[(samples > self.t[0]) & (samples < self.t[-1])])
        check_grid_size("t (with the input breakpoints inside it)",
                        self.t.size + sum(i.size for i in inner))
        knots = np.unique(np.concatenate([self.t, *inner]))
        # merge knots closer than round-off (an event sample next to an output time)
        close = np.diff(knots) <= 1e-12 * np.maximum(1.0, np.abs(knots[1:]))
        if close.any():
            keep = np.concatenate([[True], ~close])
            keep |= np.isin(knots, self.t)
            knots = knots[keep]
            knots = knots[np.concatenate([[True], np.diff(knots) > 0])]
        self.knots = knots
        self.output_index = np.searchsorted(self.knots, self.t)
        steps = np.unique(np.concatenate([[]] + [s.step_times() for s in self.series.values()]))
        cuts = np.searchsorted(self.knots, steps[(steps > self.t[0]) & (steps < self.t[-1])])
        bounds = [0, *cuts.tolist(), self.knots.size - 1]
        self.segments = list(itertools.pairwise(bounds))
        nu, nk = model.nu, self.knots.size
        # Integrator control per grid interval: u(t) = offset + slope * t (absolute time, so a
        # constant or linear stretch of an input keeps the same control over many intervals);
        # column k drives the interval that ends at knots[k] (column 0 repeats column 1).
        self.controls = np.zeros((2 * nu, nk))
        for j, series in enumerate(self.series.values()):
            start, slope = series.interval_coefficients(self.knots)
            self.controls[j, 1:] = start - slope * self.knots[:-1]
            self.controls[nu + j, 1:] = slope
        self.controls[:, 0] = self.controls[:, 1]
        self.input_values = np.array([s(self.knots) for s in self.series.values()]).reshape(
            nu, nk)

    def inputs_at(self, k: int, time: float) -> np.ndarray:
        """Input vector at ``time`` inside grid interval ``k`` (``knots[k] <= time <=
        knots[k + 1]``)."""
        nu = self.controls.shape[0] // 2
        column = self.controls[:, min(k + 1, self.knots.size - 1)]
        return column[:nu] + column[nu:] * time

    def interval_of(self, time: float) -> int:
        """Index ``k`` of the grid interval with ``knots[k] <= time < knots[k + 1]``."""
        k = int(np.searchsorted(self.knots, time, side="right")) - 1
        return min(max(k, 0), self.knots.size - 2)

    @staticmethod
    def _array_x0(model: Model, x0: Sequence[float]) -> np.ndarray:
        arr = np.asarray(x0, dtype=float).ravel()
        if arr.size != model.nx or not np.all(np.isfinite(arr)):
            raise ValueError(f"x0 must have {model.nx} finite values (states "
                             f"{model.names('state')}); got {arr.size}")
        return arr


