"""Parameters of the tyre, brakes, road loads and driveline losses (seeds 001, 004).

These complement :class:`~cvt_casadi.parameters.vehicle.VehicleParams` (mass, frontal
area, drag and rolling-resistance coefficients, wheel radius, air density) and
:class:`~cvt_casadi.parameters.vehicle.DrivelineParams` (final drive ratio and efficiency,
wheel inertia), which are used as they are.  Field names are unique across all five sets,
so a model can make any of them symbolic by name.
"""

from __future__ import annotations

import dataclasses
import math

from .base import Parameters, quantity

STANDARD_GRAVITY = 9.80665  # m/s^2


@dataclasses.dataclass(frozen=True)
class TyreParams(Parameters):
    """Longitudinal magic-formula tyre of the driven axle (seed 004 eq. 6).

    ``F_x = D sin(C atan(B s - E (B s - atan(B s))))`` with the peak ``D = mu N`` (friction
    coefficient times the driven-axle normal load) and the slip ``s`` a relaxation-length
    state (``sigma ds/dt = (w r - v) - |v| s``).  Carcass damping adds ``k sigma ds/dt``
    (zero in steady rolling), which damps the wheel-tyre mode at standstill.
    """

    peak_friction_coefficient: float = quantity("-", low=0.0, high=2.0,
                                                description="mu in the peak D = mu N")
    stiffness_factor: float = quantity("-", low=0.0, high=100.0, description="B")
    shape_factor: float = quantity("-", low=1.0, high=2.0,
                                   description="C (> 1: the curve has a peak)")
    curvature_factor: float = quantity("-", low=-10.0, high=1.0, low_inclusive=True,
                                       description="E")
    relaxation_length: float = quantity("m", low=0.0, high=5.0,
                                        description="longitudinal relaxation length sigma")
    carcass_damping: float = quantity(
        "N s/m", low=0.0, high=1e5, low_inclusive=True,
        description="longitudinal carcass damping k: F_x = F_MF(s) + k sigma ds/dt")
    driven_axle_load_share: float = quantity(
        "-", low=0.0, high=1.0, description="share of the weight on the driven axle")
    slip_speed_width: float = quantity(
        "m/s", low=0.0, high=5.0, default=0.5,
        description="regularisation of |v| in the slip equation (low-speed damping)")

    def _check_relations(self) -> None:
        # With E = 1 the argument of sin tends to C atan(pi/2 ...) and the curve has a
        # finite peak only if tan(pi / (2 C)) < pi / 2.
        if self.curvature_factor == 1.0 and math.tan(math.pi / (2.0 * self.shape_factor)) \
                >= math.pi / 2.0:
            raise ValueError(
                f"TyreParams.shape_factor = {self.shape_factor!r} is out of range: with "
                "curvature_factor = 1 it must be > 1.5647 for the curve to have a peak")


@dataclasses.dataclass(frozen=True)
class BrakeParams(Parameters):
    """Friction brakes of all four wheels, split front (driven axle) / rear."""

    max_brake_torque: float = quantity("N m", low=0.0, high=5e4,
                                       description="total brake torque at full command")
    front_brake_share: float = quantity("-", low=0.0, high=1.0, low_inclusive=True,
                                        description="share of the brake torque at the "
                                                    "driven (front) axle")
    brake_speed_width: float = quantity(
        "rad/s", low=0.0, high=20.0, default=1.0,
        description="smoothing width of the sign of the wheel speed in the brake torque")


@dataclasses.dataclass(frozen=True)
class RoadLoadParams(Parameters):
    """Numerical settings of the road loads (no physical values: those are in VehicleParams)."""

    sign_speed_width: float = quantity(
        "m/s", low=0.0, high=5.0, default=0.1,
        description="smoothing width of sign(v) in rolling resistance and |v| in drag")


@dataclasses.dataclass(frozen=True)
class DrivelineLossParams(Parameters):
    """Numerical settings of the final-drive loss (the efficiency is in DrivelineParams)."""

    power_flow_width: float = quantity(
        "W", low=0.0, high=1e4, default=100.0,
        description="smoothing width of the power-flow direction in the efficiency")


def passenger_car_tyre(**changes: float) -> TyreParams:
    """Driven-axle tyre of the seed 004 car (seed 004 eq. 6 gives the form, not the values).

    Assumptions: the magic-formula coefficients are the customary dry-asphalt set
    (B = 10, C = 1.9, E = 0.97 with D = 1 x load, as quoted e.g. in the MathWorks
    Simscape Driveline magic-formula tyre documentation); its peak lies at about 18 % slip.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    values = dict(
        peak_friction_coefficient=1.0,  # assumption: dry asphalt
        stiffness_factor=10.0,  # assumption: dry asphalt set
        shape_factor=1.9,  # assumption: dry asphalt set
        curvature_factor=0.97,  # assumption: dry asphalt set
        relaxation_length=0.4,  # assumption: passenger-car tyre, 0.3-0.5 m
        # assumption: damping ratio about 0.45 of the 16 Hz wheel-tyre mode at standstill
        # (carcass stiffness B C mu N / sigma = 436 kN/m against J_w / r^2 = 44 kg)
        carcass_damping=4000.0,
        driven_axle_load_share=0.6,  # assumption: front-wheel drive, 60 % on the front axle
    )
    values.update(changes)
    return TyreParams(**values)


def passenger_car_brakes(**changes: float) -> BrakeParams:
    """Brakes of the seed 004 car (the seed gives none; all values are assumptions).

    The total torque decelerates the 1560 kg car with 0.27 m wheels at about 1 g
    (``m g r = 4131 N m``); the front share equals the driven-axle load share of
    :func:`passenger_car_tyre`, so in this model without load transfer the front tyre
    (``mu = 1``) stays just below its peak at full braking.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    values = dict(
        max_brake_torque=4100.0,  # assumption: about 0.99 g at 1560 kg and 0.27 m
        front_brake_share=0.6,  # assumption: static axle-load split (no load transfer)
    )
    values.update(changes)
    return BrakeParams(**values)
