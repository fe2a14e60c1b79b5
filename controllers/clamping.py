"""Safety-factor clamping of the secondary pulley (seed 004 section 3.5.2, DESIGN.md)."""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi import geometry
from cvt_casadi.components import variator as var
from cvt_casadi.parameters import Parameters, VariatorParams, quantity


@dataclasses.dataclass(frozen=True)
class ClampingSettings(Parameters):
    """Conventional clamping strategy: safety factor on the estimated primary torque."""

    safety_factor: float = quantity("-", low=1.0, high=3.0, default=1.3,
                                    description="S_f (DESIGN.md: about 1.3)")
    min_force: float = quantity("N", low=0.0, low_inclusive=True, default=4000.0,
                                description="floor of the secondary force (torque shocks)")


def secondary_force_command(primary_torque_estimate: Any, ratio: Any,
                            variator: VariatorParams, settings: ClampingSettings) -> Any:
    """``F_s = S_f |T_p| cos(beta) / (2 mu R_p) + F_min`` [N] (variator component formula)."""
    r_p, _ = geometry.radii_from_ratio(ratio, variator.belt_length, variator.center_distance)
    return (var.clamping_force_for_torque(primary_torque_estimate, r_p,
                                          settings.safety_factor, variator)
            + settings.min_force)
