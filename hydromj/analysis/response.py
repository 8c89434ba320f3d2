"""How a response is judged: step rise / overshoot / settling, disturbance recovery, frequency response.

Pure functions of sampled signals (time in s, one joint at a time or (n, 3) arrays), so that each can be
checked on a signal whose answer is known by construction (tests/test_response.py: a first-order
response, a sinusoid of known phase):

- :func:`step_response`: 10-90 % rise time, overshoot (% of the step), 2 % settling time (the last time
  the response is outside +-2 % of the step around its final value), all from the step's instant;
- :func:`settling_time`: the time after ``t0`` from which ``|e|`` stays within a band;
- :func:`disturbance_response`: peak deviation after a disturbance and the recovery time (back within
  :data:`RECOVERY_FRACTION` of the peak for good);
- :func:`frequency_response`: the closed-loop frequency response ``Q(f)/Q_d(f)`` from one run (a chirp,
  any broad-band reference), ``H(f) = sum Y R* / sum |R|^2`` over the DFT bins of a band around each
  frequency (the H1 estimate, averaged over bins instead of records);
- :func:`bandwidth`: the lowest frequency where ``|H|`` falls below -3 dB; :func:`phase_lag_deg`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["step_response", "settling_time", "disturbance_response", "frequency_response", "bandwidth",
           "phase_lag_deg", "SETTLING_BAND", "RECOVERY_FRACTION"]

#: The settling band, a fraction of the step.
SETTLING_BAND = 0.02
#: Recovered: the deviation stays below this fraction of its peak.
RECOVERY_FRACTION = 0.1


def settling_time(t: np.ndarray, e: np.ndarray, band: float, t0: float = 0.0) -> float:
    """Seconds after ``t0`` from which ``|e| <= band`` for good (NaN if it never settles before the end)."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    after = t >= t0
    outside = np.flatnonzero(after & (np.abs(e) > band))
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return math.nan
    return float(t[last + 1] - t0)


def step_response(t: np.ndarray, y: np.ndarray, t_step: float, initial: float, final: float,
                  band: float = SETTLING_BAND) -> dict[str, float]:
    """``rise_time_s`` (10 % to 90 % of the step), ``overshoot_pct`` and ``settling_time_s`` (``band`` of the
    step around ``final``) of response ``y`` to a step from ``initial`` to ``final`` at ``t_step``."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    h = final - initial
    if h == 0:
        raise ValueError("a step of zero size has no rise time")
    after = t >= t_step
    tt, x = t[after], (y[after] - initial) / h  # 0 -> 1
    def crossing(level):
        i = np.flatnonzero(x >= level)
        if len(i) == 0:
            return math.nan
        k = i[0]
        if k == 0:
            return float(tt[0])
        # linear interpolation between the samples around the crossing
        return float(tt[k - 1] + (level - x[k - 1]) / (x[k] - x[k - 1]) * (tt[k] - tt[k - 1]))
    rise = crossing(0.9) - crossing(0.1)
    overshoot = max(0.0, float(np.max(x)) - 1.0) * 100.0
    settle = settling_time(t, (y - final) / abs(h), band, t_step)
    return {"rise_time_s": rise, "overshoot_pct": overshoot, "settling_time_s": settle}


def disturbance_response(t: np.ndarray, e: np.ndarray, t0: float,
                         fraction: float = RECOVERY_FRACTION) -> dict[str, float]:
    """``peak_deviation`` (max ``|e - e(t0)|`` after ``t0``, in ``e``'s unit) and ``recovery_time_s`` (until the
    deviation stays below ``fraction`` of that peak) after a disturbance at ``t0``."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    k0 = int(np.searchsorted(t, t0))
    d = e - e[max(k0 - 1, 0)]  # deviation from the error just before the disturbance
    peak = float(np.max(np.abs(d[k0:]))) if k0 < len(t) else math.nan
    return {"peak_deviation": peak, "recovery_time_s": settling_time(t, d, fraction * peak, t0)}


def frequency_response(t: np.ndarray, r: np.ndarray, y: np.ndarray, frequencies_hz,
                       relative_band: float = 0.1) -> np.ndarray:
    """Complex ``Y/R`` at each of ``frequencies_hz`` from samples ``r`` (input) and ``y`` (output).

    Uniform sampling is assumed. Means are removed; each estimate sums over the DFT bins within
    ``f (1 +- relative_band / 2)`` (at least the nearest bin); NaN where the input has no power there.
    """
    t, r, y = np.asarray(t, float), np.asarray(r, float), np.asarray(y, float)
    dt = float(t[1] - t[0])
    R = np.fft.rfft(r - r.mean())
    Y = np.fft.rfft(y - y.mean())
    f = np.fft.rfftfreq(len(r), dt)
    out = np.full(len(np.atleast_1d(frequencies_hz)), np.nan + 0j)
    for i, fc in enumerate(np.atleast_1d(frequencies_hz)):
        sel = (f >= fc * (1 - relative_band / 2)) & (f <= fc * (1 + relative_band / 2))
        if not sel.any():
            sel = np.zeros_like(sel)
            sel[int(np.argmin(np.abs(f - fc)))] = True
        power = np.sum(np.abs(R[sel]) ** 2)
        if power > 0:
            out[i] = np.sum(Y[sel] * np.conj(R[sel])) / power
    return out


def bandwidth(frequencies_hz, response, level_db: float = -3.0) -> float:
    """The lowest frequency where ``|H|`` falls below ``level_db`` (linear interpolation in dB between the
    neighbouring frequencies); NaN when it never does (the bandwidth is above the highest frequency)."""
    f = np.asarray(frequencies_hz, float)
    mag = 20 * np.log10(np.abs(np.asarray(response)))
    below = np.flatnonzero(mag < level_db)
    if len(below) == 0:
        return math.nan
    k = below[0]
    if k == 0:
        return float(f[0])
    return float(f[k - 1] + (level_db - mag[k - 1]) / (mag[k] - mag[k - 1]) * (f[k] - f[k - 1]))


def phase_lag_deg(response) -> float:
    """The phase lag (deg, positive when the output lags) of a complex response value."""
    return float(-np.degrees(np.angle(response)))
