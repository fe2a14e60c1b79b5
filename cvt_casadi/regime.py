"""Operating regime of the transient variator (seed 000, chapter 5, Figs. 28-30).

The operating regime is the set of loading conditions ``(T_in, T_load)`` and constant driven
axial forces ``Fz2`` for which the CVT transmits torque for the whole run.  Here "transmits
torque for the whole run" means: the ``"secondary_force"`` run of
:func:`~cvt_casadi.components.variator_transient.transient_variator_model` reaches the end
time without a terminal guard (no pulley stalled, no gross slip, no lost flank contact, no
self-locking).  For each ``(T_in, T_load)`` the minimum and maximum such ``Fz2`` are found by a
scan on a logarithmic grid followed by bisection on each boundary.  Every point runs as one
task of :func:`cvt_casadi.sweep.sweep`, so maps run on local processes by default or on any
``concurrent.futures.Executor`` or ``dask.distributed`` client; failed points are reported,
never dropped.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .components import variator_belt
from .components.variator_transient import CLOSURES, initial_state, transient_variator_model
from .parameters import TransientCase, TransientVariatorParams
from .results import SimulationError
from .simulate import simulate
from .sweep import SweepResult, grid, sweep

__all__ = ["OperatingRegime", "operating_regime", "ratio_family", "run_constant_force"]


@functools.lru_cache(maxsize=8)
def _model(params: TransientVariatorParams, case: TransientCase, closure: str):
    """The secondary-force model, built once per worker process."""
    return transient_variator_model(params, case, "secondary_force", closure=closure)


def _start(params: TransientVariatorParams, case: TransientCase, closure: str,
           states: list[str]) -> tuple[dict[str, float], dict[str, float]]:
    """Initial states and model parameters for one run of ``case``.

    The belt closure holds the primary force the primary wrap needs in the case's state (for
    the run's own ``Fz2``: the thrust ratio at the start is the equilibrium one) and starts
    settled on the slow manifold, or from the case's state where the settling fails.
    """
    if closure == "tracked_element":
        return initial_state(params, case), {}
    try:
        start = variator_belt.initial_conditions(params, case)
    except ValueError:
        start = variator_belt.initial_conditions(params, case, settled=False)
    return ({k: v for k, v in start.items() if k in states},
            {variator_belt.HELD_FORCE: start["primary_force"]})


def run_constant_force(params: TransientVariatorParams, case: TransientCase,
                       secondary_force: float, input_torque: float, load_torque: float,
                       duration: float = 0.1, rtol: float = 1e-6,
                       output_step: float = 5e-4, closure: str = "belt") -> dict[str, Any]:
    """One constant-``Fz2`` run; returns whether torque was transmitted for the whole run.

    The force acts from ``t = 0`` and the initial state is the consistent one for that force
    and loading (:func:`~cvt_casadi.components.variator_belt.initial_conditions`, the primary
    force the wrap needs in that state held, settled on the slow manifold where that works;
    :func:`~cvt_casadi.components.variator_transient.initial_state` for
    ``closure="tracked_element"``), as in the thesis.

    Parameters
    ----------
    params : TransientVariatorParams
        The transient variator.
    case : TransientCase
        Its initial conditions (the case's own loading is replaced where the function says so).
    secondary_force : float
        Constant driven axial force ``Fz2`` [N].
    input_torque : float
        Input torque ``T_in`` [N m].
    load_torque : float
        Load torque ``T_load`` [N m].
    duration : float
        Length of each run [s].
    rtol : float
        Relative integrator tolerance [-].
    output_step : float
        Spacing of the output grid [s].
    closure : {"belt", "tracked_element"}
        Transient model (see
        :func:`~cvt_casadi.components.variator_transient.transient_variator_model`).

    Returns
    -------
    dict
        ``transmits`` (bool), ``status``, ``t_end`` [s], ``final_ratio`` [-] (geometric ratio
        at the end of the run, or where it stopped), ``forced_steady_state`` (bool).
    """
    if closure not in CLOSURES:
        raise ValueError(f"closure = {closure!r} is not allowed: must be one of {list(CLOSURES)}")
    model = _model(params, case, closure)
    t = np.linspace(0.0, duration, max(round(duration / output_step), 2) + 1)
    inputs = {"secondary_force_command": secondary_force, "input_torque": input_torque,
              "load_torque": load_torque}
    # as in the thesis, the force acts from t = 0 and the initial state follows it
    run_case = case.replace(secondary_force=secondary_force, input_torque=input_torque,
                            load_torque=load_torque)
    x0, held = _start(params, run_case, closure, model.names("state"))
    try:
        res = simulate(model, t, inputs=inputs, x0=x0, params=held, rtol=rtol, atol=rtol)
        status = res.status
    except SimulationError as err:
        res, status = err.partial, f"solver failure: {err.reason}"
    if res is None or len(res) == 0:
        return {"transmits": False, "status": status, "t_end": 0.0, "final_ratio": math.nan,
                "forced_steady_state": False}
    return {"transmits": status == "completed" and res.t[-1] >= duration - 1e-12,
            "status": status, "t_end": float(res.t[-1]),
            "final_ratio": res.final("ratio"),
            "forced_steady_state": bool(res.final("forced_steady_state") > 0.5)}


def _regime_point(params: TransientVariatorParams, case: TransientCase, input_torque: float,
                  load_torque: float, force_range: tuple[float, float], n_scan: int,
                  rel_tol: float, duration: float, rtol: float, closure: str
                  ) -> dict[str, Any]:
    """Scan and bisect the band of constant ``Fz2`` that transmits torque at one load."""
    def transmits(force: float) -> bool:
        return run_constant_force(params, case, force, input_torque, load_torque, duration,
                                  rtol, closure=closure)["transmits"]

    forces = np.geomspace(force_range[0], force_range[1], n_scan)
    scan = [run_constant_force(params, case, f, input_torque, load_torque, duration, rtol,
                               closure=closure)
            for f in forces]
    ok = [s["transmits"] for s in scan]
    point = {"input_torque": input_torque, "load_torque": load_torque,
             "scan_forces": forces.tolist(), "scan_transmits": ok,
             "scan_final_ratio": [s["final_ratio"] for s in scan],
             "scan_status": [s["status"] for s in scan], "runs": n_scan}
    if not any(ok):
        point.update(transmits=False, min_force=math.nan, max_force=math.nan,
                     min_at_search_limit=False, max_at_search_limit=False)
        return point
    first, last = ok.index(True), len(ok) - 1 - ok[::-1].index(True)

    def boundary(inside: float, outside: float) -> float:
        while abs(math.log(outside / inside)) > math.log1p(rel_tol):
            middle = math.sqrt(inside * outside)
            point["runs"] += 1
            if transmits(middle):
                inside = middle
            else:
                outside = middle
        return inside

    low = forces[first] if first == 0 else boundary(forces[first], forces[first - 1])
    high = forces[last] if last == n_scan - 1 else boundary(forces[last], forces[last + 1])
    point.update(transmits=True, min_force=float(low), max_force=float(high),
                 min_at_search_limit=first == 0, max_at_search_limit=last == n_scan - 1,
                 gaps=not all(ok[first:last + 1]))
    return point


@dataclass(frozen=True)
class OperatingRegime:
    """Result of :func:`operating_regime` on a ``(T_in, T_load)`` grid.

    Attributes
    ----------
    input_torques, load_torques : numpy.ndarray
        Grid axes [N m].
    min_force, max_force : numpy.ndarray
        Band of constant ``Fz2`` [N] that transmits torque, shape ``(n_in, n_load)``; NaN where
        no force in the search range does (or the point failed).
    transmits : numpy.ndarray of bool
        Whether any force in the search range transmits torque [-].
    sweep : SweepResult
        Per-point records (scans, statuses, run counts) and failures.
    """

    input_torques: np.ndarray
    load_torques: np.ndarray
    min_force: np.ndarray
    max_force: np.ndarray
    transmits: np.ndarray
    sweep: SweepResult

    @property
    def failed(self) -> tuple:
        """Points whose computation raised (reported, never dropped)."""
        return self.sweep.failed

    def plot(self, ax: Any = None) -> Any:
        """Fig. 28 of seed 000: min and max ``Fz2`` vs ``T_in``, one colour per ``T_load``.

        The legend sits outside the axes (one entry per load, one per line style), and the
        points without a band are drawn too: ``x`` at the bottom of the axes where no force
        in the search range transmits torque, a red ``!`` where the computation failed.
        """
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D

        if ax is None:
            _, ax = plt.subplots(figsize=(9, 4.5))
        failed = np.zeros(self.transmits.shape, dtype=bool)
        for point in self.sweep.failed:
            i, j = divmod(point.index, self.load_torques.size)
            failed[i, j] = True
        bottom = ax.get_xaxis_transform()  # x in data, y in axes fraction
        handles = []
        for j, load in enumerate(self.load_torques):
            line, = ax.plot(self.input_torques, self.min_force[:, j] / 1e3, "o-")
            ax.plot(self.input_torques, self.max_force[:, j] / 1e3, "s--",
                    color=line.get_color())
            handles.append(Line2D([], [], color=line.get_color(), marker="o",
                                  label=f"T_load = {load:g} N m"))
            none = ~self.transmits[:, j] & ~failed[:, j]
            ax.plot(self.input_torques[none], np.full(none.sum(), 0.03 + 0.02 * (j % 3)),
                    color=line.get_color(), marker="x", ls="", transform=bottom,
                    clip_on=False)
            ax.plot(self.input_torques[failed[:, j]], np.full(failed[:, j].sum(), 0.97),
                    color="r", marker="$!$", ls="", ms=10, transform=bottom, clip_on=False)
        handles += [Line2D([], [], color="k", marker="o", ls="-", label="min Fz2"),
                    Line2D([], [], color="k", marker="s", ls="--", label="max Fz2"),
                    Line2D([], [], color="k", marker="x", ls="",
                           label="no Fz2 in range transmits"),
                    Line2D([], [], color="r", marker="$!$", ls="", label="point failed")]
        ax.set_xlabel("input torque T_in [N m]")
        ax.set_ylabel("constant driven axial force Fz2 [kN]")
        if np.any(np.isfinite(self.min_force)):
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(handles=handles, fontsize="small", loc="upper left",
                  bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        ax.set_title("Operating regime (torque transmitted for the whole run)")
        ax.figure.tight_layout()
        return ax.figure


def _check_axis(name: str, values: Any) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be a non-empty 1-D array of finite values >= 0 [N m]; "
                         f"got {values!r}")
    return arr


def operating_regime(params: TransientVariatorParams, case: TransientCase,
                     input_torques: Any, load_torques: Any, *, duration: float = 0.1,
                     force_range: tuple[float, float] = (2e3, 4e5), n_scan: int = 6,
                     rel_tol: float = 0.05, rtol: float = 1e-6, executor: Any = None,
                     progress: bool | None = None, closure: str = "belt") -> OperatingRegime:
    """Minimum and maximum constant ``Fz2`` that transmit torque, over ``(T_in, T_load)``.

    Parameters
    ----------
    params, case : TransientVariatorParams, TransientCase
        The transient variator and its initial conditions (the case's own loading is
        replaced by each grid point).
    input_torques, load_torques : array_like
        Grid axes [N m].
    duration : float
        Run length [s] over which torque must be transmitted.
    force_range : tuple of float
        Search interval of ``Fz2`` [N] (scanned logarithmically).
    n_scan : int
        Scan points before bisection (>= 2).
    rel_tol : float
        Relative width to which each boundary is bisected [-].
    executor : None, "serial", Executor or dask Client
        Where the points run (see :func:`cvt_casadi.sweep.sweep`).
    progress : bool, optional
        Progress bar on stderr.
    rtol : float
        Relative integrator tolerance [-].
    closure : {"belt", "tracked_element"}
        Transient model (see
        :func:`~cvt_casadi.components.variator_transient.transient_variator_model`).

    Returns
    -------
    OperatingRegime
    """
    t_in = _check_axis("input_torques", input_torques)
    t_load = _check_axis("load_torques", load_torques)
    lo, hi = (float(f) for f in force_range)
    if not 0 < lo < hi or not math.isfinite(hi):
        raise ValueError(f"force_range = {force_range!r} N must satisfy 0 < low < high < inf")
    if int(n_scan) < 2:
        raise ValueError(f"n_scan = {n_scan!r} is out of range: must be >= 2")
    if not 0 < rel_tol < 1:
        raise ValueError(f"rel_tol = {rel_tol!r} is out of range: must be 0 < rel_tol < 1")
    if not duration > 0:
        raise ValueError(f"duration = {duration!r} s is out of range: must be > 0")
    task = functools.partial(_regime_point, params, case, force_range=(lo, hi),
                             n_scan=int(n_scan), rel_tol=rel_tol, duration=duration, rtol=rtol,
                             closure=closure)
    result = sweep(task, grid(input_torque=t_in.tolist(), load_torque=t_load.tolist()),
                   executor=executor, progress=progress, description="operating regime")
    shape = (t_in.size, t_load.size)
    min_force, max_force = np.full(shape, np.nan), np.full(shape, np.nan)
    transmits = np.zeros(shape, dtype=bool)
    for k, point in enumerate(result.points):
        i, j = divmod(k, t_load.size)
        if point.ok and point.value["transmits"]:
            transmits[i, j] = True
            min_force[i, j] = point.value["min_force"]
            max_force[i, j] = point.value["max_force"]
    return OperatingRegime(t_in, t_load, min_force, max_force, transmits, result)


def ratio_family(params: TransientVariatorParams, case: TransientCase, *,
                 secondary_forces: Any = None, load_torques: Any = None,
                 duration: float = 0.1, rtol: float = 1e-6, executor: Any = None,
                 closure: str = "belt") -> list[dict[str, Any]]:
    """Final geometric ratio vs constant ``Fz2`` (Fig. 29) or vs ``T_load`` (Fig. 30).

    Give exactly one of ``secondary_forces`` [N] (at the case's loading) or
    ``load_torques`` [N m] (at the case's ``Fz2`` and ``T_in``).  Returns one record per value
    (the run summary of :func:`run_constant_force` plus the swept value).

    Parameters
    ----------
    params : TransientVariatorParams
        The transient variator.
    case : TransientCase
        Its initial conditions (the case's own loading is replaced where the function says so).
    secondary_forces : array_like, optional
        Constant ``Fz2`` values [N] (at the case's loading; Fig. 29).
    load_torques : array_like, optional
        ``T_load`` values [N m] (at the case's ``Fz2`` and ``T_in``; Fig. 30).
    duration : float
        Length of each run [s].
    rtol : float
        Relative integrator tolerance [-].
    executor : concurrent.futures.Executor or dask client, optional
        Where the runs go (:func:`cvt_casadi.sweep.sweep`; default local processes).
    closure : {"belt", "tracked_element"}
        Transient model (see
        :func:`~cvt_casadi.components.variator_transient.transient_variator_model`).
    """
    if (secondary_forces is None) == (load_torques is None):
        raise ValueError("give exactly one of secondary_forces or load_torques")
    if secondary_forces is not None:
        points = grid(secondary_force=np.atleast_1d(secondary_forces).tolist())
        fixed = {"input_torque": case.input_torque, "load_torque": case.load_torque}
    else:
        points = grid(load_torque=np.atleast_1d(load_torques).tolist())
        fixed = {"input_torque": case.input_torque,
                 "secondary_force": case.secondary_force}
    task = functools.partial(run_constant_force, params, case, duration=duration, rtol=rtol,
                             closure=closure, **fixed)
    result = sweep(task, points, executor=executor, description="ratio family")
    return [{**p.point, **(p.value or {}), "error": p.error} for p in result.points]
