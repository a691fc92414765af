"""Strokes of a crease-pattern drawing -> planar graph -> :class:`~rigidfold.pattern.Pattern`.

The SVG reader (:func:`rigidfold.svgread.read_svg`) hands its straight stroke segments
here: points are snapped, crossings and T-junctions split, overlapping strokes merged,
the sheet found inside the border, its faces rebuilt and triangulated, and cuts opened.

Decisions
---------
- **Snapping.** Points (endpoints, crossings, an endpoint near another segment) closer
  than ``snap_rel`` times the diagonal of the drawing's bounding box are one vertex
  (:class:`SvgTolerances`). By default ``snap_rel`` depends on the file: for a drawn
  file it is chosen from the drawing (:func:`choose_snap`: ``1e-4``, 0.1 mm on a 1 m
  sheet, moved into the clear gap between the distances of line ends meant to meet and
  those of real features), but ``1e-9`` (rounding only) for a *lossless* file, one whose
  every line carries ``data-assignment`` as this module writes it: its coordinates are
  exact, and a drawing-sized tolerance could merge the fine features of a large design
  (a 1e-4 snap is 0.2 mm on a 1.5 m sheet). A vertex takes the exact coordinates of one
  point of its cluster: a point on the border first (a border end, a crossing with or
  T-junction on a border line), then a point on a line (a crossing, or where a crease
  end that stops short of a line, or overshoots it, is projected onto it), then a free
  crease end, in file order. So exact input stays exact and straight lines, the border
  above all, stay straight.
- **Lines drawn twice.** Two strokes are the same line only when they are collinear
  within the snapping distance along an overlap longer than it (the whole lines are
  compared, :func:`_collinear_overlap`): merged with a note if they agree, an error
  naming both elements if their assignment or fold angle differ (no later-wins rule).
  Two different lines can still share a short piece after snapping (they meet within
  the snapping distance of a third line, whose crossings with them snap together): that
  piece is collapsed to a point with a note, at any snapping distance, never reported as
  a line drawn twice.
- **Slivers.** A panel (face of the drawing) whose inradius is far below the drawing's
  (:func:`sliver_threshold`) is merged into its neighbours by collapsing its shortest
  side (:func:`_merge_slivers`), with a note; one that cannot be merged is reported.
- **Outside the border.** The sheet is the region enclosed by the border (a point is on
  the sheet if it is inside an odd number of border loops). Crease pieces outside it are
  dropped and reported in :attr:`SvgImport.warnings`; a crease that ends inside the sheet
  without meeting another line, a network of creases not connected to the rest, and a
  border loop that is not closed are errors.
- **Faces.** Rebuilt from the planar graph (half-edges sorted by angle around each
  vertex; each face's next half-edge is the twin's clockwise neighbour), the unbounded
  faces dropped, and every face that is not a triangle triangulated without new
  vertices by ear clipping (convex faces vectorised); the new diagonals are ``J`` with
  fold angle 0. Cut edges get faces on both sides first; then the vertices along them
  are split so that they become boundary edges on both sides (``C``), as FOLD wants.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components, shortest_path
from scipy.spatial import cKDTree

from . import topology
from .errors import InputError
from .pattern import Pattern, edge_index


__all__ = ["SvgTolerances", "DRAWN_SNAP_REL", "EXACT_SNAP_REL", "choose_snap"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_LETTER_NAMES = {"M": "mountain", "V": "valley", "B": "border", "C": "cut", "J": "facet",
                 "F": "flat", "U": "undriven"}
_PAIR_CHUNK = 1 << 22     # candidate pairs generated per numpy step (memory bound)
_CELL_PER_MEAN_LENGTH = 0.35  # broad-phase grid cell size / mean segment length


# ============================================================================ tolerances
DRAWN_SNAP_REL = 1e-4
"""Default snapping distance of a drawn SVG, relative to the drawing's diagonal."""

EXACT_SNAP_REL = 1e-9
"""Default snapping distance of a lossless SVG (every line has ``data-assignment``)."""


@dataclass(frozen=True)
class SvgTolerances:
    """Tolerances of the SVG reader (dimensionless, relative to the drawing's size).

    Attributes
    ----------
    snap_rel : float or None
        Points closer than ``snap_rel * diagonal`` (the diagonal of the bounding box of
        every stroke, in mm) are one vertex; an endpoint that close to another segment
        splits it there (a T-junction); two strokes closer than that along their length
        overlap. None (default): :data:`DRAWN_SNAP_REL` for a drawn file,
        :data:`EXACT_SNAP_REL` for a lossless one (see the module notes).
    convex_sin : float
        A polygon corner whose turn has ``|sin| <= convex_sin`` counts as straight when
        triangulating (no ear is cut at a straight corner).
    """

    snap_rel: float | None = None
    convex_sin: float = 1e-10

    def __post_init__(self) -> None:
        for name in ("snap_rel", "convex_sin"):
            v = getattr(self, name)
            if v is None and name == "snap_rel":
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v < 0.1):
                raise InputError(f"SvgTolerances.{name} must be a number in (0, 0.1), "
                                 f"got {v!r}")


def choose_snap(seg: FloatArray) -> tuple[float, str | None]:
    """The snapping distance of a drawn file, chosen from the drawing (relative to the
    diagonal of its bounding box), and a note on what it merges (None if nothing).

    Parameters
    ----------
    seg : (S, 4) float
        The straight stroke segments ``x1, y1, x2, y2`` in mm.

    Notes
    -----
    Line ends meant to meet are drawn a little apart (rounding, hand drawing), far
    closer than the ends of different lines: the distances from each distinct line end to
    the nearest other one, together with the lengths of the lines, then have a clear
    gap, from the largest "same point" distance ``lo`` to the smallest real distance
    ``hi``. A gap is clear when ``hi / lo`` is at
    least :data:`GAP_FEATURE_RATIO` and ``lo`` is below :data:`SLIVER_COLLAPSE_REL` of
    the diagonal; of several, the highest. The snapping distance is then
    :data:`DRAWN_SNAP_REL` of the diagonal, moved into ``[2 lo, hi / GAP_FEATURE_RATIO]``
    (the geometric mean ``sqrt(lo hi)`` where that interval is empty): it merges every
    pair below the gap and none above. Without a gap (every end meets exactly, or no
    clear gap), :data:`DRAWN_SNAP_REL` of the diagonal, but at most the shortest
    line divided by :data:`GAP_FEATURE_RATIO`, so that it never
    merges a feature of the drawing. Ends that stop short of a line's interior are not
    line-end distances: :func:`build_sheet` joins those (with a note) when they are far
    below the feature size.
    """
    pts = np.concatenate([seg[:, :2], seg[:, 2:]])
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) if pts.size else 0.0
    if diag == 0.0 or not np.isfinite(diag):
        return DRAWN_SNAP_REL, None
    uniq = np.unique(pts, axis=0)
    default = DRAWN_SNAP_REL * diag
    if uniq.shape[0] < 2:
        return DRAWN_SNAP_REL, None
    near = cKDTree(uniq).query(uniq, k=2)[0][:, 1]
    length = np.linalg.norm(seg[:, 2:] - seg[:, :2], axis=1)
    d = np.sort(np.concatenate([near, length]))
    d = d[d > 0]
    if d.size == 0:
        return DRAWN_SNAP_REL, None
    ratio = d[1:] / d[:-1]
    clear = np.flatnonzero((ratio >= GAP_FEATURE_RATIO) & (d[:-1] <= SLIVER_COLLAPSE_REL * diag))
    if clear.size == 0:
        shortest = float(length[length > 0].min()) if (length > 0).any() else diag
        snap = min(default, shortest / GAP_FEATURE_RATIO)
        return max(snap / diag, EXACT_SNAP_REL), None
    k = int(clear[-1])
    lo, hi = float(d[k]), float(d[k + 1])
    a, b = 2.0 * lo, hi / GAP_FEATURE_RATIO
    snap = min(max(default, a), b) if a <= b else math.sqrt(lo * hi)
    n_close = int(((near > 0) & (near <= lo)).sum())
    if n_close == 0:        # the gap is between short lines and the rest: nothing merged
        return min(max(snap / diag, EXACT_SNAP_REL), 0.01), None
    note = (f"snapping distance {snap:.3g} mm chosen from the drawing: {n_close} line "
            f"end(s) lie within {float(near[near > 0].min()):.3g} to {lo:.3g} mm of "
            "another end (merged), "
            f"the other ends and lines at least {hi:.3g} mm apart")
    return min(max(snap / diag, EXACT_SNAP_REL), 0.01), note


# ============================================================================ planar graph
@dataclass
class _Graph:
    coords: FloatArray        # (V, 2) mm
    edges: IntArray           # (E, 2) vertex ids, no duplicates
    edge_record: IntArray     # (E,) element record of each edge
    snap: float
    counts: dict[str, int]
    warnings: list[str]
    pieces: "_Pieces | None" = None   # what the graph was built from (to merge slivers)
    point: IntArray | None = None     # (V,) id of each vertex among ``pieces.points``


@dataclass(frozen=True)
class _Pieces:
    """The drawing split at every crossing and T-junction, before shared pieces are
    collapsed and duplicates merged: piece ``k`` runs from point ``u[k]`` to ``v[k]``
    along segment ``seg[k]`` of record ``rec[k]``."""

    points: FloatArray        # (P, 2) mm
    rank: IntArray            # (P,) 0 on the border, 1 on a line, 2 a free end
    u: IntArray
    v: IntArray
    rec: IntArray
    seg: IntArray
    seg_len: FloatArray       # (S,) length of each segment, mm
    warnings: tuple[str, ...] = ()        # notes of the steps before
    counts: tuple[tuple[str, int], ...] = ()
    segments: FloatArray | None = None    # (S0, 4) the drawn segments (exact copies gone)
    records: IntArray | None = None       # (S0,) their records


def _unique(a: IntArray) -> IntArray:
    """Sorted distinct values (by sorting: ``np.unique``'s hash path is far slower on
    millions of keys)."""
    s = np.sort(a)
    return s[np.concatenate([[True], s[1:] != s[:-1]])] if s.size else s


def _unique_inverse(a: IntArray) -> tuple[IntArray, IntArray]:
    """``np.unique(a, return_inverse=True)`` for a 1D integer array, by one argsort."""
    order = np.argsort(a, kind="stable")
    s = a[order]
    first = np.concatenate([[True], s[1:] != s[:-1]]) if s.size else np.zeros(0, bool)
    inv = np.empty(a.size, dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    return s[first], inv


def _cluster(points: FloatArray, tol: float, rank: IntArray) -> IntArray:
    """Label points closer than ``tol`` (transitively) with their cluster's representative:
    the point of lowest ``rank``, then lowest index. Exact duplicates are merged by sorting
    first, so the k-d tree sees each position once."""
    n = points.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((points[:, 1], points[:, 0]))
    sp_ = points[order]
    first = np.concatenate([[True], (sp_[1:] != sp_[:-1]).any(axis=1)])
    uniq = sp_[first]
    inv = np.empty(n, dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    m = uniq.shape[0]
    pairs = cKDTree(uniq).query_pairs(tol, output_type="ndarray") if m > 1 else \
        np.zeros((0, 2), dtype=np.int64)
    g = sp.coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])),
                      shape=(m, m))
    _, lab = connected_components(g, directed=False)
    comp = lab[inv]
    key = np.asarray(rank, dtype=np.int64) * n + np.arange(n)
    best = np.full(int(comp.max()) + 1, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(best, comp, key)
    return best[comp] % n


def _grid_pairs(A: FloatArray, B: FloatArray, tol: float) -> IntArray:
    """Candidate pairs of segments that may meet within ``tol``: both cover a common cell
    of a uniform grid (each segment covers every cell its ``tol``-thickened self meets)."""
    S = A.shape[0]
    if S < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lo = np.minimum(A, B)
    hi = np.maximum(A, B)
    origin = lo.min(axis=0) - 2 * tol
    L = np.linalg.norm(B - A, axis=1)
    extent = float((hi.max(axis=0) - origin).max())
    h = max(_CELL_PER_MEAN_LENGTH * float(L.mean()), extent / 4096.0, 4.0 * tol)
    # columns each segment's thickened box spans
    c0 = np.floor((lo[:, 0] - tol - origin[0]) / h).astype(np.int64)
    c1 = np.floor((hi[:, 0] + tol - origin[0]) / h).astype(np.int64)
    nc = c1 - c0 + 1
    sidx = np.repeat(np.arange(S), nc)
    col = c0[sidx] + (np.arange(sidx.size) - np.repeat(np.cumsum(nc) - nc, nc))
    # y-range of the segment within the column's (thickened) slab
    xa = np.maximum(lo[sidx, 0], origin[0] + col * h - tol)
    xb = np.minimum(hi[sidx, 0], origin[0] + (col + 1) * h + tol)
    dx = B[sidx, 0] - A[sidx, 0]
    dy = B[sidx, 1] - A[sidx, 1]
    steep = np.abs(dx) <= 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(steep, 0.0, dy / np.where(steep, 1.0, dx))
    ya = A[sidx, 1] + (xa - A[sidx, 0]) * slope
    yb = A[sidx, 1] + (xb - A[sidx, 0]) * slope
    ylo = np.where(steep, lo[sidx, 1], np.minimum(ya, yb))
    yhi = np.where(steep, hi[sidx, 1], np.maximum(ya, yb))
    ylo = np.maximum(ylo, lo[sidx, 1])
    yhi = np.minimum(yhi, hi[sidx, 1])
    r0 = np.floor((ylo - tol - origin[1]) / h).astype(np.int64)
    r1 = np.floor((yhi + tol - origin[1]) / h).astype(np.int64)
    nr = np.maximum(r1 - r0 + 1, 1)
    eidx = np.repeat(np.arange(sidx.size), nr)
    row = r0[eidx] + (np.arange(eidx.size) - np.repeat(np.cumsum(nr) - nr, nr))
    nrows = int(row.max()) + 2
    cell = col[eidx] * nrows + row
    seg_of = sidx[eidx]
    order = np.lexsort((seg_of, cell))
    cell, seg_of = cell[order], seg_of[order]
    start = np.flatnonzero(np.concatenate([[True], cell[1:] != cell[:-1]]))
    size = np.diff(np.concatenate([start, [cell.size]]))
    multi = size > 1
    start, size = start[multi], size[multi]
    # all pairs within each cell, a bounded number of pairs at a time
    npairs = size * (size - 1) // 2
    csum = np.cumsum(npairs)
    keys = []
    lo_c = 0
    while lo_c < size.size:
        done = csum[lo_c] - npairs[lo_c]
        hi_c = max(int(np.searchsorted(csum, done + _PAIR_CHUNK, side="right")), lo_c + 1)
        st_, sz = start[lo_c:hi_c], size[lo_c:hi_c]
        pos = _ranges(st_, sz)                 # every entry of these cells ...
        end = np.repeat(st_ + sz, sz)
        cnt = end - pos - 1                    # ... pairs with the entries after it
        p = np.repeat(pos, cnt)
        q = p + 1 + (np.arange(p.size) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        i, j = seg_of[p], seg_of[q]
        keys.append(_unique(np.minimum(i, j) * S + np.maximum(i, j)))
        lo_c = hi_c
    if not keys:
        return np.zeros((0, 2), dtype=np.int64)
    k = _unique(np.concatenate(keys))
    i, j = k // S, k % S
    # boxes (grown by tol) must overlap
    ok = (i != j) & (lo[i] <= hi[j] + tol).all(axis=1) & (lo[j] <= hi[i] + tol).all(axis=1)
    return np.stack([i[ok], j[ok]], axis=1)


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """z of the cross product of rows of 2D vectors."""
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _ranges(start: IntArray, size: IntArray) -> IntArray:
    """Concatenated ``arange(start[i], start[i] + size[i])``."""
    off = np.repeat(np.cumsum(size) - size, size)
    return np.repeat(start, size) + (np.arange(int(size.sum())) - off)


def _collinear_overlap(A: FloatArray, B: FloatArray, i: IntArray, j: IntArray,
                       tol: float) -> NDArray[np.bool_]:
    """Which segment pairs ``(i, j)`` draw the same line: they overlap (projected on the
    longer one) along more than ``tol``, and at both ends of that overlap the other line
    lies within ``tol`` of it (so it does all along: the distance is linear in between).

    Two lines crossing at an angle are within ``tol`` of each other only over about
    ``2 tol / sin(angle)`` around the crossing: not the same line, however short their
    pieces after snapping."""
    Li = np.linalg.norm(B[i] - A[i], axis=1)
    Lj = np.linalg.norm(B[j] - A[j], axis=1)
    swap = Lj > Li
    p, q = np.where(swap, j, i), np.where(swap, i, j)        # p the longer
    L = np.maximum(Li, Lj)
    d = (B[p] - A[p]) / np.maximum(L, 1e-300)[:, None]
    w1, w2 = A[q] - A[p], B[q] - A[p]
    t1, t2 = np.einsum("ij,ij->i", w1, d), np.einsum("ij,ij->i", w2, d)
    h1, h2 = _cross(d, w1), _cross(d, w2)
    lo = np.maximum(np.minimum(t1, t2), 0.0)
    hi = np.minimum(np.maximum(t1, t2), L)
    span = t2 - t1
    ok = (hi - lo > tol) & (np.abs(span) > tol)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (h2 - h1) / np.where(ok, span, 1.0)
    h_lo = h1 + (lo - t1) * slope
    h_hi = h1 + (hi - t1) * slope
    return ok & (np.abs(h_lo) <= tol) & (np.abs(h_hi) <= tol)


def _overlap_span(A: FloatArray, B: FloatArray, i: int, j: int
                  ) -> tuple[FloatArray, FloatArray]:
    """Ends of the overlap of segments ``i`` and ``j`` on the longer one (mm)."""
    if np.linalg.norm(B[j] - A[j]) > np.linalg.norm(B[i] - A[i]):
        i, j = j, i
    L = float(np.linalg.norm(B[i] - A[i]))
    d = (B[i] - A[i]) / L
    t = sorted([float((A[j] - A[i]) @ d), float((B[j] - A[i]) @ d)])
    lo, hi = max(t[0], 0.0), min(t[1], L)
    return A[i] + lo * d, A[i] + hi * d


def _drop_exact_duplicates(seg: FloatArray, rec: IntArray, letters: NDArray,
                           angles: FloatArray) -> tuple[FloatArray, IntArray, int]:
    """Segments drawn twice or more at exactly the same place (either direction) with the
    same assignment and fold angle, kept once (the first in file order).

    Done before any pairwise work: 10,000 copies of one line would otherwise make 5e7
    candidate pairs. Copies with another assignment are kept, so that the duplicate check
    of :func:`_planar_graph` names the conflict."""
    if seg.shape[0] < 2:
        return seg, rec, 0
    P, Q = seg[:, :2], seg[:, 2:]
    swap = (P[:, 0] > Q[:, 0]) | ((P[:, 0] == Q[:, 0]) & (P[:, 1] > Q[:, 1]))
    lo = np.where(swap[:, None], Q, P)
    hi = np.where(swap[:, None], P, Q)
    code = np.array([ord(c) for c in letters], dtype=np.float64)[rec]
    rows = np.column_stack([lo, hi, code, np.asarray(angles, dtype=np.float64)[rec]])
    _, first = np.unique(rows, axis=0, return_index=True)
    if first.size == seg.shape[0]:
        return seg, rec, 0
    keep = np.sort(first)
    return seg[keep], rec[keep], int(seg.shape[0] - keep.size)


def _planar_graph(seg: FloatArray, rec: IntArray, letters: NDArray, angles: FloatArray,
                  elements: Sequence[str], tol_: SvgTolerances) -> _Graph:
    """Snap, split at crossings and T-junctions, merge duplicates (vectorised)."""
    warnings: list[str] = []
    seg, rec, n_exact = _drop_exact_duplicates(seg, rec, letters, angles)
    rec0 = rec
    if n_exact:
        warnings.append(f"merged {n_exact} stroke piece(s) drawn more than once at exactly "
                        "the same place with the same assignment")
    P, Q = seg[:, :2], seg[:, 2:]
    pts = np.concatenate([P, Q])
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    if diag == 0.0:
        raise InputError("the drawing has no extent (every line is a point)")
    tol = tol_.snap_rel * diag
    S = P.shape[0]
    # which point of a cluster becomes the vertex: points on the border first (its
    # endpoints, and crossings and T-junctions on a border line), then other points on a
    # line (crossings, T-junctions), then free crease ends; file order within a rank.
    # So a crease end that stops short of a line (or overshoots it) moves onto the line,
    # and straight lines, the border above all, stay straight.
    on_border = letters[rec] == "B"
    rank = np.concatenate([np.where(on_border, 0, 2)] * 2)
    lab = _cluster(pts, tol, rank)
    a, b = lab[:S], lab[S:]
    degenerate = a == b
    if degenerate.any():
        els = sorted({elements[r] for r in rec[degenerate]})
        warnings.append(f"ignored {int(degenerate.sum())} stroke piece(s) shorter than the "
                        f"snapping distance {tol:.3g} mm in {', '.join(els[:5])}"
                        + (" ..." if len(els) > 5 else ""))
    keep = ~degenerate
    a, b, rec, on_border = a[keep], b[keep], rec[keep], on_border[keep]
    V0 = pts  # vertex id = index into pts (cluster representative)
    A, B = V0[a], V0[b]
    S = A.shape[0]
    # ------------------------------------------------------------- intersections
    cand = _grid_pairs(A, B, tol)
    ev_seg, ev_t, ev_vert = [], [], []
    new_pts, new_rank = [], []
    n_cross = n_t = 0

    def add_points(X: FloatArray, rank_: IntArray) -> IntArray:
        base = V0.shape[0] + sum(x.shape[0] for x in new_pts)
        new_pts.append(X)
        new_rank.append(rank_)
        return base + np.arange(X.shape[0])

    same_line = []                       # (i, j) segment pairs that draw one line
    for lo in range(0, cand.shape[0], 1 << 20):
        i, j = cand[lo:lo + (1 << 20)].T
        same_line.append(cand[lo:lo + (1 << 20)][_collinear_overlap(A, B, i, j, tol)])
        # an endpoint near the interior of the other segment (a T-junction): split that
        # segment at the endpoint's projection onto it, which joins the endpoint's cluster
        for s_on, vert in ((i, a[j]), (i, b[j]), (j, a[i]), (j, b[i])):
            p0, d = A[s_on], B[s_on] - A[s_on]
            L2 = np.einsum("ij,ij->i", d, d)
            w = V0[vert] - p0
            t = np.einsum("ij,ij->i", w, d) / L2
            Ls = np.sqrt(L2)
            dist = np.abs(_cross(d, w)) / Ls
            hit = (dist <= tol) & (t * Ls > tol) & ((1 - t) * Ls > tol) & \
                (vert != a[s_on]) & (vert != b[s_on])
            if hit.any():
                sh, th = s_on[hit], t[hit]
                ids = add_points(A[sh] + th[:, None] * d[hit], np.where(on_border[sh], 0, 1))
                ev_seg.append(sh)
                ev_t.append(th)
                ev_vert.append(ids)
                n_t += int(hit.sum())
        # proper crossings: each segment's ends strictly on both sides of the other
        p, r = A[i], B[i] - A[i]
        q, s = A[j], B[j] - A[j]
        lr = np.linalg.norm(r, axis=1)
        ls = np.linalg.norm(s, axis=1)
        o1, o2 = _cross(r, q - p) / lr, _cross(r, q + s - p) / lr   # signed distances
        o3, o4 = _cross(s, p - q) / ls, _cross(s, p + r - q) / ls
        cross = (((o1 > tol) & (o2 < -tol)) | ((o1 < -tol) & (o2 > tol))) & \
            (((o3 > tol) & (o4 < -tol)) | ((o3 < -tol) & (o4 > tol)))
        if cross.any():
            ii, jj = i[cross], j[cross]
            rr, ss = r[cross], s[cross]
            w = A[jj] - A[ii]
            den = _cross(rr, ss)
            t, u = _cross(w, ss) / den, _cross(w, rr) / den
            X = A[ii] + t[:, None] * rr
            ids = add_points(X, np.where(on_border[ii] | on_border[jj], 0, 1))
            ev_seg += [ii, jj]
            ev_t += [t, u]
            ev_vert += [ids, ids]
            n_cross += int(cross.sum())
    allpts = np.concatenate([V0] + new_pts) if new_pts else V0
    # crossings and projections snap to the file's points and to each other
    lab2 = _cluster(allpts, tol, np.concatenate([rank] + new_rank)) if new_pts \
        else np.arange(allpts.shape[0])
    a2, b2 = lab2[a], lab2[b]
    # what snapping did to the drawing: line ends moved by more than the drawing's rounding
    # (1e-5 of the diagonal; the corpus drawings round to 0.001 px, 2e-6 of theirs)
    moved = np.linalg.norm(allpts[lab2[lab]] - pts, axis=1)
    big = moved > 1e-5 * diag
    if big.any():
        ends = np.unique(np.round(pts[big] / (1e-7 * diag)).astype(np.int64), axis=0)
        warnings.append(f"snapped {ends.shape[0]} line end(s) by {moved[big].min():.3g} to "
                        f"{moved[big].max():.3g} mm onto the line or point they stop short "
                        f"of or overshoot (snapping distance {tol:.3g} mm)")
    seg_ids = np.concatenate([np.arange(S), np.arange(S)] + ev_seg)
    ts = np.concatenate([np.zeros(S), np.ones(S)] + ev_t)
    vs = np.concatenate([a2, b2] + [lab2[v] for v in ev_vert])
    order = np.lexsort((ts, seg_ids))
    seg_ids, vs = seg_ids[order], vs[order]
    same = seg_ids[1:] == seg_ids[:-1]
    u, v = vs[:-1][same], vs[1:][same]
    eseg = seg_ids[:-1][same]
    erec = rec[eseg]
    ok = u != v
    u, v, erec, eseg = u[ok], v[ok], erec[ok], eseg[ok]
    # ------------------------------------------------------------- lines drawn twice
    # Two segments are the same line (drawn twice, or overlapping in part) only when they
    # are collinear within the snapping distance along an overlap longer than it
    # (:func:`_collinear_overlap`): the whole lines are compared, never the pieces that
    # snapping made. Same assignment: merged, with a note; another one: an error.
    twice = np.concatenate(same_line) if same_line else np.zeros((0, 2), np.int64)
    conflict = (letters[rec[twice[:, 0]]] != letters[rec[twice[:, 1]]]) | ~np.isclose(
        angles[rec[twice[:, 0]]], angles[rec[twice[:, 1]]], rtol=0, atol=1e-9)
    if conflict.any():
        i0, j0 = twice[np.flatnonzero(conflict)[0]]
        r1, r2 = int(rec[i0]), int(rec[j0])
        lo_t, hi_t = _overlap_span(A, B, int(i0), int(j0))
        raise InputError(
            f"{elements[r1]} ({_LETTER_NAMES[letters[r1]]}, {angles[r1]:.6g}°) and "
            f"{elements[r2]} ({_LETTER_NAMES[letters[r2]]}, {angles[r2]:.6g}°) both draw "
            f"the line from ({lo_t[0]:.6g}, {lo_t[1]:.6g}) to ({hi_t[0]:.6g}, "
            f"{hi_t[1]:.6g}) mm (collinear within the snapping distance {tol:.3g} mm) with "
            "a different assignment or fold angle; remove one of them")
    n_twice = int(np.unique(np.sort(rec[twice], axis=1), axis=0).shape[0]) \
        if twice.size else 0
    if n_twice:
        warnings.append(f"merged {n_twice} pair(s) of lines drawn twice (collinear within "
                        f"the snapping distance {tol:.3g} mm and overlapping, same "
                        "assignment)")
    seg_len = np.linalg.norm(B - A, axis=1)
    counts = {"segments": int(seg.shape[0]) + n_exact, "crossings": n_cross,
              "t_junctions": n_t, "merged": n_exact}
    pieces = _Pieces(allpts, np.concatenate([rank] + new_rank), u, v, erec, eseg, seg_len,
                     tuple(warnings), tuple(counts.items()), seg, rec0)
    return _graph_from_pieces(pieces, letters, angles, elements, tol)


def _graph_from_pieces(pc: _Pieces, letters: NDArray, angles: FloatArray,
                       elements: Sequence[str], tol: float) -> _Graph:
    """The planar graph of split pieces: pieces that two different lines share after
    snapping collapsed, duplicate pieces merged (an error where they differ)."""
    allpts, u, v, erec, eseg, seg_len = pc.points, pc.u, pc.v, pc.rec, pc.seg, pc.seg_len
    warnings, counts = list(pc.warnings), dict(pc.counts)
    ok = u != v
    u, v, erec, eseg = u[ok], v[ok], erec[ok], eseg[ok]
    if u.size == 0:
        raise InputError(f"nothing is left of the drawing after snapping: every line is "
                         f"shorter than the snapping distance {tol:.3g} mm")
    # ------------------------------------------------------------- micro-edges
    # Two lines that are not one line (above) can still share a piece after snapping:
    # where they meet within the snapping distance of a third line, their crossings with
    # it snap to one point, and both then run between the same two snapped points. Such
    # a piece is an artefact of snapping, about tol / sin(angle between them) long; where
    # it carries two assignments it is collapsed to a point (never "drawn twice"). A
    # piece longer than a tenth of either line is no artefact: an error names both.
    n_micro = 0
    longest = 0.0
    for _ in range(8):
        lo_, hi_ = np.minimum(u, v), np.maximum(u, v)
        k_ = lo_ * allpts.shape[0] + hi_
        o_ = np.lexsort((erec, k_))
        same_key = k_[o_][1:] == k_[o_][:-1]
        clash = same_key & ((letters[erec[o_][1:]] != letters[erec[o_][:-1]]) |
                            ~np.isclose(angles[erec[o_][1:]], angles[erec[o_][:-1]],
                                        rtol=0, atol=1e-9))
        idx = o_[1:][clash]
        other = o_[:-1][clash]
        if idx.size == 0:
            break
        length = np.linalg.norm(allpts[u[idx]] - allpts[v[idx]], axis=1)
        bound = 0.1 * np.minimum(seg_len[eseg[idx]], seg_len[eseg[other]])
        far = length > np.maximum(bound, 3.0 * tol)
        if far.any():
            k = int(np.flatnonzero(far)[0])
            r1, r2 = int(erec[other[k]]), int(erec[idx[k]])
            p1, p2 = allpts[u[idx[k]]], allpts[v[idx[k]]]
            raise InputError(
                f"{elements[r1]} ({_LETTER_NAMES[letters[r1]]}) and {elements[r2]} "
                f"({_LETTER_NAMES[letters[r2]]}) are different lines but run within the "
                f"snapping distance {tol:.3g} mm of each other from ({p1[0]:.6g}, "
                f"{p1[1]:.6g}) to ({p2[0]:.6g}, {p2[1]:.6g}) mm; lower the snapping "
                "tolerance (--snap) or redraw them")
        longest = max(longest, float(length.max()))
        # merge each short piece's end into its start (representatives of a union)
        parent = np.arange(allpts.shape[0])
        for x, y in zip(lo_[idx], hi_[idx]):
            rx, ry = parent[x], parent[y]
            while parent[rx] != rx:
                rx = parent[rx]
            while parent[ry] != ry:
                ry = parent[ry]
            parent[max(rx, ry)] = min(rx, ry)
        for _r in range(64):
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt
        n_micro += int(np.unique(k_[idx]).size)
        u, v = parent[u], parent[v]
        ok = u != v
        u, v, erec, eseg = u[ok], v[ok], erec[ok], eseg[ok]
    if n_micro:
        warnings.append(f"collapsed {n_micro} piece(s) of at most {longest:.3g} mm that two "
                        "different lines shared after snapping (lines meeting within the "
                        "snapping distance, not lines drawn twice)")
    # ------------------------------------------------------------- merge duplicates
    if u.size == 0:
        raise InputError(f"nothing is left of the drawing after snapping: every line is "
                         f"shorter than the snapping distance {tol:.3g} mm")
    lo_, hi_ = np.minimum(u, v), np.maximum(u, v)
    used, inv = _unique_inverse(np.concatenate([lo_, hi_]))
    n_used = used.size
    lo_i, hi_i = inv[:lo_.size], inv[lo_.size:]
    key = lo_i * n_used + hi_i
    order = np.lexsort((erec, key))
    key_s, rec_s = key[order], erec[order]
    first = np.concatenate([[True], key_s[1:] != key_s[:-1]])
    grp = np.cumsum(first) - 1
    rep = rec_s[first][grp]
    differs = (letters[rec_s] != letters[rep]) | ~np.isclose(angles[rec_s], angles[rep],
                                                            rtol=0, atol=1e-9)
    if differs.any():
        k = int(np.flatnonzero(differs)[0])
        r1, r2 = int(rep[k]), int(rec_s[k])
        e = order[k]
        mid = 0.5 * (allpts[used[lo_i[e]]] + allpts[used[hi_i[e]]])
        raise InputError(
            f"{elements[r1]} ({_LETTER_NAMES[letters[r1]]}, {angles[r1]:.6g}°) and "
            f"{elements[r2]} ({_LETTER_NAMES[letters[r2]]}, {angles[r2]:.6g}°) both draw "
            f"the line through ({mid[0]:.6g}, {mid[1]:.6g}) mm with a different "
            "assignment or fold angle; remove one of them (or, if they are distinct lines "
            f"closer than the snapping distance {tol:.3g} mm, lower the tolerance)")
    n_merged = int((~first).sum())
    keys_u = key_s[first]
    edges = np.stack([keys_u // n_used, keys_u % n_used], axis=1)
    coords = allpts[used]
    counts = {**counts, "merged": counts.get("merged", 0) + n_merged}
    return _Graph(coords, edges, rec_s[first], tol, counts, warnings, pc, used)


# ============================================================================ gaps
class _DanglingLine(InputError):
    """A crease ends inside the sheet without meeting another line."""


GAP_FEATURE_RATIO = 20.0
"""A line end is joined to the line it stops short of when the gap is at most the
drawing's smallest feature (its shortest line piece between two junctions) divided by
this: "far below the feature size"."""

SLIVER_REL = 1e-4
"""A panel (a face of the drawing) whose inradius is below this times the drawing's
diagonal is a sliver: merged into its neighbours (:func:`_merge_slivers`) or reported
(Origami Simulator's corpus: the thinnest panel is 1.03e-2 of the diagonal, in
huffmanWaterbomb.svg, whose border corners made triangles of 1.9e-4 before its snapping
distance came from the drawing)."""


def _free_end_gaps(g: _Graph) -> tuple[IntArray, FloatArray, IntArray, float]:
    """Free line ends (degree-1 vertices) of the planar graph, the distance from each to
    the nearest line not its own, that line's edge, and the feature size (the shortest
    edge between two vertices that are not free ends)."""
    X, Ev = g.coords, g.edges
    n = X.shape[0]
    deg = np.bincount(Ev.ravel(), minlength=n)
    free = np.flatnonzero(deg == 1)
    L = np.linalg.norm(X[Ev[:, 1]] - X[Ev[:, 0]], axis=1)
    inner = ~(deg[Ev] == 1).any(axis=1)
    feature = float(L[inner].min()) if inner.any() else float(L.max(initial=0.0))
    if free.size == 0 or free.size > 1000:
        return free, np.zeros(0), np.zeros(0, dtype=np.int64), feature
    A, B = X[Ev[:, 0]], X[Ev[:, 1]]
    d = B - A
    L2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    gaps = np.empty(free.size)
    near = np.empty(free.size, dtype=np.int64)
    for k, v in enumerate(free):          # few free ends; each is vectorised over edges
        t = np.clip(np.einsum("ij,ij->i", X[v] - A, d) / L2, 0.0, 1.0)
        dist = np.linalg.norm(A + t[:, None] * d - X[v], axis=1)
        dist[(Ev == v).any(axis=1)] = np.inf
        near[k] = int(np.argmin(dist))
        gaps[k] = dist[near[k]]
        # an end aimed at a junction (the nearest line passes through a vertex close by)
        # joins that vertex: the gap is the distance to it, so that snapping does not
        # leave a micro-edge between the end's projection and the vertex
        to_vertex = np.linalg.norm(X - X[v], axis=1)
        to_vertex[v] = np.inf
        to_vertex[Ev[(Ev == v).any(axis=1)].ravel()] = np.inf
        if to_vertex.min() <= 3.0 * gaps[k]:
            gaps[k] = float(to_vertex.min())
    return free, gaps, near, feature


SLIVER_MEDIAN_RATIO = 100.0
"""... or below the drawing's median panel inradius divided by this ("far below the
drawing's": a panel 0.02 mm wide among panels of 10 mm)."""


def sliver_threshold(inradii: FloatArray, diag: float) -> float:
    """Inradius below which a panel is a sliver (mm): :data:`SLIVER_REL` of the diagonal
    or :data:`SLIVER_MEDIAN_RATIO` below the median panel, whichever is larger."""
    med = float(np.median(inradii)) if inradii.size else 0.0
    return max(SLIVER_REL * diag, med / SLIVER_MEDIAN_RATIO)


SLIVER_COLLAPSE_REL = 1e-3
"""A sliver panel is merged by collapsing its shortest side only when that side is at
most this times the drawing's diagonal (a needle whose sides are all long is reported,
not merged: collapsing a long side would move a vertex far)."""


def _sliver_panels(sheet: "_Sheet", diag: float) -> tuple[IntArray, FloatArray, FloatArray,
                                                          FloatArray]:
    """Sliver panels of a triangulated sheet: the panels (triangles joined across the
    triangulation's diagonals, i.e. the faces of the drawing) whose inradius ``2 A / P``
    (area over half the perimeter: exact for a triangle) is below
    :func:`sliver_threshold`. Returns the shortest drawn side of each (sheet vertex pairs, (K, 2)),
    its length, the panel's inradius, and its centre (K, 2)."""
    X, F = sheet.coords, sheet.faces
    T = F.shape[0]
    n = X.shape[0]
    sides = np.stack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=1).reshape(-1, 2)
    drawn = edge_index(sheet.assignment[0], sides, n) >= 0
    tri_of = np.repeat(np.arange(T), 3)
    # triangles of one panel share a diagonal: join them
    k = np.minimum(sides[:, 0], sides[:, 1]) * n + np.maximum(sides[:, 0], sides[:, 1])
    inner = np.flatnonzero(~drawn)
    o = inner[np.argsort(k[inner], kind="stable")]
    pair = np.flatnonzero(k[o][1:] == k[o][:-1])
    g = sp.coo_matrix((np.ones(pair.size), (tri_of[o[pair]], tri_of[o[pair + 1]])),
                      shape=(T, T))
    _, panel = connected_components(g, directed=False)
    P0, P1, P2 = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    area = 0.5 * np.abs(_cross(P1 - P0, P2 - P0))
    L = np.linalg.norm(X[sides[:, 1]] - X[sides[:, 0]], axis=1)
    npan = int(panel.max()) + 1 if T else 0
    A = np.bincount(panel, weights=area, minlength=npan)
    per = np.bincount(panel[tri_of[drawn]], weights=L[drawn], minlength=npan)
    inr = 2.0 * A / np.maximum(per, 1e-300)
    thin = np.flatnonzero(inr < sliver_threshold(inr, diag))
    if thin.size == 0:
        return (np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 2)))
    # shortest drawn side of each thin panel
    ds = np.flatnonzero(drawn & np.isin(panel[tri_of], thin))
    o = np.lexsort((L[ds], panel[tri_of[ds]]))
    ds = ds[o]
    firsts = ds[np.concatenate([[True], panel[tri_of[ds]][1:] != panel[tri_of[ds]][:-1]])]
    pan = panel[tri_of[firsts]]
    cen = np.stack([np.bincount(panel, weights=area * (P0 + P1 + P2)[:, c] / 3.0,
                                minlength=npan)[pan] / np.maximum(A[pan], 1e-300)
                    for c in range(2)], axis=1)
    return sides[firsts], L[firsts], inr[pan], cen


def _merge_slivers(g: _Graph, sheet: "_Sheet", letters: NDArray, angles: FloatArray,
                   elements: Sequence[str], tol: SvgTolerances
                   ) -> tuple[_Graph, "_Sheet", list[str]]:
    """Merge sliver panels (:func:`_sliver_panels`) into their neighbours: the shortest
    side of each is collapsed to its end on the border (else on a line, else the first),
    so that the panel has no area left and its neighbours share what it touched.

    The drawn line ends at (or within that side's length of) the end that goes are moved
    onto the one that stays and the planar graph is built again, so that lines which now
    coincide are compared as whole lines (a line drawn twice with one end off by more
    than the snapping distance, the commonest sliver). A sliver between crossings only
    (no drawn end near it) has its side collapsed in the graph's pieces instead, lines
    that then share a piece being resolved as after snapping (:func:`_graph_from_pieces`).
    A few rounds (a merge can leave another sliver); a sliver whose shortest side is
    longer than :data:`SLIVER_COLLAPSE_REL` of the diagonal, or whose merge would make
    the drawing invalid, stays as it is (:func:`sheet_notes` reports it)."""
    if g.pieces is None or g.point is None or g.pieces.segments is None:
        return g, sheet, []
    X = g.coords
    diag = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
    e0 = np.concatenate([g.pieces.segments[:, :2], g.pieces.segments[:, 2:]])
    tol_g = dataclasses.replace(
        tol, snap_rel=g.snap / float(np.linalg.norm(e0.max(axis=0) - e0.min(axis=0))))
    merged, longest, thinnest = 0, 0.0, math.inf
    where = None
    for _ in range(6):
        pc = g.pieces
        side, length, inr, cen = _sliver_panels(sheet, diag)
        ok = length <= SLIVER_COLLAPSE_REL * diag
        if not ok.any():
            break
        pts = g.point[sheet.graph_vertex[side[ok]]]        # ids among pc.points
        parent = np.arange(pc.points.shape[0])
        for x, y in pts:
            rx, ry = int(parent[x]), int(parent[y])
            while parent[rx] != rx:
                rx = int(parent[rx])
            while parent[ry] != ry:
                ry = int(parent[ry])
            if rx != ry:
                keep, drop = (rx, ry) if (pc.rank[rx], rx) <= (pc.rank[ry], ry) else (ry, rx)
                parent[drop] = keep
        for _r in range(64):
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt
        done = None
        # 1. move the drawn ends near a dropped point and build the graph again
        S0 = pc.segments.shape[0]
        xy = np.concatenate([pc.segments[:, :2], pc.segments[:, 2:]])
        drop = np.flatnonzero(parent != np.arange(parent.size))
        reach = np.zeros(parent.size)
        for (x, y), ell in zip(pts, length[ok]):
            reach[[x, y]] = np.maximum(reach[[x, y]], float(ell) + g.snap)
        dist, which = cKDTree(pc.points[drop]).query(xy, distance_upper_bound=float(
            reach.max()))
        hit = np.isfinite(dist)
        hit[hit] = dist[hit] <= reach[drop[which[hit]]]
        if hit.any():
            xy[hit] = pc.points[parent[drop[which[hit]]]]
            try:
                g2 = _planar_graph(np.concatenate([xy[:S0], xy[S0:]], axis=1), pc.records,
                                   letters, angles, elements, tol_g)
                done = g2, _faces_and_pattern(g2, letters, angles, elements, tol)
            except InputError:
                done = None
        # 2. else collapse the sides among the graph's pieces
        if done is None:
            pc2 = dataclasses.replace(pc, u=parent[pc.u], v=parent[pc.v])
            try:
                g2 = _graph_from_pieces(pc2, letters, angles, elements, g.snap)
                done = g2, _faces_and_pattern(g2, letters, angles, elements, tol)
            except InputError:
                break
        merged += int(ok.sum())
        longest = max(longest, float(length[ok].max()))
        j = int(np.argmin(np.where(ok, inr, np.inf)))
        if inr[j] < thinnest:
            thinnest, where = float(inr[j]), cen[j]
        g, sheet = done
    if not merged:
        return g, sheet, []
    note = (f"merged {merged} sliver panel(s) (inradius far below the drawing's; the "
            f"thinnest {thinnest:.3g} mm, near ({where[0]:.6g}, {where[1]:.6g}) mm) into "
            f"their neighbours by collapsing their shortest side (at most {longest:.3g} mm)")
    return g, sheet, [note]


def build_sheet(seg: FloatArray, rec: IntArray, letters: NDArray, angles: FloatArray,
                elements: Sequence[str], tol: SvgTolerances, *, join_gaps: bool = True,
                merge_slivers: bool = True) -> tuple[_Graph, "_Sheet", list[str]]:
    """The planar graph and the triangulated sheet of a drawing, and notes.

    With ``join_gaps`` (a drawn file, snapping chosen by the file): when a line ends
    inside the sheet short of another line by a gap far below the drawing's feature size
    (:data:`GAP_FEATURE_RATIO`), the snapping distance is raised to just above the largest
    such gap and the drawing read again; the note names the ends joined, the gaps and the
    feature size. Otherwise the error stands. With ``merge_slivers``, sliver panels are
    merged into their neighbours (:func:`_merge_slivers`, with a note). Sheets in several
    pieces and the slivers left are reported in the notes (:func:`sheet_notes`).
    """
    g, sheet, notes = _build_sheet(seg, rec, letters, angles, elements, tol, join_gaps)
    if merge_slivers:
        g, sheet, more = _merge_slivers(g, sheet, letters, angles, elements, tol)
        notes = notes + more
    return g, sheet, notes


def _build_sheet(seg: FloatArray, rec: IntArray, letters: NDArray, angles: FloatArray,
                 elements: Sequence[str], tol: SvgTolerances, join_gaps: bool
                 ) -> tuple[_Graph, "_Sheet", list[str]]:
    """:func:`build_sheet` before slivers are merged."""
    try:
        g = _planar_graph(seg, rec, letters, angles, elements, tol)
        return g, _faces_and_pattern(g, letters, angles, elements, tol), []
    except _DanglingLine as err:
        if not join_gaps:
            raise
        first = err
        g0 = _planar_graph(seg, rec, letters, angles, elements, tol)
    free, gaps, near, feature = _free_end_gaps(g0)
    ok = np.isfinite(gaps) & (gaps > 0)
    if not ok.any() or gaps[ok].max() > feature / GAP_FEATURE_RATIO:
        raise first
    diag = g0.snap / tol.snap_rel
    snap = 1.5 * float(gaps[ok].max())
    try:
        tol2 = dataclasses.replace(tol, snap_rel=snap / diag)
        g = _planar_graph(seg, rec, letters, angles, elements, tol2)
        sheet = _faces_and_pattern(g, letters, angles, elements, tol2)
    except InputError:
        raise first from None
    ends = sorted({elements[r] for r in g0.edge_record[
        np.flatnonzero(np.isin(g0.edges, free[ok]).any(axis=1))]})
    note = (f"joined {int(ok.sum())} line end(s) that stopped {gaps[ok].min():.3g} to "
            f"{gaps[ok].max():.3g} mm short of another line ({', '.join(ends[:4])}"
            + (" ..." if len(ends) > 4 else "") + f"): far below the drawing's smallest "
            f"feature, {feature:.3g} mm; snapping distance {g0.snap:.3g} -> {g.snap:.3g} mm")
    return g, sheet, [note]


def panel_inradii(pattern: Pattern) -> tuple[FloatArray, FloatArray]:
    """Inradius ``2 A / P`` and centroid of every panel of a flat pattern (its triangles
    joined across ``J`` edges: the faces of the drawing), mm; (K,) and (K, 2).

    ``A`` is the panel's area, ``P`` its perimeter (the sides that are not ``J``): exact
    for a triangle, and for any panel the radius of the disc of the same area-to-
    perimeter ratio."""
    ef = pattern.edges_faces
    nf = pattern.n_faces
    join = (pattern.edges_assignment == "J") & (ef[:, 1] >= 0)
    adj = sp.coo_matrix((np.ones(int(join.sum())), (ef[join, 0], ef[join, 1])),
                        shape=(nf, nf))
    k, panel = connected_components(adj, directed=False)
    X = pattern.vertices_coords[:, :2]
    T = X[pattern.faces_vertices]
    area = 0.5 * np.abs(_cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]))
    A = np.bincount(panel, weights=area, minlength=k)
    L = pattern.edge_lengths
    rim = ~join
    per = np.bincount(panel[ef[rim, 0]], weights=L[rim], minlength=k)
    two = rim & (ef[:, 1] >= 0)
    per += np.bincount(panel[ef[two, 1]], weights=L[two], minlength=k)
    cen = np.stack([np.bincount(panel, weights=area * T[:, :, c].mean(axis=1), minlength=k)
                    / np.maximum(A, 1e-300) for c in range(2)], axis=1)
    return 2.0 * A / np.maximum(per, 1e-300), cen


def sheet_notes(pattern: Pattern) -> list[str]:
    """Notes on a triangulated sheet: separate pieces, sliver panels left."""
    notes = []
    ef = pattern.edges_faces
    inner = ef[:, 1] >= 0
    nf = pattern.n_faces
    if nf:
        adj = sp.coo_matrix((np.ones(int(inner.sum())), (ef[inner, 0], ef[inner, 1])),
                            shape=(nf, nf))
        k, lab = connected_components(adj, directed=False)
        if k > 1:
            sizes = np.bincount(lab)
            notes.append(f"the sheet is in {k} separate pieces (of {sizes.min()} to "
                         f"{sizes.max()} triangles), not connected by any crease; each "
                         "folds on its own")
    if nf:
        inr, cen = panel_inradii(pattern)
        X = pattern.vertices_coords
        diag = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
        limit = sliver_threshold(inr, diag)
        thin = np.flatnonzero(inr < limit)
        if thin.size:
            c = cen[thin[np.argmin(inr[thin])]]
            notes.append(f"{thin.size} sliver panel(s) with an inradius below "
                         f"{limit:.3g} mm (the thinnest {inr[thin].min():.3g} mm, "
                         f"near ({c[0]:.6g}, {c[1]:.6g}) mm) that could not be merged: thin "
                         "panels fold badly and have almost no mass in a simulation")
    return notes


# ============================================================================ faces
class _Sheet(NamedTuple):
    """The triangulated sheet, ready for :meth:`Pattern.from_faces`."""

    coords: FloatArray                      # (N, 2) mm
    faces: IntArray                         # (F, 3) CCW
    assignment: tuple[IntArray, NDArray]    # vertex pairs of drawn lines, their letters
    angles: FloatArray                      # fold angle (deg) of each of those pairs
    warnings: list[str]
    counts: dict[str, int]
    graph_vertex: IntArray                  # (N,) vertex of the planar graph of each


def _faces_and_pattern(g: _Graph, letters: NDArray, angles: FloatArray,
                       elements: Sequence[str], tol: SvgTolerances) -> _Sheet:
    """Faces of the planar graph inside the border, triangulated, cuts opened.

    Half-edges are sorted by angle around each vertex; the face to the left of ``u -> v``
    continues along the half-edge just clockwise of ``v -> u`` around ``v``, so bounded
    faces come out counter-clockwise and each component's unbounded face clockwise (the
    most negative area). A face is on the sheet when an odd number of border edges
    separates it from its component's unbounded face (a breadth-first search over the
    faces, stepping across border edges).
    """
    X, Ev, Er = g.coords, g.edges, g.edge_record
    n, E = X.shape[0], Ev.shape[0]
    L = letters[Er]
    isB = L == "B"
    # ---------------------------------------------------------------- border closed?
    bdeg = np.bincount(Ev[isB].ravel(), minlength=n)
    odd = np.flatnonzero(bdeg % 2 == 1)
    if odd.size:
        v = int(odd[0])
        e = int(np.flatnonzero(isB & ((Ev[:, 0] == v) | (Ev[:, 1] == v)))[0])
        raise InputError(f"the border is not closed: the border line of {elements[Er[e]]} "
                         f"ends at ({X[v, 0]:.6g}, {X[v, 1]:.6g}) mm without meeting another "
                         f"border line ({odd.size} open end(s) in all)")
    # ---------------------------------------------------------------- half-edges
    orig = np.concatenate([Ev[:, 0], Ev[:, 1]])
    dest = np.concatenate([Ev[:, 1], Ev[:, 0]])
    H = orig.size
    twin = np.concatenate([np.arange(E, 2 * E), np.arange(E)])
    centre = X.mean(axis=0)
    Xc = X - centre
    d = X[dest] - X[orig]
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, orig))           # CCW around each vertex
    pos = np.empty(H, dtype=np.int64)
    pos[order] = np.arange(H)
    deg = np.bincount(orig, minlength=n)
    start = np.concatenate([[0], np.cumsum(deg)[:-1]])
    # next(h) = the half-edge just clockwise of twin(h) around h's head
    t = twin
    tp = pos[t]
    v = orig[t]
    prev_pos = start[v] + (tp - start[v] - 1) % deg[v]
    nxt = order[prev_pos]
    cyc, cpos = topology.order_successors(nxt)
    nf = int(cyc.max()) + 1
    area2 = np.bincount(cyc, weights=Xc[orig, 0] * Xc[dest, 1] - Xc[dest, 0] * Xc[orig, 1],
                        minlength=nf)
    # ---------------------------------------------------------------- inside the sheet
    ncomp, vcomp = connected_components(
        sp.coo_matrix((np.ones(E, np.int8), (Ev[:, 0], Ev[:, 1])), shape=(n, n)),
        directed=False)
    fcomp = np.zeros(nf, dtype=np.int64)
    fcomp[cyc] = vcomp[orig]
    # outer face of each component: the most negative area
    outer = np.full(ncomp, -1, dtype=np.int64)
    order_f = np.lexsort((area2, fcomp))
    first_f = np.concatenate([[True], fcomp[order_f][1:] != fcomp[order_f][:-1]])
    outer[fcomp[order_f][first_f]] = order_f[first_f]
    f1, f2 = cyc[:E], cyc[E:]
    nb = ~isB
    reg_g = sp.coo_matrix((np.ones(int(nb.sum()), np.int8), (f1[nb], f2[nb])),
                          shape=(nf, nf))
    nreg, reg = connected_components(reg_g, directed=False)
    # parity of border crossings from the component's outer face (multi-source BFS)
    src = nreg
    rows = np.concatenate([reg[f1[isB]], reg[f2[isB]], np.full(ncomp, src)])
    cols = np.concatenate([reg[f2[isB]], reg[f1[isB]], reg[outer]])
    rg = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(nreg + 1, nreg + 1)).tocsr()
    dist = shortest_path(rg, method="D", unweighted=True, directed=False, indices=src)
    parity = ((dist[reg] - 1) % 2).astype(np.int64)
    if (parity[f1[isB]] == parity[f2[isB]]).any():  # pragma: no cover - Eulerian border
        e = int(np.flatnonzero(isB & (parity[f1] == parity[f2]))[0])
        raise InputError(f"the border drawn by {elements[Er[e]]} does not separate the sheet "
                         "from the outside")
    inside = parity == 1
    # components nested in another component's sheet
    has_b = np.zeros(ncomp, dtype=bool)
    has_b[vcomp[Ev[isB, 0]]] = True
    if ncomp > 1:
        Bv = Ev[isB]
        bc = vcomp[Bv[:, 0]]
        probe = np.full(ncomp, -1, dtype=np.int64)
        probe[vcomp[::-1]] = np.arange(n)[::-1]
        for c in range(ncomp):
            others = bc != c
            if not others.any():
                continue
            p = X[probe[c]]
            y1, y2 = X[Bv[others, 0], 1], X[Bv[others, 1], 1]
            x1, x2 = X[Bv[others, 0], 0], X[Bv[others, 1], 0]
            straddle = (y1 > p[1]) != (y2 > p[1])
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1)
            crossings = int((straddle & (xc > p[0])).sum())
            if crossings % 2:
                e = int(np.flatnonzero(vcomp[Ev[:, 0]] == c)[0])
                what = ("a border loop" if has_b[c] else "creases")
                raise InputError(
                    f"{what} drawn by {elements[Er[e]]} near ({p[0]:.6g}, {p[1]:.6g}) mm "
                    "lie inside the sheet but meet no other line; connect them to the rest "
                    "of the pattern (a face with a hole cannot be triangulated)")
    e_in1, e_in2 = inside[f1], inside[f2]
    outside_e = ~e_in1 & ~e_in2
    warnings = []
    if outside_e.any():
        els = sorted({elements[r] for r in Er[outside_e]}, key=lambda s: s)
        warnings.append(f"ignored {int(outside_e.sum())} crease piece(s) outside the border "
                        f"(from {len(els)} element(s): {', '.join(els[:5])}"
                        + (" ..." if len(els) > 5 else "") + ")")
    # an edge with the same face on both sides inside the sheet: a crease that stops
    # in a face (or a bridge between two parts); name its free end if it has one
    dangling = e_in1 & e_in2 & (f1 == f2)
    if dangling.any():
        deg_all = np.bincount(Ev.ravel(), minlength=n)
        free = np.flatnonzero(dangling & (deg_all[Ev] == 1).any(axis=1))
        e = int(free[0]) if free.size else int(np.flatnonzero(dangling)[0])
        u, w = Ev[e]
        where = X[u] if deg_all[u] == 1 else X[w] if deg_all[w] == 1 else 0.5 * (X[u] + X[w])
        raise _DanglingLine(f"the {_LETTER_NAMES[L[e]]} line of {elements[Er[e]]} ends inside "
                            f"the sheet at ({where[0]:.6g}, {where[1]:.6g}) mm without "
                            "meeting another line; extend it to a crease or the border, or "
                            f"raise the snapping tolerance (now {g.snap:.3g} mm)")
    # ---------------------------------------------------------------- faces
    keep_f = np.flatnonzero(inside)
    if keep_f.size == 0:
        raise InputError("no border: the black lines enclose no region")
    if (area2[keep_f] <= 0).any():  # pragma: no cover - guarded by the parity
        raise InputError("a face inside the border has no area")
    hs = np.flatnonzero(inside[cyc])
    o = np.lexsort((cpos[hs], cyc[hs]))
    hs = hs[o]
    fid = cyc[hs]
    fverts = orig[hs]
    cnt = np.bincount(fid, minlength=nf)[keep_f]
    # a face that visits a vertex twice (pinch)
    key = fid * n + fverts
    ks = np.sort(key)
    rep = np.flatnonzero(ks[1:] == ks[:-1])
    if rep.size:
        vtx = int(ks[rep[0]] % n)
        raise InputError(f"the sheet touches itself at ({X[vtx, 0]:.6g}, {X[vtx, 1]:.6g}) mm: "
                         "a face passes this vertex twice; add a crease that separates the "
                         "two sides")
    tris, n_diag = _triangulate(X, fverts, cnt, tol)
    # ---------------------------------------------------------------- cuts and pattern
    used_e = ~outside_e
    letters_e = L.copy()
    ang_e = angles[Er]
    cut_inner = used_e & (L == "C") & e_in1 & e_in2
    coords = X
    origin = np.arange(X.shape[0])
    tri = tris
    sides = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1).reshape(-1, 2)
    side_e = edge_index(Ev, sides, n)
    if cut_inner.any():
        tri, coords, origin = _open_cuts(X, tri, side_e, cut_inner)
        sides_new = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]],
                             axis=1).reshape(-1, 2)
    else:
        sides_new = sides
    is_edge = side_e >= 0
    pair = sides_new[is_edge]
    lets = letters_e[side_e[is_edge]]
    angs = np.where(np.isin(lets, ["B", "C"]), 0.0, ang_e[side_e[is_edge]])
    # compact the vertices used by the faces
    used_v, inv = _unique_inverse(tri.ravel())
    remap = np.full(coords.shape[0], -1, dtype=np.int64)
    remap[used_v] = np.arange(used_v.size)
    faces = inv.reshape(-1, 3)
    pair = remap[pair]
    return _Sheet(coords[used_v], faces, (pair, lets), angs, warnings,
                  {"outside": int(outside_e.sum()), "diagonals": n_diag}, origin[used_v])


def _open_cuts(X: FloatArray, tri: IntArray, side_e: IntArray,
               cut: NDArray[np.bool_]) -> tuple[IntArray, FloatArray, IntArray]:
    """Split the vertices along cut edges so that each side of a cut is a boundary; the
    new triangles, coordinates, and the vertex of ``X`` each new vertex comes from."""
    T = tri.shape[0]
    corner_v = tri.ravel()
    # side k of triangle t runs from corner k to corner k+1
    s_from = np.arange(3 * T)
    s_to = (s_from // 3) * 3 + (s_from % 3 + 1) % 3
    e = side_e
    inner = (e >= 0) & ~cut[np.maximum(e, 0)] | (e < 0)  # diagonals are inner too
    # pair each side with its twin (same vertices reversed)
    n = X.shape[0]
    k_dir = corner_v[s_from] * n + corner_v[s_to]
    k_rev = corner_v[s_to] * n + corner_v[s_from]
    order = np.argsort(k_dir)
    pos = np.searchsorted(k_dir[order], k_rev)
    pos = np.minimum(pos, k_dir.size - 1)
    has = k_dir[order][pos] == k_rev
    twin = np.where(has, order[pos], -1)
    join = inner & (twin >= 0)
    a = s_from[join]
    b = twin[join]
    # corners at the side's start join the twin's end corner, and vice versa
    ja = np.concatenate([s_from[a], s_to[a]])
    jb = np.concatenate([s_to[b], s_from[b]])
    ngroups, labels = topology.corner_groups(3 * T, ja, jb)
    newX = np.zeros((ngroups, X.shape[1]))
    newX[labels] = X[corner_v]
    origin = np.zeros(ngroups, dtype=np.int64)
    origin[labels] = corner_v
    return labels.reshape(-1, 3), newX, origin


def _triangulate(X: FloatArray, fverts: IntArray, cnt: IntArray,
                 tol: SvgTolerances) -> tuple[IntArray, int]:
    """Triangles of the faces (vertex lists concatenated, ``cnt`` each, CCW)."""
    out = []
    starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    n_diag = int((cnt - 3).sum())
    for k in _unique(cnt):
        sel = np.flatnonzero(cnt == k)
        polys = fverts[starts[sel][:, None] + np.arange(k)[None, :]]
        if k == 3:
            out.append(polys)
            continue
        P = X[polys]
        e1 = P - np.roll(P, 1, axis=1)
        e2 = np.roll(P, -1, axis=1) - P
        cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        nrm = np.linalg.norm(e1, axis=2) * np.linalg.norm(e2, axis=2)
        convex = (cr >= -tol.convex_sin * nrm).all(axis=1)
        if convex.any():
            out.append(_clip_convex(X, polys[convex], tol.convex_sin))
        for row in polys[~convex]:
            out.append(_ear_clip(X, row, tol.convex_sin))
    return np.concatenate(out).astype(np.int64), n_diag


def _turn_sin(X: FloatArray, a: IntArray, b: IntArray, c: IntArray) -> FloatArray:
    """Sine of the turn at ``b`` on the way ``a -> b -> c`` (> 0 left, CCW convex)."""
    e1, e2 = X[b] - X[a], X[c] - X[b]
    cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    n = np.sqrt((e1 ** 2).sum(-1) * (e2 ** 2).sum(-1))
    return cr / np.where(n > 0, n, 1.0)


def _ears(X: FloatArray, polys: IntArray, sin_tol: float) -> tuple[FloatArray, NDArray]:
    """Quality of the ear at every corner of CCW polygons (rows), ``-inf`` where no ear
    may be cut, and which corners are straight or reflex (``|sin| <= sin_tol`` or < 0).

    An ear needs a strictly convex corner, and the polygon left after cutting it must
    keep at least three corners that are not straight (else its last triangle would be
    flat: e.g. a rectangle whose long sides carry extra vertices). Quality is twice the
    area over the longest side squared (shape, not size).
    """
    prev, nxt = np.roll(polys, 1, axis=-1), np.roll(polys, -1, axis=-1)
    prev2, nxt2 = np.roll(polys, 2, axis=-1), np.roll(polys, -2, axis=-1)
    sin = _turn_sin(X, prev, polys, nxt)
    strict = sin > sin_tol
    bent = np.abs(sin) > sin_tol
    # corners of the two neighbours once this corner is cut
    bent_prev = np.abs(_turn_sin(X, prev2, prev, nxt)) > sin_tol
    bent_next = np.abs(_turn_sin(X, prev, nxt, nxt2)) > sin_tol
    after = (bent.sum(axis=-1, keepdims=True) - bent - np.roll(bent, 1, axis=-1)
             - np.roll(bent, -1, axis=-1) + bent_prev + bent_next)
    a, b, c = X[prev], X[polys], X[nxt]
    e1, e2, e3 = b - a, c - b, a - c
    cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    longest = np.maximum(np.maximum((e1 ** 2).sum(-1), (e2 ** 2).sum(-1)), (e3 ** 2).sum(-1))
    quality = np.where(strict & (after >= 3), cr / longest, -np.inf)
    return quality, ~strict


def _clip_convex(X: FloatArray, polys: IntArray, sin_tol: float) -> IntArray:
    """Ear clipping of convex polygons (straight corners allowed), all rows at once: at
    each step cut the best-shaped admissible ear of every row (:func:`_ears`).

    In a convex polygon every strictly convex corner is an ear; one next to a straight
    corner keeps the count of bent corners, so an admissible ear always exists."""
    tris = []
    polys = polys.copy()
    rows = np.arange(polys.shape[0])
    while polys.shape[1] > 3:
        k = polys.shape[1]
        q, _ = _ears(X, polys, sin_tol)
        pick = np.argmax(q, axis=1)
        prev, nxt = np.roll(polys, 1, axis=1), np.roll(polys, -1, axis=1)
        tris.append(np.stack([prev[rows, pick], polys[rows, pick], nxt[rows, pick]], axis=1))
        mask = np.arange(k)[None, :] != pick[:, None]
        polys = polys[mask].reshape(-1, k - 1)
    tris.append(polys)
    return np.concatenate(tris)


def _ear_clip(X: FloatArray, poly: IntArray, sin_tol: float) -> IntArray:
    """Ear clipping of one simple CCW polygon: an admissible ear (:func:`_ears`) that
    holds no reflex or straight corner of the polygon in its closed triangle."""
    idx = np.asarray(poly, dtype=np.int64)
    tris = []
    while idx.size > 3:
        q, notconvex = _ears(X, idx, sin_tol)
        prev, nxt = np.roll(idx, 1), np.roll(idx, -1)
        concave = idx[notconvex]
        best = -1
        for i in np.argsort(-q):
            if not np.isfinite(q[i]):
                break
            others = concave[(concave != prev[i]) & (concave != idx[i]) & (concave != nxt[i])]
            if others.size and _in_triangle(X[others], X[prev[i]], X[idx[i]], X[nxt[i]]).any():
                continue
            best = int(i)
            break
        if best < 0:
            v = X[idx[0]]
            raise InputError(f"cannot triangulate the face with a corner at "
                             f"({v[0]:.6g}, {v[1]:.6g}) mm (it may overlap itself)")
        tris.append((int(prev[best]), int(idx[best]), int(nxt[best])))
        idx = np.delete(idx, best)
    tris.append(tuple(int(v) for v in idx))
    return np.array(tris, dtype=np.int64)


def _in_triangle(p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> NDArray:
    """Points inside or on the closed CCW triangle abc."""
    def side(u, w):
        return (w[0] - u[0]) * (p[:, 1] - u[1]) - (w[1] - u[1]) * (p[:, 0] - u[0])
    return (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)
