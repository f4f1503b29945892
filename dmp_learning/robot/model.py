"""Robot models for the simulator: Pinocchio models built from URDF files, with limits and a wrist frame.

Robots
    ``"wam7"``
        The 7-DOF Barrett WAM of ``config/wam7.urdf`` (written from the published figures: DH chain, manual
        position limits, OpenRAVE velocity limits, continuous effort limits, libbarrett 2008 inertials).  The
        end-effector frame is ``wrist_centre``; the tool plate is the frame ``toolplate`` (d7 = 0.06 m).  With
        ``armature=True`` the reflected rotor inertias (rotor inertia x ratio^2, Barrett motor table) are set as
        ``model.armature``; Pinocchio's ``rnea``, ``crba`` and ``aba`` then all include them.
    example-robot-data names (see :data:`EXAMPLE_ROBOT_DATA`)
        ``"panda"`` (fingers locked at 0 with ``pinocchio.buildReducedModel``, so ``nv = 7``; end-effector
        ``panda_hand``), ``"ur3"``, ``"ur5"``, ``"ur10"`` (``tool0``) and ``"xarm7"`` (``link_eef``).  The URDFs
        come from the ``example-robot-data`` wheel, found under ``<site-packages>/cmeel.prefix/share``.
    a path to a ``.urdf`` file
        Any fixed-base URDF; the end-effector frame defaults to the last body frame on the last (kept) joint.
    a path to a ``.xacro`` file, optionally followed by xacro arguments (``"arm.urdf.xacro prefix:=left_"``)
        Expanded with the ``xacro`` package (PyPI, or ROS's ``ros-jazzy-xacro``), then as a URDF file.
    URDF text (a string starting with ``<``), e.g. what robot_state_publisher publishes on ``robot_description``
        The model is named after its ``<robot name=...>``.  The exact text of a robot above (as the sim
        publishes it) is that robot: the WAM with its rotor inertias, a panda with its fingers locked.

Joints (``load_robot(..., joints=[...])``)
    The joints named in ``joints`` are the model's degrees of freedom, in the URDF's order (whatever the order
    of the list); every other joint is locked with ``pinocchio.buildReducedModel`` at its neutral value
    (``pinocchio.neutral``, 0 for revolute and prismatic joints) clipped into its position limits, so a URDF
    with gripper fingers gives a 7-DoF arm.  ``joints=None``: all joints of the URDF (the panda's fingers
    locked, as listed in :data:`EXAMPLE_ROBOT_DATA`).

Default posture (:attr:`RobotModel.q_default`, where a simulator starts and a taught circle is centred)
    The WAM: :data:`WAM7_Q_WORK`.  Otherwise the reference posture of the robot's SRDF file when there is
    one (example-robot-data: :data:`EXAMPLE_ROBOT_DATA_SRDF`; a URDF path: ``<stem>.srdf`` next to it or in
    ``../srdf/``), read with ``pinocchio.loadReferenceConfigurations`` (the group state called ``default``,
    ``home``, ``ready`` or ``neutral``, else the first by name), if it lies inside the position limits; else
    the middle of each joint's range (0 for a joint without limits).  :attr:`RobotModel.q_default_source`
    says which.  Every group state of the SRDF that lies inside the limits is kept in
    :attr:`RobotModel.postures` (the taught circle tries them in turn).

Limits are taken from the URDF as Pinocchio parses it (``lowerPositionLimit``, ``upperPositionLimit``,
``velocityLimit``, ``effortLimit``); a velocity or effort limit of 0 (unset in the URDF) is reported as ``inf``.
No meshes are loaded (only the kinematic/dynamic model is built).
"""
from __future__ import annotations

import importlib.util
import os
import site
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core.resources import config_file
from ..core.validation import finite_array


#: Reflected rotor inertia of the WAM joints (kg m^2): rotor inertia (Barrett's motor table: 9.293e-5 for M1-M4,
#: 1.472e-5 for M5-M6, 1.349e-6 for M7) x motor-to-joint ratio^2 (manual D1001 Table 8; libbarrett's 9.7 for the
#: wrist differential), x 2 motors for the differential joints J2, J3, J5, J6.
WAM7_ARMATURE = np.array([0.164, 0.148, 0.053, 0.030, 0.0028, 0.0028, 0.00030])

#: The WAM working configuration q_c, chosen far from the joint limits and from the elbow singularity: wrist
#: centre at (0.5835, 0, 0.2377) in the shoulder frame (DH chain of the manual D1001, Table 5).
WAM7_Q_WORK = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])

#: Robots shipped by example-robot-data: name -> (URDF path under ``.../example-robot-data/robots``,
#: end-effector frame, joints locked at their neutral value).
EXAMPLE_ROBOT_DATA = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand", ("panda_finger_joint1", "panda_finger_joint2")),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0", ()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0", ()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef", ()),
}

#: SRDF files of the example-robot-data robots (under the same ``robots`` folder); ur3 and ur10 ship none, and
#: ur5.srdf holds no group state, so their default posture is the middle of the joint ranges.
EXAMPLE_ROBOT_DATA_SRDF = {
    "panda": "panda_description/srdf/panda.srdf",
    "ur5": "ur_description/srdf/ur5.srdf",
    "xarm7": "xarm_description/srdf/xarm7.srdf",
}

#: Names of SRDF group states taken as the default posture, in order of preference.
POSTURE_NAMES = ("default", "home", "ready", "neutral")

_WAM7_EE_FRAME = "wrist_centre"


@dataclass
class RobotModel:
    """A Pinocchio model with the limits and the end-effector frame the simulator needs.

    Attributes
    ----------
    model : pinocchio.Model
        Kinematic and dynamic model (fixed base, gravity ``(0, 0, -9.81)`` in the base frame).
    data : pinocchio.Data
        Scratch data for ``model``; the functions of this module overwrite it.
    joint_names : list of str
        Names of the actuated joints, in configuration order.
    q_lower, q_upper : ndarray, shape (nv,)
        Joint position limits (rad; ``-inf``/``inf`` for joints without a position limit).
    v_max : ndarray, shape (nv,)
        Joint velocity limits (rad/s).
    tau_max : ndarray, shape (nv,)
        Joint effort limits (N m), used for saturation by the simulator.
    ee_frame : str
        Name of the frame used as wrist / end-effector by :func:`forward_kinematics`.
    name : str
        ``"wam7"``, an example-robot-data name, or the URDF file's stem.
    urdf : pathlib.Path or None
        The URDF (or xacro) file the model was built from; None for URDF text.
    description : str or None
        The URDF text the model was built from, when it was not read from a ``.urdf`` file (URDF text, an
        expanded xacro file); :attr:`urdf_text` gives it in every case.
    q_default : ndarray, shape (nq,)
        Default posture, inside the position limits (see the module docstring): where the simulator starts and
        where the taught circle of a robot other than the WAM is centred.  Default: the middle of the limits.
    q_default_source : str
        Where :attr:`q_default` comes from, for logs (e.g. ``"SRDF group state 'default'"``).
    locked : dict
        Joints of the URDF that are not degrees of freedom of the model -> the position they are locked at.
    postures : dict
        The SRDF's group states that lie inside the position limits: name -> configuration (nq,) of the model
        (a joint a state does not name at its neutral value), in order of preference (:data:`POSTURE_NAMES`,
        then by name); empty without an SRDF.
    """

    model: pin.Model
    data: pin.Data
    joint_names: list
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    tau_max: np.ndarray
    ee_frame: str
    name: str
    urdf: Path | None = field(default=None)
    q_default: np.ndarray = None
    q_default_source: str = "middle of the joint ranges"
    locked: dict = field(default_factory=dict)
    postures: dict = field(default_factory=dict)
    description: str | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.q_default is None:
            self.q_default = _mid_range(self.model)
        self.q_default = finite_array(self.q_default, "q_default", shape=(self.model.nq,)).copy()

    @property
    def nq(self):
        """Dimension of the configuration vector."""
        return self.model.nq

    @property
    def nv(self):
        """Number of degrees of freedom (dimension of the velocity vector)."""
        return self.model.nv

    @property
    def urdf_text(self):
        """The URDF (XML text) of the whole robot, as robot_state_publisher would publish it."""
        return self.description if self.description is not None else Path(self.urdf).read_text()

    @property
    def ee_frame_id(self):
        """Pinocchio index of :attr:`ee_frame`."""
        return self.frame_id(self.ee_frame)

    def frame_id(self, frame):
        """Index of the frame called ``frame``.

        Raises
        ------
        ValueError
            If the model has no such frame (the message lists the frames it has).
        """
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            names = ", ".join(f.name for f in self.model.frames)
            raise ValueError(f"frame must be the name of a frame of robot {self.name!r}; got {frame!r}. "
                             f"Frames: {names}")
        return self.model.getFrameId(frame)


def available_robots():
    """Robot names accepted by :func:`load_robot` (besides a path to a URDF file).

    Returns
    -------
    list of str
        ``"wam7"`` and the :data:`EXAMPLE_ROBOT_DATA` names whose URDF file is installed.
    """
    try:
        root = _example_robot_data_dir()
    except ValueError:
        return ["wam7"]
    return ["wam7", *(name for name, (relative, _, _) in EXAMPLE_ROBOT_DATA.items() if (root / relative).is_file())]


def load_robot(robot="wam7", armature=True, ee_frame=None, joints=None):
    """Build a :class:`RobotModel`.

    Parameters
    ----------
    robot : str or os.PathLike
        ``"wam7"``, a name from :data:`EXAMPLE_ROBOT_DATA` (e.g. ``"panda"``), a path to a ``.urdf`` file, a
        path to a ``.xacro`` file (with ``name:=value`` xacro arguments after it), or URDF text.
    armature : bool or array_like, shape (nv,)
        Reflected rotor inertia (kg m^2) added to the joint-space inertia.  ``True``: the published values
        for the WAM (:data:`WAM7_ARMATURE`), no change for other robots (URDF has no such field, so 0);
        ``False``: zero; an array: these values, for any robot.
    ee_frame : str, optional
        End-effector frame; default ``wrist_centre`` (WAM), the frame listed in :data:`EXAMPLE_ROBOT_DATA`, or
        for a URDF file the last body frame attached to the last joint that is kept.
    joints : sequence of str, optional
        Joints to keep as degrees of freedom (any order; the model keeps the URDF's order); the others are
        locked at their neutral value clipped into their limits.  Default: all joints (the panda's fingers
        locked).

    Returns
    -------
    RobotModel

    Raises
    ------
    ValueError
        For an unknown robot name (the message lists the accepted names), a missing URDF file (naming its
        path), a file or text the URDF parser rejects (naming the file and quoting the parser), a xacro file
        xacro cannot expand (quoting xacro) or xacro not installed, an unknown ``ee_frame``, or ``joints``
        that are not the robot's (the message lists the robot's joints).
    """
    if isinstance(robot, str) and robot.lstrip().startswith("<"):
        robot = _known_robot(robot) or robot           # a bundled robot's own text, e.g. published by the sim
    is_name = isinstance(robot, str) and (robot == "wam7" or robot in EXAMPLE_ROBOT_DATA)
    srdf, locked_by_default, bundled_wam, description = None, (), False, None
    if isinstance(robot, str) and robot.lstrip().startswith("<"):
        description, path = robot, None
        full = _build_model(text=description)
        name, default_ee = urdf_robot_name(description), None
    elif not is_name and (isinstance(robot, os.PathLike) or (isinstance(robot, str) and _looks_like_path(robot))):
        path, mappings = _split_xacro(robot)
        if path.name.endswith(".xacro"):
            description = expand_xacro(path, mappings)
            full = _build_model(text=description, label=str(path))
            name, default_ee = path.name.removesuffix(".xacro").removesuffix(".urdf"), None
        else:
            full = _build_model(path)
            name, default_ee = path.stem, None
            srdf = next((p for p in (path.with_suffix(".srdf"),
                                     path.parent.parent / "srdf" / f"{path.stem}.srdf") if p.is_file()), None)
    elif robot == "wam7":
        path = _wam7_urdf()
        full = _build_model(path)
        name, default_ee = "wam7", _WAM7_EE_FRAME
        bundled_wam = True
    elif robot in EXAMPLE_ROBOT_DATA:
        relative, default_ee, locked_by_default = EXAMPLE_ROBOT_DATA[robot]
        root = _example_robot_data_dir()
        path = root / relative
        full = _build_model(path)
        name = robot
        if robot in EXAMPLE_ROBOT_DATA_SRDF and (root / EXAMPLE_ROBOT_DATA_SRDF[robot]).is_file():
            srdf = root / EXAMPLE_ROBOT_DATA_SRDF[robot]
    else:
        accepted = ", ".join(repr(n) for n in available_robots())
        raise ValueError(f"robot must be one of {accepted}, a path to a .urdf or .xacro file, or URDF text; "
                         f"got {robot!r}")

    all_joints = [full.names[j] for j in range(1, full.njoints)]
    keep = ([j for j in all_joints if j not in locked_by_default] if joints is None
            else _kept_joints(joints, all_joints, name))
    if default_ee is None:
        default_ee = _last_body_frame(full, max(full.getJointId(j) for j in keep))
    model, locked = _reduced(full, [j for j in all_joints if j not in keep])

    joint_names = [model.names[j] for j in range(1, model.njoints)]
    _set_armature(model, armature, joint_names if bundled_wam else None)
    q_lower, q_upper = _position_limits(model)
    q_default, source, postures = _default_posture(name if description is None else None, full, model, srdf)
    result = RobotModel(model=model, data=model.createData(), joint_names=joint_names,
                        q_lower=q_lower, q_upper=q_upper,
                        v_max=_positive_or_inf(model.velocityLimit), tau_max=_positive_or_inf(model.effortLimit),
                        ee_frame=default_ee if ee_frame is None else ee_frame, name=name, urdf=path,
                        q_default=q_default, q_default_source=source, locked=locked, postures=postures,
                        description=description)
    result.frame_id(result.ee_frame)  # validates the frame name
    return result


def load_robot_for_model(robot, model_joints, joints=None, **kwargs):
    """The robot a model with joints ``model_joints`` runs on: :func:`load_robot` keeping ``joints`` if given,
    else exactly the model's joints (the URDF's other joints, e.g. a gripper's, locked).

    The robot's joint order is the URDF's; put the model in it with ``dmp.reordered(robot.joint_names)``.
    ``kwargs`` go to :func:`load_robot` (``armature``, ``ee_frame``).

    Raises
    ------
    ValueError
        As :func:`load_robot`; for a model that names joints the robot does not have: ``model joints [...] are
        not <robot>'s (<its joints>): the model was made for another robot``.
    """
    if joints:
        return load_robot(robot, joints=list(joints), **kwargs)
    try:
        return load_robot(robot, joints=list(model_joints), **kwargs)
    except ValueError:
        full = load_robot(robot, **kwargs)          # an unknown robot or a bad URDF raises its own message here
        if set(model_joints) <= set(full.joint_names) | set(full.locked):
            raise
        raise ValueError(f"model joints {list(model_joints)} are not {full.name}'s "
                         f"({', '.join([*full.joint_names, *full.locked])}): the model was made for another "
                         f"robot") from None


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


# --------------------------------------------------------------------------------------------------- helpers

#: Joint types :func:`frame_position` computes itself (``JointModel.shortname()``); nq = 2 for the unbounded
#: revolute joints (RUB*), whose configuration is (cos, sin).
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
             "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_SUPPORTED = frozenset(_REVOLUTE + _PRISMATIC)
#: Least number of configurations :func:`frame_position` computes with numpy: its fixed cost (some 50 us per
#: joint on the path) is more than pinocchio's loop takes for fewer.
_VECTORISED_FROM = 200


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


def _looks_like_path(text):
    return (text.lower().endswith(".urdf") or ".xacro" in text.lower() or os.sep in text
            or bool(os.altsep and os.altsep in text) or Path(text).exists())


def _split_xacro(robot):
    """``(path, mappings)`` of ``"file.xacro name:=value ..."`` (xacro's command-line form); a path alone
    (any file) gives ``(path, {})``."""
    import shlex

    text = os.fspath(robot)
    if isinstance(robot, os.PathLike) or Path(text).expanduser().exists() or ".xacro" not in text.lower():
        return Path(text).expanduser(), {}
    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise ValueError(f"robot: cannot split {text!r} into a xacro file and its arguments: {exc}") from None
    mappings = {}
    for word in words[1:]:
        key, sep, value = word.partition(":=")
        if not sep or not key:
            raise ValueError(f"robot: xacro arguments after {words[0]} must be name:=value, got {word!r}")
        mappings[key] = value
    return Path(words[0]).expanduser(), mappings


def expand_xacro(path, mappings=None):
    """The URDF text of the xacro file ``path`` with the xacro arguments ``mappings`` (``{name: value}``).

    Raises ValueError if the file is missing, xacro is not installed, or xacro rejects the file (quoting it).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"xacro file not found: {path}")
    try:
        import xacro
    except ImportError:
        raise ValueError(f"expanding {path} needs the xacro package (pip install xacro; on ROS: "
                         f"apt install ros-jazzy-xacro)") from None
    try:
        return xacro.process_file(str(path), mappings=dict(mappings or {})).toprettyxml(indent="  ")
    except Exception as exc:                    # xacro raises its own XacroException and plain Python errors
        raise ValueError(f"xacro could not expand {path}: {' '.join(str(exc).split()) or type(exc).__name__}") \
            from None


def urdf_robot_name(text):
    """The ``name`` of URDF text's ``<robot>`` element ("robot_description" if it has none)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return "robot_description"
    return root.get("name") or "robot_description"


def _known_robot(text):
    """The name of the robot (``"wam7"`` or an example-robot-data one) whose URDF file is exactly ``text``, so
    that its SRDF posture, locked fingers, end-effector frame and rotor inertias apply; else None."""
    text = text.strip()
    files = {}
    try:
        files["wam7"] = _wam7_urdf()
    except ValueError:
        pass
    try:
        root = _example_robot_data_dir()
        files.update({name: root / relative for name, (relative, _, _) in EXAMPLE_ROBOT_DATA.items()})
    except ValueError:
        pass
    for name, path in files.items():
        try:
            if path.is_file() and path.read_text().strip() == text:
                return name
        except OSError:
            continue
    return None


def _wam7_urdf():
    """``config/wam7.urdf`` next to the sources, else in the installed share directory (ament index)."""
    try:
        return config_file("wam7.urdf")
    except FileNotFoundError as exc:
        raise ValueError(f"wam7.urdf not found: {exc}") from exc


def _example_robot_data_dir():
    """``.../share/example-robot-data/robots`` of the installed example-robot-data wheel (or a ROS install)."""
    roots = []
    spec = importlib.util.find_spec("cmeel")
    if spec is not None and spec.submodule_search_locations:
        roots.extend(Path(p).parent for p in spec.submodule_search_locations)
    paths = sysconfig.get_paths()
    roots.extend(Path(paths[key]) for key in ("purelib", "platlib"))
    try:
        roots.extend(Path(p) for p in site.getsitepackages())
    except AttributeError:  # some virtualenv flavours lack it
        pass
    candidates = []
    for root in dict.fromkeys(roots):
        candidates.append(root / "cmeel.prefix" / "share" / "example-robot-data" / "robots")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / "example-robot-data" / "robots")
    if os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR"):
        candidates.insert(0, Path(os.environ["EXAMPLE_ROBOT_DATA_MODEL_DIR"]))
    for path in candidates:
        if path.is_dir():
            return path
    raise ValueError("example-robot-data is not installed (pip install example-robot-data); looked in "
                     + ", ".join(str(p) for p in candidates))


def _build_model(path=None, text=None, label=None):
    """``pinocchio.buildModelFromUrdf`` of the file ``path`` (or ``buildModelFromXML`` of the URDF ``text``,
    named ``label`` in messages) with the parser's own message in the error.

    urdfdom reports why a file is rejected on the C-level stderr only, so file descriptor 2 is redirected to a
    temporary file for the duration of the call (anything written there on success is passed on to stderr).
    The redirection is process-wide: whatever other threads write to fd 2 meanwhile is passed on after the call
    (or, if the file is rejected, quoted in the error message).
    """
    if text is None:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"URDF file not found: {path}")
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(captured.fileno(), 2)
            try:
                model = pin.buildModelFromUrdf(str(path)) if text is None else pin.buildModelFromXML(text)
                error = None
            except Exception as exc:  # pinocchio raises ValueError/RuntimeError depending on the failure
                model, error = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        captured_text = captured.read().decode(errors="replace")
    if error is None:
        if captured_text:
            sys.stderr.write(captured_text)
        return model
    lines = (line.strip() for line in captured_text.splitlines())
    messages = [_xml_error(path, text)] + [line.removeprefix("Error:").strip() for line in lines
                                           if line and not line.startswith("at line ")]
    detail = "; ".join(m for m in messages if m) or str(error)
    what = f"URDF file {path}" if text is None else (f"the URDF of {label}" if label else "the URDF text")
    raise ValueError(f"could not parse {what}: {detail} ({error})") from error


def _xml_error(path, text=None):
    try:
        ET.parse(path) if text is None else ET.fromstring(text)
    except ET.ParseError as exc:
        return f"XML syntax error: {exc}"
    return ""


def _kept_joints(joints, all_joints, name):
    """``joints`` checked against the robot's: a non-empty list of distinct names of its joints."""
    listed = ", ".join(all_joints)
    try:
        given = None if isinstance(joints, str) else list(joints)
    except TypeError:
        given = None
    if given is None or not all(isinstance(j, str) for j in given):
        raise ValueError(f"joints must be a list of joint names of robot {name!r} ({listed}), got {joints!r}")
    joints = given
    if not joints:
        raise ValueError(f"joints must name at least one joint of robot {name!r} ({listed}), got none")
    unknown = [j for j in joints if j not in all_joints]
    if unknown:
        raise ValueError(f"joints {', '.join(unknown)} are not joints of robot {name!r}; its joints: {listed}")
    twice = sorted({j for j in joints if joints.count(j) > 1})
    if twice:
        raise ValueError(f"joints must name each joint once; {', '.join(twice)} listed twice")
    return joints


def _reduced(full, lock):
    """``(model, locked)``: ``full`` with the joints named in ``lock`` locked at their neutral value clipped into
    their limits (``pinocchio.buildReducedModel``), and ``{name: value}`` of those joints."""
    if not lock:
        return full, {}
    q_lock = pin.neutral(full)
    low, high = full.lowerPositionLimit, full.upperPositionLimit
    bounded = low <= high
    q_lock[bounded] = np.clip(q_lock[bounded], low[bounded], high[bounded])
    ids = [full.getJointId(j) for j in lock]
    locked = {}
    for j, jid in zip(lock, ids):
        joint = full.joints[jid]
        value = q_lock[joint.idx_q:joint.idx_q + joint.nq]
        locked[j] = float(value[0]) if joint.nq == 1 else value.tolist()
    return pin.buildReducedModel(full, ids, q_lock), locked


def _mid_range(model):
    """The middle of each joint's position range; 0 (pinocchio's neutral) where a joint has no finite limits,
    the nearest limit where it has one."""
    q = pin.neutral(model)
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    for joint in model.joints[1:]:
        if joint.nq != joint.nv:
            continue
        for k in range(joint.idx_q, joint.idx_q + joint.nq):
            lo, hi = low[k], high[k]
            if np.isfinite(lo) and np.isfinite(hi) and lo <= hi:
                q[k] = 0.5 * (lo + hi)
            elif np.isfinite(lo) or np.isfinite(hi):
                q[k] = min(max(q[k], lo), hi)
    return q


def _srdf_postures(full, srdf):
    """The SRDF's reference configurations of ``full``, name -> configuration, in order of preference (the first
    of :data:`POSTURE_NAMES` present, then by name); empty if the file holds none or pinocchio cannot read it."""
    try:
        pin.loadReferenceConfigurations(full, str(srdf), False)
        postures = {entry.key(): np.array(entry.data()) for entry in full.referenceConfigurations}
    except Exception:                   # an SRDF of another robot, or one pinocchio cannot read: no posture
        return {}
    order = [n for n in POSTURE_NAMES if n in postures] + sorted(n for n in postures if n not in POSTURE_NAMES)
    return {n: postures[n] for n in order}


def _default_posture(name, full, model, srdf):
    """``(q_default, source, postures)``; see the module docstring."""
    if name == "wam7" and model.nq == WAM7_Q_WORK.size:
        return WAM7_Q_WORK.copy(), "WAM working configuration q_c", {}
    mid = _mid_range(model)
    found = _srdf_postures(full, srdf) if srdf is not None else {}
    if not found:
        return mid, "middle of the joint ranges", {}
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    bounded = low <= high
    postures = {}
    for state, q_full in found.items():
        q = mid.copy()
        for jid in range(1, model.njoints):
            joint, full_joint = model.joints[jid], full.joints[full.getJointId(model.names[jid])]
            q[joint.idx_q:joint.idx_q + joint.nq] = q_full[full_joint.idx_q:full_joint.idx_q + full_joint.nq]
        if np.all(np.isfinite(q)) and not np.any((q < low)[bounded] | (q > high)[bounded]):
            postures[state] = q
    state = next(iter(found))
    if state not in postures:
        return mid, f"middle of the joint ranges (SRDF group state {state!r} is outside the limits)", postures
    return postures[state], f"SRDF group state {state!r} ({Path(srdf).name})", postures


def _last_body_frame(model, last_joint=None):
    last_joint = model.njoints - 1 if last_joint is None else last_joint
    for frame in reversed(model.frames):
        if frame.type == pin.FrameType.BODY and frame.parentJoint == last_joint:
            return frame.name
    return model.frames[len(model.frames) - 1].name


def _set_armature(model, armature, wam_joints=None):
    """``armature=True``: the WAM's published values for the bundled WAM's joints that are kept (looked up by
    name, so a WAM with some joints locked gets each joint's own value), no change for other robots."""
    if armature is True:
        if wam_joints is not None:
            table = {f"wam_j{i + 1}": value for i, value in enumerate(WAM7_ARMATURE)}
            model.armature = np.array([table[j] for j in wam_joints])
        return
    if armature is False or armature is None:
        model.armature = np.zeros(model.nv)
        return
    model.armature = finite_array(armature, "armature", shape=(model.nv,)).copy()
    if np.any(model.armature < 0):
        raise ValueError("armature must be non-negative")


def _position_limits(model):
    """Per-DoF position limits (length nv); joints whose nq differs from nv (continuous, spherical) get +-inf."""
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    for joint in model.joints[1:]:
        if joint.nq == joint.nv:
            qs, vs = slice(joint.idx_q, joint.idx_q + joint.nq), slice(joint.idx_v, joint.idx_v + joint.nv)
            lower[vs] = model.lowerPositionLimit[qs]
            upper[vs] = model.upperPositionLimit[qs]
    return lower, upper


def _positive_or_inf(values):
    values = np.array(values, dtype=float)
    values[~(values > 0)] = np.inf
    return values
