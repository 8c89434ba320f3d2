"""hydromj.params: Table 1 defaults, TOML overrides, one-line errors naming the key."""

from __future__ import annotations

import re

import numpy as np
import pytest

from hydromj.params import BAR, ConfigError, PlantConfig, config_from_dict, load_config, read_toml_section
from hydromj.params import FrictionParams, HydraulicParams, SimParams


def write(tmp_path, text: str):
    path = tmp_path / "cfg.toml"
    path.write_text(text)
    return path


def test_defaults_are_table_1_and_section_4():
    cfg = PlantConfig()
    a, h = cfg.arm, cfg.hydraulics
    assert a.link_masses == (5.0, 5.0, 5.0)
    assert (a.l1, a.l2, a.l3, a.gravity) == (0.1, 0.5, 0.2, 9.81)
    assert (a.d0, a.d1, a.d2) == (0.2453, 0.2471, 0.036)
    assert h.head_area == (15e-4, 15e-4, 15e-4)
    assert h.rod_area == (15e-4, 15e-4, 1e-3)
    assert h.flow_gain_head == (2.16e-8, 2.16e-8, 3.5e-8)
    assert h.flow_gain_rod == (2.16e-8, 2.16e-8, 3.5e-8)
    assert h.supply_pressure == 100 * BAR and h.tank_pressure == 3 * BAR
    assert h.bulk_modulus == 1.25e9
    assert h.leakage_coeff == pytest.approx((20e-11, 15e-11, 1.5e-11), rel=1e-12)  # eq 48
    assert cfg.friction.enabled and cfg.friction.viscous == (4.0, 4.0, 4.0)  # eq 47
    assert cfg.friction.coulomb == (4.0, 4.0, 4.0)
    assert cfg.leakage.enabled
    assert cfg.sim.physics_dt == 1e-4
    assert h.valve_limit == 0.0  # saturation off by default
    assert load_config(None) == cfg


def test_toml_overrides_only_what_it_names(tmp_path):
    path = write(tmp_path, """
[hydraulics]
bulk_modulus = 1.0e9
head_volume0 = [1e-3, 2e-3, 5e-5]

[friction]
enabled = false

[payload]
newtons = 20          # an int-valued float is fine too

[controller]          # foreign tables are ignored here
kind = "pid"
""")
    cfg = load_config(path)
    assert cfg.hydraulics.bulk_modulus == 1.0e9
    assert cfg.hydraulics.head_volume0 == (1e-3, 2e-3, 5e-5)
    assert cfg.friction.enabled is False
    assert cfg.payload.newtons == 20.0 and isinstance(cfg.payload.newtons, float)
    default = PlantConfig()
    assert cfg.arm == default.arm and cfg.sim == default.sim
    assert cfg.hydraulics.supply_pressure == default.hydraulics.supply_pressure
    assert read_toml_section(path, "controller") == {"kind": "pid"}


def test_replace_with_dotted_keys():
    cfg = PlantConfig().replace(**{"payload.newtons": 20, "leakage.enabled": False})
    assert cfg.payload.newtons == 20.0 and cfg.leakage.enabled is False
    with pytest.raises(ConfigError, match="payload.newton"):
        PlantConfig().replace(**{"payload.newton": 20})


@pytest.mark.parametrize("text, key", [
    ("[hydraulics]\nbulk_modulu = 1e9\n", "hydraulics.bulk_modulu"),            # typo in a key
    ("[hydraulic]\nbulk_modulus = 1e9\n", "hydraulic"),                         # typo in a section
    ("[hydraulics]\nbulk_modulus = \"1e9\"\n", "hydraulics.bulk_modulus"),      # wrong type
    ("[friction]\nenabled = 1\n", "friction.enabled"),                          # int is not a bool
    ("[arm]\nl2 = true\n", "arm.l2"),                                           # bool is not a number
    ("[hydraulics]\nhead_area = [1e-3, 1e-3]\n", "hydraulics.head_area"),       # wrong length
    ("[hydraulics]\nhead_area = true\n", "hydraulics.head_area"),               # neither a number nor a list
    ("[arm]\nl2 = -0.5\n", "arm.l2"),                                           # wrong sign
    ("[hydraulics]\nleakage_coeff = [1e-11, -1e-11, 0]\n", "hydraulics.leakage_coeff"),
    ("[friction]\nviscous = [4, 4, -4]\n", "friction.viscous"),
    ("[payload]\nnewtons = -20\n", "payload.newtons"),
    ("[hydraulics]\nbulk_modulus = 0\n", "hydraulics.bulk_modulus"),            # positive, not >= 0
    ("[hydraulics]\nbulk_modulus = nan\n", "hydraulics.bulk_modulus"),
    ("[arm]\nd0 = [1]\n", "arm.d0"),
    ("[hydraulics]\ntank_pressure = 2e7\n", "tank_pressure"),                   # above supply
])
def test_bad_values_are_one_line_errors_naming_the_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, text))
    message = str(info.value)
    assert key in message
    assert "\n" not in message


@pytest.mark.parametrize("text, words", [
    ("[hydraulics]\nsupply_pressure = 100.0\n",                        # bar where pascals are meant
     "hydraulics.supply_pressure: 100 is outside 100000 to 1e+09, the plausible range in Pa (absolute); the "
     "default is 1e+07: is it in another unit?"),
    ("[hydraulics]\nsupply_pressure = 100.0\ntank_pressure = 3\n", "hydraulics.supply_pressure: 100 is outside"),
    ("[hydraulics]\ntank_pressure = 500.0\n", "hydraulics.tank_pressure: 500 is outside 10000 to 1e+08"),
    ("[hydraulics]\nrelief_pressure = 150.0\n", "hydraulics.relief_pressure: 150 is outside"),
    ("[hydraulics]\ntank_pressure = 2e6\ncavitation_pressure = 5e6\n",  # each plausible, out of order
     "cavitation_pressure (5e+06 Pa) must be below tank_pressure (2e+06 Pa); pressures are absolute pascals"),
    ("[hydraulics]\nsupply_pressure = 1.5e7\nrelief_pressure = 1.2e7\n",
     "supply_pressure (1.5e+07 Pa) must be below relief_pressure (1.2e+07 Pa)"),
])
def test_pressures_out_of_order_give_their_values_and_unit(tmp_path, text, words):
    """A supply given in bar named only tank_pressure, a key the user never set, with no values (a new user's try);
    then a supply of 100 with a tank of 3 (both in bar) blamed cavitation_pressure. A pressure in another unit is
    refused as itself; the order is checked among plausible values."""
    with pytest.raises(ConfigError, match=re.escape(words)):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize("key, value, unit", [
    ("bulk_modulus", 1.25, "Pa"),                          # GPa
    ("head_area", [15.0, 15.0, 15.0], "m^2"),              # cm^2
    ("rod_area", 10.0, "m^2"),
    ("head_volume0", [2370.0, 2370.0, 66.7], "m^3"),       # cm^3
    ("rod_volume0", 44.2, "m^3"),                          # cm^3
    ("flow_gain_head", 2.16, "m^3/(s V sqrt(Pa))"),        # the mantissa alone
    ("flow_gain_rod", 3.5e-2, "m^3/(s V sqrt(Pa))"),
    ("leakage_coeff", [2.0, 1.5, 0.15], "m^3/(s Pa)"),
])
def test_a_value_in_another_unit_is_refused_at_every_door_naming_the_si_unit(tmp_path, key, value, unit):
    """Table 1 mixes bar, cm^2 and L/min: a bulk modulus in GPa ran and diverged at 0.84 s blaming joint 1, areas all
    in cm^2 passed the plant's probe and diverged at t = 0.01 s, a leakage coefficient's mantissa lost tracking (a
    new user's try). Each is refused where it is read, the file, the mapping and PlantConfig.replace alike, naming
    the SI unit and the default value."""
    text = f"[hydraulics]\n{key} = {value}\n"
    doors = (lambda: load_config(write(tmp_path, text)), lambda: config_from_dict({"hydraulics": {key: value}}),
             lambda: PlantConfig().replace(**{f"hydraulics.{key}": value}))
    for door in doors:
        with pytest.raises(ConfigError, match=rf"hydraulics\.{key}: .* is outside .*the plausible range in "
                                              rf"{re.escape(unit)}[^;]*; the default is .*another unit\?"):
            door()
    # no leakage at all, or as little as a fit may reach on its way to none, is plausible
    for tiny in (0.0, 1e-20):
        assert config_from_dict({"hydraulics": {"leakage_coeff": [tiny] * 3}}).hydraulics.leakage_coeff == (tiny,) * 3


def test_a_fit_stays_inside_the_plausible_ranges():
    """identify's bounds are multiples of the start (bulk modulus 0.1-10x): from a plausible start near the range's
    end they would have tried plants the config refuses."""
    from hydromj.analysis.identify.parameters import parse_parameters
    from hydromj.units import PLAUSIBLE_BULK_MODULUS, PLAUSIBLE_LEAKAGE

    base = PlantConfig().replace(**{"hydraulics.bulk_modulus": 5e10, "hydraulics.leakage_coeff": 2e-8})
    ps = parse_parameters("hydraulics.bulk_modulus,hydraulics.leakage_coeff[2]", base)
    upper = [p.upper for p in ps.parameters]
    assert upper == [PLAUSIBLE_BULK_MODULUS[1], PLAUSIBLE_LEAKAGE[1]]
    assert ps.parameters[1].lower == 0.0  # a leak-free fit stays possible
    ps.config(ps.upper)  # the corners the fit may reach are plants the config takes
    ps.config(ps.lower)
    ps.config(np.array([0.5, 1e-9]))  # on its way to no leak (a lower end of 1e-16 had raised here)


def test_one_number_for_a_per_joint_key_is_all_three_joints_at_every_door(tmp_path):
    """A config file refused coulomb = 12.0 (expected a list) while a study's grid took it for all three joints
    (a new user's try): one rule at every door, the file, the dict and PlantConfig.replace."""
    from hydromj.studies.spec import study_from_dict

    filed = load_config(write(tmp_path, "[friction]\ncoulomb = 12.0\n[hydraulics]\nvalve_null_offset = -0.05\n"))
    assert filed.friction.coulomb == (12.0, 12.0, 12.0) and filed.hydraulics.valve_null_offset == (-0.05,) * 3
    assert PlantConfig().replace(**{"friction.coulomb": 12}).friction.coulomb == (12.0, 12.0, 12.0)
    from hydromj.studies.plan import plan

    study = study_from_dict({"controllers": ["pid"], "scenario": "exp", "duration": 2.0,
                             "grid": {"friction.coulomb": [12.0]}})
    assert tuple(plan(study)[0].config["friction"]["coulomb"]) == filed.friction.coulomb
    for text, words in (("[friction]\ncoulomb = -1.0\n", "friction.coulomb: must not be negative"),
                        ("[friction]\ncoulomb = \"12\"\n", "friction.coulomb: expected a number or a list"),
                        ("[friction]\nenabled = 1\n", "friction.enabled: expected true or false")):
        with pytest.raises(ConfigError, match=re.escape(words)):
            load_config(write(tmp_path, text))


def test_broken_toml_is_a_one_line_config_error(tmp_path):
    path = write(tmp_path, "[hydraulics\nbulk_modulus = 1e9\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and "TOML" in message


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")


def test_a_table_where_a_value_is_expected_and_vice_versa():
    with pytest.raises(ConfigError, match="arm"):
        config_from_dict({"arm": 3})
    with pytest.raises(ConfigError, match="arm.l2"):
        config_from_dict({"arm": {"l2": {"x": 1}}})


def test_payload_schedule_is_checked():
    cfg = config_from_dict({"payload": {"schedule": [[0, 0], [2, 20.0]]}})
    assert cfg.payload.schedule == ((0.0, 0.0), (2.0, 20.0))
    with pytest.raises(ConfigError, match="payload.schedule"):
        config_from_dict({"payload": {"schedule": [[2, 0], [1, 20.0]]}})
    with pytest.raises(ConfigError, match=r"payload.schedule: item \[0.0, -1.0\]"):
        config_from_dict({"payload": {"schedule": [[0, -1]]}})
    with pytest.raises(ConfigError, match="start at time 0"):
        config_from_dict({"payload": {"schedule": [[5, 20.0]]}})


@pytest.mark.parametrize("build, field_name", [
    (lambda: PlantConfig(hydraulics=HydraulicParams(bulk_modulus=-1.0)), "hydraulics.bulk_modulus"),
    (lambda: PlantConfig(hydraulics=HydraulicParams(head_area=(0.0, 1e-3, 1e-3))), "hydraulics.head_area"),
    (lambda: PlantConfig(hydraulics=HydraulicParams(supply_pressure=float("nan"))), "hydraulics.supply_pressure"),
    (lambda: PlantConfig(hydraulics=HydraulicParams(supply_pressure=1e30, relief_pressure=1e31)),
     "hydraulics.supply_pressure"),
    (lambda: PlantConfig(sim=SimParams(ctrl_dt=1.0)), "sim.ctrl_dt"),
    (lambda: PlantConfig(sim=SimParams(physics_dt=1e-300)), "sim.physics_dt"),
    (lambda: PlantConfig(friction=FrictionParams(enabled=1)), "friction.enabled"),
    (lambda: PlantConfig(hydraulics=HydraulicParams(head_area=(1e-3, 1e-3))), "hydraulics.head_area"),
])
def test_a_config_built_directly_is_checked_as_a_file_is(build, field_name):
    """Issue 20 item 9: PlantConfig(...) with a negative bulk modulus, zero areas, NaN supply or ctrl_dt = 1 ran."""
    with pytest.raises(ValueError, match=field_name.replace(".", r"\.")):
        build()


def test_physics_dt_far_too_small_is_one_line_from_a_file(tmp_path):
    path = tmp_path / "dt.toml"
    path.write_text("[sim]\nphysics_dt = 1e-300\n")
    with pytest.raises(ConfigError, match="physics_dt: must be at least 1e-06"):
        load_config(path)


def test_a_list_in_the_api_is_taken_as_a_config_file_takes_it():
    """`PlantConfig(arm=ArmParams(link_masses=[5, 5, 5]))` raised a TypeError deep in the checks where a
    TOML array is accepted: the API now stores what the file would (a tuple) and refuses a bad entry as
    a config file does (ConfigError naming the key)."""
    from hydromj.params import ArmParams, ConfigError

    assert PlantConfig(arm=ArmParams(link_masses=[5.0, 5.0, 5.0])).arm.link_masses == (5.0, 5.0, 5.0)
    with pytest.raises(ConfigError, match=r"arm.link_masses\[2\]"):
        PlantConfig(arm=ArmParams(link_masses=[5.0, 5.0, "x"]))


@pytest.mark.parametrize("schedule", [[(0, True)], [(0.0, "5")], [(True, 0.0)]])
def test_a_schedule_of_bools_or_strings_is_refused_as_the_config_refuses_them(schedule):
    """float(True) and float("5") read as 1 N and 5 N at the API's door, where a config file refuses both."""
    from hydromj.params import validate_schedule

    with pytest.raises(ValueError, match=r"expected \[time_s, newtons\] pairs"):
        validate_schedule(schedule)
    with pytest.raises(ConfigError):
        PlantConfig().replace(**{"payload.schedule": schedule})
