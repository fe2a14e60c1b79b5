"""Operating points and exact linearisation of a Model, exported to python-control.

* :func:`operating_point` finds a steady state with chosen signals fixed (states, inputs or
  outputs) and the rest solved, with Ipopt on the model's own residuals.
* :func:`linearize` returns a named ``control.StateSpace`` from CasADi's exact Jacobians in
  deviation variables around the operating point (algebraic variables eliminated by the
  implicit-function theorem); ``dt`` gives the zero-order-hold discretisation.
* :func:`linearize_batch` evaluates the Jacobians at many operating points in one
  ``Function.map`` call (gain scheduling).
* :func:`to_nlsys` wraps the model as a ``control.NonlinearIOSystem`` with the same names.

The core knows no physics: it works on any :class:`~cvt_casadi.model.Model`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from ._threading import serialized
from .model import Model

__all__ = ["OperatingPoint", "linearize", "linearize_batch", "operating_point", "to_nlsys"]


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    """A steady state of a model: every state, algebraic variable, input and parameter value.

    Attributes
    ----------
    x, z, u, p : dict of str to float
        Values by name.
    y : dict of str to float
        Outputs at the point.
    residual : float
        Largest scaled steady-state residual ``|dx/dt| / nominal``.
    """

    x: dict[str, float]
    z: dict[str, float]
    u: dict[str, float]
    p: dict[str, float]
    y: dict[str, float]
    residual: float

    def vectors(self, model: Model) -> tuple[np.ndarray, ...]:
        """``(x, z, u, p)`` as vectors in the model's order."""
        return (model.vector("state", self.x), model.vector("algebraic", self.z),
                model.vector("input", self.u), model.vector("parameter", self.p))


def _group(model: Model, name: str) -> str:
    return model.signal(name).kind


@serialized
def operating_point(model: Model, fix: Mapping[str, float], *,
                    guess: Mapping[str, float] | None = None,
                    params: Mapping[str, float] | None = None,
                    free_inputs: Sequence[str] | None = None, tol: float = 1e-9,
                    max_iter: int = 200) -> OperatingPoint:
    """Find a steady state (``dx/dt = 0``, ``alg = 0``) with some signals fixed.

    Parameters
    ----------
    model : Model
        The model.
    fix : mapping of str to float
        Fixed values of states, inputs or outputs (e.g. ``{"vehicle_speed": 20.0,
        "grade": 0.0}``).  Inputs not fixed and not in ``free_inputs`` keep their defaults.
    guess : mapping, optional
        Initial guesses by name (default: start values and input defaults).
    params : mapping, optional
        Parameter values.
    free_inputs : sequence of str, optional
        Inputs to solve for (default: every input not in ``fix``).
    tol : float
        Tolerance on the scaled residuals.

    Returns
    -------
    OperatingPoint

    Raises
    ------
    KeyError
        Unknown signal names (the error lists the valid ones).
    ValueError
        A non-square problem (more or fewer unknowns than equations), or no steady state:
        the message names the largest residual.
    """
    for name in (*fix, *(guess or {})):
        model.signal(name)
    not_fixable = [n for n in fix if _group(model, n) not in ("state", "input", "output")]
    if not_fixable:
        raise ValueError(f"operating_point: cannot fix {not_fixable} (parameters go in "
                         "params=..., algebraic variables are always solved for)")
    if free_inputs is None:
        free_inputs = [n for n in model.names("input") if n not in fix]
    for name in free_inputs:
        if _group(model, name) != "input":
            raise KeyError(f"'{name}' is not an input; inputs: {model.names('input')}")
    fixed_outputs = [n for n in fix if _group(model, n) == "output"]
    free_states = [n for n in model.names("state") if n not in fix]
    n_unknown = len(free_states) + model.nz + len(free_inputs)
    n_equation = model.nx + model.nz + len(fixed_outputs)
    if n_unknown != n_equation:
        raise ValueError(
            f"operating_point: {n_unknown} unknowns (free states {free_states}, "
            f"{model.nz} algebraic, free inputs {list(free_inputs)}) but {n_equation} "
            f"equations ({model.nx} derivatives, {model.nz} residuals, fixed outputs "
            f"{fixed_outputs}); fix or free signals so that they match")
    p = model.vector("parameter", params)
    unknowns = free_states + model.names("algebraic") + list(free_inputs)
    unused = [n for n in (guess or {}) if n not in unknowns and n not in fix]
    if unused:
        raise ValueError(f"operating_point: guess for {unused} would be ignored: only the "
                         f"unknowns {unknowns} take guesses (inputs that are neither fixed nor "
                         "free keep their defaults)")
    values = {**{s.name: s.value for s in model.signals.values()
                 if s.kind in ("state", "algebraic", "input")},
              **{n: v for n, v in (guess or {}).items() if n in unknowns}, **fix}
    for name, value in fix.items():
        if _group(model, name) == "input":
            model.signal(name).check(value)
    scale = np.array([model.signal(n).nominal for n in unknowns])
    w = model.symbol_class.sym("w", len(unknowns))
    sym = {n: w[k] * scale[k] for k, n in enumerate(unknowns)}

    def assemble(kind: str):
        return cs.vertcat(*[sym.get(n, values[n]) for n in model.names(kind)]) if model.names(
            kind) else cs.DM.zeros(0, 1)

    x, z, u = assemble("state"), assemble("algebraic"), assemble("input")
    ode, alg = model.dae_function(x, z, u, p)
    y = model.output_function(x, z, u, p)
    eqs = [ode / model.nominal_vector("state")]
    if model.nz:
        eqs.append(alg)
    for name in fixed_outputs:
        k = model.index(name)
        eqs.append((y[k] - fix[name]) / model.signal(name).nominal)
    g = cs.vertcat(*eqs)
    bounds_lo = [model.signal(n).bounds[0] / model.signal(n).nominal
                 if _group(model, n) == "input" else -np.inf for n in unknowns]
    bounds_hi = [model.signal(n).bounds[1] / model.signal(n).nominal
                 if _group(model, n) == "input" else np.inf for n in unknowns]
    solver = cs.nlpsol("operating_point", "ipopt", {"x": w, "f": 0.5 * cs.sumsqr(g), "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol * 1e-2,
                        "ipopt.max_iter": max_iter, "ipopt.sb": "yes",
                        "error_on_fail": False})
    w0 = np.array([values[n] for n in unknowns], dtype=float) / scale
    sol = solver(x0=w0, lbg=0.0, ubg=0.0, lbx=bounds_lo, ubx=bounds_hi)
    w_opt = np.array(sol["x"]).ravel()
    residual = np.abs(np.array(sol["g"]).ravel())
    labels = ([f"d{n}/dt" for n in model.names("state")] + model.names("algebraic")
              + [f"{n} - {fix[n]:g}" for n in fixed_outputs])
    if residual.size and (not np.all(np.isfinite(residual)) or residual.max() > 1e3 * tol):
        k = int(np.nanargmax(np.where(np.isfinite(residual), residual, np.inf)))
        raise ValueError(
            f"operating_point: no steady state found for {dict(fix)}; largest scaled "
            f"residual {residual[k]:.3g} in '{labels[k]}' (Ipopt: "
            f"{solver.stats()['return_status']})")
    solved = {n: float(w_opt[k] * scale[k]) for k, n in enumerate(unknowns)}
    full = {**values, **solved}
    xs = {n: float(full[n]) for n in model.names("state")}
    zs = {n: float(full[n]) for n in model.names("algebraic")}
    us = {n: float(full[n]) for n in model.names("input")}
    ps = dict(zip(model.names("parameter"), map(float, p), strict=True))
    vec = (model.vector("state", xs), model.vector("algebraic", zs), model.vector("input", us),
           p)
    yv = np.array(model.output_function(*vec)).ravel()
    return OperatingPoint(xs, zs, us, ps, dict(zip(model.names("output"), map(float, yv),
                                                   strict=True)),
                          float(residual.max()) if residual.size else 0.0)


def _check_names(model: Model, names: Sequence[str] | None, kind: str) -> list[str]:
    valid = model.names(kind)
    if names is None:
        return valid
    bad = [n for n in names if n not in valid]
    if bad:
        raise KeyError(f"model '{model.name}' has no {kind}(s) {bad}; valid: {valid}")
    return list(names)


def _reduced_matrices(model: Model, blocks: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    """Eliminate algebraic variables: ``A = f_x - f_z g_z^-1 g_x`` etc.

    The blocks may carry a leading point axis ``(N, rows, cols)``; the result then does too.
    """
    a, b = blocks["ode_x"], blocks["ode_u"]
    c, d = blocks["y_x"], blocks["y_u"]
    if model.nz:
        gz_inv_gx = np.linalg.solve(blocks["alg_z"], blocks["alg_x"])
        gz_inv_gu = np.linalg.solve(blocks["alg_z"], blocks["alg_u"])
        a = a - blocks["ode_z"] @ gz_inv_gx
        b = b - blocks["ode_z"] @ gz_inv_gu
        c = c - blocks["y_z"] @ gz_inv_gx
        d = d - blocks["y_z"] @ gz_inv_gu
    return a, b, c, d


@serialized
def linearize(model: Model, op: OperatingPoint, inputs: Sequence[str] | None = None,
              outputs: Sequence[str] | None = None, dt: float | None = None, *,
              steady_tol: float = 1e-6, name: str | None = None) -> Any:
    """Exact linearisation at ``op`` as a named ``control.StateSpace``.

    Parameters
    ----------
    model : Model
        The model.
    op : OperatingPoint
        A steady state (from :func:`operating_point`); checked before linearising.
    inputs, outputs : sequence of str, optional
        Input and output names to keep (default: all, in model order).  Outputs may be
        outputs or states of the model.
    dt : float, optional
        Sample time [s] for a zero-order-hold discretisation.
    steady_tol : float
        Largest allowed scaled derivative ``|dx/dt| / nominal`` at ``op``.
    name : str, optional
        System name (default: the model's).

    Returns
    -------
    control.StateSpace
        In deviation variables ``x - x_op``, ``u - u_op``, ``y - y_op``; ``sys.op`` holds
        ``op``.
    """
    import control

    u_names = _check_names(model, inputs, "input")
    y_valid = model.names("output") + model.names("state")
    y_names = y_valid if outputs is None else list(outputs)
    bad = [n for n in y_names if n not in y_valid]
    if bad:
        raise KeyError(f"model '{model.name}' has no output(s) {bad}; valid: {y_valid}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} s is out of range: must be > 0")
    x, z, u, p = op.vectors(model)
    ode, _ = model.dae_function(x, z, u, p)
    scaled = np.abs(np.array(ode).ravel()) / model.nominal_vector("state")
    if scaled.size and scaled.max() > steady_tol:
        k = int(np.argmax(scaled))
        raise ValueError(
            f"linearize: the operating point is not steady: d{model.names('state')[k]}/dt "
            f"= {float(np.array(ode).ravel()[k]):.3g} (scaled {scaled[k]:.3g} > "
            f"steady_tol = {steady_tol:g})")
    jac = model.jacobian_function(x, z, u, p)
    blocks = {n: np.array(v) for n, v in zip(model.jacobian_function.name_out(), jac,
                                              strict=True)}
    a, b, c, d = _reduced_matrices(model, blocks)
    iu = [model.index(n) for n in u_names]
    rows_c, rows_d = [], []
    for n in y_names:
        if model.signal(n).kind == "state":
            rows_c.append(np.eye(model.nx)[model.index(n)])
            rows_d.append(np.zeros(model.nu))
        else:
            rows_c.append(c[model.index(n)])
            rows_d.append(d[model.index(n)])
    sys = control.ss(a, b[:, iu], np.array(rows_c).reshape(len(y_names), model.nx),
                     np.array(rows_d).reshape(len(y_names), model.nu)[:, iu],
                     states=model.names("state"), inputs=u_names, outputs=y_names,
                     name=name or model.name)
    if dt is not None:
        sys = control.sample_system(sys, dt, method="zoh", name=name or model.name)
    sys.op = op
    return sys


@serialized
def linearize_batch(model: Model, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None,
                    z: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Jacobian blocks at ``N`` points in one mapped call (for gain scheduling).

    Parameters
    ----------
    x : array, shape (N, nx)
        States; ``u`` (N, nu); ``p`` (N, np) or None (defaults); ``z`` (N, nz) or None.

    Returns
    -------
    dict
        ``A`` (N, nx, nx), ``B`` (N, nx, nu), ``C`` (N, ny, nx), ``D`` (N, ny, nu), with the
        algebraic variables eliminated.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n = x.shape[0]
    u = np.atleast_2d(np.asarray(u, dtype=float)).reshape(n, model.nu)
    p = (np.tile(model.default_vector("parameter"), (n, 1)) if p is None
         else np.asarray(p, dtype=float).reshape(n, model.np))
    if z is None and model.nz:
        raise ValueError(f"linearize_batch: model '{model.name}' has {model.nz} algebraic "
                         "variables: give their consistent values as z (N, nz)")
    z = np.zeros((n, model.nz)) if z is None else np.asarray(z, dtype=float).reshape(n, model.nz)
    mapped = model.jacobian_function.map(n, "serial")(x.T, z.T, u.T, p.T)
    names = model.jacobian_function.name_out()
    shapes = {"ode": model.nx, "alg": model.nz, "y": model.ny}
    cols = {"x": model.nx, "z": model.nz, "u": model.nu}
    blocks_all = {}
    for key, value in zip(names, mapped, strict=True):
        f, v = key.split("_")
        arr = np.array(value).reshape(shapes[f], n, cols[v]).transpose(1, 0, 2) if (
            shapes[f] and cols[v]) else np.zeros((n, shapes[f], cols[v]))
        blocks_all[key] = arr
    # numpy's solve and @ broadcast over the leading point axis: one call for all points
    mats = _reduced_matrices(model, blocks_all)
    return {label: np.array(mat) for label, mat in zip("ABCD", mats, strict=True)}


def to_nlsys(model: Model, params: Mapping[str, float] | None = None,
             name: str | None = None) -> Any:
    """The model as a ``control.NonlinearIOSystem`` with the same signal names (ODE models)."""
    import control

    if model.is_dae:
        raise ValueError(f"to_nlsys: model '{model.name}' has algebraic variables; only ODE "
                         "models are supported")
    p = model.vector("parameter", params)
    f, h = model.dae_function, model.output_function

    def updfcn(t, x, u, params_=None):
        return np.array(f(x, [], u, p)[0]).ravel()

    def outfcn(t, x, u, params_=None):
        return np.array(h(x, [], u, p)).ravel()

    return control.nlsys(updfcn, outfcn, states=model.names("state"),
                         inputs=model.names("input"), outputs=model.names("output"),
                         name=name or model.name)
