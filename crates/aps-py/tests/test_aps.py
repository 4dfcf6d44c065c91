"""The Python bindings: results equal the CLI's, arrays have the documented shapes and dtypes,
errors map to the documented exceptions (scripts/test.sh runs this after `pip install`)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, Dict

import numpy as np
import pytest

import aps

ROOT = Path(__file__).resolve().parents[3]
APS_BIN = os.environ.get("APS_BIN", str(ROOT / "target" / "release" / "aps"))


def cli(*args: str) -> subprocess.CompletedProcess:
    # (Bounded: a command that hangs fails the test instead of stalling the suite.)
    return subprocess.run([APS_BIN, *args], check=True, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("method,end,effort", [("exact", None, None), ("exact", "100,5", None),
                                               ("ga", None, None), ("ga", None, "quick")])
def test_plan_equals_the_cli(tmp_path: Path, method: str, end: str | None,
                             effort: str | None) -> None:
    pts = aps.generate_map(30, seed=4)
    f = tmp_path / "row.csv"
    aps.save_map(f, pts)
    _, pts = aps.load_map(f)  # the very coordinates the CLI reads
    args = ["plan", "--map", str(f), "--start", "0,5", "--method", method, "--json"]
    if end:
        args += ["--end", end]
    if effort:
        args += ["--effort", effort]
    want = json.loads(cli(*args).stdout)
    got = aps.plan(
        pts,
        start=(0.0, 5.0),
        end=None if end is None else [float(v) for v in end.split(",")],
        method=method,
        effort=effort,
    )
    assert got.order.tolist() == want["order"]
    assert got.length == pytest.approx(want["length"], rel=1e-12)
    assert got.status == want["status"]
    assert got.lower_bound == (None if want["lower_bound"] is None else pytest.approx(want["lower_bound"]))


@pytest.mark.parametrize("batteries", [False, True])
def test_plan_fleet_equals_the_cli(tmp_path: Path, batteries: bool) -> None:
    pts = aps.generate_map(40, seed=5)
    f = tmp_path / "row.csv"
    aps.save_map(f, pts)
    _, pts = aps.load_map(f)  # the very coordinates the CLI reads
    args = ["plan", "--map", str(f), "--start", "50,5", "--drones", "3", "--speed", "2",
            "--hover", "3", "--json"]
    kw: Dict[str, Any] = {}
    if batteries:
        args += ["--endurance", "60", "--swap", "20"]
        kw = {"endurance": 60.0, "swap": 20.0}
    want = json.loads(cli(*args).stdout)
    got = aps.plan_fleet(pts, drones=3, speed=2.0, hover=3.0, start=(50.0, 5.0), **kw)
    # The map's ids are the rows' indices: the same sorties, flower by flower.
    assert [[s.tolist() for s in d] for d in got.sorties] == [d["sorties"] for d in want["drones"]]
    assert all(s.dtype == np.int64 for d in got.sorties for s in d)
    assert got.times.dtype == np.float64 and got.times.shape == (3,)
    assert got.times.tolist() == pytest.approx([d["time"] for d in want["drones"]], rel=1e-12)
    assert got.makespan == pytest.approx(want["makespan"], rel=1e-12)
    assert got.lower_bound == pytest.approx(want["lower_bound"], rel=1e-12)
    assert got.gap == pytest.approx(want["gap"], rel=1e-9, abs=1e-12)
    assert got.makespan >= got.lower_bound
    if batteries:
        assert sum(len(d) for d in got.sorties) >= 3  # 120 s of hovers, 60 s sorties


def test_plan_effort_is_checked() -> None:
    pts = aps.generate_map(150, seed=6)
    # The sweep start of the thorough effort mends this row's out-and-back path (0.56% off the
    # optimum with the quick effort, 0% thorough: `ga_tuning -- 150 --timing-set`).
    quick = aps.plan(pts, start=(0.0, 5.0), effort="quick")
    thorough = aps.plan(pts, start=(0.0, 5.0))
    assert thorough.length < quick.length * (1 - 1e-3)
    with pytest.raises(aps.InvalidInputError, match="thorough"):
        aps.plan(pts, effort="fast")
    with pytest.raises(aps.InvalidInputError, match="ga method"):
        aps.plan(pts, method="exact", effort="quick")


def test_plan_fleet_names_what_is_wrong() -> None:
    pts = aps.generate_map(10, seed=1)
    with pytest.raises(aps.InvalidInputError, match="drones"):
        aps.plan_fleet(pts, drones=0, speed=2.0, hover=3.0)
    with pytest.raises(aps.InvalidInputError, match="got -1"):
        aps.plan_fleet(pts, drones=-1, speed=2.0, hover=3.0)
    with pytest.raises(aps.InvalidInputError, match="speed"):
        aps.plan_fleet(pts, drones=2, speed=0.0, hover=3.0)
    with pytest.raises(aps.InvalidInputError, match="endurance too"):
        aps.plan_fleet(pts, drones=2, speed=2.0, hover=3.0, swap=5.0)
    with pytest.raises(aps.InvalidInputError, match="endurance"):
        aps.plan_fleet(pts, drones=2, speed=2.0, hover=3.0, start=(0.0, 5.0), endurance=4.0)
    # Without a start the first point is the launch point, which no drone visits.
    r = aps.plan_fleet(pts, drones=2, speed=2.0, hover=3.0)
    assert sorted(i for d in r.sorties for s in d for i in s.tolist()) == list(range(1, 10))


def test_a_mission_equals_the_cli(tmp_path: Path) -> None:
    cli("mission", "--flowers", "4", "--seed", "2", "--repeatable", "--quiet", "--out", str(tmp_path / "m"))
    want = json.loads((tmp_path / "m" / "summary.json").read_text())
    got = aps.run_mission(flowers=4, seed=2, repeatable=True)
    assert got == want
    # A dict configuration is the same as the options.
    assert aps.run_mission({"seed": 2, "field": {"flowers": 4}, "log": {"timings": False}}) == want


def test_a_dict_configuration_takes_numpy_values_and_names_what_is_wrong() -> None:
    plain = aps.run_mission({"seed": 2, "field": {"flowers": 4}, "log": {"timings": False}})
    numpy = aps.run_mission(
        {"seed": np.int64(2), "field": {"flowers": np.int64(4), "length": np.float64(100.0)}, "log": {"timings": False}}
    )
    assert numpy == plain
    with pytest.raises(aps.InvalidInputError, match="max_tme"):
        aps.run_mission({"mission": {"max_tme": 3.0}})
    with pytest.raises(aps.InvalidInputError, match="configuration dict"):
        aps.run_mission({"seed": None})


def test_a_configuration_file_equals_its_dict_and_a_bad_one_is_named(tmp_path: Path) -> None:
    f = tmp_path / "m.toml"
    f.write_text('seed = 2\n[field]\nflowers = 4\n[log]\ntimings = false\n')
    from_dict = aps.run_mission({"seed": 2, "field": {"flowers": 4}, "log": {"timings": False}})
    assert aps.run_mission(f) == from_dict and aps.run_mission(str(f)) == from_dict
    assert aps.Mission(f).run(progress=False).summary == from_dict
    with pytest.raises(aps.ApsIOError, match="nope.toml"):
        aps.World(tmp_path / "nope.toml")
    with pytest.raises(aps.InvalidInputError, match="config must be None, a path .* got int"):
        aps.Autopilot(3)  # type: ignore[arg-type]
    with pytest.raises(aps.InvalidInputError, match="perception"):
        aps.Referee(perception="sonar")
    with pytest.raises(TypeError, match="unexpected keyword argument `flower`"):
        aps.World(flower=3)  # type: ignore[call-arg]
    with pytest.raises(aps.InvalidInputError, match="flowers must be a whole number"):
        aps.Mission(flowers="x")  # type: ignore[arg-type]


def test_the_native_classes_take_array_likes_and_answer_frozen_results() -> None:
    # Lists, tuples, int arrays and float arrays are the same input.
    h = aps.RecedingHorizon(row_end=10.0, method="exact")
    h.add([[6, 1, 0], [2, 1, 0]], ids=np.array([4, 9]))
    n = h.next((0, 1, 0), time=0.0)
    assert isinstance(n, aps.Next) and (n.kind, n.id, n.replanned) == ("waypoint", 9, True)
    assert n.target is not None and n.target.tolist() == [2.0, 1.0, 0.0]
    with pytest.raises(AttributeError):
        n.kind = "done"  # type: ignore[misc]
    h.add(np.array([[8.0, 1.0]]))  # default ids count on from the largest given: 10
    assert h.counts == (3, 0) and h.mark_visited(10) and not h.mark_visited(11)
    with pytest.raises(aps.InvalidInputError, match=r"\(N, 2\) or \(N, 3\), got \(2,\)"):
        h.add([1.0, 2.0])
    with pytest.raises(aps.InvalidInputError, match="position must have shape \\(3,\\)"):
        h.next([0.0, 1.0], time=0.0)
    p = aps.Pilot()
    w = aps.World(flowers=1, seed=0)
    p.start_hop(list(w.truth()), (0.0, 5.0, 1.0))
    s = p.control(0.0, w.estimate())
    assert isinstance(s, aps.PilotStep)
    assert s.motors.shape == (4,) and s.control.shape == (4,) and s.reference.shape == (12,)
    assert np.all((s.motors >= 0.0) & (s.motors <= w.f_max))
    with pytest.raises(aps.InvalidInputError, match=r"target must have shape \(3,\) or \(12,\)"):
        p.start_hop(w.truth(), [1.0, 2.0])
    m = aps.Mpc()
    m.start_hop(np.array([0, 0, 1]))  # an int array
    step = m.step(0.0, [0] * 12)
    assert isinstance(step, aps.MpcStep) and step.action == "solved"
    a = aps.Autopilot(flowers=1)
    with pytest.raises(aps.InvalidInputError, match=r"detections must have shape \(K, 4\), got \(2, 3\)"):
        a.tick(0.0, np.zeros(12), np.zeros((2, 3)))
    with pytest.raises(aps.InvalidInputError, match="estimate must be numbers"):
        a.tick(0.0, "twelve")  # type: ignore[arg-type]
    assert a.tick(0.0, np.zeros(12), []).motors.shape == (4,)  # an empty frame


def test_arrays_have_the_documented_shapes_and_dtypes(tmp_path: Path) -> None:
    pts = aps.generate_map(12, seed=1, length=20.0, width=4.0)
    assert pts.shape == (12, 3) and pts.dtype == np.float64
    assert (pts[:, 0] >= 0).all() and (pts[:, 0] <= 20).all()
    r = aps.plan(pts[:, :2])  # (N, 2) works too; the first point is then the start
    assert r.order.dtype == np.int64 and r.order.shape == (12,)
    assert r.order[0] == 0 and sorted(r.order.tolist()) == list(range(12))
    # Integer and non-contiguous input is accepted (converted), the result is the same.
    assert aps.plan(np.asfortranarray(pts)).order.tolist() == aps.plan(pts).order.tolist()
    for name in ("m.csv", "m.geojson"):
        aps.save_map(tmp_path / name, pts, ids=range(100, 112))
        ids, back = aps.load_map(tmp_path / name)
        assert ids.dtype == np.int64 and ids.tolist() == list(range(100, 112))
        assert back.shape == (12, 3) and back.dtype == np.float64
        np.testing.assert_allclose(back, pts, atol=1e-6)


def test_every_planner_gives_a_valid_order_and_exact_is_never_beaten() -> None:
    pts = aps.generate_map(9, seed=7, length=30.0, width=5.0)
    exact = aps.plan(pts, start=(0, 2.5), method="exact")
    assert exact.status == "optimal" and exact.lower_bound == pytest.approx(exact.length)
    for method in ("ga", "paper-ga", "mtz"):
        r = aps.plan(pts, start=(0, 2.5), method=method, seed=3)
        assert sorted(r.order.tolist()) == list(range(9))
        assert r.length >= exact.length - 1e-9


def test_vehicles_give_the_figures_aps_vehicle_prints() -> None:
    v = aps.vehicle("paper")
    assert v["params"]["mass"] == pytest.approx(0.56)
    assert v["derived"]["thrust_to_weight"] == pytest.approx(40.0 / (0.56 * 9.81), rel=1e-3)
    assert aps.vehicle("crazyflie")["params"]["mass"] < 0.05


def test_errors_map_to_the_exception_tree(tmp_path: Path) -> None:
    with pytest.raises(aps.InvalidInputError, match=r"shape \(N, 2\) or \(N, 3\), got \(3, 4\)"):
        aps.plan(np.zeros((3, 4)))
    with pytest.raises(ValueError):  # InvalidInputError is also a ValueError
        aps.plan(np.zeros(5))
    with pytest.raises(aps.InvalidInputError, match="dtype"):
        aps.plan(np.array([["a", "b"]]))
    with pytest.raises(aps.InvalidInputError, match="non-finite"):
        aps.plan(np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(aps.InvalidInputError, match="unknown method `nope`"):
        aps.plan(np.zeros((3, 2)), method="nope")
    with pytest.raises(aps.InvalidInputError, match="time_limit"):
        aps.plan(np.zeros((3, 2)), time_limit=1e20)
    with pytest.raises(aps.InvalidInputError, match="start"):
        aps.plan(np.zeros((3, 2)), start=(1.0,))
    with pytest.raises(aps.ApsIOError) as e:
        aps.load_map(tmp_path / "missing.csv")
    assert isinstance(e.value, OSError) and "missing.csv" in str(e.value)
    with pytest.raises(aps.InvalidInputError):
        aps.vehicle("no-such-vehicle")
    with pytest.raises(aps.InvalidInputError, match="unknown"):
        aps.run_mission({"field": {"no_such_key": 1}})
    for cls in (aps.InvalidInputError, aps.ApsIOError, aps.SolverError, aps.MissionError, aps.InternalError):
        assert issubclass(cls, aps.ApsError)


def test_a_rust_panic_becomes_an_internal_error() -> None:
    with pytest.raises(aps.InternalError, match="a deliberate panic"):
        aps._aps._panic_for_tests()


def test_a_hop_equals_the_cli_and_has_the_documented_arrays() -> None:
    want = json.loads(cli("qfcp", "--from", "0.3,0.4,1.5", "--to", "0,0,0", "--json").stdout)
    h = aps.solve_hop((0.3, 0.4, 1.5), (0.0, 0.0, 0.0))
    assert want["status"] == "solved"
    assert h.objective == pytest.approx(want["objective"], rel=1e-9)
    assert h.resim_errors is not None
    assert h.resim_errors[0] == pytest.approx(want["resim_final_position_error_m"], rel=1e-6, abs=1e-12)
    assert h.times.shape == (10,) and h.states.shape == (10, 12) and h.controls.shape == (10, 4)
    assert h.states.dtype == np.float64 and h.controls.dtype == np.float64
    np.testing.assert_allclose(h.states[0, :3], [0.3, 0.4, 1.5], atol=1e-6)
    np.testing.assert_allclose(h.states[-1, :3], [0.0, 0.0, 0.0], atol=1e-6)
    assert h.times[0] == 0.0 and h.times[-1] == pytest.approx(2.0)


def test_an_impossible_hop_raises_infeasible() -> None:
    with pytest.raises(aps.InfeasibleError, match="no solution"):
        aps.solve_hop((0.0, 0.0, 1.0), (50.0, 0.0, 1.0), duration=0.5)
    with pytest.raises(aps.InvalidInputError, match="approach"):
        aps.solve_hop((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), approach=3)


def test_a_controller_written_in_python_flies_a_hop_through_the_world() -> None:
    """A vertical hop: climb from the ground to 1.5 m and hold, with a PD law on the true
    altitude written here, equal forces on the four motors (the attitude stays level)."""
    w = aps.World(flowers=3, seed=1, wind=0.0)
    v = aps.vehicle("paper")["params"]
    weight = v["mass"] * 9.81
    z0 = w.truth()[2]
    target = 1.5
    for k in range(int(6.0 / w.period)):
        x = w.truth()
        ref = min(target, z0 + 0.5 * k * w.period)  # a 0.5 m/s ramp, then hold
        thrust = weight + 4.0 * (ref - x[2]) - 2.5 * x[8]
        w.step(np.full(4, thrust / 4.0))
        assert w.crashed is None
    x = w.truth()
    assert abs(x[2] - target) < 0.05, x
    assert np.linalg.norm(x[6:9]) < 0.05 and np.abs(x[3:5]).max() < 0.01
    assert w.time == pytest.approx(6.0, abs=w.period)
    assert w.path_length == pytest.approx(target - z0, rel=0.1)
    # The motors lag the commands but end at the hover force.
    np.testing.assert_allclose(w.motor_forces(), weight / 4.0, rtol=0.02)
    with pytest.raises(aps.InvalidInputError, match=r"shape \(4,\)"):
        w.step([1.0, 2.0])


def _jobs() -> list:
    return [{"flowers": 3, "seed": s, "repeatable": True} for s in range(4)]


def test_a_process_campaign_gives_one_row_per_mission_in_order() -> None:
    rows = aps.campaign(_jobs(), workers=2)
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert [r["seed"] for r in rows] == [0, 1, 2, 3]
    for r, job in zip(rows, _jobs()):
        s = aps.run_mission(**job)
        assert set(r) == set(aps.CAMPAIGN_COLUMNS)
        assert (r["outcome"], r["pollinated"], r["path_length"]) == (
            s["end"]["kind"],
            s["pollinated"],
            s["path_length"],
        )
    with pytest.raises(aps.InvalidInputError, match="backend"):
        aps.campaign(_jobs(), backend="spark")
    with pytest.raises(aps.InvalidInputError, match=r"configs\[1\]"):
        aps.campaign([{}, 3])  # type: ignore[list-item]


def test_a_ray_campaign_equals_the_process_campaign_row_for_row() -> None:
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert aps.campaign(_jobs(), backend="ray") == aps.campaign(_jobs())
    finally:
        ray.shutdown()


def test_a_stepped_mission_equals_run_mission_and_records_its_flight() -> None:
    m = aps.Mission(flowers=4, seed=3, repeatable=True)
    r = m.run(progress=False)
    assert m.done and r.summary == aps.run_mission(flowers=4, seed=3, repeatable=True)
    assert r.summary["end"] == {"kind": "completed"} and r.summary["pollinated"] == 4
    t = r.steps["time"]
    shapes = {"state": 12, "reference": 12, "control": 4, "motor_forces": 4, "wind": 3}
    for name, width in shapes.items():
        a = r.steps[name]
        assert a.dtype == np.float64 and a.shape == (len(t), width), name
    assert np.all(np.diff(t) > 0) and abs(t[-1] - r.summary["mission_time"]) < 1.0
    # The log samples the flight: it rose to fly the row and came back down to land.
    z = r.steps["state"][:, 2]
    assert z.max() > 1.0 and z[-1] < 0.5
    kinds = [e["kind"] for e in r.events]
    assert kinds[0] == "take_off" and kinds[-1] == "landed"
    assert kinds.count("pollinated") == r.summary["pollinated"]
    with pytest.raises(aps.MissionError, match="ended"):
        m.step()


def test_world_and_autopilot_stepped_in_python_fly_the_mission_exactly() -> None:
    # The parts composed by hand give the very flight the Mission gives (same seed, noise on).
    m = aps.Mission(flowers=3, seed=2, perception=True, repeatable=True)
    w = aps.World(flowers=3, seed=2, perception=True)
    a = aps.Autopilot(flowers=3, seed=2, perception=True)
    a.command("start")
    kinds = set()
    for _ in range(3000):  # 15 s: take-off, survey, first detections
        m.step()
        out = a.tick(w.time, w.estimate(), w.detections())
        assert out.motors.shape == (4,) and out.reference.shape == (12,)
        kinds.update(e["kind"] for e in out.events)
        w.step(out.motors)
    assert np.array_equal(m.truth(), w.truth())
    assert {"take_off", "survey", "detected"} <= kinds
    assert a.candidates().shape[1] == 4 and len(a.candidates()) >= 1
    assert a.checkpoint()["candidates"]


def test_motor_commands_of_ones_own_replace_the_autopilots() -> None:
    flown = aps.Mission(flowers=2, seed=1)
    cut = aps.Mission(flowers=2, seed=1)
    for _ in range(600):  # 3 s climbing
        flown.step()
        cut.step()
    assert np.array_equal(cut.truth(), flown.truth())
    for _ in range(100):  # 0.5 s with the motors off: it falls behind (½ g t² ≈ 1.2 m)
        flown.step()
        cut.step([0.0, 0.0, 0.0, 0.0])
    assert cut.truth()[2] < flown.truth()[2] - 0.5
    assert cut.truth()[8] < flown.truth()[8] - 2.0
    with pytest.raises(aps.InvalidInputError, match="shape"):
        cut.step([1.0, 1.0, 1.0])
    with pytest.raises(aps.InvalidInputError, match="finite"):
        cut.step([1.0, 1.0, 1.0, float("inf")])
    with pytest.raises(aps.InvalidInputError, match="unknown command"):
        aps.Autopilot(flowers=2).command("fly")
    with pytest.raises(aps.InvalidInputError, match="estimate"):
        aps.Autopilot(flowers=2).tick(0.0, np.zeros(11))


def test_the_receding_horizon_planner_visits_every_waypoint_once_and_plans_like_exact() -> None:
    pts = aps.generate_map(12, seed=5)
    start = np.array([0.0, 5.0, 0.2])
    h = aps.RecedingHorizon(row_end=100.0, distance_horizon=float("inf"), method="exact")
    h.add(pts)
    first = h.next(start, time=0.0)
    # With the whole row in the horizon the first plan is the exact planner's free-end path.
    ref = aps.plan(pts, start=start, method="exact")
    assert first.replanned and first.kind == "waypoint"
    assert list(h.plan()) == list(ref.order) and first.id == ref.order[0]
    # Flying it: every waypoint once, then along the row to its end, then done.
    seen, pos, t, n = [], start, 0.0, first
    for _ in range(40):
        if n.kind == "done":
            break
        assert n.target is not None
        if n.kind == "waypoint":
            assert n.id is not None and h.mark_visited(n.id)
            seen.append(n.id)
        pos, t = n.target, t + 1.0
        n = h.next(pos, time=t)
    assert n.kind == "done" and sorted(seen) == list(range(12)) and h.counts == (12, 12)
    assert pos[0] == 100.0 and h.stats["replans"] >= 12
    # A short horizon plans only what is near, and transits towards the rest.
    near = aps.RecedingHorizon(row_end=100.0, distance_horizon=5.0, method="exact")
    near.add(np.array([[50.0, 5.0, 0.2]]), ids=[7])
    n = near.next(start, time=0.0)
    assert n.kind == "transit" and n.target is not None and 0.0 < n.target[0] < 50.0
    with pytest.raises(aps.InvalidInputError, match="ids"):
        near.add(np.zeros((2, 3)), ids=[1])
    with pytest.raises(aps.InvalidInputError, match="method"):
        aps.RecedingHorizon(method="magic")


def test_the_mpc_first_solve_is_the_whole_hop_and_it_re_solves_on_its_nodes() -> None:
    a, b = [0.0, 0.0, 1.0], [0.3, 0.4, 1.5]
    hop = aps.solve_hop(a, b, duration=2.0, nodes=11)
    mpc = aps.Mpc(nodes=11, duration=2.0, steps_per_solve=2)
    mpc.start_hop(b)
    rest = np.array(a + [0.0] * 9)
    s = mpc.step(0.0, rest)
    assert s.action == "solved"
    np.testing.assert_allclose(s.control, hop.controls[0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(s.reference, hop.states[0], atol=1e-9)
    actions = [mpc.step(t, hop.states[min(10, int(round(t / 0.2)))]).action
               for t in np.arange(0.1, 2.0, 0.1)]
    # Re-solves at 0.4, 0.8, 1.2, 1.6 s (every 2 nodes of 0.2 s), nothing in between.
    solved_at = [round(t, 1) for t, x in zip(np.arange(0.1, 2.0, 0.1), actions) if x]
    assert solved_at == [0.4, 0.8, 1.2, 1.6] and len(mpc.solve_times()) == 5
    # Following the plan, the reference ends at the target.
    np.testing.assert_allclose(mpc.step(2.0, hop.states[-1]).reference[:3], b, atol=1e-6)
    with pytest.raises(aps.InvalidInputError, match="shape"):
        mpc.step(0.0, np.zeros(3))
    with pytest.raises(aps.InvalidInputError, match="steps_per_solve"):
        aps.Mpc(nodes=11, steps_per_solve=11)


def test_a_log_reads_into_the_arrays_the_mission_recorded(tmp_path: Path) -> None:
    cli("mission", "--flowers", "4", "--seed", "3", "--repeatable", "--quiet",
        "--out", str(tmp_path / "run"))
    log = aps.read_log(tmp_path / "run" / "mission.mcap")
    assert log.truncated is None
    assert log.summary == json.loads((tmp_path / "run" / "summary.json").read_text())
    # The state channel is the flight at the log rate: the samples a Mission collects.
    steps = aps.Mission(flowers=4, seed=3, repeatable=True).run(progress=False).steps
    st = log["/aps/state"]
    assert st["position"].shape == (len(steps["time"]), 3) and st["reference"].shape[1] == 12
    np.testing.assert_allclose(st.time, steps["time"], atol=1e-6)
    np.testing.assert_allclose(st["position"], steps["state"][:, 0:3], atol=2e-6)
    np.testing.assert_allclose(st["velocity"], steps["state"][:, 6:9], atol=2e-6)
    np.testing.assert_allclose(log["/aps/control"]["motor_forces"], steps["motor_forces"],
                               atol=2e-6)
    kinds = log["/aps/events"]["kind"]
    assert kinds[0] == "take_off" and kinds.count("pollinated") == log.summary["pollinated"]
    assert log["/drone/pose"].encoding == "protobuf" and log["/drone/pose"].columns == {}
    assert b"[field]" in log.attachments["mission.toml"]
    # An independent reader (the mcap package) sees as many messages on every channel.
    from mcap.reader import make_reader

    counts: dict = {}
    with open(tmp_path / "run" / "mission.mcap", "rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == {t: len(c.time) for t, c in log.channels.items()}
    # A file cut short keeps what its complete chunks hold, and says so.
    data = (tmp_path / "run" / "mission.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    part = aps.read_log(cut)
    assert part.truncated and 0 < len(part["/aps/state"].time) < len(st.time)
    # A damaged file (a byte flipped inside a chunk's records: its CRC or its compression no
    # longer checks) is an error, never reported as merely truncated.
    i = 8
    while data[i] != 0x06:  # walk the records to the first chunk
        i += 9 + int.from_bytes(data[i + 1 : i + 9], "little")
    chunk_len = int.from_bytes(data[i + 1 : i + 9], "little")
    flipped = bytearray(data)
    flipped[i + 9 + chunk_len // 2] ^= 0xFF
    (tmp_path / "damaged.mcap").write_bytes(bytes(flipped))
    with pytest.raises(aps.InvalidInputError, match="damaged"):
        aps.read_log(tmp_path / "damaged.mcap")
    with pytest.raises(aps.InvalidInputError, match="not an MCAP"):
        (tmp_path / "bad.mcap").write_text("hello")
        aps.read_log(tmp_path / "bad.mcap")
    with pytest.raises(aps.ApsIOError):
        aps.read_log(tmp_path / "missing.mcap")


def test_an_autopilot_stepped_by_the_referee_gives_the_missions_summary() -> None:
    """The referee's step is the mission's: an aps.Autopilot answering it, natively or through
    a Python callable, flies the mission aps.run_mission flies."""
    kw = dict(flowers=4, seed=3, perception=True)
    r, a = aps.Referee(**kw), aps.Autopilot(**kw)
    a.command("start")
    end = None
    while end is None:
        end = r.step(a, steps=500)
    summary = r.summary()
    assert end == {"kind": "completed"} and r.done
    assert summary == aps.run_mission(repeatable=True, **kw)
    judged = r.events()
    assert sum(e["kind"] == "pollinated" for e in judged) == summary["pollinated"] > 0
    assert all("time" in e for e in judged)
    assert r.flowers().shape == (4, 4) and 0 < r.reach_tolerance < 1 and r.dwell > 0
    with pytest.raises(aps.MissionError, match="ended"):
        r.step(a)
    # The same autopilot as a Python callable (its TickResult handed back): the same mission.
    r2, a2 = aps.Referee(**kw), aps.Autopilot(**kw)
    a2.command("start")
    ticks = []

    def answer(t, x, d):
        out = a2.tick(t, x, d)
        ticks.append(out)
        return out

    while r2.step(answer, steps=500) is None:
        pass
    assert r2.summary() == summary
    assert isinstance(ticks[0], aps.TickResult) and ticks[0].events[0]["kind"] == "take_off"
    # A controller of one's own that cuts the motors mid-flight: the referee ends it as a crash.
    r3, a3 = aps.Referee(**kw), aps.Autopilot(**kw)
    a3.command("start")
    while r3.time < 8.0:
        assert r3.step(a3) is None
    end = None
    while end is None:
        end = r3.step(lambda t, x, d: [0.0] * 4)
    assert end["kind"] == "crashed" and "ground" in end["reason"]
    # Motors in place of the autopilot's (off): it never leaves the ground.
    r5, a5 = aps.Referee(**kw), aps.Autopilot(**kw)
    a5.command("start")
    assert r5.step(a5, steps=400, motors=[0.0] * 4) is None and r5.truth()[2] < 0.1
    # Bad answers are refused with the reason; an answer's own exception comes back as it is.
    r4 = aps.Referee(**kw)
    with pytest.raises(aps.InvalidInputError, match="four motor forces"):
        r4.step(lambda t, x, d: "up")
    with pytest.raises(aps.InvalidInputError, match="callable"):
        r4.step(42)
    with pytest.raises(ZeroDivisionError):
        r4.step(lambda t, x, d: 1 / 0)


def test_a_campaign_draws_a_progress_bar_when_asked(capsys: pytest.CaptureFixture) -> None:
    rows = aps.campaign(_jobs()[:2], workers=2, progress=True)
    err = capsys.readouterr().err
    assert len(rows) == 2
    assert "1/2 missions" in err and "2/2 missions" in err and "[" + "#" * 30 + "]" in err
    assert "left" in err and err.endswith("\n")
    aps.campaign(_jobs()[:1], workers=1, progress=False)
    assert capsys.readouterr().err == ""


def test_an_orthoimage_renders_reads_back_and_its_flowers_are_found(tmp_path: Path) -> None:
    # The CLI renders a scene (GeoTIFF + truth); Python reads it, detects, and scores it.
    tif = tmp_path / "scene.tif"
    cli("field", "--kind", "beds", "--count", "24", "--beds", "1", "--length", "2", "--width", "1",
        "--seed", "5", "--out", str(tmp_path / "map.csv"), "--ortho", str(tif))
    image, t = aps.read_ortho(tif)
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert t["dx"] == pytest.approx(0.0025) and t["dy"] == pytest.approx(-0.0025)
    found = aps.detect_flowers(image, gsd=t["dx"])
    assert found.ndim == 2 and found.shape[1] == 4 and found.dtype == np.float64
    xy = np.column_stack([t["x0"] + found[:, 0] * t["dx"], t["y0"] + found[:, 1] * t["dy"]])
    import csv
    with open(tmp_path / "scene.truth.csv", newline="") as f:
        visible = np.array([[float(r["x"]), float(r["y"])] for r in csv.DictReader(f)
                            if r["visible"] == "true"])
    assert len(visible) > 10
    near = [np.min(np.hypot(*(xy - p).T)) < 0.02 for p in visible]
    assert np.mean(near) >= 0.9
    # The same as `aps map` finds.
    want = json.loads(cli("map", "--ortho", str(tif), "--json", "--quiet").stdout)
    assert len(found) == want["flowers"]
    # Tiles of 256 px find the same flowers.
    assert len(aps.detect_flowers(image, gsd=t["dx"], tile=256)) == len(found)
    # The learned detector (the shipped flowernet) finds them too.
    learned = aps.detect_flowers(image, gsd=t["dx"], detector="model")
    xy = np.column_stack([t["x0"] + learned[:, 0] * t["dx"], t["y0"] + learned[:, 1] * t["dy"]])
    assert np.mean([np.min(np.hypot(*(xy - p).T)) < 0.02 for p in visible]) >= 0.9
    assert ((learned[:, 3] > 0) & (learned[:, 3] <= 1)).all() and (learned[:, 2] > 0).all()


def test_render_ortho_gives_an_image_and_its_truth() -> None:
    pts = aps.generate_map(20, seed=3, length=2.0, width=1.0, beds=1)
    image, t, truth = aps.render_ortho(pts, length=2.0, width=1.0, gsd=0.004, seed=3)
    assert image.shape == (250, 500, 3) and image.dtype == np.uint8
    assert truth.shape == (20, 4) and set(np.unique(truth[:, 3])) <= {0.0, 1.0}
    assert t["epsg"] is None and t["dx"] == pytest.approx(0.004)
    # Repeatable by seed.
    again, _, _ = aps.render_ortho(pts, length=2.0, width=1.0, gsd=0.004, seed=3)
    assert (again == image).all()
    with pytest.raises(aps.InvalidInputError, match="mulch"):
        aps.render_ortho(pts, length=2.0, width=1.0, mulch="tartan")


def test_vision_errors_are_clear(tmp_path: Path) -> None:
    with pytest.raises(aps.InvalidInputError, match=r"\(H, W, 3\) uint8"):
        aps.detect_flowers(np.zeros((4, 4)), gsd=0.0025)
    with pytest.raises(aps.InvalidInputError, match="ground sampling distance"):
        aps.detect_flowers(np.zeros((8, 8, 3), dtype=np.uint8), gsd=-1.0)
    with pytest.raises(aps.InvalidInputError, match="expected `classical`, `model`"):
        aps.detect_flowers(np.zeros((8, 8, 3), dtype=np.uint8), gsd=0.0025, detector="magic")
    with pytest.raises(aps.InvalidInputError, match="missing.onnx"):
        aps.detect_flowers(np.zeros((8, 8, 3), dtype=np.uint8), gsd=0.0025,
                           detector=str(tmp_path / "missing.onnx"))
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"not an image")
    with pytest.raises(aps.InvalidInputError, match="junk.tif"):
        aps.read_ortho(junk)
    with pytest.raises(aps.ApsIOError):
        aps.read_ortho(tmp_path / "missing.tif")


def test_perception_takes_the_files_spellings_and_images_fly_from_python() -> None:
    base: Dict[str, Any] = dict(flowers=3, seed=2, repeatable=True)
    off = aps.run_mission(perception=False, **base)
    assert off["perception"] is False and aps.run_mission(perception="off", **base) == off
    on = aps.run_mission(perception="detections", **base)
    assert on["perception"] is True and aps.run_mission(perception=True, **base) == on
    assert "camera_images" not in on
    with pytest.raises(aps.InvalidInputError, match="images"):
        aps.run_mission(perception="pixels", **base)
    # The onboard detector on the camera's frames: a small field and small frames.
    small = {"field": {"length": 4.0, "width": 2.0}, "mission": {"images": {"pixels": 1000}}}
    s = aps.run_mission(small, perception="images", **base)
    assert s["end"]["kind"] == "completed" and s["perception"] == "images"
    assert s["camera_images"] >= 1.5 * s["mission_time"]


def _three_beds(tmp: Any) -> dict:
    """Three beds of four flowers, 9 m apart along a 24 m × 8 m field (a map file in `tmp`)."""
    lines = ["id,x,y,z"]
    for bed in range(3):
        for k in range(4):
            x = 1.5 + 9.0 * bed + 1.5 * (k % 2)
            y = 2.5 + 3.0 * (k // 2)
            lines.append(f"{4 * bed + k},{x},{y},0.2")
    path = tmp / "beds.csv"
    path.write_text("\n".join(lines) + "\n")
    return {"field": {"map": str(path), "length": 24.0, "width": 8.0}, "seed": 3}


def test_a_fleet_flies_from_python_as_from_the_command_line(tmp_path: Any) -> None:
    beds = _three_beds(tmp_path)
    kwargs = dict(config=beds, perception=False, drones=3, repeatable=True)
    m = aps.Mission(**kwargs)
    assert m.truth().shape == (3, 12)
    assert m.truth(drone=2).shape == (12,)
    with pytest.raises(aps.InvalidInputError, match="no drone 3"):
        m.truth(drone=3)
    with pytest.raises(aps.InvalidInputError, match="a fleet's drones fly on their autopilots"):
        m.step([1.0, 1.0, 1.0, 1.0])
    assert m.step() is None
    r = m.run()
    s = r.summary
    assert s == aps.run_mission(**kwargs)
    assert s["end"]["kind"] == "completed"
    assert len(s["drones"]) == 3 and len(s["drone_times"]) == 3
    assert s["makespan"] == max(s["drone_times"])
    assert (s["pollinated"], s["duplicates"], s["collisions"]) == (12, 0, 0)
    assert s["separation_violations"] == 0
    # Each sample and each event says which drone it is of.
    drones = r.steps["drone"]
    assert drones.shape == r.steps["time"].shape
    assert set(drones.tolist()) == {0, 1, 2}
    pollinated = [e for e in r.events if e["kind"] == "pollinated"]
    assert len(pollinated) == 12
    for i in range(3):
        mine = [e for e in pollinated if e["drone"] == i]
        assert len(mine) == s["drones"][i]["pollinated"]
    # A fleet's settings without drones, and a lost drone the fleet has not got, are refused.
    with pytest.raises(aps.InvalidInputError, match="give drones=K"):
        aps.run_mission(config=beds, separation=2.0)
    with pytest.raises(aps.InvalidInputError, match="no drone 5"):
        aps.Mission(config=beds, drones=3, lose=(5, 10.0))
    with pytest.raises(aps.InvalidInputError, match="lose must be"):
        aps.Mission(config=beds, drones=3, lose="drone one")


def test_a_lost_drones_part_is_taken_over_from_python() -> None:
    s = aps.run_mission(
        config={"field": {"length": 40.0, "width": 10.0, "flowers": 40}},
        perception=False,
        drones=3,
        lose={"drone": 1, "at": 12.0},
        repeatable=True,
    )
    assert s["end"]["kind"] == "completed"
    assert s["drones"][1]["end"]["kind"] == "failsafe"
    assert "lost at t = 12.00 s" in s["drones"][1]["end"]["reason"]
    assert s["duplicates"] == 0 and s["collisions"] == 0
    assert s["separation_violations"] == 0
    # The others pollinated what the lost drone left (a few kept out around its vehicle).
    assert s["pollinated"] >= 36
    assert s["drones"][0]["pollinated"] + s["drones"][2]["pollinated"] > 26


def _fleet_jobs(tmp: Any) -> list:
    beds = _three_beds(tmp)
    return [
        {"config": beds, "perception": False, "drones": 3, "seed": s, "repeatable": True}
        for s in range(2)
    ] + [{"flowers": 3, "seed": 0, "repeatable": True}]


def test_a_campaign_of_fleets_has_the_fleets_columns(tmp_path: Any) -> None:
    jobs = _fleet_jobs(tmp_path)
    rows = aps.campaign(jobs, workers=2)
    assert [r["drones"] for r in rows] == [3, 3, 1]
    for r, job in zip(rows, jobs):
        assert set(r) == set(aps.CAMPAIGN_COLUMNS)
        s = aps.run_mission(**job)
        if job.get("drones"):
            assert r["makespan"] == s["makespan"] == r["mission_time"]
            assert r["energy_per_drone"] == [d["energy_thrust_squared"] for d in s["drones"]]
            assert r["energy_thrust_squared"] == pytest.approx(sum(r["energy_per_drone"]))
            assert (r["separation_violations"], r["collisions"]) == (0, 0)
            assert r["pollinated"] == s["pollinated"] == 12
        else:
            assert r["makespan"] == s["mission_time"]
            assert r["energy_per_drone"] == [s["energy_thrust_squared"]]


def test_a_ray_campaign_of_fleets_equals_the_process_campaign(tmp_path: Any) -> None:
    import ray

    jobs = _fleet_jobs(tmp_path)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert aps.campaign(jobs, backend="ray") == aps.campaign(jobs)
    finally:
        ray.shutdown()


def test_a_battery_mission_reports_its_charge_energy_and_swaps() -> None:
    config = {"field": {"flowers": 20, "length": 20.0, "width": 6.0},
              "mission": {"autopilot": {"battery": {"capacity_wh": 0.8}}}}
    r = aps.Mission(config=config, perception=False, seed=2, repeatable=True).run()
    s = r.summary
    assert s["end"]["kind"] == "completed" and s["pollinated"] == 20
    assert s["battery_swaps"] >= 1 and s["energy_wh"] > 0.0
    soc = r.steps["soc"]
    assert soc.shape == r.steps["time"].shape
    assert soc.min() >= 0.15 - 1e-9 and soc.max() <= 1.0
    kinds = [e["kind"] for e in r.events]
    assert kinds.count("battery_low") == kinds.count("battery_swapped") == s["battery_swaps"]
    plain = aps.run_mission(config={"field": config["field"]}, perception=False, seed=2,
                            repeatable=True)
    assert plain["battery_swaps"] == 0 and "soc" not in aps.Mission(
        config={"field": config["field"]}, perception=False, seed=2, repeatable=True
    ).run().steps
