"""The circle task of the built-in demonstration and the benchmark's plants.

The task is built from the *initial motion* the DMP reproduces (its noise-free rollout), as in the paper
("from this initial motion ... the best circle fitting the initial trajectory was computed"): the learner
needs only the model file, and sensor noise of the recording does not enter the target.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .specification import DEMO_RATE, FRICTION_SHARE, N_BASIS


def circle_task(dmp, robot, **kw):
    """The circle task of the DMP's initial motion (noise-free rollout, from rest as the generator sends it to
    the robot), on the DMP's grid."""
    from ....tasks.circle import CircleTask

    y, _, _ = dmp.rollout(from_rest=True)
    return CircleTask.from_demonstration(robot, dmp.times(), y, trim=False, **kw)


def builtin_dmp(robot, rate=DEMO_RATE, n_basis=N_BASIS, seed=0):
    """The DMP of the built-in taught circle (what recording the teach-mode sim and fitting gives)."""
    from ....core.demonstration import fit_recording
    from ....robot.teach import circle_demonstration

    t, q = circle_demonstration(robot, seed=seed)
    return fit_recording(t, q, n_basis=n_basis, rate=rate, joint_names=list(robot.joint_names),
                         metadata={"robot": robot.name, "source": "built-in teach demonstration"}).dmp


def mismatch_friction(robot, share=FRICTION_SHARE):
    """Viscous friction (N m s/rad) of the mismatched plant: ``share * tau_max`` per joint.

    The reference (``wam7.md``) gives no friction figures for the WAM, so the value is chosen, not measured.
    Its joints are backdrivable cable drives (no harmonic gears), so friction is a small share of what the
    motors deliver; 1 % of each joint's continuous torque per rad/s gives (0.63, 0.84, 0.50, 0.27, 0.069, 0.069,
    0.014) N m s/rad, i.e. 0.34, 0.29 and 0.12 N m on J1, J2 and J4 at the circle's peak speeds of 0.54, 0.35 and
    0.45 rad/s (wam7.md, Sec. 5): a fifth of J1's peak torque on the circle (1.7 N m) and 1-3 % of J2's and J4's
    (21.7 and 4.5 N m, mostly gravity), while the payload's weight adds 8.7 and 3.5 N m there.  Scaling
    with the torque limit gives the wrist's small motors (0.356 N m continuous against 1.49 N m) a
    proportionally small friction, as their smaller gearing and bearings have.  The friction term stays far
    inside the integrator's stability limit at 500 Hz (``h lambda`` below 0.1).
    """
    return float(share) * np.asarray(robot.tau_max, dtype=float)


class CircleSetup(NamedTuple):
    """What every run of the benchmark shares: the WAM, the DMP of the built-in circle and its task."""

    robot: object
    dmp: object
    task: object


_SETUP = {}


def circle_setup(rate):
    """The :class:`CircleSetup` of a DMP rate (built once per worker process and rate)."""
    if rate not in _SETUP:
        from ....robot.model import load_robot
        robot = load_robot("wam7")
        dmp = builtin_dmp(robot, rate=rate)
        _SETUP[rate] = CircleSetup(robot, dmp, circle_task(dmp, robot))
    return _SETUP[rate]
