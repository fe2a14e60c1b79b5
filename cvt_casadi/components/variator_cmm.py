"""CMM wrap-arc model of a push belt on two deformable pulleys (seed 003 ch. 2-3).

The model of Carbone, Mangialardi and Mantriota (J. Mech. Des. 127 (2005) 103-113, seed 003
chapter 2) treats the belt as an inextensible strip of zero thickness sliding on Coulomb
pulleys whose groove opens as Sattler's sinusoid ``beta = beta_0 + Delta/2 cos(theta -
theta_c)`` (eq. 2.8).  All angles ``theta`` are measured on the wrap from the belt's entry.

Kinematics (eqs. 2.11, 2.16-2.25, 2.29-2.30), in the un-normalised form used here so that the
rigid pulley ``Delta = 0`` is an ordinary case: with ``w = Rdot / (omega R)`` (shift speed),
``d = a Delta`` (``a = (1 + cos^2 beta_0) / sin(2 beta_0)``, eq. 2.11) and ``u = omega_s /
omega`` (tangential sliding),

    v_r(theta) = w + d sin(theta - theta_c)                                     (2.25)
    v_t(theta) = u_0 - w theta + d (cos(theta - theta_c) - cos(theta_c))          (2.29)
    psi        = atan2(v_t, v_r)                                                  (2.30)

``psi`` is the sliding angle from the radial direction (``0``: the belt slides outwards,
``pi/2``: it slides forwards).  The seed's dimensionless ``A, v~`` are ``w/d, v/d``.

Dynamics (eqs. 2.26-2.27, derived again below with the friction force opposite to the
sliding velocity in the sheave surface, ``Q = sqrt(1 + tan^2 beta_0 cos^2 psi) = 1/cos
beta_s``):

    d ln(kappa) / d theta = mu sin(psi) / (Q sin(beta_0) - mu cos(psi))       (2.26)
    p~ = kappa Q / (2 (Q sin(beta_0) - mu cos(psi)))                          (2.27)

with ``kappa = (F - sigma v^2) / (F_0 - sigma v^2)`` and ``p~ = p R / (F_0 - sigma v^2)``.
Because ``psi`` is explicit once ``u_0`` and ``theta_c`` are known, ``ln kappa`` is a
quadrature, not an ODE: the wrap is discretised on a uniform grid of
:attr:`CMMParams.wrap_nodes` nodes with the trapezoidal rule (second order; see the
refinement test).  The two unknowns of a pulley are found as

* ``u_0`` from the tension ratio ``xi = kappa(alpha)`` (eq. 2.33): a vectorised scan over
  ``u_0`` for the branch connected to ``xi = 1`` and ``scipy.optimize.brentq`` inside it;
* ``theta_c`` as the fixed point of eq. 2.28, ``theta_c = atan2(int p~ sin, int p~ cos)``
  (the wedge opens most where the resultant of the pressure points), by plain fixed-point
  iteration (it contracts, factor about 0.1-0.3; the iteration count is returned).

Axial (clamping) force and torque per pulley, integrals over the wrap (one movable sheave;
normal force ``p cos(beta_0)`` plus the axial part of the friction force ``mu p
sin(beta_s)``):

    S / (F_0 - sigma v^2) = int p~ (cos(beta_0) + mu tan(beta_0) cos(psi) / Q) d theta
    T / (F_0 - sigma v^2) = R (1 - xi)          (torque delivered by the belt's entry side)

Coupling (:func:`variator_point`): the belt leaves the primary into the secondary and back;
with the same belt speed on both pulleys ``sigma v^2`` is common, so the primary's exit
tension is the secondary's entry tension: ``xi_s = 1 / xi_p``, ``S_s`` scales with ``xi_p``,
and the thrust ratio ``kappa = S_p / S_s = I_p / (xi_p I_s)`` and the torque ratio ``tau =
T_p / T_p,max = (1 - xi_p) cos(beta_0) / (2 mu xi_p I_s)`` (``T_p,max = 2 mu S_s R_p /
cos(beta_0)``, :func:`cvt_casadi.components.variator.torque_capacity`) depend only on the
wrap angles (:func:`cvt_casadi.geometry.wrap_angles`) and on ``xi_p``; torque balance ``T_s =
i T_p`` holds by construction (same strand forces, radii ``R_p``, ``R_s``).  The shift speeds
of the two pulleys follow from the constant belt length (``alpha_p dR_p + alpha_s dR_s =
0``): ``w_s = -(alpha_p / alpha_s) w_p``.

Rigid-pulley limit (:func:`rigid_pulley`): with ``Delta = 0`` and no shift, ``v_r = 0`` and
continuity makes ``omega_s`` uniform: the belt either sticks or slides tangentially on the
whole arc it is active on, ``psi = +-pi/2``, ``Q = 1``, and eq. 2.26 becomes ``d kappa / d
theta = +-mu kappa / sin(beta_0)``: the Euler-Eytelwein (capstan) law of a V-groove with
the wedge-amplified friction ``mu / sin(beta_0)``.  The classical solution puts an idle arc
(no sliding, uniform tension) at the entry and the active arc of length ``theta_a = sin(beta_0)
|ln xi| / mu`` at the exit, so that

    S / F_0 = cot(beta_0) / 2 [ (alpha - theta_a) + (xi - 1) / ln(xi) theta_a ]

(``int_0^theta_a exp(+-mu theta / sin beta_0) = (xi - 1) theta_a / ln(xi)``).  With
``theta_a = alpha`` (gross slip) the CMM quadrature with ``Delta = 0`` must reproduce it.

Band-segment option (seed 003 ch. 3, ``band_segment_model = "clearance"``): see
:func:`separated_sliding_angle`.  Closure (the seed's eqs. 4.1-4.6 are left open): on the arc
where the segments are separated (length ``theta* = separated_arc``; driver: at the entry,
driven: at the exit, seed Figs. 3.5-3.6) the belt force is the band tension, whose growth is
the band-segment capstan law ``d ln(kappa) / d theta = mu_BS`` (seed eqs. 3.16-3.18, 3.24);
equating it with eq. 2.26 fixes the sliding angle there (seed eq. 3.29: two roots, near
``pi`` on the driver, near ``0`` on the driven pulley).  On the packed arc the CMM kinematics
hold with the tangential sliding at the shock section ``theta*`` as the shooting unknown
(it absorbs the kinematic strain of the seed's eq. 3.27).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np
from scipy import optimize
from scipy.integrate import cumulative_trapezoid

from .. import geometry
from .._math import backend
from ..parameters import CMMParams

SCAN_POINTS = 161
"""Trial values of ``u_0`` in the vectorised bracket search (sinh-spaced)."""
SCAN_SPAN = 14.0
"""The scan covers ``u_0 = scale sinh(s)``, ``|s| <= SCAN_SPAN`` (up to ~6e5 scale)."""
MAX_FIXED_POINT_ITERATIONS = 200


class CMMSolveError(RuntimeError):
    """A pulley or variator solve of the CMM model failed; ``partial`` keeps what is known.

    Parameters
    ----------
    message : str
        What failed.
    partial : dict, optional
        What is known at the failure (e.g. the last iterate, the rows computed).
    """

    def __init__(self, message: str, partial: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.partial = partial or {}


# --------------------------------------------------------------------------- local laws
def sattler_factor(sheave_half_angle: float) -> float:
    """``a = (1 + cos^2 beta_0) / sin(2 beta_0)`` of eq. 2.11 [-]: ``d = a Delta``.

    Parameters
    ----------
    sheave_half_angle : float
        Undeformed sheave half-angle ``beta_0`` [rad].
    """
    return (1.0 + math.cos(sheave_half_angle) ** 2) / math.sin(2.0 * sheave_half_angle)


class WrapLaws(NamedTuple):
    """Local laws at a sliding direction (see :func:`wrap_laws`).

    Attributes
    ----------
    rate : float, array or casadi expression
        ``d ln(kappa) / d theta`` (eq. 2.26) [-].
    pressure : float, array or casadi expression
        ``p~ / kappa`` (eq. 2.27) [-].
    axial : float, array or casadi expression
        Axial force per unit side pressure [-].
    sliding_plane : float, array or casadi expression
        ``Q = 1 / cos(beta_s)`` [-].
    wedge : float, array or casadi expression
        ``Q sin(b0) - mu cos(psi)`` (self-locking at 0) [-].
    """

    rate: Any
    pressure: Any
    axial: Any
    sliding_plane: Any
    wedge: Any


def wrap_laws(cos_psi: Any, sin_psi: Any, friction_coefficient: Any,
              sheave_half_angle: float) -> WrapLaws:
    """The local laws of eqs. 2.26-2.27 and the axial factor, from the sliding direction.

    ``cos_psi``, ``sin_psi`` are the direction cosines of the sliding velocity (radial,
    tangential; their squares may sum to less than 1 where a regularised Coulomb law scales
    the friction down near zero sliding).  Returns ``(rate, pressure, axial)``:
    ``d ln(kappa) / d theta = mu sin(psi) / (Q sin(b0) - mu cos(psi))`` (2.26),
    ``p~ / kappa = Q / (2 (Q sin(b0) - mu cos(psi)))`` (2.27) and the axial force per unit
    side pressure ``cos(b0) + mu tan(b0) cos(psi) / Q``, with ``Q = sqrt(1 + tan^2(b0)
    cos^2(psi)) = 1 / cos(beta_s)``; also ``Q`` (``sliding_plane``) and the wedge term
    ``Q sin(b0) - mu cos(psi)`` (``wedge``, self-locking where it reaches 0), so that callers
    do not build them twice.  Floats, NumPy arrays or CasADi symbols.

    Parameters
    ----------
    cos_psi, sin_psi : float, array or casadi expression
        Direction cosines of the sliding velocity (radial, tangential) [-].
    friction_coefficient : float or casadi expression
        Coulomb friction coefficient ``mu`` [-].
    sheave_half_angle : float
        Sheave half-angle ``beta_0`` [rad].
    """
    mu, beta = friction_coefficient, sheave_half_angle
    q = sliding_plane_factor(cos_psi, beta)
    wedge = q * math.sin(beta) - mu * cos_psi
    return WrapLaws(mu * sin_psi / wedge, q / (2.0 * wedge),
                    math.cos(beta) + mu * math.tan(beta) * cos_psi / q, q, wedge)


def sliding_plane_factor(cos_psi: Any, sheave_half_angle: float) -> Any:
    """``Q = sqrt(1 + tan^2(b0) cos^2(psi)) = 1 / cos(beta_s)`` [-] (seed 003, eq. 2.26).

    The sliding speed in the sheave surface is ``Q`` times its projection on the belt plane;
    the friction's tangential share is ``sin(psi) / Q``.

    Parameters
    ----------
    cos_psi : float, array or casadi expression
        Radial direction cosine of the sliding velocity ``cos(psi)`` [-].
    sheave_half_angle : float
        Sheave half-angle ``beta_0`` [rad].
    """
    m = backend(cos_psi)
    return m.sqrt(1.0 + (math.tan(sheave_half_angle) * cos_psi) ** 2)


def _laws(psi: Any, params: CMMParams) -> WrapLaws:
    return wrap_laws(np.cos(psi), np.sin(psi), params.friction_coefficient,
                     params.sheave_half_angle)


def friction_rate(psi: Any, params: CMMParams) -> Any:
    """``d ln(kappa) / d theta`` of eq. 2.26 at sliding angle ``psi`` [rad] [-].

    Parameters
    ----------
    psi : float, array or casadi expression
        Sliding angle from the radial direction [rad].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    """
    return _laws(psi, params).rate


def pressure_factor(psi: Any, params: CMMParams) -> Any:
    """``p~ / kappa`` of eq. 2.27 [-].

    Parameters
    ----------
    psi : float, array or casadi expression
        Sliding angle from the radial direction [rad].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    """
    return _laws(psi, params).pressure


def axial_factor(psi: Any, params: CMMParams) -> Any:
    """Axial force on the sheave per unit side pressure: ``cos b0 + mu tan b0 cos psi / Q``.

    Parameters
    ----------
    psi : float, array or casadi expression
        Sliding angle from the radial direction [rad].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    """
    return _laws(psi, params).axial


def separated_sliding_angle(driving: bool, params: CMMParams) -> float:
    """Sliding angle on the separated arc (seed eq. 3.29): ``friction_rate(psi) = mu_BS``.

    Two roots in ``(0, pi)``: near ``pi`` (inward sliding, the driver's entry) and near ``0``
    (outward, the driven pulley's exit).  Seed 003 section 3.6 gives 2.9937 and 0.0481 rad
    for ``mu_BS = 0.05``, ``mu = 0.09``, ``beta_0 = 10 deg``.

    Parameters
    ----------
    driving : bool
        True for the driver's root (near ``pi``, inward sliding), False for the driven
        pulley's (near 0).
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    """
    target = params.band_friction_coefficient
    peak = optimize.minimize_scalar(lambda x: -friction_rate(x, params),
                                    bounds=(0.0, math.pi), method="bounded").x
    if not 0.0 < target < friction_rate(peak, params):
        raise ValueError(f"CMMParams.band_friction_coefficient = {target!r} is out of range: "
                         f"must be in (0, {friction_rate(peak, params):.4g}) for eq. 3.29 "
                         "to have a root")
    lo, hi = (peak, math.pi) if driving else (0.0, peak)
    return optimize.brentq(lambda x: friction_rate(x, params) - target, lo, hi, xtol=1e-15)


def sliding_field(theta: Any, theta_c: Any, sliding_start: Any, shift: Any,
                  deformation: Any, start: float = 0.0) -> tuple[Any, Any]:
    """Radial and tangential sliding ``(v_r, v_t)`` per ``omega R`` along the wrap [-].

    Eqs. 2.25 and 2.29 in un-normalised form: ``v_r = w + d sin(theta - theta_c)``,
    ``v_t = u - w (theta - start) + d (cos(theta - theta_c) - cos(start - theta_c))`` with
    ``u = sliding_start`` at ``theta = start``, ``w = shift`` and ``d = deformation``
    (``a Delta``, :func:`sattler_factor`).  Floats, NumPy arrays or CasADi symbols.

    Parameters
    ----------
    theta : float, array or casadi expression
        Angle on the wrap from the belt's entry [rad].
    theta_c : float or casadi expression
        Wedge-expansion centre ``theta_c`` [rad].
    sliding_start : float, array or casadi expression
        Tangential sliding ``u = omega_s / omega`` at ``theta = start`` [-].
    shift : float or casadi expression
        Dimensionless shift speed ``w = Rdot / (omega R)`` [-].
    deformation : float or casadi expression
        ``d = a Delta`` of the groove's opening [-].
    start : float
        Angle at which ``sliding_start`` is given [rad].
    """
    m = backend(theta, theta_c, sliding_start, shift)
    v_r = shift + deformation * m.sin(theta - theta_c)
    v_t = (sliding_start - shift * (theta - start)
           + deformation * (m.cos(theta - theta_c) - m.cos(start - theta_c)))
    return v_r + 0.0 * v_t, v_t


def kinematics(theta: Any, theta_c: float, sliding_start: Any, shift: float,
               params: CMMParams, start: float = 0.0) -> tuple[Any, Any]:
    """:func:`sliding_field` with ``d = a Delta`` of ``params`` [-].

    Parameters
    ----------
    theta : float or array
        Angle on the wrap from the belt's entry [rad].
    theta_c : float
        Wedge-expansion centre ``theta_c`` [rad].
    sliding_start : float or array
        Tangential sliding ``u = omega_s / omega`` at ``theta = start`` [-].
    shift : float
        Dimensionless shift speed ``w = Rdot / (omega R)`` [-].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    start : float
        Angle at which ``sliding_start`` is given [rad].
    """
    d = sattler_factor(params.sheave_half_angle) * params.deformation_amplitude
    return sliding_field(theta, theta_c, sliding_start, shift, d, start)


# --------------------------------------------------------------------------- one pulley
@dataclasses.dataclass(frozen=True)
class PulleySolution:
    """Steady (or creep-mode) solution of one pulley; arrays along the wrap grid ``theta``.

    ``kappa``, ``pressure`` are the dimensionless force and side pressure (eqs. 2.21-2.22),
    ``clamping`` ``S / (F_0 - sigma v^2)`` and ``torque`` ``T / (R (F_0 - sigma v^2))``.
    ``active`` marks the active arc (``|sin psi| > |cos psi|``: mostly tangential sliding,
    where the force changes); the rest is the idle arc (mostly radial sliding).

    Parameters
    ----------
    wrap : float
        Wrap angle ``alpha`` [rad].
    tension_ratio : float
        Tension ratio ``xi`` [-].
    shift : float
        Dimensionless shift speed ``w`` [-].
    theta : numpy.ndarray
        Wrap grid from the entry [rad].
    psi : numpy.ndarray
        Sliding angle along the grid [rad].
    kappa : numpy.ndarray
        Dimensionless belt force ``(F - sigma v^2) / (F_0 - sigma v^2)`` along the grid [-].
    pressure : numpy.ndarray
        Dimensionless side pressure ``p R / (F_0 - sigma v^2)`` along the grid [-].
    theta_c : float
        Wedge-expansion centre [rad].
    sliding_start : float
        Tangential sliding ``u_0`` at the entry [-].
    clamping : float
        Axial force ``S / (F_0 - sigma v^2)`` [-].
    torque : float
        Torque ``T / (R (F_0 - sigma v^2))`` [-].
    iterations : int
        Iterations (fixed point) or residual evaluations (Newton) of the solve.
    theta_c_history : tuple of float
        The iterates of ``theta_c`` [rad].
    separated : numpy.ndarray
        Mask of the separated arc (band-segment option) along the grid [-] (True on it).
    """

    wrap: float
    tension_ratio: float
    shift: float
    theta: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    pressure: np.ndarray
    theta_c: float
    sliding_start: float
    clamping: float
    torque: float
    iterations: int
    theta_c_history: tuple[float, ...]
    separated: np.ndarray

    @property
    def active(self) -> np.ndarray:
        """Boolean mask of the active arc along ``theta``."""
        return np.abs(np.sin(self.psi)) > np.abs(np.cos(self.psi))


def _check_pulley_input(wrap: float, tension_ratio: float, shift: float) -> None:
    if not (isinstance(wrap, (int, float)) and 0.0 < wrap < 2.0 * math.pi):
        raise ValueError(f"wrap = {wrap!r} rad is out of range: must be in (0, 2 pi)")
    if not (isinstance(tension_ratio, (int, float)) and 0.0 < tension_ratio < math.inf):
        raise ValueError(f"tension_ratio = {tension_ratio!r} is out of range: must be finite "
                         "and > 0")
    if not (isinstance(shift, (int, float)) and math.isfinite(shift) and abs(shift) < 1.0):
        raise ValueError(f"shift = {shift!r} is out of range: must be finite with |shift| < 1 "
                         "(Rdot / (omega R) per radian)")


def _grid(wrap: float, nodes: int, split: float | None) -> np.ndarray:
    if split is None or split <= 0.0 or split >= wrap:
        return np.linspace(0.0, wrap, nodes)
    n1 = max(3, round(nodes * split / wrap))
    n2 = max(3, nodes - n1 + 1)
    return np.concatenate([np.linspace(0.0, split, n1), np.linspace(split, wrap, n2)[1:]])


def solve_pulley(wrap: float, tension_ratio: float, params: CMMParams, *, shift: float = 0.0,
                 driving: bool | None = None, theta_c_start: float | None = None,
                 method: str = "newton", guess: tuple[float, float] | None = None
                 ) -> PulleySolution:
    """Solve one pulley of the CMM model for its tension ratio ``xi`` (eq. 2.33).

    Parameters
    ----------
    wrap : float
        Wrap angle ``alpha`` [rad].
    tension_ratio : float
        ``xi = (F_exit - sigma v^2) / (F_entry - sigma v^2)`` [-]: below 1 on a driving
        pulley, above 1 on a driven one.
    params : CMMParams
        Friction, groove, deformation, band-segment option and grid.
    shift : float
        Dimensionless shift speed ``w = Rdot / (omega R)`` [-] (0: steady ratio).
    driving : bool, optional
        Where the band-segment option puts the separated arc; default ``xi < 1``.
    theta_c_start : float, optional
        Start of the iteration on ``theta_c`` [rad]; default ``alpha / 2``.
    method : {"newton", "fixed_point"}
        ``"fixed_point"``: the plain iteration of eq. 2.28, ``u_0`` by bracketing at each
        step (robust, slow; ``iterations`` counts the steps).  ``"newton"``: the same two
        equations solved together by ``scipy.optimize.root`` (hybr) from the bracketed
        ``u_0`` at ``theta_c_start`` (``iterations`` counts residual evaluations).
    guess : (float, float), optional
        Warm start ``(u_0 [-], theta_c [rad])`` for ``"newton"`` (skips the bracketing scan).

    Returns
    -------
    PulleySolution

    Raises
    ------
    ValueError
        Bad input, or ``xi`` beyond gross slip (no solution: the message gives the range).
    CMMSolveError
        The fixed point does not converge (``partial`` holds the last iterate).
    """
    _check_pulley_input(wrap, tension_ratio, shift)
    if driving is None:
        driving = tension_ratio < 1.0
    band = params.band_segment_model == "clearance" and tension_ratio != 1.0
    sep = min(params.separated_arc, 0.999 * wrap) if band else 0.0
    split = (sep if driving else wrap - sep) if band else None
    theta = _grid(wrap, int(params.wrap_nodes), split)
    separated = np.zeros(theta.shape, bool)
    start = 0.0
    if band:
        if driving:
            separated = theta <= sep
            start = sep
        else:
            separated = theta >= wrap - sep
        psi_sep = separated_sliding_angle(driving, params)
    d = sattler_factor(params.sheave_half_angle) * params.deformation_amplitude
    scale = d + abs(shift)
    target = math.log(tension_ratio)
    if scale == 0.0:
        return _rigid_gross_slip(wrap, tension_ratio, theta, params)

    def psi_of(theta_c: float, u: Any) -> Any:
        v_r, v_t = kinematics(theta, theta_c, u, shift, params, start)
        psi = np.arctan2(v_t, v_r)
        if band:
            psi = np.where(separated, psi_sep, psi)
        return psi

    def log_kappa(theta_c: float, u: Any) -> Any:
        rate = friction_rate(psi_of(theta_c, u), params)
        if band:
            rate = np.where(separated, params.band_friction_coefficient, rate)
        return cumulative_trapezoid(rate, theta, axis=-1, initial=0.0)

    trial = scale * np.sinh(np.linspace(-SCAN_SPAN, SCAN_SPAN, SCAN_POINTS))

    def sliding_for(theta_c: float) -> float:
        ends = log_kappa(theta_c, trial[:, None])[:, -1] - target
        sign = np.sign(ends)
        cross = np.nonzero(sign[:-1] * sign[1:] <= 0.0)[0]
        if cross.size == 0:
            lo, hi = float(np.min(ends) + target), float(np.max(ends) + target)
            raise ValueError(f"tension_ratio = {tension_ratio!r} is out of range: on a wrap "
                             f"of {wrap:.6g} rad the belt reaches gross slip; must be in "
                             f"({math.exp(lo):.6g}, {math.exp(hi):.6g}) at theta_c = "
                             f"{theta_c:.6g} rad")
        # the branch connected to xi = 1: the crossing with the smallest |u|
        k = cross[np.argmin(np.minimum(np.abs(trial[cross]), np.abs(trial[cross + 1])))]
        if ends[k] == 0.0:
            return float(trial[k])
        return optimize.brentq(lambda u: log_kappa(theta_c, u)[-1] - target,
                               trial[k], trial[k + 1], xtol=1e-14 * scale, rtol=1e-14)

    def pressure_of(theta_c: float, u: float) -> Any:
        return np.exp(log_kappa(theta_c, u)) * pressure_factor(psi_of(theta_c, u), params)

    def centre(pressure: Any) -> float:
        return math.atan2(np.trapezoid(pressure * np.sin(theta), theta),
                          np.trapezoid(pressure * np.cos(theta), theta))

    theta_c = 0.5 * wrap if theta_c_start is None else float(theta_c_start)
    history = [theta_c]
    if method == "fixed_point":
        for iteration in range(1, MAX_FIXED_POINT_ITERATIONS + 1):  # noqa: B007
            u = sliding_for(theta_c)
            new = centre(pressure_of(theta_c, u))
            history.append(new)
            converged = abs(new - theta_c) <= params.fixed_point_tolerance
            theta_c = new
            if converged:
                break
        else:
            raise CMMSolveError(
                f"solve_pulley: the fixed point theta_c did not converge in "
                f"{MAX_FIXED_POINT_ITERATIONS} iterations (wrap = {wrap:.6g} rad, "
                f"tension_ratio = {tension_ratio:.6g}, shift = {shift:.3g}); last change "
                f"{abs(history[-1] - history[-2]):.3g} rad",
                {"theta_c_history": tuple(history)})
        u = sliding_for(theta_c)
    elif method == "newton":
        u0 = sliding_for(theta_c) if guess is None else guess[0]
        if guess is not None:
            theta_c = guess[1]

        def residual(x: np.ndarray) -> np.ndarray:
            psi = psi_of(x[1], x[0] * scale)
            rate = friction_rate(psi, params)
            if band:
                rate = np.where(separated, params.band_friction_coefficient, rate)
            log_k = cumulative_trapezoid(rate, theta, initial=0.0)
            pressure = np.exp(log_k) * pressure_factor(psi, params)
            return np.array([log_k[-1] - target, centre(pressure) - x[1]])

        sol = optimize.root(residual, np.array([u0 / scale, theta_c]), method="hybr",
                            options={"xtol": 1e-13})
        err = np.max(np.abs(residual(sol.x)))
        if not sol.success or err > 1e-9:
            if guess is not None:  # a warm start may lie on the wrong branch: start afresh
                return solve_pulley(wrap, tension_ratio, params, shift=shift,
                                    driving=driving, method="newton")
            try:  # the plain fixed-point iteration is slower but more robust
                return solve_pulley(wrap, tension_ratio, params, shift=shift,
                                    driving=driving, method="fixed_point")
            except CMMSolveError:
                pass
            raise CMMSolveError(
                f"solve_pulley: Newton (hybr) on (u_0, theta_c) failed (wrap = {wrap:.6g} "
                f"rad, tension_ratio = {tension_ratio:.6g}, shift = {shift:.3g}): "
                f"{sol.message}; residual {err:.3g}",
                {"sliding_start": float(sol.x[0] * scale), "theta_c": float(sol.x[1])})
        u, theta_c = float(sol.x[0] * scale), float(sol.x[1])
        iteration = int(sol.nfev)
        history.append(theta_c)
    else:
        raise ValueError(f"method = {method!r} is not allowed: must be 'newton' or "
                         "'fixed_point'")
    u = sliding_for(theta_c)
    psi = psi_of(theta_c, u)
    kappa = np.exp(log_kappa(theta_c, u))
    pressure = kappa * pressure_factor(psi, params)
    clamping = float(np.trapezoid(pressure * axial_factor(psi, params), theta))
    return PulleySolution(wrap, tension_ratio, shift, theta, psi, kappa, pressure, theta_c,
                          float(u), clamping, 1.0 - tension_ratio, iteration, tuple(history),
                          separated)


def _rigid_gross_slip(wrap: float, tension_ratio: float, theta: np.ndarray,
                      params: CMMParams) -> PulleySolution:
    """Rigid pulley, no shift: tangential sliding on the whole wrap (``psi = +-pi/2``)."""
    rate = params.friction_coefficient / math.sin(params.sheave_half_angle)
    gross = math.exp(-rate * wrap), math.exp(rate * wrap)
    if not any(math.isclose(tension_ratio, g, rel_tol=1e-9) for g in gross):
        raise ValueError(
            f"tension_ratio = {tension_ratio!r} is out of range: a rigid pulley "
            f"(deformation_amplitude = 0) at steady ratio either sticks (xi = 1, tension "
            f"undetermined) or slides on the whole wrap, xi = {gross[0]:.6g} or {gross[1]:.6g};"
            " use rigid_pulley() for the classical idle/active-arc solution")
    sign = 1.0 if tension_ratio > 1.0 else -1.0
    psi = np.full(theta.shape, sign * 0.5 * math.pi)
    kappa = np.exp(sign * rate * theta)
    pressure = kappa * pressure_factor(psi, params)
    clamping = float(np.trapezoid(pressure * axial_factor(psi, params), theta))
    theta_c = math.atan2(np.trapezoid(pressure * np.sin(theta), theta),
                         np.trapezoid(pressure * np.cos(theta), theta))
    return PulleySolution(wrap, tension_ratio, 0.0, theta, psi, kappa, pressure, theta_c,
                          sign * math.inf, clamping, 1.0 - tension_ratio, 0, (theta_c,),
                          np.zeros(theta.shape, bool))


def rigid_pulley(wrap: float, tension_ratio: float, params: CMMParams) -> dict[str, float]:
    """Closed-form rigid-pulley solution (Euler-Eytelwein in a V-groove, idle arc first).

    Returns ``active_arc`` ``theta_a = sin(beta_0) |ln xi| / mu`` [rad] and ``clamping``
    ``S / (F_0 - sigma v^2) = cot(beta_0) / 2 [(alpha - theta_a) + theta_a (xi - 1) / ln xi]``
    (module docstring).  ``xi`` must not exceed gross slip, ``theta_a <= alpha``.

    Parameters
    ----------
    wrap : float
        Wrap angle ``alpha`` of the pulley [rad].
    tension_ratio : float
        Tension ratio ``xi = (F_exit - sigma v^2) / (F_entry - sigma v^2)`` [-] (of the
        primary where two pulleys are coupled).
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    """
    _check_pulley_input(wrap, tension_ratio, 0.0)
    rate = params.friction_coefficient / math.sin(params.sheave_half_angle)
    log_xi = math.log(tension_ratio)
    active = abs(log_xi) / rate
    if active > wrap * (1.0 + 1e-12):
        raise ValueError(f"tension_ratio = {tension_ratio!r} is out of range: a rigid pulley "
                         f"of wrap {wrap:.6g} rad slips beyond xi in "
                         f"[{math.exp(-rate * wrap):.6g}, {math.exp(rate * wrap):.6g}]")
    mean = 1.0 if log_xi == 0.0 else (tension_ratio - 1.0) / log_xi
    cot = 1.0 / math.tan(params.sheave_half_angle)
    return {"active_arc": active,
            "clamping": 0.5 * cot * ((wrap - active) + active * mean)}


# --------------------------------------------------------------------------- the variator
@dataclasses.dataclass(frozen=True)
class VariatorPoint:
    """Coupled primary and secondary solution at one ratio, tension ratio and shift speed.

    Parameters
    ----------
    ratio : float
        Geometric ratio [-].
    tension_ratio : float
        Primary tension ratio ``xi_p`` [-].
    shift : float
        Primary dimensionless shift speed ``w_p`` [-].
    torque_ratio : float
        Torque ratio ``tau = T_p / T_p,max`` [-].
    thrust_ratio : float
        Thrust ratio ``kappa = S_p / S_s`` [-].
    primary, secondary : PulleySolution
        The two pulleys' solutions.
    """

    ratio: float
    tension_ratio: float
    shift: float
    torque_ratio: float
    thrust_ratio: float
    primary: PulleySolution
    secondary: PulleySolution


def wrap_angles_for_ratio(ratio: float, belt_length: float, center_distance: float
                          ) -> tuple[float, float]:
    """Primary and secondary wrap angles [rad] at geometric ratio ``ratio`` [-].

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    """
    if not (isinstance(ratio, (int, float)) and 0.0 < ratio < math.inf):
        raise ValueError(f"ratio = {ratio!r} is out of range: must be finite and > 0")
    r_p, r_s = geometry.radii_from_ratio(float(ratio), belt_length, center_distance)
    a_p, a_s = geometry.wrap_angles(r_p, r_s, center_distance)
    return float(a_p), float(a_s)


def variator_point(ratio: float, tension_ratio: float, params: CMMParams, belt_length: float,
                   center_distance: float, *, shift: float = 0.0) -> VariatorPoint:
    """Both pulleys at primary tension ratio ``xi_p`` (module docstring, "Coupling").

    ``shift`` is the primary's ``w_p = Rdot_p / (omega_p R_p)``; the secondary shifts with
    ``w_s = -(alpha_p / alpha_s) w_p``.

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    tension_ratio : float
        Tension ratio ``xi = (F_exit - sigma v^2) / (F_entry - sigma v^2)`` [-] (of the
        primary where two pulleys are coupled).
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    shift : float
        Dimensionless shift speed of the primary ``w_p = Rdot_p / (omega_p R_p)`` [-] (0: steady
        ratio).
    """
    a_p, a_s = wrap_angles_for_ratio(ratio, belt_length, center_distance)
    driving = tension_ratio < 1.0
    primary = solve_pulley(a_p, tension_ratio, params, shift=shift, driving=driving)
    secondary = solve_pulley(a_s, 1.0 / tension_ratio, params, shift=-(a_p / a_s) * shift,
                             driving=not driving)
    kappa = primary.clamping / (tension_ratio * secondary.clamping)
    tau = ((1.0 - tension_ratio) * math.cos(params.sheave_half_angle)
           / (2.0 * params.friction_coefficient * tension_ratio * secondary.clamping))
    return VariatorPoint(float(ratio), tension_ratio, shift, tau, kappa, primary, secondary)


def variator_point_guessed(ratio: float, tension_ratio: float, params: CMMParams,
                           belt_length: float, center_distance: float, shift: float = 0.0,
                           guess: tuple | None = None) -> VariatorPoint:
    """:func:`variator_point` with warm starts ``((u_p, theta_c,p), (u_s, theta_c,s))``.

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    tension_ratio : float
        Tension ratio ``xi = (F_exit - sigma v^2) / (F_entry - sigma v^2)`` [-] (of the
        primary where two pulleys are coupled).
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    shift : float
        Dimensionless shift speed of the primary ``w_p = Rdot_p / (omega_p R_p)`` [-] (0: steady
        ratio).
    guess : tuple, optional
        Warm starts ``((u_p [-], theta_c,p [rad]), (u_s [-], theta_c,s [rad]))`` of the two
        pulleys.
    """
    a_p, a_s = wrap_angles_for_ratio(ratio, belt_length, center_distance)
    driving = tension_ratio < 1.0
    g_p, g_s = guess if guess is not None else (None, None)
    primary = solve_pulley(a_p, tension_ratio, params, shift=shift, driving=driving,
                           guess=g_p)
    secondary = solve_pulley(a_s, 1.0 / tension_ratio, params, shift=-(a_p / a_s) * shift,
                             driving=not driving, guess=g_s)
    kappa = primary.clamping / (tension_ratio * secondary.clamping)
    tau = ((1.0 - tension_ratio) * math.cos(params.sheave_half_angle)
           / (2.0 * params.friction_coefficient * tension_ratio * secondary.clamping))
    return VariatorPoint(float(ratio), tension_ratio, shift, tau, kappa, primary, secondary)


def _guess_of(point: VariatorPoint) -> tuple:
    return ((point.primary.sliding_start, point.primary.theta_c),
            (point.secondary.sliding_start, point.secondary.theta_c))


def point_at_torque_ratio(ratio: float, torque_ratio: float, params: CMMParams,
                          belt_length: float, center_distance: float, *, shift: float = 0.0
                          ) -> VariatorPoint:
    """Coupled solution at a given torque ratio ``tau = T_p / T_p,max`` [-].

    ``xi_p`` is found by ``brentq`` on ``ln xi_p`` (``tau`` falls monotonically with
    ``xi_p``); the bracket ends at gross slip of the weaker pulley.

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    torque_ratio : float
        Torque ratio ``tau = T_p / T_p,max`` [-].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    shift : float
        Dimensionless shift speed of the primary ``w_p = Rdot_p / (omega_p R_p)`` [-] (0: steady
        ratio).

    Raises
    ------
    ValueError
        ``torque_ratio`` not finite or beyond the torque ratio at gross slip (the message
        gives the largest admissible value).
    """
    if not (isinstance(torque_ratio, (int, float)) and math.isfinite(torque_ratio)):
        raise ValueError(f"torque_ratio = {torque_ratio!r} is out of range: must be finite")
    if torque_ratio == 0.0:
        return variator_point_guessed(ratio, 1.0, params, belt_length, center_distance, shift)
    sign = 1.0 if torque_ratio > 0.0 else -1.0
    cache: dict[str, VariatorPoint] = {}

    def point(log_xi: float) -> VariatorPoint:
        guess = _guess_of(cache["last"]) if "last" in cache else None
        pt = variator_point_guessed(ratio, math.exp(log_xi), params, belt_length,
                                    center_distance, shift, guess)
        cache["last"] = pt
        return pt

    a_p, a_s = wrap_angles_for_ratio(ratio, belt_length, center_distance)
    wedge = params.friction_coefficient / math.sin(params.sheave_half_angle)
    end = -sign * wedge * min(a_p, a_s) * 1.2
    near = 0.0
    for _ in range(60):  # shrink the far end of the bracket until both pulleys hold
        try:
            far_tau = point(end).torque_ratio
            break
        except (ValueError, CMMSolveError):
            end = 0.5 * (end + near) if abs(end - near) > 1e-6 else near
    else:  # pragma: no cover - the bracket always shrinks to a solvable point
        raise CMMSolveError(f"point_at_torque_ratio: no solvable tension ratio at ratio "
                            f"{ratio:.6g}")
    # walk the far end outwards while it still solves, to reach close to gross slip
    step = 0.5 * abs(end)
    while step > 1e-4 * abs(end):
        try:
            far_tau = point(end - sign * step).torque_ratio
            end -= sign * step
        except (ValueError, CMMSolveError):
            step *= 0.5
    if sign * torque_ratio > sign * far_tau:
        raise ValueError(f"torque_ratio = {torque_ratio!r} is out of range: at ratio "
                         f"{ratio:.6g} the belt reaches gross slip at |tau| = "
                         f"{abs(far_tau):.6g}")
    log_xi = optimize.brentq(lambda x: point(x).torque_ratio - torque_ratio,
                             min(end, near), max(end, near), xtol=1e-13, rtol=1e-13)
    return point(log_xi)


def gross_slip_torque_ratio(ratio: float, params: CMMParams, belt_length: float,
                            center_distance: float, sign: float = 1.0) -> float:
    """Largest ``|tau|`` the CMM belt carries at ``ratio`` (gross slip of either pulley).

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    sign : float
        Direction of the torque [-]: ``+1`` driving, ``-1`` coasting.
    """
    try:
        point_at_torque_ratio(ratio, sign * 1e3, params, belt_length, center_distance)
    except ValueError as err:
        return float(str(err).rsplit("= ", 1)[-1])
    raise CMMSolveError("gross_slip_torque_ratio: no gross slip found")  # pragma: no cover


def _creep_slope(point: VariatorPoint, params: CMMParams, belt_length: float,
                 center_distance: float, shift_step: float, xi_step: float = 1e-5) -> float:
    """``D = d ln(kappa) / d w_p`` at constant ``tau`` by the implicit-function rule.

    Central differences in ``w_p`` at fixed ``xi_p`` and a forward difference in ``ln xi_p``
    at ``w_p = 0``: ``D = k_w - k_x tau_w / tau_x``.
    """
    g = _guess_of(point)
    args = (point.ratio, params, belt_length, center_distance)

    def at(xi: float, w: float) -> VariatorPoint:
        return variator_point_guessed(args[0], xi, *args[1:], shift=w, guess=g)

    up, down = at(point.tension_ratio, shift_step), at(point.tension_ratio, -shift_step)
    xi_pt = at(point.tension_ratio * math.exp(xi_step), 0.0)
    k_w = (math.log(up.thrust_ratio) - math.log(down.thrust_ratio)) / (2.0 * shift_step)
    t_w = (up.torque_ratio - down.torque_ratio) / (2.0 * shift_step)
    k_x = (math.log(xi_pt.thrust_ratio) - math.log(point.thrust_ratio)) / xi_step
    t_x = (xi_pt.torque_ratio - point.torque_ratio) / xi_step
    return k_w - k_x * t_w / t_x


def creep_gain(ratio: float, torque_ratio: float, params: CMMParams, belt_length: float,
               center_distance: float, *, shift_step: float = 2e-5,
               point: VariatorPoint | None = None) -> dict[str, float]:
    """Creep-mode shift law at ``(i, tau)``: thrust ratio and its sensitivity to the shift.

    Returns ``thrust_ratio`` ``kappa`` (steady), ``log_slope`` ``D = d ln(kappa) / d w_p``
    at constant ``tau`` and ``creep_coefficient`` ``k_c = i (1 + alpha_p / (alpha_s i)) / D``
    [-] of the linearised law

        di/dt = -k_c omega_p ln(F_p / (kappa F_s))

    (the logarithmic creep law of Carbone et al. 2007, Mech. Mach. Theory 42: 409-428,
    with ``di/dt = -omega_p i (1 + alpha_p / (alpha_s i)) w_p`` from the belt length).
    ``point`` may pass the steady solution at ``(i, tau)`` if it is known.

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    torque_ratio : float
        Torque ratio ``tau = T_p / T_p,max`` [-].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    shift_step : float
        Step in ``w_p`` of the finite difference for ``D`` [-].
    point : VariatorPoint, optional
        The steady solution at ``(i, tau)`` if it is known.
    """
    base = point if point is not None else point_at_torque_ratio(
        ratio, torque_ratio, params, belt_length, center_distance)
    slope = _creep_slope(base, params, belt_length, center_distance, shift_step)
    a_p, a_s = base.primary.wrap, base.secondary.wrap
    factor = ratio * (1.0 + a_p / (a_s * ratio))
    return {"thrust_ratio": base.thrust_ratio, "log_slope": slope,
            "creep_coefficient": factor / slope, "tension_ratio": base.tension_ratio}


def table_row(ratio: float, torque_ratios: Any, params: CMMParams, belt_length: float,
              center_distance: float) -> list[dict[str, float]]:
    """Thrust ratio and creep coefficient along one ratio, by continuation in ``tau``.

    The torque ratios are visited from 0 outwards in each direction; each solve starts from
    the previous one (secant on ``ln xi_p``, warm-started pulleys).  Returns one dict per
    torque ratio, in the given order.

    Parameters
    ----------
    ratio : float
        Geometric ratio ``i = R_s / R_p`` [-].
    torque_ratios : sequence of float
        Torque ratios of the row [-].
    params : CMMParams
        Friction, groove, pulley deformation, band-segment option and wrap grid.
    belt_length : float
        Belt pitch length [m].
    center_distance : float
        Distance between the pulley axes [m].
    """
    taus = [float(t) for t in torque_ratios]
    out: dict[int, dict[str, float]] = {}
    zero = variator_point_guessed(ratio, 1.0, params, belt_length, center_distance)
    for sign in (1.0, -1.0):
        order = sorted((k for k, t in enumerate(taus) if sign * t > 0.0 or
                        (t == 0.0 and sign > 0)), key=lambda k: abs(taus[k]))
        prev = [(0.0, zero)]
        for k in order:
            target = taus[k]
            if target == 0.0:
                point = zero
            else:
                point = _secant_tau(ratio, target, prev, params, belt_length, center_distance)
            prev.append((math.log(point.tension_ratio), point))
            gain = creep_gain(ratio, target, params, belt_length, center_distance,
                              point=point)
            out[k] = {"ratio": ratio, "torque_ratio": target, **gain}
    return [out[k] for k in range(len(taus))]


def _secant_tau(ratio: float, target: float, prev: list, params: CMMParams,
                belt_length: float, center_distance: float) -> VariatorPoint:
    """Solve ``tau(ln xi) = target`` by the secant method from the last two solutions."""
    (x0, p0), (x1, p1) = (prev[-2], prev[-1]) if len(prev) > 1 else (prev[0], prev[0])
    t0, t1 = p0.torque_ratio, p1.torque_ratio
    if len(prev) > 1 and t1 != t0:
        x = x1 + (target - t1) * (x1 - x0) / (t1 - t0)
    else:
        x = x1 - target * 0.5
    last = p1
    for _ in range(30):
        try:
            pt = variator_point_guessed(ratio, math.exp(x), params, belt_length,
                                        center_distance, guess=_guess_of(last))
        except (ValueError, CMMSolveError):  # overshot into gross slip: step back halfway
            x = 0.5 * (x + x1)
            continue
        if abs(pt.torque_ratio - target) < 1e-12:
            return pt
        x0, t0, x1, t1, last = x1, t1, x, pt.torque_ratio, pt
        if t1 == t0:
            break
        x = x1 + (target - t1) * (x1 - x0) / (t1 - t0)
    return point_at_torque_ratio(ratio, target, params, belt_length, center_distance)
