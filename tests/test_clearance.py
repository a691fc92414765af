"""Tests of rigidfold.clearance: triangle distances and thick-sheet clashes.

Exact values come from the geometry in comments; random pairs are checked against a dense
barycentric sampler (its minimum is an upper bound of the exact distance, within the
sampling spacing of it).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from rigidfold.clearance import Clashes, thick_clashes, triangle_distances
from rigidfold.errors import InputError
from rigidfold.intersect import ContactKind, find_intersections

from conftest import grid_triangles


def two(A, B):
    V = np.vstack([np.asarray(A, float), np.asarray(B, float)])
    return V, np.array([[0, 1, 2], [3, 4, 5]])


def samples(T, n):
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
    m = i + j <= n
    u, v = i[m] / n, j[m] / n
    return T[0] + u[:, None] * (T[1] - T[0]) + v[:, None] * (T[2] - T[0])


# ============================================================================ distances
def test_random_pairs_against_sampler():
    rng = np.random.default_rng(7)
    n = 40
    for _ in range(60):
        A = rng.standard_normal((3, 3))
        B = rng.standard_normal((3, 3)) + rng.uniform(0, 3) * rng.standard_normal(3)
        V, F = two(A, B)
        exact = triangle_distances(V, F, [[0, 1]])[0]
        sampled = cdist(samples(A, n), samples(B, n)).min()
        spacing = (np.ptp(A, axis=0).max() + np.ptp(B, axis=0).max()) * 2 / n
        assert sampled >= exact - 1e-12
        assert sampled - exact <= spacing


def test_parallel_offset_triangles():
    A = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
    for h in (1e-6, 0.5, 3.0):
        V, F = two(A, A + [0.1, 0.1, h])
        assert triangle_distances(V, F, [[0, 1]])[0] == pytest.approx(h, rel=1e-12)


def test_crossing_triangles_distance_zero():
    # two unit triangles linked like a chain (intersect.py's doctest): they cross
    V = np.array([[-1., 0, -1], [1, 0, -1], [0, 0, 1],
                  [0., -1, 0.2], [0, 1, 0.2], [0, 0, -2]])
    F = np.array([[0, 1, 2], [3, 4, 5]])
    assert triangle_distances(V, F, [[0, 1]])[0] == 0.0
    assert find_intersections(V, F).kind.tolist() == [ContactKind.PENETRATING]


def test_skew_edges_analytic():
    # edge of A on the x-axis, edge of B parallel to the y-axis at height h, crossing over
    # each other's middle: distance h (the closest points are edge interiors, not vertices
    # or faces: the triangles open away from each other)
    h = 0.3
    A = [[-1., 0, 0], [1, 0, 0], [0, 0, -1]]
    B = [[0., -1, h], [0, 1, h], [0, 0, h + 1]]
    V, F = two(A, B)
    assert triangle_distances(V, F, [[0, 1]])[0] == pytest.approx(h, rel=1e-14)
    # B's edge turned by 0.7 rad about the z-axis: skew lines at angle 0.7, still h apart
    c, s = np.cos(0.7), np.sin(0.7)
    B2 = [[-c, -s, h], [c, s, h], [0, 0, h + 1]]
    V, F = two(A, B2)
    assert triangle_distances(V, F, [[0, 1]])[0] == pytest.approx(h, rel=1e-14)


def test_vertex_on_face_and_shared_vertex_zero():
    A = [[0., 0, 0], [4, 0, 0], [0, 4, 0]]
    V, F = two(A, [[1., 1, 0], [2, 1, 1], [1, 2, 1]])     # a vertex resting on A
    assert triangle_distances(V, F, [[0, 1]])[0] == 0.0
    V, F = two(A, [[1., 1, 2], [2, 1, 3], [1, 2, 3]])     # that vertex lifted by 2
    assert triangle_distances(V, F, [[0, 1]])[0] == pytest.approx(2.0)


def test_many_pairs_chunked_matches_single():
    V, F = grid_triangles(12, 12, np.random.default_rng(3), z=0.4)
    rng = np.random.default_rng(4)
    pairs = rng.integers(0, F.shape[0], size=(20000, 2))
    d = triangle_distances(V, F, pairs)
    idx = rng.integers(0, pairs.shape[0], size=30)
    for k in idx:
        assert d[k] == triangle_distances(V, F, pairs[k:k + 1])[0]
    assert np.all(d[pairs[:, 0] == pairs[:, 1]] == 0)


def test_bad_input():
    V, F = two(np.eye(3), np.eye(3) + 2)
    with pytest.raises(InputError):
        triangle_distances(V, F, [[0, 2]])
    with pytest.raises(InputError):
        thick_clashes(V, F, -0.1)
    with pytest.raises(InputError):
        thick_clashes(V, F, 0.1, inset=float("nan"))


# ============================================================================ thick clashes
def test_flat_grid_clean_after_inset():
    V, F = grid_triangles(10, 8)
    c = thick_clashes(V, F, 0.01)
    assert isinstance(c, Clashes) and len(c) == 0 and not c.collides
    # without inset every vertex-adjacent pair of the flat grid would clash
    assert len(thick_clashes(V, F, 0.01, inset=0.0)) > 0


def test_parallel_non_adjacent_threshold():
    A = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
    V, F = two(A, A + [0, 0, 0.5])
    c = thick_clashes(V, F, 0.6)
    assert c.pairs.tolist() == [[0, 1]] and c.shared.tolist() == [0]
    assert c.distance[0] == pytest.approx(0.5) and c.depth[0] == pytest.approx(0.1)
    assert len(thick_clashes(V, F, 0.4)) == 0
    assert len(thick_clashes(V, F, 0.0)) == 0


def fan(rho):
    """Three 60° sectors around the origin (unit radius); the outer two folded by ``rho``
    about their creases with the middle one, towards +z. Faces 0 and 2 share only the
    origin; their free edges meet (zero thickness) at cos(rho) = -1/3."""
    ang = np.radians([0, 60, 120, 180])
    P = np.stack([np.cos(ang), np.sin(ang), np.zeros(4)], axis=1)

    def rot(x, u, a):                        # Rodrigues, about the unit axis u
        return x * np.cos(a) + np.cross(u, x) * np.sin(a) + u * (u @ x) * (1 - np.cos(a))

    p0 = rot(P[0], P[1], -rho)               # P[1] x P[0] is -z: rotate by -rho → +z
    p3 = rot(P[3], P[2], rho)
    V = np.vstack([[0, 0, 0], p0, P[1], P[2], p3])
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    return V, F


def test_fan_geometry():
    rho0 = np.arccos(-1 / 3)
    V, F = fan(0.5)
    assert V[1, 2] > 0 and V[4, 2] > 0
    V, F = fan(rho0)
    assert np.allclose(V[1], V[4], atol=1e-12)              # the free edges coincide


def first(pred, grid):
    for r in grid:
        if pred(r):
            return r
    return None


def test_thick_fan_clashes_before_zero_thickness_penetration():
    rho0 = np.arccos(-1 / 3)                                 # 109.47°
    grid = np.radians(np.arange(0.0, 179.0, 0.25))

    def pen(r):
        V, F = fan(r)
        c = find_intersections(V, F)
        return bool((c.kind == ContactKind.PENETRATING).any())

    def clash(t):
        def f(r):
            V, F = fan(r)
            c = thick_clashes(V, F, t)
            assert c.pairs.tolist() in ([], [[0, 2]])       # edge-adjacent: skipped
            return c.collides
        return f

    r_zero = first(pen, grid)
    assert r_zero is not None and rho0 < r_zero < rho0 + np.radians(0.5)
    assert first(clash(0.01), np.radians(np.arange(0.0, 10.0, 0.25))) is None  # ~flat
    # Default inset (= t): near the shared vertex the fan is a cone and the inset scales
    # with t, so the corner criterion is scale-free (inset corners closer than t iff the
    # corner bisectors are less than 60° apart): the same, early, angle for every small t.
    corner = [first(clash(t), grid) for t in (0.005, 0.02, 0.08)]
    assert corner[0] is not None and corner[0] < r_zero - np.radians(20)
    assert corner[0] == corner[1] == corner[2]
    for r in corner[:1]:
        V, F = fan(r)
        assert not (find_intersections(V, F).kind == ContactKind.PENETRATING).any()

    # A fixed corner clearance: the free edges govern, and a thicker sheet clashes
    # strictly earlier, never later than the zero-thickness penetration.
    def clash_fixed(t):
        return lambda r: thick_clashes(*fan(r), t, inset=0.14).collides

    prev = r_zero
    for t in (0.02, 0.08, 0.12):
        r_t = first(clash_fixed(t), grid)
        assert r_t is not None and r_t < prev
        V, F = fan(r_t)
        assert not (find_intersections(V, F).kind == ContactKind.PENETRATING).any()
        prev = r_t
    assert first(clash_fixed(1e-4), grid) <= r_zero


def test_corners_at_a_hinge_are_the_creases_fold_angle_not_a_clash():
    """A quad panel (two triangles, J diagonal) hinged to a triangle along a crease and
    folded over it: the quad's far triangle meets the triangle only at the hinge's end
    vertex. Face by face that pair "clashed" from 120°; given the panels and hinges it is
    the crease's business (its fold angle), as the edge-adjacent pair is. With the
    diagonal a crease instead (three panels), the pair is no longer hinged at that vertex
    and is still reported."""
    from rigidfold.clearance import panel_hinges

    ev = np.array([[0, 1], [1, 2], [0, 2], [2, 3], [0, 3], [1, 4], [0, 4]])
    ef = np.array([[0, 2], [0, -1], [0, 1], [1, -1], [1, -1], [2, -1], [2, -1]])
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    for deg in (120, 150, 170):
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        V = np.array([[0, 0, 0], [1, 0, 0], [1, c, s], [0, c, s], [0.5, -1, 0]])
        assert thick_clashes(V, F, 0.05).pairs.tolist() == [[1, 2]], deg
        panels, hinges = panel_hinges(F, ev, ef, ["M", "B", "J", "B", "B", "B", "B"])
        assert panels.tolist() == [0, 0, 1]
        assert len(thick_clashes(V, F, 0.05, panels=panels, hinges=hinges)) == 0, deg
        panels, hinges = panel_hinges(F, ev, ef, ["M", "B", "V", "B", "B", "B", "B"])
        assert thick_clashes(V, F, 0.05, panels=panels,
                             hinges=hinges).pairs.tolist() == [[1, 2]], deg


def test_fold_thickness_with_a_unit_is_converted_by_the_patterns_unit(tmp_path, capsys):
    """``fold --thickness 0.5mm`` on a pattern drawn in cm is ``--thickness 0.05`` on it
    and clashes where 0.5 does on the same pattern in mm (the first clash at the same path
    fraction); fold.json records the thickness in the pattern's unit and as typed. A
    unitless FOLD file refuses a thickness with a unit (exit 2, naming the file, nothing
    written) and takes a bare number."""
    import json

    from conftest import CORPUS
    from rigidfold.cli import main

    mm = tmp_path / "sb_mm.fold"
    assert main(["import", str(CORPUS / "origamisimulator" / "squareBase.svg"), "-o",
                 str(mm), "-q"]) == 0
    doc = json.loads(mm.read_text())
    assert doc.get("frame_unit") == "mm"
    doc["frame_unit"] = "cm"
    doc["vertices_coords"] = [[c / 10 for c in v] for v in doc["vertices_coords"]]
    cm = tmp_path / "sb_cm.fold"
    cm.write_text(json.dumps(doc))

    runs = {}
    for name, src, t in (("mm", mm, "0.5"), ("cm", cm, "0.5mm"), ("cm_in", cm, "0.0196850in")):
        out = tmp_path / name
        assert main(["fold", str(src), "--thickness", t, "-o", str(out), "-q"]) == 3
        runs[name] = json.loads((out / "fold.json").read_text())
    assert runs["mm"]["thickness"] == {"value": 0.5, "unit": "mm", "given": "0.5"}
    assert runs["cm"]["thickness"]["unit"] == "cm"
    assert runs["cm"]["thickness"]["value"] == pytest.approx(0.05, rel=1e-12)
    first = runs["mm"]["first_collision"]
    assert first is not None and 0.05 < first["fraction"] < 0.95
    for name in ("cm", "cm_in"):
        assert runs[name]["first_collision"]["fraction"] == pytest.approx(
            first["fraction"], abs=1e-3), name

    unitless = tmp_path / "box.fold"
    unitless.write_bytes((CORPUS / "fold-spec" / "box.fold").read_bytes())
    capsys.readouterr()
    assert main(["fold", str(unitless), "--thickness", "0.5mm", "-o",
                 str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "box.fold" in err and "--thickness" in err and "not a length" in err
    assert not (tmp_path / "nope").exists()
