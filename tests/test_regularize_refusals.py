"""What a user gets when a drawing cannot be regularised (issue 11, scope 1), end to end
through ``rigidfold import`` and ``rigidfold fold X.svg`` (and ``simulate X.svg`` for the
drawing beyond the tolerance).

The drawings are single degree-4 vertices in a 100 mm square, written here as SVG the
way Origami Simulator draws them (red mountain, blue valley, black border):

- drawn 10° off Kawasaki: no pattern within the tolerance has the fold. One stderr line
  naming the file, the vertex and the move, exit 2, no output. Second method: a lower
  bound of the move from the angle defect alone (below).
- Kawasaki holds but the assignment cannot fold: both creases around the strictly
  smallest sector are valleys, which the big-little-big lemma forbids (checked here from
  the drawing's own directions, not by rigidfold). The drawing *is* regularised (its
  imprecision removed) but no folded state with the assignment's signs exists, so the
  import says so and keeps Kawasaki only; ``fold`` then reports "blocked" with exit 3
  (ran, result not valid), not exit 2: the file is well formed, the design does not fold.
  The same geometry with an allowed assignment folds, so the geometry is not the cause.
- a singular system: least_norm regularises ``C Cᵀ`` (λ, escalated), so no drawing we
  could build reaches it (a centre vertex put on a triangle's edge is refused by the
  tolerance instead); the factorisation's failure is simulated to check what the user
  would get: one line, exit 2, no output.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from rigidfold import linalg
from rigidfold import regularize as reg
from rigidfold.cli import main
from rigidfold.errors import RigidfoldError
from rigidfold.svgread import read_svg

CENTRE = (50.0, 50.0)


def _run(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _ray_end(deg: float) -> tuple[float, float]:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    t = min(50 / abs(c) if abs(c) > 1e-12 else math.inf,
            50 / abs(s) if abs(s) > 1e-12 else math.inf)
    return CENTRE[0] + t * c, CENTRE[1] + t * s


def vertex_svg(path: Path, directions_deg, assignment: str) -> Path:
    """One interior vertex with creases towards ``directions_deg`` (ending on the border,
    coordinates to 3 decimals), ``assignment`` one letter (M/V) per crease."""
    lines = ['<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
             'viewBox="0 0 100 100">',
             '<path fill="none" stroke="#000000" d="M0,0H100V100H0Z"/>']
    for deg, a in zip(directions_deg, assignment):
        x, y = _ray_end(deg)
        colour = "#FF0000" if a == "M" else "#0000FF"
        lines.append(f'<line stroke="{colour}" x1="{CENTRE[0]}" y1="{CENTRE[1]}" '
                     f'x2="{x:.3f}" y2="{y:.3f}"/>')
    path.write_text("\n".join(lines + ["</svg>"]) + "\n")
    return path


def _drawn_sectors(path: Path) -> tuple[np.ndarray, list[str]]:
    """Sector angles (rad, CCW from the first crease) and the assignments of the creases
    that bound them, read from the SVG text with atan2 (not through rigidfold)."""
    ends = re.findall(r'stroke="(#[0-9A-F]+)" x1="[0-9.]+" y1="[0-9.]+" '
                      r'x2="([0-9.-]+)" y2="([0-9.-]+)"', path.read_text())
    phi = [(math.atan2(float(y) - CENTRE[1], float(x) - CENTRE[0]) % (2 * math.pi),
            "M" if c == "#FF0000" else "V") for c, x, y in ends]
    phi.sort()
    t = np.array([p for p, _ in phi])
    return np.diff(np.concatenate([t, [t[0] + 2 * math.pi]])), [a for _, a in phi]


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_a_vertex_drawn_off_kawasaki_is_refused_in_one_line_naming_file_vertex_and_move(
        tmp_path):
    svg = vertex_svg(tmp_path / "off.svg", (0, 50, 150, 270), "MVVV")
    sectors, _ = _drawn_sectors(svg)
    defect = abs(sectors[::2].sum() - sectors[1::2].sum())
    assert defect == pytest.approx(math.radians(20), abs=1e-4)   # 50+120 vs 100+90
    # second method, a lower bound of the least move d: the alternating sum is
    # 2 (phi_2 + phi_4 - phi_1 - phi_3) - 2 pi in the crease directions phi_k, and moving
    # both ends of a crease of length >= r by <= d turns it by <= 2 d / r, so the sum
    # changes by <= 16 d / r
    r = 50.0
    bound = defect * r / 16
    for cmd, out, *extra in (("import", tmp_path / "off.fold"),
                             ("fold", tmp_path / "out"),
                             ("simulate", tmp_path / "sim", "--thickness", "0.5mm",
                              "--material", "steel")):
        code, stdout, err = _run(cmd, svg, "-o", out, *extra)
        assert code == 2, (stdout, err)
        line = _one_line(err)
        assert str(svg) in line and "Traceback" not in err
        m = re.search(r"moves vertex (\d+) \(at ([0-9.e+-]+), ([0-9.e+-]+)\) by "
                      r"([0-9.e+-]+) mm, more than the tolerance ([0-9.e+-]+) mm", line)
        assert m, line
        move, tol = float(m.group(4)), float(m.group(5))
        assert move >= bound > tol
        assert "no pattern within it folds rigidly" in line
        assert not out.exists()
    # and with a tolerance above the move it is accepted, the move the same
    code, stdout, err = _run("import", svg, "-o", tmp_path / "off.fold",
                             "--regularize-tol", "5")
    assert code == 0, err
    assert f"largest vertex move {move:.3g} mm" in stdout


def test_an_assignment_that_cannot_fold_is_regularised_then_fold_says_blocked_exit_3(
        tmp_path):
    directions = (0, 50, 150, 280)             # sectors 50, 100, 130, 80: Kawasaki holds
    bad = vertex_svg(tmp_path / "forbidden.svg", directions, "VVVM")
    good = vertex_svg(tmp_path / "allowed.svg", directions, "MVVV")
    for svg, allowed in ((bad, False), (good, True)):
        sectors, assign = _drawn_sectors(svg)
        assert abs(sectors[::2].sum() - math.pi) < 1e-4            # Kawasaki (drawn)
        k = int(np.argmin(sectors))               # between crease k and crease k + 1
        assert sectors[k] < np.partition(sectors, 1)[1]            # strictly smallest
        # big-little-big: the creases around the smallest sector must differ
        assert (assign[k] != assign[(k + 1) % 4]) is allowed
    # the forbidden one: imported (it is only imprecise), with what is missing said
    code, stdout, err = _run("import", bad, "-o", tmp_path / "forbidden.fold")
    assert code == 0, err
    assert "only Kawasaki made exact" in stdout
    assert re.search(r"folds 2 crease\(s\) against their assignment", stdout)
    assert "only Kawasaki made exact" in (tmp_path / "forbidden.fold").read_text()
    # fold: blocked at the flat state, exit 3, what was tried and where it fails
    code, stdout, err = _run("fold", bad, "--to", "0.5", "-o", tmp_path / "out-bad")
    assert code == 3, (stdout, err)
    info = json.loads((tmp_path / "out-bad" / "fold.json").read_text())
    assert info["status"] == "blocked" and info["fold_fraction"] == 0.0
    assert "no branch out of the flat state keeps every crease's assigned sign" in \
        info["message"]
    assert "fail most at vertices [" in info["message"]
    assert "blocked" in stdout
    # the same geometry with an allowed assignment folds as asked
    code, stdout, err = _run("fold", good, "--to", "0.5", "-o", tmp_path / "out-good")
    assert code == 0, (stdout, err)
    info = json.loads((tmp_path / "out-good" / "fold.json").read_text())
    assert info["fold_fraction"] == pytest.approx(0.5, abs=1e-6)


def test_a_singular_system_is_one_line_exit_2_without_output(tmp_path, monkeypatch):
    svg = vertex_svg(tmp_path / "v.svg", (0, 50, 150, 280), "MVVV")
    assert read_svg(svg).pattern.n_faces > 0

    def failing(C, **kw):
        raise RigidfoldError("factorisation of C Cᵀ + λI failed at λ = 1e-04 × mean "
                             "diagonal: simulated")

    monkeypatch.setattr(reg, "least_norm", failing)
    monkeypatch.setattr(linalg, "least_norm", failing)
    for cmd, out in (("import", tmp_path / "v.fold"), ("fold", tmp_path / "out")):
        code, stdout, err = _run(cmd, svg, "-o", out)
        assert code == 2, (stdout, err)
        line = _one_line(err)
        assert line.startswith(f"rigidfold {cmd}: error: {svg}: regularisation failed: "
                               "the Kawasaki system is singular (factorisation of"), line
        assert not out.exists() and "Traceback" not in err
