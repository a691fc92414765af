"""``summary.html`` of a sweep: where the feasible region is, and every run's row.

One self-contained page (the plots are PNGs inlined as data URLs): a count of verdicts,
one plot per input of the first two parameters that vary across the sweep (e.g. scale ×
thickness) with each run a marker coloured by its verdict, and a table of every run
(parameters that vary, verdict, status, message, key figures) linking to its
``report.html``.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from .sweepfile import Sweep

__all__ = ["write_summary", "VERDICT_COLOURS"]

#: Marker colour of each outcome (a verdict, or the status of a run without one).
VERDICT_COLOURS = {"feasible": "#1a9850", "infeasible": "#d73027",
                   "incomplete": "#fdae61", "bad input": "#7b3294", "error": "#e7298a",
                   "not run": "#80b1d3"}

_LABELS = {"scale": "scale", "depth_factor": "depth factor", "fold_limit": "fold limit (deg)",
           "fit_weight": "fit weight", "max_iterations": "max iterations",
           "max_seconds": "max seconds", "thickness_mm": "thickness (mm)",
           "vertex_relief_mm": "vertex relief (mm)", "tuck": "tuck", "material": "material",
           "sim_mode": "sim mode", "machine": "machine", "digons": "digons", "fit": "fit"}
_COLUMN = {"fold_limit": "fold_limit_deg"}
_FIGURES = (("iterations", "iterations", "{:d}"), ("final_residual", "residual", "{:.2e}"),
            ("hausdorff_mm", "Hausdorff mm", "{:.3g}"), ("dof", "dof", "{:d}"),
            ("first_collision_fraction", "collision at", "{:.0%}"),
            ("first_clash_fraction", "clash at", "{:.0%}"),
            ("suggested_relief_mm", "relief mm", "{:.2g}"),
            ("machine_seconds", "machine min", "{:.1f}"))


def outcome_of(row: Mapping[str, Any]) -> str:
    """The verdict of a run, or its status when it has none (bad input, error)."""
    return row.get("verdict") or row.get("status") or "not run"


def _column(field: str) -> str:
    return _COLUMN.get(field, field)


def _plot_png(sweep: Sweep, rows: Sequence[Mapping[str, Any]], source: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    axes_fields = [f for f in sweep.varying][:2]
    mine = [r for r in rows if r.get("input") == source]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)

    def coord(r: Mapping[str, Any], f: str | None, cats: list) -> float:
        if f is None:
            return 0.0
        v = r.get(_column(f))
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return float(cats.index(str(v)))
        return float(v)

    cats: dict[str, list] = {}
    for f in axes_fields:
        vals = [r.get(_column(f)) for r in mine]
        if any(isinstance(v, (str, bool)) or v is None for v in vals):
            cats[f] = sorted({str(v) for v in vals})
    fx = axes_fields[0] if axes_fields else None
    fy = axes_fields[1] if len(axes_fields) > 1 else None
    # runs that differ only in further parameters land on one spot: spread them a little
    spots: dict[tuple[float, float], int] = {}
    spans = []
    for f in (fx, fy):
        vs = [coord(r, f, cats.get(f, [])) for r in mine]
        spans.append((max(vs) - min(vs)) if vs and max(vs) > min(vs) else 1.0)
    for outcome, colour in VERDICT_COLOURS.items():
        xs, ys = [], []
        for r in mine:
            if outcome_of(r) != outcome:
                continue
            x, y = coord(r, fx, cats.get(fx, [])), coord(r, fy, cats.get(fy, []))
            k = spots.get((x, y), 0)
            spots[(x, y)] = k + 1
            xs.append(x + 0.025 * spans[0] * k)
            ys.append(y + 0.025 * spans[1] * k)
        if xs:
            ax.scatter(xs, ys, s=90, c=colour, edgecolors="black", linewidths=0.6,
                       label=f"{outcome} ({len(xs)})", zorder=3,
                       marker="X" if outcome in ("error", "bad input") else "o")
    for f, setter, ticks in ((fx, ax.set_xlabel, ax.set_xticks),
                             (fy, ax.set_ylabel, ax.set_yticks)):
        if f is None:
            continue
        setter(_LABELS.get(f, f))
        if f in cats:
            ticks(range(len(cats[f])), cats[f])
        else:                                       # a few values: tick exactly those
            values = sorted({coord(r, f, []) for r in mine})
            if len(values) <= 8:
                ticks(values, [f"{v:.4g}" for v in values])
    if fy is None:
        ax.set_yticks([])
    ax.grid(True, alpha=0.3, zorder=0)
    ax.set_title(source, fontsize=11)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.margins(0.12)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _fmt(v: Any, spec: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    try:
        if spec == "{:d}":
            return str(int(v))
        return spec.format(v / 60.0 if spec == "{:.1f}" else v)
    except (TypeError, ValueError):
        return html.escape(str(v))


def summary_html(sweep: Sweep, rows: Sequence[Mapping[str, Any]], *,
                 interrupted: bool = False) -> str:
    """The page (see the module notes) as a string."""
    e = html.escape
    counts: dict[str, int] = {}
    for r in rows:
        counts[outcome_of(r)] = counts.get(outcome_of(r), 0) + 1
    missing = len(sweep.runs) - len(rows)
    title = sweep.title or sweep.path.name
    parts = [f"<!doctype html><html lang=en><head><meta charset=utf-8>"
             f"<title>{e(title)} — rigidfold sweep</title><style>"
             "body{font:14px system-ui,sans-serif;margin:2em;color:#222}"
             "table{border-collapse:collapse;font-size:12px}"
             "td,th{border:1px solid #ccc;padding:3px 6px;text-align:left}"
             "th{background:#f3f3f3}.plots img{margin:4px;border:1px solid #ddd}"
             ".dot{display:inline-block;width:10px;height:10px;border-radius:5px;"
             "margin-right:4px;border:1px solid #333}</style></head><body>",
             f"<h1>{e(title)}</h1>",
             f"<p>{len(rows)} of {len(sweep.runs)} runs "
             f"({e(sweep.mode)}; stages {e(', '.join(sweep.stages))}; "
             f"sweep file <code>{e(str(sweep.path))}</code>): "
             + ", ".join(f"<span class=dot style='background:{VERDICT_COLOURS.get(k, '#fff')}'>"
                         f"</span>{e(k)} {n}" for k, n in sorted(counts.items()))
             + "</p>"]
    if missing:
        why = "the sweep was interrupted" if interrupted else "they have not run"
        parts.append(f"<p><b>{missing} run(s) have no row: {why}.</b> Running the same "
                     "sweep again runs only those.</p>")
    if rows:
        parts.append("<h2>Feasible region</h2>")
        extra = list(sweep.varying[2:])
        if extra:
            parts.append(f"<p>Also varying: {e(', '.join(_LABELS.get(f, f) for f in extra))};"
                         " runs that differ only in those are drawn side by side.</p>")
        parts.append("<div class=plots>")
        for source in dict.fromkeys(r.get("input") for r in rows):
            png = base64.b64encode(_plot_png(sweep, rows, source)).decode("ascii")
            parts.append(f"<img alt='{e(str(source))}: verdict by "
                         f"{e(' x '.join(sweep.varying[:2]) or 'run')}' "
                         f"src='data:image/png;base64,{png}'>")
        parts.append("</div>")
    varying = [_column(f) for f in sweep.varying]
    head = (["#", "input", *varying, "verdict", "status", *(h for _, h, _ in _FIGURES),
             "message", "report"])
    parts.append("<h2>Runs</h2><table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head)
                 + "</tr>")
    for r in rows:
        link = (f"<a href='{e(r['report'])}'>report</a>" if r.get("report") else "")
        cells = [str(r.get("index")), e(str(r.get("input"))),
                 *(e(_fmt(r.get(c), "{:.4g}") if isinstance(r.get(c), float)
                     else str(r.get(c))) for c in varying),
                 f"<span class=dot style='background:{VERDICT_COLOURS.get(outcome_of(r))}'>"
                 f"</span>{e(str(r.get('verdict') or ''))}", e(str(r.get("status"))),
                 *(_fmt(r.get(c), spec) for c, _, spec in _FIGURES),
                 e(str(r.get("message") or "")), link]
        parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    parts.append("</table></body></html>\n")
    return "".join(parts)


def write_summary(path: str | Path, sweep: Sweep, rows: Sequence[Mapping[str, Any]], *,
                  interrupted: bool = False) -> Path:
    """Write :func:`summary_html` to ``path`` atomically; return the path."""
    from .atomic import write_text_atomic

    write_text_atomic(path, summary_html(sweep, rows, interrupted=interrupted))
    return Path(path)
