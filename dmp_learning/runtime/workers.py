"""What a learner knows of its workers (generators): who announced itself, who is ready, paused or gone (ROS-free).

Every worker announces itself periodically (a ``worker`` packet of :mod:`~dmp_learning.runtime.wire`: its id, its
node name, the joints it drives, whether its robot is ready and why it is paused, if it is).  A worker counts as up
while its last announcement is less than ``timeout`` seconds old and the learner's requests and the workers'
results can reach each other.  A worker that drives other joints than the model's is never used (said once).

With workers listed by name, the first update waits until every one of them is ready, at most
``no_worker_timeout`` seconds, so that all of them share the run.  Without any worker up for
``no_worker_timeout`` seconds the run stops; a warning comes first, after a grace period that DDS discovery may
take.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.validation import joint_difference
from . import wire

DISCOVERY_GRACE = 5.0  # s DDS discovery may take before "no worker" is worth a warning


def node_name(name):
    """A worker's node name as its announcements give it: one leading ``/``, no trailing one."""
    return name.rstrip("/") if name.startswith("/") else "/" + name.rstrip("/")


@dataclass
class Heard:
    """A worker's last announcement: when, its node name, whether its robot is ready, and why it is paused."""
    time: float
    name: str
    ready: bool
    paused: str = ""


class Workers:
    """The workers heard of, for a model driving ``joint_names``; ``listed``: node names to use (``auto``: any)."""

    def __init__(self, joint_names, listed=("auto",), timeout=3.0, no_worker_timeout=60.0, log=None, started=0.0):
        self.joint_names = list(joint_names)
        self.listed = {node_name(w) for w in listed if w != "auto"}
        self.timeout = float(timeout)                   # s of silence after which a worker counts as gone
        self.no_worker_timeout = float(no_worker_timeout)
        self.log = log
        self.started = started
        self.heard = {}                                   # worker id -> Heard
        self.refused = set()                              # ids of workers that drive other joints
        self.paused = {}                                  # worker id -> why it is paused
        self.ready_names = set()
        self.none_since, self.warned = started, False     # since when no worker is up; the warning said
        self.listed_wait_over = False

    def name(self, worker):
        """The node name of worker id ``worker`` (the id itself if it never announced itself)."""
        heard = self.heard.get(worker)
        return worker if heard is None else heard.name

    # ------------------------------------------------------------------------------------ announcements
    def announce(self, raw, now):
        """Take one announcement (a serialized ``rollout/workers`` message) heard at ``now``."""
        try:
            pkt = wire.decode(raw)
        except ValueError:
            return
        if pkt.kind != "worker":
            return
        name = pkt.meta.get("name", "")
        if self.listed and name not in self.listed:
            return
        differ = joint_difference(self.joint_names, pkt.joints)
        if differ:
            if pkt.id not in self.refused:
                self.refused.add(pkt.id)
                self.log.error(f"worker {name} ({pkt.id}) drives joints {pkt.joints}, not the model's "
                               f"{self.joint_names} ({differ}): not used")
            return
        self.heard[pkt.id] = Heard(now, name, pkt.meta.get("ready") == "1", pkt.meta.get("paused", ""))

    def pause(self, worker, why):
        """``worker`` paused (it gave a rollout back): not used until it announces itself ready again."""
        heard = self.heard.get(worker)
        if heard is not None:
            self.heard[worker] = Heard(heard.time, heard.name, False, heard.paused or why)

    def forget(self, worker):
        """``worker`` lost its robot: not used until it announces itself again."""
        self.heard.pop(worker, None)

    # ---------------------------------------------------------------------------------------- discovery
    def up(self, now, reachable):
        """``(ready, paused)``: ids of the workers up at ``now`` whose robot is ready, and of those paused.
        ``reachable``: whether requests and results can travel at all (a subscriber and a publisher matched)."""
        recent = {wid: h for wid, h in self.heard.items() if reachable and now - h.time < self.timeout}
        ready = {wid for wid, h in recent.items() if h.ready and not h.paused}
        paused = {wid: h.paused for wid, h in recent.items() if h.paused}
        for wid, why in paused.items():
            if self.paused.get(wid) != why:
                self.log.warning(f"worker {recent[wid].name} paused: {why}; it gets no rollout until it resumes")
        for wid in set(self.paused) - set(paused):
            if wid in ready:
                self.log.info(f"worker {self.heard[wid].name} resumed")
        self.paused = paused
        self.ready_names = {self.heard[w].name for w in ready}
        return ready, set(paused)

    def gone_too_long(self, now, any_up):
        """After a discovery at ``now`` (``any_up``: some worker is up): True when none has been up for
        ``no_worker_timeout`` s; warns once before, after the discovery grace period."""
        if any_up:
            self.none_since, self.warned = None, False
            return False
        if self.none_since is None:
            self.none_since = now
        if not self.warned and now - self.none_since > min(DISCOVERY_GRACE, self.no_worker_timeout / 2):
            what = "no worker is ready" if self.heard else "no generator has announced itself"
            self.log.warning(f"{what}; waiting up to {self.no_worker_timeout:.0f} s (start it, or check "
                             f"ROS_DOMAIN_ID)")
            self.warned = True
        return now - self.none_since > self.no_worker_timeout

    def waiting_for_listed(self, now):
        """Before the first update, with workers listed: True until every one of them is ready (at most
        ``no_worker_timeout`` after the start, then the run goes on with those that are)."""
        if self.listed_wait_over or not self.listed:
            return False
        missing = self.listed - self.ready_names
        if missing and now - self.started < self.no_worker_timeout:
            return True
        if missing:
            self.log.warning(f"listed worker(s) {sorted(missing)} not ready after {self.no_worker_timeout:.0f} s; "
                             f"going on without them")
        self.listed_wait_over = True
        return False
