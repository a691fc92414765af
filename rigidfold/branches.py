"""The branches of rigid motion out of the flat state: second-order analysis (METHOD.md §5).

At the flat state every loop product is the identity and the loop-closure Jacobian loses
its normal-rotation rows: the first-order motions (``null J(0)``) form a linear space far
larger than the set of real motions. The real branches are the directions of that space
that also satisfy the *second-order* compatibility conditions, one quadratic form per
interior vertex; they form a cone (Demaine–Demaine–Huffman–Ku and Tachi's second-order
rigidity; for quadrilateral patterns He & Guest 2018). This module finds directions on
that cone that keep every crease's assigned sign.

- :func:`second_order_forms` — the per-vertex quadratic forms ``q_v``.
- :func:`cone_direction` — a unit direction on the cone with every assigned sign kept,
  found from a start direction by least-norm Gauss–Newton and an active set of creases
  held flat; or the reason there is none.

Second-order condition (derivation)
-----------------------------------
Around interior vertex ``v`` (notation of :mod:`rigidfold.linkage`), the loop product of a
curve ``rho(s) = s a + O(s²)`` through the flat state is
``Q_v = prod_k exp(s a_k hat(u_k))``, ``u_k = (cos phi_k, sin phi_k, 0)``. By the
Baker–Campbell–Hausdorff formula,

    log Q_v = s sum_k a_k u_k + (s²/2) sum_{i<j} a_i a_j (u_i × u_j) + O(s³),

and ``u_i × u_j = sin(phi_j − phi_i) e_z``. The first-order term is in the plane (the two
rows of ``J(0)`` per vertex); the second-order term is normal to it. A tangent ``a`` of a
rigid motion therefore satisfies ``J(0) a = 0`` and, for every vertex,

    q_v(a) = ½ aᵀ H_v a = 0,   (H_v)_{ij} = ½ sin|phi_j − phi_i| (i ≠ j), 0 on the diagonal,

(the in-plane components get no second-order term once the first order vanishes). The
residual of :meth:`rigidfold.linkage.Linkage.residual` at ``s a`` is ``s² q_v(a) e_z +
O(s³)``; the tests check that. A direction on the cone is where a Newton solve from a
state folded by ``s`` along it lands with a correction of ``O(s²)`` (it keeps its
direction), and off the cone it is pulled by ``O(s)`` — back towards flat or onto another
branch.

Decisions
---------
- **Gauss–Newton on the cone, normalised.** The equations ``J(0) a = 0``, ``q(a) = 0`` are
  homogeneous (``a = 0`` solves them), so each least-norm Newton step (through the same
  sparse factorisation as the path's corrector, :mod:`rigidfold.linalg`) is kept
  orthogonal to ``a`` (one more row, ``aᵀ δ = 0``) and followed by ``a <- a / |a|``. A
  radial step only rescales ``a``; and on the Resch designs, whose conditions outnumber
  their variables (3 V_in > E_in: hex tiling 288 rows for 282 creases, flexible only
  through dependent rows), the radial step ``a / 2`` solves the linearised equations
  exactly, so without the extra row the iteration stood still (measured). The Jacobian
  is the linkage's sparsity pattern with the normal rows replaced by ``(H_v a)ᵀ``,
  least squares where the rows are inconsistent.
- **Signs by an active set.** A crease whose component comes out against its assignment
  is *held flat* (its column weighted 0, its component set to 0) and the projection
  restarted; a crease may stay flat on a branch (a Miura whose zigzags may not fold the
  Miura way folds its straight lines only). Held creases are not released: the branch is
  a valid one if it converges, though not always the nearest.
- **What forbids it**: when no direction is found, the vertices whose ``|q_v|`` is largest
  at the last iterate, and the creases the active set had to hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .linalg import LeastNorm, LeastNormTolerances, least_norm
from .linkage import Linkage

__all__ = ["second_order_forms", "ConeDirection", "cone_direction",
           "singular_cone_directions"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_TOLERANCES = LeastNormTolerances(btol=1e-10, atol=1e-10, lstsq_tol=1e-8)


def second_order_forms(L: Linkage) -> FloatArray:
    """The second-order loop-closure forms at the flat state, per vertex and ring slot.

    Parameters
    ----------
    L : Linkage
        The linkage (its developed crease directions ``phi``; held creases are constants
        assumed flat and get no entries).

    Returns
    -------
    (Vi, D, D) float
        ``H_v`` in ring slots: ``q_v(a) = ½ a_vᵀ H_v a_v`` with ``a_v[k]`` the component
        of crease ``k`` of vertex ``v`` (see the module notes); zero rows and columns for
        padding and held creases.

    >>> import numpy as np
    >>> from rigidfold.pattern import Pattern
    >>> from rigidfold.linkage import linkage
    >>> t = np.radians([0, 90, 180, 270])
    >>> xy = np.vstack([[0, 0], np.c_[np.cos(t), np.sin(t)]])
    >>> p = Pattern.from_faces(xy, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    >>> H = second_order_forms(linkage(p, held=""))[0]
    >>> a = np.array([1.0, 0.0, 1.0, 0.0])       # fold the line along x: a rigid motion
    >>> abs(float(0.5 * a @ H @ a)) < 1e-15
    True
    >>> a = np.array([1.0, 1.0, 1.0, 1.0])       # fold both lines: not a motion
    >>> bool(abs(0.5 * a @ H @ a) > 0.5)
    True
    """
    on = L.ring_edges >= 0
    col = np.where(on, L.columns[np.maximum(L.ring_edges, 0)], -1)
    free = col >= 0
    dphi = np.abs(L.phi[:, None, :] - L.phi[:, :, None])
    H = 0.5 * np.sin(dphi)
    D = H.shape[1]
    H[:, np.arange(D), np.arange(D)] = 0.0
    H *= free[:, :, None] & free[:, None, :]
    return H


@dataclass(frozen=True, eq=False)
class ConeDirection:
    """A direction out of the flat state found by :func:`cone_direction`.

    Attributes
    ----------
    direction : (n,) float
        Unit vector over the linkage's variables (column order), every component with
        its crease's assigned sign or zero; meaningful only when ``success``.
    success : bool
        It lies on the second-order cone (``max |q_v| <= tol``, ``|J(0) a| <= tol``) and
        keeps every sign.
    held : (k,) int
        Edges the direction leaves flat (components exactly 0): those the active set
        held, and on success those whose component is within ``sign_tol`` of 0.
    quadratic_residual : float
        ``max_v |q_v(a)|`` at the end (``|a| = 1``).
    worst_vertices : tuple of int
        Vertices (pattern indices) whose conditions (first and second order) are
        violated most at the last iterate, worst first (empty on success).
    iterations : int
        Gauss–Newton iterations over all active-set rounds.
    message : str
    """

    direction: FloatArray
    success: bool
    held: IntArray
    quadratic_residual: float
    worst_vertices: tuple[int, ...]
    iterations: int
    message: str
    log: tuple[dict, ...] = field(default=())


def _slots(L: Linkage, x: FloatArray) -> FloatArray:
    """(Vi, D) components of ``x`` (variables) in ring slots (0 for padding and held)."""
    on = L.ring_edges >= 0
    col = np.where(on, L.columns[np.maximum(L.ring_edges, 0)], -1)
    return np.where(col >= 0, x[np.maximum(col, 0)], 0.0)


def _system(L: Linkage, H: FloatArray, a: FloatArray
            ) -> tuple[FloatArray, sp.csr_matrix, FloatArray]:
    """Residual ``[J(0) a; q(a)]`` (3 Vi,), its Jacobian (CSR, the linkage's pattern) and
    ``q`` (Vi,)."""
    av = _slots(L, a)
    c, s = np.cos(L.phi), np.sin(L.phi)
    Ha = np.einsum("vkj,vj->vk", H, av)
    q = 0.5 * np.einsum("vk,vk->v", av, Ha)
    g = np.stack([(c * av).sum(axis=1), (s * av).sum(axis=1), q], axis=1).ravel()
    cols = np.stack([c, s, Ha], axis=2)                   # (Vi, D, 3)
    vals = cols.transpose(0, 2, 1)[L._entry_mask]
    K = sp.csr_matrix((vals[L._csr_order], L._csr_indices, L._csr_indptr),
                      shape=(L.n_constraints, L.n_variables))
    return g, K, q


def cone_direction(L: Linkage, start: FloatArray, signs: FloatArray, *,
                   tol: float = 1e-11, sign_tol: float = 1e-9, max_iterations: int = 30,
                   max_rounds: int = 40, scale: FloatArray | None = None,
                   worst: int = 5) -> ConeDirection:
    """A direction out of the flat state on the second-order cone, signs kept.

    Parameters
    ----------
    L : Linkage
        The linkage at its flat state (variables in column order).
    start : (n,) float
        Start direction over the variables (e.g. the target drive projected on the
        first-order motions); need not be on the cone.
    signs : (n,) float
        Assigned sign per variable: +1 valley, −1 mountain, 0 free of sign.
    tol : float
        Largest ``|q_v|`` and ``|J(0) a|`` (with ``|a| = 1``) accepted.
    sign_tol : float
        A component below ``-sign_tol`` (times its assigned sign) is against it.
    max_iterations, max_rounds : int
        Gauss–Newton iterations per active-set round; rounds.
    scale : (n,) float, optional
        Column weights (the metric of least-norm steps; 1 by default).
    worst : int
        How many vertices to name in :attr:`ConeDirection.worst_vertices`.

    Returns
    -------
    ConeDirection
        Not finding one is an answer (``success`` False, a message saying why).

    Notes
    -----
    Gauss–Newton ``a <- (a - S (K S)⁺ G(a)) / |·|`` with ``G = [J(0) a; q(a)]``,
    ``K = dG/da`` (rows ``u_k`` in the plane, ``H_v a`` normal) and ``S`` the column
    weights, zero for creases held flat. After convergence, creases against their sign are
    held flat and the iteration restarts from the current direction.
    """
    n = L.n_variables
    H = second_order_forms(L)
    S = np.ones(n) if scale is None else np.array(scale, dtype=np.float64)
    held = np.zeros(n, dtype=bool)
    a = np.array(start, dtype=np.float64)
    total, log, ln = 0, [], None
    q = np.zeros(L.vertices.size)
    per_vertex = np.zeros(L.vertices.size)

    def result(success: bool, message: str) -> ConeDirection:
        top = np.argsort(-per_vertex)[:worst]
        verts = tuple(int(L.vertices[k]) for k in top if per_vertex[k] > tol)
        return ConeDirection(a / max(float(np.linalg.norm(a)), 1e-300), success,
                             L.free_edges[held], float(np.abs(q).max(initial=0.0)), verts,
                             total, message, tuple(log))

    for rnd in range(max_rounds):
        a = np.where(held, 0.0, a)
        na = float(np.linalg.norm(a))
        if not na > 0.0:
            return result(False, "every crease that could fold from this direction had "
                          "to be held flat (no first-order motion left)")
        a /= na
        converged = False
        for _ in range(max_iterations):
            g, K, q = _system(L, H, a)
            per_vertex = np.abs(g).reshape(-1, 3).max(axis=1)
            err = float(per_vertex.max(initial=0.0))
            log.append({"round": rnd, "residual": err, "held": int(held.sum())})
            if err <= tol:
                converged = True
                break
            # the step is kept orthogonal to a (row aᵀ, right-hand side 0): its
            # radial part only rescales a, and where the conditions outnumber the
            # first-order motions the radial step a/2 would be the exact solution
            w = S * ~held
            Ks = K.copy()
            Ks.data *= w[Ks.indices]
            Ks = sp.vstack([Ks, sp.csr_matrix((w * a)[None, :])], format="csr")
            ln = least_norm(Ks, previous=ln, tolerances=_TOLERANCES)
            a = a - w * ln.step(np.append(g, 0.0))
            total += 1
            na = float(np.linalg.norm(a))
            if not (np.isfinite(na) and na > 1e-8):
                q = np.zeros(L.vertices.size) if not np.isfinite(na) else q
                return result(False, "the Gauss-Newton iteration collapsed to no motion "
                              "(the second-order conditions admit none near this "
                              "direction)")
            a /= na
        if not converged:
            return result(False, f"the second-order conditions were not met after "
                          f"{max_iterations} Gauss-Newton iterations (max |q_v| = "
                          f"{float(np.abs(q).max(initial=0.0)):.2g}, max |J(0) a| = "
                          f"{float(np.abs(g).max(initial=0.0)):.2g})")
        against = (signs * a < -sign_tol) & ~held
        if not against.any():
            # creases the branch leaves flat (held, or a zero component: a simple fold
            # of a straight line leaves the other creases of its vertices flat)
            flat = held | (np.abs(a) <= sign_tol)
            n_held = int(held.sum())
            held = flat
            a = np.where(held, 0.0, a)
            return result(True, f"on the second-order cone (max |q_v| = "
                          f"{float(np.abs(q).max(initial=0.0)):.2g}) with every sign kept; "
                          f"{n_held} crease(s) held flat, {int(flat.sum()) - n_held} more flat")
        held |= against
    return result(False, f"no sign-keeping direction after {max_rounds} active-set rounds")


def singular_cone_directions(L: Linkage, rho: FloatArray, inward: FloatArray,
                             drive: FloatArray, *, rank_rtol: float = 1e-9,
                             h: float = 1e-4, starts: int = 24, qtol: float = 1e-7,
                             seed: int = 0, max_motions: int = 40
                             ) -> tuple[list[tuple[float, FloatArray]], str]:
    """Directions out of a singular *folded* state on its second-order cone (dense; small
    linkages).

    The flat state is not the only bifurcation: a design whose tucks are folded closed
    (creases at exactly ±180°) has a Jacobian with dependent rows and first-order
    motions that are no motions (hex tiling at scale 1: 288 rows, 282 creases, 19
    dependent rows, 13 first-order motions). As at the flat state, a tangent ``a`` of a
    real motion satisfies ``J a = 0`` and, for every left null vector ``y`` of ``J``,
    ``yᵀ D²r[a, a] = 0`` (the second-order term must lie in ``range J`` for a curve
    ``rho + s a + s² b / 2`` to close). Here ``a = N c`` over a basis ``N`` of the
    first-order motions (dense SVD), the forms ``Nᵀ D²r N`` along ``y`` by central
    differences of the loop closures (polarisation, step ``h``), and ``c`` by SLSQP:
    minimise ``Σ_y q_y(c)²`` on ``|c| = 1`` with ``inward · a >= 0`` (creases at the
    fold limit may only open), from the projected drive and ``starts - 1`` pseudo-random
    starts.

    Parameters
    ----------
    L : Linkage
    rho : (E,) float
        The state (its loops closed).
    inward : (n,) float
        Per variable: the sign a crease at the fold limit must move with (0 elsewhere).
    drive : (n,) float
        The drive (target − rho over the variables); directions are ranked by their cosine
        with it and only those with a positive one are returned.
    rank_rtol, h, starts, qtol, seed
        Singular values below ``rank_rtol`` of the largest count as zero; difference
        step (radians); SLSQP starts; ``max |q_y| <= qtol`` (``|a| = 1``) accepted; seed.
    max_motions : int
        More first-order motions than this: no search (the forms cost ``2 d²``
        residual evaluations and SLSQP works on ``d`` unknowns), an empty answer that
        says so.

    Returns
    -------
    directions : list of (cosine, (n,) unit direction)
        Best cosine first (may be empty).
    message : str
        What was found (or why none).
    """
    from scipy.optimize import minimize

    free = L.free_edges
    if L.n_constraints == 0 or L.n_variables == 0:
        return [], "no loop closures or no variables"
    _, C, _ = L.evaluate(rho)
    J = C.toarray()
    U, s, Vt = np.linalg.svd(J)
    r = int(np.count_nonzero(s > rank_rtol * s[0])) if s.size else 0
    Y, N = U[:, r:], Vt[r:].T
    if N.shape[1] == 0:
        return [], "no first-order motion"
    if Y.shape[1] == 0:
        return [], "the Jacobian has full row rank: not a singular state"
    d = N.shape[1]
    if d > max_motions:
        return [], (f"{d} first-order motions: more than the {max_motions} whose "
                    "second-order forms are worth forming here")

    def r_at(x: FloatArray) -> FloatArray:
        out = np.array(rho, dtype=np.float64)
        out[free] += x
        return L.residual(out)

    forms = np.zeros((Y.shape[1], d, d))
    for i in range(d):
        for j in range(i, d):
            a, b = N[:, i], N[:, j]
            v = (r_at(h * (a + b)) + r_at(-h * (a + b)) - r_at(h * (a - b))
                 - r_at(-h * (a - b))) / (4.0 * h * h)
            forms[:, i, j] = forms[:, j, i] = Y.T @ v
    at = inward != 0

    def objective(c: FloatArray) -> float:
        q = np.einsum("yij,i,j->y", forms, c, c)
        return float(q @ q)

    cons = [{"type": "eq", "fun": lambda c: float(c @ c) - 1.0}]
    if at.any():
        cons.append({"type": "ineq", "fun": lambda c: (inward * (N @ c))[at]})
    rng = np.random.default_rng(seed)
    c_starts = [N.T @ drive] + [rng.standard_normal(d) for _ in range(starts - 1)]
    dn = float(np.linalg.norm(drive))
    found: list[tuple[float, FloatArray]] = []
    best_q = np.inf
    for c0 in c_starts:
        n0 = float(np.linalg.norm(c0))
        if not n0 > 0.0:
            continue
        res = minimize(objective, c0 / n0, constraints=cons, method="SLSQP",
                       options={"maxiter": 300, "ftol": 1e-20})
        c = res.x / max(float(np.linalg.norm(res.x)), 1e-300)
        q = float(np.sqrt(objective(c)))
        best_q = min(best_q, q)
        a = N @ c
        a /= float(np.linalg.norm(a))
        if q > qtol or (at.any() and float((inward * a)[at].min()) < -1e-9):
            continue
        cos = float(a @ drive) / dn if dn > 0 else 0.0
        if cos > 0.0:
            found.append((cos, a))
    found.sort(key=lambda t: -t[0])
    msg = (f"{Y.shape[1]} dependent rows, {d} first-order motions; {len(found)} of "
           f"{len(c_starts)} starts on the second-order cone leading nearer the target "
           f"(smallest max |q| {best_q:.2g})")
    return found, msg
