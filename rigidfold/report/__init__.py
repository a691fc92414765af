"""The feasibility report of a run: ``report.json``, ``report.html`` and ``path.glb``.

:func:`write_report` writes the three files of a :class:`rigidfold.pipeline.PipelineResult`;
:func:`load_run` rebuilds that result from the files the stages wrote into a directory
(``rigidfold report DIR``: a pipeline run, or ``design`` / ``fold`` / ``simulate`` /
``gcode`` run one by one into the same directory).

Figures
-------
Each stage's ``figures`` are values copied from the stage's own JSON summary (its result
object's ``to_json()``), never recomputed; the extractors below only pick and rename:

``design``
    ``status``, ``iterations``, ``fitness`` (the solver's fitness d, mm²),
    ``final_residual`` (max |g| per constraint family at the last iteration),
    ``vertex_targets_hausdorff_mm`` (solve.json's ``hausdorff_to_target``: the point-set
    Hausdorff distance between the solved surface vertices and their *target points* —
    the shrunk tessellation's start positions, not the input surface),
    ``fit_to_input_surface`` (:func:`rigidfold.pipeline.fit_to_surface`: the surface
    panels against the *input mesh*, both ways), ``penetrating_pairs``,
    ``violations``, ``fold_angles`` (creases against the limit).
``develop``
    ``status``, ``isometry_error`` (relative), ``angle_sum_residual_rad``,
    ``overlapping_pairs``, ``flipped_faces``, ``sheet_size_mm``.
``fold``
    ``status``, ``final_fraction``, ``keyframes``, ``dof``, ``max_isometry_error``,
    ``max_loop_residual``, ``first_collision`` (``fraction``, ``faces``, ``position``).
``simulate``
    ``verdict``, ``mode``, ``thickness_mm``, ``material``, ``max_loop_error_mm``,
    ``first_clash_fraction``, ``first_clash`` (panels, depth, position),
    ``smallest_clearance_mm`` (over the kinematic samples), ``plastic_moment_nm``,
    ``max_peak_over_plastic`` (dynamic mode).
``gcode``
    ``machine``, ``lines``, ``paths``, ``tool_length_mm`` by assignment,
    ``relief_holes``, ``travel_before_mm`` / ``travel_after_mm``, ``estimated_seconds``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError

__all__ = ["design_figures", "develop_figures", "fold_figures", "simulate_figures",
           "gcode_figures", "write_report", "load_run"]


# ============================================================================ figures
def design_figures(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The design stage's figures from its ``solve.json`` document."""
    hist = doc.get("history") or []
    last = hist[-1] if hist else {}
    inter = doc.get("intersections") or {}
    fa = dict(doc.get("fold_angles") or {})
    fa.pop("crease_angles_deg", None)
    fa.pop("crease_assignment", None)
    return {"status": doc["status"], "iterations": doc.get("iterations"),
            "fitness": doc.get("fitness"),
            "final_residual": dict(last.get("residual") or {}),
            "vertex_targets_hausdorff_mm": doc.get("hausdorff_to_target"),
            "fit_to_input_surface": doc.get("fit_to_input_surface"),
            "penetrating_pairs": inter.get("penetrating"),
            "violations": len(doc.get("violations") or []),
            "fold_angles": fa or None}


def develop_figures(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The develop stage's figures from its :meth:`Development.to_json` document."""
    if "isometry_error" not in doc:
        return {"status": doc.get("status")}
    return {"status": doc["status"], "isometry_error": doc["isometry_error"],
            "angle_sum_residual_rad": doc["angle_sum_residual_rad"],
            "overlapping_pairs": len(doc["overlapping_pairs"]),
            "flipped_faces": len(doc["flipped_faces"]),
            "sheet_size_mm": list(doc["sheet_size"])}


def fold_figures(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The fold stage's figures from its ``fold.json`` (:meth:`FoldReport.to_json`)."""
    fc = doc.get("first_collision")
    return {"status": doc["status"], "final_fraction": doc.get("final_fraction"),
            "keyframes": doc.get("keyframes"), "dof": doc.get("dof"),
            "max_isometry_error": doc.get("max_isometry_error"),
            "max_loop_residual": doc.get("max_loop_residual"),
            "first_collision": None if fc is None else
            {"fraction": fc.get("fraction"), "faces": fc.get("faces"),
             "position": fc.get("position")}}


def simulate_figures(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The simulate stage's figures from its ``sim.json`` (:meth:`SimResult.to_json`)."""
    clear = [s["clearance_mm"] for s in doc.get("steps") or []
             if s.get("clearance_mm") is not None]
    fc = doc.get("first_clash")
    sheet = doc.get("sheet") or {}
    torques = doc.get("torques") or {}
    return {"verdict": doc["verdict"], "mode": doc.get("mode"),
            "thickness_mm": sheet.get("thickness_mm"), "material": sheet.get("material"),
            "vertex_relief_mm": sheet.get("vertex_relief_mm"),
            "max_loop_error_mm": doc.get("max_loop_error_mm"),
            "first_clash_fraction": doc.get("first_clash_fraction"),
            "first_clash_faces": doc.get("first_clash_faces"),
            "first_clash": None if fc is None else
            {k: fc.get(k) for k in ("panels", "depth_mm", "position_mm", "fraction")},
            "smallest_clearance_mm": min(clear) if clear else None,
            "plastic_moment_nm": sheet.get("plastic_moment_nm"),
            "max_peak_over_plastic": torques.get("max_peak_over_plastic")}


def gcode_figures(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The gcode stage's figures from its sidecar (``job.json``)."""
    return {"machine": doc.get("machine"), "lines": doc.get("lines"),
            "paths": doc.get("path_count"),
            "tool_length_mm": doc.get("tool_length_mm"),
            "relief_holes": doc.get("relief_holes"),
            "travel_before_mm": doc.get("travel_before_mm"),
            "travel_after_mm": doc.get("travel_after_mm"),
            "estimated_seconds": doc.get("estimated_seconds"),
            "sheet_size_mm": doc.get("sheet_size_mm")}


# ============================================================================ writing
def write_report(result, out_dir: str | os.PathLike, *, fold=None, crease_pattern=None,
                 folded=None, surface=None) -> dict[str, Path]:
    """Write ``report.json``, ``path.glb`` (when a fold path exists) and ``report.html``
    of ``result`` into ``out_dir``, each atomically; return them by name.

    ``fold`` (FoldReport), ``crease_pattern`` (flat Pattern), ``folded`` (Pattern) and
    ``surface`` (the input Surface) feed the pictures and the 3D view; the figures come
    from ``result`` alone.
    """
    from ..atomic import write_text_atomic

    out = Path(out_dir)
    written = {"json": out / "report.json"}
    write_text_atomic(written["json"], json.dumps(result.to_json(), indent=1,
                                                  allow_nan=False) + "\n")
    if fold is not None:
        from ..gltf import write_path_glb

        write_path_glb(fold.path, out / "path.glb",
                       clash_faces=_clash_faces(fold.first_collision))
        written["glb"] = out / "path.glb"
    from .html import write_html

    write_html(result, out / "report.html", fold=fold, crease_pattern=crease_pattern,
               folded=folded, surface=surface)
    written["html"] = out / "report.html"
    return written


def _clash_faces(first_collision: Mapping[str, Any] | None) -> np.ndarray:
    if not first_collision:
        return np.empty(0, dtype=np.int64)
    return np.unique(np.asarray(first_collision["faces"], dtype=np.int64).ravel())


# ============================================================================ reading
def _read_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read JSON ({err})", str(path)) from None


def load_run(out_dir: str | os.PathLike):
    """Rebuild the :class:`~rigidfold.pipeline.PipelineResult` of the files in ``out_dir``
    and the objects the pictures need.

    Reads ``report.json``'s inputs when present (a pipeline run) and otherwise each
    stage's own file: ``solve.json`` (design, with its ``development``), ``fold.json`` +
    ``path.fold`` (fold), ``sim.json`` (simulate), ``job.json`` or any gcode sidecar
    (gcode). A stage without its file is ``"not run"``.

    Returns
    -------
    result : PipelineResult
    extras : dict
        ``fold`` (a FoldReport rebuilt from ``path.fold`` and ``fold.json``),
        ``crease_pattern``, ``folded`` — for :func:`write_report`.

    Raises
    ------
    InputError
        ``out_dir`` is not a directory or holds no stage file.
    """
    from .. import __version__
    from .result import (FAILED, NOT_RUN, PASSED, STAGES, PipelineParams, PipelineResult,
                         StageReport, verdict_of)

    out = Path(out_dir)
    if not out.is_dir():
        raise InputError("not a directory", str(out))
    previous = _read_json(out / "report.json")
    solve = _read_json(out / "solve.json")
    fold = _read_json(out / "fold.json")
    sim = _read_json(out / "sim.json")
    gcode = _read_json(out / "job.json")
    if gcode is None:
        for p in sorted(out.glob("*.json")):
            doc = _read_json(p)
            if isinstance(doc, dict) and doc.get("format") == "rigidfold-gcode-sidecar":
                gcode = doc
                break
    if not any((solve, fold, sim, gcode)):
        raise InputError("no stage output here (solve.json, fold.json, sim.json or a "
                         "G-code sidecar)", str(out))
    prev_stages = (previous or {}).get("stages", {})

    def keep(name: str) -> StageReport | None:
        if name in prev_stages and prev_stages[name]["status"] == NOT_RUN:
            return StageReport.from_json(name, prev_stages[name])
        return None

    stages: dict[str, StageReport] = {}
    if solve is not None:
        st = PASSED if solve.get("success") else FAILED
        stages["design"] = StageReport(
            "design", st, f"{solve['status']} after {solve.get('iterations')} "
            f"iterations: {solve.get('message', '')}", design_figures(solve),
            {k: v for k, v in solve.items() if k != "development"},
            {"json": "solve.json"} | ({"obj": "folded.obj"} if (out / "folded.obj").is_file()
                                      else {}))
        dev = solve.get("development")
        if dev is not None:
            st = PASSED if dev.get("success") else FAILED
            stages["develop"] = StageReport("develop", st, f"{dev['status']}: "
                                            f"{dev.get('message', '')}",
                                            develop_figures(dev), dev,
                                            {"fold": "pattern.fold"})
    if fold is not None:
        ok = bool(fold.get("success")) and fold.get("first_collision") is None
        stages["fold"] = StageReport("fold", PASSED if ok else FAILED,
                                     f"{fold['status']}: {fold.get('message', '')}",
                                     fold_figures(fold), fold,
                                     {"fold": "path.fold", "json": "fold.json"})
    if sim is not None:
        stages["simulate"] = StageReport("simulate", PASSED if sim.get("success") else
                                         FAILED, sim.get("message", ""),
                                         simulate_figures(sim), sim, {"json": "sim.json"})
    if gcode is not None:
        summary = {k: v for k, v in gcode.items() if k != "paths"}
        stages["gcode"] = StageReport("gcode", PASSED, f"{gcode.get('lines', '?')} lines on "
                                      f"{gcode.get('machine')}", gcode_figures(gcode),
                                      summary, {"json": "job.json"})
    for name in STAGES:
        if name not in stages:
            stages[name] = keep(name) or StageReport(name, NOT_RUN,
                                                     "no output of this stage in "
                                                     f"{out}")
    # keep the stage reports of a pipeline run where the files agree (messages, seconds)
    for name, doc in prev_stages.items():
        if name in stages and stages[name].status == doc["status"] and \
                stages[name].result == doc.get("result"):
            stages[name] = StageReport.from_json(name, doc)
    ordered = tuple(stages[s] for s in STAGES)
    verdict, reasons = verdict_of(ordered)
    if previous is not None:
        params = PipelineParams.from_json(previous["params"])
        source, kind = previous["input"]["source"], previous["input"]["kind"]
    else:
        params = PipelineParams()
        source = str((solve or {}).get("input", {}).get("surface", out))
        kind = "surface" if solve is not None else "crease pattern"
    files = {f"{s.name}.{role}": p for s in ordered for role, p in s.files.items()}
    files.update({"report.json": "report.json", "report.html": "report.html"})
    extras = _load_extras(out, fold)
    extras["surface"] = _surface_of(source) if kind == "surface" else None
    if extras.get("fold") is not None:
        files["path.glb"] = "path.glb"
    result = PipelineResult(verdict, reasons, ordered, source, kind, params, str(out),
                            files, float((previous or {}).get("seconds", 0.0)),
                            __version__,
                            tuple((previous or {}).get("input", {}).get("notes") or ()))
    return result, extras


def _surface_of(source: str):
    """The input surface again, for the report's picture: a bundled example from its full
    spec (``example:NAME:k=v,...``) or a mesh file that is still there; else None."""
    try:
        if source.startswith("example:"):
            from ..examples import example

            return example(source[len("example:"):])
        if Path(source).is_file():
            from ..mesh import load_surface

            return load_surface(source)
    except InputError:
        return None
    return None


def _load_extras(out: Path, fold_doc: Mapping[str, Any] | None) -> dict[str, Any]:
    """The fold path (as a FoldReport), the folded form and the crease pattern, from
    ``path.fold`` and ``pattern.fold`` when present."""
    from ..foldfile import frame_to_pattern, read_fold

    extras: dict[str, Any] = {"fold": None, "crease_pattern": None, "folded": None}
    if (out / "pattern.fold").is_file():
        doc = read_fold(out / "pattern.fold")
        extras["folded"] = frame_to_pattern(doc.frame(None), source=doc.source)
        for k in range(doc.n_frames):
            if "creasePattern" in doc.frame_classes(k):
                cp = frame_to_pattern(doc.frame(k), source=doc.source)
                extras["crease_pattern"] = cp.replace(
                    edges_assignment=extras["folded"].edges_assignment)
                break
    if fold_doc is not None and (out / "path.fold").is_file():
        extras["fold"] = _fold_report_from_files(out / "path.fold", fold_doc)
        if extras["crease_pattern"] is None:
            p = extras["fold"].path
            flat = int(np.argmin(np.abs(p.fold_angles).max(axis=1)))
            extras["crease_pattern"] = p.pattern.with_coords(p.coords[flat])
    return extras


def _fold_report_from_files(path_fold: Path, fold_doc: Mapping[str, Any]):
    """A FoldReport-like view of ``path.fold`` (keyframes) and ``fold.json``."""
    from types import SimpleNamespace

    from ..foldfile import frame_to_pattern, read_fold

    doc = read_fold(path_fold)
    top = frame_to_pattern(doc.frame(None), source=doc.source)
    coords, angles, fraction = [], [], []
    for i in range(1, doc.n_frames):                 # frame 0 is the top level
        frame = doc.frame(i)
        if not str(frame.get("frame_title", "")).startswith("keyframe"):
            continue
        fp = frame_to_pattern(frame, source=doc.source)
        coords.append(fp.vertices_coords)
        angles.append(top.with_coords(fp.vertices_coords).fold_angles)
        fraction.append(_frame_fraction(frame))
    if len(coords) < 1:
        raise InputError("no keyframes (frames titled 'keyframe k: ...')", str(path_fold))
    coords_a, fraction = np.array(coords), np.array(fraction)
    path = SimpleNamespace(pattern=top, coords=coords_a, fold_angles=np.array(angles),
                           fraction=fraction, n_keyframes=len(coords))
    return SimpleNamespace(path=path, first_collision=fold_doc.get("first_collision"),
                           status=fold_doc.get("status"))


def _frame_fraction(frame: Mapping[str, Any]) -> float:
    """The path fraction of a keyframe from its title ``"keyframe k: 12.34 %"``."""
    title = str(frame.get("frame_title", ""))
    try:
        return float(title.rsplit(":", 1)[1].strip().rstrip("%").strip()) / 100.0
    except (IndexError, ValueError):
        return math.nan
