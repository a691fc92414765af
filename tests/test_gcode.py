"""Tests of rig.profiles, rig.toolpath and rig.gcode (issue 6, items 1-3)."""

from __future__ import annotations

import numpy as np
import pytest

from rigidfold.errors import InputError
from rigidfold.export import crease_segments
from rigidfold.pattern import Pattern
from rig.gcode import MAX_LINE, estimate_time, gcode_lines, gcode_program, parse_gcode
from rig.profiles import load_profile, shipped_profiles
from rig.toolpath import build_job

MACHINES = ["laser-grbl", "scorer"]


def miura_grid(n: int = 5, h: float = 20.0, shuffle: int | None = 0) -> Pattern:
    """An n x n grid of h-mm squares (each split by a J diagonal): horizontal lines
    alternate M/V per line, vertical lines V/M; edges shuffled so the pattern's own order
    is a poor tool order."""
    X = np.array([[i * h, j * h] for j in range(n + 1) for i in range(n + 1)], float)

    def vid(i: int, j: int) -> int:
        return j * (n + 1) + i
    faces, assign = [], {}
    for j in range(n):
        for i in range(n):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)
            faces += [[a, b, c], [a, c, d]]
            assign[(a, c)] = "J"
    for j in range(1, n):
        for i in range(n):
            assign[(vid(i, j), vid(i + 1, j))] = "M" if j % 2 else "V"
    for i in range(1, n):
        for j in range(n):
            assign[(vid(i, j), vid(i, j + 1))] = "V" if i % 2 else "M"
    p = Pattern.from_faces(X, faces, assignment=assign)
    if shuffle is not None:
        perm = np.random.default_rng(shuffle).permutation(p.n_edges)
        p = p.replace(edges_vertices=p.edges_vertices[perm], edges_faces=p.edges_faces[perm],
                      edges_assignment=p.edges_assignment[perm])
    return p


def _key(profile, letter):
    op = profile.ops[letter]
    return op.power if profile.laser else op.z_mm


def _canon(segs: np.ndarray) -> np.ndarray:
    """Segments with endpoints sorted, rows sorted: order- and direction-free."""
    s = np.round(np.asarray(segs).reshape(-1, 2, 2), 6)
    flip = (s[:, 0, 0] > s[:, 1, 0]) | ((s[:, 0, 0] == s[:, 1, 0]) & (s[:, 0, 1] > s[:, 1, 1]))
    s[flip] = s[flip][:, ::-1]
    f = s.reshape(-1, 4)
    return f[np.lexsort(f.T[::-1])]


@pytest.fixture(params=MACHINES)
def profile(request):
    return load_profile(request.param)


# ------------------------------------------------------------------ profiles
def test_shipped_profiles_load():
    assert set(MACHINES) <= set(shipped_profiles())
    for name in MACHINES:
        p = load_profile(name)
        assert set(p.ops) == {"M", "V", "B", "C"}
        assert p.laser == (name == "laser-grbl")


def test_unknown_machine_lists_shipped():
    with pytest.raises(InputError, match="unknown machine 'nope'.*laser-grbl.*scorer"):
        load_profile("nope")


def test_bad_profile_names_the_key(tmp_path):
    src = (load_profile.__globals__["MACHINES_DIR"] / "laser-grbl.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("feed_mm_min = 1800.0\n", "", 1))
    with pytest.raises(InputError, match=r"ops\.M is missing the key 'feed_mm_min'"):
        load_profile(bad)
    bad.write_text(src.replace("bed_mm", "bed"))
    with pytest.raises(InputError, match="machine is missing the key 'bed_mm'"):
        load_profile(bad)
    bad.write_text("[machine\nlaser = true")
    with pytest.raises(InputError, match="malformed TOML"):
        load_profile(bad)


# ------------------------------------------------------------------ toolpaths
def test_toolpaths_are_clearance_shortened_creases(profile):
    """Every path segment lies on a crease of its letter; each straight crease line loses
    exactly 2 * clearance; F/J/U get nothing; borders close."""
    p = miura_grid(5, 20.0)
    job = build_job(p, profile)
    segs = crease_segments(p)
    letters = {q.letter for q in job.paths}
    assert letters == {"M", "V", "B"}
    for letter in ("M", "V"):
        c = profile.ops[letter].vertex_clearance_mm
        orig = segs[letter] + np.asarray(job.offset_mm)
        paths = [q for q in job.paths if q.letter == letter]
        for q in paths:
            for a in q.points:                   # on an original segment of this letter
                d = orig[:, 1] - orig[:, 0]
                t = np.clip(((a - orig[:, 0]) * d).sum(1) / (d * d).sum(1), 0, 1)
                dist = np.linalg.norm(orig[:, 0] + t[:, None] * d - a, axis=1).min()
                assert dist < 1e-9
            length = np.linalg.norm(np.diff(q.points, axis=0), axis=1).sum()
            assert length == pytest.approx(5 * 20.0 - 2 * c)   # one grid line, shortened
        total = sum(np.linalg.norm(np.diff(q.points, axis=0), axis=1).sum() for q in paths)
        n_lines = len(paths)
        assert total == pytest.approx(np.linalg.norm(orig[:, 1] - orig[:, 0], axis=1).sum()
                                      - 2 * c * n_lines)
    border = [q for q in job.paths if q.letter == "B"]
    assert len(border) == 1 and border[0].closed and job.paths[-1] is border[0]
    assert np.allclose(border[0].start, border[0].end)


def test_ordering_reduces_travel(profile):
    job = build_job(miura_grid(6, 15.0, shuffle=3), profile)
    assert job.travel_after_mm < job.travel_before_mm
    assert job.travel_after_mm < 0.6 * job.travel_before_mm


def test_bed_overshoot(profile):
    big = miura_grid(3, 250.0)
    with pytest.raises(InputError, match=r"beyond the bed"):
        build_job(big, profile)
    with pytest.raises(InputError, match=r"x = -10\.000 mm"):
        build_job(miura_grid(2, 10.0), profile, offset_mm=(-10.0, 0.0))


# ------------------------------------------------------------------ G-code
def test_gcode_reparses_to_the_job_segments(profile):
    """Emitted cutting moves, per tool setting, equal the job's (shortened) segments
    repeated for every pass; dashed operations cover exactly the on-fraction."""
    job = build_job(miura_grid(4, 20.0), profile)
    lines = gcode_lines(job, profile)
    parsed = parse_gcode(lines, laser=profile.laser)
    keys = {}
    for q in job.paths:
        keys.setdefault(_key(profile, q.letter), []).append(q)
    assert set(parsed) == set(keys)
    for key, paths in keys.items():
        op = profile.ops[paths[0].letter]
        expect = np.concatenate([q.segments() for q in paths for _ in range(op.passes)])
        got = parsed[key]
        if op.dash is None:
            np.testing.assert_allclose(_canon(got), _canon(expect), atol=1e-3)
        else:
            on, off = op.dash
            for q in paths:       # every dash lies on the path; on-length per the pattern
                L = np.linalg.norm(np.diff(q.points, axis=0), axis=1).sum()
                full, rest = divmod(L, on + off)
                want = op.passes * (full * on + min(rest, on))
                mine = [s for s in got if _on_path(s, q)]
                assert sum(np.linalg.norm(s[1] - s[0]) for s in mine) == pytest.approx(
                    want, abs=1e-3 * len(mine))
            assert len(got) == sum(len([s for s in got if _on_path(s, q)]) for q in paths)


def _on_path(seg, q) -> bool:
    P = q.points
    for a, b in zip(P[:-1], P[1:]):
        d = b - a
        ok = True
        for x in seg:
            t = np.clip((x - a) @ d / (d @ d), 0, 1)
            ok &= np.linalg.norm(a + t * d - x) < 1e-3
        if ok:
            return True
    return False


def test_tool_off_on_every_travel(profile):
    lines = gcode_lines(build_job(miura_grid(4, 20.0), profile), profile)
    z = 0.0
    s = 0.0
    for ln in lines:
        words = dict((w[0], w[1:]) for w in ln.split())
        if "S" in words:
            s = float(words["S"])
        if "Z" in words:
            z = float(words["Z"])
        if words.get("G") == "0" and ("X" in words or "Y" in words):
            if profile.laser:
                assert words.get("S") == "0", ln       # S0 on the G0 line itself
            else:
                assert z > 0, ln                       # tool up at safe height
    if profile.laser:
        assert lines[-2:] == ["M5 S0", "M2"] and s == 0


def test_lines_ascii_short_no_comments(profile):
    lines = gcode_lines(build_job(miura_grid(4, 20.0), profile), profile)
    assert lines[:2] == ["G21", "G90"]
    if profile.laser:
        assert lines[2] == "M4 S0"
    for ln in lines:
        assert ln.isascii() and 0 < len(ln) <= MAX_LINE < 80
        assert "(" not in ln and ";" not in ln and "\n" not in ln and "\r" not in ln
        assert not set(ln) & set("?!~")


def test_each_path_self_contained(profile):
    """Every path block opens with a G0 to the path's start, and its first cutting G1 line
    carries F (and S on a laser): resuming at any path is safe after the header."""
    job = build_job(miura_grid(4, 20.0), profile)
    prog = gcode_program(job, profile)
    assert len(prog.path_lines) == len(job.paths)
    for k, ((a, b), q) in enumerate(zip(prog.path_lines, job.paths)):
        block = prog.lines[a:b + 1]
        g0 = [ln for ln in block[:2] if ln.startswith("G0 X")][0]
        assert block[0].startswith("G0")
        xy = [float(w[1:]) for w in g0.split() if w[0] in "XY"]
        np.testing.assert_allclose(xy, q.start, atol=1e-3)
        first_cut = next(ln for ln in block if ln.startswith("G1 X"))
        assert " F" in first_cut
        if profile.laser:
            assert " S" in first_cut
        assert prog.path_of_line(a) == k == prog.path_of_line(b)
        # resuming: header + this path alone re-parses to this path's segments
        alone = parse_gcode(list(prog.lines[:prog.header_lines]) + list(block),
                            laser=profile.laser)
        assert set(alone) == {_key(profile, q.letter)}
    side = prog.sidecar()
    assert [e for d in side["paths"] for e in d["edges"]] == [e for q in job.paths
                                                              for e in q.edges]


def test_time_estimate_bounds(profile):
    """Acceleration makes a job slower than distance / feed, and never faster."""
    job = build_job(miura_grid(4, 20.0), profile)
    lines = gcode_lines(job, profile)
    t = estimate_time(lines, profile)
    from rig.gcode import _moves
    ideal = sum(np.linalg.norm(np.subtract(m.end, m.start)) /
                ((profile.max_feed_mm_min if m.rapid else m.feed_mm_min) / 60.0)
                for m in _moves(lines))
    assert t > ideal
    # one straight 100 mm move at 1800 mm/min, a = 500: t = L/v + v/a (trapezoid)
    v, a = 30.0, profile.acceleration_mm_s2
    one = estimate_time(["G21", "G90", "G1 X100 F1800 S100"], profile)
    assert one == pytest.approx(100.0 / v + v / a)


# ------------------------------------------------------------------ two-sided jobs, cuts
def _mirror_x(P: np.ndarray, lo: float, hi: float) -> np.ndarray:
    Q = np.array(P, dtype=float)
    Q[..., 0] = lo + hi - Q[..., 0]
    return Q


def test_two_sided_back_is_the_mirror_and_marks_register(profile):
    """The back job's creases are the front-placed creases mirrored about the pattern's
    centre line, and its registration crosses are the mirror of the front job's, so
    after a left-right flip of the sheet they fall on the ones cut from the front."""
    cp = miura_grid(4, 20.0)
    front = build_job(cp, profile, letters="M", registration_mm=5.0)
    back = build_job(cp, profile, letters="V", mirror=True, registration_mm=5.0)
    plain = build_job(cp, profile, letters="V", registration_mm=5.0)
    crease = [q for q in plain.paths if q.edges]
    P = np.concatenate([q.points for q in build_job(cp, profile, registration_mm=5.0).paths
                        if q.edges])
    assert plain.offset_mm == back.offset_mm == front.offset_mm
    # every crease vertex of the full pattern sits inside the box used for the mirror
    lo, hi = 0.0 + 8.0, 80.0 + 8.0   # offset + margin + arm, then the 80 mm grid
    assert P[:, 0].min() >= lo - 1e-9 and P[:, 0].max() <= hi + 1e-9
    got = np.concatenate([q.segments() for q in back.paths if q.edges])
    want = _mirror_x(np.concatenate([q.segments() for q in crease]), lo, hi)
    np.testing.assert_allclose(_canon(got), _canon(want), atol=1e-9)
    marks_f = np.concatenate([q.segments() for q in front.paths if not q.edges])
    marks_b = np.concatenate([q.segments() for q in back.paths if not q.edges])
    assert len(marks_f) == len(marks_b) == 6           # three crosses of two strokes
    np.testing.assert_allclose(_canon(marks_b), _canon(_mirror_x(marks_f, lo, hi)),
                               atol=1e-9)
    # the crosses come first and sit 5 mm outside the pattern's box, on the bed
    k = sum(1 for q in front.paths if not q.edges)
    assert all(not q.edges for q in front.paths[:k]) and all(q.edges for q in front.paths[k:])
    centres = {tuple(np.round(q.points.mean(axis=0), 6)) for q in front.paths[:k]}
    assert centres == {(3.0, 3.0), (93.0, 3.0), (3.0, 93.0)}
    # the letters split as asked
    assert {q.letter for q in front.paths if q.edges} == {"M"}
    assert {q.letter for q in back.paths if q.edges} == {"V"}


def _ring(n_vertices: int, r: float, centre=(0.0, 0.0)) -> tuple[np.ndarray, list]:
    t = np.linspace(0, 2 * np.pi, n_vertices, endpoint=False)
    return np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)], 1), t


def test_inner_cuts_before_the_contours_around_them(profile):
    """Nested closed cut loops: each loop is cut before every loop enclosing it, and
    borders come last, whatever the pattern's own edge order."""
    rng = np.random.default_rng(4)
    radii = [40.0, 10.0, 25.0]                     # middle ring, inner, outer (shuffled)
    pts = [np.zeros((1, 2))]
    for r in sorted(radii):
        pts.append(_ring(12, r)[0])
    X = np.vstack(pts)                             # 0 = centre, rings of 12 from 1
    n_r = 12
    faces = []
    ring = [np.arange(1 + k * n_r, 1 + (k + 1) * n_r) for k in range(3)]
    for i in range(n_r):                           # a fan, then quads split in two
        faces.append([0, ring[0][i], ring[0][(i + 1) % n_r]])
        for k in range(2):
            a, b = ring[k][i], ring[k][(i + 1) % n_r]
            c, d = ring[k + 1][(i + 1) % n_r], ring[k + 1][i]
            faces += [[a, d, c], [a, c, b]]
    assign = {}
    for k, letter in ((0, "C"), (1, "C")):
        for i in range(n_r):
            assign[(int(ring[k][i]), int(ring[k][(i + 1) % n_r]))] = letter
    p = Pattern.from_faces(np.c_[X, np.zeros(len(X))], faces, assignment=assign)
    perm = rng.permutation(p.n_edges)
    p = p.replace(edges_vertices=p.edges_vertices[perm], edges_faces=p.edges_faces[perm],
                  edges_assignment=p.edges_assignment[perm])
    job = build_job(p, profile, offset_mm=(10.0, 10.0))
    loops = [q for q in job.paths if q.closed]
    sizes = [np.ptp(q.points[:, 0]) for q in loops]
    letters = [q.letter for q in loops]
    assert letters == ["C", "C", "B"]               # the boundary ring is the border
    assert sizes == sorted(sizes)                   # inner first
    assert job.paths[-1].letter == "B"


def test_vertex_relief_holes(profile):
    """One closed hole per vertex where panels meet (an end of an M/V/U/C edge), every
    polygon vertex on the circle and every chord within RELIEF_CHORD_MM of it; the holes
    are cut after the creases and before the border, on the bed, and re-parse from the
    G-code as cutting moves with the C operation's setting."""
    from rig.toolpath import RELIEF_CHORD_MM

    cp = miura_grid(4, 20.0)
    r = 0.6
    job = build_job(cp, profile, vertex_relief_mm=r)
    plain = build_job(cp, profile)
    holes = [q for q in job.paths if q.kind == "relief"]
    ends = np.unique(cp.edges_vertices[np.isin(cp.edges_assignment, list("MVUC"))])
    assert len(holes) == len(ends)
    shift = np.asarray(job.offset_mm) - cp.vertices_coords[:, :2].min(axis=0)
    centres = cp.vertices_coords[ends, :2] + shift
    got = np.array([q.points[:-1].mean(axis=0) for q in holes])
    np.testing.assert_allclose(_canon(np.stack([got, got], 1)),
                               _canon(np.stack([centres, centres], 1)), atol=1e-9)
    for q, c in zip(holes, got):
        assert q.closed and q.letter == "C" and np.array_equal(q.points[0], q.points[-1])
        rad = np.linalg.norm(q.points - c, axis=1)
        np.testing.assert_allclose(rad, r, atol=1e-12)
        mids = 0.5 * (q.points[:-1] + q.points[1:])
        assert (r - np.linalg.norm(mids - c, axis=1)).max() <= RELIEF_CHORD_MM + 1e-12
    kinds = [q.letter for q in job.paths]
    first_hole = next(i for i, q in enumerate(job.paths) if q.kind == "relief")
    assert set(kinds[:first_hole]) <= {"M", "V"} and kinds[-1] == "B"
    assert all(q.letter in ("C", "B") for q in job.paths[first_hole:])
    P = np.concatenate([q.points for q in job.paths])
    assert P.min() >= -1e-9                       # the pattern moved in by r
    assert job.offset_mm[0] == pytest.approx(plain.offset_mm[0] + r)
    parsed = parse_gcode(gcode_lines(job, profile), laser=profile.laser)
    key = _key(profile, "C")                      # borders may share the setting
    want = sum((len(q.points) - 1) * profile.ops[q.letter].passes for q in job.paths
               if _key(profile, q.letter) == key)
    assert len(parsed[key]) == want
    holes_cut = {tuple(np.round(s[0], 3)) for s in parsed[key]}
    assert all(tuple(np.round(q.points[0], 3)) in holes_cut for q in holes)


def test_vertex_relief_cli(tmp_path, capsys):
    from rigidfold.cli import main
    from rigidfold.foldfile import write_fold

    write_fold(tmp_path / "cp.fold", miura_grid(3, 20.0))
    assert main(["gcode", str(tmp_path / "cp.fold"), "--machine", "laser-grbl",
                 "--vertex-relief", "0.5", "-o", str(tmp_path / "cp.gcode"), "-q"]) == 0
    import json

    side = json.loads((tmp_path / "cp.json").read_text())
    assert side["vertex_relief_mm"] == 0.5
    assert side["relief_holes"] == sum(p["kind"] == "relief" for p in side["paths"]) > 0
    assert main(["gcode", str(tmp_path / "cp.fold"), "--machine", "laser-grbl",
                 "--vertex-relief=-1", "-o", str(tmp_path / "x.gcode")]) == 2
    assert "--vertex-relief: must be a finite number with 0 <= x" in capsys.readouterr().err
    assert not (tmp_path / "x.gcode").exists()


def test_unitless_pattern_cli_error_names_the_file_and_the_option(corpus, tmp_path, capsys):
    """diagonal-cp.fold (FOLD spec examples) has no frame_unit, so its unit is 'unit': the
    error names the file and --scale-mm (not the library's scale_mm= keyword), exit 2,
    nothing written; with --scale-mm it is cut, and a scale that contradicts a length unit
    is refused naming the file and the option."""
    from rigidfold.cli import main
    from rigidfold.foldfile import write_fold

    src = corpus / "fold-spec" / "diagonal-cp.fold"
    out = tmp_path / "d.gcode"
    assert main(["gcode", str(src), "--machine", "laser-grbl", "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"{src}: its unit is 'unit'" in err and "--scale-mm MM" in err
    assert "scale_mm" not in err and not out.exists()
    assert main(["gcode", str(src), "--machine", "laser-grbl", "--scale-mm", "100",
                 "-o", str(out), "-q"]) == 0
    assert out.is_file()
    mm = tmp_path / "cp.fold"
    write_fold(mm, miura_grid(3, 20.0))           # unit mm
    assert main(["gcode", str(mm), "--machine", "laser-grbl", "--scale-mm", "2",
                 "-o", str(tmp_path / "x.gcode"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{mm}: --scale-mm 2 contradicts its unit 'mm'" in err and "scale_mm" not in err
    assert not (tmp_path / "x.gcode").exists()
