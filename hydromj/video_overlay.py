"""What a video panel says over the 3D picture: the controller, the time, the error per joint, and an inset.

The error is printed per joint in a unit that fits it: millidegrees below
0.1 deg (``+2.71 m°``), degrees above. When a panel's error after the first
second is below what one pixel of the picture can show, an inset of signed
per-joint bars magnifies it (each joint's full scale is shared by all panels
so BSMC and ABSMC compare bar for bar), rather than the pose being falsified.

Drawn with Pillow on the rendered RGB frame (``Panel.draw``); everything that
does not change between frames (fonts, the scales, the static texts) is
prepared once per panel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Overlay", "format_error", "nice_ceiling", "SMALL_DEG"]

#: Below this |error| (deg) the overlay prints millidegrees.
SMALL_DEG = 0.1


def format_error(err_deg: float) -> str:
    """A signed error in the unit that fits it: ``+2.71 m°`` below 0.1 deg, ``-1.25°`` above."""
    if not math.isfinite(err_deg):
        return "n/a"
    if abs(err_deg) < SMALL_DEG:
        return f"{err_deg * 1e3:+.2f} m°"
    return f"{err_deg:+.2f}°"


def nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 5 x 10^k at or above ``value`` (a bar's full scale)."""
    if not (value > 0 and math.isfinite(value)):
        return 1.0
    k = math.floor(math.log10(value))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= value * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)


@lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def _rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


@dataclass
class Overlay:
    """The overlay of one panel: its name and colour, and the inset's per-joint full scale (deg) or None."""

    name: str
    color: str
    width: int
    height: int
    inset_scale_deg: tuple[float, float, float] | None = None

    def _fonts(self) -> tuple:
        """Large, normal and small fonts for the frame height (cached; fonts do not pickle, overlays do)."""
        base = max(10, int(round(self.height / 30)))
        return _font(int(base * 1.35)), _font(base), _font(max(8, int(base * 0.8)))

    def draw(self, rgb: np.ndarray, t: float, err_deg: np.ndarray) -> np.ndarray:
        """``rgb`` (height, width, 3) with the overlay at time ``t`` (s) and signed errors ``err_deg`` (3,)."""
        from PIL import Image, ImageDraw

        img = Image.fromarray(rgb)
        draw = ImageDraw.Draw(img, "RGBA")
        big, normal, small = self._fonts()
        pad = max(3, self.height // 80)
        lines = [(self.name, big, _rgb(self.color)), (f"t = {t:5.2f} s", normal, (235, 235, 235))]
        lines += [(f"e{j + 1} {format_error(float(e))}", normal, (235, 235, 235)) for j, e in enumerate(err_deg)]
        boxes = [draw.textbbox((0, 0), text, font=f) for text, f, _ in lines]
        w = max(b[2] for b in boxes) + 2 * pad
        h = sum(b[3] + pad // 2 for b in boxes) + 2 * pad
        draw.rectangle((0, 0, w, h), fill=(0, 0, 0, 140))
        y = pad
        for (text, f, col), b in zip(lines, boxes):
            draw.text((pad, y), text, font=f, fill=col)
            y += b[3] + pad // 2
        if self.inset_scale_deg is not None:
            self._inset(draw, err_deg, small, pad)
        return np.asarray(img)

    def _inset(self, draw, err_deg, font, pad) -> None:
        """Signed bars, one per joint, each on its joint's full scale (shared by the panels)."""
        iw, row = int(self.width * 0.42), max(12, self.height // 16)
        ih = 4 * row + 2 * pad
        x0, y0 = self.width - iw - pad, self.height - ih - pad
        draw.rectangle((x0, y0, x0 + iw, y0 + ih), fill=(0, 0, 0, 150))
        draw.text((x0 + pad, y0 + pad), "error, magnified (bar: ± full scale)", font=font, fill=(220, 220, 220))
        label_w = int(iw * 0.42)
        bx0, bx1 = x0 + label_w, x0 + iw - pad
        mid = (bx0 + bx1) / 2
        half = (bx1 - bx0) / 2
        for j, (e, scale) in enumerate(zip(err_deg, self.inset_scale_deg)):
            y = y0 + pad + (j + 1) * row
            draw.text((x0 + pad, y), f"j{j + 1} ±{format_error(scale).lstrip('+')}", font=font, fill=(220, 220, 220))
            draw.line((mid, y + 1, mid, y + row - 3), fill=(200, 200, 200), width=1)
            frac = float(np.clip(e / scale, -1.0, 1.0)) if scale > 0 and math.isfinite(e) else 0.0
            end = mid + frac * half
            draw.rectangle((min(mid, end), y + 3, max(mid, end), y + row - 5), fill=_rgb(self.color))
            if abs(e) > scale:  # beyond full scale: a white tick at the end
                draw.rectangle((end - 1, y + 1, end + 1, y + row - 3), fill=(255, 255, 255))
