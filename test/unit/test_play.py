"""Playing a model: plans to a new start, goal and duration, their gate, and ``dmp-learning play --dry-run``."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dmp_learning.core.dmp import Dmp, integrate, minimum_jerk
from dmp_learning.runtime import play, safety
from dmp_learning.tools import cli
from dmp_learning.tools.experiments import generalisation

NAMES = ("a", "b", "c")


def reach(n_exc=0, theta_e=0.0):
    """A 1 s reach of three joints from zero, 10 kernels; with ``n_exc`` a second layer set to ``theta_e``."""
    t = np.linspace(0.0, 1.0, 101)
    y, yd, ydd = minimum_jerk(np.zeros(3), np.array([0.4, -0.3, 0.2]), t)
    dmp = Dmp.fit(t, y, 10, yd=yd, ydd=ydd, joint_names=list(NAMES), n_exc=n_exc)
    if n_exc:
        dmp = replace(dmp, theta_e=np.full((3, n_exc), float(theta_e)))
    return dmp


def limits(v=2.0, a=20.0, q=np.pi):
    n = len(NAMES)
    return safety.Limits(NAMES, np.full(n, -q), np.full(n, q), np.full(n, v), np.full(n, a))


def test_joint_values_by_name_by_position_and_errors():
    assert play.joint_values("b=0.5, a=-1", NAMES) == {"b": 0.5, "a": -1.0}
    assert play.joint_values("1,2,3", NAMES) == {"a": 1.0, "b": 2.0, "c": 3.0}
    with pytest.raises(play.PlanError, match="unknown joint 'z'.*a, b, c"):
        play.joint_values("z=1", NAMES)
    with pytest.raises(play.PlanError, match="expected 3 values"):
        play.joint_values("1,2", NAMES)
    with pytest.raises(play.PlanError, match="--start b: expected a number"):
        play.joint_values("b=x", NAMES, "--start")
    np.testing.assert_array_equal(play.with_values([0.0, 0.0, 0.0], {"c": 2.0}, NAMES), [0.0, 0.0, 2.0])


def test_plan_keeps_both_layers_and_reaches_the_new_goal():
    """The plan integrates Eq. 1 with the model's own forcing term (both layers) to the new goal."""
    dmp = reach(n_exc=4, theta_e=30.0)
    goal = np.array([0.1, 0.2, -0.3])
    wide = limits(v=20.0, a=500.0)                      # a goal change jumps the acceleration at t = 0
    p = play.plan(dmp, wide, goal=goal)
    f = dmp.forcing()                                   # Theta g(x) + Theta_e g_e(x), independent of the plan
    y, yd, _ = integrate(f, dmp.y0, goal, dmp.tau, dmp.dt, yd0=np.zeros(3))
    np.testing.assert_allclose(p.q, y, atol=1e-9)
    no_layer = play.plan(replace(dmp, theta_e=np.zeros((3, 4))), wide, goal=goal)
    assert np.max(np.abs(no_layer.q - p.q)) > 1e-3      # the second layer is executed, not dropped
    np.testing.assert_allclose(no_layer.q[-1], goal, atol=2e-3)
    np.testing.assert_array_equal(p.qd[0], 0.0)         # from rest


def test_tau_replays_the_same_curve_slower():
    dmp = reach()
    slow = play.plan(dmp, limits(), tau=2.0)
    fast = play.plan(dmp, limits())
    assert slow.t.size == 2 * (fast.t.size - 1) + 1
    # the same curve in t / tau, to the grid's discretisation of the forcing term (samples dt apart on both)
    np.testing.assert_allclose(slow.q[::2], fast.q, atol=5e-5)
    np.testing.assert_allclose(slow.qd[::2], fast.qd / 2, atol=5e-4)
    np.testing.assert_allclose(slow.qdd[::2], fast.qdd / 4, atol=5e-3)
    assert np.max(np.abs(fast.qd)) > 0.5


def test_a_plan_too_fast_says_by_how_much_and_that_duration_passes():
    dmp = reach()
    lim = limits(v=0.5, a=50.0)
    with pytest.raises(play.PlanError, match=r"too fast \(velocity of a\).*at least ([0-9.]+) s") as err:
        play.plan(dmp, lim)
    k_tau = float(err.value.args[0].rsplit("at least ", 1)[1].split(" s")[0])
    assert k_tau > dmp.tau
    play.plan(dmp, lim, tau=k_tau * 1.01)               # passes just above the factor the message gives
    with pytest.raises(play.PlanError, match="velocity"):
        play.plan(dmp, lim, tau=k_tau * 0.97)


def test_bad_requests_fail_with_one_line(tmp_path):
    dmp = reach()
    with pytest.raises(play.PlanError, match="--tau: expected a positive duration"):
        play.plan(dmp, limits(), tau=-1.0)
    with pytest.raises(play.PlanError, match="position of b"):
        play.plan(dmp, limits(q=1.0), goal=np.array([0.0, 0.95, 0.0]))


@pytest.fixture(scope="module")
def wam_model(tmp_path_factory):
    from rosproc import taught_model
    return taught_model(tmp_path_factory.mktemp("play") / "short.yaml")


def test_cli_dry_run_writes_a_plan_bag_that_ends_at_the_goal(wam_model, tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "plan_out"
    assert cli.main(["play", str(wam_model), "--dry-run", "--goal", "wam_j1=0.3", "--tau", "5",
                     "--out", str(out)]) == 0
    assert "passed the safety gate" in capsys.readouterr().out
    assert (out / "plan.png").stat().st_size > 0
    with AnyReader([out / "plan"]) as bag:               # read with plain rosbags, as a user would
        msgs = {c.topic: [bag.deserialize(raw, c.msgtype) for c, _, raw in bag.messages([c])]
                for c in bag.connections}
    (traj,), states = msgs["/plan"], msgs["/plan/joint_states"]
    assert len(states) == len(traj.points)
    assert list(traj.joint_names) == [f"wam_j{i}" for i in range(1, 8)]
    last = traj.points[-1]
    assert last.time_from_start.sec + last.time_from_start.nanosec * 1e-9 == pytest.approx(5.0, abs=1e-6)
    assert last.positions[0] == pytest.approx(0.3, abs=2e-3)
    model = Dmp.load(wam_model)
    np.testing.assert_allclose(traj.points[0].positions, model.y0, atol=1e-12)


@pytest.mark.parametrize("args, message", [
    (["--goal", "wam_j9=0.3"], "--goal: unknown joint 'wam_j9'"),
    (["--goal", "wam_j2=5"], "--goal: wam_j2 = 5 rad is outside the gate's limits"),
    (["--tau", "-2"], "--tau: expected a positive duration"),
    (["--tau", "0.2"], "too fast"),
    (["--robot", "panda"], "the model was made for another robot"),
    (["--goal-xyz", "3,0,0"], "--goal-xyz: no joint goal reaches"),
])
def test_cli_refuses_bad_input_in_one_line_and_writes_nothing(wam_model, tmp_path, capsys, args, message):
    out = tmp_path / "nothing"
    assert cli.main(["play", str(wam_model), "--dry-run", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not out.exists()


def test_goal_xyz_places_the_tool(wam_model):
    from dmp_learning.robot.model import frame_position
    from dmp_learning.tools.play import Request, load_model, make_plan

    dmp, arm = load_model(wam_model)
    target = frame_position(arm, dmp.goal[None], arm.ee_frame)[0] + [0.03, -0.02, 0.01]
    p = make_plan(dmp, arm, Request(goal_xyz=",".join(map(str, target))))
    np.testing.assert_allclose(frame_position(arm, p.goal[None], arm.ee_frame)[0], target, atol=1e-6)


def test_overshoot_and_the_scaled_formulation():
    q = np.array([[0.0, 0.0], [1.2, -0.1], [1.0, 0.5]])
    assert generalisation.overshoot(np.zeros(2), np.array([1.0, 0.5]), q) == pytest.approx(0.2)
    dmp = reach()
    # at g = y0 the classic formulation's forcing term vanishes: the arm stays at its start
    m = generalisation.scaled_formulation(dmp, dmp.y0)
    q, _, _ = m.rollout(from_rest=True)
    np.testing.assert_allclose(q, 0.0, atol=1e-12)
    # at the demonstrated goal both formulations are the model itself
    np.testing.assert_array_equal(generalisation.scaled_formulation(dmp, dmp.goal).theta, dmp.theta)
    rows = generalisation.measure("reach", dmp, limits())
    assert [r.formulation for r in rows] == ["unscaled", "scaled"]
    assert rows[0].n_plans == len(generalisation.sweep_goals(dmp))
    assert rows[1].at_start == 0.0 and rows[0].at_start > 0.05
    # a goal change moves the unscaled model by a critically damped step response: never beyond the change
    assert rows[0].amplification <= 1.0 + 1e-9
