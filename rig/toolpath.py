"""Tool paths from a flat crease pattern (issue 6, item 2).

:func:`build_job` turns a Pattern (z = 0) into ordered polylines in machine millimetres:

1. Segments per letter from :func:`rigidfold.export.crease_segments`; letters without an
   operation in the profile (always F, J, U) get no path.
2. **Merge**: at each vertex, two edges of the same letter that continue in a straight
   line (opposite directions within ``COLLINEAR_COS``) are chained; when the operation's
   vertex clearance is 0 (borders, cuts) any two same-letter edges meeting at a vertex
   where only they meet are chained too, so a border becomes one closed loop.
3. **Clearance**: each open chain is shortened by ``vertex_clearance_mm`` (arc length) at
   both ends; a chain no longer than twice the clearance is dropped (counted in
   ``Job.dropped``). Straight-through vertices inside a chain are not shortened: a single
   pass over a vertex does not burn a hole, the pile-up of crease ends does.
   Closed loops are never shortened.
4. **Order**: registration marks (two-sided jobs) first; creases (M, V) by greedy
   nearest neighbour with reversal, then 2-opt (at most ``max_2opt_rounds`` sweeps);
   then open cuts (C, slits) the same way; then closed cuts and then borders (B), each
   smallest bounding box first, so inner contours precede the contours around them.
5. Travel (tool off) from the origin through every path, before (paths in the order of
   their first pattern edge, as stored) and after ordering.

The pattern is placed with its bounding box minimum at ``offset_mm`` (default: the
machine origin (0, 0)); a job that leaves the bed raises InputError naming the overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rigidfold.errors import InputError
from rigidfold.export import crease_segments, mm_per_unit
from rigidfold.pattern import Pattern

from .profiles import Profile

__all__ = ["ToolPath", "Job", "build_job", "travel_length", "REGISTRATION_ARM_MM"]

RELIEF_CHORD_MM = 0.01
"""Largest distance between a relief hole's polygon and its circle (mm)."""

REGISTRATION_ARM_MM = 3.0
"""Half-length of each arm of a registration cross (mm)."""

COLLINEAR_COS = 1.0 - 1e-9
"""Two edges continue straight when the cosine between their outgoing directions is below
``-COLLINEAR_COS``."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ToolPath:
    """One polyline the tool follows without lifting.

    points : (K, 2) float64 mm, machine coordinates (read-only); closed loops repeat the
    first point at the end. edges : pattern edge indices it covers. kind : ``"crease"``
    (a crease, cut or border of the pattern), ``"registration"`` (a two-sided job's
    cross) or ``"relief"`` (a hole at a vertex).
    """

    letter: str
    points: FloatArray
    edges: tuple[int, ...]
    closed: bool
    kind: str = "crease"

    @property
    def start(self) -> FloatArray:
        return self.points[0]

    @property
    def end(self) -> FloatArray:
        return self.points[-1]

    def reversed(self) -> "ToolPath":
        p = self.points[::-1].copy()
        p.setflags(write=False)
        return ToolPath(self.letter, p, self.edges[::-1], self.closed, self.kind)

    def segments(self) -> FloatArray:
        """(K-1, 2, 2) segments ``[[x0, y0], [x1, y1]]`` in mm."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)


@dataclass(frozen=True, eq=False)
class Job:
    """Ordered tool paths plus travel statistics (mm)."""

    paths: tuple[ToolPath, ...]
    offset_mm: tuple[float, float]
    travel_before_mm: float
    travel_after_mm: float
    dropped: int
    """Creases dropped because they were no longer than twice the vertex clearance."""


def travel_length(paths: "list[ToolPath] | tuple[ToolPath, ...]",
                  origin: NDArray | None = None) -> float:
    """Tool-off travel in mm from ``origin`` (default (0, 0)) through ``paths`` in order."""
    if not paths:
        return 0.0
    starts = np.array([p.start for p in paths])
    ends = np.array([p.end for p in paths])
    prev = np.vstack([np.zeros((1, 2)) if origin is None else np.asarray(origin)[None],
                      ends[:-1]])
    return float(np.linalg.norm(starts - prev, axis=1).sum())


def _chains(ev: NDArray, X: FloatArray, join_corners: bool) -> list[tuple[list[int], list[int], bool]]:
    """Chain edges (rows of ``ev``, local indices) into (vertex list, edge list, closed)."""
    n = ev.shape[0]
    link = -np.ones((n, 2), dtype=np.int64)      # link[e, end] = (other edge) at that end
    by_vertex: dict[int, list[tuple[int, int]]] = {}
    for e in range(n):
        for end in (0, 1):
            by_vertex.setdefault(int(ev[e, end]), []).append((e, end))
    for v, inc in by_vertex.items():
        dirs = []
        for e, end in inc:
            d = X[ev[e, 1 - end]] - X[v]
            dirs.append(d / np.linalg.norm(d))
        free = list(range(len(inc)))
        pairs = []
        for i in range(len(inc)):
            for j in range(i + 1, len(inc)):
                if i in free and j in free and float(dirs[i] @ dirs[j]) < -COLLINEAR_COS:
                    pairs.append((i, j))
                    free.remove(i)
                    free.remove(j)
        if join_corners and len(inc) == 2 and not pairs:
            pairs = [(0, 1)]
        for i, j in pairs:
            (ei, ni), (ej, nj) = inc[i], inc[j]
            link[ei, ni] = ej
            link[ej, nj] = ei
    seen = np.zeros(n, dtype=bool)
    out = []

    def walk(e0: int, v_start: int) -> tuple[list[int], list[int], bool]:
        verts, edges = [v_start], []
        e, v = e0, v_start
        while True:
            seen[e] = True
            edges.append(e)
            end = 0 if ev[e, 0] == v else 1
            v = int(ev[e, 1 - end])
            verts.append(v)
            nxt = int(link[e, 1 - end])
            if nxt < 0:
                return verts, edges, False
            if seen[nxt]:
                return verts, edges, nxt == e0 and v == v_start
            e = nxt

    for e in range(n):                         # open chains start at a free end
        if seen[e]:
            continue
        for end in (0, 1):
            if link[e, end] < 0:
                out.append(walk(e, int(ev[e, end])))
                break
    for e in range(n):                         # what is left is closed loops
        if not seen[e]:
            out.append(walk(e, int(ev[e, 0])))
    return out


def _trim(P: FloatArray, c: float) -> FloatArray | None:
    """Cut arc length ``c`` off both ends of polyline ``P``; None if nothing is left."""
    if c <= 0:
        return P
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = s[-1]
    if L <= 2 * c + 1e-9:
        return None
    a, b = c, L - c

    def at(t: float) -> FloatArray:
        i = min(int(np.searchsorted(s, t, side="right")) - 1, len(seg) - 1)
        return P[i] + (P[i + 1] - P[i]) * ((t - s[i]) / seg[i])
    inner = P[(s > a) & (s < b)]
    return np.vstack([at(a), inner, at(b)])


def _order(paths: list[ToolPath], pos: FloatArray) -> list[ToolPath]:
    """Greedy nearest neighbour with reversal from ``pos`` (distances vectorised)."""
    n = len(paths)
    if n == 0:
        return []
    S = np.array([p.start for p in paths], dtype=np.float64)
    E = np.array([p.end for p in paths], dtype=np.float64)
    left = np.ones(n, dtype=bool)
    out: list[ToolPath] = []
    pos = np.asarray(pos, dtype=np.float64)
    for _ in range(n):
        ds = np.where(left, np.hypot(*(S - pos).T), np.inf)
        de = np.where(left, np.hypot(*(E - pos).T), np.inf)
        i_s, i_e = int(np.argmin(ds)), int(np.argmin(de))
        if de[i_e] < ds[i_s]:
            out.append(paths[i_e].reversed())
            left[i_e] = False
            pos = S[i_e]
        else:
            out.append(paths[i_s])
            left[i_s] = False
            pos = E[i_s]
    return out


def _two_opt(seq: list[ToolPath], origin: FloatArray, max_rounds: int) -> list[ToolPath]:
    """2-opt on an open tour of paths: reverse a block (and each path in it) when the two
    travel links it changes get shorter. At most ``max_rounds`` full sweeps.

    For each block start ``i`` every block end ``j`` is scored at once (numpy) and the
    best improving one is taken, so a sweep costs O(n^2) arithmetic but O(n) Python."""
    n = len(seq)
    if n < 2:
        return seq
    S = np.array([p.start for p in seq], dtype=np.float64)
    E = np.array([p.end for p in seq], dtype=np.float64)
    order = np.arange(n)
    flipped = np.zeros(n, dtype=bool)
    origin = np.asarray(origin, dtype=np.float64)
    for _ in range(max_rounds):
        improved = False
        for i in range(n - 1):
            a = origin if i == 0 else E[i - 1]
            j = np.arange(i + 1, n)
            nxt = np.minimum(j + 1, n - 1)
            has_next = j + 1 < n
            old = np.hypot(*(S[i] - a)) + np.where(has_next, np.hypot(*(S[nxt] - E[j]).T), 0.0)
            new = np.hypot(*(E[j] - a).T) + np.where(has_next, np.hypot(*(S[nxt] - S[i]).T),
                                                      0.0)
            gain = old - new
            k = int(np.argmax(gain))
            if gain[k] > 1e-9:
                jj = int(j[k])
                blk = slice(i, jj + 1)
                S[blk], E[blk] = E[blk][::-1].copy(), S[blk][::-1].copy()
                order[blk] = order[blk][::-1].copy()
                flipped[blk] = ~flipped[blk][::-1]
                improved = True
        if not improved:
            break
    return [seq[k].reversed() if f else seq[k] for k, f in zip(order, flipped)]


def build_job(pattern: Pattern, profile: Profile, *, scale_mm: float | None = None,
              offset_mm: tuple[float, float] | None = (0.0, 0.0), side: str | None = None,
              letters: str | None = None, mirror: bool = False,
              registration_mm: float | None = None, vertex_relief_mm: float = 0.0,
              max_2opt_rounds: int = 20) -> Job:
    """Ordered tool paths of a flat crease pattern on ``profile``'s machine.

    Parameters
    ----------
    pattern : Pattern
        Flat crease pattern (z = 0).
    profile : Profile
        Operations per letter; letters without one get no path.
    scale_mm : float, optional
        Millimetres per pattern unit (see :func:`rigidfold.export.mm_per_unit`).
    offset_mm : (2,) float or None
        Where the pattern's bounding-box minimum goes on the bed; ``None`` keeps the
        pattern's own coordinates. The box is that of *every* crease, whatever is
        selected, so the jobs of the two sides of a sheet share one placement.
    side : {"front", "back"} or None
        Only the operations on that side of the sheet (None: all).
    letters : str, optional
        Only these assignment letters (overrides ``side``).
    mirror : bool
        Mirror x about the centre of the pattern's box: the back of a sheet flipped over
        about the y axis (left-right) lands on the same bed region.
    registration_mm : float, optional
        Add three registration crosses (arms ``REGISTRATION_ARM_MM``) this far outside the
        pattern's box at its lower-left, lower-right and upper-left corners, cut first
        with the profile's C operation (B if it has none); the pattern moves in by the
        margin so the crosses stay on the bed. Mirrored with the rest, so the crosses of
        the back job fall on those the front job cut once the sheet is flipped.
    vertex_relief_mm : float
        Cut a relief hole of this radius (a polygon within ``RELIEF_CHORD_MM`` of the
        circle) at every vertex where panels meet — an end of an M, V, U or C edge — with
        the C operation, when C is selected: the material that thick panels meeting only
        at a vertex would otherwise clash on (``rigidfold simulate --vertex-relief``
        measures the radius a design needs). The pattern moves in by the radius.
    max_2opt_rounds : int
        Bound on the 2-opt sweeps per group.

    Raises
    ------
    InputError
        A pattern that is not flat, or a job that leaves the bed (naming the overshoot).
    """
    segs = crease_segments(pattern, scale_mm=scale_mm)
    letters_all = np.where(pattern.edges_assignment == "F", "U", pattern.edges_assignment)
    allpts = np.concatenate([s.reshape(-1, 2) for s in segs.values()]) if segs else \
        np.zeros((1, 2))
    if not vertex_relief_mm >= 0:
        raise InputError(f"the vertex relief must be >= 0 mm, got {vertex_relief_mm!r}")
    pad = 0.0 if registration_mm is None else registration_mm + REGISTRATION_ARM_MM
    pad = max(pad, vertex_relief_mm)
    shift = np.zeros(2) if offset_mm is None else \
        np.asarray(offset_mm) + pad - allpts.min(axis=0)
    lo_box, hi_box = allpts.min(axis=0) + shift, allpts.max(axis=0) + shift
    flip = np.array([-1.0, 1.0]) if mirror else np.ones(2)
    centre = np.array([lo_box[0] + hi_box[0], 0.0]) if mirror else np.zeros(2)
    groups: dict[str, list[ToolPath]] = {}
    dropped = 0
    for letter, op in profile.ops.items():
        if letter not in segs:
            continue
        if letters is not None:
            if letter not in letters:
                continue
        elif side is not None and op.side != side:
            continue
        eidx = np.flatnonzero(letters_all == letter)      # same order as crease_segments
        ev = pattern.edges_vertices[eidx]
        verts = np.unique(ev)
        X = np.zeros((int(verts.max()) + 1, 2))
        # the coordinates of each vertex, read back from the segments (mm, shifted)
        X[ev[:, 0]] = (segs[letter][:, 0] + shift) * flip + centre
        X[ev[:, 1]] = (segs[letter][:, 1] + shift) * flip + centre
        for vlist, elist, closed in _chains(ev, X, op.vertex_clearance_mm == 0):
            P = X[vlist]
            if not closed:
                P = _trim(P, op.vertex_clearance_mm)
                if P is None:
                    dropped += 1
                    continue
            P = np.ascontiguousarray(P, dtype=np.float64)
            P.setflags(write=False)
            groups.setdefault(letter, []).append(
                ToolPath(letter, P, tuple(int(eidx[e]) for e in elist), closed))
    marks: list[ToolPath] = []
    if registration_mm is not None:
        mark_letter = "C" if "C" in profile.ops else "B" if "B" in profile.ops else None
        if mark_letter is None:
            raise InputError(f"machine {profile.name} has no C or B operation to cut "
                             "registration marks with")
        m = registration_mm
        for c in ((lo_box[0] - m, lo_box[1] - m), (hi_box[0] + m, lo_box[1] - m),
                  (lo_box[0] - m, hi_box[1] + m)):
            c = np.array(c) * flip + centre
            for d in ((1.0, 0.0), (0.0, 1.0)):
                d = np.array(d) * REGISTRATION_ARM_MM
                P = np.array([c - d, c + d])
                P.setflags(write=False)
                marks.append(ToolPath(mark_letter, P, (), False, "registration"))
        groups.setdefault("_marks", marks)
    want_c = "C" in letters if letters is not None else (
        "C" in profile.ops and (side is None or profile.ops["C"].side == side))
    if vertex_relief_mm > 0 and want_c:
        if "C" not in profile.ops:
            raise InputError(f"machine {profile.name} has no C operation to cut vertex "
                             "reliefs with")
        s_mm = mm_per_unit(pattern, scale_mm)
        XY = pattern.vertices_coords[:, :2] * s_mm + shift
        XY = XY * flip + centre
        ends = np.unique(pattern.edges_vertices[np.isin(pattern.edges_assignment,
                                                        list("MVUC"))])
        groups.setdefault("C", []).extend(_relief_holes(XY[ends], vertex_relief_mm))
    _check_bed(groups, profile)
    groups.pop("_marks", None)
    natural = marks + sorted((p for g in groups.values() for p in g),
                             key=lambda p: min(p.edges, default=-1))
    ordered: list[ToolPath] = []
    pos = np.zeros(2)
    if marks:
        ordered = _order(marks, pos)
        pos = ordered[-1].end
    cuts = groups.get("C", [])
    creases = groups.get("M", []) + groups.get("V", [])
    for group in (creases, [p for p in cuts if not p.closed]):
        if group:
            seq = _two_opt(_order(group, pos), pos, max_2opt_rounds)
            ordered += seq
            pos = seq[-1].end

    # closed cuts (holes included), then borders, innermost first: a contour is cut
    # only after every contour inside it, which it would otherwise cut free
    for loops in (_nesting_levels([p for p in cuts if p.closed]),
                  _nesting_levels(groups.get("B", []))):
        for group in loops:
            seq = _two_opt(_order(group, pos), pos, max_2opt_rounds)
            ordered += seq
            pos = seq[-1].end
    return Job(tuple(ordered), (float(shift[0]), float(shift[1])), travel_length(natural),
               travel_length(ordered), dropped)


def _relief_holes(centres: FloatArray, r: float) -> list[ToolPath]:
    """Closed polygons within ``RELIEF_CHORD_MM`` (sagitta) of circles of radius ``r``."""
    n = max(8, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - RELIEF_CHORD_MM / r))))
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    t[-1] = 0.0                                   # closed exactly: the last point is the first
    ring = np.stack([np.cos(t), np.sin(t)], axis=1) * r
    out = []
    for c in centres:
        P = np.ascontiguousarray(c + ring)
        P.setflags(write=False)
        out.append(ToolPath("C", P, (), True, "relief"))
    return out


def _nesting_levels(loops: list[ToolPath]) -> list[list[ToolPath]]:
    """Closed loops grouped by how many other loops' boxes strictly contain theirs,
    deepest first (a loop inside another has its box inside the other's box)."""
    if not loops:
        return []
    lo = np.array([p.points.min(axis=0) for p in loops])
    hi = np.array([p.points.max(axis=0) for p in loops])
    eps = 1e-9
    inside = ((lo[:, None, :] >= lo[None, :, :] - eps).all(-1)
              & (hi[:, None, :] <= hi[None, :, :] + eps).all(-1)
              & ~((np.abs(lo[:, None] - lo[None]) <= eps).all(-1)
                  & (np.abs(hi[:, None] - hi[None]) <= eps).all(-1)))
    depth = inside.sum(axis=1)
    return [[p for p, d in zip(loops, depth) if d == k]
            for k in sorted(set(depth.tolist()), reverse=True)]


def _check_bed(groups: dict[str, list[ToolPath]], profile: Profile) -> None:
    pts = [p.points for g in groups.values() for p in g]
    if not pts:
        return
    P = np.concatenate(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    for k, axis in enumerate("xy"):
        bed = profile.bed_mm[k]
        if lo[k] < -1e-9:
            raise InputError(f"the job reaches {axis} = {lo[k]:.3f} mm, {-lo[k]:.3f} mm "
                             f"beyond the bed's {axis} = 0 edge (machine {profile.name})")
        if hi[k] > bed + 1e-9:
            raise InputError(f"the job reaches {axis} = {hi[k]:.3f} mm, {hi[k] - bed:.3f} mm "
                             f"beyond the bed's {bed:g} mm (machine {profile.name})")
