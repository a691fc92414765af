"""Fold angles read in their assignment's range (rigidfold/assignment.py) on every path
that reads them: the FOLD and SVG writers, the start of a fold, a simulation's target."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rigidfold import motion as K
from rigidfold.assignment import against_assignment, assigned_fold_angles
from rigidfold.cli import main
from rigidfold.foldfile import read_fold, write_fold
from rigidfold.pattern import Pattern

PI = math.pi


def test_rules_crop_through_180_and_rounding_but_keep_real_disagreement():
    rho = np.array([PI, -PI, PI, -PI, 1e-15, -1e-15, PI - 1e-9, -PI + 1e-9, 0.3, -0.3,
                    0.0, PI, 2.0])
    a = np.array(list("MMVVMVMVMVMJM"))
    out = assigned_fold_angles(rho, a)
    # M/V at ±180 take the assignment's side (also 1e-9 short of it: atan2's rounding
    # at a flat fold); wrong-signed rounding around flat is flat
    assert out.tolist() == [-PI, -PI, PI, PI, 0.0, 0.0, -PI, PI, 0.3, -0.3, 0.0, PI, 2.0]
    # a crease clearly folded the other way (0.3 rad or 2 rad for a mountain, as box.fold
    # from the FOLD spec has) is not hidden: moving it to ±180 would invent a state
    assert against_assignment(out, a).tolist() == [8, 9, 12]
    assert np.array_equal(assigned_fold_angles(out, a), out)        # idempotent


def _flat_folded_square(letter: str, sign_of_zero: float) -> Pattern:
    """A unit square folded flat along its diagonal: the two triangles lie on top of
    each other, so atan2 returns ±180° by the sign of a rounding zero."""
    # vertex 3 is (0, 1) reflected through the diagonal 0-2, onto vertex 1, lifted by a
    # rounding-sized z whose sign decides which of ±180° atan2 returns
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 0, sign_of_zero * 1e-17]])
    return Pattern.from_faces(X, [[0, 1, 2], [0, 2, 3]], assignment={(0, 2): letter})


@pytest.mark.parametrize("letter", ["M", "V"])
@pytest.mark.parametrize("zero", [1.0, -1.0])
def test_flat_folded_crease_is_written_on_its_side_and_unfolds(letter, zero, tmp_path):
    p = _flat_folded_square(letter, zero)
    e = int(np.flatnonzero(p.edges_assignment == letter)[0])
    assert abs(abs(p.fold_angles[e]) - PI) < 1e-12        # measured at ±180°
    want = PI if letter == "V" else -PI
    write_fold(tmp_path / "f.fold", p)
    raw = json.loads((tmp_path / "f.fold").read_text())
    assert raw["edges_foldAngle"][e] == math.degrees(want)
    # the fold starts from the assignment's angle and unfolds all the way (not stuck at
    # fraction 0 because +180° "is" a valley)
    path = K.fold_path(p, to=0.0)
    assert path.fold_angles[0, e] == want
    assert path.status is K.FoldStatus.REACHED and path.fraction[-1] == 1.0
    assert np.all(np.sign(path.fold_angles[:, e]) * np.sign(want) >= 0)


@pytest.fixture(scope="module")
def square_tiling_design(tmp_path_factory):
    """The square tiling at scale 1: converged with 180 creases folded to exactly 180°
    (measured +180° for 60 of its mountains before the fix)."""
    out = tmp_path_factory.mktemp("sq")
    rc = main(["design", "--example", "square-tiling", "--scale", "1", "-o", str(out), "-q"])
    assert rc == 0
    return out


def test_design_at_180_writes_every_angle_on_its_assignment_side(square_tiling_design):
    doc = read_fold(square_tiling_design / "pattern.fold")
    raw = json.loads((square_tiling_design / "pattern.fold").read_text())
    a = np.array(raw["edges_assignment"])
    deg = np.array(raw["edges_foldAngle"], dtype=float)
    assert np.count_nonzero(np.abs(deg) == 180.0) > 0          # the case at hand
    assert against_assignment(deg, a).size == 0
    for k in range(doc.n_frames):                                # every frame too
        d = np.array(doc.frames[k].get("edges_foldAngle", np.zeros(a.size)), dtype=float)
        assert against_assignment(d, a).size == 0, k
    # the SVG keeps its fold angles (it used to drop them all: a +180° mountain)
    svg = (square_tiling_design / "crease_pattern.svg").read_text()
    assert svg.count("data-foldAngle") >= np.count_nonzero(np.isin(a, ["M", "V"]))


def test_design_at_180_unfolds_past_fraction_0(square_tiling_design):
    from rigidfold.foldfile import frame_to_pattern

    p = frame_to_pattern(read_fold(square_tiling_design / "pattern.fold").frame(None))
    path = K.fold_path(p, to=0.0, options=K.FoldOptions(max_steps=300))
    s = np.where(p.edges_assignment == "V", 1, np.where(p.edges_assignment == "M", -1, 0))
    assert path.fraction[-1] > 0.1                      # measured 0.0000 before the fix
    assert np.all(s * path.fold_angles >= -1e-12)       # every sign kept on the way
    assert path.max_isometry_error <= 1e-9


def test_degrees_version_agrees_and_leaves_other_entries_bit_for_bit():
    rng = np.random.default_rng(3)
    deg = rng.uniform(-180, 180, 400)
    deg[:4] = [180.0, -180.0, 1e-12, -1e-12]
    a = rng.choice(list("MVJFB"), 400)
    from rigidfold.assignment import assigned_fold_angles_deg

    out = assigned_fold_angles_deg(deg, a)
    ref = np.degrees(assigned_fold_angles(np.radians(deg), a))
    assert np.allclose(out, ref, rtol=0, atol=1e-12)
    same = out == deg
    assert np.array_equal(out[same], deg[same]) and same.sum() > 300
