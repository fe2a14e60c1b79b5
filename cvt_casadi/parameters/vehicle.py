"""Parameters of the vehicle body, road loads and driveline (seeds 001 eqs. 62-68, 004)."""

from __future__ import annotations

import dataclasses

from .base import Parameters, quantity


@dataclasses.dataclass(frozen=True)
class VehicleParams(Parameters):
    """Vehicle body and road-load coefficients."""

    mass: float = quantity("kg", low=0.0, description="vehicle mass M")
    frontal_area: float = quantity("m^2", low=0.0, description="frontal area A")
    drag_coefficient: float = quantity("-", low=0.0, high=2.0, description="C_D")
    rolling_resistance_coefficient: float = quantity("-", low=0.0, high=0.1,
                                                     low_inclusive=True, description="f")
    wheel_radius: float = quantity("m", low=0.0, high=1.0, description="rolling radius r_w")
    air_density: float = quantity("kg/m^3", low=0.0, high=2.0, description="rho_air")


@dataclasses.dataclass(frozen=True)
class DrivelineParams(Parameters):
    """Final drive, differential and wheels."""

    final_drive_ratio: float = quantity("-", low=0.0, high=20.0, description="i_0")
    final_drive_efficiency: float = quantity("-", low=0.0, high=1.0, description="eta_0")
    wheel_inertia: float = quantity("kg m^2", low=0.0,
                                    description="inertia of all wheels with hubs and shafts")
