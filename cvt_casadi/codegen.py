"""Standalone C code of CasADi Functions: generate, compile, load.

:func:`generate_c` writes one C file (and its header) with CasADi's ``CodeGenerator`` for a list
of Functions: a :class:`~cvt_casadi.model.Model`'s ``dae_function``, ``output_function`` and
``jacobian_function`` (:func:`model_functions`), a step Function of
:func:`~cvt_casadi.discretize.discretize`, the NLP Functions of an NMPC step
(:func:`nlp_functions`) or the whole NMPC step ``MPCStep.function``.  :func:`compile_shared`
builds a shared library from it with the system C compiler, :func:`load_external` loads a
Function from that library as a ``casadi.external`` (callable like the original, numbers only).

What CasADi generates (3.8, measured by ``benchmarks/bench_codegen.py``):

* SX Functions (the models' dae / output / Jacobian Functions): plain C, no dependency;
* MX step Functions of ``discretize``: ``rk4`` (with ``fold`` sub-steps) as plain C;
  ``collocation`` cannot be generated (its ``newton`` rootfinder has no code generation in
  CasADi), nor ``cvodes`` / ``idas`` (the SUNDIALS integrators are plugins without it);
* the NMPC step ``MPCStep.function``: with ``solver="sqp_rti"`` and ``qpsol="qrqp"`` as plain C
  (``sqpmethod`` and ``qrqp`` are generated); with ``solver="ipopt"`` the step is C that calls
  Ipopt through its C interface (``IpStdCInterface.h``), compiled against the Ipopt library
  and headers shipped inside the casadi package (:func:`casadi_flags` adds them); ``fatrop``,
  ``osqp``, ``hpipm`` and ``qpoases`` steps were not tried.

For a Function CasADi cannot generate :func:`generate_c` raises ``ValueError`` naming the
inner Functions and their types (CasADi itself only warns and writes an ``#error`` line).

The module belongs to the model core and knows no physics.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from typing import Any

import casadi as cs

from .model import Model

__all__ = ["MODEL_KINDS", "casadi_flags", "compile_shared", "generate_c",
           "load_external", "model_functions", "nlp_functions"]

#: Function kinds of a Model (:func:`model_functions`) and the Model attribute of each
MODEL_KINDS = {"dae": "dae_function", "output": "output_function",
               "jacobian": "jacobian_function", "events": "event_function"}
_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: header of Ipopt's C interface in generated code of an ``nlpsol("ipopt")``
_IPOPT_HEADER = "coin-or/IpStdCInterface.h"
#: what CasADi writes in place of a Function it cannot generate
_UNSUPPORTED = re.compile(r"#error Code generation not supported for (\w+)")


def model_functions(model: Model,
                    kinds: Sequence[str] = ("dae", "output", "jacobian")) -> list[cs.Function]:
    """The compiled Functions of a Model, ready for :func:`generate_c`.

    Parameters
    ----------
    model : Model
        Any built model.
    kinds : sequence of {"dae", "output", "jacobian", "events"}
        ``dae``: ``(x, z, u, p) -> (ode, alg)``; ``output``: ``-> y``; ``jacobian``: the exact
        Jacobians ``-> (ode_x, ..., y_u)``; ``events``: the event indicators.

    Returns
    -------
    list of casadi.Function
        In the order of ``kinds``.

    Raises
    ------
    ValueError
        ``model`` is not a Model, or an unknown kind (the allowed ones are named).
    """
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} is not allowed: must be a cvt_casadi Model")
    if isinstance(kinds, str):
        kinds = (kinds,)
    bad = [k for k in kinds if k not in MODEL_KINDS]
    if bad or not kinds:
        raise ValueError(f"kinds = {list(kinds)!r} is not allowed: each must be one of "
                         f"{list(MODEL_KINDS)} (at least one)")
    return [getattr(model, MODEL_KINDS[k]) for k in kinds]


def nlp_functions(solver: cs.Function, pieces: Sequence[str] | None = None
                  ) -> list[cs.Function]:
    """The Functions an ``nlpsol`` calls (cost, constraints and their derivatives).

    Parameters
    ----------
    solver : casadi.Function
        An ``nlpsol`` Function, e.g. ``MPCStep.solver``.
    pieces : sequence of str, optional
        Names of the solver's Functions (default: all of them).  Ipopt has ``nlp_f (x, p) ->
        f``, ``nlp_g -> g``, ``nlp_grad_f -> (f, grad_f)``, ``nlp_jac_g -> (g, jac_g_x)``,
        ``nlp_grad`` and ``nlp_hess_l (x, p, lam_f, lam_g) -> hess_gamma_x_x``; sqpmethod has
        ``nlp_fg``, ``nlp_jac_fg``, ``nlp_grad`` and ``nlp_hess_l``.  ``nlp_hess_l`` is the
        Hessian of the Lagrangian the solver uses (the ``hess_lag`` option if given, e.g. a
        Gauss-Newton Hessian).

    Returns
    -------
    list of casadi.Function
        The solver's own Functions (as it evaluates them), in the order of ``pieces``.

    Raises
    ------
    ValueError
        ``solver`` is not an nlpsol, or a piece it does not have (its pieces are named).
    """
    if not isinstance(solver, cs.Function) or not solver.is_a("Nlpsol", True):
        raise ValueError(f"solver = {solver!r} is not allowed: must be a casadi nlpsol "
                         "Function (e.g. MPCStep.solver)")
    available = list(solver.get_function())
    if pieces is None:
        pieces = available
    if isinstance(pieces, str):
        pieces = (pieces,)
    bad = [k for k in pieces if k not in available]
    if bad or not pieces:
        raise ValueError(f"pieces = {list(pieces)!r} is not allowed: each must be a Function "
                         f"of nlpsol '{solver.name()}': {available} (at least one)")
    return [solver.get_function(k) for k in pieces]


def _check_functions(functions: Any) -> list[cs.Function]:
    if isinstance(functions, cs.Function):
        functions = [functions]
    if not isinstance(functions, Iterable) or isinstance(functions, (str, bytes)):
        raise ValueError(f"functions = {functions!r} is not allowed: must be a casadi Function "
                         "or a list of them")
    functions = list(functions)
    if not functions:
        raise ValueError("functions = [] is not allowed: give at least one casadi Function")
    names: list[str] = []
    for f in functions:
        if not isinstance(f, cs.Function):
            raise ValueError(f"functions: {f!r} is not allowed: must be a casadi Function")
        if f.has_free():
            free = [str(v) for v in (f.free_sx() if f.is_a("SXFunction") else f.free_mx())]
            raise ValueError(f"Function '{f.name()}' has free symbols {free}: it cannot be "
                             "generated (make them inputs)")
        if f.name() in names:
            raise ValueError(f"functions: the name '{f.name()}' occurs twice; C symbols must "
                             "be unique")
        names.append(f.name())
    return functions


def generate_c(functions: cs.Function | Sequence[cs.Function], directory: str | os.PathLike,
               name: str, *, with_header: bool = True, main: bool = False) -> pathlib.Path:
    """Write standalone C code of CasADi Functions (CasADi ``CodeGenerator``).

    Parameters
    ----------
    functions : casadi.Function or sequence of them
        Functions without free symbols and with unique names; each becomes an exported C
        function of its name (with ``<name>_work``, ``<name>_sparsity_in``, ... ).
    directory : path
        Output directory (created if missing; an existing file there is an error).
    name : str
        Base name of the files, a C identifier: ``<name>.c`` (and ``<name>.h``).
    with_header : bool
        Also write ``<name>.h`` with the declarations.
    main : bool
        Add a ``main`` (a command-line program evaluating the first Function, inputs read from
        standard input as text).

    Returns
    -------
    pathlib.Path
        Path of the C file.

    Raises
    ------
    ValueError
        Bad input: not Functions, free symbols, duplicate names, ``name`` not a C identifier,
        ``directory`` an existing file.
        A Function that CasADi cannot generate (a ``newton`` rootfinder or a SUNDIALS
        integrator inside): the inner Functions and their types are named, no file is left.
    """
    functions = _check_functions(functions)
    if not isinstance(name, str) or not _C_NAME.fullmatch(name):
        raise ValueError(f"name = {name!r} is not allowed: must be a C identifier (letters, "
                         "digits, underscores, not starting with a digit)")
    directory = pathlib.Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"directory = '{directory}' is not allowed: it is an existing file, "
                         "not a directory")
    directory.mkdir(parents=True, exist_ok=True)
    gen = cs.CodeGenerator(f"{name}.c", {"with_header": bool(with_header), "main": bool(main)})
    for f in functions:
        gen.add(f)
    gen.generate(f"{directory}{os.sep}")
    c_file = directory / f"{name}.c"
    _refuse_unsupported(c_file, functions)
    return c_file


def _refuse_unsupported(c_file: pathlib.Path, functions: list[cs.Function]) -> None:
    """Raise (and remove the files) if CasADi wrote ``#error`` for a Function it cannot
    generate (e.g. a ``newton`` rootfinder, a SUNDIALS integrator)."""
    types = sorted(set(_UNSUPPORTED.findall(c_file.read_text(errors="replace"))))
    if not types:
        return
    inner = sorted({g.name() for f in functions for g in [f, *f.find_functions()]
                    if g.class_name() in types})
    for path in (c_file, c_file.with_suffix(".h")):
        path.unlink(missing_ok=True)
    raise ValueError(
        f"functions {[f.name() for f in functions]} cannot be generated as C: the inner "
        f"Functions {inner} are of types {types}, which CasADi {cs.__version__} cannot "
        "generate (use e.g. rk4 steps, an SX Function or the sqpmethod/qrqp solver)")


def casadi_flags(c_file: str | os.PathLike) -> list[str]:
    """Compiler and linker flags a generated C file needs from the casadi package.

    Plain generated code needs none; code of an Ipopt ``nlpsol`` includes Ipopt's C interface
    and links ``libipopt``: both ship with the casadi package (``casadi/include``,
    ``casadi/libipopt.so``), which these flags point to (with an rpath, so the library loads
    without ``LD_LIBRARY_PATH``).

    Parameters
    ----------
    c_file : path
        A C file from :func:`generate_c`.
    """
    source = pathlib.Path(c_file).read_text(errors="replace")
    if _IPOPT_HEADER not in source:
        return []
    root = pathlib.Path(cs.__file__).parent
    return [f"-I{root / 'include'}", f"-L{root}", "-lipopt", f"-Wl,-rpath,{root}"]


def compile_shared(c_file: str | os.PathLike, *, compiler: str = "cc",
                   flags: Sequence[str] = ("-O2", "-fPIC", "-shared"),
                   timeout: float = 1800.0) -> pathlib.Path:
    """Compile a generated C file into a shared library with the system C compiler.

    Parameters
    ----------
    c_file : path
        A C file from :func:`generate_c`.
    compiler : str
        Compiler command (on ``PATH`` or a path), e.g. ``"cc"``, ``"gcc"``, ``"clang"``.
    flags : sequence of str
        Compiler flags; ``-shared`` and ``-fPIC`` are needed for a loadable library.  The
        flags of :func:`casadi_flags` are appended (Ipopt's header and library for an Ipopt
        step).  Large generated files (an NMPC step: megabytes of straight-line code) compile
        much faster with ``-O0`` / ``-O1`` than with ``-O2``.
    timeout : float
        Seconds before the compiler is stopped [s] (an error).

    Returns
    -------
    pathlib.Path
        The shared library, ``<c_file without .c>.so`` next to the C file.

    Raises
    ------
    ValueError
        ``c_file`` does not exist or is not a ``.c`` file.
    RuntimeError
        The compiler is not found, fails (the command and its stderr are in the message) or
        times out.
    """
    c_file = pathlib.Path(c_file)
    if c_file.suffix != ".c" or not c_file.is_file():
        raise ValueError(f"c_file = '{c_file}' is not allowed: must be an existing .c file")
    exe = shutil.which(compiler)
    out = c_file.with_suffix(".so")
    command = [compiler, *flags, str(c_file), "-o", str(out), *casadi_flags(c_file)]
    if exe is None:
        raise RuntimeError(f"C compiler '{compiler}' not found on PATH; command: "
                           f"{' '.join(command)}")
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"compiling '{c_file.name}' timed out after {timeout:g} s; "
                           f"command: {' '.join(command)}") from None
    if result.returncode != 0:
        raise RuntimeError(f"compiling '{c_file.name}' failed (exit {result.returncode}); "
                           f"command: {' '.join(command)}\nstderr:\n{result.stderr.strip()}")
    return out


def load_external(name: str, so_path: str | os.PathLike) -> cs.Function:
    """Load Function ``name`` from a shared library of :func:`compile_shared`.

    Parameters
    ----------
    name : str
        Name of the Function in the library.
    so_path : path
        Shared library from :func:`compile_shared`.

    Returns
    -------
    casadi.Function
        A ``casadi.external`` with the original's inputs and outputs (names, sparsity),
        numeric evaluation only.

    Raises
    ------
    ValueError
        The library does not exist or has no Function ``name``.
    """
    so_path = pathlib.Path(so_path)
    if not so_path.is_file():
        raise ValueError(f"so_path = '{so_path}' is not allowed: no such file")
    if not isinstance(name, str) or not _C_NAME.fullmatch(name):
        raise ValueError(f"name = {name!r} is not allowed: must be a C identifier")
    try:
        return cs.external(name, str(so_path.resolve()))
    except RuntimeError as err:
        raise ValueError(f"name = {name!r}: no such Function in '{so_path}' ({err})") from None
