"""Mesh input: Hoppe .m files as real ones are written, OBJ/PLY through meshio, the
generators, and a clear error for every kind of bad mesh."""

import numpy as np
import pytest

from its_sim_node.physics import generators
from its_sim_node.physics.mesh import (
    POWDER_BLUE,
    Mesh,
    MeshError,
    Topology,
    load_mesh,
    parse_hoppe,
    validate,
)

REAL_M = """\
# A two-triangle patch written like Hoppe's tools write them
# ids have gaps and are not sorted
Vertex 10  0 0 0 {rgb=(1 0 0) normal=(0 0 1)}
Vertex 3   1 0 0 {rgb=(0 0 1)}
Vertex 7   1 1 0
Vertex 42  0 1 0   # trailing comment
Face 5  10 3 7 {matid=1}
Face 2  10 7 42
Corner 10 5 {wid=1}
Edge 10 7 {sharp}
"""


def test_hoppe_file_with_comments_gaps_and_attributes_loads():
    mesh = parse_hoppe(REAL_M)
    assert mesh.vertex_count == 4 and mesh.triangle_count == 2
    np.testing.assert_array_equal(mesh.positions[3], [0, 1, 0])
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3]])
    assert mesh.color == pytest.approx((0.5, 0.0, 0.5))  # mean of the vertex rgb attributes


def test_hoppe_file_without_rgb_is_powder_blue(tmp_path):
    path = tmp_path / "plain.m"
    path.write_text("Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 3\n")
    assert load_mesh(path).color == POWDER_BLUE


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 9\n",
            r":4: face refers to vertex id 9",
        ),
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nVertex 4 1 1 0\nFace 1 1 2 4 3\n",
            r":5: face 1 has 4 vertices; only triangles",
        ),
        (
            "Vertex 1 0 nan 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 3\n",
            r":1: vertex 1 has a non-finite coordinate",
        ),
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 2 0 0\nFace 1 1 2 3\n",
            r"face 1 \(line 4\) of vertices 1, 2, 3 is degenerate \(has area 0",
        ),
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nFace 1 1 2 3\nFace 2 3 2 1\n",
            r"face 1 \(line 4\) of vertices 1, 2, 3, face 2 \(line 5\) of vertices 3, 2, 1 "
            "are the same",
        ),
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nVertex 4 0 -1 0\nVertex 5 0 0 1\n"
            "Face 1 1 2 3\nFace 2 1 2 4\nFace 3 1 2 5\n",
            r"the edge between vertices 1, 2 is shared by face 1 \(line 6\)",
        ),
        ("Vertex 1 0 0 0\nVertex 1 1 0 0\n", r":2: vertex id 1 defined twice"),
        ("Vertex 0 0 0 0\n", r":1: vertex id 0 must be a positive integer"),
        ("Vertex 1 0 0\n", r":1: expected 'Vertex id x y z'"),
        (
            "Vertex 1 0 0 0\nVertex 2 1 0 0\nVertex 3 0 1 0\nVertex 4 5 5 5\nFace 1 1 2 3\n",
            r"vertex 4 \(line 4\) belongs to no triangle",
        ),
        ("Vertex 1 0 0 0\nPolygon 1 2 3\n", r":2: unknown line type 'Polygon'"),
        ("# only a comment\n", r"no Face lines"),
    ],
)
def test_malformed_hoppe_file_raises_one_clear_error(text, expected):
    """In the file's terms: its line numbers and its own vertex and face ids."""
    with pytest.raises(MeshError, match=expected):
        validate(parse_hoppe(text, source="bad.m"))


def test_obj_and_ply_load_through_meshio(tmp_path):
    obj = tmp_path / "quad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    ply = tmp_path / "quad.ply"
    ply.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"
    )
    for path in (obj, ply):
        mesh = load_mesh(path)
        assert mesh.vertex_count == 4 and mesh.triangle_count == 2
        np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3]])


def test_obj_with_quads_is_rejected(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    with pytest.raises(MeshError, match="quad faces; only triangles"):
        load_mesh(path)


def test_unknown_suffix_and_missing_file_are_clear(tmp_path):
    with pytest.raises(MeshError, match=r"unknown mesh format '.stl'; allowed: .m, .obj, .ply"):
        load_mesh(tmp_path / "x.stl")
    with pytest.raises(MeshError, match="cannot read"):
        load_mesh(tmp_path / "missing.m")


@pytest.mark.parametrize(
    "name, euler",
    [("sheet", 1), ("cylinder", 0), ("v_beam", 1), ("half_sphere", 1), ("half_torus", 0)],
)
def test_generated_shapes_are_valid_open_surfaces(name, euler):
    mesh = generators.GENERATORS[name]()
    topology = Topology.of(mesh)
    assert mesh.vertex_count - topology.edge_count + mesh.triangle_count == euler
    # every interior edge is a hinge; boundary edges are not
    sides = np.sort(
        np.concatenate(
            [mesh.triangles[:, [0, 1]], mesh.triangles[:, [1, 2]], mesh.triangles[:, [2, 0]]]
        ),
        axis=1,
    )
    _, counts = np.unique(sides, axis=0, return_counts=True)
    assert topology.hinge_count == np.sum(counts == 2)


def test_generator_sizes_are_in_metres():
    sheet = generators.sheet(2.0, 1.0, columns=5, rows=3)
    np.testing.assert_allclose(np.ptp(sheet.positions, axis=0), [2.0, 1.0, 0.0])
    np.testing.assert_allclose(sheet.positions[1 * 5 + 2], [1.0, 0.5, 0.0])
    cylinder = generators.cylinder(0.3, 2.0, around=12)
    np.testing.assert_allclose(np.linalg.norm(cylinder.positions[:, 1:], axis=1), 0.3)
    assert np.ptp(cylinder.positions[:, 0]) == pytest.approx(2.0)
    dome = generators.half_sphere(0.4, rings=5)
    np.testing.assert_allclose(np.linalg.norm(dome.positions, axis=1), 0.4)
    assert dome.positions[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    torus = generators.half_torus(0.5, 0.1)
    tube_centre = (
        torus.positions[:, [0, 2]]
        / np.linalg.norm(torus.positions[:, [0, 2]], axis=1)[:, None]
        * 0.5
    )
    np.testing.assert_allclose(
        np.linalg.norm(torus.positions - np.insert(tube_centre, 1, 0, axis=1), axis=1), 0.1
    )


def test_mirror_triangulation_of_v_beam_is_symmetric():
    beam = generators.v_beam(across=7, along=5, diagonal="mirror")
    mirrored = beam.positions * [1, -1, 1]
    # map each vertex to its mirror image and compare the triangle sets
    lookup = {tuple(np.round(p, 9)): i for i, p in enumerate(beam.positions)}
    image = np.array([lookup[tuple(np.round(p, 9))] for p in mirrored])
    original = {tuple(sorted(t)) for t in beam.triangles.tolist()}
    assert {tuple(sorted(image[t])) for t in beam.triangles} == original


@pytest.mark.parametrize(
    "call, expected",
    [
        (lambda: generators.sheet(columns=1), "columns = 1; must be an integer >= 2"),
        (lambda: generators.sheet(-1.0), "width = -1.0 m; must be a positive length"),
        (lambda: generators.v_beam(across=6), "across = 6; must be odd"),
        (lambda: generators.half_torus(0.1, 0.2), "minor_radius = 0.2 m must be smaller"),
        (lambda: generators.sheet(diagonal="up"), "diagonal 'up' unknown; allowed"),
    ],
)
def test_bad_generator_arguments_are_named(call, expected):
    with pytest.raises(MeshError, match=expected):
        call()


def test_validate_rejects_bad_arrays():
    with pytest.raises(MeshError, match="refers to vertex"):
        validate(Mesh(np.zeros((3, 3)), np.array([[0, 1, 5]])))
    with pytest.raises(MeshError, match="non-finite"):
        validate(Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, np.inf, 0]]), np.array([[0, 1, 2]])))
