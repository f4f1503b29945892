"""Message types of the bags: ROS 2 Jazzy's standard types plus this package's record types.

The record types exist only in bags.  They are defined as ``.msg`` text in ``msg_defs/`` and registered at
run time in a rosbags typestore, which gives them the same RIHS01 type hash rosidl would generate, so any
rosbag2 tool that has the definitions can read them.  Nothing is serialised by hand: messages are built as
typestore classes and serialised with ``Typestore.serialize_cdr``.

Changing a definition
    A bag holds the definitions it was written with (rosbag2 metadata / MCAP schemas) and is read with them,
    so bags written before a field was added stay readable; code reading them must allow for the field's
    absence (``getattr(msg, "terms", None)``).  For a bag that holds only the types' hashes and no definitions
    (copied by a tool that dropped them) the reader looks in :data:`EARLIER` for the earlier definition with
    the recorded hash: when a ``.msg`` file changes, append its previous text there.
"""
from __future__ import annotations

from functools import lru_cache

from ..core.resources import data_dir

PREFIX = "dmp_learning/msg/"
RECORDING_INFO = PREFIX + "RecordingInfo"
RUN_CONFIG = PREFIX + "RunConfig"
ROLLOUT = PREFIX + "Rollout"
UPDATE = PREFIX + "Update"
JOINT_STATE = "sensor_msgs/msg/JointState"

# Earlier definitions of the record types, oldest first (see "Changing a definition" above).
EARLIER = {
    # before the cost terms and distances (term_names, terms, error_names, errors) were logged
    ROLLOUT: ["""# One executed rollout of a learning run, written before the update that uses it.
builtin_interfaces/Time stamp
uint32 update                # index of the update this rollout feeds (0-based)
uint32 index                 # rollout index within the update
string strategy              # standard | relevant | dual
uint32 r                     # coordination dimension when the rollout was drawn
string status                # ok | refused (safety gate) | failed (worker lost)
string detail                # why, when status is not ok
string worker                # namespace of the simulator (or robot) that executed it
uint32 n_dof
uint32 n_steps
float64[] parameters         # explored latent parameters A + eps, r x P, row-major
float64[] noise              # eps, r x P, row-major
float64[] theta              # full-space DMP weights sent to the generator, d x n_basis
float64[] theta_e            # second-layer weights, d x n_exc (empty unless dual)
float64[] t                  # executed trajectory: times (s), n_steps
float64[] q                  # positions, n_steps x n_dof, row-major
float64[] qd
float64[] qdd
float64[] effort
float64[] cost               # immediate cost per timestep, n_steps
float64 total_cost
"""],
}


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


@lru_cache(maxsize=None)
def earlier_fielddefs(msgtype, digest):
    """The field definitions of the earlier definition of ``msgtype`` (:data:`EARLIER`) whose RIHS01 hash is
    ``digest``, or None."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    for text in EARLIER.get(msgtype, ()):
        store = get_typestore(Stores.ROS2_JAZZY)
        parsed = get_types_from_msg(text, msgtype)
        store.register(parsed)
        if store.hash_rihs01(msgtype) == digest:
            return parsed[msgtype]
    return None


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
