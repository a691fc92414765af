"""The solver's fast path changes no answer (issue 18).

The fast path (fixed-pattern developability assembly, remembered evaluations, shared
activation work, star-local exact test, one exact test for separation and verification)
is compared with the original assembly and checks, kept as ``_solve(...,
reference_path=True)``: final coordinates, iteration counts, active sets and verdicts must
agree. They are in fact bitwise equal; the bound asserted is the issue's 1e-12 (relative
to the mean edge length), and the verdicts are re-checked by the exact intersection test.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from rigidfold import constraints as cons
from rigidfold import intersect, linalg
from rigidfold.examples import example
from rigidfold.solve import SolveOptions, Status, solve
from rigidfold.tessellate import tessellate

from conftest import grid_triangles

solve_module = importlib.import_module("rigidfold.solve")


def _design(spec, scale=0.8, digons=None):
    return tessellate(example(spec), scale=scale, digons=digons)


@pytest.mark.parametrize("spec, digons, chunk", [("saddle", None, None),
                                                 ("saddle", None, 500),
                                                 ("quad-saddle", None, None),
                                                 ("tri-tiling", True, 2000)])
def test_developability_assembly_is_bitwise_the_reference(spec, digons, chunk, monkeypatch):
    """(``chunk``: the assembly's runs of rows made small, so that there are many.)"""
    if chunk is not None:
        monkeypatch.setattr(cons, "_ASSEMBLY_CHUNK", chunk)
    p = _design(spec, digons=digons)
    fast = cons.DevelopabilityAssembly(p)
    assert len(fast._runs) > (1 if chunk else 0)
    rng = np.random.default_rng(7)
    for X in (p.vertices_coords,
              p.vertices_coords + 0.05 * float(p.edge_lengths.mean()) * rng.standard_normal(
                  p.vertices_coords.shape)):
        ref, new = cons.developability(p, X), fast(X)
        assert np.array_equal(ref.values, new.values)
        assert np.array_equal(ref.items, new.items)
        J0, J1 = ref.jacobian, new.jacobian
        assert J0.shape == J1.shape and J1.has_canonical_format
        assert np.array_equal(J0.indptr, J1.indptr) and np.array_equal(J0.indices, J1.indices)
        assert np.array_equal(J0.data, J1.data)      # same numbers, summed in the same order
        assert np.array_equal(fast.values(X), cons.developability_values(p, X))
        # and it is the derivative: a directional finite difference
        d = rng.standard_normal(X.shape)
        h = 1e-7
        fd = (fast.values(X + h * d) - fast.values(X - h * d)) / (2 * h)
        assert np.abs(J1 @ d.ravel() - fd).max() < 1e-5 * max(1.0, np.abs(fd).max())


def test_row_norms_are_numpys():
    """The fast path's (..., 3) row norms and unit rows are bitwise numpy's (which sums a
    short last axis in order): on rows of every scale, zero rows and the mesh's own."""
    from rigidfold import geometry

    rng = np.random.default_rng(4)
    v = rng.standard_normal((100_003, 3)) * np.exp(rng.uniform(-30, 30, (100_003, 1)))
    v[::97] = 0.0
    v[1::89, 1:] = 0.0
    p = _design("saddle")
    X = p.vertices_coords[p.faces_vertices]
    for a in (v, v.reshape(-1, 1, 3)[:30_000].repeat(3, axis=1), X,
              np.roll(X, 1, axis=1) - X):
        assert np.array_equal(cons._norm3(a), np.linalg.norm(a, axis=-1))
        assert np.array_equal(cons._unit3(a), geometry._unit(a))


def test_hausdorff_is_the_plain_search():
    """The bounded search gives the Hausdorff distance the plain one gives (both
    directions, partners near and far)."""
    from scipy.spatial import cKDTree

    def plain(p, X):
        has = ~np.isnan(p.vertices_target).any(axis=1)
        A, B = X[has], p.vertices_target[has]
        return float(max(cKDTree(B).query(A)[0].max(), cKDTree(A).query(B)[0].max()))

    p = _design("saddle")
    rng = np.random.default_rng(8)
    L = float(p.edge_lengths.mean())
    for X in _states(p) + [p.vertices_coords + 5 * L * rng.standard_normal(
            p.vertices_coords.shape), p.vertices_target.copy()]:
        X = np.where(np.isnan(X), p.vertices_coords, X)
        assert solve_module.hausdorff_to_target(p, X) == plain(p, X)


def _assembly_layout_before(p):
    """DevelopabilityAssembly's layout as it was first built (COO entries in the
    reference's order, then the probe): the oracle of the direct construction."""
    import scipy.sparse as sps

    N = p.n_vertices
    F = np.ascontiguousarray(p.faces_vertices, dtype=np.int64)
    vertices = p.interior_vertices
    m = vertices.size
    row_of = np.full(N, -1, dtype=np.int64)
    row_of[vertices] = np.arange(m)
    rF = row_of[F]
    fi = np.argwhere(rF >= 0)
    f, i = fi[:, 0], fi[:, 1]
    j = np.arange(3)
    rows = np.repeat(rF[f, i], 9)
    cols = (3 * F[f][:, :, None] + j[None, None, :]).ravel()
    kind = (j[None, :] - i[:, None]) % 3
    src = ((((f * 3 + i)[:, None] * 3 + kind)[:, :, None] * 3) + j[None, None, :]).ravel()
    order = (9 * np.argsort(rF[f, i], kind="stable")[:, None] + np.arange(9)).ravel()
    counts = np.bincount(rows, minlength=m)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    idx = np.int32 if max(rows.size, 3 * N) <= np.iinfo(np.int32).max else np.int64
    probe = sps.csr_matrix((order.astype(np.float64), cols[order].astype(idx),
                            indptr.astype(idx)), shape=(m, 3 * N))
    probe.sort_indices()
    perm = probe.data.astype(np.int64)
    scol = probe.indices.astype(np.int64)
    srow = rows[perm]
    first = np.ones(perm.size, dtype=bool)
    first[1:] = (srow[1:] != srow[:-1]) | (scol[1:] != scol[:-1])
    counts = np.bincount(srow[first], minlength=m)
    out_indptr = np.zeros(m + 1, dtype=idx)
    np.cumsum(counts, out=out_indptr[1:])
    return ((np.cumsum(first) - 1).astype(np.intp), src[perm].astype(np.intp),
            out_indptr, scol[first].astype(idx), int(first.sum()))


@pytest.mark.parametrize("spec, digons", [("saddle", None), ("quad-saddle", None),
                                          ("tri-tiling", True), ("dome:n=2", None)])
def test_developability_layout_is_the_probes(spec, digons):
    """The layout built directly in row order is exactly the one first built from the
    reference's COO order: the same slots, sources (hence the same summation order),
    index arrays and index types."""
    p = _design(spec, digons=digons)
    fast = cons.DevelopabilityAssembly(p)
    slot, src, indptr, indices, nnz = _assembly_layout_before(p)
    assert fast.nnz == nnz
    for got, want in ((fast._slot, slot), (fast.indptr, indptr), (fast.indices, indices)):
        assert got.dtype == want.dtype and np.array_equal(got, want)
    # the sources: the same numbers, in the same order, from the compact array
    # (2, face, corner, coordinate) as from the first layout's (face, corner, kind,
    # coordinate) one
    nf = p.n_faces
    w = np.random.default_rng(0).standard_normal((nf, 3, 3))
    wp = np.roll(w, 1, axis=1)
    before = np.empty((nf, 3, 3, 3))
    np.add(-w, -wp, out=before[:, :, 0])
    before[:, :, 1] = w
    before[:, :, 2] = wp
    now = np.stack([w, -w - wp])
    assert fast._src.dtype == src.dtype
    assert np.array_equal(now.ravel()[fast._src], before.ravel()[src])


def test_activation_inputs_shared_give_the_same_sets():
    """The activation tests with their fold angles, angle sums and spokes computed once
    flag exactly what they flag computing everything themselves."""
    from rigidfold import geometry

    p = _design("saddle")
    fans = cons.derived_fans(p)
    X = solve(p, SolveOptions(fit=False, check_intersections=False)).x
    rng = np.random.default_rng(3)
    for Y in (X, X + 0.02 * float(p.edge_lengths.mean()) * rng.standard_normal(X.shape),
              p.vertices_coords):
        rho = geometry.fold_angles(Y, p.faces_vertices, p.edges_vertices, p.edges_faces)
        sums = geometry.angle_sums(Y, p.faces_vertices, p.n_vertices)
        for a, b in zip(cons.active_foldlines(p, Y, fans, developable_within=1.0),
                        cons.active_foldlines(p, Y, fans, developable_within=1.0,
                                              fold_angles=rho, angle_sums=sums)):
            assert np.array_equal(a, b)
        assert np.array_equal(cons.active_fold_limit(p, Y, 2.5, 1e-4),
                              cons.active_fold_limit(p, Y, 2.5, 1e-4, fold_angles=rho))


def test_star_local_exact_test_finds_what_the_whole_sheet_test_finds():
    """A crumpled grid has many penetrating vertex-adjacent facet pairs; the star-local
    test at every vertex returns exactly the whole sheet's shared-vertex penetrations."""
    rng = np.random.default_rng(1)
    V, F = grid_triangles(8, 7, rng, z=0.5)
    V = V + 0.45 * rng.standard_normal(V.shape)   # folded over in the plane too
    whole = intersect.find_intersections(V, F, include_adjacent=True)
    want = whole.pairs[(whole.kind == intersect.ContactKind.PENETRATING) & (whole.shared == 1)]
    assert want.shape[0] >= 10   # the case is not vacuous (13 pairs)
    from rigidfold.pattern import Pattern

    p = Pattern.from_faces(V, F)
    got = solve_module._star_penetrations(V, p.faces_vertices, p.vertex_rings,
                                          np.arange(p.n_vertices))
    assert np.array_equal(np.unique(got, axis=0), np.unique(want, axis=0))


def _both(p, opts):
    with linalg.single_threaded_numpy_blas():
        ref = solve_module._solve(p, opts, None, None, p.vertices_coords,
                                  reference_path=True)
    return ref, solve(p, opts)


def _assert_same(p, ref, new):
    L = float(p.edge_lengths.mean())
    assert np.abs(new.x - ref.x).max() <= 1e-12 * L   # the bound
    assert np.array_equal(new.x, ref.x)                # and in fact bitwise
    assert new.status is ref.status and new.nit == ref.nit
    assert new.history[-1]["active"] == ref.history[-1]["active"]
    assert [h["phase"] for h in new.history] == [h["phase"] for h in ref.history]
    assert new.violations == ref.violations
    assert new.intersections == ref.intersections
    assert new.fitness == pytest.approx(ref.fitness, rel=1e-12, abs=1e-12 * L * L)
    # the verdict agrees with the exact test, run afresh on the result
    if new.intersections.get("checked"):
        c = intersect.find_intersections(new.x, p.faces_vertices, include_adjacent=True)
        assert int(np.count_nonzero(c.kind == intersect.ContactKind.PENETRATING)) == \
            new.intersections["penetrating"]
    if new.success:
        assert not intersect.find_intersections(new.pattern).collides


def _derived_fans_before(p):
    """constraints.derived_fans as it was (slots by modulo and where): the oracle."""
    from rigidfold.pattern import edge_index

    ptr, ring = p.vertex_rings
    F = p.faces_vertices.ravel()
    nbr = F[(ring // 3) * 3 + (ring % 3 + 1) % 3]
    inner = p.interior_vertices
    deg = (ptr[1:] - ptr[:-1])[inner]
    start = ptr[inner]
    P = int(deg.sum())
    pv, pd, pstart = np.repeat(inner, deg), np.repeat(deg, deg), np.repeat(start, deg)
    po = np.arange(P) - np.repeat(np.cumsum(deg) - deg, deg)
    o_vert = nbr[pstart + po]
    pe = edge_index(p.edges_vertices, np.stack([pv, o_vert], 1), p.n_vertices)
    T_per = pd - 1
    fp = np.repeat(np.arange(P), T_per)
    t = np.arange(int(T_per.sum())) - np.repeat(np.cumsum(T_per) - T_per, T_per)
    d_f, o_f, s_f = pd[fp], po[fp], pstart[fp]
    is_cap = t == d_f - 2
    k = (o_f + 1 + t) % d_f
    i_slot = np.where(is_cap, (o_f - 1) % d_f, k)
    j_slot = np.where(is_cap, (o_f + 1) % d_f, (k + 1) % d_f)
    ring_to_pair = np.full(nbr.size, -1, dtype=np.int64)
    ring_to_pair[pstart + po] = np.arange(P)
    return (pv, o_vert, pe, pd, fp, nbr[s_f + i_slot], nbr[s_f + j_slot],
            ring_to_pair[s_f + i_slot], ring_to_pair[s_f + j_slot])


@pytest.mark.parametrize("spec, digons", [("saddle", None), ("quad-saddle", None),
                                          ("tri-tiling", True), ("dome:n=2", None)])
def test_derived_fans_are_the_originals(spec, digons):
    p = _design(spec, digons=digons)
    fans = cons.derived_fans(p)
    names = ["pairs_vertex", "pairs_o", "pairs_edge", "pairs_degree", "facets_pair",
             "facets_i", "facets_j", "facets_si", "facets_sj"]
    for name, want in zip(names, _derived_fans_before(p)):
        got = getattr(fans, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
    assert np.array_equal(fans.facets_sj, fans.facets_si[fans.facets_next])


# (spec, scale, digons, options): the designs the test suite solves; the fast ones here
# cover activation at intermediate iterates and confirmed vertex-adjacent penalties
# (saddle at 170°), the star-local exact test (digons), and plain developability
FAST = [("saddle:n=3", 0.8, None, SolveOptions()),
        ("saddle", 0.8, None, SolveOptions(fold_limit=np.radians(170.0))),
        ("tri-tiling", 0.8, True, SolveOptions())]
SLOW = [("saddle", 0.8, None, SolveOptions()), ("dome", 0.8, None, SolveOptions()),
        ("bell", 0.8, None, SolveOptions()), ("wavy", 0.8, None, SolveOptions()),
        ("quad-saddle", 0.8, None, SolveOptions()), ("saddle:n=13", 0.8, None, SolveOptions()),
        ("dome", 0.8, None, SolveOptions(fold_limit=np.radians(160.0))),
        ("wavy", 0.85, None, SolveOptions()), ("dome:n=2", 0.8, None, SolveOptions()),
        ("bell:c=2", 0.2, None, SolveOptions(max_seconds=60))]


@pytest.mark.parametrize("spec, scale, digons, opts", FAST)
def test_fast_path_gives_the_reference_result(spec, scale, digons, opts):
    p = _design(spec, scale, digons)
    ref, new = _both(p, opts)
    assert ref.status is Status.CONVERGED
    _assert_same(p, ref, new)


@pytest.mark.slow
@pytest.mark.parametrize("spec, scale, digons, opts", SLOW)
def test_fast_path_gives_the_reference_result_on_every_suite_design(spec, scale, digons,
                                                                     opts):
    p = _design(spec, scale, digons)
    ref, new = _both(p, opts)
    _assert_same(p, ref, new)


def test_fast_path_gives_the_reference_result_when_separating_penetrations():
    """The strip folded through itself (tests/test_solve.py): separation rounds with the
    exact test, whose last result the fast path reuses for the verification."""
    from test_solve import folded_strip

    bent = folded_strip(np.radians(170), np.radians(170))
    reference = folded_strip(np.radians(120), np.radians(120)).vertices_coords
    opts = SolveOptions(fit=False)
    with linalg.single_threaded_numpy_blas():
        ref = solve_module._solve(bent, opts, None, None, reference, reference_path=True)
    new = solve(bent, opts, reference=reference)
    assert ref.status is Status.CONVERGED
    assert new.history[-1]["active"]["separation"] > 0
    _assert_same(bent, ref, new)


# ------------------------------------------------------------------ the activation tests
def _arcs_cross_before(a, b, c, d, n1, n2):
    """constraints._arcs_cross as it was (all four triple products for every arc)."""
    from rigidfold import geometry

    t = geometry.cross(n1, n2)
    tn = np.linalg.norm(t, axis=1)
    ok = tn > 1e-15
    t = t / np.where(ok, tn, 1.0)[:, None]
    s1 = np.einsum("ij,ij->i", geometry.cross(a, t), n1)
    s2 = np.einsum("ij,ij->i", geometry.cross(t, b), n1)
    s3 = np.einsum("ij,ij->i", geometry.cross(c, t), n2)
    s4 = np.einsum("ij,ij->i", geometry.cross(t, d), n2)
    hit = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0) & (s4 >= 0)) | \
          ((s1 <= 0) & (s2 <= 0) & (s3 <= 0) & (s4 <= 0))
    return hit & ok


def _in_front_before(X, fans, pairs=None, spokes=None):
    """foldlines_in_front as it was before its fast path (issue 18's last slice): both
    ends' dot products per facet, the sub-selection always built. The oracle."""
    from rigidfold import geometry

    P = fans.pairs_vertex.size
    pairs = np.arange(P) if pairs is None else np.asarray(pairs, dtype=np.int64)
    row_of = np.full(P, -1, dtype=np.int64)
    row_of[pairs] = np.arange(pairs.size)
    sel = np.flatnonzero(row_of[fans.facets_pair] >= 0)
    fp = row_of[fans.facets_pair[sel]]
    spokes = cons.unit_spokes(X, fans) if spokes is None else spokes
    o = spokes[pairs]
    a = spokes[fans.facets_si[sel]]
    b = spokes[fans.facets_sj[sel]]
    last = np.cumsum(fans.pairs_degree[pairs] - 1) - 1
    ca, cb = a[last], b[last]
    mid, _ = cons._unit_rows(ca + cb)
    left, _ = cons._unit_rows(geometry.cross(ca, cb))
    r, _ = cons._unit_rows(mid + 1e-4 * left)
    n_path = geometry.cross(r, o)
    npf = n_path[fp]
    straddle = np.einsum("ij,ij->i", npf, a) * np.einsum("ij,ij->i", npf, b) <= 0
    k = np.flatnonzero(straddle)
    fk, ak, bk = fp[k], a[k], b[k]
    ro = o[fk]
    n_arc = geometry.cross(ak, bk)
    crossings = _arcs_cross_before(r[fk], ro, ak, bk, npf[k], n_arc)
    assert np.array_equal(cons._arcs_cross(r[fk], ro, ak, bk, npf[k], n_arc), crossings)
    sense = np.where(np.einsum("ij,ij->i", n_arc, ro) < 0, 1.0, -1.0)
    total = np.bincount(fk, weights=crossings * sense, minlength=pairs.size)
    return np.abs(total) < 0.5, np.einsum("ij,ij->i", npf, b), \
        np.einsum("ij,ij->i", npf, a)


def _states(p, seed=5):
    """The initial estimate, it perturbed (fans folded through: front and back both
    occur), and the solved sheet."""
    rng = np.random.default_rng(seed)
    L = float(p.edge_lengths.mean())
    X = solve(p, SolveOptions(fit=False, check_intersections=False)).x
    return [p.vertices_coords, X, X + 0.05 * L * rng.standard_normal(X.shape),
            p.vertices_coords + 0.3 * L * rng.standard_normal(X.shape)]


@pytest.mark.parametrize("spec, digons", [("saddle", None), ("tri-tiling", True),
                                          ("dome:n=2", None)])
def test_foldlines_in_front_is_the_original_test(spec, digons, monkeypatch):
    """The fast path (one dot product per facet, b = a[next], no sub-selection for all
    pairs, chunks of pairs: made small here) flags exactly what the original flags, on
    all pairs and on a subset, and the dot product it reuses is bitwise the one the
    original computed."""
    monkeypatch.setattr(cons, "_FAN_CHUNK", 333)
    p = _design(spec, digons=digons)
    fans = cons.derived_fans(p)
    # the structure the fast path relies on
    assert np.array_equal(fans.facets_sj, fans.facets_si[fans.facets_next])
    assert np.array_equal(fans.facets_pair[fans.facets_next], fans.facets_pair)
    rng = np.random.default_rng(11)
    subset = np.flatnonzero(rng.random(fans.pairs_vertex.size) < 0.4)
    flagged = 0
    for X in _states(p):
        spokes = cons.unit_spokes(X, fans)
        want, db, da = _in_front_before(X, fans, spokes=spokes)
        assert np.array_equal(db, da[fans.facets_next])
        got = cons.foldlines_in_front(p, X, fans, None, spokes)
        assert np.array_equal(got, want)
        assert np.array_equal(cons.foldlines_in_front(p, X, fans), want)
        sub = cons.foldlines_in_front(p, X, fans, subset, spokes)
        assert np.array_equal(sub, _in_front_before(X, fans, subset, spokes)[0])
        assert np.array_equal(sub, want[subset])
        flagged += int((~want).sum())
    assert 0 < flagged   # both answers occur (the case is not vacuous)


def test_shared_geometry_is_bitwise_what_geometry_computes():
    """_System.shared (from the developability assembly's angles and normals) gives the
    numbers geometry computes, and verify given them reports what it reports alone."""
    from rigidfold import geometry

    p = _design("saddle")
    o = SolveOptions()
    sysm = solve_module._System(p, o, None)
    for X in _states(p):
        sh = sysm.shared(X)
        assert np.array_equal(sh["fold_angles"], geometry.fold_angles(
            X, p.faces_vertices, p.edges_vertices, p.edges_faces))
        assert np.array_equal(sh["angle_sums"], geometry.angle_sums(
            X, p.faces_vertices, p.n_vertices))
        assert np.array_equal(sh["sector_angles"], geometry.sector_angles(X, p.faces_vertices))
        assert np.array_equal(sh["developability"], cons.developability_values(p, X))
        assert np.array_equal(sysm.dev.face_normals(X), geometry.face_normals(
            X, p.faces_vertices))
        assert solve_module.verify(p, X, o, sysm.fans, shared=sh) == \
            solve_module.verify(p, X, o, sysm.fans)
        for margin in (-1e-7, 0.0, 0.05):
            assert np.array_equal(
                cons.active_boundary_runs(p, X, margin=margin,
                                          sector_angles=sh["sector_angles"]),
                cons.active_boundary_runs(p, X, margin=margin))


def test_deferred_jacobian_is_the_jacobian():
    """evaluate(jacobian=False) gives the same residual, and the Jacobian assembled
    later from its cache entry is bitwise the one a fresh evaluation assembles."""
    p = _design("saddle")
    act = solve_module._Active(fold=np.array([3, 40]), foldlines=np.array([5]))
    X = p.vertices_coords + 1e-3 * np.random.default_rng(2).standard_normal(
        p.vertices_coords.shape)
    lazy = solve_module._System(p, SolveOptions(), None)
    g0, C0, fam0 = lazy.evaluate(X, act, jacobian=False)
    assert C0 is None and fam0[0].jacobian is None
    g1, C1, fam1 = lazy.evaluate(X, act)
    g2, C2, _ = solve_module._System(p, SolveOptions(), None).evaluate(X, act)
    ref = solve_module._System(p, SolveOptions(), None, reference=True).evaluate(X, act)
    for g in (g0, g1, ref[0]):
        assert np.array_equal(g, g2)
    for C in (C1, ref[1]):
        assert np.array_equal(C.indptr, C2.indptr) and np.array_equal(C.indices, C2.indices)
        assert np.array_equal(C.data, C2.data)
    assert lazy.evaluate(X, act, jacobian=False)[1] is C1   # cached with it now
