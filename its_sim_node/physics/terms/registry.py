"""The models a material may name, each with the term module (of this package) that computes
it: one line per model. Read by the parameter specs (model.py), the scene reader and the
viewer, none of which loads the compiled kernels."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Entry:
    """A registered model: module, the term's module in this package; stiffness_unit, the
    unit of its `bending_stiffness` (bending models); from_plate, whether a scene may give
    the plate's young_modulus, poisson_ratio and thickness instead of bending_stiffness."""

    module: str
    stiffness_unit: str = ""
    from_plate: bool = False


MEMBRANES = {
    "spring": Entry("edge_springs"),
    "discrete_shells": Entry("discrete_shells_membrane"),
    "stvk": Entry("stvk"),
}
BENDINGS = {
    "spring": Entry("bending_springs", stiffness_unit="N/m"),
    "discrete_shells": Entry("hinges", stiffness_unit="N m", from_plate=True),
    "shape_operator": Entry("shape_operator", stiffness_unit="N m", from_plate=True),
}
DEFAULT_MEMBRANE = "spring"
DEFAULT_BENDING = "discrete_shells"
PLATE_BENDING = "shape_operator"  # of a material a scene gives by its plate's constants
