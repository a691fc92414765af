"""The ``rigidfold gcode`` and ``rigidfold machines`` commands (the CLI's thin layer over
:mod:`rig.toolpath` and :mod:`rig.gcode`; no port is opened here, so no extra is needed)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rigidfold.atomic import write_text_atomic
from rigidfold.errors import InputError
from rigidfold.pattern import Pattern

from .gcode import estimate_time, gcode_program
from .profiles import load_profile, shipped_profiles
from .toolpath import build_job

__all__ = ["add_gcode_arguments", "cmd_gcode", "cmd_machines", "crease_pattern_from"]


def crease_pattern_from(path: str, *, scale_mm: float | None = None) -> Pattern:
    """The flat crease pattern of a FOLD file (its creasePattern frame, the flat top
    level, or the development of its folded form) or of an Origami Simulator SVG."""
    if str(path).lower().endswith(".svg"):
        from rigidfold.svg import read_svg

        return read_svg(path).pattern
    from rigidfold.export import crease_pattern_of
    from rigidfold.fold import frame_to_pattern, read_fold

    doc = read_fold(path)
    folded = frame_to_pattern(doc.frame(None), source=doc.source)
    cp, dev = crease_pattern_of(doc, folded, str(path))
    if dev is not None and not dev.success:
        raise InputError(f"its development is not valid ({dev.status.value}): "
                         f"{dev.message}", str(path))
    return cp


def add_gcode_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="IN.fold|IN.svg")
    p.add_argument("--machine", required=True, metavar="NAME|PROFILE.toml",
                   help="a shipped machine (see `rigidfold machines`) or a TOML profile")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gcode")
    p.add_argument("--scale-mm", type=float, default=None, metavar="MM",
                   help="millimetres per pattern unit, for unitless FOLD files")
    p.add_argument("-q", "--quiet", action="store_true")


def cmd_gcode(args: argparse.Namespace) -> int:
    """Write OUT.gcode and its sidecar OUT.json (line ranges -> creases)."""
    profile = load_profile(args.machine)
    cp = crease_pattern_from(args.input, scale_mm=args.scale_mm)
    job = build_job(cp, profile, scale_mm=args.scale_mm)
    program = gcode_program(job, profile)
    out = Path(args.output)
    if out.suffix.lower() != ".gcode":
        out = out.with_suffix(out.suffix + ".gcode") if out.suffix else out.with_suffix(".gcode")
    sidecar = program.sidecar()
    seconds = estimate_time(program.lines, profile)
    sidecar.update({"machine": profile.name, "source": str(args.input),
                    "travel_before_mm": job.travel_before_mm,
                    "travel_after_mm": job.travel_after_mm,
                    "estimated_seconds": seconds, "dropped_creases": job.dropped})
    write_text_atomic(out, "\n".join(program.lines) + "\n")
    write_text_atomic(out.with_suffix(".json"), json.dumps(sidecar, indent=1) + "\n")
    if not args.quiet:
        print(f"{out}: {len(program.lines)} lines, {len(job.paths)} paths on {profile.name}; "
              f"travel {job.travel_before_mm:.0f} -> {job.travel_after_mm:.0f} mm; "
              f"at least {seconds / 60:.1f} min")
    return 0


def cmd_machines(args: argparse.Namespace) -> int:
    for name in shipped_profiles():
        prof = load_profile(name)
        kind = "laser" if prof.laser else "scorer"
        ops = ", ".join(sorted(prof.ops))
        print(f"{name:<12} {kind:<6} bed {prof.bed_mm[0]:g} x {prof.bed_mm[1]:g} mm, "
              f"max feed {prof.max_feed_mm_min:g} mm/min, operations {ops}")
    return 0
