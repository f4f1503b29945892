"""How bulk arrays travel between the nodes on standard ``std_msgs/Float64MultiArray`` messages (ROS-free).

A whole trajectory crosses processes as one flat array (about 10x cheaper here than one message object per
point).  The two dimensions of the ``layout`` carry the metadata as ``key=value`` words in their labels::

    dim[0]  label "kind=<kind> id=<request id> [status=<ok|...>] [worker=<ns>] [more=...]"  size N rows
    dim[1]  label "columns=<c1>,<c2>,... joints=<j1>,<j2>,..."                              size C columns

``data`` holds N x C doubles, row-major.  Column groups are named ``t`` (one column) or ``q``, ``qd``, ``qdd``,
``effort``, ``theta``, ... (one column per joint each).  Values must not contain spaces; ``detail`` text is
percent-encoded.  Kinds used by the package:

``trajectory_request``  generator -> simulator: columns t,q,qd,qdd (the reference to execute); several
                        references of one time grid travel as one request, stacked row-wise, with their
                        request ids in ``ids=<id1>,<id2>,...`` (:func:`pack_batch`), and are simulated as
                        one batch
``trajectory_result``   simulator -> generator/learner: columns t,q,qd,qdd,effort (executed, measured), one
                        per request id; a batch-mode sim adds ``compute_ms`` and ``compute_cpu_ms``, its
                        share of the wall and processor time of the simulation itself, and ``batch``, the
                        number of references simulated with it
``rollout_request``     learner -> generator: one row, columns theta[,theta_e] (DMP weights, row-major);
                        ``last=1`` on the last request of a burst to one worker
``rollout_result``      generator -> learner: the trajectory_result, or status=refused with a detail
"""
from __future__ import annotations

import array
import struct
from dataclasses import dataclass, field
from urllib.parse import quote, unquote

import numpy as np

GROUP_WIDTH_ONE = ("t",)


@dataclass
class Packet:
    kind: str
    id: str
    columns: list                     # column group names, in order
    joints: list
    data: np.ndarray                  # (N, C)
    meta: dict = field(default_factory=dict)

    def group(self, name):
        """The columns of one group: (N,) for ``t``, (N, width) otherwise."""
        start = 0
        for col, width in zip(self.columns, self.widths):
            if col == name:
                block = self.data[:, start:start + width]
                return block[:, 0] if col in GROUP_WIDTH_ONE else block
            start += width
        raise ValueError(f"packet {self.kind} {self.id} has no column group {name!r}; it has {self.columns}")

    @property
    def widths(self):
        if "widths" in self.meta:
            return [int(w) for w in self.meta["widths"].split(",")]
        return [1 if c in GROUP_WIDTH_ONE else len(self.joints) for c in self.columns]


def pack(kind, request_id, groups, joints, **meta):
    """Build (labels, sizes, flat data) from ordered ``groups`` {name: array (N,) or (N, w)}.

    Returns a dict with ``dim0``, ``dim1`` (label, size, stride triples) and ``data`` (1-D float64 array).
    """
    blocks, names, widths = [], [], []
    n = None
    for name, arr in groups.items():
        arr = np.asarray(arr, dtype=float)
        arr = arr[:, None] if arr.ndim == 1 else arr
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise ValueError(f"column group {name!r} has {arr.shape[0]} rows, expected {n}")
        blocks.append(arr)
        names.append(name)
        widths.append(arr.shape[1])
    return _layout(kind, request_id, names, widths, blocks, 0 if n is None else n, joints, meta)


def pack_blocks(kind, request_id, blocks, joints, **meta):
    """:func:`pack` of column groups that already sit side by side: ``blocks`` = ``[(names, widths, array)]``,
    each array (N, sum(widths)) holding its groups' columns in order (e.g. a received :class:`Packet`'s
    ``columns``, ``widths`` and ``data``).  Each block is copied into the rows once, instead of group by group;
    the result is what :func:`pack` gives for the same groups."""
    names = [n for block_names, _, _ in blocks for n in block_names]
    widths = [int(w) for _, block_widths, _ in blocks for w in block_widths]
    arrays = [np.asarray(a, dtype=float).reshape(len(a), -1) for _, _, a in blocks]
    for (block_names, block_widths, _), arr in zip(blocks, arrays):
        if arr.shape[1] != sum(block_widths) or len(block_names) != len(block_widths):
            raise ValueError(f"column groups {list(block_names)} of widths {list(block_widths)} do not match an "
                             f"array of {arr.shape[1]} columns")
    n = arrays[0].shape[0] if arrays else 0
    if any(arr.shape[0] != n for arr in arrays):
        raise ValueError(f"column blocks have {[arr.shape[0] for arr in arrays]} rows, expected {n} each")
    return _layout(kind, request_id, names, widths, arrays, n, joints, meta)


def _layout(kind, request_id, names, widths, blocks, n, joints, meta):
    """The packet of column groups ``names`` (``widths`` columns each) held by ``blocks`` of ``n`` rows, placed
    side by side: labels, sizes and flat data (what :func:`pack` returns)."""
    data = np.ascontiguousarray(np.hstack(blocks)) if blocks else np.zeros((0, 0))
    if any(w != (1 if c in GROUP_WIDTH_ONE else len(joints)) for c, w in zip(names, widths)):
        meta["widths"] = ",".join(str(w) for w in widths)
    words = [f"kind={kind}", f"id={request_id}"] + [f"{k}={_enc(v)}" for k, v in meta.items()]
    c = data.shape[1] if data.ndim == 2 else 0
    return {"dim0": (" ".join(words), n, n * c), "dim1": (f"columns={','.join(names)} joints={','.join(joints)}", c, c),
            "data": data.reshape(-1)}


def pack_batch(kind, items, joints, names=("q", "qd", "qdd")):
    """One packet of K references ``items = [(request_id, t, {name: (N, d)})]`` that share the time grid ``t``:
    the groups stacked row-wise (K N rows, ``t`` repeated) and the ids in ``ids``; :func:`split_batch` undoes
    it.  A single item is an ordinary packet."""
    if len(items) > 1 and any("," in it[0] for it in items):
        raise ValueError("a request id in a batch must not contain a comma: send it alone")
    if len(items) == 1:
        rid, t, arrays = items[0]
        return pack(kind, rid, {"t": t, **{n: arrays[n] for n in names}}, joints)
    t = np.concatenate([np.asarray(it[1], dtype=float) for it in items])
    groups = {"t": t, **{n: np.concatenate([np.asarray(it[2][n], dtype=float) for it in items]) for n in names}}
    return pack(kind, items[0][0], groups, joints, ids=",".join(it[0] for it in items))


def batch_ids(pkt):
    """The request ids a packet carries: its ``ids`` (a batch), else its own id; ValueError for an empty or
    repeated id."""
    if "ids" not in pkt.meta:
        return [pkt.id]
    ids = pkt.meta["ids"].split(",")
    if not all(ids) or len(set(ids)) != len(ids):
        raise ValueError(f"ids must be distinct, non-empty request ids separated by commas, got {pkt.meta['ids']!r}")
    return ids


def split_batch(pkt, names):
    """``(t, *arrays)`` of a packet of K >= 1 references (:func:`pack_batch`): ``t`` (N,) and each named group
    (K, N, d); ValueError if the rows do not split into K references of one time grid."""
    k = len(batch_ids(pkt))
    rows = pkt.data.shape[0]
    if rows % k:
        raise ValueError(f"a batch of {k} references (ids) needs a multiple of {k} rows, got {rows}")
    n = rows // k
    t = pkt.group("t").reshape(k, n)
    if not np.array_equal(t, np.broadcast_to(t[0], t.shape)):
        raise ValueError(f"the {k} references of a batch must share one time grid")
    return (t[0].copy(), *(pkt.group(name).reshape(k, n, -1) for name in names))


def unpack(dim0_label, dim0_size, dim1_label, dim1_size, data):
    """Inverse of :func:`pack`; raises ValueError naming what is malformed."""
    head, cols = _words(dim0_label), _words(dim1_label)
    for key, words in (("kind", head), ("id", head), ("columns", cols)):
        if key not in words:
            raise ValueError(f"layout label lacks {key}=...: {dim0_label!r} / {dim1_label!r}")
    data = np.asarray(data, dtype=float)
    n, c = int(dim0_size), int(dim1_size)
    if data.size != n * c:
        raise ValueError(f"data has {data.size} values but the layout says {n} x {c}")
    columns = [x for x in cols["columns"].split(",") if x]
    joints = [x for x in cols.get("joints", "").split(",") if x]
    meta = {k: _dec(v) for k, v in head.items() if k not in ("kind", "id")}
    pkt = Packet(head["kind"], head["id"], columns, joints, data.reshape(n, c), meta)
    if sum(pkt.widths) != c:
        raise ValueError(f"columns {columns} with {len(joints)} joints make {sum(pkt.widths)} values per row, "
                         f"the layout says {c}")
    return pkt


def _words(label):
    out = {}
    for word in label.split():
        key, sep, value = word.partition("=")
        if sep:
            out[key] = value
    return out


def _enc(value):
    return quote(str(value), safe=",:/._-")


def _dec(value):
    return unquote(value)


# ------------------------------------------------------------------------------------- serialized messages
# rclpy turns a message's double sequence into C one element at a time (16 ms for a 3.8 MB rollout result,
# on each publish).  The bulk topics therefore publish and take std_msgs/Float64MultiArray already serialized:
# the same bytes rclpy would produce (little-endian CDR, as every ROS 2 Jazzy middleware uses), so the topics
# stay plain Float64MultiArray for `ros2 topic echo` and any other node, but built and read with one copy.
CDR_LE = b"\x00\x01\x00\x00"          # encapsulation header: CDR, little endian
DOUBLE_ALIGN = 8                       # doubles are 8-aligned from the start of the body


def encode(packet_dict):
    """The serialized ``std_msgs/Float64MultiArray`` (CDR bytes) of :func:`pack`'s output."""
    head = bytearray()

    def u32(value):
        head.extend(b"\0" * (-len(head) % 4))
        head.extend(struct.pack("<I", value))

    dims = (packet_dict["dim0"], packet_dict["dim1"])
    u32(len(dims))
    for label, size, stride in dims:
        text = str(label).encode() + b"\0"
        u32(len(text))
        head.extend(text)
        u32(int(size))
        u32(int(stride))
    u32(0)                                                   # data_offset
    data = np.ascontiguousarray(packet_dict["data"], dtype="<f8").reshape(-1)
    u32(data.size)
    head.extend(b"\0" * (-len(head) % DOUBLE_ALIGN))
    return b"".join((CDR_LE, head, memoryview(data).cast("B")))


def decode(raw):
    """:class:`Packet` from a serialized ``std_msgs/Float64MultiArray`` (what a ``raw=True`` subscription gets);
    the data are a read-only view of ``raw``.  Raises ValueError naming what is malformed."""
    buf = memoryview(raw)
    if bytes(buf[:2]) != CDR_LE[:2]:
        raise ValueError(f"not a little-endian CDR message (header {bytes(buf[:4])!r})")
    body = buf[4:]
    pos = 0

    def u32():
        nonlocal pos
        pos += -pos % 4
        value, = struct.unpack_from("<I", body, pos)
        pos += 4
        return value

    try:
        dims = []
        for _ in range(u32()):
            length = u32()
            label = bytes(body[pos:pos + length - 1]).decode()
            pos += length
            dims.append((label, u32(), u32()))
        u32()                                                # data_offset
        count = u32()
        pos += -pos % DOUBLE_ALIGN
        data = np.frombuffer(raw, dtype="<f8", count=count, offset=4 + pos)
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"malformed Float64MultiArray: {exc}") from exc
    if len(dims) != 2:
        raise ValueError(f"expected a 2-dimensional layout, got {len(dims)} dimensions")
    (l0, s0, _), (l1, s1, _) = dims
    return unpack(l0, s0, l1, s1, data)


# --------------------------------------------------------------------------------------------- ROS adapters
def to_msg(packet_dict):
    """A ``std_msgs/Float64MultiArray`` from :func:`pack`'s output (imports std_msgs lazily)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=int(s), stride=int(st))
                      for label, s, st in (packet_dict["dim0"], packet_dict["dim1"])]
    # rclpy copies a numpy array into the field element by element (19 ms for a 20 s, 500 Hz result); an
    # array.array filled from the buffer is a memcpy (0.4 ms) and the setter takes it as it is.
    data = array.array("d")
    data.frombytes(memoryview(np.ascontiguousarray(packet_dict["data"], dtype=np.float64)).cast("B"))
    msg.data = data
    return msg


def from_msg(msg):
    """:class:`Packet` from a received ``Float64MultiArray``."""
    if len(msg.layout.dim) != 2:
        raise ValueError(f"expected a 2-dimensional layout, got {len(msg.layout.dim)} dimensions")
    d0, d1 = msg.layout.dim
    return unpack(d0.label, d0.size, d1.label, d1.size, np.asarray(msg.data))
