import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rigidfold import topology
from rigidfold.errors import InputError
from rigidfold.geometry import polygon_normals

from conftest import grid_triangles


def fan(n: int):
    """n triangles around vertex 0 (a closed fan: vertex 0 interior)."""
    ang = 2 * np.pi * np.arange(n) / n
    V = np.vstack([[0, 0, 0], np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)])
    F = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    return V, F


@given(st.integers(1, 60), st.integers(0, 2 ** 31 - 1))
@settings(max_examples=60, deadline=None)
def test_order_successors_on_random_chains_and_cycles(n, seed):
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    cuts = np.sort(rng.choice(np.arange(1, n + 1), size=rng.integers(1, n + 1), replace=False))
    succ = np.full(n, -1)
    start = 0
    closed = rng.random(len(cuts)) < 0.5
    for k, end in enumerate(cuts):
        seg = perm[start:end]
        succ[seg[:-1]] = seg[1:]
        if closed[k]:
            succ[seg[-1]] = seg[0]
        start = end
    comp, pos = topology.order_successors(succ)
    for c in np.unique(comp):
        nodes = np.flatnonzero(comp == c)
        assert sorted(pos[nodes].tolist()) == list(range(nodes.size))
        for v in nodes:  # walking one step advances the position by one
            if succ[v] >= 0 and pos[succ[v]] != 0:
                assert pos[succ[v]] == pos[v] + 1
        head = nodes[pos[nodes] == 0][0]
        if (succ[nodes] >= 0).all():  # a cycle starts at its smallest node
            assert head == nodes.min()


def test_vertex_ring_is_ccw_and_closed_at_interior_vertex():
    V, F = fan(7)
    he = topology.half_edges(F, V.shape[0])
    ptr, ring, closed = topology.vertex_rings(he, V.shape[0])
    assert closed[0] and not closed[1:].any()
    spokes = he.target[ring[ptr[0]:ptr[1]]]
    ang = np.unwrap(np.arctan2(V[spokes, 1], V[spokes, 0]))
    assert np.all(np.diff(ang) > 0)  # counter-clockwise seen from +z


def test_boundary_loop_of_a_flat_disk_is_ccw():
    V, F = grid_triangles(4, 3)
    he = topology.half_edges(F, V.shape[0])
    (loop,) = topology.boundary_loops(he, V.shape[0])
    assert loop.size == 2 * (4 + 3)
    x, y = V[loop, 0], V[loop, 1]
    signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert signed_area == pytest.approx(4 * 3)


def test_edge_topology_orients_edges_along_their_left_face():
    V, F = grid_triangles(3, 3)
    ev, ef, fe = topology.edge_topology(F, V.shape[0])
    assert ev.shape[0] == 3 * 4 * 2 + 3 * 3  # grid edges + one diagonal per square
    for e in range(ev.shape[0]):
        f = F[ef[e, 0]]
        i = list(f).index(ev[e, 0])
        assert f[(i + 1) % 3] == ev[e, 1]
    assert (ef[:, 0] >= 0).all()
    # faces_edges agrees with faces_vertices
    for f in range(F.shape[0]):
        for i in range(3):
            assert set(ev[fe[f, i]]) == {F[f, i], F[f, (i + 1) % 3]}


def test_corner_groups_split_a_vertex_where_not_joined():
    n, lab = topology.corner_groups(5, [0, 1], [1, 2])
    assert n == 3 and lab[0] == lab[1] == lab[2] and len({lab[2], lab[3], lab[4]}) == 3


@pytest.mark.parametrize("faces, match", [
    ([[0, 1, 2], [0, 1, 3], [0, 1, 4]], "shared by 3 faces"),
    ([[0, 1, 2], [0, 1, 3]], "same direction"),
    ([[0, 1, 9]], "refers to vertex 9 but there are 5 vertices"),
    ([[0, 1, 1]], "repeats a vertex"),
])
def test_half_edges_reject_bad_meshes(faces, match):
    with pytest.raises(InputError, match=match):
        topology.half_edges(np.array(faces), 5)


def test_pinch_vertex_is_rejected():
    # two triangles touching at vertex 0 only: two fans at one vertex
    F = np.array([[0, 1, 2], [0, 3, 4]])
    he = topology.half_edges(F, 5)
    with pytest.raises(InputError, match="not manifold"):
        topology.vertex_rings(he, 5)
    with pytest.raises(InputError, match="not manifold"):
        topology.boundary_loops(he, 5)


def test_polygon_normals_area_of_regular_hexagon():
    ang = np.arange(6) * np.pi / 3
    V = np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)
    n, area = polygon_normals(V, np.array([[0, 1, 2, 3, 4, 5], [0, 1, 2, -1, -1, -1]]))
    assert area[0] == pytest.approx(3 * np.sqrt(3) / 2)  # regular hexagon, unit circumradius
    assert area[1] == pytest.approx(np.sqrt(3) / 4)     # triangle 0-1-2
    assert np.allclose(n, [[0, 0, 1], [0, 0, 1]])
