"""The project's layout (issue 12): the library is free of the command line and its
imports have no cycle.

The import graph is read from the source (every ``import`` statement, at module level or
inside a function: a lazy import is still a dependency), for the project's own packages
``rigidfold``, ``sim`` and ``rig``. A second, independent check imports every library
module in a fresh interpreter and looks at ``sys.modules``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

PACKAGES = ("rigidfold", "sim", "rig")
CLI = "rigidfold.cli"
ENTRY_POINTS = {"rigidfold.__main__"}   # `python -m rigidfold` runs the CLI: that is its job


def modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Dotted name -> file of every module of ``packages`` under ``root``."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (absolute or relative, anywhere in the file).
    ``from X import y`` depends on ``X.y`` when that is a module, else on ``X``."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        for t in targets:
            # `import a.b.c` imports the deepest project module it names
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def stdlib_imports(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return names


def graph(root: Path, packages=PACKAGES) -> dict[str, set[str]]:
    mods = modules(root, packages)
    known = set(mods)
    return {name: imports(name, path, known) for name, path in mods.items()}


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a closed list of modules) per strongly connected component with more
    than one module (Tarjan), plus modules importing themselves."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(_a_cycle(g, set(comp)))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


def _a_cycle(g: dict[str, set[str]], comp: set[str]) -> list[str]:
    """A closed walk through ``comp`` from its first module back to it (for the message)."""
    start = min(comp)
    prev = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(g[v] & comp):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return path[::-1] + [start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    raise AssertionError("a strongly connected component without a cycle")


def cli_violations(root: Path, packages=PACKAGES) -> list[str]:
    """Library modules (outside rigidfold.cli and the entry point) that import argparse or
    the CLI package."""
    mods = modules(root, packages)
    g = graph(root, packages)
    bad = []
    for name, path in mods.items():
        if name == CLI or name.startswith(CLI + ".") or name in ENTRY_POINTS:
            continue
        if "argparse" in stdlib_imports(path):
            bad.append(f"{name} imports argparse")
        for dep in sorted(g[name]):
            if dep == CLI or dep.startswith(CLI + "."):
                bad.append(f"{name} imports {dep}")
    return bad


# ============================================================================ the project
def test_the_project_imports_have_no_cycle():
    g = graph(ROOT)
    assert {"rigidfold.cli", "rigidfold.motion", "sim.simulate", "rig.stream"} <= set(g)
    assert "rigidfold.linkage" in g["rigidfold.motion"]          # the graph sees imports
    assert "rigidfold.cli._common" in g["rigidfold.cli.folding"]
    found = cycles(g)
    assert not found, "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_no_library_module_imports_argparse_or_the_cli():
    assert cli_violations(ROOT) == []


def test_importing_every_library_module_loads_no_cli():
    """The second method: a fresh interpreter imports every module of rigidfold (but the
    CLI and ``__main__``), sim and rig, and ``rigidfold.cli`` is still not loaded."""
    names = [n for n in modules(ROOT) if not (n == CLI or n.startswith(CLI + "."))
             and n not in ENTRY_POINTS]
    code = ("import importlib, sys\n"
            f"for n in {names!r}:\n"
            "    importlib.import_module(n)\n"
            "print(sorted(m for m in sys.modules if m == 'rigidfold.cli' or "
            "m.startswith('rigidfold.cli.')))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
    assert len(names) > 40


# ============================================================================ the checker
def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


def test_the_checker_finds_a_lazy_cycle_and_a_library_argparse(tmp_path):
    """What the two project tests would say if the old layout came back: ``folding``
    importing a helper of ``cli`` inside a function (the cycle of issue 12) and a library
    module defining argparse arguments."""
    root = _tree(tmp_path, {
        "rigidfold/__init__.py": "",
        "rigidfold/cli/__init__.py": "from ..folding import add_fold_arguments\n",
        "rigidfold/folding.py": ("import argparse\n\n"
                                 "def f():\n    from .cli import _fraction\n"),
        "rigidfold/pattern.py": "import numpy\n",
        "sim/__init__.py": "from rigidfold import pattern\n",
        "rig/__init__.py": "",
        "rig/a.py": "from . import b\n",
        "rig/b.py": "import rig.a\n",
    })
    found = cycles(graph(root))
    assert sorted(found) == [["rig.a", "rig.b", "rig.a"],
                             ["rigidfold.cli", "rigidfold.folding", "rigidfold.cli"]]
    assert cli_violations(root) == ["rigidfold.folding imports argparse",
                                    "rigidfold.folding imports rigidfold.cli"]


def test_the_checker_accepts_the_cli_importing_the_library(tmp_path):
    root = _tree(tmp_path, {
        "rigidfold/__init__.py": "from .pattern import Pattern\n",
        "rigidfold/__main__.py": "from .cli import main\n",
        "rigidfold/pattern.py": "",
        "rigidfold/cli/__init__.py": "import argparse\nfrom .. import pattern\n",
        "sim/__init__.py": "", "rig/__init__.py": "",
    })
    assert cycles(graph(root)) == [] and cli_violations(root) == []
