"""The test tiers (docs/testing.md): every test module keeps a test in the default tier, and the only
tier markers are the registered ones."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
TIERS = {"closed_loop", "system"}


def _marks(decorators: list[ast.expr]) -> set[str]:
    """Names ``m`` of the ``@pytest.mark.m`` / ``@pytest.mark.m(...)`` decorators."""
    names = set()
    for d in decorators:
        node = d.func if isinstance(d, ast.Call) else d
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute) and node.value.attr == "mark":
            names.add(node.attr)
    return names


def tier_of_tests(source: str) -> dict[str, set[str]]:
    """Each test function of a module (its top level and its ``Test*`` classes) -> its tier markers,
    the module's ``pytestmark`` included."""
    tree = ast.parse(source)
    module_marks: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets):
            values = node.value.elts if isinstance(node.value, ast.List | ast.Tuple) else [node.value]
            module_marks |= _marks(values)
    out = {}
    for node in tree.body:
        scopes = [(node, set())]
        if isinstance(node, ast.ClassDef) and node.name.startswith("Test"):
            scopes = [(n, _marks(node.decorator_list)) for n in node.body]
        for fn, outer in scopes:
            if isinstance(fn, ast.FunctionDef) and fn.name.startswith("test"):
                out[fn.name] = (module_marks | outer | _marks(fn.decorator_list)) & (TIERS | {"slow"})
    return out


@pytest.mark.parametrize("path", sorted(TESTS.glob("test_*.py")), ids=lambda p: p.name)
def test_every_module_keeps_a_default_tier_test_and_uses_only_the_tiers(path):
    tiers = tier_of_tests(path.read_text())
    assert tiers, f"{path.name} has no test"
    assert any(not marks for marks in tiers.values()), f"{path.name}: every test is in a marked tier"
    assert not [name for name, marks in tiers.items() if "slow" in marks], "`slow` is retired: closed_loop or system"


def test_the_tier_reader_sees_decorators_classes_and_pytestmark():
    source = (
        "import pytest\n"
        "pytestmark = [pytest.mark.system]\n"
        "def test_a(): pass\n"
        "@pytest.mark.closed_loop\n@pytest.mark.parametrize('x', [1])\ndef test_b(x): pass\n"
        "class TestC:\n    def test_d(self): pass\n"
    )
    assert tier_of_tests(source) == {"test_a": {"system"}, "test_b": {"system", "closed_loop"}, "test_d": {"system"}}
    assert tier_of_tests("import pytest\n@pytest.mark.closed_loop\ndef test_x(): pass\n") == {"test_x": {"closed_loop"}}
    assert tier_of_tests("def test_y(): pass\n") == {"test_y": set()}
