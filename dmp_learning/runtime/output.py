"""What a learning run driven over workers writes into its output folder, as it goes (ROS-free).

``rollouts/`` (a new ``rollouts.<i>/`` for each resumed segment): the run's configuration first, every executed
rollout as soon as it is scored (a crash loses none), the rollouts that did not execute with their penalty at the
end of their update, then the update; all records of one update share one log time, so analysis can group them.
After every update ``learned.yaml``; at the end ``summary.md`` and its learning curve
(:func:`dmp_learning.runtime.summary.write_summary`).  ``robot_description.urdf``: the robot given as URDF text.
"""
from __future__ import annotations

from pathlib import Path

from ..bags import records
from ..bags.writer import BagWriter
from .summary import write_summary


def new_bag_path(folder):
    """``folder/rollouts``, or the first ``folder/rollouts.<i>`` not there yet (a resumed run's next segment)."""
    base = folder / "rollouts"
    if not base.exists():
        return base
    i = 1
    while (folder / f"rollouts.{i}").exists():
        i += 1
    return folder / f"rollouts.{i}"


class RunOutput:
    """The output ``folder`` of ``run`` (a :class:`~dmp_learning.runtime.run.LearningRun`); ``keep``: what each
    executed rollout's record keeps of its trajectory (:data:`dmp_learning.bags.records.RECORD_CHOICES`);
    ``first_noise_free``: the first update's noise-free outcome when the run resumes."""

    def __init__(self, folder, run, strategy, n_dof, keep="full", first_noise_free=None):
        self.folder = Path(folder)
        self.run = run
        self.strategy = strategy
        self.n_dof = n_dof
        self.keep = keep
        self.first_noise_free = first_noise_free         # noise-free outcomes of the first and last update
        self.last_noise_free = None
        self.bag = self.config = self._stamp = None

    def write_description(self, urdf):
        """Keep the robot's URDF text in the folder (reports load the robot from it); returns its path."""
        path = self.folder / "robot_description.urdf"
        path.write_text(urdf)
        return path

    def open(self, config, stamp):
        """Start a new rollouts bag with the run's ``config`` (a mapping, also the summary's) logged at ``stamp``
        (ns)."""
        self.config = config
        self.bag = BagWriter(new_bag_path(self.folder))
        records.write_run_config(self.bag, config, stamp)

    def stamp(self, now):
        """The log time (ns) of the current update's records: ``now`` (ns) at the first of them."""
        if self._stamp is None:
            self._stamp = now
        return self._stamp

    def rollout(self, job, outcome, now):
        """Log an executed rollout at once (handed to the OS)."""
        records.write_rollouts(self.bag, [job], [outcome], self.strategy, self.stamp(now), self.n_dof, keep=self.keep)

    def update(self, rec, now):
        """Log the update ``rec`` (its rollouts that did not execute were logged by :meth:`unexecuted`); the next
        update's records get a new log time."""
        records.write_update(self.bag, rec, self.stamp(now))
        self._stamp = None

    def unexecuted(self, jobs, outcomes, now):
        """Log the rollouts of ``jobs`` that did not execute, with their penalties (executed ones are logged)."""
        pairs = [(j, o) for j, o in zip(jobs, outcomes) if o.status != "ok"]
        if pairs:
            records.write_rollouts(self.bag, *zip(*pairs), self.strategy, self.stamp(now), self.n_dof)

    def learned(self, rec):
        """``learned.yaml`` after update ``rec``, and its noise-free outcome kept for the summary."""
        self.run.learner.to_dmp().save(self.folder / "learned.yaml")
        if self.first_noise_free is None:
            self.first_noise_free = rec.outcomes[-1]
        self.last_noise_free = rec.outcomes[-1]

    def noise_free(self, name):
        """``(first, last)`` of the noise-free outcomes' attribute ``name`` (None where there is none)."""
        return getattr(self.first_noise_free, name, None), getattr(self.last_noise_free, name, None)

    def summary(self, elapsed):
        """Write ``summary.md`` and its learning curve after ``elapsed`` s; returns its path."""
        return write_summary(self.folder, self.run, self.config, elapsed, errors=self.noise_free("errors"),
                             terms=self.noise_free("terms"))

    def close(self):
        if self.bag is not None:
            self.bag.close()
