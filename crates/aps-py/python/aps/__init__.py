"""APS, the autonomous pollination stack, from Python.

Plan the order in which a quadrotor visits flowers, generate and read flower maps, inspect
vehicles and fly whole missions in the simulator — numpy in and out. Arrays are ``float64``;
points are ``(N, 2)`` or ``(N, 3)`` (x, y[, z] in metres).

>>> import aps
>>> pts = aps.generate_map(20, seed=1)
>>> pts.shape
(20, 3)
>>> r = aps.plan(pts, start=(0.0, 5.0), method="exact")
>>> r.status, len(r.order)
('optimal', 20)
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _aps
from ._errors import (
    ApsError,
    ApsIOError,
    InfeasibleError,
    InternalError,
    InvalidInputError,
    MissionError,
    SolverError,
)

__version__: str = _aps.__version__

__all__ = [
    "ApsError",
    "ApsIOError",
    "HopResult",
    "InfeasibleError",
    "InternalError",
    "InvalidInputError",
    "MissionError",
    "PlanResult",
    "SolverError",
    "Autopilot",
    "Channel",
    "Log",
    "Mission",
    "Mpc",
    "MpcStep",
    "Next",
    "Pilot",
    "RecedingHorizon",
    "Referee",
    "MissionResult",
    "TickResult",
    "World",
    "METHODS",
    "STEP_ARRAYS",
    "campaign",
    "detect_flowers",
    "generate_map",
    "load_map",
    "plan",
    "read_log",
    "read_ortho",
    "render_ortho",
    "run_mission",
    "save_map",
    "solve_hop",
    "vehicle",
]

#: The planning methods (``dfj`` needs a build with the ``highs`` feature).
METHODS: Tuple[str, ...] = ("ga", "paper-ga", "exact", "mtz", "dfj")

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


@dataclass(frozen=True)
class PlanResult:
    """A planned visiting order.

    Attributes:
        order: ``(K,)`` int64, indices into the planned ``points`` in visiting order (with no
            ``start`` given, the first point is the start and ``order[0] == 0``).
        length: the path's length (m), from the start to the end (or the last point).
        status: ``"optimal"`` (proven), ``"feasible"``, ``"time_limit"`` or ``"node_limit"``.
        lower_bound: the proven lower bound on the length (exact methods), else ``None``.
        seconds: the solver's wall time.
        iterations: the solver's iterations (generations, subgradient steps).
        nodes: branch-and-bound nodes (exact methods).
    """

    order: np.ndarray
    length: float
    status: str
    lower_bound: Optional[float]
    seconds: float
    iterations: int
    nodes: int


def plan(
    points: Any,
    start: Optional[Point] = None,
    end: Optional[Point] = None,
    method: str = "ga",
    seed: int = 0,
    time_limit: Optional[float] = None,
) -> PlanResult:
    """Plans the order in which to visit ``points`` (an open travelling-salesman path).

    Args:
        points: ``(N, 2)`` or ``(N, 3)`` positions (m).
        start: where the path starts; ``None``: at ``points[0]``. An ``(x, y)`` start over
            3-D points is at the flowers' default height (0.2 m), as in ``aps plan``.
        end: where it must end; ``None``: wherever the last point is (free end); ``(x, y)``
            as for ``start``.
        method: ``"ga"`` (default: the paper's GA + local search), ``"paper-ga"``,
            ``"exact"`` (Held–Karp branch and bound, proven optimum), ``"mtz"`` (the paper's
            MILP, small N) or ``"dfj"`` (HiGHS builds only).
        seed: random seed of the GA methods and of the exact solvers' first path.
        time_limit: seconds; exact methods then return the best path and the bound proven.

    Returns:
        PlanResult: the order, its length, status and bound; the same as ``aps plan --json``
        for the same inputs and seed.

    Raises:
        InvalidInputError: a wrong shape, a non-finite coordinate, an unknown method.

    >>> import numpy as np, aps
    >>> aps.plan(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]])).order.tolist()
    [0, 2, 1]
    """
    a = _points(points)
    if time_limit is not None:
        time_limit = float(time_limit)
    order, length, status, lb, seconds, iterations, nodes = _aps.plan(
        a, _point(start, "start"), _point(end, "end"), str(method), int(seed), time_limit
    )
    return PlanResult(order, length, status, lb, seconds, iterations, nodes)


@dataclass(frozen=True)
class HopResult:
    """One hop's solved flight-control problem (3-DoF SOCP, then the 6-DoF QP).

    Attributes:
        times: ``(N,)`` node times (s), from 0 to the hop's duration.
        states: ``(N, 12)`` states at the nodes: position (m), roll/pitch/yaw (rad), velocity
            (m/s), Euler-angle rates (rad/s).
        controls: ``(N, 4)`` controls at the nodes: u1 (N), u2, u3 (N), u4 (N·m).
        objective: J = ∫ u1² dt (N²·s), the paper's energy.
        seconds: the solve's wall time.
        resim_errors: the controls re-simulated through the nonlinear model: final position
            error (m), final velocity error (m/s), largest deviation (m); ``None`` if not run.
    """

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    objective: float
    seconds: float
    resim_errors: Optional[Tuple[float, float, float]]


def solve_hop(
    start: Point,
    goal: Point,
    duration: float = 2.0,
    nodes: int = 10,
    approach: int = 2,
    vehicle: str = "paper",
    motor_bounds: bool = False,
    refine: bool = False,
) -> HopResult:
    """Solves one hop from rest at ``start`` to rest at ``goal`` (what ``aps qfcp`` does).

    Args:
        start, goal: ``(x, y, z)`` (m).
        duration: the hop's time (s). nodes: QFCP nodes N.
        approach: 1 (Problem 2, the 3-DoF SOCP only) or 2 (Problem 5, then the 6-DoF QP).
        vehicle: a preset, URDF or TOML file. motor_bounds: per-motor bounds instead of the
            paper's. refine: iterate the 6-DoF QP about its own solution.

    Raises:
        InfeasibleError: no trajectory satisfies the bounds in ``duration``.
        SolverError: the solver failed. InvalidInputError: bad arguments.

    >>> import aps
    >>> h = aps.solve_hop((0.3, 0.4, 1.5), (0.0, 0.0, 0.0))
    >>> h.states.shape, h.controls.shape
    ((10, 12), (10, 4))
    """
    times, states, controls, objective, seconds, resim = _aps.solve_hop(
        _point3(start, "start"),
        _point3(goal, "goal"),
        float(duration),
        int(nodes),
        int(approach),
        str(vehicle),
        bool(motor_bounds),
        bool(refine),
    )
    errors = None if resim is None else (float(resim[0]), float(resim[1]), float(resim[2]))
    return HopResult(times, states, controls, objective, seconds, errors)


def _point3(p: Point, name: str) -> List[float]:
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (3,):
        raise InvalidInputError(f"{name} must be (x, y, z), got shape {a.shape}")
    return [float(v) for v in a]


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
    return json.loads(_aps.vehicle_json(str(spec)))


def run_mission(
    config: Union[None, str, PathLike, Dict[str, Any]] = None,
    *,
    flowers: Optional[int] = None,
    seed: Optional[int] = None,
    wind: Optional[float] = None,
    perception: Optional[bool] = None,
    vehicle: Optional[str] = None,
    repeatable: bool = False,
) -> Dict[str, Any]:
    """Flies a whole mission in the simulator and returns its summary (``summary.json``).

    Args:
        config: ``None`` (the default mission), a path to a mission TOML file, or a dict of
            the same sections (``{"field": {"flowers": 20}, "seed": 3}``); every key left out
            takes the default (``aps mission --print-config``).
        flowers, seed, wind, perception, vehicle: the same overrides as ``aps mission``'s
            options (``wind`` in m/s across the row; gusts scale with it).
        repeatable: record no wall-clock times, so that two runs give equal summaries.

    Returns:
        The summary: ``end``, ``pollinated``, ``path_length``, ``mission_time``, energy, …;
        equal to ``aps mission``'s ``summary.json`` for the same configuration and seed.
    """
    summary = _aps.run_mission_json(
        _spec(config, flowers, seed, wind, perception, vehicle, repeatable)
    )
    return json.loads(summary)


#: The columns of a campaign row (:func:`campaign`).
CAMPAIGN_COLUMNS: Tuple[str, ...] = (
    "index",
    "seed",
    "outcome",
    "reason",
    "flowers",
    "pollinated",
    "missed",
    "false_positives_visited",
    "duplicates_visited",
    "path_length",
    "energy_thrust_squared",
    "mission_time",
    "wall_seconds",
)


def _campaign_row(job: Tuple[int, Dict[str, Any]]) -> Dict[str, Any]:
    """One mission of a campaign as its row (module level: it runs in other processes)."""
    index, kwargs = job
    s = run_mission(**kwargs)
    end = s["end"]
    return {
        "index": index,
        "seed": s["seed"],
        "outcome": end["kind"],
        "reason": end.get("reason"),
        "flowers": s["flowers_in_field"],
        "pollinated": s["pollinated"],
        "missed": s["missed"],
        "false_positives_visited": s["false_positives_visited"],
        "duplicates_visited": s["duplicates_visited"],
        "path_length": s["path_length"],
        "energy_thrust_squared": s["energy_thrust_squared"],
        "mission_time": s["mission_time"],
        "wall_seconds": s["wall_seconds"],
    }


def campaign(
    configs: Sequence[Dict[str, Any]],
    workers: Optional[int] = None,
    backend: str = "process",
    address: Optional[str] = None,
    progress: Optional[bool] = None,
) -> List[Dict[str, Any]]:
    """Runs many missions and returns one row per mission, in the order of ``configs``.

    Args:
        configs: one dict per mission of :func:`run_mission`'s arguments, e.g.
            ``[{"seed": s, "flowers": 20} for s in range(100)]`` (``"config"`` may hold a
            file path or a configuration dict).
        workers: missions at once; default: the machine's cores (``"process"``), the
            cluster's CPUs (``"ray"``).
        backend: ``"process"`` (local processes) or ``"ray"`` (a Ray cluster: the local one
            ``ray.init()`` starts, or the one at ``address``). The rows are the same either way.
        address: a Ray cluster's address (``"ray"`` only); default: start or join a local one.
        progress: draw a progress bar on stderr (missions done, elapsed and estimated time
            left); default: when there are more than 4 missions and stderr is a terminal.

    Returns:
        One dict per mission with :data:`CAMPAIGN_COLUMNS`: seed, outcome (and reason),
        flowers, pollinated, missed, false positives and duplicates visited, path length (m),
        energy ∫u1² dt (N²·s), mission time and wall time (s).

    Raises:
        InvalidInputError: an unknown backend or a bad configuration (before any mission flies).
    """
    import os
    import sys

    jobs = []
    for i, c in enumerate(configs):
        if not isinstance(c, dict):
            raise InvalidInputError(
                f"configs[{i}] must be a dict of run_mission's arguments, got {type(c).__name__}"
            )
        jobs.append((i, dict(c)))
    if workers is not None and int(workers) < 1:
        raise InvalidInputError(f"workers must be at least 1, got {workers}")
    if progress is None:
        progress = len(jobs) > 4 and sys.stderr.isatty()
    done = 0
    import time as _time

    started = _time.monotonic()

    def tick() -> None:
        nonlocal done
        done += 1
        if progress:
            n = len(jobs)
            width = 30
            filled = int(width * done / n)
            elapsed = _time.monotonic() - started
            left = elapsed / done * (n - done)
            bar = "#" * filled + "." * (width - filled)
            end = "\n" if done == n else ""
            print(
                f"\rcampaign [{bar}] {done}/{n} missions, {elapsed:.0f} s, ~{left:.0f} s left ",
                end=end,
                file=sys.stderr,
                flush=True,
            )

    if backend == "process":
        from concurrent.futures import ProcessPoolExecutor, as_completed

        n = int(workers) if workers else (os.cpu_count() or 1)
        rows: List[Optional[Dict[str, Any]]] = [None] * len(jobs)
        with ProcessPoolExecutor(max_workers=max(1, min(n, len(jobs) or 1))) as pool:
            futures = {pool.submit(_campaign_row, j): j[0] for j in jobs}
            for f in as_completed(futures):
                rows[futures[f]] = f.result()
                tick()
        return [r for r in rows if r is not None]
    if backend == "ray":
        try:
            import ray  # type: ignore[import-not-found,import-untyped,unused-ignore]
        except ImportError as e:
            raise InvalidInputError(
                "backend='ray' needs Ray: pip install 'ray>=2.9'"
            ) from e
        if not ray.is_initialized():
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
        remote = ray.remote(_campaign_row)
        if workers:
            remote = remote.options(num_cpus=max(1e-3, (ray.cluster_resources().get("CPU", 1.0)) / int(workers)))
        refs = [remote.remote(j) for j in jobs]
        out: List[Dict[str, Any]] = []
        for r in refs:
            out.append(ray.get(r))
            tick()
        return out
    raise InvalidInputError(f"backend must be 'process' or 'ray', got {backend!r}")


def _spec(
    config: Union[None, str, PathLike, Dict[str, Any]],
    flowers: Optional[int] = None,
    seed: Optional[int] = None,
    wind: Optional[float] = None,
    perception: Optional[bool] = None,
    vehicle: Optional[str] = None,
    repeatable: bool = False,
) -> Dict[str, Any]:
    """A mission as the native module takes it: the configuration's text and the overrides."""
    text, origin = _config_text(config)
    return {
        "config": text,
        "origin": origin,
        "flowers": flowers,
        "seed": seed,
        "wind": wind,
        "perception": perception,
        "vehicle": vehicle,
        "repeatable": bool(repeatable),
    }


def _config_text(config: Union[None, str, PathLike, Dict[str, Any]]) -> Tuple[Optional[str], str]:
    """A configuration as TOML text (or ``None`` for the defaults) and where it came from."""
    if config is None:
        return None, "the configuration"
    if isinstance(config, dict):
        return _toml(config), "the configuration dict"
    try:
        with open(config, encoding="utf-8") as f:
            return f.read(), str(config)
    except OSError as e:
        raise ApsIOError(f"cannot read the configuration {config}: {e}") from e


class World:
    """The simulated world of a mission, to step with your own controller.

    The vehicle's rigid-body physics (rapier), its motors, wind and gusts, the ground, the
    camera's detector and the state-estimate noise of the mission described by ``config``
    and the overrides (as :func:`run_mission`). Each :meth:`step` applies four motor forces
    for one pilot period (:attr:`period`, 5 ms by default).

    >>> import aps
    >>> w = aps.World(flowers=3, seed=1)
    >>> x = w.truth()           # (12,): position, roll/pitch/yaw, velocity, angle rates
    >>> w.step([1.4, 1.4, 1.4, 1.4])
    >>> round(w.time, 3)
    0.005
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = None,
        seed: Optional[int] = None,
        wind: Optional[float] = None,
        perception: Optional[bool] = None,
        vehicle: Optional[str] = None,
    ) -> None:
        self._w = _aps.World(_spec(config, flowers, seed, wind, perception, vehicle))

    @property
    def time(self) -> float:
        """Mission time (s)."""
        return self._w.time

    @property
    def period(self) -> float:
        """One step's duration (s)."""
        return self._w.period

    @property
    def f_max(self) -> float:
        """Largest force of one motor (N)."""
        return self._w.f_max

    @property
    def start(self) -> Tuple[float, float, float]:
        """The take-off point (m)."""
        x, y, z = self._w.start
        return (x, y, z)

    @property
    def crashed(self) -> Optional[str]:
        """Why the vehicle crashed (ground impact, tilt, non-finite state), or ``None``."""
        return self._w.crashed

    @property
    def path_length(self) -> float:
        """Distance flown (m)."""
        return self._w.path_length

    @property
    def energy(self) -> Tuple[float, float]:
        """The energy so far: (∫u1² dt of the thrust produced, N²·s — the summary's
        ``energy_thrust_squared``; the motors' ∫Σf dt, N·s)."""
        a, b = self._w.energy
        return (a, b)

    def truth(self) -> np.ndarray:
        """The true state ``(12,)`` float64."""
        return self._w.truth()

    def estimate(self) -> np.ndarray:
        """The state estimate ``(12,)``: the truth plus the mission's estimate noise."""
        return self._w.estimate()

    def detections(self) -> Optional[np.ndarray]:
        """The last step's camera frame as ``(K, 4)`` rows (id, offset x, y, z from the camera,
        m), or ``None`` when the camera took no frame then."""
        return self._w.detections()

    def motor_forces(self) -> np.ndarray:
        """The motor forces produced now ``(4,)`` (N; they lag the commands)."""
        return self._w.motor_forces()

    def rest(self, seconds: float = 0.5) -> None:
        """Lets the vehicle come to rest with the motors off for ``seconds`` (after landing)."""
        self._w.rest(float(seconds))

    def step(self, motors: Any) -> None:
        """Applies four motor forces (N) for one period; the motors clamp them to [0, F_max].

        Raises:
            InvalidInputError: not four finite numbers.
            MissionError: the simulation failed.
        """
        self._w.step(_motors(motors))


def _motors(motors: Any) -> List[float]:
    m = np.asarray(motors, dtype=np.float64)
    if m.shape != (4,):
        raise InvalidInputError(f"motors must have shape (4,), got {m.shape}")
    return [float(v) for v in m]


#: The per-sample arrays of :attr:`MissionResult.steps` and their shapes (T samples).
STEP_ARRAYS: Tuple[str, ...] = ("time", "state", "reference", "control", "motor_forces", "wind")


@dataclass(frozen=True)
class MissionResult:
    """A flown mission.

    Attributes:
        summary: the summary (``summary.json``: ``end``, ``pollinated``, ``path_length``, …).
        steps: the flight at the log rate (``log.rate_hz``, 50 Hz by default), as float64
            arrays: ``time`` ``(T,)`` s; ``state`` ``(T, 12)`` the true state (position,
            roll/pitch/yaw, velocity, angle rates); ``reference`` ``(T, 12)`` the state the
            controller tracked; ``control`` ``(T, 4)`` [u1 total thrust N, u2..u4 torques N·m];
            ``motor_forces`` ``(T, 4)`` N; ``wind`` ``(T, 3)`` m/s.
        events: the judged mission events in order, each a dict with ``time`` and ``kind``
            (``take_off``, ``survey``, ``detected``, ``pollinated`` with the flower and the
            error, ``missed``, ``duplicate``, ``landed``, …).
    """

    summary: Dict[str, Any]
    steps: Dict[str, np.ndarray]
    events: List[Dict[str, Any]]


class Mission:
    """A mission flown in this process: the autopilot (planner, flight MPC, tracker,
    detection map) flying in the simulated world, judged by the referee — what
    ``aps mission`` runs, to run whole or one pilot period at a time.

    ``config`` and the overrides are :func:`run_mission`'s. :meth:`run` flies to the end;
    :meth:`step` flies one period, optionally with your own motor commands in place of the
    autopilot's (the autopilot still ticks: its plan, hops and events go on and are judged).

    >>> import aps
    >>> m = aps.Mission(flowers=3, seed=1, repeatable=True)
    >>> r = m.run()
    >>> r.summary["end"]["kind"], r.summary["pollinated"]
    ('completed', 3)
    >>> r.steps["state"].shape[1]
    12
    >>> r.summary == aps.run_mission(flowers=3, seed=1, repeatable=True)
    True
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = None,
        seed: Optional[int] = None,
        wind: Optional[float] = None,
        perception: Optional[bool] = None,
        vehicle: Optional[str] = None,
        repeatable: bool = False,
    ) -> None:
        self._m = _aps.Mission(
            _spec(config, flowers, seed, wind, perception, vehicle, repeatable)
        )

    @property
    def time(self) -> float:
        """Mission time (s)."""
        return self._m.time

    @property
    def period(self) -> float:
        """One step's duration (s): the pilot period."""
        return self._m.period

    @property
    def done(self) -> bool:
        """Whether the mission has ended (:attr:`summary` is then set)."""
        return self._m.done

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """The summary once the mission has ended, else ``None``."""
        s = self._m.summary_json()
        return None if s is None else json.loads(s)

    def truth(self) -> np.ndarray:
        """The true state ``(12,)`` now (while flying)."""
        return self._m.truth()

    def plan(self) -> np.ndarray:
        """The autopilot's plan ahead ``(K, 3)`` (while flying)."""
        return self._m.plan()

    def events(self) -> List[Dict[str, Any]]:
        """The judged events so far (see :class:`MissionResult`)."""
        out: List[Dict[str, Any]] = json.loads(self._m.events_json())
        return out

    def steps(self) -> Dict[str, np.ndarray]:
        """The samples so far (see :class:`MissionResult`)."""
        return dict(zip(STEP_ARRAYS, self._m.samples()))

    def step(self, motors: Any = None) -> Optional[Dict[str, Any]]:
        """Flies one pilot period, with the autopilot's motor commands or ``motors`` (4 forces
        in N; the motors clamp them to [0, F_max]) in their place.

        Returns:
            ``None`` while flying; the end (``{"kind": "completed"}``, ``{"kind": "crashed",
            "reason": …}``, …) on the step the mission ends.

        Raises:
            InvalidInputError: ``motors`` is not four finite numbers.
            MissionError: the mission has already ended, or the simulation failed.
        """
        m = None if motors is None else _motors(motors)
        end = self._m.advance(1, m)
        return None if end is None else json.loads(end)

    def run(self, progress: Optional[bool] = None) -> MissionResult:
        """Flies the mission to its end (from where it is) and returns the result.

        Args:
            progress: print the mission time to stderr as it goes; default: when stderr is a
                terminal.
        """
        import sys
        import time as _time

        if progress is None:
            progress = sys.stderr.isatty()
        shown = _time.monotonic()
        while not self.done:
            # Chunks of 2 s of mission time: Ctrl-C is seen between them.
            self._m.advance(max(1, int(round(2.0 / self.period))), None)
            if progress and _time.monotonic() - shown > 0.5:
                shown = _time.monotonic()
                print(f"\rmission: t = {self.time:7.1f} s", end="", file=sys.stderr, flush=True)
        if progress:
            print(f"\rmission: t = {self.time:7.1f} s, done", file=sys.stderr, flush=True)
        summary = self.summary
        assert summary is not None
        return MissionResult(summary=summary, steps=self.steps(), events=self.events())


@dataclass(frozen=True)
class TickResult:
    """What one :meth:`Autopilot.tick` answered.

    Attributes:
        motors: ``(4,)`` motor thrust commands (N) until the next tick.
        control: ``(4,)`` the controls behind them [u1 thrust N, u2..u4 torques N·m].
        reference: ``(12,)`` the state being tracked.
        done: the motors are off and the mission is over.
        events: what the autopilot did in the tick (dicts with ``kind``: ``take_off``,
            ``detected``, ``plan_changed``, ``hop_started``, ``flower_done``, …).
        mpc_action: when the tick re-solved the flight MPC, what it did (``"Solved"``,
            ``"SolveFailedKeptPlan"``, …), else ``None``.
        solve_seconds: the wall time of that control step (s), else ``None``.
    """

    motors: np.ndarray
    control: np.ndarray
    reference: np.ndarray
    done: bool
    events: List[Dict[str, Any]]
    mpc_action: Optional[str] = None
    solve_seconds: Optional[float] = None


class Autopilot:
    """The onboard autopilot alone — detection map, receding-horizon planner, flight MPC and
    tracker — for a loop of your own, e.g. around :class:`World` with a disturbance or a
    sensor model of yours. Built from the same ``config`` and overrides as :class:`World`,
    so that the two describe one mission.

    >>> import aps
    >>> w = aps.World(flowers=2, seed=1)
    >>> a = aps.Autopilot(flowers=2, seed=1)
    >>> a.command("start")
    >>> for _ in range(400):                  # 2 s
    ...     out = a.tick(w.time, w.estimate(), w.detections())
    ...     w.step(out.motors)
    >>> bool(w.truth()[2] > 0.5)              # climbing to its survey height
    True
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = None,
        seed: Optional[int] = None,
        wind: Optional[float] = None,
        perception: Optional[bool] = None,
        vehicle: Optional[str] = None,
    ) -> None:
        self._a = _aps.Autopilot(_spec(config, flowers, seed, wind, perception, vehicle))

    def command(self, command: str) -> None:
        """An operator's command: ``"start"`` (take off, or resume), ``"pause"``,
        ``"return_home"``, ``"land"``.

        Raises:
            InvalidInputError: an unknown command.
            MissionError: the command makes no sense now (e.g. ``pause`` before take-off).
        """
        self._a.command(str(command))

    def tick(self, time: float, estimate: Any, detections: Any = None) -> TickResult:
        """One tick at mission time ``time`` (s) on the state ``estimate`` ``(12,)`` and, if
        the camera took a frame now, its ``detections`` ``(K, 4)`` (id, offset x, y, z from
        the camera, m; :meth:`World.detections`).
        """
        x = np.asarray(estimate, dtype=np.float64)
        if x.shape != (12,):
            raise InvalidInputError(f"estimate must have shape (12,), got {x.shape}")
        d = None
        if detections is not None:
            a = np.asarray(detections, dtype=np.float64)
            if a.ndim != 2 or a.shape[1] != 4:
                raise InvalidInputError(f"detections must have shape (K, 4), got {a.shape}")
            d = [float(v) for v in a.ravel()]
        m, u, r, done, events, solve = self._a.tick(float(time), [float(v) for v in x], d)
        return TickResult(
            motors=m,
            control=u,
            reference=r,
            done=done,
            events=json.loads(events),
            mpc_action=None if solve is None else solve[0],
            solve_seconds=None if solve is None else solve[1],
        )

    def plan(self) -> np.ndarray:
        """The plan ahead ``(K, 3)``: the poses still to visit, in order."""
        return self._a.plan()

    def candidates(self) -> np.ndarray:
        """The flower candidates confirmed so far, ``(K, 4)`` rows (id, x, y, z)."""
        return self._a.candidates()

    def checkpoint(self) -> Dict[str, Any]:
        """The progress as a checkpoint (what ``aps node autopilot --checkpoint`` writes)."""
        out: Dict[str, Any] = json.loads(self._a.checkpoint_json())
        return out


class Referee:
    """The judge of a mission, for a loop of your own around :class:`World`: it traces each
    flower the autopilot reports done to what was really there, decides its outcome
    (pollinated when the vehicle settled and stayed within the reach tolerance of the true
    flower's pose through the dwell; missed, duplicate or false positive otherwise), ends the
    flight on a crash, on leaving the field or at the time limit, and writes the summary —
    the same judge as ``aps mission``'s. Built from the same ``config`` and overrides as the
    :class:`World` it judges.

    Per tick, in this order (what :class:`Mission` does)::

        out = autopilot.tick(world.time, world.estimate(), world.detections())
        judged = referee.observe(world, world.time, out.events)
        if out.done:                      # motors off: landed
            world.rest(0.5)
            end = {"kind": "completed"}   # (or crashed, if world.crashed)
        else:
            referee.watch(world, out.reference, out.solve_seconds)
            world.step(out.motors)
            end = referee.check(world)
        ...
        summary = referee.summary(world, end)
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = None,
        seed: Optional[int] = None,
        wind: Optional[float] = None,
        perception: Optional[bool] = None,
        vehicle: Optional[str] = None,
        repeatable: bool = False,
    ) -> None:
        self._r = _aps.Referee(
            _spec(config, flowers, seed, wind, perception, vehicle, repeatable)
        )

    def observe(self, world: World, time: float, events: List[Dict[str, Any]]) -> List[Dict[str, Any]]:
        """Judges the autopilot's ``events`` of a tick (:attr:`TickResult.events`, or your
        own: ``{"kind": "pollinating", "candidate": i}`` then ``{"kind": "flower_done",
        "candidate": i, "settled": True}``) at ``time`` against ``world``; returns the mission
        events they gave (``pollinated``, ``missed``, ``duplicate``, …)."""
        out: List[Dict[str, Any]] = json.loads(
            self._r.observe(world._w, float(time), json.dumps(list(events)))
        )
        return out

    def watch(self, world: World, reference: Any, solve_seconds: Optional[float] = None) -> None:
        """Watches the true state once per tick: tracking error against ``reference`` (12,),
        and the distance from the pose of the flower being dwelt at; ``solve_seconds`` is the
        tick's flight-MPC re-solve time, if it re-solved (:attr:`TickResult.solve_seconds`)."""
        r = np.asarray(reference, dtype=np.float64)
        if r.shape != (12,):
            raise InvalidInputError(f"reference must have shape (12,), got {r.shape}")
        s = None if solve_seconds is None else float(solve_seconds)
        self._r.watch(world._w, [float(v) for v in r], s)

    def check(self, world: World) -> Optional[Dict[str, Any]]:
        """How the flight must end now (``{"kind": "crashed", "reason": …}``,
        ``{"kind": "time_limit"}``), or ``None``."""
        e = self._r.check(world._w)
        return None if e is None else json.loads(e)

    def summary(self, world: World, end: Dict[str, Any]) -> Dict[str, Any]:
        """The summary of the flight that ended with ``end`` (as ``summary.json``)."""
        out: Dict[str, Any] = json.loads(self._r.summary(world._w, json.dumps(end)))
        return out

    def flowers(self) -> np.ndarray:
        """The true flowers ``(N, 4)`` (id, x, y, z) — the judge's knowledge, not the
        autopilot's."""
        return self._r.flowers()

    @property
    def field(self) -> Tuple[float, float, float, float]:
        """The field: (x_min, x_max, y_min, y_max) in m."""
        a, b, c, d = self._r.field
        return (a, b, c, d)

    @property
    def ceiling(self) -> float:
        """The survey altitude (m); a flight more than 20 m above it has left the field."""
        return self._r.ceiling

    @property
    def standoff(self) -> float:
        """Height of a flower's pose above the flower (m)."""
        return self._r.standoff

    @property
    def reach_tolerance(self) -> float:
        """Largest distance from a flower's pose that still pollinates (m)."""
        return self._r.reach_tolerance

    @property
    def dwell(self) -> float:
        """How long the vehicle dwells at a flower (s)."""
        return self._r.dwell


@dataclass(frozen=True)
class Next:
    """What the receding-horizon planner says to do next.

    Attributes:
        kind: ``"waypoint"`` (fly to waypoint ``id`` at ``target``), ``"transit"`` (nothing in
            the horizon: fly along the row to ``target``) or ``"done"`` (every known waypoint is
            visited and the drone is at the row's end).
        id: the waypoint's id (``None`` unless ``kind == "waypoint"``).
        target: ``(3,)`` where to fly (``None`` when done).
        replanned: whether this call replanned.
    """

    kind: str
    id: Optional[int]
    target: Optional[np.ndarray]
    replanned: bool


class RecedingHorizon:
    """The receding-horizon path planner the autopilot flies by (the paper's path-planning
    MPC): it keeps the known waypoints, and at each replan plans an open path from the drone
    over the unvisited ones no further than ``distance_horizon`` ahead along the row (+x),
    with ``method``. It replans at the start, when the map changed (:meth:`add`,
    :meth:`remove`, :meth:`mark_visited`) and at least every ``time_horizon`` seconds.

    >>> import aps, numpy as np
    >>> h = aps.RecedingHorizon(row_end=10.0, method="exact")
    >>> h.add(np.array([[6.0, 1.0, 0.2], [2.0, 1.0, 0.2], [4.0, 1.0, 0.2]]))
    >>> n = h.next([0.0, 1.0, 0.2], time=0.0)
    >>> n.kind, n.id, h.plan().tolist()
    ('waypoint', 1, [1, 2, 0])
    """

    def __init__(
        self,
        row_end: float = 100.0,
        distance_horizon: float = 20.0,
        time_horizon: float = 60.0,
        method: str = "ga",
        seed: int = 0,
        time_limit: Optional[float] = None,
    ) -> None:
        self._h = _aps.RecedingHorizon(
            float(row_end),
            float(distance_horizon),
            float(time_horizon),
            str(method),
            int(seed),
            None if time_limit is None else float(time_limit),
        )
        self._next_id = 0

    def add(self, points: Any, ids: Any = None) -> None:
        """Adds waypoints ``(N, 3)`` (or moves known ones) with ``ids`` ``(N,)``; default ids
        count on from the last one given (0, 1, 2, … for a first call)."""
        pts = _points(points)
        if ids is None:
            ids_list = list(range(self._next_id, self._next_id + len(pts)))
        else:
            a = np.asarray(ids)
            if a.shape != (len(pts),) or a.dtype.kind not in "iu" or (a < 0).any():
                raise InvalidInputError(
                    f"ids must be {len(pts)} non-negative integers, got shape {a.shape} dtype {a.dtype}"
                )
            ids_list = [int(i) for i in a]
        self._h.add(pts, ids_list)
        if ids_list:
            self._next_id = max(self._next_id, max(ids_list) + 1)

    def remove(self, ids: Sequence[int]) -> None:
        """Removes waypoints by id (e.g. false positives); unknown ids are ignored."""
        self._h.remove([int(i) for i in ids])

    def mark_visited(self, id: int) -> bool:
        """Marks waypoint ``id`` visited; ``False`` if it is unknown."""
        return self._h.mark_visited(int(id))

    def next(self, position: Point, time: float) -> Next:
        """Replans if due, then says what to do next from ``position`` ``(3,)`` at mission
        time ``time`` (s)."""
        p = _point3(position, "position")
        kind, id, target, replanned = self._h.next(p, float(time))
        return Next(kind=kind, id=None if id < 0 else id, target=target, replanned=replanned)

    def plan(self) -> np.ndarray:
        """The current plan: waypoint ids ``(K,)`` int64 in visiting order."""
        return self._h.plan()

    @property
    def counts(self) -> Tuple[int, int]:
        """(known, visited) waypoints."""
        return self._h.counts()

    @property
    def stats(self) -> Dict[str, Any]:
        """The planner's work: replans, total and largest solve time (s), largest window."""
        r, total, most, window = self._h.stats()
        return {"replans": r, "solve_seconds": total, "max_solve_seconds": most, "max_window": window}


class Pilot:
    """Flies hops the way the autopilot does — the flight MPC plans each hop, the tracker
    follows the plan — for a vehicle of the mission ``config`` (its ``[autopilot.pilot]``
    settings). A hop's time starts at :meth:`start_hop`; call :meth:`control` every
    :attr:`period` with the measured state; after the hop's end it holds the target.

    >>> import aps
    >>> w, p = aps.World(flowers=1), aps.Pilot()
    >>> x = w.truth()
    >>> goal = list(x[:2]) + [1.5] + [0.0] * 9
    >>> duration = p.start_hop(x, goal)
    >>> for k in range(int((duration + 1.0) / p.period)):
    ...     motors, _, _ = p.control(k * p.period, w.estimate())
    ...     w.step(motors)
    >>> bool(abs(w.truth()[2] - 1.5) < 0.1)
    True
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        vehicle: Optional[str] = None,
    ) -> None:
        self._p = _aps.Pilot(_spec(config, vehicle=vehicle))

    @property
    def period(self) -> float:
        """The control period (s)."""
        return self._p.period

    def start_hop(self, state: Any, target: Any) -> float:
        """Starts a hop from the measured ``state`` ``(12,)`` to ``target`` (``(3,)`` a point
        to stop at, or a ``(12,)`` state); returns the hop's duration (s)."""
        x = np.asarray(state, dtype=np.float64)
        t = np.asarray(target, dtype=np.float64)
        if t.shape == (3,):
            t = np.concatenate([t, np.zeros(9)])
        if x.shape != (12,) or t.shape != (12,):
            raise InvalidInputError(
                f"state must have shape (12,) and target (3,) or (12,), got {x.shape} and {t.shape}"
            )
        return self._p.start_hop([float(v) for v in x], [float(v) for v in t])

    def control(self, t: float, state: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At hop time ``t`` (s) with the measured ``state`` ``(12,)``: the motor forces
        ``(4,)`` (N, within [0, F_max]), the controls ``(4,)`` and the reference ``(12,)``."""
        x = np.asarray(state, dtype=np.float64)
        if x.shape != (12,):
            raise InvalidInputError(f"state must have shape (12,), got {x.shape}")
        return self._p.control(float(t), [float(v) for v in x])


@dataclass(frozen=True)
class MpcStep:
    """What one :meth:`Mpc.step` answered.

    Attributes:
        control: ``(4,)`` the plan's control at ``t`` [u1 thrust N, u2..u4 torques N·m].
        reference: ``(12,)`` the plan's state at ``t`` (for a tracking layer).
        action: what the re-solve did (``"solved"``, ``"solve_failed_kept_plan"``,
            ``"hover"``, ``"non_finite_discarded"``), or ``None`` when this step did not
            re-solve.
    """

    control: np.ndarray
    reference: np.ndarray
    action: Optional[str]


class Mpc:
    """The shrinking-horizon flight MPC of one hop: the QFCP over the whole hop (``nodes``
    over ``duration`` s), re-solved from the measured state every ``steps_per_solve`` node
    steps over the nodes that remain. Every solver it needs is built here; a re-solve only
    changes numbers.

    >>> import aps
    >>> mpc = aps.Mpc()                       # the paper's vehicle, N = 11 over 2 s
    >>> mpc.start_hop([0.3, 0.4, 1.5])
    >>> s = mpc.step(0.0, [0.0, 0.0, 1.0] + [0.0] * 9)
    >>> s.action, s.control.shape, s.reference.shape
    ('solved', (4,), (12,))
    >>> mpc.step(0.2, [0.0, 0.0, 1.0] + [0.0] * 9).action is None    # next re-solve at 0.4 s
    True
    """

    def __init__(
        self,
        vehicle: str = "paper",
        nodes: int = 11,
        duration: float = 2.0,
        steps_per_solve: int = 2,
        approach: int = 2,
        motor_bounds: bool = False,
    ) -> None:
        self._m = _aps.Mpc(
            str(vehicle), int(nodes), float(duration), int(steps_per_solve), int(approach),
            bool(motor_bounds),
        )

    @property
    def dt(self) -> float:
        """The node step (s)."""
        return self._m.dt

    def start_hop(self, target: Any) -> None:
        """Starts a hop to ``target``: ``(3,)`` a position to stop at, or a full ``(12,)``
        state."""
        t = np.asarray(target, dtype=np.float64)
        if t.shape == (3,):
            t = np.concatenate([t, np.zeros(9)])
        if t.shape != (12,):
            raise InvalidInputError(f"target must have shape (3,) or (12,), got {t.shape}")
        self._m.start_hop([float(v) for v in t])

    def step(self, t: float, state: Any) -> MpcStep:
        """At hop time ``t`` (s since :meth:`start_hop`) with the measured ``state`` ``(12,)``:
        re-solves if ``t`` reached the next re-solve node, and returns the plan at ``t``."""
        x = np.asarray(state, dtype=np.float64)
        if x.shape != (12,):
            raise InvalidInputError(f"state must have shape (12,), got {x.shape}")
        u, r, action = self._m.step(float(t), [float(v) for v in x])
        return MpcStep(control=u, reference=r, action=action)

    def solve_times(self) -> List[float]:
        """The wall time of every solve of the current hop (s)."""
        return self._m.solve_times()


@dataclass(frozen=True)
class Channel:
    """One channel of an MCAP log.

    Attributes:
        topic: e.g. ``"/aps/state"``.
        schema: the schema's name (``"aps.State"``, ``"foxglove.PoseInFrame"``, …).
        encoding: ``"json"`` (APS's own channels) or ``"protobuf"`` (Foxglove's).
        time: ``(T,)`` float64, each message's log time (s of mission time).
        columns: JSON channels: each field present in every message as an array — numbers
            ``(T,)`` float64, fixed-length lists of numbers ``(T, k)`` float64 — or, for other
            values (strings, lists of objects), a list of length T. Protobuf channels: ``{}``.
        messages: JSON channels: the messages as dicts; protobuf channels: ``None`` (open
            those in Foxglove).
    """

    topic: str
    schema: str
    encoding: str
    time: np.ndarray
    columns: Dict[str, Any]
    messages: Optional[List[Dict[str, Any]]]

    def __getitem__(self, field: str) -> Any:
        return self.columns[field]


def _columns(messages: List[Dict[str, Any]]) -> Dict[str, Any]:
    if not messages:
        return {}
    keys = [k for k in messages[0] if all(k in m for m in messages)]
    out: Dict[str, Any] = {}
    for k in keys:
        vals = [m[k] for m in messages]

        def number(v: Any) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool)

        if all(number(v) for v in vals):
            out[k] = np.asarray(vals, dtype=np.float64)
        elif all(isinstance(v, list) and all(number(x) for x in v) for v in vals) and len(
            {len(v) for v in vals}
        ) == 1 and vals[0]:
            out[k] = np.asarray(vals, dtype=np.float64).reshape(len(vals), -1)
        else:
            out[k] = vals
    return out


@dataclass(frozen=True)
class Log:
    """An APS MCAP log (``mission.mcap``) read into numpy (:func:`read_log`).

    Attributes:
        channels: topic → :class:`Channel` (``log["/aps/state"]["position"]`` is ``(T, 3)``).
        summary: the mission summary stored in the file (``summary.json``), if it got that far.
        metadata: the metadata records, name → key → value (``aps.config``: seed, field and
            settings; ``aps.summary``).
        attachments: name → bytes (``mission.toml``: the configuration the mission ran).
        truncated: ``None`` if the file was read to its end; else why it stopped early (a
            recorder killed mid-mission: the complete chunks before it are all here).
    """

    channels: Dict[str, Channel]
    summary: Optional[Dict[str, Any]]
    metadata: Dict[str, Dict[str, str]]
    attachments: Dict[str, bytes]
    truncated: Optional[str]

    def __getitem__(self, topic: str) -> Channel:
        try:
            return self.channels[topic]
        except KeyError:
            raise KeyError(
                f"no channel {topic!r} in the log; it has {sorted(self.channels)}"
            ) from None


def read_log(path: Union[str, PathLike]) -> Log:
    """Reads an MCAP log written by ``aps mission`` (or ``aps launch``'s recorder) into numpy
    arrays per channel.

    After ``aps mission --flowers 3 --seed 1 --out run``::

        log = aps.read_log("run/mission.mcap")
        log["/aps/state"]["position"]        # (T, 3) float64, at the log rate
        log["/aps/state"].time               # (T,) s
        log["/aps/events"]["kind"]           # ["take_off", "survey", …]
        log.summary["pollinated"]

    Raises:
        ApsIOError: the file cannot be read.
        InvalidInputError: it is not an MCAP file, or it is damaged (a record whose CRC or
            compression does not check: not a file cut short, which ``truncated`` reports).
    """
    metadata, attachments, channels, stopped = _aps.read_log_raw(os.fspath(path))
    out: Dict[str, Channel] = {}
    for topic, schema, encoding, times, text in channels:
        msgs = json.loads(text) if encoding == "json" else None
        out[topic] = Channel(
            topic=topic,
            schema=schema,
            encoding=encoding,
            time=np.asarray(times, dtype=np.float64) * 1e-9,
            columns=_columns(msgs) if msgs is not None else {},
            messages=msgs,
        )
    summary = None
    if "aps.summary" in metadata and "json" in metadata["aps.summary"]:
        summary = json.loads(metadata["aps.summary"]["json"])
    return Log(
        channels=out,
        summary=summary,
        metadata=metadata,
        attachments={name: bytes(data) for name, _media, data in attachments},
        truncated=stopped,
    )


def _toml(d: Dict[str, Any], prefix: str = "") -> str:
    """A dict of sections as TOML text (tables, numbers, strings, booleans, lists)."""
    scalars = []
    tables = []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            scalars.append(f"{k} = {_toml_value(v)}")
    out = ""
    if scalars:
        if prefix:
            out += f"[{prefix}]\n"
        out += "\n".join(scalars) + "\n"
    for k, v in tables:
        out += _toml(v, f"{prefix}.{k}" if prefix else k)
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, np.integer, np.floating)):
        return repr(float(v)) if isinstance(v, (float, np.floating)) else str(int(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InvalidInputError(f"cannot write {v!r} ({type(v).__name__}) into a configuration")
