#!/usr/bin/env python
"""Learn a linear residual on top of PID with the cross-entropy method (numpy only).

    python examples/learn_residual.py            # about 100 CPU-seconds: one to two minutes on 2 cores
    python examples/learn_residual.py --iterations 5 --population 8

The environment is ``hydromj/HydroArm-v0`` with ``base="pid"``: the action is added to the paper's PID
command (Table 2 gains, which lag the reference by degrees because the valves need a feedforward the
PID lacks). The policy is linear per joint, with two parameters each:

    a_j = theta_j (q_d - q)_j / 0.1 rad + theta_{3+j} q_dot_d_j / 1 rad/s      (clipped to [-1, 1])

so it can learn a proportional correction and a velocity feedforward. The cross-entropy method draws
a population of parameter vectors from a Gaussian, runs one 4 s episode with each (the same seed, so
the comparison is fair), refits the Gaussian to the best few and repeats. The mean policy's return
climbs and its tracking error falls well below PID's; both are printed per iteration.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import hydromj.envs  # noqa: E402

gym.register_envs(hydromj.envs)


Q, Q_D, QDOT_D = (hydromj.envs.OBS_INDEX[k] for k in ("joint_positions", "reference_positions", "reference_velocities"))


def policy(theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
    q, q_d, qdot_d = obs[Q], obs[Q_D], obs[QDOT_D]
    return np.clip(theta[:3] * (q_d - q) / 0.1 + theta[3:] * qdot_d, -1.0, 1.0).astype(np.float32)


def episode(env, theta: np.ndarray, seed: int = 0) -> tuple[float, np.ndarray]:
    """Return of one episode and the RMS tracking error per joint (deg)."""
    obs, _ = env.reset(seed=seed)
    total, errors = 0.0, []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(theta, obs))
        total += reward
        errors.append(info["error"])
        if terminated or truncated:
            break
    return total, np.degrees(np.sqrt(np.mean(np.square(errors), axis=0)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--elite", type=int, default=4)
    ap.add_argument("--duration", type=float, default=4.0, help="episode length in seconds (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    env = gym.make("hydromj/HydroArm-v0", base="pid", preset="paper", payload=20.0, duration=args.duration)
    rng = np.random.default_rng(args.seed)
    mean, std = np.zeros(6), np.full(6, 1.0)
    start = time.perf_counter()
    ret0, err0 = episode(env, mean)
    print(f"PID alone (zero residual): return {ret0:12.1f}   RMS error {err0.round(3)} deg")
    print(f"{'iter':>4} {'mean-policy return':>19} {'best sample':>12}   RMS error of the mean policy [deg]")
    for it in range(1, args.iterations + 1):
        samples = mean + std * rng.standard_normal((args.population, 6))
        returns = np.array([episode(env, th)[0] for th in samples])
        elite = samples[np.argsort(returns)[-args.elite:]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.02  # a floor keeps it exploring
        ret, err = episode(env, mean)
        print(f"{it:>4} {ret:19.1f} {returns.max():12.1f}   {err.round(3)}")
    print(f"learned theta (P per 0.1 rad, feedforward per rad/s): {mean.round(3)}")
    print(f"return {ret0:.1f} -> {ret:.1f}; RMS error {err0.round(3)} -> {err.round(3)} deg "
          f"in {time.perf_counter() - start:.0f} s")
    env.close()
    return 0 if ret > ret0 else 1


if __name__ == "__main__":
    sys.exit(main())
