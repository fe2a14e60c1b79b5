"""Clamping strategies of the closed loop (issue 12 item 3): the causal minimal-loss strategy
against the safety factor on a WLTC stretch, the force schedule input, bad settings."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle
from controllers.kpi import cycle_kpis
from cvt_casadi import TimeSeries, cycles, presets
from cvt_casadi.powertrain import Powertrain

CAR = presets.passenger_car()


@pytest.fixture(scope="module", params=["torque_converter", "dry_clutch"])
def wltc_low_phase(request):
    """The WLTC's first 300 s (launches, lock-up/clutch engagements, coasting downshifts)
    with both strategies, on the issue's 0.05 s grid."""
    powertrain = Powertrain(CAR, request.param)
    cycle = cycles.load("wltc_class3b").slice(0.0, 300.0)
    out = {}
    for strategy in ("safety_factor", "optimal"):
        model = closed_loop_with_kpis(powertrain, BaselineSettings(clamping_strategy=strategy))
        res = run_cycle(powertrain, cycle, model=model, output_step=0.05)
        out[strategy] = (res, cycle_kpis(res, CAR.engine))
    return out


def test_the_optimal_strategy_holds_both_pulleys_with_less_clamping(wltc_low_phase):
    (_, safe), (res, lean) = wltc_low_phase["safety_factor"], wltc_low_phase["optimal"]
    assert lean["time_above_capacity_s"] == 0.0
    worst = np.maximum(np.abs(res["primary_torque_ratio"]),
                       np.abs(res["secondary_torque_ratio"]))
    assert worst.max() < 1.0
    assert lean["clamping_force_mean_kn"] < 0.7 * safe["clamping_force_mean_kn"]
    lost = lean["pump_energy_kj"] + lean["variator_loss_kj"]
    assert lost < 0.85 * (safe["pump_energy_kj"] + safe["variator_loss_kj"])
    assert lean["fuel_l_per_100km"] < safe["fuel_l_per_100km"]
    # the trace is followed as well as with the safety factor
    assert lean["speed_error_rms_kmh"] < safe["speed_error_rms_kmh"] + 0.1


def test_the_engagement_share_is_active_only_around_engagements(wltc_low_phase):
    res, _ = wltc_low_phase["optimal"]
    share = res["launch_engaging"]
    engaged_time = float(np.sum(np.diff(res.t) * (share[:-1] > 0.5)))
    assert 0.0 < engaged_time < 0.25 * (res.t[-1] - res.t[0])


def test_the_schedule_strategy_follows_its_force_input():
    powertrain = Powertrain(CAR, "torque_converter")
    model = closed_loop_with_kpis(powertrain, BaselineSettings(clamping_strategy="schedule"))
    cycle = cycles.load("wltc_class3b").slice(0.0, 30.0)
    schedule = TimeSeries(np.array([0.0, 15.0, 15.5, 30.0]),
                          np.array([12e3, 12e3, 6e3, 6e3]))
    res = run_cycle(powertrain, cycle, model=model, output_step=0.05,
                    inputs={"secondary_force_schedule": schedule})
    request = res["secondary_force_request"]
    t = res.t
    assert np.all(request[t < 15.0] >= 12e3 - 200.0)
    # the valve delivers it: the secondary force settles at the request
    late = (t > 5.0) & (t < 15.0)
    np.testing.assert_allclose(res["secondary_force"][late], request[late], rtol=0.02)
    assert np.median(request[t > 20.0]) < 9e3
    with pytest.raises(ValueError, match="grade"):
        run_cycle(powertrain, cycle, model=model, inputs={"grade": 0.0})


def test_an_unknown_strategy_is_refused():
    with pytest.raises(ValueError, match="clamping_strategy = 'lean'"):
        BaselineSettings(clamping_strategy="lean")
