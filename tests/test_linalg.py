"""Least-norm steps and null-space projections (rigidfold.linalg).

Every reference is dense and independent of the module: the pseudo-inverse (SVD), the
null space from scipy.linalg, and for redundant rows the least-squares solution written
out by hand (duplicated rows with values a, b act as one row with value (a + b) / 2; a
zero row drops out).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidfold import linalg
from rigidfold.constraints import developability
from rigidfold.errors import InputError, RigidfoldError
from rigidfold.examples import example
from rigidfold.linalg import (LeastNormStatus, LeastNormTolerances, available_backends,
                              least_norm)
from rigidfold.tessellate import tessellate

RTOL = 1e-10


def _backend_param(name: str):
    marks = []
    if name == "cholmod":
        marks = [pytest.mark.skipif(not linalg._backend_importable("cholmod"),
                                    reason="scikit-sparse not installed")]
    elif name == "cholespy":
        marks = [pytest.mark.skipif(not linalg._backend_importable("cholespy"),
                                    reason="cholespy not installed")]
    return pytest.param(name, marks=marks, id=name)


ALL_BACKENDS = [_backend_param(b) for b in linalg.BACKENDS]


@pytest.fixture(params=ALL_BACKENDS)
def backend(request) -> str:
    if request.param == "cholmod":
        pytest.importorskip("sksparse.cholmod")
    elif request.param == "cholespy":
        pytest.importorskip("cholespy")
    return request.param


def random_full_rank(m: int, n: int, seed: int) -> sp.csr_matrix:
    """Sparse random rows plus one unit-scale entry per row in distinct columns (so the
    rows are independent)."""
    rng = np.random.default_rng(seed)
    C = sp.random(m, n, density=0.1, random_state=rng, format="csr")
    cols = rng.choice(n, m, replace=False)
    C = C + sp.csr_matrix((1.0 + rng.random(m), (np.arange(m), cols)), shape=(m, n))
    return C.tocsr()


def saddle_jacobian(n: int = 4) -> tuple[sp.csr_matrix, np.ndarray]:
    p = tessellate(example(f"saddle:n={n}"), scale=0.8)
    r = developability(p, p.vertices_coords)
    return r.jacobian, r.values


@pytest.fixture(scope="module")
def saddle():
    return saddle_jacobian(4)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def check_least_norm_identities(C: sp.csr_matrix, backend: str, seed: int = 0) -> None:
    """step = pinv g, C step = g, step in range(Cᵀ); project = (I - pinv C) v,
    C project = 0, idempotent, symmetric."""
    rng = np.random.default_rng(seed)
    m, n = C.shape
    A = C.toarray()
    pinv = np.linalg.pinv(A)
    null = sla.null_space(A)  # (n, n - rank)
    ln = least_norm(C, backend=backend)
    assert ln.backend == backend
    assert ln.rank_deficient in (False, None)
    g = rng.standard_normal(m)
    sol = ln.solve(g)
    assert sol.status is LeastNormStatus.CONSISTENT and sol.success
    assert rel(sol.x, pinv @ g) < RTOL
    assert np.linalg.norm(A @ sol.x - g) < RTOL * np.linalg.norm(g)
    assert np.linalg.norm(null.T @ sol.x) < RTOL * np.linalg.norm(sol.x)
    assert ln.last_residual == sol.residual < RTOL
    assert np.array_equal(ln.step(g), sol.x)
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    pa, pb = ln.project(a), ln.project(b)
    assert rel(pa, a - pinv @ (A @ a)) < RTOL
    assert np.linalg.norm(A @ pa) < RTOL * ln.norm_estimate * np.linalg.norm(a)
    assert rel(ln.project(pa), pa) < RTOL
    assert abs(pa @ b - a @ pb) < RTOL * np.linalg.norm(a) * np.linalg.norm(b)
    assert ln.last_projection_residual < RTOL


# ============================================================================ identities
@pytest.mark.parametrize("shape,seed", [((30, 80), 1), ((60, 90), 2), ((1, 5), 3)])
def test_random_full_rank(backend, shape, seed):
    check_least_norm_identities(random_full_rank(*shape, seed), backend, seed)


def test_saddle_jacobian(backend, saddle):
    C, g = saddle
    check_least_norm_identities(C, backend)
    # and the actual Newton right-hand side of the tessellated saddle
    x = least_norm(C, backend=backend).step(g)
    assert rel(x, np.linalg.pinv(C.toarray()) @ g) < RTOL


@settings(max_examples=25, deadline=None)
@given(m=st.integers(1, 12), extra=st.integers(1, 20), seed=st.integers(0, 2**31))
def test_projection_properties_random(m, extra, seed):
    C = random_full_rank(m, m + extra, seed)
    ln = least_norm(C, backend="superlu")
    v = np.random.default_rng(seed).standard_normal(m + extra)
    p = ln.project(v)
    assert np.linalg.norm(C @ p) <= RTOL * ln.norm_estimate * np.linalg.norm(v)
    assert rel(ln.project(p), p) < RTOL
    # v splits orthogonally into the projection and a step in range(Cᵀ)
    dx = ln.step(C @ v)
    assert rel(p + dx, v) < RTOL
    assert abs(p @ dx) < RTOL * np.linalg.norm(v) ** 2


# ============================================================================ rank deficiency
def redundant(C: sp.csr_matrix, dup: list[int]) -> sp.csr_matrix:
    """C with rows ``dup`` repeated at the end and one zero row after them."""
    return sp.vstack([C, C[dup], sp.csr_matrix((1, C.shape[1]))]).tocsr()


def reduced_least_squares(C: sp.csr_matrix, dup: list[int], g: np.ndarray) -> np.ndarray:
    """The minimum-norm least-squares solution of ``redundant(C, dup) x = g`` by hand:
    a duplicated row with values (a, b) acts as one row with value (a + b) / 2, the zero
    row drops out; what is left is full rank and consistent."""
    m = C.shape[0]
    g_red = g[:m].copy()
    g_red[dup] = 0.5 * (g[dup] + g[m:m + len(dup)])
    return np.linalg.pinv(C.toarray()) @ g_red


@pytest.mark.parametrize("source", ["random", "saddle"])
def test_rank_deficient_least_squares(backend, source, saddle):
    C0 = random_full_rank(30, 80, 4) if source == "random" else saddle[0]
    dup = [0, 7, 11]
    C = redundant(C0, dup)
    ln = least_norm(C, backend=backend)
    if ln.rank_deficiency is not None:  # cholespy does not expose its pivots
        assert ln.rank_deficiency == len(dup) + 1
        assert ln.rank_deficient
    rng = np.random.default_rng(5)
    g = rng.standard_normal(C.shape[0])
    sol = ln.solve(g)
    x_ref = reduced_least_squares(C0, dup, g)
    assert sol.status is LeastNormStatus.LEAST_SQUARES and sol.success
    assert rel(sol.x, x_ref) < RTOL
    assert rel(sol.x, np.linalg.pinv(C.toarray()) @ g) < RTOL
    assert sol.residual > 1e-3  # honest: g is not in range(C)
    assert sol.inconsistency > 1e-3 and sol.deflations >= 1
    # a consistent right-hand side of the same redundant system is solved exactly
    gc = C @ rng.standard_normal(C.shape[1])
    solc = ln.solve(gc)
    assert solc.status is LeastNormStatus.CONSISTENT
    assert rel(solc.x, np.linalg.pinv(C.toarray()) @ gc) < RTOL
    # projection is unaffected by the redundancy
    v = rng.standard_normal(C.shape[1])
    p = ln.project(v)
    assert rel(p, v - np.linalg.pinv(C.toarray()) @ (C @ v)) < RTOL


def test_deflation_is_what_makes_inconsistent_steps_accurate():
    """Without deflation, ``Cᵀ (C Cᵀ + λI)⁻¹ g`` is off by about ε‖M‖/λ (module notes)."""
    C0 = random_full_rank(30, 80, 6)
    dup = [2, 3, 5]
    C = redundant(C0, dup)
    g = np.random.default_rng(7).standard_normal(C.shape[0])
    x_ref = reduced_least_squares(C0, dup, g)
    plain = least_norm(C, backend="superlu",
                       tolerances=LeastNormTolerances(max_deflations=0, fallback=False))
    deflated = least_norm(C, backend="superlu")
    err_plain = rel(plain.step(g), x_ref)
    err_deflated = rel(deflated.step(g), x_ref)
    assert err_deflated < RTOL
    assert err_plain > 100 * err_deflated
    assert plain.last.status is LeastNormStatus.INACCURATE  # caught, not silent


def test_all_zero_and_empty_jacobians(backend):
    Z = sp.csr_matrix((3, 6))
    ln = least_norm(Z, backend=backend)
    sol = ln.solve(np.array([1.0, -2.0, 0.5]))
    assert np.array_equal(sol.x, np.zeros(6))
    assert sol.status is LeastNormStatus.LEAST_SQUARES
    v = np.arange(6.0)
    assert np.allclose(ln.project(v), v)
    E = least_norm(sp.csr_matrix((0, 4)), backend=backend)
    assert np.array_equal(E.step(np.zeros(0)), np.zeros(4))
    assert np.array_equal(E.project(v[:4]), v[:4])
    assert E.rank_deficient is False
    g0 = least_norm(random_full_rank(3, 6, 0), backend=backend).solve(np.zeros(3))
    assert np.array_equal(g0.x, np.zeros(6)) and g0.status is LeastNormStatus.CONSISTENT


# ============================================================================ backends agree
@pytest.mark.skipif(len(available_backends()) < 2, reason="only one backend installed")
@pytest.mark.parametrize("source", ["random", "saddle", "redundant"])
def test_backends_agree(source, saddle):
    if source == "random":
        C = random_full_rank(50, 120, 8)
    elif source == "saddle":
        C = saddle_jacobian(6)[0]
    else:
        C = redundant(saddle[0], [1, 2, 3])
    rng = np.random.default_rng(9)
    g, v = rng.standard_normal(C.shape[0]), rng.standard_normal(C.shape[1])
    results = {b: least_norm(C, backend=b) for b in available_backends()}
    steps = {b: ln.step(g) for b, ln in results.items()}
    projections = {b: ln.project(v) for b, ln in results.items()}
    first = next(iter(results))
    for b in results:
        assert rel(steps[b], steps[first]) < RTOL, b
        assert rel(projections[b], projections[first]) < RTOL, b


def test_auto_prefers_cholmod_when_installed():
    ln = least_norm(random_full_rank(4, 9, 0))
    assert ln.backend == ("cholmod" if "cholmod" in available_backends() else "superlu")
    assert "superlu" in available_backends()
    assert "cholespy" not in linalg._AUTO_ORDER  # measured slower than superlu


# ============================================================================ analysis reuse
def test_analysis_reused_until_the_pattern_changes(backend, monkeypatch, saddle):
    calls = []
    real = linalg._analyse

    def counting(*args, **kwargs):
        calls.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(linalg, "_analyse", counting)
    C, g = saddle
    first = least_norm(C, backend=backend)
    x_first = first.step(g)
    assert len(calls) == 1 and not first.analysis_reused
    # same pattern, new values (a perturbed configuration): no new analysis
    rng = np.random.default_rng(10)
    ln = first
    for k in range(3):
        Ck = C.copy()
        Ck.data = Ck.data * (1.0 + 0.1 * rng.standard_normal(Ck.nnz))
        ln = least_norm(Ck, previous=ln)
        assert ln.analysis_reused and ln.analyse_seconds == 0.0
        assert ln.backend == backend
        assert rel(ln.step(g), np.linalg.pinv(Ck.toarray()) @ g) < RTOL
    assert len(calls) == 1
    # the earlier factorisation is a value: reuse did not touch it
    assert np.array_equal(first.step(g), x_first)
    # a row added by the active set changes the pattern: analysed again
    row = sp.csr_matrix(rng.standard_normal((1, C.shape[1])) *
                        (rng.random((1, C.shape[1])) < 0.05))
    C2 = sp.vstack([C, row]).tocsr()
    ln2 = least_norm(C2, previous=ln)
    assert not ln2.analysis_reused and len(calls) == 2
    g2 = np.append(g, 0.3)
    assert rel(ln2.step(g2), np.linalg.pinv(C2.toarray()) @ g2) < RTOL
    # and a row removed: again
    ln3 = least_norm(C[1:], previous=ln2)
    assert not ln3.analysis_reused and len(calls) == 3


def test_reuse_with_another_backend_analyses_again():
    C = random_full_rank(10, 30, 11)
    a = least_norm(C, backend="superlu")
    others = [b for b in available_backends() if b != "superlu"]
    if not others:
        pytest.skip("only superlu installed")
    b = least_norm(C, backend=others[0], previous=a)
    assert b.backend == others[0] and not b.analysis_reused


# ============================================================================ regularisation
def test_regularisation_is_relative_to_the_mean_diagonal(backend):
    C = random_full_rank(20, 50, 12)
    mean_diag = (C.multiply(C)).sum() / C.shape[0]
    for scale in (1e-6, 1.0, 1e6):
        ln = least_norm(scale * C, backend=backend, regularization=1e-12)
        assert ln.regularization == pytest.approx(1e-12 * scale ** 2 * mean_diag, rel=1e-12)
        assert ln.regularization_relative == 1e-12 and ln.escalations == 0


def test_failed_factorisation_escalates_then_gives_up(monkeypatch):
    real = linalg._factorise
    seen = []

    def fussy(analysis, C, lam):
        seen.append(lam)
        if lam < 1e-8 * 4.0 * 0.999:  # rows below have squared norm 4
            raise linalg._FactorisationFailed("not positive definite (test)")
        return real(analysis, C, lam)

    monkeypatch.setattr(linalg, "_factorise", fussy)
    C = sp.csr_matrix(2.0 * np.eye(3, 5))
    ln = least_norm(C, backend="superlu")
    assert ln.escalations == 2 and ln.regularization_relative == pytest.approx(1e-8)
    assert seen == pytest.approx([4e-12, 4e-10, 4e-8])
    assert rel(ln.step(np.ones(3)), np.array([0.5, 0.5, 0.5, 0.0, 0.0])) < RTOL
    with pytest.raises(RigidfoldError, match="failed at"):
        least_norm(C, backend="superlu",
                   tolerances=LeastNormTolerances(max_regularization=1e-9))


def test_impossible_tolerances_are_reported_not_hidden():
    """If neither test can pass, the status says so; the LSMR fallback runs."""
    C = random_full_rank(15, 40, 13)
    g = np.random.default_rng(14).standard_normal(15)
    tol = LeastNormTolerances(btol=0.0, atol=0.0, lstsq_tol=0.0, lsmr_maxiter=50)
    sol = least_norm(C, backend="superlu", tolerances=tol).solve(g)
    assert sol.status is LeastNormStatus.INACCURATE and not sol.success
    assert sol.method in ("direct", "lsmr") and "inaccurate" in sol.message
    assert rel(sol.x, np.linalg.pinv(C.toarray()) @ g) < 1e-6


# ============================================================================ input errors
def test_input_errors():
    C = random_full_rank(3, 6, 0)
    with pytest.raises(InputError, match="scipy sparse"):
        least_norm(C.toarray())
    bad = C.copy()
    bad.data[0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        least_norm(bad)
    with pytest.raises(InputError, match="backend"):
        least_norm(C, backend="mumps")
    with pytest.raises(InputError, match="regularization"):
        least_norm(C, regularization=0.0)
    ln = least_norm(C)
    with pytest.raises(InputError, match=r"g must have shape \(3,\)"):
        ln.step(np.zeros(4))
    with pytest.raises(InputError, match=r"v must have shape \(6,\)"):
        ln.project(np.zeros(3))
    with pytest.raises(InputError, match="non-finite"):
        ln.step(np.array([0.0, np.inf, 1.0]))


def test_missing_backend_names_the_install(monkeypatch):
    monkeypatch.setattr(linalg, "_backend_importable",
                        lambda name: name == "superlu")
    with pytest.raises(InputError, match="scikit-sparse"):
        least_norm(random_full_rank(3, 6, 0), backend="cholmod")
    assert least_norm(random_full_rank(3, 6, 0)).backend == "superlu"


def test_any_sparse_format_is_accepted():
    C = random_full_rank(8, 20, 15)
    g = np.arange(8.0)
    x = least_norm(C).step(g)
    for other in (C.tocoo(), C.tocsc(), sp.csr_array(C)):
        assert rel(least_norm(other).step(g), x) < RTOL


# ============================================================================ threads
def test_single_threaded_numpy_blas_restores_thread_counts():
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def counts():
        return [(i["filepath"], i["num_threads"]) for i in threadpoolctl.threadpool_info()]

    before = counts()
    with linalg.single_threaded_numpy_blas():
        for info in threadpoolctl.threadpool_info():
            if info["user_api"] == "blas" and "site-packages" in info["filepath"]:
                assert info["num_threads"] == 1, info["filepath"]
        x = least_norm(random_full_rank(5, 12, 0)).step(np.ones(5))
        assert np.isfinite(x).all()
    assert counts() == before


# ============================================================================ column form
def _tall_rank_deficient(m: int, n: int, rank: int, seed: int) -> sp.csr_matrix:
    """A tall sparse matrix of known rank < n (a product of random sparse factors) with
    its first rows duplicated: redundant rows, like a Miura sheet's loop closures."""
    rng = np.random.default_rng(seed)
    B = sp.random(m - 5, rank, density=0.3, random_state=rng) + sp.eye(m - 5, rank)
    D = sp.random(rank, n, density=0.3, random_state=rng) + sp.eye(rank, n)
    A = (B @ D).tocsr()
    return sp.vstack([A, A[:5]]).tocsr()


@pytest.mark.parametrize("cholmod", [True, False], ids=["cholmod", "superlu"])
@pytest.mark.parametrize("m,n,rank,seed", [(60, 40, 37, 1), (90, 50, 50, 2)])
def test_column_form_is_the_pseudo_inverse_of_a_tall_redundant_matrix(monkeypatch, cholmod,
                                                                      m, n, rank, seed):
    """least_norm_columns (CᵀC + λI) against the dense SVD pseudo-inverse: Newton steps
    of consistent and inconsistent right-hand sides (the minimum-norm least-squares
    step), projections (C p = 0, idempotent, the orthogonal one); and against the row
    form (least_norm) on the same matrix."""
    if cholmod and not linalg._backend_importable("cholmod"):
        pytest.skip("scikit-sparse not installed")
    if not cholmod:
        monkeypatch.setattr(linalg, "_backend_importable", lambda name: False)
    C = _tall_rank_deficient(m, n, rank, seed)
    A = C.toarray()
    assert np.linalg.matrix_rank(A) == rank
    pinv = np.linalg.pinv(A)
    ln = linalg.least_norm_columns(C)
    assert ln.backend == ("cholmod" if cholmod else "superlu") and ln.shape == (m, n)
    rng = np.random.default_rng(seed)
    consistent = A @ rng.standard_normal(n)
    inconsistent = consistent + rng.standard_normal(m)     # mostly outside range(C)
    for g in (consistent, inconsistent):
        dx = ln.newton_step(g)
        assert rel(dx, pinv @ g) < 1e-7
        assert np.array_equal(ln.step(g), dx)
    v = rng.standard_normal(n)
    p = ln.project(v)
    exact = v - pinv @ (A @ v)
    if rank < n:
        assert rel(p, exact) < 1e-6
        assert rel(ln.project(p), p) < 1e-6
    else:                                       # no null space: the projection is 0
        assert np.linalg.norm(p) < 1e-8 * np.linalg.norm(v)
    assert np.linalg.norm(A @ p) < 1e-10 * np.linalg.norm(A) * np.linalg.norm(v)
    if cholmod:
        row = least_norm(C)
        assert np.linalg.norm(ln.project(v) - row.project(v)) < 1e-6 * np.linalg.norm(v)
        assert rel(ln.newton_step(inconsistent), row.solve(inconsistent).x) < 1e-7
    # the analysis is reused for the same pattern, the values are the new ones
    C2 = C.copy()
    C2.data *= 2.0
    ln2 = linalg.least_norm_columns(C2, previous=ln)
    assert ln2.analysis_reused and not ln.analysis_reused
    assert rel(ln2.newton_step(consistent), 0.5 * (pinv @ consistent)) < 1e-7


def test_column_form_rejects_bad_input():
    with pytest.raises(InputError, match="sparse"):
        linalg.least_norm_columns(np.ones((3, 2)))
    C = sp.csr_matrix(np.array([[1.0, 0.0], [0.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(InputError, match="non-finite"):
        linalg.least_norm_columns(C)
    ln = linalg.least_norm_columns(sp.csr_matrix(np.array([[1.0, 0.0], [0.0, 1.0],
                                                            [1.0, 1.0]])))
    with pytest.raises(InputError, match="shape"):
        ln.newton_step(np.ones(2))
    with pytest.raises(InputError, match="shape"):
        ln.project(np.ones(3))


@pytest.mark.parametrize("cholmod", [True, False], ids=["cholmod", "superlu"])
@pytest.mark.parametrize("form", ["rows", "columns"])
def test_block_projection_is_the_projection_of_every_column(monkeypatch, cholmod, form):
    """project_block (the DOF count's multi-column solves) against the dense
    pseudo-inverse and against project column by column, on a tall rank-deficient
    matrix with redundant rows (the row form on its transpose's wide shape too)."""
    if cholmod and not linalg._backend_importable("cholmod"):
        pytest.skip("scikit-sparse not installed")
    if not cholmod:
        monkeypatch.setattr(linalg, "_backend_importable", lambda name: False)
    C = _tall_rank_deficient(60, 40, 33, 7)
    if form == "rows":
        C = sp.csr_matrix(C.T)                # wide: 40 x 60, rank 33
        ln = least_norm(C)                    # "auto": the backend chosen above
    else:
        ln = linalg.least_norm_columns(C)
    A = C.toarray()
    n = A.shape[1]
    exact_P = np.eye(n) - np.linalg.pinv(A) @ A
    V = np.random.default_rng(3).standard_normal((n, 32))   # more than the null space
    P = ln.project_block(V)
    assert P.shape == V.shape
    # the column form's filter keeps null(C) to ~1e-6 (NormalEquations' notes)
    assert rel(P, exact_P @ V) < (1e-8 if form == "rows" else 1e-5)
    assert np.linalg.norm(A @ P) < 1e-10 * np.linalg.norm(A) * np.linalg.norm(V)
    for j in (0, 11, 31):
        assert rel(P[:, j], ln.project(V[:, j])) < 1e-8
    # the rank of the block is the null space's dimension
    s = np.linalg.svd(P, compute_uv=False)
    assert int((s > 1e-4 * s[0]).sum()) == n - 33
    with pytest.raises(InputError):
        ln.project_block(V[:-1])
