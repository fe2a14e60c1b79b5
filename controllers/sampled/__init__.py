"""Sampled-data ratio control: the harness, discrete controller designs and step metrics.

* :mod:`.harness`: :class:`DiscreteController`, :func:`run` (zero-order hold, noise, actuator
  delay; the plant advances by its CVODES step Function), :func:`pressure_actuated`;
* :mod:`.stepwise`: :class:`SampledController` (any Python controller, with a reference
  preview and per-step statistics), :func:`as_sampled`, :func:`run_stepwise` (one
  ``Simulator.step`` per sample);
* :mod:`.designs`: PI, fuzzy, LQR and gain-scheduled LQR controllers, actuator limits from the
  hydraulics parameters;
* :mod:`.metrics`: :func:`step_metrics` (per step, with a ``preview`` window) and
  :func:`run_metrics` (whole run).
"""

from .designs import (
    DEFAULT_HYDRAULICS,
    LQRDesign,
    actuator_limits,
    design_lqr,
    fuzzy_controller,
    gain_scheduled_lqr,
    lqr_controller,
    pi_controller,
)
from .harness import DiscreteController, check_dt, pressure_actuated, run
from .metrics import run_metrics, step_metrics
from .stepwise import ControllerError, SampledController, as_sampled, run_stepwise

__all__ = [
    "DEFAULT_HYDRAULICS",
    "ControllerError",
    "DiscreteController",
    "LQRDesign",
    "SampledController",
    "actuator_limits",
    "as_sampled",
    "check_dt",
    "design_lqr",
    "fuzzy_controller",
    "gain_scheduled_lqr",
    "lqr_controller",
    "pi_controller",
    "pressure_actuated",
    "run",
    "run_metrics",
    "run_stepwise",
    "step_metrics",
]
