"""Sphinx extension: a Python cross-reference on a hand-written page must resolve.

The physics and conventions pages cite the module or function that implements each equation
(``{func}`cvt_casadi.geometry.belt_length```).  Sphinx drops an unresolved ``py`` reference
silently unless ``nitpicky`` is on, and ``nitpicky`` would also flag every type name in the
generated API pages.  This handler warns (an error under ``-W``) for unresolved ``py``
references on every page outside ``api/generated/``, so a renamed or removed function breaks
the build instead of leaving a dead citation.
"""

from __future__ import annotations

from sphinx.util import logging

logger = logging.getLogger(__name__)


def _missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    docname = node.get("refdoc", "")
    if docname.startswith("api/generated/"):
        return None
    logger.warning("unresolved Python reference %r (%s) on page %s",
                   node.get("reftarget"), node.get("reftype"), docname,
                   location=node, type="cvt", subtype="ref")
    return None


def setup(app):
    app.connect("missing-reference", _missing_reference, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
