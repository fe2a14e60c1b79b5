"""The causal minimal-loss clamping inside the baseline controller (issue 12 item 3).

``BaselineSettings(clamping_strategy="optimal")`` sizes the secondary force from the
steady-state minimal-loss map (:mod:`controllers.clamping_map`) at three torque estimates
(:func:`lean_torque_estimates`), holds it at its peak (:func:`peak_hold`), raises it by a slip
feedback (:func:`optimal_secondary_force`) and keeps a share of the safety-factor law while the
launch device engages (:func:`engagement_share`); :class:`OptimalClampingLoop` holds the
settings.  The pieces are expressions on the controller's :class:`~cvt_casadi.model.
ModelBuilder` (states for the filters and holds); they use the components' formulas only.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cvt_casadi._math import smooth_abs, smooth_max, smooth_step
from cvt_casadi.components import variator as var
from cvt_casadi.parameters import Parameters, quantity
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.prediction import upstream_inertia

from .clamping_map import cached_clamping_map
from .optimal_clamping import OptimalClampingSettings


@dataclasses.dataclass(frozen=True)
class OptimalClampingLoop(Parameters):
    """The causal minimal-loss clamping of the closed loop (``clamping_strategy="optimal"``).

    Secondary force: the largest of the map's forces at the torque the launch device
    delivers, at the belt torque and at the engine's heading torque
    (:func:`lean_torque_estimates`), held at its peak (:func:`peak_hold`), plus a slip
    feedback
    ``gain * F_map * max(0, tau_slip - threshold)`` with ``tau_slip`` the torque ratio the
    measured slip means on the traction curve (the larger of both pulleys'), so an unmodelled
    torque that drives the belt towards the traction peak raises the clamping.  The primary
    floor is the margin's capacity requirement plus ``primary_reserve``.
    """

    slip_feedback_gain: float = quantity("-", low=0.0, low_inclusive=True, default=4.0,
                                         description="relative secondary force per unit "
                                                     "torque ratio above the threshold")
    slip_feedback_threshold: float = quantity("-", low=0.0, high=2.0, default=0.95,
                                              description="torque ratio from the measured "
                                                          "slip where the feedback starts")
    primary_reserve: float = quantity("N", low=0.0, low_inclusive=True, default=0.0,
                                      description="primary force above its margin "
                                                  "requirement")
    derivative_filter_time: float = quantity("s", low=0.0, default=0.02,
                                             description="filter of the measured speeds' "
                                                         "derivatives")
    shift_rate_filter_time: float = quantity("s", low=0.0, default=0.05,
                                             description="low-pass of the model shift rate")
    hold_rise_time: float = quantity("s", low=0.0, default=0.005,
                                     description="peak-hold of the requests: rise")
    hold_release_time: float = quantity("s", low=0.0, default=0.5,
                                        description="peak-hold of the requests: release")
    engagement_slip: float = quantity("rad/s", low=0.0, default=2.0,
                                      description="launch-device slip above which an "
                                                  "engaging device counts as engaging")
    engagement_safety_share: float = quantity(
        "-", low=0.0, high=2.0, low_inclusive=True, default=1.25,
        description="share of the safety-factor law kept while the launch device engages")


def engagement_share(b: Any, loop: OptimalClampingLoop, command: Any, engine_speed: Any,
                     primary_speed: Any) -> Any:
    """Share of the safety-factor law kept while the launch device engages (output and state
    ``launch_engaging``, held by :func:`peak_hold`).

    While the lock-up or the clutch engages (its ``command`` between 2e-4 and 98 % and the
    device slipping by more than ``loop.engagement_slip``) the torque can swing faster than the
    valve (40 ms) and the estimate (20 ms) follow; the share is held for the release time after
    the lock-in.  2e-4: the dry clutch's command is about to rise (the engine within about
    17 rad/s of the launch speed; at idle it is 1e-7), so the forces are up before the clutch
    grips.

    Parameters
    ----------
    b : ModelBuilder or Assembly
        The controller model being built.
    loop : OptimalClampingLoop
        Settings of the causal minimal-loss strategy.
    command : casadi expression
        Lock-up or clutch command [-], in ``[0, 1]``.
    engine_speed : casadi expression
        Measured engine speed [rad/s].
    primary_speed : casadi expression
        Measured primary speed [rad/s].
    """
    slipping = smooth_step(smooth_abs(engine_speed - primary_speed, 0.1) - loop.engagement_slip,
                           0.25 * loop.engagement_slip)
    return peak_hold(b, "launch_engaging", loop.engagement_safety_share
                     * smooth_step(command - 2e-4, 1e-4) * smooth_step(0.98 - command, 0.005)
                     * slipping, "-", 1.0, loop)


def lean_torque_estimates(b: Any, powertrain: Powertrain, loop: OptimalClampingLoop,
                          meas: dict[str, Any], multiplication: Any, shift_estimate: Any,
                          heading_torque: Any) -> tuple[Any, Any, Any]:
    """Torque the launch device delivers to the primary and the belt torque [N m] (signed)
    for the lean strategies (``clamping_strategy`` "optimal" and "schedule").

    Engine-shaft balance: the launch device receives ``T_e - T_pump - J_e dw_e/dt``
    (``J_e``: engine and impeller, or engine and clutch disc,
    :func:`~cvt_casadi.prediction.upstream_inertia`) and delivers it times the converter's
    multiplication; ``dw_e/dt`` is a filtered derivative of the measured engine speed (time
    constant ``OptimalClampingLoop.derivative_filter_time``), so the engine's inertia torque
    is seen in every phase: shifts, lock-up and clutch engagement, launch.  The belt torque is
    the delivered torque less ``J_p dw_p/dt`` (pulley and turbine) with
    ``dw_p/dt = r w_s + i dw_s/dt``: ``r`` the shift law's rate at the measured forces,
    low-passed (``shift_rate_filter_time``), and ``dw_s/dt`` a filtered derivative of the
    measured secondary speed.  (The ratio loop's intended rate in place of ``r`` missed the
    real shift rate: 24 s above capacity on the WLTC against 7.8 s with ``r``, at an early
    stage of this strategy.)  Third: the delivered torque with the torque the engine heads
    to at the throttle request (``heading_torque``, :func:`~cvt_casadi.components.engine.
    steady_torque`) in place of the measured one: the engine's torque lag (0.11 s) is longer
    than the secondary valve's (0.04 s), so a tip-in is clamped before its torque arrives.

    Parameters
    ----------
    b : ModelBuilder or Assembly
        The controller model being built.
    powertrain : Powertrain
        The plant (its parameters and launch device).
    loop : OptimalClampingLoop
        Settings of the causal minimal-loss strategy.
    meas : dict
        Measured signals by name (``engine_speed``, ``secondary_speed``, ``engine_torque``,
        ``pump_torque``, ``ratio``) [SI].
    multiplication : casadi expression
        Torque multiplication of the launch device [-].
    shift_estimate : casadi expression
        Shift rate of the shift law at the measured forces [1/s].
    heading_torque : casadi expression
        Engine torque at the throttle request [N m].
    """
    # the filters start at the plant's initial speeds (at 0 they would read a spurious
    # acceleration at t = 0)
    plant = powertrain.model
    initial = {**dict(zip(plant.names("state"), plant.default_vector("state"), strict=True)),
               **plant.evaluate()}

    def derivative(name: str, signal: Any, description: str) -> Any:
        filtered = b.state(name, "rad/s", nominal=100.0,
                           start=initial[name.replace("_filtered", "")],
                           description=description)
        rate = (signal - filtered) / loop.derivative_filter_time
        b.ode(name, rate)
        return rate

    w_s = meas["secondary_speed"]
    dw_e = derivative("engine_speed_filtered", meas["engine_speed"],
                      "low-passed engine speed (its derivative)")
    dw_s = derivative("secondary_speed_filtered", w_s,
                      "low-passed secondary speed (its derivative)")
    rate = b.state("shift_rate_filtered", "1/s", nominal=1.0,
                   description="low-passed shift-law rate at the measured forces")
    b.ode("shift_rate_filtered", (shift_estimate - rate) / loop.shift_rate_filter_time)
    c, launch = powertrain.params, powertrain.launch
    j_primary = upstream_inertia(c, launch, 0.0)
    j_engine = upstream_inertia(c, launch, 1.0) - j_primary
    inertia = meas["pump_torque"] + j_engine * dw_e
    delivered = multiplication * (meas["engine_torque"] - inertia)
    return (delivered, delivered - j_primary * (rate * w_s + meas["ratio"] * dw_s),
            multiplication * (heading_torque - inertia))


def peak_hold(b: Any, name: str, value: Any, unit: str, nominal: float,
               loop: OptimalClampingLoop) -> Any:
    """``value`` followed upwards within ``loop.hold_rise_time`` and downwards within
    ``loop.hold_release_time`` (a state ``name``): a clamping request that rises at once and
    is released slowly, so a torque that swings faster than the release (a torsional
    oscillation, a shock's rebound) is clamped at its peak instead of being followed (the
    secondary force moves the ratio, and following it closes a loop through the shift).

    Parameters
    ----------
    b : ModelBuilder or Assembly
        The controller model being built.
    name : str
        Name of the held state.
    value : casadi expression
        Signal to hold [SI].
    unit : str
        Its unit.
    nominal : float
        Nominal value of the state [SI].
    loop : OptimalClampingLoop
        Settings of the causal minimal-loss strategy.
    """
    held = b.state(name, unit, nominal=nominal, start=0.0,
                   description=f"peak-hold of the {name.replace('_held', '')} request")
    up = smooth_max(value - held, 0.0, 1e-3 * nominal)
    down = smooth_max(held - value, 0.0, 1e-3 * nominal)
    b.ode(name, up / loop.hold_rise_time - down / loop.hold_release_time)
    return held


def optimal_secondary_force(powertrain: Powertrain, margin: OptimalClampingSettings,
                            loop: OptimalClampingLoop, engine_side: Any, belt_side: Any,
                            heading: Any, ratio: Any, w_p: Any, w_s: Any, f_p: Any,
                            f_s: Any) -> Any:
    """Secondary force of the causal minimal-loss strategy [N] (:class:`OptimalClampingLoop`).

    ``engine_side``: the torque the launch device delivers, ``belt_side``: the belt torque,
    ``heading``: the delivered torque at the engine's target torque [N m]
    (:func:`lean_torque_estimates`; signed: the map knows coasting from driving).

    Parameters
    ----------
    powertrain : Powertrain
        The plant (its parameters and launch device).
    margin : OptimalClampingSettings
        Margin of the minimal-loss map.
    loop : OptimalClampingLoop
        Settings of the causal minimal-loss strategy.
    engine_side : casadi expression
        Torque the launch device delivers [N m] (signed).
    belt_side : casadi expression
        Belt torque [N m] (signed).
    heading : casadi expression
        Delivered torque at the engine's target torque [N m] (signed).
    ratio : casadi expression
        Measured geometric ratio [-].
    w_p, w_s : casadi expression
        Measured primary and secondary speed [rad/s].
    f_p, f_s : casadi expression
        Measured primary and secondary clamping force [N].
    """
    c = powertrain.params
    cmap = cached_clamping_map(c, powertrain.launch, margin)
    f_map = cmap.lookup("secondary_force", engine_side, ratio, w_p)
    for torque in (belt_side, heading):
        f_map = smooth_max(f_map, cmap.lookup("secondary_force", torque, ratio, w_p), 200.0)
    # slip feedback: the torque ratio the measured slip means on the traction curve
    vpar = c.variator
    tau_s = smooth_abs(var.traction_coefficient(var.slip(w_p, w_s, ratio, vpar), ratio, vpar),
                       1e-4) / vpar.friction_coefficient
    tau_slip = smooth_max(tau_s, tau_s * f_s / smooth_max(f_p, 100.0, 100.0), 0.01)
    excess = smooth_max(tau_slip - loop.slip_feedback_threshold, 0.0, 0.01)
    return f_map * (1.0 + loop.slip_feedback_gain * excess)


