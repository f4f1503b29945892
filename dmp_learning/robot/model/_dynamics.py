"""Joint torques for batches of trajectories (Pinocchio's rnea, in parallel over samples)."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...core.validation import finite_array


def inverse_dynamics(robot, q, qd, qdd):
    """Joint torques ``M(q) qdd + h(q, qd)`` (Pinocchio's rnea) for every sample of one or a batch of
    trajectories.

    Parameters
    ----------
    robot : RobotModel
    q : array_like, shape (..., nq)
        Configurations (``nq = nv`` for revolute and prismatic joints).
    qd, qdd : array_like, shape (..., nv)
        Velocities and accelerations, with the same leading shape as ``q``.

    Returns
    -------
    ndarray, shape (..., nv)

    Notes
    -----
    All samples go to one ``pinocchio.rneaInParallel`` call (one thread), vectorised over time and rollouts;
    the model's armature (rotor inertias) is included, as in every rnea of the model.
    """
    model = robot.model
    q = finite_array(q, "q")
    if q.ndim < 1 or q.shape[-1] != model.nq:
        raise ValueError(f"q must have shape (..., nq) with nq = {model.nq}, got {q.shape}")
    qd = finite_array(qd, "qd", shape=q.shape[:-1] + (model.nv,))
    qdd = finite_array(qdd, "qdd", shape=qd.shape)
    lead = q.shape[:-1]
    columns = [np.asfortranarray(a.reshape(-1, a.shape[-1]).T) for a in (q, qd, qdd)]
    if columns[0].shape[1] == 0:
        return np.zeros(lead + (model.nv,))
    tau = pin.rneaInParallel(1, pin.ModelPool(model, 1), *columns)
    return np.asarray(tau).T.reshape(lead + (model.nv,))
