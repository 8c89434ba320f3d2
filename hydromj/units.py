"""The SI units of the plant's hydraulic parameters, and the range a value in each plausibly lies in.

Table 1 mixes bar, cm^2 and L/min, and a value converted wrongly ran and then failed far from its cause: a bulk
modulus in GPa (1.25) diverged at 0.84 s blaming joint 1, areas all in cm^2 diverged at 0.01 s, a leakage
coefficient's mantissa lost tracking; a supply in bar was refused as out of order with the tank's pressure, a
key the user had not set. :mod:`hydromj.params` refuses a value outside its field's range here as given
in another unit, wherever a configuration is built; a fit's bounds stay inside the ranges
(:mod:`hydromj.analysis.identify.parameters`). The ranges are wide enough for any rig's actuators and oil, and
each lies a factor of 1e3 or more from the same value in the unit it is most often mistaken for.
"""

from __future__ import annotations

PLAUSIBLE_AREA = (1e-7, 1.0)            # m^2 (m^3/rad on a rotary actuator): a 0.36 mm to 1.1 m bore
PLAUSIBLE_VOLUME = (1e-9, 1.0)          # m^3: 1 mm^3 to 1000 litres
PLAUSIBLE_FLOW_GAIN = (1e-12, 1e-5)     # m^3/(s V sqrt(Pa)): Table 1's 2.2e-8-3.5e-8
PLAUSIBLE_LEAKAGE = (0.0, 1e-7)         # m^3/(s Pa): Table 1's 1.5e-11-2e-10; no lower end (a fit may reach 0)
PLAUSIBLE_BULK_MODULUS = (1e7, 1e11)    # Pa: oil with entrained air (1e8) to steel (1.6e11); Table 1's 1.25e9
PLAUSIBLE_SUPPLY = (1e5, 1e9)           # Pa absolute: 1 bar to 10 kbar (supply and relief; Table 1's 100 bar)
PLAUSIBLE_TANK = (1e4, 1e8)             # Pa absolute: 0.1 bar to 1 kbar (the default 3 bar)
PLAUSIBLE_CAVITATION = (10.0, 1e7)      # Pa absolute: gas release well below the tank (the default 0.01 bar)

_AREA_UNIT = "m^2 (m^3/rad on joints 1-2)"
_FLOW_GAIN_UNIT = "m^3/(s V sqrt(Pa))"
#: "section.field" -> ((low, high), unit).
PLAUSIBLE: dict[str, tuple[tuple[float, float], str]] = {
    "hydraulics.head_area": (PLAUSIBLE_AREA, _AREA_UNIT),
    "hydraulics.rod_area": (PLAUSIBLE_AREA, _AREA_UNIT),
    "hydraulics.head_volume0": (PLAUSIBLE_VOLUME, "m^3"),
    "hydraulics.rod_volume0": (PLAUSIBLE_VOLUME, "m^3"),
    "hydraulics.flow_gain_head": (PLAUSIBLE_FLOW_GAIN, _FLOW_GAIN_UNIT),
    "hydraulics.flow_gain_rod": (PLAUSIBLE_FLOW_GAIN, _FLOW_GAIN_UNIT),
    "hydraulics.leakage_coeff": (PLAUSIBLE_LEAKAGE, "m^3/(s Pa)"),
    "hydraulics.bulk_modulus": (PLAUSIBLE_BULK_MODULUS, "Pa"),
    "hydraulics.supply_pressure": (PLAUSIBLE_SUPPLY, "Pa (absolute)"),
    "hydraulics.relief_pressure": (PLAUSIBLE_SUPPLY, "Pa (absolute)"),
    "hydraulics.tank_pressure": (PLAUSIBLE_TANK, "Pa (absolute)"),
    "hydraulics.cavitation_pressure": (PLAUSIBLE_CAVITATION, "Pa (absolute)"),
}


def format_value(value) -> str:
    """A field's value for a message: a number, or a vector as its numbers joined by "/" (``2e-10/1.5e-10/1.5e-11``)."""
    return "/".join(f"{v:g}" for v in value) if isinstance(value, (list, tuple)) else f"{value:g}"


def plausible_range(dotted: str) -> tuple[float, float] | None:
    """The range a value of the field ``dotted`` (``"hydraulics.bulk_modulus"``) plausibly lies in, or None."""
    entry = PLAUSIBLE.get(dotted)
    return None if entry is None else entry[0]


def implausible(dotted: str, value: float, default: str) -> str | None:
    """Why ``value`` of the field ``dotted`` looks given in another unit (``default``: the field's default, as text
    for the message), or None where it is plausible; zero, where a field allows it, always is."""
    entry = PLAUSIBLE.get(dotted)
    if entry is None or value == 0:
        return None
    (low, high), unit = entry
    if low <= value <= high:
        return None
    return (f"{dotted}: {value:g} is outside {low:g} to {high:g}, the plausible range in {unit}; the default is "
            f"{default}: is it in another unit?")


def implausible_scale(given: str, dotted: str, value) -> str:
    """The refusal of a factor (``given``: e.g. ``"leakage_scale = 1000"``) that makes the field ``dotted``
    ``value``, outside its plausible range: said as the factor the user gave, not as a value in another unit."""
    (low, high), unit = PLAUSIBLE[dotted]
    values = list(value) if isinstance(value, (list, tuple)) else [value]
    which = "a smaller" if any(v > high for v in values) else "a larger"
    return (f"{given} makes {dotted} {format_value(value)}, outside {low:g} to {high:g}, the plausible range in "
            f"{unit}: use {which} scale")


__all__ = ["PLAUSIBLE", "PLAUSIBLE_AREA", "PLAUSIBLE_BULK_MODULUS", "PLAUSIBLE_FLOW_GAIN", "PLAUSIBLE_LEAKAGE",
           "PLAUSIBLE_VOLUME", "PLAUSIBLE_SUPPLY", "PLAUSIBLE_TANK", "PLAUSIBLE_CAVITATION", "format_value",
           "implausible", "implausible_scale", "plausible_range"]
