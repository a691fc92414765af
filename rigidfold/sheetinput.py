"""One model of a sheet, whatever the file: what ``fold``, ``simulate`` and ``import``
read.

:func:`load_sheet` turns an Origami Simulator SVG or a FOLD file into the pattern to fold
and its target fold angles (read by assignment, :mod:`rigidfold.assignment`):

- an SVG drawing is read (:func:`rigidfold.svgread.read_svg`) and *regularised*
  (:func:`rigidfold.regularize.regularize`: the least move of its vertices after which
  its fold exists with exactly rigid panels), the same code ``rigidfold import`` runs
  before writing the FOLD file — so ``fold X.svg`` and ``import X.svg -o X.fold && fold
  X.fold`` fold the same pattern;
- a flat FOLD crease pattern is taken as it is (exact), its ``edges_foldAngle`` the
  target;
- a FOLD folded form (3D top level) is the start state (no target), with its
  ``creasePattern`` frame, if any, for ``simulate``.

Panels are exactly rigid on every route: nothing here says "drawn, so stiffen".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .assignment import assigned_fold_angles
from .errors import InputError, RigidfoldError
from .pattern import Pattern
from .regularize import RegularizeResult, regularize

__all__ = ["SheetInput", "load_sheet", "read_drawing", "rigid_dof"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SheetInput:
    """A sheet read from a file.

    Attributes
    ----------
    pattern : Pattern
        What to fold from: the flat crease pattern (regularised for a drawing), or the
        folded form of a FOLD file.
    target : (E,) float or None
        Target fold angles of a crease pattern (radians, valley > 0, in the assignment's
        range); None for a folded form (its own angles are the target).
    drawn : bool
        Read from an SVG drawing.
    regularization : RegularizeResult or None
        What regularising the drawing did (None: not a drawing, or switched off).
    crease_pattern : Pattern or None
        A folded form's ``creasePattern`` frame (its assignment), if the file has one.
    source : str
    """

    pattern: Pattern
    target: FloatArray | None
    drawn: bool
    regularization: RegularizeResult | None
    crease_pattern: Pattern | None
    source: str
    crease_pattern_problem: str = ""

    @property
    def folded(self) -> bool:
        return self.target is None

    def require_developable(self) -> None:
        """A folded form must be developable (angle sum 2π at every interior vertex, as
        :func:`rigidfold.develop.develop` requires) to be folded or simulated: otherwise
        no flat sheet folds into it and it has no flat state to unfold to (a design
        stopped by its time limit, 0.67 rad off, was "unfolded" to a closest state at
        fold fraction 0.45, exit 0). An :class:`InputError` naming the worst vertices.

        The tolerance is :data:`FOLDED_ANGLE_SUM_TOL`, looser than ``develop``'s 1e-6
        rad: files from other tools are rounded (the FOLD spec's squaretwist.fold misses
        2π by 2.1e-6 rad) and fold as far as their motion goes."""
        if not self.folded:
            return
        from .develop import DevelopTolerances, _check_developable

        try:
            _check_developable(self.pattern,
                               DevelopTolerances(angle_sum=FOLDED_ANGLE_SUM_TOL))
        except InputError as err:
            why = ("; the folded form has no flat state to unfold to, and no flat sheet "
                   "folds into it (solve it first")
            raise InputError(err.message.replace(" (solve it first", why, 1),
                             self.source) from None

    def flat_and_target(self) -> tuple[Pattern, FloatArray]:
        """The flat crease pattern and its target (``simulate``'s input): for a folded
        form, its ``creasePattern`` frame and its fold angles (0 on the boundary)."""
        if self.target is not None:
            return self.pattern, self.target
        if self.crease_pattern_problem:
            raise InputError(self.crease_pattern_problem, self.source)
        if self.crease_pattern is None:
            raise InputError("a folded form needs a creasePattern frame (its flat crease "
                             "pattern) to be simulated", self.source)
        top = self.pattern
        target = assigned_fold_angles(top.fold_angles, top.edges_assignment)
        return self.crease_pattern, np.where(top.edges_faces[:, 1] >= 0, target, 0.0)


#: radians: a folded form whose angle sums miss 2π by more than this is refused by fold
#: and simulate (:meth:`SheetInput.require_developable`)
FOLDED_ANGLE_SUM_TOL = 1e-3


def read_drawing(path: str | Path, *, regularize_tol: float | bool | None = None,
                 **svg_options) -> tuple[object, Pattern, FloatArray,
                                         RegularizeResult | None]:
    """An SVG drawing read and regularised: ``(SvgImport, pattern, target,
    regularization)``. ``regularize_tol``: None the default tolerance, a number (the
    drawing's unit, mm), or False to keep the drawing as drawn."""
    from .svgread import read_svg

    name = str(path)
    imp = read_svg(path, **svg_options)
    if imp.pattern.n_faces == 0:
        raise InputError("the drawing has no faces", name)
    target = assigned_fold_angles(np.radians(np.nan_to_num(imp.fold_angles_deg, nan=0.0)),
                                  imp.pattern.edges_assignment)
    if regularize_tol is False:
        return imp, imp.pattern, target, None
    if regularize_tol is None or regularize_tol is True:
        # tied to the drawing: 1e-3 of its median crease, or the snapping distance the
        # reader already merged line ends within, whichever is larger
        from .regularize import default_tolerance

        tol = max(default_tolerance(imp.pattern), float(imp.snap_mm))
    else:
        tol = float(regularize_tol)
    reg = regularize(imp.pattern, target, tol_mm=tol, name=name)
    return imp, reg.pattern, target, reg


def load_sheet(path: str | Path, *, regularize_tol: float | bool | None = None
               ) -> SheetInput:
    """Read ``path`` (``.svg``: a drawing; anything else: FOLD) as a :class:`SheetInput`.

    Raises
    ------
    InputError
        Unreadable input, no faces, a flat FOLD pattern without ``edges_foldAngle``, or
        a drawing that cannot be regularised within the tolerance (all naming the file).
    """
    name = str(path)
    if name.lower().endswith(".svg"):
        _, pattern, target, reg = read_drawing(path, regularize_tol=regularize_tol)
        return SheetInput(pattern, target, True, reg, None, name)
    from .foldfile import frame_fold_angles_deg, frame_to_pattern, read_fold

    doc = read_fold(path)
    frame = doc.frame(None)
    top = frame_to_pattern(frame, source=doc.source)
    if top.n_faces == 0:
        raise InputError("the top level has no faces", name)
    X = top.vertices_coords
    flat = float(np.abs(X[:, 2]).max(initial=0.0)) <= 1e-9 * max(
        float(np.ptp(X, axis=0).max(initial=0.0)), 1e-300)
    if flat:
        deg = frame_fold_angles_deg(frame, top)
        if deg is None:
            raise InputError("a flat crease pattern needs edges_foldAngle (its target fold "
                             "angles) to be folded", name)
        target = assigned_fold_angles(np.radians(np.nan_to_num(deg, nan=0.0)),
                                      top.edges_assignment)
        return SheetInput(top, target, False, None, None, name)
    cp, problem = None, ""
    cp_index = next((i for i in range(doc.n_frames)
                     if "creasePattern" in doc.frame_classes(i)), None)
    if cp_index is not None:
        cp = frame_to_pattern(doc.frame(cp_index), source=doc.source)
        if cp.n_edges != top.n_edges or not np.array_equal(cp.edges_vertices,
                                                           top.edges_vertices):
            cp, problem = None, ("the creasePattern frame has another topology than the "
                                 "folded form")
        else:
            cp = cp.replace(edges_assignment=top.edges_assignment)
    return SheetInput(top, None, False, None, cp, name, problem)


def rigid_dof(pattern: Pattern, target: FloatArray | None = None) -> dict:
    """The crease motions of ``pattern`` with rigid panels (J/F edges held, as
    :func:`rigidfold.motion.fold_path` holds them), as ``rigidfold info`` reports them.

    Returns a JSON-ready dict: ``dof`` (the count at a folded state: the pattern's own
    when it is folded, else a state folded by 0.1 rad towards ``target`` found as the
    regulariser's phase A does, :func:`rigidfold.regularize.first_order_state`; None
    when there is none, with ``why``), ``state`` (``"folded form"`` or ``"folded by 0.1
    rad"``), ``dof_flat_first_order`` (a crease pattern's flat-state first-order count,
    reported apart: the flat state is a bifurcation), and the SVD's gap values.
    """
    from .linkage import degrees_of_freedom
    from .regularize import EPS, HELD, first_order_state

    out: dict = {"dof": None, "state": None, "dof_flat_first_order": None, "why": None,
                 "held": HELD}
    try:
        rho = assigned_fold_angles(pattern.fold_angles, pattern.edges_assignment)
        inner = pattern.edges_faces[:, 1] >= 0
        folded = bool(np.abs(rho[inner & ~np.isin(pattern.edges_assignment,
                                                   list(HELD))]).max(initial=0.0) > 1e-9)
        if folded:
            d = degrees_of_freedom(pattern, rho, held=HELD)
            out.update(dof=d.dof, state="folded form", smallest_kept=_finite(d.smallest_kept),
                       largest_dropped=_finite(d.largest_dropped))
            return out
        zero = np.zeros(pattern.n_edges)
        out["dof_flat_first_order"] = degrees_of_freedom(pattern, zero, held=HELD).dof
        state = first_order_state(pattern, target)
        if state is None:
            out["why"] = "no crease folds towards the target at first order"
        elif state[1] > 1e-10:
            out["why"] = (f"no state folded by {EPS:g} rad with rigid panels near the flat "
                          f"state (its loops miss by {state[1]:.2g}: the pattern is "
                          "locked, or an imprecise drawing)")
        else:
            d = degrees_of_freedom(pattern, state[0], held=HELD)
            out.update(dof=d.dof, state=f"folded by {EPS:g} rad",
                       smallest_kept=_finite(d.smallest_kept),
                       largest_dropped=_finite(d.largest_dropped))
    except InputError as err:
        out["why"] = err.message
    except (RigidfoldError, np.linalg.LinAlgError) as err:   # a degenerate pattern
        out["why"] = f"the count failed ({err})"
    return out


def _finite(v: float) -> float | None:
    """JSON has no NaN: None for a value that was not measured."""
    return float(v) if np.isfinite(v) else None
