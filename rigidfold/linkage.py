"""Rigid-origami kinematics in fold-angle space: the linkage and its positions (METHOD.md §5).

A triangulated disk folds rigidly when every facet moves as a rigid body and the facets
stay hinged along their shared edges. Following Tachi ("Simulation of Rigid Origami",
2009), the state is the vector ``rho`` of fold angles of the interior edges, and the
only constraints are the loop closures at the interior vertices: going once around a
vertex, the ordered product of the rotations about its creases by their fold angles is
the identity. On a disk (simply connected) these vertex loops generate every loop of the
face-adjacency graph, so they are also sufficient: the facets can then be placed by
composing hinge rotations over any spanning tree of faces (:func:`fold_coords`).

Public functions, one per concept (the path integration is :mod:`rigidfold.motion`):

- :func:`linkage` — the per-vertex data (developed crease directions, closing angles,
  which edges are variables) built once per pattern; its methods evaluate the loop
  matrices, the residual vector and the sparse Jacobian.
- :func:`loop_residual` — how far each vertex loop is from closing, for a pattern or
  given fold angles.
- :func:`fold_coords` — vertex coordinates from fold angles, by a spanning tree of faces.
- :func:`degrees_of_freedom` — the rank of the loop-closure Jacobian at a state.

Conventions
-----------
Those of :mod:`rigidfold.pattern`: faces CCW from the front, fold angle ``rho`` valley
> 0 in ``[-pi, pi]``, radians and the pattern's length unit. Fold angles are passed as
full ``(E,)`` arrays indexed like ``edges_vertices`` (boundary entries are ignored);
internally the variables are the *free* interior edges.

Loop closure (the formulation, Tachi 2009 §3; our notation)
------------------------------------------------------------
Around interior vertex ``v`` take its one-ring CCW from the front (``vertex_rings``):
faces ``f_0 .. f_{n-1}``, face ``f_k`` spanning the sector from crease ``k`` to crease
``k + 1`` with sector angle ``theta_k`` (crease ``k`` lies between ``f_{k-1}`` and
``f_k``). Developed into the plane of ``f_0``, crease ``k`` has direction
``u_k = (cos phi_k, sin phi_k, 0)``, ``phi_k = theta_0 + ... + theta_{k-1}``. Holding
``f_{k-1}`` fixed, a valley fold lifts ``f_k`` towards the front, which is a positive
(right-handed) rotation about ``u_k``: ``T_k = T_{k-1} R(u_k, rho_k)``. Going once around,

    Q_v = R(u_0, rho_0) R(u_1, rho_1) ... R(u_{n-1}, rho_{n-1}) R_z(Theta_v) = I,

``Theta_v = sum_k theta_k``. The last factor closes the development: it is the identity
for a developable vertex (``Theta = 2 pi``), and with it the condition holds *exactly*
for any polyhedral vertex, developable or not (it is the product of the frame changes
around the loop, Belcastro–Hull), so the folded state of any triangulated disk satisfies
its own loop closures to rounding — the tests check exactly that. The sector angles are
the same in every rigid state, so they may be taken from any state of the pattern.

Residual: ``r_v = vee(Q_v - Q_v^T) / 2`` (3 components per vertex, the rotation vector to
first order). Jacobian: ``dQ_v / d rho_k = hat(w_k) Q_v`` with the *twist*
``w_k = R(u_0, rho_0) ... R(u_{k-1}, rho_{k-1}) u_k`` (crease ``k``'s direction carried
by the preceding rotations), so ``d r_v / d rho_k = (tr(Q_v) I - Q_v) w_k / 2``, which is
exactly the twist on the constraint manifold (``Q_v = I``). We use this exact derivative
(quadratic Newton convergence off the manifold) rather than the twist alone. The matrix
is ``3 V_in × n_free``, assembled in one vectorised pass into a CSR pattern computed once.
The loop residual reported everywhere is ``max |Q_v - I|`` (entry-wise), which unlike
``r_v`` also sees the spurious roots ``Q_v = `` rotation by pi.

Decisions
---------
- **J edges are eliminated**, not constrained: an edge whose assignment is in
  ``held`` (default ``"J"``) is no variable; it keeps its fold angle of the start state
  (0 for a panel's triangulation; a warped FOLD polygon keeps its small warp) and its
  rotation enters the loop products as a constant. The Jacobian then has one column per
  free crease and its null space is the motion space directly; no extra rows to be
  redundant with the loop rows. Creases that become flat while unfolding are held the
  same way (see :func:`rigidfold.motion.fold_path`).
- **Positions** are rebuilt from the *start state* as reference (its coordinates and
  measured fold angles): each face's rigid transform is its tree parent's composed with
  the rotation about their shared edge by the change of its fold angle. The tree is a
  breadth-first tree from a central face (a double BFS sweep: the middle of a longest
  shortest path), which halves the depth over a corner root and so the accumulated
  rounding. Transforms are composed by *pointer doubling* (each face jumps to its
  ancestor's ancestor, ``ceil(log2 depth)`` vectorised rounds over all faces) instead of
  one round per BFS level: the same products, ~8 numpy rounds instead of a few hundred
  at 10k faces. Each vertex is placed at the mean of the positions its faces give it; the
  spread between them is zero when the loops close. One compiled pass in BFS order
  (a face's transform its parent's times its hinge) would take half the compiled
  doubling's time but chains up to ``depth`` products: 50 x the isometry error at the
  end of a 50k-face Miura fold (8e-11 against 1.6e-12), so the compiled code
  (:mod:`rigidfold._jit`, from :data:`_JIT_MIN_FACES` faces, as the loop products) is
  the doubling too, bit for bit the numpy rounds.
- **Degrees of freedom**: ``n_free - rank`` of the Jacobian. Dense SVD when the matrix is
  small (≤ 250k entries; ``rank = #{sigma > rtol sigma_max}``, default ``rtol = 1e-8``;
  0.6 s at 1100 × 1200 with BLAS on one thread, where the projection count took 0.1 s). Otherwise the null space is counted directly:
  ``(I - C⁺C) Z`` for a Gaussian block ``Z`` through the least-norm factorisation, whose
  singular values are O(1) for null directions and rounding otherwise (the block is
  doubled until oversampled by 8). The dependent-pivot count of the factorisation of
  ``C Cᵀ`` was tried and rejected: on a Miura sheet (3 V_in rows, many exactly dependent)
  it gave DOF −1 and 0 where SVD gives 1. The flat state
  is singular (the rows for rotation about the normal vanish there), so DOF is meaningful
  at a generic *folded* state: ``E_in - 3 V_in`` generically, ``E_o - 3`` for a
  triangulated disk, 1 for a Miura sheet with its J diagonals held.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csgraph

from . import _jit
from .errors import InputError
from .linalg import (LeastNorm, NormalEquations, least_norm, least_norm_columns,
                     single_threaded_numpy_blas)
from .pattern import Pattern

__all__ = [
    "Linkage",
    "linkage",
    "loop_residual",
    "fold_coords",
    "DegreesOfFreedom",
    "degrees_of_freedom",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

HeldSpec = str | ArrayLike

#: The compiled loop products and positions (rigidfold._jit) for sheets of at least this
#: many faces when numba is installed (None: never), the collision check's threshold;
#: the numpy code otherwise (the same bits: tests/test_jit.py)
_JIT_MIN_FACES: int | None = _jit.MIN_FACES if _jit.AVAILABLE else None


def _jit_for(n_faces: int) -> bool:
    return _jit.wanted(n_faces, _JIT_MIN_FACES)


# ============================================================================ input checks
def _check_foldable(pattern: Pattern) -> None:
    """Raise InputError unless the pattern is a non-degenerate triangulated disk."""
    if pattern.n_faces == 0:
        raise InputError("the pattern has no faces: there is nothing to fold")
    F = pattern.n_faces
    inner = pattern.edges_faces[:, 1] >= 0
    ef = pattern.edges_faces[inner]
    graph = sp.coo_matrix((np.ones(ef.shape[0]), (ef[:, 0], ef[:, 1])), shape=(F, F))
    ncomp, labels = csgraph.connected_components(graph, directed=False)
    if ncomp > 1:
        sizes = np.bincount(labels)
        raise InputError(f"the pattern is not a disk: its faces form {ncomp} pieces joined "
                         f"by no edge (sizes {sorted(sizes.tolist(), reverse=True)[:5]}); "
                         "fold each piece separately")
    chi = pattern.euler_characteristic
    loops = len(pattern.boundary_loops)
    if chi != 1 or loops != 1:
        raise InputError(f"the pattern is not a disk: Euler characteristic {chi} and "
                         f"{loops} boundary loop(s), expected 1 and 1 (a closed or holed "
                         "sheet has loops that no vertex closes: cut it to a disk first)")
    scale = float(np.mean(pattern.edge_lengths)) if pattern.n_edges else 1.0
    bad = np.flatnonzero(pattern.face_areas <= 1e-14 * scale * scale)
    if bad.size:
        raise InputError(f"faces_vertices[{bad[0]}] has no area "
                         f"({pattern.face_areas[bad[0]]:.3g} {pattern.meta.get('unit', 'mm')}²): "
                         f"its fold angles are undefined ({bad.size} degenerate face(s))")


def _held_mask(pattern: Pattern, held: HeldSpec) -> BoolArray:
    """(E,) mask of interior edges that are no variables."""
    inner = pattern.edges_faces[:, 1] >= 0
    if isinstance(held, str):
        unknown = set(held) - set("MVFUJ")
        if unknown:
            raise InputError(f"held must be assignment letters among M, V, F, U, J, got "
                             f"{held!r}")
        mask = np.isin(pattern.edges_assignment, list(held)) if held else \
            np.zeros(pattern.n_edges, dtype=bool)
    else:
        mask = np.asarray(held)
        if mask.dtype != bool or mask.shape != (pattern.n_edges,):
            raise InputError(f"held must be assignment letters or an ({pattern.n_edges},) "
                             f"bool mask, got {mask.dtype} array of shape {mask.shape}")
    return mask & inner


def _angles(pattern: Pattern, rho: ArrayLike | None, name: str) -> FloatArray:
    """A full (E,) fold-angle array, checked; the pattern's own when ``rho`` is None."""
    if rho is None:
        return np.array(pattern.fold_angles, dtype=np.float64)
    a = np.asarray(rho, dtype=np.float64)
    if a.shape != (pattern.n_edges,):
        raise InputError(f"{name} must have shape ({pattern.n_edges},) (one per edge), got "
                         f"{a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] is not finite: {a[bad[0]]}")
    return a


# ============================================================================ linkage
@dataclass(frozen=True, eq=False)
class Linkage:
    """The loop-closure system of a pattern: one spherical linkage per interior vertex.

    Build it with :func:`linkage`. Vertex data are padded to the largest degree ``D``.

    Attributes
    ----------
    pattern : Pattern
        The pattern (its sector angles define the development).
    vertices : (Vi,) int
        Interior vertices, in the order of the residual rows (3 rows each).
    ring_edges : (Vi, D) int
        Crease ``k`` of each vertex (CCW from the front), ``-1`` as padding.
    phi : (Vi, D) float
        Developed direction of crease ``k`` in the plane of the vertex's first facet,
        radians.
    closing : (Vi,) float
        Sum of the sector angles (``2 pi`` at a developable vertex).
    free : (E,) bool
        Which edges are variables (interior and not held).
    free_edges : (n,) int
        Edge index of each variable, in column order.
    columns : (E,) int
        Column of each edge, ``-1`` where not a variable.
    """

    pattern: Pattern
    vertices: IntArray
    ring_edges: IntArray
    phi: FloatArray
    closing: FloatArray
    free: BoolArray
    free_edges: IntArray
    columns: IntArray
    _csr_order: IntArray = field(repr=False)
    _csr_indices: IntArray = field(repr=False)
    _csr_indptr: IntArray = field(repr=False)
    _entry_mask: BoolArray = field(repr=False)
    #: :meth:`_chain` runs compiled (rigidfold._jit.ring_products): decided when the
    #: linkage is built, so its :meth:`closure` and :meth:`evaluate` share one chain
    _compiled_chain: bool = field(default=False, repr=False)

    @property
    def n_variables(self) -> int:
        return int(self.free_edges.size)

    @property
    def n_constraints(self) -> int:
        return 3 * int(self.vertices.size)

    @property
    def defect(self) -> FloatArray:
        """(Vi,) angular defect ``2 pi - sum theta`` (0 where developable)."""
        return 2.0 * np.pi - self.closing

    def full(self, x: FloatArray, rho: FloatArray) -> FloatArray:
        """The (E,) fold angles ``rho`` with the variables replaced by ``x``."""
        out = np.array(rho, dtype=np.float64, copy=True)
        out[self.free_edges] = x
        return out

    def loop_matrices(self, rho: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Loop products and twists at full fold angles ``rho`` (E,).

        Returns
        -------
        Q : (Vi, 3, 3)
            ``Q_v`` (the identity where the loop closes).
        twists : (Vi, D, 3)
            ``w_k``: crease ``k``'s developed direction carried by the rotations of the
            creases before it (zero on padding).
        """
        Vi, D = self.ring_edges.shape
        W = np.broadcast_to(np.eye(3), (Vi, 3, 3)).copy()
        twists = np.zeros((Vi, D, 3))
        for k in range(D):  # loop over the degree, vectorised over vertices
            e = self.ring_edges[:, k]
            on = e >= 0
            c, s = np.cos(self.phi[:, k]), np.sin(self.phi[:, k])
            ang = np.where(on, rho[np.where(on, e, 0)], 0.0)
            u = np.stack([c, s, np.zeros(Vi)], axis=1)
            twists[:, k] = np.einsum("vij,vj->vi", W, u) * on[:, None]
            W = W @ _rotations_in_plane(c, s, ang)
        Cz, Sz = np.cos(self.closing), np.sin(self.closing)
        Rz = np.zeros((Vi, 3, 3))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = Cz, -Sz, Sz, Cz, 1.0
        return W @ Rz, twists

    def residual(self, rho: FloatArray) -> FloatArray:
        """(3 Vi,) ``vee(Q_v - Q_v^T) / 2`` stacked per vertex."""
        Q, _ = self.loop_matrices(rho)
        return _vee_skew(Q).ravel()

    @functools.cached_property
    def _closure_tables(self) -> tuple[Any, ...]:
        """Constant tables of the quaternion loop products (computed once per linkage):
        the ring mask, its edges, the creases' developed directions, the half closing
        rotation, and where each Jacobian entry of a (Vi, 3, D) stack goes in the CSR
        data."""
        on = self.ring_edges >= 0
        take = np.flatnonzero(self._entry_mask.ravel())[self._csr_order]
        return (on, np.where(on, self.ring_edges, 0), np.cos(self.phi), np.sin(self.phi),
                np.cos(0.5 * self.closing), np.sin(0.5 * self.closing), take)

    @functools.cached_property
    def _chain_tables(self) -> tuple[Any, ...]:
        """The ring mask, edges and developed directions of :attr:`_closure_tables`
        transposed to (D, Vi), contiguous (25 % of :meth:`_chain` at 10k faces)."""
        on, ecl, cphi, sphi = self._closure_tables[:4]
        return tuple(np.ascontiguousarray(a.T) for a in (on, ecl, cphi, sphi))

    def _chain(self, rho: FloatArray, prefixes: bool
               ) -> tuple[tuple[FloatArray, ...], tuple[FloatArray, ...] | None]:
        """The loop product of every vertex as a unit quaternion ``(w, x, y, z)`` (each
        (Vi,)), closing rotation included, and (``prefixes``) the products of the
        rotations before each crease ((Vi, D) each). A rotation about the in-plane unit
        vector ``(c, s, 0)`` by ``a`` is ``(cos a/2, sin a/2 (c, s, 0))``.

        From :data:`_JIT_MIN_FACES` faces the products are one compiled pass per vertex
        (rigidfold._jit.ring_products; the half angles' cosines and sines still
        numpy's): the same expressions in the same order, so the same bits, without the
        gathers and the D rounds of (Vi,) temporaries."""
        on, ecl, cphi, sphi, hc, hs, _ = self._closure_tables
        Vi, D = on.shape
        onT, eclT, cphiT, sphiT = self._chain_tables
        # the half angles' cosines and sines once per edge (an edge is in up to two
        # rings), shared by the compiled products, so theirs are these bits too
        half = 0.5 * rho
        ce, se = np.cos(half), np.sin(half)
        if self._compiled_chain:
            q, pre_c = _jit.ring_products(onT, eclT, ce, se, cphiT, sphiT, hc, hs, prefixes)
            return tuple(q), (None if pre_c is None else tuple(pre_c))
        # ring position-major (D, Vi): each position's factors are contiguous rows
        ca, sa = np.where(onT, ce[eclT], 1.0), np.where(onT, se[eclT], 0.0)
        bx, by = sa * cphiT, sa * sphiT
        pre = tuple(np.empty((Vi, D)) for _ in range(4)) if prefixes else None
        w, x, y, z = np.ones(Vi), np.zeros(Vi), np.zeros(Vi), np.zeros(Vi)
        for k in range(D):   # (w, x, y, z) <- (w, x, y, z) * (ca, bx, by, 0)
            if pre is not None:
                pre[0][:, k], pre[1][:, k], pre[2][:, k], pre[3][:, k] = w, x, y, z
            b0, b1, b2 = ca[k], bx[k], by[k]
            w, x, y, z = (w * b0 - x * b1 - y * b2, w * b1 + x * b0 - z * b2,
                          w * b2 + y * b0 + z * b1, z * b0 + x * b2 - y * b1)
        # times the closing rotation about z, (cos, 0, 0, sin) of half the closing angle
        return (w * hc - z * hs, x * hc + y * hs, y * hc - x * hs, z * hc + w * hs), pre

    @staticmethod
    def _matrix(q: tuple[FloatArray, ...]) -> tuple[tuple[FloatArray, ...], float]:
        """Entries ``Q_ij`` (row-major, 9 arrays) of the rotations of unit quaternions
        ``q``, and ``max |Q - I|`` (the diagonal's ``1 - Q_ii`` formed without
        cancellation)."""
        w, x, y, z = q
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
        d0, d1, d2 = 2.0 * (yy + zz), 2.0 * (xx + zz), 2.0 * (xx + yy)
        q01, q10, q02 = 2.0 * (xy - wz), 2.0 * (xy + wz), 2.0 * (xz + wy)
        q20, q12, q21 = 2.0 * (xz - wy), 2.0 * (yz - wx), 2.0 * (yz + wx)
        res = max((float(np.abs(v).max()) for v in (d0, d1, d2, q01, q10, q02, q20, q12,
                                                      q21)), default=0.0)
        return (1.0 - d0, q01, q02, q10, 1.0 - d1, q12, q20, q21, 1.0 - d2), res

    def closure(self, rho: FloatArray) -> tuple[FloatArray, float]:
        """Residual vector (3 Vi,) and loop residual ``max |Q - I|`` at full fold angles
        ``rho``, without the Jacobian: what a chord (modified Newton) iteration needs.

        The loop products are composed as unit quaternions and turned into ``Q`` once
        at the end; the same ``g`` and residual as :meth:`loop_matrices` to rounding
        (9e-16 at 10k faces) for a fifth of its cost (1.4 ms against 6.6 ms at 10k
        faces, a tenth of :meth:`evaluate`'s old cost)."""
        if self.vertices.size == 0:
            return np.zeros(0), 0.0
        q, _ = self._chain(rho, False)
        Q, res = self._matrix(q)
        g = 0.5 * np.stack([Q[7] - Q[5], Q[2] - Q[6], Q[3] - Q[1]], axis=1).ravel()
        return g, res

    def evaluate(self, rho: FloatArray) -> tuple[FloatArray, sp.csr_matrix, float]:
        """Residual vector (3 Vi,), Jacobian (3 Vi × n, CSR, fixed pattern) and the loop
        residual ``max |Q - I|`` at full fold angles ``rho``.

        ``d r / d rho_k = (tr Q I - Q) w_k / 2`` with ``w_k`` crease ``k``'s developed
        direction carried by the rotations before it (:meth:`loop_matrices`' twists);
        computed from quaternion products (:meth:`_chain`), the same values as the
        rotation-matrix products to rounding at a third of their cost."""
        if self.vertices.size == 0:
            return (np.zeros(0), sp.csr_matrix((0, self.n_variables)), 0.0)
        q, (pw, px, py, pz) = self._chain(rho, True)
        Q, res = self._matrix(q)
        g = 0.5 * np.stack([Q[7] - Q[5], Q[2] - Q[6], Q[3] - Q[1]], axis=1).ravel()
        on, _, cphi, sphi, _, _, take = self._closure_tables
        # twist w = P u P* for u = (c, s, 0): t = 2 (p × u), w = u + pw t + p × t
        tx, ty, tz = -2.0 * pz * sphi, 2.0 * pz * cphi, 2.0 * (px * sphi - py * cphi)
        ux = cphi + pw * tx + (py * tz - pz * ty)
        uy = sphi + pw * ty + (pz * tx - px * tz)
        uz = pw * tz + (px * ty - py * tx)
        tr = (Q[0] + Q[4] + Q[8])[:, None]
        Qc = [c[:, None] for c in Q]
        T = np.empty((self.vertices.size, 3, on.shape[1]))
        T[:, 0] = 0.5 * (tr * ux - (Qc[0] * ux + Qc[1] * uy + Qc[2] * uz))
        T[:, 1] = 0.5 * (tr * uy - (Qc[3] * ux + Qc[4] * uy + Qc[5] * uz))
        T[:, 2] = 0.5 * (tr * uz - (Qc[6] * ux + Qc[7] * uy + Qc[8] * uz))
        C = sp.csr_matrix((T.ravel()[take], self._csr_indices, self._csr_indptr),
                          shape=(self.n_constraints, self.n_variables))
        return g, C, res

    def _evaluate_matrices(self, rho: FloatArray) -> tuple[FloatArray, sp.csr_matrix, float]:
        """:meth:`evaluate` from the rotation-matrix products (:meth:`loop_matrices`):
        the reference the quaternion form is tested against."""
        Q, tw = self.loop_matrices(rho)
        g = _vee_skew(Q).ravel()
        tr = np.trace(Q, axis1=1, axis2=2)
        # d r / d rho_k = (tr Q I - Q) w_k / 2
        M = 0.5 * (tr[:, None, None] * np.eye(3) - Q)
        cols = np.einsum("vij,vkj->vki", M, tw)            # (Vi, D, 3)
        vals = cols.transpose(0, 2, 1)[self._entry_mask]   # row-major (v, i, k)
        C = sp.csr_matrix((vals[self._csr_order], self._csr_indices, self._csr_indptr),
                          shape=(self.n_constraints, self.n_variables))
        return g, C, _closure_error(Q)


def _rotations_in_plane(c: FloatArray, s: FloatArray, ang: FloatArray) -> FloatArray:
    """Rotations (V, 3, 3) about the unit vectors ``(c, s, 0)`` by ``ang`` (Rodrigues)."""
    ca, sa = np.cos(ang), np.sin(ang)
    t = 1.0 - ca
    R = np.empty((c.size, 3, 3))
    R[:, 0, 0] = ca + t * c * c
    R[:, 0, 1] = t * c * s
    R[:, 0, 2] = sa * s
    R[:, 1, 0] = t * c * s
    R[:, 1, 1] = ca + t * s * s
    R[:, 1, 2] = -sa * c
    R[:, 2, 0] = -sa * s
    R[:, 2, 1] = sa * c
    R[:, 2, 2] = ca
    return R


def _vee_skew(Q: FloatArray) -> FloatArray:
    return 0.5 * np.stack([Q[:, 2, 1] - Q[:, 1, 2], Q[:, 0, 2] - Q[:, 2, 0],
                           Q[:, 1, 0] - Q[:, 0, 1]], axis=1)


def _closure_error(Q: FloatArray) -> float:
    if Q.shape[0] == 0:
        return 0.0
    return float(np.abs(Q - np.eye(3)).max())


def linkage(pattern: Pattern, *, held: HeldSpec = "J") -> Linkage:
    """The loop-closure system of ``pattern`` (see the module notes).

    Parameters
    ----------
    pattern : Pattern
        A triangulated disk; its coordinates (any rigid state) give the sector angles.
    held : str or (E,) bool array
        Edges that are no variables: assignment letters (default ``"J"``: the
        triangulation of rigid panels) or a mask. Held edges keep whatever fold angle
        the caller passes for them.

    Returns
    -------
    Linkage

    Raises
    ------
    InputError
        No faces, not a disk, a degenerate face, or a bad ``held``.
    """
    _check_foldable(pattern)
    held_mask = _held_mask(pattern, held)
    inner = pattern.edges_faces[:, 1] >= 0
    free = inner & ~held_mask
    free_edges = np.flatnonzero(free)
    columns = np.full(pattern.n_edges, -1, dtype=np.int64)
    columns[free_edges] = np.arange(free_edges.size)

    ptr, ring = pattern.vertex_rings
    iv = pattern.interior_vertices
    deg = ptr[iv + 1] - ptr[iv]
    D = int(deg.max()) if iv.size else 0
    slot = np.arange(D)[None, :]
    on = slot < deg[:, None]
    corners = np.where(on, ring[np.minimum(ptr[iv][:, None] + slot, ring.size - 1)], -1)
    f, i = corners // 3, corners % 3
    theta = np.where(on, pattern.sector_angles[f, i], 0.0)
    ring_edges = np.where(on, pattern.faces_edges[f, i], -1)
    phi = np.cumsum(theta, axis=1) - theta
    closing = theta.sum(axis=1)

    # CSR pattern of the Jacobian: rows 3 v + i, column of ring edge k (if free)
    Vi = iv.size
    col = np.where(ring_edges >= 0, columns[np.maximum(ring_edges, 0)], -1)
    entry = np.broadcast_to((col >= 0)[:, None, :], (Vi, 3, D))
    rows = np.broadcast_to((3 * np.arange(Vi))[:, None, None] + np.arange(3)[None, :, None],
                           (Vi, 3, D))[entry]
    cols = np.broadcast_to(col[:, None, :], (Vi, 3, D))[entry]
    order = np.lexsort((cols, rows))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=3 * Vi))])
    return Linkage(pattern, iv, ring_edges, phi, closing, free, free_edges, columns,
                   order, cols[order].astype(np.int32), indptr.astype(np.int32),
                   np.ascontiguousarray(entry), _jit_for(pattern.n_faces))


def loop_residual(pattern: Pattern, fold_angles: ArrayLike | None = None) -> FloatArray:
    """How far each interior vertex's loop is from closing: ``max |Q_v - I|``.

    Parameters
    ----------
    pattern : Pattern
        Its sector angles define the development.
    fold_angles : (E,) float, optional
        Radians, valley > 0; default the pattern's own (which close to rounding).

    Returns
    -------
    (len(pattern.interior_vertices),) float
        Entry-wise max of ``Q_v - I`` per vertex (about the rotation angle left over).

    >>> import numpy as np
    >>> from rigidfold.pattern import Pattern
    >>> X = [[0, 0, 0.3], [1, 0, 0], [0, 1, 0.1], [-1, 0, 0.2], [0, -1, 0]]
    >>> p = Pattern.from_faces(X, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    >>> bool(loop_residual(p).max() < 1e-14)
    True
    """
    L = linkage(pattern, held="")
    rho = _angles(pattern, fold_angles, "fold_angles")
    Q, _ = L.loop_matrices(rho)
    return np.abs(Q - np.eye(3)).max(axis=(1, 2)) if Q.shape[0] else np.zeros(0)


# ============================================================================ positions
@dataclass(frozen=True, eq=False)
class _FaceTree:
    """A breadth-first spanning tree of faces and the hinge of each tree edge, in the
    reference state."""

    root: int
    parent: IntArray       # (F,), root's is itself
    edge: IntArray         # (F,) edge to the parent, -1 at the root
    sign: FloatArray       # (F,) +1 if the face is the edge's left face, -1 if right
    point: FloatArray      # (F, 3) a point of the hinge (reference coords)
    axis: FloatArray       # (F, 3) unit hinge direction along edges_vertices
    depth: int
    #: the ancestors of every face in each round of pointer doubling (constant for the
    #: tree: the rounds end when every ancestor is the root)
    schedule: tuple[IntArray, ...] = ()
    #: (3, F, 3) reference coordinates of the faces' corners, by component
    corners: FloatArray | None = None
    #: (N, 3F) sums the corner positions of each vertex (CSR, ones, in corner order)
    gather: sp.csr_matrix | None = None
    count: FloatArray | None = None       # (N,) faces per vertex
    #: (len(schedule), F) the schedule stacked (the compiled doubling)
    ancestors: IntArray | None = None


def _face_graph(pattern: Pattern) -> sp.csr_matrix:
    inner = np.flatnonzero(pattern.edges_faces[:, 1] >= 0)
    a, b = pattern.edges_faces[inner, 0], pattern.edges_faces[inner, 1]
    F = pattern.n_faces
    return sp.csr_matrix((np.concatenate([inner, inner]) + 1,
                          (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(F, F))


def _bfs(graph: sp.csr_matrix, root: int) -> tuple[IntArray, IntArray]:
    order, pred = csgraph.breadth_first_order(graph, root, directed=False,
                                              return_predecessors=True)
    return order, pred


def _depths(pred: IntArray, root: int) -> IntArray:
    """Depth of every node of a tree given by predecessors (pointer doubling)."""
    parent = np.where(pred < 0, root, pred).astype(np.int64)
    parent[root] = root
    depth = (np.arange(parent.size) != root).astype(np.int64)
    anc = parent.copy()
    while True:
        more = anc != root
        if not more.any():
            return depth
        depth = depth + np.where(more, depth[anc], 0)
        anc = anc[anc]


def _central_face(graph: sp.csr_matrix) -> int:
    order, pred = _bfs(graph, 0)
    a = int(order[np.argmax(_depths(pred, 0)[order])])
    order, pred = _bfs(graph, a)
    depth = _depths(pred, a)
    b = int(np.argmax(depth))
    node = b
    for _ in range(int(depth[b]) // 2):
        node = int(pred[node])
    return node


def _face_tree(pattern: Pattern, root: int | None) -> _FaceTree:
    graph = _face_graph(pattern)
    F = pattern.n_faces
    if root is None:
        root = _central_face(graph)
    elif not 0 <= root < F:
        raise InputError(f"root_face {root} is not a face (there are {F})")
    _, pred = _bfs(graph, root)
    parent = np.where(pred < 0, root, pred).astype(np.int64)
    parent[root] = root
    faces = np.arange(F)
    edge = np.full(F, -1, dtype=np.int64)
    child = faces != root
    edge[child] = np.asarray(graph[faces[child], parent[child]]).ravel().astype(np.int64) - 1
    X = pattern.vertices_coords
    ev = pattern.edges_vertices[np.maximum(edge, 0)]
    p, q = X[ev[:, 0]], X[ev[:, 1]]
    axis = q - p
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    sign = np.where(pattern.edges_faces[np.maximum(edge, 0), 0] == faces, 1.0, -1.0)
    depth = int(_depths(pred, root).max())
    schedule = []
    anc = parent.copy()
    while (anc != root).any():
        schedule.append(anc)
        anc = anc[anc]
    fv = pattern.faces_vertices
    N = pattern.n_vertices
    corners = np.ascontiguousarray(np.moveaxis(X[fv], 2, 0))
    flat = fv.ravel()
    order = np.argsort(flat, kind="stable")          # each vertex's corners in order
    indptr = np.concatenate([[0], np.cumsum(np.bincount(flat, minlength=N))])
    gather = sp.csr_matrix((np.ones(flat.size), order, indptr), shape=(N, flat.size))
    count = np.diff(indptr).astype(np.float64)
    ancestors = np.array(schedule, dtype=np.int64).reshape(len(schedule), F)
    return _FaceTree(root, parent, edge, sign, p, axis, depth, tuple(schedule), corners,
                     gather, count, ancestors)


def _qmul(a: tuple[FloatArray, ...], b: tuple[FloatArray, ...]) -> tuple[FloatArray, ...]:
    """Hamilton product of quaternions given as ``(w, x, y, z)`` component arrays."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _qrot(q: tuple[FloatArray, ...], v: tuple[FloatArray, ...]) -> tuple[FloatArray, ...]:
    """Vectors ``v`` (3 component arrays) rotated by unit quaternions ``q``:
    ``t = 2 (q × v)``, ``v + w t + q × t``."""
    w, x, y, z = q
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def _place(pattern: Pattern, tree: _FaceTree, delta: FloatArray, *, spread: bool = True
           ) -> tuple[FloatArray, float]:
    """Coordinates (N, 3) for fold-angle changes ``delta`` (E,) from the reference state,
    and the largest spread between the positions a vertex gets from its faces (NaN with
    ``spread=False``: the path's isometry check measures the edges instead).

    Each face's transform (a unit quaternion and a translation, ``x -> R (x - p) + p``
    for its hinge) is composed with its ancestors' by pointer doubling; quaternions
    instead of (F, 3, 3) matrix products: the same coordinates to rounding (3e-13 on a
    10k-face Miura of size 70) in 0.4 of the time.

    From :data:`_JIT_MIN_FACES` faces the doubling rounds, the vertex means and the
    spread are compiled loops (rigidfold._jit.place: the same expressions in the same
    order, so the same bits) instead of numpy passes over (F,) temporaries, ~70 a
    round."""
    F = pattern.n_faces
    ang = np.where(tree.edge >= 0, tree.sign * delta[np.maximum(tree.edge, 0)], 0.0)
    h = 0.5 * ang
    s = np.sin(h)
    if F and tree.ancestors is not None and _jit_for(F):
        return _jit.place(tree.ancestors, tree.point, tree.axis, np.cos(h), s,
                          pattern.vertices_coords, pattern.faces_vertices, tree.count,
                          spread)
    q = (np.cos(h), s * tree.axis[:, 0], s * tree.axis[:, 1], s * tree.axis[:, 2])
    P = (tree.point[:, 0], tree.point[:, 1], tree.point[:, 2])
    RP = _qrot(q, P)
    t = (P[0] - RP[0], P[1] - RP[1], P[2] - RP[2])
    # A_f = T_anc^-1 o T_f; jump: A_f <- A_anc o A_f, anc <- anc(anc) (the ancestors of
    # each round are the tree's)
    for anc in tree.schedule:
        qa = tuple(c[anc] for c in q)
        ta = tuple(c[anc] for c in t)
        r = _qrot(qa, t)
        t = (r[0] + ta[0], r[1] + ta[1], r[2] + ta[2])
        q = _qmul(qa, q)
    X = pattern.vertices_coords
    fv = pattern.faces_vertices
    r = _qrot(tuple(c[:, None] for c in q), tuple(tree.corners))
    pos = np.stack([r[0] + t[0][:, None], r[1] + t[1][:, None], r[2] + t[2][:, None]])
    # (3, F, 3 corners); each vertex the mean of its faces' positions (summed in corner
    # order, as bincount would)
    count = tree.count
    acc = np.stack([tree.gather @ pos[c].ravel() for c in range(3)], axis=1)   # (N, 3)
    used = count > 0
    out = X.copy()
    out[used] = acc[used] / count[used, None]
    if not F or not spread:
        return out, (0.0 if not F else np.nan)
    d = pos - np.moveaxis(out[fv], 2, 0)
    return out, float(np.sqrt((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).max()))


def fold_coords(pattern: Pattern, fold_angles: ArrayLike, *,
                root_face: int | None = None) -> FloatArray:
    """Vertex coordinates of the rigid state with the given fold angles.

    Parameters
    ----------
    pattern : Pattern
        The reference state (a flat crease pattern or any folded state): its
        coordinates and its measured fold angles.
    fold_angles : (E,) float
        Fold angles of the new state, radians, valley > 0 (boundary entries ignored).
    root_face : int, optional
        The face that stays where it is in the reference state (default: a central face).

    Returns
    -------
    (N, 3) float
        Coordinates in the pattern's unit. Every face is moved rigidly; when the loops
        close (:func:`loop_residual`) the faces agree on their shared vertices and every
        edge keeps its length.

    Notes
    -----
    Over a breadth-first tree of faces, a face's transform is its parent's composed with
    the rotation about their shared edge (through its reference position) by the change
    of that edge's fold angle, positive for the edge's left face (valley > 0: the left
    face turns its front towards the right one). Composition by pointer doubling.

    >>> import numpy as np
    >>> from rigidfold.pattern import Pattern
    >>> sq = Pattern.from_faces([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3]])
    >>> rho = np.where(sq.edges_faces[:, 1] >= 0, np.pi / 2, 0.0)   # fold the diagonal
    >>> X = fold_coords(sq, rho, root_face=0)
    >>> bool(np.isclose(Pattern.with_coords(sq, X).fold_angles.max(), np.pi / 2))
    True
    """
    _check_foldable(pattern)
    rho = _angles(pattern, fold_angles, "fold_angles")
    tree = _face_tree(pattern, root_face)
    X, _ = _place(pattern, tree, rho - pattern.fold_angles, spread=False)
    return X


def _isometry_error(pattern: Pattern, X: FloatArray) -> float:
    ev = pattern.edges_vertices
    L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
    L0 = pattern.edge_lengths
    return float(np.max(np.abs(L - L0) / L0)) if L0.size else 0.0


# ============================================================================ DOF
@dataclass(frozen=True)
class DegreesOfFreedom:
    """The numerical rank of the loop-closure Jacobian at one state.

    Attributes
    ----------
    dof : int
        ``n_variables - rank``: the dimension of the first-order motion space.
    rank : int
    n_variables, n_constraints : int
        Free creases (columns) and ``3 V_in`` (rows).
    method : str
        ``"svd"`` or ``"projection"`` (see the module notes).
    rtol : float
        The tolerance the rank was judged with: relative to ``sigma_max`` (``"svd"``), or
        absolute on the projected Gaussian block (``"projection"``).
    smallest_kept, largest_dropped : float
        The smallest singular value counted and the largest not counted (over
        ``sigma_max`` for ``"svd"``): the gap that justifies the integer.
    flat : bool
        The state is the flat state (singular: its DOF is larger than a folded state's).
    """

    dof: int
    rank: int
    n_variables: int
    n_constraints: int
    method: str
    rtol: float
    smallest_kept: float
    largest_dropped: float
    flat: bool

    def to_json(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in self.__dict__.items()}


def _dof_from(L: Linkage, rho: FloatArray, rtol: float, method: str,
              dense_limit: int, C: sp.csr_matrix | None = None,
              ln: LeastNorm | NormalEquations | None = None) -> DegreesOfFreedom:
    if C is None:
        _, C, _ = L.evaluate(rho)
    m, n = C.shape
    flat = bool(np.abs(rho[L.free_edges]).max(initial=0.0) == 0.0)
    if method == "auto":
        method = "svd" if m * n <= dense_limit else "projection"
    if method not in ("svd", "projection"):
        raise InputError(f"method must be 'auto', 'svd' or 'projection', got {method!r}")
    if n == 0 or m == 0:
        return DegreesOfFreedom(n, 0, n, m, method, rtol, np.nan, np.nan, flat)
    if method == "svd":
        with single_threaded_numpy_blas():
            s = np.linalg.svd(C.toarray(), compute_uv=False)
        smax = s[0]
        keep = s > rtol * smax
        rank = int(keep.sum())
        kept = float(s[keep].min() / smax) if rank else np.nan
        dropped = s[~keep]
        dropped = float(dropped.max() / smax) if dropped.size else 0.0
        return DegreesOfFreedom(n - rank, rank, n, m, "svd", rtol, kept, dropped, flat)
    # projection: P = I - C+ C is a projector onto null(C), so P Z for a Gaussian block
    # Z (n x k, k > dof) has exactly dof singular values of order 1 and the rest at
    # the projection's rounding; oversample by >= 8 and double k until it is enough
    # (the columns already projected are kept: P Z for the wider Gaussian block is the
    # old columns and the new ones)
    # a tall C (more loop rows than creases, as with rigid panels) through CᵀC + λI,
    # whose factor is the smaller one (NormalEquations), a wide one through C Cᵀ + λI;
    # blocks of columns per solve (10k-face Miura at flat, dof 140: 3.5 s one vector at
    # a time through C Cᵀ, 0.7 s so)
    if ln is None:
        ln = least_norm_columns(C) if m >= n else least_norm(C)
    rng = np.random.default_rng(0)
    k = min(n, 16)
    blocks: list[FloatArray] = []
    done = 0
    while True:
        blocks.append(ln.project_block(rng.standard_normal((n, k - done))))
        done = k
        PZ = np.hstack(blocks)
        with single_threaded_numpy_blas():
            s = np.linalg.svd(PZ, compute_uv=False)
        keep = s > _PROJECTION_TOL
        dof = int(keep.sum())
        if dof <= k - 8 or k == n:
            break
        k = min(2 * k, n)
    kept = float(s[keep].min()) if dof else np.nan
    dropped = float(s[~keep].max()) if (~keep).any() else 0.0
    return DegreesOfFreedom(dof, n - dof, n, m, "projection", _PROJECTION_TOL, kept,
                            dropped, flat)


_PROJECTION_TOL = 1e-4
"""Singular values of ``(I - C+ C) Z`` (standard Gaussian Z) above this count as null
directions: those are O(1) (at least ~0.2 with the oversampling used), the rest are the
projection's rounding (~1e-10 and below at a folded state)."""


def degrees_of_freedom(pattern: Pattern, fold_angles: ArrayLike | None = None, *,
                       held: HeldSpec = "J", rtol: float = 1e-8, method: str = "auto",
                       dense_limit: int = 250_000) -> DegreesOfFreedom:
    """Degrees of freedom of the rigid motion at a state (rank of the loop Jacobian).

    Parameters
    ----------
    pattern : Pattern
        A triangulated disk (its coordinates give the sector angles).
    fold_angles : (E,) float, optional
        The state; default the pattern's own.
    held : str or (E,) bool
        Edges held at their angle (default the J edges: rigid panels).
    rtol : float
        Singular values below ``rtol * sigma_max`` count as zero (``"svd"``).
    method : {"auto", "svd", "projection"}
        ``"auto"``: dense SVD when rows × columns ≤ ``dense_limit``, else the null space
        counted through the sparse least-norm factorisation (see the module notes).

    Returns
    -------
    DegreesOfFreedom
        ``dof`` is ``E_in - 3 V_in`` for a generic state when the loops are independent,
        ``E_o - 3`` for a triangulated disk (E_o boundary edges), 1 for a Miura sheet with
        rigid quads; larger at the flat state, which is singular.

    >>> import numpy as np
    >>> from rigidfold.pattern import Pattern
    >>> X = [[0, 0, 0.3], [1, 0, 0], [0, 1, 0.1], [-1, 0, 0.2], [0, -1, 0]]
    >>> p = Pattern.from_faces(X, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    >>> degrees_of_freedom(p).dof     # E_o - 3 = 4 - 3
    1
    """
    L = linkage(pattern, held=held)
    rho = _angles(pattern, fold_angles, "fold_angles")
    return _dof_from(L, rho, rtol, method, dense_limit)
