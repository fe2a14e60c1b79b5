"""Transient belt-element variator (seed 000, repaired): invariants, convergence, bounds,
quasi-static limit, modes, operating regime and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import cvt_casadi as cc
from cvt_casadi import geometry, presets
from cvt_casadi.components import variator_transient as vt
from cvt_casadi.components.variator_transient import transient_variator_model

THESIS = presets.bhate2009()
PUSH = presets.push_belt_transient()


def _run(preset, mode="secondary_force", t_end=0.1, step=2e-4, rtol=1e-6, **inputs):
    model = transient_variator_model(preset.variator, preset.case, mode,
                                     closure="tracked_element")
    t = np.linspace(0.0, t_end, round(t_end / step) + 1)
    return model, cc.simulate(model, t, inputs=inputs, rtol=rtol, atol=rtol)


@pytest.mark.parametrize("mode", vt.MODES)
def test_belt_length_and_belt_speeds_are_conserved(mode):
    _, res = _run(PUSH, mode, t_end=0.1, rtol=1e-10)
    assert res.status == "completed"
    assert any(e["name"].endswith("_exit") for e in res.events)  # resets happened
    length = res["belt_length"]
    assert np.max(np.abs(length - length[0])) < 1e-9
    length_0 = geometry.belt_length(PUSH.case.primary_radius, PUSH.case.secondary_radius,
                                    PUSH.variator.center_distance)
    assert length[0] == pytest.approx(length_0, abs=1e-15)
    # seed 000 eq. 14 makes r v w an invariant on each pulley (v_dot is defined that way)
    for side in ("primary", "secondary"):
        speed = res[f"{side}_belt_speed"]
        assert np.max(np.abs(speed - speed[0])) < 1e-6 * speed[0]


def test_tolerance_convergence_of_radii_speeds_and_event_times():
    _, coarse = _run(PUSH, "secondary_force", t_end=0.1, rtol=1e-6)
    _, fine = _run(PUSH, "secondary_force", t_end=0.1, rtol=1e-9)
    for name in ("primary_radius", "secondary_radius", "primary_speed", "secondary_speed"):
        rel = np.max(np.abs(coarse[name] - fine[name])) / np.max(np.abs(fine[name]))
        assert rel < 1e-3, name
    assert [e["name"] for e in coarse.events] == [e["name"] for e in fine.events]
    gaps = [abs(a["time"] - b["time"]) for a, b in zip(coarse.events, fine.events, strict=True)]
    assert max(gaps) < 1e-5


def test_long_run_through_the_forced_steady_state_stays_bounded():
    # a large constant driven force downshifts to the driver radius limit (forced steady
    # state) within ~50 ms; the run then continues for more than half a second
    _, res = _run(PUSH, "secondary_force", t_end=0.6, step=5e-4,
                  secondary_force_command=2e5)
    assert res.status == "completed"
    limits = [e for e in res.events if "radius" in e["name"]]
    assert limits and limits[0]["name"] == "primary_radius_min" and limits[0]["time"] < 0.1
    locked = res["forced_steady_state"] > 0.5
    assert locked[-1] and np.ptp(res["primary_radius"][locked]) < 1e-12
    assert res.final("primary_radius") == pytest.approx(1.1 * PUSH.variator.min_radius,
                                                       rel=1e-6)
    after = res.t > limits[0]["time"] + 0.05
    for name in ("primary_band_tension", "secondary_band_tension",
                 "primary_element_compression", "secondary_element_compression"):
        values = res[name]
        assert np.all(np.isfinite(values)) and np.all(values > -1.0)
        assert np.max(values) < 1e5  # below 100 kN: band packs and elements, not MN
        late, early = values[res.t > 0.45], values[after & (res.t < 0.3)]
        assert np.max(late) < 2.0 * np.max(early) + 1e3  # no growth from cycle to cycle
    assert np.max(np.abs(res["primary_force"])) < 1e6
    assert np.max(np.abs(res["secondary_radial_speed"])) < 2.0  # m/s, bounded by the sheave
    for name in ("primary_speed", "secondary_speed"):
        assert 1.0 < np.min(res[name]) and np.max(res[name]) < 2000.0


def _quasi_static_rate(res, k, params):
    """Root of the driven radial balance (no radial inertia, no sheave mass) at sample k."""
    r1, r2 = res["primary_radius"][k], res["secondary_radius"][k]
    v2, w2 = res["secondary_slip_parameter"][k], res["secondary_speed"][k]
    t2, q2 = res["secondary_band_tension"][k], res["secondary_element_compression"][k]
    force = res["secondary_actuator_force"][k]
    _, alpha2 = geometry.wrap_angles(r1, r2, params.center_distance)
    stroke = 2.0 * math.tan(params.sheave_half_angle)

    def balance(r2dot):
        s2 = vt.pulley_state(r2, r2dot, v2, w2, params)
        dn2 = (force - params.sheave_damping * stroke * r2dot) / (alpha2 * s2.axial_factor)
        return vt.radial_residual(t2, q2, dn2, s2, r2dot, params)

    return brentq(balance, -5.0, 5.0, xtol=1e-12)


def test_small_sheave_mass_and_radial_inertia_recover_the_quasi_static_balance():
    params = PUSH.variator.replace(sheave_mass=1.5e-3, radial_inertia_factor=1e-3)
    model = transient_variator_model(params, PUSH.case, "secondary_force",
                                     closure="tracked_element")
    res = cc.simulate(model, np.linspace(0.0, 0.02, 41), rtol=1e-9, atol=1e-9)
    assert res.status == "completed"
    checked = 0
    for k in range(4, 41, 4):
        root = _quasi_static_rate(res, k, params)
        assert res["secondary_radial_speed"][k] == pytest.approx(root, rel=1e-4, abs=1e-7)
        checked += 1
    assert checked == 10


@pytest.mark.parametrize("mode", vt.MODES)
def test_thesis_default_case_runs_in_every_mode(mode):
    _, res = _run(THESIS, mode, t_end=0.1)
    assert res.status == "completed" and res.t[-1] == pytest.approx(0.1)
    for name in ("primary_radius", "secondary_radius", "primary_force", "secondary_force",
                 "primary_band_tension", "secondary_element_compression"):
        assert np.all(np.isfinite(res[name]))
    assert {"primary_exit", "secondary_exit"} <= {e["name"] for e in res.events}


@pytest.mark.parametrize(("mode", "sides"), [("secondary_force", ("secondary",)),
                                           ("forces", ("primary", "secondary"))])
def test_applied_axial_force_reaches_the_sheave(mode, sides):
    # where an axial force is prescribed, the force on the sheave (output <side>_force) is the
    # actuator force (state <side>_actuator_force): sheave inertia and damping only shift the
    # share between them and the belt's normal force
    _, res = _run(PUSH, mode, t_end=0.05, step=5e-4, rtol=1e-8)
    for side in sides:
        applied = res[f"{side}_actuator_force"]
        assert np.max(np.abs(res[f"{side}_force"] - applied)) < 1e-9 * np.max(np.abs(applied))


def test_every_signal_is_in_the_vocabulary_with_its_unit():
    from cvt_casadi import signals

    for mode in vt.MODES:
        model = transient_variator_model(PUSH.variator, PUSH.case, mode,
                                         closure="tracked_element")
        for sig in model.signals.values():
            assert sig.unit == signals.spec(sig.name).unit, sig.name
        assert not any(n.startswith(("driver_", "driven_")) for n in model.signals)
        assert not any(e.startswith(("driver_", "driven_")) for e in model.names_of_events)


def test_guards_end_runs_with_a_clear_status():
    # the thesis wedge (sin(beta) - mu cos(beta) = 0.017) loses flank contact in mode B
    _, res = _run(THESIS, "secondary_force", t_end=0.3, step=5e-4)
    assert res.status.startswith("terminated")
    assert res.termination["terminal"] and res.t[-1] < 0.3
    # too little clamping: contact is lost and the run stops at the guard
    _, res = _run(PUSH, "secondary_force", t_end=0.6, step=5e-4, secondary_force_command=5e3)
    assert "contact_lost" in res.status or "guard" in res.status


def test_more_driver_force_upshifts_in_force_input_mode():
    ratios = [_run(PUSH, "forces", t_end=0.3, step=5e-4,
                   primary_force_command=f)[1].final("ratio")
              for f in (2e4, 5e4, 8e4)]
    assert ratios[0] > ratios[1] > ratios[2]


def test_operating_regime_small_grid():
    reg = cc.operating_regime(THESIS.variator, THESIS.case, [100.0, 200.0], [100.0],
                              executor="serial", closure="tracked_element")
    assert reg.failed == ()
    # T_in = 200 N m transmits for a finite band of Fz2; at 100 N m no force in range does
    assert reg.transmits[1, 0] and not reg.transmits[0, 0]
    assert 0 < reg.min_force[1, 0] < reg.max_force[1, 0] < math.inf
    assert np.isnan(reg.min_force[0, 0]) and np.isnan(reg.max_force[0, 0])
    point = reg.sweep.points[1].value
    inside = cc.regime.run_constant_force(THESIS.variator, THESIS.case,
                                          1.2 * reg.min_force[1, 0], 200.0, 100.0,
                                          closure="tracked_element")
    outside = cc.regime.run_constant_force(THESIS.variator, THESIS.case,
                                           0.8 * reg.min_force[1, 0], 200.0, 100.0,
                                           closure="tracked_element")
    assert inside["transmits"] and not outside["transmits"]
    assert point["runs"] > len(point["scan_forces"])  # bisection ran
    fig = reg.plot()
    assert len(fig.axes) == 1


def test_ratio_families():
    forces = [2e4, 1e5]
    rows = cc.ratio_family(PUSH.variator, PUSH.case, secondary_forces=forces,
                           executor="serial", closure="tracked_element")
    assert [r["secondary_force"] for r in rows] == forces
    assert rows[1]["final_ratio"] > rows[0]["final_ratio"]  # more Fz2: lower gear
    rows = cc.ratio_family(PUSH.variator, PUSH.case, load_torques=[50.0, 100.0],
                           executor="serial", closure="tracked_element")
    assert all(np.isfinite(r["final_ratio"]) for r in rows)
    with pytest.raises(ValueError, match="exactly one"):
        cc.ratio_family(PUSH.variator, PUSH.case)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: transient_variator_model(PUSH.variator, PUSH.case, "sideways"), "mode"),
        (lambda: transient_variator_model(PUSH.variator, PUSH.case, "driven_force"),
         "renamed to 'secondary_force'"),
        (lambda: transient_variator_model(
            PUSH.variator, PUSH.case.replace(primary_radius=0.012)), "primary_radius"),
        (lambda: transient_variator_model(
            PUSH.variator, PUSH.case.replace(secondary_radius=0.16)), "secondary_radius"),
        (lambda: PUSH.case.replace(secondary_force=-1.0), "secondary_force"),
        (lambda: PUSH.variator.replace(primary_inertia=0.0), "primary_inertia"),
        (lambda: PUSH.variator.replace(sheave_mass=-1.0), "sheave_mass"),
        (lambda: transient_variator_model(
            THESIS.variator.replace(pulley_friction_coefficient=0.3), THESIS.case),
         "self-locks"),
        (lambda: cc.operating_regime(PUSH.variator, PUSH.case, [], [1.0]), "input_torques"),
        (lambda: cc.operating_regime(PUSH.variator, PUSH.case, [1.0], [1.0],
                                     force_range=(5.0, 1.0)), "force_range"),
        (lambda: transient_variator_model(PUSH.variator, PUSH.case, closure="rigid"),
         "closure"),
        (lambda: PUSH.variator.replace(wrap_nodes=7.5), "wrap_nodes"),
    ],
)
def test_bad_input_raises_value_error(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_negative_force_command_is_rejected_before_solving():
    model = transient_variator_model(PUSH.variator, PUSH.case, "secondary_force",
                                     closure="tracked_element")
    with pytest.raises(ValueError, match="secondary_force_command"):
        cc.simulate(model, [0.0, 0.01], inputs={"secondary_force_command": -5.0})
