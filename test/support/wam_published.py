"""The Barrett WAM 7-DoF as its makers and public models publish it, and a model of it written from those figures
alone (numpy, no URDF, no Pinocchio): what the tests check the package's ``config/wam7.urdf`` against.

Sources (public):

* Barrett Technology, *WAM Arm User's Manual*, D1001 (2008): Table 5, the 7-DoF standard (Spong) DH parameters,
  ``A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with every theta offset 0 (frame 0 at the shoulder, where the J1
  and J2 axes meet; q = 0 points the arm straight up); Table 6, the joint position limits; Table 8, the
  motor-to-joint ratios.  The same DH rows are in libbarrett's ``config/wam7w.conf``.
* ``BarrettTechnology/libbarrett``: ``config/wam7w.conf``, the "Sept 2008" link inertials (mass; centre of mass
  in DH frame i; inertia tensor about the centre of mass, axes parallel to DH frame i) and the wrist
  differential ratio 9.7; ``config/calibration_data/wam7w/zerocal.conf``, the home posture.
* Barrett support wiki, *WAM Specifications: Motors*: maximum continuous torque (1.490 N m for M1-M4, 0.356 N m
  for M5-M6, 0.091 N m for M7) and rotor inertia (9.293e-5, 1.472e-5, 1.349e-6 kg m^2) of the motors.
* ``jhu-lcsr/barrett_model`` (``models/components.urdf.xacro``) and ``rdiankov/openrave``
  (``src/robots/wam7.kinbody.xml``): the shoulder 0.346 m above the base mounting face; OpenRAVE's ``maxvel``,
  the velocity limits (Barrett publishes none).  OpenRAVE's ``test/test_iksolver.py`` (an embedded BarrettWAM):
  the base mass 9.97059584 kg.
"""
import numpy as np

#: Barrett D1001 Table 5: a_i, alpha_i, d_i (m, rad) of links 1-7; d7 is the tool plate (the manual's 0.06 m).
DH_A = np.array([0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([-1, 1, -1, 1, -1, 1, 0]) * np.pi / 2
DH_D = np.array([0.0, 0.0, 0.55, 0.0, 0.3, 0.0, 0.06])
#: jhu-lcsr/barrett_model, OpenRAVE: frame 0 (the shoulder) above the base mounting face (m).
SHOULDER_HEIGHT = 0.346

#: libbarrett wam7w.conf, "Sept 2008": link masses (kg), centres of mass (m, DH frame i), inertia tensors
#: about the centre of mass (kg m^2: Ixx, Ixy, Ixz, Iyy, Iyz, Izz; axes of DH frame i).
MASS = np.array([10.7677, 3.8749, 1.8023, 2.17266212, 0.35655692, 0.40915886, 0.07548270])
COM = np.array([[-0.00443, 0.12189, -0.00066], [-0.00237, 0.03106, 0.01542], [-0.03826, 0.20751, 0.00003],
                [0.00553408, 0.00006822, 0.11927695], [0.00005483, 0.02886286, 0.00148493],
                [-0.00005923, -0.01686123, 0.02419052], [0.00014836, 0.00007252, -0.00335185]])
INERTIA = np.array([
    [0.13488033, -0.00213041, -0.00012485, 0.11328369, 0.00068555, 0.09046330],
    [0.02140958, 0.00027172, 0.00002461, 0.01377875, -0.00181920, 0.01558906],
    [0.05911077, -0.00249612, 0.00000738, 0.00324550, -0.00001767, 0.05927043],
    [0.01067491, 0.00004503, -0.00135557, 0.01058659, -0.00011002, 0.00282036],
    [0.00037112, -0.00000008, -0.00000003, 0.00019434, -0.00001613, 0.00038209],
    [0.00054889, 0.00000019, -0.00000010, 0.00023846, -0.00004430, 0.00045133],
    [0.00003911, 0.00000019, 0.0, 0.00003877, 0.0, 0.00007614]])
#: OpenRAVE's embedded BarrettWAM: the base (fixed) mass (kg).
BASE_MASS = 9.97059584

#: Barrett D1001 Table 6: joint position limits (rad).
Q_LOWER = np.array([-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0])
Q_UPPER = np.array([2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0])
#: OpenRAVE wam7.kinbody.xml ``maxvel`` (rad/s).
V_MAX = np.array([1.571, 1.047, 2.094, 2.094, 4.189, 4.189, 1.047])
#: Motor-to-joint ratios: D1001 Table 8 (J3's is J2's 28.25 over the differential factor 1.68; J5, J6 libbarrett's
#: wrist differential 9.7), and how many motors drive each joint (the cable differentials J2/J3 and J5/J6 share two).
RATIO = np.array([42.0, 28.25, 28.25 / 1.68, 18.0, 9.7, 9.7, 14.93])
MOTORS = np.array([1, 2, 2, 1, 2, 2, 1])
#: Barrett motor table: maximum continuous torque (N m) and rotor inertia (kg m^2) of each joint's motors.
MOTOR_TORQUE = np.array([1.490] * 4 + [0.356] * 2 + [0.091])
ROTOR_INERTIA = np.array([9.293e-5] * 4 + [1.472e-5] * 2 + [1.349e-6])
#: libbarrett zerocal.conf: home, folded back and down, at (or past) the J2 and J4 limits.
Q_HOME = np.array([0.0, -2.0, 0.0, 3.13, 0.0, 0.0, 0.0])

GRAVITY = 9.81


def dh_frames(q):
    """The 4x4 poses of DH frames 0..7 in frame 0 (the shoulder) at the joint angles q (7,)."""
    pose, frames = np.eye(4), [np.eye(4)]
    for qi, a, alpha, d in zip(q, DH_A, DH_ALPHA, DH_D):
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        pose = pose @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0.0, sa, ca, d],
                                [0.0, 0.0, 0.0, 1.0]])
        frames.append(pose)
    return frames


def elbow(q):
    """Origin of DH frame 3, on the elbow axis (frame 0)."""
    return dh_frames(q)[3][:3, 3]


def wrist_centre(q):
    """Origin of DH frames 5 and 6, where the J5, J6 and J7 axes meet (frame 0)."""
    return dh_frames(q)[5][:3, 3]


def tool_plate(q):
    """Pose (4x4) of DH frame 7, the tool plate d7 = 0.06 m beyond the wrist centre (frame 0)."""
    return dh_frames(q)[7]


def _link_coms(q):
    frames = dh_frames(q)
    return np.array([frames[i + 1][:3, :3] @ COM[i] + frames[i + 1][:3, 3] for i in range(7)]), frames


def centre_of_mass(q):
    """Centre of mass of links 1-7 (frame 0)."""
    coms, _ = _link_coms(q)
    return MASS @ coms / MASS.sum()


def gravity_torques(q):
    """g(q) = dV/dq, the torques holding the arm still against gravity (-9.81 m/s^2 along z0): for joint j, with
    axis z_{j-1} through o_{j-1}, ``g_j = -sum_{i >= j} m_i (0, 0, -9.81) . (z_{j-1} x (c_i - o_{j-1}))``."""
    coms, frames = _link_coms(q)
    weight = np.array([0.0, 0.0, -GRAVITY])
    return np.array([-sum(MASS[i] * weight @ np.cross(frames[j][:3, 2], coms[i] - frames[j][:3, 3])
                          for i in range(j, 7)) for j in range(7)])


def mass_matrix_diagonal(q):
    """Diagonal of M(q) = sum_i (m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i), links only (no rotor inertia)."""
    coms, frames = _link_coms(q)
    out = np.zeros(7)
    for j in range(7):
        z, o = frames[j][:3, 2], frames[j][:3, 3]
        for i in range(j, 7):
            xx, xy, xz, yy, yz, zz = INERTIA[i]
            rot = frames[i + 1][:3, :3]
            tensor = rot @ np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) @ rot.T
            out[j] += MASS[i] * np.sum(np.cross(z, coms[i] - o) ** 2) + z @ tensor @ z
    return out
