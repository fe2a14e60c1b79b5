"""Parameters of the transient belt-element variator of seed 000 (Bhate 2009, init.m)."""

from __future__ import annotations

import dataclasses

from .base import Parameters, quantity


@dataclasses.dataclass(frozen=True)
class TransientVariatorParams(Parameters):
    """Geometry and material data of the belt-element model (seed 000, Fig. 12 / init.m)."""

    center_distance: float = quantity("m", low=0.0, description="cd")
    primary_inertia: float = quantity("kg m^2", low=0.0, description="idr, driver pulley")
    secondary_inertia: float = quantity("kg m^2", low=0.0, description="idn, driven pulley")
    band_friction_coefficient: float = quantity("-", low=0.0, high=1.0,
                                                description="mua, element-band friction")
    pulley_friction_coefficient: float = quantity("-", low=0.0, high=1.0,
                                                  description="mub, element-pulley friction")
    band_mass_per_length: float = quantity("kg/m", low=0.0, description="rhob")
    element_mass_per_length: float = quantity("kg/m", low=0.0, description="rhoe")
    sheave_half_angle: float = quantity("rad", low=0.0, high=0.8, description="beta")
    min_radius: float = quantity("m", low=0.0, description="r_min of both pulleys")
    max_radius: float = quantity("m", low=0.0, description="r_max of both pulleys")

    def _check_relations(self) -> None:
        if not self.min_radius < self.max_radius < self.center_distance:
            raise ValueError(
                f"TransientVariatorParams: need min_radius < max_radius < center_distance; "
                f"got {self.min_radius} m, {self.max_radius} m, {self.center_distance} m")


@dataclasses.dataclass(frozen=True)
class TransientCase(Parameters):
    """Loading and initial conditions of one transient run (seed 000, init.m / main program)."""

    primary_radius: float = quantity("m", low=0.0, description="r1 at t = 0")
    secondary_radius: float = quantity("m", low=0.0, description="r2 at t = 0")
    driven_axial_force: float = quantity("N", low=0.0, description="Fz2")
    input_torque: float = quantity("N m", low=0.0, low_inclusive=True, description="tin")
    load_torque: float = quantity("N m", low=0.0, low_inclusive=True, description="tld")
    secondary_speed: float = quantity("rad/s", low=0.0, description="w2 at t = 0")
    secondary_radial_velocity: float = quantity("m/s", description="r2dot at t = 0")
    slip_parameter: float = quantity("-", low=0.0, high=2.0, description="v at t = 0")
    secondary_compression: float = quantity("N", low=0.0, low_inclusive=True,
                                            description="Q2 at t = 0")
    tension_ratio: float = quantity("-", low=0.0, description="T1 = ratio * T2 at t = 0")
    compression_ratio: float = quantity("-", low=0.0, description="Q1 = ratio * Q2 at t = 0")
    driver_speed: float = quantity("rad/s", low=0.0,
                                   description="prescribed w1 of the constant-speed mode")
