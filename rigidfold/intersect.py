"""Contact between the triangles of one folded sheet (METHOD.md §5, "What counts as a
collision").

Three pure, vectorised functions on arrays, and a result type:

- :func:`candidate_pairs` — broad phase: axis-aligned boxes, sort-and-sweep.
- :func:`classify_pairs` — narrow phase: Möller's interval test made robust for the facets
  of *one* sheet (shared vertices, touching, stacked layers).
- :func:`find_intersections` — both, for a whole sheet (a :class:`~rigidfold.pattern.Pattern`
  or coordinates + faces), plus the crease check of edge-adjacent faces.
- :class:`Contacts` — the pairs that are not separate, each with a :class:`ContactKind`,
  the number of vertices the two faces share and a depth.

Semantics (zero thickness)
--------------------------
Two faces of a sheet that share ``s`` vertices always meet in the *shared simplex* (their
common vertex, ``s = 1``, or edge, ``s = 2``). That contact is the sheet itself and is never
reported. A pair is **separate** (absent from the result) when the triangles do not meet
anywhere else, to within the tolerance. Otherwise it gets exactly one kind:

``PENETRATING``
    Not coplanar, each triangle strictly straddles the other's plane (it has vertices on
    both sides farther than ``tol``) and the intervals the two triangles cut on the line
    where the planes meet overlap by more than ``tol``. With one shared vertex ``v`` both
    intervals contain the parameter of ``v`` (``v`` lies on both planes, hence on the
    line), so their intersection is a segment that starts at ``v``; an overlap longer
    than ``tol`` is exactly "the triangles cross beyond the shared point". Edge-adjacent
    faces (``s = 2``) never get this kind: away from the coplanar case their planes meet
    on the shared edge's line and the triangles meet in the shared edge only.
``TOUCHING``
    Not coplanar, the triangles meet beyond the shared simplex, but not by crossing: a
    vertex on the other's face or edge, an edge lying on the other's face, an overlap of
    the intervals of at most ``tol``; or coplanar and the projections meet with a
    separation depth (below) of at most ``tol`` (edge on edge, vertex on edge). Not a
    collision.
``COPLANAR_OVERLAP``
    Every vertex of one triangle lies within ``tol`` of the other's plane and their
    projections onto that plane overlap by more than ``tol`` (stacked layers of a
    flat-folded state). Reported apart: it is not a penetration in the zero-thickness
    model, but layers that stack need a layer order to be physical. Edge-adjacent faces
    folded flat onto each other (``rho = ±pi``) get this kind too.
``FOLDED_THROUGH``
    (Only from :func:`find_intersections` on a ``Pattern``.) An edge-adjacent pair whose
    crease is assigned M or V and whose fold angle, read in the assignment's cropped range
    (:func:`rigidfold.constraints.cropped_fold_angles`), is beyond ``±pi``: one face has
    swung through the other. Geometry alone cannot see this (a valley past ``pi`` looks
    like a legal mountain), which is why it needs the assignment.

``depth`` (length, the sheet's unit), per kind:

- ``PENETRATING``: ``min(overlap, straddle_1, straddle_2)``, where ``overlap`` is the
  length of the segment in which the triangles cross (the interval overlap) and
  ``straddle_k = min(max_i d_ki, -min_i d_ki)`` is how far triangle ``k`` reaches through
  the other's plane on its minority side (``d_ki`` the signed distances of its vertices to
  the other plane). Each of the three vanishes on one part of the boundary of the
  penetrating set (sliding apart along the line; pulling either triangle out of the
  other's plane), so ``depth`` is continuous, positive inside and > ``tol`` whenever
  reported.
- ``COPLANAR_OVERLAP``: the in-plane separation depth: the smallest shift, within the
  plane, that separates the two projected triangles (for two convex polygons the minimum
  over the six edge normals of the overlap of the projections; separating-axis theorem).
- ``FOLDED_THROUGH``: ``min(h_1, h_2) * sin(min(|rho| - pi, pi/2))`` with ``h_k`` the height
  of face ``k`` over the crease: how far the lower face's apex has gone past the other
  face's plane.
- ``TOUCHING``: 0.

Tolerances
----------
Every threshold derives from one dimensionless ``eps`` (default ``1e-9``) and a per-pair
length scale ``L`` = the longest edge of the two triangles; ``tol = eps * L``. So verdicts
are invariant under rigid motions and uniform scaling.

- A signed distance ``|d| <= tol`` of a vertex to the other triangle's plane is snapped to
  0 (the vertex is *on* the plane). A vertex the two faces share by index is set to exactly
  0 (it lies on both planes by construction).
- Interval overlap and in-plane separation depth: ``> tol`` is a crossing / overlap,
  ``[-tol, tol]`` is touching, ``< -tol`` is separate.
- Coplanar: all three distances of one triangle to the other's plane snapped to 0.
- Degenerate triangles: a triangle's plane is taken from its best-conditioned corner
  (largest sine of the corner angle); if that sine is below ``48 u / eps`` (``u`` the unit
  round-off, 5.3e-6 at the default ``eps``) the computed normal is not accurate enough for
  the distance test at ``tol`` (its angular error is about ``6 u / sine``, over distances
  of up to ~4 L), so pairs with such a face are not classified; they are returned in
  :attr:`Contacts.degenerate` instead. Zero-area faces (collapsed digons) land there.
  Needles (one very short edge) are fine: they have a corner near 90 degrees.
- Broad phase: :func:`find_intersections` pads every box by ``eps * L_max`` (the longest
  edge of the mesh) so that no pair within ``tol`` of touching is missed.

Limits: rounding still matters *at* the thresholds (a configuration whose overlap is
``tol`` to 1e-16 relative may be called either way); the verdict is a robust answer for
the input perturbed by less than ``tol``, not an exact-arithmetic one. A static test
cannot see a sheet that has passed *through* itself along a single straight crease (two
half-planes on a line never intersect beyond it): only ``FOLDED_THROUGH`` on an M/V
crease reveals that, and creases assigned F, U or J are not checked.

Examples
--------
Two unit triangles linked like a chain:

>>> import numpy as np
>>> V = np.array([[-1., 0, -1], [1, 0, -1], [0, 0, 1],
...               [0., -1, 0.2], [0, 1, 0.2], [0, 0, -2]])
>>> c = find_intersections(V, np.array([[0, 1, 2], [3, 4, 5]]))
>>> c.pairs.tolist(), [ContactKind(k).name for k in c.kind], c.depth.round(6).tolist()
([[0, 1]], ['PENETRATING'], [1.0])
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _jit
from .errors import InputError
from .pattern import Pattern

__all__ = [
    "ContactChecker",
    "ContactKind",
    "Contacts",
    "DEFAULT_EPS",
    "candidate_pairs",
    "classify_pairs",
    "find_intersections",
    "shared_vertex_counts",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEFAULT_EPS = 1e-9
"""Default relative tolerance (times the pair's longest edge)."""

_UNIT_ROUNDOFF = np.finfo(np.float64).eps / 2.0
_EPS_RANGE = (1e-13, 1e-2)
_BROAD_CHUNK = 1 << 21      # expanded sweep candidates per numpy chunk
_NARROW_CHUNK = 1 << 16     # pairs classified per numpy chunk
#: The compiled broad phase and pre-filter (rigidfold._jit) for sheets of at least this
#: many faces when numba is installed (None: never); the numpy code otherwise (the same
#: pairs and verdicts: tests/test_jit.py)
_JIT_MIN_FACES: int | None = _jit.MIN_FACES if _jit.AVAILABLE else None


def _jit_for(n_faces: int) -> bool:
    return _jit.wanted(n_faces, _JIT_MIN_FACES, floor=2)     # pairs need two faces


# internal verdict codes besides the ContactKind values
_SEPARATE = 0
_DEGENERATE = -1


class ContactKind(IntEnum):
    """What a reported pair does (see the module docstring for exact definitions)."""

    PENETRATING = 1
    TOUCHING = 2
    COPLANAR_OVERLAP = 3
    FOLDED_THROUGH = 4


def _frozen(a: ArrayLike, dtype: Any) -> NDArray:
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Contacts:
    """Pairs of faces that are not separate, sorted by ``pairs``.

    Attributes
    ----------
    pairs : (K, 2) int64
        Face indices, ``pairs[:, 0] < pairs[:, 1]``, lexicographically sorted.
    kind : (K,) int8
        :class:`ContactKind` values (``c.kind == ContactKind.PENETRATING`` works).
    shared : (K,) int8
        Number of vertices (by index) the two faces share: 0, 1 or 2.
    depth : (K,) float64
        Length in the sheet's unit; its meaning depends on the kind (module docstring).
    degenerate : (D, 2) int64
        Candidate pairs that were not classified because one face is degenerate (zero or
        nearly zero area; see the module docstring's Tolerances).
    eps : float
        The relative tolerance used.
    """

    pairs: IntArray
    kind: NDArray[np.int8]
    shared: NDArray[np.int8]
    depth: FloatArray
    degenerate: IntArray
    eps: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "pairs", _frozen(self.pairs, np.int64).reshape(-1, 2))
        object.__setattr__(self, "kind", _frozen(self.kind, np.int8))
        object.__setattr__(self, "shared", _frozen(self.shared, np.int8))
        object.__setattr__(self, "depth", _frozen(self.depth, np.float64))
        object.__setattr__(self, "degenerate",
                           _frozen(self.degenerate, np.int64).reshape(-1, 2))
        K = self.pairs.shape[0]
        for name in ("kind", "shared", "depth"):
            if getattr(self, name).shape != (K,):
                raise InputError(f"Contacts.{name} has shape {getattr(self, name).shape}, "
                                 f"expected ({K},)")

    def __len__(self) -> int:
        return int(self.pairs.shape[0])

    def of_kind(self, kind: ContactKind) -> "Contacts":
        """The contacts of one kind (same ``degenerate`` and ``eps``)."""
        m = self.kind == int(kind)
        return Contacts(self.pairs[m], self.kind[m], self.shared[m], self.depth[m],
                        self.degenerate, self.eps)

    @property
    def penetrating(self) -> IntArray:
        """(M, 2) the ``PENETRATING`` pairs."""
        return self.pairs[self.kind == ContactKind.PENETRATING]

    @property
    def collides(self) -> bool:
        """True if any pair penetrates or any crease is folded through."""
        return bool(np.isin(self.kind, (ContactKind.PENETRATING,
                                        ContactKind.FOLDED_THROUGH)).any())

    def counts(self) -> dict[str, int]:
        """Number of pairs of each kind, plus ``degenerate``."""
        out = {k.name: int((self.kind == k).sum()) for k in ContactKind}
        out["degenerate"] = int(self.degenerate.shape[0])
        return out


# ============================================================================ input checks
def _as_coords(coords: ArrayLike) -> FloatArray:
    X = np.asarray(coords, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError(f"coords must be (N, 3), got shape {X.shape}")
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"coords[{bad[0]}] is not finite: {X[bad[0]].tolist()}")
    return X


def _as_index(a: ArrayLike, name: str, width: int, bound: int, what: str) -> IntArray:
    arr = np.asarray(a)
    if arr.size == 0:
        return np.empty((0, width), dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != width or not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"{name} must be ({'F' if width == 3 else 'P'}, {width}) integers, "
                         f"got shape {arr.shape} of {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    bad = np.flatnonzero(((arr < 0) | (arr >= bound)).any(axis=1))
    if bad.size:
        r = int(bad[0])
        raise InputError(f"{name}[{r}] = {arr[r].tolist()} refers to a {what} outside "
                         f"0..{bound - 1}")
    return arr


def _check_eps(eps: float) -> float:
    eps = float(eps)
    lo, hi = _EPS_RANGE
    if not lo <= eps <= hi:
        raise InputError(f"eps must be in [{lo:g}, {hi:g}] (relative to the pair's longest "
                         f"edge), got {eps:g}")
    return eps


# ============================================================================ broad phase
def candidate_pairs(coords: ArrayLike, faces: ArrayLike, *, pad: float = 0.0) -> IntArray:
    """Pairs of triangles whose axis-aligned bounding boxes overlap (broad phase).

    Parameters
    ----------
    coords : (N, 3) float
        Vertex coordinates (any length unit).
    faces : (F, 3) int
        Triangles (vertex indices).
    pad : float, default 0
        Each box is grown by ``pad`` (same unit as ``coords``, >= 0) on every side, so boxes
        closer than ``2 * pad`` count as overlapping.

    Returns
    -------
    (P, 2) int64
        Every pair ``i < j`` of faces whose closed, padded boxes overlap on all three axes
        (touching boxes count: a flat sheet has zero-thickness boxes), lexicographically
        sorted, each once. Pairs sharing vertices are included.

    Notes
    -----
    Sort-and-sweep along the axis ``a`` on which the box minima spread over the most
    mean box extents, run inside strips of the second such axis ``b`` (a sheet is
    two-dimensional, so a plain sweep would pair every box with a whole band of the
    sheet: ~F^1.5 candidates; and a sheet folded almost flat is a stack of thin layers,
    told apart only along its thin axis: choosing by spread alone there expanded 50x the
    candidates, 0.5 s for a 10k-face Miura sheet near flat).

    1. Strips of width ``w = 2 * mean box extent along b`` (widened until the boxes make at
       most ``4 F`` (strip, box) entries); a box enters every strip its ``b``-range meets.
    2. Entries are sorted by (strip, minimum on ``a``). For the entry at sorted position
       ``k``, :func:`numpy.searchsorted` on the integer key ``strip * (F + 1) + rank(min_a)``
       finds the end of the run of entries in the same strip whose minimum is <= its
       maximum: exactly the later boxes of that strip overlapping it on ``a``. Ranks are
       integers (positions in the sorted minima), so ties and touching boxes are exact.
    3. The runs are expanded into index pairs in chunks of at most ~2M candidates (a loop
       over chunks, never over triangles), filtered by overlap on the other two axes, and a
       pair is kept only in the strip that holds ``max(min_b)`` of its two boxes (a strip
       both boxes enter), so each pair is reported once.

    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [3, 1, 0]])
    >>> candidate_pairs(V, [[0, 1, 2], [1, 3, 2], [3, 4, 5]]).tolist()
    [[0, 1], [1, 2]]
    """
    X = _as_coords(coords)
    F = _as_index(faces, "faces", 3, X.shape[0], "vertex")
    pad = float(pad)
    if not (np.isfinite(pad) and pad >= 0):
        raise InputError(f"pad must be a finite length >= 0, got {pad}")
    if F.shape[0] < 2:
        return np.empty((0, 2), dtype=np.int64)
    T = X[F]
    return _box_pairs(T.min(axis=1) - pad, T.max(axis=1) + pad)


def _box_pairs(lo: FloatArray, hi: FloatArray, sort: bool = True) -> IntArray:
    """The sweep of :func:`candidate_pairs` on given boxes ``lo``, ``hi`` (F, 3): every
    pair ``i < j`` whose closed boxes overlap on all three axes, each once;
    lexicographically sorted when ``sort``."""
    nF = lo.shape[0]
    if nF < 2:
        return np.empty((0, 2), dtype=np.int64)
    (ax, bx, cx), spread = _sweep_axes(lo, hi)
    if _jit_for(nF):
        pairs = _jit.box_pairs(lo, hi, (ax, bx, cx))
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if sort else pairs
    return _box_pairs_numpy(lo, hi, ax, bx, cx, spread, sort)


def _sweep_axes(lo: FloatArray, hi: FloatArray) -> tuple[tuple[int, int, int], FloatArray]:
    """The axes of the sweep, most discriminating first, and the spread of the minima."""
    spread = lo.max(axis=0) - lo.min(axis=0)
    # how many box widths the minima spread over: the most discriminating axes first
    # (a sheet folded almost flat has boxes thin in the stacking direction, which then
    # separates layers that the two wide axes cannot)
    extent = np.mean(hi - lo, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(spread > 0, spread / np.where(extent > 0, extent, 1.0), 0.0)
    ratio = np.where((spread > 0) & ~(extent > 0), np.inf, ratio)
    ax, bx, cx = (int(a) for a in np.lexsort((-spread, -ratio)))
    return (ax, bx, cx), spread


def _box_pairs_numpy(lo: FloatArray, hi: FloatArray, ax: int, bx: int, cx: int,
                     spread: FloatArray, sort: bool) -> IntArray:
    """:func:`_box_pairs` in numpy (no compiled kernels)."""
    nF = lo.shape[0]
    # 1. strips along b
    origin = float(lo[:, bx].min())
    width = 2.0 * float(np.mean(hi[:, bx] - lo[:, bx]))
    width = max(width, float(spread[bx]) / 4096.0)
    if not width > 0:                       # every box at the same b: one strip
        width = 1.0
    while True:
        s0 = np.floor((lo[:, bx] - origin) / width).astype(np.int64)
        s1 = np.floor((hi[:, bx] - origin) / width).astype(np.int64)
        span = s1 - s0 + 1
        if int(span.sum()) <= 4 * nF:
            break
        width *= 2.0
    box = np.repeat(np.arange(nF), span)
    strip = np.repeat(s0, span) + (np.arange(box.size) - np.repeat(np.cumsum(span) - span, span))

    # 2. sweep along a inside each strip, on exact integer keys
    U = np.sort(lo[:, ax])
    r_lo = np.searchsorted(U, lo[:, ax], side="left")
    r_hi = np.searchsorted(U, hi[:, ax], side="right") - 1
    key = strip * (nF + 1) + r_lo[box]
    order = np.argsort(key, kind="stable")
    key, box, strip = key[order], box[order], strip[order]
    end = np.searchsorted(key, strip * (nF + 1) + r_hi[box], side="right")
    count = end - np.arange(box.size) - 1

    # 3. expand in chunks, filter, keep each pair in one strip only
    csum = np.cumsum(count)
    cuts = np.searchsorted(csum, np.arange(_BROAD_CHUNK, int(csum[-1]) + 1, _BROAD_CHUNK),
                           side="right")
    bounds = np.unique(np.concatenate([[0], cuts, [box.size]]))
    # the strip holding max(min_b) of a pair is max(s0) of its boxes (floor of an
    # increasing, correctly rounded map is monotone)
    lob, hib = np.ascontiguousarray(lo[:, bx]), np.ascontiguousarray(hi[:, bx])
    loc, hic = np.ascontiguousarray(lo[:, cx]), np.ascontiguousarray(hi[:, cx])
    out_i, out_j = [], []
    for k0, k1 in zip(bounds[:-1], bounds[1:]):
        c = count[k0:k1]
        total = int(c.sum())
        if total == 0:
            continue
        kk = np.repeat(np.arange(k0, k1), c)
        mm = kk + 1 + (np.arange(total) - np.repeat(np.cumsum(c) - c, c))
        i, j = box[kk], box[mm]
        ok = ((lob[j] <= hib[i]) & (lob[i] <= hib[j]) & (loc[j] <= hic[i])
              & (loc[i] <= hic[j]) & (np.maximum(s0[i], s0[j]) == strip[kk]))
        out_i.append(i[ok])
        out_j.append(j[ok])
    if not out_i:
        return np.empty((0, 2), dtype=np.int64)
    i = np.concatenate(out_i)
    j = np.concatenate(out_j)
    pairs = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if sort else pairs


def shared_vertex_counts(faces: ArrayLike, pairs: ArrayLike) -> NDArray[np.int8]:
    """(P,) number of vertex indices the two faces of each pair have in common."""
    F = np.asarray(faces, dtype=np.int64)
    pr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    inA, _ = _shared_masks(F[pr[:, 0]], F[pr[:, 1]])
    return (inA[:, 0].astype(np.int8) + inA[:, 1] + inA[:, 2]).astype(np.int8)


# ============================================================================ narrow phase
# numpy reductions over a length-3 axis are ~20x slower than three column operations, so
# the hot paths below spell them out.
def _any3(b: NDArray[np.bool_]) -> NDArray[np.bool_]:
    return b[:, 0] | b[:, 1] | b[:, 2]


def _all3(b: NDArray[np.bool_]) -> NDArray[np.bool_]:
    return b[:, 0] & b[:, 1] & b[:, 2]


def _max3(a: FloatArray) -> FloatArray:
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _min3(a: FloatArray) -> FloatArray:
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product over the last axis (length 2 or 3), broadcasting the leading ones."""
    out = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    if a.shape[-1] == 3:
        out += a[..., 2] * b[..., 2]
    return out


def _shared_masks(fa: IntArray, fb: IntArray) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``inA[p, i]``: vertex i of face a is a vertex of face b (by index); and ``inB``."""
    inA = np.zeros(fa.shape, dtype=bool)
    inB = np.zeros(fb.shape, dtype=bool)
    for i in range(3):
        for j in range(3):
            e = fa[:, i] == fb[:, j]
            inA[:, i] |= e
            inB[:, j] |= e
    return inA, inB


def _planes(T: FloatArray, min_sine: float) -> tuple[FloatArray, FloatArray, FloatArray,
                                                      NDArray[np.bool_]]:
    """Unit normal (P, 3), a point on the plane (P, 3), area (P,) and non-degenerate flag.

    The normal is the cross product at the corner whose angle has the largest sine (the
    best-conditioned one); all three corners give the same CCW front normal in exact
    arithmetic.
    """
    if _jit_for(T.shape[0]):
        return _jit.face_geometry(T, min_sine)[:4]
    e_next = np.roll(T, -1, axis=1) - T
    e_prev = np.roll(T, 1, axis=1) - T
    c = np.cross(e_next, e_prev)
    cn = np.linalg.norm(c, axis=2)
    lens = np.linalg.norm(e_next, axis=2) * np.linalg.norm(e_prev, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        sine = np.where(lens > 0, cn / np.where(lens > 0, lens, 1.0), 0.0)
    k = np.argmax(sine, axis=1)
    r = np.arange(T.shape[0])
    ok = sine[r, k] >= min_sine
    norm = np.where(ok, cn[r, k], 1.0)
    n = np.where(ok[:, None], c[r, k] / norm[:, None], 0.0)
    return n, T[r, k], 0.5 * cn[r, k], ok


def _interval(d: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Interval a triangle cuts on the planes' line: parameters of its zero set.

    ``d`` (P, 3) snapped signed distances of its vertices to the other plane, ``t`` (P, 3)
    their parameters along the line direction. Candidates: vertices with ``d == 0`` and the
    crossing of every edge whose ends have opposite signs.
    """
    lo = np.full(d.shape[0], np.inf)
    hi = np.full(d.shape[0], -np.inf)
    for i in range(3):
        j = (i + 1) % 3
        di, dj, ti, tj = d[:, i], d[:, j], t[:, i], t[:, j]
        at_v = di == 0
        lo = np.where(at_v, np.minimum(lo, ti), lo)
        hi = np.where(at_v, np.maximum(hi, ti), hi)
        cross = di * dj < 0
        with np.errstate(invalid="ignore", divide="ignore"):
            tc = ti + (tj - ti) * (di / np.where(cross, di - dj, 1.0))
        lo = np.where(cross, np.minimum(lo, tc), lo)
        hi = np.where(cross, np.maximum(hi, tc), hi)
    return lo, hi


def _in_plane_basis(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Orthonormal (u, v) spanning the plane of unit normal n, each (P, 3)."""
    axis = np.argmin(np.abs(n), axis=1)
    e = np.zeros_like(n)
    e[np.arange(n.shape[0]), axis] = 1.0
    u = np.cross(n, e)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(n, u)


def _separation_depth_2d(A2: FloatArray, B2: FloatArray) -> FloatArray:
    """Min over the six edge normals of the overlap of the projections, (P,).

    Negative when the triangles are apart (minus the largest gap along an edge normal),
    ~0 when they touch, positive when they overlap (the in-plane translation depth).
    Zero-length projected edges give no axis.
    """
    best = np.full(A2.shape[0], np.inf)
    for T in (A2, B2):
        for k in range(3):
            e = T[:, (k + 1) % 3] - T[:, k]                      # (P, 2)
            w = np.stack([-e[:, 1], e[:, 0]], axis=1)
            wl = np.hypot(w[:, 0], w[:, 1])
            valid = wl > 0
            w /= np.where(valid, wl, 1.0)[:, None]
            pa = _dot(A2, w[:, None, :])                         # (P, 3)
            pb = _dot(B2, w[:, None, :])
            ov = np.minimum(_max3(pa), _max3(pb)) - np.maximum(_min3(pa), _min3(pb))
            best = np.where(valid, np.minimum(best, ov), best)
    return best


def _shared_rays_collinear(A2: FloatArray, B2: FloatArray, inA: NDArray[np.bool_],
                           inB: NDArray[np.bool_], tol: FloatArray) -> NDArray[np.bool_]:
    """For coplanar pairs with one shared vertex: do they leave it along a common ray?

    Each triangle lies in the angular sector of its corner at the shared vertex ``v``, so
    two such triangles whose sectors meet only at their boundaries meet beyond ``v`` iff an
    edge of one from ``v`` runs along an edge of the other from ``v`` (same direction;
    the shorter one's tip within ``tol`` of the longer one's line).
    """
    r = np.arange(A2.shape[0])
    ia, ib = np.argmax(inA, axis=1), np.argmax(inB, axis=1)
    out = np.zeros(A2.shape[0], dtype=bool)
    for da in (1, 2):
        ra = A2[r, (ia + da) % 3] - A2[r, ia]
        for db in (1, 2):
            rb = B2[r, (ib + db) % 3] - B2[r, ib]
            dot = _dot(ra, rb)
            crs = np.abs(ra[:, 0] * rb[:, 1] - ra[:, 1] * rb[:, 0])
            longest = np.maximum(np.hypot(ra[:, 0], ra[:, 1]), np.hypot(rb[:, 0], rb[:, 1]))
            out |= (dot > 0) & (crs <= tol * longest)
    return out


def _face_planes(X: FloatArray, F: IntArray, eps: float) -> tuple[FloatArray, ...]:
    """Per face: unit normal (F, 3), plane point (F, 3), area, longest edge, usable flag."""
    T = X[F]
    n, r, area, ok = _planes(T, 48.0 * _UNIT_ROUNDOFF / eps)
    longest = np.linalg.norm(np.roll(T, -1, axis=1) - T, axis=2).max(axis=1)
    return n, r, area, longest, ok


def _classify_chunk(A: FloatArray, B: FloatArray, inA: NDArray[np.bool_],
                    inB: NDArray[np.bool_], planesA: tuple[FloatArray, ...],
                    planesB: tuple[FloatArray, ...], eps: float
                    ) -> tuple[NDArray[np.int8], FloatArray]:
    """Verdict code and depth for pairs of triangles ``A``, ``B`` (P, 3, 3).

    ``inA[p, i]``: vertex i of A is shared (by index) with B; likewise ``inB``.
    ``planesA``/``planesB``: the :func:`_face_planes` rows of each pair's two faces.
    """
    P = A.shape[0]
    kind = np.zeros(P, dtype=np.int8)
    depth = np.zeros(P)
    nA, rA, areaA, LA, okA = planesA
    nB, rB, areaB, LB, okB = planesB
    tol = eps * np.maximum(LA, LB)
    ok = okA & okB
    kind[~ok] = _DEGENERATE

    dA = _dot(A - rB[:, None, :], nB[:, None, :])     # A's vertices to B's plane, (P, 3)
    dB = _dot(B - rA[:, None, :], nA[:, None, :])
    dA[inA | (np.abs(dA) <= tol[:, None])] = 0.0      # shared: exactly on; else snap
    dB[inB | (np.abs(dB) <= tol[:, None])] = 0.0
    shared = inA[:, 0].astype(np.int64) + inA[:, 1] + inA[:, 2]

    # A triangle with no sign change whose vertices on the other plane are all shared
    # meets that plane, hence the other triangle, in shared vertices only: separate.
    # (This includes a triangle strictly on one side.)
    posA, negA, posB, negB = _any3(dA > 0), _any3(dA < 0), _any3(dB > 0), _any3(dB < 0)
    zA, zB = dA == 0, dB == 0
    trivial = ((~(posA & negA) & ~_any3(zA & ~inA)) | (~(posB & negB) & ~_any3(zB & ~inB)))
    flatA, flatB = _all3(zA), _all3(zB)
    live = ok & ~trivial
    D = np.cross(nA, nB)
    Dn = np.sqrt(_dot(D, D))
    coplanar = live & (flatA | flatB | (Dn == 0))
    line = live & ~coplanar

    # ---- planes cross: Möller's intervals on the common line
    if line.any():
        m = np.flatnonzero(line)
        Dh = D[m] / Dn[m, None]
        o = A[m, :1, :]                         # pair-local origin: translation invariance
        loA, hiA = _interval(dA[m], _dot(A[m] - o, Dh[:, None, :]))
        loB, hiB = _interval(dB[m], _dot(B[m] - o, Dh[:, None, :]))
        overlap = np.minimum(hiA, hiB) - np.maximum(loA, loB)
        strA = np.minimum(_max3(dA[m]), -_min3(dA[m]))   # > 0 iff A straddles B's plane
        strB = np.minimum(_max3(dB[m]), -_min3(dB[m]))
        t, s = tol[m], shared[m]
        pen = (strA > 0) & (strB > 0) & (overlap > t) & (s < 2)
        touch = ~pen & (overlap >= -t) & ((s == 0) | ((s == 1) & (overlap > t)))
        kind[m[pen]] = ContactKind.PENETRATING
        kind[m[touch]] = ContactKind.TOUCHING
        depth[m[pen]] = np.minimum(overlap, np.minimum(strA, strB))[pen]

    # ---- coplanar: separating axes in the plane of the triangle the other lies in
    if coplanar.any():
        m = np.flatnonzero(coplanar)
        useB = flatA[m] & (~flatB[m] | (areaB[m] > areaA[m]))
        n = np.where(useB[:, None], nB[m], nA[m])
        u, v = _in_plane_basis(n)
        o = A[m, :1, :]
        Am, Bm = A[m] - o, B[m] - o
        A2 = np.stack([_dot(Am, u[:, None, :]), _dot(Am, v[:, None, :])], axis=-1)
        B2 = np.stack([_dot(Bm, u[:, None, :]), _dot(Bm, v[:, None, :])], axis=-1)
        sep = _separation_depth_2d(A2, B2)
        t, s = tol[m], shared[m]
        over = sep > t
        meet = ~over & (sep >= -t)
        touch = meet & (s == 0)
        one = np.flatnonzero(meet & (s == 1))
        if one.size:
            touch[one] = _shared_rays_collinear(A2[one], B2[one], inA[m[one]], inB[m[one]],
                                                t[one])
        kind[m[over]] = ContactKind.COPLANAR_OVERLAP
        kind[m[touch]] = ContactKind.TOUCHING
        depth[m[over]] = sep[over]
    return kind, depth


def classify_pairs(coords: ArrayLike, faces: ArrayLike, pairs: ArrayLike, *,
                   eps: float = DEFAULT_EPS) -> Contacts:
    """Classify pairs of triangles of one sheet: penetrating, touching, coplanar overlap.

    Parameters
    ----------
    coords : (N, 3) float
        Vertex coordinates (any length unit; ``depth`` is in the same unit).
    faces : (F, 3) int
        Triangles. Orientation does not matter.
    pairs : (P, 2) int
        Face index pairs to test (any order; each is reported as ``i < j``). Vertices the
        two faces share *by index* are known to lie on both planes; vertices that merely
        coincide (a cut, copies of a split vertex) are treated by geometry and come out
        as touching.
    eps : float, default 1e-9
        Relative tolerance: ``tol = eps * L`` with ``L`` the longest edge of the pair.
        Must be in ``[1e-13, 1e-2]``.

    Returns
    -------
    Contacts
        The pairs that are not separate, with kind (never ``FOLDED_THROUGH`` here),
        shared-vertex count and depth; pairs with a degenerate face in ``degenerate``.
        Exact semantics in the module docstring.

    Notes
    -----
    Möller's interval test (Möller 1997, "A fast triangle-triangle intersection test"),
    written from its geometry: with ``d`` the snapped signed distances of a triangle's
    vertices to the other plane, its part on that plane is the convex hull of its
    vertices with ``d = 0`` and of the crossings of its sign-changing edges, a segment on
    the line ``x0 + t D``, ``D = n1 x n2``; the triangles meet iff those two segments do.
    Parameters are true lengths (``D`` normalised) measured from a pair-local origin.
    A pair is dropped early when one triangle meets the other's plane in shared vertices
    only, or not at all (no sign change, every vertex with ``d = 0`` shared). Coplanar
    pairs are decided in 2D by separating axes (the six edge normals); with one shared
    vertex, touching beyond it means leaving it along a common ray. Plane normals are
    computed once per face. Fully vectorised: pairs are processed in numpy chunks of
    65536.

    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [4, 0, 0], [0, 4, 0], [1, 1, 0], [2, 1, 1], [1, 2, 1]])
    >>> c = classify_pairs(V, [[0, 1, 2], [3, 4, 5]], [[0, 1]])
    >>> ContactKind(int(c.kind[0])).name     # a vertex resting on the other's face
    'TOUCHING'
    """
    eps = _check_eps(eps)
    X = _as_coords(coords)
    F = _as_index(faces, "faces", 3, X.shape[0], "vertex")
    pr = _as_index(pairs, "pairs", 2, F.shape[0], "face")
    pr = np.stack([np.minimum(pr[:, 0], pr[:, 1]), np.maximum(pr[:, 0], pr[:, 1])], axis=1)
    same = np.flatnonzero(pr[:, 0] == pr[:, 1])
    if same.size:
        raise InputError(f"pairs[{same[0]}] pairs face {pr[same[0], 0]} with itself")
    kinds, depths, shareds = [], [], []
    used = np.unique(pr)
    planes = _face_planes(X, F[used], eps)
    for k0 in range(0, pr.shape[0], _NARROW_CHUNK):
        p = pr[k0:k0 + _NARROW_CHUNK]
        fa, fb = F[p[:, 0]], F[p[:, 1]]
        inA, inB = _shared_masks(fa, fb)
        ia, ib = np.searchsorted(used, p[:, 0]), np.searchsorted(used, p[:, 1])
        k, d = _classify_chunk(X[fa], X[fb], inA, inB, tuple(q[ia] for q in planes),
                               tuple(q[ib] for q in planes), eps)
        kinds.append(k)
        depths.append(d)
        shareds.append((inA[:, 0].astype(np.int8) + inA[:, 1] + inA[:, 2]).astype(np.int8))
    if not kinds:
        e = np.empty(0)
        return Contacts(np.empty((0, 2)), e, e, e, np.empty((0, 2)), eps)
    kind = np.concatenate(kinds)
    depth = np.concatenate(depths)
    shared = np.concatenate(shareds)
    keep = kind > 0
    order = np.lexsort((pr[keep, 1], pr[keep, 0]))
    return Contacts(pr[keep][order], kind[keep][order], shared[keep][order],
                    depth[keep][order], pr[kind == _DEGENERATE], eps)


# ============================================================================ whole sheet
def _folded_through(pattern: Pattern, eps: float) -> tuple[IntArray, FloatArray]:
    """Edge-adjacent face pairs whose M/V crease is folded past ±pi, and their depth."""
    from .constraints import cropped_fold_angles

    ef = pattern.edges_faces
    a = pattern.edges_assignment
    cand = np.flatnonzero((ef[:, 1] >= 0) & ((a == "M") | (a == "V")))
    if cand.size == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    X = pattern.vertices_coords
    rho = cropped_fold_angles(pattern, X)[cand]
    past = np.abs(rho) - np.pi
    ell = pattern.edge_lengths[cand]
    area = pattern.face_areas[ef[cand]]                        # (E', 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(ell[:, None] > 0, 2.0 * area / np.where(ell > 0, ell, 1.0)[:, None], 0.0)
    depth = h.min(axis=1) * np.sin(np.clip(past, 0.0, np.pi / 2))
    Fv = pattern.faces_vertices
    T = X[Fv[ef[cand]].reshape(-1, 3)].reshape(-1, 2, 3, 3)
    L = np.linalg.norm(np.roll(T, -1, axis=2) - T, axis=3).max(axis=(1, 2))
    hit = (past > 0) & (depth > eps * L)
    fp = np.sort(ef[cand[hit]], axis=1)
    return fp, depth[hit]


def find_intersections(pattern_or_coords: Pattern | ArrayLike, faces: ArrayLike | None = None,
                       *, eps: float = DEFAULT_EPS, include_adjacent: bool = True) -> Contacts:
    """All contacts between the faces of one sheet: broad phase + classification.

    Parameters
    ----------
    pattern_or_coords : Pattern or (N, 3) float
        The sheet in its current state, or its vertex coordinates.
    faces : (F, 3) int, optional
        Required with coordinates, not allowed with a Pattern.
    eps : float, default 1e-9
        Relative tolerance (module docstring, Tolerances).
    include_adjacent : bool, default True
        Also test vertex-adjacent pairs (sharing one vertex) for crossing beyond the shared
        vertex. Edge-adjacent pairs are never tested geometrically here (they can only
        meet beyond their edge when folded flat onto each other); the fold angle covers
        them (``FOLDED_THROUGH`` below).

    Returns
    -------
    Contacts
        Pairs that are not separate. With a Pattern, also every edge-adjacent pair whose
        M/V crease is folded past ``±pi`` (kind ``FOLDED_THROUGH``, ``shared = 2``);
        with bare coordinates there is no assignment and no such entry.

    Notes
    -----
    Boxes are padded by ``eps * L_max`` (the mesh's longest edge) so the broad phase keeps
    every pair the classification could call touching. A collision in the sense of
    METHOD.md §5 is ``PENETRATING`` (or ``FOLDED_THROUGH``); ``Contacts.collides`` says
    whether there is any.

    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> len(find_intersections(V, [[0, 1, 2], [0, 2, 3]]))      # a flat square: nothing
    0
    """
    eps = _check_eps(eps)
    pattern: Pattern | None = None
    if isinstance(pattern_or_coords, Pattern):
        if faces is not None:
            raise InputError("faces must not be given with a Pattern (it has its own)")
        pattern = pattern_or_coords
        X, F = pattern.vertices_coords, pattern.faces_vertices
    else:
        if faces is None:
            raise InputError("faces (F, 3) is required when coordinates are given")
        X = _as_coords(pattern_or_coords)
        F = _as_index(faces, "faces", 3, X.shape[0], "vertex")
    if F.shape[0]:
        T = X[F]
        Lmax = float(np.linalg.norm(np.roll(T, -1, axis=1) - T, axis=2).max())
    else:
        Lmax = 0.0
    pairs = candidate_pairs(X, F, pad=eps * Lmax)
    shared = shared_vertex_counts(F, pairs)
    keep = shared < 2 if include_adjacent else shared == 0
    c = classify_pairs(X, F, pairs[keep], eps=eps)
    if pattern is None:
        return c
    fp, fd = _folded_through(pattern, eps)
    if fp.shape[0] == 0:
        return c
    pairs_all = np.concatenate([c.pairs, fp])
    order = np.lexsort((pairs_all[:, 1], pairs_all[:, 0]))
    return Contacts(pairs_all[order],
                    np.concatenate([c.kind, np.full(fp.shape[0], ContactKind.FOLDED_THROUGH,
                                                    dtype=np.int8)])[order],
                    np.concatenate([c.shared, np.full(fp.shape[0], 2, dtype=np.int8)])[order],
                    np.concatenate([c.depth, fd])[order], c.degenerate, eps)


# ============================================================================ many states
def _incident_pairs(F: IntArray, n_vertices: int) -> IntArray:
    """(Q, 2) every pair ``i < j`` of faces with a vertex index in common, sorted, once."""
    corner_face = np.repeat(np.arange(F.shape[0], dtype=np.int64), 3)
    order = np.argsort(F.ravel(), kind="stable")
    v, f = F.ravel()[order], corner_face[order]
    start = np.flatnonzero(np.r_[True, v[1:] != v[:-1]])
    end = np.repeat(np.r_[start[1:], v.size], np.diff(np.r_[start, v.size]))
    # every (earlier, later) pair of positions within a vertex's run of faces
    count = end - np.arange(v.size) - 1
    total = int(count.sum())
    if total == 0:
        return np.empty((0, 2), dtype=np.int64)
    i = np.repeat(np.arange(v.size), count)
    j = i + 1 + (np.arange(total) - np.repeat(np.cumsum(count) - count, count))
    fi, fj = f[i], f[j]
    pairs = np.stack([np.minimum(fi, fj), np.maximum(fi, fj)], axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0)


class _Columns:
    """Per-state columns for the pre-filter: coordinates, face normals and plane points
    as separate contiguous arrays, and each face's ``eps * longest edge``."""

    def __init__(self, X: FloatArray, n: FloatArray, r: FloatArray,
                 tol_face: FloatArray) -> None:
        self.x, self.y, self.z = (np.ascontiguousarray(X[:, k]) for k in range(3))
        self.n = [np.ascontiguousarray(n[:, k]) for k in range(3)]
        self.r = [np.ascontiguousarray(r[:, k]) for k in range(3)]
        self.tol_face = tol_face

    def one_side(self, verts: IntArray, face: IntArray, fa: IntArray, fb: IntArray
                 ) -> NDArray[np.bool_]:
        """(m,) every vertex ``verts[p]`` (m, k) is farther than the pair's tol from the
        plane of ``face[p]``, all on the same side. The signed distance is computed as
        ``_classify_chunk`` computes it (``_dot(A - rB, nB)``, in the same order), so
        its snapped sign is the one that test reads; the pair's tol is
        ``eps * max(longest[fa], longest[fb])`` as there."""
        if face.size == 0:
            return np.zeros(0, dtype=bool)
        nx, ny, nz = (c[face] for c in self.n)
        rx, ry, rz = (c[face] for c in self.r)
        tol = np.maximum(self.tol_face[fa], self.tol_face[fb])
        above = np.ones(face.size, dtype=bool)
        below = np.ones(face.size, dtype=bool)
        for k in range(verts.shape[1]):
            v = verts[:, k]
            d = (self.x[v] - rx) * nx + (self.y[v] - ry) * ny
            d += (self.z[v] - rz) * nz
            above &= d > tol
            below &= d < -tol
        return above | below


class ContactChecker:
    """:func:`find_intersections` for many states of one sheet, with the work that does
    not depend on the state done once.

    ``ContactChecker(pattern)(X)`` returns exactly what
    ``find_intersections(pattern.with_coords(X), eps=eps, include_adjacent=...)``
    returns (the same pairs, kinds, shared counts, depths bit for bit, the same
    ``degenerate`` list); ``ContactChecker((faces, n_vertices))(X)`` what
    ``find_intersections(X, faces, ...)`` returns. It is the check of
    :func:`rigidfold.motion_collisions.fold_with_collisions`, which calls it for every
    state of a path.

    Parameters
    ----------
    pattern : Pattern or (faces, n_vertices)
        The sheet (its topology and assignment; its coordinates are not used), or
        triangles ``(F, 3)`` int and the number of vertices.
    eps : float, default 1e-9
        Relative tolerance (module docstring, Tolerances).
    include_adjacent : bool, default True
        As for :func:`find_intersections`.

    Notes
    -----
    Done once: the pairs of faces that share a vertex index (they always are broad-phase
    candidates: their boxes share that vertex), their shared counts and shared-vertex
    masks, and the M/V creases checked for ``FOLDED_THROUGH``. Per state:

    1. face planes, longest edges and padded boxes of every face (the arithmetic of
       :func:`classify_pairs` and :func:`candidate_pairs`, row by row);
    2. the broad phase for pairs without a common vertex: the sweep of
       :func:`candidate_pairs` on those boxes, less the pairs known from the topology;
    3. a pre-filter with the classification's own first test (one triangle meets the
       other's plane in shared vertices only, or not at all: separate), computed with
       the same expressions on the same inputs, so it drops exactly the pairs the
       classification would call separate at that test; the rest go through the full
       classification (:func:`classify_pairs`' chunk, row-wise, so each row's verdict
       and depth are those :func:`classify_pairs` computes);
    4. ``FOLDED_THROUGH`` from the fold angles of the M/V creases only (on a large
       sheet, only those a compiled pass finds can be past ±pi).

    The equivalence with :func:`find_intersections` is tested on real fold paths and on
    random motions (tests/test_intersect_checker.py).

    >>> import numpy as np
    >>> V = np.array([[-1., 0, -1], [1, 0, -1], [0, 0, 1],
    ...               [0., -1, 0.2], [0, 1, 0.2], [0, 0, -2]])
    >>> check = ContactChecker((np.array([[0, 1, 2], [3, 4, 5]]), 6))
    >>> check(V).pairs.tolist(), check(V + 5.0).pairs.tolist()
    ([[0, 1]], [[0, 1]])
    """

    def __init__(self, pattern: Pattern | tuple[ArrayLike, int], *,
                 eps: float = DEFAULT_EPS, include_adjacent: bool = True) -> None:
        self.eps = _check_eps(eps)
        self.include_adjacent = bool(include_adjacent)
        self.pattern: Pattern | None = None
        if isinstance(pattern, Pattern):
            self.pattern = pattern
            F, self.n_vertices = pattern.faces_vertices, pattern.n_vertices
        else:
            faces, n_vertices = pattern
            self.n_vertices = int(n_vertices)
            F = _as_index(faces, "faces", 3, self.n_vertices, "vertex")
        self.faces = np.ascontiguousarray(F, dtype=np.int64)
        self._face_columns = [np.ascontiguousarray(self.faces[:, k]) for k in range(3)]
        adj = _incident_pairs(self.faces, self.n_vertices)
        s = shared_vertex_counts(self.faces, adj)
        tested = adj[s < 2] if self.include_adjacent else adj[:0]
        self._adj = tested
        inA, inB = _shared_masks(self.faces[tested[:, 0]], self.faces[tested[:, 1]])
        self._adj_masks = (inA, inB)
        self._adj_shared = (inA[:, 0].astype(np.int8) + inA[:, 1] + inA[:, 2]).astype(np.int8)
        # the two vertices of each face that are not the shared one (pairs of faces
        # with a repeated vertex index, if any, skip the pre-filter)
        simple = (inA.sum(axis=1) == 1) & (inB.sum(axis=1) == 1)
        self._adj_simple = np.flatnonzero(simple)
        self._adj_other = np.flatnonzero(~simple)
        FA, FB = self.faces[tested[simple, 0]], self.faces[tested[simple, 1]]
        self._adj_a = FA[~inA[simple]].reshape(-1, 2)
        self._adj_b = FB[~inB[simple]].reshape(-1, 2)
        self._min_sine = 48.0 * _UNIT_ROUNDOFF / self.eps
        if self.pattern is not None:
            ef, a = self.pattern.edges_faces, self.pattern.edges_assignment
            self._mv = np.flatnonzero((ef[:, 1] >= 0) & ((a == "M") | (a == "V")))
            self._mv_valley = a[self._mv] == "V"
        self.calls = 0

    # ------------------------------------------------------------------ per state
    def __call__(self, coords: ArrayLike) -> Contacts:
        """The contacts of the sheet at ``coords`` (N, 3) (see the class docstring)."""
        X = _as_coords(coords)
        if X.shape[0] != self.n_vertices:
            raise InputError(f"coords has {X.shape[0]} rows, the sheet {self.n_vertices} "
                             "vertices")
        self.calls += 1
        eps, F = self.eps, self.faces
        if F.shape[0] == 0:
            e = np.empty(0)
            c = Contacts(np.empty((0, 2)), e, e, e, np.empty((0, 2)), eps)
            return self._with_folded_through(c, X)
        T = X[F]
        if _jit_for(F.shape[0]):
            return self._call_compiled(X, T)
        # the planes of classify_pairs (_face_planes, row by row) and find_intersections'
        # pad (its longest edge is the max of these rows)
        n, r, area, ok = _planes(T, self._min_sine)
        longest = np.linalg.norm(np.roll(T, -1, axis=1) - T, axis=2).max(axis=1)
        planes = (n, r, area, longest, ok)
        pad = eps * float(longest.max())
        far = _box_pairs(T.min(axis=1) - pad, T.max(axis=1) + pad, sort=False)
        if far.shape[0]:
            common = np.zeros(far.shape[0], dtype=bool)
            for i in range(3):
                fi = self._face_columns[i][far[:, 0]]
                for j in range(3):
                    common |= fi == self._face_columns[j][far[:, 1]]
            far = far[~common]
        cols = _Columns(X, n, r, eps * longest)
        nA = self._adj.shape[0]
        pairs, okp, kind, depth = self._rows(far, ok)
        ia, ib = pairs[:, 0], pairs[:, 1]
        # pre-filter (_classify_chunk's first test, on the same expressions): a triangle
        # strictly on one side of the other's plane, but for its shared vertex
        live = okp[self._adj_simple]
        sim = self._adj_simple[live]
        a_sim, b_sim = self._adj_a[live], self._adj_b[live]
        sep = cols.one_side(a_sim, ib[sim], ia[sim], ib[sim])
        keep = ~sep
        sep2 = cols.one_side(b_sim[keep], ia[sim[keep]], ia[sim[keep]], ib[sim[keep]])
        rest_adj = sim[keep][~sep2]
        other = self._adj_other[okp[self._adj_other]]
        fr = nA + np.flatnonzero(okp[nA:])
        fF = F[pairs[fr]]                                  # (m, 2, 3)
        sep = cols.one_side(fF[:, 0], ib[fr], ia[fr], ib[fr])
        keep = ~sep
        sep2 = cols.one_side(fF[keep, 1], ia[fr[keep]], ia[fr[keep]], ib[fr[keep]])
        rest = np.concatenate([rest_adj, other, fr[keep][~sep2]])
        return self._classified(X, T, pairs, kind, depth, rest, planes, far.shape[0])

    def _rows(self, far: IntArray, ok: NDArray[np.bool_]) -> tuple:
        """The rows of a check: the vertex-adjacent pairs then ``far``; both faces
        non-degenerate; the verdicts so far (0 separate, -1 degenerate, else a
        ContactKind) and depths."""
        pairs = np.concatenate([self._adj, far])
        okp = ok[pairs[:, 0]] & ok[pairs[:, 1]]
        return pairs, okp, np.where(okp, 0, _DEGENERATE).astype(np.int8), \
            np.zeros(pairs.shape[0])

    def _classified(self, X: FloatArray, T: FloatArray, pairs: IntArray,
                    kind: NDArray[np.int8], depth: FloatArray, rest: IntArray,
                    planes: tuple, n_far: int) -> Contacts:
        """The full classification of the pairs ``rest`` the pre-filter left (rows of
        ``pairs``: the vertex-adjacent ones, then ``n_far`` others), and the result."""
        eps = self.eps
        ia, ib = pairs[:, 0], pairs[:, 1]
        nA = self._adj.shape[0]
        inA_all, inB_all = self._adj_masks
        for k0 in range(0, rest.size, _NARROW_CHUNK):
            m = rest[k0:k0 + _NARROW_CHUNK]
            pa, pb = ia[m], ib[m]
            inA = np.zeros((m.size, 3), dtype=bool)
            inB = np.zeros((m.size, 3), dtype=bool)
            is_adj = m < nA
            inA[is_adj], inB[is_adj] = inA_all[m[is_adj]], inB_all[m[is_adj]]
            k, d = _classify_chunk(T[pa], T[pb], inA, inB, tuple(q[pa] for q in planes),
                                   tuple(q[pb] for q in planes), eps)
            kind[m] = k
            depth[m] = d
        shared = np.concatenate([self._adj_shared, np.zeros(n_far, dtype=np.int8)])
        hit = np.flatnonzero(kind > 0)
        order = hit[np.lexsort((pairs[hit, 1], pairs[hit, 0]))]
        deg = np.flatnonzero(kind == _DEGENERATE)
        deg = deg[np.lexsort((pairs[deg, 1], pairs[deg, 0]))]
        c = Contacts(pairs[order], kind[order], shared[order], depth[order], pairs[deg], eps)
        return self._with_folded_through(c, X)

    def _call_compiled(self, X: FloatArray, T: FloatArray) -> Contacts:
        """:meth:`__call__` with the face planes, the broad phase, the shared-vertex
        filter, the pre-filter and the certainly-apart test of the pairs it leaves in
        compiled loops (rigidfold._jit: the same expressions, so the same planes, pairs
        and verdicts; the apart test claims only pairs apart by more than the tolerance),
        the classification of the rest as there."""
        eps = self.eps
        n, r, area, ok, longest, lo, hi = _jit.face_geometry(T, self._min_sine)
        planes = (n, r, area, longest, ok)
        pad = eps * float(longest.max())
        tol_face = eps * longest
        lo, hi = lo - pad, hi + pad
        axes, _ = _sweep_axes(lo, hi)
        far, far_live = _jit.far_pairs(lo, hi, axes, self.faces, X, n, r, tol_face, ok)
        adj, nA = self._adj, self._adj.shape[0]
        pairs, okp, kind, depth = self._rows(far, ok)
        adj_live = _jit.adjacent_live(adj, self._adj_simple, self._adj_a, self._adj_b, X,
                                      n, r, tol_face, ok)
        other = self._adj_other[okp[self._adj_other]]
        far_rest = np.flatnonzero(far_live)
        far_rest = far_rest[~_jit.apart(far[far_rest], self.faces, X, n, r, tol_face)]
        rest = np.concatenate([self._adj_simple[adj_live], other, nA + far_rest])
        return self._classified(X, T, pairs, kind, depth, rest, planes, far.shape[0])

    def _with_folded_through(self, c: Contacts, X: FloatArray) -> Contacts:
        if self.pattern is None:
            return c
        fp, fd = self._folded_through(X)
        if fp.shape[0] == 0:
            return c
        pairs_all = np.concatenate([c.pairs, fp])
        order = np.lexsort((pairs_all[:, 1], pairs_all[:, 0]))
        return Contacts(
            pairs_all[order],
            np.concatenate([c.kind, np.full(fp.shape[0], ContactKind.FOLDED_THROUGH,
                                            dtype=np.int8)])[order],
            np.concatenate([c.shared, np.full(fp.shape[0], 2, dtype=np.int8)])[order],
            np.concatenate([c.depth, fd])[order], c.degenerate, self.eps)

    def _folded_through(self, X: FloatArray) -> tuple[IntArray, FloatArray]:
        """:func:`_folded_through` computed on the M/V creases only (row by row the
        same expressions: fold angles, then lengths and areas where past ±pi).

        On a large sheet (:func:`_jit_for`) the fold angles' two terms come from one
        compiled pass that keeps only the creases whose cropped angle can be past ±pi
        (:func:`rigidfold._jit.past_pi_candidates`: the same bits, and every crease
        reported here among them); the arctangent and the rest run on those as below,
        so the same pairs and depths, and a state with none costs that pass alone
        (the 10k-face Miura's mid and end states: 2.5 ms -> 0.19 ms)."""
        from .geometry import _unit, cross

        p, cand = self.pattern, self._mv
        if cand.size == 0:
            return np.empty((0, 2), dtype=np.int64), np.empty(0)
        ef, ev, Fv = p.edges_faces, p.edges_vertices, p.faces_vertices
        # geometry.fold_angles on the candidate rows, then the assignment's crop
        if _jit_for(self.faces.shape[0]):
            rows, s, c = _jit.past_pi_candidates(X, self.faces, ev, ef, cand,
                                                 self._mv_valley)
            if rows.size == 0:
                return np.empty((0, 2), dtype=np.int64), np.empty(0)
            cand = cand[rows]
            rho = np.arctan2(s, c)
        else:
            pf = X[Fv]
            nrm = _unit(cross(pf[:, 1] - pf[:, 0], pf[:, 2] - pf[:, 0]))
            n0, n1 = nrm[ef[cand, 0]], nrm[ef[cand, 1]]
            e = _unit(X[ev[cand, 1]] - X[ev[cand, 0]])
            rho = np.arctan2(np.einsum("ij,ij->i", cross(n1, n0), e),
                             np.einsum("ij,ij->i", n0, n1))
        a = p.edges_assignment[cand]
        rho = np.where((a == "V") & (rho <= -np.pi / 2), rho + 2 * np.pi, rho)
        rho = np.where((a == "M") & (rho > np.pi / 2), rho - 2 * np.pi, rho)
        past = np.abs(rho) - np.pi
        over = np.flatnonzero(past > 0)
        if over.size == 0:
            return np.empty((0, 2), dtype=np.int64), np.empty(0)
        cand, past = cand[over], past[over]
        d = X[ev[cand, 1]] - X[ev[cand, 0]]
        ell = np.linalg.norm(d, axis=1)
        q = X[Fv[ef[cand].ravel()]]
        area = (0.5 * np.linalg.norm(cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]),
                                     axis=1)).reshape(-1, 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            h = np.where(ell[:, None] > 0, 2.0 * area / np.where(ell > 0, ell, 1.0)[:, None],
                         0.0)
        depth = h.min(axis=1) * np.sin(np.clip(past, 0.0, np.pi / 2))
        Tq = q.reshape(-1, 2, 3, 3)
        L = np.linalg.norm(np.roll(Tq, -1, axis=2) - Tq, axis=3).max(axis=(1, 2))
        hit = depth > self.eps * L
        return np.sort(ef[cand[hit]], axis=1), depth[hit]
