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


@pytest.mark.parametrize("spec, digons", [("saddle", None), ("quad-saddle", None),
                                          ("tri-tiling", True)])
def test_developability_assembly_is_bitwise_the_reference(spec, digons):
    p = _design(spec, digons=digons)
    fast = cons.DevelopabilityAssembly(p)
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
    assert np.abs(new.x - ref.x).max() <= 1e-12 * L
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
