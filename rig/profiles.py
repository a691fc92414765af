"""Machine profiles: what tool operation each crease assignment gets (issue 6, item 1).

A profile is a TOML file with a ``[machine]`` table and one ``[ops.<letter>]`` table per
assignment that gets a tool path (``M``, ``V``, ``B``, ``C``; ``F``/``J``/``U`` never do).
Shipped profiles live in ``rig/machines/`` (:func:`shipped_profiles`); a user profile is
given by path (anything ending in ``.toml`` or containing a path separator).

``[machine]``
    ``laser`` (bool), ``bed_mm`` ([x, y] mm), ``max_feed`` (mm/min, the G0 rate used by
    the time estimate), ``acceleration_mm_s2``, ``junction_deviation_mm``; a scorer
    (``laser = false``) also needs ``safe_z_mm`` (travel height) and
    ``plunge_feed_mm_min``.
``[ops.X]``
    ``power`` (laser, S in 0..1000) or ``z_mm`` (scorer, depth, < 0 into the sheet),
    ``feed_mm_min``, ``passes`` (int >= 1), ``dash`` (``[on_mm, off_mm]`` or ``"none"``),
    ``vertex_clearance_mm`` (>= 0), ``side`` (``"front"`` or ``"back"``).
"""

from __future__ import annotations

import math

import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from rigidfold.errors import InputError

__all__ = ["Operation", "Profile", "load_profile", "shipped_profiles", "MACHINES_DIR",
           "TOOLED_LETTERS"]

MACHINES_DIR = Path(__file__).with_name("machines")
TOOLED_LETTERS = ("M", "V", "C", "B")
"""Assignments that can get a tool path; the others (F, J, U) never do."""

LASER_MAX_S = 1000.0


@dataclass(frozen=True)
class Operation:
    """The tool operation of one assignment letter.

    ``power`` is the laser S value (``None`` on a scorer); ``z_mm`` the scoring depth
    (``None`` on a laser). ``dash`` is ``(on_mm, off_mm)`` or ``None`` for a solid line.
    """

    letter: str
    feed_mm_min: float
    passes: int
    vertex_clearance_mm: float
    side: str
    dash: tuple[float, float] | None = None
    power: float | None = None
    z_mm: float | None = None


@dataclass(frozen=True)
class Profile:
    """A machine and its operations per assignment letter (read-only mapping)."""

    name: str
    laser: bool
    bed_mm: tuple[float, float]
    max_feed_mm_min: float
    acceleration_mm_s2: float
    junction_deviation_mm: float
    ops: Mapping[str, Operation]
    safe_z_mm: float | None = None
    plunge_feed_mm_min: float | None = None


MAX_FEED_MM_MIN = 100_000.0
"""Largest feed a profile may give (mm/min; the fastest hobby gantries reach ~50,000)."""
MAX_PASSES = 100
MIN_DASH_MM = 0.05
"""Shortest dash or gap of a perforated crease: below a laser spot, and a 0.001 mm dash
turns one 400 mm crease into 400,000 G-code lines."""


def shipped_profiles() -> list[str]:
    """Names of the profiles shipped in ``rig/machines/`` (sorted)."""
    return sorted(p.stem for p in MACHINES_DIR.glob("*.toml"))


def _get(table: Mapping[str, Any], key: str, where: str, kinds: tuple[type, ...],
         source: str) -> Any:
    if key not in table:
        raise InputError(f"{where} is missing the key {key!r}", source)
    v = table[key]
    if isinstance(v, bool) and bool not in kinds:
        raise InputError(f"{where}.{key} must be a number, got {v!r}", source)
    if not isinstance(v, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise InputError(f"{where}.{key} must be {names}, got {v!r}", source)
    _finite_values(v, f"{where}.{key}", source)
    return v


def _finite_values(v: Any, where: str, source: str) -> None:
    """Every number in ``v`` (a number or a list of them) finite and below 1e9 in size:
    no profile value of a real machine is larger, and a NaN or an infinity would reach
    the G-code as ``Xnan`` or ``Finf``."""
    for x in (v if isinstance(v, list) else [v]):
        if isinstance(x, (int, float)) and not isinstance(x, bool) and \
                not (math.isfinite(x) and abs(x) < 1e9):
            raise InputError(f"{where} must be a finite number below 1e9 in size, got {v!r}",
                             source)


def _at_most(v: float, hi: float, where: str, source: str, unit: str) -> float:
    if not v <= hi:
        raise InputError(f"{where} must be at most {hi:g} {unit}, got {v!r}", source)
    return v


def _positive(v: float, where: str, source: str) -> float:
    if not v > 0:
        raise InputError(f"{where} must be > 0, got {v!r}", source)
    return float(v)


MIN_FEED_MM_MIN = 1.0
"""The slowest feed a profile may give: GRBL's ``MINIMUM_FEED_RATE`` (1 mm/min, its
config.h); below it GRBL moves at that rate anyway, and the time estimate of a job
would overflow (a feed of 1e-300 mm/min: an infinite estimate)."""

MIN_ACCELERATION_MM_S2 = 0.01
"""The smallest acceleration a profile may give (the time estimate stays finite)."""


def _at_least(v: float, lo: float, where: str, source: str, unit: str) -> float:
    if not v >= lo:
        raise InputError(f"{where} must be at least {lo:g} {unit}, got {v!r}", source)
    return float(v)


def _feed(v: float, where: str, source: str) -> float:
    if not v >= MIN_FEED_MM_MIN:
        raise InputError(f"{where} must be at least {MIN_FEED_MM_MIN:g} mm/min (GRBL's "
                         f"slowest feed), got {v!r}", source)
    return float(v)


def _operation(letter: str, t: Mapping[str, Any], laser: bool, source: str) -> Operation:
    w = f"ops.{letter}"
    if not isinstance(t, Mapping):
        raise InputError(f"{w} must be a table, got {t!r}", source)
    num = (int, float)
    feed = _feed(_get(t, "feed_mm_min", w, num, source), f"{w}.feed_mm_min", source)
    _at_most(feed, MAX_FEED_MM_MIN, f"{w}.feed_mm_min", source, "mm/min")
    passes = _get(t, "passes", w, (int,), source)
    if not 1 <= passes <= MAX_PASSES:
        raise InputError(f"{w}.passes must be between 1 and {MAX_PASSES}, got {passes}",
                         source)
    clear = float(_get(t, "vertex_clearance_mm", w, num, source))
    if not 0 <= clear <= 100:
        raise InputError(f"{w}.vertex_clearance_mm must be between 0 and 100 mm, got "
                         f"{clear}", source)
    side = _get(t, "side", w, (str,), source)
    if side not in ("front", "back"):
        raise InputError(f"{w}.side must be 'front' or 'back', got {side!r}", source)
    dash_raw = _get(t, "dash", w, (str, list), source)
    dash: tuple[float, float] | None
    if isinstance(dash_raw, str):
        if dash_raw != "none":
            raise InputError(f"{w}.dash must be [on_mm, off_mm] or 'none', got {dash_raw!r}",
                             source)
        dash = None
    else:
        if (len(dash_raw) != 2 or not all(isinstance(x, num) and not isinstance(x, bool)
                                          for x in dash_raw)
                or not (MIN_DASH_MM <= dash_raw[0] <= 1e4 and
                        MIN_DASH_MM <= dash_raw[1] <= 1e4)):
            raise InputError(f"{w}.dash must be [on_mm, off_mm], each between "
                             f"{MIN_DASH_MM:g} and 10000 mm, got {dash_raw!r}", source)
        dash = (float(dash_raw[0]), float(dash_raw[1]))
    if laser:
        power = float(_get(t, "power", w, num, source))
        if not 0 < power <= LASER_MAX_S:
            raise InputError(f"{w}.power must be in (0, {LASER_MAX_S:g}], got {power}",
                             source)
        return Operation(letter, float(feed), passes, clear, side, dash, power=power)
    z = float(_get(t, "z_mm", w, num, source))
    if not z < 0:
        raise InputError(f"{w}.z_mm must be < 0 (into the sheet), got {z}", source)
    return Operation(letter, float(feed), passes, clear, side, dash, z_mm=z)


def load_profile(name_or_path: str | Path) -> Profile:
    """Load a machine profile by shipped name (``"laser-grbl"``) or by path to a TOML file.

    Raises
    ------
    InputError
        Unknown name (listing the shipped ones), a file that does not exist, malformed
        TOML, or a missing / wrong key (named as ``machine.bed_mm`` or ``ops.M.power``).

    >>> load_profile("laser-grbl").ops["V"].feed_mm_min
    1800.0
    """
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s or "\\" in s:
        path = Path(s)
        if not path.is_file():
            raise InputError(f"machine profile {s!r} does not exist")
    else:
        path = MACHINES_DIR / f"{s}.toml"
        if not path.is_file():
            raise InputError(f"unknown machine {s!r}; shipped machines: "
                             f"{', '.join(shipped_profiles())} (or give a path to a .toml)")
    source = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"malformed TOML: {exc}", source) from None
    m = data.get("machine")
    if not isinstance(m, Mapping):
        raise InputError("missing the table [machine]", source)
    laser = _get(m, "laser", "machine", (bool,), source)
    for key in ("max_feed", "plunge_feed_mm_min"):
        if isinstance(m.get(key), (int, float)) and not isinstance(m.get(key), bool):
            _at_most(_get(m, key, "machine", (int, float), source), MAX_FEED_MM_MIN,
                     f"machine.{key}", source, "mm/min")
    bed = _get(m, "bed_mm", "machine", (list,), source)
    if len(bed) != 2 or not all(isinstance(b, (int, float)) and not isinstance(b, bool)
                                and 0 < b <= 1e5 for b in bed):
        raise InputError(f"machine.bed_mm must be [x_mm, y_mm], each > 0 and at most "
                         f"100000 mm, got {bed!r}", source)
    num = (int, float)
    kw: dict[str, Any] = {}
    if not laser:
        kw["safe_z_mm"] = _positive(_get(m, "safe_z_mm", "machine", num, source),
                                    "machine.safe_z_mm", source)
        kw["plunge_feed_mm_min"] = _feed(
            _get(m, "plunge_feed_mm_min", "machine", num, source),
            "machine.plunge_feed_mm_min", source)
    ops_t = data.get("ops")
    if not isinstance(ops_t, Mapping):
        raise InputError("missing the tables [ops.M], [ops.V], ... ", source)
    unknown = sorted(set(ops_t) - set(TOOLED_LETTERS))
    if unknown:
        raise InputError(f"ops.{unknown[0]}: only {', '.join(TOOLED_LETTERS)} get a tool "
                         f"path (F, J, U never do)", source)
    ops = {k: _operation(k, ops_t[k], laser, source) for k in TOOLED_LETTERS if k in ops_t}
    return Profile(
        name=path.stem, laser=laser, bed_mm=(float(bed[0]), float(bed[1])),
        max_feed_mm_min=_feed(_get(m, "max_feed", "machine", num, source),
                              "machine.max_feed", source),
        acceleration_mm_s2=_at_least(
            _positive(_get(m, "acceleration_mm_s2", "machine", num, source),
                      "machine.acceleration_mm_s2", source),
            MIN_ACCELERATION_MM_S2, "machine.acceleration_mm_s2", source, "mm/s²"),
        junction_deviation_mm=_positive(
            _get(m, "junction_deviation_mm", "machine", num, source),
            "machine.junction_deviation_mm", source),
        ops=MappingProxyType(ops), **kw)
