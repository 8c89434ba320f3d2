"""Named scenarios beyond the paper's two: the benchmark's cases and an identification multi-sine.

Each is declared once here and runs by name wherever a scenario is asked for (``--scenario step``,
``get_scenario("chirp")``, the benchmark's suite in :mod:`hydromj.studies.benchmark`). Poses and
amplitudes stay in the paper's workspace; speeds are chosen so that the steps, the pick-and-place and the
chirp ask about 9 V at most of joint 1's valve (the two ``exp`` variants ask more, on purpose).
"""

from __future__ import annotations

import math

from .events import PayloadPickup, PayloadSetDown, ToolWrench, payload_schedule_for
from .paper import SCENARIOS, Scenario, SinusoidReference
from .references import Chirp, MultiSine, PointToPoint, Step

__all__ = ["LIBRARY", "HOME"]

DEG = math.pi / 180.0
_EXP = SCENARIOS["exp"].reference
#: ``exp``'s start pose (rad), where the library's tasks start and end.
HOME = tuple(float(v) for v in _EXP(0.0).position)
_PP = PointToPoint([HOME, (20 * DEG, 30 * DEG, 50 * DEG), (-15 * DEG, 25 * DEG, 35 * DEG), HOME],
                   [3.0, 5.0, 3.0], [1.0, 1.5, 1.5, 2.0])
_CHIRP = Chirp(0.2, 20.0, 20.0, (0.1 * DEG, 0.1 * DEG, 0.5 * DEG), HOME, start_time=1.0)

LIBRARY: dict[str, Scenario] = {
    "exp_fast": Scenario("exp_fast", "exp's shape at 0.5 Hz, 20 N", SinusoidReference(
        _EXP.offset, _EXP.amplitude, _EXP.phase, math.pi), 10.0, ((0.0, 20.0),)),
    "exp_large": Scenario("exp_large", "exp's shape at twice the amplitude (joint 1 +-60 deg), 20 N",
                          SinusoidReference((0.0, 30 * DEG, 40 * DEG), (60 * DEG, 30 * DEG, 30 * DEG), _EXP.phase,
                                            _EXP.omega), 20.0, ((0.0, 20.0),)),
    "step": Scenario("step", "3 deg steps through the 3 Hz third-order filter: joint 1 at 1 s, 2 at 3 s, 3 at 5 s",
                     Step(HOME, tuple(h + 3 * DEG for h in HOME), (1.0, 3.0, 5.0), filter_hz=3.0), 7.0,
                     ((0.0, 0.0),)),
    "pick_place": Scenario("pick_place", "minimum-jerk moves through three poses; 20 N picked up 0.5 s into the "
                           "dwell at the second, set down 0.5 s into the third", _PP, _PP.total_time,
                           payload_schedule_for(_PP, [PayloadPickup(1, 20.0, 0.5), PayloadSetDown(2, 0.5)])),
    "tool_force": Scenario("tool_force", "held at exp's start, a (30, 30, -100) N step at the tool at 2 s",
                           Step(HOME, HOME, 0.0), 6.0, ((0.0, 0.0),), (ToolWrench(2.0, (30.0, 30.0, -100.0)),)),
    "chirp": Scenario("chirp", "0.1/0.1/0.5 deg chirp 0.2-20 Hz about exp's start (after 1 s at rest)", _CHIRP,
                      21.0, ((0.0, 0.0),)),
    "multisine": Scenario("multisine", "Schroeder multi-sine 0.1-3.2 Hz (6 octaves), 0.4 deg a tone, for "
                          "identification", MultiSine.schroeder([0.1 * 2 ** i for i in range(6)], 0.4 * DEG, HOME),
                          20.0, ((0.0, 0.0),)),
}
