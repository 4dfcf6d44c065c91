"""Helpers shared by the modules of the package: point arrays."""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Union

import numpy as np

from ._errors import InvalidInputError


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
