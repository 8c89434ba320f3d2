"""Which plant parameters a fit estimates: config keys expanded to scalars, their bounds and scales.

``--params hydraulics.bulk_modulus,friction.coulomb`` names keys of :class:`~hydromj.params.PlantConfig`;
a per-joint key (three values) stands for all three joints, ``friction.coulomb[2]`` for one (index 0,
1, 2 = joint 1, 2, 3, as in the TOML list). The fit works on each scalar divided by its scale (its
starting value, or Table 1's where that is zero; a null offset in units of 0.1 V), so every unknown is
of order one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ...params import ConfigError, MAX_PAYLOAD_N, MAX_SUPPLY_PRESSURE, PlantConfig, apply_overrides, plant_config
from ...units import plausible_range

__all__ = ["IDENTIFIABLE", "SIGNED", "Parameter", "ParameterSet", "parse_parameters"]

#: Keys a fit may estimate, with (lower, upper) bounds as multiples of the parameter's scale.
IDENTIFIABLE: dict[str, tuple[float, float]] = {
    "hydraulics.bulk_modulus": (0.1, 10.0),
    "hydraulics.leakage_coeff": (0.0, 20.0),
    "hydraulics.flow_gain_head": (0.1, 10.0),
    "hydraulics.flow_gain_rod": (0.1, 10.0),
    "hydraulics.supply_pressure": (0.2, 1.9),
    "friction.viscous": (0.0, 20.0),
    "friction.coulomb": (0.0, 20.0),
    "arm.link_masses": (0.05, 20.0),
    "payload.newtons": (0.0, 20.0),
    "hydraulics.valve_null_offset": (-10.0, 10.0),
}

#: Keys of either sign, fitted in a fixed unit (their scale) rather than as a multiple of their start:
#: a null offset is zero on a perfect valve, and its bounds (multiples of this unit) are absolute: +-1 V,
#: the config's own range.
SIGNED: dict[str, float] = {"hydraulics.valve_null_offset": 0.1}

#: The scale of a parameter whose starting value is zero (payload: 10 N).
_ZERO_SCALE = {"payload.newtons": 10.0}
_KEY = re.compile(r"^([a-z_]+\.[a-z_0-9]+)(?:\[(\d)\])?$")


@dataclass(frozen=True)
class Parameter:
    """One scalar unknown: a config key, the index into its list (None for a scalar key), scale and bounds."""

    key: str
    index: int | None
    scale: float
    lower: float
    upper: float

    @property
    def name(self) -> str:
        return self.key if self.index is None else f"{self.key}[{self.index}]"

    @property
    def joint(self) -> int | None:
        """1, 2 or 3 for a per-joint parameter."""
        return None if self.index is None else self.index + 1


def _value(cfg: PlantConfig, key: str):
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


class ParameterSet:
    """The unknowns of a fit and the map between their scaled vector and a :class:`PlantConfig`."""

    def __init__(self, parameters: list[Parameter], base: PlantConfig):
        self.parameters = parameters
        self.base = base
        self.scale = np.array([p.scale for p in parameters])
        self.lower = np.array([p.lower for p in parameters]) / self.scale
        self.upper = np.array([p.upper for p in parameters]) / self.scale

    def __len__(self) -> int:
        return len(self.parameters)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def keys(self) -> list[str]:
        return list(dict.fromkeys(p.key for p in self.parameters))

    def start(self) -> np.ndarray:
        """The scaled starting vector: the base config's values, its scale where a value is zero.

        A zero start (no payload, no leakage in the base) starts from the scale instead (Table 1's value,
        10 N for a payload): least_squares sizes its first trust region by the start, and at zero it
        would creep.
        """
        x = self.to_values_of(self.base) / self.scale
        signed = np.array([p.key in SIGNED for p in self.parameters], dtype=bool)
        return np.clip(np.where((x == 0.0) & ~signed, 1.0, x), self.lower, self.upper)

    def to_values_of(self, cfg: PlantConfig) -> np.ndarray:
        """The parameters' values (SI) in ``cfg``."""
        out = []
        for p in self.parameters:
            v = _value(cfg, p.key)
            out.append(float(v if p.index is None else v[p.index]))
        return np.array(out)

    def overrides(self, values: np.ndarray) -> dict[str, float | tuple[float, ...]]:
        """Dotted-key overrides for the SI ``values`` (a list key keeps its other joints' base values)."""
        out: dict[str, object] = {}
        for p, v in zip(self.parameters, values):
            if p.index is None:
                out[p.key] = float(v)
            else:
                cur = list(out.get(p.key, _value(self.base, p.key)))
                cur[p.index] = float(v)
                out[p.key] = tuple(cur)
        return out

    def config(self, x: np.ndarray) -> PlantConfig:
        """The plant config at the scaled vector ``x``."""
        return apply_overrides(self.base, self.overrides(np.asarray(x) * self.scale))


def parse_parameters(spec: str | list[str], base: PlantConfig | None = None) -> ParameterSet:
    """The unknowns named by ``spec`` (comma-separated keys or a list); ValueError (one line) on a bad key."""
    base = plant_config(base, "base")
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    if not items:
        raise ValueError("no parameters to estimate (give config keys, e.g. hydraulics.bulk_modulus)")
    default = PlantConfig()
    params: list[Parameter] = []
    seen: set[tuple[str, int | None]] = set()
    for item in items:
        m = _KEY.match(item)
        key = m.group(1) if m else item
        if key not in IDENTIFIABLE:
            raise ValueError(f"cannot estimate '{item}' (choose from: {', '.join(IDENTIFIABLE)}; "
                             "a per-joint key takes [0], [1] or [2])")
        value = _value(base, key)
        is_list = isinstance(value, tuple)
        index = None if m.group(2) is None else int(m.group(2))
        if index is not None and (not is_list or index > 2):
            raise ValueError(f"'{item}': {key} is {'a scalar' if not is_list else 'indexed 0, 1, 2'}")
        if key.startswith("friction.") and not base.friction.enabled:
            raise ValueError(f"'{item}': friction is disabled in the base config (friction.enabled = false)")
        if key == "hydraulics.leakage_coeff" and not base.leakage.enabled:
            raise ValueError(f"'{item}': leakage is disabled in the base config (leakage.enabled = false)")
        lo, hi = IDENTIFIABLE[key]
        for i in ([index] if index is not None else ([0, 1, 2] if is_list else [None])):
            if (key, i) in seen:
                continue
            seen.add((key, i))
            v = float(value if i is None else value[i])
            d = _value(default, key)
            scale = abs(v) or abs(float(d if i is None else d[i])) or _ZERO_SCALE.get(key, 1.0)
            if key in SIGNED:  # a fixed unit; the fit starts at the base's value, zero included
                scale = SIGNED[key]
            lower, upper = lo * scale, hi * scale
            # the fit never tries a plant the config refuses: the payload's and supply's own limits, and the
            # range a value in SI plausibly lies in (hydromj.units)
            if key == "payload.newtons":
                upper = min(upper, MAX_PAYLOAD_N)
            elif key == "hydraulics.supply_pressure":
                upper = min(upper, MAX_SUPPLY_PRESSURE, base.hydraulics.relief_pressure * (1.0 - 1e-6))
            plausible = plausible_range(key)
            if plausible is not None:  # a lower end of 0 stays 0: zero is always plausible (hydromj.units)
                lower, upper = max(lower, plausible[0]) if lower > 0 else lower, min(upper, plausible[1])
            params.append(Parameter(key, i, scale, lower, upper))
    pset = ParameterSet(params, base)
    try:
        pset.config(pset.start())
    except ConfigError as exc:  # pragma: no cover - the bounds keep every start valid
        raise ValueError(str(exc)) from None
    return pset


def describe(p: Parameter) -> str:
    """The parameter's name and, for a per-joint one, its joint."""
    return p.name if p.joint is None else f"{p.name} (joint {p.joint})"
