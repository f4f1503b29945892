"""Positions of frames for batches of configurations: numpy joint by joint, or Pinocchio's loop."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...core.validation import finite_array

#: Joint types :func:`frame_position` computes itself (``JointModel.shortname()``); nq = 2 for the unbounded
#: revolute joints (RUB*), whose configuration is (cos, sin).
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
             "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_SUPPORTED = frozenset(_REVOLUTE + _PRISMATIC)
#: Least number of configurations :func:`frame_position` computes with numpy: its fixed cost (some 50 us per
#: joint on the path) is more than pinocchio's loop takes for fewer.
_VECTORISED_FROM = 200


def frame_position(robot, q, frame):
    """Position of ``frame`` in the base (world) frame for one or a batch of configurations.

    Parameters
    ----------
    robot : RobotModel
    q : array_like, shape (nq,), (N, nq) or (K, N, nq)
        Joint configurations.
    frame : str
        Frame name (e.g. ``"toolplate"`` on the WAM).

    Returns
    -------
    ndarray, shape q.shape[:-1] + (3,)
        Positions in metres, in the URDF base frame (for the WAM: the base mounting face, 0.346 m below the
        shoulder frame 0 that libbarrett reports in).

    Notes
    -----
    Vectorised over the configurations: the frame's position on its parent joint is carried joint by joint
    down to the base (``p <- jointPlacement * M_joint(q) * p``, numpy operations on all configurations at
    once), through the joints on the path from the base to the frame only.  For the 11 x 1901 configurations
    of a circle-benchmark update on the WAM that is about 5 times faster than pinocchio's
    ``forwardKinematics`` + ``updateFramePlacement`` per configuration (1.4 to 3.5 us each, by machine); the
    numpy path has a fixed cost of some 50 us per joint, so fewer than :data:`_VECTORISED_FROM` (200)
    configurations still go through pinocchio one at a time.  Joint types handled: revolute (``RX``/``RY``/``RZ``,
    ``RevoluteUnaligned``, and the unbounded ``RUBX``/``RUBY``/``RUBZ``, ``RevoluteUnboundedUnaligned`` whose
    configuration (cos, sin) is used as given, as pinocchio does) and prismatic (``PX``/``PY``/``PZ``,
    ``PrismaticUnaligned``).  With any other joint on the path (free-flyer, spherical, planar, composite,
    mimic, ...) the positions come from pinocchio's loop, so they are always pinocchio's.  Only the loop writes
    ``robot.data``.
    """
    fid = robot.frame_id(frame)
    model, data = robot.model, robot.data
    q = finite_array(q, "q", ndim=(1, 2, 3))
    if q.shape[-1] != model.nq:
        raise ValueError(f"q must have shape (nq,), (N, nq) or (K, N, nq) with nq = {model.nq}, got {q.shape}")
    flat = q.reshape(-1, model.nq)
    vectorised = len(flat) >= _VECTORISED_FROM
    path, jid = [], model.frames[fid].parentJoint   # the joints from the frame's parent joint down to the base
    while vectorised and jid > 0:
        vectorised = model.joints[jid].shortname() in _SUPPORTED
        path.append(jid)
        jid = model.parents[jid]
    if vectorised:
        points = model.frames[fid].placement.translation[:, None]      # (3, 1), then (3, N): x, y, z rows
        for jid in path:
            points = _joint_transform(model, jid, flat, points)
        out = np.array(np.broadcast_to(points.T, (flat.shape[0], 3)))   # a new, writable (N, 3) array
    else:
        out = np.empty((flat.shape[0], 3))
        for i, qi in enumerate(flat):
            pin.forwardKinematics(model, data, qi)
            out[i] = pin.updateFramePlacement(model, data, fid).translation
    return out.reshape(q.shape[:-1] + (3,))


def forward_kinematics(robot, q):
    """Position of the robot's end-effector frame (:attr:`RobotModel.ee_frame`) for a batch of configurations.

    Parameters
    ----------
    robot : RobotModel
    q : array_like, shape (nq,), (N, nq) or (K, N, nq)

    Returns
    -------
    ndarray, shape q.shape[:-1] + (3,)
        End-effector positions (m) in the base frame.

    See Also
    --------
    frame_position : the same for any named frame.
    """
    return frame_position(robot, q, robot.ee_frame)


def _joint_transform(model, jid, q, points):
    """``jointPlacements[jid] * M_joint(q) * points``: points (3, N) or (3, 1) given in the frame of joint
    ``jid`` (a :data:`_REVOLUTE` or :data:`_PRISMATIC` joint), in the frame of its parent joint, for the N
    configurations ``q`` (N, nq).

    The joint's unit axis ``a`` is the angular (revolute) or linear (prismatic) part of its motion subspace
    ``S``, which does not depend on q (pinocchio 4.1's Python bindings give no ``axis`` for
    ``RevoluteUnboundedUnaligned``).  With the placement ``(R, t)``, a revolute joint maps ``p`` to
    ``c R (I - a a^T) p + s R [a]x p + R a a^T p + t`` (Rodrigues), a prismatic one to ``R p + q R a + t``.
    """
    joint, placement = model.joints[jid], model.jointPlacements[jid]
    rotation, translation = placement.rotation, placement.translation[:, None]
    jdata = joint.createData()
    joint.calc(jdata, pin.neutral(model))
    motion = np.asarray(jdata.S, dtype=float).ravel()
    value = q[:, joint.idx_q]
    if joint.shortname() in _PRISMATIC:
        return _times(rotation, points) + (rotation @ motion[:3])[:, None] * value + translation
    a = motion[3:]
    along = np.outer(rotation @ a, a)                                   # R a a^T
    skew = rotation @ np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])   # R [a]x
    terms = _times(np.concatenate((rotation - along, skew, along)), points)    # (9, N)
    if joint.nq == 2:                               # unbounded revolute: (cos, sin), used as given (as pinocchio)
        c, s = value, q[:, joint.idx_q + 1]
    else:
        c, s = np.cos(value), np.sin(value)
    return c * terms[0:3] + s * terms[3:6] + terms[6:9] + translation


def _times(matrix, points):
    """``matrix @ points`` (m, 3) x (3, N) by numpy's own loop: under a busy CPU, OpenBLAS's threads made the
    BLAS product of so thin a matrix up to ten times slower than all the rest of :func:`frame_position`."""
    return np.einsum("ij,jn->in", matrix, points)
