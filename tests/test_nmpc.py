"""The ratio NMPC's robustness path and its OCP (the closed-loop tuning is not finished: see
CHANGELOG / issue 11)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.nmpc import RatioNMPC, RatioNMPCSettings, ratio_ocp, torque_ratio_window
from controllers.ratio_steps import dyno_car, run_ratio_steps
from cvt_casadi import presets

CAR = presets.passenger_car()


def test_a_forced_solver_failure_runs_the_fallback_path_and_the_loop_completes():
    car, start = dyno_car(CAR)
    ctrl = RatioNMPC(CAR, RatioNMPCSettings(max_iter=1, horizon=10))
    res = run_ratio_steps(car, start, ctrl, t_end=0.4, noise={}, delay_steps=1)
    n = ctrl.counters["steps"]
    assert n == 20 and ctrl.counters["failures"] == n
    # no successful plan ever: every sample used the safe law, and the loop completed
    assert ctrl.counters["fallback_law"] == n
    assert np.all(res["controller_fallback"][:-1] == 2.0)
    hi = CAR.hydraulics.max_pressure
    for name in ("primary_pressure_command", "secondary_pressure_command"):
        assert np.all(np.isfinite(res[name])) and np.all((res[name] >= 0) & (res[name] <= hi))
    # the safe law holds the belt: no sample above capacity at either pulley
    assert np.max(res["secondary_torque_ratio"]) < 1.0
    assert np.max(res["primary_torque_ratio"]) < 1.0


def test_the_capacity_constraint_stays_inside_the_cmm_table():
    low, high = torque_ratio_window(CAR, 1.1)
    assert (low, high) == pytest.approx((-0.48, 0.78))
    ide = CAR.replace(variator=CAR.variator.replace(shift_law="ide"))
    assert torque_ratio_window(ide, 1.1) == pytest.approx((-1 / 1.1, 1 / 1.1))
    ocp = ratio_ocp(CAR)
    bounds = {c.name: (c.lower, c.upper) for c in ocp.constraints}
    assert bounds["secondary_torque_ratio"] == pytest.approx((-0.48, 0.78))
    assert {c.name for c in ocp.controls} == {"primary_pressure_command",
                                              "secondary_pressure_command"}


def test_bad_nmpc_settings_are_refused():
    with pytest.raises(ValueError, match="preview = 'later'"):
        RatioNMPCSettings(preview="later")
    with pytest.raises(ValueError, match=r"capacity_margin = 0\.9"):
        RatioNMPCSettings(capacity_margin=0.9)


def test_the_nmpc_drives_seed_004s_start_up_on_the_whole_car():
    from controllers import kpi
    from controllers.closed_loop import run_cycle_sampled
    from controllers.nmpc import CYCLE_SETTINGS
    from cvt_casadi.powertrain import Powertrain
    from cvt_casadi.scenarios import typical_operating_conditions

    cycle, grade = typical_operating_conditions()
    cycle = cycle.slice(0.0, 16.0)  # start-up and acceleration
    ctrl = RatioNMPC(CAR, CYCLE_SETTINGS, cycle=True)
    pt = Powertrain(CAR, "torque_converter")
    res = run_cycle_sampled(pt, cycle, ctrl, output_step=0.1, grade=grade)
    active = ctrl.counters["steps"]  # NMPC solves (baseline samples counted apart)
    assert active > 40  # the NMPC took over once the converter locked above 12 km/h
    assert ctrl.counters["fallback_law"] <= 0.1 * active
    kpis = kpi.cycle_kpis(res, CAR.engine)
    assert kpis["time_above_capacity_s"] == 0.0
    assert kpis["speed_error_rms_kmh"] < 2.0
    balance = kpi.energy_balance(res, "torque_converter")
    assert abs(balance["relative_residual"]) < 1e-3
