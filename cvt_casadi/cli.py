"""The ``cvt-casadi`` command line.

* ``cvt-casadi cycle wltc_class3b``: the baseline closed loop of the passenger car over a drive
  cycle (one integrator run); prints the KPI table and writes figures and CSV.
  ``--controller pi|fuzzy|lqr|nmpc`` picks the ratio law (:mod:`controllers.registry`, one entry
  per controller), ``--clamping safety_factor|optimal`` the clamping strategy.
* ``cvt-casadi step``: a secondary clamping-force step on the control-oriented variator.
* ``cvt-casadi export fmu variator_bench|powertrain|closed_loop``: a model as an FMI 3.0 Model
  Exchange FMU (:func:`cvt_casadi.fmu.export_fmu`).

Contract: bad input ends with exit code 2 and one line on stderr (``cvt-casadi: error: ...``)
before any solver runs; a solver failure exits 1 and writes the partial result; Ctrl-C exits
130 and writes the partial result with a note.  Files are written only inside ``--out``:
never over an input trace, never through a symbolic link, and never over the results of an
earlier run unless ``--force`` is given.  File names carry the cycle and the launch device
(``wltc_class3b_torque_converter.csv``, ``..._speed.png``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn, TextIO

from . import __version__, presets, scenarios
from .units import KMH

#: Most output points of one run (``duration / --output-step``): about 1 GB of results.
MAX_OUTPUT_POINTS = 1_000_000
#: ``--output-step`` range [s].
OUTPUT_STEP_RANGE = (1e-3, 60.0)
#: ``step --duration`` range [s]: the step is at 1 s; 200 output points per second.
STEP_DURATION_RANGE = (1.0, 600.0)
#: Figure stems of a cycle run, in the order of :func:`controllers.report.cycle_figures`.
CYCLE_FIGURES = ("speed", "ratio", "engine_map", "slip", "hydraulics")
EXIT_USAGE, EXIT_SOLVER, EXIT_INTERRUPT = 2, 1, 130
#: ``export`` formats and models
EXPORT_FORMATS = ("fmu",)
EXPORT_MODELS = ("variator_bench", "powertrain", "closed_loop")


class CliError(Exception):
    """An error the CLI reports as one line on stderr and an exit code.

    Parameters
    ----------
    message : str
        The one-line error message.
    code : int
        Exit code of the process.
    """

    def __init__(self, message: str, code: int = EXIT_USAGE):
        super().__init__(message)
        self.code = code


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: error: message``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())}\n")


def _real(low: float, high: float, unit: str, *, low_inclusive: bool = False
          ) -> Callable[[str], float]:
    """argparse type: a finite number in ``(low, high]`` (``[low, high]`` if inclusive)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        ok = math.isfinite(value) and (value >= low if low_inclusive else value > low) and (
            value <= high)
        if not ok:
            raise argparse.ArgumentTypeError(
                f"{text} is out of range: must be finite and {low:g} "
                f"{'<=' if low_inclusive else '<'} value <= {high:g} {unit}".rstrip())
        return value
    return parse


def _step_torque_limit() -> float:
    """Largest input torque of ``step`` [N m]: the most the car can put on the primary pulley.

    The engine's maximum torque times the torque converter's stall torque ratio.
    """
    car = presets.passenger_car()
    return car.engine.max_torque * car.torque_converter.stall_torque_ratio


def _parser() -> argparse.ArgumentParser:
    # the secondary cylinder's force range of the car (HydraulicsParams, one place)
    f_min, f_max = presets.passenger_car().hydraulics.secondary_force_limits

    parser = _Parser(
        prog="cvt-casadi",
        description="Physics-based, differentiable CVT powertrain models on CasADi.")
    parser.add_argument("--version", action="version", version=f"cvt-casadi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--out", type=Path, default=Path("cvt_out"),
                        help="output folder (created if missing)")
    common.add_argument("--force", action="store_true",
                        help="overwrite the results of an earlier run in --out (never an "
                             "input file, never through a symbolic link)")
    common.add_argument("--json", action="store_true", help="print the results as JSON")
    common.add_argument("--quiet", action="store_true", help="no progress on stderr")
    cycle = sub.add_parser(
        "cycle", parents=[common], help="closed-loop drive-cycle simulation of the passenger car",
        description="Simulate the baseline closed loop (driver, optimal-operating-line ratio "
                    "strategy, PI ratio control, safety-factor clamping, lock-up logic) of "
                    "the seed 004 car over a drive cycle; print KPIs, write figures and CSV "
                    "named <cycle>_<launch>*.")
    cycle.add_argument("name", help="cycle name (wltc_class3b, nedc, udds, hwfet) or a "
                                    "comma-separated file with time_s,speed_kmh columns")
    cycle.add_argument("--launch", choices=("torque_converter", "dry_clutch"),
                       default="torque_converter", help="launch device")
    from controllers.registry import (  # light: no models are built
        CLAMPING_CHOICES,
        CYCLE_CONTROLLERS,
    )

    names = list(CYCLE_CONTROLLERS)
    cycle.add_argument("--controller", choices=names, default=names[0],
                       help="ratio controller: " + "; ".join(
                           f"{n}: {c.description}" for n, c in CYCLE_CONTROLLERS.items())
                       + f" (default {names[0]}; files of another than the default are "
                         "named <cycle>_<launch>_<controller>*)")
    cycle.add_argument("--clamping", choices=CLAMPING_CHOICES, default=CLAMPING_CHOICES[0],
                       help="clamping strategy: safety_factor (S_f = 1.3 on the torque "
                            "estimate, 4 kN floor); optimal (the steady-state minimal-loss "
                            "map with a 1.1 torque-capacity margin at both pulleys, inertia "
                            "and engine-torque feedforward, slip feedback; issue 12). Files "
                            "of optimal are named <cycle>_<launch>[_<controller>]_optimal*")
    lo, hi = OUTPUT_STEP_RANGE
    cycle.add_argument("--output-step", type=_real(lo, hi, "s", low_inclusive=True),
                       default=1.0, help=f"output grid step [s], {lo:g} to {hi:g}, at most "
                                         f"{MAX_OUTPUT_POINTS} points per run")
    t_max = _step_torque_limit()
    step = sub.add_parser(
        "step", parents=[common],
        help="secondary clamping-force step on the passenger-car variator",
        description="Simulate a secondary clamping-force step at t = 1 s at constant input "
                    "torque with the ratio held by the equilibrium primary force; print key "
                    "figures and write step.png and step.csv.")
    step.add_argument("--torque", type=_real(0.0, t_max, "N m"), default=60.0,
                      help=f"input torque [N m], up to {t_max:g} (the car's maximum engine "
                           "torque times the converter's stall torque ratio)")
    force = _real(f_min, f_max, "N", low_inclusive=True)
    step.add_argument("--force-before", type=force, default=15e3,
                      help=f"secondary force before the step [N], {f_min:g} to {f_max:g} (the "
                           "car's secondary cylinder)")
    step.add_argument("--force-after", type=force, default=6.5e3,
                      help="secondary force after the step [N]")
    step.add_argument("--ratio", type=_real(0.0, math.inf, ""), default=1.0,
                      help="geometric ratio [-] within the variator's ratio range")
    lo, hi = STEP_DURATION_RANGE
    step.add_argument("--duration", type=_real(lo, hi, "s"), default=3.0,
                      help=f"run length [s], {lo:g} < duration <= {hi:g}")
    export = sub.add_parser(
        "export", parents=[common], help="export a model (FMI 3.0 Model Exchange FMU)",
        description="Export a library model as an FMU (cvt_casadi.fmu.export_fmu: signal "
                    "names, units, start values, descriptions and parameters in "
                    "modelDescription.xml; events as FMI event indicators) to "
                    "<out>/<model>[_<launch>].fmu.")
    export.add_argument("format", choices=EXPORT_FORMATS, help="export format")
    export.add_argument("model", choices=EXPORT_MODELS,
                        help="variator_bench: the variator on a power source; powertrain: the "
                             "whole car; closed_loop: the car with the baseline controller "
                             "(inputs: reference speed and acceleration, grade)")
    export.add_argument("--launch", choices=("torque_converter", "dry_clutch"),
                        default="torque_converter", help="launch device (powertrain, "
                                                         "closed_loop)")
    return parser


# -- output files ----------------------------------------------------------------------------
class _Outputs:
    """The files of one run inside ``--out``, checked before anything is computed."""

    def __init__(self, out: Path, force: bool, inputs: Sequence[Path] = ()):
        if out.exists() and not out.is_dir():
            raise CliError(f"--out {out} exists and is not a folder")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise CliError(f"--out {out} cannot be created ({err.strerror or err})") from None
        self.out, self.force = out, force
        self.inputs = [p.resolve() for p in inputs]

    def check(self, names: Sequence[str]) -> list[Path]:
        """The paths for ``names``; CliError if one would hit an input, a link or old results."""
        paths = [self.out / n for n in names]
        for path in paths:
            resolved = path.resolve()
            if any(resolved == p or (path.exists() and p.exists() and os.path.samefile(path, p))
                   for p in self.inputs):
                raise CliError(f"refusing to write {path}: it is the input trace; choose "
                               "another --out")
            if path.is_symlink():
                raise CliError(f"refusing to write {path}: it is a symbolic link (remove it "
                               "or choose another --out)")
            if path.exists() and not path.is_file():
                raise CliError(f"refusing to write {path}: it exists and is not a file")
        existing = [p for p in paths if p.exists()]
        if existing and not self.force:
            more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
            raise CliError(f"{existing[0]}{more} exist from an earlier run; use --force to "
                           "overwrite them or --out to write elsewhere")
        return paths

    @staticmethod
    def write(path: Path, writer: Callable[[Path], Any]) -> Path:
        """Write through a temporary file in the same folder, then rename over ``path``.

        The rename replaces a path, it never follows a link planted meanwhile.
        """
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
        os.close(fd)
        try:
            writer(Path(tmp))
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        return path


# -- progress ----------------------------------------------------------------------------------
class _ProgressLine:
    """``progress(t_reached, t_end)`` for simulate: one redrawn line on a terminal; elsewhere
    (a log, a pipe, a test) a line once the run has lasted 5 s, then every 30 s, so short runs
    stay silent; nothing when disabled (``--quiet``)."""

    def __init__(self, label: str, stream: TextIO, enabled: bool):
        self.label, self.stream = label, stream
        try:
            self.tty = bool(stream.isatty())
        except (AttributeError, ValueError, OSError):
            self.tty = False
        self.enabled = enabled
        self.interval = 0.2 if self.tty else 30.0
        self.t0 = time.perf_counter()
        # first line: at once on a terminal, after 5 s elsewhere; then every interval
        self.last = -math.inf if self.tty else self.t0 + 5.0 - self.interval
        self.drawn = False

    def __call__(self, t_reached: float, t_end: float) -> None:
        now = time.perf_counter()
        if not self.enabled or now - self.last < self.interval:
            return
        self.last = now
        frac = min(max(t_reached / t_end, 0.0), 1.0) if t_end > 0 else 1.0
        elapsed = now - self.t0
        eta = f"{elapsed * (1 - frac) / frac:.0f} s" if frac > 0 else "?"
        text = (f"{self.label}: t = {t_reached:.0f} of {t_end:.0f} s ({100 * frac:.0f} %), "
                f"elapsed {elapsed:.0f} s, ETA {eta}")
        self.stream.write(("\r" + text + "\x1b[K") if self.tty else text + "\n")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn and self.tty:
            self.stream.write("\n")
            self.stream.flush()


@contextlib.contextmanager
def _warnings_to_stderr() -> Iterator[None]:
    """Show warnings at once as ``cvt-casadi: warning: ...`` lines."""
    def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        print(f"cvt-casadi: warning: {message}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


def _first_line(err: BaseException) -> str:
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[0] if lines else type(err).__name__


# -- jobs ------------------------------------------------------------------------------------
def _run_step(args: argparse.Namespace) -> int:
    from .results import SimulationError, SimulationInterrupted

    params = presets.passenger_car().variator
    i_min, i_max = params.ratio_limits
    if not i_min <= args.ratio <= i_max:
        raise CliError(f"--ratio {args.ratio} is out of range: must be within "
                       f"[{i_min:.4f}, {i_max:.4f}]")
    outputs = _Outputs(args.out, args.force)
    png, csv_path = outputs.check(["step.png", "step.csv"])
    partial_csv, note = outputs.check(["step.partial.csv", "step.partial.txt"])
    start = time.perf_counter()
    try:
        res = scenarios.clamping_force_step(params, input_torque=args.torque,
                                            force_before=args.force_before,
                                            force_after=args.force_after,
                                            duration=args.duration, ratio=args.ratio)
    except SimulationInterrupted as err:
        return _interrupted(err, partial_csv, note, args.duration)
    except KeyboardInterrupt:
        return _interrupted(None, partial_csv, note, args.duration)
    except SimulationError as err:
        return _failed(err, partial_csv)
    wall = time.perf_counter() - start
    before, after = res.until(0.999), res
    figures = {
        "ratio": args.ratio,
        "input_torque_Nm": args.torque,
        "secondary_force_before_N": args.force_before,
        "secondary_force_after_N": args.force_after,
        "torque_ratio_after": after.final("torque_ratio"),
        "slip_before_percent": 100 * before.final("variator_slip"),
        "slip_after_percent": 100 * after.final("variator_slip"),
        "slip_power_after_W": after.final("variator_slip_loss"),
        "primary_speed_after_rad_s": after.final("primary_speed"),
        "secondary_speed_after_rad_s": after.final("secondary_speed"),
        "simulation_wall_time_s": wall,
    }
    fig = res.plot([("secondary_force", "primary_force"), "variator_slip", "torque_ratio",
                    ("primary_speed", "secondary_speed"), "variator_slip_loss"],
                   title="Secondary clamping-force step (passenger-car variator)")
    code = _write_all([(csv_path, res.to_csv),
                       (png, lambda p: fig.savefig(p, dpi=120, format="png"))])
    if code:
        return code
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        width = max(map(len, figures))
        for key, value in figures.items():
            print(f"{key:<{width}}  {value:.6g}")
        print(f"wrote {png} and {csv_path}")
    return 0


def _resolve_cycle(name: str) -> tuple[Any, Path | None]:
    """The drive cycle named ``name``: an existing file (any extension) or a packaged cycle."""
    from . import cycles

    path = Path(name)
    if path.is_file():
        return cycles.from_csv(path), path
    if name.lower() in cycles.names() or not (path.suffix or os.sep in name or "/" in name):
        return cycles.load(name), None
    raise CliError(f"drive-cycle file '{path}' does not exist (packaged cycles: "
                   f"{', '.join(cycles.names())})")


def _run_cycle(args: argparse.Namespace) -> int:
    from controllers.kpi import cycle_kpis, energy_balance
    from controllers.registry import CLAMPING_CHOICES, CYCLE_CONTROLLERS, cycle_controller
    from controllers.report import cycle_figures

    from .powertrain import Powertrain
    from .results import SimulationError, SimulationInterrupted

    try:
        cycle, trace = _resolve_cycle(args.name)
    except (ValueError, OSError) as err:
        raise CliError(_first_line(err)) from None
    n_points = round(cycle.duration / args.output_step) + 1
    if n_points < 2:
        raise CliError(f"--output-step {args.output_step:g} is out of range: must be <= the "
                       f"cycle's duration {cycle.duration:g} s")
    if n_points > MAX_OUTPUT_POINTS:
        raise CliError(f"--output-step {args.output_step:g} is out of range: {n_points} output "
                       f"points for {cycle.duration:g} s, at most {MAX_OUTPUT_POINTS}; use "
                       f"--output-step >= {cycle.duration / (MAX_OUTPUT_POINTS - 1):.3g}")
    entry = cycle_controller(args.controller)
    if args.clamping not in entry.clamping_choices:
        raise CliError(f"--clamping {args.clamping} is not available with --controller "
                       f"{entry.name}: it runs {list(entry.clamping_choices)}")
    default = entry.name == next(iter(CYCLE_CONTROLLERS))
    stem = (f"{cycle.name}_{args.launch}" + ("" if default else f"_{entry.name}")
            + ("" if args.clamping == CLAMPING_CHOICES[0] else f"_{args.clamping}"))
    outputs = _Outputs(args.out, args.force, [trace] if trace else [])
    paths = outputs.check([f"{stem}_{fig}.png" for fig in CYCLE_FIGURES] + [f"{stem}.csv"])
    partial_csv, note = outputs.check([f"{stem}.partial.csv", f"{stem}.partial.txt"])
    params = presets.passenger_car()
    progress = _ProgressLine(f"{cycle.name} ({args.launch}, {entry.name})", sys.stderr,
                             not args.quiet)
    start = time.perf_counter()
    try:
        with _warnings_to_stderr():
            powertrain = Powertrain(params, args.launch)
            prepared = entry.build(powertrain, args.clamping)
            built = time.perf_counter()
            res = entry.run(powertrain, cycle, prepared, args.output_step, progress)
    except SimulationInterrupted as err:
        progress.close()
        return _interrupted(err, partial_csv, note, cycle.duration)
    except KeyboardInterrupt:
        progress.close()
        return _interrupted(None, partial_csv, note, cycle.duration)
    except SimulationError as err:
        progress.close()
        return _failed(err, partial_csv)
    progress.close()
    done = time.perf_counter()
    kpis = cycle_kpis(res, params.engine)
    kpis["energy_balance_relative_residual"] = energy_balance(res, args.launch)[
        "relative_residual"]
    kpis["build_time_s"], kpis["simulation_time_s"] = built - start, done - built
    for key, value in getattr(res, "meta", {}).items():  # a sampled controller's timing
        if key.startswith("controller_time") or key in ("failures", "fallbacks"):
            kpis[key if key.startswith("controller") else f"controller_{key}"] = value
    title = (f"{cycle.name} ({args.launch.replace('_', ' ')}, {entry.name}, "
             f"{args.clamping.replace('_', ' ')} clamping):")
    jobs: list[tuple[Path, Callable[[Path], Any]]] = [(paths[-1], res.to_csv)]
    try:
        figures = cycle_figures(res, params, title)
    except KeyboardInterrupt:
        figures = None
    if figures is not None:
        jobs += [(path, lambda p, f=figures[stem]: f.savefig(p, dpi=110, format="png"))
                 for path, stem in zip(paths, CYCLE_FIGURES, strict=False)]
    code = _write_all(jobs, interrupted=figures is None)
    if code:
        return code
    if args.json:
        print(json.dumps({"controller": entry.name, "clamping": args.clamping, **kpis},
                         indent=2))
    else:
        print(f"{cycle.name}, {cycle.duration:.0f} s (max {cycle.max_speed / KMH:.1f} km/h), "
              f"launch: {args.launch}, controller: {entry.name}, clamping: {args.clamping}")
        width = max(map(len, kpis))
        for key, value in kpis.items():
            print(f"  {key:<{width}}  {value:.6g}")
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _export_model(name: str, launch: str) -> Any:
    """The library model ``name`` of ``export`` (:data:`EXPORT_MODELS`)."""
    from .powertrain import Powertrain

    car = presets.passenger_car()
    if name == "variator_bench":
        return scenarios.variator_on_power_source(car.variator)
    if name == "powertrain":
        return Powertrain(car, launch).model
    from controllers.closed_loop import closed_loop_with_kpis

    return closed_loop_with_kpis(Powertrain(car, launch))


def _run_export(args: argparse.Namespace) -> int:
    from .fmu import export_fmu

    stem = args.model + ("" if args.model == "variator_bench" else f"_{args.launch}")
    outputs = _Outputs(args.out, args.force)
    (path,) = outputs.check([f"{stem}.fmu"])
    start = time.perf_counter()
    with _warnings_to_stderr():
        model = _export_model(args.model, args.launch)
        try:
            written = export_fmu(model, path, name=stem)
        except (ValueError, RuntimeError) as err:
            raise CliError(f"export failed: {_first_line(err)}", EXIT_SOLVER) from None
    figures = {"fmu": str(written), "model": model.name, "states": model.nx,
               "inputs": model.nu, "outputs": model.ny, "parameters": model.np,
               "events": len(model.events), "size_bytes": Path(written).stat().st_size,
               "export_time_s": time.perf_counter() - start}
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print(f"wrote {written} ({figures['states']} states, {figures['inputs']} inputs, "
              f"{figures['outputs']} outputs, {figures['parameters']} parameters, "
              f"{figures['events']} events; {figures['export_time_s']:.1f} s)")
    return 0


def _write_all(jobs: Sequence[tuple[Path, Callable[[Path], Any]]], *,
               interrupted: bool = False) -> int:
    """Write the results (most important first); on Ctrl-C say what was written: 130."""
    written: list[Path] = []
    try:
        if interrupted:
            raise KeyboardInterrupt
        for path, writer in jobs:
            _Outputs.write(path, writer)
            written.append(path)
    except KeyboardInterrupt:
        # the results are complete: finish the CSV (the first job) even after Ctrl-C
        if not written and jobs:
            _Outputs.write(*jobs[0])
            written.append(jobs[0][0])
        print(f"cvt-casadi: interrupted while writing the results; written: "
              f"{', '.join(str(p) for p in written)}; not written: "
              f"{', '.join(str(p) for p, _ in jobs[len(written):]) or 'the figures'}",
              file=sys.stderr)
        return EXIT_INTERRUPT
    return 0


def _interrupted(err: Any, partial_csv: Path, note: Path, t_end: float) -> int:
    """Write what was computed before Ctrl-C (CSV and a note); one line on stderr; 130."""
    partial = getattr(err, "partial", None)
    if partial is None or len(partial) == 0:
        print("cvt-casadi: interrupted before any result was computed; nothing written",
              file=sys.stderr)
        return EXIT_INTERRUPT
    t_reached = float(partial.t[-1])
    _Outputs.write(partial_csv, partial.to_csv)
    _Outputs.write(note, lambda p: p.write_text(
        f"Interrupted by the user (SIGINT) at t = {t_reached:g} s of {t_end:g} s.\n"
        f"{partial_csv.name} holds the {len(partial)} output points computed up to then; "
        "no KPIs or figures were produced.\n", encoding="utf-8"))
    print(f"cvt-casadi: interrupted at t = {t_reached:g} s of {t_end:g} s; partial result "
          f"written to {partial_csv} (see {note.name})", file=sys.stderr)
    return EXIT_INTERRUPT


def _failed(err: Any, partial_csv: Path) -> int:
    """A solver failure: write the partial result, one line on stderr, exit 1."""
    where = ""
    if err.partial is not None and len(err.partial):
        _Outputs.write(partial_csv, err.partial.to_csv)
        where = f"; partial result up to t = {float(err.partial.t[-1]):g} s in {partial_csv}"
    print(f"cvt-casadi: error: {_first_line(err)}{where}", file=sys.stderr)
    return EXIT_SOLVER


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cvt-casadi`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments without the program name (default ``sys.argv[1:]``).
    """
    import matplotlib

    matplotlib.use("Agg")
    args = _parser().parse_args(argv)
    try:
        if args.command == "step":
            return _run_step(args)
        if args.command == "cycle":
            return _run_cycle(args)
        if args.command == "export":
            return _run_export(args)
    except CliError as err:
        print(f"cvt-casadi: error: {err}", file=sys.stderr)
        return err.code
    except KeyboardInterrupt:
        print("cvt-casadi: interrupted; nothing written", file=sys.stderr)
        return EXIT_INTERRUPT
    return EXIT_USAGE  # pragma: no cover - argparse enforces a known command


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
