"""Named parameter presets, each citing its source; every assumption beyond it is marked.

* :func:`passenger_car`: seed 004 (Procedia Engineering 16 (2011) 363-368), Appendix A.
* :func:`bhate2009`: seed 000 (R. V. Bhate, MS thesis, UNC Charlotte 2009), Fig. 12 / init.m.
* :func:`seed003_cmm`, :func:`passenger_car_cmm`: the CMM wrap-arc model of seed 003.
"""

from __future__ import annotations

import dataclasses
import math

from . import geometry
from .parameters import (
    CMMParams,
    DrivelineParams,
    Parameters,
    TransientCase,
    TransientVariatorParams,
    VariatorParams,
    VehicleParams,
)
from .parameters.base import quantity
from .parameters.clutch import ClutchParams, passenger_car_clutch
from .parameters.engine import EngineParams, passenger_car_engine
from .parameters.hydraulics import HydraulicsParams, passenger_car_hydraulics
from .parameters.road import (
    BrakeParams,
    DrivelineLossParams,
    RoadLoadParams,
    TyreParams,
    passenger_car_brakes,
    passenger_car_tyre,
)
from .parameters.torque_converter import TorqueConverterParams, passenger_car_torque_converter
from .units import RPM


@dataclasses.dataclass(frozen=True)
class PassengerCar(Parameters):
    """Whole-vehicle parameter bundle of seed 004's light passenger car.

    Parameters
    ----------
    variator : VariatorParams
        Control-oriented variator.
    vehicle : VehicleParams
        Vehicle body.
    driveline : DrivelineParams
        Final drive and wheel inertia.
    engine : EngineParams
        Engine.
    torque_converter : TorqueConverterParams
        Torque converter and lock-up clutch.
    clutch : ClutchParams
        Dry clutch with torsional damper (the alternative launch device).
    hydraulics : HydraulicsParams
        Hydraulic actuation.
    tyre : TyreParams
        Driven-axle tyre.
    brakes : BrakeParams
        Brakes.
    road : RoadLoadParams
        Numerical settings of the road loads.
    driveline_loss : DrivelineLossParams
        Numerical settings of the final-drive losses.
    """

    variator: VariatorParams
    vehicle: VehicleParams
    driveline: DrivelineParams
    engine: EngineParams
    torque_converter: TorqueConverterParams
    clutch: ClutchParams
    hydraulics: HydraulicsParams
    tyre: TyreParams
    brakes: BrakeParams
    road: RoadLoadParams
    driveline_loss: DrivelineLossParams
    engine_max_power: float = quantity("W", low=0.0, description="P_emax")
    engine_max_torque: float = quantity("N m", low=0.0, description="T_emax")
    stated_ratio_min: float = quantity("-", low=0.0, description="seed's lowest CVT ratio")
    stated_ratio_max: float = quantity("-", low=0.0, description="seed's highest CVT ratio")


@dataclasses.dataclass(frozen=True)
class Bhate2009(Parameters):
    """Transient belt-element variator and default run of seed 000.

    Parameters
    ----------
    variator : TransientVariatorParams
        The transient belt-element variator of the thesis.
    case : TransientCase
        Initial conditions and loading of the thesis' run.
    """

    variator: TransientVariatorParams
    case: TransientCase


def passenger_car_variator(**changes: float) -> VariatorParams:
    """Control-oriented variator of the seed 004 car (centre distance, minimum radii, range).

    Seed 004, Appendix A gives the centre distance (0.15 m), the minimum radii (0.03057 m
    primary, 0.03231 m secondary) and the ratio range 0.442-2.45; the belt length is not
    given.  **Assumption:** the belt length is the mean of the lengths implied by the two ends
    of the stated range, so that both ends are met within 0.5 %.  Every other value is an
    assumption, typical of a 1.5-2 L push-belt CVT (DESIGN.md section 4), marked below.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    a, rp_min, rs_min, i_lo, i_hi = 0.15, 0.03057, 0.03231, 0.442, 2.45
    length = 0.5 * (geometry.belt_length(rp_min, i_hi * rp_min, a)
                    + geometry.belt_length(rs_min / i_lo, rs_min, a))
    values = dict(
        center_distance=a,
        belt_length=float(length),
        primary_min_radius=rp_min,
        secondary_min_radius=rs_min,
        sheave_half_angle=math.radians(11.0),  # assumption: typical push-belt (DESIGN.md)
        friction_coefficient=0.09,  # assumption: typical push-belt mu (DESIGN.md)
        primary_inertia=0.02,  # assumption: primary pulley set with shaft [kg m^2]
        secondary_inertia=0.03,  # assumption: secondary pulley set with shaft [kg m^2]
        # assumption: anchors at the ratios of seed 001 Fig. 12 (speed ratios 0.4, 1.1, 2.26
        # read as geometric ratios 2.5, 0.909, 0.442); peaks and peak slips chosen within
        # the ranges that figure and DESIGN.md give (peak 0.09-0.11 at 1-2 % slip).
        traction_anchor_ratios=(2.5, 1.0 / 1.1, 1.0 / 2.26),
        traction_peaks=(0.095, 0.100, 0.105),
        traction_peak_slips=(0.020, 0.015, 0.012),
        traction_shape=1.15,  # assumption: macro-slip plateau at 97 % of the peak
        shift_law="cmm",  # CMM wrap-arc law of seed 003 (components/variator_cmm.py)
        # assumption: about 1 ratio/s at w_p = 300 rad/s for a 3 kN force offset (DESIGN.md)
        shift_gain=1.0 / (300.0 * 3000.0),
        # assumption: same rate for F_p 30 % above its equilibrium value
        creep_shift_gain=1.0 / (300.0 * math.log(1.3)),
        # assumption: kappa = i^(0.5 tau), i.e. thrust ratio 1.56 at full load in low and
        # 0.66 in overdrive; a fit of the qualitative CMM result (seed 003) pending the map
        thrust_ratio_coefficient=0.5,
        # torque losses (components/variator.py loss_torques; the loss components and trends
        # of Micklem et al. 1996, Akehurst et al. 2004, Narita & Priest 2007: sliding losses
        # proportional to the clamping force, higher at the ends of the ratio range, a small
        # torque-proportional part, seal and oil drag).
        # assumption: zeta = 0.001 gives a relative loss zeta (1 + F_p/F_s) / (2 mu tau_s) of
        # 1.4 % at tau_s = 0.77 (safety factor 1.3) and 3.7 % at tau_s = 0.3 near ratio 1,
        # so with the other terms the WLTC variator efficiency is 93-95 %, inside the
        # measured 90-97 % of push-belt variators (zeta = 0.002 gave 89.8-91.5 %).
        loss_friction_coefficient=0.001,
        # assumption: sliding loss 40 % higher at the low end (ln^2 2.45 = 0.80) and 33 %
        # higher at the overdrive end (ln^2 0.442 = 0.67) than at ratio 1
        loss_ratio_sensitivity=0.5,
        loss_torque_fraction=0.01,  # assumption: 1 % of the transmitted torque
        # assumption: 0.15 N m per shaft at 300 rad/s (about 45 W), seals and oil drag
        loss_drag_coefficient=5e-4,
        # numerical setting: slip and shift rate use |w_p| smoothed over 10 rad/s (~100 rpm),
        # so a primary pulley at standstill (dry-clutch launch) is not a stiff stick law
        # operating beyond the traction peak; above ~300 rpm the effect is below 1e-2.
        slip_speed_width=10.0,
    )
    values.update(changes)
    return VariatorParams(**values)


def seed003_cmm(**changes: float) -> CMMParams:
    """CMM parameters of seed 003 (section 3.7 and chapter 2 text).

    mu_SP = 0.09 (segment-pulley), mu_BS = 0.05 (band-segment), beta_0 = 10 deg,
    Delta = 1e-3 (eq. 2.8: "Delta ~ 1e-3"), theta* = 70 deg (section 3.8, "chosen on the hand
    of experimental data", range 60-80 deg).  The seed's sigma = 1.2 kg/m, omega = 2000 rpm
    and R = 0.054 m cancel in the thrust ratio (see :class:`CMMParams`).

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    values = dict(friction_coefficient=0.09, sheave_half_angle=math.radians(10.0),
                  deformation_amplitude=1e-3, band_friction_coefficient=0.05,
                  separated_arc=math.radians(70.0))
    values.update(changes)
    return CMMParams(**values)


def passenger_car_cmm(**changes: float) -> CMMParams:
    """CMM parameters for the seed 004 car: seed 003's values with the car's groove and mu.

    **Assumption:** beta_0 and mu are the car variator's (11 deg, 0.09; themselves marked
    assumptions in :func:`passenger_car_variator`), so that the CMM torque ratio uses the
    same ``T_p,max``; Delta, mu_BS and theta* are seed 003's (:func:`seed003_cmm`).

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    car = passenger_car_variator()
    values = dict(friction_coefficient=car.friction_coefficient,
                  sheave_half_angle=car.sheave_half_angle)
    values.update(changes)
    return seed003_cmm(**values)


def passenger_car(**variator_changes: float) -> PassengerCar:
    """Seed 004's light passenger car with a dual-state CVT (Appendix A), SI units.

    Component sets come from their parameter modules (``passenger_car_engine`` etc.), each
    citing seed 004 where it gives a value and marking every other value as an assumption.

    Parameters
    ----------
    variator_changes : float
        Variator fields to override, by name, in the field's unit [SI].
    """
    return PassengerCar(
        variator=passenger_car_variator(**variator_changes),
        vehicle=VehicleParams(
            mass=1560.0,
            frontal_area=1.68,
            drag_coefficient=0.32,
            rolling_resistance_coefficient=0.012,
            wheel_radius=0.27,
            air_density=1.2,  # assumption: ISA sea level, 20 degC
        ),
        driveline=DrivelineParams(
            final_drive_ratio=5.249,
            final_drive_efficiency=0.97,  # assumption: typical helical final drive
            wheel_inertia=3.2,  # assumption: four wheels at 0.8 kg m^2 each
        ),
        engine=passenger_car_engine(),
        torque_converter=passenger_car_torque_converter(),
        clutch=passenger_car_clutch(),
        hydraulics=passenger_car_hydraulics(),
        tyre=passenger_car_tyre(),
        brakes=passenger_car_brakes(),
        road=RoadLoadParams(),
        driveline_loss=DrivelineLossParams(),
        engine_max_power=56e3,
        engine_max_torque=115.0,
        stated_ratio_min=0.442,
        stated_ratio_max=2.45,
    )


def push_belt_transient() -> Bhate2009:
    """The thesis geometry and run with a typical push-belt friction pair.

    **Assumption:** mu = 0.09 between elements and pulley and between band and elements,
    beta = 11 deg (DESIGN.md section 4), which keeps the wedge far from self-locking
    (``sin(beta) - mu cos(beta) = 0.10`` instead of the thesis' 0.017); everything else as
    :func:`bhate2009`.
    """
    base = bhate2009()
    variator = base.variator.replace(band_friction_coefficient=0.09,
                                     pulley_friction_coefficient=0.09,
                                     sheave_half_angle=math.radians(11.0))
    return Bhate2009(variator=variator, case=base.case)


def bhate2009() -> Bhate2009:
    """Seed 000's transient variator and its default run (Fig. 12 / init.m, Appendix B).

    Values: a = 0.5 m, I = 0.025 kg m^2 each, mu_a = mu_b = 0.25, rho_b = 1.5 kg/m,
    rho_e = 2 kg/m, beta = pi/12, r1 = 0.0508 m, r2 = 0.0889 m, r_min = 0.0127 m,
    r_max = 0.1651 m, Fz2 = 30 kN, T_in = 200 N m, T_load = 100 N m, w2(0) = 750 rpm,
    r2_dot(0) = -0.025 m/s, v(0) = 0.98, Q2(0) = 1500 N, T1 = 1.5 T2, Q1 = 1.5 Q2, and the
    constant driver speed of chapter 3, 2500 rpm.
    """
    return Bhate2009(
        variator=TransientVariatorParams(
            center_distance=0.5,
            primary_inertia=0.025,
            secondary_inertia=0.025,
            band_friction_coefficient=0.25,
            pulley_friction_coefficient=0.25,
            band_mass_per_length=1.5,
            element_mass_per_length=2.0,
            sheave_half_angle=math.pi / 12,
            min_radius=0.0127,
            max_radius=0.1651,
            # assumptions (the thesis neglects sheave dynamics and band offset):
            sheave_mass=1.5,  # movable sheave with piston, typical passenger-car size [kg]
            sheave_damping=3e5,  # oil flow + seals; bounds the radial speed to ~0.2 m/s
            actuator_time_constant=0.01,  # hydraulic force build-up [s]
            band_offset=1e-3,  # band pack sits ~1 mm above the element pitch line [m]
        ),
        case=TransientCase(
            primary_radius=0.0508,
            secondary_radius=0.0889,
            secondary_force=30e3,
            input_torque=200.0,
            load_torque=100.0,
            secondary_speed=750 * RPM,
            secondary_radial_velocity=-0.025,
            slip_parameter=0.98,
            secondary_compression=1500.0,
            tension_ratio=1.5,
            compression_ratio=1.5,
            primary_speed=2500 * RPM,
        ),
    )
