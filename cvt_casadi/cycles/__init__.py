"""Drive cycles: standard vehicle-speed traces and user traces as validated SI signals.

Four standard cycles ship with the package (see ``cycles/data/README.md`` for sources and
licences): ``wltc_class3b``, ``nedc``, ``udds`` and ``hwfet``.  :func:`load` returns one of them,
:func:`from_csv` and :func:`from_arrays` turn a user's own trace into the same
:class:`DriveCycle`.  Inside, time is in s and speed in m/s; km/h appears only in the files, in
:attr:`DriveCycle.speed_kmh` and in plots.

A cycle is a piecewise-linear speed trace between its samples: :meth:`DriveCycle.speed_at`,
:meth:`DriveCycle.as_timeseries` (the input signal for :func:`cvt_casadi.simulate`),
:attr:`DriveCycle.distance` (trapezoidal rule, the exact integral of that trace) and
:meth:`DriveCycle.slice` all use the same interpolation, so they agree to rounding.

Examples
--------
>>> from cvt_casadi import cycles
>>> wltc = cycles.load("WLTC_class3b")
>>> round(wltc.distance / 1000, 2), wltc.duration
(23.27, 1800.0)
>>> speed_input = wltc.as_timeseries()   # vehicle speed [m/s] for simulate(..., inputs=...)
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..simulate import TimeSeries
from ..units import KMH

__all__ = ["MAX_DURATION", "MAX_SAMPLES", "STANDSTILL_SPEED", "DriveCycle", "from_arrays",
           "from_csv", "load", "names"]

#: Speed [m/s] at or below which the vehicle counts as standing still (idle fraction, mean
#: moving speed).  Numerical setting: 0.01 m/s = 0.036 km/h is below the slowest non-zero
#: speed of the packaged cycles (0.16 km/h, UDDS) and tolerates a standstill written with
#: rounding or sensor noise in a user's trace.
STANDSTILL_SPEED = 0.01

#: Longest drive cycle accepted [s]: one day (the longest packaged cycle lasts 1800 s).  A
#: longer trace is almost surely a unit error (ms for s) and would allocate output grids of
#: astronomic size (a time of 1e12 s at a 1 s output step is 7 TiB).
MAX_DURATION = 86_400.0

#: Most samples a drive cycle may have (a day at 100 Hz is 8.6e6).
MAX_SAMPLES = 10_000_000

_PACKAGED = ("wltc_class3b", "nedc", "udds", "hwfet")

#: Speed units accepted by ``from_csv``/``from_arrays``: divisor from the unit to m/s.
# value per m/s; dividing by the exact 3.6 keeps CSV round trips bit-exact
_UNITS = {"km/h": 3.6, "m/s": 1.0}
_UNIT_ALIASES = {"km/h": "km/h", "kmh": "km/h", "kph": "km/h", "m/s": "m/s", "mps": "m/s",
                 "ms": "m/s"}
#: Header names (lower case, spaces removed) of the time column [s].
_TIME_COLUMNS = ("time_s", "time", "t", "t_s", "time[s]")
#: Header names of the speed column and their unit (None: the ``speed_unit`` argument).
_SPEED_COLUMNS = {"speed_kmh": "km/h", "speed[km/h]": "km/h", "speed_mps": "m/s",
                  "speed_ms": "m/s", "speed[m/s]": "m/s", "speed": None}


class _MissingFileError(FileNotFoundError, ValueError):
    """A drive-cycle file that does not exist (both a FileNotFoundError and a ValueError)."""


# -- validation ----------------------------------------------------------------------------

def _speed_unit(unit: Any, what: str) -> str:
    """The canonical speed unit (``"km/h"`` or ``"m/s"``) for ``unit``."""
    key = unit.strip().lower() if isinstance(unit, str) else None
    if key not in _UNIT_ALIASES:
        raise ValueError(f"{what} = {unit!r} is not allowed: must be one of "
                         f"{sorted(set(_UNIT_ALIASES))}")
    return _UNIT_ALIASES[key]


def _as_vector(values: Any, what: str, origin: str) -> np.ndarray:
    """A fresh 1-D float array of ``values`` or a ValueError naming ``what``."""
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{origin}: {what} must be numeric ({err})") from None
    if arr.ndim != 1:
        raise ValueError(f"{origin}: {what} must be a 1-D array; got shape {arr.shape}")
    return arr


def _index_label(k: int) -> str:
    return f"index {k}"


def _check_trace(time: np.ndarray, speed: np.ndarray, unit: str, where: Callable[[int], str],
                 origin: str) -> None:
    """Raise ValueError unless ``time`` [s] and ``speed`` [unit] form a valid trace.

    Valid: equal lengths, 2 to :data:`MAX_SAMPLES` samples, finite, time strictly increasing,
    lasting at most :data:`MAX_DURATION`, speed >= 0.  ``where(k)`` describes sample ``k`` in
    messages (array index, or row and line of a file).
    """
    if time.shape != speed.shape:
        raise ValueError(f"{origin}: time and speed must have the same length; got "
                         f"{time.size} and {speed.size}")
    if time.size < 2:
        raise ValueError(f"{origin}: a drive cycle needs at least 2 samples; got {time.size}")
    if time.size > MAX_SAMPLES:
        raise ValueError(f"{origin}: {time.size} samples is out of range: a drive cycle has at "
                         f"most MAX_SAMPLES = {MAX_SAMPLES} samples")
    for label, values in (("time", time), ("speed", speed)):
        bad = ~np.isfinite(values)
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"{origin}: {label} at {where(k)} is {float(values[k])!r}; all "
                             "values must be finite")
    step_bad = np.diff(time) <= 0
    if step_bad.any():
        k = int(np.argmax(step_bad)) + 1
        raise ValueError(f"{origin}: time must be strictly increasing; time at {where(k)} = "
                         f"{float(time[k])!r} s is not after time at {where(k - 1)} = "
                         f"{float(time[k - 1])!r} s")
    too_late = time - time[0] > MAX_DURATION
    if too_late.any():
        k = int(np.argmax(too_late))
        raise ValueError(f"{origin}: time at {where(k)} = {float(time[k])!r} s is out of range: "
                         f"a drive cycle lasts at most MAX_DURATION = {MAX_DURATION:g} s from "
                         f"its first sample ({float(time[0])!r} s); are the times in s?")
    negative = speed < 0
    if negative.any():
        k = int(np.argmax(negative))
        raise ValueError(f"{origin}: speed at {where(k)} = {float(speed[k])!r} {unit} is "
                         "negative; speed must be >= 0 (a drive cycle is a speed magnitude)")


# -- the cycle -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False, repr=False)
class DriveCycle:
    """A vehicle-speed trace, piecewise linear between its samples.

    Parameters
    ----------
    name : str
        Name of the cycle (non-empty).
    time : array_like
        Sample times [s], finite and strictly increasing; need not start at 0.
    speed : array_like
        Vehicle speed at the sample times [m/s], finite and >= 0.
    source : str
        Where the trace comes from (citation or file name).

    Notes
    -----
    ``time`` and ``speed`` are stored as read-only float copies, so a cycle (also one returned
    by :func:`load`, which is cached) cannot be changed after it was validated.  Cycles compare
    by identity.

    Raises
    ------
    ValueError
        Invalid name or trace; the message names the first offending sample (index).
    """

    name: str
    time: np.ndarray
    speed: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"DriveCycle: name = {self.name!r} must be a non-empty string")
        if not isinstance(self.source, str):
            raise ValueError(f"DriveCycle '{self.name}': source = {self.source!r} must be a "
                             "string")
        origin = f"drive cycle '{self.name}'"
        time = _as_vector(self.time, "time", origin)
        speed = _as_vector(self.speed, "speed", origin)
        _check_trace(time, speed, "m/s", _index_label, origin)
        time.flags.writeable = False
        speed.flags.writeable = False
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "speed", speed)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    def __repr__(self) -> str:
        return (f"DriveCycle(name={self.name!r}, samples={len(self)}, duration="
                f"{self.duration:g} s, distance={self.distance / 1000:.3f} km)")

    # -- summary numbers -------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def distance(self) -> float:
        """Distance driven [m]: trapezoidal integral of the speed (exact for the linear trace)."""
        return float(np.sum(0.5 * (self.speed[1:] + self.speed[:-1]) * np.diff(self.time)))

    @property
    def speed_kmh(self) -> np.ndarray:
        """Speed at the sample times [km/h]."""
        return self.speed / KMH

    @property
    def acceleration(self) -> np.ndarray:
        """Acceleration at the sample times [m/s^2] by finite differences.

        Central (second-order, also on uneven spacing) inside, one-sided at the two ends, which
        there equals the slope of the first and last interval.  :meth:`acceleration_at` is the
        exact derivative of the piecewise-linear trace instead (constant on each interval).
        """
        return np.gradient(self.speed, self.time, edge_order=1)

    @property
    def max_speed(self) -> float:
        """Highest speed [m/s]."""
        return float(np.max(self.speed))

    @property
    def mean_speed(self) -> float:
        """Mean speed over the whole cycle, standstill included [m/s]: distance / duration."""
        return self.distance / self.duration

    @property
    def mean_moving_speed(self) -> float:
        """Mean speed while moving [m/s]: distance / (duration - idle time); 0 if never moving."""
        moving = self.duration - self._idle_time()
        return self.distance / moving if moving > 0 else 0.0

    @property
    def idle_fraction(self) -> float:
        """Fraction of the duration spent standing still (0..1).

        Idle time is the total length of the intervals whose two end samples are both at or
        below :data:`STANDSTILL_SPEED`.
        """
        return self._idle_time() / self.duration

    def _idle_time(self) -> float:
        still = self.speed <= STANDSTILL_SPEED
        return float(np.sum(np.diff(self.time)[still[1:] & still[:-1]]))

    # -- evaluation ------------------------------------------------------------------------
    def as_timeseries(self) -> TimeSeries:
        """The speed [m/s] as a piecewise-linear :class:`~cvt_casadi.TimeSeries` input signal."""
        return TimeSeries(self.time, self.speed)

    def speed_at(self, t: Any) -> Any:
        """Speed [m/s] at time(s) ``t`` [s], linear between samples.

        Before the first and after the last sample the end values hold (as in
        :class:`~cvt_casadi.TimeSeries`).  Returns a float for a scalar ``t``, else an array.
        """
        return _scalar_or_array(np.interp(np.asarray(t, dtype=float), self.time, self.speed))

    def acceleration_at(self, t: Any) -> Any:
        """Acceleration [m/s^2] at time(s) ``t`` [s]: the derivative of :meth:`speed_at`.

        Constant on each interval ``[time[k], time[k+1])`` (right-continuous at the samples; at
        the last sample the last interval's slope), 0 outside the cycle where the speed holds.
        Integrating it over a stretch reproduces the speed change exactly.
        """
        t = np.asarray(t, dtype=float)
        slopes = np.diff(self.speed) / np.diff(self.time)
        k = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, slopes.size - 1)
        inside = (t >= self.time[0]) & (t <= self.time[-1])
        return _scalar_or_array(np.where(np.isnan(t), np.nan, np.where(inside, slopes[k], 0.0)))

    def slice(self, t_start: float, t_end: float) -> DriveCycle:
        """The part between ``t_start`` and ``t_end`` [s], re-based so that it starts at t = 0.

        The ends are interpolated on the trace when they fall between samples, so the
        distances of adjacent slices add up to the distance of the whole.

        Raises
        ------
        ValueError
            Unless ``time[0] <= t_start < t_end <= time[-1]``.
        """
        t0, t1 = float(t_start), float(t_end)
        first, last = float(self.time[0]), float(self.time[-1])
        if not first <= t0 < t1 <= last:
            raise ValueError(f"slice of drive cycle '{self.name}': need {first:g} <= t_start < "
                             f"t_end <= {last:g} s; got t_start = {t0!r} s, t_end = {t1!r} s")
        inner = self.time[(self.time > t0) & (self.time < t1)]
        time = np.concatenate([[t0], inner, [t1]])
        return DriveCycle(f"{self.name}[{t0:g}:{t1:g}]", time - t0, self.speed_at(time),
                          self.source)

    # -- output ----------------------------------------------------------------------------
    def plot(self, ax: Any = None) -> Any:
        """Plot the speed [km/h] against time [s].

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if ax is None:
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(8, 3))
        else:
            fig = ax.figure
        ax.plot(self.time, self.speed_kmh, label=self.name)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("speed [km/h]")
        ax.set_title(f"{self.name}: {self.distance / 1000:.2f} km in {self.duration:g} s, "
                     f"max {self.max_speed / KMH:.1f} km/h")
        ax.set_xlim(self.time[0], self.time[-1])
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        return fig

    def to_csv(self, path: str | Path) -> Path:
        """Write the cycle as ``time_s,speed_mps`` CSV that :func:`from_csv` reads back exactly.

        The first line is a comment with the name and source; values are written with full
        (round-trip) precision.  Returns the path written.
        """
        path = Path(path)
        lines = [f"# {self.name}: vehicle speed trace. Source: {_one_line(self.source)}",
                 "time_s,speed_mps"]
        lines += [f"{float(t)!r},{float(v)!r}" for t, v in zip(self.time, self.speed,
                                                                strict=True)]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path


def _scalar_or_array(values: np.ndarray) -> Any:
    return float(values) if values.ndim == 0 else values


def _one_line(text: str) -> str:
    return " ".join(text.split())


# -- construction --------------------------------------------------------------------------

def names() -> tuple[str, ...]:
    """Names of the packaged drive cycles, as accepted by :func:`load`."""
    return _PACKAGED


def load(name: str) -> DriveCycle:
    """A packaged drive cycle by name (case-insensitive; ``-`` and spaces count as ``_``).

    Parameters
    ----------
    name : str
        One of :func:`names`: ``"wltc_class3b"``, ``"nedc"``, ``"udds"``, ``"hwfet"``.

    Returns
    -------
    DriveCycle
        Time [s] and speed [m/s] at 1 Hz, with the source cited in the data file.  The same
        (immutable) object is returned on every call.

    Raises
    ------
    ValueError
        Unknown name; the message lists the known ones.
    """
    key = "_".join(name.strip().lower().replace("-", " ").split()) if isinstance(
        name, str) else None
    if key not in _PACKAGED:
        hint = ""
        if isinstance(name, str) and (Path(name).suffix or "/" in name or "\\" in name):
            where = Path(name)
            hint = (f" ('{where}' is a file: read it with cycles.from_csv)" if where.is_file()
                    else f" (no file '{where}' exists either)")
        raise ValueError(f"unknown drive cycle {name!r}; known cycles: "
                         f"{', '.join(_PACKAGED)}{hint}")
    return _load_packaged(key)


@functools.cache
def _load_packaged(key: str) -> DriveCycle:
    resource = resources.files(__name__) / "data" / f"{key}.csv"
    try:
        text = resource.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(
            f"the data file of drive cycle '{key}' (cvt_casadi/cycles/data/{key}.csv) is "
            "missing: this installation of cvt_casadi lacks its package data") from None
    return _from_lines(text.splitlines(), f"packaged drive cycle '{key}'", key, "km/h",
                       f"cvt_casadi/cycles/data/{key}.csv")


def from_csv(path: str | Path, name: str | None = None, speed_unit: str = "km/h") -> DriveCycle:
    """Read a user's speed trace from a CSV file.

    Format: comma-separated, one sample per line; blank lines and lines starting with ``#``
    (comments) are skipped.  An optional header row names the columns: the time column
    [s] ``time_s`` (or ``time``, ``t``, ``t_s``, ``time [s]``) and the speed column
    ``speed_kmh`` / ``speed [km/h]`` [km/h] or ``speed_mps`` / ``speed_ms`` / ``speed [m/s]``
    [m/s], or ``speed`` in ``speed_unit``; other columns are ignored.  Without a header the
    file has exactly two columns, time [s] and speed in ``speed_unit``.  This reads the
    packaged cycles and the output of :meth:`DriveCycle.to_csv`.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    name : str, optional
        Name of the cycle; default: the file name without extension.
    speed_unit : {"km/h", "m/s"}
        Unit of a headerless speed column or of a header column named ``speed``; a header
        that names the unit (``speed_kmh``, ``speed_mps``, ...) takes precedence.

    Returns
    -------
    DriveCycle
        Speed converted to m/s; source: the text after ``Source:`` in the comments, else the
        comments, else the path.

    Raises
    ------
    ValueError
        File missing (a ``FileNotFoundError`` that is also a ``ValueError``), unknown header,
        wrong number of columns, a non-numeric or non-finite value, fewer than 2 data rows,
        time not strictly increasing or a negative speed; the message names the line.
    """
    path = Path(path)
    unit = _speed_unit(speed_unit, "speed_unit")
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise _MissingFileError(f"drive-cycle file '{path}' {what}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise ValueError(f"drive-cycle file '{path}' is not UTF-8 text ({err})") from None
    return _from_lines(text.splitlines(), f"drive-cycle file '{path}'",
                       path.stem if name is None else name, unit, str(path))


def from_arrays(time: Sequence[float] | np.ndarray, speed: Sequence[float] | np.ndarray,
                name: str = "custom", unit: str = "m/s", source: str = "") -> DriveCycle:
    """A drive cycle from arrays of sample times [s] and speeds (in ``unit``).

    Parameters
    ----------
    time : array_like
        Sample times [s], finite and strictly increasing.
    speed : array_like
        Speeds in ``unit`` ([m/s] or [km/h]), finite and >= 0, one per time.
    name : str
        Name of the cycle.
    unit : {"m/s", "km/h"}
        Unit of ``speed``.
    source : str
        Where the trace comes from.

    Raises
    ------
    ValueError
        Non-numeric, non-1-D or unequal-length arrays, fewer than 2 samples, non-finite values,
        time not strictly increasing or a negative speed; the message names the index and the
        values.
    """
    unit = _speed_unit(unit, "unit")
    origin = f"drive cycle '{name}'"
    time_arr = _as_vector(time, "time", origin)
    speed_arr = _as_vector(speed, "speed", origin)
    _check_trace(time_arr, speed_arr, unit, _index_label, origin)
    return DriveCycle(name, time_arr, speed_arr / _UNITS[unit], source)


# -- CSV parsing ---------------------------------------------------------------------------

def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _delimiter_hint(line: str) -> str:
    """A hint when a line looks separated by ``;``, tabs or spaces instead of commas."""
    if "," in line:
        return ""
    for sep, label in ((";", "semicolons"), ("\t", "tabs"), (" ", "spaces")):
        if sep in line.strip():
            return (f" (the values look separated by {label}: drive-cycle files are "
                    "comma-separated, e.g. '0,0' then '1,3.5')")
    return ""


def _header_columns(cells: list[str], unit: str, where: str,
                    hint: str = "") -> tuple[int, int, str]:
    """Indices of the time and speed columns of a header row, and the speed unit."""
    keys = [c.lower().replace(" ", "") for c in cells]
    time_col = next((k for k, c in enumerate(keys) if c in _TIME_COLUMNS), None)
    speed_col = next((k for k, c in enumerate(keys) if c in _SPEED_COLUMNS), None)
    if time_col is None or speed_col is None:
        raise ValueError(
            f"{where}: header {cells} lacks a known {'time' if time_col is None else 'speed'} "
            f"column; time columns: {list(_TIME_COLUMNS)}, speed columns: "
            f"{list(_SPEED_COLUMNS)}{hint}")
    return time_col, speed_col, _SPEED_COLUMNS[keys[speed_col]] or unit


def _from_lines(lines: Iterable[str], origin: str, name: str, unit: str,
                default_source: str) -> DriveCycle:
    """Parse CSV lines into a validated DriveCycle (see :func:`from_csv` for the format)."""
    comments: list[str] = []
    columns: tuple[int, int, int] | None = None  # time column, speed column, number of cells
    values: list[tuple[float, float]] = []
    line_numbers: list[int] = []
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            if line:
                comments.append(line[1:].strip())
            continue
        cells = [c.strip() for c in line.split(",")]
        if columns is None:
            if not any(_is_number(c) for c in cells):
                time_col, speed_col, unit = _header_columns(
                    cells, unit, f"{origin}, line {number}", _delimiter_hint(line))
                columns = (time_col, speed_col, len(cells))
                continue
            columns = (0, 1, 2)
        if len(cells) != columns[2]:
            raise ValueError(f"{origin}, line {number}: expected {columns[2]} comma-separated "
                             f"values, got {len(cells)}: {line!r}{_delimiter_hint(line)}")
        values.append((_cell(cells[columns[0]], "time", origin, number),
                       _cell(cells[columns[1]], "speed", origin, number)))
        line_numbers.append(number)
    data = np.array(values, dtype=float).reshape(-1, 2)
    time, speed = data[:, 0], data[:, 1]
    if time.size < 2:
        raise ValueError(f"{origin}: a drive cycle needs at least 2 data rows; found "
                         f"{time.size}")

    def where(k: int) -> str:
        return f"data row {k + 1} (line {line_numbers[k]})"

    _check_trace(time, speed, unit, where, origin)
    text = " ".join(comments)
    source = text.split("Source:", 1)[1].strip() if "Source:" in text else (
        text or default_source)
    return DriveCycle(name, time, speed / _UNITS[unit], source)


def _cell(cell: str, what: str, origin: str, number: int) -> float:
    try:
        return float(cell)
    except ValueError:
        raise ValueError(f"{origin}, line {number}: {what} {cell!r} is not a number"
                         f"{_delimiter_hint(cell)}") from None
