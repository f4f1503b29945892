"""The optimiser and combination comparisons on the circle (dmp_learning.tools.experiments.circle_optimizers):
settings, seed streams, the sweep's choice when runs stall, the combinations' report on hand-made curves, and
the runs' dimension file.  The protocols themselves (an hour each) are benchmarks: never run here."""
import dataclasses

import numpy as np
import pytest

from dmp_learning.tools.experiments import circle_bench as circle
from dmp_learning.tools.experiments import circle_optimizers as co
from dmp_learning.tools.experiments import optimizers as opt
from dmp_learning.tools.experiments.report import write_curves


def test_the_comparisons_runs_are_the_circle_benchmarks_and_the_sweep_draws_other_seeds():
    s = co.CircleOptimizerSettings(optimizers=("pi2-cma", "pibb"))
    compare = s.circle("pi2-cma", "cmu", 1.0, "compare")
    sweep = s.circle("pi2-cma", "cmu", 1.0, "sweep")
    spec = circle.RunSpec("cmu", 4)
    # the comparison's PI2-CMA runs at variance 1 learn exactly as `bench circle`'s do
    assert circle.learn_config(spec, compare) == circle.learn_config(spec, circle.CircleSettings())
    assert circle.learn_config(spec, sweep).seed != circle.learn_config(spec, compare).seed
    assert (sweep.updates, sweep.reps, compare.updates, compare.reps) == (50, 2, 200, 10)
    pibb = s.circle("pibb", "cmu+dual", 3.16, "compare")
    cfg = circle.learn_config(spec._replace(variant="cmu+dual"), pibb)
    assert (cfg.optimizer, cfg.strategy, cfg.coordination, cfg.variance) == ("pibb", "dual", "cmu", 3.16)


@pytest.mark.parametrize("field, value, message", [
    ("optimizers", ("pi2", "adam"), "optimizer must be one of"),
    ("strategies", ("cmu", "r=9x"), "variant must be r=<rank> or cmu"),
    ("strategies", ("cmu", "cmu"), "variants must be distinct"),
    ("sweep_updates", 0, "sweep_updates"),
    ("rollouts", 1, "rollouts"),
])
def test_bad_settings_name_the_field(field, value, message):
    s = co.CircleOptimizerSettings(**{field: value})
    with pytest.raises(ValueError, match=message):
        s.validate()


def test_a_variance_under_which_runs_stall_is_never_picked(tmp_path):
    """Variance 3.16 has the lowest finite finals, but two of its three runs stalled (NaN at the end): the
    median counts them as the worst, so 1 is picked."""
    def fake(groups, s, progress=None, jobs=1):
        out = {}
        for o, v_name, v, stream in groups:
            final = {0.316: 3.0, 1.0: 2.0, 3.16: 1.0}.get(round(v, 3), 9.0)
            c = np.column_stack([np.full(3, 5.0), np.full(3, final)])
            if np.isclose(v, 3.16):
                c[1:, -1] = np.nan
            out[o, v_name, v, stream] = c
        return out, {o: 1.0 for o, *_ in groups}

    s = co.CircleOptimizerSettings(optimizers=("pi2-cma",), reps=3, updates=1)
    bench = dataclasses.replace(co.CIRCLE, run_groups=fake)
    _, variances, text = opt.main(s, tmp_path, echo=lambda *_: None, bench=bench)
    assert variances["pi2-cma", "cmu"] == pytest.approx(1.0)
    assert "| pi2-cma | cmu | 3 | 2 | inf | 1 |" in text
    assert "Tests between optimisers" not in text                      # one optimiser: nothing to compare


def test_drops_are_the_updates_where_the_dimension_fell():
    assert co.drop_updates([7, 7, 6, 6, 6, 4, 4]) == [2, 5]
    assert co.drop_updates([7, 7, 7]) == []


def test_the_combinations_report_counts_runs_reaching_the_fixed_r_level_by_half_the_updates():
    updates = 10
    fixed = np.tile(np.linspace(10.0, 4.0, updates + 1), (4, 1))           # median final 4.0: the level
    fast = np.tile(np.r_[10.0, np.full(updates, 3.0)], (4, 1))             # at the level from update 1
    slow = np.tile(np.linspace(10.0, 4.0, updates + 1), (4, 1))
    slow[:2, -1] = 4.5                                                     # two of four never reach it
    curves = {("pi2-cma", "r=7"): fixed, ("pi2-cma", "cmu+dual"): fast, ("pi2-cma", "r=7+dual"): slow}
    dims = {"cmu+dual": [np.r_[np.full(3, 7), np.full(8, 5)], np.r_[np.full(5, 7), np.full(6, 6)]]}
    s = co.CircleOptimizerSettings(optimizers=("pi2-cma",), strategies=("r=7", "cmu+dual", "r=7+dual"),
                                   updates=updates, reps=4)
    text = co.combination_report(curves, dims, fixed, s)
    rows = {}
    for line in text.splitlines():
        if line.startswith("| r=7") or line.startswith("| cmu"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0]] = cells
    assert "Level: the median final cost of the best fixed-r runs (r=7" in text and ": 4.  Half" in text
    assert rows["cmu+dual"][4:7] == ["4/4", "4/4", "1"]
    assert rows["r=7"][4:7] == ["0/4", "4/4", "10"] and rows["r=7"][7] == "-"      # not tested against itself
    assert rows["r=7+dual"][4:7] == ["0/4", "2/4", "10"]
    assert rows["cmu+dual"][10] == "4" and rows["cmu+dual"][11] == "5.5"       # one drop each, at 3 and 5


def test_the_dimension_file_reads_back_per_variant(tmp_path):
    co.LAST_RUNS.clear()
    res = circle.RunResult(circle.RunSpec("cmu", 0), np.zeros(3), np.array([7.0, 6.0, np.nan]), np.zeros(3))
    co.LAST_RUNS["pi2-cma", "cmu", 1.0, "compare"] = [res, dataclasses.replace(res, spec=circle.RunSpec("cmu", 1))]
    co.LAST_RUNS["pi2-cma", "cmu", 1.0, "sweep"] = [res]
    path = co.write_dims_csv(tmp_path / "dims.csv")
    back, _ = co.read_dims_csv(path)
    assert list(back) == ["cmu"] and len(back["cmu"]) == 2
    np.testing.assert_array_equal(back["cmu"][0], [7.0, 6.0, np.nan])
    co.LAST_RUNS.clear()


def test_the_combinations_report_is_rebuilt_from_a_finished_runs_files(tmp_path):
    rng = np.random.default_rng(3)
    curves = {("pi2-cma", v): np.sort(rng.uniform(1, 9, (3, 6)), axis=1)[:, ::-1] for v in ("r=7", "cmu+dual")}
    write_curves(tmp_path / "circle_combinations.csv", ("optimizer", "variant"), curves)
    co.LAST_RUNS.clear()
    for v in ("r=7", "cmu+dual"):
        dims = np.array([7, 7, 6, 6, 5, 5], dtype=float) if v == "cmu+dual" else np.full(6, 7.0)
        co.LAST_RUNS["pi2-cma", v, 3.16, "compare"] = [
            circle.RunResult(circle.RunSpec(v, rep), curves["pi2-cma", v][rep], dims, np.zeros(6)) for rep in range(3)]
    co.write_dims_csv(tmp_path / "circle_combinations_dims.csv")
    co.LAST_RUNS.clear()
    s = co.combination_settings(strategies=("r=7", "cmu+dual"), reps=3, updates=5)
    drops = {"cmu+dual": [np.array([7, 7, 6, 6, 5, 5.0])] * 3, "r=7": [np.full(6, 7.0)] * 3}
    want = co.combination_report(curves, drops, curves["pi2-cma", "r=7"], s)
    assert co.combinations_report_from(tmp_path, echo=lambda *_: None) == want
    assert (tmp_path / "circle_combinations_curves.png").stat().st_size > 0
    assert "| cmu+dual |" in want and "2, 4" in want


def test_the_command_line_runs_the_comparison_and_rebuilds_the_combinations_report(tmp_path, capsys):
    from dmp_learning.tools.cli import main

    small = ["--reps", "2", "--updates", "1", "--rollouts", "2", "--sweep-updates", "1", "--sweep-reps", "1",
             "--jobs", "1"]
    assert main(["bench", "circle", "--optimizers", "pi2-cma", "--grid", "1", "--out", str(tmp_path / "o")]
                + small) == 0
    text = (tmp_path / "o" / "circle_optimisers.md").read_text()
    assert "| optimizer | variant | 1 | best |" in text and "1 optimiser: 2 reps x 1 updates x 2 rollouts" in text
    assert "| 2/2 |" in text.split("## Comparison on fresh seeds")[1]                  # both runs at its best
    out = tmp_path / "c"
    assert main(["bench", "circle", "--combinations", "--variants", "r=7,cmu+dual", "--grid", "1", "--out", str(out)]
                + small) == 0
    written = (out / "circle_combinations.md").read_text()
    capsys.readouterr()
    assert main(["bench", "circle", "--combinations", "--report-from", str(out)] + small) == 0
    rebuilt = capsys.readouterr().out
    assert "## Does CMU + dual layer reach" in rebuilt and rebuilt.strip() in written


def test_options_the_comparisons_do_not_take_are_refused_by_name(capsys):
    from dmp_learning.tools.cli import main

    assert main(["bench", "circle", "--optimizers", "pi2", "--variance", "3", "--eta", "10"]) == 2
    assert "--variance, --eta: not an option of --optimizers / --combinations" in capsys.readouterr().err
    assert main(["bench", "circle", "--optimizers", "pi2", "--report-from", "x"]) == 2
    assert "--report-from: not an option" in capsys.readouterr().err
