"""The sampled drive-cycle closed loop: the valves driven by an external sampled controller.

With a controller that applies the baseline's own pressure requests (measured, held per
sample) at dt = 10 ms, the first 60 s of the WLTC must give the continuous closed loop's KPIs:
measured, fuel differs by -2e-5 (relative) and the speed-error RMS by +0.8 % (the reference
speed is held per sample; at dt = 5 ms the difference is +0.4 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.closed_loop import (
    PRESSURE_COMMANDS,
    baseline_closed_loop,
    run_cycle,
    run_cycle_sampled,
)
from controllers.kpi import cycle_kpis, energy_balance
from cvt_casadi import cycles, presets
from cvt_casadi.powertrain import Powertrain


class BaselineValves:
    """Applies the baseline's pressure requests: the sampled copy of the continuous loop."""

    name = "baseline_valves"
    measured = ("primary_pressure_request", "secondary_pressure_request")
    actuated = PRESSURE_COMMANDS
    preview_samples = 3

    def __init__(self, dt: float):
        self.dt = dt
        self.previews: list[np.ndarray] = []

    def reset(self) -> None:
        self.previews = []

    def step(self, t, y, preview):
        self.previews.append(preview[0].copy())
        return np.array(y)


@pytest.fixture(scope="module")
def powertrain():
    return Powertrain(presets.passenger_car(), "torque_converter")


def test_external_pressure_leaves_the_valve_commands_free(powertrain):
    inner = baseline_closed_loop(powertrain)
    outer = baseline_closed_loop(powertrain, external_pressure=True)
    for name in PRESSURE_COMMANDS:
        assert outer.signal(name).kind == "input"
        assert inner.signal(name).kind == "output"  # the baseline drives it
    for name in ("primary_pressure_request", "secondary_pressure_request", "target_ratio",
                 "target_engine_speed", "clamping_torque_estimate"):
        assert outer.signal(name).kind == "output"
    assert set(inner.names("state")) == set(outer.names("state"))
    with pytest.raises(ValueError, match="external_pressure"):
        baseline_closed_loop(powertrain, external_pressure="yes")


def test_sampled_baseline_valves_reproduce_the_continuous_cycle_kpis(powertrain):
    cycle = cycles.load("wltc_class3b").slice(0.0, 60.0)
    continuous = run_cycle(powertrain, cycle, output_step=0.1)
    ctrl = BaselineValves(0.01)
    sampled = run_cycle_sampled(powertrain, cycle, ctrl, output_step=0.1)
    np.testing.assert_allclose(sampled.t, continuous.t, atol=1e-9)
    engine = powertrain.params.engine
    ref, got = cycle_kpis(continuous, engine), cycle_kpis(sampled, engine)
    assert ref["fuel_g"] > 10.0 and ref["distance_km"] > 0.3  # the car drove
    assert got["fuel_g"] == pytest.approx(ref["fuel_g"], rel=1e-2)
    assert got["speed_error_rms_kmh"] == pytest.approx(ref["speed_error_rms_kmh"], rel=1e-2)
    assert got["distance_km"] == pytest.approx(ref["distance_km"], rel=1e-3)
    assert got["slip_energy_kj"] == pytest.approx(ref["slip_energy_kj"], rel=2e-2)
    assert got["time_above_capacity_s"] == 0.0
    assert abs(energy_balance(sampled, "torque_converter")["relative_residual"]) < 1e-3
    # the applied commands are the measured requests, held per sample
    np.testing.assert_array_equal(sampled["primary_pressure_command"][:-1],
                                  sampled["measured_primary_pressure_request"][:-1])
    # preview: the cycle's reference speed at t + j dt
    k = 1234
    np.testing.assert_allclose(ctrl.previews[k], cycle.speed_at((k + np.arange(3)) * 0.01),
                               rtol=1e-12, atol=1e-12)
    assert sampled.meta["samples"] == 6000 and sampled.meta["failures"] == 0
    assert sampled.cycle is cycle


def test_bad_input_is_rejected_before_building(powertrain):
    class Ratio(BaselineValves):
        actuated = ("primary_pressure_command",)

    with pytest.raises(ValueError, match="secondary_pressure_command"):
        run_cycle_sampled(powertrain, "wltc_class3b", Ratio(0.01))
    with pytest.raises(ValueError, match="output_step"):
        run_cycle_sampled(powertrain, "wltc_class3b", BaselineValves(0.01), output_step=0.015)
