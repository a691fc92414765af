"""``python -m rigidfold.report.gallery DIR NAME...``: the gallery's README (Markdown) from
``DIR/NAME.json`` reports, one line per report with its verdict (``make gallery``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def gallery_readme(directory: str | Path, names: list[str]) -> str:
    """A Markdown page listing each ``NAME.html`` with its input and one-line verdict."""
    d = Path(directory)
    lines = ["# Report gallery", "",
             "Made by `make gallery` (each `NAME.html` is a self-contained report that opens "
             "offline; `NAME.json` is its report.json). The stage files of each run are in "
             "`build/gallery/NAME/`, not committed.", "",
             "| report | input | verdict | why (first reason) |", "|---|---|---|---|"]
    for name in names:
        doc = json.loads((d / f"{name}.json").read_text())
        source = Path(str(doc["input"]["source"])).name
        reason = (doc["reasons"][0] if doc["reasons"] else "").replace("|", "\\|")
        if len(reason) > 200:
            reason = reason[:197] + "…"
        p = doc["params"]
        sheet = (f", {p['thickness_mm']:g} mm {p['material']}" if p.get("thickness_mm")
                 else "")
        lines.append(f"| [{name}]({name}.html) ([json]({name}.json)) | {source} "
                     f"({doc['input']['kind']}{sheet}) | **{doc['verdict']}** | {reason} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(gallery_readme(sys.argv[1], sys.argv[2:]))
