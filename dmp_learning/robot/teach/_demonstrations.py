"""The circle and coaching demonstrations: the WAM's (wrist IK) and any other arm's (tool IK)."""
from __future__ import annotations

import numpy as np

from ...core.geometry import Circle
from ...core.validation import count, finite_array, positive
from ..model import WAM7_Q_WORK, forward_kinematics
from ._gate import _outside_limits, gate_bounds, teach_postures
from ._ik import tool_ik, wrist_ik
from ._teacher import _imperfections, _settings, _wobbly_targets

#: Radii tried for a robot other than the WAM, as fractions of the requested radius, until one fits.
SHRINK_FACTORS = (1.0, 0.75, 0.5, 0.35, 0.25)
#: Fewest degrees of freedom of an arm the generic circle is built for.
MIN_DOF = 6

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
        The WAM (``load_robot("wam7")``), or any arm of at least 6 DoF (see :mod:`dmp_learning.robot.teach`).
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
    """The circle demonstration of a robot other than the WAM (see :mod:`dmp_learning.robot.teach`):
    ``(t, q, circle)``."""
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


def _is_wam(robot):
    """Whether the WAM demonstration applies: the 7-DoF WAM with its wrist centre as end effector."""
    return robot.name == "wam7" and robot.nq == robot.nv == 7 and robot.ee_frame == "wrist_centre"


def _check_robot(robot):
    if not _is_wam(robot):
        raise ValueError(f"robot must be the 7-DoF WAM (load_robot('wam7')), got {robot.name!r} with nq = "
                         f"{robot.nq}")
