"""Reading bags: rosbag2 folders (MCAP or sqlite3, ours or any recorder's), single ``.db3`` or ``.mcap`` storage
files, and unfinished MCAP files.

A folder with ``metadata.yaml``, or a single ``.db3`` file (as ``ros2 bag`` opens one), is read with rosbags'
rosbag2 ``Reader``.  A folder without it (the writer was
killed before closing), a bare ``.mcap`` file, or a folder whose ``metadata.yaml`` exists but whose MCAP file
rosbags cannot open (cut short by a copy that stopped or a full disk) is read record by record with ``mcap``'s
stream reader, up to the last complete chunk, and decoded with ``mcap_ros2``.  Either way a topic whose
schema cannot be parsed (Jazzy's ``ros2 bag record --all-services`` stores the raw ``.srv`` text as the schema
of its ``.../srv/..._Event`` topics) is left out while the other topics stay readable.  :attr:`Bag.warnings`
says how much was read and which topics were skipped.  Only CDR-serialised messages (what ROS 2 records) are
read: a bag with a topic in any other serialisation format is refused with a ValueError naming the format, whatever
its storage.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from .types import earlier_fielddefs, typestore


class NotCdr(ValueError):
    """A bag holds messages in a serialisation format other than CDR; ``str()`` names it."""


class Bag:
    """Read-only access to one bag.

    Parameters
    ----------
    path : path-like
        A rosbag2 folder, or a single ``.db3`` or ``.mcap`` file.

    Attributes
    ----------
    warnings : list of str
        What could not be read: how much of a truncated file was, which topics were skipped and why.
    skipped : dict
        Topic -> why it was left out (its schema cannot be parsed, or there is no decoder for it).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.warnings = []
        self.skipped = {}
        self._store, self._usable = None, set()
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
        elif self.path.is_file() and self.path.suffix == ".db3":
            self._mode = "rosbag2"                # rosbags' Reader opens a single sqlite3 storage file
            self._files = None
        else:
            raise ValueError(f"{str(self.path)!r} is not a bag: expected a rosbag2 folder (metadata.yaml with "
                             f".mcap or .db3 files), an .mcap file or a .db3 file")
        self._index()

    # ----------------------------------------------------------------------------------------------------------
    def _index(self):
        if self._mode == "rosbag2":
            if self.path.is_dir():
                self._require_cdr(self._metadata_formats())
            try:
                self._index_rosbag2()
                return
            except NotCdr:
                raise
            except Exception as exc:          # rosbags raises several unrelated types for a damaged bag
                files, listed = self._metadata_files()
                if not files:
                    raise ValueError(f"{self.path} is not a readable rosbag2 bag: {exc}") from exc
                # an MCAP file cut short (a copy that stopped, a full disk) has no summary and no end magic:
                # read it like an unfinished bag, record by record up to its last complete chunk
                self._mode, self._files = "stream", files
                self.warnings.append(f"{self.path}: rosbags cannot open it ({exc}); reading its MCAP data up "
                                     f"to the last complete chunk")
                self._index_stream()
                if listed is not None:
                    self.warnings.append(f"{self.path}: read {sum(self.counts.values())} of the {listed} "
                                         f"messages its metadata.yaml lists")
        else:
            self._index_stream()

    def _index_rosbag2(self):
        from rosbags.rosbag2 import Reader

        counts, types = Counter(), {}
        with Reader(self.path) as reader:
            self._require_cdr({c.topic: getattr(c.ext, "serialization_format", "cdr") for c in reader.connections})
            for c in self._readable(reader.connections):
                counts[c.topic] += c.msgcount
                types[c.topic] = c.msgtype
            start, end = reader.start_time, reader.end_time
        self.counts, self.types = dict(counts), types
        self.start_ns, self.end_ns = start, end

    def _index_stream(self):
        counts, types = Counter(), {}
        start, end = None, None
        for topic, msgtype, stamp, _ in self._stream(decode=False):
            counts[topic] += 1
            types[topic] = msgtype
            start = stamp if start is None else min(start, stamp)
            end = stamp if end is None else max(end, stamp)
        self.counts, self.types = dict(counts), types
        self.start_ns, self.end_ns = start, end

    def _require_cdr(self, formats):
        """Raise :class:`NotCdr` if a topic of ``formats`` (topic -> serialisation format) is not CDR."""
        other = sorted((topic, fmt) for topic, fmt in formats.items() if fmt != "cdr")
        if other:
            topic, fmt = other[0]
            more = f" (and {len(other) - 1} more topic(s))" if len(other) > 1 else ""
            raise NotCdr(f"{self.path}: serialization format {fmt!r} of topic {topic}{more}; expected 'cdr' (what "
                         f"ROS 2 records), the only one this reader decodes")

    def _metadata_formats(self):
        """Topic -> serialisation format as a rosbag2 folder's metadata.yaml lists them ({} when unreadable)."""
        import yaml

        try:
            info = yaml.safe_load((self.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            return {str(t["topic_metadata"]["name"]): str(t["topic_metadata"]["serialization_format"])
                    for t in info["topics_with_message_count"]}
        except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
            return {}

    def _metadata_files(self):
        """The ``.mcap`` files of a rosbag2 folder (as its metadata.yaml lists them, else all of them) and the
        message count it lists (None when unreadable)."""
        import yaml

        try:
            info = yaml.safe_load((self.path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
            files, listed = [self.path / f for f in info["relative_file_paths"]], int(info["message_count"])
        except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
            files, listed = sorted(self.path.glob("*.mcap")), None
        return [f for f in files if f.suffix == ".mcap" and f.is_file()], listed

    def _skip(self, topic, msgtype, why):
        if topic not in self.skipped:
            self.skipped[topic] = why
            self.warnings.append(f"skipped topic {topic} ({msgtype}): {why}; the other topics are read")

    def _readable(self, connections):
        """The connections whose types can be built from the bag's definitions (or, for a bag without any,
        from the Jazzy and dmp_learning types); the others' topics are skipped.  Sets the typestore used to
        deserialise them."""
        from rosbags.typesys import Stores, get_typestore

        default = typestore()
        typs, usable, need_default = {}, [], False
        for c in connections:
            try:
                parsed = _parse_definition(c.msgdef, c.msgtype)
                if c.msgtype not in parsed and c.msgtype not in default.fielddefs:
                    raise ValueError("the bag holds no definition of it")
            except Exception as exc:          # rosbags' parsers raise several types for text they cannot read
                self._skip(c.topic, c.msgtype, f"its schema cannot be parsed by rosbags ({_first_line(exc)})")
                continue
            earlier = None
            if (c.msgtype not in parsed and c.digest.startswith("RIHS01_")
                    and default.hash_rihs01(c.msgtype) != c.digest):
                # no definition in the bag, and ours has changed since: the earlier one it was written with
                earlier = earlier_fielddefs(c.msgtype, c.digest)
                if earlier is not None:
                    parsed = {**parsed, c.msgtype: earlier}
            need_default |= c.msgtype not in parsed or earlier is not None
            typs.update(parsed)
            usable.append(c)
        if need_default:
            for name, fielddef in default.fielddefs.items():
                typs.setdefault(name, fielddef)
        store = get_typestore(Stores.EMPTY)
        store.register(typs)
        readable = []
        for c in usable:
            if c.digest.startswith("RIHS01_") and store.hash_rihs01(c.msgtype) != c.digest:
                self._skip(c.topic, c.msgtype, f"its definition hashes to {store.hash_rihs01(c.msgtype)}, not "
                                               f"to the recorded {c.digest}")
                continue
            readable.append(c)
        self._store, self._usable = store, {(c.topic, c.msgtype) for c in readable}
        return readable

    @property
    def topics(self):
        return sorted(self.types)

    @property
    def duration(self):
        if self.start_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    def messages(self, topics=None, start=None, stop=None):
        """Iterate ``(topic, msgtype, stamp_ns, message)`` in time order for the given topics (default: all
        readable ones).

        ``start`` / ``stop`` (ns, stop exclusive) limit the log times; a closed bag then reads only the chunks
        that overlap the window (through the MCAP index).
        """
        if topics is not None:
            unknown = sorted(set(topics) - set(self.types))
            if unknown:
                why = "".join(f"; {t} was skipped: {self.skipped[t]}" for t in unknown if t in self.skipped)
                raise ValueError(f"topic(s) {', '.join(unknown)} not in {self.path}; it has: "
                                 f"{', '.join(self.topics) or 'no topics'}{why}")
        if self._mode == "stream":
            for item in self._stream(decode=True, topics=topics):
                if (start is None or item[2] >= start) and (stop is None or item[2] < stop):
                    yield item
            return
        from rosbags.rosbag2 import Reader
        with Reader(self.path) as reader:
            conns = [c for c in reader.connections
                     if (c.topic, c.msgtype) in self._usable and (topics is None or c.topic in topics)]
            if not conns:                     # rosbags reads every connection when given none
                return
            for c, stamp, raw in reader.messages(connections=conns, start=start, stop=stop):
                yield c.topic, c.msgtype, stamp, self._store.deserialize_cdr(raw, c.msgtype)

    def _decoder(self, factory, channel, schema):
        """mcap_ros2's decoder for a channel, or None (and the topic skipped) when there is none."""
        if schema is None:
            self._skip(channel.topic, "no schema", "it has no schema to decode it with")
            return None
        try:
            decoder = factory.decoder_for(channel.message_encoding, schema)
        except Exception as exc:              # mcap_ros2 raises its own types for a schema it cannot parse
            self._skip(channel.topic, schema.name, f"its schema cannot be parsed by mcap_ros2 "
                                                   f"({type(exc).__name__}: {_first_line(exc)})")
            return None
        if decoder is None:
            self._skip(channel.topic, schema.name, f"no decoder for message encoding {channel.message_encoding!r}")
        return decoder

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
                            self._require_cdr({rec.topic: rec.message_encoding})
                            channels[rec.id] = rec
                        elif isinstance(rec, Message):
                            channel = channels[rec.channel_id]
                            if topics is not None and channel.topic not in topics:
                                continue
                            schema = schemas.get(channel.schema_id)
                            if channel.id not in decoders:
                                decoders[channel.id] = self._decoder(factory, channel, schema)
                            if decoders[channel.id] is None:
                                continue
                            n += 1
                            msg = decoders[channel.id](rec.data) if decode else None
                            yield channel.topic, schema.name, rec.log_time, msg
                except NotCdr:
                    raise
                except (McapError, EOFError, KeyError, ValueError) as exc:
                    if not decode:          # warn once, during indexing
                        self.warnings.append(f"{file.name} is truncated or damaged ({type(exc).__name__}): read "
                                             f"{n} messages from the first {fh.tell()} of {size} bytes")


def _first_line(exc):
    lines = [line for line in str(exc).splitlines() if line.strip()]
    return lines[0].rstrip(":") if lines else type(exc).__name__


def _parse_definition(msgdef, msgtype):
    """Types defined by one connection's message definition (``ros2msg`` or ``ros2idl``); {} when it has none.

    Raises whatever rosbags raises for a definition it cannot parse."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if not (msgdef.data or "").strip():    # an empty schema is no definition (not an empty message)
        return {}
    if msgdef.format == MessageDefinitionFormat.MSG:
        return get_types_from_msg(msgdef.data, msgtype)
    if msgdef.format != MessageDefinitionFormat.IDL:
        return {}
    separator = "=" * 80 + "\n"
    if not msgdef.data.startswith(separator + "IDL: "):
        return get_types_from_idl(msgdef.data)
    typs = {}
    for section in msgdef.data.split(separator)[1:]:      # "IDL: <type>\n<idl text>" per type
        header, _, idl = section.partition("\n")
        if not header.startswith("IDL: "):
            raise ValueError(f"expected an 'IDL: <type>' header, got {header!r}")
        typs.update(get_types_from_idl(idl))
    return typs


# A JointState topic is refused when fewer than this share of its samples (those carrying the requested joints)
# have finite values.  Linear resampling bridges a dropped sample (one NaN among 4,000 at 500 Hz is a 4 ms gap),
# but when most samples are NaN the sensor was failing, and a fit would rest on interpolation, not on data.
MIN_FINITE_SHARE = 0.5


def joint_states(bag, topic=None, joints=None, absolute=False):
    """Positions, velocities and efforts of a JointState topic as arrays, in the order of ``joints``.

    Returns ``(t, names, q, qd, effort)`` with ``t`` in seconds from the first message (message header stamps,
    or log times when a header stamp is zero); with ``absolute`` the stamps themselves, as int nanoseconds.
    ``qd`` / ``effort`` are None when the messages carry none.  Messages lacking one of the requested joints
    are skipped and counted in ``bag.warnings``.  Samples holding NaN or infinite positions or velocities for a
    requested joint are dropped as the recorder drops them (:func:`dmp_learning.core.validation.nonfinite`) and
    counted in ``bag.warnings``; a topic where they are more than ``1 - MIN_FINITE_SHARE`` of the samples is
    refused (ValueError).
    """
    import numpy as np

    from ..core.validation import nonfinite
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
    stamps, q, qd, eff, skipped, dropped = [], [], [], [], 0, Counter()
    first_names = None
    for _, _, log_ns, msg in bag.messages([topic]):
        names = list(msg.name)
        first_names = names if first_names is None else first_names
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
        vel = np.asarray(msg.velocity, dtype=float)
        vel = vel[idx] if vel.size == len(names) else None
        bad = nonfinite(joints, pos[idx], vel)
        if bad:
            dropped.update(bad)
            dropped[None] += 1
            continue
        header_ns = stamp_ns(msg.header.stamp)
        stamps.append(header_ns if header_ns else log_ns)
        q.append(pos[idx])
        qd.append(vel)
        e = np.asarray(msg.effort, dtype=float)
        eff.append(e[idx] if e.size == len(names) else None)
    if skipped:
        bag.warnings.append(f"{skipped} message(s) on {topic} lacked joints {joints} or had mismatched arrays "
                            f"and were skipped")
    n_bad = dropped.pop(None, 0)
    if n_bad:
        where = ", ".join(f"{label}: {n}" for label, n in sorted(dropped.items()))
        total = n_bad + len(q)
        if len(q) < MIN_FINITE_SHARE * total:
            raise ValueError(f"position/velocity of {topic} in {bag.path}: {n_bad} of {total} samples hold NaN or "
                             f"infinite values ({where}); expected finite values in at least "
                             f"{MIN_FINITE_SHARE:.0%} of the samples")
        bag.warnings.append(f"{n_bad} of {total} message(s) on {topic} held NaN or infinite values ({where}) and "
                            f"were dropped, as the recorder drops them")
    if not q:
        why = (f": all {skipped} message(s) lacked joints {joints} or had mismatched arrays (the first message names "
               f"{first_names})" if skipped else "")
        raise ValueError(f"topic {topic} of {bag.path} holds no usable joint states{why}")
    stamps = np.asarray(stamps, dtype=np.int64)
    t = stamps if absolute else (stamps - stamps[0]) * 1e-9
    stack = (lambda rows: np.array(rows) if all(r is not None for r in rows) else None)
    return t, list(joints), np.array(q), stack(qd), stack(eff)
