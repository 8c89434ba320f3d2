"""hydromj.units: each hydraulic field's plausible range holds Table 1's value and refuses it in the unit it is
most often mistaken for."""

from __future__ import annotations

import pytest

from hydromj.params import PlantConfig
from hydromj.units import PLAUSIBLE, implausible, plausible_range

#: (field, the factor a common wrong unit multiplies the SI value by)
MISTAKES = [
    ("hydraulics.head_area", 1e4), ("hydraulics.rod_area", 1e4),              # cm^2
    ("hydraulics.head_volume0", 1e6), ("hydraulics.rod_volume0", 1e6),        # cm^3
    ("hydraulics.bulk_modulus", 1e-9), ("hydraulics.bulk_modulus", 1e-5),     # GPa, bar
    ("hydraulics.flow_gain_head", 1e8), ("hydraulics.flow_gain_rod", 1e8),    # the mantissa of 2.16e-8
    ("hydraulics.leakage_coeff", 1e11), ("hydraulics.leakage_coeff", 6e9),    # the mantissa, L/(min bar)
    ("hydraulics.supply_pressure", 1e-5), ("hydraulics.supply_pressure", 1e-6),  # bar, MPa
    ("hydraulics.relief_pressure", 1e-5), ("hydraulics.tank_pressure", 1e-5),    # bar
    ("hydraulics.tank_pressure", 1e-6), ("hydraulics.cavitation_pressure", 1e-5),  # MPa, bar
]


def _default(dotted):
    section, name = dotted.split(".")
    value = getattr(getattr(PlantConfig(), section), name)
    return value if isinstance(value, tuple) else (value,)


@pytest.mark.parametrize("dotted", sorted(PLAUSIBLE))
def test_the_default_is_plausible(dotted):
    assert all(implausible(dotted, v, "d") is None for v in _default(dotted))
    assert plausible_range(dotted) == PLAUSIBLE[dotted][0]


@pytest.mark.parametrize("dotted, factor", MISTAKES)
def test_the_default_in_a_mistaken_unit_is_not(dotted, factor):
    for v in _default(dotted):
        why = implausible(dotted, v * factor, "d")
        assert why is not None and why.startswith(f"{dotted}: ") and why.endswith("is it in another unit?")


def test_zero_is_always_plausible_and_unknown_fields_have_no_range():
    assert implausible("hydraulics.leakage_coeff", 0.0, "d") is None
    assert plausible_range("friction.coulomb") is None and implausible("friction.coulomb", 1e30, "d") is None


def test_a_value_for_a_message_is_a_number_or_its_numbers_joined():
    from hydromj.units import format_value

    assert format_value(1.25e9) == "1.25e+09" and format_value((2e-10, 1.5e-10, 1.5e-11)) == "2e-10/1.5e-10/1.5e-11"
    assert format_value([1.0, 2.0]) == "1/2"
