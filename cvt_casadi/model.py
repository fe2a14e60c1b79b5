"""Named symbolic DAE models: the core every component, simulation and controller shares.

A :class:`Model` holds scalar, named signals with units and nominal scales

* states ``x`` with right-hand sides ``ode`` (``dx/dt = ode(x, z, u, p)``),
* algebraic variables ``z`` with residuals ``alg`` (``0 = alg(x, z, u, p)``, index 1),
* inputs ``u`` (time-varying, given by the user or a controller),
* parameters ``p`` (constant during a run, numeric default value, can be overridden),
* outputs ``y = h(x, z, u, p)``.

Models are assembled with :class:`ModelBuilder`; :meth:`ModelBuilder.build` checks the model
(a derivative for every state, a residual for every algebraic variable, unique names, scalar
expressions, no free symbols, a structurally regular algebraic Jacobian) and returns an
immutable :class:`Model` that yields compiled ``casadi.Function`` objects.  :func:`compose`
connects named outputs of models to named inputs of others and returns one Model.

The core knows no physics: components build Models, simulation and linearisation consume them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from functools import cached_property
from typing import Any

import casadi as cs
import numpy as np

from ._threading import serialized

KINDS = ("state", "algebraic", "input", "parameter", "output")

#: unit of the time integral of a signal of the given unit
INTEGRAL_UNITS = {"W": "J", "kg/s": "kg", "m/s": "m", "rad/s": "rad", "N": "N s", "-": "s",
                  "1/s": "-"}


class ModelError(ValueError):
    """A model is malformed (missing equation, duplicate name, free symbol, ...)."""


@dataclasses.dataclass(frozen=True)
class Signal:
    """Metadata of one named scalar signal.

    Attributes
    ----------
    name : str
        Unique name within the model, e.g. ``"primary_speed"``.
    kind : str
        One of ``"state"``, ``"algebraic"``, ``"input"``, ``"parameter"``, ``"output"``.
    unit : str
        SI unit, ``"-"`` for dimensionless.
    nominal : float
        Typical magnitude [SI]; used to scale integrator tolerances and NLPs.
    value : float or None
        Start value [SI] (state), initial guess (algebraic), default (input) or value (parameter).
    bounds : tuple of float
        Allowed interval [SI]: of inputs and parameters (checked before any solver runs), of
        states (the physically admissible range: initial states are checked, optimisers use
        it as lbx/ubx), of outputs (documentation, optional path constraints).
    description : str
        One-line meaning.
    """

    name: str
    kind: str
    unit: str
    nominal: float = 1.0
    value: float | None = None
    bounds: tuple[float, float] = (-math.inf, math.inf)
    description: str = ""

    def check(self, value: float, what: str = "value") -> None:
        """Raise ``ValueError`` if ``value`` is not finite or lies outside :attr:`bounds`."""
        lo, hi = self.bounds
        v = float(value)
        if not math.isfinite(v) or v < lo or v > hi:
            raise ValueError(
                f"{self.kind} '{self.name}' {what} = {value!r} [{self.unit}] is out of range: "
                f"must be finite and within [{lo:g}, {hi:g}]"
            )


@dataclasses.dataclass(frozen=True)
class Event:
    """A zero-crossing event of a model.

    The event fires when ``indicator`` crosses zero from positive to negative (write it so it is
    positive before the event).  ``reset`` maps state names to expressions giving their values
    just after the event (other states are continuous); a ``terminal`` event ends the run.

    Parameters
    ----------
    name : str
        Event name (unique in the model).
    indicator : casadi expression
        Scalar expression [SI] (e.g. a signal minus its threshold); the event fires when it
        crosses zero from positive to negative.
    reset : mapping of str to casadi expression
        New values of states just after the event, by state name.
    terminal : bool
        Stop the simulation at the event.
    description : str
        One-line meaning.
    """

    name: str
    indicator: Any
    reset: Mapping[str, Any]
    terminal: bool = False
    description: str = ""


def _symbol_factory(symbol_type: str):
    if symbol_type == "SX":
        return cs.SX
    if symbol_type == "MX":
        return cs.MX
    raise ModelError(f"symbol_type = {symbol_type!r} is not allowed: must be 'SX' or 'MX'")


class ParameterView:
    """Attribute access to a parameter dataclass where chosen fields are model symbols.

    Components read parameters as attributes (``params.friction_coefficient``); a view returns
    the CasADi parameter symbol for fields declared symbolic and the plain number otherwise, so
    one formula serves both fixed and optimisable parameters.

    Parameters
    ----------
    params : Parameters
        The numeric parameter set.
    symbols : mapping of str to casadi symbol
        The symbols of the fields declared symbolic, by field name.
    """

    def __init__(self, params: Any, symbols: Mapping[str, Any]):
        self._params = params
        self._symbols = dict(symbols)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        if name in self._symbols:
            return self._symbols[name]
        return getattr(self._params, name)

    @property
    def numeric(self) -> Any:
        """The underlying numeric parameter set."""
        return self._params


def numeric_parameters(params: Any) -> Any:
    """The numeric parameter set behind ``params`` (a parameter set or a
    :class:`ParameterView` of one): for values that must stay numbers (limits, start values,
    curve shapes solved numerically).

    Parameters
    ----------
    params : Parameters or ParameterView
        A parameter set or a view of one.
    """
    return params.numeric if isinstance(params, ParameterView) else params


class ModelBuilder:
    """Mutable builder of a :class:`Model`.

    Parameters
    ----------
    name : str
        Model name (used for Functions and plots).
    symbol_type : {"SX", "MX"}
        CasADi symbol class for the model's variables.
    vocabulary : callable, optional
        ``vocabulary(name)`` returns the entry of a signal name (an object with ``unit``,
        ``nominal``, ``description`` and ``bounds``) or None.  With a vocabulary every
        declared signal must be in it: the unit and the description come from it (a differing
        unit is an error), the nominal and the bounds are defaults (the bounds may be narrowed,
        not widened).  The library passes :func:`cvt_casadi.signals.lookup`.
    """

    def __init__(self, name: str, symbol_type: str = "SX",
                 vocabulary: Callable[[str], Any] | None = None):
        self.name = name
        self.symbol_type = symbol_type
        self.vocabulary = vocabulary
        self._sym = _symbol_factory(symbol_type)
        self._signals: dict[str, Signal] = {}
        self._symbols: dict[str, Any] = {}
        self._ode: dict[str, Any] = {}
        self._alg: dict[str, Any] = {}
        self._outputs: dict[str, Any] = {}
        self._events: dict[str, Event] = {}

    # -- declarations -------------------------------------------------------------------
    def _resolve(self, name: str, kind: str, unit: str | None, nominal: float | None,
                 bounds: tuple[float, float] | None, description: str) -> tuple:
        """Unit, nominal, bounds and description of a new signal (vocabulary applied)."""
        entry = self.vocabulary(name) if self.vocabulary is not None else None
        if self.vocabulary is not None and entry is None:
            raise ModelError(f"model '{self.name}': {kind} '{name}' is not in the signal "
                             "vocabulary (add it to cvt_casadi/signals.py)")
        if entry is None:
            if unit is None:
                raise ModelError(f"model '{self.name}': {kind} '{name}' needs a unit")
            return (unit, 1.0 if nominal is None else nominal,
                    (-math.inf, math.inf) if bounds is None else tuple(bounds), description)
        if unit is not None and unit != entry.unit:
            raise ModelError(f"model '{self.name}': {kind} '{name}' is declared in "
                             f"[{unit}], the vocabulary says [{entry.unit}]")
        lo, hi = entry.bounds
        if bounds is not None:
            if bounds[0] < lo or bounds[1] > hi:
                raise ModelError(
                    f"model '{self.name}': bounds {tuple(bounds)} of '{name}' widen the "
                    f"vocabulary's physical bounds ({lo:g}, {hi:g})")
            lo, hi = bounds
        return (entry.unit, entry.nominal if nominal is None else nominal, (lo, hi),
                description or entry.description)

    def _declare(self, signal: Signal) -> Any:
        if signal.name in self._signals:
            raise ModelError(
                f"model '{self.name}': signal name '{signal.name}' is declared twice "
                f"(as {self._signals[signal.name].kind} and as {signal.kind})"
            )
        if not (signal.nominal > 0 and math.isfinite(signal.nominal)):
            raise ModelError(
                f"model '{self.name}': nominal of '{signal.name}' = {signal.nominal!r} "
                "must be finite and > 0"
            )
        self._signals[signal.name] = signal
        sym = self._sym.sym(signal.name)
        self._symbols[signal.name] = sym
        return sym

    def state(self, name: str, unit: str | None = None, *, nominal: float | None = None,
              start: float = 0.0, bounds: tuple[float, float] | None = None,
              description: str = "") -> Any:
        """Declare a differential state and return its symbol.

        ``bounds`` is the physically admissible range (checked for initial states before a
        solver runs; the lbx/ubx of optimisers).
        """
        unit, nominal, bounds, description = self._resolve(name, "state", unit, nominal, bounds,
                                                           description)
        return self._declare(Signal(name, "state", unit, nominal, float(start), bounds,
                                    description))

    def algebraic(self, name: str, unit: str | None = None, *, nominal: float | None = None,
                  guess: float = 0.0, description: str = "") -> Any:
        """Declare an algebraic variable (with an initial guess) and return its symbol."""
        unit, nominal, bounds, description = self._resolve(name, "algebraic", unit, nominal,
                                                           None, description)
        return self._declare(Signal(name, "algebraic", unit, nominal, float(guess), bounds,
                                    description))

    def input(self, name: str, unit: str | None = None, *, nominal: float | None = None,
              default: float = 0.0, bounds: tuple[float, float] | None = None,
              description: str = "") -> Any:
        """Declare an input (with default value and allowed bounds) and return its symbol."""
        unit, nominal, bounds, description = self._resolve(name, "input", unit, nominal, bounds,
                                                           description)
        return self._declare(Signal(name, "input", unit, nominal, float(default), bounds,
                                    description))

    def parameter(self, name: str, value: float, unit: str, *, nominal: float | None = None,
                  bounds: tuple[float, float] = (-math.inf, math.inf),
                  description: str = "") -> Any:
        """Declare a parameter with its numeric value and return its symbol.

        Parameters are named after their parameter-set field (``vehicle.mass``), not after
        the signal vocabulary.
        """
        nominal = abs(float(value)) if nominal is None and value != 0 else (nominal or 1.0)
        return self._declare(Signal(name, "parameter", unit, nominal, float(value),
                                    tuple(bounds), description))

    def parameters_from(self, params: Any, symbolic: Iterable[str] = (),
                        prefix: str = "") -> ParameterView:
        """Make fields of a :class:`~cvt_casadi.parameters.base.Parameters` set symbolic.

        Parameters
        ----------
        params : Parameters
            Numeric parameter set (validated dataclass).
        symbolic : iterable of str
            Field names that become model parameters (named ``prefix + field``); their
            allowed range comes from the field declaration.
        prefix : str
            Prefix of the parameter names in the model.

        Returns
        -------
        ParameterView
            Attribute access returning symbols for the symbolic fields, numbers otherwise.
        """
        info = params.field_info()
        symbols = {}
        for field in symbolic:
            if field not in info or "low" not in info[field]:
                numeric = sorted(k for k, v in info.items() if "low" in v)
                raise ModelError(
                    f"model '{self.name}': '{field}' is not a numeric field of "
                    f"{type(params).__name__}; valid fields: {numeric}"
                )
            meta = info[field]
            value = getattr(params, field)
            if not math.isfinite(float(value)):
                raise ModelError(
                    f"model '{self.name}': {type(params).__name__}.{field} = {value!r} cannot "
                    "be a symbolic parameter: it is not finite (it switches a feature off)")
            symbols[field] = self.parameter(
                prefix + field, getattr(params, field), meta["unit"],
                bounds=(meta["low"], meta["high"]), description=meta["description"])
        return ParameterView(params, symbols)

    # -- equations ------------------------------------------------------------------------
    def ode(self, name: str, expr: Any) -> None:
        """Set the right-hand side ``d(name)/dt = expr`` of state ``name``."""
        self._set_equation(self._ode, "state", name, expr)

    def alg(self, name: str, expr: Any) -> None:
        """Set the residual ``0 = expr`` associated with algebraic variable ``name``."""
        self._set_equation(self._alg, "algebraic", name, expr)

    def output(self, name: str, expr: Any, unit: str | None = None, *,
               nominal: float | None = None, description: str = "") -> Any:
        """Declare an output ``name = expr``; returns ``expr`` for reuse."""
        if name in self._signals:
            raise ModelError(
                f"model '{self.name}': output name '{name}' is already used by a "
                f"{self._signals[name].kind}"
            )
        unit, nominal, bounds, description = self._resolve(name, "output", unit, nominal, None,
                                                           description)
        self._signals[name] = Signal(name, "output", unit, nominal, bounds=bounds,
                                     description=description)
        self._outputs[name] = expr
        return expr

    def _set_equation(self, table: dict, kind: str, name: str, expr: Any) -> None:
        sig = self._signals.get(name)
        if sig is None or sig.kind != kind:
            valid = [n for n, s in self._signals.items() if s.kind == kind]
            raise ModelError(
                f"model '{self.name}': '{name}' is not a declared {kind}; {kind}s: {valid}"
            )
        if name in table:
            raise ModelError(f"model '{self.name}': equation for '{name}' is set twice")
        table[name] = expr

    def event(self, name: str, indicator: Any, reset: Mapping[str, Any] | None = None, *,
              terminal: bool = False, description: str = "") -> None:
        """Declare a zero-crossing event (see :class:`Event`).

        Parameters
        ----------
        name : str
            Unique event name (appears in the event log).
        indicator : expression
            Fires when it crosses zero from positive to negative.
        reset : mapping of str to expression, optional
            New values of states just after the event, as expressions of the values before.
        terminal : bool
            End the simulation at this event (a guard).
        """
        if name in self._events:
            raise ModelError(f"model '{self.name}': event '{name}' is declared twice")
        reset = dict(reset or {})
        bad = [k for k in reset if self._signals.get(k) is None
               or self._signals[k].kind != "state"]
        if bad:
            raise ModelError(f"model '{self.name}': event '{name}' resets {bad}, which are not "
                             "states")
        self._events[name] = Event(name, indicator, reset, terminal, description)

    def symbol(self, name: str) -> Any:
        """Symbol of a declared state, algebraic variable, input or parameter."""
        return self._symbols[name]

    def build(self) -> Model:
        """Check the model and return the immutable :class:`Model`."""
        signals = list(self._signals.values())
        missing_ode = [s.name for s in signals if s.kind == "state" and s.name not in self._ode]
        if missing_ode:
            raise ModelError(f"model '{self.name}': states without a derivative: {missing_ode}")
        missing_alg = [s.name for s in signals
                       if s.kind == "algebraic" and s.name not in self._alg]
        if missing_alg:
            raise ModelError(
                f"model '{self.name}': algebraic variables without an equation: {missing_alg}")
        return Model(
            self.name, self.symbol_type, signals, self._symbols,
            ode=self._ode, alg=self._alg, outputs=self._outputs,
            events=tuple(self._events.values()),
        )


class Model:
    """Immutable, checked, named symbolic DAE; see the module docstring.

    Do not construct directly: use :class:`ModelBuilder` or :func:`compose`.

    Parameters
    ----------
    name : str
        Model name.
    symbol_type : {"SX", "MX"}
        CasADi symbol class.
    signals : sequence of Signal
        Every signal of the model (states, algebraic variables, inputs, parameters, outputs).
    symbols : mapping of str to casadi symbol
        The symbol of each state, algebraic variable, input and parameter, by name.
    ode : mapping of str to casadi expression
        Right-hand side of each state, by state name.
    alg : mapping of str to casadi expression
        Residual of each algebraic variable, by name.
    outputs : mapping of str to casadi expression
        Expression of each output, by name.
    events : sequence of Event
        Zero-crossing events.
    """

    def __init__(self, name: str, symbol_type: str, signals: Sequence[Signal],
                 symbols: Mapping[str, Any], *, ode: Mapping[str, Any],
                 alg: Mapping[str, Any], outputs: Mapping[str, Any],
                 events: Sequence[Event] = ()):
        self.name = name
        self.symbol_type = symbol_type
        self._sym = _symbol_factory(symbol_type)
        #: CasADi symbol class of the model (``casadi.SX`` or ``casadi.MX``)
        self.symbol_class = self._sym
        self.signals: dict[str, Signal] = {}
        for s in signals:
            if s.name in self.signals:
                raise ModelError(f"model '{name}': signal name '{s.name}' is not unique")
            self.signals[s.name] = s
        by_kind = {k: tuple(s for s in signals if s.kind == k) for k in KINDS}
        self.states, self.algebraics = by_kind["state"], by_kind["algebraic"]
        self.inputs, self.parameters = by_kind["input"], by_kind["parameter"]
        self.outputs = by_kind["output"]
        self._symbols = {n: symbols[n] for n, s in self.signals.items()
                         if n in symbols and s.kind != "output"}
        self.x = self._column([self._symbols[s.name] for s in self.states])
        self.z = self._column([self._symbols[s.name] for s in self.algebraics])
        self.u = self._column([self._symbols[s.name] for s in self.inputs])
        self.p = self._column([self._symbols[s.name] for s in self.parameters])
        self.ode = self._column([ode[s.name] for s in self.states], "ode")
        self.alg = self._column([alg[s.name] for s in self.algebraics], "alg")
        self.y = self._column([outputs[s.name] for s in self.outputs], "output")
        self._output_exprs = dict(outputs)
        self.events: tuple[Event, ...] = tuple(events)
        self.indicators = self._column([e.indicator for e in self.events], "event indicator")
        self._check()

    # -- construction helpers -----------------------------------------------------------------
    def _column(self, items: list, what: str = "") -> Any:
        for item in items:
            if isinstance(item, (self._other_symbol_type(),)):
                raise ModelError(
                    f"model '{self.name}': an {what} expression is "
                    f"{type(item).__name__} but the model uses {self.symbol_type}")
            shape = getattr(item, "shape", (1, 1))
            if tuple(shape) != (1, 1):
                raise ModelError(
                    f"model '{self.name}': every {what or 'signal'} must be scalar; "
                    f"got shape {tuple(shape)}")
        if not items:
            return self._sym(0, 1)
        return self._sym(cs.vertcat(*[self._sym(i) if not isinstance(i, self._sym) else i
                                      for i in items]))

    def _other_symbol_type(self):
        return cs.MX if self._sym is cs.SX else cs.SX

    def _check(self) -> None:
        declared = [self._symbols[n] for n in self._symbols]
        resets = [v for e in self.events for v in e.reset.values()]
        exprs = cs.vertcat(self.ode, self.alg, self.y, self.indicators, *resets)
        names = [e.name for e in self.events]
        if len(set(names)) != len(names):
            raise ModelError(f"model '{self.name}': event names are not unique: {names}")
        for e in self.events:
            bad = [k for k in e.reset if k not in self.signals
                   or self.signals[k].kind != "state"]
            if bad:
                raise ModelError(f"model '{self.name}': event '{e.name}' resets non-states {bad}")
        free = [v for v in cs.symvar(exprs)
                if not any(cs.is_equal(v, d) for d in declared)]
        if free:
            raise ModelError(
                f"model '{self.name}': expressions use undeclared (free) symbols: "
                f"{sorted({v.name() for v in free})}")
        if self.nz:
            jac = cs.jacobian(self.alg, self.z)
            rank = cs.sprank(jac.sparsity())
            if rank < self.nz:
                raise ModelError(
                    f"model '{self.name}': the algebraic equations are structurally singular "
                    f"in the algebraic variables (rank {rank} < {self.nz}): not index 1")
        for s in self.signals.values():
            if s.value is not None and not math.isfinite(s.value):
                raise ModelError(f"model '{self.name}': value of '{s.name}' is not finite")
            if s.kind in ("input", "parameter", "state") and s.value is not None:
                s.check(s.value, "default" if s.kind != "state" else "start value")

    # -- sizes and names --------------------------------------------------------------------
    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def nz(self) -> int:
        """Number of algebraic variables."""
        return len(self.algebraics)

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def np(self) -> int:
        """Number of parameters."""
        return len(self.parameters)

    @property
    def ny(self) -> int:
        """Number of outputs."""
        return len(self.outputs)

    @property
    def names_of_events(self) -> list[str]:
        """Event names in :attr:`events` order."""
        return [e.name for e in self.events]

    @property
    def is_dae(self) -> bool:
        """True if the model has algebraic variables."""
        return self.nz > 0

    def names(self, kind: str) -> list[str]:
        """Names of all signals of ``kind`` in model order."""
        if kind not in KINDS:
            raise ValueError(f"kind = {kind!r} is not allowed: must be one of {list(KINDS)}")
        return [s.name for s in self.signals.values() if s.kind == kind]

    def signal(self, name: str) -> Signal:
        """Metadata of signal ``name``; the error lists valid names."""
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(
                f"model '{self.name}' has no signal '{name}'; valid names: "
                f"{sorted(self.signals)}") from None

    def index(self, name: str, kind: str | None = None) -> int:
        """Position of ``name`` within its group (``x``, ``z``, ``u``, ``p`` or ``y``)."""
        sig = self.signal(name)
        if kind is not None and sig.kind != kind:
            raise KeyError(
                f"model '{self.name}': '{name}' is a {sig.kind}, not a {kind}; "
                f"{kind}s: {self.names(kind)}")
        return self.names(sig.kind).index(name)

    def symbol(self, name: str) -> Any:
        """Symbol (state, algebraic, input, parameter) or expression (output) of ``name``."""
        sig = self.signal(name)
        if sig.kind == "output":
            return self._output_exprs[name]
        return self._symbols[name]

    # -- numeric vectors --------------------------------------------------------------------
    def default_vector(self, kind: str) -> np.ndarray:
        """Default values (start, guess, default input, parameter value) of a group."""
        return np.array([s.value for s in self.signals.values() if s.kind == kind], dtype=float)

    def vector(self, kind: str, values: Mapping[str, float] | None = None,
               base: np.ndarray | None = None, *, check_bounds: bool = True) -> np.ndarray:
        """Numeric vector of group ``kind`` from defaults (or ``base``) updated by ``values``.

        Unknown names raise ``KeyError`` listing the valid ones; inputs, parameters and states
        are checked against their bounds (``check_bounds=False``: states only for finiteness,
        e.g. to evaluate a simulated trajectory that left the admissible range).
        """
        names = self.names(kind)
        vec = self.default_vector(kind) if base is None else np.array(base, dtype=float)
        for name, value in (values or {}).items():
            if name not in names:
                raise KeyError(
                    f"model '{self.name}' has no {kind} '{name}'; {kind}s: {names}")
            value = float(value)
            sig = self.signals[name]
            if kind in ("input", "parameter") or (kind == "state" and check_bounds):
                sig.check(value)
            elif not math.isfinite(value):
                raise ValueError(f"{kind} '{name}' = {value!r} must be finite")
            vec[names.index(name)] = value
        return vec

    def nominal_vector(self, kind: str) -> np.ndarray:
        """Nominal scales of a group."""
        return np.array([s.nominal for s in self.signals.values() if s.kind == kind])

    # -- compiled Functions -------------------------------------------------------------------
    def _args(self) -> list:
        return [self.x, self.z, self.u, self.p]

    @cached_property
    def dae_function(self) -> cs.Function:
        """``(x, z, u, p) -> (ode, alg)``."""
        return cs.Function(f"{self.name}_dae", self._args(), [self.ode, self.alg],
                           ["x", "z", "u", "p"], ["ode", "alg"])

    @cached_property
    def output_function(self) -> cs.Function:
        """``(x, z, u, p) -> y``."""
        return cs.Function(f"{self.name}_outputs", self._args(), [self.y],
                           ["x", "z", "u", "p"], ["y"])

    @cached_property
    def event_function(self) -> cs.Function:
        """``(x, z, u, p) -> indicators`` (one row per event, in :attr:`events` order)."""
        return cs.Function(f"{self.name}_events", self._args(), [self.indicators],
                           ["x", "z", "u", "p"], ["indicators"])

    @cached_property
    def reset_functions(self) -> tuple[cs.Function, ...]:
        """Per event, ``(x, z, u, p) -> x_after`` (states not reset are unchanged)."""
        functions = []
        for e in self.events:
            after = [e.reset.get(s.name, self._symbols[s.name]) for s in self.states]
            functions.append(cs.Function(f"{self.name}_reset_{e.name}", self._args(),
                                         [self._column(after, "reset")],
                                         ["x", "z", "u", "p"], ["x_after"]))
        return tuple(functions)

    @cached_property
    def jacobian_function(self) -> cs.Function:
        """Exact Jacobians ``(x, z, u, p) -> (ode_x, ode_z, ode_u, alg_x, ..., y_u)``.

        Outputs are named ``<f>_<v>`` for ``f`` in ``ode, alg, y`` and ``v`` in ``x, z, u``.
        """
        outs, names = [], []
        for fname, f in (("ode", self.ode), ("alg", self.alg), ("y", self.y)):
            for vname, v in (("x", self.x), ("z", self.z), ("u", self.u)):
                outs.append(cs.jacobian(f, v))
                names.append(f"{fname}_{vname}")
        return cs.Function(f"{self.name}_jacobians", self._args(), outs,
                           ["x", "z", "u", "p"], names)

    @serialized
    def evaluate(self, x: Mapping[str, float] | None = None, z: Mapping[str, float] | None = None,
                 u: Mapping[str, float] | None = None,
                 p: Mapping[str, float] | None = None) -> dict[str, float]:
        """Evaluate derivatives, residuals and outputs at named values (defaults elsewhere).

        Returns a dict with ``"d<state>/dt"`` for each state, ``"res_<alg>"`` for each residual
        and each output by name.
        """
        args = [self.vector("state", x, check_bounds=False), self.vector("algebraic", z),
                self.vector("input", u), self.vector("parameter", p)]
        ode, alg = (np.array(v).ravel() for v in self.dae_function(*args))
        y = np.array(self.output_function(*args)).ravel()
        out = {f"d{n}/dt": float(v) for n, v in zip(self.names("state"), ode, strict=True)}
        out.update({f"res_{n}": float(v)
                    for n, v in zip(self.names("algebraic"), alg, strict=True)})
        out.update({n: float(v) for n, v in zip(self.names("output"), y, strict=True)})
        return out

    def __repr__(self) -> str:
        return (f"Model('{self.name}', {self.symbol_type}: {self.nx} states, {self.nz} algebraic, "
                f"{self.nu} inputs, {self.np} parameters, {self.ny} outputs)")


def compose(name: str, models: Sequence[Model], connections: Mapping[str, str],
            keep_connected_inputs: bool = True) -> Model:
    """Connect models into one.

    Parameters
    ----------
    name : str
        Name of the composed model.
    models : sequence of Model
        Models to join; all must use the same symbol type and have disjoint signal names.
    connections : mapping of str to str
        ``{input_name: source_name}``: each input is replaced by the source's expression.
        A source is an output, a state or an algebraic variable of any model (also the same
        one, if no loop arises).
    keep_connected_inputs : bool
        Keep each connected input's value visible as an output of the same name.

    Returns
    -------
    Model
        Inputs are the unconnected inputs; states, algebraic variables, parameters and outputs
        are the union.

    Raises
    ------
    ModelError
        On mixed symbol types, duplicate names, unknown connection ends or an algebraic loop
        (an output that depends on the input it drives, directly or through other connections).
    """
    if not models:
        raise ModelError("compose needs at least one model")
    types = {m.symbol_type for m in models}
    if len(types) > 1:
        raise ModelError(f"compose '{name}': models mix symbol types {sorted(types)}")
    owner: dict[str, str] = {}
    for m in models:
        for sname in m.signals:
            if sname in owner:
                raise ModelError(
                    f"compose '{name}': signal '{sname}' exists in both '{owner[sname]}' and "
                    f"'{m.name}'")
            owner[sname] = m.name
    all_signals = {n: s for m in models for n, s in m.signals.items()}
    symbols = {n: m._symbols[n] for m in models for n in m._symbols}
    out_exprs = {n: m._output_exprs[n] for m in models for n in m._output_exprs}
    sources = dict(out_exprs)
    sources.update({n: symbols[n] for n, s in all_signals.items()
                    if s.kind in ("state", "algebraic")})
    for inp, out in connections.items():
        if inp not in all_signals or all_signals[inp].kind != "input":
            raise ModelError(f"compose '{name}': '{inp}' is not an input of any model; inputs: "
                             f"{sorted(n for n, s in all_signals.items() if s.kind == 'input')}")
        if out not in sources:
            raise ModelError(f"compose '{name}': '{out}' is not an output, state or algebraic "
                             f"variable of any model; valid sources: {sorted(sources)}")
    conn_in = list(connections)
    sym_in = cs.vertcat(*[symbols[i] for i in conn_in])
    repl = cs.vertcat(*[sources[connections[i]] for i in conn_in])
    # Resolve chains (an output that depends on another connected input) by repeated
    # substitution; more rounds than connections means a loop.
    for _ in range(len(conn_in) + 1):
        dependent = [conn_in[k] for k in range(len(conn_in))
                     if cs.depends_on(repl[k], sym_in)]
        if not dependent:
            break
        repl = cs.substitute(repl, sym_in, repl)
    else:
        raise ModelError(f"compose '{name}': algebraic loop through connected inputs {dependent}")

    def subst(expr):
        return cs.substitute(expr, sym_in, repl) if conn_in else expr

    ode = {s.name: subst(m.ode[m.index(s.name)]) for m in models for s in m.states}
    alg = {s.name: subst(m.alg[m.index(s.name)]) for m in models for s in m.algebraics}
    outputs = {n: subst(e) for n, e in out_exprs.items()}
    signals = [s for s in all_signals.values() if s.name not in connections]
    if keep_connected_inputs:
        for k, inp in enumerate(conn_in):
            s = all_signals[inp]
            signals.append(Signal(inp, "output", s.unit, s.nominal, description=s.description))
            outputs[inp] = repl[k]
    events = [Event(e.name, subst(e.indicator), {k: subst(v) for k, v in e.reset.items()},
                    e.terminal, e.description) for m in models for e in m.events]
    return Model(name, models[0].symbol_type, signals, symbols, ode=ode, alg=alg, outputs=outputs,
                 events=events)


def with_integrals(model: Model, integrals: Mapping[str, str], *, nominal: float = 1.0,
                   name: str | None = None) -> Model:
    """Add states that integrate named signals: ``d(new)/dt = signal``, starting at 0.

    Parameters
    ----------
    model : Model
        Any model.
    integrals : mapping of str to str
        ``{new_state_name: signal_name}``; the signal is an output, state or algebraic
        variable of ``model``.  The new state's unit is the signal's unit times s, simplified
        by :data:`INTEGRAL_UNITS` (W -> J, kg/s -> kg, m/s -> m, ...), else ``"<unit> s"``.
    nominal : float
        Nominal value of the new states [SI] (used for integrator scaling).
    name : str, optional
        Name of the new model (default: the model's).

    Returns
    -------
    Model
        ``model`` composed with an integrator bank (for energies, fuel mass, distance, ...).
    """
    b = ModelBuilder(f"{model.name}_integrals", model.symbol_type)
    connections = {}
    for state, signal in integrals.items():
        unit = model.signal(signal).unit
        b.state(state, INTEGRAL_UNITS.get(unit, f"{unit} s"), nominal=nominal, start=0.0,
                description=f"time integral of {signal}")
        rate = b.input(f"{state}_rate", unit)
        b.ode(state, rate)
        connections[f"{state}_rate"] = signal
    return compose(name or model.name, [model, b.build()], connections,
                   keep_connected_inputs=False)
