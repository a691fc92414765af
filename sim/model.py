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
from rigidfold.pattern import Pattern

from ._mujoco import require_mujoco
from .materials import Sheet

__all__ = ["ModelOptions", "SheetModel", "build_model", "panels_of"]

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
                    ) -> tuple[FloatArray, FloatArray]:
    """Merge consecutive collinear sides (keeping the larger offset)."""
    keep_P, keep_d = list(P), list(off)
    changed = True
    while changed and len(keep_P) > 3:
        changed = False
        n = len(keep_P)
        for i in range(n):
            a, b, c = keep_P[i - 1], keep_P[i], keep_P[(i + 1) % n]
            u, v = b - a, c - b
            if abs(_cross2(u, v)) <= tol * np.linalg.norm(u) * np.linalg.norm(v):
                keep_d[i - 1] = max(keep_d[i - 1], keep_d[i])
                del keep_P[i], keep_d[i]
                changed = True
                break
    return np.array(keep_P), np.array(keep_d)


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
        The flat crease pattern (z = 0), mm, faces CCW from the front (+z).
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
        a collision polygon vanishes even at the cap.
    """
    mujoco = require_mujoco()
    o = options or ModelOptions()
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
    pieces: list[list[tuple[FloatArray, FloatArray]]] = []   # per panel: (full, inset)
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
            Pm, dm = _drop_collinear(P, d, 1e-9)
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
            out.append((P, Q))
        pieces.append(out)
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
        for i, (P, Q) in enumerate(pieces[p]):
            full = spec.add_mesh(name=f"panel{p}_{i}", uservert=list(_prism(P * MM, t_m).ravel()))
            full.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
            g = body.add_geom(name=f"panel{p}_{i}_mass", type=mujoco.mjtGeom.mjGEOM_MESH,
                              meshname=full.name, density=rho_mat, contype=0, conaffinity=0,
                              group=1, rgba=[0.72, 0.74, 0.78, 1.0])
            geom_panel.append(p)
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
    model = spec.compile()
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
        info={"root_panel": int(root), "panels": n_pan, "creases": int(C),
              "tree_creases": int((creases_joint >= 0).sum()),
              "loop_creases": int((creases_joint < 0).sum()),
              "connects": len(connects), "excluded_pairs": len(pairs),
              "clearance_mm": clear_m / MM})
