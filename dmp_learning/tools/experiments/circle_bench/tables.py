"""The rows of ``circle.md``'s tables: every group of runs, the paper's claims, CMU's discontinuities, the
mismatched plant and the eta sweep; costs beside the wrist's RMS distance (mm) from the circle targets."""
from __future__ import annotations

import numpy as np

from ..report import (curve_stats, finite_median, first_reaching, format_number, format_p, format_percent,
                      format_quartiles)
from .specification import ALPHA, RunGroup, group_label, uses_cmu
from .statistics import CONTROL, best_fixed_level, claim_tests, discontinuities, drop_updates, stack
from .task import circle_setup


def claim_rows(groups, default_eta):
    """Rows of the claims table (:func:`claim_tests`, formatted)."""
    rows = []
    for c in claim_tests(groups, default_eta):
        med = format_percent if c.percent else format_number
        rows.append([c.claim, c.test, med(c.med_a), c.mm_a, med(c.med_b), c.mm_b, format_number(c.statistic, "g"),
                     format_p(c.p), format_p(c.p_holm), c.verdict])
    return rows


CLAIM_HEADER = ("claim (paper, Sec. IV-B)", "test (one value per run)", "A: median", "A: final mm", "B: median",
                "B: final mm", "statistic", "p", "p (Holm)", f"verdict at alpha = {ALPHA:g} on the Holm p")


def drops_text(runs):
    """``6@3, 5@12, 4@40``: median update at which r first fell to each value, over the reps where it did."""
    per = {}
    for r in runs:
        for u in drop_updates(r.dims):
            per.setdefault(int(r.dims[u]), []).append(u)
    return ", ".join(f"{k}@{np.median(v):g}" + (f" ({len(v)}/{len(runs)})" if len(v) < len(runs) else "")
                     for k, v in sorted(per.items(), reverse=True)) or "-"


def summary_rows(groups, default_eta):
    """One row per group of runs: costs with the wrist's RMS distance (mm) beside each, r, and the updates the
    median curve needs to reach the best fixed-r final median cost."""
    level, _ = best_fixed_level(groups)
    rows = []
    for group, runs in groups.items():
        costs, mm, dims = stack(runs, "costs"), stack(runs, "rms_mm"), stack(runs, "dims")
        st = curve_stats(costs)
        reach = first_reaching(st.median, level) if np.isfinite(level) else None
        per_rep = [first_reaching(c, level) for c in costs] if np.isfinite(level) else []
        hit = [u for u in per_rep if u is not None]
        rows.append((group_label(group, default_eta), "mismatch" if group.mismatch else "nominal", str(len(runs)),
                     f"{finite_median(costs[:, 0]):.4g}", format_quartiles(mm[:, 0]), f"{st.median[-1]:.4g}",
                     f"{st.iqr[-1]:.3g}", format_quartiles(mm[:, -1]), f"{finite_median(dims[:, -1]):g}",
                     "-" if reach is None else str(reach),
                     f"{np.median(hit):g} ({len(hit)}/{len(runs)})" if hit else f"- (0/{len(runs)})",
                     drops_text(runs) if uses_cmu(group.variant) else "-"))
    return rows


SUMMARY_HEADER = ("run", "plant", "reps", "initial cost", "initial mm", "final cost (median)", "final IQR",
                  "final mm", "final r", "median curve reaches best fixed-r final at update",
                  "per rep (reps reaching)", "CMU: r fell to k at update (median)")


def discontinuity_rows(groups, default_eta):
    """One row per CMU group: its drops' cost changes described, and the two per-run tests (p unadjusted) against
    the :data:`CONTROL` runs of the same plant."""
    rows = []
    pct = format_percent
    for group, runs in groups.items():
        if not uses_cmu(group.variant):
            continue
        d = discontinuities(runs, groups.get(RunGroup(CONTROL, None, group.mismatch), []))
        big = np.nanpercentile(np.abs(d.elsewhere), 95) if np.isfinite(d.elsewhere).any() else np.nan
        above = int(np.sum(d.at_drops > big)) if np.isfinite(big) else 0
        paired = d.control_test is not None
        rows.append((group_label(group, default_eta), str(d.n_drops), f"{d.per_run.size}/{len(runs)}",
                     pct(finite_median(d.at_drops)), pct(finite_median(d.per_run)),
                     pct(finite_median(np.abs(d.elsewhere))), pct(finite_median(d.elsewhere)),
                     pct(finite_median(d.same_update)), f"{above}/{d.n_drops}",
                     f"{finite_median(d.recovery):g}" if d.n_drops else "-",
                     f"{int(np.sum(~np.isfinite(d.recovery)))}", format_p(d.jump_test.p),
                     f"{len(d.pairs)}" if paired else "-", pct(finite_median(d.control)) if paired else "-",
                     format_p(d.control_test.p) if paired else "-"))
    return rows


DISCONTINUITY_HEADER = ("run", "drops (all reps)", "runs with a drop",
                        "median change in the update after a drop (all drops)",
                        "median over runs of a run's mean change after its drops",
                        "median abs. change at other updates", "median change at other updates",
                        "median change at the drops' updates in reps without a drop there",
                        "drops above the 95th pct of abs. other changes", "median updates to recover",
                        "drops never recovered", "sign-test p: the cost rises after a drop (one-sided, per run)",
                        f"pairs with {CONTROL} (same rep)",
                        f"median over pairs of the {CONTROL} run's mean change at the same updates",
                        f"signed-rank p: the cost falls less than {CONTROL}'s (one-sided, per pair)")


DISCONTINUITY_NOTE = (
    "The tests take one value per run, a run's mean change in the updates right after its drops (a run's updates "
    "are not independent samples; its drops share the run's level).  The sign test asks whether the cost jumps up "
    "after a drop (that value above zero in more runs than chance gives); the signed-rank test whether the cost "
    f"falls less than in the {CONTROL} run of the same repetition at the same updates (the two runs share no random "
    "number: the pairing only matches the updates).  p unadjusted; the claims table adjusts plain cmu's.")


def mismatch_rows(groups, default_eta):
    """Cost and wrist distance (mm) before and after learning, on the nominal and the mismatched plant."""
    rows = []
    for group in groups:
        if not group.mismatch:
            continue
        for plant, key in (("nominal", group.on_nominal_plant()), ("mismatch", group)):
            if key not in groups:
                continue
            costs, mm = stack(groups[key], "costs"), stack(groups[key], "rms_mm")
            rows.append((group.variant, plant, str(len(groups[key])), f"{finite_median(costs[:, 0]):.4g}",
                         f"{finite_median(costs[:, -1]):.4g}", format_quartiles(mm[:, 0]),
                         format_quartiles(mm[:, -1]), format_percent(finite_median(mm[:, -1] / mm[:, 0] - 1.0))))
    return rows


MISMATCH_HEADER = ("variant", "plant", "reps", "initial cost", "final cost", "mm before learning",
                   "mm after learning", "change of mm (median)")


def checkpoints(updates):
    return sorted({0, updates // 8, updates // 4, updates // 2, (3 * updates) // 4, updates})


def eta_guide(s):
    """Where eta acts: CMU drops a column while sigma_1 / sigma_r of the filtered excitation exceeds eta, and that
    starts as the demonstration's forcing term, whose ratios the text gives."""
    from ....core.coordination import pca

    dmp = circle_setup(s.rate).dmp
    _, sigma = pca(dmp.forcing().T, dmp.n_dof)
    ratios = ", ".join(f"{sigma[0] / x:.3g}" for x in sigma)
    return (f"CMU drops a column while sigma_1 / sigma_r > eta; for the demonstration's forcing term (where the "
            f"filtered excitation starts) sigma_1 / sigma_k for k = 1..{dmp.n_dof} is {ratios}, so an eta between "
            f"the k-th and the (k+1)-th value first settles near r = k.")


def swept_etas(groups):
    """The CMU thresholds plain ``cmu`` ran with on the nominal plant, in increasing order."""
    return sorted({g.eta for g in groups if g.variant == "cmu" and not g.mismatch and g.eta is not None})


def eta_rows(groups, s):
    """Per CMU threshold: final cost and mm, final r, median r at a few updates, when r fell."""
    rows = []
    for eta in swept_etas(groups):
        runs = groups[RunGroup("cmu", eta)]
        costs, dims = stack(runs, "costs"), stack(runs, "dims")
        st = curve_stats(costs)
        r_med = curve_stats(dims).median
        rows.append((f"{eta:g}", str(len(runs)), f"{st.median[-1]:.4g}", f"{st.iqr[-1]:.3g}",
                     format_quartiles(stack(runs, "rms_mm")[:, -1]),
                     f"{finite_median(dims[:, -1]):g} ({np.nanmin(dims[:, -1]):g}-{np.nanmax(dims[:, -1]):g})",
                     " / ".join(f"{r_med[u]:g}" for u in checkpoints(dims.shape[1] - 1)), drops_text(runs)))
    return rows


def eta_header(updates):
    return ("eta", "reps", "final cost (median)", "final IQR", "final mm", "final r median (range)",
            "median r at updates " + "/".join(str(u) for u in checkpoints(updates)), "r fell to k at update (median)")
