"""Message values as plain JSON-like data, walked with the rosbags Jazzy typestore.

Shared by the checkers in this folder. Plain values: a dict per message (field name to
value), a list per array or sequence, float32 values rounded to single precision so that
values from JSON, rosbags and mcap_ros2 compare exactly.
"""

import sys

try:
    import numpy as np
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import Stores, get_typestore
except ImportError as error:  # CI installs them; a developer may not have.
    print(f"missing Python package ({error}): python3 -m pip install rosbags mcap mcap-ros2-support")
    sys.exit(2)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

NUMPY_DTYPES = {
    "bool": np.bool_,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def fields(typename):
    """(name, field description) pairs of a message type, in wire order."""
    return TYPESTORE.fielddefs[typename][1]


def _plain_primitive(base, value):
    if base == "float32":
        return float(np.float32(value))
    if base == "float64":
        return float(value)
    if base == "bool":
        return bool(value)
    if base == "string":
        return str(value)
    return int(value)


def _element(desc):
    """(kind, name) of an array or sequence element: kind NAME (message) or BASE."""
    sub_kind, sub = desc[1][0]
    return sub_kind, sub


def to_plain(typename, message):
    """Plain values of `message` (a rosbags message, an mcap_ros2 namespace or a dict)."""
    get = message.get if isinstance(message, dict) else lambda name: getattr(message, name)
    plain = {}
    for name, desc in fields(typename):
        value = get(name)
        kind = desc[0]
        if kind == Nodetype.BASE:
            plain[name] = _plain_primitive(desc[1][0], value)
        elif kind == Nodetype.NAME:
            plain[name] = to_plain(desc[1], value)
        else:
            sub_kind, sub = _element(desc)
            if sub_kind == Nodetype.NAME:
                plain[name] = [to_plain(sub, item) for item in value]
            else:
                plain[name] = [_plain_primitive(sub[0], item) for item in list(value)]
    return plain


def from_plain(typename, plain):
    """A rosbags message of `typename` from plain values (as serde_json wrote them)."""
    kwargs = {}
    for name, desc in fields(typename):
        value = plain[name]
        kind = desc[0]
        if kind == Nodetype.BASE:
            base = desc[1][0]
            kwargs[name] = value if base == "string" else NUMPY_DTYPES[base](value).item()
        elif kind == Nodetype.NAME:
            kwargs[name] = from_plain(desc[1], value)
        else:
            sub_kind, sub = _element(desc)
            if sub_kind == Nodetype.NAME:
                kwargs[name] = [from_plain(sub, item) for item in value]
            elif sub[0] == "string":
                kwargs[name] = list(value)
            else:
                kwargs[name] = np.array(value, dtype=NUMPY_DTYPES[sub[0]])
    return TYPESTORE.types[typename](**kwargs)


def differences(expected, actual, path=""):
    """Paths where two plain values differ."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        found = []
        for key in sorted(set(expected) | set(actual)):
            found += differences(expected.get(key), actual.get(key), f"{path}.{key}")
        return found
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{path}: length {len(expected)} != {len(actual)}"]
        found = []
        for index, (left, right) in enumerate(zip(expected, actual)):
            found += differences(left, right, f"{path}[{index}]")
        return found
    if expected != actual or type(expected) is bool and type(actual) is not bool:
        return [f"{path}: {expected!r} != {actual!r}"]
    return []
