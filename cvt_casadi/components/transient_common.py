"""What both transient-variator closures share: the modes, the closures and the input checks.

Seed 000 (Bhate 2009): Mode A (``"primary_speed"``, chapter 3), Mode B (``"secondary_force"``,
chapter 4) and both forces given (``"forces"``); the closures are
:mod:`~cvt_casadi.components.variator_belt` (``"belt"``) and
:mod:`~cvt_casadi.components.variator_transient` (``"tracked_element"``).
"""

from __future__ import annotations

from .. import geometry
from ..parameters import TransientCase, TransientVariatorParams

MODES = ("secondary_force", "primary_speed", "forces")
CLOSURES = ("belt", "tracked_element")
_RENAMED_MODES = {"driven_force": "secondary_force", "driver_speed": "primary_speed"}


def check_inputs(params: TransientVariatorParams, case: TransientCase, mode: str) -> None:
    """Raise ValueError for an unknown mode, a self-locking wedge or radii out of range.

    Parameters
    ----------
    params : TransientVariatorParams
        Variator data (wedge margin, radius limits, centre distance).
    case : TransientCase
        Initial radii.
    mode : str
        One of :data:`MODES`.
    """
    if mode not in MODES:
        hint = (f" (renamed to {_RENAMED_MODES[mode]!r})" if mode in _RENAMED_MODES else "")
        raise ValueError(f"mode = {mode!r} is not allowed{hint}: must be one of {list(MODES)}")
    if params.wedge_margin <= params.self_locking_margin:
        raise ValueError(
            f"sheave_half_angle = {params.sheave_half_angle:.4g} rad with "
            f"pulley_friction_coefficient = {params.pulley_friction_coefficient:.4g} "
            f"self-locks: sin(beta) - mu cos(beta) = {params.wedge_margin:.3g} must be > "
            f"self_locking_margin = {params.self_locking_margin:g}")
    lo = params.lower_limit_factor * params.min_radius
    hi = params.upper_limit_factor * params.max_radius
    for name in ("primary_radius", "secondary_radius"):
        value = getattr(case, name)
        if not lo < value < hi:
            raise ValueError(
                f"TransientCase.{name} = {value!r} m is out of range: must lie inside the "
                f"forced-steady-state limits ({lo:.6g} m, {hi:.6g} m) = "
                f"({params.lower_limit_factor:g} r_min, {params.upper_limit_factor:g} r_max)")
    geometry.belt_length(case.primary_radius, case.secondary_radius, params.center_distance)
