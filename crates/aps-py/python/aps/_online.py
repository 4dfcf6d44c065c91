"""The onboard parts on their own: the receding-horizon planner, the pilot, the MPC."""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _aps
from ._errors import InvalidInputError
from ._util import Point, _point3, _points, _spec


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
