import numpy as np
import pytest

from rigidfold.errors import InputError
from rigidfold.pattern import Pattern

from conftest import grid_triangles


def test_arrays_are_read_only_and_the_type_is_frozen():
    V, F = grid_triangles(2, 2)
    p = Pattern.from_faces(V, F)
    for name in ("vertices_coords", "faces_vertices", "edges_vertices", "edges_faces",
                 "edges_assignment", "faces_role", "vertices_target"):
        with pytest.raises(ValueError):
            getattr(p, name)[...] = 0
    with pytest.raises(AttributeError):
        p.vertices_coords = V
    with pytest.raises(TypeError):
        p.meta["unit"] = "in"
    V[0, 0] = 99.0  # the pattern holds its own copy
    assert p.vertices_coords[0, 0] == 0.0


def test_from_faces_derives_edges_and_forces_boundary_letters():
    V, F = grid_triangles(3, 2)
    p = Pattern.from_faces(V, F, assignment={(0, 5): "M", (1, 0): "C"}, default_assignment="F")
    boundary = p.edges_faces[:, 1] < 0
    e05 = np.flatnonzero([set(e) == {0, 5} for e in p.edges_vertices.tolist()])[0]
    e01 = np.flatnonzero([set(e) == {0, 1} for e in p.edges_vertices.tolist()])[0]
    assert p.edges_assignment[e05] == "M"
    assert p.edges_assignment[e01] == "C"  # a cut on the boundary is kept
    others = boundary.copy()
    others[e01] = False
    assert (p.edges_assignment[others] == "B").all()
    assert (p.edges_assignment[~boundary & (np.arange(p.n_edges) != e05)] == "F").all()
    assert p.euler_characteristic == 1
    assert p.meta["unit"] == "mm"


@pytest.mark.parametrize("kwargs, match", [
    ({"assignment": {(0, 8): "M"}}, "not joined by an edge"),
    ({"assignment": {(0, 5): "X"}}, "expected one of"),
    ({"assignment": {(0, 5): "B"}}, "assigned B but has faces on both sides"),
    ({"faces_role": ["surface"] * 11 + ["lid"]}, "faces_role\\[11\\]"),
])
def test_from_faces_rejects_bad_assignments(kwargs, match):
    V, F = grid_triangles(3, 2)
    with pytest.raises(InputError, match=match):
        Pattern.from_faces(V, F, **kwargs)


def test_non_finite_coordinates_are_named():
    V, F = grid_triangles(2, 2)
    V[4, 1] = np.nan
    with pytest.raises(InputError, match=r"vertices_coords\[4\] is not finite"):
        Pattern.from_faces(V, F)


def test_with_coords_keeps_topology_and_recomputes_geometry():
    V, F = grid_triangles(3, 3)
    p = Pattern.from_faces(V, F)
    q = p.with_coords(V * 2.0)
    assert q.edges_vertices is p.edges_vertices or np.array_equal(q.edges_vertices, p.edges_vertices)
    assert np.allclose(q.edge_lengths, 2 * p.edge_lengths)
    assert np.allclose(q.face_areas, 4 * p.face_areas)


def test_two_dimensional_coordinates_get_z_zero():
    V, F = grid_triangles(2, 1)
    p = Pattern.from_faces(V[:, :2], F)
    assert p.vertices_coords.shape == (V.shape[0], 3) and (p.vertices_coords[:, 2] == 0).all()
