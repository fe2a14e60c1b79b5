"""Safety-factor clamping of both pulleys (seed 004 section 3.5.2, DESIGN.md, issue 10).

The conventional strategy sizes the clamping force from an estimate of the torque on the
primary shaft with a safety factor ``S_f``.  A push belt can slip at either pulley: referred
to the primary shaft both capacities read ``T_cap,j = 2 mu F_j R_p / cos(beta)``
(:func:`cvt_casadi.components.variator.torque_capacity`), so each pulley needs
``F_j >= F_req = S_f |T| cos(beta) / (2 mu R_p)``
(:func:`~cvt_casadi.components.variator.clamping_force_for_torque`).

* Secondary (the clamping valve): ``F_s = F_req / min(1, kappa) + F_min,s``.  At steady ratio
  the primary force is ``kappa F_s``, so with ``kappa < 1`` (the primary is the weaker pulley)
  the secondary is raised until the primary also holds ``F_req``.
* Primary (the ratio valve): the ratio controller's command is floored at
  ``max(F_req + F_min,p, c_p w_p^2)`` (the centrifugal force is what the cylinder gives at
  zero pressure).  A downshift below that floor is obtained by raising the secondary force
  instead (the *downshift assist* of :mod:`controllers.closed_loop`).
* Torque estimate: the engine torque times the launch device's multiplication, plus the
  inertia torque ``-J_in dw_p/dt`` of everything upstream of the belt
  (:func:`clamping_torque`).  In a fast upshift the engine side decelerates and its inertia
  torque adds to the belt torque (up to twice the engine torque at a tip-out upshift of
  about 1.2 1/s), which an engine-torque-only estimate misses.
* Floors ``F_min,s`` and ``F_min,p``: reserves for torque shocks and estimate errors that do
  not scale with the estimated torque; at near-zero torque they keep both capacities well
  above the belt torque (without them the torque ratio of a pulley clamped with a few hundred
  newtons is above 1 at a few N m of coasting torque: a real, not a numerical, excess).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi._math import smooth_abs, smooth_max
from cvt_casadi.components import variator as var
from cvt_casadi.parameters import Parameters, VariatorParams, quantity


@dataclasses.dataclass(frozen=True)
class ClampingSettings(Parameters):
    """Conventional clamping strategy: safety factor on the estimated primary torque."""

    safety_factor: float = quantity("-", low=1.0, high=3.0, default=1.3,
                                    description="S_f (DESIGN.md: about 1.3)")
    min_force: float = quantity("N", low=0.0, low_inclusive=True, default=4000.0,
                                description="floor of the secondary force (torque shocks)")
    primary_min_force: float = quantity(
        "N", low=0.0, low_inclusive=True, default=1000.0,
        description="reserve of the primary force above its torque requirement")
    thrust_ratio_width: float = quantity("-", low=0.0, default=0.02,
                                         description="smoothing of min(1, kappa)")
    torque_width: float = quantity("N m", low=0.0, default=1.0,
                                   description="smoothing of |T| in the torque estimate")


def required_force(torque: Any, primary_radius: Any, variator: VariatorParams,
                   settings: ClampingSettings) -> Any:
    """Clamping force either pulley needs to hold ``S_f |T|`` [N].

    ``F_req = S_f |T| cos(beta) / (2 mu R_p)`` with the primary radius ``R_p`` [m] (the
    component's :func:`~cvt_casadi.components.variator.clamping_force_for_torque`).

    Parameters
    ----------
    torque : float, array or casadi expression
        Torque to be held [N m].
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    variator : VariatorParams
        Variator parameters (``friction_coefficient``, ``sheave_half_angle``).
    settings : ClampingSettings
        Safety factor, force reserves and smoothing widths.
    """
    return var.clamping_force_for_torque(torque, primary_radius, settings.safety_factor,
                                         variator, settings.torque_width)


def secondary_force_command(primary_torque_estimate: Any, primary_radius: Any,
                            variator: VariatorParams, settings: ClampingSettings,
                            thrust_ratio: Any = 1.0) -> Any:
    """``F_s = S_f |T_p| cos(beta) / (2 mu R_p min(1, kappa)) + F_min`` [N].

    ``thrust_ratio`` is ``kappa = F_p / F_s`` at steady ratio (the ratio controller's
    feedforward); ``min(1, kappa)`` is a smooth minimum (width ``thrust_ratio_width``), never
    above either.  With the default ``kappa = 1`` it is the secondary-only law.

    Parameters
    ----------
    primary_torque_estimate : float, array or casadi expression
        Estimated torque on the primary shaft [N m] (:func:`clamping_torque`).
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    variator : VariatorParams
        Variator parameters (``friction_coefficient``, ``sheave_half_angle``).
    settings : ClampingSettings
        Safety factor, force reserves and smoothing widths.
    thrust_ratio : float, array or casadi expression
        Thrust ratio ``kappa = F_p / F_s`` at steady ratio [-].
    """
    weaker = -smooth_max(-1.0, -thrust_ratio, settings.thrust_ratio_width)
    return (required_force(primary_torque_estimate, primary_radius, variator, settings) / weaker
            + settings.min_force)


def primary_force_floor(primary_torque_estimate: Any, primary_radius: Any,
                        variator: VariatorParams,
                        settings: ClampingSettings, centrifugal_force: Any,
                        width: float = 200.0) -> Any:
    """Lowest primary force the ratio controller may command [N].

    ``max(F_req + F_min,p, F_cf)`` (smooth, width ``width`` [N]): the torque requirement of
    :func:`required_force` plus its reserve, and the centrifugal force ``F_cf = c_p w_p^2``
    the cylinder gives at zero pressure.

    Parameters
    ----------
    primary_torque_estimate : float, array or casadi expression
        Estimated torque on the primary shaft [N m] (:func:`clamping_torque`).
    primary_radius : float, array or casadi expression
        Primary running radius ``R_p`` [m].
    variator : VariatorParams
        Variator parameters (``friction_coefficient``, ``sheave_half_angle``).
    settings : ClampingSettings
        Safety factor, force reserves and smoothing widths.
    centrifugal_force : float, array or casadi expression
        Force of the primary cylinder at zero pressure ``c_p w_p^2`` [N].
    width : float
        Smoothing width of the maximum [N].
    """
    need = (required_force(primary_torque_estimate, primary_radius, variator, settings)
            + settings.primary_min_force)
    return smooth_max(need, centrifugal_force, width)


def clamping_torque(torque_estimate: Any, upstream_inertia: Any, primary_acceleration: Any,
                    settings: ClampingSettings) -> Any:
    """Torque on the primary shaft the clamping is sized for [N m] (a magnitude).

    The belt torque is ``T - J_in dw_p/dt`` (``T``: engine torque after the launch device,
    ``J_in``: inertia upstream of the belt [kg m^2], ``dw_p/dt`` [rad/s^2]).  Returned:
    ``max(|T|, |T - J_in dw_p/dt|)`` (smooth), so an error in the acceleration estimate can
    only raise the force above the engine-torque-only law.

    Parameters
    ----------
    torque_estimate : float, array or casadi expression
        Engine torque after the launch device [N m].
    upstream_inertia : float, array or casadi expression
        Inertia upstream of the belt ``J_in`` [kg m^2].
    primary_acceleration : float, array or casadi expression
        Primary acceleration ``dw_p/dt`` [rad/s^2].
    settings : ClampingSettings
        Safety factor, force reserves and smoothing widths.
    """
    width = settings.torque_width
    return smooth_max(smooth_abs(torque_estimate, width),
                      smooth_abs(torque_estimate - upstream_inertia * primary_acceleration,
                                 width), width)
