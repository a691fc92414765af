"""Rigid folding with global collision detection, and its outputs (METHOD.md §5).

:func:`fold_with_collisions` follows a rigid folding motion (:func:`rigidfold.motion.
fold_path`) and checks every state on it for contact between facets
(:func:`rigidfold.intersect.find_intersections`, vertex-adjacent pairs included). A
collision ends the fold: the path is cut at the last clean state before the first contact,
which is located by bisection, and reported as a value (:class:`FoldReport`, status
``COLLISION``), not an exception.

:func:`write_fold_outputs` writes what ``rigidfold fold`` promises (``path.fold``,
``fold.json``, ``unfold.gif`` and ``unfold.mp4`` when ffmpeg exists), all atomically;
the command itself is :mod:`rigidfold.cli.folding`.

Decisions
---------
- **What collides**: ``ContactKind.PENETRATING`` and ``ContactKind.FOLDED_THROUGH``
  (``Contacts.collides``). ``TOUCHING`` and ``COPLANAR_OVERLAP`` (stacked layers) are not
  collisions in the zero-thickness model; they are counted per keyframe apart.
- **No tunnelling**: between consecutive keyframes whose fold angles differ by more than
  ``max_check_step`` (default 5°) in any crease, intermediate states are checked too.
  Intermediate states are the interpolation of the fold angles (cubic in their chord
  length through the two keyframes before the gap, else linear), pulled back onto
  the loop closures by a few least-norm Newton steps (the path corrector's factorisation
  of the loop Jacobian, the same minimum-change correction), then rebuilt as
  :func:`rigidfold.linkage.fold_coords` does (on one face tree per path). A state whose polish fails is still
  checked (its isometry error is at most the chord error of a ≤ 5° step) but never kept
  as a keyframe.
- **Bisection** between the last clean and the first colliding state, in the
  interpolation parameter, for at most ``bisect_steps`` (20) halvings or until the bracket
  is narrower than ``bisect_tol`` (1e-4) in path fraction. Fractions of intermediate
  states are interpolated linearly between their keyframes' fractions.
- **The cut path** keeps the clean keyframes and ends with the clean end of the final
  bracket (appended when it passed the polish and isometry check). ``first_collision``
  reports the colliding end of the bracket (``fraction``) and the bracket itself.
- **DOF** is rigidfold.linkage's rank count at a folded keyframe of the kept path (the flat
  state is singular); recomputed on the kept part when the original choice lies beyond
  the cut.
- **Thickness** > 0 (offset panels) is not supported yet: an :class:`InputError`.

>>> import numpy as np
>>> from rigidfold.pattern import Pattern
>>> sq = Pattern.from_faces([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]],
...                         [[0, 1, 4], [0, 4, 5], [1, 2, 3], [1, 3, 4]],
...                         assignment={(1, 4): "V", (0, 4): "J", (1, 3): "J"})
>>> rep = fold_with_collisions(sq, to=np.where(sq.edges_assignment == "V", 3.0, 0.0))
>>> rep.status.name, rep.first_collision is None
('REACHED', True)
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import linkage, motion
from .motion import FoldStatus
from .errors import InputError
from .clearance import Clashes, panel_hinges, thick_clashes
from .intersect import ContactChecker, ContactKind, Contacts, find_intersections
from .linalg import NormalEquations
from .pattern import Pattern

__all__ = ["CollisionOptions", "FoldReport", "fold_with_collisions",
           "write_fold_outputs"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class CollisionOptions:
    """Tolerances of the collision search (radians, path fraction).

    Attributes
    ----------
    max_check_step : float
        Largest ``max |Δρ|`` between two checked states (default 5°).
    bisect_steps : int
        Most halvings of the bracket around the first contact.
    bisect_tol : float
        Stop bisecting once the bracket is narrower than this in path fraction.
    polish_tol : float
        Loop residual ``max |Q - I|`` an interpolated state is polished to.
    polish_iterations : int
        Newton steps of that polish.
    isometry_tol : float
        Largest relative edge-length error of a state kept as a keyframe.
    eps : float
        Relative tolerance of :func:`rigidfold.intersect.find_intersections`.
    """

    max_check_step: float = math.radians(5.0)
    bisect_steps: int = 20
    bisect_tol: float = 1e-4
    polish_tol: float = 1e-12
    polish_iterations: int = 8
    isometry_tol: float = 1e-9
    eps: float = 1e-9

    def __post_init__(self) -> None:
        if not (self.max_check_step > 0 and self.bisect_steps >= 1 and self.bisect_tol > 0):
            raise InputError("need max_check_step > 0, bisect_steps >= 1 and bisect_tol > 0, "
                             f"got {self.max_check_step}, {self.bisect_steps}, "
                             f"{self.bisect_tol}")


@dataclass(frozen=True, eq=False)
class FoldReport:
    """A rigid folding motion checked for collisions.

    Attributes
    ----------
    path : FoldPath
        The motion, cut at the last clean state when a collision was found.
    status : FoldStatus
    message : str
    first_collision : dict or None
        ``faces`` (list of [f, g] pairs, colliding at the first contact), ``kind``
        (contact kind names), ``fraction`` (path fraction of the first colliding state
        found), ``bracket`` ([clean, colliding] fractions), ``keyframe`` (index of the
        last clean keyframe of the kept path before the contact), ``fold_angles_deg`` (the
        colliding state, (E,)), ``position`` (centroid of the first pair's six vertices
        there, the pattern's unit).
    touching, coplanar : (K,) int
        ``TOUCHING`` and ``COPLANAR_OVERLAP`` pair counts per kept keyframe.
    checks : int
        States checked (keyframes, intermediate and bisection states).
    dof : int or None
        Degrees of freedom at a folded keyframe of the kept path: the crease motions
        with rigid panels (J/F edges held; 1 for a Miura sheet). None when no keyframe
        is folded.
    dof_flat_first_order : int or None
        The flat state's first-order count (``n - rank`` of the loop Jacobian at
        rho = 0, where the normal-rotation rows vanish): larger than ``dof`` (a
        bifurcation), reported apart; None when the path does not start flat.
    """

    path: motion.FoldPath
    status: FoldStatus
    message: str
    first_collision: dict[str, Any] | None
    touching: IntArray
    coplanar: IntArray
    checks: int
    dof: int | None
    dof_flat_first_order: int | None = None

    def __post_init__(self) -> None:
        for name in ("touching", "coplanar"):
            a = np.array(getattr(self, name), dtype=np.int64)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def success(self) -> bool:
        """No collision and the path got where it was asked to, as ``rigidfold fold``
        judges it (:func:`rigidfold.bending.got_there`: its exit 0)."""
        from .bending import got_there

        return self.first_collision is None and self.status is not FoldStatus.COLLISION \
            and got_there(self.path)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary: the path's (``steps``, ``max_isometry_error``, …) plus
        ``dof``, ``first_collision``, contact counts and the outcome."""
        out = self.path.to_json()
        fc = None
        if self.first_collision is not None:
            fc = {k: v for k, v in self.first_collision.items() if k != "fold_angles_deg"}
        out.update({"status": self.status.value, "success": self.success,
                    "message": self.message, "dof": self.dof,
                    "dof_flat_first_order": self.dof_flat_first_order,
                    "first_collision": fc,
                    "path_status": self.path.status.value, "checks": self.checks,
                    "touching": self.touching.tolist(), "coplanar": self.coplanar.tolist()})
        return out


# ============================================================================ helpers
def _contacts(pattern: Pattern, X: FloatArray, eps: float) -> Contacts:
    """One state's contacts from scratch (the reference the path's checker equals)."""
    return find_intersections(pattern.with_coords(X), eps=eps, include_adjacent=True)


def _contact_checker(pattern: Pattern, eps: float):
    """The contacts of the states of one path: ``X -> Contacts``, equal to
    :func:`_contacts` state by state (:class:`rigidfold.intersect.ContactChecker`: the
    topology once, not once per state)."""
    return ContactChecker(pattern, eps=eps, include_adjacent=True)


@dataclass(frozen=True)
class _Check:
    """One state's contacts (zero thickness) and, for a thick sheet, its panel clashes."""

    contacts: Contacts
    thick: Clashes | None

    @property
    def collides(self) -> bool:
        return self.contacts.collides or (self.thick is not None and self.thick.collides)


def _isometry(pattern: Pattern, X: FloatArray) -> float:
    ev = pattern.edges_vertices
    L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
    L0 = pattern.edge_lengths
    return float(np.max(np.abs(L - L0) / L0)) if L0.size else 0.0


class _States:
    """What the intermediate states of one path share: the face tree their coordinates
    are rebuilt on (the path's own: central root face, the pattern as reference), and
    the linkages by set of moving creases (one per distinct set, not one per gap)."""

    def __init__(self, pattern: Pattern) -> None:
        self.pattern = pattern
        self.tree = linkage._face_tree(pattern, None)
        self._linkages: dict[bytes, linkage.Linkage] = {}
        #: the last factorisation by linkage: its symbolic analysis is reused (the same
        #: sparsity pattern; the ordering is deterministic, so the factors are the same)
        self.factorisations: dict[bytes, Any] = {}

    def linkage_of(self, moving: NDArray[np.bool_]) -> linkage.Linkage:
        key = moving.tobytes()
        if key not in self._linkages:
            self._linkages[key] = linkage.linkage(self.pattern, held=~moving)
        return self._linkages[key]

    def coords(self, rho: FloatArray) -> FloatArray:
        """:func:`rigidfold.linkage.fold_coords` on the cached tree."""
        X, _ = linkage._place(self.pattern, self.tree, rho - self.pattern.fold_angles,
                              spread=False)      # the isometry check measures edges
        return X


class _Interpolator:
    """States between two keyframes: the fold angles interpolated (through the keyframes
    before too, when given), polished onto the loops.

    ``before`` holds up to two keyframes preceding ``rho_a`` (oldest first). The start
    of a polish is then the Lagrange polynomial through them and both ends, in the
    chord length of the fold angles, on the creases that move between the ends; linear
    without them. A crease whose polynomial value takes a sign that neither end has
    starts linear; and the linear start is kept when its loop residual is lower (a
    kink at an event: a crease reaching its limit, the snap to flat).
    """

    def __init__(self, pattern: Pattern, rho_a: FloatArray, rho_b: FloatArray,
                 frac_a: float, frac_b: float, o: CollisionOptions,
                 states: _States | None = None,
                 before: tuple[FloatArray, ...] = ()) -> None:
        self.pattern, self.a, self.b, self.fa, self.fb, self.o = (
            pattern, rho_a, rho_b, frac_a, frac_b, o)
        self.states = states or _States(pattern)
        moving = (pattern.edges_faces[:, 1] >= 0) & (rho_a != rho_b)
        self._moving = moving
        nodes = [np.asarray(r, dtype=float) for r in tuple(before)[-2:]] + [rho_a, rho_b]
        s = np.concatenate([[0.0], np.cumsum([np.linalg.norm(nodes[i + 1] - nodes[i])
                                              for i in range(len(nodes) - 1)])])
        # a repeated node (a keyframe that did not move) has no chord parameter
        keep = np.concatenate([np.diff(s) > 0, [True]])
        keep[-2] = True
        self._nodes = [n for n, k in zip(nodes, keep) if k][-4:]
        self._s = s[keep][-4:]
        self.L = self.states.linkage_of(moving) if moving.any() else None
        self._key = moving.tobytes()
        # states by parameter: the cut and the collision record reuse the bisection's
        self._memo: dict[float, tuple[FloatArray, FloatArray, float, float]] = {}

    def fraction(self, t: float) -> float:
        return self.fa + t * (self.fb - self.fa)

    def state(self, t: float) -> tuple[FloatArray, FloatArray, float, float]:
        """Fold angles, coordinates, loop residual and isometry error at parameter t."""
        t = float(t)
        if t not in self._memo:
            self._memo[t] = self._state(t)
        return self._memo[t]

    def _start(self, t: float) -> FloatArray:
        """The polynomial start at parameter t (module notes); linear with no history."""
        lin = (1.0 - t) * self.a + t * self.b
        nodes, s = self._nodes, self._s
        if len(nodes) < 3 or s[-1] == s[-2]:
            return lin
        x = s[-2] + t * (s[-1] - s[-2])
        poly = np.zeros_like(lin)
        for i, ni in enumerate(nodes):
            w = 1.0
            for j in range(len(nodes)):
                if j != i:
                    w *= (x - s[j]) / (s[i] - s[j])
            poly += w * ni
        # only the creases moving in this gap; no sign the ends do not have
        a, b = self.a, self.b
        flips = (((a >= 0) & (b >= 0) & (poly < 0)) | ((a <= 0) & (b <= 0) & (poly > 0)))
        return np.where(self._moving & ~flips, poly, lin)

    def _state(self, t: float) -> tuple[FloatArray, FloatArray, float, float]:
        rho = (1.0 - t) * self.a + t * self.b
        res = 0.0
        if self.L is not None and self.L.n_constraints:
            # least-norm Newton (the path's factorisation, motion._least_norm_for, one
            # per iteration: it replaced LSQR from zero, 5 s of a 6 s check of a 1k-face
            # Miura path); a step that does not lower the residual is refused (a
            # diverging polish near a singular state once produced a "fold-through" at
            # -1212°, a collision that no state of the path has)
            # The Jacobian only where a step follows: a trial is judged by its residual
            # (Linkage.closure: the same quaternion chain as Linkage.evaluate, so the
            # same g and residual to the bit; tests/test_intersect_checker.py)
            # Chord iterations: the Jacobian is factored at the interpolated start and
            # kept while each step at least quarters the residual (from a <= 5 deg
            # interpolation that is the common case: 10k-face Miura, 3.3 factorisations
            # per state with a fresh one every step); a step that contracts less is
            # followed by a fresh factorisation (a Newton step), and a fresh Newton step
            # that does not lower the residual ends the polish. At most
            # polish_iterations factorisations, 3 x as many steps.
            g, res = self.L.closure(rho)
            if len(self._nodes) >= 3:
                cand = self._start(t)
                g2, res2 = self.L.closure(cand)
                if res2 < res:
                    rho, g, res = cand, g2, res2
            prev = self.states.factorisations.get(self._key)
            ln, fresh, factored = None, False, 0
            for _ in range(3 * self.o.polish_iterations):
                if res <= self.o.polish_tol or not np.isfinite(res):
                    break
                if ln is None:
                    if factored == self.o.polish_iterations:
                        break
                    _, C, _ = self.L.evaluate(rho)
                    ln = prev = motion._least_norm_for(C, prev)
                    fresh, factored = True, factored + 1
                dx = ln.newton_step(g) if isinstance(ln, NormalEquations) else ln.step(g)
                trial = rho.copy()
                trial[self.L.free_edges] -= dx
                g2, res2 = self.L.closure(trial)
                if not res2 < res:
                    if fresh:
                        break
                    ln = None               # a stale chord: refactor here, try again
                    continue
                if res2 > 0.25 * res:
                    ln = None               # slow: the next step is a Newton step
                rho, g, res, fresh = trial, g2, res2, False
            if prev is not None:
                self.states.factorisations[self._key] = prev
        X = self.states.coords(rho)
        return rho, X, float(res), _isometry(self.pattern, X)


def _pair_position(pattern: Pattern, X: FloatArray, pair: ArrayLike) -> list[float]:
    return X[pattern.faces_vertices[np.asarray(pair)].ravel()].mean(axis=0).tolist()


# ============================================================================ entry
def fold_with_collisions(pattern: Pattern, *, to: float | ArrayLike = 0.0,
                         target: ArrayLike | None = None,
                         start: str | ArrayLike | None = None, thickness: float = 0.0,
                         options: motion.FoldOptions | None = None,
                         collision_options: CollisionOptions | None = None) -> FoldReport:
    """Fold rigidly towards a target and stop at the first global collision.

    Parameters
    ----------
    pattern : Pattern
        A triangulated disk (flat crease pattern or folded form), as for
        :func:`rigidfold.motion.fold_path`.
    to, target, start, options
        Passed to :func:`rigidfold.motion.fold_path` (``to=0``: flat; radians).
    thickness : float
        Sheet thickness in the pattern's unit. 0: zero-thickness facets (penetration
        only). > 0: panels are offset slabs of that thickness and two facets that come
        closer than it clash too (:func:`rigidfold.clearance.thick_clashes`: facets that
        share a vertex are measured after insetting that corner; facets that share an
        edge are left to their fold angle).
    collision_options : CollisionOptions, optional

    Returns
    -------
    FoldReport
        The (possibly cut) path, outcome, first collision, contact counts, DOF.

    Raises
    ------
    InputError
        As :func:`~rigidfold.motion.fold_path`; a negative or non-finite thickness.

    Notes
    -----
    Every keyframe is checked; gaps above ``max_check_step`` are subdivided; the first
    clean → colliding transition is bisected (module notes).
    """
    if not (isinstance(thickness, (int, float)) and math.isfinite(thickness)
            and thickness >= 0.0):
        raise InputError(f"thickness must be a non-negative number, got {thickness!r}")
    o = collision_options or CollisionOptions()

    contacts = _contact_checker(pattern, o.eps)
    # the panels (held edges join faces rigidly) and where creases hinge them: a corner
    # pair at a hinge is the crease's fold angle, not a clash (clearance.thick_clashes)
    panels, hinges = panel_hinges(pattern.faces_vertices, pattern.edges_vertices,
                                  pattern.edges_faces, pattern.edges_assignment,
                                  (options or motion.FoldOptions()).held) \
        if thickness > 0.0 else (None, None)

    def check(X: FloatArray) -> _Check:
        return _Check(contacts(X),
                      thick_clashes(X, pattern.faces_vertices, thickness, panels=panels,
                                    hinges=hinges)
                      if thickness > 0.0 else None)
    if options is not None and not options.record_coords:
        raise InputError("options.record_coords must be True: collisions are checked on "
                         "the keyframes' coordinates")
    # each new stretch of the path is checked as fold_path records it, and the path
    # ends at the first collision (Origami Simulator's waterbomb: collision at keyframe
    # 13; the path used to be followed on for ~1500 more steps, 85 s, then cut)
    checker = _Checker(pattern, o, check)
    path = motion.fold_path(pattern, to=to, target=target, start=start, options=options,
                            stop=checker)
    report = checker.report(path, options)
    return dataclasses.replace(report, dof_flat_first_order=_dof_flat(path, options))


def _dof_flat(path: motion.FoldPath, options: motion.FoldOptions | None) -> int | None:
    """First-order DOF of the flat state when the path starts there (else None, and
    None when ``options.compute_dof`` is off, as for the path's own DOF)."""
    o = options or motion.FoldOptions()
    if not o.compute_dof or path.n_keyframes == 0 or path.pattern.n_faces == 0:
        return None
    L = linkage.linkage(path.pattern, held=o.held)
    rho0 = path.fold_angles[0]
    if np.abs(rho0[L.free_edges]).max(initial=0.0) != 0.0:
        return None
    return linkage.degrees_of_freedom(path.pattern, np.zeros_like(rho0), held=o.held).dof


class _Checker:
    """The collision check of a path, one stretch at a time: ``fold_path``'s ``stop``
    check (called with every keyframe as it is recorded), then :meth:`report`.

    Every keyframe is checked; a gap above ``max_check_step`` between two keyframes is
    subdivided; the first clean → colliding transition is bisected (module notes)."""

    def __init__(self, pattern: Pattern, o: "CollisionOptions", check) -> None:
        self.pattern, self.o, self.check = pattern, o, check
        self.states = _States(pattern)
        self.touching: list[int] = []
        self.coplanar: list[int] = []
        self.checks = 0
        self.rho: list[FloatArray] = []
        self.frac: list[float] = []
        self.X0: FloatArray | None = None
        self.found: tuple | None = None     # where the first collision is (see __call__)

    def tally(self, c: _Check) -> None:
        self.touching.append(int((c.contacts.kind == ContactKind.TOUCHING).sum()))
        self.coplanar.append(int((c.contacts.kind == ContactKind.COPLANAR_OVERLAP).sum()))

    def __call__(self, k: int, rho: FloatArray, X: FloatArray | None, frac: float
                 ) -> str | None:
        """Check keyframe ``k`` and the stretch from keyframe ``k - 1``; a message when
        they collide (the path stops there)."""
        o = self.o
        self.rho.append(np.array(rho))
        self.frac.append(float(frac))
        if k == 0:
            self.X0 = X
            c0 = self.check(X)
            self.checks += 1
            self.tally(c0)
            if c0.collides:
                self.found = ("start", c0)
                return "the start state already collides"
            return None
        rho_a, rho_b = self.rho[k - 1], self.rho[k]
        gap = float(np.abs(rho_b - rho_a).max(initial=0.0))
        n_sub = max(1, int(math.ceil(gap / o.max_check_step)))
        interp = _Interpolator(self.pattern, rho_a, rho_b, self.frac[k - 1], self.frac[k],
                               o, self.states, before=tuple(self.rho[max(k - 3, 0):k - 1]))
        t_clean = 0.0
        for j in range(1, n_sub + 1):
            t = j / n_sub
            if j == n_sub:
                Xt = X
            else:
                _, Xt, _, _ = interp.state(t)
            c = self.check(Xt)
            self.checks += 1
            if not c.collides:
                t_clean = t
                continue
            lo, hi, c_hi, X_hi = t_clean, t, c, Xt
            for _ in range(o.bisect_steps):
                if abs(interp.fraction(hi) - interp.fraction(lo)) < o.bisect_tol:
                    break
                mid = 0.5 * (lo + hi)
                _, Xm, _, _ = interp.state(mid)
                cm = self.check(Xm)
                self.checks += 1
                if cm.collides:
                    hi, c_hi, X_hi = mid, cm, Xm
                else:
                    lo = mid
            self.found = ("stretch", k - 1, interp, lo, hi, c_hi, X_hi)
            return (f"collision between keyframes {k - 1} and {k} (fraction "
                    f"{interp.fraction(hi):.4f})")
        self.tally(c)
        return None

    def report(self, path: motion.FoldPath, options: motion.FoldOptions | None
               ) -> FoldReport:
        """The :class:`FoldReport` of the checked path (cut before its first collision)."""
        pattern, o = self.pattern, self.o
        touching, coplanar = self.touching, self.coplanar
        rho_all, frac_all = path.fold_angles, path.fraction
        if self.found is None:
            return FoldReport(path, path.status, path.message + "; no collision", None,
                              touching, coplanar, self.checks,
                              None if path.dof is None else path.dof.dof)
        if self.found[0] == "start":
            c0 = self.found[1]
            fc = _collision_record(pattern, c0, self.X0, rho_all[0], float(frac_all[0]),
                                   (float(frac_all[0]), float(frac_all[0])), 0)
            cut = _cut(path, 1, None)
            msg = (f"the start state already collides: faces {fc['faces'][0]} "
                   f"({fc['kind'][0].lower()})")
            return FoldReport(cut, FoldStatus.COLLISION, msg, fc, touching, coplanar,
                              self.checks, _dof(cut, path, options))
        _, k, interp, lo, hi, c_hi, X_hi = self.found
        rho_hi = interp.state(hi)[0] if hi < 1.0 else rho_all[k + 1]
        extra = None
        if lo > 0.0:
            rho_lo, X_lo, res_lo, iso_lo = interp.state(lo)
            if iso_lo <= o.isometry_tol:
                extra = (rho_lo, X_lo, interp.fraction(lo), res_lo, iso_lo)
                self.tally(self.check(X_lo))
                self.checks += 1
        cut = _cut(path, k + 1, extra)
        fc = _collision_record(pattern, c_hi, X_hi, rho_hi, interp.fraction(hi),
                               (interp.fraction(lo), interp.fraction(hi)),
                               cut.n_keyframes - 1)
        msg = (f"collision at path fraction {fc['fraction']:.4f}: faces "
               f"{fc['faces'][0]} ({fc['kind'][0].lower()}"
               + (f", and {len(fc['faces']) - 1} more pairs" if len(fc['faces']) > 1
                  else "") + f") at {np.round(fc['position'], 6).tolist()}; the "
               f"path stops at path fraction {float(cut.fraction[-1]):.4f}")
        return FoldReport(cut, FoldStatus.COLLISION, msg, fc, touching, coplanar,
                          self.checks, _dof(cut, path, options))


def _collision_record(pattern: Pattern, c: _Check, X: FloatArray, rho: FloatArray,
                      fraction: float, bracket: tuple[float, float], keyframe: int
                      ) -> dict[str, Any]:
    cc = c.contacts
    hit = np.isin(cc.kind, (ContactKind.PENETRATING, ContactKind.FOLDED_THROUGH))
    pairs, depth = cc.pairs[hit].reshape(-1, 2), cc.depth[hit]
    kinds = [ContactKind(int(k)).name for k in cc.kind[hit]]
    if c.thick is not None and len(c.thick):
        # a pair that penetrates keeps that entry; the others clash as thick panels
        seen = {tuple(p) for p in pairs.tolist()}
        new = np.array([tuple(p) not in seen for p in c.thick.pairs.tolist()], dtype=bool)
        pairs = np.concatenate([pairs, c.thick.pairs[new].reshape(-1, 2)])
        depth = np.concatenate([depth, c.thick.depth[new]])
        kinds += ["THICK_CLASH"] * int(new.sum())
    order = np.argsort(-depth, kind="stable")   # deepest first
    pairs, kinds = pairs[order], [kinds[i] for i in order]
    return {"faces": pairs.tolist(), "kind": kinds,
            "fraction": float(fraction), "bracket": [float(bracket[0]), float(bracket[1])],
            "keyframe": int(keyframe), "position": _pair_position(pattern, X, pairs[0]),
            "fold_angles_deg": np.degrees(rho).tolist()}


def _cut(path: motion.FoldPath, n_keep: int, extra: tuple | None) -> motion.FoldPath:
    """The first ``n_keep`` keyframes of ``path``, plus one more state if given."""
    rho, X = path.fold_angles[:n_keep], path.coords[:n_keep]
    fr, lr, iso = path.fraction[:n_keep], path.loop_residual[:n_keep], \
        path.isometry_error[:n_keep]
    ff = path.fold_fraction[:n_keep]
    if extra is not None:
        r, x, f, res, e = extra
        rho, X = np.vstack([rho, r[None]]), np.concatenate([X, x[None]])
        # its fold fraction: interpolated like its path fraction, between its keyframes
        k = min(n_keep, path.n_keyframes - 1)
        f0, f1 = path.fraction[k - 1], path.fraction[k]
        w = 0.0 if f1 == f0 else (f - f0) / (f1 - f0)
        g = path.fold_fraction[k - 1] + w * (path.fold_fraction[k] - path.fold_fraction[k - 1])
        fr, lr, iso = np.append(fr, f), np.append(lr, res), np.append(iso, e)
        ff = np.append(ff, g)
    events = tuple(e for e in path.events if e.keyframe < n_keep)
    return dataclasses.replace(
        path, fold_angles=np.array(rho), coords=np.array(X), fraction=np.array(fr),
        loop_residual=np.array(lr), isometry_error=np.array(iso), nit=rho.shape[0] - 1,
        events=events, log=path.log[:max(n_keep - 1, 0)], fold_fractions=np.array(ff))


def _dof(cut: motion.FoldPath, full: motion.FoldPath,
         options: motion.FoldOptions | None) -> int | None:
    """DOF at a folded keyframe of the kept path (the middle one by fraction)."""
    o = options or motion.FoldOptions()
    L = linkage.linkage(cut.pattern, held=o.held) if cut.pattern.n_faces else None
    if L is None or L.n_variables == 0:
        return None if full.dof is None else full.dof.dof
    mags = np.abs(cut.fold_angles[:, L.free_edges]).max(axis=1, initial=0.0)
    folded = np.flatnonzero(mags > o.snap_angle)
    if folded.size == 0:
        return None
    k = int(folded[np.argmin(np.abs(cut.fraction[folded] - np.median(cut.fraction)))])
    return linkage.degrees_of_freedom(cut.pattern, cut.fold_angles[k], held=o.held).dof


# ============================================================================ outputs
def _sample(n: int, most: int) -> list[int]:
    if n <= most:
        return list(range(n))
    return sorted(set(np.linspace(0, n - 1, most).round().astype(int).tolist()))


def _animation(report: FoldReport, gif: Path, mp4: Path | None, frames: int = 30) -> None:
    """``unfold.gif`` (and ``.mp4``) through the one renderer (:mod:`rigidfold.render`):
    fixed camera over the path, the colliding faces marked on the last frame."""
    from .render import write_animation

    path = report.path
    keys = _sample(path.n_keyframes, frames)
    hit = (np.unique(np.asarray(report.first_collision["faces"]).ravel())
           if report.first_collision else np.empty(0, dtype=np.int64))
    labels = [f"{100 * path.fraction[k]:.1f} % of the path" for k in keys]
    if hit.size:
        labels[-1] += " — collision (magenta)"
    # the reference of the fixed camera: the most folded keyframe
    ref = int(np.argmax(np.abs(path.fold_angles[keys]).max(axis=1)))
    write_animation(path.pattern, path.coords[keys], labels, gif, clash_faces=hit,
                    clash_from=len(keys) - 1 if hit.size else None, reference=ref,
                    mp4=mp4)


def write_fold_outputs(report: FoldReport, out_dir: str | Path, *,
                       top_fold_angles_deg: ArrayLike | None = None,
                       frame_classes: tuple[str, ...] = ("foldedForm",),
                       extra_json: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write ``path.fold``, ``fold.json``, ``unfold.gif`` (and ``unfold.mp4`` when
    ``ffmpeg`` is on PATH) into ``out_dir``, each atomically.

    ``path.fold``'s top level is the start state (``report.path.pattern``, with
    ``top_fold_angles_deg`` as its ``edges_foldAngle`` if given, e.g. a crease
    pattern's target angles); ``file_frames`` holds every keyframe (3D coordinates and
    ``edges_foldAngle``); ``extra_json`` adds top-level keys to ``fold.json`` (e.g.
    ``panel_bending``, :mod:`rigidfold.bending`). Returns the paths written by name.
    """
    from .atomic import make_output_dir, write_text_atomic
    from .foldfile import write_fold

    out = make_output_dir(out_dir)
    path = report.path
    frames = [(path.coords[k], ("foldedForm",),
               f"keyframe {k}: {100 * path.fraction[k]:.2f} %")
              for k in range(path.n_keyframes)]
    written = {"fold": out / "path.fold", "json": out / "fold.json",
               "gif": out / "unfold.gif"}
    write_fold(written["fold"], path.pattern, frames=frames, frame_classes=frame_classes,
               title="rigidfold fold path", fold_angles_deg=top_fold_angles_deg)
    doc = report.to_json()
    doc.update(extra_json or {})
    write_text_atomic(written["json"], json.dumps(doc, indent=2,
                                                  allow_nan=False, default=_json_default)
                      + "\n")
    mp4 = out / "unfold.mp4" if shutil.which("ffmpeg") else None
    _animation(report, written["gif"], mp4)
    if mp4 is not None:
        written["mp4"] = mp4
    return written


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")
