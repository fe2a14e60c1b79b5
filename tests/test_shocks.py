"""Torque shocks on the closed loop (controllers.shocks): each shock is a shock, the safety
factor holds the belt where it should, the measured excesses, the metrics and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import shocks
from controllers.driver import feedforward_force
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.presets import passenger_car
from cvt_casadi.results import SimResult

LAUNCHES = ("torque_converter", "dry_clutch")
_RUNS: dict[tuple[str, str, str], SimResult] = {}


@pytest.fixture(scope="module")
def car():
    return passenger_car()


def run(car, launch: str, shock: str, strategy: str = "safety_factor") -> SimResult:
    """A shock run, computed once per module (the runs are shared by the tests)."""
    key = (launch, shock, strategy)
    if key not in _RUNS:
        _RUNS[key] = shocks.run_shock(shock, Powertrain(car, launch),
                                      shocks.strategy_settings(strategy))
    return _RUNS[key]


def _before(res: SimResult, name: str) -> float:
    """Value of ``name`` just before the shock (steady operating state)."""
    return float(res.at(name, res.meta["shock_start"] - 0.01))


# -- each shock is a shock -------------------------------------------------------------------
@pytest.mark.parametrize("launch", LAUNCHES)
def test_tip_in_steps_the_demand_and_the_belt_torque(car, launch):
    res = run(car, launch, "tip_in")
    t_on, size = res.meta["shock_start"], res.meta["size"]
    a_ref = res["reference_acceleration"]
    assert np.all(a_ref[res.t < t_on - 1e-9] == 0.0)
    assert np.all(a_ref[res.t >= t_on] == size)
    # the driver's force demand steps by the feedforward (m + m_eq) a at the shock
    jump = res.at("force_demand", t_on + 0.004) - _before(res, "force_demand")
    expected = float(feedforward_force(0.0, size, car) - feedforward_force(0.0, 0.0, car))
    assert jump == pytest.approx(expected, rel=0.05)
    # the belt torque rises with it (after the downshift the strategy makes for the new
    # power demand): at least 1.8 times its cruise value
    late = res.t > t_on + 1.0
    assert np.max(res["primary_torque"][late]) > 1.8 * _before(res, "primary_torque")


@pytest.mark.parametrize("launch", LAUNCHES)
def test_kick_down_downshifts_fast_and_reverses_the_belt_torque(car, launch):
    res = run(car, launch, "kick_down")
    t_on = res.meta["shock_start"]
    late = res.t > t_on + 0.5
    # full load: the engine torque within 5 % of its full-load curve half a second on
    from cvt_casadi.components import engine

    full = engine.full_load_torque(res["engine_speed"][late], car.engine)
    assert np.max(res["engine_torque"][late] / full) > 0.95
    # a fast downshift: the ratio rises by more than 0.4 within 1 s
    assert res.at("ratio", t_on + 1.0) - _before(res, "ratio") > 0.4
    # the upstream inertia torque of the downshift exceeds the engine torque: the belt
    # torque reverses (the wheels speed the engine up)
    shift = (res.t > t_on) & (res.t < t_on + 0.5)
    assert np.min(res["primary_torque"][shift]) < -0.5 * _before(res, "primary_torque")


@pytest.mark.parametrize("launch", LAUNCHES)
def test_road_bump_unloads_the_axle_and_the_regrip_loads_the_belt(car, launch):
    res = run(car, launch, "road_bump")
    t_on, t_off, size = res.meta["shock_start"], res.meta["shock_end"], res.meta["size"]
    static = _before(res, "normal_load")
    hop = (res.t > t_on + 1e-9) & (res.t < t_off - 1e-9)
    assert np.allclose(res["normal_load"][hop], size * static, rtol=1e-9)
    assert np.allclose(res["normal_load"][res.t > t_off + 1e-9], static, rtol=1e-9)
    # the unloaded wheel spins up: tyre slip speed at least 3x its steady value
    assert np.max(res["slip_speed"][hop]) > 3 * _before(res, "slip_speed")
    # the re-grip: the secondary torque ratio at least 50 % above its steady value
    tau0 = _before(res, "secondary_torque_ratio")
    assert np.max(res["secondary_torque_ratio"][res.t > t_on]) > 1.5 * tau0


@pytest.mark.parametrize("launch", LAUNCHES)
def test_low_mu_patch_spins_the_wheel_up(car, launch):
    res = run(car, launch, "low_mu_patch")
    t_on, t_off = res.meta["shock_start"], res.meta["shock_end"]
    mu = res["tyre.peak_friction_coefficient"]
    on = (res.t > t_on + 1e-9) & (res.t < t_off - 1e-9)
    assert np.all(mu[on] == res.meta["size"]) and np.all(mu[res.t > t_off + 1e-9] == 1.0)
    # the tyre force (mu N = 0.92 kN plus carcass damping) falls below the road load of the
    # climb: the wheel spins up and the car slows down
    assert np.mean(res["tractive_force"][on]) < np.mean(res["road_load"][on])
    assert res.at("slip_speed", t_off - 0.01) > 1.0  # m/s
    # and the car loses speed on the 6 % grade (about 0.05 m/s over the patch)
    assert res.at("vehicle_speed", t_off) < _before(res, "vehicle_speed") - 0.03
    # the re-grip: the tyre force jumps to several times the climbing force within 20 ms
    regrip = (res.t > t_off) & (res.t < t_off + 0.02)
    assert np.max(res["tractive_force"][regrip]) > 3 * _before(res, "tractive_force")


# -- the safety factor against the shocks --------------------------------------------------
@pytest.mark.parametrize("launch", LAUNCHES)
@pytest.mark.parametrize("shock", ["tip_in", "road_bump"])
def test_safety_factor_holds_the_belt(car, launch, shock):
    """S_f = 1.3 with its 4 kN floor: never above capacity, never beyond the traction peak
    under the tip-in (1 m/s^2) and the bump (10 % load for 40 ms); measured worst |tau| 0.90
    (the secondary at the bump's re-grip, converter)."""
    m = shocks.shock_metrics(run(car, launch, shock))
    assert m["time_above_capacity_s"] == 0.0
    assert m["macro_slip_time_s"] == 0.0
    assert max(m["max_primary_torque_ratio"], m["max_secondary_torque_ratio"]) < 0.95


@pytest.mark.parametrize("launch, tau_p, above_ms",
                         [("torque_converter", 1.277, 142), ("dry_clutch", 1.167, 16)])
def test_kick_down_breaks_the_safety_factor_at_the_primary(car, launch, tau_p, above_ms):
    """The measured excess: in the kick-down downshift from 50 km/h the inertia torque of the
    shift reverses the belt torque (up to 1.6-1.7 times the engine torque), the clamping
    torque estimate reads about the engine torque (58 vs 92 N m, 81 vs 133 N m at the worst
    sample) and the primary force, lowered to downshift, lags 10 % below its floor: |tau_p|
    1.28 for 142 ms (converter, whose lock-up engages during the shift) and 1.17 for 16 ms
    (dry clutch).  The secondary
    stays below 0.6, so the model (slip decided at the secondary) shows no macro-slip."""
    m = shocks.shock_metrics(run(car, launch, "kick_down"))
    assert m["max_primary_torque_ratio"] == pytest.approx(tau_p, abs=0.03)
    assert 1e3 * m["time_above_capacity_s"] == pytest.approx(above_ms, abs=10)
    assert m["max_secondary_torque_ratio"] < 0.65
    assert m["macro_slip_time_s"] == 0.0


@pytest.mark.parametrize("launch", LAUNCHES)
def test_kick_down_from_overdrive_at_80_kmh_is_held(car, launch):
    """From 80 km/h the safety factor holds the kick-down (measured worst |tau_p| 0.91, dry
    clutch; 0.55 with the converter)."""
    res = shocks.run_shock("kick_down", Powertrain(car, launch), speed=80 / 3.6)
    m = shocks.shock_metrics(res)
    assert m["time_above_capacity_s"] == 0.0
    assert max(m["max_primary_torque_ratio"], m["max_secondary_torque_ratio"]) < 1.0


@pytest.mark.parametrize("launch, above_ms, macro_ms",
                         [("torque_converter", 50, 46), ("dry_clutch", 36, 20)])
def test_low_mu_regrip_breaks_the_safety_factor(car, launch, above_ms, macro_ms):
    """The measured excess: the re-grip after a 0.5 s patch at mu = 0.1 on a 6 % climb at
    50 km/h drives the secondary to its traction peak (tau_s = lambda_peak / mu = 1.12) for
    36-50 ms, 20-46 ms of it in macro-slip, slip peaks of 5-7 %."""
    m = shocks.shock_metrics(run(car, launch, "low_mu_patch"))
    assert m["max_secondary_torque_ratio"] == pytest.approx(1.116, abs=0.01)
    assert 1e3 * m["time_above_capacity_s"] == pytest.approx(above_ms, abs=10)
    assert 1e3 * m["macro_slip_time_s"] == pytest.approx(macro_ms, abs=10)
    assert 0.04 < m["max_slip"] < 0.08


@pytest.mark.parametrize("launch", LAUNCHES)
def test_lean_margin_is_broken_by_the_tip_in_and_bump(car, launch):
    """S_f = 1.1 without the floor: the tip-in and the bump put the belt above capacity, where
    the safety factor stays below 1 (the margin is what the shocks need)."""
    for shock in ("tip_in", "road_bump"):
        lean = shocks.shock_metrics(run(car, launch, shock, "lean"))
        safe = shocks.shock_metrics(run(car, launch, shock))
        assert lean["time_above_capacity_s"] > 0.02
        assert lean["max_secondary_torque_ratio"] > 1.0 > safe["max_secondary_torque_ratio"]
        assert lean["slip_energy_j"] > 1.5 * safe["slip_energy_j"]


@pytest.mark.parametrize("shock, tau_max, above_ms, macro_ms", [
    ("tip_in", 1.014, 24, 0), ("kick_down", 1.107, 50, 0), ("road_bump", 1.116, 22, 10),
    ("low_mu_patch", 1.117, 48, 44)])
def test_optimal_strategy_under_the_shocks(car, shock, tau_max, above_ms, macro_ms):
    """The measured excesses of ``clamping_strategy="optimal"`` (dry clutch): every shock puts
    a pulley above capacity, for 22-50 ms; macro-slip (beyond the traction peak) only at the
    re-grips: 10 ms after the bump, 44 ms after the low-mu patch (the safety factor: 0 and
    20 ms)."""
    m = shocks.shock_metrics(run(car, "dry_clutch", shock, "optimal"))
    worst = max(m["max_primary_torque_ratio"], m["max_secondary_torque_ratio"])
    assert worst == pytest.approx(tau_max, abs=0.03)
    assert 1e3 * m["time_above_capacity_s"] == pytest.approx(above_ms, abs=10)
    assert 1e3 * m["macro_slip_time_s"] == pytest.approx(macro_ms, abs=8)


def test_slip_energy_matches_the_integrator_state(car):
    """The metric's trapezoidal slip energy equals the run's slip-energy integral state."""
    res = run(car, "dry_clutch", "road_bump")
    state = res["slip_energy"][-1] - res["slip_energy"][0]
    assert shocks.shock_metrics(res)["slip_energy_j"] == pytest.approx(state, rel=2e-3)


def test_figure_has_the_traces(car):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {"safety_factor": run(car, "dry_clutch", "road_bump"),
            "lean": run(car, "dry_clutch", "road_bump", "lean")}
    fig = shocks.shock_figure(runs, "bump")
    axes = fig.get_axes()
    assert len(axes) == 6
    assert len(axes[1].get_lines()) == 2 * 2 + 1  # both ratios per run and the capacity line
    np.testing.assert_allclose(axes[0].get_lines()[0].get_ydata(),
                               runs["safety_factor"]["normal_load"] / 1e3)
    plt.close(fig)


# -- metrics on a synthetic result (known answer) -------------------------------------------
def synthetic(step: float = 1e-3) -> SimResult:
    t = np.round(np.arange(0.0, 1.0 + step / 2, step), 12)
    tau_p = np.where((t >= 0.2) & (t < 0.25), 1.2, 0.5)          # 50 ms above at the primary
    tau_s = np.where((t >= 0.6) & (t < 0.62), -1.1, 0.4)         # 20 ms above (coasting)
    margin = np.where((t >= 0.6) & (t < 0.63), -0.2, 0.5)       # 30 ms macro-slip
    signals = {"primary_torque_ratio": tau_p, "secondary_torque_ratio": tau_s,
               "variator_slip_loss": 100.0 + 50.0 * t,            # 125 J over 1 s
               "variator_slip": 0.01 * np.sin(2 * np.pi * t),     # max |.| 0.01 at t = 0.25
               "slip_margin": margin,
               "secondary_force": 8e3 + 4e3 * np.exp(-((t - 0.5) / 0.05) ** 2)}
    return SimResult(t, signals, {n: "-" for n in signals}, {n: "output" for n in signals})


def test_metrics_known_answer():
    m = shocks.shock_metrics(synthetic())
    assert m["time_above_capacity_s"] == pytest.approx(0.07, abs=1e-9)
    assert m["max_primary_torque_ratio"] == 1.2
    assert m["max_secondary_torque_ratio"] == 1.1
    assert m["slip_energy_j"] == pytest.approx(125.0, rel=1e-12)
    assert m["max_slip"] == pytest.approx(0.01, rel=1e-9)
    assert m["macro_slip_time_s"] == pytest.approx(0.03, abs=1e-9)
    assert m["min_slip_margin"] == -0.2
    assert m["peak_secondary_force_n"] == pytest.approx(12e3, rel=1e-12)


def test_metrics_refuse_a_coarse_grid_or_missing_signals():
    with pytest.raises(ValueError, match=r"output step = 0\.01 s is out of range.*<= 0\.005"):
        shocks.shock_metrics(synthetic(step=0.01))
    res = synthetic()
    bad = SimResult(res.t, {n: res[n] for n in res.names if n != "slip_margin"}, {}, {})
    with pytest.raises(ValueError, match="lacks the signals \\['slip_margin'\\]"):
        shocks.shock_metrics(bad)
    values = {n: res[n].copy() for n in res.names}
    values["variator_slip"][3] = np.nan
    with pytest.raises(ValueError, match="'variator_slip' has non-finite"):
        shocks.shock_metrics(SimResult(res.t, values, {}, {}))


# -- bad input: raised before any solver runs ------------------------------------------------
@pytest.fixture(scope="module")
def plant(car):
    return Powertrain(car, "dry_clutch")


def test_unknown_shock_name(plant):
    with pytest.raises(ValueError, match=r"shock name = 'pothole' is not allowed: must be one "
                                         r"of \['tip_in', 'kick_down', 'road_bump', "
                                         r"'low_mu_patch'\]"):
        shocks.run_shock("pothole", plant)


@pytest.mark.parametrize("shock, kwargs, message", [
    ("tip_in", {"size": 0.0}, r"size = 0.0 m/s\^2 is out of range for shock 'tip_in' "
                              r"\(reference acceleration step\): must be within \[0.1, 3\]"),
    ("kick_down", {"size": 1.0}, r"size = 1.0 m/s\^2 .* within \[2, 10\]"),
    ("road_bump", {"size": 1.5}, r"size = 1.5 - .*road_bump.* within \[0, 0.9\]"),
    ("low_mu_patch", {"size": float("nan")}, r"size = nan - .* within \[0.02, 0.9\]"),
    ("road_bump", {"duration": 0.5}, r"duration = 0.5 s is out of range for shock "
                                     r"'road_bump': must be within \[0.005, 0.2\]"),
    ("low_mu_patch", {"duration": -1.0}, r"duration = -1.0 s .* within \[0.02, 3\]"),
    ("tip_in", {"speed": 60.0}, r"speed = 60.0 m/s .* within \[5, 45\]"),
    ("tip_in", {"grade": 0.3}, r"grade = 0.3 rad .* within \[-0.1, 0.15\]"),
    ("tip_in", {"output_step": 0.01}, r"output_step = 0.01 s .* within \[1e-05, 0.005\]"),
    ("tip_in", {"settle_time": 0.0}, r"settle_time = 0.0 s .* within \[1, 30\]"),
    ("tip_in", {"size": "big"}, r"size = 'big' m/s\^2 is out of range"),
])
def test_bad_size_duration_and_state(plant, shock, kwargs, message):
    with pytest.raises(ValueError, match=message):
        shocks.run_shock(shock, plant, **kwargs)


def test_bad_powertrain_and_strategy(car):
    with pytest.raises(ValueError, match="road='vehicle'"):
        shocks.run_shock("tip_in", Powertrain(car, "dry_clutch", road="dyno"))
    with pytest.raises(ValueError, match=r"strategy = 'tight' is not allowed: must be one of "
                                         r"\['safety_factor', 'lean'"):
        shocks.strategy_settings("tight")
