"""BLAS threads per process: the whole demo and a learning run with each node on one BLAS/OpenMP thread (the
default) and with the libraries' own choice (one thread per core in every process), in one run.

For each thread setting (``--threads``, default ``0,1``; 0 is the libraries' own choice), in alternation and
``--reps`` times (so that a slow spell of a shared machine hits both):

1. ``dmp-learning demo --blas-threads N`` (``--demo-updates``, default the demo's own 130; 0 skips it): wall
   time of the whole demo and of its learning phase (from the learner's first log line to its last).
2. A learning run: the learner and two batch workers (sim + generator each, as in the demo) on the built-in
   20 s, 500 Hz circle model for ``--updates`` updates (default 20) of 10 rollouts: wall time and s per update.

Each row also gives the CPU time (user + system) of every process the run started, from the kernel's
accounting of waited-for children, and the load average of the machine before and after it (other processes
share the cores).

Usage: python benchmarks/bench_threads.py [--threads 0,1] [--reps 1] [--demo-updates 130] [--updates 20]
       [--out output/bench]
"""
from __future__ import annotations

import argparse
import datetime
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent

from nodes import isolated_env, start, start_batch_worker, stop  # noqa: E402  (benchmarks/nodes.py)

from dmp_learning.runtime.threads import LIBRARY_VARIABLES, VARIABLE, child_env  # noqa: E402
from dmp_learning.tools.demo import DEFAULT_UPDATES  # noqa: E402

N_WORKERS, N_ROLLOUTS = 2, 10


def env_for(threads, base):
    """The environment of every process of one run: ``threads`` BLAS threads each (0: the libraries' own,
    with none of their variables set, as on a machine where nobody set them)."""
    if threads:
        return child_env(threads, base)
    env = {k: v for k, v in base.items() if k not in LIBRARY_VARIABLES}
    env[VARIABLE] = "0"
    return env


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


STAMP = re.compile(r"\[(\d+\.\d+)\] \[learner\]")


def learner_span(log):
    """s from the learner's first log line to its last (its learning, without its start-up)."""
    stamps = [float(m.group(1)) for m in STAMP.finditer(Path(log).read_text(errors="replace"))]
    return stamps[-1] - stamps[0] if len(stamps) > 1 else float("nan")


def run_demo(threads, updates, tmp):
    out = tmp / f"demo_{threads}_{time.monotonic_ns()}"
    env = env_for(threads, os.environ)
    env.pop("ROS_DOMAIN_ID", None)                   # the demo picks a free domain itself
    cpu0, load0, t0 = children_cpu(), os.getloadavg()[0], time.perf_counter()
    proc = subprocess.run([str(BIN / "dmp-learning"), "demo", "--blas-threads", str(threads), "--out", str(out),
                           *(["--updates", str(updates)] if updates else [])], env=env, capture_output=True,
                          text=True, timeout=7200)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"the demo failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return {"wall": wall, "learning": learner_span(out / "logs" / "learner.log"), "cpu": children_cpu() - cpu0,
            "load": (load0, os.getloadavg()[0]), "updates": updates or DEFAULT_UPDATES}


def run_learning(threads, updates, model, tmp):
    base = isolated_env(tmp / f"ros_{threads}_{time.monotonic_ns()}")
    env = env_for(threads, base)
    logs = Path(tempfile.mkdtemp(prefix=f"threads{threads}_", dir=tmp))
    procs = []
    cpu0, load0 = children_cpu(), os.getloadavg()[0]
    try:
        for i in range(1, N_WORKERS + 1):
            procs += start_batch_worker(i, model, env, logs)
        t0 = time.perf_counter()
        in_flight = -(-(N_ROLLOUTS + 1) // N_WORKERS)          # as the demo: each worker's share, one batch
        learner = start(["learner", "--ros-args", "-p", f"model:={model}", "-p", f"n_updates:={updates}",
                         "-p", f"n_rollouts:={N_ROLLOUTS}", "-p", f"max_in_flight:={in_flight}",
                         "-p", f"output:={logs / 'run'}"], env, logs)
        procs.append(learner)
        code = learner.wait(timeout=7200)
        wall = time.perf_counter() - t0
    finally:
        codes = [stop(p) for p in reversed(procs)]
    if code != 0 or any(codes):
        raise RuntimeError(f"the learning run failed: exit codes {codes} (logs in {logs})")
    return {"wall": wall, "learning": learner_span(logs / "learner.log"), "cpu": children_cpu() - cpu0,
            "load": (load0, os.getloadavg()[0]), "updates": updates}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", default="0,1", help="comma-separated BLAS thread counts (0: the libraries' own)")
    ap.add_argument("--reps", type=int, default=1, help="runs of each setting, in alternation (default 1)")
    ap.add_argument("--demo-updates", type=int, default=None,
                    help="updates of each demo (default: the demo's own, 130); 0 skips the demo")
    ap.add_argument("--updates", type=int, default=20, help="updates of each learning run (default 20; 0 skips it)")
    ap.add_argument("--out", default="output/bench")
    args = ap.parse_args(argv)
    try:
        settings = [int(t) for t in args.threads.split(",") if t.strip()]
    except ValueError:
        settings = []
    if not settings or min(settings) < 0:
        ap.error(f"--threads: expected comma-separated whole numbers >= 0, got {args.threads!r}")
    if args.reps < 1 or args.updates < 0 or (args.demo_updates or 0) < 0:
        ap.error("--reps must be >= 1, --updates and --demo-updates >= 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bench_threads_"))
    model = tmp / "circle.yaml"
    from dmp_learning.robot.model import load_robot
    from dmp_learning.tools.experiments.circle_bench import builtin_dmp
    builtin_dmp(load_robot("wam7"), rate=500.0).save(model)

    rows = []                                         # (what, threads, rep, result)
    for rep in range(args.reps):
        order = settings if rep % 2 == 0 else settings[::-1]
        for what in ("demo", "learning"):
            if (what == "demo" and args.demo_updates == 0) or (what == "learning" and args.updates == 0):
                continue
            for n in order:
                result = run_demo(n, args.demo_updates, tmp) if what == "demo" else \
                    run_learning(n, args.updates, model, tmp)
                rows.append((what, n, rep, result))
                print(f"{what}, {n or 'library'} threads, rep {rep + 1}: {result['wall']:.1f} s wall, "
                      f"{result['cpu']:.1f} s CPU, load {result['load'][0]:.1f} -> {result['load'][1]:.1f}",
                      flush=True)

    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    label = lambda n: f"{n}" if n else f"libraries' own ({os.cpu_count()} per process here)"
    lines = [f"# BLAS threads per process ({datetime.datetime.now().isoformat(timespec='seconds')}, {cpu}, "
             f"{os.cpu_count()} cores)", "",
             f"The demo (`dmp-learning demo`, {args.demo_updates or DEFAULT_UPDATES} updates) and a learning run "
             f"(learner + {N_WORKERS} batch workers, built-in 20 s / 500 Hz circle, {args.updates} updates of "
             f"{N_ROLLOUTS} rollouts), alternating the settings. CPU: user + system time of every process "
             "started. Load: the 1-minute load average before -> after (other processes share the cores).", "",
             "| run | BLAS threads per process | rep | wall (s) | learning (s) | s per update | CPU (s) | load |",
             "|---|---|---:|---:|---:|---:|---:|---|"]
    for what, n, rep, r in rows:
        per_update = r["learning"] / r["updates"]
        lines.append(f"| {what} | {label(n)} | {rep + 1} | {r['wall']:.1f} | {r['learning']:.1f} | "
                     f"{per_update:.2f} | {r['cpu']:.1f} | {r['load'][0]:.1f} -> {r['load'][1]:.1f} |")
    text = "\n".join(lines)
    print(text)
    (out / "threads.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
