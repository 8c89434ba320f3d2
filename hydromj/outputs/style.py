"""One order and one colour per controller, for every output (CLI tables, report, figures, Rerun, video).

The paper's controllers come first, in the paper's order of presentation
(PID, BSMC, then the proposed ABSMC); any other controller follows in the
order it was given. Colours are fixed per controller so that a reader can
match a curve across figures, the Rerun viewer and the video labels:

==========  ==========================  ======================
controller  colour (Okabe-Ito)          role
==========  ==========================  ======================
pid         bluish green ``#009E73``    the baseline
bsmc        orange ``#E69F00``          backstepping SMC
absmc       blue ``#0072B2``            the proposed control
==========  ==========================  ======================

The colours come from the Okabe-Ito palette, which stays distinguishable
with the common colour-vision deficiencies; BSMC and ABSMC, the pair a reader
compares most closely, are its orange and blue (far apart in hue and in
lightness). Other controllers cycle through :data:`PALETTE`. The reference
is black (dashed in figures, grey in Rerun).
"""

from __future__ import annotations

from typing import Iterable, Sequence, TypeVar

__all__ = ["CONTROLLER_ORDER", "CONTROLLER_COLORS", "PALETTE", "REFERENCE_COLOR", "DISPLAY_NAMES",
           "order_key", "ordered", "ordered_names", "color_of", "colors_for", "rgb255", "display_name"]

#: The paper's controllers, in the order every output lists them.
CONTROLLER_ORDER = ("pid", "bsmc", "absmc")
#: Fixed colours (hex) of the paper's controllers.
CONTROLLER_COLORS = {"pid": "#009E73", "bsmc": "#E69F00", "absmc": "#0072B2"}
#: Colours for other controllers, in turn (none of them close to the three above).
PALETTE = ("#CC79A7", "#D55E00", "#56B4E9", "#7F3C8D", "#8C564B", "#999999")
#: The reference trajectory's colour.
REFERENCE_COLOR = "#000000"
#: How a controller is named to a reader (the paper's names); others keep their own.
DISPLAY_NAMES = {"pid": "PID", "bsmc": "BSMC", "absmc": "ABSMC"}

T = TypeVar("T")


def order_key(name: str) -> int:
    """Sort key of a controller name: the paper's three in order, then everything else (stable sorts keep
    the given order among the others)."""
    base = str(name).split(" ")[0]
    return CONTROLLER_ORDER.index(base) if base in CONTROLLER_ORDER else len(CONTROLLER_ORDER)


def ordered_names(names: Iterable[str]) -> list[str]:
    """``names`` in the display order (pid, bsmc, absmc, then others as given)."""
    return sorted(names, key=order_key)


def ordered(items: Sequence[T], names: Sequence[str]) -> list[T]:
    """``items`` reordered as :func:`ordered_names` orders their ``names``."""
    idx = sorted(range(len(items)), key=lambda i: order_key(names[i]))
    return [items[i] for i in idx]


def color_of(name: str, index: int = 0) -> str:
    """The hex colour of controller ``name``; others take ``PALETTE[index]`` (cycling)."""
    return CONTROLLER_COLORS.get(name, PALETTE[index % len(PALETTE)])


def colors_for(names: Sequence[str]) -> list[str]:
    """One colour per entry of ``names``: the fixed one for the paper's controllers, the palette in turn
    for the others and for a repeated controller (two runs of one controller never share a colour)."""
    out, seen, spare = [], set(), 0
    for n in names:
        if n in CONTROLLER_COLORS and n not in seen:
            out.append(CONTROLLER_COLORS[n])
        else:
            out.append(PALETTE[spare % len(PALETTE)])
            spare += 1
        seen.add(n)
    return out


def rgb255(color: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` -> (r, g, b) in 0..255 (what Rerun takes)."""
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def display_name(name: str) -> str:
    """``"absmc"`` -> ``"ABSMC"``; other names unchanged."""
    return DISPLAY_NAMES.get(name, name)
