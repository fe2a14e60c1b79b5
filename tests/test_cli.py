"""The command line: help, the step job's figures and files, bad arguments."""

from __future__ import annotations

import csv
import io
import json
import os

import pytest

from cvt_casadi.cli import main


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert "step" in capsys.readouterr().out


def test_step_job_prints_figures_and_writes_files(tmp_path, capsys):
    assert main(["step", "--out", str(tmp_path), "--json", "--duration", "2"]) == 0
    figures = json.loads(capsys.readouterr().out)
    # less clamping force at the same torque: more torque ratio, more slip, more loss
    assert figures["slip_after_percent"] > 2 * figures["slip_before_percent"] > 0
    assert 0.5 < figures["torque_ratio_after"] < 1.0
    assert (tmp_path / "step.png").stat().st_size > 10_000
    with (tmp_path / "step.csv").open() as fh:
        header = next(csv.reader(fh))
    assert "variator_slip [-]" in header and "secondary_force [N]" in header


def test_step_job_rejects_a_ratio_outside_the_range(tmp_path, capsys):
    assert main(["step", "--ratio", "5", "--out", str(tmp_path)]) == 2
    assert "--ratio 5.0 is out of range" in capsys.readouterr().err


def test_non_positive_torque_is_rejected(capsys):
    with pytest.raises(SystemExit) as info:
        main(["step", "--torque", "-3"])
    assert info.value.code == 2
    assert "0 < value <= 230 N m" in capsys.readouterr().err


def test_cycle_job_prints_kpis_and_writes_figures(tmp_path, capsys):
    assert main(["cycle", "hwfet", "--out", str(tmp_path), "--json"]) == 0
    kpis = json.loads(capsys.readouterr().out)
    assert kpis["speed_error_rms_kmh"] < 2.0
    assert kpis["distance_km"] == pytest.approx(16.51, rel=0.01)
    assert abs(kpis["energy_balance_relative_residual"]) < 0.01
    for stem in ("speed", "ratio", "engine_map", "slip", "hydraulics"):
        assert (tmp_path / f"hwfet_torque_converter_{stem}.png").stat().st_size > 10_000
    assert (tmp_path / "hwfet_torque_converter.csv").exists()


def test_cycle_job_reports_an_unknown_cycle(tmp_path, capsys):
    assert main(["cycle", "wltc_class9", "--out", str(tmp_path)]) == 2
    assert "known" in capsys.readouterr().err.lower()


# -- issue 9: bounded numbers, one-line errors, files never lost ------------------------------
def _one_line_error(capsys, *args) -> str:
    try:
        code = main(list(args))
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("args, culprit", [
    (["step", "--torque", "1e6"], "--torque"),
    (["step", "--torque", "inf"], "--torque"),
    (["step", "--torque", "nan"], "--torque"),
    (["step", "--duration", "1e7"], "--duration"),
    (["step", "--duration", "0.5"], "--duration"),
    (["step", "--force-after", "1e9"], "--force-after"),
    (["step", "--ratio", "5"], "--ratio"),
    (["step", "--ratio", "x"], "--ratio"),
    (["cycle", "nedc", "--output-step", "1e-6"], "--output-step"),
    (["cycle", "nedc", "--output-step", "1e6"], "--output-step"),
    (["cycle", "nedc", "--output-step", "inf"], "--output-step"),
    (["cycle", "nedc", "--output-step", "0.001"], "--output-step"),  # 1.18e6 points
])
def test_numbers_are_bounded(tmp_path, capsys, args, culprit):
    line = _one_line_error(capsys, *args, "--out", str(tmp_path / "o"))
    assert culprit in line and ("out of range" in line or "not a number" in line)
    assert not any((tmp_path / "o").glob("*.csv"))


def test_a_trace_of_absurd_duration_is_rejected_before_simulating(tmp_path, capsys):
    trace = tmp_path / "long.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n1e12,20\n")
    line = _one_line_error(capsys, "cycle", str(trace), "--out", str(tmp_path / "o"))
    assert "1000000000000.0 s is out of range" in line and "86400" in line


def test_out_naming_an_existing_file_is_one_line(tmp_path, capsys):
    target = tmp_path / "afile"
    target.write_text("keep me")
    line = _one_line_error(capsys, "step", "--out", str(target))
    assert "exists and is not a folder" in line and target.read_text() == "keep me"


def test_reruns_do_not_overwrite_without_force(tmp_path, capsys):
    args = ["step", "--out", str(tmp_path), "--duration", "1.2", "--json"]
    assert main(args) == 0
    first = (tmp_path / "step.csv").read_bytes()
    capsys.readouterr()
    line = _one_line_error(capsys, *args)
    assert "--force" in line and (tmp_path / "step.csv").read_bytes() == first
    assert main([*args, "--force", "--torque", "80"]) == 0
    assert (tmp_path / "step.csv").read_bytes() != first


def test_symlinked_outputs_are_not_written_through(tmp_path, capsys):
    elsewhere = tmp_path / "elsewhere.csv"
    elsewhere.write_text("precious")
    out = tmp_path / "o"
    out.mkdir()
    (out / "step.csv").symlink_to(elsewhere)
    line = _one_line_error(capsys, "step", "--out", str(out), "--force", "--duration", "1.2")
    assert "symbolic link" in line and elsewhere.read_text() == "precious"


def test_the_input_trace_is_never_overwritten(tmp_path, capsys):
    # a results name that is the input trace itself (a hard link), even with --force
    out = tmp_path / "o"
    out.mkdir()
    trace = tmp_path / "mytrace.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n5,10\n10,0\n")
    before = trace.read_bytes()
    os.link(trace, out / "mytrace_torque_converter.csv")
    line = _one_line_error(capsys, "cycle", str(trace), "--out", str(out), "--force")
    assert "input trace" in line and trace.read_bytes() == before


def test_cycle_files_of_any_extension_and_case(tmp_path, capsys):
    for name in ("UPPER.CSV", "trace.txt"):
        path = tmp_path / name
        path.write_text("0,0\n10,20\n")
        line = _one_line_error(capsys, "cycle", str(path), "--out", str(tmp_path / "o"),
                               "--output-step", "20")       # loaded: fails on the grid only
        assert "--output-step 20 is out of range: must be <= the cycle's duration 10 s" in line
    (tmp_path / "semi.csv").write_text("time_s;speed_kmh\n0;0\n10;20\n")
    line = _one_line_error(capsys, "cycle", str(tmp_path / "semi.csv"))
    assert "separated by semicolons" in line
    line = _one_line_error(capsys, "cycle", str(tmp_path / "missing.csv"))
    assert "does not exist" in line


def test_an_impossible_trace_runs_with_a_warning_that_says_where(tmp_path, capsys):
    trace = tmp_path / "jump.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n0.001,120\n10,120\n")
    assert main(["cycle", str(trace), "--out", str(tmp_path / "o"), "--json", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: drive cycle 'jump' is beyond the car's power/force envelope at t = 0 s" in err
    assert "required wheel force 5.2e+07 N vs at most 9179 N" in err


def _cli_lines(err: str) -> list[str]:
    # CasADi's own notice on the real (chunked) simulate call is not the CLI's output
    return [ln for ln in err.strip().splitlines() if not ln.startswith("CasADi - ")]


def test_an_interrupted_cycle_writes_the_partial_result_and_exits_130(tmp_path, capsys,
                                                                       monkeypatch):
    """The CLI side of Ctrl-C: simulate raises SimulationInterrupted with a real partial run."""
    import controllers.closed_loop as closed_loop
    from cvt_casadi.results import SimulationInterrupted

    real = closed_loop.simulate

    def interrupted_after_20_s(model, t, **kwargs):
        kwargs.pop("progress", None)
        res = real(model, t[t <= 20.0], **kwargs)
        raise SimulationInterrupted("interrupted by the user at t = 20 s", time=20.0,
                                    state={}, solver_message="", partial=res)

    monkeypatch.setattr(closed_loop, "simulate", interrupted_after_20_s)
    out = tmp_path / "o"
    assert main(["cycle", "nedc", "--out", str(out), "--quiet"]) == 130
    err = _cli_lines(capsys.readouterr().err)
    assert err == [f"cvt-casadi: interrupted at t = 20 s of 1179 s; partial result written to "
                   f"{out / 'nedc_torque_converter.partial.csv'} (see "
                   "nedc_torque_converter.partial.txt)"]
    with (out / "nedc_torque_converter.partial.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 22 and float(rows[-1][0]) == 20.0   # header + 0..20 s at 1 s
    assert "t = 20 s of 1179 s" in (out / "nedc_torque_converter.partial.txt").read_text()
    assert not (out / "nedc_torque_converter.csv").exists()


def test_a_solver_failure_keeps_the_partial_result(tmp_path, capsys, monkeypatch):
    import controllers.closed_loop as closed_loop
    from cvt_casadi.results import SimulationError

    real = closed_loop.simulate

    def fails_at_10_s(model, t, **kwargs):
        kwargs.pop("progress", None)
        res = real(model, t[t <= 10.0], **kwargs)
        raise SimulationError("integrator failed at t = 10 s: CV_ILL_INPUT\nmore detail",
                              time=10.0, state={}, solver_message="CV_ILL_INPUT", partial=res)

    monkeypatch.setattr(closed_loop, "simulate", fails_at_10_s)
    out = tmp_path / "o"
    assert main(["cycle", "nedc", "--out", str(out), "--quiet"]) == 1
    (line,) = _cli_lines(capsys.readouterr().err)
    assert "CV_ILL_INPUT" in line and "partial result up to t = 10 s" in line
    assert (out / "nedc_torque_converter.partial.csv").exists()


def test_progress_line_on_a_log_is_periodic_and_silent_for_short_runs():
    from cvt_casadi.cli import _ProgressLine

    log = io.StringIO()
    bar = _ProgressLine("wltc", log, enabled=True)
    bar(100.0, 1800.0)
    assert log.getvalue() == ""                     # a short run (and a test) stays silent
    bar.t0 -= 10.0
    bar.last -= 10.0                                # as if the run had lasted 10 s
    bar(900.0, 1800.0)
    (line,) = log.getvalue().splitlines()
    assert line.startswith("wltc: t = 900 of 1800 s (50 %)") and "ETA 10 s" in line
    bar(950.0, 1800.0)
    assert len(log.getvalue().splitlines()) == 1    # next line only 30 s later
    quiet = io.StringIO()
    off = _ProgressLine("wltc", quiet, enabled=False)
    off.last = -1e9
    off(900.0, 1800.0)
    assert quiet.getvalue() == ""


def test_cycle_controller_flag_runs_the_named_ratio_law(tmp_path, capsys):
    import matplotlib.pyplot as plt

    from controllers.closed_loop import BaselineSettings, closed_loop_with_kpis, run_cycle
    from controllers.kpi import cycle_kpis
    from cvt_casadi import cycles, presets
    from cvt_casadi.powertrain import Powertrain

    trace = tmp_path / "short.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n3,0\n12,30\n20,30\n")
    figures = {}
    for law in ("pi", "fuzzy"):
        out = tmp_path / law
        assert main(["cycle", str(trace), "--controller", law, "--out", str(out), "--json",
                     "--quiet"]) == 0
        figures[law] = json.loads(capsys.readouterr().out)
        plt.close("all")  # the CLI leaves its figures open
        assert figures[law]["controller"] == law
        suffix = "" if law == "pi" else "_fuzzy"   # the default keeps the old file names
        assert (out / f"short_torque_converter{suffix}.csv").exists()
        assert (out / f"short_torque_converter{suffix}_ratio.png").exists()
    # the flag maps to BaselineSettings(ratio_law=...): the same figures as the library call
    car = presets.passenger_car()
    powertrain = Powertrain(car, "torque_converter")
    direct = cycle_kpis(run_cycle(powertrain, cycles.from_csv(trace), model=closed_loop_with_kpis(
        powertrain, BaselineSettings(ratio_law="fuzzy"))), car.engine)
    assert figures["fuzzy"]["ratio_error_rms"] == pytest.approx(direct["ratio_error_rms"],
                                                                rel=1e-9)
    assert figures["fuzzy"]["ratio_error_rms"] != pytest.approx(figures["pi"]["ratio_error_rms"],
                                                                rel=1e-3)


def test_cycle_controller_flag_runs_the_nmpc_with_its_solver_figures(tmp_path, capsys):
    import matplotlib.pyplot as plt

    trace = tmp_path / "short.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n3,0\n12,40\n20,40\n")
    out = tmp_path / "nmpc"
    assert main(["cycle", str(trace), "--controller", "nmpc", "--out", str(out), "--json",
                 "--quiet"]) == 0
    kpis = json.loads(capsys.readouterr().out)
    plt.close("all")
    assert kpis["controller"] == "nmpc"
    assert (out / "short_torque_converter_nmpc.csv").exists()
    assert kpis["time_above_capacity_s"] == 0.0
    # the sampled controller's timing reaches the KPI table (solves were made above 12 km/h)
    assert kpis["controller_time_median_s"] >= 0.0 and "controller_failures" in kpis


def test_cycle_controller_flag_rejects_unknown_names(capsys):
    with pytest.raises(SystemExit) as info:
        main(["cycle", "nedc", "--controller", "mpc"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--controller" in err and "'pi', 'fuzzy', 'lqr', 'nmpc'" in err


def test_the_controller_registry_is_one_entry_per_name():
    from controllers.registry import CYCLE_CONTROLLERS, cycle_controller

    assert list(CYCLE_CONTROLLERS) == ["pi", "fuzzy", "lqr", "nmpc"]
    assert all(c.name == n for n, c in CYCLE_CONTROLLERS.items())
    assert cycle_controller("nmpc").name == "nmpc"
    with pytest.raises(ValueError, match="must be one of"):
        cycle_controller("mpc")


def test_cycle_clamping_flag_runs_the_optimal_strategy(tmp_path, capsys):
    import matplotlib.pyplot as plt

    trace = tmp_path / "short.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n3,0\n12,40\n25,40\n30,20\n")
    figures = {}
    for clamping in ("safety_factor", "optimal"):
        out = tmp_path / clamping
        assert main(["cycle", str(trace), "--clamping", clamping, "--out", str(out), "--json",
                     "--quiet"]) == 0
        figures[clamping] = json.loads(capsys.readouterr().out)
        plt.close("all")
        assert figures[clamping]["clamping"] == clamping
    assert (tmp_path / "optimal" / "short_torque_converter_optimal.csv").exists()
    assert (tmp_path / "safety_factor" / "short_torque_converter.csv").exists()
    lean, safe = figures["optimal"], figures["safety_factor"]
    assert lean["clamping_force_mean_kn"] < 0.8 * safe["clamping_force_mean_kn"]
    assert lean["pump_energy_kj"] < safe["pump_energy_kj"]
    assert lean["time_above_capacity_s"] == 0.0


def test_cycle_clamping_flag_is_refused_where_the_controller_sets_the_valves(tmp_path, capsys):
    assert main(["cycle", "nedc", "--controller", "nmpc", "--clamping", "optimal", "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--clamping optimal is not available with --controller nmpc" in err
    assert not any(tmp_path.iterdir())


def test_export_fmu_writes_an_fmu_that_fmpy_reads(tmp_path, capsys):
    import shutil

    fmpy = pytest.importorskip("fmpy", reason="fmpy (dev extra) is needed to read the FMU")
    from cvt_casadi.fmu import fmi3_include_dir

    if shutil.which("cc") is None or fmi3_include_dir() is None:
        pytest.skip("no system C compiler or FMI 3.0 headers: the FMU cannot be built")
    assert main(["export", "fmu", "variator_bench", "--out", str(tmp_path), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    path = tmp_path / "variator_bench.fmu"
    assert figures["fmu"] == str(path) and path.stat().st_size > 10_000
    description = fmpy.read_model_description(str(path), validate=True)
    names = {v.name for v in description.modelVariables}
    assert {"ratio", "primary_speed", "secondary_force", "variator_slip"} <= names
    assert figures["states"] == len(description.derivatives)
    # a second export does not overwrite without --force
    assert main(["export", "fmu", "variator_bench", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err


def test_export_refuses_unknown_models(capsys):
    with pytest.raises(SystemExit) as info:
        main(["export", "fmu", "engine"])
    assert info.value.code == 2
    assert "variator_bench" in capsys.readouterr().err
