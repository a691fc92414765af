r"""Resch-type tessellation of a polyhedral surface (METHOD.md §2; Tachi 2013, §"Generator").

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

Tuck variants (METHOD.md §2.4, the paper's Fig. 6; the geometry is ours)
-------------------------------------------------------------------------
The paper draws the variants without giving their geometry; here is the construction
used. All of them work gap by gap on the same topology (so digons, whose gaps are gaps
like any other, work unchanged), and every copy c bordering a gap of the pivot p is
"first" of the gap (p, c, far, ...) that follows it around the star. Picture one star
triangle pair of the regular crease pattern, p the pivot, c = u_k a copy (mountain
radial p–c), w = w_k the far copy of the gap (valley radial p–w), phi = pi / n the
apex angle at p (``atan(tan(pi / n) / depth_factor)`` in general). One gap (first f,
far w, second s) of the regular crease pattern, M/V marked, = J, the pivot below::

        star                 truncated (t)            curly (tau)
          w                       w                       w
         /|\                     /|\                     /|\
        / | \                   / | \                   / | \
     f /  V  \ s             f / V V \ s           f  /  V  M s
       \  |  /                 \/   \/              M /m_f |  /\
      M \ | / M              M q_f-V-q_s M          \/ M  | /m_s    (knees m on the
         \|/                    \ bottom /           M \  |/ /        bent mountain
          p                      \ =J= /               \ |/ M        radials; the
                                  ~~~~~                  p           twist tilts them)

  The twist fold is the truncated star with its bottom turned by tau about the normal.

- **Truncated star** (parameter t in [0, 1)). The pivot becomes a flat bottom polygon
  with one vertex q_c per ring copy; each mountain radial p–c becomes q_c–c; each valley
  p–w becomes the triangle (q_f, w, q_s) between two valleys q_f–w and q_s–w (the fold
  angle of the valley is split between them). Per gap (first f, far w, second s):
  triangles (q_f, f, w), (q_f, w, q_s), (q_s, w, s). The bottom (q_1 ... q_k in star
  order; open at a boundary vertex, closed by a boundary edge) is a rigid panel,
  fan-triangulated from its root copy with J edges; its sides are valleys (the walls rise
  from it towards the front). Initial estimate: the bottom flat, perpendicular to the
  vertex normal, circumradius t l / 2, at depth (1 - t) d (:func:`_bottom_vertices`).
- **Curly star** (parameter tau in [0, phi)). Each mountain radial p–c bends at a knee
  m_c: in the regular crease pattern m_c sits at polar coordinates
  ((1 - tau / phi) |p c|, tau) about p, i.e. the inner part p–m_c is the radial rotated
  by tau towards w, and the knee slides from c (tau = 0) to p (tau -> phi). Per gap:
  (p, m_f, w), (m_f, f, w), (p, w, m_s), (m_s, w, s), the last collapsing into
  (p, w, s) when s ends a boundary chain (no knee). Assignment: p–m_c and m_c–c
  mountains (the bent radial), m_f–w mountain, m_s–w valley: the knee is a degree-4
  vertex whose smallest sector lies between c and the previous gap's far copy, and the
  crease bordering the smallest sector is the one whose sign differs (measured: with
  the other 15 assignments the 2-coloured triangular tiling does not solve). The knee's
  initial estimate uses the same barycentric coordinates in the 3D star triangle
  (:func:`_in_star_triangle`), lifted off it towards the front by 0.3 (3/n)^2 |m_c c|
  so that m_f–w starts folded as a mountain (see :func:`curly_tuck`).
- **Twist fold** (parameters t and tau). The truncated star's topology and assignment,
  with the bottom rotated by tau about the vertex normal: q_c at the truncated
  estimate's position turned by tau (Rodrigues about n), so the fins q_c–c no longer
  point at the axis.

Counts per tuck at a pivot with g gaps and k ring copies (interior vertex of degree 2n:
g = k = n; boundary chain: k = g + 1), beyond the copies:

=========== ============= ==================== =======================
tuck        new vertices  triangles            interior (g = k = n)
=========== ============= ==================== =======================
star        1             2 g                  1 vertex, 2n triangles
truncated   k             3 g + k - 2          n vertices, 4n - 2
curly       1 + g         4 g - (k - g)        n + 1 vertices, 4n
twist       k             3 g + k - 2          n vertices, 4n - 2
=========== ============= ==================== =======================

Edges follow from Euler's formula (the sheet stays a disk). At zero parameters every
variant is the star after collapsing its zero-length edges (bottom vertices and knees
sit exactly on the pivot or the copy; tested to 1e-12).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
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

__all__ = ["TuckTopology", "TuckGeometry", "TuckParameters", "tuck_topology", "star_tuck",
           "truncated_tuck", "curly_tuck", "twist_tuck", "tessellate", "TUCKS",
           "TUCK_PARAMETERS"]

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
class TuckParameters:
    """Shape parameters of the tuck variants (see the module docstring).

    Attributes
    ----------
    truncation : float
        t in [0, 1): where the bottom n-gon cuts the mountain radials, as a fraction of
        their length from the pivot (truncated star, twist fold).
    twist : float
        tau in [0, phi) radians, phi the star's apex angle (pi / n for the regular
        tilings): the rotation of the mountain radials about the pivot (curly star,
        twist fold).
    depth_factor : float
        The generator's depth factor; it sets phi = atan(tan(pi / n) / depth_factor).
    """

    truncation: float = 0.0
    twist: float = 0.0
    depth_factor: float = 1.0


@dataclass(frozen=True, eq=False)
class TuckGeometry:
    """What a tuck function adds: its own vertices, triangles and assignments.

    Vertex indices of ``faces_vertices`` and ``assigned_edges``: ``0 .. C-1`` are copies,
    ``C .. C+K-1`` the tuck's K vertices (as in the output pattern), whose initial
    positions are ``vertices_coords`` (K, 3).
    """

    faces_vertices: IntArray
    assigned_edges: IntArray
    assigned_letters: NDArray[np.str_]
    vertices_coords: FloatArray


@dataclass(frozen=True, eq=False)
class TuckFrame:
    """The initial estimate a tuck function builds on (computed by :func:`tessellate`).

    Attributes
    ----------
    copies_pos : (C, 3) float
        Shrunk positions of the copies.
    pivots_pos : (P, 3) float
        Star pivots, ``v - d n`` behind each split vertex v.
    pivots_normal : (P, 3) float
        Unit vertex normal n at each pivot's vertex (towards the front).
    pivots_depth : (P,) float
        Pivot depth d.
    copies_direction : (C, 3) float
        Unit direction, in the tangent plane of the copy's vertex, from the vertex towards
        the centroid of the copy's faces (defined at every scale, also at s = 1).
    pivots_edge : (P,) float
        Mean length l of the input edges at each pivot's vertex.
    """

    copies_pos: FloatArray
    pivots_pos: FloatArray
    pivots_normal: FloatArray
    pivots_depth: FloatArray
    copies_direction: FloatArray
    pivots_edge: FloatArray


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


def star_tuck(topo: TuckTopology, params: TuckParameters, frame: TuckFrame) -> TuckGeometry:
    """The star (waterbomb) tuck: two triangles from the pivot per gap (METHOD.md §2.2).

    Triangles ``(p, first, far)`` and ``(p, far, second)``; radial ``p``–``far`` is a
    valley, radials ``p``–copy are mountains, a digon segment ``first``–``far`` is a
    mountain. (Polygon sides are assigned by :func:`tessellate`.) The star has no shape
    parameter.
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
    edges, letters = _with_digon_segments(topo, edges, letters)
    return TuckGeometry(tris.astype(np.int64), edges, letters, frame.pivots_pos)


def _with_digon_segments(topo: TuckTopology, edges: list, letters: list
                         ) -> tuple[IntArray, NDArray[np.str_]]:
    seg = topo.gaps_digon
    edges = edges + [np.stack([topo.gaps_first[seg], topo.gaps_far[seg]], 1)]
    letters = letters + [np.full(int(seg.sum()), "M")]
    return (np.concatenate(edges).astype(np.int64).reshape(-1, 2),
            np.concatenate(letters).astype("<U1"))


@dataclass(frozen=True, eq=False)
class _Ring:
    """The copies around each pivot in star order (shared by the variants).

    ``gap_of_first[c]`` is the gap whose ``first`` is copy c (-1 if none: the far end of
    a boundary chain); ``gap_of_second[c]`` likewise for ``second``. ``ring`` lists the
    copies that border a gap (each gets one bottom vertex or knee), ``root`` the copy at
    which each gap's pivot starts its bottom fan (the chain start at a boundary vertex,
    else the smallest copy) and ``slot[c]`` the row of copy c in ``ring`` (-1 if none).
    """

    gap_of_first: IntArray
    gap_of_second: IntArray
    ring: IntArray
    slot: IntArray
    gaps_root: IntArray


def _ring(topo: TuckTopology) -> _Ring:
    C = topo.n_copies
    G = topo.gaps_vertex.size
    gap_of_first = np.full(C, -1, dtype=np.int64)
    gap_of_second = np.full(C, -1, dtype=np.int64)
    gap_of_first[topo.gaps_first] = np.arange(G)
    gap_of_second[topo.gaps_second] = np.arange(G)
    # each copy is the first of at most one gap and the second of at most one (a bug else)
    if (np.bincount(topo.gaps_first, minlength=C).max(initial=0) > 1
            or np.bincount(topo.gaps_second, minlength=C).max(initial=0) > 1):
        raise AssertionError("a copy borders more than two gaps")
    ring = np.unique(np.concatenate([topo.gaps_first, topo.gaps_second]))
    slot = np.full(C, -1, dtype=np.int64)
    slot[ring] = np.arange(ring.size)
    # fan root per pivot: a chain start (first, never second) if any, else the min copy
    P = topo.pivots_vertex.size
    pivot_of_copy = np.full(C, -1, dtype=np.int64)
    pivot_of_copy[topo.gaps_first] = topo.gaps_pivot
    pivot_of_copy[topo.gaps_second] = topo.gaps_pivot
    start = ring[gap_of_second[ring] < 0]
    root = np.full(P, C, dtype=np.int64)
    np.minimum.at(root, pivot_of_copy[ring], ring)
    root[pivot_of_copy[start]] = start
    return _Ring(gap_of_first, gap_of_second, ring, slot, root[topo.gaps_pivot])


def _apex_angle(topo: TuckTopology, params: TuckParameters) -> FloatArray:
    """(G,) phi of each gap's pivot: the apex angle of a star triangle in the regular
    crease pattern, ``atan(tan(pi / n) / depth_factor)`` (d = depth_factor l cot(pi/n))."""
    n = topo.vertices_n[topo.gaps_vertex]
    return np.arctan(np.tan(np.pi / n) / params.depth_factor)


def _check_twist(topo: TuckTopology, params: TuckParameters, phi: FloatArray) -> None:
    bad = np.flatnonzero(params.twist >= phi)
    if bad.size:
        g = int(bad[np.argmin(phi[bad])])
        v = int(topo.gaps_vertex[g])
        raise InputError(
            f"--twist {np.degrees(params.twist):.4g}deg must stay below the star's apex "
            f"angle {np.degrees(phi[g]):.4g}deg at vertex {v} (n = "
            f"{topo.vertices_n[v]:.3g}): the rotated radial would leave its star triangle")


def _in_star_triangle(topo: TuckTopology, rg: _Ring, params: TuckParameters,
                      frame: TuckFrame, radius: FloatArray | float, twist: float) -> FloatArray:
    """One point per ring copy c inside its star triangle (p, c, far), shape (R, 3).

    In the regular crease pattern a star triangle (p, c, far) is right-angled at c with
    apex angle phi at p. The point at polar coordinates (radius * |p c|, twist) about p,
    measured from p->c towards p->far, has barycentric coordinates
    ``gamma = radius sin(twist) / tan(phi)`` on far, ``beta = radius cos(twist) - gamma``
    on c and ``alpha = 1 - radius cos(twist)`` on p; the same coordinates place it in the
    3D star triangle. ``far`` is the far copy of the gap in which c is ``first``; a copy
    that is no gap's first (the end of a boundary chain) has no such triangle and is
    placed on its radial, at ``alpha = 1 - radius``, ``beta = radius``.
    """
    ring = rg.ring
    g = rg.gap_of_first[ring]
    has = g >= 0
    gs = np.where(has, g, rg.gap_of_second[ring])
    phi = _apex_angle(topo, params)[gs]
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), ring.shape)
    tw = np.where(has, twist, 0.0)
    gamma = r * np.sin(tw) / np.tan(phi)
    beta = r * np.cos(tw) - gamma
    alpha = 1.0 - r * np.cos(tw)
    P = frame.pivots_pos[topo.gaps_pivot[gs]]
    Cp = frame.copies_pos[ring]
    Wp = frame.copies_pos[topo.gaps_far[np.where(has, g, 0)]]
    out = alpha[:, None] * P + beta[:, None] * Cp
    keep = gamma != 0.0
    out[keep] += gamma[keep, None] * Wp[keep]
    return out


def _bottom_vertices(topo: TuckTopology, rg: _Ring, params: TuckParameters,
                     frame: TuckFrame) -> FloatArray:
    """Initial bottom vertex q_c of each ring copy c, shape (R, 3).

    The bottom is placed flat, perpendicular to the pivot's normal n, centred on the
    vertex's axis: ``q_c = v + r R(n, tau) e_c - h n`` with ``e_c`` the copy's tangent
    direction, ``R`` the rotation about n by the twist, circumradius ``r = t l / 2`` and
    depth ``h = (1 - t) d`` (the depth of a cut through the star at fraction t of its
    radials). ``r`` is tied to the edge length l, not to the crease-pattern radial d:
    two bottoms at the ends of an edge then stay apart for every t < 1 (with r = t d the
    bottoms of neighbouring n = 6 tucks overlapped from t = 0.3 and the solver failed).
    At t = 0 this is the pivot itself, bit for bit.
    """
    ring = rg.ring
    g = rg.gap_of_first[ring]
    gs = np.where(g >= 0, g, rg.gap_of_second[ring])
    piv = topo.gaps_pivot[gs]
    n = frame.pivots_normal[piv]
    d = frame.pivots_depth[piv]
    v = frame.pivots_pos[piv] + d[:, None] * n          # the split vertex itself
    t = params.truncation
    if t == 0.0:
        return frame.pivots_pos[piv].copy()
    r = t * frame.pivots_edge[piv] / 2.0
    h = (1.0 - t) * d
    e = frame.copies_direction[ring]
    if params.twist != 0.0:  # Rodrigues about n (e is perpendicular to n)
        e = np.cos(params.twist) * e + np.sin(params.twist) * np.cross(n, e)
    return v + r[:, None] * e - h[:, None] * n


def _bottom_tuck(topo: TuckTopology, rg: _Ring, coords: FloatArray) -> TuckGeometry:
    """Truncated-star topology: a bottom vertex q_c per ring copy, three triangles per gap
    and the bottom polygon of every pivot, fan-triangulated (J)."""
    C = topo.n_copies
    qf = C + rg.slot[topo.gaps_first]
    qs = C + rg.slot[topo.gaps_second]
    f, w, s = topo.gaps_first, topo.gaps_far, topo.gaps_second
    root = rg.gaps_root
    qr = C + rg.slot[root]
    fan = (f != root) & (s != root)
    tris = np.concatenate([
        np.stack([qf, f, w], 1), np.stack([qf, w, qs], 1), np.stack([qs, w, s], 1),
        np.stack([qr[fan], qf[fan], qs[fan]], 1),
    ])
    # a fan edge root-q_f is a bottom side when f follows root, else a diagonal (J)
    prev = rg.gap_of_second[f]
    diag = fan & (topo.gaps_first[np.where(prev >= 0, prev, 0)] != root)
    edges = [np.stack([qf, f], 1), np.stack([qs, s], 1), np.stack([qf, w], 1),
             np.stack([qs, w], 1), np.stack([qf, qs], 1), np.stack([qr[diag], qf[diag]], 1)]
    G = f.size
    letters = [np.full(G, "M"), np.full(G, "M"), np.full(G, "V"), np.full(G, "V"),
               np.full(G, "V"), np.full(int(diag.sum()), "J")]
    edges, letters = _with_digon_segments(topo, edges, letters)
    return TuckGeometry(tris.astype(np.int64), edges, letters, coords)


def truncated_tuck(topo: TuckTopology, params: TuckParameters, frame: TuckFrame
                   ) -> TuckGeometry:
    """The truncated star: the pivot becomes a flat bottom polygon (module docstring).

    Bottom vertex ``q_c = (1 - t) p + t c`` on every mountain radial p–c; per gap the
    triangles ``(q_f, first, far)``, ``(q_f, far, q_s)``, ``(q_s, far, second)``; the
    valley p–far becomes the two valleys q_f–far, q_s–far; bottom sides are valleys and
    the bottom's fan diagonals J.
    """
    rg = _ring(topo)
    return _bottom_tuck(topo, rg, _bottom_vertices(topo, rg, replace(params, twist=0.0), frame))


def twist_tuck(topo: TuckTopology, params: TuckParameters, frame: TuckFrame) -> TuckGeometry:
    """The twist fold: the truncated star with its bottom rotated by the twist.

    Topology and assignment of :func:`truncated_tuck`; bottom vertex q_c at polar
    coordinates (t |p c|, tau) in the star triangle (p, c, far) (see
    :func:`_in_star_triangle`).
    """
    rg = _ring(topo)
    _check_twist(topo, params, _apex_angle(topo, params))
    return _bottom_tuck(topo, rg, _bottom_vertices(topo, rg, params, frame))


def curly_tuck(topo: TuckTopology, params: TuckParameters, frame: TuckFrame) -> TuckGeometry:
    """The curly star: every mountain radial bends at a knee, rotated by the twist.

    Knee ``m_c`` of copy c at polar coordinates (|p c| cos tau, tau) in the star triangle
    (p, c, far), so that the triangle (p, m_c, c) is right-angled at m_c; the mountain
    radial p–c becomes p–m_c–c and each gap has the four triangles ``(p, m_f, far)``,
    ``(m_f, first, far)``, ``(p, far, m_s)``, ``(m_s, far, second)`` (three when
    ``second`` ends a boundary chain and has no knee). p–m, m–c and m_f–far are
    mountains, m_s–far a valley (the knee is a degree-4 vertex; the crease bordering its
    smallest sector is the odd one).
    """
    C, P = topo.n_copies, topo.pivots_vertex.size
    phi = _apex_angle(topo, params)
    _check_twist(topo, params, phi)
    rg = _ring(topo)
    # knees only at copies that are some gap's first
    knee_copies = rg.ring[rg.gap_of_first[rg.ring] >= 0]
    g = rg.gap_of_first[rg.ring]
    phi_ring = phi[np.where(g >= 0, g, 0)]
    knees = _in_star_triangle(topo, rg, params, frame, 1.0 - params.twist / phi_ring,
                              params.twist)[rg.slot[knee_copies]]
    # lift each knee off its star triangle towards the front, by lambda |m - c| with
    # lambda = 0.3 (3 / n)^2, so that m_f–far starts folded as the mountain it is
    # (measured: left in the plane, ~5 % of those creases ended held flat and blocked the
    # folding path; lambda = 0.3 at n = 6 kept the digon triangle tiling from solving).
    # Measured too: also pushing it behind the previous gap's triangle (where m–far' is
    # a valley) fixed that valley's sign in the estimate but stalled the unfolding of the
    # solved triangular and hexagonal tilings, which fold flat with this lift.
    gk = rg.gap_of_first[knee_copies]
    piv = topo.gaps_pivot[gk]
    Pp, Cc = frame.pivots_pos[piv], frame.copies_pos[knee_copies]
    def unit_normal(a, b):
        n = np.cross(a, b)
        return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]

    Nn = unit_normal(Cc - Pp, frame.copies_pos[topo.gaps_far[gk]] - Pp)
    lift = 0.3 * (3.0 / topo.vertices_n[topo.pivots_vertex[piv]]) ** 2
    knees = knees + (lift * np.linalg.norm(knees - Cc, axis=1))[:, None] * Nn
    knee = np.full(C, -1, dtype=np.int64)
    knee[knee_copies] = C + P + np.arange(knee_copies.size)
    p = C + topo.gaps_pivot
    f, w, s = topo.gaps_first, topo.gaps_far, topo.gaps_second
    mf = knee[f]
    ks = knee[s] >= 0
    ms = np.where(ks, knee[s], s)
    tris = np.concatenate([
        np.stack([p, mf, w], 1), np.stack([mf, f, w], 1), np.stack([p, w, ms], 1),
        np.stack([ms[ks], w[ks], s[ks]], 1),
    ])
    edges = [np.stack([p, w], 1), np.stack([p, mf], 1), np.stack([mf, f], 1),
             np.stack([mf, w], 1), np.stack([p, ms], 1), np.stack([ms[ks], w[ks]], 1)]
    G = f.size
    letters = [np.full(G, "V"), np.full(G, "M"), np.full(G, "M"), np.full(G, "M"),
               np.full(G, "M"), np.full(int(ks.sum()), "V")]
    edges, letters = _with_digon_segments(topo, edges, letters)
    return TuckGeometry(tris.astype(np.int64), edges, letters,
                        np.concatenate([frame.pivots_pos, knees]))


TUCKS: Mapping[str, Callable[[TuckTopology, TuckParameters, TuckFrame], TuckGeometry]] = {
    "star": star_tuck, "truncated": truncated_tuck, "curly": curly_tuck, "twist": twist_tuck}

# which shape parameters each tuck reads (the others must stay 0)
TUCK_PARAMETERS: Mapping[str, tuple[str, ...]] = {
    "star": (), "truncated": ("truncation",), "curly": ("twist",),
    "twist": ("truncation", "twist")}


def tessellate(surface: Surface, *, tuck: str = "star", scale: float = 0.8,
               depth_factor: float = 1.0, digons: bool | None = None,
               truncation: float = 0.0, twist: float = 0.0) -> Pattern:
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
    truncation : float
        ``t`` in [0, 1) for the truncated star and the twist fold (0 elsewhere).
    twist : float
        ``tau`` in radians, in [0, phi) with phi the star's apex angle (pi / n at
        depth factor 1), for the curly star and the twist fold (0 elsewhere).

    Returns
    -------
    Pattern
        Vertices: copies first (``vertices_target`` = their initial positions), then
        the tuck's own vertices (pivots, bottom vertices, knees). Faces: surface triangles first (``faces_role`` "surface", polygon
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
    if not (0.0 <= truncation < 1.0):
        raise InputError(f"--truncation must satisfy 0 <= t < 1, got {truncation}")
    if not (0.0 <= twist < np.pi / 2):
        raise InputError(f"--twist must satisfy 0 <= twist < 90deg, got "
                         f"{np.degrees(twist):.6g}deg")
    for name, value in (("truncation", truncation), ("twist", twist)):
        if value != 0.0 and name not in TUCK_PARAMETERS[tuck]:
            takes = [f"--tuck {k}" for k, v in TUCK_PARAMETERS.items() if name in v]
            raise InputError(f"--{name} applies to {' and '.join(takes)}, not to --tuck {tuck}")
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

    # each copy's tangent direction towards its faces (defined also at scale 1)
    cdir = np.zeros((C, 3))
    np.add.at(cdir, topo.corners_copy, centroid[he.face] - V[he.origin])
    cn = normals[topo.copies_vertex]
    cdir -= np.einsum("ij,ij->i", cdir, cn)[:, None] * cn
    cdir /= np.maximum(np.linalg.norm(cdir, axis=1), 1e-300)[:, None]
    frame = TuckFrame(copies_pos, pivots_pos, normals[pv], depth, cdir, mean_len[pv])
    tg = TUCKS[tuck](topo, TuckParameters(truncation, twist, depth_factor), frame)
    tuck_pos = tg.vertices_coords
    pairs = np.concatenate([diagonals, sides, tg.assigned_edges])
    letters = np.concatenate([np.full(len(diagonals), "J"), np.full(len(sides), "M"),
                              tg.assigned_letters])
    tris = np.concatenate([surf_tris, tg.faces_vertices])
    role = np.concatenate([np.full(len(surf_tris), "surface", dtype="<U7"),
                           np.full(len(tg.faces_vertices), "tuck", dtype="<U7")])
    coords = np.concatenate([copies_pos, tuck_pos])
    target = np.full(coords.shape, np.nan)
    target[:C] = copies_pos
    meta = {
        "unit": surface.meta.get("unit", "mm"),
        "source": surface.meta.get("source"),
        "generator": {"tuck": tuck, "scale": scale, "depth_factor": depth_factor,
                      **{name: (truncation if name == "truncation" else twist)
                         for name in TUCK_PARAMETERS[tuck]},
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
