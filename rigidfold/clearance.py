"""Clearance between the triangles of one sheet, and clashes of a thick sheet (METHOD.md §5,
issue 5 item 3: "Optional sheet thickness (offset panels)").

- :func:`triangle_distances` — exact minimum Euclidean distance between two triangles, for
  many pairs at once (vectorised, numpy chunks).
- :func:`thick_clashes` — pairs of panels of a sheet of thickness ``t`` that come closer
  than ``t``, with an inset at shared vertices so that panels meeting at a vertex are not
  reported just for meeting there.
- :class:`Clashes` — the result.

Model of a thick panel
----------------------
A panel of thickness ``t`` is its mid-surface triangle swept by a ball of diameter ``t``
(every point within ``t / 2`` of the triangle: an offset slab with rounded rims). Two such
panels overlap iff their mid-surface triangles are closer than ``t``. For faces that share
no vertex this is the whole test (``distance < t``, exact distance, no inset).

Vertex-adjacent pairs (one shared vertex)
-----------------------------------------
Their mid-surfaces meet at the shared vertex, always at distance 0. Each triangle of such a
pair is **inset** away from it first: its copy of the shared vertex moves towards the
triangle's incentre (along the corner's bisector) by ``delta = min(inset, r / 2)``, with
``r`` the triangle's inradius and ``inset`` defaulting to ``thickness`` (a panel of
thickness ``t`` hinged at its mid-plane needs about that much clearance at a corner to
fold). Its other two vertices stay: moving them too would shrink the panel where it is
not attached and could miss a real penetration of the zero-thickness sheet (the free
edges of a folded fan crossing). The pair clashes when the inset triangles are closer
than ``t``. Near the shared vertex the corner criterion is scale-free (the inset corners
are closer than ``t = inset`` iff their bisectors are less than 60° apart); away from it
the panels clash at a ``t``-dependent position. Panels of thickness comparable to their
inradius (``t > r / 2``) are clamped and may clash in the flat state. For two coplanar panels at a vertex (a flat sheet) the inset corners are
``2 delta sin(theta / 2)`` apart, ``theta`` the angle between the two corners' bisectors,
so a flat sheet is clean when ``theta >= 60°`` for every vertex-adjacent pair (every grid
and every triangulation whose sector angles at a vertex sum to ≥ 60° between two
non-adjacent sectors' bisectors); pass a larger ``inset`` for finer fans.

Edge-adjacent pairs (two shared vertices) are **skipped**, and so, given the sheet's panels
(``panels``, ``hinges``: :func:`panel_hinges`), are vertex-adjacent pairs in one rigid
panel or in two panels that a crease hinges at the shared vertex: their contact is
governed by the fold angle of their crease alone (two panels of thickness ``t`` hinged on their mid-planes
collide when folded past about ``pi - 2 atan(t / (2 inset))``), which the caller can check
on the fold angles directly; :func:`rigidfold.intersect.find_intersections` reports them
folded through.

>>> import numpy as np
>>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, .5], [1, 0, .5], [0, 1, .5]])
>>> F = np.array([[0, 1, 2], [3, 4, 5]])
>>> triangle_distances(V, F, [[0, 1]]).tolist()
[0.5]
>>> thick_clashes(V, F, 0.6).pairs.tolist(), len(thick_clashes(V, F, 0.4))
([[0, 1]], 0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError
from .intersect import _as_coords, _as_index, candidate_pairs, shared_vertex_counts

__all__ = ["Clashes", "thick_clashes", "triangle_distances"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_CHUNK = 1 << 14        # pairs per numpy chunk (9 segment pairs each)
_TINY = 1e-300


def _frozen(a: ArrayLike, dtype) -> NDArray:
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Clashes:
    """Pairs of thick panels that come closer than the thickness, sorted by ``pairs``.

    Attributes
    ----------
    pairs : (K, 2) int64
        Face indices, ``pairs[:, 0] < pairs[:, 1]``, lexicographically sorted.
    distance : (K,) float64
        Distance between the two (inset, for ``shared == 1``) mid-surface triangles,
        ``< thickness``.
    shared : (K,) int8
        Number of vertices the faces share: 0 or 1 (edge-adjacent pairs are skipped).
    thickness : float
        The sheet thickness used.
    """

    pairs: IntArray
    distance: FloatArray
    shared: NDArray[np.int8]
    thickness: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "pairs", _frozen(self.pairs, np.int64).reshape(-1, 2))
        object.__setattr__(self, "distance", _frozen(self.distance, np.float64))
        object.__setattr__(self, "shared", _frozen(self.shared, np.int8))
        K = self.pairs.shape[0]
        for name in ("distance", "shared"):
            if getattr(self, name).shape != (K,):
                raise InputError(f"Clashes.{name} has shape {getattr(self, name).shape}, "
                                 f"expected ({K},)")

    def __len__(self) -> int:
        return int(self.pairs.shape[0])

    @property
    def depth(self) -> FloatArray:
        """(K,) ``thickness - distance`` (> 0): how far the panels overlap."""
        return self.thickness - self.distance

    @property
    def collides(self) -> bool:
        """True if any pair clashes."""
        return len(self) > 0


# ============================================================================ kernels
def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _segment_distance(p1: FloatArray, q1: FloatArray, p2: FloatArray, q2: FloatArray
                      ) -> FloatArray:
    """(M,) distance between segments p1q1 and p2q2 (Ericson, RTCD §5.1.9, vectorised)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    a_ok, e_ok = a > _TINY, e > _TINY
    a_s, e_s = np.where(a_ok, a, 1.0), np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    pos = denom > 0
    s = np.where(pos, np.clip((b * f - c * e) / np.where(pos, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0, np.clip(-c / a_s, 0.0, 1.0),
                 np.where(t > 1, np.clip((b - c) / a_s, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments
    s = np.where(~a_ok, 0.0, np.where(~e_ok, np.clip(-c / a_s, 0.0, 1.0), s))
    t = np.where(~e_ok, 0.0, np.where(~a_ok, np.clip(f / e_s, 0.0, 1.0), t))
    d = (p1 + s[:, None] * d1) - (p2 + t[:, None] * d2)
    return np.sqrt(_dot(d, d))


def _inside(x: FloatArray, T: FloatArray) -> NDArray[np.bool_]:
    """(M,) whether the projection of x onto the plane of triangle T lies in T (closed)."""
    v0, v1, v2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], x - T[:, 0]
    d00, d01, d11 = _dot(v0, v0), _dot(v0, v1), _dot(v1, v1)
    d20, d21 = _dot(v2, v0), _dot(v2, v1)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-24 * d00 * d11
    den = np.where(ok, den, 1.0)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return ok & (v >= 0) & (w >= 0) & (v + w <= 1)


def _unit_normal(T: FloatArray) -> FloatArray:
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    ln = np.sqrt(_dot(n, n))
    return n / np.where(ln > 0, ln, 1.0)[:, None]


def _point_face(x: FloatArray, T: FloatArray, n: FloatArray) -> FloatArray:
    """(M,) distance from x to the face of T where its projection falls inside, else inf."""
    return np.where(_inside(x, T), np.abs(_dot(x - T[:, 0], n)), np.inf)


def _edge_crosses(p: FloatArray, q: FloatArray, T: FloatArray, n: FloatArray
                  ) -> NDArray[np.bool_]:
    """(M,) whether segment pq meets triangle T at a point strictly off T's plane-parallel
    case (coplanar contact is found by the distance terms)."""
    dp, dq = _dot(p - T[:, 0], n), _dot(q - T[:, 0], n)
    cross = (dp * dq <= 0) & (dp != dq)
    t = np.where(cross, dp / np.where(cross, dp - dq, 1.0), 0.0)
    x = p + t[:, None] * (q - p)
    return cross & _inside(x, T)


_EI = np.array([0, 1, 2])
_EJ = np.array([1, 2, 0])


def _pair_distances(A: FloatArray, B: FloatArray) -> FloatArray:
    """(K,) exact distance between triangles A[k] and B[k] ((K, 3, 3) each)."""
    K = A.shape[0]
    # 9 edge-edge distances
    pa, qa = A[:, _EI], A[:, _EJ]                     # (K, 3, 3) edges of A
    pb, qb = B[:, _EI], B[:, _EJ]
    P1 = np.repeat(pa, 3, axis=1).reshape(-1, 3)
    Q1 = np.repeat(qa, 3, axis=1).reshape(-1, 3)
    P2 = np.tile(pb, (1, 3, 1)).reshape(-1, 3)
    Q2 = np.tile(qb, (1, 3, 1)).reshape(-1, 3)
    d = _segment_distance(P1, Q1, P2, Q2).reshape(K, 9).min(axis=1)
    # 6 vertex-face distances, 6 edge-face crossings
    nA, nB = _unit_normal(A), _unit_normal(B)
    for X, T, n, p, q in ((A, B, nB, pa, qa), (B, A, nA, pb, qb)):
        Tr = np.repeat(T, 3, axis=0)
        nr = np.repeat(n, 3, axis=0)
        d = np.minimum(d, _point_face(X.reshape(-1, 3), Tr, nr).reshape(K, 3).min(axis=1))
        hit = _edge_crosses(p.reshape(-1, 3), q.reshape(-1, 3), Tr, nr).reshape(K, 3)
        d = np.where(hit.any(axis=1), 0.0, d)
    return d


def _distances(A: FloatArray, B: FloatArray) -> FloatArray:
    out = np.empty(A.shape[0])
    for k0 in range(0, A.shape[0], _CHUNK):
        out[k0:k0 + _CHUNK] = _pair_distances(A[k0:k0 + _CHUNK], B[k0:k0 + _CHUNK])
    return out


# ============================================================================ public
def triangle_distances(coords: ArrayLike, faces: ArrayLike, pairs: ArrayLike) -> FloatArray:
    """Exact minimum Euclidean distance between the two triangles of each pair.

    Parameters
    ----------
    coords : (N, 3) float
    faces : (F, 3) int
    pairs : (K, 2) int
        Face index pairs (any order; a face may be paired with itself: distance 0).

    Returns
    -------
    (K,) float64
        0 when the triangles meet (cross, touch, or share a vertex); otherwise the minimum
        over the 9 edge–edge segment distances and the 6 vertex–face distances (a vertex
        whose projection falls inside the other triangle), which is where the closest
        points of two disjoint triangles lie. A crossing is detected as one of the 6 edges
        passing through the other triangle.

    Notes
    -----
    Segment distance: Ericson, *Real-Time Collision Detection*, §5.1.9 (clamped closest
    points; parallel and degenerate segments handled). Vectorised in chunks of 16384
    pairs. Degenerate (zero-area) triangles are measured by their edges.

    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [3, 1, 0]])
    >>> triangle_distances(V, [[0, 1, 2], [3, 4, 5]], [[0, 1]]).tolist()
    [2.0]
    """
    X = _as_coords(coords)
    F = _as_index(faces, "faces", 3, X.shape[0], "vertex")
    pr = _as_index(pairs, "pairs", 2, F.shape[0], "face")
    T = X[F]
    return _distances(T[pr[:, 0]], T[pr[:, 1]])


def _inset_triangles(T: FloatArray, inset: float) -> FloatArray:
    """(F, 3, 3) every vertex moved towards the incentre by min(inset, inradius / 2) (the
    caller picks the shared ones)."""
    side = np.linalg.norm(T[:, [1, 2, 0]] - T[:, [2, 0, 1]], axis=2)   # opposite vertex i
    per = side.sum(axis=1)
    per_s = np.where(per > 0, per, 1.0)
    inc = np.einsum("fi,fij->fj", side, T) / per_s[:, None]
    inc = np.where((per > 0)[:, None], inc, T[:, 0])
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    r = np.sqrt(_dot(n, n)) / per_s                    # 2 * area / perimeter
    delta = np.minimum(inset, 0.5 * r)
    to = inc[:, None, :] - T
    ln = np.linalg.norm(to, axis=2)
    u = to / np.where(ln > 0, ln, 1.0)[..., None]
    return T + delta[:, None, None] * u


def panel_hinges(faces_vertices: ArrayLike, edges_vertices: ArrayLike,
                 edges_faces: ArrayLike, edges_assignment: ArrayLike,
                 rigid: str = "JF") -> tuple[IntArray, IntArray]:
    """The ``panels`` and ``hinges`` of :func:`thick_clashes` for a sheet: faces joined by
    interior edges whose assignment is in ``rigid`` form a panel; every other interior
    edge hinges its two panels at both of its vertices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    Fv = np.asarray(faces_vertices, np.int64)
    ev, ef = np.asarray(edges_vertices, np.int64), np.asarray(edges_faces, np.int64)
    interior = ef[:, 1] >= 0
    join = interior & np.isin(np.asarray(edges_assignment), list(rigid))
    n = Fv.shape[0]
    g = coo_matrix((np.ones(int(join.sum())), (ef[join, 0], ef[join, 1])), shape=(n, n))
    _, panel = connected_components(g, directed=False)
    panel = panel.astype(np.int64)
    crease = interior & ~join
    pa, pb = panel[ef[crease, 0]], panel[ef[crease, 1]]
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    hinges = np.concatenate([np.stack([lo, hi, ev[crease, 0]], axis=1),
                             np.stack([lo, hi, ev[crease, 1]], axis=1)])
    return panel, hinges


def _hinged_at_their_vertex(F: IntArray, pairs: IntArray, shared: IntArray,
                            panel: IntArray, hinges: IntArray) -> NDArray[np.bool_]:
    """Pairs sharing one vertex whose faces lie in one panel or in two panels hinged at
    that vertex (:func:`thick_clashes`)."""
    out = np.zeros(pairs.shape[0], dtype=bool)
    one = np.flatnonzero(shared == 1)
    if one.size == 0:
        return out
    fa, fb = F[pairs[one, 0]], F[pairs[one, 1]]
    common = (fa[:, :, None] == fb[:, None, :]).any(axis=2)          # (K, 3) in fa
    v = fa[np.arange(one.size), np.argmax(common, axis=1)]
    pa, pb = panel[pairs[one, 0]], panel[pairs[one, 1]]
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    n_v = int(max(F.max(initial=0), hinges[:, 2].max(initial=0))) + 1
    n_p = int(max(panel.max(initial=0), hinges[:, :2].max(initial=0))) + 1
    key = (lo * n_p + hi) * n_v + v
    known = (hinges[:, 0] * n_p + hinges[:, 1]) * n_v + hinges[:, 2]
    out[one] = (pa == pb) | np.isin(key, known)
    return out


def thick_clashes(coords: ArrayLike, faces: ArrayLike, thickness: float, *,
                  inset: float | None = None, panels: ArrayLike | None = None,
                  hinges: ArrayLike | None = None) -> Clashes:
    """Pairs of panels of a sheet of thickness ``thickness`` that overlap.

    Parameters
    ----------
    coords : (N, 3) float
        Mid-surface vertex coordinates.
    faces : (F, 3) int
    thickness : float
        Sheet thickness ``t`` (same unit, finite, >= 0; 0 reports nothing: use
        :func:`rigidfold.intersect.find_intersections`).
    inset : float, optional
        Corner clearance at shared vertices (default ``thickness``): how far each
        triangle's copy of a shared vertex moves towards its incentre; capped per triangle
        at half its inradius.
    panels, hinges : optional
        ``panels`` (F,) the rigid panel of every face (faces joined by J/F edges) and
        ``hinges`` (H, 3) rows ``(panel a, panel b, vertex)`` with ``a < b``: the panels
        a crease joins, at each of its two vertices. A pair sharing one vertex is then
        skipped when both faces lie in one panel (coplanar, rigidly joined) or in two
        panels hinged at that vertex: their corners meet at the hinge, whose contact is
        the crease's fold angle, as for edge-adjacent pairs. Without them, a triangle of
        a quad panel met the triangle across the quad's crease at its end vertex and
        "clashed" at 110° (Origami Simulator's square base, 0.5 mm: at 57.5 % of the
        path, where the MuJoCo panels first meet at 99.8 %).

    Returns
    -------
    Clashes
        Face pairs sharing no vertex whose triangles are closer than ``t``, and pairs
        sharing one vertex whose inset triangles are closer than ``t`` (module docstring).
        Edge-adjacent pairs are never reported.

    Notes
    -----
    Broad phase :func:`rigidfold.intersect.candidate_pairs` with ``pad = thickness``
    (``t / 2`` would suffice; the margin keeps pairs near the threshold).
    """
    X = _as_coords(coords)
    F = _as_index(faces, "faces", 3, X.shape[0], "vertex")
    t = float(thickness)
    if not (math.isfinite(t) and t >= 0.0):
        raise InputError(f"thickness must be a finite length >= 0, got {thickness!r}")
    ins = t if inset is None else float(inset)
    if not (math.isfinite(ins) and ins >= 0.0):
        raise InputError(f"inset must be a finite length >= 0, got {inset!r}")
    empty = Clashes(np.empty((0, 2)), np.empty(0), np.empty(0), t)
    if t == 0.0 or F.shape[0] < 2:
        return empty
    pairs = candidate_pairs(X, F, pad=t)
    shared = shared_vertex_counts(F, pairs)
    keep = shared < 2
    pairs, shared = pairs[keep], shared[keep]
    if panels is not None and pairs.shape[0]:
        keep = ~_hinged_at_their_vertex(F, pairs, shared, np.asarray(panels, np.int64),
                                        np.asarray(hinges if hinges is not None
                                                   else np.empty((0, 3)), np.int64))
        pairs, shared = pairs[keep], shared[keep]
    if pairs.shape[0] == 0:
        return empty
    T = X[F]
    Ti = _inset_triangles(T, ins)
    fa, fb = F[pairs[:, 0]], F[pairs[:, 1]]
    inA = (fa[:, :, None] == fb[:, None, :]).any(axis=2)[:, :, None]   # shared vertices
    inB = (fb[:, :, None] == fa[:, None, :]).any(axis=2)[:, :, None]
    A = np.where(inA, Ti[pairs[:, 0]], T[pairs[:, 0]])
    B = np.where(inB, Ti[pairs[:, 1]], T[pairs[:, 1]])
    d = _distances(A, B)
    hit = d < t
    return Clashes(pairs[hit], d[hit], shared[hit], t)
