"""Built-in kinesthetic-style demonstrations for the WAM circle experiment (Secs. III-C and IV-B), ROS-free.

The seed's circle experiment starts from a person guiding the wrist of a real WAM around a circle ("very
inaccurate").  Without the robot, :func:`circle_demonstration` synthesises what such a recording looks like
and :func:`coaching_demonstration` the coaching demonstration of Sec. III-C, in which the teacher also
swings the upper-arm roll J3.

Nominal geometry (:func:`circle_reference`, wam7.md section 5)
    A vertical circle of radius 0.10 m facing the robot, in the plane ``x = const`` through the wrist centre
    of the working configuration ``q_c = (0, 0.6, 0, 1.8, 0, 0, 0)``, centred there: in the URDF base frame
    ``c = (0.5835, 0, 0.5837)`` (frame 0 of wam7.md, the shoulder, is 0.346 m above ``base_link``), normal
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
    prescribed, wam7.md section 5), one sample after the other, each warm-started by linear extrapolation of
    the two previous solutions; every sample is converged to ``tol`` (default 1e-9 m) and the result is
    checked against the joint limits.  About 1-2 Pinocchio Jacobian evaluations per sample: 22 s at 500 Hz
    take about 0.2 s.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..tasks.circle import Circle
from ..validation import count, finite_array, positive
from .model import WAM7_Q_WORK, forward_kinematics

#: Joints solved by the wrist-position IK (q1, q2, q4; 0-based indices).
IK_JOINTS = (0, 1, 3)
#: The upper-arm roll J3, swung in the coaching demonstration.
ROLL_JOINT = 2
#: The wrist joints J5-J7, which do not move the wrist centre.
WRIST_JOINTS = (4, 5, 6)


def circle_reference(robot, radius=0.10, q_centre=WAM7_Q_WORK):
    """The nominal circle of the demonstrations: vertical, facing the robot, centred at the wrist of ``q_centre``.

    Returns
    -------
    Circle
        ``centre`` = wrist-centre position of ``q_centre`` (base frame), ``normal = (1, 0, 0)``,
        ``u = (0, 1, 0)``, ``v = (0, 0, 1)``.
    """
    _check_robot(robot)
    centre = forward_kinematics(robot, finite_array(q_centre, "q_centre", shape=(robot.nq,)))
    return Circle(centre=centre, normal=np.array([1.0, 0.0, 0.0]), radius=positive(radius, "radius"),
                  u=np.array([0.0, 1.0, 0.0]), v=np.array([0.0, 0.0, 1.0]))


def circle_demonstration(robot, duration=20.0, rate=500.0, radius=0.10, hold=1.0, seed=0, noise_std=2e-4,
                         start_angle=0.0, ramp=2.0, speed_variation=0.25):
    """A person guiding the WAM's wrist once around a roughly 10 cm vertical circle.

    Parameters
    ----------
    robot : RobotModel
        The WAM (``load_robot("wam7")``).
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

    Returns
    -------
    t : ndarray, shape (N,)
        Times from 0, ``N = round((duration + 2 hold) rate) + 1``.
    q : ndarray, shape (N, 7)
        Joint positions (rad).
    """
    return _demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp,
                          speed_variation, swing=0.0, swings=2)


def coaching_demonstration(robot, duration=20.0, rate=500.0, radius=0.10, hold=1.0, seed=1, noise_std=2e-4,
                           start_angle=0.0, ramp=2.0, speed_variation=0.25, swing=0.25, swings=2):
    """The coaching demonstration of Sec. III-C: the same kind of circle, with J3 swung deliberately.

    The teacher reproduces the circle and also rolls the upper arm: ``q3 = swing * sin(swings * pi * p)``
    with ``p`` the progress along the loop (0 at the start and the end, so J3 starts and ends at 0 and at
    rest); q1, q2, q4 are solved by IK so that the wrist still follows the circle.  A PCA of this
    demonstration's forcing term therefore has a J3 component that :func:`circle_demonstration` lacks.
    With the same ``seed`` both functions draw the same wrist path, timing and grip drift (and noise).
    Other parameters and the return value as in :func:`circle_demonstration`.
    """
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


# --------------------------------------------------------------------------------------------------- helpers


def _check_robot(robot):
    if robot.nq != 7 or robot.nv != 7:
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


def _demonstration(robot, duration, rate, radius, hold, seed, noise_std, start_angle, ramp, speed_variation,
                   swing, swings):
    _check_robot(robot)
    duration = positive(duration, "duration")
    rate = positive(rate, "rate")
    radius = positive(radius, "radius")
    hold = float(hold)
    if not (np.isfinite(hold) and hold >= 0):
        raise ValueError(f"hold must be a non-negative number, got {hold!r}")
    noise_std = float(noise_std)
    if not (np.isfinite(noise_std) and noise_std >= 0):
        raise ValueError(f"noise_std must be a non-negative number, got {noise_std!r}")
    ramp = positive(ramp, "ramp")
    if ramp > duration / 2:
        raise ValueError(f"ramp must be at most duration / 2 = {duration / 2}, got {ramp}")
    speed_variation = float(speed_variation)
    if not (np.isfinite(speed_variation) and speed_variation >= 0):
        raise ValueError(f"speed_variation must be a non-negative number, got {speed_variation!r}")
    rng = np.random.default_rng(seed)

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
    grip = np.empty((n, len(WRIST_JOINTS)))
    for j in range(len(WRIST_JOINTS)):
        drift = _smooth_random(rng, p, 3, 0.3, 1.5)
        drift -= drift[0]
        drift /= np.max(np.abs(drift))
        grip[:, j] = drift * rng.uniform(0.05, 0.15) * rng.choice([-1.0, 1.0])

    circle = circle_reference(robot, radius)
    phi = start_angle + 2.0 * np.pi * p
    rho = (radius + dr)[:, None]
    targets = (circle.centre + rho * (np.cos(phi)[:, None] * circle.u + np.sin(phi)[:, None] * circle.v)
               + dn[:, None] * circle.normal)

    q_fixed = np.zeros((n, robot.nq))
    q_fixed[:, list(WRIST_JOINTS)] = grip
    if swing:
        q_fixed[:, ROLL_JOINT] = swing * np.sin(swings * np.pi * p)
    q = wrist_ik(robot, targets, q_fixed, q_start=WAM7_Q_WORK)

    low, high = robot.q_lower, robot.q_upper
    outside = (q < low) | (q > high)
    if np.any(outside):
        i, j = np.argwhere(outside)[0]
        raise ValueError(f"the demonstration leaves the joint limits (joint {robot.joint_names[j]} = {q[i, j]:.3f}"
                         f" rad at t = {t[i]:.3f} s, limits [{low[j]}, {high[j]}]): reduce radius or swing")
    q += rng.normal(0.0, noise_std, q.shape)
    return t, q
