"""PI ratio controller acting on the primary clamping force, with anti-windup.

The shift law of the variator (``di/dt = |w_p| s(F_p)``, DESIGN.md section 4) makes the
primary-force offset from the equilibrium ``kappa F_s`` a rate command.  The controller
therefore uses the thrust-ratio formula of the variator component as feedforward and a PI on
the ratio error, scheduled with ``1 / (|w_p| ds/dF_p)`` so the closed loop has the same
bandwidth at every primary speed; the sensitivity ``ds/dF_p`` comes from the component's shift
law by automatic differentiation (Ide or CMM creep law alike).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import casadi as cs

from cvt_casadi._math import smooth_abs
from cvt_casadi.components import variator as var
from cvt_casadi.parameters import Parameters, VariatorParams, quantity


@dataclasses.dataclass(frozen=True)
class RatioPIGains(Parameters):
    """Ratio loop: bandwidth, integral corner and anti-windup."""

    bandwidth: float = quantity("rad/s", low=0.0, default=3.0,
                                description="closed-loop ratio bandwidth")
    integral_corner: float = quantity("rad/s", low=0.0, low_inclusive=True, default=0.5,
                                      description="PI zero (integral gain / proportional gain)")
    anti_windup: float = quantity("1/s", low=0.0, low_inclusive=True, default=5.0,
                                  description="back-calculation gain of the integrator")
    speed_floor: float = quantity("rad/s", low=0.0, default=50.0,
                                  description="primary speed below which the gain stops rising")


@functools.lru_cache(maxsize=32)
def _sensitivity_function(variator: VariatorParams) -> cs.Function:
    """``(i, F_p, F_s, tau) -> -d/dF_p [(di/dt) / |w_p|]`` by CasADi AD of the shift law."""
    i, f_p, f_s, tau = (cs.SX.sym(n) for n in ("i", "F_p", "F_s", "tau"))
    law = var.shift_law(i, f_p, f_s, tau, variator)
    return cs.Function("shift_sensitivity", [i, f_p, f_s, tau], [-cs.jacobian(law, f_p)])


def shift_sensitivity(ratio: Any, primary_force: Any, secondary_force: Any, torque_ratio: Any,
                      variator: VariatorParams) -> Any:
    """``-d(di/dt)/dF_p / |w_p|`` [1/(N rad)] of the variator's shift law at a point.

    Taken from the component's formula by automatic differentiation (not re-derived): the
    Ide gain ``k`` for ``shift_law="ide"``, ``k_c / (F_p + F_0)`` for ``"cmm_creep"`` and
    ``k_c(i, tau) / (F_p + F_0)`` with the creep gain of the CMM table for ``"cmm"``.

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio [-].
    primary_force : float, array or casadi expression
        Primary clamping force [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force [N].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` [-].
    variator : VariatorParams
        Variator parameters.
    """
    out = _sensitivity_function(variator)(ratio, primary_force, secondary_force, torque_ratio)
    return float(out) if isinstance(out, cs.DM) else out


def proportional_force_gain(primary_speed: Any, variator: VariatorParams,
                            gains: RatioPIGains, *, ratio: Any = 1.0,
                            primary_force: Any = 1e4, secondary_force: Any = 1e4,
                            torque_ratio: Any = 0.0) -> Any:
    """Force per unit ratio error ``bandwidth / (s |w_p|)`` [N].

    ``s`` is :func:`shift_sensitivity` at the operating point given by the keywords (the
    Ide law's ``s = k`` does not depend on it; the creep law's does: pass the equilibrium
    force); ``|w_p|`` is smoothed with ``gains.speed_floor``.

    Parameters
    ----------
    primary_speed : float, array or casadi expression
        Primary speed [rad/s].
    variator : VariatorParams
        Variator parameters.
    gains : RatioPIGains
        PI gains (bandwidth, integral corner).
    ratio : float, array or casadi expression
        Geometric ratio [-].
    primary_force : float, array or casadi expression
        Primary clamping force [N].
    secondary_force : float, array or casadi expression
        Secondary clamping force [N].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` [-].
    """
    speed = smooth_abs(primary_speed, gains.speed_floor)
    sensitivity = shift_sensitivity(ratio, primary_force, secondary_force, torque_ratio,
                                    variator)
    return gains.bandwidth / (sensitivity * speed)


def primary_force_command(ratio_target: Any, ratio: Any, error_integral: Any,
                          equilibrium_force: Any, gain: Any, gains: RatioPIGains) -> Any:
    """Primary clamping force [N]: ``kappa F_s - K (e + w_i int e)``, ``e = i_target - i``.

    ``gain`` is :func:`proportional_force_gain` [N].  A positive error (ratio too low:
    downshift wanted) lowers the primary force.

    Parameters
    ----------
    ratio_target : float or casadi expression
        Target ratio [-].
    ratio : float, array or casadi expression
        Geometric ratio [-].
    error_integral : float or casadi expression
        Integral of the ratio error [s].
    equilibrium_force : float or casadi expression
        Feedforward force ``kappa F_s`` [N].
    gain : float or casadi expression
        Force per unit ratio error [N] (:func:`proportional_force_gain`).
    gains : RatioPIGains
        PI gains (bandwidth, integral corner).
    """
    error = ratio_target - ratio
    return equilibrium_force - gain * (error + gains.integral_corner * error_integral)


def primary_radius(ratio: Any, variator: VariatorParams) -> Any:
    """Primary running radius ``R_p(i)`` [m] of the variator geometry (computed once per
    controller and passed to the formulas below).

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio [-].
    variator : VariatorParams
        Variator parameters.
    """
    from cvt_casadi import geometry

    r_p, _ = geometry.radii_from_ratio(ratio, variator.belt_length, variator.center_distance)
    return r_p


def torque_ratio(primary_torque: Any, secondary_force: Any, radius: Any,
                 variator: VariatorParams) -> Any:
    """``tau = T_p / T_p,max`` [-] from a torque estimate [N m], the secondary force [N] and
    the primary radius [m] (:func:`primary_radius`).

    Parameters
    ----------
    primary_torque : float, array or casadi expression
        Torque estimate on the primary [N m].
    secondary_force : float, array or casadi expression
        Secondary clamping force [N].
    radius : float, array or casadi expression
        Primary running radius [m].
    variator : VariatorParams
        Variator parameters.
    """
    return primary_torque / var.torque_capacity(secondary_force, radius, variator)


def equilibrium_force(ratio: Any, tau: Any, secondary_force: Any,
                      variator: VariatorParams) -> Any:
    """Feedforward ``kappa(i, tau) F_s`` [N] from the variator's thrust-ratio formula.

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio [-].
    tau : float, array or casadi expression
        Torque ratio [-].
    secondary_force : float, array or casadi expression
        Secondary clamping force [N].
    variator : VariatorParams
        Variator parameters.
    """
    return var.thrust_ratio(ratio, tau, variator) * secondary_force
