"""Sphinx extension: the fields of a parameter dataclass listed with unit, range and default.

Every physical field of a :class:`cvt_casadi.parameters.base.Parameters` subclass is declared
with :func:`~cvt_casadi.parameters.base.quantity` or :func:`~cvt_casadi.parameters.base.choice`,
which store its unit, allowed range and description in the field's metadata (the same
metadata the ``ValueError`` messages quote).  This handler appends a numpydoc ``Parameters``
section built from that metadata to the class docstring before numpydoc renders it, so the
reference shows what the validation enforces, never a re-typed copy.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re

from cvt_casadi.parameters.base import Parameters, range_text

_RST_SPECIAL = re.compile(r"([\\|*`_])")


def _escape(text: str) -> str:
    """Plain metadata text as reST (``|w|`` is not a substitution, ``x_`` not a link)."""
    return _RST_SPECIAL.sub(r"\\\1", text)


def _type_name(field: dataclasses.Field) -> str:
    text = field.type if isinstance(field.type, str) else getattr(field.type, "__name__",
                                                                   str(field.type))
    return text.replace("|", "or")


def _default(field: dataclasses.Field) -> str | None:
    if field.default is not dataclasses.MISSING:
        value = field.default
        if isinstance(value, float) and math.isinf(value):
            return "inf"
        return repr(value)
    if field.default_factory is not dataclasses.MISSING:
        return "built by default"
    return None


def field_lines(cls: type) -> list[str]:
    """numpydoc lines (``Parameters`` heading included) for the fields of ``cls``."""
    lines = ["Parameters", "----------"]
    for field in dataclasses.fields(cls):
        if not field.init:
            continue
        meta = field.metadata
        default = _default(field)
        type_text = _type_name(field) + (", optional" if default is not None else "")
        lines.append(f"{field.name} : {type_text}")
        description = _escape(meta.get("description", ""))
        if "choices" in meta:
            text = f"{description}; one of {', '.join(map(repr, meta['choices']))}"
        elif "unit" in meta:
            unit = meta["unit"] or "-"
            text = f"{description} [{unit}]; allowed: ``{range_text(meta)}``"
            if meta.get("allow_inf"):
                text += " or ``inf``"
        else:
            text = description or "See the class description."
        if default is not None:
            text += f"; default ``{default}``"
        lines.append(f"    {text[0].upper() + text[1:] if text else text}.")
    return lines


def _has_section(lines: list[str], title: str) -> bool:
    return any(a.strip() == title and set(b.strip()) == {"-"}
               for a, b in itertools.pairwise(lines))


def _process(app, what, name, obj, options, lines):
    if what != "class" or not isinstance(obj, type) or not issubclass(obj, Parameters):
        return
    if not dataclasses.is_dataclass(obj) or _has_section(lines, "Parameters"):
        return
    if not [f for f in dataclasses.fields(obj) if f.init]:
        return
    lines.extend(["", *field_lines(obj)])


def setup(app):
    # before numpydoc (priority 500) turns the sections into reST
    app.connect("autodoc-process-docstring", _process, priority=400)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
