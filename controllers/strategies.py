"""Target-ratio strategy: engine on the optimal operating line, within the ratio limits."""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi._math import backend, smooth_abs, smooth_clamp
from cvt_casadi.components.operating_line import OperatingLineSpeed
from cvt_casadi.parameters import Parameters, quantity
from cvt_casadi.units import RPM


@dataclasses.dataclass(frozen=True)
class StrategySettings(Parameters):
    """Settings of the optimal-operating-line ratio strategy."""

    min_engine_speed: float = quantity("rad/s", low=0.0, default=1200 * RPM,
                                       description="lowest target engine speed while driving")
    max_engine_speed: float = quantity("rad/s", low=0.0, default=5500 * RPM,
                                       description="highest target engine speed")
    power_margin: float = quantity("-", low=1.0, high=2.0, default=1.1,
                                   description="engine power target / wheel power demand")
    ratio_width: float = quantity("-", low=0.0, high=0.2, default=0.02,
                                  description="smoothing of the ratio limits")
    speed_width: float = quantity("rad/s", low=0.0, default=2.0,
                                  description="regularisation of the secondary speed")
    power_filter_time: float = quantity("s", low=0.0, default=0.3,
                                        description="low-pass of the power demand for the OOL")


def target_engine_speed(power_demand: Any, ool: OperatingLineSpeed,
                        settings: StrategySettings) -> Any:
    """Engine speed on the optimal operating line for ``power_demand`` [W] -> [rad/s].

    Parameters
    ----------
    power_demand : float or casadi expression
        Power demand [W].
    ool : OperatingLineSpeed
        The engine's optimal operating line.
    settings : StrategySettings
        Strategy settings.
    """
    m = backend(power_demand)
    power = settings.power_margin * m.fmax(power_demand, 0.0)
    return smooth_clamp(ool(power), settings.min_engine_speed, settings.max_engine_speed,
                        10.0)


def target_ratio(engine_speed_target: Any, secondary_speed: Any,
                 ratio_limits: tuple[float, float], settings: StrategySettings) -> Any:
    """Geometric ratio that puts the engine at ``engine_speed_target`` [-], within limits.

    Parameters
    ----------
    engine_speed_target : float or casadi expression
        Target engine speed [rad/s].
    secondary_speed : float or casadi expression
        Secondary speed [rad/s].
    ratio_limits : tuple of float
        Admissible ratio range ``(i_min, i_max)`` [-].
    settings : StrategySettings
        Strategy settings.
    """
    i_min, i_max = ratio_limits
    speed = smooth_abs(secondary_speed, settings.speed_width)
    return smooth_clamp(engine_speed_target / speed, i_min, i_max, settings.ratio_width)
