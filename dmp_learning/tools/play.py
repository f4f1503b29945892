"""``dmp-learning play``: a model (fitted or learned) planned to a new start, goal and duration, then written
as a bag and a plot (``--dry-run``) or executed on the arm.

The plan is :func:`dmp_learning.runtime.play.plan`: the model's weights unchanged (both layers), rolled out
from rest, through the same safety gate as learning.  A refused plan prints the gate's reason and moves
nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.dmp import Dmp
from ..runtime import play, safety


@dataclass
class Request:
    """What the user asked for: the raw texts of ``--goal``, ``--goal-xyz``, ``--start`` and the duration."""

    goal: str = None
    goal_xyz: str = None
    frame: str = None
    start: str = None
    tau: float = None


def load_model(path, robot=None, joints=None):
    """``(dmp, robot)``: the model in its robot's joint order, and that robot (``robot`` or the model's own
    ``metadata["robot"]``, else the WAM).  A model for another robot fails with both joint lists."""
    from ..robot.model import load_robot_for_model

    path = Path(path)
    if not path.exists():
        raise ValueError(f"MODEL: {str(path)!r} does not exist (a .yaml or .npz written by fit or the learner)")
    dmp = Dmp.load(path)
    name = robot or dmp.metadata.get("robot") or "wam7"
    arm = load_robot_for_model(name, dmp.joint_names, joints=joints)
    return dmp.reordered(arm.joint_names), arm


def tool_goal(arm, dmp, text, frame=None):
    """Joint goal placing ``frame`` (default the robot's tool frame) at ``text`` = ``x,y,z`` (m, base frame),
    by position IK from the model's own goal, inside the gate's position limits."""
    from ..robot.teach import tool_ik

    try:
        xyz = np.array([float(v) for v in str(text).split(",")])
    except ValueError:
        xyz = np.zeros(0)
    if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
        raise play.PlanError(f"--goal-xyz: expected x,y,z in m, got {text!r}")
    try:
        q = tool_ik(arm, xyz[None, :], dmp.goal, frame=frame, stride=1)[0]
    except ValueError as exc:
        raise play.PlanError(f"--goal-xyz: no joint goal reaches ({text}) m: {exc}") from None
    return q


def make_plan(dmp, arm, request, limits=None, q_now=None):
    """The checked :class:`~dmp_learning.runtime.play.Plan` of ``request``; ``q_now`` (the measured state)
    is the start when ``--start`` is not given, else the model's own start."""
    limits = safety.Limits.from_robot(arm) if limits is None else limits
    names = list(dmp.joint_names)
    if request.goal and request.goal_xyz:
        raise play.PlanError("--goal and --goal-xyz contradict each other: give one of them")
    goal = None
    if request.goal:
        goal = play.with_values(dmp.goal, play.joint_values(request.goal, names, "--goal"), names)
    elif request.goal_xyz:
        goal = tool_goal(arm, dmp, request.goal_xyz, request.frame)
    start = None
    if request.start:
        start = play.with_values(dmp.y0, play.joint_values(request.start, names, "--start"), names)
    elif q_now is not None:
        start = np.asarray(q_now, dtype=float)
    for what, value in (("--goal", goal), ("--start", start)):
        if value is not None:
            _inside(value, limits, what)
    if request.tau is not None and not request.tau > 0:
        raise play.PlanError(f"--tau: expected a positive duration in s, got {request.tau!r}")
    return play.plan(dmp, limits, start=start, goal=goal, tau=request.tau)


def _inside(q, limits, what):
    """PlanError naming the first joint of ``q`` outside the gate's position bounds (margin included)."""
    low, high = limits.position_bounds
    bad = np.flatnonzero((q < low) | (q > high))
    if bad.size:
        j = int(bad[0])
        raise play.PlanError(f"{what}: {limits.joint_names[j]} = {q[j]:.4g} rad is outside the gate's limits "
                             f"[{low[j]:.4g}, {high[j]:.4g}] rad (margin {limits.margin:g} included)")


def describe(p):
    """One line about a plan: duration, samples, start and goal, peak speed."""
    j = int(np.argmax(np.max(np.abs(p.qd), axis=0)))
    return (f"plan: {p.duration:.3f} s, {p.t.size} samples, from ({', '.join(f'{v:.3f}' for v in p.start)}) "
            f"to ({', '.join(f'{v:.3f}' for v in p.goal)}) rad; fastest joint {p.joint_names[j]} at "
            f"{np.max(np.abs(p.qd[:, j])):.3g} rad/s; passed the safety gate")


def write_plan_bag(p, path, stamp_ns=0):
    """The plan as a bag: one ``trajectory_msgs/JointTrajectory`` on ``/plan`` (what the controller gets) and
    its samples as ``sensor_msgs/JointState`` on ``/plan/joint_states`` (stamped at ``stamp_ns`` + t)."""
    from ..bags import types
    from ..bags.writer import BagWriter

    names = list(p.joint_names)
    points = [types.make("trajectory_msgs/msg/JointTrajectoryPoint", positions=np.ascontiguousarray(p.q[i]),
                         velocities=np.ascontiguousarray(p.qd[i]),
                         accelerations=np.ascontiguousarray(p.qdd[i]), effort=np.zeros(0),
                         time_from_start=_duration(p.t[i]))
              for i in range(p.t.size)]
    header = types.make("std_msgs/msg/Header", stamp=types.time_msg(stamp_ns), frame_id="")
    traj = types.make("trajectory_msgs/msg/JointTrajectory", header=header, joint_names=names, points=points)
    with BagWriter(path) as bag:
        bag.write("/plan", "trajectory_msgs/msg/JointTrajectory", traj, stamp_ns)
        for i in range(p.t.size):
            ns = stamp_ns + int(round(p.t[i] * 1e9))
            msg = types.make("sensor_msgs/msg/JointState",
                             header=types.make("std_msgs/msg/Header", stamp=types.time_msg(ns), frame_id=""),
                             name=names, position=np.ascontiguousarray(p.q[i]),
                             velocity=np.ascontiguousarray(p.qd[i]), effort=np.zeros(0))
            bag.write("/plan/joint_states", "sensor_msgs/msg/JointState", msg, ns)
    return Path(path)


def _duration(seconds):
    from ..bags import types

    ns = int(round(seconds * 1e9))
    return types.make("builtin_interfaces/msg/Duration", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def plot_plan(p, path, executed=None):
    """Positions and velocities of the plan per joint (and the executed ``(t, q)`` if given)."""
    from .plots import _plt, _save

    plt = _plt()
    fig, (ax_q, ax_v) = plt.subplots(2, 1, figsize=(10.0, 7.0), sharex=True)
    for j, name in enumerate(p.joint_names):
        line, = ax_q.plot(p.t, p.q[:, j], label=name)
        ax_v.plot(p.t, p.qd[:, j], color=line.get_color())
        if executed is not None:
            ax_q.plot(executed[0], executed[1][:, j], ":", color=line.get_color())
    ax_q.set_ylabel("position (rad)")
    ax_v.set_ylabel("velocity (rad/s)")
    ax_v.set_xlabel("time (s)")
    ax_q.set_title(f"plan: {p.duration:.2f} s" + (" (dotted: executed)" if executed is not None else ""))
    ax_q.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def request_message(dmp, arm, request):
    """The request as the ``player`` node takes it: a JointTrajectory with the goal (and the start) as its
    points and the duration as the last point's ``time_from_start`` (checked here first: a bad request
    fails before anything starts)."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from ..nodes.common import duration_msg

    plan = make_plan(dmp, arm, request)           # every check of --dry-run, from the model's own start
    points = [plan.goal]
    if request.start:
        points.insert(0, plan.start)
    msg = JointTrajectory(joint_names=list(dmp.joint_names))
    msg.points = [JointTrajectoryPoint(positions=[float(v) for v in q]) for q in points]
    msg.points[-1].time_from_start = duration_msg(request.tau or 0.0)
    return msg


def execute(model, robot, request, controller, joint_states, record=None):
    """Run ``request`` on the arm through the ``player`` node's path (in this process): wait for the arm's
    joint states, plan from the measured state, execute on ``controller`` and return its result line.
    ``record``: a bag folder that gets every JointState message on ``joint_states`` meanwhile."""
    import time as _time

    from ..runtime.process_env import configure_dds

    dmp, arm = load_model(model, robot)
    msg = request_message(dmp, arm, request)
    configure_dds()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ..nodes.player import Player
    robot = robot or dmp.metadata.get("robot") or "wam7"          # as load_model chose it
    rclpy.init(args=["play", "--ros-args", "-p", f"model:={model}", "-p", f"robot:={robot}",
                     "-p", f"controller:={controller}", "-p", f"joint_states:={joint_states}"])
    bag = None
    try:
        node = Player()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if record:
            from sensor_msgs.msg import JointState

            from ..bags.writer import BagWriter
            from ..nodes.common import joint_state_qos
            bag = BagWriter(record)
            node.create_subscription(JointState, node.params.joint_states, lambda raw: bag.write_raw(
                "/joint_states", "sensor_msgs/msg/JointState", raw, _time.time_ns()), joint_state_qos(), raw=True)
        task = executor.create_task(node.run(msg))    # it waits for fresh joint states of an arm at rest
        while not task.done():
            executor.spin_once(timeout_sec=0.05)
        ok, code, text = task.result()
        for _ in range(10):                       # the last joint states into the recording
            executor.spin_once(timeout_sec=0.02)
        node.destroy_node()
    finally:
        if bag is not None:
            bag.close()
        rclpy.try_shutdown()
    if not ok:
        raise RuntimeError(f"the arm did not execute the plan: {text} (error code {code})")
    return f"executed on {controller}: SUCCEEDED" + (f"; joint states in {record}" if record else "")
