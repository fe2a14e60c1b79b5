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

from .. import signals
from .._math import backend, smooth_step
from ..assembly import Assembly
from ..model import Model
from ..parameters.clutch import ClutchParams
from .torque_converter import smooth_ramp


def damper_stiffness(theta_d: Any, params: ClutchParams) -> Any:
    """Tangent stiffness ``k(theta_d) = dT_spring/dtheta_d`` [N m/rad] (seed 001 eq. 4).

    ``k_1`` for ``|theta_d| < theta_1``, ``k_2`` beyond, each step smoothed over
    ``stiffness_transition_width``; even in ``theta_d``.

    Parameters
    ----------
    theta_d : float, array or casadi expression
        Damper deflection ``theta_cl - theta_t`` [rad].
    params : ClutchParams
        Dry-clutch and damper parameters.
    """
    k1, k2 = params.damper_stiffness_stage1, params.damper_stiffness_stage2
    theta_1, width = params.damper_transition_angle, params.stiffness_transition_width
    return k1 + (k2 - k1) * (smooth_step(theta_d - theta_1, width)
                             + smooth_step(-theta_d - theta_1, width))


def damper_spring_torque(theta_d: Any, params: ClutchParams) -> Any:
    """Spring torque of the damper ``int_0^theta_d k(theta) dtheta`` [N m], odd in ``theta_d``.

    Tends to ``k_1 theta_d`` below the transition and to
    ``sign(theta_d) (k_1 theta_1 + k_2 (|theta_d| - theta_1))`` above it.

    Parameters
    ----------
    theta_d : float, array or casadi expression
        Damper deflection ``theta_cl - theta_t`` [rad].
    params : ClutchParams
        Dry-clutch and damper parameters.
    """
    k1, k2 = params.damper_stiffness_stage1, params.damper_stiffness_stage2
    theta_1, width = params.damper_transition_angle, params.stiffness_transition_width
    return k1 * theta_d + (k2 - k1) * (smooth_ramp(theta_d - theta_1, width)
                                       - smooth_ramp(-theta_d - theta_1, width))


def damper_torque(theta_d: Any, theta_d_rate: Any, params: ClutchParams) -> Any:
    """Damper torque on the transmission input ``T_spring(theta_d) + b_d dtheta_d/dt`` [N m].

    ``theta_d`` [rad] is the deflection ``theta_cl - theta_t``, ``theta_d_rate = w_cl - w_t``
    [rad/s] (seed 001 eqs. 4-6); odd in ``(theta_d, theta_d_rate)``.

    Parameters
    ----------
    theta_d : float, array or casadi expression
        Damper deflection ``theta_cl - theta_t`` [rad].
    theta_d_rate : float, array or casadi expression
        Deflection rate ``w_cl - w_t`` [rad/s].
    params : ClutchParams
        Dry-clutch and damper parameters.
    """
    return damper_spring_torque(theta_d, params) + params.damper_damping * theta_d_rate


def clutch_friction_torque(slip_speed: Any, normal_force: Any, params: ClutchParams) -> Any:
    """Friction torque from the engine side to the disc [N m] (seed 001 eq. 7, regularised).

    ``mu R_eff F_n tanh(slip / slip_speed_width)`` with ``slip_speed = w_e - w_cl`` [rad/s]
    and ``normal_force = F_n`` [N]: odd in the slip, bounded by ``mu R_eff F_n``.

    Parameters
    ----------
    slip_speed : float, array or casadi expression
        Slip speed ``w_e - w_cl`` [rad/s].
    normal_force : float, array or casadi expression
        Normal (clamp) force ``F_n`` on the disc [N].
    params : ClutchParams
        Dry-clutch and damper parameters.
    """
    m = backend(slip_speed, normal_force)
    return (params.friction_coefficient * params.effective_radius * normal_force
            * m.tanh(slip_speed / params.slip_speed_width))


def add_dry_clutch(asm: Assembly, p: Any, *, engine: str = "engine_speed",
                   transmission: str = "primary_speed", initial_disc_speed: float = 0.0,
                   initial_deflection: float = 0.0) -> None:
    """Submodel: clutch disc with torsional damper between shafts ``engine`` and
    ``transmission`` (seed 001 eqs. 4-7).

    Declares the disc shaft ``clutch_disc_speed``, the state ``damper_deflection`` and the
    input ``clutch_command`` [-] in ``[0, 1]`` (default closed); puts the friction torque
    ``-T_cl`` on the engine shaft, ``T_cl - T_d`` on the disc and the damper torque ``T_d`` on
    the transmission shaft.

    Parameters
    ----------
    asm : Assembly
        The assembly the clutch is added to.
    p : ClutchParams or parameter view
        Clutch parameters, numeric or a parameter view with symbolic fields.
    engine : str
        Name of the engine-side shaft (speed signal).
    transmission : str
        Name of the transmission input shaft the damper drives.
    initial_disc_speed : float
        Start value of the disc speed [rad/s].
    initial_deflection : float
        Start value of the damper deflection [rad].
    """
    w_cl = asm.shaft("clutch_disc_speed", start=initial_disc_speed)
    theta_d = asm.state("damper_deflection", start=initial_deflection)
    command = asm.input("clutch_command", default=1.0)
    w_e, w_t = asm.speed(engine), asm.speed(transmission)
    normal_force = command * p.max_normal_force
    slip_speed = w_e - w_cl
    t_cl = clutch_friction_torque(slip_speed, normal_force, p)
    rate = w_cl - w_t
    t_d = damper_torque(theta_d, rate, p)
    t_spring = damper_spring_torque(theta_d, p)
    asm.inertia("clutch_disc_speed", p.disc_inertia)
    asm.torque(engine, -t_cl)
    asm.torque("clutch_disc_speed", t_cl - t_d)  # seed 001 eq. 5
    asm.torque(transmission, t_d)
    asm.ode("damper_deflection", rate)  # seed 001 eq. 6
    asm.output("clutch_torque", t_cl)
    asm.output("clutch_damper_torque", t_d)
    asm.output("damper_spring_torque", t_spring)
    asm.output("damper_stiffness", damper_stiffness(theta_d, p))
    asm.output("clutch_slip_speed", slip_speed)
    asm.output("clutch_normal_force", normal_force)
    asm.output("clutch_loss", t_cl * slip_speed)
    asm.output("damper_loss", (t_d - t_spring) * rate)
    asm.output("damper_spring_power", t_spring * rate)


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
        [-] in ``[0, 1]``; the outputs of :func:`add_dry_clutch` (``clutch_torque``: load on
        the engine, ``clutch_damper_torque``: drive on the transmission, slip, force, powers).
    """
    asm = signals.assembly(name, symbol_type)
    p = asm.parameters(params, symbolic)
    asm.driven_shaft("clutch_engine_speed")
    asm.driven_shaft("clutch_transmission_speed")
    add_dry_clutch(asm, p, engine="clutch_engine_speed",
                   transmission="clutch_transmission_speed",
                   initial_disc_speed=initial_disc_speed, initial_deflection=initial_deflection)
    return asm.build()
