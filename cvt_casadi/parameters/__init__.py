"""Validated, frozen parameter sets (SI units); presets live in :mod:`cvt_casadi.presets`."""

from .base import Parameters, check_integer, choice, quantity
from .cmm import BAND_SEGMENT_MODELS, CMMParams
from .transient import TransientCase, TransientVariatorParams
from .variator import SHIFT_LAWS, VariatorParams
from .vehicle import DrivelineParams, VehicleParams

__all__ = [
    "BAND_SEGMENT_MODELS",
    "SHIFT_LAWS",
    "CMMParams",
    "DrivelineParams",
    "Parameters",
    "TransientCase",
    "TransientVariatorParams",
    "VariatorParams",
    "VehicleParams",
    "check_integer",
    "choice",
    "quantity",
]
