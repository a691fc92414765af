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


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (..., 3) arrays; several times faster than ``np.cross``
    on the long arrays of a mesh (no axis juggling)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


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
    return _unit(cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def face_areas(coords: FloatArray, faces: IntArray) -> FloatArray:
    """Triangle areas, shape (F,)."""
    p = coords[faces]
    return 0.5 * np.linalg.norm(cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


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
    return np.arctan2(np.linalg.norm(cross(a, b), axis=2), np.einsum("fij,fij->fi", a, b))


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
    rho[inner] = np.arctan2(np.einsum("ij,ij->i", cross(n1, n0), e),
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
    cr = cross(cur, nxt) * valid[..., None]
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


def sector_angle_gradients(coords: FloatArray, faces: IntArray) -> tuple[FloatArray, FloatArray]:
    """Sector angles and their closed-form gradients.

    Returns
    -------
    theta : (F, 3)
        Angle at corner i of each triangle.
    grad : (F, 3, 3, 3)
        ``grad[f, i, j]`` is d theta[f, i] / d coords[faces[f, j]] (a 3-vector).

    Notes
    -----
    At corner ``a`` with ``e1 = b - a``, ``e2 = c - a`` (``b``, ``c`` the next corners
    CCW) and unit normal ``n``: ``d theta / d b = -(n x e1) / |e1|^2``,
    ``d theta / d c = (n x e2) / |e2|^2`` and ``d theta / d a = -(d/db + d/dc)``
    (translation invariance). Undefined for a degenerate triangle (n = 0 gives 0).
    """
    p = coords[faces]
    n = face_normals(coords, faces)
    e1 = np.roll(p, -1, axis=1) - p  # a -> b, per corner
    e2 = np.roll(p, 1, axis=1) - p   # a -> c
    theta = np.arctan2(np.linalg.norm(cross(e1, e2), axis=2), np.einsum("fij,fij->fi", e1, e2))
    nn = n[:, None, :]
    gb = -cross(nn, e1) / np.einsum("fij,fij->fi", e1, e1)[..., None]
    gc = cross(nn, e2) / np.einsum("fij,fij->fi", e2, e2)[..., None]
    F = faces.shape[0]
    grad = np.zeros((F, 3, 3, 3))
    i = np.arange(3)
    grad[:, i, i] = -(gb + gc)
    grad[:, i, (i + 1) % 3] = gb
    grad[:, i, (i + 2) % 3] = gc
    return theta, grad


def fold_angle_gradients(coords: FloatArray, faces: IntArray, edges_vertices: IntArray,
                         edges_faces: IntArray) -> tuple[FloatArray, IntArray, FloatArray]:
    """Fold angles of interior edges and their closed-form gradients.

    Returns
    -------
    rho : (Ei,)
        Fold angles of the interior edges ``inner = edges_faces[:, 1] >= 0``, in order.
    verts : (Ei, 4) int
        ``u, v, a, b``: the edge (u -> v along the left face), the left face's third
        vertex ``a`` and the right face's third vertex ``b``.
    grad : (Ei, 4, 3)
        d rho / d coords[verts].

    Notes
    -----
    With ``h_a``, ``h_b`` the heights of the wing vertices over the edge and unit front
    normals ``n0`` (left), ``n1`` (right), lifting a wing towards its front makes the fold
    more of a valley: ``d rho / d a = n0 / h_a``, ``d rho / d b = n1 / h_b``. With the
    feet ``t_a = (a - u).e / |e|^2`` (likewise ``t_b``), translation and rotation
    invariance give ``d rho / d v = -(t_a d/da + t_b d/db)`` and
    ``d rho / d u = -((1 - t_a) d/da + (1 - t_b) d/db)``.
    """
    inner = np.flatnonzero(edges_faces[:, 1] >= 0)
    ev = edges_vertices[inner]
    f0 = faces[edges_faces[inner, 0]]
    f1 = faces[edges_faces[inner, 1]]
    u, v = ev[:, 0], ev[:, 1]
    a = f0.sum(1) - u - v
    b = f1.sum(1) - u - v
    X = coords
    e = X[v] - X[u]
    ee = np.einsum("ij,ij->i", e, e)
    le = np.sqrt(ee)
    c0 = cross(X[v] - X[u], X[a] - X[u])  # left face (u, v, a) normal * 2 area
    c1 = cross(X[u] - X[v], X[b] - X[v])  # right face (v, u, b)
    A0 = np.linalg.norm(c0, axis=1)
    A1 = np.linalg.norm(c1, axis=1)
    n0 = c0 / A0[:, None]
    n1 = c1 / A1[:, None]
    ehat = e / le[:, None]
    rho = np.arctan2(np.einsum("ij,ij->i", cross(n1, n0), ehat), np.einsum("ij,ij->i", n0, n1))
    ga = n0 * (le / A0)[:, None]  # n0 / h_a with h_a = |c0| / |e|
    gb = n1 * (le / A1)[:, None]
    ta = np.einsum("ij,ij->i", X[a] - X[u], e) / ee
    tb = np.einsum("ij,ij->i", X[b] - X[u], e) / ee
    gv = -(ta[:, None] * ga + tb[:, None] * gb)
    gu = -((1 - ta)[:, None] * ga + (1 - tb)[:, None] * gb)
    verts = np.stack([u, v, a, b], axis=1)
    return rho, verts, np.stack([gu, gv, ga, gb], axis=1)
