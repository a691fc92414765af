"""Shared test helpers: where the test corpus lives, and small meshes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

CORPUS = ROOT / "tests" / "data" / "corpus"
"""Real files from other tools, vendored with their licences (tests/data/corpus/README.md)."""


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The vendored corpus: part of the repository, so never skipped."""
    return CORPUS


def diagonal_with_unit(tmp_path: Path, unit: str | None) -> Path:
    """The corpus's unit-square diagonal fold (``fold-spec/diagonal-cp.fold``, unitless:
    no ``frame_unit``) written into ``tmp_path`` with ``frame_unit = unit`` (None: left
    unitless, as the file is)."""
    doc = json.loads((CORPUS / "fold-spec" / "diagonal-cp.fold").read_text())
    if unit is not None:
        doc["frame_unit"] = unit
    f = tmp_path / f"diagonal_{unit or 'unitless'}.fold"
    f.write_text(json.dumps(doc))
    return f


def grid_triangles(n: int, m: int, rng: np.random.Generator | None = None, z: float = 0.0):
    """An n x m grid of squares split into triangles, CCW from +z; optional random z."""
    xs, ys = np.meshgrid(np.arange(n + 1, dtype=float), np.arange(m + 1, dtype=float))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    if rng is not None:
        V[:, 2] = z * rng.standard_normal(V.shape[0])
    idx = np.arange((n + 1) * (m + 1)).reshape(m + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F


def run_without(modules: tuple[str, ...], code: str):
    """Run ``code`` in a fresh interpreter in which importing any of ``modules`` (top-level
    names, e.g. ``("mujoco", "serial")``) fails: how a machine without an extra behaves."""
    import subprocess
    import sys
    import textwrap

    blocker = textwrap.dedent(f"""
        import sys
        class _Blocker:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in {tuple(modules)!r}:
                    raise ImportError(f'{{name}} is blocked for this test')
        sys.meta_path.insert(0, _Blocker())
        """)
    return subprocess.run([sys.executable, "-c", blocker + textwrap.dedent(code)],
                          capture_output=True, text=True)
