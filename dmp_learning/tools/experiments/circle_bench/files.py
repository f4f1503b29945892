"""The circle benchmark's files: ``circle.csv`` (every run's curves) and reading it back, ``circle_stats.csv``
(median and quartiles per update), the pictures and ``circle.md``."""
from __future__ import annotations

import csv
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from ....runtime.summary import markdown_table, plot_curves
from ..report import curve_stats, plot_lines
from .specification import RunResult, RunSpec, group_label, paper_specs
from .statistics import best_fixed_level, groups_of, stack
from .tables import (CLAIM_HEADER, DISCONTINUITY_HEADER, DISCONTINUITY_NOTE, MISMATCH_HEADER, SUMMARY_HEADER,
                     claim_rows, discontinuity_rows, eta_guide, eta_header, eta_rows, mismatch_rows, summary_rows)
from .task import circle_setup, mismatch_friction

RUNS_COLUMNS = ["variant", "eta", "plant", "rep", "update", "cost", "r", "rms_mm"]
STATS_COLUMNS = ["variant", "eta", "plant", "update", "n", "cost_median", "cost_q1", "cost_q3", "cost_iqr",
                 "rms_mm_median", "rms_mm_q1", "rms_mm_q3", "r_median", "r_min", "r_max"]


def _eta_text(eta):
    return "" if eta is None else f"{eta:g}"


def _plant_text(mismatch):
    return "mismatch" if mismatch else "nominal"


def write_runs_csv(results, path):
    """``circle.csv``: one row per run and update: variant, eta, plant, rep, update, cost, r, rms_mm."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(RUNS_COLUMNS)
        for spec, res in results.items():
            for u in range(res.costs.size):
                w.writerow([spec.variant, _eta_text(spec.eta), _plant_text(spec.mismatch), spec.rep, u,
                            repr(float(res.costs[u])), "" if not np.isfinite(res.dims[u]) else int(res.dims[u]),
                            repr(float(res.rms_mm[u]))])
    return path


def read_runs_csv(path):
    """The runs of a ``circle.csv`` (:func:`write_runs_csv`) as {RunSpec: RunResult}, in the file's order (run
    times and refused rollouts are not in the file: NaN and 0)."""
    curves = {}
    try:
        fh = open(path, newline="")
    except OSError as exc:
        raise ValueError(f"report-from: cannot read {path}: {exc.strerror}") from None
    with fh:
        for row in csv.DictReader(fh):
            try:
                spec = RunSpec(row["variant"], int(row["rep"]), float(row["eta"]) if row["eta"] else None,
                               row["plant"] == "mismatch")
                values = (float(row["cost"]), float(row["r"]) if row["r"] else np.nan, float(row["rms_mm"]))
                curves.setdefault(spec, {})[int(row["update"])] = values
            except (KeyError, ValueError) as exc:
                raise ValueError(f"{path}: not a circle.csv of dmp-learning bench circle (columns "
                                 f"{', '.join(RUNS_COLUMNS)}): {exc}") from None
    out = {}
    for spec, by_update in curves.items():
        arr = np.full((max(by_update) + 1, 3), np.nan)
        for u, values in by_update.items():
            arr[u] = values
        out[spec] = RunResult(spec, arr[:, 0], arr[:, 1], arr[:, 2])
    return out


def settings_of(results, base):
    """``base`` (CircleSettings) with the variants, eta sweep, mismatched plant, reps and updates the results
    hold, so that :func:`write_results` reports what was run."""
    eta0 = base.default_eta
    nominal = [spec for spec in results if not spec.mismatch]
    variants = tuple(dict.fromkeys(spec.variant for spec in nominal
                                   if spec.eta is None or np.isclose(spec.eta, eta0)))
    sweep = tuple(sorted({spec.eta for spec in nominal if spec.variant == "cmu" and spec.eta is not None}))
    mism = tuple(dict.fromkeys(spec.variant for spec in results if spec.mismatch))
    swept = any(not np.isclose(eta, eta0) for eta in sweep)      # plain cmu at another eta than the default
    return replace(base, variants=variants, eta_sweep=sweep if swept else (), mismatch=bool(mism),
                   mismatch_variants=mism or base.mismatch_variants,
                   reps=max(spec.rep for spec in results) + 1,
                   updates=max(r.costs.size for r in results.values()) - 1)


def write_stats_csv(groups, path):
    """``circle_stats.csv``: per group and update, the median and quartiles over the reps of the cost and of the
    wrist's RMS distance (mm), and the median and range of r."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(STATS_COLUMNS)
        for group, runs in groups.items():
            c, mm, dims = curve_stats(stack(runs, "costs")), curve_stats(stack(runs, "rms_mm")), stack(runs, "dims")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                r_med, r_min, r_max = np.nanmedian(dims, 0), np.nanmin(dims, 0), np.nanmax(dims, 0)
            for u in range(dims.shape[1]):
                w.writerow([group.variant, _eta_text(group.eta), _plant_text(group.mismatch), u, int(c.n[u])]
                           + [repr(float(x)) for x in (c.median[u], c.q1[u], c.q3[u], c.iqr[u],
                                                       mm.median[u], mm.q1[u], mm.q3[u])]
                           + [f"{x:g}" for x in (r_med[u], r_min[u], r_max[u])])
    return path


def _curves(groups, keys, default_eta, field="costs"):
    """{label: (reps, updates + 1) array} of the groups ``keys``; ``nominal`` marks the nominal plant's groups
    where both plants are drawn."""
    both = len({k.mismatch for k in keys}) > 1
    return {group_label(g, default_eta) + (" nominal" if both and not g.mismatch else ""): stack(groups[g], field)
            for g in keys if g in groups}


def write_results(results, s, out, elapsed=float("nan"), jobs=1, echo=print, paper_seconds=float("nan"),
                  source=None):
    """CSV files, pictures and ``circle.md`` of a finished benchmark; returns the Markdown text.

    ``paper_seconds``: the wall time until the paper's runs were in, when the benchmark ran more than them;
    ``source``: the ``circle.csv`` the results were read back from (:func:`read_runs_csv`), if they were."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    eta0 = s.default_eta
    groups = groups_of(results)
    write_runs_csv(results, out / "circle.csv")
    write_stats_csv(groups, out / "circle_stats.csv")
    nominal = [g for g in groups if not g.mismatch and (g.eta is None or np.isclose(g.eta, eta0))]
    pictures = []

    def picture(name, curves, title, **kw):
        if curves:
            plot_curves(curves, out / name, title, **kw)
            pictures.append(name)
        return name

    reps = max((len(r) for r in groups.values()), default=0)
    rates = f"{reps} reps, {s.optimizer}, {s.sim_rate:g} Hz"
    picture("circle.png", _curves(groups, nominal, eta0), f"WAM circle task ({rates})")
    picture("circle_mm.png", _curves(groups, nominal, eta0, "rms_mm"), f"WAM circle task ({rates})",
            ylabel="RMS wrist distance from the targets (mm)")
    mis = [g for g in groups if g.mismatch]
    mis_keys = [k for g in mis for k in (g.on_nominal_plant(), g)]
    picture("circle_mismatch.png", _curves(groups, mis_keys, eta0, "rms_mm"),
            f"Mismatched plant: {s.payload:g} kg payload and viscous friction ({rates})",
            ylabel="RMS wrist distance from the targets (mm)")
    sweep = (sorted((g for g in groups if g.variant == "cmu" and not g.mismatch), key=lambda g: g.eta)
             if s.eta_sweep else [])
    if sweep:
        picture("circle_eta.png", {f"eta={g.eta:g}": stack(groups[g], "costs") for g in sweep},
                f"CMU threshold eta ({rates})")
        plot_lines({f"eta={g.eta:g}": curve_stats(stack(groups[g], "dims")).median for g in sweep},
                   out / "circle_eta_r.png", f"CMU: coordination dimension r over updates ({reps} reps)",
                   "median r", steps=True)
        pictures.append("circle_eta_r.png")

    level, level_variant = best_fixed_level(groups)
    times = np.array([r.seconds for r in results.values()], dtype=float)
    unexecuted = sum(r.unexecuted for r in results.values())
    stalled = [f"{group_label(spec.group, eta0)} rep {spec.rep}" for spec, r in results.items() if r.stalled]
    timing = (f"{elapsed / 60:.1f} min on {jobs} processes, {np.nanmean(times):.0f} s of a process per run (mean; "
              f"{s.together} runs at a time share a process)" if source is None else
              f"report rebuilt from {source} (which holds no run times or refused rollouts)")
    head = (f"WAM circle task: {len(results)} runs of {s.updates} updates x {s.rollouts} rollouts (+ the noise-free "
            f"one), variance {s.variance:g}, {s.optimizer}, CMU eta {eta0:g}, off_span {s.off_span}, simulator "
            f"{s.sim_rate:g} Hz, DMP grid {s.rate:g} Hz; {timing}"
            + (f"; the paper's protocol ({len([sp for sp in results if sp in set(paper_specs(s))])} runs) "
               f"was done after {paper_seconds / 60:.1f} min" if np.isfinite(paper_seconds) else "")
            + (f"; {unexecuted} rollouts refused or failed" if unexecuted else "")
            + (f"; stalled: {', '.join(stalled)}" if stalled else ""))
    mm_note = ("mm: RMS distance of the noise-free rollout's executed wrist path from the task's time-indexed "
               "circle targets (CircleTask.tracking_error), median [quartiles] over the reps.")
    sections = [f"# {head}", mm_note,
                "## All runs\n\n" + markdown_table(SUMMARY_HEADER, summary_rows(groups, eta0))
                + (f"\n\nBest fixed-r final median cost: {level:.4g} ({level_variant})." if level_variant else "")]
    claims = claim_rows(groups, eta0)
    if claims:
        sections.append("## The paper's claims (one value per run; verdicts on Holm's adjustment over the table)\n\n"
                        + markdown_table(CLAIM_HEADER, claims))
    disc = discontinuity_rows(groups, eta0)
    if disc:
        sections.append("## CMU's discontinuities (relative change of the noise-free cost, c[u] / c[u-1] - 1)\n\n"
                        + DISCONTINUITY_NOTE + "\n\n" + markdown_table(DISCONTINUITY_HEADER, disc))
    if mis:
        b = ", ".join(f"{x:.2g}" for x in mismatch_friction(circle_setup(s.rate).robot, s.friction_share))
        sections.append(f"## Mismatched plant: {s.payload:g} kg at the wrist and viscous friction ({b}) N m s/rad "
                        f"({100 * s.friction_share:g} % of each joint's continuous torque per rad/s), unknown to the "
                        f"controller\n\n" + markdown_table(MISMATCH_HEADER, mismatch_rows(groups, eta0)))
    eta = eta_rows(groups, s) if sweep else []
    if eta:
        finals = {eta_text: float(final) for eta_text, _reps, final, *_ in eta}   # as the table prints them
        sections.append("## CMU threshold eta\n\n" + markdown_table(eta_header(s.updates), eta)
                        + f"\n\nLowest final median cost at eta = {min(finals, key=finals.get)}.  " + eta_guide(s))
    sections.append("Files: `circle.csv` (every run's curves), `circle_stats.csv` (median and quartiles per "
                    "update), " + ", ".join(f"![{p}]({p})" for p in pictures))
    text = "\n\n".join(sections) + "\n"
    (out / "circle.md").write_text(text)
    echo(text)
    return text


def report(csv_path, base, out, echo=print):
    """Rebuild the tables and pictures of a finished benchmark from its ``circle.csv`` into ``out`` (e.g. after
    the analysis changed); ``base`` gives what the file does not hold (rollouts, variance, rates, CMU's eta)."""
    results = read_runs_csv(csv_path)
    if not results:
        raise ValueError(f"{csv_path}: no runs in it")
    write_results(results, settings_of(results, base), out, echo=echo, source=str(csv_path))
    return results
