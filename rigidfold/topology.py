"""Combinatorics of polygon meshes on plain integer arrays.

Conventions
-----------
Faces are rows of vertex indices, counter-clockwise seen from the front. Polygon meshes
are stored *padded*: an ``(F, K)`` int array whose row ``f`` lists the face's vertices
followed by ``-1`` up to ``K``. Triangle meshes are the case ``K = 3`` with no padding.

A *half-edge* ``h`` of face ``f`` runs from corner ``i`` to corner ``i + 1`` (cyclically);
a *corner* is a (face, position) slot, and the corner of half-edge ``h`` is its origin.
Half-edges and corners share one numbering: ``h`` is the index of the corner it starts
at in the flattened, unpadded list of corners (row-major).

Everything here is vectorised with numpy/scipy; loops run only over ``log`` rounds of
pointer jumping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from .errors import InputError

__all__ = [
    "HalfEdges",
    "half_edges",
    "edge_topology",
    "corner_groups",
    "order_successors",
    "boundary_loops",
    "vertex_rings",
]

IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class HalfEdges:
    """Half-edge arrays of a polygon mesh (all of length H, the number of corners).

    Attributes
    ----------
    face, corner : (H,) int
        Face of each half-edge and its position in the face row.
    origin, target : (H,) int
        Vertex the half-edge starts at and ends at.
    next, prev : (H,) int
        Following / preceding half-edge in the same face.
    twin : (H,) int
        The opposite half-edge in the neighbouring face, ``-1`` on the boundary.
    edge : (H,) int
        Undirected edge index of each half-edge (into ``edges_vertices``).
    edges_vertices : (E, 2) int
        Each undirected edge, oriented like its first half-edge.
    edges_halfedges : (E, 2) int
        The edge's half-edges: ``[:, 0]`` runs along ``edges_vertices``, ``[:, 1]`` is
        its twin or ``-1`` on the boundary.
    """

    face: IntArray
    corner: IntArray
    origin: IntArray
    target: IntArray
    next: IntArray
    prev: IntArray
    twin: IntArray
    edge: IntArray
    edges_vertices: IntArray
    edges_halfedges: IntArray

    @property
    def count(self) -> int:
        return int(self.origin.shape[0])


def _face_degrees(faces: IntArray) -> IntArray:
    return (faces >= 0).sum(axis=1).astype(np.int64)


def half_edges(faces: IntArray, n_vertices: int, *, name: str = "faces_vertices") -> HalfEdges:
    """Build and validate the half-edge structure of a padded polygon mesh.

    Parameters
    ----------
    faces : (F, K) int
        Padded face rows (see module docstring).
    n_vertices : int
        Number of vertices; indices must lie in ``[0, n_vertices)``.
    name : str
        Name of the face array in error messages.

    Raises
    ------
    InputError
        On an out-of-range index, a face with fewer than 3 vertices or a repeated vertex,
        an edge shared by more than two faces (non-manifold), or two faces that traverse
        a shared edge in the same direction (inconsistent orientation).
    """
    faces = np.asarray(faces, dtype=np.int64)
    if faces.size == 0:
        raise InputError(f"{name} is empty: a mesh needs at least one face")
    if faces.ndim != 2 or faces.shape[1] < 3:
        raise InputError(f"{name} must be an (F, k) array with k >= 3, got shape {faces.shape}")
    deg = _face_degrees(faces)
    # padding must be trailing
    valid = faces >= 0
    trailing = np.arange(faces.shape[1])[None, :] < deg[:, None]
    bad = np.flatnonzero((valid != trailing).any(axis=1))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] has a negative vertex index")
    bad = np.flatnonzero(deg < 3)
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] has {deg[bad[0]]} vertices, a face needs at least 3")
    over = np.argwhere(faces >= n_vertices)
    if over.size:
        f, i = over[0]
        raise InputError(
            f"{name}[{f}] refers to vertex {faces[f, i]} but there are {n_vertices} vertices"
        )
    s = np.sort(np.where(valid, faces, -1 - np.arange(faces.shape[1])[None, :]), axis=1)
    rep = np.flatnonzero((s[:, 1:] == s[:, :-1]).any(axis=1))
    if rep.size:
        raise InputError(f"{name}[{rep[0]}] repeats a vertex: {faces[rep[0], :deg[rep[0]]].tolist()}")

    F = faces.shape[0]
    face = np.repeat(np.arange(F, dtype=np.int64), deg)
    start = np.concatenate([[0], np.cumsum(deg)[:-1]]).astype(np.int64)
    corner = np.arange(face.size, dtype=np.int64) - start[face]
    origin = faces[face, corner]
    nxt_corner = (corner + 1) % deg[face]
    target = faces[face, nxt_corner]
    nxt = start[face] + nxt_corner
    prv = start[face] + (corner - 1) % deg[face]

    H = origin.size
    lo = np.minimum(origin, target)
    hi = np.maximum(origin, target)
    key = lo * np.int64(n_vertices) + hi
    order = np.argsort(key, kind="stable")
    skey = key[order]
    first = np.concatenate([[True], skey[1:] != skey[:-1]])
    edge_of_sorted = np.cumsum(first) - 1
    E = int(edge_of_sorted[-1]) + 1 if H else 0
    counts = np.bincount(edge_of_sorted, minlength=E)
    if (counts > 2).any():
        e = int(np.flatnonzero(counts > 2)[0])
        hs = order[edge_of_sorted == e]
        raise InputError(
            f"edge ({origin[hs[0]]}, {target[hs[0]]}) is shared by {counts[e]} faces "
            f"({', '.join(str(int(x)) for x in face[hs])}): the mesh is not manifold"
        )
    edge = np.empty(H, dtype=np.int64)
    edge[order] = edge_of_sorted
    firsts = order[first]
    edges_halfedges = np.full((E, 2), -1, dtype=np.int64)
    edges_halfedges[:, 0] = firsts
    second_mask = ~first
    edges_halfedges[edge_of_sorted[second_mask], 1] = order[second_mask]
    twin = np.full(H, -1, dtype=np.int64)
    paired = edges_halfedges[:, 1] >= 0
    a, b = edges_halfedges[paired, 0], edges_halfedges[paired, 1]
    same_dir = origin[a] == origin[b]
    if same_dir.any():
        k = int(np.flatnonzero(same_dir)[0])
        raise InputError(
            f"faces {face[a[k]]} and {face[b[k]]} both run along edge "
            f"({origin[a[k]]}, {target[a[k]]}) in the same direction: "
            "the faces are not consistently oriented"
        )
    twin[a] = b
    twin[b] = a
    edges_vertices = np.stack([origin[firsts], target[firsts]], axis=1)
    return HalfEdges(face, corner, origin, target, nxt, prv, twin, edge,
                     edges_vertices, edges_halfedges)


def edge_topology(faces: IntArray, n_vertices: int) -> tuple[IntArray, IntArray, IntArray]:
    """Edges of a triangle (or polygon) mesh with their faces.

    Returns
    -------
    edges_vertices : (E, 2) int
        Oriented so that ``edges_faces[e, 0]`` traverses ``u -> v`` (the face on the
        left of the edge, seen from the front).
    edges_faces : (E, 2) int
        Left and right face; ``-1`` on the boundary (always in column 1).
    faces_edges : (F, K) int
        ``faces_edges[f, i]`` joins corners ``i`` and ``i + 1`` of face ``f``; ``-1`` in
        padding.
    """
    he = half_edges(faces, n_vertices)
    eh = he.edges_halfedges
    edges_faces = np.where(eh >= 0, he.face[np.maximum(eh, 0)], -1)
    faces_edges = np.full(np.asarray(faces).shape, -1, dtype=np.int64)
    faces_edges[he.face, he.corner] = he.edge
    return he.edges_vertices, edges_faces, faces_edges


def corner_groups(n_corners: int, join_a: IntArray, join_b: IntArray) -> tuple[int, IntArray]:
    """Connected groups of corners under the given joins (union-find, vectorised).

    Used wherever a vertex is split into copies: a cut opens a mesh along edges, and a
    star tuck opens every edge at one of its ends; in both cases the corners around a
    vertex that stay joined across an edge become one vertex copy.

    Returns
    -------
    n_groups, labels : int, (n_corners,) int
    """
    join_a = np.asarray(join_a, dtype=np.int64)
    join_b = np.asarray(join_b, dtype=np.int64)
    g = sp.coo_matrix((np.ones(join_a.size, dtype=np.int8), (join_a, join_b)),
                      shape=(n_corners, n_corners))
    n, labels = connected_components(g, directed=False)
    return int(n), labels.astype(np.int64)


def order_successors(succ: IntArray) -> tuple[IntArray, IntArray]:
    """Order nodes along the chains and cycles of a successor map.

    Parameters
    ----------
    succ : (M,) int
        ``succ[i]`` is the node after ``i``, or ``-1`` at the end of a chain. Every node
        has at most one predecessor.

    Returns
    -------
    component : (M,) int
        Chain/cycle label of each node.
    position : (M,) int
        Position along its chain (from its head) or cycle (from its smallest node).
    """
    succ = np.asarray(succ, dtype=np.int64)
    M = succ.size
    if M == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    has = succ >= 0
    g = sp.coo_matrix((np.ones(int(has.sum()), np.int8), (np.flatnonzero(has), succ[has])),
                      shape=(M, M))
    ncomp, comp = connected_components(g, directed=False)
    # break every cycle just before its smallest node
    pred = np.full(M, -1, dtype=np.int64)
    pred[succ[has]] = np.flatnonzero(has)
    is_head = pred < 0
    comp_has_head = np.zeros(ncomp, dtype=bool)
    comp_has_head[comp[is_head]] = True
    start = np.full(ncomp, M, dtype=np.int64)
    np.minimum.at(start, comp, np.arange(M))
    cyc_start = start[~comp_has_head]
    s = succ.copy()
    s[pred[cyc_start]] = -1
    # list ranking: distance to the chain end by pointer jumping
    dist = (s >= 0).astype(np.int64)
    nxt = np.where(s >= 0, s, np.arange(M))
    while True:
        jumped = nxt[nxt]
        if np.array_equal(jumped, nxt):
            break
        dist = dist + dist[nxt]
        nxt = jumped
    # dist now counts hops to the end; position = length - 1 - dist
    length = np.bincount(comp, minlength=ncomp)
    position = length[comp] - 1 - dist
    return comp.astype(np.int64), position.astype(np.int64)


def boundary_loops(he: HalfEdges, n_vertices: int) -> list[IntArray]:
    """Boundary loops as ordered vertex lists, counter-clockwise seen from the front.

    Each loop follows the boundary half-edges, which keep the faces on their left; for a
    disk whose faces are CCW from the front this is the CCW outer boundary. The loop
    starts at its smallest vertex index. Loops are sorted by that start.

    Raises
    ------
    InputError
        If a vertex has two boundary half-edges leaving it (two boundary loops touch at a
        vertex: the mesh is not a manifold there).
    """
    b = np.flatnonzero(he.twin < 0)
    if b.size == 0:
        return []
    orig = he.origin[b]
    cnt = np.bincount(orig, minlength=n_vertices)
    if (cnt > 1).any():
        v = int(np.flatnonzero(cnt > 1)[0])
        raise InputError(f"vertex {v} lies on the boundary twice (a pinch point): "
                         "the mesh is not manifold there")
    local = np.full(n_vertices, -1, dtype=np.int64)
    local[orig] = np.arange(b.size)
    succ = local[he.target[b]]
    comp, pos = order_successors(succ)
    loops = []
    for c in range(int(comp.max()) + 1):
        idx = np.flatnonzero(comp == c)
        loop = orig[idx[np.argsort(pos[idx])]]
        loops.append(np.roll(loop, -int(np.argmin(loop))))
    loops.sort(key=lambda L: int(L[0]))
    return loops


def vertex_rings(he: HalfEdges, n_vertices: int) -> tuple[IntArray, IntArray, NDArray[np.bool_]]:
    """Corners around each vertex in counter-clockwise order (seen from the front).

    Returns
    -------
    ptr : (N + 1,) int
        CSR pointer: the corners of vertex ``v`` are ``ring[ptr[v]:ptr[v + 1]]``.
    ring : (H,) int
        Corner (= outgoing half-edge) indices, CCW around their vertex; around a boundary
        vertex the ring starts at the corner whose outgoing half-edge is on the boundary.
    closed : (N,) bool
        Whether the ring closes (interior vertex).

    Raises
    ------
    InputError
        If the corners around a vertex form more than one fan (a non-manifold vertex).

    Notes
    -----
    In face ``(v, a, b)`` the ring turns CCW from ``v->a`` to ``v->b``; the next face CCW
    is the one holding ``v->b``, which is the twin of ``b->v`` (the previous half-edge).
    """
    H = he.count
    succ = np.where(he.twin[he.prev] >= 0, he.twin[he.prev], -1)
    comp, pos = order_successors(succ)
    fans = np.bincount(comp)
    # every fan belongs to one vertex; a vertex with two fans is non-manifold
    fan_vertex = np.zeros(fans.size, dtype=np.int64)
    fan_vertex[comp] = he.origin
    nfan = np.bincount(fan_vertex, minlength=n_vertices)
    if (nfan > 1).any():
        v = int(np.flatnonzero(nfan > 1)[0])
        raise InputError(f"the faces around vertex {v} form {nfan[v]} separate fans: "
                         "the mesh is not manifold at that vertex")
    order = np.lexsort((pos, he.origin))
    ring = order.astype(np.int64)
    deg = np.bincount(he.origin, minlength=n_vertices)
    ptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    # closed iff the fan is a cycle: its head has a predecessor
    has_pred = np.zeros(H, dtype=bool)
    has_pred[succ[succ >= 0]] = True
    head = np.flatnonzero(pos == 0)
    closed = np.zeros(n_vertices, dtype=bool)
    closed[he.origin[head]] = has_pred[head]
    return ptr, ring, closed
