"""The suite itself: no test waits by sleeping (tests/waiting.py waits for events, with a
deadline and a message), and no test stands on benchmarks/."""

import ast
import pathlib
import re

import pytest

TESTS = pathlib.Path(__file__).resolve().parent
FILES = sorted(p for p in TESTS.rglob("*.py") if p.name != "waiting.py")


def _calls(path: pathlib.Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Call):
            yield node


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(TESTS)))
def test_no_test_sleeps_to_wait(path):
    sleeps = [
        call.lineno
        for call in _calls(path)
        if (isinstance(call.func, ast.Attribute) and call.func.attr == "sleep")
        or (isinstance(call.func, ast.Name) and call.func.id == "sleep")
    ]
    assert not sleeps, f"{path.name} sleeps at lines {sleeps}: wait with tests/waiting.py"


# test_layering.py reads benchmarks/'s source text, as it reads the packages', for the import
# graph (no cycle); it imports none of it
READERS = ("test_suite.py", "test_layering.py")


@pytest.mark.parametrize(
    "path", [p for p in FILES if p.name not in READERS], ids=lambda p: str(p.relative_to(TESTS))
)
def test_no_test_imports_the_benchmarks(path):
    """No test puts benchmarks/ on its path (`ROOT / "benchmarks"`, "benchmarks/x.py");
    docs/benchmarks/, where make bench writes, is only read."""
    named = [
        node.lineno
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and (node.value == "benchmarks" or re.search(r"(?<![\w/])benchmarks/", node.value))
    ]
    assert not named, (
        f"{path.name} names benchmarks/ at lines {named}: what a test and a benchmark share "
        "lives in the package"
    )
