"""Constraint families of the solver and their closed-form sparse Jacobians (METHOD.md §3).

Each family is a pure function ``family(pattern, X, items) -> Residual`` of the vertex
coordinates ``X`` (N, 3): the residual values of the chosen ``items`` (interior vertices,
creases, foldline/vertex pairs, boundary runs) and their Jacobian with respect to the
flattened coordinates ``X.ravel()`` (3N columns), assembled in one COO call from
closed-form gradients (eq. 8: chain rule through sector and fold angles). Which items are
*active* is decided separately (``active_*`` functions), so that a Jacobian can be checked
against finite differences with the active set held fixed.

Only the topology of ``pattern`` is used (faces, edges, assignments, rings); the
coordinates are always the explicit ``X``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from . import geometry
from .pattern import Pattern

__all__ = [
    "Residual",
    "developability",
    "fold_limit",
    "active_fold_limit",
    "cropped_fold_angles",
    "flat_joins",
    "pinned",
    "boundary_turning",
    "active_boundary_runs",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Residual:
    """Values and Jacobian of one constraint family on its chosen items.

    Attributes
    ----------
    name : str
    items : (m,) or (m, k) int
        What each row refers to (vertex, edge, (foldline, vertex) ...), for reports.
    values : (m,) float
    jacobian : (m, 3N) scipy.sparse.csr_matrix
    """

    name: str
    items: NDArray
    values: FloatArray
    jacobian: sp.csr_matrix

    @property
    def size(self) -> int:
        return int(self.values.size)


def _coo(rows: IntArray, verts: IntArray, grads: FloatArray, m: int, n_vertices: int
         ) -> sp.csr_matrix:
    """Assemble d(row)/d(vertex) 3-vectors into an (m, 3N) sparse matrix in one call.

    ``rows``, ``verts``: (k,) ints; ``grads``: (k, 3).
    """
    r = np.repeat(rows, 3)
    c = (3 * verts[:, None] + np.arange(3)[None, :]).ravel()
    return sp.coo_matrix((grads.ravel(), (r, c)), shape=(m, 3 * n_vertices)).tocsr()


def _cross_into(out: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """:func:`geometry.cross` written into ``out`` (the same operations)."""
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rows(a: NDArray, index: NDArray) -> NDArray:
    """``a[index]`` along the first axis: the same copy, several times faster than fancy
    indexing for the (n, 3) arrays of a mesh (numpy's take has a simpler inner loop)."""
    return np.take(a, index, axis=0)


def _norm3(v: FloatArray) -> FloatArray:
    """``np.linalg.norm(v, axis=-1)`` of (..., 3) float rows, bitwise: numpy sums the
    squares of a short last axis in order, ``(x² + y²) + z²``, which this does without
    the slow reduction machinery (tests/test_solve_speed.py checks the equality)."""
    sq = v * v
    out = sq[..., 0] + sq[..., 1]
    out += sq[..., 2]
    return np.sqrt(out, out=out)


def _unit3(v: FloatArray) -> FloatArray:
    """``geometry._unit`` of (..., 3) rows (zero for a zero row), bitwise."""
    n = _norm3(v)[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)


# ------------------------------------------------------------------ developability
def developability(pattern: Pattern, X: FloatArray, vertices: IntArray | None = None
                   ) -> Residual:
    """Eq. 1: ``g_v = 2 pi - sum_i theta_{v,i}`` at interior vertices.

    Parameters
    ----------
    vertices : (m,) int, optional
        Interior vertices to include (default: all of ``pattern.interior_vertices``).
    """
    N = pattern.n_vertices
    F = pattern.faces_vertices
    if vertices is None:
        vertices = pattern.interior_vertices
    vertices = np.asarray(vertices, dtype=np.int64)
    row_of = np.full(N, -1, dtype=np.int64)
    row_of[vertices] = np.arange(vertices.size)
    theta, grad = geometry.sector_angle_gradients(X, F)
    m = vertices.size
    values = 2.0 * np.pi - np.bincount(row_of[F.ravel()][row_of[F.ravel()] >= 0],
                                       weights=theta.ravel()[row_of[F.ravel()] >= 0],
                                       minlength=m)
    fi = np.argwhere(row_of[F] >= 0)  # (k, 2): face, corner whose vertex is a row
    f, i = fi[:, 0], fi[:, 1]
    rows = np.repeat(row_of[F[f, i]], 3)
    verts = F[f].ravel()
    grads = -grad[f, i].reshape(-1, 3)
    return Residual("developability", vertices, values, _coo(rows, verts, grads, m, N))


_ASSEMBLY_CHUNK = 65536


class DevelopabilityAssembly:
    """:func:`developability` with its sparsity pattern worked out once (the solver's fast
    path, issue 18).

    The Jacobian's pattern depends only on the topology, so the canonical CSR structure
    (sorted column indices, no duplicates, 3 columns per vertex) and the place of every
    gradient contribution in it are worked out here once; :meth:`__call__` then fills the
    values with one gather and one ``bincount`` instead of a COO → CSR conversion, a sort
    and a duplicate sum per evaluation, and computes each face's three edge terms
    ``n × E / |E|²`` once for the two corners that share them.

    The result is bitwise that of :func:`developability`: the contributions are the same
    floating-point numbers, and they are summed in the order scipy's COO → CSR conversion
    sums them (its row sort is replayed once on the entries' ids, since it compares keys
    only, and ``bincount`` then adds them in that order, left to right, as
    ``sum_duplicates`` does).
    """

    def __init__(self, pattern: Pattern, vertices: IntArray | None = None) -> None:
        N = pattern.n_vertices
        F = np.ascontiguousarray(pattern.faces_vertices, dtype=np.int64)
        if vertices is None:
            vertices = pattern.interior_vertices
        vertices = np.asarray(vertices, dtype=np.int64)
        m = vertices.size
        row_of = np.full(N, -1, dtype=np.int64)
        row_of[vertices] = np.arange(m)
        self.faces = F
        self.vertices = vertices
        self.n_vertices = N
        self.shape = (m, 3 * N)
        rF = row_of[F]                                     # (nf, 3) row of each corner
        self._corner_mask = (rF >= 0).ravel()              # corners that are rows
        self._corner_rows = rF.ravel()[self._corner_mask]  # their rows, in F.ravel() order
        # The reference's COO entries, in its order: (face, corner) with a row, then the
        # face's vertex j = 0..2, then the coordinate c; its conversion is a stable
        # counting sort by row (coo_tocsr), then a per-row sort of the column indices
        # (csr_sort_indices, not stable). The entries are laid out here directly in row
        # order (the 9 entries of one (face, corner) share its row and stay together),
        # and the per-row sort is replayed on their positions.
        corners = np.flatnonzero(self._corner_mask)        # f * 3 + i
        by_row = np.argsort(self._corner_rows, kind="stable")
        fc = corners[by_row]
        f, i = fc // 3, fc % 3
        j = np.arange(3)
        n_entries = 9 * fc.size
        # scipy's choice of index type for the reference's matrix
        idx = np.int32 if max(n_entries, 3 * N) <= np.iinfo(np.int32).max else np.int64
        cols = (3 * _rows(F.astype(idx), f))[:, :, None] + j.astype(idx)
        cols = cols.ravel()
        # where each entry's value lives in __call__'s (2, face, corner, coordinate)
        # array: face vertex j of corner i is its own vertex (j = i: the own term at
        # corner i, in the second half), the next one (j = i + 1: w at corner i) or the
        # previous one (j = i - 1: w_{i-1}, that is w at corner j = 3 f + j): entry
        # (corner fc = 3 f + i, j, c) sits at 3 fc + offset[i, j] + c
        offset = np.array([[(9 * F.shape[0] if jj == ii else 0 if jj == (ii + 1) % 3
                             else 3 * (jj - ii)) for jj in range(3)] for ii in range(3)])
        at = _rows(offset, i)
        at += 3 * fc[:, None]
        src = (at[:, :, None] + j[None, None, :]).ravel()
        counts = 9 * np.bincount(self._corner_rows, minlength=m)
        indptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        probe = sp.csr_matrix((np.arange(n_entries, dtype=np.intp), cols,
                               indptr.astype(idx)), shape=self.shape)
        probe.sort_indices()                               # scipy's per-row sort
        perm = probe.data
        scol = probe.indices
        # an entry starts a new nonzero where its column or its row changes
        first = np.ones(n_entries, dtype=bool)
        np.not_equal(scol[1:], scol[:-1], out=first[1:])
        first[indptr[:-1][counts > 0]] = True
        nz_before = np.zeros(n_entries + 1, dtype=np.intp)  # nonzeros before each entry
        nz_before[1:] = first
        np.cumsum(nz_before, out=nz_before)
        self.nnz = int(nz_before[-1])
        slot = nz_before[1:] - 1                           # each entry's nonzero
        self._src = np.take(src, perm)
        self.indptr = nz_before[indptr].astype(idx)
        self.indices = scol[first].astype(idx, copy=False)
        self._last: tuple | None = None
        self._normals: FloatArray | None = None
        # the faces' vertices rotated (the corners' next and previous vertices: what
        # np.roll of the corners' positions gives), and the work arrays of __call__,
        # allocated once (an assembly serves one solve at a time)
        self._faces_next = np.ascontiguousarray(F[:, [1, 2, 0]])
        self._faces_prev = np.ascontiguousarray(F[:, [2, 0, 1]])
        self._contrib = np.empty((2, F.shape[0], 3, 3))
        # the gather and the sum run over runs of whole rows (a nonzero's contributions
        # all lie in one run, summed in the same order): work arrays that stay in cache
        bounds = indptr[::max(1, _ASSEMBLY_CHUNK // 54)]
        bounds = np.unique(np.append(bounds, indptr[-1]))
        self._runs = [(int(e0), int(e1), int(slot[e0]), int(slot[e1 - 1]) + 1)
                      for e0, e1 in zip(bounds[:-1], bounds[1:]) if e1 > e0]
        self._weights = np.empty(max([e1 - e0 for e0, e1, _, _ in self._runs], default=0))
        for e0, e1, s0, _ in self._runs:                   # counted from the run's first
            slot[e0:e1] -= s0
        self._run_slot = slot

    @property
    def _slot(self) -> IntArray:
        """Each entry's nonzero (the layout's, for the tests)."""
        out = self._run_slot.copy()
        for e0, e1, s0, _ in self._runs:
            out[e0:e1] += s0
        return out

    def _angles(self, X: FloatArray) -> tuple[FloatArray, ...]:
        """Per-corner edge vectors, their cross products and the sector angles, as
        :func:`geometry.sector_angles` computes them; the last state's are kept, so that
        the Jacobian at a state the line search just accepted reuses its residual's work."""
        last = self._last
        if last is not None and last[0].shape == X.shape and np.array_equal(last[0], X):
            return last[1]
        p = _rows(X, self.faces)
        e1 = _rows(X, self._faces_next)          # E_i = p_{i+1} - p_i, per corner i
        e1 -= p
        e2 = _rows(X, self._faces_prev)          # p_{i-1} - p_i
        e2 -= p
        c = geometry.cross(e1, e2)
        theta = np.arctan2(_norm3(c), np.einsum("fij,fij->fi", e1, e2))
        out = (e1, c, theta)
        self._last = (np.array(X, dtype=np.float64, copy=True), out)
        self._normals = None
        return out

    def sector_angles(self, X: FloatArray) -> FloatArray:
        """(F, 3) sector angles at ``X``, bitwise :func:`geometry.sector_angles` (the
        last state's are kept; do not modify the array)."""
        return self._angles(X)[2]

    def face_normals(self, X: FloatArray) -> FloatArray:
        """(F, 3) unit face normals at ``X``, bitwise :func:`geometry.face_normals`
        (kept with the last state's angles; do not modify the array)."""
        c = self._angles(X)[1]
        if self._normals is None:
            self._normals = _unit3(c[:, 0])
        return self._normals

    def values(self, X: FloatArray) -> FloatArray:
        """The residual alone (as :func:`developability_values`, bitwise)."""
        return self._sum(self._angles(X)[2])

    def _sum(self, theta: FloatArray) -> FloatArray:
        m = self.shape[0]
        return 2.0 * np.pi - np.bincount(self._corner_rows,
                                         weights=theta.ravel()[self._corner_mask],
                                         minlength=m)

    def __call__(self, X: FloatArray) -> Residual:
        e1, c, theta = self._angles(X)
        n = self.face_normals(X)                 # = geometry.face_normals(X, F), bitwise
        # w_i = n x E_i / |E_i|^2; d theta_i / d p_{i+1} = -w_i, d/d p_{i-1} = -w_{i-1},
        # d/d p_i = w_i + w_{i-1}; the residual is 2 pi - sum theta, so its gradient
        # contributions are -(w_i + w_{i-1}), w_i and w_{i-1}
        # the contributions: w (face, corner, coordinate) for the next and the previous
        # vertex, and the own vertex's -w_i + -w_{i-1} (bitwise the reference's gb + gc)
        w, own = self._contrib
        _cross_into(w, n[:, None, :], e1)
        w /= np.einsum("fij,fij->fi", e1, e1)[..., None]
        np.negative(w, out=own)
        own[:, 1:] -= w[:, :2]                    # w_{i-1} at corner i
        own[:, 0] -= w[:, 2]
        flat = self._contrib.ravel()
        data = np.empty(self.nnz)
        for e0, e1, s0, s1 in self._runs:
            wts = self._weights[:e1 - e0]
            np.take(flat, self._src[e0:e1], out=wts)
            data[s0:s1] = np.bincount(self._run_slot[e0:e1], weights=wts,
                                      minlength=s1 - s0)
        J = sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)
        J.has_sorted_indices = True
        J.has_canonical_format = True
        return Residual("developability", self.vertices, self._sum(theta), J)


def developability_values(pattern: Pattern, X: FloatArray) -> FloatArray:
    """The values of :func:`developability` on all interior vertices, without the
    Jacobian (for line searches)."""
    sums = geometry.angle_sums(X, pattern.faces_vertices, pattern.n_vertices)
    return 2.0 * np.pi - sums[pattern.interior_vertices]


def fold_angles_from_normals(pattern: Pattern, X: FloatArray, normals: FloatArray
                             ) -> FloatArray:
    """:func:`geometry.fold_angles` of all edges from the unit face normals at ``X``
    (``geometry.face_normals``), for a caller that has them; the same operations, so
    the same numbers bitwise."""
    ev, ef = pattern.edges_vertices, pattern.edges_faces
    rho = np.zeros(ev.shape[0])
    inner = ef[:, 1] >= 0
    if not inner.any():
        return rho
    n0 = _rows(normals, ef[inner, 0])
    n1 = _rows(normals, ef[inner, 1])
    e = _unit3(_rows(X, ev[inner, 1]) - _rows(X, ev[inner, 0]))
    rho[inner] = np.arctan2(np.einsum("ij,ij->i", geometry.cross(n1, n0), e),
                            np.einsum("ij,ij->i", n0, n1))
    return rho


def fold_angles_of(pattern: Pattern, X: FloatArray, edges: IntArray) -> FloatArray:
    """Fold angles of the given edges at ``X`` (the values of :func:`flat_joins`)."""
    return geometry.fold_angles(X, pattern.faces_vertices, pattern.edges_vertices,
                                pattern.edges_faces)[edges]


# ------------------------------------------------------------------ fold limits
def cropped_fold_angles(pattern: Pattern, X: FloatArray,
                        fold_angles: FloatArray | None = None) -> FloatArray:
    """Fold angles of all edges cropped by assignment (METHOD.md §3 item 3).

    A valley is read in ``(-pi/2, 3pi/2]`` and a mountain in ``(-3pi/2, pi/2]``, so a
    crease folded past ±pi keeps a continuous angle beyond its limit instead of wrapping
    to the opposite sign. Other edges keep ``(-pi, pi]``. ``fold_angles``: the
    uncropped angles at ``X`` (:func:`geometry.fold_angles`) when the caller has them.
    """
    rho = fold_angles if fold_angles is not None else geometry.fold_angles(
        X, pattern.faces_vertices, pattern.edges_vertices, pattern.edges_faces)
    a = pattern.edges_assignment
    rho = np.where((a == "V") & (rho <= -np.pi / 2), rho + 2 * np.pi, rho)
    rho = np.where((a == "M") & (rho > np.pi / 2), rho - 2 * np.pi, rho)
    return rho


def active_fold_limit(pattern: Pattern, X: FloatArray, rho_lim: float, margin: float = 0.0,
                      fold_angles: FloatArray | None = None) -> IntArray:
    """Creases outside their valid range: valley ``[0, rho_lim]``, mountain ``[-rho_lim, 0]``.

    ``margin`` (radians, >= 0) also activates creases within ``margin`` of a bound, so the
    active set does not chatter at the bound. ``fold_angles`` as in
    :func:`cropped_fold_angles`.
    """
    rho = cropped_fold_angles(pattern, X, fold_angles)
    a = pattern.edges_assignment
    val = (a == "V") & ((rho > rho_lim - margin) | (rho < 0.0))
    mnt = (a == "M") & ((rho < -rho_lim + margin) | (rho > 0.0))
    return np.flatnonzero(val | mnt)


def fold_limit(pattern: Pattern, X: FloatArray, edges: IntArray, rho_lim: float) -> Residual:
    """Eqs. 3–4, the fold-angle limit with the height factor, on the given creases.

    For each crease ``f = (r - r*) * hbar_p * hbar_q`` where ``r`` is the cropped fold angle,
    ``r* = ±rho_lim`` when the crease is past its limit and ``0`` when it has the wrong
    sign, and ``hbar = h / l = 1 / (cot theta_i + cot theta_j)`` for each of the two
    triangles (its height over the edge relative to the edge length, from the triangle's
    angles at the edge's ends).

    Notes
    -----
    Our reading of eq. 3 (and a decision): the paper writes
    ``(sin(|rho|/2) - sin(rho_lim/2)) hbar_p hbar_q``. Its zero set inside the cropped range
    is the same, but ``sin(|rho|/2)`` turns back beyond pi, so a Newton step for a crease
    folded past pi heads for ``2 pi - rho_lim`` (still invalid) instead of ``rho_lim``.
    The cropped angle itself is monotone over the whole cropped range. The height factor
    is kept: it makes the residual vanish smoothly for thin triangles, whose fold angle is
    ill-defined (paper Fig. 8), and keeps the gradient bounded there.
    ``d hbar = hbar^2 (csc^2 theta_i d theta_i + csc^2 theta_j d theta_j)``.
    """
    edges = np.asarray(edges, dtype=np.int64)
    N = pattern.n_vertices
    F = pattern.faces_vertices
    ev = pattern.edges_vertices[edges]
    ef = pattern.edges_faces[edges]
    a_ = pattern.edges_assignment[edges]
    rho_all, verts_all, grad_all = geometry.fold_angle_gradients(
        X, F, pattern.edges_vertices, pattern.edges_faces)
    inner_index = np.full(pattern.n_edges, -1, dtype=np.int64)
    inner_index[np.flatnonzero(pattern.edges_faces[:, 1] >= 0)] = np.arange(rho_all.size)
    k = inner_index[edges]
    if (k < 0).any():
        raise ValueError("fold_limit applies to interior edges only")
    rho = rho_all[k]
    rho = np.where((a_ == "V") & (rho <= -np.pi / 2), rho + 2 * np.pi, rho)
    rho = np.where((a_ == "M") & (rho > np.pi / 2), rho - 2 * np.pi, rho)
    target = np.where(a_ == "V", np.where(rho > rho_lim / 2, rho_lim, 0.0),
                      np.where(rho < -rho_lim / 2, -rho_lim, 0.0))
    theta, tgrad = geometry.sector_angle_gradients(X, F)
    hbars = []
    hgrads = []  # (m, 3 verts, 3) per triangle, with the vertex ids
    hverts = []
    for side in (0, 1):
        f = ef[:, side]
        tri = F[f]
        # corners of the edge's two ends in this face
        iu = np.argmax(tri == ev[:, [0]], axis=1)
        iv = np.argmax(tri == ev[:, [1]], axis=1)
        ti, tj = theta[f, iu], theta[f, iv]
        hbar = 1.0 / (1.0 / np.tan(ti) + 1.0 / np.tan(tj))
        gi = tgrad[f, iu]  # (m, 3 verts, 3)
        gj = tgrad[f, iv]
        dh = hbar[:, None, None] ** 2 * (gi / np.sin(ti)[:, None, None] ** 2 +
                                         gj / np.sin(tj)[:, None, None] ** 2)
        hbars.append(hbar)
        hgrads.append(dh)
        hverts.append(tri)
    hp, hq = hbars
    diff = rho - target
    values = diff * hp * hq
    m = edges.size
    rows = np.concatenate([np.repeat(np.arange(m), 4), np.repeat(np.arange(m), 3),
                           np.repeat(np.arange(m), 3)])
    verts = np.concatenate([verts_all[k].ravel(), hverts[0].ravel(), hverts[1].ravel()])
    grads = np.concatenate([
        ((hp * hq)[:, None, None] * grad_all[k]).reshape(-1, 3),
        ((diff * hq)[:, None, None] * hgrads[0]).reshape(-1, 3),
        ((diff * hp)[:, None, None] * hgrads[1]).reshape(-1, 3),
    ])
    return Residual("fold_limit", edges, values, _coo(rows, verts, grads, m, N))


# ------------------------------------------------------------------ rigid panels, pins
def flat_joins(pattern: Pattern, X: FloatArray, edges: IntArray | None = None) -> Residual:
    """``rho = 0`` on join (J) edges: triangulated polygons stay planar rigid panels."""
    if edges is None:
        edges = np.flatnonzero((pattern.edges_assignment == "J") &
                               (pattern.edges_faces[:, 1] >= 0))
    edges = np.asarray(edges, dtype=np.int64)
    N = pattern.n_vertices
    rho_all, verts_all, grad_all = geometry.fold_angle_gradients(
        X, pattern.faces_vertices, pattern.edges_vertices, pattern.edges_faces)
    inner_index = np.full(pattern.n_edges, -1, dtype=np.int64)
    inner_index[np.flatnonzero(pattern.edges_faces[:, 1] >= 0)] = np.arange(rho_all.size)
    k = inner_index[edges]
    m = edges.size
    return Residual("flat_joins", edges, rho_all[k],
                    _coo(np.repeat(np.arange(m), 4), verts_all[k].ravel(),
                         grad_all[k].reshape(-1, 3), m, N))


def pinned(pattern: Pattern, X: FloatArray, vertices: IntArray, positions: FloatArray
           ) -> Residual:
    """``x_v - p_v = 0`` for pinned vertices (three rows each)."""
    vertices = np.asarray(vertices, dtype=np.int64)
    N = pattern.n_vertices
    m = 3 * vertices.size
    values = (X[vertices] - positions).ravel()
    rows = np.arange(m)
    cols = (3 * vertices[:, None] + np.arange(3)).ravel()
    J = sp.coo_matrix((np.ones(m), (rows, cols)), shape=(m, 3 * N)).tocsr()
    return Residual("pinned", np.repeat(vertices, 3), values, J)


# ------------------------------------------------------------------ boundary
def _boundary_corner_angles(pattern: Pattern, X: FloatArray, loop: IntArray,
                            sector_angles: FloatArray | None = None
                            ) -> tuple[FloatArray, IntArray, IntArray, IntArray]:
    """Sum of sector angles at each vertex of a boundary loop, with the (face, corner)
    pairs contributing to it (for the Jacobian). ``sector_angles``: those of all faces at
    ``X`` (:func:`geometry.sector_angles`) when the caller has them."""
    F = pattern.faces_vertices
    pos = np.full(pattern.n_vertices, -1, dtype=np.int64)
    pos[loop] = np.arange(loop.size)
    fi = np.argwhere(pos[F] >= 0)
    theta = geometry.sector_angles(X, F) if sector_angles is None else sector_angles
    sums = np.bincount(pos[F[fi[:, 0], fi[:, 1]]], weights=theta[fi[:, 0], fi[:, 1]],
                       minlength=loop.size)
    return sums, fi[:, 0], fi[:, 1], pos


def boundary_turning(pattern: Pattern, X: FloatArray, runs: IntArray, loop_index: int = 0
                     ) -> Residual:
    """Eq. 2 on the given runs of the boundary loop: ``b_ij = sum_{v=i}^{j-1} tau_v + pi``.

    ``tau_v = pi - sum theta_v`` is the turning angle at boundary vertex ``v`` walking the
    loop counter-clockwise. ``runs`` is (m, 2): ``(i, j)`` positions along the loop, the run
    covering the vertices ``i, i+1, ..., j-1`` (cyclically, ``j`` may exceed the loop length).
    """
    loop = pattern.boundary_loops[loop_index]
    runs = np.asarray(runs, dtype=np.int64).reshape(-1, 2)
    N = pattern.n_vertices
    F = pattern.faces_vertices
    B = loop.size
    sums, f, i, pos = _boundary_corner_angles(pattern, X, loop)
    tau = np.pi - sums
    lengths = runs[:, 1] - runs[:, 0]
    # membership of loop positions in each run, as a sparse (m, B) matrix
    r = np.repeat(np.arange(runs.shape[0]), lengths)
    starts = np.repeat(runs[:, 0], lengths)
    offs = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    member = sp.coo_matrix((np.ones(r.size), (r, (starts + offs) % B)),
                           shape=(runs.shape[0], B)).tocsr()
    values = member @ tau + np.pi
    # d tau_v = - sum d theta at v
    _, tgrad = geometry.sector_angle_gradients(X, F)
    dtau = _coo(np.repeat(pos[F[f, i]], 3), F[f].ravel(), -tgrad[f, i].reshape(-1, 3), B, N)
    return Residual("boundary", runs, values, (member @ dtau).tocsr())


def active_boundary_runs(pattern: Pattern, X: FloatArray, loop_index: int = 0,
                         margin: float = 0.0, sector_angles: FloatArray | None = None
                         ) -> IntArray:
    """Runs ``(i, j)`` of the boundary loop that violate eq. 2 (``b_ij < margin``).

    For every start ``i`` only the most violated run is kept (the rest are implied once it
    holds, to first order); runs are shorter than the loop. Vectorised over starts with
    prefix sums: ``b_ij = S[j] - S[i] + pi`` with ``S`` the cumulative turning.
    ``sector_angles`` (all faces, :func:`geometry.sector_angles`) may be passed when the
    caller has them at ``X``.
    """
    loop = pattern.boundary_loops[loop_index]
    B = loop.size
    sums, *_ = _boundary_corner_angles(pattern, X, loop, sector_angles)
    tau = np.pi - sums
    S = np.concatenate([[0.0], np.cumsum(np.concatenate([tau, tau]))])
    # b[i, L] for run lengths L = 1 .. B-1, chunked to bound memory
    out = []
    L = np.arange(1, B)
    chunk = max(1, 2_000_000 // max(B, 1))
    for s0 in range(0, B, chunk):
        i = np.arange(s0, min(B, s0 + chunk))
        b = S[i[:, None] + L[None, :]] - S[i][:, None] + np.pi
        k = np.argmin(b, axis=1)
        worst = b[np.arange(i.size), k]
        bad = worst < margin
        out.append(np.stack([i[bad], i[bad] + L[k[bad]]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), np.int64)


# ------------------------------------------------------------------ vertex-adjacent facets
@dataclass(frozen=True, eq=False)
class DerivedFans:
    """All (vertex, foldline) pairs at interior vertices and their derived-fan facets.

    ``pairs_vertex``, ``pairs_o`` (P,): the vertex and the neighbour at the foldline's far
    end; ``pairs_edge`` (P,): the foldline's edge index; ``pairs_degree`` (P,): n_v.
    ``facets_pair``, ``facets_i``, ``facets_j`` (T,): each derived-fan facet (the pair it
    belongs to and its two neighbour vertices, CCW), T = sum n_v (n_v - 1).
    ``facets_si``, ``facets_sj`` (T,): the pairs whose foldlines are the facet's two spokes
    (pair ``k`` is the spoke from ``pairs_vertex[k]`` to ``pairs_o[k]``), so that a unit
    spoke is computed once per pair and gathered for the facets.
    ``facets_next`` (T,): the next facet of the same pair around the fan (the cap's is the
    pair's first), the one whose first spoke is this facet's second:
    ``facets_sj == facets_si[facets_next]``. The facets of a pair are contiguous.
    """

    pairs_vertex: IntArray
    pairs_o: IntArray
    pairs_edge: IntArray
    pairs_degree: IntArray
    facets_pair: IntArray
    facets_i: IntArray
    facets_j: IntArray
    facets_si: IntArray
    facets_sj: IntArray
    facets_next: IntArray


def derived_fans(pattern: Pattern) -> DerivedFans:
    """Enumerate the derived fans of eqs. 5–7 (topology only, vectorised).

    Around interior vertex v with CCW neighbours ``n_0 .. n_{d-1}`` (facet k is
    ``(v, n_k, n_{k+1})``), the derived fan of foldline ``o`` drops facets ``o - 1`` and
    ``o`` and adds the cap ``(n_{o-1}, n_{o+1})``: facets ``o+1 .. o+d-2`` and the cap.
    """
    from .pattern import edge_index

    ptr, ring = pattern.vertex_rings
    F = pattern.faces_vertices.ravel()
    nxt_corner = (ring // 3) * 3 + (ring % 3 + 1) % 3
    nbr = F[nxt_corner]  # neighbour n_k of each ring slot
    inner = pattern.interior_vertices
    deg = (ptr[1:] - ptr[:-1])[inner]
    start = ptr[inner]
    # pairs (v, o)
    P = int(deg.sum())
    pv = np.repeat(inner, deg)
    pd = np.repeat(deg, deg)
    pstart = np.repeat(start, deg)
    po = np.arange(P) - np.repeat(np.cumsum(deg) - deg, deg)  # o in 0..d-1
    o_vert = nbr[pstart + po]
    pe = edge_index(pattern.edges_vertices, np.stack([pv, o_vert], 1), pattern.n_vertices)
    # facets per pair: d - 1 of them, contiguous; facet t (t = 0 .. d - 2) is
    # (n_k, n_{k+1}) with k = o + 1 + t (mod d), the cap (t = d - 2) (n_{o-1}, n_{o+1}):
    # its first spoke is k = o + 1 + t (mod d) too, and every facet's second spoke is the
    # next facet's first (the cap's is the pair's first facet's), so the first spokes
    # give the second ones by one gather
    T_per = pd - 1
    T = int(T_per.sum())
    fp = np.repeat(np.arange(P), T_per)
    first = np.cumsum(T_per) - T_per
    t = np.arange(T) - np.repeat(first, T_per)
    d_f = np.repeat(pd, T_per)
    k = np.repeat(po + 1, T_per) + t              # o + 1 + t, in [1, 2d - 2]
    np.subtract(k, d_f, out=k, where=k >= d_f)    # mod d
    slot_i = np.repeat(pstart, T_per) + k
    nxt = np.arange(1, T + 1)
    nxt[first + T_per - 1] = first
    ring_to_pair = np.full(nbr.size, -1, dtype=np.int64)
    ring_to_pair[pstart + po] = np.arange(P)
    fi = nbr[slot_i]
    si = ring_to_pair[slot_i]
    return DerivedFans(pv, o_vert, pe, pd, fp, fi, fi[nxt], si, si[nxt], nxt)


def unit_spokes(X: FloatArray, fans: DerivedFans, pairs: IntArray | None = None
                ) -> FloatArray:
    """Unit vectors from each pair's vertex to its foldline's far end, (P, 3) (or for
    ``pairs`` only)."""
    if pairs is None:
        return _unit_rows(_rows(X, fans.pairs_o) - _rows(X, fans.pairs_vertex))[0]
    return _unit_rows(_rows(X, fans.pairs_o[pairs]) - _rows(X, fans.pairs_vertex[pairs]))[0]


def _unit_rows(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = _norm3(v)
    return v / n[:, None], n


def _arcs_cross(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray,
                n1: FloatArray | None = None, n2: FloatArray | None = None
                ) -> NDArray[np.bool_]:
    """Whether the minor great-circle arcs a-b and c-d (unit row vectors) cross.

    ``n1 = a × b`` and ``n2 = c × d`` may be passed when the caller has them. The two
    candidate crossing points are ``±t``; the tests at ``-t`` are the tests at ``t`` with
    the sign of each triple product flipped (exactly so in floating point: negation
    commutes with rounding), so four triple products serve both.
    """
    n1 = geometry.cross(a, b) if n1 is None else n1
    n2 = geometry.cross(c, d) if n2 is None else n2
    t = geometry.cross(n1, n2)
    tn = _norm3(t)
    ok = tn > 1e-15
    t /= np.where(ok, tn, 1.0)[:, None]
    # q = t lies between x and y along the minor arc x -> y iff (x × q)·n >= 0 and
    # (q × y)·n >= 0; for q = -t both products change sign. The second arc's two
    # products are computed only where the first arc's agree (a fifth of the arcs in
    # the derived-fan test): the others cannot cross whatever they are
    s1 = np.einsum("ij,ij->i", geometry.cross(a, t), n1)
    s2 = np.einsum("ij,ij->i", geometry.cross(t, b), n1)
    pos = (s1 >= 0) & (s2 >= 0)
    neg = (s1 <= 0) & (s2 <= 0)
    k = np.flatnonzero((pos | neg) & ok)
    tk, n2k = _rows(t, k), _rows(n2, k)
    s3 = np.einsum("ij,ij->i", geometry.cross(_rows(c, k), tk), n2k)
    s4 = np.einsum("ij,ij->i", geometry.cross(tk, _rows(d, k)), n2k)
    hit = np.zeros(t.shape[0], dtype=bool)
    hit[k] = (pos[k] & (s3 >= 0) & (s4 >= 0)) | (neg[k] & (s3 <= 0) & (s4 <= 0))
    return hit


def foldlines_in_front(pattern: Pattern, X: FloatArray, fans: DerivedFans,
                       pairs: IntArray | None = None, spokes: FloatArray | None = None
                       ) -> NDArray[np.bool_]:
    """For every (vertex, foldline) pair: does the foldline lie on the front side of its
    derived fan? (eq. 5's inside/outside test, made orientation-aware.)

    On the unit sphere around the vertex, the derived fan is a closed spherical polygon
    oriented by the ring (CCW seen from the front), so its front region lies on its left.
    A reference point ``r`` is placed just left of the cap arc's midpoint (inside the front
    region), and the foldline direction ``o`` is in front iff the signed crossings of the
    minor arc ``r -> o`` with the polygon sum to zero (the same winding as ``r``). Signed
    rather than parity, because tucks folded nearly flat make the polygon double back on
    itself.

    Notes
    -----
    Why not the literal eq. 5: ``sum alpha`` (the spherical angles at ``o``) counts how the
    polygon winds around ``o`` *relative to the antipode* ``-o``. That tells front from
    back only when the front region is the smaller one; at a corner of a surface polygon,
    where the tucks hang behind two nearly flat faces, the front region is the larger one
    and ``sum alpha`` is 0 for a perfectly valid mountain (measured on the initial
    estimates: every surface-side mountain was misjudged). The crossing parity has no such
    assumption and no hemisphere condition.
    """
    P = fans.pairs_vertex.size
    if pairs is None:
        pairs = np.arange(P)
    pairs = np.asarray(pairs, dtype=np.int64)
    if spokes is None:
        spokes = unit_spokes(X, fans)
    if pairs.size == P and np.array_equal(pairs, np.arange(P)):
        fp, si, nxt = fans.facets_pair, fans.facets_si, fans.facets_next  # all of them
    else:
        row_of = np.full(P, -1, dtype=np.int64)
        row_of[pairs] = np.arange(pairs.size)
        sel = np.flatnonzero(row_of[fans.facets_pair] >= 0)
        fp = row_of[fans.facets_pair[sel]]
        si = fans.facets_si[sel]
        pos = np.full(fans.facets_pair.size, -1, dtype=np.int64)
        pos[sel] = np.arange(sel.size)
        nxt = pos[fans.facets_next[sel]]   # a pair's facets are all selected or none
    # in chunks of whole pairs (the same numbers; a pair's crossings are all counted in
    # its chunk): temporaries that stay in the cache and in the allocator's free lists,
    # instead of fresh pages for every (facets, 3) array
    deg1 = fans.pairs_degree[pairs] - 1
    fstart = np.zeros(pairs.size + 1, dtype=np.int64)
    np.cumsum(deg1, out=fstart[1:])
    out = np.empty(pairs.size, dtype=bool)
    for p0 in range(0, pairs.size, _FAN_CHUNK):
        p1 = min(p0 + _FAN_CHUNK, pairs.size)
        f0, f1 = int(fstart[p0]), int(fstart[p1])
        out[p0:p1] = _in_front(spokes, pairs[p0:p1], fp[f0:f1] - p0, si[f0:f1],
                               nxt[f0:f1] - f0, fstart[p0 + 1:p1 + 1] - f0 - 1)
    return out


_FAN_CHUNK = 4096


def _in_front(spokes: FloatArray, pairs: IntArray, fp: IntArray, si: IntArray,
              nxt: IntArray, last: IntArray) -> NDArray[np.bool_]:
    """:func:`foldlines_in_front` on whole pairs: ``fp`` each facet's pair (0-based in
    ``pairs``), ``si`` its first spoke, ``nxt`` the next facet of its pair, ``last`` the
    cap of each pair (indices into the facets)."""
    # every spoke is one pair's foldline: the same unit vectors, computed once; a facet's
    # second spoke is the next facet's first, so b = a[nxt] (the same numbers)
    o = _rows(spokes, pairs)
    a = _rows(spokes, si)
    ca, cb = _rows(a, last), _rows(a, nxt[last])
    mid, _ = _unit_rows(ca + cb)
    left, _ = _unit_rows(geometry.cross(ca, cb))
    r, _ = _unit_rows(mid + 1e-4 * left)
    # an arc can cross the path r -> o only if its ends straddle the path's great circle:
    # two dot products per facet sort out almost all of them before the full test; the
    # second end's is the next facet's first end's (same path, same spoke: the same
    # number), so one dot product per facet is computed
    n_path = geometry.cross(r, o)
    npf = _rows(n_path, fp)
    da = np.einsum("ij,ij->i", npf, a)
    k = np.flatnonzero(da * da[nxt] <= 0)
    fk, ak, bk = fp[k], _rows(a, k), _rows(a, nxt[k])
    ro = _rows(o, fk)
    n_arc = geometry.cross(ak, bk)
    hit = np.flatnonzero(_arcs_cross(_rows(r, fk), ro, ak, bk, _rows(npf, k), n_arc))
    # signed: +1 where the path leaves an arc's front (left) side, -1 where it enters it;
    # a tuck folded flat puts two arcs on top of each other with opposite senses, and
    # their crossings cancel instead of flipping a parity (only crossing arcs count:
    # the sums are of whole numbers, exact in any order)
    sense = np.where(np.einsum("ij,ij->i", _rows(n_arc, hit), _rows(ro, hit)) < 0, 1.0, -1.0)
    total = np.bincount(fk[hit], weights=sense, minlength=pairs.size)
    return np.abs(total) < 0.5


def _angle_and_grad(a: FloatArray, b: FloatArray, ra: FloatArray, rb: FloatArray
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Angle between unit vectors a, b (rows) and its gradients w.r.t. the *unnormalised*
    spoke end points (lengths ra, rb); the centre's gradient is minus their sum."""
    cosang = np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)
    ang = np.arctan2(np.linalg.norm(geometry.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    s = np.sqrt(np.maximum(1.0 - cosang ** 2, 1e-300))
    ga = -(b - cosang[:, None] * a) / (ra * s)[:, None]
    gb = -(a - cosang[:, None] * b) / (rb * s)[:, None]
    return ang, ga, gb


def removed_wedge_angles(X: FloatArray, fans: DerivedFans, spokes: FloatArray | None = None
                         ) -> FloatArray:
    """Sum of the two sector angles at the vertex of the facets a derived fan removes
    (the angle between the cap's two spokes, measured through the foldline)."""
    if spokes is None:
        spokes = unit_spokes(X, fans)
    o = spokes
    last = np.cumsum(fans.pairs_degree - 1) - 1
    a = _rows(spokes, fans.facets_si[last])
    b = _rows(spokes, fans.facets_sj[last])
    ang = lambda x, y: np.arctan2(_norm3(geometry.cross(x, y)),  # noqa: E731
                                  np.einsum("ij,ij->i", x, y))
    return ang(a, o) + ang(o, b)


def active_foldlines(pattern: Pattern, X: FloatArray, fans: DerivedFans, *,
                     min_fold: float = 1e-9, developable_within: float = 0.1,
                     cap_margin: float = 0.1, fold_angles: FloatArray | None = None,
                     angle_sums: FloatArray | None = None) -> tuple[IntArray, IntArray]:
    """Invalid (vertex, foldline) pairs of eqs. 5–7, and pairs that could not be judged.

    A foldline is invalid if it is a valley (rho > 0) lying in front of its derived fan, or
    a mountain (rho < 0) behind it (:func:`foldlines_in_front`). Creases with
    ``|rho| < min_fold`` are not foldlines. Far from developable the fan can wrap so that
    front and back stop meaning much; at a vertex whose angle sum is further than
    ``developable_within`` from 2 pi the pair is returned as *unjudged* instead (the solver
    restores developability first). Likewise when the two facets the derived fan removes
    span more than ``pi - cap_margin`` at the vertex: the cap then closes the fan the other
    way round (over the remaining facets) and the test means nothing. This happens at
    every corner of a surface polygon, where the vertex's own star triangles meet at
    right angles. And when a crease at the vertex is folded to within ``cap_margin`` of
    ±pi (a tuck folded nearly flat, as digon tucks are): the fan then doubles back on
    itself on the sphere and front and back are ill-conditioned (measured: every flagged
    pair of a solved digon dome was such a vertex, and none of them penetrated).
    Unjudged pairs are left to the exact penetration test after solving, whose
    penetrating pairs the solver separates.

    ``fold_angles`` (all edges, :func:`geometry.fold_angles`) and ``angle_sums`` (all
    vertices, :func:`geometry.angle_sums`) may be passed when the caller has them at ``X``.

    Returns
    -------
    invalid, unjudged : (k,) int
        Indices into the pairs of ``fans``: the invalid foldlines, and the foldlines the
        test cannot judge (see above; not tested at all).
    """
    spokes = unit_spokes(X, fans)
    wedge = removed_wedge_angles(X, fans, spokes)
    if fold_angles is None:
        fold_angles = geometry.fold_angles(X, pattern.faces_vertices, pattern.edges_vertices,
                                           pattern.edges_faces)
    rho = fold_angles[fans.pairs_edge]
    sums = angle_sums if angle_sums is not None else \
        geometry.angle_sums(X, pattern.faces_vertices, pattern.n_vertices)
    near = np.abs(2 * np.pi - sums[fans.pairs_vertex]) <= developable_within
    # the cap closes the derived fan only when the two removed facets span less than pi
    near &= wedge < np.pi - cap_margin
    # a crease folded nearly flat makes the fan double back on itself on the sphere
    vmax = np.zeros(pattern.n_vertices)
    np.maximum.at(vmax, fans.pairs_vertex, np.abs(rho))
    near &= vmax[fans.pairs_vertex] < np.pi - cap_margin
    folded = np.abs(rho) > min_fold
    front = np.zeros(rho.size, dtype=bool)
    todo = np.flatnonzero(folded & near)
    front[todo] = foldlines_in_front(pattern, X, fans, todo, spokes)
    bad = folded & near & np.where(rho > 0, front, ~front)
    return np.flatnonzero(bad), np.flatnonzero(folded & ~near)


def vertex_adjacent(pattern: Pattern, X: FloatArray, fans: DerivedFans, pairs: IntArray
                    ) -> Residual:
    """Eqs. 6–7, the vertex-adjacent penalty on the given (vertex, foldline) pairs.

    ``d_i = cos angle(v_i, v_j) - cos(angle(v_o, v_i) + angle(v_o, v_j))`` for each facet
    ``(v_i, v_j)`` of the derived fan (>= 0 by the spherical triangle inequality, 0 when
    ``v_o`` lies on that facet), and ``f_o = (n_v - 1) / sum_i 1 / d_i`` (harmonic mean): 0
    when the foldline lies on a facet and growing as it sinks into one.
    ``d f_o = f_o^2 / (n_v - 1) * sum_i d d_i / d_i^2``.

    Limit (paper Fig. 10): a foldline that passes through two facets at once is still
    measured by the nearest one only; the exact intersection check after solving is what
    certifies the result.
    """
    pairs = np.asarray(pairs, dtype=np.int64)
    N = pattern.n_vertices
    m = pairs.size
    if m == 0:
        return Residual("vertex_adjacent", pairs, np.zeros(0), sp.csr_matrix((0, 3 * N)))
    row_of = np.full(fans.pairs_vertex.size, -1, dtype=np.int64)
    row_of[pairs] = np.arange(m)
    sel = np.flatnonzero(row_of[fans.facets_pair] >= 0)
    fp = fans.facets_pair[sel]
    row = row_of[fp]
    vc = fans.pairs_vertex[fp]
    vo = fans.pairs_o[fp]
    vi = fans.facets_i[sel]
    vj = fans.facets_j[sel]
    xo, ro = _unit_rows(X[vo] - X[vc])
    xi, ri = _unit_rows(X[vi] - X[vc])
    xj, rj = _unit_rows(X[vj] - X[vc])
    cij = np.einsum("ij,ij->i", xi, xj)
    # d cos angle(i, j) w.r.t. the end points
    gci = (xj - cij[:, None] * xi) / ri[:, None]
    gcj = (xi - cij[:, None] * xj) / rj[:, None]
    A, gAo, gAi = _angle_and_grad(xo, xi, ro, ri)
    B, gBo, gBj = _angle_and_grad(xo, xj, ro, rj)
    s = np.sin(A + B)
    d = cij - np.cos(A + B)
    # d d / d (o, i, j): cos(A+B)' = -sin(A+B) (A' + B')
    gdo = s[:, None] * (gAo + gBo)
    gdi = gci + s[:, None] * gAi
    gdj = gcj + s[:, None] * gBj
    gdc = -(gdo + gdi + gdj)
    # harmonic mean computed through ratios to the row's smallest d, so that a foldline
    # lying exactly on a facet (d = 0) gives f = 0 and a finite gradient:
    # f = (n-1) d_min / S and f^2 / ((n-1) d_i^2) = (n-1) q_i^2 / S^2, q = d_min / d
    d = np.maximum(d, 0.0)
    dmin = np.full(m, np.inf)
    np.minimum.at(dmin, row, d)
    q = np.where(d <= dmin[row], 1.0, dmin[row] / np.where(d > 0, d, 1.0))
    S = np.bincount(row, weights=q, minlength=m)
    nv1 = (fans.pairs_degree[pairs] - 1).astype(np.float64)
    f = nv1 * dmin / S
    coef = (nv1[row] * q ** 2 / S[row] ** 2)[:, None]
    rows = np.repeat(row, 4)
    verts = np.stack([vc, vo, vi, vj], axis=1).ravel()
    grads = np.stack([gdc, gdo, gdi, gdj], axis=1) * coef[:, None, :]
    return Residual("vertex_adjacent", np.stack([fans.pairs_vertex[pairs],
                                                 fans.pairs_edge[pairs]], 1), f,
                    _coo(rows, verts, grads.reshape(-1, 3), m, N))


# ------------------------------------------------------------------ global separation
def separation(pattern: Pattern, X: FloatArray, items: IntArray, delta: float) -> Residual:
    """Separation of penetrating facets: ``h(k; a, b, c) - delta = 0`` for each item.

    ``items`` is (m, 4): a vertex ``k`` and a triangle ``(a, b, c)`` ordered so that ``k``
    belongs on the positive side of its plane; ``h = (x_k - x_a) . n`` is the signed
    distance with ``n = (x_b - x_a) x (x_c - x_a) / |.|``. This is our constraint for
    *global* intersections, which the paper's local constraints cannot prevent: for a
    penetrating pair the solver picks the vertex that pokes least deeply through the other
    facet's plane and asks it to lie ``delta`` on the other side.

    Gradient: with ``V = (x_k - x_a) . (e1 x e2)`` and ``A2 = |e1 x e2|``, ``h = V / A2``;
    ``dV/dk = e1 x e2``, ``dV/db = e2 x r``, ``dV/dc = r x e1``; ``dA2/db = e2 x n``,
    ``dA2/dc = n x e1``; the ``a`` terms follow from translation invariance.
    """
    items = np.asarray(items, dtype=np.int64).reshape(-1, 4)
    N = pattern.n_vertices
    k, a, b, c = items.T
    r = X[k] - X[a]
    e1 = X[b] - X[a]
    e2 = X[c] - X[a]
    cr = geometry.cross(e1, e2)
    A2 = np.linalg.norm(cr, axis=1)
    n = cr / A2[:, None]
    V = np.einsum("ij,ij->i", r, cr)
    h = V / A2
    dVk, dVb, dVc = cr, geometry.cross(e2, r), geometry.cross(r, e1)
    dAb, dAc = geometry.cross(e2, n), geometry.cross(n, e1)
    gk = dVk / A2[:, None]
    gb = dVb / A2[:, None] - (V / A2 ** 2)[:, None] * dAb
    gc = dVc / A2[:, None] - (V / A2 ** 2)[:, None] * dAc
    ga = -(gk + gb + gc)
    m = items.shape[0]
    rows = np.repeat(np.arange(m), 4)
    verts = np.stack([k, a, b, c], axis=1).ravel()
    grads = np.stack([gk, ga, gb, gc], axis=1).reshape(-1, 3)
    return Residual("separation", items, h - delta, _coo(rows, verts, grads, m, N))


def separation_items(X: FloatArray, faces: IntArray, pairs: IntArray,
                     reference: FloatArray | None = None) -> IntArray:
    """For each penetrating facet pair, the (vertex, oriented triangle) to separate.

    Candidates are the vertices of each facet that are not shared with the other,
    measured against the other facet's plane. With a ``reference`` state (the same sheet
    before it penetrated — the solver passes its initial estimate) a candidate that has
    crossed the plane since then is sent back to the side it had there, the shallowest
    such crossing first. Without one (or when no candidate crossed), the vertex that is
    alone on its side of the plane and pokes least deeply is sent to the other side. The
    triangle is oriented so that the vertex belongs on its positive side.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    R = X if reference is None else reference
    best_depth = np.full(pairs.shape[0], np.inf)
    best = np.zeros((pairs.shape[0], 4), dtype=np.int64)
    rows = np.arange(pairs.shape[0])
    for s, t in ((0, 1), (1, 0)):
        P = faces[pairs[:, s]]          # plane triangle
        Q = faces[pairs[:, t]]          # its vertices are tested

        def signed(Y):
            n = geometry.cross(Y[P[:, 1]] - Y[P[:, 0]], Y[P[:, 2]] - Y[P[:, 0]])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            return np.einsum("ijk,ik->ij", Y[Q] - Y[P[:, [0]]], n)

        shared = (Q[:, :, None] == P[:, None, :]).any(axis=2)
        d = np.where(shared, 0.0, signed(X))
        d0 = np.where(shared, 0.0, signed(R))
        sgn = np.sign(d)
        pos = (sgn > 0).sum(1)
        neg = (sgn < 0).sum(1)
        minority = np.where(pos <= neg, 1.0, -1.0)  # the side with fewer vertices
        lone = (sgn == minority[:, None]) & ~shared
        crossed = (np.sign(d0) == -sgn) & (sgn != 0) & ~shared
        use_crossed = crossed.any(axis=1)
        cand = np.where(use_crossed[:, None], crossed, lone)
        # the side the vertex must go to: back to the reference side, or the majority
        goal = np.where(use_crossed[:, None], np.sign(d0), -minority[:, None])
        depth = np.where(cand, np.abs(d), np.inf)
        j = np.argmin(depth, axis=1)
        k = Q[rows, j]
        flip = goal[rows, j] < 0
        tri = np.where(flip[:, None], P[:, [0, 2, 1]], P)
        better = depth[rows, j] < best_depth
        best_depth = np.where(better, depth[rows, j], best_depth)
        best = np.where(better[:, None], np.column_stack([k, tri]), best)
    return best.astype(np.int64)
