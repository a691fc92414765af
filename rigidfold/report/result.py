"""The result of a pipeline run — what ``report.json`` holds — and its parameters.

:class:`PipelineParams` (the inputs besides the source), :class:`StageReport` (one stage),
:class:`PipelineResult` (the run: verdict, reasons, stages) and :func:`verdict_of` (the
rule). :mod:`rigidfold.pipeline` re-exports them; they live here so that the report
(which rebuilds them from a run's files) and the pipeline (which makes them) both import
them, one way.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..jsonvalues import json_ready

from ..errors import InputError

__all__ = ["STAGES", "PASSED", "FAILED", "NOT_RUN", "FEASIBLE", "INFEASIBLE", "INCOMPLETE",
           "NOT_APPLICABLE", "PipelineParams", "StageReport", "PipelineResult", "verdict_of",
           "not_applicable"]

#: Every stage, in the order it runs.
STAGES = ("design", "develop", "fold", "simulate", "gcode")
PASSED, FAILED, NOT_RUN = "passed", "failed", "not run"
FEASIBLE, INFEASIBLE, INCOMPLETE = "feasible", "infeasible", "incomplete"


# ============================================================================ parameters
@dataclass(frozen=True)
class PipelineParams:
    """Everything a pipeline run depends on besides its source (mm and radians).

    Attributes
    ----------
    tuck : str
        Tuck type of the tessellation: ``"star"``, ``"truncated"``, ``"curly"``, ``"twist"``.
    truncation, twist : float
        The variants' shape parameters (``tessellate``; twist in radians).
    scale : float
        Shrink factor 0 < s <= 1 of the surface faces.
    depth_factor : float
        Multiplies the pivot depth (``tessellate``).
    digons : bool
        Insert digons even where a two-colouring exists.
    fold_limit : float
        Largest |fold angle| (radians) the solve, the fold and the sheet allow.
    fit_weight : float
        w in [0, 1] of the solver's fitness.
    fit : bool
        Run the solver's fitting phase.
    max_iterations : int
    max_seconds : float
        Solver limits.
    thickness_mm : float or None
        Sheet thickness for ``simulate``; None: ``simulate`` does not run.
    material : str
        ``steel``, ``stainless``, ``aluminium``, ``card`` or ``paper``.
    vertex_relief_mm : float
        Relief-hole radius at shared vertices, in the simulated panels and in the G-code.
    sim_mode : str
        ``"kinematic"`` (sweep the path: clearances) or ``"dynamic"`` (servos, gravity,
        torques against the plastic moments).
    machine : str or None
        Machine profile for ``gcode`` (``rigidfold machines``) or a TOML file; None:
        ``gcode`` does not run.
    scale_mm : float or None
        Millimetres per unit of a unitless FOLD input (``frame_unit`` ``"unit"`` or none),
        for ``simulate`` and ``gcode`` alike (:func:`rigidfold.export.mm_per_unit`);
        None: the input's own length unit, and a unitless input is refused before any
        stage runs when one of them would run.
    stages : tuple of str
        The stages to run (a subset of :data:`STAGES`); the others are ``"not run"``.
    animation : bool
        Write ``unfold.gif`` and ``sim.gif`` (off in sweeps to save time).
    panels : str
        ``"rigid"`` (every panel exactly rigid) or ``"triangulated"``: the joins a
        free-join trial unfolding bends become M/V creases
        (:func:`rigidfold.bending.crease_joins`) before the crease pattern is written,
        folded, simulated and scored.
    unknown : dict of str to str
        Fields whose value is not known, each with the reason; those fields hold None.
        Empty for a pipeline run; :func:`rigidfold.report.load_run` fills it for a
        directory written by ``design`` / ``fold`` / ``simulate`` / ``gcode`` one by one,
        whose files do not record every parameter (or record different ones per stage),
        rather than present a default as what the run used.
    """

    tuck: str = "star"
    scale: float = 0.8
    depth_factor: float = 1.0
    truncation: float = 0.0
    twist: float = 0.0
    digons: bool = False
    fold_limit: float = math.pi
    fit_weight: float = 0.5
    fit: bool = True
    max_iterations: int = 300
    max_seconds: float = 600.0
    thickness_mm: float | None = None
    material: str = "steel"
    vertex_relief_mm: float = 0.0
    sim_mode: str = "kinematic"
    machine: str | None = "laser-grbl"
    scale_mm: float | None = None
    stages: tuple[str, ...] = STAGES
    animation: bool = True
    panels: str = "rigid"
    unknown: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stages", tuple(self.stages))
        object.__setattr__(self, "unknown", dict(self.unknown))
        names = {f.name for f in fields(self)} - {"unknown"}
        for name in self.unknown:
            if name not in names or getattr(self, name) is not None:
                raise InputError(f"unknown parameter {name!r} must be a field holding "
                                 f"None, got {getattr(self, name, '(no such field)')!r}")
        if self.unknown:
            # the known fields are checked as usual: a stand-in for each unknown one
            defaults = PipelineParams()
            type(self)(**{f: getattr(defaults if f in self.unknown else self, f)
                          for f in names})
            return
        if self.panels not in ("rigid", "triangulated"):
            raise InputError(f"panels must be 'rigid' or 'triangulated', got "
                             f"{self.panels!r}")
        unknown = [s for s in self.stages if s not in STAGES]
        if unknown:
            raise InputError(f"unknown stage(s) {unknown}: expected some of {list(STAGES)}")
        if not (0.0 < self.scale <= 1.0):
            raise InputError(f"scale must satisfy 0 < s <= 1, got {self.scale}")
        if not (0.0 < self.fold_limit <= math.pi):
            raise InputError(f"fold_limit must lie in (0, pi] radians, got {self.fold_limit}")
        if self.thickness_mm is not None and not (math.isfinite(self.thickness_mm)
                                                  and self.thickness_mm > 0.0):
            raise InputError(f"thickness must be > 0 mm, got {self.thickness_mm}")
        if not (math.isfinite(self.vertex_relief_mm) and self.vertex_relief_mm >= 0.0):
            raise InputError(f"vertex relief must be >= 0 mm, got {self.vertex_relief_mm}")
        if self.scale_mm is not None and not (math.isfinite(self.scale_mm)
                                              and self.scale_mm > 0.0):
            raise InputError(f"scale_mm must be a positive number of millimetres per "
                             f"pattern unit, got {self.scale_mm}")
        if self.sim_mode not in ("kinematic", "dynamic"):
            raise InputError(f"sim_mode must be 'kinematic' or 'dynamic', got "
                             f"{self.sim_mode!r}")

    def to_json(self) -> dict[str, Any]:
        """Every field, JSON-ready (``stages`` as a list, ``fold_limit`` in radians and
        ``fold_limit_deg``; an unknown field null, its reason in ``unknown``)."""
        out = asdict(self)
        out["stages"] = list(self.stages)
        out["fold_limit_deg"] = (None if self.fold_limit is None
                                 else math.degrees(self.fold_limit))
        return out

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "PipelineParams":
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in doc.items() if k in names}
        if "stages" in kw:
            kw["stages"] = tuple(kw["stages"])
        return cls(**kw)


# ============================================================================ results
@dataclass(frozen=True)
class StageReport:
    """One stage of a run.

    Attributes
    ----------
    name : str
        One of :data:`STAGES`.
    status : str
        ``"passed"``, ``"failed"`` or ``"not run"``.
    message : str
        The stage's own one-line outcome, or why it did not run.
    figures : dict
        The stage's key figures, taken from its result unchanged (see the module notes of
        :mod:`rigidfold.report` for their names and units).
    result : dict or None
        The stage's full JSON summary (its result object's ``to_json()``).
    files : dict
        Files the stage wrote, by role, relative to the output directory.
    seconds : float
        Wall time of the stage.
    """

    name: str
    status: str
    message: str
    figures: dict[str, Any] = field(default_factory=dict)
    result: dict[str, Any] | None = None
    files: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def passed(self) -> bool:
        return self.status == PASSED

    def to_json(self) -> dict[str, Any]:
        return {"status": self.status, "message": self.message, "figures": self.figures,
                "files": dict(self.files), "seconds": self.seconds, "result": self.result}

    @classmethod
    def from_json(cls, name: str, doc: Mapping[str, Any]) -> "StageReport":
        return cls(name, doc["status"], doc["message"], dict(doc.get("figures") or {}),
                   doc.get("result"), dict(doc.get("files") or {}),
                   float(doc.get("seconds", 0.0)))


@dataclass(frozen=True)
class PipelineResult:
    """The outcome of :func:`run_pipeline`: what ``report.json`` holds.

    Attributes
    ----------
    verdict : str
        ``"feasible"`` (every stage that applies ran and passed), ``"infeasible"`` (one
        failed) or ``"incomplete"`` (none failed, some did not run).
    reasons : tuple of str
        Why: failed stages first, then stages that did not run, then passed ones, each
        ``"stage: message"``.
    stages : tuple of StageReport
        In :data:`STAGES` order, every stage present.
    source : str
        The input (file or bundled example).
    kind : str
        ``"surface"``, ``"crease pattern"`` or ``"folded form"``.
    params : PipelineParams
    out_dir : str
    files : dict
        Every file written, by role (relative to ``out_dir``).
    seconds : float
    version : str
        rigidfold's version.
    notes : tuple of str
        What reading the input did, none fatal (an SVG drawing's snapping, joined gaps,
        merged duplicates and slivers): ``report.json["input"]["notes"]``.
    """

    verdict: str
    reasons: tuple[str, ...]
    stages: tuple[StageReport, ...]
    source: str
    kind: str
    params: PipelineParams
    out_dir: str
    files: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    version: str = ""
    notes: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.verdict == FEASIBLE

    def stage(self, name: str) -> StageReport:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def to_json(self) -> dict[str, Any]:
        """``report.json``: ``verdict``, ``reasons``, ``stages`` (each with ``status``)
        first. Lossless: ``PipelineResult.from_json(r.to_json()) == r`` field by field."""
        return _clean({
            "format": "rigidfold-report", "format_version": 1,
            "verdict": self.verdict, "reasons": list(self.reasons),
            "stages": {s.name: s.to_json() for s in self.stages},
            "input": {"source": self.source, "kind": self.kind, "notes": list(self.notes)},
            "params": self.params.to_json(), "out_dir": self.out_dir,
            "files": dict(self.files), "seconds": self.seconds,
            "rigidfold_version": self.version})

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "PipelineResult":
        if doc.get("format") != "rigidfold-report":
            raise InputError("not a rigidfold report (no \"format\": \"rigidfold-report\")")
        stages = tuple(StageReport.from_json(n, doc["stages"][n]) for n in STAGES
                       if n in doc["stages"])
        return cls(doc["verdict"], tuple(doc["reasons"]), stages, doc["input"]["source"],
                   doc["input"]["kind"], PipelineParams.from_json(doc["params"]),
                   doc["out_dir"], dict(doc.get("files") or {}),
                   float(doc.get("seconds", 0.0)), doc.get("rigidfold_version", ""),
                   tuple(doc["input"].get("notes") or ()))


def verdict_of(stages: tuple[StageReport, ...]) -> tuple[str, tuple[str, ...]]:
    """The verdict and its reasons from the stages (module notes)."""
    failed = [s for s in stages if s.status == FAILED]
    # a stage that could not run for its own reason (no thickness given, MuJoCo missing)
    # before one skipped because an earlier stage failed, and the user's own "not
    # requested" last: the first reason is the one to act on
    not_run = sorted((s for s in stages if s.status == NOT_RUN and not not_applicable(s)),
                     key=lambda s: (s.message == NOT_REQUESTED,
                                    s.message.startswith(NEEDS)))
    passed = [s for s in stages if s.status == PASSED]
    reasons = tuple(f"{s.name}: {s.message}" for s in (*failed, *not_run, *passed))
    if failed:
        return INFEASIBLE, reasons
    if not_run or not passed:
        return INCOMPLETE, reasons
    return FEASIBLE, reasons


NOT_APPLICABLE = "does not apply"
NOT_REQUESTED = "not requested"
NEEDS = "needs the "


def not_applicable(s: StageReport) -> bool:
    return s.status == NOT_RUN and s.message.startswith(NOT_APPLICABLE)


_clean = json_ready
