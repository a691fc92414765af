"""How far a motion that stopped with rigid panels gets when its panels may bend.

A panel that is not a triangle (a surface quad or hexagon of a design, a drawing's
quadrilateral facet) is triangulated by *join* edges (FOLD's ``J``), held at 0 so the
panel stays exactly rigid (METHOD.md §2.4). Tachi's paper counts the degrees of freedom
of the tessellations with non-triangular facets *triangulated* (a generic triangulated
disk has ``E_o - 3``; each rigid quad removes one, each hexagon three), so a design that
is flexible in the paper's model can be locked, or nearly, with rigid panels: measured
here, the regular square and hexagonal tilings at scale 1 and the quad-saddle designs
at 0.7–0.9 stop on their way to flat with rigid panels, and reach it with the joins
free.

When ``rigidfold fold`` stops short with rigid panels (no collision), it answers the
maker's next question with :func:`panel_bending`: the same motion again,

1. with the joins *stiff* (``FoldOptions(held="F", stiff="J")``: variables whose
   least-norm metric weight is ``stiffness``, so they move only as much as closure
   forces: a small-bending path), and, if that does not get there either,
2. with the joins *free* (ordinary creases of either sign),

each reporting how far it got and how much the panels bend on the way: the largest
|fold angle| of a join (a panel creased along its diagonal by that much; for sheet metal,
how far the panel would have to twist). It is a diagnosis, not a result: the verdict of
the rigid-panel run stands (exit 3), and these runs are not checked for collisions.

``--panels triangulated`` (``fold`` and ``simulate``) takes the paper's model instead:
:func:`crease_joins` makes the joins a free-join trial bends mountain or valley creases,
and that pattern is folded (or simulated) as any other, with rigid triangles, collision
checks and the ordinary verdict.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import motion
from .assignment import ZERO_TOL
from .motion import FoldOptions, FoldStatus
from .pattern import Pattern

#: Largest pattern (edges) diagnosed; beyond it the second and third run would cost more
#: than the user asked for (say so instead).
MAX_EDGES = 20_000
#: Accepted steps per diagnostic run (a creeping stiff run is cut, and says so).
MAX_STEPS = 3_000

#: Progress (path fraction, 0 -> 1) a free-join trial must gain over rigid panels for
#: :func:`crease_joins` to crease anything: a score line on the sheet for less than a
#: thousandth of the way is not worth it (and is within a stalled path's creep).
MIN_GAIN = 1e-3

#: The two panel models, in the order they are tried.
MODELS = ("stiff joins", "free joins")


@dataclass(frozen=True)
class PanelBending:
    """One re-run of a motion with bendable panels.

    Attributes
    ----------
    model : str
        ``"stiff joins"`` (J edges stiff variables, least bending in the least-norm
        metric) or ``"free joins"`` (J edges ordinary creases).
    status : FoldStatus
        How the re-run ended.
    message : str
        Its message.
    reached : bool
        It got where the rigid-panel run was asked to go (the target, or the fraction
        asked for).
    final_fraction : float
        Its path fraction at the end (as :attr:`rigidfold.motion.FoldPath.fraction`).
    max_bend_deg : float
        Largest |fold angle| of a join edge over the whole re-run, degrees.
    edge : int or None
        The join edge where that happens (None when no join bends).
    at_fraction : float
        Path fraction of the keyframe where it happens.
    steps : int
        Accepted steps.
    seconds : float
        Wall-clock time of the re-run.
    path : FoldPath
        The re-run itself (its keyframes' coordinates show the bending; not in JSON).
    """

    model: str
    status: FoldStatus
    message: str
    reached: bool
    final_fraction: float
    max_bend_deg: float
    edge: int | None
    at_fraction: float
    steps: int
    seconds: float
    path: motion.FoldPath = dataclasses.field(repr=False)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready fields (``status`` as its value string; not the path)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name != "path"}
        out["status"] = self.status.value
        return out

    def sentence(self) -> str:
        """One clause for the command's output."""
        where = self.message if self.reached else (
            f"stops at path fraction {self.final_fraction:.4f} ({self.status.value})")
        return (f"with {self.model}: {where}, its panels bending along their joins by "
                f"up to {self.max_bend_deg:.3g}°")


def panel_bending(pattern: Pattern, *, to: float | ArrayLike = 0.0,
                  target: ArrayLike | None = None, start: str | ArrayLike | None = None,
                  options: FoldOptions | None = None) -> tuple[PanelBending, ...] | str:
    """Re-run :func:`rigidfold.motion.fold_path` with the panels' joins stiff, then free.

    Parameters
    ----------
    pattern, to, target, start, options
        Exactly as given to the rigid-panel run (``options.held`` must hold ``J`` for
        the diagnosis to mean anything).

    Returns
    -------
    tuple of PanelBending, or str
        The stiff-joins run, and the free-joins run when the first did not get there;
        or why no diagnosis was made (no join edge, a pattern too large, joins not held).

    Notes
    -----
    The re-runs keep every other option (fold limit, tolerances, the ``F`` edges held),
    record no coordinates beyond what the isometry check needs, and stop after
    :data:`MAX_STEPS` accepted steps.
    """
    o = options or FoldOptions()
    joins = _joins(pattern, o)
    if isinstance(joins, str):
        return joins
    if pattern.edges_vertices.shape[0] > MAX_EDGES:
        return (f"not run: {pattern.edges_vertices.shape[0]} edges, more than the "
                f"{MAX_EDGES} diagnosed")
    held = o.held.replace("J", "")
    runs = []
    for model in MODELS:
        stiff = "J" if model == "stiff joins" else ""
        opts = dataclasses.replace(o, held=held, stiff=stiff,
                                   max_steps=min(o.max_steps, MAX_STEPS))
        runs.append(_run(model, pattern, joins, dict(to=to, target=target, start=start,
                                                     options=opts)))
        if runs[-1].reached:
            break
    return tuple(runs)


def bending_json(bending: tuple[PanelBending, ...] | str) -> dict[str, Any]:
    """The ``panel_bending`` entry of ``fold.json``, ``sim.json`` and the pipeline's fold
    stage: the runs, or ``{"not_run": why}``."""
    return {"panel_bending": [b.to_json() for b in bending]
            if isinstance(bending, tuple) else {"not_run": bending}}


def bending_summary(bending: tuple[PanelBending, ...] | str) -> str | None:
    """The runs, one clause each (:meth:`PanelBending.sentence`), joined; None when
    none was run."""
    if not isinstance(bending, tuple):
        return None
    return "; ".join(b.sentence() for b in bending)


# ============================================================================ creased joins
@dataclass(frozen=True)
class CreasedJoins:
    """A pattern whose panels are triangulated for good: the joins a motion bends become
    creases to score (``rigidfold fold --panels triangulated``).

    Tachi's model of the tessellations (the paper counts their degrees of freedom with
    every non-triangular facet triangulated): the joins are creases like the others. A
    *trial* with the joins free (either sign) finds which of them the motion bends and
    which way (unless the motion with rigid panels already gets there: then nothing is
    creased); each join it bends by more than :data:`rigidfold.assignment.ZERO_TOL`
    becomes a mountain or a valley by the sign of its larger excursion, the others stay
    joins (held). The fold that follows is the ordinary rigid-panel fold of that pattern,
    collision check, sign checks and verdict included, so nothing here is a verdict.

    Attributes
    ----------
    pattern : Pattern
        The input with the creased joins relabelled ``M``/``V``.
    creased : (k,) int
        Their edge indices.
    mountains, valleys : int
        How many of them became each.
    both_ways : int
        Creased joins the trial bent both ways (each by more than ``ZERO_TOL``): the fold
        that follows holds them to one sign, so it may stop where the trial did not.
    joins : int
        Join edges of the input (interior).
    max_bend_deg : float
        Largest |fold angle| of a join over the trial, degrees.
    trial : PanelBending
        The trial run (model ``"free joins"``).
    """

    pattern: Pattern
    creased: np.ndarray
    mountains: int
    valleys: int
    both_ways: int
    joins: int
    max_bend_deg: float
    trial: PanelBending

    def to_json(self) -> dict[str, Any]:
        """The ``panels`` entry of ``fold.json`` (without the patterns)."""
        return {"model": "triangulated", "joins": self.joins,
                "creased_joins": int(self.creased.size), "mountains": self.mountains,
                "valleys": self.valleys, "both_ways": self.both_ways,
                "max_bend_deg": self.max_bend_deg, "creased_edges": self.creased.tolist(),
                "trial": self.trial.to_json()}

    def sentence(self) -> str:
        """One line for the command's output."""
        t = self.trial
        how = t.message if t.reached else (
            f"stopped at path fraction {t.final_fraction:.4f}, {t.status.value}")
        text = (f"panels triangulated: {self.creased.size} of {self.joins} joins creased "
                f"({self.mountains} M, {self.valleys} V), bending by up to "
                f"{self.max_bend_deg:.3g}° in a trial with {t.model} ({how})")
        if self.both_ways:
            text += (f"; {self.both_ways} of them bent both ways in the trial and are held "
                     f"to the sign of their larger bend")
        return text


def crease_joins(pattern: Pattern, *, to: float | ArrayLike = 0.0,
                 target: ArrayLike | None = None, start: str | ArrayLike | None = None,
                 options: FoldOptions | None = None) -> CreasedJoins | str:
    """Triangulate the panels for good: the joins a motion with free joins bends become
    mountain or valley creases (:class:`CreasedJoins`).

    Parameters
    ----------
    pattern, to, target, start, options
        As for the fold that follows (:func:`rigidfold.motion.fold_path`); the trial
        frees the ``J`` edges of ``options.held`` and keeps everything else.

    Returns
    -------
    CreasedJoins, or str
        The relabelled pattern and what the trial measured; or why nothing was done (no
        join edge, joins not held, rigid panels already get there, or the trial gets no
        further than they do).
    """
    o = options or FoldOptions()
    joins = _joins(pattern, o)
    if isinstance(joins, str):
        return joins
    # first the motion with rigid panels: where it gets there, nothing needs creasing
    # (a trial with the joins free bends joins a rigid motion does not need: a Miura
    # sheet 154 of its 156, 84 of them both ways, and with their signs held the fold
    # was then blocked at flat; with the joins stiff instead, 146 bent both ways by at
    # most 3e-4 deg, and held to one sign they blocked it as well). Asked for, unlike
    # the diagnosis: no size limit, the fold's own step limit
    idx = np.flatnonzero(joins)
    rigid = motion.fold_path(pattern, to=to, target=target, start=start, options=o)
    if got_there(rigid):
        return (f"rigid panels already fold it: {rigid.status.value} at path fraction "
                f"{float(rigid.fraction[-1]):.4f}")
    opts = dataclasses.replace(o, held=o.held.replace("J", ""), stiff="")
    trial = _run("free joins", pattern, joins,
                 dict(to=to, target=target, start=start, options=opts))
    got, rigid_got = trial.final_fraction, float(rigid.fraction[-1])
    if not got >= rigid_got + MIN_GAIN:        # progress along the motion, 0 -> 1
        # no further than rigid panels (the FOLD spec's box, already colliding at its
        # start: the trial bent 7 joins by 3e-5 deg and stayed at fraction 0.0000)
        return (f"a trial with the joins free gets no further than rigid panels "
                f"(path fraction {got:.4f} against {rigid_got:.4f}, {trial.status.value})")
    rho = np.asarray(trial.path.fold_angles)[:, idx]           # (keyframes, joins)
    up, down = rho.max(axis=0, initial=0.0), -rho.min(axis=0, initial=0.0)
    bent = np.maximum(up, down) > ZERO_TOL
    valley = bent & (up >= down)
    mountain = bent & ~valley
    letters = np.array(pattern.edges_assignment, dtype=object)
    letters[idx[valley]], letters[idx[mountain]] = "V", "M"
    return CreasedJoins(
        pattern=pattern.replace(edges_assignment=letters.astype(str)),
        creased=idx[bent], mountains=int(mountain.sum()), valleys=int(valley.sum()),
        both_ways=int((bent & (np.minimum(up, down) > ZERO_TOL)).sum()),
        joins=int(idx.size), max_bend_deg=trial.max_bend_deg, trial=trial)


def panels_entry(joined: CreasedJoins | str) -> tuple[dict[str, Any], str]:
    """The ``panels`` entry of fold.json, sim.json and the pipeline's fold stage for a
    :func:`crease_joins` result, and its line for the output."""
    if isinstance(joined, str):
        return ({"model": "triangulated", "not_run": joined},
                f"panels triangulated: nothing to crease ({joined})")
    return joined.to_json(), joined.sentence()


def _joins(pattern: Pattern, o: FoldOptions) -> np.ndarray | str:
    """The interior join edges (E,) bool, or why they cannot be freed: not held in this
    run (the panels already bend), or none (every panel a triangle)."""
    joins = (pattern.edges_faces[:, 1] >= 0) & (np.asarray(pattern.edges_assignment) == "J")
    if "J" not in o.held:
        return "the joins are not held in this run (panels already bend)"
    if not joins.any():
        return "no panel has a join edge (every panel is a triangle)"
    return joins


def _run(model: str, pattern: Pattern, joins: np.ndarray, run: dict[str, Any]
         ) -> PanelBending:
    """``fold_path(pattern, **run)`` and how far it got, timed, with its largest bend of a
    join (``joins``, (E,) bool) and where that is."""
    t0 = time.perf_counter()
    path = motion.fold_path(pattern, **run)
    seconds = time.perf_counter() - t0
    bend = np.abs(np.asarray(path.fold_angles)[:, joins])
    k, j = np.unravel_index(int(np.argmax(bend)), bend.shape) if bend.size else (0, 0)
    peak = float(bend[k, j]) if bend.size else 0.0
    return PanelBending(
        model=model, status=path.status, message=path.message,
        reached=path.status is FoldStatus.REACHED, final_fraction=float(path.fraction[-1]),
        max_bend_deg=float(np.degrees(peak)),
        edge=int(np.flatnonzero(joins)[j]) if peak > 0.0 else None,
        at_fraction=float(path.fraction[k]), steps=int(path.nit), seconds=float(seconds),
        path=path)


def got_there(path: motion.FoldPath) -> bool:
    """A motion that got where it was asked to, as ``rigidfold fold`` judges it without
    collisions: the target or the fraction asked for; folding up, also a real local
    minimum of the distance to a target that is no rigid state, or the fold limit.
    Unfolding, only the flat state: it is a rigid state of every developable sheet (and
    ``fold`` refuses a folded form that is not developable), so a motion that stops
    short of it, at a local minimum of the distance to flat ("closest": a time-limited
    design, exit 0 at fold fraction 0.45) or at the fold limit, did not get there.
    Folding up is judged over the M/V/U creases: held J/F edges keep their start angle
    in the target (a solved design's panels are flat only to rounding, 4.7e-16: an
    unfolding that stopped at the fold limit looked like folding up, exit 0 at fraction
    0.014)."""
    if path.status is FoldStatus.REACHED:
        return True
    p = path.pattern
    creases = (p.edges_faces[:, 1] >= 0) & np.isin(p.edges_assignment, ["M", "V", "U"])
    folding_up = bool(np.any(path.target[creases]))
    return folding_up and path.status in (FoldStatus.CLOSEST, FoldStatus.FOLD_LIMIT)
