"""One learning run as a sequence of updates, each a set of rollout jobs executed anywhere (ROS-free).

:class:`LearningRun` hands out the jobs of an update (K explorations plus the noise-free policy), takes their
outcomes as they come back (executed trajectory, or refused by the safety gate, or failed), turns executed
trajectories into per-timestep costs with the task, and finishes the update with PI2 (and CMU).  It is the one
learning loop: the learner node drives it over ROS, and :meth:`LearningRun.drive` (or :func:`drive_together`
for several runs in lockstep) drives it with an in-process *executor* (:class:`DmpExecutor`,
:class:`SimExecutor`) for the benchmarks, experiments and :func:`learn`, so they measure the code the node runs.

Executors
    An executor is any object with ``execute(jobs) -> outcomes``: one :class:`Outcome` per :class:`Job`, in
    order.  It fills the executed trajectory and the *commanded* one (``q_cmd``, ``qd_cmd``, ``qdd_cmd``: what
    the generator sent).  The in-process executors run an update's jobs as one batch: one batched DMP
    rollout, and one batched call of the simulator.

What is scored
    The task's tracking term is computed on the *executed* trajectory (what the robot did), its acceleration
    penalty on the *commanded* DMP accelerations the outcome carries (``qd_cmd``, ``qdd_cmd``, as the generator
    sent them; the learner never rolls a DMP out again to score it): the paper penalises the policy's
    accelerations, and a measured plant acceleration also holds the controller's reaction to sensor noise,
    which no policy can remove (with 1e-4 rad of noise it dominated the cost).  An ``ok`` outcome without the
    commanded arrays cannot be scored and becomes a failed one.
Penalty for rollouts that did not execute
    A refused or failed rollout gets, at every timestep, ``penalty`` times the largest immediate cost of the
    update's executed rollouts there; after the per-timestep min-max normalisation its probability is then
    ``exp(-h)`` of the best one's or less, so its noise barely moves the update.  If no rollout of an update
    executed, the update leaves the parameters unchanged and says so in its record (``stalled`` and the
    outcomes' ``reasons``); :meth:`LearningRun.drive` then stops with :class:`Stalled`.
Checkpoints
    :meth:`state` / :meth:`restore` capture everything needed to continue after the last completed update,
    including the random generator, so a resumed run draws the same noise as an uninterrupted one.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

PENALTY = 10.0
UPDATER_PREFIX = "updater_"     # checkpoint arrays of the updater beyond its mean and covariance
COMMANDED = ("q_cmd", "qd_cmd", "qdd_cmd")


class Stalled(RuntimeError):
    """No rollout of an update executed: the run cannot make progress.  ``record`` is its UpdateRecord."""

    def __init__(self, record):
        self.record = record
        super().__init__(f"update {record.update}: no rollout executed, so nothing to learn from; "
                         + "; ".join(record.reasons[:5]) + (" ..." if len(record.reasons) > 5 else ""))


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
    costs: np.ndarray = None  # immediate costs (N,), penalised for refused/failed
    q_cmd: np.ndarray = None    # the commanded (generator's) reference, (N, d): what the learner scores
    qd_cmd: np.ndarray = None
    qdd_cmd: np.ndarray = None
    terms: dict = None          # the task's named cost terms {name: (N,)}, from its Evaluation
    errors: dict = None         # the task's distances {name: float} (m, or rad for joint space)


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
    stalled: bool = False     # the update had explorations but none executed: parameters unchanged
    reasons: list = field(default_factory=list)   # "k<index> <status>: <detail>" of every unexecuted rollout


class LearningRun:
    """Bookkeeping of a run of ``n_updates`` PI2 updates of ``learner`` on ``task``."""

    def __init__(self, learner, task, n_updates=None, penalty=PENALTY, run_id="run", n_rollouts=None, robot=None):
        self.learner = learner
        self.task = task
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

        A :class:`~dmp_learning.tasks.base.Task` (anything with ``evaluate``) gets a
        :class:`~dmp_learning.tasks.base.Rollout` of the executed and the commanded arrays, the whole update in
        one call when the task is ``batched`` and the outcomes' shapes agree (else one by one); its
        :class:`~dmp_learning.tasks.base.Evaluation` fills ``costs``, ``terms`` and ``errors``.  Any other task
        object gets ``task.costs(q, qd_cmd, qdd_cmd)``.  Outcomes that cannot be scored (no commanded
        trajectory, wrong sizes, NaN) become ``failed``.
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
        if callable(getattr(self.task, "evaluate", None)):
            self._evaluate(ready)
            return
        first = (np.shape(ready[0].q), np.shape(ready[0].qd_cmd), np.shape(ready[0].qdd_cmd))
        if len(ready) > 1 and all((np.shape(o.q), np.shape(o.qd_cmd), np.shape(o.qdd_cmd)) == first for o in ready):
            try:                                  # one vectorised call for the whole update
                costs = np.asarray(self.task.costs(np.stack([o.q for o in ready]),
                                                   np.stack([o.qd_cmd for o in ready]),
                                                   np.stack([o.qdd_cmd for o in ready])), dtype=float)
            except ValueError:
                costs = None                      # find out which one is wrong, one by one
            if costs is not None and costs.ndim == 2 and costs.shape[0] == len(ready):
                finite = np.isfinite(costs).all(axis=1)
                for o, c, ok in zip(ready, costs, finite):
                    if ok:
                        o.costs = c
                    else:
                        self._accept(o, c)        # says why
                return
        for o in ready:
            try:
                c = np.asarray(self.task.costs(o.q, o.qd_cmd, o.qdd_cmd), dtype=float)
            except Exception as exc:              # noqa: BLE001 -- a bug in a user's task fails the rollout,
                self._unscorable(o, exc)          # not the run
                continue
            self._accept(o, c)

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
        from ..tasks.base import Rollout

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

    def _evaluate(self, ready):
        """Score outcomes with ``task.evaluate``: batched when the task says so and the shapes agree."""
        task = self.task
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
    def _parts(ev, k, shape):
        """Rollout ``k``'s (or the only rollout's, ``k=None``) terms and errors of an Evaluation."""
        terms, errors = {}, {}
        for name, value in (getattr(ev, "terms", None) or {}).items():
            value = np.asarray(value, dtype=float)
            if value.shape == tuple(shape):
                terms[name] = np.array(value if k is None else value[k])
        for name, value in (getattr(ev, "errors", None) or {}).items():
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

        The updater's ``mean`` and ``covariance`` are stored under those names; any further array of its
        :meth:`state` (CMA-ES's ``C`` and evolution paths) as ``updater_<name>``, and its other values (a step
        size) in the JSON under ``updater``, beside the optimiser's name.
        """
        if self._jobs:
            raise RuntimeError("checkpoints are taken between updates")
        up = self.learner.updater.state()
        policy = self.learner.policy
        arrays = {"mean": up["mean"], "covariance": up["covariance"], "k_co": policy.k_co,
                  "theta0": policy.theta0, "theta0_e": policy.theta0_e, "offset": policy.offset,
                  "offset_e": policy.offset_e, "f_co": self.learner.f_co,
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
                "run_id": self.run_id, "optimizer": self._optimizer(), "updater": extra}
        return arrays, json.dumps(meta)

    def _optimizer(self):
        return getattr(self.learner.config, "optimizer", "pi2")

    def restore(self, arrays, meta_json):
        meta = json.loads(meta_json)
        saved = meta.get("optimizer", "pi2")          # checkpoints written before there was a choice: PI2's
        if saved != self._optimizer():
            raise ValueError(f"optimizer: the checkpoint was written by a {saved!r} run, this run uses "
                             f"{self._optimizer()!r}")
        state = {"mean": arrays["mean"], "covariance": arrays["covariance"], "n_updates": meta["n_updates_done"],
                 "rng": meta["rng"], **meta.get("updater", {})}
        state.update({key[len(UPDATER_PREFIX):]: np.array(value) for key, value in arrays.items()
                      if key.startswith(UPDATER_PREFIX)})
        policy = self.learner.policy
        policy.k_co = np.array(arrays["k_co"])
        if "offset" in arrays:
            for name in ("theta0", "theta0_e", "offset", "offset_e"):
                setattr(policy, name, np.array(arrays[name]))
        else:
            # a checkpoint without the fixed parts: the main layer's as make_policy builds them for its K_co,
            # the second layer the model's own (what a policy held before the fixed parts were stored)
            from ..core.exploration import split_layers
            policy.theta0 = np.array(arrays["theta0"])
            policy.offset = split_layers(policy.dmp, policy.k_co, policy.off_span)[2]
            policy.theta0_e = np.zeros((policy.r, policy.dmp.n_exc))
            policy.offset_e = policy.dmp.theta_e
        self.learner.f_co = np.array(arrays["f_co"])
        self.learner.updater.restore(state)
        self.update = int(meta["update"])
        self.run_id = meta.get("run_id", self.run_id)
        self.noise_free_costs = [float(c) for c in arrays["noise_free_costs"]]
        self.dims = [int(r) for r in arrays["dims"]]

class DmpExecutor:
    """Executes jobs on the DMP itself, without a robot: executed = commanded (the via-point task, Sec. IV-A).

    A job's weights are read as the generator reads them
    (:class:`~dmp_learning.runtime.reference.ReferenceGenerator`): ``theta_e = None`` (or empty) executes the
    model's own second layer (a layer a dual run learned stays in the movement when the strategy does not
    explore it), a ``theta_e`` array replaces it (adding a zero layer of its size to a model without one).
    The jobs of an update are rolled out in one batched :meth:`Dmp.rollout` call per second-layer size.
    ``from_rest`` starts the rollouts at rest instead of the model's ``yd0``.
    """

    def __init__(self, dmp, from_rest=False, worker="dmp"):
        self.dmp = dmp
        self.from_rest = bool(from_rest)
        self.worker = worker
        self._layers = {}

    def _model(self, n_exc):
        """The model with the second layer that weights of ``n_exc`` kernels per joint need; the model itself
        for ``None`` (its own layer)."""
        if n_exc is None:
            return self.dmp
        if n_exc not in self._layers:               # e.g. a model without the dual layer the jobs explore
            self._layers[n_exc] = self.dmp.with_dual_layer(n_exc)
        return self._layers[n_exc]

    def execute(self, jobs):
        outcomes = [None] * len(jobs)
        groups = {}                                 # second-layer size (None: the model's own) -> job indices
        for i, j in enumerate(jobs):
            own = j.theta_e is None or np.size(j.theta_e) == 0      # as the generator reads an empty theta_e
            groups.setdefault(None if own else np.shape(j.theta_e)[-1], []).append(i)
        for n_exc, idx in groups.items():
            dmp = self._model(n_exc)
            theta = np.stack([jobs[i].theta for i in idx])
            theta_e = None if n_exc is None else np.stack([jobs[i].theta_e for i in idx])
            y, yd, ydd = dmp.rollout(theta, theta_e, from_rest=self.from_rest)
            t = dmp.times()
            for k, i in enumerate(idx):
                outcomes[i] = Outcome("ok", worker=self.worker, t=t, q=y[k], qd=yd[k], qdd=ydd[k], q_cmd=y[k],
                                      qd_cmd=yd[k], qdd_cmd=ydd[k])
        return outcomes


class SimExecutor:
    """Executes jobs on an in-process robot: the generator's references (safety gate), then the simulator.

    ``generator`` is a :class:`~dmp_learning.runtime.reference.ReferenceGenerator`, ``simulator`` a
    :class:`~dmp_learning.robot.simulator.ComputedTorqueSim`.  An update's accepted references are simulated
    as one batch of shape (K, N, nv); refused ones become ``refused`` outcomes with the gate's reason.
    """

    def __init__(self, generator, simulator, worker="inprocess"):
        self.generator = generator
        self.simulator = simulator
        self.worker = worker

    def execute(self, jobs, rngs=None):
        """One outcome per job; ``rngs`` (optional) gives each job's rollout its simulator noise stream."""
        from .safety import Refused

        refs = self.generator.references([j.theta for j in jobs], [j.theta_e for j in jobs])
        outcomes = [Outcome("refused", str(r)) if isinstance(r, Refused) else None for r in refs]
        groups = {}
        for i, r in enumerate(refs):
            if not isinstance(r, Refused):
                groups.setdefault((r.t.size, r.t[-1]), []).append(i)
        for idx in groups.values():
            ref = refs[idx[0]]
            streams = {} if rngs is None else {"rngs": [rngs[i] for i in idx]}
            res = self.simulator.run(ref.t, np.stack([refs[i].q for i in idx]), np.stack([refs[i].qd for i in idx]),
                                     np.stack([refs[i].qdd for i in idx]), **streams)
            for k, i in enumerate(idx):
                outcomes[i] = Outcome("ok", worker=self.worker, t=res.t, q=res.q[k], qd=res.qd[k], qdd=res.qdd[k],
                                      effort=res.effort[k], q_cmd=refs[i].q, qd_cmd=refs[i].qd,
                                      qdd_cmd=refs[i].qdd)
        return outcomes


def drive_together(runs, executor, callbacks=None, rngs=None):
    r"""Drive independent :class:`LearningRun`\ s in lockstep: each step, the jobs of every run still going go to
    ``executor.execute`` in one call, so an in-process simulator steps them as one batch (fewer, larger
    Pinocchio calls per control step).  Each run is scored and updated on its own outcomes only.

    ``callbacks[i](record)`` gets run i's update records; ``rngs[i]`` (for a :class:`SimExecutor`) is the noise
    stream of run i's rollouts, so every run draws what it would draw alone.  A run that stalls stops there (the
    others go on); returns ``{i: Stalled}`` for those.
    """
    runs = list(runs)
    callbacks = list(callbacks) if callbacks is not None else [None] * len(runs)
    stalled = {}
    active = [i for i, run in enumerate(runs) if not run.done]
    while active:
        jobs = {i: runs[i].start_update() for i in active}
        flat = [j for i in active for j in jobs[i]]
        owner = [i for i in active for _ in jobs[i]]
        if rngs is None:
            outcomes = list(executor.execute(flat))
        else:
            outcomes = list(executor.execute(flat, rngs=[rngs[i] for i in owner]))
        if len(outcomes) != len(flat):
            raise ValueError(f"executor returned {len(outcomes)} outcomes for {len(flat)} jobs")
        for i in active:
            mine = [(j.id, o) for j, o, k in zip(flat, outcomes, owner) if k == i]
            runs[i].record_many(mine)
            rec = runs[i].finish_update()
            if callbacks[i] is not None:
                callbacks[i](rec)
            if rec.stalled:
                stalled[i] = Stalled(rec)
        active = [i for i in active if i not in stalled and not runs[i].done]
    return stalled


@dataclass
class History:
    """Learning curve of one run: noise-free cost and r after each update (index 0: the initial policy)."""

    cost: np.ndarray
    r: np.ndarray


def learn(learner, task, n_updates=None, n_rollouts=None, callback=None):
    """Run PI2 in-process: :class:`LearningRun` driven by a :class:`DmpExecutor` (each update's K explorations and
    the mean in one batched rollout); ``learner`` is a :class:`~dmp_learning.core.learning.Learner`.

    ``task.costs(y, yd, ydd)`` turns rollouts (..., N, d) into immediate costs (..., N).  ``callback(u, cost)``
    is called for u = 0 .. n_updates with ``cost`` the noise-free cost of the policy after ``u`` updates,
    i.e. ``History.cost[u]``.  Returns a :class:`History` of ``n_updates + 1`` entries.
    """
    run = LearningRun(learner, task, n_updates=n_updates, n_rollouts=n_rollouts)
    report = None if callback is None else (lambda rec: callback(rec.update, rec.noise_free_cost))
    run.drive(DmpExecutor(learner.policy.dmp), report)
    return History(cost=np.array(run.noise_free_costs, dtype=float), r=np.array(run.dims, dtype=int))
