"""Tests of :mod:`cvt_casadi.geometry` (pulley/belt geometry, seed 000 and seed 001)."""

from __future__ import annotations

import math
import re

import casadi as cs
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cvt_casadi import geometry as g

# Passenger-car preset (seed 004, Appendix A): belt length = mean of the lengths implied by
# the two ends of the stated ratio range 0.442 .. 2.45.
CAR_A = 0.15
CAR_RP_MIN = 0.03057
CAR_RS_MIN = 0.03231
CAR_L = 0.5 * (g.belt_length(CAR_RP_MIN, 2.45 * CAR_RP_MIN, CAR_A)
               + g.belt_length(CAR_RS_MIN / 0.442, CAR_RS_MIN, CAR_A))

# Bhate 2009 geometry (seed 000).
BHATE_A = 0.5
BHATE_R1, BHATE_R2 = 0.0508, 0.0889
BHATE_R_MIN, BHATE_R_MAX = 0.0127, 0.1651
BHATE_L = g.belt_length(BHATE_R1, BHATE_R2, BHATE_A)

CAR_RANGE = g.ratio_range(CAR_L, CAR_A, CAR_RP_MIN, CAR_RS_MIN)
BHATE_RANGE = g.ratio_range(BHATE_L, BHATE_A, BHATE_R_MIN, BHATE_R_MIN,
                            BHATE_R_MAX, BHATE_R_MAX)
GEOMETRIES = {"car": (CAR_L, CAR_A, CAR_RANGE), "bhate": (BHATE_L, BHATE_A, BHATE_RANGE)}

# Symbolic solvers, built once (keeps the hypothesis tests fast).
_I, _LEN = cs.SX.sym("i"), cs.SX.sym("L")
_SYMBOLIC = {}
for _name, (_length, _a, _) in GEOMETRIES.items():
    _rp, _rs = g.radii_from_ratio(_I, _LEN, _a)
    _SYMBOLIC[_name] = cs.Function(
        f"radii_{_name}", [_I, _LEN],
        [_rp, _rs, cs.jacobian(_rp, _I), cs.jacobian(_rp, _LEN)])


def ratio_in(name: str) -> st.SearchStrategy[float]:
    i_min, i_max = GEOMETRIES[name][2]
    return st.floats(min_value=i_min, max_value=i_max)


def wrap_numeric(r_p: float, r_s: float, a: float) -> tuple[float, float]:
    phi = math.asin((r_s - r_p) / a)
    return math.pi - 2 * phi, math.pi + 2 * phi


# --------------------------------------------------------------------------- presets
def test_car_ratio_range_matches_seed_004() -> None:
    assert CAR_L == pytest.approx(0.64342, abs=5e-5)
    i_min, i_max = CAR_RANGE
    assert i_min == pytest.approx(0.442, rel=0.01)
    assert i_max == pytest.approx(2.45, rel=0.01)


def test_bhate_ratio_range_is_finite_and_spans_one() -> None:
    i_min, i_max = BHATE_RANGE
    assert math.isfinite(i_min) and math.isfinite(i_max)
    assert 0 < i_min < 1 < i_max
    # Neither maximum radius binds: the ends are at the minimum radii.
    assert g.primary_radius(BHATE_R_MIN, BHATE_L, BHATE_A) == pytest.approx(
        BHATE_R_MIN / i_min, rel=1e-12)
    assert g.secondary_radius(BHATE_R_MIN, BHATE_L, BHATE_A) == pytest.approx(
        BHATE_R_MIN * i_max, rel=1e-12)


def test_ratio_range_with_binding_maximum_radii() -> None:
    r_max = 0.1  # below the radius reached at the other pulley's minimum (about 0.12 m)
    i_min, i_max = g.ratio_range(BHATE_L, BHATE_A, BHATE_R_MIN, BHATE_R_MIN, r_max, r_max)
    r_p_low = g.primary_radius(r_max, BHATE_L, BHATE_A)
    r_s_over = g.secondary_radius(r_max, BHATE_L, BHATE_A)
    assert r_p_low > BHATE_R_MIN and r_s_over > BHATE_R_MIN
    assert i_max == pytest.approx(r_max / r_p_low, rel=1e-14)
    assert i_min == pytest.approx(r_s_over / r_max, rel=1e-14)
    assert BHATE_RANGE[0] < i_min < i_max < BHATE_RANGE[1]


def test_ratio_range_symbolic_and_vectorised_agree_with_scalar() -> None:
    length = cs.SX.sym("L")
    i_min, i_max = g.ratio_range(length, BHATE_A, BHATE_R_MIN, BHATE_R_MIN, 0.1, 0.1)
    f = cs.Function("range", [length], [i_min, i_max])
    expected = g.ratio_range(BHATE_L, BHATE_A, BHATE_R_MIN, BHATE_R_MIN, 0.1, 0.1)
    np.testing.assert_allclose([float(v) for v in f(BHATE_L)], expected, rtol=1e-13)
    lengths = np.array([CAR_L, CAR_L + 0.01])
    i_mins, i_maxs = g.ratio_range(lengths, CAR_A, CAR_RP_MIN, CAR_RS_MIN)
    for k, length_k in enumerate(lengths):
        assert (i_mins[k], i_maxs[k]) == g.ratio_range(length_k, CAR_A, CAR_RP_MIN, CAR_RS_MIN)


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", ["car", "bhate"])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_ratio_round_trip_and_length_conserved(name: str, data: st.DataObject) -> None:
    length, a, _ = GEOMETRIES[name]
    ratio = data.draw(ratio_in(name))
    r_p, r_s = g.radii_from_ratio(ratio, length, a)
    assert g.ratio_from_radii(r_p, r_s) == pytest.approx(ratio, rel=1e-12)
    assert g.belt_length(r_p, r_s, a) == pytest.approx(length, rel=1e-12)
    # One radius from the other inverts the same relation.
    assert g.secondary_radius(r_p, length, a) == pytest.approx(r_s, rel=1e-12)
    assert g.primary_radius(r_s, length, a) == pytest.approx(r_p, rel=1e-12)


def test_radii_from_ratio_vectorised_matches_scalar() -> None:
    ratios = np.linspace(*CAR_RANGE, 7)
    r_p, r_s = g.radii_from_ratio(ratios, CAR_L, CAR_A)
    assert r_p.shape == ratios.shape
    for k, ratio in enumerate(ratios):
        scalar = g.radii_from_ratio(float(ratio), CAR_L, CAR_A)
        assert (r_p[k], r_s[k]) == pytest.approx(scalar, rel=1e-15)
    np.testing.assert_allclose(g.belt_length(r_p, r_s, CAR_A), CAR_L, rtol=1e-12)


def test_radii_at_unit_ratio_are_closed_form() -> None:
    # i = 1: L = 2 pi R + 2 a exactly.
    r_p, r_s = g.radii_from_ratio(1.0, CAR_L, CAR_A)
    assert r_p == r_s
    assert r_p == pytest.approx((CAR_L - 2 * CAR_A) / (2 * math.pi), rel=1e-14)


def test_fixed_newton_steps_converge_at_extremes() -> None:
    # The whole mathematical domain needs one step more than the default (see
    # g.RATIO_NEWTON_STEPS); tests/test_geometry_newton.py checks the default's domain.
    a = 1.0
    for ratio in (0.05, 1.0, 20.0):
        r_touch = a / (1 + ratio)
        length_touch = g.belt_length(r_touch * (1 - 1e-9), ratio * r_touch * (1 - 1e-9), a)
        for length in (2 * a + 1e-6, 0.5 * (2 * a + length_touch), length_touch):
            r_p, r_s = g.radii_from_ratio(ratio, length, a,
                                          newton_steps=g.RATIO_NEWTON_STEPS + 1)
            assert g.belt_length(r_p, r_s, a) == pytest.approx(length, rel=1e-14)


# --------------------------------------------------------------------------- derivatives
@settings(max_examples=60, deadline=None)
@given(r_p=st.floats(0.01, 0.07), r_s=st.floats(0.01, 0.07))
def test_belt_length_gradient_is_wrap_angles(r_p: float, r_s: float) -> None:
    a = CAR_A
    h = 1e-6
    dl_dp = (g.belt_length(r_p + h, r_s, a) - g.belt_length(r_p - h, r_s, a)) / (2 * h)
    dl_ds = (g.belt_length(r_p, r_s + h, a) - g.belt_length(r_p, r_s - h, a)) / (2 * h)
    grad = g.belt_length_gradient(r_p, r_s, a)
    alpha = g.wrap_angles(r_p, r_s, a)
    assert grad == alpha
    assert alpha == pytest.approx(wrap_numeric(r_p, r_s, a), rel=1e-14)
    assert alpha[0] + alpha[1] == pytest.approx(2 * math.pi, rel=1e-15)
    assert dl_dp == pytest.approx(alpha[0], abs=1e-8)
    assert dl_ds == pytest.approx(alpha[1], abs=1e-8)


def test_belt_length_gradient_matches_casadi_jacobian() -> None:
    r = cs.SX.sym("r", 2)
    a = cs.SX.sym("a")
    length = g.belt_length(r[0], r[1], a)
    grad = cs.vertcat(*g.belt_length_gradient(r[0], r[1], a))
    f = cs.Function("f", [r, a], [cs.jacobian(length, r).T, grad])
    for point, a_val in (([0.03, 0.07], 0.15), ([0.07, 0.03], 0.15), ([0.0508, 0.0889], 0.5)):
        jac, expected = f(point, a_val)
        np.testing.assert_allclose(np.array(jac).ravel(), np.array(expected).ravel(),
                                   rtol=1e-14)


@pytest.mark.parametrize("name", ["car", "bhate"])
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_symbolic_radii_match_numeric_and_derivatives(name: str,
                                                      data: st.DataObject) -> None:
    length, a, _ = GEOMETRIES[name]
    ratio = data.draw(ratio_in(name))
    r_p_sym, r_s_sym, drp_di, drp_dl = (float(v) for v in _SYMBOLIC[name](ratio, length))
    r_p, r_s = g.radii_from_ratio(ratio, length, a)
    assert r_p_sym == pytest.approx(r_p, rel=1e-12)
    assert r_s_sym == pytest.approx(r_s, rel=1e-12)
    alpha_p, alpha_s = wrap_numeric(r_p, r_s, a)
    # Implicit function theorem on L(R_p, i R_p) = L.
    assert drp_di == pytest.approx(-alpha_s * r_p / (alpha_p + ratio * alpha_s), rel=1e-10)
    assert drp_dl == pytest.approx(1 / (alpha_p + ratio * alpha_s), rel=1e-10)
    h = 1e-6 * ratio
    fd = (g.radii_from_ratio(ratio + h, length, a)[0]
          - g.radii_from_ratio(ratio - h, length, a)[0]) / (2 * h)
    assert drp_di == pytest.approx(fd, rel=1e-6)


def test_symbolic_inverse_radius_matches_numeric_and_is_differentiable() -> None:
    r = cs.MX.sym("r")
    r_s = g.secondary_radius(r, BHATE_L, BHATE_A)
    r_p = g.primary_radius(r, BHATE_L, BHATE_A)
    f = cs.Function("f", [r], [r_s, r_p, cs.jacobian(r_s, r)])
    for r_val in (0.02, BHATE_R1, 0.1):
        rs_sym, rp_sym, drs = (float(v) for v in f(r_val))
        assert rs_sym == pytest.approx(g.secondary_radius(r_val, BHATE_L, BHATE_A), rel=1e-13)
        assert rp_sym == pytest.approx(g.primary_radius(r_val, BHATE_L, BHATE_A), rel=1e-13)
        alpha_p, alpha_s = wrap_numeric(r_val, rs_sym, BHATE_A)
        assert drs == pytest.approx(-alpha_p / alpha_s, rel=1e-10)


@settings(max_examples=50, deadline=None)
@given(r_p=st.floats(1.5 * BHATE_R_MIN, 0.11), speed=st.floats(-0.05, 0.05))
def test_secondary_radius_rate_matches_constant_length_path(r_p: float, speed: float) -> None:
    a, length = BHATE_A, BHATE_L
    r_s = g.secondary_radius(r_p, length, a)
    h = 1e-6  # finite-difference step of R_p along the constant-length path
    slope_fd = (g.secondary_radius(r_p + h, length, a)
                - g.secondary_radius(r_p - h, length, a)) / (2 * h)
    rate = g.secondary_radius_rate(speed, r_p, r_s, a)
    assert rate == pytest.approx(slope_fd * speed, rel=1e-7, abs=1e-15)
    assert rate * speed <= 0  # radii move in opposite directions
    assert g.secondary_radius_rate(1.0, r_p, r_s, a) < -0.5  # non-trivial coupling


# --------------------------------------------------------------------------- sheave stroke
def test_sheave_stroke_zero_at_r_min_and_linear() -> None:
    beta = math.radians(11)
    r_min = 0.03
    assert g.sheave_stroke(r_min, r_min, beta) == 0.0
    radii = np.array([0.03, 0.04, 0.05, 0.07])
    stroke = g.sheave_stroke(radii, r_min, beta)
    np.testing.assert_allclose(np.diff(stroke) / np.diff(radii), 2 * math.tan(beta),
                               rtol=1e-12)
    r = cs.SX.sym("r")
    slope = cs.Function("s", [r], [cs.jacobian(g.sheave_stroke(r, r_min, beta), r)])
    assert float(slope(0.05)) == pytest.approx(2 * math.tan(beta), rel=1e-15)
    with pytest.raises(ValueError, match=r"^r = 0.02 m .* >= r_min = 0.03 m"):
        g.sheave_stroke(0.02, r_min, beta)


# --------------------------------------------------------------------------- bad input
INVALID_POSITIVE = st.one_of(st.floats(max_value=0.0, allow_nan=False),
                             st.sampled_from([math.nan, math.inf, -math.inf]))
INVALID_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
INVALID_MAX = st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(math.nan))

_RADII = {"r_p": 0.04, "r_s": 0.06, "center_distance": CAR_A}
_SOLVE = {"belt_length": CAR_L, "center_distance": CAR_A}
_RANGE = {"belt_length": CAR_L, "center_distance": CAR_A, "r_p_min": CAR_RP_MIN,
          "r_s_min": CAR_RS_MIN, "r_p_max": 0.08, "r_s_max": 0.08}
CASES = [
    (g.wrap_angles, _RADII, name, INVALID_POSITIVE) for name in _RADII
] + [
    (g.belt_length, _RADII, name, INVALID_POSITIVE) for name in _RADII
] + [
    (g.belt_length_gradient, _RADII, name, INVALID_POSITIVE) for name in _RADII
] + [
    (g.secondary_radius_rate, {"r_p_dot": 0.01, **_RADII}, "r_p_dot", INVALID_FINITE),
    (g.secondary_radius_rate, {"r_p_dot": 0.01, **_RADII}, "r_s", INVALID_POSITIVE),
    (g.ratio_from_radii, {"r_p": 0.04, "r_s": 0.06}, "r_p", INVALID_POSITIVE),
    (g.ratio_from_radii, {"r_p": 0.04, "r_s": 0.06}, "r_s", INVALID_POSITIVE),
    (g.sheave_stroke, {"r": 0.05, "r_min": 0.03, "sheave_half_angle": 0.2}, "r",
     INVALID_POSITIVE),
    (g.sheave_stroke, {"r": 0.05, "r_min": 0.03, "sheave_half_angle": 0.2}, "r_min",
     INVALID_POSITIVE),
    (g.sheave_stroke, {"r": 0.05, "r_min": 0.03, "sheave_half_angle": 0.2},
     "sheave_half_angle", st.one_of(INVALID_POSITIVE, st.floats(min_value=math.pi / 2))),
] + [
    (g.radii_from_ratio, {"ratio": 1.0, **_SOLVE}, name, INVALID_POSITIVE)
    for name in ("ratio", *_SOLVE)
] + [
    (g.secondary_radius, {"r_p": 0.04, **_SOLVE}, name, INVALID_POSITIVE)
    for name in ("r_p", *_SOLVE)
] + [
    (g.primary_radius, {"r_s": 0.04, **_SOLVE}, name, INVALID_POSITIVE)
    for name in ("r_s", *_SOLVE)
] + [
    (g.ratio_range, _RANGE, name, INVALID_POSITIVE)
    for name in ("belt_length", "center_distance", "r_p_min", "r_s_min")
] + [
    (g.ratio_range, _RANGE, name, INVALID_MAX) for name in ("r_p_max", "r_s_max")
]


@pytest.mark.parametrize(("func", "valid", "name", "invalid"), CASES,
                         ids=[f"{c[0].__name__}-{c[2]}" for c in CASES])
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_invalid_values_raise_naming_the_quantity(func, valid, name, invalid,
                                                  data: st.DataObject) -> None:
    func(**valid)  # the reference point itself is valid
    value = data.draw(invalid)
    with pytest.raises(ValueError, match=rf"^{re.escape(name)} = .* out of range: must"):
        func(**{**valid, name: value})


@pytest.mark.parametrize(("r_p", "r_s"), [(0.08, 0.07), (0.01, 0.14), (0.14, 0.01),
                                          (0.075, 0.075), (0.01, 0.2)])
def test_overlapping_pitch_circles_rejected(r_p: float, r_s: float) -> None:
    with pytest.raises(ValueError, match=r"r_p \+ r_s = .* center_distance = 0.15 m"):
        g.belt_length(r_p, r_s, CAR_A)
    with pytest.raises(ValueError, match="overlap"):
        g.wrap_angles(np.array([0.03, r_p]), np.array([0.03, r_s]), CAR_A)


@settings(max_examples=30, deadline=None)
@given(ratio=st.floats(0.1, 10), excess=st.floats(1e-9, 0.5))
def test_belt_length_out_of_range_for_ratio(ratio: float, excess: float) -> None:
    a = CAR_A
    with pytest.raises(ValueError, match=r"belt_length .* too short"):
        g.radii_from_ratio(ratio, 2 * a * (1 - excess), a)
    r_touch = a / (1 + ratio)
    too_long = g.belt_length(r_touch * (1 - 1e-12), ratio * r_touch * (1 - 1e-12), a)
    with pytest.raises(ValueError, match=r"belt_length .* too long"):
        g.radii_from_ratio(ratio, too_long * (1 + excess), a)


def test_belt_length_out_of_range_for_given_radius() -> None:
    length_min = g.belt_length(0.04, 1e-12, CAR_A)
    with pytest.raises(ValueError, match=r"belt_length .* too short"):
        g.secondary_radius(0.04, length_min * 0.999, CAR_A)
    with pytest.raises(ValueError, match=r"belt_length .* too long"):
        g.primary_radius(0.04, 2 * math.pi * CAR_A * 0.999, CAR_A)
    with pytest.raises(ValueError, match=r"r_p = 0.2 m .* < center_distance"):
        g.secondary_radius(0.2, CAR_L, CAR_A)
    with pytest.raises(ValueError, match=r"belt_length .* 2 pi a"):
        g.secondary_radius(0.04, 7 * CAR_A, CAR_A)


def test_ratio_range_rejects_inconsistent_limits() -> None:
    with pytest.raises(ValueError, match=r"r_p_max = 0.03 m .* > r_p_min = 0.03057 m"):
        g.ratio_range(CAR_L, CAR_A, CAR_RP_MIN, CAR_RS_MIN, r_p_max=0.03)
    # Huge minimum radii: at r_p_min the secondary is already below r_s_min.
    with pytest.raises(ValueError, match=r"ratio range .* is empty"):
        g.ratio_range(CAR_L, CAR_A, 0.055, 0.055)
    # Maximum radii so small that the belt cannot be tensioned within them.
    with pytest.raises(ValueError, match=r"ratio range .* is empty"):
        g.ratio_range(CAR_L, CAR_A, 0.01, 0.01, 0.04, 0.04)


def test_newton_steps_validated_and_cap_raises(monkeypatch: pytest.MonkeyPatch) -> None:
    for steps in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="newton_steps"):
            g.radii_from_ratio(1.5, CAR_L, CAR_A, newton_steps=steps)
    monkeypatch.setattr(g, "_MAX_NUMERIC_ITERATIONS", 1)
    with pytest.raises(RuntimeError, match="did not converge"):
        g.radii_from_ratio(2.0, CAR_L, CAR_A)


def test_symbolic_arguments_are_not_validated() -> None:
    x = cs.SX.sym("x")
    # A symbolic argument does not trigger cross checks, numeric ones are still checked.
    assert isinstance(g.belt_length(x, 0.2, CAR_A), cs.SX)
    with pytest.raises(ValueError, match="center_distance = -1 m"):
        g.belt_length(x, 0.03, -1.0)
    # CasADi DM counts as symbolic (fixed Newton steps) and gives the numeric answer.
    r_p, r_s = g.radii_from_ratio(cs.DM(2.0), CAR_L, CAR_A)
    assert isinstance(r_p, cs.DM)
    assert float(r_s) == pytest.approx(g.radii_from_ratio(2.0, CAR_L, CAR_A)[1], rel=1e-14)
