"""Every notebook in ``notebooks/`` executes top to bottom and draws at least one figure.

Notebooks run in a fresh ``python3`` kernel of the interpreter running the tests (ipykernel's
native kernel), in a temporary working directory, with ``CVT_NOTEBOOK_FAST=1`` (short runs)
and ``MPLBACKEND=Agg``.  Notebooks select the inline backend themselves (``%matplotlib
inline``) so their figures are captured as ``image/png`` outputs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from nbclient.exceptions import CellExecutionError  # noqa: E402

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
PREFIX_MARKER = "cvt-notebook-test sys.prefix="
ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")


def _kernel_prefix(nb) -> str | None:
    """``sys.prefix`` the kernel printed from the probe cell appended by the test."""
    for output in nb.cells[-1].get("outputs", []):
        for line in output.get("text", "").splitlines():
            if line.startswith(PREFIX_MARKER):
                return line[len(PREFIX_MARKER):]
    return None


def _has_image(nb) -> bool:
    return any("image/png" in output.get("data", {})
               for cell in nb.cells if cell.cell_type == "code"
               for output in cell.get("outputs", []))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes_and_draws(path, tmp_path, monkeypatch):
    monkeypatch.setenv("CVT_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    probe = f"import sys\nprint({PREFIX_MARKER!r} + sys.prefix)"
    nb.cells.append(nbformat.v4.new_code_cell(probe))
    client = nbclient.NotebookClient(
        nb, kernel_name="python3", timeout=600,
        resources={"metadata": {"path": str(tmp_path)}})
    failure = None
    try:
        client.execute()
    except CellExecutionError as err:  # message: the cell's source and its traceback
        failure = ANSI_ESCAPE.sub("", str(err))
    if failure is not None:
        pytest.fail(f"{path.name}: a cell raised\n{failure}", pytrace=False)
    assert _kernel_prefix(nb) == sys.prefix, (
        f"{path.name} ran in a kernel of another Python ({_kernel_prefix(nb)!r}), "
        f"not {sys.prefix!r}")
    assert _has_image(nb), f"{path.name} produced no image/png output (no figure shown)"
