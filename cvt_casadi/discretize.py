"""Discrete-time step Functions of a :class:`~cvt_casadi.model.Model`.

:func:`discretize` turns a continuous model into one CasADi Function

    ``F(x, u, p) -> (x_next, y)``

that advances the states over a sample time ``dt`` with the inputs ``u`` held constant (zero-order
hold) and the parameters ``p`` fixed; ``y`` are the model's outputs at the start of the step,
``(x_k, u_k)``.  Everything is in physical units and in model order (``model.names("state")``,
``"input"``, ``"parameter"``, ``"output"``); inside, the states are integrated scaled by
``model.nominal_vector("state")`` (algebraic variables by their nominals), as
:func:`~cvt_casadi.simulate.simulate` does.  The Function is callable with numbers or with MX
symbols (multiple shooting), differentiable, and ``map``-able (``F.map(1000)``,
``F.map(1000, "thread", 2)``).

Methods and their orders (global error ``O(h^order)`` with ``h = dt / substeps``)
-------------------------------------------------------------------------------

``"rk4"``
    The classical explicit Runge-Kutta method with Butcher tableau
    ``c = (0, 1/2, 1/2, 1)``, ``a21 = a32 = 1/2``, ``a43 = 1``, ``b = (1/6, 1/3, 1/3, 1/6)``,
    applied ``substeps`` times: order 4.  ODE models only.  Explicit: stable only for
    ``|h lambda|`` below about 2.8 on the real axis, so a stiff mode (the variator's slip mode,
    ``lambda`` down to about ``-2.5e4 1/s``) needs ``h`` of about 0.1 ms or less.
``"collocation"``
    Implicit Runge-Kutta collocation of ``degree`` ``d`` on each of the ``substeps``
    sub-intervals.  The collocation points ``tau_1 < ... < tau_d`` in ``(0, 1]`` come from
    ``casadi.collocation_points`` (Gauss-Radau: ``tau_d = 1``, Gauss-Legendre: interior), and
    ``tau_0 = 0``.  The state on a sub-interval is the Lagrange polynomial
    ``x(t0 + tau h) = sum_j l_j(tau) X_j`` through the ``d + 1`` points, whose coefficients are
    built here: ``C[j, r] = l_j'(tau_r)`` (derivative at the collocation points) and
    ``D[j] = l_j(1)`` (continuity at the end).  The equations
    ``sum_j C[j, r] X_j = h f(X_r, Z_r, u, p)`` and ``0 = g(X_r, Z_r, u, p)`` for ``r = 1..d``
    are solved by a CasADi ``rootfinder`` (Newton) inside the Function, so the Function stays
    symbolic and its derivatives come from the implicit-function theorem; the end state is
    ``sum_j D[j] X_j``.  This is the implicit Runge-Kutta method with
    ``a_rj = int_0^tau_r m_j``, ``b_j = int_0^1 m_j``, ``c = tau`` (``m_j`` the Lagrange basis on
    the collocation points alone).  Orders: Radau IIA degree ``d``: ``2d - 1`` (L-stable);
    Gauss-Legendre degree ``d``: ``2d`` (A-stable, symmetric).  Works for index-1 DAEs (the
    algebraic variables are unknowns at the collocation points).  With a stiff mode not
    resolved (``h |lambda| >> 1``) the orders can drop towards the stage order ``d``
    (order reduction): measured on the bench variator at h = 6-100 ms, Radau degree 2 keeps
    order 3 but Legendre degree 2 shows about 2.3; on the vehicle both keep 3 and 4.
``"cvodes"`` / ``"idas"``
    One SUNDIALS integrator call over ``dt`` (``casadi.integrator`` with ``rtol``, ``atol``
    on the scaled states): variable order BDF with error control, so the accuracy is the
    tolerance rather than an order in ``dt``; the Jacobians come from the integrator's own
    forward and adjoint sensitivities.  CVODES takes ODE models, IDAS ODEs and DAEs.

For DAE models the algebraic variables at the start of the step (needed for ``y`` and as the
Newton / IDAS start) are found by a Newton rootfinder from the model's algebraic guesses.

Events and resets of the model are not applied by a step Function: it integrates the smooth
dynamics only (use :func:`~cvt_casadi.simulate.simulate` for event-driven runs).  A Newton or
integrator failure raises ``RuntimeError`` from CasADi naming the inner Function
(``<name>_newton``, ``<name>_z0`` or ``<name>_cvodes`` / ``<name>_idas``).

The module belongs to the model core and knows no physics.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import casadi as cs
import numpy as np
from numpy.polynomial import Polynomial

from ._threading import serialized
from .model import Model

__all__ = ["METHODS", "SCHEMES", "Discretization", "discretize"]

METHODS = ("rk4", "collocation", "cvodes", "idas")
SCHEMES = ("radau", "legendre")
MAX_DEGREE = 9
NEWTON_MAX_ITER = 50
MAX_NUM_STEPS = 100_000
_NAME = re.compile(r"[A-Za-z](?:_?[A-Za-z0-9])*")


@dataclasses.dataclass(frozen=True)
class Discretization:
    """Validated settings of a step Function, with the order of its method.

    Attributes
    ----------
    method : {"rk4", "collocation", "cvodes", "idas"}
        Integration method (see the module docstring).
    dt : float
        Sample time [s], finite and > 0.
    substeps : int
        Number of equal sub-steps of ``dt`` (``rk4``, ``collocation``), >= 1.
    degree : int
        Collocation degree (number of collocation points), 1..9.
    scheme : {"radau", "legendre"}
        Collocation points.
    rtol, atol : float
        Tolerances [-] in (0, 1): SUNDIALS relative / absolute tolerance on scaled states; for
        collocation the Newton stops when the scaled residual is below ``atol`` or the scaled
        Newton step below ``rtol``.
    """

    method: str
    dt: float
    substeps: int = 1
    degree: int = 3
    scheme: str = "radau"
    rtol: float = 1e-8
    atol: float = 1e-8

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method = {self.method!r} is not allowed: must be one of "
                             f"{list(METHODS)}")
        dt = self.dt
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)) \
                or not (math.isfinite(float(dt)) and float(dt) > 0.0):
            raise ValueError(f"dt = {dt!r} s is out of range: must be a finite number > 0")
        object.__setattr__(self, "dt", float(dt))
        for field, low, high in (("substeps", 1, None), ("degree", 1, MAX_DEGREE)):
            value = getattr(self, field)
            allowed = f">= {low}" if high is None else f"within [{low}, {high}]"
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or (
                    value < low or (high is not None and value > high)):
                raise ValueError(f"{field} = {value!r} is out of range: must be an integer "
                                 f"{allowed}")
            object.__setattr__(self, field, int(value))
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme = {self.scheme!r} is not allowed: must be one of "
                             f"{list(SCHEMES)}")
        for field in ("rtol", "atol"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not (math.isfinite(float(value)) and 0.0 < float(value) < 1.0):
                raise ValueError(f"{field} = {value!r} is out of range: must be 0 < {field} < 1")
            object.__setattr__(self, field, float(value))

    @property
    def order(self) -> int | None:
        """Order of the global error in ``h = dt / substeps``; None for the SUNDIALS methods."""
        if self.method == "rk4":
            return 4
        if self.method == "collocation":
            return 2 * self.degree - 1 if self.scheme == "radau" else 2 * self.degree
        return None

    @property
    def step(self) -> float:
        """Sub-step length ``dt / substeps`` [s] (the whole ``dt`` for cvodes/idas)."""
        return self.dt / self.substeps if self.method in ("rk4", "collocation") else self.dt


def collocation_coefficients(degree: int, scheme: str) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Points and Lagrange coefficients of collocation on one unit interval.

    Parameters
    ----------
    degree : int
        Number of collocation points ``d`` (1..9).
    scheme : {"radau", "legendre"}
        Gauss-Radau (right end included) or Gauss-Legendre (interior) points.

    Returns
    -------
    tau : ndarray, shape (d + 1,)
        ``0`` followed by the collocation points in ``(0, 1]``.
    C : ndarray, shape (d + 1, d + 1)
        ``C[j, r] = l_j'(tau_r)``, derivative of the ``j``-th Lagrange basis polynomial on
        ``tau`` at point ``r`` (per unit of normalised time).
    D : ndarray, shape (d + 1,)
        ``D[j] = l_j(1)``: the polynomial's value at the end of the interval.
    """
    Discretization("collocation", 1.0, degree=degree, scheme=scheme)  # validates
    tau = np.concatenate([[0.0], np.asarray(cs.collocation_points(degree, scheme), float)])
    n = tau.size
    C, D = np.zeros((n, n)), np.zeros(n)
    for j in range(n):
        basis = Polynomial([1.0])
        for r in range(n):
            if r != j:
                basis = basis * Polynomial([-tau[r], 1.0]) / (tau[j] - tau[r])
        D[j] = basis(1.0)
        C[j] = basis.deriv()(tau)
    return tau, C, D


@serialized
def discretize(model: Model, dt: float, method: str = "rk4", *, substeps: int = 1,
               degree: int = 3, scheme: str = "radau", rtol: float = 1e-8, atol: float = 1e-8,
               name: str | None = None) -> cs.Function:
    """A step Function ``(x, u, p) -> (x_next, y)`` of ``model`` over the sample time ``dt``.

    Parameters
    ----------
    model : Model
        Any model (ODE or index-1 DAE).
    dt : float
        Sample time [s], finite and > 0.
    method : {"rk4", "collocation", "cvodes", "idas"}
        Explicit RK4 (ODEs only), Radau/Legendre collocation solved by Newton inside the
        Function, or one SUNDIALS step (CVODES: ODEs; IDAS: ODEs and DAEs).
    substeps : int
        Equal sub-steps of ``dt`` for ``rk4`` and ``collocation`` (>= 1); ignored by
        cvodes/idas, which choose their own steps.
    degree : int
        Collocation degree 1..9 (``collocation`` only).
    scheme : {"radau", "legendre"}
        Collocation points (``collocation`` only).
    rtol, atol : float
        SUNDIALS tolerances on the scaled states [-]; collocation: Newton step and residual
        tolerances on the scaled states (see :class:`Discretization`).  Unused by rk4.
    name : str, optional
        Function name (default ``"<model.name>_<method>"``).

    Returns
    -------
    casadi.Function
        Inputs ``x`` (nx), ``u`` (nu), ``p`` (np), outputs ``x_next`` (nx) and ``y`` (ny, the
        outputs at ``(x, u)`` at the start of the step), all in physical units, in model order.

    Raises
    ------
    ValueError
        A bad argument (named, with its value and the allowed range), rk4 or cvodes on a DAE.
    """
    spec = Discretization(method, dt, substeps, degree, scheme, rtol, atol)
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} is not allowed: must be a cvt_casadi Model")
    if model.is_dae and method in ("rk4", "cvodes"):
        raise ValueError(
            f"method = {method!r} cannot integrate model '{model.name}': it has algebraic "
            f"variables {model.names('algebraic')}; use method='collocation' or 'idas'")
    if name is None:
        name = f"{model.name}_{method}"
    if not isinstance(name, str) or not _NAME.fullmatch(name) or name in ("null", "jac", "hess"):
        raise ValueError(f"name = {name!r} is not allowed: must start with a letter, followed "
                         "by letters, digits and single underscores (a CasADi Function name)")
    return _Builder(model, spec, name).function()


class _Builder:
    """Builds the step Function of one model and one :class:`Discretization`."""

    def __init__(self, model: Model, spec: Discretization, name: str):
        self.model, self.spec, self.name = model, spec, name
        self.sym = model.symbol_class
        self.x_nom = model.nominal_vector("state")
        self.z_nom = model.nominal_vector("algebraic")
        self.z_guess = model.default_vector("algebraic") / self.z_nom

    # -- the model in scaled variables ------------------------------------------------------
    def scaled(self, xs: Any, zs: Any, u: Any, p: Any) -> tuple[Any, Any]:
        """Scaled derivative ``ode / x_nom`` and algebraic residual at scaled ``xs``, ``zs``."""
        ode, alg = self.model.dae_function(xs * self.x_nom, zs * self.z_nom, u, p)
        return ode / self.x_nom, alg

    def function(self) -> cs.Function:
        m = self.model
        x, u, p = cs.MX.sym("x", m.nx), cs.MX.sym("u", m.nu), cs.MX.sym("p", m.np)
        xs = x / self.x_nom
        zs = self.start_algebraics(xs, u, p)
        build = {"rk4": self.rk4, "collocation": self.collocation}.get(self.spec.method,
                                                                        self.sundials)
        xs_next = build(xs, zs, u, p)
        y = m.output_function(x, zs * self.z_nom, u, p)
        # An MX Function calling the model's SX sub-step through ``fold``: as fast as one
        # expanded SX graph (measured on the vehicle, 10-90 RK4 sub-steps) and its
        # derivatives build 4x faster.
        return cs.Function(self.name, [x, u, p], [xs_next * self.x_nom, y], ["x", "u", "p"],
                           ["x_next", "y"])

    def start_algebraics(self, xs: Any, u: Any, p: Any) -> Any:
        """Scaled algebraic variables consistent with the start state (Newton)."""
        m = self.model
        if m.nz == 0:
            return cs.MX(0, 1)
        zs = self.sym.sym("zs", m.nz)
        q = self.sym.sym("q", m.nx + m.nu + m.np)
        _, alg = self.scaled(q[:m.nx], zs, q[m.nx:m.nx + m.nu], q[m.nx + m.nu:])
        solver = cs.rootfinder(f"{self.name}_z0", "newton", {"x": zs, "p": q, "g": alg},
                               self.newton_options())
        return solver(self.z_guess, cs.vertcat(xs, u, p))

    def newton_options(self) -> dict:
        return {"abstol": self.spec.atol, "abstolStep": self.spec.rtol,
                "max_iter": NEWTON_MAX_ITER, "error_on_fail": True,
                "show_eval_warnings": False}

    def repeat(self, stage: cs.Function, acc0: Any, u: Any, p: Any) -> Any:
        """Apply ``stage(acc, u, p) -> acc`` ``substeps`` times (``fold``, no Python loop)."""
        n = self.spec.substeps
        if n == 1:
            return stage(acc0, u, p)
        return stage.fold(n)(acc0, cs.repmat(u, 1, n), cs.repmat(p, 1, n))

    # -- methods --------------------------------------------------------------------------------
    def rk4(self, xs: Any, zs: Any, u: Any, p: Any) -> Any:
        m, h = self.model, self.spec.step
        a, v, q = self.sym.sym("xs", m.nx), self.sym.sym("u", m.nu), self.sym.sym("p", m.np)
        none = self.sym(0, 1)

        def f(state):
            return self.scaled(state, none, v, q)[0]

        k1 = f(a)
        k2 = f(a + 0.5 * h * k1)
        k3 = f(a + 0.5 * h * k2)
        k4 = f(a + h * k3)
        stage = cs.Function(f"{self.name}_substep", [a, v, q],
                            [a + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)])
        return self.repeat(stage, xs, u, p)

    def collocation(self, xs: Any, zs: Any, u: Any, p: Any) -> Any:
        m, spec, h = self.model, self.spec, self.spec.step
        d, nx, nz = spec.degree, m.nx, m.nz
        _, C, D = collocation_coefficients(d, spec.scheme)
        # Newton unknowns: scaled states and algebraics at the d collocation points
        V = self.sym.sym("V", (nx + nz) * d)
        X = [V[r * nx:(r + 1) * nx] for r in range(d)]
        Z = [V[d * nx + r * nz:d * nx + (r + 1) * nz] for r in range(d)]
        q = self.sym.sym("q", nx + m.nu + m.np)
        x0, v, pp = q[:nx], q[nx:nx + m.nu], q[nx + m.nu:]
        points = [x0, *X]
        residuals = []
        for r in range(1, d + 1):
            slope = sum(C[j, r] * points[j] for j in range(d + 1))
            ode, alg = self.scaled(X[r - 1], Z[r - 1], v, pp)
            residuals.append(slope - h * ode)
            if nz:
                residuals.append(alg)
        solver = cs.rootfinder(f"{self.name}_newton", "newton",
                               {"x": V, "p": q, "g": cs.vertcat(*residuals)},
                               self.newton_options())
        # one sub-interval: accumulator [xs; zs] (the algebraics seed the next Newton start)
        acc = cs.MX.sym("acc", nx + nz)
        a_x, a_z = acc[:nx], acc[nx:]
        uu, pm = cs.MX.sym("u", m.nu), cs.MX.sym("p", m.np)
        guess = cs.vertcat(cs.repmat(a_x, d, 1), cs.repmat(a_z, d, 1))
        sol = solver(guess, cs.vertcat(a_x, uu, pm))
        x_end = D[0] * a_x + sum(D[j] * sol[(j - 1) * nx:j * nx] for j in range(1, d + 1))
        z_last = sol[d * nx + (d - 1) * nz:d * nx + d * nz]
        stage = cs.Function(f"{self.name}_interval", [acc, uu, pm],
                            [cs.vertcat(x_end, z_last)])
        return self.repeat(stage, cs.vertcat(xs, zs), u, p)[:nx]

    def sundials(self, xs: Any, zs: Any, u: Any, p: Any) -> Any:
        m, spec = self.model, self.spec
        a, b = self.sym.sym("xs", m.nx), self.sym.sym("zs", m.nz)
        q = self.sym.sym("q", m.nu + m.np)
        ode, alg = self.scaled(a, b, q[:m.nu], q[m.nu:])
        dae = {"x": a, "p": q, "ode": ode}
        if m.nz:
            dae.update(z=b, alg=alg)
        opts = {"reltol": spec.rtol, "abstol": spec.atol, "max_num_steps": MAX_NUM_STEPS,
                "disable_internal_warnings": True, "show_eval_warnings": False}
        if spec.method == "idas":
            opts["calc_ic"] = True
        integ = cs.integrator(f"{self.name}_{spec.method}", spec.method, dae, 0.0, spec.dt,
                              opts)
        args = {"x0": xs, "p": cs.vertcat(u, p)}
        if m.nz:
            args["z0"] = zs
        return integ(**args)["xf"]
