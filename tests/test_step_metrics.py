"""Tests of :func:`controllers.sampled.step_metrics` and :func:`run_metrics` on synthetic
signals whose metrics are known analytically (first- and second-order step responses,
superposed so each reference step starts a new response)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.sampled.metrics import run_metrics, step_metrics
from cvt_casadi.results import SimResult

DT = 1e-4
TAU = 0.2  # first-order time constant [s]
BAND = 0.02
SETTLE = TAU * math.log(1.0 / BAND)  # 0.782 s: exp(-t / tau) = band


def _result(t: np.ndarray, ref: np.ndarray, y: np.ndarray) -> SimResult:
    return SimResult(t, {"reference": ref, "ratio": y}, {"reference": "-", "ratio": "-"},
                     {"reference": "input", "ratio": "state"})


def _reference(t: np.ndarray, times: list[float], values: list[float]) -> np.ndarray:
    k = np.searchsorted(np.asarray(times), t + 1e-12, side="right") - 1
    return np.asarray(values)[k]


def _first_order(t, times, values, lead=0.0):
    """Sum of first-order responses to each step, each starting ``lead`` s early."""
    y = np.full_like(t, values[0])
    for ts, before, after in zip(times[1:], values[:-1], values[1:], strict=True):
        s = np.clip(t - (ts - lead), 0.0, None)
        y += (after - before) * (1.0 - np.exp(-s / TAU))
    return y


def _second_order(t, times, values, zeta, omega):
    y = np.full_like(t, values[0])
    wd = omega * math.sqrt(1 - zeta**2)
    for ts, before, after in zip(times[1:], values[:-1], values[1:], strict=True):
        s = np.clip(t - ts, 0.0, None)
        y += (after - before) * (1.0 - np.exp(-zeta * omega * s) * (
            np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * s)))
    return y


TIMES = [0.0, 0.5, 3.0, 5.5]
VALUES = [1.0, 0.7, 1.5, 2.1]  # down, up, up
T = np.arange(0.0, 8.0 + DT / 2, DT)


def test_first_order_settling_iae_and_rms_are_analytic() -> None:
    ref = _reference(T, TIMES, VALUES)
    res = _result(T, ref, _first_order(T, TIMES, VALUES))
    metrics = step_metrics(res, band=BAND)
    assert [m["time"] for m in metrics] == pytest.approx(TIMES[1:], abs=DT)
    q = math.exp(-DT / TAU)
    for m, before, after in zip(metrics, VALUES[:-1], VALUES[1:], strict=True):
        size = after - before
        assert m["step"] == pytest.approx(size, rel=1e-12)
        assert m["overshoot"] == 0.0
        assert m["settled"]
        assert abs(m["settling_time"] - SETTLE) <= DT  # tau ln(1/band), to one sample
        span = m["end"] - m["time"]
        # sample-and-hold sum of |size| q^k dt (geometric series) and the continuous limit
        n = round(span / DT)
        iae_discrete = abs(size) * DT * (1 - q**n) / (1 - q)
        # rel 1e-5: the previous response has not quite ended (exp(-2.5 / 0.2) = 4e-6)
        assert m["iae"] == pytest.approx(iae_discrete, rel=1e-5)
        assert m["iae"] == pytest.approx(abs(size) * TAU * (1 - math.exp(-span / TAU)),
                                         rel=1e-3)
        rms = abs(size) * math.sqrt(TAU / (2 * span) * (1 - math.exp(-2 * span / TAU)))
        assert m["rms"] == pytest.approx(rms, rel=1e-3)


@pytest.mark.parametrize("zeta", [0.2, 0.5])
def test_second_order_overshoot_is_analytic_in_both_directions(zeta: float) -> None:
    omega = 20.0
    ref = _reference(T, TIMES, VALUES)
    res = _result(T, ref, _second_order(T, TIMES, VALUES, zeta, omega))
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    metrics = step_metrics(res, band=BAND)
    assert len(metrics) == 3 and metrics[0]["step"] < 0 < metrics[1]["step"]
    for m in metrics:
        assert m["overshoot"] == pytest.approx(expected, rel=1e-5)
        # settling: the envelope bound exp(-zeta w t) / sqrt(1 - zeta^2) = band is an upper bound
        envelope = math.log(1 / (BAND * math.sqrt(1 - zeta**2))) / (zeta * omega)
        assert 0.5 * envelope < m["settling_time"] <= envelope + DT


def test_preview_move_is_not_overshoot_and_does_not_unsettle() -> None:
    # Same-direction steps 1.0 -> 0.7 -> 0.4 and a reversal 0.4 -> 1.0; the response to each
    # step starts `preview` s before it (a controller that sees the reference coming).
    preview = 0.3
    times, values = [0.0, 0.5, 3.0, 5.5], [1.0, 0.7, 0.4, 1.0]
    ref = _reference(T, times, values)
    res = _result(T, ref, _first_order(T, times, values, lead=preview))
    early = step_metrics(res, band=BAND, preview=preview)
    for m in early:
        assert m["overshoot"] == 0.0
        assert m["settled"]
        # the response began `preview` s early: exp(-(t + preview) / tau) = band
        assert abs(m["settling_time"] - (SETTLE - preview)) <= DT
    # Without the preview argument the early move of the second step counts as overshoot of
    # the first (same direction) and the reversal leaves the second step unsettled.
    naive = step_metrics(res, band=BAND)
    moved = 1.0 - math.exp(-(preview - DT) / TAU)  # fraction moved at the last sample
    # (next step / this step) times the fraction moved; rel 1e-5: tail of the earlier response
    assert naive[0]["overshoot"] == pytest.approx(moved * (0.4 - 0.7) / (0.7 - 1.0), rel=1e-5)
    assert not naive[1]["settled"]
    assert naive[1]["settling_time"] == pytest.approx(5.5 - 3.0 - DT, abs=DT / 2)


def test_run_iae_is_lead_in_plus_segments() -> None:
    times, values = [0.0, 0.5, 3.0, 5.5], [1.0, 0.7, 1.5, 2.1]
    ref = _reference(T, times, values)
    y = _second_order(T, times, values, 0.3, 15.0) + 0.01 * np.sin(7.0 * T)  # lead-in error
    res = _result(T, ref, y)
    metrics, run = step_metrics(res), run_metrics(res)
    k0 = int(np.searchsorted(T, 0.5 - DT / 2))
    lead_in = np.sum(np.abs(y[:k0] - ref[:k0])) * DT
    assert run["iae"] == pytest.approx(lead_in + sum(m["iae"] for m in metrics), rel=1e-12)
    lead_sq = np.sum((y[:k0] - ref[:k0]) ** 2) * DT
    mean_sq = (lead_sq + sum(m["rms"] ** 2 * (m["end"] - m["time"]) for m in metrics)) / T[-1]
    assert run["rms"] == pytest.approx(math.sqrt(mean_sq), rel=1e-9)
    assert run["max_abs"] == pytest.approx(np.max(np.abs(y - ref)), rel=1e-15)


def test_bad_arguments_are_named() -> None:
    ref = _reference(T, TIMES, VALUES)
    res = _result(T, ref, _first_order(T, TIMES, VALUES))
    for preview in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"preview = .* s is out of range"):
            step_metrics(res, preview=preview)
    with pytest.raises(ValueError, match=r"preview = 2.6 s is out of range: must be shorter "
                                         r"than the segment from t = 0.5 s"):
        step_metrics(res, preview=2.6)
    with pytest.raises(ValueError, match=r"band = 1.5 is out of range"):
        step_metrics(res, band=1.5)
