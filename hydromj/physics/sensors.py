"""Sensor models between the plant and the controller: encoder quantisation and seeded noise.

Off by default (ideal sensors). The noise comes from a ``numpy.random.Generator``
seeded per run, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..measurements import Measurements
from ..params import SensorParams


class Sensors:
    """Turns the plant's true state into what the rig's sensors report."""

    def __init__(self, params: SensorParams, rng: np.random.Generator):
        self.params = params
        self.rng = rng
        self.ideal = (params.encoder_resolution == 0.0 and params.velocity_noise == 0.0
                      and params.pressure_noise == 0.0)

    def read(self, true: Measurements) -> Measurements:
        """The measured values: positions rounded to encoder counts, Gaussian noise on velocities and pressures."""
        if self.ideal:
            return true
        p = self.params
        q = true.joint_positions
        if p.encoder_resolution > 0.0:
            q = np.round(q / p.encoder_resolution) * p.encoder_resolution
        qd, p1, p2 = true.joint_velocities, true.head_pressures, true.rod_pressures
        if p.velocity_noise > 0.0:
            qd = qd + self.rng.normal(0.0, p.velocity_noise, 3)
        if p.pressure_noise > 0.0:
            noise = self.rng.normal(0.0, p.pressure_noise, 6)
            p1, p2 = p1 + noise[:3], p2 + noise[3:]
        return dataclasses.replace(true, joint_positions=q, joint_velocities=qd, head_pressures=p1, rod_pressures=p2)
