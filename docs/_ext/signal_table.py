"""Write the signal vocabulary of :mod:`cvt_casadi.signals` as a Markdown table (build time).

The conventions page includes the generated file, so the documented names, units, nominals
and bounds are the ones the models are built against, never a re-typed copy.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from cvt_casadi import signals

_SPECIAL = re.compile(r"([\\`*_\[\]<>|#])")


def _escape(text: str) -> str:
    return _SPECIAL.sub(r"\\\1", text)


def _number(value: float) -> str:
    if math.isinf(value):
        return "-inf" if value < 0 else "inf"
    return f"{value:g}"


def rows() -> list[tuple[str, str, str, str, str]]:
    """``(name, unit, nominal, bounds, description)`` of every vocabulary entry, in table order."""
    out = []
    for spec in signals.VOCABULARY.values():
        low, high = spec.bounds
        bounds = "" if (math.isinf(low) and math.isinf(high)) else (
            f"[{_number(low)}, {_number(high)}]")
        out.append((spec.name, spec.unit, _number(spec.nominal), bounds, spec.description))
    return out


def write(path: Path) -> None:
    """Write the table to ``path`` (a MyST Markdown fragment), creating its folder."""
    lines = [
        f"{len(signals.VOCABULARY)} entries, generated from "
        "`cvt_casadi.signals.VOCABULARY` when the documentation was built.",
        "",
        "| name | unit | nominal | bounds | description |",
        "|---|---|---|---|---|",
    ]
    for name, unit, nominal, bounds, description in rows():
        lines.append(f"| `{name}` | {_escape(unit)} | {nominal} | {_escape(bounds)} "
                     f"| {_escape(description)} |")
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines) + "\n"
    if not path.exists() or path.read_text() != text:  # unchanged: no rebuild of the page
        path.write_text(text)
