"""The package's import layering and its privacy rule, read from the source with ``ast``.

Layers, lowest first (ARCHITECTURE.md "Layout"): a module may import its own layer and the layers
below it, never one above::

    geometry ← state ← robot ← vision ← servo ← locomotion / arm ← sim ← experiments ← ros2 ← cli / bench

``locomotion`` and ``arm`` share a level but stay apart (neither imports the other), so either can be
replaced on its own.  The base utilities (errors, jit, validation, output_dir, interrupt,
mujoco_runtime, the package ``__init__``) may be imported by anyone and import only each other.

Every import counts: module level, inside functions, ``importlib.import_module("quadtrack....")``
and the ``"quadtrack...."`` module paths of a command table.  A private name (``_x``) is never
reached from another module: not by ``from m import _x``, not by ``m._x`` on an imported module,
and not by ``obj._x`` in a module that does not itself define ``_x``.

Inside a layer the imports form no circle (``KNOWN_CIRCLES`` lists those left, with the reason).
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "quadtrack"

#: top-level part of the package -> its level (higher may import lower)
LAYERS: dict[str, int] = {
    "geometry": 0, "state": 1, "robot": 2, "vision": 3, "servo": 4,
    "locomotion": 5, "arm": 5, "sim": 6, "experiments": 7, "ros2": 8, "cli": 9, "bench": 9,
}
#: imported by anyone; import only each other
BASE = {"__init__", "errors", "jit", "validation", "output_dir", "output_lock", "interrupt", "mujoco_runtime"}
#: same level, kept apart
SEPARATE = {frozenset({"locomotion", "arm"})}
#: the control layers, which never see the simulator, the experiments or the commands
CONTROL = {"geometry", "state", "robot", "vision", "servo", "locomotion", "arm"}

#: private-looking attributes that are public API of the standard library (NamedTuple's methods)
PUBLIC_UNDERSCORE = {"_replace", "_asdict", "_fields", "_field_defaults", "_make"}

MODULE_PATH = re.compile(r"^quadtrack(\.[A-Za-z_][A-Za-z0-9_]*)+$")


@functools.cache
def _parsed(text: str, filename: str) -> ast.AST:
    """The syntax tree of a file's text (parsed once: the checks below walk every module several
    times, and a planted file's text is its own key).  Callers only read it."""
    return ast.parse(text, filename=filename)


def _modules() -> dict[str, Path]:
    """``quadtrack.x.y`` -> its file, for every module under src/quadtrack."""
    out = {}
    for path in sorted(SRC.rglob("*.py")):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _part(module: str) -> str:
    """The top-level part (layer key) of ``quadtrack.x.y``: ``x``, or ``__init__`` for the package."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, path: Path) -> list[tuple[int, str, str | None]]:
    """(line, imported quadtrack module, imported name or None) for every import in the file."""
    tree = _parsed(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, None) for a in node.names if a.name.split(".")[0] == "quadtrack"]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, is_package, node)
            if target.split(".")[0] != "quadtrack":
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                # ``from quadtrack.pkg import mod`` imports the module pkg.mod
                out.append((node.lineno, sub, None) if sub in MODULES else (node.lineno, target, a.name))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and MODULE_PATH.match(node.value):
            if node.value in MODULES:  # importlib.import_module("quadtrack....") or a command table
                out.append((node.lineno, node.value, None))
    return out


def layering_violations() -> list[str]:
    bad = []
    for module, path in MODULES.items():
        src = _part(module)
        for line, target, _ in _imports(module, path):
            dst = _part(target)
            where = f"{path.relative_to(SRC.parent)}:{line} imports {target}"
            if src not in BASE and src not in LAYERS:
                bad.append(f"{where}: {src} is in no layer (add it to LAYERS or BASE)")
            elif dst in BASE or dst == src:
                continue
            elif src in BASE:
                bad.append(f"{where}: a base utility imports only base utilities")
            elif dst not in LAYERS:
                bad.append(f"{where}: {dst} is in no layer")
            elif LAYERS[dst] > LAYERS[src]:
                bad.append(f"{where}: {src} may not import {dst}, a higher layer")
            elif frozenset({src, dst}) in SEPARATE:
                bad.append(f"{where}: {src} and {dst} stay apart")
    return bad


def _defined_private(tree: ast.AST) -> set[str]:
    """Private names a module defines itself: functions, classes, assignments, attributes it assigns,
    keyword arguments it passes (``set_defaults(_main=...)``)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.keyword) and node.arg:
            names.add(node.arg)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return {n for n in names if n.startswith("_")}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__") and name not in PUBLIC_UNDERSCORE


def privacy_violations() -> list[str]:
    bad = []
    for module, path in MODULES.items():
        tree = _parsed(path.read_text(), str(path))
        rel = path.relative_to(SRC.parent)
        own = _defined_private(tree)
        imported_modules = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == "quadtrack":
                        imported_modules.add(a.asname or a.name)
                        if any(_private(p) for p in a.name.split(".")[1:]):
                            bad.append(f"{rel}:{node.lineno} imports the private module {a.name}")
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(module, path.name == "__init__.py", node)
                if target.split(".")[0] != "quadtrack":
                    continue
                for a in node.names:
                    if f"{target}.{a.name}" in MODULES:
                        imported_modules.add(a.asname or a.name)
                    if _private(a.name):
                        bad.append(f"{rel}:{node.lineno} imports the private name {a.name} from {target}")
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and _private(node.attr)):
                continue
            value = node.value
            if isinstance(value, ast.Name) and value.id in imported_modules:
                bad.append(f"{rel}:{node.lineno} reads {value.id}.{node.attr}, private to that module")
            elif isinstance(value, ast.Name) and value.id in {"self", "cls"}:
                continue
            elif node.attr not in own:
                bad.append(f"{rel}:{node.lineno} reads .{node.attr}, private to another module")
    return bad


#: Import circles left standing, each with its reason (a circle is one module needing another that
#: needs it back, at any depth and wherever the import sits, a function body included).
KNOWN_CIRCLES: dict[frozenset[str], str] = {
    frozenset({"quadtrack.ros2.transport", "quadtrack.ros2.dds", "quadtrack.ros2.zenoh_transport"}):
        "open_transport, the interface's factory, picks an implementation that imports the interface; "
        "the factory in a module of its own ends it (ros2/, its owner's)",
}


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports.  A submodule's import of its own package
    (``quadtrack.cli.run`` naming ``quadtrack.cli``) is no edge: Python imports the package first."""
    graph = {}
    for module, path in MODULES.items():
        graph[module] = {t for _, t, _ in _imports(module, path)
                         if t in MODULES and t != module and not module.startswith(t + ".")}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.add(w)
                        if w == v:
                            break
                    if len(component) > 1:
                        out.append(frozenset(component))
    return out


def test_no_import_circles_inside_a_layer():
    circles = import_circles(import_graph())
    unknown = [sorted(c) for c in circles if c not in KNOWN_CIRCLES]
    assert not unknown, "\n".join(" <-> ".join(c) for c in unknown)
    stale = [sorted(c) for c in KNOWN_CIRCLES if c not in circles]
    assert not stale, f"no longer circles (drop them from KNOWN_CIRCLES): {stale}"


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [{"a", "b"}]),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [{"a", "b", "c"}]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
    ({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}, [{"a", "b"}, {"c", "d"}]),
])
def test_the_circle_finder_finds_every_circle(graph, expected):
    assert sorted(map(sorted, import_circles(graph))) == sorted(map(sorted, expected))


def test_the_check_sees_a_lazy_circle(monkeypatch):
    # two planted modules, each importing the other inside a function: one circle
    a, b = SRC / "locomotion" / "planted_a.py", SRC / "locomotion" / "planted_b.py"
    monkeypatch.setitem(MODULES, "quadtrack.locomotion.planted_a", a)
    monkeypatch.setitem(MODULES, "quadtrack.locomotion.planted_b", b)
    monkeypatch.setattr(Path, "read_text", _reader({
        a: "def f():\n    from quadtrack.locomotion import planted_b\n",
        b: "def g():\n    from quadtrack.locomotion.planted_a import f\n"}))
    circles = import_circles(import_graph())
    assert frozenset({"quadtrack.locomotion.planted_a", "quadtrack.locomotion.planted_b"}) in circles


def test_every_module_has_a_layer():
    parts = {_part(m) for m in MODULES}
    assert parts <= BASE | set(LAYERS), sorted(parts - BASE - set(LAYERS))


def test_imports_point_down_the_layers():
    bad = layering_violations()
    assert not bad, "\n".join(bad)


def test_control_layers_never_import_sim_experiments_or_commands():
    # the rule above implies this one; written out because it is the one that keeps the controller
    # runnable on hardware
    hits = [f"{m}: {t}" for m, p in MODULES.items() if _part(m) in CONTROL
            for _, t, _ in _imports(m, p) if _part(t) in {"sim", "experiments", "ros2", "cli", "bench"}]
    assert not hits, "\n".join(hits)


def test_sim_never_imports_experiments():
    hits = [f"{m}: {t}" for m, p in MODULES.items() if _part(m) == "sim"
            for _, t, _ in _imports(m, p) if _part(t) in {"experiments", "ros2", "cli", "bench"}]
    assert not hits, "\n".join(hits)


def test_no_private_names_across_modules():
    bad = privacy_violations()
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("source, expected", [
    ("from quadtrack.sim.mujoco_world import MujocoWorld\n", "may not import sim"),
    ("def f():\n    from quadtrack.experiments.run import scenarios\n", "may not import experiments"),
    ("import importlib\nimportlib.import_module('quadtrack.cli')\n", "may not import cli"),
    ("from quadtrack.arm.grasp import GraspConfig\n", "stay apart"),
])
def test_the_check_sees_an_upward_import(monkeypatch, source, expected):
    # a module planted in locomotion/ with one upward import must be reported, wherever the import sits
    planted = SRC / "locomotion" / "planted_for_test.py"
    monkeypatch.setitem(MODULES, "quadtrack.locomotion.planted_for_test", planted)
    monkeypatch.setattr(Path, "read_text", _reader({planted: source}))
    hits = [v for v in layering_violations() if "planted_for_test" in v]
    assert len(hits) == 1 and expected in hits[0], hits


@pytest.mark.parametrize("source", [
    "from quadtrack.locomotion.gait import _private_helper\n",
    "from quadtrack.locomotion import gait\nx = gait._offsets\n",
    "def f(world):\n    return world._arm_vadr\n",
])
def test_the_check_sees_private_access(monkeypatch, source):
    planted = SRC / "locomotion" / "planted_for_test.py"
    monkeypatch.setitem(MODULES, "quadtrack.locomotion.planted_for_test", planted)
    monkeypatch.setattr(Path, "read_text", _reader({planted: source}))
    hits = [v for v in privacy_violations() if "planted_for_test" in v]
    assert len(hits) == 1, hits


def _reader(planted: dict[Path, str]):
    original = Path.read_text

    def read_text(self, *args, **kwargs):
        return planted[self] if self in planted else original(self, *args, **kwargs)

    return read_text
