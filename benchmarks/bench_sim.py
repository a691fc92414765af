"""MuJoCo panel models (sim/): steps per second and kinematic sweeps vs panel count.

Miura sheets of 10 × 10, 20 × 20 and 40 × 40 parallelogram panels (100, 400 and 1,600
bodies; each panel two triangles joined by a J edge), 20 mm panels of 1 mm steel, the
dynamic mode's model (gravity, elasto-plastic crease springs, a servo on every tree
crease), held at a state folded 40° along the rigid path. Measured, one thread:

- ``steps_per_s`` — ``mj_step`` (Newton, implicitfast, dt 0.25 ms) and the wall time per
  simulated second (``4000 / steps_per_s``);
- ``configs_per_s`` — the kinematic sweep (:func:`sim.kinematic.sweep`: set qpos,
  ``mj_kinematics``, ``mj_collision``, loop gaps and fold angles read back) over the
  densified path;
- the baseline in the same run: one ``mj_kinematics`` call (``step/kinematics`` is how
  many position passes one dynamic step costs), and the growth exponent of each cost
  between sizes (``log cost ratio / log panel ratio``).

Run: ``python -m benchmarks bench_sim`` (about a minute).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .common import best_time, print_table, write_results
from .bench_kinematics import miura

SIZES = ((10, 10), (20, 20), (40, 40))
PANEL_MM = 20.0


def bench(m: int, n: int) -> dict:
    import mujoco

    from sim.kinematic import sweep
    from sim.materials import Sheet, material
    from sim.model import ModelOptions, build_model
    from sim.paths import rigid_path

    p = miura(m, n)
    p = p.with_coords(p.vertices_coords * PANEL_MM)
    a = p.edges_assignment
    lim = math.radians(60.0)
    target = np.where(a == "V", lim, np.where(a == "M", -lim, 0.0))
    t0 = time.perf_counter()
    path = rigid_path(p, target, fold_limit=lim)
    t_path = time.perf_counter() - t0
    sheet = Sheet(1.0, material("steel"))
    rho_max = np.abs(path.fold_angles).max(axis=0)
    t0 = time.perf_counter()
    probe = build_model(p, sheet, rho_max=rho_max)
    tree = probe.creases[probe.creases_joint >= 0]
    sm = build_model(p, sheet, rho_max=rho_max, drive=(tree, 1e4, 100.0),
                     options=ModelOptions(clearance_mm=0.0))     # as dynamic mode runs
    t_build = time.perf_counter() - t0
    model = sm.model
    d = mujoco.MjData(model)
    k = int(np.argmin(np.abs(np.degrees(np.abs(path.fold_angles).max(axis=1)) - 40.0)))
    rho = path.fold_angles[k]
    d.qpos[:] = sm.qpos(rho)
    d.ctrl[:] = rho[sm.driven_edges]
    mujoco.mj_forward(model, d)
    mujoco.mj_step(model, d, nstep=20)            # warm start
    n_steps = max(20, int(4000 // (m * n)))

    def steps() -> None:
        mujoco.mj_step(model, d, nstep=n_steps)

    t_steps = best_time(steps, repeat=3, min_time=0.3) / n_steps
    t_kin = best_time(lambda: mujoco.mj_kinematics(model, d), repeat=3, min_time=0.1)
    t0 = time.perf_counter()
    sw = sweep(probe, path)
    t_sweep = time.perf_counter() - t0
    steps_per_s = 1.0 / t_steps
    return {"panels": sm.n_panels, "bodies": int(model.nbody), "equalities": int(model.neq),
            "servos": int(model.nu), "build_s": t_build, "path_s": t_path,
            "steps_per_s": steps_per_s,
            "wall_per_sim_s": (1.0 / model.opt.timestep) / steps_per_s,
            "kinematics_ms": 1e3 * t_kin, "step/kinematics": t_steps / t_kin,
            "configs": sw.configurations, "configs_per_s": sw.configurations / t_sweep,
            "warnings": int(sum(d.warning[i].number for i in range(len(d.warning))))}


def main() -> None:
    from rigidfold.linalg import single_threaded_numpy_blas

    rows = []
    with single_threaded_numpy_blas():
        for m, n in SIZES:
            rows.append(bench(m, n))
    for prev, row in zip(rows, rows[1:]):
        ratio = math.log(row["panels"] / prev["panels"])
        row["step_growth"] = math.log(prev["steps_per_s"] / row["steps_per_s"]) / ratio
        row["sweep_growth"] = math.log(prev["configs_per_s"] / row["configs_per_s"]) / ratio
    print_table("sim: MuJoCo panel models (Miura, 1 mm steel, servo on every tree crease)",
                rows, ["panels", "equalities", "build_s", "steps_per_s", "wall_per_sim_s",
                       "step/kinematics", "step_growth", "configs_per_s", "sweep_growth",
                       "warnings"])
    path = write_results("bench_sim", rows, {
        "notes": "steps_per_s: mj_step, dt 0.25 ms, Newton/implicitfast; wall_per_sim_s = "
                 "4000 / steps_per_s; configs_per_s: sim.kinematic.sweep; growth = "
                 "exponent of cost vs panel count between consecutive sizes"})
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
