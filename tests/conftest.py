"""Shared fixtures and the ``--cpu-durations`` report (docs/testing.md).

Tiers are markers (pyproject.toml): the default run deselects ``closed_loop`` and ``system``.
"""

from __future__ import annotations

import resource

import numpy as np
import pytest

from quadtrack.robot.description import RobotDescription


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--cpu-durations", type=int, default=None, metavar="N",
                     help="list the N tests that used the most CPU time (this process and the children it "
                          "waited for; 0 lists all): on a loaded machine a truer ranking than --durations")


def _cpu_seconds() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item):
    start = _cpu_seconds()
    try:
        return (yield)
    finally:
        item.user_properties.append(("cpu_s", _cpu_seconds() - start))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    start = _cpu_seconds()
    try:
        return (yield)
    finally:
        item.user_properties.append(("cpu_s", _cpu_seconds() - start))


_CPU: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    # user_properties accumulate over the phases: the teardown report carries setup's and call's
    if report.when == "teardown":
        _CPU[report.nodeid] = sum(v for k, v in report.user_properties if k == "cpu_s")


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:
    n = config.getoption("--cpu-durations")
    if n is None or not _CPU:
        return
    ranked = sorted(_CPU.items(), key=lambda kv: kv[1], reverse=True)
    terminalreporter.write_sep("=", f"CPU time per test (setup + call), total {sum(_CPU.values()):.1f} s")
    for nodeid, cpu in ranked[:n] if n > 0 else ranked:
        terminalreporter.write_line(f"{cpu:8.2f}s  {nodeid}")


@pytest.fixture(scope="session")
def _static_world_once():
    from quadtrack.experiments.run.scenarios import get_scenario
    from quadtrack.sim.mujoco_world import MujocoWorld

    w = MujocoWorld(get_scenario("static").motion)
    yield w
    w.close()


@pytest.fixture
def static_world(_static_world_once):
    """The static scenario's MuJoCo world with the default robot and world settings, compiled and its
    renderers opened once per session, reset to time 0 for each test (``MujocoWorld.reset``: state,
    commands, noise generator, camera queue).  A test must not change its model."""
    _static_world_once.reset()
    return _static_world_once


@pytest.fixture
def robot() -> RobotDescription:
    return RobotDescription()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
