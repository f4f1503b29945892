"""Reading bags: rosbag2 folders (MCAP or sqlite3, ours or any recorder's) and bare or unfinished MCAP files.

A folder with ``metadata.yaml`` is read with rosbags' ``AnyReader``.  A folder without it (the writer was
killed before closing) or a bare ``.mcap`` file is read record by record with ``mcap``'s stream reader, up to
the last complete chunk, and decoded with ``mcap_ros2``; :attr:`Bag.warnings` then says how much was read.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from .types import typestore


class Bag:
    """Read-only access to one bag.

    Parameters
    ----------
    path : path-like
        A rosbag2 folder or an ``.mcap`` file.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.warnings = []
        if self.path.is_dir() and (self.path / "metadata.yaml").is_file():
            self._mode = "rosbag2"
            self._files = None
        elif self.path.is_dir() and sorted(self.path.glob("*.mcap")):
            self._mode = "stream"
            self._files = sorted(self.path.glob("*.mcap"))
            self.warnings.append(f"{self.path} has no metadata.yaml (the writer did not close it); reading its "
                                 f"MCAP data up to the last complete chunk")
        elif self.path.is_file() and self.path.suffix == ".mcap":
            self._mode = "stream"
            self._files = [self.path]
        else:
            raise ValueError(f"{str(self.path)!r} is not a bag: expected a rosbag2 folder (metadata.yaml with "
                             f".mcap or .db3 files) or an .mcap file")
        self._index()

    # ----------------------------------------------------------------------------------------------------------
    def _index(self):
        counts, types = Counter(), {}
        start, end = None, None
        if self._mode == "rosbag2":
            from rosbags.highlevel import AnyReader
            try:
                with AnyReader([self.path], default_typestore=typestore()) as reader:
                    for c in reader.connections:
                        counts[c.topic] += c.msgcount
                        types[c.topic] = c.msgtype
                    start, end = reader.start_time, reader.end_time
            except Exception as exc:          # rosbags raises several unrelated types for a damaged bag
                raise ValueError(f"{self.path} is not a readable rosbag2 bag: {exc}") from exc
        else:
            for topic, msgtype, stamp, _ in self._stream(decode=False):
                counts[topic] += 1
                types[topic] = msgtype
                start = stamp if start is None else min(start, stamp)
                end = stamp if end is None else max(end, stamp)
        self.counts, self.types = dict(counts), types
        self.start_ns, self.end_ns = start, end

    @property
    def topics(self):
        return sorted(self.types)

    @property
    def duration(self):
        if self.start_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    def messages(self, topics=None, start=None, stop=None):
        """Iterate ``(topic, msgtype, stamp_ns, message)`` in time order for the given topics (default: all).

        ``start`` / ``stop`` (ns, stop exclusive) limit the log times; a closed bag then reads only the chunks
        that overlap the window (through the MCAP index).
        """
        if topics is not None:
            unknown = sorted(set(topics) - set(self.types))
            if unknown:
                raise ValueError(f"topic(s) {', '.join(unknown)} not in {self.path}; it has: "
                                 f"{', '.join(self.topics) or 'no topics'}")
        if self._mode == "stream":
            for item in self._stream(decode=True, topics=topics):
                if (start is None or item[2] >= start) and (stop is None or item[2] < stop):
                    yield item
            return
        from rosbags.highlevel import AnyReader
        with AnyReader([self.path], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            for c, stamp, raw in reader.messages(connections=conns, start=start, stop=stop):
                yield c.topic, c.msgtype, stamp, reader.deserialize(raw, c.msgtype)

    def _stream(self, decode, topics=None):
        from mcap.exceptions import McapError
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        for file in self._files:
            schemas, channels, decoders = {}, {}, {}
            size, n = file.stat().st_size, 0
            with open(file, "rb") as fh:
                try:
                    for rec in StreamReader(fh).records:
                        if isinstance(rec, Schema):
                            schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            channels[rec.id] = rec
                        elif isinstance(rec, Message):
                            channel = channels[rec.channel_id]
                            schema = schemas[channel.schema_id]
                            if topics is not None and channel.topic not in topics:
                                continue
                            n += 1
                            msg = None
                            if decode:
                                if schema.id not in decoders:
                                    decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                                msg = decoders[schema.id](rec.data)
                            yield channel.topic, schema.name, rec.log_time, msg
                except (McapError, EOFError, KeyError, ValueError) as exc:
                    if not decode:          # warn once, during indexing
                        self.warnings.append(f"{file.name} is truncated or damaged ({type(exc).__name__}): read "
                                             f"{n} messages from the first {fh.tell()} of {size} bytes")


def joint_states(bag, topic=None, joints=None, absolute=False):
    """Positions, velocities and efforts of a JointState topic as arrays, in the order of ``joints``.

    Returns ``(t, names, q, qd, effort)`` with ``t`` in seconds from the first message (message header stamps,
    or log times when a header stamp is zero); with ``absolute`` the stamps themselves, as int nanoseconds.  ``qd`` / ``effort`` are None when the messages carry none.  Messages lacking one of
    the requested joints are skipped and counted in ``bag.warnings``.
    """
    import numpy as np

    from .types import JOINT_STATE, stamp_ns

    if topic is None:
        candidates = [t for t, m in bag.types.items() if m == JOINT_STATE]
        if not candidates:
            raise ValueError(f"{bag.path} has no sensor_msgs/msg/JointState topic; it has: "
                             f"{', '.join(bag.topics) or 'no topics'}")
        topic = "/joint_states" if "/joint_states" in candidates else sorted(candidates)[0]
    elif bag.types.get(topic) != JOINT_STATE:
        raise ValueError(f"topic {topic!r} of {bag.path} is not sensor_msgs/msg/JointState "
                         f"(it is {bag.types.get(topic, 'absent')})")
    stamps, q, qd, eff, skipped = [], [], [], [], 0
    for _, _, log_ns, msg in bag.messages([topic]):
        names = list(msg.name)
        if joints is None:
            joints = names
        try:
            idx = [names.index(j) for j in joints]
        except ValueError:
            skipped += 1
            continue
        pos = np.asarray(msg.position, dtype=float)
        if pos.size != len(names):
            skipped += 1
            continue
        header_ns = stamp_ns(msg.header.stamp)
        stamps.append(header_ns if header_ns else log_ns)
        q.append(pos[idx])
        vel = np.asarray(msg.velocity, dtype=float)
        qd.append(vel[idx] if vel.size == len(names) else None)
        e = np.asarray(msg.effort, dtype=float)
        eff.append(e[idx] if e.size == len(names) else None)
    if skipped:
        bag.warnings.append(f"{skipped} message(s) on {topic} lacked joints {joints} or had mismatched arrays "
                            f"and were skipped")
    if not q:
        raise ValueError(f"topic {topic} of {bag.path} holds no usable joint states")
    stamps = np.asarray(stamps, dtype=np.int64)
    t = stamps if absolute else (stamps - stamps[0]) * 1e-9
    stack = (lambda rows: np.array(rows) if all(r is not None for r in rows) else None)
    return t, list(joints), np.array(q), stack(qd), stack(eff)
