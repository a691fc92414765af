"""The answer of a simulation: :class:`SimResult` with a returned :class:`Verdict`."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rigidfold.jsonvalues import json_ready

__all__ = ["Verdict", "SimResult"]


class Verdict(enum.Enum):
    """Can this sheet fold along this path?"""

    #: Every check passed (see :attr:`SimResult.reasons`).
    FEASIBLE = "feasible"
    #: At least one check failed; the reasons say which, where and by how much.
    INFEASIBLE = "infeasible"
    #: Nothing clashed, but the sheet did not reach the fold asked for: the path ended
    #: early (blocked at flat, stalled, stopped short); the reasons say how far it got,
    #: in degrees and as a fraction of the requested fold.
    INCOMPLETE = "incomplete"


_clean = json_ready


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`sim.simulate` (a value, never raised).

    Attributes
    ----------
    verdict : Verdict
    message : str
        One line: the verdict and its first reason.
    reasons : tuple of str
        Every check with its measured value, failed ones first.
    mode : str
        ``"kinematic"`` or ``"dynamic"``.
    max_loop_error_mm : float
        Largest connect-anchor gap over the run (mm).
    first_clash : dict or None
        ``fraction``, ``panels``, ``position_mm``, ``depth_mm``, ... (``sim.kinematic``).
    steps : tuple of dict
        Per-sample (kinematic) or per-record (dynamic) log: fraction, loop error,
        clearance / penetration, tracking, torques.
    sheet, model, path : dict
        What was simulated: thickness, material, plastic moments; panels, creases,
        connects, insets; the path's source and status.
    tracking, torques : dict or None
        Dynamic mode: fold-angle tracking (max during the ramp, at the end) and torques
        (per servo, per crease against ``M_p``, held torque per degree of freedom).
    nit : int
        Configurations evaluated (kinematic) or time steps (dynamic).
    wall_time : float
        Seconds.
    """

    verdict: Verdict
    message: str
    reasons: tuple[str, ...]
    mode: str
    max_loop_error_mm: float
    first_clash: dict[str, Any] | None
    steps: tuple[dict[str, Any], ...]
    sheet: dict[str, Any]
    model: dict[str, Any]
    path: dict[str, Any]
    tracking: dict[str, Any] | None = None
    torques: dict[str, Any] | None = None
    nit: int = 0
    wall_time: float = 0.0
    checks: dict[str, bool] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.verdict is Verdict.FEASIBLE

    @property
    def first_clash_fraction(self) -> float | None:
        return None if self.first_clash is None else float(self.first_clash["fraction"])

    def to_json(self) -> dict[str, Any]:
        """Everything, JSON-ready (``verdict``, ``reasons``, ``max_loop_error_mm``,
        ``first_clash_fraction`` first)."""
        return _clean({
            "verdict": self.verdict.value, "success": self.success,
            "message": self.message, "reasons": list(self.reasons),
            "max_loop_error_mm": self.max_loop_error_mm,
            "first_clash_fraction": self.first_clash_fraction,
            "first_clash": self.first_clash, "mode": self.mode, "checks": self.checks,
            "sheet": self.sheet, "model": self.model, "path": self.path,
            "tracking": self.tracking, "torques": self.torques, "nit": self.nit,
            "wall_time_s": self.wall_time, "steps": list(self.steps)})
