"""Dry friction clutch with two-stage torsional damper (seed 001 eqs. 4-9; DESIGN.md section 4).

The launch device alternative to the torque converter.  Seed 001 section II.B (after Serrarens,
Dassen and Steinbuch 2004): the clutch disc (inertia ``J_cl``, speed ``w_cl``) is pressed
between flywheel and pressure plate and drives the transmission input shaft through coil
springs; ``theta_d = theta_cl - theta_t`` is the damper deflection.

* Friction torque ``T_cl = mu R_eff F_n`` while slipping (eq. 7), ``F_n = u F_max`` with the
  clamp command ``u`` in ``[0, 1]``.  Stick and slip are one regularised Coulomb law
  ``T_cl = mu R_eff F_n tanh((w_e - w_cl) / slip_speed_width)`` (odd, bounded by
  ``mu R_eff F_n``): a "locked" clutch keeps a residual slip of
  ``width * atanh(T / (mu R_eff F_n))``.  A simulation plant may replace it by events.
* Two-stage damper (eq. 4).  Seed 001 writes the torque as ``k(theta_d) theta_d`` with a
  piecewise-constant ``k``, which makes the torque jump at the stage transition; here
  ``k(theta_d)`` is the tangent stiffness ``dT/dtheta_d`` (stage 1 below ``theta_1``, stage 2
  above, blended by :func:`~cvt_casadi._math.smooth_step`) and the spring torque is its
  integral ``k_1 theta + (k_2 - k_1) (r(theta - theta_1) - r(-theta - theta_1))`` with the
  smooth ramp ``r``: continuous, smooth and odd.  Damping ``b_d dtheta_d/dt`` in parallel.
* Disc dynamics (eqs. 5-6): ``J_cl dw_cl/dt = T_cl - T_d`` and ``dtheta_d/dt = w_cl - w_t``,
  with the damper torque ``T_d = T_spring(theta_d) + b_d (w_cl - w_t)`` driving the
  transmission.  Eqs. 8-9 (the seed's dimensionless torque) are not needed in SI form.
"""

from __future__ import annotations

from typing import Any

from .._math import backend, smooth_step
from ..model import Model, ModelBuilder
from ..parameters.clutch import ClutchParams
from .torque_converter import smooth_ramp

SPEED_NOMINAL = 300.0  # rad/s, scale of shaft speeds
TORQUE_NOMINAL = 100.0  # N m, scale of torques
POWER_NOMINAL = 1.0e4  # W, scale of powers


def damper_stiffness(theta_d: Any, params: ClutchParams) -> Any:
    """Tangent stiffness ``k(theta_d) = dT_spring/dtheta_d`` [N m/rad] (seed 001 eq. 4).

    ``k_1`` for ``|theta_d| < theta_1``, ``k_2`` beyond, each step smoothed over
    ``stiffness_transition_width``; even in ``theta_d``.
    """
    k1, k2 = params.damper_stiffness_stage1, params.damper_stiffness_stage2
    theta_1, width = params.damper_transition_angle, params.stiffness_transition_width
    return k1 + (k2 - k1) * (smooth_step(theta_d - theta_1, width)
                             + smooth_step(-theta_d - theta_1, width))


def damper_spring_torque(theta_d: Any, params: ClutchParams) -> Any:
    """Spring torque of the damper ``int_0^theta_d k(theta) dtheta`` [N m], odd in ``theta_d``.

    Tends to ``k_1 theta_d`` below the transition and to
    ``sign(theta_d) (k_1 theta_1 + k_2 (|theta_d| - theta_1))`` above it.
    """
    k1, k2 = params.damper_stiffness_stage1, params.damper_stiffness_stage2
    theta_1, width = params.damper_transition_angle, params.stiffness_transition_width
    return k1 * theta_d + (k2 - k1) * (smooth_ramp(theta_d - theta_1, width)
                                       - smooth_ramp(-theta_d - theta_1, width))


def damper_torque(theta_d: Any, theta_d_rate: Any, params: ClutchParams) -> Any:
    """Damper torque on the transmission input ``T_spring(theta_d) + b_d dtheta_d/dt`` [N m].

    ``theta_d`` [rad] is the deflection ``theta_cl - theta_t``, ``theta_d_rate = w_cl - w_t``
    [rad/s] (seed 001 eqs. 4-6); odd in ``(theta_d, theta_d_rate)``.
    """
    return damper_spring_torque(theta_d, params) + params.damper_damping * theta_d_rate


def clutch_friction_torque(slip_speed: Any, normal_force: Any, params: ClutchParams) -> Any:
    """Friction torque from the engine side to the disc [N m] (seed 001 eq. 7, regularised).

    ``mu R_eff F_n tanh(slip / slip_speed_width)`` with ``slip_speed = w_e - w_cl`` [rad/s]
    and ``normal_force = F_n`` [N]: odd in the slip, bounded by ``mu R_eff F_n``.
    """
    m = backend(slip_speed, normal_force)
    return (params.friction_coefficient * params.effective_radius * normal_force
            * m.tanh(slip_speed / params.slip_speed_width))


def clutch_model(params: ClutchParams, *, symbolic: tuple[str, ...] = (),
                 name: str = "clutch", symbol_type: str = "SX",
                 initial_disc_speed: float = 0.0, initial_deflection: float = 0.0) -> Model:
    """Clutch disc with torsional damper between two speed-driven shafts, as a Model.

    Both shaft speeds are inputs, so the model composes with an engine (whose speed is a
    state) and a transmission input shaft; the outputs give the torques on each.

    Parameters
    ----------
    params : ClutchParams
        Numeric parameters.
    symbolic : tuple of str
        Parameter fields that become model parameters.
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    initial_disc_speed : float
        Start value of the disc speed [rad/s].
    initial_deflection : float
        Start value of the damper deflection [rad].

    Returns
    -------
    Model
        States ``clutch_disc_speed`` [rad/s], ``damper_deflection`` [rad]; inputs
        ``clutch_engine_speed``, ``clutch_transmission_speed`` [rad/s], ``clutch_command``
        [-] in ``[0, 1]``; outputs ``clutch_friction_torque`` (load on the engine),
        ``clutch_damper_torque`` (drive on the transmission), slip, force and powers.
    """
    b = ModelBuilder(name, symbol_type)
    p = b.parameters_from(params, symbolic)
    w_cl = b.state("clutch_disc_speed", "rad/s", nominal=SPEED_NOMINAL,
                   start=initial_disc_speed, description="clutch disc speed")
    theta_d = b.state("damper_deflection", "rad", nominal=0.1, start=initial_deflection,
                      description="damper deflection theta_cl - theta_t")
    w_e = b.input("clutch_engine_speed", "rad/s", nominal=SPEED_NOMINAL,
                  description="flywheel (engine side) speed")
    w_t = b.input("clutch_transmission_speed", "rad/s", nominal=SPEED_NOMINAL,
                  description="transmission input shaft speed")
    command = b.input("clutch_command", "-", default=1.0, bounds=(0.0, 1.0),
                      description="clamp force as a fraction of the maximum (1: closed)")

    normal_force = command * p.max_normal_force
    slip_speed = w_e - w_cl
    t_cl = clutch_friction_torque(slip_speed, normal_force, p)
    rate = w_cl - w_t
    t_d = damper_torque(theta_d, rate, p)
    b.ode("clutch_disc_speed", (t_cl - t_d) / p.disc_inertia)  # seed 001 eq. 5
    b.ode("damper_deflection", rate)  # seed 001 eq. 6

    b.output("clutch_friction_torque", t_cl, "N m", nominal=TORQUE_NOMINAL,
             description="friction torque, engine to disc (load on the engine)")
    b.output("clutch_damper_torque", t_d, "N m", nominal=TORQUE_NOMINAL,
             description="damper torque driving the transmission input")
    b.output("damper_spring_torque", damper_spring_torque(theta_d, p), "N m",
             nominal=TORQUE_NOMINAL, description="elastic part of the damper torque")
    b.output("damper_stiffness", damper_stiffness(theta_d, p), "N m/rad", nominal=1e3,
             description="tangent stiffness k(theta_d)")
    b.output("clutch_slip_speed", slip_speed, "rad/s", nominal=10.0,
             description="w_e - w_cl")
    b.output("clutch_normal_force", normal_force, "N", nominal=1e3,
             description="clamp force F_n")
    b.output("clutch_friction_power", t_cl * slip_speed, "W", nominal=POWER_NOMINAL,
             description="friction loss T_cl (w_e - w_cl)")
    b.output("damper_damping_power", p.damper_damping * rate * rate, "W",
             nominal=POWER_NOMINAL, description="damper loss b_d (w_cl - w_t)^2")
    b.output("clutch_disc_kinetic_energy", 0.5 * p.disc_inertia * w_cl**2, "J",
             nominal=1e2, description="rotational energy of the disc")
    return b.build()
