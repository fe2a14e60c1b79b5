"""Step-by-step sampled-data harness: any Python controller, one plant step per sample.

:func:`run` (:mod:`.harness`) closes the loop in one ``Function.mapaccum`` and therefore takes
only CasADi-Function controllers.  :func:`run_stepwise` closes it in a Python loop over the
samples around a :class:`SampledController` (a warm-started solver, a look-up table, anything
with ``step(t, y, preview) -> u``): each sample the measured signals (plus noise) and a
preview of the reference enter the controller, its wall time and statistics are recorded, the
command is held over the sample (after an optional delay of whole samples), and the plant
advances by one :meth:`cvt_casadi.Simulator.step` (the Simulator is built once, its
integrator reused).  The loop over samples is the point here: the controller is Python code
that must be called, and timed, once per sample.

:func:`as_sampled` wraps a :class:`~.harness.DiscreteController`, so both harnesses run the
same controllers (and give the same result, see ``tests/test_stepwise.py``).

Parameter mismatch between the controller's model and the plant is the caller's business:
build the plant with other parameters (e.g. ``Powertrain(params.replace(...))``) than the ones
the controller was designed on.
"""

from __future__ import annotations

import math
import numbers
import time as _time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cvt_casadi._threading import serialized
from cvt_casadi.model import Model
from cvt_casadi.results import SimResult, SimulationError, SimulationInterrupted
from cvt_casadi.simulate import TimeSeries
from cvt_casadi.simulation import Simulator
from cvt_casadi.simulation.simulator import _interrupt_in, _InterruptFlag

from .harness import DiscreteController, _measurement_function, check_dt

__all__ = ["ControllerError", "SampledController", "as_sampled", "run_stepwise"]

#: Wall time between two calls of ``progress`` [s].
PROGRESS_INTERVAL = 0.2


@runtime_checkable
class SampledController(Protocol):
    """What :func:`run_stepwise` drives: a discrete-time controller called once per sample.

    Parameters
    ----------
    args, kwargs
        Passed to :class:`typing.Protocol` (a protocol class is not instantiated).

    Attributes
    ----------
    name : str
        Controller name (prefix of its command signals in results).
    measured : tuple of str
        Plant signals it reads (states, outputs or inputs), in ``y`` order.
    actuated : tuple of str
        Plant inputs it writes, in ``u`` order.
    dt : float
        Sample time [s].
    preview_samples : int
        ``N >= 1``: how many reference samples it wants, ``r(t), r(t + dt), ...,
        r(t + (N - 1) dt)``.
    last_stats : dict, optional
        Statistics of the last :meth:`step` (e.g. ``{"wall_time_s": ..., "iterations": ...,
        "success": ..., "fallback": ...}``); numeric and boolean entries are recorded per
        sample by the harness.  A controller without it records nothing.
    references : tuple of str, optional
        Names of the references it wants, in preview row order (default: the order of the
        reference mapping given to :func:`run_stepwise`).
    state_names, state : tuple of str and numpy.ndarray, optional
        Names and current values of internal states; recorded at each sample (before its
        :meth:`step`; the final sample after the last one) under their names.
    """

    name: str
    measured: tuple[str, ...]
    actuated: tuple[str, ...]
    dt: float
    preview_samples: int

    def reset(self) -> None:
        """Back to the initial internal state (called once at the start of a run)."""

    def step(self, t: float, y: np.ndarray, preview: np.ndarray) -> np.ndarray:
        """The command at time ``t`` [s].

        Parameters
        ----------
        t : float
            Sample time [s].
        y : numpy.ndarray
            Measured values (noisy), in :attr:`measured` order, in their SI units.
        preview : numpy.ndarray
            ``(n_ref, N)``: the references at ``t + j dt``, ``j = 0 .. N - 1``.

        Returns
        -------
        numpy.ndarray
            One value per :attr:`actuated` input, in its SI unit.
        """


class _DiscreteAdapter:
    """A :class:`~.harness.DiscreteController` as a :class:`SampledController`."""

    preview_samples = 1

    def __init__(self, controller: DiscreteController):
        self.controller = controller
        self.name, self.dt = controller.name, controller.dt
        self.measured, self.actuated = controller.measured, controller.actuated
        self.state_names = controller.state_names
        self.reset()

    def reset(self) -> None:
        self.xc = np.array(self.controller.initial_state, dtype=float).ravel()

    @property
    def state(self) -> np.ndarray:
        """The internal state ``xc`` now."""
        return self.xc

    def step(self, t: float, y: np.ndarray, preview: np.ndarray) -> np.ndarray:
        xc_next, u = self.controller.step(self.xc, y, preview[0, 0])
        self.xc = np.array(xc_next, dtype=float).ravel()
        return np.array(u, dtype=float).ravel()

    def __repr__(self) -> str:
        return f"as_sampled({self.controller.name!r}, dt={self.dt:g} s)"


def as_sampled(controller: DiscreteController) -> SampledController:
    """Wrap a CasADi-Function controller (:class:`~.harness.DiscreteController`).

    The wrapper calls ``controller.step(xc, y, r)`` once per sample with the first reference
    sample (``preview_samples = 1``) and keeps the internal state ``xc`` between calls
    (:meth:`reset` restores ``controller.initial_state``); the current ``xc`` is its ``xc``
    attribute.

    Parameters
    ----------
    controller : DiscreteController
        The controller to wrap.
    """
    if not isinstance(controller, DiscreteController):
        raise TypeError(f"as_sampled: expected a DiscreteController; got "
                        f"{type(controller).__name__}")
    return _DiscreteAdapter(controller)


class ControllerError(SimulationError):
    """The controller raised (or returned a bad command) at :attr:`time`.

    The original exception is the ``__cause__``; :attr:`partial` holds the closed loop up to
    the last complete sample before :attr:`time` (None at the first sample), :attr:`state` the
    plant states at :attr:`time`.

    Parameters
    ----------
    message : str
        What went wrong.
    time : float
        Time of the failing sample [s].
    state : mapping of str to float
        Plant states at that time [SI].
    solver_message : str
        The controller's message.
    partial : SimResult or None
        The run up to that time.
    """


def _sampler(name: str, value: Any) -> Callable[[np.ndarray], np.ndarray]:
    """``times -> values`` for a number, a TimeSeries or a callable ``t -> value``."""
    if isinstance(value, TimeSeries):
        return value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return lambda t: np.full(np.shape(t), float(value))
    if callable(value):
        return lambda t: np.array([float(value(float(tk))) for tk in np.ravel(t)])
    raise TypeError(f"{name}: expected a number, a TimeSeries or a callable t -> value; got "
                    f"{type(value).__name__}")


def _sample(name: str, value: Any, t: np.ndarray) -> np.ndarray:
    samples = np.asarray(_sampler(name, value)(t), dtype=float).reshape(t.shape)
    bad = ~np.isfinite(samples)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{name} = {samples[k]!r} at t = {t[k]:g} s is out of range: must be "
                         "finite")
    return samples


def _check_controller(plant: Model, controller: Any) -> tuple[float, int]:
    for attr in ("name", "measured", "actuated", "dt", "preview_samples", "reset", "step"):
        if not hasattr(controller, attr):
            raise TypeError(f"controller {controller!r} lacks '{attr}': a SampledController "
                            "needs name, measured, actuated, dt, preview_samples, reset() and "
                            "step(t, y, preview)")
    dt = check_dt(controller.dt)
    n_prev = controller.preview_samples
    if isinstance(n_prev, bool) or not isinstance(n_prev, numbers.Integral) or n_prev < 1:
        raise ValueError(f"controller '{controller.name}': preview_samples = {n_prev!r} is out "
                         "of range: must be an integer >= 1")
    inputs = plant.names("input")
    for n in controller.actuated:
        if n not in inputs:
            raise KeyError(f"controller '{controller.name}' actuates '{n}', which is not an "
                           f"input of '{plant.name}'; inputs: {inputs}")
    for n in controller.measured:
        plant.signal(n)  # KeyError naming the valid signals
    return dt, int(n_prev)


def _references(reference: Any, controller: Any) -> dict[str, Any]:
    refs = dict(reference) if isinstance(reference, Mapping) else {"reference": reference}
    if not refs:
        raise ValueError("reference: the mapping is empty; give at least one reference")
    wanted = getattr(controller, "references", None)
    if wanted is not None:
        missing = [n for n in wanted if n not in refs]
        if missing:
            raise KeyError(f"controller '{controller.name}' wants references {missing}; "
                           f"given: {list(refs)}")
        refs = {n: refs[n] for n in wanted}
    return refs


def _reference_signal_name(name: str) -> str:
    return name if name.startswith("reference") else f"reference_{name}"


class _Log:
    """What the loop has computed so far, sample by sample."""

    def __init__(self) -> None:
        self.x: list[np.ndarray] = []       # state at t_k
        self.u: list[np.ndarray] = []       # inputs applied over [t_k, t_k+1]
        self.y: list[np.ndarray] = []       # measurement at t_k
        self.cmd: list[np.ndarray] = []     # command computed at t_k
        self.wall: list[float] = []         # controller wall time at t_k [s]
        self.stats: list[dict] = []         # controller's last_stats at t_k
        self.xc: list[np.ndarray] = []      # controller's internal states at t_k
        self.plant_wall = 0.0


@serialized
def run_stepwise(plant: Model, controller: SampledController, reference: Any, t_end: float, *,
                 x0: Mapping[str, float] | None = None, inputs: Mapping[str, float] | None = None,
                 noise_std: Mapping[str, float] | None = None, delay_steps: int = 0,
                 seed: int = 0, rtol: float = 1e-8, atol: float = 1e-8,
                 exogenous: Mapping[str, Any] | None = None,
                 progress: Callable[[float, float], Any] | None = None,
                 params: Mapping[str, float] | None = None) -> SimResult:
    """Sampled-data closed loop, one controller call and one plant step per sample.

    At each sample ``t_k = k dt`` (``dt = controller.dt``): the measured signals at ``t_k``
    plus Gaussian noise and the reference preview enter ``controller.step``; the command is
    applied after ``delay_steps`` samples and held (zero-order hold) over its sample, while the
    plant advances by ``Simulator(plant).step(dt, u)``.  The measurement sees the plant's
    inputs at ``t_k``: the exogenous ones at ``t_k``, the actuated ones at the value applied on
    the previous sample (``delay_steps = 0``) or already committed for this one (``>= 1``), as
    :func:`~.harness.run` does.

    Parameters
    ----------
    plant : Model
        ODE plant.  Parameter mismatch with the controller's design model is built here:
        pass a plant made with other parameters.
    controller : SampledController
        Its ``dt`` is the sample time; ``reset()`` is called first.
    reference : float, TimeSeries, callable or mapping of them
        The references [SI] (a single one is named ``"reference"``): each sampled at
        ``t_k + j dt``, ``j = 0 .. preview_samples - 1``; samples beyond ``t_end`` hold the
        value at ``t_end``.
    t_end : float
        Run length [s] (rounded to whole samples), > dt.
    x0 : mapping, optional
        Initial plant states (default: start values).
    inputs : mapping, optional
        Constant values of plant inputs (also the actuated inputs' values before the first
        delayed command arrives).
    noise_std : mapping, optional
        Standard deviation of Gaussian measurement noise per measured name (in its unit).
    delay_steps : int
        Actuator delay in whole samples (>= 0): the command of sample ``k`` is applied over
        sample ``k + delay_steps``.
    seed : int
        Noise seed (the same draws as :func:`~.harness.run`).
    params : mapping, optional
        Values of the plant's symbolic parameters (e.g. a friction coefficient other than the
        controller's design value: parameter mismatch without rebuilding the plant).
    exogenous : mapping, optional
        Plant inputs following a number, TimeSeries or callable ``t -> value`` (e.g. a dyno's
        ``wheel_speed``, a cycle's ``reference_speed``), sampled at ``t_k`` and held over the
        sample.
    progress : callable, optional
        ``progress(t_reached, t_end)`` [s], at most every 0.2 s of wall time and at the end.
    rtol : float
        Relative integrator tolerance [-].
    atol : float
        Absolute integrator tolerance [-], on the states scaled by their nominal values.

    Returns
    -------
    SimResult
        At the sample times: plant states, inputs (applied over the sample) and outputs,
        ``measured_<name>``, ``<controller>_command_<name>``, the references (``reference``
        or ``reference_<name>``; a reference that is also an exogenous input of the same
        values appears once, as the input), ``controller_wall_time`` [s] and every numeric
        entry of ``controller.last_stats`` as ``controller_<key>``.  The last sample repeats
        the last command, measurement and statistics.  ``res.meta``: ``samples``, ``dt``,
        ``delay_steps``, ``controller``, ``controller_time_median_s``,
        ``controller_time_p99_s``, ``controller_time_max_s``, ``plant_time_s``,
        ``failures`` (samples with ``last_stats["success"]`` false), ``fallbacks``
        (samples with ``last_stats["fallback"]`` true), ``wall_time_s``.

    Raises
    ------
    ValueError, KeyError, TypeError
        Bad input, before the first sample.
    SimulationError
        The plant integrator failed; ``partial`` holds the samples up to the last good one.
    ControllerError
        The controller raised or returned a non-finite or out-of-bounds command (the
        original exception is the cause); ``partial`` up to the sample before.
    SimulationInterrupted
        Ctrl-C: ``partial`` holds the samples completed.
    """
    start_wall = _time.perf_counter()
    if plant.is_dae:
        raise ValueError(f"run_stepwise: plant '{plant.name}' has algebraic variables; ODE "
                         "plants only")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress = {progress!r} must be a callable progress(t_reached, "
                         "t_end) or None")
    dt, n_prev = _check_controller(plant, controller)
    if not (isinstance(t_end, numbers.Real) and math.isfinite(t_end) and t_end > dt):
        raise ValueError(f"t_end = {t_end!r} s is out of range: must exceed dt = {dt:g} s")
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise ValueError(f"delay_steps = {delay_steps!r} is out of range: must be an integer "
                         ">= 0")
    delay_steps = int(delay_steps)
    n_steps = round(t_end / dt)
    t = np.arange(n_steps + 1) * dt
    measured, actuated = tuple(controller.measured), tuple(controller.actuated)
    n_meas = len(measured)

    exo = dict(exogenous or {})
    fixed = dict(inputs or {})
    for n in exo:
        if n not in plant.names("input"):
            raise KeyError(f"exogenous: '{n}' is not an input of '{plant.name}'; inputs: "
                           f"{plant.names('input')}")
        if n in actuated or n in fixed:
            where = "actuated" if n in actuated else "in inputs"
            raise ValueError(f"exogenous: '{n}' is also {where}; give each input one source")
    exo_samples = {n: _sample(f"exogenous '{n}'", v, t) for n, v in exo.items()}
    for n, samples in exo_samples.items():
        sig = plant.signal(n)
        for k in (int(np.argmin(samples)), int(np.argmax(samples))):
            sig.check(samples[k], f"(exogenous, at t = {t[k]:g} s)")
    u_fixed = plant.vector("input", fixed)
    x_init = plant.vector("state", x0)
    p = plant.default_vector("parameter")

    refs = _references(reference, controller)
    ref_grid = np.vstack([_sample(f"reference '{n}'", v, t) for n, v in refs.items()])
    ref_names = {}
    plant_names = set(plant.signals)
    for n, row in zip(refs, ref_grid, strict=True):
        key = _reference_signal_name(n)
        if key in plant_names:
            if key in exo_samples and np.array_equal(exo_samples[key], row):
                continue  # recorded as the exogenous input
            raise ValueError(f"reference '{n}' would be recorded as '{key}', a signal of "
                             f"'{plant.name}'; rename the reference")
        ref_names[key] = row

    noise = np.zeros((n_meas, n_steps + 1))
    if noise_std:
        rng = np.random.default_rng(seed)
        for name, std in noise_std.items():
            if name not in measured:
                raise KeyError(f"noise_std: '{name}' is not measured; measured: "
                               f"{list(measured)}")
            if not (math.isfinite(std) and std >= 0):
                raise ValueError(f"noise_std['{name}'] = {std!r} is out of range: must be "
                                 "finite and >= 0")
            noise[measured.index(name)] = rng.normal(0.0, std, n_steps + 1)

    act = [plant.index(n, "input") for n in actuated]
    exo_idx = {n: plant.index(n, "input") for n in exo_samples}
    bounds = [plant.signal(n).bounds for n in actuated]
    names_in, state_names = plant.names("input"), plant.names("state")
    measure = _measurement_function(plant, measured)
    sim = Simulator(plant, rtol=rtol, atol=atol)
    sim.reset(x0=dict(zip(plant.names("state"), x_init, strict=True)), params=params)
    buffer = [u_fixed[act].copy() for _ in range(max(delay_steps, 1))]
    offsets = np.arange(n_prev)
    log = _Log()
    controller.reset()
    x = x_init.copy()
    last_progress = -math.inf
    state_of = _state_reader(controller)

    def partial(n_points: int) -> SimResult | None:
        if n_points <= 0:
            return None
        return _assemble(plant, controller, t, log, n_points, p, ref_names, delay_steps,
                         _time.perf_counter() - start_wall)

    with _InterruptFlag() as flag:
        for k in range(n_steps):
            if flag.raised:
                _raise_interrupt(plant, t, k, x, partial(k))
            u_now = u_fixed.copy()
            for n, i in exo_idx.items():
                u_now[i] = exo_samples[n][k]
            u_now[act] = buffer[0]
            y = np.array(measure(x, u_now, p)).ravel() + noise[:, k]
            preview = ref_grid[:, np.minimum(k + offsets, n_steps)]
            xc = state_of()
            tic = _time.perf_counter()
            try:
                cmd = np.asarray(controller.step(float(t[k]), y.copy(), preview), dtype=float)
            except KeyboardInterrupt:
                _raise_interrupt(plant, t, k, x, partial(k))
            except Exception as err:
                raise ControllerError(
                    f"controller '{controller.name}' failed at t = {t[k]:g} s (sample {k}): "
                    f"{type(err).__name__}: {err}", time=float(t[k]),
                    state=_state_dict(plant, x), solver_message=str(err),
                    partial=partial(k)) from err
            wall = _time.perf_counter() - tic
            cmd = cmd.ravel()
            _check_command(controller, cmd, bounds, float(t[k]), k, plant, x, partial)
            if delay_steps:
                applied = buffer[0]
                buffer = [*buffer[1:], cmd.copy()]
            else:
                applied = cmd.copy()
                buffer = [cmd.copy()]
            u_full = u_now.copy()
            u_full[act] = applied
            log.x.append(x)
            log.u.append(u_full)
            log.y.append(y)
            log.cmd.append(cmd.copy())
            log.wall.append(wall)
            log.stats.append(dict(getattr(controller, "last_stats", None) or {}))
            log.xc.append(xc)
            step_inputs = dict(zip(names_in, u_full, strict=True))
            tic = _time.perf_counter()
            try:
                reached = sim.step(dt, step_inputs)
            except (SimulationInterrupted, KeyboardInterrupt):
                _raise_interrupt(plant, t, k, x, partial(k))
            except SimulationError as err:
                raise SimulationError(
                    f"sampled-data run of '{plant.name}' + '{controller.name}': the plant step "
                    f"from t = {t[k]:g} s (sample {k}) failed: {err}", time=float(t[k]),
                    state=_state_dict(plant, x), solver_message=err.solver_message,
                    partial=partial(k + 1)) from err
            except RuntimeError as err:
                if _interrupt_in(err):
                    _raise_interrupt(plant, t, k, x, partial(k))
                raise
            log.plant_wall += _time.perf_counter() - tic
            x = np.array([reached[n] for n in state_names])
            if not np.all(np.isfinite(x)):
                raise SimulationError(
                    f"sampled-data run of '{plant.name}': non-finite states after the step "
                    f"from t = {t[k]:g} s", time=float(t[k]), state=_state_dict(plant, log.x[-1]),
                    solver_message="non-finite values", partial=partial(k + 1))
            now = _time.perf_counter()
            if progress is not None and now - last_progress >= PROGRESS_INTERVAL:
                last_progress = now
                progress(float(t[k + 1]), float(t[-1]))
        log.x.append(x)
        log.xc.append(state_of())
    if progress is not None:
        progress(float(t[-1]), float(t[-1]))
    return _assemble(plant, controller, t, log, n_steps + 1, p, ref_names, delay_steps,
                     _time.perf_counter() - start_wall)


def _state_reader(controller: Any) -> Callable[[], np.ndarray]:
    """``() -> internal states`` of a controller with ``state_names`` and ``state``."""
    names = tuple(getattr(controller, "state_names", ()) or ())
    if not names:
        return lambda: np.zeros(0)

    def read() -> np.ndarray:
        xc = np.array(controller.state, dtype=float).ravel()
        if xc.size != len(names):
            raise ValueError(f"controller '{controller.name}': state has {xc.size} values, "
                             f"state_names {len(names)}")
        return xc
    return read


def _state_dict(plant: Model, x: np.ndarray) -> dict[str, float]:
    return dict(zip(plant.names("state"), map(float, x), strict=True))


def _raise_interrupt(plant: Model, t: np.ndarray, k: int, x: np.ndarray,
                     partial: SimResult | None) -> None:
    raise SimulationInterrupted(
        f"sampled-data run of '{plant.name}' interrupted by the user at t = {t[k]:g} s "
        f"(sample {k} of {len(t) - 1})", time=float(t[k]), state=_state_dict(plant, x),
        solver_message="interrupted", partial=partial)


def _check_command(controller: Any, cmd: np.ndarray, bounds: Sequence[tuple[float, float]],
                   tk: float, k: int, plant: Model, x: np.ndarray,
                   partial: Callable[[int], SimResult | None]) -> None:
    """A ControllerError unless ``cmd`` has one finite in-bounds value per actuated input."""
    problem = None
    if cmd.size != len(bounds):
        problem = (f"returned {cmd.size} values; expected {len(bounds)} (one per actuated "
                   f"input {list(controller.actuated)})")
    else:
        for n, v, (lo, hi) in zip(controller.actuated, cmd, bounds, strict=True):
            if not (math.isfinite(v) and lo <= v <= hi):
                problem = (f"commands {n} = {float(v)!r}, out of range: must be finite and within "
                           f"[{lo:g}, {hi:g}] [{plant.signal(n).unit}]")
                break
    if problem:
        raise ControllerError(f"controller '{controller.name}' at t = {tk:g} s (sample {k}) "
                              f"{problem}", time=tk, state=_state_dict(plant, x),
                              solver_message=problem, partial=partial(k))


def _stat_value(value: Any) -> float | None:
    if isinstance(value, (bool, np.bool_)):
        return float(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return None


def _assemble(plant: Model, controller: Any, t: np.ndarray, log: _Log, n_points: int,
              p: np.ndarray, refs: Mapping[str, np.ndarray], delay_steps: int,
              wall_time: float) -> SimResult:
    """The result over the first ``n_points`` samples (the last repeats the last command)."""
    def columns(rows: list, width: int) -> np.ndarray:
        rows = rows[:n_points]
        if not rows:
            return np.zeros((width, n_points))
        block = np.column_stack(rows)
        if block.shape[1] < n_points:  # the final sample repeats the last one
            block = np.column_stack([block, np.repeat(block[:, -1:], n_points - block.shape[1],
                                                      axis=1)])
        return block

    tt = t[:n_points]
    states = columns(log.x, plant.nx)
    u_all = columns(log.u, plant.nu)
    y_meas = columns(log.y, len(controller.measured))
    cmds = columns(log.cmd, len(controller.actuated))
    wall = columns([np.array([w]) for w in log.wall], 1)[0]
    outs = np.array(plant.output_function.map(n_points)(
        states, np.zeros((0, n_points)), u_all, np.repeat(p[:, None], n_points, 1)))
    signals, units, kinds = {}, {}, {}
    for kind, block in (("state", states), ("input", u_all), ("output", outs)):
        for k, n in enumerate(plant.names(kind)):
            signals[n], units[n], kinds[n] = block[k], plant.signal(n).unit, kind
    names_c = tuple(getattr(controller, "state_names", ()) or ())
    ctrl_states = columns(log.xc, len(names_c))
    for k, n in enumerate(names_c):
        signals[n], units[n], kinds[n] = ctrl_states[k], "", "controller"
    for k, n in enumerate(controller.measured):
        key = f"measured_{n}"
        signals[key], units[key], kinds[key] = y_meas[k], plant.signal(n).unit, "measurement"
    for k, n in enumerate(controller.actuated):
        key = f"{controller.name}_command_{n}"
        signals[key], units[key], kinds[key] = cmds[k], plant.signal(n).unit, "controller"
    for key, row in refs.items():
        signals[key], units[key], kinds[key] = row[:n_points], "", "reference"
    signals["controller_wall_time"] = wall
    units["controller_wall_time"], kinds["controller_wall_time"] = "s", "controller"

    stats = log.stats[:n_points]
    keys = list(dict.fromkeys(key for s in stats for key, v in s.items()
                              if _stat_value(v) is not None))
    missing = {}
    for key in keys:
        values = [_stat_value(s.get(key)) for s in stats]
        missing[key] = sum(v is None for v in values)
        row = np.array([math.nan if v is None else v for v in values])
        name = f"controller_{key}"
        signals[name] = columns([np.array([v]) for v in row], 1)[0]
        units[name], kinds[name] = "", "controller"
    done = wall[:len(log.wall[:n_points])]
    meta: dict[str, Any] = {
        "samples": n_points - 1, "dt": float(controller.dt), "delay_steps": delay_steps,
        "controller": controller.name,
        "controller_time_median_s": float(np.median(done)) if done.size else math.nan,
        "controller_time_p99_s": float(np.percentile(done, 99)) if done.size else math.nan,
        "controller_time_max_s": float(np.max(done)) if done.size else math.nan,
        "plant_time_s": log.plant_wall, "wall_time_s": wall_time,
        "failures": sum(1 for s in stats if "success" in s and not s["success"]),
        "fallbacks": sum(1 for s in stats if s.get("fallback")),
    }
    if any(missing.values()):
        meta["stats_missing_samples"] = {k: v for k, v in missing.items() if v}
    res = SimResult(tt, signals, units, kinds, f"{plant.name}+{controller.name}",
                    {"samples": n_points - 1, "dt": float(controller.dt),
                     "delay_steps": delay_steps})
    res.meta = meta
    return res
