"""Parameters of the control-oriented variator (DESIGN.md section 4; seeds 001, 003, 004)."""

from __future__ import annotations

import dataclasses
import math
import re

from .. import geometry
from .base import Parameters, as_real, choice, quantity

SHIFT_LAWS = ("ide", "cmm_creep", "cmm", "cmm_smooth")

# geometry's symbols -> the fields they come from (for cross-field error messages)
_FIELD_OF = {"r_p_min": "primary_min_radius", "r_s_min": "secondary_min_radius",
             "r_p_max": "primary_max_radius", "r_s_max": "secondary_max_radius"}


@dataclasses.dataclass(frozen=True)
class VariatorParams(Parameters):
    """Control-oriented push-belt variator: geometry, traction curve, shift law, inertias,
    torque losses.

    The traction curve ``lambda(nu)`` is a magic-formula curve whose peak value and peak slip
    are given at three anchor ratios (low, medium, overdrive, as in seed 001 Fig. 12 after
    Bonsen et al.) and interpolated quadratically in ``ln(ratio)``.
    """

    center_distance: float = quantity("m", low=0.0, description="pulley centre distance a")
    belt_length: float = quantity("m", low=0.0, description="belt pitch length L")
    primary_min_radius: float = quantity("m", low=0.0, description="minimum primary radius")
    secondary_min_radius: float = quantity("m", low=0.0, description="minimum secondary radius")
    sheave_half_angle: float = quantity("rad", low=0.0, high=math.pi / 4,
                                        description="sheave half-angle beta")
    friction_coefficient: float = quantity("-", low=0.0, high=0.5,
                                           description="belt-pulley friction mu in T_max")
    primary_inertia: float = quantity("kg m^2", low=0.0,
                                      description="inertia on the primary shaft")
    secondary_inertia: float = quantity("kg m^2", low=0.0,
                                        description="inertia on the secondary shaft")
    traction_anchor_ratios: tuple[float, float, float] = dataclasses.field(
        metadata={"description": "geometric ratios (low, medium, overdrive) of the anchors [-]"})
    traction_peaks: tuple[float, float, float] = dataclasses.field(
        metadata={"description": "peak traction coefficient at the anchor ratios [-]"})
    traction_peak_slips: tuple[float, float, float] = dataclasses.field(
        metadata={"description": "slip at the traction peak at the anchor ratios [-]"})
    traction_shape: float = quantity("-", low=1.0, high=2.0,
                                     description="magic-formula C: macro-slip level "
                                                 "lambda(inf)/peak = sin(C pi/2)")
    shift_law: str = choice(SHIFT_LAWS, description="shift-rate law")
    shift_gain: float = quantity("1/(N rad)", low=0.0,
                                 description="Ide gain k: di/dt = -k w_p (F_p - kappa F_s)")
    creep_shift_gain: float = quantity("1/rad", low=0.0,
                                       description="CMM creep gain: di/dt = -k w_p ln(F_p/F_p*)")
    thrust_ratio_coefficient: float = quantity("-", low=0.0, high=5.0, low_inclusive=True,
                                               description="c in kappa = ratio^(c tau)")
    loss_friction_coefficient: float = quantity(
        "-", low=0.0, high=0.05, low_inclusive=True,
        description="zeta: sliding/bearing loss torque zeta F_j R_j / cos(beta) per pulley")
    loss_ratio_sensitivity: float = quantity(
        "-", low=0.0, high=10.0, low_inclusive=True,
        description="k_i: sliding loss grows as 1 + k_i ln^2(ratio)")
    loss_torque_fraction: float = quantity(
        "-", low=0.0, high=0.2, low_inclusive=True,
        description="c_T: loss torque c_T |T_p| on the primary")
    loss_drag_coefficient: float = quantity(
        "N m s/rad", low=0.0, high=0.1, low_inclusive=True,
        description="c_v: seal and oil drag c_v w on each shaft")
    primary_max_radius: float = quantity("m", low=0.0, default=math.inf,
                                         allow_inf=True,
                                         description="maximum primary radius (inf: no limit)")
    secondary_max_radius: float = quantity("m", low=0.0, default=math.inf,
                                           allow_inf=True,
                                           description="maximum secondary radius (inf: none)")
    ratio_stop_width: float = quantity("-", low=0.0, high=0.2, default=0.01,
                                       description="smoothing width of the ratio end stops")
    slip_speed_width: float = quantity("rad/s", low=0.0, high=50.0, default=1.0,
                                       description="regularisation of |w_p| in slip and shift")
    shift_direction_width: float = quantity("1/s", low=0.0, high=1.0, default=1e-3,
                                            description="smoothing of the shift direction")
    force_floor: float = quantity("N", low=0.0, high=1e4, default=100.0,
                                  description="regularisation of forces in ln(F_p/F_p*) "
                                              "and in the torque-ratio denominators")
    capacity_force_width: float = quantity("N", low=0.0, high=1e4, default=100.0,
                                           description="smoothing of min(F_p, F_s) in the "
                                                       "binding torque capacity")

    def _check_relations(self) -> None:
        owner = type(self).__name__
        for name in ("traction_anchor_ratios", "traction_peaks", "traction_peak_slips"):
            value = getattr(self, name)
            if (not isinstance(value, (tuple, list)) or len(value) != 3
                    or any(as_real(v) is None for v in value)
                    or not all(0 < v < math.inf for v in value)):
                raise ValueError(f"{owner}.{name} = {value!r} must be three finite "
                                 "numbers > 0")
        lo, med, od = self.traction_anchor_ratios
        if not lo > med > od:
            raise ValueError(f"{owner}.traction_anchor_ratios = {self.traction_anchor_ratios!r}"
                             " must be decreasing (low > medium > overdrive)")
        if max(self.traction_peaks) > 0.5 or max(self.traction_peak_slips) > 0.5:
            raise ValueError(f"{owner}: traction peaks and peak slips must be <= 0.5")
        try:
            geometry.ratio_range(self.belt_length, self.center_distance,
                                 self.primary_min_radius, self.secondary_min_radius,
                                 self.primary_max_radius, self.secondary_max_radius)
        except ValueError as err:  # geometry speaks in symbols: name the fields
            text = re.sub(r"\b(r_[ps]_(?:min|max))\b", lambda m: _FIELD_OF[m.group(1)],
                          str(err))
            raise ValueError(f"{owner}: {text}") from None

    @property
    def ratio_limits(self) -> tuple[float, float]:
        """Admissible geometric ratio range ``(i_min, i_max)`` from the geometry."""
        return geometry.ratio_range(self.belt_length, self.center_distance,
                                    self.primary_min_radius, self.secondary_min_radius,
                                    self.primary_max_radius, self.secondary_max_radius)
