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
    ``machine``, ``lines``, ``paths`` (both counted from the G-code file and its sidecar's
    paths when the sidecar does not hold them: ``rigidfold gcode``'s before
    :func:`rig.gcode.job_sidecar`), ``tool_length_mm`` by assignment,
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
           "gcode_figures", "write_report", "load_run", "recorded_params"]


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

    Reads each stage's own file: ``solve.json`` (design, with its ``development``),
    ``fold.json`` + ``path.fold`` (fold), ``sim.json`` (simulate), ``job.json`` or any
    gcode sidecar (gcode). A stage without its file is ``"not run"``. The params and the
    input are ``report.json``'s when a pipeline run wrote it, and otherwise
    :func:`recorded_params`: what the stages' files record, the rest unknown.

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
    gcode_json = out / "job.json"
    gcode = _read_json(gcode_json)
    if gcode is None:
        for p in sorted(out.glob("*.json")):
            doc = _read_json(p)
            if isinstance(doc, dict) and doc.get("format") == "rigidfold-gcode-sidecar":
                gcode, gcode_json = doc, p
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
        counted = _gcode_counts(gcode, gcode_json)
        lines = "unknown number of" if counted.get("lines") is None else counted["lines"]
        files = {"json": gcode_json.name}
        if gcode_json.with_suffix(".gcode").is_file():
            files = {"gcode": gcode_json.with_suffix(".gcode").name} | files
        stages["gcode"] = StageReport("gcode", PASSED, f"{lines} lines, "
                                      f"{counted.get('path_count')} paths on "
                                      f"{gcode.get('machine')}", gcode_figures(counted),
                                      summary, files)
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
    if _from_pipeline(previous):
        params = PipelineParams.from_json(previous["params"])
        source, kind = previous["input"]["source"], previous["input"]["kind"]
    else:
        params = recorded_params(out, solve, fold, sim, gcode)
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


def _from_pipeline(previous: Mapping[str, Any] | None) -> bool:
    """Whether ``report.json`` was written by a pipeline run (or rebuilt from one): its
    params are then the run's own. A pipeline run takes time (``seconds`` > 0); a report
    rebuilt from stages run one by one has ``seconds`` 0 and may carry ``unknown``."""
    return (previous is not None and float(previous.get("seconds") or 0.0) > 0.0
            and not (previous.get("params") or {}).get("unknown"))


def _gcode_counts(doc: dict[str, Any], sidecar: Path) -> dict[str, Any]:
    """The sidecar with ``lines`` and ``path_count``, for the figures: a sidecar that
    lacks them (``rigidfold gcode``'s before :func:`rig.gcode.job_sidecar`) gets the
    lines of the G-code file beside it (OUT.json -> OUT.gcode) counted, and its
    ``paths``; a count that cannot be made stays None. (The stage's ``result`` stays the
    sidecar as written.)"""
    doc = dict(doc)
    if doc.get("lines") is None:
        program = sidecar.with_suffix(".gcode")
        if program.is_file():
            with program.open("rb") as f:
                doc["lines"] = sum(1 for _ in f)
    if doc.get("path_count") is None and isinstance(doc.get("paths"), list):
        doc["path_count"] = len(doc["paths"])
    return doc


def recorded_params(out: Path, solve: Mapping[str, Any] | None,
                    fold: Mapping[str, Any] | None, sim: Mapping[str, Any] | None,
                    gcode: Mapping[str, Any] | None):
    """The :class:`PipelineParams` of stages run one by one into ``out``, read from what
    each wrote: ``solve.json`` (``input``, ``options``, ``seconds``) and ``pattern.fold``
    (the generator's ``digons``) for design, ``fold.json`` and ``sim.json``
    (``sheet``, ``mode``, ``panels``) and the G-code sidecar (``machine``,
    ``vertex_relief_mm``). A parameter no file records, or that two stages recorded
    differently (``design --fold-limit 170deg`` then ``simulate`` with its default
    180°), is None with the reason in ``unknown``: never a default shown as fact."""
    from .result import PipelineParams

    seen: dict[str, list[tuple[str, Any]]] = {}   # field -> [(where, value)]

    def saw(name: str, where: str, value: Any) -> None:
        if value is not None:
            seen.setdefault(name, []).append((where, value))

    why: dict[str, str] = {}
    pattern_doc = _read_json(out / "pattern.fold") or {}
    if solve is not None:
        inp, opt = solve.get("input") or {}, solve.get("options") or {}
        for name in ("tuck", "scale", "depth_factor", "truncation"):
            saw(name, "design", inp.get(name))
        twist = inp.get("twist", None if inp.get("twist_deg") is None
                        else math.radians(inp["twist_deg"]))
        saw("twist", "design", twist)
        for name in ("fold_limit", "fit_weight", "max_iterations", "fit"):
            saw(name, "design", opt.get(name))
        sec = solve.get("seconds")
        saw("max_seconds", "design", sec.get("max_seconds") if isinstance(sec, Mapping)
            else opt.get("max_seconds"))
        meta = pattern_doc.get("rigidfold:meta")
        generator = (meta.get("generator") if isinstance(meta, dict) else None) or {}
        if generator.get("digons") is False:
            saw("digons", "design", False)
        elif generator.get("digons"):
            why["digons"] = ("digons were inserted; pattern.fold does not record whether "
                             "--digons forced them or the surface has no two-colouring")
    not_run = "design did not run here (no solve.json)"
    for name in ("tuck", "scale", "depth_factor", "truncation", "twist", "fit_weight",
                 "max_iterations", "fit", "max_seconds", "digons"):
        why.setdefault(name, not_run if solve is None else f"solve.json does not record "
                       f"{name}")
    if sim is not None:
        sheet = sim.get("sheet") or {}
        saw("thickness_mm", "simulate", sheet.get("thickness_mm"))
        saw("material", "simulate", sheet.get("material"))
        saw("vertex_relief_mm", "simulate", sheet.get("vertex_relief_mm"))
        saw("sim_mode", "simulate", sim.get("mode"))
        if sheet.get("fold_limit_deg") is not None:
            saw("fold_limit", "simulate", math.radians(sheet["fold_limit_deg"]))
        saw("panels", "simulate", (sim.get("panels") or {}).get("model"))
    for name in ("thickness_mm", "material", "sim_mode"):
        why[name] = "simulate did not run here (no sim.json)"
    if fold is not None:
        saw("panels", "fold", (fold.get("panels") or {}).get("model"))
    if gcode is not None:
        saw("machine", "gcode", gcode.get("machine"))
        saw("vertex_relief_mm", "gcode", gcode.get("vertex_relief_mm"))
    why["machine"] = "gcode did not run here (no G-code sidecar)"
    why["fold_limit"] = "neither design nor simulate ran here"
    why["vertex_relief_mm"] = "neither simulate nor gcode ran here"
    why["panels"] = "neither fold nor simulate ran here"
    ran = ([] if solve is None else ["design"] + (["develop"] if solve.get("development")
                                                  is not None else []))
    ran += [n for n, doc in (("fold", fold), ("simulate", sim), ("gcode", gcode))
            if doc is not None]
    kw: dict[str, Any] = {"stages": tuple(ran)}
    if fold is not None or sim is not None:
        kw["animation"] = any((out / f).is_file() for f in ("unfold.gif", "unfold.mp4",
                                                           "sim.gif"))
    else:
        why["animation"] = "neither fold nor simulate ran here"
    for name, values in seen.items():
        first = values[0][1]
        if all(_same(v, first) for _, v in values[1:]):
            kw[name] = first
        else:
            shown = [(w, f"{math.degrees(v):.6g}°" if name == "fold_limit" else repr(v))
                     for w, v in values]
            why[name] = ("the stages used different values: "
                         + ", ".join(f"{w} {v}" for w, v in shown))
            kw.pop(name, None)
    # --scale-mm means something only for a unitless input; a design's pattern.fold is in
    # millimetres, and a pattern here with a length unit needed none
    from ..export import MM_PER_UNIT

    unit = pattern_doc.get("frame_unit")
    if solve is not None or unit in MM_PER_UNIT:
        kw.setdefault("scale_mm", None)
    else:
        why["scale_mm"] = ("no stage file records the --scale-mm a unitless input was "
                           "sized by")
    unknown = {}
    for name in PipelineParams.__dataclass_fields__:
        if name != "unknown" and name not in kw:
            kw[name] = None
            unknown[name] = why.get(name, f"no stage file here records {name}")
    return PipelineParams(**kw, unknown=unknown)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        try:
            return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
        except (TypeError, ValueError):
            return False
    return a == b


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
