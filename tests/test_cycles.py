"""Drive cycles: packaged data against the reference table, kinematics, slicing, CSV input."""

from __future__ import annotations

import math
import tempfile
from importlib import resources
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cvt_casadi import ModelBuilder, TimeSeries, cycles, simulate
from cvt_casadi.cycles import DriveCycle

# Reference table of the shared data set (shared/data/README.md), hard-coded so that the test
# does not need that directory: samples, duration [s], distance [km].
REFERENCE = {
    "wltc_class3b": (1801, 1800.0, 23.27),
    "nedc": (1180, 1179.0, 11.01),
    "udds": (1370, 1369.0, 11.99),
    "hwfet": (766, 765.0, 16.51),
}
SOURCE_KEYWORDS = {"wltc_class3b": "GTR No. 15", "nedc": "Regulation 83", "udds": "40 CFR 86",
                   "hwfet": "40 CFR 600"}


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _csv(rows) -> str:
    return "\n".join(f"{float(t)!r},{float(v)!r}" for t, v in rows) + "\n"


@st.composite
def traces(draw, max_samples: int = 40, max_speed: float = 80.0):
    """Valid traces: strictly increasing times [s] (uneven steps) and speeds >= 0."""
    n = draw(st.integers(2, max_samples))
    start = draw(st.floats(0.0, 1e4))
    steps = draw(st.lists(st.floats(1e-3, 100.0), min_size=n - 1, max_size=n - 1))
    time = start + np.concatenate([[0.0], np.cumsum(steps)])
    speed = np.array(draw(st.lists(st.floats(0.0, max_speed), min_size=n, max_size=n)))
    return time, speed


# -- packaged cycles -----------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_packaged_cycle_matches_the_reference_table(name):
    samples, duration, distance_km = REFERENCE[name]
    cycle = cycles.load(name)
    assert cycle.name == name
    assert len(cycle) == samples
    assert cycle.duration == duration
    assert cycle.time[0] == 0.0
    np.testing.assert_array_equal(np.diff(cycle.time), 1.0)  # 1 Hz
    assert cycle.distance / 1000 == pytest.approx(distance_km, rel=5e-3)
    assert cycle.speed[0] == cycle.speed[-1] == 0.0  # standard cycles start and end at rest
    assert SOURCE_KEYWORDS[name] in cycle.source


def test_wltc_class3b_peaks_at_131_3_kmh():
    cycle = cycles.load("wltc_class3b")
    assert cycle.max_speed == pytest.approx(131.3 / 3.6, rel=1e-12)
    assert np.max(cycle.speed_kmh) == pytest.approx(131.3, rel=1e-12)


def test_names_are_exactly_the_packaged_files():
    data = resources.files("cvt_casadi.cycles") / "data"
    files = {p.name[:-4] for p in data.iterdir() if p.name.endswith(".csv")}
    assert set(cycles.names()) == files == set(REFERENCE)


def test_load_is_case_insensitive_and_cached():
    assert cycles.load("  WLTC-Class3b ") is cycles.load("wltc_class3b")
    cycle = cycles.load("NEDC")
    with pytest.raises(ValueError, match="read-only"):
        cycle.speed[10] = 1.0


@pytest.mark.parametrize("bad", ["ftp75", "", "wltc", 3, None])
def test_unknown_cycle_name_lists_the_known_ones(bad):
    with pytest.raises(ValueError, match="unknown drive cycle") as info:
        cycles.load(bad)
    assert repr(bad) in str(info.value)
    for known in REFERENCE:
        assert known in str(info.value)


def test_packaged_file_reads_through_from_csv_identically():
    path = Path(str(resources.files("cvt_casadi.cycles") / "data" / "udds.csv"))
    own = cycles.from_csv(path)
    packaged = cycles.load("udds")
    np.testing.assert_array_equal(own.time, packaged.time)
    np.testing.assert_array_equal(own.speed, packaged.speed)
    assert own.source == packaged.source and own.name == "udds"


# -- kinematics ----------------------------------------------------------------------------

def test_summary_numbers_of_a_hand_computed_trace():
    # 10 s standing, 10 s to 36 km/h, 10 s cruising, 10 s braking to rest
    cycle = cycles.from_arrays([0, 10, 20, 30, 40], [0, 0, 36, 36, 0], name="box", unit="km/h")
    np.testing.assert_array_equal(cycle.speed, [0, 0, 10, 10, 0])
    assert cycle.duration == 40.0
    assert cycle.distance == pytest.approx(50 + 100 + 50, rel=1e-15)
    assert cycle.idle_fraction == pytest.approx(10 / 40)
    assert cycle.mean_speed == pytest.approx(200 / 40)
    assert cycle.mean_moving_speed == pytest.approx(200 / 30)
    assert cycle.max_speed == 10.0
    np.testing.assert_allclose(cycle.acceleration, [0, 0.5, 0.5, -0.5, -1.0])
    np.testing.assert_allclose(cycle.acceleration_at([5, 10, 15, 25, 35, 40]),
                               [0, 1, 1, 0, -1, -1])
    assert math.isnan(cycle.acceleration_at(math.nan)) and math.isnan(cycle.speed_at(math.nan))


def test_a_standing_vehicle_is_idle_all_the_time():
    cycle = cycles.from_arrays([0, 1, 2], [0, 0.005, 0.0])
    assert cycle.idle_fraction == 1.0
    assert cycle.mean_moving_speed == 0.0


def test_central_differences_are_exact_for_a_parabola_on_uneven_steps():
    time = np.array([0.0, 0.7, 1.1, 2.5, 2.6, 4.0, 5.3])
    speed = 2.0 + 1.5 * time + 0.4 * time**2
    cycle = cycles.from_arrays(time, speed)
    np.testing.assert_allclose(cycle.acceleration[1:-1], 1.5 + 0.8 * time[1:-1], rtol=1e-12)
    slopes = np.diff(speed) / np.diff(time)
    assert cycle.acceleration[0] == pytest.approx(slopes[0], rel=1e-12)
    assert cycle.acceleration[-1] == pytest.approx(slopes[-1], rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(traces())
def test_acceleration_at_is_the_derivative_of_speed_at(trace):
    cycle = cycles.from_arrays(*trace)
    t, v = cycle.time, cycle.speed
    mid = 0.5 * (t[1:] + t[:-1])
    slopes = cycle.acceleration_at(mid)
    # integrating the acceleration over each interval gives the speed change exactly
    np.testing.assert_allclose(slopes * np.diff(t), np.diff(v), rtol=1e-9, atol=1e-9)
    # and the speed is linear in between: value at the midpoint is the mean of the ends
    np.testing.assert_allclose(cycle.speed_at(mid), 0.5 * (v[1:] + v[:-1]), rtol=1e-9,
                               atol=1e-9 * max(1.0, float(np.max(v))))
    np.testing.assert_array_equal(cycle.acceleration_at([t[0] - 1.0, t[-1] + 1.0]), 0.0)
    assert cycle.speed_at(t[0] - 5.0) == v[0] and cycle.speed_at(t[-1] + 5.0) == v[-1]


def test_as_timeseries_is_the_trace_at_and_between_samples():
    cycle = cycles.load("wltc_class3b")
    series = cycle.as_timeseries()
    assert isinstance(series, TimeSeries) and series.interpolation == "linear"
    np.testing.assert_array_equal(series(cycle.time), cycle.speed)
    t = np.linspace(0.0, cycle.duration, 7919)
    np.testing.assert_array_equal(series(t), cycle.speed_at(t))


def test_simulated_odometer_driven_by_the_cycle_covers_its_distance():
    """d(distance)/dt = speed input: simulate() on as_timeseries() = the trapezoidal distance."""
    cycle = cycles.load("wltc_class3b")
    b = ModelBuilder("odometer")
    b.state("distance", "m", nominal=1e4)
    b.ode("distance", b.input("vehicle_speed", "m/s", nominal=30.0, bounds=(0.0, math.inf)))
    res = simulate(b.build(), cycle.time, inputs={"vehicle_speed": cycle.as_timeseries()},
                   rtol=1e-10, atol=1e-10)
    # CVODES restarts at each of the 1800 breakpoints; the local errors add up to ~2e-8
    assert res.final("distance") == pytest.approx(cycle.distance, rel=1e-7)
    np.testing.assert_allclose(res["vehicle_speed"], cycle.speed, atol=1e-12)


# -- slicing -------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(REFERENCE)), fraction=st.floats(0.001, 0.999))
def test_slices_are_rebased_and_their_distances_add_up(name, fraction):
    cycle = cycles.load(name)
    split = fraction * cycle.duration
    first, second = cycle.slice(0.0, split), cycle.slice(split, cycle.duration)
    for part, (t0, t1) in ((first, (0.0, split)), (second, (split, cycle.duration))):
        assert part.time[0] == 0.0
        assert part.duration == pytest.approx(t1 - t0, rel=1e-12)
        assert part.speed[0] == cycle.speed_at(t0) and part.speed[-1] == cycle.speed_at(t1)
        assert part.source == cycle.source
    assert first.distance + second.distance == pytest.approx(cycle.distance, rel=1e-12)


def test_slice_on_sample_times_keeps_the_samples():
    cycle = cycles.load("nedc")
    part = cycle.slice(195.0, 390.0)  # the second ECE-15 elementary urban cycle
    np.testing.assert_array_equal(part.time, np.arange(0.0, 196.0))
    np.testing.assert_array_equal(part.speed, cycle.speed[195:391])
    whole = cycle.slice(0.0, cycle.duration)
    np.testing.assert_array_equal(whole.speed, cycle.speed)


@pytest.mark.parametrize(("t_start", "t_end"), [(-1.0, 10.0), (10.0, 10.0), (20.0, 10.0),
                                                (0.0, 1179.5), (math.nan, 5.0)])
def test_slice_outside_the_cycle_is_refused(t_start, t_end):
    with pytest.raises(ValueError, match=r"0 <= t_start < t_end <= 1179 s"):
        cycles.load("nedc").slice(t_start, t_end)


# -- user traces: CSV ----------------------------------------------------------------------

@settings(max_examples=50, deadline=None)
@given(trace=traces())
def test_random_traces_round_trip_through_csv_exactly(trace):
    time, speed = trace
    with tempfile.TemporaryDirectory() as tmp:
        # km/h with a header and comments, as the packaged files
        kmh = _write(Path(tmp) / "mine.csv", "# my trace. Source: a logger\n# second comment\n"
                     "time_s,speed_kmh\n" + _csv(zip(time, speed, strict=True)))
        cycle = cycles.from_csv(kmh)
        np.testing.assert_array_equal(cycle.time, time)
        np.testing.assert_array_equal(cycle.speed, speed / 3.6)
        assert (cycle.name, cycle.source) == ("mine", "a logger second comment")
        # m/s, headerless
        bare = _write(Path(tmp) / "bare.csv", _csv(zip(time, speed, strict=True)))
        cycle = cycles.from_csv(bare, name="bare trace", speed_unit="m/s")
        np.testing.assert_array_equal(cycle.time, time)
        np.testing.assert_array_equal(cycle.speed, speed)
        assert cycle.name == "bare trace" and cycle.source == str(bare)
        # to_csv writes what from_csv reads back bit for bit
        again = cycles.from_csv(cycle.to_csv(Path(tmp) / "again.csv"), name=cycle.name)
        np.testing.assert_array_equal(again.time, cycle.time)
        np.testing.assert_array_equal(again.speed, cycle.speed)
        assert again.source == cycle.source


@pytest.mark.parametrize(("header", "factor"), [
    ("time_s,speed_mps", 1.0), ("time_s,speed_ms", 1.0), ("Time [s], Speed [m/s]", 1.0),
    ("t,speed_kmh", 1 / 3.6), ("time,speed", 1 / 3.6), ("TIME_S,SPEED [KM/H]", 1 / 3.6)])
def test_header_names_choose_the_unit(tmp_path, header, factor):
    path = _write(tmp_path / "h.csv", f"{header}\n0,0\n1,3.6\n\n2,7.2\n")
    cycle = cycles.from_csv(path)
    np.testing.assert_allclose(cycle.speed, np.array([0.0, 3.6, 7.2]) * factor, rtol=1e-15)


def test_extra_columns_comments_anywhere_and_bom_are_accepted(tmp_path):
    text = "\ufeff# logger export\nspeed_mps,gear,time_s\n0.0,1,0\n# pause\n2.5,2,1.5\n3.0,,3\n"
    path = tmp_path / "log.csv"
    path.write_text(text, encoding="utf-8")
    cycle = cycles.from_csv(path)
    np.testing.assert_array_equal(cycle.time, [0.0, 1.5, 3.0])
    np.testing.assert_array_equal(cycle.speed, [0.0, 2.5, 3.0])
    assert cycle.source == "logger export pause"


@pytest.mark.parametrize(("body", "pattern"), [
    # non-numeric cell: the line number (comment and header count as lines)
    ("0,0\n1,2.5\n2,fast\n3,4\n", r"line 5: speed 'fast' is not a number"),
    ("0,0\nx1,2.5\n", r"line 4: time 'x1' is not a number"),
    # time not strictly increasing: the first offending row and both values
    ("0,0\n1,1\n3,2\n2,3\n4,0\n", r"strictly increasing; time at data row 4 \(line 6\) = 2\.0 s "
                                  r"is not after time at data row 3 \(line 5\) = 3\.0 s"),
    ("0,0\n1,1\n1,2\n", r"time at data row 3 \(line 5\) = 1\.0 s is not after"),
    # negative speed: the row and the value in the file's unit
    ("0,0\n1,1\n2,-0.5\n", r"speed at data row 3 \(line 5\) = -0\.5 km/h is negative"),
    # too few rows
    ("0,0\n", r"at least 2 data rows; found 1"),
    ("", r"at least 2 data rows; found 0"),
    # non-finite values
    ("0,0\n1,nan\n", r"speed at data row 2 \(line 4\) is nan; all values must be finite"),
    ("0,0\ninf,1\n", r"time at data row 2 \(line 4\) is inf"),
    # wrong number of columns
    ("0,0\n1,1,1\n", r"line 4: expected 2 comma-separated values, got 3"),
    ("0;0\n1;1\n", r"line 3: expected 2 comma-separated values, got 1: '0;0'"),
])
def test_malformed_csv_is_refused_with_the_line(tmp_path, body, pattern):
    path = _write(tmp_path / "bad.csv", "# a comment\ntime_s,speed_kmh\n" + body)
    with pytest.raises(ValueError, match=pattern) as info:
        cycles.from_csv(path)
    assert str(path) in str(info.value)


def test_unknown_header_lists_the_accepted_column_names(tmp_path):
    path = _write(tmp_path / "bad.csv", "time_s,velocity\n0,0\n1,1\n")
    with pytest.raises(ValueError, match=r"line 1: header \['time_s', 'velocity'\] lacks a known "
                                         r"speed column; .*'speed_kmh'.*'speed_mps'"):
        cycles.from_csv(path)


def test_missing_file_is_refused(tmp_path):
    missing = tmp_path / "nowhere.csv"
    with pytest.raises(ValueError, match=r"nowhere\.csv' does not exist"):
        cycles.from_csv(missing)
    with pytest.raises(FileNotFoundError):
        cycles.from_csv(missing)
    with pytest.raises(ValueError, match="is not a file"):
        cycles.from_csv(tmp_path)


def test_bad_speed_unit_is_refused(tmp_path):
    path = _write(tmp_path / "ok.csv", "0,0\n1,1\n")
    with pytest.raises(ValueError, match=r"speed_unit = 'mph' is not allowed: must be one of"):
        cycles.from_csv(path, speed_unit="mph")


@settings(max_examples=40, deadline=None)
@given(trace=traces(), data=st.data())
def test_the_first_bad_row_is_named(trace, data):
    time, speed = trace
    k = data.draw(st.integers(1, time.size - 1), label="bad row")
    bad_time = time.copy()
    bad_time[k] = bad_time[k - 1] - data.draw(st.floats(0.0, 10.0))  # not after the previous
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(Path(tmp) / "t.csv", "time_s,speed_mps\n" + _csv(zip(bad_time, speed,
                                                                         strict=True)))
        with pytest.raises(ValueError, match=rf"time at data row {k + 1} \(line {k + 2}\) = "):
            cycles.from_csv(path)
    bad_speed = speed.copy()
    bad_speed[k] = -data.draw(st.floats(1e-300, 100.0))
    with pytest.raises(ValueError, match=rf"speed at index {k} = -.* m/s is negative"):
        cycles.from_arrays(time, bad_speed)


# -- user traces: arrays and direct construction --------------------------------------------

def test_from_arrays_converts_and_copies():
    time, speed = [0.0, 1.0, 2.0], np.array([0.0, 18.0, 36.0])
    cycle = cycles.from_arrays(time, speed, name="ramp", unit="km/h", source="test")
    np.testing.assert_array_equal(cycle.speed, speed / 3.6)
    np.testing.assert_allclose(cycle.speed_kmh, speed, rtol=1e-15)
    speed[1] = 99.0  # the cycle owns its data
    assert cycle.speed[1] == 5.0
    assert (cycle.name, cycle.source) == ("ramp", "test")
    assert "samples=3" in repr(cycle)


@pytest.mark.parametrize(("time", "speed", "kwargs", "pattern"), [
    ([0, 1, 1], [0, 1, 2], {}, r"time at index 2 = 1\.0 s is not after time at index 1"),
    ([0, 1, 2], [0, -1, 2], {"unit": "km/h"}, r"speed at index 1 = -1\.0 km/h is negative"),
    ([0], [0], {}, r"at least 2 samples; got 1"),
    ([0, 1, 2], [0, 1], {}, r"same length; got 3 and 2"),
    ([[0, 1], [2, 3]], [0, 1], {}, r"time must be a 1-D array; got shape \(2, 2\)"),
    ([0, 1], ["a", 1], {}, r"speed must be numeric"),
    ([0, 1], [0, 1], {"unit": "knots"}, r"unit = 'knots' is not allowed"),
    ([0, 1], [0, 1], {"name": ""}, r"name = '' must be a non-empty string"),
])
def test_from_arrays_validates(time, speed, kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        cycles.from_arrays(time, speed, **kwargs)


def test_direct_construction_is_validated_and_frozen():
    with pytest.raises(ValueError, match=r"drive cycle 'x': speed at index 0 = -2\.0 m/s"):
        DriveCycle("x", [0.0, 1.0], [-2.0, 0.0])
    cycle = DriveCycle("x", [0.0, 1.0], [0.0, 1.0], "here")
    with pytest.raises(AttributeError):
        cycle.name = "y"


# -- plot ----------------------------------------------------------------------------------

def test_plot_draws_speed_in_kmh_against_time():
    cycle = cycles.load("hwfet")
    fig = cycle.plot()
    (line,) = fig.axes[0].lines
    np.testing.assert_array_equal(line.get_xdata(), cycle.time)
    np.testing.assert_allclose(line.get_ydata(), cycle.speed_kmh)
    assert "km/h" in fig.axes[0].get_ylabel()
    plt.close(fig)
    fig, ax = plt.subplots()
    assert cycle.plot(ax) is fig and len(ax.lines) == 1
    plt.close(fig)
