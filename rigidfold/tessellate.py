"""Resch-type tessellation of a polyhedral surface (METHOD.md §2; Tachi 2013, §"Generator").

The generator has two layers, so that tuck variants are new functions rather than forks:

1. :func:`tuck_topology` decides, from the surface alone, where the sheet opens: the
   two-colouring (or digons), which end of every edge is split, the vertex *copies*, the
   *gaps* that open at split ends, and which vertices get a pivot. It is shared by all
   tuck types.
2. A tuck function (:func:`star_tuck`, registered in :data:`TUCKS`) fills every gap with
   triangles and says how they are assigned.

:func:`tessellate` runs both, places the initial 3D estimate (shrunk faces, pivots behind
the surface) and returns a :class:`~rigidfold.pattern.Pattern`.

Construction (METHOD.md §2.1–2.3)
---------------------------------
- **Colouring.** Faces are coloured red/blue so that edge-adjacent faces differ (the dual
  graph is bipartite, i.e. every interior vertex has even degree). When that fails, when
  an interior vertex has degree < 6, or on request, every face is red and a blue *digon*
  (a two-sided, zero-area face) is put between every pair of edge-adjacent faces.
- **Split rule.** Every interior edge slot (a pair of opposite half-edges ``h: u -> w`` in
  face X, ``t: w -> u`` in face Y) is split at exactly one end and stays joined at the
  other: it is split at ``u`` when X (the face on the left, looking from ``u`` along the
  edge) is red, else at ``w``. Corners joined across a non-split end form one *copy*.
- **Gap.** A slot split at ``s`` opens the gap triangle ``(far, s_X, s_Y)``: ``far`` is the
  copy of the other end that both faces still share. The star tuck fills it with the two
  triangles ``(p_s, first, far)`` and ``(p_s, far, second)``, where ``second`` is the red
  face's copy of ``s``, ``first`` the other one, and ``p_s`` the pivot of ``s``. Around an
  interior vertex of degree 2n this gives n copies, one pivot and 2n star triangles.
  A digon collapses to the segment (u_B, w_A) between the stars of its two ends.
- **Boundary vertices** (decision, not in the paper): their interior edges follow the same
  rule, so their copies form an open chain ``u_1, w_1, u_2, ..., u_k`` and the star is an
  open fan of 2(k − 1) triangles from the pivot; the fan's two end radials are boundary
  edges of the sheet. A boundary vertex with no split edge gets no pivot.
- **Depth.** ``d = depth_factor * l * cot(pi / n)``, ``l`` the mean length of the edges at
  the vertex, n = degree / 2 (two-colouring) or degree (digons) inside. At a boundary
  vertex with k faces spanning the corner angle Θ, n is the value a regular tiling with
  that corner angle would have inside: ``n = k pi / Θ`` (two-colouring) or ``2 k pi / Θ``
  (digons); n is clamped to >= 3. The pivot lies at ``v - d * normal(v)`` (area-weighted
  vertex normal; behind the front). With ``l`` the regular edge length and scale 1 this
  makes each star triangle right-angled at its copy, so the regular tilings are exactly
  developable (the required test).
- **Shrink.** Each surface face is scaled about its vertex centroid by ``scale``; a copy
  shared by several faces is placed at the mean of their scaled corners (the initial
  estimate only). Copies are also the fitting targets (``vertices_target``); pivots have
  none.
- **Mountain/valley** from the corrugation with the surface in front (derived in the
  module tests from the 3D estimate's fold-angle signs): every surface-polygon side that
  meets a tuck is a mountain (the tuck hangs behind it); in each star the radial to a gap's
  far copy is a valley (the gap's two triangles fold front to front) and the radial to a
  copy is a mountain (consecutive gaps fold back to back); a digon segment is a mountain
  (the two stars meet back to back). Triangulation diagonals of polygons are ``J``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
from numpy.typing import NDArray
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import geometry, topology
from .errors import InputError
from .pattern import Pattern

if TYPE_CHECKING:
    from .mesh import Surface

__all__ = ["TuckTopology", "TuckGeometry", "tuck_topology", "star_tuck", "tessellate", "TUCKS"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TuckTopology:
    """Where the sheet opens: colouring, copies, gaps and pivots (shared by all tucks).

    Attributes
    ----------
    digons : bool
        Whether digons were inserted (all faces red).
    faces_red : (F,) bool
        Colour of each input face.
    corners_copy : (H,) int
        Copy index of each input corner (half-edge numbering of ``surface.halfedges``).
    copies_vertex : (C,) int
        Input vertex of each copy.
    gaps_vertex : (G,) int
        Input vertex at which each gap opens (the split end).
    gaps_first, gaps_far, gaps_second : (G,) int
        Copies spanning the gap: ``second`` belongs to the red face of the slot, ``first``
        to the other face (or digon), ``far`` is shared at the joined end.
    gaps_digon : (G,) bool
        The ``first``–``far`` side is a collapsed digon segment (else a polygon side).
    pivots_vertex : (P,) int
        Input vertex of each pivot (vertices with at least one gap), ascending.
    vertices_n : (N,) float
        The n of each input vertex used for the pivot depth.
    """

    digons: bool
    faces_red: NDArray[np.bool_]
    corners_copy: IntArray
    copies_vertex: IntArray
    gaps_vertex: IntArray
    gaps_first: IntArray
    gaps_far: IntArray
    gaps_second: IntArray
    gaps_digon: NDArray[np.bool_]
    pivots_vertex: IntArray
    vertices_n: FloatArray

    @property
    def n_copies(self) -> int:
        return int(self.copies_vertex.size)

    @property
    def gaps_pivot(self) -> IntArray:
        """(G,) pivot index (into ``pivots_vertex``) of each gap."""
        return np.searchsorted(self.pivots_vertex, self.gaps_vertex)


@dataclass(frozen=True, eq=False)
class TuckGeometry:
    """What a tuck function adds: triangles over copies and pivots, with assignments.

    Vertex indices: ``0 .. C-1`` are copies, ``C .. C+P-1`` pivots (as in the output).
    """

    faces_vertices: IntArray
    assigned_edges: IntArray
    assigned_letters: NDArray[np.str_]


def two_colouring(surface: Surface) -> NDArray[np.bool_] | None:
    """Red/blue colouring of the faces with adjacent faces different, or None.

    Bipartiteness of the dual graph is decided vectorised on its signed double cover:
    node ``(f, c)`` is joined to ``(g, 1 - c)`` across every interior edge; the dual graph
    is bipartite iff ``(f, 0)`` and ``(f, 1)`` never fall in one component. Face 0's
    component is red.
    """
    he = surface.halfedges
    F = surface.faces.shape[0]
    eh = he.edges_halfedges
    inner = eh[:, 1] >= 0
    f = he.face[eh[inner, 0]]
    g = he.face[eh[inner, 1]]
    rows = np.concatenate([f, f + F])
    cols = np.concatenate([g + F, g])
    cover = sp.coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(2 * F, 2 * F))
    _, comp = connected_components(cover, directed=False)
    if (comp[:F] == comp[F:]).any():
        return None
    # one face per dual component picks red; faces whose (f, 0) shares its component are red
    dual = sp.coo_matrix((np.ones(f.size, np.int8), (f, g)), shape=(F, F))
    _, dcomp = connected_components(dual, directed=False)
    rep = np.full(dcomp.max() + 1, F, dtype=np.int64)
    np.minimum.at(rep, dcomp, np.arange(F))
    return comp[:F] == comp[rep[dcomp]]


def tuck_topology(surface: Surface, *, digons: bool | None = None) -> TuckTopology:
    """Decide colouring, copies, gaps and pivots for ``surface``.

    Parameters
    ----------
    surface
        A validated disk (:func:`rigidfold.mesh.load_surface`).
    digons
        ``True`` forces digons, ``False`` forbids them (an error if the surface is not
        two-colourable or has an interior vertex of degree < 6), ``None`` decides.
    """
    he = surface.halfedges
    N = surface.vertices.shape[0]
    H = he.count
    F = surface.faces.shape[0]
    faces_at = np.bincount(he.origin, minlength=N).astype(np.float64)
    on_boundary = np.zeros(N, dtype=bool)
    on_boundary[he.origin[he.twin < 0]] = True
    interior = ~on_boundary
    edge_degree = np.bincount(he.edges_vertices.ravel(), minlength=N)

    red = None if digons else two_colouring(surface)
    low = np.flatnonzero(interior & (edge_degree < 6))
    if digons is False:
        if red is None:
            raise InputError("the surface is not two-colourable (an interior vertex of odd "
                             "degree): it needs digons")
        if low.size:
            raise InputError(f"interior vertex {low[0]} has degree {edge_degree[low[0]]} < 6: "
                             "a star tuck needs 2n >= 6, so it needs digons")
    use_digons = bool(digons) or red is None or low.size > 0
    if use_digons:
        red = np.ones(F, dtype=bool)

    eh = he.edges_halfedges
    inner = np.flatnonzero(eh[:, 1] >= 0)
    h = eh[inner, 0]
    t = eh[inner, 1]
    u = he.origin[h]
    w = he.target[h]
    if not use_digons:
        # one slot per interior edge: X = face of h (u -> w), Y = face of t (w -> u)
        s_u, s_w = u, w
        X_red = red[he.face[h]]
        cXu, cXw, cYw, cYu = h, he.next[h], t, he.next[t]
        X_is_digon = np.zeros(h.size, bool)
        Y_is_digon = np.zeros(h.size, bool)
        n_corners = H
    else:
        # digon D between A (h) and B (t): corners dw = H + 2k (D at w), du = H + 2k + 1
        k = np.arange(h.size)
        dw = H + 2 * k
        du = dw + 1
        # slot A|D: X = A (u -> w), Y = D (w -> u);  slot D|B: X = D (u -> w), Y = B (w -> u)
        s_u = np.concatenate([u, u])
        s_w = np.concatenate([w, w])
        X_red = np.concatenate([np.ones(h.size, bool), np.zeros(h.size, bool)])
        cXu = np.concatenate([h, du])
        cXw = np.concatenate([he.next[h], dw])
        cYw = np.concatenate([dw, t])
        cYu = np.concatenate([du, he.next[t]])
        X_is_digon = np.concatenate([np.zeros(h.size, bool), np.ones(h.size, bool)])
        Y_is_digon = ~X_is_digon
        n_corners = H + 2 * h.size

    split_u = X_red  # split at u when the left face (seen from u) is red
    join_a = np.where(split_u, cXw, cXu)
    join_b = np.where(split_u, cYw, cYu)
    n_groups, labels = topology.corner_groups(n_corners, join_a, join_b)
    # every group holds a real corner (digon corners are joined to a real face at each end)
    real_groups = np.unique(labels[:H])
    if real_groups.size != n_groups:
        raise AssertionError("a vertex copy holds only digon corners")  # a bug, not input
    corners_copy = labels[:H]
    copies_vertex = np.empty(n_groups, dtype=np.int64)
    copies_vertex[corners_copy] = he.origin

    gaps_vertex = np.where(split_u, s_u, s_w)
    # first: the non-red face's copy of the split vertex; second: the red face's copy
    gaps_first = labels[np.where(split_u, cYu, cXw)]
    gaps_second = labels[np.where(split_u, cXu, cYw)]
    gaps_far = labels[np.where(split_u, cXw, cYu)]
    gaps_digon = np.where(split_u, Y_is_digon, X_is_digon)

    pivots_vertex = np.unique(gaps_vertex)

    # n of each vertex (see module docstring)
    n = np.where(use_digons, edge_degree, edge_degree / 2.0).astype(np.float64)
    V = surface.vertices
    a = V[he.target] - V[he.origin]
    b = V[he.origin[he.prev]] - V[he.origin]
    corner = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    theta = np.bincount(he.origin, weights=corner, minlength=N)
    with np.errstate(divide="ignore", invalid="ignore"):
        n_b = (2.0 if use_digons else 1.0) * np.pi * faces_at / theta
    n = np.where(interior, n, n_b)
    n = np.maximum(np.nan_to_num(n, nan=3.0, posinf=3.0), 3.0)
    return TuckTopology(use_digons, red, corners_copy, copies_vertex, gaps_vertex,
                        gaps_first, gaps_far, gaps_second, gaps_digon, pivots_vertex, n)


def star_tuck(topo: TuckTopology) -> TuckGeometry:
    """The star (waterbomb) tuck: two triangles from the pivot per gap (METHOD.md §2.2).

    Triangles ``(p, first, far)`` and ``(p, far, second)``; radial ``p``–``far`` is a
    valley, radials ``p``–copy are mountains, a digon segment ``first``–``far`` is a
    mountain. (Polygon sides are assigned by :func:`tessellate`.)
    """
    C = topo.n_copies
    p = C + topo.gaps_pivot
    tris = np.concatenate([
        np.stack([p, topo.gaps_first, topo.gaps_far], axis=1),
        np.stack([p, topo.gaps_far, topo.gaps_second], axis=1),
    ])
    edges = [np.stack([p, topo.gaps_far], 1), np.stack([p, topo.gaps_first], 1),
             np.stack([p, topo.gaps_second], 1)]
    letters = [np.full(p.size, "V"), np.full(p.size, "M"), np.full(p.size, "M")]
    seg = topo.gaps_digon
    edges.append(np.stack([topo.gaps_first[seg], topo.gaps_far[seg]], 1))
    letters.append(np.full(int(seg.sum()), "M"))
    return TuckGeometry(tris.astype(np.int64), np.concatenate(edges).astype(np.int64),
                        np.concatenate(letters).astype("<U1"))


TUCKS: Mapping[str, Callable[[TuckTopology], TuckGeometry]] = {"star": star_tuck}


def tessellate(surface: Surface, *, tuck: str = "star", scale: float = 0.8,
               depth_factor: float = 1.0, digons: bool | None = None) -> Pattern:
    """Generate the Resch-type tessellation of ``surface`` and its initial 3D estimate.

    Parameters
    ----------
    surface : Surface
        A validated disk, faces CCW seen from the front.
    tuck : str
        Tuck type, a key of :data:`TUCKS`.
    scale : float
        Shrink factor ``0 < s <= 1`` of the surface faces about their centroids.
    depth_factor : float
        Multiplies the pivot depth ``l cot(pi / n)``; > 0.
    digons : bool or None
        Force (True) or forbid (False) digons; None inserts them only where needed.

    Returns
    -------
    Pattern
        Vertices: copies first (``vertices_target`` = their initial positions), then
        pivots. Faces: surface triangles first (``faces_role`` "surface", polygon
        diagonals assigned J), then tuck triangles ("tuck"). ``meta`` records the
        generator parameters.

    Examples
    --------
    >>> from rigidfold.examples import example
    >>> p = tessellate(example("tri-tiling:n=2"), scale=1.0)
    >>> bool(abs(p.developability_residual).max() < 1e-12)
    True
    """
    if tuck not in TUCKS:
        raise InputError(f"unknown tuck type {tuck!r}; choose one of {', '.join(TUCKS)}")
    if not (0.0 < scale <= 1.0):
        raise InputError(f"--scale must satisfy 0 < s <= 1, got {scale}")
    if not (depth_factor > 0.0 and np.isfinite(depth_factor)):
        raise InputError(f"--depth-factor must be positive, got {depth_factor}")
    topo = tuck_topology(surface, digons=digons)
    he = surface.halfedges
    V = surface.vertices
    N = V.shape[0]
    faces = surface.faces
    deg = surface.face_degrees
    C = topo.n_copies

    # shrink each face about its vertex centroid; a copy sits at the mean of its corners
    valid = faces >= 0
    centroid = (V[np.where(valid, faces, 0)] * valid[..., None]).sum(1) / deg[:, None]
    corner_pos = centroid[he.face] + scale * (V[he.origin] - centroid[he.face])
    acc = np.zeros((C, 3))
    np.add.at(acc, topo.corners_copy, corner_pos)
    copies_pos = acc / np.bincount(topo.corners_copy, minlength=C)[:, None]

    # pivots behind the surface
    pv = topo.pivots_vertex
    normals = geometry.vertex_normals(V, faces, N)
    ev = he.edges_vertices
    elen = np.linalg.norm(V[ev[:, 1]] - V[ev[:, 0]], axis=1)
    mean_len = (np.bincount(ev[:, 0], elen, N) + np.bincount(ev[:, 1], elen, N)) / \
        np.maximum(np.bincount(ev.ravel(), minlength=N), 1)
    depth = depth_factor * mean_len[pv] / np.tan(np.pi / topo.vertices_n[pv])
    pivots_pos = V[pv] - depth[:, None] * normals[pv]

    # surface polygons, fan-triangulated in copy indices
    copy_rows = np.full(faces.shape, -1, dtype=np.int64)
    copy_rows[he.face, he.corner] = topo.corners_copy
    fan_f = np.repeat(np.arange(faces.shape[0]), deg - 2)
    fan_k = np.arange(fan_f.size) - np.repeat(np.cumsum(deg - 2) - (deg - 2), deg - 2) + 1
    surf_tris = np.stack([copy_rows[fan_f, 0], copy_rows[fan_f, fan_k],
                          copy_rows[fan_f, fan_k + 1]], axis=1)
    diag = fan_k >= 2
    diagonals = np.stack([copy_rows[fan_f[diag], 0], copy_rows[fan_f[diag], fan_k[diag]]], 1)
    # polygon sides on interior input edges meet a tuck: mountains
    inner_side = he.twin >= 0
    sides = np.stack([topo.corners_copy[inner_side],
                      topo.corners_copy[he.next[inner_side]]], axis=1)

    tg = TUCKS[tuck](topo)
    pairs = np.concatenate([diagonals, sides, tg.assigned_edges])
    letters = np.concatenate([np.full(len(diagonals), "J"), np.full(len(sides), "M"),
                              tg.assigned_letters])
    tris = np.concatenate([surf_tris, tg.faces_vertices])
    role = np.concatenate([np.full(len(surf_tris), "surface", dtype="<U7"),
                           np.full(len(tg.faces_vertices), "tuck", dtype="<U7")])
    coords = np.concatenate([copies_pos, pivots_pos])
    target = np.full(coords.shape, np.nan)
    target[:C] = copies_pos
    meta = {
        "unit": surface.meta.get("unit", "mm"),
        "source": surface.meta.get("source"),
        "generator": {"tuck": tuck, "scale": scale, "depth_factor": depth_factor,
                      "digons": topo.digons,
                      "colouring": "digons" if topo.digons else "two-colour",
                      "input_vertices": int(N), "input_faces": int(faces.shape[0])},
    }
    if "example" in surface.meta:
        meta["example"] = surface.meta["example"]
    try:
        return Pattern.from_faces(coords, tris, assignment=(pairs, letters),
                                  faces_role=role, vertices_target=target, meta=meta)
    except InputError as err:  # the construction itself is inconsistent: a bug
        raise AssertionError(f"tessellation produced an invalid pattern: {err}") from err
