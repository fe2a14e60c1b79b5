"""One set of elementary functions for numbers, NumPy arrays and CasADi symbols.

Component formulas are written once and must evaluate on floats (for checks and plots),
on NumPy arrays (vectorised post-processing) and on CasADi ``SX``/``MX``/``DM`` (for the
symbolic model).  :func:`backend` returns the namespace that fits the arguments.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import casadi as cs
import numpy as np

_CASADI_TYPES = (cs.SX, cs.MX, cs.DM)

_numpy_ns = SimpleNamespace(
    sin=np.sin, cos=np.cos, tan=np.tan, asin=np.arcsin, acos=np.arccos, atan=np.arctan,
    atan2=np.arctan2, sqrt=np.sqrt, tanh=np.tanh, exp=np.exp, log=np.log, log1p=np.log1p,
    fabs=np.abs, fmax=np.maximum, fmin=np.minimum, pi=math.pi, symbolic=False,
)
_casadi_ns = SimpleNamespace(
    sin=cs.sin, cos=cs.cos, tan=cs.tan, asin=cs.asin, acos=cs.acos, atan=cs.atan,
    atan2=cs.atan2, sqrt=cs.sqrt, tanh=cs.tanh, exp=cs.exp, log=cs.log, log1p=cs.log1p,
    fabs=cs.fabs, fmax=cs.fmax, fmin=cs.fmin, pi=math.pi, symbolic=True,
)


def is_symbolic(*args: Any) -> bool:
    """Return True if any argument is a CasADi object (SX, MX or DM)."""
    return any(isinstance(a, _CASADI_TYPES) for a in args)


def backend(*args: Any) -> SimpleNamespace:
    """Namespace of elementary functions suitable for ``args`` (CasADi or NumPy)."""
    return _casadi_ns if is_symbolic(*args) else _numpy_ns


def smooth_abs(x: Any, width: float) -> Any:
    """Smooth absolute value ``sqrt(x^2 + width^2)``; exceeds ``|x|`` by at most ``width``."""
    m = backend(x)
    return m.sqrt(x * x + width * width)


def smooth_max(a: Any, b: Any, width: Any) -> Any:
    """Smooth ``max(a, b)``: ``0.5 (a + b + sqrt((a - b)^2 + w^2))``, never below either."""
    return 0.5 * (a + b + smooth_abs(a - b, width))


def smooth_clamp(x: Any, low: Any, high: Any, width: Any) -> Any:
    """Smooth saturation of ``x`` to ``[low, high]``.

    ``0.5 (low + high + sqrt((x - low)^2 + w^2) - sqrt((x - high)^2 + w^2))``: increasing
    in ``x``, strictly inside ``(low, high)``, within ``w / 2`` of the hard clamp and within
    ``w^2 / (4 d)`` of ``x`` at a distance ``d`` from both bounds.
    """
    return 0.5 * (low + high + smooth_abs(x - low, width) - smooth_abs(x - high, width))


def smooth_step(x: Any, width: float) -> Any:
    """Smooth Heaviside step ``0.5 (1 + tanh(x / width))``, from 0 to 1 over about 4 widths."""
    m = backend(x)
    return 0.5 * (1.0 + m.tanh(x / width))
