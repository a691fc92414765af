"""Tests of rigidfold.export: the design FOLD file, DXF, PDF, OBJ/GLB/STL, atomic writes,
and the ``develop`` / ``export`` subcommand functions.

Files are read back with independent readers (json, ezdxf, a regex over the PDF bytes,
trimesh) and compared with the pattern's own arrays, not with the writer's helpers.
"""

from __future__ import annotations

import argparse
import json
import os
import re
from collections import defaultdict

import numpy as np
import pytest

from rigidfold import export
from rigidfold.cli import design as design_cli, files as files_cli
from rigidfold.develop import develop
from rigidfold.errors import InputError
from rigidfold.foldfile import read_fold, read_pattern, write_fold
from rigidfold.pattern import Pattern

from test_develop import cone_strip, pleated

ezdxf = pytest.importorskip("ezdxf")
trimesh = pytest.importorskip("trimesh")

PT_PER_MM = 72.0 / 25.4
# DXF layer of each letter, as the module docstring documents it (F drawn as U)
LAYER = {"M": "MOUNTAIN", "V": "VALLEY", "B": "BORDER", "C": "CUT", "U": "UNASSIGNED",
         "F": "UNASSIGNED", "J": "FACET"}
ACI = {"MOUNTAIN": 1, "VALLEY": 5, "BORDER": 7, "CUT": 3, "UNASSIGNED": 6, "FACET": 2}


@pytest.fixture(scope="module")
def folded():
    """A pleated sheet (mm) with M, V, J, B and a few F, U and C edges."""
    p, _ = pleated(seed=11)
    a = p.edges_assignment.copy()
    inner = np.flatnonzero(a == "J")
    a[inner[:3]] = "F"
    a[inner[3:6]] = "U"
    border = np.flatnonzero(a == "B")
    a[border[:2]] = "C"
    return p.replace(edges_assignment=a)


@pytest.fixture(scope="module")
def flat(folded):
    d = develop(folded)
    assert d.success, d.message
    return d.pattern


@pytest.fixture(scope="module")
def saddle():
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    res = solve(tessellate(example("saddle"), scale=0.8))
    assert res.success, res.message
    return res.pattern


def canonical(segments) -> np.ndarray:
    """(K, 4) segments with endpoints ordered, rows sorted (order-free comparison)."""
    s = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    swap = (s[:, 0, 0] > s[:, 1, 0]) | ((s[:, 0, 0] == s[:, 1, 0]) & (s[:, 0, 1] > s[:, 1, 1]))
    s[swap] = s[swap][:, ::-1]
    s = s.reshape(-1, 4)
    return s[np.lexsort(s.T[::-1])]


def expected_by_layer(p: Pattern, scale: float, facets: bool = False) -> dict[str, np.ndarray]:
    X = p.vertices_coords[:, :2] * scale
    out = defaultdict(list)
    for (u, v), a in zip(p.edges_vertices.tolist(), p.edges_assignment.tolist()):
        if a == "J" and not facets:
            continue
        out[LAYER[a]].append([X[u], X[v]])
    return {k: canonical(v) for k, v in out.items()}


def dxf_by_layer(path) -> dict[str, np.ndarray]:
    doc = ezdxf.readfile(str(path))
    out = defaultdict(list)
    for e in doc.modelspace():
        assert e.dxftype() == "LINE"
        assert e.dxf.start.z == 0 and e.dxf.end.z == 0
        out[e.dxf.layer].append([[e.dxf.start.x, e.dxf.start.y], [e.dxf.end.x, e.dxf.end.y]])
    return {k: canonical(v) for k, v in out.items()}


def assert_same_segments(got, want, atol=1e-6):
    assert set(got) == set(want)
    for layer in want:
        assert got[layer].shape == want[layer].shape, layer
        assert np.abs(got[layer] - want[layer]).max() <= atol, layer


def pdf_pages(path) -> list[tuple[float, float]]:
    data = open(path, "rb").read()
    assert data.startswith(b"%PDF-")
    boxes = re.findall(rb"/Type /Page\b(?!s).*?/MediaBox \[ *([-\d. ]+?) *\]", data, re.S)
    pages = len(re.findall(rb"/Type /Page\b(?!s)", data))
    assert len(boxes) == pages
    out = []
    for b in boxes:
        x0, y0, x1, y1 = (float(v) for v in b.split())
        assert x0 == 0 and y0 == 0
        out.append((x1, y1))
    return out


def listing(directory) -> list[str]:
    return sorted(os.listdir(directory))


# ============================================================================ FOLD
def test_design_fold_frames(tmp_path, saddle):
    from rigidfold.examples import example
    from rigidfold.tessellate import tessellate

    initial = tessellate(example("saddle"), scale=0.8)
    d = develop(saddle)
    path = tmp_path / "pattern.fold"
    export.write_design_fold(path, saddle, d.pattern, initial, title="saddle")
    raw = json.loads(path.read_text())
    assert raw["frame_classes"] == ["foldedForm"]
    assert len(raw["vertices_coords"][0]) == 3
    cp, init = raw["file_frames"]
    assert cp["frame_classes"] == ["creasePattern"]
    assert cp["frame_parent"] == 0 and cp["frame_inherit"] is True
    assert {len(r) for r in cp["vertices_coords"]} == {2}
    assert "2D" in cp["frame_attributes"]
    assert np.allclose(cp["edges_foldAngle"], 0.0)
    assert init["frame_classes"] == ["foldedForm", "rigidfold:initialEstimate"]
    # read back: coordinates bit-identical, topology and letters shared
    back = read_pattern(path, frame="creasePattern")
    assert np.array_equal(back.vertices_coords, d.pattern.vertices_coords)
    assert np.array_equal(back.faces_vertices, saddle.faces_vertices)
    assert np.array_equal(back.edges_assignment, saddle.edges_assignment)
    top = read_pattern(path)
    assert np.array_equal(top.vertices_coords, saddle.vertices_coords)
    assert np.array_equal(read_pattern(path, frame=2).vertices_coords, initial.vertices_coords)
    assert listing(tmp_path) == ["pattern.fold"]


def test_design_fold_refuses_a_folded_crease_pattern(tmp_path, folded):
    with pytest.raises(InputError, match="must be a flat crease pattern"):
        export.write_design_fold(tmp_path / "x.fold", folded, folded)
    assert listing(tmp_path) == []


# ============================================================================ DXF
def test_dxf_round_trip_by_layer(tmp_path, flat):
    path = tmp_path / "cp.dxf"
    export.write_dxf(path, flat)
    assert_same_segments(dxf_by_layer(path), expected_by_layer(flat, 1.0))
    doc = ezdxf.readfile(str(path))
    assert doc.header["$INSUNITS"] == 4 and doc.header["$MEASUREMENT"] == 1
    layers = {layer.dxf.name: layer.dxf.color for layer in doc.layers}
    for name in ("MOUNTAIN", "VALLEY", "BORDER", "CUT", "UNASSIGNED"):
        assert layers[name] == ACI[name]
    assert "FACET" not in layers
    for e in doc.modelspace():
        assert e.dxf.color == 256                  # BYLAYER


def test_dxf_lines_are_sound_model_space_entities(tmp_path, flat):
    """The LINEs are written as text into ezdxf's document: ezdxf's audit finds nothing
    to fix, every handle is unique and below $HANDSEED, and the model space owns them."""
    path = tmp_path / "cp.dxf"
    export.write_dxf(path, flat, facets=True)
    doc = ezdxf.readfile(str(path))
    auditor = doc.audit()
    assert not auditor.errors and not auditor.fixes
    lines = doc.modelspace().query("LINE")
    assert len(lines) == flat.n_edges
    handles = [int(e.dxf.handle, 16) for e in lines]
    assert len(set(handles)) == len(handles)
    every = [int(e.dxf.handle, 16) for e in doc.entitydb.values() if e.dxf.handle]
    assert len(set(every)) == len(every)
    assert max(every) < int(doc.header["$HANDSEED"], 16)
    owner = doc.modelspace().block_record_handle
    assert all(e.dxf.owner == owner for e in lines)


def test_dxf_facets_layer_is_off(tmp_path, flat):
    path = tmp_path / "cp.dxf"
    export.write_dxf(path, flat, facets=True)
    got = dxf_by_layer(path)
    assert_same_segments(got, expected_by_layer(flat, 1.0, facets=True))
    layer = ezdxf.readfile(str(path)).layers.get("FACET")
    assert layer.color == 2 and layer.is_off() and layer.dxf.plot == 0   # off: colour < 0


def test_fold_to_dxf_on_a_solved_example(tmp_path, saddle):
    """FOLD -> DXF: the crease pattern frame of a design file, read back by layer."""
    fold = tmp_path / "pattern.fold"
    export.write_design_fold(fold, saddle, develop(saddle).pattern)
    args = export_args(fold, dxf=tmp_path / "cp.dxf")
    assert files_cli.cmd_export(args) == 0
    cp = read_pattern(fold, frame="creasePattern")
    assert_same_segments(dxf_by_layer(tmp_path / "cp.dxf"), expected_by_layer(cp, 1.0))


@pytest.mark.parametrize("unit, factor", [("cm", 10.0), ("in", 25.4), ("m", 1000.0)])
def test_dxf_converts_length_units_to_mm(tmp_path, flat, unit, factor):
    p = flat.replace(meta={**flat.meta, "unit": unit})
    export.write_dxf(tmp_path / "cp.dxf", p)
    assert_same_segments(dxf_by_layer(tmp_path / "cp.dxf"), expected_by_layer(p, factor),
                         atol=1e-6 * factor)


def test_unitless_pattern_needs_a_scale(tmp_path, flat):
    p = flat.replace(meta={**flat.meta, "unit": "unit"})
    for write in (export.write_dxf, export.write_pdf):
        with pytest.raises(InputError, match="not a length.*scale_mm"):
            write(tmp_path / "cp.out", p)
    assert listing(tmp_path) == []
    export.write_dxf(tmp_path / "cp.dxf", p, scale_mm=2.0)
    assert_same_segments(dxf_by_layer(tmp_path / "cp.dxf"), expected_by_layer(p, 2.0))
    with pytest.raises(InputError, match="positive"):
        export.write_dxf(tmp_path / "cp.dxf", p, scale_mm=-1.0)
    # a length unit is drawn at 1:1: a scale may repeat it but not contradict it
    export.write_dxf(tmp_path / "cp.dxf", flat, scale_mm=1.0)
    with pytest.raises(InputError, match="contradicts the pattern's unit 'mm'"):
        export.write_dxf(tmp_path / "cp.dxf", flat, scale_mm=2.0)


def test_pdf_larger_than_a_viewer_page_must_be_tiled(tmp_path, flat):
    huge = flat.replace(meta={**flat.meta, "unit": "m"})      # 12 m x 8 m
    with pytest.raises(InputError, match="tile the sheet"):
        export.write_pdf(tmp_path / "cp.pdf", huge)
    assert listing(tmp_path) == []


def test_crease_pattern_must_be_flat(tmp_path, folded):
    with pytest.raises(InputError, match="develop the folded form first"):
        export.write_dxf(tmp_path / "cp.dxf", folded)
    assert listing(tmp_path) == []


# ============================================================================ PDF
def test_pdf_one_page_of_the_sheet_size(tmp_path, saddle):
    d = develop(saddle)
    path = tmp_path / "cp.pdf"
    info = export.write_pdf(path, d.pattern, title="saddle")
    W, H = d.sheet_size                           # mm, pattern unit is mm
    m = 10.0
    # page = sheet (at least 70 mm wide for the legend) + 10 mm margins + 28 mm legend band
    want = ((max(W, 70.0) + 2 * m) * PT_PER_MM, (H + 2 * m + 28.0) * PT_PER_MM)
    (page,) = pdf_pages(path)
    assert page == pytest.approx(want, abs=1e-3)
    assert info["pages"] == 1 and info["sheet_mm"] == pytest.approx((W, H))
    assert info["scale_bar_mm"] in (1, 2, 5, 10, 20, 50, 100, 200, 500)
    assert info["scale_bar_mm"] <= 0.4 * (max(W, 70.0))


def test_pdf_draws_each_letter_as_one_path_that_looks_like_a_line_per_segment(saddle):
    """The PDF strokes every letter's segments as one path (moveto/lineto pairs): drawn
    with the same style, it must ink what one line per segment inks (Agg render of both;
    only antialiasing where strokes overlap may differ), and no segment may be dropped
    by path simplification."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    segs = export.crease_segments(develop(saddle).pattern)
    pts = np.concatenate([s.reshape(-1, 2) for s in segs.values()])

    def render(one_path):
        fig = Figure(figsize=(5, 5), dpi=150)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.set_xlim(pts[:, 0].min(), pts[:, 0].max())
        ax.set_ylim(pts[:, 1].min(), pts[:, 1].max())
        ax.set_axis_off()
        for letter, seg in segs.items():
            st = export.PDF_STYLES[letter]
            if one_path:
                patch = export._segments_patch(seg, st, clip_on=False)
                assert len(patch.get_path().vertices) == 2 * len(seg)
                assert not patch.get_path().should_simplify
                ax.add_artist(patch)
            else:
                ax.add_collection(LineCollection(
                    seg, colors=st["color"], linestyles=[st["linestyle"]],
                    linewidths=st["linewidth"], capstyle="round", clip_on=False))
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba(), dtype=float) / 255.0

    a, b = render(False), render(True)
    d = np.abs(a - b).max(axis=2)
    inked = (a[..., :3].min(axis=2) < 0.99).sum()
    assert inked > 0.05 * d.size
    assert d.max() < 0.5 and (d > 0.1).sum() < 0.01 * inked


def test_pdf_small_sheet_is_widened_for_the_legend(tmp_path):
    p = Pattern.from_faces([[0, 0], [20, 0], [0, 10]], [[0, 1, 2]])
    export.write_pdf(tmp_path / "s.pdf", p)
    (page,) = pdf_pages(tmp_path / "s.pdf")
    assert page == pytest.approx(((70 + 20) * PT_PER_MM, (10 + 20 + 28) * PT_PER_MM),
                                 abs=1e-3)


@pytest.mark.parametrize("paper, size", [("a4", (210.0, 297.0)), ("letter", (215.9, 279.4))])
def test_pdf_tiles(tmp_path, flat, paper, size):
    scale = 40.0                                  # the 12 x 8 sheet at 480 x 320 mm
    unitless = flat.replace(meta={**flat.meta, "unit": "unit"})
    path = tmp_path / "cp.pdf"
    info = export.write_pdf(path, unitless, scale_mm=scale, page=paper, facets=True)
    W, H = (scale * v for v in np.ptp(flat.vertices_coords[:, :2], axis=0))
    # fewest tiles over portrait and landscape; window = page - margins - legend band
    best = min((int(np.ceil(W / (pw - 20))) * int(np.ceil(H / (ph - 48))), (pw, ph))
               for pw, ph in (size, size[::-1]))
    pages = pdf_pages(path)
    assert len(pages) == best[0] == info["pages"] > 1
    for page in pages:
        assert page == pytest.approx(tuple(v * PT_PER_MM for v in best[1]), abs=1e-3)


def test_pdf_bad_page(tmp_path, flat):
    with pytest.raises(InputError, match="page must be"):
        export.write_pdf(tmp_path / "cp.pdf", flat, page="a3")
    assert listing(tmp_path) == []


# ============================================================================ meshes
def test_obj_round_trip(tmp_path, saddle):
    export.export_mesh(saddle, tmp_path / "f.obj")
    m = trimesh.load(tmp_path / "f.obj", process=False, force="mesh")
    assert np.array_equal(m.faces, saddle.faces_vertices)
    assert np.abs(m.vertices - saddle.vertices_coords).max() <= 1e-12


def test_glb_round_trip_in_metres(tmp_path, saddle):
    export.export_mesh(saddle, tmp_path / "f.glb")
    m = trimesh.load(tmp_path / "f.glb", process=False, force="mesh")
    assert np.array_equal(m.faces, saddle.faces_vertices)
    want = saddle.vertices_coords / 1000.0        # mm -> m (glTF)
    assert np.abs(m.vertices - want).max() <= 1e-7 * np.abs(want).max()   # float32


def test_stl_round_trip_triangles(tmp_path, saddle):
    export.export_mesh(saddle, tmp_path / "f.stl")
    m = trimesh.load(tmp_path / "f.stl", process=False, force="mesh")
    got = m.vertices[m.faces]                     # STL is a soup: compare triangles
    want = saddle.vertices_coords[saddle.faces_vertices]
    assert got.shape == want.shape
    assert np.abs(got - want).max() <= 1e-6 * np.abs(want).max()         # float32


def test_mesh_format_from_suffix(tmp_path, saddle):
    with pytest.raises(InputError, match="cannot tell the mesh format"):
        export.export_mesh(saddle, tmp_path / "f.xyz")
    export.export_mesh(saddle, tmp_path / "f.bin", file_type="stl")
    assert listing(tmp_path) == ["f.bin"]


# ============================================================================ atomicity
WRITERS = {
    "dxf": lambda path, folded, flat: export.write_dxf(path, flat),
    "pdf": lambda path, folded, flat: export.write_pdf(path, flat),
    "obj": lambda path, folded, flat: export.export_mesh(folded, path),
    "glb": lambda path, folded, flat: export.export_mesh(folded, path),
    "stl": lambda path, folded, flat: export.export_mesh(folded, path),
    "fold": lambda path, folded, flat: export.write_design_fold(path, folded, flat),
}


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_failure_leaves_no_file(tmp_path, monkeypatch, folded, flat, kind):
    """A failure after the content is written (at the flush) leaves neither the file nor
    a temporary file, and an existing file is untouched."""
    def boom(fd):
        raise OSError(28, "No space left on device")

    path = tmp_path / f"out.{kind}"
    with monkeypatch.context() as mp:
        mp.setattr(os, "fsync", boom)
        with pytest.raises(OSError, match="No space"):
            WRITERS[kind](path, folded, flat)
    assert listing(tmp_path) == []
    path.write_bytes(b"old")
    with monkeypatch.context() as mp:
        mp.setattr(os, "fsync", boom)
        with pytest.raises(OSError):
            WRITERS[kind](path, folded, flat)
    assert listing(tmp_path) == [path.name] and path.read_bytes() == b"old"
    WRITERS[kind](path, folded, flat)              # and without the failure it works
    assert listing(tmp_path) == [path.name] and path.read_bytes() != b"old"


def test_dxf_failure_midway_through_the_library(tmp_path, monkeypatch, flat):
    """ezdxf dies halfway through writing the document: nothing is left behind."""
    def half(self, stream, *a, **k):
        stream.write("  0\nSECTION\n  2\nHEADER\n")
        raise RuntimeError("disk went away")

    monkeypatch.setattr(ezdxf.document.Drawing, "write", half)
    with pytest.raises(RuntimeError, match="disk went away"):
        export.write_dxf(tmp_path / "cp.dxf", flat)
    assert listing(tmp_path) == []


# ============================================================================ the commands
def develop_args(fold, output, **kw) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    design_cli.add_develop_arguments(p)
    argv = [str(fold), "-o", str(output), "-q"]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return p.parse_args(argv)


def export_args(fold, **kw) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    files_cli.add_export_arguments(p)
    argv = [str(fold), "-q"]
    for k, v in kw.items():
        if v is True:
            argv.append(f"--{k.replace('_', '-')}")
        else:
            argv += [f"--{k.replace('_', '-')}", str(v)]
    return p.parse_args(argv)


def test_cmd_develop(tmp_path, folded):
    src = tmp_path / "folded.fold"
    write_fold(src, folded)
    args = develop_args(src, tmp_path / "cp.fold", json=tmp_path / "dev.json")
    assert design_cli.cmd_develop(args) == 0
    doc = read_fold(tmp_path / "cp.fold")
    assert doc.frame_classes(0) == ("foldedForm",) and doc.frame_classes(1) == ("creasePattern",)
    cp = read_pattern(tmp_path / "cp.fold", frame="creasePattern")
    rel = np.abs(cp.edge_lengths / folded.edge_lengths - 1)
    assert rel.max() <= 1e-12
    assert read_pattern(tmp_path / "cp.fold").meta["develop"]["status"] == "valid"
    assert json.loads((tmp_path / "dev.json").read_text())["success"] is True


def test_cmd_develop_keeps_the_initial_estimate(tmp_path, saddle):
    from rigidfold.examples import example
    from rigidfold.tessellate import tessellate

    initial = tessellate(example("saddle"), scale=0.8)
    src = tmp_path / "pattern.fold"
    write_fold(src, saddle, frames=[(initial, ("foldedForm", "rigidfold:initialEstimate"),
                                     "initial")])
    assert design_cli.cmd_develop(develop_args(src, tmp_path / "cp.fold")) == 0
    doc = read_fold(tmp_path / "cp.fold")
    assert [doc.frame_classes(k) for k in range(doc.n_frames)] == [
        ("foldedForm",), ("creasePattern",), ("foldedForm", "rigidfold:initialEstimate")]
    assert np.array_equal(read_pattern(tmp_path / "cp.fold", frame=2).vertices_coords,
                          initial.vertices_coords)


def test_cmd_develop_refuses_and_writes_nothing(tmp_path):
    from rigidfold.examples import example
    from rigidfold.tessellate import tessellate

    src = tmp_path / "initial.fold"
    write_fold(src, tessellate(example("saddle"), scale=0.8))
    with pytest.raises(InputError, match="not developable") as exc:
        design_cli.cmd_develop(develop_args(src, tmp_path / "cp.fold"))
    assert str(src) in str(exc.value)            # the CLI prints it as one line
    assert listing(tmp_path) == ["initial.fold"]


def test_cmd_develop_overlap_exits_3_with_outputs(tmp_path):
    p, _, _ = cone_strip(beta=0.3)
    src = tmp_path / "spiral.fold"
    write_fold(src, p)
    assert design_cli.cmd_develop(develop_args(src, tmp_path / "cp.fold")) == 3
    raw = json.loads((tmp_path / "cp.fold").read_text())
    assert raw["file_title"].startswith("NOT VALID (overlapping)")
    assert raw["file_frames"][0]["frame_classes"] == ["creasePattern"]


def test_cmd_export_everything(tmp_path, folded):
    src = tmp_path / "folded.fold"
    write_fold(src, folded)                      # no crease pattern frame: developed here
    args = export_args(src, dxf=tmp_path / "cp.dxf", pdf=tmp_path / "cp.pdf",
                       obj=tmp_path / "f.obj", glb=tmp_path / "f.glb", stl=tmp_path / "f.stl",
                       page="a4")
    assert files_cli.cmd_export(args) == 0
    assert listing(tmp_path) == ["cp.dxf", "cp.pdf", "f.glb", "f.obj", "f.stl", "folded.fold"]
    cp = develop(read_pattern(src)).pattern
    assert_same_segments(dxf_by_layer(tmp_path / "cp.dxf"), expected_by_layer(cp, 1.0))
    m = trimesh.load(tmp_path / "f.obj", process=False, force="mesh")
    assert np.abs(m.vertices - folded.vertices_coords).max() <= 1e-12


def test_cmd_export_svg_and_errors(tmp_path, folded):
    src = tmp_path / "folded.fold"
    write_fold(src, folded)
    with pytest.raises(InputError, match="nothing to export"):
        files_cli.cmd_export(export_args(src))
    try:
        import rigidfold.svgwrite  # noqa: F401
    except ImportError:
        with pytest.raises(InputError, match="--svg is not available"):
            files_cli.cmd_export(export_args(src, svg=tmp_path / "cp.svg"))
    else:
        from rigidfold.svgread import read_svg

        plain, _ = pleated(seed=11)               # a closed border (no C on it)
        write_fold(tmp_path / "plain.fold", plain)
        assert files_cli.cmd_export(export_args(tmp_path / "plain.fold",
                                             svg=tmp_path / "cp.svg")) == 0
        back = read_svg(tmp_path / "cp.svg")
        counts = back.pattern.counts()["edges_assignment"]
        for letter in ("M", "V"):
            assert counts[letter] == int((plain.edges_assignment == letter).sum())
        # the folded form's fold angles travel as data-foldAngle
        rho = np.degrees(plain.fold_angles)
        got = back.fold_angles_deg[np.isin(back.pattern.edges_assignment, ("M", "V"))]
        assert np.allclose(np.sort(got), np.sort(rho[np.isin(plain.edges_assignment,
                                                             ("M", "V"))]), atol=1e-9)
    unitless = tmp_path / "unitless.fold"
    write_fold(unitless, folded.replace(meta={**folded.meta, "unit": "unit"}))
    with pytest.raises(InputError, match="scale-mm") as exc:
        files_cli.cmd_export(export_args(unitless, dxf=tmp_path / "u.dxf"))
    assert str(unitless) in str(exc.value)
    assert files_cli.cmd_export(export_args(unitless, dxf=tmp_path / "u.dxf", scale_mm=3)) == 0
