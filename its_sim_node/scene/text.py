"""The scene format's small textual pieces that the command line needs without the physics
(importing them costs nothing beyond PyYAML): pins' removed directions and PyYAML's errors in
one line."""

from __future__ import annotations

import yaml

from ..errors import ControlError

DOF_LETTERS = {"x": 1, "y": 2, "z": 4}


def yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's error in one line: what and where ("expected ',' or ']' at line 2, column 5")."""
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    mark = getattr(error, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}"


def parse_dof(text: str) -> int:
    """'xyz', 'xz', 'z', ... -> removed-direction mask (x=1, y=2, z=4)."""
    letters = str(text).lower()
    if (
        not letters
        or any(c not in DOF_LETTERS for c in letters)
        or len(set(letters)) != len(letters)
    ):
        raise ControlError(
            f"dof {text!r} invalid; give the removed directions as letters from "
            "'xyz', e.g. xyz (pinned), z, xy"
        )
    return sum(DOF_LETTERS[c] for c in letters)


def format_dof(mask: int) -> str:
    return "".join(c for c, bit in DOF_LETTERS.items() if mask & bit)
