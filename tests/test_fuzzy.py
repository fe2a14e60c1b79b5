"""Fuzzy ratio controller (seed 004, Fig. 2b): symmetry, bounds, monotonicity, saturation,
exponential-family slope at the origin, CasADi consistency and settings validation."""

from __future__ import annotations

import math

import casadi as cs
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.fuzzy import (
    TERM_NAMES,
    FuzzyRatioSettings,
    diagonal_rule_table,
    duty_cycle,
    fuzzy_function,
    fuzzy_output,
    memberships,
    plot_memberships,
    plot_output_surface,
    small_signal_gains,
)

DEFAULT = FuzzyRatioSettings()
FIVE = FuzzyRatioSettings(n_terms=5)
BOTH = [DEFAULT, FIVE]
IDS = ["7 terms", "5 terms"]

# inputs up to 20 universe widths out: e in +-4, de/dt in +-20 1/s for the default scales
errors = st.floats(min_value=-4.0, max_value=4.0, allow_nan=False)
rates = st.floats(min_value=-20.0, max_value=20.0, allow_nan=False)


def _grid(s: FuzzyRatioSettings, n: int = 61, span: float = 3.0):
    e = np.linspace(-span, span, n) * s.error_scale
    de = np.linspace(-span, span, n) * s.error_rate_scale
    return np.meshgrid(e, de, indexing="ij")


@pytest.mark.parametrize("s", BOTH, ids=IDS)
def test_origin_is_zero_command_and_hold_duty(s):
    assert abs(fuzzy_output(0.0, 0.0, s)) < 1e-15
    assert abs(duty_cycle(0.0, 0.0, s) - 0.5) < 1e-15


@settings(max_examples=60, deadline=None)
@given(e=errors, de=rates, five=st.booleans())
def test_output_is_odd_and_bounded(e, de, five):
    s = FIVE if five else DEFAULT
    u = fuzzy_output(e, de, s)
    assert math.isfinite(u)
    assert abs(fuzzy_output(-e, -de, s) + u) < 1e-14
    assert abs(u) <= 1.0 + 1e-15
    assert -1e-15 <= duty_cycle(e, de, s) <= 1.0 + 1e-15
    assert duty_cycle(e, de, s) == pytest.approx(0.5 * (1.0 + u), abs=1e-15)


@pytest.mark.parametrize("s", BOTH, ids=IDS)
def test_monotone_non_decreasing_in_both_inputs(s):
    grid_e, grid_de = _grid(s)
    u = fuzzy_output(grid_e, grid_de, s)
    assert np.all(np.diff(u, axis=0) >= -1e-14)
    assert np.all(np.diff(u, axis=1) >= -1e-14)
    # and it really changes: from near -1 to near +1 across the universe
    assert u.min() < -0.99 and u.max() > 0.99


@pytest.mark.parametrize("s", BOTH, ids=IDS)
def test_saturates_to_the_extreme_singletons(s):
    big_e, big_de = 1e3 * s.error_scale, 1e3 * s.error_rate_scale
    assert fuzzy_output(big_e, big_de, s) == pytest.approx(1.0, abs=1e-12)
    assert fuzzy_output(-big_e, -big_de, s) == pytest.approx(-1.0, abs=1e-12)
    # PD table: saturated error against saturated opposite rate is the ZE corner rule
    assert abs(fuzzy_output(big_e, -big_de, s)) < 1e-12
    # saturation is reached smoothly: the output at 2 and at 1000 universe widths agree
    assert fuzzy_output(2 * s.error_scale, 2 * s.error_rate_scale, s) == pytest.approx(
        1.0, abs=1e-6)
    # far out in the error alone: the PB row averaged over the rate terms at de = 0
    mu = memberships(0.0, s)
    row = [s.singletons[r] for r in s.rules[-1]]
    expected = float(np.dot(mu, row) / np.sum(mu))
    assert fuzzy_output(big_e, 0.0, s) == pytest.approx(expected, abs=1e-12)


def test_saturation_follows_custom_singletons():
    s = DEFAULT.replace(output_singletons=(-0.8, -0.5, -0.2, 0.0, 0.2, 0.5, 0.8))
    assert fuzzy_output(1e3, 1e3, s) == pytest.approx(0.8, abs=1e-12)
    grid_e, grid_de = _grid(s, 21)
    assert np.max(np.abs(fuzzy_output(grid_e, grid_de, s))) <= 0.8 + 1e-15


@pytest.mark.parametrize("s", BOTH, ids=IDS)
def test_gaussian_memberships(s):
    n, h = s.n_terms, 2.0 / (s.n_terms - 1)
    for k, c in enumerate(s.centres):
        mu = memberships(c, s)
        assert mu[k] == 1.0  # peak 1 at the own centre
        assert max(mu[:k] + mu[k + 1:]) < 1.0
        # neighbour degree at one spacing: exp(-1 / (2 w^2))
        for j in (k - 1, k + 1):
            if 0 <= j < n:
                assert mu[j] == pytest.approx(math.exp(-0.5 / s.membership_width ** 2),
                                              rel=1e-14)
    x = np.linspace(-1.0, 1.0, 401)
    mu = np.array(memberships(x, s))
    assert np.all(mu > 0.0)
    total = mu.sum(axis=0)
    # not a partition of unity, but close: 1 ... 1.3 over the universe at width 0.5
    assert 1.0 < total.min() and total.max() < 1.3
    # symmetric terms: mu_k(-x) = mu_{n-1-k}(x)
    np.testing.assert_allclose(mu[:, ::-1], mu[::-1, :], rtol=0, atol=1e-15)
    assert s.sigma == pytest.approx(s.membership_width * h)


@settings(max_examples=40, deadline=None)
@given(e=st.floats(-0.6, 0.6), de=st.floats(-3.0, 3.0))
def test_stabilised_inference_equals_the_textbook_formula(e, de):
    """Sum over rules of the product t-norm times the singleton, over the sum of weights."""
    s = DEFAULT
    mu_e = memberships(e / s.error_scale, s)
    mu_d = memberships(de / s.error_rate_scale, s)
    num = den = 0.0
    for i in range(s.n_terms):
        for j in range(s.n_terms):
            w = mu_e[i] * mu_d[j]
            num += w * s.singletons[s.rules[i][j]]
            den += w
    assert fuzzy_output(e, de, s) == pytest.approx(num / den, abs=1e-13)


@pytest.mark.parametrize(("s", "rel"), [(DEFAULT, 1e-5), (FIVE, 2e-3)], ids=IDS)
def test_slope_at_origin_is_the_exponential_family_variance(s, rel):
    """Near (0, 0) the table is unclipped, ``s[R_ij] = c_i + c_j``, so in normalised inputs
    ``du/dx = Var(c) / sigma^2`` with the normalised memberships at 0 as the distribution.
    The clipped corner rules carry relative weight exp(-16) with 7 terms but exp(-10) with 5,
    hence the looser tolerance there."""
    mu = np.array(memberships(0.0, s))
    c = np.array(s.centres)
    variance = np.dot(mu, c ** 2) / mu.sum()
    slope = variance / s.sigma ** 2
    kp, kd = small_signal_gains(s)
    assert kp * s.error_scale == pytest.approx(slope, rel=rel)
    assert kd * s.error_rate_scale == pytest.approx(slope, rel=rel)
    assert kp * s.error_scale == pytest.approx(kd * s.error_rate_scale, rel=1e-12)


def test_casadi_function_matches_numpy_and_finite_differences():
    s = DEFAULT
    f = fuzzy_function(s)
    assert f.name_in() == ["error", "error_rate"] and f.name_out() == ["u"]
    grid_e, grid_de = _grid(s, 15, 2.0)
    u_np = fuzzy_output(grid_e, grid_de, s)
    u_cs = f.map(grid_e.size)(grid_e.ravel(), grid_de.ravel()).full().reshape(grid_e.shape)
    np.testing.assert_allclose(u_cs, u_np, rtol=0, atol=1e-12)
    # MX evaluates the same formula
    e_mx, de_mx = cs.MX.sym("e"), cs.MX.sym("de")
    f_mx = cs.Function("f_mx", [e_mx, de_mx], [fuzzy_output(e_mx, de_mx, s)])
    assert float(f_mx(0.07, -0.4)) == pytest.approx(float(f(0.07, -0.4)), abs=1e-15)
    # gradient against central differences
    e, de = cs.SX.sym("e"), cs.SX.sym("de")
    grad = cs.Function("grad", [e, de], [cs.gradient(f(e, de), cs.vertcat(e, de))])
    for point in [(0.0, 0.0), (0.05, 0.3), (-0.17, 0.9), (0.3, -1.4), (1.0, 5.0)]:
        g = grad(*point).full().ravel()
        he, hd = 1e-6 * s.error_scale, 1e-6 * s.error_rate_scale
        fd_e = (fuzzy_output(point[0] + he, point[1], s)
                - fuzzy_output(point[0] - he, point[1], s)) / (2 * he)
        fd_d = (fuzzy_output(point[0], point[1] + hd, s)
                - fuzzy_output(point[0], point[1] - hd, s)) / (2 * hd)
        assert g[0] == pytest.approx(fd_e, rel=1e-6, abs=1e-8)
        assert g[1] == pytest.approx(fd_d, rel=1e-6, abs=1e-8)
        assert np.all(g >= -1e-14)  # monotone


def test_default_rule_table():
    table = diagonal_rule_table(7)
    names = TERM_NAMES[7]
    assert [names[r] for r in table[0]] == ["NB", "NB", "NB", "NB", "NM", "NS", "ZE"]
    assert [names[r] for r in table[3]] == list(names)
    assert [names[r] for r in table[6]] == ["ZE", "PS", "PM", "PB", "PB", "PB", "PB"]
    for n in (5, 7):
        t = np.array(diagonal_rule_table(n))
        assert t.shape == (n, n)
        np.testing.assert_array_equal(t, t.T)  # symmetric: e and de act alike
        np.testing.assert_array_equal(t[::-1, ::-1], n - 1 - t)  # antisymmetric (oddness)
        assert np.all(np.diff(t, axis=0) >= 0) and np.all(np.diff(t, axis=1) >= 0)
    assert DEFAULT.rules == table and FIVE.rules == diagonal_rule_table(5)


@pytest.mark.parametrize(("changes", "match"), [
    ({"rule_table": diagonal_rule_table(5)}, r"rule_table = .* wrong shape"),
    ({"rule_table": diagonal_rule_table(7)[:6]}, r"rule_table = .* wrong shape"),
    ({"rule_table": tuple(r[:6] for r in diagonal_rule_table(7))}, r"rule_table\[0\] = "),
    ({"rule_table": ((7,) * 7,) * 7}, r"rule_table\[0\]\[0\] = 7 is out of range"),
    ({"rule_table": ((0,) * 7,) * 6 + ((0,) * 6 + (-1,),)},
     r"rule_table\[6\]\[6\] = -1 is out of range"),
    ({"rule_table": ((1.5,) * 7,) * 7}, r"rule_table\[0\]\[0\] = 1.5 .* integer"),
    ({"rule_table": "NB"}, r"rule_table = 'NB' has the wrong shape"),
    ({"output_singletons": (0.0,) * 5}, r"output_singletons = .* wrong length"),
    ({"output_singletons": (-1.2, -1, -0.5, 0, 0.5, 1, 1.2)},
     r"output_singletons\[0\] = -1.2 is out of range"),
    ({"output_singletons": (math.nan,) * 7}, r"output_singletons\[0\] = nan"),
    ({"n_terms": 6}, r"FuzzyRatioSettings.n_terms = 6 is not allowed: must be 5 or 7"),
    ({"n_terms": 9}, r"FuzzyRatioSettings.n_terms = 9.0 is out of range"),
    ({"membership_width": 0.1}, r"FuzzyRatioSettings.membership_width = 0.1 is out of range"),
    ({"error_scale": 0.0}, r"FuzzyRatioSettings.error_scale = 0.0 is out of range"),
    ({"error_rate_scale": -1.0}, r"FuzzyRatioSettings.error_rate_scale = -1.0 1/s"),
])
def test_invalid_settings_raise_naming_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        DEFAULT.replace(**changes)


def test_custom_tables_are_stored_as_tuples():
    s = DEFAULT.replace(rule_table=[list(r) for r in diagonal_rule_table(7)],
                        output_singletons=np.linspace(-1, 1, 7))
    assert s.rules == diagonal_rule_table(7)
    assert isinstance(s.singletons, tuple) and hash(s) == hash(s)


def test_plots_return_figures():
    import matplotlib.pyplot as plt

    fig = plot_output_surface(DEFAULT, n=9)
    assert fig.axes[0].name == "3d"
    assert fig.axes[0].get_zlim() == (-1.0, 1.0)
    with pytest.raises(ValueError, match="3-D axes"):
        plot_output_surface(DEFAULT, ax=plt.figure().add_subplot())
    fig2 = plot_memberships(FIVE)
    lines = fig2.axes[0].get_lines()
    assert [ln.get_label() for ln in lines] == list(TERM_NAMES[5])
    assert max(np.max(ln.get_ydata()) for ln in lines) == pytest.approx(1.0, abs=1e-3)
    plt.close("all")
