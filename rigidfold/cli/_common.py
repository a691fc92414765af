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


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 <= v <= 1.0):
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


# ---------------------------------------------------------------------- errors -> exit codes
def run_command(args: argparse.Namespace) -> int:
    """Run the parsed command ``args.run(args)``; bad input (InputError, MachineError, a
    missing, unreadable or directory path) becomes one stderr line and exit 2."""
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except (InputError, MachineError) as err:
        print(f"rigidfold {args.command}: error: {err}", file=sys.stderr)
        return EXIT_INPUT
    except FileNotFoundError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: no such file", file=sys.stderr)
        return EXIT_INPUT
    except IsADirectoryError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: is a directory",
              file=sys.stderr)
        return EXIT_INPUT
    except PermissionError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: permission denied",
              file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # stdout closed early (`rigidfold info x.fold | head`)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"rigidfold {args.command}: interrupted", file=sys.stderr)
        return 130
