"""``learner``: improves a demonstrated movement on the robot by trial and error (PI2 / PI2-CMA, CMU).

Each update draws ``n_rollouts`` explorations plus the noise-free policy (:mod:`dmp_learning.run`), sends
their DMP weights to the ``generator`` (``rollout/request``, with the chosen worker's namespace), and
gathers executed trajectories from the workers' ``<ns>/batch/result`` topics and refusals from
``rollout/result``.  Workers are the simulators (or robot drivers) whose ``<ns>/batch/request`` topic has a
subscriber; they are discovered continuously (parameter ``workers``: ``[auto]`` or explicit namespaces).
Every rollout is logged to ``<output>/rollouts`` (MCAP) before the update that uses it; after every update
the learner writes ``checkpoint.npz`` and ``learned.yaml``, and at the end ``summary.md`` and
``learning_curve.png``.

Parameters: see ``config/learner.yaml`` (every default is the seed paper's where it gives one).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from .. import wire
from ..bags import records
from ..bags.writer import BagWriter
from ..checkpoint import load_checkpoint, save_checkpoint
from ..dispatch import Dispatcher
from ..dmp import Dmp
from ..experiments.circle import circle_task, write_summary
from ..learning import LearnConfig, Learner
from ..run import LearningRun, Outcome
from .common import REQUEST_DEPTH, ParameterError, bulk_qos, declare, node_main, non_negative, one_of, positive

RESULT_SUFFIX = "/batch/result"
REQUEST_SUFFIX = "/batch/request"


def _coordination(value):
    value = str(value).strip()
    if value in ("none", "cmu", "model"):
        return value
    if value.isdigit() and int(value) >= 1:
        return int(value)
    raise ValueError(f"expected none, cmu, model or a positive integer r, got {value!r}")


class LearnerNode(Node):
    def __init__(self):
        super().__init__("learner")
        p = lambda *a, **k: declare(self, *a, **k)
        model = p("model", "", "DMP model file from dmp-learning fit")
        self.robot_name = p("robot", "wam7", "robot the task's forward kinematics uses")
        p("task", "circle", "task: circle (Sec. IV-B)", one_of("circle"))
        raw = dict(
            strategy=p("strategy", LearnConfig.strategy, "standard | relevant | dual",
                       one_of("standard", "relevant", "dual")),
            n_explore=p("n_explore", LearnConfig.n_explore, "M directions or second-layer kernels",
                        lambda v: int(positive(v))),
            variance=p("variance", LearnConfig.variance, "initial exploration variance", positive),
            eliteness=p("eliteness", LearnConfig.eliteness, "PI2 eliteness h", positive),
            cma=p("cma", LearnConfig.cma, "covariance adaptation (PI2-CMA)"),
            decay=p("decay", LearnConfig.decay, "exploration decay gamma_e", positive),
            floor=p("floor", -1.0 if LearnConfig.floor is None else LearnConfig.floor,
                    "minimum exploration variance; < 0: 1 % of variance"),
            eta=p("eta", LearnConfig.eta, "CMU threshold on sigma_1 / sigma_r", positive),
            alpha=p("alpha", LearnConfig.alpha, "CMU filter weight", positive),
            r_min=p("r_min", LearnConfig.r_min, "CMU never goes below this r", lambda v: int(positive(v))),
            n_updates=p("n_updates", LearnConfig.n_updates, "PI2 updates", lambda v: int(non_negative(v))),
            n_rollouts=p("n_rollouts", LearnConfig.n_rollouts, "rollouts per update", lambda v: int(positive(v))),
            seed=p("seed", LearnConfig.seed, "seed of the exploration noise"))
        coordination = p("coordination", "cmu", "none | cmu | model (K_co stored in the model) | r",
                         _coordination)
        raw["floor"] = None if raw["floor"] < 0 else raw["floor"]
        self.output = Path(p("output", "learning_run", "output folder (resumed if it holds a checkpoint)"))
        workers = p("workers", ["auto"], "worker namespaces, or [auto] to discover them")
        timeout = p("rollout_timeout", 30.0, "s before a rollout is retried on another worker", positive)
        in_flight = p("max_in_flight", 2, "rollouts sent to one worker at a time (1 for a real-time robot)",
                      lambda v: int(positive(v)))
        attempts = p("max_attempts", 3, "tries per rollout before it counts as failed", lambda v: int(positive(v)))
        self.no_worker_timeout = p("no_worker_timeout", 60.0, "s to wait for a worker before stopping", positive)
        if not model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        try:
            dmp = Dmp.load(model)
            k_co = None
            if coordination == "model":
                if "k_co" not in dmp.metadata:
                    raise ValueError(f"coordination=model but {model} holds no k_co (use fit --coordination R)")
                k_co = np.array(dmp.metadata["k_co"], dtype=float)
                raw["coordination"] = k_co.shape[1]
            else:
                raw["coordination"] = coordination
            cfg = LearnConfig(**raw)
            from ..robot.model import load_robot
            robot = load_robot(self.robot_name)
            if list(robot.joint_names) != list(dmp.joint_names):
                raise ValueError(f"model joints {dmp.joint_names} are not {self.robot_name}'s {robot.joint_names}")
            learner = Learner(dmp, cfg, k_co=k_co)
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self.dmp, self.cfg = dmp, cfg
        self.task = circle_task(dmp, robot)
        self.run = LearningRun(learner, self.task, run_id=f"r{int(time.time())}")
        self.output.mkdir(parents=True, exist_ok=True)
        self.resumed, self.reusable = False, {}
        ckpt = self.output / "checkpoint.npz"
        if ckpt.exists():
            from ..analysis import logged_outcomes
            try:
                load_checkpoint(ckpt, self.run)
                # rollouts of the interrupted update that were logged before the crash are not executed again
                self.reusable = logged_outcomes(self.output, self.run.update, dmp.n_dof)
            except ValueError as exc:
                raise ParameterError(f"output: {exc}") from exc
            self.resumed = True
        self.bag = BagWriter(self._new_bag_path())
        self.config = {"model": str(model), "robot": self.robot_name, "task": "circle",
                       **cfg.to_dict(), "coordination_param": str(coordination),
                       "workers": list(workers), "rollout_timeout": timeout, "max_attempts": attempts,
                       "resumed_at_update": self.run.update if self.resumed else None,
                       "joint_names": list(dmp.joint_names), "dt": dmp.dt, "n_steps": dmp.n_steps}
        records.write_run_config(self.bag, self.config, time.time_ns())
        self.qos = bulk_qos()
        small = bulk_qos(REQUEST_DEPTH)
        self.requests = self.create_publisher(Float64MultiArray, "rollout/request", small)
        self.create_subscription(Float64MultiArray, "rollout/result", self.on_refusal, small)
        self.explicit_workers = [w for w in workers if w != "auto"]
        self.dispatcher = Dispatcher(timeout=timeout, max_attempts=attempts, max_in_flight=in_flight)
        self.result_subs = {}
        self.done, self.exit_code = False, 0
        self.started = time.monotonic()
        self.no_worker_since, self.warned = time.monotonic(), False
        self.update_started = None
        self._update_stamp = None
        self.rollouts_done = 0
        self.reused = 0
        self._last_discovery = 0.0
        self.create_timer(0.02, self.tick)
        what = f"resuming at update {self.run.update}" if self.resumed else "starting"
        self.get_logger().info(f"{what}: {cfg.strategy} exploration, coordination {coordination} "
                               f"(r = {learner.r}), {cfg.n_updates} updates x {cfg.n_rollouts} rollouts -> {self.output}")

    def _new_bag_path(self):
        base = self.output / "rollouts"
        if not base.exists():
            return base
        i = 1
        while (self.output / f"rollouts.{i}").exists():
            i += 1
        return self.output / f"rollouts.{i}"

    # --------------------------------------------------------------------------------------------- workers
    def discover(self):
        names = set()
        if self.explicit_workers:
            candidates = [w.rstrip("/") for w in self.explicit_workers]
        else:
            candidates = [t[: -len(REQUEST_SUFFIX)] for t, _ in self.get_topic_names_and_types()
                          if t.endswith(REQUEST_SUFFIX)]
        for ns in candidates:
            # a batch simulator listens on <ns>/batch/request, a robot driven in real time on <ns>/joint_reference
            if self.count_subscribers(ns + REQUEST_SUFFIX) > 0 or (
                    self.explicit_workers and self.count_subscribers(ns + "/joint_reference") > 0):
                if ns not in self.result_subs:
                    self.result_subs[ns] = self.create_subscription(
                        Float64MultiArray, ns + RESULT_SUFFIX, lambda m, ns=ns: self.on_result(ns, m), self.qos)
                # a worker counts once its results can reach us and the generator can reach it
                if self.result_subs[ns].get_publisher_count() > 0 and self.requests.get_subscription_count() > 0:
                    names.add(ns)
        back, gave_up = self.dispatcher.set_workers(names)
        if back:
            self.get_logger().warning(f"worker(s) lost; {len(back)} rollout(s) will run elsewhere")
        for jid in gave_up:
            self.get_logger().warning(f"rollout {jid} lost with its worker {self.dispatcher.max_attempts} times; "
                                      f"giving up")
            self.run.record(jid, Outcome("failed", "lost with its worker on every try"))
        return names

    # ------------------------------------------------------------------------------------------------ loop
    def tick(self):
        now = time.monotonic()
        if now - self._last_discovery > 0.5:
            self._last_discovery = now
            if self.discover():
                self.no_worker_since, self.warned = None, False
            else:
                if self.no_worker_since is None:
                    self.no_worker_since = now
                if not self.warned:
                    what = "no worker is up" if self.requests.get_subscription_count() else "the generator is not up"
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
        for jid, worker in self.dispatcher.assign(now):
            job = self.run.job(jid)
            groups = {"theta": job.theta.reshape(1, -1)}
            if job.theta_e is not None:
                groups["theta_e"] = job.theta_e.reshape(1, -1)
            self.requests.publish(wire.to_msg(wire.pack("rollout_request", jid, groups, list(self.dmp.joint_names),
                                                        worker=worker)))
        for jid, worker, gave_up in self.dispatcher.expire(now):
            self.get_logger().warning(f"rollout {jid} timed out on {worker}; "
                                      + ("giving up" if gave_up else "retrying elsewhere"))
            if gave_up:
                self.run.record(jid, Outcome("failed", f"no result after {self.dispatcher.max_attempts} tries",
                                             worker))
        if not self.run.pending:
            self.complete_update(now)

    def on_result(self, worker, msg):
        try:
            pkt = wire.from_msg(msg)
        except ValueError as exc:
            self.get_logger().error(f"malformed result from {worker}: {exc}")
            return
        if not self.dispatcher.complete(pkt.id, worker):
            return                                  # a late duplicate, or another run's result
        if pkt.meta.get("status") != "ok":
            self.run.record(pkt.id, Outcome("failed", pkt.meta.get("detail", "worker error"), worker))
            return
        try:
            outcome = Outcome("ok", worker=worker, t=pkt.group("t"), q=pkt.group("q"), qd=pkt.group("qd"),
                              qdd=pkt.group("qdd"), effort=pkt.group("effort"))
        except ValueError as exc:                       # a driver that sends other columns or joints
            self.get_logger().error(f"unusable result for {pkt.id} from {worker}: {exc}")
            outcome = Outcome("failed", f"unusable result: {exc}", worker)
        self.run.record(pkt.id, outcome)                 # scoring problems also turn it into "failed"
        if outcome.status != "ok":
            self.get_logger().error(f"rollout {pkt.id} from {worker} failed: {outcome.detail}")
            return
        # logged at once (handed to the OS): a crash before the update ends loses no executed rollout
        records.write_rollouts(self.bag, [self.run.job(pkt.id)], [outcome], self.cfg.strategy, self._stamp(),
                               self.dmp.n_dof)
        self.rollouts_done += 1

    def on_refusal(self, msg):
        try:
            pkt = wire.from_msg(msg)
        except ValueError:
            return
        if self.dispatcher.complete(pkt.id, pkt.meta.get("worker")):
            self.run.record(pkt.id, Outcome("refused", pkt.meta.get("detail", ""), pkt.meta.get("worker", "")))

    def _stamp(self):
        """Log time of the current update's records: its rollouts and its Update share it (see analysis)."""
        if self._update_stamp is None:
            self._update_stamp = time.time_ns()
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
        self.progress(rec, now)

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
        self.get_logger().info(f"update {rec.update}/{self.run.n_updates}: cost {rec.noise_free_cost:.4g} "
                               f"(initial {self.run.noise_free_costs[0]:.4g}), r {rec.r}, {rate:.1f} rollouts/s, "
                               f"ETA {eta / 60:.1f} min{extra}")

    def finish(self):
        if self.done:
            return
        path = write_summary(self.output, self.run, self.config, time.monotonic() - self.started)
        self.get_logger().info(f"done: cost {self.run.noise_free_costs[0]:.4g} -> {self.run.noise_free_costs[-1]:.4g}, "
                               f"r {self.run.dims[0]} -> {self.run.dims[-1]}; summary in {path}")
        self.done = True

    def close(self):
        self.bag.close()


def main(args=None):
    return node_main(LearnerNode, args)
