"""Control-oriented variator: power balance, equilibrium, shift direction, slip, macro-slip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import loaded_variator
from hypothesis import given, settings
from hypothesis import strategies as st

from cvt_casadi import ModelBuilder, TimeSeries, compose, presets, simulate
from cvt_casadi.components import variator as var
from cvt_casadi.components.variator import variator_model


def _energy_meter():
    """Integrates input, output, slip and torque-loss power into energies."""
    b = ModelBuilder("meter")
    for name in ("input", "output", "slip", "torque_loss"):
        b.state(f"{name}_energy", "J", nominal=1e4)
        b.ode(f"{name}_energy", b.input(f"{name}_power_in", "W", nominal=3e4))
    return b.build()


def test_power_balance_closes_along_a_simulation(variator, car_variator_params):
    """E_kin(t) - E_kin(0) = int (P_in - P_out - P_slip - P_loss) dt, residual < 1e-6."""
    plant = loaded_variator(variator, coefficient=0.15, hold_ratio=False)
    model = compose("balance", [plant, _energy_meter()],
                    {"input_power_in": "input_power", "output_power_in": "output_power",
                     "slip_power_in": "variator_slip_loss",
                     "torque_loss_power_in": "variator_torque_loss"})
    t = np.linspace(0.0, 6.0, 301)
    inputs = {"input_torque": TimeSeries([0, 1, 2, 6], [20.0, 20.0, 130.0, 130.0]),
              "secondary_force": TimeSeries([0, 3, 4], [1.5e4, 1.5e4, 8e3]),
              "primary_force": TimeSeries([0, 2, 5], [1.5e4, 1.7e4, 1.2e4])}
    res = simulate(model, t, inputs=inputs, rtol=1e-11, atol=1e-11)
    assert np.max(res["variator_slip"]) > 0.01  # the run reaches macro-slip...
    assert np.ptp(res["ratio"]) > 0.3  # ...and shifts
    # the torque losses are a few per cent of the input (not negligible in the balance)
    assert 0.01 < res.final("torque_loss_energy") / res.final("input_energy") < 0.2
    stored = res["kinetic_energy"] - res["kinetic_energy"][0]
    supplied = (res["input_energy"] - res["output_energy"] - res["slip_energy"]
                - res["torque_loss_energy"])
    residual = np.max(np.abs(stored - supplied)) / np.max(np.abs(res["input_energy"]))
    assert residual < 1e-6
    # pointwise: P_in - P_out - P_slip = dE_kin/dt from the model's own derivatives
    for k in range(0, t.size, 30):
        ev = plant.evaluate(x={n: res[n][k] for n in plant.names("state")},
                            u={n: res[n][k] for n in plant.names("input")})
        params = car_variator_params
        d_ekin = (params.primary_inertia * res["primary_speed"][k] * ev["dprimary_speed/dt"]
                  + params.secondary_inertia * res["secondary_speed"][k]
                  * ev["dsecondary_speed/dt"])
        balance = (ev["input_power"] - ev["output_power"] - ev["variator_slip_loss"]
                   - ev["variator_torque_loss"] - d_ekin)
        assert abs(balance) < 1e-9 * max(1.0, abs(ev["input_power"]))
        # the variator's own shaft powers differ by exactly its losses
        internal = (ev["variator_input_power"] - ev["variator_output_power"]
                    - ev["variator_slip_loss"] - ev["variator_torque_loss"])
        assert abs(internal) < 1e-9 * max(1.0, abs(ev["input_power"]))


def test_zero_force_offset_holds_the_ratio(car_variator_params):
    """F_p = kappa(i, tau) F_s: the ratio stays put under load (both shift laws)."""
    for law in ("ide", "cmm_creep"):
        params = car_variator_params.replace(shift_law=law)
        for ratio in (0.6, 1.0, 2.0):
            model = loaded_variator(variator_model(params, initial_ratio=ratio,
                                                   initial_speed=250.0),
                                    coefficient=0.3 * ratio, hold_ratio=True)
            res = simulate(model, np.linspace(0, 3, 31),
                           inputs={"input_torque": 60.0, "secondary_force": 1.4e4},
                           rtol=1e-10, atol=1e-10)
            assert np.max(np.abs(res["ratio"] - ratio)) < 1e-9
            assert abs(res.final("thrust_ratio") - 1.0) > 1e-3 or ratio == 1.0


@pytest.mark.parametrize("law", ["ide", "cmm_creep"])
def test_more_primary_force_upshifts_less_downshifts(law, car_variator_params):
    params = car_variator_params.replace(shift_law=law)
    model = loaded_variator(variator_model(params, initial_ratio=1.2, initial_speed=250.0),
                            coefficient=0.25, hold_ratio=False)
    t = np.linspace(0.0, 0.3, 31)
    base = {"input_torque": 50.0, "secondary_force": 1.2e4}
    ratios = {}
    for offset in (-2000.0, 0.0, 2000.0):
        # start each run from the equilibrium force of the initial state
        f_eq = model.evaluate(u={"input_torque": 50.0, "secondary_force": 1.2e4,
                                 "primary_force": 1.2e4})["equilibrium_primary_force"]
        res = simulate(model, t, inputs={**base, "primary_force": f_eq + offset},
                       rtol=1e-9, atol=1e-9)
        ratios[offset] = res.final("ratio")
    assert ratios[2000.0] < ratios[0.0] - 0.01  # upshift: ratio falls
    assert ratios[-2000.0] > ratios[0.0] + 0.01  # downshift: ratio rises


def test_shift_speed_magnitude_matches_the_design_brief(car_variator_params):
    """About 1 ratio/s at w_p = 300 rad/s for 3 kN of force offset (DESIGN.md section 4): the
    fitted Ide gain is set to it; the derived CMM creep law gives the same order."""
    fit = car_variator_params.replace(shift_law="ide")
    assert var.shift_rate(1.0, 300.0, 1.3e4, 1.0e4, 0.0, fit) == pytest.approx(-1.0, rel=0.02)
    cmm = car_variator_params.replace(shift_law="cmm")
    assert -3.0 < var.shift_rate(1.0, 300.0, 1.3e4, 1.0e4, 0.0, cmm) < -0.3


def _steady_slip(variator, torque, secondary_force):
    model = loaded_variator(variator, coefficient=torque / 250.0, hold_ratio=True)
    res = simulate(model, np.linspace(0.0, 10.0, 5),
                   inputs={"input_torque": torque, "secondary_force": secondary_force},
                   x0={"primary_speed": 250.0, "secondary_speed": 250.0}, rtol=1e-10,
                   atol=1e-10)
    ev = model.evaluate(x={n: res[n][-1] for n in model.names("state")},
                        u={"input_torque": torque, "secondary_force": secondary_force})
    assert abs(ev["dprimary_speed/dt"]) < 1e-3  # steady
    return res.final("variator_slip")


def test_slip_rises_with_torque_and_falls_with_clamping_force(variator):
    slips_t = [_steady_slip(variator, tq, 1.2e4) for tq in (20.0, 50.0, 80.0)]
    assert 0 < slips_t[0] < slips_t[1] < slips_t[2]
    slips_f = [_steady_slip(variator, 50.0, f) for f in (8e3, 1.2e4, 2e4)]
    assert slips_f[0] > slips_f[1] > slips_f[2] > 0


def test_torque_above_capacity_gives_macro_slip_not_a_crash(variator, car_variator_params):
    cap = float(var.torque_capacity(1e4, 0.0547, car_variator_params))
    model = loaded_variator(variator, coefficient=0.2, hold_ratio=True)
    res = simulate(model, np.linspace(0.0, 2.0, 41),
                   inputs={"input_torque": 2.0 * cap, "secondary_force": 1e4})
    assert res.final("variator_slip") > 0.3
    assert np.all(np.isfinite(res["primary_speed"]))
    assert res.final("primary_speed") > 400.0  # engine side runs away, belt slips
    # the belt torque stays at the secondary's capacity (the traction peak is above mu)
    assert res.final("secondary_torque_ratio") < 1.2


def test_traction_curve_shape(car_variator_params):
    p = car_variator_params
    for ratio, peak, peak_slip in zip(p.traction_anchor_ratios, p.traction_peaks,
                                      p.traction_peak_slips, strict=True):
        nu = np.linspace(-0.2, 0.2, 40001)
        lam = var.traction_coefficient(nu, ratio, p)
        np.testing.assert_allclose(lam, -var.traction_coefficient(-nu, ratio, p), atol=1e-15)
        k = int(np.argmax(lam))
        assert lam[k] == pytest.approx(peak, rel=1e-6)
        assert nu[k] == pytest.approx(peak_slip, abs=2e-5)
        plateau = peak * math.sin(p.traction_shape * math.pi / 2)
        assert var.traction_coefficient(50.0, ratio, p) == pytest.approx(plateau, rel=1e-3)


@settings(max_examples=60, deadline=None)
@given(ratio=st.floats(0.45, 2.4), tau=st.floats(-1.5, 1.5))
def test_thrust_ratio_inverts_with_torque_direction(ratio, tau):
    from cvt_casadi import presets

    # a property of the fit kappa = i^(c tau) (the CMM relation is in test_variator_cmm.py)
    p = presets.passenger_car().variator.replace(shift_law="ide")
    k_pos, k_neg = var.thrust_ratio(ratio, tau, p), var.thrust_ratio(ratio, -tau, p)
    assert k_pos * k_neg == pytest.approx(1.0, rel=1e-12)
    assert (k_pos - 1.0) * (ratio - 1.0) * tau >= -1e-15  # rises in low, falls in OD


def test_end_stops_hold_the_ratio_inside_the_range(variator, car_variator_params):
    i_min, i_max = car_variator_params.ratio_limits
    model = loaded_variator(variator, coefficient=0.2, hold_ratio=False)
    up = simulate(model, np.linspace(0, 4, 81),
                  inputs={"input_torque": 30.0, "secondary_force": 1e4, "primary_force": 3e4})
    assert up.final("ratio") == pytest.approx(i_min, abs=0.02)
    assert np.min(up["ratio"]) > i_min - 0.005
    down = simulate(model, np.linspace(0, 4, 81),
                    inputs={"input_torque": 30.0, "secondary_force": 3e4, "primary_force": 5e3})
    assert down.final("ratio") == pytest.approx(i_max, abs=0.02)
    assert np.max(down["ratio"]) < i_max + 0.005


def test_symbolic_parameter_changes_results_without_rebuilding(car_variator_params):
    model = variator_model(car_variator_params, symbolic=("friction_coefficient",))
    assert model.names("parameter") == ["friction_coefficient"]
    a = model.evaluate(u={"secondary_force": 1e4})
    b = model.evaluate(u={"secondary_force": 1e4}, p={"friction_coefficient": 0.045})
    assert b["torque_capacity"] == pytest.approx(0.5 * a["torque_capacity"], rel=1e-12)
    with pytest.raises(ValueError, match="friction_coefficient"):
        model.evaluate(p={"friction_coefficient": 0.9})


def test_clamping_law_gives_the_safety_factor(car_variator_params):
    p = car_variator_params
    force = var.clamping_force_for_torque(100.0, 0.04, 1.3, p)
    capacity = var.torque_capacity(force, 0.04, p)
    assert capacity == pytest.approx(1.3 * 100.0, rel=1e-4)


def test_initial_ratio_outside_range_is_rejected(car_variator_params):
    with pytest.raises(ValueError, match="initial_ratio"):
        variator_model(car_variator_params, initial_ratio=3.0)


@settings(max_examples=60, deadline=None)
@given(ratio=st.floats(0.45, 2.4), fraction=st.floats(-0.95, 0.95))
def test_micro_slip_inverts_the_traction_curve_on_the_rising_branch(ratio, fraction):
    """``traction_coefficient(micro_slip(lambda)) = lambda`` for |lambda| < the peak, and the
    slip lies inside the peak slip (the rising branch)."""
    p = presets.passenger_car().variator
    peak, peak_slip = var.traction_peak(ratio, p)
    lam = fraction * peak
    nu = var.micro_slip(lam, ratio, p)
    assert abs(nu) < peak_slip
    assert var.traction_coefficient(nu, ratio, p) == pytest.approx(lam, rel=1e-9, abs=1e-12)
