"""The task interface: what a learning run asks of a task, and what it hands it (ROS-free).

A *task* turns one executed rollout into immediate costs, one per timestep of the DMP's grid, which PI2 sums
into costs-to-go.  It sees the rollout as a :class:`Rollout`: the times, the executed joint trajectory (what
the robot did: ``q``, ``qd``, ``qdd``), the commanded one (what the generator sent: ``q_cmd``, ``qd_cmd``,
``qdd_cmd``) and the robot model for kinematics.  It answers with an :class:`Evaluation`: the costs, their
breakdown into named terms (logged with every rollout and shown by ``dmp-learning analyse``), and the
distances a user thinks in (the tool's distance from a via-point or from the target path, in metres).

Batches
    The learning run hands the executed rollouts of an update to :meth:`Task.evaluate` together when they
    share a shape: every array then has a leading rollout axis, ``(K, N, d)`` instead of ``(N, d)``, and the
    evaluation's arrays have the same leading axis (``costs`` ``(K, N)``, each term ``(K, N)``, each error
    ``(K,)``).  A task written for one rollout at a time sets ``batched = False`` and is called once per
    rollout.

Building a task
    The learner builds its task once, from the parameter ``task`` (a built-in name, or
    ``package.module:Name`` for a class of the user's own) and the task's settings (``task_params`` or the
    YAML file ``task_file``), with :meth:`Task.from_params`, given a :class:`TaskContext`: the robot, the model
    being learned, its time grid and its initial motion (the noise-free rollout the robot executes before any
    learning).  See :func:`dmp_learning.tasks.make_task`.

Example (a task of one's own: keep the tool high, penalise the commanded accelerations)::

    import numpy as np
    from dmp_learning.robot.model import forward_kinematics
    from dmp_learning.tasks.base import Evaluation, Task

    class KeepHigh(Task):
        name = "keep_high"

        def __init__(self, robot, height=0.5, accel_weight=1e-3):
            self.robot, self.height, self.accel_weight = robot, float(height), float(accel_weight)

        @classmethod
        def from_params(cls, context, **params):
            return cls(context.robot, **params)

        def evaluate(self, rollout):
            z = forward_kinematics(self.robot, rollout.q)[..., 2]
            low = np.maximum(self.height - z, 0.0)
            terms = {"height": 1e4 * low**2, "accel": self.accel_weight * np.sum(rollout.qdd_cmd**2, axis=-1)}
            return Evaluation.of(terms, errors={"max below": low.max(axis=-1)})

With it in ``my_tasks.py`` on ``PYTHONPATH``: ``ros2 run dmp_learning learner --ros-args -p
task:=my_tasks:KeepHigh -p task_params:=height=0.6``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Rollout:
    """One executed rollout (or a batch: every array with a leading rollout axis K).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times (s) of the DMP's grid, from 0.
    q, qd, qdd : ndarray, shape (N, d) or (K, N, d)
        Executed joint positions (rad), velocities and accelerations: what the robot did.  ``qd`` and ``qdd``
        may be None where the robot reports positions only.
    q_cmd, qd_cmd, qdd_cmd : ndarray, shape of ``q``
        The commanded reference (the generator's DMP rollout after the safety gate).
    robot : RobotModel or None
        Kinematics of the robot (:func:`dmp_learning.robot.model.forward_kinematics`); None for a task without
        a robot (the planar via-point arm of Fig. 4).
    joint_names : list of str
        The joints of the columns, in order.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray = None
    qdd: np.ndarray = None
    q_cmd: np.ndarray = None
    qd_cmd: np.ndarray = None
    qdd_cmd: np.ndarray = None
    robot: object = None
    joint_names: list = field(default_factory=list)

    @property
    def batched(self):
        return np.ndim(self.q) == 3


@dataclass
class Evaluation:
    """A task's answer for a rollout (or a batch, with the rollout axis first).

    Attributes
    ----------
    costs : ndarray, shape (N,) or (K, N)
        Immediate cost per timestep; the sum of ``terms``.
    terms : dict of str -> ndarray of the shape of ``costs``
        The cost broken down into named, already weighted terms (``{"track": ..., "accel": ...}``).
    errors : dict of str -> float or ndarray (K,)
        Distances in metres (for a joint-space task: radians, with ``" (rad)"`` in the name), e.g.
        ``{"via 1": 0.004, "goal": 0.001}`` or ``{"rms": ..., "max": ...}``: what summaries and ``analyse``
        report in mm next to the cost.

    ``terms`` and ``errors`` are None in the evaluation of a :class:`CostsTask`, which has neither.
    """

    costs: np.ndarray
    terms: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)

    @classmethod
    def of(cls, terms, errors=None):
        """The evaluation whose costs are the sum of ``terms`` (a non-empty dict of equally shaped arrays)."""
        if not terms:
            raise ValueError("terms must hold at least one cost term")
        arrays = {name: np.asarray(value, dtype=float) for name, value in terms.items()}
        costs = sum(arrays.values())
        return cls(costs=np.asarray(costs, dtype=float), terms=arrays, errors=dict(errors or {}))


@dataclass
class TaskContext:
    """What a task may be built from (:meth:`Task.from_params`).

    Attributes
    ----------
    robot : RobotModel or None
        The robot the rollouts run on.
    dmp : Dmp or None
        The model being learned (its grid: ``dmp.times()``; its joints: ``dmp.joint_names``).
    times : ndarray, shape (N,)
        The DMP's time grid (s).
    q_initial : ndarray, shape (N, d)
        The initial motion: the model's noise-free rollout from rest, as the generator sends it.
    joint_names : list of str
    """

    robot: object = None
    dmp: object = None
    times: np.ndarray = None
    q_initial: np.ndarray = None
    joint_names: list = field(default_factory=list)

    @classmethod
    def from_dmp(cls, dmp, robot=None):
        """The context of learning ``dmp`` on ``robot``: its grid and its noise-free rollout from rest."""
        y, _, _ = dmp.rollout(from_rest=True)
        return cls(robot=robot, dmp=dmp, times=dmp.times(), q_initial=y, joint_names=list(dmp.joint_names))


class Task:
    """Base class of tasks: subclasses implement :meth:`evaluate` (and usually :meth:`from_params`).

    Class attributes
    ----------------
    name : str
        What logs and summaries call the task.
    batched : bool
        Whether :meth:`evaluate` takes a batch (arrays with a leading rollout axis); default True.
    """

    name = "task"
    batched = True

    @classmethod
    def from_params(cls, context, **params):
        """The task for ``context`` (a :class:`TaskContext`) with the user's settings ``params``.

        The default passes the settings to the constructor.  Raise ``ValueError`` with a one-line message
        naming the setting for bad settings.
        """
        return cls(**params)

    def evaluate(self, rollout):
        """The :class:`Evaluation` of a :class:`Rollout` (or of a batch of them)."""
        raise NotImplementedError

    def costs(self, y, yd, ydd):
        """Immediate costs of rollouts whose executed and commanded motion are the same (``y, yd, ydd``)."""
        return self.evaluate(Rollout(t=None, q=y, qd=yd, qdd=ydd, q_cmd=y, qd_cmd=yd, qdd_cmd=ydd)).costs

    def describe(self):
        """One line for logs and summaries."""
        return self.name


class CostsTask(Task):
    """The task of an object that only gives immediate costs, ``source.costs(y, yd, ydd) -> (..., N)``.

    A learning run adapts such an object once, when it is built (:func:`as_task`), so that it scores every task
    the same way, with :meth:`evaluate`.  The costs are those of the executed positions ``q`` and the commanded
    velocities and accelerations (``qd_cmd``, ``qdd_cmd``), a batch in one call; the evaluation carries no terms
    and no distances (None: nothing to log).
    """

    batched = True           # ``costs`` takes arrays with a leading rollout axis, as Task.costs does

    def __init__(self, source):
        self.source = source
        self.name = str(getattr(source, "name", type(source).__name__))

    def evaluate(self, rollout):
        return Evaluation(costs=self.source.costs(rollout.q, rollout.qd_cmd, rollout.qdd_cmd), terms=None,
                          errors=None)

    def describe(self):
        describe = getattr(self.source, "describe", None)
        return describe() if callable(describe) else self.name


def as_task(task):
    """``task`` itself if it has ``evaluate``, else a :class:`CostsTask` of it if it has ``costs``."""
    if callable(getattr(task, "evaluate", None)):
        return task
    if callable(getattr(task, "costs", None)):
        return CostsTask(task)
    raise ValueError(f"task: expected a Task (with evaluate(rollout)) or an object with costs(y, yd, ydd), "
                     f"got {type(task).__name__}")
