"""Shared pieces of the benchmark scripts (run as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import os
import platform


def environment() -> dict:
    """Versions and machine facts recorded in every benchmark's JSON."""
    import casadi
    import numpy
    import scipy

    return {"python": platform.python_version(), "casadi": casadi.__version__,
            "scipy": scipy.__version__, "numpy": numpy.__version__,
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                        "processor": platform.machine()}}
