"""The constraint solver end to end: valid, fitted, honest about failure (issue 3)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidfold import intersect
from rigidfold.constraints import cropped_fold_angles
from rigidfold.examples import example
from rigidfold.solve import SolveOptions, Status, solve
from rigidfold.tessellate import tessellate

# Surface vertices must end within this fraction of the target surface's mean edge length
# of their targets (Hausdorff distance). Measured: 0.9-1.7 % for two-coloured surfaces,
# about 7 % for digon tessellations (whose tucks are deeper).
FIT_FRACTION = 0.1


def assert_valid(surface, result, rho_lim=np.pi):
    p = result.pattern
    assert result.status is Status.CONVERGED, result.message
    assert result.success
    # developable: every interior angle sum is 2 pi
    assert np.abs(p.developability_residual).max() < 1e-10
    # every crease inside its M/V range and within the limit (read in its cropped range)
    rho = cropped_fold_angles(p, p.vertices_coords)
    a = p.edges_assignment
    slack = 1e-9
    assert (rho[a == "V"] >= -slack).all() and (rho[a == "V"] <= rho_lim + slack).all()
    assert (rho[a == "M"] <= slack).all() and (rho[a == "M"] >= -rho_lim - slack).all()
    # rigid panels stay planar
    assert np.abs(p.fold_angles[a == "J"]).max(initial=0.0) < 1e-9
    # no intersecting facets: the exact test, not the solver's own penalties
    contacts = intersect.find_intersections(p)
    assert not contacts.collides, contacts.counts()
    assert result.intersections["penetrating"] == 0
    # fitted: near the target surface
    assert result.hausdorff < FIT_FRACTION * surface.mean_edge_length


@pytest.mark.parametrize("spec, digons", [("saddle", None), ("dome", None), ("bell", None),
                                          ("wavy", None), ("quad-saddle", None),
                                          ("saddle:n=13", None), ("tri-tiling", True)])
def test_bundled_surfaces_solve_to_valid_fitted_sheets(spec, digons):
    surface = example(spec)
    assert surface.n_faces >= 96
    initial = tessellate(surface, scale=0.8, digons=digons)
    assert np.abs(initial.developability_residual).max() > 0.3  # far from developable
    result = solve(initial)
    assert_valid(surface, result)
    assert result.history[-1]["residual"]["developability"] < 1e-10
    # the fitting phase improved on the first feasible state
    fit0 = next(h["fitness"] for h in result.history if h["phase"] == "newton")
    assert result.fitness < fit0


def test_saddle_with_more_than_a_thousand_faces():
    surface = example("saddle:n=13")
    assert surface.n_faces >= 1000
    assert_valid(surface, solve(tessellate(surface, scale=0.8)))


def test_fold_limit_for_metal_holds_every_crease_at_or_below_it():
    surface = example("dome")
    lim = np.radians(160.0)
    result = solve(tessellate(surface, scale=0.8), SolveOptions(fold_limit=lim))
    assert_valid(surface, result, rho_lim=lim)
    assert result.history[-1]["active"]["fold_limit"] > 0  # the limit did bind
    rho = np.abs(cropped_fold_angles(result.pattern, result.x))
    assert rho.max() == pytest.approx(lim, abs=1e-8)


def test_resolving_a_solved_pattern_changes_nothing():
    result = solve(tessellate(example("saddle"), scale=0.8))
    again = solve(result.pattern)
    assert again.success
    assert np.abs(again.x - result.x).max() < 1e-9 * example("saddle").mean_edge_length


def test_far_from_developable_ends_not_converged_and_says_where():
    # a tall bump at a tiny scale: the tucks cannot close (paper Fig. 15)
    initial = tessellate(example("bell:c=2"), scale=0.2)
    result = solve(initial, SolveOptions(max_seconds=60))
    assert result.status in (Status.NOT_CONVERGED, Status.INVALID, Status.ITERATION_LIMIT)
    assert not result.success
    assert result.violations or result.intersections["penetrating"]
    assert "around (" in result.message
    json.dumps(result.to_json())  # the report serialises


def test_iteration_cap_is_an_answer():
    result = solve(tessellate(example("saddle"), scale=0.8), SolveOptions(max_iterations=2))
    assert result.status is Status.ITERATION_LIMIT and not result.success
    assert result.nit == 2


def test_solve_result_serialises_with_history_per_family():
    result = solve(tessellate(example("wavy"), scale=0.85))
    doc = json.loads(json.dumps(result.to_json()))
    assert doc["status"] == "converged" and doc["iterations"] == result.nit
    assert {"developability"} <= set(doc["history"][0]["residual"])
    assert doc["hausdorff_to_target"] == pytest.approx(result.hausdorff)
    # quadratic convergence of the first Newton phase: each residual at most ~ the square
    dev = [h["residual"]["developability"] for h in doc["history"]
           if h["phase"] == "developability"]
    assert dev[-1] < 1e-10 and len(dev) <= 8


def test_bad_options():
    from rigidfold.errors import InputError

    with pytest.raises(InputError, match="fold limit"):
        SolveOptions(fold_limit=0.0)
    with pytest.raises(InputError, match="fit weight"):
        SolveOptions(fit_weight=1.5)


def folded_strip(rho1: float, rho2: float):
    """Three unit squares in a row, folded by valleys rho1, rho2 about x = 1 and x = 2
    (each square two triangles with a J diagonal). No interior vertex: developable."""
    from rigidfold.pattern import Pattern

    nodes, pos, ang = [np.zeros(2)], np.zeros(2), 0.0
    for rho in (0.0, rho1, rho2):
        ang += rho
        pos = pos + np.array([np.cos(ang), np.sin(ang)])
        nodes.append(pos)
    V = np.array([[x, y, z] for x, z in nodes for y in (0.0, 1.0)])
    F = [f for k in range(3) for f in ([2 * k, 2 * k + 2, 2 * k + 3],
                                       [2 * k, 2 * k + 3, 2 * k + 1])]
    return Pattern.from_faces(V, F, assignment={(2, 3): "V", (4, 5): "V"},
                              default_assignment="J")


def test_a_global_penetration_is_separated():
    """Folded 170° twice, the third square passes through the first (non-adjacent facets
    the local constraints cannot see); the separation constraint, with the sides of an
    unpenetrated state of the same strip, resolves it."""
    bent = folded_strip(np.radians(170), np.radians(170))
    before = intersect.find_intersections(bent)
    assert len(before.penetrating) > 0
    assert (before.shared[before.kind == intersect.ContactKind.PENETRATING] == 0).all()
    reference = folded_strip(np.radians(120), np.radians(120)).vertices_coords
    assert not intersect.find_intersections(bent.with_coords(reference)).collides
    result = solve(bent, SolveOptions(fit=False), reference=reference)
    assert result.status is Status.CONVERGED, result.message
    assert result.history[-1]["active"]["separation"] > 0
    assert not intersect.find_intersections(result.pattern).collides
    # the squares stay planar panels (edge lengths are free in this method: only
    # developability, limits and intersections constrain the shape)
    assert np.abs(result.pattern.fold_angles[bent.edges_assignment == "J"]).max() < 1e-9


# ---------------------------------------------------------------------- failure hint
def _hinted_scale(message: str) -> float:
    import re

    m = re.search(r"try a (smaller|larger) --scale than [\d.]+ \(e\.g\. ([\d.]+)\)", message)
    assert m, message
    return float(m.group(2))


def test_failure_hint_names_the_scale_direction_that_converges():
    """Measured (issue 11): the dome fails at scale 1 and the hint said 'larger' (there
    is none: scale <= 1). The hint now says smaller, and the scale it suggests converges."""
    res = solve(tessellate(example("dome"), scale=1.0))
    assert res.status is not Status.CONVERGED
    assert "smaller --scale than 1" in res.message
    s = _hinted_scale(res.message)
    assert s < 1.0 and solve(tessellate(example("dome"), scale=s)).status is Status.CONVERGED


def test_a_capped_solve_says_to_raise_the_cap_not_to_change_the_scale():
    """A solve stopped by --max-seconds or --max-iterations says so and names that
    option; the scale advice is for designs that fail on their own."""
    from rigidfold.solve import SolveOptions

    pattern = tessellate(example("dome:n=2"), scale=0.8)
    res = solve(pattern, SolveOptions(max_iterations=1))
    assert res.status is Status.ITERATION_LIMIT
    assert "raise --max-iterations" in res.message and "--scale" not in res.message
    res = solve(pattern, SolveOptions(max_seconds=1e-3))
    assert res.status is Status.TIME_LIMIT
    assert "raise --max-seconds" in res.message and "--scale" not in res.message


@pytest.mark.slow
def test_failure_hint_at_a_small_scale_says_larger_and_that_converges():
    res = solve(tessellate(example("bell:c=2"), scale=0.2))
    assert res.status is not Status.CONVERGED and "larger --scale than 0.2" in res.message
    s = _hinted_scale(res.message)
    assert solve(tessellate(example("bell:c=2"), scale=s)).status is Status.CONVERGED


def _time_jumps_when(monkeypatch, phase: str):
    """A clock for rigidfold.solve that jumps 1e6 s ahead once an iteration of ``phase``
    has been logged (through the progress callback it returns): a cap reached there,
    deterministically."""
    import importlib
    import time as real

    solve_module = importlib.import_module("rigidfold.solve")

    state = {"offset": 0.0}

    class Clock:
        @staticmethod
        def perf_counter():
            return real.perf_counter() + state["offset"]

    monkeypatch.setattr(solve_module, "time", Clock)

    def progress(rec):
        if rec["phase"] == phase:
            state["offset"] = 1e6
    return progress


def test_time_cap_reached_while_fitting_is_the_outcome(monkeypatch):
    """Issue 18's bug: a design whose fitting ran into max_seconds reported 'converged'.
    The state kept is still valid (the exact test says so), but the solve did not finish:
    status 'time limit', success False, and the message says the cap was reached."""
    initial = tessellate(example("saddle:n=4"))
    free = solve(initial, SolveOptions(max_seconds=600))
    assert free.status is Status.CONVERGED
    assert any(h["phase"] == "fit" for h in free.history)      # it does fit
    progress = _time_jumps_when(monkeypatch, "fit")
    capped = solve(initial, SolveOptions(max_seconds=600), progress=progress)
    assert capped.status is Status.TIME_LIMIT and not capped.success, capped.message
    assert capped.message.startswith("time limit: the cap of 600 s was reached while "
                                     "fitting"), capped.message
    # the state kept is feasible: developable, no penetration (checked exactly)
    assert np.abs(capped.pattern.developability_residual).max() < 1e-9
    assert not intersect.find_intersections(capped.pattern).collides
    assert capped.fitness >= free.fitness - 1e-12      # it stopped early, never better


def test_iteration_cap_reached_while_fitting_is_the_outcome():
    """The same with the iteration cap: one iteration more than feasibility needs."""
    initial = tessellate(example("saddle:n=4"))
    free = solve(initial, SolveOptions(max_seconds=600))
    first_fit = next(h["iteration"] for h in free.history if h["phase"] == "fit")
    capped = solve(initial, SolveOptions(max_seconds=600, max_iterations=first_fit + 1))
    assert capped.status is Status.ITERATION_LIMIT and not capped.success, capped.message
    assert "iteration" in capped.message


def test_time_cap_before_feasibility_is_the_outcome(monkeypatch):
    progress = _time_jumps_when(monkeypatch, "developability")
    r = solve(tessellate(example("saddle:n=4")), SolveOptions(max_seconds=600),
              progress=progress)
    assert r.status is Status.TIME_LIMIT and not r.success
