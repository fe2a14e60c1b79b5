"""The ``cvt-casadi`` command line.

``cvt-casadi step`` simulates a secondary clamping-force step on the control-oriented
variator of the passenger-car preset, prints key figures and writes plots and CSV.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from . import __version__, presets, scenarios


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is out of range: must be > 0")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cvt-casadi",
        description="Physics-based, differentiable CVT powertrain models on CasADi.")
    parser.add_argument("--version", action="version", version=f"cvt-casadi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    step = sub.add_parser(
        "step", help="secondary clamping-force step on the passenger-car variator",
        description="Simulate a secondary clamping-force step at constant input torque with "
                    "the ratio held by the equilibrium primary force; print key figures and "
                    "write step.png and step.csv.")
    step.add_argument("--torque", type=_positive, default=60.0, help="input torque [N m]")
    step.add_argument("--force-before", type=_positive, default=15e3,
                      help="secondary force before the step [N]")
    step.add_argument("--force-after", type=_positive, default=6.5e3,
                      help="secondary force after the step [N]")
    step.add_argument("--ratio", type=_positive, default=1.0, help="geometric ratio [-]")
    step.add_argument("--duration", type=_positive, default=3.0, help="run length [s]")
    step.add_argument("--out", type=Path, default=Path("cvt_out"), help="output folder")
    step.add_argument("--json", action="store_true", help="print the figures as JSON")
    return parser


def _run_step(args: argparse.Namespace) -> int:
    params = presets.passenger_car().variator
    i_min, i_max = params.ratio_limits
    if not i_min <= args.ratio <= i_max:
        print(f"error: --ratio {args.ratio} is out of range: must be within "
              f"[{i_min:.4f}, {i_max:.4f}]", file=sys.stderr)
        return 2
    start = time.perf_counter()
    res = scenarios.clamping_force_step(params, input_torque=args.torque,
                                        force_before=args.force_before,
                                        force_after=args.force_after,
                                        duration=args.duration, ratio=args.ratio)
    wall = time.perf_counter() - start
    before, after = res.until(0.999), res
    figures = {
        "ratio": args.ratio,
        "input_torque_Nm": args.torque,
        "secondary_force_before_N": args.force_before,
        "secondary_force_after_N": args.force_after,
        "torque_ratio_after": after.final("torque_ratio"),
        "slip_before_percent": 100 * before.final("slip"),
        "slip_after_percent": 100 * after.final("slip"),
        "slip_power_after_W": after.final("slip_power"),
        "primary_speed_after_rad_s": after.final("primary_speed"),
        "secondary_speed_after_rad_s": after.final("secondary_speed"),
        "simulation_wall_time_s": wall,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    fig = res.plot([("secondary_force", "primary_force"), "slip", "torque_ratio",
                    ("primary_speed", "secondary_speed"), "slip_power"],
                   title="Secondary clamping-force step (passenger-car variator)")
    fig.savefig(args.out / "step.png", dpi=120)
    res.to_csv(args.out / "step.csv")
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        width = max(map(len, figures))
        for key, value in figures.items():
            print(f"{key:<{width}}  {value:.6g}")
        print(f"wrote {args.out / 'step.png'} and {args.out / 'step.csv'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cvt-casadi`` console script."""
    import matplotlib

    matplotlib.use("Agg")
    args = _parser().parse_args(argv)
    if args.command == "step":
        return _run_step(args)
    return 2  # pragma: no cover - argparse enforces a known command


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
