"""Steady-state minimal-loss clamping of both pulleys with Ipopt (issue 12 item 1).

For an operating condition -- torque ``T_in`` [N m] the launch device puts on the primary
shaft, geometric ratio ``i``, primary speed ``w_p`` [rad/s] and ratio rate ``di/dt`` [1/s] --
one NLP chooses the clamping forces ``F_p``, ``F_s`` [N] that

* hold the ratio rate: the variator's free shift law (:func:`cvt_casadi.components.variator.
  shift_law`; the car's law is seed 003's creep-mode law with the CMM thrust ratio
  ``kappa(i, tau)``) equals ``di/dt``; at steady ratio this is the thrust-ratio relation
  ``F_p = kappa F_s``;
* keep a traction margin ``m`` at both pulleys: ``|tau_p|, |tau_s| <= 1/m`` with the torque
  capacities ``2 mu F_j R_p / cos(beta)`` at the rated friction coefficient
  (:func:`~cvt_casadi.components.variator.torque_ratios`; ``margin_kind="capacity"``, the
  default, ``m = 1.1``), or ``|lambda_j| <= lambda_peak(i) / m`` at both pulleys
  (``margin_kind="traction_peak"``, the traction curve's peak of seed 001 Fig. 12;
  ``lambda_p = lambda F_s / F_p``);
* stay inside the cylinders' pressure range ``0 <= p_j <= p_max``
  (:func:`~cvt_casadi.components.hydraulics.pressure_for_force`);

and minimise the power the clamping costs,

``P = P_pump(p_line(p_p, p_s), w_e) + T_p w_p nu + T_loss,p w_p + T_loss,s w_s``:

the pump power at the line pressure (:func:`~cvt_casadi.components.hydraulics.pump_power`,
seed 004 section 3.5.1), the belt slip loss with the slip on the micro-slip branch that the
belt torque needs (:func:`~cvt_casadi.components.variator.micro_slip`, seed 001 eqs. 33-34)
and the variator's torque losses (:func:`~cvt_casadi.components.variator.loss_torques`).  The
belt torque comes from the quasi-static primary balance
(:func:`~cvt_casadi.components.variator.quasi_static_belt_torque`):
``T_p = T_in - T_loss,p - J_up w_s di/dt``.

Assumptions (stated, and measured in notebook 07): the launch device is locked/engaged, so the
pump turns at ``w_e = w_p`` and the upstream inertia is the coupled one; the speeds of the loss
terms are the no-slip ones ``w_s = w_p / i`` (the slip, below 1 % at the margin, enters the
slip loss only).

The NLP is built once with the operating condition as its parameters; :meth:`SteadyClamping.
solve` warm-starts from the last solution, :meth:`SteadyClamping.solve_grid` maps the same
``nlpsol`` over a grid (:mod:`controllers.clamping_map` stores and plots the maps).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi import geometry
from cvt_casadi.components import hydraulics as hyd
from cvt_casadi.components import variator as var
from cvt_casadi.parameters import Parameters, choice, quantity
from cvt_casadi.prediction import upstream_inertia
from cvt_casadi.presets import PassengerCar

from .clamping import ClampingSettings, secondary_force_command
from .pi import primary_radius

#: kinds of traction margin: torque capacity at the rated mu, or the traction curve's peak
MARGIN_KINDS = ("capacity", "traction_peak")
#: NLP parameters, in order
CONDITION = ("torque", "ratio", "primary_speed", "ratio_rate")
FORCE_SCALE = 1e4  # N: the NLP's force unit
#: Ipopt options of a solve warm-started from the last primal-dual solution
WARM_START = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
              "warm_start_bound_frac": 1e-9, "warm_start_slack_bound_push": 1e-9,
              "warm_start_slack_bound_frac": 1e-9, "warm_start_mult_bound_push": 1e-9,
              "mu_init": 1e-6}
POWER_SCALE = 1e2  # W: the NLP's cost unit
PRESSURE_SCALE = 1e6  # Pa


@dataclasses.dataclass(frozen=True)
class OptimalClampingSettings(Parameters):
    """Margin of the minimal-loss clamping."""

    margin: float = quantity("-", low=1.0, high=3.0, low_inclusive=True, default=1.1,
                             description="traction margin m: |tau_j| <= 1/m (issue 12)")
    margin_kind: str = choice(MARGIN_KINDS, default="capacity",
                              description="capacity: tau_j at the rated mu; traction_peak: "
                                          "lambda_j at the traction peak")


def _condition_check(torque: Any, ratio: Any, primary_speed: Any, ratio_rate: Any,
                     params: PassengerCar) -> tuple[np.ndarray, ...]:
    """Broadcast the condition to 1-D arrays; ValueError naming the bad value and the range."""
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, float)) for a in
                                   (torque, ratio, primary_speed, ratio_rate)))
    i_min, i_max = params.variator.ratio_limits
    w_max = params.engine.max_speed
    t_max = params.engine.max_torque * params.torque_converter.stall_torque_ratio
    ranges = {"torque": (-t_max, t_max, "N m"), "ratio": (i_min, i_max, "-"),
              "primary_speed": (1.0, w_max, "rad/s"), "ratio_rate": (-10.0, 10.0, "1/s")}
    for name, values in zip(CONDITION, arrays, strict=True):
        low, high, unit = ranges[name]
        bad = ~np.isfinite(values) | (values < low) | (values > high)
        if np.any(bad):
            value = float(values[bad][0])
            raise ValueError(f"{name} = {value!r} {unit} is out of range: must be finite and "
                             f"in [{low:.4g}, {high:.4g}] {unit}")
    return tuple(a.ravel() for a in arrays)


def _steady_terms(params: PassengerCar, launch: str, settings: OptimalClampingSettings,
                  forces: Any, condition: Any) -> dict[str, Any]:
    """The NLP's expressions of the forces (SX 2-vector) and the condition (SX 4-vector)."""
    v, h = params.variator, params.hydraulics
    f_p, f_s = forces[0], forces[1]
    torque, ratio, w_p, rate = (condition[k] for k in range(4))
    w_s = w_p / ratio
    r_p, r_s = geometry.radii_from_ratio(ratio, v.belt_length, v.center_distance)
    t_p, taus, _, losses, lam = var.quasi_static_belt_torque(
        torque, ratio, w_s, 0.0, f_p, f_s, r_p, r_s, upstream_inertia(params, launch), v, rate)
    nu = var.micro_slip(lam, ratio, v)
    p_p = hyd.pressure_for_force(f_p, h.primary_piston_area,
                                 h.primary_centrifugal_coefficient, w_p)
    p_s = hyd.pressure_for_force(f_s, h.secondary_piston_area,
                                 h.secondary_centrifugal_coefficient, w_s,
                                 h.secondary_spring_force)
    if settings.margin_kind == "capacity":
        margin_p, margin_s = taus[0], taus[1]
    else:
        peak = var.traction_peak(ratio, v)[0]
        margin_p, margin_s = lam * f_s / f_p / peak, lam / peak
    return {
        "pump_power": hyd.pump_power(hyd.line_pressure(p_p, p_s, h), w_p, h),
        "slip_loss": t_p * w_p * nu,
        "torque_loss": losses[0] * w_p + losses[1] * w_s,
        "shift_rate": var.shift_law(ratio, f_p, f_s, taus[1], v, w_p),
        "primary_margin": margin_p, "secondary_margin": margin_s,
        "primary_pressure": p_p, "secondary_pressure": p_s,
        "primary_torque_ratio": taus[0], "secondary_torque_ratio": taus[1],
        "slip": nu, "belt_torque": t_p,
    }


#: outputs of :attr:`SteadyClamping.evaluate` (and fields of :class:`SteadySolution`)
TERMS = ("pump_power", "slip_loss", "torque_loss", "shift_rate", "primary_margin",
         "secondary_margin", "primary_pressure", "secondary_pressure", "primary_torque_ratio",
         "secondary_torque_ratio", "slip", "belt_torque")


@dataclasses.dataclass
class SteadySolution:
    """Minimal-loss forces at a set of operating conditions (arrays of one length).

    ``success``: the solution satisfies every constraint (to
    :attr:`SteadyClamping.FEASIBILITY_TOLERANCE`); False where the margin cannot be met inside
    the pressure range (the force is then Ipopt's last iterate).  Ipopt converges at almost
    every point (4000 of 4000 on the torque-converter map); where it stops at its iteration
    limit on a feasible point (the CMM table's clamped edge at ``tau = 0.78`` is a kink in
    ``kappa``), the point counts as a success with a near-optimal force.

    Parameters
    ----------
    condition : dict of str to numpy.ndarray
        The operating conditions: torque [N m], ratio [-], primary speed [rad/s], shift rate
        [1/s].
    primary_force, secondary_force : numpy.ndarray
        Minimal-loss clamping forces [N].
    terms : dict of str to numpy.ndarray
        Loss terms ``pump_power``, ``slip_loss``, ``torque_loss`` [W].
    success : numpy.ndarray
        Mask [-]: True where every constraint holds.
    iterations : numpy.ndarray, optional
        Ipopt iterations per point [-].
    wall_time : float
        Wall-clock time of the solves [s].
    """

    condition: dict[str, np.ndarray]
    primary_force: np.ndarray
    secondary_force: np.ndarray
    terms: dict[str, np.ndarray]
    success: np.ndarray
    iterations: np.ndarray | None = None
    wall_time: float = 0.0

    @property
    def loss_power(self) -> np.ndarray:
        """Pump + slip + torque-loss power [W]."""
        return self.terms["pump_power"] + self.terms["slip_loss"] + self.terms["torque_loss"]


class SteadyClamping:
    """The steady-state minimal-loss clamping NLP of one car, built once.

    Parameters
    ----------
    params : PassengerCar
        The car (variator, hydraulics, engine and launch-device inertias).
    launch : {"torque_converter", "dry_clutch"}
        Launch device (its inertia turns with the primary when engaged).
    settings : OptimalClampingSettings, optional
        Margin (default: ``|tau_j| <= 1/1.1`` at both pulleys).
    ipopt_options : dict, optional
        Extra Ipopt options.
    """

    def __init__(self, params: PassengerCar, launch: str = "torque_converter",
                 settings: OptimalClampingSettings | None = None,
                 ipopt_options: dict | None = None):
        self.params, self.launch = params, launch
        self.settings = settings or OptimalClampingSettings()
        upstream_inertia(params, launch)  # checks the launch name
        x = cs.SX.sym("forces", 2)
        cond = cs.SX.sym("condition", 4)
        terms = _steady_terms(params, launch, self.settings, x * FORCE_SCALE, cond)
        self.evaluate = cs.Function("steady_clamping_terms", [x, cond],
                                    [cs.vertcat(*(terms[k] for k in TERMS))],
                                    ["forces_scaled", "condition"], ["terms"])
        cost = (terms["pump_power"] + terms["slip_loss"] + terms["torque_loss"]) / POWER_SCALE
        g = cs.vertcat(terms["shift_rate"] - cond[3], terms["primary_margin"],
                       terms["secondary_margin"], terms["primary_pressure"] / PRESSURE_SCALE,
                       terms["secondary_pressure"] / PRESSURE_SCALE)
        limit = 1.0 / self.settings.margin
        p_max = params.hydraulics.max_pressure / PRESSURE_SCALE
        self.lbg = np.array([0.0, -limit, -limit, 0.0, 0.0])
        self.ubg = np.array([0.0, limit, limit, p_max, p_max])
        options = {"print_time": False,
                   "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-9,
                             "acceptable_tol": 1e-6, "max_iter": 200,
                             "nlp_scaling_method": "none", **(ipopt_options or {})}}
        nlp = {"x": x, "p": cond, "f": cost, "g": g}
        self.solver = cs.nlpsol("steady_clamping", "ipopt", nlp, options)
        warm = {**options, "ipopt": {**options["ipopt"], **WARM_START}}
        self._warm_solver = cs.nlpsol("steady_clamping_warm", "ipopt", nlp, warm)
        self._last: dict[str, np.ndarray] | None = None

    # -- guesses and checks --------------------------------------------------------------
    def guess(self, torque: Any, ratio: Any, primary_speed: Any,
              ratio_rate: Any = 0.0) -> np.ndarray:
        """Starting forces ``(2, n)`` [N]: the margin law without floors (the safety-factor
        formula with ``S_f = m``), at least the zero-pressure forces."""
        t, i, w, _ = _condition_check(torque, ratio, primary_speed, ratio_rate, self.params)
        return self._margin_law(t, i, w)

    def _margin_law(self, t: np.ndarray, i: np.ndarray, w: np.ndarray,
                    settings: ClampingSettings | None = None) -> np.ndarray:
        v = self.params.variator
        law = settings or ClampingSettings(safety_factor=self.settings.margin, min_force=0.0)
        r_p = primary_radius(i, v)
        f_req = var.clamping_force_for_torque(t, r_p, law.safety_factor, v, law.torque_width)
        tau = np.sign(t) / law.safety_factor  # at the margin (the CMM table clamps its range)
        kappa = np.asarray(var.thrust_ratio(i, tau, v), float)
        f_s = np.asarray(secondary_force_command(t, r_p, v, law, kappa), float)
        f_s = np.maximum.reduce([f_s, self._zero_pressure_floor(i, w, kappa), f_req]) * 1.001
        return np.vstack([kappa * f_s, f_s])

    def safety_factor_forces(self, torque: Any, ratio: Any, primary_speed: Any,
                             settings: ClampingSettings | None = None) -> np.ndarray:
        """Forces ``(2, n)`` [N] of the safety-factor law (:mod:`controllers.clamping`,
        default ``S_f = 1.3`` with its 4 kN floor) at steady ratio (``F_p = kappa F_s``),
        raised where needed to the zero-pressure floor (:meth:`_zero_pressure_floor`)."""
        t, i, w, _ = _condition_check(torque, ratio, primary_speed, 0.0, self.params)
        law = settings or ClampingSettings()
        v = self.params.variator
        r_p = primary_radius(i, v)
        f_s = np.asarray(secondary_force_command(t, r_p, v, law, 1.0), float)
        for _ in range(20):  # fixed point of kappa(i, tau(F_s)) and F_s(min(1, kappa))
            tau = t / np.asarray(var.torque_capacity(f_s, r_p, v), float)
            kappa = np.asarray(var.thrust_ratio(i, tau, v), float)
            f_s = np.maximum(np.asarray(secondary_force_command(t, r_p, v, law, kappa), float),
                             self._zero_pressure_floor(i, w, kappa))
        return np.vstack([kappa * f_s, f_s])

    def _zero_pressure_floor(self, i: np.ndarray, w: np.ndarray, kappa: np.ndarray
                             ) -> np.ndarray:
        """Least secondary force that holds a steady ratio with both pressures >= 0 [N]: the
        secondary's own zero-pressure force (spring + centrifugal) and the primary's
        centrifugal force over ``kappa`` (``F_p = kappa F_s`` cannot be below what the
        primary cylinder gives at zero pressure; the closed loop's downshift assist raises
        the secondary the same way)."""
        h = self.params.hydraulics
        f_s_zero = hyd.clamping_force(0.0, h.secondary_piston_area,
                                      h.secondary_centrifugal_coefficient, w / i,
                                      h.secondary_spring_force)
        f_p_zero = hyd.clamping_force(0.0, h.primary_piston_area,
                                      h.primary_centrifugal_coefficient, w)
        return np.maximum(f_s_zero, f_p_zero / kappa)

    def terms_at(self, forces: np.ndarray, torque: Any, ratio: Any, primary_speed: Any,
                 ratio_rate: Any = 0.0) -> dict[str, np.ndarray]:
        """The NLP's terms (:data:`TERMS`) at given forces ``(2, n)`` [N]."""
        cond = np.vstack(_condition_check(torque, ratio, primary_speed, ratio_rate,
                                          self.params))
        forces = np.asarray(forces, float).reshape(2, -1)
        out = np.asarray(self.evaluate.map(cond.shape[1])(forces / FORCE_SCALE, cond))
        return dict(zip(TERMS, out, strict=True))

    # -- solves --------------------------------------------------------------------------
    def solve(self, torque: float, ratio: float, primary_speed: float,
              ratio_rate: float = 0.0, warm: np.ndarray | None = None) -> SteadySolution:
        """One solve: from ``warm`` (forces [N]) if given, else warm-started from the last
        successful solution (primal and dual, Ipopt's warm-start options :data:`WARM_START`),
        else from :meth:`guess`."""
        cond = np.vstack(_condition_check(torque, ratio, primary_speed, ratio_rate,
                                          self.params))
        if cond.shape[1] != 1:
            raise ValueError("solve takes one operating condition; use solve_grid for many")
        solver, start = self.solver, {}
        if warm is not None:
            start["x0"] = np.asarray(warm, float).reshape(2) / FORCE_SCALE
        elif self._last is not None:
            solver, start = self._warm_solver, self._last
        else:
            start["x0"] = self._margin_law(*cond[:3]).ravel() / FORCE_SCALE
        tic = time.perf_counter()
        sol = solver(**start, p=cond, lbg=self.lbg, ubg=self.ubg)
        wall = time.perf_counter() - tic
        stats = solver.stats()
        x = np.asarray(sol["x"]).ravel() * FORCE_SCALE
        ok = bool(self._feasible(np.asarray(sol["g"]))[0]) and bool(np.all(np.isfinite(x)))
        if ok:
            self._last = {"x0": np.asarray(sol["x"]), "lam_x0": np.asarray(sol["lam_x"]),
                          "lam_g0": np.asarray(sol["lam_g"])}
        return self._solution(x.reshape(2, 1), cond, np.array([ok]),
                              np.array([stats["iter_count"]]), wall)

    def solve_grid(self, torque: Any, ratio: Any, primary_speed: Any, ratio_rate: Any = 0.0,
                   parallelization: str = "serial") -> SteadySolution:
        """Solve at every (broadcast) condition with one mapped ``nlpsol`` call, each point
        started from :meth:`guess`; ``success`` from the constraint residuals (a point that
        fails is solved once more on its own, from the safety-factor forces)."""
        cond = np.vstack(_condition_check(torque, ratio, primary_speed, ratio_rate,
                                          self.params))
        n = cond.shape[1]
        start = self._margin_law(*cond[:3])
        mapped = self.solver.map(n, parallelization)
        tic = time.perf_counter()
        sol = mapped(x0=start / FORCE_SCALE, p=cond, lbg=np.tile(self.lbg, (n, 1)).T,
                     ubg=np.tile(self.ubg, (n, 1)).T)
        wall = time.perf_counter() - tic
        x = np.asarray(sol["x"]) * FORCE_SCALE
        g = np.asarray(sol["g"])
        ok = self._feasible(g) & np.all(np.isfinite(x), axis=0)
        for k in np.flatnonzero(~ok):  # retry from the safety-factor forces, one by one
            retry = self.solve(*cond[:, k], warm=self.safety_factor_forces(*cond[:3, k]))
            wall += retry.wall_time
            if retry.success[0]:
                x[:, k] = retry.primary_force[0], retry.secondary_force[0]
                ok[k] = True
        return self._solution(x, cond, ok, None, wall)

    #: feasibility tolerances of the constraints: shift rate [1/s], margins [-], pressures
    #: [MPa]
    FEASIBILITY_TOLERANCE = np.array([1e-3, 1e-6, 1e-6, 1e-6, 1e-6])

    def _feasible(self, g: np.ndarray) -> np.ndarray:
        tol = self.FEASIBILITY_TOLERANCE[:, None]
        return np.all((g >= self.lbg[:, None] - tol) & (g <= self.ubg[:, None] + tol), axis=0)

    def _solution(self, x: np.ndarray, cond: np.ndarray, success: np.ndarray,
                  iterations: np.ndarray | None, wall: float) -> SteadySolution:
        terms = self.terms_at(x, *cond)
        return SteadySolution(dict(zip(CONDITION, cond, strict=True)), x[0], x[1], terms,
                              success, iterations, wall)
