"""The MCAP log of `aps mission`, read back with the independent Python `mcap` reader.

Run by scripts/test.sh in its own venv; APS_BIN names the `aps` binary (default
target/release/aps).
"""

import json
import os
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

ROOT = Path(__file__).resolve().parents[2]
APS = os.environ.get("APS_BIN", str(ROOT / "target" / "release" / "aps"))

FOXGLOVE = {
    "/drone/pose": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/field": "foxglove.SceneUpdate",
    "/map": "foxglove.SceneUpdate",
    "/plan": "foxglove.SceneUpdate",
    "/log": "foxglove.Log",
}
OWN = {
    "/aps/state": "aps.State",
    "/aps/control": "aps.Control",
    "/aps/detections": "aps.Detections",
    "/aps/events": "aps.Event",
    "/aps/timing": "aps.Timing",
}


def fly(out: Path, *extra: str) -> dict:
    cfg = out.parent / "short.toml"
    cfg.write_text("[field]\nlength = 15.0\nwidth = 6.0\n")
    cmd = [APS, "mission", "--flowers", "8", "--seed", "3", "--quiet", "--json",
           "--config", str(cfg), "--out", str(out), *extra]
    # (Bounded: a mission that hangs fails the test instead of stalling the suite.)
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission") / "run"
    summary = fly(out)
    return out, summary


def test_channels_schemas_and_encodings(mission):
    out, _ = mission
    with open(out / "mission.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, name in {**FOXGLOVE, **OWN}.items():
            assert topic in channels, f"missing channel {topic}"
            schema = summary.schemas[channels[topic].schema_id]
            assert schema.name == name
            if topic in FOXGLOVE:
                assert schema.encoding == "protobuf"
                assert channels[topic].message_encoding == "protobuf"
                assert len(schema.data) > 100  # a real FileDescriptorSet
            else:
                assert schema.encoding == "jsonschema"
                assert channels[topic].message_encoding == "json"
                assert json.loads(schema.data)["title"] == name


def test_message_counts_match_the_summary(mission):
    out, summary = mission
    counts = Counter()
    events = []
    last = 0
    with open(out / "mission.mcap", "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] += 1
            assert message.log_time == message.publish_time
            last = max(last, message.log_time)
            if channel.topic == "/aps/events":
                events.append(json.loads(message.data))
            if channel.topic == "/aps/state":
                state = json.loads(message.data)
                assert len(state["position"]) == 3 and len(state["reference"]) == 12
    t = summary["mission_time"]
    # 50 state samples per simulated second, on four channels.
    assert abs(counts["/drone/pose"] - 50 * t) < 60
    assert counts["/drone/pose"] == counts["/tf"] == counts["/aps/state"] == counts["/aps/control"]
    # One timing message per planner or controller solve.
    assert counts["/aps/timing"] == (summary["planner_seconds"]["count"]
                                     + summary["control_seconds"]["count"])
    # One pollination event per flower pollinated, one text line per event.
    kinds = Counter(e["kind"] for e in events)
    assert kinds["pollinated"] == summary["pollinated"]
    assert kinds["false_positive"] == summary["false_positives_visited"]
    assert kinds["take_off"] == 1 and kinds["landed"] == 1
    assert counts["/log"] == len(events)
    # log_time is simulation time in ns.
    assert abs(last * 1e-9 - t) < 0.6


def test_the_configuration_travels_in_the_file(mission):
    out, _ = mission
    with open(out / "mission.mcap", "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata["aps.config"]["seed"] == "3"
        assert json.loads(metadata["aps.summary"]["json"]) == mission[1]
        attachments = {a.name: a for a in reader.iter_attachments()}
        text = attachments["mission.toml"].data.decode()
        assert "seed = 3" in text and "[mission.detector]" in text


def test_ctrl_c_leaves_a_finished_file_and_a_partial_summary(tmp_path):
    out = tmp_path / "interrupted"
    cfg = tmp_path / "long.toml"
    # A long mission with the whole map known, so that it is surely still flying at the signal.
    cfg.write_text("[field]\nflowers = 400\nlength = 200.0\n[mission.autopilot]\nperception = false\n")
    proc = subprocess.Popen([APS, "mission", "--quiet", "--json", "--config", str(cfg),
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 60
    # The log is written to a temporary file in the folder and moved into place when finished.
    while not list(out.glob(".mission.mcap.tmp-*")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr  # interrupted: outputs complete, exit code 130
    summary = json.loads(stdout)
    assert summary["end"]["kind"] == "interrupted"
    assert summary["pollinated"] < 400
    written = json.loads((out / "summary.json").read_text())
    assert written == summary
    # The file is finished: the seeking reader opens it and its summary has every channel.
    with open(out / "mission.mcap", "rb") as f:
        reader = make_reader(f)
        assert len(reader.get_summary().channels) == len(FOXGLOVE) + len(OWN)
        kinds = [json.loads(m.data)["kind"] for _s, c, m in reader.iter_messages(topics=["/aps/events"])]
        assert kinds[-1] == "ended"


def test_completed_chunks_survive_a_truncated_file(mission, tmp_path):
    """A killed process leaves a file without summary or footer; the chunks closed before
    (every 10 s of simulated time) are recovered by the stream reader."""
    out, _ = mission
    data = (out / "mission.mcap").read_bytes()
    with open(out / "mission.mcap", "rb") as f:
        total = sum(1 for _ in make_reader(f).iter_messages())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    recovered = 0
    with open(cut, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if type(record).__name__ == "Message":
                    recovered += 1
        except Exception:  # the record cut in half at the end
            pass
    assert total / 3 <= recovered < total


def test_a_fleets_log_has_a_topic_prefix_per_drone(tmp_path):
    # Three beds of four flowers along a 24 m x 8 m field, one drone each (a known map).
    rows = ["id,x,y,z"]
    for bed in range(3):
        for k in range(4):
            rows.append(f"{4 * bed + k},{1.5 + 9 * bed + 1.5 * (k % 2)},{2.5 + 3 * (k // 2)},0.2")
    field = tmp_path / "beds.csv"
    field.write_text("\n".join(rows) + "\n")
    out = tmp_path / "fleet"
    cmd = [APS, "mission", "--map", str(field), "--no-perception", "--drones", "3",
           "--quiet", "--json", "--repeatable", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    fleet = json.loads(done.stdout)
    with open(out / "mission.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        # One field for the fleet; every other topic once per drone, under /drone<i>.
        assert summary.schemas[channels["/field"].schema_id].name == "foxglove.SceneUpdate"
        for i in range(3):
            for topic, name in {**FOXGLOVE, **OWN}.items():
                if topic == "/field":
                    continue
                c = channels[f"/drone{i}{topic}"]
                assert summary.schemas[c.schema_id].name == name
        assert len(channels) == 1 + 3 * (len(FOXGLOVE) + len(OWN) - 1)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert json.loads(metadata["aps.fleet"]["json"]) == fleet
        for i, drone in enumerate(fleet["drones"]):
            assert json.loads(metadata[f"aps.summary.drone{i}"]["json"]) == drone
    kinds = [Counter() for _ in range(3)]
    with open(out / "mission.mcap", "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            for i in range(3):
                if channel.topic == f"/drone{i}/aps/events":
                    kinds[i][json.loads(message.data)["kind"]] += 1
    for i, drone in enumerate(fleet["drones"]):
        assert kinds[i]["pollinated"] == drone["pollinated"] == 4
        assert kinds[i]["take_off"] == 1 and kinds[i]["landed"] == 1
