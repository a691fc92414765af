"""MuJoCo model of a crease pattern as hinged thick panels: :func:`build_model`.

The recipe is the one measured in ``shared/MUJOCO.md``; this module states the choices.

Panels and bodies
-----------------
- A **panel** is a set of faces joined by rigid edges (assignments in
  ``ModelOptions.rigid``, default ``"JF"``: triangulation edges and flat creases). Every
  panel is one body; M/V/U creases between panels are hinges; B edges are the boundary;
  C (cut) edges join nothing.
- Bodies are nested along a **breadth-first spanning tree** of the panel graph from a
  central panel (a double BFS sweep picks the middle of a longest shortest path, halving
  the depth over a corner). Every body sits at ``pos = 0`` with identity orientation, so in
  the flat state (``qpos = 0``) every frame is the world frame: vertices, hinge axes and
  anchors are plain crease-pattern coordinates (converted mm → m here, and only in
  ``sim/``). The root panel is welded to the world.
- **Hinges** on tree creases at the mid-plane (z = 0), axis along the crease oriented
  so that ``qpos = +rho`` is a valley fold (the pattern's convention): along
  ``edges_vertices`` when the child panel holds the crease's left face, reversed
  otherwise. Range ``[-slack, fold_limit]`` for V, ``[-fold_limit, slack]`` for M,
  ``±fold_limit`` for U; the small ``range_slack`` (0.5°) keeps the limit row inactive at
  the flat start (a crease flipping is caught by the sign check of the sweep anyway).
- **Loops**: every non-tree crease (and every further crease between two tree-adjacent
  panels) gets two ``connect`` equalities, one at each end of the crease (anchor in
  body1's frame = flat coordinates). Redundant loops are fine for MuJoCo's solver.
- **Crease springs** (dynamic mode): each tree hinge carries an elasto-plastic spring
  (``stiffness`` with MuJoCo 4's ``springyield``): stiffness ``k = E l t² / (12 w)``,
  yield displacement ``M_p / k`` so the spring moment saturates at the plastic moment
  ``M_p = sigma_y t² l / 4``. Non-tree creases have no joint; :mod:`sim.dynamic` applies
  the same law to them as body couples.
- **Armature**: the crease springs and the servos are far stiffer than thin panels'
  inertia allows an explicit position update at ``dt`` (``implicitfast`` is implicit in
  velocity only). Each hinge gets an armature ``A = armature_factor (k + kp) dt²``
  (``omega dt <= 1 / sqrt(armature_factor)``). This only adds inertia: quasi-static
  torques and every kinematic quantity are unchanged; accelerations are what it slows.
- **Shape**: per panel, a convex prism of thickness ``t`` of its polygon (one per
  triangle when the panel is not convex) carries the mass (density of the material;
  visual group 1, no collisions), and a second prism of the **inset** polygon collides
  (no mass). Each polygon side on an interior crease is moved inwards by
  ``(t / 2) tan(rho_max / 2) + margin`` (the wedge where two hinged slabs overlap at fold
  angle ``rho_max``: without it, panels that share only a vertex overlap through the
  thickness), ``rho_max`` that crease's largest |fold angle| on the path (the fold limit
  when no path is given), capped at ``inset_cap`` × the polygon's inradius; cut sides
  are inset by the margin. Capped sides are listed in :attr:`SheetModel.capped_creases`.
- **Vertex reliefs** (``vertex_relief_mm = r > 0``; default 0, none): the hole of radius
  ``r`` that sheet-metal practice cuts at a vertex. Near a vertex shared by panels that
  meet only there, two mid-plane-hinged slabs overlap within a distance proportional to
  ``t`` of the vertex whatever ``t`` is (the insets scale with ``t`` too), so without a
  relief every thickness clashes there. Every corner (of both the collision and the mass
  polygons) at a vertex of two or more panels that lies within ``r`` of the vertex is
  chamfered along the chord where the circle of radius ``r`` about the vertex crosses
  its two sides (:func:`relieve`). Polygons stay convex, and the chord removes only
  points inside the disc: the model keeps at least the real relieved panel's material
  (a clash it misses, the real sheet misses too). A vertex inside a straight side first
  splits the polygon along the side's normal through it (a V notch). A chamfer reaches at
  most ``relief_cap`` (0.4) of a side from its corner, so two never meet; such corners are
  narrower than ``r`` and listed in :attr:`SheetModel.capped_reliefs`. The mass prisms are
  cut too: on the 8 mm triangles of the demo dome a 2 mm relief is ~20 % of the mass.
- **Contacts**: pairs of panels that share a crease are excluded (MuJoCo's parent–child
  filter does not apply below a static root); pairs sharing only a vertex are not — that
  is where stacked layers collide. Contacts are frictionless (``condim = 1``): they only
  decide clashes here. ``margin = gap = clearance`` so that distances up to the
  clearance are reported but forces act only on penetration.
- **Solver** (MUJOCO.md, measured): Newton, ``implicitfast``, sparse Jacobian, dt 0.25 ms;
  equality ``solref (0.002, 1)``, ``solimp (0.99, 0.999, 0.001)``; contacts
  ``solref (0.001, 1)``, ``solimp (0.99, 0.999, 1e-4)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csgraph

from rigidfold.errors import InputError
from rigidfold.export import pattern_in_mm
from rigidfold.pattern import Pattern

from ._mujoco import require_mujoco
from .materials import Sheet

__all__ = ["CollisionPiece", "ModelOptions", "SheetModel", "build_model", "panels_of",
           "relieve"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
MM = 1e-3   # metres per mm: the only unit conversion, at the MuJoCo boundary


@dataclass(frozen=True)
class ModelOptions:
    """Modelling choices of :func:`build_model` (SI where not said; see the module notes).

    Attributes
    ----------
    rigid : str
        Assignments that join faces into one rigid panel.
    timestep : float
        Seconds.
    range_slack : float
        Radians a crease may pass zero against its assignment before its limit acts.
    inset_margin_mm, inset_cap : float
        Extra inset of collision polygons (mm) and the cap on an inset as a fraction of
        the polygon's inradius.
    clearance_mm : float
        Contact margin (= gap): distances below it are measured.
    vertex_relief_mm : float
        Radius (mm) of the relief hole cut at every crease-pattern vertex shared by two or
        more panels (0: none). Collision and mass polygons are chamfered where the circle
        crosses their sides (:func:`relieve`).
    relief_cap : float
        A chamfer reaches at most this fraction (< 0.5) of a side from its corner.
    gravity : bool
    springs : bool
        Elasto-plastic crease springs on the hinges.
    armature_factor : float
    damping_ratio : float
        Joint damping ``2 zeta sqrt(k A)`` of the crease springs.
    eq_solref, eq_solimp, contact_solref, contact_solimp : tuple of float
    """

    rigid: str = "JF"
    timestep: float = 2.5e-4
    range_slack: float = math.radians(0.5)
    inset_margin_mm: float = 0.0
    inset_cap: float = 0.3
    clearance_mm: float | None = None
    vertex_relief_mm: float = 0.0
    relief_cap: float = 0.4
    gravity: bool = True
    springs: bool = True
    armature_factor: float = 4.0
    damping_ratio: float = 0.3
    eq_solref: tuple[float, float] = (0.002, 1.0)
    eq_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    contact_solref: tuple[float, float] = (0.001, 1.0)
    contact_solimp: tuple[float, float, float] = (0.99, 0.999, 1e-4)

    def __post_init__(self) -> None:
        if set(self.rigid) - set("JFMVU"):
            raise InputError(f"rigid must be assignment letters among J, F, M, V, U, got "
                             f"{self.rigid!r}")
        if not self.timestep > 0.0:
            raise InputError(f"timestep must be > 0 s, got {self.timestep}")
        if self.eq_solref[0] < 2 * self.timestep or self.contact_solref[0] < 2 * self.timestep:
            raise InputError("solref time constants must be >= 2 timesteps "
                             f"({2 * self.timestep} s)")
        if not 0.0 < self.inset_cap < 0.5:
            raise InputError(f"inset_cap must lie in (0, 0.5), got {self.inset_cap}")
        if not (math.isfinite(self.vertex_relief_mm) and self.vertex_relief_mm >= 0.0):
            raise InputError(f"vertex_relief_mm must be >= 0 mm, got {self.vertex_relief_mm}")
        if not 0.0 < self.relief_cap < 0.5:
            raise InputError(f"relief_cap must lie in (0, 0.5), got {self.relief_cap}")


@dataclass(frozen=True, eq=False)
class SheetModel:
    """A compiled MuJoCo model of a crease pattern and the maps between the two.

    Attributes
    ----------
    spec, model
        The ``mujoco.MjSpec`` it was built from and the compiled ``mujoco.MjModel``.
    pattern : Pattern
        The flat crease pattern (mm).
    sheet : Sheet
    options : ModelOptions
    faces_panel : (F,) int
        Panel of every face.
    panel_parent : (P,) int
        Tree parent of every panel, -1 at the root.
    panel_body : (P,) int
        MuJoCo body id of every panel.
    creases : (C,) int
        Edge index of every hinge crease (interior M/V/U edge between two panels).
    creases_panels : (C, 2) int
        Panel of the crease's left face (``edges_faces[e, 0]``) and of its right face.
    creases_joint : (C,) int
        MuJoCo joint id of the crease, -1 for a loop (cut) crease.
    creases_length_mm, creases_plastic_moment, creases_stiffness : (C,) float
        Length (mm), ``M_p`` (N·m) and elastic stiffness (N·m/rad).
    creases_inset_mm : (C,) float
        Inset of the collision polygons at the crease (after capping).
    capped_creases : (k,) int
        Crease indices (into ``creases``) whose inset hit the cap.
    connects : (Q, 4) int
        Every connect equality: crease index, vertex, body1 panel, body2 panel.
    geom_panel : (G,) int
        Panel of every MuJoCo geom (-1 for none).
    panel_size_mm : (P,) float
        Diameter of every panel (largest vertex distance).
    rho_max : (C,) float
        The largest |fold angle| the insets were sized for.
    driven_edges : (A,) int
        Edge driven by every actuator, in actuator order.
    collision_pieces : tuple of tuple of CollisionPiece
        Per panel, its convex collision polygons before the vertex reliefs.
    relieved_vertices : (V,) bool
        Vertices shared by two or more panels: where reliefs are cut.
    relieved_corners : int
        Collision-polygon corners chamfered by the relief.
    capped_reliefs : (k, 2) int
        ``(panel, vertex)`` where a chamfer hit ``relief_cap`` (narrower than the radius).
    """

    spec: Any
    model: Any
    pattern: Pattern
    sheet: Sheet
    options: ModelOptions
    faces_panel: IntArray
    panel_parent: IntArray
    panel_body: IntArray
    creases: IntArray
    creases_panels: IntArray
    creases_joint: IntArray
    creases_length_mm: FloatArray
    creases_plastic_moment: FloatArray
    creases_stiffness: FloatArray
    creases_inset_mm: FloatArray
    capped_creases: IntArray
    connects: IntArray
    geom_panel: IntArray
    panel_size_mm: FloatArray
    rho_max: FloatArray
    driven_edges: IntArray
    info: dict[str, Any] = field(default_factory=dict)
    collision_pieces: tuple[tuple[CollisionPiece, ...], ...] = ()
    relieved_vertices: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    relieved_corners: int = 0
    capped_reliefs: IntArray = field(default_factory=lambda: np.zeros((0, 2), np.int64))

    def relief_polygons(self, panel: int, r_mm: float) -> list[FloatArray]:
        """The collision polygons (flat, mm) of ``panel`` with a relief of radius
        ``r_mm`` at its shared vertices (the model's own: ``options.vertex_relief_mm``)."""
        X2 = self.pattern.vertices_coords[:, :2]
        out: list[FloatArray] = []
        for pc in self.collision_pieces[panel]:
            out += relieve(pc, X2, r_mm, self.relieved_vertices, self.options.relief_cap)[0]
        return out

    @property
    def n_panels(self) -> int:
        return int(self.panel_parent.size)

    @property
    def joint_creases(self) -> IntArray:
        """Crease index of every MuJoCo joint, in joint order."""
        out = np.full(self.model.njnt, -1, dtype=np.int64)
        on = self.creases_joint >= 0
        out[self.creases_joint[on]] = np.flatnonzero(on)
        return out

    def qpos(self, fold_angles: ArrayLike) -> FloatArray:
        """``qpos`` (nq,) of the state with fold angles (E,) (radians; tree creases)."""
        rho = np.asarray(fold_angles, dtype=np.float64)
        q = np.zeros(self.model.nq)
        on = self.creases_joint >= 0
        q[self.model.jnt_qposadr[self.creases_joint[on]]] = rho[self.creases[on]]
        return q

    def crease_angles(self, xmat: ArrayLike) -> FloatArray:
        """Fold angle (C,) of every crease from the bodies' rotations ``data.xmat`` (nbody,
        9): ``Rot(u, rho) = R_right^T R_left``, ``u`` the crease direction."""
        R = np.asarray(xmat).reshape(-1, 3, 3)
        bl = self.panel_body[self.creases_panels[:, 0]]
        br = self.panel_body[self.creases_panels[:, 1]]
        M = np.einsum("cji,cjk->cik", R[br], R[bl])
        u = self._crease_axes
        w = 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0],
                            M[:, 1, 0] - M[:, 0, 1]], axis=1)
        cos = 0.5 * (np.trace(M, axis1=1, axis2=2) - 1.0)
        return np.arctan2(np.einsum("ci,ci->c", u, w), cos)

    @property
    def _crease_axes(self) -> FloatArray:
        X = self.pattern.vertices_coords
        ev = self.pattern.edges_vertices[self.creases]
        d = X[ev[:, 1]] - X[ev[:, 0]]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def loop_errors_mm(self, xpos: ArrayLike, xmat: ArrayLike) -> FloatArray:
        """(Q,) distance (mm) between the two bodies' copies of every connect anchor."""
        if self.connects.shape[0] == 0:
            return np.zeros(0)
        P = np.asarray(xpos).reshape(-1, 3)
        R = np.asarray(xmat).reshape(-1, 3, 3)
        a = self.pattern.vertices_coords[self.connects[:, 1]] * MM
        b1 = self.panel_body[self.connects[:, 2]]
        b2 = self.panel_body[self.connects[:, 3]]
        x1 = np.einsum("qij,qj->qi", R[b1], a) + P[b1]
        x2 = np.einsum("qij,qj->qi", R[b2], a) + P[b2]
        return np.linalg.norm(x1 - x2, axis=1) / MM

    def to_xml(self) -> str:
        return self.spec.to_xml()


# ============================================================================ panels
def panels_of(pattern: Pattern, rigid: str = "JF") -> tuple[int, IntArray]:
    """Panels: faces joined by interior edges whose assignment is in ``rigid``.

    Returns the panel count and the (F,) panel of every face.
    """
    ef = pattern.edges_faces
    join = (ef[:, 1] >= 0) & np.isin(pattern.edges_assignment, list(rigid))
    F = pattern.n_faces
    g = sp.coo_matrix((np.ones(int(join.sum())), (ef[join, 0], ef[join, 1])), shape=(F, F))
    n, labels = csgraph.connected_components(g, directed=False)
    return int(n), labels.astype(np.int64)


def _central(graph: sp.csr_matrix) -> int:
    order, pred = csgraph.breadth_first_order(graph, 0, directed=False,
                                              return_predecessors=True)
    dist = csgraph.shortest_path(graph, unweighted=True, directed=False, indices=order[-1])
    far = int(np.argmax(np.where(np.isfinite(dist), dist, -1)))
    _, pred = csgraph.breadth_first_order(graph, far, directed=False,
                                          return_predecessors=True)
    node, steps = int(order[-1]), int(dist[far]) // 2
    for _ in range(steps):
        node = int(pred[node])
    return node


def _polygon(faces: IntArray, fv: IntArray) -> IntArray | None:
    """The boundary loop (CCW vertex indices) of a set of faces, None unless it is one
    simple loop."""
    he = np.concatenate([fv[faces][:, [0, 1]], fv[faces][:, [1, 2]], fv[faces][:, [2, 0]]])
    key = {(int(a), int(b)) for a, b in he}
    nxt: dict[int, int] = {}
    for a, b in key:
        if (b, a) not in key:
            if a in nxt:
                return None
            nxt[a] = b
    if not nxt:
        return None
    start = next(iter(nxt))
    loop = [start]
    while True:
        v = nxt.get(loop[-1])
        if v is None:
            return None
        if v == start:
            break
        loop.append(v)
        if len(loop) > len(nxt):
            return None
    return np.array(loop, dtype=np.int64) if len(loop) == len(nxt) else None


def _cross2(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _convex(P: FloatArray, tol: float) -> bool:
    d = np.roll(P, -1, axis=0) - P
    return bool(np.all(_cross2(d, np.roll(d, -1, axis=0)) >= -tol))


def _inset(P: FloatArray, d: FloatArray) -> FloatArray | None:
    """A convex CCW polygon (n, 2) with side i (P_i -> P_i+1) moved inwards by d_i; None
    when the result is not a convex polygon with the same sides."""
    e = np.roll(P, -1, axis=0) - P
    L = np.linalg.norm(e, axis=1)
    t = e / L[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)            # inward (left) normals
    c = np.einsum("ij,ij->i", n, P) + d                  # lines n . x = c
    # vertex i is where side i-1 meets side i
    n0, c0 = np.roll(n, 1, axis=0), np.roll(c, 1)
    det = _cross2(n0, n)
    if np.any(np.abs(det) < 1e-12):
        return None
    x = (c0 * n[:, 1] - c * n0[:, 1]) / det
    y = (n0[:, 0] * c - n[:, 0] * c0) / det
    Q = np.stack([x, y], axis=1)
    e2 = np.roll(Q, -1, axis=0) - Q
    if np.any(np.einsum("ij,ij->i", e2, t) <= 1e-9 * L):
        return None
    return Q


def _drop_collinear(P: FloatArray, off: FloatArray, tol: float
                    ) -> tuple[FloatArray, FloatArray, IntArray]:
    """Merge consecutive collinear sides (keeping the larger offset); also returns the
    indices (into P) of the corners kept."""
    keep_P, keep_d, keep_i = list(P), list(off), list(range(len(P)))
    changed = True
    while changed and len(keep_P) > 3:
        changed = False
        n = len(keep_P)
        for i in range(n):
            a, b, c = keep_P[i - 1], keep_P[i], keep_P[(i + 1) % n]
            u, v = b - a, c - b
            if abs(_cross2(u, v)) <= tol * np.linalg.norm(u) * np.linalg.norm(v):
                keep_d[i - 1] = max(keep_d[i - 1], keep_d[i])
                del keep_P[i], keep_d[i], keep_i[i]
                changed = True
                break
    return np.array(keep_P), np.array(keep_d), np.array(keep_i, dtype=np.int64)


# ============================================================================ reliefs
@dataclass(frozen=True, eq=False)
class CollisionPiece:
    """One convex collision polygon of a panel before vertex reliefs (flat, mm).

    Attributes
    ----------
    polygon : (n, 2) float
        CCW corners, inset from the creases.
    corner_vertex : (n,) int
        The crease-pattern vertex each corner was inset from (-1: none).
    side_vertices : tuple of (int, int)
        ``(side i, vertex)`` for crease-pattern vertices inside side i (``polygon[i] ->
        polygon[i + 1]``): corners with a straight angle, merged away.
    """

    polygon: FloatArray
    corner_vertex: IntArray
    side_vertices: tuple[tuple[int, int], ...] = ()


def _clip(Q: FloatArray, owner: IntArray, a: FloatArray, b: float
          ) -> tuple[FloatArray, IntArray]:
    """The part ``a . x >= b`` of a convex polygon; new corners get owner -2."""
    s = Q @ a - b
    out, own = [], []
    n = len(Q)
    for i in range(n):
        j = (i + 1) % n
        if s[i] >= 0:
            out.append(Q[i])
            own.append(owner[i])
        if (s[i] >= 0) != (s[j] >= 0) and s[i] != s[j]:
            lam = s[i] / (s[i] - s[j])
            if 0.0 < lam < 1.0:
                out.append(Q[i] + lam * (Q[j] - Q[i]))
                own.append(-2)
    return np.array(out).reshape(-1, 2), np.array(own, dtype=np.int64)


def _chamfer(Q: FloatArray, owner: IntArray, X2: FloatArray, r: float, cap: float
             ) -> tuple[FloatArray, list[int], list[int]]:
    """Cut every corner of a convex CCW polygon within ``r`` of its owner vertex back to
    the chord between the points where the circle of radius ``r`` about the vertex
    crosses its two sides. Each crossing is at most ``cap`` (< 0.5) of its side from the
    corner, so two chamfers never meet on a side. Returns the polygon, the vertices
    relieved and those whose crossing was capped (nearer than ``r``)."""
    n = len(Q)
    out: list[FloatArray] = []
    done: list[int] = []
    capped: list[int] = []
    for j in range(n):
        v = int(owner[j])
        w = Q[j] - X2[v] if v >= 0 else None
        if w is None or float(w @ w) >= r * r:
            out.append(Q[j])
            continue
        short = False
        ends = []
        for k in (j - 1, (j + 1) % n):
            e = Q[k] - Q[j]
            L = float(np.linalg.norm(e))
            u = e / L
            bb = float(u @ w)
            s = -bb + math.sqrt(max(bb * bb - float(w @ w) + r * r, 0.0))
            if s > cap * L:
                s, short = cap * L, True
            ends.append(Q[j] + s * u)
        out.extend(ends)
        done.append(v)
        if short:
            capped.append(v)
    P = np.array(out)
    keep = np.ones(len(P), dtype=bool)
    d = np.linalg.norm(P - np.roll(P, 1, axis=0), axis=1)
    keep &= d > 1e-12 * max(1.0, float(np.abs(P).max()))
    return P[keep], done, capped


def relieve(piece: CollisionPiece, X2: FloatArray, r: float, relieved: NDArray,
            cap: float = 0.4) -> tuple[list[FloatArray], list[int], list[int]]:
    """The convex polygons (mm) of ``piece`` with a vertex relief of radius ``r`` at
    every vertex ``v`` with ``relieved[v]``: each corner at such a vertex chamfered
    (:func:`_chamfer`); a vertex inside a side (a straight angle) first splits the
    polygon along the side's normal through it, so that both halves have a corner there.

    The chamfer removes only points inside the disc (its chord joins two points on the
    circle), so the result contains the polygon minus the discs: it errs on the side of
    material, never clears a clash the real relief hole would not. Returns the polygons,
    the vertices relieved and those capped (relief narrower than ``r`` there).
    """
    Q, own = piece.polygon, piece.corner_vertex.copy()
    if r <= 0.0:
        return [Q], [], []
    own = np.where((own >= 0) & relieved[np.maximum(own, 0)], own, -1)
    pieces = [(Q, own)]
    for i, v in piece.side_vertices:
        if not relieved[v]:
            continue
        e = Q[(i + 1) % len(Q)] - Q[i]
        t = e / np.linalg.norm(e)
        c = X2[v]
        nrm = np.array([-t[1], t[0]])
        foot = c + float(nrm @ (Q[i] - c)) * nrm        # c projected on side i of Q
        tol = 1e-9 * max(1.0, float(np.abs(Q).max()))
        nxt = []
        for R, ow in pieces:
            for sgn in (1.0, -1.0):
                S, so = _clip(R, ow, sgn * t, sgn * float(t @ c))
                if len(S) < 3:
                    continue
                so = np.where((so == -2) & (np.linalg.norm(S - foot, axis=1) <= tol), v,
                              np.where(so == -2, -1, so))
                area = 0.5 * float(np.sum(_cross2(S, np.roll(S, -1, axis=0))))
                if area > tol * tol:
                    nxt.append((S, so))
        pieces = nxt
    polys, done, capped = [], [], []
    for R, ow in pieces:
        P, d, cp = _chamfer(R, ow, X2, r, cap)
        polys.append(P)
        done += d
        capped += cp
    return polys, sorted(set(done)), sorted(set(capped))


def _between(a: int, b: int, n: int) -> list[int]:
    """Indices strictly between a and b going forwards round a loop of n."""
    out, j = [], (a + 1) % n
    while j != b:
        out.append(j)
        j = (j + 1) % n
    return out


def _prism(P: FloatArray, t: float) -> FloatArray:
    """Vertices (2n, 3) of the prism of polygon P (n, 2) between z = ±t/2."""
    n = P.shape[0]
    return np.concatenate([np.c_[P, np.full(n, -t / 2)], np.c_[P, np.full(n, t / 2)]])


# ============================================================================ builder
def _crease_data(pattern: Pattern, faces_panel: IntArray, rigid: str):
    ef = pattern.edges_faces
    a = pattern.edges_assignment
    inner = ef[:, 1] >= 0
    pl = np.where(inner, faces_panel[ef[:, 0]], -1)
    pr = np.where(inner, faces_panel[np.maximum(ef[:, 1], 0)], -1)
    hinge = inner & np.isin(a, ["M", "V", "U"]) & ~np.isin(a, list(rigid)) & (pl != pr)
    creases = np.flatnonzero(hinge)
    return creases, np.stack([pl[creases], pr[creases]], axis=1)


def build_model(pattern: Pattern, sheet: Sheet, *, rho_max: ArrayLike | None = None,
                drive: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
                options: ModelOptions | None = None) -> SheetModel:
    """Build and compile the MuJoCo model of ``pattern`` cut from ``sheet``.

    Parameters
    ----------
    pattern : Pattern
        The flat crease pattern (z = 0), faces CCW from the front (+z), in its
        ``meta["unit"]``: converted to mm first (:func:`rigidfold.export.pattern_in_mm`;
        ``SheetModel.pattern`` is the converted one).
    sheet : Sheet
        Thickness, material, fold limit.
    rho_max : (E,) float, optional
        The largest |fold angle| of every edge on the path to simulate (radians): sizes
        the collision insets. Default: the sheet's fold limit everywhere.
    options : ModelOptions, optional

    Returns
    -------
    SheetModel

    Raises
    ------
    InputError
        No faces; a pattern that is not flat; no panel; the sheet's panels so thick that
        a collision polygon vanishes even at the cap; a unit that is not a length.
    """
    mujoco = require_mujoco()
    o = options or ModelOptions()
    pattern = pattern_in_mm(pattern)
    if pattern.n_faces == 0:
        raise InputError("the pattern has no faces: there is nothing to simulate")
    X = pattern.vertices_coords
    span = float(np.ptp(X[:, :2], axis=0).max())
    if float(np.abs(X[:, 2]).max()) > 1e-6 * max(span, 1e-300):
        raise InputError("build_model needs the flat crease pattern (z = 0); got a folded "
                         f"state (|z| up to {np.abs(X[:, 2]).max():.3g} mm)")
    if np.any(pattern.face_areas <= 1e-12 * span * span):
        f = int(np.argmin(pattern.face_areas))
        raise InputError(f"faces_vertices[{f}] has no area: a panel needs a positive area")
    t_mm = sheet.thickness_mm
    limit = sheet.fold_limit
    n_pan, faces_panel = panels_of(pattern, o.rigid)
    creases, cpanels = _crease_data(pattern, faces_panel, o.rigid)
    C = creases.size
    ev = pattern.edges_vertices
    length = np.linalg.norm(X[ev[creases, 1]] - X[ev[creases, 0]], axis=1)
    if rho_max is None:
        rmax = np.full(C, limit)
    else:
        rmax = np.minimum(np.abs(np.asarray(rho_max, dtype=np.float64))[creases], limit)

    # ---------------------------------------------------------------- spanning tree
    # weight: 1 per panel pair (several creases between two panels are one graph edge)
    lo, hi = cpanels.min(axis=1), cpanels.max(axis=1)
    G = sp.coo_matrix((np.ones(C), (lo, hi)), shape=(n_pan, n_pan)).tocsr()
    G.data[:] = 1.0
    G = (G + G.T).tocsr()
    ncomp, comp = csgraph.connected_components(G, directed=False)
    if ncomp > 1:
        raise InputError(f"the panels form {ncomp} pieces joined by no crease: simulate "
                         "each piece separately")
    root = _central(G) if n_pan > 1 else 0
    order, pred = csgraph.breadth_first_order(G, root, directed=False,
                                              return_predecessors=True)
    parent = np.where(pred < 0, -1, pred).astype(np.int64)
    parent[root] = -1
    # the hinge of each child: its longest crease to the parent
    tree_crease = np.full(n_pan, -1, dtype=np.int64)
    best = np.full(n_pan, -1.0)
    for c in range(C):                      # creases: one pass, scalar bookkeeping
        a, b = cpanels[c]
        for child, par in ((a, b), (b, a)):
            if parent[child] == par and length[c] > best[child]:
                best[child], tree_crease[child] = length[c], c
    creases_joint = np.full(C, -1, dtype=np.int64)

    # ---------------------------------------------------------------- insets
    asg = pattern.edges_assignment
    inset_e = np.zeros(pattern.n_edges)
    inset_e[creases] = 0.5 * t_mm * np.tan(0.5 * np.minimum(rmax, np.pi - 1e-3)) \
        + o.inset_margin_mm
    cut = (pattern.edges_faces[:, 1] >= 0) & (asg == "C")
    inset_e[cut] = max(o.inset_margin_mm, 1e-3 * t_mm)
    edge_of = {}
    for e, (u, v) in enumerate(ev):
        edge_of[(int(u), int(v))] = e
        edge_of[(int(v), int(u))] = e
    fv = pattern.faces_vertices
    faces_by_panel = np.split(np.argsort(faces_panel, kind="stable"),
                              np.cumsum(np.bincount(faces_panel, minlength=n_pan))[:-1])
    capped: set[int] = set()
    crease_index = np.full(pattern.n_edges, -1, dtype=np.int64)
    crease_index[creases] = np.arange(C)
    used_inset = np.zeros(pattern.n_edges)
    # vertices of two or more panels get the relief
    vp = np.unique(np.c_[fv.ravel(), np.repeat(faces_panel, fv.shape[1])], axis=0)
    shared_v = np.bincount(vp[:, 0], minlength=pattern.n_vertices) >= 2
    X2 = X[:, :2]
    r_relief = o.vertex_relief_mm
    relieved_corners = 0
    capped_relief: set[tuple[int, int]] = set()
    cpieces: list[tuple[CollisionPiece, ...]] = []
    pieces: list[tuple[list[FloatArray], list[FloatArray]]] = []   # per panel: mass, hit
    size = np.zeros(n_pan)
    for p in range(n_pan):
        fs = faces_by_panel[p]
        loop = _polygon(fs, fv)
        polys = []
        if loop is not None and _convex(X[loop, :2], 1e-9 * span * span):
            polys.append(loop)
        else:
            polys.extend(fv[f] for f in fs)
        out = []
        for poly in polys:
            P = X[poly, :2]
            sides = np.array([edge_of[(int(poly[i]), int(poly[(i + 1) % len(poly)]))]
                              for i in range(len(poly))])
            internal = np.isin(asg[sides], list(o.rigid)) & \
                (pattern.edges_faces[sides, 1] >= 0)
            d = np.where(internal, 0.0, inset_e[sides])
            Pm, dm, kept = _drop_collinear(P, d, 1e-9)
            area = 0.5 * abs(float(np.sum(_cross2(Pm, np.roll(Pm, -1, axis=0)))))
            per = float(np.linalg.norm(np.roll(Pm, -1, axis=0) - Pm, axis=1).sum())
            cap = o.inset_cap * 2.0 * area / per
            over = dm > cap
            dm = np.minimum(dm, cap)
            Q = _inset(Pm, dm)
            shrink = 1.0
            while Q is None and shrink > 1e-3:
                shrink *= 0.5
                over = over | (dm > 0)
                Q = _inset(Pm, dm * shrink)
            if Q is None:
                raise InputError(f"panel {p}: its collision polygon vanishes when inset for "
                                 f"a {t_mm:g} mm sheet")
            for i, s in enumerate(sides):
                if crease_index[s] >= 0 and not internal[i]:
                    used_inset[s] = max(used_inset[s], min(inset_e[s], cap) * shrink)
                    if inset_e[s] > cap * shrink + 1e-12:
                        capped.add(int(crease_index[s]))
            nk = len(kept)
            side_v = tuple((i, int(poly[j])) for i in range(nk)
                           for j in _between(int(kept[i]), int(kept[(i + 1) % nk]), len(poly)))
            out.append((P, CollisionPiece(Q, np.asarray(poly)[kept].astype(np.int64), side_v),
                        np.asarray(poly, dtype=np.int64)))
        mass_polys: list[FloatArray] = []
        hit_polys: list[FloatArray] = []
        for P, pc, poly in out:
            mp_, _, _ = relieve(CollisionPiece(P, poly), X2, r_relief, shared_v, o.relief_cap)
            mass_polys += mp_
            hp, done, cp = relieve(pc, X2, r_relief, shared_v, o.relief_cap)
            hit_polys += hp
            relieved_corners += len(done)
            capped_relief.update((p, v) for v in cp)
        cpieces.append(tuple(pc for _, pc, _ in out))
        pieces.append((mass_polys, hit_polys))
        V = X[np.unique(fv[fs].ravel()), :2]
        size[p] = float(np.max(np.linalg.norm(V[:, None] - V[None], axis=2)))

    # ---------------------------------------------------------------- spec
    spec = mujoco.MjSpec()
    spec.modelname = "rigidfold_sheet"
    spec.compiler.degree = False
    opt = spec.option
    opt.timestep = o.timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.jacobian = mujoco.mjtJacobian.mjJAC_AUTO
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.gravity = [0.0, 0.0, -9.81] if o.gravity else [0.0, 0.0, 0.0]
    opt.iterations = 100
    opt.tolerance = 1e-10
    t_m = sheet.thickness_m
    clear_m = (t_mm if o.clearance_mm is None else o.clearance_mm) * MM
    rho_mat = sheet.material.density_kg_m3
    kp_of = np.zeros(pattern.n_edges)
    force_of = np.zeros(pattern.n_edges)
    driven = np.zeros(0, dtype=np.int64)
    if drive is not None:
        driven = np.asarray(drive[0], dtype=np.int64).ravel()
        kp_of[driven] = np.broadcast_to(np.asarray(drive[1], dtype=np.float64), driven.shape)
        force_of[driven] = np.broadcast_to(np.asarray(drive[2], dtype=np.float64),
                                           driven.shape)
        tree_edges = set(int(creases[c]) for c in tree_crease[tree_crease >= 0])
        bad = [int(e) for e in driven if int(e) not in tree_edges]
        if bad:
            raise InputError(f"edge {bad[0]} is not a tree crease of the model: only "
                             "hinges can be driven")
    k_spring = np.array([sheet.crease_stiffness_nm_rad(L) for L in length])
    mp = np.array([sheet.plastic_moment_nm(L) for L in length])
    bodies = [None] * n_pan
    geom_panel: list[int] = []
    for p in order:
        p = int(p)
        par = spec.worldbody if parent[p] < 0 else bodies[parent[p]]
        body = par.add_body(name=f"panel{p}", pos=[0.0, 0.0, 0.0])
        bodies[p] = body
        if parent[p] >= 0:
            c = int(tree_crease[p])
            e = int(creases[c])
            u, v = ev[e]
            axis = (X[v] - X[u]) / length[c]
            if cpanels[c, 0] != p:        # child holds the right face
                axis = -axis
            lim_v, lim_m = limit, -limit
            a = asg[e]
            rng = ([-o.range_slack, lim_v] if a == "V" else
                   [lim_m, o.range_slack] if a == "M" else [lim_m, lim_v])
            k = float(k_spring[c]) if o.springs else 0.0
            arm = o.armature_factor * (k + kp_of[e]) * o.timestep ** 2
            jnt = body.add_joint(name=f"crease{e}", type=mujoco.mjtJoint.mjJNT_HINGE,
                                 pos=list(0.5 * (X[u] + X[v]) * MM), axis=list(axis),
                                 range=rng, limited=mujoco.mjtLimited.mjLIMITED_TRUE)
            jnt.armature = max(arm, 1e-12)
            if k > 0:
                jnt.stiffness = [k, 0.0, 0.0]
                jnt.springyield = float(mp[c]) / k
                jnt.damping = [2.0 * o.damping_ratio * math.sqrt(k * jnt.armature), 0.0, 0.0]
            creases_joint[c] = -2 - p        # placeholder: body p's joint
        mass_polys, hit_polys = pieces[p]
        for i, P in enumerate(mass_polys):
            full = spec.add_mesh(name=f"panel{p}_{i}", uservert=list(_prism(P * MM, t_m).ravel()))
            full.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
            g = body.add_geom(name=f"panel{p}_{i}_mass", type=mujoco.mjtGeom.mjGEOM_MESH,
                              meshname=full.name, density=rho_mat, contype=0, conaffinity=0,
                              group=1, rgba=[0.72, 0.74, 0.78, 1.0])
            geom_panel.append(p)
        for i, Q in enumerate(hit_polys):
            ins = spec.add_mesh(name=f"panel{p}_{i}_inset",
                                uservert=list(_prism(Q * MM, t_m).ravel()))
            g = body.add_geom(name=f"panel{p}_{i}_hit", type=mujoco.mjtGeom.mjGEOM_MESH,
                              meshname=ins.name, mass=0.0, contype=1, conaffinity=1,
                              condim=1, group=3, margin=clear_m, gap=clear_m,
                              solref=list(o.contact_solref), solimp=[*o.contact_solimp, 0.5, 2.0],
                              rgba=[0.9, 0.5, 0.2, 0.3])
            geom_panel.append(p)
            del g
    # excludes: panel pairs sharing a crease (or a cut edge)
    pairs = {(int(min(a, b)), int(max(a, b))) for a, b in cpanels}
    ef = pattern.edges_faces
    cut_e = np.flatnonzero(cut)
    for e in cut_e:
        a, b = faces_panel[ef[e, 0]], faces_panel[ef[e, 1]]
        if a != b:
            pairs.add((int(min(a, b)), int(max(a, b))))
    for a, b in sorted(pairs):
        spec.add_exclude(bodyname1=f"panel{a}", bodyname2=f"panel{b}")
    # loops
    connects = []
    for c in range(C):
        a, b = int(cpanels[c, 0]), int(cpanels[c, 1])
        if tree_crease[a] == c or tree_crease[b] == c:
            continue
        e = int(creases[c])
        for v in ev[e]:
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_CONNECT,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY,
                                   name1=f"panel{a}", name2=f"panel{b}",
                                   solref=list(o.eq_solref), solimp=[*o.eq_solimp, 0.5, 2.0])
            eq.data[0:3] = X[v] * MM
            connects.append((c, int(v), a, b))
    for e in driven:
        act = spec.add_actuator(name=f"drive{int(e)}", target=f"crease{int(e)}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=float(kp_of[e]), dampratio=1.0)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-float(force_of[e]), float(force_of[e])]
    try:
        model = spec.compile()
    except ValueError as exc:   # e.g. "mass and inertia of moving bodies must be larger
        # than mjMINVAL": panels too small to have a mass (sliver faces of a drawing)
        raise InputError(f"MuJoCo cannot build the panels ({' '.join(str(exc).split())[:160]}); "
                         "sliver panels, which the import notes, or a sheet far too thin "
                         "for its size") from None
    # ids after compile
    panel_body = np.array([model.body(f"panel{p}").id for p in range(n_pan)], dtype=np.int64)
    for c in range(C):
        if creases_joint[c] <= -2:
            creases_joint[c] = model.joint(f"crease{int(creases[c])}").id
    gp = np.full(model.ngeom, -1, dtype=np.int64)
    for gid in range(model.ngeom):
        gp[gid] = int(np.flatnonzero(panel_body == model.geom_bodyid[gid])[0]) \
            if model.geom_bodyid[gid] in panel_body else -1
    return SheetModel(
        spec=spec, model=model, pattern=pattern, sheet=sheet, options=o,
        faces_panel=faces_panel, panel_parent=parent, panel_body=panel_body,
        creases=creases, creases_panels=cpanels, creases_joint=creases_joint,
        creases_length_mm=length, creases_plastic_moment=mp,
        creases_stiffness=k_spring if o.springs else np.zeros(C),
        creases_inset_mm=used_inset[creases],
        capped_creases=np.array(sorted(capped), dtype=np.int64),
        connects=np.array(connects, dtype=np.int64).reshape(-1, 4),
        geom_panel=gp, panel_size_mm=size, rho_max=rmax, driven_edges=driven,
        collision_pieces=tuple(cpieces), relieved_vertices=shared_v,
        relieved_corners=relieved_corners,
        capped_reliefs=np.array(sorted(capped_relief), dtype=np.int64).reshape(-1, 2),
        info={"root_panel": int(root), "panels": n_pan, "creases": int(C),
              "tree_creases": int((creases_joint >= 0).sum()),
              "loop_creases": int((creases_joint < 0).sum()),
              "connects": len(connects), "excluded_pairs": len(pairs),
              "clearance_mm": clear_m / MM, "vertex_relief_mm": r_relief,
              "relieved_corners": relieved_corners,
              "capped_reliefs": len(capped_relief)})
