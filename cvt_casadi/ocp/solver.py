"""The solver step of an :class:`~cvt_casadi.ocp.problem.OCP`: one NLP built once, warm-started.

:class:`MPCStep` builds the NLP solver once (``nlpsol``) and the whole step as one cached
CasADi Function (:attr:`MPCStep.function`)::

    step(x0, u_prev, preview, p, warm) -> (u0, x_plan, u_plan, warm_next)

``warm`` stacks the primal variables and the multipliers of the constraints and of the bounds;
``warm_next`` is the solution shifted by one stage (the last stage repeated), the warm start of
the next sample.  :meth:`MPCStep.solve` calls the same ``nlpsol`` directly with numbers (so its
return status and iteration count can be read, which a nested call does not expose) and keeps
the shifted warm start between calls; nothing is rebuilt per step.

Solvers (``solver=``):

``"ipopt"``
    interior point with the exact Hessian; warm-start options set deliberately
    (:data:`IPOPT_WARM_START`): start from the shifted primal and dual solution with small bound
    pushes and a small initial barrier parameter, and a time-out (``max_cpu_time``).
``"sqp_rti"``
    real-time iteration: ``sqpmethod`` with one SQP iteration per sample (one QP) from the
    shifted solution, exact Hessian regularised to be convex; ``qpsol`` one of
    ``"osqp"``, ``"qrqp"``, ``"hpipm"`` (given the stage structure), ``"qpoases"``.
``"fatrop"``
    the structure-exploiting interior point solver (stage structure detected from the
    stage-ordered layout).

``jit=True`` compiles the NLP's Functions with the system C compiler (CasADi ``jit``, flags
``jit_flags``); the build time is recorded in :attr:`MPCStep.build_seconds`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from typing import Any

import casadi as cs
import numpy as np

SOLVERS = ("ipopt", "sqp_rti", "fatrop")
HESSIANS = ("gauss_newton", "exact")
QP_SOLVERS = ("osqp", "qrqp", "hpipm", "qpoases")

#: Ipopt options for warm-started MPC (reported by :meth:`MPCStep.options`)
IPOPT_WARM_START = {
    "ipopt.warm_start_init_point": "yes",  # start from the shifted primal-dual solution
    "ipopt.warm_start_bound_push": 1e-6,  # keep the warm start (default 1e-3 moves it)
    "ipopt.warm_start_bound_frac": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_frac": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.mu_init": 1e-3,  # a warm start is near the central path's end
    "ipopt.mu_strategy": "adaptive",
    "ipopt.tol": 1e-6,
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_iter": 3,
    "ipopt.max_iter": 50,
    "ipopt.max_cpu_time": 0.2,  # time-out [s]: the loop falls back to the shifted plan
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


@dataclasses.dataclass
class MPCSolution:
    """Result of one :meth:`MPCStep.solve`.

    Attributes
    ----------
    u0 : numpy.ndarray
        First control of the plan [SI] (physical units, control order).
    x_plan : numpy.ndarray
        Predicted states [SI] (nx, N + 1).
    u_plan : numpy.ndarray
        Planned controls [SI] (nc, N).
    success : bool
        The solver reported success (Ipopt: solved or solved to acceptable level; RTI: the QP
        was solved).
    status : str
        The solver's return status.
    iterations : int
        Solver iterations.
    wall_time : float
        Wall time of the solve [s].
    cost : float
        Optimal cost [-].
    """

    u0: np.ndarray
    x_plan: np.ndarray
    u_plan: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_time: float
    cost: float


class MPCStep:
    """A transcribed OCP (:class:`~cvt_casadi.ocp.problem.Transcribed`) with its NLP solver,
    built once (see the module docstring).

    Parameters
    ----------
    nlp : Transcribed
        The transcribed OCP (:class:`~cvt_casadi.ocp.problem.Transcribed`; :meth:`OCP.build
        <cvt_casadi.ocp.problem.OCP.build>` makes both).
    solver : {"ipopt", "sqp_rti", "fatrop"}
        NLP solver (see the module docstring).
    options : mapping, optional
        Extra ``nlpsol`` options (override the defaults).
    qpsol : {"osqp", "qrqp", "hpipm", "qpoases"}
        QP solver of ``"sqp_rti"``.
    jit : bool
        Compile the NLP's Functions with the system C compiler.
    jit_flags : tuple of str
        Compiler flags of ``jit``.
    max_iter : int, optional
        Iteration limit of the solver.
    time_limit : float, optional
        Ipopt's ``max_cpu_time`` per solve [s].
    hessian : {"gauss_newton", "exact"}
        Hessian of the Lagrangian used by the solver.
    regularization : float
        Regularisation added to the Gauss-Newton Hessian [-].
    """

    def __init__(self, nlp: Any, solver: str = "ipopt", *, options: Mapping | None = None,
                 qpsol: str = "osqp", jit: bool = False, jit_flags: tuple[str, ...] = ("-O1",),
                 max_iter: int | None = None, time_limit: float | None = None,
                 hessian: str = "gauss_newton", regularization: float = 1e-3):
        if solver not in SOLVERS:
            raise ValueError(f"solver = {solver!r} is not allowed: must be one of {SOLVERS}")
        if solver == "sqp_rti" and qpsol not in QP_SOLVERS:
            raise ValueError(f"qpsol = {qpsol!r} is not allowed: must be one of {QP_SOLVERS}")
        self.nlp, self.solver_name, self.qpsol = nlp, solver, qpsol
        opts = self._default_options(solver, qpsol)
        if max_iter is not None:
            if solver == "fatrop":
                opts["fatrop"]["max_iter"] = int(max_iter)
            else:
                opts["ipopt.max_iter" if solver == "ipopt" else "max_iter"] = int(max_iter)
        if hessian not in HESSIANS:
            raise ValueError(f"hessian = {hessian!r} is not allowed: must be one of {HESSIANS}")
        self.hessian = hessian
        if time_limit is not None:
            if solver != "ipopt":
                raise ValueError("time_limit is an Ipopt option (max_cpu_time); the RTI "
                                 "does one iteration, fatrop has max_iter")
            opts["ipopt.max_cpu_time"] = float(time_limit)
        if solver == "fatrop":  # its interface derives its own (exact) Hessian
            hessian = "exact"
        if hessian == "gauss_newton":  # sqpmethod takes the full matrix, Ipopt triu
            opts["hess_lag"] = nlp.gauss_newton_hessian(triangular=solver != "sqp_rti",
                                                        regularization=regularization)
        opts.update(options or {})
        opts = {k: v for k, v in opts.items() if v is not None}
        if jit:
            opts.update({"jit": True, "compiler": "shell",
                         "jit_options": {"flags": list(jit_flags), "verbose": False}})
        self._options = opts
        t0 = time.perf_counter()
        problem = {"x": nlp.w, "p": nlp.P, "f": nlp.f, "g": nlp.g}
        self.solver = cs.nlpsol(f"mpc_{solver}", "sqpmethod" if solver == "sqp_rti" else solver,
                                problem, opts)
        self._w_shift, self._g_shift = nlp.shift_indices()
        self.function = self._step_function()
        self.build_seconds = time.perf_counter() - t0
        self.reset()

    # -- options ----------------------------------------------------------------------------
    def _default_options(self, solver: str, qpsol: str) -> dict:
        nlp = self.nlp
        if solver == "ipopt":
            return dict(IPOPT_WARM_START)
        if solver == "fatrop":
            equality = [bool(lo == hi) for lo, hi in zip(nlp.lbg, nlp.ubg, strict=True)]
            return {"structure_detection": "auto", "equality": equality, "print_time": False,
                    "fatrop": {"print_level": 0, "max_iter": 50, "tol": 1e-6,
                               "mu_init": 1e-3, "warm_start_init_point": True}}
        qp_opts: dict[str, Any] = {"error_on_fail": False}
        if qpsol == "osqp":
            qp_opts.update({"osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6,
                                     "max_iter": 4000, "polish": False},
                            "warm_start_primal": True, "warm_start_dual": True})
        elif qpsol == "qrqp":
            qp_opts.update({"print_iter": False, "print_header": False, "print_info": False})
        elif qpsol == "qpoases":
            qp_opts.update({"printLevel": "none", "sparse": True})
        elif qpsol == "hpipm":
            qp_opts.update(self._hpipm_structure())
        return {"qpsol": qpsol, "qpsol_options": qp_opts, "max_iter": 1,
                "hessian_approximation": "exact", "convexify_strategy": "regularize",
                "convexify_margin": 1e-6, "print_header": False, "print_iteration": False,
                "print_status": False, "print_time": False, "error_on_fail": False,
                "min_step_size": 1e-12, "tol_pr": 1e-6, "tol_du": 1e-6}

    def _hpipm_structure(self) -> dict:
        """Stage dimensions of the OCP for HPIPM's Riccati structure."""
        nlp = self.nlp
        N = nlp.ocp.horizon
        nx = [nlp.stage_x] * (N + 1)
        nu = [nlp.stage_u] * N + [0]
        ng = []
        for k in range(N + 1):
            _start, length = nlp.g_blocks[k]
            dyn = nlp.stage_x if k < N else 0
            ng.append(length - dyn + (nlp.g_init if k == 0 else 0))
        return {"N": N, "nx": nx, "nu": nu, "ng": ng,
                "hpipm": {"iter_max": 100, "res_g_max": 1e-6, "res_b_max": 1e-6,
                          "res_d_max": 1e-6, "res_m_max": 1e-6, "warm_start": 0,
                          "mode": "robust"}}

    def options(self) -> dict:
        """The solver options in use (with the warm-start settings)."""
        return dict(self._options)

    # -- the step Function --------------------------------------------------------------------
    def _step_function(self) -> cs.Function:
        nlp = self.nlp
        N = nlp.ocp.horizon
        x0 = cs.MX.sym("x0", nlp.nx)
        u_prev = cs.MX.sym("u_prev", nlp.nc)
        n_preview = nlp.np_total - nlp.nx - nlp.nc - nlp.ocp.model.np
        preview = cs.MX.sym("preview", n_preview)
        p = cs.MX.sym("p", nlp.ocp.model.np)
        warm = cs.MX.sym("warm", nlp.n_w + nlp.n_g + nlp.n_w)
        sol = self.solver(x0=warm[:nlp.n_w], lam_g0=warm[nlp.n_w:nlp.n_w + nlp.n_g],
                          lam_x0=warm[nlp.n_w + nlp.n_g:],
                          p=cs.vertcat(x0, u_prev, preview, p), lbx=nlp.lbx,
                          ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        w = sol["x"]
        stage = nlp.stage_x + nlp.stage_u
        u0 = w[nlp.stage_x:nlp.stage_x + nlp.nc] * nlp.c_nom
        xs = cs.horzcat(*[w[k * stage:k * stage + nlp.nx] for k in range(N + 1)]) * nlp.x_nom
        us = cs.horzcat(*[w[k * stage + nlp.stage_x:k * stage + nlp.stage_x + nlp.nc]
                          for k in range(N)]) * nlp.c_nom
        warm_next = cs.vertcat(w[self._w_shift], sol["lam_g"][self._g_shift],
                               sol["lam_x"][self._w_shift])
        return cs.Function("mpc_step", [x0, u_prev, preview, p, warm],
                           [u0, xs, us, warm_next],
                           ["x0", "u_prev", "preview", "p", "warm"],
                           ["u0", "x_plan", "u_plan", "warm_next"])

    # -- numeric use ------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start (the next solve starts from the current state held)."""
        self._warm: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def solve(self, x0: np.ndarray, u_prev: np.ndarray, previews: Mapping[str, Any],
              references: Mapping[str, Any], params: np.ndarray | None = None) -> MPCSolution:
        """Solve the OCP from state ``x0`` (model order, physical units).

        ``u_prev``: the controls applied before (rate bounds); ``previews``: previewed inputs
        by name (a number: held; or N samples); ``references``: tracked signals by name (a
        number or N + 1 samples); ``params``: model parameters (default: their values).
        """
        nlp = self.nlp
        m = nlp.ocp.model
        x0 = np.asarray(x0, float).ravel()
        u_prev = np.asarray(u_prev, float).ravel()
        if x0.shape != (nlp.nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0: expected {nlp.nx} finite values, got {x0}")
        if u_prev.shape != (nlp.nc,) or not np.all(np.isfinite(u_prev)):
            raise ValueError(f"u_prev: expected {nlp.nc} finite values, got {u_prev}")
        p = m.default_vector("parameter") if params is None else np.asarray(params, float)
        P = nlp.parameter_vector(x0, u_prev, previews, references, p)
        if self._warm is None:
            w0, lam_g0, lam_x0 = (nlp.initial_guess(x0, u_prev), np.zeros(nlp.n_g),
                                  np.zeros(nlp.n_w))
        else:
            w0, lam_g0, lam_x0 = self._warm
            # the shifted guess starts where the plant is
            w0 = w0.copy()
            w0[:nlp.stage_x] = np.concatenate([x0 / nlp.x_nom, u_prev / nlp.c_nom])
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, p=P, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg,
                          lam_g0=lam_g0, lam_x0=lam_x0)
        wall = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.array(sol["x"]).ravel()
        lam_g, lam_x = np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel()
        status = str(stats.get("return_status", stats.get("success", "")))
        success = bool(stats.get("success", False)) or status in (
            "Solve_Succeeded", "Solved_To_Acceptable_Level")
        if self.solver_name == "sqp_rti":  # one iteration by design: success = a QP solved
            success = bool(np.all(np.isfinite(w))) and int(stats.get("iter_count", 0)) >= 1 \
                and status not in ("Non_Regular_Sensitivities",
                                   "Search_Direction_Becomes_Too_Small")
        finite = np.all(np.isfinite(w))
        if finite and (success or self.solver_name != "sqp_rti"):
            # the shifted solution, kept inside the bounds (an RTI iterate from a failed QP is
            # not kept: it would carry the failure into the next sample)
            shifted = np.clip(w[self._w_shift], nlp.lbx, nlp.ubx)
            self._warm = (shifted, lam_g[self._g_shift], lam_x[self._w_shift])
        elif self.solver_name == "sqp_rti":
            self._warm = None
        x_plan, u_plan = nlp.unpack(w) if finite else (np.full((nlp.nx, nlp.ocp.horizon + 1),
                                                               np.nan),
                                                       np.full((nlp.nc, nlp.ocp.horizon),
                                                               np.nan))
        return MPCSolution(u_plan[:, 0].copy(), x_plan, u_plan, bool(success and finite), status,
                           int(stats.get("iter_count", 0)), wall, float(sol["f"]))
