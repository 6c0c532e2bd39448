"""Contacts with spheres, cubes and the world bounds (thesis 4.1.3).

A vertex found inside a collider or past a bound is moved onto the surface, loses its inward
velocity and is constrained along the surface normal (one removed direction in the solver's
filter). It may slide along the surface; it is released when the force pulling it off the
surface exceeds the contact release force, or when it slides off a cube face.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .model import Bounds, Cube, Sphere


@dataclasses.dataclass(frozen=True)
class Contacts:
    """Vertices in contact: (k,) vertex, (k, 3) outward unit normal, (k,) obstacle number.

    Obstacle numbers: colliders by position in the scene's list, then 6 per world bound face
    (len(colliders) + 2 * axis + (0 lower, 1 upper)). A vertex can touch several obstacles.
    """

    vertex: np.ndarray
    normal: np.ndarray
    obstacle: np.ndarray

    @classmethod
    def empty(cls) -> "Contacts":
        return cls(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, np.int64))

    @property
    def count(self) -> int:
        return len(self.vertex)

    def select(self, keep: np.ndarray) -> "Contacts":
        return Contacts(self.vertex[keep], self.normal[keep], self.obstacle[keep])


def _sphere(x: np.ndarray, sphere: Sphere, held: np.ndarray):
    """Project onto the sphere those inside it and those held in contact (held True, they
    slide on the surface); returns (vertex, normal, point)."""
    d = x - np.asarray(sphere.center)
    dist = np.linalg.norm(d, axis=1)
    hit = (dist < sphere.radius) | held
    hit &= dist > 0.0
    index = np.flatnonzero(hit)
    normal = d[index] / dist[index, None]
    return index, normal, np.asarray(sphere.center) + sphere.radius * normal


def _cube(x: np.ndarray, cube: Cube, held: np.ndarray, previous_normal: np.ndarray):
    """Project onto the nearest face those inside the cube, and keep those held on a face
    (held True) on it while they are over the face; returns (vertex, normal, point)."""
    local = x - np.asarray(cube.center)
    depth = cube.half_size - np.abs(local)  # per axis: > 0 between that pair of faces
    inside = (depth > 0).all(axis=1)
    axis = np.where(held, np.argmax(np.abs(previous_normal), axis=1), np.argmin(depth, axis=1))
    over_face = depth >= 0
    over_face[np.arange(len(x)), axis] = True
    index = np.flatnonzero(inside | (held & over_face.all(axis=1)))
    a = axis[index]
    sign = np.where(held[index], np.sign(previous_normal[index, a]), np.sign(local[index, a]))
    sign[sign == 0] = 1.0
    normal = np.zeros((len(index), 3))
    normal[np.arange(len(index)), a] = sign
    point = x[index].copy()
    point[np.arange(len(index)), a] = np.asarray(cube.center)[a] + sign * cube.half_size
    return index, normal, point


def resolve(
    x: np.ndarray,
    v: np.ndarray,
    contacts: Contacts,
    colliders,
    bounds: Bounds | None,
    *,
    free: np.ndarray | None = None,
) -> Contacts:
    """Find contacts at x, move those vertices onto the surfaces and stop their inward motion.

    x, v: (n, 3) positions [m] and velocities [m/s], changed in place; contacts: those held
    before (kept while the vertex stays on the surface); free: (n,) bool, False for vertices
    that take no contact (fully pinned). Returns the contacts now in force.
    """
    found = ([], [], [])  # vertices, normals, obstacle numbers
    movable = np.ones(len(x), bool) if free is None else free
    # the mesh's box: a collider or bound it does not reach, holding no contact, is skipped
    # (in plain floats: a scene's idle colliders cost microseconds, not numpy calls)
    from . import kernels  # here, not above: the Contacts record is read without the step

    box = tuple(tuple(corner.tolist()) for corner in kernels.bounding_box(x))
    holding = set(contacts.obstacle.tolist())
    _on_colliders(x, contacts, colliders, movable, box, holding, found)
    if bounds is not None:
        if found[0]:  # projections onto colliders moved vertices
            box = tuple(tuple(corner.tolist()) for corner in kernels.bounding_box(x))
        _on_bounds(x, contacts, bounds, len(colliders), movable, box, holding, found)
    vertices, normals, obstacles = found
    if not vertices:
        return Contacts.empty()
    result = Contacts(
        np.concatenate(vertices).astype(np.int64),
        np.concatenate(normals),
        np.concatenate(obstacles).astype(np.int64),
    )
    inward = np.einsum("ij,ij->i", v[result.vertex], result.normal)
    stop = inward < 0
    np.subtract.at(v, result.vertex[stop], inward[stop, None] * result.normal[stop])
    return result


def _held(contacts: Contacts, number: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n,) whether each vertex held a contact with obstacle `number`, and the ones that did."""
    mine = contacts.obstacle == number
    held = np.zeros(n, bool)
    held[contacts.vertex[mine]] = True
    return held, mine


def _on_colliders(x, contacts, colliders, movable, box, holding, found) -> None:
    """Project the vertices inside an enabled collider (or holding a contact with it) onto
    its surface; append (vertices, normals, numbers) to found."""
    lower, upper = box
    n = len(x)
    for number, collider in enumerate(colliders):
        if not collider.enabled:
            continue
        reach = collider.radius if isinstance(collider, Sphere) else collider.half_size
        apart = any(
            c + reach < lo or c - reach > hi for c, lo, hi in zip(collider.center, lower, upper)
        )
        if apart and number not in holding:
            continue
        held, mine = _held(contacts, number, n)
        if isinstance(collider, Sphere):
            index, normal, point = _sphere(x, collider, held)
        else:
            previous = np.zeros((n, 3))
            previous[contacts.vertex[mine]] = contacts.normal[mine]
            index, normal, point = _cube(x, collider, held, previous)
        keep = movable[index]
        index, normal, point = index[keep], normal[keep], point[keep]
        x[index] = point
        _found(found, index, normal, number)


def _on_bounds(x, contacts, bounds, base, movable, box, holding, found) -> None:
    """Clamp the vertices outside the world box (or holding a contact with one of its six
    planes, numbered from `base`) onto it; append (vertices, normals, numbers) to found."""
    lower, upper = box
    for axis in range(3):
        for side, limit in ((0, bounds.lower[axis]), (1, bounds.upper[axis])):
            number = base + 2 * axis + side
            within = lower[axis] >= limit if side == 0 else upper[axis] <= limit
            if within and number not in holding:
                continue
            outside = x[:, axis] < limit if side == 0 else x[:, axis] > limit
            held, _ = _held(contacts, number, len(x))
            index = np.flatnonzero((outside | held) & movable)
            x[index, axis] = limit
            normal = np.zeros((len(index), 3))
            normal[:, axis] = 1.0 if side == 0 else -1.0
            _found(found, index, normal, number)


def _found(found, index, normal, number) -> None:
    found[0].append(index)
    found[1].append(normal)
    found[2].append(np.full(len(index), number))


def release(contacts: Contacts, force: np.ndarray, limit: float) -> Contacts:
    """Drop the contacts whose vertex is pulled off the surface by more than limit [N]."""
    if contacts.count == 0:
        return contacts
    pull = np.einsum("ij,ij->i", force[contacts.vertex], contacts.normal)
    return contacts.select(pull <= limit)


def penetration_depth(x: np.ndarray, colliders, bounds: Bounds | None) -> float:
    """The deepest any vertex is inside an enabled collider or past a bound [m]."""
    depth = 0.0
    for collider in colliders:
        if not collider.enabled:
            continue
        local = x - np.asarray(collider.center)
        if isinstance(collider, Sphere):
            depth = max(depth, float(np.max(collider.radius - np.linalg.norm(local, axis=1))))
        else:
            inside = np.min(collider.half_size - np.abs(local), axis=1)
            depth = max(depth, float(np.max(inside)))
    if bounds is not None:
        depth = max(
            depth,
            float(np.max(np.asarray(bounds.lower) - x)),
            float(np.max(x - np.asarray(bounds.upper))),
        )
    return max(depth, 0.0)
