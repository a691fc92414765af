"""ContactChecker (rigidfold.intersect): the check of many states of one sheet equals
find_intersections from scratch, state by state and bit for bit (pairs, kinds, shared
counts, depths, degenerate pairs), on random motions and on real fold paths."""

from __future__ import annotations

import numpy as np
import pytest

from rigidfold import linkage, motion
from rigidfold import motion_collisions as mc
from rigidfold.errors import InputError
from rigidfold.intersect import (ContactChecker, ContactKind, Contacts, candidate_pairs,
                                 find_intersections)
from rigidfold.pattern import Pattern


def assert_same(a: Contacts, b: Contacts) -> None:
    """Every field equal, exactly."""
    np.testing.assert_array_equal(a.pairs, b.pairs)
    np.testing.assert_array_equal(a.kind, b.kind)
    np.testing.assert_array_equal(a.shared, b.shared)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.degenerate, b.degenerate)
    assert a.eps == b.eps


def grid_pattern(n: int) -> Pattern:
    """n x n unit squares, each split by a J diagonal; the grid lines alternate V / M."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    xy = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    idx = i * (n + 1) + j
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    h = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)
    v = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1)
    pairs = np.concatenate([h, v, np.stack([a, c], 1)])
    letters = np.concatenate([np.where(j[:-1, :].ravel() % 2 == 0, "V", "M"),
                              np.where(i[:, :-1].ravel() % 2 == 0, "M", "V"),
                              np.full(a.size, "J")])
    return Pattern.from_faces(xy, faces, assignment=(pairs, letters))


def smooth_field(X: np.ndarray, rng: np.random.Generator, wavelength: float) -> np.ndarray:
    """A smooth random displacement of unit amplitude per mode (three modes)."""
    out = np.zeros_like(X)
    for _ in range(3):
        k = rng.normal(size=(3, 3)) * 2 * np.pi / wavelength
        out += np.sin(X @ k.T + rng.uniform(0, 2 * np.pi, 3))
    return out


# ============================================================================ random motion
@pytest.mark.parametrize("seed", range(4))
def test_random_motion_equals_find_intersections_at_every_state(seed):
    """A random walk of a crumpled grid whose amplitude rises and falls, so that pairs
    enter and leave the broad phase and go from separate to touching to penetrating and
    back; some states snapped to a coarse lattice (exact touching and coplanar cases), a
    face collapsed to a segment (degenerate), and the flat and flat-folded states. At
    every state: the checker's contacts are find_intersections', field by field."""
    rng = np.random.default_rng(seed)
    p = grid_pattern(6)
    check = ContactChecker(p)
    bare = ContactChecker((p.faces_vertices, p.n_vertices))
    apart = ContactChecker(p, include_adjacent=False)
    X0 = p.vertices_coords
    field = smooth_field(X0, rng, 6.0)
    kinds_seen: set[int] = set()
    candidate_sets: set[bytes] = set()
    states = [X0, np.where(X0 > 3, 6 - X0, X0)]        # flat, and folded flat in half twice
    amp = 0.0
    for k in range(40):
        amp = max(0.0, amp + rng.normal(0.0, 0.6))
        X = X0 + amp * field + 0.05 * rng.normal(size=X0.shape)
        if k % 5 == 0:
            X = np.round(X * 2) / 2                     # on a lattice: exact contacts
        if k % 7 == 0:
            f = p.faces_vertices[rng.integers(p.n_faces)]
            X[f[2]] = 0.5 * (X[f[0]] + X[f[1]])         # a zero-area face
        states.append(X)
    for X in states:
        ref = find_intersections(p.with_coords(X))
        assert_same(check(X), ref)
        assert_same(bare(X), find_intersections(X, p.faces_vertices))
        assert_same(apart(X), find_intersections(p.with_coords(X), include_adjacent=False))
        kinds_seen |= set(ref.kind.tolist())
        L = np.linalg.norm(np.diff(X[p.faces_vertices], axis=1, append=X[
            p.faces_vertices][:, :1]), axis=2).max()
        candidate_sets.add(candidate_pairs(X, p.faces_vertices, pad=1e-9 * L).tobytes())
    # the walk is not vacuous: every kind occurs and the candidates change
    assert {ContactKind.PENETRATING, ContactKind.TOUCHING,
            ContactKind.COPLANAR_OVERLAP} <= kinds_seen
    assert len(candidate_sets) > 20
    assert check.calls == len(states)


def test_folded_through_creases_equal_find_intersections():
    """States rebuilt from fold angles past ±180° on some M/V creases (what only the
    assignment reveals) and within range on others."""
    p = grid_pattern(3)
    rng = np.random.default_rng(7)
    check = ContactChecker(p)
    a = p.edges_assignment
    sign = np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))
    through = 0
    for _ in range(12):
        rho = sign * rng.uniform(0.0, np.radians(220.0), p.n_edges)
        X = linkage.fold_coords(p, rho)
        ref = find_intersections(p.with_coords(X))
        assert_same(check(X), ref)
        through += int((ref.kind == ContactKind.FOLDED_THROUGH).sum())
    assert through > 0


def test_checker_input_errors_and_empty_sheets():
    p = grid_pattern(2)
    check = ContactChecker(p)
    with pytest.raises(InputError, match="rows"):
        check(np.zeros((3, 3)))
    with pytest.raises(InputError, match="not finite"):
        check(np.full((p.n_vertices, 3), np.nan))
    with pytest.raises(InputError, match="eps"):
        ContactChecker(p, eps=1.0)
    one = ContactChecker((np.array([[0, 1, 2]]), 3))
    assert len(one(np.eye(3))) == 0 and one(np.eye(3)).degenerate.shape == (0, 2)


def test_the_padded_broad_phase_decides_the_degenerate_list():
    """A zero-area face 1.5 pads away from another face (pad = eps x the longest edge):
    within the two pads, so find_intersections lists the pair as degenerate; so must the
    checker (a smaller pad would lose it)."""
    eps = 1e-9
    F = np.array([[0, 1, 2], [3, 4, 5]])
    V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0],
                  [1.0, 0, 0], [2, 0, 0], [3, 0, 0]])          # face 1: a segment
    V[3:, 0] += 1.5 * eps * 2.0                               # longest edge: 2 (face 1)
    ref = find_intersections(V, F, eps=eps)
    assert ref.degenerate.tolist() == [[0, 1]]
    assert_same(ContactChecker((F, 6), eps=eps)(V), ref)
    V[3:, 0] += 1.0 * eps * 2.0                               # now 2.5 pads: no pair
    assert find_intersections(V, F, eps=eps).degenerate.shape == (0, 2)
    assert_same(ContactChecker((F, 6), eps=eps)(V), find_intersections(V, F, eps=eps))


def test_the_broad_phase_separates_stacked_layers_along_their_thin_axis():
    """A sheet folded almost flat is a stack of thin layers: the sweep must still return
    exactly the overlapping boxes (brute force), whichever axes it sweeps."""
    rng = np.random.default_rng(3)
    p = grid_pattern(8)
    X = p.vertices_coords.copy()
    X[:, :2] = np.where(X[:, :2] > 4, 8 - X[:, :2], X[:, :2])      # four layers
    X[:, 2] = 1e-3 * (p.vertices_coords[:, 0] > 4) + 2e-3 * (p.vertices_coords[:, 1] > 4)
    X += 1e-5 * rng.normal(size=X.shape)
    T = X[p.faces_vertices]
    lo, hi = T.min(axis=1), T.max(axis=1)
    ok = ((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :])).all(2)
    i, j = np.nonzero(np.triu(ok, 1))
    np.testing.assert_array_equal(candidate_pairs(X, p.faces_vertices),
                                  np.stack([i, j], 1))


# ============================================================================ real paths
def _comparing(calls: list[int]):
    """A path checker that is ContactChecker and asserts, at every state, that it equals
    find_intersections from scratch."""
    def factory(pattern: Pattern, eps: float):
        fast = ContactChecker(pattern, eps=eps, include_adjacent=True)

        def check(X: np.ndarray) -> Contacts:
            c = fast(X)
            assert_same(c, mc._contacts(pattern, X, eps))
            calls.append(len(c))
            return c
        return check
    return factory


def _from_scratch(pattern: Pattern, eps: float):
    return lambda X: mc._contacts(pattern, X, eps)


def _same_report(a: mc.FoldReport, b: mc.FoldReport) -> None:
    assert a.status is b.status and a.message == b.message
    assert a.first_collision == b.first_collision
    assert a.checks == b.checks
    np.testing.assert_array_equal(a.touching, b.touching)
    np.testing.assert_array_equal(a.coplanar, b.coplanar)
    np.testing.assert_array_equal(a.path.fold_angles, b.path.fold_angles)


def test_a_colliding_path_gives_the_from_scratch_report(monkeypatch):
    """The strip whose third square passes through the first (test_motion_collisions):
    every state equal, and the report (first collision: pairs, kinds, fraction, bracket;
    tallies; checks) the same as with find_intersections from scratch."""
    from tests.test_motion_collisions import strip_of_three_squares

    p = strip_of_three_squares()
    target = np.where(p.edges_assignment == "V", np.radians(175.0), 0.0)
    calls: list[int] = []
    monkeypatch.setattr(mc, "_contact_checker", _comparing(calls))
    rep = mc.fold_with_collisions(p, to=1.0, target=target)
    monkeypatch.setattr(mc, "_contact_checker", _from_scratch)
    ref = mc.fold_with_collisions(p, to=1.0, target=target)
    assert rep.status is motion.FoldStatus.COLLISION
    _same_report(rep, ref)
    assert len(calls) == rep.checks


def test_a_miura_sheet_of_1k_faces_every_state_equal(monkeypatch):
    """The benchmark's Miura sheet (968 faces) from flat towards flat-folded, 40 steps:
    every keyframe, subdivision and bisection state compared."""
    from benchmarks.bench_kinematics import miura

    p = miura(22, 22)
    calls: list[int] = []
    monkeypatch.setattr(mc, "_contact_checker", _comparing(calls))
    opts = motion.FoldOptions(max_steps=40, compute_dof=False, monitor_rank=False)
    rep = mc.fold_with_collisions(p, to=1.0, options=opts)
    assert len(calls) == rep.checks > rep.path.n_keyframes


def test_corpus_waterbomb_every_state_equal_and_same_report(corpus, monkeypatch):
    """Origami Simulator's waterbomb collides (its borders meet): the same first
    collision and tallies as from scratch, every state equal on the way."""
    from rigidfold.svgread import read_svg

    imp = read_svg(corpus / "origamisimulator" / "waterbomb.svg")
    p, target = imp.pattern, np.radians(imp.fold_angles_deg)
    opts = motion.FoldOptions(held="", stiff="J", max_steps=2000)
    calls: list[int] = []
    monkeypatch.setattr(mc, "_contact_checker", _comparing(calls))
    rep = mc.fold_with_collisions(p, to=1.0, target=target, start="flat", options=opts)
    monkeypatch.setattr(mc, "_contact_checker", _from_scratch)
    ref = mc.fold_with_collisions(p, to=1.0, target=target, start="flat", options=opts)
    assert rep.status is motion.FoldStatus.COLLISION
    _same_report(rep, ref)
    assert len(calls) == rep.checks


def test_a_saddle_design_folded_flat_every_state_equal(monkeypatch):
    """`rigidfold design --example saddle:n=3 --scale 0.8`, unfolded to flat: no
    collision, every state equal."""
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    result = solve(tessellate(example("saddle:n=3"), scale=0.8))
    assert result.success, result.message
    calls: list[int] = []
    monkeypatch.setattr(mc, "_contact_checker", _comparing(calls))
    rep = mc.fold_with_collisions(result.pattern, to=0.0)
    assert rep.first_collision is None and rep.status is motion.FoldStatus.REACHED
    assert len(calls) == rep.checks > rep.path.n_keyframes


def test_the_polish_judges_trials_by_closure_which_is_evaluates_residual():
    """motion_collisions' polish computes a trial's residual with Linkage.closure and
    the Jacobian with Linkage.evaluate only where a step follows; that keeps its states
    those of the polish that called evaluate every time only while the two give the
    same residual vector and loop residual, to the bit."""
    from benchmarks.bench_kinematics import miura

    p = miura(6, 6)
    L = linkage.linkage(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        rho = rng.uniform(-2.0, 2.0, p.n_edges)
        g, res = L.closure(rho)
        g2, _, res2 = L.evaluate(rho)
        np.testing.assert_array_equal(g, g2)
        assert res == res2


@pytest.mark.parametrize("history", [0, 2])
def test_interpolated_states_are_on_the_loops_and_near_their_chord(history):
    """The states checked between keyframes (fold_with_collisions' interpolation, its
    chord-then-Newton polish), from the linear start and from the cubic one through the
    two keyframes before: loop residual at polish_tol, rebuilt coordinates isometric,
    and a small change from the linear interpolation of the fold angles (measured at
    most 0.0082 of the gap on this path)."""
    from benchmarks.bench_kinematics import miura

    p = miura(8, 8)
    o = mc.CollisionOptions()
    path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
        max_steps=30, compute_dof=False, monitor_rank=False))
    states = mc._States(p)
    seen = 0
    for k in range(1, path.n_keyframes):
        a, b = path.fold_angles[k - 1], path.fold_angles[k]
        gap = float(np.abs(b - a).max())
        if gap <= o.max_check_step:
            continue
        interp = mc._Interpolator(p, a, b, path.fraction[k - 1], path.fraction[k], o,
                                  states,
                                  before=tuple(path.fold_angles[max(k - 1 - history, 0):k - 1])
                                  if history else ())
        for t in (0.25, 0.5, 0.75):
            rho, X, res, iso = interp.state(t)
            assert res <= o.polish_tol, (k, t, res)
            assert iso <= 1e-9, (k, t, iso)
            off = float(np.abs(rho - ((1 - t) * a + t * b)).max())
            assert off < 0.02 * gap, (k, t, off, gap)      # measured <= 0.0082
            seen += 1
    assert seen >= 6


def test_cubic_start_is_closer_to_the_loops_than_the_linear_one():
    """The polish's start through the keyframes before a gap (fold_with_collisions
    passes the two before it): on a Miura fold its loop residual is lower than the
    linear start's (measured 6-9x at 1k faces) wherever the path has two keyframes
    before the gap, and the polished states of both starts are the same states to well
    inside the chord error of a gap."""
    from benchmarks.bench_kinematics import miura

    p = miura(22, 22)
    o = mc.CollisionOptions()
    path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
        max_steps=30, compute_dof=False, monitor_rank=False))
    R = path.fold_angles
    seen = 0
    for k in range(3, path.n_keyframes):
        gap = float(np.abs(R[k] - R[k - 1]).max())
        if gap <= o.max_check_step:
            continue
        cubic = mc._Interpolator(p, R[k - 1], R[k], 0.0, 1.0, o, before=(R[k - 3], R[k - 2]))
        linear = mc._Interpolator(p, R[k - 1], R[k], 0.0, 1.0, o)
        L = cubic.L
        for t in (1 / 3, 0.5, 2 / 3):
            _, r_cubic = L.closure(cubic._start(t))
            _, r_linear = L.closure(linear._start(t))
            assert r_cubic < r_linear / 3, (k, t, r_cubic, r_linear)
            rc, rl = cubic.state(t)[0], linear.state(t)[0]
            assert np.abs(rc - rl).max() < 0.01 * gap, (k, t, np.abs(rc - rl).max(), gap)
            seen += 1
    assert seen >= 6


def test_polynomial_start_takes_no_sign_its_ends_do_not_have():
    """Through keyframes where a crease rose fast then slowed down, the cubic would dip
    below zero inside the gap for a crease that stays >= 0 at both ends: that crease
    starts linear; creases the ends do not move stay where they are; the others follow
    the polynomial, which reproduces angles that change linearly in chord length."""
    from benchmarks.bench_kinematics import miura

    p = miura(3, 3)
    inner = np.flatnonzero(p.edges_faces[:, 1] >= 0)
    e0, e1, e2 = inner[:3]
    n = p.n_edges

    def state(v0, v1, v2):
        r = np.zeros(n)
        r[[e0, e1, e2]] = v0, v1, v2
        return r
    # e0: 1.0, 0.2, 0.0, 0.05 (a polynomial through these dips below 0 between the
    # last two); e1: held at 0.3; e2: linear in the chord parameter
    nodes = [state(1.0, 0.3, 0.0), state(0.2, 0.3, 0.1), state(0.0, 0.3, 0.2),
             state(0.05, 0.3, 0.3)]
    interp = mc._Interpolator(p, nodes[2], nodes[3], 0.0, 1.0, mc.CollisionOptions(),
                              before=tuple(nodes[:2]))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(nodes, axis=0), axis=1))])

    def cubic(values, x):                       # Lagrange through the chord parameters
        return sum(v * np.prod([(x - s[j]) / (s[i] - s[j]) for j in range(4) if j != i])
                   for i, v in enumerate(values))
    dipped = 0
    for t in np.linspace(0.05, 0.95, 19):
        start = interp._start(t)
        lin = (1 - t) * nodes[2] + t * nodes[3]
        c0 = cubic([r[e0] for r in nodes], s[2] + t * (s[3] - s[2]))
        if c0 < 0:
            assert start[e0] == lin[e0]
            dipped += 1
        else:
            assert start[e0] == pytest.approx(c0, abs=1e-15)
        assert start[e1] == pytest.approx(0.3, abs=1e-15)
        assert start[e2] == pytest.approx(cubic([r[e2] for r in nodes],
                                                s[2] + t * (s[3] - s[2])), abs=1e-15)
        assert (start[np.setdiff1d(np.arange(n), [e0, e1, e2])] == 0.0).all()
    assert 3 <= dipped < 19
    # without the dip the polynomial is used: e0 decreasing evenly, e2 accelerating
    nodes = [state(0.3, 0.3, 0.0), state(0.2, 0.3, 0.01), state(0.1, 0.3, 0.04),
             state(0.0, 0.3, 0.09)]
    interp = mc._Interpolator(p, nodes[2], nodes[3], 0.0, 1.0, mc.CollisionOptions(),
                              before=tuple(nodes[:2]))
    start = interp._start(0.5)
    lin = 0.5 * (nodes[2] + nodes[3])
    assert start[e2] < lin[e2]          # the acceleration: below the chord
    assert 0.0 <= start[e0] and start[e1] == pytest.approx(0.3, abs=1e-15)
