"""A labelled grid of images: the comparison slide `polyshade compare` makes.

Text is drawn with Pillow (installed with imageio) and its built-in default font (``ImageFont.
load_default``: a small scalable sans-serif when Pillow has FreeType, else a bitmap font), so no font
file is needed. Everything else is numpy.

    tiles = [[Tile(img_none, ["none"]), Tile(img_flat, ["flat"])],
             [Tile(heat_none, ["MAE 3.1", "max 40"]), Tile(heat_flat, [...])]]
    grid = compose(tiles, footer=["heat: 0 .. 64 units"])   # (H, W, 3) uint8
"""
from dataclasses import dataclass, field

import numpy as np

BACKGROUND = (24, 24, 24)
TEXT = (235, 235, 235)
PAD = 8
FONT_SIZE = 13
LINE = 16  # pixels per caption line


@dataclass
class Tile:
    """One cell: image (h, w, 3) uint8 and the caption lines drawn under it (may be empty)."""

    image: np.ndarray
    caption: list = field(default_factory=list)


def _font():
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=FONT_SIZE)
    except TypeError:  # Pillow < 10.1: only the bitmap font
        return ImageFont.load_default()


def draw_text(canvas, lines, x, y, width, color=TEXT):
    """Draw `lines` centred in [x, x + width) from row y down, on `canvas` (H, W, 3) uint8, in place."""
    from PIL import Image, ImageDraw

    if not lines:
        return
    height = LINE * len(lines)
    region = Image.fromarray(np.ascontiguousarray(canvas[y:y + height, x:x + width]))
    draw = ImageDraw.Draw(region)
    font = _font()
    for i, line in enumerate(lines):
        left, _, right, _ = draw.textbbox((0, 0), line, font=font)
        draw.text((max(0, (width - (right - left)) // 2), i * LINE + 1), line, fill=color, font=font)
    canvas[y:y + height, x:x + width] = np.asarray(region)


def compose(rows, footer=(), legend=None):
    """The grid of `rows` (a list of lists of Tile, ragged rows allowed) as (H, W, 3) uint8.

    Cells are the size of the largest tile; each row's caption area has room for its longest caption.
    `footer`: lines of text under the grid; `legend`: an (h, w, 3) uint8 strip drawn above the footer.
    """
    cell_w = max(t.image.shape[1] for row in rows for t in row)
    cell_h = max(t.image.shape[0] for row in rows for t in row)
    columns = max(len(row) for row in rows)
    caption_h = [LINE * max((len(t.caption) for t in row), default=0) for row in rows]
    width = columns * cell_w + (columns + 1) * PAD
    height = sum(cell_h + c + PAD for c in caption_h) + PAD
    legend_h = 0 if legend is None else legend.shape[0] + PAD
    footer_h = LINE * len(footer) + (PAD if footer else 0)
    canvas = np.empty((height + legend_h + footer_h, width, 3), dtype=np.uint8)
    canvas[...] = BACKGROUND
    y = PAD
    for row, cap in zip(rows, caption_h):
        for col, tile in enumerate(row):
            x = PAD + col * (cell_w + PAD)
            h, w = tile.image.shape[:2]
            ox, oy = x + (cell_w - w) // 2, y + (cell_h - h) // 2
            canvas[oy:oy + h, ox:ox + w] = tile.image[..., :3]
            draw_text(canvas, tile.caption, x, y + cell_h + 2, cell_w)
        y += cell_h + cap + PAD
    if legend is not None:
        lw = min(legend.shape[1], width - 2 * PAD)
        lx = (width - lw) // 2
        canvas[y:y + legend.shape[0], lx:lx + lw] = legend[:, :lw]
        y += legend.shape[0] + PAD
    if footer:
        draw_text(canvas, list(footer), 0, y, width)
    return canvas
