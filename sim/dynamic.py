"""Dynamic feasibility: drive the sheet along the path with servos, gravity and plastic creases.

What is simulated
-----------------
- **Drive**: position servos on one tree crease per degree of freedom (``drive="dof"``,
  default) or on every tree crease (``"all"``). The DOF creases are chosen at a folded
  state of the path: the null space ``N`` of the loop-closure Jacobian (free creases,
  rigid edges held), then a column-pivoted QR of ``N``'s tree-crease rows picks the
  ``dof`` creases whose angles determine the motion best (the followers are then fixed
  by the loops). Every servo is critically damped at ``qpos0`` and fed forward with the
  path velocity (``ctrl = theta_ref + (kv / kp) dtheta_ref``, which cancels the PD lag
  ``kv dtheta / kp``). Gains: ``kp = tau_est / gain_error`` with ``tau_est`` the sheet's
  quasi-static torque scale (all plastic moments plus weight × span, per servo).
- **Path timing**: the targets follow the path's samples with a smoothstep in time over
  ``duration`` seconds (zero velocity at both ends), then hold for ``hold`` seconds.
  The motion starts at the first sample folded by ``start_deg`` (the flat state is a
  bifurcation, MUJOCO.md), set kinematically, with every crease's plastic reference
  already yielded there (as if folded to it slowly).
- **Creases**: elasto-plastic springs on every crease (``sim.model`` notes): MuJoCo's
  ``springyield`` on the hinges; on the loop creases (no joint) the same law is applied
  here each step as a pair of opposite couples on the two panels, with its own plastic
  reference. The crease moment saturates at ``M_p = sigma_y t² l / 4``.
- **Measured** (every ``record_every`` steps): all fold angles from the body rotations
  against the path at the commanded parameter (tracking), connect-anchor gaps (loop
  error), the deepest contact penetration and the panels, servo torques and crease
  moments; peaks per crease against ``M_p``. The first contact deeper than the clash
  tolerance is located on the path by the nearest path sample to the *measured* state.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from rigidfold import linkage
from rigidfold.errors import InputError
from rigidfold.export import pattern_in_mm

from ._mujoco import require_mujoco
from .model import MM, ModelOptions, SheetModel, build_model
from .paths import SimPath

__all__ = ["DynamicOptions", "DynamicRun", "run_dynamic", "dof_creases", "dof_tangents"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class DynamicOptions:
    """Settings of :func:`run_dynamic` (seconds, radians, SI)."""

    duration: float = 2.0
    hold: float = 0.25
    start_deg: float = 3.0
    drive: str = "all"
    gain_error: float = math.radians(0.02)
    force_factor: float = 20.0
    record_every: int = 20
    clash_tol_mm: float | None = None
    end_sample: int | None = None
    loop_springs: bool = True

    def __post_init__(self) -> None:
        if self.drive not in ("dof", "all"):
            raise InputError(f"drive must be 'dof' or 'all', got {self.drive!r}")
        if not (self.duration > 0 and self.hold >= 0 and self.record_every >= 1):
            raise InputError("need duration > 0, hold >= 0 and record_every >= 1")


@dataclass(frozen=True, eq=False)
class DynamicRun:
    """What the dynamic run measured.

    Attributes
    ----------
    model : SheetModel
        The driven model that ran.
    time, command_fraction, state_fraction : (R,) float
        Record times (s), the commanded path fraction and the path fraction of the
        nearest path sample to the measured state.
    tracking_error_deg : (R,) float
        ``max |rho_measured - rho_path(command)|`` over every crease.
    loop_error_mm, penetration_mm : (R,) float
    actuator_torque : (R, A) float
        Servo torques (N·m).
    crease_peak_moment : (C,) float
        Largest |crease moment| (N·m) of every crease over the run.
    final_error_deg : float
        Tracking error at the end of the hold.
    first_clash : dict or None
    saturated : (A,) bool
        Servos that hit their force limit.
    fold_angles : (R, C) float
        Measured crease angles (for the animation and the tests).
    qpos : (R, nq) float
    xpos, xmat : (R, nbody, 3), (R, nbody, 9)
        Body poses (animation).
    """

    model: SheetModel
    time: FloatArray
    command_fraction: FloatArray
    state_fraction: FloatArray
    tracking_error_deg: FloatArray
    loop_error_mm: FloatArray
    penetration_mm: FloatArray
    actuator_torque: FloatArray
    crease_peak_moment: FloatArray
    final_error_deg: float
    first_clash: dict[str, Any] | None
    saturated: NDArray[np.bool_]
    fold_angles: FloatArray
    xpos: FloatArray
    xmat: FloatArray
    steps: int
    wall_time: float
    dof_edges: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    held_dof_torque: FloatArray = field(default_factory=lambda: np.zeros(0))
    warnings: dict[str, int] = field(default_factory=dict)


def dof_tangents(pattern, rho, tree_edges: IntArray, *, rigid: str = "JF",
                 rtol: float = 1e-8) -> tuple[IntArray, FloatArray]:
    """Degrees of freedom at the folded state ``rho`` (E,): one tree crease per DOF and
    the tangents of the tree creases' angles with respect to the DOF creases' angles.

    The null space ``N`` (free creases × dof) of the loop-closure Jacobian (dense SVD,
    ``rank = #{sigma > rtol sigma_max}``); a column-pivoted QR of its tree-crease rows
    picks the DOF creases ``D``; ``T = N_tree N_D^-1`` (tree creases × dof), so
    ``T[D] = I``. A servo torque vector ``tau`` on the tree creases does the virtual work
    ``T^T tau`` on the DOF coordinates, whatever the split between servos.
    """
    import scipy.linalg as sla

    L = linkage.linkage(pattern, held=rigid)
    if L.n_constraints == 0:
        N = np.eye(L.n_variables)
    else:
        _, C, _ = L.evaluate(np.asarray(rho, dtype=np.float64))
        _, s, Vt = np.linalg.svd(C.toarray(), full_matrices=True)
        rank = int(np.sum(s > rtol * (s[0] if s.size else 1.0)))
        N = Vt[rank:].T
    cols = L.columns[tree_edges]
    if N.shape[1] == 0 or np.any(cols < 0):
        return np.zeros(0, dtype=np.int64), np.zeros((tree_edges.size, 0))
    rows = N[cols]
    _, _, piv = sla.qr(rows.T, pivoting=True, mode="economic")
    D = piv[:N.shape[1]]
    T = rows @ np.linalg.inv(rows[D])
    return np.asarray(tree_edges[D], dtype=np.int64), T


def dof_creases(pattern, path: SimPath, tree_edges: IntArray, *, rigid: str = "JF",
                rtol: float = 1e-8) -> IntArray:
    """One tree crease per degree of freedom, chosen half-way to the path's most folded
    sample (a generic folded state, away from the singular flat one)."""
    k = int(np.argmax(np.abs(path.fold_angles).max(axis=1)))
    k = max(1, (max(1, min(k, path.n_samples - 1)) + 1) // 2)
    return dof_tangents(pattern, path.fold_angles[k], tree_edges, rigid=rigid, rtol=rtol)[0]


def _smoothstep(x: float) -> tuple[float, float]:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x), 6 * x * (1 - x)


def run_dynamic(pattern, sheet, path: SimPath, *, model_options: ModelOptions | None = None,
                options: DynamicOptions | None = None,
                progress: Callable[[dict[str, Any]], None] | None = None) -> DynamicRun:
    """Drive the sheet along ``path`` (see the module notes) and measure it (``pattern``
    in its ``meta["unit"]``, converted to mm as :func:`sim.model.build_model` does)."""
    import time as _time

    mj = require_mujoco()
    o = options or DynamicOptions()
    pattern = pattern_in_mm(pattern)
    # contact margin 0: forces and detection only on penetration (the clearance is the
    # kinematic sweep's business; rows inside a margin were measured to jam the drive)
    mo = dataclasses.replace(model_options or ModelOptions(), clearance_mm=0.0)
    rho_path = path.fold_angles
    end = path.n_samples - 1 if o.end_sample is None else int(o.end_sample)
    folded = np.abs(rho_path).max(axis=1)
    start = int(np.argmax(folded >= math.radians(o.start_deg))) \
        if np.any(folded >= math.radians(o.start_deg)) else 0
    start = min(start, end)
    rho_max = np.abs(rho_path).max(axis=0)
    probe = build_model(pattern, sheet, rho_max=rho_max, options=mo)
    tree_edges = probe.creases[probe.creases_joint >= 0]
    if o.drive == "all":
        driven = tree_edges
    else:
        driven = dof_creases(pattern, path, tree_edges, rigid=mo.rigid)
    # torque scale per servo: every plastic moment plus weight x span
    mass = float(probe.model.body_mass.sum())
    span_m = float(np.ptp(pattern.vertices_coords[:, :2], axis=0).max()) * MM
    tau = (float(probe.creases_plastic_moment.sum()) + mass * 9.81 * span_m) / max(
        1, driven.size)
    kp = tau / o.gain_error
    sm = build_model(pattern, sheet, rho_max=rho_max, options=mo,
                     drive=(driven, kp, o.force_factor * tau))
    m = sm.model
    d = mj.MjData(m)
    # start state, plastic references already yielded
    rho0 = rho_path[start]
    d.qpos[:] = sm.qpos(rho0)
    cr = sm.creases
    k_c = sm.creases_stiffness
    yld = np.where(k_c > 0, sm.creases_plastic_moment / np.where(k_c > 0, k_c, 1.0), 0.0)
    # the direction each crease was folded in to get here
    dirn = np.sign(rho0[cr])
    jc = sm.creases_joint
    for c in np.flatnonzero((jc >= 0) & (k_c > 0)):
        adr = m.jnt_plasticadr[jc[c]]
        if adr >= 0:
            d.plastic[adr] = rho0[cr[c]] - dirn[c] * yld[c]
    cut = np.flatnonzero(jc < 0)
    ref_cut = rho0[cr[cut]] - dirn[cut] * yld[cut]
    if m.nu:
        d.ctrl[:] = rho0[sm.driven_edges]
    mj.mj_forward(m, d)
    kv = -m.actuator_biasprm[:, 2] if m.nu else np.zeros(0)
    gain = m.actuator_gainprm[:, 0] if m.nu else np.zeros(0)
    dt = m.opt.timestep
    n_ramp = int(round(o.duration / dt))
    n_hold = int(round(o.hold / dt))
    n_total = n_ramp + n_hold
    idx_span = float(end - start)
    body_l = sm.panel_body[sm.creases_panels[cut, 0]]
    body_r = sm.panel_body[sm.creases_panels[cut, 1]]
    axes = sm._crease_axes[cut]
    tol = 0.01 * sheet.thickness_mm if o.clash_tol_mm is None else float(o.clash_tol_mm)

    def path_at(s_idx: float) -> FloatArray:
        i = int(min(math.floor(s_idx), end - 1)) if end > start else start
        if end == start:
            return rho_path[start]
        w = s_idx - i
        return (1 - w) * rho_path[i] + w * rho_path[i + 1]

    rec: dict[str, list] = {k: [] for k in ("t", "cf", "sf", "trk", "loop", "pen", "tau",
                                            "ang", "xpos", "xmat")}
    peak = np.zeros(cr.size)
    sat = np.zeros(m.nu, dtype=bool)
    first = None
    frac = path.fraction
    t0 = _time.perf_counter()
    flat_path = rho_path[:, cr]
    for step in range(n_total + 1):
        x = min(step / n_ramp, 1.0) if n_ramp else 1.0
        sfac, dsfac = _smoothstep(x)
        s_idx = start + sfac * idx_span
        ref = path_at(s_idx)
        if m.nu:
            i = int(min(math.floor(s_idx), end - 1)) if end > start else start
            slope = (rho_path[min(i + 1, end)] - rho_path[i]) if end > start else 0.0 * ref
            vel = slope * dsfac * idx_span / max(o.duration, 1e-12) if x < 1.0 else 0.0 * ref
            tgt = ref[sm.driven_edges] + (kv / gain) * vel[sm.driven_edges]
            d.ctrl[:] = tgt
        # loop creases: elasto-plastic couples
        if cut.size and o.loop_springs:
            R = d.xmat.reshape(-1, 3, 3)
            ang = _angles(R, body_l, body_r, axes)
            trial = ang - ref_cut
            over = np.abs(trial) > yld[cut]
            ref_cut = np.where(over, ang - np.sign(trial) * yld[cut], ref_cut)
            mom = -k_c[cut] * (ang - ref_cut)
            peak[cut] = np.maximum(peak[cut], np.abs(mom))
            u_w = np.einsum("cij,cj->ci", R[body_r], axes)
            d.xfrc_applied[:] = 0.0
            np.add.at(d.xfrc_applied[:, 3:], body_l, mom[:, None] * u_w)
            np.add.at(d.xfrc_applied[:, 3:], body_r, -mom[:, None] * u_w)
        if step % o.record_every == 0 or step == n_total:
            angs = sm.crease_angles(d.xmat)
            err = float(np.degrees(np.abs(angs - ref[cr]).max(initial=0.0)))
            nearest = int(np.argmin(np.abs(flat_path - angs[None, :]).max(axis=1)))
            nc = d.ncon
            dist = np.array(d.contact.dist[:nc]) / MM
            pen = float(max(0.0, -dist.min())) if nc else 0.0
            rec["t"].append(d.time)
            rec["cf"].append(float(frac[start] + sfac * (frac[end] - frac[start])))
            rec["sf"].append(float(frac[nearest]))
            rec["trk"].append(err)
            rec["loop"].append(float(sm.loop_errors_mm(d.xpos, d.xmat).max(initial=0.0)))
            rec["pen"].append(pen)
            rec["tau"].append(np.array(d.actuator_force))
            rec["ang"].append(angs)
            rec["xpos"].append(np.array(d.xpos))
            rec["xmat"].append(np.array(d.xmat))
            if first is None and nc and pen > tol:
                geoms = np.array(d.contact.geom[:nc]).reshape(-1, 2)
                pos = np.array(d.contact.pos[:nc]).reshape(-1, 3) / MM
                pan = np.sort(sm.geom_panel[geoms], axis=1)
                kk = int(np.argmin(dist))
                first = {"panels": [int(pan[kk, 0]), int(pan[kk, 1])],
                         "position_mm": pos[kk].tolist(), "depth_mm": pen,
                         "fraction": float(frac[nearest]), "time_s": float(d.time),
                         "command_fraction": rec["cf"][-1],
                         "pairs": sorted([list(q) for q in
                                          {(int(a), int(b)) for a, b in pan[dist < -tol]}])}
            if progress is not None:
                progress({"step": step, "of": n_total})
        if step == n_total:
            break
        mj.mj_step(m, d)
        if m.nu:
            sat |= np.abs(d.actuator_force) >= 0.999 * m.actuator_forcerange[:, 1]
        # hinge crease moments (spring part of the passive force)
        on = (jc >= 0)
        if on.any():
            dof = m.jnt_dofadr[jc[on]]
            peak[on] = np.maximum(peak[on], np.abs(d.qfrc_spring[dof]))
    wall = _time.perf_counter() - t0
    # held torque per degree of freedom: the servos' virtual work on the DOF coordinates
    # (at the path's end sample: the measured state is within the tracking error of it,
    # and the loops of the measured angles close only to the solver's tolerance)
    dof_e, T = dof_tangents(pattern, rho_path[end], tree_edges, rigid=mo.rigid)
    tau_end = np.array(d.actuator_force)
    held = T[[int(np.flatnonzero(tree_edges == e)[0]) for e in sm.driven_edges]].T @ tau_end \
        if T.size and m.nu else np.zeros(dof_e.size)
    warn = {str(mj.mjtWarning(i)).split(".")[-1]: int(d.warning[i].number)
            for i in range(len(d.warning)) if d.warning[i].number}
    return DynamicRun(
        model=sm, time=np.array(rec["t"]), command_fraction=np.array(rec["cf"]),
        state_fraction=np.array(rec["sf"]), tracking_error_deg=np.array(rec["trk"]),
        loop_error_mm=np.array(rec["loop"]), penetration_mm=np.array(rec["pen"]),
        actuator_torque=np.array(rec["tau"]).reshape(len(rec["t"]), m.nu),
        crease_peak_moment=peak, final_error_deg=float(rec["trk"][-1]), first_clash=first,
        saturated=sat, fold_angles=np.array(rec["ang"]), xpos=np.array(rec["xpos"]),
        xmat=np.array(rec["xmat"]), steps=n_total, wall_time=wall, dof_edges=dof_e,
        held_dof_torque=held, warnings=warn)


def _angles(R: FloatArray, bl: IntArray, br: IntArray, u: FloatArray) -> FloatArray:
    M = np.einsum("cji,cjk->cik", R[br], R[bl])
    w = 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0],
                        M[:, 1, 0] - M[:, 0, 1]], axis=1)
    cos = 0.5 * (np.trace(M, axis1=1, axis2=2) - 1.0)
    return np.arctan2(np.einsum("ci,ci->c", u, w), cos)
