"""Parameters of the spark-ignition engine (DESIGN.md section 4; seeds 001, 004).

:class:`EngineParams` holds the full-load curve anchors (rated power and maximum torque with
their speeds, full-load torque at idle), the motoring (friction and pumping) torque at closed
throttle, the throttle characteristic, the torque dynamics of seed 004 eq. 1 (first-order lag
``k_tau`` and dead time ``tau``), the inertia and the Willans-type fuel model.  The formulas
that use them are in :mod:`cvt_casadi.components.engine`.

:func:`passenger_car_engine` is seed 004's engine: 56 kW and 115 N m (Appendix A); every other
value is a documented assumption.
"""

from __future__ import annotations

import dataclasses
import itertools

from ..units import RPM
from .base import Parameters, quantity

# Full-load fields that fix the shape coefficients of the full-load curve (computed numerically
# from them, so they cannot be made symbolic in a model).
FULL_LOAD_FIELDS = ("rated_power", "rated_speed", "max_torque", "max_torque_speed",
                    "idle_speed", "idle_full_load_torque")


@dataclasses.dataclass(frozen=True)
class EngineParams(Parameters):
    """Spark-ignition engine: full-load curve, motoring torque, torque dynamics, fuel map.

    Full load (see :func:`cvt_casadi.components.engine.full_load_torque`): a smooth curve
    through ``max_torque`` at ``max_torque_speed`` (its maximum), ``rated_power`` at
    ``rated_speed`` (the maximum of the power curve) and ``idle_full_load_torque`` at
    ``idle_speed``.  Motoring torque at closed throttle:
    ``-(c0 + c1 w + c2 w^2)`` (friction and pumping drag).  Fuel (Willans form): fuel power
    ``= (T + T_friction) w (1 + enrichment) / eta_i(w)`` with an indicated efficiency peaking at
    ``efficiency_peak_speed`` and a full-load enrichment above ``enrichment_onset_load``.
    """

    rated_power: float = quantity("W", low=0.0, description="maximum power P_emax")
    rated_speed: float = quantity("rad/s", low=0.0, description="speed of maximum power")
    max_torque: float = quantity("N m", low=0.0, description="maximum torque T_emax")
    max_torque_speed: float = quantity("rad/s", low=0.0, description="speed of maximum torque")
    idle_speed: float = quantity("rad/s", low=0.0, description="idle speed")
    max_speed: float = quantity("rad/s", low=0.0, description="maximum (cut-off) speed")
    rev_limiter_band: float = quantity("rad/s", low=0.0, description="speed band below "
                                       "max_speed over which the fuel cut fades the torque "
                                       "to the motoring torque")
    idle_full_load_torque: float = quantity("N m", low=0.0,
                                            description="full-load torque at idle speed")
    inertia: float = quantity("kg m^2", low=0.0,
                              description="engine inertia J_e (crank train and flywheel)")
    motoring_torque_constant: float = quantity("N m", low=0.0, low_inclusive=True,
                                               description="c0 of the motoring drag")
    motoring_torque_linear: float = quantity("N m s/rad", low=0.0, low_inclusive=True,
                                             description="c1 of the motoring drag (c1 w)")
    motoring_torque_quadratic: float = quantity("N m s^2/rad^2", low=0.0, low_inclusive=True,
                                                description="c2 of the motoring drag (c2 w^2)")
    throttle_progressivity: float = quantity("-", low=0.0, high=20.0,
                                             description="k of the throttle characteristic "
                                                         "(1 - e^(-k a)) / (1 - e^(-k))")
    lag_time_constant: float = quantity("s", low=0.0, high=5.0,
                                        description="k_tau, first-order lag (seed 004 eq. 1)")
    dead_time: float = quantity("s", low=0.0, high=1.0,
                                description="tau, dead time (seed 004 eq. 1, Pade(1,1))")
    peak_indicated_efficiency: float = quantity("-", low=0.0, high=0.6,
                                                description="eta_i at efficiency_peak_speed")
    efficiency_peak_speed: float = quantity("rad/s", low=0.0,
                                            description="speed of the peak indicated "
                                                        "efficiency")
    efficiency_speed_curvature: float = quantity("-", low=0.0, high=5.0, low_inclusive=True,
                                                 description="k_eta in eta_i = eta_peak / "
                                                             "(1 + k_eta ln^2(w / w_eta))")
    enrichment_onset_load: float = quantity("-", low=0.0, high=1.0,
                                            description="load fraction T / T_full where "
                                                        "full-load enrichment starts")
    enrichment_gain: float = quantity("-", low=0.0, high=5.0, low_inclusive=True,
                                      description="extra fuel per unit load beyond the onset")
    fuel_lower_heating_value: float = quantity("J/kg", low=0.0, description="LHV of the fuel")
    fuel_density: float = quantity("kg/m^3", low=0.0, description="fuel density")
    motoring_speed_width: float = quantity("rad/s", low=0.0, high=50.0, default=1.0,
                                           description="smoothing of sign(w) and |w| near "
                                                       "standstill")
    fuel_cut_width: float = quantity("N m", low=0.0, high=10.0, default=0.5,
                                     description="smoothing of max(indicated torque, 0): "
                                                 "the fuel cut")
    enrichment_width: float = quantity("-", low=0.0, high=0.2, default=0.03,
                                       description="softplus width of the enrichment onset")
    full_load_clip_width: float = quantity("N m", low=0.0, high=10.0, default=1.0,
                                           description="knee of the full-load clip below "
                                                       "the full-load torque")
    bsfc_power_width: float = quantity("W", low=0.0, high=1e4, default=100.0,
                                       description="regularisation of the power in the BSFC "
                                                   "model output")

    def _check_relations(self) -> None:
        owner = type(self).__name__
        speeds = (("idle_speed", self.idle_speed), ("max_torque_speed", self.max_torque_speed),
                  ("rated_speed", self.rated_speed))
        for (lo_name, lo), (name, value) in itertools.pairwise(speeds):
            if not value > lo:
                raise ValueError(f"{owner}.{name} = {value!r} rad/s is out of range: must be "
                                 f"{lo_name} < value ({lo:g} < value)")
        if not self.max_speed >= self.rated_speed:
            raise ValueError(f"{owner}.max_speed = {self.max_speed!r} rad/s is out of range: "
                             f"must be rated_speed <= value ({self.rated_speed:g} <= value)")
        if not self.rev_limiter_band < self.max_speed - self.rated_speed:
            raise ValueError(f"{owner}.rev_limiter_band = {self.rev_limiter_band!r} rad/s is "
                             "out of range: must be < max_speed - rated_speed "
                             f"({self.max_speed - self.rated_speed:g}), so the fuel cut "
                             "leaves the rated power")
        low = self.max_torque * self.max_torque_speed
        high = self.max_torque * self.rated_speed
        if not low < self.rated_power < high:
            raise ValueError(
                f"{owner}.rated_power = {self.rated_power!r} W is out of range: must be "
                f"max_torque * max_torque_speed < value < max_torque * rated_speed "
                f"({low:g} < value < {high:g}); otherwise torque and power maxima conflict")
        idle_drag = (self.motoring_torque_constant + self.motoring_torque_linear * self.idle_speed
                     + self.motoring_torque_quadratic * self.idle_speed**2)
        if not idle_drag < self.idle_full_load_torque < self.max_torque:
            raise ValueError(f"{owner}.idle_full_load_torque = {self.idle_full_load_torque!r} "
                             f"N m is out of range: must be motoring drag at idle < value < "
                             f"max_torque ({idle_drag:g} < value < {self.max_torque:g})")
        if not self.idle_speed <= self.efficiency_peak_speed <= self.max_speed:
            raise ValueError(f"{owner}.efficiency_peak_speed = {self.efficiency_peak_speed!r} "
                             f"rad/s is out of range: must be idle_speed <= value <= max_speed "
                             f"({self.idle_speed:g} <= value <= {self.max_speed:g})")
        drag = (self.motoring_torque_constant + self.motoring_torque_linear * self.max_speed
                + self.motoring_torque_quadratic * self.max_speed**2)
        if not drag < self.rated_power / self.rated_speed:
            raise ValueError(f"{owner}: motoring drag at max_speed = {drag:g} N m (from "
                             "motoring_torque_constant, motoring_torque_linear, "
                             "motoring_torque_quadratic) is out of range: must be below the "
                             f"torque at rated power ({self.rated_power / self.rated_speed:g} "
                             "N m)")


def passenger_car_engine(**changes: float) -> EngineParams:
    """Spark-ignition engine of seed 004's light passenger car (Appendix A), SI units.

    Seed 004, Appendix A gives the maximum power (56 kW) and the maximum torque (115 N m);
    seed 004 eq. 1 gives the form of the torque dynamics but not its constants.  Every other
    value is an assumption, typical of a 1.3 L naturally aspirated four-cylinder petrol engine
    with that rating, marked below.  ``changes`` override single fields.

    Parameters
    ----------
    changes : float
        Fields to override, by name, in the field's unit [SI] (validated again).
    """
    values = dict(
        rated_power=56e3,  # seed 004, Appendix A: P_emax = 56 kW
        max_torque=115.0,  # seed 004, Appendix A: T_emax = 115 N m
        # assumption: rated speed 6000 rpm and maximum torque at 3800 rpm, typical of 1.3 L
        # NA petrol engines of 55-65 kW; the power at maximum torque is then 45.8 kW.
        rated_speed=6000 * RPM,
        max_torque_speed=3800 * RPM,
        idle_speed=800 * RPM,  # assumption: warm idle of a small petrol engine
        max_speed=6500 * RPM,  # assumption: fuel cut-off 500 rpm above rated speed
        # assumption: the rev limiter fades the torque out over the last 200 rpm below
        # max_speed (a soft limiter; hard fuel-cut limiters switch within ~100-200 rpm)
        rev_limiter_band=200 * RPM,
        idle_full_load_torque=80.0,  # assumption: ~70 % of T_max at idle (NA engine)
        # assumption: crank train, rods and flexplate of a 1.3 L engine; the converter impeller
        # and the primary pulley are separate inertias of their own components.
        inertia=0.12,
        # assumption: closed-throttle motoring (friction + pumping) drag of about 10.5 N m at
        # idle, 20 N m at 4000 rpm and 31 N m at 6000 rpm, i.e. a motoring mean effective
        # pressure of 1.0-3.0 bar for 1.3 L (order of Heywood's friction correlation).
        motoring_torque_constant=9.0,
        motoring_torque_linear=0.01,
        motoring_torque_quadratic=4.0e-5,
        # assumption: moderately progressive throttle body (20 % opening gives 45 % of the
        # motoring-to-full-load torque range).
        throttle_progressivity=2.0,
        # assumption: k_tau = intake-manifold filling time constant 4 pi V_m / (eta_v V_d w)
        # with V_m / V_d = 1.5 and eta_v = 0.85 at about 1900 rpm, the centre of the
        # drive-cycle region (0.27 s at idle, 0.05 s at 4000 rpm); the seed keeps it constant.
        lag_time_constant=0.11,
        # assumption: induction-to-power-stroke delay of ~1.5 revolutions at 2000 rpm (45 ms)
        # plus one engine-control cycle (~15 ms).
        dead_time=0.06,
        # assumption: indicated efficiency 0.40 peaking at 2600 rpm; with the friction and
        # enrichment below, the BSFC island is 248-249 g/kWh near 2200 rpm at 77 % load and the
        # BSFC exceeds 480 g/kWh at 10 % load, as in published maps of such engines.
        peak_indicated_efficiency=0.40,
        efficiency_peak_speed=2600 * RPM,
        efficiency_speed_curvature=0.08,
        # assumption: enrichment from 80 % load, 14 % extra fuel at full load (lambda ~ 0.88)
        enrichment_onset_load=0.80,
        enrichment_gain=0.7,
        fuel_lower_heating_value=43.0e6,  # assumption: petrol (EN 228), 43 MJ/kg
        fuel_density=745.0,  # assumption: petrol at 15 degC, 0.745 kg/L
    )
    values.update(changes)
    return EngineParams(**values)
