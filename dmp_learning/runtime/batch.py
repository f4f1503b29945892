"""The batch simulator's answer to a trajectory request, ROS-free: decode, check, simulate as one batch, encode.

A request (:mod:`dmp_learning.runtime.wire`, kind ``trajectory_request``) holds one reference or K of them
stacked row-wise with their ids; every id gets one ``trajectory_result``: ``status=ok`` with the executed
trajectory, or ``status=error`` with the reason (then every id of the request gets it, none is lost).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import wire


@dataclass
class BatchAnswer:
    """The encoded results of one request, one per id; ``error`` the reason it was refused (None: simulated),
    ``q``/``qd`` the state the last rollout ended in (None when refused)."""

    ids: list
    results: list
    error: str | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None


def answer(sim, joints, msg):
    """Simulate the request ``msg`` (raw wire bytes or a Float64MultiArray) on ``sim``, a
    :class:`~dmp_learning.robot.simulator.ComputedTorqueSim` of the robot whose joint names are ``joints``."""
    ids = ["unknown"]
    try:
        pkt = wire.decode(msg)
        ids = [pkt.id]                                # answered with the error if its ids list is bad
        ids = wire.batch_ids(pkt)
        if pkt.kind != "trajectory_request":
            raise ValueError(f"expected kind=trajectory_request, got {pkt.kind}")
        if pkt.joints and pkt.joints != joints:
            raise ValueError(f"joints {pkt.joints} are not this robot's {joints}")
        t, q, qd, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
        start, cpu = time.perf_counter(), time.process_time()  # the simulation itself, not node timing
        res = sim.run(t, q, qd, qdd)
        compute_ms = 1e3 * (time.perf_counter() - start)
        compute_cpu_ms = 1e3 * (time.process_time() - cpu)
    except (ValueError, KeyError) as exc:
        return BatchAnswer(ids, [wire.encode(wire.pack("trajectory_result", rid, {}, joints, status="error",
                                                       detail=str(exc))) for rid in ids], error=str(exc))
    results = []
    for k, rid in enumerate(ids):
        groups = {"t": res.t, "q": res.q[k], "qd": res.qd[k], "qdd": res.qdd[k], "effort": res.effort[k]}
        results.append(wire.encode(wire.pack(
            "trajectory_result", rid, groups, joints, status="ok", saturated=int(res.saturated[k]),
            limit_hits=int(res.limit_hits[k]), compute_ms=f"{compute_ms / len(ids):.3f}",
            compute_cpu_ms=f"{compute_cpu_ms / len(ids):.3f}", batch=len(ids))))
    return BatchAnswer(ids, results, q=res.q_true[-1, -1].copy(), qd=res.qd_true[-1, -1].copy())
