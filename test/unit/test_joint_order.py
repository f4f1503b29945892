"""Joint order: a model in any joint order works with any node (Dmp.reordered, the generator and
learner nodes), and `dmp-learning fit --robot` fits exactly the robot's joints in its order."""
import numpy as np
import pytest

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.validation import joint_difference
from dmp_learning.robot.model import EXAMPLE_ROBOT_DATA, _example_robot_data_dir, load_robot, load_robot_for_model
from dmp_learning.runtime import safety
from dmp_learning.runtime.reference import ReferenceGenerator
from samples import wam_model

WAM = [f"wam_j{i}" for i in range(1, 8)]
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
PERM = [3, 0, 6, 2, 5, 1, 4]


def random_dmp(names, n_exc=4, seed=0):
    rng = np.random.default_rng(seed)
    d = len(names)
    k_co = np.linalg.qr(rng.normal(size=(d, 3)))[0]
    return Dmp(theta=rng.normal(size=(d, 12)), theta_e=rng.normal(size=(d, n_exc)), y0=rng.normal(size=d),
               goal=rng.normal(size=d), yd0=rng.normal(size=d), tau=2.0, dt=0.01, n_steps=201,
               joint_names=names, metadata={"k_co": k_co.tolist(), "source": "test"})


def test_reordered_permutes_every_per_joint_array_consistently():
    dmp = random_dmp(WAM)
    names = [WAM[i] for i in PERM]
    other = dmp.reordered(names)
    assert other.joint_names == names and dmp.joint_names == WAM            # the original is untouched
    for field in ("theta", "theta_e", "y0", "goal", "yd0"):
        np.testing.assert_array_equal(getattr(other, field), getattr(dmp, field)[PERM])
    np.testing.assert_array_equal(np.array(other.metadata["k_co"]), np.array(dmp.metadata["k_co"])[PERM])
    assert other.metadata["source"] == "test"
    # the movement is the same, its columns permuted (initial velocity and second layer included)
    for a, b in zip(other.rollout(), dmp.rollout()):
        np.testing.assert_allclose(a, b[:, PERM], rtol=0, atol=1e-12)
    # and back again gives the original exactly
    assert other.reordered(WAM) == dmp
    assert dmp.reordered(WAM) is dmp


@pytest.mark.parametrize("names, words", [
    (WAM[:6], ["permutation", "missing wam_j7"]),
    (WAM[:6] + ["gripper"], ["missing wam_j7", "not in the model: gripper"]),
    (WAM[:6] + ["wam_j1"], ["listed twice"]),
])
def test_reordered_refuses_other_joints_in_one_line(names, words):
    with pytest.raises(ValueError) as info:
        random_dmp(WAM).reordered(names)
    message = str(info.value)
    assert "\n" not in message and all(w in message for w in words), message


@pytest.mark.parametrize("got, says", [
    (WAM, ""),
    (WAM[::-1], "the same joints in another order"),
    (WAM[:6], "missing wam_j7"),
    (WAM[:6] + ["gripper"], "missing wam_j7; not in the model: gripper"),
    (WAM + ["wam_j1"], "listed twice: wam_j1"),
])
def test_joint_difference_says_what_differs(got, says):
    # the one joint-name comparison: Dmp.reordered, the reference generator and the learner's workers use it
    assert joint_difference(WAM, got) == says


def test_reference_generator_refuses_a_model_in_another_order_saying_so():
    limits = safety.Limits.from_robot(load_robot("wam7"))
    shuffled = wam_model().reordered([WAM[i] for i in PERM])
    with pytest.raises(ValueError, match=r"\(the same joints in another order\): the model was made for another"):
        ReferenceGenerator(shuffled, limits)
    assert ReferenceGenerator(wam_model(), limits).dmp.joint_names == WAM

# ------------------------------------------------------------------------------------------- nodes, in-process

def test_robot_for_a_model_keeps_exactly_its_joints():
    urdf = _example_robot_data_dir() / EXAMPLE_ROBOT_DATA["panda"][0]
    robot = load_robot_for_model(urdf, PANDA_ARM[::-1])
    assert robot.joint_names == PANDA_ARM and set(robot.locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert load_robot_for_model(urdf, PANDA_ARM, joints=PANDA_ARM[:6]).joint_names == PANDA_ARM[:6]
    with pytest.raises(ValueError, match=r"model joints \['wam_j1'.* are not panda's \(panda_joint1, .*"
                                         r"panda_finger_joint2\): the model was made for another robot"):
        load_robot_for_model("panda", WAM)
    with pytest.raises(ValueError, match="robot must be one of"):
        load_robot_for_model("wam8", WAM)


# ------------------------------------------------------------------------------------------- fit --robot

def shuffled_panda_bag(path):
    """2,500 joint states at 500 Hz (1 s still, a 3 s move, 1 s still) of the panda's arm, listed in a shuffled
    order and followed by a finger joint."""
    from dmp_learning.bags import types
    from dmp_learning.bags.writer import BagWriter

    panda = load_robot("panda")
    t = np.arange(2500) / 500.0
    move, _, _ = minimum_jerk(panda.q_default, panda.q_default + np.linspace(0.1, 0.4, 7), t[:1500])
    q = np.vstack([np.repeat(move[:1], 500, axis=0), move, np.repeat(move[-1:], 500, axis=0)])
    names = [PANDA_ARM[i] for i in PERM] + ["panda_finger_joint1"]
    store = types.typestore()
    with BagWriter(path, flush_period=1e9) as w:
        for t_i, q_i in zip(t, q):
            stamp = int(round(t_i * 1e9)) + 10**9
            header = store.types["std_msgs/msg/Header"](stamp=types.time_msg(stamp), frame_id="")
            msg = types.make(types.JOINT_STATE, header=header, name=names,
                             position=np.append(q_i[PERM], 0.02), velocity=np.zeros(0), effort=np.zeros(0))
            w.write("/joint_states", types.JOINT_STATE, msg, stamp)
    return path, move[0], move[-1]


@pytest.fixture(scope="module")
def panda_bag(tmp_path_factory):
    return shuffled_panda_bag(tmp_path_factory.mktemp("bag") / "demo")


def test_fit_with_robot_fits_its_joints_in_its_order(tmp_path, panda_bag, capsys):
    from dmp_learning.tools import cli
    bag, start, end = panda_bag
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "plain.yaml"), "--n-basis", "15"]) == 0
    plain = Dmp.load(tmp_path / "plain.yaml")               # without --robot: the bag's order, finger included
    assert plain.joint_names == [PANDA_ARM[i] for i in PERM] + ["panda_finger_joint1"]
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "panda.yaml"), "--n-basis", "15",
                     "--robot", "panda"]) == 0
    dmp = Dmp.load(tmp_path / "panda.yaml")
    assert dmp.joint_names == PANDA_ARM and dmp.metadata["robot"] == "panda"
    np.testing.assert_allclose(dmp.y0, start, atol=1e-3)        # the still start is trimmed: nearly the start
    np.testing.assert_allclose(dmp.goal, end, atol=1e-3)
    back = [plain.joint_names.index(j) for j in PANDA_ARM]       # the same fit, columns in the robot's order
    for field in ("y0", "goal", "yd0", "theta"):
        np.testing.assert_allclose(getattr(dmp, field), getattr(plain, field)[back], rtol=0, atol=1e-9)
    # --joints with --robot: a subset of its joints, fitted in the robot's order
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "three.yaml"), "--n-basis", "15", "--robot", "panda",
                     "--joints", "panda_joint6,panda_joint2,panda_joint4"]) == 0
    three = Dmp.load(tmp_path / "three.yaml")
    assert three.joint_names == ["panda_joint2", "panda_joint4", "panda_joint6"]
    np.testing.assert_allclose(three.goal, end[[1, 3, 5]], atol=1e-3)


def test_fit_with_robot_and_foreign_joints_is_one_line(tmp_path, panda_bag, capsys):
    from dmp_learning.tools import cli
    bag, _, _ = panda_bag
    capsys.readouterr()
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "x.yaml"), "--robot", "panda",
                     "--joints", "panda_joint1,wam_j2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dmp-learning: error: --robot/--joints: joints wam_j2")
    assert "panda_finger_joint2" in err and not (tmp_path / "x.yaml").exists()
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "x.yaml"), "--robot", "wam7"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "lacked joints ['wam_j1'" in err    # the bag has no WAM joints
    assert "panda_finger_joint1" in err                                        # ... and says which it has
