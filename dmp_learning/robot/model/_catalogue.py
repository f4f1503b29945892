"""The robots the package knows by name: the bundled WAM and the example-robot-data arms, and where their files are."""
from __future__ import annotations

import importlib.util
import os
import site
import sysconfig
from pathlib import Path

import numpy as np

from ...core.resources import config_file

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
