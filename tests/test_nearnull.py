"""Tests of rigidfold.nearnull: least-norm steps with the near-null row space solved apart."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from rigidfold.linalg import least_norm
from rigidfold.nearnull import NearNullLeastNorm


def matrix_with_singular_values(m: int, n: int, tail: list[float], seed: int = 3
                                ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray]:
    """A dense-as-sparse m×n matrix whose smallest singular values are ``tail``."""
    rng = np.random.default_rng(seed)
    U, s, Vt = np.linalg.svd(rng.standard_normal((m, n)), full_matrices=False)
    s[-len(tail):] = tail
    return sp.csr_matrix((U * s) @ Vt), U, s, Vt


def test_near_dependent_rows_are_found_with_their_singular_values():
    tail = [1e-8, 1e-9, 3e-10, 0.0, 0.0]
    C, U, s, _ = matrix_with_singular_values(60, 80, tail)
    nn = NearNullLeastNorm(least_norm(C))
    assert nn.complete
    assert nn.n_small == len(tail) and nn.n_dropped == 2           # the two exact zeros
    # Rayleigh-Ritz on C itself: the singular values to rounding of |C| (not of |C|^2)
    assert np.allclose(np.sort(nn.sigma)[2:], sorted(tail[:3]), rtol=1e-5, atol=0)
    # the near-null left space is the one of the dense SVD
    Ut = U[:, -len(tail):]
    assert np.linalg.norm(nn.U - Ut @ (Ut.T @ nn.U)) < 1e-10


def test_the_normal_equations_floor_where_the_split_solve_does_not():
    """A right-hand side along a singular direction of 3e-10: the regularised normal
    equations (damped below sqrt(lambda) ~ 1e-6) leave it all; the split solve gives the
    exact least-norm step, the one of a dense truncated SVD."""
    C, U, s, Vt = matrix_with_singular_values(60, 80, [1e-9, 3e-10, 0.0])
    g = 1e-10 * U[:, -2] + C @ np.random.default_rng(5).standard_normal(80)
    ln = least_norm(C)
    plain = np.linalg.norm(C @ ln.step(g) - g)
    nn = NearNullLeastNorm(ln)
    x = nn.step(g)
    split = np.linalg.norm(C @ x - g)
    assert plain > 0.5e-10                    # the damped direction is not resolved
    assert split < 1e-14 * np.linalg.norm(g)
    exact = np.linalg.lstsq(C.toarray(), g, rcond=1e-12)[0]    # truncated at 1e-12
    assert np.linalg.norm(x - exact) <= 1e-4 * np.linalg.norm(exact)
    # an exactly dependent row is dropped, never inverted (1 / 4.6e-15 = 2e14 if it were):
    # what is left is its rounding leak into the 3e-10 direction, eps |C| / sigma² ~ 1e4,
    # as in any SVD (singular vectors of close singular values are set to eps |C| / gap)
    g0 = U[:, -1]
    eps_leak = np.finfo(float).eps * s[0] / 3e-10 ** 2
    assert np.linalg.norm(nn.step(g0)) < 10 * eps_leak < 1e-3 / nn.drop


def test_a_well_conditioned_matrix_has_no_near_null_rows():
    rng = np.random.default_rng(2)
    C = sp.csr_matrix(rng.standard_normal((20, 30)))
    nn = NearNullLeastNorm(least_norm(C))
    assert nn.n_small == 0 and nn.complete
    g = rng.standard_normal(20)
    assert np.linalg.norm(C @ nn.step(g) - g) < 1e-12 * np.linalg.norm(g)


@pytest.fixture(scope="module")
def quad_saddle():
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    result = solve(tessellate(example("quad-saddle"), scale=0.8))
    assert result.success, result.message
    return result.pattern


def test_a_near_singular_design_jacobian_is_resolved(quad_saddle):
    """quad-saddle at scale 0.8 (issue 11): 1215 loop rows, 1224 creases; a dense SVD
    finds 7 exactly dependent rows and 4 singular values of 4e-10 to 2.5e-9 of the
    largest. The split finds the same, and a residual along them that the normal
    equations leave is removed."""
    from rigidfold.assignment import assigned_fold_angles
    from rigidfold.linkage import _held_mask, linkage

    p = quad_saddle
    L = linkage(p, held=_held_mask(p, "JF"))
    rho = assigned_fold_angles(p.fold_angles, p.edges_assignment)
    _, C, _ = L.evaluate(rho)
    s = np.linalg.svd(C.toarray(), compute_uv=False)                # the second method
    ln = least_norm(C)
    nn = NearNullLeastNorm(ln)
    ref = nn.sigma_ref
    near_dense = np.sort(s[(s > 1e-12 * ref) & (s < 1e-5 * ref)])
    near_split = np.sort(nn.sigma[nn.sigma > nn.drop])
    assert near_split.size == near_dense.size >= 1
    assert np.allclose(near_split, near_dense, rtol=1e-4)
    assert nn.n_dropped == np.count_nonzero(s <= 1e-12 * ref) + max(C.shape[0] - s.size, 0)
    u = nn.U[:, np.argmin(np.where(nn.sigma > nn.drop, nn.sigma, np.inf))]
    g = 1e-12 * u
    assert np.linalg.norm(C @ ln.step(g) - g) > 0.5e-12                 # damped
    assert np.linalg.norm(C @ nn.step(g) - g) < 1e-3 * 1e-12            # resolved
