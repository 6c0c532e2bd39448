"""Parameters described once: every field of `Settings`, `Material` and the colliders carries its
unit, its range or choices and its help text as dataclass field metadata (`parameter`).

Validation reads it (`validate`, called by each dataclass), and so do the ROS parameter
descriptors, the node's and the command line's help, `its parameters` and the README's table:
nothing about a parameter is written in a second place.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

from ..errors import ParameterError

_KEY = "its"


@dataclasses.dataclass(frozen=True)
class Spec:
    """What one parameter is.

    help: one line, what it means; unit: SI unit ("" for none, "1" for a ratio);
    minimum, maximum: the allowed range (None: unbounded), with minimum itself excluded when
    above_minimum; for a vector the bound applies to each component's magnitude;
    choices: the allowed strings; read_only: fixed once the node runs.
    """

    help: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    above_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    kind: type = float  # of the values: bool, int, float, str or tuple (three floats)

    def allowed(self) -> str:
        """The allowed values in words: "> 0 and <= 1", "implicit, explicit", ..."""
        if self.choices:
            return ", ".join(self.choices)
        if self.kind is tuple:
            return f"three numbers, each of magnitude <= {self.maximum:g}" if self.maximum else ""
        if self.kind is bool:
            return "true, false"
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.above_minimum else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"<= {self.maximum:g}")
        return " and ".join(parts)

    def described(self) -> str:
        """help [unit]; allowed: ...: the text of a ROS descriptor and of --help."""
        unit = f" [{self.unit}]" if self.unit else ""
        allowed = self.allowed()
        return f"{self.help}{unit}" + (f"; allowed: {allowed}" if allowed else "")


def parameter(
    default,
    help: str,
    *,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    above: float | None = None,
    choices: tuple[str, ...] = (),
    read_only: bool = False,
):
    """A dataclass field with its Spec; `above` is an excluded minimum (> above)."""
    spec = Spec(
        help,
        unit,
        above if above is not None else minimum,
        maximum,
        above is not None,
        tuple(choices),
        read_only,
        tuple if isinstance(default, tuple) else type(default),
    )
    return dataclasses.field(default=default, metadata={_KEY: spec})


def spec(cls, name: str) -> Spec:
    """The Spec of field `name` of a dataclass written with `parameter`."""
    return specs(cls)[name]


def specs(cls) -> dict[str, Spec]:
    """{field name: Spec} of a dataclass, in field order (fields without a Spec are left out)."""
    return {f.name: f.metadata[_KEY] for f in dataclasses.fields(cls) if _KEY in f.metadata}


def check(name: str, value, spec: Spec):
    """value as the parameter's type if it is allowed; ParameterError naming the range if not."""
    kind = spec.kind
    unit = f" {spec.unit}" if spec.unit and spec.unit != "1" else ""
    if kind is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"{name} = {value!r}; must be true or false")
        return value
    if kind is str:
        if spec.choices and value not in spec.choices:
            raise ParameterError(f"{name} = {value!r}; allowed: {spec.allowed()}")
        if not isinstance(value, str):
            raise ParameterError(f"{name} = {value!r}; must be a string")
        return value
    if kind is tuple:
        shape = f"{name} = {value!r}; must be three numbers [{spec.unit}]"
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
            raise ParameterError(shape)
        vector = tuple(float(_number(name, c)) for c in value)
        for c in vector:
            shown = "[" + ", ".join(f"{v:g}" for v in vector) + "]"
            _in_range(name, abs(c), spec, f"{shown}{unit}", component=True)
        return vector
    number = _number(name, value)
    if kind is int and math.isfinite(number) and number != int(number):
        raise ParameterError(f"{name} = {value!r}; must be an integer {spec.allowed()}")
    shown = f"{number:g}" if isinstance(number, float) else repr(value)
    _in_range(name, number, spec, f"{shown}{unit}")
    return int(number) if kind is int else float(number)


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} = {value!r}; must be a number")
    if isinstance(value, numbers.Integral) and abs(value) > 2**63:
        return math.inf  # beyond any range, and beyond what a float holds exactly
    return value


def _in_range(name: str, value, spec: Spec, shown: str, *, component: bool = False):
    low, high = spec.minimum, spec.maximum
    if component:  # a bound on each component's magnitude
        low = None
    bad = not math.isfinite(value)
    if low is not None:
        bad |= value < low or (spec.above_minimum and value == low)
    if high is not None:
        bad |= value > high
    if bad:
        if component:
            rule = "each component must be finite" + (
                f" and <= {high:g} in magnitude" if high else ""
            )
        else:
            rule = f"must be {spec.allowed()}" if spec.allowed() else "must be finite"
        raise ParameterError(f"{name} = {shown}; {rule}")


def validate(instance, *, prefix: str = "") -> None:
    """Check and coerce every parameter field of a frozen dataclass instance in place (called
    from its __post_init__); ParameterError names the first bad one."""
    for name, s in specs(type(instance)).items():
        value = check(prefix + name, getattr(instance, name), s)
        object.__setattr__(instance, name, value)
