#!/usr/bin/env python3
"""Speed of dmp_learning's DMP against movement-primitives and pydmps, in one run on one machine.

The two other libraries are installed only for this benchmark (benchmarks/requirements.txt, in the separate
venv ``.venv-bench``, see benchmarks/README.md); a library that is missing is reported as such in the table.

What is measured, on a 7-DoF, 20 s, 500 Hz demonstration (10,001 samples) with 30 kernels per DoF:

* fit: ``Dmp.fit(t, y, n_basis=30)``; movement-primitives ``DMP(...)`` + ``imitate(t, y)``;
  pydmps ``DMPs_discrete(...)`` + ``imitate_path(y.T)``.
* single rollout: ``dmp.rollout()``; ``DMP.open_loop()`` (its default integrator, ``rk4-cython`` when the
  extension is built); ``DMPs_discrete.rollout()``.
* batch of 10 parameter sets (the fitted weights plus Gaussian noise): one ``dmp.rollout(theta)`` call with
  theta of shape (10, 7, 30); 10 sequential ``set_weights`` + ``open_loop`` calls; 10 sequential pydmps
  rollouts with ``w`` replaced.
* reproduction RMS error of the fitted rollout vs the demonstration, on each library's own time grid
  (the demonstration is interpolated at the library's sample times).

Times are medians over repetitions (``time.perf_counter``, garbage collector off during each call, one
untimed warm-up call first).  Usage::

    .venv-bench/bin/python benchmarks/bench_dmp.py [--out output/bench] [--budget 4] [--profile]
"""
from __future__ import annotations

import argparse
import cProfile
import datetime as _dt
import gc
import io
import os
import platform
import pstats
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

try:
    from dmp_learning.core.dmp import Dmp
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from dmp_learning.core.dmp import Dmp

N_DOF = 7
DURATION = 20.0
RATE = 500.0
N_BASIS = 30
BATCH = 10
NOISE = 0.1          # batch perturbation: this fraction of the std of the fitted weights

TARGETS = {"rollout": 50.0, "batch": 200.0, "fit": 10.0}
MP = "movement-primitives"
PYDMPS = "pydmps"


# ---------------------------------------------------------------------------------------------------------------
def demonstration(n_dof=N_DOF, duration=DURATION, rate=RATE, seed=0):
    """A smooth joint trajectory that starts and ends at rest, with 2-4 oscillations per joint.

    ``y_j = y0_j + (g_j - y0_j) mj(s) + A_j w(s) sin(2 pi k_j s)``, ``s = t / duration``, with ``mj`` the
    minimum-jerk profile and ``w = 64 (s (1 - s))^3``: position, velocity and acceleration of the oscillation
    vanish at both ends, so the demonstration starts and ends at rest.  Start and goal differ on every joint
    (pydmps scales its forcing term by ``g - y0``).
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate)) + 1
    t = np.linspace(0.0, duration, n)
    s = (t / duration)[:, None]
    y0 = rng.uniform(-1.0, 1.0, n_dof)
    goal = y0 + rng.choice([-1.0, 1.0], n_dof) * rng.uniform(0.3, 0.8, n_dof)
    k = rng.integers(2, 5, n_dof)                   # oscillations per joint
    amp = rng.uniform(0.15, 0.4, n_dof)
    phase = rng.uniform(0.0, 2 * np.pi, n_dof)
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    window = 64.0 * (s * (1.0 - s)) ** 3
    y = y0 + (goal - y0) * mj + amp * window * (np.sin(2 * np.pi * k * s + phase) - np.sin(phase))
    return t, y


def rms(t_demo, y_demo, t_lib, y_lib):
    """RMS error over all samples and joints, and the worst joint's RMS, on the library's time grid."""
    t_lib = np.asarray(t_lib, dtype=float)
    y_lib = np.asarray(y_lib, dtype=float)
    inside = (t_lib >= t_demo[0] - 1e-9) & (t_lib <= t_demo[-1] + 1e-9)
    t_lib, y_lib = t_lib[inside], y_lib[inside]
    ref = np.column_stack([np.interp(t_lib, t_demo, y_demo[:, j]) for j in range(y_demo.shape[1])])
    err = y_lib - ref
    return float(np.sqrt(np.mean(err**2))), float(np.sqrt(np.mean(err**2, axis=0)).max())


def measure(fn, budget, min_reps=3, max_reps=200, setup=None):
    """Median wall time (s) of ``fn()`` and the number of timed calls, after one untimed warm-up call.

    Repeats until ``budget`` seconds of timed calls have accumulated (at least ``min_reps``, at most
    ``max_reps``).  ``setup()``, if given, runs untimed before each call and its result is passed to ``fn``.
    """
    arg = setup() if setup else None
    fn(arg) if setup else fn()
    times = []
    while len(times) < min_reps or (sum(times) < budget and len(times) < max_reps):
        arg = setup() if setup else None
        gc.collect()
        gc.disable()
        try:
            start = time.perf_counter()
            fn(arg) if setup else fn()
            times.append(time.perf_counter() - start)
        finally:
            gc.enable()
    return statistics.median(times), len(times)


# ---------------------------------------------------------------------------------------------------------------
class Result:
    def __init__(self, name):
        self.name = name
        self.version = "-"
        self.status = "ok"          # or a reason why it was not measured
        self.times = {}             # key -> (median s, reps)
        self.rms = None             # (overall, worst joint)
        self.samples = None
        self.notes = []


def bench_ours(t, y, budget, rng):
    res = Result("dmp_learning (ours)")
    res.version = _version("dmp_learning")
    res.times["fit"] = measure(lambda: Dmp.fit(t, y, n_basis=N_BASIS), budget, min_reps=10)
    dmp = Dmp.fit(t, y, n_basis=N_BASIS)
    # Cold: the first rollout of a freshly fitted Dmp builds and caches its kernel matrix.
    res.times["rollout_cold"] = measure(lambda d: d.rollout(), budget, min_reps=10,
                                        setup=lambda: Dmp.fit(t, y, n_basis=N_BASIS))
    res.times["rollout"] = measure(dmp.rollout, budget, min_reps=20)
    thetas = dmp.theta + NOISE * np.std(dmp.theta) * rng.standard_normal((BATCH,) + dmp.theta.shape)
    res.times["batch"] = measure(lambda: dmp.rollout(thetas), budget, min_reps=20)
    y_r, _, _ = dmp.rollout()
    yb, _, _ = dmp.rollout(thetas)
    if yb.shape != (BATCH,) + y.shape:
        raise RuntimeError(f"batch rollout has shape {yb.shape}, expected {(BATCH,) + y.shape}")
    res.rms = rms(t, y, t[0] + dmp.times(), y_r)
    res.samples = y_r.shape[0]
    res.notes.append(f"batch: one `rollout(theta)` call, theta shape {thetas.shape}")
    return res, dmp, thetas


def bench_mp(t, y, budget, rng):
    res = Result(MP)
    try:
        from movement_primitives.dmp import DMP
        from movement_primitives.dmp import _dmp as mp_dmp
    except Exception as exc:  # noqa: BLE001 - any import failure means "not measured"
        return _missing(res, exc)
    res.version = _version("movement-primitives")
    step = mp_dmp.DEFAULT_DMP_STEP_FUNCTION
    res.notes.append(f"`DMP(n_dims={y.shape[1]}, execution_time={DURATION:g}, dt={1 / RATE:g}, "
                     f"n_weights_per_dim={N_BASIS})`, default int_dt and integrator (`{step}`)")

    def make():
        return DMP(n_dims=y.shape[1], execution_time=DURATION, dt=1.0 / RATE, n_weights_per_dim=N_BASIS)

    def fit():
        d = make()
        d.imitate(t, y)
        return d

    res.times["fit"] = measure(fit, budget, min_reps=5)
    dmp = fit()
    res.times["rollout"] = measure(dmp.open_loop, budget, min_reps=3, max_reps=20)
    t_r, y_r = dmp.open_loop()
    res.rms = rms(t, y, t_r, y_r)
    res.samples = len(t_r)
    w0 = dmp.get_weights().copy()
    weights = w0 + NOISE * np.std(w0) * rng.standard_normal((BATCH, w0.size))

    def batch():
        out = []
        for w in weights:
            dmp.set_weights(w)
            out.append(dmp.open_loop()[1])
        return out

    res.times["batch"] = measure(batch, budget, min_reps=3, max_reps=10)
    dmp.set_weights(w0)
    res.notes.append("batch: 10 sequential `set_weights(w)` + `open_loop()` calls")
    return res


def bench_pydmps(t, y, budget, rng):
    res = Result(PYDMPS)
    try:
        from pydmps.dmp_discrete import DMPs_discrete
    except Exception as exc:  # noqa: BLE001
        return _missing(res, exc)
    res.version = _version("pydmps")
    n = t.size
    # pydmps runs its discrete DMP in unit time (canonical run_time = 1): a step of 1/(N-1) of it is one
    # 1/500 s sample of the 20 s movement, so fit and rollout use the demonstration's own resolution.
    dt = 1.0 / (n - 1)
    steps = n - 1                   # rollout() records the state *after* each step: times dt .. 1
    res.notes.append(f"`DMPs_discrete(n_dmps={y.shape[1]}, n_bfs={N_BASIS}, dt=1/{n - 1})` in unit time, "
                     f"`rollout(timesteps={steps})`, samples at k*dt*{DURATION:g} s, k = 1..{steps}")

    def fit():
        d = DMPs_discrete(n_dmps=y.shape[1], n_bfs=N_BASIS, dt=dt)
        d.imitate_path(y_des=y.T.copy())
        return d

    res.times["fit"] = measure(fit, budget, min_reps=3, max_reps=10)
    dmp = fit()
    res.times["rollout"] = measure(lambda: dmp.rollout(timesteps=steps), budget, min_reps=3, max_reps=10)
    y_r, _, _ = dmp.rollout(timesteps=steps)
    t_r = t[0] + np.arange(1, steps + 1) * dt * DURATION
    res.rms = rms(t, y, t_r, y_r)
    res.samples = y_r.shape[0]
    w0 = dmp.w.copy()
    weights = w0 + NOISE * np.std(w0) * rng.standard_normal((BATCH,) + w0.shape)

    def batch():
        out = []
        for w in weights:
            dmp.w = w
            out.append(dmp.rollout(timesteps=steps)[0].copy())
        return out

    res.times["batch"] = measure(batch, budget, min_reps=1, max_reps=5)
    dmp.w = w0
    res.notes.append("batch: 10 sequential rollouts with `w` replaced")
    return res


def safe(name, bench, *args):
    """Run one library's benchmark; a library that fails is reported, never crashes the script."""
    try:
        return bench(*args)
    except Exception as exc:  # noqa: BLE001
        res = Result(name)
        res.version = _version(name)
        res.status = "failed"
        res.notes.append(f"failed: `{type(exc).__name__}: {exc}`")
        return res


def _missing(res, exc):
    res.status = "not installed"
    res.notes.append(f"not installed (`{type(exc).__name__}: {exc}`): run with a Python that has "
                     "benchmarks/requirements.txt installed, e.g. `.venv-bench/bin/python` (benchmarks/README.md)")
    return res


# ---------------------------------------------------------------------------------------------------------------
def _version(dist):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "-"


def _thread_env():
    names = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_CORETYPE")
    env = ", ".join(f"{n}={os.environ[n]}" for n in names if n in os.environ)
    return f"BLAS threads from the environment: {env}" if env else "no BLAS thread variables set"


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit():
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "-"
    except (OSError, subprocess.SubprocessError):
        return "-"


def fmt_ms(entry):
    if entry is None:
        return "-"
    sec, reps = entry
    ms = sec * 1e3
    value = f"{ms:.3f}" if ms < 1 else f"{ms:.2f}" if ms < 100 else f"{ms:.0f}"
    return f"{value} (n={reps})"


def ratio(theirs, ours):
    if theirs is None or ours is None:
        return None
    return theirs[0] / ours[0]


def report(results, ours, t, y, args, wall):
    import scipy
    libs = {r.name: r for r in results}
    mp, pd = libs[MP], libs[PYDMPS]
    lines = [
        "# DMP benchmark: dmp_learning vs movement-primitives vs pydmps",
        "",
        f"- Date: {_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')}",
        f"- CPU: {cpu_model()} (`platform.processor()`: `{platform.processor() or '-'}`), "
        f"{os.cpu_count()} logical cores, {platform.system()} {platform.release()} {platform.machine()}",
        f"- Python {platform.python_version()} ({sys.executable}); numpy {np.__version__}, scipy "
        f"{scipy.__version__}; dmp_learning {ours.version} (git {git_commit()}), "
        f"movement-primitives {mp.version}, pydmps {pd.version}",
        f"- Threads: {_thread_env()}; load average before the run {args.load[0]:.2f} (1 min), "
        f"{args.load[1]:.2f} (5 min)",
        f"- Demonstration: {y.shape[1]} DoF, {DURATION:g} s at {RATE:g} Hz ({t.size:,} samples), smooth, "
        f"at rest at both ends, 2-4 oscillations per joint; {N_BASIS} kernels per DoF; batch = {BATCH} "
        f"parameter sets (fitted weights + N(0, ({NOISE:g} std)^2) noise)",
        f"- Times: median wall time in ms of n calls (`time.perf_counter`, gc off during a call, one warm-up "
        f"call first, about {args.budget:g} s of timed calls per cell); whole run {wall:.0f} s",
        "",
        "## Per library",
        "",
        "| library | version | fit (ms) | rollout (ms) | batch of 10 (ms) | RMS error vs demo (rad) | "
        "worst joint RMS (rad) | rollout samples |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in results:
        if r.status != "ok":
            lines.append(f"| {r.name} | {r.version} | {r.status} | - | - | - | - | - |")
            continue
        lines.append(f"| {r.name} | {r.version} | {fmt_ms(r.times.get('fit'))} | {fmt_ms(r.times.get('rollout'))} "
                     f"| {fmt_ms(r.times.get('batch'))} | {r.rms[0]:.2e} | {r.rms[1]:.2e} | {r.samples:,} |")
    lines += ["", f"Ours, first rollout of a freshly fitted Dmp (builds its kernel-matrix cache): "
                  f"{fmt_ms(ours.times.get('rollout_cold'))} ms.", ""]
    for r in results:
        for note in r.notes:
            lines.append(f"- {r.name}: {note}")
    lines += [
        "",
        "## Speed-up of ours (their time / our time)",
        "",
        "| comparison | ours (ms) | theirs (ms) | speed-up | target | met |",
        "| --- | ---: | ---: | ---: | ---: | :---: |",
    ]
    rows = [
        ("single rollout vs movement-primitives `open_loop`", "rollout", mp, "rollout", TARGETS["rollout"]),
        ("batch of 10 (one call) vs 10 sequential `open_loop`", "batch", mp, "batch", TARGETS["batch"]),
        ("fit vs movement-primitives `imitate`", "fit", mp, "fit", TARGETS["fit"]),
        ("cold single rollout vs movement-primitives `open_loop`", "rollout_cold", mp, "rollout", None),
        ("single rollout vs pydmps `rollout`", "rollout", pd, "rollout", None),
        ("batch of 10 (one call) vs 10 sequential pydmps rollouts", "batch", pd, "batch", None),
        ("fit vs pydmps `imitate_path`", "fit", pd, "fit", None),
    ]
    verdicts = []
    for label, ours_key, lib, lib_key, target in rows:
        mine = ours.times.get(ours_key)
        theirs = lib.times.get(lib_key) if lib.status == "ok" else None
        r = ratio(theirs, mine)
        if r is None:
            met = "not measured" if target else "-"
            cell = f"n/a ({lib.status})" if lib.status != "ok" else "n/a"
        else:
            met = ("yes" if r >= target else "**no**") if target else "-"
            cell = f"{r:,.1f}x"
        if target:
            verdicts.append((label, met))
        lines.append(f"| {label} | {fmt_ms(mine)} | {fmt_ms(theirs)} | {cell} | "
                     f"{f'>= {target:g}x' if target else '-'} | {met} |")
    lines += ["", "Targets met: " + ", ".join(f"{label}: {met}" for label, met in verdicts), ""]
    return "\n".join(lines)


def profile_ours(dmp, thetas, path):
    """cProfile of our single and batch rollouts (cumulative time), written next to the table."""
    buf = io.StringIO()
    for label, fn, reps in (("single rollout", dmp.rollout, 200), ("batch of 10", lambda: dmp.rollout(thetas), 50)):
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(reps):
            fn()
        prof.disable()
        buf.write(f"## {label}: {reps} calls\n\n```\n")
        pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(25)
        buf.write("```\n\n")
    path.write_text(buf.getvalue())
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("output/bench"),
                        help="directory for dmp.md (default: output/bench)")
    parser.add_argument("--budget", type=float, default=4.0,
                        help="seconds of timed calls per measurement, at least the minimum repetitions "
                             "(default: 4)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the demonstration and the batch noise")
    parser.add_argument("--profile", action="store_true",
                        help="also write a cProfile of our rollouts to DIR/dmp_profile.txt")
    args = parser.parse_args(argv)
    if not args.budget > 0:
        parser.error("--budget must be positive")

    args.load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    start = time.perf_counter()
    t, y = demonstration(seed=args.seed)
    rng = np.random.default_rng(args.seed + 1)
    ours, dmp, thetas = bench_ours(t, y, args.budget, rng)
    results = [ours, safe(MP, bench_mp, t, y, args.budget, rng), safe(PYDMPS, bench_pydmps, t, y, args.budget, rng)]
    text = report(results, ours, t, y, args, time.perf_counter() - start)
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / "dmp.md"
    out.write_text(text)
    print(text)
    print(f"written to {out}")
    if args.profile:
        print(f"profile written to {profile_ours(dmp, thetas, args.out / 'dmp_profile.txt')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
