"""Differentiable drive cycles (controllers.cycle_design): KPI gradients of the closed loop
vs central finite differences, the 0-100 time's gradient, symbolic settings, design checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import cycle_design as cd
from controllers.closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle
from controllers.kpi import cycle_kpis
from cvt_casadi import cycles, simulate
from cvt_casadi.components.engine import fuel_consumption_l_per_100km
from cvt_casadi.model import ModelError
from cvt_casadi.powertrain import Powertrain
from cvt_casadi.presets import passenger_car
from cvt_casadi.sensitivity import SensitivityAnalysis
from cvt_casadi.units import KMH

CAR = passenger_car()
#: the first minute of the WLTC: launch, lock-up engagement (one event), braking
PIECE = cycles.load("wltc_class3b").slice(0.0, 60.0)
#: sensitivities and the finite differences use tight tolerances, the FD step is 1e-5 of
#: each parameter's value (the KPIs curve strongly: 1e-3 gives errors of some 10 %)
TOL = 1e-10
FD_TOL = 1e-12
FD_STEP = 1e-5


@pytest.fixture(scope="module")
def design():
    model, _ = cd.design_model(cd.KPI_PARAMETERS)
    return model, SensitivityAnalysis(model, cd.KPI_PARAMETERS, rtol=TOL, atol=TOL)


def _kpis(model, values):
    """KPIs of a plain simulation of the design model (for the finite differences)."""
    res = simulate(model, cd.cycle_grid(PIECE), cd.reference_inputs(PIECE), params=values,
                   rtol=FD_TOL, atol=FD_TOL)
    fuel, distance = res.final("fuel_mass"), res.final("distance")
    return np.array([fuel_consumption_l_per_100km(fuel, distance, CAR.engine),
                     res.final("slip_energy") / 1e3,
                     math.sqrt(res.final("speed_error_square_integral") / 60.0) / KMH])


def kpi_relative_errors(model, analysis):
    """Sensitivity vs central-difference gradients of the three KPIs (rows: fuel L/100 km,
    slip energy, speed-error RMS; columns: :data:`~controllers.cycle_design.KPI_PARAMETERS`).

    ``python -c "from tests.test_cycle_design import report; report()"`` prints them.
    """
    out = cd.cycle_kpi_sensitivities(analysis, PIECE)
    names = ("fuel_l_per_100km", "slip_energy_kj", "speed_error_rms_kmh")
    jac = np.array([[out["gradients"][k][p] for p in cd.KPI_PARAMETERS] for k in names])
    fd = np.zeros_like(jac)
    for j, p in enumerate(cd.KPI_PARAMETERS):
        value = model.signal(p).value
        h = FD_STEP * abs(value)
        fd[:, j] = (_kpis(model, {p: value + h}) - _kpis(model, {p: value - h})) / (2 * h)
    return out, jac, fd, np.abs(jac - fd) / np.abs(fd)


def report():
    """Print the gradients and their relative errors (not a test)."""
    model, _ = cd.design_model(cd.KPI_PARAMETERS)
    analysis = SensitivityAnalysis(model, cd.KPI_PARAMETERS, rtol=TOL, atol=TOL)
    _, jac, fd, relative = kpi_relative_errors(model, analysis)
    np.set_printoptions(precision=4, linewidth=120)
    print("parameters:", cd.KPI_PARAMETERS)
    print("sensitivities:\n", jac, "\ncentral differences:\n", fd)
    print("relative errors:\n", relative, "\nmax:", relative.max())


def test_kpi_gradients_match_central_differences(design):
    model, analysis = design
    out, _, _, relative = kpi_relative_errors(model, analysis)
    assert np.max(relative) < 1e-4, relative
    assert out["kpis"]["fuel_l_per_100km"] == pytest.approx(_kpis(model, {})[0], rel=1e-7)
    # physics signs: a heavier car burns more fuel, a larger safety factor clamps harder
    # (less slip)
    assert out["gradients"]["fuel_l_per_100km"]["vehicle.mass"] > 0
    assert out["gradients"]["slip_energy_kj"]["clamping.safety_factor"] < 0


def test_differentiable_kpis_equal_the_library_kpis(design):
    """The design model's integral KPIs are the ones run_cycle / cycle_kpis report."""
    _, analysis = design
    out = cd.cycle_kpi_sensitivities(analysis, PIECE)["kpis"]
    powertrain = Powertrain(CAR)
    res = run_cycle(powertrain, PIECE, model=closed_loop_with_kpis(powertrain), rtol=1e-8,
                    atol=1e-8)
    ref = cycle_kpis(res, CAR.engine)
    assert out["fuel_l_per_100km"] == pytest.approx(ref["fuel_l_per_100km"], rel=1e-5)
    assert out["slip_energy_kj"] == pytest.approx(ref["slip_energy_kj"], rel=1e-5)
    # continuous RMS vs the RMS over the 1 s samples
    assert out["speed_error_rms_kmh"] == pytest.approx(ref["speed_error_rms_kmh"], rel=0.05)


def test_zero_to_hundred_gradient_matches_central_differences():
    names = ("driveline.final_drive_ratio",)
    model, _ = cd.design_model(names)
    analysis = SensitivityAnalysis(model, names, rtol=TOL, atol=TOL)
    out = cd.zero_to_hundred(analysis)
    i0 = CAR.driveline.final_drive_ratio
    h = 1e-4 * i0
    up = cd.zero_to_hundred(analysis, {names[0]: i0 + h})["time"]
    down = cd.zero_to_hundred(analysis, {names[0]: i0 - h})["time"]
    fd = (up - down) / (2 * h)
    assert out["gradient"][names[0]] == pytest.approx(fd, rel=1e-4)
    assert out["gradient"][names[0]] < 0  # a shorter gearing accelerates faster
    assert 11.0 < out["time"] < 19.0  # tests/test_powertrain.py's band for this car


def test_symbolic_settings_keep_the_default_behaviour():
    """Symbolic settings at their default values simulate like numeric settings (to the
    integration tolerance: the expression graphs differ, so the steps do)."""
    powertrain = Powertrain(CAR)
    piece = PIECE.slice(0.0, 20.0)
    tol = {"rtol": 1e-10, "atol": 1e-10}
    numeric = run_cycle(powertrain, piece, model=closed_loop_with_kpis(powertrain), **tol)
    symbolic = closed_loop_with_kpis(powertrain, BaselineSettings(
        symbolic=("clamping.safety_factor", "strategy.power_margin")))
    assert symbolic.names("parameter") == ["strategy.power_margin", "clamping.safety_factor"]
    res = run_cycle(powertrain, piece, model=symbolic, **tol)
    for name in ("fuel_mass", "slip_energy", "vehicle_speed", "secondary_force"):
        np.testing.assert_allclose(res[name], numeric[name], rtol=1e-7,
                                   atol=1e-7 * np.max(np.abs(numeric[name])))
    with pytest.raises(ValueError, match=r"'driver.kp' is not allowed: write '<set>.<field>' "
                                         r"with a set in \['strategy', 'clamping', 'engine'"):
        BaselineSettings(symbolic=("driver.kp",))
    with pytest.raises(ValueError, match=r"plant parameters \['vehicle.mass'\] that the "
                                         r"Powertrain does not hold symbolic"):
        closed_loop_with_kpis(powertrain, BaselineSettings(symbolic=("vehicle.mass",)))
    with pytest.raises(ModelError, match=r"'margin' is not a numeric field of "
                                         r"StrategySettings; valid fields: \["):
        closed_loop_with_kpis(powertrain, BaselineSettings(symbolic=("strategy.margin",)))


def test_numeric_design_and_bounds_are_checked():
    car, settings = cd.numeric_design({"driveline.final_drive_ratio": 4.5,
                                       "strategy.power_margin": 1.3})
    assert car.driveline.final_drive_ratio == 4.5 and settings.strategy.power_margin == 1.3
    with pytest.raises(ValueError, match=r"'gearbox\.ratio' is not allowed"):
        cd.numeric_design({"gearbox.ratio": 1.0})
    with pytest.raises(ValueError, match="must be finite with low < high"):
        cd.optimise_design(PIECE, bounds={"driveline.final_drive_ratio": (5.0, 4.0, "x")})
    for name, (low, high, reason) in cd.DESIGN_BOUNDS.items():
        assert low < high and reason
        assert name in {"driveline.final_drive_ratio", "strategy.min_engine_speed",
                        "strategy.power_margin"}
