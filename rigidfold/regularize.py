"""Regularising a drawn crease pattern: the least change of its flat vertex positions
after which the folded state its assignment asks for exists with exactly rigid panels.

Why
---
A drawing misses the exact angles of a rigid-foldable pattern by its rounding (~1e-5 rad
is typical). With exactly rigid panels such a pattern locks in the flat state: Origami
Simulator's ``miura-ori.svg`` stalled at fold fraction 0.0017. Panels are exactly rigid
on every route (issue 11, scope 1), so the drawing is moved instead, by the least amount
that makes the fold it asks for exist.

The condition (unknowns, equations)
-----------------------------------
Unknowns: the planar positions ``x_i, y_i`` of every vertex (``z = 0``) and the fold
angles ``rho_e`` of the free creases (interior edges not held: J and F edges, which
triangulate a panel, are held at 0 exactly as :func:`rigidfold.motion.fold_path` holds
them, so each panel stays planar and rigid by construction) of a state folded by a small
amount ``eps``. Equations:

1. **Loop closure** at every interior vertex ``v`` with a free crease (Tachi 2009; the
   notation of :mod:`rigidfold.linkage`), with the sector angles ``theta_k(x, y)``
   computed from the positions::

       Q_v = prod_k [ R_x(rho_k) R_z(theta_k) ] = I,   r_v = vee(Q_v - Q_v^T) / 2 = 0

   (3 rows; written in the plane of the vertex's first facet, so the third component is
   the rotation about the sheet's normal). Derivatives: ``d r_v / d rho_k =
   (tr Q I - Q) w_k / 2`` with the twist ``w_k`` of crease ``k``
   (:meth:`rigidfold.linkage.Linkage.evaluate`), and ``d r_v / d theta_j =
   (tr Q I - Q) z_j / 2`` with ``z_j = W_j e_z``, ``W_j`` the product of the crease
   rotations up to and including crease ``j`` (a sector angle turns the rest of the loop
   about the normal of facet ``j``); chained with the closed-form triangle-corner
   gradients of :func:`rigidfold.geometry.sector_angle_gradients`.
2. **Kawasaki** at every flat-foldable interior vertex (all creases M/V, an even number
   of them): the sector angles between consecutive creases alternate in sign and sum to
   zero, ``k_v = sum_k s_k Theta_k = 0`` (``s_k = +-1`` flipping at every crease).
3. **The fold amount**: ``rho_j = eps sign(d_j)`` for the crease ``j`` with the largest
   component of the first-order direction ``d`` below, ``eps = 0.1`` rad (one sparse
   row; a dense ``d . rho = eps`` row made each factorisation ~30 times slower).

The start of ``rho`` is ``eps`` times the target (the drawing's fold angles, or +-180°
by assignment) projected on the first-order motions of the flat state, ``null C(0)``
(where only the in-plane rotation rows are left), scaled to ``max |rho| = eps``. The
solve, all by Gauss-Newton through :mod:`rigidfold.linalg` (the solver's machinery):

- phase 0: Kawasaki alone on the positions (``X <- X - C^+ k``, least-norm) — cheap,
  and it removes the per-vertex part of the misfit;
- phase A: the fold angles alone, positions fixed (least squares on the loop rows and
  the amount row): the nearest folded state the drawing nearly has, so that the
  positions are not moved to absorb the start's second-order error. The system is tall
  (3 rows a vertex, ~2 fold angles), so its steps go through the normal equations of the
  first kind (:func:`rigidfold.linalg.least_squares`, one factorisation a step);
- phase B: positions and fold angles together, every row. Each step is the least-norm
  correction *measured from the drawing* (``z <- z + a - C^+ (g + C a)``,
  ``a = (X_0 - X, 0)``), so the fixed point is, to first order, the closest point of the
  solution set to the drawing (``X - X_0`` in the row space of ``C``), not merely a
  nearby one. The fold-angle columns are weighted by ``w = 0.01`` of the mean edge
  length (they are free to change: only the positions' change is minimised), and the
  normal-rotation rows are divided by ``eps`` (they are O(eps) smaller at a state folded
  by eps). Two factorisations of the joint Jacobian (at the start and after the first
  step), then steps through the second while the residual contracts by 4 a step; with
  a stale factor ``C_f`` the step is ``a - C_f^+ (g + C_f a)``, whose fixed point is
  still exact.

Cost (``python -m benchmarks bench_regularize``, 10k vertices): the two joint
factorisations are the floor of this scheme, ~2 of the ~4 factorisation-times a
regularisation costs. Stale steps through the *first* factor contracted only by ~0.45 a
step (the first step's move changes the Jacobian by ~1e-4 relative, and the joint
Jacobian's singular values reach down to ~1e-4 of the typical one); conjugate gradients
on the new Jacobian preconditioned by the first factor needed 12 iterations at 1k
vertices and 60-100 at 3.6k (measured), so neither replaces the second factorisation.
A larger ``w`` let stale steps converge but moved the result: at 10k vertices ``w`` =
0.003, 0.01, 0.03 gave a largest move of 8.49e-4, 7.80e-4, 7.13e-4 mm for total (l2)
moves within 0.2 % of each other — the least-norm problem is flat along the solution
set there, and the iteration stops at the residual tolerance, not at the exact closest
point; the largest move of a large sheet is meaningful to ~10 %, its l2 norm to 0.2 %.

It stops when every loop closes to ``max |Q_v - I| <= 1e-12`` and every Kawasaki row is
below 1e-12 rad. Measured (2 cores, shared): the corpus ``miura-ori.svg`` (182 vertices)
moves 3.0e-4 mm (the file is rounded to 1e-3 px = 2.6e-4 mm) in 2 joint steps and then
folds with exact panels to fraction 0.999; Kawasaki alone (phase 0) moved it 2.4e-4 mm and
left it locked at 6e-4 — the quads' compatibility (below) is what it lacked. Exact
least squares (dense) in place of the factorisation gave the same move to 1e-9.

What is guaranteed, and what is not
-----------------------------------
- Always (when it returns): a state folded by ``eps`` with exactly rigid panels exists on
  the regularised pattern (its loops close to 1e-12) in which every M/V crease has its
  assigned sign, and every flat-foldable vertex satisfies Kawasaki exactly. When phase B
  finds no such state (no convergence: the least-squares misfit stays; a move over 100
  times the tolerance; or the state it finds folds creases against their assignment —
  a square twist, which is not rigid-foldable), the drawing is not merely imprecise:
  only phase 0 (Kawasaki) is kept, ``RegularizeResult.missing`` says why, and the fold
  reports what the drawing does (blocked, exit 3).
- For a quadrilateral mesh of flat-foldable degree-4 vertices (Miura-ori and its
  generalisations): a flat-foldable degree-4 vertex keeps the ratios of its fold angles'
  half-angle tangents constant along its motion, so a folded state that closes every
  loop makes the ratios' product 1 around every quad (compatibility) at *every* amount,
  and the 1-dof motion exists from flat to the flat-folded state (Tachi, "Generalization
  of rigid-foldable quadrilateral-mesh origami", 2009). One state suffices there.
- In general (degree-6 vertices, not flat-foldable vertices, U creases): only the state
  at ``eps``. A generic rigid-foldable pattern needs a continuous 1-dof (or more) motion,
  which one state does not imply (higher-order obstructions, or a motion that locks
  further on); :func:`rigidfold.motion.fold_path` then finds out how far it goes.
- The move is the least change to first order (Gauss-Newton), not a global minimum.

A drawing whose fold cannot be made to exist within the tolerance, or whose system is
singular, is refused (:class:`InputError`, saying by how much and where).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import geometry
from .errors import InputError, RigidfoldError
from .linalg import (LeastNormTolerances, least_norm, least_squares,
                     single_threaded_numpy_blas)
from .linkage import Linkage, _rotations_in_plane, _vee_skew, linkage
from .pattern import Pattern, edge_index

__all__ = ["RegularizeResult", "kawasaki_rows", "regularize", "default_tolerance",
           "first_order_state", "HELD", "EPS"]

CREASES = ("M", "V")
HELD = "JF"
"""Edges held at 0 (rigid panels): the same as :class:`rigidfold.motion.FoldOptions`."""
EPS = 0.1
"""Largest fold angle (rad) of the folded state solved for."""
LOOP_TOL = 1e-12
KAWASAKI_TOL = 1e-12
_WEIGHT = 1e-2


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
        degree): no Kawasaki row (their loops still close at the folded state).
    iterations : int
        Gauss-Newton steps over all phases (0: the pattern was exact already).
    tolerance : float
        The largest move allowed (same unit as ``max_move``).
    fold_angles : (E,) float or None
        The folded state found (radians, valley > 0), None when the pattern has no free
        crease or no target.
    loop_before, loop_after : float
        ``max |Q_v - I|`` of the folded state on the drawing (after phase A, the fold
        angles' best) and on the regularised pattern.
    missing : str
        Empty when the folded state was found (with every assigned crease's sign);
        else why not: then only Kawasaki was made exact (phase 0), ``fold_angles`` is
        None, and the fold is left to find out (it reports blocked, exit 3, when the
        drawing has no branch with its assignment).
    unit : str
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
    fold_angles: np.ndarray | None = None
    loop_before: float = 0.0
    loop_after: float = 0.0
    missing: str = ""
    unit: str = "mm"

    def note(self) -> str:
        """One line for reports and the FOLD ``frame_description``."""
        state = ""
        if self.fold_angles is not None:
            state = (f"; a state folded by {EPS:g} rad with rigid panels and the "
                     f"assignment's signs closes every loop to {self.loop_after:.1e} "
                     f"(the drawing's nearest misses by {self.loop_before:.1e})")
        elif self.missing:
            state = f"; only Kawasaki made exact: {self.missing}"
        return (f"regularised: largest vertex move {self.max_move:.3g} {self.unit} "
                f"(vertex {self.max_move_vertex}, tolerance {self.tolerance:.3g} "
                f"{self.unit}); Kawasaki at {self.n_rows} vertices to "
                f"{self.residual_after:.1e} rad (was {self.residual_before:.1e}){state}")

    def to_json(self) -> dict:
        return {"max_move": self.max_move, "max_move_vertex": self.max_move_vertex,
                "unit": self.unit, "tolerance": self.tolerance,
                "kawasaki_before_rad": self.residual_before,
                "kawasaki_after_rad": self.residual_after,
                "kawasaki_vertices": self.n_rows, "iterations": self.iterations,
                "loop_before": self.loop_before, "loop_after": self.loop_after,
                "folded_state": self.fold_angles is not None,
                "missing": self.missing}


def default_tolerance(pattern: Pattern) -> float:
    """1e-3 of the median crease or border edge (J diagonals left out): a move that
    changes the typical angle by about 1e-3 rad, far beyond a drawing's rounding
    (~1e-5) and far below a misdrawn crease."""
    a = np.asarray(pattern.edges_assignment)
    L = np.asarray(pattern.edge_lengths)[a != "J"]
    if L.size == 0:
        return 0.0
    return 1e-3 * float(np.median(L))


def kawasaki_rows(pattern: Pattern) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The corners and signs of the Kawasaki rows.

    Returns ``(row_vertex, corner, sign, skipped)``: ``corner`` (flattened ``f*3+i``)
    enters the row of ``row_vertex[row]`` with ``sign``. ``skipped`` counts interior
    vertices with creases left out (U crease or odd M/V degree).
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


class _Angles:
    """The triangle corner angles (and, when asked, their gradients) of the last planar
    positions asked for: the loops and the Kawasaki rows of one iterate share them (each
    computed them afresh before, ~0.04 s a call at 10k vertices)."""

    def __init__(self, faces: np.ndarray) -> None:
        self.faces = faces
        self.X2: np.ndarray | None = None
        self.theta = self.grad = None

    def __call__(self, X2: np.ndarray, gradients: bool = True):
        if self.X2 is None or (gradients and self.grad is None) \
                or not np.array_equal(X2, self.X2):
            X = np.column_stack([X2, np.zeros(X2.shape[0])])
            if gradients:
                self.theta, self.grad = geometry.sector_angle_gradients(X, self.faces)
            else:        # the same formula, so the same bits, as the gradients' angles
                self.theta, self.grad = geometry.sector_angles(X, self.faces), None
            self.X2 = X2.copy()
        return self.theta, self.grad


def _residual_and_jacobian(X2: np.ndarray, F: np.ndarray, row: np.ndarray,
                           corner: np.ndarray, sign: np.ndarray, m: int,
                           jac: bool = True, angles: _Angles | None = None):
    """Kawasaki residuals (m,) and their Jacobian (m × 2N) at planar positions X2."""
    n = X2.shape[0]
    theta, grad = (angles or _Angles(F))(X2, jac)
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


# ============================================================================ loops
@dataclass(frozen=True, eq=False)
class _Loops:
    """The loop closures of a pattern as functions of its planar positions too."""

    L: Linkage                 # built once; phi and closing replaced per position
    corners: np.ndarray        # (Vi, D) flattened corner f*3+i of ring slot k, -1 pad
    on: np.ndarray             # (Vi, D)
    rows: np.ndarray           # (3 Vi',) loop rows kept (vertices with a free crease)
    faces: np.ndarray
    n_vertices: int
    # the position Jacobian's fixed sparsity: entry -> unique (row, col), CSR of those
    x_inverse: np.ndarray
    x_indices: np.ndarray
    x_indptr: np.ndarray
    angles: _Angles

    @classmethod
    def build(cls, pattern: Pattern, held: str = HELD,
              angles: _Angles | None = None) -> "_Loops":
        L = linkage(pattern, held=held)
        ptr, ring = pattern.vertex_rings
        iv = L.vertices
        deg = ptr[iv + 1] - ptr[iv]
        D = L.ring_edges.shape[1]
        slot = np.arange(D)[None, :]
        on = slot < deg[:, None]
        corners = np.where(on, ring[np.minimum(ptr[iv][:, None] + slot, ring.size - 1)],
                           -1)
        has_free = (np.where(L.ring_edges >= 0, L.columns[np.maximum(L.ring_edges, 0)],
                             -1) >= 0).any(axis=1)
        rows = (3 * np.flatnonzero(has_free)[:, None] + np.arange(3)).ravel()
        faces = np.asarray(pattern.faces_vertices, np.int64)
        # entries (v, k, component, corner vertex j, coordinate x) of d r / d X
        Vi = iv.size
        c = np.maximum(corners, 0)
        verts = faces[c // 3]
        shape = (Vi, D, 3, 3, 2)
        r = np.broadcast_to((3 * np.arange(Vi))[:, None, None, None, None]
                            + np.arange(3)[None, None, :, None, None], shape)
        col = np.broadcast_to(2 * verts[:, :, None, :, None]
                              + np.arange(2)[None, None, None, None, :], shape)
        m = np.broadcast_to(on[:, :, None, None, None], shape)
        n2 = 2 * pattern.n_vertices
        lin = r[m].astype(np.int64) * n2 + col[m]
        uniq, inverse = np.unique(lin, return_inverse=True)
        urow, ucol = uniq // n2, uniq % n2
        indptr = np.concatenate([[0], np.cumsum(np.bincount(urow, minlength=3 * Vi))])
        return cls(L, corners, on, rows, faces, pattern.n_vertices, inverse,
                   ucol.astype(np.int32), indptr.astype(np.int32),
                   angles if angles is not None else _Angles(faces))

    def at(self, X2: np.ndarray, gradients: bool = True):
        """The linkage with the sector angles of positions X2 and (``gradients``) the
        corner angles' gradients."""
        theta, grad = self.angles(X2, gradients)
        c = np.maximum(self.corners, 0)
        th = np.where(self.on, theta.ravel()[c], 0.0)
        phi = np.cumsum(th, axis=1) - th
        L = dataclasses.replace(self.L, phi=phi, closing=th.sum(axis=1))
        return L, grad

    def residual(self, X2: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, float]:
        """Loop residual rows and ``max |Q - I|`` (no Jacobian)."""
        L, _ = self.at(X2, gradients=False)
        Q, _ = L.loop_matrices(rho)
        err = float(np.abs(Q - np.eye(3)).max()) if Q.shape[0] else 0.0
        return _vee_skew(Q).ravel()[self.rows], err

    def evaluate(self, X2: np.ndarray, rho: np.ndarray, *, positions: bool = True):
        """Loop residual rows, their Jacobian in the fold angles (rows × n) and, with
        ``positions``, in the planar positions (rows × 2N); and ``max |Q - I|``."""
        L, grad = self.at(X2, gradients=positions)
        Vi, D = L.ring_edges.shape
        # one pass: Q, the crease twists w_k = W_{<k} u_k and the sector twists
        # z_k = W_{<=k} e_z (module notes)
        W = np.broadcast_to(np.eye(3), (Vi, 3, 3)).copy()
        tw = np.zeros((Vi, D, 3))
        zt = np.zeros((Vi, D, 3)) if positions else None
        for k in range(D):
            e = L.ring_edges[:, k]
            on = e >= 0
            c, sn = np.cos(L.phi[:, k]), np.sin(L.phi[:, k])
            ang = np.where(on, rho[np.where(on, e, 0)], 0.0)
            tw[:, k] = np.einsum("vij,vj->vi", W, np.stack([c, sn, np.zeros(Vi)], 1)) \
                * on[:, None]
            W = W @ _rotations_in_plane(c, sn, ang)
            if positions:
                zt[:, k] = W[:, :, 2] * on[:, None]
        Cz, Sz = np.cos(L.closing), np.sin(L.closing)
        Rz = np.zeros((Vi, 3, 3))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = Cz, -Sz, Sz, Cz, 1
        Q = W @ Rz
        err = float(np.abs(Q - np.eye(3)).max()) if Vi else 0.0
        g = _vee_skew(Q).ravel()
        tr = np.trace(Q, axis1=1, axis2=2)
        M = 0.5 * (tr[:, None, None] * np.eye(3) - Q)
        cols = np.einsum("vij,vkj->vki", M, tw)             # as Linkage.evaluate
        vals = cols.transpose(0, 2, 1)[L._entry_mask]
        Cr = sp.csr_matrix((vals[L._csr_order], L._csr_indices, L._csr_indptr),
                           shape=(L.n_constraints, L.n_variables))[self.rows]
        g = g[self.rows]
        if not positions:
            return g, Cr, None, err
        dr = np.einsum("vij,vkj->vki", M, zt)[self.on]         # (ring slots, 3)
        c = self.corners[self.on]
        gr = grad[c // 3, c % 3][..., :2]                     # (ring slots, 3, 2)
        vx = dr[:, :, None, None] * gr[:, None, :, :]         # (slots, 3, 3, 2), C order
        data = np.bincount(self.x_inverse, weights=vx.ravel(),
                           minlength=self.x_indices.size)
        CX = sp.csr_matrix((data, self.x_indices, self.x_indptr),
                           shape=(3 * Vi, 2 * self.n_vertices))[self.rows]
        return g, Cr, CX, err


def _full(L: Linkage, E: int, x: np.ndarray) -> np.ndarray:
    out = np.zeros(E)
    out[L.free_edges] = x
    return out


_STEP_TOLERANCES = LeastNormTolerances(btol=1e-7, atol=1e-7, lstsq_tol=1e-7)
"""As :mod:`rigidfold.motion`'s: a Gauss-Newton step need not be exact to 1e-10 (an
error of 1e-7 still converges, at that rate); with the defaults the redundant loop rows
of a Miura sheet sent every right-hand side through deflation (~10 solves, not 2)."""


class _Chord:
    """Least-norm steps through one factorisation kept while the residual contracts by
    4 per step (chord Gauss-Newton: a solve instead of a factorisation, which costs ~30
    solves at 10k vertices); refactored (the symbolic analysis reused) otherwise."""

    def __init__(self, name: str, what: str, contract: float = 0.25) -> None:
        self.name, self.what, self.contract = name, what, contract
        self.ln = None
        self.last = np.inf
        self.factorisations = 0

    def step(self, C: sp.csr_matrix, g: np.ndarray, merit: float,
             a: np.ndarray | None = None, fresh: bool = False) -> np.ndarray:
        """``C⁺ g`` through the kept factor (or a new one: ``fresh``, the first step, a
        residual that did not contract, a new shape). With ``a``: the step measured from
        ``a``, ``a - C_f⁺ (g + C_f a)`` with ``C_f`` the *factored* Jacobian, so that a
        fixed point of stale steps is still an exact solution (``g = 0``) whose move lies
        in the row space of ``C_f`` (with ``C @ a`` in place of ``C_f @ a`` the stale
        steps stalled at ``g = (C - C_f) (X - X_0)``, measured 2.7e-7)."""
        fresh = fresh or self.ln is None or not merit <= self.contract * self.last \
            or self.ln.shape != C.shape
        self.last = merit
        try:
            if fresh:
                self.ln = least_norm(C, previous=self.ln, tolerances=_STEP_TOLERANCES)
                self.factorisations += 1
            rhs = g if a is None else g + self.ln.C @ a
            sol = self.ln.solve(rhs)
        except RigidfoldError as err:
            raise InputError(f"regularisation failed: the {self.what} system is singular "
                             f"({err})", self.name) from None
        if not sol.success or not np.all(np.isfinite(sol.x)):
            if not fresh:           # a stale factor: try once more with a fresh one
                return self.step(C, g, merit, a, fresh=True)
            raise InputError(f"regularisation failed: the {self.what} system is singular "
                             f"({sol.message})", self.name)
        return sol.x if a is None else a - sol.x


def _norm2(*parts) -> float:
    return float(sum(np.square(np.asarray(q, dtype=float)).sum() for q in parts))


def _default_target(pattern: Pattern) -> np.ndarray:
    a = np.asarray(pattern.edges_assignment)
    return np.where(a == "V", np.pi, np.where(a == "M", -np.pi, 0.0))


def first_order_state(pattern: Pattern, target: np.ndarray | None = None, *,
                      eps: float = EPS, held: str = HELD, name: str = "pattern",
                      max_iterations: int = 20) -> tuple[np.ndarray, float] | None:
    """A state of ``pattern`` folded by about ``eps`` towards ``target``, the fold angles
    alone solved (phase A of the module notes), and its loop residual ``max |Q - I|``.

    None when no crease is free or the target has no first-order component (nothing
    folds). The residual is ~1e-15 when the pattern has the state, and the size of its
    misfit when it does not (a drawing's rounding).
    """
    loops = _Loops.build(pattern, held)
    with single_threaded_numpy_blas():
        state = _phase_a(loops, pattern, np.asarray(pattern.vertices_coords)[:, :2],
                         target, eps, name, max_iterations)
    return None if state is None else (state[0], state[1])


def _phase_a(loops: _Loops, pattern: Pattern, X2: np.ndarray, target, eps: float,
             name: str, max_iterations: int):
    L = loops.L
    E = pattern.n_edges
    if L.n_variables == 0 or loops.rows.size == 0:
        return None
    t = (_default_target(pattern) if target is None else np.asarray(target, float))
    t = t[L.free_edges]
    if not np.any(t):
        return None
    _, C0, _, _ = loops.evaluate(X2, np.zeros(E), positions=False)
    try:
        d = least_norm(C0).project(t)
    except RigidfoldError as err:
        raise InputError(f"regularisation failed: the flat state's system is singular "
                         f"({err})", name) from None
    dmax = float(np.abs(d).max(initial=0.0))
    if not dmax > 1e-9 * float(np.abs(t).max()):
        return None
    rho = eps * d / dmax
    # the amount: the crease with the largest first-order component stays at +-eps (one
    # sparse row; a dense d . rho row made every factorisation ~30 times slower)
    dn = np.zeros(d.size)
    dn[int(np.argmax(np.abs(d)))] = 1.0
    s0 = float(dn @ rho)
    Cn = sp.csr_matrix(dn[None, :])
    err = np.inf
    # least squares (the drawing need not have the state): Gauss-Newton through the
    # normal equations of the first kind (rigidfold.linalg.least_squares: the system is
    # tall, its C Cᵀ singular, so least_norm's solves all went through deflation), one
    # factorisation a step (the analysis reused); stop at the floor (a step gaining
    # < 10 %) or at rounding
    ls, last, at_rho = None, np.inf, False
    for _ in range(max_iterations):
        g, Cr, _, err = loops.evaluate(X2, _full(L, E, rho), positions=False)
        at_rho = True
        gg = np.concatenate([g, [dn @ rho - s0]])
        merit = float(np.linalg.norm(gg))
        if err <= 1e-15 or merit > 0.9 * last:
            break
        last = merit
        C = sp.vstack([Cr, Cn]).tocsr()
        try:
            ls = least_squares(C, previous=ls)
            step = ls.solve(gg)
        except RigidfoldError as exc:
            raise InputError(f"regularisation failed: the fold-angle system is singular "
                             f"({exc})", name) from None
        if not np.all(np.isfinite(step)):
            raise InputError("regularisation failed: the fold-angle system is singular "
                             "(a step is not finite)", name)
        rho, at_rho = rho - step, False
    if not at_rho:
        _, err = loops.residual(X2, _full(L, E, rho))
    return _full(L, E, rho), float(err), (dn, s0)


def _phase_b(loops: _Loops, pattern: Pattern, X0: np.ndarray, X: np.ndarray,
             rho: np.ndarray, dn: np.ndarray, s0: float, eps: float, kawasaki,
             kawasaki_value, mk: int, atol: float, loop_tol: float, tol: float,
             name: str, max_iterations: int = 30, window: int = 8):
    """Positions and fold angles together (module notes). Returns ``(X, rho, loop
    residual, steps)``, or a string saying why no such state was found near the drawing
    (no convergence, or a move far beyond the tolerance)."""
    L = loops.L
    E = pattern.n_edges
    N = X.shape[0]
    w = _WEIGHT * float(np.mean(pattern.edge_lengths))
    zs = np.where(loops.rows % 3 == 2, 1.0 / eps, 1.0)
    Cn = sp.csr_matrix(w * dn[None, :])
    unit = str(pattern.meta.get("unit", "mm"))
    merits: list[float] = []
    # two fresh factorisations (at the start and after the first step), then stale
    # steps through the second while the residual contracts by 4 per step: the first
    # step's move changes the Jacobian by ~1e-4 relative, against singular values down
    # to ~1e-4 of the typical one, so stale steps through the first factor contracted
    # only by ~0.45 per step (measured); through the second they converge at once
    chord = _Chord(name, "folded-state")
    for n_b in range(max_iterations + 1):
        gl, Cr, CX, err = loops.evaluate(X, _full(L, E, rho))
        gk, Ck = kawasaki(X)
        kmax = float(np.max(np.abs(gk))) if mk else 0.0
        if err <= loop_tol and kmax <= atol:
            return X, rho, float(err), n_b
        f0 = _norm2(zs * gl, gk, dn @ rho - s0)
        merits.append(f0)
        if n_b == max_iterations or (len(merits) > window
                                     and merits[-1] > 0.25 * merits[-1 - window]):
            return (f"no state folded by {eps:g} rad with rigid panels found near the "
                    f"drawing (loop residual {err:.2g}, Kawasaki {kmax:.2g} rad after "
                    f"{n_b} steps)")
        # the rows scaled in place, not by a product (which drops the entries that are
        # 0 at this state, so that the pattern, and with it the analysis, changed)
        CX.data *= np.repeat(zs, np.diff(CX.indptr))
        Cr.data *= np.repeat(zs * w, np.diff(Cr.indptr))
        rows = [[CX, Cr]]
        res = [zs * gl]
        if mk:
            rows.append([Ck, None])
            res.append(gk)
        rows.append([None, Cn])
        res.append(np.array([dn @ rho - s0]))
        C = sp.bmat(rows, format="csr")
        if err <= 1e-9 and kmax <= 1e-9:
            # close: plain least-norm steps polish it (quadratically; the projection
            # from the drawing converges only linearly, and moves nothing more here)
            a = np.zeros(2 * N + rho.size)
        else:
            a = np.concatenate([(X0 - X).ravel(), np.zeros(rho.size)])
        z = chord.step(C, np.concatenate(res), math.sqrt(f0), a, fresh=n_b < 2)
        # damped: the full step unless it raises the residual (then halved, up to
        # 1/64); the projection from the drawing makes the full step the usual one. A
        # step that lands within the tolerances is taken whatever its residual's size
        for k in range(7):
            Xt = X + z[:2 * N].reshape(-1, 2)
            rt = rho + w * z[2 * N:]
            if k == 0:
                loops.angles(Xt, True)      # kept for the next step's Jacobians
            gl_t, err_t = loops.residual(Xt, _full(L, E, rt))
            gk_t = kawasaki_value(Xt)
            done = err_t <= loop_tol and (not mk or np.max(np.abs(gk_t)) <= atol)
            if done or _norm2(zs * gl_t, gk_t, dn @ rt - s0) <= f0:
                break
            z = 0.5 * z
        X, rho = Xt, rt
        move = float(np.linalg.norm(X - X0, axis=1).max())
        if not np.isfinite(move) or move > 100.0 * tol:
            return (f"no state folded by {eps:g} rad with rigid panels found near the "
                    f"drawing (the solve moved a vertex by {move:.3g} {unit}, over 100 "
                    f"times the tolerance)")
        if done:                # within the tolerances: no Jacobians needed here
            return X, rho, float(err_t), n_b + 1
    raise AssertionError("unreachable")


def regularize(pattern: Pattern, target: np.ndarray | None = None, *,
               tol_mm: float | None = None, eps: float = EPS, atol: float = KAWASAKI_TOL,
               loop_tol: float = LOOP_TOL, max_iterations: int = 50,
               name: str = "pattern") -> RegularizeResult:
    """The least change of ``pattern``'s flat vertex positions after which the folded
    state the assignment asks for exists with exactly rigid panels (module notes).

    Parameters
    ----------
    pattern : Pattern
        A flat crease pattern (z = 0), triangulated, J/F edges inside panels.
    target : (E,) float, optional
        Target fold angles (radians, valley > 0, read by assignment); default +-pi by
        assignment. Only its direction matters (the first-order start of the state).
    tol_mm : float, optional
        Largest vertex move allowed, in the pattern's unit; default
        :func:`default_tolerance` (1e-3 of the median crease). ``inf`` accepts any.
    eps : float
        Largest fold angle of the folded state solved for (radians).
    name : str
        The file named in errors.

    Raises
    ------
    InputError
        The pattern is not flat, a system is singular, the iteration did not converge,
        or the largest move exceeds ``tol_mm`` (the message says by how much and where).
    """
    with single_threaded_numpy_blas():     # numpy's BLAS threads fight CHOLMOD's
        return _regularize(pattern, target, tol_mm, eps, atol, loop_tol, max_iterations,
                           name)


def _regularize(pattern: Pattern, target: np.ndarray | None, tol_mm: float | None,
                eps: float, atol: float, loop_tol: float, max_iterations: int,
                name: str) -> RegularizeResult:
    X0 = np.asarray(pattern.vertices_coords, dtype=float)
    unit = str(pattern.meta.get("unit", "mm"))
    tol = default_tolerance(pattern) if tol_mm is None else float(tol_mm)
    if X0.shape[0] and np.max(np.abs(X0[:, 2])) > 1e-9 * max(1.0, np.max(np.abs(X0))):
        raise InputError("only a flat crease pattern (z = 0) can be regularised", name)
    if pattern.n_faces == 0:
        raise InputError("the drawing has no faces: nothing to regularise", name)
    N = X0.shape[0]
    F = np.asarray(pattern.faces_vertices, dtype=np.int64)
    row_v, corner, sign, skipped = kawasaki_rows(pattern)
    uniq, krow = np.unique(row_v, return_inverse=True)
    mk = uniq.size
    X = X0[:, :2].copy()
    it = 0

    angles = _Angles(F)

    def kawasaki(X2):
        return _residual_and_jacobian(X2, F, krow, corner, sign, mk, angles=angles)

    def kawasaki_value(X2):
        return _residual_and_jacobian(X2, F, krow, corner, sign, mk, jac=False,
                                      angles=angles)[0]

    # phase 0: Kawasaki alone
    g, C = kawasaki(X)
    before = float(np.max(np.abs(g))) if mk else 0.0
    chord = _Chord(name, "Kawasaki")
    while mk and np.max(np.abs(g)) > atol:
        if it >= max_iterations:
            raise InputError(f"regularisation did not converge: Kawasaki residual "
                             f"{np.max(np.abs(g)):.2g} rad after {it} steps", name)
        X = X - chord.step(C, g, float(np.max(np.abs(g)))).reshape(-1, 2)
        it += 1
        g, C = kawasaki(X)

    X_k, it_k = X.copy(), it
    # phases A and B: a folded state
    fold = None
    loop_before = loop_after = 0.0
    missing = ""
    try:
        loops = _Loops.build(pattern, angles=angles)
    except InputError as err:       # not a disk, a degenerate face: nothing folds
        loops, missing = None, f"no folded state solved for: {err.message}"
    state = None if loops is None else _phase_a(loops, pattern, X, target, eps, name,
                                                max_iterations)
    L = None if loops is None else loops.L
    E = pattern.n_edges
    if state is not None:
        rho_full, loop_before, (dn, s0) = state
        out = _phase_b(loops, pattern, X0[:, :2], X, rho_full[L.free_edges], dn, s0, eps,
                       kawasaki, kawasaki_value, mk, atol, loop_tol, tol, name)
        if isinstance(out, str):
            missing = out       # no such state near the drawing: Kawasaki only
        else:
            X, rho, loop_after, steps = out
            it += steps
            fold = _full(L, E, rho)
            a = np.asarray(pattern.edges_assignment)
            s = np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))
            if not np.all(s[L.free_edges] * rho >= -1e-12):
                bad = int(np.count_nonzero(s[L.free_edges] * rho < -1e-12))
                missing = (f"the nearest state folded by {eps:g} rad with rigid panels "
                           f"folds {bad} crease(s) against their assignment")
                X, fold, it = X_k, None, it_k
    after = float(np.max(np.abs(kawasaki_value(X)))) if mk else 0.0
    move = np.linalg.norm(X - X0[:, :2], axis=1)
    k = int(np.argmax(move)) if move.size and move.max() > 0 else -1
    mmax = float(move[k]) if k >= 0 else 0.0
    if mmax > tol:
        raise InputError(f"regularising the drawing moves vertex {k} (at {X0[k, 0]:.6g}, "
                         f"{X0[k, 1]:.6g}) by {mmax:.3g} {unit}, more than the tolerance "
                         f"{tol:.3g} {unit} (--regularize-tol): no pattern within it folds "
                         "rigidly as the assignment asks", name)
    res = RegularizeResult(pattern, mmax, k, before, after, mk, skipped, it, tol, fold,
                           loop_before, loop_after, missing, unit)
    out = pattern.with_coords(np.column_stack([X, np.zeros(N)]) if it else X0,
                              regularized=res.note())
    return dataclasses.replace(res, pattern=out)

