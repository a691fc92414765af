"""Kinematic feasibility: sweep the rigid folding path through the MuJoCo model.

For every sample of the path (:class:`sim.paths.SimPath`) the tree hinges are set to the
path's fold angles (``qpos``), ``mj_kinematics`` places the bodies and ``mj_collision``
finds the contacts between the thick collision prisms. No dynamics: this is exact
geometry, the answer to "does the thick sheet collide on this path".

Per sample: the loop error (distance between the two bodies' copies of every connect
anchor: zero when the path is a rigid state of the model), the clearance (the smallest
contact distance within the model's contact margin; ``None`` when every non-adjacent pair
is farther apart), and the deepest penetration. A **clash** is a penetration deeper than
``clash_tol`` (default 1 % of the thickness; MuJoCo's convex distances are far more
accurate, the tolerance only ignores touching). The first clash is bracketed between two
samples and bisected on the linear interpolation of the fold angles (12 halvings), and
reported with the two panels, the contact point (mm, folded coordinates) and its depth.

**Diagnosis** (:func:`diagnose_clash`): what the two panels share. Panels hinged on a
crease never collide (excluded); panels that share only a vertex overlap near it, within
a distance that scales with the thickness — the layers a real thick sheet clears with a
vertex relief. Then the nearest shared vertex, the contact point's distance from it, and
the smallest relief radius that separates the two panels from that state to the end of
the path, measured (not estimated): the two panels' relieved collision prisms are placed
at the clash state and at every later sample in a two-body MuJoCo model and collided,
bisecting the radius. Other pairs may clash later with that relief: re-run with the
suggestion to know.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ._mujoco import require_mujoco
from .model import MM, SheetModel
from .paths import SimPath

__all__ = ["KinematicSweep", "diagnose_clash", "sweep"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class KinematicSweep:
    """What the sweep measured (mm, radians).

    Attributes
    ----------
    fraction : (K,) float
    loop_error_mm : (K,) float
        Largest connect-anchor gap per sample.
    angle_error : (K,) float
        Largest |fold angle measured from the body rotations − path| over every crease
        (tree and loop creases) per sample.
    clearance_mm : (K,) float
        Smallest contact distance per sample, NaN where nothing is within the margin.
    penetration_mm : (K,) float
        Deepest penetration per sample (0 where none).
    first_clash : dict or None
        ``fraction``, ``sample`` (the first colliding sample), ``panels``, ``position_mm``,
        ``depth_mm``, ``bracket`` (fractions), ``pairs`` (every colliding panel pair at that
        state) and the diagnosis of :func:`diagnose_clash`.
    configurations : int
        Model configurations evaluated (samples + bisection).
    clash_tol_mm : float
    path : SimPath
        The path swept.
    """

    fraction: FloatArray
    loop_error_mm: FloatArray
    angle_error: FloatArray
    clearance_mm: FloatArray
    penetration_mm: FloatArray
    first_clash: dict[str, Any] | None
    configurations: int
    clash_tol_mm: float
    path: SimPath


class _Probe:
    def __init__(self, sm: SheetModel) -> None:
        self.mj = require_mujoco()
        self.sm = sm
        self.d = self.mj.MjData(sm.model)
        self.n = 0

    def set(self, rho: FloatArray) -> None:
        self.d.qpos[:] = self.sm.qpos(rho)
        self.mj.mj_kinematics(self.sm.model, self.d)
        self.mj.mj_collision(self.sm.model, self.d)
        self.n += 1

    def contacts(self) -> tuple[FloatArray, NDArray, FloatArray]:
        nc = self.d.ncon
        con = self.d.contact
        return (np.array(con.dist[:nc]) / MM, np.array(con.geom[:nc]).reshape(-1, 2),
                np.array(con.pos[:nc]).reshape(-1, 3) / MM)


def _clash_at(p: _Probe, rho: FloatArray, tol: float) -> dict[str, Any] | None:
    p.set(rho)
    dist, geoms, pos = p.contacts()
    hit = dist < -tol
    if not hit.any():
        return None
    gp = p.sm.geom_panel
    pan = np.sort(gp[geoms], axis=1)
    k = int(np.argmin(dist))
    pairs = sorted({(int(a), int(b)) for a, b in pan[hit]})
    return {"panels": [int(pan[k, 0]), int(pan[k, 1])],
            "position_mm": pos[k].tolist(), "depth_mm": float(-dist[k]),
            "pairs": [list(q) for q in pairs],
            "_pose": (np.array(p.d.xpos), np.array(p.d.xmat))}


def sweep(sm: SheetModel, path: SimPath, *, clash_tol_mm: float | None = None,
          bisect_steps: int = 12,
          progress: Callable[[dict[str, Any]], None] | None = None) -> KinematicSweep:
    """Set every sample of ``path`` in the model and measure loops, clearance, clashes.

    Parameters
    ----------
    sm : SheetModel
    path : SimPath
        Fold angles of the same pattern.
    clash_tol_mm : float, optional
        Penetration that counts as a clash (default 1 % of the thickness).
    bisect_steps : int
        Halvings of the first clash's bracket.
    progress : callable, optional
        Called with ``{"sample": k, "of": K}``.
    """
    tol = 0.01 * sm.sheet.thickness_mm if clash_tol_mm is None else float(clash_tol_mm)
    p = _Probe(sm)
    Kn = path.n_samples
    loop = np.zeros(Kn)
    ang = np.zeros(Kn)
    clear = np.full(Kn, np.nan)
    pen = np.zeros(Kn)
    first = None
    later: list[tuple[FloatArray, FloatArray]] = []   # poses from the first clash on
    creases = sm.creases
    for k in range(Kn):
        rho = path.fold_angles[k]
        p.set(rho)
        loop[k] = float(sm.loop_errors_mm(p.d.xpos, p.d.xmat).max(initial=0.0))
        ang[k] = float(np.abs(sm.crease_angles(p.d.xmat) - rho[creases]).max(initial=0.0))
        dist, geoms, pos = p.contacts()
        if dist.size:
            clear[k] = float(dist.min())
            pen[k] = float(max(0.0, -dist.min()))
        if first is not None:
            later.append((np.array(p.d.xpos), np.array(p.d.xmat)))
        elif dist.size and float(dist.min()) < -tol:
            first = _bisect(p, path, k, tol, bisect_steps)
            first_pose = first.pop("_pose")
            p.set(rho)                                 # back to sample k after bisecting
            later.append((np.array(p.d.xpos), np.array(p.d.xmat)))
        if progress is not None:
            progress({"sample": k, "of": Kn})
    if first is not None:
        # the relief the clashing pair needs from the clash to the end of the path
        first.update(diagnose_clash(sm, first["panels"], first["position_mm"], *first_pose,
                                    tol, later=later))
    return KinematicSweep(path.fraction, loop, ang, clear, pen, first, p.n, tol, path)


def _bisect(p: _Probe, path: SimPath, k: int, tol: float, steps: int) -> dict[str, Any]:
    rho, frac = path.fold_angles, path.fraction
    if k == 0:
        info = _clash_at(p, rho[0], tol)
        assert info is not None
        return {**info, "fraction": float(frac[0]), "sample": 0,
                "bracket": [float(frac[0]), float(frac[0])]}
    lo, hi = 0.0, 1.0
    a, b = rho[k - 1], rho[k]
    hit = _clash_at(p, b, tol)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        info = _clash_at(p, (1 - mid) * a + mid * b, tol)
        if info is None:
            lo = mid
        else:
            hi, hit = mid, info
    assert hit is not None
    hit = dict(hit)
    f = lambda s: float(frac[k - 1] + s * (frac[k] - frac[k - 1]))  # noqa: E731
    return {**hit, "fraction": f(hi), "sample": int(k), "bracket": [f(lo), f(hi)],
            "fold_angle_max_deg": float(np.degrees(np.abs((1 - hi) * a + hi * b).max()))}



# ============================================================================ diagnosis
def _panel_vertices(sm: SheetModel, panel: int) -> set[int]:
    fv = sm.pattern.faces_vertices
    return set(fv[sm.faces_panel == panel].ravel().tolist())


def pair_penetration_mm(sm: SheetModel, panels: tuple[int, int] | list[int], relief_mm: float,
                        xpos: Any, xmat: Any, *, later: Sequence[tuple[Any, Any]] = ()
                        ) -> float:
    """Deepest penetration (mm, 0 if none) between the collision prisms of two panels
    relieved by ``relief_mm`` (:meth:`SheetModel.relief_polygons`), placed at the bodies'
    poses ``xpos`` (nbody, 3) and ``xmat`` (nbody, 9) and at every further pose pair in
    ``later``: a two-body MuJoCo model (free bodies: static ones are never collided),
    margin 0, compiled once and moved through the poses."""
    from .model import _prism

    mj = require_mujoco()
    spec = mj.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    t_m = sm.sheet.thickness_m
    bodies = [int(sm.panel_body[p]) for p in panels]
    for p in panels:
        body = spec.worldbody.add_body(name=f"panel{p}")
        body.add_freejoint()
        for i, Q in enumerate(sm.relief_polygons(int(p), relief_mm)):
            mesh = spec.add_mesh(name=f"p{p}_{i}", uservert=list(_prism(Q * MM, t_m).ravel()))
            body.add_geom(type=mj.mjtGeom.mjGEOM_MESH, meshname=mesh.name, contype=1,
                          conaffinity=1, condim=1, margin=0.0, gap=0.0)
    m = spec.compile()
    d = mj.MjData(m)
    worst = 0.0
    q = np.zeros(4)
    for pos, mat in ((xpos, xmat), *later):
        P = np.asarray(pos).reshape(-1, 3)
        R = np.asarray(mat).reshape(-1, 9)
        for j, b in enumerate(bodies):       # free joint qpos: world position, quaternion
            mj.mju_mat2Quat(q, R[b])
            d.qpos[7 * j:7 * j + 3] = P[b]
            d.qpos[7 * j + 3:7 * j + 7] = q
        mj.mj_kinematics(m, d)
        mj.mj_collision(m, d)
        if d.ncon:
            worst = max(worst, float(-np.min(np.array(d.contact.dist[:d.ncon])) / MM))
    return worst


def _round_up(x: float, digits: int = 2) -> float:
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - digits + 1
    return round(math.ceil(x / 10.0 ** e - 1e-9) * 10.0 ** e, 12)


def diagnose_clash(sm: SheetModel, panels: list[int], position_mm: Any, xpos: Any,
                   xmat: Any, tol_mm: float, *, later: Sequence[tuple[Any, Any]] = (),
                   steps: int = 12, margin: float = 1.1) -> dict[str, Any]:
    """What the clashing panels share, and for panels sharing only vertices the relief
    that would separate them at this state (see the module notes).

    Returns ``shared`` (``"crease"``, ``"vertex"`` or ``"nothing"``),
    ``shared_vertices``; for ``"vertex"`` also ``vertex`` (the shared vertex nearest the
    contact), ``vertex_distance_mm`` (contact point to it, folded), ``vertex_radius_mm``
    (the larger of its distances from the vertex within the two panels' planes: the hole
    radius that would reach it), ``relief_clears_mm``
    (the smallest relief radius, to 1/2^steps of the bracket, at which the two relieved
    panels penetrate by no more than ``tol_mm`` here and at every pose in ``later`` —
    the rest of the path, when the sweep gives it; None if no radius up to 4 × the
    distance + 2 t does), ``suggested_relief_mm`` (that × ``margin``, rounded up to two
    digits), ``relief_states`` (how many states the radius was measured on) and
    ``confirmed``: False when the two panels alone, relieved by the model's own radius,
    already penetrate by no more than ``tol_mm`` at every one of those states — the pair
    re-test does not reproduce the clash, and no relief is suggested (never "about 0 mm").
    """
    a, b = int(panels[0]), int(panels[1])
    shared = sorted(_panel_vertices(sm, a) & _panel_vertices(sm, b))
    hinged = {(int(min(x, y)), int(max(x, y))) for x, y in sm.creases_panels}
    kind = ("crease" if (min(a, b), max(a, b)) in hinged else
            "vertex" if shared else "nothing")
    out: dict[str, Any] = {"shared": kind, "shared_vertices": shared}
    if kind != "vertex":
        return out
    P = np.asarray(xpos).reshape(-1, 3)
    R = np.asarray(xmat).reshape(-1, 3, 3)
    X = sm.pattern.vertices_coords[shared] * MM
    folded = 0.5 * sum(np.einsum("ij,vj->vi", R[sm.panel_body[p]], X) + P[sm.panel_body[p]]
                       for p in (a, b)) / MM
    dist = np.linalg.norm(folded - np.asarray(position_mm)[None], axis=1)
    k = int(np.argmin(dist))
    w = np.asarray(position_mm) - folded[k]
    radial = max(float(np.linalg.norm(w - (w @ n) * n))
                 for n in (R[sm.panel_body[p]][:, 2] for p in (a, b)))
    out.update(vertex=int(shared[k]), vertex_distance_mm=float(dist[k]),
               vertex_radius_mm=radial)
    lo = float(sm.options.vertex_relief_mm)
    hi = 4.0 * float(dist[k]) + 2.0 * sm.sheet.thickness_mm + lo

    def clear(r: float) -> bool:
        return pair_penetration_mm(sm, (a, b), r, xpos, xmat, later=later) <= tol_mm
    if clear(lo):
        # the two relieved panels alone, at this pose and every later one, are clear at
        # the model's own relief: the re-test does not confirm the clash (a dynamic
        # run's nearest recorded pose, a contact of pieces the pair model splits
        # otherwise), so no relief is measured and none is suggested
        out.update(confirmed=False, relief_clears_mm=None, relief_states=1 + len(later),
                   suggested_relief_mm=None)
        return out
    clears = None
    if clear(hi):
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            if clear(mid):
                hi = mid
            else:
                lo = mid
        clears = hi
    out.update(confirmed=True, relief_clears_mm=clears, relief_states=1 + len(later),
               suggested_relief_mm=None if clears is None else _round_up(margin * clears))
    return out
