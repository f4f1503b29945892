"""Recording over real DDS: sim (teach and batch modes) and recorder as separate processes."""
import os
import signal
import subprocess
import sys

import numpy as np

from rosproc import BIN, Proc, client_node, wait_for


def test_teach_and_record_then_fit(tmp_path, env):
    bag = tmp_path / "demo_bag"
    recorder = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "start_mode:=motion",
                                 "-p", "still_time:=0.5", "-p", "rate:=250.0"], env, tmp_path)
    sim = Proc("sim", ["sim", "--ros-args", "-p", "mode:=teach", "-p", "teach_duration:=4.0",
                       "-p", "publish_rate:=250.0", "-p", "teach_tail:=1.5"], env, tmp_path)
    try:
        # the recorder stops by itself once the arm has been still for still_time
        assert recorder.wait(timeout=40) == 0, recorder.log()
        assert sim.wait(timeout=20) == 0, sim.log()
    finally:
        codes = recorder.stop(), sim.stop()
    assert codes == (0, 0)
    assert "motion detected" in recorder.log()

    from rosbags.highlevel import AnyReader

    from dmp_learning.bags.types import typestore
    with AnyReader([bag], default_typestore=typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/recording_info"] == 1
    n = counts["/joint_states"]
    # motion detection starts after the teacher's slow ramp-up and stops still_time after the ramp-down:
    # most of the 4 s loop at 250 Hz
    assert 600 <= n <= 1250, counts
    from dmp_learning.bags.reader import Bag, joint_states
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration
    t_rec, _, q_rec, _, _ = joint_states(Bag(bag))
    # Every recorded state is a sample of the taught loop (the sim plays circle_demonstration at 250 Hz with
    # teach_seed 0), in the order the loop was played: the index of each recorded sample in the demonstration
    # never goes back while the stamps go forward.  The sim picks its sample by wall time, so under load it
    # may repeat or skip one; loss at the recorder itself is counted with sequence numbers by test_soak.py.
    _, q_demo = circle_demonstration(load_robot("wam7"), duration=4.0, rate=250.0, seed=0)
    index = {row.tobytes(): i for i, row in enumerate(q_demo)}
    played = np.array([index.get(row.tobytes(), -1) for row in np.ascontiguousarray(q_rec)])
    assert np.all(played >= 0), f"{np.count_nonzero(played < 0)} recorded states are not samples of the loop"
    assert np.all(np.diff(t_rec) > 0) and np.all(np.diff(played) >= 0)
    # the loop is samples 250-1250 (1 s holds before and after): recording starts during its slow ramp-up and
    # holds the motion up to its end
    assert 250 <= played[0] < 750 and 1200 <= played[-1] <= 1500, (played[0], played[-1])

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(bag.glob("*.mcap")), "rb") as fh:
        msgs = [m for _, c, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
                if c.topic == "/joint_states"]
    assert len(msgs) == n and len(msgs[0].position) == 7 and msgs[0].name[0] == "wam_j1"

    model = tmp_path / "demo.yaml"
    fit = subprocess.run([str(BIN / "dmp-learning"), "fit", str(bag), "--n-basis", "20", "--coordination", "4",
                          "-o", str(model)], capture_output=True, text=True, timeout=120, env=env)
    assert fit.returncode == 0, fit.stderr
    assert "reproduction RMS error per joint" in fit.stdout
    from dmp_learning.core.dmp import Dmp
    dmp = Dmp.load(model)
    assert dmp.joint_names == [f"wam_j{i}" for i in range(1, 8)] and dmp.metadata["robot"] == "wam7"
    assert np.array(dmp.metadata["k_co"]).shape == (7, 4)
    errors = [float(line.split(":")[1].split()[0]) for line in fit.stdout.splitlines() if "wam_j" in line]
    # Bound: the taught loop moves J1, J2, J4 by ~0.3 rad; 20 kernels over ~3.5 s and the 0.5 s smoothing of
    # 2e-4 rad sensor noise reproduce it to a few milliradians (about 2 mm at the wrist).
    assert len(errors) == 7 and max(errors) < 5e-3, fit.stdout


def test_recorder_services_and_bad_messages(tmp_path, env):
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    bag = tmp_path / "svc_bag"
    recorder = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "topic:=/arm/states",
                                 "-p", "joints:=[a, b]"], env, tmp_path)
    try:
        with client_node(env, "tester") as (node, spin):
            pub = node.create_publisher(JointState, "/arm/states", 100)
            start = node.create_client(Trigger, "/recorder/start")
            stop = node.create_client(Trigger, "/recorder/stop")
            assert wait_for(lambda: pub.get_subscription_count() > 0 and start.service_is_ready(), 20, spin)

            def send(i, names=("b", "a", "extra"), pos=None, stamp_ns=None):
                m = JointState()
                ns = (i + 1) * 10_000_000 if stamp_ns is None else stamp_ns
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                m.name = list(names)
                m.position = [0.1 * i, -0.1 * i, 5.0] if pos is None else pos
                pub.publish(m)

            # A topic message and a service request travel on different DDS readers, so the recorder may take
            # a request before a message sent earlier (2 runs in 12 under load recorded message 0 after the
            # start).  So each request waits for evidence that the messages before it were handled: a
            # rejection the recorder logs, sent last on the same (reliable, ordered) publisher.
            def logged(*reasons):
                return lambda: all(r in recorder.log() for r in reasons)

            send(0)                                             # before start: not recorded
            send(0, pos=[0.0, 0.0])                             # 3 names, 2 positions: rejected, even before start
            assert wait_for(logged("mismatched arrays"), 15, spin), recorder.log()
            fut = start.call_async(Trigger.Request())
            assert wait_for(fut.done, 10, spin) and fut.result().success
            for i in range(1, 11):
                send(i)
            send(11, pos=[float("nan"), 0.0, 0.0])              # NaN: rejected
            send(12, names=("a",), pos=[0.0])                   # missing joint b: rejected
            for i in range(14, 20):
                send(i)
            send(13, stamp_ns=5 * 10_000_000)                   # out of order: rejected, and sent last
            assert wait_for(logged("NaN or infinite values: b", "missing joints: b", "non-monotonic stamp"), 15,
                            spin), recorder.log()
            fut = stop.call_async(Trigger.Request())
            # The recorder exits as soon as it has answered, and its answer can die with it (1 run in 12 under
            # load: "stop requested" logged, no response): the stop is judged by the exit and the log, and the
            # response by its content when it arrives.
            assert wait_for(lambda: fut.done() or not recorder.running(), 15, spin), recorder.log()
            spin(0.2)
            assert not fut.done() or fut.result().success
            assert recorder.wait(timeout=15) == 0, recorder.log()
            assert "stop requested: 16 samples recorded" in recorder.log()
    finally:
        code = recorder.stop()
    assert code == 0
    log = recorder.log()
    for reason in ("NaN or infinite values: b", "missing joints: b", "non-monotonic stamp"):
        assert reason in log, log
    from dmp_learning.bags.reader import Bag, joint_states
    t, names, q, _, _ = joint_states(Bag(bag), "/arm/states", ["a", "b"])
    assert names == ["a", "b"] and len(q) == 16
    assert np.allclose(q[:, 0], -0.1 * np.r_[1:11, 14:20]) and np.allclose(q[:, 1], 0.1 * np.r_[1:11, 14:20])


SENSOR_DATA_PUBLISHER = """
import time
import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("sensor_driver")
pub = node.create_publisher(JointState, "/driver/joint_states", qos_profile_sensor_data)
i = 0
while True:                        # a driver streams until it is stopped; position j1 = sequence number / 1000
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(1_000_000_000 + i * 10_000_000, 1_000_000_000)
    m.name = ["extra", "j1", "j2"]
    m.position = [9.0, i * 1e-3, -i * 1e-3]
    pub.publish(m)
    i += 1
    time.sleep(0.01)
"""


def test_recorder_hears_a_best_effort_publisher(tmp_path, env):
    """A driver in another process streams joint states with qos_profile_sensor_data (best-effort).
    The recorder starts on the first one it hears (what came before DDS matched is gone: best-effort keeps
    no history) and stops on the first whose stamp is ``duration`` after it, the 300th if none is lost.
    Best-effort may drop a sample when the machine is loaded, so the check is on what arrived: every
    recorded sample in sequence and none twice, each stamp the one its sequence number was sent with, and
    the recording ending on the first sample past the duration."""
    n = 300
    bag = tmp_path / "sensor_bag"
    recorder = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "start_mode:=immediate",
                                 "-p", "topic:=/driver/joint_states", "-p", "joints:=[j1, j2]",
                                 "-p", f"duration:={(n - 1) * 0.01 - 0.005}"], env, tmp_path)
    log = open(tmp_path / "driver.log", "w")
    driver = subprocess.Popen([sys.executable, "-c", SENSOR_DATA_PUBLISHER], env=env, stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True)
    try:
        code = recorder.wait(timeout=60)
    finally:
        driver.send_signal(signal.SIGINT)
        try:
            driver.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(driver.pid, signal.SIGKILL)
            driver.wait()
        log.close()
        recorder.stop()
    rec_log = recorder.log()
    assert code == 0, rec_log
    assert "matched publisher /sensor_driver on /driver/joint_states (best_effort)" in rec_log, rec_log
    from dmp_learning.bags.reader import Bag, joint_states
    stamps, names, q, _, _ = joint_states(Bag(bag), "/driver/joint_states", ["j1", "j2"], absolute=True)
    assert names == ["j1", "j2"] and 2 <= len(q) <= n, len(q)
    seq = np.rint(q[:, 0] * 1e3).astype(int)
    assert np.all(np.diff(seq) > 0), seq                                       # none reordered, none twice
    assert np.array_equal(np.asarray(stamps) - stamps[0], (seq - seq[0]) * 10_000_000)
    # the driver stamps sample i at i * 10 ms: the recording holds samples up to n - 1 after its first, and
    # stops on the first one that reaches it
    assert seq[-1] - seq[0] >= n - 1 and seq[-2] - seq[0] < n - 1, (seq[0], seq[-2:])
    assert np.allclose(q[:, 1], -q[:, 0])


def test_recorder_sigterm_closes_the_bag(tmp_path, env):
    """SIGTERM mid-recording closes the bag with everything the recorder took before it.  The test publishes
    150 joint states (reliable), then one the gate rejects (NaN) on the same publisher: once the recorder has
    logged that rejection it has handled all 150, whatever the machine's load, and the bag must hold them."""
    from sensor_msgs.msg import JointState

    n = 150
    bag = tmp_path / "term_bag"
    recorder = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "start_mode:=immediate"],
                    env, tmp_path)
    try:
        with client_node(env, "driver") as (node, spin):
            pub = node.create_publisher(JointState, "/joint_states", n + 10)
            assert wait_for(lambda: pub.get_subscription_count() > 0, 20, spin), recorder.log()

            def send(i, value):
                m = JointState()
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(1_000_000_000 + i * 5_000_000, 1_000_000_000)
                m.name, m.position = ["j1", "j2"], [value, -value]
                pub.publish(m)

            for i in range(n):
                send(i, 1e-3 * i)
            send(n, float("nan"))
            assert wait_for(lambda: "NaN or infinite values" in recorder.log(), 30, spin), recorder.log()
        code = recorder.stop(sig=signal.SIGTERM)
    finally:
        recorder.stop()
    assert code == 0, recorder.log()
    assert (bag / "metadata.yaml").exists()
    from dmp_learning.bags.reader import Bag, joint_states
    b = Bag(bag)
    assert not b.warnings and b.counts["/joint_states"] == n, (b.warnings, b.counts)
    _, _, q, _, _ = joint_states(b, "/joint_states", ["j1", "j2"])
    assert np.allclose(q[:, 0], 1e-3 * np.arange(n)) and np.allclose(q[:, 1], -q[:, 0])


def test_existing_bag_path_is_an_error_and_untouched(tmp_path, env):
    bag = tmp_path / "exists"
    bag.mkdir()
    (bag / "keep.txt").write_text("precious")
    rec = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}"], env, tmp_path)
    assert rec.wait(timeout=20) == 2
    rec.stop()
    assert "already exists" in rec.log() and (bag / "keep.txt").read_text() == "precious"


def test_unknown_robot_is_a_clear_error(tmp_path, env):
    sim = Proc("sim", ["sim", "--ros-args", "-p", "robot:=no_such_robot"], env, tmp_path)
    assert sim.wait(timeout=20) == 2
    sim.stop()
    assert "no_such_robot" in sim.log() and "must be one of" in sim.log() and ".urdf" in sim.log()


def test_batch_tracking_over_dds_and_mismatch(tmp_path, env):
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.core.dmp import minimum_jerk
    from dmp_learning.runtime import wire

    sims = {"/nominal": Proc("nominal", ["sim", "--ros-args", "-r", "__ns:=/nominal"], env, tmp_path),
            "/mismatch": Proc("mismatch", ["sim", "--ros-args", "-r", "__ns:=/mismatch", "-p", "payload:=2.0",
                                           "-p", "viscous_friction:=0.2"], env, tmp_path)}
    from rclpy.qos import QoSProfile
    qos = QoSProfile(depth=5)                   # the sim's batch topics are reliable and volatile
    results = {}
    try:
        with client_node(env, "client") as (node, spin):
            pubs, subs = {}, {}
            for ns in sims:
                pubs[ns] = node.create_publisher(Float64MultiArray, f"{ns}/batch/request", qos)
                subs[ns] = node.create_subscription(Float64MultiArray, f"{ns}/batch/result",
                                                    lambda m, ns=ns: results.setdefault(ns, wire.from_msg(m)), qos)
            assert wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()) and
                            all(s.get_publisher_count() for s in subs.values()), 20, spin)
            t = np.arange(1501) * 0.002
            q0 = np.array([0, 0.6, 0, 1.8, 0, 0, 0.0])
            y, yd, ydd = minimum_jerk(q0, q0 + np.array([0.3, -0.2, 0.2, 0.3, 0.2, 0.2, 0.2]), t)
            names = [f"wam_j{i}" for i in range(1, 8)]
            for ns, pub in pubs.items():
                pub.publish(wire.to_msg(wire.pack("trajectory_request", f"req{ns}", {"t": t, "q": y, "qd": yd,
                                                                                      "qdd": ydd}, names)))
            assert wait_for(lambda: len(results) == 2, 30, spin)
    finally:
        codes = [p.stop() for p in sims.values()]
    assert codes == [0, 0]
    errs = {}
    for ns, pkt in results.items():
        assert pkt.kind == "trajectory_result" and pkt.id == f"req{ns}" and pkt.meta["status"] == "ok"
        # the executed trajectory on the request's own grid; the sim's simulation time (which the pipeline
        # benchmark subtracts from the round trip) is reported as a positive number of ms
        assert np.array_equal(pkt.group("t"), t) and pkt.group("q").shape == y.shape
        assert np.isfinite(float(pkt.meta["compute_ms"])) and float(pkt.meta["compute_ms"]) > 0
        errs[ns] = np.max(np.abs(pkt.group("q") - y))
    # Nominal model: the controller cancels the dynamics, leaving only the one-step lag of the discrete
    # controller (Kd/Kp dt/2 max|qdd| ~ 1e-4 rad here); a 2 kg payload and friction unknown to it add far more.
    assert errs["/nominal"] < 2e-4
    assert errs["/mismatch"] > 10 * errs["/nominal"]


def test_fit_with_coaching_adds_the_coached_joint(tmp_path):
    """Sec. III-C: the coaching demonstration moves J3, absent from the circle; K_co must then include it."""
    from dmp_learning.bags import types
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration, coaching_demonstration

    robot = load_robot("wam7")
    store = types.typestore()
    header = store.types["std_msgs/msg/Header"]

    def write(path, t, q):
        with BagWriter(path) as w:
            for ti, qi in zip(t, q):
                ns = int(ti * 1e9) + 1
                w.write("/joint_states", types.JOINT_STATE, types.make(
                    types.JOINT_STATE, header=header(stamp=types.time_msg(ns), frame_id=""),
                    name=list(robot.joint_names), position=qi, velocity=np.zeros(0), effort=np.zeros(0)), ns)

    write(tmp_path / "demo", *circle_demonstration(robot, duration=6.0, rate=100.0, seed=2))
    write(tmp_path / "coach", *coaching_demonstration(robot, duration=6.0, rate=100.0, seed=2))
    for name, extra in (("plain", []), ("coached", ["--coach", str(tmp_path / "coach")])):
        proc = subprocess.run([str(BIN / "dmp-learning"), "fit", str(tmp_path / "demo"), "--n-basis", "15",
                               "--coordination", "3", *extra, "-o", str(tmp_path / f"{name}.yaml")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
    j3 = np.eye(7)[2]
    plain = np.array(Dmp.load(tmp_path / "plain.yaml").metadata["k_co"])
    coached = np.array(Dmp.load(tmp_path / "coached.yaml").metadata["k_co"])
    assert np.linalg.norm(plain.T @ j3) < 0.2 < 0.8 < np.linalg.norm(coached.T @ j3)
