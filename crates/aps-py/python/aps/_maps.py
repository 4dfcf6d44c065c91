"""Flower maps, vehicles and orthoimages: generate, load, save, read, detect, render."""

from __future__ import annotations

from os import PathLike
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from . import _aps
from ._errors import InvalidInputError
from ._util import _points


def generate_map(
    n: int,
    seed: int = 0,
    length: float = 100.0,
    width: float = 10.0,
    height: float = 0.2,
    beds: Optional[int] = None,
) -> np.ndarray:
    """``n`` flowers in a ``length`` × ``width`` field, as an ``(n, 3)`` float64 array.

    Uniform by default (the paper's test row); with ``beds``, strawberry-like beds along x. The
    same generator and seed as ``aps field``.

    >>> import aps
    >>> aps.generate_map(5, seed=2).shape
    (5, 3)
    """
    return _aps.generate_map(int(n), int(seed), float(length), float(width), float(height), beds)


def load_map(path: Union[str, PathLike]) -> Tuple[np.ndarray, np.ndarray]:
    """Reads a flower map (``.csv``, ``.geojson``): ids ``(N,)`` int64 and positions ``(N, 3)``.

    Raises:
        ApsIOError: the file cannot be read.
        InvalidInputError: its contents are not a flower map.
    """
    return _aps.load_map(str(path))


def save_map(
    path: Union[str, PathLike], points: Any, ids: Optional[Sequence[int]] = None
) -> None:
    """Writes flowers to ``path`` (CSV or GeoJSON by its extension); ids default to 0..N-1."""
    _aps.save_map(str(path), _points(points), None if ids is None else [int(i) for i in ids])


def read_ortho(
    path: Union[str, PathLike],
    *,
    gsd: Optional[float] = None,
    origin: Optional[Tuple[float, float]] = None,
) -> Tuple[np.ndarray, Dict[str, Any]]:
    """Reads an orthoimage: a GeoTIFF (8-bit RGB/RGBA, striped or tiled, BigTIFF), or a TIFF,
    PNG or JPEG with a world file beside it (``.tfw``, ``.pgw``, ``.jgw``, ``.wld``).

    Args:
        gsd, origin: for an image without georeference, metres per pixel and the (x, y) of its
            top-left corner (m); give both or neither.

    Returns:
        ``(image, transform)``: the pixels ``(H, W, 3)`` uint8, and ``{"x0", "y0", "dx", "dy",
        "epsg"}`` — column ``c``, row ``r`` is at ``(x0 + c·dx, y0 + r·dy)`` (``dy < 0``
        north-up); ``epsg`` is the projected CRS's code, or None.

    Raises:
        ApsIOError: the file cannot be read.
        InvalidInputError: not an 8-bit RGB image, no georeference (and no ``gsd``/``origin``),
            truncated or corrupt.
    """
    o = None if origin is None else (float(origin[0]), float(origin[1]))
    image, (x0, y0, dx, dy, epsg) = _aps.read_ortho(
        str(path), None if gsd is None else float(gsd), o
    )
    return image, {"x0": x0, "y0": y0, "dx": dx, "dy": dy, "epsg": None if epsg < 0 else epsg}


def detect_flowers(
    image: Any, *, gsd: float, detector: str = "classical", tile: int = 2048
) -> np.ndarray:
    """Finds the flowers in an RGB image.

    Args:
        image: ``(H, W, 3)`` uint8 pixels (e.g. from :func:`read_ortho`).
        gsd: ground sampling distance (metres per pixel), which sets every physical scale.
        detector: ``"classical"`` (colour and shape, no model file), ``"model"`` (the shipped
            learned detector, flowernet) or the path of an ONNX model (settings from the
            ``.toml`` beside it: see ``aps_vision::model``).
        tile: the side (px) of the overlapping tiles the image is detected in.

    Returns:
        ``(N, 4)`` float64: column, row (px, sub-pixel; 0.5 is the middle of the first pixel),
        diameter (px) and score in [0, 1] of each flower. Map to metres with the transform of
        :func:`read_ortho`: ``x = x0 + column·dx``, ``y = y0 + row·dy``.

    Raises:
        InvalidInputError: a wrong shape or dtype, a bad ``gsd``, ``tile`` or detector name.
    """
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise InvalidInputError(
            f"image must be an (H, W, 3) uint8 array, got shape {a.shape} and dtype {a.dtype}"
        )
    return _aps.detect_flowers(np.ascontiguousarray(a), float(gsd), str(detector), int(tile))


def render_ortho(
    points: Any,
    *,
    length: float,
    width: float,
    gsd: float = 0.0025,
    seed: int = 0,
    mulch: str = "black",
    sun: float = 0.8,
    blur: bool = False,
) -> Tuple[np.ndarray, Dict[str, Any], np.ndarray]:
    """Renders an orthoimage of flowers ``points`` (``(N, 2|3)``, m) over a ``length × width``
    field: beds with plastic mulch and planting holes, leaves, distractors, sun and shadow,
    white balance, vignetting, sensor noise (as ``aps field --ortho``).

    Returns:
        ``(image, transform, truth)``: ``(H, W, 3)`` uint8, the transform as in
        :func:`read_ortho` (``epsg`` None: local metres), and ``(N, 4)`` float64 of id, x, y
        and visible (1.0, or 0.0 for a flower hidden under leaves).

    Raises:
        InvalidInputError: bad points, field, ``gsd`` (at most 16 Mpx are rendered), ``sun``
            or ``mulch`` (``"black"``, ``"white"``, ``"silver"``).
    """
    image, (x0, y0, dx, dy), truth = _aps.render_ortho(
        _points(points), float(length), float(width), float(gsd), int(seed), str(mulch),
        float(sun), bool(blur),
    )
    return image, {"x0": x0, "y0": y0, "dx": dx, "dy": dy, "epsg": None}, truth


def vehicle(spec: str = "paper") -> Dict[str, Any]:
    """A vehicle's parameters and derived figures (what ``aps vehicle`` prints).

    Args:
        spec: a preset (``"paper"``, ``"crazyflie"``), a ``.urdf`` or a ``.toml`` file.

    Returns:
        ``{"params": {...}, "derived": {...}, "notes": [...]}``: mass (kg), inertia (kg·m²),
        rotors, F_max (N), …; weight, hover throttle, thrust-to-weight, largest level tilt.
    """
    out: Dict[str, Any] = _aps.vehicle(str(spec))
    return out
