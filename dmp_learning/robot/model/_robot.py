"""The :class:`RobotModel` record: a Pinocchio model with its limits, end-effector frame and postures."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ...core.validation import finite_array
from ._posture import _mid_range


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
        Default posture, inside the position limits (see :mod:`dmp_learning.robot.model`): where the simulator
        starts and where the taught circle of a robot other than the WAM is centred.  Default: the middle of the
        limits.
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
