"""Stubs of the native module (checked against the compiled module with mypy.stubtest)."""

from typing import Dict, List, Optional, Tuple, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "plan",
    "generate_map",
    "load_map",
    "save_map",
    "vehicle_json",
    "run_mission_json",
    "solve_hop",
    "World",
    "Mission",
    "Autopilot",
    "RecedingHorizon",
    "Mpc",
    "Referee",
    "Pilot",
    "read_log_raw",
    "_panic_for_tests",
    "__version__",
]

def plan(
    points: npt.NDArray[np.float64],
    start: Optional[List[float]],
    end: Optional[List[float]],
    method: str,
    seed: int,
    time_limit: Optional[float],
) -> Tuple[npt.NDArray[np.int64], float, str, Optional[float], float, int, int]: ...
def generate_map(
    n: int, seed: int, length: float, width: float, height: float, beds: Optional[int]
) -> npt.NDArray[np.float64]: ...
def load_map(path: str) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
def save_map(path: str, points: npt.NDArray[np.float64], ids: Optional[List[int]]) -> None: ...
def vehicle_json(spec: str) -> str: ...
def run_mission_json(
    config: Optional[str],
    origin: str,
    flowers: Optional[int],
    seed: Optional[int],
    wind: Optional[float],
    perception: Optional[bool],
    vehicle: Optional[str],
    repeatable: bool,
) -> str: ...
def solve_hop(
    start: List[float],
    goal: List[float],
    duration: float,
    nodes: int,
    approach: int,
    vehicle: str,
    motor_bounds: bool,
    refine: bool,
) -> Tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    float,
    float,
    Optional[Tuple[float, float, float]],
]: ...
def _panic_for_tests() -> None: ...

@final
class World:
    def __new__(
        cls,
        config: Optional[str],
        origin: str,
        flowers: Optional[int],
        seed: Optional[int],
        wind: Optional[float],
        perception: Optional[bool],
        vehicle: Optional[str],
    ) -> World: ...
    @property
    def time(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def f_max(self) -> float: ...
    @property
    def start(self) -> Tuple[float, float, float]: ...
    @property
    def crashed(self) -> Optional[str]: ...
    @property
    def path_length(self) -> float: ...
    def truth(self) -> npt.NDArray[np.float64]: ...
    def estimate(self) -> npt.NDArray[np.float64]: ...
    def detections(self) -> Optional[npt.NDArray[np.float64]]: ...
    def motor_forces(self) -> npt.NDArray[np.float64]: ...
    def step(self, motors: List[float]) -> None: ...
    def rest(self, seconds: float) -> None: ...
    @property
    def energy(self) -> Tuple[float, float]: ...

@final
class Mission:
    def __new__(
        cls,
        config: Optional[str],
        origin: str,
        flowers: Optional[int],
        seed: Optional[int],
        wind: Optional[float],
        perception: Optional[bool],
        vehicle: Optional[str],
        repeatable: bool,
    ) -> Mission: ...
    def advance(self, steps: int, motors: Optional[List[float]] = None) -> Optional[str]: ...
    @property
    def time(self) -> float: ...
    @property
    def period(self) -> float: ...
    @property
    def done(self) -> bool: ...
    def truth(self) -> npt.NDArray[np.float64]: ...
    def plan(self) -> npt.NDArray[np.float64]: ...
    def summary_json(self) -> Optional[str]: ...
    def events_json(self) -> str: ...
    def samples(
        self,
    ) -> Tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
    ]: ...

@final
class Autopilot:
    def __new__(
        cls,
        config: Optional[str],
        origin: str,
        flowers: Optional[int],
        seed: Optional[int],
        wind: Optional[float],
        perception: Optional[bool],
        vehicle: Optional[str],
    ) -> Autopilot: ...
    def command(self, command: str) -> None: ...
    def tick(
        self, time: float, estimate: List[float], detections: Optional[List[float]] = None
    ) -> Tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        bool,
        str,
        Optional[Tuple[str, float]],
    ]: ...
    def plan(self) -> npt.NDArray[np.float64]: ...
    def candidates(self) -> npt.NDArray[np.float64]: ...
    def checkpoint_json(self) -> str: ...

@final
class RecedingHorizon:
    def __new__(
        cls,
        row_end: float,
        distance_horizon: float,
        time_horizon: float,
        method: str,
        seed: int,
        time_limit: Optional[float],
    ) -> RecedingHorizon: ...
    def add(self, points: npt.NDArray[np.float64], ids: List[int]) -> None: ...
    def remove(self, ids: List[int]) -> None: ...
    def mark_visited(self, id: int) -> bool: ...
    def next(
        self, position: List[float], time: float
    ) -> Tuple[str, int, Optional[npt.NDArray[np.float64]], bool]: ...
    def plan(self) -> npt.NDArray[np.int64]: ...
    def counts(self) -> Tuple[int, int]: ...
    def stats(self) -> Tuple[int, float, float, int]: ...

@final
class Mpc:
    def __new__(
        cls,
        vehicle: str,
        nodes: int,
        duration: float,
        steps_per_solve: int,
        approach: int,
        motor_bounds: bool,
    ) -> Mpc: ...
    def start_hop(self, target: List[float]) -> None: ...
    @property
    def dt(self) -> float: ...
    @property
    def nodes(self) -> int: ...
    @property
    def steps_per_solve(self) -> int: ...
    def step(
        self, t: float, state: List[float]
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], Optional[str]]: ...
    def solve_times(self) -> List[float]: ...

def read_log_raw(
    path: str,
) -> Tuple[
    Dict[str, Dict[str, str]],
    List[Tuple[str, str, bytes]],
    List[Tuple[str, str, str, List[int], str]],
    Optional[str],
]: ...

@final
class Referee:
    def __new__(
        cls,
        config: Optional[str],
        origin: str,
        flowers: Optional[int],
        seed: Optional[int],
        wind: Optional[float],
        perception: Optional[bool],
        vehicle: Optional[str],
        repeatable: bool,
    ) -> Referee: ...
    def observe(self, world: World, time: float, events: str) -> str: ...
    def watch(
        self, world: World, reference: List[float], solve_seconds: Optional[float] = None
    ) -> None: ...
    def check(self, world: World) -> Optional[str]: ...
    def summary(self, world: World, end: str) -> str: ...
    def flowers(self) -> npt.NDArray[np.float64]: ...
    @property
    def field(self) -> Tuple[float, float, float, float]: ...
    @property
    def ceiling(self) -> float: ...
    @property
    def standoff(self) -> float: ...
    @property
    def reach_tolerance(self) -> float: ...
    @property
    def dwell(self) -> float: ...

@final
class Pilot:
    def __new__(cls, config: Optional[str], origin: str, vehicle: Optional[str]) -> Pilot: ...
    @property
    def period(self) -> float: ...
    def start_hop(self, state: List[float], target: List[float]) -> float: ...
    def control(
        self, t: float, state: List[float]
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
