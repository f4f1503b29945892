"""The benchmark's statistics, progress lines and outputs (dmp_learning.tools.experiments: report, circle_bench,
viapoint_bench).

The statistics are checked on hand-made data against values computed here independently (enumeration of the
exact null distribution, the normal approximation written out), and in null simulations: variants whose costs
have one distribution, passed through the benchmark's own tests, must reject no more often than alpha.  The
benchmarks themselves only in smoke runs of one repetition and two updates (the full protocol is an hour of
both cores: never run in tests).
"""
import io
import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats as scipy_stats

from dmp_learning.tools.experiments import circle_bench as circle
from dmp_learning.tools.experiments.circle_bench import (CircleSettings, RunResult, RunSpec, claim_rows, claim_tests,
                                             discontinuities, drop_updates, groups_of, parse_variant,
                                             relative_changes, summary_rows)
from dmp_learning.tools.experiments.report import (Progress, curve_stats, finite_median, format_duration,
                                                   format_number, format_percent, format_quartiles, holm,
                                                   mann_whitney, sign_test, signed_rank, write_curves)

# ---------------------------------------------------------------------------------------- Mann-Whitney U test
def exact_two_sided_p(x, y):
    """P(|U - n1 n2 / 2| >= |U_obs - n1 n2 / 2|) under H0, by enumerating every split of the pooled ranks."""
    pooled = np.concatenate([x, y])
    ranks = np.argsort(np.argsort(pooled)) + 1            # no ties in the samples used here
    n1, n2 = len(x), len(y)
    u_obs = ranks[:n1].sum() - n1 * (n1 + 1) / 2
    centre = n1 * n2 / 2
    splits = list(itertools.combinations(range(1, n1 + n2 + 1), n1))
    extreme = sum(abs(sum(s) - n1 * (n1 + 1) / 2 - centre) >= abs(u_obs - centre) - 1e-9 for s in splits)
    return u_obs, extreme / len(splits)


@pytest.mark.parametrize("x, y", [
    ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]),                   # complete separation: p = 2 / C(6, 3) = 0.1
    ([1.5, 3.0, 5.0], [2.0, 4.0, 6.0, 8.0]),
    ([0.3, 2.2, 0.9, 4.1, 1.7], [2.5, 3.3, 5.8, 0.1]),
    ([10.0, 12.0, 9.5], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
])
def test_u_test_p_is_the_exact_two_sided_p_of_the_enumerated_null(x, y):
    res = mann_whitney(x, y)
    u, p = exact_two_sided_p(np.array(x), np.array(y))
    assert res.method == "exact"
    assert res.u == u
    assert res.p == pytest.approx(p, rel=1e-12)
    assert res.effect == pytest.approx(u / (len(x) * len(y)))


def test_u_test_known_case_and_ten_against_ten():
    assert mann_whitney([1, 2, 3], [4, 5, 6]).p == pytest.approx(0.1)
    # 10 runs all better than 10 others: p = 2 / C(20, 10)
    res = mann_whitney(np.arange(10.0), np.arange(10.0) + 100)
    assert res.p == pytest.approx(2 / math.comb(20, 10))
    assert res.u == 0


def test_u_test_with_ties_is_the_corrected_normal_approximation():
    x = np.array([1, 2, 2, 3, 5], dtype=float)
    y = np.array([2, 3, 4, 4, 6, 7], dtype=float)
    n1, n2, n = x.size, y.size, x.size + y.size
    u = sum((a > b) + 0.5 * (a == b) for a in x for b in y)
    _, counts = np.unique(np.concatenate([x, y]), return_counts=True)
    var = n1 * n2 / 12 * ((n + 1) - np.sum(counts**3 - counts) / (n * (n - 1)))
    z = (abs(u - n1 * n2 / 2) - 0.5) / math.sqrt(var)
    res = mann_whitney(x, y)
    assert res.method == "asymptotic"
    assert res.u == u
    assert res.p == pytest.approx(math.erfc(z / math.sqrt(2)), rel=1e-9)


def test_u_test_ignores_nan_and_says_when_it_cannot_test():
    a = mann_whitney([1.0, np.nan, 2.0, 3.0], [4.0, 5.0, np.nan, 6.0])
    assert (a.n1, a.n2) == (3, 3) and a.p == pytest.approx(0.1)
    b = mann_whitney([np.nan], [1.0, 2.0])
    assert b.method == "none" and math.isnan(b.p)


def test_holm_adjustment_by_hand():
    # sorted 0.01, 0.03, 0.04 of m = 3: 3 * 0.01, max(0.03, 2 * 0.03), max(0.06, 1 * 0.04); NaN stays out
    assert np.allclose(holm([0.04, 0.01, np.nan, 0.03]), [0.06, 0.03, np.nan, 0.06], equal_nan=True)
    assert np.allclose(holm([0.2, 0.9]), [0.4, 0.9]) and holm([0.6, 0.9])[0] == 1.0   # capped at 1


def exact_signed_rank_p(d, alternative):
    """P(W+ >= w) ("greater") or P(W+ <= w) ("less") under H0, by enumerating every sign of the ranks of |d|."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1          # no ties in |d| in the samples used here
    w = ranks[np.asarray(d) > 0].sum()
    sums = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product([0, 1], repeat=len(d))]
    hits = sum(x >= w for x in sums) if alternative == "greater" else sum(x <= w for x in sums)
    return w, hits / len(sums)


@pytest.mark.parametrize("d, alternative", [
    ([0.05, 0.1, -0.02, 0.15, 0.2, 0.25], "greater"),      # W+ = 20: P(W+ >= 20) = 2 / 64
    ([0.3, -0.1, 0.2], "greater"),
    ([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0], "greater"),   # all above 0: 2^-10
    ([0.4, -1.3, 2.2, -0.7, 0.1, -3.5, 0.9], "less"),
])
def test_signed_rank_p_is_the_enumerated_exact_p(d, alternative):
    res = signed_rank(d, alternative)
    w, p = exact_signed_rank_p(np.array(d), alternative)
    assert res.method == "exact" and res.n == len(d) and res.alternative == alternative
    assert res.statistic == w
    assert res.p == pytest.approx(p, rel=1e-12)
    assert signed_rank([0.05, 0.1, -0.02, 0.15, 0.2, 0.25]).p == pytest.approx(2 / 64, rel=1e-12)


def test_signed_rank_with_ties_and_zeros_is_the_corrected_normal_approximation():
    d = np.array([0.0, 1.0, -1.0, 2.0, 2.0, 3.0, -0.5, 4.0, np.nan])
    x = d[np.isfinite(d) & (d != 0)]                      # zeros and NaN are left out
    n = x.size
    a = np.abs(x)
    ranks = np.array([np.sum(a < v) + (np.sum(a == v) + 1) / 2 for v in a])     # mid-ranks
    w = ranks[x > 0].sum()
    _, t = np.unique(a, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24 - np.sum(t**3 - t) / 48
    z = (w - n * (n + 1) / 4 - 0.5) / math.sqrt(var)
    res = signed_rank(d, "greater")
    assert res.method == "asymptotic" and res.n == 7 and res.statistic == w
    assert res.p == pytest.approx(0.5 * math.erfc(z / math.sqrt(2)), rel=1e-9)


@pytest.mark.parametrize("x, alternative, k, n", [
    ([0.2, 0.1, -0.3, 0.4, 0.5], "greater", 4, 5),
    ([0.2, 0.0, np.nan, -0.3, -0.1, -0.5, -0.2], "less", 1, 5),       # the zero and NaN are left out
    ([1.0] * 10, "greater", 10, 10),
    ([1.0] * 9 + [-1.0], "greater", 9, 10),
])
def test_sign_test_is_the_binomial_tail(x, alternative, k, n):
    tail = range(k, n + 1) if alternative == "greater" else range(k + 1)
    res = sign_test(x, alternative)
    assert (res.statistic, res.n, res.method) == (k, n, "exact")
    assert res.p == pytest.approx(sum(math.comb(n, i) for i in tail) / 2**n, rel=1e-12)
    assert math.isnan(sign_test([0.0, np.nan]).p) and sign_test([]).method == "none"


def test_curve_stats_ignore_nan_per_update():
    values = np.array([[1.0, 10.0, np.nan], [2.0, 20.0, np.nan], [3.0, np.nan, np.nan], [4.0, 40.0, np.nan]])
    st = curve_stats(values)
    assert st.n.tolist() == [4, 3, 0]
    assert st.median[:2].tolist() == [2.5, 20.0]
    assert st.q1[0] == 1.75 and st.q3[0] == 3.25 and st.iqr[0] == 1.5      # numpy's linear quartiles
    assert st.q1[1] == 15.0 and st.q3[1] == 30.0
    assert math.isnan(st.median[2])


def test_table_formats_leave_out_missing_values(tmp_path):
    assert finite_median([np.nan, 3.0, 1.0, np.inf]) == 2.0 and math.isnan(finite_median([np.nan]))
    assert format_quartiles([4.0, np.nan, 1.0, 2.0, 3.0, 5.0]) == "3 [2, 4]" and format_quartiles([np.nan]) == "-"
    assert format_number(1234.567) == "1235" and format_number(0.5, "g") == "0.5" and format_number(np.nan) == "-"
    assert format_percent(0.125) == "+12.5 %" and format_percent(-0.5) == "-50.0 %" and format_percent(np.inf) == "-"
    # the curves' CSV: a tuple key fills several columns, a plain key one; costs read back as the same floats
    third = 1.0 / 3.0
    path = write_curves(tmp_path / "c.csv", ["optimizer", "strategy"], {("pi2", "dual"): np.array([[third, 2.0]])})
    assert path.read_text().splitlines() == ["optimizer,strategy,rep,update,cost", f"pi2,dual,0,0,{third!r}",
                                             "pi2,dual,0,1,2.0"]
    write_curves(tmp_path / "d.csv", ["strategy"], {"standard": np.array([[1.0], [np.nan]])})
    assert (tmp_path / "d.csv").read_text().splitlines() == ["strategy,rep,update,cost", "standard,0,0,1.0",
                                                             "standard,1,0,nan"]


# ------------------------------------------------------------------------------- CMU's discontinuities, claims
def result(variant, rep, costs, dims=None, mm=None, eta=None, mismatch=False):
    costs = np.asarray(costs, dtype=float)
    dims = np.full(costs.size, 7.0) if dims is None else np.asarray(dims, dtype=float)
    mm = np.linspace(2.0, 1.0, costs.size) if mm is None else np.asarray(mm, dtype=float)
    return RunResult(RunSpec(variant, rep, eta, mismatch), costs, dims, mm, 1.0)


def test_drops_and_relative_changes():
    assert drop_updates([7, 7, 6, 6, 5, 5, 5]) == [2, 4]
    assert np.allclose(relative_changes([10.0, 5.0, 6.0]), [-0.5, 0.2])


def test_discontinuities_are_the_cost_changes_right_after_each_drop():
    # drop at update 2 (cost 8 -> 12: +50 %) and 4 (10 -> 15: +50 %); the others fall by 20 % or so
    a = result("cmu", 0, [10, 8, 12, 10, 15, 12, 9.6], dims=[7, 7, 6, 6, 5, 5, 5], eta=20.0)
    b = result("cmu", 1, [10, 8, 6.4, 12, 9.6, 7.68, 6.144], dims=[7, 7, 7, 6, 6, 6, 6], eta=20.0)
    d = discontinuities([a, b])
    assert d.n_drops == 3
    assert np.allclose(sorted(d.at_drops), [0.5, 0.5, 12 / 6.4 - 1])
    assert np.allclose(d.elsewhere, -0.2, atol=0.035) and d.elsewhere.size == 2 * 6 - 3
    # updates until the cost is back at its pre-drop value: a's first drop never (8 is not reached again), its
    # second after 2 updates (9.6 <= 10), b's after 3 (6.144 <= 6.4)
    assert np.allclose(d.recovery, [np.nan, 2.0, 3.0], equal_nan=True)
    # the drops' updates in the rep that did not drop there: b at 2 and 4, a at 3
    assert np.allclose(sorted(d.same_update), sorted([-0.2, -0.2, 10 / 12 - 1]))
    # one value per run: a's mean of its two +50 % jumps, b's one jump; both above 0: sign-test p = 2^-2
    assert np.allclose(d.per_run, [0.5, 12 / 6.4 - 1])
    assert (d.jump_test.statistic, d.jump_test.n) == (2, 2) and d.jump_test.p == pytest.approx(0.25)
    assert d.control_test is None and d.pairs.shape == (0, 2)


def test_drops_are_compared_with_the_control_run_of_the_same_repetition_at_the_same_updates():
    # Every run falls 20 % per update at first and 1 % later; CMU drops at updates 1 and 2 (rep 5 only at 1) and
    # falls only 10-12 % plus 1 % per rep there.  Against its own later updates the drops look like improvements;
    # against r=7 of the same rep at the same updates they are the slower fall they are.
    def curve(first):
        steps = np.array(list(first) + [-0.01] * (10 - len(first)))
        return 10 * np.concatenate([[1.0], np.cumprod(1 + steps)])
    cmu_first = {k: [-0.1 + 0.01 * k, -0.12 + 0.01 * k] for k in range(6)}
    r7_first = {k: [-0.2 - 0.002 * k, -0.19 - 0.002 * k] for k in range(6)}
    cmu = [result("cmu", k, curve(cmu_first[k]), [7, 6, 5] + [5] * 8 if k < 5 else [7, 6] + [6] * 9, eta=20.0)
           for k in range(6)]
    cmu.append(result("cmu", 6, curve([-0.1, -0.1]), [7, 6, 5] + [5] * 8, eta=20.0))   # no r=7 run of rep 6
    r7 = [result("r=7", k, curve(r7_first[k]), [7] * 11) for k in reversed(range(6))]  # order does not matter
    d = discontinuities(cmu, r7)
    assert d.n_drops == 6 * 2 - 1 + 2
    mine = [np.mean(cmu_first[k][:2 if k < 5 else 1]) for k in range(6)]
    assert np.allclose(d.per_run, mine + [-0.1])                       # every run with a drop, one value each
    theirs = [np.mean(r7_first[k][:2 if k < 5 else 1]) for k in range(6)]
    assert np.allclose(d.pairs, np.column_stack([mine, theirs]))       # one pair per rep that has both runs
    assert np.allclose(d.control, theirs)
    # all 6 differences above 0 and distinct: one-sided signed-rank p = 2^-6, W+ = 1 + ... + 6
    assert (d.control_test.statistic, d.control_test.n, d.control_test.p) == (21, 6, pytest.approx(2.0**-6))
    assert d.jump_test.statistic == 0 and d.jump_test.p == 1.0          # the cost fell after every drop
    assert np.median(d.at_drops) < np.median(d.elsewhere)              # the confounded comparison: "better"

    groups = groups_of({r.spec: r for r in cmu + r7})
    rows = {r[0]: r for r in claim_rows(groups, 20.0)}
    slower, jump = rows[circle.SLOWER_CLAIM], rows[circle.JUMP_CLAIM]
    assert "same repetition" in slower[1] and "one-sided" in slower[1] and "one-sided" in jump[1]
    assert slower[2] == f"{100 * np.median(mine):+.1f} %" and slower[4] == f"{100 * np.median(theirs):+.1f} %"
    assert slower[-1] == "confirmed" and jump[-1] == "not significant"
    assert rows["r=4 beats r=7"][-1] == "not tested"
    # the family: these two tests (the final-cost claims have no runs here); Holm: 2 * 2^-6, then max(., 1)
    tests = {c.claim: c for c in claim_tests(groups, 20.0)}
    assert tests[circle.SLOWER_CLAIM].p == pytest.approx(2.0**-6) and tests[circle.JUMP_CLAIM].p == 1.0
    assert tests[circle.SLOWER_CLAIM].p_holm == pytest.approx(2.0**-5) and tests[circle.JUMP_CLAIM].p_holm == 1.0
    assert discontinuities(cmu).control_test is None


def synthetic_groups():
    rng = np.random.default_rng(1)
    out = {}
    finals = {"r=3": 50.0, "r=4": 10.0, "r=7": 20.0, "cmu": 10.5}
    for v, final in finals.items():
        for rep in range(10):
            c = np.geomspace(40.0, final * (1 + 0.01 * rng.standard_normal()), 21)   # -6.5 % per update
            dims = [7, 7] + [6] * 4 + [5] * 4 + [4] * 11 if v == "cmu" else [int(v[2:])] * 21
            if v == "cmu":
                for u in drop_updates(dims):                       # +31 % in the update after each drop
                    c[u:] *= 1.4
            out[RunSpec(v, rep, 20.0 if v == "cmu" else None)] = result(v, rep, c, dims, eta=20.0 if v == "cmu"
                                                                        else None)
    return out


def test_runs_are_grouped_by_variant_eta_and_plant_in_order_of_appearance():
    results = {r.spec: r for r in (result("cmu", 1, [3.0], eta=20.0), result("r=7", 0, [2.0], mismatch=True),
                                   result("cmu", 0, [1.0], eta=20.0), result("cmu", 0, [4.0], eta=40.0))}
    groups = groups_of(results)
    assert list(groups) == [("cmu", 20.0, False), ("r=7", None, True), ("cmu", 40.0, False)]
    first = next(iter(groups))
    assert (first.variant, first.eta, first.mismatch) == ("cmu", 20.0, False)
    assert [r.spec.rep for r in groups[first]] == [0, 1]
    assert list(groups)[1].on_nominal_plant() == ("r=7", None, False)
    assert [circle.group_label(g, 20.0) for g in groups] == ["cmu", "r=7 mismatch", "cmu eta=40"]


def test_claim_rows_test_the_papers_claims_on_the_final_costs():
    results = synthetic_groups()
    groups = groups_of(results)
    rows = {r[0]: r for r in claim_rows(groups, 20.0)}
    finals = {v: [r.costs[-1] for s, r in results.items() if s.variant == v] for v in ("r=3", "r=4", "r=7", "cmu")}
    beats = rows["r=4 beats r=7"]
    assert float(beats[7]) == pytest.approx(float(f"{2 / math.comb(20, 10):.1e}"))
    direct = scipy_stats.mannwhitneyu(finals["r=4"], finals["r=7"], alternative="two-sided", method="exact")
    assert float(beats[7]) == pytest.approx(direct.pvalue, rel=0.05) and float(beats[6]) == direct.statistic == 0
    assert beats[-1] == "confirmed"
    assert rows["r=3 hurts (r=3 vs r=4)"][-1] == "confirmed"
    # cmu (10.5 x 1.4^3) against r=4 (10): separated as well, so "as good" is contradicted
    assert rows["CMU as good as r=4"][-1].startswith("contradicted")
    # every cmu run jumps up by 31 % after each drop while r=7 falls 3.4 %: 10 of 10 runs, 10 of 10 pairs
    for claim in (circle.JUMP_CLAIM, circle.SLOWER_CLAIM):
        assert float(rows[claim][7]) == pytest.approx(2.0**-10, rel=0.01) and rows[claim][-1] == "confirmed"
    # the mm columns: the final distance's median and quartiles
    assert beats[3].startswith("1 [1, 1]")
    # Holm over the five tests: the three separated pairs share p = 2 / C(20, 10), ranks 1-3: 5 p, max(5 p, 4 p),
    # max(5 p, 3 p); the two per-run tests p' = 2^-10, ranks 4-5: 2 p', max(2 p', p')
    for claim in ("r=4 beats r=7", "r=3 hurts (r=3 vs r=4)", "CMU as good as r=4"):
        assert float(rows[claim][8]) == pytest.approx(5 * 2 / math.comb(20, 10), rel=0.05)
    for claim in (circle.JUMP_CLAIM, circle.SLOWER_CLAIM):
        assert float(rows[claim][8]) == pytest.approx(2 * 2.0**-10, rel=0.05)


def test_verdicts_use_the_holm_adjusted_p():
    # r=4 below r=7 with U = 2 of 25 pairs (raw p = 8/252 < 0.05); r=3 against r=4 far from significant: Holm
    # over these two tests doubles the smaller p to 0.063, so "r=4 beats r=7" is not significant.
    finals = {"r=4": [1.0, 2.0, 3.0, 4.0, 6.5], "r=7": [5.0, 6.0, 7.0, 8.0, 9.0], "r=3": [1.5, 2.5, 3.5, 4.5, 6.2]}
    groups = groups_of({RunSpec(v, k): result(v, k, [20.0, 15.0, c], [int(v[2:])] * 3)
                        for v, cs in finals.items() for k, c in enumerate(cs)})
    rows = {r[0]: r for r in claim_rows(groups, 20.0)}
    u, p = exact_two_sided_p(np.array(finals["r=4"]), np.array(finals["r=7"]))
    _, p3 = exact_two_sided_p(np.array(finals["r=3"]), np.array(finals["r=4"]))
    assert (u, p) == (2, pytest.approx(8 / 252)) and p3 > 0.5
    beats = rows["r=4 beats r=7"]
    assert float(beats[7]) == pytest.approx(p, rel=0.01) and p < 0.05
    assert float(beats[8]) == pytest.approx(2 * p, rel=0.01) and beats[-1] == "not significant"
    assert "Holm" in circle.CLAIM_HEADER[-1]


# ------------------------------------------------------------------------------------------ null simulations
NULL_VARIANTS = ("r=3", "r=4", "r=7", "cmu")
NULL_TRIALS = 2000
#: The largest false-positive rate a test at level alpha may show in NULL_TRIALS seeded trials: alpha plus three
#: binomial standard errors of a rate alpha, sqrt(alpha (1 - alpha) / N) = 0.0049 for N = 2000, so 0.065.  A
#: test whose true rate is alpha exceeds it in 0.13 % of seeds; one that pools a run's drops as independent samples
#: (9 % of trials for a sign test on every drop, a third for every drop against every r=7 run at its update, in
#: such a simulation) does not pass it.
NULL_LIMIT = circle.ALPHA + 3 * math.sqrt(circle.ALPHA * (1 - circle.ALPHA) / NULL_TRIALS)


def null_results(rng, trend, reps=10, updates=12):
    """One trial of runs of every variant whose relative cost changes have one distribution: a per-run level
    (N(0, 0.03), shared by all updates of the run) plus independent noise per update (scale 0.015, so that the
    level dominates: the updates of one run are far from independent); CMU's runs drop a DoF at each of updates
    1-3 with probability 0.8 (at least once), which changes nothing.

    ``trend=False``: zero-mean normal noise and no trend, so a run's changes after its drops have median 0, the
    boundary of "the cost jumps up".  ``trend=True``: the cost falls fastest in the first updates (-15 % decaying
    over 3 updates, where the drops are) and the noise is skewed (exponential, centred): the confounded setting
    in which a run's drops differ from its other updates although they do nothing."""
    n = len(NULL_VARIANTS)
    level = rng.normal(0.0, 0.03, (n, reps, 1))
    if trend:
        profile = -0.15 * np.exp(-np.arange(updates) / 3.0)
        noise = 0.015 * (rng.exponential(size=(n, reps, updates)) - 1.0)
    else:
        profile = np.zeros(updates)
        noise = rng.normal(0.0, 0.015, (n, reps, updates))
    steps = np.cumprod(1.0 + level + profile + noise, axis=-1)
    costs = 30.0 * np.concatenate([np.ones((n, reps, 1)), steps], axis=-1)
    drops = rng.random((reps, 3)) < 0.8
    drops[~drops.any(axis=1), rng.integers(0, 3)] = True
    out = {}
    for i, v in enumerate(NULL_VARIANTS):
        for k in range(reps):
            dims = np.full(updates + 1, 7.0 if v == "cmu" else float(v[2:]))
            if v == "cmu":
                dims[1:] -= np.cumsum(np.concatenate([drops[k], np.zeros(updates - 3)]))
            out[RunSpec(v, k, 20.0 if v == "cmu" else None)] = result(v, k, costs[i, k], dims, costs[i, k] / 30.0,
                                                                      eta=20.0 if v == "cmu" else None)
    return out


def rejected(verdict):
    return not verdict.startswith(("not ", "consistent"))


def test_null_simulation_every_claim_test_rejects_at_most_alpha():
    """No variant differs from another and no drop does anything: each claim's test (through claim_tests, the
    benchmark's own) may reject in at most NULL_LIMIT of the trials, and the verdicts, on Holm's p, may claim
    anything in at most that share of trials."""
    rng = np.random.default_rng(20)
    raw, any_verdict = {}, 0
    for _ in range(NULL_TRIALS):
        results = null_results(rng, trend=False)
        tests = claim_tests(groups_of(results), 20.0)
        assert len(tests) == 5 and all(np.isfinite(c.p) for c in tests)
        for c in tests:
            raw[c.claim] = raw.get(c.claim, 0) + (c.p < circle.ALPHA)
        any_verdict += any(rejected(c.verdict) for c in tests)
    rates = {claim: n / NULL_TRIALS for claim, n in raw.items()}
    assert all(rate <= NULL_LIMIT for rate in rates.values()), rates
    assert any_verdict / NULL_TRIALS <= NULL_LIMIT, any_verdict / NULL_TRIALS


def test_null_simulation_the_drop_tests_hold_alpha_where_the_cost_falls_fastest_early():
    rng = np.random.default_rng(21)
    jump = slower = 0
    for _ in range(NULL_TRIALS):
        groups = groups_of(null_results(rng, trend=True))
        d = discontinuities(groups["cmu", 20.0, False], groups["r=7", None, False])
        assert d.per_run.size == 10 and d.pairs.shape == (10, 2)
        jump += d.jump_test.p < circle.ALPHA
        slower += d.control_test.p < circle.ALPHA
    rates = slower / NULL_TRIALS, jump / NULL_TRIALS
    assert max(rates) <= NULL_LIMIT, rates


def test_summary_counts_updates_to_reach_the_best_fixed_r_final():
    results = synthetic_groups()
    rows = {r[0]: r for r in summary_rows(groups_of(results), 20.0)}
    # best fixed-r final median is r=4's (about 10); the geometric curves of cmu end at about 10.5 > 10
    med4 = np.median([r.costs for s, r in results.items() if s.variant == "r=4"], axis=0)
    level = med4[-1]
    assert rows["r=4"][9] == str(int(np.flatnonzero(med4 <= level)[0]))
    assert rows["cmu"][9] == "-"
    assert rows["cmu"][11] == "6@2, 5@6, 4@10"


# ------------------------------------------------------------------------------------------------- progress
def test_progress_prints_a_line_with_eta_per_item_without_a_terminal():
    clock = iter([0.0, 60.0, 120.0, 150.0, 240.0])
    stream = io.StringIO()                               # not a tty
    prog = Progress(4, "circle", stream=stream, unit="runs", clock=lambda: next(clock))
    prog.step(note="r=4 rep 3")
    prog.step(note="cmu rep 0")
    prog.step()
    prog.close()
    lines = stream.getvalue().splitlines()
    assert lines == ["circle 1/4 runs, r=4 rep 3 done, elapsed 60 s, ETA 3.0 min",
                     "circle 2/4 runs, cmu rep 0 done, elapsed 2.0 min, ETA 2.0 min",
                     "circle 3/4 runs, elapsed 2.5 min, ETA 50 s"]
    assert format_duration(3 * 3600) == "3.0 h"


def test_progress_throttles_lines_but_always_prints_the_last():
    t = iter([0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0])
    stream = io.StringIO()
    prog = Progress(3, "x", stream=stream, min_interval=10.0, clock=lambda: next(t))
    for _ in range(3):
        prog.step()
    assert [ln.split(",")[0] for ln in stream.getvalue().splitlines()] == ["x 1/3", "x 3/3"]


# ------------------------------------------------------------------------------------------ settings, variants
def test_variants_and_settings_are_checked():
    assert parse_variant("cmu+dual") == ("dual", "cmu")
    assert parse_variant("cmu+relevant") == ("relevant", "cmu")
    assert parse_variant("r=4") == ("standard", 4)
    for bad in ("r=0", "cmu+greedy", "pca", "r=x"):
        with pytest.raises(ValueError, match="variant must be"):
            parse_variant(bad)
    with pytest.raises(ValueError, match="7 joints"):
        circle.validate(CircleSettings(variants=("r=8",)))
    full = CircleSettings.full()
    assert set(full.variants) == set(circle.VARIANTS) | {"cmu+dual", "cmu+relevant"}
    assert full.mismatch and len(full.eta_sweep) >= 5 and full.sim_rate == 500.0 and full.reps == 10
    # the eta sweep's run at the default eta is the nominal cmu run, not run twice
    s = CircleSettings(variants=("cmu",), reps=2, eta_sweep=(5.0, 20.0))
    assert len(circle._unique(circle.nominal_specs(s) + circle.sweep_specs(s))) == 4


# ------------------------------------------------------------------------------------------------ smoke runs
def test_runs_stepped_together_give_what_each_gives_alone():
    # Two runs in one simulator batch (the default of two per process) against each run on its own: the
    # curves are identical, so the benchmark's results do not depend on how its runs are grouped.
    s = CircleSettings(updates=2, rollouts=3)
    specs = (RunSpec("r=4", 0), RunSpec("cmu", 1, s.default_eta))
    together = circle.run_runs((specs, s))
    alone = [circle.run_runs(((spec,), s))[0] for spec in specs]
    assert [r.spec for r in together] == list(specs)
    for a, b in zip(alone, together):
        for field in ("costs", "dims", "rms_mm"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert together[0].costs[-1] != together[1].costs[-1]
    with pytest.raises(ValueError, match="share the plant"):
        circle.run_runs(((RunSpec("r=4", 0), RunSpec("r=4", 0, None, True)), s))


def test_no_random_number_is_shared_between_variants():
    """The claims use unpaired tests, so two variants' runs must be independent: exploration and simulator noise
    are seeded per (variant, repetition), and differ from each other; the eta sweep and the mismatched plant
    reuse their variant's streams (common random numbers)."""
    def draws(seed):
        return np.random.default_rng(seed).standard_normal(1000)

    specs = [RunSpec(v, k) for v in ("r=4", "r=7", "cmu") for k in range(3)]
    streams = [draws(f(0, spec)) for spec in specs for f in (circle.run_seed, circle.sim_seed)]
    corr = np.corrcoef(streams)
    assert np.abs(corr[~np.eye(len(streams), dtype=bool)]).max() < 0.15      # 1000 draws: 4.7 standard errors
    cmu = RunSpec("cmu", 1, 20.0)
    for same in (RunSpec("cmu", 1, 40.0), RunSpec("cmu", 1, 20.0, True)):
        assert circle.sim_seed(0, same) == circle.sim_seed(0, cmu)
        assert circle.run_seed(0, same) == circle.run_seed(0, cmu)
    assert not np.array_equal(draws(circle.sim_seed(0, cmu)), draws(circle.sim_seed(1, cmu)))


def test_runs_draw_their_simulator_noise_per_variant_and_seed(monkeypatch):
    # With measurement noise, the cost of update 0 (the initial policy, the same for r=7 and for CMU, which starts
    # at full rank) depends only on the simulator noise: it must differ between the variants and the base seeds
    # and be the same for CMU at two thresholds (the same streams).
    from dmp_learning.robot import simulator

    class Noisy(simulator.ComputedTorqueSim):
        def __init__(self, *a, **k):
            super().__init__(*a, **{**k, "noise_std": 1e-3})

    s = CircleSettings(updates=1, rollouts=2)
    quiet = circle.run_runs(((RunSpec("r=7", 0), RunSpec("cmu", 0, 20.0)), s))
    assert quiet[0].costs[0] == pytest.approx(quiet[1].costs[0], rel=1e-9)      # no noise: the same policy's cost
    monkeypatch.setattr(simulator, "ComputedTorqueSim", Noisy)
    r7, cmu, cmu40 = circle.run_runs(((RunSpec("r=7", 0), RunSpec("cmu", 0, 20.0), RunSpec("cmu", 0, 40.0)), s))
    other_seed = circle.run_runs(((RunSpec("r=7", 0),), replace(s, seed=1)))[0]
    assert all(r.unexecuted == 0 for r in (r7, cmu, cmu40, other_seed))
    assert abs(r7.costs[0] / cmu.costs[0] - 1) > 1e-3
    assert abs(r7.costs[0] / other_seed.costs[0] - 1) > 1e-3
    assert cmu.costs[0] == cmu40.costs[0]


def test_runs_are_grouped_in_twos_that_share_the_plant():
    specs = [RunSpec("r=4", 0), RunSpec("r=5", 0), RunSpec("cmu", 0, 20.0), RunSpec("r=7", 0, None, True),
             RunSpec("r=7", 1, None, True)]
    assert circle.batches(specs, 2) == [tuple(specs[:2]), (specs[2],), tuple(specs[3:])]
    assert circle.batches(specs, 1) == [(spec,) for spec in specs]
    with pytest.raises(ValueError, match="together"):
        circle.validate(CircleSettings(together=0))


def test_viapoint_dmp_with_more_kernels_than_samples_follows_the_demonstration():
    from dmp_learning.tasks.viapoint import ViaPointTask
    from dmp_learning.tools.experiments.viapoint_bench import demonstration_dmp

    task = ViaPointTask()
    t, y, _, _ = task.demonstration()
    dmp = demonstration_dmp(task, 30)
    assert dmp.n_basis == 30 and dmp.n_steps == t.size
    assert np.abs(dmp.rollout()[0] - y).max() < 5e-4


def test_off_span_reaches_every_run_of_the_benchmark():
    """project (the default) starts a fixed r < 7 from the model projected onto its span, keep from the whole
    model; r = 7 spans every joint, so both give the same run.  A bad value is refused before any run starts."""
    first = {}
    for off_span in ("project", "keep"):
        s = CircleSettings(updates=1, rollouts=2, off_span=off_span)
        first[off_span] = circle.run_runs(((RunSpec("r=4", 0), RunSpec("r=7", 0)), s))
    r4, r7 = ([first[o][i].costs for o in ("project", "keep")] for i in (0, 1))
    np.testing.assert_array_equal(r7[0], r7[1])
    assert np.isfinite(r4[0][0]) and r4[0][0] != r4[1][0]
    assert r4[1][0] == r7[1][0]                       # keep: r = 4 starts from the model, as r = 7 does
    with pytest.raises(ValueError, match="off_span must be one of 'project', 'keep'"):
        circle.validate(CircleSettings(off_span="lose"))
