"""Static pictures of a pattern (matplotlib, Agg): used by ``info --plot`` and reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .pattern import Pattern

__all__ = ["render_pattern", "view_box", "fit_view"]

_ROLE_COLOUR = {"surface": "#d9d2c3", "tuck": "#7d8fa6"}
_CREASE_COLOUR = {"M": "#ff0000", "V": "#0000ff", "B": "#000000", "C": "#00ff00"}


def view_box(points) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, span)`` of the points' bounding box, every side at least 1e-3 of the longest
    (a flat sheet still gets a visible z extent)."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    return lo, np.maximum(hi - lo, 1e-3 * max(float((hi - lo).max()), 1e-9))


def fit_view(ax, box: tuple[np.ndarray, np.ndarray]) -> None:
    """Frame a 3D axes on ``box`` (from :func:`view_box`) in true proportions, seen from
    above-left, as every picture and animation of rigidfold is."""
    lo, span = box
    ax.set_xlim(lo[0], lo[0] + span[0])
    ax.set_ylim(lo[1], lo[1] + span[1])
    ax.set_zlim(lo[2], lo[2] + span[2])
    ax.set_box_aspect(span / span.max())  # true proportions (ratios, not lengths)
    ax.view_init(elev=35, azim=-60)


def render_pattern(pattern: Pattern, path: str | Path, *, title: str | None = None,
                   dpi: int = 120) -> None:
    """Render the pattern in 3D (front view from above-left), written atomically as PNG.

    Surface facets are light, tuck facets darker; mountain creases red, valley blue.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    X = pattern.vertices_coords
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    colours = [_ROLE_COLOUR.get(r, "#cccccc") for r in pattern.faces_role]
    ax.add_collection3d(Poly3DCollection(X[pattern.faces_vertices], facecolors=colours,
                                         edgecolors="none", alpha=0.9))
    for letter, colour in _CREASE_COLOUR.items():
        sel = pattern.edges_assignment == letter
        if sel.any():
            ax.add_collection3d(Line3DCollection(X[pattern.edges_vertices[sel]],
                                                 colors=colour, linewidths=0.4))
    fit_view(ax, view_box(X))
    unit = pattern.meta.get("unit", "mm")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    ax.set_zlabel(f"z [{unit}]")
    if title:
        ax.set_title(title)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
