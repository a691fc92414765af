"""The input surface: :class:`Surface`, read from a mesh file or built from arrays.

A ``Surface`` is the polyhedral surface the designer wants to approximate (METHOD.md §1):
a polygon mesh homeomorphic to a disk, faces counter-clockwise seen from the front.
Polygons are kept as polygons (quads, hexagons, mixed), stored *padded* as in
:mod:`rigidfold.topology`: an ``(F, K)`` int array, each row the face's vertices followed
by ``-1``. Closed or higher-genus surfaces are opened to a disk by a *cut*, a list of mesh
edges along which the faces are separated.

Reading files
-------------
Every file goes through trimesh (``trimesh.load_scene(path, process=False,
maintain_order=True)``, the scene half of ``trimesh.load(..., force="mesh")``, so that
the number of meshes in a scene can be checked before they are merged). trimesh
triangulates polygons on load, so for the formats that store polygon records (OBJ with
``v``, ``v/vt``, ``v//vn``, ``v/vt/vn`` and negative indices; ASCII OFF; ASCII PLY) a
small parser of our own reads the vertex and face records, and the polygons are used
with trimesh's vertices once the two agree: the same vertex count and positions, and the
fan triangulation of the polygons equal to trimesh's triangles as vertex sets (or, if
trimesh triangulated otherwise, every polygon side an edge of its triangles). If they
disagree, trimesh's triangles are used and ``meta["polygons"]`` says
``"triangulated by trimesh"``. If trimesh *fails* on a file our parser read completely
(trimesh 5 cannot read OFF polygons of more than four sides, nor OBJ negative indices
in ``v//vn`` form), our records are used and ``meta["reader"]`` says so.

Binary PLY/OFF, STL and GLB give trimesh's triangles. STL has no shared vertex list and
GLB exporters split vertices at normal/texture seams, so for those two the vertices are
merged by position (trimesh ``merge_vertices``, ignoring normals and texture
coordinates); cut indices for them refer to the merged vertices.

Decisions
---------
- **Scenes.** A file whose scene holds more than one mesh instance (a GLB with several
  meshes or several placements of one) is refused ("has 3 meshes (a, b, c); export one"):
  silently concatenating unrelated parts would only fail later as "disconnected". The one
  exception is OBJ, whose groups/materials become separate trimesh geometries but index
  one vertex list: the whole file is one surface. A single GLB instance is placed by its
  scene-graph transform.
- **Unused vertices** are compacted out (trimesh does not with ``process=False``);
  ``meta["dropped_vertices"]`` counts them. Error messages and cut pairs use the indices
  *before* compaction, i.e. the file's vertices (0-based); compaction happens last.
- **Non-finite coordinates** are refused even on an unused vertex: they mean a broken
  export.

Validation
----------
Both entry points, :func:`load_surface` and :func:`surface_from_arrays`, run the same
checks and raise :class:`~rigidfold.errors.InputError` with ``source`` set to the file:
no faces, non-finite coordinates, out-of-range indices, degenerate faces (a repeated
vertex, or an area below ``tol.degenerate_area`` times the mean edge length squared for
the polygon or any triangle of its fan), duplicate faces (same vertex set), non-manifold
edges or vertices, inconsistent orientation, more than one connected component, an
interior vertex with fewer than 3 edges, and not a disk (Euler characteristic
``chi = V - E + F = 2 - 2 g - b`` with ``g`` the genus and ``b`` the number of boundary
loops; a disk has ``g = 0, b = 1``).
"""

from __future__ import annotations

import itertools
import json
import os
import re
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence, Union

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from . import geometry, topology
from .errors import InputError
from .pattern import edge_index

__all__ = [
    "Surface",
    "SurfaceTolerances",
    "load_surface",
    "surface_from_arrays",
    "pad_faces",
    "fan_triangles",
    "FORMATS",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
CutLike = Union[str, "os.PathLike[str]", Sequence[Sequence[int]], NDArray[np.integer], None]

#: File extensions :func:`load_surface` reads (lower case, without the dot).
FORMATS = ("obj", "off", "ply", "stl", "glb", "gltf")

_CUT_HELP = "a JSON list of vertex-index pairs along mesh edges"


@dataclass(frozen=True)
class SurfaceTolerances:
    """Tolerances of surface validation (dimensionless).

    Attributes
    ----------
    degenerate_area : float
        A face (or a triangle of its fan) whose area is below
        ``degenerate_area * mean_edge_length**2`` is degenerate. The default ``1e-10``
        flags only faces that are zero to rounding or nearly so; a merely thin sliver
        passes.
    """

    degenerate_area: float = 1e-10


DEFAULT_TOLERANCES = SurfaceTolerances()


def _frozen(a: ArrayLike, dtype: Any = None) -> NDArray:
    a = np.array(a, dtype=dtype, copy=True)
    a.setflags(write=False)
    return a


# ============================================================================ the type
@dataclass(frozen=True, eq=False)
class Surface:
    """A polygon surface to be tessellated: read-only vertices and padded faces.

    Build one with :func:`load_surface` or :func:`surface_from_arrays`, which validate it
    (a manifold, consistently oriented disk); the constructor itself checks only shapes
    and dtypes.

    Attributes
    ----------
    vertices : (N, 3) float64
        Vertex positions, in ``meta["unit"]`` (default mm).
    faces : (F, K) int64
        Polygons, counter-clockwise seen from the front, padded with ``-1`` up to the
        largest degree ``K`` (``K = 3`` for a triangle mesh).
    meta : Mapping
        Read-only: ``unit`` (default ``"mm"``), ``source`` (file or example), and what the
        loader recorded (``format``, ``reader``, ``polygons``, ``dropped_vertices``,
        ``cut_edges``, ``cut_copies``; ``example`` and ``params`` for bundled examples).

    Examples
    --------
    >>> s = surface_from_arrays([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]],
    ...                         [[0, 1, 2, 3], [1, 4, 2]])
    >>> s.faces.tolist()
    [[0, 1, 2, 3], [1, 4, 2, -1]]
    >>> s.euler_characteristic, len(s.boundary_loops)
    (1, 1)
    """

    vertices: FloatArray
    faces: IntArray
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        V = _frozen(self.vertices, np.float64)
        Fc = _frozen(self.faces, np.int64)
        if V.ndim != 2 or V.shape[1] != 3:
            raise InputError(f"vertices must be an (N, 3) array, got shape {V.shape}")
        if Fc.ndim != 2 or Fc.shape[1] < 3:
            raise InputError(f"faces must be an (F, K) array with K >= 3, got shape {Fc.shape}")
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "faces", Fc)
        m: dict[str, Any] = {"unit": "mm"}
        m.update(self.meta)
        object.__setattr__(self, "meta", MappingProxyType(m))

    # ------------------------------------------------------------------ sizes
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges_vertices.shape[0])

    # ------------------------------------------------------------------ topology
    @cached_property
    def halfedges(self) -> topology.HalfEdges:
        """Half-edge structure (:func:`rigidfold.topology.half_edges`)."""
        return topology.half_edges(self.faces, self.n_vertices, name="faces")

    @cached_property
    def face_degrees(self) -> IntArray:
        """(F,) int: number of vertices (= sides) of each face."""
        return _frozen((self.faces >= 0).sum(axis=1), np.int64)

    @cached_property
    def edges_vertices(self) -> IntArray:
        """(E, 2) int: each undirected edge, oriented like its first half-edge."""
        return _frozen(self.halfedges.edges_vertices)

    @cached_property
    def vertex_degrees(self) -> IntArray:
        """(N,) int: number of edges incident to each vertex."""
        return _frozen(np.bincount(self.edges_vertices.ravel(), minlength=self.n_vertices),
                       np.int64)

    @cached_property
    def boundary_loops(self) -> tuple[IntArray, ...]:
        """Boundary loops as ordered vertex lists, CCW seen from the front (one for a disk)."""
        return tuple(_frozen(L) for L in topology.boundary_loops(self.halfedges,
                                                                 self.n_vertices))

    @cached_property
    def vertices_boundary(self) -> NDArray[np.bool_]:
        """(N,) bool: True for the vertices on the boundary."""
        he = self.halfedges
        on = np.zeros(self.n_vertices, dtype=bool)
        on[he.origin[he.twin < 0]] = True
        return _frozen(on)

    @cached_property
    def euler_characteristic(self) -> int:
        """``V - E + F`` (1 for a disk)."""
        return self.n_vertices - self.n_edges + self.n_faces

    # ------------------------------------------------------------------ geometry
    @cached_property
    def edge_lengths(self) -> FloatArray:
        """(E,) float: length of each edge, in ``meta["unit"]``."""
        ev = self.edges_vertices
        return _frozen(np.linalg.norm(self.vertices[ev[:, 1]] - self.vertices[ev[:, 0]],
                                      axis=1))

    @cached_property
    def mean_edge_length(self) -> float:
        """Mean length of the edges, in ``meta["unit"]``."""
        return float(self.edge_lengths.mean()) if self.n_edges else 0.0

    @cached_property
    def face_normals(self) -> FloatArray:
        """(F, 3) float: unit Newell normals of the polygons (front side)."""
        return _frozen(geometry.polygon_normals(self.vertices, self.faces)[0])

    @cached_property
    def _fan(self) -> tuple[IntArray, IntArray]:
        tri, tri_face = fan_triangles(self.faces)
        return _frozen(tri), _frozen(tri_face)

    def triangles(self) -> tuple[IntArray, IntArray]:
        """Fan triangulation of the polygons.

        Face ``(v0, v1, ..., vk-1)`` becomes ``(v0, vi, vi+1)`` for ``i = 1 .. k-2``, so
        the triangles keep the face's orientation.

        Returns
        -------
        triangles : (T, 3) int64
            ``T = sum(face_degrees - 2)``, CCW seen from the front.
        triangles_face : (T,) int64
            The polygon each triangle comes from (non-decreasing).
        """
        return self._fan


def fan_triangles(faces: IntArray) -> tuple[IntArray, IntArray]:
    """Fan triangulation of padded polygons: ``(T, 3)`` triangles and their ``(T,)`` face."""
    faces = np.asarray(faces, dtype=np.int64)
    deg = (faces >= 0).sum(axis=1)
    ntri = np.maximum(deg - 2, 0)
    tri_face = np.repeat(np.arange(faces.shape[0], dtype=np.int64), ntri)
    start = np.concatenate([[0], np.cumsum(ntri)[:-1]]).astype(np.int64)
    i = np.arange(tri_face.size, dtype=np.int64) - start[tri_face] + 1
    tri = np.stack([faces[tri_face, 0], faces[tri_face, i], faces[tri_face, i + 1]], axis=1)
    return tri.reshape(-1, 3), tri_face


def pad_faces(faces: Iterable[Sequence[int]] | NDArray, *, name: str = "faces") -> IntArray:
    """Polygons as a padded ``(F, K)`` int64 array (``-1`` after each face's vertices).

    ``faces`` is either already an ``(F, K)`` integer array (returned as int64) or a
    sequence of vertex-index sequences of varying length.

    >>> pad_faces([[0, 1, 2, 3], [1, 4, 2]]).tolist()
    [[0, 1, 2, 3], [1, 4, 2, -1]]
    """
    if isinstance(faces, np.ndarray) and faces.dtype != object:
        if faces.ndim != 2:
            if faces.size == 0:
                return np.zeros((0, 3), dtype=np.int64)
            raise InputError(f"{name} must be an (F, K) array or a list of polygons, "
                             f"got shape {faces.shape}")
        if not _integral(faces):
            raise InputError(f"{name} must hold integer vertex indices")
        return faces.astype(np.int64)
    rows = [r if isinstance(r, (list, tuple)) else np.asarray(r).ravel() for r in faces]
    if not rows:
        return np.zeros((0, 3), dtype=np.int64)
    lengths = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    flat = np.asarray(list(itertools.chain.from_iterable(rows)))
    if not _integral(flat):  # error path: find the row to name
        f = next(i for i, r in enumerate(rows) if not _integral(np.asarray(r)))
        raise InputError(f"{name}[{f}] must hold integer vertex indices, got "
                         f"{list(rows[f])}")
    K = max(int(lengths.max()), 3)
    out = np.full((len(rows), K), -1, dtype=np.int64)
    row = np.repeat(np.arange(len(rows)), lengths)
    col = np.arange(flat.size) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    out[row, col] = flat.astype(np.int64)
    return out


def _integral(a: NDArray) -> bool:
    """Integer dtype, or floats that are all whole numbers (an empty array is fine)."""
    if a.size == 0 or a.dtype.kind in "iu":
        return True
    if a.dtype.kind != "f":
        return False
    return bool(np.isfinite(a).all() and np.array_equal(a, np.round(a)))


# ============================================================================ entry points
def surface_from_arrays(
    vertices: ArrayLike,
    faces: Iterable[Sequence[int]] | NDArray,
    *,
    meta: Mapping[str, Any] | None = None,
    cut: CutLike = None,
    source: str | None = None,
    tol: SurfaceTolerances = DEFAULT_TOLERANCES,
) -> Surface:
    """Build and validate a surface from plain arrays.

    Parameters
    ----------
    vertices : (N, 3) float
        Positions, in ``meta["unit"]`` (default mm).
    faces : (F, K) int or sequence of int sequences
        Polygons CCW from the front: a padded array (``-1`` after each face's vertices)
        or a list of vertex lists of any lengths.
    meta : mapping, optional
        Stored on the surface; ``unit`` defaults to ``"mm"``.
    cut : path or (M, 2) int, optional
        Edges to open the mesh along (see :func:`load_surface`); indices into
        ``vertices``.
    source : str, optional
        Name of the input in error messages and ``meta["source"]``.
    tol : SurfaceTolerances
        Validation tolerances.

    Returns
    -------
    Surface
        A validated disk; unused vertices compacted out (``meta["dropped_vertices"]``).

    Raises
    ------
    InputError
        If the input is not a manifold, consistently oriented disk (see the module
        docstring), with ``source`` attached.
    """
    m = dict(meta or {})
    if source is not None:
        m.setdefault("source", source)
    src = source if source is not None else m.get("source")
    try:
        X = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"vertices must be an (N, 3) float array: {exc}", src) from None
    try:
        P = pad_faces(faces)
    except InputError as exc:
        raise exc.at(src) if src else exc
    return _validated(X, P, m, cut, src, tol)


def load_surface(
    path: str | os.PathLike[str],
    *,
    cut: CutLike = None,
    unit: str = "mm",
    tol: SurfaceTolerances = DEFAULT_TOLERANCES,
) -> Surface:
    """Read a surface from a mesh file and validate it as a disk.

    Parameters
    ----------
    path : path-like
        An OBJ, OFF, PLY (ASCII or binary), STL or GLB/glTF file.
    cut : path or (M, 2) int, optional
        Edges to open the surface along, as ``[u, v]`` pairs of 0-based indices into the
        file's vertices (merged vertices for STL/GLB): either such a list or the path of
        a JSON file holding one. Every pair must be an edge of the mesh. The faces on
        the two sides of a cut edge are separated; a vertex becomes as many copies as
        the cut divides its fan of faces into. A cut pair on the boundary changes
        nothing; a cut edge both of whose ends are interior and met by no other cut edge
        is refused (the slit cannot be stored: its faces would share it again).
    unit : str
        Length unit of the file's coordinates, stored as ``meta["unit"]``.
    tol : SurfaceTolerances
        Validation tolerances.

    Returns
    -------
    Surface
        With ``meta`` keys ``unit``, ``source`` (the path), ``format``, ``reader``
        (``"trimesh"``, or ours when trimesh failed), ``polygons`` (``"file records"``,
        ``"triangles"`` or ``"triangulated by trimesh"``), ``dropped_vertices`` and, with
        a cut, ``cut_edges`` (distinct edges) and ``cut_copies`` (vertices added).

    Raises
    ------
    InputError
        ``source`` is the path: unreadable or empty file, not a mesh, several meshes in
        one scene, or any validation failure (see the module docstring).
    """
    p = Path(path)
    src = str(path)
    ext = p.suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise InputError(f"unsupported file type {p.suffix or '(none)'!r}; "
                         f"expected one of {', '.join('.' + e for e in FORMATS)}", src)
    if not p.is_file():
        raise InputError("no such file", src)
    if p.stat().st_size == 0:
        raise InputError("the file is empty", src)
    from .limits import check_limit

    check_limit("RIGIDFOLD_MAX_BYTES", p.stat().st_size, "bytes in the mesh file", src)
    meta: dict[str, Any] = {"unit": unit, "source": src, "format": ext,
                            "reader": "trimesh"}
    records = _read_polygon_records(p, ext, src) if ext in ("obj", "off", "ply") else None
    try:
        X, T = _read_with_trimesh(p, ext, src)
    except _TrimeshFailed as exc:
        if records is None or not records.polygons:
            raise exc.error from None
        # trimesh cannot read some valid files (OFF polygons of more than 4 sides,
        # OBJ negative indices with normals): our records are complete, use them
        meta["reader"] = f"rigidfold (trimesh failed: {exc.error.message})"
        meta["polygons"] = "file records"
        return _validated(records.positions, pad_faces(records.polygons), meta, cut, src,
                          tol)
    faces: IntArray = T
    if ext in ("stl", "glb", "gltf"):
        meta["polygons"] = "triangles"
    elif records is not None and _records_agree(records, X, T):
        faces = pad_faces(records.polygons)
        meta["polygons"] = "file records"
    else:  # a binary variant, or records that disagree with trimesh
        meta["polygons"] = "triangulated by trimesh"
    return _validated(X, faces, meta, cut, src, tol)


# ============================================================================ trimesh side
class _TrimeshFailed(Exception):
    """trimesh could not give a mesh; ``error`` is the InputError to raise if nothing
    else can read the file."""

    def __init__(self, error: InputError) -> None:
        super().__init__(error.message)
        self.error = error


def _read_with_trimesh(p: Path, ext: str, src: str) -> tuple[FloatArray, IntArray]:
    """Vertices and triangles as trimesh reads them (one mesh; STL/GLB merged).

    Raises ``_TrimeshFailed`` (wrapping the InputError to report) when trimesh raises or
    finds no faces; ``InputError`` for a scene of several meshes.
    """
    import trimesh

    try:
        with warnings.catch_warnings():
            # trimesh warns about NaN texture coordinates and the like; our own
            # validation reports what matters for a surface.
            warnings.simplefilter("ignore", RuntimeWarning)
            scene = trimesh.load_scene(str(p), process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many types for a file it cannot parse
        raise _TrimeshFailed(InputError(f"is not a readable {ext.upper()} mesh "
                                        f"(trimesh: {type(exc).__name__}: {exc})", src)
                             ) from exc
    geoms = scene.geometry
    meshes = {k: g for k, g in geoms.items()
              if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0}
    if not meshes:
        points = [g for g in geoms.values() if isinstance(g, trimesh.PointCloud)]
        if points:
            n = sum(len(g.vertices) for g in points)
            msg = f"holds a point cloud ({n} points) and no faces: not a mesh"
        elif any(type(g).__name__ in ("Path2D", "Path3D") for g in geoms.values()):
            msg = "holds curves (a path drawing) and no faces: not a mesh"
        else:
            msg = "has no faces: not a mesh"
        raise _TrimeshFailed(InputError(msg, src))
    nodes = [n for n in scene.graph.nodes_geometry
             if scene.graph[n][1] in meshes]
    if ext == "obj":
        # OBJ groups/materials become several geometries over one vertex list
        gs = list(meshes.values())
        V0 = np.asarray(gs[0].vertices, dtype=np.float64)
        if all(g.vertices.shape == V0.shape and np.array_equal(g.vertices, V0) for g in gs):
            T = np.concatenate([np.asarray(g.faces, dtype=np.int64) for g in gs])
            return V0, T
        mesh = scene.to_mesh()
        return (np.asarray(mesh.vertices, dtype=np.float64),
                np.asarray(mesh.faces, dtype=np.int64))
    if len(nodes) > 1:
        names = ", ".join(sorted({str(scene.graph[n][1]) for n in nodes}))
        raise InputError(f"has {len(nodes)} meshes ({names}); export one mesh", src)
    mesh = scene.to_mesh()  # applies the node's transform
    if ext in ("stl", "glb", "gltf"):
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return (np.asarray(mesh.vertices, dtype=np.float64),
            np.asarray(mesh.faces, dtype=np.int64))


def _records_agree(records: "_Records", X: FloatArray, triangles: IntArray) -> bool:
    """Do our polygon records describe trimesh's triangles over trimesh's vertices?

    Same vertex count and positions (to float32 rounding, which some trimesh readers
    apply), and the fan triangulation equals trimesh's triangles as vertex sets; if
    trimesh triangulated differently, every polygon side must be one of its edges.
    """
    n_vertices = X.shape[0]
    if not records.polygons or records.positions.shape != X.shape:
        return False
    scale = float(np.nanmax(np.abs(X))) if X.size and np.isfinite(X).any() else 1.0
    if not np.allclose(records.positions, X, rtol=1e-6, atol=1e-6 * max(scale, 1e-300),
                       equal_nan=True):
        return False
    P = pad_faces(records.polygons)
    if (P >= n_vertices).any() or (P[:, :3] < 0).any():
        return False
    fan, _ = fan_triangles(P)
    if fan.shape[0] != triangles.shape[0]:
        return False
    a = np.sort(fan, axis=1)
    b = np.sort(triangles, axis=1)
    a = a[np.lexsort(a.T[::-1])]
    b = b[np.lexsort(b.T[::-1])]
    if np.array_equal(a, b):
        return True
    N = np.int64(max(n_vertices, 1))
    sides = _polygon_sides(P)
    tri_edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                triangles[:, [2, 0]]])
    k_sides = np.unique(sides.min(1) * N + sides.max(1))
    k_tri = np.unique(tri_edges.min(1) * N + tri_edges.max(1))
    return bool(np.isin(k_sides, k_tri).all())


def _polygon_sides(P: IntArray) -> IntArray:
    valid = P >= 0
    deg = valid.sum(axis=1)
    k = np.arange(P.shape[1])[None, :]
    nxt = np.take_along_axis(P, np.where(k + 1 < deg[:, None], k + 1, 0), axis=1)
    return np.stack([P[valid], nxt[valid]], axis=1)


# ============================================================================ record parsers
@dataclass(frozen=True)
class _Records:
    """What our own parser read: vertex positions (V, 3) and polygons (0-based)."""

    positions: FloatArray
    polygons: list[list[int]]


def _read_polygon_records(p: Path, ext: str, src: str) -> _Records | None:
    """Vertex positions and polygon face records of an OBJ, OFF or ASCII PLY file;
    None for a binary or unusual variant (whose triangles trimesh gives).

    The parsers loop over records in Python (file reading, not a hot path); they raise
    only for records that are broken in themselves (an OBJ index 0 or out of range, an
    OFF/PLY body shorter than its header)."""
    raw = p.read_bytes()
    if ext == "ply" and b"format ascii" not in raw[:4096]:
        return None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if ext == "obj":
        return _obj_records(text, src)
    if ext == "off":
        return _off_records(text, src)
    return _ply_records(text, src)


def _positions(rows: list[list[str]], what: str, src: str) -> FloatArray:
    """(V, 3) floats from the first three tokens of each row."""
    if not rows:
        return np.zeros((0, 3))
    try:
        return np.array([r[:3] for r in rows], dtype=np.float64).reshape(len(rows), 3)
    except ValueError:
        bad = next(i for i, r in enumerate(rows) if len(r) < 3 or not _all_float(r[:3]))
        raise InputError(f"{what} {bad} ({' '.join(rows[bad])!r}) is not three numbers",
                         src) from None


def _all_float(tokens: list[str]) -> bool:
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return True


def _obj_records(text: str, src: str) -> _Records:
    """``v`` and ``f`` records of an OBJ file: ``v``, ``v/vt``, ``v//vn``, ``v/vt/vn``
    forms, 1-based or negative (relative to the vertices read so far) indices."""
    text = re.sub(r"\\\r?\n", " ", text)  # line continuation
    verts: list[list[str]] = []
    polys: list[list[int]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.split("#", 1)[0].split()
        if not s:
            continue
        tag = s[0]
        if tag == "v":
            verts.append(s[1:4])
        elif tag == "f":
            n_v = len(verts)
            face = []
            for tok in s[1:]:
                head = tok.split("/", 1)[0]
                try:
                    i = int(head)
                except ValueError:
                    raise InputError(f"line {lineno}: face entry {tok!r} is not a vertex "
                                     "index", src) from None
                if i == 0 or i > n_v or i < -n_v:
                    raise InputError(f"line {lineno}: face refers to vertex {i} but "
                                     f"{n_v} vertices are defined before it "
                                     "(OBJ indices start at 1; negative ones count back)",
                                     src)
                face.append(i - 1 if i > 0 else n_v + i)
            polys.append(face)
    return _Records(_positions(verts, "OBJ vertex", src), polys)


def _off_records(text: str, src: str) -> _Records | None:
    """Records of an ASCII OFF file (``OFF``, ``COFF``, ``NOFF``, ``STOFF`` headers, one
    record a line, ``#`` comments); None for a binary or n-dimensional variant."""
    lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        return None
    head = lines[0].split()
    kw = head[0]
    if not kw.endswith("OFF") or kw.startswith("4") or kw.startswith("n") or "BINARY" in head:
        return None
    rest = head[1:]
    i = 1
    if not rest:
        if len(lines) < 2:
            raise InputError("OFF header has no vertex/face counts", src)
        rest = lines[1].split()
        i = 2
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (ValueError, IndexError):
        raise InputError(f"OFF counts line {' '.join(rest)!r} is not 'V F E'", src) from None
    vert_lines = lines[i:i + nv]
    face_lines = lines[i + nv:i + nv + nf]
    if len(vert_lines) < nv or len(face_lines) < nf:
        raise InputError(f"OFF header promises {nv} vertices and {nf} faces but the file "
                         f"ends after {len(vert_lines)} and {len(face_lines)}", src)
    polys = []
    for k, ln in enumerate(face_lines):
        tok = ln.split()
        try:
            cnt = int(tok[0])
            face = [int(t) for t in tok[1:1 + cnt]]
        except ValueError:
            raise InputError(f"OFF face record {k} ({ln!r}) is not 'k i1 ... ik'",
                             src) from None
        if len(face) != cnt:
            raise InputError(f"OFF face record {k} ({ln!r}) lists fewer than {cnt} "
                             "vertices", src)
        polys.append(face)
    return _Records(_positions([ln.split() for ln in vert_lines], "OFF vertex", src), polys)


def _ply_records(text: str, src: str) -> _Records | None:
    """Records of an ASCII PLY file: vertex ``x, y, z`` and the face lists (property
    ``vertex_indices`` or ``vertex_index``, else the face element's first list)."""
    lines = text.splitlines()
    elements: list[tuple[str, int, list[tuple[str, bool]]]] = []
    body_at = None
    for k, ln in enumerate(lines):
        s = ln.split()
        if not s:
            continue
        try:
            if s[0] == "element" and len(s) >= 3:
                elements.append((s[1], int(s[2]), []))
            elif s[0] == "property" and elements:
                if len(s) >= 5 and s[1] == "list":
                    elements[-1][2].append((s[4], True))
                elif len(s) >= 3:
                    elements[-1][2].append((s[2], False))
            elif s[0] == "end_header":
                body_at = k + 1
                break
        except ValueError:
            raise InputError(f"PLY header line {k + 1} ({ln!r}) is malformed", src) from None
    if body_at is None:
        raise InputError("PLY header has no end_header line", src)
    tokens = " ".join(lines[body_at:]).split()
    pos = 0
    polys: list[list[int]] = []
    positions = None
    for name, count, props in elements:
        names = [n for n, _ in props]
        if not any(is_list for _, is_list in props):
            block = tokens[pos:pos + count * len(props)]
            if len(block) < count * len(props):
                raise InputError(f"PLY body ends inside element {name!r}", src)
            if name == "vertex" and {"x", "y", "z"} <= set(names):
                try:
                    arr = np.array(block, dtype=np.float64).reshape(count, len(props))
                except ValueError:
                    raise InputError("PLY vertex element holds non-numbers", src) from None
                positions = arr[:, [names.index("x"), names.index("y"), names.index("z")]]
            pos += count * len(props)
            continue
        want = ("vertex_indices" if "vertex_indices" in names else
                "vertex_index" if "vertex_index" in names else
                next((n for n, is_list in props if is_list), None))
        for _ in range(count):
            for pname, is_list in props:
                if not is_list:
                    pos += 1
                    continue
                try:
                    cnt = int(tokens[pos])
                except (IndexError, ValueError):
                    raise InputError(f"PLY element {name!r} has a malformed list "
                                     f"property {pname!r}", src) from None
                vals = tokens[pos + 1:pos + 1 + cnt]
                pos += 1 + cnt
                if name == "face" and pname == want:
                    try:
                        polys.append([int(v) for v in vals])
                    except ValueError:
                        raise InputError(f"PLY face list {vals} holds non-integers",
                                         src) from None
    if pos > len(tokens):
        raise InputError("PLY body ends before the elements its header declares", src)
    if positions is None:
        return None
    return _Records(positions, polys)


# ============================================================================ validation
def _validated(X: FloatArray, P: IntArray, meta: dict[str, Any], cut: CutLike,
               src: str | None, tol: SurfaceTolerances) -> Surface:
    """All checks of the module docstring; returns the (cut, compacted) surface."""
    from .limits import check_limit

    check_limit("RIGIDFOLD_MAX_VERTICES", X.shape[0] if X.ndim else 0, "vertices", src)
    check_limit("RIGIDFOLD_MAX_FACES", P.shape[0] if P.ndim else 0, "faces", src)
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError(f"vertices must be an (N, 3) array, got shape {X.shape}", src)
    N = X.shape[0]
    if P.shape[0] == 0:
        raise InputError("has no faces", src)
    if P.ndim != 2 or P.shape[1] < 3:
        raise InputError(f"faces must be an (F, K) array with K >= 3, got shape {P.shape}",
                         src)
    valid = P >= 0
    deg = valid.sum(axis=1)
    bad = np.flatnonzero(deg < 3)
    if bad.size:
        f = int(bad[0])
        raise InputError(f"face {f} has {deg[f]} vertices {P[f, :deg[f]].tolist()}; "
                         "a face needs at least 3", src)
    trailing = np.arange(P.shape[1])[None, :] < deg[:, None]
    bad = np.flatnonzero((valid != trailing).any(axis=1))
    if bad.size:
        raise InputError(f"face {bad[0]} has a negative vertex index: "
                         f"{P[bad[0]].tolist()}", src)
    over = np.argwhere(P >= N)
    if over.size:
        f, i = over[0]
        raise InputError(f"face {f} refers to vertex {P[f, i]} but there are {N} vertices",
                         src)
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        v = int(bad[0])
        more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
        raise InputError(f"vertex {v} has a non-finite coordinate {X[v].tolist()}{more}",
                         src)

    # every check names the caller's (file's) indices; unused vertices are compacted
    # out only at the end
    cut_pairs = None if cut is None else _cut_pairs(cut, N, src)
    _check_faces(X, P, src, tol)
    he = _topology_or_raise(P, N, src)
    suffix = ""
    if cut_pairs is not None:
        X, P, n_cut, copies = _open_along(X, P, he, cut_pairs, src)
        meta["cut_edges"] = n_cut
        meta["cut_copies"] = copies
        he = _topology_or_raise(P, X.shape[0], src)
        suffix = " after the cut"
    used = np.zeros(X.shape[0], dtype=bool)
    used[P[P >= 0]] = True
    _check_disk(used, P, he, src, suffix, cut_pairs is not None)
    dropped = int((~used).sum())
    if dropped:
        new_index = np.cumsum(used) - 1
        P = np.where(P >= 0, new_index[np.maximum(P, 0)], -1)
        X = X[used]
    meta["dropped_vertices"] = dropped
    return Surface(X, P, meta)


def _check_faces(X: FloatArray, P: IntArray, src: str | None,
                 tol: SurfaceTolerances) -> None:
    """Repeated vertices, zero-area faces, duplicate faces."""
    valid = P >= 0
    K = P.shape[1]
    srt = np.sort(np.where(valid, P, -1 - np.arange(K)[None, :]), axis=1)
    rep = np.flatnonzero((srt[:, 1:] == srt[:, :-1]).any(axis=1))
    if rep.size:
        f = int(rep[0])
        row = P[f][valid[f]]
        vals, cnt = np.unique(row, return_counts=True)
        raise InputError(f"face {f} {row.tolist()} repeats vertex {int(vals[cnt > 1][0])}: "
                         "a degenerate face", src)
    # degenerate area, relative to the mean edge length squared
    sides = _polygon_sides(P)
    mean_len = float(np.linalg.norm(X[sides[:, 1]] - X[sides[:, 0]], axis=1).mean())
    limit = tol.degenerate_area * mean_len ** 2
    _, area = geometry.polygon_normals(X, P)
    tri, tri_face = fan_triangles(P)
    tri_area = geometry.face_areas(X, tri)
    small = np.zeros(P.shape[0], dtype=bool)
    small |= area <= limit
    np.logical_or.at(small, tri_face, tri_area <= limit)
    bad = np.flatnonzero(small)
    if bad.size:
        f = int(bad[0])
        more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
        raise InputError(
            f"face {f} {P[f][valid[f]].tolist()} is degenerate: its area "
            f"{area[f]:.3g} (smallest fan triangle {tri_area[tri_face == f].min():.3g}) is "
            f"below {tol.degenerate_area:g} x mean edge length^2 = {limit:.3g}{more}", src)
    # duplicate faces: the same vertex set
    order = np.lexsort(srt.T[::-1])
    s = srt[order]
    same = np.flatnonzero((s[1:] == s[:-1]).all(axis=1))
    if same.size:
        a, b = sorted((int(order[same[0]]), int(order[same[0] + 1])))
        raise InputError(f"faces {a} and {b} have the same vertices "
                         f"{sorted(P[a][valid[a]].tolist())}: a duplicate face", src)


def _topology_or_raise(P: IntArray, N: int, src: str | None) -> topology.HalfEdges:
    """Half-edges, checked for manifold edges and vertices and consistent orientation."""
    try:
        he = topology.half_edges(P, N, name="faces")
        topology.vertex_rings(he, N)
        topology.boundary_loops(he, N)
    except InputError as exc:
        raise exc.at(src) if src else exc
    return he


def _check_disk(used: NDArray[np.bool_], P: IntArray, he: topology.HalfEdges,
                src: str | None, suffix: str, has_cut: bool) -> None:
    """One component, interior degree >= 3, and a disk by its Euler characteristic
    (counting only the vertices ``used`` by a face)."""
    N = used.size
    F = P.shape[0]
    inner = he.twin >= 0
    g = sp.coo_matrix((np.ones(int(inner.sum()), np.int8),
                       (he.face[inner], he.face[he.twin[inner]])), shape=(F, F))
    n_comp, labels = connected_components(g, directed=False)
    if n_comp > 1:
        sizes = np.sort(np.bincount(labels))[::-1]
        shown = ", ".join(str(int(x)) for x in sizes[:5]) + (", ..." if n_comp > 5 else "")
        raise InputError(f"is disconnected{suffix}: {n_comp} separate pieces "
                         f"({shown} faces); give one piece", src)
    boundary_v = np.zeros(N, dtype=bool)
    boundary_v[he.origin[~inner]] = True
    vdeg = np.bincount(he.edges_vertices.ravel(), minlength=N)
    low = np.flatnonzero(used & ~boundary_v & (vdeg < 3))
    if low.size:
        v = int(low[0])
        raise InputError(f"interior vertex {v} has only {vdeg[v]} edges (at least 3 "
                         "expected): the faces around it fold onto each other", src)
    E = he.edges_vertices.shape[0]
    chi = int(used.sum()) - E + F
    b = len(topology.boundary_loops(he, N))
    genus2 = 2 - b - chi
    if chi == 1 and b == 1:
        return
    genus = genus2 // 2
    how = (f"give a cut with --cut cut.json ({_CUT_HELP}) that opens it to a disk"
           if not has_cut else "the cut must open it to a single disk")
    if b == 0:
        what = f"closed surface (genus {genus}, no boundary)"
    elif b == 2 and genus == 0:
        what = "2 boundary loops, genus 0 (an annulus)"
        if not has_cut:
            how = (f"cut it to a disk with --cut cut.json ({_CUT_HELP}) along a chain of "
                   "edges joining the two loops")
    else:
        what = (f"{b} boundary loop{'s' if b != 1 else ''}, genus {genus}")
        if not has_cut:
            how = f"cut it to a disk with --cut cut.json ({_CUT_HELP})"
    raise InputError(f"is not a disk{suffix}: {what} (Euler characteristic {chi}); {how}",
                     src)


# ============================================================================ cutting
def _cut_pairs(cut: CutLike, N: int, src: str | None) -> IntArray:
    """The cut as an (M, 2) int array of vertex pairs, read from JSON if a path."""
    where = src
    if isinstance(cut, (str, os.PathLike)):
        where = str(cut)
        try:
            data = json.loads(Path(cut).read_text())
        except FileNotFoundError:
            raise InputError("cut file not found", where) from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"cut file is not JSON ({exc})", where) from None
    else:
        data = cut
    try:
        arr = np.asarray(data)
    except ValueError:
        arr = np.asarray([], dtype=object)
    if arr.size == 0 and arr.ndim == 1:
        return np.zeros((0, 2), dtype=np.int64)
    if (arr.ndim != 2 or arr.shape[1] != 2 or arr.dtype.kind not in "iuf"
            or not np.array_equal(arr, np.round(arr))):
        raise InputError(f"a cut must be {_CUT_HELP}, e.g. [[0, 5], [5, 9]]", where)
    arr = arr.astype(np.int64)
    bad = np.flatnonzero(((arr < 0) | (arr >= N)).any(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InputError(f"cut pair {k} {arr[k].tolist()} refers to a vertex outside "
                         f"0..{N - 1}", where)
    return arr


def _open_along(X: FloatArray, P: IntArray, he: topology.HalfEdges, pairs: IntArray,
                src: str | None) -> tuple[FloatArray, IntArray, int, int]:
    """Separate the faces across the cut edges; each corner group becomes a vertex.

    Across every interior edge that is not cut, the two corners at each end of the
    edge (one in each face) are joined; the connected groups of corners around a vertex
    are its copies (:func:`rigidfold.topology.corner_groups`).

    Vertex ``v``'s copy that holds its first corner keeps the index ``v``; the other
    copies are appended after the original ``N`` vertices, so the cut does not
    renumber the surface.

    Returns
    -------
    vertices, faces, n_cut_edges, n_copies_added
    """
    N = X.shape[0]
    e = edge_index(he.edges_vertices, pairs, N)
    miss = np.flatnonzero(e < 0)
    if miss.size:
        k = int(miss[0])
        raise InputError(f"cut pair {k} {pairs[k].tolist()} is not an edge of the mesh", src)
    is_cut = np.zeros(he.edges_vertices.shape[0], dtype=bool)
    is_cut[e] = True
    eh = he.edges_halfedges
    keep = (eh[:, 1] >= 0) & ~is_cut
    h, t = eh[keep, 0], eh[keep, 1]
    # corner h (origin of h) meets corner next[t] (origin of next[t] = target of t);
    # corner next[h] meets corner t
    n_groups, label = topology.corner_groups(he.count, np.concatenate([h, he.next[h]]),
                                             np.concatenate([he.next[t], t]))
    # a cut edge whose two ends both stay one vertex (an interior end met by no other
    # cut edge) is a slit an indexed mesh cannot hold: the faces would share it again
    ch = eh[is_cut & (eh[:, 1] >= 0)]
    h, t = ch[:, 0], ch[:, 1]
    shut = (label[h] == label[he.next[t]]) & (label[he.next[h]] == label[t])
    if shut.any():
        k = int(np.flatnonzero(e == he.edge[h[np.flatnonzero(shut)[0]]])[0])
        raise InputError(f"cut pair {k} {pairs[k].tolist()} opens nothing: both its ends "
                         "are interior "
                         "vertices met by no other cut edge, so the slit closes again; "
                         "continue the cut to the boundary or to other cut edges "
                         "(a tree of cut edges opens a closed surface)", src)
    # number the copies: the copy holding a vertex's first corner keeps the vertex's
    # index, the other copies are appended in order of (vertex, first corner)
    first_corner = np.full(n_groups, he.count, dtype=np.int64)
    np.minimum.at(first_corner, label, np.arange(he.count, dtype=np.int64))
    group_vertex = he.origin[first_corner]
    order = np.lexsort((first_corner, group_vertex))
    is_primary = np.ones(n_groups, dtype=bool)
    is_primary[order[1:]] = group_vertex[order[1:]] != group_vertex[order[:-1]]
    new_id = np.empty(n_groups, dtype=np.int64)
    new_id[is_primary] = group_vertex[is_primary]
    extra = order[~is_primary[order]]
    new_id[extra] = N + np.arange(extra.size, dtype=np.int64)
    vertex_of = np.concatenate([np.arange(N, dtype=np.int64), group_vertex[extra]])
    faces = np.full(P.shape, -1, dtype=np.int64)
    faces[he.face, he.corner] = new_id[label]
    return X[vertex_of], faces, int(np.unique(e).size), int(extra.size)
