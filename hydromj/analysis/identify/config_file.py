"""The estimates as a config file: TOML that ``--config`` takes, so every command runs on the calibrated plant.

The file holds the base config file's tables (if the fit started from one) with the estimated keys
written over them (a per-joint key as its full list of three). Its first line marks it as written
here: :func:`write_config` replaces only a file that carries that line, never anyone else's.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ...params import ConfigError, load_config, read_toml

__all__ = ["IDENTIFY_MARKER", "write_config", "to_toml"]

IDENTIFY_MARKER = "# hydromj identify: estimated plant parameters (this file may be replaced by the next fit)"


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number {v!r}")
        return repr(v)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    raise ValueError(f"cannot write {type(value).__name__} to TOML")


def to_toml(tables: dict[str, Any], comments: dict[str, str] | None = None, prefix: str = "") -> str:
    """A minimal TOML writer for nested tables of numbers, booleans, strings and lists."""
    comments = comments or {}
    out = []
    scalars = {k: v for k, v in tables.items() if not isinstance(v, dict)}
    for k, v in scalars.items():
        note = comments.get(f"{prefix}{k}")
        out.append(f"{k} = {_literal(v)}" + (f"  # {note}" if note else ""))
    for k, v in tables.items():
        if isinstance(v, dict):
            out.append("")
            out.append(f"[{prefix}{k}]")
            out.append(to_toml(v, comments, f"{prefix}{k}.").strip("\n"))
    return "\n".join(out).strip("\n") + "\n"


def config_written_here(path: str | Path) -> bool:
    """Whether ``path`` is a config file :func:`write_config` wrote (its first line is the marker)."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.readline().rstrip("\n") == IDENTIFY_MARKER
    except (OSError, UnicodeDecodeError):
        return False


def config_text(overrides: dict[str, Any], base_file: str | Path | None = None, comments: dict[str, str] | None = None,
                header: str = "") -> str:
    """The TOML :func:`write_config` writes: ``base_file``'s tables with ``overrides`` (dotted keys) over them."""
    tables: dict[str, Any] = read_toml(base_file, "config file") if base_file is not None else {}
    for dotted, value in overrides.items():
        node = tables
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    lines = [IDENTIFY_MARKER] + [f"# {line}" for line in header.splitlines() if line.strip()]
    return "\n".join(lines) + "\n\n" + to_toml(tables, comments)


def write_config(path: str | Path, overrides: dict[str, Any], base_file: str | Path | None = None,
                 comments: dict[str, str] | None = None, header: str = "") -> Path:
    """Write ``overrides`` (dotted keys, SI) over ``base_file``'s tables to ``path`` as TOML; returns the path.

    Refuses (ValueError, one line) to replace a file this function did not write; writes to a
    temporary name and renames it, so nothing is half-written; checks that the result loads.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder; give a file name for the config")
    if path.exists() and not config_written_here(path):
        raise ValueError(f"{path} exists and was not written by identify; choose another --out")
    text = config_text(overrides, base_file, comments, header)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    tmp.write_text(text)
    try:
        load_config(tmp)
    except ConfigError as exc:
        tmp.unlink()
        raise ValueError(f"the estimated config does not load: {exc}") from None
    tmp.replace(path)
    return path
