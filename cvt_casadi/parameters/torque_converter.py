"""Parameters of the torque converter with lock-up clutch (seed 004 eqs. 2-4, section 3.5.2).

Seed 004 gives the form of the converter (capacity factor ``K = w_i / sqrt(T_i)``, torque
ratio ``TR = T_t / T_i``, speed ratio, a lock-up clutch locking at the coupling point) but no
curves or values: every value of :func:`passenger_car_torque_converter` is an assumption for
the seed's 115 N m engine, marked ``# assumption:``.
"""

from __future__ import annotations

import dataclasses
import math

from ..units import RPM
from .base import Parameters, quantity

CAPACITY_UNIT = "rad/s/(N m)^0.5"


@dataclasses.dataclass(frozen=True)
class TorqueConverterParams(Parameters):
    """Three-element torque converter (impeller, turbine, freewheeling stator) and lock-up.

    Speed ratio ``SR = w_t / w_i`` (seed 004 eq. 3 writes ``w_i / w_t``; this project uses the
    usual ``w_t / w_i`` so that stall is ``SR = 0`` and coupling is below 1).  The curves are
    written in the converter slip ``s = (w_i - w_t) / max(|w_i|, |w_t|)`` (``s = 1 - SR`` in
    drive, ``s = 1/SR - 1`` in overrun), see :mod:`cvt_casadi.components.torque_converter`:

    * capacity: ``T_i / w_i^2 = 1/K^2 = tanh(s / s_K) / tanh(1 / s_K) / K_0^2`` in drive, so
      ``K = K_0`` at stall, rising towards coupling and to infinity at ``SR = 1``; in overrun
      the turbine drives the impeller with ``T_i = -w_t^2 tanh(|s| / s_K) / tanh(1 / s_K) /
      K_o^2``;
    * torque ratio: ``TR`` falls from ``TR_0`` at stall to 1 at the coupling point ``SR_c``
      (a straight line with its kink at ``SR_c`` rounded over ``coupling_width``), 1 above.
    """

    stall_capacity_factor: float = quantity(
        CAPACITY_UNIT, low=1.0, high=200.0,
        description="K_0 = w_i / sqrt(T_i) at stall (SR = 0)")
    overrun_capacity_factor: float = quantity(
        CAPACITY_UNIT, low=1.0, high=500.0,
        description="K_o = w_t / sqrt(-T_i) in full overrun (impeller at rest)")
    capacity_slip_scale: float = quantity(
        "-", low=0.01, high=1.0,
        description="s_K: 1/K^2 proportional to tanh((1 - SR) / s_K) in drive")
    stall_torque_ratio: float = quantity(
        "-", low=1.0, high=3.0, description="TR_0 = T_t / T_i at stall")
    coupling_speed_ratio: float = quantity(
        "-", low=0.3, high=0.98, description="SR_c: the torque ratio reaches 1 (stator frees)")
    impeller_inertia: float = quantity(
        "kg m^2", low=0.0, description="impeller, cover and oil on the engine side")
    turbine_inertia: float = quantity(
        "kg m^2", low=0.0, description="turbine, oil and hub on the transmission side")
    lockup_capacity: float = quantity(
        "N m", low=0.0, description="lock-up clutch torque at full command")
    lockup_slip_width: float = quantity(
        "rad/s", low=1e-4, high=20.0, default=0.5,
        description="lock-up Coulomb friction smoothed as tanh(slip / width)")
    coupling_width: float = quantity(
        "-", low=1e-3, high=0.1, default=0.02,
        description="smoothing of the torque-ratio kink at the coupling point")
    direction_width: float = quantity(
        "-", low=1e-3, high=0.1, default=0.01,
        description="blend of drive and overrun capacity over the converter slip s")
    speed_width: float = quantity(
        "rad/s", low=1e-4, high=20.0, default=0.5,
        description="regularisation of |w| in the speed ratio and the reference speed")

    def stall_speed(self, impeller_torque: float) -> float:
        """Impeller speed at stall (turbine at rest) for ``impeller_torque`` [rad/s]."""
        return self.stall_capacity_factor * math.sqrt(impeller_torque)


def passenger_car_torque_converter(**changes: float) -> TorqueConverterParams:
    """Torque converter and lock-up clutch of the seed 004 car (115 N m engine).

    Seed 004 (section 3.2, eqs. 2-4; section 3.5.2) gives only the form; every value is an
    assumption for a small (about 230 mm) three-element converter, marked below.
    ``changes`` override single fields.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    engine_max_torque = 115.0  # seed 004, Appendix A [N m]
    values = dict(
        # assumption: stall speed 2400 rpm at the engine's 115 N m (typical 2200-2600 rpm for a
        # 1.5 L car), K_0 = w_stall / sqrt(T) = 23.4 rad/s/(N m)^0.5 (224 rpm/(N m)^0.5)
        stall_capacity_factor=round(2400.0 * RPM / math.sqrt(engine_max_torque), 1),
        # assumption: coast capacity about 45 % of the drive capacity at equal slip (the
        # turbine is a poor pump): K_o = 1.5 K_0
        overrun_capacity_factor=35.0,
        # assumption: K flat to SR ~ 0.6 (+2 %), K(SR_c) = 1.32 K_0, K -> inf at SR = 1
        capacity_slip_scale=0.2,
        stall_torque_ratio=2.0,  # assumption: typical stall torque ratio (DESIGN.md ~2)
        coupling_speed_ratio=0.87,  # assumption: typical coupling point 0.85-0.9
        impeller_inertia=0.07,  # assumption: impeller, cover and oil of a 230 mm converter
        turbine_inertia=0.03,  # assumption: turbine with its oil and hub
        # assumption: lock-up clutch holds 200 N m, 1.74 x the engine maximum torque
        lockup_capacity=200.0,
    )
    values.update(changes)
    return TorqueConverterParams(**values)
