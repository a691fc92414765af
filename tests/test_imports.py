"""The core must import and run without the optional extras (DESIGN.md, STYLE.md 10)."""

from conftest import run_without

CORE = """
import sys
import rigidfold, rigidfold.cli, rigidfold.tessellate, rigidfold.foldfile, rigidfold.mesh
import rigidfold.examples, rigidfold.constraints, sim, rig
from rigidfold.examples import example
from rigidfold.tessellate import tessellate
p = tessellate(example('tri-tiling:n=2'), scale=0.9)
assert 'mujoco' not in sys.modules and 'serial' not in sys.modules
print(p.n_faces)
"""


def test_core_runs_with_mujoco_and_pyserial_blocked():
    r = run_without(("mujoco", "serial"), CORE)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout) > 0


def test_package_exports_only_the_core_type_and_stage_entry_points():
    import rigidfold

    assert set(rigidfold.__all__) <= {"Pattern", "tessellate", "solve", "develop", "fold_path",
                                      "find_collisions", "load_surface", "read_fold",
                                      "write_fold", "read_pattern"}
