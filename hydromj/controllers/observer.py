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
- **the encoder's count interval** (joints 1-2 of the tuned presets, ``estimator_count_interval``): a
  count n says only that q lies in [n - 1/2, n + 1/2] counts. The first-order correction above pulls the
  prediction toward the interval's centre, so the quantiser's sawtooth, low-passed, stays in the
  estimate: 0.0016-0.0019 deg RMS on joint 1 of ``exp`` 20 N with the README's encoder, ten times the
  loops' own error, and which controller came out ahead depended on how its path met the count grid
  (docs/paper-notes.md). Where this is on, the prediction is instead projected onto the count's
  interval (the set-membership update: a prediction the count does not contradict is kept, one
  outside is moved to the interval's nearest edge), and inside the interval a slow pull toward its
  centre (``estimator_dwell_hz``) bounds the integrated velocity's drift over a long dwell::

      q_hat = clip(q_pred, q_enc - res/2, q_enc + res/2)      (q_pred outside the interval)
      q_hat = q_pred + L_d (q_enc - q_pred),   L_d = 1 - exp(-2 pi f_d dt)   (inside)

  The counts' edges then carry the information (a crossing the prediction did not make, or made early,
  corrects it), not their centres.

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
    count_interval:
        Per joint, the encoder's resolution (rad per count) where the estimate is projected onto the
        count's interval (module docstring); None or a negative entry: the first-order correction.
    dwell_hz:
        Bandwidth of the pull toward the count's centre inside its interval (Hz; 0: none).
    """

    def __init__(self, dt: float, position_hz: float, pressure_hz: float, filter_velocity: bool = False,
                 count_interval=None, dwell_hz: float = 0.0):
        if not (dt > 0 and position_hz > 0 and pressure_hz > 0):
            raise ValueError("the measurement filter needs dt, position_hz and pressure_hz > 0")
        if not dwell_hz >= 0:
            raise ValueError("the measurement filter needs dwell_hz >= 0")
        self.dt = float(dt)
        self.position_gain = _gain(position_hz, dt)
        self.pressure_gain = _gain(pressure_hz, dt)
        self.filter_velocity = bool(filter_velocity)
        width = np.full(3, -1.0) if count_interval is None else np.broadcast_to(
            np.asarray(count_interval, dtype=float), (3,))
        self.count_interval = width >= 0.0  # joints whose estimate is projected onto the count's interval
        self.half_count = np.where(self.count_interval, 0.5 * width, 0.0)
        self.dwell_gain = 1.0 - math.exp(-2.0 * math.pi * dwell_hz * dt)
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
            encoder = np.asarray(m.joint_positions, dtype=float)
            self._q = predicted + self.position_gain * (encoder - predicted)
            if self.count_interval.any():
                low, high = encoder - self.half_count, encoder + self.half_count
                inside = predicted + self.dwell_gain * (encoder - predicted)
                projected = np.where(predicted < low, low, np.where(predicted > high, high, inside))
                self._q = np.where(self.count_interval, projected, self._q)
            self._qd = qd
            a = self.pressure_gain
            self._p1 = self._p1 + a * (m.head_pressures - self._p1)
            self._p2 = self._p2 + a * (m.rod_pressures - self._p2)
        return dataclasses.replace(m, joint_positions=self._q.copy(), joint_velocities=self._qd.copy(),
                                   head_pressures=self._p1.copy(), rod_pressures=self._p2.copy())


def filter_for(sensors: SensorParams, dt: float, params: dict) -> MeasurementFilter | None:
    """The filter a controller with preset ``params`` puts behind ``sensors``, or None.

    None where the sensors are ideal or the preset has no ``estimator`` (or sets it to 0), as
    Table 2's presets do. The joints where the preset's ``estimator_count_interval`` is 1 get the
    count-interval projection at the data sheet's encoder resolution.
    """
    ideal = sensors.encoder_resolution == 0.0 and sensors.velocity_noise == 0.0 and sensors.pressure_noise == 0.0
    if ideal or not float(params.get("estimator", 0.0)):
        return None
    on = np.broadcast_to(np.asarray(params.get("estimator_count_interval", 0.0), dtype=float), (3,)) != 0.0
    return MeasurementFilter(dt, float(params["estimator_position_hz"]), float(params["estimator_pressure_hz"]),
                             filter_velocity=sensors.velocity_noise > 0.0,
                             count_interval=np.where(on, sensors.encoder_resolution, -1.0),
                             dwell_hz=float(params.get("estimator_dwell_hz", 0.0)))
