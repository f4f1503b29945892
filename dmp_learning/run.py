"""One learning run as a sequence of updates, each a set of rollout jobs executed anywhere (ROS-free).

:class:`LearningRun` hands out the jobs of an update (K explorations plus the noise-free policy), takes their
outcomes as they come back (executed trajectory, or refused by the safety gate, or failed), turns executed
trajectories into per-timestep costs with the task, and finishes the update with PI2 (and CMU).  The learner
node drives it over ROS; :func:`run_inprocess` drives it with an in-process simulator for benchmarks.

What is scored
    The task's tracking term is computed on the *executed* trajectory (what the robot did), its acceleration
    penalty on the *commanded* DMP accelerations of the rollout's parameters: the seed penalises the policy's
    accelerations, and a measured plant acceleration also holds the controller's reaction to sensor noise,
    which no policy can remove (with 1e-4 rad of noise it dominated the cost).
Penalty for rollouts that did not execute
    A refused or failed rollout gets, at every timestep, ``penalty`` times the largest immediate cost of the
    update's executed rollouts there; after the per-timestep min-max normalisation its probability is then
    ``exp(-h)`` of the best one's or less, so its noise barely moves the update.  If no rollout of an update
    executed, the update leaves the parameters unchanged (and says so in its record).
Checkpoints
    :meth:`state` / :meth:`restore` capture everything needed to continue after the last completed update,
    including the random generator, so a resumed run draws the same noise as an uninterrupted one.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

PENALTY = 10.0


@dataclass
class Job:
    id: str
    update: int
    index: int                # 0..K-1 explorations, K the noise-free policy
    parameters: np.ndarray    # (r, P)
    noise: np.ndarray         # (r, P)
    theta: np.ndarray         # (d, n_basis)
    theta_e: np.ndarray       # (d, n_exc) or None
    noise_free: bool


@dataclass
class Outcome:
    status: str               # ok | refused | failed
    detail: str = ""
    worker: str = ""
    t: np.ndarray = None
    q: np.ndarray = None
    qd: np.ndarray = None
    qdd: np.ndarray = None
    effort: np.ndarray = None
    q_cmd: np.ndarray = None  # the commanded reference the worker executed
    qd_cmd: np.ndarray = None
    qdd_cmd: np.ndarray = None
    costs: np.ndarray = None  # immediate costs (N,), penalised for refused/failed


@dataclass
class UpdateRecord:
    update: int
    jobs: list
    outcomes: list
    noise_free_cost: float
    r: int
    k_co: np.ndarray
    updated: bool
    dropped: bool = False
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance_diag: np.ndarray = None
    mean: np.ndarray = None


class LearningRun:
    """Bookkeeping of a run of ``n_updates`` PI2 updates of ``learner`` on ``task``."""

    def __init__(self, learner, task, n_updates=None, penalty=PENALTY, run_id="run"):
        self.learner = learner
        self.task = task
        self.n_updates = learner.config.n_updates if n_updates is None else int(n_updates)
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
        learner, k = self.learner, self.learner.config.n_rollouts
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
        if job_id not in self._jobs:
            return False
        if outcome.status == "ok":
            try:
                if outcome.qd_cmd is None or outcome.qdd_cmd is None:
                    raise ValueError("the worker did not say what it commanded")
                outcome.costs = np.asarray(self.task.costs(outcome.q, outcome.qd_cmd, outcome.qdd_cmd), dtype=float)
                if not np.all(np.isfinite(outcome.costs)):
                    raise ValueError("the executed trajectory gives NaN or infinite costs")
            except ValueError as exc:                    # wrong size, NaN from a diverged simulation, ...
                outcome.status, outcome.detail, outcome.costs = "failed", f"cannot score: {exc}", None
        self._outcomes[job_id] = outcome
        return True

    def finish_update(self, before_tell=None):
        """PI2 (and CMU) from the current update's outcomes; returns an :class:`UpdateRecord`.

        ``before_tell(jobs, outcomes)`` runs once every outcome is scored (penalties included) and before the
        parameters change: the learner logs the rollouts there, so a crash never loses a rollout an update used.
        """
        if self.pending:
            raise RuntimeError(f"{len(self.pending)} rollout(s) of update {self.update} are still pending")
        jobs = sorted(self._jobs.values(), key=lambda j: j.index)
        outcomes = [self._outcomes[j.id] for j in jobs]
        executed = [o.costs for o in outcomes if o.status == "ok"]
        worst = np.max(executed, axis=0) if executed else None
        for o in outcomes:
            if o.status != "ok" and worst is not None:
                o.costs = self.penalty * np.maximum(worst, 0.0)
        if before_tell is not None:
            before_tell(jobs, outcomes)
        nf = outcomes[-1]
        nf_cost = float(nf.costs.sum()) if nf.status == "ok" else float("nan")
        explore = [(j, o) for j, o in zip(jobs, outcomes) if not j.noise_free]
        learner = self.learner
        updated = bool(explore) and any(o.status == "ok" for _, o in explore)
        if updated:
            eps = np.stack([j.noise for j, _ in explore])
            learner.tell(eps, np.stack([o.costs for _, o in explore]))
        cmu = learner.last_cmu if updated and learner.cmu else None
        rec = UpdateRecord(update=self.update, jobs=jobs, outcomes=outcomes, noise_free_cost=nf_cost,
                           r=learner.r, k_co=learner.policy.k_co.copy(), updated=updated,
                           dropped=bool(cmu.dropped) if cmu else False,
                           sigma=cmu.sigma.copy() if cmu else np.zeros(0),
                           covariance_diag=np.diagonal(learner.updater.covariance, axis1=1, axis2=2).copy(),
                           mean=learner.mean.copy())
        self.noise_free_costs.append(nf_cost)
        self.dims.append(jobs[-1].parameters.shape[0])
        self.update += 1
        self._jobs, self._outcomes = {}, {}
        return rec

    # ------------------------------------------------------------------------------------------------ resume
    def state(self):
        """Arrays and JSON text that :meth:`restore` turns back into this run after its last update."""
        if self._jobs:
            raise RuntimeError("checkpoints are taken between updates")
        up = self.learner.updater.state()
        arrays = {"mean": up["mean"], "covariance": up["covariance"], "k_co": self.learner.policy.k_co,
                  "theta0": self.learner.policy.theta0, "f_co": self.learner.f_co,
                  "noise_free_costs": np.array(self.noise_free_costs, dtype=float),
                  "dims": np.array(self.dims, dtype=int)}
        meta = {"update": self.update, "n_updates_done": up["n_updates"], "rng": up["rng"],
                "run_id": self.run_id}
        return arrays, json.dumps(meta)

    def restore(self, arrays, meta_json):
        meta = json.loads(meta_json)
        self.learner.policy.k_co = np.array(arrays["k_co"])
        self.learner.policy.theta0 = np.array(arrays["theta0"])
        self.learner.f_co = np.array(arrays["f_co"])
        self.learner.updater.restore({"mean": arrays["mean"], "covariance": arrays["covariance"],
                                      "n_updates": meta["n_updates_done"], "rng": meta["rng"]})
        self.update = int(meta["update"])
        self.run_id = meta.get("run_id", self.run_id)
        self.noise_free_costs = [float(c) for c in arrays["noise_free_costs"]]
        self.dims = [int(r) for r in arrays["dims"]]


def run_inprocess(run, generator, simulator, callback=None):
    """Drive ``run`` to the end with a :class:`~dmp_learning.generator.ReferenceGenerator` and an in-process
    :class:`~dmp_learning.robot.simulator.ComputedTorqueSim`; ``callback(record)`` after each update."""
    from .safety import Refused

    while not run.done:
        for job in run.start_update():
            try:
                ref = generator.reference(job.theta, job.theta_e)
            except Refused as exc:
                run.record(job.id, Outcome("refused", str(exc)))
                continue
            res = simulator.run(ref.t, ref.q, ref.qd, ref.qdd)
            run.record(job.id, Outcome("ok", worker="inprocess", t=res.t, q=res.q, qd=res.qd, qdd=res.qdd,
                                       effort=res.effort, q_cmd=ref.q, qd_cmd=ref.qd, qdd_cmd=ref.qdd))
        rec = run.finish_update()
        if callback is not None:
            callback(rec)
    return run
