"""Fit a DMP to a demonstration recorded in a bag and learn the paper's circle task with ask/tell (Sec. IV-B).

The demonstration is a rosbag2 MCAP bag of sensor_msgs/JointState, as the recorder node writes it.  Without
--bag the script first writes one with plain rosbags: the built-in taught circle of the WAM (a person guiding
the wrist once round a 10 cm circle, with uneven speed and sensor noise), 4 s at 100 Hz.  It fits a DMP as
``dmp-learning fit`` does (resample, trim the still ends, Eq. 3), then runs PI2-CMA with the coordination
matrix update (CMU) as an explicit ask/tell loop, the executed motion being the commanded one (no simulator).

    python examples/learn_from_bag.py [--out DIR] [--updates N] [--bag RECORDING]

Writes DIR/demonstration/ (the bag, reused when it exists), DIR/circle.yaml and DIR/learn_from_bag.png.
"""
import argparse
from pathlib import Path

import matplotlib
import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.robot.model import forward_kinematics, load_robot
from dmp_learning.robot.teach import circle_demonstration
from dmp_learning.tasks import Rollout, TaskContext, make_task
from dmp_learning.tools.fit import fit_bag

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("output/examples"), help="folder for the outputs")
parser.add_argument("--updates", type=int, default=30, help="PI2 updates of 10 rollouts each")
parser.add_argument("--bag", type=Path, help="a JointState recording of the WAM (default: write one)")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)
robot = load_robot("wam7")

if args.bag is None:                             # 1. a demonstration bag, written with plain rosbags
    args.bag = args.out / "demonstration"
    if not args.bag.exists():
        t, q = circle_demonstration(robot, duration=4.0, rate=100.0, hold=0.5, seed=3)
        store = get_typestore(Stores.ROS2_JAZZY)
        JointState, Header, Time = (store.types[name] for name in ("sensor_msgs/msg/JointState",
                                    "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
        with Writer(args.bag, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
            topic = bag.add_connection("/joint_states", JointState.__msgtype__, typestore=store)
            for ns, position in zip(np.round(t * 1e9).astype(int).tolist(), q):
                msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                                 name=list(robot.joint_names), position=position, velocity=np.zeros(0),
                                 effort=np.zeros(0))
                bag.write(topic, ns, store.serialize_cdr(msg, JointState.__msgtype__))

# 2. The DMP, as `dmp-learning fit RECORDING --n-basis 15 --rate 50 -o circle.yaml` makes it.
dmp = fit_bag(args.bag, args.out / "circle.yaml", n_basis=15, rate=50.0).dmp
# 3. The task: the wrist along the circle fitted to the initial motion, plus the accelerations.
task = make_task("circle", TaskContext.from_dmp(dmp, robot))


def costs(theta, theta_e=None):
    """Immediate costs (K, N) of the DMPs with these weights, started at rest as the robot starts."""
    y, yd, ydd = dmp.rollout(theta, theta_e, from_rest=True)
    return task.evaluate(Rollout(t=dmp.times(), q=y, qd=yd, qdd=ydd, q_cmd=y, qd_cmd=yd, qdd_cmd=ydd,
                                 robot=robot)).costs


# 4. PI2-CMA with CMU as ask/tell: explore, score, update; the noise-free policy's cost after each update.
learner = Learner(dmp, LearnConfig(coordination="cmu", variance=1.0, n_updates=args.updates, n_rollouts=10,
                                   seed=0))
curve = [costs(dmp.theta).sum()]
for _update in range(args.updates):
    eps = learner.ask()                                      # exploration noise of the 10 rollouts
    learner.tell(eps, costs(*learner.weights(learner.mean + eps)))
    curve.append(costs(*learner.weights()).sum())
print(f"initial cost: {curve[0]:.6g}\nlearned cost: {curve[-1]:.6g}")
print(f"coordination dimension r: {dmp.n_dof} -> {learner.r}")

# 5. The picture: the wrist's distance from its target along the movement, and the learning curve.
fig, (ax, ax_cost) = plt.subplots(1, 2, figsize=(11, 4))
for label, model, colour in (("before", dmp, "tab:grey"), ("after", learner.to_dmp(), "tab:blue")):
    wrist = forward_kinematics(robot, model.rollout(from_rest=True)[0])
    distance = 1e3 * np.linalg.norm(wrist - task.targets, axis=1)
    print(f"wrist RMS distance from the circle {label} learning: {np.sqrt(np.mean(distance**2)):.2f} mm")
    ax.plot(dmp.times(), distance, color=colour, label=f"{label} learning")
ax.set(xlabel="t (s)", ylabel="wrist distance from its target (mm)", title="tracking the circle")
ax.legend()
ax_cost.semilogy(curve)
ax_cost.set(xlabel="update", ylabel="cost of the noise-free policy", title="PI2-CMA with CMU")
fig.tight_layout()
fig.savefig(args.out / "learn_from_bag.png", dpi=100)
print(f"wrote {args.out / 'learn_from_bag.png'}")
