"""The folding path a simulation follows: fold angles per sample and the path fraction.

:func:`rigid_path` computes it on the fly from the motion module
(:func:`rigidfold.motion.fold_path`, from flat towards the target, with the panels'
rigid edges held); :func:`path_from_fold` reads the keyframes of a ``path.fold`` written
by ``rigidfold fold``. Both are densified by :func:`densify` so that no crease turns by
more than ``max_step`` between samples: intermediate states are linear in the fold angles
and pulled back onto the loop closures by least-norm Newton steps (the same correction as
the path's corrector in rigidfold.motion), so every sample is a rigid state to rounding.

Fraction: ``1 - |rho_k - target| / |rho_0 - target|`` (2-norm over the creases), the
motion module's own progress measure, towards the *requested* target fold angles (so
a path that stopped early ends below 1 and says so); a path file without a known target
is measured against its own last state.

Isometry: every sample's coordinates are rebuilt from its fold angles
(:func:`rigidfold.linkage.fold_coords`) and its largest relative edge-length error is
kept (``SimPath.isometry_error``); a path file's own keyframe coordinates are measured too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidfold import linkage, motion
from rigidfold.assignment import assigned_fold_angles
from rigidfold.errors import InputError
from rigidfold.linalg import least_norm
from rigidfold.pattern import Pattern

__all__ = ["SimPath", "rigid_path", "path_from_fold", "path_from_states", "densify",
           "sample_isometry"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SimPath:
    """Samples of a rigid folding motion of a flat crease pattern.

    Attributes
    ----------
    fold_angles : (K, E) float
        Radians, valley > 0; sample 0 is the start.
    fraction : (K,) float
        Path fraction of each sample (module docstring), 0 → 1.
    loop_residual : (K,) float
        ``max |Q_v - I|`` of each sample (rigidfold.linkage's measure).
    source : str
        ``"kinematics"`` or the path file.
    status, message : str
        How the kinematic path ended (``fold_path``'s status), or ``"file"``.
    isometry_error : (K,) float
        Largest relative edge-length error of each sample's rebuilt coordinates (for a
        path file, the larger of that and its keyframe coordinates' own error).
    target : (E,) float or None
        The requested fold angles the fraction is measured against (None: the path's
        own end).
    """

    fold_angles: FloatArray
    fraction: FloatArray
    loop_residual: FloatArray
    source: str
    status: str
    message: str
    isometry_error: FloatArray | None = None
    target: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.isometry_error is None:
            object.__setattr__(self, "isometry_error",
                               np.full(self.fold_angles.shape[0], np.nan))
        for name in ("fold_angles", "fraction", "loop_residual", "isometry_error",
                     "target"):
            a = getattr(self, name)
            if a is not None:
                a.setflags(write=False)

    @property
    def n_samples(self) -> int:
        return int(self.fold_angles.shape[0])

    @property
    def final_fraction(self) -> float:
        return float(self.fraction[-1])

    @property
    def max_fold_angle(self) -> float:
        """Largest |fold angle| reached along the path (radians)."""
        return float(np.abs(self.fold_angles).max(initial=0.0))

    @property
    def max_isometry_error(self) -> float:
        e = self.isometry_error
        return float(np.nanmax(e)) if np.isfinite(e).any() else float("nan")


def _fractions(rho: FloatArray, target: FloatArray | None = None) -> FloatArray:
    end = rho[-1] if target is None else target
    total = np.linalg.norm(rho[0] - end)
    if total == 0.0:
        return np.linspace(0.0, 1.0, rho.shape[0]) if rho.shape[0] > 1 else np.zeros(1)
    return 1.0 - np.linalg.norm(rho - end, axis=1) / total


def sample_isometry(pattern: Pattern, fold_angles: ArrayLike) -> FloatArray:
    """(K,) largest relative edge-length error of each state's coordinates rebuilt from
    its fold angles (:func:`rigidfold.linkage.fold_coords`), against ``pattern``."""
    rho = np.asarray(fold_angles, dtype=np.float64)
    return np.array([_edge_error(pattern, linkage.fold_coords(pattern, r)) for r in rho])


def _edge_error(pattern: Pattern, X: FloatArray) -> float:
    ev = pattern.edges_vertices
    L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
    L0 = pattern.edge_lengths
    return float(np.max(np.abs(L - L0) / L0)) if L0.size else 0.0


def densify(pattern: Pattern, fold_angles: ArrayLike, *, max_step: float = math.radians(1.0),
            rigid: str = "JF", polish_tol: float = 1e-12, polish_iterations: int = 8
            ) -> tuple[FloatArray, FloatArray]:
    """Insert polished states between samples so that no crease moves more than
    ``max_step`` (radians) from one to the next.

    Returns the fold angles (K', E) and the loop residual (K',) of every sample.
    """
    rho = np.asarray(fold_angles, dtype=np.float64)
    L = linkage.linkage(pattern, held=rigid)
    out, res = [rho[0]], [_residual(L, rho[0])]
    for k in range(1, rho.shape[0]):
        a, b = rho[k - 1], rho[k]
        n = max(1, int(math.ceil(float(np.abs(b - a).max(initial=0.0)) / max_step)))
        for i in range(1, n + 1):
            s = i / n
            r = (1.0 - s) * a + s * b
            if i < n:
                r = _polish(L, r, polish_tol, polish_iterations)
            out.append(r)
            res.append(_residual(L, r))
    return np.array(out), np.array(res)


def _residual(L: linkage.Linkage, rho: FloatArray) -> float:
    return float(L.evaluate(rho)[2]) if L.n_constraints else 0.0


def _polish(L: linkage.Linkage, rho: FloatArray, tol: float, iterations: int) -> FloatArray:
    """Least-norm Newton steps towards the loop closures; a step that does not lower the
    residual is refused (near the singular flat state the linear guess is better)."""
    if not L.n_constraints or not L.n_variables:
        return rho
    g, C, res = L.evaluate(rho)
    for _ in range(iterations):
        if res <= tol or not np.isfinite(res):
            break
        dx = least_norm(C).step(g)
        trial = rho.copy()
        trial[L.free_edges] -= dx
        g2, C2, res2 = L.evaluate(trial)
        if not res2 < res:
            break
        rho, g, C, res = trial, g2, C2, res2
    return rho


def rigid_run(pattern: Pattern, target: ArrayLike, *, fold_limit: float = math.pi,
              rigid: str = "JF", stiff_panels: bool = False
              ) -> tuple[motion.FoldOptions, FloatArray]:
    """The options and target (E,) of :func:`rigid_path`'s motion from flat: the target
    cropped to the fold limit, 0 on the boundary; coordinates rebuilt at every step so
    that the path's isometry check runs."""
    if stiff_panels:
        opts = motion.FoldOptions(held="", stiff=rigid, fold_limit=fold_limit,
                                  max_steps=4000, compute_dof=False, record_coords=True,
                                  monitor_rank=False)
    else:
        opts = motion.FoldOptions(held=rigid, fold_limit=fold_limit, compute_dof=False,
                                  record_coords=True, monitor_rank=False)
    tgt = np.clip(np.asarray(target, dtype=np.float64), -fold_limit, fold_limit)
    return opts, np.where(pattern.edges_faces[:, 1] >= 0, tgt, 0.0)


def rigid_path(pattern: Pattern, target: ArrayLike, *, fold_limit: float = math.pi,
               rigid: str = "JF", max_step: float = math.radians(1.0),
               stiff_panels: bool = False) -> SimPath:
    """The rigid folding path of the flat ``pattern`` from flat to ``target`` (E,) radians.

    ``stiff_panels`` (for drawn patterns that miss rigid-foldability by rounding) makes
    the panels' rigid edges stiff variables instead of held (see ``FoldOptions.stiff``).
    """
    opts, tgt = rigid_run(pattern, target, fold_limit=fold_limit, rigid=rigid,
                          stiff_panels=stiff_panels)
    path = motion.fold_path(pattern, to=1.0, target=tgt, start="flat", options=opts)
    rho, res = densify(pattern, path.fold_angles, max_step=max_step,
                       rigid="" if stiff_panels else rigid)
    iso = sample_isometry(pattern, rho)
    goal = np.asarray(path.target, dtype=np.float64)
    return SimPath(rho, _fractions(rho, goal), res, "kinematics", path.status.value,
                   path.message, iso, goal)


def path_from_fold(pattern: Pattern, path_file: str, *, rigid: str = "JF",
                   max_step: float = math.radians(1.0),
                   target: ArrayLike | None = None) -> SimPath:
    """The keyframes of a FOLD path file (``rigidfold fold``'s ``path.fold``): every frame
    with 3D coordinates and the pattern's topology, in file order (the top level first if
    it is one), densified. ``target`` (E,) radians: the requested fold the fraction is
    measured against (default the file's last keyframe).

    Raises
    ------
    InputError
        Unreadable file, no frame with the pattern's edges, fewer than two keyframes.
    """
    from rigidfold.foldfile import frame_to_pattern, read_fold

    doc = read_fold(path_file)
    states = []
    file_iso = []
    for i in range(doc.n_frames):
        try:
            fp = frame_to_pattern(doc.frame(i), source=path_file)
        except InputError:
            continue
        if (fp.n_edges != pattern.n_edges
                or not np.array_equal(fp.edges_vertices, pattern.edges_vertices)):
            continue
        if float(np.abs(fp.vertices_coords[:, 2]).max(initial=0.0)) == 0.0 and i == 0:
            states.append(np.zeros(pattern.n_edges))     # a flat top level: the flat state
            file_iso.append(0.0)
            continue
        rho_i = assigned_fold_angles(fp.fold_angles, pattern.edges_assignment)
        states.append(np.where(pattern.edges_faces[:, 1] >= 0, rho_i, 0.0))
        file_iso.append(_edge_error(pattern, fp.vertices_coords))
    if len(states) < 2:
        raise InputError(f"expected at least two keyframes with the pattern's "
                         f"{pattern.n_edges} edges, found {len(states)}", path_file)
    return path_from_states(pattern, np.array(states), target=target, rigid=rigid,
                            max_step=max_step, source=str(path_file), status="file",
                            message=f"{len(states)} keyframes from {path_file}",
                            isometry_floor=max(file_iso))


def path_from_states(pattern: Pattern, states: ArrayLike, *, target: ArrayLike | None,
                     source: str, status: str, message: str, rigid: str = "JF",
                     max_step: float = math.radians(1.0), isometry_floor: float = 0.0
                     ) -> SimPath:
    """A path through the given states (K, E) radians, densified, with every sample's
    isometry measured and its fraction towards ``target`` (E,) radians (None: the
    states' own end, for a path whose requested fold is not known)."""
    rho, res = densify(pattern, np.asarray(states, dtype=np.float64), max_step=max_step,
                       rigid=rigid)
    iso = np.maximum(sample_isometry(pattern, rho), isometry_floor)
    goal = None if target is None else np.where(pattern.edges_faces[:, 1] >= 0,
                                                np.asarray(target, dtype=np.float64), 0.0)
    return SimPath(rho, _fractions(rho, goal), res, source, status, message, iso, goal)
