"""The paper's pipeline from Python, end to end, with its figures.

Plans a row of flowers (the genetic algorithm and the exact solver), solves one hop's
flight-control problem, flies a mission, runs a 20-mission campaign (10 seeds, with and
without wind), and draws paper-style figures with matplotlib into a folder:

    python crates/aps-py/examples/paper_figures.py            # into figures/
    python crates/aps-py/examples/paper_figures.py --out /tmp/figs --workers 2

Needs ``pip install ./crates/aps-py matplotlib``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import aps  # noqa: E402


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def planning(out: Path) -> Path:
    """Fig. 1: the visiting order of a 100 m × 10 m row, GA against exact."""
    pts = aps.generate_map(40, seed=7)
    start, end = (0.0, 5.0), (100.0, 5.0)
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for ax, method in zip(axes, ("ga", "exact")):
        r = aps.plan(pts, start=start, end=end, method=method, seed=1)
        path = np.vstack([start, pts[r.order, :2], end])
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1)
        ax.plot(pts[:, 0], pts[:, 1], "o", color="tab:pink", ms=4)
        ax.plot(*start, "gs")
        ax.plot(*end, "rs")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{method}: {r.length:.2f} m ({r.status}, {r.seconds * 1e3:.0f} ms)")
        say(f"  plan {method}: {r.length:.2f} m, {r.status}")
    axes[-1].set_xlabel("x (m)")
    fig.tight_layout()
    f = out / "fig1_planning.png"
    fig.savefig(f, dpi=120)
    plt.close(fig)
    return f


def hop(out: Path) -> Path:
    """Fig. 2: one hop's trajectory and controls (the QFCP, Approach 2, N = 40)."""
    h = aps.solve_hop([0.3, 0.4, 1.5], [0.0, 0.0, 0.0], duration=2.0, nodes=40)
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for i, name in enumerate("xyz"):
        a.plot(h.times, h.states[:, i], label=name)
    a.set_ylabel("position (m)")
    a.legend()
    a.set_title(f"hop: J = {h.objective:.1f} N²·s, solved in {h.seconds * 1e3:.1f} ms")
    b.plot(h.times, h.controls[:, 0], label="u1 thrust (N)")
    for i in (1, 2, 3):
        b.plot(h.times, h.controls[:, i], label=f"u{i + 1} (N·m)")
    b.set_xlabel("t (s)")
    b.legend()
    fig.tight_layout()
    f = out / "fig2_hop.png"
    fig.savefig(f, dpi=120)
    plt.close(fig)
    say(f"  hop: J = {h.objective:.2f}")
    return f


def mission(out: Path) -> Path:
    """Fig. 3: a mission with perception — the flight from above, and its altitude."""
    r = aps.Mission(flowers=20, seed=3, perception=True).run()
    s, x, t = r.summary, r.steps["state"], r.steps["time"]
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 6))
    a.plot(x[:, 0], x[:, 1], "-", color="tab:blue", lw=0.8, label="flight")
    colours = {"pollinated": "tab:green", "missed": "tab:red"}
    for fl in s["flowers"]:
        c = colours.get(fl["outcome"], "tab:grey")
        a.plot(fl["position"][0], fl["position"][1], "o", color=c, ms=5)
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    a.set_title(
        f"{s['pollinated']}/{s['flowers_in_field']} pollinated, {s['path_length']:.0f} m, "
        f"{s['mission_time']:.0f} s"
    )
    b.plot(t, x[:, 2])
    b.set_xlabel("t (s)")
    b.set_ylabel("altitude (m)")
    fig.tight_layout()
    f = out / "fig3_mission.png"
    fig.savefig(f, dpi=120)
    plt.close(fig)
    say(f"  mission: {s['pollinated']}/{s['flowers_in_field']} pollinated")
    return f


def campaign(out: Path, workers: int | None) -> Path:
    """Fig. 4: 20 missions (10 seeds × calm and 4 m/s wind): pollinated and energy."""
    jobs = [
        {"flowers": 20, "seed": s, "wind": w, "repeatable": True}
        for w in (0.0, 4.0)
        for s in range(10)
    ]
    rows = aps.campaign(jobs, workers=workers, progress=True)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for w, c in ((0.0, "tab:blue"), (4.0, "tab:orange")):
        sel = [r for r, j in zip(rows, jobs) if j["wind"] == w]
        a.bar(
            [r["seed"] + (0.4 if w else 0.0) for r in sel],
            [r["pollinated"] / r["flowers"] for r in sel],
            width=0.4,
            color=c,
            label=f"wind {w:.0f} m/s",
        )
        b.plot(
            [r["path_length"] for r in sel],
            [r["energy_thrust_squared"] for r in sel],
            "o",
            color=c,
            label=f"wind {w:.0f} m/s",
        )
    a.set_xlabel("seed")
    a.set_ylabel("fraction pollinated")
    a.set_ylim(0, 1.2)
    a.legend(loc="upper right", ncol=2)
    b.set_xlabel("path length (m)")
    b.set_ylabel("∫u1² dt (N²·s)")
    b.legend()
    fig.tight_layout()
    f = out / "fig4_campaign.png"
    fig.savefig(f, dpi=120)
    plt.close(fig)
    return f


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("figures"), help="folder for the figures")
    ap.add_argument("--workers", type=int, default=None, help="campaign processes (default: cores)")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    steps = [
        ("planning a row", lambda: planning(a.out)),
        ("solving a hop", lambda: hop(a.out)),
        ("flying a mission", lambda: mission(a.out)),
        ("a 20-mission campaign", lambda: campaign(a.out, a.workers)),
    ]
    for i, (what, run) in enumerate(steps, 1):
        say(f"[{i}/{len(steps)}] {what}")
        f = run()
        print(f)
    say(f"done in {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
