#!/usr/bin/env python3
"""Generalisation to new goals: overshoot and gate refusals over a sweep of goals (tools/experiments/generalisation).

Two models, each swept by -0.5 ... +0.5 rad around its demonstrated goal (all joints together, each joint
alone, and the goal equal to the start):

* the WAM circle: the built-in taught loop (20 s at 500 Hz), fitted with 30 kernels per joint at 100 Hz as the
  demo does, checked against the WAM's gate (URDF limits, default acceleration limit and margin);
* the via-point reach of Fig. 4: the 10-DoF planar arm's 0.5 s minimum-jerk demonstration from zero to
  pi/11 rad per joint, 10 kernels.  A planar arm has no data sheet; its gate uses +-pi rad, 10 rad/s and
  200 rad/s^2 (above the demonstration's 1.07 rad/s and 6.9 rad/s^2).

    .venv/bin/python benchmarks/bench_generalisation.py [--out output/bench]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import platform
import sys
from pathlib import Path

import numpy as np

try:
    import dmp_learning  # noqa: F401
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dmp_learning.core.demonstration import fit_recording  # noqa: E402
from dmp_learning.core.dmp import Dmp  # noqa: E402
from dmp_learning.robot.model import load_robot  # noqa: E402
from dmp_learning.robot.teach import circle_demonstration  # noqa: E402
from dmp_learning.runtime import safety  # noqa: E402
from dmp_learning.tasks.viapoint import ViaPointTask  # noqa: E402
from dmp_learning.tools.experiments.generalisation import measure, table  # noqa: E402


def models():
    arm = load_robot("wam7")
    t, q = circle_demonstration(arm)
    circle = fit_recording(t, q, n_basis=30, rate=100.0, joint_names=list(arm.joint_names)).dmp
    task = ViaPointTask()
    t, y, yd, ydd = task.demonstration()
    reach = Dmp.fit(t, y, 10, yd=yd, ydd=ydd)
    n = reach.n_dof
    planar = safety.Limits(tuple(reach.joint_names), np.full(n, -np.pi), np.full(n, np.pi), np.full(n, 10.0),
                           np.full(n, 200.0))
    return [("WAM circle", circle, safety.Limits.from_robot(arm)), ("via-point reach (Fig. 4)", reach, planar)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="output/bench", help="folder for generalisation.md")
    args = parser.parse_args(argv)
    rows = [row for name, dmp, limits in models() for row in measure(name, dmp, limits)]
    text = (f"# Generalisation to new goals\n\n{_dt.date.today()}, {platform.machine()}, Python "
            f"{platform.python_version()}\n\n{table(rows)}\n")
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "generalisation.md").write_text(text)
    print(f"wrote {out / 'generalisation.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
