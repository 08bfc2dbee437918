"""The shape of the source, read with ``ast`` (CONTRIBUTING rules of the design guide): no module
over 500 lines, no function over 8 parameters (``self`` / ``cls`` not counted) except those
listed here with the reason they keep their parameters."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "quadtrack"
MAX_LINES = 500
MAX_PARAMETERS = 8

_KERNEL = "compiled kernel: Numba takes its arrays one by one (the Model / Work records of issue 20 item 4 are next)"
#: ``module::function`` -> why it takes more than MAX_PARAMETERS parameters.
WIDE_FUNCTIONS: dict[str, str] = {
    "arm/computed_torque_kernels.py::advance_reference": _KERNEL,
    "arm/computed_torque_kernels.py::computed_torque_tick": _KERNEL,
    "arm/computed_torque_kernels.py::reference_and_torques": _KERNEL,
    "locomotion/estimator_kernels.py::filter_step": _KERNEL,
    "locomotion/leg_kernels.py::swing_feedforward": _KERNEL,
    "locomotion/leg_kernels.py::foot_references": _KERNEL,
    "locomotion/leg_kernels.py::leg_control_law": _KERNEL,
    "locomotion/leg_kernels.py::torque_tick": _KERNEL,
    "locomotion/leg_kernels.py::torque_tick_with_liftoff": _KERNEL,
    "locomotion/mpc_kernels.py::reference_kernel": _KERNEL,
    "locomotion/mpc_kernels.py::mpc_inputs_kernel": _KERNEL,
    "locomotion/mpc_kernels.py::condense_kernel": _KERNEL,
    "robot/leg_chain_kernels.py::nonlinear_torques": _KERNEL,
    "servo/virtual_camera.py::_features": _KERNEL,
    "locomotion/footholds.py::raibert_footholds": _KERNEL,
    "arm/dynamics_model.py::set_floating_state": _KERNEL,
    "locomotion/plan_inputs.py::plan_inputs": _KERNEL,
    "servo/reference_law.py::compute": "eq:desired_traj's inputs (e, v_T, L_t, A, the frames, the arm), per servo tick",
    "sim/servo_loop.py::__init__": "the servo tick's collaborators (world, controllers, detector, hooks), "
                                   "each optional but the first five",
    "robot/model_reading.py::read_description": "a compiled model, its names and the reading's options "
                                                "(keyword-only), one call per robot",
    "robot/mjcf.py::_hinge": "an MjSpec hinge's fields, as MuJoCo names them (a private builder helper)",
    "experiments/measure/run_log.py::record": "one servo tick's channels, one per log column",
    "experiments/measure/walk_metrics.py::walk_metrics": "a walk's series and settings, keyword-only",
    "experiments/run/walk_run.py::run_walk": "the walk command's options, all but the command keyword-only",
    "experiments/campaigns/motion_sweep.py::trial_configs": "the sweep command's options, each defaulted",
    "ros2/remote_robot.py::__init__": "the robot's transport, description and timing, then its options "
                                      "(each defaulted)",
}


def _functions():
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield f"{path.relative_to(SRC)}::{node.name}", node


def parameter_count(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Parameters of a function, ``*args`` and ``**kwargs`` one each, ``self`` / ``cls`` not counted."""
    a = node.args
    names = [p.arg for p in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
    if names and names[0] in ("self", "cls"):
        names = names[1:]
    return len(names) + (a.vararg is not None) + (a.kwarg is not None)


def test_no_module_is_over_500_lines():
    long = {str(p.relative_to(SRC)): n for p in sorted(SRC.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_no_function_takes_more_than_8_parameters_but_the_listed():
    wide = {name: parameter_count(node) for name, node in _functions() if parameter_count(node) > MAX_PARAMETERS}
    unlisted = {name: n for name, n in wide.items() if name not in WIDE_FUNCTIONS}
    assert not unlisted, f"over {MAX_PARAMETERS} parameters: {unlisted} (take a record, or list it with a reason)"
    stale = sorted(set(WIDE_FUNCTIONS) - set(wide))
    assert not stale, f"no longer over {MAX_PARAMETERS} parameters (drop them from WIDE_FUNCTIONS): {stale}"


@pytest.mark.parametrize("source, expected", [
    ("def f(a, b, c, d, e, f, g, h):\n    pass\n", 8),
    ("class C:\n    def m(self, a, b, *args, c, **kw):\n        pass\n", 5),
    ("def f(a, /, b, *, c):\n    pass\n", 3),
])
def test_the_count_is_of_parameters_without_self(source, expected):
    fn = next(n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef))
    assert parameter_count(fn) == expected


def test_the_tests_oracles_have_no_second_version_in_src():
    """What ``tests/oracle_*.py`` defines (front doors and NumPy oracles only the tests call) is
    defined nowhere in ``src/``: the loop has one implementation, the compiled one."""
    tests = Path(__file__).resolve().parent
    oracle_names = {n.name for p in tests.glob("oracle_*.py") for n in ast.parse(p.read_text()).body
                    if isinstance(n, ast.FunctionDef | ast.ClassDef)}
    assert {"leg_torques", "LegReference", "SwingTrajectory", "reference_trajectory", "state_vector",
            "centroid_rate", "sphere_point_rate", "LegDynamics"} <= oracle_names
    # module-level definitions (the controller's own ``leg_torques`` method is the loop's)
    in_src = sorted({n.name for p in SRC.rglob("*.py") for n in ast.parse(p.read_text()).body
                     if isinstance(n, ast.FunctionDef | ast.ClassDef)} & oracle_names)
    assert not in_src, in_src


def test_the_leg_model_keeps_only_what_the_loop_calls():
    """``LegModel``'s public methods are each called in ``src/`` outside its module; the array
    front doors only the tests use are ``tests/oracle_legs.LegDynamics``."""
    module = SRC / "locomotion" / "leg_model.py"
    cls = next(n for n in ast.parse(module.read_text()).body if isinstance(n, ast.ClassDef) and n.name == "LegModel")
    methods = {n.name for n in cls.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")}
    called = {n.func.attr for p in SRC.rglob("*.py") if p != module for n in ast.walk(ast.parse(p.read_text()))
              if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)}
    assert methods and methods <= called, sorted(methods - called)
