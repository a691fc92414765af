"""Development: unfold a developable folded form into its flat crease pattern (METHOD.md §4).

:func:`develop` takes a triangulated folded form whose interior vertices have angle sum
``2 pi`` (eq. 1) and returns the same sheet laid flat, as a :class:`Development` result
holding a 2D :class:`~rigidfold.pattern.Pattern` (same topology, ``z = 0``) and what was
checked: isometry, orientation and self-overlap of the flat sheet.

Method
------
1. **Checks** (:class:`~rigidfold.errors.InputError` on failure): finite coordinates,
   every vertex in a face, no degenerate triangle, a topological disk (one piece, one
   boundary loop, Euler characteristic 1), and developability: ``|2 pi - sum theta| <=
   tol.angle_sum`` at every interior vertex (the message names the worst vertices).
2. **Layout** across the face-adjacency graph, breadth first from a central face (the
   middle of a double-sweep diameter path, so the deepest face is about half the graph's
   diameter away). Each face is first laid out on its own (its 3D edge lengths and
   angles, corner 0 at the origin, corner 1 on the x axis); the layout then hands a rigid
   motion of the plane from each face to the faces it reaches, turning the child so that
   the shared edge points the same way as in the parent and moving it so that the edge's
   midpoints coincide. The new vertex of a face lands on the **left** of the shared edge
   as the face runs along it, so faces stay counter-clockwise seen from the front. All the
   faces of one BFS level are done together with array operations. Motions are passed
   down the tree, never re-derived from placed vertices: rounding then adds up along a
   path (re-deriving each face's direction from two placed vertices feeds errors back
   through lever arms and makes them grow geometrically with the depth: 2e-5 relative at
   50k vertices, against 2e-11 this way).
3. **Polish**: Gauss-Newton on the relative edge-length residuals
   ``r_e = (|p_v - p_u| - L_e) / L_e`` over all edges (not just the BFS tree), with the
   rigid motion pinned (the root face's first vertex and the perpendicular coordinate of
   its second). Each step solves the sparse normal equations ``(J^T J + mu I) dp = -J^T
   r`` by a sparse LU factorisation (SuperLU, symmetric mode), reused for later steps
   while it keeps halving the error; ``J`` is assembled in one ``coo_matrix`` call from
   the closed-form gradient ``dr_e/dp_v = d_hat / L_e`` (see :func:`_polish`).
4. **Placement**: the sheet is turned to its minimum-area bounding rectangle (rotating
   calipers over the convex hull; among ties the smallest turn), landscape (width >=
   height), and moved so that its bounding box starts at ``(0, 0)``. Only proper rigid
   motions are used, so the crease pattern is seen from the **front**: faces keep their
   counter-clockwise order and mountain/valley keep their sense. Sheet material is
   bought in rectangles, which is why the smallest one is chosen.
5. **Verification** (reported, never raised): the isometry error ``max_e |l_e - L_e| /
   L_e``, faces whose signed area is not positive (flipped), and pairs of faces whose
   interiors overlap (the sheet covers itself: a development can satisfy eq. 1 and still
   wind more than once around a boundary vertex, or spiral over itself). Overlap:
   :func:`overlapping_pairs` — broad phase :func:`rigidfold.intersect.candidate_pairs`
   on the flat coordinates, then the exact separating-axis test of two triangles over
   their six edge normals; a pair overlaps when its separation depth (the smallest shift
   that separates them) exceeds ``tol.overlap`` times its longest edge, so touching along
   an edge or at a vertex is not an overlap. Pairs that provably cannot overlap (sharing
   an edge, or a vertex around which the sheet turns at most once) are not tested.

Status (:class:`DevelopStatus`): ``VALID``; ``NOT_ISOMETRIC`` when the polish cannot bring
the isometry error under ``tol.isometry`` (the input is developable only within the looser
``tol.angle_sum``); ``OVERLAPPING`` when faces overlap or flip.

Examples
--------
A square folded in half along its diagonal develops back to a flat square:

>>> import numpy as np
>>> from rigidfold.pattern import Pattern
>>> folded = Pattern.from_faces([[0, 0, 0], [1, 0, 0], [0.5, 0.5, 0.7071067811865476],
...                              [0, 1, 0]], [[0, 1, 3], [1, 2, 3]])
>>> d = develop(folded)
>>> d.status.name, d.isometry_error < 1e-12, d.pattern.vertices_coords[:, 2].tolist()
('VALID', True, [0.0, 0.0, 0.0, 0.0])
>>> bool(np.allclose(d.pattern.edge_lengths, folded.edge_lengths, rtol=1e-12))
True
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from .errors import InputError
from .pattern import Pattern

__all__ = ["DevelopStatus", "DevelopTolerances", "Development", "develop",
           "overlapping_pairs"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# pairs classified per chunk in the overlap test (memory: ~1 kB per pair)
_OVERLAP_CHUNK = 250_000
# hull directions tried per chunk in the bounding-rectangle search
_HULL_CHUNK = 512


class DevelopStatus(enum.Enum):
    """How a development ended (the value is the JSON spelling)."""

    VALID = "valid"
    OVERLAPPING = "overlapping"          # faces overlap or flip in the plane
    NOT_ISOMETRIC = "not isometric"      # edge lengths off by more than tol.isometry


@dataclass(frozen=True)
class DevelopTolerances:
    """Thresholds of :func:`develop` (dimensionless unless stated).

    Attributes
    ----------
    angle_sum : float
        Radians. An interior vertex with ``|2 pi - sum theta|`` above this is not
        developable: the mesh is refused. The solver converges to 1e-10 rad.
    isometry : float
        Largest relative edge-length error ``|l_2D - l_3D| / l_3D`` of a valid result.
    polish_target : float
        The polish stops once the relative error is below this (or stops improving).
    max_iterations : int
        Cap on Gauss-Newton iterations of the polish.
    overlap : float
        Two faces overlap when their separation depth exceeds ``overlap`` times the
        longest edge of the two.
    degenerate : float
        A face is degenerate when twice its area is below ``degenerate`` times its
        longest edge squared (3D input: refused; 2D result: counted as flipped).
    """

    angle_sum: float = 1e-6
    isometry: float = 1e-9
    polish_target: float = 1e-14
    max_iterations: int = 10
    overlap: float = 1e-9
    degenerate: float = 1e-12

    def __post_init__(self) -> None:
        for name in ("angle_sum", "isometry", "polish_target", "overlap", "degenerate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise InputError(f"tolerance {name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 0):
            raise InputError(f"max_iterations must be an integer >= 0, got "
                             f"{self.max_iterations!r}")


@dataclass(frozen=True, eq=False)
class Development:
    """Outcome of :func:`develop`.

    Attributes
    ----------
    pattern : Pattern
        The crease pattern: the input's topology, assignments, roles, targets and meta
        with flat coordinates ``(N, 3)``, ``z = 0``, in the input's unit; faces CCW seen
        from the front; bounding box from ``(0, 0)`` to ``sheet_size``.
    status : DevelopStatus
    message : str
        One paragraph: what was found and where.
    isometry_error : float
        ``max_e |l_e - L_e| / L_e`` after the polish (``l`` flat, ``L`` folded lengths).
    layout_error : float
        The same before the polish (the breadth-first layout alone).
    edge_errors : (E,) float64
        ``(l_e - L_e) / L_e`` per edge, after the polish.
    angle_sum_residual : float
        ``max |2 pi - sum theta|`` over the interior vertices of the folded input (rad).
    worst_vertex : int or None
        Where that maximum is (None without interior vertices).
    flipped_faces : (K,) int64
        Faces whose flat signed area is not positive (beyond ``tol.degenerate``).
    overlapping_pairs : (P, 2) int64
        Face pairs ``i < j`` whose flat interiors overlap, sorted.
    overlap_depth : (P,) float64
        Their separation depths, in the pattern's unit.
    sheet_size : (float, float)
        Width and height of the flat sheet's bounding box, in ``unit``.
    unit : str
        ``pattern.meta["unit"]``.
    root_face : int
        The face the layout started from.
    layout_depth : int
        Number of breadth-first levels below the root.
    nit : int
        Gauss-Newton iterations of the polish.
    history : tuple of dict
        Per polish iteration: ``iteration``, ``isometry_error``, ``rms_error``, ``step``
        (max vertex move, ``unit``).
    tolerances : DevelopTolerances
    """

    pattern: Pattern
    status: DevelopStatus
    message: str
    isometry_error: float
    layout_error: float
    edge_errors: FloatArray
    angle_sum_residual: float
    worst_vertex: int | None
    flipped_faces: IntArray
    overlapping_pairs: IntArray
    overlap_depth: FloatArray
    sheet_size: tuple[float, float]
    unit: str
    root_face: int
    layout_depth: int
    nit: int
    history: tuple[dict[str, Any], ...]
    tolerances: DevelopTolerances = field(default_factory=DevelopTolerances)

    def __post_init__(self) -> None:
        for name in ("edge_errors", "flipped_faces", "overlapping_pairs", "overlap_depth"):
            a = np.array(getattr(self, name), copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def success(self) -> bool:
        """``status is DevelopStatus.VALID``."""
        return self.status is DevelopStatus.VALID

    @property
    def overlapping_faces(self) -> IntArray:
        """Sorted faces that take part in an overlap or are flipped."""
        return np.unique(np.concatenate([self.overlapping_pairs.ravel(),
                                         self.flipped_faces])).astype(np.int64)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready summary: everything but the pattern (written as FOLD) and the
        per-edge errors (summarised by their maximum)."""
        return {
            "status": self.status.value, "success": self.success, "message": self.message,
            "isometry_error": self.isometry_error, "layout_error": self.layout_error,
            "angle_sum_residual_rad": self.angle_sum_residual,
            "worst_vertex": self.worst_vertex,
            "flipped_faces": self.flipped_faces.tolist(),
            "overlapping_pairs": self.overlapping_pairs.tolist(),
            "overlap_depth": self.overlap_depth.tolist(),
            "sheet_size": list(self.sheet_size), "unit": self.unit,
            "root_face": self.root_face, "layout_depth": self.layout_depth,
            "iterations": self.nit, "history": [dict(h) for h in self.history],
            "tolerances": dict(self.tolerances.__dict__),
            "pattern": {"vertices": self.pattern.n_vertices, "edges": self.pattern.n_edges,
                        "faces": self.pattern.n_faces},
        }


# ============================================================================ entry point
def develop(pattern: Pattern, *, tol: DevelopTolerances | None = None) -> Development:
    """Unfold a developable triangulated disk into the plane.

    Parameters
    ----------
    pattern : Pattern
        The folded form: ``vertices_coords`` (N, 3) float64 in ``meta["unit"]``, faces
        CCW seen from the front. Must be a disk whose interior vertices have angle sum
        ``2 pi`` within ``tol.angle_sum``.
    tol : DevelopTolerances, optional
        Thresholds (defaults: refuse beyond 1e-6 rad, valid within 1e-9 relative).

    Returns
    -------
    Development
        The flat crease pattern and what was checked. Overlap, flipped faces and an
        isometry error above ``tol.isometry`` are reported in ``status`` / ``message``,
        not raised.

    Raises
    ------
    InputError
        Non-finite coordinates; a vertex in no face; a degenerate face; not a disk (more
        than one piece, no boundary, several boundary loops); not developable (the message
        names up to five worst vertices with their residuals ``2 pi - sum theta``).

    Notes
    -----
    See the module docstring for the layout, polish, placement and checks. Cost: three
    breadth-first sweeps and one layout, each one array pass per level; one sparse LU of
    a ``2N x 2N`` matrix per polish iteration (none when the layout is already exact);
    the overlap broad phase and the separating-axis test over its candidate pairs.
    """
    tol = DevelopTolerances() if tol is None else tol
    if not isinstance(pattern, Pattern):
        raise InputError(f"develop() needs a Pattern, got {type(pattern).__name__}")
    X = np.asarray(pattern.vertices_coords, dtype=np.float64)
    Fv = np.asarray(pattern.faces_vertices, dtype=np.int64)
    _check_mesh(pattern, X, Fv, tol)
    residual, worst = _check_developable(pattern, tol)

    L = pattern.edge_lengths
    ev = pattern.edges_vertices
    faces_faces = _faces_faces(pattern)
    root = _central_face(faces_faces)
    P, depth = _layout(X, Fv, faces_faces, root)
    layout_err = _relative_errors(P, ev, L)
    P, history = _polish(P, ev, L, Fv[root, :2], tol)
    P = _place(P)
    errors = _relative_errors(P, ev, L)
    iso = float(np.abs(errors).max()) if errors.size else 0.0
    flat = pattern.with_coords(np.column_stack([P, np.zeros(P.shape[0])]))

    area2 = _signed_double_areas(P, Fv)
    longest2 = _longest_edge_squared(P, Fv)
    flipped = np.flatnonzero(area2 <= tol.degenerate * longest2).astype(np.int64)
    pairs, depths = overlapping_pairs(P, Fv, eps=tol.overlap)
    width, height = (float(v) for v in P.max(axis=0) - P.min(axis=0))
    unit = str(pattern.meta.get("unit", "mm"))
    if iso > tol.isometry:
        status = DevelopStatus.NOT_ISOMETRIC
    elif flipped.size or pairs.shape[0]:
        status = DevelopStatus.OVERLAPPING
    else:
        status = DevelopStatus.VALID
    message = _message(status, iso, errors, ev, flipped, pairs, depths, tol, unit,
                       (width, height), residual)
    return Development(
        pattern=flat, status=status, message=message, isometry_error=iso,
        layout_error=float(np.abs(layout_err).max()) if layout_err.size else 0.0,
        edge_errors=errors, angle_sum_residual=residual, worst_vertex=worst,
        flipped_faces=flipped, overlapping_pairs=pairs, overlap_depth=depths,
        sheet_size=(width, height), unit=unit, root_face=int(root), layout_depth=depth,
        nit=len(history) - 1, history=tuple(history), tolerances=tol)


# ============================================================================ checks
def _check_mesh(pattern: Pattern, X: FloatArray, Fv: IntArray, tol: DevelopTolerances) -> None:
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"vertices_coords[{bad[0]}] is not finite: {X[bad[0]].tolist()} "
                         f"({bad.size} vertices are not finite)")
    used = np.zeros(pattern.n_vertices, dtype=bool)
    used[Fv.ravel()] = True
    if not used.all():
        v = np.flatnonzero(~used)
        raise InputError(f"vertex {v[0]} belongs to no face ({v.size} such vertices): "
                         "a development places only vertices of faces; remove them first")
    area2 = 2.0 * pattern.face_areas
    longest2 = _longest_edge_squared(X, Fv)
    degenerate = np.flatnonzero(area2 <= tol.degenerate * longest2)
    if degenerate.size:
        f = int(degenerate[0])
        raise InputError(f"face {f} {Fv[f].tolist()} is degenerate (area "
                         f"{area2[f] / 2:.3g} with longest edge {np.sqrt(longest2[f]):.3g}; "
                         f"{degenerate.size} such faces): it cannot be laid out by its "
                         "edge lengths")
    ff = _faces_faces(pattern)
    n_pieces = _face_components(ff)
    if n_pieces > 1:
        raise InputError(f"the pattern is not a disk: its faces form {n_pieces} separate "
                         "pieces; develop each piece on its own")
    loops = pattern.boundary_loops
    if not loops:
        raise InputError("the pattern is not a disk: it has no boundary (a closed "
                         "surface); cut it open along a tree of edges first")
    if len(loops) > 1:
        raise InputError(f"the pattern is not a disk: it has {len(loops)} boundary loops "
                         "(a surface with holes, such as an annulus); cut it open between "
                         "the loops first")
    chi = pattern.euler_characteristic
    if chi != 1:
        raise InputError(f"the pattern is not a disk: its Euler characteristic V - E + F is "
                         f"{chi}, a disk has 1 (one boundary loop and handles: cut the "
                         "handles open first)")


def _check_developable(pattern: Pattern, tol: DevelopTolerances) -> tuple[float, int | None]:
    res = pattern.developability_residual
    if res.size == 0:
        return 0.0, None
    a = np.abs(res)
    k = int(np.argmax(a))
    worst = int(pattern.interior_vertices[k])
    bad = np.flatnonzero(a > tol.angle_sum)
    if bad.size:
        top = bad[np.argsort(-a[bad], kind="stable")[:5]]
        listed = ", ".join(f"vertex {int(pattern.interior_vertices[i])} "
                           f"({res[i]:+.3g} rad)" for i in top)
        raise InputError(f"the pattern is not developable: 2π − Σθ exceeds "
                         f"{tol.angle_sum:.3g} rad at {bad.size} of {res.size} interior "
                         f"vertices; worst: {listed} (solve it first, e.g. "
                         "`rigidfold design`)")
    return float(a[k]), worst


# ============================================================================ topology
def _faces_faces(pattern: Pattern) -> IntArray:
    """(F, 3) face across side ``i`` (corners ``i -> i+1``) of each face, -1 on the boundary."""
    fe = pattern.faces_edges
    ef = pattern.edges_faces[fe]                          # (F, 3, 2)
    me = np.arange(pattern.n_faces)[:, None]
    return np.where(ef[..., 0] == me, ef[..., 1], ef[..., 0]).astype(np.int64)


def _face_components(faces_faces: IntArray) -> int:
    nF = faces_faces.shape[0]
    f, i = np.nonzero(faces_faces >= 0)
    g = sp.coo_matrix((np.ones(f.size, dtype=np.int8), (f, faces_faces[f, i])),
                      shape=(nF, nF))
    return int(connected_components(g, directed=False)[0])


def _bfs(faces_faces: IntArray, root: int
         ) -> tuple[IntArray, list[tuple[IntArray, IntArray, IntArray]]]:
    """Breadth-first levels of the face graph from ``root``.

    Returns the level of every face and, per level after the root, the faces first
    reached at that level, the side (``0..2``) of each that faces its parent, and the
    parent.
    """
    nF = faces_faces.shape[0]
    level = np.full(nF, -1, dtype=np.int64)
    level[root] = 0
    frontier = np.array([root], dtype=np.int64)
    steps: list[tuple[IntArray, IntArray, IntArray]] = []
    k = 0
    while frontier.size:
        nb = faces_faces[frontier].ravel()                 # (3k,) parents' neighbours
        parent = np.repeat(frontier, 3)
        ok = nb >= 0
        nb, parent = nb[ok], parent[ok]
        ok = level[nb] < 0
        nb, parent = nb[ok], parent[ok]
        nb, first = np.unique(nb, return_index=True)
        parent = parent[first]
        if nb.size == 0:
            break
        k += 1
        level[nb] = k
        side = np.argmax(faces_faces[nb] == parent[:, None], axis=1).astype(np.int64)
        steps.append((nb, side, parent))
        frontier = nb
    return level, steps


def _central_face(faces_faces: IntArray) -> int:
    """A face near the centre of the face graph (double sweep over a diameter path)."""
    lv0, _ = _bfs(faces_faces, 0)
    a = int(np.argmax(lv0))
    da, _ = _bfs(faces_faces, a)
    b = int(np.argmax(da))
    db, _ = _bfs(faces_faces, b)
    return int(np.argmin(np.maximum(da, db)))


# ============================================================================ layout
def _local_triangles(X: FloatArray, Fv: IntArray) -> FloatArray:
    """(F, 3, 2) each face in its own plane: corner 0 at the origin, corner 1 on +x,
    corner 2 above (CCW), with the face's 3D edge lengths and angles."""
    a, b, c = X[Fv[:, 0]], X[Fv[:, 1]], X[Fv[:, 2]]
    e, d = b - a, c - a
    le = np.linalg.norm(e, axis=1)
    T = np.zeros((Fv.shape[0], 3, 2))
    T[:, 1, 0] = le
    T[:, 2, 0] = np.einsum("ij,ij->i", d, e) / le
    T[:, 2, 1] = np.linalg.norm(np.cross(e, d), axis=1) / le
    return T


def _layout(X: FloatArray, Fv: IntArray, faces_faces: IntArray,
            root: int) -> tuple[FloatArray, int]:
    """Breadth-first layout: (N, 2) flat positions and the number of levels.

    Every face carries a rigid motion ``(angle_f, t_f)`` of the plane that maps its
    local triangle (:func:`_local_triangles`) into the sheet. A child face ``g`` found
    across side ``a -> b`` of its own (the parent traverses it ``b -> a``) is turned so
    that the edge has the same direction as in the parent, ``angle_g = angle_f +
    arg_f(a -> b) - arg_g(a -> b)``, and moved so that the edge midpoints coincide.
    Motions are passed from face to face, never re-derived from vertex positions, so
    rounding errors add up along a path of the tree (they do not feed back through the
    lever arms of placed vertices, which makes them grow geometrically with the depth).
    A vertex takes its position from the first face that reaches it.
    """
    N = X.shape[0]
    nF = Fv.shape[0]
    T = _local_triangles(X, Fv)
    angle = np.zeros(nF)
    shift = np.zeros((nF, 2))
    P = np.full((N, 2), np.nan)
    placed = np.zeros(N, dtype=bool)
    P[Fv[root]] = T[root]
    placed[Fv[root]] = True
    _, steps = _bfs(faces_faces, root)
    for faces, side, parents in steps:
        a = Fv[faces, side]
        b = Fv[faces, (side + 1) % 3]
        ia = np.argmax(Fv[parents] == a[:, None], axis=1)
        ib = np.argmax(Fv[parents] == b[:, None], axis=1)
        pa, pb = T[parents, ia], T[parents, ib]
        ga, gb = T[faces, side], T[faces, (side + 1) % 3]
        dp, dg = pb - pa, gb - ga
        ang = angle[parents] + np.arctan2(dp[:, 1], dp[:, 0]) - np.arctan2(dg[:, 1], dg[:, 0])
        ang = np.remainder(ang + np.pi, 2 * np.pi) - np.pi
        angle[faces] = ang
        mid_parent = _turn(0.5 * (pa + pb), angle[parents]) + shift[parents]
        shift[faces] = mid_parent - _turn(0.5 * (ga + gb), ang)
        w_corner = (side + 2) % 3
        w = Fv[faces, w_corner]
        new = ~placed[w]
        w, first = np.unique(w[new], return_index=True)
        k = np.flatnonzero(new)[first]
        P[w] = _turn(T[faces[k], w_corner[k]], ang[k]) + shift[faces[k]]
        placed[w] = True
    return P, len(steps)


def _turn(v: FloatArray, angle: FloatArray) -> FloatArray:
    """Rows of ``v`` (K, 2) turned by ``angle`` (K,) counter-clockwise."""
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def _relative_errors(P: FloatArray, ev: IntArray, L: FloatArray) -> FloatArray:
    return np.linalg.norm(P[ev[:, 1]] - P[ev[:, 0]], axis=1) / L - 1.0


# ============================================================================ polish
def _polish(P: FloatArray, ev: IntArray, L: FloatArray, pin: IntArray,
            tol: DevelopTolerances) -> tuple[FloatArray, list[dict[str, Any]]]:
    """Gauss-Newton on all relative edge-length residuals, rigid motion pinned.

    ``pin = (a, b)``: ``a`` at the origin and ``b`` on the x axis stay there (their three
    coordinates ``a.x, a.y, b.y`` are not unknowns), which removes the three rigid
    motions of the plane so that ``J^T J`` is positive definite for a rigid layout.

    The normal matrix gets a Levenberg-Marquardt term ``mu I``, ``mu = 1e-10 mean
    diag(J^T J)``, so that its factorisation exists even for a flexible layout, and is
    factored by SuperLU in symmetric mode (diagonal pivots, minimum-degree ordering of
    ``A + A^T``; threshold pivoting off the diagonal can make the fill, and the time,
    explode on this SPD matrix). A factorisation is **reused** for the next steps (a chord
    iteration: near the solution ``J`` hardly changes) and refreshed only when a step
    reduces the error by less than half; the polish stops when a fresh factorisation
    does not halve the error, when the error is below ``tol.polish_target`` or the
    rounding floor ``4 eps R / median(L)`` (``R`` the sheet's radius), or after
    ``tol.max_iterations`` steps.
    """
    N = P.shape[0]
    a, b = int(pin[0]), int(pin[1])
    col = np.arange(2 * N, dtype=np.int64)
    fixed = np.zeros(2 * N, dtype=bool)
    fixed[[2 * a, 2 * a + 1, 2 * b + 1]] = True
    col[~fixed] = np.arange(int((~fixed).sum()))
    col[fixed] = -1
    n_free = int((~fixed).sum())
    E = ev.shape[0]
    rows = np.repeat(np.arange(E), 4)
    cols_all = np.column_stack([2 * ev[:, 0], 2 * ev[:, 0] + 1,
                                2 * ev[:, 1], 2 * ev[:, 1] + 1]).ravel()
    cols = col[cols_all]
    keep = cols >= 0

    def evaluate(Q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        d = Q[ev[:, 1]] - Q[ev[:, 0]]
        length = np.linalg.norm(d, axis=1)
        return length / L - 1.0, d, length

    r, d, length = evaluate(P)
    err = float(np.abs(r).max()) if E else 0.0
    history = [{"iteration": 0, "isometry_error": err,
                "rms_error": float(np.sqrt(np.mean(r ** 2))) if E else 0.0, "step": 0.0,
                "factorised": False}]
    # rounding floor of a relative length error: coordinates of size R carry errors of
    # about eps R, edges are about median(L) long
    R = float(np.abs(P - P.mean(axis=0)).max()) if N else 0.0
    target = max(tol.polish_target,
                 4.0 * np.finfo(float).eps * R / float(np.median(L)) if E else 0.0)
    lu = None
    for it in range(1, tol.max_iterations + 1):
        if err <= target or n_free == 0:
            break
        g = d / (length * L)[:, None]                   # dr_e / dp_v = d_hat / L_e
        vals = np.column_stack([-g, g]).ravel()
        J = sp.coo_matrix((vals[keep], (rows[keep], cols[keep])), shape=(E, n_free)).tocsr()
        fresh = lu is None
        if fresh:
            A = (J.T @ J).tocsc()
            mu = 1e-10 * float(A.diagonal().mean())
            try:
                lu = spla.splu((A + mu * sp.identity(n_free, format="csc")).tocsc(),
                               permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options={"SymmetricMode": True})
            except RuntimeError:                        # no usable factorisation
                break
        full = np.zeros(2 * N)
        full[~fixed] = lu.solve(-(J.T @ r))
        dP = full.reshape(N, 2)
        Q = P + dP
        r_new, d_new, length_new = evaluate(Q)
        err_new = float(np.abs(r_new).max())
        improved = bool(np.isfinite(err_new) and err_new < err)
        if improved:
            halved = err_new <= 0.5 * err
            P, r, d, length, err = Q, r_new, d_new, length_new, err_new
            history.append({"iteration": it, "isometry_error": err,
                            "rms_error": float(np.sqrt(np.mean(r ** 2))),
                            "step": float(np.abs(dP).max()), "factorised": fresh})
            if halved:
                continue
        if fresh:
            break                                       # at the floor: no further progress
        lu = None                                       # stale factorisation: refresh
    return P, history


# ============================================================================ placement
def _place(P: FloatArray) -> FloatArray:
    """Turn to the minimum-area bounding rectangle, landscape, bounding box from 0."""
    c = P.mean(axis=0)
    Q = P - c
    theta = _min_rectangle_angle(Q)
    ct, st = np.cos(theta), np.sin(theta)
    Q = Q @ np.array([[ct, -st], [st, ct]])          # turn by -theta (row vectors)
    w, h = Q.max(axis=0) - Q.min(axis=0)
    if h > w * (1.0 + 1e-12):
        Q = np.column_stack([-Q[:, 1], Q[:, 0]])     # turn by +90°
    return Q - Q.min(axis=0)


def _min_rectangle_angle(Q: FloatArray) -> float:
    """Direction (radians, in (-pi/4, pi/4]) of a hull edge giving the smallest
    bounding-rectangle area; among near-ties (1e-9 relative) the smallest |angle|."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        H = Q[ConvexHull(Q).vertices]
    except (QhullError, ValueError):                 # collinear or too few points
        return 0.0
    D = np.roll(H, -1, axis=0) - H
    ang = np.arctan2(D[:, 1], D[:, 0])
    ang = (ang + np.pi / 4) % (np.pi / 2) - np.pi / 4    # rectangle symmetry: mod 90°
    ang = np.where(np.isclose(ang, -np.pi / 4), np.pi / 4, ang)
    ang = np.unique(np.concatenate([[0.0], ang]))
    areas = np.empty(ang.size)
    for k0 in range(0, ang.size, _HULL_CHUNK):
        t = ang[k0:k0 + _HULL_CHUNK]
        u = H[:, 0][None, :] * np.cos(t)[:, None] + H[:, 1][None, :] * np.sin(t)[:, None]
        v = -H[:, 0][None, :] * np.sin(t)[:, None] + H[:, 1][None, :] * np.cos(t)[:, None]
        areas[k0:k0 + t.size] = np.ptp(u, axis=1) * np.ptp(v, axis=1)
    near = areas <= areas.min() * (1.0 + 1e-9)
    cand = ang[near]
    return float(cand[np.argmin(np.abs(cand))])


# ============================================================================ verification
def _signed_double_areas(P: FloatArray, Fv: IntArray) -> FloatArray:
    A, B, C = P[Fv[:, 0]], P[Fv[:, 1]], P[Fv[:, 2]]
    u, v = B - A, C - A
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _longest_edge_squared(X: FloatArray, Fv: IntArray) -> FloatArray:
    T = X[Fv]
    e = T - np.roll(T, -1, axis=1)
    return np.einsum("fij,fij->fi", e, e).max(axis=1)


def overlapping_pairs(coords: NDArray, faces: NDArray, *, eps: float = 1e-9
                      ) -> tuple[IntArray, FloatArray]:
    """Pairs of flat triangles whose interiors overlap (beyond touching).

    Parameters
    ----------
    coords : (N, 2) or (N, 3) float
        Flat coordinates (``z`` is ignored), any length unit.
    faces : (F, 3) int
        Triangles (of one sheet: faces that share a vertex share it by index).
    eps : float
        A pair overlaps when its separation depth exceeds ``eps`` times its longest edge.

    Returns
    -------
    pairs : (P, 2) int64
        ``i < j``, lexicographically sorted.
    depth : (P,) float64
        Separation depth of each pair: the smallest translation that separates the two
        triangles (separating-axis theorem: the minimum over the six unit edge normals of
        the overlap of the two projections), in the unit of ``coords``.

    Notes
    -----
    Broad phase :func:`rigidfold.intersect.candidate_pairs`. Pairs are skipped, without
    the exact test, when they cannot overlap:

    - two CCW faces sharing an edge lie on opposite sides of it;
    - two faces sharing a *simple* vertex ``v`` — every face around ``v`` CCW and their
      angles at ``v`` summing to at most ``2 pi (1 + eps)`` — lie in disjoint wedges at
      ``v`` (consecutive faces of the ring share their bounding rays), hence are disjoint.

    A vertex around which the sheet winds more than once (a boundary vertex with more
    than ``2 pi``) is not simple, so the overlap it causes is found.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0., 0], [2, 0], [0, 2], [1, 1], [3, 1], [1, 3]])
    >>> pairs, depth = overlapping_pairs(V, [[0, 1, 2], [3, 4, 5]])
    >>> pairs.tolist(), depth.round(6).tolist()     # they overlap by 0 along (1, 1)
    ([], [])
    >>> V[3:] -= 0.5
    >>> pairs, depth = overlapping_pairs(V, [[0, 1, 2], [3, 4, 5]])
    >>> pairs.tolist(), depth.round(6).tolist()
    ([[0, 1]], [0.707107])
    """
    from .intersect import candidate_pairs

    X = np.asarray(coords, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    P2 = np.ascontiguousarray(X[:, :2])
    N = P2.shape[0]
    pairs = candidate_pairs(np.column_stack([P2, np.zeros(N)]), F)
    if pairs.size:
        ccw = _signed_double_areas(P2, F) > 0
        theta = _flat_sector_angles(P2, F)
        turn = np.bincount(F.ravel(), weights=theta.ravel(), minlength=N)
        bad_around = np.bincount(F[~ccw].ravel(), minlength=N) > 0
        simple = (turn <= 2 * np.pi * (1 + eps)) & ~bad_around
        fa, fb = F[pairs[:, 0]], F[pairs[:, 1]]
        n_shared = np.zeros(pairs.shape[0], dtype=np.int64)
        at_simple = np.zeros(pairs.shape[0], dtype=bool)
        for i in range(3):
            for j in range(3):
                same = fa[:, i] == fb[:, j]
                n_shared += same
                at_simple |= same & simple[fa[:, i]]
        both_ccw = ccw[pairs[:, 0]] & ccw[pairs[:, 1]]
        safe = (both_ccw & (n_shared >= 2)) | at_simple
        pairs = pairs[~safe]
    out_p, out_d = [], []
    for k0 in range(0, pairs.shape[0], _OVERLAP_CHUNK):
        pr = pairs[k0:k0 + _OVERLAP_CHUNK]
        A = P2[F[pr[:, 0]]]
        B = P2[F[pr[:, 1]]]
        depth = _separation_depth(A, B)
        longest = np.sqrt(np.maximum(_tri_longest2(A), _tri_longest2(B)))
        hit = depth > eps * longest
        out_p.append(pr[hit])
        out_d.append(depth[hit])
    if not out_p:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    return np.concatenate(out_p).astype(np.int64), np.concatenate(out_d)


def _flat_sector_angles(P: FloatArray, F: IntArray) -> FloatArray:
    """(F, 3) unsigned corner angles of flat triangles."""
    T = P[F]
    a = np.roll(T, -1, axis=1) - T
    b = np.roll(T, 1, axis=1) - T
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.arctan2(np.abs(cross), dot)


def _tri_longest2(T: FloatArray) -> FloatArray:
    e = T - np.roll(T, -1, axis=1)
    d = e[..., 0] ** 2 + e[..., 1] ** 2
    return np.maximum(np.maximum(d[:, 0], d[:, 1]), d[:, 2])


def _separation_depth(A: FloatArray, B: FloatArray) -> FloatArray:
    """(P,) separation depth of triangle pairs ``A``, ``B`` of shape (P, 3, 2).

    Column operations over the six axes and three corners (numpy reductions over
    length-3 axes are many times slower)."""
    depth = np.full(A.shape[0], np.inf)
    for T in (A, B):
        for k in range(3):
            ex = T[:, (k + 1) % 3, 0] - T[:, k, 0]
            ey = T[:, (k + 1) % 3, 1] - T[:, k, 1]
            norm = np.hypot(ex, ey)
            nx, ny = -ey / norm, ex / norm
            pa = [nx * A[:, i, 0] + ny * A[:, i, 1] for i in range(3)]
            pb = [nx * B[:, i, 0] + ny * B[:, i, 1] for i in range(3)]
            hi = np.minimum(np.maximum(np.maximum(pa[0], pa[1]), pa[2]),
                            np.maximum(np.maximum(pb[0], pb[1]), pb[2]))
            lo = np.maximum(np.minimum(np.minimum(pa[0], pa[1]), pa[2]),
                            np.minimum(np.minimum(pb[0], pb[1]), pb[2]))
            np.minimum(depth, hi - lo, out=depth)
    return depth


# ============================================================================ messages
def _message(status: DevelopStatus, iso: float, errors: FloatArray, ev: IntArray,
             flipped: IntArray, pairs: IntArray, depths: FloatArray,
             tol: DevelopTolerances, unit: str, size: tuple[float, float],
             residual: float) -> str:
    parts = []
    if status is DevelopStatus.VALID:
        parts.append(f"developed to a {size[0]:.4g} × {size[1]:.4g} {unit} sheet; edge "
                     f"lengths kept within {iso:.2g} (relative), no overlap")
    if iso > tol.isometry:
        e = int(np.argmax(np.abs(errors)))
        parts.append(f"not isometric: edge {e} {ev[e].tolist()} is off by {errors[e]:+.3g} "
                     f"(relative), above {tol.isometry:.3g}; the folded form is developable "
                     f"only to {residual:.3g} rad")
    if flipped.size:
        parts.append(f"{flipped.size} face(s) flip over in the plane (first: "
                     f"{', '.join(map(str, flipped[:5].tolist()))})")
    if pairs.shape[0]:
        k = int(np.argmax(depths))
        faces = np.unique(pairs)
        parts.append(f"the flat sheet overlaps itself: {pairs.shape[0]} face pair(s), "
                     f"{faces.size} faces; deepest faces {pairs[k].tolist()} by "
                     f"{depths[k]:.3g} {unit}")
    return "; ".join(parts)
