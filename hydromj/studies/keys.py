"""What a study's keys do to a run: the one place that turns a case's point (grid and Monte Carlo keys) into
the plant configuration, payload schedule and gains it runs with (:func:`resolve_point`), and says which
kind each key is. The keys are listed in :mod:`hydromj.studies.spec`, whose reader imports this module; a
``study`` here is its :class:`~hydromj.studies.spec.Study` (base config, base gains, preset), not imported back.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterable, get_type_hints

from ..params import ConfigError, ImplausibleValue, PlantConfig, apply_overrides
from ..units import format_value, implausible_scale

__all__ = ["resolve_point", "table_name", "key_kind", "preset_for", "finite_number"]


def finite_number(value: Any, what: str) -> float:
    """``value`` as a float, or a ConfigError naming ``what`` (a bool is not a number here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{what}: expected a finite number, got {value!r}")
    return float(value)


def table_name(controller: str, cls=None) -> str:
    """The name a controller's gains go under (``[controller.<name>]``, ``controller.<name>.<param>``): a paper
    controller's own, a user controller's class ``name``, as run.py reads a config file's tables. ``cls``: the
    controller's class where the caller has it (the loader executes a user's file once per version of it)."""
    from ..controllers import canonical_name, controller_class

    if ":" not in controller:
        return canonical_name(controller)
    return (cls or controller_class(controller)).name


def key_kind(key: str, tables: Iterable[str] = ()) -> tuple[str, Any]:
    """What a study key is: ("plant", dotted), ("scale", dotted), ("gain", (ctrl, param)) or ("payload", None);
    a gain's controller must be one of ``tables`` (the study's controllers' table names) where given."""
    from ..controllers import canonical_name

    if key == "leakage_scale":
        return "scale", "hydraulics.leakage_coeff"
    if key == "payload.newtons":
        return "payload", None
    if key.startswith("scale."):
        dotted = key[len("scale."):]
        hint = _plant_hint(dotted, key)
        if hint not in (float, tuple[float, float, float]):
            raise ConfigError(f"{key}: only a numeric plant key can be scaled")
        return "scale", dotted
    if key.startswith("controller."):
        parts = key.split(".")
        if len(parts) != 3 or not all(parts[1:]):
            raise ConfigError(f"{key}: a gain key is controller.<name>.<parameter>")
        name = canonical_name(parts[1])
        if tables and name not in tables:
            raise ConfigError(f"{key}: controller '{parts[1]}' is not in the study's controllers "
                              f"({', '.join(tables)})")
        return "gain", (name, parts[2])
    _plant_hint(key, key)
    return "plant", key


def _plant_hint(dotted: str, key: str):
    """The type of a PlantConfig field named by a dotted key; ConfigError if there is none."""
    obj: Any = PlantConfig
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        hints = get_type_hints(obj) if dataclasses.is_dataclass(obj) else {}
        if part not in hints:
            known = ", ".join(sorted(hints)) + (", leakage_scale, scale.<key>, controller.<name>.<param>"
                                                if i == 0 else "")
            raise ConfigError(f"unknown key '{key}' (known at '{'.'.join(parts[:i]) or 'top'}': {known})")
        obj = hints[part]
    if dataclasses.is_dataclass(obj):
        raise ConfigError(f"{key}: names a whole section, not a value")
    return obj


def _get_dotted(cfg: PlantConfig, dotted: str) -> Any:
    obj: Any = cfg
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _broadcast(value: Any, like: Any) -> Any:
    """A gain given as a scalar where its preset has three values applies to all three joints (a plant key's
    scalar is broadcast by the config's own rule, ``params._coerce``)."""
    if isinstance(like, (tuple, list)) and len(like) == 3 and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        return [value] * 3
    return value


def resolve_point(study, controller: str, point: dict[str, Any]):
    """The one place that turns study keys into what a run takes.

    Returns (config, payload_schedule or None, gains, relevant point): the point
    restricted to the keys that act on this controller's run.
    """
    from ..controllers import controller_class

    plant: dict[str, Any] = {}
    scales: dict[str, float] = {}
    scaled_by: dict[str, list[str]] = {}  # the study keys that scale each field, for the message
    set_by: dict[str, str] = {}  # the study key that sets a field, which a scale then multiplies
    cls = controller_class(controller)
    own = table_name(controller, cls)
    gains = {k: v for k, v in study.base_gains.get(own, {}).items()}
    relevant: dict[str, Any] = {}
    schedule = None
    preset = preset_for(study, controller)
    for key, value in point.items():
        kind, target = key_kind(key)
        if kind == "gain":
            name, param = target
            if name != own:
                continue
            defaults = cls.PRESETS.get(preset, {})
            gains[param] = _broadcast(value, defaults.get(param))
        elif kind == "payload":
            newtons = finite_number(value, key)
            if newtons < 0:
                raise ConfigError(f"{key}: must not be negative, got {value!r}")
            plant["payload.newtons"] = newtons
            plant["payload.schedule"] = []
            schedule = [[0.0, newtons]]
        elif kind == "scale":
            scales[target] = scales.get(target, 1.0) * finite_number(value, key)
            scaled_by.setdefault(target, []).append(key)
        else:
            plant[target] = value  # a scalar for a per-joint key: all three, by the config's own rule
            set_by[target] = key
        relevant[key] = value
    as_given = dict(plant)
    for dotted, factor in scales.items():
        current = plant.get(dotted, _get_dotted(study.base, dotted))
        if isinstance(current, (list, tuple)):
            plant[dotted] = [float(v) * factor for v in current]
        else:
            plant[dotted] = float(current) * factor
    try:
        config = apply_overrides(study.base, plant) if plant else study.base
    except ConfigError as exc:
        if as_given and any(dotted in set_by for dotted in scaled_by):
            apply_overrides(study.base, as_given)  # a value set wrong is its own error, before any scale's
        raise _scaled_error(exc, plant, scaled_by, set_by, point) from None
    return config, schedule, gains, relevant


def _scaled_error(exc: ConfigError, plant: dict[str, Any], scaled_by: dict[str, list[str]], set_by: dict[str, str],
                  point: dict[str, Any]) -> ConfigError:
    """A refused field the study scaled, said as the keys that made it, the value set and the scales (the
    config's plausibility rule asks whether a value was given in another unit; here the user gave a factor)."""
    for dotted, keys in scaled_by.items():
        keys = ([set_by[dotted]] if dotted in set_by else []) + keys
        given = ", ".join(f"{k} = {point[k]!r}" for k in keys)
        if isinstance(exc, ImplausibleValue) and exc.key == dotted:
            return ConfigError(implausible_scale(given, dotted, exc.value))
        if str(exc).startswith(f"{dotted}:"):  # the config's messages start with the key they refuse
            return ConfigError(f"{given} makes {dotted} {format_value(plant[dotted])}: {str(exc)[len(dotted) + 2:]}")
    return exc


def preset_for(study, controller: str) -> str:
    from ..controllers import controller_class

    cls = controller_class(controller)
    if study.preset is not None and study.preset in cls.PRESETS:
        return study.preset
    return cls.default_preset(study.base.sim.ctrl_dt)
