"""Triangle meshes: loading (Hoppe `.m`, OBJ, PLY), validation and the topology the forces need.

A `Mesh` is plain data: vertex positions and triangles. `load_mesh` reads a file, `validate`
rejects what the simulation cannot run on, and `Topology` derives the edges (membrane springs)
and hinges (pairs of adjacent triangles, for bending) once per mesh.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re

import numpy as np

from ..errors import MeshError

POWDER_BLUE = (176 / 255, 224 / 255, 230 / 255)
COORDINATE_LIMIT = 1e6  # [m] the largest coordinate a mesh, a drag target or a state may have


@dataclasses.dataclass(frozen=True)
class FileNames:
    """How a mesh file names its vertices and faces, so that a message can use its terms:
    vertex_ids, face_ids: the file's id of each vertex and face (in the mesh's order);
    vertex_lines, face_lines: the line each is defined on."""

    vertex_ids: tuple[int, ...]
    vertex_lines: tuple[int, ...]
    face_ids: tuple[int, ...]
    face_lines: tuple[int, ...]

    def vertex(self, index: int) -> str:
        return f"vertex {self.vertex_ids[index]} (line {self.vertex_lines[index]})"

    def face(self, index: int) -> str:
        return f"face {self.face_ids[index]} (line {self.face_lines[index]})"

    def vertices(self, indices) -> str:
        return "vertices " + ", ".join(str(self.vertex_ids[i]) for i in indices)


@dataclasses.dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    positions: (n, 3) float64 vertex positions [m]
    triangles: (m, 3) int64 vertex indices, counter-clockwise seen from the front
    color: linear RGB in [0, 1] (the thesis's powder blue unless the file gives one)
    source: where the mesh came from, for messages and recordings
    names: the file's own vertex and face ids, when it has them (a `.m` file)
    """

    positions: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float] = POWDER_BLUE
    source: str = "<array>"
    names: FileNames | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)

    def transformed(
        self, *, rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)
    ) -> "Mesh":
        """The mesh rotated by the (3, 3) matrix `rotation`, then translated [m]."""
        x = self.positions if rotation is None else self.positions @ np.asarray(rotation).T
        return dataclasses.replace(self, positions=x + np.asarray(translation, float))


def rotation_from_degrees(angles) -> np.ndarray:
    """Rotation matrix of rotations about x, then y, then z, by `angles` [deg]."""
    rx, ry, rz = np.radians(np.asarray(angles, float))
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return z @ y @ x


# ---------------------------------------------------------------------------------------------
# Loading

MESH_SUFFIXES = (".m", ".obj", ".ply")


def load_mesh(path) -> Mesh:
    """Read and validate a mesh file: Hoppe `.m`, `.obj` or `.ply` (by suffix)."""
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(
            f"{path}: unknown mesh format {suffix!r}; allowed: {', '.join(MESH_SUFFIXES)}"
        )
    try:
        text_or_none = path.read_text() if suffix == ".m" else None
    except (OSError, UnicodeDecodeError) as error:
        raise MeshError(f"{path}: cannot read: {error}") from None
    mesh = parse_hoppe(text_or_none, source=str(path)) if suffix == ".m" else _read_meshio(path)
    validate(mesh)
    return mesh


_ATTRIBUTES = re.compile(r"\{(.*)\}\s*$")
_RGB = re.compile(r"rgb=\(\s*([^)]*)\)")


def parse_hoppe(text: str, *, source: str = "<string>") -> Mesh:
    """Parse Hugues Hoppe's `.m` format.

    `Vertex id x y z {attrs}` and `Face id v1 v2 v3 {attrs}` lines define the mesh; ids are any
    positive integers in any order. `Corner` and `Edge` lines (per-corner and per-edge
    attributes) and `#` comments are accepted and carry nothing the simulation uses. A vertex
    attribute `rgb=(r g b)` colours the mesh (the mean over the vertices that have one).
    """
    reader = _HoppeReader(source)
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source}:{number}"
        attributes = ""
        match = _ATTRIBUTES.search(line)
        if match:
            attributes, line = match.group(1), line[: match.start()].strip()
        keyword, *fields = line.split()
        if keyword == "Vertex":
            reader.vertex(fields, attributes, number, where, raw)
        elif keyword == "Face":
            reader.face(fields, number, where, raw)
        elif keyword not in ("Corner", "Edge"):
            raise MeshError(
                f"{where}: unknown line type {keyword!r}; "
                "allowed: Vertex, Face, Corner, Edge, # comments"
            )
    return reader.mesh()


class _HoppeReader:
    """What the lines of a `.m` file have defined so far (parse_hoppe)."""

    def __init__(self, source: str):
        self.source = source
        self.vertex_rows: dict[int, int] = {}
        self.vertex_ids: list[int] = []
        self.vertex_lines: list[int] = []
        self.positions: list[tuple[float, float, float]] = []
        self.colors: list[tuple[float, float, float]] = []
        self.faces: list[tuple[int, int, int, int]] = []  # (line number, id1, id2, id3)
        self.face_ids: set[int] = set()

    def vertex(self, fields, attributes, number, where, raw) -> None:
        if len(fields) != 4:
            raise MeshError(f"{where}: expected 'Vertex id x y z', got {raw.strip()!r}")
        vid = _positive_id(fields[0], where, "vertex")
        if vid in self.vertex_rows:
            raise MeshError(f"{where}: vertex id {vid} defined twice")
        try:
            xyz = tuple(float(f) for f in fields[1:])
        except ValueError:
            raise MeshError(
                f"{where}: vertex {vid} coordinates are not numbers: {' '.join(fields[1:])!r}"
            ) from None
        if not np.all(np.isfinite(xyz)):
            raise MeshError(f"{where}: vertex {vid} has a non-finite coordinate {xyz}")
        self.vertex_rows[vid] = len(self.positions)
        self.vertex_ids.append(vid)
        self.vertex_lines.append(number)
        self.positions.append(xyz)
        rgb = _RGB.search(attributes)
        if rgb:
            try:
                self.colors.append(tuple(float(c) for c in rgb.group(1).split()))
            except ValueError:
                raise MeshError(
                    f"{where}: rgb attribute is not three numbers: {rgb.group(0)!r}"
                ) from None
            if len(self.colors[-1]) != 3:
                raise MeshError(f"{where}: rgb attribute needs three numbers, got {rgb.group(0)!r}")

    def face(self, fields, number, where, raw) -> None:
        if len(fields) < 1:
            raise MeshError(f"{where}: expected 'Face id v1 v2 v3', got {raw.strip()!r}")
        fid = _positive_id(fields[0], where, "face")
        if len(fields) != 4:
            raise MeshError(
                f"{where}: face {fid} has {len(fields) - 1} vertices; only triangles are allowed"
            )
        if fid in self.face_ids:
            raise MeshError(f"{where}: face id {fid} defined twice")
        self.face_ids.add(fid)
        self.faces.append((number, fid, *(_positive_id(f, where, "vertex") for f in fields[1:])))

    def mesh(self) -> Mesh:
        if not self.faces:
            raise MeshError(f"{self.source}: no Face lines; a mesh needs at least one triangle")
        triangles = np.empty((len(self.faces), 3), np.int64)
        for row, (number, _, *ids) in enumerate(self.faces):
            for column, vid in enumerate(ids):
                if vid not in self.vertex_rows:
                    raise MeshError(
                        f"{self.source}:{number}: face refers to vertex id {vid}, "
                        "which no Vertex line defines"
                    )
                triangles[row, column] = self.vertex_rows[vid]
        colors = self.colors
        color = tuple(np.clip(np.mean(colors, axis=0), 0.0, 1.0)) if colors else POWDER_BLUE
        names = FileNames(
            tuple(self.vertex_ids),
            tuple(self.vertex_lines),
            tuple(f[1] for f in self.faces),
            tuple(f[0] for f in self.faces),
        )
        return Mesh(
            np.array(self.positions, float),
            triangles,
            tuple(float(c) for c in color),
            self.source,
            names,
        )


def _positive_id(field: str, where: str, kind: str) -> int:
    try:
        value = int(field)
    except ValueError:
        raise MeshError(f"{where}: {kind} id {field!r} is not an integer") from None
    if value < 1:
        raise MeshError(f"{where}: {kind} id {value} must be a positive integer")
    return value


def _read_meshio(path: pathlib.Path) -> Mesh:
    import meshio.obj  # only needed for OBJ/PLY
    import meshio.ply

    # the format's own reader: meshio.read prints a failed read and calls sys.exit, which
    # would end a running node on a bad file
    reader = {".obj": meshio.obj.read, ".ply": meshio.ply.read}[path.suffix.lower()]
    try:
        data = reader(str(path))
    except (meshio.ReadError, OSError, EOFError, ValueError, IndexError, KeyError) as error:
        raise MeshError(f"{path}: cannot read as {path.suffix[1:].upper()}: {error}") from None
    other = sorted({block.type for block in data.cells} - {"triangle", "vertex", "line"})
    if other:
        raise MeshError(f"{path}: has {', '.join(other)} faces; only triangles are allowed")
    blocks = [block.data for block in data.cells if block.type == "triangle"]
    if not blocks:
        raise MeshError(f"{path}: contains no triangles")
    return Mesh(
        np.asarray(data.points, float)[:, :3].copy(),
        np.concatenate(blocks).astype(np.int64),
        POWDER_BLUE,
        str(path),
    )


# ---------------------------------------------------------------------------------------------
# Validation


def validate(mesh: Mesh) -> None:
    """Raise MeshError for anything the simulation cannot run on.

    Non-finite coordinates, indices out of range, degenerate (repeated vertex or zero area) and
    duplicate triangles, edges shared by more than two triangles, and vertices no triangle uses
    (they would have no mass).
    """
    named = _Namer(mesh)
    _check_arrays(mesh, named)
    _check_triangles(mesh, named)


class _Namer:
    """Vertices and faces as a mesh's messages name them: by the file's ids when it has them."""

    def __init__(self, mesh: Mesh):
        self.names, self.t = mesh.names, mesh.triangles

    def vertex(self, v) -> str:
        return self.names.vertex(int(v)) if self.names else f"vertex {int(v)}"

    def face(self, f) -> str:
        if self.names:
            return f"{self.names.face(int(f))} of {self.names.vertices(self.t[f])}"
        return f"face {int(f)} (vertices {self.t[f].tolist()})"

    def faces(self, fs) -> str:
        return ", ".join(self.face(f) for f in fs)

    def vertices(self, vs) -> str:
        return self.names.vertices(vs) if self.names else f"vertices {vs.tolist()}"


def _check_arrays(mesh: Mesh, named: _Namer) -> None:
    """The arrays' shapes, finite coordinates within COORDINATE_LIMIT, indices in range."""
    x, t, src = mesh.positions, mesh.triangles, mesh.source
    if x.ndim != 2 or x.shape[1] != 3 or len(x) == 0:
        raise MeshError(f"{src}: positions must be an (n, 3) array with n > 0, got shape {x.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise MeshError(f"{src}: triangles must be an (m, 3) array with m > 0, got shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
    if bad.size:
        raise MeshError(
            f"{src}: {named.vertex(bad[0])} has a non-finite coordinate {x[bad[0]].tolist()}"
        )
    bad = np.flatnonzero(np.abs(x).max(axis=1) > COORDINATE_LIMIT)
    if bad.size:
        raise MeshError(
            f"{src}: {named.vertex(bad[0])} lies at {x[bad[0]].tolist()}; each coordinate must "
            f"be <= {COORDINATE_LIMIT:g} m in magnitude ({bad.size} such vertices)"
        )
    bad = np.flatnonzero((t < 0).any(axis=1) | (t >= len(x)).any(axis=1))
    if bad.size:
        raise MeshError(
            f"{src}: face {bad[0]} refers to vertex {t[bad[0]].tolist()}, "
            f"allowed indices are 0..{len(x) - 1}"
        )


def _check_triangles(mesh: Mesh, named: _Namer) -> None:
    """No degenerate or duplicate triangle, no edge of more than two, no unused vertex."""
    x, t, src = mesh.positions, mesh.triangles, mesh.source
    repeated = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])
    area = triangle_areas(x, t)
    scale = max(np.ptp(x, axis=0).max(), 1e-300)
    degenerate = repeated | (area <= 1e-12 * scale * scale)
    if degenerate.any():
        f = int(np.flatnonzero(degenerate)[0])
        why = "repeats a vertex" if repeated[f] else f"has area {area[f]:.3g} m^2"
        raise MeshError(
            f"{src}: {named.face(f)} is degenerate ({why}); every triangle needs three "
            "distinct, non-collinear vertices"
        )
    keys = np.sort(t, axis=1)
    _, first, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = keys[first[counts > 1][0]]
        same = np.flatnonzero((keys == dup).all(axis=1))
        raise MeshError(
            f"{src}: {named.faces(same)} are the same triangle; duplicate triangles are not allowed"
        )
    edges, edge_faces = _edge_faces(t)
    counts = np.bincount(edge_faces[0], minlength=len(edges))
    if (counts > 2).any():
        e = int(np.flatnonzero(counts > 2)[0])
        shared = edge_faces[1][edge_faces[0] == e]
        raise MeshError(
            f"{src}: the edge between {named.vertices(edges[e])} is shared by "
            f"{named.faces(shared)}; a manifold mesh has at most two faces per edge"
        )
    unused = np.setdiff1d(np.arange(len(x)), t.ravel())
    if unused.size:
        raise MeshError(
            f"{src}: {named.vertex(unused[0])} belongs to no triangle "
            f"({unused.size} such vertices); remove unused vertices"
        )


def triangle_areas(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(m,) triangle areas [m^2]."""
    return 0.5 * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1)


def _edge_faces(t: np.ndarray):
    """Unique edges (lower index first) and, for every triangle side, (edge id, face id)."""
    sides = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    sides.sort(axis=1)
    edges, inverse = np.unique(sides, axis=0, return_inverse=True)
    faces = np.tile(np.arange(len(t)), 3)
    return edges, (inverse.ravel(), faces)


# ---------------------------------------------------------------------------------------------
# Topology


@dataclasses.dataclass(frozen=True)
class Topology:
    """What the forces need from a mesh's connectivity, derived once.

    edges: (e, 2) unique edges, lower index first (membrane springs)
    hinges: (h, 4) per interior edge [i, j, a, b]: the edge (i, j), the vertex a opposite it
        in one triangle and b in the other (bending across the edge)
    """

    edges: np.ndarray
    hinges: np.ndarray

    @classmethod
    def of(cls, mesh: Mesh) -> "Topology":
        t = mesh.triangles
        edges, (edge_of_side, face_of_side) = _edge_faces(t)
        corner = np.concatenate([t[:, 2], t[:, 0], t[:, 1]])  # the vertex opposite each side
        order = np.argsort(edge_of_side, kind="stable")
        e_sorted = edge_of_side[order]
        pair = np.flatnonzero(e_sorted[1:] == e_sorted[:-1])  # sides sharing an edge
        first, second = order[pair], order[pair + 1]
        hinge_edges = edges[edge_of_side[first]]
        hinges = np.column_stack([hinge_edges, corner[first], corner[second]])
        return cls(frozen(edges.astype(np.int64)), frozen(hinges.astype(np.int64)))

    @property
    def edge_count(self) -> int:
        return len(self.edges)

    @property
    def hinge_count(self) -> int:
        return len(self.hinges)


def frozen(a) -> np.ndarray:
    """A read-only copy of a (static model data)."""
    a = np.array(a)
    a.flags.writeable = False
    return a
