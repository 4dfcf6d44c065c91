"""Gymnasium environments for pollination (needs ``pip install gymnasium``).

:class:`PollinationEnv` (one world) and :class:`PollinationVecEnv` (many worlds stepped in one
native call, Gymnasium's vector API) are thin adapters over the native core
(``aps_sim::env::Env``): each control period is the mission's one step — the world senses,
the agent answers, the referee judges, the world steps — with the agent answering. An agent
sees the state estimate and the camera's detections, and either chooses where to hop next
(the hop flown by the autopilot's MPC and tracker) or commands the four motors itself.

A flower is pollinated when the vehicle holds within the referee's reach tolerance of its pose
(the flower plus the standoff, from the ground truth) for the dwell time: the referee credits
the hold itself, on the truth. Each one pollinated earns 1, and the energy spent costs
``energy_weight`` per N²·s of ∫u1² dt (the summary's ``energy_thrust_squared``). An episode
ends when every flower is pollinated or the vehicle crashes or leaves the field, and is cut at
``max_time`` seconds.

>>> import gymnasium, aps.gym
>>> env = gymnasium.make("aps/Pollination-v0", flowers=3)   # registered by importing aps.gym
>>> obs, info = env.reset(seed=0)
>>> obs.shape
(76,)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> sorted(info)
['end', 'pollinated', 'time']
>>> envs = aps.gym.PollinationVecEnv(8, flowers=3, action="motors")
>>> obs, infos = envs.reset(seed=0)
>>> obs.shape
(8, 76)
"""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

import gymnasium
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _aps
from ._errors import InvalidInputError

__all__ = ["PollinationEnv", "PollinationVecEnv"]

Config = Union[None, str, PathLike, Dict[str, Any]]


def _envs(
    n: int,
    config: Config,
    flowers: Optional[int],
    wind: Optional[float],
    vehicle: Optional[str],
    action: str,
    max_detections: int,
    energy_weight: float,
    max_time: float,
) -> Tuple[Any, spaces.Box, spaces.Box]:
    """The native environments and one's action and observation spaces."""
    envs = _aps.Envs(
        config,
        flowers=flowers,
        wind=wind,
        vehicle=vehicle,
        action=str(action),
        max_detections=int(max_detections),
        energy_weight=float(energy_weight),
        max_time=float(max_time),
        n=int(n),
    )
    low, high = envs.action_bounds()
    act = spaces.Box(low=low, high=high, dtype=np.float64)
    obs = spaces.Box(low=-np.inf, high=np.inf, shape=(envs.observation_len,), dtype=np.float64)
    return envs, act, obs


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
        config: Config = None,
        *,
        flowers: Optional[int] = 5,
        wind: Optional[float] = None,
        vehicle: Optional[str] = None,
        action: str = "hop",
        max_detections: int = 16,
        energy_weight: float = 1e-4,
        max_time: float = 300.0,
    ) -> None:
        self._envs, self.action_space, self.observation_space = _envs(
            1, config, flowers, wind, vehicle, action, max_detections, energy_weight, max_time
        )
        self._shape = self.action_space.shape
        self._info: Dict[str, Any] = {"time": 0.0, "pollinated": 0, "end": None}
        self._over = False

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        obs = self._envs.reset([0 if seed is None else int(seed)])
        self._info = {"time": 0.0, "pollinated": 0, "end": None}
        self._over = False
        return obs[0], dict(self._info)

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._over:
            raise InvalidInputError("the episode has ended: call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._shape:
            raise InvalidInputError(
                f"the action must be {self._shape} finite numbers, got {a.shape}"
            )
        # (Finite values are the native step's check.)
        s = self._envs.step_one(0, a.tolist())
        self._over = s.terminated
        end = self._envs.end(0) if s.ended else None
        self._info = {"time": s.time, "pollinated": s.pollinated, "end": end}
        return s.obs, s.reward, s.terminated, s.truncated, dict(self._info)

    @property
    def energy(self) -> Tuple[float, float]:
        """∫u1² dt (N²·s) and ∫ΣFᵢ dt (N·s) of the episode so far."""
        e: Tuple[float, float] = self._envs.energy(0)
        return e

    def summary(self) -> Dict[str, Any]:
        """The referee's summary of the episode so far (as ``summary.json``)."""
        s: Dict[str, Any] = self._envs.summary(0)
        return s


class PollinationVecEnv(VectorEnv):  # type: ignore[misc,unused-ignore]
    """``num_envs`` pollination worlds stepped together in one native call (Gymnasium's vector
    API, autoreset "next step": the step after an episode ends resets that world, its action
    ignored). The same arguments as :class:`PollinationEnv`; world ``i`` of ``reset(seed=s)``
    flies seed ``s + i``, and its later episodes seeds drawn on from it.

    ``infos`` holds, per world, ``time``, ``pollinated`` and ``reset`` (this step was a reset).
    """

    metadata: Dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        config: Config = None,
        *,
        flowers: Optional[int] = 5,
        wind: Optional[float] = None,
        vehicle: Optional[str] = None,
        action: str = "hop",
        max_detections: int = 16,
        energy_weight: float = 1e-4,
        max_time: float = 300.0,
    ) -> None:
        if int(num_envs) < 1:
            raise InvalidInputError(f"num_envs must be at least 1, got {num_envs}")
        self.num_envs = int(num_envs)
        self._envs, self.single_action_space, self.single_observation_space = _envs(
            self.num_envs,
            config,
            flowers,
            wind,
            vehicle,
            action,
            max_detections,
            energy_weight,
            max_time,
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(
        self,
        *,
        seed: Optional[Union[int, List[int]]] = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        if seed is None:
            seeds = list(range(self.num_envs))
        elif isinstance(seed, (list, tuple)):
            seeds = [int(s) for s in seed]
        else:
            seeds = [int(seed) + i for i in range(self.num_envs)]
        obs = self._envs.reset(seeds)
        zeros = np.zeros(self.num_envs)
        return obs, {"time": zeros, "pollinated": zeros.astype(np.int64)}

    def step(
        self, actions: Any
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise InvalidInputError(
                f"the actions must be {self.action_space.shape} finite numbers, got {a.shape}"
            )
        s = self._envs.step(a, True)
        infos = {"time": s.time, "pollinated": s.pollinated, "reset": s.reset}
        return s.obs, s.reward, s.terminated, s.truncated, infos

    def summary(self, i: int) -> Dict[str, Any]:
        """World ``i``'s referee summary of its episode so far."""
        s: Dict[str, Any] = self._envs.summary(int(i))
        return s


def _register() -> None:
    ids: List[str] = list(gymnasium.registry.keys())
    if "aps/Pollination-v0" not in ids:
        gymnasium.register(
            id="aps/Pollination-v0",
            entry_point="aps.gym:PollinationEnv",
            vector_entry_point="aps.gym:PollinationVecEnv",
        )


_register()
