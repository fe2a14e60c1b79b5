"""The OCP layer (cvt_casadi.ocp): transcription against simulate and against the Riccati
solution of a linear-quadratic problem, the one step Function, warm-start shifting, bad input."""

from __future__ import annotations

import math

import casadi as cs
import numpy as np
import pytest

from cvt_casadi import TimeSeries, presets, simulate
from cvt_casadi.model import ModelBuilder
from cvt_casadi.ocp import OCP
from cvt_casadi.prediction import ratio_prediction_model

CAR = presets.passenger_car()
PREVIEW = {"wheel_speed": 46.3, "engine_speed": 250.0, "input_torque": 40.0,
           "wheel_acceleration": 0.0}
START = {"ratio": 1.0, "primary_pressure": 6.4e5, "secondary_pressure": 6.5e5,
         "inertia_shift_rate": 0.0}


@pytest.fixture(scope="module")
def prediction():
    return ratio_prediction_model(CAR)


def _ratio_ocp(model, transcription="multiple_shooting", **kw):
    ocp = OCP(model, horizon=15, dt=0.02, transcription=transcription, **kw)
    for name in ("primary_pressure_command", "secondary_pressure_command"):
        ocp.control(name, lower=1e5, upper=5.4e6, rate=50e6, weight=1e-3, rate_weight=1e-5)
    ocp.track("ratio", 100.0, terminal_weight=1.0)
    ocp.constrain("secondary_torque_ratio", lower=-0.78, upper=0.78, soft=1e4)
    return ocp


@pytest.mark.parametrize(("transcription", "method", "substeps", "tol"),
                         [("multiple_shooting", "rk4", 4, 2e-4),
                          ("collocation", "rk4", 1, 1e-2)])
def test_the_ocp_prediction_equals_simulate_over_one_horizon(prediction, transcription, method,
                                                             substeps, tol):
    step = _ratio_ocp(prediction, transcription, method=method, substeps=substeps).build(
        "ipopt", hessian="exact", time_limit=30.0)
    x0 = prediction.vector("state", START)
    sol = step.solve(x0, [6.4e5, 6.5e5], PREVIEW, {"ratio": 0.8})
    assert sol.success, sol.status
    N, dt = 15, 0.02
    t = np.arange(N + 1) * dt
    inputs = {**PREVIEW,
              "primary_pressure_command": TimeSeries(t, np.append(sol.u_plan[0],
                                                                  sol.u_plan[0, -1]),
                                                     "previous"),
              "secondary_pressure_command": TimeSeries(t, np.append(sol.u_plan[1],
                                                                    sol.u_plan[1, -1]),
                                                       "previous")}
    res = simulate(prediction, t, inputs=inputs, x0=dict(zip(prediction.names("state"), x0,
                                                             strict=True)),
                   rtol=1e-10, atol=1e-10)
    for k, name in enumerate(prediction.names("state")):
        scale = prediction.signal(name).nominal
        assert np.max(np.abs(sol.x_plan[k] - res[name])) / scale < tol, name
    assert sol.x_plan[0, -1] < 0.95  # the plan really shifts toward 0.8


def _double_integrator():
    b = ModelBuilder("double_integrator")
    b.state("position", "m", nominal=1.0)
    b.state("velocity", "m/s", nominal=1.0)
    force = b.input("force", "N", nominal=1.0, bounds=(-1e3, 1e3))
    b.ode("position", b.symbol("velocity"))
    b.ode("velocity", force)
    return b.build()


def test_an_unconstrained_linear_quadratic_ocp_gives_the_riccati_control():
    model = _double_integrator()
    N, dt, w_x, w_u = 12, 0.1, 4.0, 0.5
    ocp = OCP(model, horizon=N, dt=dt, method="rk4")
    ocp.control("force", lower=-1e3, upper=1e3, weight=w_u)
    ocp.track("position", w_x)
    step = ocp.build("ipopt", hessian="exact", time_limit=30.0, options={"ipopt.tol": 1e-12})
    x0 = np.array([1.0, -0.5])
    sol = step.solve(x0, [0.0], {}, {"position": 0.0})
    # the RK4 map of a linear system is linear: A, B from its Jacobians
    F = step.nlp.step_function
    x, u = cs.SX.sym("x", 2), cs.SX.sym("u", 1)
    x_next = F(x, u, cs.SX(0, 1))[0]
    A = np.array(cs.evalf(cs.substitute(cs.jacobian(x_next, x), cs.vertcat(x, u), cs.DM.zeros(3))))
    B = np.array(cs.evalf(cs.substitute(cs.jacobian(x_next, u), cs.vertcat(x, u), cs.DM.zeros(3))))
    Q, R = np.diag([dt * w_x, 0.0]), np.array([[dt * w_u]])
    P = Q.copy()  # stage cost on x_1 .. x_N
    for _ in range(N - 1):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    K0 = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    assert sol.u0[0] == pytest.approx((-K0 @ x0).item(), rel=1e-6)


def test_the_step_function_equals_the_numeric_solve(prediction):
    step = _ratio_ocp(prediction).build("ipopt", time_limit=30.0)
    x0, u_prev = prediction.vector("state", START), np.array([6.4e5, 6.5e5])
    nlp = step.nlp
    p = prediction.default_vector("parameter")
    P = nlp.parameter_vector(x0, u_prev, PREVIEW, {"ratio": 0.8}, p)
    preview = P[nlp.nx + nlp.nc:nlp.np_total - prediction.np]
    warm = np.concatenate([nlp.initial_guess(x0, u_prev), np.zeros(nlp.n_g), np.zeros(nlp.n_w)])
    u0, x_plan, _, warm_next = step.function(x0, u_prev, preview, p, warm)
    sol = step.solve(x0, u_prev, PREVIEW, {"ratio": 0.8})
    assert np.allclose(np.array(u0).ravel(), sol.u0, rtol=1e-6, atol=1.0)
    # the shifted warm start: stage k of the next guess is stage k + 1 of this solution
    stage = nlp.stage_x + nlp.stage_u
    w = np.array(warm_next).ravel()[:nlp.n_w]
    assert np.allclose(w[:nlp.nx] * nlp.x_nom, np.array(x_plan)[:, 1], rtol=1e-9)
    assert w.size == nlp.n_w and stage * 15 + nlp.stage_x == nlp.n_w


@pytest.mark.parametrize(("call", "message"), [
    (lambda m: OCP(m, horizon=0, dt=0.01), "horizon = 0"),
    (lambda m: OCP(m, horizon=10, dt=-1.0), "dt = -1.0"),
    (lambda m: OCP(m, horizon=10, dt=0.01, transcription="shooting"), "transcription"),
    (lambda m: OCP(m, horizon=10, dt=0.01).control("ratio"), "'ratio' is a state"),
    (lambda m: OCP(m, horizon=10, dt=0.01).control("nope"), "'nope' is not a signal"),
    (lambda m: OCP(m, horizon=10, dt=0.01).constrain("ratio", lower=2.0, upper=1.0),
     "lower = 2.0 must be < upper = 1.0"),
    (lambda m: OCP(m, horizon=10, dt=0.01).constrain("ratio", upper=1.0, soft=0.0),
     "ratio soft = 0.0"),
    (lambda m: OCP(m, horizon=10, dt=0.01).track("ratio", math.nan), "ratio weight = nan"),
    (lambda m: OCP(m, horizon=10, dt=0.01).build(), "no controls"),
])
def test_bad_ocp_input_is_refused_with_the_value(prediction, call, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call(prediction)


def test_a_missing_reference_or_wrong_preview_length_is_refused(prediction):
    step = _ratio_ocp(prediction).build("ipopt", time_limit=30.0)
    x0, u_prev = prediction.vector("state", START), np.array([6.4e5, 6.5e5])
    with pytest.raises(ValueError, match="reference 'ratio' is missing"):
        step.solve(x0, u_prev, PREVIEW, {})
    with pytest.raises(ValueError, match="expected a number or 15 samples"):
        step.solve(x0, u_prev, {**PREVIEW, "wheel_speed": np.ones(3)}, {"ratio": 0.8})
    with pytest.raises(ValueError, match="x0: expected 4 finite values"):
        step.solve([1.0, np.nan, 1e6, 0.0], u_prev, PREVIEW, {"ratio": 0.8})
