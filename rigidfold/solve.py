"""Solve for a valid origami surface close to the target (METHOD.md §3; Tachi 2013, §3).

:func:`solve` turns the shrunk initial tessellation into a developable, locally
non-intersecting folded form within its fold-angle limits, fitted to the target surface:

1. **Newton to feasibility.** The residual vector ``g(X)`` stacks the constraint families
   of :mod:`rigidfold.constraints`: developability at every interior vertex (eq. 1), join
   edges held flat, the active fold limits (eqs. 3–4), the active vertex-adjacent
   penalties (eqs. 5–7), the active boundary runs (eq. 2), separation of globally
   penetrating facet pairs, and optional pins. Each step is the least-norm Newton step
   ``X <- X - alpha C+ g`` (eq. 8), ``C = dg/dX`` sparse, solved through a sparse Cholesky
   factorisation of ``C C^T`` (:mod:`rigidfold.linalg`), with a backtracking line search
   on ``|g|`` so that it converges from the shrunk state.
2. **Fitting** (eqs. 9–10). The fitness is the quadratic form
   ``d = 1/2 sum_v (x_v - t_v)^T [(1 - w) n_v n_v^T + w I] (x_v - t_v)`` over the surface
   vertices with targets ``t_v`` (our reading of eq. 9: the literal normal term is
   signed and unbounded below; this form has the same first-order behaviour near the
   target and a gradient that vanishes there). Its descent direction is projected onto
   the null space of ``C``, ``dX = (I - C+ C) dX0``, reusing the factorisation; each
   projected step is followed by Newton corrections. Fitting stops when ``d`` stops
   improving.
3. **Verification.** Constraints are re-checked on the result, including an exact
   triangle–triangle penetration test over all facet pairs (:mod:`rigidfold.intersect`);
   a result with a violated constraint or a penetrating pair is not "converged".

Active sets (a decision): a fold limit, vertex-adjacent penalty, boundary run or
separation that becomes active stays active for the rest of the solve. This settles
the active set monotonically (no chattering at the bounds) at the price of holding such
creases exactly at their limits.

Not converging is an answer, not an exception: :class:`SolveResult` says where.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from . import constraints as cons
from . import geometry
from .errors import InputError
from .pattern import Pattern

__all__ = ["Status", "SolveOptions", "SolveResult", "solve", "fitness"]

FloatArray = NDArray[np.float64]


class Status(enum.Enum):
    """How a solve ended."""

    CONVERGED = "converged"
    NOT_CONVERGED = "not converged"          # stalled: residual stopped decreasing
    ITERATION_LIMIT = "iteration limit"
    TIME_LIMIT = "time limit"
    INVALID = "invalid"                      # constraints met but the result intersects


@dataclass(frozen=True)
class SolveOptions:
    """Parameters and tolerances of :func:`solve` (all in radians / the pattern's unit).

    Attributes
    ----------
    fold_limit : float
        rho_lim: valleys in [0, rho_lim], mountains in [-rho_lim, 0]; pi for paper,
        pi - delta for metal sheets.
    fit_weight : float
        w in [0, 1] of the fitness (0: move only along the surface normal is free;
        1: distance in every direction counts).
    tol : float
        Max |residual| of every family at convergence (rad, or the family's unit).
    max_iterations : int
        Cap on Newton iterations over the whole solve (feasibility + corrections).
    max_fit_rounds : int
        Cap on fitting rounds.
    max_seconds : float
        Wall-time cap.
    fold_margin : float
        Creases within this of a limit are activated (rad).
    developable_within : float
        Vertex-adjacent validity is judged only at vertices this close to developable.
    separation : float
        Separation restored between penetrating facets, relative to the mean edge length.
    check_intersections : bool
        Run the exact global penetration check (and separate penetrating pairs).
    fit : bool
        Run the fitting phase.
    fit_tol : float
        Fitting stops when its step is below ``fit_tol`` times the mean edge length.
    fit_rtol : float
        ... or when a round improves the fitness by less than this fraction (the round
        is then not kept).
    fit_step : float
        Largest vertex move of one fitting round, relative to the mean edge length.
    activation_tol : float
        Inequality constraints are (re)judged only when every active residual is below
        this.
    """

    fold_limit: float = np.pi
    fit_weight: float = 0.5
    tol: float = 1e-10
    max_iterations: int = 300
    max_fit_rounds: int = 30
    max_seconds: float = 600.0
    fit_tol: float = 1e-8
    fit_step: float = 0.25
    activation_tol: float = 1e-3
    fit_rtol: float = 1e-3
    fold_margin: float = 1e-4
    developable_within: float = 0.05
    separation: float = 1e-3
    check_intersections: bool = True
    fit: bool = True

    def __post_init__(self) -> None:
        if not (0.0 < self.fold_limit <= np.pi):
            raise InputError(f"the fold limit must lie in (0°, 180°], got "
                             f"{np.degrees(self.fold_limit):.6g}°")
        if not (0.0 <= self.fit_weight <= 1.0):
            raise InputError(f"the fit weight must lie in [0, 1], got {self.fit_weight}")
        if self.max_iterations < 1 or self.max_seconds <= 0:
            raise InputError("iteration and time caps must be positive")


@dataclass(frozen=True, eq=False)
class SolveResult:
    """Outcome of :func:`solve` (scipy ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    pattern : Pattern
        The solved folded form (same topology as the input).
    x : (N, 3) float
        Its coordinates.
    success : bool
        ``status is Status.CONVERGED``.
    status : Status
    message : str
        What happened and, when it failed, where on the mesh.
    nit : int
        Newton iterations.
    history : list of dict
        Per iteration: phase, max |residual| per family, |g|, step length, fitness, active
        set sizes, time.
    violations : list of dict
        Constraints still violated at the end: family, items (indices), values.
    intersections : dict
        Result of the exact penetration check: counts by adjacency, the pairs.
    fitness : float
        Final value of the fitness d.
    hausdorff : float
        Hausdorff distance between the surface vertices and their targets.
    """

    pattern: Pattern
    x: FloatArray
    success: bool
    status: Status
    message: str
    nit: int
    history: list[dict[str, Any]]
    violations: list[dict[str, Any]]
    intersections: dict[str, Any]
    fitness: float
    hausdorff: float
    options: SolveOptions = field(default_factory=SolveOptions)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready summary (lossless for everything but the pattern itself)."""
        return {
            "status": self.status.value, "success": self.success, "message": self.message,
            "iterations": self.nit, "fitness": self.fitness,
            "hausdorff_to_target": self.hausdorff,
            "unit": self.pattern.meta.get("unit", "mm"),
            "options": {k: (float(v) if isinstance(v, (float, np.floating)) else v)
                        for k, v in self.options.__dict__.items()},
            "history": self.history, "violations": self.violations,
            "intersections": self.intersections,
        }


# ---------------------------------------------------------------------- fitness
def target_normals(pattern: Pattern) -> FloatArray:
    """Unit normals at the targets: area-weighted normals of the surface facets evaluated
    at the target positions (the target surface's own normals); zero where no target."""
    T = np.where(np.isnan(pattern.vertices_target), 0.0, pattern.vertices_target)
    surf = pattern.faces_vertices[pattern.faces_role == "surface"]
    if surf.size == 0:
        return np.zeros_like(T)
    c = np.cross(T[surf[:, 1]] - T[surf[:, 0]], T[surf[:, 2]] - T[surf[:, 0]])
    acc = np.zeros_like(T)
    for k in range(3):
        np.add.at(acc, surf[:, k], c)
    n = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.where(n > 0, acc / np.where(n > 0, n, 1), 0.0)


def fitness(pattern: Pattern, X: FloatArray, w: float, normals: FloatArray | None = None
            ) -> tuple[float, FloatArray]:
    """Fitness ``d`` (eq. 9, quadratic form) and its gradient (N, 3)."""
    return _Fitness(pattern, w, normals)(X)


class _Fitness:
    """:func:`fitness` of one pattern, with what does not depend on ``X`` worked out
    once (the solver evaluates it at every iteration)."""

    def __init__(self, pattern: Pattern, w: float, normals: FloatArray | None = None
                 ) -> None:
        self.has = ~np.isnan(pattern.vertices_target).any(axis=1)
        self.n = target_normals(pattern) if normals is None else normals
        self.targets = np.nan_to_num(pattern.vertices_target)
        self.w = w

    def __call__(self, X: FloatArray) -> tuple[float, FloatArray]:
        w, n = self.w, self.n
        r = np.where(self.has[:, None], X - self.targets, 0.0)
        rn = np.einsum("ij,ij->i", r, n)
        grad = (1 - w) * rn[:, None] * n + w * r
        d = 0.5 * float(np.einsum("ij,ij->", r, grad))
        return d, grad


def fit_metric_sqrt(pattern: Pattern, normals: FloatArray, w: float, mu: float = 1e-3,
                    free: float = 1e-2) -> sp.csr_matrix:
    """``S = H^{-1/2}``, block-diagonal (3N, 3N): the metric of the fitting step.

    ``H`` is the fitness Hessian ``(1 - w) n n^T + w I`` at vertices with a target, plus
    ``mu I`` so that it is definite for ``w = 0``, and ``free * I`` at vertices without one
    (a small proximal weight: they move as the constraints require, nearly for free). The step
    ``-S P S grad`` with ``P`` the null-space projector of ``C S`` solves the quadratic
    model ``min 1/2 dx^T H dx + grad^T dx`` subject to ``C dx = 0`` exactly, so fitting
    converges like Newton's method instead of like gradient descent.
    """
    N = pattern.n_vertices
    has = ~np.isnan(pattern.vertices_target).any(axis=1)
    nn = np.einsum("ij,ik->ijk", normals, normals)
    eye = np.broadcast_to(np.eye(3), (N, 3, 3))
    a = 1.0 / np.sqrt(1.0 + mu)      # along the normal: eigenvalue (1 - w) + w + mu
    b = 1.0 / np.sqrt(w + mu)        # tangential: eigenvalue w + mu
    blocks = np.where(has[:, None, None], a * nn + b * (eye - nn), eye / np.sqrt(free))
    rows = (3 * np.arange(N)[:, None, None] + np.arange(3)[None, :, None]).repeat(3, axis=2)
    cols = (3 * np.arange(N)[:, None, None] + np.arange(3)[None, None, :]).repeat(3, axis=1)
    return sp.coo_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())),
                         shape=(3 * N, 3 * N)).tocsr()


def hausdorff_to_target(pattern: Pattern, X: FloatArray) -> float:
    """Hausdorff distance between the solved surface vertices and their target positions
    (both point sets; for corresponding points it is bounded by the largest distance)."""
    has = ~np.isnan(pattern.vertices_target).any(axis=1)
    if not has.any():
        return 0.0
    from scipy.spatial import cKDTree

    A, B = X[has], pattern.vertices_target[has]
    # every point's nearest neighbour in the other set is no further than its own
    # partner, so the search may stop beyond the largest partner distance (the same
    # nearest distances, found sooner; trees built for speed: the same distances too)
    far = float(np.sqrt(np.square(A - B).sum(axis=1)).max())
    if np.isfinite(far):
        kw = {"distance_upper_bound": far * (1.0 + 1e-6) + 1e-300}
        d1 = cKDTree(B, balanced_tree=False, compact_nodes=False).query(A, **kw)[0].max()
        d2 = cKDTree(A, balanced_tree=False, compact_nodes=False).query(B, **kw)[0].max()
        if np.isfinite(d1) and np.isfinite(d2):
            return float(max(d1, d2))
    d1 = cKDTree(B).query(A)[0].max()
    d2 = cKDTree(A).query(B)[0].max()
    return float(max(d1, d2))


# ---------------------------------------------------------------------- the solver
@dataclass
class _Active:
    """Cumulative active sets (see the module docstring)."""

    fold: NDArray = field(default_factory=lambda: np.zeros(0, np.int64))
    foldlines: NDArray = field(default_factory=lambda: np.zeros(0, np.int64))
    runs: NDArray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    separations: NDArray = field(default_factory=lambda: np.zeros((0, 4), np.int64))

    def sizes(self) -> dict[str, int]:
        return {"fold_limit": int(self.fold.size), "vertex_adjacent": int(self.foldlines.size),
                "boundary": int(self.runs.shape[0]), "separation": int(self.separations.shape[0])}


class _System:
    """Evaluates the stacked residual and Jacobian for a given active set.

    The fast path (issue 18): the developability Jacobian, the biggest family, is filled
    into a sparsity pattern worked out once (:class:`constraints.DevelopabilityAssembly`),
    the last evaluations are remembered (the solver evaluates the same state at the end of
    one phase and the start of the next, and at the start of every fitting round), the
    developability Jacobian is assembled only when a step needs it (not at the state a
    phase ends on), and the activation tests and the verification share the fold angles,
    angle sums, sector angles and unit spokes they all need, taken from the assembly's
    own angles at that state (:meth:`shared`).
    ``reference=True`` keeps the original assembly (COO per evaluation, no cache): the
    slow path the tests compare the fast one against.
    """

    _CACHE = 2

    def __init__(self, pattern: Pattern, opts: SolveOptions, pins: tuple | None,
                 reference: bool = False) -> None:
        self.p = pattern
        self.opts = opts
        self.fans = cons.derived_fans(pattern)
        self.joins = np.flatnonzero((pattern.edges_assignment == "J") &
                                    (pattern.edges_faces[:, 1] >= 0))
        self.pins = pins
        self.L = float(pattern.edge_lengths.mean())
        self.reference = reference
        self.dev = None if reference else cons.DevelopabilityAssembly(pattern)
        self._cache: list[tuple] = []
        self._shared: tuple | None = None
        #: seconds spent per part (residuals, Jacobian assembly, activation tests ...),
        #: for the benchmark's breakdown
        self.seconds: dict[str, float] = {}

    def _tick(self, name: str, t0: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def families(self, X: FloatArray, act: _Active, equalities: bool = True,
                 developability_jacobian: bool = True) -> list[cons.Residual]:
        """The residual families at ``X``; with ``developability_jacobian`` off (fast
        path only) the developability family comes without its Jacobian (``None``)."""
        p, o = self.p, self.opts
        fam = []
        if equalities:
            if self.dev is None:
                fam.append(cons.developability(p, X))
            elif developability_jacobian:
                fam.append(self.dev(X))
            else:
                fam.append(cons.Residual("developability", self.dev.vertices,
                                         self.dev.values(X), None))
            if self.joins.size:
                fam.append(cons.flat_joins(p, X, self.joins))
        if act.fold.size:
            fam.append(cons.fold_limit(p, X, act.fold, o.fold_limit))
        if act.foldlines.size:
            fam.append(cons.vertex_adjacent(p, X, self.fans, act.foldlines))
        if act.runs.shape[0]:
            fam.append(cons.boundary_turning(p, X, act.runs))
        if act.separations.shape[0]:
            fam.append(cons.separation(p, X, act.separations, o.separation * self.L))
        if self.pins is not None:
            fam.append(cons.pinned(p, X, *self.pins))
        return fam

    @staticmethod
    def _key(act: _Active) -> tuple:
        return tuple((a.shape, a.tobytes()) for a in (act.fold, act.foldlines, act.runs,
                                                      act.separations))

    def evaluate(self, X: FloatArray, act: _Active, jacobian: bool = True
                 ) -> tuple[FloatArray, sp.csr_matrix | None, list]:
        """Stacked residual ``g``, Jacobian ``C`` and the families at ``X``. With
        ``jacobian`` off the fast path may return ``C = None`` (the developability
        Jacobian not assembled yet: a state that turns out converged never needs it);
        ``g`` and the families' values are the same either way."""
        t0 = time.perf_counter()
        key = None
        if not self.reference:
            key = self._key(act)
            for n, (Xc, kc, out) in enumerate(self._cache):
                if kc == key and np.array_equal(Xc, X):
                    if out[1] is None and jacobian:
                        out = self._with_jacobian(X, out)
                        self._cache[n] = (Xc, kc, out)
                    self._tick("jacobian", t0)
                    return out
        fam = self.families(X, act, developability_jacobian=jacobian or self.reference)
        g = np.concatenate([f.values for f in fam])
        out = self._stack(g, fam)
        if key is not None:
            self._cache = [(X.copy(), key, out)] + self._cache[:self._CACHE - 1]
        self._tick("jacobian", t0)
        return out

    @staticmethod
    def _stack(g: FloatArray, fam: list) -> tuple[FloatArray, sp.csr_matrix | None, list]:
        if fam[0].jacobian is None:
            return g, None, fam
        C = fam[0].jacobian if len(fam) == 1 else \
            sp.vstack([f.jacobian for f in fam], format="csr")
        return g, C, fam

    def _with_jacobian(self, X: FloatArray, out: tuple) -> tuple:
        """``out`` (from ``evaluate(jacobian=False)`` at ``X``) with the developability
        Jacobian assembled: the same values, the other families as they were."""
        g, _, fam = out
        return self._stack(g, [self.dev(X)] + list(fam[1:]))

    def shared(self, X: FloatArray) -> dict[str, FloatArray]:
        """What the activation tests and the verification all need at ``X`` (fast path):
        fold angles (all edges), angle sums (all vertices), sector angles (all faces) and
        the developability residual, computed once per state from the developability
        assembly's angles and normals (bitwise what :mod:`geometry` computes)."""
        last = self._shared
        if last is not None and np.array_equal(last[0], X):
            return last[1]
        p = self.p
        theta = self.dev.sector_angles(X)
        out = {"fold_angles": cons.fold_angles_from_normals(p, X, self.dev.face_normals(X)),
               "angle_sums": np.bincount(p.faces_vertices.ravel(), weights=theta.ravel(),
                                         minlength=p.n_vertices),
               "sector_angles": theta,
               "developability": self.dev.values(X)}
        self._shared = (np.array(X, dtype=np.float64, copy=True), out)
        return out

    def residual(self, X: FloatArray, act: _Active) -> FloatArray:
        """The stacked residual alone (line search): the two big families without their
        Jacobians, the small active families as they are."""
        t0 = time.perf_counter()
        p = self.p
        parts = [cons.developability_values(p, X) if self.dev is None else
                 self.dev.values(X)]
        if self.joins.size:
            parts.append(cons.fold_angles_of(p, X, self.joins))
        parts += [f.values for f in self.families(X, act, equalities=False)]
        out = np.concatenate(parts)
        self._tick("residual", t0)
        return out

    def update_active(self, X: FloatArray, act: _Active) -> bool:
        """Add newly violated items to the active sets; True if anything was added."""
        t0 = time.perf_counter()
        try:
            return self._update_active(X, act)
        finally:
            self._tick("activation", t0)

    def _update_active(self, X: FloatArray, act: _Active) -> bool:
        p, o = self.p, self.opts
        grew = False
        shared: dict[str, Any] = {}
        theta = None
        if not self.reference:  # one evaluation of what every test needs
            geo = self.shared(X)
            shared["fold_angles"] = geo["fold_angles"]
            shared["angle_sums"] = geo["angle_sums"]
            theta = geo["sector_angles"]
        fold = cons.active_fold_limit(p, X, o.fold_limit, o.fold_margin,
                                      fold_angles=shared.get("fold_angles"))
        new = np.setdiff1d(fold, act.fold)
        if new.size:
            act.fold = np.union1d(act.fold, new)
            grew = True
        bad, _ = cons.active_foldlines(p, X, self.fans,
                                       developable_within=o.developable_within, **shared)
        if bad.size:
            bad = self.confirmed_foldlines(X, bad)
        new = np.setdiff1d(bad, act.foldlines)
        if new.size:
            act.foldlines = np.union1d(act.foldlines, new)
            grew = True
        if p.boundary_loops:
            runs = cons.active_boundary_runs(p, X, margin=-o.tol, sector_angles=theta)
            if runs.size:
                have = {tuple(r) for r in act.runs.tolist()}
                add = [r for r in runs.tolist() if tuple(r) not in have]
                if add:
                    act.runs = np.vstack([act.runs, np.array(add, np.int64)])
                    grew = True
        return grew

    def confirmed_foldlines(self, X: FloatArray, pairs: NDArray) -> NDArray:
        """The flagged (vertex, foldline) pairs whose foldline's facets really penetrate a
        facet at that vertex (exact test). The derived-fan test alone also flags valid
        configurations (measured on solved digon tessellations: up to 115 flagged pairs
        where the exact test found no penetration), so it only proposes and the exact
        test decides.

        Only the facet pairs that can confirm a flag are classified: two facets of the
        flagged vertex's star that share just that vertex (the fast path; the reference
        path runs the whole sheet's broad phase and keeps the same pairs, since the
        classification of a pair does not depend on the other pairs tested)."""
        from . import intersect

        p = self.p
        F = p.faces_vertices
        t0 = time.perf_counter()
        if self.reference:
            c = intersect.find_intersections(X, F, include_adjacent=True)
            pen = c.pairs[(c.kind == intersect.ContactKind.PENETRATING) & (c.shared == 1)]
        else:
            pen = _star_penetrations(X, F, p.vertex_rings,
                                     np.unique(self.fans.pairs_vertex[pairs]))
        self._tick("exact intersections", t0)
        if pen.size == 0:
            return pairs[:0]
        shared_v = np.array([np.intersect1d(F[a], F[b])[0] for a, b in pen], dtype=np.int64)
        hits = set()
        for (a, b), v in zip(pen.tolist(), shared_v.tolist()):
            hits.add((v, a))
            hits.add((v, b))
        ef = p.edges_faces[self.fans.pairs_edge[pairs]]
        vv = self.fans.pairs_vertex[pairs]
        keep = [k for k, (v, f0, f1) in enumerate(zip(vv.tolist(), ef[:, 0].tolist(),
                                                      ef[:, 1].tolist()))
                if (v, f0) in hits or (v, f1) in hits]
        return pairs[np.array(keep, dtype=np.int64)] if keep else pairs[:0]


def _star_penetrations(X: FloatArray, F: NDArray, rings: tuple[NDArray, NDArray],
                       vertices: NDArray) -> NDArray:
    """Penetrating pairs of facets that share exactly one vertex, that vertex among
    ``vertices``: the pairs :func:`intersect.find_intersections` reports with
    ``shared == 1`` at those vertices, found without the whole sheet's broad phase (two
    facets sharing a vertex always overlap in the broad phase, so it would keep them)."""
    from . import intersect

    ptr, ring = rings
    deg = ptr[vertices + 1] - ptr[vertices]
    if vertices.size == 0:
        return np.zeros((0, 2), np.int64)
    # all facet pairs within each star
    faces = ring[np.concatenate([np.arange(ptr[v], ptr[v + 1]) for v in vertices])] // 3
    start = np.cumsum(deg) - deg
    a_idx, b_idx = [], []
    for k in range(vertices.size):  # per flagged vertex (few): its d (d - 1) / 2 pairs
        i, j = np.triu_indices(int(deg[k]), 1)
        a_idx.append(start[k] + i)
        b_idx.append(start[k] + j)
    fa = faces[np.concatenate(a_idx)]
    fb = faces[np.concatenate(b_idx)]
    pairs = np.unique(np.stack([np.minimum(fa, fb), np.maximum(fa, fb)], 1), axis=0)
    pairs = pairs[intersect.shared_vertex_counts(F, pairs) == 1]
    if pairs.size == 0:
        return pairs
    c = intersect.classify_pairs(X, F, pairs)
    return c.pairs[(c.kind == intersect.ContactKind.PENETRATING) & (c.shared == 1)]


def _max_by_family(fam: list[cons.Residual]) -> dict[str, float]:
    out: dict[str, float] = {}
    for f in fam:
        v = float(np.abs(f.values).max()) if f.size else 0.0
        out[f.name] = max(out.get(f.name, 0.0), v)
    return out


def solve(pattern: Pattern, options: SolveOptions | None = None, *,
          pins: tuple[NDArray, NDArray] | None = None,
          reference: FloatArray | None = None,
          progress: Callable[[dict[str, Any]], None] | None = None) -> SolveResult:
    """Solve ``pattern`` (an initial estimate) for a valid folded form near its targets.

    Parameters
    ----------
    pattern : Pattern
        Typically :func:`rigidfold.tessellate.tessellate`'s output; its
        ``vertices_target`` drive the fitting.
    options : SolveOptions
    pins : (vertices, positions), optional
        Vertices held at given positions.
    reference : (N, 3) float, optional
        A state of the same sheet free of global penetration, whose sides decide which
        way penetrating facets are separated (default: the input coordinates — the
        generator's initial estimate hangs every tuck behind the surface).
    progress : callable, optional
        Called with each iteration's history record.

    Returns
    -------
    SolveResult
    """
    from . import linalg

    with linalg.single_threaded_numpy_blas():  # numpy's BLAS threads fight CHOLMOD's
        return _solve(pattern, options or SolveOptions(), pins, progress,
                      pattern.vertices_coords if reference is None
                      else np.asarray(reference, dtype=np.float64))


def _solve(pattern: Pattern, o: SolveOptions, pins, progress, reference, *,
           reference_path: bool = False, system: _System | None = None) -> SolveResult:
    """The solver. ``reference_path`` runs the original (slow) assembly and checks, which
    the tests compare the fast path against; ``system`` lets the benchmark read the
    per-part timings of the :class:`_System` it passes."""
    from . import intersect, linalg

    t0 = time.perf_counter()
    sysm = system if system is not None else _System(pattern, o, pins, reference_path)
    exact: list = []  # the latest exact test: (X, contacts)

    def contacts_at(Xq: FloatArray):
        """The exact penetration test of the whole sheet at ``Xq``; the fast path reuses
        the previous one when ``Xq`` has not changed (separation's last round and the
        verification test the same state)."""
        if not reference_path and exact and np.array_equal(exact[0][0], Xq):
            return exact[0][1]
        t1 = time.perf_counter()
        c = intersect.find_intersections(Xq, pattern.faces_vertices, include_adjacent=True)
        sysm._tick("exact intersections", t1)
        exact[:] = [(Xq.copy(), c)]
        return c
    act = _Active()
    X = np.array(pattern.vertices_coords, dtype=np.float64)
    normals = target_normals(pattern)
    fit = _Fitness(pattern, o.fit_weight, normals)
    history: list[dict[str, Any]] = []
    nit = 0
    status: Status | None = None
    capped: Status | None = None   # a cap (time, iterations) hit anywhere: the outcome
    step_seconds = 0.0             # cost of the latest Newton iteration
    fit_rounds = 0
    factor = None
    linear_status = None

    def log(phase: str, fam, step: float, alpha: float) -> dict[str, Any]:
        rec = {"iteration": nit, "phase": phase,
               "residual": _max_by_family(fam),
               "norm": float(np.sqrt(sum(float(f.values @ f.values) for f in fam))),
               "step": step, "alpha": alpha,
               "fitness": fit(X)[0],
               "active": act.sizes(), "linear": linear_status,
               "seconds": time.perf_counter() - t0}
        history.append(rec)
        if progress is not None:
            progress(rec)
        return rec

    def out_of_budget() -> Status | None:
        """The cap this solve has reached, if any. Time counts the next iteration too
        (as long as the latest one): an iteration that would end past ``max_seconds`` is
        not started."""
        nonlocal capped
        if nit >= o.max_iterations:
            capped = capped or Status.ITERATION_LIMIT
            return Status.ITERATION_LIMIT
        if time.perf_counter() - t0 + step_seconds > o.max_seconds:
            capped = capped or Status.TIME_LIMIT
            return Status.TIME_LIMIT
        return None

    def newton(phase: str, max_steps: int, inequalities: bool = True) -> bool:
        """Newton iterations with the active set growing; True when feasible.

        With ``inequalities`` off only the equality families (developability, joins,
        pins, and what is already active) are solved: the first phase does that, so that
        inequality constraints are judged on a nearly developable sheet rather than on
        the wild intermediate states of the first steps from the shrunk estimate.
        """
        nonlocal X, nit, status, factor, linear_status, step_seconds
        stall = 0
        for _ in range(max_steps):
            t_step = time.perf_counter()
            # the Jacobian waits until a step needs it (C may be None until then)
            g, C, fam = sysm.evaluate(X, act, jacobian=False)
            gmax = float(np.abs(g).max()) if g.size else 0.0
            # inequalities are judged only on nearly feasible states: the intermediate
            # states of a long step would activate constraints that hold at the solution
            judged = inequalities and gmax < o.activation_tol
            grew = judged and sysm.update_active(X, act)
            if grew:
                g, C, fam = sysm.evaluate(X, act, jacobian=False)
                gmax = float(np.abs(g).max()) if g.size else 0.0
            if gmax < o.tol:
                # converged for this active set, and nothing new is violated at X
                if not inequalities or (judged and not grew):
                    log(phase, fam, 0.0, 0.0)
                    return True
                if not sysm.update_active(X, act):
                    log(phase, fam, 0.0, 0.0)
                    return True
                continue
            budget = out_of_budget()
            if budget is not None:
                status = budget
                log(phase, fam, 0.0, 0.0)
                return False
            if C is None:
                g, C, fam = sysm.evaluate(X, act)
            factor = linalg.least_norm(C, previous=factor)
            lin = factor.solve(g)
            linear_status = lin.status.name
            dx = lin.x.reshape(X.shape)  # an INACCURATE step is still tried: the line
            # search rejects it if it does not reduce |g|, and the history records it
            phi0 = float(g @ g)
            alpha = 1.0
            while True:
                Xn = X - alpha * dx
                gn = sysm.residual(Xn, act)
                if np.all(np.isfinite(gn)) and float(gn @ gn) < (1 - 1e-4 * alpha) * phi0:
                    break
                alpha *= 0.5
                if alpha < 1.0 / 1024:
                    break
            nit += 1
            step_seconds = time.perf_counter() - t_step
            if alpha < 1.0 / 1024:
                stall += 1
                log(phase, fam, 0.0, 0.0)
                if stall >= 3:
                    status = Status.NOT_CONVERGED
                    return False
                continue
            X = Xn
            log(phase, fam, float(alpha * np.linalg.norm(dx)), alpha)
        status = out_of_budget() or Status.NOT_CONVERGED
        return False

    def separate(rounds: int = 8) -> bool:
        """Find penetrating facet pairs exactly; separate them; repeat until none."""
        for _ in range(rounds):
            c = contacts_at(X)
            pen = c.pairs[(c.kind == intersect.ContactKind.PENETRATING) & (c.shared < 2)]
            if pen.size == 0:
                return True
            items = cons.separation_items(X, pattern.faces_vertices, pen, reference)
            have = {tuple(r) for r in act.separations.tolist()}
            add = np.array([r for r in items.tolist() if tuple(r) not in have], np.int64)
            if add.size == 0:
                return True  # nothing new to ask for; verification reports what remains
            act.separations = np.vstack([act.separations, add.reshape(-1, 4)])
            if not newton("separate", 60):
                return False
        return True

    feasible = newton("developability", o.max_iterations, inequalities=False) and \
        newton("newton", o.max_iterations)
    if feasible and o.fit:
        S = fit_metric_sqrt(pattern, normals, o.fit_weight)
        fit_factor = None
        d_prev = fit(X)[0]
        for _ in range(o.max_fit_rounds):
            if out_of_budget() is not None:
                break               # the cap ends the fitting: the outcome says so
            g, C, fam = sysm.evaluate(X, act)
            _, grad = fit(X)
            # Newton step of the fitness inside the tangent space of the constraints,
            # in the metric of its Hessian: dX = -S P_{CS} S grad (see fit_metric_sqrt)
            fit_factor = linalg.least_norm((C @ S).tocsr(), previous=fit_factor)
            dX = -(S @ fit_factor.project(S @ grad.ravel())).reshape(X.shape)
            biggest = float(np.linalg.norm(dX, axis=1).max())
            if biggest < o.fit_tol * sysm.L:
                break  # stationary: the fitness cannot improve to first order
            if biggest > o.fit_step * sysm.L:  # trust region: stay near the constraints
                dX *= o.fit_step * sysm.L / biggest
            X_before = X.copy()
            act_before = replace(act)
            accepted = False
            for eta in (1.0, 0.5, 0.25):
                X = X_before + eta * dX
                act = replace(act_before)  # what a failed attempt activated goes too
                if newton("fit", 50):
                    d = fit(X)[0]
                    # a round must improve the fitness by a relative fit_rtol to count:
                    # "the fitness stops improving" ends the fitting, and the round that
                    # would not count is not kept (so re-solving a result changes nothing)
                    if d < d_prev * (1.0 - o.fit_rtol):
                        accepted = True
                        break
                status = None  # a failed attempt is not the outcome: X_before is kept
                if capped is not None:
                    break      # ... but the cap it hit is (recorded in ``capped``)
            if not accepted:
                X = X_before
                act = act_before
                break
            d_prev = d
            fit_rounds += 1
        # make sure the kept state is feasible (a rejected round restores a feasible one)
        feasible = newton("final", 20)
    if feasible and o.check_intersections:
        feasible = separate()

    # verification on the result
    t1 = time.perf_counter()
    violations, intersections = verify(pattern, X, o, sysm.fans,
                                       contacts=None if not o.check_intersections
                                       else contacts_at(X),
                                       shared=None if reference_path else sysm.shared(X))
    sysm._tick("verification", t1)
    result_pattern = pattern.with_coords(X)
    if status is None or feasible:
        status = Status.CONVERGED if not violations and not intersections["penetrating"] \
            else Status.INVALID
    valid = not violations and not intersections["penetrating"]
    if capped is not None and status in (Status.CONVERGED, Status.INVALID):
        # a cap hit while fitting or separating leaves a state that may be feasible
        # but is not the solve's answer: the outcome is the cap, never "converged"
        status = capped
    message = _message(status, violations, intersections, pattern, X)
    if capped is not None and valid:
        what = (f"{o.max_seconds:g} s" if capped is Status.TIME_LIMIT
                else f"{o.max_iterations} iterations")
        message = (f"{capped.value}: the cap of {what} was reached"
                   + (f" while fitting, after {fit_rounds} fitting round(s) kept"
                      if o.fit and feasible else "")
                   + "; the state kept is developable, within fold limits, with no "
                     "intersecting facets, but the solve did not finish (raise the cap "
                     "for its answer)")
    return SolveResult(result_pattern, X, status is Status.CONVERGED, status, message, nit,
                       history, violations, intersections,
                       fit(X)[0],
                       hausdorff_to_target(pattern, X), o)


def verify(pattern: Pattern, X: FloatArray, o: SolveOptions, fans=None, contacts=None,
           shared: dict[str, FloatArray] | None = None
           ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Re-check every constraint on ``X`` independently of the solver's active sets.

    ``contacts``: :func:`intersect.find_intersections` of ``(X, faces)`` when the caller
    has just run it on this very state. ``shared``: the fold angles, sector angles and
    developability residual at ``X`` (``_System.shared``, bitwise what this function
    would compute) when the caller has them."""
    v: list[dict[str, Any]] = []
    shared = shared or {}
    dev_values = shared["developability"] if "developability" in shared else \
        cons.developability_values(pattern, X)
    bad = np.flatnonzero(np.abs(dev_values) > max(o.tol, 1e-10) * 10)
    if bad.size:
        v.append({"family": "developability",
                  "items": pattern.interior_vertices[bad].tolist(),
                  "values": dev_values[bad].tolist()})
    rho_all = shared["fold_angles"] if "fold_angles" in shared else \
        geometry.fold_angles(X, pattern.faces_vertices, pattern.edges_vertices,
                             pattern.edges_faces)
    rho = cons.cropped_fold_angles(pattern, X, rho_all)
    a = pattern.edges_assignment
    slack = 1e-7
    out = np.flatnonzero(((a == "V") & ((rho < -slack) | (rho > o.fold_limit + slack))) |
                         ((a == "M") & ((rho > slack) | (rho < -o.fold_limit - slack))))
    if out.size:
        v.append({"family": "fold_limit", "items": out.tolist(),
                  "values": np.degrees(rho[out]).tolist(), "unit": "deg"})
    joins = np.flatnonzero((a == "J") & (pattern.edges_faces[:, 1] >= 0))
    if joins.size:
        jr = rho_all[joins]
        jb = np.abs(jr) > 1e-7
        if jb.any():
            v.append({"family": "flat_joins", "items": joins[jb].tolist(),
                      "values": jr[jb].tolist()})
    if pattern.boundary_loops:
        runs = cons.active_boundary_runs(pattern, X, margin=-1e-7,
                                         sector_angles=shared.get("sector_angles"))
        if runs.size:
            v.append({"family": "boundary", "items": runs.tolist()})
    inter: dict[str, Any] = {"checked": False, "penetrating": 0}
    if o.check_intersections:
        inter = intersection_summary(pattern, X, contacts)
    return v, inter


def intersection_summary(pattern: Pattern, X: FloatArray, contacts=None) -> dict[str, Any]:
    """Exact penetration check over all facet pairs, summarised for solve.json
    (``contacts``: that check's result at ``X`` when the caller has it)."""
    from . import intersect

    c = contacts if contacts is not None else \
        intersect.find_intersections(X, pattern.faces_vertices, include_adjacent=True)
    pen = c.kind == intersect.ContactKind.PENETRATING
    shared = c.shared[pen]
    return {
        "checked": True,
        "penetrating": int(pen.sum()),
        "edge_adjacent": int((shared == 2).sum()),
        "vertex_adjacent": int((shared == 1).sum()),
        "non_adjacent": int((shared == 0).sum()),
        "pairs": c.pairs[pen][:200].tolist(),
    }


def _message(status: Status, violations, intersections, pattern: Pattern, X) -> str:
    """One sentence on the outcome; on failure, where on the mesh it failed: per violated
    family, how many items, the worst one's position, and how many lie near the boundary
    (the paper's Fig. 15: strongly curved surfaces at small scales fail at the boundary)."""
    if status is Status.CONVERGED:
        return "converged: developable, within fold limits, no intersecting facets"
    where = []
    boundary = np.concatenate(pattern.boundary_loops) if pattern.boundary_loops else \
        np.zeros(0, np.int64)
    L = float(pattern.edge_lengths.mean())
    if boundary.size:
        from scipy.spatial import cKDTree

        tree = cKDTree(X[boundary])
    for v in violations:
        items = np.asarray(v.get("items", []))
        if items.size == 0:
            continue
        verts = _item_vertices(pattern, v["family"], items)
        if verts.size == 0:
            continue
        vals = np.abs(np.asarray(v.get("values", np.ones(len(items)))), dtype=float)
        worst = int(np.argmax(vals)) if vals.size == len(items) else 0
        wv = _item_vertices(pattern, v["family"], items[worst:worst + 1])
        c = X[wv].mean(axis=0)
        text = (f"{len(items)} {v['family']} violation(s), worst around "
                f"({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g})")
        if boundary.size:
            near = tree.query(X[verts])[0] <= 2 * L
            text += f", {near.mean():.0%} within two edge lengths of the boundary"
        where.append(text)
    if intersections.get("penetrating"):
        pairs = np.asarray(intersections.get("pairs", []), dtype=np.int64).reshape(-1, 2)
        c = X[pattern.faces_vertices[pairs.ravel()]].reshape(-1, 3).mean(axis=0) \
            if pairs.size else np.zeros(3)
        where.append(f"{intersections['penetrating']} penetrating facet pair(s) "
                     f"({intersections['non_adjacent']} non-adjacent, "
                     f"{intersections['vertex_adjacent']} vertex-adjacent) around "
                     f"({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g})")
    hint = ""
    if status is Status.TIME_LIMIT:
        # the cap stopped it, not the design: the way on is a longer solve
        hint = "; the time cap stopped the solve: raise --max-seconds"
    elif status is Status.ITERATION_LIMIT:
        hint = "; the iteration cap stopped the solve: raise --max-iterations"
    elif status is not Status.CONVERGED:
        hint = "; " + _scale_hint(pattern.meta.get("generator", {}).get("scale")) + \
            ", a smaller surface curvature, or cut the surface where it fails"
    return f"{status.value}: " + ("; ".join(where) if where else "residual did not reach "
                                  "the tolerance") + hint


def _scale_hint(scale: Any) -> str:
    """Which way to move ``--scale`` after a failure, as measured on the bundled surfaces
    (default parameters unless given): at scale 1, dome and quad-saddle fail and 0.95
    converges (saddle, bell, wavy and the tilings converge from 0.6 to 1); bell:c=2
    fails at 0.15, 0.2 and 0.3 and converges at 0.5. Near 1 the tucks have no room left
    (smaller helps); at small scales a strongly curved surface asks too much of each
    small tuck (larger helps)."""
    try:
        s = float(scale)
    except (TypeError, ValueError):
        return "try another --scale (smaller near 1, larger below about 0.4)"
    if s >= 0.6:
        return f"try a smaller --scale than {s:g} (e.g. {max(0.05, round(s - 0.1, 2)):g})"
    if s <= 0.4:
        return f"try a larger --scale than {s:g} (e.g. {min(1.0, round(s + 0.3, 2)):g})"
    return f"try another --scale than {s:g} (smaller near 1, larger below about 0.4)"


def _item_vertices(pattern: Pattern, family: str, items: NDArray) -> NDArray:
    if family in ("developability",):
        return items.astype(np.int64).ravel()
    if family in ("fold_limit", "flat_joins"):
        return pattern.edges_vertices[items.astype(np.int64)].ravel()
    if family == "boundary" and pattern.boundary_loops:
        loop = pattern.boundary_loops[0]
        return loop[np.asarray(items)[:, 0] % loop.size]
    return np.zeros(0, np.int64)
