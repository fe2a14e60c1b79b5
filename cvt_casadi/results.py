"""Simulation results: named time series with units, plots and CSV export."""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


class SimResult:
    """Named trajectories of one simulation run.

    Parameters
    ----------
    t : array_like
        Time points [s].
    signals : mapping of str to array_like
        One array per signal (states, algebraic variables, inputs, parameters and outputs).
    units : mapping of str to str
        Unit of each signal.
    kinds : mapping of str to str
        Kind of each signal (``"state"``, ``"input"``, ...).
    model_name : str
        Name of the simulated model.
    stats : dict, optional
        Solver statistics.
    events : list of dict, optional
        Event log (time, name, details), empty when the model has no events.

    Examples
    --------
    >>> res["ratio"]           # doctest: +SKIP
    >>> res.plot(["ratio", "slip"])   # doctest: +SKIP
    """

    def __init__(self, t: Any, signals: Mapping[str, Any], units: Mapping[str, str],
                 kinds: Mapping[str, str], model_name: str = "",
                 stats: dict | None = None, events: list | None = None):
        self.t = np.asarray(t, dtype=float)
        self._signals = {n: np.asarray(v, dtype=float) for n, v in signals.items()}
        for n, v in self._signals.items():
            if v.shape != self.t.shape:
                raise ValueError(f"signal '{n}' has shape {v.shape}, time has {self.t.shape}")
        self.units = dict(units)
        self.kinds = dict(kinds)
        self.model_name = model_name
        self.stats = dict(stats or {})
        self.events = list(events or [])
        self.status = "completed"
        self.termination: dict | None = None

    # -- access ---------------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        """All signal names."""
        return list(self._signals)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in ("t", "time"):
            return self.t
        try:
            return self._signals[name]
        except KeyError:
            raise KeyError(f"result of '{self.model_name}' has no signal '{name}'; "
                           f"valid names: {sorted(self._signals)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self._signals

    def __len__(self) -> int:
        return len(self.t)

    def final(self, name: str) -> float:
        """Last value of ``name``."""
        return float(self[name][-1])

    def at(self, name: str, time: float | Sequence[float]) -> Any:
        """Linear interpolation of ``name`` at ``time`` [s]."""
        return np.interp(time, self.t, self[name])

    def to_dict(self) -> dict[str, np.ndarray]:
        """``{"time": t, name: values, ...}``."""
        return {"time": self.t, **self._signals}

    def until(self, t_end: float) -> SimResult:
        """The part of the result with ``t <= t_end``."""
        keep = self.t <= t_end
        part = SimResult(self.t[keep], {n: v[keep] for n, v in self._signals.items()},
                         self.units, self.kinds, self.model_name, self.stats,
                         [e for e in self.events if e.get("time", -math.inf) <= t_end])
        if self.termination is not None and (t_end >= self.t[-1]
                                             or self.termination["time"] <= t_end):
            part.status, part.termination = self.status, self.termination
        return part

    # -- export ---------------------------------------------------------------------------
    def to_csv(self, path: str | Path, names: Iterable[str] | None = None) -> Path:
        """Write ``time`` and the chosen signals (default: all) as CSV with units in the header.

        Returns the path written.
        """
        path = Path(path)
        names = list(names) if names is not None else self.names
        cols = [self[n] for n in names]
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["time [s]", *(f"{n} [{self.units.get(n, '')}]" for n in names)])
            for k in range(len(self.t)):
                writer.writerow([repr(float(self.t[k])), *(repr(float(c[k])) for c in cols)])
        return path

    def plot(self, names: Sequence[str] | None = None, *, axes: Any = None,
             title: str | None = None, sharex: bool = True) -> Any:
        """Plot signals against time, one panel per name (or per group in a tuple).

        Parameters
        ----------
        names : sequence of str or tuple of str
            Signals to draw; an entry that is a tuple draws several signals in one panel.
            Default: all states and outputs.
        axes : sequence of matplotlib Axes, optional
            Axes to draw into (one per entry of ``names``).
        title : str, optional
            Figure title.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if names is None:
            names = [n for n in self.names if self.kinds.get(n) in ("state", "output")]
        panels = [(n,) if isinstance(n, str) else tuple(n) for n in names]
        if axes is None:
            fig, axes = plt.subplots(len(panels), 1, sharex=sharex,
                                     figsize=(8, 1.9 * len(panels) + 0.8), squeeze=False)
            axes = axes[:, 0]
        else:
            fig = axes[0].figure
        for ax, panel in zip(axes, panels, strict=True):
            for n in panel:
                ax.plot(self.t, self[n], label=n)
            units = sorted({self.units.get(n, "") for n in panel})
            ax.set_ylabel(f"[{', '.join(units)}]")
            ax.legend(loc="best", fontsize="small")
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(title or self.model_name)
        fig.tight_layout()
        return fig

    def __repr__(self) -> str:
        return (f"SimResult('{self.model_name}', {len(self.t)} points, "
                f"t = [{self.t[0]:g}, {self.t[-1]:g}] s, {len(self._signals)} signals)")


class SimulationError(RuntimeError):
    """An integrator failed; says when, where and why, and keeps the partial result.

    Parameters
    ----------
    message : str
        What happened.

    Attributes
    ----------
    time : float
        Last time [s] the solution was reached.
    state : dict
        States (and algebraic variables) at :attr:`time`.
    solver_message : str
        The solver's own message.
    partial : SimResult or None
        Everything computed up to :attr:`time`.
    """

    def __init__(self, message: str, *, time: float, state: Mapping[str, float],
                 solver_message: str, partial: SimResult | None):
        super().__init__(message)
        self.time = time
        self.state = dict(state)
        self.solver_message = solver_message
        self.partial = partial

    @property
    def reason(self) -> str:
        """The SUNDIALS flag (or the last line) of :attr:`solver_message`."""
        return solver_reason(self.solver_message)


class SimulationInterrupted(SimulationError):
    """A run was stopped by the user (Ctrl-C / SIGINT); :attr:`partial` keeps what was computed.

    Raised by :func:`cvt_casadi.simulate.simulate` (and the Simulator) when a
    ``KeyboardInterrupt`` arrives between integrator calls; the CLI writes the partial result.

    Parameters
    ----------
    message : str
        What happened.
    time : float
        Time reached [s].
    state : mapping of str to float
        States (and algebraic variables) at ``time`` [SI].
    solver_message : str
        The solver's or the interrupt's message.
    partial : SimResult or None
        The result up to ``time``.
    """


def solver_reason(message: str) -> str:
    """The SUNDIALS flag (e.g. ``CV_TOO_MUCH_WORK``) or else the last line of ``message``.

    Parameters
    ----------
    message : str
        A solver's error message.
    """
    reason = re.findall(r'returned "([A-Z_]+)"', message)
    lines = message.strip().splitlines()
    return reason[-1] if reason else (lines[-1] if lines else "")
