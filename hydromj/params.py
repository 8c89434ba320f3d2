"""Parameters of the plant: the paper's Table 1 as defaults, overridable from TOML.

One source of truth. Every number the plant uses lives in one of the frozen
dataclasses below; ``load_config`` reads a TOML file over the defaults and
rejects an unknown key, a value of the wrong type or a value of the wrong sign
with a :class:`ConfigError` whose message is one line naming the key.

All values are SI: metres, kilograms, seconds, pascals (absolute), volts.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

from .units import PLAUSIBLE, format_value, implausible

Vec3 = tuple[float, float, float]

BAR = 1e5  # Pa


#: The longest error message (characters): a 10 MB value in a config file is not echoed whole.
MAX_MESSAGE = 400


def one_line(message: str, limit: int = MAX_MESSAGE) -> str:
    """``message``'s first line, shortened in the middle to at most ``limit`` characters."""
    text = str(message).splitlines()[0] if str(message) else ""
    return text if len(text) <= limit else f"{text[:limit - 80]} ... {text[-70:]}"


class ConfigError(ValueError):
    """A configuration value that cannot be used; the message is one line, and short."""

    def __init__(self, message: str = ""):
        super().__init__(one_line(message))


class ImplausibleValue(ConfigError):
    """A value of a field :mod:`hydromj.units` rules outside its plausible range (``key``: the dotted field,
    ``value``: its whole value), which a caller that scaled the field can say as the factor it applied."""

    def __init__(self, message: str, key: str, value):
        super().__init__(message)
        self.key, self.value = key, value


#: The lightest barrel or piston (kg) the plant accepts (see ArmParams).
MIN_LINKAGE_MASS = 1e-4
#: The shortest physics step (s) the plant accepts: 1e-6 s is already 100 steps per 0.1 ms; shorter ones
#: only overflow the step count (1e-300 s gave a 36-line numba traceback).
MIN_PHYSICS_DT = 1e-6
#: The highest supply pressure (Pa) the plant accepts: 10 kbar, 14x the highest industrial supplies; 1e30 Pa
#: made MuJoCo drop the actuator forces as "huge" while the run went on.
MAX_SUPPLY_PRESSURE = 1e9
#: The longest physics step (s) the plant accepts: the explicit pressure integration needs
#: omega dt well below 2 for the stiffest hydraulic mode (about 800 Hz at Table 1's values).
MAX_PHYSICS_DT = 2e-4


def _check(kind: str, minimum: float | None = None, maximum: float | None = None):
    """Field metadata: the sign rule a value must satisfy, and an optional physical range."""
    return {"check": kind, "min": minimum, "max": maximum}


@dataclass(frozen=True)
class ArmParams:
    """Geometry and masses of the arm (Table 1, Appendix A and B).

    The links are point masses at their tips (the paper's Lagrangian); the
    joint-3 cylinder's own barrel and piston are small extra bodies that the
    nominal model does not know about.
    """

    link_masses: Vec3 = field(default=(5.0, 5.0, 5.0), metadata=_check("positive"))
    l1: float = field(default=0.1, metadata=_check("positive"))
    l2: float = field(default=0.5, metadata=_check("positive"))
    l3: float = field(default=0.2, metadata=_check("positive"))
    gravity: float = field(default=9.81, metadata=_check("positive"))
    #: Joint-3 linkage (Appendix B, eq A5): x3a = d0 - sqrt(d1^2 + d2^2 + 2 d1 d2 cos th3).
    d0: float = field(default=0.2453, metadata=_check("positive"))
    d1: float = field(default=0.2471, metadata=_check("positive"))
    d2: float = field(default=0.036, metadata=_check("positive"))
    #: Masses of the cylinder's barrel and of its piston with rod (assumption, not in the paper); their
    #: inertias scale with them. At least MIN_LINKAGE_MASS: lighter bodies leave the rod pin's constraint
    #: ill-conditioned (at 1e-6 kg MuJoCo's Newton solver stops short of convergence and joint 3's
    #: pressures part from a converged solve by up to 0.9 kPa; at 1e-12 kg the pin gap grows 500-fold and,
    #: with MuJoCo's default friction regularisation, the run blew up at 9,000 bar).
    barrel_mass: float = field(default=0.3, metadata=_check("positive", MIN_LINKAGE_MASS))
    piston_mass: float = field(default=0.1, metadata=_check("positive", MIN_LINKAGE_MASS))


@dataclass(frozen=True)
class HydraulicParams:
    """Actuators, valves and oil (Table 1, eqs 5-7 and 48).

    Index j = 0, 1, 2 is the actuator of joint j+1. For the rotary actuators of
    joints 1 and 2 the "areas" are volumetric displacements in m^3/rad and x_a
    is the joint angle; for the joint-3 cylinder they are areas in m^2 and x_a
    is the piston coordinate of eq A5.
    """

    head_area: Vec3 = field(default=(15e-4, 15e-4, 15e-4), metadata=_check("positive"))
    rod_area: Vec3 = field(default=(15e-4, 15e-4, 1e-3), metadata=_check("positive"))
    flow_gain_head: Vec3 = field(default=(2.16e-8, 2.16e-8, 3.5e-8), metadata=_check("positive"))
    flow_gain_rod: Vec3 = field(default=(2.16e-8, 2.16e-8, 3.5e-8), metadata=_check("positive"))
    supply_pressure: float = field(default=100 * BAR, metadata=_check("positive", maximum=MAX_SUPPLY_PRESSURE))
    tank_pressure: float = field(default=3 * BAR, metadata=_check("positive"))
    bulk_modulus: float = field(default=1.25e9, metadata=_check("positive"))
    #: Chamber volumes at x_a = 0 (not in the paper; see docs/paper-notes.md):
    #: a 1e-5 m^3 dead volume plus the swept volume to the chamber's end of stroke
    #: (+-pi/2 for the rotaries, theta3 in [0, pi] for the cylinder).
    head_volume0: Vec3 = field(default=(2.37e-3, 2.37e-3, 6.67e-5), metadata=_check("positive"))
    rod_volume0: Vec3 = field(default=(2.37e-3, 2.37e-3, 4.42e-5), metadata=_check("positive"))
    #: Internal (cross-port) leakage coefficients of eq 48, m^3/(s Pa).
    leakage_coeff: Vec3 = field(default=(20e-11, 15e-11, 1.5e-11), metadata=_check("nonneg"))
    #: Below this absolute pressure the oil cavitates: a chamber's pressure is held at it.
    cavitation_pressure: float = field(default=0.01 * BAR, metadata=_check("positive"))
    #: Above this a relief valve would open; the simulator treats it as a divergence.
    relief_pressure: float = field(default=200 * BAR, metadata=_check("positive"))
    #: Below this pressure drop an orifice flows laminar (linear in the drop), which
    #: keeps the flow law's slope finite at zero drop.
    laminar_pressure: float = field(default=0.5 * BAR, metadata=_check("positive"))
    #: Servo-valve voltage limit; 0 means unlimited (the default, see the README).
    valve_limit: float = field(default=0.0, metadata=_check("nonneg"))
    #: Servo-valve spool bandwidth (Hz) of a first-order lag from command to opening; 0 = ideal valve.
    spool_bandwidth: float = field(default=0.0, metadata=_check("nonneg"))
    #: Valve null offset (V) per actuator: the spool opening at zero command, as a real servo valve's
    #: null bias gives (the valve acts on the clipped command plus this). The nominal model does not
    #: know it; a controller must reject it like any other flow disturbance.
    valve_null_offset: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=_check("finite", minimum=-1.0, maximum=1.0))

    def spool_gain(self, dt: float) -> float:
        """Per-step gain of the spool lag, 1 - exp(-2 pi f dt) (exact for a command held over the step)."""
        if self.spool_bandwidth == 0.0:
            return 1.0
        return -math.expm1(-2.0 * math.pi * self.spool_bandwidth * dt)


@dataclass(frozen=True)
class FrictionParams:
    """Joint friction of eq 47, tau_f = b_v * qdot + b_c * sign(qdot).

    The sign function is regularised only below ``velocity_band``: in steady
    motion the Coulomb term is b_c * min(1, |qdot| / velocity_band) * sign(qdot),
    the same band on every joint and in every pose (see hydromj.physics.plant and
    docs/paper-notes.md).
    """

    enabled: bool = True
    viscous: Vec3 = field(default=(4.0, 4.0, 4.0), metadata=_check("nonneg"))
    coulomb: Vec3 = field(default=(4.0, 4.0, 4.0), metadata=_check("nonneg"))
    #: Speed (rad/s) above which the Coulomb term has its full value b_c.
    velocity_band: float = field(default=0.01, metadata=_check("positive"))


@dataclass(frozen=True)
class LeakageParams:
    """Switch for the internal leakage of eq 48 (coefficients in HydraulicParams)."""

    enabled: bool = True


@dataclass(frozen=True)
class PayloadParams:
    """Payload at the tool, in newtons as the paper gives it.

    ``schedule`` is a list of [time_s, newtons] breakpoints, held piecewise
    constant from each time on; when it is empty ``newtons`` is used throughout.
    """

    newtons: float = field(default=0.0, metadata=_check("nonneg"))
    schedule: tuple[tuple[float, float], ...] = ()

    def at(self, t: float) -> float:
        """The payload (N) at time ``t``."""
        return schedule_value(self.schedule, t) if self.schedule else self.newtons


#: The heaviest payload (N) a run accepts: five times the paper's largest (40 N). At the start pose
#: the joint-3 cylinder's hold pressure falls to tank pressure near 450 N.
MAX_PAYLOAD_N = 200.0
#: The longest control period (s) a run accepts: five times the rig's 10 ms. Slower loops cannot
#: hold the arm (every hydraulic mode is far above their Nyquist rate), so their tables mislead.
MAX_CTRL_DT = 0.05


def _real(value) -> float:
    """``value`` as a float; TypeError for a bool or a non-number (float(True) would read as 1)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"not a number: {value!r}")
    return float(value)


def check_payload(newtons, what: str = "payload") -> float:
    """``newtons`` as a float; a ValueError naming ``what`` unless it is a finite weight of 0 to MAX_PAYLOAD_N
    newtons (a config's ``payload.newtons`` and a schedule take the same range)."""
    is_number = isinstance(newtons, numbers.Real) and not isinstance(newtons, bool)  # numpy's numbers too
    if not (is_number and math.isfinite(newtons) and newtons >= 0):
        raise ValueError(f"{what} must be a finite, non-negative weight in newtons, got {newtons!r}"[:200])
    if newtons > MAX_PAYLOAD_N:
        raise ValueError(f"{what} must be at most {MAX_PAYLOAD_N:g} N, got {newtons!r}")
    return float(newtons)


def validate_schedule(schedule) -> tuple[tuple[float, float], ...]:
    """A payload schedule as a tuple of (time, newtons); ValueError unless it starts at 0 and is sane."""
    try:
        pairs = tuple((_real(t), _real(n)) for t, n in schedule)
    except (TypeError, ValueError):  # a string, a number, a triple: say what is expected, not how unpacking failed
        raise ValueError(f"expected [time_s, newtons] pairs such as [[0, 0], [4, 20]], "
                         f"got {schedule!r}"[:200]) from None
    if not pairs:
        raise ValueError("is empty (give time_s:newtons pairs, starting at 0)")
    for t, n in pairs:
        if not (math.isfinite(t) and math.isfinite(n)) or t < 0 or n < 0:
            raise ValueError(f"item {[t, n]}: time and newtons must be finite and >= 0")
        if n > MAX_PAYLOAD_N:
            raise ValueError(f"item {[t, n]}: payload above the {MAX_PAYLOAD_N:g} N limit")
    for (t0, _), (t1, _) in zip(pairs, pairs[1:]):
        if t1 == t0:
            raise ValueError(f"time {t1:g} s is given twice")
        if t1 < t0:
            raise ValueError(f"times out of order: {t1:g} s after {t0:g} s")
    if pairs[0][0] != 0.0:
        raise ValueError("must start at time 0")
    return pairs


def schedule_value(schedule, t: float) -> float:
    """Value of a piecewise-constant ``[(time, value), ...]`` schedule at ``t`` (first value before it starts)."""
    value = schedule[0][1]
    for t_k, v_k in schedule:
        if t >= t_k:
            value = v_k
    return value


@dataclass(frozen=True)
class SensorParams:
    """What the controller's sensors add (all off by default): encoder counts and seeded noise."""

    #: Encoder resolution in rad per count (e.g. 2*pi/4096); 0 = ideal.
    encoder_resolution: float = field(default=0.0, metadata=_check("nonneg"))
    #: Standard deviation of the velocity signal's noise, rad/s.
    velocity_noise: float = field(default=0.0, metadata=_check("nonneg"))
    #: Standard deviation of each pressure sensor's noise, Pa.
    pressure_noise: float = field(default=0.0, metadata=_check("nonneg"))


@dataclass(frozen=True)
class MismatchParams:
    """How the controllers' nominal model differs from the plant (1 = exact, the default).

    The nominal model is built from the plant's parameters scaled by these factors.
    """

    link_mass_scale: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=_check("positive"))
    bulk_modulus_scale: float = field(default=1.0, metadata=_check("positive"))
    flow_gain_scale: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=_check("positive"))
    #: The nominal internal-leakage coefficient over the plant's (what a leak compensation believes).
    leakage_scale: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=_check("positive"))
    #: The nominal supply pressure over the plant's (1.25 with the plant's supply scaled by 0.8: a pump
    #: that delivers 20 % less than the controllers believe).
    supply_pressure_scale: float = field(default=1.0, metadata=_check("positive"))


@dataclass(frozen=True)
class SimParams:
    """Time steps of the simulation."""

    physics_dt: float = field(default=1e-4, metadata=_check("positive", minimum=MIN_PHYSICS_DT, maximum=MAX_PHYSICS_DT))
    ctrl_dt: float = field(default=1e-2, metadata=_check("positive"))
    #: Continuous-time mode (the paper's MATLAB simulation, controller blocks evaluated at every solver
    #: step): the controller runs at every physics step and ``ctrl_dt`` is only the logging period.
    continuous: bool = False

    @property
    def controller_dt(self) -> float:
        """The controller's own period: ``physics_dt`` in continuous mode, else ``ctrl_dt``."""
        return self.physics_dt if self.continuous else self.ctrl_dt


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant needs; ``load_config`` builds one from TOML."""

    arm: ArmParams = ArmParams()
    hydraulics: HydraulicParams = HydraulicParams()
    friction: FrictionParams = FrictionParams()
    leakage: LeakageParams = LeakageParams()
    payload: PayloadParams = PayloadParams()
    sensors: SensorParams = SensorParams()
    mismatch: MismatchParams = MismatchParams()
    sim: SimParams = SimParams()

    def __post_init__(self):
        check_config(self)  # built directly (the API) or from TOML: the same rules, a ValueError naming the field

    def replace(self, **sections: Any) -> "PlantConfig":
        """Copy with whole sections or dotted keys replaced: ``replace(**{"payload.newtons": 20})``."""
        return apply_overrides(self, sections)


# --------------------------------------------------------------------------- loading


def _coerce(value: Any, hint: Any, key: str) -> Any:
    origin = getattr(hint, "__origin__", None)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        return value
    if origin is tuple:
        args = hint.__args__
        per_joint = len(args) == 3 and all(a is float for a in args)
        if per_joint and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * 3  # one number for all three joints, as a study's grid takes it
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected {'a number or ' if per_joint else ''}a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    raise ConfigError(f"{key}: unsupported type {hint!r}")  # pragma: no cover - programming error


def _validate(obj: Any, prefix: str) -> None:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            _validate(value, key + ".")
            continue
        rule = f.metadata.get("check")
        if rule is None:
            continue
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if rule == "positive" and not v > 0:
                raise ConfigError(f"{key}: must be positive, got {value!r}")
            if rule == "nonneg" and not v >= 0:
                raise ConfigError(f"{key}: must not be negative, got {value!r}")
            if rule == "finite" and not math.isfinite(v):
                raise ConfigError(f"{key}: must be a finite number, got {value!r}")
            lo, hi = f.metadata.get("min"), f.metadata.get("max")
            if lo is not None and v < lo:
                raise ConfigError(f"{key}: must be at least {lo:g} (the model is not valid below), got {value!r}")
            if hi is not None and v > hi:
                raise ConfigError(f"{key}: must be at most {hi:g} (the model is not valid above), got {value!r}")
            why = implausible(key, v, _default_of(f)) if key in PLAUSIBLE else None  # a value in another unit
            if why:
                raise ImplausibleValue(why, key, value)


def _default_of(f: dataclasses.Field) -> str:
    """Field ``f``'s default, as a number or a vector, for a message."""
    return format_value(f.default if f.default is not dataclasses.MISSING else f.default_factory())


def _merge(obj: Any, mapping: dict[str, Any], prefix: str) -> Any:
    hints = get_type_hints(type(obj))
    names = {f.name for f in dataclasses.fields(obj)}
    changes = {}
    for name, value in mapping.items():
        key = f"{prefix}{name}"
        if name not in names:
            raise ConfigError(f"unknown key '{key}' (known: {', '.join(sorted(names))})")
        current = getattr(obj, name)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"{key}: expected a table, got {value!r}")
            changes[name] = _merge(current, value, key + ".")
        else:
            changes[name] = _coerce(value, hints[name], key)
    return dataclasses.replace(obj, **changes)


def _check_cross(cfg: PlantConfig) -> None:
    h = cfg.hydraulics
    # the values and their unit: a supply given in bar (100) reads as below the tank's 1e5 Pa
    for low, high in (("tank_pressure", "supply_pressure"), ("cavitation_pressure", "tank_pressure"),
                      ("supply_pressure", "relief_pressure")):
        a, b = getattr(h, low), getattr(h, high)
        if not a < b:
            raise ConfigError(f"hydraulics: {low} ({a:g} Pa) must be below {high} ({b:g} Pa); pressures are "
                              "absolute pascals")
    if cfg.payload.newtons > MAX_PAYLOAD_N:
        raise ConfigError(f"payload.newtons: above the {MAX_PAYLOAD_N:g} N limit, got {cfg.payload.newtons!r}")
    if cfg.payload.schedule:
        try:
            validate_schedule(cfg.payload.schedule)
        except ValueError as exc:
            raise ConfigError(f"payload.schedule: {exc}") from None
    if cfg.sim.ctrl_dt > MAX_CTRL_DT:
        raise ConfigError(f"sim.ctrl_dt: at most {MAX_CTRL_DT:g} s (the rig runs at 0.01 s), got {cfg.sim.ctrl_dt!r}")
    if cfg.sim.ctrl_dt < cfg.sim.physics_dt:
        raise ConfigError(f"sim.ctrl_dt must be at least sim.physics_dt ({cfg.sim.physics_dt:g} s), "
                          f"got {cfg.sim.ctrl_dt!r}")
    ratio = cfg.sim.ctrl_dt / cfg.sim.physics_dt
    if abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(f"sim.ctrl_dt must be a whole multiple of sim.physics_dt ({cfg.sim.physics_dt:g} s), "
                          f"got {cfg.sim.ctrl_dt!r}")


def check_config(cfg: "PlantConfig") -> None:
    """ConfigError (a ValueError) naming the first field of ``cfg`` of the wrong type, sign or range."""
    for f in dataclasses.fields(cfg):
        section = getattr(cfg, f.name)
        if not dataclasses.is_dataclass(section) or isinstance(section, type):
            raise ConfigError(f"{f.name}: expected a {f.type} section, got {section!r}"[:300])
        hints = get_type_hints(type(section))
        for g in dataclasses.fields(section):
            # stored as a config file's value would be (a list becomes the tuple a TOML array gives)
            object.__setattr__(section, g.name, _coerce(getattr(section, g.name), hints[g.name], f"{f.name}.{g.name}"))
    _validate(cfg, "")
    _check_cross(cfg)


def plant_config(config: "PlantConfig | None", what: str = "config") -> "PlantConfig":
    """``config``, or Table 1's defaults for None; a TypeError naming ``what`` for anything else (a dict had
    raised an AttributeError deep in the plant, or, being falsy when empty, silently stood for the defaults)."""
    if config is None:
        return PlantConfig()
    if not isinstance(config, PlantConfig):
        hint = " (hydromj.params.config_from_dict builds one from a mapping)" if isinstance(config, dict) else ""
        raise TypeError(f"{what}: expected a PlantConfig (PlantConfig().replace(...) or load_config(path)), "
                        f"got {type(config).__name__}{hint}")
    return config


def config_from_dict(mapping: dict[str, Any], base: PlantConfig | None = None) -> PlantConfig:
    """Merge a nested mapping (as read from TOML) over ``base`` (default: Table 1)."""
    return _merge(plant_config(base, "base"), mapping, "")  # PlantConfig checks itself when built (check_config)


def apply_overrides(cfg: PlantConfig, overrides: dict[str, Any]) -> PlantConfig:
    """Apply dotted-key overrides such as ``{"hydraulics.bulk_modulus": 1e9}``."""
    cfg = plant_config(cfg, "cfg")
    nested: dict[str, Any] = {}
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = nested
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if dataclasses.is_dataclass(value):
            value = dataclasses.asdict(value)
        node[parts[-1]] = value
    return config_from_dict(nested, cfg)


def read_toml(path: str | Path, what: str = "file") -> dict[str, Any]:
    """Parse a TOML file; a missing, unreadable or invalid file is a one-line ConfigError."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a folder, not a TOML file")
    if path.exists() and not path.is_file():
        raise ConfigError(f"{what} {path} is not a regular file")
    if not path.is_file():
        raise ConfigError(f"{what} not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None


def load_config(path: str | Path | None = None) -> PlantConfig:
    """Table 1 defaults, with the TOML file at ``path`` (if any) read over them.

    The file may also hold a ``[controller]`` table (gains per controller), which
    is read by the CLI, not here.
    """
    if path is None:
        return PlantConfig()
    path = Path(path)
    data = read_toml(path, "config file")
    plant_sections = {f.name for f in dataclasses.fields(PlantConfig)}
    foreign = {"controller"}
    unknown = set(data) - plant_sections - foreign
    if unknown:
        raise ConfigError(
            f"{path}: unknown section '{sorted(unknown)[0]}' (known: {', '.join(sorted(plant_sections | foreign))})"
        )
    try:
        return config_from_dict({k: v for k, v in data.items() if k in plant_sections})
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def read_toml_section(path: str | Path | None, section: str) -> dict[str, Any]:
    """The raw table ``section`` of a config file (empty when absent)."""
    if path is None:
        return {}
    value = read_toml(path, "config file").get(section, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{path}: [{section}] must be a table")
    return value


def to_dict(cfg: PlantConfig) -> dict[str, Any]:
    """A JSON/TOML-friendly nested dict of ``cfg``."""
    return dataclasses.asdict(cfg)
