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
  still exact. The joint Jacobian (39k rows × 40k columns at 10k vertices) is factored
  as ``Cᵀ C + λ I`` (the normal equations of the first kind,
  :func:`rigidfold.linalg.least_squares`), not ``C Cᵀ + λ I``: the regularised step is
  the same, ``(Cᵀ C + λ I)⁻¹ Cᵀ = Cᵀ (C Cᵀ + λ I)⁻¹`` exactly, with the same absolute
  λ; the factor has 7.0M entries against 13.2M and takes 0.65 of the time (below). The
  price is rounding: ``C Cᵀ`` keeps every step in the row space of ``C`` to the last
  bit, ``Cᵀ C`` leaves a component along ``null C`` (the solution set's tangent) of
  about ``ε/λ`` ~ 1e-4 of the step, blown up from rounding. That is a change of the
  move in its fourth digit: at 10k vertices the largest move is 7.8016e-4 mm against
  7.8023e-4, the l2 move the same to 1e-6, no vertex more than 2.4e-7 mm from where
  the ``C Cᵀ`` steps put it (the corpus: the same moves to the 3 digits printed,
  coordinates within 7e-9 mm). Two rounds of refinement a step: with one, the polish
  at 10k needed a fourth step (with none, a fifth).

Cost (``python -m benchmarks bench_regularize``, 10k vertices; ``C Cᵀ`` factorisations
of the joint Jacobian are the unit, 0.70 s on a quiet machine): about 2.4 of them at 10k
vertices, 3.2 at 1k (3.6 and 4.4 before this session's work, the same runs; figures in
:mod:`benchmarks.bench_regularize`). The floor of this scheme is its two joint
factorisations, 2 × 0.65 = 1.3 units; the rest (cProfile at 10k, load 4.7, 2.5 s in
all): the phase-0, flat-state and three phase-A factorisations 0.22 s, triangular
solves 0.21 s (three a step: two rounds of refinement), symbolic analyses 0.11 s, the
loop evaluations 0.15 s, the corner angles 0.06 s, the Kawasaki rows 0.06 s, building
the loops 0.05 s. What was done for it, each measured at 10k vertices on a loaded
machine (the ratios are what matter):

- the flat state's normal-rotation rows, exactly 0, left out of its projection (factor
  0.098 s against 0.052 s);
- the Kawasaki Jacobian and the joint Jacobian on fixed CSR patterns built once (each
  step only gathers data; no COO sort, no ``bmat``); the loops' position-Jacobian
  pattern from the distinct (vertex, ring vertex) pairs (0.275 s against 0.074 s);
- the loop products as quaternions (:meth:`rigidfold.linkage.Linkage.closure` and
  ``evaluate``; the sector twists from the same quaternion prefixes), and the corner
  angles and gradients in the plane (2-D, no normals): 0.12 s against 0.26 s for the
  loops, 0.06 s against 0.12 s for the angles (cProfile, load 4.7 after against 2.6
  before); the linkage at one set of positions kept for the residual and the Jacobian
  there;
- Jacobians only for the steps that factor them (phases 0 and B): a step through a kept
  factor needs the residual alone, and phase B takes it from the line search's last
  trial (the same bits as evaluating it again). At 10k that drops the Jacobians of the
  two stale Kawasaki steps and of the stale polish step, and the corner-angle gradients
  computed ahead at every trial point.

Tried and rejected (measured): steps through the *first* factor alone contracted only
by ~0.45 a step (the first step's move changes the Jacobian by ~1e-4 relative, and the
joint Jacobian's singular values reach down to ~1e-4 of the typical one); conjugate
gradients on the new Jacobian preconditioned by the first factor needed 12 iterations at
1k vertices and 60-100 at 3.6k, so neither replaces the second factorisation. Phase 0's
positions as a better start for phase B: they are 0.030 (l2) from the result against
0.041 for the drawing, not near enough for one factorisation to do. Orderings of ``C Cᵀ``
(CHOLMOD, load 3.9): AMD 1.44 s (13.2M entries in the factor), METIS 1.98 s (13.5M),
NESDIS 1.70 s (14.6M); CHOLMOD's simplicial mode 7.9 s against 1.44 s supernodal (the
default "auto" picks supernodal). The KKT form (CHOLMOD refuses an indefinite matrix).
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
        # no vertex moved: no vertex to name (it said "vertex -1")
        which = f"vertex {self.max_move_vertex}, " if self.max_move_vertex >= 0 else \
            "no vertex moved, "
        return (f"regularised: largest vertex move {self.max_move:.3g} {self.unit} "
                f"({which}tolerance {self.tolerance:.3g} "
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
            self.theta, self.grad = _planar_angles(X2, self.faces, gradients)
            self.X2 = X2.copy()
        return self.theta, self.grad


def _planar_angles(X2: np.ndarray, faces: np.ndarray, gradients: bool):
    """Corner angles (F, 3) of planar triangles and (``gradients``) their gradients
    (F, 3, 3, 2), ``grad[f, i, j] = d theta[f, i] / d X2[faces[f, j]]``: the formulas
    of :func:`rigidfold.geometry.sector_angle_gradients` with the normal ``(0, 0, ±1)``
    written out (a third of its time at 10k vertices: no z components, no normals to
    normalise). The angles are the same expression whether or not the gradients are
    asked for, so a line search's residuals and the next Jacobian's agree to the bit."""
    p = X2[faces]                                     # (F, 3, 2)
    e1 = p[:, (1, 2, 0)] - p                          # corner -> next corner
    e2 = p[:, (2, 0, 1)] - p                          # corner -> previous corner
    e1x, e1y, e2x, e2y = e1[..., 0], e1[..., 1], e2[..., 0], e2[..., 1]
    cr = e1x * e2y - e1y * e2x
    theta = np.arctan2(np.abs(cr), e1x * e2x + e1y * e2y)
    if not gradients:
        return theta, None
    s = np.sign(cr[:, :1])[..., None]                 # the face's normal, +-e_z
    l1 = (e1x * e1x + e1y * e1y)[..., None]
    l2 = (e2x * e2x + e2y * e2y)[..., None]
    # d theta / d b = -(n x e1) / |e1|^2, d theta / d c = (n x e2) / |e2|^2,
    # n x (x, y, 0) = s (-y, x, 0)
    gb = -s * np.stack([-e1y, e1x], axis=-1) / l1
    gc = s * np.stack([-e2y, e2x], axis=-1) / l2
    grad = np.empty(faces.shape + (3, 2))
    grad[:, (0, 1, 2), (0, 1, 2)] = -(gb + gc)
    grad[:, (0, 1, 2), (1, 2, 0)] = gb
    grad[:, (0, 1, 2), (2, 0, 1)] = gc
    return theta, grad


class _Kawasaki:
    """The Kawasaki rows of a pattern (:func:`kawasaki_rows`) as functions of its planar
    positions: residuals (m,) and their Jacobian (m x 2N, CSR of a fixed pattern built
    once: each call only sums its entries into place, no COO sort)."""

    def __init__(self, pattern: Pattern, angles: _Angles) -> None:
        row_v, self.corner, self.sign, self.skipped = kawasaki_rows(pattern)
        uniq, self.row = np.unique(row_v, return_inverse=True)
        self.m = int(uniq.size)
        self.angles = angles
        F = np.asarray(pattern.faces_vertices, dtype=np.int64)
        N = pattern.n_vertices
        self.fi, self.ci = self.corner // 3, self.corner % 3
        # entries (corner, triangle vertex j, coordinate x); row r holds the columns
        # 2u, 2u + 1 of every distinct vertex u of its corners' triangles, ascending
        pair = self.row[:, None].astype(np.int64) * N + F[self.fi]
        upair, pinv = np.unique(pair.ravel(), return_inverse=True)
        self.inverse = (2 * pinv[:, None] + np.arange(2)).ravel()
        self.indices = (2 * (upair % N)[:, None] + np.arange(2)).ravel().astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(2 * np.bincount(upair // N,
                                                                     minlength=self.m))]
                                     ).astype(np.int32)
        self.shape = (self.m, 2 * N)

    def __call__(self, X2: np.ndarray, jac: bool = True):
        """Residuals and (``jac``) the Jacobian at planar positions X2."""
        theta, grad = self.angles(X2, jac)
        g = np.bincount(self.row, weights=self.sign * theta.ravel()[self.corner],
                        minlength=self.m)
        if not jac:
            return g, None
        vals = (self.sign[:, None, None] * grad[self.fi, self.ci]).ravel()
        data = np.bincount(self.inverse, weights=vals, minlength=self.indices.size)
        return g, sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)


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
    _last: list = dataclasses.field(default_factory=list)   # [theta, linkage at theta]

    @property
    def all_rows(self) -> bool:
        """Every vertex of the linkage has a free crease (no rows to pick)."""
        return self.rows.size == 3 * self.L.vertices.size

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
        # entries (v, k, component, corner vertex j, coordinate x) of d r / d X, in C
        # order over the ring slots that are on. Row 3v + component holds, for every
        # distinct vertex u of v's ring faces (ascending), the columns 2u, 2u + 1: the
        # distinct (v, u) pairs are found once (not per component and coordinate, six
        # times as many entries to sort)
        Vi = iv.size
        N = pattern.n_vertices
        c = np.maximum(corners, 0)
        verts = faces[c // 3]                                     # (Vi, D, 3)
        pair = (np.arange(Vi)[:, None, None] * N + verts)[on]     # (slots, 3)
        upair, pinv = np.unique(pair.ravel(), return_inverse=True)
        count = np.bincount(upair // N, minlength=Vi)             # distinct u per v
        start = np.concatenate([[0], np.cumsum(count)])[:-1]
        pv = (upair // N)[pinv].reshape(pair.shape)               # v of each entry
        local = pinv.reshape(pair.shape) - start[pv]              # rank of u in v's ring
        # data position of (slot, component, j, x): 6 start_v + 2 count_v component +
        # 2 local + x
        pos = (6 * start[pv] + 2 * local)[:, None, :, None] \
            + (2 * count[pv])[:, None, :, None] * np.arange(3)[None, :, None, None] \
            + np.arange(2)[None, None, None, :]
        inverse = pos.ravel()
        ucol = (2 * (upair % N)[:, None] + np.arange(2)).ravel()      # per pair: 2u, 2u+1
        # row 3v + k: the pairs of v (2 count_v columns), repeated for k = 0, 1, 2
        pair_start = np.repeat(start, 3)
        pair_count = np.repeat(count, 3)
        first = np.repeat(2 * pair_start, 2 * pair_count)
        within = np.arange(int(2 * pair_count.sum())) - np.repeat(
            np.concatenate([[0], np.cumsum(2 * pair_count)])[:-1], 2 * pair_count)
        ucol = ucol[first + within]
        indptr = np.concatenate([[0], np.cumsum(2 * pair_count)])
        return cls(L, corners, on, rows, faces, pattern.n_vertices, inverse,
                   ucol.astype(np.int32), indptr.astype(np.int32),
                   angles if angles is not None else _Angles(faces))

    def at(self, X2: np.ndarray, gradients: bool = True):
        """The linkage with the sector angles of positions X2 and (``gradients``) the
        corner angles' gradients."""
        theta, grad = self.angles(X2, gradients)
        cached = self._last
        if cached and cached[0] is theta:     # the same positions: the same linkage
            return cached[1], grad
        c = np.maximum(self.corners, 0)
        th = np.where(self.on, theta.ravel()[c], 0.0)
        phi = np.cumsum(th, axis=1) - th
        L = dataclasses.replace(self.L, phi=phi, closing=th.sum(axis=1))
        self._last[:] = [theta, L]
        return L, grad

    def residual(self, X2: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, float]:
        """Loop residual rows and ``max |Q - I|`` (no Jacobian)."""
        L, _ = self.at(X2, gradients=False)
        g, err = L.closure(rho)
        return (g if self.all_rows else g[self.rows]), err

    def evaluate(self, X2: np.ndarray, rho: np.ndarray, *, positions: bool = True):
        """Loop residual rows, their Jacobian in the fold angles (rows × n) and, with
        ``positions``, in the planar positions (rows × 2N); and ``max |Q - I|``.

        The fold-angle part is :meth:`rigidfold.linkage.Linkage.evaluate` (quaternion
        loop products); the position part needs the sector twists ``z_k = W_{<=k} e_z``
        too, from the same quaternion prefixes (module notes; a third of the cost of
        the rotation-matrix products they replace)."""
        L, grad = self.at(X2, gradients=positions)
        g, Cr, err = L.evaluate(rho)
        if not self.all_rows:
            g, Cr = g[self.rows], Cr[self.rows]
        if not positions:
            return g, Cr, None, err
        Vi, D = L.ring_edges.shape
        on = L.ring_edges >= 0
        half = 0.5 * np.where(on, rho[np.where(on, L.ring_edges, 0)], 0.0)
        ca, sa = np.cos(half), np.sin(half)
        bx, by = sa * np.cos(L.phi), sa * np.sin(L.phi)
        # W_{<=k} as unit quaternions (w, x, y, z), times the crease rotations
        # (cos a/2, sin a/2 (c, s, 0)) in ring order; z_k = W_{<=k} e_z
        w, x, y, z = np.ones(Vi), np.zeros(Vi), np.zeros(Vi), np.zeros(Vi)
        zt = np.empty((Vi, D, 3))
        for k in range(D):
            b0, b1, b2 = ca[:, k], bx[:, k], by[:, k]
            w, x, y, z = (w * b0 - x * b1 - y * b2, w * b1 + x * b0 - z * b2,
                          w * b2 + y * b0 + z * b1, z * b0 + x * b2 - y * b1)
            zt[:, k, 0] = 2.0 * (x * z + w * y)
            zt[:, k, 1] = 2.0 * (y * z - w * x)
            zt[:, k, 2] = 1.0 - 2.0 * (x * x + y * y)
        # Q = W R_z(closing): the quaternion times (cos c/2, 0, 0, sin c/2)
        hc, hs = np.cos(0.5 * L.closing), np.sin(0.5 * L.closing)
        w, x, y, z = w * hc - z * hs, x * hc + y * hs, y * hc - x * hs, z * hc + w * hs
        Q = np.empty((Vi, 3, 3))
        Q[:, 0, 0] = 1.0 - 2.0 * (y * y + z * z)
        Q[:, 0, 1], Q[:, 0, 2] = 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)
        Q[:, 1, 0], Q[:, 1, 2] = 2.0 * (x * y + w * z), 2.0 * (y * z - w * x)
        Q[:, 1, 1] = 1.0 - 2.0 * (x * x + z * z)
        Q[:, 2, 0], Q[:, 2, 1] = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x)
        Q[:, 2, 2] = 1.0 - 2.0 * (x * x + y * y)
        tr = np.trace(Q, axis1=1, axis2=2)
        M = 0.5 * (tr[:, None, None] * np.eye(3) - Q)
        dr = np.einsum("vij,vkj->vki", M, zt)[self.on]         # (ring slots, 3)
        c = self.corners[self.on]
        gr = grad[c // 3, c % 3]                              # (ring slots, 3, 2)
        vx = dr[:, :, None, None] * gr[:, None, :, :]         # (slots, 3, 3, 2), C order
        data = np.bincount(self.x_inverse, weights=vx.ravel(),
                           minlength=self.x_indices.size)
        CX = sp.csr_matrix((data, self.x_indices, self.x_indptr),
                           shape=(3 * Vi, 2 * self.n_vertices))
        if not self.all_rows:
            CX = CX[self.rows]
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
    solves at 10k vertices); refactored (the symbolic analysis reused) otherwise.

    ``first_kind``: the factorisation is of ``Cᵀ C + λ I`` (:func:`least_squares`, the
    same absolute λ as :func:`least_norm` would take, two rounds of refinement) — the
    same regularised step as ``C Cᵀ + λ I`` up to rounding along ``null C`` (module
    notes), from a factor half the size for the joint Jacobian."""

    def __init__(self, name: str, what: str, contract: float = 0.25,
                 first_kind: bool = False) -> None:
        self.name, self.what, self.contract = name, what, contract
        self.first_kind = first_kind
        self.ln = None
        self.last = np.inf
        self.factorisations = 0

    def will_factor(self, merit: float, fresh: bool = False) -> bool:
        """Whether :meth:`step` with this merit factors anew (else the kept factor)."""
        return fresh or self.ln is None or not merit <= self.contract * self.last

    def step(self, C, g: np.ndarray, merit: float,
             a: np.ndarray | None = None, fresh: bool = False) -> np.ndarray:
        """``C⁺ g`` through the kept factor (or a new one: ``fresh``, the first step, a
        residual that did not contract, a new shape). With ``a``: the step measured from
        ``a``, ``a - C_f⁺ (g + C_f a)`` with ``C_f`` the *factored* Jacobian, so that a
        fixed point of stale steps is still an exact solution (``g = 0``) whose move lies
        in the row space of ``C_f`` (with ``C @ a`` in place of ``C_f @ a`` the stale
        steps stalled at ``g = (C - C_f) (X - X_0)``, measured 2.7e-7).

        ``C`` may be a function returning the Jacobian: it is called only when a
        factorisation is due, so that a step through the kept factor costs no Jacobian
        (the residual ``g`` is all it needs). The Jacobian's shape is fixed for one
        chord (one phase of one pattern)."""
        fresh = self.will_factor(merit, fresh)
        self.last = merit
        if fresh and callable(C):
            C = C()
        try:
            if fresh and self.first_kind:
                m, n = C.shape
                self.ln = least_squares(C, previous=self.ln, regularization=1e-12 * n / m,
                                        tolerances=_STEP_TOLERANCES)
                self.factorisations += 1
            elif fresh:
                self.ln = least_norm(C, previous=self.ln, tolerances=_STEP_TOLERANCES)
                self.factorisations += 1
            rhs = g if a is None else g + self.ln.C @ a
            if self.first_kind:
                x = self.ln.solve(rhs, refinements=2)
                ok, message = bool(np.all(np.isfinite(x))), "a step is not finite"
            else:
                sol = self.ln.solve(rhs)
                x, message = sol.x, sol.message
                ok = sol.success and bool(np.all(np.isfinite(x)))
        except RigidfoldError as err:
            raise InputError(f"regularisation failed: the {self.what} system is singular "
                             f"({err})", self.name) from None
        if not ok:
            if not fresh:           # a stale factor: try once more with a fresh one
                return self.step(C, g, merit, a, fresh=True)
            raise InputError(f"regularisation failed: the {self.what} system is singular "
                             f"({message})", self.name)
        return x if a is None else a - x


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
    # at the flat state the normal-rotation rows are exactly 0 (every twist is in the
    # plane): left out, the projection is the same and its factor a third smaller
    # (measured 0.098 s against 0.052 s at 10k vertices)
    live = np.zeros(C0.shape[0], dtype=bool)
    live[np.repeat(np.arange(C0.shape[0]), np.diff(C0.indptr))[C0.data != 0]] = True
    if not live.all():
        C0 = C0[live]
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


class _JointLayout:
    """The joint Jacobian ``[[CX, w Cr], [Ck, 0], [0, Cn]]`` (loop rows scaled by ``zs``)
    as one CSR of a fixed pattern: the blocks' patterns do not change from step to step,
    so the stacked matrix's arrays are built once (``scipy.sparse.bmat``, with entry
    numbers for data) and each step only gathers and scales the blocks' data. The scaling
    is applied to the data, never by a product (which drops the entries that are 0 at
    this state, so that the pattern, and with it the analysis, changed)."""

    def __init__(self, blocks: list, zs: np.ndarray, w: float, kawasaki: bool) -> None:
        CX, Cr = blocks[0], blocks[1]
        counts = [b.nnz for b in blocks]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        tagged = [sp.csr_matrix((np.arange(o, o + b.nnz, dtype=float) + 1.0, b.indices,
                                 b.indptr), shape=b.shape)
                  for o, b in zip(offsets, blocks)]
        rows = [[tagged[0], tagged[1]]]
        if kawasaki:
            rows.append([tagged[2], None])
        rows.append([None, tagged[-1]])
        T = sp.bmat(rows, format="csr")
        self.take = T.data.astype(np.int64) - 1
        self.indices, self.indptr, self.shape = T.indices, T.indptr, T.shape
        self.counts = counts
        scale = np.ones(offsets[-1])
        scale[:counts[0]] = np.repeat(zs, np.diff(CX.indptr))
        scale[counts[0]:offsets[2]] = np.repeat(zs * w, np.diff(Cr.indptr))
        self.scale = scale[self.take]

    def matrix(self, blocks: list) -> sp.csr_matrix:
        if [b.nnz for b in blocks] != self.counts:
            raise AssertionError("the joint Jacobian's pattern changed")
        data = np.concatenate([b.data for b in blocks])[self.take] * self.scale
        C = sp.csr_matrix((data, self.indices, self.indptr), shape=self.shape)
        C.has_sorted_indices = True
        return C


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
    chord = _Chord(name, "folded-state", first_kind=True)
    layout = None
    trial = None            # the line search's residuals at the accepted point
    for n_b in range(max_iterations + 1):
        if trial is None:
            gl, err = loops.residual(X, _full(L, E, rho))
            gk = kawasaki_value(X)
        else:
            gl, err, gk = trial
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
        def jacobian(X=X, rho=rho):
            nonlocal layout
            _, Cr, CX, _ = loops.evaluate(X, _full(L, E, rho))
            blocks = [CX, Cr] + ([kawasaki(X)[1]] if mk else []) + [Cn]
            if layout is None:
                layout = _JointLayout(blocks, zs, w, mk > 0)
            return layout.matrix(blocks)

        res = [zs * gl] + ([gk] if mk else []) + [np.array([dn @ rho - s0])]
        if err <= 1e-9 and kmax <= 1e-9:
            # close: plain least-norm steps polish it (quadratically; the projection
            # from the drawing converges only linearly, and moves nothing more here)
            a = np.zeros(2 * N + rho.size)
        else:
            a = np.concatenate([(X0 - X).ravel(), np.zeros(rho.size)])
        z = chord.step(jacobian, np.concatenate(res), math.sqrt(f0), a, fresh=n_b < 2)
        # damped: the full step unless it raises the residual (then halved, up to
        # 1/64); the projection from the drawing makes the full step the usual one. A
        # step that lands within the tolerances is taken whatever its residual's size
        for k in range(7):
            Xt = X + z[:2 * N].reshape(-1, 2)
            rt = rho + w * z[2 * N:]
            gl_t, err_t = loops.residual(Xt, _full(L, E, rt))
            gk_t = kawasaki_value(Xt)
            done = err_t <= loop_tol and (not mk or np.max(np.abs(gk_t)) <= atol)
            if done or _norm2(zs * gl_t, gk_t, dn @ rt - s0) <= f0:
                break
            z = 0.5 * z
        X, rho = Xt, rt
        trial = (gl_t, err_t, gk_t)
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
    angles = _Angles(F)
    kawasaki = _Kawasaki(pattern, angles)
    skipped, mk = kawasaki.skipped, kawasaki.m
    X = X0[:, :2].copy()
    it = 0

    def kawasaki_value(X2):
        return kawasaki(X2, jac=False)[0]

    # phase 0: Kawasaki alone
    g = kawasaki_value(X)
    before = float(np.max(np.abs(g))) if mk else 0.0
    chord = _Chord(name, "Kawasaki")
    while mk and np.max(np.abs(g)) > atol:
        if it >= max_iterations:
            raise InputError(f"regularisation did not converge: Kawasaki residual "
                             f"{np.max(np.abs(g)):.2g} rad after {it} steps", name)
        X2 = X
        X = X - chord.step(lambda: kawasaki(X2)[1], g,
                           float(np.max(np.abs(g)))).reshape(-1, 2)
        it += 1
        g = kawasaki_value(X)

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

