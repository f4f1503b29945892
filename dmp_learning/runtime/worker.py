"""The learner's side of a rollout worker (ROS-free): what the ``generator`` node does with the learner's
requests whatever robot or simulator executes them.

A :class:`Worker` takes the learner's ``rollout/request`` packets (:mod:`dmp_learning.runtime.wire`), executes
each request id at most once, turns its weights into a safety-gated reference
(:class:`~dmp_learning.runtime.reference.ReferenceGenerator`) and hands that to its backend
(:mod:`dmp_learning.runtime.backends`, one per controller interface).  :class:`Answers` packs what goes back on
``rollout/result`` and holds it until the learner's subscription is matched.

The protocol (relative names, shared by the learner and every generator):

``rollout/workers``  each generator announces itself twice a second (kind=worker, id = a fresh id per start
                     of the process, its node name, whether its robot is ready); the learner uses the workers
                     it hears and addresses each request to one id.
``rollout/request``  kind=rollout_request addressed to this generator's id: the DMP weights (``theta[,
                     theta_e]``).  A request id is executed at most once; one addressed to another id (for
                     example to this generator's previous process) is ignored.  ``last=1`` says that no other
                     request follows it for now (the learner marks each worker's last one of a burst).
``rollout/result``   kind=rollout_result with the request's id: ``status=accepted`` at once, then ``ok`` with
                     the executed ``t, q, qd, qdd, effort`` and the commanded ``q_cmd, qd_cmd, qdd_cmd``, or
                     ``refused`` (safety gate) / ``failed`` / ``lost`` with the reason, or ``paused``: not
                     executed because the robot's controller is not active (the learner sends it again later,
                     at no cost to the rollout's tries).
``rollout/request``  also kind=rollout_cancel with a request's id: the learner stopped; its goal is canceled.

The ROS entities are passed in: ``results`` is a publisher (``publish``, ``get_subscription_count``), ``log`` a
logger (``info``, ``warning``, ``error``).
"""
from __future__ import annotations

from collections import deque

from . import safety, wire


class Answers:
    """The answers of worker ``worker_id`` to the learner, queued until the learner's subscription is there."""

    def __init__(self, worker_id, joints, results, log):
        self.worker_id, self.joints, self.results, self.log = worker_id, list(joints), results, log
        self.outbox = deque()                   # encoded answers waiting for the learner's subscription

    def answer(self, rid, status, detail="", groups=None, **meta):
        """Answer request ``rid`` with ``status`` (accepted, ok, refused, failed, lost, paused) and why."""
        packet = wire.pack("rollout_result", rid, groups or {}, self.joints, status=status, worker=self.worker_id,
                           **({"detail": detail} if detail else {}), **meta)
        self.outbox.append(wire.encode(packet))
        if status not in ("ok", "accepted"):
            self.log.warning(f"rollout {rid} {status}: {detail}")
        elif status == "ok":
            self.log.info(f"rollout {rid} ok" + (f": {detail}" if detail else ""))
        self.flush()

    def executed(self, rid, ref, q, qd, qdd, effort, **meta):
        """The ``ok`` answer: the executed ``t, q, qd, qdd, effort`` and the commanded ``q_cmd, qd_cmd, qdd_cmd``."""
        groups = {"t": ref.t, "q": q, "qd": qd, "qdd": qdd, "effort": effort, "q_cmd": ref.q, "qd_cmd": ref.qd,
                  "qdd_cmd": ref.qdd}
        self.answer(rid, "ok", groups=groups, **meta)

    def relay(self, encoded):
        """An answer packed by the caller (a batch sim's rows relayed as they came)."""
        self.outbox.append(encoded)
        self.flush()

    def flush(self):
        while self.outbox and self.results.get_subscription_count() > 0:
            self.results.publish(self.outbox.popleft())


class Worker:
    """Requests in, gated references to ``backend``, answers out through ``answers``.

    ``gen`` is the :class:`~dmp_learning.runtime.reference.ReferenceGenerator` of the robot; ``backend`` a
    :class:`~dmp_learning.runtime.backends.Backend`.
    """

    def __init__(self, gen, answers, backend, log):
        self.gen, self.answers, self.backend, self.log = gen, answers, backend, log
        self.id = answers.worker_id
        self.seen = set()                       # request ids this process has taken

    def on_request(self, raw):
        """One serialized ``rollout/request`` message: a request or a cancel addressed to this worker."""
        try:
            pkt = wire.decode(raw)
            if pkt.kind not in ("rollout_request", "rollout_cancel"):
                raise ValueError(f"expected kind=rollout_request or rollout_cancel, got {pkt.kind}")
        except ValueError as exc:
            self.log.error(f"ignored a malformed rollout request: {exc}")
            return
        if pkt.meta.get("worker") != self.id:
            return                                          # for another worker, or for this one's previous life
        if pkt.kind == "rollout_cancel":
            self.backend.cancel(pkt.id, "canceled by the learner")
            return
        if pkt.id in self.seen:
            self.answers.answer(pkt.id, "accepted")         # a resend: our first answer was lost
            return
        self.seen.add(pkt.id)
        self.answers.answer(pkt.id, "accepted")
        try:
            theta = pkt.group("theta")
            theta_e = pkt.group("theta_e") if "theta_e" in pkt.columns else None
            ref = self.gen.reference(theta, theta_e)
        except (safety.Refused, ValueError) as exc:
            self.answers.answer(pkt.id, "refused", str(exc))
            return
        self.backend.take(pkt.id, ref, last=pkt.meta.get("last") == "1")

    def announcement(self, name):
        """The serialized ``rollout/workers`` announcement (the backend's health checked first); answers that
        waited for the learner are sent."""
        meta = self.backend.poll()
        packet = wire.encode(wire.pack("worker", self.id, {}, self.answers.joints, name=name,
                                       ready=int(self.backend.ready()), interface=self.backend.interface, **meta))
        return packet
