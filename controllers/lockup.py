"""Lock-up logic of seed 004 (section 3.5.2): lock at the coupling point, unlock below ~15 km/h.

A discrete state ``lockup_engaged`` (0 or 1) switches by zero-crossing events, so the logic
has true hysteresis and the simulator restarts exactly at each switch.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi.model import ModelBuilder
from cvt_casadi.parameters import Parameters, quantity
from cvt_casadi.units import KMH


@dataclasses.dataclass(frozen=True)
class LockupSettings(Parameters):
    """Lock-up clutch logic thresholds."""

    coupling_speed_ratio: float = quantity("-", low=0.5, high=1.0, default=0.87,
                                           description="lock when SR reaches this")
    unlock_speed: float = quantity("m/s", low=0.0, default=15.0 * KMH,
                                   description="unlock below this vehicle speed")
    lock_speed: float = quantity("m/s", low=0.0, default=20.0 * KMH,
                                 description="lock only above this vehicle speed (hysteresis)")
    apply_time_constant: float = quantity("s", low=0.0, default=0.3,
                                          description="lock-up apply/release pressure ramp")

    def _check_relations(self) -> None:
        if not self.lock_speed > self.unlock_speed:
            raise ValueError(f"LockupSettings.lock_speed = {self.lock_speed} m/s must be > "
                             f"unlock_speed = {self.unlock_speed} m/s (hysteresis)")


def add_lockup_logic(b: ModelBuilder, speed_ratio: Any, vehicle_speed: Any,
                     settings: LockupSettings) -> Any:
    """Add the lock-up logic to ``b``; return the lock-up command (0 .. 1).

    The discrete ``lockup_engaged`` state switches by events; the command follows it through
    a first-order apply-pressure ramp (state ``lockup_apply``), so the clutch torque never
    jumps.

    Parameters
    ----------
    b : ModelBuilder
        The controller model being built.
    speed_ratio : casadi expression
        Converter speed ratio ``SR = w_t / w_i`` [-].
    vehicle_speed : casadi expression
        Vehicle speed [m/s].
    settings : LockupSettings
        Lock and unlock thresholds.
    """
    engaged = b.state("lockup_engaged", "-", start=0.0,
                      description="1 while the lock-up clutch is commanded closed")
    b.ode("lockup_engaged", 0.0 * engaged)
    # lock: both the speed ratio and the vehicle speed above their thresholds (indicator
    # positive before, crosses zero when the later of the two conditions is met)
    ready = b.symbol("lockup_engaged")  # for clarity in the expressions below
    gap = _max(settings.coupling_speed_ratio - speed_ratio,
               (settings.lock_speed - vehicle_speed) / settings.lock_speed)
    b.event("lockup_engage", gap + 2.0 * ready, {"lockup_engaged": 1.0 + 0.0 * engaged},
            description="converter reaches the coupling point above the lock speed")
    b.event("lockup_release",
            (vehicle_speed - settings.unlock_speed) / settings.lock_speed + 2.0 * (1.0 - ready),
            {"lockup_engaged": 0.0 * engaged},
            description="vehicle below the unlock speed")
    apply = b.state("lockup_apply", "-", start=0.0,
                    description="lock-up apply pressure, fraction of full")
    b.ode("lockup_apply", (engaged - apply) / settings.apply_time_constant)
    return apply


def _max(a: Any, b: Any) -> Any:
    import casadi as cs

    return cs.fmax(a, b)
