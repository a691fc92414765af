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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ._mujoco import require_mujoco
from .model import MM, SheetModel
from .paths import SimPath

__all__ = ["KinematicSweep", "sweep"]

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
        state).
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
            "pairs": [list(q) for q in pairs]}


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
        if first is None and dist.size and float(dist.min()) < -tol:
            first = _bisect(p, path, k, tol, bisect_steps)
        if progress is not None:
            progress({"sample": k, "of": Kn})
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
    f = lambda s: float(frac[k - 1] + s * (frac[k] - frac[k - 1]))  # noqa: E731
    return {**hit, "fraction": f(hi), "sample": int(k), "bracket": [f(lo), f(hi)],
            "fold_angle_max_deg": float(np.degrees(np.abs((1 - hi) * a + hi * b).max()))}

