"""Parameters of the dry friction clutch with two-stage torsional damper (seed 001 eqs. 4-9).

Seed 001 (section II.B, after Serrarens, Dassen and Steinbuch 2004) gives the form of the
model: clutch disc inertia, damper deflection ``theta_d = theta_cl - theta_t`` with a
two-stage stiffness ``k(theta_d)`` (eq. 4), the disc dynamics (eqs. 5-6) and the friction
torque ``T_cl = mu R_eff F_n`` while slipping (eq. 7).  Its values were lost in the text
extraction: every value of :func:`passenger_car_clutch` is an assumption for seed 004's
115 N m engine, marked ``# assumption:``.
"""

from __future__ import annotations

import dataclasses

from .base import Parameters, quantity


@dataclasses.dataclass(frozen=True)
class ClutchParams(Parameters):
    """Single-plate dry clutch with a two-stage torsional damper in the disc.

    The damper stiffness ``k(theta_d) = dT/dtheta_d`` is ``damper_stiffness_stage1`` for
    ``|theta_d|`` below ``damper_transition_angle`` and ``damper_stiffness_stage2`` above,
    blended over ``stiffness_transition_width``; the spring torque is its integral, so it is
    continuous (see :mod:`cvt_casadi.components.clutch`).
    """

    friction_coefficient: float = quantity(
        "-", low=0.0, high=1.0, description="mu of the facing material")
    effective_radius: float = quantity(
        "m", low=0.0, high=0.5,
        description="R_eff in T = mu R_eff F_n, all friction faces together")
    max_normal_force: float = quantity(
        "N", low=0.0, high=1e5, description="diaphragm-spring clamp force F_n at command 1")
    disc_inertia: float = quantity(
        "kg m^2", low=0.0, description="J_cl: clutch disc (facings and damper input side)")
    damper_stiffness_stage1: float = quantity(
        "N m/rad", low=0.0, description="k_1: stiffness for |theta_d| below the transition")
    damper_stiffness_stage2: float = quantity(
        "N m/rad", low=0.0, description="k_2: stiffness for |theta_d| above the transition")
    damper_transition_angle: float = quantity(
        "rad", low=0.0, high=1.0, description="theta_1: deflection where stage 2 begins")
    damper_damping: float = quantity(
        "N m s/rad", low=0.0, low_inclusive=True,
        description="viscous damping b_d of the damper")
    slip_speed_width: float = quantity(
        "rad/s", low=1e-4, high=20.0, default=0.5,
        description="stick/slip smoothing: T_cl = mu R_eff F_n tanh(slip / width)")
    stiffness_transition_width: float = quantity(
        "rad", low=1e-5, high=0.1, default=0.002,
        description="smoothing of the stage-1/stage-2 stiffness step")

    def _check_relations(self) -> None:
        if not self.stiffness_transition_width <= 0.25 * self.damper_transition_angle:
            raise ValueError(
                f"{type(self).__name__}.stiffness_transition_width = "
                f"{self.stiffness_transition_width!r} rad is out of range: must be <= "
                f"damper_transition_angle / 4 = {0.25 * self.damper_transition_angle:g} rad "
                "so that stage 1 exists")

    @property
    def torque_capacity(self) -> float:
        """Friction torque at full clamp force while slipping, ``mu R_eff F_max`` [N m]."""
        return self.friction_coefficient * self.effective_radius * self.max_normal_force


def passenger_car_clutch(**changes: float) -> ClutchParams:
    """Dry clutch with torsional damper for the seed 004 car's 115 N m engine.

    Seed 001 gives the form only (its values were lost in extraction); every value is an
    assumption for a 200 mm single-plate clutch, marked below.  ``changes`` override single
    fields.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    values = dict(
        friction_coefficient=0.3,  # assumption: organic dry facing, typical 0.25-0.35
        # assumption: 200 mm x 137 mm facings, uniform wear: mean radius 0.085 m, two faces
        effective_radius=2.0 * 0.085,
        # assumption: clamp force giving a capacity of 204 N m = 1.77 x 115 N m
        max_normal_force=4000.0,
        disc_inertia=0.004,  # assumption: 200 mm driven plate
        # assumption: idle pre-damper about 1 N m/deg over +-2.9 deg, main stage 17.5 N m/deg:
        # 115 N m deflects the damper by about 9 deg
        damper_stiffness_stage1=60.0,
        damper_stiffness_stage2=1000.0,
        damper_transition_angle=0.05,
        damper_damping=1.0,  # assumption: damping ratio about 0.25 of the disc on stage 2
    )
    values.update(changes)
    return ClutchParams(**values)
