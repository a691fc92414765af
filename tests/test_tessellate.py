"""The star-tuck generator: exactness, counts, topology, M/V against geometry."""

import numpy as np
import pytest

from rigidfold.constraints import cropped_fold_angles
from rigidfold.errors import InputError
from rigidfold.examples import example
from rigidfold.mesh import surface_from_arrays
from rigidfold.tessellate import tessellate, tuck_topology

# the four exact cases of METHOD.md §2.2: (example, digons, n at interior vertices)
EXACT_CASES = [
    ("tri-tiling", False, 3),    # degree 6, two-coloured
    ("square-tiling", True, 4),  # degree 4 -> 8 with digons
    ("hex-tiling", True, 3),     # degree 3 -> 6 with digons
    ("tri-tiling", True, 6),     # degree 6 -> 12 with digons
]
CURVED = ["saddle", "dome", "bell", "wavy", "quad-saddle"]


def interior_degree(surface):
    he = surface.halfedges
    N = surface.vertices.shape[0]
    boundary = np.zeros(N, bool)
    boundary[he.origin[he.twin < 0]] = True
    deg = np.bincount(he.edges_vertices.ravel(), minlength=N)
    return deg, boundary


@pytest.mark.parametrize("name, digons, n", EXACT_CASES)
@pytest.mark.parametrize("size", [2, 3, 5])
def test_regular_tilings_are_exactly_developable_at_scale_one(name, digons, n, size):
    surface = example(f"{name}:n={size}")
    p = tessellate(surface, scale=1.0, digons=digons or None)
    assert p.meta["generator"]["digons"] is digons
    assert p.interior_vertices.size > 0
    assert np.abs(p.developability_residual).max() < 1e-12
    # the default depth is l cot(pi/n): every star triangle is right-angled at its copy
    deg, boundary = interior_degree(surface)
    assert set((deg[~boundary] * (1 if digons else 0.5)).tolist()) <= {n}


@pytest.mark.parametrize("name, digons, n", EXACT_CASES)
def test_shrinking_breaks_developability(name, digons, n):
    p = tessellate(example(f"{name}:n=3"), scale=0.8, digons=digons or None)
    assert np.abs(p.developability_residual).max() > 0.1


@pytest.mark.parametrize("spec, digons", [(f"{name}:n=3", d) for name, d, _ in EXACT_CASES]
                         + [(name, None) for name in CURVED] + [("dome", True)])
def test_counts_follow_the_construction(spec, digons):
    surface = example(spec)
    topo = tuck_topology(surface, digons=digons)
    p = tessellate(surface, scale=0.8, digons=digons)
    deg, boundary = interior_degree(surface)
    N = surface.vertices.shape[0]
    splits = np.bincount(topo.gaps_vertex, minlength=N)
    copies = np.bincount(topo.copies_vertex, minlength=N)
    # interior vertex of degree 2n (after digons): n splits, n copies, one pivot, 2n star triangles
    two_n = deg * (2 if topo.digons else 1)
    assert np.array_equal(splits[~boundary], two_n[~boundary] // 2)
    assert np.array_equal(copies[~boundary], two_n[~boundary] // 2)
    # boundary vertex: an open chain of splits + 1 copies
    assert np.array_equal(copies[boundary], splits[boundary] + 1)
    assert np.array_equal(topo.pivots_vertex, np.flatnonzero(splits > 0))
    # totals
    F_in = surface.faces.shape[0]
    k = (surface.faces >= 0).sum(1)
    E_inner = int((surface.halfedges.edges_halfedges[:, 1] >= 0).sum())
    slots = E_inner * (2 if topo.digons else 1)
    assert topo.gaps_vertex.size == slots
    assert p.n_vertices == copies.sum() + topo.pivots_vertex.size
    assert p.n_faces == (k - 2).sum() + 2 * slots
    assert (p.faces_role == "surface").sum() == (k - 2).sum()
    # 2n star triangles around every interior pivot
    C = topo.n_copies
    tuck = p.faces_vertices[p.faces_role == "tuck"]
    per_pivot = np.bincount(tuck[:, 0] - C, minlength=topo.pivots_vertex.size)
    assert (tuck[:, 0] >= C).all()
    assert np.array_equal(per_pivot, 2 * splits[topo.pivots_vertex])
    # the Euler characteristic is the input's (a disk)
    assert p.euler_characteristic == surface.euler_characteristic == 1
    assert F_in > 0


@pytest.mark.parametrize("spec", ["tri-tiling:n=3", "square-tiling:n=3", "hex-tiling:n=2",
                                  *CURVED])
@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_every_input_face_appears_once_scaled_about_its_centroid(spec, scale):
    surface = example(spec)
    topo = tuck_topology(surface)
    p = tessellate(surface, scale=scale)
    he = surface.halfedges
    V = surface.vertices
    F, K = surface.faces.shape
    rows = np.full((F, K), -1)
    rows[he.face, he.corner] = topo.corners_copy
    # one surface polygon per input face, on distinct copies of its own vertices
    assert len({tuple(sorted(r[r >= 0])) for r in rows}) == F
    assert np.array_equal(topo.copies_vertex[rows[rows >= 0]], surface.faces[surface.faces >= 0])
    # each corner: centroid + s (v - centroid); a copy sits at the mean over its faces
    deg = (surface.faces >= 0).sum(1)
    cen = np.array([V[f[f >= 0]].mean(0) for f in surface.faces])
    scaled = cen[he.face] + scale * (V[he.origin] - cen[he.face])
    for c in range(0, topo.n_copies, max(1, topo.n_copies // 50)):
        expect = scaled[topo.corners_copy == c].mean(0)
        assert np.allclose(p.vertices_coords[c], expect, atol=1e-12)
    if scale == 1.0:  # the polygon is the input face itself
        assert np.allclose(p.vertices_coords[rows[rows >= 0]], V[surface.faces[surface.faces >= 0]])
    # the surface triangles are exactly the fan triangulation of those polygons
    surf = p.faces_vertices[p.faces_role == "surface"]
    fan = [[r[0], r[i], r[i + 1]] for r, d in zip(rows, deg) for i in range(1, d - 1)]
    assert np.array_equal(surf, np.array(fan))


@pytest.mark.parametrize("spec, digons", [("tri-tiling:n=4", None), ("tri-tiling:n=4", True),
                                          ("square-tiling:n=4", None), ("hex-tiling:n=3", None)]
                         + [(name, None) for name in CURVED] + [("saddle", True)])
@pytest.mark.parametrize("scale", [0.95, 0.9, 0.8, 0.6])
def test_fold_angle_signs_agree_with_assignment(spec, digons, scale):
    p = tessellate(example(spec), scale=scale, digons=digons)
    # read each crease in its assignment's cropped range (METHOD.md §3 item 3): a mountain
    # folded a little past -180° is still a mountain, not a valley at +179°
    rho, a = cropped_fold_angles(p, p.vertices_coords), p.edges_assignment
    big = np.abs(rho) > 1e-6
    assert ((a == "M") | (a == "V")).sum() > 0
    assert not (big & (a == "M") & (rho > 0)).any()
    assert not (big & (a == "V") & (rho < 0)).any()
    # J diagonals of rigid panels and B edges carry no fold; every interior edge is M, V or J
    inner = p.edges_faces[:, 1] >= 0
    assert set(np.unique(a[inner])) <= {"M", "V", "J"}
    assert (a[~inner] == "B").all()


def test_pivots_lie_behind_the_front_at_the_default_depth():
    surface = example("dome")
    topo = tuck_topology(surface)
    p = tessellate(surface, scale=0.8)
    q = tessellate(surface, scale=0.8, depth_factor=2.0)
    C = topo.n_copies
    v = surface.vertices[topo.pivots_vertex]
    d1 = p.vertices_coords[C:] - v
    d2 = q.vertices_coords[C:] - v
    assert np.allclose(d2, 2 * d1)  # depth_factor scales the offset
    # behind: against the surface's up direction (the dome's front faces +z)
    assert (d1[:, 2] < 0).all()


def test_targets_are_the_initial_copy_positions():
    p = tessellate(example("saddle"), scale=0.75)
    target = p.vertices_target
    has = ~np.isnan(target).any(1)
    surface_vertices = np.unique(p.faces_vertices[p.faces_role == "surface"])
    assert np.array_equal(np.flatnonzero(has), surface_vertices)
    assert np.array_equal(target[has], p.vertices_coords[has])


def test_degree_four_or_odd_vertices_force_digons_and_can_be_forbidden():
    assert tuck_topology(example("square-tiling:n=3")).digons
    assert tuck_topology(example("hex-tiling:n=3")).digons
    assert not tuck_topology(example("tri-tiling:n=3")).digons
    with pytest.raises(InputError, match="degree 4 < 6"):
        tuck_topology(example("square-tiling:n=3"), digons=False)
    with pytest.raises(InputError, match="not two-colourable"):
        tuck_topology(example("hex-tiling:n=3"), digons=False)


def test_single_face_and_thin_triangle():
    one = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    p = tessellate(one, scale=0.5)
    assert p.n_faces == 1 and p.n_vertices == 3 and (p.edges_assignment == "B").all()
    assert np.allclose(p.vertices_coords.mean(0), [1 / 3, 1 / 3, 0])
    assert p.edge_lengths.max() == pytest.approx(0.5 * np.sqrt(2))
    thin = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0.5, 0.01, 0], [0.5, -1, 0]],
                               [[0, 1, 2], [0, 3, 1]])
    q = tessellate(thin, scale=0.9)
    assert q.euler_characteristic == 1 and q.n_faces == 2 + 2


@pytest.mark.parametrize("kwargs, match", [({"scale": 0.0}, "0 < s <= 1"),
                                           ({"scale": 1.5}, "0 < s <= 1"),
                                           ({"depth_factor": -1.0}, "positive"),
                                           ({"tuck": "waterbomb"}, "unknown tuck")])
def test_bad_parameters(kwargs, match):
    with pytest.raises(InputError, match=match):
        tessellate(example("tri-tiling:n=2"), **kwargs)


# ============================================================================ tuck variants
# parameters that every regular tiling (n = 3, 4, 6, with and without digons) solves with;
# the twist is a fraction of the smallest apex angle pi/6 (n = 6)
VARIANTS = {"truncated": {"truncation": 0.3},
            "curly": {"twist": np.radians(10.0)},
            "twist": {"truncation": 0.3, "twist": np.radians(10.0)}}
ZERO = {"truncated": {"truncation": 0.0}, "curly": {"twist": 0.0},
        "twist": {"truncation": 0.0, "twist": 0.0}}
COUNT_CASES = [("tri-tiling:n=3", None, 3), ("square-tiling:n=3", None, 4),
               ("hex-tiling:n=2", None, 3), ("tri-tiling:n=3", True, 6), ("dome", None, 3),
               ("saddle", True, 6), ("quad-saddle", None, 4)]


def per_pivot(topo):
    """(P,) gaps g and ring copies k of every pivot."""
    P = topo.pivots_vertex.size
    g = np.bincount(topo.gaps_pivot, minlength=P)
    ring = np.unique(np.concatenate([topo.gaps_first, topo.gaps_second]))
    piv = np.searchsorted(topo.pivots_vertex, topo.copies_vertex[ring])
    k = np.bincount(piv, minlength=P)
    return g, k


@pytest.mark.parametrize("tuck", list(VARIANTS))
@pytest.mark.parametrize("spec, digons, n", COUNT_CASES)
def test_variant_counts_follow_the_formulas(tuck, spec, digons, n):
    surface = example(spec)
    topo = tuck_topology(surface, digons=digons)
    star = tessellate(surface, scale=0.8, digons=digons)
    p = tessellate(surface, tuck=tuck, scale=0.8, digons=digons, **VARIANTS[tuck])
    g, k = per_pivot(topo)
    deg, boundary = interior_degree(surface)
    inner = ~boundary[topo.pivots_vertex]
    # interior pivots: g = k = n (degree 2n after digons), the n of this case
    assert inner.any() and (g[inner] == n).all() and (k[inner] == n).all()
    # boundary pivots: an open chain, one copy more than gaps
    assert (k[~inner] == g[~inner] + 1).all()
    C = topo.n_copies
    surf = int((star.faces_role == "surface").sum())
    # per tuck (module docstring table): new vertices and triangles
    new_v = {"truncated": k, "twist": k, "curly": 1 + g}[tuck]
    new_f = {"truncated": 3 * g + k - 2, "twist": 3 * g + k - 2, "curly": 4 * g - (k - g)}[tuck]
    assert p.n_vertices == C + new_v.sum()
    assert (p.faces_role == "tuck").sum() == new_f.sum()
    assert (p.faces_role == "surface").sum() == surf
    # interior tucks: n vertices and 4n - 2 triangles (bottom ones), n + 1 and 4n (curly)
    if tuck == "curly":
        assert (new_v[inner] == n + 1).all() and (new_f[inner] == 4 * n).all()
    else:
        assert (new_v[inner] == n).all() and (new_f[inner] == 4 * n - 2).all()
    # edges by Euler's formula: the sheet stays a disk
    assert p.euler_characteristic == 1
    assert p.n_edges == p.n_vertices + p.n_faces - 1
    # assignments against the star's: letters per tuck as the docstring says
    def count(q, letter):
        return int((q.edges_assignment == letter).sum())
    G = topo.gaps_vertex.size
    if tuck in ("truncated", "twist"):
        assert count(p, "M") == count(star, "M")            # q_c-c replaces p-c
        # two valleys and a bottom side per gap; the side is a boundary edge when a
        # boundary pivot has only two ring copies (no bottom polygon)
        assert count(star, "V") == G
        assert count(p, "V") == 3 * G - int((k == 2).sum())
        assert count(p, "J") == count(star, "J") + np.maximum(k - 3, 0).sum()
    else:
        with_knee_after = G - int((k - g).sum())           # gaps whose second has a knee
        chains = int((k - g).sum())                          # boundary pivots
        # p-c splits into p-m, m-c (both boundary edges at a chain start), plus m_f-w
        assert count(p, "M") == count(star, "M") + (G - chains) + G
        assert count(p, "V") == G + with_knee_after        # p-w, m_s-w
        assert count(p, "J") == count(star, "J")


def collapse_onto(p, star):
    """Map every vertex of ``p`` onto the star vertex at the same position (to 1e-12),
    returning the map and the largest distance."""
    S = star.vertices_coords
    X = p.vertices_coords
    d2 = ((X[:, None, :] - S[None, :, :]) ** 2).sum(-1)
    m = d2.argmin(1)
    return m, float(np.sqrt(d2[np.arange(len(X)), m]).max())


def canonical(faces):
    out = set()
    for f in faces.tolist():
        i = f.index(min(f))
        out.add(tuple(f[i:] + f[:i]))
    return out


@pytest.mark.parametrize("tuck", list(VARIANTS))
@pytest.mark.parametrize("spec, digons", [("tri-tiling:n=2", None), ("square-tiling:n=2", None),
                                          ("tri-tiling:n=2", True), ("dome:n=2", None)])
@pytest.mark.parametrize("scale", [1.0, 0.8, 0.6])
def test_variants_at_zero_parameters_are_the_star(tuck, spec, digons, scale):
    surface = example(spec)
    star = tessellate(surface, scale=scale, digons=digons)
    p = tessellate(surface, tuck=tuck, scale=scale, digons=digons, **ZERO[tuck])
    m, dist = collapse_onto(p, star)
    # same coordinates: every vertex sits on a star vertex to 1e-12, copies keep their
    # index and position, and every star vertex is hit
    assert dist <= 1e-12 * float(np.abs(star.vertices_coords).max())
    C = int((~np.isnan(star.vertices_target).any(1)).sum())
    assert np.abs(p.vertices_coords[:C] - star.vertices_coords[:C]).max() == 0.0
    if scale == 1.0:  # the copies of a vertex coincide: positions say nothing more
        return
    assert np.array_equal(m[:C], np.arange(C))
    assert np.array_equal(np.unique(m), np.arange(star.n_vertices))
    # same topology once the zero-length edges are collapsed: the non-degenerate faces
    # are exactly the star's faces, each once
    F = m[p.faces_vertices]
    keep = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
    assert keep.sum() == star.n_faces
    assert canonical(F[keep]) == canonical(star.faces_vertices)
    # collapsed edges have zero length; the others keep the star's edge, and creases that
    # do not fold onto a polygon side keep its letter
    E = m[p.edges_vertices]
    zero = E[:, 0] == E[:, 1]
    assert np.allclose(p.edge_lengths[zero], 0.0, atol=1e-12)
    star_letter = {tuple(sorted(e)): a for e, a in zip(star.edges_vertices.tolist(),
                                                      star.edges_assignment)}
    for e, a in zip(E[~zero].tolist(), p.edges_assignment[~zero]):
        b = star_letter[tuple(sorted(e))]
        assert a == b or (tuck == "curly" and a == "V" and b == "M")  # m_s-w onto s-w


@pytest.mark.parametrize("tuck", list(VARIANTS))
@pytest.mark.parametrize("spec, digons", [("tri-tiling:n=4", None), ("tri-tiling:n=4", True),
                                          ("square-tiling:n=4", None), ("hex-tiling:n=3", None)]
                         + [(name, None) for name in CURVED] + [("saddle", True)])
@pytest.mark.parametrize("scale", [0.9, 0.8])
def test_variant_fold_angle_signs_agree_with_assignment(tuck, spec, digons, scale):
    # (measured: at scale 0.7 the curly star's lifted knees start the valleys m_s-w of
    # the digon hexagonal tiling folded up to 11° the wrong way; the solver restores them)
    p = tessellate(example(spec), tuck=tuck, scale=scale, digons=digons, **VARIANTS[tuck])
    rho, a = cropped_fold_angles(p, p.vertices_coords), p.edges_assignment
    big = np.abs(rho) > 1e-6
    assert not (big & (a == "M") & (rho > 0)).any()
    assert not (big & (a == "V") & (rho < 0)).any()
    inner = p.edges_faces[:, 1] >= 0
    assert set(np.unique(a[inner])) <= {"M", "V", "J"}
    assert (a[~inner] == "B").all()
    # the bottoms are built flat: their J diagonals carry no fold
    assert np.abs(rho[a == "J"]).max(initial=0.0) < 1e-9
    # tucks lie behind the front: every tuck vertex below its surface's copies (flat cases)
    if spec.split(":")[0].endswith("tiling"):
        C = int((~np.isnan(p.vertices_target).any(1)).sum())
        assert (p.vertices_coords[C:, 2] < -1e-9).all()


@pytest.mark.parametrize("tuck, kwargs, match", [
    ("truncated", {"truncation": 1.0}, "0 <= t < 1"),
    ("truncated", {"truncation": -0.1}, "0 <= t < 1"),
    ("star", {"truncation": 0.2}, "--truncation applies to --tuck truncated and --tuck twist"),
    ("truncated", {"twist": 0.1}, "--twist applies to --tuck curly and --tuck twist"),
    ("curly", {"twist": np.radians(61.0)}, "must stay below the star's apex angle 60deg"),
    ("twist", {"truncation": 0.2, "twist": np.radians(100.0)}, "0 <= twist < 90deg"),
])
def test_bad_variant_parameters(tuck, kwargs, match):
    with pytest.raises(InputError, match=match):
        tessellate(example("tri-tiling:n=2"), tuck=tuck, **kwargs)
