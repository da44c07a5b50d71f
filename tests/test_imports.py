"""The import graph of ``jaxctl``: no cycle, and no arrow from a lower layer to a higher one.

Read from the source (``ast``), so imports inside functions count too. Layers, bottom to top (README's
package map): ``internal`` -> ``core`` (types and numerics at the root, ``lti``, ``solvers``, ``signals``,
``metrics``, ``sweep``, ``tuning``) -> ``domain`` (``plants``, ``controllers``, ``filters``, ``pose``) ->
``simulate`` -> ``studies`` -> ``cli``. A module may import from its own layer or below.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "jaxctl"

LAYERS = ["internal", "core", "domain", "simulate", "studies", "cli"]
LAYER_OF_TOP = {
    "_internal": "internal",
    "_status": "internal",
    "lti": "core",
    "solvers": "core",
    "signals": "core",
    "metrics": "core",
    "_sweep": "core",
    "tuning": "core",
    "minplus": "core",
    "_plant": "core",
    "_controller": "core",
    "_integrate": "core",
    "plants": "domain",
    "controllers": "domain",
    "filters": "domain",
    "pose": "domain",
    "_simulate": "simulate",
    "studies": "studies",
    "cli": "cli",
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The jaxctl modules ``name`` imports (``from . import x`` resolves to the submodule ``x`` if any)."""
    is_package = path.name == "__init__.py"
    base = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "jaxctl"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                target = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "jaxctl":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in known else target)
    return {m for m in found if m in known and m != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return "core" if len(parts) == 1 else LAYER_OF_TOP.get(parts[1])


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph (a list of modules, first == last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def _is_reexport(importer: str, imported: str) -> bool:
    """The package root ``jaxctl/__init__.py`` re-exports every layer's public names."""
    return importer == "jaxctl"


def test_the_graph_is_read():
    graph = _graph()
    assert "jaxctl.lti._lqr" in graph["jaxctl.lti"]
    assert "jaxctl.lti._riccati" in graph["jaxctl.lti._lqr"]
    assert "jaxctl.studies.mrmrac.common" in graph["jaxctl.studies.mrmrac.sweep"]


def test_no_import_cycle():
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_cycle_detector_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_every_module_has_a_layer():
    missing = sorted(m for m in _graph() if m != "jaxctl" and _layer(m) is None)
    assert not missing, f"modules without a layer in tests/test_imports.py: {missing}"


def test_imports_point_down_only():
    graph = _graph()
    upward = [
        f"{m} ({_layer(m)}) imports {n} ({_layer(n)})"
        for m, targets in graph.items()
        for n in targets
        if not _is_reexport(m, n) and LAYERS.index(_layer(n)) > LAYERS.index(_layer(m))
    ]
    assert not upward, "imports pointing up:\n" + "\n".join(sorted(upward))
