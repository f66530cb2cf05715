"""The ROS 2 Jazzy type store of `rosbags`, with the types Jazzy's store lacks registered from the
project's own .msg files (smoke_seg_msgs/msg, and the vision_msgs 4.x layout in
smoke_seg_msgs/interfaces/vision_msgs/msg)."""
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

ROOT = Path(__file__).resolve().parents[2]
MSG_DIRS = [
    ("vision_msgs", ROOT / "smoke_seg_msgs/interfaces/vision_msgs/msg"),
    ("smoke_seg_msgs", ROOT / "smoke_seg_msgs/msg"),
]

NUMPY_DTYPES = {
    "bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
    "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}


def typestore():
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for pkg, folder in MSG_DIRS:
        for f in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(f.read_text(), f"{pkg}/msg/{f.stem}"))
    ts.register(types)
    return ts


def _field_from_json(ts, desc, value):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return value
    if kind == Nodetype.NAME:
        return from_json(ts, detail, value)
    (sub_kind, sub_detail), _count = detail
    if sub_kind == Nodetype.BASE and sub_detail[0] in NUMPY_DTYPES:
        return np.array(value, dtype=NUMPY_DTYPES[sub_detail[0]])
    return [_field_from_json(ts, (sub_kind, sub_detail), v) for v in value]


def from_json(ts, typename, value):
    """A rosbags message object of `typename` from the JSON form of the Rust struct (same field names)."""
    fields = ts.fielddefs[typename][1]
    kwargs = {name: _field_from_json(ts, desc, value[name]) for name, desc in fields}
    return ts.types[typename](**kwargs)


def _field_to_json(ts, desc, value):
    kind, detail = desc
    if kind == Nodetype.BASE:
        return value.item() if isinstance(value, np.generic) else value
    if kind == Nodetype.NAME:
        return to_json(ts, detail, value)
    (sub_kind, sub_detail), _count = detail
    if isinstance(value, np.ndarray):
        return value.tolist()
    return [_field_to_json(ts, (sub_kind, sub_detail), v) for v in value]


def to_json(ts, typename, msg):
    fields = ts.fielddefs[typename][1]
    return {name: _field_to_json(ts, desc, getattr(msg, name)) for name, desc in fields}
