"""The step-by-step sampled-data harness (:func:`controllers.sampled.run_stepwise`).

It must reproduce the ``mapaccum`` harness on the same controller, give a Python controller
the right reference preview, apply the actuator delay exactly, record per-step statistics and
keep the partial result when the plant integrator or the controller fails.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from controllers.pi import RatioPIGains
from controllers.sampled import (
    ControllerError,
    as_sampled,
    pi_controller,
    run,
    run_stepwise,
)
from cvt_casadi import TimeSeries, presets, scenarios
from cvt_casadi.linearize import operating_point
from cvt_casadi.model import ModelBuilder
from cvt_casadi.results import SimulationError, SimulationInterrupted

PARAMS = presets.passenger_car().variator.replace(shift_law="ide")
FIXED = {"secondary_force": 1.2e4}
DT = 0.01
STEPS = TimeSeries([0, 0.5, 3, 5.5, 8], [1.0, 0.7, 1.5, 2.1, 0.6], "previous")


@pytest.fixture(scope="module")
def plant():
    return scenarios.variator_on_power_source(PARAMS, initial_ratio=1.0)


@pytest.fixture(scope="module")
def op(plant):
    w_s = (10e3 / 0.2) ** 0.5
    return operating_point(plant, {"ratio": 1.0, **FIXED},
                           guess={"primary_speed": w_s, "secondary_speed": w_s,
                                  "primary_force": FIXED["secondary_force"]})


class Scripted:
    """A Python controller: command ``base + slope * k`` on the primary force, preview kept."""

    name = "scripted"
    measured = ("ratio", "primary_speed")
    actuated = ("primary_force",)
    dt = DT

    def __init__(self, base, slope=0.0, preview_samples=1, fail_at=None, stats=False,
                 sleep_at=None):
        self.base, self.slope, self.preview_samples = base, slope, preview_samples
        self.fail_at, self.with_stats, self.sleep_at = fail_at, stats, sleep_at
        self.reset()

    def reset(self):
        self.k, self.previews, self.times, self.last_stats = 0, [], [], {}

    def step(self, t, y, preview):
        k = self.k
        if k == self.fail_at:
            raise RuntimeError("solver exploded")
        if k == self.sleep_at:
            time.sleep(0.005)
        self.previews.append(preview.copy())
        self.times.append(t)
        if self.with_stats:
            self.last_stats = {"iterations": k % 4, "success": k != 5, "fallback": k == 5,
                               "status": "text is not recorded"}
        self.k += 1
        return np.array([self.base + self.slope * k])


def test_adapter_reproduces_the_mapaccum_harness_in_every_signal(plant, op):
    ctrl = pi_controller(PARAMS, DT, RatioPIGains(bandwidth=5.0, integral_corner=1.5))
    kw = dict(x0=op.x, inputs=op.u, delay_steps=2, noise_std={"ratio": 1e-3}, seed=7)
    ref = run(plant, ctrl, STEPS, 10.5, **kw)
    res = run_stepwise(plant, as_sampled(ctrl), STEPS, 10.5, **kw)
    assert set(ref.names) <= set(res.names)
    np.testing.assert_array_equal(res.t, ref.t)
    for name in ref.names:
        scale = max(1.0, float(np.max(np.abs(ref[name]))))
        np.testing.assert_allclose(res[name], ref[name], rtol=1e-6, atol=1e-6 * scale,
                                   err_msg=name)
    # the ratio steps really happened and were followed
    assert np.ptp(res["ratio"]) > 1.0
    assert res.meta["samples"] == 1050 and res.meta["delay_steps"] == 2
    assert 0 < res.meta["controller_time_median_s"] <= res.meta["controller_time_p99_s"]
    assert res.meta["failures"] == 0 and res.meta["fallbacks"] == 0


def test_python_controller_sees_the_right_preview(plant, op):
    f_eq = op.u["primary_force"]
    speed = lambda t: 100.0 + 10.0 * t  # noqa: E731 - a callable reference
    ctrl = Scripted(f_eq, preview_samples=4)
    res = run_stepwise(plant, ctrl, {"ratio": TimeSeries([0, 0.105], [1.0, 0.7], "previous"),
                                     "speed": speed}, 0.2, x0=op.x, inputs=op.u)
    n = 20
    assert len(ctrl.previews) == n and ctrl.previews[0].shape == (2, 4)
    np.testing.assert_array_equal(ctrl.times, np.arange(n) * DT)
    for k, preview in enumerate(ctrl.previews):
        times = np.minimum(k + np.arange(4), n) * DT  # held beyond t_end
        np.testing.assert_array_equal(preview[0], np.where(times >= 0.105, 0.7, 1.0))
        np.testing.assert_allclose(preview[1], 100.0 + 10.0 * times, rtol=1e-15)
    # the next step is visible three samples ahead: at t = 0.08 s the last column is 0.7
    np.testing.assert_array_equal(ctrl.previews[8][0], [1.0, 1.0, 1.0, 0.7])
    np.testing.assert_array_equal(ctrl.previews[10][0], [1.0, 0.7, 0.7, 0.7])
    np.testing.assert_allclose(ctrl.previews[19][1], [101.9, 102.0, 102.0, 102.0],
                               rtol=1e-15)
    np.testing.assert_array_equal(res["reference_ratio"], np.where(res.t >= 0.105, 0.7, 1.0))
    np.testing.assert_allclose(res["reference_speed"], 100.0 + 10.0 * res.t, rtol=1e-15)


def test_delay_is_whole_samples_exactly(plant, op):
    f_eq = op.u["primary_force"]
    for d in (0, 1, 3):
        ctrl = Scripted(f_eq, slope=1.0)
        res = run_stepwise(plant, ctrl, 1.0, 0.3, x0=op.x, inputs=op.u, delay_steps=d)
        command, applied = res["scripted_command_primary_force"], res["primary_force"]
        np.testing.assert_array_equal(command[:-1], f_eq + np.arange(30))
        # the command of sample k is applied over sample k + d; before: the given input
        np.testing.assert_array_equal(applied[d:-1], command[:30 - d])
        np.testing.assert_array_equal(applied[:d], np.full(d, op.u["primary_force"]))


def test_per_step_stats_and_wall_time_are_recorded(plant, op):
    ctrl = Scripted(op.u["primary_force"], stats=True, sleep_at=4)
    res = run_stepwise(plant, ctrl, 1.0, 0.1, x0=op.x, inputs=op.u)
    k = np.arange(11)
    np.testing.assert_array_equal(res["controller_iterations"][:-1], k[:-1] % 4)
    np.testing.assert_array_equal(res["controller_success"][:-1], (k[:-1] != 5).astype(float))
    np.testing.assert_array_equal(res["controller_fallback"][:-1], (k[:-1] == 5).astype(float))
    assert "controller_status" not in res
    wall = res["controller_wall_time"]
    assert wall[4] >= 0.005 and np.median(wall) < 0.005
    assert res.meta["failures"] == 1 and res.meta["fallbacks"] == 1
    assert res.meta["controller_time_max_s"] == pytest.approx(wall[4])


def _blow_up():
    """``dx/dt = x^2 + u`` from x = 1: the solution leaves every bound at t = 1 s."""
    b = ModelBuilder("blow_up")
    x = b.state("x", "m", start=1.0)
    u = b.input("u", "m/s")
    b.ode("x", x * x + u)
    b.output("x_double", 2 * x, "m")
    return b.build()


class Zero:
    name, measured, actuated, dt, preview_samples = "zero", ("x",), ("u",), 0.05, 1

    def reset(self):
        pass

    def step(self, t, y, preview):
        return np.zeros(1)


def test_an_integrator_failure_keeps_the_partial_result():
    model = _blow_up()
    with pytest.raises(SimulationError) as info:
        run_stepwise(model, Zero(), 0.0, 2.0, rtol=1e-8, atol=1e-8)
    err = info.value
    assert not isinstance(err, ControllerError)
    part = err.partial
    assert 0.9 <= err.time < 1.0 and part.t[-1] == pytest.approx(err.time)
    # every sample reached is right: x = 1 / (1 - t)
    np.testing.assert_allclose(part["x"], 1.0 / (1.0 - part.t), rtol=1e-4)
    np.testing.assert_allclose(part["x_double"], 2.0 / (1.0 - part.t), rtol=1e-4)
    assert err.state["x"] == pytest.approx(part["x"][-1])


def test_a_controller_exception_is_reraised_with_time_and_partial_result(plant, op):
    ctrl = Scripted(op.u["primary_force"], fail_at=7)
    with pytest.raises(ControllerError, match=r"t = 0.07 s") as info:
        run_stepwise(plant, ctrl, 1.0, 0.5, x0=op.x, inputs=op.u)
    err = info.value
    assert isinstance(err.__cause__, RuntimeError) and "exploded" in str(err)
    assert err.time == pytest.approx(0.07)
    np.testing.assert_allclose(err.partial.t, np.arange(7) * DT)
    assert "ratio" in err.partial and len(err.partial["scripted_command_primary_force"]) == 7


def test_ctrl_c_stops_with_the_partial_result(plant, op):
    class Interrupting(Scripted):
        def step(self, t, y, preview):
            if self.k == 5:
                raise KeyboardInterrupt
            return super().step(t, y, preview)

    with pytest.raises(SimulationInterrupted) as info:
        run_stepwise(plant, Interrupting(op.u["primary_force"]), 1.0, 0.5, x0=op.x,
                     inputs=op.u)
    assert len(info.value.partial) == 5 and info.value.time == pytest.approx(0.05)

    class Signalling(Scripted):  # a real SIGINT: noted, the loop stops at the next sample
        def step(self, t, y, preview):
            if self.k == 5:
                os.kill(os.getpid(), signal.SIGINT)
            return super().step(t, y, preview)

    with pytest.raises(SimulationInterrupted) as info:
        run_stepwise(plant, Signalling(op.u["primary_force"]), 1.0, 0.5, x0=op.x, inputs=op.u)
    part = info.value.partial
    assert len(part) == 6 and part["ratio"].size == 6 and info.value.time == pytest.approx(0.06)


def test_bad_input_and_bad_commands_are_rejected(plant, op):
    ok = Scripted(op.u["primary_force"])
    kw = dict(x0=op.x, inputs=op.u)
    with pytest.raises(ValueError, match="preview_samples"):
        run_stepwise(plant, Scripted(1.0, preview_samples=0), 1.0, 0.1, **kw)
    with pytest.raises(ValueError, match="delay_steps"):
        run_stepwise(plant, ok, 1.0, 0.1, delay_steps=1.5, **kw)
    with pytest.raises(ValueError, match="t_end"):
        run_stepwise(plant, ok, 1.0, 0.005, **kw)
    with pytest.raises(KeyError, match="measured"):
        run_stepwise(plant, ok, 1.0, 0.1, noise_std={"secondary_speed": 1.0}, **kw)
    with pytest.raises(KeyError, match="not an input"):
        run_stepwise(plant, ok, 1.0, 0.1, exogenous={"ratio": 1.0}, **kw)
    with pytest.raises(ValueError, match="one source"):
        run_stepwise(plant, ok, 1.0, 0.1, exogenous={"secondary_force": 1e4}, **kw)
    with pytest.raises(ValueError, match="finite"):
        run_stepwise(plant, ok, lambda t: np.nan, 0.1, **kw)
    with pytest.raises(TypeError, match="lacks"):
        run_stepwise(plant, object(), 1.0, 0.1, **kw)
    with pytest.raises(ControllerError, match=r"primary_force = -1.*out of range"):
        run_stepwise(plant, Scripted(-1.0), 1.0, 0.1, **kw)
    with pytest.raises(ControllerError, match="nan"):
        run_stepwise(plant, Scripted(np.nan), 1.0, 0.1, **kw)
