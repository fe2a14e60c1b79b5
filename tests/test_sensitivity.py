"""Forward sensitivities of the model core (cvt_casadi.sensitivity): analytic solutions,
finite differences across input restarts and events, DAEs, crossings, errors."""

from __future__ import annotations

import numpy as np
import pytest

from cvt_casadi import simulate
from cvt_casadi.model import ModelBuilder
from cvt_casadi.results import SimulationError
from cvt_casadi.sensitivity import (
    SensitivityAnalysis,
    crossing_sensitivities,
    final_sensitivities,
    with_integrands,
)

TIGHT = {"rtol": 1e-10, "atol": 1e-10}


def decay_model():
    """``dx/dt = -a x + c u``, ``y = x^2``."""
    b = ModelBuilder("decay")
    x = b.state("x", "m", start=1.0)
    a = b.parameter("a", 0.5, "1/s", bounds=(0.0, 10.0))
    c = b.parameter("c", 2.0, "m/s")
    u = b.input("u", "-")
    b.ode("x", -a * x + c * u)
    b.output("y", x**2, "m^2")
    return b.build()


def switch_model():
    """A state-dependent switch: when ``x`` reaches ``L`` the flag ``q`` jumps to 1, which
    changes the dynamics of ``x`` and drives a first-order lag ``w``."""
    b = ModelBuilder("switch")
    x = b.state("x", "m")
    q = b.state("q", "-")
    w = b.state("w", "-")
    level = b.parameter("L", 1.0, "m", bounds=(0.0, 10.0))
    k = b.parameter("k", 0.7, "1/s")
    u = b.input("u", "m/s")
    b.ode("x", u * (1 - 0.5 * q) - k * x * q)
    b.ode("q", 0 * q)
    b.ode("w", (q - w) / 0.3)
    b.event("on", level - x + 2 * q, {"q": 1.0 + 0 * q})
    b.output("y", x * w + x, "m")
    return b.build()


def central_differences(model, t, inputs, parameters, outputs, rel=1e-5, **tol):
    """Central finite differences of final values (step ``rel`` times the value)."""
    base = model.default_vector("parameter")
    fd = np.zeros((len(outputs), len(parameters)))
    for j, name in enumerate(parameters):
        value = base[model.index(name, "parameter")]
        h = rel * abs(value)
        ends = []
        for sign in (1, -1):
            res = simulate(model, t, inputs, params={name: value + sign * h}, **tol)
            ends.append(np.array([res.final(o) for o in outputs]))
        fd[:, j] = (ends[0] - ends[1]) / (2 * h)
    return fd


def test_analytic_decay_on_the_grid():
    """``x = exp(-a t)``: ``dx/da = -t exp(-a t)`` at every output time, ``dx/dc = 0``."""
    model = decay_model()
    t = np.linspace(0.0, 4.0, 9)
    s = final_sensitivities(model, t, {"u": 0.0}, parameters=["a", "c"],
                            outputs=["x", "y"], on_grid=True, **TIGHT)
    exact = np.exp(-0.5 * t)
    np.testing.assert_allclose(s.grid_values[:, 0], exact, rtol=1e-8)
    np.testing.assert_allclose(s.grid_jacobian[:, 0, 0], -t * exact, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(s.grid_jacobian[:, 1, 0], -2 * t * exact**2, rtol=1e-7,
                               atol=1e-12)
    np.testing.assert_allclose(s.grid_jacobian[:, :, 1], 0.0, atol=1e-12)
    assert s.gradient("x")["a"] == pytest.approx(-4.0 * np.exp(-2.0), rel=1e-7)
    assert s.value("y") == pytest.approx(np.exp(-4.0), rel=1e-8)


def test_held_input_steps_chain_the_sensitivity_across_restarts():
    model = decay_model()
    t = np.linspace(0.0, 3.0, 31)
    inputs = {"u": (np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 0.0, 0.5]),
                    "previous")}
    s = final_sensitivities(model, t, inputs, parameters=["a", "c"], outputs=["x", "y"],
                            **TIGHT)
    assert s.result.stats["restarts"] == 2
    fd = central_differences(model, t, inputs, ["a", "c"], ["x", "y"], rtol=1e-12,
                             atol=1e-12)
    np.testing.assert_allclose(s.jacobian, fd, rtol=1e-6)


def test_event_jump_of_the_sensitivity_matches_finite_differences():
    """The switch time depends on L: without the jump term the L column would miss the
    shift of the switch (the dynamics of x and w change there)."""
    model = switch_model()
    t = np.linspace(0.0, 4.0, 9)
    inputs = {"u": (np.array([0.0, 4.0]), np.array([0.5, 1.5]))}
    s = final_sensitivities(model, t, inputs, parameters=["L", "k"],
                            outputs=["x", "w", "y"], **TIGHT)
    assert s.stats["events"] == 1 == len(s.result.events)
    fd = central_differences(model, t, inputs, ["L", "k"], ["x", "w", "y"], rtol=1e-12,
                             atol=1e-12)
    np.testing.assert_allclose(s.jacobian, fd, rtol=1e-6, atol=1e-9)
    assert abs(s.gradient("w")["L"]) > 1e-4  # the lag state feels the shifted switch


def test_dae_sensitivity_through_idas():
    """``dx/dt = -z``, ``0 = z - a x``: ``x = exp(-a t)``, ``z = a x``."""
    b = ModelBuilder("dae")
    x = b.state("x", "-", start=1.0)
    z = b.algebraic("z", "1/s", guess=0.1)
    a = b.parameter("a", 0.8, "1/s")
    b.ode("x", -z)
    b.alg("z", z - a * x)
    model = b.build()
    s = final_sensitivities(model, [0.0, 1.0, 2.0], parameters=["a"], outputs=["x", "z"],
                            **TIGHT)
    e = np.exp(-1.6)
    assert s.gradient("x")["a"] == pytest.approx(-2.0 * e, rel=1e-6)
    assert s.gradient("z")["a"] == pytest.approx(e - 0.8 * 2.0 * e, rel=1e-6)


def test_integral_of_an_expression():
    """``q = int_0^T x^2 dt = (1 - exp(-2 a T)) / (2 a)`` and its derivative in ``a``."""
    model = decay_model()
    model = with_integrands(model, {"x_square": (model.symbol("x") ** 2, "m^2 s")})
    s = final_sensitivities(model, np.linspace(0.0, 2.0, 5), {"u": 0.0}, parameters=["a"],
                            outputs=["x_square"], **TIGHT)
    a, big_t = 0.5, 2.0
    exact = (1 - np.exp(-2 * a * big_t)) / (2 * a)
    d_exact = (2 * big_t * np.exp(-2 * a * big_t) * 2 * a
               - 2 * (1 - np.exp(-2 * a * big_t))) / (2 * a) ** 2
    assert s.value("x_square") == pytest.approx(exact, rel=1e-8)
    assert s.gradient("x_square")["a"] == pytest.approx(d_exact, rel=1e-7)


def test_crossing_time_and_its_gradient():
    """``dx/dt = c u`` from 1 with ``u = 1``: x reaches 5 at ``t = 4 / c``, ``dt/dc = -4/c^2``."""
    analysis = SensitivityAnalysis(decay_model(), ["a", "c"], **TIGHT)
    out = crossing_sensitivities(analysis, np.linspace(0.0, 5.0, 11), {"u": 1.0},
                                 signal="x", level=5.0, params={"a": 0.0})
    assert out["time"] == pytest.approx(2.0, abs=1e-8)
    assert out["gradient"]["c"] == pytest.approx(-1.0, rel=1e-7)
    # at a = 0: dx/da = -int_0^2 (1 + 2 t) dt = -6, so dt/da = 6 / 2
    assert out["gradient"]["a"] == pytest.approx(3.0, rel=1e-7)
    with pytest.raises(ValueError, match=r"does not rise through level = 50\.0"):
        crossing_sensitivities(analysis, [0.0, 1.0], {"u": 1.0}, signal="x", level=50.0,
                               params={"a": 0.0})


def test_bad_names_are_refused_before_any_solver_runs():
    model = decay_model()
    with pytest.raises(KeyError, match=r"no parameter\(s\) \['mass'\]; parameters: "
                                       r"\['a', 'c'\]"):
        final_sensitivities(model, [0.0, 1.0], parameters=["mass"], outputs=["x"])
    with pytest.raises(KeyError, match=r"no state, algebraic variable or output \['fuel'\]"):
        final_sensitivities(model, [0.0, 1.0], parameters=["a"], outputs=["fuel"])
    with pytest.raises(ValueError, match="parameters = \\[\\] is not allowed"):
        final_sensitivities(model, [0.0, 1.0], parameters=[], outputs=["x"])
    with pytest.raises(ValueError, match="names a parameter twice"):
        final_sensitivities(model, [0.0, 1.0], parameters=["a", "a"], outputs=["x"])
    with pytest.raises(ValueError, match="parameter 'a' value = -1"):
        final_sensitivities(model, [0.0, 1.0], parameters=["a"], outputs=["x"],
                            params={"a": -1.0})


def test_integrator_failure_raises_simulation_error_with_time_and_partial():
    """``dx/dt = p x^2`` from 1 blows up at ``t = 1 / p``."""
    b = ModelBuilder("blowup")
    x = b.state("x", "-", start=1.0)
    p = b.parameter("p", 1.0, "1/s")
    b.ode("x", p * x**2)
    model = b.build()
    with pytest.raises(SimulationError) as info:
        final_sensitivities(model, np.linspace(0.0, 2.0, 21), parameters=["p"],
                            outputs=["x"], max_num_steps=2000)
    err = info.value
    assert 0.9 <= err.time <= 1.0 + 1e-6
    assert err.partial is not None and err.partial.t[-1] <= 1.0


def test_a_terminated_run_is_refused_with_the_event_named():
    b = ModelBuilder("guarded")
    x = b.state("x", "m")
    v = b.parameter("v", 1.0, "m/s")
    b.ode("x", v + 0 * x)
    b.event("wall", 2.0 - x, terminal=True)
    model = b.build()
    with pytest.raises(NotImplementedError, match=r"terminal event 'wall'"):
        final_sensitivities(model, np.linspace(0.0, 3.0, 4), parameters=["v"], outputs=["x"])
    s = final_sensitivities(model, [0.0, 1.0], parameters=["v"], outputs=["x"])
    with pytest.raises(KeyError, match=r"no signal 'y'; signals: \['x'\]"):
        s.gradient("y")


def test_a_failure_in_the_sensitivity_pass_says_when_and_keeps_the_partial_result():
    """The plain run succeeds; the sensitivity pass fails for calls starting after 1.5 s (a
    failing integrator Function stands in for CVODES running out of steps).  The 30
    intervals go in calls of 16 (0-1.6 s) and 8, 4, 2, 1 (all retried at 1.6 s)."""
    analysis = SensitivityAnalysis(decay_model(), ["a"], **TIGHT)
    real = analysis._grid_function

    def failing(relative):
        fn = real(relative)

        def call(xs0, zs0, s0, p, u):
            if p[-1] >= 1.5:  # the chunk's absolute start time
                raise RuntimeError("CVODES returned flag CV_TOO_MUCH_WORK")
            return fn(xs0, zs0, s0, p, u)
        return call

    analysis._grid_function = failing
    with pytest.raises(SimulationError) as info:
        analysis.run(np.linspace(0.0, 3.0, 31), {"u": 1.0}, outputs=["x"])
    err = info.value
    assert err.time == pytest.approx(1.6)
    assert "sensitivity pass of 'decay'" in str(err)
    assert "between t = 1.6 s and t = 1.7 s" in str(err)
    assert "CV_TOO_MUCH_WORK" in err.solver_message
    assert err.partial.t[-1] == pytest.approx(1.6) and err.state["x"] > 0


def test_tied_parameters_drive_both_uses():
    """``dx/dt = -a x - b x`` with ``b`` tied to ``a``: ``x = exp(-2 a t)``."""
    from cvt_casadi.model import ModelError
    from cvt_casadi.sensitivity import tie_parameters

    b = ModelBuilder("twins")
    x = b.state("x", "-", start=1.0)
    a = b.parameter("a", 0.5, "1/s")
    a_copy = b.parameter("b", 0.5, "1/s")
    b.parameter("c", 0.7, "1/s")
    b.ode("x", -a * x - a_copy * x)
    model = tie_parameters(b.build(), {"b": "a"})
    assert model.names("parameter") == ["a", "c"]
    s = final_sensitivities(model, [0.0, 1.0], parameters=["a"], outputs=["x"], **TIGHT)
    assert s.value("x") == pytest.approx(np.exp(-1.0), rel=1e-8)
    assert s.gradient("x")["a"] == pytest.approx(-2.0 * np.exp(-1.0), rel=1e-7)
    with pytest.raises(ModelError, match=r"\['d'\] are not parameters of model 'twins'"):
        tie_parameters(b.build(), {"d": "a"})
    with pytest.raises(ModelError, match=r"'c' = 0\.7 and 'a' = 0\.5 differ"):
        tie_parameters(b.build(), {"c": "a"})
