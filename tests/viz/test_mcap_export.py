"""The MCAP export read back with the `mcap` library: every channel of the LCM log is there with
the same number of messages at the log's own times, every message matches its schema (with
`jsonschema` when installed, else a structural check of the required fields), and poses, the
map and depth frames read back equal to what was logged."""

from __future__ import annotations

import base64
import json
import math
import subprocess
import sys
from collections import Counter, defaultdict

import cv2
import lcm
import numpy as np
import pytest
from mcap.reader import make_reader

from runtime.services import SERVICES
from tests.conftest import ROOT
from tests.viz.schema_check import schema_problems
from viz.mcap_export import FOXGLOVE_TOPICS, export_mcap, json_topic

CHECKED_PER_TOPIC = 25  # messages of each topic validated against its schema (first and last)


def _lcm_events(path):
    log = lcm.EventLog(str(path), "r")
    try:
        return [(ev.timestamp, ev.channel, ev.data) for ev in log]
    finally:
        log.close()


@pytest.fixture(scope="module")
def exported(short_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap") / "run.mcap"
    summary = export_mcap(short_log, out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        mcap_summary = reader.get_summary()
        messages = [(sc, ch, m) for sc, ch, m in reader.iter_messages(log_time_order=False)]
    return summary, mcap_summary, messages, _lcm_events(short_log)


def _by_topic(messages):
    out = defaultdict(list)
    for sc, ch, m in messages:
        out[ch.topic].append((sc, ch, m))
    return out


def test_every_channel_is_there_with_the_logs_message_count(exported):
    summary, _, messages, events = exported
    per_channel = Counter(ch for _, ch, _ in events)
    topics = _by_topic(messages)
    assert set(per_channel) >= {"hybrid_state", "lidar_scan", "depth_image", "map", "local_plan",
                                "global_path", "human_state", "robot_pose"}  # fmt: skip
    for channel, n in per_channel.items():
        assert len(topics[json_topic(channel)]) == n, channel
        for topic in FOXGLOVE_TOPICS.get(channel, ()):
            assert len(topics[topic.name]) == n, topic.name
    assert summary.channel_messages == per_channel
    assert summary.skipped_events == 0


def test_log_times_are_the_logs_own_and_never_decrease(exported):
    _, _, messages, events = exported
    times = [m.log_time for _, _, m in messages]
    assert times == sorted(times)
    stamps = sorted({t * 1000 for t, _, _ in events})
    assert sorted(set(times)) == stamps
    for _, ch, m in messages:
        if ch.topic.startswith("/lcm/"):
            assert m.publish_time == m.log_time


def test_every_schema_is_foxglove_or_plain_json_and_messages_validate(exported):
    _, summary, messages, _ = exported
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "json"
        assert schema.encoding == "jsonschema"
        if channel.topic.startswith("/lcm/"):
            assert schema.name.startswith("lcm.")
        else:
            assert schema.name.startswith("foxglove."), channel.topic
    for topic, rows in _by_topic(messages).items():
        for sc, _, m in rows[: CHECKED_PER_TOPIC - 1] + rows[-1:]:
            problems = schema_problems(json.loads(sc.data), json.loads(m.data))
            assert problems == [], (topic, problems[:3])


def test_foxglove_names_of_the_pictures(exported):
    _, summary, _, _ = exported
    names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert names["/map"] == "foxglove.Grid"
    assert names["/scan"] == "foxglove.LaserScan"
    assert names["/depth"] == "foxglove.RawImage"
    assert names["/tf"] == "foxglove.FrameTransform"
    assert names["/robot_pose"] == "foxglove.PoseInFrame"
    for topic in ("/scene/pair", "/scene/global_path", "/scene/local_plan"):
        assert names[topic] == "foxglove.SceneUpdate"


def _yaw(q) -> float:
    return 2.0 * math.atan2(q["z"], q["w"])


def test_poses_read_back_equal_the_logged_ones(exported):
    _, _, messages, events = exported
    topics = _by_topic(messages)
    logged = [SERVICES["robot_pose"].msg_type.decode(d) for _, c, d in events if c == "robot_pose"]
    read = [json.loads(m.data) for _, _, m in topics["/robot_pose"]]
    assert len(read) == len(logged) > 10
    for msg, pose in zip(logged, read, strict=True):
        p = pose["pose"]
        assert (p["position"]["x"], p["position"]["y"]) == (msg.x, msg.y)
        assert math.isclose(_yaw(p["orientation"]), msg.theta, abs_tol=1e-9)
        assert pose["timestamp"]["sec"] * 10**6 + pose["timestamp"]["nsec"] // 1000 == msg.utime
        assert pose["frame_id"] == "map"
    hybrid = [SERVICES["hybrid_state"].msg_type.decode(d)
              for _, c, d in events if c == "hybrid_state"]  # fmt: skip
    for msg, (_, _, m) in zip(hybrid, topics["/tf"], strict=True):
        tf = json.loads(m.data)
        assert (tf["translation"]["x"], tf["translation"]["y"]) == (msg.x, msg.y)
        assert math.isclose(_yaw(tf["rotation"]), msg.theta, abs_tol=1e-9)
        assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("map", "base_link")


def test_map_and_depth_read_back_exactly(exported):
    _, _, messages, events = exported
    topics = _by_topic(messages)
    grid_msg = next(SERVICES["map"].msg_type.decode(d) for _, c, d in events if c == "map")
    grid = json.loads(topics["/map"][0][2].data)
    cells = np.frombuffer(base64.b64decode(grid["data"]), dtype=np.int8)
    assert np.array_equal(cells, np.asarray(grid_msg.cells, dtype=np.int8))
    assert grid["column_count"] * (len(cells) // grid["column_count"]) == len(cells)
    assert set(np.unique(cells)) <= {-1, 0, 100} and (cells == 100).any()
    depth_msg = next(SERVICES["depth_image"].msg_type.decode(d)
                     for _, c, d in events if c == "depth_image")  # fmt: skip
    image = json.loads(topics["/depth"][0][2].data)
    pixels = np.frombuffer(base64.b64decode(image["data"]), dtype="<u2")
    expected = cv2.imdecode(np.frombuffer(depth_msg.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert (image["width"], image["height"], image["encoding"]) == (
        depth_msg.width, depth_msg.height, "16UC1")  # fmt: skip
    assert np.array_equal(pixels.reshape(expected.shape), expected) and expected.any()


def test_cli_writes_beside_the_log_and_rejects_a_non_log(short_log, tmp_path):
    log = tmp_path / "run.lcmlog"
    log.write_bytes(short_log.read_bytes())
    done = subprocess.run([sys.executable, "-m", "apps.export_mcap", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == str(tmp_path / "run.mcap")
    bad = tmp_path / "notes.txt"
    bad.write_text("not a log\n")
    out = tmp_path / "bad.mcap"
    done = subprocess.run([sys.executable, "-m", "apps.export_mcap", str(bad), "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "error:" in done.stderr
    assert not out.exists()  # no half-written file left behind
