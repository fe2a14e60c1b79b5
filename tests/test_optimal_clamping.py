"""Steady-state minimal-loss clamping (issue 12 item 1): constraints, optimality, maps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.clamping import ClampingSettings
from controllers.clamping_map import ClampingMap, clamping_map
from controllers.optimal_clamping import OptimalClampingSettings, SteadyClamping
from cvt_casadi import presets
from cvt_casadi.components import variator as var
from cvt_casadi.units import RPM

CAR = presets.passenger_car()
LIMIT = 1.0 / 1.1


@pytest.fixture(scope="module")
def problem() -> SteadyClamping:
    return SteadyClamping(CAR)


def _issue_grid():
    """The issue's prototype grid: 20-140 N m x ratio 0.45-2.4 x 2000/3000 rpm (112 points)."""
    t, i, w = np.meshgrid(np.linspace(20, 140, 7), np.linspace(0.45, 2.4, 8),
                          np.array([2000, 3000]) * RPM, indexing="ij")
    return t.ravel(), i.ravel(), w.ravel()


def test_solutions_hold_the_ratio_and_the_margin_at_both_pulleys(problem):
    grid = _issue_grid()
    sol = problem.solve_grid(*grid)
    assert sol.success.all()
    terms = sol.terms
    # steady ratio: the car's shift law (CMM creep law) gives no shift at the forces
    assert np.max(np.abs(terms["shift_rate"])) < 1e-3
    kappa = var.thrust_ratio(grid[1], terms["secondary_torque_ratio"], CAR.variator)
    np.testing.assert_allclose(sol.primary_force, kappa * sol.secondary_force, rtol=2e-4)
    worst = np.maximum(np.abs(terms["primary_torque_ratio"]),
                       np.abs(terms["secondary_torque_ratio"]))
    assert np.all(worst <= LIMIT + 1e-6)
    # at every point a margin or a zero-pressure floor binds: nothing is left to save
    at_margin = worst > LIMIT - 1e-4
    at_floor = (np.minimum(terms["primary_pressure"], terms["secondary_pressure"]) < 1.0)
    assert np.all(at_margin | at_floor)
    assert np.all(terms["primary_pressure"] > -1.0) and np.all(terms["secondary_pressure"] > -1.0)


def test_the_optimum_is_below_the_safety_factor_law_everywhere(problem):
    """The safety-factor forces (S_f 1.3, 4 kN floor, raised to the zero-pressure floor) are a
    feasible point of the same NLP, so the optimum cannot lose more power at any point; the
    issue's prototype figures: 41 % less secondary force (15 % without the floor)."""
    grid = _issue_grid()
    sol = problem.solve_grid(*grid)
    sf = problem.safety_factor_forces(*grid)
    sf_terms = problem.terms_at(sf, *grid)
    sf_loss = sf_terms["pump_power"] + sf_terms["slip_loss"] + sf_terms["torque_loss"]
    assert np.all(sol.loss_power <= sf_loss + 1e-6)
    no_floor = problem.safety_factor_forces(*grid, ClampingSettings(min_force=0.0))
    assert sol.secondary_force.mean() / sf[1].mean() == pytest.approx(0.65, abs=0.03)
    assert sol.secondary_force.mean() / no_floor[1].mean() == pytest.approx(0.845, abs=0.03)
    # less pump power, a little more slip loss, a net saving
    assert sol.terms["pump_power"].mean() < 0.8 * sf_terms["pump_power"].mean()
    assert 0.0 < sol.terms["slip_loss"].mean() - sf_terms["slip_loss"].mean() < 100.0
    assert (sf_loss - sol.loss_power).mean() > 200.0


@settings(max_examples=25, deadline=None)
@given(torque=st.floats(-50.0, 150.0), ratio=st.floats(0.5, 2.3),
       rpm=st.floats(1200.0, 5000.0), scale=st.floats(1.02, 2.0))
def test_more_clamping_than_the_optimum_costs_more(problem, torque, ratio, rpm, scale):
    """Any other steady-ratio point with more secondary force (feasible: the margins only
    grow) loses at least the optimum's power."""
    w = rpm * RPM
    sol = problem.solve(torque, ratio, w, warm=problem.guess(torque, ratio, w).ravel())
    assert sol.success[0]
    f_s = scale * sol.secondary_force[0]
    f_p = sol.primary_force[0] * scale
    for _ in range(8):  # the thrust relation F_p = kappa(i, tau_s) F_s at the new force
        terms = problem.terms_at(np.array([f_p, f_s]), torque, ratio, w)
        f_p = float(var.thrust_ratio(ratio, terms["secondary_torque_ratio"][0],
                                     CAR.variator)) * f_s
    terms = problem.terms_at(np.array([f_p, f_s]), torque, ratio, w)
    assert abs(terms["shift_rate"][0]) < 1e-6
    other = terms["pump_power"] + terms["slip_loss"] + terms["torque_loss"]
    assert other[0] >= sol.loss_power[0] - 1e-6


def test_a_ratio_rate_is_held_by_the_shift_law(problem):
    w = 2500 * RPM
    steady = problem.solve(60.0, 1.2, w)
    down = problem.solve(60.0, 1.2, w, ratio_rate=0.5)
    assert down.success[0] and abs(down.terms["shift_rate"][0] - 0.5) < 1e-3
    # a downshift needs less primary force relative to the secondary than steady ratio
    assert (down.primary_force[0] / down.secondary_force[0]
            < steady.primary_force[0] / steady.secondary_force[0])


def test_the_traction_peak_margin_is_looser_than_the_capacity_margin():
    grid = _issue_grid()
    capacity = SteadyClamping(CAR).solve_grid(*grid)
    peak = SteadyClamping(CAR, settings=OptimalClampingSettings(
        margin_kind="traction_peak")).solve_grid(*grid)
    assert peak.success.all()
    # the traction peak (0.095-0.104) lies above the rated mu (0.09)
    assert np.all(peak.secondary_force <= capacity.secondary_force * (1 + 1e-6))
    assert peak.secondary_force.mean() < 0.97 * capacity.secondary_force.mean()
    lam = peak.terms["secondary_torque_ratio"] * CAR.variator.friction_coefficient
    usage = np.abs(lam) / var.traction_peak(grid[1], CAR.variator)[0]
    assert np.all(usage <= LIMIT + 1e-6)


@pytest.mark.parametrize(("kwargs", "culprit"), [
    ({"torque": 1e4}, "torque = 10000.0 N m is out of range"),
    ({"ratio": 3.0}, "ratio = 3.0 - is out of range"),
    ({"primary_speed": -5.0}, "primary_speed = -5.0 rad/s is out of range"),
    ({"ratio_rate": float("nan")}, "ratio_rate = nan 1/s is out of range"),
])
def test_bad_conditions_are_refused_before_solving(problem, kwargs, culprit):
    condition = {"torque": 50.0, "ratio": 1.0, "primary_speed": 200.0, "ratio_rate": 0.0,
                 **kwargs}
    with pytest.raises(ValueError, match=culprit):
        problem.solve(**condition)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="margin_kind"):
        OptimalClampingSettings(margin_kind="peak")
    with pytest.raises(ValueError, match="margin"):
        OptimalClampingSettings(margin=0.9)
    with pytest.raises(ValueError, match="launch"):
        SteadyClamping(CAR, "cvt")


@pytest.fixture(scope="module")
def small_map() -> ClampingMap:
    return clamping_map(CAR, grid=(np.array([-30.0, 20.0, 80.0, 150.0]),
                                   np.array([0.5, 1.0, 2.0]),
                                   np.array([150.0, 300.0])))


def test_a_map_reads_its_nodes_and_interpolates_between_them(small_map, problem):
    assert small_map.success.all()
    f = small_map.secondary_force
    assert small_map.lookup("secondary_force", 20.0, 1.0, 300.0) == pytest.approx(f[1, 1, 1])
    mid = small_map.lookup("secondary_force", 50.0, 1.0, 300.0)
    assert mid == pytest.approx(0.5 * (f[1, 1, 1] + f[2, 1, 1]), rel=1e-9)
    # nodes agree with single solves
    single = problem.solve(80.0, 2.0, 150.0)
    assert f[2, 2, 0] == pytest.approx(single.secondary_force[0], rel=1e-5)
    # inputs are clipped to the grid: nothing is extrapolated
    assert small_map.lookup("secondary_force", 500.0, 9.0, 1e4) == pytest.approx(f[-1, -1, -1])
    with pytest.raises(ValueError, match="name = 'force'"):
        small_map.lookup("force", 20.0, 1.0, 300.0)


def test_a_map_survives_a_save_and_load(small_map, tmp_path):
    path = tmp_path / "map.npz"
    small_map.save(path)
    again = ClampingMap.load(path)
    np.testing.assert_array_equal(again.secondary_force, small_map.secondary_force)
    assert again.settings == small_map.settings and again.launch == small_map.launch


def test_a_bad_grid_is_refused():
    with pytest.raises(ValueError, match="grid ratio"):
        clamping_map(CAR, grid=(np.array([0.0, 10.0]), np.array([1.0, 1.0]),
                                np.array([100.0, 200.0])))
