"""Checkpoints of a learning run: written atomically after every update, read back to resume (ROS-free).

The file is a NumPy ``.npz`` (no pickles): the arrays of :meth:`dmp_learning.runtime.run.LearningRun.state` plus its
JSON metadata.  It is written to a temporary file in the same folder and renamed over the old one, so a
crash leaves either the previous checkpoint or the new one, never half of one.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def save_checkpoint(path, run):
    path = Path(path)
    arrays, meta = run.state()
    tmp = path.with_name(path.name + ".tmp.npz")
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.array(meta), **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def load_checkpoint(path, run):
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "meta"}
            meta = str(z["meta"])
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{path} is not a readable dmp_learning checkpoint: {exc}") from exc
    missing = [k for k in ("mean", "covariance", "k_co", "theta0", "f_co", "noise_free_costs", "dims")
               if k not in arrays]
    if missing:
        raise ValueError(f"{path} is not a dmp_learning checkpoint: it lacks {', '.join(missing)}")
    # r may have shrunk under CMU; the DoF and the parameters per latent DoF must be those of this run
    if (arrays["k_co"].shape[0] != run.learner.policy.k_co.shape[0]
            or arrays["mean"].shape[1] != run.learner.mean.shape[1]):
        raise ValueError(f"{path} belongs to a run with another model or strategy: its parameters have shape "
                         f"{arrays['mean'].shape}, this run's {run.learner.mean.shape}")
    run.restore(arrays, meta)
    return run
