"""One source of truth for the actuator limits: the hydraulics parameters (issue 11)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.sampled import actuator_limits
from cvt_casadi import signals
from cvt_casadi.components import hydraulics
from cvt_casadi.parameters.hydraulics import BAR, passenger_car_hydraulics

CAR = passenger_car_hydraulics()
# A second set: lower relief pressure, other pistons, a stronger spring.
OTHER = CAR.replace(max_pressure=40.0 * BAR, primary_piston_area=0.011,
                    secondary_piston_area=0.0075, secondary_spring_force=900.0)
NAMES = ("primary_force", "secondary_force", "primary_pressure_command",
         "secondary_pressure_command")


@pytest.mark.parametrize("params", [CAR, OTHER], ids=["car", "other"])
def test_actuator_limits_are_the_hydraulics_limits(params) -> None:
    lo, hi = actuator_limits(NAMES, params)
    p_max = params.max_pressure
    expected_lo = [0.0, params.secondary_spring_force, 0.0, 0.0]
    expected_hi = [p_max * params.primary_piston_area,
                   p_max * params.secondary_piston_area + params.secondary_spring_force,
                   p_max, p_max]
    np.testing.assert_allclose(lo, expected_lo, rtol=0, atol=0)
    np.testing.assert_allclose(hi, expected_hi, rtol=1e-15)
    assert (lo[0], hi[0]) == params.primary_force_limits
    assert (lo[1], hi[1]) == params.secondary_force_limits
    assert hydraulics.pressure_command_limits(params) == (0.0, p_max)


def test_limits_differ_between_the_sets_and_match_the_car_numbers() -> None:
    _, hi_car = actuator_limits(NAMES, CAR)
    _, hi_other = actuator_limits(NAMES, OTHER)
    assert hi_other[2] == pytest.approx(40e5)
    assert hi_car[2] == pytest.approx(55e5)
    assert hi_other[0] == pytest.approx(40e5 * 0.011)
    assert not np.allclose(hi_car, hi_other)


@pytest.mark.parametrize("params", [CAR, OTHER], ids=["car", "other"])
def test_the_model_reaches_the_limits(params) -> None:
    # Valve saturation: a far-out command gives the command limit to within the smoothing
    # width; full pressure at standstill gives the upper force limit exactly.
    low, high = hydraulics.pressure_command_limits(params)
    width = params.pressure_width
    assert float(hydraulics.saturated_command(10 * high, params)) == pytest.approx(high,
                                                                                   abs=width)
    assert float(hydraulics.saturated_command(-high, params)) == pytest.approx(low, abs=width)
    model = hydraulics.hydraulics_model(params)
    out = model.evaluate(x={"primary_pressure": high, "secondary_pressure": high},
                         u={"primary_speed": 0.0, "secondary_speed": 0.0, "engine_speed": 0.0})
    assert out["primary_force"] == pytest.approx(params.primary_force_limits[1], rel=1e-14)
    assert out["secondary_force"] == pytest.approx(params.secondary_force_limits[1], rel=1e-14)


def test_force_signals_carry_only_the_physical_bound() -> None:
    for name in ("primary_force", "secondary_force"):
        assert signals.lookup(name).bounds == (0.0, np.inf)


def test_unknown_actuator_is_named() -> None:
    with pytest.raises(ValueError, match=r"no limits known for \['ratio'\]"):
        actuator_limits(("ratio",), CAR)
