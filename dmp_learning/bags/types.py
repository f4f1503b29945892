"""Message types of the bags: ROS 2 Jazzy's standard types plus this package's record types.

The record types exist only in bags.  They are defined as ``.msg`` text in ``msg_defs/`` and registered at
run time in a rosbags typestore, which gives them the same RIHS01 type hash rosidl would generate, so any
rosbag2 tool that has the definitions can read them.  Nothing is serialised by hand: messages are built as
typestore classes and serialised with ``Typestore.serialize_cdr``.
"""
from __future__ import annotations

from functools import lru_cache

from ..resources import data_dir

PREFIX = "dmp_learning/msg/"
RECORDING_INFO = PREFIX + "RecordingInfo"
RUN_CONFIG = PREFIX + "RunConfig"
ROLLOUT = PREFIX + "Rollout"
UPDATE = PREFIX + "Update"
JOINT_STATE = "sensor_msgs/msg/JointState"


@lru_cache(maxsize=1)
def typestore():
    """A Jazzy typestore with every ``msg_defs/*.msg`` registered as ``dmp_learning/msg/<Name>``."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(data_dir("msg_defs").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), PREFIX + path.stem))
    store.register(types)
    return store


def make(msgtype, **fields):
    """Build a message of ``msgtype``; nested ``stamp`` may be given as integer nanoseconds."""
    store = typestore()
    cls = store.types[msgtype]
    if "stamp" in fields and isinstance(fields["stamp"], int):
        fields["stamp"] = time_msg(fields["stamp"])
    return cls(**fields)


def time_msg(stamp_ns):
    cls = typestore().types["builtin_interfaces/msg/Time"]
    return cls(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def stamp_ns(time):
    return int(time.sec) * 1_000_000_000 + int(time.nanosec)
