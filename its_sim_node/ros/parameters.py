"""ROS 2 parameters made from the parameter Specs: descriptors and value conversions.

A descriptor carries the Spec's help, unit and allowed values as its description, its range
as `floating_point_range` / `integer_range` (rclpy refuses what is outside before ITS sees
it), its choices as `additional_constraints` and `read_only`; any ROS client (`its get`, the
interaction page, rqt) shows them.
"""

from __future__ import annotations

import sys

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.parameter import Parameter

from ..errors import ITSError
from ..physics.parameters import Spec, specs
from ..scene import parameters as scene_parameters
from ..scene.options import RunOptions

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


class ParameterBridge:
    """A node's ROS parameters as the session's: every parameter of the running scene and the
    run options declared with its descriptor, a change through ROS handed to `apply(values)`
    (which raises ITSError to refuse it, with the reason), the values shown again when the
    session changed them itself."""

    def __init__(self, node, apply):
        self.node, self.apply = node, apply
        self._syncing = False  # the node itself is setting parameters: accept as they are
        self._declared: list[str] = []
        self.declare()
        node.add_on_set_parameters_callback(self._on_set)

    def _entries(self):
        session = self.node.session
        return scene_parameters.entries(session.sim, session.options)

    def declare(self) -> None:
        """Declare every parameter of the running scene (again after a scene load: the run
        options stay, the scene's own are replaced)."""
        options = set(specs(RunOptions))
        node = self.node
        for name in self._declared:
            node.undeclare_parameter(name)
        self._declared = []
        for entry in self._entries():
            if node.has_parameter(entry.name):
                continue
            node.declare_parameter(entry.name, ros_value(entry.value), descriptor(entry.spec))
            if entry.name not in options:
                self._declared.append(entry.name)

    def show_values(self) -> None:
        """Make the declared parameters show the session's values again (after a reset)."""
        self._syncing = True
        try:
            self.node.set_parameters(
                [Parameter(e.name, value=ros_value(e.value)) for e in self._entries()]
            )
        finally:
            self._syncing = False

    def _on_set(self, parameters):
        if self._syncing:
            return SetParametersResult(successful=True)
        try:
            self.apply({p.name: plain(p.value) for p in parameters})
        except ITSError as error:
            self.node.get_logger().warn(f"rejected parameter change: {error}")
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)
