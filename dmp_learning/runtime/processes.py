"""Starting and stopping the package's executables as separate processes (the demo, benchmarks, tests), each
run in a DDS domain of its own.

Each process gets its own session (so a stop reaches everything it started), its output goes to a log file,
and :meth:`NodeProcess.stop` sends SIGINT, waits, and only then kills.
"""
from __future__ import annotations

import fcntl
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def executable(name):
    """The console script ``name`` next to this Python (a venv) or on PATH."""
    found = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if found is None:
        raise RuntimeError(f"executable {name!r} not found next to {sys.executable} or on PATH")
    return found


_DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "dmp_learning-ros-domains"
_held_domain = None       # (domain id, open lock file) of the run going on now in this process


def domains_in_use():
    """DDS domains with a participant on this host now, from the UDP ports bound (Linux ``/proc/net/udp``).

    RTPS gives participant i of domain d the unicast ports 7400 + 250 d + 10 + 2 i and + 11, whatever the
    vendor or the process (another clone's tests, ``make demo``, a benchmark).  Empty where /proc is missing.
    """
    used = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            port = int(line.split()[1].rsplit(":", 1)[1], 16)
            domain, offset = divmod(port - 7400, 250)
            if port >= 7400 and offset >= 10:
                used.add(domain)
    return used


def pick_domain_id():
    """A DDS domain (1-100) that no other run on this machine (a test, the demo, a benchmark) uses meanwhile.

    Random domains alone collided: with several suites or demos on one machine, two or three domains are busy
    at any moment, and a stranger's workers or simulators then joined ours.  A domain is taken only if no
    participant on this host has bound its ports and an exclusive lock on
    ``<tmp>/dmp_learning-ros-domains/<id>.lock`` is free; the lock is held until this process picks its next
    domain (a test's previous processes are stopped by then) or exits.
    """
    global _held_domain
    if _held_domain is not None:
        _held_domain[1].close()                      # closing the file releases its lock
        _held_domain = None
    _DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    busy = domains_in_use()
    candidates = [d for d in range(1, 101) if d not in busy]
    random.Random(os.getpid() ^ time.monotonic_ns()).shuffle(candidates)
    for domain in candidates:
        lock = open(_DOMAIN_LOCK_DIR / f"{domain}.lock", "a")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _held_domain = (domain, lock)
        return domain
    raise RuntimeError("every DDS domain from 1 to 100 is in use on this machine; set ROS_DOMAIN_ID to share one")


class NodeProcess:
    """One executable run as its own process, output captured in ``log_path``."""

    def __init__(self, name, args, env, log_path, cwd=None):
        self.name = name
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "w")
        self.popen = subprocess.Popen([executable(args[0]), *args[1:]], env=env, cwd=cwd, stdout=self._log,
                                      stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def pid(self):
        return self.popen.pid

    def running(self):
        return self.popen.poll() is None

    def wait(self, timeout=None):
        """Exit code, or None if still running after ``timeout`` s."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def log(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, sig=signal.SIGINT, grace=10.0):
        """Stop the process (if still running) and return its exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self._log.close()
        return self.popen.returncode


def batch_worker_commands(i, model, namespace=None, sim_args=(), generator_args=()):
    """The two processes of batch worker ``i`` as ``[(name, args), (name, args)]``, sim first: a batch-mode
    ``sim`` in ``namespace`` (default ``/sim<i>``) and its generator, node ``generator_<i>``, which drives that
    sim (``controller:=<namespace>``) and announces itself to the learner on ``rollout/workers``."""
    ns = namespace or f"/sim{i}"
    return [(ns.strip("/").replace("/", "_"), ["sim", "--ros-args", "-r", f"__ns:={ns}", *sim_args]),
            (f"generator_{i}", ["generator", "--ros-args", "-r", f"__node:=generator_{i}", "-p", f"model:={model}",
                                "-p", f"controller:={ns}", *generator_args])]
