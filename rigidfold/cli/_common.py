"""What every command of the ``rigidfold`` command line shares: the parser class, the
argument types, lazy command imports and the mapping of errors to exit codes.

Exit codes (DESIGN.md): 0 done; 2 bad input or usage — one line on stderr naming the
file and the problem, no traceback, no output file; 3 the run finished but the result is
not valid (outputs are still written and say so).
"""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from pathlib import Path
from typing import Callable

from ..errors import InputError, MachineError

EXIT_OK, EXIT_INPUT, EXIT_INVALID = 0, 2, 3


class _Parser(argparse.ArgumentParser):
    """argparse with examples kept verbatim and usage errors as one line (exit 2)."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _examples(text: str) -> str:
    return "examples:\n" + textwrap.indent(textwrap.dedent(text).strip("\n"), "  ")


def _lazy(module: str, name: str) -> Callable[[argparse.Namespace], int]:
    """A subcommand whose implementation lives in ``module`` and is imported only when the
    command runs (so ``rigidfold --help`` stays fast and optional parts stay optional)."""

    def run(args: argparse.Namespace) -> int:
        import importlib

        return getattr(importlib.import_module(module), name)(args)

    return run


def _print(args: argparse.Namespace, text: str) -> None:
    if not getattr(args, "quiet", False):
        print(text)


def _write_text_atomic(path: str | Path, text: str) -> None:
    from ..atomic import write_text_atomic

    write_text_atomic(path, text)


def check_outputs(args: argparse.Namespace, *names: str) -> None:
    """Every output file the options ``names`` give can be written (its folder exists, it
    is not a folder, its name is not too long): checked before any work, so that the
    error names the output rather than a temporary file after minutes of computing."""
    from ..atomic import check_output_path

    for name in names:
        value = getattr(args, name, None)
        if value is not None:
            check_output_path(value)


# ---------------------------------------------------------------------- argument types
def _positive_scale(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 < v <= 1.0):
        raise argparse.ArgumentTypeError(f"scale must satisfy 0 < s <= 1, got {text}")
    return v


def _angle(text: str) -> float:
    """An angle: ``170deg``, ``170°``, ``2.9rad`` or a plain number of degrees -> radians."""
    t = text.strip().lower()
    try:
        if t.endswith("rad"):
            return float(t[:-3])
        for suffix in ("deg", "°"):
            if t.endswith(suffix):
                return math.radians(float(t[: -len(suffix)]))
        return math.radians(float(t))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an angle: {text!r} (e.g. 170deg)") from None


def _regularize_tol(text: str) -> float | bool:
    """``--regularize-tol``: a length in the drawing's unit (mm), ``inf``, or ``off``."""
    if text.strip().lower() in ("off", "no", "none"):
        return False
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a length in mm, inf or off, got "
                                         f"{text!r}") from None
    if not v > 0.0:          # false for nan too
        raise argparse.ArgumentTypeError(f"must be > 0 (or off), got {text}")
    return v


def add_panels_argument(p: argparse.ArgumentParser, where: str) -> None:
    """``--panels rigid|triangulated`` (:func:`rigidfold.bending.crease_joins`); ``where``
    says where the creased joins go in this command."""
    p.add_argument("--panels", choices=("rigid", "triangulated"), default="rigid",
                   help="rigid: every panel (faces joined by J/F edges) stays exactly "
                        "rigid; triangulated: where rigid panels do not fold it, the J "
                        "edges a trial motion with them free bends become "
                        f"mountain/valley creases {where}, as Tachi's model of the "
                        "tessellations assumes (default: rigid)")


def add_scale_mm_argument(p: argparse.ArgumentParser, where: str = "") -> None:
    """``--scale-mm MM`` of gcode, simulate and pipeline: millimetres per pattern unit,
    for a FOLD file whose ``frame_unit`` is not a length (``"unit"``, or none given).
    :func:`rigidfold.export.mm_per_unit` applies it and refuses it where it contradicts
    the file's own length unit; ``where`` says which stages use it."""
    p.add_argument("--scale-mm", type=bounded(0, 1e6, lo_open=True), default=None,
                   metavar="MM", help="millimetres per pattern unit, for unitless FOLD "
                                      f"files{where}; a FOLD file with a length unit and "
                                      "an SVG carry their own scale (a --scale-mm that "
                                      "contradicts it is refused)")


def add_regularize_argument(p: argparse.ArgumentParser) -> None:
    """``--regularize-tol MM|off`` of import, fold and simulate (SVG input)."""
    p.add_argument("--regularize-tol", type=_regularize_tol, default=None, metavar="MM|off",
                   help="SVG input: largest vertex move allowed when regularising the "
                        "drawing so that its fold exists with rigid panels, in mm (default "
                        "1e-3 of the median crease or the snapping distance, whichever is "
                        "larger; larger is refused, exit 2); inf accepts any move, off "
                        "keeps the drawing as drawn")


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 <= v <= 1.0):      # false for nan too
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text}")
    return v


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (v > 0.0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _finite_angle(text: str) -> float:
    v = _angle(text)
    if not (math.isfinite(v) and 0.0 < v <= math.pi):
        raise argparse.ArgumentTypeError(f"must lie in (0, 180deg], got {text}")
    return v


def bounded(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
            integer: bool = False, unit: str = "") -> Callable[[str], float]:
    """An argparse type: a finite number (an integer with ``integer``) in ``[lo, hi]``
    (``(lo, hi]`` with ``lo_open``); the message gives the range and what was found.

    >>> bounded(0, 10, lo_open=True)("2.5")
    2.5
    """
    def parse(text: str) -> float:
        try:
            v: float = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {'an integer' if integer else 'a number'}: {text!r}") from None
        low_ok = lo is None or (v > lo if lo_open else v >= lo)
        if not (math.isfinite(v) and low_ok and (hi is None or v <= hi)):
            lo_s = "" if lo is None else f"{lo:g} {'<' if lo_open else '<='} "
            hi_s = "" if hi is None else f" <= {hi:g}"
            raise argparse.ArgumentTypeError(
                f"must be a finite number with {lo_s}x{hi_s}{unit}, got {text}")
        return v

    parse.__name__ = "integer" if integer else "number"
    return parse


# ---------------------------------------------------------------------- errors -> exit codes
MAX_ERROR_CHARS = 300
"""An error line is cut to this many characters (a message quoting a 100,000-face input
stays one readable line)."""


def _one_line(text: str) -> str:
    """``text`` on one line, each word of more than 100 characters (a path of a very long
    name, a number of 300 digits) shortened in its middle, the whole cut to
    :data:`MAX_ERROR_CHARS`."""
    words = [w if len(w) <= 100 else w[:60] + "…" + w[-30:] for w in str(text).split()]
    text = " ".join(words)
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 1] + "…"


def _input_of(args: argparse.Namespace) -> str | None:
    for name in ("input", "fold", "svg", "surface"):
        value = getattr(args, name, None)
        if isinstance(value, str):
            return value
    return None


def _fail(args: argparse.Namespace, message: str) -> int:
    print(f"rigidfold {args.command}: error: {_one_line(message)}", file=sys.stderr)
    return EXIT_INPUT


STAGED_COMMANDS = frozenset({"pipeline", "report", "sweep"})
"""Commands that write stage by stage and read the earlier stages' files back (the report
embeds the fold GIF, lists the files that exist): they run without the one output
transaction, each file still written atomically."""


def run_command(args: argparse.Namespace) -> int:
    """Run the parsed command ``args.run(args)``; bad input (InputError, MachineError, a
    missing, unreadable or directory path) becomes one stderr line and exit 2.

    The command runs inside one :func:`~rigidfold.atomic.output_transaction` (its output
    files appear together when it returns, none when it fails) and with Python warnings
    recorded, not printed: a warning (numpy's overflow, trimesh's degenerate faces) is
    not a message for the user — the one error line or the result says what went wrong.
    The number of warnings recorded is logged at debug level.
    """
    import contextlib
    import logging
    import warnings

    from ..atomic import output_transaction

    run: Callable[[argparse.Namespace], int] = args.run
    staged = getattr(args, "command", None) in STAGED_COMMANDS
    # libraries' log records (trimesh logs a traceback when it retries a format) are not
    # messages for the user either: without a handler, logging would print them on stderr
    quiet = logging.NullHandler()
    root = logging.getLogger()
    unconfigured = not root.handlers
    if unconfigured:
        root.addHandler(quiet)
    try:
        with warnings.catch_warnings(record=True) as caught, \
                (contextlib.nullcontext() if staged else output_transaction()):
            warnings.simplefilter("always")
            code = run(args)
        if caught:
            logging.getLogger("rigidfold.cli").debug(
                "%d warning(s) recorded, first: %s", len(caught), caught[0].message)
        return code
    except (InputError, MachineError) as err:
        return _fail(args, str(err))
    except FileNotFoundError as err:
        return _fail(args, f"{err.filename}: no such file")
    except IsADirectoryError as err:
        return _fail(args, f"{err.filename}: is a directory")
    except PermissionError as err:
        return _fail(args, f"{err.filename}: permission denied")
    except NotADirectoryError as err:
        return _fail(args, f"{err.filename}: a part of this path is a file, not a folder")
    except RecursionError:
        # readers bound their nesting depth; this is the last line of defence
        return _fail(args, f"{_input_of(args) or 'input'}: nested too deeply to read")
    except MemoryError:
        return _fail(args, f"{_input_of(args) or 'input'}: needs more memory than this "
                           "machine gives the process")
    except BrokenPipeError:  # stdout closed early (`rigidfold info x.fold | head`)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"rigidfold {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if unconfigured:
            root.removeHandler(quiet)
