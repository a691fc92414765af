"""The compiled kernels (rigidfold._jit) against the numpy code they replace. The
collision check's: the same box pairs as a set, and ContactChecker / find_intersections
equal field by field, bit for bit, with and without them (random motions through
touching, coplanar and degenerate states; a fold path; a drawing from another tool).
The linkage's (loop products, positions): the same bits on folded real sheets, and the
same fold paths."""

from __future__ import annotations

import numpy as np
import pytest

from rigidfold import _jit, intersect, linkage, motion
from rigidfold.intersect import ContactChecker, find_intersections

from test_intersect_checker import assert_same, grid_pattern, smooth_field

pytestmark = pytest.mark.skipif(not _jit.AVAILABLE, reason="numba not installed")


def _both(monkeypatch, f):
    """f() with the compiled kernels (at any size), then with the numpy code."""
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)
    a = f()
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", None)
    b = f()
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)
    return a, b


def _pair_set(P: np.ndarray) -> set[tuple[int, int]]:
    return set(map(tuple, P.tolist()))


def _brute_pairs(lo: np.ndarray, hi: np.ndarray) -> set[tuple[int, int]]:
    ov = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]),
                axis=2)
    i, j = np.nonzero(np.triu(ov, 1))
    return set(zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("case", ["random", "lattice", "flat", "stacked", "outliers",
                                  "one-point"])
def test_box_pairs_are_the_overlapping_pairs(case, monkeypatch):
    """Every pair of closed boxes overlapping on all three axes, each once, i < j, the
    same as the numpy sweep and as brute force: random boxes; boxes on a lattice that
    touch exactly; zero-thickness boxes of a flat sheet; thin layers stacked along one
    axis (told apart only there); a few boxes spanning everything; all boxes one point."""
    rng = np.random.default_rng(hash(case) % 2**32)
    n = 400
    if case == "random":
        lo = rng.uniform(0, 10, (n, 3))
        hi = lo + rng.uniform(0, 1.0, (n, 3))
    elif case == "lattice":
        lo = rng.integers(0, 8, (n, 3)).astype(float)
        hi = lo + rng.integers(0, 3, (n, 3))
    elif case == "flat":
        lo = np.c_[rng.uniform(0, 10, (n, 2)), np.zeros(n)]
        hi = lo + np.c_[rng.uniform(0, 0.8, (n, 2)), np.zeros(n)]
    elif case == "stacked":
        lo = np.c_[rng.uniform(0, 1, (n, 2)), rng.integers(0, 40, n) * 1e-3]
        hi = lo + np.c_[np.full((n, 2), 2.0), np.full(n, 1e-4)]
    elif case == "outliers":
        lo = rng.uniform(0, 10, (n, 3))
        hi = lo + 0.3
        lo[:5], hi[:5] = -1.0, 11.0
    else:
        lo = np.ones((n, 3))
        hi = lo.copy()
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)
    P = intersect._box_pairs(lo, hi)
    assert np.all(P[:, 0] < P[:, 1])
    assert len(_pair_set(P)) == P.shape[0]                             # each once
    assert _pair_set(P) == _brute_pairs(lo, hi)
    a, b = _both(monkeypatch, lambda: intersect._box_pairs(lo, hi))
    np.testing.assert_array_equal(a, b)                                # sorted alike
    unsorted, _ = _both(monkeypatch, lambda: intersect._box_pairs(lo, hi, sort=False))
    assert _pair_set(unsorted) == _pair_set(P)


@pytest.mark.parametrize("seed", range(3))
def test_checker_is_the_same_with_and_without_the_kernels(seed, monkeypatch):
    """The random motion of tests/test_intersect_checker.py (pairs entering and leaving
    the broad phase; lattice states with exact contacts; zero-area faces; the flat and
    flat-folded states): the checker with the kernels, without them, and
    find_intersections without them agree field by field at every state."""
    rng = np.random.default_rng(seed)
    p = grid_pattern(6)
    check = ContactChecker(p)
    X0 = p.vertices_coords
    field = smooth_field(X0, rng, 6.0)
    states = [X0, np.where(X0 > 3, 6 - X0, X0)]
    amp = 0.0
    for k in range(30):
        amp = max(0.0, amp + rng.normal(0.0, 0.6))
        X = X0 + amp * field + 0.05 * rng.normal(size=X0.shape)
        if k % 5 == 0:
            X = np.round(X * 2) / 2
        if k % 7 == 0:
            f = p.faces_vertices[rng.integers(p.n_faces)]
            X[f[2]] = 0.5 * (X[f[0]] + X[f[1]])
        states.append(X)
    kinds: set[int] = set()
    live = 0
    for X in states:
        a, b = _both(monkeypatch, lambda: check(X))
        assert_same(a, b)
        # the shared-vertex filter's loop (_live's body written out) is _live, pair by
        # pair
        n, r, _, ok, longest, _, _ = _jit.face_geometry(X[p.faces_vertices],
                                                        check._min_sine)
        tol = check.eps * longest
        got = _jit.adjacent_live(check._adj, check._adj_simple, check._adj_a,
                                 check._adj_b, X, n, r, tol, ok)
        want = [_jit._live(X, n, r, tol, ok, *check._adj[j], check._adj_a, i,
                           check._adj_b, i) for i, j in enumerate(check._adj_simple)]
        np.testing.assert_array_equal(got, np.array(want, dtype=bool))
        live += int(got.sum())
        monkeypatch.setattr(intersect, "_JIT_MIN_FACES", None)
        assert_same(a, find_intersections(p.with_coords(X), include_adjacent=True))
        monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)
        kinds |= set(a.kind.tolist())
    assert len(kinds) >= 2                  # the walk met more than one kind of contact
    assert live > 0                         # and pairs the filter keeps


def test_a_fold_path_and_a_drawn_waterbomb_check_alike(corpus, monkeypatch):
    """Every keyframe of a Miura path and of Origami Simulator's waterbomb folding
    until its collision: the same contacts with and without the kernels."""
    from benchmarks.bench_kinematics import miura
    from rigidfold.motion_collisions import fold_with_collisions
    from rigidfold.svgread import read_svg

    p = miura(12, 12)
    path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
        max_steps=30, compute_dof=False, monitor_rank=False))
    check = ContactChecker(p)
    for X in path.coords:
        assert_same(*_both(monkeypatch, lambda: check(X)))
    imp = read_svg(corpus / "origamisimulator" / "waterbomb.svg")
    wb, target = imp.pattern, np.radians(imp.fold_angles_deg)
    opts = motion.FoldOptions(held="", stiff="J", max_steps=2000)
    rep_jit, rep_np = _both(monkeypatch, lambda: fold_with_collisions(
        wb, to=1.0, target=target, start="flat", options=opts))
    assert rep_jit.status == rep_np.status == motion.FoldStatus.COLLISION
    assert rep_jit.first_collision == rep_np.first_collision
    assert rep_jit.checks == rep_np.checks
    np.testing.assert_array_equal(rep_jit.path.fold_angles, rep_np.path.fold_angles)


def test_a_small_sheet_never_loads_numba(tmp_path):
    """Below MIN_FACES the check, the loop products and the positions are the numpy
    code and numba is not even imported (its import and the cached kernels cost ~0.5 s
    a process, more than a small sheet's whole check); a large sheet's check compiles or
    loads them."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from benchmarks.bench_kinematics import miura\n"
        "from rigidfold import _jit, linkage\n"
        "from rigidfold.intersect import ContactChecker, find_intersections\n"
        "small = miura(10, 10)\n"
        "ContactChecker(small)(small.vertices_coords)\n"
        "find_intersections(small)\n"
        "linkage.fold_coords(small, small.fold_angles)\n"
        "linkage.linkage(small).evaluate(small.fold_angles)\n"
        "print('numba' in sys.modules)\n"
        "big = miura(50, 50)\n"
        "assert big.n_faces >= _jit.MIN_FACES\n"
        "ContactChecker(big)(big.vertices_coords)\n"
        "print('numba' in sys.modules)\n")
    import rigidfold
    from pathlib import Path
    root = Path(rigidfold.__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"]


def test_kernels_that_fail_to_compile_leave_the_numpy_code(monkeypatch, caplog):
    """A numba that cannot compile the kernels (here: its compile step raising) makes
    ready() False with one logged warning, and the checker, the loop products and the
    positions of a large sheet answer as the numpy code does instead of raising."""
    from benchmarks.bench_kinematics import miura

    def broken():
        raise RuntimeError("no LLVM today")

    monkeypatch.setattr(_jit, "_compile", broken)
    _jit.ready.cache_clear()
    try:
        with caplog.at_level("WARNING", logger="rigidfold._jit"):
            assert not _jit.ready()
        assert "no LLVM today" in caplog.text
        p = miura(10, 10)
        monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)      # would use them
        c = ContactChecker(p)(p.vertices_coords)
        monkeypatch.setattr(intersect, "_JIT_MIN_FACES", None)
        assert_same(c, ContactChecker(p)(p.vertices_coords))
        monkeypatch.setattr(linkage, "_JIT_MIN_FACES", 0)         # would use them
        assert not linkage.linkage(p)._compiled_chain
        rho = np.where(p.edges_faces[:, 1] >= 0, 0.3, 0.0)
        X = linkage.fold_coords(p, rho)
        monkeypatch.setattr(linkage, "_JIT_MIN_FACES", None)
        np.testing.assert_array_equal(X, linkage.fold_coords(p, rho))
    finally:
        _jit.ready.cache_clear()


def test_face_geometry_is_the_numpy_planes_bit_for_bit(monkeypatch):
    """The compiled per-face geometry (normals, plane points, areas, the degenerate flag,
    longest edges, boxes) equals intersect._planes and the numpy expressions exactly, on
    a folding Miura, random and lattice triangles, tiny ones and slivers."""
    from benchmarks.bench_kinematics import miura

    rng = np.random.default_rng(0)
    p = miura(12, 12)
    path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
        max_steps=12, compute_dof=False, monitor_rank=False))
    cases = [X[p.faces_vertices] for X in path.coords]
    sliver = rng.normal(size=(200, 3, 3))
    sliver[:, 2] = sliver[:, 0] + 1e-9 * (sliver[:, 1] - sliver[:, 0])
    cases += [rng.normal(size=(2000, 3, 3)), np.round(rng.normal(size=(2000, 3, 3)) * 2) / 2,
              rng.normal(size=(50, 3, 3)) * 1e-30, sliver]
    min_sine = 48.0 * np.finfo(float).eps / 1e-9
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", None)        # numpy's _planes
    for T in cases:
        want = list(intersect._planes(T, min_sine))
        want += [np.linalg.norm(np.roll(T, -1, axis=1) - T, axis=2).max(axis=1),
                 T.min(axis=1), T.max(axis=1)]
        got = _jit.face_geometry(T, min_sine)
        for w, g in zip(want, got):
            np.testing.assert_array_equal(w, g)
    assert not got[3].any()                            # the slivers are degenerate


def test_pairs_claimed_apart_are_separate_by_the_exact_test():
    """_jit.apart claims a pair only when the exact classification says separate: random
    close triangle pairs (straddling each other's planes, near-touching, exactly
    touching on a lattice), none sharing a vertex."""
    from rigidfold.intersect import classify_pairs

    rng = np.random.default_rng(5)
    m = 4000
    A = rng.normal(size=(m, 3, 3))
    B = A.mean(axis=1, keepdims=True) + rng.normal(size=(m, 3, 3)) * 0.8 \
        + rng.normal(size=(m, 1, 3)) * 0.6
    B[: m // 4] = np.round(B[: m // 4] * 4) / 4
    A[: m // 4] = np.round(A[: m // 4] * 4) / 4
    X = np.concatenate([A, B]).reshape(-1, 3)
    faces = np.arange(2 * m * 3).reshape(-1, 3)
    pairs = np.stack([np.arange(m), m + np.arange(m)], axis=1)
    eps = 1e-9
    n, r, area, ok, longest, lo, hi = _jit.face_geometry(X[faces], 48 * 2.0**-52 / eps)
    claimed = _jit.apart(pairs, faces, X, n, r, eps * longest)
    exact = classify_pairs(X, faces, pairs, eps=eps)
    hit = _pair_set(np.concatenate([exact.pairs, exact.degenerate]))
    assert claimed.sum() > m // 4                          # it claims a good share
    assert not any(tuple(pr) in hit for pr in pairs[claimed].tolist())
    assert len(hit) > 100                                 # and there were contacts


@pytest.fixture(scope="module", params=[
    "miura-1k", pytest.param("miura-10k", marks=pytest.mark.slow), "waterbomb"])
def folding(request, corpus) -> tuple:
    """A sheet and states of it along a fold path: the benchmark's 1k-face Miura sheet
    (and its 10k one, in the slow suite: 30 s here) over 24 steps from flat to 180 deg,
    the kernels forced on at any size, and Origami Simulator's waterbomb (irregular:
    330 faces of several shapes, degree-8 and degree-4 vertices) to its fold limit; and
    one state at random angles off the loops (|rho| up to 3)."""
    from benchmarks.bench_kinematics import miura
    from rigidfold.svgread import read_svg

    if request.param.startswith("miura"):
        p = miura(*{"miura-1k": (22, 22), "miura-10k": (71, 71)}[request.param])
        path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
            max_steps=24, compute_dof=False, monitor_rank=False, record_coords=False))
        states = [*path.fold_angles[::6], path.fold_angles[-1]]
    else:
        imp = read_svg(corpus / "origamisimulator" / "waterbomb.svg")
        p, target = imp.pattern, np.radians(imp.fold_angles_deg)
        path = motion.fold_path(p, to=1.0, target=target, start="flat", options=
                                motion.FoldOptions(held="", stiff="J", max_steps=300))
        states = [*path.fold_angles[::4], path.fold_angles[-1]]
    assert np.degrees(np.abs(states[-1]).max()) > 170                  # folded
    rng = np.random.default_rng(3)
    inner = p.edges_faces[:, 1] >= 0
    return p, states + [np.where(inner, rng.uniform(-3, 3, p.n_edges), 0.0)]


def _linkage_both(monkeypatch, f):
    """f() with the compiled loop products and positions (at any size), then without."""
    monkeypatch.setattr(linkage, "_JIT_MIN_FACES", 0)
    a = f()
    monkeypatch.setattr(linkage, "_JIT_MIN_FACES", None)
    b = f()
    return a, b


def test_loop_products_are_the_numpy_code_bit_for_bit(folding, monkeypatch):
    """Linkage.closure and Linkage.evaluate (residual, Jacobian, loop residual) with the
    compiled loop products and with the numpy ones: the same bits (measured max
    difference 0: the same expressions in the same order, the half angles' cosines and
    sines numpy's in both), at the states along a path and off the loops, with the J
    edges held and free; and either linkage's closure gives its evaluate's g and
    residual to the bit."""
    p, states = folding
    for held in ("J", ""):
        compiled, reference = _linkage_both(monkeypatch, lambda: linkage.linkage(p, held=held))
        assert compiled._compiled_chain and not reference._compiled_chain
        for rho in states:
            for L in (compiled, reference):
                g, res = L.closure(rho)
                g2, _, res2 = L.evaluate(rho)
                np.testing.assert_array_equal(g, g2)
                assert res == res2
            (ga, Ca, ra), (gb, Cb, rb) = compiled.evaluate(rho), reference.evaluate(rho)
            np.testing.assert_array_equal(ga, gb)
            np.testing.assert_array_equal(Ca.indptr, Cb.indptr)
            np.testing.assert_array_equal(Ca.indices, Cb.indices)
            np.testing.assert_array_equal(Ca.data, Cb.data)
            assert ra == rb


def test_positions_are_the_numpy_code_bit_for_bit(folding, monkeypatch):
    """The positions rebuilt from fold angles (linkage._place: the pointer doubling,
    the vertex means and their spread) compiled and numpy: the same bits (measured max
    difference 0: the same rounds in the same expressions), at the states along a path
    and off the loops; and the states of the path rebuilt isometric with their faces
    agreeing (over every keyframe measured at most 4.0e-12 relative edge-length error
    and a spread of 5.3e-13 of the sheet's size on the Miura, 8.4e-13 and 3.6e-14 on
    the waterbomb; the path allows 1e-9)."""
    p, states = folding
    tree = linkage._face_tree(p, None)
    for rho in states:
        delta = rho - p.fold_angles
        (Xa, sa), (Xb, sb) = _linkage_both(monkeypatch, lambda: linkage._place(p, tree, delta))
        np.testing.assert_array_equal(Xa, Xb)
        assert sa == sb
        (Xa, sa), (Xb, sb) = _linkage_both(
            monkeypatch, lambda: linkage._place(p, tree, delta, spread=False))
        np.testing.assert_array_equal(Xa, Xb)
        assert np.isnan(sa) and np.isnan(sb)
    monkeypatch.setattr(linkage, "_JIT_MIN_FACES", 0)
    size = np.ptp(p.vertices_coords, axis=0).max()
    for rho in states[:-1]:
        X, spread = linkage._place(p, tree, rho - p.fold_angles)
        assert linkage._isometry_error(p, X) < 1e-11 and spread < 2e-12 * size


def test_a_linkage_keeps_its_chain(monkeypatch):
    """Whether a linkage's loop products are compiled is decided once, when it is
    built, so its closure and evaluate never mix the two (the polish of
    rigidfold.motion_collisions compares their residuals to the bit)."""
    from benchmarks.bench_kinematics import miura

    p = miura(6, 6)
    monkeypatch.setattr(linkage, "_JIT_MIN_FACES", 0)
    L = linkage.linkage(p)
    rho = np.random.default_rng(1).uniform(-2.0, 2.0, p.n_edges)
    g, res = L.closure(rho)
    monkeypatch.setattr(linkage, "_JIT_MIN_FACES", None)
    g2, _, res2 = L.evaluate(rho)
    assert L._compiled_chain
    np.testing.assert_array_equal(g, g2)
    assert res == res2
    assert not linkage.linkage(p)._compiled_chain


@pytest.mark.parametrize("size", [pytest.param(12, id="miura-288"),
                                  pytest.param(71, id="miura-10k", marks=pytest.mark.slow)])
def test_a_fold_path_is_the_same_with_and_without_the_compiled_linkage(size, monkeypatch):
    """fold_path and fold_with_collisions of a Miura sheet with the compiled loop
    products and positions and without them: the same status, steps, checks and fold
    angles at every keyframe, exactly (the kernels give the numpy code's bits)."""
    from benchmarks.bench_kinematics import miura
    from rigidfold.motion_collisions import fold_with_collisions

    p = miura(size, size)
    opts = motion.FoldOptions(max_steps=24, compute_dof=False, monitor_rank=False)
    a, b = _linkage_both(monkeypatch, lambda: motion.fold_path(p, to=1.0, options=opts))
    assert a.status == b.status and a.nit == b.nit and a.rejected == b.rejected
    np.testing.assert_array_equal(np.array(a.fold_angles), np.array(b.fold_angles))
    np.testing.assert_array_equal(np.array(a.coords), np.array(b.coords))
    a, b = _linkage_both(monkeypatch, lambda: fold_with_collisions(p, to=1.0, options=opts))
    assert a.status == b.status and a.checks == b.checks
    assert a.first_collision == b.first_collision
    assert a.path.nit == b.path.nit
    np.testing.assert_array_equal(np.array(a.path.fold_angles), np.array(b.path.fold_angles))


def test_the_pair_buffers_grow_without_changing_the_pairs():
    """box_pairs and far_pairs write the grid's sweep once into buffers that double when
    full: from any starting size (1 row; one short of the pairs, exactly the pairs, one
    over; the default _PAIRS_PER_FACE a face, which the sheet folded flat onto one
    square outgrows) the same pairs in the same order, the box pairs those of brute
    force, the far pairs those of them that share no vertex, with _live's verdict on
    each: a crumpled grid and that grid folded onto one square, its vertices at random
    heights (nearly every pair of boxes overlaps)."""
    rng = np.random.default_rng(3)
    p = grid_pattern(8)
    faces = p.faces_vertices
    X0 = p.vertices_coords
    crumpled = X0 + 2.0 * smooth_field(X0, rng, 6.0)
    stacked = np.c_[np.abs((X0[:, :2] + 1) % 2 - 1), rng.uniform(0, 0.5, X0.shape[0])]
    for X in (crumpled, stacked):
        T = X[faces]
        eps = 1e-9
        n, r, area, ok, longest, lo, hi = _jit.face_geometry(T, 48 * 2.0**-52 / eps)
        pad = eps * float(longest.max())
        lo, hi, tol = lo - pad, hi + pad, eps * longest
        axes = intersect._sweep_axes(lo, hi)[0]
        want = _jit.box_pairs(lo, hi, axes)
        assert _pair_set(want) == _brute_pairs(lo, hi)
        far, keep = _jit.far_pairs(lo, hi, axes, faces, X, n, r, tol, ok)
        shared = np.array([len(set(faces[i]) & set(faces[j])) > 0 for i, j in want])
        np.testing.assert_array_equal(far, want[~shared])
        live = [_jit._live(X, n, r, tol, ok, i, j, faces, i, faces, j)
                for i, j in far]
        np.testing.assert_array_equal(keep, np.array(live, dtype=bool))
        m, F = want.shape[0], faces.shape[0]
        if X is stacked:
            assert m > 8 * _jit._PAIRS_PER_FACE * F           # the default buffer grew
        ax, bx, cx = (int(a) for a in axes)
        for capacity in (1, m - 1, m, m + 1, far.shape[0], 3 * m):
            np.testing.assert_array_equal(
                _jit._grid_box_pairs(lo, hi, ax, bx, cx, capacity), want)
            got, got_keep = _jit._far_pairs(lo, hi, ax, bx, cx, capacity, faces, X, n,
                                            r, tol, ok)
            np.testing.assert_array_equal(got, far)
            np.testing.assert_array_equal(got_keep, keep)


# ================================================================ FOLDED_THROUGH's kernel
def _fold_terms(p, X) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The M/V creases, whether each is a valley, and the numpy terms of their fold
    angles, ``(n1 x n0) . e`` and ``n0 . n1`` (ContactChecker._folded_through's numpy
    expressions)."""
    from rigidfold.geometry import _unit, cross, face_normals

    ef, ev, a = p.edges_faces, p.edges_vertices, p.edges_assignment
    cand = np.flatnonzero((ef[:, 1] >= 0) & ((a == "M") | (a == "V")))
    nrm = face_normals(X, p.faces_vertices)
    n0, n1 = nrm[ef[cand, 0]], nrm[ef[cand, 1]]
    e = _unit(X[ev[cand, 1]] - X[ev[cand, 0]])
    return (cand, a[cand] == "V", np.einsum("ij,ij->i", cross(n1, n0), e),
            np.einsum("ij,ij->i", n0, n1))


def _counted_kernel(monkeypatch) -> list[int]:
    """_jit.past_pi_candidates wrapped to record how many creases it keeps per call."""
    assert _jit.ready()                   # (loaded first: ready() runs every kernel)
    kept: list[int] = []
    real = _jit.past_pi_candidates

    def counted(*args):
        out = real(*args)
        kept.append(out[0].size)
        return out

    monkeypatch.setattr(_jit, "past_pi_candidates", counted)
    return kept


def _check_folded_through(monkeypatch, p, X, check, kept: list[int]) -> tuple:
    """The kernel's candidates against the numpy terms, and the checker with and without
    the kernels (which calls the kernel once, keeping those candidates) against
    find_intersections; returns the checker's FOLDED_THROUGH pairs (with the kernels),
    their depths, their creases' assignments and the number of candidates."""
    cand, valley, s_all, c_all = _fold_terms(p, X)
    rows, s, c = _jit.past_pi_candidates(X, p.faces_vertices, p.edges_vertices,
                                         p.edges_faces, cand, valley)
    del kept[:]
    # the kept creases are exactly those the rule names, their terms numpy's bits
    rule = np.where(valley, s_all < 0, s_all > 0) & ~(c_all >= _jit.PAST_PI_MIN_COS)
    np.testing.assert_array_equal(rows, np.flatnonzero(rule))
    np.testing.assert_array_equal(s, s_all[rows])
    np.testing.assert_array_equal(c, c_all[rows])
    # and on every crease with s != 0: all read as valleys, then as mountains, no bound
    for as_valley, side in ((True, s_all < 0), (False, s_all > 0)):
        r, s, c = _jit._past_pi_candidates(X, p.faces_vertices, p.edges_vertices,
                                           p.edges_faces, cand,
                                           np.full(cand.size, as_valley), np.inf)
        np.testing.assert_array_equal(r, np.flatnonzero(side))
        np.testing.assert_array_equal(s, s_all[r])
        np.testing.assert_array_equal(c, c_all[r])
    a, b = _both(monkeypatch, lambda: check(X))
    assert kept == [rows.size]                 # the kernel's answer was the checker's
    assert_same(a, b)
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", None)
    assert_same(a, find_intersections(p.with_coords(X)))
    monkeypatch.setattr(intersect, "_JIT_MIN_FACES", 0)
    ft = a.kind == intersect.ContactKind.FOLDED_THROUGH
    # every crease reported is among the kept ones
    edge_of = {tuple(sorted(f)): e for e, f in enumerate(p.edges_faces.tolist())}
    edges = np.array([edge_of[tuple(pr)] for pr in a.pairs[ft].tolist()], dtype=np.int64)
    assert set(edges.tolist()) <= set(cand[rows].tolist())
    return a.pairs[ft], a.depth[ft], p.edges_assignment[edges], rows.size


def test_folded_through_kernel_on_folded_and_flipped_sheets(folding, monkeypatch):
    """The Miura sheets along their paths and Origami Simulator's waterbomb: at every
    state of the path no crease is a candidate (the kernel's one pass is the whole
    test), off the loops and with vertices flipped through their neighbours' mean
    (creases of both assignments folded past 180 deg) the candidates are the numpy
    terms' bit for bit, and the checker's contacts are the same with and without the
    kernel and find_intersections' from scratch."""
    p, states = folding
    check = ContactChecker(p)
    kept = _counted_kernel(monkeypatch)
    rng = np.random.default_rng(11)
    inner = np.unique(p.edges_vertices[p.edges_faces[:, 1] >= 0])
    letters: list[str] = []
    for i, rho in enumerate(states):
        X = linkage.fold_coords(p, rho)
        _, _, lt, n_kept = _check_folded_through(monkeypatch, p, X, check, kept)
        if i < len(states) - 1:                             # on the path
            assert n_kept == 0
        letters += lt.tolist()
        Y = X.copy()
        for v in rng.choice(inner, 12, replace=False):      # flip vertices through
            nb = np.unique(p.edges_vertices[(p.edges_vertices == v).any(axis=1)])
            nb = nb[nb != v]
            Y[v] = 2.0 * X[nb].mean(axis=0) - X[v]
        letters += _check_folded_through(monkeypatch, p, Y, check, kept)[2].tolist()
    assert {"M", "V"} <= set(letters)


def _hinge(letter: str, apex: tuple[float, float, float]):
    """Two faces on the crease (0, 0, 0)-(2, 0, 0) assigned ``letter``: face 0 flat with
    its apex at (1, 1, 0) (normal +z, the front), face 1's apex at ``apex`` (flat:
    (1, -1, 0)); both heights over the crease 1 when the apex is at distance 1."""
    from rigidfold.pattern import Pattern

    xy = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [1.0, -1.0]])
    p = Pattern.from_faces(xy, np.array([[0, 1, 2], [1, 0, 3]]),
                           assignment={(0, 1): letter})
    X = np.c_[xy, np.zeros(4)]
    X[3] = apex
    return p, X


@pytest.mark.parametrize("letter", ["V", "M"])
def test_folded_through_kernel_at_the_crop_boundaries(letter, monkeypatch):
    """One crease, exactly at the boundaries that decide the verdict: at 90 deg either
    way (the cosine term exactly 0, the angle exactly ±pi/2: a valley read at -pi/2 is
    -pi/2 + 2 pi = 3pi/2, past pi by pi/2, depth = height x sin(pi/2) = 1; a mountain at
    +pi/2 stays pi/2, the crop's bound being strict there); folded flat onto face 0
    (exactly ±pi: past by 0, nothing); just past 180 deg by 1e-6 (depth sin(1e-6) > eps
    L = 2e-9: reported) and by 1e-10 (a candidate, past pi, but below it: not reported);
    200 and 250 deg through; and within range. The kernel's candidates and the checker's
    contacts are the numpy code's at each, and the verdicts are these."""
    sign = 1.0 if letter == "V" else -1.0            # a valley folds face 1 up (+z)
    kept = _counted_kernel(monkeypatch)

    def apex(deg: float) -> tuple[float, float, float]:
        t = np.radians(deg)
        return (1.0, -np.cos(t), sign * np.sin(t))

    # (apex of face 1, the kernel keeps the crease, expected FOLDED_THROUGH depth)
    cases = [((1.0, 0.0, -sign), True, 1.0 if letter == "V" else None),  # V -pi/2, M pi/2
             ((1.0, 0.0, sign), False, None),             # 90 deg the assigned way
             ((1.0, 1.0, 0.0), False, None),              # flat-folded: exactly ±pi
             ((1.0, -1.0, 0.0), False, None),             # flat
             (apex(180.0 + np.degrees(1e-6)), True, np.sin(1e-6)),
             (apex(180.0 + np.degrees(1e-10)), True, None),
             (apex(200.0), True, np.sin(np.radians(20.0))),
             (apex(250.0), True, np.sin(np.radians(70.0))),
             (apex(120.0), False, None)]
    for X3, candidate, want in cases:
        p, X = _hinge(letter, X3)
        pairs, depth, _, n_kept = _check_folded_through(monkeypatch, p, X,
                                                        ContactChecker(p), kept)
        assert n_kept == int(candidate), (letter, X3)
        if want is None:
            assert pairs.shape[0] == 0, (letter, X3)
        else:
            assert pairs.tolist() == [[0, 1]], (letter, X3)
            np.testing.assert_allclose(depth, [want], rtol=1e-8)
