"""CasADi integrators of a model in scaled states, owned (and cached) by one Simulator.

Two kinds of integrator are built, both on the model's ``dae_function`` with states divided by
their nominal values (so ``atol`` is relative to each state's nominal size) and inputs linear
in absolute time, ``u = offset + slope t`` (the coefficients are the integrator's piecewise
constant controls, one column per grid interval):

* a *grid* integrator over a fixed relative output grid (``0 = g_0 < g_1 < ...``), with the
  absolute start time as its last parameter; runs over grids of the same shape at different
  times share it.  One call integrates many output intervals without a restart.
* the *interval* integrator: one call from ``t_0`` over a duration ``T`` given as a
  parameter (local time ``tau`` in ``[0, 1]``, ``dx/dtau = T f``), so every partial interval
  (event location, the restart after an event, :meth:`Simulator.step`) uses one integrator.

No event support of CasADi is used: events are located by :mod:`.events` on the solutions.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from ..model import Model
from ..results import SimulationError

__all__ = ["AlgebraicSolver", "IntegratorBank", "integrator_options", "scaled_dae"]

#: Grid integrators kept per Simulator (least recently used evicted first).
CACHE_SIZE = 64


def scaled_dae(model: Model, *, interval: bool = False) -> dict:
    """DAE dict for ``casadi.integrator`` in scaled states with linear-in-time inputs.

    Parameters
    ----------
    model : Model
        The model.
    interval : bool
        False: local time ``t`` [s] from 0 and parameters ``(p, t_0)``, inputs
        ``u = offset + slope (t_0 + t)``.  True: local time ``tau`` in ``[0, 1]`` and
        parameters ``(p, t_0, T)``, ``u = offset + slope (t_0 + T tau)``, ``dx/dtau = T f``.
    """
    sym = model.symbol_class
    xs, zs = sym.sym("xs", model.nx), sym.sym("zs", model.nz)
    ctrl = sym.sym("ctrl", 2 * model.nu)
    t, t0, duration = sym.sym("t"), sym.sym("t0"), sym.sym("T")
    x_nom, z_nom = model.nominal_vector("state"), model.nominal_vector("algebraic")
    p = sym.sym("p", model.np)
    t_abs = t0 + (duration * t if interval else t)
    u = ctrl[:model.nu] + ctrl[model.nu:] * t_abs
    ode, alg = model.dae_function(xs * x_nom, zs * z_nom, u, p)
    ode = ode / x_nom
    params = cs.vertcat(p, t0)
    if interval:
        ode, params = duration * ode, cs.vertcat(params, duration)
    return {"x": xs, "z": zs, "p": params, "u": ctrl, "t": t, "ode": ode, "alg": alg}


def integrator_options(solver: str, rtol: float, atol: float, max_num_steps: int,
                       options: Mapping[str, Any] | None) -> dict:
    """The ``casadi.integrator`` options of a run; unknown option names raise ValueError.

    The names are checked against a one-state integrator of the same plugin (built without
    the user's options, so nothing of the user's problem is solved).

    Parameters
    ----------
    solver : {"cvodes", "idas"}
        Integrator plugin.
    rtol : float
        Relative tolerance [-].
    atol : float
        Absolute tolerance on the scaled states [-].
    max_num_steps : int
        Step limit per integrator call.
    options : mapping, optional
        Extra integrator options (checked by name).
    """
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": int(max_num_steps),
            "disable_internal_warnings": True, "show_eval_warnings": False}
    if solver == "idas":
        opts["calc_ic"] = True
    extra = dict(options or {})
    if extra:
        x = cs.SX.sym("x")
        probe = cs.integrator("option_probe", solver, {"x": x, "ode": -x}, 0.0, 1.0, {})
        unknown = sorted(str(k) for k in extra if not probe.has_option(str(k)))
        if unknown:
            verb = "is not an option" if len(unknown) == 1 else "are not options"
            raise ValueError(f"options: {unknown} {verb} of the '{solver}' integrator (see "
                             f"casadi.doc_integrator('{solver}'))")
        reserved = sorted(k for k in extra if k in ("grid", "output_t0", "t0", "tf"))
        if reserved:
            raise ValueError(f"options: {reserved} are set by the Simulator from the time grid "
                             "and cannot be given")
    opts.update(extra)
    return opts


class IntegratorBank:
    """The integrators of one Simulator: grid integrators (LRU) and the interval integrator.

    Parameters
    ----------
    model : Model
        The model.
    solver : {"cvodes", "idas"}
        SUNDIALS plugin.
    opts : dict
        ``casadi.integrator`` options (from :func:`integrator_options`).
    compiled : bool
        Generate C code for the scaled DAEs and their Jacobians and compile it with the system
        C compiler the first time an integrator is built (see :func:`_compiled_library`).
    """

    def __init__(self, model: Model, solver: str, opts: dict, compiled: bool = False):
        self.model, self.solver, self.opts = model, solver, dict(opts)
        self.compiled = compiled
        self._grid: OrderedDict[bytes, cs.Function] = OrderedDict()
        self._interval: cs.Function | None = None
        self._dense: cs.Function | None = None
        self._dae_functions: dict[bool, cs.Function] = {}
        self.build_seconds = 0.0
        self.builds = 0
        #: wall time of generating and compiling the C code (``compiled=True``) [s]
        self.compile_seconds = 0.0
        self._directory: tempfile.TemporaryDirectory | None = None

    def _dae(self, interval: bool) -> dict | cs.Function:
        if not self.compiled:
            return scaled_dae(self.model, interval=interval)
        if not self._dae_functions:
            start = time.perf_counter()
            self._directory = tempfile.TemporaryDirectory(prefix="cvt_casadi_")
            self._dae_functions = _compiled_library(self.model, self._directory.name)
            self.compile_seconds = time.perf_counter() - start
        return self._dae_functions[interval]

    def _build(self, name: str, grid: np.ndarray, interval: bool) -> cs.Function:
        start = time.perf_counter()
        dae = self._dae(interval)
        integ = cs.integrator(f"{self.model.name}_{name}", self.solver, dae, 0.0, grid,
                              self.opts)
        self.build_seconds += time.perf_counter() - start
        self.builds += 1
        return integ

    def grid(self, relative: np.ndarray) -> cs.Function:
        """The grid integrator over ``relative`` (``relative[0] == 0``), cached (LRU)."""
        key = np.round(relative, 12).tobytes()
        integ = self._grid.pop(key, None)
        if integ is None:
            if len(self._grid) >= CACHE_SIZE:
                self._grid.popitem(last=False)
            integ = self._build("grid", relative, interval=False)
        self._grid[key] = integ
        return integ

    #: output points of the dense interval integrator (equally spaced in ``(0, 1]``)
    dense_points = 16

    def dense(self) -> cs.Function:
        """The interval integrator with output at ``tau = 1/16, 2/16, ..., 1``."""
        if self._dense is None:
            self._dense = self._build("dense", np.arange(1, self.dense_points + 1)
                                      / self.dense_points, interval=True)
        return self._dense

    def interval(self) -> cs.Function:
        """The interval integrator (parameters ``(p, t_0, T)``, output at ``tau = 1``)."""
        if self._interval is None:
            self._interval = self._build("interval", np.array([1.0]), interval=True)
        return self._interval

    @property
    def cached(self) -> int:
        """Number of grid integrators held."""
        return len(self._grid)


def _compiled_library(model: Model, directory: str) -> dict[bool, cs.Function]:
    """Both scaled DAEs (grid and interval form) compiled to machine code.

    CasADi generates C for each DAE Function and for its Jacobian (``jac_<name>``, which
    SUNDIALS' Newton iterations use); the system C compiler (``cc``) builds one shared
    library in ``directory``, loaded back with ``casadi.external``.
    """
    functions = {}
    gen = cs.CodeGenerator(f"{model.name}_dae.c", {"with_header": False})
    for interval in (False, True):
        dae = scaled_dae(model, interval=interval)
        empty = model.symbol_class(0, 1)
        name = f"{model.name}_{'interval' if interval else 'grid'}_dae"
        fn = cs.Function(name, [dae[n] for n in cs.dyn_in()],
                         [dae["ode"], dae["alg"], empty, empty], cs.dyn_in(), cs.dyn_out())
        gen.add(fn)
        gen.add(fn.jacobian())
        functions[interval] = name
    source = gen.generate(directory + os.sep)
    library = os.path.join(directory, f"{model.name}_dae.so")
    compiler = os.environ.get("CC", "cc")
    try:
        subprocess.run([compiler, "-O1", "-fPIC", "-shared", source, "-o", library],
                       check=True, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        raise RuntimeError(f"compiled=True: the C compiler '{compiler}' failed on the "
                           f"generated right-hand side of '{model.name}': {detail.strip()}"
                           ) from None
    return {interval: cs.external(name, library) for interval, name in functions.items()}


class AlgebraicSolver:
    """Newton solve of ``alg(x, z, u, p) = 0`` for ``z`` (consistent initial values).

    Parameters
    ----------
    model : Model
        The model; its rootfinder is built on first use.
    """

    def __init__(self, model: Model):
        self.model = model
        self._solver: cs.Function | None = None

    def _rootfinder(self) -> cs.Function:
        if self._solver is None:
            model = self.model
            sym = model.symbol_class
            z = sym.sym("z", model.nz)
            q = sym.sym("q", model.nx + model.nu + model.np)
            x_, u_, p_ = q[:model.nx], q[model.nx:model.nx + model.nu], q[model.nx + model.nu:]
            _, alg = model.dae_function(x_, z, u_, p_)
            self._solver = cs.rootfinder(
                f"{model.name}_z0", "newton", {"x": z, "p": q, "g": alg},
                {"error_on_fail": False, "abstol": 1e-12, "max_iter": 100,
                 "show_eval_warnings": False})
        return self._solver

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                 guess: np.ndarray) -> np.ndarray:
        """Consistent ``z`` from ``guess``; raises :class:`SimulationError` naming the largest
        residual if Newton's method does not converge."""
        model = self.model
        if model.nz == 0:
            return np.zeros(0)
        z0 = np.array(self._rootfinder()(guess, np.concatenate([x, u, p]))).ravel()
        _, res = model.dae_function(x, z0, u, p)
        res = np.array(res).ravel()
        scale = np.maximum(1.0, np.abs(z0) / model.nominal_vector("algebraic"))
        if not np.all(np.isfinite(res)) or np.max(np.abs(res) / scale) > 1e-8:
            bad = np.where(np.isfinite(res), np.abs(res), np.inf)
            k = int(np.argmax(bad))
            name = model.names("algebraic")[k]
            raise SimulationError(
                f"model '{model.name}': no consistent initial value of the algebraic "
                f"variables; residual of '{name}' is {res[k]:.3g} after Newton from the guess",
                time=float("nan"), state=dict(zip(model.names("state"), x, strict=True)),
                solver_message="newton rootfinder did not converge", partial=None)
        return z0
