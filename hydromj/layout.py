"""Named layouts of the flat float64 arrays the controllers' kernels read and write.

A kernel (see :mod:`hydromj.controllers.base`) works on flat arrays because
numba compiles plain array indexing best and the simulator's compiled loop
passes the same arrays. Where each named block lives is derived here from one
declarative table of ``(name, size)`` pairs, the way MuJoCo generates
``mjModel``'s layout, so nobody computes an offset by hand::

    GAINS = Layout("BsmcGains", [("lam1", 3), ("k2", 3), ("dt", 1)])
    G = GAINS.at             # a namedtuple of ints, which numba freezes as constants
    g[G.k2 + j]              # in a kernel: joint j's K2
    GAINS.pack(lam1=..., k2=..., dt=...)   # in Python: the flat array
    GAINS.view(g, "k2")      # a live view of one block

A layout can extend another (``base=``): its fields follow the base's, so a
kernel written for the base layout works on the extended array.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Iterable, Mapping

import numpy as np

__all__ = ["Layout"]


class Layout:
    """Offsets and sizes of named blocks in a flat float64 array.

    Parameters
    ----------
    name : str
        Name of the layout (of the namedtuple type of :attr:`at`).
    fields : iterable of (str, int)
        Block names and sizes, in storage order.
    base : Layout, optional
        A layout whose blocks come first (unchanged offsets).
    """

    def __init__(self, name: str, fields: Iterable[tuple[str, int]], base: "Layout | None" = None):
        table = list(base.fields if base is not None else ()) + [(str(n), int(k)) for n, k in fields]
        names = [n for n, _ in table]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: duplicate field names")
        offsets, offset = [], 0
        for _, size in table:
            if size < 1:
                raise ValueError(f"{name}: every field needs a size of at least 1")
            offsets.append(offset)
            offset += size
        self.name = name
        self.fields: tuple[tuple[str, int], ...] = tuple(table)
        self.size = offset
        self.sizes = dict(table)
        #: Offsets by name, as a namedtuple of ints (numba treats a global namedtuple as constants).
        self.at = namedtuple(name, names)(*offsets)

    def offset(self, field: str) -> int:
        return getattr(self.at, field)

    def view(self, array: np.ndarray, field: str) -> np.ndarray:
        """The block ``field`` of ``array`` (a live view)."""
        start = self.offset(field)
        return array[start:start + self.sizes[field]]

    def pack(self, values: Mapping[str, object] | None = None, **kw) -> np.ndarray:
        """A flat array with every field from ``values``/keywords (scalars broadcast to the field's size)."""
        values = {**(values or {}), **kw}
        missing = [n for n, _ in self.fields if n not in values]
        if missing:
            raise ValueError(f"{self.name}: missing {', '.join(missing)}")
        out = np.zeros(self.size)
        for name, size in self.fields:
            block = np.asarray(values[name], dtype=float).ravel()  # a scalar broadcasts to the field's size
            out[self.offset(name):self.offset(name) + size] = np.broadcast_to(block, (size,))
        return out

    def describe(self) -> str:
        """One line per field: offset, size, name (for docs and debugging)."""
        return "\n".join(f"{self.offset(n):4d} {k:4d} {n}" for n, k in self.fields)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {self.size} words, {len(self.fields)} fields)"
