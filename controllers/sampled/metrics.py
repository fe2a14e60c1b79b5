"""Step-response and tracking metrics of sampled-data runs.

A run is cut into **segments** at the samples where the reference changes: segment ``j``
runs from its step (the first sample with the new reference) to the sample before the next
step, or to the end of the run.  The samples before the first step form the lead-in.

Error integrals use the sample-and-hold rule of a sampled-data loop: sample ``k`` carries
the weight ``t[k+1] - t[k]`` (the last sample of the run none), so

* ``iae`` of a segment is ``sum_k |y_k - r_k| (t[k+1] - t[k])`` over its samples [signal s];
* ``rms`` of a segment is ``sqrt(sum_k e_k^2 w_k / sum_k w_k)`` over the same samples;
* :func:`run_metrics` uses the same weights over the whole run, so its ``iae`` is exactly
  the lead-in's plus the segments' (no sample counted twice or dropped).

``iae`` and ``rms`` cover the whole segment (a controller that moves early pays for it
there); ``overshoot`` and ``settling_time`` leave out the last ``preview`` seconds before the
next step, where a controller with reference preview is already moving toward the next
reference.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from cvt_casadi.results import SimResult


def _weights(t: np.ndarray) -> np.ndarray:
    """Sample-and-hold quadrature weights ``t[k+1] - t[k]`` (0 for the last sample) [s]."""
    return np.append(np.diff(t), 0.0)


def _error_integrals(error: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
    """``(iae, rms)`` of ``error`` with the sample weights (rms 0 for a zero-length span)."""
    total = float(np.sum(weights))
    iae = float(np.sum(np.abs(error) * weights))
    rms = math.sqrt(float(np.sum(error * error * weights)) / total) if total > 0 else 0.0
    return iae, rms


def step_metrics(res: SimResult, signal: str = "ratio", *, band: float = 0.02,
                 preview: float = 0.0) -> list[dict[str, float]]:
    """Overshoot, settling time and error integrals of each reference step in a run.

    Parameters
    ----------
    res : SimResult
        Run with the signals ``"reference"`` and ``signal`` on the time grid ``res.t`` [s].
    signal : str
        Tracked signal (same unit as the reference).
    preview : float
        Preview horizon of the controller [s], ``>= 0`` and shorter than every segment
        followed by a step.  The last ``preview`` seconds before each next step are left out
        of that segment's overshoot and settling (the last segment has no next step and is
        evaluated to the end).
    band : float
        Settling band as a fraction of the step size [-], ``0 < band < 1``.

    Returns
    -------
    list of dict
        One dict per step with ``time`` (of the step) and ``end`` (of the segment) [s],
        ``step`` (new minus old reference), ``overshoot`` (largest excursion beyond the new
        reference **in the direction of the step**, as a fraction of the step, >= 0),
        ``settling_time`` [s] (from the step until the signal stays within ``band`` of the
        step size around the reference for the rest of the evaluated window; the window
        length if it never does), ``settled`` (bool), ``iae`` [signal s] and ``rms``
        [signal] over the whole segment (see the module docstring).

    Raises
    ------
    ValueError
        If ``band`` or ``preview`` is out of range.
    """
    if not 0.0 < band < 1.0:
        raise ValueError(f"band = {band!r} is out of range: must be in (0, 1)")
    if not (math.isfinite(preview) and preview >= 0.0):
        raise ValueError(f"preview = {preview!r} s is out of range: must be finite and >= 0")
    t, ref, y = np.asarray(res.t), np.asarray(res["reference"]), np.asarray(res[signal])
    weights = _weights(t)
    edges = np.flatnonzero(np.abs(np.diff(ref)) > 1e-12) + 1
    bounds = [*edges.tolist(), t.size]
    out = []
    for k0, k1 in itertools.pairwise(bounds):
        size = ref[k0] - ref[k0 - 1]
        followed = k1 < t.size  # a next step ends this segment
        end = t[k1] if followed else t[-1]
        cut = k1
        if followed and preview > 0.0:
            cut = k0 + int(np.searchsorted(t[k0:k1], end - preview, side="left"))
            if cut <= k0:
                raise ValueError(
                    f"preview = {preview!r} s is out of range: must be shorter than the "
                    f"segment from t = {t[k0]:.6g} s to the next step at {end:.6g} s")
        rel = (y[k0:cut] - ref[k0]) / size  # > 0: beyond the new reference
        overshoot = max(0.0, float(np.max(rel)))
        outside = np.flatnonzero(np.abs(rel) > band)
        settled = not outside.size or k0 + outside[-1] + 1 < cut
        if not outside.size:
            settle = 0.0
        elif settled:
            settle = float(t[k0 + outside[-1] + 1] - t[k0])
        else:
            settle = float(t[cut - 1] - t[k0])
        iae, rms = _error_integrals(y[k0:k1] - ref[k0:k1], weights[k0:k1])
        out.append({"time": float(t[k0]), "end": float(end), "step": float(size),
                    "overshoot": overshoot, "settling_time": settle, "settled": bool(settled),
                    "iae": iae, "rms": rms})
    return out


def run_metrics(res: SimResult, signal: str = "ratio") -> dict[str, float]:
    """Tracking error of a whole run: ``iae`` [signal s], ``rms`` [signal], ``max_abs``.

    The same sample-and-hold weights as :func:`step_metrics` over every sample, so ``iae``
    equals the lead-in's IAE plus the sum of the segments' ``iae`` and ``rms**2`` is the
    time-weighted mean of the segments' (and the lead-in's) ``rms**2``.

    Parameters
    ----------
    res : SimResult
        Run with the signals ``"reference"`` and ``signal``.
    signal : str
        Tracked signal.
    """
    t, ref, y = np.asarray(res.t), np.asarray(res["reference"]), np.asarray(res[signal])
    error = y - ref
    iae, rms = _error_integrals(error, _weights(t))
    return {"iae": iae, "rms": rms, "max_abs": float(np.max(np.abs(error)))}
