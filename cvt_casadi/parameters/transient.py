"""Parameters of the transient belt-element variator of seed 000 (Bhate 2009, init.m)."""

from __future__ import annotations

import dataclasses
import math

from .base import Parameters, as_real, quantity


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
    sheave_mass: float = quantity("kg", low=0.0, description="movable sheave (with piston) mass")
    sheave_damping: float = quantity("N s/m", low=0.0, low_inclusive=True,
                                     description="equivalent viscous resistance of sheave "
                                                 "and actuator (oil flow, seals)")
    actuator_time_constant: float = quantity("s", low=0.0,
                                             description="first-order lag of axial force")
    band_offset: float = quantity("m", low=0.0, high=0.01, low_inclusive=True,
                                  description="band pack radius above the element pitch line")
    radial_inertia_factor: float = quantity("-", low=0.0, high=1.0, default=1.0,
                                            description="scales the belt's radial inertia "
                                                        "m r r_ddot (1 = physical; -> 0 gives "
                                                        "the thesis' quasi-static closure)")
    lower_limit_factor: float = quantity("-", low=1.0, high=2.0, low_inclusive=True,
                                         default=1.1,
                                         description="forced steady state at this x r_min")
    upper_limit_factor: float = quantity("-", low=0.5, high=1.0, default=0.9,
                                         description="forced steady state at this x r_max")
    sliding_speed_width: float = quantity("m/s", low=0.0, high=1.0, default=1e-3,
                                          description="stick/slip regularisation of "
                                                      "belt-pulley sliding")
    band_sliding_width: float = quantity("m/s", low=0.0, high=1.0, default=1e-3,
                                         description="regularisation of band-element sliding")
    force_floor_width: float = quantity("N", low=0.0, high=1e3, default=10.0,
                                        description="width of the T, Q >= 0 floors")
    self_locking_margin: float = quantity("-", low=0.0, high=0.5, default=1e-3,
                                          description="guard: lambda_2 must stay above this")
    speed_floor: float = quantity("rad/s", low=0.0, high=100.0, default=1.0,
                                  description="guard: a pulley slower than this has stalled")
    deformation_amplitude: float = quantity(
        "rad", low=0.0, high=0.05, low_inclusive=True, default=1e-3,
        description="belt closure: Sattler amplitude Delta of the groove-angle sinusoid "
                    "(seed 003 eq. 2.8, 'Delta ~ 1e-3'); sets the creep shift speed")
    wedge_lag_angle: float = quantity(
        "rad", low=0.0, high=10.0, default=0.1,
        description="belt closure: the wedge centre follows the pressure resultant within "
                    "this pulley rotation (assumption: a fast lag that picks the stable root)")
    sliding_front_width: float = quantity(
        "rad", low=0.0, high=1.0, low_inclusive=True, default=0.2,
        description="belt closure: wrap angle over which a front of the deformation "
                    "sliding is smoothed (assumption: Coulomb regularisation in angle)")
    gross_slip_limit: float = quantity(
        "-", low=0.0, high=1.0, default=0.05,
        description="belt closure guard: |belt slip| beyond this is gross slip (assumption: "
                    "push belts peak in traction at 1-2 % slip)")
    stall_speed: float = quantity(
        "rad/s", low=0.0, high=1e3, default=10.0,
        description="belt closure guard: a pulley slower than this has stalled (assumption: "
                    "~100 rpm, where the slip u = (V - w R) / (w R) loses its meaning)")
    wrap_nodes: int = quantity("-", low=2, high=2000, default=16,
                               description="belt closure: intervals of each wrap's grid")
    slip_parameter_band: tuple[float, float] = dataclasses.field(
        default=(0.05, 5.0), metadata={"description": "tracked-element guard: a slip "
                                       "parameter outside this band [-] is gross slip"})

    def _check_relations(self) -> None:
        if int(self.wrap_nodes) != self.wrap_nodes:
            raise ValueError(f"TransientVariatorParams.wrap_nodes = {self.wrap_nodes!r} must "
                             "be an integer in [2, 2000]")
        band = self.slip_parameter_band
        if (not isinstance(band, (tuple, list)) or len(band) != 2
                or any(as_real(v) is None for v in band)
                or not 0 < band[0] < band[1] < math.inf):
            raise ValueError(f"TransientVariatorParams.slip_parameter_band = {band!r} must be "
                             "two finite numbers 0 < low < high")
        if not self.min_radius < self.max_radius < self.center_distance:
            raise ValueError(
                f"TransientVariatorParams: need min_radius < max_radius < center_distance; "
                f"got {self.min_radius} m, {self.max_radius} m, {self.center_distance} m")
        if self.lower_limit_factor * self.min_radius >= self.upper_limit_factor * self.max_radius:
            raise ValueError("TransientVariatorParams: the forced-steady-state band "
                             "[lower_limit_factor r_min, upper_limit_factor r_max] is empty")

    @property
    def wedge_margin(self) -> float:
        """``sin(beta) - mu_b cos(beta)``: the wedge self-locks when this is <= 0."""
        import math

        return (math.sin(self.sheave_half_angle)
                - self.pulley_friction_coefficient * math.cos(self.sheave_half_angle))


@dataclasses.dataclass(frozen=True)
class TransientCase(Parameters):
    """Loading and initial conditions of one transient run (seed 000, init.m / main program)."""

    primary_radius: float = quantity("m", low=0.0, description="r1 at t = 0")
    secondary_radius: float = quantity("m", low=0.0, description="r2 at t = 0")
    secondary_force: float = quantity("N", low=0.0,
                                      description="Fz2, secondary axial force (Mode B)")
    input_torque: float = quantity("N m", low=0.0, low_inclusive=True, description="tin")
    load_torque: float = quantity("N m", low=0.0, low_inclusive=True, description="tld")
    secondary_speed: float = quantity("rad/s", low=0.0, description="w2 at t = 0")
    secondary_radial_velocity: float = quantity("m/s", description="r2dot at t = 0")
    slip_parameter: float = quantity("-", low=0.0, high=2.0, description="v at t = 0")
    secondary_compression: float = quantity("N", low=0.0, low_inclusive=True,
                                            description="Q2 at t = 0")
    tension_ratio: float = quantity("-", low=0.0, description="T1 = ratio * T2 at t = 0")
    compression_ratio: float = quantity("-", low=0.0, description="Q1 = ratio * Q2 at t = 0")
    primary_speed: float = quantity("rad/s", low=0.0,
                                    description="prescribed w1 of the constant-speed mode "
                                                "(Mode A)")
