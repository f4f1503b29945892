"""A learning run whose rollouts workers execute elsewhere: the learner node's loop, without ROS.

:class:`RemoteRun` drives a :class:`~dmp_learning.runtime.run.LearningRun` over workers it hears of
(:class:`~dmp_learning.runtime.workers.Workers`).  The node hands it what arrives (announcements, results, costs,
the operator's requests) with the time on its clock, and publishes what it returns: serialized
``rollout_request`` / ``rollout_cancel`` messages for ``rollout/request``, and for an external task the rollouts to
be scored (:class:`~dmp_learning.runtime.scorer.ScoreRequest`).  Each pass of the loop (:meth:`RemoteRun.tick`):

1. every ``DISCOVERY_PERIOD`` s, the workers up are given to the dispatcher; without any for
   ``no_worker_timeout`` s the run stops;
2. before an update starts: wait for the listed workers, and for the external task's scoring node;
3. the update starts: rollouts a crashed predecessor logged are reused, the others queued
   (:class:`~dmp_learning.runtime.reuse.LoggedRollouts`);
4. what the dispatcher assigns is sent, unconfirmed requests again; rollouts without a result in time are retried
   elsewhere or fail, as do rollouts whose cost does not come in time;
5. once every rollout of the update has its outcome, the update completes: logged, checkpointed, learned.

A request id is ``<job id>.<token>-<attempt>``.  A resumed run keeps its job ids, and a worker takes each request
id once (a resend must not execute twice): the token, new in every process, keeps what a killed learner had in
flight from being taken as resends, and never executed, for its successor.

Times: ``now`` arguments are nanoseconds on the node's clock (ROS time), which also stamps the bag's records.
"""
from __future__ import annotations

import os

from . import wire
from .dispatch import Dispatcher
from .reuse import LoggedRollouts
from .run import Outcome
from .summary import error_line, fmt_cost

ACK_TIMEOUT = 2.0        # s before a request the worker has not confirmed is sent again (same id)
DISCOVERY_PERIOD = 0.5   # s between two looks at which workers are up
RESULT_COLUMNS = ("t", "q", "qd", "qdd", "effort", "q_cmd", "qd_cmd", "qdd_cmd")


def seconds(now):
    """Seconds from nanoseconds on the node's clock (as :func:`dmp_learning.nodes.common.now_s`)."""
    return now * 1e-9


class RemoteRun:
    """``run`` over ``workers``; its files go to ``output`` (:class:`~dmp_learning.runtime.output.RunOutput`),
    its checkpoint is written by ``checkpoint()`` after every update.  ``scorer``: the external task's
    :class:`~dmp_learning.runtime.scorer.ExternalScorer` (None: the task scores in process); ``logged``: the rollouts
    a crashed predecessor logged; ``log``: an object with ``info``, ``warning`` and ``error`` methods; ``now``: the
    start (ns)."""

    def __init__(self, run, output, workers, dispatcher=None, scorer=None, logged=None, checkpoint=None, log=None,
                 token=None, now=0):
        self.run, self.output, self.workers = run, output, workers
        self.dispatcher = dispatcher if dispatcher is not None else Dispatcher()
        self.scorer = scorer
        self.logged = logged if logged is not None else LoggedRollouts()
        self.checkpoint = checkpoint if checkpoint is not None else (lambda: None)
        self.log = log
        self.token = token if token is not None else os.urandom(4).hex()
        self.joint_names = list(workers.joint_names)
        self.started = seconds(now)
        self.done, self.exit_code = False, 0
        self.operator_paused = False
        self.update_started = None
        self.rollouts_done = 0
        self.last_discovery = 0.0

    # ----------------------------------------------------------------------------------------------- loop
    def tick(self, now, reachable, listening=True):
        """One pass of the loop at ``now``; ``reachable``: requests and results can travel (a subscriber of the
        requests and a publisher of results matched), ``listening``: the external task's scoring node subscribed.
        Returns the messages to publish on ``rollout/request``."""
        if self.done:
            return []
        ns, now = now, seconds(now)
        if now - self.last_discovery > DISCOVERY_PERIOD:
            self.last_discovery = now
            if self.workers.gone_too_long(now, bool(self.discover(now, reachable))):
                self.log.error(f"no worker for {self.workers.no_worker_timeout:.0f} s; stopping with everything "
                               f"done so far saved in {self.output.folder}")
                self.exit_code, self.done = 1, True
                return []
        if self.run.done:
            self.finish(ns)
            return []
        if self.operator_paused:
            return []
        if self.update_started is None:
            if self.workers.waiting_for_listed(now) or self.waiting_for_scorer(now, listening):
                return []
            self.start_update(now)
        sends = self.dispatch(now)
        for jid, worker, gave_up in self.dispatcher.expire(now):
            self.log.warning(f"rollout {jid} timed out on {worker}; "
                             + ("giving up" if gave_up else "retrying elsewhere"))
            if gave_up:
                self.run.record(jid, Outcome("failed", f"no result after {self.dispatcher.max_attempts} tries", worker))
        if self.scorer is not None:
            for jid, outcome in self.scorer.expire(now):
                self.scored(jid, outcome, ns)
        if not self.run.pending:
            self.complete_update(ns)
        return sends

    def discover(self, now, reachable):
        """Hand the workers up at ``now`` (s) to the dispatcher; rollouts of workers gone are queued again, or
        fail after their last try.  Returns the ids of the workers up (ready or paused)."""
        ready, paused = self.workers.up(now, reachable)
        back, gave_up = self.dispatcher.set_workers(ready, paused=paused)
        if back:
            self.log.warning(f"worker(s) lost; {len(back)} rollout(s) will run elsewhere")
        for jid in gave_up:
            self.log.warning(f"rollout {jid} lost with its worker {self.dispatcher.max_attempts} times; giving up")
            self.run.record(jid, Outcome("failed", "lost with its worker on every try"))
        return ready | paused

    def waiting_for_scorer(self, now, listening):
        if self.scorer is None:
            return False
        waiting = self.scorer.waiting(now, listening, self.workers.no_worker_timeout)
        if self.scorer.timed_out:
            self.exit_code, self.done = 1, True
        return waiting

    def start_update(self, now):
        """Start the next update: reuse what a crashed predecessor logged of it, queue the rest."""
        reused, fresh = self.logged.split(self.run.start_update())
        for jid, outcome in reused:
            self.run.record(jid, outcome)                  # logged before the crash: reused, not logged again
        self.dispatcher.submit(fresh)
        self.update_started = now

    def dispatch(self, now):
        """The requests of what the dispatcher assigns now and of those to send again; each worker's last one is
        marked, so a batch worker starts on what it holds without waiting for more."""
        sends = self.dispatcher.assign(now) + self.dispatcher.unacknowledged(now, ACK_TIMEOUT)
        final = {worker: i for i, (_, worker) in enumerate(sends)}
        return [self.request(jid, worker, last=final[worker] == i) for i, (jid, worker) in enumerate(sends)]

    def request_id(self, jid):
        """The id of job ``jid``'s current request: ``<job id>.<token>-<attempt>``."""
        return f"{jid}.{self.token}-{self.dispatcher.attempt(jid)}"

    def request(self, jid, worker, last=True):
        """The request for ``jid`` to ``worker``; ``last``: no other request follows it to that worker now, so a
        batch worker may start on what it holds at once (``last=1``)."""
        job = self.run.job(jid)
        groups = {"theta": job.theta.reshape(1, -1)}
        if job.theta_e is not None:
            groups["theta_e"] = job.theta_e.reshape(1, -1)
        return wire.encode(wire.pack("rollout_request", self.request_id(jid), groups, self.joint_names,
                                     worker=worker, **({"last": 1} if last else {})))

    # -------------------------------------------------------------------------------------------- results
    def announce(self, raw, now):
        """A worker's announcement (a serialized ``rollout/workers`` message) heard at ``now``."""
        self.workers.announce(raw, seconds(now))

    def take_result(self, raw, now, reachable):
        """One serialized ``rollout/result`` message: ``(ended, ask)``, ``ended`` True when it ended a rollout
        (not an acknowledgement or a late reply), ``ask`` the rollout to publish for the external task's scoring
        node (or None)."""
        try:
            pkt = wire.decode(raw)
        except ValueError as exc:
            self.log.error(f"malformed rollout result: {exc}")
            return False, None
        jid, _, attempt = pkt.id.rpartition(".")
        worker, status = pkt.meta.get("worker", ""), pkt.meta.get("status")
        name = self.workers.name(worker)
        # not a late reply to an earlier try, or to another process's
        current = attempt == f"{self.token}-{self.dispatcher.attempt(jid)}"
        if status == "accepted":
            if current:
                self.dispatcher.acknowledge(jid, worker)
            return False, None
        if status == "paused":                          # not executed: its controller is not active
            if current and self.dispatcher.give_back(jid, worker):
                self.log.info(f"rollout {jid} given back by {name} (paused: {pkt.meta.get('detail', '')}); it runs "
                              f"once a worker is ready, at no cost to its tries")
            self.workers.pause(worker, pkt.meta.get("detail", "paused"))
            return True, None
        if status == "lost":
            if not current:
                return False, None
            if self.dispatcher.lost(jid, worker):
                self.run.record(jid, Outcome("failed", f"lost on every try; last: {pkt.meta.get('detail', '')}", name))
            # its robot went away: not used again until it announces itself ready, so the retry goes elsewhere
            self.workers.forget(worker)
            self.discover(seconds(now), reachable)
            return True, None
        if not self.dispatcher.complete(jid, worker):
            return False, None                          # a late duplicate, or another run's result
        if status != "ok":
            detail = pkt.meta.get("detail", "worker error")
            self.log.warning(f"rollout {jid} {status} on {name}: {detail}")
            self.run.record(jid, Outcome("refused" if status == "refused" else "failed", detail, name))
            return True, None
        try:
            outcome = Outcome("ok", worker=name, **{g: pkt.group(g) for g in RESULT_COLUMNS})
        except ValueError as exc:                       # a worker that sends other columns or joints
            self.log.error(f"unusable result for {jid} from {name}: {exc}")
            outcome = Outcome("failed", f"unusable result: {exc}", name)
        if self.scorer is not None and outcome.status == "ok":
            return True, self.scorer.ask(jid, outcome, seconds(now))
        self.scored(jid, outcome, now)
        return True, None

    def take_cost(self, label, data, now):
        """The external task's answer ``data`` for rollout ``label``; False if no rollout of that id waits."""
        outcome = self.scorer.answer(label, data) if self.scorer is not None else None
        if outcome is None:
            return False
        self.scored(label, outcome, now)
        return True

    def scored(self, jid, outcome, now):
        """Record an executed rollout (scored by the task now, or carrying its external cost) and log it."""
        self.run.record(jid, outcome)                    # scoring problems also turn it into "failed"
        if outcome.status != "ok":
            self.log.error(f"rollout {jid} from {outcome.worker} failed: {outcome.detail}")
            return
        # logged at once (handed to the OS): a crash before the update ends loses no executed rollout
        self.output.rollout(self.run.job(jid), outcome, now)
        self.rollouts_done += 1

    # ------------------------------------------------------------------------------------------- updates
    def complete_update(self, now):
        out = self.output
        rec = self.run.finish_update(before_tell=lambda jobs, outs: out.unexecuted(jobs, outs, now))
        out.update(rec, now)
        self.checkpoint()
        out.learned(rec)
        self.update_started = None
        self.progress(rec, seconds(now))
        if rec.stalled or all(o.status != "ok" for o in rec.outcomes):
            reasons = sorted({f"{o.status}: {o.detail}" for o in rec.outcomes if o.status != "ok"})
            self.log.error(f"no rollout of update {rec.update} executed, so there is nothing to learn from; "
                           f"stopping with everything saved in {out.folder}. Reasons: " + "; ".join(reasons))
            out.summary(seconds(now) - self.started)
            self.exit_code, self.done = 1, True

    def progress(self, rec, now):
        elapsed = now - self.started
        done = rec.update + 1
        total = self.run.n_updates + 1
        rate = self.rollouts_done / elapsed if elapsed > 0 else 0.0
        eta = elapsed / done * (total - done) if done else 0.0
        refused = sum(o.status == "refused" for o in rec.outcomes)
        failed = sum(o.status == "failed" for o in rec.outcomes)
        extra = (f", {refused} refused" if refused else "") + (f", {failed} failed" if failed else "") + \
            (" (DoF dropped)" if rec.dropped else "")
        self.log.info(f"update {rec.update}/{self.run.n_updates}: cost {fmt_cost(rec.noise_free_cost)} "
                      f"(initial {fmt_cost(self.run.noise_free_costs[0])}), r {rec.r}, {rate:.1f} rollouts/s, "
                      f"ETA {eta / 60:.1f} min{extra}")

    def finish(self, now):
        if self.done:
            return
        path = self.output.summary(seconds(now) - self.started)
        costs = self.run.noise_free_costs
        errors = error_line(*self.output.noise_free("errors"))
        self.log.info(f"done: cost {fmt_cost(costs[0])} -> {fmt_cost(costs[-1])}, r {self.run.dims[0]} -> "
                      f"{self.run.dims[-1]}; {errors}; summary in {path}")
        self.done = True

    # ------------------------------------------------------------------------------------ operator control
    def pause(self):
        """``(success, message)`` of the operator's pause: no rollout is sent until :meth:`resume`."""
        if self.done:
            return False, "the run is over"
        self.operator_paused = True
        message = (f"paused at update {self.run.update}: no rollout is sent until ~/resume; "
                   f"{self.dispatcher.in_flight} under way finish")
        self.log.info(f"~/pause: {message}")
        return True, message

    def resume(self):
        if self.done:
            return False, "the run is over"
        success, message = self.operator_paused, "resumed" if self.operator_paused else "not paused"
        self.operator_paused = False
        self.log.info(f"~/resume: {message}")
        return success, message

    def cancel_in_flight(self, why):
        """The cancel requests of every rollout under way (their goals are canceled, the arm holds)."""
        return [wire.encode(wire.pack("rollout_cancel", self.request_id(jid), {}, self.joint_names,
                                      worker=worker.name, detail=why))
                for worker in self.dispatcher.workers.values() for jid in list(worker.in_flight)]

    def stop(self, canceled, now):
        """``(success, message)`` of the operator's stop, after ``canceled`` rollouts under way were canceled
        (:meth:`cancel_in_flight`): the run ends, everything done so far saved."""
        if self.done:
            return False, "the run is over"
        message = (f"stopped at update {self.run.update}, {canceled} rollout(s) under way canceled; everything done "
                   f"so far is saved in {self.output.folder}")
        self.log.warning(f"~/stop: {message}")
        self.output.summary(seconds(now) - self.started)
        self.done = True
        return True, message
