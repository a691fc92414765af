"""Regularising a drawn crease pattern: the least change of its flat vertex positions
after which it is exactly consistent with rigid panels and its assignment.

A drawing misses the exact angles of a rigid-foldable pattern by its rounding (~1e-5 rad
is typical); with exactly rigid panels such a pattern locks in the flat state. The
condition used here is Kawasaki's theorem at every flat-foldable interior vertex: walking
around the vertex, the sector angles between consecutive creases (sums of the triangle
corners between two M/V creases: the J/F edges that triangulate a panel do not split a
sector) alternate in sign and sum to zero,

    g_v = sum_k s_k theta_k = 0,      s_k = +-1 flipping at every crease,

which, with the angles of a planar vertex summing to 2 pi, is "alternating sums = pi".
For flat-foldable quadrilateral meshes (Miura and its generalisations) Kawasaki at every
vertex is the known sufficient condition for a rigid folding motion out of flat (Tachi
2009). In the plane a triangulated panel is planar by construction, so the rows are on
the vertices' creases only.

Vertices that are not flat-foldable by their assignment (an unassigned U crease, an odd
number of M/V creases, or no crease at all) contribute no row: nothing is asked of them,
and they move only as far as the rows of their neighbours need. Boundary vertices carry
no row but are free to move.

The positions ``x, y`` of all vertices are solved by least-norm Gauss-Newton steps
``X <- X - C^T (C C^T)^-1 g`` (:func:`rigidfold.linalg.least_norm`) with the closed-form
sector-angle gradients of :func:`rigidfold.geometry.sector_angle_gradients`, until
``max |g| <= 1e-12`` rad. The least-norm step from the drawing is, to first order, the
least change of the vertex positions.

Status (issue 11, scope 1): not yet used by ``import``/``fold``/``simulate``. Kawasaki at
every vertex is measured NOT sufficient for a drawn Miura: Origami Simulator's
``miura-ori.svg`` regularised this way (largest move 2.4e-4 mm) still stalls at fold
fraction 6e-4 with exact panels, because the least-norm change keeps every vertex
flat-foldable but not the quads' fold-angle compatibility (the product of the degree-4
vertices' tangent ratios around each quad). The sufficient condition is a slightly folded
state's loop closures solved jointly with the planar positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import geometry
from .errors import InputError
from .linalg import least_norm
from .pattern import Pattern, edge_index

__all__ = ["RegularizeResult", "kawasaki_rows", "regularize", "default_tolerance"]

CREASES = ("M", "V")


@dataclass(frozen=True)
class RegularizeResult:
    """Outcome of :func:`regularize`.

    Attributes
    ----------
    pattern : Pattern
        The regularised pattern (the input's topology, new flat coordinates).
    max_move : float
        Largest vertex displacement, in the pattern's coordinate unit (mm for a drawing).
    max_move_vertex : int
        The vertex that moved most (-1 when none moved).
    residual_before, residual_after : float
        Largest |Kawasaki residual| (rad) before and after.
    n_rows : int
        Number of vertices whose Kawasaki condition was imposed.
    skipped_vertices : int
        Interior vertices with creases that are not flat-foldable by assignment (U or odd
        degree): no row.
    iterations : int
    tolerance : float
        The largest move allowed (same unit as ``max_move``).
    """

    pattern: Pattern
    max_move: float
    max_move_vertex: int
    residual_before: float
    residual_after: float
    n_rows: int
    skipped_vertices: int
    iterations: int
    tolerance: float

    def note(self) -> str:
        """One line for reports and FOLD ``frame_description``."""
        return (f"regularised: Kawasaki at {self.n_rows} vertices to "
                f"{self.residual_after:.1e} rad (was {self.residual_before:.1e}), largest "
                f"vertex move {self.max_move:.3g} (vertex {self.max_move_vertex})")


def default_tolerance(pattern: Pattern) -> float:
    """1e-3 of the flat sheet's bounding-box diagonal."""
    X = np.asarray(pattern.vertices_coords, dtype=float)
    if X.shape[0] == 0:
        return 0.0
    return 1e-3 * float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))


def kawasaki_rows(pattern: Pattern) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The corners and signs of the Kawasaki rows.

    Returns ``(row_vertex, corner, sign, skipped)``: ``corner`` (flattened ``f*3+i``)
    enters the row of ``row_vertex[row]`` with ``sign``; as COO triplets ``(row, corner,
    sign)`` via :func:`_row_triplets`. ``skipped`` counts interior vertices with creases
    left out (U crease or odd M/V degree).
    """
    ptr, ring = pattern.vertex_rings
    F = np.asarray(pattern.faces_vertices, dtype=np.int64)
    flat = F.ravel()
    nv = pattern.n_vertices
    ev_assign = np.asarray(pattern.edges_assignment)
    boundary = np.asarray(pattern.vertices_boundary)
    # for each ring corner: the edge to the next corner CCW is (v, b) with b the corner's
    # previous vertex in its face
    f = ring // 3
    i = ring % 3
    v_of = flat[ring]
    b = F[f, (i + 2) % 3]
    e = edge_index(pattern.edges_vertices, np.stack([v_of, b], axis=1), nv)
    assign = np.where(e >= 0, ev_assign[np.maximum(e, 0)], "J")
    counts = np.diff(ptr)
    owner = np.repeat(np.arange(nv), counts)          # the vertex of each ring entry
    is_crease = ~np.isin(assign, ("J", "F", "B"))
    bad = is_crease & ~np.isin(assign, CREASES)       # U (or anything not M/V)
    n_crease = np.bincount(owner, weights=is_crease, minlength=nv).astype(np.int64)
    n_bad = np.bincount(owner, weights=bad, minlength=nv).astype(np.int64)
    interior = ~boundary & (n_crease > 0)
    keep_v = interior & (n_bad == 0) & (n_crease % 2 == 0)
    skipped = int(np.count_nonzero(interior & ~keep_v))
    # sign flips after every crease edge (the edge after ring entry k): the number of
    # creases strictly before entry k within its ring
    cs = np.cumsum(is_crease)
    start = ptr[:-1][owner]
    before = cs - is_crease - np.where(start > 0, cs[np.maximum(start - 1, 0)], 0)
    keep = keep_v[owner]
    sign = np.where(before[keep] % 2 == 0, 1.0, -1.0)
    return owner[keep], ring[keep], sign, skipped


def _residual_and_jacobian(X2: np.ndarray, F: np.ndarray, row: np.ndarray,
                           corner: np.ndarray, sign: np.ndarray, m: int,
                           jac: bool = True):
    n = X2.shape[0]
    X = np.column_stack([X2, np.zeros(n)])
    if jac:
        theta, grad = geometry.sector_angle_gradients(X, F)
    else:
        theta, grad = geometry.sector_angles(X, F), None
    th = theta.ravel()[corner]
    g = np.bincount(row, weights=sign * th, minlength=m)
    if not jac:
        return g, None
    fi = corner // 3
    ci = corner % 3
    gr = grad[fi, ci]                      # (k, 3 vertices, 3 coords)
    verts = F[fi]                          # (k, 3)
    rr = np.repeat(row, 6)
    cols = (2 * verts[:, :, None] + np.arange(2)[None, None, :]).reshape(-1)
    vals = (sign[:, None, None] * gr[:, :, :2]).reshape(-1)
    C = sp.csr_matrix((vals, (rr, cols)), shape=(m, 2 * n))
    return g, C


def regularize(pattern: Pattern, *, tol_mm: float | None = None, atol: float = 1e-12,
               max_iterations: int = 50, name: str = "pattern") -> RegularizeResult:
    """The least change of ``pattern``'s flat vertex positions that makes Kawasaki hold
    exactly (to ``atol`` rad) at every flat-foldable interior vertex.

    Parameters
    ----------
    pattern : Pattern
        A flat crease pattern (z = 0), triangulated, J/F edges inside panels.
    tol_mm : float, optional
        Largest vertex move allowed, in the pattern's unit; default
        :func:`default_tolerance` (1e-3 of the sheet's diagonal).
    name : str
        The file named in errors.

    Raises
    ------
    InputError
        The pattern is not flat, the iteration did not converge, or the largest move
        exceeds ``tol_mm`` (the message says by how much and which vertex).
    """
    X0 = np.asarray(pattern.vertices_coords, dtype=float)
    tol = default_tolerance(pattern) if tol_mm is None else float(tol_mm)
    if X0.shape[0] and np.max(np.abs(X0[:, 2])) > 1e-9 * max(1.0, np.max(np.abs(X0))):
        raise InputError("only a flat crease pattern (z = 0) can be regularised", name)
    row_v, corner, sign, skipped = kawasaki_rows(pattern)
    uniq, row = np.unique(row_v, return_inverse=True)
    m = uniq.size
    F = np.asarray(pattern.faces_vertices, dtype=np.int64)
    X2 = X0[:, :2].copy()
    g, C = _residual_and_jacobian(X2, F, row, corner, sign, m)
    before = float(np.max(np.abs(g))) if m else 0.0
    it = 0
    prev = None
    while m and np.max(np.abs(g)) > atol:
        if it >= max_iterations:
            raise InputError(f"regularisation did not converge: Kawasaki residual "
                             f"{np.max(np.abs(g)):.2g} rad after {it} steps", name)
        ln = least_norm(C, previous=prev)
        prev = ln
        dx = ln.step(g)
        X2 = X2 - dx.reshape(-1, 2)
        it += 1
        g, C = _residual_and_jacobian(X2, F, row, corner, sign, m)
    after = float(np.max(np.abs(g))) if m else 0.0
    move = np.linalg.norm(X2 - X0[:, :2], axis=1)
    k = int(np.argmax(move)) if move.size and move.max() > 0 else -1
    mmax = float(move[k]) if k >= 0 else 0.0
    if mmax > tol:
        raise InputError(f"the drawing is {mmax:.3g} (at vertex {k}, "
                         f"{X0[k, 0]:.6g}, {X0[k, 1]:.6g}) from a flat-foldable pattern, "
                         f"more than the tolerance {tol:.3g} (--regularize-tol)", name)
    X = np.column_stack([X2, np.zeros(X2.shape[0])])
    res = RegularizeResult(pattern, mmax, k, before, after, m, skipped, it, tol)
    out = pattern.with_coords(X if it else X0, regularized=res.note())
    return RegularizeResult(out, mmax, k, before, after, m, skipped, it, tol)
