"""One learning run as a sequence of updates, each a set of rollout jobs executed anywhere (ROS-free).

:class:`LearningRun` hands out the jobs of an update (K explorations plus the noise-free policy), takes their
outcomes as they come back (executed trajectory, or refused by the safety gate, or failed), turns executed
trajectories into per-timestep costs with the task, and finishes the update with PI2 (and CMU).  It is the one
learning loop: the learner node drives it over ROS, and :meth:`LearningRun.drive` (or :func:`drive_together`
for several runs in lockstep) drives it with an in-process executor (:mod:`dmp_learning.runtime.executors`:
:class:`DmpExecutor`, :class:`SimExecutor`) for the benchmarks, experiments and :func:`learn`, so they measure
the code the node runs.  The jobs, outcomes and update records are those of :mod:`dmp_learning.runtime.jobs`;
both modules' names are also importable from here.

What is scored
    The task's tracking term is computed on the *executed* trajectory (what the robot did), its acceleration
    penalty on the *commanded* DMP accelerations the outcome carries (``qd_cmd``, ``qdd_cmd``, as the generator
    sent them; the learner never rolls a DMP out again to score it): the paper penalises the policy's
    accelerations, and a measured plant acceleration also holds the controller's reaction to sensor noise,
    which no policy can remove (with 1e-4 rad of noise it dominated the cost).  An ``ok`` outcome without the
    commanded arrays cannot be scored and becomes a failed one.
How it is scored
    Through one method, the task's ``evaluate``: an object that only gives ``costs(y, yd, ydd)`` is adapted once,
    when the run is built (:class:`~dmp_learning.tasks.base.CostsTask`).  An update's executed rollouts go to
    the task in one call when it is ``batched`` and their shapes agree, else (and after a batch the task could
    not score, to find out which rollout it was) one by one.
Penalty for rollouts that did not execute
    A refused or failed rollout gets, at every timestep, ``penalty`` times the largest immediate cost of the
    update's executed rollouts there; after the per-timestep min-max normalisation its probability is then
    ``exp(-h)`` of the best one's or less, so its noise barely moves the update.  If no rollout of an update
    executed, the update leaves the parameters unchanged and says so in its record (``stalled`` and the
    outcomes' ``reasons``); :meth:`LearningRun.drive` then stops with :class:`Stalled`.
Checkpoints
    :meth:`LearningRun.state` / :meth:`LearningRun.restore` capture everything needed to continue after the last
    completed update: the learner's own state (:meth:`~dmp_learning.core.learning.Learner.state`, with the
    random generator, so a resumed run draws the same noise as an uninterrupted one) and the run's curves.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..tasks.base import Rollout, as_task
from .executors import DmpExecutor, SimExecutor, drive_together
from .jobs import Job, Outcome, Stalled, UpdateRecord

__all__ = ["COMMANDED", "PENALTY", "DmpExecutor", "History", "Job", "LearningRun", "Outcome", "SimExecutor",
           "Stalled", "UpdateRecord", "drive_together", "learn"]

PENALTY = 10.0
UPDATER_PREFIX = "updater_"     # checkpoint arrays of the updater beyond its mean and covariance
LEARNER_ARRAYS = ("k_co", "theta0", "theta0_e", "offset", "offset_e", "f_co")   # the learner's, as it names them
COMMANDED = ("q_cmd", "qd_cmd", "qdd_cmd")


class LearningRun:
    """Bookkeeping of a run of ``n_updates`` PI2 updates of ``learner`` on ``task``."""

    def __init__(self, learner, task, n_updates=None, penalty=PENALTY, run_id="run", n_rollouts=None, robot=None):
        self.learner = learner
        self.task = task
        self._task = as_task(task)        # what scores: the task, or its adapter when it only gives costs
        self.robot = robot if robot is not None else getattr(task, "robot", None)
        dmp = getattr(getattr(learner, "policy", None), "dmp", None)
        self.joint_names = list(getattr(dmp, "joint_names", None) or [])
        self.n_updates = learner.config.n_updates if n_updates is None else int(n_updates)
        self.n_rollouts = learner.config.n_rollouts if n_rollouts is None else int(n_rollouts)
        self.penalty = float(penalty)
        self.run_id = run_id
        self.update = 0                   # updates completed
        self.noise_free_costs = []        # one per completed step (index 0: the initial policy)
        self.dims = []
        self._jobs, self._outcomes = {}, {}

    @property
    def done(self):
        return self.update > self.n_updates

    def start_update(self):
        """The jobs of the next update; the last step (after ``n_updates``) has only the noise-free policy."""
        if self._jobs:
            raise RuntimeError("the previous update has not finished")
        if self.done:
            return []
        learner, k = self.learner, self.n_rollouts
        last = self.update == self.n_updates
        eps = np.zeros((0,) + learner.mean.shape) if last else learner.ask(k)
        params = np.concatenate([learner.mean + eps, learner.mean[None]])
        noise = np.concatenate([eps, np.zeros_like(learner.mean)[None]])
        theta, theta_e = learner.weights(params)
        jobs = [Job(id=f"{self.run_id}-u{self.update}-k{i}", update=self.update, index=i, parameters=params[i],
                    noise=noise[i], theta=np.array(theta[i]), theta_e=None if theta_e is None else theta_e[i],
                    noise_free=i == len(params) - 1) for i in range(len(params))]
        self._jobs = {j.id: j for j in jobs}
        self._outcomes = {}
        return jobs

    @property
    def pending(self):
        return [jid for jid in self._jobs if jid not in self._outcomes]

    def job(self, job_id):
        return self._jobs[job_id]

    def record(self, job_id, outcome):
        """Store the outcome of a job of the current update (unknown ids are ignored and reported)."""
        return self.record_many([(job_id, outcome)])[0]

    def record_many(self, pairs):
        """Store ``(job_id, outcome)`` pairs of the current update, scoring the executed ones in one task call.

        Returns one bool per pair: False for an id that is not a job of this update (ignored).
        """
        pairs = list(pairs)
        known = [job_id in self._jobs for job_id, _ in pairs]
        # an outcome that comes with its costs (a rollout logged before a crash, reused on resume) keeps them
        self._score([o for (_, o), k in zip(pairs, known) if k and o.status == "ok" and o.costs is None])
        for (job_id, outcome), k in zip(pairs, known):
            if k:
                self._outcomes[job_id] = outcome
        return known

    def _score(self, outcomes):
        """Immediate costs of executed outcomes: tracking on ``q``, smoothness on the commanded ``qd/qdd_cmd``.

        The task gets a :class:`~dmp_learning.tasks.base.Rollout` of the executed and the commanded arrays, the
        whole update in one call when the task is ``batched`` and the outcomes' shapes agree (else one by one);
        its :class:`~dmp_learning.tasks.base.Evaluation` fills ``costs``, ``terms`` and ``errors``.  Outcomes that
        cannot be scored (no commanded trajectory, wrong sizes, NaN, an exception from the task) become
        ``failed``.
        """
        ready = []
        for o in outcomes:
            missing = (["q"] if o.q is None else []) + [name for name in COMMANDED if getattr(o, name) is None]
            if missing:
                o.status, o.costs = "failed", None
                o.detail = (f"cannot score: the result carries no {', '.join(missing)} (scoring needs the "
                            f"executed q and the commanded reference the generator sent)")
            else:
                ready.append(o)
        if not ready:
            return
        task = self._task
        first = self._signature(ready[0])
        same_t = all(o.t is None for o in ready) or all(
            o.t is not None and np.array_equal(o.t, ready[0].t) for o in ready)
        if getattr(task, "batched", False) and len(ready) > 1 and same_t and \
                all(self._signature(o) == first for o in ready):
            try:                                  # one vectorised call for the whole update
                ev = task.evaluate(self._rollout(ready))
                costs = np.asarray(ev.costs, dtype=float)
            except Exception:                     # noqa: BLE001 -- a user's task may raise anything
                ev = None                         # find out which one is wrong, one by one
            if ev is not None and costs.ndim == 2 and costs.shape[0] == len(ready):
                for k, o in enumerate(ready):
                    self._accept(o, costs[k])
                    if o.costs is not None:
                        o.terms, o.errors = self._parts(ev, k, costs.shape)
                return
        for o in ready:
            try:
                ev = task.evaluate(self._rollout([o]))
                c = np.asarray(ev.costs, dtype=float)
            except Exception as exc:              # noqa: BLE001 -- a bug in a user's task fails the rollout,
                self._unscorable(o, exc)          # not the run
                continue
            self._accept(o, c)
            if o.costs is not None:
                o.terms, o.errors = self._parts(ev, None, c.shape)

    @staticmethod
    def _unscorable(outcome, exc):
        """Fail an outcome the task could not score: its ValueError (wrong size, NaN from a diverged
        simulation, ...) as it is, any other exception with its type."""
        text = " ".join(str(exc).split())
        outcome.status, outcome.costs = "failed", None
        outcome.detail = (f"cannot score: {text}" if isinstance(exc, ValueError)
                          else f"cannot score: the task raised {type(exc).__name__}: {text}")

    def _rollout(self, outcomes):
        """The :class:`Rollout` of one outcome, or of several stacked along a leading axis."""
        def field_of(name):
            values = [getattr(o, name) for o in outcomes]
            if any(v is None for v in values):
                return None
            return np.asarray(values[0]) if len(outcomes) == 1 else np.stack(values)

        t = outcomes[0].t
        return Rollout(t=None if t is None else np.asarray(t), q=field_of("q"), qd=field_of("qd"),
                       qdd=field_of("qdd"), q_cmd=field_of("q_cmd"), qd_cmd=field_of("qd_cmd"),
                       qdd_cmd=field_of("qdd_cmd"), robot=self.robot, joint_names=list(self.joint_names))

    @staticmethod
    def _signature(o):
        return tuple(None if getattr(o, name) is None else np.shape(getattr(o, name))
                     for name in ("t", "q", "qd", "qdd", "q_cmd", "qd_cmd", "qdd_cmd"))

    @staticmethod
    def _parts(ev, k, shape):
        """Rollout ``k``'s (or the only rollout's, ``k=None``) terms and errors of an Evaluation; None for those
        the evaluation leaves None (a task that gives costs only)."""
        raw_terms, raw_errors = getattr(ev, "terms", {}), getattr(ev, "errors", {})
        terms = None if raw_terms is None else {}
        for name, value in (raw_terms or {}).items():
            value = np.asarray(value, dtype=float)
            if value.shape == tuple(shape):
                terms[name] = np.array(value if k is None else value[k])
        errors = None if raw_errors is None else {}
        for name, value in (raw_errors or {}).items():
            value = np.asarray(value, dtype=float)
            if value.ndim == 0:
                errors[name] = float(value)
            elif k is not None and value.shape == (shape[0],):
                errors[name] = float(value[k])
        return terms, errors

    @staticmethod
    def _accept(outcome, costs):
        if costs.ndim != 1 or not np.all(np.isfinite(costs)):
            outcome.status, outcome.costs = "failed", None
            outcome.detail = ("cannot score: the executed trajectory gives NaN or infinite costs"
                              if costs.ndim == 1 else f"cannot score: costs of shape {costs.shape}, expected (N,)")
        else:
            outcome.costs = costs

    def finish_update(self, before_tell=None):
        """PI2 (and CMU) from the current update's outcomes; returns an :class:`UpdateRecord`.

        ``before_tell(jobs, outcomes)`` runs once every outcome is scored (penalties included) and before the
        parameters change: the learner logs the rollouts there, so a crash never loses a rollout an update used.
        """
        if self.pending:
            raise RuntimeError(f"{len(self.pending)} rollout(s) of update {self.update} are still pending")
        jobs = sorted(self._jobs.values(), key=lambda j: j.index)
        outcomes = [self._outcomes[j.id] for j in jobs]
        unexecuted = [o for o in outcomes if o.status != "ok"]
        executed = [o.costs for o in outcomes if o.status == "ok"]
        if unexecuted and executed:
            worst = np.max(executed, axis=0)
            for o in unexecuted:
                o.costs = self.penalty * np.maximum(worst, 0.0)
        if before_tell is not None:
            before_tell(jobs, outcomes)
        nf = outcomes[-1]
        nf_cost = float(nf.costs.sum()) if nf.status == "ok" else float("nan")
        explore = [(j, o) for j, o in zip(jobs, outcomes) if not j.noise_free]
        learner = self.learner
        updated = bool(explore) and any(o.status == "ok" for _, o in explore)
        reasons = [f"k{j.index} {o.status}: {o.detail or 'no detail'}" for j, o in zip(jobs, outcomes)
                   if o.status != "ok"]
        if updated:
            eps = np.stack([j.noise for j, _ in explore])
            learner.tell(eps, np.stack([o.costs for _, o in explore]))
        cmu = learner.last_cmu if updated and learner.cmu else None
        rec = UpdateRecord(update=self.update, jobs=jobs, outcomes=outcomes, noise_free_cost=nf_cost,
                           r=learner.r, k_co=learner.policy.k_co.copy(), updated=updated,
                           dropped=bool(cmu.dropped) if cmu else False,
                           sigma=cmu.sigma.copy() if cmu else np.zeros(0),
                           covariance_diag=np.diagonal(learner.updater.covariance, axis1=1, axis2=2).copy(),
                           mean=learner.mean.copy(), stalled=bool(explore) and not updated, reasons=reasons)
        self.noise_free_costs.append(nf_cost)
        self.dims.append(jobs[-1].parameters.shape[0])
        self.update += 1
        self._jobs, self._outcomes = {}, {}
        return rec

    def drive(self, executor, callback=None):
        """Run the remaining updates with ``executor`` (``execute(jobs) -> outcomes``); return ``self``.

        ``callback(record)`` gets every :class:`UpdateRecord`.  Raises :class:`Stalled` (after the callback)
        when no rollout of an update executed.
        """
        stalled = drive_together([self], executor, [callback])
        if stalled:
            raise stalled[0]
        return self


    # ------------------------------------------------------------------------------------------------ resume
    def state(self):
        """Arrays and JSON text that :meth:`restore` turns back into this run after its last update.

        The learner's :meth:`~dmp_learning.core.learning.Learner.state`, laid out as a checkpoint file holds it:
        its updater's ``mean`` and ``covariance`` under those names, any further array of the updater's state
        (CMA-ES's ``C`` and evolution paths) as ``updater_<name>`` and its other values (a step size) in the JSON
        under ``updater``, beside the optimiser's name; the policy's arrays under their own names.
        """
        if self._jobs:
            raise RuntimeError("checkpoints are taken between updates")
        learner = self.learner.state()
        up = learner["updater"]
        arrays = {"mean": up["mean"], "covariance": up["covariance"],
                  **{name: learner[name] for name in LEARNER_ARRAYS},
                  "noise_free_costs": np.array(self.noise_free_costs, dtype=float),
                  "dims": np.array(self.dims, dtype=int)}
        extra = {}
        for key, value in up.items():
            if key in ("mean", "covariance", "n_updates", "rng"):
                continue
            if isinstance(value, np.ndarray):
                arrays[UPDATER_PREFIX + key] = value
            else:
                extra[key] = value
        meta = {"update": self.update, "n_updates_done": up["n_updates"], "rng": up["rng"],
                "run_id": self.run_id, "optimizer": learner["optimizer"], "updater": extra}
        return arrays, json.dumps(meta)

    def restore(self, arrays, meta_json):
        """Continue after the last update of the run whose :meth:`state` gave ``arrays`` and ``meta_json``.

        ``ValueError`` (nothing changed) for the state of a run of another model, strategy or optimiser.
        """
        meta = json.loads(meta_json)
        updater = {"mean": arrays["mean"], "covariance": arrays["covariance"], "n_updates": meta["n_updates_done"],
                   "rng": meta["rng"], **meta.get("updater", {})}
        updater.update({key[len(UPDATER_PREFIX):]: np.array(value) for key, value in arrays.items()
                        if key.startswith(UPDATER_PREFIX)})
        # a checkpoint without the optimiser's name is PI2's; one without the fixed parts lacks theta0_e,
        # offset, offset_e (the learner rebuilds them)
        self.learner.restore({"optimizer": meta.get("optimizer", "pi2"), "updater": updater,
                              **{name: arrays[name] for name in LEARNER_ARRAYS if name in arrays}})
        self.update = int(meta["update"])
        self.run_id = meta.get("run_id", self.run_id)
        self.noise_free_costs = [float(c) for c in arrays["noise_free_costs"]]
        self.dims = [int(r) for r in arrays["dims"]]


@dataclass
class History:
    """Learning curve of one run: noise-free cost and r after each update (index 0: the initial policy)."""

    cost: np.ndarray
    r: np.ndarray


def learn(learner, task, n_updates=None, n_rollouts=None, callback=None):
    """Run PI2 in-process: :class:`LearningRun` driven by a :class:`DmpExecutor` (each update's K explorations and
    the mean in one batched rollout); ``learner`` is a :class:`~dmp_learning.core.learning.Learner`.

    ``task`` is a :class:`~dmp_learning.tasks.base.Task`, or an object whose ``costs(y, yd, ydd)`` turns rollouts
    (..., N, d) into immediate costs (..., N).  ``callback(u, cost)``
    is called for u = 0 .. n_updates with ``cost`` the noise-free cost of the policy after ``u`` updates,
    i.e. ``History.cost[u]``.  Returns a :class:`History` of ``n_updates + 1`` entries.
    """
    run = LearningRun(learner, task, n_updates=n_updates, n_rollouts=n_rollouts)
    report = None if callback is None else (lambda rec: callback(rec.update, rec.noise_free_cost))
    run.drive(DmpExecutor(learner.policy.dmp), report)
    return History(cost=np.array(run.noise_free_costs, dtype=float), r=np.array(run.dims, dtype=int))
