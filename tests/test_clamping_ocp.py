"""The drive-cycle clamping OCP (controllers.clamping_ocp) on a short WLTC stretch."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.clamping_ocp import (
    ClampingCycleOCP,
    ClampingOCPSettings,
    CycleTrace,
    clamping_prediction_model,
    ratio_range,
    reference_run,
)
from controllers.nmpc import torque_ratio_window
from cvt_casadi import cycles, presets
from cvt_casadi.powertrain import Powertrain

DT = 0.1
#: 10 s windows with 2 s overlap over a 16 s stretch: two windows, a warm start between
SETTINGS = ClampingOCPSettings(dt=DT, window=10.0, overlap=2.0)


@pytest.fixture(scope="module")
def car():
    return presets.passenger_car()


@pytest.fixture(scope="module")
def solved(car):
    """WLTC 8-30 s (creep, launch with the converter open, lock-up, first acceleration),
    the OCP from 2 s into the run (after the start transient of the closed loop)."""
    pt = Powertrain(car, "torque_converter")
    res = reference_run(pt, cycles.load("wltc_class3b").slice(8.0, 30.0), DT)
    trace = CycleTrace.from_result(res, "torque_converter").window(20, 160)
    ocp = ClampingCycleOCP(car, "torque_converter", SETTINGS)
    return ocp, trace, ocp.solve(trace), ocp.evaluate(trace)


def test_loss_below_safety_factor_point(solved):
    _ocp, _trace, result, sf = solved
    assert len(result.windows) == 2 and all(w.success for w in result.windows)
    # the safety-factor run's commands in the same reduced model: a point of the same NLP
    assert result.energies_kj["total"] < 0.9 * sf["energies_kj"]["total"]
    assert result.energies_kj["pump_power"] < sf["energies_kj"]["pump_power"]
    assert np.mean(result.secondary_force) < np.mean(sf["outputs"]["secondary_force"])


def test_torque_ratio_constraints_hold_at_nodes(solved, car):
    _ocp, _trace, result, _sf = solved
    low, high = torque_ratio_window(car, SETTINGS.margin)
    assert high <= 1.0 / 1.1
    for name in ("primary_torque_ratio", "secondary_torque_ratio"):
        tau = result.outputs[name][1:]
        assert np.all(tau <= high + 1e-4) and np.all(tau >= low - 1e-4), name
    # and the clamping is not trivially high: the secondary capacity is used
    assert np.max(result.outputs["secondary_torque_ratio"]) > 0.9 * high


def test_ratio_stays_in_band(solved, car):
    _ocp, trace, result, _sf = solved
    target = np.clip(trace.ratio, *ratio_range(car))
    deviation = np.abs(result.states["ratio"][1:] - target[1:])
    assert np.max(deviation) <= SETTINGS.ratio_band + 1e-4
    assert result.max_ratio_deviation == pytest.approx(np.max(deviation), abs=1e-12)
    low, high = ratio_range(car)  # the hard bounds off the end stops (relaxed 1e-8 by Ipopt)
    assert np.all(result.states["ratio"][1:] <= high + 1e-6)
    assert np.all(result.states["ratio"][1:] >= low - 1e-6)


def test_result_bookkeeping(solved):
    ocp, trace, result, _sf = solved
    n = SETTINGS.horizon
    assert result.n_variables == ocp.n_variables > 10 * n
    assert result.n_constraints == ocp.n_constraints > 10 * n
    assert len(result.t) == len(trace.t) and result.secondary_force.shape == (len(trace.t) - 1,)
    # the energies are the time integrals of the predicted losses
    for name in ("pump_power", "variator_slip_loss", "variator_torque_loss"):
        assert result.energies_kj[name] == pytest.approx(
            DT * np.sum(result.outputs[name]) / 1e3, rel=1e-12)
    plain = np.asarray(result.secondary_force_schedule(ocp.params).values)
    guarded = np.asarray(result.secondary_force_schedule(ocp.params, guard=2).values)
    assert np.all(plain > 0.0) and np.all(guarded >= plain)
    assert guarded[10] == pytest.approx(np.max(plain[8:13]))
    with pytest.raises(ValueError, match="guard = -1"):
        result.secondary_force_schedule(ocp.params, guard=-1)


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"window": 10.0, "overlap": 10.0}, ("overlap", "10.0", "window")),
    ({"window": 10.0, "overlap": 12.0}, ("overlap", "12.0", "window")),
    ({"dt": 0.0}, ("dt", "0.0", "(0, 1]")),
    ({"dt": -0.1}, ("dt", "-0.1", "(0, 1]")),
    ({"margin_kind": "friction"}, ("margin_kind", "friction", "capacity", "traction_peak")),
])
def test_bad_settings_raise(kwargs, words):
    with pytest.raises(ValueError) as err:
        ClampingOCPSettings(**kwargs)
    for word in words:
        assert word in str(err.value)


def test_unknown_launch_raises_before_any_build(car):
    with pytest.raises(ValueError, match=r"launch = 'cvt_clutch'.*torque_converter.*dry_clutch"):
        ClampingCycleOCP(car, "cvt_clutch", SETTINGS)
    with pytest.raises(ValueError, match="launch"):
        clamping_prediction_model(car, "hydrostatic")


def test_traction_peak_margin_outputs(car):
    """The traction-peak option's primary usage is the secondary usage times F_s / F_p."""
    model = clamping_prediction_model(car, "dry_clutch")
    y = model.evaluate(x={"ratio": 1.2, "primary_pressure": 2e6, "secondary_pressure": 1e6},
                       u={"wheel_speed": 40.0, "engine_speed": 250.0, "input_torque": 80.0,
                          "primary_pressure_command": 2e6, "secondary_pressure_command": 1e6,
                          "target_ratio": 1.1})
    expected = y["traction_usage"] * y["secondary_force"] / y["primary_force"]
    assert y["primary_traction_usage"] == pytest.approx(expected, rel=1e-3)
    assert y["ratio_error"] == pytest.approx(0.1, abs=1e-12)
