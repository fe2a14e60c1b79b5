"""Validated, frozen parameter dataclasses.

Every physical field is declared with :func:`quantity`, which records its unit, its allowed
range and a description.  :class:`Parameters` checks each field in ``__post_init__`` and raises a
``ValueError`` naming the field, the value and the allowed range.  Physical values have no
silent defaults: only numerical settings (smoothing widths, solver settings) carry defaults.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from typing import Any, ClassVar

_INF = math.inf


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
        Bounds of the allowed interval.
    low_inclusive, high_inclusive : bool
        Whether the bounds themselves are allowed (default: ``low < value <= high``).
    description : str
        One-line meaning of the field.
    default : float, optional
        Only for numerical settings; physical values must be given explicitly.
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
    """Declare a string field restricted to ``options``."""
    meta = {"choices": tuple(options), "description": description, "unit": ""}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def range_text(meta: dict) -> str:
    """Human-readable allowed range of a :func:`quantity` field, e.g. ``"0 < value <= 1"``."""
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
    """Raise ``ValueError`` if ``value`` violates the field description ``meta``."""
    if "choices" in meta:
        if value not in meta["choices"]:
            raise ValueError(
                f"{owner}.{name} = {value!r} is not allowed: must be one of {list(meta['choices'])}"
            )
        return
    unit = meta["unit"]
    suffix = f" {unit}" if unit not in ("", "-") else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{owner}.{name} = {value!r} must be a real number [{unit}]")
    value = float(value)
    lo, hi = meta["low"], meta["high"]
    if value == math.inf and meta.get("allow_inf"):
        return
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
                check_value(owner, f.name, getattr(self, f.name), f.metadata)
        self._check_relations()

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
