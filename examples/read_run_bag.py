"""Read a learning run's bag with plain mcap and rosbags, and plot the cost per update.

The learner logs to RUN/rollouts/ (rollouts.1, ... after a resume): a rosbag2 MCAP bag of /run_config,
/rollouts (every rollout) and /updates (one record per update), whose types are the ``.msg`` files of
msg_defs/.  rosbags parses them (``get_types_from_msg``) into a typestore, which deserialises the records:
the reading needs no dmp_learning.  Without RUN the script first makes a short run with the package (the
via-point task of Fig. 4, in-process) and writes it as the learner does.

    python examples/read_run_bag.py [RUN] [--out DIR] [--msg-defs DIR]

Writes DIR/read_run_bag.png: the noise-free policy's cost per update, with each update's explorations.
"""
import argparse
from pathlib import Path

import matplotlib
import numpy as np
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run", type=Path, nargs="?", help="a run folder (the learner's output)")
parser.add_argument("--out", type=Path, default=Path("output/examples"), help="folder for the outputs")
parser.add_argument("--msg-defs", type=Path, default=Path(__file__).resolve().parents[1] / "msg_defs",
                    help="the folder of the record types' .msg files")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)


def make_run(folder, n_updates=15):
    """A short in-process learning run, written with the learner's own record writer."""
    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.runtime.run import DmpExecutor, LearningRun
    from dmp_learning.tasks.viapoint import ViaPointTask

    task, config = ViaPointTask(), LearnConfig(coordination="none", variance=1e3, n_updates=n_updates, seed=0)
    t, y, yd, ydd = task.demonstration()
    dmp = Dmp.fit(t, y, n_basis=10, yd=yd, ydd=ydd)
    folder.mkdir(parents=True)
    with BagWriter(folder / "rollouts") as bag:
        records.write_run_config(bag, {"task": "viapoint (Eq. 12)", **config.to_dict()}, 1)

        def log(rec):                            # log times: one second per update
            records.write_rollouts(bag, rec.jobs, rec.outcomes, config.strategy, (rec.update + 1) * 10**9, 10)
            records.write_update(bag, rec, (rec.update + 1) * 10**9)
        LearningRun(Learner(dmp, config), task).drive(DmpExecutor(dmp), log)


if args.run is None:
    args.run = args.out / "run"
    if not args.run.exists():
        make_run(args.run)
bags = sorted(args.run.glob("rollouts*"), key=lambda p: int(p.suffix[1:] or 0))

# mcap alone: what each file holds (the schemas are the .msg texts, so a bag also carries its types).
for path in sorted(p for bag in bags for p in bag.glob("*.mcap")):
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    for cid, channel in sorted(summary.channels.items()):
        print(f"{path.name}: {channel.topic} ({summary.schemas[channel.schema_id].name}): "
              f"{summary.statistics.channel_message_counts.get(cid, 0)} messages")

# rosbags: register the record types, then deserialise the /updates records of every bag of the run.
# (rosbags.highlevel.AnyReader would instead use the definitions stored in the bag, whatever msg_defs/ holds.)
store = get_typestore(Stores.ROS2_JAZZY)
for msg_file in sorted(args.msg_defs.glob("*.msg")):
    store.register(get_types_from_msg(msg_file.read_text(), f"dmp_learning/msg/{msg_file.stem}"))
cost, explored = {}, {}
for bag in bags:
    with Reader(bag) as reader:
        updates = [c for c in reader.connections if c.topic == "/updates"]
        for connection, _, raw in reader.messages(connections=updates):
            msg = store.deserialize_cdr(raw, connection.msgtype)
            cost[msg.update], explored[msg.update] = msg.noise_free_cost, np.asarray(msg.rollout_costs)
updates = sorted(cost)
print(f"updates: {len(updates)}\ninitial cost: {cost[updates[0]]:.6g}\nlearned cost: {cost[updates[-1]]:.6g}")

fig, ax = plt.subplots(figsize=(7, 4.5))
ax.semilogy(np.concatenate([np.full(explored[u].size, u) for u in updates]),
            np.concatenate([explored[u] for u in updates]), ".", color="tab:grey", ms=3, label="explorations")
ax.plot(updates, [cost[u] for u in updates], color="tab:blue", lw=2, label="noise-free policy")
ax.set(xlabel="update", ylabel="cost", title=f"learning run {args.run}")
ax.legend()
fig.tight_layout()
fig.savefig(args.out / "read_run_bag.png", dpi=100)
print(f"wrote {args.out / 'read_run_bag.png'}")
