"""``dmp-learning fit``: a DMP fitted to a demonstration recorded in a bag, written to a model file (ROS-free).

The command line (:mod:`dmp_learning.tools.cli`) and the demo (:mod:`dmp_learning.tools.demo`) both call
:func:`fit_bag`.  The fit itself is :func:`dmp_learning.core.demonstration.fit_recording` (resample, trim the
still ends, Eq. 3); with ``coordination`` the model also stores a PCA coordination matrix of that rank
(Sec. III-B), computed from the demonstration and any coaching demonstrations (Sec. III-C).  Errors are
ValueErrors naming the command's option (``--robot``, ``--coordination``, ...).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..bags.reader import Bag, joint_states
from ..bags.types import RECORDING_INFO
from ..core.coordination import pca, reconstruction_error
from ..core.demonstration import fit_recording

MODEL_SUFFIXES = (".yaml", ".yml", ".npz")


def fit_bag(bag_path, output, *, topic=None, joints=None, robot=None, n_basis=30, rate=None, still_threshold=0.005,
            smoothing=0.5, coordination=None, coach=(), echo=print, warn=None):
    """Fit the JointState recording of ``bag_path`` and save the DMP to ``output`` (.yaml, .yml or .npz).

    ``joints``: comma-separated names (default: the recording's, else all in the messages).  ``robot``: a robot
    name or URDF path whose joints (those of ``joints`` if given) are fitted in its order.  ``coordination``:
    rank R of a coordination matrix stored in the model; ``coach``: bags of coaching demonstrations for it.
    What the fit reports goes to ``echo``; the bag's warnings to ``warn`` (default: stderr).  Returns the
    :class:`~dmp_learning.core.demonstration.FitReport`.
    """
    if warn is None:
        warn = lambda line: print(line, file=sys.stderr)      # noqa: E731
    out = Path(output)
    if out.suffix not in MODEL_SUFFIXES:
        raise ValueError(f"--output must end in .yaml, .yml or .npz, got {out.name!r}")
    bag = Bag(bag_path)
    joints = [j.strip() for j in joints.split(",") if j.strip()] if joints else None
    if robot is not None:
        from ..robot.model import load_robot
        try:
            model = load_robot(robot, joints=joints)
        except ValueError as exc:
            raise ValueError(f"--robot{'/--joints' if joints else ''}: {exc}") from None
        joints = list(model.joint_names)             # the robot's order, whatever the bag's or --joints's
    meta = {"source": str(bag.path)}
    info_topics = [t for t, m in bag.types.items() if m == RECORDING_INFO]
    if info_topics:
        info = next(msg for *_, msg in bag.messages(info_topics[:1]))
        meta.update(robot=str(info.robot), topic=str(info.topic))
        joints = joints or [str(j) for j in info.joint_names] or None
    if robot is not None:
        meta["robot"] = str(robot)
    t, names, q, _, _ = joint_states(bag, topic, joints)
    for warning in bag.warnings:
        warn(f"warning: {warning}")
    report = fit_recording(t, q, n_basis=n_basis, rate=rate, still_threshold=still_threshold,
                           smoothing=smoothing, joint_names=names, metadata=meta)
    echo(report.text())
    if coach and not coordination:
        raise ValueError("--coach needs --coordination R (the rank of the coordination matrix to compute)")
    if coordination:
        if coordination > len(names):
            raise ValueError(f"--coordination must be at most the number of joints ({len(names)}), "
                             f"got {coordination}")
        forcing = report.dmp.forcing().T
        k_co, sigma = pca(forcing, coordination)
        if coach:
            from ..core.coordination import coordination_matrix
            from ..core.demonstration import moving_part, smoothing_window
            from ..core.dmp import differentiate
            dt = report.dmp.dt
            window = smoothing_window(smoothing, dt)
            demos = [(report.q, *differentiate(report.q, dt, window))]
            for path in coach:
                t_c, _, q_c, _, _ = joint_states(Bag(path), topic, names)
                _, q_c, window_c, _ = moving_part(t_c, q_c, 1.0 / dt, still_threshold, smoothing)
                demos.append((q_c, *differentiate(q_c, dt, window_c)))
            k_co = coordination_matrix(report.dmp, demos, coordination)
            echo(f"coordination matrix from the demonstration and {len(coach)} coaching demonstration(s)")
        kept = 1.0 - reconstruction_error(forcing, k_co) / max(float(np.sum(sigma**2)), 1e-300)
        report.dmp.metadata["k_co"] = k_co.tolist()
        echo(f"coordination matrix r = {coordination}: keeps {100 * kept:.2f} % of the demonstration's "
             f"forcing-term variance (singular values {', '.join(f'{s:.3g}' for s in sigma)})")
    report.dmp.save(out)
    echo(f"wrote {out}")
    return report
