"""Least-norm steps that resolve a nearly singular Jacobian: the near-null row space apart.

:mod:`rigidfold.linalg` solves ``C dx = g`` through a factorisation of
``M = C Cᵀ + λ I`` (λ = 1e-12 of the mean diagonal). Directions whose singular value
``σ`` is below about ``sqrt(λ)`` (1e-6 of a typical row norm) are damped there as by
Tikhonov: the step along them is ``σ / (σ² + λ)`` of the exact one, and iterative
refinement gains only ``σ² / λ`` per round. For a Newton corrector that is a floor: the
residual along those directions is never removed. A Resch-type design can be such a
state: ``quad-saddle`` at scale 0.8 has 1215 loop rows for 1224 creases, 7 exactly
dependent rows and 4 singular values between 4e-10 and 2.5e-9 of the largest (a dense
SVD); its corrector floored at a loop residual of 1e-10, just above the path's
``loop_tol``, and the unfolding stopped at fraction 0.002.

:class:`NearNullLeastNorm` splits them off. The near-null row space (left singular
vectors whose ``σ < split_rtol · σ_ref``, ``σ_ref`` the root mean square row norm) is
found by block inverse iteration with ``M`` (the factor the path has anyway: ``M⁻¹``
amplifies exactly those directions, by ``1/λ`` against ``1/σ²`` for the rest), and a
Rayleigh–Ritz step on ``C`` itself (the thin SVD of ``Cᵀ U``, ``U`` the iterated block):
the singular values come from ``C``, not from ``C Cᵀ``, so they are accurate to rounding
of ``‖C‖`` (1e-16), not of ``‖C‖²``. Then

    dx = C⁺_M (g − U Uᵀ g) + Σ_{σ_i > drop_rtol σ_ref} v_i (u_iᵀ g) / σ_i,

the first term by the normal equations (exact there: that part of ``g`` has no weight on
the damped directions), the second exactly; singular values below ``drop_rtol`` are
dependent rows (their part of ``g`` is left as least-squares residual, a rank-revealing
truncation). With a truncation at 1e-12 this is the minimum-norm step of the
rank-``r`` truncated ``C``, as a truncated SVD would give, at the cost of about
``6 · block`` solves with the factor already made (1215 rows: 2 ms; a dense SVD of the
same 1215 × 1224 matrix took 4.8 s).

Decisions
---------
- Used only where the normal equations floor (:meth:`rigidfold.motion._Integrator.correct`
  switches to it when an iteration stops contracting above ``loop_tol``): on a regular
  sheet (a Miura's redundant rows are *exactly* dependent and the normal equations
  handle them) it is never built, so it costs the fast path nothing. A step along them
  that leaves the linear range (the corrector's residual grows tenfold: a direction too
  close to singular to resolve from there) is undone and the correction goes on damped,
  as before; the state is accepted only below ``loop_tol`` either way. Measured on
  quad-saddle (issue 11): at scale 0.8 the unfolding went from fraction 0.0022 to 0.0089
  before stalling again; at 0.7 (0.0023) and 0.9 (0.014) no change. Using it for every
  later correction of a path once it was needed took 0.7 to 0.0235 and 0.8 to 0.0106,
  but made a fuzzed drawing's fold 3x slower (a build per correction) for the same end:
  not done.
- The block grows (16, 32) until its largest Ritz value is above the split, so every
  damped direction is in it; past ``max_block`` there is no split
  (:attr:`NearNullLeastNorm.complete` False) and the corrector stays damped: near the
  flat state every normal row is damped, and blocks of 256 cost a fuzzed drawing's fold
  1.1 s per correction (126 s against 16 s).
- The start block is pseudo-random with a fixed seed: a step is reproducible.

>>> import numpy as np, scipy.sparse as sp
>>> from rigidfold.linalg import least_norm
>>> rng = np.random.default_rng(1)
>>> A = rng.standard_normal((30, 40))
>>> U, s, Vt = np.linalg.svd(A, full_matrices=False)
>>> s[-3:] = [1e-9, 3e-10, 0.0]               # two near-dependent rows, one dependent
>>> C = sp.csr_matrix((U * s) @ Vt)
>>> nn = NearNullLeastNorm(least_norm(C))
>>> nn.n_small, nn.n_dropped
(3, 1)
>>> g = C @ rng.standard_normal(40)           # consistent: in range(C)
>>> bool(np.linalg.norm(C @ nn.step(g) - g) < 1e-9 * np.linalg.norm(g))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .linalg import LeastNorm

__all__ = ["NearNullLeastNorm"]

FloatArray = NDArray[np.float64]


class NearNullLeastNorm:
    """A :class:`~rigidfold.linalg.LeastNorm` with its near-null row space solved apart.

    Parameters
    ----------
    ln : LeastNorm
        The factorisation of ``C Cᵀ + λ I`` (its ``C`` is the matrix solved).
    split_rtol : float
        Singular values below ``split_rtol · σ_ref`` are solved exactly (10 × the
        ``sqrt(λ)`` below which the normal equations damp).
    drop_rtol : float
        Singular values below ``drop_rtol · σ_ref`` are dependent rows (dropped).
    block, max_block : int
        Start and largest size of the inverse-iteration block.
    iterations : int
        Inverse-iteration rounds per block (each gains ``λ / σ²`` against a direction of
        singular value ``σ`` above the split: 1e-2 or better).

    Attributes
    ----------
    ln : LeastNorm
    U : (m, k) float
        Orthonormal near-null left singular vectors (``σ < split``).
    V : (n, k) float
        Their right singular vectors ``Cᵀ u / σ`` (0 where ``σ = 0``).
    sigma : (k,) float
        Their singular values (from ``C``), ascending.
    sigma_ref : float
        The root mean square row norm of ``C``.
    n_small, n_dropped : int
        ``k`` and how many of them are below the drop threshold.
    complete : bool
        Whether the block's largest Ritz value was above the split (every damped
        direction found).
    """

    def __init__(self, ln: LeastNorm, *, split_rtol: float = 1e-5,
                 drop_rtol: float = 1e-12, block: int = 16, max_block: int = 32,
                 iterations: int = 6) -> None:
        self.ln = ln
        C = ln.C
        m, n = C.shape
        self.sigma_ref = float(np.sqrt(np.square(C.data).sum() / max(m, 1)))
        split = split_rtol * self.sigma_ref
        self.drop = drop_rtol * self.sigma_ref
        rng = np.random.default_rng(20261222)
        p = min(block, m)
        while True:
            U = rng.standard_normal((m, p))
            for _ in range(iterations):
                U = np.column_stack([ln._solve_M(U[:, j]) for j in range(p)])
                U, _ = np.linalg.qr(U)
            B = np.asarray(C.T @ U)                       # (n, p)
            W, s, Zt = np.linalg.svd(B, full_matrices=False)
            order = np.argsort(s)
            s, W, Z = s[order], W[:, order], Zt[order].T
            self.complete = bool(s[-1] >= split or p >= m)
            if self.complete or 2 * p > min(max_block, m):
                break
            p = min(2 * p, m)
        if not self.complete:
            # more damped directions than the block (near the flat state every normal
            # row is one): no split, the caller keeps the damped solve
            self.U, self.sigma, self.V = np.zeros((m, 0)), np.zeros(0), np.zeros((n, 0))
            self.n_small = self.n_dropped = 0
            return
        small = s < split
        self.U = U @ Z[:, small]
        self.sigma = s[small]
        self.V = W[:, small]
        # v = Cᵀ u / σ carries the rounding of u (1e-15) divided by σ: C v misses σ u by
        # up to ‖C‖² 1e-15 / σ (4e-5 at σ = 3e-10). That miss lies in the well-resolved
        # row space, where the normal equations are exact: take it out (twice)
        for j in np.flatnonzero(self.sigma > self.drop):
            v, u, sj = self.V[:, j], self.U[:, j], self.sigma[j]
            for _ in range(2):
                miss = C @ v - sj * u
                miss = miss - self.U @ (self.U.T @ miss)
                v = v - ln.step(miss)
            self.V[:, j] = v
        self.n_small = int(small.sum())
        self.n_dropped = int(np.count_nonzero(self.sigma <= self.drop))

    def _once(self, g: FloatArray) -> FloatArray:
        a = self.U.T @ g
        x = self.ln.step(g - self.U @ a)
        keep = self.sigma > self.drop
        if keep.any():
            x = x + self.V[:, keep] @ (a[keep] / self.sigma[keep])
        return x

    def step(self, g: NDArray, *, refinements: int = 2) -> FloatArray:
        """``dx`` (n,) with ``C dx = g`` in least squares, minimum norm, truncated at
        ``drop_rtol`` (see the module notes), refined while that lowers the residual."""
        g = np.asarray(g, dtype=np.float64)
        C = self.ln.C
        x = self._once(g)
        r = g - C @ x
        rn = float(np.linalg.norm(r))
        for _ in range(refinements):
            x1 = x + self._once(r)
            r1 = g - C @ x1
            rn1 = float(np.linalg.norm(r1))
            if not rn1 < 0.5 * rn:
                break
            x, r, rn = x1, r1, rn1
        return x

