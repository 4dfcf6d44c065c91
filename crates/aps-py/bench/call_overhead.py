"""The cost of calling APS from Python: the wall time of `aps.plan` (N = 100, the default GA)
and `aps.solve_hop` (N = 10 nodes) against the time the Rust solver reports for itself in the
same call (measured inside Rust around the solve), medians over repeated calls.

    .venv/bin/python crates/aps-py/bench/call_overhead.py [repeats]

The difference is what the binding adds: converting the arrays, releasing and taking the GIL,
building the result. Target: at most 10% of the Rust call.
"""

from __future__ import annotations

import statistics
import sys
import time

import aps


def measure(name: str, call, repeats: int) -> None:
    call()  # warm up
    wall, inner = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = call()
        wall.append(time.perf_counter() - t0)
        inner.append(r.seconds)
    w, i = statistics.median(wall), statistics.median(inner)
    print(
        f"{name:<28} Python {w * 1e3:8.3f} ms   Rust {i * 1e3:8.3f} ms   "
        f"overhead {(w - i) * 1e6:7.1f} µs ({100 * (w - i) / i:5.2f}%)   [{repeats} calls, medians]"
    )


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    pts = aps.generate_map(100, seed=0)
    measure("plan, N = 100 (ga)", lambda: aps.plan(pts, start=(0.0, 5.0)), repeats)
    measure(
        "solve_hop, N = 10",
        lambda: aps.solve_hop((0.3, 0.4, 1.5), (0.0, 0.0, 0.0), nodes=10),
        repeats,
    )


if __name__ == "__main__":
    main()
