"""``dmp-learning demo`` / ``make demo``: the whole job on the built-in simulated WAM, as separate processes.

1. Start two simulators in batch mode (``/sim1``, ``/sim2``) and, for teaching, a third simulator in teach
   mode (``/teacher``) with a recorder listening to ``/teacher/joint_states`` (motion-triggered).
2. When the recorder stops by itself, fit the demonstration (``dmp-learning fit`` logic) on a 100 Hz grid.
3. Start one generator per simulator (``generator_1`` driving ``/sim1``, ``generator_2`` driving ``/sim2``):
   each is a worker that announces itself to the learner.  Then start the learner (CMU by default) and wait
   for it to finish.
4. Stop every process it started -- on success, on error and on Ctrl-C -- and print the summary.

All processes share one DDS domain: ``ROS_DOMAIN_ID`` if set, else a random one (printed), with discovery
on this machine only.  Everything lands in one output folder.
"""
from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

from .processes import NodeProcess, batch_worker_commands

DEFAULT_UPDATES = 130
N_WORKERS = 2


def _interrupt(signum, frame):
    raise KeyboardInterrupt


class Processes:
    """The demo's child processes; :meth:`stop_all` ends every one of them."""

    def __init__(self, env, logdir):
        self.env, self.logdir, self.procs = env, Path(logdir), {}

    def start(self, name, *args):
        self.procs[name] = NodeProcess(name, args, self.env, self.logdir / f"{name}.log")
        return self.procs[name].popen

    def stop(self, name, grace=10.0):
        return self.procs.pop(name).stop(grace=grace)

    def stop_all(self):
        return {name: self.stop(name) for name in list(self.procs)[::-1]}


def run(out, n_updates=DEFAULT_UPDATES, coordination="cmu", strategy="standard", seed=0, echo=print):
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} exists and is not empty: choose a new folder")
    (out / "logs").mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_HOME", str(out / "logs" / "ros"))
    echo(f"demo in {out} (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE']})")
    procs = Processes(env, out / "logs")
    previous = signal.signal(signal.SIGTERM, _interrupt)        # SIGTERM stops the demo like Ctrl-C
    started = time.monotonic()
    try:
        model = out / "demonstration.yaml"
        workers = [batch_worker_commands(i, model, sim_args=("-p", f"seed:={i}", "-p", "noise_std:=1e-4"))
                   for i in range(1, N_WORKERS + 1)]
        for (name, args), _ in workers:                      # the simulators start now, their generators
            procs.start(name, *args)                         # once the model is fitted
        bag = out / "demonstration"
        recorder = procs.start("recorder", "recorder", "--ros-args", "-p", f"output:={bag}",
                               "-p", "topic:=/teacher/joint_states", "-p", "start_mode:=motion",
                               "-p", "motion_threshold:=0.01", "-p", "still_time:=1.5", "-p", "rate:=500.0",
                               "-p", "no_data_timeout:=60.0")
        procs.start("teacher", "sim", "--ros-args", "-r", "__ns:=/teacher", "-p", "mode:=teach",
                    "-p", "teach_tail:=3.0", "-p", f"teach_seed:={seed}")
        echo("1/3 recording the taught circle (about 25 s) ...")
        if recorder.wait(timeout=120) != 0:
            raise RuntimeError(f"the recorder failed (see {out / 'logs' / 'recorder.log'})")
        procs.stop("recorder")
        procs.stop("teacher")

        echo("2/3 fitting the demonstration ...")
        from .cli import main as cli_main
        if cli_main(["fit", str(bag), "--n-basis", "30", "--rate", "100", "-o", str(model)]) != 0:
            raise RuntimeError("fitting the demonstration failed")

        echo(f"3/3 learning the circle: {n_updates} updates of 10 rollouts on {N_WORKERS} workers ...")
        for _, (name, args) in workers:
            procs.start(name, *args)
        learner = procs.start("learner", "learner", "--ros-args", "-p", f"model:={model}",
                              "-p", f"output:={out}", "-p", f"n_updates:={n_updates}",
                              "-p", f"coordination:={coordination}", "-p", f"strategy:={strategy}",
                              "-p", f"seed:={seed}")
        log = out / "logs" / "learner.log"
        shown = 0
        while learner.poll() is None:
            time.sleep(1.0)
            lines = log.read_text().splitlines()
            for line in lines[shown:]:
                if "update" in line or "done" in line or "WARN" in line or "ERROR" in line:
                    echo("   " + line.split("]: ", 1)[-1])
            shown = len(lines)
        if learner.returncode != 0:
            raise RuntimeError(f"the learner exited with {learner.returncode} (see {log})")
    except KeyboardInterrupt:
        echo("interrupted: stopping every process")
        codes = procs.stop_all()
        echo("stopped: " + ", ".join(f"{n} ({c})" for n, c in codes.items()))
        return 130
    finally:
        codes = procs.stop_all()
        signal.signal(signal.SIGTERM, previous)
    bad = {n: c for n, c in codes.items() if c not in (0, None)}
    echo("")
    echo((out / "summary.md").read_text())
    echo(f"all done in {(time.monotonic() - started) / 60:.1f} min; processes stopped"
         + (f" (non-zero exits: {bad})" if bad else " cleanly"))
    echo(f"outputs in {out}: demonstration/ (bag), demonstration.yaml, rollouts/ (bag), learned.yaml, "
         f"learning_curve.png, summary.md")
    return 0
