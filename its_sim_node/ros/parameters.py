"""ROS 2 parameters made from the parameter Specs: descriptors and value conversions.

A descriptor carries the Spec's help, unit and allowed values as its description, its range
as `floating_point_range` / `integer_range` (rclpy refuses what is outside before ITS sees
it), its choices as `additional_constraints` and `read_only`; any ROS client (`its get`, the
interaction page, rqt) shows them.
"""

from __future__ import annotations

import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..physics.parameters import Spec

_BIG = sys.float_info.max
_INT_LIMIT = 2**63 - 1


def descriptor(spec: Spec) -> ParameterDescriptor:
    d = ParameterDescriptor(description=spec.described(), read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    elif spec.kind is float:
        low = -_BIG if spec.minimum is None else spec.minimum
        high = _BIG if spec.maximum is None else spec.maximum
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
        if spec.above_minimum:
            d.additional_constraints = f"> {spec.minimum:g}"
    elif spec.kind is int:
        low = -_INT_LIMIT if spec.minimum is None else int(spec.minimum)
        high = _INT_LIMIT if spec.maximum is None else int(spec.maximum)
        d.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    elif spec.kind is tuple and spec.maximum is not None:
        d.additional_constraints = f"three numbers, each of magnitude <= {spec.maximum:g}"
    return d


def ros_value(value):
    """A core value as rclpy declares it (vectors as lists of floats)."""
    return [float(c) for c in value] if isinstance(value, tuple) else value


def plain(value):
    """A received parameter value as plain Python (arrays as lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return list(value)
    return value
