"""rigidfold.linalg.least_squares: the normal equations of the first kind, checked against
dense least squares (numpy's SVD-based lstsq / the pseudo-inverse)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from rigidfold.errors import InputError
from rigidfold.linalg import available_backends, least_norm, least_squares

BACKENDS = [b for b in available_backends() if b != "cholespy"]


def _tall(m: int, n: int, seed: int, density: float = 0.05) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    C = sp.random(m, n, density=density, random_state=rng, format="csr")
    return (C + sp.eye(m, n, format="csr")).tocsr()      # full column rank


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_least_squares_solution_of_a_tall_system_matches_dense_lstsq(backend):
    C = _tall(300, 120, seed=1)
    g = np.random.default_rng(2).standard_normal(300)     # not in range(C)
    x = least_squares(C, backend=backend).solve(g)
    ref = np.linalg.lstsq(C.toarray(), g, rcond=None)[0]
    assert np.linalg.norm(x - ref) <= 1e-10 * np.linalg.norm(ref)
    # the residual is orthogonal to range(C): the normal equations hold
    r = g - C @ x
    assert np.linalg.norm(C.T @ r) <= 1e-10 * np.linalg.norm(g)


def test_a_rank_deficient_system_gets_a_least_squares_solution_near_the_minimum_norm_one():
    """The rounding of ``Cᵀ g`` leaves ``ε ‖C‖ ‖g‖`` along null C, which ``1/λ`` blows up
    to ~ε/λ = 1e-4 relative (as in least_norm's notes): the residual is the least-squares
    one exactly, the null-space part is small but not zero."""
    C = _tall(200, 80, seed=3).tolil()
    C[:, 79] = C[:, 0].toarray()          # two equal columns: null C = e_0 - e_79
    C = C.tocsr()
    g = np.random.default_rng(4).standard_normal(200)
    x = least_squares(C).solve(g, refinements=2)
    ref = np.linalg.pinv(C.toarray()) @ g
    r, r_ref = g - C @ x, g - C @ ref
    assert np.linalg.norm(r - r_ref) <= 1e-9 * np.linalg.norm(g)
    assert np.linalg.norm(C.T @ r) <= 1e-9 * np.linalg.norm(g)
    null = np.zeros(80)
    null[0], null[79] = 1 / np.sqrt(2), -1 / np.sqrt(2)
    assert 0 < abs(null @ x) <= 1e-3 * np.linalg.norm(ref)
    assert np.linalg.norm(x - ref - (null @ x) * null) <= 1e-9 * np.linalg.norm(ref)


def test_the_analysis_is_reused_for_the_same_pattern_and_the_answer_is_the_same_as_least_norm():
    C = _tall(250, 100, seed=5)
    first = least_squares(C)
    C2 = C.copy()
    C2.data = C2.data * (1.0 + 0.1 * np.random.default_rng(6).standard_normal(C2.nnz))
    second = least_squares(C2, previous=first)
    assert second.normal.analysis_reused and not first.normal.analysis_reused
    # a consistent right-hand side: the least-squares and the least-norm answers agree
    # (C has full column rank, so both are the unique solution)
    x0 = np.random.default_rng(7).standard_normal(100)
    g = C2 @ x0
    assert np.allclose(second.solve(g), x0, rtol=0, atol=1e-10)
    assert np.allclose(least_norm(C2.T @ C2).step(C2.T @ g), x0, atol=1e-9)


def test_a_non_sparse_or_misshaped_input_is_refused():
    with pytest.raises(InputError, match="sparse"):
        least_squares(np.eye(3))
    with pytest.raises(InputError, match="shape"):
        least_squares(_tall(10, 4, seed=8)).solve(np.ones(4))
