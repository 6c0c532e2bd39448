"""Meshes of the thesis's shapes, sizes in metres and a resolution in vertices.

sheet (Figs. 10, 15), open cylinder (Figs. 13, 14, 16), v-beam (Figs. 11, 17), hollow
half-sphere and half-torus (Fig. 9), and the Scordelis-Lo roof's cylindrical panel. Each
returns a validated `Mesh`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .mesh import Mesh, MeshError, validate

DIAGONALS = ("right", "left", "alternate", "mirror")
MAX_SIDE = 500
MAX_VERTICES = MAX_SIDE * MAX_SIDE  # the largest mesh a generator makes


def _grid_triangles(rows: int, columns: int, diagonal: str) -> np.ndarray:
    """Two triangles per quad of a rows x columns vertex grid (vertex i*columns + j).

    right: every quad split from (i, j) to (i+1, j+1); left: from (i, j+1) to (i+1, j);
    alternate: the two in a checkerboard (mirror-symmetric about both centre lines);
    mirror: left in the left half, right in the right half (symmetric about the middle column).
    """
    if diagonal not in DIAGONALS:
        raise MeshError(f"diagonal {diagonal!r} unknown; allowed: {', '.join(DIAGONALS)}")
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(columns - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    v00, v01 = i * columns + j, i * columns + j + 1
    v10, v11 = v00 + columns, v01 + columns
    if diagonal == "right":
        use_right = np.ones_like(i, bool)
    elif diagonal == "left":
        use_right = np.zeros_like(i, bool)
    elif diagonal == "alternate":
        use_right = (i + j) % 2 == 0
    else:
        use_right = 2 * j + 1 >= columns - 1
    right = np.stack([np.column_stack([v00, v01, v11]), np.column_stack([v00, v11, v10])], 1)
    left = np.stack([np.column_stack([v00, v01, v10]), np.column_stack([v01, v11, v10])], 1)
    return np.where(use_right[:, None, None], right, left).reshape(-1, 3)


def _staggered_rings(rings: int, per_ring: int) -> np.ndarray:
    """Triangles between consecutive closed rings of `per_ring` vertices (vertex ring*per_ring
    + m), odd rings turned half a step forward."""
    triangles = []
    for ring in range(rings - 1):
        a = ring * per_ring + np.arange(per_ring)
        a1 = ring * per_ring + (np.arange(per_ring) + 1) % per_ring
        b, b1 = a + per_ring, a1 + per_ring
        if ring % 2 == 0:  # the next ring is shifted forward by half a step
            triangles += [np.column_stack([a, a1, b]), np.column_stack([b, a1, b1])]
        else:
            triangles += [np.column_stack([a, b1, b]), np.column_stack([a, a1, b1])]
    return np.concatenate(triangles)


def _checked(mesh: Mesh) -> Mesh:
    validate(mesh)
    return mesh


def _at_least(name: str, value: int, minimum: int) -> int:
    whole = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not whole or not math.isfinite(value) or int(value) != value or value < minimum:
        raise MeshError(f"{name} = {value!r}; must be an integer >= {minimum}")
    return int(value)


def _not_too_many(count: int, what: str) -> None:
    """Refuse a mesh of more than MAX_VERTICES before any array of its size is made."""
    if count > MAX_VERTICES:
        raise MeshError(
            f"{what} makes {count:,} vertices; at most {MAX_VERTICES:,} (a {MAX_SIDE} x "
            f"{MAX_SIDE} sheet): larger meshes take minutes to build and cannot run interactively"
        )


def _positive(name: str, value: float) -> float:
    if not np.isfinite(value) or value <= 0:
        raise MeshError(f"{name} = {value} m; must be a positive length")
    return float(value)


def sheet(
    width: float = 1.0,
    height: float = 1.0,
    *,
    columns: int = 11,
    rows: int | None = None,
    diagonal: str = "right",
) -> Mesh:
    """A flat rectangular sheet in the z = 0 plane.

    Vertex i*columns + j rests at (j*width/(columns-1), i*height/(rows-1), 0) [m].
    """
    columns = _at_least("columns", columns, 2)
    rows = _at_least("rows", columns if rows is None else rows, 2)
    _not_too_many(rows * columns, f"a sheet of {columns} x {rows}")
    width, height = _positive("width", width), _positive("height", height)
    y, x = np.meshgrid(np.linspace(0, height, rows), np.linspace(0, width, columns), indexing="ij")
    positions = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    return _checked(
        Mesh(
            positions,
            _grid_triangles(rows, columns, diagonal),
            source=f"sheet(width={width}, height={height}, columns={columns}, "
            f"rows={rows}, diagonal={diagonal})",
        )
    )


def cylinder(
    radius: float = 0.5, length: float = 1.0, *, around: int = 16, along: int | None = None
) -> Mesh:
    """An open (hollow, no caps) cylinder with its axis along x from x = 0 to x = length.

    Alternate rings are turned by half a step, so with the default `along` (ring spacing
    sqrt(3)/2 of the arc step) the triangles are nearly equilateral.
    """
    radius, length = _positive("radius", radius), _positive("length", length)
    around = _at_least("around", around, 3)
    if along is None:
        step = 2 * np.pi * radius / around
        along = max(2, int(round(length / (step * np.sqrt(3) / 2))) + 1)
    along = _at_least("along", along, 2)
    _not_too_many(along * around, f"a cylinder of {around} around x {along} along")
    k, m = np.meshgrid(np.arange(along), np.arange(around), indexing="ij")
    phi = (m + 0.5 * (k % 2)) * (2 * np.pi / around)
    positions = np.column_stack(
        [
            (k * length / (along - 1)).ravel(),
            (radius * np.cos(phi)).ravel(),
            (radius * np.sin(phi)).ravel(),
        ]
    )
    triangles = _staggered_rings(along, around)
    return _checked(
        Mesh(
            positions,
            triangles,
            source=f"cylinder(radius={radius}, length={length}, around={around}, along={along})",
        )
    )


def v_beam(
    width: float = 0.4,
    length: float = 1.0,
    *,
    angle: float = 90.0,
    across: int = 9,
    along: int = 21,
    diagonal: str = "right",
) -> Mesh:
    """A v-shaped beam: two flat strips meeting at a crease along the x axis.

    width: the unfolded width across both strips [m]; angle: the opening angle between the
    strips [deg], 180 is flat; across: vertices across the width (odd, the crease in the
    middle); the V opens toward +z. diagonal="mirror" makes the triangulation mirror-symmetric
    about the crease (the thesis's Fig. 17 compares the two).
    """
    width, length = _positive("width", width), _positive("length", length)
    across, along = _at_least("across", across, 3), _at_least("along", along, 2)
    _not_too_many(across * along, f"a v-beam of {across} across x {along} along")
    if across % 2 == 0:
        raise MeshError(f"across = {across}; must be odd so that the crease is a vertex column")
    if not 0 < angle <= 180:
        raise MeshError(f"angle = {angle} deg; must be in (0, 180]")
    half = np.radians(angle) / 2
    s = np.linspace(-width / 2, width / 2, across)  # signed distance from the crease, unfolded
    y = s * np.sin(half)
    z = np.abs(s) * np.cos(half)
    i, j = np.meshgrid(np.arange(along), np.arange(across), indexing="ij")
    positions = np.column_stack([(i * length / (along - 1)).ravel(), y[j].ravel(), z[j].ravel()])
    return _checked(
        Mesh(
            positions,
            _grid_triangles(along, across, diagonal),
            source=f"v_beam(width={width}, length={length}, angle={angle}, "
            f"across={across}, along={along}, diagonal={diagonal})",
        )
    )


def _zip_rings(a: np.ndarray, a_angle: np.ndarray, b: np.ndarray, b_angle: np.ndarray):
    """Triangles joining two closed rings of vertices ordered by increasing angle [rad]."""
    triangles, i, j, na, nb = [], 0, 0, len(a), len(b)
    while i < na or j < nb:
        next_a = a_angle[(i + 1) % na] + 2 * np.pi * ((i + 1) // na)
        next_b = b_angle[(j + 1) % nb] + 2 * np.pi * ((j + 1) // nb)
        if j >= nb or (i < na and next_a <= next_b):
            triangles.append((a[i % na], a[(i + 1) % na], b[j % nb]))
            i += 1
        else:
            triangles.append((a[i % na], b[(j + 1) % nb], b[j % nb]))
            j += 1
    return triangles


def half_sphere(radius: float = 0.5, *, rings: int = 8) -> Mesh:
    """A hollow half-sphere (dome), pole at (0, 0, radius), open at the equator z = 0.

    Ring k (1..rings) at polar angle k/rings * 90 deg carries 6k vertices: nearly equal
    triangles everywhere, no pole singularity beyond the single pole vertex.
    """
    radius = _positive("radius", radius)
    rings = _at_least("rings", rings, 1)
    _not_too_many(1 + 3 * rings * (rings + 1), f"a half-sphere of {rings} rings")
    positions = [(0.0, 0.0, radius)]
    triangles = []
    previous, previous_angle = np.array([0]), np.array([0.0])
    for k in range(1, rings + 1):
        theta = k / rings * np.pi / 2
        count = 6 * k
        phi = (np.arange(count) + 0.5 * (k % 2)) * 2 * np.pi / count
        ids = len(positions) + np.arange(count)
        positions += list(
            zip(
                radius * np.sin(theta) * np.cos(phi),
                radius * np.sin(theta) * np.sin(phi),
                np.full(count, radius * np.cos(theta)),
            )
        )
        if k == 1:
            triangles += [(0, ids[m], ids[(m + 1) % count]) for m in range(count)]
        else:
            triangles += _zip_rings(previous, previous_angle, ids, phi)
        previous, previous_angle = ids, phi
    return _checked(
        Mesh(
            np.array(positions),
            np.array(triangles, np.int64),
            source=f"half_sphere(radius={radius}, rings={rings})",
        )
    )


def half_torus(
    major_radius: float = 0.5,
    minor_radius: float = 0.15,
    *,
    around_major: int = 17,
    around_minor: int = 12,
) -> Mesh:
    """Half a torus: the tube swept over 180 deg, an arch in the x-z plane, open at both ends.

    The tube centre runs from (major_radius, 0, 0) over (0, 0, major_radius) to
    (-major_radius, 0, 0); around_major rings of around_minor vertices.
    """
    R, r = _positive("major_radius", major_radius), _positive("minor_radius", minor_radius)
    if r >= R:
        raise MeshError(f"minor_radius = {r} m must be smaller than major_radius = {R} m")
    nu, nv = _at_least("around_major", around_major, 2), _at_least("around_minor", around_minor, 3)
    _not_too_many(nu * nv, f"a half-torus of {nu} x {nv}")
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    phi = i / (nu - 1) * np.pi
    psi = (j + 0.5 * (i % 2)) * 2 * np.pi / nv
    rho = R + r * np.cos(psi)
    positions = np.column_stack(
        [(rho * np.cos(phi)).ravel(), (r * np.sin(psi)).ravel(), (rho * np.sin(phi)).ravel()]
    )
    triangles = _staggered_rings(nu, nv)
    return _checked(
        Mesh(
            positions,
            triangles,
            source=f"half_torus(major_radius={R}, minor_radius={r}, "
            f"around_major={nu}, around_minor={nv})",
        )
    )


def cylindrical_panel(
    radius: float = 25.0,
    length: float = 50.0,
    angle: float = 80.0,
    *,
    along: int = 17,
    across: int = 17,
    diagonal: str = "alternate",
) -> Mesh:
    """A cylindrical roof panel (the Scordelis-Lo roof's shape by default): axis along x from
    x = 0 to x = length, an arc of `angle` degrees about the top, z up.

    Vertex i*along + j rests at (j*length/(along-1), radius sin(phi_i), radius cos(phi_i)) with
    phi_i from -angle/2 to angle/2 [m]; the quads split as `diagonal` says (see sheet)."""
    radius, length = _positive("radius", radius), _positive("length", length)
    if not np.isfinite(angle) or not 0.0 < angle < 360.0:
        raise MeshError(f"angle = {angle} degrees; must be > 0 and < 360")
    along = _at_least("along", along, 2)
    across = _at_least("across", across, 2)
    _not_too_many(along * across, f"a panel of {along} along x {across} across")
    half = math.radians(angle) / 2
    phi, x = np.meshgrid(
        np.linspace(-half, half, across), np.linspace(0, length, along), indexing="ij"
    )
    positions = np.column_stack(
        [x.ravel(), radius * np.sin(phi).ravel(), radius * np.cos(phi).ravel()]
    )
    return _checked(
        Mesh(
            positions,
            _grid_triangles(across, along, diagonal),
            source=f"cylindrical_panel(radius={radius}, length={length}, angle={angle}, "
            f"along={along}, across={across}, diagonal={diagonal})",
        )
    )


GENERATORS = {
    "sheet": sheet,
    "cylinder": cylinder,
    "cylindrical_panel": cylindrical_panel,
    "v_beam": v_beam,
    "half_sphere": half_sphere,
    "half_torus": half_torus,
}
