"""Path integration of a rigid folding motion in fold-angle space (METHOD.md §5).

The linkage, its loop closures, positions and degrees of freedom are in
:mod:`rigidfold.linkage`; this module follows them along a motion:

- :func:`fold_path` — a continuous rigid motion towards target fold angles (folded →
  flat, flat → folded), returned as a :class:`FoldPath`.

Decisions
---------
- **Leaving the flat state** (a bifurcation): the tangent directions there form a cone
  (the normal-rotation constraints are quadratic), and a projected drive either stalls
  or leaves on another branch. We take the first step along the target drive projected
  on the first-order motions (``null J(0)``), scaled to ``start_angle`` and signed by the
  assignment, then let the corrector bring it onto the constraints; a landing whose
  creases disagree with their M/V assignment is rejected and retried smaller, and if all
  fail the path stops with :attr:`FoldStatus.BLOCKED` naming the creases. See
  :func:`fold_path` for the whole step control.
- Sign rule along the path: a mountain (valley) crease that has the right sign may not
  cross zero. Steps are cut short before a crease would reach zero; one that arrives at
  zero while the pattern is still folded elsewhere is *held flat* from then on (it is a
  legitimate rigid motion, and the only way to continue without flipping it). A crease
  that is flat already (a solved design can leave one at exactly 0) and that a step
  would fold against its assignment is held flat the same way.
- Angles by assignment: the start state's measured angles are read in their
  assignment's range (:func:`rigidfold.assignment.assigned_fold_angles`): a mountain
  folded flat is −180°, never the +180° ``atan2`` may return.
- Fold limit as an inequality: a crease that reaches the fold limit while the drive
  pushes it further is held there and the rest goes on; when the rest cannot go on, the
  creases held at the limit that the drive (with them free) would turn back inside are
  released, once per stretch of accepted steps; if none, the path ends at FOLD_LIMIT.

>>> import numpy as np
>>> from rigidfold.pattern import Pattern
>>> t = np.radians([0, 70, 120, 230])    # sectors 70°, 50°, 110°, 130°: flat-foldable
>>> xy = np.vstack([[0, 0], np.c_[np.cos(t), np.sin(t)]])
>>> cp = Pattern.from_faces(xy, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]],
...                         assignment={(0, 1): "V", (0, 2): "M", (0, 3): "V", (0, 4): "V"})
>>> path = fold_path(cp, to=0.5)        # progress 0.5 along the motion to ±180°
>>> path.status.name, round(float(path.fold_fraction[-1]), 6)
('REACHED', 0.5)
>>> bool(path.loop_residual.max() < 1e-9)
True
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .assignment import assigned_fold_angles
from .branches import ConeDirection, cone_direction, singular_cone_directions
from .errors import InputError
from .linalg import (PATH_MODE, LeastNorm, LeastNormTolerances, NormalEquations,
                     least_norm, least_norm_columns, single_threaded_numpy_blas)
from .linkage import (DegreesOfFreedom, Linkage, _angles, _check_foldable, _dof_from,
                      _face_tree, _held_mask, _isometry_error, _place, fold_coords,
                      linkage)
from .nearnull import NearNullLeastNorm
from .pattern import Pattern

__all__ = [
    "FoldOptions",
    "FoldStatus",
    "FoldEvent",
    "FoldPath",
    "fold_path",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


#: ``stop(k, fold_angles, coords, fraction)`` of :func:`fold_path`: called with every
#: keyframe as it is recorded (coords None without ``record_coords``); a message ends the
#: path there (status COLLISION).
StopCheck = Callable[[int, FloatArray, "FloatArray | None", float], "str | None"]


# ============================================================================ path
class FoldStatus(enum.Enum):
    """How a :func:`fold_path` ended. Every keyframe of the path is a valid rigid state
    whatever the status."""

    #: The target fold angles were reached (for the flat target: snapped to exactly 0).
    REACHED = "reached"
    #: The target is not a rigid state: the path stopped where the projected drive
    #: vanishes, the reachable state closest to the target (locally).
    CLOSEST = "closest"
    #: Creases reached the fold limit with the drive pushing them further; they were
    #: held there (an inequality) and the rest of the sheet could not go on (or no
    #: crease was left to move).
    FOLD_LIMIT = "fold limit"
    #: Going on would flip a crease against its assignment (or no branch out of the flat
    #: state matches the assignment).
    BLOCKED = "blocked"
    #: The corrector failed at every step size down to the minimum: a singular state.
    STALLED = "stalled"
    #: ``max_steps`` accepted steps.
    STEP_LIMIT = "step limit"
    #: Facets penetrate (or a crease folded through): the path is cut before it. Set by
    #: :func:`rigidfold.motion_collisions.fold_with_collisions`; :func:`fold_path` ends
    #: with it only when its ``stop`` check (the collision check) says so.
    COLLISION = "collision"


@dataclass(frozen=True)
class FoldEvent:
    """Something that happened along the path.

    Attributes
    ----------
    kind : str
        ``"branch"`` (left the flat state), ``"flat"`` (snapped onto the flat state),
        ``"held"`` (creases became flat and are held there), ``"rank"`` (the rank of the
        Jacobian changed: a possible bifurcation), ``"turn"`` (the path direction turned
        by more than 90°), ``"limit"`` / ``"blocked"`` / ``"stalled"`` (where it ended).
    keyframe : int
        Index of the keyframe it happened at (the state after it).
    fraction : float
        Path fraction there (see :attr:`FoldPath.fraction`).
    edges : tuple of int
        Edges concerned (may be empty).
    message : str
    """

    kind: str
    keyframe: int
    fraction: float
    edges: tuple[int, ...]
    message: str

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "keyframe": self.keyframe, "fraction": self.fraction,
                "edges": list(self.edges), "message": self.message}


@dataclass(frozen=True)
class FoldOptions:
    """Step control and tolerances of :func:`fold_path` (radians, relative errors).

    Attributes
    ----------
    held : str
        Assignments held at their start angle (default ``"JF"``: the joins of rigid
        panels, and creases assigned flat — FOLD's F, "unfolded in this state" — which
        a motion that keeps every assignment leaves flat).
    stiff : str
        Assignments that are variables but *stiff*: the least-norm metric weights their
        angles by ``stiffness`` (columns of the Jacobian scaled by ``1 / stiffness``), so
        the corrector and the projected drive move them only as much as closure forces,
        and the drive pulls them back to their target (0 for J). Use ``held="",
        stiff="J"`` for a drawn pattern whose panels are not exactly rigid-foldable (a
        Miura whose coordinates miss Kawasaki's condition by 1e-5): its panels then warp
        slightly instead of locking the mechanism; the warp is the J edges' fold angles.
    stiffness : float
        The weight of stiff edges (> 1).
    fold_limit : float
        Largest |fold angle| allowed (pi for paper).
    limit_tol : float
        The path stops (FOLD_LIMIT) when a crease pushed outwards is within this of the
        limit.
    target_tol : float
        ``max |rho - target|`` that counts as reached.
    to_tol : float
        How close to a requested fold fraction (``to`` between 0 and 1) counts as
        reached.
    stationary_tol : float
        The path stops (CLOSEST) when the projected drive is below this fraction of the
        drive.
    closest_tol : float
        A path that stops making progress (steps collapsing, or no progress over
        ``progress_window`` steps) ends CLOSEST only if the projected drive is at most
        this fraction of the drive (a local minimum), else STALLED.
    loop_tol : float
        Largest loop residual ``max |Q - I|`` accepted at a step.
    isometry_tol : float
        Largest relative edge-length error accepted at a step (the rebuilt coordinates),
        or four times the start state's own rebuild error when that is larger (a design
        solved to finite precision is rebuilt no better than that).
    newton_tol : float
        The corrector stops early below this loop residual.
    max_newton : int
        Corrector iterations per step.
    step, max_step, min_step : float
        Initial, largest and smallest trust radius: ``max |d rho|`` of a predictor step.
    grow, shrink : float
        Trust-radius factors after an easy step (the corrector converged on one
        factorisation) / a rejected one.
    damping : float
        A step changes no angle by more than ``damping * max |rho|``: near the flat state
        (singular) the steps shrink with the angles, so the approach is geometric.
    event_fraction : float
        A step covers at most this fraction of the way to a crease's zero crossing or
        fold limit (the approach to such an event is geometric).
    snap_angle : float
        Towards the flat target, the state is snapped to exactly 0 once ``max |rho|`` is
        below this (exact for a developable pattern; must be ≫ sqrt(defect)).
    start_angle : float
        ``max |rho|`` of the first step out of the flat state.
    start_tol : float
        Largest loop residual of given start angles that the corrector may polish;
        beyond it the start state is an input error.
    sign_tol : float
        Absolute slack of the assignment-sign test.
    hold_rtol : float
        A crease whose angle falls below ``hold_rtol * max |rho|`` on its way to zero
        (while the pattern is still folded) is held flat from then on.
    progress_window, progress_rtol : int, float
        The path stops (CLOSEST) when ``progress_window`` accepted steps lowered the
        distance to the target by less than ``progress_rtol`` of itself (a creep in a
        badly conditioned, e.g. stiff, metric).
    creep_window, creep_factor : int, float
        The path also stops (STALLED, or CLOSEST at a local minimum) when, at the rate
        of its last ``creep_window`` accepted steps, it would need more than
        ``creep_factor * max_steps`` further steps to reach the target: a creep that
        makes steady but hopeless progress (the square tiling at scale 0.9 advanced
        2.9e-7 in fraction per step at a trust radius stuck at 2.4e-6 rad, and ran out
        of its 10,000 steps at fraction 0.55 after a minute).
    max_steps : int
        Cap on accepted steps.
    record_coords : bool
        Rebuild and keep the coordinates of every keyframe (the isometry check needs
        them; without it the isometry error is not measured).
    compute_dof : bool
        Compute :attr:`FoldPath.dof` at a folded keyframe.
    monitor_rank : bool
        Check the Jacobian's rank (dense SVD) at every step and report changes (event
        ``"rank"``) — only while rows × columns ≤ ``monitor_limit``, since each check is an
        SVD. Larger patterns rely on the corrector: a singular state shows up as rejected
        steps and, at worst, STALLED.
    monitor_limit : int
    root_face : int or None
        Face that stays in place (default: a central face).
    """

    held: str = "JF"
    stiff: str = ""
    stiffness: float = 1e3
    fold_limit: float = np.pi
    limit_tol: float = 1e-3
    target_tol: float = 1e-9
    to_tol: float = 1e-6
    stationary_tol: float = 1e-7
    closest_tol: float = 1e-2
    loop_tol: float = 1e-10
    isometry_tol: float = 1e-9
    newton_tol: float = 1e-13
    max_newton: int = 10
    step: float = 0.05
    max_step: float = 0.2
    min_step: float = 1e-10
    grow: float = 1.5
    shrink: float = 0.5
    damping: float = 0.5
    event_fraction: float = 0.9
    snap_angle: float = 1e-4
    start_angle: float = 1e-2
    start_tol: float = 1e-6
    sign_tol: float = 1e-12
    hold_rtol: float = 1e-7
    progress_window: int = 20
    progress_rtol: float = 1e-6
    creep_window: int = 100
    creep_factor: float = 10.0
    max_steps: int = 10_000
    record_coords: bool = True
    compute_dof: bool = True
    monitor_rank: bool = True
    monitor_limit: int = 40_000
    root_face: int | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.fold_limit <= np.pi:
            raise InputError(f"fold_limit must lie in (0, pi], got {self.fold_limit}")
        if not 0.0 < self.min_step <= self.step <= self.max_step:
            raise InputError("need 0 < min_step <= step <= max_step, got "
                             f"{self.min_step}, {self.step}, {self.max_step}")
        if not (0.0 < self.damping and 0.0 < self.event_fraction < 1.0
                and self.grow >= 1.0 and 0.0 < self.shrink < 1.0):
            raise InputError("need damping > 0, 0 < event_fraction < 1, grow >= 1 and "
                             "0 < shrink < 1")
        if not self.stiffness >= 1.0:
            raise InputError(f"stiffness must be >= 1, got {self.stiffness}")
        if self.max_steps < 1 or self.max_newton < 1:
            raise InputError("max_steps and max_newton must be at least 1")


@dataclass(frozen=True, eq=False)
class FoldPath:
    """A rigid folding motion: keyframes of fold angles and coordinates.

    Attributes
    ----------
    pattern : Pattern
        The reference (start) pattern; keyframe ``k`` is ``pattern.with_coords(coords[k])``
        (see :meth:`frame`).
    fold_angles : (K, E) float
        Fold angles of every keyframe (radians, valley > 0; boundary 0). Keyframe 0 is
        the start state, then one per accepted step.
    coords : (K, N, 3) float or None
        Their vertex coordinates (None when ``record_coords`` was off).
    fraction : (K,) float
        Progress ``1 - |rho - target| / |rho_start - target|`` (2-norm over the free
        creases), 0 at the start, 1 at the target; non-decreasing up to the corrector.
    loop_residual : (K,) float
        ``max_v max |Q_v - I|`` per keyframe.
    isometry_error : (K,) float
        Largest relative edge-length error of the rebuilt coordinates (NaN without them).
    target : (E,) float
        The target fold angles.
    status : FoldStatus
    message : str
        What happened; where it stopped and why when it did not reach the target.
    nit : int
        Accepted steps (``K - 1``).
    rejected : int
        Predictor–corrector attempts rejected (step halved).
    events : tuple of FoldEvent
    held : (E,) bool
        Edges held at the end (the J edges plus creases that became flat).
    dof : DegreesOfFreedom or None
        At a folded keyframe (the flat state is singular).
    log : tuple of dict
        Per accepted step: step length, what limited it, corrector iterations and
        factorisations, residuals, fraction, time.
    full : (E,) float or None
        The 100 % state the fold fraction is measured against (the full target).
    requested : float or None
        The fold fraction asked for (``to`` as a number), None for absolute angles.
    fold_fractions : (K,) float or None
        :attr:`fold_fraction` of every keyframe.
    """

    pattern: Pattern
    fold_angles: FloatArray
    coords: FloatArray | None
    fraction: FloatArray
    loop_residual: FloatArray
    isometry_error: FloatArray
    target: FloatArray
    status: FoldStatus
    message: str
    nit: int
    rejected: int
    events: tuple[FoldEvent, ...]
    held: BoolArray
    dof: DegreesOfFreedom | None
    log: tuple[dict[str, Any], ...]
    full: FloatArray | None = None
    requested: float | None = None
    fold_fractions: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("fold_angles", "coords", "fraction", "loop_residual",
                     "isometry_error", "target", "held", "full", "fold_fractions"):
            a = getattr(self, name)
            if a is not None:
                a.setflags(write=False)

    @property
    def success(self) -> bool:
        """The path ended at the target, or at the reachable state closest to it."""
        return self.status in (FoldStatus.REACHED, FoldStatus.CLOSEST)

    @property
    def n_keyframes(self) -> int:
        return int(self.fold_angles.shape[0])

    @property
    def max_loop_residual(self) -> float:
        return float(self.loop_residual.max())

    @property
    def max_isometry_error(self) -> float:
        return float(np.nanmax(self.isometry_error)) if self.coords is not None else np.nan

    @property
    def fold_fraction(self) -> FloatArray:
        """(K,) how folded each keyframe is: ``1 - |rho - full| / |full|`` over the
        creases free at the start (0 flat, 1 the full target) — the measure of ``to``.
        Without ``fold_fractions`` (a path built by hand), the path's own fraction."""
        return self.fraction if self.fold_fractions is None else self.fold_fractions

    @property
    def max_fold_angle(self) -> float:
        """Largest |fold angle| of any crease on the path (radians)."""
        a = self.pattern.edges_assignment
        crease = np.isin(a, ["M", "V", "F", "U"]) & (self.pattern.edges_faces[:, 1] >= 0)
        return float(np.abs(self.fold_angles[:, crease]).max(initial=0.0))

    def frame(self, k: int) -> Pattern:
        """Keyframe ``k`` as a pattern (same topology, its coordinates)."""
        if self.coords is None:
            raise InputError("this path was computed with record_coords=False: rebuild "
                             "the coordinates with fold_coords(path.pattern, "
                             "path.fold_angles[k])")
        return self.pattern.with_coords(self.coords[k])

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready summary (no per-keyframe arrays)."""
        return {"status": self.status.value, "success": self.success,
                "message": self.message, "steps": self.nit, "rejected": self.rejected,
                "keyframes": self.n_keyframes, "final_fraction": float(self.fraction[-1]),
                "fold_fraction": float(self.fold_fraction[-1]),
                "requested_fraction": self.requested,
                "max_fold_angle_deg": float(np.degrees(self.max_fold_angle)),
                "max_loop_residual": self.max_loop_residual,
                "max_isometry_error": (None if self.coords is None
                                       else self.max_isometry_error),
                "dof": None if self.dof is None else self.dof.dof,
                "events": [e.to_json() for e in self.events]}


_STEP_TOLERANCES = LeastNormTolerances(btol=1e-7, atol=1e-7, lstsq_tol=1e-7)
"""Least-norm tolerances of the path's steps. A Newton step need not be exact to 1e-10:
a relative error of 1e-7 still converges (linearly, at that rate) to the same
``newton_tol``, and the predictor is corrected anyway. With the default 1e-10, the
redundant rows of a Miura sheet made every right-hand side "inconsistent" at rounding
level and sent it through deflation: 12 triangular solves per step instead of 2 (the
10k-face Miura step went from 0.43 s to 0.17 s; benchmarks/bench_kinematics.py)."""


#: The path factorises ``CᵀC + λI`` when the loop Jacobian has at least this many rows
#: per column (a 10k-face Miura with its J diagonals held: 1.48, factor 0.18 M entries
#: against 0.90 M for ``C Cᵀ``). Near square (Origami Simulator's Huffman waterbomb:
#: 1080 × 1077) the two factors are alike and the row form is kept: it is the more
#: accurate along null(C) (1e-10 against 1e-7 relative), and with the column form that
#: stalled path took another branch out of flat and stalled at 0.07 % instead of 0.10 %.
_COLUMN_FORM_RATIO = 1.2
#: There was a floor of columns too, 2000 (dfad5c3): a rounded 6 × 5 Miura drawing
#: (60 × 49) went near-singular at keyframe 17 by either form, and from the state the
#: column form's steps had reached the near-null corrector (rigidfold.nearnull) cycled
#: and the path stalled at fold fraction 0.43 instead of reaching 0.95. Since the
#: near-null block cap and the sign check after holding creases flat (9c0d61b, f0eb878)
#: that drawing reaches 0.95 in either form (tests/test_sheet_routes.py), and the row
#: form cost small sheets most of their time: its right-hand sides are inconsistent at
#: rounding level, so every solve deflates (about 9 solves a solve at 1k faces). Without
#: the floor (4cb2006), a 1k-face Miura: 145 steps/s against 62-82, a step 3.1
#: factorisations of C Cᵀ against 3-7.


def _least_norm_for(C: sp.csr_matrix, previous: LeastNorm | NormalEquations | None,
                    columns: bool = True) -> LeastNorm | NormalEquations:
    """The path's factorisation of ``C``: through ``CᵀC + λI`` when ``C`` is tall (see
    ``_COLUMN_FORM_RATIO``; :func:`rigidfold.linalg.least_norm_columns`, the same steps)
    and ``columns``, else ``C Cᵀ + λI``; the analysis of ``previous`` reused when it is
    of the same kind and pattern."""
    if columns and C.shape[0] >= _COLUMN_FORM_RATIO * C.shape[1]:
        prev = previous if isinstance(previous, NormalEquations) else None
        return least_norm_columns(C, previous=prev, tolerances=_STEP_TOLERANCES,
                                  mode=PATH_MODE)
    prev = previous if isinstance(previous, LeastNorm) else None
    return least_norm(C, previous=prev, tolerances=_STEP_TOLERANCES, mode=PATH_MODE)


#: The near-null corrector (rigidfold.nearnull) is for a *floor*: a residual the
#: normal equations cannot remove once the rest has converged (9e-11 to 1e-10 measured on
#: the quad-saddle designs). An iteration that stops contracting above this residual is
#: in the nonlinear range instead: on a 10k-face Miura at a trust step of 0.2 rad the
#: first Newton step went from 1.1e-2 to 1.7e-2 and then converged; taking that for a
#: near-singular state cost a row-form factorisation and a near-null block search of
#: 0.5 s that found nothing to split (and marked the path near-unresolvable).
_NEAR_NULL_FLOOR_MAX = 1e-6


class _Stop(Exception):
    def __init__(self, status: FoldStatus, message: str, edges: Sequence[int] = ()) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.edges = tuple(int(e) for e in edges)


def _edge_names(pattern: Pattern, edges: Sequence[int], limit: int = 4) -> str:
    ev, a = pattern.edges_vertices, pattern.edges_assignment
    parts = [f"{int(e)} ({a[e]} {ev[e, 0]}-{ev[e, 1]})" for e in list(edges)[:limit]]
    more = len(edges) - limit
    return ", ".join(parts) + (f" and {more} more" if more > 0 else "")


class _Integrator:
    """The state of one :func:`fold_path` run (internal)."""

    def __init__(self, pattern: Pattern, o: FoldOptions, rho_start: FloatArray,
                 target: FloatArray, progress: Callable[[dict[str, Any]], None] | None,
                 stop: StopCheck | None = None) -> None:
        self.pattern, self.o, self.progress = pattern, o, progress
        self.stop_check = stop
        self.stop_message: str | None = None
        self.held0 = _held_mask(pattern, o.held)
        self.stiff = _held_mask(pattern, o.stiff) & ~self.held0
        self.L = linkage(pattern, held=self.held0)
        self.scale = self._scale()
        self.tree = _face_tree(pattern, o.root_face) if o.record_coords else None
        self.reference = np.array(pattern.fold_angles)
        self.target = target
        a = pattern.edges_assignment
        self.sign = np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))
        self.rho = rho_start.copy()
        self.start = rho_start.copy()
        self.ln: LeastNorm | NormalEquations | None = None
        # the column form (see _least_norm_for) except while leaving a singular folded
        # start (leave_singular), where the branch is chosen by projections on a large
        # null space (the row form is the more accurate there). Leaving the flat state
        # uses it too: the 10k-face Miura lands on the same state (4e-14 rad) by either
        # form, and its 11 factorisations cost 6.5 ms each instead of 49 ms
        self.columns = True
        self.h = o.step
        self.rejected = 0
        self.frames: list[FloatArray] = []
        self.coords: list[FloatArray] = []
        self.loops: list[float] = []
        self.isos: list[float] = []
        self.fracs: list[float] = []
        self.folds: list[float] = []
        self.events: list[FoldEvent] = []
        self.log: list[dict[str, Any]] = []
        self.last_rank: int | None = None
        self.last_tangent: FloatArray | None = None
        self.turning = False
        self.objectives: list[float] = []
        self.checked: tuple[FloatArray, FloatArray, float] | None = None
        self.held_at: int = -1
        self.t0 = time.perf_counter()
        self.free0 = self.L.free.copy()
        self.full = target.copy()
        self.stop_at: float | None = None
        self.stop_dir = 1.0
        self.at_limit = np.zeros(pattern.n_edges, dtype=bool)
        self.was_folded = self.sign * rho_start > 0
        self.near_singular = False
        self.near_unresolvable = False
        self.singular_start = False
        self._release: tuple[bytes, Linkage] | None = None
        self.dist0 = self._distance(rho_start)
        self.isometry_allowed = o.isometry_tol

    # ------------------------------------------------------------------ helpers
    @property
    def x(self) -> FloatArray:
        return self.rho[self.L.free_edges]

    def _distance(self, rho: FloatArray) -> float:
        # over the creases free at the start: holding creases does not move the measure
        return float(np.linalg.norm((rho - self.target)[self.free0]))

    def fraction(self, rho: FloatArray) -> float:
        if self.dist0 == 0.0:
            return 1.0
        return float(np.clip(1.0 - self._distance(rho) / self.dist0, 0.0, 1.0))

    def fold_fraction(self, rho: FloatArray) -> float:
        """How folded ``rho`` is: ``1 - |rho - full| / |full|`` over the creases free at
        the start (0 flat, 1 the full target; the measure of ``to``)."""
        return _fold_fraction(rho, self.full, self.free0)

    def event(self, kind: str, message: str, edges: Sequence[int] = ()) -> None:
        k = max(len(self.frames) - 1, 0)
        self.events.append(FoldEvent(kind, k, self.fraction(self.rho),
                                     tuple(int(e) for e in edges), message))
        log.debug("fold_path event %s at keyframe %d: %s", kind, k, message)

    def _scale(self) -> FloatArray:
        """(n,) column scale: ``1 / stiffness`` for stiff edges, else 1 (the metric)."""
        return np.where(self.stiff[self.L.free_edges], 1.0 / self.o.stiffness, 1.0)

    def factor(self, C: sp.csr_matrix) -> LeastNorm | NormalEquations:
        """Factorise ``C S`` (S the column scale) for steps ``S (C S)⁺ g`` and
        projections ``S P(C S) S⁻¹ d``: least norm in the metric ``S⁻²``."""
        if self.stiff.any():
            C = C.copy()
            C.data *= self.scale[C.indices]
        self.ln = _least_norm_for(C, self.ln, self.columns and not self.near_singular)
        return self.ln

    def changed_recently(self, window: int) -> bool:
        """Whether the variables changed (creases held) within the last steps."""
        return self.held_at >= len(self.objectives) - window - 1

    def objective(self, rho: FloatArray) -> float:
        """``|S⁻¹ (rho - target)|²`` over the variables: what the projected drive
        decreases (the metric of the least-norm steps)."""
        free = self.L.free_edges
        return float(np.square((rho - self.target)[free] / self.scale).sum())

    def project(self, d: FloatArray) -> FloatArray:
        return self.scale * self.ln.project(d / self.scale)

    def hold(self, edges: IntArray, *, flat: bool = True) -> None:
        """Hold ``edges`` from now on (new variables, same loop rows): flat (their angle
        set to 0), or where they are (``flat=False``: at the fold limit)."""
        held = ~self.L.free & (self.pattern.edges_faces[:, 1] >= 0)
        held[edges] = True
        if flat:
            self.rho[edges] = 0.0
        self._relink(held)

    def hold_flat(self, edges: IntArray, near: float) -> IntArray:
        """Hold ``edges`` flat and re-correct the state with them held; returns the
        creases held. The re-corrected state must keep every sign: a crease within
        ``near`` of 0 that the correction takes across 0 is held flat as well and the
        correction repeated (measured on the square tiling at scale 1: creases at 3e-7
        were corrected to -5e-9 once their neighbours were held, and, no longer having
        their sign, were never flagged by a later step). When the correction fails or
        still flips a sign, the state stays as it was, with ``edges`` set to 0 (they
        were within ``near`` of it), for the next step's checks."""
        before, held = self.rho.copy(), np.asarray(edges)
        for _ in range(8):
            self.hold(held)
            rho2, ok, *_ = self.correct(self.rho)
            if not ok:
                return held
            flips = self.wrong_signs(rho2, before)
            more = flips[np.abs(before[flips]) <= near]
            if not flips.size or not more.size:
                break
            held = np.union1d(held, more)
        if not flips.size:                  # the last correction's flips
            self.rho = rho2
        return held

    def release(self, edges: IntArray) -> None:
        """Make creases held at the fold limit variables again."""
        held = ~self.L.free & (self.pattern.edges_faces[:, 1] >= 0)
        held[edges] = False
        self.at_limit[edges] = False
        self._relink(held)

    def released_inward(self) -> IntArray:
        """Creases held at the fold limit that the drive, with them free again, would
        turn back inside their range (the active set's release test)."""
        if not self.at_limit.any():
            return np.zeros(0, dtype=np.int64)
        held = ~self.L.free & (self.pattern.edges_faces[:, 1] >= 0) & ~self.at_limit
        key = held.tobytes()
        if self._release is None or self._release[0] != key:
            self._release = (key, linkage(self.pattern, held=held))
        L = self._release[1]
        _, C, _ = L.evaluate(self.rho)
        if self.stiff.any():
            scale = np.where(self.stiff[L.free_edges], 1.0 / self.o.stiffness, 1.0)
            C = C.copy()
            C.data *= scale[C.indices]
        else:
            scale = np.ones(L.n_variables)
        ln = least_norm(C, tolerances=_STEP_TOLERANCES, mode=PATH_MODE)
        d = (self.target - self.rho)[L.free_edges]
        t = scale * ln.project(d / scale)
        cols = L.columns[np.flatnonzero(self.at_limit)]
        x = self.rho[np.flatnonzero(self.at_limit)]
        inward = np.sign(t[cols]) == -np.sign(x)
        return np.flatnonzero(self.at_limit)[inward]

    def _relink(self, held: BoolArray) -> None:
        self.L = linkage(self.pattern, held=held)
        self.scale = self._scale()
        self.held_at = len(self.objectives)
        self.ln = None
        self.last_tangent = None
        self.last_rank = None

    def wrong_signs(self, rho: FloatArray, before: FloatArray) -> IntArray:
        """Creases that had their assigned sign (or 0) in ``before`` and lost it."""
        ok_before = self.sign * before >= -self.o.sign_tol
        bad = (self.sign * rho < -self.o.sign_tol) & ok_before & self.L.free
        return np.flatnonzero(bad)

    def closest_what(self) -> str:
        """What a local minimum of the distance to the target says: flat is a rigid state
        of a developable sheet, so there this motion does not lead to it."""
        if not np.any(self.target[self.L.free_edges]):
            return ("the motion does not lead to the flat state (a rigid state of this "
                    "sheet)")
        return "the target is not a rigid state"

    def closest_or_stalled(self, t: FloatArray, d: FloatArray, how: str
                           ) -> tuple[FoldStatus, str]:
        """The end of a path that stopped making progress: CLOSEST only at a real
        local minimum of the distance to the target along the motion (the drive has
        almost no rigid component left, ``|t| <= closest_tol |d|`` in the step metric),
        else STALLED (the steps collapsed while the motion still leads nearer)."""
        ratio = float(np.linalg.norm(t / self.scale) / max(np.linalg.norm(d / self.scale),
                                                            1e-300))
        if ratio <= self.o.closest_tol:
            return FoldStatus.CLOSEST, (
                f"{self.closest_what()}: stopped at the closest reachable state "
                f"(a local minimum along the motion: the drive's rigid component is "
                f"{ratio:.2g} of it); {how}")
        return FoldStatus.STALLED, (
            f"stalled: {how}, although the motion still leads nearer the target (the "
            f"drive's rigid component is {ratio:.2g} of it): a singular or locked state")

    # ------------------------------------------------------------------ corrector
    def correct(self, rho: FloatArray) -> tuple[FloatArray, bool, int, int, float]:
        """Least-norm Newton onto the loop closures from ``rho``: chord iterations (the
        factor reused, the residual alone evaluated,
        :meth:`~rigidfold.linkage.Linkage.closure`) while they contract by 10 per
        iteration, else a refactorisation at the current point; below ``loop_tol`` a
        contraction by less than 2 is the rounding floor (success). Refactorising
        between 2 and 10 below ``loop_tol`` matters: polishing there by the chord alone
        stopped Origami Simulator's square twist (no rigid branch) at a residual of
        6e-12 with max |rho| = 7e-6, a "landing" the full Newton pulls back to flat.
        A nearly singular state is stepped by :class:`rigidfold.nearnull.
        NearNullLeastNorm` (on the row form of the factorisation).

        Returns the corrected angles, success, iterations, factorisations, residual."""
        o, L = self.o, self.L
        rho = rho.copy()
        g, C, res = L.evaluate(rho)       # (the same g and res as closure, bitwise)
        ln = self.factor(C)
        nfac, first, prev = 1, res, np.inf
        near: NearNullLeastNorm | None = None
        resolve, back = True, None
        for it in range(o.max_newton):
            if res <= o.newton_tol:
                return rho, True, it, nfac, res
            if not np.isfinite(res) or res > 10.0 * max(first, o.loop_tol):
                if back is None:
                    return rho, False, it, nfac, res      # diverging
                # the near-null step left the linear range (a direction too close to
                # singular to resolve from here): undo it, go on with the damped one
                rho, g, res, prev = back
                near, resolve, back = None, False, None
                continue
            if it > 0 and res > 0.1 * prev:
                if res <= o.loop_tol and res > 0.5 * prev:
                    return rho, True, it, nfac, res       # at the rounding floor
                wants_near = resolve and not self.near_unresolvable and (
                    near is not None or 0.5 * prev < res <= _NEAR_NULL_FLOOR_MAX)
                if wants_near:
                    # stuck above loop_tol: a nearly singular state, whose damped
                    # directions the normal equations cannot resolve (rigidfold.nearnull)
                    self.near_singular = True            # (on the row form from now)
                ln = self._factor_at(rho)                 # chord too slow: refactor
                nfac += 1
                if wants_near:
                    near = NearNullLeastNorm(ln)
                    if not near.complete:    # too many damped directions: stay
                        near, resolve = None, False     # damped, and do not search
                        self.near_unresolvable = True   # again on this path
                        self.near_singular = False      # (nor keep the row form)
            back = (rho.copy(), g, res, prev) if near is not None else None
            if near is not None:
                step = near.step(g)
            elif isinstance(ln, NormalEquations):
                step = ln.newton_step(g)
            else:
                step = ln.step(g)
            rho[L.free_edges] -= self.scale * step
            prev = res
            g, res = L.closure(rho)
        return rho, bool(res <= o.loop_tol), o.max_newton, nfac, res

    def _factor_at(self, rho: FloatArray) -> LeastNorm | NormalEquations:
        """:meth:`factor` of the Jacobian at ``rho``."""
        _, C, _ = self.L.evaluate(rho)
        return self.factor(C)

    # ------------------------------------------------------------------ keyframes
    def record(self, rho: FloatArray, res: float, info: dict[str, Any]) -> None:
        if self.o.record_coords:
            cached = self.checked
            if cached is not None and np.array_equal(cached[0], rho):
                X, err = cached[1], cached[2]
            else:
                X, _ = _place(self.pattern, self.tree, rho - self.reference,
                          spread=False)
                err = _isometry_error(self.pattern, X)
            self.coords.append(X)
            self.isos.append(err)
        else:
            self.isos.append(np.nan)
        self.frames.append(rho.copy())
        self.loops.append(res)
        self.fracs.append(self.fraction(rho))
        self.folds.append(self.fold_fraction(rho))
        if info:
            info.update(fraction=self.fracs[-1], loop_residual=res,
                        isometry_error=self.isos[-1], max_angle=float(np.abs(self.x).max(
                            initial=0.0)), seconds=time.perf_counter() - self.t0)
            self.log.append(info)
            if self.progress is not None:
                self.progress(dict(info))
        if self.stop_check is not None and self.stop_message is None:
            self.stop_message = self.stop_check(
                len(self.frames) - 1, self.frames[-1],
                self.coords[-1] if self.o.record_coords else None, self.fracs[-1])

    def check(self, rho: FloatArray) -> tuple[bool, float]:
        """Isometry of the rebuilt state (without recording it)."""
        if not self.o.record_coords:
            return True, np.nan
        X, _ = _place(self.pattern, self.tree, rho - self.reference,
                      spread=False)
        err = _isometry_error(self.pattern, X)
        self.checked = (rho.copy(), X, err)
        return err <= self.isometry_allowed, err

    # ------------------------------------------------------------------ flat start
    def leave_flat(self) -> None:
        """First step out of the flat state onto a branch the assignment allows.

        The flat state is a bifurcation: the first-order motions (``null J(0)``) form a
        linear space, the rigid motions out of it only a cone in it, cut out by one
        quadratic condition per vertex (:mod:`rigidfold.branches`). Start directions:
        the target drive projected on the first-order motions, the assignment's signs
        projected, and the projection alternated with clipping into the assignment's
        sign orthant. They are carried onto the second-order cone with every sign kept
        (:func:`rigidfold.branches.cone_direction`, creases against their sign held
        flat; not with stiff panels, which are not rigid), in that order until one
        succeeds (each costs a few factorisations). That cone direction and the raw
        start directions are tried by a Newton solve from a state folded by ``eps``
        along them (``start_angle``, then smaller). A landing counts when the corrector converges, the rebuilt coordinates
        are isometric, every crease keeps its sign, and it keeps the step's size (a
        direction off the cone is pulled back towards flat). Of the landings, the one
        whose motion points most towards the target is taken; creases its cone
        direction held flat stay held (event ``"held"``)."""
        self._leave_flat()

    def _leave_flat(self) -> None:
        o, L = self.o, self.L
        free = L.free_edges
        d = (self.target - self.rho)[free]
        _, C0, _ = L.evaluate(self.rho)
        self.factor(C0)
        s = self.sign[free]
        want = np.where(s != 0, s, np.sign(d))
        dmax = float(np.abs(d).max(initial=0.0))
        t_drive = self.project(d)
        u = t_drive.copy()
        for _ in range(30):                      # alternate: sign orthant, motions
            u = self.project(np.where(want * u < 0.0, 0.0, u))
        starts = [("the target drive", t_drive),
                  ("the assignment's signs", self.project(want * dmax)),
                  ("the target drive kept in the assignment's signs", u)]
        candidates: list[tuple[str, FloatArray, IntArray]] = []
        cones: dict[str, ConeDirection] = {}
        for name, t in starts:
            if float(np.abs(t).max(initial=0.0)) <= o.stationary_tol * max(dmax, 1e-300):
                continue
            if self.stiff.any():
                # stiff panels (a drawing read as is) are not rigid: the second-order
                # conditions of rigid panels do not apply (a cone branch there bends
                # the panels, measured on Origami Simulator's square twist: 0.57°)
                break
            if candidates:
                break             # one cone direction with every sign kept is enough:
                                  # the first is from the target drive, the nearest start
            cone = cone_direction(L, t, s, scale=self.scale)
            cones[name] = cone
            if cone.success:
                candidates.append((f"the second-order cone from {name}", cone.direction,
                                   cone.held))
        candidates += [(name, t, np.zeros(0, dtype=np.int64)) for name, t in starts]
        landings = []
        failures: dict[str, list[tuple[float, str]]] = {}
        worst_vertices: list[int] = []
        wrong_edges: list[int] = []
        saved = (self.L, self.scale, self.ln)
        n_tried = 0
        for i, (name, t, held) in enumerate(candidates):
            n_tried = i + 1
            tn = float(np.abs(t).max(initial=0.0))
            if tn <= o.stationary_tol * max(dmax, 1e-300):
                failures.setdefault(name, []).append((0.0, "no first-order motion"))
                continue
            if held.size:                        # the cone's flat creases stay flat
                self.L, self.scale, self.ln = saved
                self._relink(~self.L.free & (self.pattern.edges_faces[:, 1] >= 0)
                             | np.isin(np.arange(self.pattern.n_edges), held))
            eps = o.start_angle
            for attempt in range(6):
                trial = self.rho.copy()
                trial[free] += eps * t / tn
                trial[held] = 0.0
                rho, ok, it, nfac, res = self.correct(trial)
                wrong = np.flatnonzero((want * rho[free] < -1e-6 * eps) & (want != 0))
                kept = float(np.abs(rho[free]).max(initial=0.0)) >= 0.5 * eps
                iso_ok, iso = self.check(rho) if ok else (False, np.nan)
                if ok and iso_ok and not wrong.size and kept:
                    step = (rho - self.rho)[free]
                    score = float(step @ d) / max(float(np.linalg.norm(step) *
                                                        np.linalg.norm(d)), 1e-300)
                    landings.append((score, name, rho, eps, it, nfac, res, held))
                    break
                why = ("the corrector did not converge" if not ok else
                       f"isometry {iso:.2g}" if not iso_ok else
                       f"{wrong.size} crease(s) against their assignment" if wrong.size
                       else "pulled back towards flat (no branch along it)")
                failures.setdefault(name, []).append((eps, why))
                if name == "the target drive" and attempt == 0:
                    # where the second-order conditions fail most along this direction
                    Q, _ = L.loop_matrices(trial)
                    per = np.abs(Q - np.eye(3)).max(axis=(1, 2))
                    top = np.argsort(-per)[:5]
                    worst_vertices = [int(L.vertices[k]) for k in top if per[k] > 0]
                    wrong_edges = [int(e) for e in free[wrong]]
                self.rejected += 1
                eps *= 0.25
            if held.size:
                self.L, self.scale, self.ln = saved
        if landings:
            score, name, rho, eps, it, nfac, res, held = max(landings, key=lambda r: r[0])
            if held.size:
                self.hold(held)
            self.rho = rho
            self.record(rho, res, {"step": 1, "h": eps, "alpha": 1.0,
                                   "limited_by": "start", "newton": it,
                                   "factorisations": nfac})
            folded = free[np.abs(rho[free]) > 1e-3 * eps]
            self.event("branch", f"left the flat state (singular) with max |rho| = "
                       f"{eps:.3g} rad along {name} ({len(landings)} of "
                       f"{n_tried} candidate directions tried land on a branch; this one "
                       f"points most towards the target, cosine {score:.3f}); "
                       f"{folded.size} creases fold, all with their assigned sign", folded)
            if held.size:
                self.event("held", f"{held.size} crease(s) that this branch keeps flat (a "
                           "simple fold, or creases its signs forbid) are held flat from "
                           f"here on: {_edge_names(self.pattern, held)}", held)
            self.h = min(max(o.step, eps), o.max_step)
            return
        def summary(v: list[tuple[float, str]]) -> str:
            whys = list(dict.fromkeys(w for _, w in v))
            sizes = [e for e, _ in v if e > 0]
            at = (f" (from {max(sizes):.2g} down to {min(sizes):.2g} rad)" if len(sizes) > 1
                  else f" ({sizes[0]:.2g} rad)" if sizes else "")
            return " / ".join(whys) + at
        tried = "; ".join(f"{name}: {summary(v)}" for name, v in failures.items())
        second = "; ".join(f"from {name}: {c.message}" for name, c in cones.items()
                           if not c.success)
        forbid = list(dict.fromkeys(v for c in cones.values() for v in c.worst_vertices))
        where = ""
        if forbid:
            where += (f"; the second-order conditions (one quadratic per vertex) fail "
                      f"most at vertices {forbid[:5]}")
        if worst_vertices:
            where += f"; the loops fail most at vertices {worst_vertices}"
        if wrong_edges:
            where += f"; creases folded against their assignment e.g. " \
                     f"{_edge_names(self.pattern, wrong_edges)}"
        raise _Stop(FoldStatus.BLOCKED, "no branch out of the flat state keeps every "
                    f"crease's assigned sign: second-order analysis {second or 'found none'}"
                    f"; tried {tried}{where}", wrong_edges)

    def leave_singular(self) -> None:
        """First step out of a singular folded start with creases at the fold limit
        (tucks folded closed): along a direction on its second-order cone in which those
        creases open (:func:`rigidfold.branches.singular_cone_directions`), landed by a
        Newton solve from a state moved ``start_angle`` along it (then smaller), accepted
        with the same checks as every step (loops, isometry, signs, limit) and when the
        landing keeps the step's size; of the landings, the one whose direction points
        most towards the target. None landing: the path starts as it would have (and
        ends with its own reason)."""
        o, L = self.o, self.L
        free = L.free_edges
        x = self.rho[free]
        at = np.abs(x) >= o.fold_limit - o.sign_tol
        d = (self.target - self.rho)[free]
        dirs, msg = singular_cone_directions(L, self.rho, np.where(at, -np.sign(x), 0.0), d)
        landings = []
        for cos, a in dirs[:8]:
            eps = o.start_angle
            for _ in range(4):
                trial = self.rho.copy()
                trial[free] = np.clip(x + eps * a / float(np.abs(a).max()),
                                      -o.fold_limit, o.fold_limit)
                rho, ok, it, nfac, res = self.correct(trial)
                if ok and float(np.abs(rho[free]).max()) <= o.fold_limit \
                        and not self.wrong_signs(rho, self.rho).size \
                        and float(np.abs(rho - self.rho)[free].max()) >= 0.5 * eps \
                        and self.check(rho)[0]:
                    landings.append((cos, rho, eps, it, nfac, res))
                    break
                self.rejected += 1
                eps *= 0.25
        if not landings:
            self.event("branch", f"no landing out of the singular start state ({msg})")
            return
        cos, rho, eps, it, nfac, res = max(landings, key=lambda t: t[0])
        self.rho = rho
        self.record(rho, res, {"step": 1, "h": eps, "alpha": 1.0,
                               "limited_by": "start", "newton": it,
                               "factorisations": nfac})
        self.event("branch", f"left the singular start state ({msg}) with max |d rho| = "
                   f"{eps:.3g} rad along a second-order cone direction, cosine {cos:.3f} "
                   f"with the drive ({len(landings)} of {min(len(dirs), 8)} directions "
                   f"tried land)")

    # ------------------------------------------------------------------ main loop
    def run(self) -> tuple[FoldStatus, str]:
        o = self.o
        start_x = np.abs(self.x).max(initial=0.0)
        g, C, res = self.L.evaluate(self.rho)
        self.record(self.rho, res, {})
        if self.stop_message is not None:
            return FoldStatus.COLLISION, self.stop_message
        target_flat = not np.any(self.target[self.L.free_edges])
        if start_x <= o.snap_angle and not target_flat:
            if start_x > 0.0:
                self.rho[self.L.free_edges] = 0.0
            self.event("flat", "the start state is flat (singular: the Jacobian loses "
                       "its normal-rotation rank there)")
            self.leave_flat()
        elif self.singular_start:
            self.columns = False         # as leaving flat: the row form at the branch
            try:
                self.leave_singular()
            finally:
                self.columns = True
        released_at = -1
        for step in range(len(self.frames), o.max_steps + 1):
            if self.stop_message is not None:      # the caller's check (collisions)
                return FoldStatus.COLLISION, self.stop_message
            status = self.advance(step)
            if self.stop_message is not None:
                return FoldStatus.COLLISION, self.stop_message
            if status is not None and status[0] in (FoldStatus.CLOSEST,
                                                    FoldStatus.STALLED) \
                    and self.at_limit.any() and len(self.frames) > released_at:
                # stuck with creases held at the limit: free those the drive turns back
                # (once per stretch of accepted steps, so holding cannot chatter)
                back = self.released_inward()
                if back.size:
                    released_at = len(self.frames)
                    self.release(back)
                    self.event("limit", f"{back.size} crease(s) held at the fold limit "
                               "turn back inside it and are free again: "
                               f"{_edge_names(self.pattern, back)}", back)
                    continue
            if status is not None:
                if status[0] in (FoldStatus.CLOSEST, FoldStatus.STALLED) \
                        and self.at_limit.any():
                    edges = np.flatnonzero(self.at_limit)
                    return FoldStatus.FOLD_LIMIT, (
                        f"{edges.size} crease(s) held at the fold limit "
                        f"{np.degrees(o.fold_limit):.6g}° ({_edge_names(self.pattern, edges)})"
                        f" and the rest cannot go on: {status[1]}")
                return status
        return FoldStatus.STEP_LIMIT, f"stopped after {o.max_steps} steps (max_steps)"

    def advance(self, step: int) -> tuple[FoldStatus, str] | None:
        """One accepted step, or the end of the path."""
        o, pattern = self.o, self.pattern
        L = self.L
        free = L.free_edges
        x = self.rho[free]
        d = self.target[free] - x
        dmax = float(np.abs(d).max(initial=0.0))
        # reached means every crease free at the start, held ones included
        if float(np.abs((self.target - self.rho)[self.free0]).max(initial=0.0)) \
                <= o.target_tol:
            return FoldStatus.REACHED, "reached the target fold angles"
        if self.stop_at is not None:
            p = self.fold_fraction(self.rho)
            if (p - self.stop_at) * self.stop_dir >= -o.to_tol:
                return FoldStatus.REACHED, (
                    f"reached fold fraction {p:.6f} (asked {self.stop_at:g}: "
                    "1 - |rho - target| / |target| over the creases)")
        xmax = float(np.abs(x).max(initial=0.0))
        target_flat = not np.any(self.target[free])
        if target_flat and xmax <= o.snap_angle:
            flat = self.rho.copy()
            flat[free] = 0.0
            _, _, res = L.evaluate(flat)
            if res <= o.loop_tol:
                self.rho = flat
                self.record(flat, res, {"step": step, "h": xmax, "alpha": 1.0,
                                        "limited_by": "snap", "newton": 0,
                                        "factorisations": 0})
                self.event("flat", f"snapped onto the flat state from max |rho| = "
                           f"{xmax:.2g} rad (singular: rank drops there)")
                return FoldStatus.REACHED, "reached the flat state"
            defect = float(np.abs(L.defect).max(initial=0.0))
            return FoldStatus.CLOSEST, (
                f"stopped {xmax:.2g} rad from flat: the pattern is not developable "
                f"(largest angle defect {defect:.2g} rad, loop residual {res:.2g} at the "
                f"flat state > loop_tol {o.loop_tol:g}), so it has no flat state")
        fresh = self.ln is None
        if fresh:
            _, C, _ = L.evaluate(self.rho)
            self.factor(C)
        t = self.project(d)
        tmax = float(np.abs(t).max(initial=0.0))
        if not fresh and tmax <= 1e-2 * dmax:
            # a small projected drive from the factor the corrector left (the trial
            # point's, off the constraints, where a 1-dof sheet's null direction is a
            # small but non-zero singular value) is checked on THIS state's factor:
            # a regularised drawn Miura with near-square sectors otherwise saw a
            # vanishing drive and stopped "closest" at fold fraction 0.06 (0.999 so)
            _, C, _ = L.evaluate(self.rho)
            self.factor(C)
            t = self.project(d)
            tmax = float(np.abs(t).max(initial=0.0))
        if tmax <= o.stationary_tol * dmax:
            return FoldStatus.CLOSEST, (
                f"{self.closest_what()}: stopped at the closest reachable "
                f"state (locally), max |rho - target| = {dmax:.3g} rad, path fraction "
                f"{self.fraction(self.rho):.4f}")
        # rank changes (bifurcation indicator; small systems only, see FoldOptions)
        if o.monitor_rank and L.n_constraints * L.n_variables <= o.monitor_limit \
                and xmax > o.snap_angle:
            rank = _dof_from(L, self.rho, 1e-8, "svd", o.monitor_limit).rank
            if self.last_rank is not None and rank != self.last_rank:
                self.event("rank", f"the rank of the loop-closure Jacobian changed "
                           f"{self.last_rank} -> {rank}: a singular state or bifurcation "
                           "near here")
            self.last_rank = rank
        turned = (self.last_tangent is not None and self.last_tangent.shape == t.shape
                  and float(t @ self.last_tangent) < 0.0)
        if turned and not self.turning:
            self.event("turn", "the path direction turned by more than 90° between "
                       "two steps (a turning point or a branch crossing)")
        self.turning = turned
        self.last_tangent = t.copy()

        # step length: alpha * t with alpha <= 1 (no overshoot of a linear drive)
        s = self.sign[free]
        limits = {"target": 1.0, "trust": self.h / tmax,
                  "damping": o.damping * max(xmax, o.snap_angle) / tmax}
        with np.errstate(divide="ignore", invalid="ignore"):
            toward_zero = (s * x > 0) & (s * t < 0)
            if toward_zero.any():
                r = np.where(toward_zero, (s * x) / (-s * t), np.inf)
                k = int(np.argmin(r))
                limits[f"zero:{int(free[k])}"] = o.event_fraction * float(r[k])
            outward = (np.abs(x) > 0) & (np.sign(t) == np.sign(x))
            if outward.any():
                gap = o.fold_limit - np.abs(x)
                if (outward & (gap <= o.limit_tol)).any():
                    edges = free[outward & (gap <= o.limit_tol)]
                    rest = np.setdiff1d(free, edges)
                    if (~self.stiff[rest]).any():
                        # an inequality: hold them at the limit and go on with the rest
                        # (released when the drive turns them back, released_inward)
                        self.hold(edges, flat=False)
                        self.at_limit[edges] = True
                        self.event("limit", f"{edges.size} crease(s) reached the fold "
                                   f"limit {np.degrees(o.fold_limit):.6g}° and are held "
                                   f"there: {_edge_names(pattern, edges)}", edges)
                        return None
                    self.event("limit", f"{edges.size} crease(s) at the fold limit "
                               f"{np.degrees(o.fold_limit):.6g}°", edges)
                    return FoldStatus.FOLD_LIMIT, (
                        f"crease(s) {_edge_names(pattern, edges)} reached the fold limit "
                        f"{np.degrees(o.fold_limit):.6g}° (within {o.limit_tol:g} rad) "
                        f"at path fraction {self.fraction(self.rho):.4f}")
                r = np.where(outward, gap / np.abs(t), np.inf)
                k = int(np.argmin(r))
                limits[f"limit:{int(free[k])}"] = o.event_fraction * float(r[k])
        why = min(limits, key=limits.get)
        alpha = limits[why]
        last_reason = "corrector"
        f_old = self.objective(self.rho)
        secant = 0
        while True:
            trial = self.rho.copy()
            trial[free] += alpha * t
            rho, ok, it, nfac, res = self.correct(trial)
            wrong = self.wrong_signs(rho, self.rho) if ok else np.zeros(0, dtype=np.int64)
            over = np.flatnonzero(np.abs(rho[free]) > o.fold_limit) if ok else []
            descent = ok and self.objective(rho) <= f_old * (1.0 + 1e-12)
            iso_ok, iso = self.check(rho) if (ok and descent and not wrong.size
                                              and not len(over)) else (False, np.nan)
            if ok and iso_ok:
                if self.stop_at is not None and secant < 30:
                    # land on the requested fold fraction, not past it (secant on alpha)
                    gap1 = (self.fold_fraction(rho) - self.stop_at) * self.stop_dir
                    if gap1 > o.to_tol:
                        gap0 = (self.fold_fraction(self.rho) - self.stop_at) * self.stop_dir
                        alpha *= max(min(gap0 / (gap0 - gap1), 0.999), 1e-3)
                        secant += 1
                        continue
                break
            if ok and wrong.size:
                # creases that are flat now (e.g. left at exactly 0 by the solver) and
                # would leave on the wrong side stay flat: hold them, step again
                flat_now = wrong[np.abs(self.rho[wrong]) <= max(o.hold_rtol * xmax,
                                                                 o.sign_tol)]
                if flat_now.size == wrong.size:
                    held = self.hold_flat(flat_now, max(o.hold_rtol * xmax, o.sign_tol))
                    self.event("held", f"{held.size} flat crease(s) would fold "
                               "against their assignment and are held flat from here "
                               f"on: {_edge_names(pattern, held)}", held)
                    return None
            last_reason = ("sign" if wrong.size else "limit" if len(over) else
                           "overshoot" if ok and not descent else
                           "isometry" if ok else "corrector")
            if last_reason == "overshoot" and alpha * tmax < 1e3 * o.min_step:
                return self.closest_or_stalled(t, d, (
                    f"no step brings it nearer (down to {alpha * tmax:.2g} rad), max "
                    f"|rho - target| = {dmax:.3g} rad, fraction "
                    f"{self.fraction(self.rho):.4f}"))
            self.rejected += 1
            log.debug("step %d rejected (%s): step %.3g rad, loop residual %.3g, "
                      "isometry %.3g", step, last_reason, alpha * tmax, res, iso)
            self.h = max(min(self.h, alpha * tmax) * o.shrink, 0.0)
            alpha *= o.shrink
            if alpha * tmax < o.min_step:
                self.ln = None
                if last_reason == "sign":
                    edges = free[np.isin(free, wrong)] if wrong.size else []
                    return FoldStatus.BLOCKED, (
                        f"going on would flip crease(s) {_edge_names(pattern, wrong)} "
                        f"against their assignment, at path fraction "
                        f"{self.fraction(self.rho):.4f}")
                return FoldStatus.STALLED, (
                    f"the corrector failed ({last_reason}) at every step down to "
                    f"{o.min_step:g} rad at path fraction {self.fraction(self.rho):.4f}: a "
                    "singular state (a bifurcation or a locked configuration)")
        self.rho = rho
        self.objectives.append(self.objective(rho))
        info = {"step": step, "h": float(alpha * tmax), "alpha": float(alpha),
                "limited_by": why, "newton": it, "factorisations": nfac}
        w = o.progress_window
        if len(self.objectives) > w and not self.changed_recently(w):
            f0, f1 = self.objectives[-w - 1], self.objectives[-1]
            if f0 - f1 <= o.progress_rtol * f0:
                self.record(rho, res, info)
                return self.closest_or_stalled(t, d, (
                    f"no progress over the last {w} steps (distance to the target down "
                    f"by {(f0 - f1) / f0:.2g} of itself), max |rho - target| = "
                    f"{dmax:.3g} rad, path fraction {self.fraction(rho):.4f}"))
        w = o.creep_window
        if len(self.objectives) > w and not self.changed_recently(w):
            f0, f1 = self.objectives[-w - 1], self.objectives[-1]
            need = f1 * w / (f0 - f1) if f0 > f1 else np.inf    # steps at this rate
            if need > o.creep_factor * o.max_steps:
                self.record(rho, res, info)
                return self.closest_or_stalled(t, d, (
                    f"creeping: at the rate of the last {w} steps (steps of "
                    f"{alpha * tmax:.2g} rad) the target is about {need:.2g} steps away, "
                    f"max |rho - target| = {dmax:.3g} rad, fraction "
                    f"{self.fraction(rho):.4f}"))
        self.record(rho, res, info)
        if why in ("trust", "target", "damping") and nfac <= 1:
            self.h = min(self.h * o.grow, o.max_step)   # easy: the chord sufficed
        # creases that arrived at zero while the rest is folded are held flat
        x = rho[free]
        xmax = float(np.abs(x).max(initial=0.0))
        if xmax > o.snap_angle:
            s = self.sign[free]
            # creases that were folded at some accepted state (at the start, or on the
            # way: a design can leave a crease at exactly 0 that the motion folds and
            # brings back; the curly star on the saddle approached 0 geometrically, 0.9
            # of the way per step, and stalled at fraction 0.105 without this)
            was = self.was_folded[free]
            done = (s != 0) & (s * x <= o.hold_rtol * xmax) & was
            self.was_folded[free] |= s * x > o.hold_rtol * xmax
            if done.any():
                edges = self.hold_flat(free[done], o.hold_rtol * xmax)
                self.event("held", f"{edges.size} crease(s) became flat and are held flat "
                           f"from here on: {_edge_names(pattern, edges)}", edges)
        return None


#: Largest linkage (rows × variables) for which a start that got nowhere is retried from
#: its second-order cone (a dense SVD and forms over its first-order motions).
_SINGULAR_START_LIMIT = 250_000


def _singular_start_retry(integ: _Integrator, status: FoldStatus, flat_start: bool
                          ) -> tuple[_Integrator, FoldStatus, str] | None:
    """A folded start with creases at the fold limit that did not get off it (fraction
    below 1e-3, not reached): run again from the same start, leaving it along its
    second-order cone (:meth:`_Integrator.leave_singular`). The retry is kept when it got
    further; else the first run stands (None)."""
    o = integ.o
    x0 = integ.start[integ.free0]
    if flat_start or status in (FoldStatus.REACHED, FoldStatus.COLLISION) \
            or integ.fracs[-1] >= 1e-3 \
            or not (np.abs(x0) >= o.fold_limit - o.sign_tol).any():
        return None
    L0 = linkage(integ.pattern, held=integ.held0)
    if L0.n_constraints * L0.n_variables > _SINGULAR_START_LIMIT:
        return None
    again = _Integrator(integ.pattern, o, integ.start, integ.target, integ.progress)
    again.full, again.stop_at, again.stop_dir = integ.full, integ.stop_at, integ.stop_dir
    again.isometry_allowed = integ.isometry_allowed
    again.singular_start = True
    try:
        status2, message2 = again.run()
    except _Stop as stop:
        status2, message2 = stop.status, stop.message
        again.event(status2.name.lower(), message2, stop.edges)
    if again.fracs[-1] <= integ.fracs[-1]:
        return None
    return again, status2, message2


def _fold_fraction(rho: FloatArray, full: FloatArray, free: BoolArray) -> float:
    """``1 - |rho - full| / |full|`` over ``free`` (0 flat, 1 the full target; 1 when the
    full target is flat)."""
    n = float(np.linalg.norm(full[free]))
    if n == 0.0:
        return 1.0
    return float(1.0 - np.linalg.norm((rho - full)[free]) / n)


def _default_target(pattern: Pattern, o: FoldOptions, free: BoolArray) -> FloatArray:
    """The 100 % state: the pattern's own form when it is folded, else (a flat crease
    pattern) every M/V crease at the fold limit."""
    measured = assigned_fold_angles(pattern.fold_angles, pattern.edges_assignment)
    if float(np.abs(measured[free]).max(initial=0.0)) > o.snap_angle:
        return np.where(free, measured, 0.0)
    a = pattern.edges_assignment
    full = np.where(a == "V", o.fold_limit, np.where(a == "M", -o.fold_limit, 0.0))
    return np.where(free, full, 0.0)


def fold_path(pattern: Pattern, *, to: float | ArrayLike = 0.0,
              target: ArrayLike | None = None, start: str | ArrayLike | None = None,
              options: FoldOptions | None = None,
              progress: Callable[[dict[str, Any]], None] | None = None,
              stop: StopCheck | None = None) -> FoldPath:
    """Follow a continuous rigid folding motion towards target fold angles.

    Parameters
    ----------
    pattern : Pattern
        A triangulated disk: a flat crease pattern or a folded form. Its coordinates are
        the reference geometry (sector angles, and the positions the keyframes are
        rebuilt from).
    to : float or (E,) float
        A fraction of ``target`` (0: flat, 1: the full target) or absolute target fold
        angles (radians, valley > 0).
    target : (E,) float, optional
        The 100 % angles that ``to`` scales. Default: the pattern's own fold angles when
        it is folded (so ``to=0`` unfolds a folded form, ``to=0.5`` half-way, and
        ``start="flat", to=1`` folds it back up from its crease pattern); for a flat
        crease pattern, ``±fold_limit`` by the assignment (V +, M −, others 0), i.e.
        fold completely.
    start : None, "flat" or (E,) float
        The start state: the pattern's own (default), the flat state, or given fold
        angles (e.g. a FOLD file's ``edges_foldAngle`` on a flat crease pattern). Given
        angles must close every loop within ``options.start_tol`` (they are polished by
        the corrector).
    options : FoldOptions, optional
    progress : callable, optional
        Called with each step's log record (a dict).
    stop : callable, optional
        ``stop(k, fold_angles, coords, fraction)`` is called with every keyframe as it
        is recorded (``coords`` None without ``record_coords``); when it returns a
        message the path ends there with status COLLISION and that message.
        :func:`rigidfold.motion_collisions.fold_with_collisions` checks each new stretch
        of the path for contact this way, so the motion is not followed past its first
        collision.

    Returns
    -------
    FoldPath
        Keyframes, residuals, status, message and events. Not reaching the target is a
        status, not an exception.

    Raises
    ------
    InputError
        Not a disk, no faces, a degenerate face, badly shaped or non-finite angles, a
        target beyond the fold limit or against its crease's assignment, or start angles
        whose loops do not close (with the worst vertex and its residual).

    Notes
    -----
    Predictor: the drive ``d = target - rho`` (free creases) projected on the null space
    of the loop-closure Jacobian, ``t = (I - C⁺ C) d``, through the least-norm
    factorisation of :mod:`rigidfold.linalg`. The step is ``alpha t`` with ``alpha`` the
    smallest of: 1 (a linear drive would just reach the target); the trust radius
    ``h / max|t|``; the damping ``damping * max|rho| / max|t|`` (near the singular flat
    state the steps shrink with the angles: a geometric approach); ``event_fraction`` of
    the way to the first zero crossing of an assigned crease or to the fold limit.
    Corrector: least-norm Newton (``rho <- rho - C⁺ r``, the minimum change of angles)
    to a loop residual below ``newton_tol``. A step is rejected and retried with half the
    length when the corrector fails, a crease flips against its assignment, a crease
    passes the fold limit, or the rebuilt coordinates miss an edge length by more than
    ``isometry_tol``; the trust radius grows after easy steps. The end: the target is
    reached; towards flat, ``max|rho| < snap_angle`` snaps to exactly 0 (exact for a
    developable pattern; the flat state's loop residual is its angle defect); the
    projected drive vanishes (CLOSEST: the target is not a rigid state); a crease at the
    fold limit; no admissible step (BLOCKED, STALLED). The fraction is monotone because
    ``|rho - target|²`` decreases along the projected drive.

    Leaving the flat state: see the module notes (branch selection). A crease that
    reaches zero on the way (while others are still folded) is held flat from then on
    (event ``"held"``).
    """
    o = options or FoldOptions()
    _check_foldable(pattern)
    held0 = _held_mask(pattern, o.held)
    inner = pattern.edges_faces[:, 1] >= 0
    free = inner & ~held0
    measured = assigned_fold_angles(pattern.fold_angles, pattern.edges_assignment)
    if start is None:
        rho0 = measured
    elif isinstance(start, str):
        if start != "flat":
            raise InputError(f"start must be None, 'flat' or fold angles, got {start!r}")
        rho0 = np.where(free, 0.0, measured)
    else:
        rho0 = _angles(pattern, start, "start")
    rho0 = np.where(inner, rho0, 0.0)
    big = np.flatnonzero(np.abs(rho0) > o.fold_limit + 1e-12)
    if big.size:
        raise InputError(f"start fold angle of edge {big[0]} is "
                         f"{np.degrees(rho0[big[0]]):.6g}°, beyond the fold limit "
                         f"{np.degrees(o.fold_limit):.6g}°")
    flat_start = float(np.abs(rho0[free]).max(initial=0.0)) <= o.snap_angle
    if target is None:
        full = _default_target(pattern, o, free)
    else:
        full = np.where(free, _angles(pattern, target, "target"), 0.0)
    stop_at = None
    full = np.where(free, full, 0.0)
    if np.ndim(to) == 0:
        frac = float(to)
        if not (np.isfinite(frac) and 0.0 <= frac <= 1.0):
            raise InputError(f"to must be a fold fraction in [0, 1] or fold angles, got "
                             f"{to}")
        # progress along the motion: towards the full target when asked for more than
        # the start has, towards flat when less; stop where the fold fraction is `to`
        p_start = _fold_fraction(rho0, full, free)
        if frac >= 1.0 or frac > p_start:
            goal = full
        else:
            goal = np.zeros_like(full)
        if 0.0 < frac < 1.0:
            stop_at = frac
    else:
        goal = np.where(free, _angles(pattern, to, "to"), 0.0)
        full = goal
    goal = np.where(free, goal, rho0)
    over = np.flatnonzero(free & (np.abs(goal) > o.fold_limit + 1e-12))
    if over.size:
        raise InputError(f"target fold angle of edge {over[0]} is "
                         f"{np.degrees(goal[over[0]]):.6g}°, beyond the fold limit "
                         f"{np.degrees(o.fold_limit):.6g}°")
    a = pattern.edges_assignment
    against = np.flatnonzero(free & (((a == "V") & (goal < 0)) | ((a == "M") & (goal > 0))))
    if against.size:
        e = int(against[0])
        raise InputError(f"target fold angle of edge {e} ({a[e]}) is "
                         f"{np.degrees(goal[e]):.6g}°, against its assignment "
                         f"({against.size} such edges)")

    integ = _Integrator(pattern, o, rho0, goal, progress, stop)
    integ.full = full
    if stop_at is not None:
        integ.stop_at = stop_at
        integ.stop_dir = 1.0 if np.any(goal[free]) else -1.0
    L = integ.L
    if L.n_constraints:
        Q, _ = L.loop_matrices(rho0)
        per_vertex = np.abs(Q - np.eye(3)).max(axis=(1, 2))
        worst = int(np.argmax(per_vertex))
        if per_vertex[worst] > o.start_tol:
            what = "the flat state" if flat_start else "the start state's fold angles"
            raise InputError(
                f"inconsistent fold angles: {what} leave the loop around vertex "
                f"{int(L.vertices[worst])} open: "
                f"|Q - I| = {per_vertex[worst]:.3g} > start_tol {o.start_tol:g} (angle "
                f"defect there {L.defect[worst]:.3g} rad); {np.count_nonzero(per_vertex > o.start_tol)} "
                "vertices fail — not a rigid state of this pattern")
        if per_vertex[worst] > o.loop_tol:
            rho1, ok, *_ , res = integ.correct(rho0)
            if not ok:
                raise InputError(f"the start fold angles could not be corrected onto the "
                                 f"loop closures (residual {res:.3g} after the corrector)")
            integ.rho = rho1
            integ.start = rho1.copy()
    if o.record_coords:
        # a start state solved to finite precision (a design's loops close to ~1e-11) is
        # rebuilt no better than that: the isometry allowed is the tolerance or a few
        # times the start state's own rebuild error, whichever is larger
        _, start_iso = integ.check(integ.rho)
        integ.isometry_allowed = max(o.isometry_tol, 4.0 * start_iso)
    with np.errstate(over="ignore"), single_threaded_numpy_blas():
        try:
            status, message = integ.run()
        except _Stop as stop:
            status, message = stop.status, stop.message
            integ.event(status.name.lower(), message, stop.edges)
        retry = _singular_start_retry(integ, status, flat_start)
        if retry is not None:
            integ, status, message = retry
    if status in (FoldStatus.STALLED, FoldStatus.BLOCKED) and not any(
            e.kind == status.name.lower() for e in integ.events):
        integ.event(status.name.lower(), message)

    dof = None
    frames = np.array(integ.frames)
    if o.compute_dof and frames.shape[0]:
        mags = np.abs(frames[:, L.free_edges]).max(axis=1, initial=0.0)
        folded = np.flatnonzero(mags > o.snap_angle)
        if folded.size:
            fr = np.array(integ.fracs)[folded]
            k = int(folded[np.argmin(np.abs(fr - 0.5))])
            dof = _dof_from(linkage(pattern, held=held0), frames[k], 1e-8, "auto",
                            250_000)
    coords = np.array(integ.coords) if o.record_coords else None
    return FoldPath(pattern=pattern, fold_angles=frames, coords=coords,
                    fraction=np.array(integ.fracs), loop_residual=np.array(integ.loops),
                    isometry_error=np.array(integ.isos), target=goal, status=status,
                    message=message, nit=len(integ.frames) - 1, rejected=integ.rejected,
                    events=tuple(integ.events), held=~integ.L.free & inner, dof=dof,
                    log=tuple(integ.log), full=np.array(full),
                    fold_fractions=np.array(integ.folds),
                    requested=float(to) if np.ndim(to) == 0 else None)
