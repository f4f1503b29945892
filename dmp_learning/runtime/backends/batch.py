"""The ``batch`` backend: the sim in batch mode, faster than real time.

The references of requests that arrive together (sent at once after a request marked ``last``, else once
:data:`BATCH_QUIET` s pass without a new request) go to the sim as one ``trajectory_request``, which it simulates
as one batch; those of different time grids go in separate requests.  The sim's answer for each id is relayed to
the learner with the commanded reference beside it.
"""
from __future__ import annotations

import time

import numpy as np

from .. import wire
from . import Backend

BATCH_QUIET = 0.003            # s without a new request after which the waiting references go to the sim together
SIM_COLUMNS = ["t", "q", "qd", "qdd", "effort"]   # a batch sim's result, the first columns of the answer


class BatchBackend(Backend):
    """References to the sim at ``target``.

    ``to_sim`` is the publisher of its batch requests (``publish``, ``get_subscription_count``),
    ``sim_publishers()`` the number of publishers of its results, ``one_shot(callback)`` a stopped timer of
    :data:`BATCH_QUIET` s (``reset``, ``cancel``) calling ``callback``; ``clock`` the monotonic time.
    """

    interface = "batch"

    def __init__(self, joints, answers, to_sim, sim_publishers, target, log, one_shot, clock=time.monotonic):
        self.joints, self.answers, self.to_sim, self.sim_publishers = list(joints), answers, to_sim, sim_publishers
        self.target, self.log, self.clock = target, log, clock
        self.in_sim = {}                               # request id -> reference sent to the sim (or about to be)
        self.commanded = {}                            # request id -> its q, qd, qdd side by side (N, 3 d), for
        #                                                the answer: stacked while the sim runs, not after
        self.to_batch, self.last_request = [], 0.0     # ids not yet sent; monotonic time of the newest
        # one shot, restarted by every request: fires once BATCH_QUIET s pass without a new one
        self.batch_timer = one_shot(self.send_batch)

    def ready(self):
        return self.to_sim.get_subscription_count() > 0 and self.sim_publishers() > 0

    def poll(self):
        """The requests of a sim that went away are answered lost."""
        if self.in_sim and self.to_sim.get_subscription_count() == 0:
            for rid in list(self.in_sim):
                del self.in_sim[rid]
                self.commanded.pop(rid, None)
                self.answers.answer(rid, "lost", f"simulator {self.target} went away")
        return {}

    def take(self, rid, ref, last=False):
        if self.to_sim.get_subscription_count() == 0:
            self.answers.answer(rid, "lost", f"no simulator on {self.target}")
            return
        self.in_sim[rid] = ref
        self.to_batch.append(rid)
        self.last_request = self.clock()
        if last:                                       # nothing else is coming: no need to wait and see
            self.send_batch(wait=False)
        else:
            self.batch_timer.reset()

    def send_batch(self, wait=True):
        """Send the waiting references once no request has come for ``BATCH_QUIET`` s (at once without
        ``wait``): those of one time grid as one request (one batch in the sim)."""
        if wait and self.to_batch and self.clock() - self.last_request < BATCH_QUIET:
            return                                     # fired early (the node clock is not wall time)
        self.batch_timer.cancel()
        groups = {}
        for rid in self.to_batch:
            if rid in self.in_sim:                     # not given up meanwhile
                ref = self.in_sim[rid]
                # an id with a comma cannot share the ids list: it goes alone
                key = (ref.t.size, float(ref.t[-1])) if "," not in rid else rid
                groups.setdefault(key, []).append(rid)
        self.to_batch = []
        for ids in groups.values():
            items = [(rid, self.in_sim[rid].t, {"q": self.in_sim[rid].q, "qd": self.in_sim[rid].qd,
                                                "qdd": self.in_sim[rid].qdd}) for rid in ids]
            self.to_sim.publish(wire.encode(wire.pack_batch("trajectory_request", items, self.joints)))
            for rid in ids:
                ref = self.in_sim[rid]
                self.commanded[rid] = np.hstack([ref.q, ref.qd, ref.qdd])

    def on_result(self, raw):
        """One serialized ``batch/result`` message: the sim's answer for one id."""
        try:
            pkt = wire.decode(raw)
        except ValueError as exc:
            self.log.error(f"malformed result from {self.target}: {exc}")
            return
        ref = self.in_sim.pop(pkt.id, None)
        commanded = self.commanded.pop(pkt.id, None)
        if ref is None:
            return                                      # not ours, or already given up
        if pkt.meta.get("status") != "ok":
            self.answers.answer(pkt.id, "failed", f"simulator: {pkt.meta.get('detail', 'error')}")
            return
        try:
            executed = [pkt.group(g) for g in ("q", "qd", "qdd", "effort")]
        except ValueError as exc:
            self.answers.answer(pkt.id, "failed", f"unusable simulator result: {exc}")
            return
        meta = {k: pkt.meta[k] for k in ("compute_ms", "compute_cpu_ms", "saturated", "limit_hits", "batch")
                if k in pkt.meta}
        if (pkt.columns == SIM_COLUMNS and commanded is not None and len(pkt.data) == len(commanded)
                and np.array_equal(pkt.group("t"), ref.t)):
            # the sim's rows as they came, then the commanded columns: two block copies, not eight group copies
            d = len(self.joints)
            blocks = [(pkt.columns, pkt.widths, pkt.data), (("q_cmd", "qd_cmd", "qdd_cmd"), (d, d, d), commanded)]
            self.answers.relay(wire.encode(wire.pack_blocks("rollout_result", pkt.id, blocks, self.joints,
                                                            status="ok", worker=self.answers.worker_id, **meta)))
            return
        self.answers.executed(pkt.id, ref, *executed, **meta)
