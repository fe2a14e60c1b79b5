"""Fixed-step Newton solves of the geometry for symbolic input (issue 11).

The symbolic radii are explicit expressions with ``RATIO_NEWTON_STEPS`` and
``RADIUS_NEWTON_STEPS`` Newton steps; here they are compared with the converged numeric
solution over the domain documented in :mod:`cvt_casadi.geometry`: ratio 0.1 .. 10 and
belt lengths 0.97 .. 1.03 times those of the car and of the Bhate 2009 bench.  Bound:
radius error below 1e-12 m and 1e-10 relative.
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cvt_casadi import geometry as g
from cvt_casadi import presets

_CAR = presets.passenger_car().variator
_BENCH = presets.bhate2009()
GEOMETRIES = {
    "car": (_CAR.belt_length, _CAR.center_distance),
    "bench": (g.belt_length(_BENCH.case.primary_radius, _BENCH.case.secondary_radius,
                            _BENCH.variator.center_distance), _BENCH.variator.center_distance),
}
RATIO_SPAN = (0.1, 10.0)
LENGTH_SCALE = (0.97, 1.03)
ABS_BOUND, REL_BOUND = 1e-12, 1e-10

_I, _L, _R = cs.SX.sym("i"), cs.SX.sym("L"), cs.SX.sym("r")


def _symbolic(a: float) -> tuple[cs.Function, cs.Function]:
    """(i, L) -> (r_p, r_s) and (r, L) -> (r_s(r_p = r), r_p(r_s = r)), default steps."""
    ratio = cs.Function("ratio", [_I, _L], list(g.radii_from_ratio(_I, _L, a)))
    other = cs.Function("other", [_R, _L], [g.secondary_radius(_R, _L, a),
                                            g.primary_radius(_R, _L, a)])
    return ratio, other


SYMBOLIC = {name: _symbolic(a) for name, (_, a) in GEOMETRIES.items()}


def _admissible(ratio: np.ndarray, length: np.ndarray, a: float) -> np.ndarray:
    r_touch = a / (1.0 + ratio)
    touch = g.belt_length(r_touch * (1 - 1e-6), ratio * r_touch * (1 - 1e-6), a)
    return (length > 2.0 * a) & (length < touch)


def _errors(name: str, ratio: np.ndarray, length: np.ndarray) -> dict[str, float]:
    """Max abs/rel radius error of the symbolic solves against the converged numeric one."""
    a = GEOMETRIES[name][1]
    ratio_f, other_f = SYMBOLIC[name]
    r_p, r_s = g.radii_from_ratio(ratio, length, a)
    sym_p, sym_s = (np.asarray(v).ravel() for v in ratio_f.map(ratio.size)(ratio, length))
    from_p = np.asarray(other_f.map(r_p.size)(r_p, length)[0]).ravel()
    from_s = np.asarray(other_f.map(r_s.size)(r_s, length)[1]).ravel()
    err_a = np.maximum(np.abs(sym_p - r_p), np.abs(sym_s - r_s))
    rel_a = np.maximum(np.abs(sym_p - r_p) / r_p, np.abs(sym_s - r_s) / r_s)
    err_b = np.maximum(np.abs(from_p - r_s), np.abs(from_s - r_p))
    rel_b = np.maximum(np.abs(from_p - r_s) / r_s, np.abs(from_s - r_p) / r_p)
    return {"a": err_a.max(), "a_rel": rel_a.max(), "b": err_b.max(), "b_rel": rel_b.max()}


@pytest.mark.parametrize("name", GEOMETRIES)
def test_default_steps_meet_the_bound_on_a_dense_grid(name: str) -> None:
    length0, a = GEOMETRIES[name]
    ratio, scale = np.meshgrid(np.geomspace(*RATIO_SPAN, 801), np.linspace(*LENGTH_SCALE, 9))
    ratio, length = ratio.ravel(), (scale * length0).ravel()
    ok = _admissible(ratio, length, a)
    assert ok.sum() > 0.9 * ok.size  # the grid covers the domain, not only its corners
    err = _errors(name, ratio[ok], length[ok])
    assert err["a"] < ABS_BOUND and err["a_rel"] < REL_BOUND, err
    assert err["b"] < ABS_BOUND and err["b_rel"] < REL_BOUND, err


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(sorted(GEOMETRIES)),
       log_ratio=st.floats(np.log(RATIO_SPAN[0]), np.log(RATIO_SPAN[1])),
       scale=st.floats(*LENGTH_SCALE))
def test_default_steps_meet_the_bound_on_random_inputs(name: str, log_ratio: float,
                                                       scale: float) -> None:
    length0, a = GEOMETRIES[name]
    ratio, length = np.array([np.exp(log_ratio)]), np.array([scale * length0])
    if not _admissible(ratio, length, a)[0]:
        return
    err = _errors(name, ratio, length)
    assert err["a"] < ABS_BOUND and err["a_rel"] < REL_BOUND, err
    assert err["b"] < ABS_BOUND and err["b_rel"] < REL_BOUND, err


def test_one_step_fewer_misses_the_bound() -> None:
    # The step counts are the smallest that meet the bound on the car (not a loose margin).
    length0, a = GEOMETRIES["car"]
    ratio = np.geomspace(*RATIO_SPAN, 401)
    length = np.full_like(ratio, length0)
    r_p, r_s = g.radii_from_ratio(ratio, length, a)
    one_p, _ = g.radii_from_ratio(ratio, length, a, newton_steps=g.RATIO_NEWTON_STEPS - 1)
    one_s = g.secondary_radius(r_p, length, a, newton_steps=g.RADIUS_NEWTON_STEPS - 1)
    assert np.max(np.abs(one_p - r_p)) > ABS_BOUND
    assert np.max(np.abs(one_s - r_s)) > ABS_BOUND


def test_first_guess_is_right_of_the_root_and_better_than_quadratic() -> None:
    # Monotone Newton needs the guess at or right of the root; the quartic correction
    # cuts the guess error over the car's ratio range by more than 30x.
    length0, a = GEOMETRIES["car"]
    ratio = np.geomspace(*_CAR.ratio_limits, 2001)
    r_p, _ = g.radii_from_ratio(ratio, length0, a)
    cap = a / (1.0 + ratio)
    quadratic = np.minimum(g._positive_quadratic_root((ratio - 1) ** 2 / a,
                                                      np.pi * (1 + ratio), length0 - 2 * a), cap)
    quartic = np.minimum(g._small_angle_guess(np.pi * (1 + ratio), ratio - 1.0,
                                              length0 - 2 * a, a), cap)
    assert np.all(quartic >= r_p - 1e-16)
    assert np.all(quartic <= quadratic)
    assert np.max(quadratic - r_p) > 30.0 * np.max(quartic - r_p)


def test_fewer_steps_shrink_the_ode_expression() -> None:
    # Two steps instead of eight: the symbolic radii cost far fewer instructions.
    length0, a = GEOMETRIES["car"]
    default = cs.Function("d", [_I], list(g.radii_from_ratio(_I, length0, a)))
    eight = cs.Function("e", [_I], list(g.radii_from_ratio(_I, length0, a, newton_steps=8)))
    assert default.n_instructions() < 0.4 * eight.n_instructions()
