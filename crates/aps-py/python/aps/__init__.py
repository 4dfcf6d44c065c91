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
from ._plan import FleetResult, HopResult, METHODS, PlanResult, plan, plan_fleet, solve_hop
from ._maps import (
    detect_flowers,
    generate_map,
    load_map,
    read_ortho,
    render_ortho,
    save_map,
    vehicle,
)
from ._aps import (
    Autopilot,
    Mission,
    MissionResult,
    Mpc,
    MpcStep,
    Next,
    Pilot,
    PilotStep,
    RecedingHorizon,
    Referee,
    STEP_ARRAYS,
    TickResult,
    World,
    run_mission,
)
from ._campaign import CAMPAIGN_COLUMNS, campaign
from ._log import Channel, Log, read_log

__version__: str = _aps.__version__

__all__ = [
    "ApsError",
    "ApsIOError",
    "FleetResult",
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
    "PilotStep",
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
    "plan_fleet",
    "read_log",
    "read_ortho",
    "render_ortho",
    "run_mission",
    "save_map",
    "solve_hop",
    "vehicle",
]
