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
Two IK solvers, one per kind of demonstration
    :func:`wrist_ik` serves the WAM: position-only, of the wrist centre, by damped least squares on q1, q2, q4
    only (J3 and the wrist joints are prescribed by the teacher's swing and grip), one sample after the other,
    each warm-started by linear extrapolation of the two previous solutions; every sample is converged to
    ``tol`` (default 1e-9 m) and the result is checked against the joint limits; about 1-2 Pinocchio Jacobian
    evaluations per sample (``benchmarks/bench_teach.py`` times it).  The WAM's taught loops are exactly its
    output, so the circle benchmark's figures and the tests' expected values rest on it.
    :func:`tool_ik` serves every other arm (below) and ``dmp-learning play --goal-xyz``: all joints, a
    null-space pull towards a rest posture, joint bounds, all samples iterated together.  It cannot stand in
    for :func:`wrist_ik` on the WAM: it also moves the joints the WAM's demonstration prescribes (J3 and the
    wrist, by up to 0.08 rad on the default loop), so every WAM loop would change.
Inside the safety gate
    Every sample of a taught loop, the start included, lies within the position bounds of the safety gate
    (:mod:`dmp_learning.runtime.safety` with its default margin: ``[lower + m R, upper - m R]``), and
    :data:`GATE_CLEARANCE` further in, room for the sensor noise and for the fitted DMP's reproduction error:
    a model fitted to the loop then passes the gate unexplored.  The WAM's circle is far inside; a radius or
    swing that leaves these bounds is a ValueError.
Any other arm of 6 or more DoF (:func:`circle_demonstration` on a robot that is not the WAM)
    The teacher guides the tool frame (``robot.ee_frame``) around a circle centred at the tool position of a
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

The code lives in small private modules: ``_demonstrations`` (the public demonstrations and the nominal circle),
``_teacher`` (the teacher's timing, wobble and grip drift), ``_ik`` (the two solvers) and ``_gate`` (the safety
gate's bounds and the postures tried).
"""
from ._demonstrations import (MIN_DOF, ROLL_JOINT, SHRINK_FACTORS, WRIST_JOINTS, circle_demonstration,
                              circle_reference, coaching_demonstration)
from ._gate import GATE_CLEARANCE, gate_bounds, teach_postures
from ._ik import IK_JOINTS, tool_ik, wrist_ik

__all__ = ["GATE_CLEARANCE", "IK_JOINTS", "MIN_DOF", "ROLL_JOINT", "SHRINK_FACTORS", "WRIST_JOINTS",
           "circle_demonstration", "circle_reference", "coaching_demonstration", "gate_bounds", "teach_postures",
           "tool_ik", "wrist_ik"]
