"""Benchmark: generated C code (``cvt_casadi.codegen``) against the Python-called Functions.

Per Function: the size of the generated C file, the generation and compile time (system C
compiler), and the time of one call of the compiled ``casadi.external`` and of the original
CasADi Function (both called from Python with numbers, median over ``--repeats`` of a loop of
calls), the ratio ``python_over_c`` (> 1: the compiled code is faster), and for the model
Functions the same for a batch of 1000 points (``F.map(1000)``, where Python's call overhead
is paid once).  The compiled result is checked equal to the Python one (max relative
difference reported).

Cases:

* ``bench_variator``: ``scenarios.variator_on_power_source`` dae / output / jacobian Functions;
* ``powertrain``: ``Powertrain(passenger_car(), initial_speed=15, initial_ratio=0.9)`` the same;
* ``discretize``: the Powertrain's ``rk4`` step at dt = 10 ms with 10 sub-steps;
* ``nmpc``: the ratio NMPC (``controllers.nmpc.RatioNMPC``, horizon ``--horizon``, RK4
  sub-steps ``--substeps``), for ``ipopt`` (generated C calling the Ipopt library of the
  casadi package) and ``sqp_rti`` (``sqpmethod`` + ``qrqp``, all C): the whole step
  ``MPCStep.function`` compiled at ``-O0`` and ``-O2``, and the NLP Functions the solver calls
  (``nlp_functions``) at ``-O2``.  The step is called cold (initial guess) and warm-started
  (the shifted solution of the cold step).

Run: ``python benchmarks/bench_codegen.py [--repeats 7] [--quick] [--horizon 5] [--substeps 1]``
(``--quick``: 3 repeats, no ``-O2`` build of the NMPC steps).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

import casadi as cs
import numpy as np
from _common import environment, median_time

import cvt_casadi as cc
from controllers.nmpc import RatioNMPC, RatioNMPCSettings, example_step_arguments
from cvt_casadi import codegen, presets, scenarios
from cvt_casadi.powertrain import Powertrain

O2 = ("-O2", "-fPIC", "-shared")
O0 = ("-O0", "-fPIC", "-shared")
BATCH = 1000


def _max_rel(python: cs.Function, compiled: cs.Function, args: list) -> float:
    worst = 0.0
    for a, b in zip(python.call(args), compiled.call(args), strict=True):
        a, b = np.array(cs.densify(a), float), np.array(cs.densify(b), float)
        if a.size:
            worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300))))
    return worst


def _build(functions: list, directory: pathlib.Path, name: str, flags) -> tuple:
    t0 = time.perf_counter()
    c_file = codegen.generate_c(functions, directory, name)
    t1 = time.perf_counter()
    so = codegen.compile_shared(c_file, flags=flags)
    t2 = time.perf_counter()
    return c_file, so, t1 - t0, t2 - t1


def _function_block(f: cs.Function, so, args: list, repeats: int, inner: int,
                    batch: bool) -> dict:
    ext = codegen.load_external(f.name(), so)
    py_s = median_time(lambda: f.call(args), repeats, inner)
    c_s = median_time(lambda: ext.call(args), repeats, inner)
    out = {"instructions": int(f.n_instructions()) if f.is_a("SXFunction") else None,
           "max_rel_difference": _max_rel(f, ext, args),
           "call_python_s": py_s, "call_c_s": c_s, "python_over_c": py_s / c_s}
    if batch:
        many = [np.repeat(np.asarray(a, float).reshape(-1, 1), BATCH, axis=1) for a in args]
        fm, em = f.map(BATCH), ext.map(BATCH)
        pm = median_time(lambda: fm.call(many), repeats, 1)
        cm = median_time(lambda: em.call(many), repeats, 1)
        out.update({"map1000_python_s": pm, "map1000_c_s": cm, "map1000_python_over_c": pm / cm})
    return out


def _file_block(name, c_file, gen_s, comp_s, flags) -> dict:
    return {"c_file": c_file.name, "c_bytes": c_file.stat().st_size,
            "generate_s": gen_s, "compile_s": comp_s, "flags": list(flags)}


def _model_case(model, inputs: dict, directory, repeats: int) -> dict:
    functions = codegen.model_functions(model)
    args = [model.default_vector("state"), model.default_vector("algebraic"),
            model.vector("input", inputs), model.default_vector("parameter")]
    block = {}
    for f in functions:  # one file per Function: its own size and compile time
        c_file, so, g, c = _build([f], directory, f.name(), O2)
        block[f.name()] = {**_file_block(f.name(), c_file, g, c, O2),
                           **_function_block(f, so, args, repeats, 2000, True)}
    return block


def _nmpc_case(solver: str, horizon: int, substeps: int, directory, repeats: int,
               quick: bool) -> dict:
    car = presets.passenger_car()
    t0 = time.perf_counter()
    ctrl = RatioNMPC(car, RatioNMPCSettings(horizon=horizon, substeps=substeps, solver=solver,
                                            time_limit=10.0))
    build_s = time.perf_counter() - t0
    mpc, nlp = ctrl.mpc, ctrl.mpc.nlp
    cold, P = example_step_arguments(ctrl)
    warm_args = [*cold[:4], np.array(mpc.function.call(cold)[3]).ravel()]
    f = mpc.function
    out = {"python_build_s": build_s, "n_w": nlp.n_w, "n_g": nlp.n_g,
           "nlp_symbol_type": nlp.symbol_type, "step": {}}
    for label, flags in (("O0", O0),) + (() if quick else (("O2", O2),)):
        c_file, so, g, c = _build([f], directory, f"step_{solver}_{label}", flags)
        entry = _file_block(f.name(), c_file, g, c, flags)
        entry["links"] = codegen.casadi_flags(c_file)
        entry["cold"] = _function_block(f, so, cold, repeats, 5, False)
        entry["warm"] = _function_block(f, so, warm_args, repeats, 5, False)
        out["step"][label] = entry
    pieces = codegen.nlp_functions(mpc.solver)
    c_file, so, g, c = _build(pieces, directory, f"nlp_{solver}", O2 if not quick else O0)
    out["nlp_pieces"] = {"file": _file_block("nlp", c_file, g, c, O2 if not quick else O0)}
    w = cold[4][:nlp.n_w]
    for piece in pieces:
        args = [w, P] + ([1.0, np.ones(nlp.n_g)] if piece.n_in() == 4 else [])
        out["nlp_pieces"][piece.name()] = _function_block(piece, so, args, repeats, 200, False)
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=None, help="timing repeats (7)")
    parser.add_argument("--quick", action="store_true",
                        help="3 repeats, NMPC steps at -O0 only")
    parser.add_argument("--horizon", type=int, default=5, help="NMPC horizon N (5)")
    parser.add_argument("--substeps", type=int, default=1, help="NMPC RK4 sub-steps (1)")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 7)
    if repeats < 1:
        parser.error(f"--repeats = {repeats} must be >= 1")
    car = presets.passenger_car()
    vehicle = Powertrain(car, initial_speed=15.0, initial_ratio=0.9).model
    car_inputs = {"throttle": 0.25, "primary_pressure_command": 1.1e6,
                  "secondary_pressure_command": 1.5e6, "lockup_command": 1.0}
    bench = scenarios.variator_on_power_source(car.variator, initial_ratio=1.2)
    result = {"benchmark": "codegen", "environment": environment(), "repeats": repeats,
              "compiler": "cc"}
    with tempfile.TemporaryDirectory() as tmp:
        directory = pathlib.Path(tmp)
        result["bench_variator"] = _model_case(
            bench, {"primary_force": 1.15e4, "secondary_force": 1.0e4}, directory, repeats)
        result["powertrain"] = _model_case(vehicle, car_inputs, directory, repeats)
        step = cc.discretize(vehicle, 0.01, "rk4", substeps=10)
        c_file, so, g, c = _build([step], directory, "car_rk4_10", O2)
        step_args = [vehicle.default_vector("state"), vehicle.vector("input", car_inputs),
                     vehicle.default_vector("parameter")]
        result["discretize"] = {step.name(): {**_file_block(step.name(), c_file, g, c, O2),
                                              **_function_block(step, so, step_args, repeats,
                                                                500, True)}}
        result["nmpc"] = {"horizon": args.horizon, "substeps": args.substeps}
        for solver in ("ipopt", "sqp_rti"):
            result["nmpc"][solver] = _nmpc_case(solver, args.horizon, args.substeps,
                                                directory, repeats, args.quick)
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
