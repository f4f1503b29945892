"""Executors: run a learning run's jobs in-process, and drive several runs in lockstep (ROS-free).

An executor is any object with ``execute(jobs) -> outcomes``: one :class:`~dmp_learning.runtime.jobs.Outcome` per
:class:`~dmp_learning.runtime.jobs.Job`, in order.  It fills the executed trajectory and the *commanded* one
(``q_cmd``, ``qd_cmd``, ``qdd_cmd``: what the generator sent).  The in-process executors here run an update's
jobs as one batch: one batched DMP rollout (:class:`DmpExecutor`), or the generator's references and one batched
call of the simulator (:class:`SimExecutor`).  :func:`drive_together` steps several runs with one executor call
per step; :meth:`~dmp_learning.runtime.run.LearningRun.drive` is its form for one run.
"""
from __future__ import annotations

import numpy as np

from .jobs import Outcome, Stalled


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
