"""Validated, frozen parameter sets (SI units); presets live in :mod:`cvt_casadi.presets`."""

from .base import Parameters, choice, quantity
from .transient import TransientCase, TransientVariatorParams
from .variator import SHIFT_LAWS, VariatorParams
from .vehicle import DrivelineParams, VehicleParams

__all__ = [
    "SHIFT_LAWS", "DrivelineParams", "Parameters", "TransientCase", "TransientVariatorParams",
    "VariatorParams", "VehicleParams", "choice", "quantity",
]
