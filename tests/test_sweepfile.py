"""The sweep file: strict reading (errors name the key), expansion and run keys."""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path

import pytest

from rigidfold.errors import InputError
from rigidfold.sweepfile import DEFAULTS, PARAMETERS, STAGES, read_sweep, run_key

EXAMPLE = Path(__file__).resolve().parents[1] / "rigidfold" / "example_sweep.toml"


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def error_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(InputError) as info:
        read_sweep(write(tmp_path, text))
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(tmp_path / "sweep.toml") + ": ")
    return msg.split(": ", 1)[1]


# ---------------------------------------------------------------------------- expansion
def test_product_is_every_combination_in_file_order(tmp_path):
    s = read_sweep(write(tmp_path, """
        [sweep]
        surfaces = ["dome:n=2", "saddle:n=2"]
        [parameters]
        scale = [0.7, 0.8, 0.9]
        thickness = {start = "0.2mm", stop = "0.6mm", step = "0.2mm"}
        fold_limit = "170deg"
    """))
    assert s.mode == "product" and s.stages == STAGES
    assert len(s.runs) == 2 * 3 * 3
    expected = list(itertools.product(["dome:n=2", "saddle:n=2"], [0.7, 0.8, 0.9],
                                      [0.2, 0.4, 0.6]))
    got = [(r.source.text, r.params["scale"], r.params["thickness_mm"]) for r in s.runs]
    assert got == expected                   # 0.2 + 2 * 0.2 is 0.6 exactly, as written
    assert [r.index for r in s.runs] == list(range(18))
    assert all(r.params["fold_limit"] == math.radians(170) for r in s.runs)
    assert s.varying == ("scale", "thickness_mm")
    # every parameter present, defaults filled in
    assert all(set(r.params) == set(DEFAULTS) for r in s.runs)
    assert s.runs[0].params["material"] == DEFAULTS["material"]
    assert len({r.key for r in s.runs}) == 18 and len({r.folder for r in s.runs}) == 18


def test_ranges_with_num_and_units(tmp_path):
    s = read_sweep(write(tmp_path, """
        [sweep]
        surfaces = "dome:n=2"
        [parameters]
        fold_limit = {start = 150, stop = 170, num = 3}
        vertex_relief = {start = "0.1mm", stop = "0.3mm", step = "0.1mm"}
        max_iterations = {start = 100, stop = 300, step = 100}
    """))
    assert sorted({r.params["fold_limit"] for r in s.runs}) == [math.radians(d)
                                                                for d in (150, 160, 170)]
    assert sorted({r.params["vertex_relief_mm"] for r in s.runs}) == [0.1, 0.2, 0.3]
    assert sorted({r.params["max_iterations"] for r in s.runs}) == [100, 200, 300]
    assert len(s.runs) == 27


def test_explicit_rows_take_scalar_defaults(tmp_path):
    s = read_sweep(write(tmp_path, """
        [sweep]
        stages = ["fold", "design"]
        [parameters]
        thickness = "0.5mm"
        [[runs]]
        surface = "dome:n=2"
        scale = 0.7
        [[runs]]
        surface = "saddle:n=2"
        thickness = "1mm"
    """))
    assert s.mode == "rows" and s.stages == ("design", "fold")      # pipeline order
    a, b = s.runs
    assert (a.source.text, a.params["scale"], a.params["thickness_mm"]) == ("dome:n=2", 0.7, 0.5)
    assert (b.source.text, b.params["scale"], b.params["thickness_mm"]) == (
        "saddle:n=2", DEFAULTS["scale"], 1.0)
    assert s.varying == ("thickness_mm", "scale")


def test_shipped_example_sweep_has_about_eight_runs_of_bundled_surfaces():
    s = read_sweep(EXAMPLE)
    assert 6 <= len(s.runs) <= 10
    assert all(r.source.kind == "example" for r in s.runs)


# ---------------------------------------------------------------------------- keys
def test_keys_depend_on_normalised_parameters_not_spelling(tmp_path):
    a = read_sweep(write(tmp_path, """
        [sweep]
        surfaces = ["dome:n=2"]
        [parameters]
        thickness = "0.5mm"
        fold_limit = 170
        scale = 0.8
    """, "a.toml"))
    b = read_sweep(write(tmp_path, """
        [sweep]
        surfaces = ["dome:seed=0,n=2"]
        [parameters]
        fold_limit = "170deg"
        thickness = 0.5
    """, "b.toml"))
    # scale 0.8 is the default; 170 is degrees; the example spec is canonicalised
    assert a.runs[0].key == b.runs[0].key


def test_file_inputs_are_keyed_by_their_bytes(tmp_path):
    from rigidfold.examples import example

    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in example("dome:n=2").vertices)
    obj += "".join("f " + " ".join(str(i + 1) for i in f if i >= 0) + "\n"
                   for f in example("dome:n=2").faces)
    (tmp_path / "one.obj").write_text(obj)
    (tmp_path / "two.obj").write_text(obj)
    text = """
        [sweep]
        surfaces = ["one.obj", "two.obj"]
        [parameters]
        scale = 0.8
    """
    with pytest.raises(InputError, match="repeats run 0"):     # same bytes, same run
        read_sweep(write(tmp_path, text))
    (tmp_path / "two.obj").write_text(obj + "# edited\n")
    s = read_sweep(write(tmp_path, text))
    digest = hashlib.sha256((tmp_path / "one.obj").read_bytes()).hexdigest()
    assert s.runs[0].source.digest == digest
    assert s.runs[0].key == run_key(digest, s.runs[0].params, STAGES)
    assert s.runs[0].key != s.runs[1].key
    assert s.runs[0].folder.startswith("one-")


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("text, key", [
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nthikness = 0.5\n',
     "parameters.thikness: unknown parameter"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = []\n',
     "parameters.scale: empty list"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\n'
     'thickness = {start = "0.6mm", stop = "0.2mm", step = "0.1mm"}\n',
     "parameters.thickness: empty range"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = {start = 0.5, stop = 0.9, num = 0}\n',
     "parameters.scale: empty range"),
    ('[sweep]\n[parameters]\nscale = 0.8\n', "sweep.surfaces: missing"),
    ('[parameters]\nscale = 0.8\n', "sweep: missing the table [sweep]"),
    ('[sweep]\nsurfaces = []\n', "sweep.surfaces: empty list"),
    ('[sweep]\nsurfaces = ["dome:n=2", "bunny.obj"]\n', "sweep.surfaces[1]: 'bunny.obj' does not exist"),
    ('[sweep]\nsurfaces = ["domee"]\n', "sweep.surfaces[0]: 'domee' is neither a bundled example"),
    ('[sweep]\nsurfaces = ["dome:m=2"]\n', "sweep.surfaces[0]: example 'dome' has no parameter 'm'"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\nsurface = "x"\n', "sweep.surface: unknown key"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\nstages = ["design", "gcod"]\n',
     "sweep.stages[1]: unknown stage 'gcod'"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = [0.8, 1.2]\n',
     "parameters.scale[1]: must lie in (0, 1], got 1.2"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nthickness = "0.5 furlong"\n',
     "parameters.thickness: expected a length"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nmaterial = ["steel", "unobtainium"]\n',
     "parameters.material[1]: unknown 'unobtainium'"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nmachine = "laser-9000"\n',
     "parameters.machine: unknown machine 'laser-9000'"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nfold_limit = "190deg"\n',
     "parameters.fold_limit: must lie in (0, 180] degrees"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = {start = 0.5, stop = 0.9}\n',
     "parameters.scale: a range is {start, stop, step} or {start, stop, num}"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = {start = 0.5, stop = 0.9, stp = 0.1}\n',
     "parameters.scale.stp: unknown range key"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nmaterial = {start = 1, stop = 2, num = 2}\n',
     "parameters.material: a str parameter takes a value or a list, not a range"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = [0.8, 0.8]\n',
     "parameters.scale: a value is listed twice"),
    ('[sweep]\n[[runs]]\nsurface = "dome:n=2"\nscale = [0.7, 0.8]\n',
     "runs[0].scale: a row is one run"),
    ('[sweep]\n[[runs]]\nscale = 0.7\n', "runs[0].surface: each row needs exactly one"),
    ('[sweep]\n[[runs]]\nsurface = "dome:n=2"\nscael = 0.7\n', "runs[0].scael: unknown parameter"),
    ('[sweep]\n[parameters]\nscale = [0.7, 0.8]\n[[runs]]\nsurface = "dome:n=2"\n',
     "parameters.scale: with [[runs]] rows"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parametres]\nscale = 0.8\n', "parametres: unknown table"),
    ('[sweep]\nsurfaces = ["dome:n=2"\n', "malformed TOML"),
])
def test_malformed_sweep_files_name_the_key(tmp_path, text, key):
    assert error_of(tmp_path, text).startswith(key)


def test_panels_parameter_and_the_keys_of_earlier_sweeps(tmp_path):
    s = read_sweep(write(tmp_path, """
        [sweep]
        surfaces = ["square-tiling:n=2"]
        [parameters]
        panels = ["rigid", "triangulated"]
    """))
    assert [r.params["panels"] for r in s.runs] == ["rigid", "triangulated"]
    assert s.varying == ("panels",)
    # a rigid-panel run keeps the key it had before the parameter existed (a sweep
    # started then resumes from its finished runs); a triangulated one is another run
    rigid = {k: v for k, v in s.runs[0].params.items() if k != "panels"}
    assert run_key("ab", s.runs[0].params, STAGES) == run_key("ab", rigid, STAGES)
    assert run_key("ab", s.runs[1].params, STAGES) != run_key("ab", rigid, STAGES)
    assert error_of(tmp_path, '[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\n'
                    'panels = "bendy"\n').startswith("parameters.panels: ")


def test_every_parameter_has_a_default_and_a_checked_kind():
    assert {p.field for p in PARAMETERS.values()} == set(DEFAULTS)
    for p in PARAMETERS.values():
        if DEFAULTS[p.field] is not None:
            assert p.check(DEFAULTS[p.field]) is None, p.name


def test_missing_sweep_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_sweep(tmp_path / "nope.toml")
