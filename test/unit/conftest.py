"""The unit tier starts no process and joins no DDS domain: a test here that tries either fails with the reason
(move it to ``integration/``), so ``make test-fast`` stays quick and runs anywhere."""
import multiprocessing.process
import subprocess

import pytest


def _refuse(what):
    def refuse(*_args, **_kwargs):
        raise RuntimeError(f"a unit test must not {what}: move the test to test/integration/")
    return refuse


@pytest.fixture(autouse=True)
def no_processes_no_dds(monkeypatch):
    monkeypatch.setattr(subprocess.Popen, "__init__", _refuse("start a process"))
    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", _refuse("start a process"))
    try:
        import rclpy.context
    except ImportError:
        return
    monkeypatch.setattr(rclpy.context.Context, "init", _refuse("initialise rclpy (DDS)"))
