"""A Gymnasium environment for pollination (needs ``pip install gymnasium``).

:class:`PollinationEnv` is a small adapter over :class:`aps.World` (the simulated vehicle,
wind and camera) and :class:`aps.Referee` (the judge): an agent sees the state estimate and the
camera's detections, and either chooses where to hop next (the hop flown by :class:`aps.Pilot`,
the autopilot's MPC and tracker) or commands the four motors itself.

A flower is pollinated when the vehicle holds within the referee's reach tolerance of its pose
(the flower plus the standoff, from the ground truth) for the dwell time; each one pollinated
earns 1, and the energy spent costs ``energy_weight`` per N²·s of ∫u1² dt (the summary's
``energy_thrust_squared``). An episode ends when every flower is pollinated or the vehicle
crashes or leaves the field, and is cut at ``max_time`` seconds.

>>> import gymnasium, aps.gym
>>> env = gymnasium.make("aps/Pollination-v0", flowers=3)   # registered by importing aps.gym
>>> obs, info = env.reset(seed=0)
>>> obs.shape
(76,)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> sorted(info)
['end', 'pollinated', 'time']
"""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

import gymnasium
from gymnasium import spaces

from . import Pilot, Referee, World
from ._errors import InvalidInputError

__all__ = ["PollinationEnv"]


class PollinationEnv(gymnasium.Env):  # type: ignore[misc,unused-ignore]
    """Pollinate the flowers of a mission's field (see the module docs).

    Args:
        config: a mission configuration (``None``, a TOML path or a dict), as
            :func:`aps.run_mission`; ``flowers``, ``wind``, ``vehicle`` override it (the seed
            is :meth:`reset`'s).
        action: ``"hop"`` — an action is a target ``(3,)`` (x, y, z in m, within the field, from
            0.3 m above the ground to the survey altitude), flown to rest and then held for the dwell
            time (one step: a few seconds of flight; up to the survey altitude, from where the
            camera sees the row); ``"motors"`` — an action is four motor
            forces ``(4,)`` in [0, F_max] N, for one control period.
        max_detections: detections kept in the observation (the nearest ones).
        energy_weight: reward cost per N²·s of ∫u1² dt.
        max_time: mission seconds after which the episode is truncated.

    Observation ``(12 + 4·max_detections,)`` float64: the state estimate (position,
    roll/pitch/yaw, velocity, angle rates), then per detection of the camera frames of the last
    second, nearest first, its estimated position (x, y, z) and 1 (rows of zeros when fewer
    were seen). The detector misses some flowers in a frame and adds clutter: an agent that
    wants a map keeps one.
    """

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = 5,
        wind: Optional[float] = None,
        vehicle: Optional[str] = None,
        action: str = "hop",
        max_detections: int = 16,
        energy_weight: float = 1e-4,
        max_time: float = 300.0,
    ) -> None:
        if action not in ("hop", "motors"):
            raise InvalidInputError(f"action must be 'hop' or 'motors', got {action!r}")
        if max_detections < 1:
            raise InvalidInputError(f"max_detections must be at least 1, got {max_detections}")
        if not (np.isfinite(max_time) and max_time > 0):
            raise InvalidInputError(f"max_time must be a positive number of seconds, got {max_time}")
        self._kw: Dict[str, Any] = dict(config=config, flowers=flowers, wind=wind, vehicle=vehicle)
        self._mode = action
        self._k = int(max_detections)
        self._energy_weight = float(energy_weight)
        self._max_time = float(max_time)
        self._build(seed=0)
        x_min, x_max, y_min, y_max = self._referee.field
        ground = self._world.start[2]
        self._low = np.array([x_min, y_min, ground + 0.3])
        self._high = np.array([x_max, y_max, max(ground + 3.0, self._referee.ceiling)])
        if action == "hop":
            self.action_space = spaces.Box(low=self._low, high=self._high, dtype=np.float64)
        else:
            self.action_space = spaces.Box(
                low=0.0, high=self._world.f_max, shape=(4,), dtype=np.float64
            )
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(12 + 4 * self._k,), dtype=np.float64
        )

    def _build(self, seed: int) -> None:
        kw: Dict[str, Any] = dict(self._kw, seed=seed)
        self._world = World(perception=True, **kw)
        # The judge knows the true flowers: candidate ids are flower ids.
        self._referee = Referee(perception=False, repeatable=True, **kw)
        self._pilot = Pilot(self._kw["config"], vehicle=self._kw["vehicle"])
        f = self._referee.flowers()
        self._ids = f[:, 0].astype(int)
        self._poses = f[:, 1:4] + np.array([0.0, 0.0, self._referee.standoff])
        self._done = np.zeros(len(f), dtype=bool)
        self._dwell: Optional[Tuple[int, float]] = None
        self._seen: List[Tuple[float, np.ndarray]] = []
        self._end: Optional[Dict[str, Any]] = None
        self._energy = 0.0
        self._reference = np.concatenate([self._world.truth()[:3], np.zeros(9)])

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        self._build(seed=0 if seed is None else int(seed))
        return self._observe(self._world.estimate()), self._info()

    def _look(self, estimate: np.ndarray) -> None:
        """Keeps the camera frame of this tick (world positions by the estimate), if any."""
        d = self._world.detections()
        t = self._world.time
        if d is not None and len(d):
            self._seen.append((t, estimate[:3] + d[:, 1:4]))
        while self._seen and self._seen[0][0] < t - 1.0:
            self._seen.pop(0)

    def _observe(self, estimate: np.ndarray) -> np.ndarray:
        obs = np.zeros(12 + 4 * self._k)
        obs[:12] = estimate
        if self._seen:
            seen = np.vstack([p for _, p in self._seen])
            near = np.argsort(np.linalg.norm(seen - estimate[:3], axis=1))[: self._k]
            rows = np.hstack([seen[near], np.ones((len(near), 1))])
            obs[12 : 12 + 4 * len(near)] = rows.ravel()
        return obs

    def _info(self) -> Dict[str, Any]:
        return {"time": self._world.time, "pollinated": int(self._done.sum()), "end": self._end}

    def _tick(self, motors: Any, reference: np.ndarray) -> int:
        """One control period; returns the flowers pollinated in it."""
        w, r = self._world, self._referee
        r.watch(w, reference)
        w.step(motors)
        self._look(w.estimate())
        gained = 0
        x = w.truth()
        t = w.time
        dist = np.linalg.norm(self._poses - x[:3], axis=1)
        slow = np.linalg.norm(x[6:9]) < 0.3
        if self._dwell is not None:
            i, since = self._dwell
            if dist[i] > r.reach_tolerance:
                r.observe(w, t, [{"kind": "flower_done", "candidate": int(self._ids[i]), "settled": False}])
                self._dwell = None
            elif t - since >= r.dwell:
                judged = r.observe(
                    w, t, [{"kind": "flower_done", "candidate": int(self._ids[i]), "settled": True}]
                )
                if any(e["kind"] == "pollinated" for e in judged):
                    self._done[i] = True
                    gained += 1
                self._dwell = None
        if self._dwell is None and slow:
            open_ = np.where(~self._done & (dist <= r.reach_tolerance))[0]
            if len(open_):
                i = int(open_[np.argmin(dist[open_])])
                r.observe(w, t, [{"kind": "pollinating", "candidate": int(self._ids[i])}])
                self._dwell = (i, t)
        self._end = r.check(w)
        return gained

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._end is not None or self._done.all():
            raise InvalidInputError("the episode has ended: call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            raise InvalidInputError(
                f"the action must be {self.action_space.shape} finite numbers, got {a.shape}"
            )
        w = self._world
        gained = 0
        if self._mode == "motors":
            gained += self._tick(np.clip(a, 0.0, w.f_max), self._reference)
        else:
            target = np.clip(a, self._low, self._high)
            duration = self._pilot.start_hop(w.estimate(), target)
            # Fly the hop, settle, and hold for the dwell time: a flower there gets pollinated.
            hold = duration + 1.0 + self._referee.dwell + 0.2
            t = 0.0
            while t < hold and self._end is None and not self._done.all():
                motors, _, reference = self._pilot.control(t, w.estimate())
                self._reference = reference
                gained += self._tick(motors, reference)
                t += self._pilot.period
        energy = w.energy[0]
        reward = float(gained) - self._energy_weight * (energy - self._energy)
        self._energy = energy
        terminated = bool(self._done.all() or self._end is not None)
        truncated = bool(not terminated and w.time >= self._max_time)
        return self._observe(w.estimate()), reward, terminated, truncated, self._info()

    def summary(self) -> Dict[str, Any]:
        """The referee's summary of the episode so far (as ``summary.json``)."""
        end = self._end or ({"kind": "completed"} if self._done.all() else {"kind": "interrupted"})
        return self._referee.summary(self._world, end)


def _register() -> None:
    ids: List[str] = list(gymnasium.registry.keys())
    if "aps/Pollination-v0" not in ids:
        gymnasium.register(id="aps/Pollination-v0", entry_point="aps.gym:PollinationEnv")


_register()
