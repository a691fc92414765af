"""Least-norm Newton steps and null-space projection through one factorisation of C Cᵀ.

The solver (METHOD.md §3) needs, for the stacked constraint Jacobian ``C`` (m × n,
m < n, sparse, possibly rank-deficient), the minimum-norm step ``dx = C⁺ g`` and the
projection of fitting directions onto the null space, ``(I − C⁺ C) v`` (eqs. 9–10). Both
go through the normal equations of the second kind, ``C⁺ g = Cᵀ (C Cᵀ)⁻¹ g``: one sparse
Cholesky (or LU) factorisation of ``M = C Cᵀ + λ I`` per Jacobian serves both.

>>> import numpy as np, scipy.sparse as sp
>>> C = sp.csr_matrix(np.array([[1.0, 0.0, 1.0], [0.0, 2.0, 0.0]]))
>>> ln = least_norm(C)
>>> dx = ln.step(np.array([2.0, 2.0]))
>>> np.allclose(dx, [1.0, 1.0, 1.0]), ln.last.status.name
(True, 'CONSISTENT')
>>> np.allclose(C @ ln.project(np.array([1.0, 5.0, -1.0])), 0.0)
True

Use :func:`least_norm` once per Jacobian, passing the previous result as ``previous`` so
that the symbolic analysis (fill-reducing ordering, elimination tree, supernodes) is
redone only when the sparsity pattern of ``C`` changes (detected by hashing its
``indptr``/``indices``; an active-set change that adds or drops rows changes it).

Backends, chosen by measurement
-------------------------------
Developability Jacobians of tessellated saddles, ``python -m benchmarks bench_linalg``
(2 cores, Debian 12 with its SuiteSparse 5.12 and OpenBLAS 0.3.21, numpy's BLAS pinned to
one thread; best of 2–3; the machine was shared, so the 100k numbers carry about ±25 %).
Sizes are pattern vertices (``saddle:n=9, 29, 91``; the pattern has about 2 vertices per
input face) and rows m of C (3N columns). "factor" is one numeric factorisation with the
analysis reused (SuperLU and cholespy include their ordering: it cannot be separated);
"solve" one pair of triangular solves; "step" a complete :meth:`LeastNorm.solve` (two
solves — one refinement round — the products with C and Cᵀ, the checks); "project" a
complete :meth:`LeastNorm.project`. All backends agreed to 2e-15 relative.

==================  ========  ========  ========  ========  ========  =========  ========
backend, size       analyse   factor    solve     step      project   fac/anal   step/fac
==================  ========  ========  ========  ========  ========  =========  ========
cholmod     1k      1.2 ms    1.5 ms    0.04 ms   0.23 ms   0.20 ms   1.3        0.15
cholmod    10k      10 ms     36 ms     0.9 ms    2.9 ms    2.9 ms    3.6        0.08
cholmod   100k      0.11 s    0.60 s    24 ms     69 ms     65 ms     5.3        0.11
superlu     1k      —         4.0 ms    0.06 ms   0.28 ms   0.25 ms   —          0.07
superlu    10k      —         81 ms     1.4 ms    3.9 ms    3.8 ms    —          0.05
superlu   100k      —         2.2 s     41 ms     0.10 s    97 ms     —          0.04
cholespy    1k      —         4.7 ms    0.03 ms   0.20 ms   0.17 ms   —          0.04
cholespy   10k      —         0.11 s    1.0 ms    3.1 ms    3.0 ms    —          0.03
cholespy  100k      —         2.8 s     26 ms     75 ms     78 ms     —          0.03
==================  ========  ========  ========  ========  ========  =========  ========

Other measurements behind the decisions (100k unless said): CHOLMOD supernodal on
Debian's *reference* BLAS 2.2 s per factorisation, simplicial 3.5 s; on OpenBLAS with one
thread 1.2 s, two threads 0.47–0.60 s. METIS / nested-dissection orderings: factor 0.45 s
but analysis 0.7 s (AMD 0.05 s). Forming ``C Cᵀ`` in scipy: 0.13 s. LSMR from zero on the
10k system: 2.5k iterations and 1.0 s to reach a 5e-13 residual (30× one CHOLMOD
factorisation plus step), 1e-10 after 2000 iterations, 1e-5 after 500.

Decisions
---------
- ``"cholmod"`` (scikit-sparse < 0.5 on Debian's SuiteSparse 5.12) is the default when it
  imports. It factors ``C Cᵀ + λ I`` straight from ``C`` (``cholesky_AAt``; forming
  ``C Cᵀ`` in scipy costs more than CHOLMOD's own product) with the AMD ordering and
  CHOLMOD's supernodal/simplicial choice. The supernodal factor lives on BLAS: with
  Debian's reference BLAS the 100k factorisation took 2.2 s, with Debian's OpenBLAS
  (``libopenblas0-pthread``, which takes over ``libblas.so.3``) 0.47 s on 2 threads and
  1.2 s on one. The Makefile installs both Debian packages when it can. METIS/nested
  dissection orderings saved < 10 % of the factorisation at 100k but cost 0.7 s of
  analysis, so AMD it is.
- ``"superlu"`` (``scipy.sparse.linalg.splu`` in symmetric mode, MMD on Aᵀ + A, no
  pivoting — the matrix is positive definite) is the always-available fallback. Its
  ordering cannot be separated from its factorisation in scipy: reusing a permutation
  obtained from one run and factoring the permuted matrix with the natural ordering
  measured 1.80 s against 1.94 s at 100k and was *slower* at 10k (75 vs 67 ms, the
  permutation copy), so it recomputes the ordering each time and reports no analysis.
- ``"cholespy"`` works (it ships CHOLMOD with a reference BLAS in its wheel) but cannot
  reuse an analysis and was slower than SuperLU at every size, so it is never chosen by
  ``"auto"`` and is not a dependency; it is kept as an independent cross-check.
- CHOLMOD's factor kind (``mode``): ``"auto"`` (CHOLMOD's own supernodal/simplicial
  choice) everywhere except the fold path, which asks for the simplicial factor
  (:data:`PATH_MODE`: its loop Jacobians have small fronts, and the supernodal factor's
  BLAS threads wait on a shared machine's other processes).
- A *tall* ``C`` (more rows than columns: loop closures with rigid panels, the
  regulariser's fold-angle system) is better solved through ``CᵀC + λI``, the normal
  equations of the first kind: :class:`NormalEquations` (:func:`least_norm_columns`
  for least-norm steps and projections, :func:`least_squares` for least-squares solves).

Regularisation and rank deficiency
----------------------------------
``λ = regularization · mean(diag C Cᵀ)`` (default ``1e-12``; ``1`` stands in for the mean
when ``C`` is all zero). A failed factorisation (not positive definite, or a pivot ≤ 0)
is retried with ``λ × escalation`` up to ``max_regularization``. Pivots below
``rank_rtol`` relative to their diagonal entry, or below ``100 λ``, count as dependent
rows: :attr:`LeastNorm.rank_deficiency` (``None`` for cholespy, which hides its pivots).

Every solve gets one round of iterative refinement (``min_refinements``), more while the
residual is above tolerance: it turns the ``λ/σ`` bias of the regularisation into
``(λ/σ)²`` for two solves instead of one (``step/fac`` above includes it).

When ``g`` is *not* consistent (redundant rows whose values disagree, a zero row with a
non-zero value), ``M⁻¹ g`` carries a component ``g₀/λ`` along null(Cᵀ), 1e12 times
``g₀``; ``Cᵀ`` annihilates it in exact arithmetic, but the rounding of the product leaves
an error of about ``ε ‖C‖ ‖g₀‖ / λ`` in ``dx``. Measured on duplicated rows with
disagreeing values (random 30×80 and the saddle's Jacobian): 7e-7 to 3e-5 relative error
against the exact least-squares step. The residual checks catch it (status INACCURATE),
and the cure ("deflation") uses the exact identity ``g − C Cᵀ y = λ y`` for
``y = M⁻¹ g``: the filter ``F: g ← g − λ M⁻¹ g`` removes the null(Cᵀ) content of ``g`` by
a factor of about ``ε ‖M‖ / λ`` (1e-4) per round while scaling the range part only by
``σ/(σ + λ)``, and it never forms the inaccurate product. Two or three rounds leave
``ĝ = F^k g``; the range bias they left is put back (``ĝ += F^k (g − ĝ)``, second order
in ``kλ/σ``), and ``C⁺ ĝ = C⁺ g`` is the minimum-norm least-squares step: 2e-15 to 5e-15
relative error on the same cases, 3e-14 on the 100k saddle with 100 duplicated rows. That
path costs about ten solves (0.4 s at 100k, 0.7 of a factorisation; a consistent step
costs 0.07 s). The outcome is *returned* (:class:`LeastNormSolution`: status, residual,
normal-equation residual); if neither the consistency test nor the least-squares test
passes, LSMR from zero on ``C`` is tried and the better of the two returned with its
honest status.

Directions in which ``C`` is nearly but not exactly singular (singular values below about
``sqrt(λ)``, i.e. 1e-6 of a typical row norm) are damped as by Tikhonov rather than
inverted: the step there is not the (huge) exact pseudo-inverse step, those pivots count
in ``rank_deficiency``, and a right-hand side with weight on them comes back as
LEAST_SQUARES rather than CONSISTENT.

Threads
-------
This module uses no iterative method on its normal path, but the thread count still
matters: numpy's and scipy's bundled OpenBLAS copies keep their worker threads spinning
after any BLAS call, and on 2 cores they fight CHOLMOD's (system OpenBLAS) threads. One
large ``np.dot`` before a 10k factorisation made it 0.13–0.15 s instead of 0.033 s. Run
the solver inside :func:`single_threaded_numpy_blas` (CHOLMOD keeps its 2 threads, which
are worth 2× at 100k); the module itself computes its norms without BLAS. LSMR on the 10k
system ran 10 % faster with numpy's BLAS on one thread than on two.

Notes for the solver
--------------------
- Rows added or removed by an active-set change alter the pattern: the next
  ``least_norm(C, previous=prev)`` re-analyses (``analysis_reused`` is False) and costs
  ``analyse + factor``; with only values changed it costs ``factor`` alone. Changing the
  values of ``C`` without changing its pattern (an explicit zero stays an entry) keeps
  the analysis.
- A :class:`LeastNorm` is a value: reusing it never modifies it (the numeric factor is
  always a new object; the symbolic analysis is shared read-only; ``C`` is copied).
- :meth:`LeastNorm.step` returns only ``dx``; check ``ln.last.status`` (or call
  :meth:`LeastNorm.solve`) to know whether ``g`` was consistent.
"""

from __future__ import annotations

import contextlib
import enum
import functools
import hashlib
import logging
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterator, NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .errors import InputError, RigidfoldError

__all__ = [
    "BACKENDS",
    "available_backends",
    "LeastNormTolerances",
    "LeastNormStatus",
    "LeastNormSolution",
    "LeastNorm",
    "least_norm",
    "NormalEquations",
    "NonFiniteMatrixError",
    "LeastSquares",
    "least_squares",
    "ColumnLeastNorm",
    "least_norm_columns",
    "single_threaded_numpy_blas",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

#: Every backend this module knows, fastest first (by the measurements above).
BACKENDS: tuple[str, ...] = ("cholmod", "superlu", "cholespy")
#: The backends ``"auto"`` may pick, in order of preference.
_AUTO_ORDER: tuple[str, ...] = ("cholmod", "superlu")
MODES: tuple[str, ...] = ("auto", "simplicial", "supernodal")
#: CHOLMOD's factor kind for the fold path's factorisations (rigidfold.motion): the
#: simplicial one, which needs no BLAS. CHOLMOD's "auto" picks the supernodal factor
#: for the row form at 1k faces and the column form at 50k, which runs on the system
#: BLAS with 2 threads and, on a 2-core machine that other processes share, waits on
#: them. Interleaved medians on the benchmark's Miura Jacobians at a load of 4.5-5:
#: row form 1323 rows 1.5 ms simplicial against 7.6 ms supernodal, 14 700 rows 116 ms
#: against 357 ms (best 69 against 49 ms: with idle cores supernodal is faster there);
#: column form 9940 columns 9.5 against 18 ms ("auto" is simplicial there already),
#: 49 612 columns 173 against 476 ms. Other callers keep "auto" (the design solver's
#: developability Jacobians at 100k have dense fronts: see the module notes).
PATH_MODE = "simplicial"


# ============================================================================ options
@dataclass(frozen=True)
class LeastNormTolerances:
    """Numerical knobs of :func:`least_norm` (all dimensionless).

    Attributes
    ----------
    escalation : float
        Factor by which λ grows after a failed factorisation.
    max_regularization : float
        Largest relative λ tried before giving up (``RigidfoldError``).
    btol, atol : float
        Consistency test (LSQR's first rule): ``‖C dx − g‖ ≤ btol ‖g‖ + atol ‖C‖ ‖dx‖``.
    lstsq_tol : float
        Least-squares test: ``‖Cᵀ (C dx − g)‖ ≤ lstsq_tol ‖C‖ (‖C‖ ‖dx‖ + ‖g‖)``
        (the normal equations' normwise residual).
    min_refinements, max_refinements : int
        Rounds of iterative refinement of every solve: at least ``min_refinements`` (one
        round turns the ``λ/σ`` bias of the regularisation into ``(λ/σ)²``), more while
        the consistency test fails.
    max_deflations : int
        Rounds of ``g ← g − λ M⁻¹ g`` for an inconsistent right-hand side.
    rank_rtol : float
        A pivot below ``rank_rtol`` times its diagonal entry (or below ``100 λ``) counts as
        a dependent row.
    fallback : bool
        Try LSMR from zero when neither test passes.
    lsmr_maxiter : int
        Iteration cap of that fallback.
    """

    escalation: float = 100.0
    max_regularization: float = 1e-4
    btol: float = 1e-10
    atol: float = 1e-10
    lstsq_tol: float = 1e-10
    min_refinements: int = 1
    max_refinements: int = 3
    max_deflations: int = 4
    rank_rtol: float = 1e-8
    fallback: bool = True
    lsmr_maxiter: int = 5000


DEFAULT_TOLERANCES = LeastNormTolerances()


class LeastNormStatus(enum.Enum):
    """How a returned step relates to ``C dx = g``."""

    #: ``C dx = g`` to tolerance; ``dx`` is the minimum-norm solution.
    CONSISTENT = 0
    #: ``g`` has a component outside range(C) (redundant rows that disagree): ``dx`` is the
    #: minimum-norm least-squares solution, ``C dx`` the projection of ``g`` on range(C).
    LEAST_SQUARES = 1
    #: Neither test passed, even after the fallback: do not trust ``dx``.
    INACCURATE = 2


@dataclass(frozen=True, eq=False)
class LeastNormSolution:
    """One least-norm solve.

    Attributes
    ----------
    x : (n,) float
        The step ``C⁺ g``.
    status : LeastNormStatus
    residual : float
        ``‖C x − g‖ / ‖g‖`` (0 for ``g = 0``).
    normal_residual : float
        ``‖Cᵀ (C x − g)‖ / (‖C‖ (‖C‖ ‖x‖ + ‖g‖))``, the least-squares optimality.
    inconsistency : float
        ``‖g − ĝ‖ / ‖g‖`` where ĝ is the consistent right-hand side actually solved (0 when
        no deflation was needed).
    deflations, refinements : int
        Rounds of each correction used.
    method : str
        ``"direct"`` (the factorisation) or ``"lsmr"`` (the fallback).
    message : str
    """

    x: FloatArray
    status: LeastNormStatus
    residual: float
    normal_residual: float
    inconsistency: float
    deflations: int
    refinements: int
    method: str
    message: str

    @property
    def success(self) -> bool:
        return self.status is not LeastNormStatus.INACCURATE


# ============================================================================ backends
def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise InputError(f"mode must be one of {MODES}, got {mode!r}")


@functools.cache
def _backend_importable(name: str) -> bool:
    try:
        if name == "cholmod":
            import sksparse.cholmod  # noqa: F401
        elif name == "cholespy":
            import cholespy  # noqa: F401
    except ImportError:
        return False
    return True


def available_backends() -> tuple[str, ...]:
    """The installed backends, fastest first (``"superlu"`` is always there)."""
    return tuple(b for b in BACKENDS if _backend_importable(b))


def _resolve_backend(backend: str) -> str:
    if backend == "auto":
        return next((b for b in _AUTO_ORDER if _backend_importable(b)), "superlu")
    if backend not in BACKENDS:
        raise InputError(f"backend must be 'auto' or one of {BACKENDS}, got {backend!r}")
    if not _backend_importable(backend):
        extra = {"cholmod": 'pip install "scikit-sparse<0.5" (needs libsuitesparse-dev)',
                 "cholespy": "pip install cholespy"}[backend]
        raise InputError(f"backend {backend!r} is not installed: {extra}")
    return backend


class _Factorisation:
    """A numeric factor of ``C Cᵀ + λ I``: ``solve`` and, where known, the pivots.

    ``pivots[k]`` is the k-th pivot of the elimination and ``pivot_rows[k]`` the row of
    ``C`` it belongs to.
    """

    def __init__(self, solve: Callable[[FloatArray], FloatArray],
                 pivots: FloatArray | None, pivot_rows: NDArray | None) -> None:
        self.solve = solve
        self.pivots = pivots
        self.pivot_rows = pivot_rows


class _FactorisationFailed(Exception):
    """The matrix was not numerically positive definite at this λ."""


class _CholmodSymbolic(NamedTuple):
    """CHOLMOD's symbolic factor of ``C Cᵀ`` and how to build C's CSC from its CSR data
    (``csc.data = csr.data[to_csc]`` for this pattern)."""

    factor: Any
    to_csc: NDArray
    indices: NDArray
    indptr: NDArray


def _cholmod_analyse(C: sp.csr_matrix, mode: str = "auto") -> _CholmodSymbolic:
    from sksparse.cholmod import analyze_AAt

    index = sp.csr_matrix((np.arange(C.nnz, dtype=np.int64), C.indices, C.indptr),
                          shape=C.shape).tocsc()
    sym = _CholmodSymbolic(None, index.data, index.indices, index.indptr)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a silent type conversion would cost a copy
        factor = analyze_AAt(_cholmod_csc(sym, C), ordering_method="amd", mode=mode)
    return sym._replace(factor=factor)


def _cholmod_csc(sym: _CholmodSymbolic, C: sp.csr_matrix) -> sp.csc_matrix:
    return sp.csc_matrix((C.data[sym.to_csc], sym.indices, sym.indptr), shape=C.shape)


def _cholmod_factorise(sym: _CholmodSymbolic, C: sp.csr_matrix, lam: float
                       ) -> _Factorisation:
    from sksparse.cholmod import CholmodNotPositiveDefiniteError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # a new Factor from a copy of the symbolic one (1 ms at 100k): the analysis
            # stays pristine and earlier factorisations stay valid
            factor = sym.factor.cholesky_AAt(_cholmod_csc(sym, C), beta=lam)
    except CholmodNotPositiveDefiniteError as exc:
        raise _FactorisationFailed(str(exc)) from exc
    return _Factorisation(factor.solve_A, factor.D(), factor.P())


def _normal_matrix(C: sp.csr_matrix, lam: float) -> sp.csr_matrix:
    M = (C @ C.T).tocsr()
    M = (M + lam * sp.identity(C.shape[0], format="csr")).tocsr()
    M.sort_indices()
    return M


def _superlu_factorise(C: sp.csr_matrix, lam: float) -> _Factorisation:
    M = _normal_matrix(C, lam).tocsc()
    try:
        lu = spla.splu(M, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise _FactorisationFailed(str(exc)) from exc
    # Pr M Pc = L U, column i of M is column perm_c[i] of the factor
    return _Factorisation(lu.solve, lu.U.diagonal(), np.argsort(lu.perm_c))


def _cholespy_factorise(C: sp.csr_matrix, lam: float) -> _Factorisation:
    return _Factorisation(_cholespy_factorise_matrix(_normal_matrix(C, lam)), None, None)


def _cholespy_factorise_matrix(M: sp.csr_matrix) -> Callable[[FloatArray], FloatArray]:
    """cholespy's Cholesky factor of the formed matrix ``M`` (CSR, sorted): its solve."""
    from cholespy import CholeskySolverD, MatrixType

    m = M.shape[0]
    try:
        solver = CholeskySolverD(m, M.indptr.astype(np.int32), M.indices.astype(np.int32),
                                 np.ascontiguousarray(M.data), MatrixType.CSR)
    except (RuntimeError, ValueError) as exc:
        raise _FactorisationFailed(str(exc)) from exc

    def solve(b: FloatArray) -> FloatArray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    return solve


def _own_csr(C: sp.spmatrix | sp.sparray, regularization: float) -> sp.csr_matrix:
    """A read-only canonical CSR copy of ``C`` (ours: the factor must match it), its
    values finite, and ``regularization > 0`` (else an error saying which)."""
    C = sp.csr_matrix(C, dtype=np.float64, copy=True)
    if not C.has_canonical_format:
        C.sum_duplicates()                               # also sorts the indices
    for a in (C.data, C.indices, C.indptr):
        a.flags.writeable = False
    bad = _non_finite(C)
    if bad is not None:
        raise bad
    if not regularization > 0:
        raise InputError(f"regularization must be > 0, got {regularization}")
    return C


# ============================================================================ analysis
def _pattern_digest(C: sp.csr_matrix) -> bytes:
    """Hash of the shape and the canonical CSR pattern (``indptr``, sorted ``indices``)."""
    h = hashlib.blake2b(digest_size=16)
    h.update(repr((C.shape, C.indptr.dtype.str, C.indices.dtype.str)).encode())
    h.update(memoryview(np.ascontiguousarray(C.indptr)).cast("B"))
    h.update(memoryview(np.ascontiguousarray(C.indices)).cast("B"))
    return h.digest()


@dataclass(frozen=True, eq=False)
class _Analysis:
    """The symbolic analysis of one sparsity pattern of ``C`` for one backend."""

    backend: str
    digest: bytes
    symbolic: Any
    seconds: float
    mode: str = "auto"


def _analyse(backend: str, C: sp.csr_matrix, digest: bytes, mode: str = "auto"
             ) -> _Analysis:
    t0 = time.perf_counter()
    symbolic = _cholmod_analyse(C, mode) if backend == "cholmod" else None
    return _Analysis(backend, digest, symbolic, time.perf_counter() - t0, mode)


def _factorise(analysis: _Analysis, C: sp.csr_matrix, lam: float) -> _Factorisation:
    if analysis.backend == "cholmod":
        return _cholmod_factorise(analysis.symbolic, C, lam)
    if analysis.backend == "superlu":
        return _superlu_factorise(C, lam)
    return _cholespy_factorise(C, lam)


# ============================================================================ the object
class LeastNorm:
    """A factorisation of ``C Cᵀ + λ I`` with the least-norm step and the null-space
    projection on top. Build it with :func:`least_norm`.

    Attributes
    ----------
    C : (m, n) scipy.sparse.csr_matrix
        The Jacobian factored: a read-only canonical CSR copy.
    backend : str
        ``"cholmod"``, ``"superlu"`` or ``"cholespy"``.
    regularization : float
        The absolute λ used (after any escalation).
    regularization_relative : float
        λ over the mean diagonal of ``C Cᵀ``.
    escalations : int
        Failed factorisations before this one succeeded.
    rank_deficiency : int or None
        Number of pivots judged dependent (see the module notes); ``None`` when the backend
        does not expose its pivots.
    analysis_reused : bool
        True when the symbolic analysis came from ``previous`` (same pattern, same backend).
    analyse_seconds, factor_seconds : float
        Wall time of the symbolic analysis (0 when reused or not separable) and of the
        numeric factorisation (including failed attempts).
    norm_estimate : float
        An upper bound of ``‖C‖₂``: ``sqrt(max row sum of |C| |C|ᵀ)``.
    last : LeastNormSolution or None
        The outcome of the latest :meth:`step` (diagnostic; :meth:`solve` returns it).
    """

    def __init__(self, C: sp.csr_matrix, analysis: _Analysis, factorisation: _Factorisation,
                 *, lam: float, lam_relative: float, escalations: int, reused: bool,
                 factor_seconds: float, tolerances: LeastNormTolerances) -> None:
        self.C = C
        self._analysis = analysis
        self._factor = factorisation
        self.regularization = lam
        self.regularization_relative = lam_relative
        self.escalations = escalations
        self.analysis_reused = reused
        self.analyse_seconds = 0.0 if reused else analysis.seconds
        self.factor_seconds = factor_seconds
        self.tolerances = tolerances
        # Cᵀ built once (a CSC view of C's arrays): scipy's ``C.T`` re-validates a new
        # matrix at every product (16 s of a 78 s waterbomb path of 1500 steps)
        self._CT = C.T
        absC = abs(C)
        m = C.shape[0]
        self.norm_estimate = float(np.sqrt((absC @ (absC.T @ np.ones(m))).max())) if m else 0.0
        self.last: LeastNormSolution | None = None
        self.last_projection_residual: float | None = None

    # ---------------------------------------------------------------- properties
    @functools.cached_property
    def rank_deficiency(self) -> int | None:
        """Pivots judged dependent (see the class attributes); counted on first use, not
        per factorisation (the solver never asks, and the count costs a pass over C)."""
        return self._count_dependent()

    @property
    def backend(self) -> str:
        return self._analysis.backend

    @property
    def shape(self) -> tuple[int, int]:
        return self.C.shape

    @property
    def rank_deficient(self) -> bool | None:
        """True when some rows are numerically dependent (None: the backend cannot tell)."""
        return None if self.rank_deficiency is None else self.rank_deficiency > 0

    @property
    def last_residual(self) -> float | None:
        """``‖C dx − g‖ / ‖g‖`` of the latest :meth:`step`."""
        return None if self.last is None else self.last.residual

    def _count_dependent(self) -> int | None:
        f = self._factor
        if f.pivots is None:
            return None
        diag = _row_norms_squared(self.C)[f.pivot_rows] + self.regularization
        small = (f.pivots <= self.tolerances.rank_rtol * diag) | \
                (f.pivots <= 100.0 * self.regularization)
        return int(np.count_nonzero(small))

    def __repr__(self) -> str:
        m, n = self.shape
        return (f"LeastNorm({m}x{n}, backend={self.backend!r}, λ={self.regularization:.3g} "
                f"({self.regularization_relative:.0e} rel), rank_deficiency="
                f"{self.rank_deficiency}, factor {self.factor_seconds:.3g} s)")

    # ---------------------------------------------------------------- operations
    def _solve_M(self, b: FloatArray) -> FloatArray:
        return np.asarray(self._factor.solve(b), dtype=np.float64).reshape(-1)

    def _check(self, name: str, a: NDArray, size: int) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (size,):
            raise InputError(f"{name} must have shape ({size},), got {a.shape}")
        if not np.isfinite(a).all():
            raise InputError(f"{name} has {np.count_nonzero(~np.isfinite(a))} non-finite "
                             "entries")
        return a

    def _assess(self, g: FloatArray, gnorm: float, x: FloatArray, r: FloatArray
                ) -> tuple[LeastNormStatus, float, float]:
        """Status, relative residual and normal-equation residual of ``x`` (``r = g − C x``)."""
        t, nC = self.tolerances, self.norm_estimate
        rn, xn = _norm(r), _norm(x)
        denom = nC * (nC * xn + gnorm)
        normal = _norm(self._CT @ r) / denom if denom > 0 else 0.0
        if rn <= t.btol * gnorm + t.atol * nC * xn:
            status = LeastNormStatus.CONSISTENT
        elif normal <= t.lstsq_tol:
            status = LeastNormStatus.LEAST_SQUARES
        else:
            status = LeastNormStatus.INACCURATE
        return status, rn / gnorm, normal

    def _solve_consistent(self, b: FloatArray, y: FloatArray
                          ) -> tuple[FloatArray, FloatArray, int]:
        """``x = Cᵀ y`` (``y = M⁻¹ b``) refined on ``C x = b``; returns x, ``b − C x``, rounds."""
        t, nC = self.tolerances, self.norm_estimate
        bn = _norm(b)
        x = self._CT @ y
        r = b - self.C @ x
        k = 0
        while k < t.min_refinements or (
                k < t.max_refinements and _norm(r) > t.btol * bn + t.atol * nC * _norm(x)):
            x = x + self._CT @ self._solve_M(r)
            r = b - self.C @ x
            k += 1
        return x, r, k

    def _deflate(self, b: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, int]:
        """Rounds of ``b ← b − λ M⁻¹ b`` (= ``C Cᵀ M⁻¹ b`` exactly) until the null(Cᵀ) content
        of ``b`` is gone: ``‖λ y‖`` below ``btol ‖b‖``, or no longer falling fast (what is
        left is the ``λ/σ`` bias of the range part, which further rounds would only grow).
        Returns the filtered ``b``, ``M⁻¹ b`` and the number of rounds."""
        t, lam = self.tolerances, self.regularization
        k, previous = 0, np.inf
        while k < t.max_deflations:
            lam_y = lam * y
            size = _norm(lam_y)
            if size <= t.btol * _norm(b) or size > 1e-2 * previous:
                break
            b = b - lam_y
            y = self._solve_M(b)
            previous = size
            k += 1
        return b, y, k

    def solve(self, g: NDArray) -> LeastNormSolution:
        """The minimum-norm (least-squares) solution of ``C dx = g``, with its checks.

        Parameters
        ----------
        g : (m,) float
            Right-hand side (the constraint residuals, for a Newton step ``X ← X − dx``).

        Returns
        -------
        LeastNormSolution
            ``x`` (n,) and how much to trust it; see :class:`LeastNormStatus`.

        Notes
        -----
        1. ``y = M⁻¹ g``, ``dx = Cᵀ y``, iterative refinement on ``g``; done if consistent.
        2. Otherwise deflate (see the module notes): ``ĝ = F^k g`` with ``F = I − λ M⁻¹``,
           then correct the range bias this left, ``ĝ += F^k (g − ĝ)`` (the filter
           ``2F^k − F^{2k}`` is 1 − O((kλ/σ)²) on range(C)), then ``dx = Cᵀ M⁻¹ ĝ`` with
           refinement on ĝ; done if it passes the least-squares (or consistency) test.
        3. Otherwise LSMR on ``C`` from zero, and the better of the two.
        """
        m, n = self.shape
        g = self._check("g", g, m)
        gnorm = _norm(g)
        if gnorm == 0.0 or m == 0:
            sol = LeastNormSolution(np.zeros(n), LeastNormStatus.CONSISTENT, 0.0, 0.0, 0.0,
                                    0, 0, "direct", "g = 0" if m else "no constraints")
            self.last = sol
            return sol
        t = self.tolerances
        # 1. plain
        y = self._solve_M(g)
        x, r, nref = self._solve_consistent(g, y)
        status, res, normal = self._assess(g, gnorm, x, r)
        if status is LeastNormStatus.CONSISTENT:
            sol = LeastNormSolution(x, status, res, normal, 0.0, 0, nref, "direct",
                                    "C dx = g to tolerance")
            self.last = sol
            return sol
        # 2. deflate the null(Cᵀ) content of g, then undo the range bias of the filter
        gh, yh, ndefl = self._deflate(g, y)
        if ndefl:
            h = g - gh
            hb, _, _ = self._deflate(h, self._solve_M(h))
            gh = gh + hb
            yh = self._solve_M(gh)
        inconsistency = _norm(g - gh) / gnorm
        x2, _, nref2 = self._solve_consistent(gh, yh)
        status2, res2, normal2 = self._assess(g, gnorm, x2, g - self.C @ x2)
        best = (status2, res2, normal2, x2, nref2)
        if status2 is LeastNormStatus.INACCURATE and normal < normal2:
            best = (status, res, normal, x, nref)
        status, res, normal, x, nref = best
        if status is not LeastNormStatus.INACCURATE or not t.fallback:
            msg = {LeastNormStatus.CONSISTENT: "C dx = g to tolerance",
                   LeastNormStatus.LEAST_SQUARES:
                       f"g is inconsistent ({inconsistency:.2g} of it outside range(C)): "
                       "minimum-norm least-squares step",
                   LeastNormStatus.INACCURATE:
                       f"residual {res:.2g}, normal-equation residual {normal:.2g}: "
                       "inaccurate"}[status]
            sol = LeastNormSolution(x, status, res, normal, inconsistency, ndefl, nref,
                                    "direct", msg)
            self.last = sol
            return sol
        # 3. fallback
        log.warning("least-norm direct solve inaccurate (residual %.3g, normal %.3g); "
                    "trying LSMR", res, normal)
        x3 = spla.lsmr(self.C, g, atol=1e-14, btol=1e-14, maxiter=t.lsmr_maxiter)[0]
        status3, res3, normal3 = self._assess(g, gnorm, x3, g - self.C @ x3)
        if normal3 < normal:
            sol = LeastNormSolution(x3, status3, res3, normal3, inconsistency, ndefl, 0,
                                    "lsmr", f"LSMR fallback: {status3.name.lower()}, "
                                    f"residual {res3:.2g}, normal residual {normal3:.2g}")
        else:
            sol = LeastNormSolution(x, status, res, normal, inconsistency, ndefl, nref,
                                    "direct", f"inaccurate: residual {res:.2g}, normal "
                                    f"residual {normal:.2g} (LSMR did no better)")
        self.last = sol
        return sol

    def step(self, g: NDArray) -> FloatArray:
        """``dx = C⁺ g`` (n,); its checks are in :attr:`last` (see :meth:`solve`)."""
        return self.solve(g).x

    def project(self, v: NDArray) -> FloatArray:
        """Null-space projection ``v − Cᵀ M⁻¹ C v`` of ``v`` (n,), i.e. ``(I − C⁺C) v``.

        ``C v`` is consistent by construction, so no deflation is needed; refinement
        (``min_refinements`` rounds, more while ``‖C p‖ > btol ‖C‖ ‖v‖``) as for steps. ``‖C p‖ / (‖C‖ ‖v‖)`` is left
        in :attr:`last_projection_residual`.
        """
        m, n = self.shape
        v = self._check("v", v, n)
        vn = _norm(v)
        if m == 0 or vn == 0.0:
            self.last_projection_residual = 0.0
            return v.copy()
        p = v - self._CT @ self._solve_M(self.C @ v)
        scale = self.norm_estimate * vn
        cp = self.C @ p
        t = self.tolerances
        for k in range(t.max_refinements):
            if k >= t.min_refinements and _norm(cp) <= t.btol * scale:
                break
            p = p - self._CT @ self._solve_M(cp)
            cp = self.C @ p
        self.last_projection_residual = _norm(cp) / scale if scale else 0.0
        return p

    def project_block(self, V: NDArray) -> FloatArray:
        """:meth:`project` of every column of ``V`` (n, k) at once: one multi-column
        solve per round instead of k (the flat state's DOF count projects blocks of up to
        256 Gaussian vectors; at 10k faces that was 3 s one vector at a time). Refined
        as :meth:`project`, the rounds shared: they go on while any column's
        ``‖C p‖`` is above ``btol ‖C‖ ‖v‖``; :attr:`last_projection_residual` is the
        largest column's."""
        m, n = self.shape
        V = np.asarray(V, dtype=np.float64)
        if V.ndim != 2 or V.shape[0] != n:
            raise InputError(f"V must have shape ({n}, k), got {V.shape}")
        if not np.isfinite(V).all():
            raise InputError(f"V has {np.count_nonzero(~np.isfinite(V))} non-finite "
                             "entries")
        if m == 0 or V.shape[1] == 0:
            self.last_projection_residual = 0.0
            return V.copy()
        scale = self.norm_estimate * np.linalg.norm(V, axis=0)
        scale = np.where(scale > 0, scale, 1.0)

        def solve(B: FloatArray) -> FloatArray:
            return np.asarray(self._factor.solve(np.ascontiguousarray(B)),
                              dtype=np.float64).reshape(B.shape)
        P = V - self._CT @ solve(self.C @ V)
        CP = self.C @ P
        t = self.tolerances
        for k in range(t.max_refinements):
            if k >= t.min_refinements and \
                    (np.linalg.norm(CP, axis=0) <= t.btol * scale).all():
                break
            P = P - self._CT @ solve(CP)
            CP = self.C @ P
        self.last_projection_residual = float((np.linalg.norm(CP, axis=0) / scale).max())
        return P


def _norm(a: FloatArray) -> float:
    """Euclidean norm without BLAS (see :func:`single_threaded_numpy_blas`)."""
    return float(np.sqrt(np.square(a).sum()))


def _row_norms_squared(C: sp.csr_matrix) -> FloatArray:
    m = C.shape[0]
    rows = np.repeat(np.arange(m), np.diff(C.indptr))
    return np.bincount(rows, weights=C.data ** 2, minlength=m)


# ============================================================================ first kind
class NormalEquations:
    """Solves with a *tall* ``C`` (m × n, m ≥ n) through one factorisation of
    ``A = CᵀC + λI`` (n × n), the normal equations of the first kind, instead of
    ``C Cᵀ + λI`` (m × m): minimum-norm Newton steps and null-space projections (what
    :class:`LeastNorm` gives, :func:`least_norm_columns`) and least-squares solves
    (:func:`least_squares`). One class for both (they were two, ``ColumnLeastNorm`` and
    ``LeastSquares``, which factored the same matrix; both names remain aliases).

    Why the first kind for a tall ``C``: its ``C Cᵀ`` is singular (rank n < m), so every
    right-hand side of the second kind is inconsistent at rounding level and goes through
    deflation (about ten solves), and its factor is the larger one. The loop closures of
    a sheet with rigid panels are tall (3 rows per interior vertex, about 2 crease
    columns per vertex on a Miura sheet): at 10k faces (14 700 × 9 940) CHOLMOD's factor
    of ``CᵀC`` had 0.18 M entries against 0.90 M for ``C Cᵀ``; a factorisation cost
    6–11 ms against 50–60 ms, a solve 0.4 ms against 1.4–7 ms
    (benchmarks/bench_kinematics.py has the figures of one run). The regulariser's
    fold-angle system at 10k vertices (29 403 × 19 800): 0.064 s against 0.23 s, solved
    in 7 ms against 18 ms (a loaded machine; the ratios are what matter). A redundant row
    costs nothing: ``Cᵀ g`` is formed first, so there is no ``g₀/λ`` content to deflate.

    The operators are those of the second kind in exact arithmetic
    (``Cᵀ (C Cᵀ + λI)⁻¹ = (CᵀC + λI)⁻¹ Cᵀ``, ``I − Cᵀ (C Cᵀ + λI)⁻¹ C = λ (CᵀC + λI)⁻¹``);
    the price is the squared condition number: a solve with ``A`` (condition ``‖A‖/λ``
    ≥ 1e12 when ``C`` is rank-deficient) is backward stable, not accurate along null(C),
    where ``A`` is ``λ``. What each operation does about it:

    - :meth:`newton_step` — the minimum-norm step ``C⁺ g`` (up to the λ bias): one
      refinement round on ``A x = Cᵀ g``, then the filter ``x ← x − λ A⁻¹ x`` removes the
      null(C) content the solve left (measured 9e-5 relative on a 60 × 40 matrix of rank
      37 before it, 6e-8 after; 1e-7 to 1e-6 relative against the SVD pseudo-inverse,
      2e-10 against :class:`LeastNorm` on a 10k-face Miura). 4 solves.
    - :meth:`solve` — a least-squares solution ``min ‖C x − g‖``: rounds of refinement on
      the least-squares residual (``x ← x + A⁻¹ Cᵀ (g − C x)``, which also removes the λ
      bias), no filter: for a rank-deficient ``C`` the null(C) part of the rounding of
      ``Cᵀ g``, ``ε ‖C‖ ‖g‖``, is blown up by ``1/λ`` to about ``ε/λ`` (1e-4) of the
      solution (measured 7e-6 on a random 200 × 80 with one repeated column). Enough for
      Gauss–Newton steps (the regulariser's phase A), not for an exact minimum-norm
      answer. ``1 + refinements`` solves.
    - :meth:`project` — ``(I − C⁺C) v`` as the filter ``P = λ A⁻¹`` applied twice, each
      solve refined: range(Cᵀ) is scaled by ``(λ/(σ² + λ))²``, null(C) kept at its size
      (no cancellation). On a 10k-face Miura ``‖C p‖`` was 3.7e-10 after one pass and
      rounding level after two.

    ``A`` is never formed for CHOLMOD (``cholesky_AAt`` of ``Cᵀ``, whose CSC arrays are
    ``C``'s CSR arrays: nothing is copied or transposed); SuperLU and cholespy factor
    the formed matrix. The symbolic analysis of ``previous`` is reused when the sparsity
    pattern of ``C`` is the same.

    Attributes
    ----------
    C : (m, n) scipy.sparse.csr_matrix
        The matrix factored (a read-only canonical CSR copy).
    backend : str
    regularization : float
        The absolute λ used (after any escalation).
    regularization_relative : float
        λ over its reference scale: the mean diagonal of ``C Cᵀ`` for
        :func:`least_norm_columns` (the λ of :func:`least_norm`), of ``CᵀC`` for
        :func:`least_squares`.
    escalations : int
        Failed factorisations before this one succeeded.
    analysis_reused : bool
    factor_seconds : float
        Wall time of the numeric factorisation (including failed attempts).
    """

    def __init__(self, C: sp.csr_matrix, backend: str, symbolic: Any,
                 solve: Callable[[FloatArray], Any], *, lam: float, lam_relative: float,
                 escalations: int, reused: bool, factor_seconds: float,
                 mode: str = "auto") -> None:
        self.C = C
        self.mode = mode
        self._CT = C.T
        self.backend = backend
        self._symbolic = symbolic
        self._solve = solve
        self.regularization = lam
        self.regularization_relative = lam_relative
        self.escalations = escalations
        self.analysis_reused = reused
        self.factor_seconds = factor_seconds

    @property
    def shape(self) -> tuple[int, int]:
        return self.C.shape

    @property
    def normal(self) -> NormalEquations:
        """Itself (``LeastSquares.normal`` was the factorisation of ``CᵀC + λI``)."""
        return self

    def __repr__(self) -> str:
        m, n = self.shape
        return (f"NormalEquations({m}x{n}, backend={self.backend!r}, "
                f"λ={self.regularization:.3g}, factor {self.factor_seconds:.3g} s)")

    def _check(self, name: str, a: NDArray, size: int) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (size,):
            raise InputError(f"{name} must have shape ({size},), got {a.shape}")
        return a

    def _solve_A(self, b: FloatArray) -> FloatArray:
        return np.asarray(self._solve(b), dtype=np.float64).reshape(-1)

    def _apply_A(self, x: FloatArray) -> FloatArray:
        return self._CT @ (self.C @ x) + self.regularization * x

    def _solve_refined(self, b: FloatArray, refinements: int) -> FloatArray:
        x = self._solve_A(b)
        for _ in range(refinements):
            x = x + self._solve_A(b - self._apply_A(x))
        return x

    def solve(self, g: NDArray, refinements: int = 1) -> FloatArray:
        """``x`` minimising ``‖C x − g‖`` (n,), with ``refinements`` rounds of iterative
        refinement on the least-squares residual (see the class notes)."""
        m, n = self.shape
        g = self._check("g", g, m)
        if not np.isfinite(g).all():
            raise InputError(f"g has {np.count_nonzero(~np.isfinite(g))} non-finite "
                             "entries")
        x = self._solve_A(self._CT @ g)
        for _ in range(refinements):
            x = x + self._solve_A(self._CT @ (g - self.C @ x))
        return x

    def newton_step(self, g: NDArray, *, refinements: int = 1) -> FloatArray:
        """``dx = (CᵀC + λI)⁻¹ Cᵀ g`` (= ``C⁺ g`` up to the regularisation's bias, the
        minimum-norm least-squares step, consistent ``g`` or not), ``2 + refinements``
        solves: the refined solve, then the filter ``dx ← dx − λ A⁻¹ dx`` (the
        projection on null(C)) that removes what the solve left there."""
        m, n = self.shape
        g = self._check("g", g, m)
        x = self._solve_refined(self._CT @ g, refinements)
        return x - self.regularization * self._solve_A(x)

    def step(self, g: NDArray) -> FloatArray:
        """The same as :meth:`newton_step` (the interface of :class:`LeastNorm`)."""
        return self.newton_step(g)

    def project(self, v: NDArray, *, refinements: int | None = None, passes: int = 2
                ) -> FloatArray:
        """Null-space projection ``(I − C⁺C) v`` of ``v`` (n,): the filter
        ``P = λ (CᵀC + λI)⁻¹`` (exactly ``I − Cᵀ (C Cᵀ + λI)⁻¹ C``) applied ``passes``
        times, each solve refined (see the class notes).

        ``refinements`` per solve: by default 1 for CHOLMOD, 2 for SuperLU, whose
        unpivoted LU (``diag_pivot_thresh=0``) of the λ-shifted matrix is less accurate
        along null(C), where ``A`` is ``λ``: on a 60 × 40 matrix of rank 37 (scipy 1.17)
        the null(C) content came out 1.3e-6 relative too small after one refinement,
        1.2e-9 after two (``C p`` at rounding level either way)."""
        m, n = self.shape
        v = self._check("v", v, n)
        if m == 0:
            return v.copy()
        if refinements is None:
            refinements = 2 if self.backend == "superlu" else 1
        p = v
        for _ in range(passes):
            p = self.regularization * self._solve_refined(p, refinements)
        return p

    def project_block(self, V: NDArray, *, refinements: int | None = None,
                      passes: int = 2) -> FloatArray:
        """:meth:`project` of every column of ``V`` (n, k) at once (multi-column solves;
        the same filter, passes and refinements)."""
        m, n = self.shape
        V = np.asarray(V, dtype=np.float64)
        if V.ndim != 2 or V.shape[0] != n:
            raise InputError(f"V must have shape ({n}, k), got {V.shape}")
        if m == 0 or V.shape[1] == 0:
            return V.copy()
        if refinements is None:
            refinements = 2 if self.backend == "superlu" else 1

        def solve(B: FloatArray) -> FloatArray:
            return np.asarray(self._solve(np.ascontiguousarray(B)),
                              dtype=np.float64).reshape(B.shape)
        P = V
        for _ in range(passes):
            X = solve(P)
            for _ in range(refinements):
                X = X + solve(P - self._CT @ (self.C @ X) - self.regularization * X)
            P = self.regularization * X
        return P


#: The former names of :class:`NormalEquations` (the column form of the path's least-norm
#: steps; the regulariser's least-squares solves): the same class.
ColumnLeastNorm = NormalEquations
LeastSquares = NormalEquations


class NonFiniteMatrixError(InputError):
    """The matrix to factorise has NaN or infinite entries: no factorisation was tried.
    Not a singular system: the state the Jacobian was evaluated at is not finite (a
    diverged iteration, a degenerate input). Callers that wrap factorisation failures
    ("the system is singular") should let this one through as it is."""


def _non_finite(C: sp.csr_matrix) -> NonFiniteMatrixError | None:
    bad = np.count_nonzero(~np.isfinite(C.data))
    if not bad:
        return None
    return NonFiniteMatrixError(
        f"the Jacobian has {bad} non-finite entr{'y' if bad == 1 else 'ies'} (NaN or "
        f"infinite, of {C.nnz}) and was not factorised: the state it was evaluated at is "
        "not finite (a diverged iteration or a degenerate input), not a singular system")


def _first_kind(C: sp.spmatrix | sp.sparray, regularization: float, backend: str,
                previous: NormalEquations | None, tolerances: LeastNormTolerances,
                per: str, mode: str = "auto") -> NormalEquations:
    """Factorise ``CᵀC + λI``; λ = ``regularization`` × the mean diagonal of ``C Cᵀ``
    (``per="rows"``) or of ``CᵀC`` (``per="columns"``), escalated on failure."""
    if not sp.issparse(C):
        raise InputError(f"C must be a scipy sparse matrix, got {type(C).__name__}")
    C = _own_csr(C, regularization)
    if previous is not None and backend == "auto":
        name = previous.backend
    else:
        name = _resolve_backend(backend)
    m, n = C.shape
    _check_mode(mode)
    reused = (previous is not None and previous.backend == name and
              previous.mode == mode and previous.C.shape == C.shape and
              np.array_equal(previous.C.indptr, C.indptr) and
              np.array_equal(previous.C.indices, C.indices))
    symbolic = previous._symbolic if reused else None
    size = m if per == "rows" else n
    mean_diag = float(np.square(C.data).sum()) / size if size else 0.0
    scale = mean_diag if mean_diag > 0 else 1.0
    CT = sp.csc_matrix((C.data, C.indices, C.indptr), shape=(n, m))  # Cᵀ, no copy
    if name == "cholmod" and symbolic is None:
        from sksparse.cholmod import analyze_AAt
        with warnings.catch_warnings():
            warnings.simplefilter("error")   # a silent type conversion would cost a copy
            symbolic = analyze_AAt(CT, ordering_method="amd", mode=mode)
    rel = regularization
    escalations = 0
    t0 = time.perf_counter()
    while True:
        lam = rel * scale
        try:
            solve = _factorise_first_kind(name, symbolic, CT, lam)
            break
        except _FactorisationFailed as exc:
            if rel * tolerances.escalation > tolerances.max_regularization * (1 + 1e-12):
                raise RigidfoldError(
                    f"factorisation of CᵀC + λI ({n}x{n}, backend {name}) failed at "
                    f"λ = {rel:.0e} × mean diagonal: {exc}") from exc
            log.info("factorisation failed at λ = %.0e relative (%s); escalating", rel, exc)
            rel *= tolerances.escalation
            escalations += 1
    return NormalEquations(C, name, symbolic, solve, lam=lam, lam_relative=rel,
                           escalations=escalations, reused=reused,
                           factor_seconds=time.perf_counter() - t0, mode=mode)


def _factorise_first_kind(name: str, symbolic: Any, CT: sp.csc_matrix, lam: float
                          ) -> Callable[[FloatArray], Any]:
    n = CT.shape[0]
    if name == "cholmod":
        from sksparse.cholmod import CholmodNotPositiveDefiniteError
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                # a new Factor from a copy of the symbolic one: the analysis stays
                # pristine and earlier factorisations stay valid
                return symbolic.cholesky_AAt(CT, beta=lam).solve_A
        except CholmodNotPositiveDefiniteError as exc:
            raise _FactorisationFailed(str(exc)) from exc
    A = (CT @ CT.T + lam * sp.identity(n, format="csc")).tocsc()
    A.sort_indices()
    if name == "superlu":
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:       # "Factor is exactly singular"
            raise _FactorisationFailed(str(exc)) from exc
        if not (lu.U.diagonal() > 0).all():
            raise _FactorisationFailed(f"{np.count_nonzero(~(lu.U.diagonal() > 0))} "
                                       "non-positive pivots")
        return lu.solve
    M = A.tocsr()                                           # cholespy: CSR, int32
    return _cholespy_factorise_matrix(M)


def least_norm_columns(C: sp.spmatrix | sp.sparray, *, regularization: float = 1e-12,
                       previous: NormalEquations | None = None,
                       tolerances: LeastNormTolerances = DEFAULT_TOLERANCES,
                       backend: str = "auto", mode: str = "auto") -> NormalEquations:
    """Factorise ``CᵀC + λI`` of a tall ``C`` for least-norm Newton steps and null-space
    projections (:class:`NormalEquations`: ``newton_step``, ``step``, ``project``).

    ``regularization`` is relative to the mean diagonal of ``C Cᵀ`` (the same λ as
    :func:`least_norm`), escalated by ``tolerances.escalation`` on a failed
    factorisation up to ``tolerances.max_regularization``. ``previous``: its symbolic
    analysis is reused when the sparsity pattern of ``C`` is the same. ``backend``:
    ``"auto"`` is CHOLMOD when installed, else SuperLU; ``mode`` CHOLMOD's factor kind
    (see :data:`PATH_MODE`).
    """
    return _first_kind(C, regularization, backend, previous, tolerances, "rows", mode)


def least_squares(C: sp.spmatrix | sp.sparray, *, regularization: float = 1e-12,
                  backend: str = "auto", previous: NormalEquations | None = None,
                  tolerances: LeastNormTolerances = DEFAULT_TOLERANCES,
                  mode: str = "auto") -> NormalEquations:
    """Factorise ``CᵀC + λI`` of a tall ``C`` for least-squares solves ``min ‖C x − g‖``
    (:class:`NormalEquations`: ``solve(g, refinements=1)``).

    The parameters are those of :func:`least_norm`; λ is relative to the mean diagonal of
    ``CᵀC`` (as when this was :func:`least_norm` of ``Cᵀ``); ``mode`` CHOLMOD's factor
    kind (see :data:`PATH_MODE`).
    """
    return _first_kind(C, regularization, backend, previous, tolerances, "columns", mode)


# ============================================================================ threads
@contextlib.contextmanager
def single_threaded_numpy_blas() -> Iterator[None]:
    """Pin the OpenBLAS copies bundled in the numpy/scipy wheels to one thread.

    CHOLMOD's supernodal factorisation runs on the *system* BLAS (Debian's OpenBLAS,
    2 threads); numpy and scipy each carry their own OpenBLAS, whose worker threads keep
    spinning for a while after any BLAS call (a dot product, ``np.linalg.norm``). On two
    cores those spinning workers and CHOLMOD's threads fight: one large ``np.dot`` just
    before a 10k factorisation made it 4× slower (0.036 → 0.14 s). With the bundled
    copies pinned to one thread it was 0.034 s, and their small vector operations were not
    slower (LSMR on the 10k system even ran 10 % faster). Wrap the solver's iteration
    loop in this context; it is a no-op (logged) without ``threadpoolctl``.

    Only libraries loaded from a ``site-packages`` / ``dist-packages`` folder are pinned,
    so the system BLAS used by CHOLMOD keeps its threads.
    """
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        log.info("threadpoolctl not installed: numpy's BLAS threads left as they are")
        yield
        return
    controller = ThreadpoolController()
    bundled = [lib for lib in controller.lib_controllers
               if lib.user_api == "blas" and ("site-packages" in lib.filepath or
                                              "dist-packages" in lib.filepath)]
    previous = [lib.num_threads for lib in bundled]
    try:
        for lib in bundled:
            lib.set_num_threads(1)
        yield
    finally:
        for lib, n in zip(bundled, previous):
            lib.set_num_threads(n)


# ============================================================================ factory
def least_norm(C: sp.spmatrix | sp.sparray, *, regularization: float = 1e-12,
               backend: str = "auto", previous: LeastNorm | None = None,
               tolerances: LeastNormTolerances = DEFAULT_TOLERANCES,
               mode: str = "auto") -> LeastNorm:
    """Factorise ``C Cᵀ + λ I`` for least-norm steps and null-space projections.

    Parameters
    ----------
    C : (m, n) scipy sparse matrix, float
        The stacked constraint Jacobian (any sparse format; CSR is used as is).
    regularization : float
        λ relative to the mean diagonal of ``C Cᵀ`` (escalated ×``tolerances.escalation``
        on a failed factorisation).
    backend : {"auto", "cholmod", "superlu", "cholespy"}
        ``"auto"``: cholmod if installed, else superlu (see the module notes).
    previous : LeastNorm, optional
        A previous factorisation; its symbolic analysis is reused when the sparsity
        pattern of ``C`` (and the backend) is the same. ``previous`` is not modified.
    tolerances : LeastNormTolerances
    mode : {"auto", "simplicial", "supernodal"}
        CHOLMOD's factor kind (other backends ignore it); see :data:`PATH_MODE`.

    Returns
    -------
    LeastNorm

    Raises
    ------
    InputError
        ``C`` is not a 2-D sparse float matrix with finite values, or the backend is
        unknown or not installed.
    RigidfoldError
        The factorisation failed even at ``max_regularization`` (a bug: ``C Cᵀ + λ I`` is
        positive definite for finite ``C``).
    """
    if not sp.issparse(C):
        raise InputError(f"C must be a scipy sparse matrix, got {type(C).__name__}")
    C = _own_csr(C, regularization)
    if previous is not None and backend == "auto":
        name = previous.backend
    else:
        name = _resolve_backend(backend)
    m = C.shape[0]
    if previous is not None and previous.C.shape == C.shape and \
            previous.C.indices.dtype == C.indices.dtype and \
            previous.C.indptr.dtype == C.indptr.dtype and \
            np.array_equal(previous.C.indptr, C.indptr) and \
            np.array_equal(previous.C.indices, C.indices):
        digest = previous._analysis.digest  # the same pattern: no need to hash it again
    else:
        digest = _pattern_digest(C)
    _check_mode(mode)
    reused = (previous is not None and previous.backend == name and
              previous._analysis.digest == digest and previous._analysis.mode == mode)
    analysis = previous._analysis if reused else None
    mean_diag = float(np.square(C.data).sum()) / m if m else 0.0
    scale = mean_diag if mean_diag > 0 else 1.0
    if m == 0:
        analysis = analysis or _Analysis(name, digest, None, 0.0, mode)
        empty = _Factorisation(lambda b: b, np.zeros(0), np.zeros(0, dtype=np.int64))
        return LeastNorm(C, analysis, empty, lam=0.0,
                         lam_relative=0.0, escalations=0, reused=reused, factor_seconds=0.0,
                         tolerances=tolerances)
    if analysis is None:
        analysis = _analyse(name, C, digest, mode)
    rel = regularization
    escalations = 0
    t0 = time.perf_counter()
    while True:
        lam = rel * scale
        try:
            fac = _factorise(analysis, C, lam)
            if fac.pivots is not None and not (fac.pivots > 0).all():
                raise _FactorisationFailed(f"{np.count_nonzero(~(fac.pivots > 0))} "
                                           "non-positive pivots")
            break
        except _FactorisationFailed as exc:
            if rel * tolerances.escalation > tolerances.max_regularization * (1 + 1e-12):
                raise RigidfoldError(
                    f"factorisation of C Cᵀ + λI ({m}x{m}, backend {name}) failed at "
                    f"λ = {rel:.0e} × mean diagonal: {exc}") from exc
            log.info("factorisation failed at λ = %.0e relative (%s); escalating", rel, exc)
            rel *= tolerances.escalation
            escalations += 1
    seconds = time.perf_counter() - t0
    return LeastNorm(C, analysis, fac, lam=lam, lam_relative=rel, escalations=escalations,
                     reused=reused, factor_seconds=seconds, tolerances=tolerances)
