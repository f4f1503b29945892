"""Writing rosbag2-format MCAP bags with rosbags, with bounded loss if the process dies.

rosbags' MCAP writer buffers messages into a chunk and writes the chunk when it exceeds 1 MiB (about 4 s of
1 kHz joint states); ``metadata.yaml`` and the MCAP summary are written only on close.  :class:`BagWriter`
also closes the pending chunk and flushes the file every ``flush_period`` seconds and on :meth:`flush`, so a
killed recorder loses at most that much data; :mod:`dmp_learning.bags.reader` reads such an unfinished bag
back up to its last complete chunk.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from .types import typestore

FLUSH_PERIOD = 0.5


class BagWriter:
    """A rosbag2 (version 9) MCAP bag being written.

    Parameters
    ----------
    path : path-like
        Bag folder to create; it must not exist (a recording is never overwritten).
    flush_period : float
        Longest time (s) between chunk flushes, the most data a crash can lose.
    """

    def __init__(self, path, flush_period=FLUSH_PERIOD):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise ValueError(f"bag path {str(self.path)!r} already exists: choose a new folder, nothing was "
                             f"overwritten")
        if not self.path.parent.is_dir():
            raise ValueError(f"bag path {str(self.path)!r}: parent folder does not exist")
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self.flush_period = float(flush_period)
        self._last_flush = time.monotonic()
        self.counts = {}
        self.closed = False

    def connection(self, topic, msgtype):
        key = (topic, msgtype)
        if key not in self._connections:
            if any(t == topic for t, _ in self._connections):
                raise ValueError(f"topic {topic!r} is already recorded with another type")
            self._connections[key] = self._writer.add_connection(topic, msgtype, typestore=typestore())
            self.counts[topic] = 0
        return self._connections[key]

    def write(self, topic, msgtype, msg, stamp_ns, periodic=True):
        """Serialise ``msg`` (a typestore message, see :func:`dmp_learning.bags.types.make`) and write it."""
        self.write_raw(topic, msgtype, typestore().serialize_cdr(msg, msgtype), stamp_ns, periodic)

    def write_raw(self, topic, msgtype, data, stamp_ns, periodic=True):
        """Write already CDR-serialised bytes (e.g. from an rclpy subscription created with ``raw=True``).

        ``periodic``: flush (with ``fsync``) if ``flush_period`` has passed since the last flush; a caller that
        flushes right after the write itself, as :func:`dmp_learning.bags.records.write_rollouts` does without
        ``fsync``, passes False and so never waits for the disk on a write."""
        self._writer.write(self.connection(topic, msgtype), int(stamp_ns), data)
        self.counts[topic] += 1
        if periodic and time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self, sync=True):
        """Close the pending chunk and hand it to the operating system, which keeps it if this process dies;
        with ``sync`` (the default) also wait until it is on the disk (``fsync``), which keeps it through a
        power loss too and costs a few ms."""
        storage = self._writer.storage
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        if sync:
            os.fsync(storage.bio.fileno())
        self._last_flush = time.monotonic()

    def close(self):
        if not self.closed:
            self._writer.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
