"""hydromj.controllers.absmc_presets: Table 2's ABSMC gains (the paper's form), Section 4.2's, and the
sampled-data form's, as the controller runs them."""

from __future__ import annotations

import numpy as np
import pytest

from hydromj.controllers import ABSMC, BSMC, make_controller
from hydromj.controllers.absmc_presets import PAPER_ADAPT, PAPER_EXP_ADAPT, SAMPLED_ADAPT
from hydromj.controllers.bsmc import PAPER_BSMC, PAPER_EXP_BSMC
from hydromj.controllers.nominal import NominalModel
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig

NOM = NominalModel.from_config(PlantConfig())


def test_paper_preset_holds_table2():
    p = ABSMC.PRESETS["paper"]
    assert (p["gamma_w1"], p["lambda_w1"], p["gamma_m1"], p["lambda_m1"], p["gamma_s1"], p["lambda_s1"]) == \
        (2.0, 2.2e-3, 10.0, 1e-6, 1e-6, 1e-5)
    assert (p["gamma_w2"], p["lambda_w2"], p["gamma_m2"], p["lambda_m2"], p["gamma_s2"], p["lambda_s2"]) == \
        (2e-3, 4.4e-3, 10.0, 1e-6, 1e-6, 1e-5)
    assert p["eps1"] == (0.02, 1e-4, 1e-4) and p["eps2"] == (1.0, 1.0, 1.0)
    assert p["eps1_ratio"] == p["eps2_ratio"] == 1e-2
    assert p["gamma_eta1"] == p["gamma_eta2"] == 6e3
    assert p["kappa1"] == (40.0, 40.0, 28.0) and p["kappa2"] == (0.2, 0.2, 0.14)
    for k in ("lam1", "lam2", "k1", "k2", "eta1", "eta2"):   # Remark 3: inherited from BSMC
        assert p[k] == BSMC.PRESETS["paper"][k]


def test_section_4_2s_gains_are_table_2s_but_the_switching_gains():
    """Section 4.2 runs Table 2's ABSMC with Gamma41 = Gamma42 = 5e3 (and eta1-hat projected onto [5, 10], the
    projection docs/paper-notes.md adds); nothing else differs."""
    changed = {k for k in PAPER_ADAPT if not np.array_equal(PAPER_ADAPT[k], PAPER_EXP_ADAPT[k])}
    assert changed == {"gamma_eta1", "gamma_eta2", "eta1_min", "eta1_max"}
    assert (PAPER_EXP_ADAPT["gamma_eta1"], PAPER_EXP_ADAPT["gamma_eta2"]) == (5e3, 5e3)
    assert ABSMC.PRESETS["paper-exp"] == {**PAPER_EXP_BSMC, **PAPER_EXP_ADAPT}
    assert ABSMC.PRESETS["paper"] == {**PAPER_BSMC, **PAPER_ADAPT}


def test_every_preset_sets_every_gain_and_the_controller_takes_each():
    """One key set for the three (a key one lacks would be a gain that preset cannot take), and each key is a
    parameter the controller accepts when given."""
    # eta2 is BSMC's torque-loop switching gain (its presets' key), which the sampled form turns off
    assert set(PAPER_ADAPT) == set(PAPER_EXP_ADAPT) == set(SAMPLED_ADAPT) - {"eta2"}
    assert "eta2" in BSMC.PRESETS["tuned-10ms"]
    for key, value in SAMPLED_ADAPT.items():
        make_controller("absmc", NOM, 1e-2, **{key: value})


@pytest.mark.parametrize("preset, moves", [("paper", False), ("paper-exp", False), ("tuned-10ms", True)])
def test_only_the_sampled_form_has_a_direction_offset(preset, moves):
    """Driven through a velocity reversal of joint 1 (1 mrad off the reference), the paper's forms keep b at
    zero (the direction offset is not in the paper) and the sampled-data form learns it."""
    c = make_controller("absmc", NOM, 1e-2, preset=preset)
    position = 0.0
    for k in range(200):
        velocity = -0.1 + 0.08 * k * 1e-2
        position += velocity * 1e-2
        ref = Reference(np.array([position, 0.5, 0.9]), np.array([velocity, 0.0, 0.0]), np.array([0.08, 0.0, 0.0]))
        c.step(k * 1e-2, ref, Measurements(k * 1e-2, ref.position + 1e-3, ref.velocity,
                                           np.full(3, 40e5), np.full(3, 35e5)))
    assert (c.direction_offset[0] != 0.0) == moves and c.direction_offset[2] == 0.0
