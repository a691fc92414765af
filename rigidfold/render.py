"""One renderer for every picture of a sheet (matplotlib, Agg): stills, GIF and MP4.

``info --plot``, ``unfold.gif`` (``rigidfold fold``), ``sim.gif`` (``rigidfold
simulate``) and the report's stills all draw through :func:`draw_sheet` with one
convention:

- **a fixed camera over the whole path** (:func:`path_view`): every state is first moved
  rigidly onto a reference state (:func:`align_states`, Kabsch on all vertices), so the
  form neither drifts nor turns between frames, and the view box is the union of all
  states, seen from above-left (elevation 35°, azimuth −60°), axes off, the box filling
  the figure;
- **shaded panels**: Lambert shading of each facet's colour (surface facets light, tuck
  facets darker) under a light from above-left-front, two-sided;
- **red mountains, blue valleys** (Origami Simulator's colours), boundary dark grey;
- **clashes** in a saturated magenta (:data:`CLASH`), opaque, with a haloed ring around
  their centroid so that a clash of two small facets shows at GIF size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .atomic import atomic_path
from .pattern import Pattern

__all__ = ["render_pattern", "view_box", "fit_view", "align_states", "path_view",
           "draw_sheet", "write_animation", "write_still", "face_colours",
           "still_pixels", "crop_to_content", "level_rotation", "write_gif", "write_mp4",
           "png_bytes", "with_caption",
           "triangles_of", "crease_segments", "CREASE", "CLASH"]

FloatArray = NDArray[np.float64]

#: Facet base colours by role (the front of the sheet is light, the tucks darker).
ROLE = {"surface": "#e9dcc0", "tuck": "#9fb0c4"}
#: Crease colours: mountain red, valley blue, boundary dark grey, cut green.
CREASE = {"M": "#e4141b", "V": "#1546e0", "B": "#303030", "C": "#11a040"}
#: Colour of clashing facets: no facet, crease or shade uses it.
CLASH = "#ff00c8"
_LIGHT = np.array([-0.45, -0.35, 0.82])
_LIGHT = _LIGHT / np.linalg.norm(_LIGHT)
ELEV, AZIM = 35.0, -60.0


def view_box(points: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``(lo, span)`` of the points' bounding box, every side at least 1e-3 of the longest
    (a flat sheet still gets a visible z extent)."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    return lo, np.maximum(hi - lo, 1e-3 * max(float((hi - lo).max()), 1e-9))


def fit_view(ax: Any, box: tuple[FloatArray, FloatArray]) -> None:
    """Frame a 3D axes on ``box`` (from :func:`view_box`) in true proportions, seen from
    above-left, orthographic (the pictures are cropped to their content afterwards)."""
    lo, span = box
    ax.set_xlim(lo[0], lo[0] + span[0])
    ax.set_ylim(lo[1], lo[1] + span[1])
    ax.set_zlim(lo[2], lo[2] + span[2])
    ax.set_box_aspect(span / span.max(), zoom=1.0)   # true proportions (ratios)
    ax.view_init(elev=ELEV, azim=AZIM)
    ax.set_proj_type("ortho")


def align_states(states: ArrayLike, reference: int = -1) -> FloatArray:
    """Move every state (K, N, 3) rigidly onto ``states[reference]`` (least squares over
    all vertices, Kabsch without reflection): the picture of a path whose coordinates
    are built from one fixed facet then shows the sheet in place instead of swinging
    about that facet. The reference state itself is returned unchanged."""
    S = np.asarray(states, dtype=np.float64)
    ref = S[reference]
    c_ref = ref.mean(axis=0)
    out = np.empty_like(S)
    for k, X in enumerate(S):                       # K is small (keyframes), 3x3 SVDs
        c = X.mean(axis=0)
        H = (X - c).T @ (ref - c_ref)
        U, _, Vt = np.linalg.svd(H)
        d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
        R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
        out[k] = (X - c) @ R.T + c_ref
    out[reference] = ref
    return out


def level_rotation(T: FloatArray) -> FloatArray:
    """The rotation (3, 3) that turns the area-weighted mean normal of the triangles
    ``T`` (F, 3, 3) to +z: the sheet's front faces up, whatever frame its path was
    computed in (MuJoCo's, a crease pattern's first facet)."""
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]).sum(axis=0)
    L = float(np.linalg.norm(n))
    if L == 0.0:
        return np.eye(3)
    n /= L
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(n, z), float(n @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


@dataclass(frozen=True)
class View:
    """A fixed camera: the view box (lo, span) and the angles."""

    lo: FloatArray
    span: FloatArray


def path_view(states: ArrayLike) -> View:
    """The fixed camera of a sequence of (already aligned) states: their union's box."""
    lo, span = view_box(np.asarray(states).reshape(-1, 3))
    return View(lo, span)


def face_colours(pattern: Pattern, T: FloatArray, clash_faces: ArrayLike = ()) -> NDArray:
    """(F, 4) RGBA of the facets' triangles ``T`` (F, 3, 3): each facet's role colour
    under two-sided Lambert shading; clashing facets in :data:`CLASH`, unshaded."""
    from matplotlib.colors import to_rgba_array

    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    shade = 0.55 + 0.45 * np.abs(n @ _LIGHT)
    base = to_rgba_array([ROLE.get(str(r), "#cccccc") for r in pattern.faces_role])
    base[:, :3] *= shade[:, None]
    hit = np.asarray(clash_faces, dtype=np.int64)
    if hit.size:
        base[hit] = to_rgba_array([CLASH])[0]
    return base


def triangles_of(pattern: Pattern, X: FloatArray) -> FloatArray:
    """(F, 3, 3) corners of every facet at vertex coordinates ``X`` (N, 3)."""
    return np.asarray(X, dtype=np.float64)[pattern.faces_vertices]


def crease_segments(pattern: Pattern, T: FloatArray, letter: str) -> FloatArray:
    """(k, 2, 3) end points of the edges assigned ``letter``, taken from the corners of
    their first facet in ``T`` (so a sheet given facet by facet, e.g. MuJoCo's panel
    poses, draws its creases where its facets are)."""
    sel = np.flatnonzero(pattern.edges_assignment == letter)
    if not sel.size:
        return np.zeros((0, 2, 3))
    f = pattern.edges_faces[sel, 0]
    fv = pattern.faces_vertices[f]                                   # (k, 3)
    ev = pattern.edges_vertices[sel]
    iu = np.argmax(fv == ev[:, :1], axis=1)
    iv = np.argmax(fv == ev[:, 1:], axis=1)
    return np.stack([T[f, iu], T[f, iv]], axis=1)


def _view_direction() -> FloatArray:
    e, a = np.radians(ELEV), np.radians(AZIM)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def crease_strips(pattern: Pattern, T: FloatArray, letter: str, size: float,
                  width: float) -> FloatArray:
    """(k, 4, 3) thin quads along the edges assigned ``letter``, ``width`` × ``size``
    wide across the view, each moved along the (orthographic) view direction so that it
    sorts just in front of the nearer of its facets: a crease is drawn over the facets it
    bounds and hidden by the facets in front of them. Moving along the view direction
    leaves an orthographic picture unchanged; only the painter's order changes."""
    seg = crease_segments(pattern, T, letter)
    if not len(seg):
        return np.zeros((0, 4, 3))
    d = _view_direction()
    t = seg[:, 1] - seg[:, 0]
    w = np.cross(t, d)
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    w *= 0.5 * width * size
    quads = np.stack([seg[:, 0] - w, seg[:, 1] - w, seg[:, 1] + w, seg[:, 0] + w], axis=1)
    near = T.mean(axis=1) @ d                                   # (F,) facets' nearness
    ef = pattern.edges_faces[pattern.edges_assignment == letter]
    target = np.where(ef[:, 1] >= 0, np.maximum(near[ef[:, 0]], near[np.maximum(ef[:, 1], 0)]),
                      near[ef[:, 0]]) + 1e-4 * size
    lift = target - quads.mean(axis=1) @ d
    return quads + lift[:, None, None] * d


def draw_sheet(ax: Any, pattern: Pattern, T: FloatArray, view: View, *,
               clash_faces: ArrayLike = (), title: str | None = None,
               crease_width: float = 0.0032) -> None:
    """Draw one state of the sheet, its facets' triangles ``T`` (F, 3, 3), into a 3D
    axes with the house convention (module notes): shaded facets, M red, V blue,
    boundary grey, clashes magenta and ringed; orthographic.

    Creases are thin quads in the facets' own depth-sorted collection
    (:func:`crease_strips`), so that hidden creases stay hidden (mplot3d sorts whole
    collections, so lines in a collection of their own are either all in front or all
    behind).
    """
    from matplotlib.colors import to_rgba_array
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.cla()
    size = float(view.span.max())
    polys = [*T]
    colours = [face_colours(pattern, T, clash_faces)]
    for letter, colour in CREASE.items():
        quads = crease_strips(pattern, T, letter, size,
                              crease_width * (1.3 if letter == "B" else 1.0))
        if len(quads):
            polys.extend(quads)
            colours.append(np.repeat(to_rgba_array([colour]), len(quads), axis=0))
    rgba = np.concatenate(colours)
    # edges in the facet's own colour hide the antialiasing seams between facets
    ax.add_collection3d(Poly3DCollection(polys, facecolors=rgba, edgecolors=rgba,
                                         linewidths=0.3, zorder=1))
    hit = np.asarray(clash_faces, dtype=np.int64)
    if hit.size:
        c = T[hit].reshape(-1, 3).mean(axis=0)
        for colour, lw in (("white", 4.5), (CLASH, 2.0)):    # a ring with a white halo
            ax.scatter([c[0]], [c[1]], [c[2]], s=900, facecolors="none", edgecolors=colour,
                       linewidths=lw, depthshade=False, zorder=5)
    fit_view(ax, (view.lo, view.span))
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=9, pad=0)


def _figure(size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=size)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
    ax.computed_zorder = False          # markers (zorder 5) over the sheet (zorder 1)
    return plt, fig, ax


def _figure_size(view: View, width: float = 6.0) -> tuple[float, float]:
    """A figure whose aspect suits the box seen from above-left (wide sheets wide)."""
    s = view.span / view.span.max()
    aspect = (0.55 * (s[0] + s[1]) + 0.35 * s[2]) / max(0.5 * (s[0] + s[1]), 1e-3)
    return width, float(np.clip(width * 0.62 * aspect, 3.2, 5.6))


def _pixels(fig: Any) -> NDArray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def crop_to_content(frames: Sequence[NDArray], margin: int = 10) -> list[NDArray]:
    """Crop every frame (H, W, 3) to the union of what differs from the background (the
    corner pixel) over all frames, plus ``margin`` pixels: one fixed frame, filled."""
    bg = frames[0][0, 0].astype(np.int16)
    mask = np.zeros(frames[0].shape[:2], dtype=bool)
    for f in frames:
        mask |= (np.abs(f.astype(np.int16) - bg).max(axis=2) > 12)
    if not mask.any():
        return list(frames)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    r0, r1 = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, mask.shape[0])
    c0, c1 = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, mask.shape[1])
    return [f[r0:r1, c0:c1] for f in frames]


def with_caption(img: NDArray, text: str | None, size: int = 15) -> NDArray:
    """The image with ``text`` (one or more lines) in a white band above it, centred."""
    if not text:
        return img
    from matplotlib import font_manager
    from PIL import Image, ImageDraw, ImageFont

    try:                        # matplotlib's DejaVu Sans: covers "—", "°", "×"
        font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except OSError:
        font = ImageFont.load_default(size=size)
    lines = text.split("\n")
    band = int(1.35 * size * len(lines)) + 8
    out = Image.new("RGB", (img.shape[1], img.shape[0] + band), "white")
    out.paste(Image.fromarray(img), (0, band))
    draw = ImageDraw.Draw(out)
    for i, line in enumerate(lines):
        w = draw.textlength(line, font=font)
        draw.text(((img.shape[1] - w) / 2, 4 + 1.35 * size * i), line, fill="black",
                  font=font)
    return np.asarray(out)


def _save_png(img: NDArray, path: str | Path) -> None:
    from PIL import Image

    with atomic_path(path, suffix=".png") as tmp:
        Image.fromarray(img).save(tmp, format="PNG", optimize=True)


def png_bytes(img: NDArray) -> bytes:
    """PNG encoding of an (H, W, 3) uint8 image."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def render_pattern(pattern: Pattern, path: str | Path, *, title: str | None = None,
                   clash_faces: ArrayLike = (), dpi: int = 120) -> None:
    """Render one state of the pattern (its ``vertices_coords``) as a PNG, atomically,
    with the house convention; the title adds the box size."""
    X = pattern.vertices_coords
    unit = pattern.meta.get("unit", "mm")
    size = " × ".join(f"{v:.4g}" for v in (X.max(axis=0) - X.min(axis=0)))
    full = f"{title + ' — ' if title else ''}{size} {unit}"
    _save_png(still_pixels(pattern, X, title=full, clash_faces=clash_faces, width=7.0,
                           dpi=dpi), path)


def still_pixels(pattern: Pattern, X: FloatArray, *, view: View | None = None,
                 clash_faces: ArrayLike = (), marks: ArrayLike = (),
                 title: str | None = None, width: float = 6.0, dpi: int = 110) -> NDArray:
    """One state ``X`` (N, 3) drawn with the house convention, cropped: (H, W, 3) uint8.
    ``marks`` are vertices ringed in :data:`CLASH` (e.g. violated constraints)."""
    T = triangles_of(pattern, X)
    view = view or path_view(T)
    plt, fig, ax = _figure(_figure_size(view, width))
    fig.set_dpi(dpi)
    try:
        draw_sheet(ax, pattern, T, view, clash_faces=clash_faces)
        m = np.asarray(marks, dtype=np.int64)
        if m.size:
            P = np.asarray(X)[m]
            ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=70, facecolors="none", zorder=5,
                       edgecolors=CLASH, linewidths=1.8, depthshade=False)
        return with_caption(crop_to_content([_pixels(fig)])[0], title)
    finally:
        plt.close(fig)


def write_animation(pattern: Pattern, states: ArrayLike, labels: Sequence[str],
                    path: str | Path, *, clash_faces: ArrayLike = (),
                    clash_from: int | None = None, reference: int = -1,
                    fps: int = 10, mp4: str | Path | None = None, width: float = 7.0,
                    dpi: int = 100) -> None:
    """Write the states of one sheet as a GIF (and an MP4 through ffmpeg), atomically.

    ``states`` are vertex coordinates (K, N, 3) or facet triangles (K, F, 3, 3). They are
    aligned onto ``states[reference]``, turned so that its front faces up
    (:func:`level_rotation`), framed by one fixed camera and cropped to the
    union of all frames (module notes); frame ``k`` is titled ``labels[k]``;
    ``clash_faces`` are drawn in :data:`CLASH` from frame ``clash_from`` on.
    """
    S = np.asarray(states, dtype=np.float64)
    if S.ndim == 3:
        S = S[:, pattern.faces_vertices]
    K = S.shape[0]
    S = align_states(S.reshape(K, -1, 3), reference).reshape(S.shape)
    S = S @ level_rotation(S[reference]).T
    view = path_view(S)
    plt, fig, ax = _figure(_figure_size(view, width))
    fig.set_dpi(dpi)
    hit = np.asarray(clash_faces, dtype=np.int64)
    try:
        frames = []
        for k in range(K):
            show = hit if (clash_from is not None and k >= clash_from) else ()
            draw_sheet(ax, pattern, S[k], view, clash_faces=show)
            frames.append(_pixels(fig))
    finally:
        plt.close(fig)
    frames = [with_caption(f, labels[k]) for k, f in enumerate(crop_to_content(frames))]
    write_gif(frames, path, fps=fps)
    if mp4 is not None:
        write_mp4(frames, mp4, fps=fps)


def write_gif(frames: Sequence[NDArray], path: str | Path, *, fps: int = 10) -> None:
    """Frames (H, W, 3) uint8 as a looping GIF (one adaptive palette per frame)."""
    from PIL import Image

    ims = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=128)
           for f in frames]
    with atomic_path(path, suffix=".gif") as tmp:
        ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:],
                    duration=int(1000 / fps), loop=0, optimize=True)


def write_mp4(frames: Sequence[NDArray], path: str | Path, *, fps: int = 10) -> None:
    """Frames (H, W, 3) uint8 as H.264 MP4 through the ``ffmpeg`` executable."""
    import subprocess

    h, w = frames[0].shape[:2]
    h2, w2 = h - h % 2, w - w % 2                      # yuv420p needs even sizes
    with atomic_path(path, suffix=".mp4") as tmp:
        proc = subprocess.Popen(
            ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
             "-s", f"{w2}x{h2}", "-r", str(fps), "-i", "-", "-pix_fmt", "yuv420p",
             "-vcodec", "libx264", "-f", "mp4", str(tmp)], stdin=subprocess.PIPE)
        assert proc.stdin is not None
        for f in frames:
            proc.stdin.write(np.ascontiguousarray(f[:h2, :w2]).tobytes())
        proc.stdin.close()
        if proc.wait() != 0:
            raise RuntimeError("ffmpeg failed to write the MP4")


def write_still(pattern: Pattern, X: FloatArray, path: str | Path, *, view: View | None = None,
                clash_faces: ArrayLike = (), title: str | None = None, width: float = 6.0,
                dpi: int = 110) -> None:
    """One PNG of state ``X`` (N, 3) with the house convention (the report's stills)."""
    _save_png(still_pixels(pattern, X, view=view, clash_faces=clash_faces, title=title,
                           width=width, dpi=dpi), path)
