"""FMU export (issue 14 item 1): the FMU simulated in fmpy against ``cvt_casadi.simulate``.

The FMU evaluates the model's own Functions (generated C of the same SX graphs), so the only
difference from ``simulate`` is the integrator: fmpy's CVode (``relative_tolerance`` 1e-8,
absolute tolerance 1e-8 times the state nominals the FMU reports, which CasADi's wrapper sets
to 1) against our CVODES (rtol = atol = 1e-8 on nominal-scaled states), on different steps.
Measured on the bench variator over 3 s (ratio 1.0 -> 2.44): state deviation <= 4e-7 of the
nominal, and it scales with the tolerance (1.6e-5 / 3.4e-7 / 4.4e-9 of the primary-speed
nominal at 1e-6 / 1e-8 / 1e-10 on both sides): integrator error, not model error.
Powertrain, 20 s at 30 % throttle (0 -> 14 m/s): <= 8e-6 of the nominal (tyre slip), <= 8e-7
for the other states.  With events (each integrator locates the zero crossing to its own
tolerance) <= 4e-6.
"""

from __future__ import annotations

import math
import shutil
import warnings

import numpy as np
import pytest

from cvt_casadi import presets, scenarios, simulate
from cvt_casadi.fmu import export_fmu, fmi3_include_dir
from cvt_casadi.model import ModelBuilder

fmpy = pytest.importorskip("fmpy", reason="fmpy (dev extra) is needed to import the FMU")
pytestmark = [
    pytest.mark.skipif(shutil.which("cc") is None,
                       reason="no system C compiler 'cc': the FMU binary cannot be built"),
    pytest.mark.skipif(fmi3_include_dir() is None, reason="no FMI 3.0 headers found"),
]

STOP = 3.0
DT = 0.01
INPUTS = {"primary_force": 12e3, "secondary_force": 15e3}
PARAMS = {"power": 12e3}
STATES = ("primary_speed", "secondary_speed", "ratio")


@pytest.fixture(scope="module")
def bench():
    return scenarios.variator_on_power_source(presets.passenger_car().variator,
                                              symbolic=("power", "friction_coefficient"))


@pytest.fixture(scope="module")
def bench_fmu(bench, tmp_path_factory):
    return export_fmu(bench, tmp_path_factory.mktemp("fmu") / "bench.fmu", name="bench")


def _run_fmu(path, stop, start_values, output):
    """Simulate in fmpy; any fmpy warning or FMU log message above OK fails the test."""
    messages = []

    def logger(*args):  # FMI 3: (environment, status, category, message)
        if int(args[1]) > 0:
            messages.append(args)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = fmpy.simulate_fmu(str(path), stop_time=stop, output_interval=DT,
                                   relative_tolerance=1e-8, start_values=start_values,
                                   output=list(output), logger=logger)
    assert messages == []
    # on the output grid only, one row per time (fmpy adds rows before/after each event)
    on_grid = np.abs(result["time"] / DT - np.round(result["time"] / DT)) < 1e-9
    result = result[on_grid]
    _, first = np.unique(result["time"], return_index=True)
    return result[first]


def test_model_description_carries_the_signals(bench, bench_fmu):
    md = fmpy.read_model_description(str(bench_fmu), validate=True)
    assert md.fmiVersion == "3.0" and md.modelExchange.modelIdentifier == "bench"
    variables = {v.name: v for v in md.modelVariables}
    units = {u.name for u in md.unitDefinitions}
    for s in bench.signals.values():
        v = variables[s.name]
        assert v.unit == s.unit and s.unit in units
        assert v.description == s.description
        if s.kind == "output":
            assert v.causality == "output" and v.start is None
        else:
            assert float(v.start) == s.value  # exact, not rounded
        if s.kind == "state":
            assert v.initial == "exact"
        assert float(v.nominal) == s.nominal
    assert {n for n, v in variables.items() if v.causality == "parameter"} == {
        "power", "friction_coefficient"}
    assert {n for n, v in variables.items() if v.causality == "input"} == set(INPUTS)
    assert [d.variable.derivative.name for d in md.derivatives] == bench.names("state")
    assert md.numberOfContinuousStates == bench.nx
    assert md.numberOfEventIndicators == 0


def test_fmpy_matches_simulate(bench, bench_fmu):
    outputs = (*STATES, "variator_slip", "primary_torque")
    fmu = _run_fmu(bench_fmu, STOP, {**INPUTS, **PARAMS}, outputs)
    t = fmu["time"]
    assert t[0] == 0.0 and math.isclose(t[-1], STOP) and len(t) == round(STOP / DT) + 1
    ref = simulate(bench, t, INPUTS, params=PARAMS)
    assert ref["ratio"][-1] - ref["ratio"][0] > 1.0  # a real transient, not a rest point
    for name in STATES:
        err = np.max(np.abs(fmu[name] - ref[name])) / bench.signal(name).nominal
        assert err < 1e-5, (name, err)
    assert np.max(np.abs(fmu["variator_slip"] - ref["variator_slip"])) < 1e-6
    assert np.max(np.abs(fmu["primary_torque"] - ref["primary_torque"])) < 1e-3  # of ~50 N m
    # the parameter took effect: with the default power the run differs
    default = simulate(bench, t, INPUTS)
    assert np.max(np.abs(default["primary_speed"] - fmu["primary_speed"])) > 1.0


def _bouncing(terminal: bool = False):
    """An ODE with a reset event (model-core test object, no library physics)."""
    b = ModelBuilder("bounce")
    h = b.state("h", "m", start=1.0, description="height")
    v = b.state("v", "m/s", start=0.0, description="velocity")
    g = b.parameter("g", 9.81, "m/s^2")
    e = b.parameter("e", 0.8, "-", bounds=(0.0, 1.0))
    b.ode("h", v)
    b.ode("v", -g)
    b.output("energy", 0.5 * v**2 + g * h, "J/kg")
    b.event("impact", h, {"v": -e * v})
    if terminal:
        b.event("stop", h + 1.0, terminal=True, description="guard: h below -1 m")
    return b.build()


def test_events_are_event_indicators_with_resets(tmp_path):
    model = _bouncing()
    path = export_fmu(model, tmp_path / "bounce.fmu")
    md = fmpy.read_model_description(str(path), validate=True)
    assert md.numberOfEventIndicators == 1
    fmu = _run_fmu(path, 2.0, {}, ("h", "v", "energy"))
    ref = simulate(model, fmu["time"])
    assert len(ref.events) == 3  # impacts at 0.45, 1.17, 1.75 s
    for name in ("h", "v", "energy"):
        err = np.max(np.abs(fmu[name] - ref[name]))
        assert err < 2e-5, (name, err)
    # energy drops by e^2 at each impact: the reset ran inside the FMU
    assert fmu["energy"][-1] == pytest.approx(9.81 * 0.8**6, rel=1e-5)


def test_terminal_events_are_left_out_with_a_warning(tmp_path):
    with pytest.warns(UserWarning, match="terminal events"):
        path = export_fmu(_bouncing(terminal=True), tmp_path / "b.fmu")
    assert fmpy.read_model_description(str(path)).numberOfEventIndicators == 1


def test_bad_input_raises_before_generation(bench, tmp_path):
    with pytest.raises(ValueError, match="must be a cvt_casadi Model"):
        export_fmu("bench", tmp_path / "x.fmu")
    with pytest.raises(ValueError, match="is a directory"):
        export_fmu(bench, tmp_path)
    with pytest.raises(ValueError, match=r"must end in \.fmu"):
        export_fmu(bench, tmp_path / "x.zip")
    with pytest.raises(ValueError, match="does not exist"):
        export_fmu(bench, tmp_path / "missing" / "x.fmu")
    with pytest.raises(ValueError, match="C identifier"):
        export_fmu(bench, tmp_path / "x.fmu", name="2 bad")
    b = ModelBuilder("dae")
    b.state("x", "m", start=1.0)
    z = b.algebraic("z", "m")
    b.ode("x", -z)
    b.alg("z", z - b.symbol("x"))
    with pytest.raises(ValueError, match=r"algebraic variables \['z'\]"):
        export_fmu(b.build(), tmp_path / "x.fmu")
    assert list(tmp_path.iterdir()) == []


def test_powertrain_fmu_matches_simulate_over_20_s(tmp_path):
    from cvt_casadi.powertrain import Powertrain

    model = Powertrain(presets.passenger_car()).model
    path = export_fmu(model, tmp_path / "powertrain.fmu", name="powertrain")
    inputs = {"throttle": 0.3, "primary_pressure_command": 10e5,
              "secondary_pressure_command": 20e5}
    fmu = _run_fmu(path, 20.0, inputs, model.names("state"))
    ref = simulate(model, fmu["time"], inputs)
    assert ref["vehicle_speed"][-1] > 10.0  # the car drives off (to 14 m/s)
    for s in model.states:
        err = np.max(np.abs(fmu[s.name] - ref[s.name])) / s.nominal
        assert err < 1e-5, (s.name, err)
