"""Campaigns of missions on local cores or on Ray, and the names of a mission's columns and
arrays. The mission classes themselves (:class:`aps.Mission`, :class:`aps.World`,
:class:`aps.Autopilot`, :class:`aps.Referee`) and :func:`aps.run_mission` are native."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

from ._aps import run_mission
from ._errors import InvalidInputError


#: The columns of a campaign row (:func:`campaign`). A fleet's row (``drones=K`` among the
#: mission's arguments) sums its drones' counts, path lengths and energies; its
#: ``mission_time`` is its makespan, ``energy_per_drone`` each drone's ∫u1² dt.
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
    "drones",
    "makespan",
    "energy_per_drone",
    "separation_violations",
    "collisions",
)


def _campaign_row(job: Tuple[int, Dict[str, Any]]) -> Dict[str, Any]:
    """One mission of a campaign as its row (module level: it runs in other processes)."""
    index, kwargs = job
    s = run_mission(**kwargs)
    end = s["end"]
    if "drones" in s:
        # A fleet's summary: each drone's summary under "drones".
        parts = s["drones"]
        first = parts[0]
        return {
            "index": index,
            "seed": first["seed"],
            "outcome": end["kind"],
            "reason": end.get("reason"),
            "flowers": s["flowers_in_field"],
            "pollinated": s["pollinated"],
            "missed": sum(d["missed"] for d in parts),
            "false_positives_visited": sum(d["false_positives_visited"] for d in parts),
            "duplicates_visited": s["duplicates"],
            "path_length": sum(d["path_length"] for d in parts),
            "energy_thrust_squared": sum(d["energy_thrust_squared"] for d in parts),
            "mission_time": s["makespan"],
            "wall_seconds": first["wall_seconds"],
            "drones": len(parts),
            "makespan": s["makespan"],
            "energy_per_drone": [d["energy_thrust_squared"] for d in parts],
            "separation_violations": s["separation_violations"],
            "collisions": s["collisions"],
        }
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
        "drones": 1,
        "makespan": s["mission_time"],
        "energy_per_drone": [s["energy_thrust_squared"]],
        "separation_violations": 0,
        "collisions": 0,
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
        energy ∫u1² dt (N²·s), mission time and wall time (s); and the fleet's columns (1
        drone for a single mission): drones, makespan (s), energy per drone (N²·s),
        separation violations and collisions.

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
