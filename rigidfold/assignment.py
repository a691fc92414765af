"""Fold angles read in the range their M/V assignment allows.

A fold angle measured from coordinates (:func:`rigidfold.geometry.fold_angles`) lies in
``(-pi, pi]``: ``atan2`` cannot tell a mountain folded flat (−180°) from a valley folded
flat (+180°), and which of the two it returns at exactly 180° depends on the signs of
rounding zeros. The assignment can: a mountain folds in ``[-pi, 0]``, a valley in
``[0, pi]`` (STYLE.md: valley > 0). :func:`assigned_fold_angles` maps a measured angle
into its crease's *cropped range*; every path that reads fold angles of a state to write
or follow them (FOLD and SVG writers, the start of a fold, a simulation's target) goes
through it, so a mountain is never written positive, a valley never negative.

Rules, per crease with assignment M (V symmetric, others unchanged):

- ``rho <= 0``: kept.
- ``rho >= pi - through_tol``: folded flat, read on the wrong side of ±180° by rounding
  (a measured +180° mountain is −180°): ``-pi``.
- ``0 < rho <= zero_tol``: rounding around flat: 0.
- otherwise (a mountain clearly folded as a valley, e.g. +100°) kept: that is a real
  disagreement with the assignment (a state from another tool, a crease folded
  through), which the callers report instead of hiding.

>>> import numpy as np
>>> rho = np.array([np.pi, -np.pi, np.pi, 1e-15, -0.5, 0.3])
>>> assigned_fold_angles(rho, np.array(["M", "V", "V", "M", "M", "M"])).tolist()
[-3.141592653589793, 3.141592653589793, 3.141592653589793, 0.0, -0.5, 0.3]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["assigned_fold_angles", "assigned_fold_angles_deg", "assignment_signs",
           "against_assignment"]

FloatArray = NDArray[np.float64]

ZERO_TOL = 1e-9
"""Radians: a crease closer than this to flat on the wrong side is flat (rounding)."""

THROUGH_TOL = 1e-6
"""Radians: a crease within this of ±180° on the wrong side is folded flat on its own
side (rounding of atan2 at a flat fold; a solver's creases at the fold limit π)."""


def assignment_signs(assignment: ArrayLike) -> FloatArray:
    """(E,) +1 for valley, −1 for mountain, 0 for every other letter."""
    a = np.asarray(assignment)
    return np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))


def assigned_fold_angles(fold_angles: ArrayLike, assignment: ArrayLike, *,
                         zero_tol: float = ZERO_TOL,
                         through_tol: float = THROUGH_TOL) -> FloatArray:
    """Fold angles mapped into the range of their assignment (module rules).

    Parameters
    ----------
    fold_angles : (E,) float
        Radians, valley > 0, as measured (in ``(-pi, pi]``) or given.
    assignment : (E,) str
        FOLD letters; only M and V are changed.
    zero_tol : float
        Radians of wrong-signed rounding around flat that read as 0.
    through_tol : float
        Radians of wrong-signed rounding around ±180° that read as the assignment's
        ±180°.

    Returns
    -------
    (E,) float
        Mountains in ``[-pi, 0]``, valleys in ``[0, pi]`` unless clearly folded the other
        way (between ``zero_tol`` and ``pi - through_tol`` on the wrong side: kept as
        they are).
    """
    rho = np.array(fold_angles, dtype=np.float64, copy=True)
    s = assignment_signs(assignment)
    wrong = s * rho                      # > 0: on the assignment's side
    through = (s != 0) & (wrong <= -(np.pi - through_tol))
    rounding = (s != 0) & (wrong < 0) & (wrong >= -zero_tol)
    rho[through] = s[through] * np.pi
    rho[rounding] = 0.0
    return rho


def assigned_fold_angles_deg(fold_angles_deg: ArrayLike, assignment: ArrayLike, *,
                             zero_tol_deg: float = float(np.degrees(ZERO_TOL)),
                             through_tol_deg: float = float(np.degrees(THROUGH_TOL))
                             ) -> FloatArray:
    """:func:`assigned_fold_angles` in degrees; entries it leaves alone are returned
    bit for bit (no round trip through radians)."""
    deg = np.array(fold_angles_deg, dtype=np.float64, copy=True)
    s = assignment_signs(assignment)
    wrong = s * deg
    through = (s != 0) & (wrong <= -(180.0 - through_tol_deg))
    rounding = (s != 0) & (wrong < 0) & (wrong >= -zero_tol_deg)
    deg[through] = s[through] * 180.0
    deg[rounding] = 0.0
    return deg


def against_assignment(fold_angles: ArrayLike, assignment: ArrayLike, *,
                       tol: float = 0.0) -> NDArray[np.int64]:
    """Indices of M/V creases whose angle has the other sign (by more than ``tol``)."""
    s = assignment_signs(assignment)
    return np.flatnonzero((s != 0) & (s * np.asarray(fold_angles, dtype=np.float64) < -tol))
