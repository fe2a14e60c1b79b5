"""Belt closure of the transient variator (components/variator_belt.py): power balance,
rigid-belt kinematics, convergence in the wrap grid and the tolerance, forces, the creep
shift and its direction, distributions, guards and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import cvt_casadi as cc
from cvt_casadi import presets
from cvt_casadi.components import variator_belt as vb
from cvt_casadi.components.variator_transient import MODES, transient_variator_model

THESIS = presets.bhate2009()
PUSH = presets.push_belt_transient()
PRESETS = {"thesis": THESIS, "push_belt": PUSH}
T_END, STEP = 0.1, 1e-3
_RUNS: dict = {}


def _run(preset_name, mode="secondary_force", rtol=1e-6, params=None, **inputs):
    key = (preset_name, mode, rtol, repr(params), repr(sorted(inputs.items())))
    if key not in _RUNS:
        preset = PRESETS[preset_name]
        model = transient_variator_model(params or preset.variator, preset.case, mode)
        t = np.linspace(0.0, T_END, round(T_END / STEP) + 1)
        _RUNS[key] = cc.simulate(model, t, inputs=inputs, rtol=rtol, atol=rtol)
    return _RUNS[key]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_power_balance_closes_to_one_percent_of_the_input(preset, mode):
    # input + actuator = output + dissipated + d(kinetic energy)/dt, at every output point
    res = _run(preset, mode)
    assert res.status == "completed" and res.t[-1] == pytest.approx(T_END)
    supplied = res["input_power"] + res["actuator_power"]
    assert np.all(supplied > 1e3)
    relative = np.abs(res["power_balance_residual"]) / supplied
    assert relative.max() < 1e-2
    # the balance is not trivially satisfied: friction dissipates, the inertias take power
    assert np.all(res["dissipated_power"] > 0.0)
    assert np.max(np.abs(res["kinetic_energy_rate"])) > 1e2


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_the_belt_transmits_like_a_rigid_belt_with_small_slip(preset):
    res = _run(preset)
    # speed ratio = geometric ratio up to the slips (|u| < 3 %)
    kinematic = res["speed_ratio"] / res["ratio"]
    assert np.max(np.abs(kinematic - 1.0)) < 0.03
    # belt momentum: the friction forces of the two pulleys differ by the belt's m dV/dt,
    # with dV/dt from differences of the belt speed (an independent check of the balance)
    pull_1 = -res["primary_friction_torque"] / res["primary_radius"]
    pull_2 = res["secondary_friction_torque"] / res["secondary_radius"]
    p = PRESETS[preset].variator
    mass = (p.band_mass_per_length + p.element_mass_per_length) * res["belt_length"]
    accel = np.gradient(res["belt_speed"], res.t)
    assert np.max(np.abs(pull_1 - pull_2 - mass * accel)[1:-1]) < 1e-2 * np.max(pull_1)
    # the load hardly matters for the pulley speeds only if the belt does not couple them:
    # here the rigid-belt balance accelerates w2 by > 1000 rpm in 0.1 s (T_in >> T_load / i)
    assert (res["secondary_speed"][-1] - res["secondary_speed"][0]) * 30 / np.pi > 1000.0


def test_load_torque_changes_the_acceleration_as_a_rigid_belt_predicts():
    base, loaded = _run("push_belt"), _run("push_belt", load_torque=150.0)
    gain = base["secondary_speed"][-1] - loaded["secondary_speed"][-1]
    # rigid belt: d(w2)/dt = (i T_in - T_load) / (J2 + i^2 J1 + m R2^2); 50 N m more load
    i = 0.5 * (base["ratio"][0] + base["ratio"][-1])
    r2 = 0.5 * (base["secondary_radius"][0] + base["secondary_radius"][-1])
    p = PUSH.variator
    mass = (p.band_mass_per_length + p.element_mass_per_length) * base["belt_length"][0]
    inertia = p.secondary_inertia + i * i * p.primary_inertia + mass * r2 * r2
    expected = 50.0 / inertia * T_END
    assert gain == pytest.approx(expected, rel=0.1)


def test_convergence_in_the_wrap_nodes():
    finals = {}
    for n in (8, 16, 32, 64):
        res = _run("push_belt", rtol=1e-9, params=PUSH.variator.replace(wrap_nodes=n))
        finals[n] = np.array([res.final("ratio"), res.final("secondary_speed"),
                              res.final("primary_friction_torque")])
    errors = [np.max(np.abs(finals[n] / finals[64] - 1.0)) for n in (8, 16, 32)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] < 3e-4  # second order: about / 4 per doubling
    assert errors[0] / errors[1] > 2.5 and errors[1] / errors[2] > 2.5


def test_convergence_in_the_tolerance():
    coarse, fine = _run("push_belt", rtol=1e-6), _run("push_belt", rtol=1e-9)
    for name in ("primary_radius", "secondary_radius", "primary_speed", "secondary_speed",
                 "belt_speed"):
        rel = np.max(np.abs(coarse[name] - fine[name])) / np.max(np.abs(fine[name]))
        assert rel < 1e-4, name


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_forces_are_positive_and_in_the_push_belt_band(preset):
    res = _run(preset)
    for side in ("primary", "secondary"):
        assert np.all(res[f"{side}_force"] > 0.0)
        assert np.all(res[f"{side}_min_pressure"] > 0.0)  # flank contact all along the wraps
    ratio = res["primary_force"] / res["secondary_force"]
    if preset == "push_belt":  # thrust ratio Fp / Fs measured on push belts: about 0.7-1.6
        assert np.all((ratio > 0.7) & (ratio < 1.6))


def test_more_primary_force_upshifts_less_downshifts():
    start = vb.initial_conditions(PUSH.variator, PUSH.case, "forces")
    base = start["primary_force"]
    up = _run("push_belt", "forces", primary_force_command=1.2 * base)
    down = _run("push_belt", "forces", primary_force_command=0.8 * base)
    hold = _run("push_belt", "forces")
    assert up.final("ratio") < hold.final("ratio") < down.final("ratio")
    # creep: the shift speed follows the pulley speed and the force imbalance (seed 003)
    assert np.all(up["primary_radial_speed"][30:] > 0.0)  # after three actuator lags


def test_creep_speed_scales_with_the_pulley_deformation():
    speeds = []
    for delta in (0.5e-3, 1e-3, 2e-3):
        res = _run("push_belt", params=PUSH.variator.replace(deformation_amplitude=delta))
        speeds.append(abs(res["primary_radial_speed"][50]))
    assert speeds[0] < speeds[1] < speeds[2]
    assert speeds[2] / speeds[0] > 2.0


def test_wrap_profiles_match_the_outputs():
    res = _run("push_belt")
    k = 50
    start = vb.initial_conditions(PUSH.variator, PUSH.case)
    names = transient_variator_model(PUSH.variator, PUSH.case).names("state")
    state = {n: float(res[n][k]) for n in names}
    inputs = {"input_torque": PUSH.case.input_torque, "load_torque": PUSH.case.load_torque,
              "primary_speed": state["primary_speed"],
              "primary_force": start["primary_force"],
              "secondary_force": state["secondary_actuator_force"]}
    prof = vb.wrap_profiles(PUSH.variator, "secondary_force", state, inputs)
    for side in ("primary", "secondary"):
        wrap = prof[side]
        assert wrap["pull"][0] == pytest.approx(float(res[f"{side}_entry_pull"][k]), rel=1e-9)
        assert wrap["pull"][-1] == pytest.approx(float(res[f"{side}_exit_pull"][k]), rel=1e-9)
        assert np.all(wrap["compression"] >= -1e-6) and np.all(wrap["pressure"] > 0.0)
        assert wrap["theta"][-1] == pytest.approx(float(res[f"{side}_wrap_angle"][k]))
        # torque = R * integral of the tangential friction on the pulley (trapezoid vs the
        # exponential rule of the pull: second-order close)
        radius = float(res[f"{side}_radius"][k])
        friction = np.trapezoid(-wrap["friction"], wrap["theta"]) * radius
        torque = float(res[f"{side}_friction_torque"][k])
        assert friction == pytest.approx(torque, rel=0.05, abs=2.0)


def test_guard_stops_a_run_that_cannot_carry_the_torque():
    preset = PUSH
    model = transient_variator_model(preset.variator, preset.case)
    res = cc.simulate(model, np.linspace(0.0, 0.05, 51),
                      inputs={"secondary_force_command": 2e3}, rtol=1e-6, atol=1e-6,
                      x0={k: v for k, v in vb.initial_conditions(
                          preset.variator, preset.case.replace(secondary_force=2e3),
                          settled=False).items() if k in model.names("state")})
    assert res.status.startswith("terminated by event")
    assert "gross_slip" in res.events[-1]["name"] or "contact" in res.events[-1]["name"]


def test_settled_start_is_on_the_slow_manifold():
    settled = _run("push_belt")
    model = transient_variator_model(PUSH.variator, PUSH.case)
    raw = cc.simulate(model, settled.t[:3], rtol=1e-6, atol=1e-6,
                      x0={k: v for k, v in vb.initial_conditions(
                          PUSH.variator, PUSH.case, settled=False).items()
                          if k in model.names("state")})
    # from the case's state the slips jump within microseconds; settled, they drift slowly
    for side in ("primary", "secondary"):
        name = f"{side}_tangential_slip"
        jump = abs(raw[name][1] - raw[name][0])
        drift = abs(settled[name][1] - settled[name][0])
        assert drift < 5e-4 and drift < jump / 10.0


def test_bad_input_raises_before_solving():
    with pytest.raises(ValueError, match="mode"):
        vb.initial_conditions(PUSH.variator, PUSH.case, "sideways")
    with pytest.raises(ValueError, match="primary_radius"):
        vb.belt_variator_model(PUSH.variator, PUSH.case.replace(primary_radius=0.012))
    with pytest.raises(ValueError, match="deformation_amplitude"):
        PUSH.variator.replace(deformation_amplitude=-1e-3)


def test_operating_regime_of_the_belt_closure():
    # the smallest constant Fz2 that carries the load (capacity ~ mu Fz2): more load torque
    # needs more clamping force; below the band the belt slips
    reg = cc.operating_regime(PUSH.variator, PUSH.case, [200.0], [50.0, 150.0],
                              force_range=(5e3, 2e5), n_scan=3, rel_tol=0.2,
                              executor="serial")
    assert reg.failed == ()
    assert reg.transmits.all()
    assert reg.min_force[0, 1] > reg.min_force[0, 0] > 5e3
    below = cc.regime.run_constant_force(PUSH.variator, PUSH.case, 0.7 * reg.min_force[0, 1],
                                         200.0, 150.0)
    assert not below["transmits"] and "slip" in below["status"]
