"""Fuzzy ratio controller of seed 004 (section 3.5.2, Fig. 2b), smooth enough for NMPC.

Seed 004 describes the ratio controller only in words: "Input signals are the difference
between the target ratio and the actual ratio, and deviation of the rate of change, the control
signal is the duty cycle signal to control ratio control valve. Fig. 2 (b) is the fuzzy
controller output surface."  The figure did not survive, so this module is a standard,
documented design that produces such a surface:

* Inputs: the ratio error ``e = i_target - i`` [-] and its rate ``de/dt`` [1/s], each divided by
  a scale (:class:`FuzzyRatioSettings`) onto the normalised universe ``[-1, 1]``.
* Fuzzification: ``n`` = 5 or 7 linguistic terms (NB, NM, NS, ZE, PS, PM, PB) with **Gaussian**
  membership functions centred evenly on ``[-1, 1]``.  Gaussians (not triangles) make the
  surface infinitely differentiable, so the controller can be linearised exactly and used in
  an NMPC/Ipopt loop without kinks.
* Rules: a PD-like diagonal (Macvicar-Whelan) table, ``output index = clip(i + j - m)``, i.e.
  the command follows ``sat(e + de)`` in the normalised variables.
* Inference: zero-order Sugeno, product t-norm, weighted average of the rule singletons::

      u(e, de) = sum_ij mu_i(e_n) mu_j(de_n) s[R_ij] / sum_ij mu_i(e_n) mu_j(de_n)

  which lies between the smallest and the largest singleton, so ``|u| <= 1``.

Why the default surface is odd and monotone: the centres, the singletons and the table are
antisymmetric, which gives ``u(-e, -de) = -u(e, de)`` and ``u(0, 0) = 0``.  The normalised
Gaussian firing degrees of one input are an exponential family in the centre with natural
parameter ``x / sigma^2`` (the ``x^2`` term cancels in the normalisation), so they have a
monotone likelihood ratio in ``x``; the weighted average of a table that is non-decreasing in
both indices is therefore non-decreasing in both inputs, for every width.  For the same reason
the output saturates smoothly: far out in one input the outermost term of that input dominates
and ``u`` tends to that term's row (or column) of rules averaged over the other input; far out in
both inputs it tends to the singleton of the corner rule (+-1 for the default table).

The output ``u`` in ``[-1, 1]`` is the normalised valve command; :func:`duty_cycle` maps it to
the duty cycle of the ratio control valve, 0.5 meaning "hold".  ``u > 0`` (ratio below target)
asks for a larger ratio (a downshift); which valve direction that is belongs to the hydraulic
plumbing and is decided where the controller is connected.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi._math import backend
from cvt_casadi.parameters import Parameters, quantity

TERM_NAMES: dict[int, tuple[str, ...]] = {
    5: ("NB", "NS", "ZE", "PS", "PB"),
    7: ("NB", "NM", "NS", "ZE", "PS", "PM", "PB"),
}
"""Linguistic term names per number of terms (negative big ... positive big)."""


def diagonal_rule_table(n_terms: int) -> tuple[tuple[int, ...], ...]:
    """PD-like diagonal rule table ``R[i][j] = clip(i + j - m, 0, n - 1)``, ``m = (n - 1) / 2``.

    ``i`` indexes the error term, ``j`` the error-rate term and the entry is the index of the
    output singleton.  For ``n_terms = 7`` (rows: error, columns: error rate)::

                 de:  NB  NM  NS  ZE  PS  PM  PB
            e = NB    NB  NB  NB  NB  NM  NS  ZE
                NM    NB  NB  NB  NM  NS  ZE  PS
                NS    NB  NB  NM  NS  ZE  PS  PM
                ZE    NB  NM  NS  ZE  PS  PM  PB
                PS    NM  NS  ZE  PS  PM  PB  PB
                PM    NS  ZE  PS  PM  PB  PB  PB
                PB    ZE  PS  PM  PB  PB  PB  PB

    and for ``n_terms = 5``::

                 de:  NB  NS  ZE  PS  PB
            e = NB    NB  NB  NB  NS  ZE
                NS    NB  NB  NS  ZE  PS
                ZE    NB  NS  ZE  PS  PB
                PS    NS  ZE  PS  PB  PB
                PB    ZE  PS  PB  PB  PB

    Parameters
    ----------
    n_terms : int
        Number of linguistic terms per input (odd).
    """
    n = int(n_terms)
    m = (n - 1) // 2
    return tuple(tuple(min(max(i + j - m, 0), n - 1) for j in range(n)) for i in range(n))


def _even_points(n: int) -> tuple[float, ...]:
    """``n`` evenly spaced points on ``[-1, 1]``, exactly antisymmetric."""
    half = (n - 1) / 2
    return tuple((k - half) / half for k in range(n))


@dataclasses.dataclass(frozen=True)
class FuzzyRatioSettings(Parameters):
    """Settings of the fuzzy ratio controller (seed 004, section 3.5.2).

    ``error_scale`` and ``error_rate_scale`` are the ratio error and error rate that reach the
    edge of the normalised universe; near the origin the controller acts like a PD law with
    ``u ~ g (e / error_scale + de / error_rate_scale)`` (``g`` from
    :func:`small_signal_gains`), i.e. derivative time ``error_scale / error_rate_scale``.

    ``rule_table`` is a tuple of ``n_terms`` rows (error terms NB..PB) of ``n_terms``
    output-singleton indices (error-rate terms NB..PB); ``None`` selects the PD-like diagonal
    table of :func:`diagonal_rule_table` (shown there).  ``output_singletons`` are the
    ``n_terms`` output values in ``[-1, 1]`` (index 0 = NB); ``None`` selects evenly spaced
    ``-1 ... 1``.  Use :attr:`rules` and :attr:`singletons` for the resolved values.
    """

    # assumption: full command at a ratio error of 0.2 (about 10 % of the 0.44-2.45 ratio span
    # of seed 004's CVT), a tuning choice, not a seed value
    error_scale: float = quantity("-", low=0.0, default=0.2,
                                  description="ratio error mapped to the universe edge 1")
    # assumption: 1 /s is a fast ratio rate (full span in ~2 s), so the derivative time is
    # 0.2 s, shorter than the valve-plus-shift response
    error_rate_scale: float = quantity("1/s", low=0.0, default=1.0,
                                       description="ratio-error rate mapped to the edge 1")
    n_terms: int = quantity("-", low=5, high=7, low_inclusive=True, default=7,
                            description="number of linguistic terms per input (5 or 7)")
    # 0.5: neighbouring Gaussians cross at exp(-1/2) = 0.61, their sum over the universe stays
    # within 1 ... 1.3 and the normalised slope du/de_n at de = 0 stays within 0.38 ... 1.14
    # over the universe; at 0.3 it already spans 0.04 ... 2.8 (a staircase with flat treads
    # between the centres, useless for linearisation), hence the lower bound
    membership_width: float = quantity(
        "-", low=0.3, high=2.0, low_inclusive=True, default=0.5,
        description="Gaussian standard deviation / spacing of neighbouring centres")
    rule_table: tuple[tuple[int, ...], ...] | None = dataclasses.field(
        default=None, metadata={"description": "output-singleton index per (error, rate) term"
                                               " pair; None = diagonal PD table"})
    output_singletons: tuple[float, ...] | None = dataclasses.field(
        default=None, metadata={"description": "output value of each term [-], in [-1, 1];"
                                               " None = evenly spaced"})

    def _check_relations(self) -> None:
        owner = type(self).__name__
        if self.n_terms not in TERM_NAMES:
            raise ValueError(f"{owner}.n_terms = {self.n_terms!r} is not allowed: must be 5 or 7")
        n = int(self.n_terms)
        object.__setattr__(self, "n_terms", n)
        if self.rule_table is not None:
            object.__setattr__(self, "rule_table", _checked_table(owner, self.rule_table, n))
        if self.output_singletons is not None:
            object.__setattr__(self, "output_singletons",
                               _checked_singletons(owner, self.output_singletons, n))

    @property
    def rules(self) -> tuple[tuple[int, ...], ...]:
        """The rule table in use (``rule_table`` or the default diagonal table)."""
        return self.rule_table if self.rule_table is not None else diagonal_rule_table(
            self.n_terms)

    @property
    def singletons(self) -> tuple[float, ...]:
        """The output singletons in use, index 0 = NB [-]."""
        if self.output_singletons is not None:
            return self.output_singletons
        return _even_points(self.n_terms)

    @property
    def centres(self) -> tuple[float, ...]:
        """Centres of the membership functions on the normalised universe [-]."""
        return _even_points(self.n_terms)

    @property
    def sigma(self) -> float:
        """Standard deviation of the Gaussians on the normalised universe [-]."""
        return self.membership_width * 2.0 / (self.n_terms - 1)


def _checked_table(owner: str, table: Any, n: int) -> tuple[tuple[int, ...], ...]:
    """Validate a rule table (``n`` rows of ``n`` integer indices ``0 .. n-1``) as tuples."""
    name = f"{owner}.rule_table"
    shape = f"must be n_terms = {n} rows of {n} output-singleton indices"
    if isinstance(table, (str, bytes)) or not hasattr(table, "__len__") or len(table) != n:
        raise ValueError(f"{name} = {table!r} has the wrong shape: {shape}")
    rows = []
    for i, row in enumerate(table):
        if isinstance(row, (str, bytes)) or not hasattr(row, "__len__") or len(row) != n:
            raise ValueError(f"{name}[{i}] = {row!r} has the wrong length: {shape}")
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not 0 <= v < n:
                raise ValueError(f"{name}[{i}][{j}] = {v!r} is out of range: must be an "
                                 f"integer 0 <= value <= {n - 1}")
        rows.append(tuple(int(v) for v in row))
    return tuple(rows)


def _checked_singletons(owner: str, values: Any, n: int) -> tuple[float, ...]:
    """Validate ``n`` output singletons in ``[-1, 1]``; return them as a tuple of floats."""
    name = f"{owner}.output_singletons"
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or len(values) != n:
        raise ValueError(f"{name} = {values!r} has the wrong length: must be n_terms = {n} "
                         "values in [-1, 1]")
    for k, v in enumerate(values):
        if (isinstance(v, bool) or not isinstance(v, numbers.Real)
                or not (math.isfinite(v) and -1.0 <= v <= 1.0)):
            raise ValueError(f"{name}[{k}] = {v!r} is out of range: must be -1 <= value <= 1")
    return tuple(float(v) for v in values)


def memberships(x: Any, settings: FuzzyRatioSettings) -> list[Any]:
    """Membership degrees ``exp(-(x - c_k)^2 / (2 sigma^2))`` of a normalised input [-].

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Number of terms and width.
    x : float, numpy.ndarray or casadi SX/MX
        Input on the normalised universe [-] (1 = the universe edge).

    Returns
    -------
    list
        One degree in ``(0, 1]`` per term, NB first; 1 exactly at the term's centre.
        Far outside the universe (``|x| > ~6``) the raw degrees underflow; the controller
        therefore uses :func:`_log_firing`, not these values.
    """
    m = backend(x)
    s = settings.sigma
    return [m.exp(-0.5 * ((x - c) / s) ** 2) for c in settings.centres]


def _log_firing(x: Any, settings: FuzzyRatioSettings) -> list[Any]:
    """``log mu_k(x)`` plus a shift common to all ``k`` that keeps ``exp`` finite.

    ``log mu_k = (x c_k - c_k^2 / 2 - x^2 / 2) / sigma^2``.  The common ``x^2`` term is replaced
    by the pseudo-Huber ``sqrt(1 + x^2) - 1``, which is within 0.5 of ``max_k (x c_k - c_k^2 /
    2)`` for all ``x`` (centres in ``[-1, 1]``), so the largest exponent stays in
    ``[-(0.5 + h^2 / 8), 0.5] / sigma^2`` and no weight overflows or all underflow.  The shift
    is the same for every term, so the normalised firing degrees are exactly those of
    :func:`memberships`.
    """
    m = backend(x)
    s2 = settings.sigma ** 2
    shift = m.sqrt(1.0 + x * x) - 1.0
    return [(x * c - 0.5 * c * c - shift) / s2 for c in settings.centres]


def fuzzy_output(error: Any, error_rate: Any, settings: FuzzyRatioSettings) -> Any:
    """Normalised valve command ``u`` in ``[-1, 1]`` (zero-order Sugeno, product t-norm).

    Parameters
    ----------
    error : float, numpy.ndarray or casadi SX/MX
        Ratio error ``e = i_target - i`` [-].
    error_rate : float, numpy.ndarray or casadi SX/MX
        Its rate of change ``de/dt`` [1/s].
    settings : FuzzyRatioSettings
        Scales, terms, rule table and singletons.

    Returns
    -------
    float, numpy.ndarray or casadi SX/MX
        ``sum_ij mu_i mu_j s[R_ij] / sum_ij mu_i mu_j`` [-], between the smallest and the
        largest singleton (up to rounding, ~1e-16); ``u > 0`` asks for a larger ratio.
    """
    m = backend(error, error_rate)
    w_e = [m.exp(a) for a in _log_firing(error / settings.error_scale, settings)]
    w_d = [m.exp(a) for a in _log_firing(error_rate / settings.error_rate_scale, settings)]
    s = settings.singletons
    numerator = 0.0
    for w_i, row in zip(w_e, settings.rules, strict=True):
        numerator = numerator + w_i * sum(w_j * s[r] for w_j, r in zip(w_d, row, strict=True))
    return numerator / (sum(w_e) * sum(w_d))


def duty_cycle(error: Any, error_rate: Any, settings: FuzzyRatioSettings) -> Any:
    """Duty cycle of the ratio control valve ``(1 + u) / 2`` in ``[0, 1]`` [-]; 0.5 = hold.

    Parameters
    ----------
    error : float, numpy.ndarray or casadi SX/MX
        Ratio error ``e = i_target - i`` [-].
    error_rate : float, numpy.ndarray or casadi SX/MX
        Its rate of change ``de/dt`` [1/s].
    settings : FuzzyRatioSettings
        Controller settings.
    """
    return 0.5 * (1.0 + fuzzy_output(error, error_rate, settings))


def fuzzy_function(settings: FuzzyRatioSettings) -> cs.Function:
    """CasADi Function ``(error [-], error_rate [1/s]) -> u [-]`` of :func:`fuzzy_output` (SX).

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Controller settings.
    """
    e = cs.SX.sym("error")
    de = cs.SX.sym("error_rate")
    return cs.Function("fuzzy_ratio", [e, de], [fuzzy_output(e, de, settings)],
                       ["error", "error_rate"], ["u"])


def small_signal_gains(settings: FuzzyRatioSettings) -> tuple[float, float]:
    """Slopes of the surface at the origin: ``(du/de [-], du/d(de/dt) [s])``.

    They are the equivalent PD gains of the controller for small errors (normalised command
    per unit ratio error, and per unit error rate).

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Controller settings.
    """
    f = fuzzy_function(settings)
    e, de = cs.SX.sym("e"), cs.SX.sym("de")
    grad = cs.Function("g", [e, de], [cs.jacobian(f(e, de), cs.vertcat(e, de))])
    g = grad(0.0, 0.0).full().ravel()
    return float(g[0]), float(g[1])


def surface(settings: FuzzyRatioSettings, n: int = 41, span: float = 1.0):
    """Grid ``(E [-], DE [1/s], U [-])`` of the output surface over ``span`` times the scales.

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Controller settings.
    n : int
        Grid points per input.
    span : float
        Range as a multiple of the scales [-] (1 = the normalised universe).
    """

    e = np.linspace(-span, span, n) * settings.error_scale
    de = np.linspace(-span, span, n) * settings.error_rate_scale
    grid_e, grid_de = np.meshgrid(e, de, indexing="ij")
    return grid_e, grid_de, fuzzy_output(grid_e, grid_de, settings)


def plot_output_surface(settings: FuzzyRatioSettings, ax: Any = None, *, n: int = 41,
                        span: float = 1.0) -> Any:
    """3-D output surface ``u(e, de/dt)`` of the controller (seed 004, Fig. 2b).

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Controller settings.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Axes with ``projection="3d"``; a new figure is made if omitted.
    n : int
        Grid points per input.
    span : float
        Plotted range as a multiple of the scales [-] (1 = the normalised universe).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(7, 5.5))
        ax = fig.add_subplot(projection="3d")
    elif getattr(ax, "name", "") != "3d":
        raise ValueError(f"ax = {ax!r} must be a 3-D axes (projection='3d')")
    grid_e, grid_de, u = surface(settings, n, span)
    ax.plot_surface(grid_e, grid_de, u, cmap="viridis", rstride=1, cstride=1, linewidth=0.2,
                    edgecolor="k", alpha=0.9)
    ax.set_xlabel("ratio error e [-]")
    ax.set_ylabel("error rate de/dt [1/s]")
    ax.set_zlabel("valve command u [-]")
    ax.set_zlim(-1.0, 1.0)
    ax.set_title("Fuzzy ratio controller output surface (seed 004, Fig. 2b)")
    return ax.figure


def plot_memberships(settings: FuzzyRatioSettings, ax: Any = None, *, span: float = 1.5) -> Any:
    """Gaussian membership functions on the normalised universe, one line per term.

    Parameters
    ----------
    settings : FuzzyRatioSettings
        Controller settings.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if omitted.
    span : float
        Plotted range of the normalised universe [-].

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
    x = np.linspace(-span, span, 301)
    for name, mu in zip(TERM_NAMES[settings.n_terms], memberships(x, settings), strict=True):
        ax.plot(x, mu, label=name)
    ax.set_xlabel("normalised input (e / error_scale or rate / error_rate_scale) [-]")
    ax.set_ylabel("membership degree [-]")
    ax.set_ylim(0.0, 1.25)
    ax.legend(ncol=settings.n_terms, fontsize="small", loc="upper center")
    return ax.figure
