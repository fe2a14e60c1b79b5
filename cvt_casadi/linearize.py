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
        Largest scaled steady-state residual ``|dx/dt| / nominal`` [-].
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


#: Largest ``|value| / nominal`` of a solved unknown that :func:`operating_point` accepts.
#: Nominal scales are the typical magnitudes the model declares; a steady state a hundred
#: nominal scales away (e.g. a primary pulley at 1e5 rad/s with 99.999 % slip when the
#: clamping force cannot carry the torque) is a runaway, not an operating point.
MAX_SCALED_VALUE = 100.0

#: Largest ``tol`` of :func:`operating_point` (scaled residual).
MAX_TOL = 1e-3


def _check_number(what: str, value: Any, *, positive: bool = False) -> float:
    """A finite float (``> 0`` with ``positive``), else a ValueError naming ``what``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {value!r} must be a real number") from None
    if not math.isfinite(v) or (positive and not v > 0):
        raise ValueError(f"{what} = {value!r} is out of range: must be finite"
                         + (" and > 0" if positive else ""))
    return v


def _bound_violation(model: Model, name: str, value: float, *, solved: bool) -> str | None:
    """Why ``value`` of ``name`` is no operating point, or None.

    Outside the signal's declared bounds is never allowed; a solved unknown on a (finite)
    bound means the equations were not met inside the physical range (the solver stopped on
    the bound), and one more than :data:`MAX_SCALED_VALUE` nominal scales from zero is a
    runaway.
    """
    sig = model.signal(name)
    lo, hi = sig.bounds
    unit = f" {sig.unit}" if sig.unit not in ("", "-") else ""
    if not math.isfinite(value):
        return f"{name} = {value!r}{unit} is not finite"
    if value < lo or value > hi:
        return f"{name} = {value:.6g}{unit} is outside its bounds [{lo:g}, {hi:g}]"
    if solved:
        tol = 1e-9 * max(abs(sig.nominal), 1.0)
        at = lo if math.isfinite(lo) and value - lo <= tol else (
            hi if math.isfinite(hi) and hi - value <= tol else None)
        if at is not None:
            return f"{name} = {value:.6g}{unit} sits on its bound {at:g}"
        if abs(value) > MAX_SCALED_VALUE * abs(sig.nominal):
            return (f"{name} = {value:.6g}{unit} is more than {MAX_SCALED_VALUE:g} times its "
                    f"nominal scale {sig.nominal:g}{unit} (a runaway, not a steady state)")
    return None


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
        Tolerance on the scaled residuals [-], ``0 < tol <=`` :data:`MAX_TOL`.
    max_iter : int
        Iteration limit of Ipopt (>= 1).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    KeyError
        Unknown signal names (the error lists the valid ones).
    ValueError
        Before Ipopt runs: a non-finite or out-of-bounds fixed value or guess, an invalid
        ``tol`` or ``max_iter``, a non-square problem.  After it: no steady state.  The rule
        for a steady state is checked on the solution itself, never taken from the solver:
        every residual (``dx/dt / nominal``, algebraic residuals, fixed outputs), recomputed
        with the model's Functions at the solution, is finite and ``<= tol``; every
        state, algebraic variable, input and output is finite and within the signal's
        bounds; no solved unknown sits on a bound or lies more than
        :data:`MAX_SCALED_VALUE` nominal scales from zero.  The message names the offending
        signal and Ipopt's return status.
    """
    tol = _check_number("operating_point: tol", tol, positive=True)
    if tol > MAX_TOL:
        raise ValueError(f"operating_point: tol = {tol!r} is out of range: must be finite and "
                         f"0 < tol <= {MAX_TOL:g} (a scaled residual; steady means small)")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"operating_point: max_iter = {max_iter!r} is out of range: must be "
                         "an int >= 1")
    for name in (*fix, *(guess or {})):
        model.signal(name)
    for group, values_ in (("fix", fix), ("guess", guess or {})):
        for name, value in values_.items():
            _check_number(f"operating_point: {group}[{name!r}]", value)
    not_fixable = [n for n in fix if _group(model, n) not in ("state", "input", "output")]
    if not_fixable:
        raise ValueError(f"operating_point: cannot fix {not_fixable} (parameters go in "
                         "params=..., algebraic variables are always solved for)")
    for name, value in fix.items():
        problem = _bound_violation(model, name, float(value), solved=False)
        if problem:
            raise ValueError(f"operating_point: fixed {problem}")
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
    bounds_lo = [model.signal(n).bounds[0] / model.signal(n).nominal for n in unknowns]
    bounds_hi = [model.signal(n).bounds[1] / model.signal(n).nominal for n in unknowns]
    w0 = np.clip(np.array([values[n] for n in unknowns], dtype=float) / scale, bounds_lo,
                 bounds_hi)
    where = f"operating_point: no steady state found for {dict(fix)}"
    try:
        solver = cs.nlpsol("operating_point", "ipopt",
                           {"x": w, "f": 0.5 * cs.sumsqr(g), "g": g},
                           {"ipopt.print_level": 0, "print_time": False,
                            "ipopt.tol": tol * 1e-2, "ipopt.constr_viol_tol": tol * 1e-2,
                            "ipopt.max_iter": int(max_iter),
                            "ipopt.sb": "yes", "error_on_fail": False})
        sol = solver(x0=w0, lbg=0.0, ubg=0.0, lbx=bounds_lo, ubx=bounds_hi)
    except RuntimeError as err:
        first = next((ln.strip() for ln in str(err).splitlines() if ln.strip()), "")
        raise ValueError(f"{where}: Ipopt failed ({first[:200]})") from None
    status = solver.stats().get("return_status", "unknown")
    w_opt = np.array(sol["x"]).ravel()
    solved = {n: float(w_opt[k] * scale[k]) for k, n in enumerate(unknowns)}
    full = {**values, **solved}
    xs = {n: float(full[n]) for n in model.names("state")}
    zs = {n: float(full[n]) for n in model.names("algebraic")}
    us = {n: float(full[n]) for n in model.names("input")}
    ps = dict(zip(model.names("parameter"), map(float, p), strict=True))
    # plain vectors (not model.vector, which rejects non-finite values before they are named)
    xv, zv, uv = (np.array([d[n] for n in model.names(kind)], dtype=float) for d, kind in (
        (xs, "state"), (zs, "algebraic"), (us, "input")))
    vec = (xv, zv, uv, p)
    # the residual is recomputed at the solution: Ipopt's g is 0 when it stops on a NaN
    ode_v, alg_v = (np.array(v, dtype=float).ravel() for v in model.dae_function(*vec))
    yv = np.array(model.output_function(*vec), dtype=float).ravel()
    residual = np.concatenate(
        [ode_v / model.nominal_vector("state"), alg_v,
         [(yv[model.index(n)] - fix[n]) / model.signal(n).nominal for n in fixed_outputs]])
    residual = np.abs(residual)
    labels = ([f"d{n}/dt" for n in model.names("state")] + model.names("algebraic")
              + [f"{n} - {fix[n]:g}" for n in fixed_outputs])
    if residual.size and not np.all(residual <= tol):
        k = int(np.argmax(np.where(np.isfinite(residual), residual, np.inf)))
        raise ValueError(f"{where}; largest scaled residual {residual[k]:.3g} in "
                         f"'{labels[k]}' (Ipopt: {status})")
    for name, value in {**xs, **zs, **us}.items():
        problem = _bound_violation(model, name, value, solved=name in solved)
        if problem:
            raise ValueError(f"{where}: {problem} (Ipopt: {status})")
    outputs = dict(zip(model.names("output"), map(float, yv), strict=True))
    for name, value in outputs.items():
        problem = _bound_violation(model, name, value, solved=False)
        if problem:
            raise ValueError(f"{where}: output {problem} (Ipopt: {status})")
    return OperatingPoint(xs, zs, us, ps, outputs,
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
        Largest allowed scaled derivative ``|dx/dt| / nominal`` at ``op`` [-].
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
    steady_tol = _check_number("linearize: steady_tol", steady_tol, positive=True)
    x, z, u, p = op.vectors(model)
    ode, _ = model.dae_function(x, z, u, p)
    ode = np.array(ode, dtype=float).ravel()
    scaled = np.abs(ode) / model.nominal_vector("state")
    if scaled.size and not np.all(scaled <= steady_tol):  # NaN is never steady
        k = int(np.argmax(np.where(np.isfinite(scaled), scaled, np.inf)))
        raise ValueError(
            f"linearize: the operating point is not steady: d{model.names('state')[k]}/dt "
            f"= {ode[k]:.3g} (scaled {scaled[k]:.3g}, must be <= steady_tol = "
            f"{steady_tol:g})")
    jac = model.jacobian_function(x, z, u, p)
    blocks = {n: np.array(v) for n, v in zip(model.jacobian_function.name_out(), jac,
                                              strict=True)}
    a, b, c, d = _reduced_matrices(model, blocks)
    _check_finite_matrices(model, dict(zip("ABCD", (a, b, c, d), strict=True)),
                           "linearize", lambda k: "the operating point")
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
    model : Model
        The model.
    x : numpy.ndarray, shape (N, nx)
        States [SI], one row per point, in model order.
    u : numpy.ndarray, shape (N, nu)
        Inputs [SI].
    p : numpy.ndarray, shape (N, np), optional
        Parameters [SI] (default: the model's values).
    z : numpy.ndarray, shape (N, nz), optional
        Algebraic variables [SI] (default: the model's guesses).

    Returns
    -------
    dict
        ``A`` (N, nx, nx), ``B`` (N, nx, nu), ``C`` (N, ny, nx), ``D`` (N, ny, nu), with the
        algebraic variables eliminated.
    """
    if model.nz and z is None:
        raise ValueError(f"linearize_batch: model '{model.name}' has {model.nz} algebraic "
                         "variables: give their consistent values as z (N, nz)")
    x = _batch_array(model, "x", x, model.nx, None)
    n = x.shape[0]
    u = _batch_array(model, "u", u, model.nu, n)
    p = (np.tile(model.default_vector("parameter"), (n, 1)) if p is None
         else _batch_array(model, "p", p, model.np, n))
    z = np.zeros((n, model.nz)) if z is None else _batch_array(model, "z", z, model.nz, n)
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
    out = {label: np.array(mat) for label, mat in zip("ABCD", mats, strict=True)}
    _check_finite_matrices(model, out, "linearize_batch", lambda k: f"point {k}")
    return out


def _batch_array(model: Model, label: str, values: Any, width: int,
                 n: int | None) -> np.ndarray:
    """``values`` as a finite ``(N, width)`` array (a 1-D array is one point), or ValueError."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"linearize_batch: {label} must be numeric ({err})") from None
    if arr.ndim == 1 and width and arr.size == width and n in (None, 1):
        arr = arr[None, :]
    elif arr.ndim == 1 and width == 1 and n is not None and arr.size == n:
        arr = arr[:, None]
    elif arr.ndim == 0 and width == 1:
        arr = np.full((n or 1, 1), float(arr))
    expected = f"({'N' if n is None else n}, {width})"
    if arr.ndim != 2 or arr.shape[1] != width or (n is not None and arr.shape[0] != n) or (
            arr.shape[0] == 0):
        raise ValueError(f"linearize_batch: {label} has shape {arr.shape}; expected "
                         f"{expected} for model '{model.name}'")
    bad = ~np.isfinite(arr)
    if bad.any():
        k, j = (int(i) for i in np.argwhere(bad)[0])
        kind = {"x": "state", "u": "input", "p": "parameter", "z": "algebraic"}[label]
        raise ValueError(f"linearize_batch: {label}[{k}, {j}] ({kind} "
                         f"'{model.names(kind)[j]}') = {float(arr[k, j])!r} is not finite")
    return arr


def _check_finite_matrices(model: Model, mats: Mapping[str, np.ndarray], origin: str,
                           where: Any) -> None:
    """ValueError naming the first non-finite entry of the linear model (never NaN silently)."""
    rows = {"A": "state", "B": "state", "C": "output", "D": "output"}
    cols = {"A": "state", "B": "input", "C": "state", "D": "input"}
    for label, mat in mats.items():
        bad = ~np.isfinite(mat)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            point, (r, c) = (idx[0], idx[1:]) if mat.ndim == 3 else (None, idx)
            raise ValueError(
                f"{origin}: {label}[{r}, {c}] (d {model.names(rows[label])[r]} / d "
                f"{model.names(cols[label])[c]}) at {where(point)} is {float(mat[idx])!r}: "
                "the model is not differentiable there (outside its physical range?)")


def to_nlsys(model: Model, params: Mapping[str, float] | None = None,
             name: str | None = None) -> Any:
    """The model as a ``control.NonlinearIOSystem`` with the same signal names (ODE models).

    Parameters
    ----------
    model : Model
        An ODE model.
    params : mapping of str to float, optional
        Parameter values by name (default: the model's values).
    name : str, optional
        Name of the system (default: the model's).
    """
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
