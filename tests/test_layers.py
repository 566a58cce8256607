"""The package's layers (docs/ARCHITECTURE.md) point down: a walk over every module's
imports fails on an arrow that points up, on a cycle between packages, and on a pure core
that loads Drake's systems framework."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "panther_drake"

#: Layer of every package (and top-level module) of panther_drake; imports may only point
#: to the same or a lower layer, and never in a cycle.
LAYERS: dict[str, int] = {
    "jit": 0, "catalog": 0, "errors": 0, "outputs": 0, "parallel": 0, "progress": 0, "math": 0,
    "robots": 0,
    "dynamics": 0,
    "control": 1, "estimation": 1, "reference": 1, "planning": 1,
    "systems": 2,
    "viz": 3,
    "sim": 4,
    "studies": 5, "benchmarks": 5, "cli": 5,
}
#: The pure cores: no Drake systems, plants or geometry (pydrake.math, solvers, symbolic,
#: trajectories, autodiffutils and common are fine), and not the URDF loader.
PURE = ("math", "dynamics", "control", "estimation", "reference", "planning")
FORBIDDEN_IN_PURE = ("pydrake.systems", "pydrake.multibody", "pydrake.geometry",
                     "pydrake.planning", "pydrake.visualization", "pydrake.all",
                     "panther_drake.robots.loading")


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(path: Path, module: str) -> set[str]:
    """Every module ``path`` imports, at module level or inside functions."""
    tree = ast.parse(path.read_text())
    out = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)
    return out


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "panther_drake" or len(parts) < 2:
        return None
    return parts[1]


def _edges() -> dict[tuple[str, str], list[str]]:
    modules = _modules()
    edges = defaultdict(list)
    for name, path in modules.items():
        source = _package_of(name)
        if source is None:
            continue
        for target_module in _imports(path, name):
            target = _package_of(target_module)
            if target is not None and target != source and target in LAYERS:
                edges[(source, target)].append(f"{name} -> {target_module}")
    return edges


def test_every_package_has_a_layer():
    packages = {_package_of(m) for m in _modules()} - {None}
    assert packages - {"models"} <= set(LAYERS), sorted(packages - set(LAYERS))


def test_imports_point_down():
    upward = [f"{where[0]} (layer {LAYERS[s]} -> {LAYERS[t]})"
              for (s, t), where in _edges().items() if LAYERS[t] > LAYERS[s]]
    assert not upward, "imports pointing up:\n" + "\n".join(upward)


def test_no_package_cycles():
    graph = defaultdict(set)
    for s, t in _edges():
        graph[s].add(t)
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append([*path[path.index(nxt):], nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, f"package cycles: {cycles}"


def test_pure_cores_import_no_drake_systems():
    bad = []
    for name, path in _modules().items():
        if _package_of(name) in PURE:
            bad += [f"{name} -> {m}" for m in _imports(path, name)
                    if m.startswith(FORBIDDEN_IN_PURE)]
    assert not bad, "pure cores importing systems, plants or the loader:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", PURE)
def test_importing_a_pure_core_does_not_load_the_systems_framework(package):
    names = sorted(m for m in _modules() if _package_of(m) == package)
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "print(sorted(m for m in sys.modules if m.startswith('pydrake.systems')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_the_walk_sees_an_upward_import(tmp_path, monkeypatch):
    """The check can fail: a core module importing sim is reported."""
    fake = tmp_path / "panther_drake"
    (fake / "control").mkdir(parents=True)
    (fake / "control" / "bad.py").write_text("from panther_drake.sim.run import simulate\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    edges = _edges()
    assert ("control", "sim") in edges
    with pytest.raises(AssertionError, match="pointing up"):
        test_imports_point_down()
