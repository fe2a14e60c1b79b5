"""Shared pieces of the benchmark scripts (run as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import os
import platform
import statistics
import time


def environment() -> dict:
    """Versions and machine facts recorded in every benchmark's JSON."""
    import casadi
    import numpy
    import scipy

    return {"python": platform.python_version(), "casadi": casadi.__version__,
            "scipy": scipy.__version__, "numpy": numpy.__version__,
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                        "processor": platform.machine()}}


def parse_run_options(doc: str, argv, *, repeats: int, quick_repeats: int, repeats_help: str,
                      quick_help: str):
    """``--repeats`` and ``--quick`` of a benchmark; returns ``(args, repeats)``.

    ``--repeats`` defaults to ``repeats`` (``quick_repeats`` with ``--quick``) and must be >= 1.
    """
    import argparse

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=None, help=repeats_help)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    args = parser.parse_args(argv)
    count = args.repeats if args.repeats is not None else (quick_repeats if args.quick
                                                            else repeats)
    if count < 1:
        parser.error(f"--repeats = {count} must be >= 1")
    return args, count


def median_time(fn, repeats: int, inner: int = 1) -> float:
    """Median over ``repeats`` of the mean wall time [s] of ``inner`` calls of ``fn()``."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)
