import numpy as np
import pytest

from dmp_learning.core.demonstration import fit_recording, resample, trim_still
from dmp_learning.core.dmp import minimum_jerk
from dmp_learning.runtime import wire
from dmp_learning.runtime.recording import RecordingGate

NAMES = ["j1", "j2"]
MS = 1_000_000


def feed(gate, t_ms, q, qd):
    return [gate.offer(int(t * MS), NAMES, q_i, qd_i) for t, q_i, qd_i in zip(t_ms, q, qd)]


def test_motion_mode_starts_on_motion_and_stops_after_stillness():
    gate = RecordingGate(mode="motion", motion_threshold=0.05, still_time=0.5)
    t = np.arange(0, 3000, 10.0)                                  # ms
    qd = np.where((t > 1000) & (t < 2000), 0.3, 0.0)[:, None] * np.ones(2)
    q = np.cumsum(qd, axis=0) * 0.01
    dec = feed(gate, t, q, qd)
    recorded = np.array([d.record for d in dec])
    first = int(np.argmax(recorded))
    assert t[first] > 1000 and dec[first].event == "started"
    stop = next(i for i, d in enumerate(dec) if d.event == "stopped")
    assert t[stop] == pytest.approx(2000 + 500, abs=20)
    assert not recorded[stop + 1:].any() and gate.state == "stopped"


def test_motion_from_positions_when_no_velocity():
    gate = RecordingGate(mode="motion", motion_threshold=0.05)
    assert not gate.offer(0, NAMES, [0, 0]).record
    assert not gate.offer(10 * MS, NAMES, [0, 0]).record
    assert gate.offer(20 * MS, NAMES, [0.01, 0]).record            # 1 rad/s


def test_rejections_name_the_problem():
    gate = RecordingGate(mode="immediate", joints=["j1", "j2"])
    assert gate.offer(10, ["j2", "j1", "x"], [1, 2, 3], []).record  # other order and extra joints are fine
    assert "missing joints: j2" in gate.offer(20, ["j1"], [1], []).reason
    assert "NaN" in gate.offer(30, NAMES, [np.nan, 0], []).reason
    assert "non-monotonic" in gate.offer(5, NAMES, [0, 0], []).reason
    assert "mismatched arrays" in gate.offer(40, NAMES, [0], []).reason
    assert gate.offer(50, NAMES, [0, 0], []).record
    assert gate.accepted == 2 and sum(gate.rejected.values()) == 4


def test_service_mode_and_duration():
    gate = RecordingGate(mode="service", duration=0.1)
    assert not gate.offer(0, NAMES, [0, 0]).record
    assert gate.start()
    dec = [gate.offer(i * 10 * MS, NAMES, [0, 0]) for i in range(1, 30)]
    assert sum(d.record for d in dec) == 11 and dec[10].event == "stopped"
    with pytest.raises(ValueError, match="start_mode"):
        RecordingGate(mode="sometimes")


def test_fit_recording_resamples_and_trims():
    rng = np.random.default_rng(0)
    t_move = np.linspace(0, 2, 400)
    y, _, _ = minimum_jerk(np.zeros(2), np.array([0.5, -0.4]), t_move)
    t = np.concatenate([np.linspace(-1, -0.01, 50), t_move, 2 + np.linspace(0.01, 1, 50)])
    q = np.vstack([np.zeros((50, 2)), y, np.tile(y[-1], (50, 1))])
    t = t + rng.uniform(-1e-3, 1e-3, t.size) * (np.arange(t.size) % 3 == 0)  # jittery stamps
    report = fit_recording(np.sort(t), q, n_basis=20, rate=200)
    assert report.dmp.dt == pytest.approx(1 / 200)
    assert 1.7 < report.dmp.tau < 2.3                 # the trimmed movement lasts about 2 s (tau = its length)
    assert report.trimmed[0] > 0.8 and report.trimmed[1] > 0.7
    assert np.all(report.rms < 2e-3)
    assert "reproduction RMS error per joint" in report.text()
    with pytest.raises(ValueError, match="never moves"):
        trim_still(*resample(np.arange(10.0), np.zeros((10, 2))))


def test_wire_round_trip_and_errors():
    t = np.arange(5.0)
    q = np.arange(10.0).reshape(5, 2)
    packed = wire.pack("trajectory_request", "r7", {"t": t, "q": q, "qd": -q}, NAMES, worker="/w 1")
    d0, d1, data = packed["dim0"], packed["dim1"], packed["data"]
    pkt = wire.unpack(d0[0], d0[1], d1[0], d1[1], data)
    assert (pkt.kind, pkt.id, pkt.joints, pkt.meta["worker"]) == ("trajectory_request", "r7", NAMES, "/w 1")
    assert np.array_equal(pkt.group("t"), t) and np.array_equal(pkt.group("qd"), -q)
    one = wire.pack("rollout_request", "x", {"theta": np.arange(6.0)[None]}, NAMES)
    pkt = wire.unpack(one["dim0"][0], one["dim0"][1], one["dim1"][0], one["dim1"][1], one["data"])
    assert pkt.group("theta").shape == (1, 6)
    with pytest.raises(ValueError, match="the layout says"):
        wire.unpack(d0[0], d0[1], d1[0], d1[1], data[:-1])
    with pytest.raises(ValueError, match="lacks kind"):
        wire.unpack("id=1", 5, d1[0], d1[1], data)
    with pytest.raises(ValueError, match="no column group"):
        pkt.group("effort")


def demonstration_bag(path, nan_rows):
    """4,000 joint states at 500 Hz: 1 s still, a 6 s minimum-jerk movement, 1 s still; NaN positions at nan_rows."""
    from dmp_learning.bags import types
    from dmp_learning.bags.writer import BagWriter
    t = np.arange(4000) / 500.0
    move, _, _ = minimum_jerk(np.zeros(2), np.array([0.5, -0.4]), t[:3000])
    y = np.vstack([np.zeros((500, 2)), move, np.tile(move[-1], (500, 1))])
    y[nan_rows, 0] = np.nan
    store = types.typestore()
    with BagWriter(path, flush_period=1e9) as w:
        for _i, (t_i, q_i) in enumerate(zip(t, y)):
            stamp = int(round(t_i * 1e9)) + 10**9
            header = store.types["std_msgs/msg/Header"](stamp=types.time_msg(stamp), frame_id="")
            msg = types.make(types.JOINT_STATE, header=header, name=NAMES, position=q_i, velocity=np.zeros(0),
                             effort=np.zeros(0))
            w.write("/joint_states", types.JOINT_STATE, msg, stamp)
    return path


def test_fit_drops_one_nan_sample_among_4000_with_a_warning(tmp_path, capsys):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.tools import cli
    bag = demonstration_bag(tmp_path / "demo", nan_rows=[2000])          # mid-movement
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "demo.yaml"), "--n-basis", "20"]) == 0
    err = capsys.readouterr().err
    assert "1 of 4000 message(s) on /joint_states held NaN or infinite values (j1: 1) and were dropped" in err
    dmp = Dmp.load(tmp_path / "demo.yaml")
    assert dmp.joint_names == NAMES and 5.0 < dmp.tau <= 6.0           # the movement, its still tails trimmed


def test_fit_refuses_a_mostly_nan_recording_with_one_line_and_exit_2(tmp_path, capsys):
    from dmp_learning.tools import cli
    bag = demonstration_bag(tmp_path / "demo", nan_rows=np.arange(4000) % 10 != 0)  # 3,600 of 4,000
    assert cli.main(["fit", str(bag), "-o", str(tmp_path / "demo.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dmp-learning: error: position/velocity of /joint_states")
    assert "3600 of 4000 samples hold NaN or infinite values (j1: 3600)" in err
    assert "expected finite values in at least 50% of the samples" in err
    assert not (tmp_path / "demo.yaml").exists()
