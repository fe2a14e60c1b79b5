"""PI ratio controller acting on the primary clamping force, with anti-windup.

The shift law of the variator (``di/dt = -k w_p (F_p - kappa F_s)``, DESIGN.md section 4)
makes the primary-force offset from the equilibrium ``kappa F_s`` a rate command.  The
controller therefore uses the thrust-ratio formula of the variator component as feedforward and
a PI on the ratio error, scheduled with ``1 / (k w_p)`` so the closed loop has the same
bandwidth at every primary speed.
"""

from __future__ import annotations

import dataclasses
from typing import Any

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


def proportional_force_gain(primary_speed: Any, variator: VariatorParams,
                            gains: RatioPIGains) -> Any:
    """Force per unit ratio error ``bandwidth / (k |w_p|)`` [N] (Ide gain ``k``)."""
    speed = smooth_abs(primary_speed, gains.speed_floor)
    return gains.bandwidth / (variator.shift_gain * speed)


def primary_force_command(ratio_target: Any, ratio: Any, error_integral: Any,
                          equilibrium_force: Any, primary_speed: Any,
                          variator: VariatorParams, gains: RatioPIGains) -> Any:
    """Primary clamping force [N]: ``kappa F_s - K (e + w_i int e)``, ``e = i_target - i``.

    A positive error (ratio too low: downshift wanted) lowers the primary force.
    """
    k = proportional_force_gain(primary_speed, variator, gains)
    error = ratio_target - ratio
    return equilibrium_force - k * (error + gains.integral_corner * error_integral)


def equilibrium_force(ratio: Any, primary_torque: Any, secondary_force: Any,
                      variator: VariatorParams) -> Any:
    """Feedforward ``kappa(i, tau) F_s`` [N] from the variator's thrust-ratio formula."""
    r_p, _ = _radii(ratio, variator)
    tau = primary_torque / var.torque_capacity(secondary_force, r_p, variator)
    return var.thrust_ratio(ratio, tau, variator) * secondary_force


def _radii(ratio: Any, variator: VariatorParams):
    from cvt_casadi import geometry

    return geometry.radii_from_ratio(ratio, variator.belt_length, variator.center_distance)
