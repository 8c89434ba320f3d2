"""examples/first_reversal.py: joint 3's misses of item 5's 0.7x at Coulomb x3 are set by the first velocity
reversal, which the load estimator reaches with the wrong split of mass and friction and neither controller has
seen (docs/results.md, issue 18 item 5), measured through the plant."""

from __future__ import annotations

from script_helpers import load_example


def test_the_first_reversal_sets_joint_3s_miss_and_the_estimators_split_sets_it():
    example = load_example("first_reversal")
    row = example.measure(plants=("Coulomb x3, 20 N",))["Coulomb x3, 20 N"]
    (bsmc, bsmc_late), (absmc, absmc_late) = row["bsmc"], row["absmc"]
    # the first reversal is most of BSMC's squared error after 1 s, and there ABSMC misses 0.7x; after it, it meets it
    assert bsmc > 1.5 * bsmc_late
    assert absmc > 0.7 * bsmc and absmc_late < 0.6 * bsmc_late
    # the load estimator reaches it with too little Coulomb torque and too much mass (the plant: 12 N m, 2.04 kg)
    mass, coulomb = row["estimate"]
    assert coulomb < 0.85 * 12.0 and mass > 1.5 * 2.04
    # told the plant's payload and friction, both controllers' joint 3 halves over the run, and ABSMC meets 0.7x
    assert row["bsmc, oracle"][0] < 0.55 * bsmc and row["absmc, oracle"][0] < 0.4 * absmc
    assert row["absmc, oracle"][0] < 0.6 * row["bsmc, oracle"][0]
