"""Forward sensitivities of a simulated :class:`~cvt_casadi.model.Model` w.r.t. its parameters.

``d(value at the final time)/d(parameter)`` of chosen states and outputs, through the
integrator derivatives of CasADi (CVODES / IDAS forward sensitivities: the derivative of an
integrator call in the directions of the chosen parameters is one call of an augmented
integrator that carries the state sensitivities ``S = dx/dp`` with the states).

A run follows the simulation's input plan (:class:`~cvt_casadi.simulation.inputs.Plan`):
piecewise-linear inputs on the grid of output times and input breakpoints, restarts at the
steps of held inputs.  The grid is integrated in chunks of whole grid intervals; each chunk
starts from the state and the sensitivity where the previous one ended (the sensitivity
carries over, nothing is differenced).  Events are located by a plain
:class:`~cvt_casadi.simulation.Simulator` run first (its event log gives the times); at
each event the sensitivity jumps by the standard formula for a state reset at a
state-dependent time,

    tau_p = -(g_x S + g_p) / (g_x f + g_u du/dt),
    S+    = R_x (S + f- tau_p) + R_p - f+ tau_p,

with the indicator ``g``, the reset ``R`` and the right-hand side ``f`` before (``f-``) and
after (``f+``) the event.

The model core knows no physics: this module works on any Model.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from ._threading import serialized
from .model import Model
from .results import SimResult, SimulationError, solver_reason
from .simulation.inputs import Plan, check_max_num_steps, check_tolerance
from .simulation.integrators import AlgebraicSolver, IntegratorBank, integrator_options
from .simulation.simulator import Simulator

__all__ = ["Sensitivities", "SensitivityAnalysis", "crossing_sensitivities",
           "final_sensitivities", "tie_parameters", "with_integrands"]

#: Grid intervals per integrator call of the sensitivity pass (power-of-two pieces of a
#: stretch between events, so uniform grids share a few integrators).
CHUNK_MAX = 64
#: Sensitivity functions kept per analysis (least recently used evicted first).
CACHE_SIZE = 32
#: An event whose indicator changes slower than this [1/s, relative to the indicator's
#: sensitivity] is grazing: its time has no derivative.
GRAZING = 1e-12


@dataclasses.dataclass
class Sensitivities:
    """Values and parameter Jacobian of chosen signals at the final time of a run.

    Attributes
    ----------
    parameters : tuple of str
        Model parameters differentiated with respect to (Jacobian columns).
    outputs : tuple of str
        Signals (states, algebraic variables or outputs) differentiated (Jacobian rows).
    time : float
        Final time [s].
    values : numpy.ndarray
        ``(n_outputs [SI],)`` values at the final time, in the signals' units.
    jacobian : numpy.ndarray
        ``(n_outputs, n_parameters)``: ``d values[i] / d parameters[j]`` [SI] (unit of the output
        per unit of the parameter).
    result : SimResult
        The plain simulation of the run (event times come from it).
    grid_time, grid_values, grid_jacobian : numpy.ndarray or None
        With ``on_grid=True``: the output times ``(n_t,)`` [s], the values
        ``(n_t, n_outputs)`` [SI] and the Jacobians ``(n_t, n_outputs, n_parameters)`` [SI]
        there.
    stats : dict
        ``sensitivity_calls`` (augmented integrator calls), ``events`` (jumps applied),
        ``simulation_s`` and ``sensitivity_s`` (wall times [s]).
    """

    parameters: tuple[str, ...]
    outputs: tuple[str, ...]
    time: float
    values: np.ndarray
    jacobian: np.ndarray
    result: SimResult
    grid_time: np.ndarray | None = None
    grid_values: np.ndarray | None = None
    grid_jacobian: np.ndarray | None = None
    stats: dict = dataclasses.field(default_factory=dict)

    def value(self, name: str) -> float:
        """Final value of signal ``name``."""
        return float(self.values[self._row(name)])

    def gradient(self, name: str) -> dict[str, float]:
        """``{parameter: d name / d parameter}`` at the final time."""
        row = self.jacobian[self._row(name)]
        return dict(zip(self.parameters, map(float, row), strict=True))

    def _row(self, name: str) -> int:
        if name not in self.outputs:
            raise KeyError(f"sensitivities hold no signal '{name}'; signals: "
                           f"{list(self.outputs)}")
        return self.outputs.index(name)


class SensitivityAnalysis:
    """Forward sensitivities of one model w.r.t. chosen parameters; integrators built once.

    Parameters
    ----------
    model : Model
        Any model (ODE: CVODES; DAE: IDAS, without events).
    parameters : sequence of str
        Names of model parameters to differentiate with respect to.
    rtol, atol : float
        Tolerances of the simulation and of the sensitivity pass [-] (``atol`` on states scaled
        by their nominals, as :func:`cvt_casadi.simulate`); the sensitivities are in the
        error test (``fsens_err_con``).
    max_num_steps : int
        Maximum internal steps per integrator output interval.
    options : mapping, optional
        Extra ``casadi.integrator`` options.
    event_sample_step : float
        Event sampling step of the plain simulation [s] (see
        :class:`~cvt_casadi.simulation.Simulator`).
    """

    def __init__(self, model: Model, parameters: Sequence[str], *, rtol: float = 1e-8,
                 atol: float = 1e-8, max_num_steps: int = 100_000,
                 options: Mapping[str, Any] | None = None, event_sample_step: float = 1.0):
        if not isinstance(model, Model):
            raise TypeError(f"model must be a cvt_casadi Model; got {type(model).__name__}")
        self.model = model
        self.parameters = _check_names(model, parameters)
        self._sel = [model.index(n, "parameter") for n in self.parameters]
        rtol, atol = check_tolerance("rtol", rtol), check_tolerance("atol", atol)
        max_num_steps = check_max_num_steps(max_num_steps)
        self.solver = "idas" if model.is_dae else "cvodes"
        extra = {"fsens_err_con": True, **dict(options or {})}
        self.simulator = Simulator(model, rtol=rtol, atol=atol, max_num_steps=max_num_steps,
                                   options=options, event_sample_step=event_sample_step)
        opts = integrator_options(self.solver, rtol, atol, max_num_steps, extra)
        self._bank = IntegratorBank(model, self.solver, opts)
        self._algebraics = AlgebraicSolver(model)
        self._x_nom = model.nominal_vector("state")
        self._z_nom = model.nominal_vector("algebraic")
        self._functions: OrderedDict[bytes, cs.Function] = OrderedDict()
        self._interval: cs.Function | None = None
        self._jumps: dict[int, cs.Function] = {}
        self._signal_functions: dict[tuple, cs.Function] = {}

    # -- public ---------------------------------------------------------------------------
    @serialized
    def run(self, t: Any, inputs: Mapping[str, Any] | None = None, *,
            outputs: Sequence[str], x0: Mapping[str, float] | Sequence[float] | None = None,
            z0: Mapping[str, float] | None = None, params: Mapping[str, float] | None = None,
            on_grid: bool = False) -> Sensitivities:
        """Simulate on ``t`` and return the sensitivities of ``outputs`` at ``t[-1]``.

        Parameters
        ----------
        t : array_like
            Output times [s] (as :func:`cvt_casadi.simulate`).
        inputs : mapping, optional
            Inputs by name (as :func:`cvt_casadi.simulate`).
        outputs : sequence of str
            States, algebraic variables or outputs of the model.
        x0, z0, params : mapping, optional
            Initial states, algebraic guesses and parameter values (as
            :func:`cvt_casadi.simulate`); the initial states do not depend on the
            parameters.
        on_grid : bool
            Also return values and Jacobians at every output time.

        Returns
        -------
        Sensitivities

        Raises
        ------
        ValueError, KeyError
            Bad input (before any solver runs).
        SimulationError
            The simulation or the sensitivity pass failed (when, where, why; the result up
            to the failure is in ``.partial``).
        NotImplementedError
            A terminal event ended the run, or an event fired in a DAE model.
        """
        import time as _time

        model = self.model
        names = _check_signal_names(model, outputs)
        plan = Plan(model, t, inputs, x0, z0, params)
        start = _time.perf_counter()
        res = self.simulator.run(t, inputs, x0, z0, params)
        simulated = _time.perf_counter() - start
        if res.termination is not None:
            raise NotImplementedError(
                f"model '{model.name}': the run was ended at t = {res.termination['time']:.9g} "
                f"s by the terminal event '{res.termination['name']}'; sensitivities of "
                "terminated runs are not supported")
        events = [(float(e["time"]), model.names_of_events.index(e["name"]))
                  for e in res.events]
        if events and model.is_dae:
            raise NotImplementedError(
                f"model '{model.name}' has algebraic variables and {len(events)} event(s) "
                "fired: event sensitivities of DAE models are not supported")
        start = _time.perf_counter()
        X, S, calls = self._pass(plan, events, res)
        elapsed = _time.perf_counter() - start
        last = plan.knots.size - 1
        fn = self._signal_function(names)
        z_last = self._z_at(plan, X[:, last], last)
        values, jac = (np.array(v) for v in fn(X[:, last], z_last,
                                               plan.input_values[:, last], plan.p, S[last]))
        out = Sensitivities(self.parameters, names, float(plan.knots[last]), values.ravel(),
                            jac.reshape(len(names), len(self.parameters)), res,
                            stats={"sensitivity_calls": calls, "events": len(events),
                                   "simulation_s": simulated, "sensitivity_s": elapsed})
        if on_grid:
            idx = plan.output_index
            n, npar = idx.size, len(self.parameters)
            Z = (np.column_stack([self._z_at(plan, X[:, k], k) for k in idx]) if model.nz
                 else np.zeros((0, n)))
            vals, jacs = fn.map(n)(X[:, idx], Z, plan.input_values[:, idx],
                                   np.repeat(plan.p[:, None], n, axis=1),
                                   np.hstack(list(S[idx])))
            out.grid_time = plan.t.copy()
            out.grid_values = np.array(vals).T
            out.grid_jacobian = np.array(jacs).reshape(len(names), n, npar).transpose(1, 0, 2)
        return out

    # -- the pass -------------------------------------------------------------------------
    def _pass(self, plan: Plan, events: list[tuple[float, int]], res: SimResult
              ) -> tuple[np.ndarray, np.ndarray, int]:
        """States ``(nx, nk)`` and sensitivities ``(nk, nx, n_par)`` at every knot."""
        model, knots = self.model, plan.knots
        nk, npar = knots.size, len(self.parameters)
        X = np.zeros((model.nx, nk))
        S = np.zeros((nk, model.nx, npar))
        X[:, 0] = plan.x0
        pending = list(events)
        calls = 0
        for i0, i1 in plan.segments:
            k = i0
            while k < i1:
                # whole intervals up to the one holding the next event (or the segment end)
                stop = i1
                if pending and pending[0][0] < knots[i1]:
                    stop = min(i1, plan.interval_of(pending[0][0]))
                while k < stop:
                    n = _chunk(stop - k)
                    while True:  # a failing call is tried again on half the intervals
                        calls += 1
                        try:
                            self._grid_chunk(plan, X, S, k, k + n, res)
                            break
                        except SimulationError:
                            if n == 1:
                                raise
                            n //= 2
                    k += n
                if k == i1:
                    break
                # interval k holds events: integrate piecewise through them
                x, s_mat, t_a = X[:, k], S[k], float(knots[k])
                while pending and pending[0][0] < knots[k + 1]:
                    tau, index = pending.pop(0)
                    if tau > t_a:
                        x, s_mat = self._piece(plan, k, t_a, tau, x, s_mat, res)
                        calls += 1
                    x, s_mat = self._jump(plan, k, tau, index, x, s_mat)
                    t_a = max(t_a, tau)
                if knots[k + 1] > t_a:
                    x, s_mat = self._piece(plan, k, t_a, float(knots[k + 1]), x, s_mat, res)
                    calls += 1
                X[:, k + 1], S[k + 1] = x, s_mat
                k += 1
        return X, S, calls

    def _grid_chunk(self, plan: Plan, X: np.ndarray, S: np.ndarray, k0: int, k1: int,
                    res: SimResult) -> None:
        """Integrate knots ``k0..k1`` in one augmented grid-integrator call."""
        grid = plan.knots[k0:k1 + 1]
        fn = self._grid_function(grid - grid[0])
        controls = plan.controls[:, k0:k1 + 1].copy()
        controls[:, 0] = controls[:, 1]
        n, npar = grid.size, len(self.parameters)
        z0 = self._z_at(plan, X[:, k0], k0)
        try:
            xf, dxf = fn(X[:, k0] / self._x_nom, z0 / self._z_nom if z0.size else z0,
                         S[k0] / self._x_nom[:, None], np.append(plan.p, grid[0]), controls)
        except RuntimeError as err:
            raise self._failure(plan, k0, k1, err, X[:, k0], res) from None
        xs = np.array(xf).reshape(-1, n) * self._x_nom[:, None]
        # dxf: (nx n) x npar, rows the column-major vec of the nx x n grid states
        ds = np.array(dxf).reshape(n, self.model.nx, npar)
        X[:, k0 + 1:k1 + 1] = xs[:, 1:]
        S[k0 + 1:k1 + 1] = ds[1:] * self._x_nom[None, :, None]
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ds))):
            raise self._failure(plan, k0, k1, RuntimeError("non-finite values"), X[:, k0], res)

    def _piece(self, plan: Plan, k: int, t_a: float, t_b: float, x: np.ndarray,
               s_mat: np.ndarray, res: SimResult) -> tuple[np.ndarray, np.ndarray]:
        """Integrate from ``t_a`` to ``t_b`` inside grid interval ``k`` (interval integrator)."""
        fn = self._interval_function()
        z0 = self._z_at(plan, x, k, t_a)
        try:
            xf, dxf = fn(x / self._x_nom, z0 / self._z_nom if z0.size else z0,
                         s_mat / self._x_nom[:, None], np.concatenate([plan.p, [t_a, t_b - t_a]]),
                         plan.controls[:, k + 1])
        except RuntimeError as err:
            raise self._failure(plan, k, k + 1, err, x, res, (t_a, t_b)) from None
        x_end = np.array(xf).ravel() * self._x_nom
        s_end = np.array(dxf).reshape(self.model.nx, -1) * self._x_nom[:, None]
        if not (np.all(np.isfinite(x_end)) and np.all(np.isfinite(s_end))):
            raise self._failure(plan, k, k + 1, RuntimeError("non-finite values"), x, res,
                                (t_a, t_b))
        return x_end, s_end

    def _jump(self, plan: Plan, k: int, tau: float, index: int, x: np.ndarray,
              s_mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """State and sensitivity just after event ``index`` at ``tau``."""
        nu = self.model.nu
        ctrl = plan.controls[:, k + 1]
        u = ctrl[:nu] + ctrl[nu:] * tau
        x_after, s_after, rate = self._jump_function(index)(x, u, ctrl[nu:], plan.p, s_mat)
        rate = float(rate)
        if not (math.isfinite(rate) and abs(rate) > GRAZING):
            name = self.model.names_of_events[index]
            raise SimulationError(
                f"model '{self.model.name}': event '{name}' at t = {tau:.9g} s grazes (its "
                f"indicator's rate of change is {rate:.3g} 1/s): the event time has no "
                "derivative, so the sensitivities do not exist there",
                time=tau, state=dict(zip(self.model.names("state"), map(float, x),
                                         strict=True)),
                solver_message="grazing event", partial=None)
        return np.array(x_after).ravel(), np.array(s_after)

    def _z_at(self, plan: Plan, x: np.ndarray, k: int, time: float | None = None
              ) -> np.ndarray:
        if not self.model.nz:
            return np.zeros(0)
        u = plan.input_values[:, k] if time is None else plan.inputs_at(k, time)
        return self._algebraics(x, u, plan.p, plan.z_guess)

    # -- Functions (built once) -------------------------------------------------------------
    def _seeded(self, integ: cs.Function, n_p: int, columns: int) -> cs.Function:
        """``(xs0, zs0, S0, p, u) -> (xf, dxf)``: the integrator and its derivative in the
        directions ``(S0, e_j)`` (one augmented integrator call)."""
        model, npar = self.model, len(self.parameters)
        sym = cs.MX
        xs0, zs0 = sym.sym("xs0", model.nx), sym.sym("zs0", model.nz)
        s0 = sym.sym("S0", model.nx, npar)
        p = sym.sym("p", n_p)
        u = sym.sym("u", 2 * model.nu, columns)
        sol = integ(x0=xs0, z0=zs0, p=p, u=u)
        seed_p = np.zeros((n_p, npar))
        for j, i in enumerate(self._sel):
            seed_p[i, j] = 1.0
        xf = sol["xf"]
        dxf = cs.jtimes(cs.vec(xf), cs.vertcat(xs0, p), cs.vertcat(s0, cs.DM(seed_p)))
        return cs.Function(f"{integ.name()}_sens", [xs0, zs0, s0, p, u], [xf, dxf],
                           ["xs0", "zs0", "S0", "p", "u"], ["xf", "dxf"])

    def _grid_function(self, relative: np.ndarray) -> cs.Function:
        key = np.round(relative, 12).tobytes()
        fn = self._functions.pop(key, None)
        if fn is None:
            if len(self._functions) >= CACHE_SIZE:
                self._functions.popitem(last=False)
            fn = self._seeded(self._bank.grid(relative), self.model.np + 1, relative.size)
        self._functions[key] = fn
        return fn

    def _interval_function(self) -> cs.Function:
        if self._interval is None:
            self._interval = self._seeded(self._bank.interval(), self.model.np + 2, 1)
        return self._interval

    def _jump_function(self, index: int) -> cs.Function:
        """``(x, u, du/dt, p, S) -> (x+, S+, dg/dt)`` of event ``index`` (ODE models)."""
        if index not in self._jumps:
            model = self.model
            sym = model.symbol_class
            x, u = sym.sym("x", model.nx), sym.sym("u", model.nu)
            du, p = sym.sym("du", model.nu), sym.sym("p", model.np)
            s_mat = sym.sym("S", model.nx, len(self.parameters))
            z = sym(0, 1)
            f_before = model.dae_function(x, z, u, p)[0]
            g = model.event_function(x, z, u, p)[index]
            after = model.reset_functions[index](x, z, u, p)
            f_after = model.dae_function(after, z, u, p)[0]
            g_p = cs.jacobian(g, p)[:, self._sel]
            rate = cs.jtimes(g, x, f_before) + cs.jtimes(g, u, du)
            tau_p = -(cs.mtimes(cs.jacobian(g, x), s_mat) + g_p) / rate
            r_p = cs.jacobian(after, p)[:, self._sel]
            s_after = (cs.mtimes(cs.jacobian(after, x), s_mat + cs.mtimes(f_before, tau_p))
                       + r_p - cs.mtimes(f_after, tau_p))
            self._jumps[index] = cs.Function(
                f"{model.name}_jump_{model.names_of_events[index]}", [x, u, du, p, s_mat],
                [after, s_after, rate], ["x", "u", "du", "p", "S"], ["x_after", "S_after",
                                                                   "rate"])
        return self._jumps[index]

    def _signal_function(self, names: tuple[str, ...]) -> cs.Function:
        """``(x, z, u, p, S) -> (values, d values / d parameters)`` of signals ``names``."""
        if names not in self._signal_functions:
            model = self.model
            sym = model.symbol_class
            x, z = sym.sym("x", model.nx), sym.sym("z", model.nz)
            u, p = sym.sym("u", model.nu), sym.sym("p", model.np)
            s_mat = sym.sym("S", model.nx, len(self.parameters))
            y = model.output_function(x, z, u, p)
            groups = {"state": x, "algebraic": z, "output": y}
            values = cs.vertcat(*[groups[model.signal(n).kind][model.index(n)]
                                  for n in names])
            d_x = cs.mtimes(cs.jacobian(values, x), s_mat) + cs.jacobian(values, p)[:, self._sel]
            if model.nz:  # dz/dp from the algebraic equations (implicit function theorem)
                alg = model.dae_function(x, z, u, p)[1]
                a_z = cs.jacobian(alg, z)
                s_z = -cs.solve(a_z, cs.mtimes(cs.jacobian(alg, x), s_mat)
                                + cs.jacobian(alg, p)[:, self._sel])
                d_x = d_x + cs.mtimes(cs.jacobian(values, z), s_z)
            self._signal_functions[names] = cs.Function(
                f"{model.name}_signal_sensitivities", [x, z, u, p, s_mat], [values, d_x],
                ["x", "z", "u", "p", "S"], ["values", "jacobian"])
        return self._signal_functions[names]

    # -- errors ---------------------------------------------------------------------------
    def _failure(self, plan: Plan, k0: int, k1: int, err: RuntimeError, x: np.ndarray,
                 res: SimResult, span: tuple[float, float] | None = None) -> SimulationError:
        model = self.model
        t_a, t_b = span or (float(plan.knots[k0]), float(plan.knots[k1]))
        state = dict(zip(model.names("state"), map(float, x), strict=True))
        state_txt = ", ".join(f"{n} = {v:.6g}" for n, v in state.items())
        return SimulationError(
            f"sensitivity pass of '{model.name}' ({self.solver}, forward sensitivities of "
            f"{list(self.parameters)}) failed between t = {t_a:.9g} s and t = {t_b:.9g} s: "
            f"{solver_reason(str(err))}. The sensitivities were computed up to "
            f"t = {t_a:.9g} s; state there: {state_txt}. The simulation up to that time is "
            "in .partial",
            time=t_a, state=state, solver_message=str(err), partial=res.until(t_a))


def _chunk(n: int) -> int:
    """Largest power of two ``<= min(n, CHUNK_MAX)`` (few distinct grids)."""
    n = min(n, CHUNK_MAX)
    return 1 << (n.bit_length() - 1)


def _check_names(model: Model, parameters: Sequence[str]) -> tuple[str, ...]:
    if isinstance(parameters, str):
        parameters = [parameters]
    names = tuple(parameters)
    valid = model.names("parameter")
    if not names:
        raise ValueError(f"parameters = [] is not allowed: name at least one parameter of "
                         f"model '{model.name}'; parameters: {valid}")
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise KeyError(f"model '{model.name}' has no parameter(s) {unknown}; parameters: "
                       f"{valid}")
    if len(set(names)) != len(names):
        raise ValueError(f"parameters = {list(names)} names a parameter twice")
    return names


def _check_signal_names(model: Model, outputs: Sequence[str]) -> tuple[str, ...]:
    if isinstance(outputs, str):
        outputs = [outputs]
    names = tuple(outputs)
    valid = [n for n, s in model.signals.items()
             if s.kind in ("state", "algebraic", "output")]
    if not names:
        raise ValueError(f"outputs = [] is not allowed: name at least one state or output of "
                         f"model '{model.name}'")
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise KeyError(f"model '{model.name}' has no state, algebraic variable or output "
                       f"{unknown}; valid names: {sorted(valid)}")
    return names


_ANALYSES: OrderedDict[tuple, SensitivityAnalysis] = OrderedDict()


def _analysis(model: Model, parameters: Sequence[str], **kwargs: Any) -> SensitivityAnalysis:
    names = _check_names(model, parameters)
    key = (id(model), names, repr(sorted((k, repr(v)) for k, v in kwargs.items())))
    analysis = _ANALYSES.pop(key, None)
    if analysis is None or analysis.model is not model:
        analysis = SensitivityAnalysis(model, names, **kwargs)
        while len(_ANALYSES) >= 8:
            _ANALYSES.popitem(last=False)
    _ANALYSES[key] = analysis
    return analysis


def final_sensitivities(model: Model, t: Any, inputs: Mapping[str, Any] | None = None, *,
                        parameters: Sequence[str], outputs: Sequence[str],
                        x0: Mapping[str, float] | Sequence[float] | None = None,
                        z0: Mapping[str, float] | None = None,
                        params: Mapping[str, float] | None = None, rtol: float = 1e-8,
                        atol: float = 1e-8, on_grid: bool = False,
                        max_num_steps: int = 100_000,
                        options: Mapping[str, Any] | None = None) -> Sensitivities:
    """Values and parameter Jacobian of ``outputs`` at ``t[-1]`` of a simulation.

    Parameters
    ----------
    model : Model
        Any model.
    t : array_like
        Output times [s] (as :func:`cvt_casadi.simulate`).
    inputs : mapping, optional
        Inputs by name (numbers, arrays on ``t``, ``(times, values[, interpolation])``
        tuples or TimeSeries), as :func:`cvt_casadi.simulate`.
    parameters : sequence of str
        Model parameters to differentiate with respect to; an unknown name raises
        ``KeyError`` listing the model's parameters.
    outputs : sequence of str
        States, algebraic variables or outputs to differentiate (e.g. integral states).
    x0, z0, params : mapping, optional
        Initial states [SI], algebraic guesses, parameter values.
    rtol, atol : float
        Integrator tolerances [-] (``atol`` on nominal-scaled states).
    on_grid : bool
        Also return values and Jacobians at every output time.
    max_num_steps : int
        Maximum internal steps per output interval.
    options : mapping, optional
        Extra ``casadi.integrator`` options.

    Returns
    -------
    Sensitivities
        ``values`` and ``jacobian`` (rows ``outputs``, columns ``parameters``).

    Examples
    --------
    >>> s = final_sensitivities(model, t, inputs, parameters=["vehicle.mass"],
    ...                         outputs=["fuel_mass"])                    # doctest: +SKIP
    >>> s.gradient("fuel_mass")["vehicle.mass"]                            # doctest: +SKIP
    """
    analysis = _analysis(model, parameters, rtol=rtol, atol=atol, max_num_steps=max_num_steps,
                         options=dict(options or {}))
    return analysis.run(t, inputs, outputs=outputs, x0=x0, z0=z0, params=params,
                        on_grid=on_grid)


def crossing_sensitivities(analysis: SensitivityAnalysis, t: Any,
                           inputs: Mapping[str, Any] | None = None, *, signal: str,
                           level: float, x0: Mapping[str, float] | None = None,
                           params: Mapping[str, float] | None = None, tol: float = 1e-9,
                           max_iter: int = 20) -> dict[str, Any]:
    """First time ``signal`` rises through ``level``, and its parameter gradient.

    The crossing is bracketed on the output grid ``t`` of a plain simulation, refined by
    Newton's method on ``signal(t_c) = level`` (each step a simulation ending at the new
    ``t_c``), and differentiated by the implicit function theorem at the crossing:
    ``d t_c / d p = -(d signal / d p)(t_c) / (d signal / d t)(t_c)``.

    Parameters
    ----------
    analysis : SensitivityAnalysis
        The model and parameters.
    t : array_like
        Output grid [s] on which the crossing is first bracketed.
    inputs : mapping, optional
        Inputs by name.
    signal : str
        A state, algebraic variable or output.
    level : float
        Crossing level [SI] (in the unit of ``signal``).
    x0, params : mapping, optional
        Initial states and parameter values.
    tol : float
        Newton stops when the step is below ``tol`` [s].
    max_iter : int
        Newton iterations at most.

    Returns
    -------
    dict
        ``time`` [s], ``gradient`` (``{parameter: d time / d parameter}``), ``rate``
        (``d signal / d t`` at the crossing), ``iterations`` (Newton steps) and
        ``sensitivities`` (the :class:`Sensitivities` at the crossing).

    Raises
    ------
    ValueError
        ``signal`` does not reach ``level`` within ``t`` (names the largest value reached).
    """
    model = analysis.model
    _check_signal_names(model, [signal])
    grid = analysis.simulator.run(t, inputs, x0, None, params)
    values = grid[signal]
    above = np.nonzero(values >= level)[0]
    if above.size == 0 or above[0] == 0:
        where = ("already at the start" if above.size else
                 f"the largest value reached is {np.max(values):.6g}")
        raise ValueError(f"signal '{signal}' does not rise through level = {level!r} "
                         f"[{model.signal(signal).unit}] within t = [{grid.t[0]:g}, "
                         f"{grid.t[-1]:g}] s: {where}")
    j = int(above[0])
    t_lo, t_hi = float(grid.t[j - 1]), float(grid.t[j])
    t_c = t_lo + (level - values[j - 1]) * (t_hi - t_lo) / (values[j] - values[j - 1])
    rate_fn = _rate_function(model, signal)
    t_grid = np.asarray(grid.t)
    p = model.vector("parameter", params)
    iterations = 0
    while True:  # Newton on signal(t_c) = level, plain simulations ending at t_c
        iterations += 1
        sub = np.append(t_grid[t_grid < t_c - 1e-9], t_c)
        run = analysis.simulator.run(sub, inputs, x0, None, params)
        x, z, u = ([run[n][-1] for n in model.names(kind)]
                   for kind in ("state", "algebraic", "input"))
        du = Plan(model, sub, inputs, x0, None, params).controls[model.nu:, -1]
        rate = float(rate_fn(x, z, u, du, p))
        step = (run[signal][-1] - level) / rate
        if abs(step) < tol or iterations >= max_iter:
            break
        t_c = float(np.clip(t_c - step, t_lo, t_hi))
    sens = analysis.run(sub, inputs, outputs=[signal], x0=x0, params=params)
    grad = {name: -d / rate for name, d in sens.gradient(signal).items()}
    return {"time": t_c - step, "gradient": grad, "rate": rate, "iterations": iterations,
            "sensitivities": sens}


def _rate_function(model: Model, signal: str) -> cs.Function:
    """``(x, z, u, du/dt, p) -> d signal / dt`` (ODE models: the chain rule through f)."""
    sym = model.symbol_class
    x, z = sym.sym("x", model.nx), sym.sym("z", model.nz)
    u, du, p = sym.sym("u", model.nu), sym.sym("du", model.nu), sym.sym("p", model.np)
    ode = model.dae_function(x, z, u, p)[0]
    groups = {"state": x, "algebraic": z, "output": model.output_function(x, z, u, p)}
    value = groups[model.signal(signal).kind][model.index(signal)]
    return cs.Function("rate", [x, z, u, du, p],
                       [cs.jtimes(value, x, ode) + cs.jtimes(value, u, du)])


def with_integrands(model: Model, integrands: Mapping[str, tuple[Any, str]], *,
                    nominal: float = 1.0, name: str | None = None) -> Model:
    """Add states that integrate expressions of the model's signals, starting at 0.

    :func:`cvt_casadi.model.with_integrals` integrates named signals; this integrates any
    expression of them (a squared error, a product), so that a KPI defined as an integral
    is a final state value and so differentiable by :func:`final_sensitivities`.

    Parameters
    ----------
    model : Model
        Any model.
    integrands : mapping of str to (expression, str)
        ``{new_state: (expression, unit)}``: the expression is built from
        ``model.symbol(name)`` (states, algebraic variables, inputs, parameters and output
        expressions); the unit is the new state's (the integrand's unit times s).
    nominal : float
        Nominal value of the new states (integrator scaling) [SI] (their unit).
    name : str, optional
        Name of the new model (default: ``model.name``).

    Returns
    -------
    Model
        ``model`` with one more state per integrand (``d(new)/dt = expression``).

    Raises
    ------
    ModelError
        A name is taken, or an expression uses symbols that are not the model's.
    """
    from .model import ModelError, Signal

    signals = list(model.signals.values())
    symbols = {n: model.symbol(n) for n, s in model.signals.items() if s.kind != "output"}
    ode = {s.name: model.ode[k] for k, s in enumerate(model.states)}
    for state, (expr, unit) in integrands.items():
        if state in model.signals:
            raise ModelError(f"with_integrands: '{state}' is already a "
                             f"{model.signals[state].kind} of model '{model.name}'")
        signals.append(Signal(state, "state", unit, float(nominal), 0.0,
                              description="time integral of an expression of the model"))
        symbols[state] = model.symbol_class.sym(state)
        ode[state] = model.symbol_class(expr)
    # states first (the order of a Model's groups follows the signal order)
    alg = {s.name: model.alg[k] for k, s in enumerate(model.algebraics)}
    outputs = {s.name: model.symbol(s.name) for s in model.outputs}
    return Model(name or model.name, model.symbol_type, signals, symbols, ode=ode, alg=alg,
                 outputs=outputs, events=model.events)


def tie_parameters(model: Model, ties: Mapping[str, str], *, name: str | None = None) -> Model:
    """Replace parameters by others of equal value: ``{removed: kept}``.

    Two parts of a composed model may each hold a parameter for one quantity (a controller's
    own copy of a plant parameter); tying them makes one parameter drive both, so a
    sensitivity or an optimiser varies the quantity consistently.

    Parameters
    ----------
    model : Model
        Any model.
    ties : mapping of str to str
        ``{parameter_to_remove: parameter_to_keep}``; both must be parameters with the same
        value.
    name : str, optional
        Name of the new model (default: ``model.name``).

    Returns
    -------
    Model
        ``model`` without the removed parameters; every expression uses the kept ones.

    Raises
    ------
    ModelError
        An unknown name (listing the parameters), a self-tie, a chain or differing values.
    """
    from .model import Event, ModelError

    params = model.names("parameter")
    bad = sorted({n for pair in ties.items() for n in pair if n not in params})
    if bad:
        raise ModelError(f"tie_parameters: {bad} are not parameters of model '{model.name}'; "
                         f"parameters: {params}")
    chained = sorted(k for k, v in ties.items() if k == v or v in ties)
    if chained:
        raise ModelError(f"tie_parameters: {chained} are tied to themselves or to a removed "
                         "parameter")
    for removed, kept in ties.items():
        a, b = model.signal(removed).value, model.signal(kept).value
        if a != b:
            raise ModelError(f"tie_parameters: '{removed}' = {a!r} and '{kept}' = {b!r} "
                             "differ; tie parameters of equal value only")
    if not ties:
        return model
    old = cs.vertcat(*[model.symbol(k) for k in ties])
    new = cs.vertcat(*[model.symbol(v) for v in ties.values()])

    def sub(expr: Any) -> Any:
        return cs.substitute(expr, old, new)

    signals = [s for s in model.signals.values() if s.name not in ties]
    symbols = {s.name: model.symbol(s.name) for s in signals if s.kind != "output"}
    ode = {s.name: sub(model.ode[k]) for k, s in enumerate(model.states)}
    alg = {s.name: sub(model.alg[k]) for k, s in enumerate(model.algebraics)}
    outputs = {s.name: sub(model.symbol(s.name)) for s in model.outputs}
    events = [Event(e.name, sub(e.indicator), {k: sub(v) for k, v in e.reset.items()},
                    e.terminal, e.description) for e in model.events]
    return Model(name or model.name, model.symbol_type, signals, symbols, ode=ode, alg=alg,
                 outputs=outputs, events=events)
