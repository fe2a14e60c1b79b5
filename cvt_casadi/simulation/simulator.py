"""The :class:`Simulator`: owns a model's integrators, rootfinder, event handling and options.

A run integrates the plan's grid in *chunks*: one multi-point integrator call covers up to
``chunk`` grid intervals (the solver restarts between chunks, which costs a few small steps).
After each call the event indicators are sampled at the call's output points; at the first
crossing the points before it are kept, the crossing is located by a root search on the
integrator's solution (:mod:`.events`), the reset is applied and the integration restarts at
the event.  Between chunks a KeyboardInterrupt stops the run with
:class:`~cvt_casadi.results.SimulationInterrupted` (keeping the result so far) and the optional
``progress`` callable is told how far the run got.
"""

from __future__ import annotations

import math
import signal
import threading
import time as _time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .._threading import serialized
from ..model import Model
from ..results import SimResult, SimulationError, SimulationInterrupted, solver_reason
from .events import TIME_TOLERANCE, EventDetector, EventLog
from .inputs import Plan, check_max_num_steps, check_tolerance
from .integrators import AlgebraicSolver, IntegratorBank, integrator_options
from .output import assemble, raise_if_not_finite

__all__ = ["Simulator"]

#: Grid intervals per integrator call: the first (models with events; without events
#: ``CHUNK_START_NO_EVENTS``) and the largest.  Chunks grow while calls stay short, so a
#: Ctrl-C and the progress callback are handled within about ``CHUNK_WALL_TIME``.
CHUNK_START, CHUNK_START_NO_EVENTS, CHUNK_MAX = 4, 64, 4096
#: Solver steps aimed at per call for models with events (see ``_Run._next_chunk``).
TARGET_STEPS = 60

#: A call that takes longer than this [s of wall time] halves the next chunk (interrupts and
#: progress are handled between calls).
CHUNK_WALL_TIME = 0.25
#: Wall time between two calls of ``progress`` [s].
PROGRESS_INTERVAL = 0.2
#: A failing grid interval is tried again in 2, 4, ... 2**SUBDIVISION_DEPTH pieces.
SUBDIVISION_DEPTH = 6
#: More events than this within one grid interval is an error (an event cascade).
MAX_EVENTS_PER_INTERVAL = 10_000
_STAT_KEYS = ("nsteps", "nfevals", "netfails", "nncfails", "nlinsetups", "njevals")


def _interrupt_in(err: RuntimeError) -> bool:
    """True if a CasADi error is a user interrupt seen inside the C++ code."""
    text = str(err)
    return "KeyboardInterrupt" in text or "Interrupted by user" in text


class Simulator:
    """Simulates one model; owns its integrators, rootfinder, event handling and options.

    Build it once and call :meth:`run` for whole runs or :meth:`reset` / :meth:`step` for a
    sampled-data loop; the integrators are built on first use and reused by every later call
    (grid integrators are kept per relative output grid, at most 64, least recently used
    evicted first).

    Parameters
    ----------
    model : Model
        The model to integrate.
    rtol, atol : float
        Relative and absolute tolerance [-], ``0 < tol < 1``; ``atol`` applies to states scaled by
        their nominal values.
    solver : {"cvodes", "idas"}, optional
        Default: CVODES for ODE models, IDAS for DAEs.
    max_num_steps : int
        Maximum internal steps between two output points.
    options : mapping, optional
        Extra ``casadi.integrator`` options; an unknown name raises ``ValueError``.
    event_sample_step : float
        Largest time between two samples of the event indicators [s] (models with events):
        the indicators are evaluated at every output time and input breakpoint and at every
        multiple of this step, so event detection does not depend on the output grid.  A
        crossing and recrossing between two samples can be missed (see
        :mod:`cvt_casadi.simulation.events`).
    compiled : bool
        Generate C code for the scaled right-hand side and its Jacobian and compile it with
        the system C compiler (``cc``, or ``$CC``) when the first integrator is built.  Costs
        the compilation (about 2 s for the 31-state closed loop) once per Simulator; each run
        is then about twice as fast (see ``benchmarks/bench_cycle.py``).

    Examples
    --------
    >>> sim = Simulator(model, rtol=1e-6, atol=1e-6)                 # doctest: +SKIP
    >>> res = sim.run(np.linspace(0, 10, 101), inputs={"u": 1.0})    # doctest: +SKIP
    >>> sim.reset(x0={"x": 0.0})                                     # doctest: +SKIP
    >>> for k in range(100):                                         # doctest: +SKIP
    ...     y = sim.step(0.1, {"u": controller(sim.state)})
    """

    def __init__(self, model: Model, *, rtol: float = 1e-8, atol: float = 1e-8,
                 solver: str | None = None, max_num_steps: int = 100_000,
                 options: Mapping[str, Any] | None = None, compiled: bool = False,
                 event_sample_step: float = 1.0):
        if not isinstance(model, Model):
            raise TypeError(f"model must be a cvt_casadi Model; got {type(model).__name__}")
        self.model = model
        self.rtol, self.atol = check_tolerance("rtol", rtol), check_tolerance("atol", atol)
        self.max_num_steps = check_max_num_steps(max_num_steps)
        solver = solver or ("idas" if model.is_dae else "cvodes")
        if solver not in ("cvodes", "idas"):
            raise ValueError(f"solver = {solver!r} is not allowed: must be 'cvodes' or 'idas'")
        if solver == "cvodes" and model.is_dae:
            raise ValueError(f"model '{model.name}' has algebraic variables: use solver='idas'")
        event_sample_step = float(event_sample_step)
        if not (math.isfinite(event_sample_step) and event_sample_step > 0):
            raise ValueError(f"event_sample_step = {event_sample_step!r} s is out of range: "
                             "must be finite and > 0")
        #: largest time between two samples of the event indicators [s]
        self.event_sample_step = event_sample_step
        if not isinstance(compiled, bool):
            raise ValueError(f"compiled = {compiled!r} is not allowed: must be True or False")
        self.solver = solver
        self.options = dict(options or {})
        self.compiled = compiled
        opts = integrator_options(solver, self.rtol, self.atol, self.max_num_steps,
                                  self.options)
        self._bank = IntegratorBank(model, solver, opts, compiled)
        self._algebraics = AlgebraicSolver(model)
        self._events = EventDetector(model) if model.events else None
        self._x_nom = model.nominal_vector("state")
        self._z_nom = model.nominal_vector("algebraic")
        #: statistics of the last :meth:`run` (or of the steps since :meth:`reset`)
        self.stats: dict[str, Any] = {}
        self.reset()

    # -- whole runs -----------------------------------------------------------------------
    @serialized
    def run(self, t: Any, inputs: Mapping[str, Any] | None = None,
            x0: Mapping[str, float] | Sequence[float] | None = None,
            z0: Mapping[str, float] | None = None,
            params: Mapping[str, float] | None = None, *,
            progress: Callable[[float, float], Any] | None = None) -> SimResult:
        """Simulate on the time grid ``t`` and return every named signal there.

        Parameters
        ----------
        t : array_like
            Strictly increasing output times [s]; ``t[0]`` is the start time.  At most
            :data:`~cvt_casadi.simulation.inputs.MAX_GRID_POINTS` points.
        inputs : mapping, optional
            Per input name: a number (constant), an array of ``len(t)`` values (piecewise
            linear on ``t``), a ``(times, values[, interpolation])`` tuple or a
            :class:`~cvt_casadi.simulate.TimeSeries`.  Inputs not given keep their default.
        x0 : mapping or sequence, optional
            Initial states by name (others keep their start value), or a full vector.
        z0 : mapping, optional
            Guesses for the algebraic variables (made consistent by a Newton solve).
        params : mapping, optional
            Parameter values by name (checked against their bounds).
        progress : callable, optional
            ``progress(t_reached, t_end)`` [s], called between integrator calls at most every
            0.2 s of wall time, and once at the end.  None: silent.

        Returns
        -------
        SimResult
            ``stats`` holds the solver counters summed over all calls, ``integrator_calls``,
            ``failed_integrator_calls``, ``events`` and ``restarts`` (input steps).

        Raises
        ------
        ValueError, KeyError
            Bad input (before any solver runs).
        SimulationError
            The integrator failed or produced non-finite values; carries the partial result.
        SimulationInterrupted
            A KeyboardInterrupt (Ctrl-C) arrived; ``partial`` holds the result so far.
        """
        if progress is not None and not callable(progress):
            raise ValueError(f"progress = {progress!r} must be a callable "
                             "progress(t_reached, t_end) or None")
        plan = Plan(self.model, t, inputs, x0, z0, params,
                    sample_step=self.event_sample_step if self._events is not None else None)
        return _Run(self, plan, progress).execute()

    # -- sampled-data stepping -------------------------------------------------------------
    @serialized
    def reset(self, x0: Mapping[str, float] | Sequence[float] | None = None, t0: float = 0.0,
              params: Mapping[str, float] | None = None,
              z0: Mapping[str, float] | None = None) -> None:
        """Set the state for :meth:`step`: states ``x0`` (defaults: start values), time ``t0``
        [s], parameters and algebraic guesses; clears the step event log and the held inputs.
        """
        model = self.model
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 = {t0!r} s must be finite")
        self._x = (model.vector("state", x0) if x0 is None or isinstance(x0, Mapping)
                   else Plan._array_x0(model, x0))
        self._p = model.vector("parameter", params)
        self._z = model.vector("algebraic", z0)
        self._u = model.vector("input")
        self._t = t0
        #: events applied by :meth:`step` since the last :meth:`reset`
        self.events = EventLog()
        self.stats = _new_stats()

    @property
    def state(self) -> dict[str, float]:
        """Current states of the stepping simulator by name."""
        return dict(zip(self.model.names("state"), map(float, self._x), strict=True))

    @property
    def time(self) -> float:
        """Current time of the stepping simulator [s]."""
        return self._t

    @property
    def terminated(self) -> dict | None:
        """The terminal event-log entry that stopped :meth:`step`, or None."""
        return self.events.terminal

    @serialized
    def step(self, dt: float, u: Mapping[str, float] | None = None, *,
             params: Mapping[str, float] | None = None) -> dict[str, float]:
        """Advance the current state by ``dt`` with the inputs held (zero-order hold).

        Parameters
        ----------
        dt : float
            Step length [s], finite and > 0.
        u : mapping, optional
            Input values by name for this step (checked against their bounds); inputs not
            given keep the value of the previous step (after :meth:`reset`: their defaults).
        params : mapping, optional
            New parameter values (kept for later steps).

        Returns
        -------
        dict
            ``"time"`` and every state, algebraic variable, input, parameter and output at the
            end of the step (or at the terminal event, if one ended it).  Events of the step are
            appended to :attr:`events`; the integrators are reused, nothing is rebuilt.

        Raises
        ------
        SimulationError
            The integrator failed (the state is left at the start of the step), or a terminal
            event ended an earlier step (call :meth:`reset`).
        """
        model = self.model
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r} s is out of range: must be finite and > 0")
        if self.events.terminal is not None:
            entry = self.events.terminal
            raise SimulationError(
                f"simulation of '{model.name}' was ended at t = {entry['time']:.9g} s by "
                f"event '{entry['name']}'; call reset() before stepping again",
                time=entry["time"], state=self.state, solver_message="terminated",
                partial=None)
        u_vec = model.vector("input", u, base=self._u)
        p_vec = model.vector("parameter", params, base=self._p)
        ctrl = np.concatenate([u_vec, np.zeros(model.nu)])
        stepper = _Stepper(self, ctrl, p_vec, self.events, self.stats)
        t_end = self._t + dt
        z = self._algebraics(self._x, u_vec, p_vec, self._z)
        try:
            x_end, z_end, t_reached = stepper.interval(self._t, self._x, z, t_end)
        except _IntervalFailure as fail:
            reached, state = fail.reached(stepper)
            raise SimulationError(
                f"step of '{model.name}' ({self.solver}) from t = {self._t:.9g} s failed: "
                f"{solver_reason(fail.message)}; the solution was reached up to "
                f"t = {reached:.9g} s. The simulator stays at the start of the step",
                time=float(reached),
                state=dict(zip(model.names("state"), map(float, state), strict=True)),
                solver_message=fail.message, partial=None) from None
        self._x, self._z, self._t = x_end, z_end, (t_end if t_reached is None else t_reached)
        self._u, self._p = u_vec, p_vec
        y = np.array(model.output_function(x_end, z_end, u_vec, p_vec)).ravel()
        out = {"time": self._t}
        for kind, vec in (("state", x_end), ("algebraic", z_end), ("input", u_vec),
                          ("parameter", p_vec), ("output", y)):
            out.update(zip(model.names(kind), map(float, vec), strict=True))
        return out

    # -- helpers --------------------------------------------------------------------------
    @serialized
    def consistent_algebraics(self, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                              guess: np.ndarray) -> np.ndarray:
        """Solve ``alg(x, z, u, p) = 0`` for ``z`` by Newton's method from ``guess``."""
        return self._algebraics(np.asarray(x, float), np.asarray(u, float),
                                np.asarray(p, float), np.asarray(guess, float))

    @property
    def compile_seconds(self) -> float:
        """Wall time spent generating and compiling C code (``compiled=True``) [s]."""
        return self._bank.compile_seconds

    @property
    def integrators_built(self) -> int:
        """Number of CasADi integrators built so far (all are kept and reused)."""
        return self._bank.builds

    def __repr__(self) -> str:
        return (f"Simulator('{self.model.name}', {self.solver}, rtol={self.rtol:g}, "
                f"atol={self.atol:g}{', compiled' if self.compiled else ''})")


class _InterruptFlag:
    """SIGINT handler for the time of a run: notes Ctrl-C instead of raising at once.

    CasADi polls for interrupts inside SUNDIALS callbacks and can swallow a
    ``KeyboardInterrupt`` raised there (the solver then goes on); with this handler the run
    sees the flag between integrator calls and stops there.  A second Ctrl-C raises at once.
    Outside the main thread (no signal handlers there) it does nothing.
    """

    def __init__(self) -> None:
        self.raised = False
        self._installed = False
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.raised:
            raise KeyboardInterrupt
        self.raised = True

    def __enter__(self) -> _InterruptFlag:
        if threading.current_thread() is threading.main_thread():
            try:
                self._previous = signal.signal(signal.SIGINT, self._handle)
                self._installed = True
            except (ValueError, TypeError):  # not allowed here (embedded interpreter)
                pass
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._installed:
            # None: the previous handler was not set from Python; Python's own is the default
            previous = signal.default_int_handler if self._previous is None else self._previous
            signal.signal(signal.SIGINT, previous)


def _new_stats() -> dict[str, Any]:
    return {"integrator_calls": 0, "failed_integrator_calls": 0, "events": 0,
            "root_search_calls": 0}


class _Stepper:
    """Integration inside one grid interval (constant controls) with event handling."""

    def __init__(self, sim: Simulator, ctrl: np.ndarray, p: np.ndarray, log: EventLog,
                 stats: dict):
        self.sim, self.model = sim, sim.model
        self.ctrl, self.p, self.log, self.stats = ctrl, p, log, stats
        self.det = sim._events
        nu = self.model.nu
        self._offset, self._slope = ctrl[:nu], ctrl[nu:]

    def inputs_at(self, t: Any) -> np.ndarray:
        """Inputs at time(s) ``t`` (an array of times gives one column per time)."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return self._offset + self._slope * t
        return self._offset[:, None] + self._slope[:, None] * t.ravel()[None, :]

    def indicators_at(self, t: float, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        return self.det.indicators(x[:, None], z[:, None], self.inputs_at(t)[:, None],
                                   self.p)[:, 0]

    def advance(self, t_from: float, x: np.ndarray, z: np.ndarray,
                t_to: float) -> tuple[np.ndarray, np.ndarray]:
        """One call of the interval integrator from ``(t_from, x, z)`` to ``t_to``."""
        sim = self.sim
        sol = self._call_interval(sim._bank.interval(), t_from, x, z, t_to)
        return (np.array(sol["xf"]).ravel() * sim._x_nom,
                np.array(sol["zf"]).ravel() * sim._z_nom)

    def _call_interval(self, integ: Any, t_from: float, x: np.ndarray, z: np.ndarray,
                       t_to: float) -> dict:
        """Call an interval integrator over ``(t_from, t_to]``; count calls and failures."""
        sim = self.sim
        self.stats["integrator_calls"] += 1
        try:
            sol = integ(x0=x / sim._x_nom, z0=z / sim._z_nom,
                        p=np.concatenate([self.p, [t_from, t_to - t_from]]), u=self.ctrl)
        except RuntimeError:
            self.stats["failed_integrator_calls"] += 1
            raise
        _add_stats(self.stats, integ)
        return sol

    def guard_violated(self, t: float, x: np.ndarray, z: np.ndarray) -> bool:
        """Log a termination if a terminal guard is already <= 0 at ``(t, x)``."""
        if self.det is None or not self.det.terminal.any():
            return False
        hit = self.det.violated_guards(self.indicators_at(t, x, z))
        if not hit:
            return False
        self.log.append(self.det.entry(t, self.det.names.index(hit[0]), x, x, terminal=True))
        return True

    def dense(self, t_from: float, x: np.ndarray, z: np.ndarray, t_to: float,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One call of the dense interval integrator: times, states and algebraic variables
        at the equally spaced output points of ``(t_from, t_to]``."""
        sim = self.sim
        self.stats["dip_checks"] = self.stats.get("dip_checks", 0) + 1
        sol = self._call_interval(sim._bank.dense(), t_from, x, z, t_to)
        n = sim._bank.dense_points
        times = t_from + (t_to - t_from) * np.arange(1, n + 1) / n
        return (times, np.array(sol["xf"]).reshape(-1, n) * sim._x_nom[:, None],
                np.array(sol["zf"]).reshape(-1, n) * sim._z_nom[:, None])

    def _bracket(self, t: float, x: np.ndarray, z: np.ndarray, g: np.ndarray, t_end: float,
                 g_end: np.ndarray, variation: np.ndarray | None) -> tuple | None:
        """The first crossing in ``(t, t_end]`` as ``(t_a, x_a, z_a, g_a, t_b, g_b)``, or None.

        A sign change of the end values is a crossing; if both ends are positive but an
        indicator could have dipped below zero in between (:meth:`EventDetector.dip_possible`)
        the interval is sampled densely by one more integrator call.
        """
        if ((g > 0.0) & (g_end <= 0.0)).any():
            return t, x, z, g, t_end, g_end
        if variation is None:
            variation = np.abs(g_end - g)
        if not self.det.dip_possible(g, g_end, variation):
            return None
        times, xs, zs = self.dense(t, x, z, t_end)
        G = self.det.indicators(xs, zs, self.inputs_at(times), self.p)
        G = np.concatenate([g[:, None], G], axis=1)
        j = self.det.first_crossing(G)
        if j is None:
            return None
        if j == 0:
            return t, x, z, g, float(times[0]), G[:, 1]
        return (float(times[j - 1]), xs[:, j - 1], zs[:, j - 1], G[:, j], float(times[j]),
                G[:, j + 1])

    def through(self, t: float, x: np.ndarray, z: np.ndarray, t_end: float,
                end: tuple[np.ndarray, np.ndarray] | None = None,
                g: np.ndarray | None = None, g_end: np.ndarray | None = None,
                variation: np.ndarray | None = None,
                ) -> tuple[np.ndarray, np.ndarray, float | None]:
        """Integrate from ``(t, x, z)`` to ``t_end`` applying every event on the way.

        ``end`` (the solution at ``t_end`` without events) and the indicators ``g`` at ``t``
        and ``g_end`` at ``t_end`` may be given when already known; ``variation`` is the
        indicators' change around this interval (default: from its end values).  Returns the
        state at ``t_end`` and None, or the state at a terminal event and its time.
        """
        det = self.det
        if det is None:
            xb, zb = end if end is not None else self.advance(t, x, z, t_end)
            return xb, zb, None
        if g is None:
            g = self.indicators_at(t, x, z)
        for _ in range(MAX_EVENTS_PER_INTERVAL):
            if end is None:
                xb, zb = self.advance(t, x, z, t_end)
                g_end = self.indicators_at(t_end, xb, zb)
            else:
                (xb, zb), end = end, None
                if g_end is None:
                    g_end = self.indicators_at(t_end, xb, zb)
            bracket = self._bracket(t, x, z, g, t_end, g_end, variation)
            variation = None
            if bracket is None:
                return xb, zb, None
            t_a, x_a, z_a, g_a, t_b, g_b = bracket
            n_before = self.stats["integrator_calls"]
            t_e, x_e, z_e, index, _ = det.locate(t_a, x_a, z_a, g_a, t_b, g_b, self.advance,
                                                 self.indicators_at)
            self.stats["root_search_calls"] += self.stats["integrator_calls"] - n_before
            self.stats["events"] += 1
            u_e = self.inputs_at(t_e)
            after = det.reset(index, x_e, z_e, u_e, self.p)
            if det.terminal[index]:
                self.log.append(det.entry(t_e, index, x_e, after, terminal=True))
                return after, z_e, t_e
            z_after = self.sim._algebraics(after, u_e, self.p, z_e) if self.model.nz else z_e
            g = self.indicators_at(t_e, after, z_after)
            if det.violated_guards(g):
                self.log.append(det.entry(t_e, index, x_e, after, terminal=True,
                                          guard_after_reset=True))
                return after, z_after, t_e
            self.log.append(det.entry(t_e, index, x_e, after, terminal=False))
            t, x, z, g_end = t_e, after, z_after, None
            if t_end - t <= TIME_TOLERANCE * max(1.0, abs(t_end)):
                return x, z, None
        raise SimulationError(
            f"simulation of '{self.model.name}': more than {MAX_EVENTS_PER_INTERVAL} events "
            f"before t = {t_end:.9g} s (an event cascade; last: "
            f"'{self.log.entries[-1]['name']}' at t = {t:.9g} s)",
            time=float(t), state=dict(zip(self.model.names("state"), map(float, x),
                                          strict=True)),
            solver_message="event cascade", partial=None)

    def interval(self, t0: float, x: np.ndarray, z: np.ndarray, t_end: float,
                 known: tuple | None = None, g_start: np.ndarray | None = None,
                 variation: np.ndarray | None = None,
                 ) -> tuple[np.ndarray, np.ndarray, float | None]:
        """:meth:`through` from ``t0`` to ``t_end`` with the guards checked at ``t0``; if the
        integrator fails, again in 2, 4, ... 64 pieces; raises :class:`_IntervalFailure` if
        every attempt fails.

        ``known = (t_end, x, z, g)``: the solution at ``t_end`` without events (saves the
        first integrator call); ``g_start``, ``variation``: see :meth:`through`.
        """
        if self.guard_violated(t0, x, z):
            return x, z, t0
        mark = len(self.log.entries)
        message = ""
        for depth in range(SUBDIVISION_DEPTH + 1):
            pieces = 2**depth
            cuts = t0 + (t_end - t0) * np.arange(1, pieces + 1) / pieces
            cuts[-1] = t_end
            first = depth == 0
            try:
                t, xs, zs = t0, x, z
                for c in cuts:
                    xs, zs, stop = self.through(
                        t, xs, zs, float(c),
                        end=(known[1], known[2]) if first and known is not None else None,
                        g=g_start if first else None,
                        g_end=known[3] if first and known is not None else None,
                        variation=variation if first else None)
                    if stop is not None:
                        return xs, zs, stop
                    t = float(c)
                if depth:
                    self.stats["subdivided"] = self.stats.get("subdivided", 0) + 1
                return xs, zs, None
            except RuntimeError as err:
                if _interrupt_in(err):
                    raise KeyboardInterrupt from None
                message = str(err)
                del self.log.entries[mark:]
                if self.log.terminal is not None and self.log.terminal not in self.log.entries:
                    self.log.terminal = None
        raise _IntervalFailure(t0, x, z, t_end, message)


class _IntervalFailure(Exception):
    """Every attempt to integrate ``[t0, t_end]`` failed (internal; becomes a
    SimulationError with the reached time found by bisection)."""

    def __init__(self, t0: float, x: np.ndarray, z: np.ndarray, t_end: float, message: str):
        super().__init__(message)
        self.t0, self.x, self.z, self.t_end, self.message = t0, x, z, t_end, message

    def reached(self, stepper: _Stepper) -> tuple[float, np.ndarray]:
        """Furthest time (and the state there) the integrator reaches, by bisection."""
        lo, hi = 0.0, self.t_end - self.t0
        state = self.x
        while hi - lo > 1e-6 * (self.t_end - self.t0):
            mid = 0.5 * (lo + hi)
            try:
                state, _ = stepper.advance(self.t0, self.x, self.z, self.t0 + mid)
                lo = mid
            except RuntimeError:
                hi = mid
        return self.t0 + lo, state


def _add_stats(stats: dict, integ: Any) -> None:
    for key, value in integ.stats().items():
        if key in _STAT_KEYS:
            stats[key] = stats.get(key, 0) + value


class _Run:
    """One :meth:`Simulator.run`: the plan's grid, chunk by chunk."""

    def __init__(self, sim: Simulator, plan: Plan, progress: Callable | None):
        self.sim, self.plan, self.progress = sim, plan, progress
        self.model = model = sim.model
        nk = plan.knots.size
        self.X, self.Z = np.zeros((model.nx, nk)), np.zeros((model.nz, nk))
        self.X[:, 0] = plan.x0
        self.reached = 0  # last grid index whose state is stored
        self.log = EventLog()
        self.stats = _new_stats()
        self.stats.update(restarts=len(plan.segments) - 1, splits=0)
        # without events nothing is integrated past a crossing: calls grow long (few
        # restarts), limited by their wall time so interrupts and progress stay prompt
        self.chunk = self.chunk_cap = (CHUNK_START if sim._events is not None
                                       else CHUNK_START_NO_EVENTS)
        self._steps_per_interval = 1.0
        self._last_progress = _time.perf_counter()

    def execute(self) -> SimResult:
        sim, model, plan = self.sim, self.model, self.plan
        try:
            with _InterruptFlag() as self.interrupt:
                end = self.integrate()
                if self.interrupt.raised:  # a Ctrl-C during the last call
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise self._interrupted() from None
        sim.stats = self.stats
        result = assemble(model, plan, self.X, self.Z, end + 1, self.stats, self.log.entries)
        if self.log.terminal is not None:
            name = self.log.terminal["name"]
            result.status = (f"terminated: a guard went below zero at the reset of event '{name}'"
                             if self.log.terminal.get("guard_after_reset")
                             else f"terminated by event '{name}'")
            result.termination = self.log.terminal
        if self.progress is not None:
            self.progress(float(plan.knots[end]), float(plan.knots[-1]))
        raise_if_not_finite(model, result, sim.solver)
        return result

    def _stepper(self, k: int) -> _Stepper:
        """Integration inside grid interval ``k`` (its constant controls)."""
        return _Stepper(self.sim, self.plan.controls[:, k + 1], self.plan.p, self.log,
                        self.stats)

    def _store(self, k0: int, xs: np.ndarray, zs: np.ndarray) -> None:
        n = xs.shape[1]
        self.X[:, k0:k0 + n], self.Z[:, k0:k0 + n] = xs, zs
        self.reached = k0 + n - 1

    def integrate(self) -> int:
        """Integrate all segments; return the last grid index reached."""
        plan = self.plan
        for i0, i1 in plan.segments:
            try:
                self.Z[:, i0] = self.sim._algebraics(
                    self.X[:, i0], plan.input_values[:, i0], plan.p,
                    self.Z[:, i0] if i0 else plan.z_guess)
            except SimulationError as exc:
                if i0 == 0:
                    raise
                raise self._restart_failure(i0, exc) from exc
            self.reached = i0
            end = self._segment(i0, i1)
            if end < i1 or self.log.terminal is not None:
                return end
        return plan.knots.size - 1

    def _segment(self, i0: int, i1: int) -> int:
        """Integrate grid points ``i0..i1`` (inputs continuous); return the last index reached."""
        plan, sim = self.plan, self.sim
        det = sim._events
        k = i0
        while k < i1:
            if self.interrupt.raised:
                raise KeyboardInterrupt
            if self._stepper(k).guard_violated(plan.knots[k], self.X[:, k], self.Z[:, k]):
                return k
            j = min(k + self.chunk, i1)
            start = _time.perf_counter()
            steps0 = self.stats.get("nsteps", 0)
            try:
                xs, zs = self._call(k, j)
            except RuntimeError as err:
                if _interrupt_in(err):
                    raise KeyboardInterrupt from None
                self.stats["failed_integrator_calls"] += 1
                if j - k > 1:
                    self.chunk = max(1, (j - k) // 2)
                    self.stats["splits"] += 1
                    continue
                k, stop = self._interval(k)
                if stop:
                    return k
                continue
            self._limit_chunk(j - k, _time.perf_counter() - start)
            steps = self.stats.get("nsteps", 0) - steps0
            if det is None:
                self._store(k + 1, xs[:, 1:], zs[:, 1:])
                self.chunk = self.chunk_cap
                k = j
                self._report()
                continue
            U = plan.input_values[:, k:j + 1].copy()
            U[:, -1] = plan.inputs_at(j - 1, plan.knots[j])  # left limit at a step
            G = det.indicators(xs, zs, U, plan.p)
            m = det.first_crossing(G)
            flagged, variation = det.possible_dips(G)
            if flagged is not None and (m is None or flagged < m):
                m = flagged
            if m is None:
                self._store(k + 1, xs[:, 1:], zs[:, 1:])
                self.chunk = self._next_chunk(j - k, steps)
                k = j
            else:
                self._store(k + 1, xs[:, 1:m + 1], zs[:, 1:m + 1])
                k += m
                k, stop = self._interval(k, known=(float(plan.knots[k + 1]), xs[:, m + 1],
                                                   zs[:, m + 1], G[:, m + 1]),
                                         g_start=G[:, m], variation=variation[:, m])
                if stop:
                    return k
                self.chunk = min(self.chunk, self.chunk_cap)
            self._report()
        return i1

    def _limit_chunk(self, n: int, wall: float) -> None:
        """Cap the chunk so that one call takes about CHUNK_WALL_TIME at most (interrupts and
        progress are handled between calls)."""
        if wall > CHUNK_WALL_TIME:
            self.chunk_cap = max(1, n // 2)
        elif wall < 0.25 * CHUNK_WALL_TIME and n >= self.chunk_cap:
            self.chunk_cap = min(CHUNK_MAX, 2 * self.chunk_cap)

    def _next_chunk(self, n: int, steps: int) -> int:
        """Grid intervals for the next call of a model with events: about TARGET_STEPS solver
        steps, from the steps per interval of the last call (what is integrated past an
        event is thrown away, while a restart costs a few steps), at most the cap."""
        if self.sim._events is None:
            return self.chunk_cap
        self._steps_per_interval = 0.5 * (self._steps_per_interval + max(steps, 1) / n)
        return int(min(self.chunk_cap, max(1, round(TARGET_STEPS / self._steps_per_interval))))

    def _interval(self, k: int, known: tuple | None = None, g_start: np.ndarray | None = None,
                  variation: np.ndarray | None = None) -> tuple[int, bool]:
        """Integrate grid interval ``k`` alone (events, subdivision); return the index reached
        and whether the run stops there.

        ``known = (t, x, z, g)``: the solution at the interval's end without events;
        ``g_start``: the indicators at its start; ``variation``: their change between the
        neighbouring grid points (see :meth:`EventDetector.possible_dips`).
        """
        plan = self.plan
        stepper = self._stepper(k)
        t0, x0, z0 = float(plan.knots[k]), self.X[:, k], self.Z[:, k]
        try:
            x, z, stop = stepper.interval(t0, x0, z0, float(plan.knots[k + 1]), known=known,
                                          g_start=g_start, variation=variation)
        except _IntervalFailure as fail:
            raise self._failure(k, fail, stepper) from None
        if stop is not None:
            # a terminal event inside the interval (or exactly at its end)
            if stop >= plan.knots[k + 1]:
                self._store(k + 1, x[:, None], z[:, None])
                return k + 1, True
            return k, True
        self._store(k + 1, x[:, None], z[:, None])
        return k + 1, False

    def _call(self, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
        """One grid-integrator call over ``knots[i0..i1]``; states at all of them."""
        sim, plan = self.sim, self.plan
        grid = plan.knots[i0:i1 + 1]
        integ = sim._bank.grid(grid - grid[0])
        controls = plan.controls[:, i0:i1 + 1].copy()
        controls[:, 0] = controls[:, 1]  # column 0: the start (IDAS' consistent init)
        self.stats["integrator_calls"] += 1
        sol = integ(x0=self.X[:, i0] / sim._x_nom, z0=self.Z[:, i0] / sim._z_nom,
                    p=np.append(plan.p, grid[0]), u=controls)
        _add_stats(self.stats, integ)
        n = grid.size
        xs = np.array(sol["xf"]).reshape(-1, n) * sim._x_nom[:, None]
        zs = np.array(sol["zf"]).reshape(-1, n) * sim._z_nom[:, None]
        return xs, zs

    def _report(self) -> None:
        if self.progress is None or self.reached >= self.plan.knots.size - 1:
            return  # the end is reported once, by execute
        now = _time.perf_counter()
        if now - self._last_progress >= PROGRESS_INTERVAL:
            self._last_progress = now
            self.progress(float(self.plan.knots[self.reached]), float(self.plan.knots[-1]))

    def _partial(self, n: int) -> SimResult:
        return assemble(self.model, self.plan, self.X, self.Z, n, self.stats,
                        list(self.log.entries))

    def _interrupted(self) -> SimulationInterrupted:
        k = self.reached
        t_k = float(self.plan.knots[k])
        partial = self._partial(k + 1)
        partial.status = f"interrupted at t = {t_k:.9g} s"
        named = dict(zip(self.model.names("state"), map(float, self.X[:, k]), strict=True))
        return SimulationInterrupted(
            f"simulation of '{self.model.name}' interrupted by the user at t = {t_k:.9g} s "
            f"(of {float(self.plan.knots[-1]):.9g} s); the result so far is in .partial",
            time=t_k, state=named, solver_message="KeyboardInterrupt", partial=partial)

    def _restart_failure(self, i0: int, exc: SimulationError) -> SimulationError:
        """``exc`` (no consistent algebraics after the input step at grid point ``i0``) with the
        time and the result up to the grid point before the step."""
        t_step = float(self.plan.knots[i0])
        return SimulationError(
            f"{exc} (restart after the input step at t = {t_step:.9g} s; the result before "
            "the step is in .partial)",
            time=t_step, state=exc.state, solver_message=exc.solver_message,
            partial=self._partial(i0))

    def _failure(self, k: int, fail: _IntervalFailure, stepper: _Stepper) -> SimulationError:
        """The error for grid interval ``k``: bisect for the furthest reachable time."""
        model, plan = self.model, self.plan
        reached, state = fail.reached(stepper)
        named = dict(zip(model.names("state"), map(float, state), strict=True))
        state_txt = ", ".join(f"{n} = {v:.6g}" for n, v in named.items())
        return SimulationError(
            f"simulation of '{model.name}' ({self.sim.solver}) failed: "
            f"{solver_reason(fail.message)}. The solution was reached up to "
            f"t = {reached:.9g} s (grid interval [{plan.knots[k]:g}, {plan.knots[k + 1]:g}] "
            f"s). State there: {state_txt}. The partial result up to the last grid point "
            "reached is in .partial",
            time=float(reached), state=named, solver_message=fail.message,
            partial=self._partial(k + 1))
