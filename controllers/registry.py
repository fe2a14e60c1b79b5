"""Drive-cycle controllers by name: what ``cvt-casadi cycle NAME --controller X`` runs.

Each entry is a :class:`CycleController`: ``build(powertrain)`` makes whatever the run needs
once (the closed-loop Model, a solver, ...; timed by the CLI as the build time) and
``run(powertrain, cycle, built, output_step, progress)`` simulates the cycle and returns a
:class:`~cvt_casadi.results.SimResult` that :func:`controllers.kpi.cycle_kpis` accepts.

The classical ratio laws run the continuous baseline closed loop
(:func:`controllers.closed_loop.run_cycle` with ``BaselineSettings(ratio_law=name)``).  A
sampled controller (e.g. an NMPC on the valves) plugs in with one entry whose ``run`` calls
:func:`controllers.closed_loop.run_cycle_sampled`, for example::

    CYCLE_CONTROLLERS["nmpc"] = CycleController(
        "nmpc", "NMPC on the valve pressures (sampled, 10 ms)",
        build=lambda pt, clamping: (closed_loop_with_kpis(pt, external_pressure=True),
                                    make_nmpc(pt)),
        run=lambda pt, cycle, built, step, progress: run_cycle_sampled(
            pt, cycle, built[1], model=built[0], output_step=step, progress=progress))

Importing this module is cheap: the closed-loop modules are imported when an entry runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

__all__ = ["CLAMPING_CHOICES", "CYCLE_CONTROLLERS", "CycleController", "cycle_controller"]

#: ``--clamping`` choices (:data:`controllers.closed_loop.CLAMPING_STRATEGIES` less
#: ``schedule``, which needs a force trajectory as an input); the first is the default
CLAMPING_CHOICES = ("safety_factor", "optimal")


@dataclasses.dataclass(frozen=True)
class CycleController:
    """A named way to drive a cycle.

    Parameters
    ----------
    clamping_choices : tuple of str
        Clamping strategies the entry supports.

    Attributes
    ----------
    name : str
        CLI name (``--controller``).
    description : str
        One line for ``--help``.
    build : callable
        ``build(powertrain, clamping) -> built``: everything made once before the run;
        ``clamping`` is one of ``clamping_choices``.
    run : callable
        ``run(powertrain, cycle, built, output_step, progress) -> SimResult``;
        ``output_step`` [s] is the output grid step, ``progress(t_reached, t_end)`` or None.
    """

    name: str
    description: str
    build: Callable[[Any, str], Any]
    run: Callable[[Any, Any, Any, float, Any], Any]
    #: clamping strategies the entry can run (``--clamping``)
    clamping_choices: tuple[str, ...] = CLAMPING_CHOICES


def _baseline(law: str, description: str) -> CycleController:
    def build(powertrain: Any, clamping: str = "safety_factor") -> Any:
        from .closed_loop import BaselineSettings, closed_loop_with_kpis

        return closed_loop_with_kpis(powertrain, BaselineSettings(
            ratio_law=law, clamping_strategy=clamping))

    def run(powertrain: Any, cycle: Any, built: Any, output_step: float, progress: Any) -> Any:
        from .closed_loop import run_cycle

        return run_cycle(powertrain, cycle, model=built, output_step=output_step,
                         progress=progress)

    return CycleController(law, description, build, run)


#: The controllers of ``cvt-casadi cycle --controller``, in ``--help`` order (first: default).
CYCLE_CONTROLLERS: dict[str, CycleController] = {
    "pi": _baseline("pi", "PI ratio control (continuous baseline)"),
    "fuzzy": _baseline("fuzzy", "seed 004's fuzzy ratio control (continuous baseline)"),
    "lqr": _baseline("lqr", "gain-scheduled LQR ratio and integral gains (continuous "
                            "baseline)"),
}


def _nmpc() -> CycleController:
    def build(powertrain: Any, clamping: str = "safety_factor") -> Any:
        from .closed_loop import closed_loop_with_kpis
        from .nmpc import CYCLE_SETTINGS, RatioNMPC

        if powertrain.launch != CYCLE_SETTINGS.launch:
            import dataclasses as dc

            settings = dc.replace(CYCLE_SETTINGS, launch=powertrain.launch)
        else:
            settings = CYCLE_SETTINGS
        return (closed_loop_with_kpis(powertrain, external_pressure=True),
                RatioNMPC(powertrain.params, settings, cycle=True))

    def run(powertrain: Any, cycle: Any, built: Any, output_step: float, progress: Any) -> Any:
        from .closed_loop import run_cycle_sampled

        model, controller = built
        step = max(round(output_step / controller.dt), 1) * controller.dt
        return run_cycle_sampled(powertrain, cycle, controller, model=model, output_step=step,
                                 progress=progress)

    return CycleController("nmpc", "NMPC on both valve pressures (sampled every 0.1 s, 0.8 s "
                                   "preview of the cycle; the baseline below 12 km/h)",
                           build, run, clamping_choices=("safety_factor",))


CYCLE_CONTROLLERS["nmpc"] = _nmpc()


def cycle_controller(name: str) -> CycleController:
    """The entry named ``name``; ``ValueError`` listing the known names otherwise.

    Parameters
    ----------
    name : str
        Entry name.
    """
    try:
        return CYCLE_CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"controller = {name!r} is not allowed: must be one of "
                         f"{list(CYCLE_CONTROLLERS)}") from None
