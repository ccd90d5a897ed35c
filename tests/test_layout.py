"""The package's layering, read from the source: no import cycles, no import upwards, no
private names across modules.

Every module's imports are read with :mod:`ast`, the ones inside functions and under
``if TYPE_CHECKING:`` included (a function-level import dodges a cycle at import time
but it is still a dependency a reader has to follow). The stages of the pipeline are
subpackages in :data:`LAYERS`, lowest first; a module may import its own package and the
ones below it, never one above.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "raytracer"

# The stages, lowest first: each may import only itself and what comes before it.
LAYERS = (
    "core",
    "io",
    "scene",
    "shapes",
    "lights",
    "world",
    "accel",
    "integrator",
    "jobs",
    "cli",
    "study",
    "check",
    "explain",
)

# Dependencies still to be taken apart, each with the reason it is here. The tests fail
# on any one not listed, and on a listed one that has gone (so the lists only shrink).
KNOWN_UPWARD: dict[tuple[str, str], str] = {
    ("raytracer.scene.parser", "raytracer.shapes.registry"): "the parser asks the shape"
    " registry for the reader of a shape command",
    ("raytracer.scene.commands", "raytracer.lights.registry"): "the light reader asks the"
    " light registry which kind a (type k) is",
}
KNOWN_CYCLES: dict[tuple[str, ...], str] = {
    (
        "raytracer.lights.registry",
        "raytracer.scene.commands",
        "raytracer.scene.materials",
        "raytracer.scene.parser",
    ): "the readers of commands and materials use the parser's reader toolkit",
}
KNOWN_PRIVATE: dict[str, str] = {
    "raytracer.scene.parser": "the dialect's key sets and two naming helpers (_head, _noun,"
    " _STANFORD, _BERKELEY) the command readers share have no public module yet",
}


def module_name(path: Path) -> str:
    """``raytracer/core/rays.py`` -> ``raytracer.core.rays``; a package is its ``__init__``."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(path: Path, known: set[str]) -> list[tuple[str, str | None, int]]:
    """``(module, imported name or None, line)`` for every import of the package in ``path``.

    ``from raytracer.core import rays`` names the module ``raytracer.core.rays``;
    ``from raytracer.core.rays import RayBatch`` names ``raytracer.core.rays`` and the
    name ``RayBatch``.
    """
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, None, node.lineno) for a in node.names if a.name in known]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            if source.split(".")[0] != "raytracer":
                continue
            for alias in node.names:
                child = f"{source}.{alias.name}"
                if child in known:
                    found.append((child, None, node.lineno))
                else:
                    found.append((source, alias.name, node.lineno))
    return found


def layer(name: str) -> int | None:
    """Position of a module's stage in :data:`LAYERS` (None for the package's top)."""
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def edges() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (itself excluded)."""
    known = set(modules())
    graph: dict[str, set[str]] = defaultdict(set)
    for name, path in modules().items():
        for target, _, _ in imports(path, known):
            if target != name:
                graph[name].add(target)
    return graph


def test_every_module_belongs_to_a_stage():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "__main__.py"]
    stray = sorted({n.split(".")[1] for n in modules() if "." in n} - {*LAYERS, "__main__"})
    assert not stray, f"packages not in LAYERS: {stray}"


def test_no_import_goes_up_the_layers():
    upward = []
    for source, targets in edges().items():
        for target in targets:
            low, high = layer(source), layer(target)
            if low is not None and high is not None and high > low:
                upward.append((source, target))
    unexplained = sorted(set(upward) - set(KNOWN_UPWARD))
    assert not sorted(set(KNOWN_UPWARD) - set(upward)), "gone: remove from KNOWN_UPWARD"
    assert not unexplained, "imports of a higher stage:\n" + "\n".join(
        f"  {a} -> {b}" for a, b in unexplained
    )


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_find_cycles_finds_a_cycle_and_nothing_else():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycles(graph) == [["a", "b", "c"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    graph = edges()
    # A package's __init__ importing its own modules is how a package shows its
    # surface; it is not a cycle a reader has to untangle.
    for source in list(graph):
        graph[source] = {t for t in graph[source] if not t.startswith(source + ".")}
    cycles = [c for c in find_cycles(graph) if tuple(c) not in KNOWN_CYCLES]
    assert all(list(c) in find_cycles(graph) for c in KNOWN_CYCLES), "gone: remove it"
    assert not cycles, "import cycles:\n" + "\n".join("  " + " <-> ".join(c) for c in cycles)


def test_no_private_names_cross_modules():
    known = set(modules())
    crossing = []
    for name, path in modules().items():
        for target, imported, line in imports(path, known):
            private = [p for p in target.split(".") if p.startswith("_") and p != "__init__"]
            if imported and imported.startswith("_") and not imported.startswith("__"):
                private.append(imported)
            if private and target != name:
                where = f"{path.relative_to(PACKAGE.parent)}:{line}: {target} {imported}"
                crossing.append((target, where))
    assert set(KNOWN_PRIVATE) <= {t for t, _ in crossing}, "gone: remove from KNOWN_PRIVATE"
    unexplained = [where for target, where in crossing if target not in KNOWN_PRIVATE]
    assert not unexplained, "private names imported across modules:\n" + "\n".join(unexplained)


@pytest.mark.parametrize(
    ("graph", "expected"),
    [({"x": {"y"}, "y": {"x"}}, [["x", "y"]]), ({"x": {"x"}}, [])],
)
def test_find_cycles_cases(graph, expected):
    assert find_cycles(graph) == expected


# --------------------------------------------------------------------------------------
# Tests mirror the packages

TESTS = PACKAGE.parent / "tests"

# Runtime modules without a test module of their own, each with where it is tested.
TESTED_ELSEWHERE = {
    "raytracer.cli.frames": "tests/jobs/test_frames.py runs --frames through the command line",
    "raytracer.cli.options": "every option's range through the command line, in"
    " tests/cli/test_hostile_inputs.py",
    "raytracer.core.startup": "tests/core/test_interrupts.py interrupts python -m raytracer"
    " while it starts",
    "raytracer.integrator.headroom": "renders refused for their numbers' products, in"
    " tests/cli/test_hostile_numbers.py",
    "raytracer.scene.light_names": "the dialect warnings, in tests/cli/test_hostile_numbers.py",
    "raytracer.scene.two_d": "2D scene files, in tests/cli/test_hostile_numbers.py",
    "raytracer.shapes.ranges": "every kind's located range errors, in"
    " tests/cli/test_hostile_numbers.py",
    "raytracer.jobs.cluster_address": "the handshake against loopback servers, in"
    " tests/cli/test_hostile_inputs.py",
    "raytracer.scene.commands": "read through parse_scene in tests/scene/test_parser.py",
    "raytracer.scene.materials": "read through parse_scene in tests/scene/test_parser.py",
    "raytracer.shapes.axial_kernel": "the cylinder's and the cone's kernel, in"
    " tests/shapes/cylinder/ and tests/shapes/cone/",
    "raytracer.shapes.common": "the kernels' shared helpers, through every kind's tests",
    "raytracer.integrator.recording": "the recorder protocol: tests/explain/test_explain.py"
    " checks that a recorder changes no bit of a tile",
}


def imported_by_tests() -> set[str]:
    """The package's modules that some test module imports directly."""
    known = set(modules())
    found = set()
    for path in TESTS.rglob("test_*.py"):
        found |= {target for target, _, _ in imports_of_file(path, known)}
    return found


def imports_of_file(path: Path, known: set[str]) -> list[tuple[str, str | None, int]]:
    """:func:`imports` for a file outside the package (absolute imports only)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, None, node.lineno) for a in node.names if a.name in known]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module in known:
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                found.append(
                    (child, None, node.lineno)
                    if child in known
                    else (node.module, alias.name, node.lineno)
                )
    return found


def has_own_tests(name: str, tested: set[str]) -> bool:
    """A test module named after it in its package's test folder, a folder named after its
    kind (``shapes/torus_kernel.py``: ``tests/shapes/torus/``), a test module named after
    its package (``tests/study/test_study.py``), or a test module that imports it."""
    parts = name.split(".")
    if len(parts) < 3:
        return True  # a package's __init__
    folder, stem = TESTS.joinpath(*parts[1:-1]), parts[-1]
    kind = stem.removesuffix("_kernel").removesuffix("_set")
    return (
        any(folder.rglob(f"test_{stem}.py"))
        or (folder / f"test_{parts[1]}.py").is_file()  # a small tool package's one test module
        or (folder / kind).is_dir()
        or (folder / kind.removesuffix("s")).is_dir()
        or name in tested
    )


def test_every_runtime_module_has_tests():
    tested = imported_by_tests()
    names = [n for n in modules() if not n.endswith("__main__")]

    def elsewhere(name: str) -> bool:
        return any(name == k or (k.endswith(".") and name.startswith(k)) for k in TESTED_ELSEWHERE)

    missing = [n for n in names if not has_own_tests(n, tested) and not elsewhere(n)]
    assert not missing, "runtime modules without tests: " + ", ".join(missing)
    stale = [
        k
        for k in TESTED_ELSEWHERE
        if all(
            has_own_tests(n, tested)
            for n in names
            if n == k or (k.endswith(".") and n.startswith(k))
        )
    ]
    assert not stale, (
        f"these now have tests of their own: remove them from TESTED_ELSEWHERE: {stale}"
    )


def test_no_test_module_imports_another():
    crossing = []
    for path in TESTS.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            if any(n.rpartition(".")[2].startswith("test_") for n in names):
                crossing.append(f"{path.relative_to(TESTS.parent)}:{node.lineno}")
    assert not crossing, "test modules importing test modules: " + ", ".join(crossing)
