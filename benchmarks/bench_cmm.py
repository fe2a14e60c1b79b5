"""CMM thrust-ratio map: tabulation time through cvt_casadi.sweep and interpolant evaluation.

Run as ``python benchmarks/bench_cmm.py [--quick] [--repeats N]``; prints JSON.  The table
is tabulated on a ``rows x cols`` grid (40 x 40 by default, 8 x 8 with ``--quick``) on the
local process pool (2 cores here) and serially, once each; the interpolant is timed per
scalar call (numeric ``cs.Function`` call) and as a mapped batch of 10^5 points (medians
over ``--repeats``).  ``wltc_closed_loop``: the WLTC closed loop (torque converter, 1 s grid,
model built once) with the fitted (``ide``) and the CMM (``cmm``) shift law, medians of 3 runs
(1 with ``--quick``), and their ratio (issue 10 aims at no more than 1.2).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import environment, median_time, parse_run_options

from cvt_casadi.components import variator_cmm_table as table


def _wltc(repeats: int) -> dict:
    """WLTC closed loop (torque converter, 1 s grid) with the fitted and the CMM shift law."""
    from controllers.closed_loop import closed_loop_with_kpis, run_cycle
    from cvt_casadi import presets
    from cvt_casadi.powertrain import Powertrain

    car = presets.passenger_car()
    out = {}
    for law in ("ide", "cmm"):
        c = car.replace(variator=car.variator.replace(shift_law=law))
        plant = Powertrain(c)
        model = closed_loop_with_kpis(plant)
        run_cycle(plant, "wltc_class3b", model=model)  # first run: integrators built
        out[f"{law}_median_s"] = median_time(
            lambda plant=plant, model=model: run_cycle(plant, "wltc_class3b", model=model),
            repeats)
    out["cmm_over_ide"] = out["cmm_median_s"] / out["ide_median_s"]
    return out


def main(argv=None) -> int:
    args, repeats = parse_run_options(__doc__, argv, repeats=5, quick_repeats=3,
                                      repeats_help="repeats of each timing (median)",
                                      quick_help="8 x 8 table instead of 40 x 40")
    rows, cols = (8, 8) if args.quick else (40, 40)
    ratios = np.geomspace(0.40, 2.50, rows)
    taus = np.linspace(-0.5, 0.8, cols)
    # the table timings are single runs (minutes each); the interpolant's are medians
    pool = median_time(lambda: table.generate(ratios=ratios, torque_ratios=taus,
                                               progress=False), 1)
    serial = median_time(lambda: table.generate(ratios=ratios, torque_ratios=taus,
                                                 executor="serial", progress=False), 1)
    log_k, _ = table.interpolants()
    n_calls = 2000
    per_call = median_time(lambda: [log_k(1.1, 0.3) for _ in range(n_calls)],
                            repeats) / n_calls
    batch = 100_000
    mapped = log_k.map(batch)
    i = np.random.default_rng(0).uniform(0.45, 2.4, batch)
    t = np.random.default_rng(1).uniform(-0.4, 0.7, batch)
    per_batch = median_time(lambda: mapped(i, t), repeats)
    print(json.dumps({
        "benchmark": "cmm", "environment": environment(), "repeats": repeats,
        "table": {"rows": rows, "cols": cols, "points": rows * cols,
                  "pool_wall_s": pool, "serial_wall_s": serial,
                  "speedup_pool_vs_serial": serial / pool,
                  "per_point_ms_pool": 1e3 * pool / (rows * cols)},
        "interpolant": {"scalar_call_us": 1e6 * per_call,
                        "mapped_batch_points": batch, "mapped_batch_s": per_batch,
                        "mapped_per_point_ns": 1e9 * per_batch / batch,
                        "ratio_scalar_vs_mapped_per_point": per_call / (per_batch / batch)},
        "wltc_closed_loop": _wltc(1 if args.quick else 3),
    }, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
