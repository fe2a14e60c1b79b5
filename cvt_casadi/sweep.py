"""Parameter and operating-condition sweeps on any :class:`concurrent.futures.Executor`.

A sweep calls one function at many points (one dict of keyword arguments per point) and
collects one :class:`PointResult` per point, **always in input order and with failures
included**: an exception raised by the function, a result that cannot be sent back from a worker
process, or a worker process that dies (:class:`~concurrent.futures.process.BrokenProcessPool`)
turns into a failed point, never into a lost point or an aborted sweep.

Where the points run is chosen with ``executor``:

- ``None`` (default): local worker processes, one per CPU (:func:`local_executor`), created and
  shut down by :func:`sweep`;
- ``"serial"``: a plain loop in the calling process (debugging, tiny sweeps, profiling);
- any :class:`concurrent.futures.Executor` (thread or process pool, ...): used as given and left
  running; in a thread pool the library's CasADi calls (``simulate``, ``operating_point``,
  ``linearize``) take turns under one lock, so threads are safe but only processes run them in
  parallel;
- a ``dask.distributed.Client`` (the optional ``cluster`` extra, ``pip install
  "cvt-casadi[cluster]"``) when one machine is not enough; it is used through
  ``client.get_executor(pure=False)``, so identical points are each run. dask is never imported
  by this module.

With process-based executors, the function and the points are pickled: the function must be
defined at the top level of an importable module (use :func:`functools.partial` to fix some of
its arguments), and the values it returns must be picklable.

Examples
--------
>>> from cvt_casadi.sweep import grid, sweep
>>> def efficiency(input_torque, load_torque):      # top level of an importable module
...     return {"eta": load_torque / input_torque}
>>> res = sweep(efficiency, grid(input_torque=[50.0, 100.0], load_torque=[40.0, 45.0]),
...             executor="serial")
>>> [r["eta"] for r in res.values]
[0.8, 0.9, 0.4, 0.45]
"""

from __future__ import annotations

import contextlib
import itertools
import math
import multiprocessing
import os
import pickle
import queue
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, TextIO

from .results import SimulationInterrupted

__all__ = [
    "PointResult",
    "SweepError",
    "SweepInterrupted",
    "SweepResult",
    "grid",
    "local_executor",
    "sweep",
]

#: With ``progress=None`` the bar is shown on a terminal for sweeps of more points than this.
PROGRESS_MIN_POINTS = 20

# Failures listed by SweepResult.summary() and SweepError messages before "... and N more".
_MAX_LISTED_FAILURES = 10


# -- results --------------------------------------------------------------------------------
@dataclass(frozen=True)
class PointResult:
    """Outcome of one sweep point.

    Parameters
    ----------
    index : int
        Position of the point in the input sequence.
    point : dict
        The keyword arguments of this point.
    value : object or None
        What the function returned; ``None`` if the point failed.
    error : str or None
        ``"ExceptionType: message"`` if the point failed, else ``None``.
    wall_time : float
        Seconds spent in the function for this point [s] (measured where it ran); ``nan`` when the
        function never reported back (worker process died, result not transferable, point
        cancelled).
    traceback : str or None
        Formatted traceback of the failure (from the worker where the function ran), else
        ``None``.
    """

    index: int
    point: dict[str, Any]
    value: Any | None
    error: str | None
    wall_time: float
    traceback: str | None = None

    @property
    def ok(self) -> bool:
        """True if the function returned normally and its value came back."""
        return self.error is None


class SweepInterrupted(KeyboardInterrupt):
    """The user interrupted a sweep (Ctrl-C / SIGINT); :attr:`result` keeps the finished points.

    A subclass of ``KeyboardInterrupt``, so an uncaught interrupt still stops the program.

    Parameters
    ----------
    message : str
        What happened.

    Attributes
    ----------
    result : SweepResult
        Every point in input order: the finished ones with their values or errors, the others
        failed with ``"Interrupted: ..."`` (``result.interrupted`` is True).
    """

    def __init__(self, message: str, result: SweepResult):
        super().__init__(message)
        self.result = result


class SweepError(RuntimeError):
    """Raised by :meth:`SweepResult.raise_on_failure` when some points failed.

    Parameters
    ----------
    message : str
        What happened.

    Attributes
    ----------
    result : SweepResult
        The whole sweep result (successful points included).
    indices : tuple of int
        Indices of the failed points, in input order.
    """

    def __init__(self, message: str, result: SweepResult):
        super().__init__(message)
        self.result = result
        self.indices = tuple(p.index for p in result.failed)


@dataclass(frozen=True, repr=False)
class SweepResult:
    """Results of a sweep, one :class:`PointResult` per input point, in input order.

    Parameters
    ----------
    points : tuple of PointResult
        One entry per input point, in input order, failed points included.
    wall_time : float
        Elapsed wall-clock time of the whole sweep [s], as seen by the caller.
    description : str
        Label of the sweep (shown by the progress bar and :meth:`summary`).
    interrupted : bool
        True if the sweep was stopped by the user: the points that had not finished are
        failed points with the error ``"Interrupted: ..."``; the finished ones are kept.
    """

    points: tuple[PointResult, ...]
    wall_time: float = 0.0
    description: str = "sweep"
    interrupted: bool = False

    def __len__(self) -> int:
        return len(self.points)

    def __iter__(self):
        return iter(self.points)

    def __getitem__(self, index: int) -> PointResult:
        return self.points[index]

    def __repr__(self) -> str:
        return (f"SweepResult({self.description!r}: {len(self.points)} points, "
                f"{len(self.failed)} failed, wall_time={self.wall_time:.3g} s"
                + (", interrupted)" if self.interrupted else ")"))

    @property
    def ok(self) -> tuple[PointResult, ...]:
        """The successful points, in input order."""
        return tuple(p for p in self.points if p.ok)

    @property
    def failed(self) -> tuple[PointResult, ...]:
        """The failed points, in input order."""
        return tuple(p for p in self.points if not p.ok)

    @property
    def all_ok(self) -> bool:
        """True if no point failed."""
        return all(p.ok for p in self.points)

    @property
    def values(self) -> list[Any]:
        """The returned values in input order, ``None`` for failed points (aligned with inputs)."""
        return [p.value for p in self.points]

    @property
    def busy_time(self) -> float:
        """Sum of the per-point function times [s] (points without a measurement left out).

        ``busy_time / wall_time`` estimates how many workers were kept busy on average.
        """
        return math.fsum(p.wall_time for p in self.points if math.isfinite(p.wall_time))

    def raise_on_failure(self) -> SweepResult:
        """Raise :class:`SweepError` naming the failed points, if any; else return ``self``.

        Returns
        -------
        SweepResult
            ``self``, so that ``sweep(...).raise_on_failure().values`` reads naturally.

        Raises
        ------
        SweepError
            If at least one point failed; its message lists the failed indices and errors.
        """
        failed = self.failed
        if failed:
            raise SweepError(
                f"{self.description}: {len(failed)} of {len(self.points)} points failed "
                f"(indices {_list_indices(failed)}):\n{_list_failures(failed)}", self)
        return self

    def to_records(self) -> list[dict[str, Any]]:
        """One flat dict per point, in input order (e.g. for ``pandas.DataFrame`` or CSV).

        Each record holds the point's keyword arguments, then the fields of the value if the
        value is a mapping (else the value under ``"value"``), then ``"error"`` (``None`` for
        successful points). Every record has the same keys: value fields missing from a record
        (failed points) are ``None``. A value field whose name clashes with a point field or
        with ``"error"`` is stored as ``"value.<name>"``; a point field called ``"error"`` as
        ``"point.error"``.

        Returns
        -------
        list of dict
        """
        point_keys: dict[str, None] = {}
        for p in self.points:
            point_keys.update(dict.fromkeys(p.point))
        value_rows: list[dict[str, Any]] = []
        value_keys: dict[str, None] = {}
        for p in self.points:
            if p.value is None:
                row: dict[str, Any] = {}
            elif isinstance(p.value, Mapping):
                row = {}
                for k, v in p.value.items():
                    k = str(k)
                    row[f"value.{k}" if k in point_keys or k == "error" else k] = v
            else:
                row = {"value": p.value}
            value_rows.append(row)
            value_keys.update(dict.fromkeys(row))
        records = []
        for p, row in zip(self.points, value_rows, strict=True):
            rec = {("point.error" if k == "error" else k): v for k, v in p.point.items()}
            rec.update({k: row.get(k) for k in value_keys})
            rec["error"] = p.error
            records.append(rec)
        return records

    def summary(self) -> str:
        """Short human-readable account: counts, times and the first failures."""
        n, failed = len(self.points), self.failed
        lines = [f"{self.description}: {n} points, {n - len(failed)} ok, {len(failed)} failed, "
                 f"wall time {_fmt_duration(self.wall_time)}, "
                 f"busy time {_fmt_duration(self.busy_time)}"]
        if failed:
            lines.append(_list_failures(failed))
        return "\n".join(lines)


def _list_indices(failed: Sequence[PointResult]) -> str:
    shown = ", ".join(str(p.index) for p in failed[:_MAX_LISTED_FAILURES])
    more = len(failed) - _MAX_LISTED_FAILURES
    return shown + (f", ... and {more} more" if more > 0 else "")


def _list_failures(failed: Sequence[PointResult]) -> str:
    lines = [f"  [{p.index}] {p.point}: {p.error}" for p in failed[:_MAX_LISTED_FAILURES]]
    more = len(failed) - _MAX_LISTED_FAILURES
    if more > 0:
        lines.append(f"  ... and {more} more")
    return "\n".join(lines)


# -- running one point ----------------------------------------------------------------------
def _describe(exc: BaseException) -> str:
    msg = str(exc)
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _call_point(func: Callable[..., Any], point: dict[str, Any]
                ) -> tuple[Any, str | None, str | None, float]:
    """Run ``func(**point)`` and return ``(value, error, traceback, wall_time)``; never raises.

    Top-level so that executors can pickle it; it runs in the worker, so the exception of one
    point is caught there and does not disturb the others.
    """
    t0 = time.perf_counter()
    try:
        value = func(**point)
    except SimulationInterrupted:
        raise  # the user's Ctrl-C inside a simulation stops the sweep, it is no failed point
    except (Exception, SystemExit) as exc:
        return None, _describe(exc), traceback.format_exc(), time.perf_counter() - t0
    return value, None, None, time.perf_counter() - t0


def _call_point_checked(func: Callable[..., Any], point: dict[str, Any]
                        ) -> tuple[Any, str | None, str | None, float]:
    """:func:`_call_point`, then check in the worker that the value can be pickled.

    For dask: a task whose result cannot be serialized stays on its worker and the client
    waits for it forever, so the check turns that into a failed point. Pickle protocol 5 with
    out-of-band buffers does not copy large arrays; cloudpickle (which dask falls back on) is
    tried when plain pickle fails.
    """
    value, error, tb, wall_time = _call_point(func, point)
    if error is None:
        try:
            pickle.dumps(value, protocol=5, buffer_callback=lambda _buf: None)
        except Exception as exc:
            try:
                import cloudpickle

                cloudpickle.dumps(value)
            except Exception:
                return (None, f"{type(exc).__name__}: result could not be pickled ({exc})",
                        traceback.format_exc(), wall_time)
    return value, error, tb, wall_time


def _result_from_future(index: int, point: dict[str, Any], fut: Future) -> PointResult:
    # Anything raised by the future itself comes from the executor, not from func (whose
    # exceptions _call_point catches): a dead worker, a value or argument that cannot be
    # pickled, a cancelled task, a dask worker lost.
    if fut.cancelled():
        return PointResult(index, point, None, "CancelledError: the point was cancelled",
                           math.nan)
    exc = fut.exception()
    if exc is not None:
        return _executor_failure(index, point, exc)
    value, error, tb, wall_time = fut.result()
    return PointResult(index, point, value, error, wall_time, tb)


def _executor_failure(index: int, point: dict[str, Any], exc: BaseException) -> PointResult:
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return PointResult(index, point, None, _describe(exc), math.nan, tb)


# -- progress -------------------------------------------------------------------------------
def _fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    if seconds < 60.0:
        return f"{seconds:.1f}s"
    s = round(seconds)
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class _Progress:
    """Dependency-free text progress bar.

    On a terminal the line is redrawn in place (at most every ``0.1 s``); on any other stream
    (log file, CI output, captured stderr) one line is written at the start, at most every
    ``30 s``, and at the end.
    """

    _WIDTH = 24

    def __init__(self, total: int, description: str, stream: TextIO | None, enabled: bool):
        self.total = total
        self.description = description
        self.stream = stream
        self.enabled = enabled and stream is not None
        self.tty = _isatty(stream)
        self.min_interval = 0.1 if self.tty else 30.0
        self.t0 = time.perf_counter()
        self._last_draw = -math.inf
        self._last_len = 0
        self.done = 0
        self.failed = 0

    @property
    def refresh_interval(self) -> float | None:
        """How often the caller should call :meth:`draw` while waiting (None: no need)."""
        return (0.5 if self.tty else self.min_interval) if self.enabled else None

    def update(self, done: int, failed: int) -> None:
        self.done, self.failed = done, failed
        self.draw()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * self._WIDTH)
        bar = "#" * filled + "." * (self._WIDTH - filled)
        eta = (elapsed / self.done * (self.total - self.done)) if self.done else math.nan
        return (f"{self.description}: {self.done}/{self.total} [{bar}] {100 * frac:3.0f}% "
                f"| {self.failed} failed | elapsed {_fmt_duration(elapsed)} "
                f"| ETA {_fmt_duration(eta)}")

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last_draw < self.min_interval:
            return
        self._last_draw = now
        text = self.line()
        assert self.stream is not None
        if self.tty:
            pad = " " * max(0, self._last_len - len(text))
            self.stream.write("\r" + text + pad)
            self._last_len = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        self.draw(force=True)
        if self.tty:
            self.stream.write("\n")  # type: ignore[union-attr]
            self.stream.flush()  # type: ignore[union-attr]


def _want_progress(progress: bool | None, n: int, stream: Any) -> bool:
    if progress is None:
        return n > PROGRESS_MIN_POINTS and _isatty(stream)
    return bool(progress)


# -- inputs ---------------------------------------------------------------------------------
def _validate_points(points: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Iterable):
        hint = " (a single point? wrap it in a list)" if isinstance(points, Mapping) else ""
        raise TypeError(f"sweep: points must be a sequence of dicts of keyword arguments, "
                        f"got {type(points).__name__}{hint}")
    checked = []
    for i, p in enumerate(points):
        if not isinstance(p, Mapping):
            raise TypeError(f"sweep: points[{i}] must be a dict of keyword arguments, "
                            f"got {type(p).__name__}: {p!r:.80}")
        bad = [k for k in p if not isinstance(k, str)]
        if bad:
            raise TypeError(f"sweep: points[{i}] has non-string keys {bad!r:.80}; keys are the "
                            f"keyword argument names of the function")
        checked.append(dict(p))
    return checked


def _resolve_executor(executor: Any) -> tuple[Executor | None, bool]:
    """Return ``(executor, check_results)``; ``(None, False)`` for serial."""
    if isinstance(executor, str):
        if executor == "serial":
            return None, False
        raise ValueError(f"sweep: executor must be None, 'serial', a concurrent.futures."
                         f"Executor or a dask.distributed.Client; got the string {executor!r}")
    if isinstance(executor, Executor):
        return executor, False
    if callable(getattr(executor, "get_executor", None)):  # dask.distributed.Client
        ex = executor.get_executor(pure=False)
        if not isinstance(ex, Executor):
            raise TypeError(f"sweep: {type(executor).__name__}.get_executor() returned "
                            f"{type(ex).__name__}, not a concurrent.futures.Executor")
        return ex, True
    raise TypeError(f"sweep: executor must be None, 'serial', a concurrent.futures.Executor or "
                    f"a dask.distributed.Client; got {type(executor).__name__}")


def _check_picklable(func: Callable[..., Any]) -> None:
    try:
        pickle.dumps(func)
    except Exception as exc:
        raise TypeError(
            f"sweep: func {func!r:.80} cannot be pickled for worker processes ({_describe(exc)}); "
            f"define it at the top level of an importable module (functools.partial to fix "
            f"arguments), or use executor='serial' or a ThreadPoolExecutor (CasADi work in "
            f"threads is serialised)") from exc


# -- public API -----------------------------------------------------------------------------
def local_executor(max_workers: int | None = None, *,
                   mp_context: str | multiprocessing.context.BaseContext | None = None,
                   ) -> ProcessPoolExecutor:
    """Process pool on this machine, one worker per CPU by default.

    Parameters
    ----------
    max_workers : int, optional
        Number of worker processes; default ``os.cpu_count()``.
    mp_context : str or multiprocessing context, optional
        Start method (``"fork"``, ``"spawn"``, ``"forkserver"``) or context; default the
        platform's default. ``"spawn"`` is the safest when the calling process runs threads
        (e.g. a dask client), but needs ``if __name__ == "__main__":`` in scripts.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
        The caller owns it: shut it down (or use it in a ``with`` block) when done.
    """
    if max_workers is None:
        max_workers = os.cpu_count() or 1
    if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
        raise ValueError(f"local_executor: max_workers must be a positive int, "
                         f"got {max_workers!r}")
    if isinstance(mp_context, str):
        mp_context = multiprocessing.get_context(mp_context)
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=mp_context)


def grid(**axes: Any) -> list[dict[str, Any]]:
    """Cartesian product of named 1-D sequences, as a list of points for :func:`sweep`.

    Parameters
    ----------
    **axes : sequence or 1-D array
        One non-empty 1-D sequence of values per keyword argument. Numpy arrays (and other
        array-likes with ``ndim`` and ``tolist``) are converted to Python scalars.

    Returns
    -------
    list of dict
        ``prod(len(axis))`` points in C order: the last axis varies fastest.

    Raises
    ------
    TypeError
        If an axis is a scalar, a string, or not a sequence (sets and generators have no
        reliable order or length).
    ValueError
        If no axis is given, or an axis is empty or not 1-D.

    Examples
    --------
    >>> grid(a=[1, 2], b=["x", "y", "z"])[:4]
    [{'a': 1, 'b': 'x'}, {'a': 1, 'b': 'y'}, {'a': 1, 'b': 'z'}, {'a': 2, 'b': 'x'}]
    """
    if not axes:
        raise ValueError("grid: give at least one axis, e.g. grid(load_torque=[0.0, 50.0])")
    names, columns = [], []
    for name, values in axes.items():
        if isinstance(values, (str, bytes)):
            raise TypeError(f"grid: axis '{name}' must be a 1-D sequence of values, got a "
                            f"string; use [{values!r}] for a single value")
        ndim = getattr(values, "ndim", None)
        if ndim is not None and callable(getattr(values, "tolist", None)):
            if ndim != 1:
                raise ValueError(f"grid: axis '{name}' must be 1-D, got {ndim}-D with shape "
                                 f"{getattr(values, 'shape', '?')}")
            column = list(values.tolist())
        elif isinstance(values, Sequence):
            column = list(values)
        else:
            raise TypeError(f"grid: axis '{name}' must be a 1-D sequence of values (list, tuple, "
                            f"range, 1-D array), got {type(values).__name__}"
                            + ("; wrap a single value in a list"
                               if not isinstance(values, Iterable) else ""))
        if not column:
            raise ValueError(f"grid: axis '{name}' is empty")
        names.append(name)
        columns.append(column)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*columns)]


def sweep(func: Callable[..., Any], points: Iterable[Mapping[str, Any]], *,
          executor: Any = None, progress: bool | None = None,
          description: str = "sweep") -> SweepResult:
    """Call ``func(**point)`` for every point, in parallel, and collect every outcome.

    Parameters
    ----------
    func : callable
        Called as ``func(**point)``. For process-based executors it must be picklable (a
        function defined at the top level of an importable module, or a
        :func:`functools.partial` of one), and so must its return values.
    points : sequence of dict
        Keyword arguments, one dict per point (e.g. from :func:`grid`). Any iterable of dicts
        is accepted; it is consumed once.
    executor : None, "serial", concurrent.futures.Executor or dask.distributed.Client
        Where the points run. ``None``: a :func:`local_executor` with
        ``min(os.cpu_count(), len(points))`` processes, created and shut down here.
        ``"serial"``: a loop in this process. An ``Executor`` is used as given and not shut
        down. A dask ``Client`` is used through ``client.get_executor(pure=False)``.
    progress : bool, optional
        Text progress bar on stderr (done/total, failures, elapsed time, ETA). ``None``
        (default): shown if stderr is a terminal and there are more than
        :data:`PROGRESS_MIN_POINTS` points.
    description : str
        Label of the sweep in the progress bar, :meth:`SweepResult.summary` and errors.

    Returns
    -------
    SweepResult
        One :class:`PointResult` per point, in input order, failures included. A point fails
        when ``func`` raises (the exception is caught in the worker), when its value or
        arguments cannot be pickled, when its worker process dies
        (``BrokenProcessPool``: every point still pending in that pool fails with it, since the
        pool cannot tell which one crashed), or when it is cancelled.

    Raises
    ------
    TypeError
        If ``func`` is not callable (or not picklable with a process pool), ``points`` is not
        a sequence of dicts with string keys (the message names the bad index), or
        ``executor`` is of an unsupported type.
    ValueError
        If ``executor`` is a string other than ``"serial"``.

    SweepInterrupted
        If the user interrupts the sweep (Ctrl-C / SIGINT, or a ``SimulationInterrupted``
        from a point run in this process): pending points are cancelled, the workers of a pool
        created here are terminated, and the exception's ``result`` holds every point that
        had finished (the others are failed points marked ``"Interrupted: ..."``).
    """
    if not callable(func):
        raise TypeError(f"sweep: func must be callable, got {type(func).__name__}")
    pts = _validate_points(points)
    owned = check_results = False
    if executor is None:
        ex, owned = None, bool(pts)
        _check_picklable(func)
    else:
        ex, check_results = _resolve_executor(executor)
        if isinstance(ex, ProcessPoolExecutor):
            _check_picklable(func)
    stream = sys.stderr
    bar = _Progress(len(pts), description, stream, _want_progress(progress, len(pts), stream))
    results: list[PointResult | None] = [None] * len(pts)
    t0 = time.perf_counter()
    try:
        if owned:
            ex = local_executor(min(os.cpu_count() or 1, len(pts)))
        bar.draw(force=True)
        if ex is None:
            _run_serial(func, pts, bar, results)
        else:
            call = _call_point_checked if check_results else _call_point
            _run_on_executor(call, func, pts, ex, bar, results)
    except (KeyboardInterrupt, SimulationInterrupted) as exc:
        if owned and ex is not None:  # interrupted: do not wait for the running points
            _stop_pool(ex)
        bar.close()
        done = sum(r is not None for r in results)
        kept = tuple(r if r is not None else PointResult(
            i, pts[i], None, "Interrupted: the sweep was stopped before this point finished",
            math.nan) for i, r in enumerate(results))
        partial = SweepResult(kept, time.perf_counter() - t0, description, interrupted=True)
        raise SweepInterrupted(f"{description}: interrupted after {done} of {len(pts)} "
                               "points (finished points kept in .result)", partial) from exc
    except BaseException:
        if owned and ex is not None:
            _stop_pool(ex)
        bar.close()
        raise
    if owned and ex is not None:
        ex.shutdown(wait=True)
    bar.close()
    assert all(r is not None for r in results)
    return SweepResult(tuple(results), time.perf_counter() - t0,  # type: ignore[arg-type]
                       description)


def _stop_pool(ex: Executor) -> None:
    """Shut down an executor this module created without waiting for its running points.

    Pending points are cancelled; the worker processes of a process pool are terminated so
    that an interrupted sweep returns (and the interpreter exits) promptly instead of waiting
    for the points in flight.
    """
    ex.shutdown(wait=False, cancel_futures=True)
    # ProcessPoolExecutor has no public way to stop running workers before Python 3.14
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def _run_serial(func: Callable[..., Any], pts: list[dict[str, Any]], bar: _Progress,
                results: list[PointResult | None]) -> None:
    n_failed = 0
    for i, p in enumerate(pts):
        value, error, tb, wall_time = _call_point(func, p)
        results[i] = PointResult(i, p, value, error, wall_time, tb)
        n_failed += error is not None
        bar.update(i + 1, n_failed)


def _run_on_executor(call: Callable[..., Any], func: Callable[..., Any],
                     pts: list[dict[str, Any]], ex: Executor, bar: _Progress,
                     results: list[PointResult | None]) -> None:
    n_done = n_failed = 0
    # Futures report completion through a queue (done callbacks), which costs O(1) per point;
    # concurrent.futures.wait() on the pending set would cost O(pending) per completion.
    done_queue: queue.SimpleQueue[int] = queue.SimpleQueue()
    futures: dict[int, Future] = {}
    try:
        for i, p in enumerate(pts):
            try:
                fut = ex.submit(call, func, p)
            except Exception as exc:  # broken pool, executor shut down, ...
                results[i] = _executor_failure(i, p, exc)
                n_done += 1
                n_failed += 1
                continue
            futures[i] = fut
            fut.add_done_callback(lambda _f, i=i: done_queue.put(i))
        bar.update(n_done, n_failed)
        timeout = bar.refresh_interval
        while n_done < len(pts):
            try:
                i = done_queue.get(timeout=timeout)
            except queue.Empty:  # nothing finished: refresh elapsed time and ETA
                bar.draw()
                continue
            res = _result_from_future(i, pts[i], futures.pop(i))
            results[i] = res
            n_done += 1
            n_failed += not res.ok
            bar.update(n_done, n_failed)
    except BaseException:
        for fut in futures.values():
            fut.cancel()
        raise
