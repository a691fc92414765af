"""Tests of rigidfold.gltf: path.glb is valid glTF 2.0 (Khronos validator), one node per
rigid panel, and its keyframes reproduce the folding path's vertex positions."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigidfold.gltf import _AXES, MM_TO_M, read_glb, rigid_panels, write_path_glb

ROOT = Path(__file__).resolve().parents[1]
_COMPONENT = {5126: np.float32, 5125: np.uint32}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}


def _accessor(doc, blob, i):
    acc = doc["accessors"][i]
    view = doc["bufferViews"][acc["bufferView"]]
    a = np.frombuffer(blob, dtype=_COMPONENT[acc["componentType"]],
                      count=acc["count"] * _WIDTH[acc["type"]], offset=view["byteOffset"])
    return a.reshape(acc["count"], -1) if _WIDTH[acc["type"]] > 1 else a


def _rotate(q, P):
    """Rotate points P (n, 3) by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return P @ R.T


@pytest.fixture(scope="module")
def folded_path(tmp_path_factory):
    """A small dome folded flat by `rigidfold fold`'s own entry function."""
    from rigidfold.examples import example
    from rigidfold.motion_collisions import fold_with_collisions, write_fold_outputs
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    out = tmp_path_factory.mktemp("glb")
    solved = solve(tessellate(example("dome:n=2"), scale=0.8)).pattern
    rep = fold_with_collisions(solved, to=0.0)
    write_fold_outputs(rep, out)
    glb = out / "path.glb"
    info = write_path_glb(rep.path, glb)
    return rep, glb, info, out


def test_one_node_per_rigid_panel_and_every_facet_in_one(folded_path):
    rep, glb, info, _ = folded_path
    doc, _ = read_glb(glb)
    p = rep.path.pattern
    assert len(doc["nodes"]) == len(info["panels"]) == len(doc["meshes"])
    faces = np.concatenate([n["extras"]["faces"] for n in doc["nodes"]])
    assert np.array_equal(np.sort(faces), np.arange(p.n_faces))
    # panels are the J-joined facet sets (the dome's panels are rigid along the path),
    # so a J edge never joins facets of two nodes and a crease always does
    owner = np.empty(p.n_faces, dtype=int)
    for k, n in enumerate(doc["nodes"]):
        owner[n["extras"]["faces"]] = k
    inner = p.edges_faces[:, 1] >= 0
    a = p.edges_assignment
    same = owner[p.edges_faces[inner, 0]] == owner[p.edges_faces[inner, 1]]
    assert same[a[inner] == "J"].all()
    assert not same[np.isin(a[inner], ("M", "V"))].any()
    assert len(doc["animations"][0]["channels"]) == 2 * len(doc["nodes"])


def test_keyframes_reproduce_the_path_fold_to_1e6(folded_path):
    """Vertex positions from the GLB (node TRS at each keyframe applied to its mesh)
    equal path.fold's keyframes (read back from the file) to 1e-6 of the sheet's size."""
    from rigidfold.foldfile import frame_to_pattern, read_fold

    rep, glb, _, out = folded_path
    fold = read_fold(out / "path.fold")
    states = np.array([frame_to_pattern(fold.frame(i)).vertices_coords
                       for i in range(1, fold.n_frames)])        # frame 0 is the top level
    assert states.shape[0] == rep.path.n_keyframes
    doc, blob = read_glb(glb)
    p = rep.path.pattern
    size = float(np.ptp(states.reshape(-1, 3), axis=0).max()) * MM_TO_M
    samplers = doc["animations"][0]["samplers"]
    channels = {(c["target"]["node"], c["target"]["path"]): samplers[c["sampler"]]
                for c in doc["animations"][0]["channels"]}
    worst = 0.0
    for k_node, node in enumerate(doc["nodes"]):
        faces = np.asarray(node["extras"]["faces"])
        prims = doc["meshes"][node["mesh"]]["primitives"]
        tri = [pr for pr in prims if pr["mode"] == 4]
        local = np.concatenate([_accessor(doc, blob, pr["attributes"]["POSITION"])
                                for pr in tri]).astype(np.float64)
        # the primitives hold the facets grouped by material, in node order per group
        order = np.concatenate([
            [f for f in faces if (("clash" if False else
                                   ("tuck" if str(p.faces_role[f]) == "tuck" else "surface"))
                                  == name)]
            for name in ("surface", "tuck", "clash")]).astype(int)
        rot = _accessor(doc, blob, channels[(k_node, "rotation")]["output"])
        tra = _accessor(doc, blob, channels[(k_node, "translation")]["output"])
        for k in range(states.shape[0]):
            world = _rotate(rot[k].astype(np.float64), local) + tra[k]
            expect = (states[k][p.faces_vertices[order]].reshape(-1, 3) @ _AXES.T) * MM_TO_M
            worst = max(worst, float(np.abs(world - expect).max()))
    assert worst <= 1e-6 * size, worst / size


def test_keyframe_times_follow_the_path_fraction(folded_path):
    rep, glb, _, _ = folded_path
    doc, blob = read_glb(glb)
    t = _accessor(doc, blob, doc["animations"][0]["samplers"][0]["input"])
    frac = np.asarray(rep.path.fraction)
    assert np.allclose(t, 4.0 * frac, atol=1e-6) and np.all(np.diff(t) > 0)


def test_warping_panels_become_one_node_per_facet():
    """A J-joined pair whose J edge folds is not rigid: each facet gets its own node."""
    fv = np.array([[0, 1, 2], [0, 2, 3]])
    ef = np.array([[0, 1]])
    flat = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    bent = flat.copy()
    bent[3, 2] = 0.3
    panels = rigid_panels(fv, ef, np.array([True]), np.stack([flat, bent]))
    assert sorted(map(list, panels)) == [[0], [1]]
    panels = rigid_panels(fv, ef, np.array([True]), np.stack([flat, flat + 1.0]))
    assert [list(x) for x in panels] == [[0, 1]]


def _validator() -> Path | None:
    for base in (os.environ.get("RIGIDFOLD_NODE_MODULES"),
                 Path(sys.prefix) / "node" / "node_modules",
                 ROOT / ".venv" / "node" / "node_modules"):
        if base and (Path(base) / "gltf-validator").is_dir():
            return Path(base)
    return None


def test_khronos_validator_reports_no_errors(folded_path):
    modules = _validator()
    if shutil.which("node") is None or modules is None:
        pytest.skip("node or the npm package gltf-validator is missing (`make venv` "
                    "installs it into .venv/node)")
    _, glb, _, _ = folded_path
    script = ("const v = require('gltf-validator'); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
              ".then(r => console.log(JSON.stringify(r)))"
              ".catch(e => { console.error(String(e)); process.exit(1); });")
    r = subprocess.run(["node", "-e", script, str(glb)], capture_output=True, text=True,
                       env={**os.environ, "NODE_PATH": str(modules)}, timeout=120)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    issues = report["issues"]
    assert issues["numErrors"] == 0, [m for m in issues["messages"] if m["severity"] == 0]
    assert report["info"]["animationCount"] == 1
    assert issues["numWarnings"] == 0, issues["messages"]
    assert report["info"]["drawCallCount"] >= len(read_glb(glb)[0]["nodes"])
