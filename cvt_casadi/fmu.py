"""FMU export of a :class:`~cvt_casadi.model.Model`: an FMI 3.0 Model Exchange FMU.

:func:`export_fmu` hands the model to CasADi's ``DaeBuilder``: one FMU variable per signal
(states, inputs, parameters, outputs, with their names, units, start values, nominals and
descriptions), the state derivatives and outputs as calls of the model's own compiled
``dae_function`` and ``output_function`` (no equation is re-typed), the events as
``when``-equations.  ``DaeBuilder.export_fmu`` writes the C code of the equations and their
directional derivatives, CasADi's FMI 3.0 wrapper and ``modelDescription.xml``; this module
adds the ``UnitDefinitions`` CasADi leaves out, a ``DefaultExperiment``, compiles the C sources
with the system C compiler and zips the FMU.

What the FMU carries, and what it leaves out
--------------------------------------------
* **Events and resets**: each :class:`~cvt_casadi.model.Event` is an FMI 3.0 *event
  indicator* (``fmi3GetEventIndicators``, counted in ``numberOfEventIndicators``): the
  importer locates the zero crossing and calls ``fmi3EnterEventMode``, in which CasADi's
  wrapper applies the event's reset (the ``reinit`` of the reset states, evaluated on the
  values at the crossing); ``fmi3UpdateDiscreteStates`` then reports
  ``valuesOfContinuousStatesChanged`` so that the importer re-reads the states and restarts
  its integrator.  An indicator triggers when it goes negative after having been above
  ``1e-6`` (CasADi's wrapper), as :func:`~cvt_casadi.simulate` fires from positive to
  negative; after an event every indicator must rise above ``1e-6`` again before it can fire.
* **Terminal events** (``terminal=True``) are left out of the FMU: their indicator is not
  exported and the FMU does not stop the run (FMI's ``terminateSimulation`` flag is not set by
  CasADi's wrapper).  A model with a terminal event is exported with a ``UserWarning``.
* **Algebraic variables**: FMI Model Exchange has no algebraic unknowns the importer solves,
  and CasADi's wrapper does not solve them either, so a DAE model (``model.nz > 0``) is
  refused with ``ValueError``; export an ODE model (eliminate the algebraic variables).
* **Bounds** of signals are not exported (``min``/``max``): the FMU does not check them.
* **Nominals** are written to ``modelDescription.xml``, but CasADi's wrapper returns 1 from
  ``fmi3GetNominalsOfContinuousStates``, so an importer that scales its absolute tolerance by
  them (fmpy does) uses ``atol = rtol`` in SI units.
* Parameters are ``causality="parameter"``, ``variability="tunable"`` (CasADi keeps
  ``"fixed"`` ones as constants); set them before initialisation: ``simulate`` holds them
  constant over a run.

The module belongs to the model core and knows no physics.
"""

from __future__ import annotations

import os
import pathlib
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Sequence

import casadi as cs

from ._threading import serialized
from .model import Model

__all__ = ["export_fmu", "fmi3_include_dir"]

_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_HEADER = "fmi3Functions.h"


def fmi3_include_dir() -> pathlib.Path | None:
    """A directory holding the FMI 3.0 C headers (``fmi3Functions.h``), or None.

    Looked up in ``$FMI3_INCLUDE_DIR``, then in the ``c-code`` directory of an installed
    ``fmpy`` (which ships the standard's headers), then in ``/usr/include`` and
    ``/usr/local/include``.
    """
    candidates = []
    if os.environ.get("FMI3_INCLUDE_DIR"):
        candidates.append(pathlib.Path(os.environ["FMI3_INCLUDE_DIR"]))
    try:
        import fmpy  # optional: a test-only dependency
        candidates.append(pathlib.Path(fmpy.__file__).parent / "c-code")
    except ImportError:
        pass
    candidates += [pathlib.Path("/usr/include"), pathlib.Path("/usr/local/include")]
    for c in candidates:
        if (c / _HEADER).is_file():
            return c
    return None


def _platform_tuple() -> tuple[str, str]:
    """FMI 3.0 platform tuple and shared-library suffix of this machine."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if sys.platform.startswith("linux"):
        return f"{arch}-linux", ".so"
    if sys.platform == "darwin":
        return f"{arch}-darwin", ".dylib"
    raise ValueError(f"platform {sys.platform!r} is not supported by export_fmu: only Linux "
                     "and macOS binaries are built")


def _check(model: Model, path: str | os.PathLike, name: str | None) -> tuple[pathlib.Path, str]:
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} is not allowed: must be a cvt_casadi Model")
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path = {path!r} is not allowed: must be a file path ending in .fmu")
    path = pathlib.Path(path)
    if path.is_dir():
        raise ValueError(f"path = '{path}' is not allowed: it is a directory; give the path of "
                         "the .fmu file to write")
    if path.suffix != ".fmu":
        raise ValueError(f"path = '{path}' is not allowed: must end in .fmu")
    if not path.parent.is_dir():
        raise ValueError(f"path = '{path}' is not allowed: directory '{path.parent}' does not "
                         "exist")
    name = model.name if name is None else name
    if not isinstance(name, str) or not _C_NAME.fullmatch(name):
        raise ValueError(f"name = {name!r} is not allowed: the FMU's modelIdentifier must be a "
                         "C identifier (letters, digits, underscores, not starting with a digit)")
    if model.nz:
        raise ValueError(
            f"model '{model.name}' has algebraic variables {model.names('algebraic')}: FMI "
            "Model Exchange FMUs of export_fmu carry ODE models only (nz must be 0)")
    if model.nx == 0:
        raise ValueError(f"model '{model.name}' has no states: nothing to integrate in a Model "
                         "Exchange FMU (nx must be >= 1)")
    return path, name


def _builder(model: Model, name: str) -> cs.DaeBuilder:
    """A DaeBuilder holding ``model``: its signals as variables, its Functions as equations."""
    dae = cs.DaeBuilder(name)
    sym = {}

    def attrs(s, **extra):
        out = {"unit": s.unit, "description": s.description}
        out.update(extra)
        return out

    for s in model.states:
        sym[s.name] = dae.add(s.name, "local", "continuous",
                              attrs(s, start=s.value, nominal=s.nominal, initial="exact"))
    for s in model.inputs:
        sym[s.name] = dae.add(s.name, "input", "continuous", attrs(s, start=s.value))
    for s in model.parameters:
        sym[s.name] = dae.add(s.name, "parameter", "tunable", attrs(s, start=s.value))

    def column(signals):
        return cs.vertcat(*[sym[s.name] for s in signals]) if signals else cs.MX(0, 1)

    args = [column(model.states), cs.MX(0, 1), column(model.inputs), column(model.parameters)]
    ode, _ = model.dae_function(*args)
    for k, s in enumerate(model.states):
        dae.eq(dae.der(sym[s.name]), ode[k])
    if model.ny:
        y = model.output_function(*args)
        for k, s in enumerate(model.outputs):
            out = dae.add(s.name, "output", "continuous", attrs(s))
            dae.eq(out, y[k])
    kept = [(k, e) for k, e in enumerate(model.events) if not e.terminal]
    if len(kept) < len(model.events):
        warnings.warn(
            f"model '{model.name}': terminal events "
            f"{[e.name for e in model.events if e.terminal]} are left out of the FMU (it does "
            "not stop the run)", UserWarning, stacklevel=3)
    if kept:
        indicators = model.event_function(*args)
        for k, e in kept:
            after = model.reset_functions[k](*args)
            reinits = [dae.reinit(s.name, after[j]) for j, s in enumerate(model.states)
                       if s.name in e.reset]
            dae.when(indicators[k] < 0, reinits)
    return dae


def _complete_description(xml_file: pathlib.Path, model: Model) -> None:
    """Complete CasADi's ``modelDescription.xml``: exact start values, the nominals, the
    ``UnitDefinitions`` of every unit used and a ``DefaultExperiment``."""
    tree = ET.parse(xml_file)
    root = tree.getroot()
    variables = root.find("ModelVariables")
    for v in variables:
        signal = model.signals.get(v.get("name"))
        if signal is None:
            continue
        if v.get("start") is not None:
            v.set("start", repr(float(signal.value)))  # CasADi rounds to 6 digits
        v.set("nominal", repr(float(signal.nominal)))  # CasADi leaves it out
    units = sorted({v.get("unit") for v in variables if v.get("unit")})
    position = list(root).index(variables)
    if units and root.find("UnitDefinitions") is None:
        definitions = ET.Element("UnitDefinitions")
        for unit in units:
            ET.SubElement(definitions, "Unit", name=unit)
        root.insert(position, definitions)
        position += 1
    if root.find("DefaultExperiment") is None:
        root.insert(position, ET.Element("DefaultExperiment", startTime="0"))
    if not root.get("description"):
        root.set("description", f"cvt-casadi model '{model.name}': {model.nx} states, "
                                f"{model.nu} inputs, {model.np} parameters, {model.ny} outputs")
    ET.indent(tree, space="    ")
    tree.write(xml_file, xml_declaration=True, encoding="UTF-8")


@serialized
def export_fmu(model: Model, path: str | os.PathLike, *, name: str | None = None,
               compiler: str = "cc", flags: Sequence[str] = ("-O1",),
               include_dir: str | os.PathLike | None = None) -> pathlib.Path:
    """Export a Model as an FMI 3.0 Model Exchange FMU.

    Parameters
    ----------
    model : Model
        A built ODE model (no algebraic variables, at least one state), e.g. the variator
        bench of :func:`cvt_casadi.scenarios.variator_on_power_source`.
    path : path
        The ``.fmu`` file to write (its directory must exist; an existing file is replaced).
    name : str, optional
        ``modelIdentifier`` and ``modelName`` of the FMU, a C identifier (default: the model's
        name); the FMU's binary is ``binaries/<platform>/<name>.so``.
    compiler : str
        System C compiler command (``cc``, ``gcc``, ``clang``).
    flags : sequence of str
        Extra compiler flags (``-fPIC -shared`` are always given).
    include_dir : path, optional
        Directory of the FMI 3.0 headers (default: :func:`fmi3_include_dir`).

    Returns
    -------
    pathlib.Path
        ``path``.  Its ``modelDescription.xml`` has one ``Float64`` variable per state
        (``initial="exact"``, start value), input (start = default), parameter
        (``causality="parameter"``, ``variability="tunable"``, start = value) and output,
        each with the signal's unit [SI], nominal and description, the ``UnitDefinitions`` of
        those units and one event indicator per non-terminal event (see the module docstring
        for what is left out: algebraic variables, terminal events, bounds).

    Raises
    ------
    ValueError
        ``model`` is not a Model or is a DAE / has no states; ``path`` is a directory, does not
        end in ``.fmu`` or its directory is missing; ``name`` not a C identifier; no FMI 3.0
        headers found.  All before anything is generated.
    RuntimeError
        The compiler is missing or fails (command and stderr in the message).
    """
    path, name = _check(model, path, name)
    header_dir = pathlib.Path(include_dir) if include_dir is not None else fmi3_include_dir()
    if header_dir is None or not (header_dir / _HEADER).is_file():
        raise ValueError(f"include_dir = {include_dir!r}: no FMI 3.0 header '{_HEADER}' found "
                         "(install fmpy, which ships them, or set FMI3_INCLUDE_DIR)")
    if shutil.which(compiler) is None:
        raise RuntimeError(f"C compiler '{compiler}' not found on PATH: export_fmu compiles "
                           "the FMU's binary")
    plat, suffix = _platform_tuple()
    dae = _builder(model, name)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="cvt_fmu_") as tmp:
        os.chdir(tmp)  # DaeBuilder.export_fmu writes into the working directory
        try:
            files = dict(dae.export_fmu({"no_warning": True}))
        finally:
            os.chdir(cwd)
        work = pathlib.Path(tmp)
        _complete_description(work / "modelDescription.xml", model)
        binary = work / f"{name}{suffix}"
        command = [compiler, *flags, "-fPIC", "-shared", f"-I{header_dir}", f"-I{work}",
                   str(work / f"{name}.c"), str(work / f"{name}_wrap.c"), "-o", str(binary),
                   "-lm"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"compiling the FMU '{name}' failed (exit {result.returncode}); "
                               f"command: {' '.join(command)}\nstderr:\n"
                               f"{result.stderr.strip()}")
        files[binary.name] = f"binaries/{plat}/{binary.name}"
        partial = path.with_name(path.name + ".part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for local, inside in files.items():
                archive.write(work / local, inside.removeprefix("./"))
        partial.replace(path)
    return path
