"""Path planning, fleets and single hops: :func:`aps.plan`, :func:`aps.plan_fleet`,
:func:`aps.solve_hop`."""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from . import _aps
from ._util import Point, _point, _point3, _points


#: The planning methods (``dfj`` needs a build with the ``highs`` feature).
METHODS: Tuple[str, ...] = ("ga", "paper-ga", "exact", "mtz", "dfj")


#: A planned visiting order (a frozen native class): ``order`` ``(K,)`` int64, indices into the
#: planned ``points`` in visiting order (with no ``start`` given, the first point is the start
#: and ``order[0] == 0``); ``length``, the path's length (m), from the start to the end (or
#: the last point); ``status``, ``"optimal"`` (proven), ``"feasible"``, ``"time_limit"`` or
#: ``"node_limit"``; ``lower_bound``, the proven lower bound on the length (exact methods),
#: else ``None``; ``seconds``, the solver's wall time; ``iterations``, the solver's iterations
#: (generations, subgradient steps); ``nodes``, branch-and-bound nodes (exact methods).
PlanResult = _aps.PlanResult


def plan(
    points: Any,
    start: Optional[Point] = None,
    end: Optional[Point] = None,
    method: str = "ga",
    seed: int = 0,
    time_limit: Optional[float] = None,
    effort: Optional[str] = None,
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
        effort: how hard ``"ga"`` searches after its GA: ``"thorough"`` (``None``, the
            default: two starts, 6 kicks per point each) or ``"quick"`` (one start, 2 kicks per
            point: the onboard horizon's); as ``aps plan --effort``. Other methods refuse it.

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
    return _aps.plan(
        a,
        _point(start, "start"),
        _point(end, "end"),
        str(method),
        int(seed),
        time_limit,
        None if effort is None else str(effort),
    )


#: A fleet's routes (a frozen native class): ``sorties``, per drone its sorties in the order
#: flown, each an ``(M,)`` int64 array of indices into the planned ``points`` in visiting order
#: (a drone that does not fly has none; without batteries every drone flies at most one);
#: ``times`` ``(K,)``, each drone's time (s): path length / speed + hover × flowers over its
#: sorties, and a swap between each two; ``makespan``, the longest (s); ``lower_bound``, a proven
#: lower bound on the least makespan (s); ``gap``, (makespan − bound) / bound; ``seconds``, the
#: planner's wall time.
FleetResult = _aps.FleetResult


def plan_fleet(
    points: Any,
    drones: int,
    speed: float,
    hover: float,
    start: Optional[Point] = None,
    end: Optional[Point] = None,
    endurance: Optional[float] = None,
    swap: float = 0.0,
    seed: int = 0,
    time_limit: Optional[float] = None,
) -> FleetResult:
    """Shares ``points`` among ``drones`` drones from one launch point, minimising the
    makespan (the longest drone's time); what ``aps plan --drones`` does.

    Args:
        points: ``(N, 2)`` or ``(N, 3)`` positions (m).
        drones: how many drones (1 to 64).
        speed: cruise speed (m/s) of the time model (path length / speed).
        hover: hover time at each point (s).
        start: the launch point; ``None``: ``points[0]``, which no drone then visits. An
            ``(x, y)`` start over 3-D points is at the flowers' default height (0.2 m).
        end: where every drone's last sortie ends; ``None``: at its last point.
        endurance: with batteries, the longest a sortie may take, flight and hover (s); the
            drones come back to the launch point for a swap between sorties.
        swap: with ``endurance``, the time of a battery swap (s).
        seed: random seed of the single path the routes start from.
        time_limit: seconds for that single path.

    Returns:
        FleetResult: the drones' sorties and times, the makespan and its bound; the same as
        ``aps plan --drones … --json`` for the same inputs and seed.

    Raises:
        InvalidInputError: a wrong shape, a non-finite coordinate, a bad setting, or a point
            too far for a sortie of its own within ``endurance`` (named).

    >>> import numpy as np, aps
    >>> pts = np.array([[10.0, 0.0], [11.0, 0.0], [-10.0, 0.0], [-11.0, 0.0]])
    >>> r = aps.plan_fleet(pts, drones=2, speed=1.0, hover=0.0, start=(0.0, 0.0))
    >>> sorted(sorted(s.tolist()) for d in r.sorties for s in d)
    [[0, 1], [2, 3]]
    >>> round(r.makespan, 6)
    11.0
    """
    a = _points(points)
    return _aps.plan_fleet(
        a,
        _point(start, "start"),
        _point(end, "end"),
        int(drones),
        float(speed),
        float(hover),
        None if endurance is None else float(endurance),
        float(swap),
        int(seed),
        None if time_limit is None else float(time_limit),
    )


#: One hop's solved flight-control problem (3-DoF SOCP, then the 6-DoF QP; a frozen native
#: class): ``times`` ``(N,)`` node times (s), from 0 to the hop's duration; ``states``
#: ``(N, 12)`` states at the nodes: position (m), roll/pitch/yaw (rad), velocity (m/s),
#: Euler-angle rates (rad/s); ``controls`` ``(N, 4)``: u1 (N), u2, u3 (N), u4 (N·m);
#: ``objective``, J = ∫ u1² dt (N²·s), the paper's energy; ``seconds``, the solve's wall time;
#: ``resim_errors``, the controls re-simulated through the nonlinear model: final position
#: error (m), final velocity error (m/s), largest deviation (m); ``None`` if not run.
HopResult = _aps.HopResult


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
    return _aps.solve_hop(
        _point3(start, "start"),
        _point3(goal, "goal"),
        float(duration),
        int(nodes),
        int(approach),
        str(vehicle),
        bool(motor_bounds),
        bool(refine),
    )
