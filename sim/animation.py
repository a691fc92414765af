"""The animation of a simulation, drawn with matplotlib from the bodies' poses (headless).

Each frame places every face by its panel's pose (``xpos``, ``xmat``: the flat vertices
rotated and translated, metres → mm) and draws it through rigidfold's one renderer
(:mod:`rigidfold.render`); the panels of the first clash are magenta from the frame of
the clash on. Written atomically as a GIF (Pillow).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model import MM, SheetModel

__all__ = ["poses_along", "write_gif", "write_result_gif"]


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
              clash_frame: int | None = None, clash_fraction: float | None = None,
              title: str = "", frames: int = 30) -> None:
    """Write the animation of the poses (K, nbody, 3) / (K, nbody, 9) to ``path``
    through rigidfold's one renderer (:func:`rigidfold.render.write_animation`: fixed
    camera over the path, shaded panels, M red, V blue, the clash in magenta).
    ``clash_fraction``: where the clash begins (the bracket's end, between two
    samples), named in the labels from the clash frame on, which is the first sample
    past it and so shows a larger fraction."""
    from rigidfold.render import write_animation

    K = xpos.shape[0]
    keys = sorted(set(np.linspace(0, K - 1, min(frames, K)).round().astype(int).tolist()))
    if clash_frame is not None and clash_frame not in keys:
        keys = sorted(set(keys) | {int(clash_frame)})
    T = np.stack([_coords(sm, xpos[k], xmat[k]) for k in keys])
    hit = (np.flatnonzero(np.isin(sm.faces_panel, list(clash_panels)))
           if clash_panels is not None else np.empty(0, dtype=np.int64))
    clash_from = None
    if clash_frame is not None and hit.size:
        clash_from = next(i for i, k in enumerate(keys) if k >= clash_frame)
    labels = []
    for i, k in enumerate(keys):
        label = f"{100 * fractions[k]:.1f} % of the path"
        if clash_from is not None and i >= clash_from:
            label += " — clash (magenta)" if clash_fraction is None else \
                f" — clash (magenta) from {100 * clash_fraction:.1f} %"
        labels.append(f"{title}\n{label}" if title else label)
    ref = int(np.argmax(np.asarray(fractions)[keys]))        # the most folded state
    write_animation(sm.pattern, T, labels, path, clash_faces=hit, clash_from=clash_from,
                    reference=ref, fps=8)


def write_result_gif(result: Any, sm: SheetModel, run: Any, path: str | Path, *,
                     title: str = "") -> None:
    """``sim.gif`` of a :func:`sim.simulate` run (kinematic: 30 samples of the path and
    the clash state; dynamic: the recorded poses), the clash's panels marked."""
    clash = result.first_clash
    if result.mode == "kinematic":
        fr = run.fraction
        keys = np.unique(np.linspace(0, fr.size - 1, min(30, fr.size)).round().astype(int))
        clash_frame = None
        if clash is not None:
            keys = np.unique(np.r_[keys[keys < clash["sample"]], clash["sample"]])
            clash_frame = int(np.flatnonzero(keys == clash["sample"])[0])
        P, R = poses_along(sm, run.path.fold_angles[keys])
        fracs = fr[keys]
    else:
        P, R, fracs = run.xpos, run.xmat, run.state_fraction
        clash_frame = None
        if clash is not None:
            clash_frame = int(np.argmin(np.abs(run.time - clash["time_s"])))
    write_gif(sm, P, R, fracs, path,
              clash_panels=None if clash is None else tuple(clash["panels"]),
              clash_frame=clash_frame,
              clash_fraction=None if clash is None or result.mode != "kinematic"
              else float(clash["fraction"]), title=title)
