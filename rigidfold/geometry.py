"""Vectorised geometry of triangle meshes: normals, areas, sector and fold angles.

Conventions (stated once, used everywhere)
------------------------------------------
- Faces are counter-clockwise seen from the *front*; the front normal is
  ``(b - a) x (c - a)`` normalised.
- The fold angle ``rho`` of an interior edge is the signed angle between the normals of
  its two faces, in ``[-pi, pi]``: 0 flat, **valley > 0** (the fronts of the two faces
  turn towards each other), mountain < 0 — the FOLD convention. Boundary edges have 0.
- Angles in radians, lengths in the mesh's unit (mm by default).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "face_normals",
    "face_areas",
    "sector_angles",
    "fold_angles",
    "vertex_normals",
    "angle_sums",
    "polygon_normals",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)


def face_normals(coords: FloatArray, faces: IntArray) -> FloatArray:
    """Unit front normals, shape (F, 3); zero for a degenerate face.

    >>> import numpy as np
    >>> face_normals(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    array([[0., 0., 1.]])
    """
    p = coords[faces]
    return _unit(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def face_areas(coords: FloatArray, faces: IntArray) -> FloatArray:
    """Triangle areas, shape (F,)."""
    p = coords[faces]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def sector_angles(coords: FloatArray, faces: IntArray) -> FloatArray:
    """Interior angle of each triangle at each corner, shape (F, 3), radians.

    ``atan2(|a x b|, a . b)`` is accurate for angles near 0 and near pi alike.

    >>> import numpy as np
    >>> t = sector_angles(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    >>> bool(np.allclose(t, [[np.pi / 2, np.pi / 4, np.pi / 4]]))
    True
    """
    p = coords[faces]
    a = np.roll(p, -1, axis=1) - p  # to the next corner
    b = np.roll(p, 1, axis=1) - p   # to the previous corner
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=2), np.einsum("fij,fij->fi", a, b))


def fold_angles(coords: FloatArray, faces: IntArray, edges_vertices: IntArray,
                edges_faces: IntArray) -> FloatArray:
    """Signed fold angle of every edge, shape (E,), radians, valley > 0, boundary 0.

    ``edges_faces[e, 0]`` must be the face that traverses ``edges_vertices[e]`` from
    its first to its second vertex (as :func:`rigidfold.topology.edge_topology` returns).

    Notes
    -----
    With unit edge direction ``e`` (from u to v), left normal ``n0`` and right normal
    ``n1``: ``rho = atan2((n1 x n0) . e, n0 . n1)``.
    """
    E = edges_vertices.shape[0]
    rho = np.zeros(E)
    inner = edges_faces[:, 1] >= 0
    if not inner.any():
        return rho
    n = face_normals(coords, faces)
    n0 = n[edges_faces[inner, 0]]
    n1 = n[edges_faces[inner, 1]]
    e = _unit(coords[edges_vertices[inner, 1]] - coords[edges_vertices[inner, 0]])
    rho[inner] = np.arctan2(np.einsum("ij,ij->i", np.cross(n1, n0), e),
                            np.einsum("ij,ij->i", n0, n1))
    return rho


def angle_sums(coords: FloatArray, faces: IntArray, n_vertices: int) -> FloatArray:
    """Sum of the sector angles at each vertex, shape (N,)."""
    return np.bincount(faces.ravel(), weights=sector_angles(coords, faces).ravel(),
                       minlength=n_vertices)


def polygon_normals(coords: FloatArray, faces: IntArray) -> tuple[FloatArray, FloatArray]:
    """Newell normals of padded polygons: unit normals (F, 3) and vector areas' norms (F,).

    ``faces`` is padded with ``-1`` (see :mod:`rigidfold.topology`). The Newell vector
    is twice the projected area vector, so the area is half its norm; it is exact for
    planar polygons and a robust average plane for slightly warped ones.
    """
    faces = np.asarray(faces)
    valid = faces >= 0
    deg = valid.sum(axis=1)
    k = np.arange(faces.shape[1])[None, :]
    nxt_idx = np.where(k + 1 < deg[:, None], k + 1, 0)
    cur = coords[np.where(valid, faces, 0)]
    nxt = coords[np.take_along_axis(np.where(valid, faces, 0), nxt_idx, axis=1)]
    cr = np.cross(cur, nxt) * valid[..., None]
    vec = 0.5 * cr.sum(axis=1)
    area = np.linalg.norm(vec, axis=1)
    return _unit(vec), area


def vertex_normals(coords: FloatArray, faces: IntArray, n_vertices: int) -> FloatArray:
    """Area-weighted unit vertex normals of a padded polygon mesh, shape (N, 3).

    Each face contributes its vector area (Newell) to each of its vertices.
    """
    faces = np.asarray(faces)
    unit, area = polygon_normals(coords, faces)
    vec = unit * area[:, None]
    valid = faces >= 0
    fidx = np.nonzero(valid)[0]
    acc = np.zeros((n_vertices, 3))
    np.add.at(acc, faces[valid], vec[fidx])
    return _unit(acc)
