"""Built-in kinesthetic-style demonstrations for the circle experiment (Secs. III-C and IV-B), ROS-free.

The paper's circle experiment starts from a person guiding the wrist of a real WAM around a circle ("very
inaccurate").  Without the robot, :func:`circle_demonstration` synthesises what such a recording looks like
and :func:`coaching_demonstration` the coaching demonstration of Sec. III-C, in which the teacher also
swings the upper-arm roll J3.

Nominal geometry (:func:`circle_reference`)
    A vertical circle of radius 0.10 m facing the robot, in the plane ``x = const`` through the wrist centre
    of the working configuration ``q_c = (0, 0.6, 0, 1.8, 0, 0, 0)``, centred there: in the URDF base frame
    ``c = (0.5835, 0, 0.5837)`` (the DH frame 0, at the shoulder, is 0.346 m above ``base_link``), normal
    ``(1, 0, 0)``, ``u = (0, 1, 0)``, ``v = (0, 0, 1)``; the path is ``c + r (cos phi u + sin phi v)``.
    Angle 0 (``y = +r``) is the start; ``phi`` grows counterclockwise as seen by the teacher facing the robot.
What the teacher does wrong (all smooth, all drawn from ``numpy.random.default_rng(seed)``)
    * Timing: still for ``hold`` s, then one loop of ``duration`` s, then still again.  The angle is
      ``phi0 + 2 pi p(t)``; the progress ``p`` is the normalised integral of a speed profile
      ``e(t) exp(g(t))``: ``e`` ramps up and down over ``ramp`` s (quintic smoothstep, so the wrist starts and
      stops at rest with zero acceleration) and ``g`` is a sum of four random sinusoids of 0.05-0.4 Hz
      (standard deviation ``speed_variation``).  ``p`` goes from 0 to exactly 1: the loop closes in angle.
    * Radius: ``r + dr(p)``, ``dr`` a sum of random sinusoids of 0.5-5 cycles per loop scaled to a peak of
      6-10 mm (for r = 0.1 m; proportional to r).  Out of plane: ``dn(p)`` along the normal, 0.5-3 cycles per
      loop, peak 2-5 mm.  Both being functions of ``p``, the wrist is still whenever ``p`` is; the end point
      misses the start point by a few mm (a quarter of what the random profiles alone would give: the teacher
      aims for the start point).
    * Grip: the wrist joints J5-J7 drift from 0 by smooth functions of ``p`` (0.3-1.5 cycles per loop, a
      peak of 0.05-0.15 rad each).  They do not move the wrist centre (the three wrist axes meet there); this
      is what the paper's experiment is about: the coordination-matrix update should find them irrelevant.
    * Coaching only: J3 follows ``swing * sin(swings * pi * p)`` (default 0.25 rad, two swings), and
      q1, q2, q4 compensate so that the wrist still follows the (wobbly) circle.
    * Sensor noise: Gaussian, ``noise_std`` (default 2e-4 rad) on every joint, drawn last (so
      ``noise_std=0`` gives the same underlying motion).
Inverse kinematics (:func:`wrist_ik`)
    Position-only, of the wrist centre, by damped least squares on q1, q2, q4 (J3 and the wrist joints are
    prescribed), one sample after the other, each warm-started by linear extrapolation of
    the two previous solutions; every sample is converged to ``tol`` (default 1e-9 m) and the result is
    checked against the joint limits.  About 1-2 Pinocchio Jacobian evaluations per sample: 22 s at 500 Hz
    take about 0.2 s.
Inside the safety gate
    Every sample of a taught loop, the start included, lies within the position bounds of the safety gate
    (:mod:`dmp_learning.runtime.safety` with its default margin: ``[lower + m R, upper - m R]``), and
    :data:`GATE_CLEARANCE` further in, room for the sensor noise and for the fitted DMP's reproduction error:
    a model fitted to the loop then passes the gate unexplored.  The WAM's circle is far inside; a radius or
    swing that leaves these bounds is a ValueError.
Any other arm of 6 or more DoF (:func:`circle_demonstration` on a robot that is not the WAM)
    The WAM's demonstration above is kept exactly as it is (benchmarks depend on it).  For any other robot the
    teacher guides the tool frame (``robot.ee_frame``) around a circle centred at the tool position of a
    posture ``q_c`` (below), in the vertical plane facing out from the base: ``normal`` is the horizontal
    direction from the base's z axis to the tool (``(1, 0, 0)`` when the tool is within 5 cm of that axis),
    ``u = z x normal``, ``v = z``, the same convention as the WAM's circle.  Timing, radius and out-of-plane
    wobble and sensor noise are drawn as above, in the same order from the same seed; the grip drift
    (0.05-0.15 rad) is applied to the posture that the null-space term pulls towards on the last three joints
    (the wrist of a 6- or 7-DoF arm), since they are not prescribed here.  Joint positions come from
    :func:`tool_ik`: position-only damped least squares on all joints with a null-space pull towards that
    posture, kept inside the gate's bounds (above), all samples iterated together (vectorised), each
    warm-started from its own previous iterate, the first from ``q_c``.
    Postures tried as ``q_c`` (:func:`teach_postures`), in turn: the default posture ``q_default``
    (:attr:`~dmp_learning.robot.model.RobotModel.q_default`), every other SRDF group state
    (:attr:`~dmp_learning.robot.model.RobotModel.postures`), then the middle of the joint ranges, each moved
    into the gate's bounds (a joint of an SRDF "home" that rests on a limit starts just inside the gate).
    For each, if the IK does not converge the radius is shrunk (factors :data:`SHRINK_FACTORS`, down to a
    quarter of the request) before the next posture is tried; if none fits, or the robot has fewer than 6 DoF
    or joints without a plain angle (continuous joints, nq != nv), a one-line ValueError says why.  The
    coaching demonstration (J3 swing) exists for the WAM only.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..core.geometry import Circle
from ..core.validation import count, finite_array, non_negative, positive
from .bounds import MARGIN, position_bounds
from .model import WAM7_Q_WORK, _mid_range, forward_kinematics, frame_position

#: Radii tried for a robot other than the WAM, as fractions of the requested radius, until one fits.
SHRINK_FACTORS = (1.0, 0.75, 0.5, 0.35, 0.25)
#: Fewest degrees of freedom of an arm the generic circle is built for.
MIN_DOF = 6
#: rad kept inside the safety gate's position bounds by every taught sample: 100 times the default sensor
#: noise (2e-4 rad), and about four times the most by which the noise-free rollout of a 30-kernel DMP fitted
#: to a taught loop came nearer a bound than the loop itself (5.4 mrad, over the example-robot-data arms).
GATE_CLEARANCE = 0.02

#: Joints solved by the wrist-position IK (q1, q2, q4; 0-based indices).
IK_JOINTS = (0, 1, 3)
#: The upper-arm roll J3, swung in the coaching demonstration.
ROLL_JOINT = 2
#: The wrist joints J5-J7, which do not move the wrist centre.
WRIST_JOINTS = (4, 5, 6)


def circle_reference(robot, radius=0.10, q_centre=None):
    """The nominal circle of the demonstrations: vertical, facing out from the base, centred at the tool.

    Parameters
    ----------
    robot : RobotModel
    radius : float
        Radius (m).
    q_centre : array_like, shape (nq,), optional
        Configuration whose end-effector position is the centre (default :data:`WAM7_Q_WORK` for the WAM,
        ``robot.q_default`` otherwise).

    Returns
    -------
    Circle
        For the WAM: ``centre`` = wrist-centre position of ``q_centre`` (base frame), ``normal = (1, 0, 0)``,
        ``u = (0, 1, 0)``, ``v = (0, 0, 1)``.  For another robot: ``normal`` the horizontal direction from the
        base's z axis to the centre (``(1, 0, 0)`` within 5 cm of the axis), ``u = z x normal``, ``v = z``.
    """
    if _is_wam(robot):
        q_centre = WAM7_Q_WORK if q_centre is None else q_centre
        centre = forward_kinematics(robot, finite_array(q_centre, "q_centre", shape=(robot.nq,)))
        return Circle(centre=centre, normal=np.array([1.0, 0.0, 0.0]), radius=positive(radius, "radius"),
                      u=np.array([0.0, 1.0, 0.0]), v=np.array([0.0, 0.0, 1.0]))
    q_centre = robot.q_default if q_centre is None else q_centre
    centre = forward_kinematics(robot, finite_array(q_centre, "q_centre", shape=(robot.nq,)))
    out = np.array([centre[0], centre[1], 0.0])
    reach = float(np.linalg.norm(out))
    normal = out / reach if reach > 0.05 else np.array([1.0, 0.0, 0.0])
    v = np.array([0.0, 0.0, 1.0])
    return Circle(centre=centre, normal=normal, radius=positive(radius, "radius"), u=np.cross(v, normal), v=v)


def circle_demonstration(robot, duration=20.0, rate=500.0, radius=0.10, hold=1.0, seed=0, noise_std=2e-4,
                         start_angle=0.0, ramp=2.0, speed_variation=0.25, return_circle=False):
    """A person guiding the WAM's wrist (any other arm's tool) once around a roughly 10 cm vertical circle.

    Parameters
    ----------
    robot : RobotModel
        The WAM (``load_robot("wam7")``), or any arm of at least 6 DoF (see the module docstring).
    duration : float
        Length of the loop (s), between the two still segments.
    rate : float
        Sample rate (Hz).
    radius : float
        Nominal radius (m).
    hold : float
        Still time (s) before and after the loop (may be 0).
    seed : int or numpy.random.SeedSequence
        Seed of the ``numpy.random.default_rng`` behind every random choice: same seed, identical output.
    noise_std : float
        Standard deviation (rad) of the Gaussian sensor noise added to all joints; 0 for none.
    start_angle : float
        Angle (rad) on the circle of the start point (0: ``y = +radius``).
    ramp : float
        Duration (s) of the speed-up and of the slow-down (at most ``duration / 2``).
    speed_variation : float
        Standard deviation of the log of the angular speed's random modulation.
    return_circle : bool
        Also return the nominal circle (for a robot other than the WAM its radius may have been shrunk).

    Returns
    -------
    t : ndarray, shape (N,)
        Times from 0, ``N = round((duration + 2 hold) rate) + 1``.
    q : ndarray, shape (N, nq)
        Joint positions (rad).
    circle : Circle
        Only with ``return_circle``: the nominal circle the wobbly path goes around.

    Raises
    ------
    ValueError
        For bad arguments; for the WAM's circle leaving the joint limits as the safety gate keeps them; for a robot
        other than the WAM with fewer than 6 DoF, with continuous joints, or on which no circle of at least a
        quarter of ``radius`` fits about any posture tried (out of reach, or outside the joint limits as the safety
        gate keeps them); the message says which.
    """
    if not _is_wam(robot):
        t, q, circle = _any_arm_demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle,
                                              ramp, speed_variation)
        return (t, q, circle) if return_circle else (t, q)
    t, q = _demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp,
                          speed_variation, swing=0.0, swings=2)
    return (t, q, circle_reference(robot, radius)) if return_circle else (t, q)


def coaching_demonstration(robot, duration=20.0, rate=500.0, radius=0.10, hold=1.0, seed=1, noise_std=2e-4,
                           start_angle=0.0, ramp=2.0, speed_variation=0.25, swing=0.25, swings=2):
    """The coaching demonstration of Sec. III-C: the same kind of circle, with J3 swung deliberately.

    The teacher reproduces the circle and also rolls the upper arm: ``q3 = swing * sin(swings * pi * p)``
    with ``p`` the progress along the loop (0 at the start and the end, so J3 starts and ends at 0 and at
    rest); q1, q2, q4 are solved by IK so that the wrist still follows the circle.  A PCA of this
    demonstration's forcing term therefore has a J3 component that :func:`circle_demonstration` lacks.
    With the same ``seed`` both functions draw the same wrist path, timing and grip drift (and noise).
    Other parameters and the return value as in :func:`circle_demonstration`.

    Raises
    ------
    ValueError
        Also for any robot other than the WAM (the swing is of the WAM's upper-arm roll).
    """
    if not _is_wam(robot):
        raise ValueError(f"the coaching demonstration swings the WAM's upper-arm roll J3 and exists for the WAM only; "
                         f"robot {robot.name!r} can be taught the circle (teach: circle)")
    return _demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp,
                          speed_variation, swing=float(swing), swings=count(swings, "swings"))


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


# --------------------------------------------------------------------------------------------------- helpers


def _is_wam(robot):
    """Whether the WAM demonstration applies: the 7-DoF WAM with its wrist centre as end effector."""
    return robot.name == "wam7" and robot.nq == robot.nv == 7 and robot.ee_frame == "wrist_centre"


def _check_robot(robot):
    if not _is_wam(robot):
        raise ValueError(f"robot must be the 7-DoF WAM (load_robot('wam7')), got {robot.name!r} with nq = "
                         f"{robot.nq}")


def _smooth_random(rng, x, n_terms, f_low, f_high):
    """Sum of ``n_terms`` sinusoids of random frequency in [f_low, f_high] (cycles per unit of ``x``), random
    phase and amplitude ~ 1/f, scaled so that its peak magnitude over ``x`` is 1."""
    freqs = rng.uniform(f_low, f_high, n_terms)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_terms)
    amps = rng.uniform(0.5, 1.0, n_terms) / freqs
    y = np.sin(2.0 * np.pi * np.outer(x, freqs) + phases) @ amps
    return y / np.max(np.abs(y))


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _progress(rng, t_loop, duration, ramp, speed_variation):
    """Progress p(t) in [0, 1] over the loop's times (from 0): normalised integral of the speed profile."""
    envelope = _smoothstep(t_loop / ramp) * _smoothstep((duration - t_loop) / ramp)
    freqs = rng.uniform(0.05, 0.4, 4)
    phases = rng.uniform(0.0, 2.0 * np.pi, 4)
    g = np.sin(2.0 * np.pi * np.outer(t_loop, freqs) + phases).sum(axis=1)
    g *= speed_variation / np.sqrt(2.0)  # each unit sinusoid has variance 1/2; 4 of them -> std sqrt(2)
    speed = envelope * np.exp(g)
    p = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t_loop))])
    return p / p[-1]


def _settings(duration, rate, radius, hold, noise_std, ramp, speed_variation):
    """The demonstration's scalar arguments, checked (ValueError naming the bad one)."""
    duration = positive(duration, "duration")
    rate = positive(rate, "rate")
    radius = positive(radius, "radius")
    hold = non_negative(hold, "hold")
    noise_std = non_negative(noise_std, "noise_std")
    ramp = positive(ramp, "ramp")
    if ramp > duration / 2:
        raise ValueError(f"ramp must be at most duration / 2 = {duration / 2}, got {ramp}")
    speed_variation = non_negative(speed_variation, "speed_variation")
    return duration, rate, radius, hold, noise_std, ramp, speed_variation


def _imperfections(rng, duration, rate, radius, hold, ramp, speed_variation, n_grip):
    """The teacher's timing, wobble and grip drift, drawn from ``rng`` in a fixed order: ``(t, p, dr, dn, grip)``
    with ``p`` the progress along the loop, ``dr``/``dn`` the radial and out-of-plane offsets (m) and ``grip``
    (N, n_grip) the drift of the wrist joints (rad)."""
    n = int(round((duration + 2.0 * hold) * rate)) + 1
    t = np.arange(n) / rate
    t_loop = np.clip(t - hold, 0.0, duration)
    p = _progress(rng, t_loop, duration, ramp, speed_variation)
    # during the holds t_loop is clamped to 0 / duration, so p is exactly 0 / 1 there

    scale = radius / 0.10
    dr = _smooth_random(rng, p, 4, 0.5, 5.0) * rng.uniform(0.006, 0.010) * scale
    dn = _smooth_random(rng, p, 3, 0.5, 3.0) * rng.uniform(0.002, 0.005) * scale
    # the teacher aims for the start point: three quarters of the end's miss is taken out gradually
    dr -= 0.75 * (dr[-1] - dr[0]) * p
    dn -= 0.75 * (dn[-1] - dn[0]) * p
    grip = np.empty((n, n_grip))
    for j in range(n_grip):
        drift = _smooth_random(rng, p, 3, 0.3, 1.5)
        drift -= drift[0]
        drift /= np.max(np.abs(drift))
        grip[:, j] = drift * rng.uniform(0.05, 0.15) * rng.choice([-1.0, 1.0])
    return t, p, dr, dn, grip


def _wobbly_targets(circle, radius, start_angle, p, dr, dn):
    phi = start_angle + 2.0 * np.pi * p
    rho = (radius + dr)[:, None]
    return (circle.centre + rho * (np.cos(phi)[:, None] * circle.u + np.sin(phi)[:, None] * circle.v)
            + dn[:, None] * circle.normal)


def _outside_limits(robot, t, q, bounds):
    """A one-line description of the first sample of ``q`` outside ``bounds`` (:func:`gate_bounds`), or None."""
    low, high = bounds
    outside = (q < low) | (q > high)
    if not np.any(outside):
        return None
    i, j = np.argwhere(outside)[0]
    return (f"joint {robot.joint_names[j]} = {q[i, j]:.3f} rad at t = {t[i]:.3f} s; limits "
            f"[{robot.q_lower[j]:.4g}, {robot.q_upper[j]:.4g}] less the safety gate's margin {MARGIN:g} "
            f"and {GATE_CLEARANCE:g} rad to spare: [{low[j]:.4g}, {high[j]:.4g}]")


def gate_bounds(robot, clearance=GATE_CLEARANCE):
    """Position bounds ``(low, high)`` (nv,) that every taught sample keeps to: those of the safety gate with its
    default margin (:func:`dmp_learning.robot.bounds.position_bounds`), ``clearance`` rad further in
    (the middle of a joint whose gated range is narrower than twice that; +-inf for a joint without limits)."""
    low, high = position_bounds(robot.q_lower, robot.q_upper)
    low, high = low + clearance, high - clearance
    narrow = low > high
    with np.errstate(invalid="ignore"):
        mid = 0.5 * (low + high)
    return np.where(narrow, mid, low), np.where(narrow, mid, high)


def teach_postures(robot, bounds=None):
    """The postures a robot other than the WAM is taught the circle about, in the order they are tried.

    The default posture (:attr:`~dmp_learning.robot.model.RobotModel.q_default`), every other SRDF group state
    (:attr:`~dmp_learning.robot.model.RobotModel.postures`) and the middle of the joint ranges, each clipped into
    ``bounds`` (default :func:`gate_bounds`), without repeats.

    Returns
    -------
    list of (ndarray (nq,), str)
        Each posture and where it comes from (for messages).
    """
    low, high = gate_bounds(robot) if bounds is None else bounds
    candidates = [(robot.q_default, robot.q_default_source)]
    candidates += [(q, f"SRDF group state {name!r}") for name, q in robot.postures.items()]
    candidates.append((_mid_range(robot.model), "middle of the joint ranges"))
    out = []
    for q, source in candidates:
        inside = np.clip(q, low, high)
        if any(np.array_equal(inside, seen) for seen, _ in out):
            continue
        if not np.array_equal(inside, q):
            source += ", moved inside the safety gate's limits"
        out.append((inside, source))
    return out


def _demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp, speed_variation,
                   swing, swings):
    _check_robot(robot)
    duration, rate, radius, hold, noise_std, ramp, speed_variation = _settings(duration, rate, radius, hold,
                                                                               noise_std, ramp, speed_variation)
    rng = np.random.default_rng(seed)
    t, p, dr, dn, grip = _imperfections(rng, duration, rate, radius, hold, ramp, speed_variation,
                                        len(WRIST_JOINTS))
    targets = _wobbly_targets(circle_reference(robot, radius), radius, start_angle, p, dr, dn)

    q_fixed = np.zeros((t.size, robot.nq))
    q_fixed[:, list(WRIST_JOINTS)] = grip
    if swing:
        q_fixed[:, ROLL_JOINT] = swing * np.sin(swings * np.pi * p)
    q = wrist_ik(robot, targets, q_fixed, q_start=WAM7_Q_WORK)

    outside = _outside_limits(robot, t, q, gate_bounds(robot))
    if outside:
        raise ValueError(f"the demonstration leaves the joint limits as the safety gate keeps them ({outside}): "
                         f"reduce radius or swing")
    q += rng.normal(0.0, noise_std, q.shape)
    return t, q


def _any_arm_demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp,
                           speed_variation):
    """The circle demonstration of a robot other than the WAM (module docstring): ``(t, q, circle)``."""
    duration, rate, radius, hold, noise_std, ramp, speed_variation = _settings(duration, rate, radius, hold,
                                                                               noise_std, ramp, speed_variation)
    if robot.nv < MIN_DOF:
        raise ValueError(f"the taught circle needs an arm of at least {MIN_DOF} DoF; robot {robot.name!r} has "
                         f"{robot.nv} ({', '.join(robot.joint_names)})")
    if robot.nq != robot.nv:
        raise ValueError(f"the taught circle needs joints whose position is one angle or length (nq = nv); robot "
                         f"{robot.name!r} has nq = {robot.nq}, nv = {robot.nv} (continuous joints)")
    n_grip = min(3, robot.nv)
    bounds = gate_bounds(robot)
    postures = teach_postures(robot, bounds)
    reasons = []
    for q_c, source in postures:
        for factor in SHRINK_FACTORS:
            r = radius * factor
            rng = np.random.default_rng(seed)          # the same draws for every radius and posture tried
            t, p, dr, dn, grip = _imperfections(rng, duration, rate, r, hold, ramp, speed_variation, n_grip)
            circle = circle_reference(robot, r, q_centre=q_c)
            targets = _wobbly_targets(circle, r, start_angle, p, dr, dn)
            q_rest = np.repeat(q_c[None], t.size, axis=0)
            q_rest[:, robot.nv - n_grip:] += grip
            try:
                q = tool_ik(robot, targets, q_rest, q_start=q_c, bounds=bounds)
            except ValueError as exc:
                reasons.append(f"{source}, r = {r:.3g} m: {exc}")
                continue
            outside = _outside_limits(robot, t, q, bounds)
            if outside:                                  # tool_ik keeps to the bounds; a guard all the same
                reasons.append(f"{source}, r = {r:.3g} m leaves the limits ({outside})")
                continue
            q += rng.normal(0.0, noise_std, q.shape)
            return t, q, circle
    tried = "; ".join(source for _, source in postures)
    raise ValueError(f"no circle of radius {radius:.3g} m down to {radius * SHRINK_FACTORS[-1]:.3g} m fits robot "
                     f"{robot.name!r} inside the safety gate's limits around the tool {robot.ee_frame!r} of any "
                     f"posture tried ({tried}); last: {reasons[-1]}")
