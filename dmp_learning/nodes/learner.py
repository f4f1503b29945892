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

import time
from pathlib import Path

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from ..bags import records
from ..core.exploration import OFF_SPAN
from ..core.learning import LearnConfig
from ..core.updaters import OPTIMIZERS
from ..runtime import setup
from ..runtime.checkpoint import save_checkpoint
from ..runtime.dispatch import Dispatcher
from ..runtime.output import RunOutput
from ..runtime.remote import RemoteRun, seconds
from ..runtime.reuse import LoggedRollouts
from ..runtime.run import LearningRun
from ..runtime.scorer import ExternalScorer
from ..runtime.workers import Workers
from .common import (DESCRIPTION_TIMEOUT, SETS_ATTRIBUTE, Param, ParameterError, declare_all, duration_msg, node_main,
                     non_negative_int, one_of, positive, positive_int, robot_argument)
from .topics import ANNOUNCE_QOS, REQUEST_QOS, RESULT_QOS, ROLLOUT_REQUEST, ROLLOUT_RESULT, ROLLOUT_WORKERS

TICK_PERIOD = 0.1      # s between runs of the loop when no message comes (timeouts are checked this often)


_D = LearnConfig      # one place holds every learner default (dmp_learning.core.learning.LearnConfig)


class LearnerNode(Node):
    NODE_NAME = "learner"
    PARAMETERS = (
        Param("model", "", "DMP model file from dmp-learning fit (required)"),
        Param("robot", "", "robot the task's forward kinematics uses (wam7, an example-robot-data name, a .urdf or "
              ".xacro file); '': the URDF on robot_description, saved as <output>/robot_description.urdf"),
        Param("description_timeout", DESCRIPTION_TIMEOUT, "s to wait for robot_description when robot is ''",
              check=positive),
        Param("task", "circle", "circle (Sec. IV-B) | viapoint | track | external (costs from your node on "
              "task/cost) | package.module:Name (your own Task class)", check=setup.task_spec),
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
              "model) | r (PCA, Eqs. 8-9)", check=setup.coordination_value),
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
              apply=lambda node, v: setattr(node.workers, "timeout", v)),
        Param("rollout_timeout", 30.0, "s before a rollout is retried on another worker", check=positive,
              apply=lambda node, v: setattr(node.dispatcher, "timeout", v)),
        Param("max_in_flight", 2, "rollouts sent to one worker at a time (1 for a robot; a batch worker "
              "simulates those it holds as one batch)", check=positive_int,
              apply=lambda node, v: setattr(node.dispatcher, "max_in_flight", v)),
        Param("max_attempts", 3, "tries per rollout before it counts as failed", check=positive_int,
              apply=lambda node, v: setattr(node.dispatcher, "max_attempts", v)),
        Param("no_worker_timeout", 60.0, "s to wait for a worker before stopping", check=positive,
              apply=lambda node, v: setattr(node.workers, "no_worker_timeout", v)),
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
        self.dmp, robot = self._load_model(p.model, p.description_timeout)
        learner = self._built("", setup.make_learner, self.dmp, p)
        self.cfg = learner.config
        self.task, settings = self._built("task: ", setup.make_task, self.dmp, robot, p)
        self.external = bool(getattr(self.task, "asynchronous", False))
        self.run = LearningRun(learner, self.task, run_id=f"r{int(time.time())}")
        self.resumed, logged, first = self._built("output: ", setup.resume, self.output, self.run, self.dmp.n_dof)
        self.folder = RunOutput(self.output, self.run, self.cfg.strategy, self.dmp.n_dof, keep=p.rollout_record,
                                first_noise_free=first)
        self._open_bag(p, settings)
        self._create_interfaces()
        now = self.now()
        self.workers = Workers(self.dmp.joint_names, p.workers, p.worker_timeout, p.no_worker_timeout,
                               log=self.get_logger(), started=seconds(now))
        self.dispatcher = Dispatcher(timeout=p.rollout_timeout, max_attempts=p.max_attempts,
                                     max_in_flight=p.max_in_flight)
        scorer = None
        if self.external:
            scorer = ExternalScorer(self.task, self.dmp.joint_names, self.task_rollouts.topic_name, self.output,
                                    self.get_logger())
        self.remote = RemoteRun(self.run, self.folder, self.workers, self.dispatcher, scorer, LoggedRollouts(logged),
                                checkpoint=lambda: save_checkpoint(self.output / "checkpoint.npz", self.run),
                                log=self.get_logger(), now=now)
        # every result and announcement runs the loop at once (tick); the timer catches what only time brings
        # (timeouts, resends, discovery), so it need not wake the executor often
        self.create_timer(TICK_PERIOD, self.tick)
        what = f"resuming at update {self.run.update}" if self.resumed else "starting"
        self.get_logger().info(f"{what}: {self.cfg.optimizer}, {self.cfg.strategy} exploration, coordination "
                               f"{p.coordination} (r = {learner.r}), {self.cfg.n_updates} updates x "
                               f"{self.cfg.n_rollouts} rollouts -> {self.output}")
        self.get_logger().info(f"task {self.task.describe()}")

    done = property(lambda self: self.remote.done)
    exit_code = property(lambda self: self.remote.exit_code)
    rollout_record = property(lambda self: self.folder.keep, lambda self, value: setattr(self.folder, "keep", value))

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
        return self._built("", setup.load_model, model, robot_arg)

    @staticmethod
    def _built(prefix, build, *args):
        """``build(*args)``, its ValueError as the node's one-line parameter error (``prefix`` names the field)."""
        try:
            return build(*args)
        except ValueError as exc:
            raise ParameterError(f"{prefix}{exc}") from exc

    def _open_bag(self, p, settings):
        """Open a new rollouts bag in ``output`` and write the run's configuration into it first."""
        if self.description is not None:                 # the run names a robot file that reports can load
            self.robot_name = str(self.folder.write_description(self.description))
        self.config = setup.run_config(p, self.robot_name, settings, self.task, self.cfg, self.dmp,
                                       self.run.update if self.resumed else None)
        self.folder.open(self.config, self.get_clock().now().nanoseconds)

    def _create_interfaces(self):
        """The workers' topics, and for an external task its rollout and cost topics."""
        self.requests = self.create_publisher(Float64MultiArray, ROLLOUT_REQUEST, REQUEST_QOS)
        self.results = self.create_subscription(Float64MultiArray, ROLLOUT_RESULT, self.on_result, RESULT_QOS,
                                                raw=True)
        self.create_subscription(Float64MultiArray, ROLLOUT_WORKERS, self.on_announce, ANNOUNCE_QOS, raw=True)
        from std_srvs.srv import Trigger
        self.create_service(Trigger, "~/pause", self.on_pause)
        self.create_service(Trigger, "~/resume", self.on_resume)
        self.create_service(Trigger, "~/stop", self.on_stop)
        if self.external:
            from trajectory_msgs.msg import JointTrajectory
            self.task_rollouts = self.create_publisher(JointTrajectory, self.task.rollout_topic, RESULT_QOS)
            self.create_subscription(Float64MultiArray, self.task.cost_topic, self.on_cost, RESULT_QOS)

    def now(self):
        """Nanoseconds on the node's clock (ROS time: simulation time under ``use_sim_time:=true``)."""
        return self.get_clock().now().nanoseconds

    def reachable(self):
        """Whether requests and results can travel: a worker subscribed to the one, publishes the other."""
        return self.requests.get_subscription_count() > 0 and self.results.get_publisher_count() > 0

    def publish(self, requests):
        for raw in requests:
            self.requests.publish(raw)

    # ---------------------------------------------------------------------------------------------- callbacks
    def tick(self):
        listening = not self.external or self.task_rollouts.get_subscription_count() > 0
        self.publish(self.remote.tick(self.now(), self.reachable(), listening))

    def on_announce(self, msg):
        self.remote.announce(msg, self.now())

    def on_result(self, msg):
        ended, ask = self.remote.take_result(msg, self.now(), self.reachable())
        if ask is not None:
            self.ask_for_cost(ask)
        if ended:
            self.tick()        # the next rollout goes out (or the update completes) now, not at the next timer

    def ask_for_cost(self, ask):
        """Publish an executed rollout on the external task's rollout topic (its cost comes on on_cost)."""
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        msg = JointTrajectory()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = ask.job_id
        msg.joint_names = ask.joint_names
        msg.points = [JointTrajectoryPoint(time_from_start=duration_msg(ti),
                                           **{field: rows[i] for field, rows in ask.columns.items()})
                      for i, ti in enumerate(ask.times)]
        self.task_rollouts.publish(msg)

    def on_cost(self, msg):
        label = msg.layout.dim[0].label if msg.layout.dim else ""
        if not self.remote.take_cost(label, msg.data, self.now()):
            self.get_logger().warning(f"a cost on {self.task.cost_topic} for {label or 'no rollout id'} (layout.dim[0]"
                                      f".label), which is not a rollout waiting for its cost: ignored",
                                      throttle_duration_sec=5.0)
            return
        self.tick()

    def on_pause(self, request, response):
        response.success, response.message = self.remote.pause()
        return response

    def on_resume(self, request, response):
        response.success, response.message = self.remote.resume()
        return response

    def on_stop(self, request, response):
        canceled = [] if self.remote.done else self.remote.cancel_in_flight("the learner was stopped (~/stop)")
        self.publish(canceled)
        response.success, response.message = self.remote.stop(len(canceled), self.now())
        return response

    def close(self):
        canceled = [] if self.remote.done else self.remote.cancel_in_flight("the learner stopped")
        self.publish(canceled)
        if canceled:
            time.sleep(0.3)                          # the cancel requests leave before the node goes
        self.folder.close()


def main(args=None):
    return node_main(LearnerNode, args)
