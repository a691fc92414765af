"""A seeded mutation fuzzer for the ``rigidfold`` command line (issue 13).

The contract it checks, for every command and every input kind (FOLD, SVG, OBJ/OFF/PLY/
STL, TOML machine profiles, G-code, job sidecars, odd option values):

- the exit code is 0, 2 or 3 (never 1: no traceback), within a time limit;
- on exit 2, stderr is exactly one line (of bounded length) and it names the input file
  or the option at fault;
- stderr never carries a Python warning or a traceback;
- after exit 2 the output directory holds nothing the run wrote (outputs appear together
  or not at all, no temporaries left);
- no file written holds a non-finite number (``nan``/``inf`` in G-code, JSON, SVG, OBJ);
- peak memory of the worker stays under the limit (RLIMIT_AS, and measured max RSS).

How it runs: :func:`make_cases` builds the cases from seed files (the shared corpus and
small files the commands themselves write) and a seeded ``random.Random``; :func:`run_cases`
runs them in worker subprocesses (this file run as a script) that call
``rigidfold.cli.main`` in-process, many cases per process, each with a wall-clock alarm,
under an address-space limit. A worker that dies takes the case it was running with it:
that case is reported as a crash and the rest of its batch goes on in a new worker.

Usage from a shell (``python tests/fuzzing.py run --n 2000 --seed 1``) prints the counts
by class; the test suite (tests/test_fuzz.py) runs a few hundred cheap cases, and a
``slow`` run more than 2,000.
"""

from __future__ import annotations

import base64
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MEMORY_LIMIT_BYTES = 1 << 30          # RLIMIT_AS of a worker: 1 GiB
MAX_ERROR_LINE = 400                  # characters of the one stderr line on exit 2


def shared_corpus() -> Path:
    env = os.environ.get("RIGIDFOLD_SHARED")
    base = Path(env) if env else ROOT.parent / "shared"
    vendored = ROOT / "tests" / "data" / "corpus"
    return vendored if vendored.is_dir() else base / "corpus"


# --------------------------------------------------------------------------- cases


@dataclass
class Case:
    """One run: ``argv`` with ``{in}`` (the inputs folder) and ``{out}`` (a fresh, empty
    output folder) placeholders; ``files`` the inputs (name -> base64 bytes)."""

    id: str
    kind: str                      # the mutation class, for the counts
    argv: list[str]
    files: dict[str, str] = field(default_factory=dict)
    timeout_s: float = 20.0
    setup: str = ""                # "out-is-file": {out}/x exists as a file, etc.


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _unb64(text: str) -> bytes:
    return base64.b64decode(text.encode("ascii"))


NUMBERS = ["nan", "NaN", "inf", "-inf", "Infinity", "1e309", "-1e309", "1e300", "-1e300",
           "1e-300", "0", "-0", "-1", "-7", "99999999999", "1e20", "3.5", "2147483648",
           "1e-12", "7e5"]
_NUM = re.compile(rb"(?<![A-Za-z_#])-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def mutate_numbers(data: bytes, rnd: random.Random, k: int | None = None) -> bytes:
    """Replace ``k`` (1-3) random numeric tokens by odd values (non-finite, huge, tiny,
    negative, out-of-range integers)."""
    spans = [m.span() for m in _NUM.finditer(data)]
    if not spans:
        return data
    k = k or rnd.choice((1, 1, 2, 3))
    out = bytearray(data)
    for a, b in sorted(rnd.sample(spans, min(k, len(spans))), reverse=True):
        out[a:b] = rnd.choice(NUMBERS).encode()
    return bytes(out)


def mutate_bytes(data: bytes, rnd: random.Random) -> bytes:
    """Generic byte-level mutations: flip, delete, duplicate, truncate, insert."""
    if not data:
        return b"\x00"
    op = rnd.choice(("flip", "delete", "duplicate", "truncate", "insert"))
    i = rnd.randrange(len(data))
    j = min(len(data), i + rnd.randint(1, 64))
    if op == "flip":
        b = bytearray(data)
        b[i] = rnd.randrange(256)
        return bytes(b)
    if op == "delete":
        return data[:i] + data[j:]
    if op == "duplicate":
        return data[:j] + data[i:j] * rnd.randint(1, 4) + data[j:]
    if op == "truncate":
        return data[:i]
    return data[:i] + rnd.choice((b"\xff\xfe", b"\x00", b"\xe9", b"<", b"{", b"]", b"\"",
                                  b"\n\n", b"-")) + data[i:]


def _json_paths(obj: Any, prefix=()) -> list[tuple]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _json_paths(v, prefix + (k,))
    elif isinstance(obj, list) and obj:
        for idx in {0, len(obj) - 1, len(obj) // 2}:
            out += _json_paths(obj[idx], prefix + (idx,))
    return out


def _get(obj, path):
    for p in path:
        obj = obj[p]
    return obj


def mutate_json(data: bytes, rnd: random.Random) -> bytes:
    """Structural JSON mutations: a value replaced by another type, a non-finite number,
    an out-of-range index, a huge list, deep nesting; a key removed."""
    try:
        doc = json.loads(data)
    except ValueError:
        return mutate_bytes(data, rnd)
    paths = [p for p in _json_paths(doc) if p]
    if not paths:
        return mutate_bytes(data, rnd)
    path = rnd.choice(paths)
    parent = _get(doc, path[:-1])
    key = path[-1]
    op = rnd.choice(("type", "number", "number", "index", "remove", "deep", "huge", "empty"))
    old = parent[key]
    if op == "type":
        parent[key] = rnd.choice((None, "x", True, {}, [], [[]], {"a": 1}, -1))
    elif op == "number":
        parent[key] = rnd.choice((float("nan"), float("inf"), -float("inf"), 1e300, -1e300,
                                  1e-300, -1, 10 ** 12, 2 ** 63))
    elif op == "index":
        parent[key] = ([10 ** 6 if isinstance(x, int) else x for x in old]
                       if isinstance(old, list) else 10 ** 6)
    elif op == "remove":
        if isinstance(parent, dict):
            del parent[key]
        else:
            parent.pop(key)
    elif op == "deep":
        deep: Any = 1
        for _ in range(rnd.choice((250, 600, 900))):
            deep = [deep]
        parent[key] = deep
    elif op == "huge":
        parent[key] = [old] * rnd.choice((1000, 20000))
    else:
        parent[key] = [] if isinstance(old, list) else ""
    return json.dumps(doc).encode()


def mutate_svg(data: bytes, rnd: random.Random) -> bytes:
    """SVG mutations: odd numbers, deep group nesting, lines drawn 10^4 times, an
    unknown encoding, a huge width, a degenerate transform, attribute garbage."""
    op = rnd.choice(("numbers", "numbers", "bytes", "nest", "duplicate", "encoding",
                     "width", "transform", "doctype", "tiny-gap"))
    text = data.decode("utf-8", "replace")
    if op == "numbers":
        return mutate_numbers(data, rnd)
    if op == "bytes":
        return mutate_bytes(data, rnd)
    if op == "nest":
        depth = rnd.choice((50, 600, 3000))
        i = text.find(">", text.find("<svg")) + 1
        j = text.rfind("</svg>")
        return (text[:i] + "<g>" * depth + text[i:j] + "</g>" * depth + text[j:]).encode()
    if op == "duplicate":
        lines = re.findall(r"<line[^>]*/>", text)
        if not lines:
            return mutate_numbers(data, rnd)
        j = text.rfind("</svg>")
        n = rnd.choice((2, 50, 10000))
        return (text[:j] + rnd.choice(lines) * n + text[j:]).encode()
    if op == "encoding":
        enc = rnd.choice(("klingon", "utf-16", "latin-1", "x-unknown-8"))
        body = re.sub(r"^<\?xml[^>]*\?>", "", text)
        return f'<?xml version="1.0" encoding="{enc}"?>{body}'.encode()
    if op == "width":
        return re.sub(r'width="[^"]*"', f'width="{rnd.choice(NUMBERS)}"', text, count=1).encode()
    if op == "transform":
        i = text.find("<line")
        if i < 0:
            return mutate_numbers(data, rnd)
        t = rnd.choice(("scale(1e300)", "scale(0)", "matrix(nan 0 0 1 0 0)", "rotate(inf)",
                        "scale(1e-300)", "translate(1e308)", "skewX(90)"))
        return (text[:i] + f'<g transform="{t}">' + text[i:].replace("</svg>", "</g></svg>",
                                                                     1)).encode()
    if op == "doctype":
        body = re.sub(r"^<\?xml[^>]*\?>", "", text)
        return ('<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa">'
                '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>' + body).encode()
    # a line moved a fraction of a millimetre (gaps as real drawings have them)
    def nudge(m):
        v = float(m.group(2)) + rnd.choice((-1, 1)) * rnd.uniform(0.01, 0.5)
        return f'{m.group(1)}="{v:.6g}"'
    return re.sub(r'\b(x1|y2)="(-?[\d.]+)"', nudge, text, count=rnd.randint(1, 3)).encode()


def mutate_mesh(data: bytes, rnd: random.Random, ext: str) -> bytes:
    if ext in ("stl", "ply") and rnd.random() < 0.5 and not data[:5].lower() == b"solid":
        return mutate_bytes(data, rnd)
    op = rnd.choice(("numbers", "numbers", "bytes", "face-index", "duplicate-faces",
                     "degenerate"))
    if op == "numbers":
        return mutate_numbers(data, rnd)
    if op == "bytes":
        return mutate_bytes(data, rnd)
    text = data.decode("latin-1")
    if ext == "obj":
        if op == "face-index":
            return text.replace("\nf ", f"\nf {rnd.choice((0, -999, 10 ** 6))} ", 1).encode()
        if op == "duplicate-faces":
            f = re.search(r"\nf [^\n]*", text)
            return (text + (f.group(0) if f else "") * rnd.choice((10, 20000))).encode()
        return (text + "\nv 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n").encode()
    return mutate_numbers(data, rnd)


TOML_MUTANTS = [
    ("dash = [4.0, 1.0]", "dash = [inf, inf]"),
    ("dash = [4.0, 1.0]", "dash = [0.001, 0.001]"),
    ("dash = [4.0, 1.0]", "dash = [1e-9, 1e-9]"),
    ("dash = [4.0, 1.0]", "dash = [-1, 2]"),
    ("dash = [4.0, 1.0]", "dash = [nan, 1]"),
    ("vertex_clearance_mm = 0.8", "vertex_clearance_mm = nan"),
    ("vertex_clearance_mm = 0.8", "vertex_clearance_mm = 1e300"),
    ("feed_mm_min = 1800.0", "feed_mm_min = inf"),
    ("feed_mm_min = 1800.0", "feed_mm_min = 0"),
    ("feed_mm_min = 1800.0", "feed_mm_min = -5"),
    ("bed_mm = [400.0, 400.0]", "bed_mm = [inf, 400.0]"),
    ("bed_mm = [400.0, 400.0]", "bed_mm = [0.0, 0.0]"),
    ("bed_mm = [400.0, 400.0]", "bed_mm = [5.0, 5.0]"),
    ("passes = 1", "passes = 1000000000"),
    ("passes = 1", "passes = -1"),
    ("power = 250", "power = nan"),
    ("power = 250", "power = 1e300"),
    ("max_feed = 6000.0", "max_feed = inf"),
    ("acceleration_mm_s2 = 500.0", "acceleration_mm_s2 = 0"),
    ("side = \"front\"", "side = 7"),
    ("[ops.M]", "[ops.M]\n[ops.M.x]"),
]


def mutate_toml(data: bytes, rnd: random.Random) -> bytes:
    text = data.decode()
    if rnd.random() < 0.7:
        old, new = rnd.choice(TOML_MUTANTS)
        if old in text:
            return text.replace(old, new, 1).encode()
    return rnd.choice((mutate_numbers, mutate_bytes))(data, rnd)


def mutate_gcode(data: bytes, rnd: random.Random) -> bytes:
    text = data.decode("ascii", "replace")
    lines = text.splitlines()
    op = rnd.choice(("numbers", "bytes", "empty-word", "long", "drop", "realtime"))
    if op == "numbers":
        return mutate_numbers(data, rnd)
    if op == "bytes":
        return mutate_bytes(data, rnd)
    i = rnd.randrange(len(lines))
    if op == "empty-word":
        lines[i] = rnd.choice(("G1 X", "G0 Y", "G1 F", "G1 X1e309", "G1 Xnan Y0", "S"))
    elif op == "long":
        lines[i] = "G1 X" + "1" * 100
    elif op == "drop":
        del lines[i:i + rnd.randint(1, 20)]
    else:
        lines[i] += rnd.choice(("!", "~", "?", "\x18"))
    return ("\n".join(lines) + "\n").encode("ascii", "replace")


def mutate_sidecar(data: bytes, rnd: random.Random) -> bytes:
    try:
        doc = json.loads(data)
    except ValueError:
        return mutate_bytes(data, rnd)
    op = rnd.choice(("json", "negative", "huge", "order", "header", "header-huge"))
    if op == "json" or not doc.get("paths"):
        return mutate_json(data, rnd)
    p = rnd.choice(doc["paths"])
    if op == "negative":
        p[rnd.choice(("first_line", "last_line"))] = -rnd.randint(1, 50)
    elif op == "huge":
        p[rnd.choice(("first_line", "last_line"))] = 10 ** rnd.choice((6, 12, 18))
    elif op == "order":
        p["first_line"], p["last_line"] = p["last_line"] + 5, p["first_line"]
    elif op == "header":
        doc["header_lines"] = rnd.choice((-3, 10 ** 6, 0))
    else:
        doc["header_lines"] = 10 ** rnd.choice((9, 12))
    return json.dumps(doc).encode()


# --------------------------------------------------------------------------- seeds


def build_seeds(folder: Path) -> dict[str, dict[str, bytes]]:
    """The seed inputs by kind: ``{"fold": {name: bytes}, "svg": ..., "obj": ...}``.

    FOLD and SVG come from the shared corpus (files of other tools) plus a tessellation
    written by rigidfold; meshes are a bundled example exported through trimesh; G-code
    and its sidecar are written by ``rigidfold gcode`` from a corpus drawing.
    """
    folder.mkdir(parents=True, exist_ok=True)
    corpus = shared_corpus()
    seeds: dict[str, dict[str, bytes]] = {k: {} for k in
                                           ("fold", "svg", "obj", "off", "ply", "stl",
                                            "toml", "gcode")}
    for p in sorted((corpus / "fold-spec").glob("*.fold")):
        seeds["fold"][p.name] = p.read_bytes()
    for p in sorted((corpus / "origamisimulator").glob("*.svg")):
        seeds["svg"][p.name] = p.read_bytes()
    from rigidfold.cli import main
    from contextlib import redirect_stdout
    import io

    tess = folder / "tri.fold"
    if not tess.exists():
        with redirect_stdout(io.StringIO()):
            main(["tessellate", "--example", "tri-tiling", "--scale", "0.8", "-o", str(tess),
                  "-q"])
    seeds["fold"]["tri.fold"] = tess.read_bytes()
    import trimesh

    from rigidfold.examples import example
    surface = example("dome:n=4")
    mesh = trimesh.Trimesh(surface.vertices if hasattr(surface, "vertices") else
                           surface.vertices_coords,
                           _triangles(surface), process=False)
    for ext in ("obj", "off", "ply", "stl"):
        seeds[ext][f"dome.{ext}"] = mesh.export(file_type=ext) if ext != "stl" else \
            mesh.export(file_type="stl_ascii")
        if isinstance(seeds[ext][f"dome.{ext}"], str):
            seeds[ext][f"dome.{ext}"] = seeds[ext][f"dome.{ext}"].encode()
    for p in sorted((ROOT / "rig" / "machines").glob("*.toml")):
        seeds["toml"][p.name] = p.read_bytes()
    job = folder / "job.gcode"
    if not job.exists():
        with redirect_stdout(io.StringIO()):
            main(["gcode", str(corpus / "origamisimulator" / "miura-ori.svg"), "--machine",
                  "laser-grbl", "-o", str(job), "-q"])
    seeds["gcode"]["job.gcode"] = job.read_bytes()
    seeds["gcode"]["job.json"] = job.with_suffix(".json").read_bytes()
    return seeds


def _triangles(surface) -> list[list[int]]:
    faces = surface.faces if hasattr(surface, "faces") else surface.faces_vertices
    tri = []
    for f in faces:
        f = list(f)
        tri += [[f[0], f[i], f[i + 1]] for i in range(1, len(f) - 1)]
    return tri


# commands per input kind: (label, argv template, cost) with {in} the input file
FOLD_COMMANDS = [
    ("info", ["info", "{in}", "--json", "{out}/info.json"], "fast"),
    ("info-plot", ["info", "{in}", "--json", "{out}/info.json", "--plot", "{out}/p.png"], "fast"),
    ("export", ["export", "{in}", "--dxf", "{out}/a.dxf", "--svg", "{out}/b.svg"], "fast"),
    ("export-mesh", ["export", "{in}", "--obj", "{out}/f.obj", "--stl", "{out}/f.stl"], "fast"),
    ("develop", ["develop", "{in}", "-o", "{out}/d.fold", "--json", "{out}/d.json"], "fast"),
    ("gcode", ["gcode", "{in}", "--machine", "laser-grbl", "-o", "{out}/x.gcode"], "fast"),
    ("fold", ["fold", "{in}", "-o", "{out}/f"], "slow"),
]
SVG_COMMANDS = [
    ("import", ["import", "{in}", "-o", "{out}/x.fold"], "fast"),
    ("gcode", ["gcode", "{in}", "--machine", "scorer", "-o", "{out}/x.gcode"], "fast"),
    ("fold", ["fold", "{in}", "-o", "{out}/f"], "slow"),
]
MESH_COMMANDS = [
    ("tessellate", ["tessellate", "{in}", "--scale", "0.8", "-o", "{out}/t.fold"], "fast"),
    ("design", ["design", "{in}", "--max-iterations", "3", "--max-seconds", "5", "-o",
                "{out}/d"], "slow"),
]
STREAM = ["stream", "{in}/job.gcode", "--port", "grblemu://?baud=1000000", "--check", "-q",
          "--connect-timeout", "2"]


def odd_option_cases(seeds: dict[str, dict[str, bytes]]) -> list[Case]:
    """Odd option values, each a fixed case (the inputs are corpus files)."""
    corpus = shared_corpus()
    svg = str(corpus / "origamisimulator" / "miura-ori.svg")
    box = str(corpus / "fold-spec" / "box.fold")
    cases = []
    table = [
        ["gcode", svg, "--machine", "laser-grbl", "--registration-mm", "inf", "--valley",
         "back", "-o", "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--registration-mm", "nan", "--valley",
         "back", "-o", "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--registration-mm", "1e300", "--valley",
         "back", "-o", "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--vertex-relief", "1e309", "-o",
         "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--vertex-relief", "nan", "-o",
         "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--vertex-relief", "1e5", "-o",
         "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--scale-mm", "inf", "-o", "{out}/x.gcode"],
        ["gcode", svg, "--machine", "laser-grbl", "--scale-mm", "1e6", "-o", "{out}/x.gcode"],
        ["gcode", box, "--machine", "laser-grbl", "--scale-mm", "1e6", "-o", "{out}/x.gcode"],
        ["gcode", box, "--machine", "laser-grbl", "--scale-mm", "-2", "-o", "{out}/x.gcode"],
        ["gcode", svg, "--machine", "nosuchmachine", "-o", "{out}/x.gcode"],
        ["import", svg, "--snap", "inf", "-o", "{out}/x.fold"],
        ["import", svg, "--snap", "0.5", "-o", "{out}/x.fold"],
        ["import", svg, "--unit-mm", "1e-300", "-o", "{out}/x.fold"],
        ["import", svg, "--unit-mm", "1e300", "-o", "{out}/x.fold"],
        ["export", box, "--scale-mm", "nan", "--dxf", "{out}/a.dxf"],
        ["export", box, "--scale-mm", "0", "--dxf", "{out}/a.dxf"],
        ["export", box, "--scale-mm", "1e300", "--pdf", "{out}/a.pdf"],
        ["export", box, "--dxf", "{out}/a.dxf", "--svg", "{out}/nodir/b.svg"],
        ["export", box, "--dxf", "{out}/a.dxf", "--svg", "{out}/" + "n" * 300 + ".svg"],
        ["export", box, "--dxf", "{out}/a.dxf", "--svg", ""],
        ["export", box, "--dxf", "{out}/a.dxf", "--pdf", "{out}/isfile/b.pdf"],
        ["info", box, "--json", "{out}/ok.json", "--plot", "{out}/nodir/p.png"],
        ["info", box, "--json", "{out}/ok.json", "--plot", "{out}/p.unknownext"],
        ["info", box, "--frame", "99"],
        ["info", box, "--frame", "-5"],
        ["develop", box, "--angle-tol", "nan", "-o", "{out}/d.fold"],
        ["develop", box, "--angle-tol", "-1", "-o", "{out}/d.fold"],
        ["tessellate", "--example", "dome:n=1", "-o", "{out}/t.fold"],
        ["tessellate", "--example", "dome:n=100000", "-o", "{out}/t.fold"],
        ["tessellate", "--example", "dome:n=nan", "-o", "{out}/t.fold"],
        ["tessellate", "--example", "dome", "--depth-factor", "1e308", "-o", "{out}/t.fold"],
        ["tessellate", "--example", "nosuch", "-o", "{out}/t.fold"],
        ["tessellate", "--example", "dome", "-o", "{out}/isfile/t.fold"],
        ["tessellate", "--example", "dome", "-o", "{out}"],
        ["design", "--example", "dome:n=4", "--max-iterations", "-1", "-o", "{out}/d"],
        ["design", "--example", "dome:n=4", "--max-seconds", "inf", "-o", "{out}/d"],
        ["design", "--example", "dome:n=4", "--fold-limit", "nan", "-o", "{out}/d"],
        ["design", "--example", "dome:n=4", "--fold-limit", "-1deg", "-o", "{out}/d"],
        ["design", "--example", "dome:n=4", "-o", "{out}/isfile"],
        ["design", "--example", "dome:n=4", "-o", "{out}/" + "d" * 300],
        ["design", "--example", "dome:n=4", "-o", ""],
        ["fold", box, "--to", "nan", "-o", "{out}/f"],
        ["fold", box, "--thickness", "inf", "-o", "{out}/f"],
        ["fold", box, "--thickness", "-1", "-o", "{out}/f"],
        ["fold", box, "-o", "{out}/isfile"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://?baud=0", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://?rx=inf", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://?rx=-5", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://?latency_ms=nan", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://?nosuch=1", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://", "--connect-timeout", "inf",
         "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://", "--poll-hz", "inf", "--check",
         "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://", "--poll-hz", "1e-300",
         "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://", "--baud", "-1", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "grblemu://", "--resume-from-path",
         "99999999999999", "--check", "-q"],
        ["stream", "{in}/job.gcode", "--port", "/dev/nonexistent-port", "-q"],
        ["simulate", box, "--duration=inf", "-o", "{out}/s"],
        ["simulate", box, "--thickness=1e-300mm", "-o", "{out}/s"],
        ["simulate", box, "--thickness=nan", "-o", "{out}/s"],
        ["simulate", box, "--thickness=1e300mm", "-o", "{out}/s"],
        ["simulate", box, "--thickness=0.5mm", "--vertex-relief", "inf", "-o", "{out}/s"],
    ]
    for k, argv in enumerate(table):
        setup = "out-is-file" if any("isfile" in a for a in argv) else ""
        files = ({n: _b64(seeds["gcode"][n]) for n in ("job.gcode", "job.json")}
                 if argv[0] == "stream" else {})
        cases.append(Case(f"option-{k}", f"option:{argv[0]}",
                          [a.replace("isfile", "x") if setup else a for a in argv],
                          files, timeout_s=60.0, setup=setup))
    return cases


def _svg_with(seed: bytes, body_edit) -> bytes:
    return body_edit(seed.decode("utf-8")).encode("utf-8")


def issue_cases(seeds: dict[str, dict[str, bytes]]) -> list[tuple[Case, int, str]]:
    """One fixed case per class of failure the issue lists, with the exit code and a
    fragment of the one stderr line expected: ``(case, rc, fragment)``."""
    svg = seeds["svg"]["miura-ori.svg"].decode("utf-8")
    square = seeds["svg"]["squareBase.svg"].decode("utf-8")
    line = re.findall(r"<line[^>]*/>", square)[0]
    sq_close = square.rfind("</svg>")
    close = svg.rfind("</svg>")
    i = svg.find(">", svg.find("<svg")) + 1
    fold = json.loads(seeds["fold"]["box.fold"])
    side = json.loads(seeds["gcode"]["job.json"])
    gcode = seeds["gcode"]["job.gcode"].decode("ascii").splitlines()
    toml = seeds["toml"]["laser-grbl.toml"].decode()
    obj = seeds["obj"]["dome.obj"].decode()

    def side_with(edit) -> dict[str, str]:
        d = json.loads(json.dumps(side))
        edit(d)
        return {"job.gcode": _b64(seeds["gcode"]["job.gcode"]),
                "job.json": _b64(json.dumps(d).encode())}

    def fold_with(edit) -> dict[str, str]:
        d = json.loads(json.dumps(fold))
        edit(d)
        return {"in.fold": _b64(json.dumps(d).encode())}

    deep_meta: Any = 1
    for _ in range(600):
        deep_meta = {"a": deep_meta}
    imp = ["import", "{in}/in.svg", "-o", "{out}/x.fold"]
    far = svg.replace("l-10-92 M400.719-37.358", "l-10-92 M47e5-37.358").encode()
    stream = ["stream", "{in}/job.gcode", "--port", "grblemu://?baud=1000000", "--check",
              "-q"]
    gc = ["gcode", "{in}/in.svg", "--machine", "laser-grbl", "-o", "{out}/x.gcode"]
    table: list[tuple[str, list[str], dict[str, bytes], int, str]] = [
        ("svg-deep-groups", imp, {"in.svg": (svg[:i] + "<g>" * 3000 + svg[i:close]
                                             + "</g>" * 3000 + svg[close:]).encode()},
         2, "RIGIDFOLD_MAX_DEPTH"),
        ("svg-unknown-encoding", imp, {"in.svg": ('<?xml version="1.0" encoding="klingon"?>'
                                                  + re.sub(r"^<\?xml[^>]*\?>", "", svg)
                                                  ).encode()}, 2, "encoding"),
        ("svg-width-1e309", imp, {"in.svg": re.sub(r'width="[^"]*"', 'width="1e309"', svg,
                                                   count=1).encode()}, 2, "width"),
        ("svg-10k-duplicates", imp, {"in.svg": (square[:sq_close] + line * 10000
                                                + square[sq_close:]).encode()}, 0, ""),
        ("svg-fold-through-gcode", gc, {"in.svg": (svg[:i] + "<g>" * 3000 + svg[i:close]
                                                   + "</g>" * 3000 + svg[close:]).encode()},
         2, "nested"),
        ("fold-meta-600-deep", ["info", "{in}/in.fold"],
         {"in.fold": json.dumps({**fold, "rigidfold:meta": deep_meta}).encode()}, 2,
         "nested deeper"),
        ("fold-index-out-of-range", ["info", "{in}/in.fold"],
         {"in.fold": _unb64(fold_with(lambda d: d["faces_vertices"][0].__setitem__(0, 10**6))
                            ["in.fold"])}, 2, "faces_vertices"),
        ("fold-nan-coordinate", ["export", "{in}/in.fold", "--dxf", "{out}/a.dxf"],
         {"in.fold": _unb64(fold_with(lambda d: d["vertices_coords"][0].__setitem__(
             0, float("nan")))["in.fold"])}, 2, "vertices_coords[0] is not finite"),
        ("fold-meta-infinity", ["info", "{in}/in.fold", "--json", "{out}/i.json"],
         {"in.fold": json.dumps({**fold, "rigidfold:meta": {"tuck": float("inf")}}).encode()},
         2, "rigidfold:meta.tuck is inf"),
        ("obj-100k-identical-faces", ["tessellate", "{in}/in.obj", "-o", "{out}/t.fold"],
         {"in.obj": (obj + "f 1 2 3\n" * 100000).encode()}, 2, ""),
        ("obj-degenerate-1e300", ["tessellate", "{in}/in.obj", "-o", "{out}/t.fold"],
         {"in.obj": re.sub(r"^v (\S+)", "v 1e300", obj, count=3, flags=re.M).encode()}, 2,
         "in.obj"),
        ("sidecar-negative-lines", stream,
         side_with(lambda d: d["paths"][3].__setitem__("first_line", -5)), 2, "job.json"),
        ("sidecar-huge-lines", stream + ["--resume-from-path", "2"],
         side_with(lambda d: d["paths"][1].__setitem__("first_line", 10 ** 15)), 2,
         "job.json"),
        ("sidecar-huge-header", stream, side_with(lambda d: d.__setitem__("header_lines",
                                                                           10 ** 12)),
         2, "header_lines"),
        ("sidecar-not-an-object", stream, side_with(lambda d: d.__setitem__("paths", 7)), 2,
         "job.json"),
        ("gcode-word-without-number", stream,
         {"job.gcode": ("\n".join(gcode[:5] + ["G1 X"] + gcode[6:]) + "\n").encode(),
          "job.json": seeds["gcode"]["job.json"]}, 2, "has no number"),
        ("profile-dash-inf", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                              "{in}/p.toml", "-o", "{out}/x.gcode"],
         {"p.toml": toml.replace("dash = [4.0, 1.0]", "dash = [inf, inf]").encode()}, 2,
         "dash"),
        ("profile-dash-tiny", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                               "{in}/p.toml", "-o", "{out}/x.gcode"],
         {"p.toml": toml.replace("dash = [4.0, 1.0]", "dash = [0.001, 0.001]").encode()}, 2,
         "dash"),
        ("profile-clearance-nan", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                                   "{in}/p.toml", "-o", "{out}/x.gcode"],
         {"p.toml": toml.replace("vertex_clearance_mm = 0.8",
                                 "vertex_clearance_mm = nan").encode()}, 2, "finite"),
        ("profile-feed-inf", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                              "{in}/p.toml", "-o", "{out}/x.gcode"],
         {"p.toml": toml.replace("feed_mm_min = 1800.0", "feed_mm_min = inf").encode()}, 2,
         "finite"),
        ("gcode-registration-inf", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                                    "laser-grbl", "--valley", "back", "--registration-mm",
                                    "inf", "-o", "{out}/x.gcode"], {}, 2, "--registration-mm"),
        ("gcode-vertex-relief-1e309", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                                       "laser-grbl", "--vertex-relief", "1e309", "-o",
                                       "{out}/x.gcode"], {}, 2, "--vertex-relief"),
        ("emulator-baud-0", ["stream", "{in}/job.gcode", "--port", "grblemu://?baud=0",
                             "--check", "-q"], side_with(lambda d: None), 2, "baud"),
        ("emulator-rx-inf", ["stream", "{in}/job.gcode", "--port", "grblemu://?rx=inf",
                             "--check", "-q"], side_with(lambda d: None), 2, "rx"),
        ("stream-connect-timeout-inf", stream + ["--connect-timeout", "inf"],
         side_with(lambda d: None), 2, "--connect-timeout"),
        ("stream-poll-hz-inf", stream + ["--poll-hz", "inf"], side_with(lambda d: None), 2,
         "--poll-hz"),
        ("simulate-duration-inf", ["simulate", shared_fold("box.fold"), "--thickness", "1mm",
                                   "--duration=inf", "-o", "{out}/s"], {}, 2, "--duration"),
        ("simulate-thickness-1e-300", ["simulate", shared_fold("box.fold"),
                                       "--thickness=1e-300mm", "-o", "{out}/s"], {}, 2,
         "--thickness"),
        ("export-two-outputs-one-bad", ["export", shared_fold("box.fold"), "--scale-mm",
                                        "10", "--dxf", "{out}/a.dxf", "--svg",
                                        "{out}/nodir/b.svg"], {}, 2, "nodir"),
        ("export-box-dxf-svg", ["export", shared_fold("box.fold"), "--dxf", "{out}/a.dxf",
                                "--svg", "{out}/b.svg"], {}, 2, "--scale-mm"),
        ("info-json-then-bad-plot", ["info", shared_fold("box.fold"), "--json",
                                     "{out}/ok.json", "--plot", "{out}/nodir/p.png"], {}, 2,
         "p.png"),
        ("design-output-is-a-file", ["design", "--example", "dome:n=4", "-o", "{out}/x"], {},
         2, "x"),
        ("design-output-name-too-long", ["design", "--example", "dome:n=4", "-o",
                                         "{out}/" + "d" * 300], {}, 2, "too long"),
        ("design-output-empty", ["design", "--example", "dome:n=4", "-o", ""], {}, 2,
         "empty"),
        ("fold-output-is-a-file", ["fold", shared_fold("box.fold"), "-o", "{out}/x"], {}, 2,
         "x"),
        # found by the slow run (seed 1, 2,097 cases) on main at 2295bd5:
        # one path point of miura-ori.svg moved to x = 4.7e6: the fixed snap (1e-4 of the
        # new diagonal) collapsed every line and _planar_graph raised IndexError; the snap
        # chosen from the drawing keeps the lines (the far piece is outside the border),
        # and a snap that does collapse every line is one line naming the file
        ("svg-one-point-far-away", imp, {"in.svg": far}, 0, ""),
        ("svg-snap-collapses-everything", imp + ["--snap", "0.01"], {"in.svg": far}, 2,
         "nothing is left"),
        # plunge_feed_mm_min = 1e-300 in a scorer profile: exit 0 with
        # "estimated_seconds": Infinity in the job's JSON
        ("profile-plunge-feed-1e-300", ["gcode", shared_svg("miura-ori.svg"), "--machine",
                                        "{in}/p.toml", "-o", "{out}/x.gcode"],
         {"p.toml": seeds["toml"]["scorer.toml"].decode().replace(
             "plunge_feed_mm_min = 300.0", "plunge_feed_mm_min = 1e-300").encode()}, 2,
         "plunge_feed_mm_min must be at least 1 mm/min"),
    ]
    out = []
    for name, argv, files, rc, fragment in table:
        setup = "out-is-file" if name.endswith("is-a-file") else ""
        out.append((Case(f"issue-{name}", f"issue:{name}", argv,
                         {k: _b64(v) if isinstance(v, bytes) else v for k, v in files.items()},
                         timeout_s=60.0, setup=setup), rc, fragment))
    return out


def shared_svg(name: str) -> str:
    return str(shared_corpus() / "origamisimulator" / name)


def shared_fold(name: str) -> str:
    return str(shared_corpus() / "fold-spec" / name)


def make_cases(n: int, seed: int, seeds: dict[str, dict[str, bytes]], *,
               fast_only: bool = True) -> list[Case]:
    """``n`` seeded mutated cases over every input kind and command (plus the fixed odd
    option cases when ``n`` allows); ``fast_only`` leaves out the commands whose single
    run takes seconds (fold, design)."""
    rnd = random.Random(seed)

    def pick(commands):
        """A fast command; with ``fast_only`` off, one of the slow ones (fold, design, a
        run of seconds each) in 6 % of the cases."""
        slow = [c for c in commands if c[2] == "slow"]
        if not fast_only and slow and rnd.random() < 0.06:
            return rnd.choice(slow)
        return rnd.choice([c for c in commands if c[2] == "fast"])

    kinds = ["fold", "fold", "fold", "svg", "svg", "svg", "mesh", "toml", "gcode", "sidecar"]
    cases: list[Case] = []
    k = 0
    while len(cases) < n:
        kind = kinds[k % len(kinds)]
        k += 1
        if kind == "fold":
            name, data = rnd.choice(sorted(seeds["fold"].items()))
            mut = rnd.choice((mutate_json, mutate_json, mutate_numbers, mutate_bytes))
            label, argv, _ = pick(FOLD_COMMANDS)
            files = {"in.fold": _b64(mut(data, rnd))}
            argv = [a.replace("{in}", "{in}/in.fold") for a in argv]
        elif kind == "svg":
            name, data = rnd.choice(sorted(seeds["svg"].items()))
            label, argv, _ = pick(SVG_COMMANDS)
            files = {"in.svg": _b64(mutate_svg(data, rnd))}
            argv = [a.replace("{in}", "{in}/in.svg") for a in argv]
            mut = mutate_svg
        elif kind == "mesh":
            ext = rnd.choice(("obj", "off", "ply", "stl"))
            name, data = next(iter(seeds[ext].items()))
            label, argv, _ = pick(MESH_COMMANDS)
            files = {f"in.{ext}": _b64(mutate_mesh(data, rnd, ext))}
            argv = [a.replace("{in}", f"{{in}}/in.{ext}") for a in argv]
            mut = mutate_mesh
        elif kind == "toml":
            name, data = rnd.choice(sorted(seeds["toml"].items()))
            svg = shared_corpus() / "origamisimulator" / rnd.choice(("miura-ori.svg",
                                                                     "simpleVertex.svg"))
            files = {"p.toml": _b64(mutate_toml(data, rnd))}
            label, argv = "gcode", ["gcode", str(svg), "--machine", "{in}/p.toml", "-o",
                                    "{out}/x.gcode"]
            mut = mutate_toml
        else:
            g, s = seeds["gcode"]["job.gcode"], seeds["gcode"]["job.json"]
            if kind == "gcode":
                g, mut = mutate_gcode(g, rnd), mutate_gcode
            else:
                s, mut = mutate_sidecar(s, rnd), mutate_sidecar
            files = {"job.gcode": _b64(g), "job.json": _b64(s)}
            label, argv = "stream", list(STREAM)
            if rnd.random() < 0.4:
                argv += ["--resume-from-path", str(rnd.randint(1, 6))]
            name = "job.gcode"
        cases.append(Case(f"{seed}-{len(cases)}", f"{kind}:{mut.__name__}:{label}", argv,
                          files, timeout_s=150.0 if label in ("fold", "design") else 30.0))
    return cases


# --------------------------------------------------------------------------- running


@dataclass
class Outcome:
    id: str
    kind: str
    argv: list[str]
    rc: int | None
    stderr: str
    seconds: float
    problems: list[str]
    left: list[str] = field(default_factory=list)


_NONFINITE = {
    ".gcode": re.compile(r"[A-Z](?:[-+]?nan|[-+]?inf)", re.I),
    ".json": re.compile(r"\bNaN\b|-?Infinity\b"),
    ".fold": re.compile(r"\bNaN\b|-?Infinity\b"),
    ".svg": re.compile(r"\b(?:nan|inf)\b", re.I),
    ".obj": re.compile(r"\b(?:nan|inf)\b", re.I),
    ".dxf": re.compile(r"^\s*-?(?:nan|inf)\s*$", re.I | re.M),
}


def _nonfinite_in(path: Path) -> bool:
    pattern = _NONFINITE.get(path.suffix.lower())
    if pattern is None:
        return False
    try:
        return bool(pattern.search(path.read_text(encoding="utf-8", errors="replace")))
    except OSError:
        return False


def judge(case: Case, rc: int | None, stderr: str, out: Path, before: set[str],
          seconds: float, timed_out: bool, in_dir: Path) -> Outcome:
    """The contract for one finished case; ``problems`` is empty when it held."""
    problems = []
    if timed_out or "CaseTimeout" in stderr:
        problems.append("hang")
    elif rc not in (0, 2, 3, 130):
        problems.append(f"exit {rc}")
    if "Traceback (most recent call last)" in stderr and "CaseTimeout" not in stderr:
        problems.append("traceback")
    if re.search(r"\b\w*Warning\b:", stderr):
        problems.append("warning on stderr")
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if rc == 2:
        if len(lines) != 1:
            problems.append(f"{len(lines)} stderr lines")
        elif len(lines[0]) > MAX_ERROR_LINE:
            problems.append(f"stderr line of {len(lines[0])} characters")
        if lines and (".tmp" in lines[0] and "/." in lines[0]):
            problems.append("message names a temporary file")
    now = {str(p.relative_to(out)) for p in out.rglob("*")} if out.is_dir() else set()
    left = sorted(now - before)
    if rc == 2 and left:
        problems.append("output left after exit 2")
    if any(".tmp" in Path(p).name for p in left):
        problems.append("temporary file left")
    for p in left:
        if (out / p).is_file() and _nonfinite_in(out / p):
            problems.append(f"non-finite number in {p}")
    return Outcome(case.id, case.kind, case.argv, rc, stderr[-2000:], seconds, problems, left)


class CaseTimeout(BaseException):
    """Raised by the alarm inside a case that ran past its time limit."""


def _worker(cases_file: Path, results_file: Path, work: Path) -> None:
    """Run cases in-process (this is the subprocess); one JSON line per finished case."""
    import contextlib
    import io
    import signal
    import warnings

    os.environ.setdefault("MPLBACKEND", "Agg")
    from rigidfold.cli import main

    def alarm(signum, frame):
        raise CaseTimeout()

    signal.signal(signal.SIGALRM, alarm)
    cases = [Case(**c) for c in json.loads(cases_file.read_text())]
    done = set()
    if results_file.exists():
        done = {json.loads(ln)["id"] for ln in results_file.read_text().splitlines() if ln}
    with open(results_file, "a") as res:
        for case in cases:
            if case.id in done:
                continue
            res.write(json.dumps({"id": case.id, "started": True}) + "\n")
            res.flush()
            base = work / case.id
            shutil.rmtree(base, ignore_errors=True)
            in_dir, out = base / "in", base / "out"
            in_dir.mkdir(parents=True)
            out.mkdir()
            for name, data in case.files.items():
                (in_dir / name).write_bytes(_unb64(data))
            if case.setup == "out-is-file":
                (out / "x").write_text("a file where a folder is expected\n")
            before = {str(p.relative_to(out)) for p in out.rglob("*")}
            argv = [a.replace("{in}", str(in_dir)).replace("{out}", str(out))
                    for a in case.argv]
            err, std = io.StringIO(), io.StringIO()
            t0 = time.monotonic()
            timed_out = False
            rc: int | None
            # warnings reach stderr as a user would see them (default filters, once each)
            with warnings.catch_warnings():
                warnings.resetwarnings()
                warnings.simplefilter("default")
                try:
                    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
                        signal.setitimer(signal.ITIMER_REAL, case.timeout_s)
                        try:
                            rc = main(argv)
                        finally:
                            signal.setitimer(signal.ITIMER_REAL, 0)
                except CaseTimeout:
                    rc, timed_out = None, True
                except SystemExit as exc:
                    rc = exc.code if isinstance(exc.code, int) else 1
                except BaseException:  # noqa: BLE001 - the fuzzer's whole point
                    import traceback

                    err.write(traceback.format_exc())
                    rc = 1
            outcome = judge(case, rc, err.getvalue(), out, before, time.monotonic() - t0,
                            timed_out, in_dir)
            res.write(json.dumps(asdict(outcome)) + "\n")
            res.flush()
            shutil.rmtree(base, ignore_errors=True)
    import resource

    res_max = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with open(results_file, "a") as fh:
        fh.write(json.dumps({"id": "__rss__", "maxrss_kb": res_max}) + "\n")


def _limit_memory() -> None:  # pragma: no cover - runs in the child
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def run_cases(cases: list[Case], work: Path, *, batch: int = 60,
              batch_timeout_s: float = 900.0) -> tuple[list[Outcome], int]:
    """Run ``cases`` in worker subprocesses; the outcomes and the workers' peak RSS (kB).

    A worker that dies (killed by the memory limit, a crash in C) or outlives
    ``batch_timeout_s`` marks the case it had started as a crash and the rest of the
    batch goes on in a new worker.
    """
    work.mkdir(parents=True, exist_ok=True)
    outcomes: list[Outcome] = []
    peak = 0
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", "MALLOC_ARENA_MAX": "2", "MPLBACKEND": "Agg",
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("CI", None)
    for start in range(0, len(cases), batch):
        chunk = cases[start:start + batch]
        cfile = work / f"cases-{start}.json"
        rfile = work / f"results-{start}.jsonl"
        cfile.write_text(json.dumps([asdict(c) for c in chunk]))
        rfile.unlink(missing_ok=True)
        by_id = {c.id: c for c in chunk}
        finished: dict[str, Outcome] = {}
        while True:
            try:
                proc = subprocess.run([sys.executable, str(Path(__file__).resolve()),
                                       "worker", str(cfile), str(rfile), str(work)],
                                      env=env, preexec_fn=_limit_memory, cwd=work,
                                      capture_output=True, text=True,
                                      timeout=batch_timeout_s)
                died = proc.returncode != 0
                tail = proc.stderr[-1500:]
            except subprocess.TimeoutExpired:
                died, tail = True, "worker timed out"
            started = None
            for ln in rfile.read_text().splitlines() if rfile.exists() else []:
                d = json.loads(ln)
                if d["id"] == "__rss__":
                    peak = max(peak, d["maxrss_kb"])
                elif d.get("started"):
                    started = d["id"]
                else:
                    finished[d["id"]] = Outcome(**d)
                    started = None
            if not died or started is None:
                if died and started is None and len(finished) < len(chunk):
                    # died before starting any case: report all as crashes
                    for c in chunk:
                        finished.setdefault(c.id, Outcome(c.id, c.kind, c.argv, None, tail,
                                                          0.0, ["worker died: " + tail]))
                break
            c = by_id[started]
            crash = Outcome(c.id, c.kind, c.argv, None, tail, 0.0,
                            ["crash/killed (memory limit or hang): " + tail[-300:]])
            finished[c.id] = crash
            with open(rfile, "a") as fh:
                fh.write(json.dumps(asdict(crash)) + "\n")
        outcomes += [finished[c.id] for c in chunk if c.id in finished]
        shutil.rmtree(work / "x", ignore_errors=True)
    return outcomes, peak


def summary(outcomes: list[Outcome], peak_kb: int) -> str:
    from collections import Counter

    bad = [o for o in outcomes if o.problems]
    rcs = Counter(o.rc for o in outcomes)
    probs = Counter(p.split(":")[0] for o in bad for p in o.problems)
    lines = [f"{len(outcomes)} cases: exit codes {dict(sorted(rcs.items(), key=str))}; "
             f"{len(bad)} broke the contract; worker peak RSS {peak_kb / 1024:.0f} MB"]
    for p, n in probs.most_common():
        lines.append(f"  {n:5d}  {p}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if argv[:1] == ["worker"]:
        _worker(Path(argv[1]), Path(argv[2]), Path(argv[3]))
        return 0
    import argparse

    p = argparse.ArgumentParser(description="fuzz the rigidfold CLI")
    p.add_argument("cmd", choices=["run"])
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--slow", action="store_true", help="include fold and design")
    p.add_argument("--options", action="store_true", help="include the odd-option table")
    p.add_argument("--work", default=str(ROOT.parent / "scratch-13" / "fuzz"))
    p.add_argument("--report", default=None, help="write failing cases as JSON here")
    p.add_argument("--dump", default=None, help="write every outcome as JSON here")
    a = p.parse_args(argv)
    work = Path(a.work)
    seeds = build_seeds(work / "seeds")
    cases = make_cases(a.n, a.seed, seeds, fast_only=not a.slow)
    if a.options:
        cases += odd_option_cases(seeds)
        cases += [c for c, _, _ in issue_cases(seeds)]
    t0 = time.monotonic()
    outcomes, peak = run_cases(cases, work / "run")
    print(summary(outcomes, peak))
    print(f"{time.monotonic() - t0:.0f} s")
    if a.dump:
        Path(a.dump).write_text(json.dumps([asdict(o) for o in outcomes], indent=1))
    if a.report:
        Path(a.report).write_text(json.dumps([asdict(o) for o in outcomes if o.problems],
                                             indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
