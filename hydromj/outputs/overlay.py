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
    #: Per frame and joint, the inset shows the joints whose |error| is below this (deg; one pixel's angle):
    #: an error the picture can show needs no magnifying (inf: every joint, every frame).
    inset_below_deg: float = math.inf

    def _layout(self):
        """Fonts, padding, line heights and the fixed sizes of the text box and the inset (cached per frame
        size: fonts do not pickle, overlays do)."""
        return _layout(self.width, self.height, self.name)

    def draw(self, rgb: np.ndarray, t: float, err_deg: np.ndarray) -> np.ndarray:
        """``rgb`` (height, width, 3) with the overlay at time ``t`` (s) and signed errors ``err_deg`` (3,).

        Only the overlay's own boxes go through Pillow; ``rgb`` is written in place and returned.
        """
        from PIL import Image, ImageDraw

        (big, normal, small), pad, line_h, (tw, th), (iw, ih) = self._layout()
        rgb = np.ascontiguousarray(rgb)
        box = Image.fromarray(rgb[:th, :tw])
        draw = ImageDraw.Draw(box, "RGBA")
        draw.rectangle((0, 0, tw, th), fill=(0, 0, 0, 140))
        lines = [(self.name, big, _rgb(self.color)), (f"t = {t:5.2f} s", normal, (235, 235, 235))]
        lines += [(f"e{j + 1} {format_error(float(e))}", normal, (235, 235, 235)) for j, e in enumerate(err_deg)]
        y = pad
        for (text, f, col), h in zip(lines, line_h):
            draw.text((pad, y), text, font=f, fill=col)
            y += h
        rgb[:th, :tw] = np.asarray(box)
        shown = [bool(abs(float(e)) < self.inset_below_deg) for e in err_deg]  # decided per joint and frame
        if self.inset_scale_deg is not None and any(shown) and ih >= 40 and iw >= 120:  # (no room in tiny frames)
            x0, y0 = pad, self.height - ih - pad  # bottom left: the fitted arm stands right of the centre
            inset = Image.fromarray(rgb[y0:y0 + ih, x0:x0 + iw])
            self._inset(ImageDraw.Draw(inset, "RGBA"), err_deg, small, pad, iw, ih, shown)
            rgb[y0:y0 + ih, x0:x0 + iw] = np.asarray(inset)
        return rgb

    def _inset(self, draw, err_deg, font, pad, iw, ih, shown=(True, True, True)) -> None:
        """Signed bars, one per joint shown, each on its joint's full scale (shared by the panels); a joint
        whose error the picture shows itself says so instead."""
        row = (ih - 2 * pad) // 4
        draw.rectangle((0, 0, iw, ih), fill=(0, 0, 0, 150))
        draw.text((pad, pad), "error, magnified (bar: ± full scale)", font=font, fill=(220, 220, 220))
        bx0, bx1 = int(iw * 0.42), iw - pad
        mid, half = (bx0 + bx1) / 2, (bx1 - bx0) / 2
        for j, (e, scale) in enumerate(zip(err_deg, self.inset_scale_deg)):
            y = pad + (j + 1) * row
            if not shown[j]:
                draw.text((pad, y), f"j{j + 1} visible in the picture", font=font, fill=(160, 160, 160))
                continue
            draw.text((pad, y), f"j{j + 1} ±{format_error(scale).lstrip('+')}", font=font, fill=(220, 220, 220))
            draw.line((mid, y + 1, mid, y + row - 3), fill=(200, 200, 200), width=1)
            frac = float(np.clip(e / scale, -1.0, 1.0)) if scale > 0 and math.isfinite(e) else 0.0
            end = mid + frac * half
            draw.rectangle((min(mid, end), y + 3, max(mid, end), y + row - 5), fill=_rgb(self.color))
            if abs(e) > scale:  # beyond full scale: a white tick at the end
                draw.rectangle((end - 1, y + 1, end + 1, y + row - 3), fill=(255, 255, 255))


@lru_cache(maxsize=8)
def _layout(width: int, height: int, name: str):
    from PIL import Image, ImageDraw

    base = max(10, int(round(height / 30)))
    fonts = (_font(int(base * 1.35)), _font(base), _font(max(8, int(base * 0.8))))
    pad = max(3, height // 80)
    probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
    widest = [name, "t = 888.88 s", "e1 -888.88 m°", "e1 -888.88°"]
    sizes = [probe.textbbox((0, 0), text, font=f) for text, f in zip(widest, (fonts[0], fonts[1], fonts[1], fonts[1]))]
    line_h = [sizes[0][3] + pad // 2] + [sizes[1][3] + pad // 2] * 4
    tw = min(width, max(b[2] for b in sizes) + 2 * pad)
    th = min(height, sum(line_h) + 2 * pad)
    iw, ih = min(width - 2 * pad, int(width * 0.42)), min(height - th - 2 * pad, 4 * max(12, height // 16) + 2 * pad)
    return fonts, pad, line_h, (tw, th), (max(1, iw), max(1, ih))
