"""Helpers shared by the modules of the package: point arrays, mission specs, TOML text."""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from ._errors import ApsIOError, InvalidInputError


Point = Union[Sequence[float], np.ndarray]


def _points(points: Any, name: str = "points") -> np.ndarray:
    """``points`` as a C-contiguous float64 ``(N, 2|3)`` array, or a precise ValueError."""
    a = np.asarray(points)
    if a.dtype.kind not in "fiu":
        raise InvalidInputError(f"{name} must be numbers, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise InvalidInputError(
            f"{name} must have shape (N, 2) or (N, 3), got {a.shape}"
        )
    return np.ascontiguousarray(a, dtype=np.float64)


def _point(p: Optional[Point], name: str) -> Optional[List[float]]:
    if p is None:
        return None
    a = np.asarray(p, dtype=np.float64)
    if a.ndim != 1 or a.shape[0] not in (2, 3):
        raise InvalidInputError(f"{name} must be (x, y) or (x, y, z), got shape {a.shape}")
    return [float(v) for v in a]


def _point3(p: Point, name: str) -> List[float]:
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (3,):
        raise InvalidInputError(f"{name} must be (x, y, z), got shape {a.shape}")
    return [float(v) for v in a]


def _spec(
    config: Union[None, str, PathLike, Dict[str, Any]],
    flowers: Optional[int] = None,
    seed: Optional[int] = None,
    wind: Optional[float] = None,
    perception: Union[None, bool, str] = None,
    vehicle: Optional[str] = None,
    repeatable: bool = False,
) -> Dict[str, Any]:
    """A mission as the native module takes it: the configuration (a file's text, or a dict of
    sections as it is) and the overrides."""
    text, table, origin = None, None, "the configuration"
    if isinstance(config, dict):
        table, origin = _plain(config), "the configuration dict"
    elif config is not None:
        try:
            with open(config, encoding="utf-8") as f:
                text, origin = f.read(), str(config)
        except OSError as e:
            raise ApsIOError(f"cannot read the configuration {config}: {e}") from e
    return {
        "config": text,
        "table": table,
        "origin": origin,
        "flowers": flowers,
        "seed": seed,
        "wind": wind,
        "perception": perception,
        "vehicle": vehicle,
        "repeatable": bool(repeatable),
    }


def _plain(v: Any) -> Any:
    """``v`` with numpy scalars and arrays as Python numbers and lists, tuples as lists."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _motors(motors: Any) -> List[float]:
    m = np.asarray(motors, dtype=np.float64)
    if m.shape != (4,):
        raise InvalidInputError(f"motors must have shape (4,), got {m.shape}")
    return [float(v) for v in m]
