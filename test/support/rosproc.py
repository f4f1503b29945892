"""Helpers for integration tests that run the real nodes as separate processes over real DDS.

Every run gets its own ROS_DOMAIN_ID, loopback-only discovery and a temporary ROS_HOME; every process a test
starts is stopped by it (SIGINT, then SIGKILL after a grace period) and its exit code is reported.
"""
from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from dmp_learning.runtime.processes import NodeProcess, domains_in_use, pick_domain_id  # noqa: F401 (re-exported)

BIN = Path(sys.executable).parent


def ros_env(tmp_path, domain_id):
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_HOME=str(tmp_path / "ros_home"), ROS_LOG_DIR=str(tmp_path / "ros_home" / "log"),
               PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    (tmp_path / "ros_home").mkdir(exist_ok=True)
    return env


def call_until_answered(client, request, spin, timeout=30.0, resend_after=5.0):
    """``client``'s response to ``request``, sent again every ``resend_after`` s while none came.  A client whose
    service is ready has its requests reach the server, but the server's response to it can still be lost:
    discovery matches the two directions independently.  Only for requests that may be repeated; None when
    nothing answered within ``timeout`` s."""
    deadline = time.monotonic() + timeout
    futures = []
    while time.monotonic() < deadline:
        futures.append(client.call_async(request))
        if wait_for(lambda: any(f.done() for f in futures), min(resend_after, deadline - time.monotonic()), spin):
            return next(f for f in futures if f.done()).result()
    return None


def left_running(root):
    """``{pid: command line}`` of the processes still running with their ROS_HOME under ``root``: what a test
    that used ``root`` as its temporary folder started and did not stop (a ``ros2`` CLI daemon detaches from
    the process group that started it, so stopping that group leaves it behind)."""
    prefix = str(root)
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            home = next((v[len(b"ROS_HOME="):].decode() for v in environ if v.startswith(b"ROS_HOME=")), "")
            if home.startswith(prefix):
                found[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        except (OSError, UnicodeDecodeError):
            continue                                   # gone meanwhile, or not ours to read
    return {pid: cmd for pid, cmd in found.items() if cmd}


class Proc(NodeProcess):
    """A node started as its own process by a test, its output in ``<cwd>/<name>.log``."""

    def __init__(self, name, args, env, cwd):
        super().__init__(name, args, env, Path(cwd) / f"{name}.log", cwd=cwd)


@contextmanager
def client_node(env, name="tester"):
    """An rclpy node of the test process in the run's domain: yields ``(node, spin)``; shut down on exit."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, (lambda dt: ex.spin_once(timeout_sec=dt))
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def run_command(args, env, cwd=None, timeout=120):
    """Run a command to completion in its own process group; CompletedProcess with text output (stdout and
    stderr together).  A command that outlives ``timeout`` is killed with its process group."""
    import os
    import signal
    import subprocess

    proc = subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        out += f"\n[killed after {timeout} s]"
    return subprocess.CompletedProcess(args, proc.returncode, out, "")


def wait_for(predicate, timeout, spin=None, step=0.05):
    """Poll ``predicate`` (spinning ``spin`` if given) until it holds or ``timeout`` s have passed.  The
    timeout only stops a test from hanging; a test asserts the predicate's property, never the time taken."""
    deadline = time.monotonic() + timeout
    while True:
        if spin is not None:
            spin(step)
        else:
            time.sleep(step)
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False


def batch_worker(i, model, env, cwd, sim_args=(), generator_args=()):
    """Worker ``i``: a batch-mode sim in ``/sim<i>`` and its generator ``/generator_<i>`` (start order: sim)."""
    sim = Proc(f"sim{i}", ["sim", "--ros-args", "-r", f"__ns:=/sim{i}", *sim_args], env, cwd)
    return [sim, generator_of(i, model, env, cwd, generator_args)]


def generator_of(i, model, env, cwd, args=(), log_name=None):
    """The generator ``/generator_<i>`` of the batch sim in ``/sim<i>``."""
    return Proc(log_name or f"generator{i}", ["generator", "--ros-args", "-r", f"__node:=generator_{i}",
                                              "-p", f"model:={model}", "-p", f"controller:=/sim{i}", *args], env, cwd)


def taught_model(path, duration=4.0, n_basis=15, rate=50.0, seed=3, robot="wam7", **teach):
    """A DMP fitted to the built-in taught circle of ``duration`` s on ``robot`` (the demo's pipeline, but
    quick)."""
    from dmp_learning.core.demonstration import fit_recording
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration

    arm = load_robot(robot)
    t, q = circle_demonstration(arm, duration=duration, hold=teach.pop("hold", 0.5), seed=seed, **teach)
    fit_recording(t, q, n_basis=n_basis, rate=rate, joint_names=list(arm.joint_names),
                  metadata={"robot": robot}).dmp.save(path)
    return path


def wait_for_workers(env, names, timeout=60):
    """Block until every generator node in ``names`` has announced itself ready on /rollout/workers (so a
    learner started next finds them all); AssertionError naming those that did not."""
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.nodes.generator import ANNOUNCE_QOS
    from dmp_learning.runtime import wire

    ready = set()

    def heard(msg):
        pkt = wire.from_msg(msg)
        if pkt.meta.get("ready") == "1":
            ready.add(pkt.meta.get("name"))

    with client_node(env, "worker_watch") as (node, spin):
        node.create_subscription(Float64MultiArray, "/rollout/workers", heard, ANNOUNCE_QOS)
        ok = wait_for(lambda: set(names) <= ready, timeout, spin)
    assert ok, f"workers {sorted(set(names) - ready)} never announced themselves ready"
