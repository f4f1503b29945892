"""The built-in tasks: circle (shape check, from_params), viapoint (tolerances, Eq. 12), track (CSV and bags)."""
import numpy as np
import pytest

from dmp_learning.core.dmp import minimum_jerk
from dmp_learning.core.geometry import tracking_error
from dmp_learning.core.learning import Learner
from dmp_learning.robot.model import WAM7_Q_WORK, forward_kinematics, frame_position, load_robot
from dmp_learning.robot.teach import circle_demonstration, coaching_demonstration, wrist_ik
from dmp_learning.runtime.run import learn
from dmp_learning.tasks import make_task, task_settings
from dmp_learning.tasks.base import Rollout, TaskContext
from dmp_learning.tasks.circle import MAX_RESIDUAL, MIN_SWEEP_DEG, CircleTask, check_circle
from dmp_learning.tasks.viapoint import ViaPoints, ViaPointTask, viapoints_in_workspace
from dmp_learning.tools.experiments.circle_bench import builtin_dmp, circle_task
from dmp_learning.tools.experiments.viapoint_bench import config_for, demonstration_dmp


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


@pytest.fixture(scope="module")
def wam_dmp(wam):
    return builtin_dmp(wam)


@pytest.fixture(scope="module")
def context(wam, wam_dmp):
    return TaskContext.from_dmp(wam_dmp, wam)


def one_line_error(excinfo):
    text = str(excinfo.value)
    assert "\n" not in text, text
    return text


def batch_of(context, k=3, scale=0.02, seed=0):
    """Perturbed copies of the initial motion and random commanded accelerations, (k, N, d) each."""
    rng = np.random.default_rng(seed)
    q = context.q_initial + scale * np.sin(np.linspace(0, np.pi, context.times.size))[None, :, None] \
        * rng.normal(size=(k, 1, context.q_initial.shape[1]))
    return q, rng.normal(0.0, 0.1, q.shape)


# -------------------------------------------------------------------------------------------------- circle
def test_circle_from_params_is_circle_task(wam, wam_dmp, context):
    task = make_task("circle", context)
    ref = circle_task(wam_dmp, wam)
    assert isinstance(task, CircleTask) and task.accel_weight == ref.accel_weight
    q, qdd = batch_of(context)
    ev = task.evaluate(Rollout(t=context.times, q=q, qdd_cmd=qdd, q_cmd=q + 1.0))   # q_cmd is not tracked
    assert np.array_equal(ev.costs, ref.costs(q, None, qdd))
    assert ev.terms.keys() == {"track", "accel"}
    track, accel = ref.cost_terms(q, None, qdd)
    assert np.array_equal(ev.terms["track"], track) and np.array_equal(ev.terms["accel"], accel)
    err = tracking_error(task.circle, forward_kinematics(wam, q), task.targets)
    assert np.allclose(ev.errors["rms"], err.rms, rtol=1e-12) and np.allclose(ev.errors["max"], err.max, rtol=1e-12)
    single = task.evaluate(Rollout(t=context.times, q=q[1], qdd_cmd=qdd[1]))
    assert np.array_equal(single.costs, ev.costs[1]) and isinstance(single.errors["rms"], float)
    # settings reach from_demonstration
    fixed = make_task("circle", context, task_settings("{accel_weight: 2.0, mode: nearest}"))
    assert fixed.accel_weight == 2.0 and fixed.mode == "nearest"


@pytest.mark.parametrize("demo, seed", [(circle_demonstration, s) for s in range(4)]
                         + [(coaching_demonstration, s) for s in (1, 2, 4)])
def test_the_builtin_demonstrations_pass_the_circle_check_with_margin(wam, demo, seed):
    _, q = demo(wam, seed=seed, rate=100.0)
    shape = check_circle(forward_kinematics(wam, q))
    assert shape.residual < 0.5 * MAX_RESIDUAL and shape.sweep_deg > MIN_SWEEP_DEG + 60


def reach(wam, corner=False, n=301):
    """The wrist in a straight 30 cm line (or an L: 20 cm sideways, then 20 cm up), with 0.1 mm noise."""
    s = minimum_jerk([0.0], [1.0], np.linspace(0, 1, n))[0]
    p0 = forward_kinematics(wam, WAM7_Q_WORK)
    if corner:
        path = np.concatenate([p0 + s * [0, 0.2, 0], p0 + [0, 0.2, 0] + s * [0, 0, 0.2]])
    else:
        path = p0 + s * [0, 0.3, 0]
    q = wrist_ik(wam, path, WAM7_Q_WORK)
    return q + np.random.default_rng(0).normal(0.0, 1e-4, q.shape)


def reach_context(wam, q):
    return TaskContext(robot=wam, times=np.arange(q.shape[0]) * 0.01, q_initial=q,
                       joint_names=list(wam.joint_names))


def test_the_circle_task_refuses_a_straight_reach_by_its_sweep(wam):
    with pytest.raises(ValueError) as exc:
        make_task("circle", reach_context(wam, reach(wam)))
    text = one_line_error(exc)
    assert "task 'circle': the initial motion's wrist path is not close to a circle" in text
    assert "below the limit min_sweep_deg = 270" in text and "it sweeps 0 deg" in text
    assert "max_residual" not in text.split("(set")[0]       # its residual is tiny: only the sweep refuses it


def test_the_circle_task_refuses_an_l_shaped_reach_giving_residual_and_limit(wam):
    with pytest.raises(ValueError) as exc:
        make_task("circle", reach_context(wam, reach(wam, corner=True)))
    text = one_line_error(exc)
    assert "is 11.4 % of the radius, above the limit max_residual = 0.08 (8 %)" in text
    assert "it sweeps 174 deg about the circle's centre, below the limit min_sweep_deg = 270" in text
    # the limits are settings
    task = make_task("circle", reach_context(wam, reach(wam, corner=True)),
                     {"max_residual": 0.2, "min_sweep_deg": 90})
    assert isinstance(task, CircleTask)


def test_the_circle_task_refuses_points_on_a_line_and_bad_contexts(wam):
    with pytest.raises(ValueError) as exc:
        check_circle(np.outer(np.linspace(0, 1, 20), [1.0, 2.0, 3.0]))
    assert "not close to a circle (points must not all lie on one line" in one_line_error(exc)
    with pytest.raises(ValueError, match="needs the robot"):
        make_task("circle", TaskContext(times=np.arange(5.0), q_initial=np.zeros((5, 7))))


# ------------------------------------------------------------------------------------------------ viapoint
class Eq12ByHand:
    """Eq. 12 written out independently of ViaPoints: the via-point at t = 0.3 s (step 15), the goal at 0.5 s."""

    def costs(self, y, yd, ydd):
        angles = np.cumsum(y, axis=-1)
        tip = 0.1 * np.stack([np.cos(angles).sum(-1), np.sin(angles).sum(-1)], axis=-1)
        w = np.arange(10, 0, -1)                     # d + 1 - s for s = 1 .. 10
        c = 1e-6 * (ydd ** 2 @ w) / 55
        c[..., 15] += np.sum((tip[..., 15, :] - (0.5, 0.5)) ** 2, axis=-1)
        c[..., 25] += np.sum((tip[..., 25, :] - (0.0, 0.6955)) ** 2, axis=-1)
        return c


@pytest.mark.parametrize("strategy", ["standard", "dual"])
def test_eq12_is_the_special_case_bit_for_bit(strategy):
    task = ViaPointTask()
    assert isinstance(task, ViaPoints) and type(ViaPoints.eq12()) is ViaPointTask
    assert task.steps.tolist() == [15] and task.n_steps == 26 and task.tolerances.tolist() == [0.0]
    dmp = demonstration_dmp(task)
    curves = [learn(Learner(dmp, config_for(strategy, 1e4, 6, 10, [0, 3])), t).cost for t in (task, Eq12ByHand())]
    assert np.array_equal(curves[0], curves[1])
    y, yd, ydd = Learner(dmp, config_for(strategy, 1e4, 1, 10, 0)).policy.dmp.rollout()
    ev = task.evaluate(Rollout(t=task.times, q=y, qdd_cmd=ydd))
    assert ev.terms.keys() == {"accel", "via", "goal"}
    assert ev.errors["via 1"] == pytest.approx(np.linalg.norm(task.end_effector(y[15]) - (0.5, 0.5)), rel=1e-12)
    assert ev.errors["goal"] == pytest.approx(np.linalg.norm(task.end_effector(y[25]) - (0.0, 0.6955)), rel=1e-12)


def identity_task(**kw):
    """Via-points for a 'robot' whose three joints are the tool's x, y, z (kinematics q -> q)."""
    grid = np.linspace(0.0, 1.0, 11)
    return ViaPoints(grid, kinematics=lambda q: q, **kw)


def test_viapoint_tolerances_cost_only_the_squared_excess():
    grid = np.linspace(0.0, 1.0, 11)
    p = np.array([0.1, 0.2, 0.3])
    q = np.tile(p + [0.03, 0.0, 0.04], (11, 1))              # 5 cm from p at every step
    still = np.zeros_like(q)
    for tol, expected in [(0.0, 0.05 ** 2), (0.02, 0.03 ** 2), (0.05, 0.0), (0.08, 0.0)]:
        task = identity_task(points=[p], times=[0.46], tolerance=tol, weight=2.0)
        ev = task.evaluate(Rollout(t=grid, q=q, qdd_cmd=still))
        assert ev.costs[5] == pytest.approx(2.0 * expected, abs=1e-15), tol        # 0.46 s -> step 5 (0.5 s)
        assert np.all(np.delete(ev.costs, 5) == 0.0)
        assert ev.errors == {"via 1": pytest.approx(0.05, rel=1e-12)}
    # two via-points and a goal, each with its own tolerance
    task = identity_task(points=[p, p + 0.1], times=[0.2, 0.7], tolerance=[0.0, 0.01], goal=p - 0.1,
                         goal_tolerance=0.1, weight=1.0)
    q = np.tile(p, (11, 1))
    ev = task.evaluate(Rollout(t=grid, q=q, qdd_cmd=still))
    d = np.sqrt(3) * 0.1
    assert ev.costs[2] == 0.0 and ev.costs[7] == pytest.approx((d - 0.01) ** 2, rel=1e-12)
    assert ev.costs[10] == pytest.approx((d - 0.1) ** 2, rel=1e-12)
    assert ev.errors["via 1"] == 0.0 and ev.errors["via 2"] == pytest.approx(d)
    assert ev.errors["goal"] == pytest.approx(d)


def test_viapoint_acceleration_penalty_with_joint_weights():
    grid = np.linspace(0.0, 1.0, 11)
    qdd = np.zeros((11, 3))
    qdd[3] = [1.0, 2.0, 3.0]
    q = np.zeros((11, 3))
    plain = identity_task(goal=[0, 0, 0], accel_weight=0.5).evaluate(Rollout(t=grid, q=q, qdd_cmd=qdd))
    weighted = identity_task(goal=[0, 0, 0], accel_weight=0.5, joint_weights=[1, 0, 2]).evaluate(
        Rollout(t=grid, q=q, qdd_cmd=qdd))
    assert plain.terms["accel"][3] == pytest.approx(0.5 * 14) and weighted.terms["accel"][3] == pytest.approx(0.5 * 19)
    assert np.count_nonzero(plain.costs) == 1


def test_viapoint_errors(context):
    cases = [({"points": [[0.5, 0, 0.6]], "times": [30.0]}, "times[0] = 30 s is outside the motion"),
             ({"points": [[0.5, 0, 0.6], [0.5, 0, 0.5]], "times": [1.0]}, "one time (s) per via-point (2)"),
             ({"points": [[0.5, 0, 0.6]]}, "times must give the time"),
             ({"points": [[0.5, 0]], "times": [1.0]}, "the points are 2-D but the kinematics give"),
             ({"points": [[0.5, 0, 0.6]], "times": [1.0], "tolerance": -1}, "tolerance must be non-negative"),
             ({"goal": [0.5, 0, 0.6], "frame": "nope"}, "frame must be the name of a frame"),
             ({"goal": [0.5, 0, 0.6], "kinematics": "nowhere_module:fk"}, "kinematics 'nowhere_module:fk': module")]
    for params, words in cases:
        with pytest.raises(ValueError) as exc:
            make_task("viapoint", context, params)
        text = one_line_error(exc)
        assert text.startswith("task 'viapoint': ") and words in text, params


def test_viapoint_on_the_wam_scores_the_tool_at_its_times(wam, context):
    task = make_task("viapoint", context, task_settings(
        "{points: [[0.6, 0.0, 0.6], [0.55, 0.05, 0.6]], times: [5.0, 10.0], goal: [0.58, 0.0, 0.58], "
        "frame: toolplate}"))
    q, qdd = batch_of(context)
    ev = task.evaluate(Rollout(t=context.times, q=q, qdd_cmd=qdd))
    for m, (t, p) in enumerate([(5.0, [0.6, 0.0, 0.6]), (10.0, [0.55, 0.05, 0.6])]):
        i = int(np.argmin(np.abs(context.times - t)))
        dist = np.linalg.norm(frame_position(wam, q[:, i], "toolplate") - p, axis=-1)
        assert np.allclose(ev.errors[f"via {m + 1}"], dist, rtol=1e-12)
        assert np.allclose(ev.terms["via"][:, i], 1e4 * dist ** 2, rtol=1e-12)
    end = np.linalg.norm(frame_position(wam, q[:, -1], "toolplate") - [0.58, 0.0, 0.58], axis=-1)
    assert np.allclose(ev.errors["goal"], end, rtol=1e-12)
    assert np.allclose(ev.terms["accel"], 4.0 * np.sum(qdd ** 2, axis=-1), rtol=1e-12)
    for k in range(3):                          # a batch is scored rollout by rollout
        one = task.evaluate(Rollout(t=context.times, q=q[k], qdd_cmd=qdd[k]))
        assert np.array_equal(one.costs, ev.costs[k])


def test_viapoints_in_the_workspace_are_reachable_away_from_the_path_and_deterministic(wam, context):
    chosen = viapoints_in_workspace(wam, context.times, context.q_initial)
    again = viapoints_in_workspace(wam, context.times, context.q_initial)
    assert all(np.array_equal(a, b) for a, b in zip(chosen, again))
    i = int(np.argmin(np.abs(context.times - context.times[-1] / 2)))
    assert chosen.times.tolist() == [context.times[i]]
    for q_star, p, q_ref in [(chosen.q_via, chosen.points[0], context.q_initial[i]),
                             (chosen.q_goal, chosen.goal, context.q_initial[-1])]:
        assert np.allclose(forward_kinematics(wam, q_star), p, atol=1e-12)          # reachable: FK of q_star
        assert np.all(q_star >= wam.q_lower + 0.05 - 1e-12) and np.all(q_star <= wam.q_upper - 0.05 + 1e-12)
        assert np.max(np.abs(q_star - q_ref)) <= 0.3 + 1e-12
        assert 0.05 <= np.linalg.norm(p - forward_kinematics(wam, q_ref)) <= 0.10
    # the learner's default when the settings give none: this via-point (to 0.1 mm), and as the goal the tool at
    # the DMP's joint goal g, where the motion ends whatever the weights (a goal elsewhere cannot be learned)
    task = make_task("viapoint", context)
    assert np.allclose(task.points, chosen.points, atol=1e-4)
    assert np.allclose(task.goal, forward_kinematics(wam, context.dmp.goal), atol=1e-4)
    assert np.linalg.norm(task.goal - forward_kinematics(wam, context.q_initial[-1])) < 0.01
    other = viapoints_in_workspace(wam, context.times, context.q_initial, seed=1)
    assert not np.array_equal(other.points, chosen.points)


def test_viapoints_in_the_workspace_keep_within_tight_joint_limits(wam, context):
    from dataclasses import replace

    q = context.q_initial
    tight = replace(wam, q_lower=q.min(axis=0) - 0.1, q_upper=q.max(axis=0) + 0.1)   # narrower than the 0.3 rad draws
    chosen = viapoints_in_workspace(tight, context.times, q)
    for q_star in (chosen.q_via, chosen.q_goal):
        assert np.all(q_star >= tight.q_lower + 0.05 - 1e-12) and np.all(q_star <= tight.q_upper - 0.05 + 1e-12)
    assert np.allclose(forward_kinematics(wam, chosen.q_via), chosen.points[0], atol=1e-12)



def test_viapoints_in_the_workspace_keep_inside_the_safety_gate(wam, context):
    """The gate keeps 5 % of each joint's range clear of its limits (more than the 0.05 rad ``margin`` on a range
    above 1 rad): a via-point whose configuration lies in that band could only be reached by motions the gate
    refuses.  Limits 0.2 rad below the motion and 2 rad above it put the gate's lower bound 0.09 rad below the
    motion, inside the 0.3 rad draws."""
    from dataclasses import replace

    from dmp_learning.runtime.safety import Limits

    q = context.q_initial
    lopsided = replace(wam, q_lower=q.min(axis=0) - 0.2, q_upper=q.max(axis=0) + 2.0)
    low, high = Limits.from_robot(lopsided).position_bounds
    assert np.all(low > lopsided.q_lower + 0.05) and np.all(low < q.min(axis=0))
    for seed in range(4):
        chosen = viapoints_in_workspace(lopsided, context.times, q, seed=seed)
        for q_star in (chosen.q_via, chosen.q_goal):
            assert np.all(q_star >= low - 1e-12) and np.all(q_star <= high + 1e-12), (seed, q_star - low)
        assert np.allclose(forward_kinematics(wam, chosen.q_via), chosen.points[0], atol=1e-12)

# --------------------------------------------------------------------------------------------------- track
def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return str(path)


def test_track_a_tool_path_from_csv_in_any_column_order(tmp_path, wam, context):
    t = context.times
    path = forward_kinematics(wam, context.q_initial) + [0.0, 0.0, 0.01]        # 1 cm above the initial motion
    f = write_csv(tmp_path / "tool.csv", ["z", "t", "x", "y"], np.column_stack([path[:, 2], t, path[:, :2]]))
    task = make_task("track", context, {"file": f})
    assert task.space == "tool"
    ev = task.evaluate(Rollout(t=t, q=context.q_initial, qdd_cmd=np.zeros_like(context.q_initial)))
    assert ev.errors["rms"] == pytest.approx(0.01, rel=1e-9) and ev.errors["max"] == pytest.approx(0.01, rel=1e-9)
    assert np.allclose(ev.terms["track"], 1e4 * 1e-4, rtol=1e-9) and np.all(ev.terms["accel"] == 0)
    # a path sampled more coarsely is interpolated linearly onto the grid (exact for a straight line in time)
    coarse = t[::7]
    line = np.column_stack([coarse, 0.5 + 0.01 * coarse, 0.02 * coarse, 0.6 - 0.005 * coarse])
    task = make_task("track", context, {"file": write_csv(tmp_path / "line.csv", ["t", "x", "y", "z"], line),
                                        "outside": "clamp", "weight": 2.0})
    want = np.column_stack([0.5 + 0.01 * t, 0.02 * t, 0.6 - 0.005 * t])
    inside = t <= coarse[-1]
    assert np.allclose(task.targets[inside], want[inside], atol=1e-12)
    assert np.all(task.targets[~inside] == line[-1, 1:])                         # clamped past the file's end
    q, qdd = batch_of(context)
    ev = task.evaluate(Rollout(t=t, q=q, qdd_cmd=qdd))
    e2 = np.sum((forward_kinematics(wam, q) - task.targets) ** 2, axis=-1)
    assert np.allclose(ev.terms["track"], 2.0 * e2, rtol=1e-12)
    assert np.allclose(ev.terms["accel"], 4.0 * np.sum(qdd ** 2, axis=-1), rtol=1e-12)
    assert np.allclose(ev.errors["rms"], np.sqrt(e2.mean(axis=-1)), rtol=1e-12)


def test_track_a_joint_path_from_csv_matched_by_name(tmp_path, wam, context):
    t = context.times
    names = context.joint_names
    target = context.q_initial + 0.02
    cols = [names[3], "t", names[0]]                                             # a subset, in any order
    f = write_csv(tmp_path / "joints.csv", cols, np.column_stack([target[:, 3], t, target[:, 0]]))
    task = make_task("track", context, {"file": f, "weight": 1.0, "accel_weight": 0.0})
    assert task.space == "joint" and task.joints.tolist() == [0, 3] and task.joint_names == [names[0], names[3]]
    ev = task.evaluate(Rollout(t=t, q=context.q_initial, qdd_cmd=context.q_initial))
    assert ev.errors.keys() == {"rms (rad)", "max (rad)"}
    assert ev.errors["rms (rad)"] == pytest.approx(0.02 * np.sqrt(2), rel=1e-9)
    assert np.allclose(ev.costs, 2 * 0.02 ** 2, rtol=1e-9)


def test_track_file_errors(tmp_path, context):
    t = context.times
    short = write_csv(tmp_path / "short.csv", ["t", "x", "y", "z"], np.column_stack([t[:50], np.zeros((50, 3))]))
    cases = [({"file": short}, f"covers t = 0 .. {t[49]:g} s but the motion needs 0 .. {t[-1]:g} s"),
             ({"file": write_csv(tmp_path / "a.csv", ["x", "y", "z"], np.zeros((3, 3)))}, "must have a column t"),
             ({"file": write_csv(tmp_path / "b.csv", ["t", "x", "elbow"], np.arange(9.0).reshape(3, 3))},
              "unknown column(s): x, elbow"),
             ({"file": str(tmp_path / "absent.csv")}, "cannot be read"),
             ({"file": short, "bag": "x"}, "exactly one of the settings file"),
             ({}, "exactly one of the settings file"),
             ({"file": short, "outside": "wrap"}, "outside must be one of 'error', 'clamp'")]
    (tmp_path / "c.csv").write_text("t,x,y,z\n0,1,2,3\n0.1,1,two,3\n")
    cases.append(({"file": str(tmp_path / "c.csv")}, "line 3 holds a value that is not a number"))
    (tmp_path / "d.csv").write_text("t,x,y,z\n0,1,2,3\n0,1,2,3\n")
    cases.append(({"file": str(tmp_path / "d.csv")}, "must be strictly increasing: sample 2 (t = 0 s) does not "
                                                    "follow sample 1 (t = 0 s)"))
    for params, words in cases:
        with pytest.raises(ValueError) as exc:
            make_task("track", context, params)
        text = one_line_error(exc)
        assert text.startswith("task 'track'") and words in text, params


def write_path_bag(path, t, names=None, q=None, points=None):
    from dmp_learning.bags import types
    from dmp_learning.bags.writer import BagWriter

    store = types.typestore()
    with BagWriter(path) as w:
        for i, ti in enumerate(t):
            stamp = int(round(1e9 * (100.0 + ti)))
            header = store.types["std_msgs/msg/Header"](stamp=types.time_msg(stamp), frame_id="base_link")
            if q is not None:
                msg = types.make(types.JOINT_STATE, header=header, name=list(names),
                                 position=np.ascontiguousarray(q[i]), velocity=np.zeros(len(names)),
                                 effort=np.zeros(0))
                w.write("/joint_states", types.JOINT_STATE, msg, stamp)
            if points is not None:
                pose = store.types["geometry_msgs/msg/Pose"](
                    position=store.types["geometry_msgs/msg/Point"](x=points[i, 0], y=points[i, 1], z=points[i, 2]),
                    orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
                msg = types.make("geometry_msgs/msg/PoseStamped", header=header, pose=pose)
                w.write("/target_pose", "geometry_msgs/msg/PoseStamped", msg, stamp)
    return str(path)


def test_track_a_path_from_a_bag(tmp_path, wam, context):
    t = context.times
    names = ["extra_gripper"] + context.joint_names[::-1]                       # other order, one joint more
    q = np.column_stack([np.zeros(t.size), (context.q_initial + 0.01)[:, ::-1]])
    points = forward_kinematics(wam, context.q_initial) + [0.0, 0.02, 0.0]
    bag = write_path_bag(tmp_path / "paths", t, names, q, points)
    joint = make_task("track", context, {"bag": bag})                            # /joint_states by default
    assert joint.space == "joint" and joint.joints.tolist() == list(range(7))
    ev = joint.evaluate(Rollout(t=t, q=context.q_initial, qdd_cmd=np.zeros_like(context.q_initial)))
    assert ev.errors["max (rad)"] == pytest.approx(0.01 * np.sqrt(7), rel=1e-6)
    tool = make_task("track", context, {"bag": bag, "topic": "/target_pose"})
    assert tool.space == "tool" and "topic /target_pose" in tool.describe()
    ev = tool.evaluate(Rollout(t=t, q=context.q_initial, qdd_cmd=np.zeros_like(context.q_initial)))
    assert ev.errors["rms"] == pytest.approx(0.02, rel=1e-6)
    with pytest.raises(ValueError) as exc:
        make_task("track", context, {"bag": bag, "topic": "/nothing"})
    assert "topic '/nothing' is not in bag" in one_line_error(exc)


def test_default_points_calibrate_the_acceleration_weight_to_its_share(wam, context):
    """Chosen points come with an accel_weight that makes the acceleration term 30 % of the initial motion's
    cost (checked here with the task built from those settings); a user's accel_weight is kept."""
    from dmp_learning.tasks.viapoint import default_points

    settings = default_points(context)
    task = make_task("viapoint", context)
    assert task_settings_equal(task, settings)
    _, _, ydd = context.dmp.rollout(from_rest=True)
    ev = task.evaluate(Rollout(t=context.times, q=context.q_initial, qdd_cmd=ydd))
    share = ev.terms["accel"].sum() / ev.costs.sum()
    assert share == pytest.approx(0.3, abs=0.002)            # the weight is rounded to 3 digits
    mine = make_task("viapoint", context, {"accel_weight": 7.0})
    got = mine.evaluate(Rollout(t=context.times, q=context.q_initial, qdd_cmd=ydd))
    np.testing.assert_allclose(got.terms["accel"], 7.0 * np.sum(ydd**2, axis=-1), rtol=1e-12)


def task_settings_equal(task, settings):
    return (np.allclose(task.points, settings["points"]) and np.allclose(task.goal, settings["goal"])
            and np.allclose(task.via_times, settings["times"]))


def test_joint_weights_of_the_wrong_length_stop_the_task_at_start(wam, context):
    """A bad joint_weights is a one-line error when the task is built, naming the joints in their order, rather
    than a failure of every rollout."""
    for spec in ("viapoint",):
        with pytest.raises(ValueError) as exc:
            make_task(spec, context, {"joint_weights": [1.0, 2.0, 3.0]})
        text = str(exc.value)
        assert "\n" not in text and "joint_weights must hold one weight per joint (7" in text
        assert ", ".join(wam.joint_names) in text
