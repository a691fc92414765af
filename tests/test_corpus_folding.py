"""The corpus drawings fold at least as far as before issue 11, by both routes:
``rigidfold fold X.svg`` and ``rigidfold import X.svg -o X.fold && rigidfold fold X.fold``.

TODAY holds the figures measured with main at 4c1590f (before any issue-11 change), by
those exact commands with the default ``--to``: the final path fraction (the fraction of
the way from flat to the target ±180°·opacity that fold.json reported), per route. They
are the floor; the tolerance is 1e-5 of the fraction, because singlesquaretwist's "0.000002"
was a landing 0.0006° from flat that the corrector pulled back (no branch exists: it now
stops blocked at exactly 0, which is the honest figure)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rigidfold.cli import main

CORPUS = Path(__file__).resolve().parent / "data" / "corpus" / "origamisimulator"

# name: (direct SVG route, import -> FOLD route), final fraction measured at 4c1590f
TODAY = {
    "huffmanWaterbomb.svg": (0.0, 0.0),                  # both "stalled"
    "miura-ori.svg": (0.9753955779262818, 0.0009131131860475872),   # closest / stalled
    "simpleVertex.svg": (0.2928932178394791, 0.2928932178394791),   # fold limit
    "singlesquaretwist.svg": (2.1454899136186256e-06, 2.0839846891496094e-06),  # "closest"
    "squareBase.svg": (0.9997633878353156, 0.9997633878353156),     # fold limit
    "waterbomb.svg": (0.1605922267309873, 0.1605922267309873),      # collision
    "waterbombBase.svg": (0.9999348073708462, 0.9999348073708462),  # fold limit
}
TOL = 1e-5


def _fold(tmp_path: Path, src: Path, route: str) -> dict:
    inp = src
    if route == "import":
        inp = tmp_path / (src.stem + ".fold")
        assert main(["import", str(src), "-o", str(inp), "-q"]) == 0
    out = tmp_path / route
    rc = main(["fold", str(inp), "-o", str(out), "-q"])
    report = json.loads((out / "fold.json").read_text())
    assert rc in (0, 3)
    assert rc == 0 or report["status"] in ("collision", "blocked", "stalled", "fold limit",
                                           "step limit")
    return report


def _check(tmp_path: Path, name: str) -> None:
    for k, route in enumerate(("direct", "import")):
        report = _fold(tmp_path, CORPUS / name, route)
        assert report["final_fraction"] >= TODAY[name][k] - TOL, (name, route, report)
        if report["status"] != "collision":
            assert report["max_isometry_error"] <= 1e-9 or route == "direct", report


def test_simple_vertex_folds_at_least_as_far_by_both_routes(tmp_path):
    _check(tmp_path, "simpleVertex.svg")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(TODAY) - {"simpleVertex.svg"}))
def test_corpus_drawing_folds_at_least_as_far_by_both_routes(tmp_path, name):
    _check(tmp_path, name)


def test_fold_spec_box_keeps_its_wrong_signed_creases_and_is_still_read(tmp_path):
    """box.fold (FOLD spec) is a folded form whose creases are folded up to 90° against
    their assignment; reading angles by assignment must not move them to ±180° (that
    made an inconsistent start state, exit 2). Today: collision at fraction 0, exit 3."""
    src = CORPUS.parent / "fold-spec" / "box.fold"
    rc = main(["fold", str(src), "-o", str(tmp_path), "-q"])
    report = json.loads((tmp_path / "fold.json").read_text())
    assert rc == 3 and report["status"] == "collision"
