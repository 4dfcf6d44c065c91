"""Steps per second of the Gymnasium environments in ``action="motors"`` mode (one step = one
5 ms control period): :class:`aps.gym.PollinationEnv` and :class:`aps.gym.PollinationVecEnv`
with 1, 8 and 64 worlds, in still air, each world held at 3 m by an agent of a few numpy lines
(equal motors, a PD on height from the observation: clear of the ground, whose contacts cost
more); the time is the environment's step alone (not the agent's), medians of repeated runs.

    .venv/bin/python crates/aps-py/bench/gym_steps.py [steps] [repeats]

Compare the microseconds per world step with the native ones of
``cargo bench --workspace --bench sim -- env`` (the env core's step and the world's own):
the Python layer's target is at most twice the world's own step.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

import aps
import aps.gym


def hover_force() -> float:
    """One motor's share of the default vehicle's weight (N)."""
    p = aps.vehicle("paper")["params"]
    return float(p["mass"]) * 9.81 / 4.0


def agent(obs: np.ndarray, hover: float) -> np.ndarray:
    """Equal motor forces that hold 3 m: a PD on the estimate's height and climb rate."""
    z, vz = obs[..., 2], obs[..., 8]
    f = hover * (1.0 + 0.4 * (3.0 - z) - 0.6 * vz)
    return np.repeat(np.clip(f, 0.0, 4.0 * hover)[..., None], 4, axis=-1)


def single(steps: int) -> float:
    """Seconds per step of one PollinationEnv."""
    env = aps.gym.PollinationEnv(flowers=5, action="motors", wind=0.0)
    obs, _ = env.reset(seed=0)
    hover = hover_force()
    for _ in range(600):  # 3 s: up to 3 m
        obs = env.step(agent(obs, hover))[0]
    spent = 0.0
    for _ in range(steps):
        a = agent(obs, hover)
        t0 = time.perf_counter()
        obs = env.step(a)[0]
        spent += time.perf_counter() - t0
    return spent / steps


def vector(n: int, steps: int) -> float:
    """Seconds per world step of a PollinationVecEnv of n worlds."""
    envs = aps.gym.PollinationVecEnv(n, flowers=5, action="motors", wind=0.0)
    obs, _ = envs.reset(seed=0)
    hover = hover_force()
    for _ in range(600):
        obs = envs.step(agent(obs, hover))[0]
    spent = 0.0
    for _ in range(steps):
        a = agent(obs, hover)
        t0 = time.perf_counter()
        obs = envs.step(a)[0]
        spent += time.perf_counter() - t0
    assert (obs[:, 2] > 1.0).all(), "every world in the air"
    return spent / (steps * n)


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    rows = [("PollinationEnv", lambda: single(steps))]
    for n in (1, 8, 64):
        rows.append((f"PollinationVecEnv({n})", lambda n=n: vector(n, max(steps // n, 20))))
    print(f"motors mode, {steps} steps per run, median of {repeats} runs")
    for name, run in rows:
        s = statistics.median(run() for _ in range(repeats))
        print(f"{name:<24} {1e6 * s:8.1f} µs per world step   {1.0 / s:10.0f} world steps/s")


if __name__ == "__main__":
    main()
