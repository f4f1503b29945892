import shutil

import numpy as np
import pytest

from dmp_learning.bags import types
from dmp_learning.bags.reader import Bag, joint_states
from dmp_learning.bags.writer import BagWriter


def joint_state(i, names=("a", "b"), nan=False):
    store = types.typestore()
    header = store.types["std_msgs/msg/Header"](stamp=types.time_msg(i * 10_000_000), frame_id="")
    pos = np.array([0.01 * i, -0.02 * i])
    if nan:
        pos[0] = np.nan
    return types.make(types.JOINT_STATE, header=header, name=list(names), position=pos, velocity=np.zeros(2),
                      effort=np.zeros(0))


def rollout_msg(update, index):
    return types.make(types.ROLLOUT, stamp=update * 10**9 + index, update=update, index=index, strategy="dual",
                      r=3, status="ok", detail="", worker="/w1", n_dof=2, n_steps=3, parameters=np.ones(6),
                      noise=np.full(6, 0.5), theta=np.arange(8.0), theta_e=np.zeros(4), t=np.arange(3.0),
                      q=np.arange(6.0), qd=np.zeros(6), qdd=np.zeros(6), effort=np.zeros(6),
                      cost=np.array([1.0, 2.0, 3.0]), total_cost=6.0, term_names=["track", "accel"],
                      terms=np.array([0.5, 1.5, 2.5, 0.5, 0.5, 0.5]), error_names=["goal"], errors=np.array([0.004]))


def write_sample_bag(path, n=50):
    with BagWriter(path) as w:
        for i in range(n):
            w.write("/joint_states", types.JOINT_STATE, joint_state(i), i * 10_000_000)
        for k in range(3):
            w.write("/rollouts", types.ROLLOUT, rollout_msg(1, k), 10**9 + k)
    return path


def test_round_trip_with_rosbags_and_mcap(tmp_path):
    bag_path = write_sample_bag(tmp_path / "bag")
    bag = Bag(bag_path)
    assert bag.counts == {"/joint_states": 50, "/rollouts": 3} and not bag.warnings
    assert bag.types["/rollouts"] == "dmp_learning/msg/Rollout"
    rolls = [m for _, _, _, m in bag.messages(["/rollouts"])]
    assert [r.index for r in rolls] == [0, 1, 2] and np.array_equal(rolls[0].theta, np.arange(8.0))
    t, names, q, qd, eff = joint_states(bag)
    assert names == ["a", "b"] and q.shape == (50, 2) and np.allclose(t[1] - t[0], 0.01)
    assert eff is None and np.allclose(q[:, 0], 0.01 * np.arange(50))

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(bag_path.glob("*.mcap")), "rb") as fh:
        decoded = [(c.topic, m) for _, c, _, m in
                   make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert sum(1 for t, _ in decoded if t == "/joint_states") == 50
    roll = next(m for t, m in decoded if t == "/rollouts")
    assert roll.strategy == "dual" and list(roll.cost) == [1.0, 2.0, 3.0]
    assert list(roll.term_names) == ["track", "accel"] and list(roll.errors) == [0.004]


def test_custom_types_hash_like_rosidl():
    # rosbags computes the RIHS01 hash from the definition; a changed .msg would change it
    store = types.typestore()
    assert store.hash_rihs01(types.ROLLOUT).startswith("RIHS01_")
    assert store.hash_rihs01(types.ROLLOUT) != store.hash_rihs01(types.UPDATE)


def test_existing_path_is_refused_and_untouched(tmp_path):
    bag_path = write_sample_bag(tmp_path / "bag")
    before = sorted((p.name, p.stat().st_size) for p in bag_path.iterdir())
    with pytest.raises(ValueError, match="already exists"):
        BagWriter(bag_path)
    assert sorted((p.name, p.stat().st_size) for p in bag_path.iterdir()) == before


def test_unfinished_bag_reads_up_to_last_flush(tmp_path):
    bag_path = tmp_path / "killed"
    w = BagWriter(bag_path, flush_period=1e9)
    for i in range(30):
        w.write("/joint_states", types.JOINT_STATE, joint_state(i), i * 10_000_000)
    w.flush()                                     # the crash-safety point
    for i in range(30, 40):
        w.write("/joint_states", types.JOINT_STATE, joint_state(i), i * 10_000_000)
    # simulate SIGKILL: the writer is never closed, so no metadata.yaml and no MCAP summary
    w._writer.storage.bio.flush()
    copy = tmp_path / "copy"
    shutil.copytree(bag_path, copy)
    assert not (copy / "metadata.yaml").exists()
    bag = Bag(copy)
    assert bag.counts["/joint_states"] == 30
    assert any("no metadata.yaml" in w for w in bag.warnings)
    _, _, q, _, _ = joint_states(bag)
    assert np.allclose(q[:, 0], 0.01 * np.arange(30))


def test_rollouts_reach_the_os_at_once_and_the_disk_with_their_update(tmp_path, monkeypatch):
    """write_rollouts leaves a readable bag without an fsync; write_update fsyncs (records.py)."""
    import os

    from dmp_learning.bags import records
    from dmp_learning.runtime.run import Job, Outcome, UpdateRecord

    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd))[1])
    w = BagWriter(tmp_path / "run", flush_period=1e9)
    jobs = [Job(f"u1_{k}", 1, k, np.ones((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), None, False) for k in range(2)]
    outs = [Outcome("ok", worker="/w", t=np.arange(4.0), q=np.zeros((4, 2)), qd=np.zeros((4, 2)),
                    qdd=np.zeros((4, 2)), effort=np.zeros((4, 2)), costs=np.full(4, float(k))) for k in range(2)]
    for job, out in zip(jobs, outs):
        records.write_rollouts(w, [job], [out], "standard", 10**9, 2)
    assert synced == []
    copy = tmp_path / "copy"                       # what a reader sees if the learner is killed now
    shutil.copytree(tmp_path / "run", copy)
    assert Bag(copy).counts["/rollouts"] == 2
    rec = UpdateRecord(1, jobs, outs, 0.5, 2, np.eye(2), True, covariance_diag=np.ones(6), mean=np.ones(6))
    records.write_update(w, rec, 10**9)
    assert len(synced) == 1
    w.close()
    assert Bag(tmp_path / "run").counts["/updates"] == 1


def test_rollouts_never_wait_for_the_disk_however_long_since_the_last_flush(tmp_path, monkeypatch):
    """A rollout written after the writer's flush period (a learner gets one every second or so) is handed to
    the OS without an fsync; other topics' writes still flush with fsync once the period has passed."""
    import os

    from dmp_learning.bags import records
    from dmp_learning.runtime.run import Job, Outcome

    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd))[1])
    w = BagWriter(tmp_path / "run", flush_period=0.0)          # every write is past the period
    job = Job("u0_0", 0, 0, np.ones((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), None, False)
    out = Outcome("ok", worker="/w", t=np.arange(4.0), q=np.zeros((4, 2)), qd=np.zeros((4, 2)),
                  qdd=np.zeros((4, 2)), effort=np.zeros((4, 2)), costs=np.zeros(4))
    for _ in range(3):
        records.write_rollouts(w, [job], [out], "standard", 10**9, 2)
    assert synced == []
    records.write_run_config(w, {"a": 1}, 10**9)
    assert len(synced) == 1
    w.close()
    assert Bag(tmp_path / "run").counts["/rollouts"] == 3


def test_truncated_mcap_file_reads_complete_chunks(tmp_path):
    bag_path = tmp_path / "bag"
    with BagWriter(bag_path, flush_period=1e9) as w:
        for i in range(60):
            w.write("/joint_states", types.JOINT_STATE, joint_state(i), i * 10_000_000)
            if i % 20 == 19:
                w.flush()
    mcap = next(bag_path.glob("*.mcap"))
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])   # loses the end of the last chunk and the summary
    bag = Bag(cut)
    assert bag.counts["/joint_states"] == 40
    assert any("truncated" in w for w in bag.warnings)


def cut_in_last_chunk(mcap):
    """Cut an MCAP file in the middle of its last chunk, as a copy that stopped or a full disk leaves it."""
    from mcap.reader import make_reader
    with open(mcap, "rb") as fh:
        last = max(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = mcap.read_bytes()
    mcap.write_bytes(data[: last.chunk_start_offset + last.chunk_length // 2])


def test_bag_with_metadata_but_cut_short_mcap_reads_complete_chunks(tmp_path):
    bag_path = tmp_path / "bag"
    with BagWriter(bag_path, flush_period=1e9) as w:
        for i in range(60):
            w.write("/joint_states", types.JOINT_STATE, joint_state(i), i * 10_000_000)
            if i % 20 == 19:
                w.flush()                             # three chunks of 20 messages
    assert (bag_path / "metadata.yaml").is_file()
    cut_in_last_chunk(next(bag_path.glob("*.mcap")))
    bag = Bag(bag_path)
    assert bag.counts == {"/joint_states": 40}
    assert any("read 40 of the 60 messages its metadata.yaml lists" in w for w in bag.warnings)
    _, _, q, _, _ = joint_states(bag)
    assert np.allclose(q[:, 0], 0.01 * np.arange(40))


# What Jazzy's `ros2 bag record --all-services` writes as the schema of a service event topic: the raw .srv
# text under an "SRV:" header (ros2/rosbag2 issue 2365), with encoding ros2msg and the _Event type as its name.
SRV_EVENT_TYPE = "example_interfaces/srv/AddTwoInts_Event"
SRV_EVENT_SCHEMA = "=" * 80 + "\nSRV: example_interfaces/srv/AddTwoInts\nint64 a\nint64 b\n---\nint64 sum\n"


def service_event_payload():
    """A CDR-serialised AddTwoInts_Event (info, one request, no response), from a typestore of its own that
    defines the event with msg-style names (rosbags cannot name a type .../srv/...; CDR bytes do not hold names)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register({**get_types_from_msg("int64 a\nint64 b\n", "example_interfaces/msg/AddTwoInts_Request"),
                    **get_types_from_msg("int64 sum\n", "example_interfaces/msg/AddTwoInts_Response"),
                    **get_types_from_msg("service_msgs/msg/ServiceEventInfo info\nAddTwoInts_Request[<=1] request\n"
                                         "AddTwoInts_Response[<=1] response\n",
                                         "example_interfaces/msg/AddTwoInts_Event")})
    t = store.types
    info = t["service_msgs/msg/ServiceEventInfo"](event_type=1, stamp=types.time_msg(55_000_000),
                                                  client_gid=np.arange(16, dtype=np.uint8), sequence_number=1)
    event = t["example_interfaces/msg/AddTwoInts_Event"](
        info=info, request=[t["example_interfaces/msg/AddTwoInts_Request"](a=2, b=3)], response=[])
    return (store.serialize_cdr(event, "example_interfaces/msg/AddTwoInts_Event"),
            store.hash_rihs01("example_interfaces/msg/AddTwoInts_Event"))


def test_topic_with_unparseable_service_event_schema_is_skipped(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import TypesysError, get_types_from_msg
    with pytest.raises(TypesysError):             # the fixture's schema is one rosbags cannot parse
        get_types_from_msg(SRV_EVENT_SCHEMA, SRV_EVENT_TYPE)
    store = types.typestore()
    payload, rihs01 = service_event_payload()
    path = tmp_path / "jazzy_all_services"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/joint_states", types.JOINT_STATE, typestore=store)
        ev = w.add_connection("/add_two_ints/_service_event", SRV_EVENT_TYPE, msgdef=SRV_EVENT_SCHEMA, rihs01=rihs01)
        for i in range(20):
            w.write(js, i * 10_000_000, store.serialize_cdr(joint_state(i), types.JOINT_STATE))
            if i == 5:
                w.write(ev, i * 10_000_000 + 1, payload)
    assert "/add_two_ints/_service_event" in (path / "metadata.yaml").read_text()
    for source in (path, next(path.glob("*.mcap"))):  # the rosbag2 folder, and its MCAP file read as a stream
        bag = Bag(source)
        assert bag.counts == {"/joint_states": 20}
        assert list(bag.skipped) == ["/add_two_ints/_service_event"]
        # the one warning names the skipped topic (the closed folder is not read as a damaged one)
        assert len(bag.warnings) == 1
        assert "skipped topic /add_two_ints/_service_event" in bag.warnings[0] and SRV_EVENT_TYPE in bag.warnings[0]
        assert {topic for topic, *_ in bag.messages()} == {"/joint_states"}
        _, names, q, _, _ = joint_states(bag)
        assert names == ["a", "b"] and np.allclose(q[:, 1], -0.02 * np.arange(20))
        with pytest.raises(ValueError, match="was skipped: its schema cannot be parsed"):
            list(bag.messages(["/add_two_ints/_service_event"]))


def test_bag_written_by_rosbags_own_writer_sqlite3(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = types.typestore()
    path = tmp_path / "foreign"
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/robot/joint_states", types.JOINT_STATE, typestore=store)
        for i in range(20):
            w.write(conn, i * 10_000_000, store.serialize_cdr(joint_state(i, names=("j1", "j2")), types.JOINT_STATE))
    bag = Bag(path)
    t, names, q, _, _ = joint_states(bag, joints=["j2", "j1"])
    assert names == ["j2", "j1"] and np.allclose(q[:, 1], 0.01 * np.arange(20))



def write_rosbags_bag(path, storage, serialization_format="cdr", n=7):
    """A bag written by rosbags' own rosbag2 Writer (version 9, as Jazzy writes): n JointStates on /joint_states,
    serialised as ``serialization_format`` says (CDR, or JSON text standing in for any other format)."""
    import json

    from rosbags.rosbag2 import StoragePlugin, Writer
    store = types.typestore()
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conn = w.add_connection("/joint_states", types.JOINT_STATE, typestore=store,
                                serialization_format=serialization_format)
        for i in range(n):
            data = (store.serialize_cdr(joint_state(i), types.JOINT_STATE) if serialization_format == "cdr"
                    else json.dumps({"name": ["a", "b"], "position": [0.01 * i, -0.02 * i]}).encode())
            w.write(conn, i * 10_000_000, data)
    return path


def test_a_single_db3_file_opens_as_its_folder_does(tmp_path):
    """``ros2 bag`` opens a storage file on its own, without metadata.yaml; so does Bag, for .db3 as for .mcap."""
    from dmp_learning.bags.runs import run_bags
    folder = write_rosbags_bag(tmp_path / "bag", "sqlite3")
    (tmp_path / "alone").mkdir()
    single = shutil.copy(next(folder.glob("*.db3")), tmp_path / "alone" / "recording.db3")
    whole, alone = Bag(folder), Bag(single)
    assert alone.counts == whole.counts == {"/joint_states": 7} and not alone.warnings
    assert alone.types == {"/joint_states": types.JOINT_STATE}
    assert (alone.start_ns, alone.end_ns) == (whole.start_ns, whole.end_ns) and alone.duration == pytest.approx(0.06)
    t, names, q, _, _ = joint_states(alone)
    assert names == ["a", "b"] and np.allclose(t, 0.01 * np.arange(7)) and np.allclose(q[:, 1], -0.02 * np.arange(7))
    assert np.allclose([m.position[0] for *_, m in alone.messages(start=20_000_000, stop=40_000_000)], [0.02, 0.03])
    assert run_bags(single) == [single]


@pytest.mark.parametrize("storage, form", [("sqlite3", "folder"), ("sqlite3", "single file"), ("mcap", "folder"),
                                           ("mcap", "single file"), ("mcap", "folder without metadata.yaml")])
def test_a_bag_not_serialised_as_cdr_is_refused_in_one_line(tmp_path, storage, form):
    """The same refusal whatever the storage and however the bag is opened (an MCAP bag was read as a bag with no
    messages, its one topic skipped with a warning)."""
    folder = write_rosbags_bag(tmp_path / "bag", storage, serialization_format="json")
    path = folder
    if form == "single file":
        path = next(p for p in folder.iterdir() if p.suffix in (".db3", ".mcap"))
    elif form == "folder without metadata.yaml":          # the writer did not close it
        (folder / "metadata.yaml").unlink()
    with pytest.raises(ValueError) as info:
        Bag(path)
    message = str(info.value)
    assert "\n" not in message and "serialization format 'json' of topic /joint_states" in message, message
    assert "expected 'cdr'" in message and str(path) in message

def test_not_a_bag_and_unknown_topic(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="is not a bag"):
        Bag(tmp_path / "empty")
    bag = Bag(write_sample_bag(tmp_path / "bag"))
    with pytest.raises(ValueError, match="not in"):
        list(bag.messages(["/nope"]))
    with pytest.raises(ValueError, match="is not sensor_msgs/msg/JointState"):
        joint_states(bag, "/rollouts")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "metadata.yaml").write_text("not: a bag\n")
    with pytest.raises(ValueError, match="not a readable rosbag2 bag"):
        Bag(tmp_path / "junk")


def test_nan_samples_are_dropped_as_the_recorder_drops_them(tmp_path):
    from dmp_learning.runtime.recording import RecordingGate
    msgs = [joint_state(i, nan=i == 1234) for i in range(4000)]
    msgs[3000].velocity[1] = np.inf                   # the recorder rejects a non-finite velocity too
    path = tmp_path / "bag"
    with BagWriter(path, flush_period=1e9) as w:
        for i, msg in enumerate(msgs):
            w.write("/joint_states", types.JOINT_STATE, msg, i * 10_000_000)
    bag = Bag(path)
    t, names, q, qd, _ = joint_states(bag)
    kept = np.array([i for i in range(4000) if i not in (1234, 3000)])
    assert q.shape == (3998, 2) and np.allclose(t, 0.01 * kept) and np.allclose(q[:, 1], -0.02 * kept)
    assert np.isfinite(q).all() and np.isfinite(qd).all()
    assert any("2 of 4000 message(s) on /joint_states held NaN or infinite values (a: 1, b (velocity): 1)" in w
               for w in bag.warnings)
    gate = RecordingGate(mode="immediate")           # the recorder keeps the same samples of that stream
    recorded = [i for i, m in enumerate(msgs) if gate.offer(i * 10_000_000, m.name, m.position, m.velocity).record]
    assert recorded == list(kept)


def test_mostly_nan_joint_states_are_refused_in_one_line(tmp_path):
    path = tmp_path / "bag"
    with BagWriter(path, flush_period=1e9) as w:
        for i in range(100):
            w.write("/joint_states", types.JOINT_STATE, joint_state(i, nan=i % 4 != 0), i * 10_000_000)
    with pytest.raises(ValueError) as err:
        joint_states(Bag(path))
    text = str(err.value)
    assert "\n" not in text and "/joint_states" in text and "75 of 100 samples hold NaN" in text
    assert "expected finite values in at least 50% of the samples" in text


def test_idl_definitions_are_read_and_a_topic_whose_hash_disagrees_is_skipped(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_idl, get_typestore
    idl = "module test_msgs { module msg { struct Sample { double value; string label; }; }; };\n"
    idl_store = get_typestore(Stores.EMPTY)
    idl_store.register(get_types_from_idl(idl))
    sample = idl_store.types["test_msgs/msg/Sample"](value=2.5, label="x")
    store = types.typestore()
    jazzy_def, _ = store.generate_msgdef(types.JOINT_STATE, ros_version=2)
    path = tmp_path / "foreign"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/joint_states", types.JOINT_STATE, typestore=store)
        ix = w.add_connection("/sample", "test_msgs/msg/Sample",
                              msgdef="=" * 80 + "\nIDL: test_msgs/msg/Sample\n" + idl,
                              rihs01=idl_store.hash_rihs01("test_msgs/msg/Sample"))
        bad = w.add_connection("/other_joint_states", types.JOINT_STATE, msgdef=jazzy_def,
                               rihs01="RIHS01_" + "0" * 64)
        for i in range(5):
            w.write(js, i, store.serialize_cdr(joint_state(i), types.JOINT_STATE))
            w.write(bad, i, store.serialize_cdr(joint_state(i), types.JOINT_STATE))
        w.write(ix, 9, idl_store.serialize_cdr(sample, "test_msgs/msg/Sample"))
    bag = Bag(path)
    assert bag.counts == {"/joint_states": 5, "/sample": 1} and list(bag.skipped) == ["/other_joint_states"]
    assert len(bag.warnings) == 1 and "not to the recorded RIHS01_000" in bag.warnings[0]
    (_, msgtype, _, msg), = bag.messages(["/sample"])
    assert msgtype == "test_msgs/msg/Sample" and msg.value == 2.5 and msg.label == "x"
