"""Every public function and class documents each of its parameters, with a unit if numeric.

In the style of python-control's docstring tests: walk the public modules, read each
signature and check it against the numpydoc sections of the docstring.

Scope
-----
* Modules: every module of the packages ``cvt_casadi`` and ``controllers`` (subpackages
  included) whose dotted name has no component starting with ``_``.
* Objects: the functions (decorated ones included, e.g. ``functools.lru_cache``) and
  classes a module defines itself (``obj.__module__`` is the module); if the module has
  ``__all__``, only the names in it, else every name not starting with ``_``.  Methods are
  not checked.
* Parameters: every name in ``inspect.signature(obj)`` except ``self`` and ``cls``; for a
  class, the signature of its constructor.

Rule 1, documented
------------------
Each parameter has an entry ``name : type`` (or ``a, b : type``; ``*args``/``**kwargs`` with
or without the stars) in a ``Parameters`` or ``Other Parameters`` section of the docstring;
for a class, of the class docstring, where an ``Attributes`` section also counts (the
fields of a dataclass).  Fields of a :class:`cvt_casadi.parameters.base.Parameters`
dataclass declared with ``quantity(...)``, ``choice(...)`` or a ``description`` in the
field's metadata are documented by that metadata (the API reference renders it as the
class's Parameters section, ``docs/_ext/parameter_fields.py``); rule 2 then applies to a
field's ``description`` unless it is a ``quantity`` (unit declared) or a ``choice``.

Rule 2, numeric parameters carry a unit
----------------------------------------
A parameter is numeric if its annotation, split at the top-level ``|``, has a member in
:data:`NUMERIC_ANNOTATION` (``float``, ``int``, ``complex``, NumPy arrays, CasADi
``SX``/``MX``/``DM``, ``geometry.Value``, or a ``tuple``/``list``/``Sequence`` of ``float``
or ``int``); ``bool`` is not numeric, nor is a mapping (its values are keyed by signal names,
whose units are in :mod:`cvt_casadi.signals`), nor integers alone (``int``, ``int | None``,
``tuple[int, ...]``, or documented ``int``): a count (grid points, Newton steps, horizon
length, polynomial degrees) has no unit.  A parameter annotated ``Any`` or not at all
is numeric if an alternative of its documented type (split at ``,``, `` or `` and ``|``)
matches :data:`NUMERIC_DOC_TYPE` (``float``, ``int``, ``array``, ``ndarray``, ``casadi
expression``, ``SX``/``MX``, ``tuple of float`` ...).

The entry of a numeric parameter (type line and description) contains a unit in square
brackets: ``[-]`` for dimensionless values (ratios, fractions, counts), ``[SI]`` for a value
in the SI unit of the quantity it refers to, i.e. of a signal of :mod:`cvt_casadi.signals`
(e.g. a state vector in model order) or of a parameter field (``[SI/s]`` for a rate), or a
product/quotient of unit symbols from :data:`UNIT_SYMBOLS` (at least one; integer factors
allowed) with optional integer exponents, e.g. ``[m]``, ``[N m]``, ``[rad/s]``,
``[kg m^2]``, ``[N s^2/rad^2]``, ``[1/s]``; several comma-separated units are allowed for a
tuple (``[N m, rad/s]``).  A bracketed index or range
(``[0]``, ``[0, 1]``, ``[k]``) is not a unit.  Parameters in :data:`NON_NUMERIC`
(identifiers, seeds, worker counts, verbosity: numbers that are not quantities) are exempt
from rule 2.

Modules that the lead is rewriting in another branch are marked ``xfail(strict=True)``
(:data:`REWRITTEN_ELSEWHERE`): they fail now and the mark must go when they pass.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import controllers
import cvt_casadi
from cvt_casadi.parameters.base import Parameters

PACKAGES = (cvt_casadi, controllers)

#: annotation members that make a parameter numeric (rule 2)
NUMERIC_ANNOTATION = re.compile(
    r"^(float|int|complex|(np|numpy)\.ndarray|(npt\.)?ArrayLike|(np\.)?floating|Value"
    r"|(cs|casadi)\.(SX|MX|DM)|(tuple|list|Sequence)\[(float|int)(, ?(float|int|\.\.\.))*\])$")
#: documented-type alternatives that make an ``Any``/unannotated parameter numeric (rule 2)
NUMERIC_DOC_TYPE = re.compile(
    r"^(float|int|integer|complex|scalar|number|array(_like)?|(numpy\.|np\.)?ndarray"
    r"|(casadi |cs\.)?(SX|MX|DM)\b|(casadi|CasADi) (expression|symbol|SX|MX)"
    r"|(tuple|sequence|list|array) of (float|int|numbers))", re.IGNORECASE)
#: unit symbols allowed inside the brackets (SI, and the edge units rpm, km/h, bar, g/kWh ...)
UNIT_SYMBOLS = frozenset(
    "SI m mm cm km s ms min h kg g N kN Pa kPa MPa bar W kW J kJ kWh rad deg rpm K L V A Hz %"
    .split())
#: parameters that are numbers but not quantities (exempt from rule 2)
NON_NUMERIC = frozenset({"seed", "verbose", "max_workers", "workers", "print_level",
                         "random_state", "index", "chunksize"})
#: modules being rewritten by the lead in another branch (must not be edited here)
REWRITTEN_ELSEWHERE: frozenset = frozenset()

_INT_ANNOTATION = re.compile(r"^(int|(tuple|list|Sequence)\[int(, ?(int|\.\.\.))*\])$")
_SECTION_TITLES = ("Parameters", "Other Parameters", "Attributes")
_UNIT_TOKEN = re.compile(r"^(?P<sym>[A-Za-z%]+|1|\d+)(\^-?\d+)?$")


def public_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        names.append(package.__name__)
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                names.append(info.name)
    return sorted(names)


def public_objects(module_name: str) -> list[tuple[str, object]]:
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    out = []
    for name, obj in vars(module).items():
        if (names is not None and name not in names) or name.startswith("_"):
            continue
        function = inspect.isfunction(inspect.unwrap(obj)) if callable(obj) else False
        if (function or inspect.isclass(obj)) and (  # unwrap: lru_cache, wraps decorators
                getattr(obj, "__module__", None) == module_name):
            out.append((name, obj))
    return out


def sections(doc: str | None, titles: tuple[str, ...]) -> dict[str, str]:
    """Entries ``{name: text}`` (type line and description) of the numpydoc sections."""
    lines = inspect.cleandoc(doc or "").splitlines()
    entries: dict[str, str] = {}
    k = 0
    while k < len(lines) - 1:
        title, rule = lines[k].strip(), lines[k + 1].strip()
        if title in titles and rule and set(rule) == {"-"}:
            k += 2
            current: list[str] | None = None
            while k < len(lines):
                line = lines[k]
                nxt = lines[k + 1].strip() if k + 1 < len(lines) else ""
                if line and not line[0].isspace() and nxt and set(nxt) == {"-"}:
                    break  # the next section
                if line and not line[0].isspace():
                    head = line.split(" : ", 1)[0].rstrip(":")
                    current = [line]
                    for name in head.split(","):
                        entries[name.strip().lstrip("*")] = current  # shared list
                elif current is not None:
                    current.append(line)
                k += 1
            continue
        k += 1
    return {name: "\n".join(text) for name, text in entries.items()}


def metadata_documented(cls: type) -> dict[str, str]:
    """Fields of a Parameters dataclass documented by their metadata (rule 1), each with the
    text rule 2 reads: ``""`` for a ``quantity`` (its unit is declared) or a ``choice``,
    else the field's description."""
    if not (isinstance(cls, type) and issubclass(cls, Parameters)
            and dataclasses.is_dataclass(cls)):
        return {}
    return {f.name: ("" if "unit" in f.metadata or "choices" in f.metadata
                     else f.metadata["description"])
            for f in dataclasses.fields(cls)
            if "unit" in f.metadata or "choices" in f.metadata or f.metadata.get("description")}


def _annotation_members(annotation: object) -> list[str]:
    if annotation is inspect.Parameter.empty:
        return []
    text = annotation if isinstance(annotation, str) else getattr(
        annotation, "__name__", str(annotation))
    members, depth, start = [], 0, 0
    for pos, char in enumerate(text):
        depth += char in "[("
        depth -= char in "])"
        if char == "|" and depth == 0:
            members.append(text[start:pos].strip())
            start = pos + 1
    members.append(text[start:].strip())
    return [m.strip("'\"") for m in members]


def is_numeric(parameter: inspect.Parameter, entry: str) -> bool:
    """Rule 2's definition of a numeric parameter (module docstring)."""
    if parameter.name in NON_NUMERIC:
        return False
    members = [m for m in _annotation_members(parameter.annotation) if m != "None"]
    if members and members != ["Any"]:
        counts = all(_INT_ANNOTATION.match(m) for m in members)  # counts: no unit
        return not counts and any(NUMERIC_ANNOTATION.match(m) for m in members)
    type_text = entry.splitlines()[0].split(" : ", 1)[1] if " : " in entry else ""
    alternatives = [a.strip() for a in re.split(r",| or |\|", type_text)
                    if a.strip() and a.strip() not in ("optional", "None")]
    if alternatives and all(a.lower() in ("int", "integer") for a in alternatives):
        return False  # a count: no unit
    return any(NUMERIC_DOC_TYPE.match(a) for a in alternatives)


def valid_unit(text: str) -> bool:
    """Whether ``text`` (inside brackets) is a unit by rule 2."""
    for unit in text.split(","):
        unit = unit.strip()
        if unit == "-":
            continue
        tokens = [t for t in re.split(r"[\s/()*·]+", unit) if t]
        matches = [_UNIT_TOKEN.match(t) for t in tokens]
        if not matches or not all(m and (m["sym"] in UNIT_SYMBOLS or m["sym"].isdigit())
                                  for m in matches):
            return False
        if not any(m["sym"] in UNIT_SYMBOLS for m in matches):  # "[0]", "[1]": an index
            return False
    return True


def has_unit(entry: str) -> bool:
    return any(valid_unit(found) for found in re.findall(r"\[([^\[\]]+)\]", entry))


def problems(obj: object) -> list[str]:
    """What ``obj``'s docstring misses under rules 1 and 2 (empty: it passes)."""
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):  # e.g. exceptions with the builtin constructor
        return []
    params = [p for p in signature.parameters.values() if p.name not in ("self", "cls")]
    if inspect.isclass(obj):
        doc_entries = sections(obj.__doc__, _SECTION_TITLES)
        init = obj.__dict__.get("__init__")
        if init is not None and init.__doc__:
            doc_entries.update(sections(init.__doc__, _SECTION_TITLES[:2]))
        by_metadata = metadata_documented(obj)
    else:
        doc_entries = sections(obj.__doc__, _SECTION_TITLES[:2])
        by_metadata = {}
    out = []
    for p in params:
        if p.name in by_metadata:
            text = by_metadata[p.name]
            if text and is_numeric(p, f"{p.name} : \n{text}") and not has_unit(text):
                out.append(f"{p.name}: numeric but no unit in brackets (field metadata)")
            continue
        entry = doc_entries.get(p.name)
        if entry is None:
            out.append(f"{p.name}: not documented")
        elif is_numeric(p, entry) and not has_unit(entry):
            out.append(f"{p.name}: numeric but no unit in brackets")
    return out


MODULES = public_modules()


def _params(modules):
    for name in modules:
        marks = [pytest.mark.xfail(strict=True, reason="the lead is rewriting this module")
                 ] if name in REWRITTEN_ELSEWHERE else []
        yield pytest.param(name, id=name, marks=marks)


@pytest.mark.parametrize("module_name", list(_params(MODULES)))
def test_parameters_documented_with_units(module_name):
    failures = {f"{module_name}.{name}": found
                for name, obj in public_objects(module_name) if (found := problems(obj))}
    assert not failures, "\n".join(f"{name}: {'; '.join(issues)}"
                                   for name, issues in failures.items())


# -- the checker itself ----------------------------------------------------------------------
def _documented(r_p: float, ratio: float, label: str, n: int, params: object) -> float:
    """Example.

    Parameters
    ----------
    r_p : float
        Primary radius [m].
    ratio : float
        Geometric ratio [-].
    label : str
        A name.
    n : int
        Number of points.
    params : VariatorParams
        Parameters.
    """
    return r_p


def _undocumented(r_p: float, ratio: float, torque=None) -> float:
    """Example.

    Parameters
    ----------
    r_p : float
        Primary radius (no unit).
    torque : float or casadi expression
        Torque [Nm].
    """
    return r_p


def test_checker_accepts_a_complete_docstring():
    assert problems(_documented) == []


def test_checker_names_each_problem():
    assert problems(_undocumented) == ["r_p: numeric but no unit in brackets",
                                       "ratio: not documented",
                                       "torque: numeric but no unit in brackets"]


@pytest.mark.parametrize(("text", "ok"), [
    ("m", True), ("N m", True), ("rad/s", True), ("kg m^2", True), ("N s^2/rad^2", True),
    ("1/s", True), ("-", True), ("SI", True), ("SI/s", True), ("N m, rad/s", True), ("m^-1", True),
    ("L/100 km", True), ("g/kWh", True),
    ("Nm", False), ("0", False), ("1", False), ("0, 1", False), ("name", False),
    ("float", False), ("k", False), ("", False),
])
def test_unit_grammar(text, ok):
    assert valid_unit(text) is ok


def test_every_public_module_is_importable_and_covered():
    assert "cvt_casadi.components.variator" in MODULES
    assert "controllers.sampled.designs" in MODULES
    assert not any(part.startswith("_") for m in MODULES for part in m.split("."))
    assert sum(len(public_objects(m)) for m in MODULES) > 300
