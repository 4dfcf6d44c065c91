#!/usr/bin/env python3
"""`aps plan --drones` side by side with OR-Tools and PyVRP (issue 27 item 1).

For each instance (a flower map written by `aps field`, K drones from a launch point, free
end) all three use the same time model: path length / speed + hover × flowers per drone, and
the makespan (the longest drone's time) is what counts. Every time reported is recomputed here
in floating point from the routes each solver returns, by one function.

Neither reference minimises a makespan well as it stands (OR-Tools' global span cost left
two of four vehicles unused after 10 s on the 400-flower beds; PyVRP has no makespan
objective), so both get the standard treatment of a min-max problem: a cap on every route's
duration, and a search on the cap. Each reference has `--seconds` (default 30) in all, cut
into `--steps` (default 6) solves of equal length; the first cap is 1.1 × APS's proven lower
bound (the one figure they are given), a solve that meets the cap lowers it to halfway
between the best makespan found and the highest cap that failed (or the bound), a solve that
does not raises it by 10% (until a solve has met one) or to halfway. Each solve minimises the
total time under the cap: OR-Tools by guided local search from the cheapest-arc start, PyVRP
by its iterated local search. The best makespan any solve met is the reference's answer.

Needs `pip install -r scripts/requirements-compare.txt` (OR-Tools, PyVRP, numpy) and the aps
binary (`cargo build --release`). Prints a Markdown table, a row per instance:

    python scripts/fleet_compare.py --maps beds400.csv field1000.csv --drones 2 4 8
"""

import argparse
import csv
import functools
import json
import math
import subprocess
import sys
import time


def read_map(path):
    """The flowers of an `aps field` CSV: (id, (x, y, z))."""
    with open(path) as f:
        return [
            (int(r["id"]), (float(r["x"]), float(r["y"]), float(r.get("z") or 0.0)))
            for r in csv.DictReader(f)
        ]


def route_times(xy, routes, speed, hover):
    """Each route's time: from the launch point xy[0] through its points (indices into xy,
    3-D as aps has them), free end."""
    times = []
    for r in routes:
        t, prev = 0.0, 0
        for i in r:
            t += math.dist(xy[prev], xy[i]) / speed + hover
            prev = i
        times.append(t)
    return times


def travel_ms(xy, speed):
    """Travel times (ms, integers: both solvers work in integers) between the points xy; row
    and column len(xy) are a free end, reached from anywhere at no cost. Built once per
    instance (the capped solves share it)."""
    return _travel_ms(tuple(map(tuple, xy)), speed)


@functools.lru_cache(maxsize=2)
def _travel_ms(xy, speed):
    n = len(xy)
    m = [[int(round(1000.0 * math.dist(xy[i], xy[j]) / speed)) for j in range(n)] for i in range(n)]
    for row in m:
        row.append(0)
    m.append([10**9] * n + [0])
    return m


def ortools_capped(xy, k, speed, hover, cap, seconds):
    """OR-Tools routing: every route's time at most `cap` (s), total time minimised; the
    routes (indices into xy) or None if no solution met the cap."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(xy)
    travel = travel_ms(xy, speed)
    h = int(round(1000.0 * hover))
    # Node n is the free end; a flower's hover is counted on the arcs into it.
    matrix = [[travel[i][j] + (h if 1 <= j < n else 0) for j in range(n + 1)] for i in range(n + 1)]
    manager = pywrapcp.RoutingIndexManager(n + 1, k, [0] * k, [n] * k)
    routing = pywrapcp.RoutingModel(manager)
    t = routing.RegisterTransitMatrix(matrix)
    routing.SetArcCostEvaluatorOfAllVehicles(t)
    routing.AddDimension(t, 0, int(1000.0 * cap), True, "time")
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(int(1000 * seconds))
    sol = routing.SolveWithParameters(params)
    if sol is None:
        return None
    routes = []
    for v in range(k):
        i, r = routing.Start(v), []
        while not routing.IsEnd(i):
            node = manager.IndexToNode(i)
            if 1 <= node < n:
                r.append(node)
            i = sol.Value(routing.NextVar(i))
        routes.append(r)
    return routes


def pyvrp_capped(xy, k, speed, hover, cap, seconds, seed=0):
    """PyVRP: every route's duration at most `cap` (s), total time minimised; the routes
    (indices into xy) or None if the best solution found is infeasible."""
    import numpy as np
    import pyvrp
    from pyvrp.stop import MaxRuntime

    n = len(xy)
    travel = np.array(travel_ms(xy, speed), dtype=np.int64)
    # Locations: 0 the launch point, 1..n-1 the flowers, n the free end (at the launch
    # point; only its matrix row and column matter).
    locations = [pyvrp.Location(float(p[0]), float(p[1])) for p in xy] + [
        pyvrp.Location(float(xy[0][0]), float(xy[0][1]))
    ]
    depots = [pyvrp.Depot(0), pyvrp.Depot(n)]
    h = int(round(1000.0 * hover))
    clients = [pyvrp.Client(i, service_duration=h) for i in range(1, n)]
    vehicles = [
        pyvrp.VehicleType(
            num_available=k, start_depot=0, end_depot=1, shift_duration=int(1000.0 * cap)
        )
    ]
    data = pyvrp.ProblemData(locations, clients, depots, vehicles, [travel], [travel])
    res = pyvrp.solve(data, stop=MaxRuntime(seconds), seed=seed, display=False)
    if not res.is_feasible():
        return None
    # A scheduled activity's idx of a client is its index among the clients.
    return [[a.idx + 1 for a in r if a.is_client()] for r in res.best.routes()]


def min_max(solve, xy, k, speed, hover, bound, seconds, steps):
    """The best makespan `solve` meets in `steps` capped solves of seconds/steps each (see the
    module docs), and the caps tried."""
    lo, hi, best, cap, tried = bound, None, math.inf, 1.1 * bound, []
    for _ in range(steps):
        routes = solve(xy, k, speed, hover, cap, seconds / steps)
        met = None
        if routes is not None:
            met = max(route_times(xy, routes, speed, hover))
            best = min(best, met)
        tried.append((round(cap, 1), None if met is None else round(met, 1)))
        if met is not None:
            hi = best
        else:
            lo = cap
        cap = 0.5 * (lo + hi) if hi is not None else cap * 1.1
    return best, tried


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--aps", default="target/release/aps", help="the aps binary")
    ap.add_argument("--maps", nargs="+", required=True, help="flower maps (aps field CSV)")
    ap.add_argument("--drones", nargs="+", type=int, default=[2, 4, 8])
    ap.add_argument("--start", default="0,0", help="launch point X,Y (m)")
    ap.add_argument("--speed", type=float, default=2.0, help="cruise speed (m/s)")
    ap.add_argument("--hover", type=float, default=3.0, help="hover at each flower (s)")
    ap.add_argument("--seconds", type=float, default=30.0, help="each reference's time (s)")
    ap.add_argument("--steps", type=int, default=6, help="capped solves per reference")
    ap.add_argument("--solvers", nargs="+", default=["ortools", "pyvrp"])
    a = ap.parse_args()
    start = tuple(float(v) for v in a.start.split(","))
    # X,Y[,Z]: aps puts a point given as X,Y at the default flower height, 0.2 m.
    start = (start + (0.2,))[:3]
    start_arg = ",".join(repr(v) for v in start)
    solvers = {"ortools": ortools_capped, "pyvrp": pyvrp_capped}
    print(
        f"| map | flowers | K | APS makespan (s) | APS bound (s) | APS time (s) | "
        + " | ".join(f"{s} makespan (s), {a.seconds:g} s" for s in a.solvers)
        + " | APS vs the best reference |"
    )
    print("|---" * (7 + len(a.solvers)) + "|")
    for path in a.maps:
        points = read_map(path)
        xy = [start] + [p for _, p in points]
        for k in a.drones:
            out = subprocess.run(
                [a.aps, "plan", "--map", path, "--start", start_arg, "--drones", str(k),
                 "--speed", str(a.speed), "--hover", str(a.hover), "--json"],
                check=True, capture_output=True, text=True,
            )
            r = json.loads(out.stdout)
            by_id = {fid: i + 1 for i, (fid, _) in enumerate(points)}
            aps_routes = [[by_id[f] for f in d["sorties"][0]] if d["sorties"] else []
                          for d in r["drones"]]
            ours = max(route_times(xy, aps_routes, a.speed, a.hover))
            assert abs(ours - r["makespan"]) < 1e-6, (ours, r["makespan"])
            theirs = []
            for s in a.solvers:
                t0 = time.time()
                best, tried = min_max(solvers[s], xy, k, a.speed, a.hover, r["lower_bound"],
                                      a.seconds, a.steps)
                print(f"  {path} K={k} {s}: {best:.1f} s in {time.time() - t0:.0f} s, caps "
                      f"(cap, met) {tried}", file=sys.stderr, flush=True)
                theirs.append(best)
            ref = min(theirs)
            rel = f"{100.0 * (ours / ref - 1.0):+.2f}%" if math.isfinite(ref) else "–"
            cells = " | ".join(f"{t:.1f}" for t in theirs)
            print(f"| {path} | {len(points)} | {k} | {ours:.1f} | {r['lower_bound']:.1f} | "
                  f"{r['seconds']:.3f} | {cells} | {rel} |", flush=True)


if __name__ == "__main__":
    main()
