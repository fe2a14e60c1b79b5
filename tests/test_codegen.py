"""Generated C code (cvt_casadi.codegen): compiled with the system C compiler, loaded as
``casadi.external`` and compared with the Python-called Functions at random points."""

from __future__ import annotations

import shutil

import casadi as cs
import numpy as np
import pytest

import cvt_casadi as cc
from controllers.nmpc import RatioNMPC, RatioNMPCSettings, example_step_arguments
from cvt_casadi import codegen, presets, scenarios
from cvt_casadi.powertrain import Powertrain

pytestmark = pytest.mark.skipif(shutil.which("cc") is None,
                                reason="no C compiler 'cc' on PATH: generated C cannot be "
                                       "compiled")

CAR = presets.passenger_car()
RTOL = 1e-12
#: the NMPC steps' C (megabytes of straight-line code) compiles in ~3 s at -O0, ~20 s at -O2
FAST = ("-O0", "-fPIC", "-shared")


def _assert_same(python: cs.Function, compiled: cs.Function, args: list) -> None:
    """Every output of ``compiled`` equals ``python``'s to RTOL (relative), all finite."""
    expected, got = python.call(args), compiled.call(args)
    assert len(expected) == len(got) == python.n_out()
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert a.sparsity() == b.sparsity(), python.name_out(k)
        a, b = np.array(cs.densify(a), float), np.array(cs.densify(b), float)
        assert np.all(np.isfinite(a)), (python.name(), python.name_out(k))
        np.testing.assert_allclose(b, a, rtol=RTOL, atol=0.0,
                                   err_msg=f"{python.name()}: {python.name_out(k)}")


def _random_points(model, inputs: dict, count: int, seed: int) -> list[list[np.ndarray]]:
    """States: start values + 5 % of their nominal, random; inputs within 5 % of ``inputs``."""
    rng = np.random.default_rng(seed)
    x0 = model.default_vector("state")
    x_nom = model.nominal_vector("state")
    u0 = model.vector("input", inputs)
    z0 = model.default_vector("algebraic")
    p = model.default_vector("parameter")
    points = []
    for _ in range(count):
        x = x0 + 0.05 * x_nom * rng.uniform(-1.0, 1.0, x0.size)
        u = u0 * (1.0 + 0.05 * rng.uniform(-1.0, 1.0, u0.size))
        points.append([x, z0, u, p])
    return points


@pytest.fixture(scope="module")
def car_model():
    return Powertrain(CAR, initial_speed=15.0, initial_ratio=0.9).model


CAR_INPUTS = {"throttle": 0.25, "primary_pressure_command": 1.1e6,
              "secondary_pressure_command": 1.5e6, "lockup_command": 1.0}


@pytest.mark.parametrize("plant", ["powertrain", "bench_variator"])
def test_model_functions_compiled_equal_python(plant, car_model, tmp_path):
    if plant == "powertrain":
        model, inputs = car_model, CAR_INPUTS
    else:
        model = scenarios.variator_on_power_source(CAR.variator, initial_ratio=1.2)
        inputs = {"primary_force": 1.15e4, "secondary_force": 1.0e4}
    functions = codegen.model_functions(model)
    assert [f.name() for f in functions] == [model.dae_function.name(),
                                             model.output_function.name(),
                                             model.jacobian_function.name()]
    c_file = codegen.generate_c(functions, tmp_path, "model_fns")
    assert c_file.is_file() and c_file.with_suffix(".h").is_file()
    so = codegen.compile_shared(c_file)
    for f in functions:
        compiled = codegen.load_external(f.name(), so)
        assert compiled.name_in() == f.name_in() and compiled.name_out() == f.name_out()
        for args in _random_points(model, inputs, 5, seed=3):
            _assert_same(f, compiled, args)


def test_discretize_step_compiled_equal_python(car_model, tmp_path):
    step = cc.discretize(car_model, 0.01, "rk4", substeps=10)
    so = codegen.compile_shared(codegen.generate_c(step, tmp_path, "car_step"))
    compiled = codegen.load_external(step.name(), so)
    for x, _z, u, p in _random_points(car_model, CAR_INPUTS, 5, seed=7):
        _assert_same(step, compiled, [x, u, p])
    # the compiled step is a Function like any other: map it over a batch
    batch = np.column_stack([car_model.default_vector("state")] * 4)
    u = np.column_stack([car_model.vector("input", CAR_INPUTS)] * 4)
    p = np.column_stack([car_model.default_vector("parameter")] * 4)
    np.testing.assert_allclose(np.array(compiled.map(4)(batch, u, p)[0]),
                               np.array(step.map(4)(batch, u, p)[0]), rtol=RTOL, atol=0.0)


def _nmpc_case(solver: str):
    """The ratio NMPC at N = 5 (one RK4 sub-step) and one step's arguments (cold start)."""
    ctrl = RatioNMPC(CAR, RatioNMPCSettings(horizon=5, substeps=1, solver=solver,
                                            time_limit=10.0))  # no time-out in the comparison
    args, P = example_step_arguments(ctrl)
    return ctrl.mpc, args, P


@pytest.mark.parametrize("solver", ["ipopt", "sqp_rti"])
def test_nmpc_step_compiled_equal_python(solver, tmp_path):
    mpc, args, _P = _nmpc_case(solver)
    c_file = codegen.generate_c(mpc.function, tmp_path, f"step_{solver}")
    assert (codegen.casadi_flags(c_file) != []) == (solver == "ipopt")  # links libipopt
    compiled = codegen.load_external("mpc_step", codegen.compile_shared(c_file, flags=FAST))
    _assert_same(mpc.function, compiled, args)
    # the step moves the pressures: a real solve, not the warm start handed back
    u0 = np.array(compiled.call(args)[0]).ravel()
    assert np.max(np.abs(u0 - args[1])) > 1e4
    # warm-started second step (the shifted solution) agrees too
    args2 = [*args[:4], np.array(compiled.call(args)[3]).ravel()]
    _assert_same(mpc.function, compiled, args2)


def test_nlp_pieces_compiled_equal_python(tmp_path):
    mpc, args, P = _nmpc_case("ipopt")
    pieces = codegen.nlp_functions(mpc.solver, ["nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g",
                                                "nlp_hess_l"])
    so = codegen.compile_shared(codegen.generate_c(pieces, tmp_path, "nlp"), flags=FAST)
    nlp = mpc.nlp
    rng = np.random.default_rng(11)
    for _ in range(3):
        w = args[4][:nlp.n_w] * (1.0 + 0.05 * rng.uniform(-1.0, 1.0, nlp.n_w))
        for f in pieces:
            extra = [rng.uniform(0.5, 2.0), rng.normal(size=nlp.n_g)] if f.n_in() == 4 else []
            _assert_same(f, codegen.load_external(f.name(), so), [w, P, *extra])


# -- bad input ------------------------------------------------------------------------------

def test_bad_input_is_named(car_model, tmp_path):
    with pytest.raises(ValueError, match=r"kinds = \['ode'\].*'dae'"):
        codegen.model_functions(car_model, ["ode"])
    with pytest.raises(ValueError, match="model = 3"):
        codegen.model_functions(3)
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(ValueError, match=r"directory = .*file\.txt.*existing file"):
        codegen.generate_c(car_model.dae_function, a_file, "m")
    x, q = cs.SX.sym("x"), cs.SX.sym("q")
    free = cs.Function("free", [x], [x * q], {"allow_free": True})
    with pytest.raises(ValueError, match=r"Function 'free' has free symbols \['q'\]"):
        codegen.generate_c(free, tmp_path, "m")
    with pytest.raises(ValueError, match="name = '1bad'"):
        codegen.generate_c(car_model.dae_function, tmp_path, "1bad")
    with pytest.raises(ValueError, match="functions: 'f' is not allowed"):
        codegen.generate_c(["f"], tmp_path, "m")
    with pytest.raises(ValueError, match="occurs twice"):
        codegen.generate_c([car_model.dae_function] * 2, tmp_path, "m")
    with pytest.raises(ValueError, match="solver = 3"):
        codegen.nlp_functions(3)


@pytest.mark.parametrize("method", ["collocation", "cvodes"])
def test_not_generatable_step_is_refused(method, tmp_path):
    bench = scenarios.variator_on_power_source(CAR.variator, initial_ratio=1.2)
    step = cc.discretize(bench, 0.01, method)
    kind = {"collocation": "Newton", "cvodes": "CvodesInterface"}[method]
    with pytest.raises(ValueError, match=f"cannot be generated as C.*{kind}"):
        codegen.generate_c(step, tmp_path, "step")
    assert not (tmp_path / "step.c").exists()


def test_compiler_errors_name_the_command(car_model, tmp_path):
    c_file = codegen.generate_c(car_model.dae_function, tmp_path, "dae")
    with pytest.raises(RuntimeError, match=r"C compiler 'no-such-cc' not found.*no-such-cc"):
        codegen.compile_shared(c_file, compiler="no-such-cc")
    broken = tmp_path / "broken.c"
    broken.write_text("int f(void) { return undeclared; }\n")
    with pytest.raises(RuntimeError, match=r"(?s)compiling 'broken\.c' failed.*command: cc .*"
                                           r"stderr:.*undeclared"):
        codegen.compile_shared(broken)
    with pytest.raises(ValueError, match=r"c_file = .*missing\.c"):
        codegen.compile_shared(tmp_path / "missing.c")
    so = codegen.compile_shared(c_file)
    with pytest.raises(ValueError, match="name = 'nope': no such Function"):
        codegen.load_external("nope", so)
    with pytest.raises(ValueError, match=r"so_path = .*none\.so"):
        codegen.load_external("dae", tmp_path / "none.so")
