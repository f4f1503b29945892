"""Starting and stopping the package's executables as separate processes (the demo, benchmarks, tests).

Each process gets its own session (so a stop reaches everything it started), its output goes to a log file,
and :meth:`NodeProcess.stop` sends SIGINT, waits, and only then kills.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path


def executable(name):
    """The console script ``name`` next to this Python (a venv) or on PATH."""
    found = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if found is None:
        raise RuntimeError(f"executable {name!r} not found next to {sys.executable} or on PATH")
    return found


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
