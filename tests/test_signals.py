"""One vocabulary of signals: every library model speaks it; symbolic parameters of the car."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cvt_casadi as cc
from controllers.closed_loop import BaselineSettings, closed_loop_with_kpis
from cvt_casadi import presets, scenarios, signals
from cvt_casadi.components import clutch, engine, hydraulics, torque_converter, vehicle
from cvt_casadi.components.variator import variator_model
from cvt_casadi.model import ModelBuilder, ModelError
from cvt_casadi.powertrain import Powertrain

CAR = presets.passenger_car()
#: the SI units (and their products) signals may carry; no rpm, km/h, bar
SI_UNITS = {"-", "rad", "rad/s", "rad/s^2", "m", "m/s", "m/s^2", "N", "N m", "N m/rad", "N/rad",
            "Pa", "W", "J", "kg", "kg/s", "kg/J", "s", "1/s", "N s", "m^2/s"}


def _library_models():
    yield Powertrain(CAR, "torque_converter").model
    yield Powertrain(CAR, "dry_clutch").model
    for launch in ("torque_converter", "dry_clutch"):
        yield closed_loop_with_kpis(Powertrain(CAR, launch), BaselineSettings())
    yield closed_loop_with_kpis(Powertrain(CAR), BaselineSettings(ratio_law="fuzzy"))
    yield variator_model(CAR.variator)
    yield scenarios.variator_on_power_source(CAR.variator)
    yield scenarios.variator_on_brake(CAR.variator, brake_coefficient=0.2, hold_ratio=True)
    yield engine.engine_model(CAR.engine)
    yield torque_converter.torque_converter_model(CAR.torque_converter)
    yield clutch.clutch_model(CAR.clutch)
    yield hydraulics.hydraulics_model(CAR.hydraulics)
    yield vehicle.vehicle_model(CAR.vehicle, CAR.driveline, CAR.tyre, CAR.brakes, CAR.road)


def test_every_library_signal_is_in_the_vocabulary_with_its_unit():
    seen = 0
    for model in _library_models():
        for sig in model.signals.values():
            if sig.kind == "parameter":
                continue
            entry = signals.lookup(sig.name)
            assert entry is not None, (model.name, sig.name)
            assert sig.unit == entry.unit, (model.name, sig.name, sig.unit, entry.unit)
            assert sig.unit in SI_UNITS, (model.name, sig.name, sig.unit)
            seen += 1
    assert seen > 500


def test_vocabulary_entries_are_well_formed():
    for name, entry in signals.VOCABULARY.items():
        assert entry.name == name
        assert entry.unit in SI_UNITS, name
        assert math.isfinite(entry.nominal) and entry.nominal > 0, name
        assert entry.bounds[0] < entry.bounds[1], name
        assert entry.description, name
    assert signals.spec("measured_secondary_force").unit == "N"
    assert signals.spec("primary_pressure_request").unit == "Pa"
    assert signals.spec("pump_energy").unit == "J"
    with pytest.raises(KeyError, match="close names"):
        signals.spec("primary_sped")


def test_strict_builder_rejects_unknown_names_units_and_wider_bounds():
    b = signals.model_builder("strict")
    with pytest.raises(ModelError, match="not in the signal vocabulary"):
        b.state("primary_sped", start=0.0)
    with pytest.raises(ModelError, match="vocabulary says"):
        b.state("primary_speed", "rpm")
    with pytest.raises(ModelError, match="widen"):
        b.input("throttle", bounds=(0.0, 2.0))
    ratio = b.state("ratio", start=1.0, bounds=(0.5, 2.0))  # narrower than (0, inf): fine
    b.ode("ratio", -ratio)
    sig = b.build().signal("ratio")
    assert sig.bounds == (0.5, 2.0) and sig.unit == "-"
    assert sig.description == signals.spec("ratio").description
    loose = ModelBuilder("loose")  # without a vocabulary any name goes, with a unit
    loose.state("anything", "m")
    with pytest.raises(ModelError, match="needs a unit"):
        loose.state("other")


def test_state_bounds_reject_an_impossible_initial_ratio():
    model = variator_model(CAR.variator)
    i_min, i_max = CAR.variator.ratio_limits
    lo, hi = model.signal("ratio").bounds
    assert lo < i_min and hi > i_max and hi - i_max < 0.1
    with pytest.raises(ValueError, match="ratio"):
        cc.simulate(model, [0.0, 0.1], x0={"ratio": 5.0})


def test_no_output_outside_si():
    names = Powertrain(CAR).model.names("output")
    assert not [n for n in names if n.endswith(("_kmh", "_rpm", "_bar"))]


@pytest.mark.parametrize("launch", ["torque_converter", "dry_clutch"])
def test_symbolic_mass_equals_rebuilt_models(launch):
    """One model with a symbolic vehicle mass at three masses = three rebuilt models."""
    symbolic = Powertrain(CAR, launch, initial_speed=10.0, initial_ratio=1.0,
                          symbolic=("vehicle.mass", "variator.friction_coefficient"))
    assert symbolic.model.names("parameter") == ["variator.friction_coefficient",
                                                 "vehicle.mass"]
    t = np.linspace(0.0, 2.0, 41)
    inputs = {"throttle": 0.4, "primary_pressure_command": 1.5e6,
              "secondary_pressure_command": 1.8e6}
    for mass in (1200.0, 1560.0, 2100.0):
        car = CAR.replace(vehicle=CAR.vehicle.replace(mass=mass))
        rebuilt = Powertrain(car, launch, initial_speed=10.0, initial_ratio=1.0).model
        ref = cc.simulate(rebuilt, t, inputs=inputs, rtol=1e-10, atol=1e-10)
        res = cc.simulate(symbolic.model, t, inputs=inputs, params={"vehicle.mass": mass},
                          rtol=1e-10, atol=1e-10)
        for name in ("vehicle_speed", "engine_speed", "ratio", "fuel_rate"):
            np.testing.assert_allclose(res[name], ref[name], rtol=1e-7, atol=1e-9)
    # the mass matters: the lighter car is faster
    light = cc.simulate(symbolic.model, t, inputs=inputs, params={"vehicle.mass": 1200.0})
    heavy = cc.simulate(symbolic.model, t, inputs=inputs, params={"vehicle.mass": 2100.0})
    assert light.final("vehicle_speed") > heavy.final("vehicle_speed") + 0.05


def test_symbolic_parameter_names_are_checked():
    with pytest.raises(ValueError, match=r"<set>\.<field>"):
        Powertrain(CAR, symbolic=("mass",))
    with pytest.raises(ValueError, match=r"<set>\.<field>"):
        Powertrain(CAR, symbolic=("gearbox.mass",))
    with pytest.raises(ModelError, match="valid fields"):
        Powertrain(CAR, symbolic=("vehicle.colour",))


def test_zero_secondary_force_is_a_finite_run_not_a_nan():
    """Issue 9 item 7: tau was 0/0 at F_s = 0 (CV_FIRST_RHSFUNC_ERR at t = 0); now lambda/mu."""
    model = scenarios.variator_on_power_source(CAR.variator)
    res = cc.simulate(model, np.linspace(0.0, 0.05, 11),
                      inputs={"secondary_force": 0.0, "primary_force": 1e4})
    for name in ("torque_ratio", "ratio", "primary_speed", "variator_slip"):
        assert np.all(np.isfinite(res[name])), name
    assert res.final("primary_torque") == 0.0  # no clamping, no belt torque
