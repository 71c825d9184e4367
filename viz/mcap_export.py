"""An LCM run log as MCAP, the format Foxglove and ROS 2's tools read (issue 16).

Every LCM channel becomes a plain JSON topic `/lcm/<channel>` with its message field for field
(bytes left out where a Foxglove image or grid carries them), so every figure of the log is
there to plot. The channels that have a picture also become Foxglove well-known messages, in
the fixed frame `map` (the robot's body frame is `base_link`, the camera's `camera`):

- `map` -> `/map`, `foxglove.Grid` (int8 cells: 0 free, 100 occupied, -1 unknown);
- `hybrid_state` -> `/tf`, `foxglove.FrameTransform` map -> base_link, and `/scene/pair`,
  `foxglove.SceneUpdate`: robot and person footprints and the leash (red taut, green slack);
- `robot_pose`, `robot_pose_odom` -> `/robot_pose`, `/robot_pose_odom`, `foxglove.PoseInFrame`;
- `human_state` -> `/person`, `foxglove.PoseInFrame`, and `/scene/tracked_person`,
  `foxglove.SceneUpdate`: the 2-sigma covariance ellipse of the tracked person;
- `lidar_scan` -> `/scan`, `foxglove.LaserScan` in base_link (a range of 0 = no return);
- `depth_image` -> `/depth`, `foxglove.RawImage` `16UC1` (metres = value x depth_scale);
- `global_path`, `local_plan` -> `/scene/global_path`, `/scene/local_plan`,
  `foxglove.SceneUpdate`: the robot's and the person's tracks;
- `guide_goal` -> `/goal`, `foxglove.PoseInFrame`;
- `sim_ground_truth` -> `/scene/truth`, `foxglove.SceneUpdate`: the true footprints.

Each MCAP message's log time is the LCM event's own timestamp; the Foxglove `timestamp` fields
are the messages' `utime`. Messages are written in log order, so log times never decrease.
"""

from __future__ import annotations

import base64
import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from domain.model import ModelParams
from evaluation.mission_log import iter_events
from runtime.services import SERVICES
from viz import foxglove_schemas as fx
from viz import scene

MAP_FRAME, BODY_FRAME, CAMERA_FRAME = "map", "base_link", "camera"
FOOTPRINT_HEIGHT = 0.4  # [m], only for the 3D picture
LINE_THICKNESS = 0.04  # [m]

Json = dict[str, Any]
Convert = Callable[[Any, ModelParams], Json]


def _time(utime: int) -> Json:
    utime = max(int(utime), 0)
    return {"sec": utime // 1_000_000, "nsec": (utime % 1_000_000) * 1000}


def _color(rgb: scene.RGB, a: float = 1.0) -> Json:
    return {"r": rgb[0] / 255, "g": rgb[1] / 255, "b": rgb[2] / 255, "a": a}


def _pose(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> Json:
    qx, qy, qz, qw = scene.yaw_quaternion(theta)
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def _points(xy: np.ndarray, z: float = 0.02) -> list[Json]:
    return [{"x": float(x), "y": float(y), "z": z} for x, y in np.asarray(xy, dtype=float)]


def _line(xy: np.ndarray, rgb: scene.RGB, *, loop: bool = False, a: float = 1.0) -> Json:
    return {
        "type": fx.LINE_LOOP if loop else fx.LINE_STRIP,
        "pose": _pose(0.0, 0.0),
        "thickness": LINE_THICKNESS,
        "scale_invariant": False,
        "points": _points(xy),
        "color": _color(rgb, a),
        "colors": [],
        "indices": [],
    }


def _cylinder(x: float, y: float, radius: float, rgb: scene.RGB, a: float = 0.8) -> Json:
    return {
        "pose": _pose(x, y, z=FOOTPRINT_HEIGHT / 2),
        "size": {"x": 2 * radius, "y": 2 * radius, "z": FOOTPRINT_HEIGHT},
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": _color(rgb, a),
    }


def _entity(entity_id: str, utime: int, **primitives: list[Json]) -> Json:
    entity: Json = {
        "timestamp": _time(utime),
        "frame_id": MAP_FRAME,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):  # fmt: skip
        entity[kind] = primitives.get(kind, [])
    return entity


def _scene(*entities: Json) -> Json:
    return {"deletions": [], "entities": list(entities)}


def _pose_in_frame(utime: int, x: float, y: float, theta: float) -> Json:
    return {"timestamp": _time(utime), "frame_id": MAP_FRAME, "pose": _pose(x, y, theta)}


# --- converters: one LCM message -> one Foxglove message ------------------------------------
def _tf(msg, _: ModelParams) -> Json:
    pose = _pose(msg.x, msg.y, msg.theta)
    return {
        "timestamp": _time(msg.utime),
        "parent_frame_id": MAP_FRAME,
        "child_frame_id": BODY_FRAME,
        "translation": pose["position"],
        "rotation": pose["orientation"],
    }


def _pair(msg, p: ModelParams) -> Json:
    pair = scene.pair_from_hybrid(msg)
    (rx, ry, _), (hx, hy) = pair.robot, pair.person
    heading = np.array([(rx, ry), scene.heading_tip(pair.robot, 1.5 * p.robot_radius)])
    return _scene(
        _entity("robot", msg.utime, cylinders=[_cylinder(rx, ry, p.robot_radius, scene.ROBOT)],
                lines=[_line(heading, scene.TRUTH)]),
        _entity("person", msg.utime,
                cylinders=[_cylinder(hx, hy, p.person_radius, scene.PERSON)]),
        _entity("leash", msg.utime,
                lines=[_line(np.array([(rx, ry), (hx, hy)]), scene.leash_colour(pair.mode))]),
    )  # fmt: skip


def _robot_pose(msg, _: ModelParams) -> Json:
    return _pose_in_frame(msg.utime, msg.x, msg.y, msg.theta)


def _person(msg, _: ModelParams) -> Json:
    return _pose_in_frame(msg.utime, msg.x, msg.y, math.atan2(msg.vy, msg.vx))


def _tracked_person(msg, _: ModelParams) -> Json:
    a, b, angle = scene.covariance_ellipse(scene.track_position_cov(msg))
    outline = scene.ellipse_outline((msg.x, msg.y), a, b, angle)
    return _scene(_entity("tracked_person", msg.utime, lines=[_line(outline, scene.TRACK)]))


def _goal(msg, _: ModelParams) -> Json:
    return _pose_in_frame(msg.utime, msg.x, msg.y, msg.theta)


def _scan(msg, _: ModelParams) -> Json:
    n = len(msg.ranges)
    return {
        "timestamp": _time(msg.utime),
        "frame_id": BODY_FRAME,
        "pose": _pose(0.0, 0.0),
        "start_angle": msg.angle_min,
        "end_angle": msg.angle_min + msg.angle_increment * max(n - 1, 0),
        "ranges": list(msg.ranges),
        "intensities": [],
    }


def _depth(msg, _: ModelParams) -> Json:
    depth = scene.depth_frame(msg)
    if depth is None:  # an undecodable frame still leaves a (black) image of the right size
        depth = np.zeros((max(msg.height, 0), max(msg.width, 0)), dtype=np.uint16)
    height, width = depth.shape
    return {
        "timestamp": _time(msg.utime),
        "frame_id": CAMERA_FRAME,
        "width": width,
        "height": height,
        "encoding": "16UC1",
        "step": 2 * width,
        "data": base64.b64encode(depth.astype("<u2").tobytes()).decode(),
    }


def _grid(msg, _: ModelParams) -> Json:
    cells = np.asarray(msg.cells, dtype=np.int8)
    return {
        "timestamp": _time(msg.utime),
        "frame_id": MAP_FRAME,
        "pose": _pose(msg.origin_x, msg.origin_y),
        "column_count": msg.width,
        "cell_size": {"x": msg.resolution, "y": msg.resolution},
        "row_stride": msg.width,
        "cell_stride": 1,
        "fields": [{"name": "occupancy", "offset": 0, "type": fx.INT8}],
        "data": base64.b64encode(cells.tobytes()).decode(),
    }


def _tracks(entity_id: str, robot_rgb: scene.RGB) -> Convert:
    def convert(msg, _: ModelParams) -> Json:
        robot, person = scene.plan_tracks(msg)
        return _scene(
            _entity(entity_id, msg.utime,
                    lines=[_line(robot, robot_rgb), _line(person, scene.PERSON, a=0.6)])
        )  # fmt: skip

    return convert


def _truth(msg, p: ModelParams) -> Json:
    robot = scene.ellipse_outline((msg.robot_x, msg.robot_y), p.robot_radius, p.robot_radius, 0)
    person = scene.ellipse_outline(
        (msg.person_x, msg.person_y), p.person_radius, p.person_radius, 0
    )
    return _scene(
        _entity("truth", msg.utime,
                lines=[_line(robot, scene.TRUTH, loop=True), _line(person, scene.TRUTH, loop=True)])
    )  # fmt: skip


@dataclass(frozen=True)
class Topic:
    name: str
    schema: fx.Schema
    convert: Convert


#: The Foxglove topics each channel feeds (besides its plain JSON copy `/lcm/<channel>`).
FOXGLOVE_TOPICS: dict[str, tuple[Topic, ...]] = {
    "map": (Topic("/map", fx.GRID, _grid),),
    "hybrid_state": (
        Topic("/tf", fx.FRAME_TRANSFORM, _tf),
        Topic("/scene/pair", fx.SCENE_UPDATE, _pair),
    ),
    "robot_pose": (Topic("/robot_pose", fx.POSE_IN_FRAME, _robot_pose),),
    "robot_pose_odom": (Topic("/robot_pose_odom", fx.POSE_IN_FRAME, _robot_pose),),
    "human_state": (
        Topic("/person", fx.POSE_IN_FRAME, _person),
        Topic("/scene/tracked_person", fx.SCENE_UPDATE, _tracked_person),
    ),
    "lidar_scan": (Topic("/scan", fx.LASER_SCAN, _scan),),
    "depth_image": (Topic("/depth", fx.RAW_IMAGE, _depth),),
    "global_path": (
        Topic("/scene/global_path", fx.SCENE_UPDATE, _tracks("global_path", scene.GLOBAL_PATH)),
    ),
    "local_plan": (
        Topic("/scene/local_plan", fx.SCENE_UPDATE, _tracks("local_plan", scene.LOCAL_PLAN)),
    ),
    "guide_goal": (Topic("/goal", fx.POSE_IN_FRAME, _goal),),
    "sim_ground_truth": (Topic("/scene/truth", fx.SCENE_UPDATE, _truth),),
}

#: Fields left out of the plain JSON copies: the Foxglove image and grid carry them.
JSON_OMITS: dict[str, tuple[str, ...]] = {"depth_image": ("png",), "map": ("cells",)}


def json_topic(channel: str) -> str:
    return f"/lcm/{channel}"


def _finite(value: Any) -> Any:
    """JSON has no NaN or infinity: such a value becomes null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


@cache
def _plain_schema(channel: str) -> fx.Schema:
    return fx.lcm_json_schema(SERVICES[channel].msg_type, JSON_OMITS.get(channel, ()))


def lcm_as_json(channel: str, msg: Any) -> Json:
    omit = JSON_OMITS.get(channel, ())
    return {name: _finite(getattr(msg, name)) for name in msg.__slots__ if name not in omit}


@dataclass
class ExportSummary:
    out: Path
    channel_messages: Counter = field(default_factory=Counter)  # LCM messages read per channel
    topic_messages: Counter = field(default_factory=Counter)  # MCAP messages written per topic
    skipped_events: int = 0  # events on channels the stack does not know, or undecodable


def export_mcap(log_path: Path, out_path: Path, params: ModelParams | None = None) -> ExportSummary:
    """Write `out_path` (MCAP, zstd chunks) from the LCM log at `log_path`."""
    params = params or ModelParams()
    summary = ExportSummary(out_path)
    try:
        _write(log_path, out_path, params, summary)
    except BaseException:  # never leave a half-written file that looks like an export
        out_path.unlink(missing_ok=True)
        raise
    return summary


def _write(log_path: Path, out_path: Path, params: ModelParams, summary: ExportSummary) -> None:
    with open(out_path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="guide-dog viz.mcap_export")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}

        def channel_id(topic: str, schema: fx.Schema) -> int:
            if topic not in channel_ids:
                name = schema["title"]
                if name not in schema_ids:
                    schema_ids[name] = writer.register_schema(
                        name, "jsonschema", json.dumps(schema).encode()
                    )
                channel_ids[topic] = writer.register_channel(topic, "json", schema_ids[name])
            return channel_ids[topic]

        for event in iter_events(log_path):
            svc = SERVICES.get(event.channel)
            if svc is None:
                summary.skipped_events += 1
                continue
            try:
                msg = svc.msg_type.decode(event.data)
            except Exception:  # a corrupt event: count it, keep going
                summary.skipped_events += 1
                continue
            log_ns = int(event.timestamp) * 1000
            plain = lcm_as_json(event.channel, msg)
            out = [(json_topic(event.channel), _plain_schema(event.channel), plain)]
            out += [(t.name, t.schema, t.convert(msg, params))
                    for t in FOXGLOVE_TOPICS.get(event.channel, ())]  # fmt: skip
            for topic, schema, payload in out:
                data = json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()
                writer.add_message(channel_id(topic, schema), log_ns, data, log_ns)
                summary.topic_messages[topic] += 1
            summary.channel_messages[event.channel] += 1
        writer.finish()
