"""The package's layering, read from the source with `ast`: every import of every module (function-local ones and
those under TYPE_CHECKING included) against the rule below, and no import cycle between modules or packages.

A module may import its own layer and the layers below it, never a higher one; within a layer the cycle check keeps
the imports one-way. The checker itself is tested on small synthetic packages."""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

# The rule, lowest layer first; a name covers its package or module and everything below it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("v2f.errors", "v2f.io", "v2f.config", "v2f.exact", "v2f.schema"),  # L0
    ("v2f.physics", "v2f.robot"),  # L1: pure (see PURE)
    ("v2f.lab",),  # L2
    ("v2f.model",),  # L3
    ("v2f.sim", "v2f.hw"),  # L4
    ("v2f.vision",),  # L5
    ("v2f.control", "v2f.viz", "v2f.plots"),  # L6
    ("v2f.campaign",),  # L7
    ("v2f.cli",),  # L8
)
# (importer, imported, exempt importer): edges the layers alone would allow.
FORBIDDEN: tuple[tuple[str, str, str | None], ...] = (
    ("v2f.hw", "v2f.sim", "v2f.hw.emulators"),  # the drivers run without the twin; the emulators may use it
    ("v2f.hw", "v2f.hw.emulators", "v2f.hw.emulators"),  # no driver imports an emulator
    ("v2f.vision", "v2f.sim", "v2f.vision.synthetic"),  # one edge from vision to the twin: the synthetic data
)
# Third-party imports allowed in the pure layer, besides the standard library (physics needs scipy's elliptic
# integrals and root finder for the Hertz contact; the robot model's planner, ruckig's trajectories: arithmetic
# with no device, renderer or GPU behind it).
PURE: dict[str, tuple[str, ...]] = {"v2f.physics": ("numpy", "scipy"), "v2f.robot": ("numpy", "ruckig")}
HEAVY = ("mujoco", "cv2", "torch")  # never reached from v2f.robot, not even through another v2f module


@dataclass(frozen=True)
class Import:
    importer: str  # dotted module name
    target: str  # dotted name of the imported module (a v2f module) or the imported top-level name (external)
    path: Path  # relative to the root the package was read from
    line: int

    def where(self) -> str:
        return f"{self.path}:{self.line}"


def module_names(root: Path, package: str) -> dict[str, Path]:
    """Dotted name -> file, for every module of `package` (a directory under `root`)."""
    names = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return names


def imports(root: Path, package: str) -> tuple[list[Import], list[Import]]:
    """(edges between the package's own modules, imports of anything else by top-level name)."""
    modules = module_names(root, package)
    internal, external = [], []
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = name.split(".")[: len(name.split(".")) - node.level + is_package]
                    base = ".".join([*anchor, *([base] if base else [])])
                # `from pkg import sub` imports the submodule `pkg.sub` when there is one.
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            else:
                continue
            for target in dict.fromkeys(targets):  # `from m import a, b` is one import of m
                if target == package or target.startswith(package + "."):
                    while target not in modules:  # `import pkg.mod.attr`-like names end at the module
                        target = target.rpartition(".")[0]
                    if target != name:
                        internal.append(Import(name, target, path.relative_to(root), node.lineno))
                else:
                    external.append(Import(name, target.partition(".")[0], path.relative_to(root), node.lineno))
    return internal, external


def _covers(prefix: str, name: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer_of(name: str, layers: tuple[tuple[str, ...], ...]) -> int | None:
    matches = [(len(p), i) for i, group in enumerate(layers) for p in group if _covers(p, name)]
    return max(matches)[1] if matches else None


def unit_of(name: str) -> str:
    """The package a module counts in for the package-level cycle check: its top-level package or module."""
    return ".".join(name.split(".")[:2])


def _order(imp: Import) -> tuple[str, int]:
    return imp.importer, imp.line


def cycles(edges: list[tuple[str, str, Import]]) -> list[list[Import]]:
    """Each strongly connected component of more than one node, as the imports inside it (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for a, b, _ in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.add(top)
                if top == node:
                    break
            if len(component) > 1:
                components.append(component)

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph) + 100))
    try:
        for node in sorted(graph):
            if node not in index:
                visit(node)
    finally:
        sys.setrecursionlimit(limit)
    return [sorted((i for a, b, i in edges if a in c and b in c), key=_order) for c in components]


def violations(
    root: Path,
    package: str,
    layers: tuple[tuple[str, ...], ...],
    forbidden: tuple[tuple[str, str, str | None], ...] = (),
    pure: dict[str, tuple[str, ...]] | None = None,
) -> list[str]:
    """Every breach of the rule in `package`, one line each, naming the file and line of the import."""
    internal, external = imports(root, package)
    found = []
    for name in module_names(root, package):
        if name != package and layer_of(name, layers) is None:
            found.append(f"{name}: in no layer")
    for imp in internal:
        src, dst = layer_of(imp.importer, layers), layer_of(imp.target, layers)
        if src is not None and dst is not None and dst > src:
            found.append(f"{imp.where()}: {imp.importer} (L{src}) imports {imp.target} (L{dst}), a higher layer")
        for importer, imported, exempt in forbidden:
            exempted = exempt is not None and _covers(exempt, imp.importer)
            if _covers(importer, imp.importer) and _covers(imported, imp.target) and not exempted:
                found.append(
                    f"{imp.where()}: {imp.importer} imports {imp.target} ({importer} must not import {imported})"
                )
    for prefix, allowed in (pure or {}).items():
        standard = set(sys.stdlib_module_names) | {"__future__"}
        for imp in external:
            if _covers(prefix, imp.importer) and imp.target not in standard | set(allowed):
                found.append(
                    f"{imp.where()}: {imp.importer} imports {imp.target} ({prefix} is pure: {allowed}, stdlib)"
                )
    module_edges = [(i.importer, i.target, i) for i in internal]
    package_edges = [(unit_of(i.importer), unit_of(i.target), i) for i in internal]
    for kind, edges in (("modules", module_edges), ("packages", [e for e in package_edges if e[0] != e[1]])):
        for component in cycles(edges):
            first = {(i.importer, i.target): i for i in reversed(component)}  # each edge once, at its first line
            lines = "; ".join(f"{i.where()} {i.importer} -> {i.target}" for i in sorted(first.values(), key=_order))
            found.append(f"import cycle between {kind}: {lines}")
    return found


def reaches(root: Path, package: str, start: str, names: tuple[str, ...]) -> list[str]:
    """The imports of `names` (top-level external modules) reachable from the modules under `start`."""
    internal, external = imports(root, package)
    seen = {m for m in module_names(root, package) if _covers(start, m)}
    frontier = list(seen)
    while frontier:
        module = frontier.pop()
        for imp in internal:
            if imp.importer == module and imp.target not in seen:
                seen.add(imp.target)
                frontier.append(imp.target)
    return [
        f"{i.where()}: {i.importer} imports {i.target}" for i in external if i.importer in seen and i.target in names
    ]


ROOT = Path(__file__).resolve().parents[1]


def test_v2f_follows_the_layering_rule():
    found = violations(ROOT, "v2f", LAYERS, FORBIDDEN, PURE)
    assert not found, f"{len(found)} breaches of the layering rule:\n" + "\n".join(found)


def test_the_robot_model_reaches_neither_mujoco_nor_cv2_nor_torch():
    found = reaches(ROOT, "v2f", "v2f.robot", HEAVY)
    assert not found, "v2f.robot must run on numpy alone:\n" + "\n".join(found)


# --- the checker, on synthetic packages -----------------------------------------------------------------------

TOY_LAYERS = (("toy.base",), ("toy.mid",), ("toy.top",))


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for relative, source in {"toy/__init__.py": "", **files}.items():
        path = tmp_path / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
    return tmp_path


CLEAN = {
    "toy/base.py": "import math\n",
    "toy/mid/__init__.py": "",
    "toy/mid/a.py": "from toy import base\nfrom . import b\n",
    "toy/mid/b.py": "import numpy\nfrom toy.base import x\n",
    "toy/top.py": "def f():\n    from toy.mid.a import g\n    import toy.base\n",
}


def test_a_package_that_follows_its_layers_passes(tmp_path):
    root = _package(tmp_path, CLEAN)
    assert violations(root, "toy", TOY_LAYERS, pure={"toy.mid": ("numpy",)}) == []
    internal, _ = imports(root, "toy")
    edges = {(i.importer, i.target) for i in internal}
    assert edges == {
        ("toy.mid.a", "toy.base"),
        ("toy.mid.a", "toy.mid.b"),
        ("toy.mid.b", "toy.base"),
        ("toy.top", "toy.mid.a"),
        ("toy.top", "toy.base"),
    }


def test_an_upward_import_in_a_function_is_found(tmp_path):
    root = _package(tmp_path, {**CLEAN, "toy/base.py": "def f():\n    from toy.mid import a\n"})
    found = violations(root, "toy", TOY_LAYERS)
    assert f"{Path('toy/base.py')}:2: toy.base (L0) imports toy.mid.a (L1), a higher layer" in found


def test_module_and_package_cycles_are_found(tmp_path):
    cyclic = {**CLEAN, "toy/mid/b.py": "from .a import g\n"}  # a -> b -> a
    found = violations(_package(tmp_path, cyclic), "toy", TOY_LAYERS)
    assert [f for f in found if "between modules" in f] == [
        f"import cycle between modules: {Path('toy/mid/a.py')}:2 toy.mid.a -> toy.mid.b; "
        f"{Path('toy/mid/b.py')}:1 toy.mid.b -> toy.mid.a"
    ]
    # Two packages that import each other through different modules: no module cycle, a package cycle.
    crossed = {
        "toy/p/__init__.py": "",
        "toy/p/x.py": "from toy.q import y\n",
        "toy/p/z.py": "",
        "toy/q/__init__.py": "",
        "toy/q/y.py": "",
        "toy/q/w.py": "from toy.p import z\n",
    }
    root = _package(tmp_path / "crossed", crossed)
    found = violations(root, "toy", (("toy.p", "toy.q"),))
    assert len(found) == 1 and found[0].startswith("import cycle between packages: ")
    assert "toy.p.x -> toy.q.y" in found[0] and "toy.q.w -> toy.p.z" in found[0]


def test_forbidden_edges_impure_imports_and_unplaced_modules_are_found(tmp_path):
    files = {**CLEAN, "toy/mid/b.py": "import scipy\n", "toy/top.py": "from toy.mid import b\n", "toy/extra.py": ""}
    found = violations(
        _package(tmp_path, files),
        "toy",
        TOY_LAYERS,
        forbidden=(("toy.top", "toy.mid.b", None),),
        pure={"toy.mid": ("numpy",)},
    )
    assert sorted(f.split(": ", 1)[1] for f in found) == [
        "in no layer",
        "toy.mid.b imports scipy (toy.mid is pure: ('numpy',), stdlib)",
        "toy.top imports toy.mid.b (toy.top must not import toy.mid.b)",
    ]
    # toy.mid.a imports toy.base, exempt.
    exempt = violations(_package(tmp_path, files), "toy", TOY_LAYERS, forbidden=(("toy", "toy.base", "toy.mid"),))
    assert exempt == ["toy.extra: in no layer"]


@pytest.mark.parametrize("source", ["import torch\n", "from toy.base import f\n"])
def test_a_heavy_import_is_found_directly_or_through_another_module(tmp_path, source):
    files = {**CLEAN, "toy/base.py": "def f():\n    import torch\n", "toy/mid/b.py": source}
    found = reaches(_package(tmp_path, files), "toy", "toy.mid.b", ("torch",))
    assert len(found) == 1 and found[0].endswith("imports torch")
