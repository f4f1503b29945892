"""``learner``: improves a demonstrated movement on the robot by trial and error (PI2 / PI2-CMA, PIBB or CMA-ES; CMU).

Each update draws ``n_rollouts`` explorations plus the noise-free policy (:mod:`dmp_learning.runtime.run`) and asks
the workers for them: every ``generator`` announces itself on ``rollout/workers``; the learner sends each
rollout's DMP weights on ``rollout/request`` addressed to one worker, which executes it on its robot or
simulator and answers on ``rollout/result`` with what was commanded and what was executed (or why it was
refused or failed).  The learner scores what it is given; it never rolls a DMP out itself.  Every rollout is
logged to ``<output>/rollouts`` (MCAP) before the update that uses it; after every update the learner writes
``checkpoint.npz`` and ``learned.yaml``, and at the end ``summary.md`` and ``learning_curve.png``.  When every
rollout of an update fails, it stops (exit code 1) with the reasons instead of learning from nothing.

Parameters: see ``config/learner.yaml``.
"""
from __future__ import annotations

import secrets
import time
from pathlib import Path

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from ..bags import records
from ..bags.writer import BagWriter
from ..core.dmp import Dmp
from ..core.exploration import OFF_SPAN
from ..core.learning import LearnConfig, Learner
from ..core.updaters import OPTIMIZERS
from ..core.validation import joint_difference
from ..runtime import wire
from ..runtime.checkpoint import load_checkpoint, logged_outcomes, save_checkpoint
from ..runtime.dispatch import Dispatcher
from ..runtime.run import LearningRun, Outcome
from ..runtime.summary import error_line, fmt_cost, write_summary
from .common import (DESCRIPTION_TIMEOUT, SETS_ATTRIBUTE, Param, ParameterError, declare_all, duration_msg, node_main,
                     non_negative_int, now_s, one_of, positive, positive_int, robot_argument)
from .topics import ANNOUNCE_QOS, REQUEST_QOS, RESULT_QOS, ROLLOUT_REQUEST, ROLLOUT_RESULT, ROLLOUT_WORKERS

ACK_TIMEOUT = 2.0      # s before a request the worker has not confirmed is sent again (same id)
DISCOVERY_GRACE = 5.0  # s DDS discovery may take before "no worker" is worth a warning
TICK_PERIOD = 0.1      # s between runs of the loop when no message comes (timeouts are checked this often)


def _coordination(value):
    value = str(value).strip()
    if value in ("none", "cmu", "model"):
        return value
    if value.isdigit() and int(value) >= 1:
        return int(value)
    raise ValueError(f"expected none, cmu, model or a positive integer r, got {value!r}")


def _task_spec(value):
    """The form of a task name (whether it exists is checked when the task is built)."""
    value = str(value).strip()
    name, sep, attr = value.partition(":")
    if name.replace(".", "_").isidentifier() and (not sep or attr.isidentifier()):
        return value
    raise ValueError(f"expected a built-in task name (circle, viapoint, track, external) or package.module:Name, "
                     f"got {value!r}")


_D = LearnConfig      # one place holds every learner default (dmp_learning.core.learning.LearnConfig)


def _floor(value):
    return None if float(value) < 0 else float(value)


class LearnerNode(Node):
    NODE_NAME = "learner"
    PARAMETERS = (
        Param("model", "", "DMP model file from dmp-learning fit (required)"),
        Param("robot", "", "robot the task's forward kinematics uses (wam7, an example-robot-data name, a .urdf or "
              ".xacro file); '': the URDF on robot_description, saved as <output>/robot_description.urdf"),
        Param("description_timeout", DESCRIPTION_TIMEOUT, "s to wait for robot_description when robot is ''",
              check=positive),
        Param("task", "circle", "circle (Sec. IV-B) | viapoint | track | external (costs from your node on "
              "task/cost) | package.module:Name (your own Task class)", check=_task_spec),
        Param("task_params", "", "the task's settings: name=value pairs (\"timeout=30.0, cost_topic=/score\"), or "
              "YAML text of a mapping in a parameter file; entries override task_file's"),
        Param("task_file", "", "YAML file of the task's settings (a mapping)"),
        Param("strategy", _D.strategy, "exploration: standard | relevant (Eq. 4) | dual (Eq. 5)",
              check=one_of("standard", "relevant", "dual")),
        Param("n_explore", _D.n_explore, "M relevant directions, or second-layer kernels, per DoF",
              check=positive_int),
        Param("optimizer", _D.optimizer, "pi2 (the paper's; with cma: PI2-CMA) | pibb (reward-weighted averaging of "
              "whole rollouts) | cmaes (CMA-ES, own step size: ignores eliteness, cma, decay)",
              check=one_of(*OPTIMIZERS)),
        Param("variance", float(_D.variance), "initial exploration variance", check=positive),
        Param("eliteness", float(_D.eliteness), "PI2 / PIBB eliteness h", check=positive),
        Param("cma", bool(_D.cma), "covariance adaptation (PI2-CMA; PIBB's too)"),
        Param("decay", float(_D.decay), "exploration decay gamma_e, in (0, 1] (PI2, PIBB)", check=positive),
        Param("floor", -1.0 if _D.floor is None else float(_D.floor),
              "minimum exploration variance; < 0: 1 % of variance"),
        Param("coordination", str(_D.coordination), "none | cmu (Algorithm 1) | model (K_co stored in the "
              "model) | r (PCA, Eqs. 8-9)", check=_coordination),
        Param("off_span", _D.off_span, "the model's weights outside span(K_co): project (Eq. 7: dropped, also at "
              "a CMU drop) | keep (a fixed offset: every r executes the whole model)", check=one_of(*OFF_SPAN)),
        Param("eta", float(_D.eta), "CMU threshold on sigma_1 / sigma_r", check=positive),
        Param("alpha", float(_D.alpha), "CMU filter weight, in (0, 1]", check=positive),
        Param("r_min", _D.r_min, "CMU never goes below this r", check=positive_int),
        Param("n_updates", _D.n_updates, "updates of the optimiser", check=non_negative_int),
        Param("n_rollouts", _D.n_rollouts, "rollouts per update (plus the noise-free one)", check=positive_int),
        Param("seed", int(_D.seed), "seed of the exploration noise"),
        Param("output", "learning_run", "output folder (resumed if it holds a checkpoint)"),
        Param("workers", ["auto"], "generator node names to use (e.g. [/generator_1]; the run starts once all "
              "are ready), or [auto]: every generator that announces itself"),
        Param("worker_timeout", 3.0, "s of silence after which a worker counts as gone", check=positive,
              apply=SETS_ATTRIBUTE),
        Param("rollout_timeout", 30.0, "s before a rollout is retried on another worker", check=positive,
              apply=lambda node, v: setattr(node.dispatcher, "timeout", v)),
        Param("max_in_flight", 2, "rollouts sent to one worker at a time (1 for a robot; a batch worker "
              "simulates those it holds as one batch)", check=positive_int,
              apply=lambda node, v: setattr(node.dispatcher, "max_in_flight", v)),
        Param("max_attempts", 3, "tries per rollout before it counts as failed", check=positive_int,
              apply=lambda node, v: setattr(node.dispatcher, "max_attempts", v)),
        Param("no_worker_timeout", 60.0, "s to wait for a worker before stopping", check=positive,
              apply=SETS_ATTRIBUTE),
        Param("rollout_record", "full", "what each rollout's record keeps of its trajectory: full | positions "
              "(velocities and accelerations recomputed on reading) | noise_free (only the noise-free rollouts' "
              "trajectories); weights, noise and costs are always kept", check=one_of(*records.RECORD_CHOICES),
              apply=SETS_ATTRIBUTE),
    )
    INTERFACES = (
        "rollout/workers (sub): generators announce themselves (std_msgs/Float64MultiArray)",
        "rollout/request -> rollout/result: DMP weights to one worker, commanded + executed trajectories back",
        "robot_description (sub, std_msgs/String, transient-local): the robot when robot is ''",
        "~/pause, ~/resume (std_srvs/Trigger): stop sending rollouts (those under way finish), and go on",
        "~/stop (std_srvs/Trigger): cancel the rollouts under way and end the run, everything done so far saved",
    )

    def __init__(self):
        super().__init__("learner")
        p = declare_all(self)
        self.robot_name, self.output = p.robot, Path(p.output)
        self.worker_timeout, self.no_worker_timeout = p.worker_timeout, p.no_worker_timeout
        self.rollout_record = p.rollout_record
        self.dmp, robot = self._load_model(p.model, p.description_timeout)
        learner = self._make_learner(p)
        self.cfg = learner.config
        self.task, settings = self._make_task(p, robot)
        self.external = bool(getattr(self.task, "asynchronous", False))
        self.run = LearningRun(learner, self.task, run_id=f"r{int(time.time())}")
        # A request id is <job id>.<this process's token>-<attempt>.  A resumed run keeps its job ids, and a
        # generator takes each request id once (a resend must not execute twice): without the token, what a
        # killed learner had in flight would be taken as resends and never executed for its successor.
        self.token = secrets.token_hex(4)
        self._resume()
        self._open_bag(p, settings)
        self._create_interfaces()
        self._track_workers(p)
        self._start_clock()
        # every result and announcement runs the loop at once (tick); the timer catches what only time brings
        # (timeouts, resends, discovery), so it need not wake the executor often
        self.create_timer(TICK_PERIOD, self.tick)
        what = f"resuming at update {self.run.update}" if self.resumed else "starting"
        self.get_logger().info(f"{what}: {self.cfg.optimizer}, {self.cfg.strategy} exploration, coordination "
                               f"{p.coordination} (r = {learner.r}), {self.cfg.n_updates} updates x "
                               f"{self.cfg.n_rollouts} rollouts -> {self.output}")
        self.get_logger().info(f"task {self.task.describe()}")

    # ------------------------------------------------------------------------------------------- start-up
    def _load_model(self, model, description_timeout):
        """The model file's DMP in the robot's joint order, and the robot (its other joints, a gripper's, locked).
        A robot from robot_description is kept in ``self.description`` (written into the output folder)."""
        if not model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        robot_arg, label = robot_argument(self, self.robot_name, timeout=description_timeout)
        self.description = None if self.robot_name else robot_arg
        if self.description is not None:
            self.get_logger().info(f"robot: {label}")
        try:
            from ..robot.model import load_robot_for_model
            dmp = Dmp.load(model)
            robot = load_robot_for_model(robot_arg, dmp.joint_names)
            return dmp.reordered(robot.joint_names), robot      # the robot's joint order, as every generator's
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc

    def _make_learner(self, p):
        """The optimiser on ``self.dmp`` with the parameters' settings; ``coordination: model`` takes K_co from the
        model."""
        raw = dict(optimizer=p.optimizer, strategy=p.strategy, n_explore=p.n_explore, variance=p.variance,
                   eliteness=p.eliteness, cma=p.cma, decay=p.decay, floor=_floor(p.floor), eta=p.eta, alpha=p.alpha,
                   r_min=p.r_min, n_updates=p.n_updates, n_rollouts=p.n_rollouts, seed=p.seed,
                   coordination=p.coordination, off_span=p.off_span)
        k_co = None
        try:
            if p.coordination == "model":
                if "k_co" not in self.dmp.metadata:
                    raise ValueError(f"coordination=model but {p.model} holds no k_co (use fit --coordination R)")
                k_co = np.array(self.dmp.metadata["k_co"], dtype=float)
                raw["coordination"] = k_co.shape[1]
            return Learner(self.dmp, LearnConfig(**raw), k_co=k_co)
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc

    def _make_task(self, p, robot):
        """The task named by ``task``, with its settings (``task_file``, then ``task_params`` over it)."""
        try:
            from ..tasks import make_task, task_settings
            from ..tasks.base import TaskContext
            settings = task_settings(p.task_params, p.task_file)
            return make_task(p.task, TaskContext.from_dmp(self.dmp, robot), settings), settings
        except ValueError as exc:
            raise ParameterError(f"task: {exc}") from exc

    def _resume(self):
        """Create ``output``; if it holds a checkpoint, continue the run from it."""
        self.output.mkdir(parents=True, exist_ok=True)
        self.resumed, self.reusable = False, {}
        self.first_noise_free = self.last_noise_free = None   # noise-free outcomes of the first and last update
        ckpt = self.output / "checkpoint.npz"
        if not ckpt.exists():
            return
        try:
            load_checkpoint(ckpt, self.run)
            # rollouts of the interrupted update that were logged before the crash are not executed again
            self.reusable = logged_outcomes(self.output, self.run.update, self.dmp.n_dof)
            first = logged_outcomes(self.output, 0, self.dmp.n_dof).get(self.cfg.n_rollouts)
            self.first_noise_free = None if first is None else first[1]
        except ValueError as exc:
            raise ParameterError(f"output: {exc}") from exc
        self.resumed = True

    def _open_bag(self, p, settings):
        """Open a new rollouts bag in ``output`` and write the run's configuration into it first."""
        self.bag = BagWriter(self._new_bag_path())
        if self.description is not None:                 # the run names a robot file that reports can load
            path = self.output / "robot_description.urdf"
            path.write_text(self.description)
            self.robot_name = str(path)
        self.config = {"model": str(p.model), "robot": self.robot_name, "task": p.task,
                       "task_settings": settings, "task_description": self.task.describe(),
                       **self.cfg.to_dict(), "coordination_param": str(p.coordination),
                       "workers": list(p.workers), "rollout_timeout": p.rollout_timeout,
                       "max_attempts": p.max_attempts, "max_in_flight": p.max_in_flight,
                       "rollout_record": p.rollout_record,
                       "resumed_at_update": self.run.update if self.resumed else None,
                       "joint_names": list(self.dmp.joint_names), "dt": self.dmp.dt, "n_steps": self.dmp.n_steps}
        records.write_run_config(self.bag, self.config, self.get_clock().now().nanoseconds)

    def _create_interfaces(self):
        """The workers' topics, and for an external task its rollout and cost topics."""
        self.requests = self.create_publisher(Float64MultiArray, ROLLOUT_REQUEST, REQUEST_QOS)
        self.results = self.create_subscription(Float64MultiArray, ROLLOUT_RESULT, self.on_result, RESULT_QOS,
                                                raw=True)
        self.create_subscription(Float64MultiArray, ROLLOUT_WORKERS, self.on_announce, ANNOUNCE_QOS, raw=True)
        from std_srvs.srv import Trigger
        self.operator_paused = False
        self.create_service(Trigger, "~/pause", self.on_pause)
        self.create_service(Trigger, "~/resume", self.on_resume)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.awaiting = {}                                # external task: job id -> (outcome, deadline)
        self.no_scorer_since = None
        if self.external:
            from trajectory_msgs.msg import JointTrajectory
            self.task_rollouts = self.create_publisher(JointTrajectory, self.task.rollout_topic, RESULT_QOS)
            self.create_subscription(Float64MultiArray, self.task.cost_topic, self.on_cost, RESULT_QOS)

    def _track_workers(self, p):
        """What the learner knows of the workers, and the dispatcher that hands them rollouts."""
        self.explicit_workers = {w.rstrip("/") if w.startswith("/") else "/" + w.rstrip("/")
                                 for w in p.workers if w != "auto"}
        self.heard = {}                                   # worker id -> (last heard, node name, ready)
        self.ready_names, self.listed_wait_over = set(), False
        self.refused_workers = set()
        self.paused_workers = {}                          # worker id -> why it is paused
        self.dispatcher = Dispatcher(timeout=p.rollout_timeout, max_attempts=p.max_attempts,
                                     max_in_flight=p.max_in_flight)

    def _start_clock(self):
        """The run's progress so far: nothing done, and no worker seen yet."""
        self.done, self.exit_code = False, 0
        self.started = self.now()
        self.no_worker_since, self.warned = self.started, False
        self.update_started = None
        self._update_stamp = None
        self.rollouts_done = 0
        self.reused = 0
        self._last_discovery = 0.0

    def _new_bag_path(self):
        base = self.output / "rollouts"
        if not base.exists():
            return base
        i = 1
        while (self.output / f"rollouts.{i}").exists():
            i += 1
        return self.output / f"rollouts.{i}"

    def now(self):
        return now_s(self)

    # --------------------------------------------------------------------------------------------- workers
    def on_announce(self, msg):
        try:
            pkt = wire.decode(msg)
        except ValueError:
            return
        if pkt.kind != "worker":
            return
        name = pkt.meta.get("name", "")
        if self.explicit_workers and name not in self.explicit_workers:
            return
        differ = joint_difference(self.dmp.joint_names, pkt.joints)
        if differ:
            if pkt.id not in self.refused_workers:
                self.refused_workers.add(pkt.id)
                self.get_logger().error(f"worker {name} ({pkt.id}) drives joints {pkt.joints}, not the model's "
                                        f"{list(self.dmp.joint_names)} ({differ}): not used")
            return
        self.heard[pkt.id] = (self.now(), name, pkt.meta.get("ready") == "1", pkt.meta.get("paused", ""))

    def discover(self, now):
        """Workers that announced themselves within ``worker_timeout``, have their robot ready (or are paused:
        their controller is not active), and that our requests and their results can reach."""
        reachable = self.requests.get_subscription_count() > 0 and self.results.get_publisher_count() > 0
        recent = {wid: entry for wid, entry in self.heard.items() if reachable and now - entry[0] < self.worker_timeout}
        names = {wid for wid, (_, _, ready, paused) in recent.items() if ready and not paused}
        paused = {wid: (name, why) for wid, (_, name, _, why) in recent.items() if why}
        for wid, (name, why) in paused.items():
            if self.paused_workers.get(wid) != why:
                self.get_logger().warning(f"worker {name} paused: {why}; it gets no rollout until it resumes")
        for wid in set(self.paused_workers) - set(paused):
            if wid in names:
                self.get_logger().info(f"worker {self.heard[wid][1]} resumed")
        self.paused_workers = {wid: why for wid, (_, why) in paused.items()}
        back, gave_up = self.dispatcher.set_workers(names, paused=set(paused))
        if back:
            self.get_logger().warning(f"worker(s) lost; {len(back)} rollout(s) will run elsewhere")
        for jid in gave_up:
            self.get_logger().warning(f"rollout {jid} lost with its worker {self.dispatcher.max_attempts} times; "
                                      f"giving up")
            self.run.record(jid, Outcome("failed", "lost with its worker on every try"))
        self.ready_names = {self.heard[w][1] for w in names}
        return names | set(paused)

    def waiting_for_listed(self, now):
        """Before the first update, with ``workers`` listed: wait until every one of them is ready (at most
        ``no_worker_timeout``, then go on with those that are), so that all of them share the run."""
        if self.listed_wait_over or not self.explicit_workers:
            return False
        missing = self.explicit_workers - self.ready_names
        if missing and now - self.started < self.no_worker_timeout:
            return True
        if missing:
            self.get_logger().warning(f"listed worker(s) {sorted(missing)} not ready after "
                                      f"{self.no_worker_timeout:.0f} s; going on without them")
        self.listed_wait_over = True
        return False

    def waiting_for_scorer(self, now):
        """External task: no rollout is sent before a node subscribes to the rollout topic (a rollout published
        before that would be lost); after ``no_worker_timeout`` without one, stop."""
        if not self.external or self.task_rollouts.get_subscription_count() > 0:
            self.no_scorer_since = None
            return False
        if self.no_scorer_since is None:
            self.no_scorer_since = now
            self.get_logger().warning(f"external task: waiting for a node that scores rollouts (a subscriber of "
                                      f"{self.task_rollouts.topic_name})")
        elif now - self.no_scorer_since > self.no_worker_timeout:
            self.get_logger().error(f"external task: no node subscribed to {self.task_rollouts.topic_name} for "
                                    f"{self.no_worker_timeout:.0f} s; stopping with everything done so far saved "
                                    f"in {self.output}")
            self.exit_code, self.done = 1, True
        return True

    def send(self, jid, worker, last=True):
        """Publish the request for ``jid`` to ``worker``; ``last``: no other request follows it to that worker in
        this tick, so a batch worker may start on what it holds at once (``last=1``)."""
        job = self.run.job(jid)
        groups = {"theta": job.theta.reshape(1, -1)}
        if job.theta_e is not None:
            groups["theta_e"] = job.theta_e.reshape(1, -1)
        rid = self.request_id(jid)
        self.requests.publish(wire.encode(wire.pack("rollout_request", rid, groups, list(self.dmp.joint_names),
                                                    worker=worker, **({"last": 1} if last else {}))))

    # ------------------------------------------------------------------------------------- operator control
    def on_pause(self, request, response):
        if self.done:
            response.success, response.message = False, "the run is over"
            return response
        in_flight = self.dispatcher.in_flight
        self.operator_paused = True
        response.success = True
        response.message = (f"paused at update {self.run.update}: no rollout is sent until ~/resume; "
                            f"{in_flight} under way finish")
        self.get_logger().info(f"~/pause: {response.message}")
        return response

    def on_resume(self, request, response):
        if self.done:
            response.success, response.message = False, "the run is over"
            return response
        response.success = self.operator_paused
        response.message = "resumed" if self.operator_paused else "not paused"
        self.operator_paused = False
        self.get_logger().info(f"~/resume: {response.message}")
        return response

    def on_stop(self, request, response):
        if self.done:
            response.success, response.message = False, "the run is over"
            return response
        canceled = self.cancel_in_flight("the learner was stopped (~/stop)")
        response.success = True
        response.message = (f"stopped at update {self.run.update}, {canceled} rollout(s) under way canceled; "
                            f"everything done so far is saved in {self.output}")
        self.get_logger().warning(f"~/stop: {response.message}")
        self.write_summary()
        self.done = True
        return response

    def request_id(self, jid):
        """The id of job ``jid``'s current request: ``<job id>.<this process's token>-<attempt>``."""
        return f"{jid}.{self.token}-{self.dispatcher.attempt(jid)}"

    def cancel_in_flight(self, why):
        """Ask every worker to cancel the rollouts it holds (their goals are canceled, the arm holds); returns how
        many."""
        n = 0
        for worker in self.dispatcher.workers.values():
            for jid in list(worker.in_flight):
                rid = self.request_id(jid)
                self.requests.publish(wire.encode(wire.pack("rollout_cancel", rid, {}, list(self.dmp.joint_names),
                                                            worker=worker.name, detail=why)))
                n += 1
        return n

    # ------------------------------------------------------------------------------------------------ loop
    def dispatch(self, now):
        """Send what the dispatcher assigns now and the requests to send again; each worker's last one is
        marked, so a batch worker starts on what it holds without waiting for more."""
        sends = self.dispatcher.assign(now) + self.dispatcher.unacknowledged(now, ACK_TIMEOUT)
        final = {worker: i for i, (_, worker) in enumerate(sends)}
        for i, (jid, worker) in enumerate(sends):
            self.send(jid, worker, last=final[worker] == i)

    def tick(self):
        if self.done:
            return
        now = self.now()
        if now - self._last_discovery > 0.5:
            self._last_discovery = now
            if self.discover(now):
                self.no_worker_since, self.warned = None, False
            else:
                if self.no_worker_since is None:
                    self.no_worker_since = now
                if not self.warned and now - self.no_worker_since > min(DISCOVERY_GRACE, self.no_worker_timeout / 2):
                    what = "no worker is ready" if self.heard else "no generator has announced itself"
                    self.get_logger().warning(f"{what}; waiting up to {self.no_worker_timeout:.0f} s (start it, or "
                                              f"check ROS_DOMAIN_ID)")
                    self.warned = True
            if self.no_worker_since is not None and now - self.no_worker_since > self.no_worker_timeout:
                self.get_logger().error(f"no worker for {self.no_worker_timeout:.0f} s; stopping with everything "
                                        f"done so far saved in {self.output}")
                self.exit_code, self.done = 1, True
                return
        if self.run.done:
            self.finish()
            return
        if self.operator_paused:
            return
        if self.update_started is None and self.waiting_for_listed(now):
            return
        if self.update_started is None and self.waiting_for_scorer(now):
            return
        if self.update_started is None:
            jobs = self.run.start_update()
            fresh = []
            for job in jobs:
                noise, outcome = self.reusable.pop(job.index, (None, None))
                if outcome is not None and noise.shape == job.noise.reshape(-1).shape \
                        and np.array_equal(noise, job.noise.reshape(-1)):
                    self.run.record(job.id, outcome)           # logged before the crash: reuse, do not re-log
                    self.reused += 1
                else:
                    fresh.append(job.id)
            self.reusable = {}
            self.dispatcher.submit(fresh)
            self.update_started = now
        self.dispatch(now)
        for jid, worker, gave_up in self.dispatcher.expire(now):
            self.get_logger().warning(f"rollout {jid} timed out on {worker}; "
                                      + ("giving up" if gave_up else "retrying elsewhere"))
            if gave_up:
                self.run.record(jid, Outcome("failed", f"no result after {self.dispatcher.max_attempts} tries",
                                             worker))
        if self.awaiting:
            self.expire_costs(now)
        if not self.run.pending:
            self.complete_update(now)

    def on_result(self, msg):
        if self.take_result(msg):
            self.tick()        # the next rollout goes out (or the update completes) now, not at the next timer

    def take_result(self, msg):
        """Handle one rollout/result message; True when it ended a rollout (not an acknowledgement)."""
        try:
            pkt = wire.decode(msg)
        except ValueError as exc:
            self.get_logger().error(f"malformed rollout result: {exc}")
            return False
        jid, _, attempt = pkt.id.rpartition(".")
        worker, status = pkt.meta.get("worker", ""), pkt.meta.get("status")
        name = self.heard.get(worker, (0, worker))[1]
        # not a late reply to an earlier try, or to another process's
        current = attempt == f"{self.token}-{self.dispatcher.attempt(jid)}"
        if status == "accepted":
            if current:
                self.dispatcher.acknowledge(jid, worker)
            return False
        if status == "paused":                          # not executed: its controller is not active
            if current and self.dispatcher.give_back(jid, worker):
                self.get_logger().info(f"rollout {jid} given back by {name} (paused: {pkt.meta.get('detail', '')}); "
                                       f"it runs once a worker is ready, at no cost to its tries")
            entry = self.heard.get(worker)
            if entry is not None:                       # not used until it announces itself ready again
                self.heard[worker] = (entry[0], entry[1], False, entry[3] or pkt.meta.get("detail", "paused"))
            return True
        if status == "lost":
            if not current:
                return False
            if self.dispatcher.lost(jid, worker):
                self.run.record(jid, Outcome("failed", f"lost on every try; last: {pkt.meta.get('detail', '')}", name))
            # its robot went away: not used again until it announces itself ready, so the retry goes elsewhere
            self.heard.pop(worker, None)
            self.discover(self.now())
            return True
        if not self.dispatcher.complete(jid, worker):
            return False                            # a late duplicate, or another run's result
        if status != "ok":
            detail = pkt.meta.get("detail", "worker error")
            self.get_logger().warning(f"rollout {jid} {status} on {name}: {detail}")
            self.run.record(jid, Outcome("refused" if status == "refused" else "failed", detail, name))
            return True
        try:
            outcome = Outcome("ok", worker=name, **{g: pkt.group(g) for g in ("t", "q", "qd", "qdd", "effort",
                                                                             "q_cmd", "qd_cmd", "qdd_cmd")})
        except ValueError as exc:                       # a worker that sends other columns or joints
            self.get_logger().error(f"unusable result for {jid} from {name}: {exc}")
            outcome = Outcome("failed", f"unusable result: {exc}", name)
        if self.external and outcome.status == "ok":
            self.ask_for_cost(jid, outcome)
            return True
        self.scored(jid, outcome)
        return True

    def scored(self, jid, outcome):
        """Record an executed rollout (scored by the task now, or carrying its external cost) and log it."""
        self.run.record(jid, outcome)                    # scoring problems also turn it into "failed"
        if outcome.status != "ok":
            self.get_logger().error(f"rollout {jid} from {outcome.worker} failed: {outcome.detail}")
            return
        # logged at once (handed to the OS): a crash before the update ends loses no executed rollout
        records.write_rollouts(self.bag, [self.run.job(jid)], [outcome], self.cfg.strategy, self._stamp(),
                               self.dmp.n_dof, keep=self.rollout_record)
        self.rollouts_done += 1

    # ------------------------------------------------------------------------------ external task (costs)
    def ask_for_cost(self, jid, outcome):
        """Publish the executed rollout on the task's rollout topic and wait for its cost (at most ``timeout``)."""
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        msg = JointTrajectory()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = jid
        msg.joint_names = list(self.dmp.joint_names)
        t = outcome.t - outcome.t[0]
        shape = np.shape(outcome.q)
        columns = {field: np.asarray(a).tolist() for field, a in
                   (("positions", outcome.q), ("velocities", outcome.qd), ("accelerations", outcome.qdd),
                    ("effort", outcome.effort)) if a is not None and np.shape(a) == shape}
        points = []
        for i, ti in enumerate(t):
            points.append(JointTrajectoryPoint(time_from_start=duration_msg(ti),
                                               **{field: rows[i] for field, rows in columns.items()}))
        msg.points = points
        self.awaiting[jid] = (outcome, self.now() + self.task.timeout)
        self.task_rollouts.publish(msg)

    def on_cost(self, msg):
        label = msg.layout.dim[0].label if msg.layout.dim else ""
        if label not in self.awaiting:
            self.get_logger().warning(f"a cost on {self.task.cost_topic} for {label or 'no rollout id'} (layout.dim[0]"
                                      f".label), which is not a rollout waiting for its cost: ignored",
                                      throttle_duration_sec=5.0)
            return
        outcome, _ = self.awaiting.pop(label)
        try:
            outcome.costs = self.task.costs_from_answer(msg.data)
        except ValueError as exc:
            outcome.status, outcome.detail = "failed", f"external task: {exc}"
        self.scored(label, outcome)
        self.tick()

    def expire_costs(self, now):
        for jid, (outcome, deadline) in list(self.awaiting.items()):
            if now > deadline:
                del self.awaiting[jid]
                outcome.status = "failed"
                outcome.detail = (f"external task: no cost for {jid} on {self.task.cost_topic} within "
                                  f"{self.task.timeout:g} s")
                self.scored(jid, outcome)

    def _stamp(self):
        """Log time of the current update's records: its rollouts and its Update share it (see analysis)."""
        if self._update_stamp is None:
            self._update_stamp = self.get_clock().now().nanoseconds
        return self._update_stamp

    def complete_update(self, now):
        stamp = self._stamp()
        strategy = self.cfg.strategy

        def log_unexecuted(jobs, outs):                  # executed rollouts were logged when they arrived
            pairs = [(j, o) for j, o in zip(jobs, outs) if o.status != "ok"]
            if pairs:
                records.write_rollouts(self.bag, *zip(*pairs), strategy, stamp, self.dmp.n_dof)

        rec = self.run.finish_update(before_tell=log_unexecuted)
        records.write_update(self.bag, rec, stamp)
        self._update_stamp = None
        save_checkpoint(self.output / "checkpoint.npz", self.run)
        self.run.learner.to_dmp().save(self.output / "learned.yaml")
        self.update_started = None
        nf = rec.outcomes[-1]                            # the noise-free policy's rollout
        if self.first_noise_free is None:
            self.first_noise_free = nf
        self.last_noise_free = nf
        self.progress(rec, now)
        if rec.stalled or all(o.status != "ok" for o in rec.outcomes):
            reasons = sorted({f"{o.status}: {o.detail}" for o in rec.outcomes if o.status != "ok"})
            self.get_logger().error(f"no rollout of update {rec.update} executed, so there is nothing to learn "
                                    f"from; stopping with everything saved in {self.output}. Reasons: "
                                    + "; ".join(reasons))
            self.write_summary()
            self.exit_code, self.done = 1, True

    def progress(self, rec, now):
        elapsed = now - self.started
        done = rec.update + 1
        total = self.run.n_updates + 1
        rate = self.rollouts_done / elapsed if elapsed > 0 else 0.0
        eta = elapsed / done * (total - done) if done else 0.0
        refused = sum(o.status == "refused" for o in rec.outcomes)
        failed = sum(o.status == "failed" for o in rec.outcomes)
        extra = (f", {refused} refused" if refused else "") + (f", {failed} failed" if failed else "") + \
            (" (DoF dropped)" if rec.dropped else "")
        self.get_logger().info(f"update {rec.update}/{self.run.n_updates}: cost {fmt_cost(rec.noise_free_cost)} "
                               f"(initial {fmt_cost(self.run.noise_free_costs[0])}), r {rec.r}, {rate:.1f} rollouts/s, "
                               f"ETA {eta / 60:.1f} min{extra}")

    def write_summary(self):
        first, last = self.first_noise_free, self.last_noise_free
        part = lambda name: (getattr(first, name, None), getattr(last, name, None))
        return write_summary(self.output, self.run, self.config, self.now() - self.started, errors=part("errors"),
                             terms=part("terms"))

    def finish(self):
        if self.done:
            return
        path = self.write_summary()
        costs = self.run.noise_free_costs
        first, last = self.first_noise_free, self.last_noise_free
        errors = error_line(getattr(first, "errors", None), getattr(last, "errors", None))
        self.get_logger().info(f"done: cost {fmt_cost(costs[0])} -> {fmt_cost(costs[-1])}, r {self.run.dims[0]} -> "
                               f"{self.run.dims[-1]}; {errors}; summary in {path}")
        self.done = True

    def close(self):
        if not self.done and self.cancel_in_flight("the learner stopped"):
            time.sleep(0.3)                          # the cancel requests leave before the node goes
        self.bag.close()


def main(args=None):
    return node_main(LearnerNode, args)
