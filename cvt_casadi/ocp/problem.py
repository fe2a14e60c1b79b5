"""An optimal control problem over a horizon, addressed by the model's signal names.

:class:`OCP` collects, by signal name of a :class:`~cvt_casadi.model.Model` (do-mpc style),

* the **controls** (model inputs the optimiser chooses) with bounds, rate bounds and weights;
* the **previews** (every other model input: given per stage by the caller, e.g. a wheel speed
  known from a drive cycle, or held);
* **tracking** costs on states or outputs against a previewed reference;
* **stage costs** linear in a signal (a power loss integrated over the horizon);
* **path constraints** on states or outputs, hard or soft (exact L1 penalty on a slack);

and transcribes it (rockit style) into one NLP with the horizon ``N`` and the sample time ``dt``
as settings:

``"multiple_shooting"``
    one step Function of :func:`~cvt_casadi.discretize.discretize` per interval (``method``
    ``"rk4"`` with sub-steps, ``"collocation"`` with a Newton solve inside, or ``"cvodes"``);
``"collocation"``
    direct collocation: the states at the ``degree`` collocation points of each interval are
    NLP variables and the collocation equations NLP constraints
    (:func:`~cvt_casadi.discretize.collocation_coefficients`).

Layout (stage-ordered, so structure-exploiting solvers see the OCP): the NLP state of stage
``k`` is ``X_k = [x_k, u_{k-1}]`` (the previous control is carried as a state so rate bounds
and rate costs couple one stage only), its control block ``U_k = [u_k, slacks_k, collocation
states_k]``; the variables are ``X_0, U_0, X_1, U_1, ..., X_N`` in scaled units (divided by the
signals' nominal values).  Constraints in order: ``X_0 = [x0, u_prev]``, then per stage the
rate and path constraints of ``(X_k, U_k)``, the collocation equations and the continuity
``X_{k+1} = F(X_k, U_k)``, then the path constraints at ``X_N`` (with ``u_{N-1}``).  Path
constraints are not imposed at ``k = 0`` (the start state is given, it cannot be corrected).

The module belongs to the model core: it knows signal names, not physics.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from ..discretize import Discretization, collocation_coefficients, discretize
from ..model import Model

TRANSCRIPTIONS = ("multiple_shooting", "collocation")
INF = math.inf


@dataclasses.dataclass(frozen=True)
class Control:
    """A model input chosen by the optimiser (bounds in physical units, rate per second).

    Parameters
    ----------
    name : str
        Signal name in the model.
    lower, upper : float
        Bounds of the input [SI].
    rate : float
        Bound on ``|du/dt|`` [SI/s] (``inf``: none).
    weight : float
        Cost weight on ``(u / nominal)^2`` per second [1/s].
    rate_weight : float
        Cost weight on ``(du/dt * 1 s / nominal)^2`` per second [1/s].
    nominal : float
        Scale of the signal [SI] in the cost or constraint.
    """

    name: str
    lower: float
    upper: float
    rate: float  # |du/dt| bound [unit/s], inf: none
    weight: float  # cost weight on (u / nominal)^2 per second
    rate_weight: float  # cost weight on (du/dt * 1 s / nominal)^2 per second
    nominal: float


@dataclasses.dataclass(frozen=True)
class Tracking:
    """``weight * ((signal - reference) / nominal)^2`` per second, and at the horizon's end.

    Parameters
    ----------
    name : str
        Signal name in the model.
    weight : float
        Weight of ``((signal - reference) / nominal)^2`` per second [1/s].
    terminal_weight : float
        Weight of the same term at the horizon's end [-].
    nominal : float
        Scale of the signal [SI] in the cost or constraint.
    """

    name: str
    weight: float
    terminal_weight: float
    nominal: float


@dataclasses.dataclass(frozen=True)
class StageCost:
    """``weight * signal / nominal`` integrated over the horizon (e.g. a power loss).

    Parameters
    ----------
    name : str
        Signal name in the model.
    weight : float
        Weight of ``signal / nominal`` per second [1/s].
    nominal : float
        Scale of the signal [SI] in the cost or constraint.
    """

    name: str
    weight: float
    nominal: float


@dataclasses.dataclass(frozen=True)
class PathConstraint:
    """``lower <= signal <= upper`` at stages 1..N; soft: slack with an L1 penalty.

    Parameters
    ----------
    name : str
        Signal name in the model.
    lower, upper : float
        Bounds of the signal [SI].
    soft_weight : float or None
        Weight of the L1 slack penalty [1/s] (``None``: a hard constraint).
    nominal : float
        Scale of the signal [SI] in the cost or constraint.
    """

    name: str
    lower: float
    upper: float
    soft_weight: float | None  # None: hard
    nominal: float


def _finite(name: str, value: Any, *, positive: bool = False, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    if math.isnan(v) or (not allow_inf and math.isinf(v)):
        raise ValueError(f"{name} = {value!r} is out of range: must be a finite number")
    if positive and not v > 0:
        raise ValueError(f"{name} = {value!r} is out of range: must be > 0")
    return v


def _nonnegative(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v < 0:
        raise ValueError(f"{name} = {value!r} is out of range: must be >= 0")
    return v


class OCP:
    """An optimal control problem on ``model`` over ``horizon`` samples of ``dt``.

    Parameters
    ----------
    model : Model
        An ODE model (its states are the OCP's states).
    horizon : int
        Number of intervals ``N`` (1..1000).
    dt : float
        Sample time [s] (the controls are held over each interval).
    transcription : {"multiple_shooting", "collocation"}
        See the module docstring.
    method : {"rk4", "collocation", "cvodes"}
        Step Function of multiple shooting (:func:`~cvt_casadi.discretize.discretize`).
    substeps : int
        RK4 / collocation sub-steps per interval (multiple shooting).
    degree : int
        Collocation degree (both transcriptions).
    scheme : {"radau", "legendre"}
        Collocation points.
    """

    def __init__(self, model: Model, *, horizon: int, dt: float,
                 transcription: str = "multiple_shooting", method: str = "rk4",
                 substeps: int = 1, degree: int = 3, scheme: str = "radau"):
        if not isinstance(model, Model):
            raise ValueError(f"model = {model!r} is not allowed: must be a cvt_casadi Model")
        if model.is_dae:
            raise ValueError(f"model '{model.name}' has algebraic variables; the OCP takes ODE "
                             "models")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or not (
                1 <= horizon <= 1000):
            raise ValueError(f"horizon = {horizon!r} is out of range: must be an integer "
                             "within [1, 1000]")
        if transcription not in TRANSCRIPTIONS:
            raise ValueError(f"transcription = {transcription!r} is not allowed: must be one "
                             f"of {list(TRANSCRIPTIONS)}")
        if method not in ("rk4", "collocation", "cvodes"):
            raise ValueError(f"method = {method!r} is not allowed: must be one of "
                             "['rk4', 'collocation', 'cvodes']")
        self.discretization = Discretization(method, dt, substeps, degree, scheme)
        self.model, self.horizon, self.dt = model, int(horizon), float(dt)
        self.transcription, self.method = transcription, method
        self.controls: list[Control] = []
        self.tracking: list[Tracking] = []
        self.stage_costs: list[StageCost] = []
        self.constraints: list[PathConstraint] = []
        self._state_bounds: dict[str, tuple[float, float]] = {}

    # -- specification ----------------------------------------------------------------------
    def _signal(self, name: str, kinds: tuple[str, ...]) -> Any:
        try:
            sig = self.model.signal(name)
        except KeyError:
            raise ValueError(f"'{name}' is not a signal of model '{self.model.name}'") from None
        if sig.kind not in kinds:
            raise ValueError(f"'{name}' is a {sig.kind} of model '{self.model.name}'; "
                             f"allowed here: {' or '.join(kinds)}")
        return sig

    def control(self, name: str, *, lower: float | None = None, upper: float | None = None,
                rate: float = INF, weight: float = 0.0, rate_weight: float = 0.0) -> OCP:
        """Let the optimiser choose input ``name`` (bounds default to the signal's bounds).

        ``rate`` bounds ``|u_k - u_{k-1}| / dt`` [unit/s] (``u_{-1}`` is the command applied
        before the solve); ``weight`` and ``rate_weight`` weigh ``(u / nominal)^2`` and
        ``(du/dt * 1 s / nominal)^2``, integrated over the horizon.
        """
        sig = self._signal(name, ("input",))
        if any(c.name == name for c in self.controls):
            raise ValueError(f"control '{name}' is already declared")
        lo = sig.bounds[0] if lower is None else _finite(f"{name} lower", lower)
        hi = sig.bounds[1] if upper is None else _finite(f"{name} upper", upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"control '{name}': bounds [{lo}, {hi}] are not allowed: must be "
                             "finite with lower < upper")
        rate = _finite(f"{name} rate", rate, positive=True, allow_inf=True)
        self.controls.append(Control(name, lo, hi, rate, _nonnegative(f"{name} weight", weight),
                                     _nonnegative(f"{name} rate_weight", rate_weight),
                                     sig.nominal))
        return self

    def track(self, name: str, weight: float, *, terminal_weight: float = 0.0) -> OCP:
        """Cost ``weight ((y - r) / nominal)^2`` per second on state/output ``name``; the
        reference ``r`` is previewed per stage (``N + 1`` samples) under the same name."""
        sig = self._signal(name, ("state", "output"))
        self.tracking.append(Tracking(name, _finite(f"{name} weight", weight, positive=True),
                                      _nonnegative(f"{name} terminal_weight", terminal_weight),
                                      sig.nominal))
        return self

    def minimize(self, name: str, weight: float = 1.0) -> OCP:
        """Stage cost ``weight * y / nominal`` integrated over the horizon (state or output)."""
        sig = self._signal(name, ("state", "output"))
        self.stage_costs.append(StageCost(name, _finite(f"{name} weight", weight),
                                          sig.nominal))
        return self

    def constrain(self, name: str, *, lower: float = -INF, upper: float = INF,
                  soft: float | None = None) -> OCP:
        """Path constraint ``lower <= y <= upper`` on a state or output at stages 1..N.

        ``soft``: weight of the exact L1 penalty on the violation in units of the signal's
        nominal (large enough, the soft optimum equals the hard one where that is feasible);
        None: hard.
        """
        sig = self._signal(name, ("state", "output"))
        lo = _finite(f"{name} lower", lower, allow_inf=True)
        hi = _finite(f"{name} upper", upper, allow_inf=True)
        if not lo < hi:
            raise ValueError(f"constraint on '{name}': lower = {lo} must be < upper = {hi}")
        if soft is not None:
            soft = _finite(f"{name} soft", soft, positive=True)
        self.constraints.append(PathConstraint(name, lo, hi, soft, sig.nominal))
        return self

    def bound(self, name: str, *, lower: float | None = None,
              upper: float | None = None) -> OCP:
        """Hard bounds on state ``name`` at stages 1..N (and the collocation points), narrowing
        the signal's bounds.  They are NLP variable bounds: an interior-point solver's iterates
        never leave them (a path constraint may be violated on the way)."""
        sig = self._signal(name, ("state",))
        lo = sig.bounds[0] if lower is None else _finite(f"{name} lower", lower)
        hi = sig.bounds[1] if upper is None else _finite(f"{name} upper", upper)
        lo, hi = max(lo, sig.bounds[0]), min(hi, sig.bounds[1])
        if not lo < hi:
            raise ValueError(f"bound on '{name}': lower = {lo} must be < upper = {hi} (within "
                             f"the signal's bounds {sig.bounds})")
        self._state_bounds[name] = (lo, hi)
        return self

    # -- derived layout ---------------------------------------------------------------------
    @property
    def previews(self) -> list[str]:
        """Model inputs that are not controls: given per stage by the caller."""
        chosen = {c.name for c in self.controls}
        return [n for n in self.model.names("input") if n not in chosen]

    @property
    def references(self) -> list[str]:
        """Signals with a tracking reference (previewed, N + 1 samples each)."""
        return [t.name for t in self.tracking]

    def build(self, solver: str = "ipopt", **kw: Any) -> Any:
        """Transcribe and build the solver step (see :class:`~cvt_casadi.ocp.solver.MPCStep`)."""
        from .solver import MPCStep

        if not self.controls:
            raise ValueError("the OCP has no controls: declare at least one with control()")
        return MPCStep(Transcribed(self), solver, **kw)


class Transcribed:
    """The NLP of an :class:`OCP`: variables, constraints, cost, bounds and index layout.

    Parameters
    ----------
    ocp : OCP
        The optimal control problem to transcribe.
    """

    def __init__(self, ocp: OCP):
        self.ocp = ocp
        m, N = ocp.model, ocp.horizon
        self.nx, self.nc = m.nx, len(ocp.controls)
        self.n_soft = sum(2 for c in ocp.constraints if c.soft_weight is not None)
        self.x_nom = m.nominal_vector("state")
        self.c_nom = np.array([c.nominal for c in ocp.controls])
        self.ctrl_index = [m.index(c.name, "input") for c in ocp.controls]
        self.prev_index = [m.index(n, "input") for n in ocp.previews]
        self.n_prev = len(self.prev_index)
        d = ocp.discretization.degree if ocp.transcription == "collocation" else 0
        self.n_coll = d * self.nx
        self.stage_x = self.nx + self.nc  # X_k = [x_k, u_{k-1}] (scaled)
        self.stage_u = self.nc + self.n_soft + self.n_coll
        # parameters: x0, u_prev, previews (n_prev x N), references (n_ref x (N + 1)), model p
        self.n_ref = len(ocp.tracking)
        self.np_total = (self.nx + self.nc + self.n_prev * N + self.n_ref * (N + 1) + m.np)
        self._build()

    # -- helpers --------------------------------------------------------------------------
    def _split_params(self, P: Any) -> tuple:
        m, N = self.ocp.model, self.ocp.horizon
        sizes = np.cumsum([0, self.nx, self.nc, self.n_prev * N, self.n_ref * (N + 1), m.np])
        x0, u_prev, prev, refs, p = (P[int(a):int(b)] for a, b in itertools.pairwise(sizes))
        return (x0, u_prev, cs.reshape(prev, self.n_prev, N),
                cs.reshape(refs, self.n_ref, N + 1), p)

    def _inputs(self, u: Any, previews: Any) -> Any:
        """Full model input vector from the controls and the previewed inputs (MX)."""
        m = self.ocp.model
        parts: list[Any] = [None] * m.nu
        for j, k in enumerate(self.ctrl_index):
            parts[k] = u[j]
        for j, k in enumerate(self.prev_index):
            parts[k] = previews[j]
        return cs.vertcat(*parts)

    def _pick(self, name: str, x: Any, y: Any) -> Any:
        sig = self.ocp.model.signal(name)
        return (x if sig.kind == "state" else y)[self.ocp.model.index(name)]

    # -- transcription --------------------------------------------------------------------
    def _build(self) -> None:
        ocp, m, N, dt = self.ocp, self.ocp.model, self.ocp.horizon, self.ocp.dt
        step = self._step_function()
        d = ocp.discretization
        #: one interval of the transcription's dynamics, ``(x, u, p) -> (x_next, y)``
        self.step_function = step if step is not None else discretize(
            m, dt, "collocation", degree=d.degree, scheme=d.scheme,
            name=f"{m.name}_ocp_collocation")
        # SX (one expanded graph, fast derivatives) unless a step cannot be expanded (CVODES,
        # a Newton solve inside)
        sym = cs.SX if step is None or step.is_a("SXFunction") else cs.MX
        self.symbol_type = sym.__name__
        P = sym.sym("P", self.np_total)
        x0, u_prev, prev, refs, p = self._split_params(P)
        Xs = [sym.sym(f"X{k}", self.stage_x) for k in range(N + 1)]
        Us = [sym.sym(f"U{k}", self.stage_u) for k in range(N)]
        x_sym, u_sym, p_sym = sym.sym("x", m.nx), sym.sym("u", m.nu), sym.sym("p", m.np)
        y_fun = cs.Function("outputs", [x_sym, u_sym, p_sym],
                            [m.output_function(x_sym, sym(0, 1), u_sym, p_sym)])
        g, lbg, ubg, residuals, linear = [], [], [], [], 0.0
        self.g_blocks: list[tuple[int, int]] = []  # (start, length) of each stage's g
        g_count = 0

        def add(expr: Any, lo: Any, hi: Any) -> None:
            nonlocal g_count
            g.append(expr)
            lbg.append(np.broadcast_to(lo, expr.shape[0]).astype(float))
            ubg.append(np.broadcast_to(hi, expr.shape[0]).astype(float))
            g_count += expr.shape[0]

        add(Xs[0] - cs.vertcat(x0 / self.x_nom, u_prev / self.c_nom), 0.0, 0.0)
        self.g_init = g_count
        soft_w = np.array([c.soft_weight for c in ocp.constraints if c.soft_weight is not None
                           for _ in (0, 1)])
        r_max = np.array([c.rate for c in ocp.controls])
        rate_rows = np.flatnonzero(np.isfinite(r_max))
        for k in range(N + 1):
            start = g_count
            X = Xs[k]
            x, u_before = X[:self.nx] * self.x_nom, X[self.nx:] * self.c_nom
            if k < N:
                U = Us[k]
                u = U[:self.nc] * self.c_nom
                slack = U[self.nc:self.nc + self.n_soft]
            else:
                u, slack = u_before, sym.zeros(self.n_soft)
            u_full = self._inputs(u, prev[:, min(k, N - 1)])
            y = y_fun(x, u_full, p)
            if k < N:  # rate bounds and the effort / rate costs (least squares)
                rate = (u - u_before) / dt
                if rate_rows.size:
                    add(rate[rate_rows] / r_max[rate_rows], -1.0, 1.0)
                for j, c in enumerate(ocp.controls):
                    if c.weight:
                        residuals.append(math.sqrt(dt * c.weight) * u[j] / c.nominal)
                    if c.rate_weight:
                        residuals.append(math.sqrt(dt * c.rate_weight) * rate[j] / c.nominal)
                for sc in ocp.stage_costs:
                    linear = linear + dt * sc.weight * self._pick(sc.name, x, y) / sc.nominal
            if k > 0:  # tracking at stages 1..N, the terminal weight at N
                for j, t in enumerate(ocp.tracking):
                    err = (self._pick(t.name, x, y) - refs[j, k]) / t.nominal
                    weight = dt * t.weight + (t.terminal_weight if k == N else 0.0)
                    residuals.append(math.sqrt(weight) * err)
            # path constraints (stages 1..N; rows present at 0 with infinite bounds)
            s_j = 0
            for c in ocp.constraints:
                value = self._pick(c.name, x, y) / c.nominal
                lo, hi = (c.lower / c.nominal, c.upper / c.nominal) if k > 0 else (-INF, INF)
                if c.soft_weight is None:
                    add(value, lo, hi)
                else:
                    add(cs.vertcat(value + slack[s_j], value - slack[s_j + 1]),
                        [lo, -INF], [INF, hi])
                    s_j += 2
            if k < N and self.n_soft:  # exact L1 penalty, a small quadratic for regularity
                linear = linear + dt * cs.dot(soft_w, slack)
                residuals.append(math.sqrt(dt * 1e-3) * slack)
            if k < N:  # collocation equations and continuity
                if ocp.transcription == "collocation":
                    coll = U[self.nc + self.n_soft:]
                    x_next, residual = self._collocation(x, coll, u_full, p, sym)
                    add(residual, 0.0, 0.0)
                else:
                    x_next = step(x, u_full, p)[0]
                add(Xs[k + 1] - cs.vertcat(x_next / self.x_nom, u / self.c_nom), 0.0, 0.0)
            self.g_blocks.append((start, g_count - start))
        w = []
        for k in range(N):
            w += [Xs[k], Us[k]]
        w.append(Xs[N])
        self.w, self.g, self.P = cs.vertcat(*w), cs.vertcat(*g), P
        #: least-squares residuals r and the linear part: f = |r|^2 + linear
        self.residuals = cs.vertcat(*residuals) if residuals else sym(0, 1)
        self.linear_cost = linear if not isinstance(linear, float) else sym(linear)
        self.f = cs.sumsqr(self.residuals) + self.linear_cost
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.n_w, self.n_g = self.w.shape[0], self.g.shape[0]
        self._bounds()

    def gauss_newton_hessian(self, triangular: bool = True,
                             regularization: float = 0.0) -> cs.Function:
        """``(w, P, lam_f, lam_g) -> triu(2 lam_f J_r' J_r)``: the Gauss-Newton Hessian of the
        Lagrangian (curvature of the constraints and of the linear cost dropped), in the
        signature of ``nlpsol``'s ``hess_lag`` option.  ``regularization`` adds
        ``regularization * lam_f * I`` (scaled variables): directions the least-squares cost does
        not see (e.g. raising both clamping forces at a constant force ratio) get curvature."""
        sym = cs.SX if self.symbol_type == "SX" else cs.MX
        lam_f, lam_g = sym.sym("lam_f"), sym.sym("lam_g", self.n_g)
        J = cs.jacobian(self.residuals, self.w)
        H = 2.0 * lam_f * cs.mtimes(J.T, J)
        if regularization:  # Levenberg-Marquardt: curvature in directions the cost ignores
            H = H + regularization * lam_f * sym.eye(self.n_w)
        return cs.Function("hess_lag", [self.w, self.P, lam_f, lam_g],
                           [cs.triu(H) if triangular else H],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def _step_function(self) -> cs.Function | None:
        ocp = self.ocp
        if ocp.transcription == "collocation":
            return None
        d = ocp.discretization
        step = discretize(ocp.model, ocp.dt, d.method, substeps=d.substeps, degree=d.degree,
                          scheme=d.scheme, name=f"{ocp.model.name}_ocp_step")
        if d.method == "rk4":  # explicit: one SX graph
            return step.expand()
        return step

    def _collocation(self, x: Any, coll: Any, u: Any, p: Any, sym: Any) -> tuple[Any, Any]:
        """End state and scaled residuals of one collocation interval (one sub-step)."""
        ocp, m = self.ocp, self.ocp.model
        d = ocp.discretization
        _tau, C, D = collocation_coefficients(d.degree, d.scheme)
        xs = [x / self.x_nom] + [coll[j * self.nx:(j + 1) * self.nx] for j in range(d.degree)]
        res = []
        for r in range(1, d.degree + 1):
            slope = sum(C[j, r] * xs[j] for j in range(d.degree + 1))
            f = m.dae_function(xs[r] * self.x_nom, sym(0, 1), u, p)[0] / self.x_nom
            res.append(slope - ocp.dt * f)
        end = sum(D[j] * xs[j] for j in range(d.degree + 1))
        return end * self.x_nom, cs.vertcat(*res)

    def _bounds(self) -> None:
        ocp, m, N = self.ocp, self.ocp.model, self.ocp.horizon
        bounds = [ocp._state_bounds.get(n, m.signal(n).bounds) for n in m.names("state")]
        x_lo = np.array([lo for lo, _hi in bounds])
        x_hi = np.array([hi for _lo, hi in bounds])
        c_lo = np.array([c.lower for c in ocp.controls])
        c_hi = np.array([c.upper for c in ocp.controls])
        X_lo = np.concatenate([x_lo / self.x_nom, c_lo / self.c_nom])
        X_hi = np.concatenate([x_hi / self.x_nom, c_hi / self.c_nom])
        U_lo = np.concatenate([c_lo / self.c_nom, np.zeros(self.n_soft),
                               np.tile(x_lo / self.x_nom, self.n_coll // max(self.nx, 1))])
        U_hi = np.concatenate([c_hi / self.c_nom, np.full(self.n_soft, INF),
                               np.tile(x_hi / self.x_nom, self.n_coll // max(self.nx, 1))])
        X0_lo = np.concatenate([np.full(self.nx, -INF), np.full(self.nc, -INF)])
        lbx = [X0_lo] + [U_lo] + [X_lo, U_lo] * (N - 1) + [X_lo]
        ubx = [-X0_lo] + [U_hi] + [X_hi, U_hi] * (N - 1) + [X_hi]
        self.lbx, self.ubx = np.concatenate(lbx), np.concatenate(ubx)

    # -- parameter vector and warm-start shifts ---------------------------------------------
    def parameter_vector(self, x0: np.ndarray, u_prev: np.ndarray,
                         previews: Mapping[str, Any], references: Mapping[str, Any],
                         params: np.ndarray) -> np.ndarray:
        """The NLP parameter vector from named previews (float or N samples) and references
        (float or N + 1 samples)."""
        ocp, N = self.ocp, self.ocp.horizon
        m = ocp.model
        prev = np.empty((self.n_prev, N))
        defaults = m.default_vector("input")
        for j, (name, k) in enumerate(zip(ocp.previews, self.prev_index, strict=True)):
            prev[j] = _samples(name, previews.get(name, defaults[k]), N)
        refs = np.empty((self.n_ref, N + 1))
        for j, name in enumerate(ocp.references):
            if name not in references:
                raise ValueError(f"reference '{name}' is missing; references: "
                                 f"{ocp.references}")
            refs[j] = _samples(f"reference {name}", references[name], N + 1)
        unknown = set(previews) - set(ocp.previews)
        if unknown:
            raise ValueError(f"previews {sorted(unknown)} are not previewed inputs; previewed: "
                             f"{ocp.previews}")
        return np.concatenate([np.asarray(x0, float), np.asarray(u_prev, float),
                               prev.ravel(order="F"), refs.ravel(order="F"),
                               np.asarray(params, float)])

    def shift_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """Index maps (w, g) giving each variable / constraint of the shifted warm start the
        value of its successor stage (the last stage repeated)."""
        N = self.ocp.horizon
        sx, su = self.stage_x, self.stage_u
        stage = sx + su
        w_idx = np.arange(self.n_w)
        for k in range(N):
            src = min(k + 1, N - 1)
            w_idx[k * stage:(k + 1) * stage] = np.arange(src * stage, (src + 1) * stage)
        # X_{N-1} <- X_N; X_N stays
        w_idx[(N - 1) * stage:(N - 1) * stage + sx] = np.arange(N * stage, N * stage + sx)
        g_idx = np.arange(self.n_g)
        for k in range(N + 1):
            start, length = self.g_blocks[k]
            src = min(k + 1, N - 1) if k < N else N
            s_start, s_len = self.g_blocks[src]
            if s_len == length:
                g_idx[start:start + length] = np.arange(s_start, s_start + length)
        return w_idx, g_idx

    def initial_guess(self, x0: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Every stage at the start state and the previous control, slacks zero."""
        N = self.ocp.horizon
        X = np.concatenate([np.asarray(x0, float) / self.x_nom,
                            np.asarray(u_prev, float) / self.c_nom])
        U = np.concatenate([np.asarray(u_prev, float) / self.c_nom, np.zeros(self.n_soft),
                            np.tile(X[:self.nx], self.n_coll // max(self.nx, 1))])
        return np.concatenate([np.concatenate([X, U])] * N + [X])

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical state plan (nx, N + 1) and control plan (nc, N) from a primal vector."""
        N = self.ocp.horizon
        stage = self.stage_x + self.stage_u
        w = np.asarray(w, float).ravel()
        xs = np.column_stack([w[k * stage:k * stage + self.nx] for k in range(N + 1)])
        us = np.column_stack([w[k * stage + self.stage_x:k * stage + self.stage_x + self.nc]
                              for k in range(N)])
        return xs * self.x_nom[:, None], us * self.c_nom[:, None]


def _samples(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a number or {n} samples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: non-finite samples (first at index "
                         f"{int(np.argmax(~np.isfinite(arr)))})")
    return arr
