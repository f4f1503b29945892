"""``dmp-learning demo`` / ``make demo``: the whole job on a simulated arm (the WAM by default), as separate
processes.

1. Start two simulators in batch mode (``/sim1``, ``/sim2``) and, for teaching, a third simulator in teach
   mode (``/teacher``: a loop of the tool around a circle, :mod:`dmp_learning.robot.teach`) with a recorder
   listening to ``/teacher/joint_states`` (motion-triggered).
2. When the recorder stops by itself, fit the demonstration (``dmp-learning fit --robot``,
   :func:`~dmp_learning.tools.fit.fit_bag`) on a 100 Hz grid.
3. The task: ``circle`` (Sec. IV-B: the circle fitted to the taught loop), or ``viapoint``: one via-point at
   mid-time and a goal at the end, chosen inside the robot's workspace from the fitted motion and written to
   ``task.yaml`` (the learner's ``task_file``).
4. Start one generator per simulator (``generator_1`` driving ``/sim1``, ``generator_2`` driving ``/sim2``):
   each is a worker that announces itself to the learner.  Then start the learner (CMU by default) and wait
   for it to finish.
5. Stop every process it started -- on success, on error and on Ctrl-C -- and print the summary.

Each node process runs ``blas_threads`` BLAS/OpenMP threads (default 1), since they share the cores
(:mod:`dmp_learning.runtime.threads`).  All processes share one DDS domain: ``ROS_DOMAIN_ID`` if set, else
one that nothing else on this machine uses (:func:`~dmp_learning.runtime.processes.pick_domain_id`, printed),
with discovery on this machine only.  Everything lands in one output folder.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass
from pathlib import Path

from ..runtime.processes import NodeProcess, batch_worker_commands, pick_domain_id
from ..runtime.threads import child_env
from .fit import fit_bag

DEFAULT_UPDATES = 130
N_WORKERS = 2
N_ROLLOUTS = 10
TASKS = ("circle", "viapoint")
#: s of the taught loop per task: the circle is the paper's (about 20 s); a via-point reach needs less
TEACH_DURATION = {"circle": 20.0, "viapoint": 10.0}
#: initial exploration variance of the via-point demo (the learner's default, 1, is the circle's)
VIAPOINT_VARIANCE = 4.0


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


def viapoint_task_file(model, robot_name, path):
    """``task.yaml`` of the built-in via-point demo: the via-point task's own choice inside the robot's
    workspace (:func:`dmp_learning.tasks.viapoint.default_points`), written out so the run shows it."""
    import yaml

    from ..core.dmp import Dmp
    from ..robot.model import load_robot
    from ..tasks.base import TaskContext
    from ..tasks.viapoint import default_points

    robot = load_robot(robot_name)
    dmp = Dmp.load(model).reordered(robot.joint_names)
    settings = default_points(TaskContext.from_dmp(dmp, robot))
    Path(path).write_text(yaml.safe_dump(settings, sort_keys=False))
    return settings


def run(out, n_updates=DEFAULT_UPDATES, coordination="cmu", strategy="standard", seed=0, robot="wam7",
        task="circle", blas_threads=1, echo=print):
    """The demo's steps 1-5 (module docstring) into the new folder ``out``; returns the exit code (130 when
    interrupted).  Bad arguments are a ValueError before anything starts; a failed step a RuntimeError."""
    job = _Demo(_new_folder(out, task, robot), n_updates, coordination, strategy, seed, robot, task, echo)
    procs = Processes(_node_env(job.out, blas_threads, echo), job.out / "logs")
    previous = signal.signal(signal.SIGTERM, _interrupt)        # SIGTERM stops the demo like Ctrl-C
    started = time.monotonic()
    try:
        workers = job.workers()
        for (name, args), _ in workers:                      # the simulators start now, their generators
            procs.start(name, *args)                         # once the model is fitted
        job.record(procs)
        task_args = job.fit()
        job.learn(procs, workers, task_args)
    except KeyboardInterrupt:
        echo("interrupted: stopping every process")
        codes = procs.stop_all()
        echo("stopped: " + ", ".join(f"{n} ({c})" for n, c in codes.items()))
        return 130
    finally:
        codes = procs.stop_all()
        signal.signal(signal.SIGTERM, previous)
    job.report(codes, started)
    return 0


def _new_folder(out, task, robot):
    """``out`` as a Path, once it is known to be new (or empty), ``task`` one of :data:`TASKS` and ``robot``
    loadable; with its ``logs`` folder made."""
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} exists and is not empty: choose a new folder")
    if task not in TASKS:
        raise ValueError(f"--task must be one of {', '.join(TASKS)}, got {task!r}")
    from ..robot.model import load_robot
    load_robot(robot)                                  # a one-line error now rather than in every node
    (out / "logs").mkdir(parents=True, exist_ok=True)
    return out


def _node_env(out, blas_threads, echo):
    """The node processes' environment: ``blas_threads`` BLAS threads, one DDS domain on this machine only."""
    env = child_env(blas_threads)
    if "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(pick_domain_id())
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_HOME", str(out / "logs" / "ros"))
    threads = blas_threads or "the libraries' own choice"
    echo(f"demo in {out} (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery {env['ROS_AUTOMATIC_DISCOVERY_RANGE']}, "
         f"BLAS threads per process: {threads})")
    return env


@dataclass(frozen=True)
class _Demo:
    """One demo's settings and its steps: record (1), fit (2, 3), learn (4), report (5)."""

    out: Path
    n_updates: int
    coordination: str
    strategy: str
    seed: int
    robot: str
    task: str
    echo: object

    @property
    def model(self):
        return self.out / "demonstration.yaml"

    @property
    def bag(self):
        return self.out / "demonstration"

    def workers(self):
        """``[((sim name, sim args), (generator name, generator args))]`` of the :data:`N_WORKERS` workers."""
        robot = self.robot
        return [batch_worker_commands(i, self.model, sim_args=("-p", f"seed:={i}", "-p", "noise_std:=1e-4",
                                                               "-p", f"robot:={robot}"),
                                      generator_args=("-p", f"robot:={robot}"))
                for i in range(1, N_WORKERS + 1)]

    def record(self, procs):
        """Step 1: the teaching sim and the recorder, until the recorder stops by itself (or 120 s)."""
        out, robot = self.out, self.robot
        recorder = procs.start("recorder", "recorder", "--ros-args", "-p", f"output:={self.bag}",
                               "-p", "topic:=/teacher/joint_states", "-p", "start_mode:=motion",
                               "-p", "motion_threshold:=0.01", "-p", "still_time:=1.5", "-p", "rate:=500.0",
                               "-p", "no_data_timeout:=60.0", "-p", f"robot:={robot}")
        teach_s = TEACH_DURATION[self.task]
        teacher = procs.start("teacher", "sim", "--ros-args", "-r", "__ns:=/teacher", "-p", "mode:=teach",
                              "-p", "teach_tail:=3.0", "-p", f"teach_seed:={self.seed}", "-p", f"robot:={robot}",
                              "-p", f"teach_duration:={teach_s}")
        self.echo(f"1/3 recording a taught loop of the {robot}'s tool (about {teach_s + 5:.0f} s) ...")
        deadline = time.monotonic() + 120.0
        while recorder.poll() is None and time.monotonic() < deadline:
            if teacher.poll() not in (None, 0):          # e.g. an arm the taught circle cannot be drawn on
                lines = (out / "logs" / "teacher.log").read_text().strip().splitlines() or ["(no output)"]
                raise RuntimeError(f"the teaching sim failed: {lines[-1]}")
            time.sleep(0.2)
        if recorder.wait(timeout=1.0) != 0:
            raise RuntimeError(f"the recorder failed (see {out / 'logs' / 'recorder.log'})")
        procs.stop("recorder")
        procs.stop("teacher")

    def fit(self):
        """Steps 2 and 3: the fitted model, and for the via-point task its ``task.yaml``; returns the learner's
        extra arguments for the task."""
        echo, out = self.echo, self.out
        echo("2/3 fitting the demonstration ...")
        try:
            fit_bag(self.bag, self.model, robot=self.robot, n_basis=30, rate=100.0, echo=echo)
        except ValueError as exc:
            raise RuntimeError(f"fitting the demonstration failed: {exc}") from exc
        if self.task != "viapoint":
            return []
        settings = viapoint_task_file(self.model, self.robot, out / "task.yaml")
        echo("   via-point task (task.yaml): " + "; ".join(
            f"{name} {', '.join(f'{v:.3f}' for v in point)} m" for name, point in
            [(f"t = {t:g} s", p) for t, p in zip(settings["times"], settings["points"])]
            + [("goal", settings["goal"])]))
        # the loop's weights move the tool by cm, not mm: explore more than the circle's variance of 1
        return ["-p", f"task_file:={out / 'task.yaml'}", "-p", f"variance:={VIAPOINT_VARIANCE}"]

    def learn(self, procs, workers, task_args):
        """Step 4: the generators, then the learner, whose progress lines are echoed until it exits."""
        out = self.out
        self.echo(f"3/3 learning the {self.task} task: {self.n_updates} updates of {N_ROLLOUTS} rollouts on "
                  f"{N_WORKERS} workers ...")
        for _, (name, args) in workers:
            procs.start(name, *args)
        learner = procs.start("learner", "learner", "--ros-args", "-p", f"model:={self.model}",
                              "-p", f"output:={out}", "-p", f"n_updates:={self.n_updates}",
                              "-p", f"coordination:={self.coordination}", "-p", f"strategy:={self.strategy}",
                              "-p", f"seed:={self.seed}", "-p", f"robot:={self.robot}", "-p", f"task:={self.task}",
                              # each worker takes its share of an update at once: one batch in its sim
                              "-p", f"n_rollouts:={N_ROLLOUTS}",
                              "-p", f"max_in_flight:={-(-(N_ROLLOUTS + 1) // N_WORKERS)}", *task_args)
        log = out / "logs" / "learner.log"
        shown = 0
        while learner.poll() is None:
            time.sleep(1.0)
            lines = log.read_text().splitlines()
            for line in lines[shown:]:
                if "update" in line or "done" in line or "WARN" in line or "ERROR" in line:
                    self.echo("   " + line.split("]: ", 1)[-1])
            shown = len(lines)
        if learner.returncode != 0:
            raise RuntimeError(f"the learner exited with {learner.returncode} (see {log})")

    def report(self, codes, started):
        """Step 5: the run's summary and how every process ended."""
        echo, out = self.echo, self.out
        bad = {n: c for n, c in codes.items() if c not in (0, None)}
        echo("")
        echo((out / "summary.md").read_text())
        echo(f"all done in {(time.monotonic() - started) / 60:.1f} min; processes stopped"
             + (f" (non-zero exits: {bad})" if bad else " cleanly"))
        echo(f"outputs in {out}: demonstration/ (bag), demonstration.yaml, rollouts/ (bag), learned.yaml, "
             f"learning_curve.png, summary.md" + (", task.yaml" if self.task == "viapoint" else ""))
