"""What the learner node builds from its parameters, without ROS: the checks of its text parameters, the
learner, the task, resuming from a checkpoint and the run's configuration record (the bag's first entry)."""
from __future__ import annotations

import numpy as np

from ..core.learning import LearnConfig, Learner
from .checkpoint import load_checkpoint, logged_outcomes


def coordination_value(value):
    """``coordination``: none, cmu, model or a positive integer r."""
    value = str(value).strip()
    if value in ("none", "cmu", "model"):
        return value
    if value.isdigit() and int(value) >= 1:
        return int(value)
    raise ValueError(f"expected none, cmu, model or a positive integer r, got {value!r}")


def task_spec(value):
    """The form of a task name (whether it exists is checked when the task is built)."""
    value = str(value).strip()
    name, sep, attr = value.partition(":")
    if name.replace(".", "_").isidentifier() and (not sep or attr.isidentifier()):
        return value
    raise ValueError(f"expected a built-in task name (circle, viapoint, track, external) or package.module:Name, "
                     f"got {value!r}")


def floor_value(value):
    """``floor``: a negative value means the default (1 % of the initial variance)."""
    return None if float(value) < 0 else float(value)


def load_model(model, robot_arg):
    """The model file's DMP in the robot's joint order (as every generator's), and the robot, its other joints
    (a gripper's) locked."""
    from ..core.dmp import Dmp
    from ..robot.model import load_robot_for_model

    dmp = Dmp.load(model)
    robot = load_robot_for_model(robot_arg, dmp.joint_names)
    return dmp.reordered(robot.joint_names), robot


def make_learner(dmp, p):
    """The optimiser on ``dmp`` with the settings ``p`` (the node's parameters); ``coordination: model`` takes
    K_co from the model's metadata.  ValueError names what is wrong."""
    raw = dict(optimizer=p.optimizer, strategy=p.strategy, n_explore=p.n_explore, variance=p.variance,
               eliteness=p.eliteness, cma=p.cma, decay=p.decay, floor=floor_value(p.floor), eta=p.eta, alpha=p.alpha,
               r_min=p.r_min, n_updates=p.n_updates, n_rollouts=p.n_rollouts, seed=p.seed,
               coordination=p.coordination, off_span=p.off_span)
    k_co = None
    if p.coordination == "model":
        if "k_co" not in dmp.metadata:
            raise ValueError(f"coordination=model but {p.model} holds no k_co (use fit --coordination R)")
        k_co = np.array(dmp.metadata["k_co"], dtype=float)
        raw["coordination"] = k_co.shape[1]
    return Learner(dmp, LearnConfig(**raw), k_co=k_co)


def make_task(dmp, robot, p):
    """The task named by ``p.task``, with its settings (``task_file``, then ``task_params`` over it):
    ``(task, settings)``."""
    from ..tasks import make_task as build, task_settings
    from ..tasks.base import TaskContext

    settings = task_settings(p.task_params, p.task_file)
    return build(p.task, TaskContext.from_dmp(dmp, robot), settings), settings


def resume(output, run, n_dof):
    """Create ``output``; if it holds a checkpoint, continue ``run`` from it.  Returns ``(resumed, logged,
    first)``: whether it did, the rollouts of the interrupted update logged before the crash (not executed
    again), and the first update's noise-free outcome."""
    output.mkdir(parents=True, exist_ok=True)
    ckpt = output / "checkpoint.npz"
    if not ckpt.exists():
        return False, {}, None
    load_checkpoint(ckpt, run)
    logged = logged_outcomes(output, run.update, n_dof)
    first = logged_outcomes(output, 0, n_dof).get(run.learner.config.n_rollouts)
    return True, logged, None if first is None else first[1]


def run_config(p, robot_name, settings, task, cfg, dmp, resumed_at):
    """The run's configuration, written first into its rollouts bag."""
    return {"model": str(p.model), "robot": robot_name, "task": p.task, "task_settings": settings,
            "task_description": task.describe(), **cfg.to_dict(), "coordination_param": str(p.coordination),
            "workers": list(p.workers), "rollout_timeout": p.rollout_timeout, "max_attempts": p.max_attempts,
            "max_in_flight": p.max_in_flight, "rollout_record": p.rollout_record, "resumed_at_update": resumed_at,
            "joint_names": list(dmp.joint_names), "dt": dmp.dt, "n_steps": dmp.n_steps}
