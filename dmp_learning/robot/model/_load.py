"""Building a :class:`RobotModel` from a robot's name, a URDF or xacro file, or URDF text."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from ._catalogue import (_WAM7_EE_FRAME, EXAMPLE_ROBOT_DATA, EXAMPLE_ROBOT_DATA_SRDF, _example_robot_data_dir,
                         _known_robot, _wam7_urdf, available_robots)
from ._joints import _kept_joints, _last_body_frame, _position_limits, _positive_or_inf, _reduced, _set_armature
from ._posture import _default_posture
from ._robot import RobotModel
from ._urdf import _build_model, _looks_like_path, _split_xacro, expand_xacro, urdf_robot_name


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
    source = _source(robot)
    full, name = source.full, source.name
    all_joints = [full.names[j] for j in range(1, full.njoints)]
    keep = ([j for j in all_joints if j not in source.locked_by_default] if joints is None
            else _kept_joints(joints, all_joints, name))
    default_ee = source.default_ee
    if default_ee is None:
        default_ee = _last_body_frame(full, max(full.getJointId(j) for j in keep))
    model, locked = _reduced(full, [j for j in all_joints if j not in keep])

    joint_names = [model.names[j] for j in range(1, model.njoints)]
    _set_armature(model, armature, joint_names if source.bundled_wam else None)
    q_lower, q_upper = _position_limits(model)
    q_default, posture_source, postures = _default_posture(name if source.description is None else None, full,
                                                           model, source.srdf)
    result = RobotModel(model=model, data=model.createData(), joint_names=joint_names,
                        q_lower=q_lower, q_upper=q_upper,
                        v_max=_positive_or_inf(model.velocityLimit), tau_max=_positive_or_inf(model.effortLimit),
                        ee_frame=default_ee if ee_frame is None else ee_frame, name=name, urdf=source.path,
                        q_default=q_default, q_default_source=posture_source, locked=locked, postures=postures,
                        description=source.description)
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


@dataclass
class _Source:
    """What :func:`load_robot` starts from: the URDF's full model and what comes with the robot it names."""

    full: pin.Model
    name: str
    path: Path | None = None
    default_ee: str | None = None             # None: the last body frame of the last joint kept
    srdf: Path | None = None
    locked_by_default: tuple = ()
    bundled_wam: bool = False
    description: str | None = None            # URDF text not read from a .urdf file


def _source(robot):
    """The :class:`_Source` of ``robot`` (as :func:`load_robot` takes it)."""
    if isinstance(robot, str) and robot.lstrip().startswith("<"):
        robot = _known_robot(robot) or robot           # a bundled robot's own text, e.g. published by the sim
    is_name = isinstance(robot, str) and (robot == "wam7" or robot in EXAMPLE_ROBOT_DATA)
    if isinstance(robot, str) and robot.lstrip().startswith("<"):
        full = _build_model(text=robot)
        return _Source(full, urdf_robot_name(robot), description=robot)
    if not is_name and (isinstance(robot, os.PathLike) or (isinstance(robot, str) and _looks_like_path(robot))):
        return _file_source(robot)
    if robot == "wam7":
        path = _wam7_urdf()
        return _Source(_build_model(path), "wam7", path, default_ee=_WAM7_EE_FRAME, bundled_wam=True)
    if robot in EXAMPLE_ROBOT_DATA:
        relative, default_ee, locked_by_default = EXAMPLE_ROBOT_DATA[robot]
        root = _example_robot_data_dir()
        path = root / relative
        full = _build_model(path)
        srdf = None
        if robot in EXAMPLE_ROBOT_DATA_SRDF and (root / EXAMPLE_ROBOT_DATA_SRDF[robot]).is_file():
            srdf = root / EXAMPLE_ROBOT_DATA_SRDF[robot]
        return _Source(full, robot, path, default_ee=default_ee, srdf=srdf, locked_by_default=locked_by_default)
    accepted = ", ".join(repr(n) for n in available_robots())
    raise ValueError(f"robot must be one of {accepted}, a path to a .urdf or .xacro file, or URDF text; "
                     f"got {robot!r}")


def _file_source(robot):
    """The :class:`_Source` of a path to a URDF file (with ``<stem>.srdf`` beside it or in ``../srdf/``), or to a
    xacro file with its arguments."""
    path, mappings = _split_xacro(robot)
    if path.name.endswith(".xacro"):
        description = expand_xacro(path, mappings)
        full = _build_model(text=description, label=str(path))
        return _Source(full, path.name.removesuffix(".xacro").removesuffix(".urdf"), path, description=description)
    full = _build_model(path)
    srdf = next((p for p in (path.with_suffix(".srdf"),
                             path.parent.parent / "srdf" / f"{path.stem}.srdf") if p.is_file()), None)
    return _Source(full, path.stem, path, srdf=srdf)
