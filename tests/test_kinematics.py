"""Rigid-origami kinematics and path integration (rigidfold.linkage, rigidfold.motion).

The invariants are checked independently of the module wherever possible: edge lengths
and fold angles of every keyframe are measured here from its coordinates (Pattern's own
geometry), the degree-4 relation is derived below from the sector angles, the Jacobian is
compared with central differences, and DOF with Maxwell counts.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigidfold import linkage, motion
from rigidfold.errors import InputError
from rigidfold.examples import example
from rigidfold.pattern import Pattern
from rigidfold.solve import solve
from rigidfold.tessellate import tessellate

from conftest import grid_triangles

ISOMETRY = 1e-9     # relative edge-length error allowed along a path (issue 5)
LOOP = 1e-9         # loop residual allowed along a path (issue 5)


# ============================================================================ builders
def degree4_vertex(alpha: float, beta: float, assignment: str = "VMVV") -> Pattern:
    """One interior vertex with sector angles alpha, beta, pi - alpha, pi - beta (CCW,
    crease c1 along +x), i.e. flat-foldable (Kawasaki), and four triangles."""
    t = np.cumsum([0.0, alpha, beta, np.pi - alpha])
    r = np.array([1.0, 1.3, 0.9, 1.1])       # unequal lengths: nothing symmetric by luck
    xy = np.vstack([[0.0, 0.0], r[:, None] * np.c_[np.cos(t), np.sin(t)]])
    faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]
    asg = {(0, k + 1): a for k, a in enumerate(assignment)}
    return Pattern.from_faces(xy, faces, assignment=asg)


def miura(m: int, n: int, *, a: float = 1.0, b: float = 1.0, gamma_deg: float = 60.0
          ) -> Pattern:
    """An m × n Miura-ori crease pattern, each parallelogram split by a J diagonal.

    Vertex (i, j) sits at (i a + (j mod 2) d, j b), d = b cot(gamma): the rows are
    straight creases, the columns zigzag. At an interior vertex the sectors are gamma,
    pi - gamma, pi - gamma, gamma; the crease between the two gamma sectors is the lone
    one of Maekawa's 3 + 1 (a flat-foldable degree-4 vertex's odd crease borders its two
    smallest sectors). That is the right horizontal crease on even rows and the left one
    on odd rows. Hence: zigzag column i has one sign z_i = (-1)^i along its length; the
    horizontal segment (i, j)-(i+1, j) has sign -z_i on even rows and z_i on odd rows.
    """
    d = b / np.tan(np.radians(gamma_deg))
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n + 1), indexing="ij")
    xy = np.stack([(i * a + (j % 2) * d).ravel(), (j * b).ravel()], axis=1).astype(float)

    def idx(ii, jj):
        return ii * (n + 1) + jj

    I, J = (g.ravel() for g in np.meshgrid(np.arange(m), np.arange(n), indexing="ij"))
    p00, p10, p11, p01 = idx(I, J), idx(I + 1, J), idx(I + 1, J + 1), idx(I, J + 1)
    faces = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
    letter = {1: "V", -1: "M"}
    asg = {}
    for ii in range(m + 1):
        z = 1 if ii % 2 == 0 else -1
        for jj in range(n + 1):
            if ii < m:
                asg[(idx(ii, jj), idx(ii + 1, jj))] = letter[-z if jj % 2 == 0 else z]
            if jj < n:
                asg[(idx(ii, jj), idx(ii, jj + 1))] = letter[z]
    for f in range(I.size):
        asg[(int(p00[f]), int(p11[f]))] = "J"
    return Pattern.from_faces(xy, faces, assignment=asg)


def crease_signs(p: Pattern) -> np.ndarray:
    return np.where(p.edges_assignment == "V", 1.0,
                    np.where(p.edges_assignment == "M", -1.0, 0.0))


@pytest.fixture(scope="module")
def design() -> Pattern:
    """A solved Resch-type design (developable, within its fold limits)."""
    res = solve(tessellate(example("saddle"), scale=0.8))
    assert res.success, res.message
    return res.pattern


def assert_rigid_path(path: motion.FoldPath) -> None:
    """Every keyframe, measured here from its coordinates: edge lengths of the reference
    within ISOMETRY, fold angles equal to the path's, loops closed within LOOP, J panels
    flat, every assigned crease on its side (or flat) and within 180°."""
    p = path.pattern
    L0 = p.edge_lengths
    inner = p.edges_faces[:, 1] >= 0
    s = crease_signs(p)
    assert path.coords is not None and path.n_keyframes == path.nit + 1
    for k in range(path.n_keyframes):
        frame = path.frame(k)
        assert np.max(np.abs(frame.edge_lengths - L0) / L0) <= ISOMETRY, k
        np.testing.assert_allclose(frame.fold_angles[inner], path.fold_angles[k][inner],
                                   atol=1e-9, err_msg=f"keyframe {k}")
        assert linkage.loop_residual(p, path.fold_angles[k]).max(initial=0.0) <= LOOP, k
        assert np.all(np.abs(path.fold_angles[k]) <= np.pi)
        assert np.all(s * path.fold_angles[k] >= -1e-12), k
        J = p.edges_assignment == "J"
        assert np.all(np.abs(frame.fold_angles[J]) <= 1e-9), k
    assert path.loop_residual.max() <= LOOP
    assert path.max_isometry_error <= ISOMETRY
    # the progress measure is monotone up to the corrector
    assert np.all(np.diff(path.fraction) >= -1e-6)


# ============================================================================ loop closure
def test_any_polyhedral_state_closes_its_own_loops():
    """A random (non-developable) triangulated disk is a rigid state of itself: with its
    sector angles and measured fold angles every loop closes to rounding; changing one
    fold angle opens the loops at both ends of that edge."""
    rng = np.random.default_rng(7)
    V, F = grid_triangles(5, 4, rng, z=0.3)
    p = Pattern.from_faces(V, F)
    res = linkage.loop_residual(p)
    assert res.shape == (p.interior_vertices.size,)
    assert res.max() < 1e-13
    inner = np.flatnonzero(p.edges_faces[:, 1] >= 0)
    e = inner[len(inner) // 2]
    rho = p.fold_angles.copy()
    rho[e] += 0.05
    bad = linkage.loop_residual(p, rho)
    opened = p.interior_vertices[bad > 1e-3]
    assert set(opened.tolist()) == set(p.edges_vertices[e].tolist()) & set(
        p.interior_vertices.tolist())


def test_solved_design_closes_about_its_development(design):
    """The solved design's state closes its loops (about the sector angles, which are
    its development's); at rho = 0 the residual is its angle defect (developable to 1e-10),
    i.e. the flat sheet is a rigid state of it too."""
    L = linkage.linkage(design)
    assert linkage.loop_residual(design).max() < 1e-12
    flat = np.zeros(design.n_edges)
    res0 = linkage.loop_residual(design, flat)
    assert res0.max() < 1e-10
    np.testing.assert_allclose(res0, np.abs(np.sin(L.defect)), atol=1e-15)


def test_jacobian_matches_central_differences():
    rng = np.random.default_rng(3)
    V, F = grid_triangles(4, 3, rng, z=0.25)
    p = Pattern.from_faces(V, F)
    L = linkage.linkage(p, held="")
    rho = p.fold_angles + 0.1 * rng.standard_normal(p.n_edges) * (p.edges_faces[:, 1] >= 0)
    g, C, res = L.evaluate(rho)
    assert res > 1e-3                          # off the manifold: the exact derivative
    x = rho[L.free_edges]
    h = 1e-6
    fd = np.empty(C.shape)
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = h
        fd[:, j] = (L.residual(L.full(x + e, rho)) - L.residual(L.full(x - e, rho))) / (2 * h)
    np.testing.assert_allclose(C.toarray(), fd, atol=1e-8)
    # on the manifold, column k at vertex v is the twist (a unit vector)
    _, C0, _ = L.evaluate(p.fold_angles)
    norms = np.sqrt(np.asarray(C0.multiply(C0).sum(axis=0))).ravel()
    ends = np.isin(p.edges_vertices[L.free_edges], p.interior_vertices).sum(axis=1)
    np.testing.assert_allclose(norms, np.sqrt(ends), atol=1e-12)


# ============================================================================ positions
def test_sign_convention_by_a_hand_fold():
    """Fold a square's top half up towards the front by 90° by hand: Pattern measures a
    valley of +90°, and fold_coords rebuilds the same coordinates from that angle."""
    xy = np.array([[0, 0], [1, 0], [1, .5], [0, .5], [1, 1], [0, 1]], float)
    faces = [[0, 1, 2], [0, 2, 3], [3, 2, 4], [3, 4, 5]]
    flat = Pattern.from_faces(xy, faces)
    hand = flat.vertices_coords.copy()
    hand[[4, 5]] = [[1, .5, .5], [0, .5, .5]]   # rotated about the line y = 0.5 to +z
    folded = flat.with_coords(hand)
    ev = flat.edges_vertices
    line = np.flatnonzero((xy[ev[:, 0], 1] == .5) & (xy[ev[:, 1], 1] == .5))
    np.testing.assert_allclose(folded.fold_angles[line], np.pi / 2, atol=1e-15)
    X = linkage.fold_coords(flat, folded.fold_angles, root_face=0)
    np.testing.assert_allclose(X, hand, atol=1e-15)
    # and back: the folded state as reference, flat angles
    X0 = linkage.fold_coords(folded, np.zeros(flat.n_edges), root_face=0)
    np.testing.assert_allclose(X0, flat.vertices_coords, atol=1e-15)


def test_fold_coords_realises_the_angles_of_another_state(design):
    """From the design's flat development (rebuilt by fold_coords at rho = 0) back to the
    design's angles: the rebuilt form has the design's fold angles and edge lengths, and
    equals the design up to a rigid motion."""
    flat_X = linkage.fold_coords(design, np.zeros(design.n_edges))
    flat = design.with_coords(flat_X)
    assert np.abs(flat.fold_angles).max() < 1e-9
    n = flat.face_normals[0]
    assert np.ptp(flat_X @ n) < 1e-9 * np.ptp(flat_X)
    X = linkage.fold_coords(flat, design.fold_angles)
    back = design.with_coords(X)
    np.testing.assert_allclose(back.fold_angles, design.fold_angles, atol=1e-9)
    np.testing.assert_allclose(back.edge_lengths, design.edge_lengths, rtol=1e-9)
    A, B = X - X.mean(0), design.vertices_coords - design.vertices_coords.mean(0)
    U, _, Vt = np.linalg.svd(B.T @ A)
    R = U @ Vt
    assert np.abs(A @ R.T - B).max() < 1e-8 * np.ptp(B)


# ============================================================================ DOF
def test_dof_of_a_triangulated_disk_is_boundary_edges_minus_three():
    rng = np.random.default_rng(11)
    V, F = grid_triangles(6, 5, rng, z=0.2)
    p = Pattern.from_faces(V, F)
    E_o = int(np.count_nonzero(p.edges_faces[:, 1] < 0))
    E_in, V_in = p.n_edges - E_o, p.interior_vertices.size
    assert E_in - 3 * V_in == E_o - 3          # Euler for a triangulated disk
    for method in ("svd", "projection"):
        d = linkage.degrees_of_freedom(p, method=method)
        assert d.dof == E_o - 3, method
        assert not d.flat
        assert d.smallest_kept > 1e3 * max(d.largest_dropped, 1e-16)   # a clear gap


def test_dof_of_a_miura_sheet_with_rigid_panels_is_one():
    p = miura(4, 4)
    path = motion.fold_path(p, to=1.0, options=motion.FoldOptions(compute_dof=False))
    folded = path.fold_angles[path.n_keyframes // 2]
    assert np.abs(folded).max() > 0.5
    for method in ("svd", "projection"):
        assert linkage.degrees_of_freedom(p, folded, method=method).dof == 1, method
    flat = linkage.degrees_of_freedom(p)               # the flat state is singular
    assert flat.flat and flat.dof > 1
    # with the diagonals free it is a triangulated disk again
    E_o = int(np.count_nonzero(p.edges_faces[:, 1] < 0))
    assert linkage.degrees_of_freedom(p, folded, held="").dof == E_o - 3


def test_dof_of_the_design_and_of_a_path(design):
    E_o = int(np.count_nonzero(design.edges_faces[:, 1] < 0))
    assert linkage.degrees_of_freedom(design).dof == E_o - 3
    path = motion.fold_path(degree4_vertex(np.radians(70), np.radians(50)), to=1.0)
    assert path.dof is not None and path.dof.dof == 1 and not path.dof.flat


# ============================================================================ paths
def test_degree4_vertex_follows_its_closed_form():
    """Derivation (quaternions q(u, rho) = (cos rho/2, sin rho/2 u)). Creases c1..c4 at
    angles 0, alpha, alpha + beta, pi + beta; the mode with c1 = c3 = rho (majors) and
    c2 = -c4 = sigma (minors). Closure q1 q2 q3 q4 = ±1 is q1 q2 = ±q4* q3*. With
    c = cos rho/2, s = sin rho/2, C = cos sigma/2, S = sin sigma/2:
    scalar parts: cC - sS cos(alpha) = cC + sS u4.u3 and u4.u3 = cos(pi - alpha):
    equal for every rho, sigma. Vector parts:
    sC (u1 + u3) + cS (u2 - u4) + sS (u1 x u2 + u4 x u3) = 0, where the cross products
    are sin(alpha) z and -sin(alpha) z (they cancel), u1 + u3 = 2 cos((alpha+beta)/2) w,
    u2 - u4 = 2 cos((alpha-beta)/2) w, w the unit vector at angle (alpha+beta)/2. Hence
        tan(sigma/2) = kappa tan(rho/2),   kappa = -cos((alpha+beta)/2) / cos((alpha-beta)/2),
    |kappa| < 1 (c1, c3 are the major creases). With alpha + beta < pi, kappa < 0: the
    majors are valleys, c2 a mountain and c4 a valley (3 V + 1 M, Maekawa)."""
    alpha, beta = np.radians(70.0), np.radians(50.0)
    p = degree4_vertex(alpha, beta, "VMVV")
    kappa = -np.cos((alpha + beta) / 2) / np.cos((alpha - beta) / 2)
    path = motion.fold_path(p, to=1.0)
    assert path.status is motion.FoldStatus.FOLD_LIMIT, path.message
    assert_rigid_path(path)
    ev = p.edges_vertices
    c = [int(np.flatnonzero((ev.min(1) == 0) & (ev.max(1) == k))[0]) for k in (1, 2, 3, 4)]
    R = path.fold_angles[:, c]
    assert R[-1, 0] > np.pi - 2e-3                      # folded all the way
    np.testing.assert_allclose(R[:, 0], R[:, 2], atol=1e-8)       # majors equal
    np.testing.assert_allclose(R[:, 1], -R[:, 3], atol=1e-8)      # minors opposite
    np.testing.assert_allclose(R[:, 1], 2 * np.arctan(kappa * np.tan(R[:, 0] / 2)),
                               atol=1e-8)
    # and back to flat along the same curve
    back = motion.fold_path(path.frame(path.n_keyframes - 1), to=0.0)
    assert back.status is motion.FoldStatus.REACHED, back.message
    assert_rigid_path(back)
    Rb = back.fold_angles[:, c]
    np.testing.assert_allclose(Rb[:, 1], 2 * np.arctan(kappa * np.tan(Rb[:, 0] / 2)),
                               atol=1e-8)
    assert np.all(back.fold_angles[-1] == 0.0)


def test_miura_folds_from_flat_on_the_assigned_branch():
    p = miura(4, 4)
    path = motion.fold_path(p, to=1.0)          # target: every crease at ±180° by assignment
    assert path.status in (motion.FoldStatus.FOLD_LIMIT, motion.FoldStatus.REACHED), path.message
    assert_rigid_path(path)
    s = crease_signs(p)
    creases = s != 0
    final = path.fold_angles[-1]
    assert np.all(s[creases] * final[creases] >= 0.9 * np.pi)     # >= 90 % of target
    assert path.events[0].kind == "flat" and path.events[1].kind == "branch"
    assert path.dof is not None and path.dof.dof == 1


def test_miura_to_is_progress_along_the_motion():
    """``to=0.6`` is progress along the motion towards the full target (±180° by the
    assignment), not 60 % of every angle (no Miura state: majors and minors differ): the
    path stops where 1 - |rho - target| / |target| = 0.6, every crease on its side."""
    p = miura(3, 3)
    path = motion.fold_path(p, to=0.6)
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert path.success and path.requested == 0.6
    assert_rigid_path(path)
    s = crease_signs(p)
    creases = s != 0
    full = np.where(creases, s * np.pi, 0.0)
    measured = 1.0 - np.linalg.norm(path.fold_angles[-1] - full) / np.linalg.norm(full)
    assert measured == pytest.approx(0.6, abs=1e-6)
    assert path.fold_fraction[-1] == pytest.approx(measured, abs=1e-12)
    assert np.all(np.diff(path.fold_fraction) >= -1e-12)       # monotone
    assert np.all(s[creases] * path.fold_angles[:, creases] >= 0)
    summary = path.to_json()
    assert summary["fold_fraction"] == pytest.approx(0.6, abs=1e-6)
    assert summary["max_fold_angle_deg"] == pytest.approx(
        np.degrees(np.abs(path.fold_angles[-1][creases]).max()))


def test_design_unfolds_to_flat(design):
    path = motion.fold_path(design, to=0.0)
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert_rigid_path(path)
    assert np.all(path.fold_angles[-1] == 0.0)            # snapped exactly
    assert path.events[-1].kind == "flat"
    X = path.coords[-1]
    n = path.frame(path.n_keyframes - 1).face_normals[0]
    assert np.ptp(X @ n) < 1e-9 * np.ptp(X)                 # a plane
    assert path.fraction[0] == 0.0 and path.fraction[-1] == 1.0
    E_o = int(np.count_nonzero(design.edges_faces[:, 1] < 0))
    assert path.dof is not None and path.dof.dof == E_o - 3


def test_design_folds_back_up_from_its_crease_pattern(design):
    path = motion.fold_path(design, start="flat", to=1.0)
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert_rigid_path(path)
    np.testing.assert_allclose(path.fold_angles[-1], design.fold_angles, atol=1e-8)
    assert [e.kind for e in path.events[:2]] == ["flat", "branch"]


def test_partial_unfold_and_json(design):
    """``to=0.5`` from the folded form unfolds along the motion until the sheet is half
    as folded: 1 - |rho - design| / |design| = 0.5 (half of every angle is no rigid
    state: loop closure is not linear)."""
    path = motion.fold_path(design, to=0.5, options=motion.FoldOptions(record_coords=False,
                                                             compute_dof=False))
    assert path.status is motion.FoldStatus.REACHED and path.success, path.message
    full = np.where(design.edges_faces[:, 1] >= 0, design.fold_angles, 0.0)
    free = design.edges_assignment != "J"
    measured = 1.0 - np.linalg.norm((path.fold_angles[-1] - full)[free]) / \
        np.linalg.norm(full[free])
    assert measured == pytest.approx(0.5, abs=1e-6)
    assert path.coords is None and np.isnan(path.max_isometry_error)
    assert path.max_loop_residual <= LOOP
    summary = path.to_json()
    assert summary["status"] == "reached" and summary["steps"] == path.nit
    assert summary["requested_fraction"] == 0.5
    with pytest.raises(InputError, match="record_coords"):
        path.frame(0)
    assert not path.fold_angles.flags.writeable


def test_stiff_panels_let_an_inexact_miura_fold():
    """A Miura whose coordinates miss flat-foldability by ~3e-5 rad (as drawn files do)
    is rigid with its panels held; with the panel diagonals stiff instead, it folds
    most of the way (the stiff metric trades warp against the target) with panels
    warping by a small fraction of a degree."""
    p = miura(4, 4)
    rng = np.random.default_rng(5)
    X = p.vertices_coords.copy()
    inner = ~p.vertices_boundary
    X[inner, :2] += 3e-5 * rng.standard_normal((inner.sum(), 2))
    q = p.with_coords(X)
    opts = motion.FoldOptions(held="", stiff="J", max_steps=500)
    path = motion.fold_path(q, to=1.0, options=opts)
    assert path.success or path.status is motion.FoldStatus.FOLD_LIMIT, path.message
    s = crease_signs(q)
    creases = s != 0
    assert np.all(s[creases] * path.fold_angles[-1][creases] >= 0.8 * np.pi)
    J = q.edges_assignment == "J"
    assert np.degrees(np.abs(path.fold_angles[:, J]).max()) < 0.1
    assert path.max_isometry_error <= ISOMETRY and path.max_loop_residual <= LOOP


def test_progress_callback_gets_every_step():
    seen = []
    path = motion.fold_path(degree4_vertex(np.radians(80), np.radians(60)), to=0.9,
                       progress=seen.append)
    assert len(seen) == path.nit and all("fraction" in r for r in seen)


# ============================================================================ bad input
def _empty_pattern() -> Pattern:
    z = np.zeros((0, 3))
    zi = np.zeros((0, 2), dtype=np.int64)
    return Pattern(z, np.zeros((0, 3), dtype=np.int64), zi, zi, np.zeros(0, "<U1"),
                   np.zeros(0, "<U7"), z, {})


def test_bad_input_raises_input_error(design):
    with pytest.raises(InputError, match="no faces"):
        motion.fold_path(_empty_pattern())
    two = Pattern.from_faces([[0, 0], [1, 0], [0, 1], [3, 0], [4, 0], [3, 1]],
                             [[0, 1, 2], [3, 4, 5]])
    with pytest.raises(InputError, match="not a disk.*2 pieces"):
        motion.fold_path(two)
    outer = [[0, 0], [3, 0], [3, 3], [0, 3]]
    hole = [[1, 1], [2, 1], [2, 2], [1, 2]]
    ring = [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6],
            [3, 0, 4], [3, 4, 7]]
    annulus = Pattern.from_faces(outer + hole, ring)
    with pytest.raises(InputError, match="not a disk: Euler characteristic 0"):
        linkage.degrees_of_freedom(annulus)
    # inconsistent fold angles for a start state: one crease of the design bent alone
    rho = design.fold_angles.copy()
    e = int(np.flatnonzero(design.edges_assignment == "M")[0])
    rho[e] += 0.2
    with pytest.raises(InputError, match="inconsistent fold angles.*vertex"):
        motion.fold_path(design, start=rho)
    with pytest.raises(InputError, match=r"start must have shape \(\d+,\)"):
        motion.fold_path(design, start=np.zeros(3))
    p = degree4_vertex(np.radians(70), np.radians(50))
    with pytest.raises(InputError, match="against its assignment"):
        motion.fold_path(p, to=-np.where(p.edges_faces[:, 1] >= 0, 1.0, 0.0))
    with pytest.raises(InputError, match=r"fold fraction in \[0, 1\]"):
        motion.fold_path(p, to=2.0)
    with pytest.raises(InputError, match="beyond the fold limit"):
        motion.fold_path(p, to=np.where(p.edges_assignment == "V", 4.0, 0.0))
    with pytest.raises(InputError, match="fold_limit"):
        motion.FoldOptions(fold_limit=4.0)
    with pytest.raises(InputError, match="held"):
        linkage.linkage(p, held="X")


def test_a_non_developable_start_cannot_be_flat():
    """A bumpy mesh is a rigid state of itself but has no flat state: flat start angles
    are inconsistent, and unfolding it stops short of flat with a clear message."""
    rng = np.random.default_rng(2)
    V, F = grid_triangles(3, 3, rng, z=0.2)
    p = Pattern.from_faces(V, F)
    with pytest.raises(InputError, match="inconsistent fold angles: the flat state"):
        motion.fold_path(p, start="flat", to=1.0)
    path = motion.fold_path(p, to=0.0)
    assert path.status is not motion.FoldStatus.REACHED
    assert path.max_loop_residual <= LOOP and path.max_isometry_error <= ISOMETRY


def test_quaternion_loop_products_match_the_rotation_matrices(design):
    """Linkage.evaluate and Linkage.closure (unit quaternions) against the rotation-matrix
    products of Linkage.loop_matrices: the same residual, Jacobian pattern and values,
    and loop residual, on a solved design and a Miura sheet at random (off-manifold)
    angles, with and without held edges."""
    rng = np.random.default_rng(5)
    for p in (design, miura(4, 5)):
        for held in ("J", ""):
            L = linkage.linkage(p, held=held)
            rho = np.where(p.edges_faces[:, 1] >= 0, rng.uniform(-3, 3, p.n_edges), 0.0)
            g0, C0, r0 = L._evaluate_matrices(rho)
            g1, C1, r1 = L.evaluate(rho)
            g2, r2 = L.closure(rho)
            assert np.array_equal(C0.indptr, C1.indptr)
            assert np.array_equal(C0.indices, C1.indices)
            np.testing.assert_allclose(C1.data, C0.data, rtol=0, atol=1e-13)
            np.testing.assert_allclose(g1, g0, rtol=0, atol=1e-13)
            np.testing.assert_array_equal(g2, g1)
            assert abs(r1 - r0) < 1e-13 and r2 == r1 and r0 > 0.1
            Q, _ = L.loop_matrices(rho)
            np.testing.assert_allclose(g1, linkage._vee_skew(Q).ravel(), atol=1e-13)


@pytest.mark.parametrize("m,n", [(4, 4), (9, 6)])
def test_flat_miura_first_order_dof_is_its_straight_lines(m, n):
    """At the flat state every interior crease line of an m x n Miura sheet folds on
    its own at first order (m - 1 zigzag columns, n - 1 straight rows: m + n - 2),
    counted alike by the dense SVD and by the block projections."""
    p = miura(m, n)
    for method in ("svd", "projection"):
        d = linkage.degrees_of_freedom(p, np.zeros(p.n_edges), method=method)
        assert d.flat and d.dof == m + n - 2, (method, d)
        assert d.smallest_kept > 1e3 * max(d.largest_dropped, 1e-16)
