"""When a demonstration recording starts and stops, and which joint-state samples it accepts (ROS-free).

Start modes
    ``service``: start and stop on request.  ``motion``: start when any joint of interest moves faster than
    ``motion_threshold`` (rad/s; the message's velocity, or the finite difference of positions when it carries
    none), stop once every joint has been slower than that for ``still_time`` seconds.  ``immediate``: start
    with the first valid sample.  In every mode ``duration > 0`` stops the recording that long after it began.

Accepted samples
    A sample is rejected (and not recorded) when it lacks a joint of interest, has position/velocity arrays
    that do not match its names, holds NaN or infinite values for a joint of interest, or is not later than the
    previous accepted sample.  Each rejection has a reason the node logs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.validation import nonfinite

MODES = ("service", "motion", "immediate")


@dataclass
class Decision:
    record: bool
    reason: str = ""          # why a sample was rejected
    event: str = ""           # "started" or "stopped" when the state changed on this sample


@dataclass
class RecordingGate:
    mode: str = "service"
    joints: list = None                  # joints of interest; None: those of the first sample
    motion_threshold: float = 0.05
    still_time: float = 1.0
    duration: float = 0.0
    state: str = "waiting"               # waiting -> recording -> stopped
    accepted: int = 0
    rejected: dict = field(default_factory=dict)
    _last_ns: int = None
    _last_q: np.ndarray = None
    _start_ns: int = None
    _still_since: int = None

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"start_mode must be one of {', '.join(MODES)}, got {self.mode!r}")

    def start(self):
        if self.state == "waiting":
            self.state = "recording"
            return True
        return False

    def stop(self):
        if self.state != "stopped":
            self.state = "stopped"
            return True
        return False

    def _reject(self, reason):
        self.rejected[reason.split(":")[0]] = self.rejected.get(reason.split(":")[0], 0) + 1
        return Decision(False, reason)

    def offer(self, stamp_ns, names, position, velocity=()):
        """Decide about one joint-state sample; returns a :class:`Decision`."""
        if self.state == "stopped":
            return Decision(False, "")
        names = list(names)
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        if position.size != len(names) or velocity.size not in (0, len(names)):
            return self._reject(f"mismatched arrays: {len(names)} names, {position.size} positions, "
                                f"{velocity.size} velocities")
        if self.joints is None:
            self.joints = names
        try:
            idx = [names.index(j) for j in self.joints]
        except ValueError:
            missing = [j for j in self.joints if j not in names]
            return self._reject(f"missing joints: {', '.join(missing)}")
        q = position[idx]
        qd = velocity[idx] if velocity.size else None
        bad = nonfinite(self.joints, q, qd)
        if bad:
            return self._reject(f"NaN or infinite values: {', '.join(bad)}")
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            return self._reject(f"non-monotonic stamp: {stamp_ns} ns does not follow {self._last_ns} ns")
        speed = (np.max(np.abs(qd)) if qd is not None else
                 (np.max(np.abs(q - self._last_q)) / ((stamp_ns - self._last_ns) * 1e-9)
                  if self._last_q is not None else 0.0))
        self._last_ns, self._last_q = stamp_ns, q
        event = ""
        if self.state == "waiting":
            if self.mode == "immediate" or (self.mode == "motion" and speed > self.motion_threshold):
                self.state, event = "recording", "started"
            else:
                return Decision(False, "")
        if self._start_ns is None:
            self._start_ns = stamp_ns
        if self.mode == "motion":
            if speed > self.motion_threshold:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = stamp_ns
            elif (stamp_ns - self._still_since) * 1e-9 >= self.still_time:
                self.state = "stopped"
                self.accepted += 1
                return Decision(True, "", "stopped")
        if self.duration > 0 and (stamp_ns - self._start_ns) * 1e-9 >= self.duration:
            self.state = "stopped"
            self.accepted += 1
            return Decision(True, "", "stopped")
        self.accepted += 1
        return Decision(True, "", event)
