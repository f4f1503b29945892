"""Helpers for integration tests that run the real nodes as separate processes over real DDS.

Every run gets its own ROS_DOMAIN_ID, loopback-only discovery and a temporary ROS_HOME; every process a test
starts is stopped by it (SIGINT, then SIGKILL after a grace period) and its exit code is reported.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def ros_env(tmp_path, domain_id):
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_HOME=str(tmp_path / "ros_home"), ROS_LOG_DIR=str(tmp_path / "ros_home" / "log"),
               PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    (tmp_path / "ros_home").mkdir(exist_ok=True)
    return env


def pick_domain_id():
    """A domain unlikely to collide with another test run on this machine (0 and 101+ avoided)."""
    return random.Random(os.getpid() ^ time.monotonic_ns()).randint(1, 100)


class Proc:
    """A node started as its own process, with its output captured to files."""

    def __init__(self, name, args, env, cwd):
        self.name = name
        self.out = Path(cwd) / f"{name}.log"
        self._fh = open(self.out, "w")
        self.popen = subprocess.Popen([str(BIN / args[0]), *args[1:]], env=env, cwd=cwd, stdout=self._fh,
                                      stderr=subprocess.STDOUT, start_new_session=True)

    def log(self):
        if not self._fh.closed:
            self._fh.flush()
        return self.out.read_text()

    def running(self):
        return self.popen.poll() is None

    def wait(self, timeout):
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig=signal.SIGINT, grace=10.0):
        """Stop the process (if still running) and return its exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self._fh.close()
        return self.popen.returncode


def wait_for(predicate, timeout, spin=None, step=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if spin is not None:
            spin(step)
        else:
            time.sleep(step)
        if predicate():
            return True
    return False
