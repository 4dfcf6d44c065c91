"""Stubs of the native module (checked against the compiled module with mypy.stubtest)."""

from typing import List, Optional, Tuple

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
def _panic_for_tests() -> None: ...
