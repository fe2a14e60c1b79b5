"""Final drive, differential and equivalent rotating mass (seed 001 section II.D, eq. 65;
seed 004 eq. 5).

* Final drive ``i_0`` with efficiency ``eta_0`` applied in the direction of power flow:
  driving (``P_in = T_in w_in > 0``) the wheels get ``eta_0 P_in``; back-driven from the
  wheels the input gets ``eta_0`` of the wheel power.  The direction is blended smoothly,
  ``T_out = i_0 T_in eta_0^tanh(P_in / P_w)``, so the output power never exceeds the input
  power in either direction (``eta_0^t <= 1`` for ``t >= 0``, ``>= 1`` for ``t <= 0``).
  ``P_w`` is :attr:`~cvt_casadi.parameters.road.DrivelineLossParams.power_flow_width`.
* Open differential (seed 001: "splits the engine torque on the left and right transmission
  branches while allowing for different revolution speeds"): equal torques, carrier speed the
  mean of the wheel speeds.  In straight-line driving both driven wheels turn alike and are
  lumped into one wheel (seed 001: "described with a single inertia Jw").
* Equivalent mass of the rotating parts (seed 001 eq. 65, ``(m + m_eq) a``):
  ``m_eq = (J_w + eta i^2 J_up) / r_w^2``.
"""

from __future__ import annotations

from typing import Any

from .._math import backend
from ..assembly import Assembly
from ..parameters.road import DrivelineLossParams
from ..parameters.vehicle import DrivelineParams

_DEFAULT_LOSS = DrivelineLossParams()


def _efficiency_factor(power: Any, efficiency: Any, width: Any) -> Any:
    """``eta^tanh(P / P_w)``: ``eta`` when driving, ``1 / eta`` when back-driven."""
    m = backend(power, efficiency)
    return m.exp(m.tanh(power / width) * m.log(efficiency))


def final_drive_input_speed(wheel_speed: Any, driveline: DrivelineParams) -> Any:
    """Final-drive input (CVT secondary side) speed ``i_0 w_w`` [rad/s].

    Parameters
    ----------
    wheel_speed : float, array or casadi expression
        Wheel speed [rad/s].
    driveline : DrivelineParams
        ``final_drive_ratio`` and ``final_drive_efficiency``.
    """
    return driveline.final_drive_ratio * wheel_speed


def final_drive_torque(input_torque: Any, input_speed: Any, driveline: DrivelineParams,
                       loss: DrivelineLossParams = _DEFAULT_LOSS) -> Any:
    """Torque at the wheels from the torque at the final-drive input [N m].

    ``T_w = i_0 T_in eta_0^tanh(T_in w_in / P_w)`` (see module docstring).

    Parameters
    ----------
    input_torque : float or casadi expression
        Torque into the final drive (CVT output shaft) [N m].
    input_speed : float or casadi expression
        Final-drive input speed [rad/s].
    driveline : DrivelineParams
        ``final_drive_ratio``, ``final_drive_efficiency``.
    loss : DrivelineLossParams
        ``power_flow_width`` [W].
    """
    factor = _efficiency_factor(input_torque * input_speed, driveline.final_drive_efficiency,
                                loss.power_flow_width)
    return driveline.final_drive_ratio * input_torque * factor


def final_drive_load_torque(wheel_torque: Any, wheel_speed: Any, driveline: DrivelineParams,
                            loss: DrivelineLossParams = _DEFAULT_LOSS) -> Any:
    """Torque the final-drive input must supply for a wheel torque ``T_w`` [N m].

    ``T_in = T_w / (i_0 eta_0^tanh(T_w w_w / P_w))``: the load a wheel-side torque demand
    puts on the CVT output shaft (wheel power ``T_w w_w > 0``: the input supplies
    ``P / eta_0``; back-driven: it receives ``eta_0 |P|``).  Away from zero power it inverts
    :func:`final_drive_torque`.

    Parameters
    ----------
    wheel_torque : float, array or casadi expression
        Torque demanded at the wheels [N m].
    wheel_speed : float, array or casadi expression
        Wheel speed [rad/s].
    driveline : DrivelineParams
        ``final_drive_ratio`` and ``final_drive_efficiency``.
    loss : DrivelineLossParams
        ``power_flow_width`` [W] of the smooth power-flow direction.
    """
    factor = _efficiency_factor(wheel_torque * wheel_speed, driveline.final_drive_efficiency,
                                loss.power_flow_width)
    return wheel_torque / (driveline.final_drive_ratio * factor)


def final_drive_power_loss(input_torque: Any, input_speed: Any, driveline: DrivelineParams,
                           loss: DrivelineLossParams = _DEFAULT_LOSS) -> Any:
    """Power lost in the final drive ``T_in w_in - T_w w_w >= 0`` [W].

    Parameters
    ----------
    input_torque : float, array or casadi expression
        Torque into the final drive (CVT output shaft) [N m].
    input_speed : float, array or casadi expression
        Final-drive input speed [rad/s].
    driveline : DrivelineParams
        ``final_drive_ratio`` and ``final_drive_efficiency``.
    loss : DrivelineLossParams
        ``power_flow_width`` [W] of the smooth power-flow direction.
    """
    out = final_drive_torque(input_torque, input_speed, driveline, loss)
    return input_torque * input_speed - out * input_speed / driveline.final_drive_ratio


def add_final_drive(asm: Assembly, driveline: Any, loss: Any = _DEFAULT_LOSS, *,
                    input_shaft: str = "secondary_speed", wheel: str = "wheel_speed") -> None:
    """Submodel: the final drive gears ``input_shaft`` to ``wheel`` (seed 001 section II.D).

    ``w_in = i_0 w_w``; the net torque on the input shaft reaches the wheel through
    :func:`final_drive_torque` (efficiency in the direction of power flow) and the inertias
    on the input shaft are reflected by ``i_0^2``.  Publishes ``wheel_torque``,
    ``wheel_power`` and ``final_drive_loss`` once the torques are known (at build).

    Parameters
    ----------
    asm : Assembly
        The assembly the final drive is added to.
    driveline : DrivelineParams or parameter view
        Final drive and wheel inertia, numeric or a parameter view with symbolic fields.
    loss : DrivelineLossParams
        ``power_flow_width`` [W] of the smooth power-flow direction.
    input_shaft : str
        Name of the input shaft (the CVT secondary).
    wheel : str
        Name of the wheel shaft.
    """
    def transmit(torque: Any) -> Any:
        w_in = asm.speed(input_shaft)
        t_wheel = final_drive_torque(torque, w_in, driveline, loss)
        w_wheel = asm.speed(wheel)
        asm.output("wheel_torque", t_wheel)
        asm.output("wheel_power", t_wheel * w_wheel)
        asm.output("final_drive_loss", torque * w_in - t_wheel * w_wheel)
        return t_wheel

    asm.gear(input_shaft, to=wheel, ratio=driveline.final_drive_ratio, transmit=transmit)


def differential_torques(carrier_torque: Any) -> tuple[Any, Any]:
    """Open differential: left and right half-shaft torques ``(T / 2, T / 2)`` [N m].

    Parameters
    ----------
    carrier_torque : float, array or casadi expression
        Torque on the differential carrier [N m].
    """
    return 0.5 * carrier_torque, 0.5 * carrier_torque


def differential_carrier_speed(left_speed: Any, right_speed: Any) -> Any:
    """Open differential: carrier speed ``(w_l + w_r) / 2`` [rad/s].

    Parameters
    ----------
    left_speed, right_speed : float, array or casadi expression
        Left and right half-shaft speeds [rad/s].
    """
    return 0.5 * (left_speed + right_speed)


def equivalent_mass(wheel_inertia: Any, wheel_radius: Any, upstream_inertia: Any = 0.0,
                    ratio: Any = 1.0, efficiency: Any = 1.0) -> Any:
    """Equivalent translational mass of rotating parts (seed 001 eq. 65) [kg].

    ``m_eq = (J_w + eta i^2 J_up) / r_w^2``.

    Parameters
    ----------
    wheel_inertia : float or casadi expression
        Inertia turning at wheel speed (all wheels, hubs, half-shafts) [kg m^2].
    wheel_radius : float or casadi expression
        Rolling radius [m].
    upstream_inertia : float or casadi expression
        Inertia turning at ``ratio`` times the wheel speed (differential, CVT output) [kg m^2].
    ratio : float or casadi expression
        Speed ratio from the wheels to ``upstream_inertia`` (e.g. ``i_0``) [-].
    efficiency : float or casadi expression
        Efficiency of that gearing (seed 001 includes it) [-].
    """
    return (wheel_inertia + efficiency * ratio * ratio * upstream_inertia) / (
        wheel_radius * wheel_radius)
