"""The optimiser comparison on the via-point task (dmp_learning.tools.experiments.optimizers) and the circle
benchmark's optimiser option: statistics on hand-made curves, seed streams, and smoke runs of the command.

The full comparison (4 optimisers x 4 strategies, a sweep and 10 repetitions) is a benchmark: never run here.
"""
import dataclasses
import itertools

import numpy as np
import pytest

from dmp_learning.tools.experiments import optimizers as opt
from dmp_learning.tools.experiments import viapoint_bench as viapoint

def test_names_map_to_the_learners_optimizer_and_cma():
    from dmp_learning.core.learning import LearnConfig

    want = {"pi2": ("pi2", False), "pi2-cma": ("pi2", True), "pibb": ("pibb", False), "pibb-cma": ("pibb", True),
            "cmaes": ("cmaes", False)}
    for name, (optimizer, cma) in want.items():
        cfg = opt.optimizer_config(LearnConfig(cma=not cma), name)
        assert (cfg.optimizer, cfg.cma) == (optimizer, cma)
    with pytest.raises(ValueError, match="optimizer must be one of pi2, pi2-cma, pibb, pibb-cma, cmaes; got 'es'"):
        opt.check_optimizer("es")


def test_updates_to_the_level_count_a_run_that_never_gets_there_as_one_past_the_end():
    curves = np.array([[5.0, 3.0, 1.0, 0.5], [5.0, 5.0, 5.0, 5.0], [2.0, 9.0, 9.0, 9.0]])
    values, reached = opt.reach_updates(curves, 2.0)
    assert values.tolist() == [2.0, 4.0, 0.0] and reached.tolist() == [True, False, True]
    assert opt._median_reach(np.array([2.0, 4.0, 4.0]), 3) == ">3"
    assert opt._median_reach(np.array([2.0, 4.0, 1.0]), 3) == "2"


def settings(**kw):
    base = dict(optimizers=("pi2", "pibb", "cmaes"), strategies=("standard",), reps=5, updates=3, sweep=False)
    base.update(kw)
    return opt.OptimizerSettings(**base)


def test_pairwise_tests_use_holm_for_the_verdict():
    """Three optimisers at one strategy, 5 runs each.  pi2's finals all lie below pibb's and cmaes's: exact
    two-sided p = 2 / C(10, 5) = 1/126 for each of those two pairs; pibb and cmaes interleave.  Holm over the
    three: the two smallest become 3/126 and 2/126 -> max(3/126, 2/126) = 3/126 each, both below 0.05; a
    family of 8 such pairs would not be (8/126 > 0.05)."""
    s = settings()
    finals = {"pi2": [1.0, 2.0, 3.0, 4.0, 5.0], "pibb": [6.0, 8.0, 10.0, 12.0, 14.0],
              "cmaes": [7.0, 9.0, 11.0, 13.0, 15.0]}
    curves = {(o, "standard"): np.column_stack([np.full(5, 20.0), np.full(5, 20.0), np.full(5, 20.0), f])
              for o, f in finals.items()}
    lv = opt.levels(curves, s.strategies)
    assert lv["standard"] == pytest.approx(1.1 * 3.0)
    rows = opt.pair_tests(curves, s, lv)["final cost"]
    by_pair = {r[1]: r for r in rows}
    assert set(by_pair) == {"pi2 vs pibb", "pi2 vs cmaes", "pibb vs cmaes"}
    assert float(by_pair["pi2 vs pibb"][6]) == pytest.approx(1 / 126, rel=1e-2)
    assert float(by_pair["pi2 vs pibb"][7]) == pytest.approx(3 / 126, rel=1e-2)
    assert float(by_pair["pi2 vs cmaes"][7]) == pytest.approx(3 / 126, rel=1e-2)
    assert by_pair["pi2 vs pibb"][-1] == "A lower" and by_pair["pi2 vs cmaes"][-1] == "A lower"
    assert by_pair["pibb vs cmaes"][-1] == "no significant difference"
    # raw p below alpha, Holm's not: two strategies where pibb's finals overlap pi2's by two pairs (U = 2,
    # exact p = 2 (1 + 1 + 2) / 252 = 8/252) beside two fully separated ones (2/252).  Holm over the four:
    # 4 x 2/252 = 8/252 for the separated ones, then 2 x 8/252 = 16/252 > 0.05 for the overlapping ones.
    many = settings(optimizers=("pi2", "pibb"), strategies=viapoint.STRATEGIES)
    wide = {(o, st): curves[o, "standard"] for o in ("pi2", "pibb") for st in viapoint.STRATEGIES}
    for st in ("dual", "coordinated"):
        wide["pibb", st] = np.column_stack([np.full(5, 20.0)] * 3 + [[3.5, 6.0, 7.0, 8.0, 9.0]])
    rows = {r[0]: r for r in opt.pair_tests(wide, many, opt.levels(wide, many.strategies))["final cost"]}
    for st in ("standard", "relevant"):
        assert float(rows[st][6]) == pytest.approx(2 / 252, rel=1e-2)
        assert float(rows[st][7]) == pytest.approx(8 / 252, rel=1e-2) and rows[st][-1] == "A lower"
    for st in ("dual", "coordinated"):
        assert float(rows[st][6]) == pytest.approx(8 / 252, rel=1e-2) and float(rows[st][6]) < 0.05
        assert float(rows[st][7]) == pytest.approx(16 / 252, rel=1e-2)
        assert rows[st][-1] == "no significant difference"


def test_verdicts_read_the_direction_from_u_not_from_tied_medians():
    """Where most runs of both never reach the level, both medians are the censored value; the direction of a
    significant difference is that of U / (n_A n_B), the share of pairs in which A's run has the higher value."""
    a, b = np.full(10, 999.0), np.full(10, 999.0)        # 999: never
    a[:4] = [60, 61, 62, 63]                              # A: 4 of 10 reach the level; B: none
    s = settings(optimizers=("pi2", "cmaes"), reps=10, updates=101)
    curves = {}
    for name, reach in (("pi2", a), ("cmaes", b)):
        c = np.full((10, 102), 1.0)
        for k, u in enumerate(reach):
            if u <= 100:
                c[k, int(u):] = 0.1
        curves[name, "standard"] = c
    rows = opt.pair_tests(curves, s, {"standard": 0.5})["updates to level"]
    assert rows[0][2] == rows[0][3] == ">101"           # tied censored medians
    # U of A = no pair in which A's run is higher + half of the 6 x 10 ties = 30; p = 0.035 (normal
    # approximation with ties), a family of one
    assert float(rows[0][4]) == 30 and float(rows[0][7]) < 0.05 and rows[0][-1] == "A lower"
    assert opt.verdict(0.01, 0.2) == "A lower" and opt.verdict(0.06, 0.0) == "no significant difference"


def test_pi2_runs_are_the_via_point_benchmarks_and_other_optimizers_draw_their_own_seeds():
    s = settings(reps=2, updates=4)
    pi2 = opt.run_group("pi2", "dual", 1e4, s, "compare")
    bench = viapoint.run_curves(viapoint.ViaPointSettings(strategies=("dual",), reps=2, updates=4),
                                variances={"dual": 1e4})["dual"]
    assert np.array_equal(pi2, bench)
    assert opt.stream_of("pi2", "sweep") == "sweep" and opt.stream_of("cmaes", "sweep") == "sweep-cmaes"
    seeds = {viapoint.run_seed(0, "dual", 0, opt.stream_of(o, stream))[-1]
             for o in ("pi2", "pi2-cma", "pibb", "cmaes") for stream in ("sweep", "compare")}
    assert len(seeds) == 8                                   # every optimiser and stream its own noise
    sweep = opt.run_group("pi2", "dual", 1e4, s, "sweep")
    assert not np.array_equal(sweep, pi2)                    # the comparison measures on fresh seeds


def test_a_best_variance_at_the_end_of_the_grid_is_searched_beyond_it(tmp_path):
    """Curves made up so that pibb's best variance is 1 (two half decades below the grid) and cmaes's 1e6 (its
    top): the sweep goes on below the grid for pibb until the value past its best is worse, stops at the
    top for cmaes after EXTEND half decades above, and each is compared at its best."""
    target = {"pibb": 1.0, "cmaes": 1e9}
    calls = []

    def fake(groups, s, progress=None, jobs=1):
        calls.append(list(groups))
        out = {}
        for o, st, v, stream in groups:
            final = 1.0 + abs(np.log10(v) - np.log10(target[o]))
            out[o, st, v, stream] = np.column_stack([np.full(s.reps, 5.0), np.full(s.reps, final)])
        return out, {o: 1.0 for o, *_ in groups}

    s = settings(optimizers=("pibb", "cmaes"), reps=3, updates=1, sweep=True)
    bench = dataclasses.replace(opt.VIAPOINT, run_groups=fake)
    curves, variances, text = opt.main(s, tmp_path, echo=lambda *_: None, bench=bench)
    assert variances["pibb", "standard"] == pytest.approx(1.0)
    assert variances["cmaes", "standard"] == pytest.approx(1e6 * opt.STEP**opt.EXTEND)
    assert len(calls) == 1 + opt.EXTEND + 1                         # the grid, EXTEND extensions, the comparison
    # pibb needs 3.16, 1 and 0.316 (worse than 1) below the grid; cmaes runs on alone after that
    assert [len(c) for c in calls[1:4]] == [2, 2, 2] and [len(c) for c in calls[4:-1]] == [1] * (opt.EXTEND - 3)
    assert sorted(v for o, _, v, _ in itertools.chain(*calls[1:-1]) if o == "pibb") == pytest.approx(
        [10 ** -0.5, 1.0, 10 ** 0.5])
    assert "Still best at the end of the values tried: cmaes standard" in text
    assert "pibb standard 1: 1" in text


def test_circle_runs_of_another_optimizer_draw_their_own_seeds():
    from dmp_learning.tools.experiments import circle_bench as circle

    spec = circle.RunSpec("cmu", 3)
    base = circle.run_seed(0, spec)
    assert circle.optimizer_seed(base, "pi2-cma") == base               # the paper's runs are unchanged
    others = {tuple(circle.optimizer_seed(base, o)) for o in ("pi2", "pibb", "cmaes")}
    assert len(others) == 3 and tuple(base) not in others
    with pytest.raises(ValueError, match="optimizer must be one of"):
        circle.validate(circle.CircleSettings(optimizer="adam"))
    # what each run learns with: the paper's PI2-CMA unless the settings name another optimiser
    cfg = {o: circle.learn_config(spec, circle.CircleSettings(optimizer=o)) for o in ("pi2-cma", "pibb", "cmaes")}
    assert (cfg["pi2-cma"].optimizer, cfg["pi2-cma"].cma, cfg["pi2-cma"].seed) == ("pi2", True, base)
    assert (cfg["pibb"].optimizer, cfg["pibb"].cma) == ("pibb", False) and cfg["cmaes"].optimizer == "cmaes"
    assert cfg["cmaes"].seed == circle.optimizer_seed(base, "cmaes") and cfg["cmaes"].coordination == "cmu"
