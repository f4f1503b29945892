"""Reuse, after a crash, of the rollouts the interrupted update had already logged (ROS-free).

A learner that resumes from a checkpoint draws the interrupted update's noise again (the checkpoint holds the
random generator).  The executed rollouts of that update that reached the run's bags before the crash
(:func:`dmp_learning.runtime.checkpoint.logged_outcomes`) are taken as they were scored, not executed and not
logged again, provided their logged noise is the noise drawn now; the others are executed.
"""
from __future__ import annotations

import numpy as np


class LoggedRollouts:
    """``found``: {rollout index: (noise, Outcome)} logged for the update a resumed run starts with."""

    def __init__(self, found=None):
        self.found = dict(found or {})
        self.reused = 0

    def split(self, jobs):
        """``(reused, fresh)`` for the jobs of the update just started: ``(job id, outcome)`` of those logged with
        the same noise, and the ids of the others.  Only the first update after the resume reuses anything."""
        reused, fresh = [], []
        for job in jobs:
            noise, outcome = self.found.pop(job.index, (None, None))
            drawn = job.noise.reshape(-1)
            if outcome is not None and noise.shape == drawn.shape and np.array_equal(noise, drawn):
                reused.append((job.id, outcome))
            else:
                fresh.append(job.id)
        self.found = {}
        self.reused += len(reused)
        return reused, fresh
