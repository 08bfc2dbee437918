"""The controller never reads the simulator's truth: an import audit of the controller packages, and a
runtime guard over a short closed-loop run that records every access to the simulated world's state
(its ground-truth accessor, its MjData and MjModel) made from inside controller code."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

import quadtrack

pytest.importorskip("mujoco")

PACKAGE = Path(quadtrack.__file__).resolve().parent
#: Controller-side packages: what runs on the robot (sensor readings in, commands out).
CONTROLLER_PACKAGES = ("servo", "arm", "vision", "locomotion")
#: In ``locomotion`` but not controller code: the multi-rate loop that drives a world and logs its
#: truth for the metrics, and the ``quadtrack walk`` command with its metrics.
HARNESS_MODULES = ("quadtrack.sim.runner", "quadtrack.cli.walk",
                   "quadtrack.experiments.measure.walk_metrics")
#: The one ``sim`` module controller code may import: the MuJoCo loader (the arm's dynamics model is
#: a MuJoCo model of its own), which exposes no world.
ALLOWED_SIM_IMPORTS = ("quadtrack.mujoco_runtime",)


def _controller_module(name: str) -> bool:
    return (any(name == f"quadtrack.{p}" or name.startswith(f"quadtrack.{p}.") for p in CONTROLLER_PACKAGES)
            and name not in HARNESS_MODULES)


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_controller_modules_import_neither_the_simulator_nor_the_experiments():
    checked = 0
    for pkg in CONTROLLER_PACKAGES:
        for path in sorted((PACKAGE / pkg).glob("*.py")):
            module = f"quadtrack.{pkg}.{path.stem}".removesuffix(".__init__")
            if not _controller_module(module):
                continue
            checked += 1
            upward = ("quadtrack.sim", "quadtrack.experiments", "quadtrack.cli")
            bad = {n for n in _imports(path) if n.startswith(upward) and n not in ALLOWED_SIM_IMPORTS}
            assert not bad, f"{module} imports {sorted(bad)}"
    assert checked >= 25  # the audit saw the controller's modules, not an empty folder


class TruthGuard:
    """Records accesses to the simulated world's state made while a controller frame is on the stack."""

    def __init__(self) -> None:
        self.violations: list[str] = []
        self.accesses = 0

    def check(self, what: str) -> None:
        self.accesses += 1
        frame = sys._getframe(2)
        while frame is not None:
            name = frame.f_globals.get("__name__", "")
            if _controller_module(name):
                self.violations.append(f"{name}.{frame.f_code.co_name} touched {what}")
                return
            frame = frame.f_back


@pytest.fixture
def guarded_world(monkeypatch):
    """Every ``GroundTruth`` method and the world's ``data`` / ``model`` attributes go through the guard;
    the worlds built and the controller stacks of the run are collected."""
    from quadtrack.experiments.run import dynamic_run
    from quadtrack.sim import mujoco_world as MW

    guard = TruthGuard()
    for name, fn in vars(MW.GroundTruth).items():
        if callable(fn) and not name.startswith("_"):
            def wrapped(self, *a, _fn=fn, _name=name, **k):
                guard.check(f"ground_truth.{_name}")
                return _fn(self, *a, **k)
            monkeypatch.setattr(MW.GroundTruth, name, wrapped)
    for attr in ("data", "model"):
        def getter(self, _attr=attr):
            guard.check(f"world.{_attr}")
            return self.__dict__[f"_guarded_{_attr}"]

        def setter(self, value, _attr=attr):
            self.__dict__[f"_guarded_{_attr}"] = value
        monkeypatch.setattr(MW.MujocoWorld, attr, property(getter, setter), raising=False)
    worlds, stacks = [], []
    init = MW.MujocoWorld.__init__

    def recording_init(self, *a, **k):
        init(self, *a, **k)
        worlds.append(self)
    monkeypatch.setattr(MW.MujocoWorld, "__init__", recording_init)
    build = dynamic_run.build_controllers

    def recording_build(*a, **k):
        stack = build(*a, **k)
        stacks.append(stack)
        return stack
    monkeypatch.setattr(dynamic_run, "build_controllers", recording_build)
    return guard, worlds, stacks


def _reachable(roots, limit=20000):
    """Objects reachable from ``roots`` through attributes and containers (NumPy arrays are leaves)."""
    seen, todo, out = set(), list(roots), []
    while todo and len(out) < limit:
        obj = todo.pop()
        if id(obj) in seen or isinstance(obj, str | bytes | int | float | bool | np.ndarray | type) or obj is None:
            continue
        seen.add(id(obj))
        out.append(obj)
        if isinstance(obj, dict):
            todo.extend(obj.values())
        elif isinstance(obj, list | tuple | set | frozenset):
            todo.extend(obj)
        else:
            d = getattr(obj, "__dict__", None)
            if isinstance(d, dict):
                todo.extend(d.values())
            for slot in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, slot):
                    todo.append(getattr(obj, slot))
            closure = getattr(obj, "__closure__", None)
            if closure:
                todo.extend(c.cell_contents for c in closure)
    return out


def _short_run(sensors: str):
    from quadtrack.experiments.run.config import RunConfig, with_sensors
    from quadtrack.experiments.run.dynamic_run import run_dynamic
    from quadtrack.experiments.run.scenarios import get_scenario

    sc = get_scenario("line-0.3")
    config = with_sensors(RunConfig(scenario=sc.name, duration=1.2, settle=0.5, target=sc.motion.to_dict()), sensors)
    return run_dynamic(config)


def test_no_controller_code_touches_the_simulated_truth_during_a_run(guarded_world):
    guard, worlds, stacks = guarded_world
    log, _, outcome = _short_run("realistic")
    assert len(log.data["t"]) >= 30 and not outcome.fell
    # the guard was live: the loop itself reads the truth for its metrics, from outside the controller
    assert guard.accesses > 1000
    assert guard.violations == []
    # and no controller object holds the world, its truth or its MuJoCo state
    world = worlds[0]
    sim_state = {id(world), id(world.ground_truth), id(world.__dict__["_guarded_data"]),
                 id(world.__dict__["_guarded_model"])}
    assert len(stacks) == 2  # the run's stack and its kernel warm-up's
    held = [type(o).__name__ for o in _reachable(stacks) if id(o) in sim_state]
    assert held == []


def test_the_guard_catches_a_controller_that_reads_the_truth(guarded_world, monkeypatch):
    """A locomotion estimator step that peeks at the true base position is reported."""
    from quadtrack.locomotion import controller as LC

    guard, worlds, _ = guarded_world
    original = LC.LocomotionController.update_estimator
    # compiled as if it were a line of the controller's own module
    peek = compile("def peek(world):\n    return world.ground_truth.base_position()\n", LC.__file__, "exec")
    namespace = {"__name__": LC.__name__}
    exec(peek, namespace)

    def cheating_update(self, imu, joints):
        namespace["peek"](worlds[0])
        return original(self, imu, joints)
    monkeypatch.setattr(LC.LocomotionController, "update_estimator", cheating_update)
    _short_run("ideal")
    # (the accessor reads the world's MjData in turn: that is reported too)
    assert set(guard.violations) == {"quadtrack.locomotion.controller.peek touched ground_truth.base_position",
                                     "quadtrack.locomotion.controller.peek touched world.data"}
