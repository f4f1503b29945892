"""A task of one's own, learned in-process: a planar arm's tool swings past an obstacle without touching it.

A task (dmp_learning/tasks/base.py) gets a ``Rollout``: the executed joint positions ``q`` and the commanded
accelerations ``qdd_cmd``, each (N, d), or (K, N, d) for a whole update at once.  It answers with an
``Evaluation``: immediate costs per timestep as named terms, and distances in metres.  ``KeepOut`` costs the
tool's intrusion into a disc (the obstacle plus a margin) and the accelerations; the minimum-jerk swing of a
3-link arm goes straight through the obstacle, and PI2 (``LearningRun`` driven by a ``DmpExecutor``, which
rolls each update out as one batch) learns to bend the elbow round it.

    python examples/custom_task.py [--out DIR] [--updates N]

Writes DIR/custom_task.png: the tool path before and after learning, and the cost per update.
"""
import argparse
from pathlib import Path

import matplotlib
import numpy as np

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime.run import DmpExecutor, LearningRun
from dmp_learning.tasks import Evaluation, Rollout, Task, TaskContext

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LINK = 0.3                                       # m, three links


def tool(q):
    """Tool position (..., 2) of the planar arm; ``q`` (..., 3) are angles relative to the previous link."""
    ends = LINK * np.exp(1j * np.cumsum(q, axis=-1)).sum(axis=-1)
    return np.stack([ends.real, ends.imag], axis=-1)


class KeepOut(Task):
    """Keep the tool at least ``margin`` (m) outside the disc ``centre``, ``radius`` (m), smoothly."""

    name = "keep_out"

    def __init__(self, centre, radius, margin=0.02, weight=1e4, accel_weight=1e-3):
        self.centre, self.radius, self.margin = np.asarray(centre, dtype=float), float(radius), float(margin)
        self.weight, self.accel_weight = float(weight), float(accel_weight)

    @classmethod
    def from_params(cls, context, **settings):   # what the learner node calls with its task_params
        return cls(**settings)

    def evaluate(self, rollout):
        clearance = np.linalg.norm(tool(rollout.q) - self.centre, axis=-1) - self.radius   # (N,) or (K, N)
        intrusion = np.maximum(self.margin - clearance, 0.0)
        return Evaluation.of({"intrusion": self.weight * intrusion**2,
                              "accel": self.accel_weight * np.sum(rollout.qdd_cmd**2, axis=-1)},
                             errors={"clearance": clearance.min(axis=-1)})


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("output/examples"), help="folder for the outputs")
parser.add_argument("--updates", type=int, default=40, help="PI2 updates of 10 rollouts each")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

t = np.linspace(0.0, 1.0, 101)                   # a 1 s swing at 100 Hz, the whole arm turning about its base
y, yd, ydd = minimum_jerk([-0.6, 0.9, 0.9], [0.6, 0.9, 0.9], t)
dmp = Dmp.fit(t, y, n_basis=10, yd=yd, ydd=ydd)
task = KeepOut.from_params(TaskContext.from_dmp(dmp), centre=1.05 * tool(y[50]), radius=0.13)
learner = Learner(dmp, LearnConfig(coordination="none", variance=1e3, n_updates=args.updates, n_rollouts=10,
                                   seed=0))
run = LearningRun(learner, task).drive(DmpExecutor(dmp))
print(f"initial cost: {run.noise_free_costs[0]:.6g}\nlearned cost: {run.noise_free_costs[-1]:.6g}")

fig, (ax, ax_cost) = plt.subplots(1, 2, figsize=(11, 4.5))
ax.add_patch(plt.Circle(task.centre, task.radius, color="tab:red", alpha=0.3, label="obstacle"))
for label, model, colour in (("before", dmp, "tab:grey"), ("after", learner.to_dmp(), "tab:blue")):
    q, _, qdd = model.rollout()
    clearance = task.evaluate(Rollout(t=t, q=q, qdd_cmd=qdd)).errors["clearance"]
    print(f"tool clearance {label} learning: {1e3 * clearance:.1f} mm")
    ax.plot(*tool(q).T, color=colour, lw=2, label=f"tool {label} learning")
    joints = np.r_[0, np.cumsum(LINK * np.exp(1j * np.cumsum(q[50])))]          # the arm half-way
    ax.plot(joints.real, joints.imag, "o-", color=colour, ms=3, alpha=0.5)
ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="a 3-link arm keeping out of a disc")
ax.legend(fontsize=8)
ax_cost.semilogy(run.noise_free_costs)
ax_cost.set(xlabel="update", ylabel="cost of the noise-free policy", title="PI2-CMA, 10 rollouts per update")
fig.tight_layout()
fig.savefig(args.out / "custom_task.png", dpi=100)
print(f"wrote {args.out / 'custom_task.png'}")
