"""State estimation in the controllers' measurement path: what a rig puts between its sensors and its loops.

A rig's encoder reports whole counts and its pressure transducers carry noise. Fed raw to the
sampled-data loops, the count steps (0.0015 rad is 0.086 deg, 500 times the ideal-sensor error) reach
the valve through gains of 600-900 V/rad, so the command reverses on about half the steps and the
oil columns ring. :class:`MeasurementFilter` is the textbook answer for the sensors a rig has:

- **positions: a complementary filter** (the position encoder at low frequency, the integrated velocity
  signal at high frequency)::

      q_pred   = q_hat + dt (qd[k-1] + qd[k]) / 2        (trapezoid: the velocity between the samples)
      q_hat    = q_pred + L (q_enc - q_pred),   L = 1 - exp(-2 pi f_q dt)

  The velocity channel (a tachometer, or the encoder differenced at the rig's counter rate) is
  integrated between the samples, so the estimate follows the motion without lag; the encoder only
  corrects its drift, through a first-order filter of bandwidth ``f_q``. Quantisation noise (q/sqrt(12)
  when the arm moves) reaches the estimate reduced by sqrt(L / (2 - L)); the velocity signal's noise is
  integrated (a random walk the encoder bounds). It is the steady-state Kalman filter of the model
  q' = qd_meas + w with the encoder as measurement, its gain set by the bandwidth instead of noise
  covariances that a quantiser does not have.
- **pressures: a first-order low-pass** of bandwidth ``f_p``. The pressures enter the sampled-data
  loops only through the valve gain F2 (sqrt of the pressure drops) and the desired-force bookkeeping:
  slowly, so a low-pass costs no stability and keeps the noise out of F2.
- velocities pass through unless their noise is set, then the same low-pass as the pressures.

Ideal sensors (all zero in ``[sensors]``) get no filter at all, so the ideal-sensor numbers and the
compiled loop are those of the controllers alone. The controller knows its sensors' data sheet
(encoder counts, noise levels): the nominal model carries it (:class:`~hydromj.params.SensorParams`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..measurements import Measurements
from ..params import SensorParams

__all__ = ["MeasurementFilter", "filter_for"]


def _gain(hz: float, dt: float) -> float:
    """The per-sample gain of a first-order filter of bandwidth ``hz`` sampled every ``dt``."""
    return 1.0 - math.exp(-2.0 * math.pi * hz * dt) if hz > 0 else 1.0


class MeasurementFilter:
    """Complementary position filter and pressure (and velocity) low-pass; see the module docstring.

    Parameters
    ----------
    dt:
        The control period (s): one :meth:`update` per period.
    position_hz:
        Bandwidth of the encoder's correction of the integrated velocity (Hz).
    pressure_hz:
        Bandwidth of the pressure low-pass (Hz); also the velocity low-pass when ``filter_velocity``.
    filter_velocity:
        Low-pass the velocity signal too (its noise is set).
    """

    def __init__(self, dt: float, position_hz: float, pressure_hz: float, filter_velocity: bool = False):
        if not (dt > 0 and position_hz > 0 and pressure_hz > 0):
            raise ValueError("the measurement filter needs dt, position_hz and pressure_hz > 0")
        self.dt = float(dt)
        self.position_gain = _gain(position_hz, dt)
        self.pressure_gain = _gain(pressure_hz, dt)
        self.filter_velocity = bool(filter_velocity)
        self.reset()

    def reset(self) -> None:
        """Forget the estimate: the next update starts it on its measurement."""
        self._q = self._qd = self._p1 = self._p2 = None

    def update(self, m: Measurements) -> Measurements:
        """The estimate at this instant from this instant's measurements."""
        qd = np.asarray(m.joint_velocities, dtype=float)
        if self._q is None:
            self._q = np.array(m.joint_positions, dtype=float)
            self._qd = qd.copy()
            self._p1 = np.array(m.head_pressures, dtype=float)
            self._p2 = np.array(m.rod_pressures, dtype=float)
        else:
            if self.filter_velocity:
                qd = self._qd + self.pressure_gain * (qd - self._qd)
            predicted = self._q + 0.5 * self.dt * (self._qd + qd)
            self._q = predicted + self.position_gain * (m.joint_positions - predicted)
            self._qd = qd
            a = self.pressure_gain
            self._p1 = self._p1 + a * (m.head_pressures - self._p1)
            self._p2 = self._p2 + a * (m.rod_pressures - self._p2)
        return dataclasses.replace(m, joint_positions=self._q.copy(), joint_velocities=self._qd.copy(),
                                   head_pressures=self._p1.copy(), rod_pressures=self._p2.copy())


def filter_for(sensors: SensorParams, dt: float, params: dict) -> MeasurementFilter | None:
    """The filter a controller with preset ``params`` puts behind ``sensors``, or None.

    None where the sensors are ideal or the preset has no ``estimator`` (or sets it to 0), as
    Table 2's presets do.
    """
    ideal = sensors.encoder_resolution == 0.0 and sensors.velocity_noise == 0.0 and sensors.pressure_noise == 0.0
    if ideal or not float(params.get("estimator", 0.0)):
        return None
    return MeasurementFilter(dt, float(params["estimator_position_hz"]), float(params["estimator_pressure_hz"]),
                             filter_velocity=sensors.velocity_noise > 0.0)
