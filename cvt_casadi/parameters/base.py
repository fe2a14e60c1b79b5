"""Validated, frozen parameter dataclasses.

Every physical field is declared with :func:`quantity`, which records its unit, its allowed
range and a description.  :class:`Parameters` checks each field in ``__post_init__`` and raises a
``ValueError`` naming the field, the value and the allowed range.  Physical values have no
silent defaults: only numerical settings (smoothing widths, solver settings) carry defaults.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterator
from typing import Any, ClassVar

_INF = math.inf

#: Largest magnitude a parameter value may have.  No SI quantity of a powertrain comes near it
#: (the largest, elastic moduli, are ~2e11 Pa); a bigger value is a typo, and it would overflow
#: the cross-field checks (e.g. a drag term in ``max_speed**2``).
MAX_MAGNITUDE = 1e20


def as_real(value: Any) -> float | int | None:
    """``value`` as a Python ``int``/``float`` if it is a real number (numpy scalars included).

    Returns None for anything else, booleans included (``True`` is not a quantity).

    Parameters
    ----------
    value : object
        Anything.
    """
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, numbers.Real):
        return None
    if type(value).__module__ == "numpy" and type(value).__name__.startswith("bool"):
        return None
    return int(value) if isinstance(value, numbers.Integral) else float(value)


def quantity(
    unit: str,
    *,
    low: float = -_INF,
    high: float = _INF,
    low_inclusive: bool = False,
    high_inclusive: bool = True,
    description: str = "",
    default: Any = dataclasses.MISSING,
    allow_inf: bool = False,
) -> Any:
    """Declare a numeric parameter field with unit and allowed range.

    Parameters
    ----------
    unit : str
        SI unit of the field (``"-"`` for dimensionless).
    low, high : float
        Bounds of the allowed interval [SI].
    low_inclusive, high_inclusive : bool
        Whether the bounds themselves are allowed (default: ``low < value <= high``).
    description : str
        One-line meaning of the field.
    default : float, optional
        Only for numerical settings [SI]; physical values must be given explicitly.
    allow_inf : bool
        Accept ``+inf`` (meaning "no limit"), e.g. for an optional maximum radius.
    """
    meta = {
        "unit": unit,
        "low": low,
        "high": high,
        "low_inclusive": low_inclusive,
        "high_inclusive": high_inclusive,
        "description": description,
        "allow_inf": allow_inf,
    }
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def choice(options: tuple[str, ...], *, description: str = "", default: Any = dataclasses.MISSING):
    """Declare a string field restricted to ``options``.

    Parameters
    ----------
    options : tuple of str
        The allowed values.
    description : str
        One-line meaning of the field.
    default : str, optional
        Default value (one of ``options``).
    """
    meta = {"choices": tuple(options), "description": description, "unit": ""}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def check_integer(label: str, value: Any, low: int, high: int) -> int:
    """``value`` if it is an integer (not a bool) within ``[low, high]``; otherwise a
    ValueError naming ``label``, the value and the range.

    Parameters
    ----------
    label : str
        Name of the value in the error message.
    value : object
        The value to check.
    low, high : int
        Allowed range, bounds included.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not (
            low <= value <= high):
        raise ValueError(f"{label} = {value!r} is out of range: must be an integer within "
                         f"[{low}, {high}]")
    return int(value)


def range_text(meta: dict) -> str:
    """Human-readable allowed range of a :func:`quantity` field, e.g. ``"0 < value <= 1"``.

    Parameters
    ----------
    meta : dict
        Metadata of a :func:`quantity` field.
    """
    lo, hi = meta["low"], meta["high"]
    parts = []
    if lo > -_INF:
        parts.append(f"{lo:g} {'<=' if meta['low_inclusive'] else '<'} ")
    parts.append("value")
    if hi < _INF:
        parts.append(f" {'<=' if meta['high_inclusive'] else '<'} {hi:g}")
    text = "".join(parts)
    return "finite" if text == "value" else text


def check_value(owner: str, name: str, value: Any, meta: dict) -> None:
    """Raise ``ValueError`` if ``value`` violates the field description ``meta``.

    Parameters
    ----------
    owner : str
        Class name for the error message.
    name : str
        Field name.
    value : object
        The value to check.
    meta : dict
        Metadata of a :func:`quantity` or :func:`choice` field.
    """
    if "choices" in meta:
        if value not in meta["choices"]:
            raise ValueError(
                f"{owner}.{name} = {value!r} is not allowed: must be one of {list(meta['choices'])}"
            )
        return
    unit = meta["unit"]
    suffix = f" {unit}" if unit not in ("", "-") else ""
    real = as_real(value)
    if real is None:
        raise ValueError(f"{owner}.{name} = {value!r} must be a real number [{unit}]")
    value = float(real)
    lo, hi = meta["low"], meta["high"]
    if value == math.inf and meta.get("allow_inf"):
        return
    if math.isfinite(value) and abs(value) > MAX_MAGNITUDE:
        raise ValueError(f"{owner}.{name} = {value!r}{suffix} is out of range: its magnitude "
                         f"must be <= {MAX_MAGNITUDE:g} (and {range_text(meta)})")
    ok = math.isfinite(value)
    if ok and lo > -_INF:
        ok = value >= lo if meta["low_inclusive"] else value > lo
    if ok and hi < _INF:
        ok = value <= hi if meta["high_inclusive"] else value < hi
    if not ok:
        raise ValueError(
            f"{owner}.{name} = {value!r}{suffix} is out of range: must be {range_text(meta)}"
        )


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Base class of all parameter sets: validation, iteration and replacement."""

    _cross_checks: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for f in dataclasses.fields(self):
            if "unit" in f.metadata or "choices" in f.metadata:
                value = getattr(self, f.name)
                check_value(owner, f.name, value, f.metadata)
                if "low" in f.metadata and type(value) not in (int, float):
                    # numpy scalars are stored as Python numbers (CasADi, JSON, hashing)
                    object.__setattr__(self, f.name, as_real(value))
        try:
            self._check_relations()
        except (TypeError, OverflowError, ZeroDivisionError) as err:
            # a cross-field check that cannot even be evaluated: still a ValueError
            raise ValueError(f"{owner}: the fields cannot be checked together ({err}); "
                             "check the types and magnitudes of the values given") from err

    def _check_relations(self) -> None:
        """Checks that involve several fields; subclasses override."""

    @classmethod
    def field_info(cls) -> dict[str, dict]:
        """Metadata (unit, range, description) of every declared field."""
        return {f.name: dict(f.metadata) for f in dataclasses.fields(cls) if f.metadata}

    def numeric_items(self) -> Iterator[tuple[str, float]]:
        """Yield ``(name, value)`` for every numeric field."""
        for f in dataclasses.fields(self):
            if "low" in f.metadata:
                yield f.name, float(getattr(self, f.name))

    def replace(self, **changes: Any) -> Parameters:
        """Copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary of all fields (nested parameter sets included)."""
        return dataclasses.asdict(self)
