"""How a run is judged: tracking after the start-up transient, whole-run tracking, effort and chatter.

A run starts at rest while the reference already moves, so the first second is
a start-up transient that dominates whole-run figures for the sliding-mode
controllers. The headline is the RMS error after the first second; the
whole-run RMS stands beside it. Chatter is measured on the sampled command and
the sampled actuator torque, step to step:

- ``command_increment_rms_V``: RMS of u[k+1] - u[k] (V), after the first second;
- ``command_reversal_fraction``: the fraction of steps on which that increment
  reverses sign (a smooth command reverses rarely; a chattering one on most steps);
- ``torque_increment_rms_Nm``: RMS of tau[k+1] - tau[k] of the actuator torque (N m);
- ``torque_increment_physics_rms_Nm``: the same increment between the *physics* steps (1e-4 s), after
  the first second: the ringing the control instants do not see. The hydraulics callback sums the
  squared step-to-step change of each actuator force at every physics step (in either loop, nothing
  logged at 10 kHz; :meth:`hydromj.physics.plant.Plant.chatter_sums`); joint 3's cylinder force is
  turned into a torque with the RMS of its lever J3 over the logged instants (J3 changes little
  within the run). NaN for a run without the sums (a run saved before they existed).

Where friction's sign step sets the error (the reference's velocity reversals), the RMS after the first
second is also split (``reversal_split``): ``rms_error_reversals_deg`` is the share of the windows from
0.1 s before to 0.4 s after each sign change of q̇_d (sqrt of their sum of e^2 over all the samples after
1 s), ``rms_error_between_reversals_deg`` the RMS over the samples outside them; NaN without the
reference velocity.

A run whose error after the first second exceeds :data:`TRACKING_LOST_DEG` on
any joint is ``tracking lost`` (``status_for``): above the worst error of the
paper's PID on an unlimited valve (about 25 deg), so no controller that still
follows the reference is called lost.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["valve_limit_fraction", "VALVE_LIMIT_NOTICE", "TRANSIENT_S", "TRACKING_LOST_DEG", "JOINT_METRICS", "run_metrics", "status_for", "increments", "reversal_split", "REVERSAL_WINDOW_S"]

RAD2DEG = 180.0 / math.pi
#: The start-up transient excluded from the headline figures (s).
TRANSIENT_S = 1.0
#: Max |error| after the first second (deg) above which a run has lost tracking.
TRACKING_LOST_DEG = 30.0
#: Per-joint metrics (each a list of three), in the order tables show them; the first is the headline.
JOINT_METRICS = ("rms_error_after_1s_deg", "rms_error_deg", "max_error_after_1s_deg",
                 "command_increment_rms_V", "command_reversal_fraction", "torque_increment_rms_Nm",
                 "torque_increment_physics_rms_Nm",
                 "rms_command_V", "peak_command_V", "peak_command_after_1s_V",
                 "rms_error_reversals_deg", "rms_error_between_reversals_deg")
#: (before, after) a velocity reversal, s: the window counted as the reversal's (friction's sign step at
#: 10 ms sets the error for about 0.3 s on every joint at `exp`).
REVERSAL_WINDOW_S = (0.1, 0.4)
#: Run statuses: ok, numerically or physically diverged, or followed the reference no more.
STATUSES = ("ok", "tracking lost", "diverged")


def increments(values: np.ndarray) -> np.ndarray:
    """Step-to-step changes of an (n, 3) series: (n - 1, 3)."""
    return np.diff(values, axis=0)


def _rms(a: np.ndarray) -> list[float]:
    if len(a) == 0:
        return [math.nan] * 3
    return np.sqrt(np.mean(a**2, axis=0)).tolist()


def _reversal_fraction(du: np.ndarray) -> list[float]:
    if len(du) < 2:
        return [math.nan] * 3
    a, b = du[1:], du[:-1]
    reversed_ = (a * b) < 0.0
    return np.mean(reversed_, axis=0).tolist()


def reversal_split(time: np.ndarray, error: np.ndarray, reference_velocity: np.ndarray, late: np.ndarray,
                   window: tuple[float, float] = REVERSAL_WINDOW_S) -> tuple[list[float], list[float], list[float]]:
    """Per joint over the samples ``late``: (the reversal windows' share of the RMS, sqrt(sum of e^2 in them / n);
    the RMS outside them; the windows' fraction of the samples), so that
    rms^2 = (1 - fraction) outside^2 + share^2. A window spans ``window`` = (before, after) seconds around each
    sign change of ``reference_velocity`` (a still reference has none)."""
    t = np.asarray(time, float)
    e, v = np.asarray(error, float), np.asarray(reference_velocity, float)
    n = max(int(late.sum()), 1)
    share, outside_rms, fraction = [], [], []
    for j in range(e.shape[1]):
        moving = np.flatnonzero(v[:, j] != 0.0)  # a reversal: the sign differs from the last moving sample's
        flips = t[moving[1:][np.sign(v[moving[1:], j]) != np.sign(v[moving[:-1], j])]]
        # inside: some reversal t_r with t - after <= t_r <= t + before (the first one at or after t - after)
        k = np.searchsorted(flips, t - window[1], side="left")
        near = np.zeros(len(t), bool)
        has = k < len(flips)
        near[has] = flips[k[has]] <= t[has] + window[0]
        inside, outside = late & near, late & ~near
        share.append(math.sqrt(float(np.sum(e[inside, j] ** 2)) / n))
        outside_rms.append(math.sqrt(float(np.mean(e[outside, j] ** 2))) if outside.any() else math.nan)
        fraction.append(float(inside.sum()) / n)
    return share, outside_rms, fraction


def physics_increment_rms(sums, steps, force: np.ndarray, torque: np.ndarray, late: np.ndarray) -> list[float]:
    """RMS actuator-torque increment per physics step from the callback's sums (see the module docstring)."""
    if sums is None or not steps:
        return [math.nan] * 3
    rms = np.sqrt(np.asarray(sums, dtype=float) / float(steps))
    f, tq = np.asarray(force)[late, 2], np.asarray(torque)[late, 2]
    ok = np.abs(f) > 0
    lever = math.sqrt(float(np.mean((tq[ok] / f[ok]) ** 2))) if ok.any() else math.nan
    return [float(rms[0]), float(rms[1]), float(rms[2] * lever)]


def run_metrics(time: np.ndarray, error: np.ndarray, command: np.ndarray, torque: np.ndarray,
                force: np.ndarray | None = None, physics_chatter: dict | None = None,
                reference_velocity: np.ndarray | None = None) -> dict:
    """The per-joint metrics of :data:`JOINT_METRICS` plus ``duration_s`` and ``after_1s`` (bool).

    ``error`` is q - q_d in rad (n, 3), ``command`` in V, ``torque`` in N m, all at the control
    instants ``time``. When the run is shorter than the transient, the "after 1 s" figures are NaN
    and ``after_1s`` is false (tables print them as n/a, never as whole-run values).
    """
    e = np.asarray(error) * RAD2DEG
    late = np.asarray(time) >= TRANSIENT_S
    after = bool(late.sum() >= 2)
    cmd, tq = np.asarray(command), np.asarray(torque)
    nan3 = [math.nan] * 3
    du = increments(cmd[late]) if after else np.zeros((0, 3))
    reversals = (reversal_split(time, e, reference_velocity, late)[:2] if after and reference_velocity is not None
                 else (nan3, nan3))
    dtq = increments(tq[late]) if after else np.zeros((0, 3))
    return {
        "rms_error_after_1s_deg": _rms(e[late]) if after else nan3,
        "rms_error_deg": _rms(e),
        "max_error_after_1s_deg": np.max(np.abs(e[late]), axis=0).tolist() if after else nan3,
        "command_increment_rms_V": _rms(du) if after else nan3,
        "command_reversal_fraction": _reversal_fraction(du) if after else nan3,
        "torque_increment_rms_Nm": _rms(dtq) if after else nan3,
        "torque_increment_physics_rms_Nm": (physics_increment_rms(
            physics_chatter.get("force_increment_sq_sum"), physics_chatter.get("steps"), force, tq, late)
            if after and physics_chatter and force is not None else nan3),
        "rms_command_V": _rms(cmd),
        "peak_command_V": np.max(np.abs(cmd), axis=0).tolist() if len(cmd) else nan3,
        "peak_command_after_1s_V": np.max(np.abs(cmd[late]), axis=0).tolist() if after else nan3,
        "rms_error_reversals_deg": reversals[0],
        "rms_error_between_reversals_deg": reversals[1],
        "duration_s": float(time[-1]) if len(time) else 0.0,
        "after_1s": after,
    }


#: Above this fraction of the run at the valve limit (per joint) run.py says so: the valves, not the
#: controller, set the tracking (examples/my_rig.toml's 10 V valves under `sim`, which needs 21 V).
VALVE_LIMIT_NOTICE = 0.05


def valve_limit_fraction(command: np.ndarray, valve_limit: float) -> list[float]:
    """Per joint, the fraction of control instants whose command sat at or beyond the valve limit
    (0 without a limit): the valve clipped it to the limit."""
    cmd = np.asarray(command)
    if not valve_limit > 0 or len(cmd) == 0:
        return [0.0] * 3
    return np.mean(np.abs(cmd) >= valve_limit * (1 - 1e-9), axis=0).tolist()


def status_for(status: str, message: str, metrics: dict) -> tuple[str, str]:
    """(status, message): ``tracking lost`` and the joint that lost it for an otherwise ok run whose max error
    after 1 s exceeds :data:`TRACKING_LOST_DEG`; any other run's status and message unchanged."""
    if status != "ok":
        return status, message
    worst = [v if math.isfinite(v) else -math.inf for v in metrics["max_error_after_1s_deg"]]
    j = int(np.argmax(worst))
    if worst[j] > TRACKING_LOST_DEG:
        return "tracking lost", (f"tracking lost: max error after 1 s {worst[j]:.1f} deg on joint {j + 1} "
                                 f"(threshold {TRACKING_LOST_DEG:g} deg)")
    return status, message
