"""The simulator as the controller's twin: the same scenarios against the real joint_trajectory_controller on
mock hardware (``jtc``) and against ``sim`` in realtime mode (``sim``), expecting the same outcomes.

Each scenario is what a client sees over control_msgs/action/FollowJointTrajectory, the trajectory topic,
/joint_states and the controller_manager's services: a goal accepted and executed; a last point that moves rejected;
a cancel (CANCELED, empty result, the arm holds); an abort by the goal's path tolerance, and none when an illegal
acceleration tolerance makes the goal's tolerances void; the controller deactivated mid-goal (its goal left
unanswered: this release's controller cannot cancel it) and inactive (goals rejected); a new goal while one runs
(the old one CANCELED, empty result); another client's goal running (seen by every client on the action's status
topic, then its end); a topic message during a goal (the trajectory replaced, the goal kept) and an empty one
(ignored); the joint states stopped with their broadcaster.  One arm of each kind serves the module (in a DDS domain
of its own); every scenario leaves it active and at rest.  Speed scaling, which the real controller of this release
lacks, is checked on the simulator alone (test_ros_learning.py).
"""
import numpy as np
import pytest

from rosproc import client_node, pick_domain_id, ros_env, wait_for

SUCCEEDED, CANCELED, ABORTED = 4, 5, 6


@pytest.fixture(scope="module", params=["jtc", "sim"])
def twin(request, ros2_control, tmp_path_factory):
    from ros2control import MockArm, SimArm

    cwd = tmp_path_factory.mktemp(request.param)
    env = ros_env(cwd, pick_domain_id())
    arm = (MockArm if request.param == "jtc" else SimArm)(env, cwd)
    yield arm
    assert arm.running(), arm.log()[-3000:]
    arm.stop()


class Client:
    """A FollowJointTrajectory client and /joint_states listener of the test process."""

    def __init__(self, arm, node, spin):
        from control_msgs.action import FollowJointTrajectory
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        self.arm, self.node, self.spin, self.type = arm, node, spin, FollowJointTrajectory
        self.states = []
        node.create_subscription(JointState, "/joint_states", lambda m: self.states.append(
            (dict(zip(m.name, m.position)), dict(zip(m.name, m.velocity)),
             m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)), 100)
        self.action = ActionClient(node, FollowJointTrajectory, f"/{arm.controller}/follow_joint_trajectory")
        self.topic = node.create_publisher(JointTrajectory, f"/{arm.controller}/joint_trajectory", 10)
        assert wait_for(lambda: self.states and self.action.server_is_ready(), 60, spin), arm.log()[-2000:]
        assert wait_for(lambda: self.topic.get_subscription_count() > 0, 30, spin)

    def spin_for(self, seconds):
        """Handle callbacks for ``seconds`` s (``spin`` handles one)."""
        wait_for(lambda: False, seconds, self.spin, step=0.01)

    @property
    def q(self):
        return np.array([self.states[-1][0][j] for j in self.arm.joints])

    def settle(self):
        """Wait until the arm stands still (two states 0.3 s apart alike)."""
        def still():
            before = self.q
            self.spin_for(0.3)
            return np.max(np.abs(self.q - before)) < 1e-4
        assert wait_for(still, 30, self.spin)

    def trajectory(self, moves, duration, end_velocity=0.0, points=20):
        """A smooth move by ``moves`` (rad per joint) from where the arm is, over ``duration`` s."""
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        from dmp_learning.core.dmp import minimum_jerk
        from dmp_learning.nodes.common import duration_msg

        t = np.linspace(0.0, duration, points + 1)[1:]
        q, qd, qdd = minimum_jerk(self.q, self.q + np.asarray(moves), np.concatenate([[0.0], t]))
        qd[-1] = end_velocity
        msg = JointTrajectory(joint_names=self.arm.joints)
        msg.points = [JointTrajectoryPoint(positions=q[i + 1].tolist(), velocities=qd[i + 1].tolist(),
                                           accelerations=qdd[i + 1].tolist(), time_from_start=duration_msg(ti))
                      for i, ti in enumerate(t)]
        return msg

    def send(self, traj, **goal_fields):
        """Send a goal; its handle once answered (``.accepted`` says whether)."""
        goal = self.type.Goal(trajectory=traj, **goal_fields)
        future = self.action.send_goal_async(goal)
        assert wait_for(future.done, 15, self.spin)
        return future.result()

    def result(self, handle, timeout=30):
        """``(status, error_code, error_string)`` of an accepted goal."""
        future = handle.get_result_async()
        assert wait_for(future.done, timeout, self.spin), self.arm.log()[-2000:]
        res = future.result()
        return res.status, res.result.error_code, res.result.error_string


@pytest.fixture
def client(twin):
    with client_node(twin.env, "twin_client") as (node, spin):
        c = Client(twin, node, spin)
        c.settle()
        yield c
        if twin.states().get(twin.controller) != "active":
            twin.switch(activate=[twin.controller])
        if twin.states().get("joint_state_broadcaster") != "active":
            twin.switch(activate=["joint_state_broadcaster"])


def test_a_goal_is_accepted_and_executed(client):
    start, heard = client.q, len(client.states)
    target = start + 0.05
    status, code, text = client.result(client.send(client.trajectory([0.05] * 7, 1.0)))
    assert (status, code) == (SUCCEEDED, 0), text
    client.settle()
    assert np.max(np.abs(client.q - target)) < 1e-3
    # along the trajectory on its times, not in a jump at its end nor faster: by the states' own stamps, the arm
    # took most of the 0.62 s a minimum-jerk move of 1 s takes from 5 % to 95 % of the way (a jump: about 0.14 s)
    way = [(np.min((np.array([p[j] for j in client.arm.joints]) - start) / 0.05), stamp)
           for p, _, stamp in client.states[heard:]]
    left = next(stamp for f, stamp in way if f > 0.05)
    arrived = next(stamp for f, stamp in way if f > 0.95)
    assert arrived - left > 0.4, (left, arrived)


def test_a_last_point_that_moves_is_rejected(client):
    assert not client.send(client.trajectory([0.05] * 7, 1.0, end_velocity=0.01)).accepted


def test_a_canceled_goal_ends_canceled_with_an_empty_result_and_the_arm_holds(client):
    handle = client.send(client.trajectory([0.3] * 7, 3.0))
    start = client.q
    assert handle.accepted and wait_for(lambda: np.max(np.abs(client.q - start)) > 0.02, 10, client.spin)
    cancel = handle.cancel_goal_async()
    assert wait_for(cancel.done, 10, client.spin)
    status, code, text = client.result(handle)
    assert (status, code, text) == (CANCELED, 0, "")
    client.settle()
    held = client.q
    client.spin_for(0.5)
    assert np.max(np.abs(client.q - held)) < 1e-3 and np.max(np.abs(held - start)) < 0.25   # stopped on the way


def test_the_goals_path_tolerance_aborts_it(client):
    from control_msgs.msg import JointTolerance

    tight = [JointTolerance(name=j, position=1e-7) for j in client.arm.joints]
    status, code, _ = client.result(client.send(client.trajectory([0.1] * 7, 1.0), path_tolerance=tight))
    assert (status, code) == (ABORTED, -4)                                    # PATH_TOLERANCE_VIOLATED


def test_an_illegal_acceleration_tolerance_makes_the_goal_run_with_the_controllers_tolerances(client):
    """A goal's tolerance entry with an illegal value (negative, not -1) in any field, acceleration too, makes the
    controller drop all of the goal's tolerances: the tight position tolerance beside it is not applied (the
    controller's own path tolerance, unset here, is)."""
    from control_msgs.msg import JointTolerance

    tight = [JointTolerance(name=j, position=1e-7, acceleration=-2.0) for j in client.arm.joints]
    status, code, text = client.result(client.send(client.trajectory([0.1] * 7, 1.0), path_tolerance=tight))
    assert (status, code) == (SUCCEEDED, 0), text


def test_deactivating_the_controller_leaves_its_goal_unanswered_and_it_rejects_goals_until_active(client):
    """The controller means to cancel the goal on deactivation; in this release its goal handle refuses that
    transition (it logs so at 20 Hz), so the goal is never answered until the next accepted goal drops it, and
    then only CANCELED with an empty result.  A client must not wait for that answer (the generator asks
    list_controllers)."""
    arm = client.arm
    handle = client.send(client.trajectory([0.3] * 7, 3.0))
    start = client.q
    assert handle.accepted and wait_for(lambda: np.max(np.abs(client.q - start)) > 0.02, 10, client.spin)
    arm.switch(deactivate=[arm.controller])
    pending = handle.get_result_async()
    assert not wait_for(pending.done, 4.0, client.spin)              # past the goal's end: no answer
    client.settle()
    assert np.max(np.abs(client.q - start)) < 0.25                   # it stopped on the way and holds
    assert arm.states()[arm.controller] == "inactive"
    assert not client.send(client.trajectory([0.05] * 7, 1.0)).accepted
    arm.switch(activate=[arm.controller])
    after = client.send(client.trajectory([-0.05] * 7, 0.5))
    assert after.accepted
    assert wait_for(pending.done, 10, client.spin)
    assert (pending.result().status, pending.result().result.error_code) == (CANCELED, 0)
    assert client.result(after)[:2] == (SUCCEEDED, 0)


def test_a_new_goal_cancels_the_running_one_with_an_empty_result(client):
    """The controller means INVALID_GOAL, "Current goal cancelled due to new incoming action.", but drops the
    old goal's handle first: its client gets CANCELED with an empty result (code 0), like a cancel of its own."""
    first = client.send(client.trajectory([0.3] * 7, 3.0))
    client.spin_for(0.3)
    second = client.send(client.trajectory([0.05] * 7, 1.0))
    assert first.accepted and second.accepted
    assert client.result(first) == (CANCELED, 0, "")
    assert client.result(second)[:2] == (SUCCEEDED, 0)


def test_another_clients_running_goal_is_seen_by_every_client_on_the_action_status(client):
    """What a worker relies on to leave another client's goal alone: a second node, which sent nothing, hears the
    goal on ``<controller>/follow_joint_trajectory/_action/status`` as EXECUTING under the sender's goal id, and
    then its end (CANCELED) when the sender cancels it."""
    from action_msgs.msg import GoalStatusArray
    from rclpy.qos import qos_profile_action_status_default

    executing = 2
    with client_node(client.arm.env, "observer") as (node, spin):
        heard = []
        status = node.create_subscription(
            GoalStatusArray, f"/{client.arm.controller}/follow_joint_trajectory/_action/status",
            lambda m: heard.append({bytes(s.goal_info.goal_id.uuid): s.status for s in m.status_list}),
            qos_profile_action_status_default)
        both = lambda dt: (client.spin(dt / 2), spin(dt / 2))
        # transient local, as every action client subscribes: a late match still gets the latest status; but a match
        # after the goal's end (discovery on a loaded machine) would hear only that end, so the goal waits for it
        assert wait_for(lambda: status.get_publisher_count() > 0, 30, spin)
        handle = client.send(client.trajectory([0.3] * 7, 3.0))
        assert handle.accepted
        goal_id = bytes(handle.goal_id.uuid)
        assert wait_for(lambda: heard and heard[-1].get(goal_id) == executing, 10, both), \
            (len(heard), [h.get(goal_id) for h in heard[-3:]])
        cancel = handle.cancel_goal_async()
        assert wait_for(cancel.done, 10, both)
        assert wait_for(lambda: heard[-1].get(goal_id) == CANCELED, 10, both), heard[-3:]
    assert client.result(handle)[0] == CANCELED


def test_a_topic_message_during_a_goal_replaces_the_trajectory_and_keeps_the_goal(client):
    from trajectory_msgs.msg import JointTrajectory

    handle = client.send(client.trajectory([0.3] * 7, 3.0))
    client.spin_for(0.3)
    client.topic.publish(JointTrajectory(joint_names=client.arm.joints))      # empty: ignored
    client.spin_for(0.2)
    replacement = client.trajectory([-0.05] * 7, 1.0)
    target = np.array(replacement.points[-1].positions)
    client.topic.publish(replacement)
    status, code, _ = client.result(handle)
    assert (status, code) == (SUCCEEDED, 0)                                     # the goal ended with the new one
    client.settle()
    assert np.max(np.abs(client.q - target)) < 1e-3


def test_the_joint_states_stop_with_their_broadcaster(client):
    arm = client.arm
    arm.switch(deactivate=["joint_state_broadcaster"])
    client.spin_for(1.0)                                                  # what was under way arrives
    heard = len(client.states)
    client.spin_for(1.5)
    assert len(client.states) == heard, arm.log()[-1500:]
    arm.switch(activate=["joint_state_broadcaster"])
    assert wait_for(lambda: len(client.states) > heard + 10, 10, client.spin)
