"""Driver model: PI plus feedforward on the drive-cycle speed -> wheel force demand."""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi.components import driveline, vehicle
from cvt_casadi.parameters import Parameters, quantity
from cvt_casadi.presets import PassengerCar


@dataclasses.dataclass(frozen=True)
class DriverGains(Parameters):
    """Gains of the cycle-following driver (PI on the speed error plus feedforward)."""

    proportional_gain: float = quantity("N s/m", low=0.0, low_inclusive=True, default=3000.0,
                                        description="force per speed error")
    integral_gain: float = quantity("N/m", low=0.0, low_inclusive=True, default=400.0,
                                    description="force per integrated speed error")
    feedforward_fraction: float = quantity("-", low=0.0, high=1.0, low_inclusive=True,
                                           default=1.0,
                                           description="share of the model feedforward used")
    integral_limit: float = quantity("m", low=0.0, default=20.0,
                                     description="anti-windup bound of the integrated error")


def feedforward_force(reference_speed: Any, reference_acceleration: Any, params: PassengerCar,
                      grade: Any = 0.0) -> Any:
    """Wheel force that follows the reference on a model of the car [N].

    ``(m + m_eq) a_ref + F_road(v_ref, grade)`` with the equivalent mass of the wheels and
    the secondary pulley (seed 001 eq. 65) and the road load of seed 001 eqs. 62-66.

    Parameters
    ----------
    reference_speed : float or casadi expression
        Reference vehicle speed [m/s].
    reference_acceleration : float or casadi expression
        Reference acceleration [m/s^2].
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    grade : float or casadi expression
        Road grade angle [rad], positive uphill.
    """
    vp, dl = params.vehicle, params.driveline
    m_eq = driveline.equivalent_mass(dl.wheel_inertia, vp.wheel_radius,
                                     params.variator.secondary_inertia, dl.final_drive_ratio,
                                     1.0)
    return ((vp.mass + m_eq) * reference_acceleration
            + vehicle.road_load(reference_speed, grade, vp, params.road))


def force_demand(reference_speed: Any, reference_acceleration: Any, vehicle_speed: Any,
                 error_integral: Any, params: PassengerCar, gains: DriverGains) -> Any:
    """Wheel force demand [N]: feedforward + ``K_p e + K_i int(e)``, ``e = v_ref - v``.

    Parameters
    ----------
    reference_speed : float or casadi expression
        Reference vehicle speed [m/s].
    reference_acceleration : float or casadi expression
        Reference acceleration [m/s^2].
    vehicle_speed : float or casadi expression
        Vehicle speed [m/s].
    error_integral : float or casadi expression
        Integral of the speed error ``int(v_ref - v) dt`` [m].
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    gains : DriverGains
        Feedback gains of the driver.
    """
    error = reference_speed - vehicle_speed
    return (gains.feedforward_fraction
            * feedforward_force(reference_speed, reference_acceleration, params)
            + gains.proportional_gain * error + gains.integral_gain * error_integral)
