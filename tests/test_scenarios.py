"""Tests of :mod:`cvt_casadi.scenarios`: symbolic scenario and variator parameters."""

from __future__ import annotations

import numpy as np
import pytest

from cvt_casadi import presets, scenarios, simulate

PARAMS = presets.passenger_car().variator
# The CMM shift law's table is computed for one friction coefficient: vary mu on the fitted law.
FITTED = PARAMS.replace(shift_law="ide")
T = np.linspace(0.0, 1.0, 101)
FORCES = {"primary_force": 1.3e4, "secondary_force": 1.2e4}
SIGNALS = ("ratio", "primary_speed", "secondary_speed", "input_torque", "load_torque")


def _start(model) -> dict[str, float]:
    return {s.name: s.value for s in model.states}


def _assert_same(res, ref) -> None:
    for name in SIGNALS:
        np.testing.assert_allclose(res[name], ref[name], rtol=1e-7, atol=1e-9 * np.max(
            np.abs(ref[name])), err_msg=name)


def test_symbolic_power_equals_rebuilt_models() -> None:
    model = scenarios.variator_on_power_source(PARAMS, symbolic=("power",))
    assert model.names("parameter") == ["power"]
    moved = []
    for power in (5e3, 10e3, 20e3):
        ref_model = scenarios.variator_on_power_source(PARAMS, power=power)
        ref = simulate(ref_model, T, inputs=FORCES, rtol=1e-10, atol=1e-10)
        res = simulate(model, T, inputs=FORCES, x0=_start(ref_model), params={"power": power},
                       rtol=1e-10, atol=1e-10)
        _assert_same(res, ref)
        moved.append(ref.final("primary_speed"))
    assert np.ptp(moved) > 10.0  # the three powers give visibly different runs


def test_symbolic_brake_and_friction_equal_rebuilt_models() -> None:
    names = ("power", "brake_coefficient", "friction_coefficient")
    model = scenarios.variator_on_power_source(FITTED, symbolic=names)
    assert sorted(model.names("parameter")) == sorted(names)
    for power, brake, mu in ((8e3, 0.15, 0.08), (12e3, 0.25, 0.09), (15e3, 0.3, 0.1)):
        ref_model = scenarios.variator_on_power_source(
            FITTED.replace(friction_coefficient=mu), power=power, brake_coefficient=brake)
        ref = simulate(ref_model, T, inputs=FORCES, rtol=1e-10, atol=1e-10)
        res = simulate(model, T, inputs=FORCES, x0=_start(ref_model),
                       params={"power": power, "brake_coefficient": brake,
                               "friction_coefficient": mu}, rtol=1e-10, atol=1e-10)
        _assert_same(res, ref)
        # tau follows the slip, a difference of two speeds: integrator noise x ~100
        np.testing.assert_allclose(res["torque_ratio"], ref["torque_ratio"], rtol=1e-5)
    # mu alone matters: tau = T_p cos(beta) / (2 mu F_s R_p) moves by more than 10 %
    runs = [simulate(model, T, inputs=FORCES, params={"friction_coefficient": mu})
            for mu in (0.08, 0.1)]
    assert runs[0].final("torque_ratio") > 1.1 * runs[1].final("torque_ratio")


def test_variator_on_brake_symbolic_coefficient_equals_rebuilt() -> None:
    model = scenarios.variator_on_brake(PARAMS, brake_coefficient=0.2, hold_ratio=True,
                                        symbolic=("brake_coefficient",))
    inputs = {"input_torque": 50.0, "secondary_force": 1.2e4}
    for brake in (0.1, 0.3):
        ref = simulate(scenarios.variator_on_brake(PARAMS, brake_coefficient=brake,
                                                   hold_ratio=True), T, inputs=inputs)
        res = simulate(model, T, inputs=inputs, params={"brake_coefficient": brake})
        np.testing.assert_allclose(res["secondary_speed"], ref["secondary_speed"], rtol=1e-7)
    # steady state of the brake: i T_in = c w_s (lossless limit not needed: loss is small)
    assert ref.final("load_torque") == pytest.approx(0.3 * ref.final("secondary_speed"),
                                                     rel=1e-12)


def test_clamping_force_step_forwards_symbolic() -> None:
    plain = scenarios.clamping_force_step(PARAMS, duration=1.5)
    sym = scenarios.clamping_force_step(PARAMS, duration=1.5,
                                        symbolic=("friction_coefficient", "brake_coefficient"))
    np.testing.assert_allclose(sym["secondary_speed"], plain["secondary_speed"], rtol=1e-9)


@pytest.mark.parametrize("symbolic, match", [
    (("pwr",), r"symbolic name 'pwr' is out of range: .*'power'.*friction_coefficient"),
    ("power", r"symbolic = 'power' is out of range: must be a tuple"),
])
def test_bad_symbolic_names_are_named(symbolic, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        scenarios.variator_on_power_source(PARAMS, symbolic=symbolic)
    with pytest.raises(ValueError, match="'power'" if symbolic == ("pwr",) else "tuple"):
        # power is not a parameter of the brake scenario
        scenarios.variator_on_brake(PARAMS, brake_coefficient=0.2, hold_ratio=True,
                                    symbolic=("power",) if symbolic == ("pwr",) else symbolic)


def test_bad_values_are_named() -> None:
    with pytest.raises(ValueError, match=r"brake_coefficient = 0.0 N m s/rad is out of range"):
        scenarios.variator_on_power_source(PARAMS, brake_coefficient=0.0)
    with pytest.raises(ValueError, match=r"power = -1.0 W is out of range"):
        scenarios.variator_on_power_source(PARAMS, power=-1.0, symbolic=("power",))
    model = scenarios.variator_on_power_source(PARAMS, symbolic=("power",))
    with pytest.raises(ValueError, match=r"parameter 'power' value = -5.0 \[W\] is out of range"):
        simulate(model, T, inputs=FORCES, params={"power": -5.0})
