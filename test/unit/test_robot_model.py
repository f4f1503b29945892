"""Robot models: the WAM URDF against the WAM's published figures, other robots, errors.

The published tables (Barrett's manual D1001, libbarrett, OpenRAVE, barrett_model; each cited in
``test/support/wam_published.py``) are held in ``wam_published`` with a model of the arm written from them alone
(numpy: the DH product, the potential-energy gradient, the Jacobian sum of the mass matrix).  The URDF model is
compared with that model at random postures, and both with figures that follow from the tables at chosen
postures (positions, gravity torques, mass-matrix diagonals), written as strings so that each comparison uses the
precision they are printed with: the tolerance is half a unit of the last printed digit (``_published``).
Positions are in the shoulder frame 0 of the DH table; the URDF base frame is the base plate, 0.346 m lower.
"""
import dataclasses
from decimal import Decimal
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import wam_published as published

from dmp_learning.robot import model as model_module
from dmp_learning.robot.model import _kinematics
from dmp_learning.robot.model import (EXAMPLE_ROBOT_DATA, RobotModel, available_robots, forward_kinematics,
                                      frame_position, load_robot)

SHOULDER_HEIGHT = published.SHOULDER_HEIGHT
Q_ZERO = np.zeros(7)
Q_TEST = np.array([0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
#: the package's working configuration (not published: chosen far from the limits and the elbow singularity)
Q_C = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])
Q_HOME = published.Q_HOME
Q_HORIZONTAL = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])
SHOULDER = np.array([0.0, 0.0, SHOULDER_HEIGHT])


def _published(*texts, floor=0.0):
    """Values printed as ``texts`` and the tolerance of each: half a unit in its last digit (at least ``floor``).

    A bare integer such as ``"0"`` (a zero by symmetry) gets the tolerance ``floor``.
    """
    values = np.array([float(t) for t in texts])
    tol = np.array([max(floor, 0.5 * 10.0 ** Decimal(t).as_tuple().exponent) if "." in t else floor
                    for t in texts])
    return values, tol


def _assert_published(actual, texts, floor=0.0, what=""):
    expected, tol = _published(*texts, floor=floor)
    err = np.abs(np.asarray(actual, dtype=float) - expected)
    assert np.all(err <= tol * (1 + 1e-9)), f"{what}: got {np.round(actual, 6)}, published {texts}"


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7", armature=False)


@pytest.fixture(scope="module")
def wam_armature():
    return load_robot("wam7", armature=True)


@pytest.fixture(scope="module")
def postures(wam):
    return np.random.default_rng(7).uniform(published.Q_LOWER, published.Q_UPPER, size=(30, 7))


# ----------------------------------------------------------------------------------------------- kinematics


def test_wam7_urdf_is_the_published_dh_chain(wam, postures):
    """URDF frames = DH frames of Table 5: link4's origin is DH frame 3's (on the elbow axis), wrist_centre is
    DH frame 5's, toolplate is DH frame 7 (position and orientation)."""
    for q in postures:
        plate = published.tool_plate(q)
        np.testing.assert_allclose(frame_position(wam, q, "link4") - SHOULDER, published.elbow(q), atol=1e-12)
        np.testing.assert_allclose(forward_kinematics(wam, q) - SHOULDER, published.wrist_centre(q), atol=1e-12)
        np.testing.assert_allclose(frame_position(wam, q, "toolplate") - SHOULDER, plate[:3, 3], atol=1e-12)
        pin.framesForwardKinematics(wam.model, wam.data, q)
        np.testing.assert_allclose(wam.data.oMf[wam.frame_id("toolplate")].rotation, plate[:3, :3], atol=1e-12)


def test_wam7_zero_configuration_is_exact(wam):
    # straight up; these follow from the DH lengths alone (0.55 + 0.3, + d7 = 0.06), hence 1e-12.
    np.testing.assert_allclose(forward_kinematics(wam, Q_ZERO) - SHOULDER, [0, 0, 0.85], atol=1e-12)
    np.testing.assert_allclose(frame_position(wam, Q_ZERO, "toolplate") - SHOULDER, [0, 0, 0.91], atol=1e-12)
    np.testing.assert_allclose(frame_position(wam, Q_ZERO, "link4") - SHOULDER, [0.045, 0, 0.55], atol=1e-12)
    pin.framesForwardKinematics(wam.model, wam.data, Q_ZERO)
    np.testing.assert_allclose(wam.data.oMf[wam.frame_id("toolplate")].rotation, np.eye(3), atol=1e-12)


def test_wam7_ee_frame_is_the_wrist_centre(wam):
    assert wam.ee_frame == "wrist_centre"
    rng = np.random.default_rng(1)
    q = rng.uniform(wam.q_lower, wam.q_upper, size=(20, 7))
    wrist = forward_kinematics(wam, q)
    q_wrist_moved = q.copy()
    q_wrist_moved[:, 4:] = rng.uniform(wam.q_lower[4:], wam.q_upper[4:], size=(20, 3))
    # The J5, J6, J7 axes meet at the wrist centre: it does not move with the wrist joints, the plate does.
    np.testing.assert_allclose(forward_kinematics(wam, q_wrist_moved), wrist, atol=1e-12)
    plate = frame_position(wam, q, "toolplate")
    np.testing.assert_allclose(np.linalg.norm(plate - wrist, axis=1), 0.06, atol=1e-12)
    assert np.abs(frame_position(wam, q_wrist_moved, "toolplate") - plate).max() > 0.01


#: Positions (frame 0) at chosen postures, from the DH product of Table 5 (d7 = 0.06), as printed to 4-5 digits.
POSITIONS = [
    pytest.param(Q_TEST, "link4", ("0.25148", "0.16197", "0.46374"), id="test pose elbow"),
    pytest.param(Q_TEST, "wrist_centre", ("0.43735", "0.38814", "0.54323"), id="test pose wrist centre"),
    pytest.param(Q_TEST, "toolplate", ("0.45534", "0.44341", "0.52835"), id="test pose tool plate"),
    pytest.param(Q_C, "wrist_centre", ("0.5835", "0", "0.2377"), id="q_c wrist centre"),
    pytest.param(Q_C, "link4", ("0.3477", "0", "0.4285"), id="q_c elbow"),
    pytest.param(Q_C, "toolplate", ("0.6240", "0", "0.1935"), id="q_c tool plate"),
    pytest.param(Q_HOME, "wrist_centre", ("-0.2667", "0", "-0.0193"), id="home wrist centre"),
    pytest.param(Q_HOME, "toolplate", ("-0.2125", "0", "0.0063"), id="home tool plate"),
]
#: The URDF frame -> the same point from the DH table.
DH_POINT = {"link4": published.elbow, "wrist_centre": published.wrist_centre,
            "toolplate": lambda q: published.tool_plate(q)[:3, 3]}
TOOL_ROTATION_AT_Q_TEST = ("-0.92802", "-0.22123", "0.29973", "0.22123", "0.32007", "0.92120",
                           "-0.29973", "0.92120", "-0.24809")


@pytest.mark.parametrize("q, frame, printed", POSITIONS)
def test_wam7_positions_at_chosen_postures(wam, q, frame, printed):
    _assert_published(DH_POINT[frame](q), printed, floor=1e-9, what=f"{frame} from the DH table")
    _assert_published(frame_position(wam, q, frame) - SHOULDER, printed, floor=1e-9, what=f"{frame} of the URDF")


def test_wam7_tool_rotation_at_the_test_pose_and_reach_at_q_c(wam):
    pin.framesForwardKinematics(wam.model, wam.data, Q_TEST)
    rotation = wam.data.oMf[wam.frame_id("toolplate")].rotation
    _assert_published(published.tool_plate(Q_TEST)[:3, :3].ravel(), TOOL_ROTATION_AT_Q_TEST, what="DH table")
    _assert_published(rotation.ravel(), TOOL_ROTATION_AT_Q_TEST, what="tool rotation")
    assert np.linalg.norm(forward_kinematics(wam, Q_C) - SHOULDER) == pytest.approx(0.630, abs=5e-4)


def test_forward_kinematics_batches(wam):
    rng = np.random.default_rng(2)
    q = rng.uniform(wam.q_lower, wam.q_upper, size=(3, 4, 7))
    batch = forward_kinematics(wam, q)
    assert batch.shape == (3, 4, 3)
    assert forward_kinematics(wam, q[0]).shape == (4, 3)
    assert forward_kinematics(wam, q[0, 0]).shape == (3,)
    fid = wam.frame_id("wrist_centre")
    for k in range(3):
        for n in range(4):
            pin.framesForwardKinematics(wam.model, wam.data, q[k, n])
            np.testing.assert_allclose(batch[k, n], wam.data.oMf[fid].translation, atol=1e-14)


@pytest.mark.parametrize("bad, words", [(np.zeros((4, 6)), ["q", "nq = 7"]),
                                        (np.zeros((2, 2, 2, 7)), ["q"]),
                                        (np.full((2, 7), np.nan), ["q", "finite"])])
def test_forward_kinematics_rejects_bad_input(wam, bad, words):
    with pytest.raises(ValueError) as info:
        forward_kinematics(wam, bad)
    for word in words:
        assert word in str(info.value)


def test_unknown_frame_is_reported(wam):
    with pytest.raises(ValueError, match="frame.*'tool'.*toolplate"):
        frame_position(wam, Q_ZERO, "tool")


# -------------------------------------------------------------------------------------------------- dynamics


def test_wam7_urdf_dynamics_are_the_published_inertials(wam, postures):
    """The URDF's inertials (libbarrett's, re-expressed in the URDF link frames) give the gravity torques and
    the mass-matrix diagonal of libbarrett's DH-frame data."""
    zero = np.zeros(7)
    for q in postures:
        np.testing.assert_allclose(pin.rnea(wam.model, wam.data, q, zero, zero), published.gravity_torques(q),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.diag(pin.crba(wam.model, wam.data, q)), published.mass_matrix_diagonal(q),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(pin.centerOfMass(wam.model, wam.data, q) - SHOULDER,
                                   published.centre_of_mass(q), rtol=0, atol=1e-12)


def test_wam7_masses_and_centre_of_mass(wam):
    moving = sum(wam.model.inertias[j].mass for j in range(1, wam.model.njoints))
    _assert_published([moving], ("19.4588",), what="moving mass")
    assert moving == pytest.approx(published.MASS.sum(), abs=1e-12)
    _assert_published([published.MASS.sum()], ("19.4588",), what="libbarrett's link masses")
    _assert_published([moving + wam.model.inertias[0].mass], ("29.429",), what="with base")
    assert wam.model.inertias[0].mass == published.BASE_MASS
    assert pin.computeTotalMass(wam.model) == pytest.approx(moving)
    com = pin.centerOfMass(wam.model, wam.data, Q_ZERO) - SHOULDER
    _assert_published(published.centre_of_mass(Q_ZERO), ("-0.0017", "0.0055", "0.0790"), what="DH table")
    _assert_published(com, ("-0.0017", "0.0055", "0.0790"), what="COM at q = 0")


@pytest.mark.parametrize("q, printed", [
    (Q_ZERO, ("0", "-0.147", "0", "1.212", "0", "0.0001", "0")),
    (Q_HORIZONTAL, ("0", "-27.96", "-0.060", "-5.056", "-0.062", "-0.139", "0.0001")),
    (Q_C, ("0", "-18.36", "-0.034", "-4.31", "-0.042", "-0.094", "0")),
])
def test_wam7_gravity_torques(wam, wam_armature, q, printed):
    # g(q) = RNEA(q, 0, 0) with g = 9.81 from libbarrett's inertials; tolerance 1e-3 N m or half the last printed
    # digit.  Rotor inertia (armature) only multiplies accelerations, so it must not change these.
    assert np.allclose(wam.model.gravity.linear, [0, 0, -9.81])
    zero = np.zeros(7)
    _assert_published(published.gravity_torques(q), printed, floor=1e-3, what="g(q) from libbarrett's data")
    _assert_published(pin.rnea(wam.model, wam.data, q, zero, zero), printed, floor=1e-3, what="g(q)")
    _assert_published(pin.rnea(wam_armature.model, wam_armature.data, q, zero, zero), printed, floor=1e-3,
                      what="g(q) with armature")


#: Reflected rotor inertia per joint (kg m^2): Barrett's rotor inertia x ratio^2 x motors, as printed to 2-3 digits.
ROTOR = ("0.164", "0.148", "0.053", "0.030", "0.0028", "0.0028", "0.00030")


@pytest.mark.parametrize("q, printed", [
    (Q_ZERO, ("0.1399", "1.8851", "0.00705", "0.1261", "0.00084", "0.00076", "0.000076")),
    (Q_C, ("0.9752", "1.3806", "0.1818", "0.1261", "0.00084", "0.00076", "0.000076")),
])
def test_wam7_mass_matrix_diagonal(wam, wam_armature, q, printed):
    # links only; with armature=True the diagonal grows by exactly the reflected rotor inertias.
    diagonal = np.diag(pin.crba(wam.model, wam.data, q))
    _assert_published(published.mass_matrix_diagonal(q), printed, what="diag M(q) from libbarrett's data")
    _assert_published(diagonal, printed, what="diag M(q)")
    _assert_published(published.ROTOR_INERTIA * published.RATIO ** 2 * published.MOTORS, ROTOR,
                      what="rotor inertia x ratio^2")
    with_rotor = np.diag(pin.crba(wam_armature.model, wam_armature.data, q))
    np.testing.assert_allclose(with_rotor - diagonal, [float(r) for r in ROTOR], rtol=0, atol=1e-12)
    assert np.all(wam.model.armature == 0)


def test_wam7_limits_and_names(wam):
    assert wam.name == "wam7" and wam.nq == wam.nv == 7
    assert wam.joint_names == [f"wam_j{i}" for i in range(1, 8)]
    # position: Barrett D1001 Table 6; velocity: OpenRAVE maxvel; effort: continuous motor torque x ratio x motors
    np.testing.assert_array_equal(wam.q_lower, published.Q_LOWER)
    np.testing.assert_array_equal(wam.q_upper, published.Q_UPPER)
    np.testing.assert_array_equal(wam.v_max, published.V_MAX)
    np.testing.assert_array_equal(wam.tau_max, [62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36])
    _assert_published(published.MOTOR_TORQUE * published.RATIO * published.MOTORS,
                      ("62.6", "84.2", "50.1", "26.8", "6.9", "6.9", "1.36"), what="continuous torque")
    assert Path(wam.urdf).name == "wam7.urdf" and Path(wam.urdf).is_file()


def test_wam7_loaded_by_path_and_custom_frame(wam):
    by_path = load_robot(str(wam.urdf), armature=False, ee_frame="toolplate")
    assert isinstance(by_path, RobotModel) and by_path.ee_frame == "toolplate"
    np.testing.assert_allclose(forward_kinematics(by_path, Q_TEST), frame_position(wam, Q_TEST, "toolplate"))
    with pytest.raises(ValueError, match="frame"):
        load_robot("wam7", ee_frame="no_such_frame")



# ----------------------------------------------------------------------------------------- other robots


def test_panda_loads_with_fingers_locked():
    panda = load_robot("panda")
    assert panda.nq == panda.nv == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert panda.ee_frame == "panda_hand"
    assert panda.q_lower.shape == panda.tau_max.shape == (7,) and np.all(panda.q_lower < panda.q_upper)
    # Franka's published DH: a7 = 0.088 forward; d1 + d3 + d5 - d_flange = 0.333 + 0.316 + 0.384 - 0.107 up.
    np.testing.assert_allclose(forward_kinematics(panda, np.zeros(7)), [0.088, 0.0, 0.926], atol=1e-9)
    q = np.random.default_rng(3).uniform(panda.q_lower, panda.q_upper, size=(5, 7))
    positions = forward_kinematics(panda, q)
    assert positions.shape == (5, 3) and np.all(np.isfinite(positions))
    assert np.all(np.linalg.norm(positions - [0, 0, 0.333], axis=1) < 1.0)  # within the arm's reach


def test_available_robots_all_load():
    names = available_robots()
    assert names[0] == "wam7" and "panda" in names
    assert set(names) <= {"wam7", *EXAMPLE_ROBOT_DATA}
    for name in names[1:]:
        robot = load_robot(name)
        assert robot.nq == robot.nv and robot.model.existFrame(robot.ee_frame)


def test_unknown_robot_name_lists_the_accepted_names():
    with pytest.raises(ValueError) as info:
        load_robot("wam8")
    message = str(info.value)
    assert "'wam8'" in message and "'wam7'" in message and "'panda'" in message and ".urdf" in message


def test_missing_urdf_file_is_named(tmp_path):
    missing = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises(ValueError, match="not found") as info:
        load_robot(missing)
    assert str(missing) in str(info.value)


@pytest.mark.parametrize("text, reason", [
    ("<robot name='broken'><link name='a'>", "XML syntax error"),
    ("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='ghost'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
     "</robot>", "ghost"),
])
def test_broken_urdf_names_the_file_and_the_parser_message(tmp_path, text, reason):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_robot(str(path))
    message = str(info.value)
    assert str(path) in message and reason in message


# ------------------------------------------------------------------------ frame_position without pinocchio

AXES = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1", "U": "0.48 -0.6 0.64"}


def _pinocchio_positions(robot, q, fid):
    """The reference: pinocchio's forwardKinematics + updateFramePlacement, one configuration at a time."""
    model, data = robot.model, robot.model.createData()
    out = []
    for qi in np.reshape(q, (-1, model.nq)):
        pin.forwardKinematics(model, data, qi)
        out.append(pin.updateFramePlacement(model, data, fid).translation.copy())
    return np.array(out).reshape(np.shape(q)[:-1] + (3,))


def _random_q(model, rng, size, scale=1.0):
    """Uniform within the position limits; an unbounded revolute joint (nq = 2) gets scale x (cos, sin) of a
    uniform angle."""
    q = np.empty(size + (model.nq,))
    for joint in model.joints[1:]:
        k = joint.idx_q
        if joint.nq == 2:
            angle = rng.uniform(-np.pi, np.pi, size)
            q[..., k], q[..., k + 1] = scale * np.cos(angle), scale * np.sin(angle)
        else:
            assert joint.nq == 1
            q[..., k] = rng.uniform(model.lowerPositionLimit[k], model.upperPositionLimit[k], size)
    return q


@pytest.fixture
def numpy_only(monkeypatch):
    """Every batch, even one configuration, through the numpy path (not pinocchio's loop for small batches)."""
    monkeypatch.setattr(_kinematics, "_VECTORISED_FROM", 1)         # the module frame_position reads it in


def _assert_matches_pinocchio(robot, q):
    # data=None: the numpy path must not need robot.data (pinocchio's loop would fail on it)
    without_data = dataclasses.replace(robot, data=None)
    for frame in robot.model.frames:
        fid = robot.frame_id(frame.name)
        expected = _pinocchio_positions(robot, q, fid)
        for batch in (q, q[0], q[0, 0]):                     # (K, N, nq), (N, nq), (nq,)
            got = frame_position(without_data, batch, frame.name)
            assert got.shape == batch.shape[:-1] + (3,) and got.flags.writeable
            np.testing.assert_allclose(got, expected[(0,) * (q.ndim - batch.ndim)], rtol=0, atol=1e-12,
                                       err_msg=f"{robot.name} frame {frame.name}")


ROBOTS = [(name, None) for name in ("wam7", *EXAMPLE_ROBOT_DATA)] + [
    ("wam7", ["wam_j1", "wam_j2", "wam_j4", "wam_j6"]),
    ("panda", ["panda_joint1", "panda_joint3", "panda_joint5", "panda_joint7", "panda_finger_joint1"]),
    ("ur5", ["shoulder_pan_joint", "elbow_joint", "wrist_2_joint"]),
]


@pytest.mark.parametrize("name, joints", ROBOTS)
def test_frame_position_is_pinocchios_for_every_frame(numpy_only, name, joints):
    if name not in available_robots():
        pytest.skip(f"{name} is not installed")
    robot = load_robot(name, joints=joints)
    if joints is not None:
        assert robot.joint_names == joints and robot.locked
    _assert_matches_pinocchio(robot, _random_q(robot.model, np.random.default_rng(4), (2, 25)))


def test_frame_position_every_revolute_and_prismatic_joint_type(numpy_only, tmp_path):
    # a chain of all twelve joint types (URDF revolute, continuous, prismatic about x, y, z and an unaligned
    # axis), each at a random placement
    rng = np.random.default_rng(5)
    chain = []
    for i, (kind, axis) in enumerate((k, a) for k in ("revolute", "continuous", "prismatic") for a in AXES):
        xyz, rpy = (" ".join(f"{v:.4f}" for v in rng.uniform(-r, r, 3)) for r in (0.2, 1.5))
        limit = "" if kind == "continuous" else '<limit lower="-1.5" upper="2.0" effort="1" velocity="1"/>'
        chain.append(f'<link name="l{i + 1}"/><joint name="j{i + 1}" type="{kind}"><parent link="l{i}"/>'
                     f'<child link="l{i + 1}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{AXES[axis]}"/>{limit}'
                     f'</joint>')
    path = tmp_path / "every_joint.urdf"
    path.write_text(f'<robot name="every_joint"><link name="l0"/>{"".join(chain)}</robot>')
    robot = load_robot(path)
    kinds = [robot.model.joints[j].shortname().removeprefix("JointModel") for j in range(1, robot.model.njoints)]
    assert kinds == ["RX", "RY", "RZ", "RevoluteUnaligned", "RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned",
                     "PX", "PY", "PZ", "PrismaticUnaligned"]
    _assert_matches_pinocchio(robot, _random_q(robot.model, rng, (2, 25)))
    # (cos, sin) of an unbounded joint that is not on the unit circle: used as given, as pinocchio does
    _assert_matches_pinocchio(robot, _random_q(robot.model, rng, (1, 5), scale=0.7))


FLOATING_URDF = """<robot name="floating">
  <link name="world"/><link name="arm"/><link name="body"/><link name="hand"/>
  <joint name="pan" type="revolute"><parent link="world"/><child link="arm"/><origin xyz="0.1 0 0.2" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="float" type="floating"><parent link="world"/><child link="body"/><origin xyz="0 0.5 0"/></joint>
  <joint name="wrist" type="revolute"><parent link="body"/><child link="hand"/><origin xyz="0.2 0 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>
"""


def test_frame_position_behind_an_unsupported_joint_is_pinocchios(tmp_path):
    # a free-flyer (nq = 7: position, quaternion) is not computed with numpy: pinocchio's loop gives the hand's
    # position (and writes robot.data); the arm's branch has no free-flyer and goes through numpy
    path = tmp_path / "floating.urdf"
    path.write_text(FLOATING_URDF)
    robot = load_robot(path)
    model = robot.model
    assert [model.joints[j].shortname() for j in range(1, model.njoints)] == [
        "JointModelFreeFlyer", "JointModelRX", "JointModelRZ"]
    rng = np.random.default_rng(6)
    n = 2 * model_module._VECTORISED_FROM                   # enough for the numpy path
    q = np.empty((n, model.nq))
    q[:, :3] = rng.uniform(-1, 1, (n, 3))
    quaternion = rng.normal(size=(n, 4))
    q[:, 3:7] = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-2, 2, (n, 2))
    hand = frame_position(robot, q, "hand")
    np.testing.assert_allclose(hand, _pinocchio_positions(robot, q, robot.frame_id("hand")), rtol=0, atol=1e-12)
    check = model.createData()
    pin.forwardKinematics(model, check, q[-1])
    wrist = model.getJointId("wrist")                       # the loop ran: robot.data holds the last q's placements
    np.testing.assert_allclose(robot.data.oMi[wrist].translation, check.oMi[wrist].translation, atol=1e-12)
    arm = frame_position(dataclasses.replace(robot, data=None), q, "arm")
    np.testing.assert_allclose(arm, _pinocchio_positions(robot, q, robot.frame_id("arm")), rtol=0, atol=1e-12)
