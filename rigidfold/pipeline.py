"""The whole chain in one call: design → develop → fold → simulate → gcode → report.

:func:`run_pipeline` is the library entry point behind ``rigidfold pipeline`` (and the
unit of work of design sweeps): a pure function of its inputs — a source, a frozen
:class:`PipelineParams` and an output directory — with no global state. It runs each
stage's own entry function (:func:`rigidfold.tessellate.tessellate`,
:func:`rigidfold.solve.solve`, :func:`rigidfold.develop.develop`,
:func:`rigidfold.motion_collisions.fold_with_collisions`, :func:`sim.simulate`,
:func:`rig.toolpath.build_job` / :func:`rig.gcode.gcode_program`), writes the files each
stage's own command writes, and gathers the stages' JSON summaries, unchanged, into one
:class:`PipelineResult` (``report.json``).

Stages
------
``design``
    Tessellate the surface and solve (surfaces only). Passed when the solve converged.
    Its figures add the *fit to the input surface*: distances between the folded form's
    surface panels and the input mesh, both ways (:func:`fit_to_surface`).
``develop``
    Lay the folded form flat (surfaces only). Passed when the development is valid.
``fold``
    The rigid folding path with global collision checks: folded form → flat for a
    surface or a folded-form FOLD file; flat → target for a crease pattern (FOLD with
    ``edges_foldAngle`` or an Origami Simulator SVG). Passed when the path reached its
    target (or the closest rigid state) without a collision.
``simulate``
    MuJoCo thick panels along **the fold stage's path** (flat → folded; not a path of
    its own), needs ``thickness_mm``. Passed when the verdict is feasible.
``gcode``
    The crease pattern as G-code for ``machine``. Passed when the job was built.

``simulate`` and ``gcode`` take the sheet at one size in mm: the input's length unit
(a FOLD file's ``frame_unit``; SVGs and surfaces are in mm) or, for a unitless FOLD file,
``scale_mm`` (:func:`rigidfold.export.mm_per_unit`). A unitless input that one of them
would need without ``scale_mm`` is bad input, refused before anything is written.

A stage that cannot run (not requested, not applicable to the input, an earlier stage it
needs failed, a missing extra) is ``"not run"`` with its reason, never passed. The
verdict is ``"feasible"`` only when every stage that applies to the input ran and
passed; ``"infeasible"`` when one failed; else ``"incomplete"``.

Like the CLI, the pipeline sits above the stages: it imports ``sim`` and ``rig`` lazily,
inside the stages that need them (``rigidfold`` itself never imports them at import time).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from numpy.typing import NDArray

from .errors import InputError, RigidfoldError
from .report.result import (FAILED, NEEDS, NOT_APPLICABLE, NOT_REQUESTED, NOT_RUN, PASSED,
                            STAGES, PipelineParams, PipelineResult, StageReport, _clean,
                            not_applicable, verdict_of)

__all__ = ["STAGES", "PipelineParams", "StageReport", "PipelineResult", "run_pipeline",
           "fit_to_surface", "input_kind"]

Progress = Callable[[Mapping[str, Any]], None]
FloatArray = NDArray[np.float64]


# ============================================================================ fit figure
def fit_to_surface(folded, surface, *, samples_per_edge: int = 4) -> dict[str, Any]:
    """Distances between the folded form's surface panels and the input surface, both ways.

    Parameters
    ----------
    folded : Pattern
        The solved folded form; its faces with role ``surface`` are measured.
    surface : Surface
        The input surface (same unit).
    samples_per_edge : int
        Each triangle (of either mesh) is sampled on a barycentric grid of this many
        intervals per side (vertices included), so the figures are deterministic.

    Returns
    -------
    dict
        ``panels_to_input_mm`` and ``input_to_panels_mm`` (``max``, ``mean``, ``rms``:
        distance from sample points of one to the closest point of the other, through
        ``trimesh.proximity.closest_point``), ``hausdorff_mm`` (the larger maximum),
        ``samples`` per direction, ``unit``.

    Notes
    -----
    ``input_to_panels`` also sees the gaps between the shrunk surface panels (where the
    tucks fold behind): a point of the input surface above a gap is as far from the
    panels as the gap is wide.
    """
    import trimesh

    sel = np.asarray(folded.faces_role) == "surface"
    if not sel.any():
        raise InputError("the folded form has no surface panels to compare")
    panels = trimesh.Trimesh(folded.vertices_coords, folded.faces_vertices[sel],
                             process=False)
    tri, _ = surface.triangles()
    target = trimesh.Trimesh(surface.vertices, tri, process=False)
    a = _grid_samples(panels.triangles, samples_per_edge)
    b = _grid_samples(target.triangles, samples_per_edge)
    d_ab = trimesh.proximity.closest_point(target, a)[1]
    d_ba = trimesh.proximity.closest_point(panels, b)[1]

    def stats(d: FloatArray) -> dict[str, float]:
        return {"max": float(d.max()), "mean": float(d.mean()),
                "rms": float(np.sqrt(np.mean(d ** 2)))}

    return {"panels_to_input_mm": stats(d_ab), "input_to_panels_mm": stats(d_ba),
            "hausdorff_mm": float(max(d_ab.max(), d_ba.max())),
            "samples": {"panels": int(a.shape[0]), "input": int(b.shape[0])},
            "unit": folded.meta.get("unit", "mm")}


def _grid_samples(T: FloatArray, n: int) -> FloatArray:
    """Points of the triangles (F, 3, 3) on a barycentric grid with n intervals a side."""
    ij = np.array([(i, j) for i in range(n + 1) for j in range(n + 1 - i)], dtype=float)
    w = np.column_stack([ij[:, 0], ij[:, 1], n - ij.sum(axis=1)]) / n     # (S, 3)
    P = np.einsum("sk,fkd->fsd", w, T).reshape(-1, 3)
    return np.unique(np.round(P, 12), axis=0)


# ============================================================================ inputs
def input_kind(source: Any) -> str:
    """``"surface"`` (a mesh file or a :class:`~rigidfold.mesh.Surface`), ``"crease
    pattern"`` (SVG, flat FOLD) or ``"folded form"`` (3D FOLD); by suffix and, for FOLD,
    by the top level's coordinates."""
    from .mesh import Surface

    if isinstance(source, Surface):
        return "surface"
    p = str(source).lower()
    if p.endswith(".svg"):
        return "crease pattern"
    if p.endswith(".fold"):
        from .foldfile import frame_to_pattern, read_fold

        top = frame_to_pattern(read_fold(source).frame(None), source=str(source))
        return "folded form" if _is_3d(top.vertices_coords) else "crease pattern"
    return "surface"


def _is_3d(X: FloatArray) -> bool:
    span = float(np.ptp(X, axis=0).max(initial=0.0)) if X.size else 0.0
    return float(np.abs(X[:, 2]).max(initial=0.0)) > 1e-9 * max(span, 1e-300)


def _source_name(source: Any) -> str:
    from .mesh import Surface

    if isinstance(source, Surface):
        m = source.meta
        if m.get("example") and isinstance(m.get("params"), Mapping):
            # the full spec, so that the report names a reproducible input
            spec = ",".join(f"{k}={v}" for k, v in m["params"].items())
            return f"example:{m['example']}" + (f":{spec}" if spec else "")
        return str(m.get("source") or m.get("name") or "surface")
    return str(source)


@dataclass
class _Sheet:
    """What the fold, simulate and gcode stages start from."""

    folded: Any = None            # Pattern: the folded form (surface / folded form input)
    crease_pattern: Any = None    # Pattern: flat, with the folded form's assignment
    target: FloatArray | None = None   # radians, valley > 0 (crease patterns)
    drawn: bool = False           # from an SVG drawing (regularised: rigid panels too)
    notes: tuple[str, ...] = ()   # what reading the drawing did (snapping, merges)


# ============================================================================ the run
def run_pipeline(source: Any, params: PipelineParams, out_dir: str | os.PathLike,
                 progress: Progress | None = None) -> PipelineResult:
    """Run the stages on ``source`` and write every output and the report into ``out_dir``.

    Parameters
    ----------
    source : str, PathLike or Surface
        A surface mesh file (OBJ, OFF, PLY, STL, GLB) or a :class:`rigidfold.mesh.Surface`
        (e.g. :func:`rigidfold.examples.example`), which go through ``design``; or a
        crease pattern (Origami Simulator SVG, flat FOLD with ``edges_foldAngle``) or a
        folded form (3D FOLD with a ``creasePattern`` frame), which start at ``fold``.
    params : PipelineParams
        Design, fold, simulate and gcode options and the stages to run.
    out_dir : str or PathLike
        Created if missing. Receives the stage files (``pattern.fold``,
        ``crease_pattern.svg|dxf|pdf``, ``solve.json``, ``folded.obj``, ``path.fold``,
        ``fold.json``, ``unfold.gif``, ``sim.json``, ``model.xml``, ``sim.gif``,
        ``job.gcode``, ``job.json``) and ``report.json``, ``report.html``, ``path.glb``,
        each written atomically.
    progress : callable, optional
        Called with ``{"stage": name, "event": "start" | "done", ...}`` around each
        stage and with the solver's per-iteration records (``"stage": "design"``).

    Returns
    -------
    PipelineResult
        Its ``to_json()`` is ``report.json``. A failing stage is a result (verdict
        ``"infeasible"``, the stage ``"failed"`` with its message), not an exception.

    Raises
    ------
    InputError
        The source cannot be read (missing, malformed, not a disk...), the material or
        machine is unknown, or the sheet's size in mm is unknown to a stage that needs
        it (a unitless FOLD file without ``scale_mm``; a ``scale_mm`` that contradicts
        the input's unit): nothing is written. (A stage that refuses what an earlier
        stage produced is a failed stage, with the error as its message.)

    Examples
    --------
    >>> from rigidfold.examples import example
    >>> r = run_pipeline(example("dome:n=3"), PipelineParams(thickness_mm=0.5),
    ...                  "build/dome")                                  # doctest: +SKIP
    >>> r.verdict, r.stage("simulate").status                           # doctest: +SKIP
    ('feasible', 'passed')
    """
    from . import __version__

    t_run = time.perf_counter()
    started = time.time()
    emit = progress or (lambda record: None)
    kind = input_kind(source)
    name = _source_name(source)
    sheet = _Sheet()
    surface = None
    if kind == "surface":
        from .mesh import Surface, load_surface

        surface = source if isinstance(source, Surface) else load_surface(source)
    else:
        sheet = _read_sheet(source, kind)
    _check_options(params)
    _check_scale(sheet, params, kind, name)
    from .atomic import make_output_dir

    # a file in the way or a folder that cannot be made: one error naming it (it was a
    # traceback, exit 1)
    out = make_output_dir(out_dir)
    reports: dict[str, StageReport] = {}
    ctx: dict[str, Any] = {}

    def run(stage: str, body: Callable[[], StageReport], needs: tuple[str, ...] = (),
            applies: bool = True, why_not: str = "") -> None:
        if not applies:
            reports[stage] = StageReport(stage, NOT_RUN, f"{NOT_APPLICABLE} to a {kind}: "
                                         f"{why_not}")
            return
        if stage not in params.stages:
            reports[stage] = StageReport(stage, NOT_RUN, NOT_REQUESTED)
            return
        for n in needs:
            if n in reports and reports[n].status != PASSED and not not_applicable(
                    reports[n]):
                why = ("failed" if reports[n].status == FAILED
                       else f"did not run ({reports[n].message})")
                reports[stage] = StageReport(stage, NOT_RUN,
                                             f"{NEEDS}{n} stage, which {why}")
                return
        emit({"stage": stage, "event": "start"})
        t0 = time.perf_counter()
        try:
            rep = body()
        except RigidfoldError as err:       # the stage refused its input: a failed stage
            rep = StageReport(stage, FAILED, f"error: {err}")
        rep = StageReport(rep.name, rep.status, rep.message, rep.figures, rep.result,
                          rep.files, time.perf_counter() - t0)
        reports[stage] = rep
        emit({"stage": stage, "event": "done", "status": rep.status,
              "message": rep.message, "seconds": rep.seconds})

    is_surface = kind == "surface"
    run("design", lambda: _design(surface, params, out, ctx, emit), applies=is_surface,
        why_not="it starts at folding")
    if is_surface and "solved" in ctx:
        sheet.folded = ctx["solved"]
    run("develop", lambda: _develop(sheet, params, out, ctx), needs=("design",),
        applies=is_surface, why_not="it starts at folding")
    run("fold", lambda: _fold(sheet, params, out, ctx), needs=("design", "develop"))
    if params.thickness_mm is None and "simulate" in params.stages:
        reports["simulate"] = StageReport("simulate", NOT_RUN,
                                          "no sheet thickness given (--thickness)")
    else:
        run("simulate", lambda: _simulate(sheet, params, out, ctx), needs=("fold",))
    if params.machine is None and "gcode" in params.stages:
        reports["gcode"] = StageReport("gcode", NOT_RUN, "no machine given (--machine)")
    else:
        run("gcode", lambda: _gcode(sheet, params, out, ctx), needs=("design", "develop"))
    stages = tuple(reports[s] for s in STAGES)
    _remove_stale(out, stages, started, source)
    verdict, reasons = verdict_of(stages)
    files = {f"{s.name}.{role}": path for s in stages for role, path in s.files.items()}
    files.update({"report.json": "report.json", "report.html": "report.html"})
    if "fold" in ctx:
        files["path.glb"] = "path.glb"
    result = PipelineResult(verdict, reasons, stages, name, kind, params, str(out),
                            files, time.perf_counter() - t_run, __version__, sheet.notes)
    emit({"stage": "report", "event": "start"})
    from .report import write_report

    write_report(result, out, fold=ctx.get("fold"), crease_pattern=sheet.crease_pattern,
                 folded=sheet.folded, surface=surface)
    emit({"stage": "report", "event": "done", "status": verdict, "message": reasons[0]
          if reasons else "", "seconds": 0.0})
    return result


#: The files each stage writes (``rigidfold report`` reads them back).
STAGE_FILES = {"design": ("solve.json", "folded.obj"),
               "develop": ("pattern.fold", "crease_pattern.svg", "crease_pattern.dxf",
                           "crease_pattern.pdf"),
               "fold": ("path.fold", "fold.json", "unfold.gif", "unfold.mp4", "path.glb"),
               "simulate": ("sim.json", "model.xml", "sim.gif"),
               "gcode": ("job.gcode", "job.json")}


def _remove_stale(out: Path, stages: tuple[StageReport, ...], started: float,
                  source: Any) -> None:
    """Remove what an earlier run into ``out`` left of the stages that did not run now
    (files older than this run, never the source), so that ``rigidfold report`` never
    reads another run's stage as this run's."""
    src = Path(str(source)).resolve() if not hasattr(source, "vertices") else None
    for s in stages:
        if s.status != NOT_RUN:
            continue
        for name in STAGE_FILES[s.name]:
            p = out / name
            if p.is_file() and p.stat().st_mtime < started and p.resolve() != src:
                p.unlink()


def _check_options(params: PipelineParams) -> None:
    """Unknown material or machine: bad input, found before anything is written."""
    if "simulate" in params.stages and params.thickness_mm is not None:
        try:
            from sim.materials import material
        except ImportError:
            return                       # no sim extra: the stage says so ("not run")
        material(params.material)
    if "gcode" in params.stages and params.machine is not None:
        from rig.profiles import load_profile

        load_profile(params.machine)


def _sized_stages(params: PipelineParams) -> list[str]:
    """The stages of this run that need the sheet's size in mm."""
    return [s for s, given in (("simulate", params.thickness_mm is not None),
                               ("gcode", params.machine is not None))
            if s in params.stages and given]


def _check_scale(sheet: _Sheet, params: PipelineParams, kind: str, name: str) -> None:
    """The sheet's size in mm, as ``simulate`` and ``gcode`` will both take it
    (:func:`rigidfold.export.mm_per_unit` of the input's unit, or ``scale_mm``): a
    unitless input without ``scale_mm`` or a ``scale_mm`` that contradicts the input's
    unit is bad input, found before anything is written (not a failed stage)."""
    if kind == "surface":
        if params.scale_mm is not None:
            raise InputError(f"scale_mm (--scale-mm) is the millimetres per unit of a "
                             f"unitless FOLD file; a surface is designed in mm, got "
                             f"scale_mm = {params.scale_mm!r}", name)
        return
    stages = _sized_stages(params)
    if not stages or sheet.crease_pattern is None:
        return
    from .export import mm_per_unit

    try:
        mm_per_unit(sheet.crease_pattern, params.scale_mm)
    except InputError as err:
        raise InputError(f"{err.message} (needed by the {' and '.join(stages)} "
                         f"stage{'s' if len(stages) > 1 else ''})", name) from None


def _rel(out: Path, path: Path) -> str:
    return os.path.relpath(path, out)


def _read_sheet(source: Any, kind: str) -> _Sheet:
    """The crease pattern (and folded form) of a crease-pattern or folded-form input."""
    src = str(source)
    try:
        if src.lower().endswith(".svg"):
            from .sheetinput import read_drawing

            # regularised as `rigidfold import` does: exactly rigid panels after it
            imp, pattern, target, _ = read_drawing(src)
            return _Sheet(None, pattern, target, True, tuple(imp.warnings))
        from .export import crease_pattern_of
        from .foldfile import frame_fold_angles_deg, frame_to_pattern, read_fold

        doc = read_fold(src)
        top = frame_to_pattern(doc.frame(None), source=doc.source)
        if top.n_faces == 0:
            raise InputError("the top level has no faces")
        if kind == "crease pattern":
            deg = frame_fold_angles_deg(doc.frame(None), top)
            if deg is None:
                raise InputError("a flat crease pattern needs edges_foldAngle (its target "
                                 "fold angles) to be folded")
            return _Sheet(None, top, np.radians(np.nan_to_num(deg, nan=0.0)), False)
        cp, dev = crease_pattern_of(doc, top, src)
        if dev is not None and not dev.success:
            raise InputError(f"its development is not valid ({dev.status.value}): "
                             f"{dev.message}")
        if cp.n_edges != top.n_edges or not np.array_equal(cp.edges_vertices,
                                                           top.edges_vertices):
            raise InputError("the creasePattern frame has another topology than the "
                             "folded form")
        return _Sheet(top, cp.replace(edges_assignment=top.edges_assignment), None, False)
    except InputError as err:
        raise err.at(src) from None


# ---------------------------------------------------------------------------- design
def _design(surface, params: PipelineParams, out: Path, ctx: dict,
            emit: Progress) -> StageReport:
    from .atomic import write_text_atomic
    from .solve import SolveOptions, solve
    from .tessellate import tessellate

    initial = tessellate(surface, tuck=params.tuck, scale=params.scale,
                         depth_factor=params.depth_factor,
                         digons=True if params.digons else None,
                         truncation=params.truncation, twist=params.twist)
    options = SolveOptions(fold_limit=params.fold_limit, fit_weight=params.fit_weight,
                           max_iterations=params.max_iterations,
                           max_seconds=params.max_seconds, fit=params.fit)
    result = solve(initial, options, progress=lambda rec: emit({"stage": "design", **rec}))
    solved = result.pattern.replace(meta={**result.pattern.meta,
                                          "solve": {"status": result.status.value,
                                                    "message": result.message}})
    ctx["initial"], ctx["solved"], ctx["solve"] = initial, solved, result
    doc = result.to_json()
    doc["fit_to_input_surface"] = fit_to_surface(solved, surface)
    doc["input"] = {"surface": _source_name(surface), "tuck": params.tuck,
                    "scale": params.scale, "depth_factor": params.depth_factor,
                    "truncation": params.truncation, "twist": params.twist,
                    "pattern": {"vertices": initial.n_vertices, "faces": initial.n_faces,
                                "edges": initial.n_edges}}
    doc["fold_angles"] = fold_angle_stats(solved, params.fold_limit)
    write_text_atomic(out / "solve.json", json.dumps(_clean(doc), indent=2) + "\n")
    ctx["solve_doc"] = doc
    from .export import export_mesh

    export_mesh(result.pattern, out / "folded.obj")
    files = {"json": "solve.json", "obj": "folded.obj"}
    from .report import design_figures

    status = PASSED if result.success else FAILED
    return StageReport("design", status, f"{result.status.value} after {result.nit} "
                       f"iterations: {result.message}", design_figures(doc), doc, files)


def fold_angle_stats(folded, fold_limit: float) -> dict[str, Any]:
    """Fold angles of the creases (M, V) of a folded form against the fold limit (deg):
    ``max_abs_deg``, ``limit_deg``, ``margin_deg`` (limit − max), ``near_limit`` (creases
    within 1° of it), ``against_assignment`` (M folded as valley or V as mountain),
    ``creases``, and every crease's angle as ``crease_angles_deg`` (for the histogram)."""
    a = np.asarray(folded.edges_assignment)
    creases = np.isin(a, ("M", "V")) & (folded.edges_faces[:, 1] >= 0)
    rho = np.degrees(folded.fold_angles[creases])
    lim = math.degrees(fold_limit)
    against = ((a[creases] == "M") & (rho > 1e-9)) | ((a[creases] == "V") & (rho < -1e-9))
    mx = float(np.abs(rho).max(initial=0.0))
    return {"creases": int(creases.sum()), "max_abs_deg": mx, "limit_deg": lim,
            "margin_deg": lim - mx, "near_limit": int((np.abs(rho) > lim - 1.0).sum()),
            "against_assignment": int(against.sum()),
            "crease_angles_deg": rho.tolist(),
            "crease_assignment": a[creases].tolist()}


# ---------------------------------------------------------------------------- develop
def _develop(sheet: _Sheet, params: PipelineParams, out: Path, ctx: dict) -> StageReport:
    from .develop import develop
    from .export import flat_noise_zeroed, write_design_fold, write_dxf, write_pdf
    from .foldfile import write_fold
    from .svgwrite import write_svg

    solved, initial, result = ctx["solved"], ctx["initial"], ctx["solve"]
    title = ("solved folded form" if result.success
             else f"NOT VALID ({result.status.value}): {result.message}")
    if params.panels == "triangulated" and result.success:
        # the joins its unfolding bends become creases before anything is written
        # from the design: the crease pattern, the fold, the simulation, the G-code
        solved = _crease_joins(sheet, ctx, dict(pattern=solved, to=0.0))
    def record(development: dict[str, Any]) -> None:
        # solve.json carries the development, as `rigidfold design` writes it
        from .atomic import write_text_atomic

        doc = {**ctx["solve_doc"], "development": development}
        write_text_atomic(out / "solve.json", json.dumps(_clean(doc), indent=2) + "\n")

    try:
        dev = develop(solved)
    except InputError as err:
        record({"status": "not developable", "success": False, "message": str(err)})
        write_fold(out / "pattern.fold", solved, frame_classes=("foldedForm",),
                   frames=[(initial, ("foldedForm", "rigidfold:initialEstimate"),
                            "initial estimate (before solving)")], title=title)
        return StageReport("develop", FAILED, f"not developable: {err}", {},
                           {"status": "not developable", "message": str(err)},
                           {"fold": "pattern.fold"})
    cp = dev.pattern
    write_design_fold(out / "pattern.fold", solved, cp, initial, title=title)
    angles = flat_noise_zeroed(np.degrees(solved.fold_angles), cp.edges_assignment)
    a = cp.edges_assignment
    against = ((a == "M") & (angles > 0)) | ((a == "V") & (angles < 0))
    write_svg(out / "crease_pattern.svg", cp, fold_angles_deg=None if against.any()
              else angles)
    write_dxf(out / "crease_pattern.dxf", cp)
    write_pdf(out / "crease_pattern.pdf", cp, title=_source_name(solved.meta.get("source")
                                                                 or "crease pattern"))
    ctx["development"] = dev
    record(dev.to_json())
    if dev.success:
        sheet.crease_pattern = cp.replace(edges_assignment=solved.edges_assignment)
    doc = dev.to_json()
    from .report import develop_figures

    files = {"fold": "pattern.fold", "svg": "crease_pattern.svg",
             "dxf": "crease_pattern.dxf", "pdf": "crease_pattern.pdf"}
    return StageReport("develop", PASSED if dev.success else FAILED,
                       f"{dev.status.value}: {dev.message}", develop_figures(doc), doc,
                       files)


def _crease_joins(sheet: _Sheet, ctx: dict, run: dict) -> Any:
    """``--panels triangulated``: the joins a free-join trial of the fold ``run`` bends
    made creases (:func:`rigidfold.bending.crease_joins`) in the sheet's folded form and
    crease pattern alike (one topology); what was done in ``ctx["panels"]``. Returns the
    pattern the fold runs on."""
    from .bending import crease_joins, panels_entry

    joined = crease_joins(run["pattern"], to=run.get("to", 0.0), target=run.get("target"),
                          start=run.get("start"), options=run.get("options"))
    entry, sentence = panels_entry(joined)
    ctx["panels"] = {**entry, "sentence": sentence}
    if isinstance(joined, str):
        return run["pattern"]
    letters = joined.pattern.edges_assignment
    for name in ("folded", "crease_pattern"):
        p = getattr(sheet, name)
        if p is not None:
            setattr(sheet, name, p.replace(edges_assignment=letters))
    if "solved" in ctx:
        ctx["solved"] = joined.pattern
    return joined.pattern


# ---------------------------------------------------------------------------- fold
def _fold(sheet: _Sheet, params: PipelineParams, out: Path, ctx: dict) -> StageReport:
    from . import motion as K
    from .motion_collisions import fold_with_collisions, write_fold_outputs

    from .bending import bending_json, bending_summary, got_there, panel_bending

    if sheet.folded is not None:
        run = dict(pattern=sheet.folded, to=0.0)     # as `rigidfold fold` does
        top, classes = None, ("foldedForm",)
    else:
        run = dict(pattern=sheet.crease_pattern, to=1.0, start="flat",
                   options=K.FoldOptions(fold_limit=params.fold_limit),  # rigid panels
                   target=np.clip(sheet.target, -params.fold_limit, params.fold_limit))
        top, classes = np.degrees(sheet.target), ("creasePattern",)
    if params.panels == "triangulated" and "panels" not in ctx:
        # a crease pattern or folded form given: creased here (a design's were creased
        # before its crease pattern was written, in _develop)
        run["pattern"] = _crease_joins(sheet, ctx, run)
    rep = fold_with_collisions(**run)
    # as `rigidfold fold` judges it: the target, the closest rigid state, or (folding a
    # crease pattern up) as far as the fold limit allows, without a collision
    ok = rep.first_collision is None and got_there(rep.path)
    message = f"{rep.status.value}: {rep.message}"
    panels = ctx.get("panels", {"model": "rigid"})
    extra = {"panels": panels}
    if "sentence" in panels:
        message = f"{panels['sentence']}; {message}"
    if not ok and rep.first_collision is None and params.panels == "rigid":
        bending = panel_bending(**run)      # as `rigidfold fold`: a diagnosis
        extra.update(bending_json(bending))
        summary = bending_summary(bending)
        if summary is not None:
            message += "; panels allowed to bend (a diagnosis, the verdict stands): " \
                + summary
            if any(b.reached for b in bending if b.model == "free joins"):
                message += "; --panels triangulated creases those joins"
    written = write_fold_outputs(rep, out, top_fold_angles_deg=top, frame_classes=classes,
                                 extra_json=extra) \
        if params.animation else _write_fold_without_animation(rep, out, top, classes, extra)
    ctx["fold"] = rep
    doc = rep.to_json()
    doc.update(extra or {})
    from .report import fold_figures

    files = {k: _rel(out, Path(v)) for k, v in written.items()}
    return StageReport("fold", PASSED if ok else FAILED, message, fold_figures(doc), doc,
                       files)


def _write_fold_without_animation(rep, out: Path, top, classes, extra=None
                                  ) -> dict[str, Path]:
    from .atomic import write_text_atomic
    from .foldfile import write_fold

    path = rep.path
    frames = [(path.coords[k], ("foldedForm",), f"keyframe {k}: {100 * path.fraction[k]:.2f} %")
              for k in range(path.n_keyframes)]
    write_fold(out / "path.fold", path.pattern, frames=frames, frame_classes=classes,
               title="rigidfold fold path", fold_angles_deg=top)
    doc = rep.to_json()
    doc.update(extra or {})
    write_text_atomic(out / "fold.json", json.dumps(_clean(doc), indent=2) + "\n")
    return {"fold": out / "path.fold", "json": out / "fold.json"}


# ---------------------------------------------------------------------------- simulate
def _simulate(sheet: _Sheet, params: PipelineParams, out: Path, ctx: dict) -> StageReport:
    try:
        from sim._mujoco import require_mujoco

        require_mujoco()
    except (ImportError, RigidfoldError) as err:
        return StageReport("simulate", NOT_RUN, f"MuJoCo is not available ({err})")
    from sim.materials import Sheet, material
    from sim.model import ModelOptions
    from sim.paths import path_from_states
    from sim.simulate import SimOptions, simulate

    from .atomic import write_text_atomic
    from .export import pattern_in_mm

    rep = ctx["fold"]
    cp = sheet.crease_pattern
    rho = np.asarray(rep.path.fold_angles)
    if sheet.folded is not None:
        rho = rho[::-1]                 # the fold ran folded -> flat; MuJoCo folds the sheet
        target = rho[-1]                # the solved design's own fold angles
    else:
        target = np.clip(sheet.target, -params.fold_limit, params.fold_limit)
    # measured against the fold asked for, not the path's own end: a path that stopped
    # short of it ends below 1 and the simulation says so
    path = path_from_states(cp, rho, target=target, rigid="JF",
                            source="fold stage (path.fold)", status=rep.path.status.value,
                            message=f"{rep.path.n_keyframes} keyframes of the fold stage's "
                                    "path, densified")
    mat = material(params.material)
    sim_sheet = Sheet(thickness_mm=params.thickness_mm, material=mat,
                      fold_limit=params.fold_limit)
    opts = SimOptions(mode=params.sim_mode, stiff_panels=False,
                      model=ModelOptions(vertex_relief_mm=params.vertex_relief_mm))
    # the path is fold angles (any scale); the model is the sheet in mm, as gcode cuts it
    result, sm, run = simulate(pattern_in_mm(cp, params.scale_mm), sim_sheet, path=path,
                               options=opts)
    doc = result.to_json()
    # the facets of the clashing panels, so that the report marks them on the form and
    # on the crease pattern (panels are MuJoCo bodies: sm.faces_panel maps facets to them)
    clash = result.first_clash
    doc["first_clash_faces"] = [] if clash is None else np.flatnonzero(
        np.isin(sm.faces_panel, list(clash["panels"]))).tolist()
    write_text_atomic(out / "sim.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    write_text_atomic(out / "model.xml", sm.to_xml())
    files = {"json": "sim.json", "mjcf": "model.xml"}
    if params.animation:
        from sim.animation import write_result_gif

        write_result_gif(result, sm, run, out / "sim.gif",
                            title=f"{params.thickness_mm:g} mm {mat.name}: "
                                  f"{result.verdict.value}")
        files["gif"] = "sim.gif"
    ctx["simulate"] = result
    from .report import simulate_figures

    return StageReport("simulate", PASSED if result.success else FAILED, result.message,
                       simulate_figures(doc), doc, files)


# ---------------------------------------------------------------------------- gcode
def _gcode(sheet: _Sheet, params: PipelineParams, out: Path, ctx: dict) -> StageReport:
    if sheet.crease_pattern is None:
        return StageReport("gcode", NOT_RUN, "no valid crease pattern to cut")
    from rig.gcode import gcode_program, job_sidecar
    from rig.profiles import load_profile
    from rig.toolpath import build_job

    from .atomic import write_text_atomic
    from .export import mm_per_unit

    profile = load_profile(params.machine)
    if any(op.side == "back" for op in profile.ops.values()):
        return StageReport("gcode", NOT_RUN, f"machine {profile.name} scores on both "
                           "sides: run `rigidfold gcode` for its two jobs")
    cp = sheet.crease_pattern
    try:
        job = build_job(cp, profile, scale_mm=params.scale_mm,
                        vertex_relief_mm=params.vertex_relief_mm)
        s_mm = mm_per_unit(cp, params.scale_mm)
    except InputError as err:
        return StageReport("gcode", FAILED, str(err))
    program = gcode_program(job, profile)
    sidecar = job_sidecar(program, job, profile, source="crease pattern of the pipeline",
                          vertex_relief_mm=params.vertex_relief_mm,
                          sheet_size_mm=s_mm * np.ptp(cp.vertices_coords[:, :2], axis=0))
    seconds = sidecar["estimated_seconds"]
    write_text_atomic(out / "job.gcode", "\n".join(program.lines) + "\n")
    write_text_atomic(out / "job.json", json.dumps(_clean(sidecar), indent=1) + "\n")
    from .report import gcode_figures

    summary = {k: v for k, v in sidecar.items() if k != "paths"}
    return StageReport("gcode", PASSED, f"{len(program.lines)} lines, {len(job.paths)} "
                       f"paths on {profile.name}; about {seconds / 60:.1f} min",
                       gcode_figures(sidecar), _clean(summary),
                       {"gcode": "job.gcode", "json": "job.json"})
