"""Missions: run one, run a campaign, or step the world, the autopilot and the referee."""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _aps
from ._errors import InvalidInputError
from ._util import _motors, _spec


def run_mission(
    config: Union[None, str, PathLike, Dict[str, Any]] = None,
    *,
    flowers: Optional[int] = None,
    seed: Optional[int] = None,
    wind: Optional[float] = None,
    perception: Union[None, bool, str] = None,
    vehicle: Optional[str] = None,
    repeatable: bool = False,
) -> Dict[str, Any]:
    """Flies a whole mission in the simulator and returns its summary (``summary.json``).

    Args:
        config: ``None`` (the default mission), a path to a mission TOML file, or a dict of
            the same sections (``{"field": {"flowers": 20}, "seed": 3}``); every key left out
            takes the default (``aps mission --print-config``).
        flowers, seed, wind, perception, vehicle: the same overrides as ``aps mission``'s
            options (``wind`` in m/s across the row; gusts scale with it; ``perception`` as
            the file spells it: ``False``/``"off"``, ``True``/``"detections"`` or
            ``"images"``, the onboard detector on rendered camera frames, about real time).
        repeatable: record no wall-clock times, so that two runs give equal summaries.

    Returns:
        The summary: ``end``, ``pollinated``, ``path_length``, ``mission_time``, energy, …;
        equal to ``aps mission``'s ``summary.json`` for the same configuration and seed.
    """
    summary: Dict[str, Any] = _aps.run_mission(
        _spec(config, flowers, seed, wind, perception, vehicle, repeatable)
    )
    return summary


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
        perception: Union[None, bool, str] = None,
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
        perception: Union[None, bool, str] = None,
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
        s: Optional[Dict[str, Any]] = self._m.summary()
        return s

    def truth(self) -> np.ndarray:
        """The true state ``(12,)`` now (while flying)."""
        return self._m.truth()

    def plan(self) -> np.ndarray:
        """The autopilot's plan ahead ``(K, 3)`` (while flying)."""
        return self._m.plan()

    def events(self) -> List[Dict[str, Any]]:
        """The judged events so far (see :class:`MissionResult`)."""
        out: List[Dict[str, Any]] = self._m.events()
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
        end: Optional[Dict[str, Any]] = self._m.advance(1, m)
        return end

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


#: What one :meth:`Autopilot.tick` answered (a frozen native class): ``motors`` ``(4,)`` motor
#: thrust commands (N) until the next tick; ``control`` ``(4,)`` the controls behind them [u1
#: thrust N, u2..u4 torques N·m]; ``reference`` ``(12,)`` the state being tracked; ``done``: the
#: motors are off and the mission is over; ``events``: what the autopilot did in the tick (dicts
#: with ``kind``: ``take_off``, ``detected``, ``plan_changed``, ``hop_started``,
#: ``flower_done``, …); ``mpc_action``: when the tick re-solved the flight MPC, what it did
#: (``"Solved"``, ``"SolveFailedKeptPlan"``, …), else ``None``; ``solve_seconds``: the wall time
#: of that control step (s), else ``None``.
TickResult = _aps.TickResult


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
        perception: Union[None, bool, str] = None,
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
            d = a.ravel().tolist()
        return self._a.tick(float(time), x.tolist(), d)

    def plan(self) -> np.ndarray:
        """The plan ahead ``(K, 3)``: the poses still to visit, in order."""
        return self._a.plan()

    def candidates(self) -> np.ndarray:
        """The flower candidates confirmed so far, ``(K, 4)`` rows (id, x, y, z)."""
        return self._a.candidates()

    def checkpoint(self) -> Dict[str, Any]:
        """The progress as a checkpoint (what ``aps node autopilot --checkpoint`` writes)."""
        out: Dict[str, Any] = self._a.checkpoint()
        return out


class Referee:
    """The judge of a mission and the world it judges, stepped with an answerer of yours: each
    :meth:`step` is the mission's one step (the same as :class:`Mission`'s and ``aps mission``'s,
    written once in Rust) — the world senses, ``answer`` answers the tick, the referee judges
    the answer on the truth (pollinated when the vehicle settled and stayed within the reach
    tolerance of the true flower's pose through the dwell; missed, duplicate or false positive
    otherwise; a crash, leaving the field, the time limit), the world steps. Built from the same
    ``config`` and overrides as the :class:`Autopilot` it judges.

    ``answer`` is an :class:`Autopilot` (stepped natively, as :class:`Mission` steps it) or a
    callable ``answer(time, estimate, detections)`` of yours that returns four motor forces
    (N) or a :class:`TickResult` (e.g. an :class:`Autopilot`'s, changed): a controller, a
    sensor model or a fault of your own in the loop.

    >>> import aps
    >>> r = aps.Referee(flowers=2, seed=1)
    >>> a = aps.Autopilot(flowers=2, seed=1)
    >>> a.command("start")
    >>> end = None
    >>> while end is None:
    ...     end = r.step(a, steps=1000)
    >>> end, r.summary()["pollinated"]
    ({'kind': 'completed'}, 2)
    """

    def __init__(
        self,
        config: Union[None, str, PathLike, Dict[str, Any]] = None,
        *,
        flowers: Optional[int] = None,
        seed: Optional[int] = None,
        wind: Optional[float] = None,
        perception: Union[None, bool, str] = None,
        vehicle: Optional[str] = None,
    ) -> None:
        self._r = _aps.Referee(_spec(config, flowers, seed, wind, perception, vehicle, True))

    def step(
        self,
        answer: Union["Autopilot", Callable[[float, np.ndarray, Optional[np.ndarray]], Any]],
        steps: int = 1,
        motors: Any = None,
    ) -> Optional[Dict[str, Any]]:
        """Up to ``steps`` pilot periods, ``answer`` answering each tick (``motors``, four
        forces in N, in place of its commands); returns how the mission ended (``{"kind":
        "completed"}``, ``{"kind": "crashed", "reason": …}``, …) once it has, else ``None``.

        Raises:
            MissionError: the mission has ended.
            InvalidInputError: an answer that is neither motors nor a :class:`TickResult`.
        """
        a = answer._a if isinstance(answer, Autopilot) else answer
        m = None if motors is None else _motors(motors)
        end: Optional[Dict[str, Any]] = self._r.step(a, int(steps), m)
        return end

    @property
    def done(self) -> bool:
        """Whether the mission has ended."""
        return self._r.done

    @property
    def time(self) -> float:
        """Mission time (s)."""
        return self._r.time

    def truth(self) -> np.ndarray:
        """The true state ``(12,)`` now — the judge's knowledge, not the autopilot's."""
        return self._r.truth()

    def events(self) -> List[Dict[str, Any]]:
        """The judged events so far (``{"time": …, "kind": "pollinated", …}``)."""
        out: List[Dict[str, Any]] = self._r.events()
        return out

    def summary(self) -> Dict[str, Any]:
        """The summary (as ``summary.json``): the final one once the mission has ended, else the
        summary so far (ended ``interrupted``)."""
        out: Dict[str, Any] = self._r.summary()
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
