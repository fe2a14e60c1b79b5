"""Simulation of a :class:`~cvt_casadi.model.Model` with SUNDIALS through ``casadi.integrator``.

CVODES integrates ODE models, IDAS integrates DAEs (after a Newton solve for algebraic
variables consistent with the initial state).  The whole run is one integrator call over a
grid made of the requested output times and every breakpoint of the inputs; inputs are
piecewise linear (or held) between breakpoints and the solver restarts at each breakpoint, so
kinks and steps are integrated exactly.  States are scaled by their nominal values, so
``atol`` is relative to each state's nominal size.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import sys
import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from ._threading import serialized
from .model import Model
from .results import SimResult, SimulationError, solver_reason

__all__ = ["SimResult", "SimulationError", "TimeSeries", "simulate"]

_INTERPOLATIONS = ("linear", "previous")


class TimeSeries:
    """A scalar input signal given at breakpoints.

    Parameters
    ----------
    times : array_like
        Strictly increasing breakpoints [s].
    values : array_like
        Values at the breakpoints (same length as ``times``).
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


def _as_series(name: str, spec: Any, t: np.ndarray) -> TimeSeries:
    if isinstance(spec, TimeSeries):
        return spec
    if isinstance(spec, tuple) and len(spec) in (2, 3) and np.ndim(spec[0]) == 1:
        return TimeSeries(*spec)
    arr = np.asarray(spec, dtype=float)
    if arr.ndim == 0:
        return TimeSeries.constant(float(arr))
    if arr.shape == t.shape:
        return TimeSeries(t, arr)
    raise ValueError(
        f"input '{name}': expected a number, an array of len(t) = {t.size} values, a "
        f"(times, values[, interpolation]) tuple or a TimeSeries; got shape {arr.shape}")


def _check_time_grid(t: Any) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least 2 time points; got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must contain only finite values")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"t must be strictly increasing; t[{k}] = {t[k]} >= t[{k + 1}] = "
                         f"{t[k + 1]}")
    return t


def _check_tolerance(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and 0 < value < 1):
        raise ValueError(f"{name} = {value!r} is out of range: must be 0 < {name} < 1")
    return value


class _Plan:
    """Everything a run needs, validated: grid, numeric vectors, input coefficients."""

    def __init__(self, model: Model, t: Any, inputs: Mapping[str, Any] | None,
                 x0: Mapping[str, float] | Sequence[float] | None,
                 z0: Mapping[str, float] | None, params: Mapping[str, float] | None):
        self.t = _check_time_grid(t)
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
            series = _as_series(sig.name, spec, self.t)
            for v in (series.values.min(), series.values.max()):
                sig.check(v)
            self.series[sig.name] = series
        inner = [s.times[(s.times > self.t[0]) & (s.times < self.t[-1])]
                 for s in self.series.values()]
        self.knots = np.unique(np.concatenate([self.t, *inner]))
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

    @staticmethod
    def _array_x0(model: Model, x0: Sequence[float]) -> np.ndarray:
        arr = np.asarray(x0, dtype=float).ravel()
        if arr.size != model.nx or not np.all(np.isfinite(arr)):
            raise ValueError(f"x0 must have {model.nx} finite values (states "
                             f"{model.names('state')}); got {arr.size}")
        return arr


def _scaled_dae(model: Model) -> dict:
    """DAE dict for ``casadi.integrator`` in scaled states with linear-in-time inputs.

    The integrator runs on local time ``t`` from 0; the last parameter is the absolute start
    time ``t_0``, so inputs are ``u = offset + slope (t_0 + t)``.  Calls over grids of the
    same shape at different times then share one (cached) integrator.
    """
    sym = model.symbol_class
    xs, zs = sym.sym("xs", model.nx), sym.sym("zs", model.nz)
    ctrl = sym.sym("ctrl", 2 * model.nu)
    t, t0 = sym.sym("t"), sym.sym("t0")
    x_nom, z_nom = model.nominal_vector("state"), model.nominal_vector("algebraic")
    p = sym.sym("p", model.np)
    u = ctrl[:model.nu] + ctrl[model.nu:] * (t0 + t)
    ode, alg = model.dae_function(xs * x_nom, zs * z_nom, u, p)
    return {"x": xs, "z": zs, "p": cs.vertcat(p, t0), "u": ctrl, "t": t, "ode": ode / x_nom,
            "alg": alg}


_ROOTFINDERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def consistent_algebraics(model: Model, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                          guess: np.ndarray) -> np.ndarray:
    """Solve ``alg(x, z, u, p) = 0`` for ``z`` by Newton's method from ``guess``.

    Raises
    ------
    SimulationError
        If no consistent value is found; names the largest residual.
    """
    if model.nz == 0:
        return np.zeros(0)
    solver = _ROOTFINDERS.get(model)
    if solver is None:
        sym = model.symbol_class
        z = sym.sym("z", model.nz)
        q = sym.sym("q", model.nx + model.nu + model.np)
        x_, u_, p_ = q[:model.nx], q[model.nx:model.nx + model.nu], q[model.nx + model.nu:]
        _, alg = model.dae_function(x_, z, u_, p_)
        solver = cs.rootfinder(f"{model.name}_z0", "newton", {"x": z, "p": q, "g": alg},
                               {"error_on_fail": False, "abstol": 1e-12, "max_iter": 100,
                                "show_eval_warnings": False})
        _ROOTFINDERS[model] = solver
    z0 = np.array(solver(guess, np.concatenate([x, u, p]))).ravel()
    _, res = model.dae_function(x, z0, u, p)
    res = np.array(res).ravel()
    scale = np.maximum(1.0, np.abs(z0) / model.nominal_vector("algebraic"))
    if not np.all(np.isfinite(res)) or np.max(np.abs(res) / scale) > 1e-8:
        bad = np.where(np.isfinite(res), np.abs(res), np.inf)
        k = int(np.argmax(bad))
        name = model.names("algebraic")[k]
        raise SimulationError(
            f"model '{model.name}': no consistent initial value of the algebraic variables; "
            f"residual of '{name}' is {res[k]:.3g} after Newton from the guess",
            time=float("nan"), state=dict(zip(model.names("state"), x, strict=True)),
            solver_message="newton rootfinder did not converge", partial=None)
    return z0


def _integrator_options(solver: str, rtol: float, atol: float, max_num_steps: int,
                        options: Mapping[str, Any] | None) -> dict:
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": int(max_num_steps),
            "disable_internal_warnings": True, "show_eval_warnings": False}
    if solver == "idas":
        opts["calc_ic"] = True
    opts.update(options or {})
    return opts


@serialized
def simulate(model: Model, t: Any, inputs: Mapping[str, Any] | None = None,
             x0: Mapping[str, float] | Sequence[float] | None = None,
             z0: Mapping[str, float] | None = None,
             params: Mapping[str, float] | None = None, *, rtol: float = 1e-8,
             atol: float = 1e-8, solver: str | None = None, max_num_steps: int = 100_000,
             options: Mapping[str, Any] | None = None) -> SimResult:
    """Simulate ``model`` and return every named signal on the time grid ``t``.

    Parameters
    ----------
    model : Model
        The model to integrate.
    t : array_like
        Strictly increasing output times [s]; ``t[0]`` is the start time.
    inputs : mapping, optional
        Per input name: a number (constant), an array of ``len(t)`` values (piecewise linear
        on ``t``), a ``(times, values[, interpolation])`` tuple or a :class:`TimeSeries`.
        Inputs not given keep their default value.  Values are checked against the input's
        bounds before the solver runs.
    x0 : mapping or sequence, optional
        Initial states by name (others keep their start value), or a full vector.
    z0 : mapping, optional
        Guesses for the algebraic variables (made consistent by a Newton solve).
    params : mapping, optional
        Parameter values by name (checked against their bounds).
    rtol, atol : float
        Relative and absolute tolerance; ``atol`` applies to states scaled by their nominals.
    solver : {"cvodes", "idas"}, optional
        Default: CVODES for ODE models, IDAS for DAEs.
    max_num_steps : int
        Maximum internal steps between two grid points.
    options : mapping, optional
        Extra ``casadi.integrator`` options.

    Returns
    -------
    SimResult

    Raises
    ------
    ValueError, KeyError
        Bad input (before any solver runs).
    SimulationError
        The integrator failed or produced non-finite values; carries the partial result.

    Notes
    -----
    One integrator call covers each stretch of the run in which all inputs are continuous;
    the solver is restarted (and algebraic variables made consistent) only at the steps of
    held (``"previous"``) inputs.  A single multi-point CVODES call across a step in its
    piecewise-constant controls fails the error test at tight tolerances, so steps are
    never integrated across.
    """
    rtol, atol = _check_tolerance("rtol", rtol), _check_tolerance("atol", atol)
    if isinstance(max_num_steps, bool) or int(max_num_steps) != max_num_steps or (
            max_num_steps < 1):
        raise ValueError(f"max_num_steps = {max_num_steps!r} is out of range: must be an "
                         "integer >= 1")
    solver = solver or ("idas" if model.is_dae else "cvodes")
    if solver not in ("cvodes", "idas"):
        raise ValueError(f"solver = {solver!r} is not allowed: must be 'cvodes' or 'idas'")
    if solver == "cvodes" and model.is_dae:
        raise ValueError(f"model '{model.name}' has algebraic variables: use solver='idas'")
    plan = _Plan(model, t, inputs, x0, z0, params)
    run = _Run(model, plan, solver, _integrator_options(solver, rtol, atol, max_num_steps,
                                                        options))
    end = run.integrate()
    result = _assemble(model, plan, run.X, run.Z, end + 1, run.stats)
    if run.log is not None:
        result.events = run.log.entries
        if run.log.terminal is not None:
            name = run.log.terminal["name"]
            result.status = (f"terminated: a guard went below zero at the reset of event '{name}'"
                             if run.log.terminal.get("guard_after_reset")
                             else f"terminated by event '{name}'")
            result.termination = run.log.terminal
    _raise_if_not_finite(model, plan, result, solver)
    return result


class _Run:
    """One simulation: integrates the plan's grid segment by segment.

    Each stretch without input steps is one multi-point integrator call.  If a call fails,
    the stretch is split in two at a grid point and each half is integrated on its own (the
    solver restarts there); this recursion gets through event cascades and step-size
    collapses that one long call cannot, and only a single grid interval that still fails
    is an error.
    """

    def __init__(self, model: Model, plan: _Plan, solver: str, opts: dict):
        self.model, self.plan, self.solver, self.opts = model, plan, solver, opts
        self.x_nom = model.nominal_vector("state")
        self.z_nom = model.nominal_vector("algebraic")
        nk = plan.knots.size
        self.X, self.Z = np.zeros((model.nx, nk)), np.zeros((model.nz, nk))
        self.X[:, 0] = plan.x0
        self.log = _EventRecord() if model.events else None
        self.stats: dict[str, Any] = {"restarts": len(plan.segments) - 1, "splits": 0}

    def integrate(self) -> int:
        """Integrate all segments; return the last grid index reached."""
        for i0, i1 in self.plan.segments:
            try:
                self.Z[:, i0] = consistent_algebraics(
                    self.model, self.X[:, i0], self.plan.input_values[:, i0], self.plan.p,
                    self.Z[:, i0] if i0 else self.plan.z_guess)
            except SimulationError as exc:
                if i0 == 0:
                    raise
                raise self._restart_failure(i0, exc) from exc
            end = self._range(i0, i1)
            if end < i1:
                return end
        return self.plan.knots.size - 1

    def _restart_failure(self, i0: int, exc: SimulationError) -> SimulationError:
        """``exc`` (no consistent algebraics after the input step at grid point ``i0``) with the
        time and the result up to the grid point before the step."""
        t_step = float(self.plan.knots[i0])
        partial = _assemble(self.model, self.plan, self.X, self.Z, i0, self.stats)
        if self.log is not None:
            partial.events = self.log.entries
        return SimulationError(
            f"{exc} (restart after the input step at t = {t_step:.9g} s; the result before "
            "the step is in .partial)",
            time=t_step, state=exc.state, solver_message=exc.solver_message, partial=partial)

    def _terminal_index(self) -> int | None:
        if self.log is None or self.log.terminal is None:
            return None
        return int(np.searchsorted(self.plan.knots, self.log.terminal["time"], "right")) - 1

    def _log_mark(self) -> int:
        """Number of event-log entries so far (the mark :meth:`_rollback` returns to)."""
        return len(self.log.entries) if self.log is not None else 0

    def _rollback(self, n_logged: int) -> None:
        """Forget what a failed or repeated attempt logged after entry ``n_logged``."""
        if self.log is not None:
            del self.log.entries[n_logged:]
            if self.log.terminal is not None and self.log.terminal not in self.log.entries:
                self.log.terminal = None

    def _guard_violated_at(self, k: int) -> bool:
        """Record a termination if a terminal guard is already <= 0 at grid point ``k``.

        A crossing that falls exactly on the boundary between two integrator calls is seen by
        neither (the second starts with the indicator at zero), so guards are checked at the
        start of every call.
        """
        if self.log is None or not any(e.terminal for e in self.model.events):
            return False
        model, plan = self.model, self.plan
        values = np.array(model.event_function(self.X[:, k], self.Z[:, k],
                                               plan.input_values[:, k], plan.p)).ravel()
        hit = [n for n, e, g in zip(model.names_of_events, model.events, values, strict=True)
               if e.terminal and g <= 0.0]
        if not hit:
            return False
        state = dict(zip(model.names("state"), map(float, self.X[:, k]), strict=True))
        entry = {"time": float(plan.knots[k]), "name": hit[0], "terminal": True,
                 "state_before": state, "state_after": state}
        self.log.entries.append(entry)
        self.log.terminal = entry
        return True

    def _range(self, i0: int, i1: int) -> int:
        """Integrate grid points ``i0..i1``; return the last index reached (``i1`` or less)."""
        if self._guard_violated_at(i0):
            return i0
        n_logged = self._log_mark()
        try:
            self._call(i0, i1)
        except RuntimeError as err:
            term = self._terminal_index()
            if term is not None:
                # the call failed after a terminal event: its states were never stored, so
                # integrate again up to the grid point before the event, then keep the event
                entry = self.log.terminal
                self._rollback(n_logged)
                end = self._range(i0, term) if term > i0 else i0
                self.log.entries.append(entry)
                self.log.terminal = entry
                return min(end, term)
            self._rollback(n_logged)
            if i1 - i0 == 1:
                if self._subdivide(i0):
                    term = self._terminal_index()
                    return i1 if term is None else term
                raise self._failure(i0, str(err)) from None
            self.stats["splits"] += 1
            mid = (i0 + i1) // 2
            end = self._range(i0, mid)
            return end if end < mid else self._range(mid, i1)
        terminal = self._terminal_index()
        return min(terminal, i1) if terminal is not None else i1

    def _subdivide(self, k: int, max_depth: int = 6) -> bool:
        """Integrate grid interval ``k`` on a finer internal grid (2, 4, ... 64 pieces).

        Some solver failures at an event are tied to where the event falls in the output
        interval; restarting on a finer grid gets past them.  Returns True on success.
        """
        t0, t1 = self.plan.knots[k], self.plan.knots[k + 1]
        for depth in range(1, max_depth + 1):
            n_logged = self._log_mark()
            try:
                self._call(k, k + 1, times=np.linspace(t0, t1, 2**depth + 1))
            except RuntimeError:
                if self._terminal_index() is not None:
                    return True
                self._rollback(n_logged)
                continue
            self.X[:, k + 1], self.Z[:, k + 1] = self.x_probe, self.z_probe
            self.stats["subdivided"] = self.stats.get("subdivided", 0) + 1
            return True
        return False

    def _call(self, i0: int, i1: int, t_end: float | None = None,
              times: np.ndarray | None = None) -> None:
        """One integrator call over ``knots[i0..i1]``.

        With ``t_end`` (a probe over ``[knots[i0], t_end]``) or ``times`` (a finer grid inside
        interval ``i0``) only the final state is kept, in ``self.x_probe``.
        """
        model, plan = self.model, self.plan
        if times is None and t_end is not None:
            times = np.array([plan.knots[i0], t_end])
        grid = plan.knots[i0:i1 + 1] if times is None else times
        integ, callback = _integrator(model, self.solver, grid - grid[0], self.opts)
        if callback is not None:
            callback.record = self.log
        # column k drives the interval ending at grid[k]; column 0 belongs to the start time
        # (used by IDAS' consistent initialisation): give it the first interval's control
        controls = (plan.controls[:, i0:i1 + 1] if times is None
                    else np.repeat(plan.controls[:, [i0 + 1]], grid.size, axis=1))
        controls[:, 0] = controls[:, 1]
        x_start = self.X[:, i0] / self.x_nom
        if self.log is not None:
            x_start = np.append(x_start, 0.0)  # the "halted" flag of terminal events
        sol = integ(x0=x_start, z0=self.Z[:, i0] / self.z_nom,
                    p=np.append(plan.p, grid[0]), u=controls)
        n = grid.size
        xf = np.array(sol["xf"]).reshape(-1, n)[:model.nx] * self.x_nom[:, None]
        zf = _unscale(sol["zf"], self.z_nom, n)
        if times is not None:
            self.x_probe, self.z_probe = xf[:, -1], zf[:, -1]
            return
        self.X[:, i0 + 1:i1 + 1], self.Z[:, i0 + 1:i1 + 1] = xf[:, 1:], zf[:, 1:]
        for key, value in integ.stats().items():
            if key in ("nsteps", "nfevals", "netfails", "nncfails", "nlinsetups", "njevals"):
                self.stats[key] = self.stats.get(key, 0) + value

    def _failure(self, k: int, message: str) -> SimulationError:
        """The error for grid interval ``k``: bisect for the furthest reachable time."""
        model, plan = self.model, self.plan
        lo, hi = 0.0, plan.knots[k + 1] - plan.knots[k]
        state = self.X[:, k].copy()
        while hi - lo > 1e-6 * (plan.knots[k + 1] - plan.knots[k]):
            mid = 0.5 * (lo + hi)
            n_logged = self._log_mark()
            try:
                self._call(k, k + 1, plan.knots[k] + mid)
                state, lo = self.x_probe, mid
            except RuntimeError:
                hi = mid
            self._rollback(n_logged)
        reached = plan.knots[k] + lo
        partial = _assemble(model, plan, self.X, self.Z, k + 1, self.stats)
        if self.log is not None:
            partial.events = self.log.entries
        named = dict(zip(model.names("state"), map(float, state), strict=True))
        state_txt = ", ".join(f"{n} = {v:.6g}" for n, v in named.items())
        return SimulationError(
            f"simulation of '{model.name}' ({self.solver}) failed: {solver_reason(message)}. "
            f"The solution was reached up to t = {reached:.9g} s (grid interval "
            f"[{plan.knots[k]:g}, {plan.knots[k + 1]:g}] s). State there: {state_txt}. The "
            "partial result up to the last grid point reached is in .partial",
            time=float(reached), state=named, solver_message=message, partial=partial)


class _EventRecord:
    """Events applied during one simulation, in order; the first terminal one ends the run."""

    def __init__(self) -> None:
        self.entries: list[dict] = []
        self.terminal: dict | None = None


class _EventLog(cs.Callback):
    """Called by the integrator's transition: writes each event into the current record."""

    def __init__(self, model: Model):
        cs.Callback.__init__(self)
        self.model = model
        self.names = [e.name for e in model.events]
        self.terminal_flags = [e.terminal for e in model.events]
        self.x_nom = model.nominal_vector("state")
        self.record = _EventRecord()
        self.construct(f"{model.name}_event_log", {})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(1, 1) if i < 2 else cs.Sparsity.dense(self.model.nx + 1, 1)

    def get_sparsity_out(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(self.model.nx + 1, 1)

    def eval(self, arg: list) -> list:
        index, time = int(arg[0]), float(arg[1])
        before = np.array(arg[2]).ravel()[:-1] * self.x_nom
        after = np.array(arg[3]).ravel()[:-1] * self.x_nom
        names = self.model.names("state")
        halted = float(np.array(arg[3]).ravel()[-1]) > 0.5
        entry = {"time": time, "name": self.names[index], "terminal": halted,
                 "state_before": dict(zip(names, map(float, before), strict=True)),
                 "state_after": dict(zip(names, map(float, after), strict=True))}
        if halted and not self.terminal_flags[index]:
            entry["guard_after_reset"] = True
        record = self.record
        if record.terminal is None:
            record.entries.append(entry)
            if entry["terminal"]:
                record.terminal = entry
        return [arg[3]]


def _event_dae(model: Model, dae: dict, log: _EventLog, opts: dict) -> tuple[dict, dict]:
    """Add event indicators, a halted flag and the logged transition to a scaled DAE."""
    sym = model.symbol_class
    halted = sym.sym("halted")
    x_nom, z_nom = model.nominal_vector("state"), model.nominal_vector("algebraic")
    nu = model.nu
    p_model, t0 = dae["p"][:model.np], dae["p"][model.np]
    u = dae["u"][:nu] + dae["u"][nu:] * (t0 + dae["t"])
    indicators = model.event_function(dae["x"] * x_nom, dae["z"] * z_nom, u, p_model)
    dae = dict(dae, x=cs.vertcat(dae["x"], halted),
               ode=cs.vertcat((1 - halted) * dae["ode"], 0))
    dae["zero"] = indicators
    # transition(index, t, x, z, p, u) -> (post_x, post_z), in scaled variables
    index, t = cs.MX.sym("index"), cs.MX.sym("t")
    xa, z = cs.MX.sym("x", model.nx + 1), cs.MX.sym("z", model.nz)
    p_all, ctrl = cs.MX.sym("p", model.np + 1), cs.MX.sym("u", 2 * nu)
    p, t_abs = p_all[:model.np], p_all[model.np] + t
    x_phys, z_phys = xa[:model.nx] * x_nom, z * z_nom
    u_t = ctrl[:nu] + ctrl[nu:] * t_abs
    terminal = [k for k, e in enumerate(model.events) if e.terminal]
    posts = []
    for event, reset in zip(model.events, model.reset_functions, strict=True):
        after = reset(x_phys, z_phys, u_t, p)
        # a reset that puts a terminal guard below zero ends the run too (no crossing would
        # be seen after the jump)
        guards = model.event_function(after, z_phys, u_t, p)
        violated = 0.0
        for k in terminal:
            violated = cs.fmax(violated, guards[k] < 0)
        halted = 1.0 if event.terminal else cs.fmax(xa[model.nx], violated)
        posts.append(cs.vertcat(after / x_nom, halted))
    post = cs.conditional(index, posts, xa)
    transition = cs.Function("transition", [index, t, xa, z, p_all, ctrl],
                             [log(index, t_abs, xa, post), z], cs.event_in(), cs.event_out())
    opts = dict(opts, transition=transition)
    opts.setdefault("event_tol", 1e-12)
    opts.setdefault("max_event_iter", 100)
    return dae, opts


_INTEGRATORS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CACHE_SIZE = 64


def _integrator(model: Model, solver: str, grid: np.ndarray,
                opts: dict) -> tuple[cs.Function, _EventLog | None]:
    """The integrator of ``model`` over ``grid`` and its event callback (cached per model).

    Building an integrator and its derivative functions costs far more than a short run, so
    the 64 most recently used are kept per model and reused; the event callback writes into whatever
    record the caller attaches before each call.
    """
    cache = _INTEGRATORS.setdefault(model, {})
    key = (solver, np.round(grid, 12).tobytes(), repr(sorted(opts.items())))
    entry = cache.pop(key, None)  # re-inserted below: the dict order is least recently used
    if entry is None:
        if len(cache) >= _CACHE_SIZE:
            cache.pop(next(iter(cache)))
        callback = _EventLog(model) if model.events else None
        dae, int_opts = _scaled_dae(model), opts
        if callback is not None:
            dae, int_opts = _event_dae(model, dae, callback, opts)
        with _without_event_notice(callback is not None):
            integ = cs.integrator(f"{model.name}_sim", solver, dae, grid[0], grid, int_opts)
        entry = (integ, callback)
    cache[key] = entry
    return entry


@contextlib.contextmanager
def _without_event_notice(active: bool):
    """Hide CasADi's one-line "Event support is experimental" notice (C++ stderr).

    CasADi prints it each time an integrator with events is built; it is the only output of
    the construction, errors raise exceptions.  Other stderr text is passed through.
    """
    if not active:
        yield
        return
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            text = capture.read().decode(errors="replace")
    rest = "".join(line for line in text.splitlines(keepends=True)
                   if "Event support is experimental" not in line)
    if rest:
        sys.stderr.write(rest)


def _unscale(values: Any, nominal: np.ndarray, n: int) -> np.ndarray:
    """Integrator output (scaled, ``len(nominal) x n``) back to physical units."""
    return np.array(values).reshape(nominal.size, n) * nominal[:, None]


def _assemble(model: Model, plan: _Plan, X: np.ndarray, Z: np.ndarray, n: int,
              stats: dict) -> SimResult:
    """Evaluate outputs on the first ``n`` grid points and collect all named signals."""
    U = plan.input_values[:, :n]
    P = np.repeat(plan.p[:, None], n, axis=1)
    Y = np.array(model.output_function.map(n)(X[:, :n], Z[:, :n], U, P)).reshape(model.ny, n)
    signals, units, kinds = {}, {}, {}
    blocks = (("state", X), ("algebraic", Z), ("input", U), ("parameter", P), ("output", Y))
    for kind, block in blocks:
        for k, name in enumerate(model.names(kind)):
            signals[name] = block[k, :n]
            units[name] = model.signals[name].unit
            kinds[name] = kind
    idx = plan.output_index[plan.output_index < n]
    return SimResult(plan.knots[idx], {k: v[idx] for k, v in signals.items()}, units, kinds,
                     model.name, stats)


def _raise_if_not_finite(model: Model, plan: _Plan, result: SimResult, solver: str) -> None:
    bad = [n for n in result.names if not np.all(np.isfinite(result[n]))]
    if not bad:
        return
    first = min(int(np.argmax(~np.isfinite(result[n]))) for n in bad)
    t_bad = float(result.t[first])
    partial = result.until(result.t[first - 1]) if first > 0 else None
    raise SimulationError(
        f"simulation of '{model.name}' ({solver}) produced non-finite values of {bad} at "
        f"t = {t_bad:g} s; the partial result up to the previous output time is attached",
        time=float(result.t[max(first - 1, 0)]),
        state={n: float(result[n][max(first - 1, 0)]) for n in model.names("state")},
        solver_message="non-finite values", partial=partial)


