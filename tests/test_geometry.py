import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rigidfold import geometry
from rigidfold.pattern import Pattern

from conftest import grid_triangles


def hinge(rho: float):
    """Two unit right triangles on the edge (0,0,0)-(0,1,0), folded by rho (valley > 0).

    Face 0 lies on the x < 0 side and stays flat; face 1 is rotated about the edge so that
    its front (+z) normal tilts towards face 0's front when rho > 0.
    """
    c, s = np.cos(rho), np.sin(rho)
    V = np.array([[0, 0, 0], [0, 1, 0], [-1, 0, 0], [c, 0, s]], float)
    F = np.array([[0, 1, 2], [1, 0, 3]])
    return V, F


@given(st.floats(-3.1, 3.1))
@settings(max_examples=60, deadline=None)
def test_fold_angle_of_a_hinge_equals_its_rotation(rho):
    V, F = hinge(rho)
    p = Pattern.from_faces(V, F)
    inner = p.edges_faces[:, 1] >= 0
    assert p.fold_angles[inner] == pytest.approx([rho], abs=1e-12)
    assert (p.fold_angles[~inner] == 0).all()


def test_valley_brings_the_fronts_together():
    V, F = hinge(np.pi / 2)
    n = geometry.face_normals(V, F)
    # each face's front normal points towards the other face
    centroid0 = V[F[0]].mean(0)
    centroid1 = V[F[1]].mean(0)
    assert np.dot(n[1], centroid0 - centroid1) > 0
    assert np.dot(n[0], centroid1 - centroid0) > 0


@given(st.integers(0, 2 ** 31 - 1))
@settings(max_examples=30, deadline=None)
def test_sector_angles_sum_to_pi_per_triangle(seed):
    rng = np.random.default_rng(seed)
    V, F = grid_triangles(4, 4, rng, z=0.7)
    t = geometry.sector_angles(V, F)
    assert np.allclose(t.sum(1), np.pi, atol=1e-12)
    assert np.allclose(geometry.angle_sums(V, F, V.shape[0]).sum(), np.pi * F.shape[0])


def test_flat_grid_is_developable_and_unfolded():
    V, F = grid_triangles(5, 4)
    p = Pattern.from_faces(V, F)
    assert np.abs(p.developability_residual).max() < 1e-13
    assert np.abs(p.fold_angles).max() < 1e-13
    assert np.allclose(geometry.vertex_normals(V, F, V.shape[0]), [0, 0, 1])
    assert p.face_areas.sum() == pytest.approx(20.0)
