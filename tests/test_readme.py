"""The README's commands, run as a user types them, and every subcommand's --help.

Every ``.venv/bin/rigidfold ...`` line of the README's command blocks is parsed by the
real parser and run in order in one directory, so later commands read what earlier ones
wrote (``info dome.fold`` after ``tessellate ... -o dome.fold``). The one input a
command names that no README command writes and that ships with the project is the
Origami Simulator drawing ``miura-ori.svg``, copied from the vendored corpus. A command
whose input is a user's own file (``my_surface.obj``, ``other.fold``, ``cp.svg``, the
``make demo`` outputs) or a serial port is not run; which those are is asserted too, so
a README example can not silently drop out of the test.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import re
import shlex
from pathlib import Path

import pytest

from conftest import CORPUS, ROOT
from rigidfold.cli import build_parser, main

README = ROOT / "README.md"
PROVIDED = {"miura-ori.svg": CORPUS / "origamisimulator" / "miura-ori.svg"}
INPUTS = ("surface", "fold", "input", "svg", "path", "cut")
OUTPUTS = ("output", "json", "plot", "dxf", "pdf", "obj", "glb", "stl")

# README commands known to fail today, with the exit code they give. The test fails when
# one of them starts to work, so that it is moved back among the working ones.
KNOWN_FAILING: dict[str, int] = {
    # (empty) `fold miura.fold --to 0.6` stalled leaving flat with exact panels until
    # import regularised the drawing (issue 11): it reaches 0.6 now
}


def readme_commands(text: str | None = None) -> list[list[str]]:
    """The argument lists of every ``.venv/bin/rigidfold`` line in the README's fenced
    blocks (shell comments dropped), in order."""
    text = README.read_text() if text is None else text
    out = []
    for block in re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.M | re.S):
        for line in block.splitlines():
            if line.strip().startswith(".venv/bin/rigidfold "):
                out.append(shlex.split(line, comments=True)[1:])
    return out


def _parse(argv: list[str]) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def _inputs(ns: argparse.Namespace) -> list[str]:
    names = [getattr(ns, a, None) for a in INPUTS]
    if ns.command == "export":      # export's --svg is an output
        names = [getattr(ns, a, None) for a in INPUTS if a != "svg"]
    return [str(n) for n in names if isinstance(n, str)]


def _outputs(ns: argparse.Namespace) -> list[str]:
    names = [getattr(ns, a, None) for a in OUTPUTS]
    if ns.command == "export":
        names.append(getattr(ns, "svg", None))
    return [str(n) for n in names if isinstance(n, str)]


def _why_not(ns: argparse.Namespace, here: Path) -> str | None:
    port = getattr(ns, "port", None)
    if port is not None and not port.startswith("grblemu://"):
        return f"needs the serial port {port}"
    missing = [n for n in _inputs(ns) if not (here / n).exists()]
    return f"needs {', '.join(missing)}" if missing else None


#: README commands too long for `make test` (8 pipeline runs), each run by a slow test here.
SLOW = {"sweep --example -o build/sweep":
        "needs the slow suite: test_the_readme_example_sweep_runs (8 pipeline runs)"}


@pytest.mark.slow
def test_the_readme_example_sweep_runs(tmp_path, monkeypatch):
    """The README's ``rigidfold sweep --example`` (left out of the fast run above): every
    one of its 8 runs gets a row and the tables and summary it names are written."""
    (line,) = SLOW
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(line)) == 0
    assert all((tmp_path / "build/sweep" / f).exists()
               for f in ("results.parquet", "results.csv", "summary.html"))
    assert len(list((tmp_path / "build/sweep/runs").glob("*/row.json"))) == 8


@pytest.fixture(scope="module")
def readme_run(tmp_path_factory):
    """Run the README's commands in order in one directory: {command line: (exit code,
    stdout + stderr, outputs it names)} for those run, {command line: why} for the rest."""
    here = tmp_path_factory.mktemp("readme")
    for name, src in PROVIDED.items():
        (here / name).write_bytes(src.read_bytes())
    ran, skipped = {}, {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(here)
        for argv in readme_commands():
            line = shlex.join(argv)
            ns = _parse(argv)
            why = _why_not(ns, here) or SLOW.get(line)
            if why is not None:
                skipped[line] = why
                continue
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
                code = main(argv)
            ran[line] = (code, buf.getvalue(), [here / o for o in _outputs(ns)])
    return ran, skipped


def test_the_readme_commands_run_and_write_what_they_name(readme_run):
    ran, _ = readme_run
    bad = {}
    for line, (code, text, outputs) in ran.items():
        want = KNOWN_FAILING.get(line, 0)
        missing = [str(o) for o in outputs if not o.exists()]
        if code != want or (want == 0 and missing):
            bad[line] = f"exit {code} (want {want}), missing {missing}: {text[-300:]}"
    assert not bad, "\n".join(f"{k}: {v}" for k, v in bad.items())
    assert set(KNOWN_FAILING) <= set(ran)


def test_every_kind_of_readme_command_is_run(readme_run):
    """Each subcommand the README shows with a bundled input really runs here, and the
    commands that are not run are exactly those that need a user's file or a port."""
    ran, skipped = readme_run
    commands = {line.split()[0] for line in ran}
    assert {"examples", "tessellate", "info", "design", "export", "import", "fold",
            "machines"} <= commands
    assert len(ran) + len(skipped) == len(readme_commands())
    for line, why in skipped.items():
        assert why.startswith(("needs the serial port /dev/", "needs ")), (line, why)
        assert "dome.fold" not in why and "miura.fold" not in why, (line, why)


_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _shown_alike(shown: str, printed: str) -> bool:
    """Same words, and numbers equal to the digits shown (3 significant figures); numbers
    below 1e-12 (a residual at rounding level, which the BLAS decides) need only be below
    1e-12 in both."""
    if _NUMBER.sub("#", shown) != _NUMBER.sub("#", printed):
        return False
    for a, b in zip(map(float, _NUMBER.findall(shown)), map(float, _NUMBER.findall(printed))):
        if abs(a) < 1e-12 or abs(b) < 1e-12:
            if max(abs(a), abs(b)) >= 1e-12:
                return False
        elif not math.isclose(a, b, rel_tol=5e-3):
            return False
    return True


def test_the_readme_import_output_is_what_import_prints(readme_run):
    """The output the README shows under `import miura-ori.svg` (snapping note, the
    regularisation's move and tolerance) is what that command prints today: a shown
    tolerance of 0.0245 mm once stayed in the README after the reader chose 0.0407 mm."""
    ran, _ = readme_run
    (printed,) = [text for line, (_, text, _) in ran.items()
                  if line.startswith("import miura-ori.svg")]
    text = README.read_text()
    (block,) = [b for b in re.findall(r"^  ```\n(.*?)^  ```", text, flags=re.M | re.S)
                if b.lstrip().startswith("miura.fold: ")]
    shown = [ln.strip() for ln in block.splitlines() if ln.strip()]
    got = [ln.strip() for ln in printed.splitlines() if ln.strip()]
    assert len(shown) == len(got), (shown, got)
    bad = [(s, g) for s, g in zip(shown, got) if not _shown_alike(s, g)]
    assert not bad, "\n".join(f"README: {s}\nprints: {g}" for s, g in bad)


def test_shown_alike_compares_words_and_figures():
    assert _shown_alike("move 0.000304 mm (tolerance 0.0407 mm) to 4.4e-15",
                        "move 0.00030412 mm (tolerance 0.040711 mm) to 2.1e-16")
    assert not _shown_alike("tolerance 0.0245 mm", "tolerance 0.0407 mm")
    assert not _shown_alike("to 4.4e-15 rad", "to 3.0e-09 rad")
    assert not _shown_alike("182 vertices", "182 vertex")


def test_the_readme_parser_finds_commands_and_drops_comments():
    text = ("intro\n```\n.venv/bin/rigidfold info a.fold --json b.json   # a comment\n"
            "make demo\n```\n\n```python\nimport rigidfold\n```\n"
            "```\n.venv/bin/rigidfold stream x.gcode --port 'grblemu://?latency_ms=10'\n```\n")
    assert readme_commands(text) == [
        ["info", "a.fold", "--json", "b.json"],
        ["stream", "x.gcode", "--port", "grblemu://?latency_ms=10"]]
    assert len(readme_commands()) >= 20


# ============================================================================ --help
def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_no_documented_subcommand_is_lost():
    assert set(_subcommands()) >= {"examples", "tessellate", "design", "info", "develop",
                                   "export", "import", "fold", "gcode", "machines",
                                   "stream", "simulate"}


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_subcommand_help_works(command, capsys):
    """``rigidfold COMMAND --help`` exits 0 and prints its usage, options and examples:
    commands the parser accepts, at least one of them this command."""
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: rigidfold {command}")
    assert "options:" in out and "examples:" in out
    examples = [shlex.split(line) for line in out.split("examples:\n", 1)[1].splitlines()]
    assert all(argv[0] == "rigidfold" for argv in examples)
    assert command in {_parse(argv[1:]).command for argv in examples}
