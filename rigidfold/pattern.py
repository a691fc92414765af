"""The core type: :class:`Pattern`, a triangulated crease pattern with 3D coordinates.

A ``Pattern`` is a frozen bag of read-only numpy arrays named as FOLD names them, so that
reading and writing FOLD is a rename. Every derived quantity (sector angles, fold
angles, one-rings, boundary loops) is a vectorised function of those arrays, cached on
first use and never stored twice. Stages never mutate a pattern; they return a new one
(:meth:`Pattern.with_coords` for another state of the same sheet).

Sign conventions
----------------
- ``faces_vertices`` are triangles, counter-clockwise seen from the **front** (the side
  of the target surface; tucks lie behind it).
- ``edges_vertices[e]`` is oriented so that ``edges_faces[e, 0]`` runs along it;
  ``edges_faces[e, 1]`` is the face on the other side, or ``-1`` on the boundary.
- Fold angle ``rho`` in ``[-pi, pi]``: 0 flat, **valley > 0**, mountain < 0 (FOLD's
  ``edges_foldAngle`` is the same quantity in degrees).
- Units: the surface's length unit (``meta["unit"]``, default ``"mm"``) and radians.

Assignments (FOLD 1.2 letters): ``M`` mountain, ``V`` valley, ``F`` flat (a crease that
is unfolded in this state), ``U`` unassigned, ``B`` boundary, ``C`` cut, ``J`` join (a
triangulation edge inside a rigid panel, held at 0). Face roles: ``surface`` (a polygon
of the target surface) or ``tuck`` (hidden behind it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from . import geometry, topology
from .errors import InputError

__all__ = ["Pattern", "ASSIGNMENTS", "ROLES"]

ASSIGNMENTS = ("B", "M", "V", "F", "U", "C", "J")
ROLES = ("surface", "tuck")

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _frozen(a: NDArray) -> NDArray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Pattern:
    """A triangulated crease pattern (see the module docstring for conventions).

    Attributes
    ----------
    vertices_coords : (N, 3) float64
        Coordinates in this state, in ``meta["unit"]``; z = 0 for a flat pattern.
    faces_vertices : (F, 3) int64
        Triangles, CCW seen from the front.
    edges_vertices : (E, 2) int64
        Derived once from the faces; oriented along ``edges_faces[:, 0]``.
    edges_faces : (E, 2) int64
        Left and right face, ``-1`` on the boundary.
    edges_assignment : (E,) str
        One of :data:`ASSIGNMENTS`.
    faces_role : (F,) str
        One of :data:`ROLES`.
    vertices_target : (N, 3) float64
        Where a surface vertex should land (fitting); NaN where none.
    meta : Mapping
        Generator parameters, ``unit``, ``source`` (read-only mapping).

    Build one with :meth:`from_faces`, which derives the edges.
    """

    vertices_coords: FloatArray
    faces_vertices: IntArray
    edges_vertices: IntArray
    edges_faces: IntArray
    edges_assignment: NDArray[np.str_]
    faces_role: NDArray[np.str_]
    vertices_target: FloatArray
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("vertices_coords", "faces_vertices", "edges_vertices", "edges_faces",
                     "edges_assignment", "faces_role", "vertices_target"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))
        N, F, E = self.n_vertices, self.n_faces, self.n_edges
        shapes = {
            "vertices_coords": (N, 3), "faces_vertices": (F, 3), "edges_vertices": (E, 2),
            "edges_faces": (E, 2), "edges_assignment": (E,), "faces_role": (F,),
            "vertices_target": (N, 3),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise InputError(f"{name} has shape {getattr(self, name).shape}, "
                                 f"expected {shape}")
        bad = ~np.isin(self.edges_assignment, ASSIGNMENTS)
        if bad.any():
            e = int(np.flatnonzero(bad)[0])
            raise InputError(f"edges_assignment[{e}] is {self.edges_assignment[e]!r}, "
                             f"expected one of {''.join(ASSIGNMENTS)}")
        bad = ~np.isin(self.faces_role, ROLES)
        if bad.any():
            f = int(np.flatnonzero(bad)[0])
            raise InputError(f"faces_role[{f}] is {self.faces_role[f]!r}, expected one of {ROLES}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_faces(
        cls,
        vertices_coords: NDArray,
        faces_vertices: NDArray,
        *,
        assignment: Mapping[tuple[int, int], str] | tuple[NDArray, NDArray] | None = None,
        default_assignment: str = "U",
        faces_role: NDArray | None = None,
        vertices_target: NDArray | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> "Pattern":
        """Build a pattern from coordinates and triangles, deriving the edges.

        Parameters
        ----------
        vertices_coords : (N, 2) or (N, 3) float
            2D coordinates get z = 0.
        faces_vertices : (F, 3) int
            Triangles, CCW from the front.
        assignment
            Either ``(edges_vertices, letters)`` arrays or a mapping from vertex pairs (in
            any order) to letters. Boundary edges are always ``B`` unless given as ``C``;
            interior edges not given get ``default_assignment``.
        faces_role : (F,) str, optional
            Default ``"surface"``.
        vertices_target : (N, 3) float, optional
            Default all NaN.
        meta : mapping, optional
            ``unit`` defaults to ``"mm"``.

        Raises
        ------
        InputError
            Non-finite coordinates, non-manifold or inconsistently oriented faces, an
            assignment for a pair of vertices that is not an edge, or an interior edge
            assigned ``B``.
        """
        X = np.asarray(vertices_coords, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] not in (2, 3):
            raise InputError(f"vertices_coords must be (N, 2) or (N, 3), got shape {X.shape}")
        if X.shape[1] == 2:
            X = np.hstack([X, np.zeros((X.shape[0], 1))])
        bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
        if bad.size:
            raise InputError(f"vertices_coords[{bad[0]}] is not finite: {X[bad[0]].tolist()}")
        Fv = np.asarray(faces_vertices, dtype=np.int64)
        if Fv.ndim != 2 or Fv.shape[1] != 3:
            raise InputError(f"faces_vertices must be (F, 3) triangles, got shape {Fv.shape}")
        N = X.shape[0]
        ev, ef, _ = topology.edge_topology(Fv, N)
        E = ev.shape[0]
        letters = np.full(E, default_assignment, dtype="<U1")
        if assignment is not None:
            if isinstance(assignment, Mapping):
                pairs = np.array(list(assignment.keys()), dtype=np.int64).reshape(-1, 2)
                vals = np.array(list(assignment.values()), dtype="<U1")
            else:
                pairs = np.asarray(assignment[0], dtype=np.int64).reshape(-1, 2)
                vals = np.asarray(assignment[1], dtype="<U1")
            idx = edge_index(ev, pairs, N)
            missing = np.flatnonzero(idx < 0)
            if missing.size:
                k = int(missing[0])
                raise InputError(f"an assignment is given for vertices "
                                 f"{pairs[k].tolist()}, which are not joined by an edge")
            letters[idx] = vals
        boundary = ef[:, 1] < 0
        wrong = np.flatnonzero(~boundary & (letters == "B"))
        if wrong.size:
            e = int(wrong[0])
            raise InputError(f"edge {ev[e].tolist()} is assigned B but has faces on both sides")
        letters[boundary & (letters != "C")] = "B"
        role = (np.full(Fv.shape[0], "surface", dtype="<U7") if faces_role is None
                else np.asarray(faces_role, dtype="<U7"))
        target = (np.full((N, 3), np.nan) if vertices_target is None
                  else np.asarray(vertices_target, dtype=np.float64))
        m = {"unit": "mm"}
        m.update(meta or {})
        return cls(X, Fv, ev, ef, letters, role, target, m)

    def with_coords(self, vertices_coords: NDArray, **meta: Any) -> "Pattern":
        """The same sheet in another state (same topology, new coordinates)."""
        X = np.asarray(vertices_coords, dtype=np.float64)
        if X.shape[1] == 2:
            X = np.hstack([X, np.zeros((X.shape[0], 1))])
        m = dict(self.meta)
        m.update(meta)
        return Pattern(X, self.faces_vertices, self.edges_vertices, self.edges_faces,
                       self.edges_assignment, self.faces_role, self.vertices_target, m)

    def replace(self, **fields: Any) -> "Pattern":
        """A copy with some fields replaced (topology fields must stay consistent)."""
        kw = {name: getattr(self, name) for name in (
            "vertices_coords", "faces_vertices", "edges_vertices", "edges_faces",
            "edges_assignment", "faces_role", "vertices_target", "meta")}
        kw.update(fields)
        return Pattern(**kw)

    # ------------------------------------------------------------------ sizes
    @property
    def n_vertices(self) -> int:
        return int(self.vertices_coords.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces_vertices.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges_vertices.shape[0])

    @property
    def euler_characteristic(self) -> int:
        """V - E + F counting only vertices that belong to a face (1 for a disk)."""
        used = np.unique(self.faces_vertices).size
        return used - self.n_edges + self.n_faces

    # ------------------------------------------------------------------ topology
    @cached_property
    def halfedges(self) -> topology.HalfEdges:
        return topology.half_edges(self.faces_vertices, self.n_vertices)

    @cached_property
    def faces_edges(self) -> IntArray:
        """(F, 3) edge of each face side: ``faces_edges[f, i]`` joins corners i, i+1."""
        he = self.halfedges
        out = np.empty((self.n_faces, 3), dtype=np.int64)
        out[he.face, he.corner] = he.edge
        return _frozen(out)

    @cached_property
    def boundary_loops(self) -> tuple[IntArray, ...]:
        """Ordered boundary loops, CCW seen from the front (see topology.boundary_loops)."""
        return tuple(_frozen(L) for L in topology.boundary_loops(self.halfedges,
                                                                 self.n_vertices))

    @cached_property
    def vertices_boundary(self) -> NDArray[np.bool_]:
        """(N,) True on the boundary (or for a vertex in no face)."""
        on = np.ones(self.n_vertices, dtype=bool)
        on[np.unique(self.faces_vertices)] = False
        b = self.edges_faces[:, 1] < 0
        on[self.edges_vertices[b].ravel()] = True
        return _frozen(on)

    @cached_property
    def interior_vertices(self) -> IntArray:
        return _frozen(np.flatnonzero(~self.vertices_boundary))

    @cached_property
    def vertex_rings(self) -> tuple[IntArray, IntArray]:
        """CSR one-rings ``(ptr, corners)``: the corners (flattened ``f * 3 + i``) around
        each vertex, CCW seen from the front, starting on the boundary for boundary
        vertices. ``faces = corners // 3``; the ring's vertices in order are
        ``faces_vertices.ravel()[next corner]``."""
        ptr, ring, _ = topology.vertex_rings(self.halfedges, self.n_vertices)
        return _frozen(ptr), _frozen(ring)

    # ------------------------------------------------------------------ geometry
    @cached_property
    def face_normals(self) -> FloatArray:
        return _frozen(geometry.face_normals(self.vertices_coords, self.faces_vertices))

    @cached_property
    def face_areas(self) -> FloatArray:
        return _frozen(geometry.face_areas(self.vertices_coords, self.faces_vertices))

    @cached_property
    def sector_angles(self) -> FloatArray:
        """(F, 3) corner angles, radians."""
        return _frozen(geometry.sector_angles(self.vertices_coords, self.faces_vertices))

    @cached_property
    def fold_angles(self) -> FloatArray:
        """(E,) signed fold angles, radians, valley > 0, 0 on the boundary."""
        return _frozen(geometry.fold_angles(self.vertices_coords, self.faces_vertices,
                                            self.edges_vertices, self.edges_faces))

    @cached_property
    def angle_sums(self) -> FloatArray:
        """(N,) sum of sector angles at each vertex."""
        return _frozen(np.bincount(self.faces_vertices.ravel(),
                                   weights=self.sector_angles.ravel(),
                                   minlength=self.n_vertices))

    @cached_property
    def developability_residual(self) -> FloatArray:
        """(len(interior_vertices),) ``2 pi - sum theta`` at each interior vertex (eq. 1)."""
        return _frozen(2.0 * np.pi - self.angle_sums[self.interior_vertices])

    @cached_property
    def edge_lengths(self) -> FloatArray:
        d = self.vertices_coords[self.edges_vertices[:, 1]] - \
            self.vertices_coords[self.edges_vertices[:, 0]]
        return _frozen(np.linalg.norm(d, axis=1))

    def counts(self) -> dict[str, dict[str, int]]:
        """Counts of edges by assignment and faces by role."""
        a, na = np.unique(self.edges_assignment, return_counts=True)
        r, nr = np.unique(self.faces_role, return_counts=True)
        return {"edges_assignment": {str(k): int(v) for k, v in zip(a, na)},
                "faces_role": {str(k): int(v) for k, v in zip(r, nr)}}


def edge_index(edges_vertices: IntArray, pairs: IntArray, n_vertices: int) -> IntArray:
    """Index of each vertex pair (any order) in ``edges_vertices``; -1 where none."""
    ev = np.asarray(edges_vertices, dtype=np.int64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    key = np.minimum(ev[:, 0], ev[:, 1]) * n_vertices + np.maximum(ev[:, 0], ev[:, 1])
    q = np.minimum(pairs[:, 0], pairs[:, 1]) * n_vertices + np.maximum(pairs[:, 0], pairs[:, 1])
    order = np.argsort(key)
    pos = np.searchsorted(key[order], q)
    pos = np.minimum(pos, max(key.size - 1, 0))
    found = key.size > 0
    out = np.full(q.size, -1, dtype=np.int64)
    if found:
        hit = key[order][pos] == q
        out[hit] = order[pos[hit]]
    return out
