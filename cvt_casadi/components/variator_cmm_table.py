"""Thrust-ratio and creep-gain table of the CMM model for the control-oriented variator.

``python -m cvt_casadi.components.variator_cmm_table`` regenerates
``components/data/cmm_thrust_ratio.csv`` from :func:`cvt_casadi.presets.passenger_car_cmm` on
the seed 004 car's geometry (one :func:`cvt_casadi.sweep.sweep` point per ratio row, each
row solved by continuation in the torque ratio, :func:`variator_cmm.table_row`).

:func:`interpolants` turns the stored table into two CasADi B-spline interpolants (cubic,
``cs.interpolant(..., "bspline", ...)``: continuous first and second derivatives) of
``ln kappa(i, tau)`` and ``k_c(i, tau)``, used by ``shift_law = "cmm"`` in
:mod:`cvt_casadi.components.variator`.  Outside the table the arguments are clamped to its
edges (the thrust ratio is held; beyond the torque-ratio range the weaker pulley is close to
gross slip, where the CMM model has no steady solution).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

from . import variator_cmm

TABLE_FILE = "cmm_thrust_ratio.csv"
RATIO_GRID = (0.40, 2.50, 36)
"""Geometric ratios of the rows: ``geomspace(0.40, 2.50, 36)`` (the car's range
0.440-2.440 plus the reach of the smooth end stops)."""
TORQUE_RATIO_GRID = (-0.50, 0.80, 27)
"""Torque ratios ``linspace(-0.5, 0.8, 27)``: inside the CMM gross-slip limits at every row
(the weakest rows, in low, slip at tau = +0.84 and -0.60 with the car preset)."""
COLUMNS = ("ratio", "torque_ratio", "thrust_ratio", "creep_coefficient", "tension_ratio")


def ratio_axis(grid: tuple = RATIO_GRID) -> np.ndarray:
    """Ratio values of the table rows [-].

    Parameters
    ----------
    grid : tuple
        ``(first [-], last [-], count)`` of the axis.
    """
    return np.geomspace(grid[0], grid[1], int(grid[2]))


def torque_ratio_axis(grid: tuple = TORQUE_RATIO_GRID) -> np.ndarray:
    """Torque-ratio values of the table columns [-].

    Parameters
    ----------
    grid : tuple
        ``(first [-], last [-], count)`` of the axis.
    """
    return np.linspace(grid[0], grid[1], int(grid[2]))


def _row(ratio: float, torque_ratios: list[float], params: Any, belt_length: float,
         center_distance: float) -> list[dict[str, float]]:
    return variator_cmm.table_row(ratio, torque_ratios, params, belt_length, center_distance)


def generate(params: Any = None, variator: Any = None, *, ratios: Any = None,
             torque_ratios: Any = None, executor: Any = None,
             progress: bool | None = None) -> dict[str, Any]:
    """Tabulate the CMM thrust ratio and creep coefficient through :func:`sweep`.

    Returns ``{"ratio": (n,), "torque_ratio": (m,), "thrust_ratio": (n, m),
    "creep_coefficient": (n, m), "tension_ratio": (n, m), "wall_time": s, "geometry": ...}``.
    Raises :class:`variator_cmm.CMMSolveError` naming the failed rows (with the rows computed).

    Parameters
    ----------
    params : CMMParams, optional
        CMM parameters (default :func:`cvt_casadi.presets.passenger_car_cmm`).
    variator : VariatorParams, optional
        Geometry the table is computed on (default
        :func:`cvt_casadi.presets.passenger_car_variator`).
    ratios : array_like, optional
        Ratio axis [-] (default :func:`ratio_axis`).
    torque_ratios : array_like, optional
        Torque-ratio axis [-] (default :func:`torque_ratio_axis`).
    executor : concurrent.futures.Executor or dask client, optional
        Where the rows run (:func:`cvt_casadi.sweep.sweep`; default local processes).
    progress : bool, optional
        Show a progress bar (default: when the output is a terminal).
    """
    from .. import presets
    from ..sweep import sweep

    params = presets.passenger_car_cmm() if params is None else params
    variator = presets.passenger_car_variator() if variator is None else variator
    ratios = ratio_axis() if ratios is None else np.asarray(ratios, float)
    taus = torque_ratio_axis() if torque_ratios is None else np.asarray(torque_ratios, float)
    func = functools.partial(_row, torque_ratios=[float(t) for t in taus], params=params,
                             belt_length=variator.belt_length,
                             center_distance=variator.center_distance)
    result = sweep(func, [{"ratio": float(r)} for r in ratios], executor=executor,
                   progress=progress, description="cmm thrust-ratio table")
    failed = [p for p in result.points if not p.ok]
    table = {name: np.full((len(ratios), len(taus)), np.nan) for name in COLUMNS[2:]}
    for p in result.points:
        if p.ok:
            for j, entry in enumerate(p.value):
                for name in COLUMNS[2:]:
                    table[name][p.index, j] = entry[name]
    if failed:
        raise variator_cmm.CMMSolveError(
            "cmm table: rows at ratio " + ", ".join(f"{p.args['ratio']:.4g}" for p in failed)
            + f" failed; first error: {failed[0].error!r}", {"table": table})
    return {"ratio": ratios, "torque_ratio": taus, **table, "wall_time": result.wall_time,
            "geometry": {"belt_length": variator.belt_length,
                         "center_distance": variator.center_distance}}


def write(table: dict[str, Any], path: Path, params: Any) -> None:
    """Write ``table`` as CSV with a JSON header line (geometry and CMM parameters).

    Parameters
    ----------
    table : dict
        The result of :func:`generate`.
    path : pathlib.Path
        CSV file to write.
    params : CMMParams
        CMM parameters of the table (written to the header).
    """
    header = {"geometry": table["geometry"], "cmm": params.to_dict(),
              "generator": "python -m cvt_casadi.components.variator_cmm_table"}
    lines = ["# " + json.dumps(header, sort_keys=True), ",".join(COLUMNS)]
    for a, r in enumerate(table["ratio"]):
        for b, t in enumerate(table["torque_ratio"]):
            lines.append(",".join(repr(float(v)) for v in (
                r, t, table["thrust_ratio"][a, b], table["creep_coefficient"][a, b],
                table["tension_ratio"][a, b])))
    path.write_text("\n".join(lines) + "\n")


@functools.cache
def load_table() -> dict[str, Any]:
    """The stored table: axes, 2-D arrays and the header (geometry, CMM parameters)."""
    text = resources.files("cvt_casadi.components").joinpath("data", TABLE_FILE).read_text()
    first, rest = text.split("\n", 1)
    header = json.loads(first[2:])
    data = np.loadtxt(rest.splitlines()[1:], delimiter=",")
    ratios, taus = np.unique(data[:, 0]), np.unique(data[:, 1])
    shape = (len(ratios), len(taus))
    out = {"ratio": ratios, "torque_ratio": taus, "header": header}
    for k, name in enumerate(COLUMNS[2:], start=2):
        out[name] = data[:, k].reshape(shape)
    return out


@functools.cache
def combined_interpolant() -> cs.Function:
    """One B-spline of ``(ratio, torque_ratio)`` with outputs ``[ln kappa, k_c]``, clamped.

    Both quantities share the grid, so a single call serves the shift law (one call node in
    a symbolic model instead of two).
    """
    table = load_table()
    grid = [table["ratio"].tolist(), table["torque_ratio"].tolist()]
    # cs.interpolant with m outputs: values ordered output-fastest, then the first axis
    values = np.stack([np.log(table["thrust_ratio"]), table["creep_coefficient"]], axis=-1)
    spline = cs.interpolant("cmm_table_spline", "bspline", grid,
                            values.transpose(1, 0, 2).ravel().tolist())
    i, t = cs.SX.sym("ratio"), cs.SX.sym("torque_ratio")
    ic = cs.fmin(cs.fmax(i, grid[0][0]), grid[0][-1])
    tc = cs.fmin(cs.fmax(t, grid[1][0]), grid[1][-1])
    return cs.Function("cmm_table", [i, t], [spline(cs.vertcat(ic, tc))],
                       ["ratio", "torque_ratio"], ["log_thrust_ratio_and_creep_coefficient"])


@functools.cache
def interpolants() -> tuple[cs.Function, cs.Function]:
    """B-spline interpolants ``(ln kappa, k_c)`` of ``(ratio, torque_ratio)``, clamped."""
    both = combined_interpolant()
    i, t = cs.SX.sym("ratio"), cs.SX.sym("torque_ratio")
    out = both(i, t)
    return (cs.Function("cmm_log_thrust_ratio", [i, t], [out[0]], ["ratio", "torque_ratio"],
                        ["cmm_log_thrust_ratio"]),
            cs.Function("cmm_creep_coefficient", [i, t], [out[1]], ["ratio", "torque_ratio"],
                        ["cmm_creep_coefficient"]))


#: degrees in ``(ln i, tau)`` of the smooth surrogate (:func:`smooth_table`)
SMOOTH_DEGREES = (5, 5)


@functools.cache
def smooth_coefficients(degrees: tuple[int, int] = SMOOTH_DEGREES) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Least-squares polynomial coefficients of ``ln kappa`` and ``ln k_c`` in
    ``(ln i, tau)`` over the stored table, shape ``(degrees[0] + 1, degrees[1] + 1)`` each.

    Parameters
    ----------
    degrees : tuple of int
        Polynomial degrees in ``ln(ratio)`` and in the torque ratio.
    """
    table = load_table()
    s, t = np.meshgrid(np.log(table["ratio"]), table["torque_ratio"], indexing="ij")
    powers = [(a, b) for a in range(degrees[0] + 1) for b in range(degrees[1] + 1)]
    basis = np.stack([(s**a * t**b).ravel() for a, b in powers], axis=1)
    out = []
    for values in (np.log(table["thrust_ratio"]), np.log(table["creep_coefficient"])):
        coef, *_ = np.linalg.lstsq(basis, values.ravel(), rcond=None)
        out.append(coef.reshape(degrees[0] + 1, degrees[1] + 1))
    return out[0], out[1]


def smooth_fit_residuals(degrees: tuple[int, int] = SMOOTH_DEGREES) -> dict[str, float]:
    """Max and rms residual of :func:`smooth_table` on the table's points (``ln kappa``,
    ``ln k_c``).

    Parameters
    ----------
    degrees : tuple of int
        Polynomial degrees in ``ln(ratio)`` and in the torque ratio.
    """
    table = load_table()
    r, t = np.meshgrid(table["ratio"], table["torque_ratio"], indexing="ij")
    log_kappa, creep = smooth_table(r, t, degrees)
    res = {"log_thrust_ratio": log_kappa - np.log(table["thrust_ratio"]),
           "log_creep_coefficient": np.log(creep) - np.log(table["creep_coefficient"])}
    out = {}
    for name, err in res.items():
        out[f"{name}_max"] = float(np.max(np.abs(err)))
        out[f"{name}_rms"] = float(np.sqrt(np.mean(err**2)))
    return out


def smooth_table(ratio: Any, torque_ratio: Any, degrees: tuple[int, int] = SMOOTH_DEGREES
                 ) -> tuple[Any, Any]:
    """Smooth surrogate of the CMM table: ``(ln kappa, k_c)`` from polynomials in
    ``(ln i, tau)`` fitted by least squares to the stored table (:func:`smooth_coefficients`).

    Explicit expressions (no interpolant call), analytic in both arguments: for prediction models
    of optimisers, where the B-spline through the table's numerical scatter (``k_c`` wiggles of
    about 10 % between neighbouring points near gross slip; :func:`smooth_fit_residuals`) and its
    clamped edges stall Newton steps.  ``tau`` is smoothly clamped to the table's range (width
    0.02); the ratio is not (its range covers the end stops).

    Parameters
    ----------
    ratio : float, array or casadi expression
        Geometric ratio [-].
    torque_ratio : float, array or casadi expression
        Torque ratio ``tau`` [-].
    degrees : tuple of int
        Polynomial degrees in ``ln(ratio)`` and in the torque ratio.
    """
    from .._math import backend, smooth_clamp

    m = backend(ratio, torque_ratio)
    lo, hi = TORQUE_RATIO_GRID[0], TORQUE_RATIO_GRID[1]
    s, t = m.log(ratio), smooth_clamp(torque_ratio, lo, hi, 0.02)
    values = []
    for coef in smooth_coefficients(degrees):
        acc = 0.0
        for a in range(coef.shape[0] - 1, -1, -1):  # Horner in s of Horner in t
            row = 0.0
            for b in range(coef.shape[1] - 1, -1, -1):
                row = row * t + float(coef[a, b])
            acc = acc * s + row
        values.append(acc)
    return values[0], m.exp(values[1])


def check_geometry(belt_length: Any, center_distance: Any, friction_coefficient: Any = None,
                   sheave_half_angle: Any = None) -> None:
    """Raise ``ValueError`` unless geometry, friction coefficient and sheave angle are the
    table's (the wrap angles depend on the geometry; the torque-ratio axis is normalised by
    the friction coefficient and the sheave angle of the generating run).

    The geometry cannot be symbolic.  A symbolic friction coefficient or sheave angle (model
    mismatch studies) is accepted: it moves the operating point on the normalised torque-ratio
    axis of the stored map, whose shape stays that of the table's values (an approximation).

    Parameters
    ----------
    belt_length : float
        Belt pitch length of the model [m].
    center_distance : float
        Centre distance of the model [m].
    friction_coefficient : float or casadi expression, optional
        Friction coefficient ``mu`` of the model [-] (symbolic accepted).
    sheave_half_angle : float or casadi expression, optional
        Sheave half-angle ``beta`` of the model [rad] (symbolic accepted).
    """
    header = load_table()["header"]
    geo = header["geometry"]
    values = (("belt_length", belt_length, geo.get("belt_length"), "m"),
              ("center_distance", center_distance, geo.get("center_distance"), "m"),
              ("friction_coefficient", friction_coefficient,
               header["cmm"].get("friction_coefficient"), "-"),
              ("sheave_half_angle", sheave_half_angle, header["cmm"].get("sheave_half_angle"),
               "rad"))
    for name, value, stored, unit in values:
        if value is None or stored is None:
            continue
        if isinstance(value, (cs.SX, cs.MX)):
            if name in ("belt_length", "center_distance"):
                raise ValueError(f"VariatorParams.{name} cannot be symbolic with shift_law = "
                                 "'cmm': the CMM table is computed for one geometry")
            continue
        if not math.isclose(float(value), stored, rel_tol=1e-9):
            raise ValueError(
                f"VariatorParams.{name} = {float(value)!r} {unit} does not match the CMM "
                f"table's {stored!r} {unit}: shift_law = 'cmm' needs a table for these values "
                "(python -m cvt_casadi.components.variator_cmm_table)")


def main(argv: list[str] | None = None) -> int:
    """Regenerate the stored table (or write it elsewhere with ``--output``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).
    """
    from .. import presets

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).with_name("data") / TABLE_FILE
    parser.add_argument("--output", type=Path, default=default)
    parser.add_argument("--serial", action="store_true", help="run in this process")
    args = parser.parse_args(argv)
    params = presets.passenger_car_cmm()
    table = generate(params, executor="serial" if args.serial else None)
    write(table, args.output, params)
    print(f"wrote {args.output} ({table['thrust_ratio'].size} points, "
          f"{table['wall_time']:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
