"""The circle benchmark's statistics: runs grouped by :class:`RunGroup`, CMU's cost changes after each DoF drop,
and the tests of the paper's claims (Sec. IV-B), each on one value per run, with Holm's adjustment."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..report import finite_median, format_quartiles, holm, mann_whitney, sign_test, signed_rank
from .specification import ALPHA, RunGroup, parse_variant, uses_cmu

#: The runs CMU's cost changes at a drop are compared with: fixed full rank, CMU's starting point.
CONTROL = "r=7"
#: The paper's claims about Fig. 5 (Sec. IV-B): (claim, variant A, variant B, expected relation of A's costs to B's)
CLAIMS = (("r=4 beats r=7", "r=4", "r=7", "less"),
          ("r=3 hurts (r=3 vs r=4)", "r=3", "r=4", "greater"),
          ("CMU as good as r=4", "cmu", "r=4", "equal"))
#: The paper's claim on CMU's discontinuities (Sec. IV-B: removing a column loses information, a loss of
#: performance the learning quickly recovers from, i.e. the cost jumps up), and the weaker reading that the cost
#: falls less than without CMU at the same update: two claims, two tests.
JUMP_CLAIM = "CMU: the cost jumps up after a DoF drop"
SLOWER_CLAIM = f"CMU: the cost falls less than {CONTROL}'s right after a drop"


def groups_of(results):
    """{RunGroup: [RunResult sorted by rep]} in the order the groups first appear."""
    out = {}
    for spec in results:
        out.setdefault(spec.group, [])
    for g in out:
        out[g] = sorted((r for spec, r in results.items() if spec.group == g), key=lambda r: r.spec.rep)
    return out


def stack(runs, field):
    return np.array([getattr(r, field) for r in runs], dtype=float)


def relative_changes(costs):
    """``c[u] / c[u-1] - 1`` for u = 1 .. (array of one run's or (reps, U+1) curves)."""
    c = np.asarray(costs, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c[..., 1:] / c[..., :-1] - 1.0


def drop_updates(dims):
    """Updates u whose rollouts have a smaller r than those of update u-1 (CMU removed a column before u)."""
    d = np.asarray(dims, dtype=float)
    return [u for u in range(1, d.size) if d[u] < d[u - 1]]


class Discontinuities(NamedTuple):
    """CMU's cost changes in the update right after each DoF drop.

    Every drop's change is described; the tests take one value per run (``per_run``), as the runs are the
    independent samples and the updates of one run are not (its changes share the run's own level).
    """

    n_drops: int
    at_drops: np.ndarray       # relative cost change c[u]/c[u-1] - 1 at every drop (all reps pooled; described)
    elsewhere: np.ndarray      # the same at every other update of the same runs (described)
    same_update: np.ndarray    # at the drops' update indices, in the reps that did not drop there (described)
    recovery: np.ndarray       # updates after each drop until the cost is back at its pre-drop value (NaN: never)
    per_run: np.ndarray        # per run with a drop: the mean change in the updates right after its drops
    jump_test: object          # RunTest: one-sided sign test of per_run > 0 (the cost jumps up after a drop)
    pairs: np.ndarray = np.zeros((0, 2))  # per run with a control run of its repetition: (its mean change after
    #                                       its drops, the control run's mean change at the same updates)
    control_test: object = None           # RunTest: one-sided signed-rank test of pairs[:, 0] - pairs[:, 1] > 0

    @property
    def control(self):
        """The control runs' mean changes at the drops' updates, one per pair."""
        return self.pairs[:, 1]


def discontinuities(runs, control=()):
    """:class:`Discontinuities` of CMU runs; ``control`` (runs without CMU, e.g. fixed r = 7, where CMU starts)
    gives each CMU run a partner: the control run of the same repetition, whose mean change at the CMU run's
    drop updates is compared with the CMU run's own.  Most drops come in the first updates, where every
    variant's cost falls fastest, so the other updates of the same runs are no fair comparison; the partner's
    change at the same updates is.  The partner shares no random number with the CMU run (``run_seed``):
    the pairing only matches the updates, so under the null hypothesis (a drop changes nothing) the two values
    of a pair are exchangeable and their difference is symmetric about zero, which the signed-rank test needs.
    Updates where either run's cost is NaN are left out of the pair.
    """
    at, elsewhere, same, recovery, per_run, pairs = [], [], [], [], [], []
    drops = [drop_updates(r.dims) for r in runs]
    changes = [relative_changes(r.costs) for r in runs]
    partners = {r.spec.rep: relative_changes(r.costs) for r in control}
    for r, ds, ch in zip(runs, drops, changes):
        for u in range(1, r.costs.size):
            (at if u in ds else elsewhere).append(ch[u - 1])
        for u in ds:
            after = np.flatnonzero(r.costs[u:] <= r.costs[u - 1])
            recovery.append(float(after[0]) if after.size else np.nan)
        mine = ch[np.array(ds, dtype=int) - 1]
        if np.isfinite(mine).any():
            per_run.append(float(np.nanmean(mine)))
        other = partners.get(r.spec.rep)
        if ds and other is not None:
            theirs = np.array([other[u - 1] if u - 1 < other.size else np.nan for u in ds])
            both = np.isfinite(mine) & np.isfinite(theirs)
            if both.any():
                pairs.append((float(mine[both].mean()), float(theirs[both].mean())))
    for u in sorted(set().union(*drops)) if drops else ():
        same += [ch[u - 1] for ds, ch in zip(drops, changes) if u not in ds]
    at, per_run = np.array(at, dtype=float), np.array(per_run, dtype=float)
    pairs = np.array(pairs, dtype=float).reshape(-1, 2)
    return Discontinuities(int(at.size), at, np.array(elsewhere, dtype=float), np.array(same, dtype=float),
                           np.array(recovery, dtype=float), per_run, sign_test(per_run, "greater"), pairs,
                           signed_rank(pairs[:, 0] - pairs[:, 1], "greater") if len(control) else None)


def verdict(relation, med_a, med_b, p, alpha=ALPHA, one_sided=False):
    """Wording of a test result against the claim's expected ``relation`` (less, greater, equal); ``p`` is the
    Holm-adjusted p of the claims table.  A ``one_sided`` test's alternative is the claim's direction, so a
    significant one confirms it; a two-sided one takes the direction from the medians."""
    if not np.isfinite(p):
        return "not tested"
    sig = p < alpha
    if one_sided:
        return "confirmed" if sig else "not significant"
    if relation == "equal":
        if not sig:
            return f"consistent: no significant difference (p >= {alpha:g}; not a proof of equivalence)"
        return "A better than B" if med_a < med_b else "contradicted: A worse than B"
    holds = med_a < med_b if relation == "less" else med_a > med_b
    if not sig:
        return "not significant"
    return "confirmed" if holds else "contradicted (significant the other way)"


class Claim(NamedTuple):
    """One tested claim of the claims table (:func:`claim_tests`)."""

    claim: str
    test: str
    med_a: float
    mm_a: str
    med_b: float
    mm_b: str
    statistic: float
    p: float             # the test's own p (its sidedness is in ``test``)
    p_holm: float        # Holm-adjusted over the table's tests
    verdict: str         # at alpha, on p_holm
    percent: bool        # med_a and med_b are relative cost changes, not costs


class _Tested(NamedTuple):
    """A claim's test before Holm's adjustment over the table: what :class:`Claim` holds up to ``p``, and how the
    verdict reads it."""

    claim: str
    test: str
    med_a: float
    mm_a: str
    med_b: float
    mm_b: str
    statistic: float
    p: float
    relation: str        # less, greater or equal: the claim's expected relation of A to B
    one_sided: bool      # the test's alternative is the claim's direction
    percent: bool


def claim_tests(groups, default_eta, alpha=ALPHA):
    """The paper's claims, each with its own test on one value per run: a two-sided Mann-Whitney U test on the
    final costs for each of :data:`CLAIMS`; for CMU's discontinuities a one-sided sign test that the cost jumps
    up after a drop and a one-sided signed-rank test that it falls less than the :data:`CONTROL` run of the same
    repetition at the same updates (:func:`discontinuities`).  Holm's adjustment runs over every test of the
    table, and the verdicts use the adjusted p."""
    def finals(variant, field="costs"):
        g = RunGroup(variant, default_eta if uses_cmu(variant) else None)
        return stack(groups[g], field)[:, -1] if g in groups else np.array([])

    tested = []
    for claim, a, b, relation in CLAIMS:
        ca, cb = finals(a), finals(b)
        t = mann_whitney(ca, cb)
        tested.append(_Tested(claim, f"{a} vs {b}: two-sided Mann-Whitney U on the final costs (statistic U)",
                              finite_median(ca), format_quartiles(finals(a, "rms_mm")), finite_median(cb),
                              format_quartiles(finals(b, "rms_mm")), t.u, t.p, relation, False, False))
    g = RunGroup("cmu", default_eta)
    if g in groups:
        control = groups.get(RunGroup(CONTROL), [])
        d = discontinuities(groups[g], control)
        t = d.jump_test
        test = ("each run's mean cost change in the updates right after its drops above 0: one-sided sign test over "
                "the runs (statistic: runs above 0)")
        tested.append(_Tested(JUMP_CLAIM, test, finite_median(d.per_run), "-", 0.0, "-", t.statistic, t.p,
                              "greater", True, True))
        t = d.control_test
        test = (f"each run's mean change after its drops minus that of the {CONTROL} run of the same repetition at "
                f"the same updates above 0: one-sided Wilcoxon signed-rank over the pairs (statistic W+)"
                if t is not None else f"needs {CONTROL}'s runs")
        tested.append(_Tested(SLOWER_CLAIM, test, finite_median(d.pairs[:, 0]), "-", finite_median(d.control), "-",
                              math.nan if t is None else t.statistic, math.nan if t is None else t.p,
                              "greater", True, True))
    adjusted = holm([t.p for t in tested])
    return [Claim(t.claim, t.test, t.med_a, t.mm_a, t.med_b, t.mm_b, t.statistic, t.p, p_h,
                  verdict(t.relation, t.med_a, t.med_b, p_h, alpha, t.one_sided), t.percent)
            for t, p_h in zip(tested, adjusted)]


def best_fixed_level(groups):
    """The lowest final median cost of the fixed-r nominal variants, and its variant."""
    level, best = np.inf, None
    for group, runs in groups.items():
        variant = parse_variant(group.variant)
        if not group.mismatch and variant.coordination != "cmu" and variant.strategy == "standard":
            final = finite_median(stack(runs, "costs")[:, -1])
            if np.isfinite(final) and final < level:
                level, best = final, group.variant
    return level, best
