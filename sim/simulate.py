"""One entry function: :func:`simulate` — can this sheet fold along this path?

Kinematic mode (default) sweeps the rigid folding path through the model
(:mod:`sim.kinematic`); dynamic mode drives it with servos under gravity with plastic
creases (:mod:`sim.dynamic`). Either way the answer is a :class:`sim.result.SimResult`
with a verdict and the reasons, each with its measured value:

- **clash** — a penetration between two thick panels deeper than the clash tolerance
  (1 % of t): infeasible, with the panels, the point and the path fraction, and what the
  panels share (:func:`sim.kinematic.diagnose_clash`): panels sharing only a vertex get
  its number, the contact's distance from it and the vertex relief radius measured to
  separate them at that state (``ModelOptions.vertex_relief_mm``, ``--vertex-relief``);
- **loops** — the largest connect-anchor gap must stay below ``loop_tol`` × the smallest
  panel's size (1e-4): a larger gap means the model does not follow a rigid motion (a
  path that is no rigid state, or, dynamically, constraints overpowered by the loads);
- **reached** — the sheet must reach the fold asked for: the path reached its target,
  or ended with a crease at the sheet's fold limit (folded as far as the sheet allows;
  not when the target is a rigid state, ``SimOptions.target_is_state``: a folded form's
  own angles, which the square tiling design's rigid path stopped at 61 % of), or its
  final fraction of the requested target (``1 - |rho - target| / |target|``) is at
  least ``1 - reach_tol``.
  A path that ended early (blocked at flat, stalled, stopped at a non-rigid target's
  closest state short of it) gives the verdict **incomplete** (not feasible) with the
  fraction and the largest fold angle reached; a clash or a failed check still gives
  **infeasible**;
- **isometry** — every path sample's coordinates, rebuilt from its fold angles, keep
  every edge length within ``isometry_tol`` (relative);
- **relief** (when ``vertex_relief_mm > 0``): the radius, the corners chamfered and those
  capped;
- dynamic only: **tracking** at the end of the hold within ``tracking_tol_deg`` (0.1°) of
  the path (the sheet reached the target); **servos** never saturated; **MuJoCo**
  reported no warnings.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from rigidfold.errors import InputError
from rigidfold.export import pattern_in_mm
from rigidfold.pattern import Pattern

from .dynamic import DynamicOptions, DynamicRun, run_dynamic
from .kinematic import KinematicSweep, diagnose_clash, sweep
from .materials import Sheet
from .model import ModelOptions, SheetModel, build_model
from .paths import SimPath, rigid_path
from .result import SimResult, Verdict

__all__ = ["SimOptions", "simulate"]



@dataclass(frozen=True)
class SimOptions:
    """Checks and settings of :func:`simulate`.

    Attributes
    ----------
    mode : {"kinematic", "dynamic"}
    loop_tol : float
        Largest loop error as a fraction of the smallest panel's size.
    tracking_tol_deg : float
    clash_tol_mm : float, optional
        Default 1 % of the thickness.
    max_step : float
        Largest crease rotation between path samples (radians).
    reach_tol : float
        The path must end within this fraction of the requested fold (default 1e-3).
    isometry_tol : float
        Largest relative edge-length error of a path sample.
    target_is_state : bool
        The target is a rigid state of the sheet (a folded form's own fold angles, a
        solved design): the sheet must reach it (to ``reach_tol``), and a path that
        ends at the fold limit short of it is incomplete. Otherwise (target angles from
        a file, e.g. ±180° on every crease, rarely a rigid state) the fold limit ends the
        fold asked for.
    stiff_panels : bool
        The path's panels are stiff rather than held (drawn patterns, see
        :func:`sim.paths.rigid_path`).
    model : ModelOptions
    dynamic : DynamicOptions
    """

    mode: str = "kinematic"
    loop_tol: float = 1e-4
    tracking_tol_deg: float = 0.1
    clash_tol_mm: float | None = None
    max_step: float = math.radians(1.0)
    reach_tol: float = 1e-3
    isometry_tol: float = 1e-6
    target_is_state: bool = False
    stiff_panels: bool = False
    model: ModelOptions = field(default_factory=ModelOptions)
    dynamic: DynamicOptions = field(default_factory=DynamicOptions)

    def __post_init__(self) -> None:
        if self.mode not in ("kinematic", "dynamic"):
            raise InputError(f"mode must be 'kinematic' or 'dynamic', got {self.mode!r}")


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _clash_reason(c: dict[str, Any], t: float, relief: float = 0.0) -> str:
    a, b = c["panels"]
    x, y, z = c["position_mm"]
    with_relief = f" with {relief:g} mm vertex reliefs" if relief > 0 else ""
    text = (f"clash: panels {a} and {b} of the {t:g} mm sheet{with_relief} penetrate by "
            f"{c['depth_mm']:.3g} mm at {_pct(c['fraction'])} of the path, at "
            f"({x:.1f}, {y:.1f}, {z:.1f}) mm")
    shared = c.get("shared")
    if shared == "vertex":
        text += (f"; they share only vertex {c['vertex']} and touch "
                 f"{c['vertex_distance_mm']:.3g} mm from it "
                 f"({c['vertex_radius_mm']:.3g} mm radially)")
        if c.get("confirmed") is False:
            text += (": the two panels alone, at this state"
                     + (" and every later one" if c.get("relief_states", 1) > 1 else "")
                     + ", do not penetrate (a two-panel re-test), so the clash is not "
                     "confirmed there and no vertex relief can be measured from it")
        elif c.get("suggested_relief_mm") is not None:
            rest = c.get("relief_states", 1) > 1
            text += (f": a vertex relief of about {c['suggested_relief_mm']:g} mm "
                     f"(--vertex-relief) would separate them "
                     + ("from there to the end of the path" if rest else "there")
                     + f" (measured: clear from {c['relief_clears_mm']:.3g} mm"
                     + ("" if rest else "; folding further may need more") + ")")
        else:
            text += ": no vertex relief the panels can take separates them there"
    elif shared == "nothing":
        text += "; they share no vertex (separate layers meeting)"
    elif shared == "crease":
        text += "; they share a crease"
    return text


def _sheet_json(sheet: Sheet, sm: SheetModel) -> dict[str, Any]:
    mp = sm.creases_plastic_moment
    return {"thickness_mm": sheet.thickness_mm, "material": sheet.material.name,
            "vertex_relief_mm": float(sm.options.vertex_relief_mm),
            "density_kg_m3": sheet.material.density_kg_m3,
            "yield_stress_pa": sheet.material.yield_stress_pa,
            "youngs_modulus_pa": sheet.material.youngs_modulus_pa,
            "fold_limit_deg": math.degrees(sheet.fold_limit),
            "plastic_moment_nm": {"min": float(mp.min(initial=np.inf)) if mp.size else None,
                                  "max": float(mp.max(initial=0.0)) if mp.size else None}}


def _model_json(sm: SheetModel) -> dict[str, Any]:
    m = sm.model
    ins = sm.creases_inset_mm
    return {**sm.info, "bodies": int(m.nbody), "joints": int(m.njnt), "geoms": int(m.ngeom),
            "equalities": int(m.neq), "actuators": int(m.nu),
            "mass_kg": float(m.body_mass.sum()),
            "sheet_size_mm": np.ptp(sm.pattern.vertices_coords[:, :2], axis=0).tolist(),
            "panel_size_mm": {"min": float(sm.panel_size_mm.min()),
                              "median": float(np.median(sm.panel_size_mm))},
            "inset_mm": {"min": float(ins.min(initial=np.inf)) if ins.size else None,
                         "max": float(ins.max(initial=0.0)) if ins.size else None},
            "capped_insets": int(sm.capped_creases.size), "timestep_s": float(m.opt.timestep)}


def simulate(pattern: Pattern, sheet: Sheet, *, target: ArrayLike | None = None,
             path: SimPath | None = None, options: SimOptions | None = None,
             progress: Callable[[dict[str, Any]], None] | None = None
             ) -> tuple[SimResult, SheetModel, Any]:
    """Simulate folding the flat crease pattern ``pattern`` cut from ``sheet``.

    Parameters
    ----------
    pattern : Pattern
        Flat crease pattern, in its ``meta["unit"]``: converted to mm here
        (:func:`rigidfold.export.pattern_in_mm`, the scale the G-code cuts at), so that
        every length, mass and clearance is physical. A unitless pattern (``"unit"``)
        is refused: scale it first (``pattern_in_mm(pattern, scale_mm)``).
    sheet : Sheet
    target : (E,) float, optional
        Target fold angles (radians, valley > 0): the path is computed by
        :mod:`rigidfold.motion` from flat to them. Needed unless ``path`` is given.
    path : SimPath, optional
    options : SimOptions, optional
    progress : callable, optional

    Returns
    -------
    result : SimResult
    model : SheetModel
        The model that ran (``model.to_xml()`` is the MJCF).
    run : KinematicSweep or DynamicRun
        The raw measurements (animation, tests).

    Raises
    ------
    InputError
        No faces, not flat, neither target nor path, an unusable path, or a pattern
        whose unit is not a length.
    """
    o = options or SimOptions()
    t0 = time.perf_counter()
    pattern = pattern_in_mm(pattern)
    if pattern.n_faces == 0:
        raise InputError("the pattern has no faces: there is nothing to simulate")
    if path is None:
        if target is None:
            raise InputError("simulate needs target fold angles or a path")
        path = rigid_path(pattern, target, fold_limit=sheet.fold_limit, rigid=o.model.rigid,
                          max_step=o.max_step, stiff_panels=o.stiff_panels)
    if path.fold_angles.shape[1] != pattern.n_edges:
        raise InputError(f"the path has {path.fold_angles.shape[1]} edges per sample, the "
                         f"pattern {pattern.n_edges}")
    if not np.isfinite(path.isometry_error).any():
        # a path built without its isometry (by hand, by another stage): measure it here,
        # every path is checked with coordinates rebuilt from its fold angles
        from .paths import sample_isometry

        path = dataclasses.replace(path, isometry_error=sample_isometry(pattern,
                                                                        path.fold_angles))
    max_deg = math.degrees(path.max_fold_angle)
    want_deg = (math.degrees(float(np.abs(path.target).max(initial=0.0)))
                if path.target is not None else max_deg)
    final = path.final_fraction
    iso = path.max_isometry_error
    path_json = {"source": path.source, "status": path.status, "message": path.message,
                 "samples": path.n_samples, "max_fold_angle_deg": max_deg,
                 "target_max_fold_angle_deg": want_deg, "final_fraction": final,
                 "max_isometry_error": iso}
    failed: list[str] = []
    passed: list[str] = []
    short: list[str] = []
    checks: dict[str, bool] = {}
    # the fold asked for: the target (to reach_tol), or as far as the sheet folds (a
    # crease at the fold limit ends the motion)
    if path.target is None:
        # fractions of the path's own end say nothing about the fold asked for: its
        # status does (a path file the user chose is the fold asked for)
        reached = path.status in ("reached", "fold limit", "closest", "file")
    else:
        reached = final >= 1.0 - o.reach_tol or path.status == "reached" or (
            path.status == "fold limit" and not o.target_is_state)
    checks["reached"] = bool(reached)
    how_far = (f"{_pct(final)} of the requested fold, largest fold angle {max_deg:.3g}° "
               f"of {want_deg:.3g}°")
    if reached:
        passed.append(f"reached: the path ({path.status}) ends at {how_far}, after "
                      f"{path.n_samples} samples")
    else:
        short.append(f"reached: no, the path ended at {how_far} ({path.status}: "
                     f"{path.message})")
    ok_iso = bool(np.isfinite(iso) and iso <= o.isometry_tol)
    checks["isometry"] = ok_iso
    (passed if ok_iso else failed).append(
        f"isometry: largest relative edge-length error along the path {iso:.3g} "
        f"(tolerance {o.isometry_tol:g}; coordinates rebuilt from every sample's fold "
        "angles)")
    t = sheet.thickness_mm
    if o.mode == "kinematic":
        sm = build_model(pattern, sheet, rho_max=np.abs(path.fold_angles).max(axis=0),
                         options=o.model)
        run: KinematicSweep | DynamicRun = sweep(sm, path, clash_tol_mm=o.clash_tol_mm,
                                                 progress=progress)
        loop = run.loop_error_mm
        clash = run.first_clash
        steps = tuple({"fraction": float(f), "loop_error_mm": float(le),
                       "clearance_mm": None if not np.isfinite(c) else float(c),
                       "penetration_mm": float(pe),
                       "max_fold_angle_deg": float(np.degrees(np.abs(r).max()))}
                      for f, le, c, pe, r in zip(run.fraction, run.loop_error_mm,
                                                 run.clearance_mm, run.penetration_mm,
                                                 path.fold_angles))
        tracking = torques = None
        nit = run.configurations
        clear = run.clearance_mm
        if clash is None:
            cmin = np.nanmin(clear) if np.isfinite(clear).any() else np.nan
            passed.append(f"clash: none between the {t:g} mm panels along the whole path "
                          + (f"(smallest clearance {cmin:.3g} mm at "
                             f"{_pct(run.fraction[int(np.nanargmin(clear))])})"
                             if np.isfinite(cmin) else
                             f"(no panels within {sm.info['clearance_mm']:g} mm)"))
    else:
        run = run_dynamic(pattern, sheet, path, model_options=o.model,
                          options=o.dynamic, progress=progress)
        sm = run.model
        clash = run.first_clash
        if clash is not None:
            i = int(np.argmin(np.abs(run.time - clash["time_s"])))
            clash = {**clash, **diagnose_clash(
                sm, clash["panels"], clash["position_mm"], run.xpos[i], run.xmat[i],
                0.01 * sheet.thickness_mm if o.clash_tol_mm is None else o.clash_tol_mm)}
        # after a clash the contact forces strain the loops: judge them before it
        loop = run.loop_error_mm if clash is None else \
            run.loop_error_mm[run.time < clash["time_s"]]
        nit = run.steps
        steps = tuple({"time_s": float(tt), "command_fraction": float(cf),
                       "fraction": float(sf), "tracking_error_deg": float(te),
                       "loop_error_mm": float(le), "penetration_mm": float(pe),
                       "max_servo_torque_nm": float(np.abs(tq).max(initial=0.0))}
                      for tt, cf, sf, te, le, pe, tq in zip(
                          run.time, run.command_fraction, run.state_fraction,
                          run.tracking_error_deg, run.loop_error_mm, run.penetration_mm,
                          run.actuator_torque))
        ramp = run.time <= o.dynamic.duration + 1e-12
        tracking = {"max_during_ramp_deg": float(run.tracking_error_deg[ramp].max()),
                    "final_deg": run.final_error_deg, "tolerance_deg": o.tracking_tol_deg,
                    "duration_s": o.dynamic.duration, "hold_s": o.dynamic.hold,
                    "drive": o.dynamic.drive, "servos": int(sm.model.nu)}
        peak_tau = np.abs(run.actuator_torque).max(axis=0) if run.actuator_torque.size \
            else np.zeros(0)
        mp = sm.creases_plastic_moment
        ratio = np.where(mp > 0, run.crease_peak_moment / np.where(mp > 0, mp, 1.0), 0.0)
        torques = {
            "servos": [{"edge": int(e), "peak_torque_nm": float(tq),
                        "force_limit_nm": float(sm.model.actuator_forcerange[i, 1]),
                        "saturated": bool(run.saturated[i])}
                       for i, (e, tq) in enumerate(zip(sm.driven_edges, peak_tau))],
            "creases": [{"edge": int(e), "assignment": str(pattern.edges_assignment[e]),
                         "length_mm": float(L), "plastic_moment_nm": float(m_),
                         "peak_moment_nm": float(pk), "peak_over_plastic": float(r_)}
                        for e, L, m_, pk, r_ in zip(sm.creases, sm.creases_length_mm, mp,
                                                    run.crease_peak_moment, ratio)],
            "held_dof_torque_nm": [{"edge": int(e), "torque_nm": float(tq)}
                                   for e, tq in zip(run.dof_edges, run.held_dof_torque)],
            "max_peak_over_plastic": float(ratio.max(initial=0.0))}
        ok_track = run.final_error_deg <= o.tracking_tol_deg
        checks["tracking"] = bool(ok_track)
        (passed if ok_track else failed).append(
            f"tracking: the sheet ended {run.final_error_deg:.3g}° from the path's target "
            f"(tolerance {o.tracking_tol_deg:g}°; up to "
            f"{tracking['max_during_ramp_deg']:.3g}° while moving)")
        sat = np.flatnonzero(run.saturated)
        checks["servos"] = not sat.size
        if sat.size:
            failed.append(f"servos: {sat.size} servo(s) hit their force limit (edge "
                          f"{int(sm.driven_edges[sat[0]])}, "
                          f"{sm.model.actuator_forcerange[sat[0], 1]:.3g} N·m)")
        else:
            passed.append(f"servos: peak torque {peak_tau.max(initial=0.0):.3g} N·m, "
                          "within every force limit")
        checks["mujoco"] = not run.warnings
        if run.warnings:
            failed.append(f"mujoco: warnings {run.warnings}")
        passed.append(f"creases: peak moment {torques['max_peak_over_plastic']:.3g} × the "
                      "plastic moment M_p = sigma_y t² l / 4 (≥ 1: the crease yields, as "
                      "folding metal must)")
    max_loop = float(np.max(loop, initial=0.0))
    size = float(sm.panel_size_mm.min())
    ok_loop = max_loop <= o.loop_tol * size
    checks["loops"] = bool(ok_loop)
    (passed if ok_loop else failed).append(
        f"loops: largest connect gap {max_loop:.3g} mm = {max_loop / size:.2g} of the "
        f"smallest panel ({size:.3g} mm; tolerance {o.loop_tol:g})")
    checks["clash"] = clash is None
    if clash is not None:
        failed.insert(0, _clash_reason(clash, t, o.model.vertex_relief_mm))
    if o.model.vertex_relief_mm > 0:
        ncap = int(sm.capped_reliefs.shape[0])
        passed.append(f"relief: {o.model.vertex_relief_mm:g} mm vertex reliefs chamfer "
                      f"{sm.relieved_corners} panel corners at shared vertices"
                      + (f"; {ncap} capped at {sm.options.relief_cap:g} of a side (narrower "
                         "there)" if ncap else ""))
    if sm.capped_creases.size:
        # a note, not a doubt about the verdict: the capped collision prisms keep more
        # of the panel than the wedge allows, so the model is stricter there
        passed.append(f"insets: at {sm.capped_creases.size} of {sm.creases.size} creases "
                      "the hinge wedge is wider than the collision inset may be "
                      "(inset_cap × inradius); the collision prisms keep more of those "
                      "panels, so any clash there is still found (the model is stricter "
                      "there, not looser)")
    verdict = (Verdict.INFEASIBLE if failed else Verdict.INCOMPLETE if short
               else Verdict.FEASIBLE)
    reasons = tuple(failed + short + passed)
    if failed or short:
        message = f"{verdict.value}: {(failed + short)[0]}"
    else:
        message = (f"{verdict.value}: the {t:g} mm {sheet.material.name} sheet folds along "
                   f"the whole path ({o.mode}) without a clash, loops within "
                   f"{max_loop:.2g} mm")
    result = SimResult(
        verdict=verdict, message=message, reasons=reasons, mode=o.mode,
        max_loop_error_mm=max_loop, first_clash=clash, steps=steps,
        sheet=_sheet_json(sheet, sm), model=_model_json(sm), path=path_json,
        tracking=tracking, torques=torques, nit=int(nit),
        wall_time=time.perf_counter() - t0, checks=checks)
    return result, sm, run
