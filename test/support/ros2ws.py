"""The package built by ``colcon build`` into a temporary workspace, and the real ``ros2`` CLI, for tests that
use dmp_learning the way a Jazzy user does (``ros2 run``, ``ros2 param``, ``ros2 launch``).

The fixtures are in conftest.py: ``colcon_workspace`` (built once per test run; needs only colcon) and
``ros2_workspace`` (the same workspace, skipped with the reason where the ros2 CLI is not installed).
Processes are started in their own session and stopped by process group (``ros2 run`` does not pass SIGINT
on to the node it started).
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from dmp_learning.runtime.processes import NodeProcess
from rosproc import pick_domain_id, ros_env, run_command

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
ROS2_TOOLS = REPO.parent / "shared" / "ros2-tools"
# the nodes' shared modules, not nodes: start-up and parameters, topic names and QoS, controller messages
SHARED_MODULES = ("__init__", "common", "topics", "controller")
NODE_MODULES = sorted(p.stem for p in (REPO / "dmp_learning" / "nodes").glob("*.py") if p.stem not in SHARED_MODULES)
# Nodes still being converted to the PARAMETERS table (nodes/common.py).  Tests mark them as strict xfails:
# once a node passes, the test fails ("XPASS(strict)") until its name is removed here.
PENDING = set()

ISOLATION = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_HOME", "ROS_LOG_DIR", "PYTHONUNBUFFERED")


def node_modules():
    """Every node module as a pytest parameter; those in PENDING as strict xfails."""
    import pytest

    return [pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=f"{m}: PARAMETERS table not yet written"))
            if m in PENDING else m for m in NODE_MODULES]


WHY_NO_ROS2 = (f"the ros2 CLI is not installed: on a clone without {ROS2_TOOLS} (a user's machine) these tests "
               f"cannot run; in CI `make venv` installs it from there ({ROS2_TOOLS}/install.sh)")


def node_class(module):
    """The one rclpy Node subclass a node module defines; AssertionError if it has no PARAMETERS table."""
    import importlib

    from rclpy.node import Node

    mod = importlib.import_module(f"dmp_learning.nodes.{module}")
    classes = [c for c in vars(mod).values()
               if isinstance(c, type) and issubclass(c, Node) and c.__module__ == mod.__name__]
    assert len(classes) == 1, f"{module}: expected one Node subclass, found {[c.__name__ for c in classes]}"
    cls = classes[0]
    assert getattr(cls, "PARAMETERS", None), f"{module}: {cls.__name__} has no PARAMETERS table (nodes/common.py)"
    return cls


def source_files():
    """What a clone of the repository holds (tracked and new, not ignored files), relative to REPO."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                             capture_output=True, check=True, timeout=60).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return [Path(p.decode()) for p in out.split(b"\0") if p and (REPO / p.decode()).is_file()]


class Workspace:
    """``root/src/dmp_learning`` built into ``root/install``; ``env`` is the environment after
    ``. install/setup.bash`` (with the venv first on PATH and in AMENT_PREFIX_PATH, as for a PyPI install)."""

    def __init__(self, root):
        self.root = Path(root)
        self.install = self.root / "install"
        self.env = None

    def build(self):
        src = self.root / "src" / "dmp_learning"
        files = source_files()
        if files is None:                                            # not a git checkout: copy the folder
            shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
                ".git", ".venv*", "build", "install", "log", "output", "__pycache__", "*.egg-info"))
        else:
            for rel in files:
                (src / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(REPO / rel, src / rel)
        base = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
        proc = subprocess.run([str(BIN / "colcon"), "build", "--base-paths", "src"], cwd=self.root, env=base,
                              capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            raise RuntimeError(f"colcon build failed:\n{proc.stdout}\n{proc.stderr}")
        return self.load()

    def load(self):
        """The environment of an install space already built: ``env`` after ``. install/setup.bash``."""
        base = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
        base["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, base.get("AMENT_PREFIX_PATH")) if p)
        out = subprocess.run(["bash", "-c", f". {self.install}/setup.bash && env -0"], env=base,
                             capture_output=True, check=True, timeout=60).stdout
        self.env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
        return self

    @classmethod
    def built_once(cls, tmp_path_factory, name="colcon_ws"):
        """The workspace of this test run, built once however many processes run the tests.

        Alone, pytest builds it in its own temporary folder.  Under pytest-xdist every worker process has
        fixtures of its own, so the first worker that needs it builds it in the run's common temporary folder
        while holding a lock, and the others wait for that lock and load what it built (a build that failed is
        tried again)."""
        if "PYTEST_XDIST_WORKER" not in os.environ:
            return cls(tmp_path_factory.mktemp(name)).build()
        import fcntl

        root = tmp_path_factory.getbasetemp().parent / name          # shared by the workers of this run only
        root.mkdir(exist_ok=True)
        with open(root.parent / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)                          # released when the file is closed
            done = root / "built"
            if done.exists():
                return cls(root).load()
            ws = cls(root).build()
            done.write_text("colcon build succeeded\n")
            return ws

    def ros2_path(self):
        """The ros2 command this workspace's environment finds, or None."""
        return shutil.which("ros2", path=self.env["PATH"])

    def ros_env(self, tmp_path, domain_id=None):
        """The workspace's environment, isolated for one test: own ROS_DOMAIN_ID, loopback discovery, ROS_HOME
        and ROS_LOG_DIR in ``tmp_path``."""
        isolated = ros_env(Path(tmp_path), pick_domain_id() if domain_id is None else domain_id)
        env = dict(self.env, **{k: isolated[k] for k in ISOLATION})
        env.pop("ROS_LOCALHOST_ONLY", None)
        return env

    def run(self, args, env, timeout=120, cwd=None):
        """Run a command (``["ros2", "param", "get", ...]``) to completion (:func:`rosproc.run_command`)."""
        return run_command(args, env, cwd, timeout)

    def start(self, name, args, env, cwd):
        """Start ``args`` (e.g. ``["ros2", "run", "dmp_learning", "recorder", ...]`` or ``["ros2", "launch",
        ...]``) in its own process group, output in ``cwd/<name>.log``; stop it with ``.stop()``."""
        return GroupProcess(name, args, env, Path(cwd) / f"{name}.log", cwd=cwd)


class GroupProcess(NodeProcess):
    """A process whose stop signal goes to its whole process group (``ros2 run`` / ``ros2 launch`` and the
    nodes they started)."""

    def stop(self, sig=signal.SIGINT, grace=15.0):
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, sig)
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
            except ProcessLookupError:
                self.popen.wait()
        else:
            try:                                       # the leader is gone: nothing of its group may stay
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self._log.close()
        return self.popen.returncode
