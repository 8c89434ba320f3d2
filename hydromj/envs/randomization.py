"""Domain randomisation of an episode: which plant and which nominal model the next episode runs.

Ranges are ``(low, high)`` pairs drawn uniformly from the environment's
``np_random`` at every ``reset``, in the fixed order of :data:`RANDOMIZABLE`
(so the same seed gives the same episode whatever else changes). A key that is
not given is not drawn. ``"reference"`` is a family of references instead of a range (an object with
``draw(rng)``, e.g. :class:`hydromj.scenarios.RandomPointToPoint`), drawn after the ranges. Everything here is about configurations; the
environment applies them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..params import PlantConfig

#: (key, draws, unit, what it scales) in draw order.
RANDOMIZABLE = (
    ("payload", 1, "N", "constant payload at the tool for the whole episode (replaces the schedule)"),
    ("leakage_scale", 1, "1", "the plant's internal leakage coefficients (Table 1 x scale)"),
    ("bulk_modulus_scale", 1, "1", "the nominal model's bulk modulus / the plant's (mismatch)"),
    ("link_mass_scale", 3, "1", "the nominal model's link masses / the plant's, per link (mismatch)"),
    ("initial_offset", 3, "rad", "start pose minus the reference's start, per joint"),
)
_DRAWS = {key: n for key, n, _, _ in RANDOMIZABLE}
#: The key of a reference family in ``randomize``.
REFERENCE_FAMILY = "reference"


@dataclass(frozen=True)
class EpisodeDraw:
    """What one reset drew (None: not randomised)."""

    payload: float | None = None
    leakage_scale: float | None = None
    bulk_modulus_scale: float | None = None
    link_mass_scale: tuple[float, float, float] | None = None
    initial_offset: tuple[float, float, float] | None = None
    reference: object | None = None  # drawn from a family: the episode's reference trajectory

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


def check_ranges(ranges: Mapping[str, tuple[float, float]] | None) -> dict[str, tuple[float, float]]:
    """``ranges`` as ``{key: (low, high)}`` floats; ValueError naming the key if unknown or malformed."""
    out = {}
    for key, value in (ranges or {}).items():
        if key == REFERENCE_FAMILY:
            if not callable(getattr(value, "draw", None)):
                raise ValueError(f"randomisation 'reference' must be a family with draw(rng), got {value!r}")
            out[key] = value
            continue
        if key not in _DRAWS:
            raise ValueError(f"unknown randomisation '{key}' (choose from: {', '.join(_DRAWS)}, {REFERENCE_FAMILY})")
        try:
            low, high = (float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"randomisation '{key}' must be a (low, high) pair, got {value!r}") from None
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"randomisation '{key}': need finite low <= high, got {value!r}")
        if key != "initial_offset" and low < 0:
            raise ValueError(f"randomisation '{key}': must not be negative, got {value!r}")
        if key.endswith("_scale") and low <= 0:
            raise ValueError(f"randomisation '{key}': a scale must be positive, got {value!r}")
        out[key] = (low, high)
    return out


def check_configs(base: PlantConfig, ranges: Mapping[str, tuple[float, float]]) -> None:
    """ValueError naming the key unless the payload at a range's ends is one the plant takes and the
    configurations a reset builds at every range's ends, the plant's
    (:func:`plant_config`) and the nominal model's (:func:`nominal_config`), are ones the config takes (a leakage
    scale of 600 had built, and then refused the first reset as a value in another unit). Each is monotone in each
    scale, so the ends are enough."""
    from ..controllers.nominal import NominalModel
    from ..params import ConfigError, ImplausibleValue, check_payload
    from ..units import implausible_scale

    if "payload" in ranges:  # the plant's rule for a payload, at the range's ends (it had failed at a reset)
        for end in ranges["payload"]:
            try:
                check_payload(end)
            except ValueError as exc:
                raise ValueError(f"randomisation 'payload' {tuple(ranges['payload'])!r}: at {end:g}, {exc}") from None
    for key in ("leakage_scale", "bulk_modulus_scale", "link_mass_scale"):
        if key not in ranges:
            continue
        for end in ranges[key]:
            d = EpisodeDraw(**{key: end if _DRAWS[key] == 1 else (end,) * _DRAWS[key]})
            try:
                plant_config(base, d)
                NominalModel.from_config(nominal_config(base, d))
            except ImplausibleValue as exc:  # a factor the user gave, not a value in another unit
                raise ValueError(f"randomisation '{key}' {tuple(ranges[key])!r}: "
                                 f"{implausible_scale(f'{end:g}', exc.key, exc.value)}") from None
            except ConfigError as exc:
                raise ValueError(f"randomisation '{key}' {tuple(ranges[key])!r}: at {end:g}, {exc}") from None


def draw(ranges: Mapping[str, tuple[float, float]], rng: np.random.Generator) -> EpisodeDraw:
    """One episode's values, drawn in :data:`RANDOMIZABLE` order (keys absent from ``ranges`` draw nothing)."""
    values = {}
    for key, n, _, _ in RANDOMIZABLE:
        if key in ranges:
            low, high = ranges[key]
            v = rng.uniform(low, high, n)
            values[key] = float(v[0]) if n == 1 else tuple(float(x) for x in v)
    if REFERENCE_FAMILY in ranges:  # after the ranges: adding a family leaves their draws as they were
        values["reference"] = ranges[REFERENCE_FAMILY].draw(rng)
    return EpisodeDraw(**values)


def plant_config(base: PlantConfig, d: EpisodeDraw) -> PlantConfig:
    """The plant's configuration for the episode: leakage scaled (the payload is set on the plant)."""
    if d.leakage_scale is None:
        return base
    h = base.hydraulics
    return dataclasses.replace(base, hydraulics=dataclasses.replace(
        h, leakage_coeff=tuple(c * d.leakage_scale for c in h.leakage_coeff)))


def nominal_config(base: PlantConfig, d: EpisodeDraw) -> PlantConfig:
    """The configuration the controller's nominal model is built from: the mismatch scales replaced."""
    mm = base.mismatch
    changes = {}
    if d.bulk_modulus_scale is not None:
        changes["bulk_modulus_scale"] = d.bulk_modulus_scale
    if d.link_mass_scale is not None:
        changes["link_mass_scale"] = d.link_mass_scale
    if not changes:
        return base
    return dataclasses.replace(base, mismatch=dataclasses.replace(mm, **changes))


__all__ = ["REFERENCE_FAMILY", "RANDOMIZABLE", "EpisodeDraw", "check_configs", "check_ranges", "draw", "plant_config",
           "nominal_config"]
