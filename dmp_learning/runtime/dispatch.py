"""Spreading an update's rollouts over the workers (generators) that are up (ROS-free bookkeeping).

Each worker takes up to ``max_in_flight`` rollouts at a time (two by default, so it never idles between a
result and the next request).  A rollout that does not come back within ``timeout`` seconds, or whose worker
disappears, is queued again and preferably sent to another worker; after ``max_attempts`` tries it is
reported as failed.  Results that arrive for a rollout no longer in flight (a late duplicate after a retry)
are ignored.  A worker may be *paused* (its robot's controller is not active): it keeps the rollouts it holds
(it gives them back, :meth:`Dispatcher.give_back`, which costs them no try) and gets no new one until it is
ready again.  Each try is its own request (the job id and :meth:`Dispatcher.attempt`); a request the worker
has not confirmed within a few seconds is sent again unchanged (:meth:`Dispatcher.unacknowledged`), which
a worker that takes each request id once cannot execute twice.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field


@dataclass
class Worker:
    name: str
    in_flight: dict = field(default_factory=dict)     # job id -> time sent
    acked: set = field(default_factory=set)           # job ids in flight whose request the worker confirmed
    last_sent: dict = field(default_factory=dict)     # job id -> time its request was last (re)sent
    completed: int = 0
    lost: int = 0

    def drop(self, jid):
        """Forget ``jid`` here (it came back, was lost or timed out)."""
        del self.in_flight[jid]
        self.acked.discard(jid)
        self.last_sent.pop(jid, None)


class Dispatcher:
    def __init__(self, timeout=30.0, max_attempts=3, max_in_flight=2):
        self.timeout = float(timeout)
        self.max_attempts = int(max_attempts)
        self.max_in_flight = int(max_in_flight)
        self.workers = {}
        self.queue = deque()
        self.attempts = {}                              # job id -> tries counted against max_attempts
        self.sends = {}                                 # job id -> requests sent (names each request)
        self.avoid = {}                                 # job id -> workers that lost it
        self.paused = set()                             # workers that are up but take no rollout now

    # ------------------------------------------------------------------------------------------ workers
    def set_workers(self, names, paused=()):
        """Workers now up (``paused``: up, but taking no rollout); returns ``(back, gave_up)``: job ids of workers
        that disappeared, queued again or (after ``max_attempts`` tries) given up."""
        self.paused = set(paused)
        names = set(names) | self.paused
        back, gave_up = [], []
        for name in list(self.workers):
            if name not in names:
                worker = self.workers.pop(name)
                for jid in worker.in_flight:
                    (gave_up if self._lost(jid, name) else back).append(jid)
                worker.lost += len(worker.in_flight)
        for name in sorted(names - set(self.workers)):
            self.workers[name] = Worker(name)
        self.queue.extendleft(reversed(back))
        return back, gave_up

    def _lost(self, jid, worker_name):
        """``jid`` did not come back from ``worker_name``: True if it has had all its tries (it is then
        forgotten), else False (the caller queues it again, away from that worker if possible)."""
        self.avoid.setdefault(jid, set()).add(worker_name)
        if self.attempts.get(jid, 0) >= self.max_attempts:
            self._forget(jid)
            return True
        return False

    def _forget(self, jid):
        self.attempts.pop(jid, None)
        self.sends.pop(jid, None)
        self.avoid.pop(jid, None)

    # --------------------------------------------------------------------------------------------- jobs
    def submit(self, job_ids):
        for jid in job_ids:
            self.attempts.setdefault(jid, 0)
            self.queue.append(jid)

    @property
    def in_flight(self):
        return sum(len(w.in_flight) for w in self.workers.values())

    @property
    def idle(self):
        return not self.queue and self.in_flight == 0

    def assign(self, now):
        """Pairs ``(job id, worker)`` to send now, least-loaded worker first."""
        out = []
        while self.queue:
            jid = self.queue.popleft()
            free = [w for w in self.workers.values()
                    if len(w.in_flight) < self.max_in_flight and w.name not in self.paused]
            if not free:
                self.queue.appendleft(jid)
                break
            preferred = [w for w in free if w.name not in self.avoid.get(jid, ())] or free
            worker = min(preferred, key=lambda w: (len(w.in_flight), w.name))
            worker.in_flight[jid] = now
            self.attempts[jid] += 1
            self.sends[jid] = self.sends.get(jid, 0) + 1
            out.append((jid, worker.name))
        return out

    def attempt(self, job_id):
        """How many times ``job_id`` has been sent (1 on its first try): with the job id it names one request,
        so a retry is a new request and no request is ever executed twice."""
        return self.sends.get(job_id, 0)

    def acknowledge(self, job_id, worker):
        if worker in self.workers and job_id in self.workers[worker].in_flight:
            self.workers[worker].acked.add(job_id)

    def unacknowledged(self, now, after):
        """``(job id, worker)`` sent more than ``after`` s ago and not confirmed: send the same request again
        (the worker takes a request id once, so a resend cannot run it twice)."""
        out = []
        for w in self.workers.values():
            for jid, sent in w.in_flight.items():
                if jid not in w.acked and now - w.last_sent.get(jid, sent) > after:
                    w.last_sent[jid] = now
                    out.append((jid, w.name))
        return out

    def lost(self, job_id, worker):
        """The worker says it lost ``job_id`` (its robot went away): queue it again, preferably elsewhere;
        True if it has had all its tries (it is then given up)."""
        w = self.workers.get(worker)
        if w is None or job_id not in w.in_flight:
            return False
        w.drop(job_id)
        w.lost += 1
        if self._lost(job_id, worker):
            return True
        self.queue.appendleft(job_id)
        return False

    def give_back(self, job_id, worker):
        """The worker did not execute ``job_id`` (it paused): queue it again, first, without counting the try;
        False if it was not in flight there."""
        w = self.workers.get(worker)
        if w is None or job_id not in w.in_flight:
            return False
        w.drop(job_id)
        self.attempts[job_id] = max(self.attempts.get(job_id, 1) - 1, 0)
        self.queue.appendleft(job_id)
        return True

    def complete(self, job_id, worker=None):
        """Mark a result as received; False if the job is neither in flight nor waiting in the queue.

        A result for a job that was queued again (its worker seemed lost, or it timed out) is accepted too,
        and the job leaves the queue: it need not run again.
        """
        for w in ([self.workers[worker]] if worker in self.workers else self.workers.values()):
            if job_id in w.in_flight:
                w.drop(job_id)
                w.completed += 1
                self._forget(job_id)
                return True
        if job_id in self.queue:
            self.queue.remove(job_id)
            self._forget(job_id)
            return True
        return False

    def expire(self, now):
        """Time out rollouts in flight too long: ``(job id, worker, gave_up)`` each; retried unless gave_up."""
        out = []
        for w in self.workers.values():
            for jid, sent in list(w.in_flight.items()):
                if now - sent > self.timeout:
                    w.drop(jid)
                    w.lost += 1
                    gave_up = self._lost(jid, w.name)
                    if not gave_up:
                        self.queue.appendleft(jid)
                    out.append((jid, w.name, gave_up))
        return out
