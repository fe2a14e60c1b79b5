"""Torque converter with lock-up clutch (seed 004 eqs. 2-4, section 3.5.2; DESIGN.md section 4).

Convention: speed ratio ``SR = w_t / w_i`` (turbine over impeller).  Seed 004 eq. 3 writes
``SR = w_i / w_t``; this module uses the reciprocal, the usual one, so stall is ``SR = 0``,
the coupling point lies below 1 and overrun (the wheels driving the engine) is ``SR > 1``.

* Capacity factor ``K(SR) = w_i / sqrt(T_i)`` [rad/s/(N m)^0.5] (seed 004 eq. 2), i.e.
  ``T_i = w_i^2 / K^2``.
* Torque ratio ``TR(SR) = T_t / T_i`` (seed 004 eq. 4).
* Lock-up clutch in parallel with the converter, with its own command in ``[0, 1]`` (seed 004
  section 3.5.2: locked at the coupling point, unlocked below about 15 km/h; that logic is a
  controller and lives elsewhere).

Both curves are written in the converter slip ``s = (w_i - w_t) / w_ref`` with the reference
speed ``w_ref = max(|w_i|, |w_t|)`` (smoothed): ``s = 1 - SR`` in drive, ``s = 1/SR - 1`` in
overrun, ``|s| <= 2`` for any pair of speeds.  Then ``T_i = w_ref^2 phi(s)``:

* drive (``s > 0``): ``phi = tanh(s / s_K) / tanh(1 / s_K) / K_0^2``, so ``K(0) = K_0``
  exactly, ``K`` rises towards coupling and to infinity at ``SR = 1``, where the converter
  transmits no torque;
* overrun (``s < 0``): the turbine drives the impeller, ``T_i = -w_t^2 tanh(|s| / s_K) /
  tanh(1 / s_K) / K_o^2`` (engine braking); ``K_o`` is reached with the impeller at rest;
* the two amplitudes are blended over ``direction_width`` in ``s``; ``phi`` is odd in sign
  and linear through ``s = 0``, so the torque is smooth across ``SR = 1``.

Written this way the torques are smooth (C-infinity) and bounded for every pair of speeds,
including a stalled or reversed impeller: no division by a speed that can vanish (``w_ref``
is at least ``speed_width``).  ``TR(s) = 1 + a (r(s - s_c) - r(-s_c))`` with the smooth ramp
``r`` (width ``coupling_width``) and ``s_c = 1 - SR_c``: ``TR(0) = TR_0`` exactly, ``TR = 1``
exactly at ``SR = 1``, ``TR -> 1`` above the coupling point (exponentially) and in overrun
(where the stator freewheels and the converter is a fluid coupling).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .. import signals
from .._math import backend, smooth_abs, smooth_max, smooth_step
from ..assembly import Assembly
from ..model import Model, numeric_parameters
from ..parameters.torque_converter import TorqueConverterParams

_RAMP_CUT = 36.0  # log1p(exp(y)) = y to double precision beyond this (exp(-36) = 2e-16)


def smooth_ramp(x: Any, width: Any) -> Any:
    """Smooth ramp ``max(x, 0)``: ``(width / 2) ln(1 + exp(2 x / width))``.

    The integral of :func:`~cvt_casadi._math.smooth_step` (same ``width``); exceeds
    ``max(x, 0)`` by at most ``width ln(2) / 2`` (at ``x = 0``) and approaches it
    exponentially.  Overflow-free for any ``x``.

    Parameters
    ----------
    x : float, array or casadi expression
        Argument, in the unit of ``width`` [SI].
    width : float or casadi expression
        Smoothing width [SI], ``> 0``.
    """
    m = backend(x, width)
    y = 2.0 * x / width
    return 0.5 * width * (m.log1p(m.exp(m.fmin(y, _RAMP_CUT))) + m.fmax(y - _RAMP_CUT, 0.0))


def _slip_of_speed_ratio(speed_ratio: Any) -> Any:
    """Converter slip ``s = (1 - SR) / max(1, |SR|)`` of a speed ratio (``w_i > 0``)."""
    m = backend(speed_ratio)
    return (1.0 - speed_ratio) / m.fmax(1.0, m.fabs(speed_ratio))


def _capacity_coefficient(slip: Any, params: TorqueConverterParams) -> Any:
    """``phi(s) = T_i / w_ref^2`` [N m s^2/rad^2]: ``1/K^2`` in drive, ``-1/K_o^2``-scaled
    in overrun (seed 004 eq. 2 solved for ``T_i``)."""
    m = backend(slip, params.capacity_slip_scale)
    scale = params.capacity_slip_scale
    shape = m.tanh(slip / scale) / m.tanh(1.0 / scale)
    drive = smooth_step(slip, params.direction_width)
    return shape * (drive / params.stall_capacity_factor**2
                    + (1.0 - drive) / params.overrun_capacity_factor**2)


def _torque_ratio_of_slip(slip: Any, params: TorqueConverterParams) -> Any:
    """``TR(s) = 1 + a (r(s - s_c) - r(-s_c))``, ``a`` such that ``TR(1) = TR_0`` (eq. 4)."""
    s_c = 1.0 - params.coupling_speed_ratio
    width = params.coupling_width
    base = smooth_ramp(-s_c, width)
    gain = (params.stall_torque_ratio - 1.0) / (smooth_ramp(1.0 - s_c, width) - base)
    return 1.0 + gain * (smooth_ramp(slip - s_c, width) - base)


def torque_ratio(speed_ratio: Any, params: TorqueConverterParams) -> Any:
    """Torque ratio ``TR(SR) = T_t / T_i`` [-] (seed 004 eq. 4), ``SR = w_t / w_i``.

    ``TR(0) = stall_torque_ratio``, falling almost linearly to 1 at the coupling point
    ``coupling_speed_ratio`` (kink rounded over ``coupling_width``), exactly 1 at ``SR = 1``
    and 1 (to within about ``1e-4``) in overrun.  ``TR >= 1`` for ``SR <= 1``.

    Parameters
    ----------
    speed_ratio : float, array or casadi expression
        Speed ratio ``SR = w_t / w_i`` [-].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    return _torque_ratio_of_slip(_slip_of_speed_ratio(speed_ratio), params)


def capacity_factor(speed_ratio: Any, params: TorqueConverterParams) -> Any:
    """Capacity factor ``K(SR) = w_i / sqrt(|T_i|)`` [rad/s/(N m)^0.5] (seed 004 eq. 2).

    ``K(0) = stall_capacity_factor``; ``K`` rises towards the coupling point and is infinite
    at ``SR = 1`` (no torque).  In overrun (``SR > 1``) the impeller torque is negative and
    ``K`` is taken of its magnitude; ``w_t / sqrt(|T_i|)`` tends to
    ``overrun_capacity_factor`` as ``SR -> inf`` (impeller at rest).

    Parameters
    ----------
    speed_ratio : float, array or casadi expression
        Speed ratio ``SR = w_t / w_i`` [-].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    m = backend(speed_ratio)
    coefficient = _capacity_coefficient(_slip_of_speed_ratio(speed_ratio), params)
    return 1.0 / (m.fmax(1.0, m.fabs(speed_ratio)) * m.sqrt(m.fabs(coefficient)))


def speed_ratio(impeller_speed: Any, turbine_speed: Any, params: TorqueConverterParams) -> Any:
    """Speed ratio ``SR = w_t / w_i`` [-] with a regularised denominator.

    ``SR = w_t w_i / (w_i^2 + w_0^2)``, ``w_0 = speed_width``: equal to ``w_t / w_i`` within
    ``(w_0 / w_i)^2`` relative, and 0 (not infinite) with the impeller at rest.

    Parameters
    ----------
    impeller_speed : float, array or casadi expression
        Impeller (engine side) speed ``w_i`` [rad/s].
    turbine_speed : float, array or casadi expression
        Turbine (transmission side) speed ``w_t`` [rad/s].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    return (turbine_speed * impeller_speed
            / (impeller_speed * impeller_speed + params.speed_width**2))


def reference_speed(impeller_speed: Any, turbine_speed: Any,
                    params: TorqueConverterParams) -> Any:
    """Smooth ``max(|w_i|, |w_t|)`` [rad/s]; at least ``speed_width``.

    Parameters
    ----------
    impeller_speed : float, array or casadi expression
        Impeller (engine side) speed ``w_i`` [rad/s].
    turbine_speed : float, array or casadi expression
        Turbine (transmission side) speed ``w_t`` [rad/s].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    width = params.speed_width
    a, b = smooth_abs(impeller_speed, width), smooth_abs(turbine_speed, width)
    return smooth_max(a, b, width)


def converter_slip(impeller_speed: Any, turbine_speed: Any,
                   params: TorqueConverterParams) -> Any:
    """Converter slip ``s = (w_i - w_t) / max(|w_i|, |w_t|)`` [-] (smoothed), ``|s| <= 2``.

    ``1 - SR`` in drive, ``1/SR - 1`` in overrun; 0 at ``SR = 1``, 1 at stall.

    Parameters
    ----------
    impeller_speed : float, array or casadi expression
        Impeller (engine side) speed ``w_i`` [rad/s].
    turbine_speed : float, array or casadi expression
        Turbine (transmission side) speed ``w_t`` [rad/s].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    return (impeller_speed - turbine_speed) / reference_speed(impeller_speed, turbine_speed,
                                                              params)


def converter_torques(impeller_speed: Any, turbine_speed: Any,
                      params: TorqueConverterParams) -> tuple[Any, Any]:
    """Hydrodynamic impeller and turbine torques ``(T_i, T_t)`` [N m] (seed 004 eqs. 2-4).

    ``T_i`` loads the impeller (positive in drive: the engine pushes the oil), ``T_t`` drives
    the turbine (positive in drive).  ``T_i = w_ref^2 phi(s)`` (``= w_i^2 / K(SR)^2`` in
    drive), ``T_t = TR(s) T_i``; both are zero at ``SR = 1`` and negative in overrun (engine
    braking).  Smooth and bounded for all speeds, the impeller at rest or reversed included.

    Parameters
    ----------
    impeller_speed : float, array or casadi expression
        Impeller (engine side) speed ``w_i`` [rad/s].
    turbine_speed : float, array or casadi expression
        Turbine (transmission side) speed ``w_t`` [rad/s].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    ref = reference_speed(impeller_speed, turbine_speed, params)
    slip = (impeller_speed - turbine_speed) / ref
    impeller_torque = ref * ref * _capacity_coefficient(slip, params)
    return impeller_torque, _torque_ratio_of_slip(slip, params) * impeller_torque


def lockup_torque(command: Any, slip_speed: Any, params: TorqueConverterParams) -> Any:
    """Lock-up clutch torque from impeller to turbine side [N m].

    Regularised Coulomb friction ``u T_lu,max tanh((w_i - w_t) / width)`` (seed 004 section
    3.5.2: lock-up clutch in parallel), ``u = command`` in ``[0, 1]`` (fraction of the apply
    pressure), ``slip_speed = w_i - w_t`` [rad/s], ``width = lockup_slip_width``.  Odd in the
    slip, bounded by ``u T_lu,max``; a locked clutch keeps a residual slip of
    ``width * atanh(T / (u T_lu,max))``.

    Parameters
    ----------
    command : float, array or casadi expression
        Lock-up command ``u`` [-], in ``[0, 1]`` (fraction of the apply pressure).
    slip_speed : float, array or casadi expression
        Slip speed ``w_i - w_t`` [rad/s].
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    m = backend(command, slip_speed)
    return (command * params.lockup_capacity
            * m.tanh(slip_speed / params.lockup_slip_width))


@functools.lru_cache(maxsize=64)
def check_curves(params: TorqueConverterParams) -> None:
    """Reject curves that return more power than they take (``TR SR <= 1`` in drive,
    ``1 / (TR SR) <= 1`` in overrun, on the whole curve), with a message naming the fields.

    Called when a model is built (the parameter set itself validates its own data only).

    Parameters
    ----------
    params : TorqueConverterParams
        Torque-converter parameters (numeric).
    """
    sr_drive = np.linspace(0.0, 1.0, 2001)
    eta = sr_drive * torque_ratio(sr_drive, params)
    if np.max(eta) > 1.0 + 1e-12:
        k = int(np.argmax(eta))
        raise ValueError(
            f"{type(params).__name__}: stall_torque_ratio = {params.stall_torque_ratio!r} with "
            f"coupling_speed_ratio = {params.coupling_speed_ratio!r} gives a drive efficiency "
            f"TR * SR = {eta[k]:.6g} > 1 at SR = {sr_drive[k]:.4g}: lower either")
    sr_over = np.linspace(1.0, 20.0, 2001)[1:]
    if np.min(sr_over * torque_ratio(sr_over, params)) < 1.0 - 1e-12:
        raise ValueError(
            f"{type(params).__name__}: coupling_width = {params.coupling_width!r} gives an "
            "overrun efficiency > 1: make it smaller")


def coupling_capacity_factor(params: TorqueConverterParams) -> float:
    """Capacity factor at the coupling point ``K(SR_c)`` [rad/s/(N m)^0.5].

    Parameters
    ----------
    params : TorqueConverterParams
        Torque-converter and lock-up clutch parameters.
    """
    return float(capacity_factor(params.coupling_speed_ratio, params))


def add_torque_converter(asm: Assembly, p: Any, *, impeller: str = "impeller_speed",
                         turbine: str = "turbine_speed") -> None:
    """Submodel: converter and lock-up clutch between shafts ``impeller`` and ``turbine``.

    Declares the input ``lockup_command`` [-] in ``[0, 1]``; puts ``-(T_i + T_lu)`` on the
    impeller shaft, ``T_t + T_lu`` on the turbine shaft and the impeller and turbine
    inertias on them (seed 004 eqs. 2-4); publishes speed ratio, torques and losses.

    Parameters
    ----------
    asm : Assembly
        The assembly the converter is added to.
    p : TorqueConverterParams or parameter view
        Converter parameters, numeric or a parameter view with symbolic fields.
    impeller : str
        Name of the impeller shaft (speed signal).
    turbine : str
        Name of the turbine shaft.
    """
    check_curves(numeric_parameters(p))
    w_i, w_t = asm.speed(impeller), asm.speed(turbine)
    command = asm.input("lockup_command")
    t_i, t_t = converter_torques(w_i, w_t, p)
    slip_speed = w_i - w_t
    t_lu = lockup_torque(command, slip_speed, p)
    asm.inertia(impeller, p.impeller_inertia)
    asm.inertia(turbine, p.turbine_inertia)
    asm.torque(impeller, -(t_i + t_lu))
    asm.torque(turbine, t_t + t_lu)
    sr = speed_ratio(w_i, w_t, p)
    asm.output("converter_speed_ratio", sr)
    asm.output("converter_slip", converter_slip(w_i, w_t, p))
    asm.output("converter_torque_ratio", torque_ratio(sr, p))
    asm.output("impeller_torque", t_i)
    asm.output("turbine_torque", t_t)
    asm.output("lockup_torque", t_lu)
    asm.output("lockup_slip_speed", slip_speed)
    asm.output("converter_loss", t_i * w_i - t_t * w_t)
    asm.output("lockup_loss", t_lu * slip_speed)


def torque_converter_model(params: TorqueConverterParams, *, symbolic: tuple[str, ...] = (),
                           name: str = "torque_converter", symbol_type: str = "SX",
                           initial_impeller_speed: float = 84.0,
                           initial_turbine_speed: float = 0.0) -> Model:
    """Standalone torque converter with lock-up clutch as a :class:`~cvt_casadi.model.Model`.

    ``J_i dw_i/dt = T_drive - T_i - T_lu`` and ``J_t dw_t/dt = T_t + T_lu - T_load``.

    Parameters
    ----------
    params : TorqueConverterParams
        Numeric parameters.
    symbolic : tuple of str
        Parameter fields that become model parameters.
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    initial_impeller_speed, initial_turbine_speed : float
        Start values of the shaft speeds [rad/s] (default: idle, about 800 rpm, at rest).

    Returns
    -------
    Model
        States ``impeller_speed``, ``turbine_speed`` [rad/s]; inputs
        ``impeller_drive_torque``, ``turbine_load_torque`` [N m], ``lockup_command`` [-] in
        ``[0, 1]``; the outputs of :func:`add_torque_converter`, the shaft powers
        ``input_power`` (into the impeller) and ``output_power`` (out of the turbine) [W] and
        the kinetic energy.
    """
    asm = signals.assembly(name, symbol_type)
    p = asm.parameters(params, symbolic)
    w_i = asm.shaft("impeller_speed", start=initial_impeller_speed)
    w_t = asm.shaft("turbine_speed", start=initial_turbine_speed)
    t_drive = asm.input("impeller_drive_torque")
    t_load = asm.input("turbine_load_torque")
    asm.torque("impeller_speed", t_drive)
    asm.torque("turbine_speed", -t_load)
    add_torque_converter(asm, p)
    asm.output("input_power", t_drive * w_i)
    asm.output("output_power", t_load * w_t)
    return asm.build()
