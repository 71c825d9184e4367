"""JSON schemas (`jsonschema` encoding in MCAP) of the Foxglove well-known messages the export
writes, and of plain JSON copies of our LCM types.

Foxglove recognises a channel by its schema name (`foxglove.SceneUpdate`, ...); the schema text
describes the message so that generic tools can validate and decode it. The field names, types
and required lists follow Foxglove's published message definitions; every field is required
there, so every message the export writes has every field. In JSON, times are
{"sec", "nsec"} and byte fields are base64 strings.
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]

_NUMBER: Schema = {"type": "number"}
_INT: Schema = {"type": "integer"}
_UINT: Schema = {"type": "integer", "minimum": 0}
_BOOL: Schema = {"type": "boolean"}
_STRING: Schema = {"type": "string"}
_BYTES: Schema = {"type": "string", "contentEncoding": "base64"}


def _object(title: str, **properties: Schema) -> Schema:
    return {
        "title": title,
        "type": "object",
        "properties": properties,
        "required": list(properties),
    }


def _array(items: Schema) -> Schema:
    return {"type": "array", "items": items}


def _enum(title: str, **values: int) -> Schema:
    return {"title": title, "oneOf": [{"title": k, "const": v} for k, v in values.items()]}


TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": _UINT, "nsec": {**_UINT, "maximum": 999_999_999}},
    "required": ["sec", "nsec"],
}
DURATION = {
    "type": "object",
    "title": "duration",
    "properties": {"sec": _INT, "nsec": {**_UINT, "maximum": 999_999_999}},
    "required": ["sec", "nsec"],
}
VECTOR2 = _object("foxglove.Vector2", x=_NUMBER, y=_NUMBER)
VECTOR3 = _object("foxglove.Vector3", x=_NUMBER, y=_NUMBER, z=_NUMBER)
POINT3 = _object("foxglove.Point3", x=_NUMBER, y=_NUMBER, z=_NUMBER)
QUATERNION = _object("foxglove.Quaternion", x=_NUMBER, y=_NUMBER, z=_NUMBER, w=_NUMBER)
POSE = _object("foxglove.Pose", position=VECTOR3, orientation=QUATERNION)
COLOR = _object("foxglove.Color", r=_NUMBER, g=_NUMBER, b=_NUMBER, a=_NUMBER)
KEY_VALUE = _object("foxglove.KeyValuePair", key=_STRING, value=_STRING)

ARROW = _object(
    "foxglove.ArrowPrimitive", pose=POSE, shaft_length=_NUMBER, shaft_diameter=_NUMBER,
    head_length=_NUMBER, head_diameter=_NUMBER, color=COLOR,
)  # fmt: skip
CUBE = _object("foxglove.CubePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
SPHERE = _object("foxglove.SpherePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
CYLINDER = _object(
    "foxglove.CylinderPrimitive", pose=POSE, size=VECTOR3, bottom_scale=_NUMBER,
    top_scale=_NUMBER, color=COLOR,
)  # fmt: skip
LINE_TYPE = _enum("foxglove.LineType", LINE_STRIP=0, LINE_LOOP=1, LINE_LIST=2)
LINE = _object(
    "foxglove.LinePrimitive", type=LINE_TYPE, pose=POSE, thickness=_NUMBER,
    scale_invariant=_BOOL, points=_array(POINT3), color=COLOR, colors=_array(COLOR),
    indices=_array(_UINT),
)  # fmt: skip
TRIANGLES = _object(
    "foxglove.TriangleListPrimitive", pose=POSE, points=_array(POINT3), color=COLOR,
    colors=_array(COLOR), indices=_array(_UINT),
)  # fmt: skip
TEXT = _object(
    "foxglove.TextPrimitive", pose=POSE, billboard=_BOOL, font_size=_NUMBER,
    scale_invariant=_BOOL, color=COLOR, text=_STRING,
)  # fmt: skip
MODEL = _object(
    "foxglove.ModelPrimitive", pose=POSE, scale=VECTOR3, color=COLOR, override_color=_BOOL,
    url=_STRING, media_type=_STRING, data=_BYTES,
)  # fmt: skip
SCENE_ENTITY = _object(
    "foxglove.SceneEntity", timestamp=TIME, frame_id=_STRING, id=_STRING, lifetime=DURATION,
    frame_locked=_BOOL, metadata=_array(KEY_VALUE), arrows=_array(ARROW), cubes=_array(CUBE),
    spheres=_array(SPHERE), cylinders=_array(CYLINDER), lines=_array(LINE),
    triangles=_array(TRIANGLES), texts=_array(TEXT), models=_array(MODEL),
)  # fmt: skip
SCENE_DELETION = _object(
    "foxglove.SceneEntityDeletion", timestamp=TIME,
    type=_enum("foxglove.SceneEntityDeletionType", MATCHING_ID=0, ALL=1), id=_STRING,
)  # fmt: skip
SCENE_UPDATE = _object(
    "foxglove.SceneUpdate", deletions=_array(SCENE_DELETION), entities=_array(SCENE_ENTITY)
)
FRAME_TRANSFORM = _object(
    "foxglove.FrameTransform", timestamp=TIME, parent_frame_id=_STRING, child_frame_id=_STRING,
    translation=VECTOR3, rotation=QUATERNION,
)  # fmt: skip
POSE_IN_FRAME = _object("foxglove.PoseInFrame", timestamp=TIME, frame_id=_STRING, pose=POSE)
LASER_SCAN = _object(
    "foxglove.LaserScan", timestamp=TIME, frame_id=_STRING, pose=POSE, start_angle=_NUMBER,
    end_angle=_NUMBER, ranges=_array(_NUMBER), intensities=_array(_NUMBER),
)  # fmt: skip
NUMERIC_TYPE = _enum(
    "foxglove.NumericType", UNKNOWN=0, UINT8=1, INT8=2, UINT16=3, INT16=4, UINT32=5, INT32=6,
    FLOAT32=7, FLOAT64=8,
)  # fmt: skip
PACKED_FIELD = _object("foxglove.PackedElementField", name=_STRING, offset=_UINT, type=NUMERIC_TYPE)
GRID = _object(
    "foxglove.Grid", timestamp=TIME, frame_id=_STRING, pose=POSE, column_count=_UINT,
    cell_size=VECTOR2, row_stride=_UINT, cell_stride=_UINT, fields=_array(PACKED_FIELD),
    data=_BYTES,
)  # fmt: skip
RAW_IMAGE = _object(
    "foxglove.RawImage", timestamp=TIME, frame_id=_STRING, width=_UINT, height=_UINT,
    encoding=_STRING, step=_UINT, data=_BYTES,
)  # fmt: skip

#: Values of foxglove.NumericType and foxglove.LineType used by the export.
INT8 = 2
LINE_STRIP, LINE_LOOP = 0, 1

_LCM_SCALARS: dict[str, Schema] = {
    "int8_t": _INT, "int16_t": _INT, "int32_t": _INT, "int64_t": _INT, "byte": _INT,
    "float": _NUMBER, "double": _NUMBER, "boolean": _BOOL, "string": _STRING,
}  # fmt: skip


def lcm_json_schema(msg_type: type, omit: tuple[str, ...] = ()) -> Schema:
    """The JSON schema of an lcm-gen Python type's fields (`omit`: fields left out, such as a
    PNG's bytes carried by a Foxglove image instead). Arrays nest by their dimensions."""
    props: dict[str, Schema] = {}
    for name, typename, dims in zip(
        msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__, strict=True
    ):
        if name in omit:
            continue
        schema = _LCM_SCALARS[typename]
        for _ in dims or ():
            schema = _array(schema)
        props[name] = schema
    return _object(f"lcm.{msg_type.__name__}", **props)
