"""BLAS/OpenMP threads of real processes: one per node by default, DMP_LEARNING_BLAS_THREADS, the demo's
--blas-threads; a bad value stops a node in one line (the thread helpers: unit/test_threads.py)."""
import os
import subprocess
import sys

import pytest

from rosproc import BIN
from dmp_learning.runtime.threads import LIBRARY_VARIABLES, VARIABLE

# What OpenBLAS itself says, asked through its C API in a fresh process (numpy's wheels bundle OpenBLAS; an
# installation built on another BLAS has no such library loaded, and the probe prints "none").
PROBE = """
import ctypes, sys
if len(sys.argv) > 1:
    import dmp_learning.nodes.sim                      # what a node's entry point imports first
import numpy
libs = sorted({l.split()[-1] for l in open("/proc/self/maps") if "openblas" in l.lower() and ".so" in l})
if not libs:
    print("none")
else:
    lib = ctypes.CDLL(libs[0])
    get = next((getattr(lib, f) for f in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_",
                                          "openblas_get_num_threads") if hasattr(lib, f)), None)
    print(get() if get else "none")
"""


def openblas_threads(extra_env, node=True):
    env = {k: v for k, v in os.environ.items() if k not in LIBRARY_VARIABLES and k != VARIABLE}
    env.update(extra_env)
    proc = subprocess.run([sys.executable, "-c", PROBE, *(["node"] if node else [])], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.strip()
    if out == "none":
        pytest.skip("numpy here does not run on OpenBLAS: its thread count cannot be read")
    return int(out)


def test_a_node_process_runs_one_blas_thread_unless_told_otherwise():
    library_default = openblas_threads({}, node=False)          # plain numpy: the library's own choice
    assert openblas_threads({}) == 1
    assert openblas_threads({VARIABLE: "2"}) == 2
    assert openblas_threads({VARIABLE: "2", "OPENBLAS_NUM_THREADS": "1"}) == 2    # ours wins when set
    assert openblas_threads({"OPENBLAS_NUM_THREADS": "2"}) == 2                    # the user's stands otherwise
    assert openblas_threads({VARIABLE: "0"}) == library_default


def test_a_bad_value_stops_a_node_in_one_line(tmp_path):
    env = dict(os.environ, **{VARIABLE: "many"})
    proc = subprocess.run([str(BIN / "sim")], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert VARIABLE in proc.stderr and "'many'" in proc.stderr


def test_the_demo_gives_its_processes_the_thread_count(tmp_path, monkeypatch):
    from dmp_learning.tools import demo

    envs = []

    class FirstProcess:                          # the demo's first child: its environment, then stop there
        def __init__(self, name, args, env, log_path):
            envs.append(env)
            raise RuntimeError("stopped at the first process")

    monkeypatch.setattr(demo, "NodeProcess", FirstProcess)
    for n in (3, 0):
        with pytest.raises(RuntimeError, match="stopped at the first process"):
            demo.run(tmp_path / f"demo{n}", n_updates=1, blas_threads=n, echo=lambda *_: None)
    assert envs[0][VARIABLE] == "3" and all(envs[0][v] == "3" for v in LIBRARY_VARIABLES)
    assert envs[1][VARIABLE] == "0"
    proc = subprocess.run([str(BIN / "dmp-learning"), "demo", "--blas-threads", "-1", "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--blas-threads" in proc.stderr and "'-1'" in proc.stderr, proc.stderr
