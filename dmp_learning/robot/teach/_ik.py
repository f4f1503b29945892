"""The two position-only IK solvers of the taught demonstrations (see the package docstring for which serves what)."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...core.validation import count, finite_array, positive
from ..model import frame_position

#: Joints solved by the wrist-position IK (q1, q2, q4; 0-based indices).
IK_JOINTS = (0, 1, 3)


def wrist_ik(robot, targets, q_fixed, q_start=None, tol=1e-9, damping=1e-4, max_iter=50, joints=IK_JOINTS):
    """Position-only IK of the wrist centre along a path, by damped least squares on ``joints``.

    Parameters
    ----------
    robot : RobotModel
    targets : array_like, shape (N, 3)
        Wrist-centre positions (m, base frame).
    q_fixed : array_like, shape (nq,) or (N, nq)
        Configurations supplying the joints that are *not* solved (per sample, or one for all).
    q_start : array_like, shape (nq,), optional
        Initial guess for the first sample's solved joints (default: ``q_fixed``'s first row).
    tol : float
        Convergence threshold (m) on the position error of every sample.
    damping : float
        Damping ``lambda`` (m) of ``dq = J^T (J J^T + lambda^2 I)^-1 e``.
    max_iter : int
        Iterations allowed per sample (the first sample gets ten times as many).
    joints : sequence of int
        Indices of the solved joints (3 for a well-posed position IK).

    Returns
    -------
    ndarray, shape (N, nq)

    Raises
    ------
    RuntimeError
        If a sample does not converge (e.g. the target is out of reach).
    """
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    targets = finite_array(targets, "targets", shape=(None, 3))
    n = targets.shape[0]
    q_fixed = finite_array(q_fixed, "q_fixed", ndim=(1, 2))
    q_fixed = np.broadcast_to(q_fixed, (n, robot.nq)) if q_fixed.ndim == 1 else q_fixed
    if q_fixed.shape != (n, robot.nq):
        raise ValueError(f"q_fixed must have shape ({robot.nq},) or ({n}, {robot.nq}), got {q_fixed.shape}")
    idx = np.asarray(joints, dtype=int)
    lam2 = float(damping) ** 2 * np.eye(3)
    out = np.array(q_fixed, dtype=float)
    sol = np.array(out[0, idx] if q_start is None else finite_array(q_start, "q_start", shape=(robot.nq,))[idx])
    prev = None
    lwa = pin.LOCAL_WORLD_ALIGNED
    compute_jacobian = pin.computeFrameJacobian
    for i in range(n):
        if prev is not None and i >= 2:
            guess = 2.0 * sol - prev
        else:
            guess = sol.copy()
        q = out[i]
        q[idx] = guess
        target = targets[i]
        iters = 10 * max_iter if i == 0 else max_iter
        for _ in range(iters + 1):
            jac = compute_jacobian(model, data, q, fid, lwa)
            err = target - data.oMf[fid].translation
            if err @ err < tol * tol:
                break
            j = jac[:3, idx]
            q[idx] += j.T @ np.linalg.solve(j @ j.T + lam2, err)
        else:
            raise RuntimeError(f"wrist IK did not converge at sample {i}: error {np.linalg.norm(err):.3e} m "
                               f"(target {target} out of reach?)")
        prev, sol = sol, q[idx].copy()
    return out


def tool_ik(robot, targets, q_rest, q_start=None, tol=1e-9, damping=1e-4, max_iter=100, frame=None, stride=20,
            step_tol=1e-7, bounds=None):
    """Position-only IK of a frame along a path, by damped least squares on all joints, all samples together.

    Each iteration evaluates every unconverged sample's Jacobian (one Pinocchio call each) and then, for all of
    them at once (batched NumPy), takes the damped least-squares step towards its target plus the projection
    of the pull towards its rest posture onto the null space of the Jacobian::

        J+ = J^T (J J^T + lambda^2 I)^-1,    dq = J+ e + (I - Q Q^T) (q_rest - q)

    with ``Q`` an orthonormal basis of the rows of ``J`` (QR of ``J^T``), an exact projector (the damped
    ``I - J+ J`` is not, and would leave a position error of order ``lambda^2``): a redundant arm (more than 3
    joints) settles on the solution nearest ``q_rest``.  Joint limits (``bounds``, default the robot's): a joint at
    a limit that the step would push further is left out of that step (its Jacobian column zeroed, the step
    recomputed), and every iterate is clipped into the limits.
    Warm start: every ``stride``-th sample is solved first, starting from ``q_start``; the solutions,
    interpolated linearly, start all the samples, which then converge in two or three iterations.  A sample is
    done when its position error is below ``tol`` and its last step below ``step_tol`` rad (a thousandth of the
    demonstration's sensor noise).  A path through a near-singular configuration converges slowly (the
    damping dominates) and is reported as not converged rather than solved imprecisely.

    Parameters
    ----------
    robot : RobotModel
    targets : array_like, shape (N, 3)
        Positions (m, base frame) of ``frame``.
    q_rest : array_like, shape (nq,) or (N, nq)
        Posture the null-space term pulls towards (per sample, or one for all).
    q_start : array_like, shape (nq,), optional
        Initial guess (default: ``q_rest``'s first row).
    tol : float
        Convergence threshold (m) on the position error.
    step_tol : float
        Convergence threshold (rad) on the last step of every joint.
    damping : float
        Damping ``lambda`` (m).
    max_iter : int
        Iterations allowed (in each of the two passes).
    frame : str, optional
        Frame to place (default ``robot.ee_frame``).
    stride : int
        Samples between the warm-start solutions (1: no first pass).
    bounds : (array_like, array_like), optional
        Lower and upper position bounds (nv,) the path must keep to (default ``robot.q_lower``, ``robot.q_upper``),
        e.g. :func:`gate_bounds`.

    Returns
    -------
    ndarray, shape (N, nq)

    Raises
    ------
    ValueError
        If a sample has not converged after ``max_iter`` iterations (the message names the worst one).
    """
    model = robot.model
    frame = robot.ee_frame if frame is None else frame
    fid = robot.frame_id(frame)
    if model.nq != model.nv:
        raise ValueError(f"tool_ik needs nq = nv (no continuous or free joints), robot {robot.name!r} has "
                         f"nq = {model.nq}, nv = {model.nv}")
    targets = finite_array(targets, "targets", shape=(None, 3))
    n, nv = targets.shape[0], model.nv
    q_rest = finite_array(q_rest, "q_rest", ndim=(1, 2))
    q_rest = np.broadcast_to(q_rest, (n, nv)) if q_rest.ndim == 1 else q_rest
    if q_rest.shape != (n, nv):
        raise ValueError(f"q_rest must have shape ({nv},) or ({n}, {nv}), got {q_rest.shape}")
    start = q_rest[0] if q_start is None else finite_array(q_start, "q_start", shape=(nv,))
    stride = count(stride, "stride")
    if bounds is None:
        bounds = (robot.q_lower, robot.q_upper)
    try:
        low, high = (np.broadcast_to(np.asarray(b, dtype=float), (nv,)) for b in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds must be (lower, upper), each of {nv} values") from None
    if np.any(np.isnan(low) | np.isnan(high) | (low > high)):
        raise ValueError("bounds must be (lower, upper) with lower <= upper and no NaN")
    args = (robot, fid, positive(tol, "tol"), float(damping), count(max_iter, "max_iter"),
            positive(step_tol, "step_tol"), low, high)
    q = np.array(np.broadcast_to(start, (n, nv)), dtype=float)
    if stride > 1 and n > 2 * stride:
        coarse = np.unique(np.append(np.arange(0, n, stride), n - 1))
        q_coarse, failed = _dls_path(targets[coarse], q_rest[coarse], q[coarse], *args)
        if failed is not None:
            raise _ik_error(robot, frame, targets[coarse], q_coarse, failed, n, max_iter, coarse)
        index = np.arange(n)
        q = np.stack([np.interp(index, coarse, q_coarse[:, k]) for k in range(nv)], axis=1)
    q, failed = _dls_path(targets, q_rest, q, *args)
    if failed is not None:
        raise _ik_error(robot, frame, targets, q, failed, n, max_iter)
    return q


def _dls_path(targets, q_rest, q, robot, fid, tol, damping, max_iter, step_tol, low, high):
    """The iteration of :func:`tool_ik` from the starts ``q`` (N, nv) within ``[low, high]``: ``(q, None)`` once
    every sample has converged, else ``(q, indices of the unconverged samples)``."""
    model, data = robot.model, robot.data
    n, nv = q.shape
    q = np.clip(q, low, high)
    lam2 = damping ** 2 * np.eye(3)
    jac = np.empty((n, 3, nv))
    pos = np.empty((n, 3))
    lwa = pin.LOCAL_WORLD_ALIGNED
    compute_jacobian = pin.computeFrameJacobian
    active = np.arange(n)
    for _ in range(max_iter):
        for i in active:
            jac[i] = compute_jacobian(model, data, q[i], fid, lwa)[:3]
            pos[i] = data.oMf[fid].translation
        j, err = jac[active], targets[active] - pos[active]
        qa = q[active]
        pull = q_rest[active] - qa
        step = _dls_step(j, err, pull, None, lam2)
        blocked = ((qa <= low) & (step < 0)) | ((qa >= high) & (step > 0))       # pushing against a limit
        rows = np.flatnonzero(blocked.any(axis=1))
        if rows.size:
            step[rows] = _dls_step(j[rows], err[rows], pull[rows], ~blocked[rows], lam2)
        new = np.clip(q[active] + step, low, high)
        done = (np.einsum("ij,ij->i", err, err) < tol * tol) & (np.abs(new - q[active]).max(axis=1) < step_tol)
        q[active[~done]] = new[~done]
        active = active[~done]
        if active.size == 0:
            return q, None
    return q, active


def _dls_step(j, err, pull, free, lam2):
    """The step of :func:`tool_ik` for stacked Jacobians ``j`` (m, 3, nv), errors (m, 3) and pulls (m, nv);
    joints where ``free`` (m, nv) is False are left out (their columns zeroed: they stay where they are)."""
    if free is not None:
        j = j * free[:, None, :]
        pull = pull * free
    jt = np.swapaxes(j, 1, 2)
    step = (jt @ np.linalg.solve(j @ jt + lam2, err[:, :, None]))[:, :, 0]
    basis = np.linalg.qr(jt)[0]                                                    # (m, nv, 3)
    step += pull - (basis @ (np.swapaxes(basis, 1, 2) @ pull[:, :, None]))[:, :, 0]
    return step if free is None else step * free


def _ik_error(robot, frame, targets, q, failed, n, max_iter, index=None):
    miss = np.linalg.norm(targets[failed] - frame_position(robot, q[failed], frame), axis=1)
    worst = int(failed[int(np.argmax(miss))])
    sample = worst if index is None else int(index[worst])
    return ValueError(f"tool IK did not converge for {failed.size} of {targets.shape[0]} samples in {max_iter} "
                      f"iterations (worst: sample {sample} of {n}, {miss.max():.3g} m from target "
                      f"{np.round(targets[worst], 4).tolist()}): out of reach, or held by a joint limit?")
