"""The ratio-tracking OCP of :mod:`controllers.nmpc` in do-mpc, in the same closed loop.

Benchmark-only (``pip install ".[bench]"``): :func:`do_mpc_row` builds the OCP of
:func:`controllers.nmpc.ratio_ocp` a second time with do-mpc, plugs it into
:class:`controllers.nmpc.RatioNMPC` in place of our solver step (so the measurement, the
actuator-delay compensation and the fallback logic are the same code) and runs the ratio-step
sequence of :mod:`controllers.ratio_steps` on the car on the dynamometer.

The do-mpc problem is built from our specification, not retyped:

* model: do-mpc's **discrete-time** model whose right-hand side is our RK4 step Function
  (``RatioNMPC.mpc.nlp.step_function``, the same sub-steps), so both transcriptions are the
  same multiple shooting; the states are the prediction model's states and the previous
  pressure commands (two extra states ``previous_<command>``, needed for the rate bounds, as in
  our stage layout ``X_k = [x_k, u_{k-1}]``);
* controls: the two pressure commands with the OCP's bounds; ``mpc.scaling`` by the signals'
  nominal values (our NLP is scaled the same way);
* the previewed inputs (``OCP.previews``) and the ratio reference are do-mpc time-varying
  parameters (one value per stage), the model parameters do-mpc parameters (one scenario);
* cost: ``lterm`` = tracking ``dt w ((i - i_ref) / nom)^2`` + effort ``dt w_u (u / nom)^2``
  (+ the linear stage costs), ``mterm`` = ``(dt w + w_N) ((i_N - i_ref,N) / nom)^2``, the rate
  cost as do-mpc's ``rterm`` (``w_r / dt`` on the scaled increments = ``dt w_r (du/dt /
  nom)^2``);
* constraints: the rate bounds as hard ``set_nl_cons``; the path constraints of
  ``OCP.constraints`` as ``set_nl_cons(..., soft_constraint=True, penalty_term_cons=dt w_soft)``
  on ``value / nominal`` (the same exact L1 penalty), one per finite bound side; the state
  bounds as ``mpc.bounds``.

The differences that remain are listed in :data:`NOTES` (returned as ``notes``).
"""

from __future__ import annotations

import contextlib
import io
import math
import time
import warnings
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi.ocp import IPOPT_WARM_START, MPCSolution

#: Ipopt termination options shared with our solver step (tolerances, iteration and time limit)
SHARED_IPOPT = ("ipopt.tol", "ipopt.acceptable_tol", "ipopt.acceptable_iter")
HESSIANS = ("exact", "gauss_newton")

NOTES = (
    "do-mpc {version}, discrete-time model from our RK4 step Function (ctrl.mpc.nlp."
    "step_function, {substeps} RK4 sub-step(s) per {dt_ms:g} ms sample): the same multiple "
    "shooting, not do-mpc's collocation. Same states, controls, previews (do-mpc tvp, one value "
    "per stage), reference (tvp), model parameters (do-mpc _p, one scenario), bounds, scaling by "
    "the signals' nominals, weights, horizon N = {horizon} and dt. Differences: (1) Hessian: "
    "the top-level figures are do-mpc as shipped, Ipopt with the exact Lagrangian Hessian "
    "(most of its time per iteration); ours gives Ipopt a Gauss-Newton Hessian (+1e-3 I). "
    "The gauss_newton_hessian entry runs do-mpc with that same Hessian handed to Ipopt as "
    "hess_lag (do-mpc's prepare_nlp/create_nlp route), isolating do-mpc's own overhead. "
    "(2) Warm start as do-mpc does it: the previous solution unshifted and its "
    "multipliers, Ipopt's default warm-start options (warm_start_init_point off, mu_init 0.1, "
    "monotone mu); ours shifts primal and dual by one stage and sets warm_start_init_point yes, "
    "mu_init 1e-3, adaptive mu, bound pushes 1e-6. Shared Ipopt options: tol, acceptable_tol, "
    "acceptable_iter, max_iter {max_iter}, max_cpu_time {time_limit} s, print off, MUMPS. "
    "(3) do-mpc imposes set_nl_cons at stages 0..N-1 (stage 0 is fixed by x0 and the "
    "constrained outputs do not depend on the commands directly, so its slack is a "
    "constant), ours at stages 1..N, soft at 1..N-1 and hard at N: do-mpc has no terminal "
    "nonlinear constraint. (4) Our soft slacks carry a small extra quadratic dt*1e-3*s^2, "
    "do-mpc's penalty is purely linear. (5) The rate-bound states previous_<command> add 2 states "
    "per stage in do-mpc (our layout carries u_(k-1) the same way). (6) Tracking at stage 0 is "
    "in do-mpc's lterm, a constant (x0 fixed). median_ms/p99_ms: wall time of make_step "
    "(do-mpc's parameter update, Ipopt and its data logging); controller_median_ms: the whole "
    "controller step as in our rows."
)


def _quiet_import() -> Any:
    """``do_mpc`` without its import-time warnings about optional features."""
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        import do_mpc
    return do_mpc


class DoMPCStep:
    """do-mpc's MPC of an :class:`~cvt_casadi.ocp.OCP` with the interface RatioNMPC uses
    (``solve``, ``reset``, ``nlp.step_function``).

    Parameters
    ----------
    ocp : OCP
        The OCP (multiple shooting with RK4: its step Function is the do-mpc model).
    nlp : Transcribed
        Our transcription of ``ocp`` (for ``step_function``; RatioNMPC reads ``nlp``).
    max_iter : int
        Ipopt iteration limit.
    time_limit : float
        Ipopt ``max_cpu_time`` [s].
    hessian : {"exact", "gauss_newton"}
        ``"exact"``: do-mpc as shipped (Ipopt's exact Lagrangian Hessian); ``"gauss_newton"``:
        the Hessian of our solver step (``hess_lag``, see :meth:`_gauss_newton`).
    regularization : float
        Levenberg-Marquardt term of the Gauss-Newton Hessian (scaled variables).
    """

    def __init__(self, ocp: Any, nlp: Any, *, max_iter: int = 50, time_limit: float = 0.2,
                 hessian: str = "exact", regularization: float = 1e-3):
        if hessian not in HESSIANS:
            raise ValueError(f"hessian = {hessian!r} is not allowed: must be one of "
                             f"{list(HESSIANS)}")
        self.hessian, self.regularization = hessian, float(regularization)
        if ocp.transcription != "multiple_shooting" or ocp.method != "rk4":
            raise ValueError(f"transcription = {ocp.transcription!r}, method = {ocp.method!r} "
                             "is not allowed: the do-mpc model is the RK4 step Function "
                             "(multiple_shooting, rk4)")
        self.do_mpc = _quiet_import()
        self.ocp, self.nlp = ocp, nlp
        self.max_iter, self.time_limit = int(max_iter), float(time_limit)
        t0 = time.perf_counter()
        with warnings.catch_warnings():  # do-mpc's setup calls numpy on casadi values
            warnings.simplefilter("ignore", FutureWarning)
            self._build()
        self.build_seconds = time.perf_counter() - t0
        self.reset()

    # -- construction -------------------------------------------------------------------------
    def _build(self) -> None:
        ocp, m, dt, N = self.ocp, self.ocp.model, self.ocp.dt, self.ocp.horizon
        dm = self.do_mpc
        model = dm.model.Model("discrete", "SX")
        x = {n: model.set_variable("_x", n) for n in m.names("state")}
        controls = [c.name for c in ocp.controls]
        prev = {n: model.set_variable("_x", f"previous_{n}") for n in controls}
        u = {n: model.set_variable("_u", n) for n in controls}
        tvp = {n: model.set_variable("_tvp", n) for n in ocp.previews}
        ref = {t.name: model.set_variable("_tvp", f"{t.name}_reference") for t in ocp.tracking}
        par = {n: model.set_variable("_p", n) for n in m.names("parameter")}
        xv = cs.vertcat(*x.values())
        uv = cs.vertcat(*[u[n] if n in u else tvp[n] for n in m.names("input")])
        pv = cs.vertcat(*par.values()) if par else cs.SX(0, 1)
        x_next = self.nlp.step_function(xv, uv, pv)[0]
        for j, n in enumerate(x):
            model.set_rhs(n, x_next[j])
        for n in controls:
            model.set_rhs(f"previous_{n}", u[n])
        model.setup()
        # after setup, do-mpc's own symbols (the ones the cost and constraints may use)
        x = {n: model.x[n] for n in x}
        prev = {n: model.x[f"previous_{n}"] for n in controls}
        u = {n: model.u[n] for n in controls}
        tvp = {n: model.tvp[n] for n in tvp}
        ref = {n: model.tvp[f"{n}_reference"] for n in ref}
        par = {n: model.p[n] for n in par}
        xv = cs.vertcat(*x.values())
        uv = cs.vertcat(*[u[n] if n in u else tvp[n] for n in m.names("input")])
        pv = cs.vertcat(*par.values()) if par else cs.SX(0, 1)
        y = m.output_function(xv, cs.SX(0, 1), uv, pv)

        def pick(name: str) -> Any:
            return x[name] if name in x else y[m.index(name)]

        mpc = dm.controller.MPC(model)
        s = mpc.settings
        s.n_horizon, s.t_step, s.n_robust = N, dt, 0
        s.store_full_solution = False
        s.supress_ipopt_output()
        s.nlpsol_opts.update({k: IPOPT_WARM_START[k] for k in SHARED_IPOPT})
        s.nlpsol_opts.update({"ipopt.max_iter": self.max_iter,
                              "ipopt.max_cpu_time": self.time_limit,
                              "ipopt.linear_solver": "mumps"})
        lterm, mterm = cs.SX(0), cs.SX(0)
        for t in ocp.tracking:
            err = ((pick(t.name) - ref[t.name]) / t.nominal) ** 2
            lterm += dt * t.weight * err
            mterm += (dt * t.weight + t.terminal_weight) * err
        for c in ocp.controls:
            lterm += dt * c.weight * (u[c.name] / c.nominal) ** 2
        for sc in ocp.stage_costs:
            lterm += dt * sc.weight * pick(sc.name) / sc.nominal
        mpc.set_objective(mterm=mterm, lterm=lterm)
        # rterm acts on the scaled increments (u_k - u_{k-1}) / nominal
        mpc.set_rterm(**{c.name: c.rate_weight / dt for c in ocp.controls})
        for c in ocp.controls:
            mpc.scaling["_u", c.name] = c.nominal
            mpc.scaling["_x", f"previous_{c.name}"] = c.nominal
            mpc.bounds["lower", "_u", c.name] = c.lower
            mpc.bounds["upper", "_u", c.name] = c.upper
            if math.isfinite(c.rate):
                rate = (u[c.name] - prev[c.name]) / (dt * c.rate)
                mpc.set_nl_cons(f"{c.name}_rate_up", rate, ub=1.0)
                mpc.set_nl_cons(f"{c.name}_rate_down", -rate, ub=1.0)
        for n in x:
            sig = m.signal(n)
            mpc.scaling["_x", n] = sig.nominal
            lo, hi = sig.bounds
            if math.isfinite(lo):
                mpc.bounds["lower", "_x", n] = lo
            if math.isfinite(hi):
                mpc.bounds["upper", "_x", n] = hi
        for c in ocp.constraints:
            value = pick(c.name) / c.nominal
            soft = {} if c.soft_weight is None else {
                "soft_constraint": True, "penalty_term_cons": dt * c.soft_weight}
            if math.isfinite(c.upper):
                mpc.set_nl_cons(f"{c.name}_upper", value, ub=c.upper / c.nominal, **soft)
            if math.isfinite(c.lower):
                mpc.set_nl_cons(f"{c.name}_lower", -value, ub=-c.lower / c.nominal, **soft)
        self._tvp = mpc.get_tvp_template()
        # canonical indices of each tvp over the N + 1 stages (one vector write per solve)
        self._tvp_index = {n: np.array([self._tvp.f["_tvp", k, n][0] for k in range(N + 1)])
                           for n in [*tvp, *(f"{r}_reference" for r in ref)]}
        mpc.set_tvp_fun(lambda t_now: self._tvp)
        self._p = mpc.get_p_template(1)
        mpc.set_p_fun(lambda t_now: self._p)
        if self.hessian == "exact":
            mpc.setup()
        else:  # our Gauss-Newton Hessian handed to Ipopt (documented prepare/create route)
            mpc.prepare_nlp()
            s.nlpsol_opts["hess_lag"] = self._gauss_newton(mpc)
            mpc.create_nlp()
        #: do-mpc's objective at a solution (with the constant stage-0 tracking term)
        self._cost = cs.Function("do_mpc_cost", [mpc.nlp["x"], mpc.nlp["p"]], [mpc.nlp["f"]])
        self.mpc, self.model = mpc, model
        self._controls, self._params = controls, list(par)
        self._nx = m.nx

    # -- numeric use ---------------------------------------------------------------------------
    def _gauss_newton(self, mpc: Any) -> cs.Function:
        """``hess_lag`` of our solver step on do-mpc's NLP: ``lam_f (H_f + reg I)``, the
        objective's Hessian without the constraints' curvature (the cost is quadratic in the
        scaled states and controls and linear in the slacks, so ``H_f`` is the Gauss-Newton
        matrix of our least-squares cost), ``reg`` = :attr:`regularization`."""
        if self.ocp.stage_costs:
            raise ValueError("hessian = 'gauss_newton' is not allowed with stage costs "
                             "(loss_weight > 0): their curvature would be kept")
        w, p = cs.vertcat(mpc.opt_x), cs.vertcat(mpc.opt_p)
        lam_f = cs.SX.sym("lam_f")
        lam_g = cs.SX.sym("lam_g", sum(c.shape[0] for c in mpc.nlp_cons))  # a list here
        H = cs.hessian(mpc.nlp_obj, w)[0] + self.regularization * cs.SX.eye(w.shape[0])
        return cs.Function("hess_lag", [w, p, lam_f, lam_g], [cs.triu(lam_f * H)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def reset(self) -> None:
        """Forget the warm start: the next solve starts from do-mpc's initial guess (every
        stage at the start state and the previous control, multipliers not passed)."""
        self._cold = True
        if not hasattr(self, "statuses"):
            #: Ipopt return statuses of every solve (counts), kept across resets
            self.statuses: dict[str, int] = {}

    def solve(self, x0: np.ndarray, u_prev: np.ndarray, previews: Mapping[str, Any],
              references: Mapping[str, Any], params: np.ndarray | None = None) -> MPCSolution:
        """One ``make_step`` from ``x0`` (prediction-model order, physical units); arguments as
        :meth:`cvt_casadi.ocp.MPCStep.solve`."""
        ocp, N, m = self.ocp, self.ocp.horizon, self.ocp.model
        x0 = np.asarray(x0, float).ravel()
        u_prev = np.asarray(u_prev, float).ravel()
        if x0.shape != (self._nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0: expected {self._nx} finite values, got {x0}")
        if u_prev.shape != (len(self._controls),) or not np.all(np.isfinite(u_prev)):
            raise ValueError(f"u_prev: expected {len(self._controls)} finite values, got "
                             f"{u_prev}")
        p = m.default_vector("parameter") if params is None else np.asarray(params, float)
        defaults = m.default_vector("input")
        unknown = set(previews) - set(ocp.previews)
        if unknown:
            raise ValueError(f"previews {sorted(unknown)} are not previewed inputs; previewed: "
                             f"{ocp.previews}")
        tvp = np.array(self._tvp.master).ravel()
        for name in ocp.previews:  # stage N holds the last preview (as our transcription)
            values = _samples(name, previews.get(name, defaults[m.index(name, "input")]), N)
            tvp[self._tvp_index[name]] = np.append(values, values[-1])
        for name in ocp.references:
            if name not in references:
                raise ValueError(f"reference '{name}' is missing; references: "
                                 f"{ocp.references}")
            tvp[self._tvp_index[f"{name}_reference"]] = _samples(
                f"reference {name}", references[name], N + 1)
        self._tvp.master = cs.DM(tvp)
        for j, name in enumerate(self._params):
            self._p["_p", 0, name] = p[j]
        mpc = self.mpc
        x_full = np.concatenate([x0, u_prev])
        mpc.x0 = x_full
        mpc.u0 = u_prev  # the command applied before: do-mpc's u_prev of the rterm
        if self._cold:
            mpc.set_initial_guess()
            mpc.flags["initial_run"] = False  # no multipliers from a failed solve
            self._cold = False
        t0 = time.perf_counter()
        mpc.make_step(x_full)
        wall = time.perf_counter() - t0
        stats = mpc.solver_stats
        status = str(stats.get("return_status", ""))
        self.statuses[status] = self.statuses.get(status, 0) + 1
        success = bool(stats.get("success", False)) or status in (
            "Solve_Succeeded", "Solved_To_Acceptable_Level")
        sol = mpc.opt_x_num_unscaled
        xs = np.column_stack([np.array(sol["_x", k, 0, -1]).ravel()[:self._nx]
                              for k in range(N + 1)])
        us = np.column_stack([np.array(sol["_u", k, 0]).ravel() for k in range(N)])
        finite = bool(np.all(np.isfinite(xs)) and np.all(np.isfinite(us)))
        if not finite:
            self.reset()
        return MPCSolution(us[:, 0].copy(), xs, us, success and finite, status,
                           int(stats.get("iter_count", 0)), wall,
                           float(self._cost(mpc.opt_x_num.cat, mpc.opt_p_num.cat)))


def _samples(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite number or {n} finite samples, got "
                         f"{value!r}")
    return arr


def do_mpc_controller(params: Any, settings: Any, hessian: str = "exact") -> Any:
    """:class:`controllers.nmpc.RatioNMPC` with its solver step replaced by do-mpc's
    (:class:`DoMPCStep`); ``build_seconds`` is do-mpc's setup time."""
    from controllers.nmpc import RatioNMPC

    ctrl = RatioNMPC(params, settings)
    step = DoMPCStep(ctrl.ocp, ctrl.mpc.nlp, max_iter=settings.max_iter,
                     time_limit=settings.time_limit, hessian=hessian,
                     regularization=settings.regularization)
    ctrl.mpc = step
    ctrl.build_seconds = step.build_seconds
    ctrl.name = "nmpc_do_mpc"
    ctrl.reset()
    return ctrl


def _closed_loop(horizon: int, dt: float, t_end: float, hessian: str) -> dict:
    """One ratio-step run with do-mpc's MPC (the figures of :func:`do_mpc_row`)."""
    from controllers.nmpc import RatioNMPCSettings
    from controllers.ratio_steps import dyno_car, ratio_step_kpis, run_ratio_steps
    from cvt_casadi import presets

    params = presets.passenger_car()
    car, start = dyno_car(params)
    substeps = max(1, round(dt / 0.01))  # as bench_nmpc's rows
    settings = RatioNMPCSettings(horizon=horizon, dt=dt, solver="ipopt", substeps=substeps,
                                 delay_steps=1)
    ctrl = do_mpc_controller(params, settings, hessian)
    t0 = time.perf_counter()
    res = run_ratio_steps(car, start, ctrl, t_end=t_end)
    run_wall = time.perf_counter() - t0
    kpis = ratio_step_kpis(res, preview=horizon * dt)
    solve = res["controller_wall_time_s"][:-1] * 1e3
    whole = res["controller_wall_time"][:-1] * 1e3
    iters = res["controller_iterations"][:-1]
    return {"solver": "do-mpc", "hessian": hessian, "horizon": horizon, "dt": dt,
            "substeps": substeps, "build_s": ctrl.build_seconds, "run_wall_s": run_wall,
            "median_ms": float(np.median(solve)), "p99_ms": float(np.percentile(solve, 99)),
            "controller_median_ms": float(np.median(whole)),
            "controller_p99_ms": float(np.percentile(whole, 99)),
            "median_iterations": float(np.median(iters)), "max_iterations": float(np.max(iters)),
            "steps": int(ctrl.counters["steps"]), "failures": int(ctrl.counters["failures"]),
            "shifted_plan": int(ctrl.counters["shifted_plan"]),
            "fallback_law": int(ctrl.counters["fallback_law"]),
            "statuses": dict(ctrl.mpc.statuses),
            "ratio_iae": kpis["ratio_iae"],
            "samples_above_capacity": kpis["samples_above_capacity"],
            "max_torque_ratio": kpis["max_torque_ratio"],
            "version": ctrl.mpc.do_mpc.__version__, "max_iter": settings.max_iter,
            "time_limit": settings.time_limit}


def do_mpc_row(horizon: int, dt: float, t_end: float, *,
               variants: tuple[str, ...] = ("gauss_newton",)) -> dict:
    """The do-mpc row of ``bench_nmpc``: the ratio-step closed loop with do-mpc's MPC.

    Parameters
    ----------
    horizon : int
        Horizon ``N`` [samples].
    dt : float
        Sample time [s].
    t_end : float
        Run length [s].
    variants : tuple of str
        Further Hessians (:data:`HESSIANS`) run after do-mpc as shipped (``"exact"``), each
        reported under the key ``"<hessian>_hessian"`` with the same keys.

    Returns
    -------
    dict
        ``median_ms``, ``p99_ms`` (wall time of ``make_step`` per closed-loop sample),
        ``controller_median_ms``, ``controller_p99_ms`` (the whole controller step, as the
        other rows of ``bench_nmpc``), ``median_iterations``, ``max_iterations``,
        ``failures`` (Ipopt not successful), ``statuses`` (Ipopt return statuses, counts),
        ``shifted_plan``, ``fallback_law``, ``steps``,
        ``build_s`` (do-mpc setup), ``run_wall_s``, ``ratio_iae``,
        ``samples_above_capacity``, ``max_torque_ratio``, ``notes`` (every difference from
        our OCP).
    """
    for v in variants:
        if v not in HESSIANS:
            raise ValueError(f"variants: {v!r} is not allowed: must be in {list(HESSIANS)}")
    row = _closed_loop(horizon, dt, t_end, "exact")
    for v in variants:
        sub = _closed_loop(horizon, dt, t_end, v)
        row[f"{v}_hessian"] = {k: sub[k] for k in sub if k not in ("solver", "horizon", "dt")}
    row["notes"] = NOTES.format(version=row["version"], substeps=row["substeps"],
                                dt_ms=dt * 1e3, horizon=horizon, max_iter=row["max_iter"],
                                time_limit=row["time_limit"])
    return row
