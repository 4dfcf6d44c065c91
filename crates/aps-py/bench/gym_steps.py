"""Steps per second of the Gymnasium environments in ``action="motors"`` mode (one step = one
5 ms control period): :class:`aps.gym.PollinationEnv` and :class:`aps.gym.PollinationVecEnv`
with 1, 8 and 64 worlds, each world hovering off the ground (after a 1 s climb outside the
timing), medians of repeated runs.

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


def single(steps: int) -> float:
    """Seconds per step of one PollinationEnv."""
    env = aps.gym.PollinationEnv(flowers=5, action="motors")
    env.reset(seed=0)
    for _ in range(200):
        env.step(np.full(4, 2.0))
    hover = np.full(4, hover_force())
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(hover)
    return (time.perf_counter() - t0) / steps


def vector(n: int, steps: int) -> float:
    """Seconds per world step of a PollinationVecEnv of n worlds."""
    envs = aps.gym.PollinationVecEnv(n, flowers=5, action="motors")
    envs.reset(seed=0)
    for _ in range(200):
        envs.step(np.full((n, 4), 2.0))
    hover = np.full((n, 4), hover_force())
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(hover)
    return (time.perf_counter() - t0) / (steps * n)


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
