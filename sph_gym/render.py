"""Rasterise 2D particle scenes to RGB frames, and write them as GIF/MP4 or show them.

This module is pure numpy and knows nothing about the physics: it takes particle positions
(world coordinates, metres, y up), optional per-particle scalar values, boundary particles,
rigid-body polygons and a caption, and returns an ``(height, width, 3)`` ``uint8`` image.

Drawing is vectorised over particles: for every pixel offset of a disk's stencil the
particles' pixels are computed at once, so the cost is O(N * stencil) with no Python loop
over particles. A pixel covered by several particles shows the one drawn last (highest
index), independent of numpy's scatter order. Polygons are filled with an even-odd scanline
rule over their bounding box. Colormaps are 256-entry lookup tables computed procedurally
(polynomial fits of matplotlib's viridis, plasma and turbo, and Moreland's cool-warm), so
matplotlib is never imported here. Captions use a tiny built-in 5x7 bitmap font.

Painting order: background, boundary particles, fluid particles, polygons, caption.

Example::

    frame = render_frame(pos, speed, bounds=((0, 1), (0, 1)), spacing=0.01, cmap="turbo",
                         polygons=[box_outline], text="t = 0.50 s")
    write_video(frames, "run.gif", fps=30)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "CMAPS",
    "colormap",
    "render_frame",
    "show_frame",
    "write_gif",
    "write_video",
]

# ----------------------------------------------------------------------------- colormaps

# Degree-6 polynomial fits (coefficients c0..c6 per RGB channel, t in [0, 1]) of matplotlib's
# perceptually uniform maps, after Matt Zucker's public-domain fits ("viridis/plasma in GLSL").
_POLY6 = {
    "viridis": (
        (0.2777273272234177, 0.005407344544966578, 0.3340998053353061),
        (0.1050930431085774, 1.404613529898575, 1.384590162594685),
        (-0.3308618287255563, 0.214847559468213, 0.09509516302823659),
        (-4.634230498983486, -5.799100973351585, -19.33244095627987),
        (6.228269936347081, 14.17993336680509, 56.69055260068105),
        (4.776384997670288, -13.74514537774601, -65.35303263337234),
        (-5.435455855934631, 4.645852612178535, 26.3124352495832),
    ),
    "plasma": (
        (0.05873234392399702, 0.02333670892565664, 0.5433401826748754),
        (2.176514634195958, 0.2383834171260182, 0.7539604599784036),
        (-2.689460476458034, -7.455851135738909, 3.110799939717086),
        (6.130348345893603, 42.3461881477227, -28.51885465332158),
        (-11.10743619062271, -82.66631109428045, 60.13984767418263),
        (10.02306557647065, 71.41361770095349, -54.07218655560067),
        (-3.658713842777788, -22.93153465461149, 18.19190778539828),
    ),
}

# Other maps as 33 evenly spaced RGB control points, interpolated linearly (within ~4 of 255
# levels of matplotlib's tables): Google's Turbo (Mikhailov 2019) and Moreland's diverging
# cool-warm (blue - light grey - red).
_TABLES = {
    "turbo": (
        (0.1900, 0.0718, 0.2322), (0.2250, 0.1635, 0.4510), (0.2511, 0.2524, 0.6337),
        (0.2682, 0.3382, 0.7805), (0.2763, 0.4212, 0.8912), (0.2754, 0.5011, 0.9659),
        (0.2586, 0.5796, 0.9988), (0.2138, 0.6589, 0.9796), (0.1584, 0.7355, 0.9231),
        (0.1117, 0.8057, 0.8452), (0.0927, 0.8655, 0.7623), (0.1201, 0.9119, 0.6866),
        (0.1966, 0.9490, 0.5947), (0.3051, 0.9770, 0.4899), (0.4278, 0.9942, 0.3857),
        (0.5466, 0.9991, 0.2958), (0.6436, 0.9900, 0.2336), (0.7260, 0.9647, 0.2064),
        (0.8047, 0.9245, 0.2046), (0.8753, 0.8727, 0.2155), (0.9330, 0.8124, 0.2267),
        (0.9732, 0.7468, 0.2254), (0.9931, 0.6741, 0.2035), (0.9959, 0.5870, 0.1690),
        (0.9836, 0.4929, 0.1285), (0.9580, 0.3996, 0.0883), (0.9211, 0.3149, 0.0548),
        (0.8742, 0.2453, 0.0330), (0.8161, 0.1846, 0.0181), (0.7462, 0.1310, 0.0085),
        (0.6645, 0.0844, 0.0042), (0.5710, 0.0447, 0.0053), (0.4796, 0.0158, 0.0106),
    ),
    "coolwarm": (
        (0.2298, 0.2987, 0.7537), (0.2664, 0.3533, 0.8016), (0.3042, 0.4069, 0.8453),
        (0.3433, 0.4594, 0.8841), (0.3837, 0.5102, 0.9178), (0.4252, 0.5591, 0.9461),
        (0.4677, 0.6056, 0.9685), (0.5108, 0.6494, 0.9851), (0.5543, 0.6901, 0.9955),
        (0.5978, 0.7273, 0.9998), (0.6408, 0.7608, 0.9978), (0.6831, 0.7900, 0.9898),
        (0.7240, 0.8149, 0.9757), (0.7634, 0.8351, 0.9557), (0.8006, 0.8504, 0.9300),
        (0.8353, 0.8605, 0.8990), (0.8674, 0.8644, 0.8626), (0.8995, 0.8475, 0.8178),
        (0.9256, 0.8255, 0.7711), (0.9455, 0.7986, 0.7231), (0.9595, 0.7670, 0.6741),
        (0.9675, 0.7308, 0.6247), (0.9697, 0.6905, 0.5751), (0.9660, 0.6461, 0.5259),
        (0.9567, 0.5980, 0.4773), (0.9417, 0.5464, 0.4297), (0.9214, 0.4914, 0.3834),
        (0.8959, 0.4331, 0.3387), (0.8654, 0.3711, 0.2958), (0.8302, 0.3047, 0.2549),
        (0.7906, 0.2314, 0.2162), (0.7468, 0.1400, 0.1800), (0.7057, 0.0156, 0.1502),
    ),
}

CMAPS: tuple[str, ...] = ("viridis", "plasma", "turbo", "coolwarm")
"""Colormap names accepted by :func:`colormap` and :func:`render_frame` (``_r`` reverses)."""


def _lut(name: Any) -> np.ndarray:
    """256x3 uint8 lookup table for colormap ``name``; ValueError for unknown names."""
    if not isinstance(name, str):
        raise ValueError(f"cmap must be a colormap name, one of {', '.join(CMAPS)}; got {name!r}")
    return _build_lut(name)


@cache
def _build_lut(name: str) -> np.ndarray:
    base = name[:-2] if name.endswith("_r") else name
    if base not in CMAPS:
        allowed = ", ".join(CMAPS)
        raise ValueError(f"unknown colormap {name!r}; allowed: {allowed} (append '_r' to reverse)")
    t = np.linspace(0.0, 1.0, 256)
    if base in _TABLES:
        pts = np.asarray(_TABLES[base])  # (33, 3)
        tk = np.linspace(0.0, 1.0, pts.shape[0])
        rgb = np.stack([np.interp(t, tk, pts[:, c]) for c in range(3)], axis=1)
    else:
        coef = np.asarray(_POLY6[base])  # (degree + 1, 3)
        powers = t[:, None] ** np.arange(coef.shape[0])[None, :]  # (256, degree + 1)
        rgb = powers @ coef
    lut = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
    if name.endswith("_r"):
        lut = lut[::-1]
    lut = np.ascontiguousarray(lut)
    lut.setflags(write=False)
    return lut


def colormap(values: Any, vmin: float, vmax: float, cmap: str = "viridis") -> np.ndarray:
    """Map scalar ``values`` to RGB through colormap ``cmap``.

    Values are scaled linearly so ``vmin`` maps to the first colour and ``vmax`` to the last,
    and clipped outside that range. If ``vmin == vmax`` every value gets the middle colour.
    Returns an ``(N, 3)`` uint8 array (``values`` is flattened). ``cmap`` is one of
    :data:`CMAPS`, optionally with an ``_r`` suffix for the reversed map.
    """
    lut = _lut(cmap)
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    bad = int(np.count_nonzero(~np.isfinite(v)))
    if bad:
        raise ValueError(f"{bad} of {v.size} values are NaN or infinite")
    vmin = float(vmin)
    vmax = float(vmax)
    if not (np.isfinite(vmin) and np.isfinite(vmax)):
        raise ValueError(f"vmin and vmax must be finite, got vmin={vmin}, vmax={vmax}")
    if vmax < vmin:
        raise ValueError(f"vmin must be <= vmax, got vmin={vmin}, vmax={vmax}")
    if vmax == vmin:
        idx = np.full(v.shape, 128, dtype=np.intp)
    else:
        t = np.clip((v - vmin) / (vmax - vmin), 0.0, 1.0)
        idx = np.rint(t * 255.0).astype(np.intp)
    return lut[idx]


# ----------------------------------------------------------------------------- bitmap font

# 5x7 glyphs, rows top to bottom, '#' = ink. Characters not listed are drawn as '?'.
_FONT_SRC = {
    " ": "..... ..... ..... ..... ..... ..... .....",
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "##### ...#. ..#.. ...#. ....# #...# .###.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    "A": ".###. #...# #...# ##### #...# #...# #...#",
    "B": "####. #...# #...# ####. #...# #...# ####.",
    "C": ".###. #...# #.... #.... #.... #...# .###.",
    "D": "###.. #..#. #...# #...# #...# #..#. ###..",
    "E": "##### #.... #.... ####. #.... #.... #####",
    "F": "##### #.... #.... ####. #.... #.... #....",
    "G": ".###. #...# #.... #.### #...# #...# .####",
    "H": "#...# #...# #...# ##### #...# #...# #...#",
    "I": ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "J": "..### ...#. ...#. ...#. ...#. #..#. .##..",
    "K": "#...# #..#. #.#.. ##... #.#.. #..#. #...#",
    "L": "#.... #.... #.... #.... #.... #.... #####",
    "M": "#...# ##.## #.#.# #.#.# #...# #...# #...#",
    "N": "#...# #...# ##..# #.#.# #..## #...# #...#",
    "O": ".###. #...# #...# #...# #...# #...# .###.",
    "P": "####. #...# #...# ####. #.... #.... #....",
    "Q": ".###. #...# #...# #...# #.#.# #..#. .##.#",
    "R": "####. #...# #...# ####. #.#.. #..#. #...#",
    "S": ".#### #.... #.... .###. ....# ....# ####.",
    "T": "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "U": "#...# #...# #...# #...# #...# #...# .###.",
    "V": "#...# #...# #...# #...# #...# .#.#. ..#..",
    "W": "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.",
    "X": "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    "Y": "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..",
    "Z": "##### ....# ...#. ..#.. .#... #.... #####",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... #.##. ##..# #...# #...# ####.",
    "c": "..... ..... .###. #.... #.... #...# .###.",
    "d": "....# ....# .##.# #..## #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..##. .#..# .#... ###.. .#... .#... .#...",
    "g": "..... ..... .#### #...# .#### ....# .###.",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "j": "...#. ..... ..##. ...#. ...#. #..#. .##..",
    "k": "#.... #.... #..#. #.#.. ##... #.#.. #..#.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #...# #...#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# ####. #.... #....",
    "q": "..... ..... .##.# #..## .#### ....# ....#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .###. #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    ".": "..... ..... ..... ..... ..... .##.. .##..",
    ",": "..... ..... ..... ..... .##.. ..#.. .#...",
    ":": "..... .##.. .##.. ..... .##.. .##.. .....",
    ";": "..... .##.. .##.. ..... .##.. ..#.. .#...",
    "=": "..... ..... ##### ..... ##### ..... .....",
    "-": "..... ..... ..... ##### ..... ..... .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    "*": "..... ..#.. #.#.# .###. #.#.# ..#.. .....",
    "/": "..... ....# ...#. ..#.. .#... #.... .....",
    "%": "##... ##..# ...#. ..#.. .#... #..## ...##",
    "(": "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ")": ".#... ..#.. ...#. ...#. ...#. ..#.. .#...",
    "[": ".###. .#... .#... .#... .#... .#... .###.",
    "]": ".###. ...#. ...#. ...#. ...#. ...#. .###.",
    "<": "...#. ..#.. .#... #.... .#... ..#.. ...#.",
    ">": ".#... ..#.. ...#. ....# ...#. ..#.. .#...",
    "_": "..... ..... ..... ..... ..... ..... #####",
    "'": "..#.. ..#.. .#... ..... ..... ..... .....",
    '"': ".#.#. .#.#. .#.#. ..... ..... ..... .....",
    "|": "..#.. ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "#": ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#.",
    "^": "..#.. .#.#. #...# ..... ..... ..... .....",
    "!": "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#..",
    "?": ".###. #...# ....# ...#. ..#.. ..... ..#..",
}
_GLYPH_W, _GLYPH_H = 5, 7


@lru_cache(maxsize=1)
def _font() -> dict[str, np.ndarray]:
    glyphs = {}
    for ch, src in _FONT_SRC.items():
        rows = src.split()
        glyphs[ch] = np.array([[c == "#" for c in row] for row in rows], dtype=bool)
    return glyphs


def _text_mask(text: str, scale: int) -> np.ndarray:
    """Boolean ink mask of ``text`` (lines split on newlines), each font pixel ``scale`` px."""
    font = _font()
    lines = text.split("\n")
    cell_w, cell_h = _GLYPH_W + 1, _GLYPH_H + 2
    ncols = max(len(line) for line in lines)
    mask = np.zeros((len(lines) * cell_h, max(ncols, 1) * cell_w), dtype=bool)
    for i, line in enumerate(lines):
        for j, ch in enumerate(line):
            glyph = font.get(ch, font["?"])
            mask[i * cell_h:i * cell_h + _GLYPH_H, j * cell_w:j * cell_w + _GLYPH_W] = glyph
    mask = mask[: len(lines) * cell_h - 2, : max(ncols * cell_w - 1, 1)]
    return np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)


def _draw_text(img: np.ndarray, text: str) -> None:
    h, w = img.shape[:2]
    scale = max(1, int(round(h / 320)))
    mask = _text_mask(text, scale)
    margin, pad = 4 * scale, 2 * scale
    y0, x0 = margin, margin
    # translucent light box behind the text for legibility
    by0, bx0 = max(y0 - pad, 0), max(x0 - pad, 0)
    by1, bx1 = min(y0 + mask.shape[0] + pad, h), min(x0 + mask.shape[1] + pad, w)
    if by1 > by0 and bx1 > bx0:
        box = img[by0:by1, bx0:bx1].astype(np.float32)
        img[by0:by1, bx0:bx1] = np.rint(box * 0.25 + 255.0 * 0.75).astype(np.uint8)
    mh, mw = min(mask.shape[0], max(h - y0, 0)), min(mask.shape[1], max(w - x0, 0))
    if mh > 0 and mw > 0:
        region = img[y0:y0 + mh, x0:x0 + mw]
        region[mask[:mh, :mw]] = (20, 20, 20)


# ----------------------------------------------------------------------------- validation


def _points(a: Any, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must be an (N, 2) array of x, y, got shape {arr.shape}")
    bad = int(np.count_nonzero(~np.all(np.isfinite(arr), axis=1)))
    if bad:
        raise ValueError(f"{bad} of {arr.shape[0]} {name} are NaN or infinite")
    return arr


def _rgb(c: Any, name: str) -> np.ndarray:
    arr = np.asarray(c)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any((arr < 0) | (arr > 255)):
        raise ValueError(f"{name} must be an RGB triple with components in 0..255, got {c!r}")
    return np.rint(arr).astype(np.uint8)


def _bounds(bounds: Any) -> tuple[float, float, float, float]:
    try:
        b = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        b = None
    if b is None or b.shape != (2, 2) or not np.all(np.isfinite(b)):
        raise ValueError(
            f"bounds must be ((xmin, xmax), (ymin, ymax)) with finite numbers, got {bounds!r}"
        )
    (xmin, xmax), (ymin, ymax) = b
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"bounds need xmin < xmax and ymin < ymax, got {bounds!r}")
    return float(xmin), float(xmax), float(ymin), float(ymax)


def _size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
        wi, hi = int(w), int(h)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    if wi != w or hi != h or wi <= 0 or hi <= 0:
        raise ValueError(f"size must be two positive integers (width, height), got {size!r}")
    return wi, hi


class _View:
    """World -> pixel mapping: ``bounds`` letterboxed into the image, y flipped."""

    def __init__(self, xmin: float, xmax: float, ymin: float, ymax: float, w: int, h: int):
        self.scale = min(w / (xmax - xmin), h / (ymax - ymin))  # pixels per metre
        self.ox = 0.5 * (w - self.scale * (xmax - xmin))
        self.oy = 0.5 * (h - self.scale * (ymax - ymin))
        self.xmin, self.ymax = xmin, ymax

    def to_px(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coords, x right and y down; pixel (i, j) spans [j, j+1) x [i, i+1)."""
        px = self.ox + (p[:, 0] - self.xmin) * self.scale
        py = self.oy + (self.ymax - p[:, 1]) * self.scale
        # keep far-away points far away but castable to int
        return np.clip(px, -1e7, 1e7), np.clip(py, -1e7, 1e7)


# ----------------------------------------------------------------------------- primitives


def _splat(img: np.ndarray, px: np.ndarray, py: np.ndarray, colors: np.ndarray,
           radius: float) -> None:
    """Draw disks of ``radius`` px at continuous pixel coords; later particles on top.

    A pixel is covered when its centre lies within ``radius`` of the particle; the pixel
    containing the particle is always covered. ``colors`` is (N, 3) or (3,).
    """
    n = px.shape[0]
    if n == 0:
        return
    h, w = img.shape[:2]
    ci = np.floor(px).astype(np.int64)
    ri = np.floor(py).astype(np.int64)
    fx = px - ci - 0.5  # particle position relative to its pixel's centre, in [-0.5, 0.5)
    fy = py - ri - 0.5
    ids = np.arange(n, dtype=np.int64)
    owner = np.full(h * w, -1, dtype=np.int64)  # highest particle index covering each pixel
    r2 = radius * radius
    k = int(np.floor(radius + 0.5))  # |dx - fx| <= radius needs |dx| <= radius + 0.5
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            rows = ri + dy
            cols = ci + dx
            keep = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
            if dx or dy:
                keep &= (dx - fx) ** 2 + (dy - fy) ** 2 <= r2
            if not keep.any():
                continue
            np.maximum.at(owner, rows[keep] * w + cols[keep], ids[keep])
    hit = np.flatnonzero(owner >= 0)
    if hit.size == 0:
        return
    flat = img.reshape(-1, 3)
    flat[hit] = colors if colors.ndim == 1 else colors[owner[hit]]


def _fill_polygon(img: np.ndarray, vx: np.ndarray, vy: np.ndarray, fill: np.ndarray,
                  edge: np.ndarray) -> None:
    """Even-odd fill of the closed polygon (vx, vy) in pixel coords, with a 1-px outline."""
    h, w = img.shape[:2]
    # bounding box, grown by one pixel so the outline test sees outside pixels
    r0 = max(int(np.floor(vy.min())) - 1, 0)
    r1 = min(int(np.ceil(vy.max())) + 1, h)
    c0 = max(int(np.floor(vx.min())) - 1, 0)
    c1 = min(int(np.ceil(vx.max())) + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    bw = c1 - c0
    yc = np.arange(r0, r1, dtype=np.float64)[:, None] + 0.5  # scanline = pixel-centre row
    x0, y0 = vx[None, :], vy[None, :]
    x1, y1 = np.roll(vx, -1)[None, :], np.roll(vy, -1)[None, :]
    crosses = (y0 <= yc) != (y1 <= yc)  # half-open rule: vertices on a scanline count once
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = x0 + (yc - y0) * (x1 - x0) / (y1 - y0)
    rr, ee = np.nonzero(crosses)
    xs = xcross[rr, ee]
    # pixel column c is right of a crossing at x when c + 0.5 > x, i.e. c >= floor(x - 0.5) + 1
    start = np.clip(np.floor(xs - 0.5).astype(np.int64) + 1 - c0, 0, bw)
    toggles = np.zeros((r1 - r0, bw + 1), dtype=np.int32)
    np.add.at(toggles, (rr, start), 1)
    inside = (np.cumsum(toggles, axis=1)[:, :bw] & 1).astype(bool)
    if not inside.any():
        return
    # outline: inside pixels with a 4-neighbour outside (image edges do not count as outside)
    p = np.pad(inside, 1, mode="edge")
    interior = p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    region = img[r0:r1, c0:c1]
    region[inside] = fill
    region[inside & ~interior] = edge


# ----------------------------------------------------------------------------- frames


def render_frame(
    positions: Any,
    values: Any = None,
    *,
    bounds: Any,
    size: tuple[int, int] = (640, 480),
    radius_px: float | None = None,
    spacing: float | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    cmap: str = "viridis",
    background: tuple[int, int, int] = (255, 255, 255),
    boundary_positions: Any = None,
    boundary_color: tuple[int, int, int] = (90, 90, 90),
    polygons: Sequence[Any] = (),
    polygon_colors: Sequence[tuple[int, int, int]] | None = None,
    text: str | None = None,
) -> np.ndarray:
    """Rasterise particles (and optional boundary particles, polygons, caption) to RGB.

    Args:
        positions: (N, 2) fluid particle positions in world coordinates (metres, y up).
            NaN or infinite positions raise ``ValueError``; positions outside ``bounds``
            are clipped away.
        values: optional (N,) scalars coloured through ``cmap`` between ``vmin`` and
            ``vmax`` (defaults: the values' min and max). ``None`` draws all particles blue.
        bounds: ``((xmin, xmax), (ymin, ymax))`` world rectangle shown; it is scaled to fit
            the image keeping its aspect ratio (letterboxed, centred), with y pointing up.
        size: ``(width, height)`` of the image in pixels.
        radius_px: disk radius in pixels (float allowed). Default 2 px.
        spacing: alternative to ``radius_px``: particle spacing in world units; the radius
            becomes half the spacing in pixels, so a regular lattice of particles touches.
        vmin, vmax: colour range for ``values``.
        cmap: colormap name, one of :data:`CMAPS` (``_r`` suffix reverses).
        background: RGB background colour.
        boundary_positions: optional (M, 2) boundary particles, drawn under the fluid in
            ``boundary_color`` with disks 0.7 times the fluid radius.
        polygons: sequence of (K, 2) world-coordinate vertex arrays (implicitly closed,
            K >= 3), filled with the even-odd rule on top of the particles, with a darker
            1-px outline. Pass circles as many-sided polygons.
        polygon_colors: one RGB per polygon (default a brown-orange for all).
        text: optional caption drawn at the top-left with a built-in 5x7 font (newlines
            start new lines; unknown characters show as '?').

    Returns:
        ``(height, width, 3)`` C-contiguous uint8 array.
    """
    w, h = _size(size)
    view = _View(*_bounds(bounds), w, h)
    pos = _points(positions, "positions")
    n = pos.shape[0]
    _lut(cmap)  # reject an unknown colormap name even when values is None

    if radius_px is not None and spacing is not None:
        raise ValueError("give radius_px or spacing, not both")
    if spacing is not None:
        spacing = float(spacing)
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be a positive number, got {spacing}")
        radius = 0.5 * spacing * view.scale
    elif radius_px is not None:
        radius = float(radius_px)
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"radius_px must be a positive number, got {radius_px}")
    else:
        radius = 2.0
    radius = min(radius, float(max(w, h)))  # a disk bigger than the image is pointless

    if values is None:
        colors = np.array([31, 119, 180], dtype=np.uint8)  # a plain blue
    else:
        vals = np.asarray(values, dtype=np.float64)
        if vals.shape != (n,):
            raise ValueError(
                f"values must have shape ({n},) to match positions, got shape {vals.shape}"
            )
        lo = vmin if vmin is not None else (float(vals.min()) if n else 0.0)
        hi = vmax if vmax is not None else (float(vals.max()) if n else 1.0)
        if vmin is None and vmax is not None:
            lo = min(lo, float(hi))
        if vmax is None and vmin is not None:
            hi = max(hi, float(lo))
        colors = colormap(vals, lo, hi, cmap)
    bg = _rgb(background, "background")
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[...] = bg

    if boundary_positions is not None:
        bpos = _points(boundary_positions, "boundary_positions")
        bx, by = view.to_px(bpos)
        _splat(img, bx, by, _rgb(boundary_color, "boundary_color"), 0.7 * radius)

    px, py = view.to_px(pos)
    _splat(img, px, py, colors, radius)

    polys = list(polygons) if polygons is not None else []
    if polygon_colors is None:
        pcolors = [np.array([196, 120, 52], dtype=np.uint8)] * len(polys)
    else:
        pcolors = [_rgb(c, "polygon_colors entry") for c in polygon_colors]
        if len(pcolors) != len(polys):
            raise ValueError(
                f"polygon_colors has {len(pcolors)} colours for {len(polys)} polygons"
            )
    for i, (poly, fill) in enumerate(zip(polys, pcolors, strict=True)):
        verts = _points(poly, f"polygons[{i}] vertices")
        if verts.shape[0] < 3:
            raise ValueError(f"polygons[{i}] needs at least 3 vertices, got {verts.shape[0]}")
        vx, vy = view.to_px(verts)
        edge = (fill.astype(np.float32) * 0.6).astype(np.uint8)
        _fill_polygon(img, vx, vy, fill, edge)

    if text:
        _draw_text(img, str(text))
    return img


# ----------------------------------------------------------------------------- output


def _check_frame(frame: Any, i: int, shape: tuple[int, ...] | None) -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
        raise ValueError(
            f"frame {i} must be an (H, W, 3) uint8 array, got shape {a.shape} dtype {a.dtype}"
        )
    if shape is not None and a.shape != shape:
        raise ValueError(f"frame {i} has shape {a.shape}, but frame 0 has shape {shape}")
    return a


def _check_fps(fps: Any) -> float:
    fps_f = float(fps)
    if not (np.isfinite(fps_f) and fps_f > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    return fps_f


def write_gif(frames: Iterable[Any], path: str | Path, fps: float) -> None:
    """Write ``frames`` ((H, W, 3) uint8 arrays) as an endlessly looping GIF with Pillow.

    GIF times frames in steps of 10 ms: frame ``k`` ends at ``k + 1`` frame periods
    rounded to that step, so that the GIF keeps ``fps`` on average (at 30 fps: 30, 40, 30,
    30, 40, ... ms), and each frame lasts at least 10 ms (so fps above 100 play slower than
    asked). Pillow merges identical consecutive frames into one longer frame. The parent
    directory is created if needed.
    """
    from PIL import Image

    fps_f = _check_fps(fps)
    images = []
    shape = None
    for i, frame in enumerate(frames):
        a = _check_frame(frame, i, shape)
        shape = a.shape
        images.append(Image.fromarray(np.ascontiguousarray(a)))
    if not images:
        raise ValueError("write_gif needs at least one frame")
    ends = [10 * round(100.0 * (k + 1) / fps_f) for k in range(len(images))]
    duration = [max(10, b - a) for a, b in zip([0, *ends[:-1]], ends, strict=True)]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=duration, loop=0, disposal=1, optimize=False)


_VIDEO_SUFFIXES = (".gif", ".mp4")


def write_video(frames: Iterable[Any], path: str | Path, fps: float) -> str:
    """Write ``frames`` to ``path``, format chosen by suffix; returns the path written.

    ``.gif`` uses :func:`write_gif` (Pillow). ``.mp4`` (H.264) needs the optional imageio and
    imageio-ffmpeg packages (``pip install "sph-gym[video]"``); frames with odd width or
    height are padded by one edge pixel because H.264 needs even dimensions.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _VIDEO_SUFFIXES:
        raise ValueError(
            f"unsupported video suffix {path.suffix!r} for {str(path)!r}; "
            f"allowed: {', '.join(_VIDEO_SUFFIXES)}"
        )
    if suffix == ".gif":
        write_gif(frames, path, fps)
        return str(path)

    fps_f = _check_fps(fps)
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the backend imageio needs for .mp4)
    except ImportError as exc:
        raise RuntimeError(
            f'writing .mp4 needs imageio and imageio-ffmpeg: pip install "sph-gym[video]" '
            f"(or write a .gif instead) [{exc}]"
        ) from exc
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = None
    shape = None
    try:
        for i, frame in enumerate(frames):
            a = _check_frame(frame, i, shape)
            shape = a.shape
            ph, pw = a.shape[0] % 2, a.shape[1] % 2
            if ph or pw:
                a = np.pad(a, ((0, ph), (0, pw), (0, 0)), mode="edge")
            if writer is None:
                writer = imageio.get_writer(str(path), format="FFMPEG", mode="I", fps=fps_f,
                                            codec="libx264", pixelformat="yuv420p",
                                            macro_block_size=1, quality=8)
            writer.append_data(np.ascontiguousarray(a))
    finally:
        if writer is not None:
            writer.close()
    if writer is None:
        raise ValueError("write_video needs at least one frame")
    return str(path)


def show_frame(frame: Any, window: Any = None) -> Any:
    """Show ``frame`` in a pygame window (for ``render_mode="human"``); returns the window.

    Pass the returned window back on the next call to reuse it. The first call (``window``
    None) opens a window sized to the frame; frames of another size are scaled to the window.
    Window events are pumped so the window stays responsive. Needs pygame
    (``pip install "sph-gym[human]"``).
    """
    a = _check_frame(frame, 0, None)
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(
            'show_frame needs pygame: pip install "sph-gym[human]"'
        ) from exc
    h, w = a.shape[:2]
    if window is None:
        pygame.display.init()
        window = pygame.display.set_mode((w, h))
        pygame.display.set_caption("sph-gym")
    surf = pygame.surfarray.make_surface(np.ascontiguousarray(a.transpose(1, 0, 2)))
    if surf.get_size() != window.get_size():
        surf = pygame.transform.scale(surf, window.get_size())
    window.blit(surf, (0, 0))
    pygame.display.flip()
    pygame.event.pump()
    return window
