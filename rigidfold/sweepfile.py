"""The sweep file format (``sweep.toml``): a strict reader, its expansion into runs, and
the run keys that make a sweep resumable.

A sweep names its inputs and, for each parameter of the pipeline's stages, one value, a
list or a range; :func:`read_sweep` checks all of it before anything runs and
:attr:`Sweep.runs` is the expansion — the full product of every list and range, or the
explicit rows of ``[[runs]]``.

The format
----------
::

    [sweep]
    title = "dome and saddle, scale x thickness"      # optional
    surfaces = ["dome:n=2", "saddle:n=2", "meshes/bump.obj"]
    crease_patterns = ["cp/miura.svg"]               # optional: FOLD / SVG files
    stages = ["design", "develop", "fold", "simulate", "gcode"]   # default: all five

    [parameters]                                      # every combination of these
    scale = [0.7, 0.8]
    thickness = {start = "0.2mm", stop = "0.6mm", step = "0.2mm"}
    fold_limit = "170deg"
    material = "steel"

    # instead of the product, explicit runs (single values of [parameters] are defaults):
    [[runs]]
    surface = "dome:n=2"
    scale = 0.8
    thickness = "0.5mm"

``surfaces`` are bundled examples (``rigidfold examples``: ``"dome"``,
``"dome:n=3,c=0.3"``) or mesh files (OBJ, OFF, PLY, STL, GLB); ``crease_patterns`` are
FOLD or Origami Simulator SVG files. Relative paths are relative to the sweep file.

Parameters (:data:`PARAMETERS`; lengths in mm, angles in degrees when given as a plain
number, or with a unit: ``"0.5mm"``, ``"170deg"``, ``"2.9rad"``): ``scale``,
``depth_factor``, ``digons``, ``tuck``, ``truncation``, ``twist``, ``fold_limit``,
``fit_weight``, ``fit``, ``max_iterations``, ``max_seconds``, ``thickness``, ``material``, ``vertex_relief``,
``sim_mode``, ``machine``, ``panels`` (``"rigid"`` or ``"triangulated"``). A value is a scalar, a non-empty list, or a range table
``{start, stop, step}`` (``stop`` included when it falls on the grid) or
``{start, stop, num}`` (``num`` points, both ends included).

Errors
------
Everything wrong is an :class:`~rigidfold.errors.InputError` attributed to the sweep
file whose message starts with the key: ``parameters.thikness: unknown parameter
(known: ...)``, ``parameters.thickness: empty range (start 0.6 > stop 0.2)``,
``sweep.surfaces[1]: 'bunny.obj' does not exist``, ``sweep.surfaces: missing ...``.

Run keys
--------
A run's key is the SHA-256 of a canonical JSON document of its input and its
*normalised* parameters: every parameter present (the defaults filled in), in canonical
units (mm, radians, floats as ``repr``), and the stages. The input enters as the SHA-256
of the file's bytes (so a renamed but identical file is the same run and an edited one is
not), or, for a bundled example, of its canonical spec with every parameter
(``dome:c=0.4,jitter=0.06,l=10.0,n=2,seed=...``); a machine profile given as a file
enters with its bytes' digest. Equal keys mean equal runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .errors import InputError

__all__ = ["PARAMETERS", "STAGES", "DEFAULTS", "Source", "Run", "Sweep", "read_sweep",
           "parse_sweep", "run_key"]

#: The pipeline's stages, in the order they run (``stages`` in ``[sweep]``).
STAGES = ("design", "develop", "fold", "simulate", "gcode")

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf")
CREASE_PATTERN_SUFFIXES = (".fold", ".svg")

# ============================================================================ values
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _with_unit(v: Any, units: Mapping[str, float], default: str) -> float | None:
    """A number (in ``default`` units) or a string ``"<number><unit>"``, as the internal
    unit (``units[u]`` converts); None if neither."""
    x = _number(v)
    if x is not None:
        return x * units[default]
    if isinstance(v, str):
        m = re.fullmatch(rf"\s*({_NUMBER})\s*([a-z°µ]*)\s*", v.lower())
        if m and (m.group(2) or default) in units:
            return float(m.group(1)) * units[m.group(2) or default]
    return None


_LENGTH = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "um": 1e-3, "µm": 1e-3}
_ANGLE = {"deg": math.pi / 180.0, "°": math.pi / 180.0, "rad": 1.0}


@dataclass(frozen=True)
class Parameter:
    """One parameter of a sweep.

    Attributes
    ----------
    name : str
        Its key in ``sweep.toml``.
    field : str
        The pipeline parameter it sets (``PipelineParams`` field; the results column).
    kind : str
        ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"length"`` (mm) or ``"angle"``
        (radians inside; plain numbers are degrees, as on the command line).
    check : callable
        ``check(value)`` on the converted value: a problem (``"must lie in (0, 1]"``) or
        None.
    """

    name: str
    field: str
    kind: str
    check: Callable[[Any], str | None] = lambda v: None

    def convert(self, v: Any) -> Any:
        """The value in internal units, or raise ValueError with what was expected."""
        if self.kind == "float":
            x = _number(v)
            if x is None or not math.isfinite(x):
                raise ValueError(f"expected a number, got {v!r}")
            return x
        if self.kind == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"expected an integer, got {v!r}")
            return int(v)
        if self.kind == "bool":
            if not isinstance(v, bool):
                raise ValueError(f"expected true or false, got {v!r}")
            return v
        if self.kind == "str":
            if not isinstance(v, str) or not v.strip():
                raise ValueError(f"expected a name, got {v!r}")
            return v.strip()
        units, default, example = ((_LENGTH, "mm", "0.5mm") if self.kind == "length"
                                   else (_ANGLE, "deg", "170deg"))
        x = _with_unit(v, units, default)
        if x is None or not math.isfinite(x):
            raise ValueError(f"expected a {self.kind} such as {example!r}, got {v!r}")
        return x

    @property
    def rangeable(self) -> bool:
        return self.kind in ("float", "int", "length", "angle")


def _in(lo: float, hi: float, *, lo_open: bool = False) -> Callable[[Any], str | None]:
    def check(v: float) -> str | None:
        ok = (lo < v if lo_open else lo <= v) and v <= hi
        return None if ok else f"must lie in {'(' if lo_open else '['}{lo:g}, {hi:g}], got {v:g}"
    return check


def _positive(v: float) -> str | None:
    return None if v > 0 else f"must be > 0, got {v:g}"


def _non_negative(v: float) -> str | None:
    return None if v >= 0 else f"must be >= 0, got {v:g}"


def _fold_limit(v: float) -> str | None:
    return (None if 0 < v <= math.pi + 1e-12
            else f"must lie in (0, 180] degrees, got {math.degrees(v):g} deg")


def _choice(options: Callable[[], Sequence[str]]) -> Callable[[Any], str | None]:
    def check(v: str) -> str | None:
        known = options()
        return None if v in known else f"unknown {v!r} (known: {', '.join(known)})"
    return check


def _tucks() -> Sequence[str]:
    from .tessellate import TUCKS

    return tuple(TUCKS)


def _materials() -> Sequence[str]:
    from sim.materials import MATERIALS                   # plain data, no mujoco import

    return tuple(MATERIALS)


def _machine(v: str) -> str | None:
    if v.endswith(".toml") or "/" in v:
        return None                                       # a file: checked where resolved
    from rig.profiles import shipped_profiles              # plain data, no pyserial import

    known = shipped_profiles()
    return None if v in known else (f"unknown machine {v!r} (shipped: {', '.join(known)}; "
                                    "or a path to a .toml)")


#: Every parameter a sweep may set, by its ``sweep.toml`` key.
PARAMETERS: Mapping[str, Parameter] = {p.name: p for p in (
    Parameter("tuck", "tuck", "str", _choice(_tucks)),
    Parameter("scale", "scale", "float", _in(0.0, 1.0, lo_open=True)),
    Parameter("truncation", "truncation", "float",
              lambda v: None if 0 <= v < 1 else f"must lie in [0, 1), got {v:g}"),
    Parameter("twist", "twist", "angle",
              lambda v: None if 0 <= v < math.pi / 2
              else f"must lie in [0, 90) degrees, got {math.degrees(v):g} deg"),
    Parameter("depth_factor", "depth_factor", "float", _positive),
    Parameter("digons", "digons", "bool"),
    Parameter("fold_limit", "fold_limit", "angle", _fold_limit),
    Parameter("fit_weight", "fit_weight", "float", _in(0.0, 1.0)),
    Parameter("fit", "fit", "bool"),
    Parameter("max_iterations", "max_iterations", "int",
              lambda v: None if v >= 1 else f"must be >= 1, got {v}"),
    Parameter("max_seconds", "max_seconds", "float", _positive),
    Parameter("thickness", "thickness_mm", "length", _positive),
    Parameter("material", "material", "str", _choice(_materials)),
    Parameter("vertex_relief", "vertex_relief_mm", "length", _non_negative),
    Parameter("sim_mode", "sim_mode", "str", _choice(lambda: ("kinematic", "dynamic"))),
    Parameter("machine", "machine", "str", _machine),
    Parameter("panels", "panels", "str", _choice(lambda: ("rigid", "triangulated"))),
)}

#: The value of every pipeline parameter a sweep does not set (``rigidfold pipeline``'s
#: defaults; ``thickness_mm`` None: no simulation unless a thickness is given).
DEFAULTS: Mapping[str, Any] = {
    "tuck": "star", "truncation": 0.0, "twist": 0.0, "scale": 0.8, "depth_factor": 1.0,
    "digons": False,
    "fold_limit": math.pi, "fit_weight": 0.5, "fit": True, "max_iterations": 300,
    "max_seconds": 600.0, "thickness_mm": None, "material": "steel",
    "vertex_relief_mm": 0.0, "sim_mode": "kinematic", "machine": "laser-grbl",
    "panels": "rigid",
}


# ============================================================================ the types
@dataclass(frozen=True)
class Source:
    """One input of a sweep.

    Attributes
    ----------
    text : str
        As written in the sweep file (``"dome:n=2"``, ``"meshes/bump.obj"``).
    kind : str
        ``"example"`` (a bundled surface), ``"surface"`` (a mesh file) or
        ``"crease pattern"`` (a FOLD or SVG file).
    path : Path or None
        The resolved file (None for an example).
    spec : str
        For an example, its canonical spec with every parameter; else the file name.
    digest : str
        SHA-256 (hex) of the file's bytes, or of the example's canonical spec.
    """

    text: str
    kind: str
    path: Path | None
    spec: str
    digest: str

    @property
    def name(self) -> str:
        """A short name for folders and tables: the example spec or the file's stem."""
        return self.text if self.path is None else self.path.stem

    def read_bytes(self) -> bytes | None:
        return None if self.path is None else self.path.read_bytes()


@dataclass(frozen=True)
class Run:
    """One run of a sweep: an input and a complete set of normalised parameters.

    Attributes
    ----------
    index : int
        Position in the expansion (0-based).
    source : Source
    params : dict
        Every pipeline parameter (:data:`DEFAULTS` filled in), in internal units.
    stages : tuple of str
    machine_file : Path or None
        The machine profile when ``params["machine"]`` names a file (resolved).
    key : str
        :func:`run_key` of the above (64 hex digits).
    """

    index: int
    source: Source
    params: dict[str, Any]
    stages: tuple[str, ...]
    machine_file: Path | None
    key: str

    @property
    def folder(self) -> str:
        """The run's folder under ``runs/``: the input's name and 16 digits of the key."""
        slug = re.sub(r"[^A-Za-z0-9._=-]+", "_", self.source.name).strip("_") or "run"
        return f"{slug[:48]}-{self.key[:16]}"


@dataclass(frozen=True)
class Sweep:
    """A parsed, checked sweep file.

    Attributes
    ----------
    path : Path
        The sweep file.
    title : str
    stages : tuple of str
    mode : str
        ``"product"`` or ``"rows"``.
    varying : tuple of str
        Parameter fields that take more than one value across the runs, in file order
        (what the summary plots against).
    runs : tuple of Run
    """

    path: Path
    title: str
    stages: tuple[str, ...]
    mode: str
    varying: tuple[str, ...]
    runs: tuple[Run, ...] = field(repr=False)


# ============================================================================ keys
def _canonical(v: Any) -> Any:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return [_canonical(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _canonical(x) for k, x in v.items()}
    return v


_UNSET = object()
#: parameters added after the first sweeps, at the value those sweeps' runs had
_LATER_DEFAULTS: Mapping[str, Any] = {"panels": "rigid"}


def run_key(source_digest: str, params: Mapping[str, Any], stages: Sequence[str],
            machine_digest: str | None = None) -> str:
    """SHA-256 (hex) of the canonical JSON of a run's input digest, parameters and stages.

    >>> a = run_key("ab", {"scale": 0.8, "tuck": "star"}, ["design"])
    >>> a == run_key("ab", {"tuck": "star", "scale": 0.8}, ("design",))   # order-free
    True
    >>> a == run_key("ab", {"scale": 0.8000000001, "tuck": "star"}, ["design"])
    False
    """
    # parameters added after sweeps were first run count only away from the value every
    # earlier run had, so that a sweep started before them resumes from its finished runs
    params = {k: v for k, v in params.items() if _LATER_DEFAULTS.get(k, _UNSET) != v}
    doc = {"input": source_digest, "params": _canonical(dict(sorted(params.items()))),
           "stages": list(stages), "machine_file": machine_digest}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


# ============================================================================ parsing
def read_sweep(path: str | Path) -> Sweep:
    """Read, check and expand a sweep file.

    Raises
    ------
    InputError
        Attributed to the file, the message starting with the offending key; nothing is
        run or written before every run has been checked.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise InputError("no such file", str(p)) from None
    except IsADirectoryError:
        raise InputError("is a directory", str(p)) from None
    except UnicodeDecodeError as err:
        raise InputError(f"not UTF-8 text ({err.reason} at byte {err.start})", str(p)) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"malformed TOML: {err}", str(p)) from None
    try:
        return parse_sweep(doc, base=p.resolve().parent, path=p)
    except InputError as err:
        raise err.at(str(p)) from None


_TOP_KEYS = ("sweep", "parameters", "runs")
_SWEEP_KEYS = ("title", "surfaces", "crease_patterns", "stages")
_RANGE_KEYS = ("start", "stop", "step", "num")


def parse_sweep(doc: Mapping[str, Any], *, base: Path, path: Path | None = None) -> Sweep:
    """Check and expand a sweep document (the parsed TOML); paths relative to ``base``."""
    _no_unknown(doc, _TOP_KEYS, "", "table")
    head = doc.get("sweep")
    if not isinstance(head, Mapping):
        raise InputError("sweep: missing the table [sweep] (with surfaces = [...])")
    _no_unknown(head, _SWEEP_KEYS, "sweep.", "key")
    title = head.get("title", "")
    if not isinstance(title, str):
        raise InputError(f"sweep.title: expected a string, got {title!r}")
    stages = _stages(head)
    rows = doc.get("runs")
    table = doc.get("parameters", {})
    if not isinstance(table, Mapping):
        raise InputError("parameters: expected a table [parameters]")
    cache: dict[tuple[str, str], Source] = {}

    def source(text: Any, key: str, kind: str) -> Source:
        if not isinstance(text, str) or not text.strip():
            raise InputError(f"{key}: expected a bundled example name or a file path, "
                             f"got {text!r}")
        if (text, kind) not in cache:
            cache[text, kind] = _source(text.strip(), key, kind, base)
        return cache[text, kind]

    values: dict[str, list[Any]] = {}
    for name, raw in table.items():
        values[name] = _values(name, raw, f"parameters.{name}")
    machine_files: dict[str, tuple[Path, str]] = {}

    def machine_file(params: Mapping[str, Any], key: str) -> tuple[Path | None, str | None]:
        m = params["machine"]
        if m is None or not (m.endswith(".toml") or "/" in m):
            return None, None
        if m not in machine_files:
            f = (base / m).resolve()
            if not f.is_file():
                raise InputError(f"{key}: machine profile {m!r} does not exist")
            machine_files[m] = (f, hashlib.sha256(f.read_bytes()).hexdigest())
        return machine_files[m]

    runs: list[Run] = []
    if rows is None:
        sources = _source_list(head, source)
        names = list(values)
        fields = [PARAMETERS[n].field for n in names]
        for src in sources:
            for combo in itertools.product(*(values[n] for n in names)):
                params = {**DEFAULTS, **dict(zip(fields, combo))}
                mf, md = machine_file(params, "parameters.machine")
                runs.append(Run(len(runs), src, params, stages, mf,
                                run_key(src.digest, params, stages, md)))
        mode = "product"
    else:
        if "surfaces" in head or "crease_patterns" in head:
            raise InputError("sweep.surfaces: give the inputs either in [sweep] (a product) "
                             "or in each [[runs]] row, not both")
        if not isinstance(rows, list) or not rows:
            raise InputError("runs: expected one or more [[runs]] tables")
        for name, vals in values.items():
            if len(vals) != 1:
                raise InputError(f"parameters.{name}: with [[runs]] rows, [parameters] "
                                 "holds single defaults, not lists or ranges")
        defaults = {PARAMETERS[n].field: v[0] for n, v in values.items()}
        for i, row in enumerate(rows):
            key = f"runs[{i}]"
            if not isinstance(row, Mapping):
                raise InputError(f"{key}: expected a table")
            given = [k for k in ("surface", "crease_pattern") if k in row]
            if len(given) != 1:
                raise InputError(f"{key}.surface: each row needs exactly one of surface = "
                                 "... or crease_pattern = ...")
            kind = "surface" if given[0] == "surface" else "crease pattern"
            src = source(row[given[0]], f"{key}.{given[0]}", kind)
            params = {**DEFAULTS, **defaults}
            for name, raw in row.items():
                if name in given:
                    continue
                if isinstance(raw, (list, Mapping)):
                    raise InputError(f"{key}.{name}: a row is one run: give a single value")
                params[_parameter(name, f"{key}.{name}").field] = _values(
                    name, raw, f"{key}.{name}")[0]
            mf, md = machine_file(params, f"{key}.machine")
            runs.append(Run(len(runs), src, params, stages, mf,
                            run_key(src.digest, params, stages, md)))
        mode = "rows"
    seen: dict[str, int] = {}
    for r in runs:
        if r.key in seen:
            raise InputError(f"runs: run {r.index} repeats run {seen[r.key]} (same input and "
                             "parameters)")
        seen[r.key] = r.index
    varying = tuple(f for f in _field_order(values, rows)
                    if len({_canonical(r.params[f]) for r in runs}) > 1)
    return Sweep(Path(path) if path is not None else base / "sweep.toml", title, stages,
                 mode, varying, tuple(runs))


def _field_order(values: Mapping[str, Any], rows: Any) -> list[str]:
    order = [PARAMETERS[n].field for n in values]
    for row in rows or []:
        for n in row:
            if n in PARAMETERS and PARAMETERS[n].field not in order:
                order.append(PARAMETERS[n].field)
    return order


def _no_unknown(table: Mapping[str, Any], known: Sequence[str], prefix: str,
                what: str) -> None:
    for k in table:
        if k not in known:
            raise InputError(f"{prefix}{k}: unknown {what} (known: {', '.join(known)})")


def _stages(head: Mapping[str, Any]) -> tuple[str, ...]:
    raw = head.get("stages", list(STAGES))
    if not isinstance(raw, list) or not raw:
        raise InputError(f"sweep.stages: expected a non-empty list of stages "
                         f"({', '.join(STAGES)}), got {raw!r}")
    for i, s in enumerate(raw):
        if s not in STAGES:
            raise InputError(f"sweep.stages[{i}]: unknown stage {s!r} "
                             f"(known: {', '.join(STAGES)})")
    if len(set(raw)) != len(raw):
        raise InputError("sweep.stages: a stage is listed twice")
    return tuple(s for s in STAGES if s in raw)


def _source_list(head: Mapping[str, Any], source: Callable[[Any, str, str], Source]
                 ) -> list[Source]:
    out: list[Source] = []
    for key, kind in (("surfaces", "surface"), ("crease_patterns", "crease pattern")):
        raw = head.get(key, [])
        if isinstance(raw, str):
            raw = [raw]
        if not isinstance(raw, list):
            raise InputError(f"sweep.{key}: expected a list, got {raw!r}")
        if key in head and not raw:
            raise InputError(f"sweep.{key}: empty list")
        out += [source(t, f"sweep.{key}[{i}]", kind) for i, t in enumerate(raw)]
    if not out:
        raise InputError("sweep.surfaces: missing: name at least one surface (a bundled "
                         "example such as \"dome:n=2\" or a mesh file) or crease_patterns")
    return out


def _source(text: str, key: str, kind: str, base: Path) -> Source:
    from .examples import EXAMPLES, example

    name = text.partition(":")[0].strip()
    is_file_like = Path(text).suffix.lower() in MESH_SUFFIXES + CREASE_PATTERN_SUFFIXES \
        or "/" in text or "\\" in text
    if kind == "surface" and name in EXAMPLES and not is_file_like:
        try:
            s = example(text)
        except InputError as err:
            raise InputError(f"{key}: {err.message}") from None
        params = s.meta.get("params", {})
        spec = name + ":" + ",".join(f"{k}={params[k]!r}" for k in sorted(params))
        return Source(text, "example", None, spec, hashlib.sha256(spec.encode()).hexdigest())
    path = (base / text).resolve()
    suffixes = MESH_SUFFIXES if kind == "surface" else CREASE_PATTERN_SUFFIXES
    if not path.is_file():
        hint = (f"is neither a bundled example ({', '.join(EXAMPLES)}) nor an existing file"
                if kind == "surface" and not is_file_like else "does not exist")
        raise InputError(f"{key}: {text!r} {hint}")
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{key}: {text!r} is not a {kind} file (expected "
                         f"{', '.join(suffixes)})")
    data = path.read_bytes()
    return Source(text, kind, path, path.name, hashlib.sha256(data).hexdigest())


def _parameter(name: str, key: str) -> Parameter:
    if name not in PARAMETERS:
        raise InputError(f"{key}: unknown parameter (known: {', '.join(PARAMETERS)})")
    return PARAMETERS[name]


def _values(name: str, raw: Any, key: str) -> list[Any]:
    """The converted, checked values of one parameter: a scalar, a list or a range."""
    p = _parameter(name, key)
    if isinstance(raw, list):
        if not raw:
            raise InputError(f"{key}: empty list")
        items = [(f"{key}[{i}]", v) for i, v in enumerate(raw)]
    elif isinstance(raw, Mapping):
        items = [(key, v) for v in _range(p, raw, key)]
    else:
        items = [(key, raw)]
    out = []
    for k, v in items:
        try:
            x = p.convert(v) if not isinstance(v, _Converted) else v.value
        except ValueError as err:
            raise InputError(f"{k}: {err}") from None
        problem = p.check(x)
        if problem:
            raise InputError(f"{k}: {problem}")
        out.append(x)
    if len({_canonical(x) for x in out}) != len(out):
        raise InputError(f"{key}: a value is listed twice")
    return out


@dataclass(frozen=True)
class _Converted:
    value: Any


def _range(p: Parameter, raw: Mapping[str, Any], key: str) -> list[_Converted]:
    if not p.rangeable:
        raise InputError(f"{key}: a {p.kind} parameter takes a value or a list, not a range")
    _no_unknown(raw, _RANGE_KEYS, f"{key}.", "range key")
    if "start" not in raw or "stop" not in raw or ("step" in raw) == ("num" in raw):
        raise InputError(f"{key}: a range is {{start, stop, step}} or {{start, stop, num}}")

    def conv(k: str) -> float:
        try:
            return float(p.convert(raw[k]))
        except ValueError as err:
            raise InputError(f"{key}.{k}: {err}") from None

    start, stop = conv("start"), conv("stop")
    if "num" in raw:
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 0:
            raise InputError(f"{key}.num: expected an integer >= 0, got {num!r}")
        if num == 0:
            raise InputError(f"{key}: empty range (num = 0)")
        if num == 1 and start != stop:
            raise InputError(f"{key}.num: 1 point cannot span start != stop")
        vals = [start + (stop - start) * i / max(num - 1, 1) for i in range(num)]
    else:
        step = conv("step")
        if not step > 0:
            raise InputError(f"{key}.step: must be > 0, got {raw['step']!r}")
        if stop < start:
            raise InputError(f"{key}: empty range (start {raw['start']!r} > stop "
                             f"{raw['stop']!r})")
        n = int(math.floor((stop - start) / step * (1 + 1e-9) + 1e-9)) + 1
        if n > 100_000:
            raise InputError(f"{key}: {n} values; more than 100000 in one range")
        vals = [start + i * step for i in range(n)]
    if p.kind == "int":
        if any(v != round(v) for v in vals):
            raise InputError(f"{key}: an integer parameter's range must hit integers")
        return [_Converted(int(round(v))) for v in vals]
    # 12 significant digits in the unit a user reads (mm, degrees): 0.1 + 2 * 0.1 is
    # 0.3 and 150 + 10 deg is math.radians(160), as written
    if p.kind == "angle":
        return [_Converted(math.radians(float(f"{math.degrees(v):.12g}"))) for v in vals]
    return [_Converted(float(f"{v:.12g}")) for v in vals]
