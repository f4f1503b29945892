"""What the benchmark scripts share: an isolated DDS set-up, starting/stopping our executables (one at a time,
or a batch worker: a batch-mode sim and the generator that drives it) and reading a process's processor time."""
from __future__ import annotations

import os
from pathlib import Path

from dmp_learning.runtime.process_env import configure_dds
from dmp_learning.runtime.processes import NodeProcess, batch_worker_commands, pick_domain_id


def isolated_env(tmp):
    """Environment for the benchmark's processes (own domain, loopback discovery, ROS_HOME in ``tmp``); this
    process gets the same DDS configuration, since it plays a node too."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(pick_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_HOME=str(Path(tmp) / "ros"))
    configure_dds(env)
    configure_dds(os.environ)
    return env


def start(args, env, logdir, name=None):
    """One of our executables as its own process, logging to ``logdir/<name>.log``."""
    name = name or args[0]
    return NodeProcess(name, args, env, Path(logdir) / f"{name}.log")


def stop(proc):
    return proc.stop(grace=30.0)


def start_batch_worker(i, model, env, logdir, namespace=None, suffix=""):
    """Batch worker ``i``: a sim in ``namespace`` (default ``/sim<i>``) and the generator ``generator_<i>`` driving
    it, started in that order; their logs are ``<name><suffix>.log``.  Returns the two processes."""
    procs = []
    try:
        for name, args in batch_worker_commands(i, model, namespace):
            procs.append(start(args, env, logdir, name + suffix))
    except BaseException:
        for p in procs:
            stop(p)
        raise
    return procs


def cpu_seconds(pid):
    """Processor time (s) used so far by every thread of process ``pid`` (``/proc/<pid>/task/*/schedstat``,
    nanoseconds): what it used, however busy the machine is with other work."""
    total = 0
    for stat in Path(f"/proc/{pid}/task").glob("*/schedstat"):
        try:
            total += int(stat.read_text().split()[0])
        except (OSError, ValueError, IndexError):      # a thread that ended meanwhile
            pass
    return total * 1e-9
