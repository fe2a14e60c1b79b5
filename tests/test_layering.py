"""The layers stay clean: read every module's imports (``ast``, lazy imports included).

* the model core (model, assembly, simulation, linearisation, discretisation, results) imports
  no physics: no components, parameters, presets, powertrain, geometry or signals;
* parameters import no components (they validate their own data);
* components import no controllers and no command line;
* the library (``cvt_casadi``) imports nothing from ``controllers``;
* no import cycles between modules.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("cvt_casadi", "controllers")
CORE = ("cvt_casadi.model", "cvt_casadi.assembly", "cvt_casadi.simulate",
        "cvt_casadi.simulation", "cvt_casadi.linearize", "cvt_casadi.discretize",
        "cvt_casadi.results", "cvt_casadi._threading", "cvt_casadi._math", "cvt_casadi.units",
        "cvt_casadi.codegen", "cvt_casadi.fmu", "cvt_casadi.sensitivity")
PHYSICS = ("cvt_casadi.components", "cvt_casadi.parameters", "cvt_casadi.presets",
           "cvt_casadi.powertrain", "cvt_casadi.geometry", "cvt_casadi.signals",
           "cvt_casadi.scenarios", "cvt_casadi.regime")


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: pathlib.Path) -> set[str]:
    """Absolute names of the project modules ``path`` imports (anywhere in the file)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return {m for m in found if m.split(".")[0] in PACKAGES}


def _graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p): p for p in files}
    graph = {}
    for name, path in modules.items():
        # keep only names that are modules (drop imported functions/classes) and drop the
        # enclosing packages (Python imports them for any submodule anyway)
        graph[name] = {m for m in _imports(path) if m in modules and m != name
                       and not name.startswith(m + ".")}
    return graph


GRAPH = _graph()


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_the_graph_is_read():
    assert len(GRAPH) > 40
    assert "cvt_casadi.model" in GRAPH["cvt_casadi.assembly"]


@pytest.mark.parametrize("rule", ["core", "parameters", "components", "library"])
def test_layer_rules(rule):
    bad = []
    for module, deps in GRAPH.items():
        for dep in deps:
            if rule == "core" and _under(module, CORE) and _under(dep, PHYSICS):
                bad.append((module, dep))
            if (rule == "parameters" and _under(module, ("cvt_casadi.parameters",))
                    and not _under(dep, ("cvt_casadi.parameters", "cvt_casadi.units",
                                         "cvt_casadi.geometry", "cvt_casadi._math"))):
                bad.append((module, dep))
            if (rule == "components" and _under(module, ("cvt_casadi.components",))
                    and _under(dep, ("controllers", "cvt_casadi.cli"))):
                bad.append((module, dep))
            if rule == "library" and module.startswith("cvt_casadi") and dep.startswith(
                    "controllers") and module != "cvt_casadi.cli":
                bad.append((module, dep))
    assert not bad


def test_no_import_cycles():
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, path: list[str]) -> bool:
        state[node] = 1
        for dep in sorted(GRAPH[node]):
            if state.get(dep) == 1:
                cycle.extend([*path, node, dep])
                return True
            if state.get(dep) is None and visit(dep, [*path, node]):
                return True
        state[node] = 2
        return False

    for module in sorted(GRAPH):
        if state.get(module) is None and visit(module, []):
            break
    assert not cycle, " -> ".join(cycle)
