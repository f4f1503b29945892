"""The nodes run on the node's clock: under ``use_sim_time`` they follow ``/clock``, not the wall clock."""
from rosproc import Proc, client_node, pick_domain_id, ros_env, wait_for


def test_sim_in_realtime_mode_follows_the_simulated_clock(tmp_path):
    """The arm is simulated against its node's clock: with use_sim_time it advances as /clock does, and its
    joint states carry /clock's stamps (a node timing itself with the wall clock would stamp ~1.8e9 s)."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    env = ros_env(tmp_path, pick_domain_id())
    arm = Proc("arm", ["sim", "--ros-args", "-p", "mode:=realtime", "-p", "use_sim_time:=true",
                       "-p", "publish_rate:=100.0"], env, tmp_path)
    stamps, sent = [], []
    try:
        with client_node(env, "clock") as (node, spin):
            node.create_subscription(JointState, "/joint_states",
                                     lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), 50)
            pub = node.create_publisher(Clock, "/clock", 10)

            def tick():
                msg = Clock()
                t = 1000.0 + 0.01 * len(sent)                   # 10 ms of simulated time per tick
                msg.clock.sec, msg.clock.nanosec = int(t), int(round((t % 1) * 1e9))
                pub.publish(msg)
                sent.append(t)

            node.create_timer(0.01, tick)
            assert wait_for(lambda: len(stamps) >= 20, 60, spin), arm.log()
    finally:
        assert arm.stop() == 0
    assert all(1000.0 <= s <= sent[-1] + 1e-6 for s in stamps), (stamps[:5], sent[-1])
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]          # it advanced with /clock
