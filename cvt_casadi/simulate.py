"""Simulation of a :class:`~cvt_casadi.model.Model` with SUNDIALS: the one-call front end.

CVODES integrates ODE models, IDAS integrates DAEs (after a Newton solve for algebraic
variables consistent with the initial state).  Inputs are piecewise linear (or held) between
breakpoints; the solver restarts at the steps of held inputs and at events.  States are scaled
by their nominal values, so ``atol`` is relative to each state's nominal size.

:func:`simulate` runs a :class:`~cvt_casadi.simulation.Simulator`, taken from a small cache
(see :data:`SIMULATOR_CACHE_SIZE`) so that repeated calls on one model reuse its integrators.
The work itself lives in the :mod:`cvt_casadi.simulation` package.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ._threading import CASADI_LOCK, serialized
from .model import Model
from .results import SimResult, SimulationError, SimulationInterrupted
from .simulation.inputs import MAX_GRID_POINTS, TimeSeries
from .simulation.simulator import Simulator

__all__ = ["MAX_GRID_POINTS", "SimResult", "SimulationError", "SimulationInterrupted",
           "Simulator", "TimeSeries", "consistent_algebraics", "simulate"]

#: The most recently used Simulators of :func:`simulate`, keyed by model and options; the
#: least recently used is dropped first.  This is the module's only mutable state; it holds
#: the models it serves alive (at most this many Simulators).
SIMULATOR_CACHE_SIZE = 16
_SIMULATORS: OrderedDict[tuple, Simulator] = OrderedDict()


def _options_key(options: Mapping[str, Any] | None) -> str:
    return repr(sorted((options or {}).items()))


def shared_simulator(model: Model, *, rtol: float = 1e-8, atol: float = 1e-8,
                     solver: str | None = None, max_num_steps: int = 100_000,
                     options: Mapping[str, Any] | None = None,
                     compiled: bool = False) -> Simulator:
    """The cached :class:`Simulator` of ``model`` with these settings (built on first use)."""
    key = (id(model), rtol, atol, solver, max_num_steps, _options_key(options), compiled)
    with CASADI_LOCK:
        sim = _SIMULATORS.pop(key, None)
        if sim is None or sim.model is not model:
            sim = Simulator(model, rtol=rtol, atol=atol, solver=solver,
                            max_num_steps=max_num_steps, options=options, compiled=compiled)
            while len(_SIMULATORS) >= SIMULATOR_CACHE_SIZE:
                _SIMULATORS.popitem(last=False)
        _SIMULATORS[key] = sim
        return sim


@serialized
def simulate(model: Model, t: Any, inputs: Mapping[str, Any] | None = None,
             x0: Mapping[str, float] | Sequence[float] | None = None,
             z0: Mapping[str, float] | None = None,
             params: Mapping[str, float] | None = None, *, rtol: float = 1e-8,
             atol: float = 1e-8, solver: str | None = None, max_num_steps: int = 100_000,
             options: Mapping[str, Any] | None = None,
             progress: Callable[[float, float], Any] | None = None) -> SimResult:
    """Simulate ``model`` and return every named signal on the time grid ``t``.

    Parameters
    ----------
    model : Model
        The model to integrate.
    t : array_like
        Strictly increasing output times [s]; ``t[0]`` is the start time.  At most
        :data:`MAX_GRID_POINTS` points (with the input breakpoints inside ``t``).
    inputs : mapping, optional
        Per input name: a number (constant), an array of ``len(t)`` values (piecewise linear
        on ``t``), a ``(times, values[, interpolation])`` tuple or a :class:`TimeSeries`.
        Inputs not given keep their default value.  Values are checked against the input's
        bounds before the solver runs.
    x0 : mapping or sequence, optional
        Initial states by name [SI] (others keep their start value), or a full vector.
    z0 : mapping, optional
        Guesses for the algebraic variables (made consistent by a Newton solve).
    params : mapping, optional
        Parameter values by name (checked against their bounds).
    rtol, atol : float
        Relative and absolute tolerance [-]; ``atol`` applies to states scaled by their nominals.
    solver : {"cvodes", "idas"}, optional
        Default: CVODES for ODE models, IDAS for DAEs.
    max_num_steps : int
        Maximum internal steps between two grid points.
    options : mapping, optional
        Extra ``casadi.integrator`` options (an unknown name raises ``ValueError``).
    progress : callable, optional
        ``progress(t_reached, t_end)``, called between integrator calls at most every 0.2 s
        of wall time and once at the end; None (default) is silent.

    Returns
    -------
    SimResult

    Raises
    ------
    ValueError, KeyError
        Bad input (before any solver runs).
    SimulationError
        The integrator failed or produced non-finite values; carries the partial result.
    SimulationInterrupted
        Ctrl-C (KeyboardInterrupt) during the run; carries the partial result.

    Notes
    -----
    Events (zero crossings of the model's indicators from positive to negative) are located on
    the integrator's solution and their resets applied, see :mod:`cvt_casadi.simulation.events`.
    The solver is restarted (and algebraic variables made consistent) at the steps of held
    (``"previous"``) inputs: steps are never integrated across.
    """
    sim = shared_simulator(model, rtol=rtol, atol=atol, solver=solver,
                           max_num_steps=max_num_steps, options=options)
    return sim.run(t, inputs, x0, z0, params, progress=progress)


def consistent_algebraics(model: Model, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                          guess: np.ndarray) -> np.ndarray:
    """Solve ``alg(x, z, u, p) = 0`` for ``z`` by Newton's method from ``guess``.

    Parameters
    ----------
    model : Model
        A DAE model.
    x : numpy.ndarray
        States [SI], in model order.
    u : numpy.ndarray
        Inputs [SI].
    p : numpy.ndarray
        Parameters [SI].
    guess : numpy.ndarray
        Initial guess of the algebraic variables [SI].

    Raises
    ------
    SimulationError
        If no consistent value is found; names the largest residual.
    """
    return shared_simulator(model).consistent_algebraics(x, u, p, guess)
