"""Zero-order-hold sampled-data harness: a plant Model and a :class:`DiscreteController`.

A :class:`DiscreteController` is a CasADi Function ``(xc, y, r) -> (xc_next, u)`` plus names.
:func:`run` closes the loop around a plant :class:`~cvt_casadi.model.Model`: at each sample the
measured signals (plus optional Gaussian noise) enter the controller, the command is held over
the sample (after an optional delay of whole samples), and the plant advances one sample by
its CVODES step Function (:func:`cvt_casadi.discretize`).  One closed-loop step is one CasADi
Function and the whole run is one ``Function.mapaccum`` call: no Python loop over samples.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi._threading import serialized
from cvt_casadi.discretize import discretize
from cvt_casadi.model import Model
from cvt_casadi.results import SimResult
from cvt_casadi.simulate import TimeSeries


@dataclasses.dataclass(frozen=True)
class DiscreteController:
    """A discrete-time controller as a CasADi Function.

    Attributes
    ----------
    name : str
        Controller name (prefix of its signals in results).
    measured : tuple of str
        Plant signals it reads (states, outputs or inputs), in ``y`` order.
    actuated : tuple of str
        Plant inputs it writes, in ``u`` order.
    state_names : tuple of str
        Names of its internal states ``xc``.
    initial_state : numpy.ndarray
        ``xc`` at the first sample [SI].
    step : casadi.Function
        ``(xc, y, r) -> (xc_next, u)``; ``r`` is the scalar reference.
    dt : float
        Sample time [s] the controller was designed for.
    """

    name: str
    measured: tuple[str, ...]
    actuated: tuple[str, ...]
    state_names: tuple[str, ...]
    initial_state: np.ndarray
    step: cs.Function
    dt: float


def check_dt(dt: float) -> float:
    """``dt`` as a float if it is finite and > 0; otherwise a ValueError naming it.

    Parameters
    ----------
    dt : float
        Sample time [s].
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} s is out of range: must be > 0")
    return float(dt)



def _measurement_function(plant: Model, names: Sequence[str]) -> cs.Function:
    """``(x, u, p) -> y`` picking states, outputs or inputs by name."""
    x, u, p = cs.SX.sym("x", plant.nx), cs.SX.sym("u", plant.nu), cs.SX.sym("p", plant.np)
    outputs = plant.output_function(x, cs.SX(0, 1), u, p)
    picks = []
    for n in names:
        kind = plant.signal(n).kind
        source = {"state": x, "input": u, "output": outputs}.get(kind)
        if source is None:
            raise KeyError(f"cannot measure {kind} '{n}'")
        picks.append(source[plant.index(n)])
    return cs.Function("measure", [x, u, p], [cs.vertcat(*picks)])


@serialized
def run(plant: Model, controller: DiscreteController, reference: Any, t_end: float, *,
        x0: Mapping[str, float] | None = None, inputs: Mapping[str, float] | None = None,
        noise_std: Mapping[str, float] | None = None, delay_steps: int = 0, seed: int = 0,
        rtol: float = 1e-8, atol: float = 1e-8) -> SimResult:
    """Sampled-data closed loop with zero-order hold, optional noise and actuator delay.

    Parameters
    ----------
    plant : Model
        ODE plant.
    controller : DiscreteController
        Its ``dt`` is the sample time.
    t_end : float
        Run length [s] (rounded to whole samples).
    x0 : mapping, optional
        Initial plant states (default: start values).
    inputs : mapping, optional
        Constant values of the plant inputs the controller does not drive.
    noise_std : mapping, optional
        Standard deviation of Gaussian noise per measured signal name.
    delay_steps : int
        Actuator delay in whole samples (>= 0).
    seed : int
        Noise seed (reproducible).
    reference : float, array of samples or TimeSeries
        Reference of the controller [SI] (e.g. the target ratio), sampled at ``k dt``.
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.

    Returns
    -------
    SimResult
        At the sample times: plant states, inputs and outputs, the reference, the
        measurements and the controller's states and commands.
    """
    if plant.is_dae:
        raise ValueError(f"run: plant '{plant.name}' has algebraic variables; ODE plants only")
    dt = controller.dt
    if not (math.isfinite(t_end) and t_end > dt):
        raise ValueError(f"t_end = {t_end!r} s is out of range: must exceed dt = {dt:g} s")
    if int(delay_steps) != delay_steps or delay_steps < 0:
        raise ValueError(f"delay_steps = {delay_steps!r} is out of range: must be an integer "
                         ">= 0")
    n_steps = round(t_end / dt)
    t = np.arange(n_steps + 1) * dt
    if isinstance(reference, TimeSeries):
        ref = reference(t)
    else:
        ref = np.asarray(reference, dtype=float)
        if ref.ndim and ref.shape != t.shape:
            raise ValueError(f"reference: expected a number, a TimeSeries or {t.size} samples "
                             f"(one per k dt, k = 0..{n_steps}); got shape {ref.shape}")
        ref = np.broadcast_to(ref, t.shape)
    x_init = plant.vector("state", x0)
    u_fixed = plant.vector("input", inputs)
    p = plant.default_vector("parameter")
    act = [plant.index(n, "input") for n in controller.actuated]
    n_act, n_meas = len(act), len(controller.measured)
    noise = np.zeros((n_meas, n_steps + 1))
    if noise_std:
        rng = np.random.default_rng(seed)
        for name, std in noise_std.items():
            if name not in controller.measured:
                raise KeyError(f"noise_std: '{name}' is not measured; measured: "
                               f"{list(controller.measured)}")
            noise[controller.measured.index(name)] = rng.normal(0.0, std, n_steps + 1)

    # one sample of the plant: its CVODES step Function over [0, dt], inputs held
    plant_step = discretize(plant, dt, "cvodes", rtol=rtol, atol=atol)
    measure = _measurement_function(plant, controller.measured)
    n_c = controller.initial_state.size
    carry = cs.MX.sym("carry", plant.nx + n_c + n_act * max(delay_steps, 1))
    r_k, w_k = cs.MX.sym("r"), cs.MX.sym("w", n_meas)
    x = carry[:plant.nx]
    xc = carry[plant.nx:plant.nx + n_c]
    buffer = carry[plant.nx + n_c:]
    applied_prev = buffer[:n_act]
    u_now = cs.MX(u_fixed)
    for j, k in enumerate(act):
        u_now[k] = applied_prev[j]
    y = measure(x, u_now, p) + w_k
    xc_next, u_cmd = controller.step(xc, y, r_k)
    if delay_steps:
        applied = buffer[:n_act]
        buffer_next = cs.vertcat(buffer[n_act:], u_cmd) if delay_steps > 1 else u_cmd
    else:
        applied, buffer_next = u_cmd, u_cmd
    u_full = cs.MX(u_fixed)
    for j, k in enumerate(act):
        u_full[k] = applied[j]
    x_next = plant_step(x, u_full, p)[0]
    step = cs.Function("closed_loop_step", [carry, r_k, w_k],
                       [cs.vertcat(x_next, xc_next, buffer_next), y, u_cmd, u_full])
    sim = step.mapaccum("closed_loop", n_steps)
    u0 = np.array([u_fixed[k] for k in act])
    carry0 = np.concatenate([x_init, controller.initial_state,
                             np.tile(u0, max(delay_steps, 1))])
    carry_traj, y_traj, cmd_traj, u_full_traj = (np.array(v) for v in sim(
        carry0, ref[:-1][None, :], noise[:, :-1]))
    states = np.column_stack([x_init, carry_traj[:plant.nx]])
    ctrl = np.column_stack([controller.initial_state, carry_traj[plant.nx:plant.nx + n_c]])
    u_all = np.column_stack([u_full_traj, u_full_traj[:, -1:]])
    y_meas = np.column_stack([y_traj, y_traj[:, -1:]])
    outs = np.array(plant.output_function.map(n_steps + 1)(
        states, np.zeros((0, n_steps + 1)), u_all, np.repeat(p[:, None], n_steps + 1, 1)))
    signals, units, kinds = {}, {}, {}
    for kind, block in (("state", states), ("input", u_all), ("output", outs)):
        for k, n in enumerate(plant.names(kind)):
            signals[n], units[n], kinds[n] = block[k], plant.signal(n).unit, kind
    for k, n in enumerate(controller.state_names):
        signals[n], units[n], kinds[n] = ctrl[k], "", "controller"
    for k, n in enumerate(controller.measured):
        signals[f"measured_{n}"] = y_meas[k]
        units[f"measured_{n}"], kinds[f"measured_{n}"] = plant.signal(n).unit, "measurement"
    for k, n in enumerate(controller.actuated):
        key = f"{controller.name}_command_{n}"
        signals[key] = np.append(cmd_traj[k], cmd_traj[k, -1])
        units[key], kinds[key] = plant.signal(n).unit, "controller"
    signals["reference"], units["reference"], kinds["reference"] = ref, "", "reference"
    res = SimResult(t, signals, units, kinds, f"{plant.name}+{controller.name}",
                    {"samples": n_steps, "dt": dt, "delay_steps": delay_steps})
    bad = [n for n, v in signals.items() if not np.all(np.isfinite(v))]
    if bad:
        from cvt_casadi.results import SimulationError

        first = min(int(np.argmax(~np.isfinite(signals[n]))) for n in bad)
        raise SimulationError(
            f"sampled-data run of '{res.model_name}' produced non-finite {bad} at t = "
            f"{t[first]:g} s", time=float(t[max(first - 1, 0)]),
            state={n: float(states[k, max(first - 1, 0)])
                   for k, n in enumerate(plant.names("state"))},
            solver_message="non-finite values", partial=res.until(t[max(first - 1, 0)]))
    return res




def pressure_actuated(controller: DiscreteController, hydraulics: Any) -> DiscreteController:
    """A force-commanding controller driving the pressure valves of a Powertrain.

    The clamping-force commands (``primary_force``/``secondary_force``) become the pressure
    commands ``p = (F - c w^2 - F_spring) / A`` of the hydraulics component
    (:func:`cvt_casadi.components.hydraulics.pressure_for_force`), with the centrifugal term
    at the measured pulley speed (as a transmission control unit does), clipped to the valve's
    range ``[0, max_pressure]`` (below ``c w^2`` no force can be commanded).  The wrapped
    controller additionally measures ``primary_speed`` and ``secondary_speed``.

    Parameters
    ----------
    controller : DiscreteController
        A controller commanding clamping forces.
    hydraulics : HydraulicsParams
        Piston areas and pressure range of the valves.
    """
    from cvt_casadi.components.hydraulics import pressure_for_force

    pulleys = {"primary_force": "primary", "secondary_force": "secondary"}
    unknown = [n for n in controller.actuated if n not in pulleys]
    if unknown:
        raise ValueError(f"pressure_actuated: {unknown} are not clamping-force commands; "
                         f"allowed: {list(pulleys)}")
    extra = [n for n in ("primary_speed", "secondary_speed") if n not in controller.measured]
    measured = (*controller.measured, *extra)
    xc = cs.SX.sym("xc", controller.initial_state.size)
    y, r = cs.SX.sym("y", len(measured)), cs.SX.sym("r")
    xc_next, force = controller.step(xc, y[:len(controller.measured)], r)
    commands, actuated = [], []
    p_max = hydraulics.max_pressure
    for j, name in enumerate(controller.actuated):
        side = pulleys[name]
        speed = y[measured.index(f"{side}_speed")]
        spring = hydraulics.secondary_spring_force if side == "secondary" else 0.0
        pressure = pressure_for_force(force[j], getattr(hydraulics, f"{side}_piston_area"),
                                      getattr(hydraulics, f"{side}_centrifugal_coefficient"),
                                      speed, spring)
        commands.append(cs.fmin(cs.fmax(pressure, 0.0), p_max))  # the valve's range
        actuated.append(f"{side}_pressure_command")
    step = cs.Function(f"{controller.name}_pressure_step", [xc, y, r],
                       [xc_next, cs.vertcat(*commands)], ["xc", "y", "r"], ["xc_next", "u"])
    return dataclasses.replace(controller, measured=measured, actuated=tuple(actuated),
                               step=step)
