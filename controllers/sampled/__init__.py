"""Sampled-data ratio control: the harness, discrete controller designs and step metrics.

* :mod:`.harness`: :class:`DiscreteController`, :func:`run` (zero-order hold, noise, actuator
  delay; the plant advances by its CVODES step Function), :func:`pressure_actuated`;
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

__all__ = [
    "DEFAULT_HYDRAULICS",
    "DiscreteController",
    "LQRDesign",
    "actuator_limits",
    "check_dt",
    "design_lqr",
    "fuzzy_controller",
    "gain_scheduled_lqr",
    "lqr_controller",
    "pi_controller",
    "pressure_actuated",
    "run",
    "run_metrics",
    "step_metrics",
]
