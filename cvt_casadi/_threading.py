"""One lock for the library's CasADi work.

CasADi expression graphs and Function work memory are not thread-safe, and the library shares
them between calls (a model's Functions, the integrator cache).  Entry points that build or
call them hold this re-entrant lock, so a thread pool gives correct results (one call at a
time); parallel speed-up comes from worker processes (:func:`cvt_casadi.sweep.local_executor`).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

CASADI_LOCK = threading.RLock()


def serialized(func: F) -> F:
    """Decorator: run ``func`` while holding :data:`CASADI_LOCK`."""
    @functools.wraps(func)
    def locked(*args, **kwargs):
        with CASADI_LOCK:
            return func(*args, **kwargs)
    return locked  # type: ignore[return-value]
