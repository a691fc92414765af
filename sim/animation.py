"""The animation of a simulation, drawn with matplotlib from the bodies' poses (headless).

Each frame places every face by its panel's pose (``xpos``, ``xmat``: the flat vertices
rotated and translated, metres → mm) and draws it; the panels of the first clash are
orange from the frame of the clash on. Written atomically as a GIF (Pillow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .model import MM, SheetModel

__all__ = ["poses_along", "write_gif"]

_FACE, _HIT = "#9aa6b2", "#f28e2b"
_MV = {"M": "#d62728", "V": "#1f77b4"}


def poses_along(sm: SheetModel, fold_angles: NDArray) -> tuple[NDArray, NDArray]:
    """Body poses ``xpos`` (K, nbody, 3) and ``xmat`` (K, nbody, 9) of the model at the
    given fold-angle states (K, E), by forward kinematics."""
    from ._mujoco import require_mujoco

    mj = require_mujoco()
    d = mj.MjData(sm.model)
    P, R = [], []
    for rho in fold_angles:
        d.qpos[:] = sm.qpos(rho)
        mj.mj_kinematics(sm.model, d)
        P.append(np.array(d.xpos))
        R.append(np.array(d.xmat))
    return np.array(P), np.array(R)


def _coords(sm: SheetModel, xpos: NDArray, xmat: NDArray) -> NDArray:
    """(F, 3, 3) folded face corners in mm."""
    p = sm.pattern
    body = sm.panel_body[sm.faces_panel]
    R = xmat.reshape(-1, 3, 3)[body]
    X = p.vertices_coords[p.faces_vertices] * MM               # (F, 3, 3) flat, m
    return (np.einsum("fij,fkj->fki", R, X) + xpos[body][:, None, :]) / MM


def write_gif(sm: SheetModel, xpos: NDArray, xmat: NDArray, fractions: NDArray,
              path: str | Path, *, clash_panels: tuple[int, int] | None = None,
              clash_frame: int | None = None, title: str = "", frames: int = 30) -> None:
    """Write the animation of the poses (K, nbody, 3) / (K, nbody, 9) to ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from rigidfold.render import fit_view, view_box

    from rigidfold.atomic import atomic_path

    K = xpos.shape[0]
    keys = sorted(set(np.linspace(0, K - 1, min(frames, K)).round().astype(int).tolist()))
    if clash_frame is not None and clash_frame not in keys:
        keys = sorted(set(keys) | {int(clash_frame)})
    allX = np.concatenate([_coords(sm, xpos[k], xmat[k]).reshape(-1, 3) for k in keys])
    box = view_box(allX)
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    faces_hit = np.zeros(sm.pattern.n_faces, dtype=bool)
    if clash_panels is not None:
        faces_hit = np.isin(sm.faces_panel, list(clash_panels))

    def draw(i: int) -> None:
        k = keys[i]
        T = _coords(sm, xpos[k], xmat[k])
        ax.cla()
        colours = np.full(sm.pattern.n_faces, _FACE, dtype=object)
        if clash_frame is not None and k >= clash_frame:
            colours[faces_hit] = _HIT
        ax.add_collection3d(Poly3DCollection(T, facecolors=list(colours),
                                             edgecolors="#505860", linewidths=0.2,
                                             alpha=0.9))
        fit_view(ax, box)
        ax.set_axis_off()
        label = f"{100 * fractions[k]:.1f} % of the path"
        if clash_frame is not None and k >= clash_frame:
            label += " — clash (orange)"
        ax.set_title(f"{title}\n{label}" if title else label, fontsize=9)

    anim = FuncAnimation(fig, draw, frames=len(keys), interval=100)
    try:
        with atomic_path(path, suffix=".gif") as tmp:
            anim.save(str(tmp), writer=PillowWriter(fps=8))
    finally:
        plt.close(fig)
