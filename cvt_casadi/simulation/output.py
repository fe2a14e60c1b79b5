"""Collect the integrated grid into a :class:`~cvt_casadi.results.SimResult`."""

from __future__ import annotations

import numpy as np

from ..model import Model
from ..results import SimResult, SimulationError
from .inputs import Plan

__all__ = ["assemble", "raise_if_not_finite"]


def assemble(model: Model, plan: Plan, X: np.ndarray, Z: np.ndarray, n: int,
             stats: dict, events: list | None = None) -> SimResult:
    """Evaluate outputs on the first ``n`` grid points and collect all named signals.

    Only the points of the output grid ``plan.t`` among them are kept (input breakpoints
    inside the grid are integration knots, not outputs).

    Parameters
    ----------
    model : Model
        The model that was run.
    plan : Plan
        The run's plan (grid and inputs).
    X : numpy.ndarray
        States [SI] on the integration grid, one column per point.
    Z : numpy.ndarray
        Algebraic variables [SI] on the same grid.
    n : int
        Number of grid points reached.
    stats : dict
        Integrator statistics.
    events : list, optional
        The event log.
    """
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
                     model.name, stats, events)


def raise_if_not_finite(model: Model, result: SimResult, solver: str) -> None:
    """Raise :class:`SimulationError` naming the signals that are not finite, with the result
    up to the output time before the first one attached.

    Parameters
    ----------
    model : Model
        The model that was run.
    result : SimResult
        Its result.
    solver : str
        Integrator plugin (for the message).
    """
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
