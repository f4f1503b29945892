"""Fit a DMP to a minimum-jerk movement and learn the paper's via-point task in-process (Fig. 4, Eq. 12).

A planar arm of ten 0.1 m links must pass its tool through (0.5, 0.5) m at t = 0.3 s and end at
(0, 0.6955) m at t = 0.5 s, moving smoothly.  The demonstration is a minimum-jerk joint movement (plain
arrays); ``Dmp.fit`` turns it into a DMP, and ``learn`` runs PI2 on its weights: each update's rollouts
are one batched DMP rollout scored by the task, no robot and no ROS involved.

    python examples/learn_viapoint.py [--out DIR] [--updates N]

Writes DIR/learn_viapoint.png (the arm before and after learning, the cost per update) and the learned
model DIR/viapoint_learned.yaml, which ``dmp-learning play`` or the generator node can execute.
"""
import argparse
from pathlib import Path

import matplotlib
import numpy as np

from dmp_learning.core.dmp import Dmp
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime.run import learn
from dmp_learning.tasks import Rollout
from dmp_learning.tasks.viapoint import ViaPointTask

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("output/examples"), help="folder for the outputs")
parser.add_argument("--updates", type=int, default=100, help="PI2 updates of 10 rollouts each")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# 1. The demonstration: times (26,) and joint angles (26, 10) from rest to the goal angles, with derivatives.
task = ViaPointTask()
t, y, yd, ydd = task.demonstration()
# 2. The DMP (Eqs. 1-3): 10 kernels per joint, fitted by least squares.
dmp = Dmp.fit(t, y, n_basis=10, yd=yd, ydd=ydd)
# 3. PI2-CMA on all weights (no coordination matrix); each update explores 10 rollouts.
learner = Learner(dmp, LearnConfig(strategy="standard", coordination="none", variance=1e3,
                                   n_updates=args.updates, n_rollouts=10, seed=0))
history = learn(learner, task)                  # history.cost[u]: the noise-free policy after u updates
learned = learner.to_dmp()
learned.save(args.out / "viapoint_learned.yaml")

print(f"initial cost: {history.cost[0]:.6g}")
print(f"learned cost: {history.cost[-1]:.6g}")
(before, _, acc_before), (after, _, acc_after) = dmp.rollout(), learned.rollout()
for label, q, qdd in (("before", before, acc_before), ("after", after, acc_after)):
    errors = task.evaluate(Rollout(t=t, q=q, qdd_cmd=qdd)).errors
    print(f"tool distances {label} learning (mm): "
          + ", ".join(f"{name} {1e3 * value:.1f}" for name, value in errors.items()))

# 4. The picture: the arm at the via-point time and the tool path, before and after; the learning curve.
fig, (ax, ax_cost) = plt.subplots(1, 2, figsize=(11, 4.5))
i_via = int(np.argmin(np.abs(t - task.t_via)))
for label, q, colour in (("before", before, "tab:grey"), ("after", after, "tab:blue")):
    joints = np.cumsum(0.1 * np.exp(1j * np.cumsum(q[i_via])))   # link ends as complex numbers
    ax.plot(np.r_[0, joints.real], np.r_[0, joints.imag], "o-", color=colour, ms=3, alpha=0.6)
    path = task.end_effector(q)
    ax.plot(path[:, 0], path[:, 1], color=colour, lw=2, label=f"tool path {label} learning")
ax.plot(*task.via_point, "rx", ms=10, mew=2, label=f"via-point at {task.t_via} s")
ax.plot(*task.goal_point, "k+", ms=12, mew=2, label="goal")
ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="arm at the via-point time")
ax.legend(fontsize=8)
ax_cost.semilogy(history.cost)
ax_cost.set(xlabel="update", ylabel="cost of the noise-free policy", title="PI2-CMA, 10 rollouts per update")
fig.tight_layout()
fig.savefig(args.out / "learn_viapoint.png", dpi=100)
print(f"wrote {args.out / 'learn_viapoint.png'}")
