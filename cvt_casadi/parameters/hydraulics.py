"""Parameters of the hydraulic actuation (seed 004 section 3.5.1; DESIGN.md section 4).

Seed 004 models the hydraulic control unit in AMESim (Fig. 2a) with a ratio control valve
(primary cylinder) and a clamping-force control valve (secondary cylinder) but gives no
numbers; every value of :func:`passenger_car_hydraulics` is therefore a documented
assumption for a push-belt CVT of a 1.5-2 L car.

Geometry helpers (:func:`annulus_area`, :func:`centrifugal_coefficient`) turn cylinder radii
into the piston area and the centrifugal-force coefficient the component uses.
"""

from __future__ import annotations

import dataclasses
import math

from .base import Parameters, quantity

BAR = 1.0e5  # Pa per bar
CM3_PER_REV = 1.0e-6 / (2.0 * math.pi)  # m^3/rad per cm^3/rev


@dataclasses.dataclass(frozen=True)
class HydraulicsParams(Parameters):
    """Primary/secondary cylinders, their control valves, line pressure and pump.

    Clamping force of a cylinder: ``F = p A + c w^2 + F_spring`` (DESIGN.md section 4), with
    the centrifugal coefficient ``c`` from :func:`centrifugal_coefficient`.  Each cylinder
    pressure follows its command through a first-order valve lag; commands are saturated
    smoothly to ``[0, max_pressure]``.
    """

    primary_piston_area: float = quantity("m^2", low=0.0, high=0.1,
                                          description="effective primary piston area A_p")
    secondary_piston_area: float = quantity("m^2", low=0.0, high=0.1,
                                            description="effective secondary piston area A_s")
    primary_centrifugal_coefficient: float = quantity(
        "N s^2/rad^2", low=0.0, high=1.0, low_inclusive=True,
        description="c_p in F_cf = c_p w_p^2 (rotating oil in the primary cylinder)")
    secondary_centrifugal_coefficient: float = quantity(
        "N s^2/rad^2", low=0.0, high=1.0, low_inclusive=True,
        description="c_s in F_cf = c_s w_s^2 (rotating oil in the secondary cylinder)")
    secondary_spring_force: float = quantity("N", low=0.0, high=2e4, low_inclusive=True,
                                             description="secondary return-spring force")
    primary_valve_time_constant: float = quantity(
        "s", low=0.0, high=1.0, description="time constant of the ratio control valve "
                                            "(primary pressure)")
    secondary_valve_time_constant: float = quantity(
        "s", low=0.0, high=1.0, description="time constant of the clamping-force control "
                                            "valve (secondary pressure)")
    max_pressure: float = quantity("Pa", low=0.0, high=3e7,
                                   description="maximum line pressure (relief valve)")
    line_pressure_margin: float = quantity(
        "Pa", low=0.0, high=5e6, low_inclusive=True,
        description="line pressure above the larger cylinder pressure")
    pump_displacement: float = quantity("m^3/rad", low=0.0, high=1e-4,
                                        description="fixed pump displacement per radian")
    pump_volumetric_efficiency: float = quantity("-", low=0.0, high=1.0,
                                                 description="delivered / theoretical flow")
    pump_mechanical_efficiency: float = quantity(
        "-", low=0.0, high=1.0, description="hydraulic torque V p / actual torque")
    pump_drag_torque: float = quantity("N m", low=0.0, high=50.0, low_inclusive=True,
                                       description="pressure-independent pump drag torque")
    pressure_width: float = quantity(
        "Pa", low=0.0, high=1e6, default=2.0e4,
        description="smoothing width of the pressure saturation and of max(p_p, p_s)")
    pump_speed_width: float = quantity(
        "rad/s", low=0.0, high=100.0, default=1.0,
        description="smoothing width of the sign of the engine speed in the drag torque")

    @property
    def primary_force_limits(self) -> tuple[float, float]:
        """Primary clamping-force range at standstill ``(0, p_max A_p)`` [N]; the centrifugal
        term ``c_p w_p^2`` adds to both ends when the pulley turns."""
        return 0.0, self.max_pressure * self.primary_piston_area

    @property
    def secondary_force_limits(self) -> tuple[float, float]:
        """Secondary clamping-force range at standstill ``(F_spring, p_max A_s + F_spring)``
        [N]; the centrifugal term ``c_s w_s^2`` adds to both ends when the pulley turns."""
        spring = self.secondary_spring_force
        return spring, self.max_pressure * self.secondary_piston_area + spring

    def _check_relations(self) -> None:
        owner = type(self).__name__
        if self.line_pressure_margin >= self.max_pressure:
            raise ValueError(
                f"{owner}.line_pressure_margin = {self.line_pressure_margin!r} Pa must be "
                f"< max_pressure = {self.max_pressure!r} Pa")
        if self.pressure_width > 0.01 * self.max_pressure:
            raise ValueError(
                f"{owner}.pressure_width = {self.pressure_width!r} Pa must be <= 1 % of "
                f"max_pressure = {self.max_pressure!r} Pa")


def _check_radii(inner_radius: float, outer_radius: float, chambers: int) -> None:
    if not (math.isfinite(inner_radius) and 0.0 <= inner_radius):
        raise ValueError(f"inner_radius = {inner_radius!r} m is out of range: must be >= 0")
    if not (math.isfinite(outer_radius) and inner_radius < outer_radius <= 0.5):
        raise ValueError(f"outer_radius = {outer_radius!r} m is out of range: must be "
                         f"inner_radius ({inner_radius!r}) < value <= 0.5")
    if isinstance(chambers, bool) or not isinstance(chambers, int) or chambers < 1:
        raise ValueError(f"chambers = {chambers!r} is out of range: must be an integer >= 1")


def annulus_area(inner_radius: float, outer_radius: float, chambers: int = 1) -> float:
    """Piston area of ``chambers`` equal annular chambers, ``n pi (r_o^2 - r_i^2)`` [m^2].

    Parameters
    ----------
    inner_radius, outer_radius : float
        Seal radii of the annulus [m].
    chambers : int
        Number of equal chambers acting in parallel (2 for a double piston).
    """
    _check_radii(inner_radius, outer_radius, chambers)
    return chambers * math.pi * (outer_radius**2 - inner_radius**2)


def centrifugal_coefficient(oil_density: float, inner_radius: float, outer_radius: float,
                            chambers: int = 1) -> float:
    """Centrifugal-force coefficient ``c`` of rotating oil, ``F_cf = c w^2`` [N s^2/rad^2].

    Oil enters through the shaft's centre bore, where the supply pressure is measured; oil
    rotating with the cylinder at ``w`` adds ``rho w^2 r^2 / 2`` at radius ``r``.  Integrated
    over the annular piston ``r_i <= r <= r_o`` of each chamber,

        ``F_cf = int rho w^2 r^2 / 2 * 2 pi r dr = rho pi w^2 (r_o^4 - r_i^4) / 4``.

    Parameters
    ----------
    oil_density : float
        Density of the transmission fluid [kg/m^3].
    inner_radius, outer_radius : float
        Seal radii of the annulus [m].
    chambers : int
        Number of equal chambers (2 for a double piston).
    """
    if not (math.isfinite(oil_density) and 0.0 < oil_density <= 2000.0):
        raise ValueError(f"oil_density = {oil_density!r} kg/m^3 is out of range: must be "
                         "0 < value <= 2000")
    _check_radii(inner_radius, outer_radius, chambers)
    return chambers * oil_density * math.pi * (outer_radius**4 - inner_radius**4) / 4.0


def passenger_car_hydraulics(**changes: float) -> HydraulicsParams:
    """Hydraulic actuation of the seed 004 car (all values are assumptions, see comments).

    Seed 004 (section 3.5.1, Fig. 2a) names the valves but gives no numbers.  The sizes are
    typical of a push-belt CVT for 1.5-2 L engines: the secondary cylinder makes
    ``A_s p_max = 51 kN`` at the pressure limit (the clamping force for 115 N m at the
    lowest primary radius with a safety factor 1.3 is about 27 kN, twice that leaves room for
    converter torque multiplication); the double primary piston has 1.5 times the secondary
    area so the primary can hold and upshift the ratio at a lower pressure than the secondary.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    oil_density = 850.0  # assumption: ATF/CVTF at operating temperature [kg/m^3]
    # assumption: double primary piston, two chambers r_i = 30 mm, r_o = 56 mm
    primary = dict(inner_radius=0.030, outer_radius=0.056, chambers=2)
    # assumption: single secondary piston r_i = 25 mm, r_o = 60 mm
    secondary = dict(inner_radius=0.025, outer_radius=0.060, chambers=1)
    values = dict(
        primary_piston_area=annulus_area(**primary),  # 0.0140 m^2
        secondary_piston_area=annulus_area(**secondary),  # 0.00935 m^2
        primary_centrifugal_coefficient=centrifugal_coefficient(oil_density, **primary),
        secondary_centrifugal_coefficient=centrifugal_coefficient(oil_density, **secondary),
        secondary_spring_force=1000.0,  # assumption: keeps the belt clamped when drained [N]
        primary_valve_time_constant=0.03,  # assumption: ratio control valve, 20-50 ms [s]
        secondary_valve_time_constant=0.04,  # assumption: clamping valve, larger volume [s]
        max_pressure=55.0 * BAR,  # assumption: relief valve at 55 bar
        line_pressure_margin=3.0 * BAR,  # assumption: regulator keeps 3 bar above demand
        pump_displacement=10.0 * CM3_PER_REV,  # assumption: 10 cm^3/rev gear pump on engine
        pump_volumetric_efficiency=0.90,  # assumption: typical gear pump at 20-40 bar
        pump_mechanical_efficiency=0.90,  # assumption: typical gear pump
        pump_drag_torque=1.0,  # assumption: seal and gear-mesh drag [N m]
    )
    values.update(changes)
    return HydraulicsParams(**values)
