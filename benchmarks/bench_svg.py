"""SVG import speed on synthetic crease patterns with ~1k, 10k and 50k crossing lines.

The sheet is an ``m x m`` array of square blocks inside a black border. The ``m - 1``
horizontal and ``m - 1`` vertical block boundaries are drawn as single long lines across
the whole sheet (mountains), which cross each other and are split at every line that
meets them. Each block holds its own little grid of ``G`` horizontal and ``G`` vertical
lines from block edge to block edge (valleys and mountains) and one diagonal (valley)
from corner to corner, which crosses the block's grid and ends on the crossing of two
long lines. The inner lines are shifted from block to block, so their ends make
T-junctions on the long lines that do not line up with the neighbour's, but they stay
1 mm clear of those and of the diagonal (a benchmark of speed, not of near-degenerate
drawings). So every stage is exercised: proper crossings (``~m^2 (G^2 + 2 G)``),
T-junctions, triple points, faces with straight corners (vectorised ear clipping), and the
J diagonals of quads and pentagons. Lines cross a bounded number of others, so the graph
grows linearly with the line count (a full grid of ``n`` long lines would have ``n^2 / 4``
crossings: 625 million at 50k).

Columns: line elements in the file, its size, the time of :func:`rigidfold.svgread.read_svg`
(parse, planar graph, faces, triangulation, ``Pattern``), the baseline — the raw XML parse
of the same bytes by ``xml.etree.ElementTree`` (C) — and the ratio; then the size of the
result (vertices, edges, triangles, crossings split) and the time per input line.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import numpy as np

from rigidfold.svgread import read_svg

from .common import best_time, print_table, write_results

G = 4                       # grid lines per direction inside a block
TARGETS = (1_000, 10_000, 50_000)
BLOCK_MM = 20.0


def synthetic_svg(target_lines: int, seed: int = 0) -> tuple[bytes, int]:
    """The SVG text of an ``m x m`` block pattern with about ``target_lines`` lines."""
    per_block = 2 * G + 1
    m = max(2, int(round(np.sqrt(target_lines / per_block))))
    rng = np.random.default_rng(seed)
    W = m * BLOCK_MM
    lines: list[str] = []

    def line(x1: float, y1: float, x2: float, y2: float, colour: str, op: float) -> None:
        x1, y1, x2, y2 = float(x1), float(y1), float(x2), float(y2)
        lines.append(f'<line x1="{x1!r}" y1="{y1!r}" x2="{x2!r}" y2="{y2!r}" '
                     f'stroke="{colour}" stroke-opacity="{op!r}"/>')

    for k in range(1, m):                               # long block boundaries
        c = k * BLOCK_MM
        line(0.0, c, W, c, "#ff0000", 0.5)
        line(c, 0.0, c, W, "#ff0000", 0.5)
    frac = (np.arange(1, G + 1) - 0.5) / G               # inner lines, shifted per block
    for bi in range(m):
        for bj in range(m):
            x0, y0 = bi * BLOCK_MM, bj * BLOCK_MM
            # shifts from disjoint ranges, alternating like a checkerboard, keep every
            # feature >= 0.2 / G of a block (1 mm) away from the snapping distance
            # (1e-4 of the diagonal, 0.2 mm at 50k lines): a benchmark of speed, not of
            # near-degenerate drawings
            sign = 1.0 if (bi + bj) % 2 else -1.0
            jx = frac + sign * rng.uniform(0.1, 0.2) / G
            jy = frac - sign * rng.uniform(0.1, 0.2) / G
            for f in jy:
                line(x0, y0 + f * BLOCK_MM, x0 + BLOCK_MM, y0 + f * BLOCK_MM, "#0000ff", 0.25)
            for f in jx:
                line(x0 + f * BLOCK_MM, y0, x0 + f * BLOCK_MM, y0 + BLOCK_MM, "#ff0000", 0.25)
            line(x0, y0, x0 + BLOCK_MM, y0 + BLOCK_MM, "#0000ff", 1.0)
    border = (f'<rect x="0" y="0" width="{W!r}" height="{W!r}" fill="none" '
              'stroke="#000000"/>')
    text = (f'<?xml version="1.0" encoding="UTF-8"?>\n<svg xmlns="http://www.w3.org/2000/svg" '
            f'width="{W!r}mm" height="{W!r}mm" viewBox="0 0 {W!r} {W!r}">\n{border}\n'
            + "\n".join(lines) + "\n</svg>\n")
    return text.encode("utf-8"), len(lines) + 1


def main() -> None:
    rows = []
    for target in TARGETS:
        data, n_lines = synthetic_svg(target)
        res = read_svg(io.BytesIO(data))
        repeat = 3 if n_lines <= 10_000 else 2
        t_import = best_time(lambda: read_svg(io.BytesIO(data)), repeat=repeat, min_time=0.0)
        t_xml = best_time(lambda: ET.fromstring(data), repeat=5, min_time=0.2)
        p = res.pattern
        rows.append({"lines": n_lines, "file_kB": round(len(data) / 1024),
                     "import_s": t_import, "xml_parse_s": t_xml, "ratio": t_import / t_xml,
                     "vertices": p.n_vertices, "edges": p.n_edges, "triangles": p.n_faces,
                     "crossings": int(res.counts["crossings"]),
                     "us_per_line": 1e6 * t_import / n_lines})
    columns = ["lines", "file_kB", "import_s", "xml_parse_s", "ratio", "vertices", "edges",
               "triangles", "crossings", "us_per_line"]
    print_table("SVG import (read_svg) vs raw XML parse (ElementTree)", rows, columns)
    path = write_results("svg", rows, {
        "baseline": "xml.etree.ElementTree.fromstring of the same bytes",
        "pattern": f"m x m blocks of {BLOCK_MM} mm, {G} + {G} grid lines and a diagonal per "
                   "block, long block boundaries across the sheet",
    })
    print(f"results: {path}")


if __name__ == "__main__":
    main()
