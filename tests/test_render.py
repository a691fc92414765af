"""Tests of rigidfold.render: the one renderer (fixed camera, colours, cropping, GIF)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from rigidfold.pattern import Pattern
from rigidfold.render import (CLASH, CREASE, align_states, crop_to_content, render_pattern,
                              still_pixels, write_animation)


def _strip(angle: float) -> tuple[Pattern, np.ndarray]:
    """Three unit squares, a mountain and a valley crease, folded by ``angle``."""
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [3, 1, 0], [2, 1, 0],
                  [1, 1, 0], [0, 1, 0]], dtype=float)
    F = [[0, 1, 6], [0, 6, 7], [1, 2, 5], [1, 5, 6], [2, 3, 4], [2, 4, 5]]
    p = Pattern.from_faces(V, F, assignment={(1, 6): "M", (2, 5): "V", (0, 6): "J",
                                             (1, 5): "J", (2, 4): "J"})
    X = V.copy()
    c, s = np.cos(angle), np.sin(angle)
    X[[0, 7], 0] = 1 - c                      # left flap up about x = 1
    X[[0, 7], 2] = s
    X[[3, 4], 0] = 2 + c                      # right flap down about x = 2
    X[[3, 4], 2] = -s
    return p, X


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_align_states_removes_rigid_motions_of_each_state():
    rng = np.random.default_rng(3)
    _, A = _strip(0.4)
    _, B = _strip(1.1)
    states = np.stack([A, B, A])
    moved = np.stack([X @ _rotation(rng).T + rng.standard_normal(3) for X in states])
    moved[-1] = states[-1]
    got = align_states(moved, reference=-1)
    want = align_states(states, reference=-1)
    assert np.abs(got - want).max() < 1e-12
    assert np.array_equal(got[-1], moved[-1])
    # the first state is the last one moved: aligned, it lands on it exactly
    assert np.abs(got[0] - states[-1]).max() < 1e-12


def _has(img: np.ndarray, colour: str, tol: int = 40) -> bool:
    rgb = np.array(to_rgb(colour)) * 255
    return bool((np.abs(img.astype(float) - rgb).max(axis=2) < tol).sum() > 20)


def test_still_draws_red_mountains_blue_valleys_and_the_clash():
    p, X = _strip(0.9)
    img = still_pixels(p, X, title="strip")
    assert _has(img, CREASE["M"]) and _has(img, CREASE["V"])
    assert not _has(img, CLASH)
    img = still_pixels(p, X, clash_faces=[0, 1])
    assert _has(img, CLASH)


def test_crop_keeps_one_frame_for_all_frames():
    a = np.full((50, 60, 3), 255, np.uint8)
    b = a.copy()
    a[10:20, 5:15] = 0
    b[30:40, 40:50] = 0
    ca, cb = crop_to_content([a, b], margin=2)
    assert ca.shape == cb.shape == (40 - 10 + 4, 50 - 5 + 4, 3)


def test_animation_has_one_fixed_frame_size_and_every_state(tmp_path):
    from PIL import Image

    p, _ = _strip(0.0)
    states = np.stack([_strip(t)[1] for t in np.linspace(0, 2.5, 6)])
    gif = tmp_path / "a.gif"
    write_animation(p, states, [f"{k}" for k in range(6)], gif, clash_faces=[4, 5],
                    clash_from=5)
    im = Image.open(gif)
    assert im.n_frames == 6
    im.seek(5)
    last = np.asarray(im.convert("RGB"))
    im.seek(0)
    first = np.asarray(im.convert("RGB"))
    assert first.shape == last.shape
    assert _has(last, CLASH, tol=60) and not _has(first, CLASH, tol=60)


def test_render_pattern_writes_a_png(tmp_path):
    p, X = _strip(0.7)
    out = tmp_path / "p.png"
    render_pattern(p.with_coords(X), out, title="strip")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
