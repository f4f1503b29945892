"""The one learning loop (LearningRun), its in-process executors and the reference generator (ROS-free)."""
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime.reference import ReferenceGenerator
from dmp_learning.runtime.run import DmpExecutor, LearningRun, Outcome, SimExecutor, Stalled, drive_together, learn
from dmp_learning.runtime.safety import Limits, Refused
from samples import three_joint_dmp

D = 3


def demo_dmp(cut=0):
    return three_joint_dmp(cut)


class ReachTask:
    """Acceleration penalty plus a target at the last step; remembers what it was asked to score."""

    def __init__(self):
        self.calls = []

    def costs(self, y, yd, ydd):
        self.calls.append((np.array(y), np.array(yd), np.array(ydd)))
        c = 1e-4 * np.sum(ydd**2, axis=-1)
        c[..., -1] += 10 * np.sum((y[..., -1, :] - [0.7, -0.3, 0.2]) ** 2, axis=-1)
        return c


def config(**kw):
    base = dict(coordination="none", variance=20.0, cma=False, n_updates=4, n_rollouts=5, seed=1)
    base.update(kw)
    return LearnConfig(**base)


def wide_limits():
    big = np.full(D, 1e3)
    return Limits(("a", "b", "c"), -big, big, big, big)


def test_callback_gets_each_update_number_with_its_cost():
    dmp, task = demo_dmp(), ReachTask()
    seen = []
    learner = Learner(dmp, config())
    hist = learn(learner, task, callback=lambda u, c: seen.append((u, c)))
    assert [u for u, _ in seen] == list(range(5))
    assert np.array_equal([c for _, c in seen], hist.cost)
    # cost 0 is the demonstration's, the last one the learned mean's: scored here independently of the loop
    assert seen[0][1] == pytest.approx(ReachTask().costs(*dmp.rollout()).sum(), rel=1e-12)
    assert seen[-1][1] == pytest.approx(ReachTask().costs(*learner.policy.rollout(learner.mean)).sum(), rel=1e-12)
    assert seen[0][1] != seen[1][1]


def test_record_scores_the_commanded_trajectory_without_rolling_out_again(monkeypatch):
    dmp, task = demo_dmp(), ReachTask()
    run = LearningRun(Learner(dmp, config(n_updates=1, n_rollouts=2)), task)
    jobs = run.start_update()

    def no_rollout(*a, **k):
        raise AssertionError("the learner rolled a DMP out again to score a result")

    monkeypatch.setattr(run.learner.policy, "rollout", no_rollout)
    monkeypatch.setattr(Dmp, "rollout", no_rollout)
    rng = np.random.default_rng(0)
    n = dmp.n_steps
    q, qd_cmd, qdd_cmd, q_cmd = (rng.normal(size=(n, D)) for _ in range(4))
    out = Outcome("ok", t=dmp.times(), q=q, qd=np.zeros((n, D)), qdd=np.zeros((n, D)), q_cmd=q_cmd, qd_cmd=qd_cmd,
                  qdd_cmd=qdd_cmd)
    assert run.record(jobs[0].id, out)
    assert out.status == "ok"
    assert np.array_equal(out.costs, ReachTask().costs(q, qd_cmd, qdd_cmd))
    y, yd, ydd = task.calls[-1]
    assert np.array_equal(y, q) and np.array_equal(yd, qd_cmd) and np.array_equal(ydd, qdd_cmd)


def test_an_ok_result_without_the_commanded_trajectory_fails_with_a_reason():
    dmp = demo_dmp()
    run = LearningRun(Learner(dmp, config(n_updates=1, n_rollouts=2)), ReachTask())
    jobs = run.start_update()
    y, yd, ydd = dmp.rollout()
    bare = Outcome("ok", t=dmp.times(), q=y, qd=yd, qdd=ydd)
    assert run.record(jobs[0].id, bare)
    assert bare.status == "failed" and bare.costs is None
    assert "q_cmd" in bare.detail and "qdd_cmd" in bare.detail


def test_an_update_in_which_nothing_executed_is_stalled_and_says_why():
    dmp = demo_dmp()
    learner = Learner(dmp, config(n_updates=3, n_rollouts=3))
    run = LearningRun(learner, ReachTask())
    mean = learner.mean.copy()
    jobs = run.start_update()
    for j in jobs:
        run.record(j.id, Outcome("refused", f"velocity too high in rollout {j.index}"))
    rec = run.finish_update()
    assert rec.stalled and not rec.updated
    assert np.array_equal(learner.mean, mean)
    assert rec.reasons == [f"k{i} refused: velocity too high in rollout {i}" for i in range(4)]

    class Refuser:
        def execute(self, jobs):
            return [Outcome("failed", "simulation diverged") for _ in jobs]

    with pytest.raises(Stalled, match="update 1: no rollout executed.*k0 failed: simulation diverged") as err:
        run.drive(Refuser())
    assert err.value.record.stalled and run.update == 2


def test_runs_driven_together_learn_what_each_learns_alone_in_one_executor_call_per_step():
    dmp = demo_dmp()

    def runs():
        return [LearningRun(Learner(dmp, config(n_updates=3, n_rollouts=4, seed=seed)), ReachTask(), run_id=f"s{seed}")
                for seed in (1, 2)]

    alone = [run.drive(DmpExecutor(dmp)) for run in runs()]

    class Counting(DmpExecutor):
        calls = []

        def execute(self, jobs):
            self.calls.append(len(jobs))
            return super().execute(jobs)

    together, seen = runs(), [[], []]
    stalled = drive_together(together, Counting(dmp), [seen[0].append, seen[1].append])
    assert stalled == {}
    assert Counting.calls == [10, 10, 10, 2]              # both runs' jobs of each step in one call
    for a, b, records in zip(alone, together, seen):
        assert a.noise_free_costs == b.noise_free_costs
        np.testing.assert_array_equal(a.learner.mean, b.learner.mean)
        assert [r.update for r in records] == [0, 1, 2, 3]
    assert alone[0].noise_free_costs[-1] != alone[1].noise_free_costs[-1]


def test_a_run_that_stalls_stops_while_the_one_beside_it_goes_on():
    dmp = demo_dmp()
    runs = [LearningRun(Learner(dmp, config(n_updates=3, n_rollouts=3, seed=s)), ReachTask(), run_id=f"s{s}")
            for s in (1, 2)]

    class RefusesFirstRun(DmpExecutor):
        def execute(self, jobs):
            return [Outcome("refused", "joint limit") if j.id.startswith("s1-") else o
                    for j, o in zip(jobs, super().execute(jobs))]

    stalled = drive_together(runs, RefusesFirstRun(dmp))
    assert list(stalled) == [0] and "update 0: no rollout executed" in str(stalled[0])
    assert runs[0].update == 1 and runs[1].done and len(runs[1].noise_free_costs) == 4


def test_a_partly_executed_update_still_learns_and_lists_what_failed():
    dmp = demo_dmp()
    learner = Learner(dmp, config(n_updates=1, n_rollouts=4))
    run = LearningRun(learner, ReachTask())
    jobs = run.start_update()
    outs = DmpExecutor(dmp).execute(jobs)
    outs[1] = Outcome("refused", "position limit")
    run.record_many(zip([j.id for j in jobs], outs))
    rec = run.finish_update()
    assert rec.updated and not rec.stalled and rec.reasons == ["k1 refused: position limit"]


class CountingSim:
    """Stands in for ComputedTorqueSim.run: tracks perfectly, remembers the shape of every call."""

    def __init__(self):
        self.shapes = []

    def run(self, t, q, qd, qdd):
        self.shapes.append(np.shape(q))
        return SimpleNamespace(t=np.array(t), q=np.array(q) + 1e-3, qd=np.array(qd), qdd=np.array(qdd),
                               effort=np.zeros_like(q))


def count_rollouts(monkeypatch):
    calls = []
    original = Dmp.rollout

    def counted(self, theta=None, *a, **k):
        calls.append(np.shape(theta))
        return original(self, theta, *a, **k)

    monkeypatch.setattr(Dmp, "rollout", counted)
    return calls


@pytest.mark.parametrize("strategy", ["standard", "dual"])
def test_sim_executor_runs_an_update_as_one_batch(monkeypatch, strategy):
    dmp = demo_dmp()
    gen = ReferenceGenerator(dmp, wide_limits())
    sim = CountingSim()
    learner = Learner(dmp, config(strategy=strategy, n_updates=2, n_rollouts=4))
    run = LearningRun(learner, ReachTask())
    calls = count_rollouts(monkeypatch)
    records = []
    run.drive(SimExecutor(gen, sim), records.append)
    # 3 steps (2 updates and the final noise-free one): one batched DMP rollout and one simulator call each
    assert calls == [(5, D, dmp.n_basis), (5, D, dmp.n_basis), (1, D, dmp.n_basis)]
    assert sim.shapes == [(5, dmp.n_steps, D), (5, dmp.n_steps, D), (1, dmp.n_steps, D)]
    out = records[0].outcomes[2]
    assert out.status == "ok" and np.array_equal(out.q, out.q_cmd + 1e-3)
    ref = gen.reference(records[0].jobs[2].theta, records[0].jobs[2].theta_e)
    assert np.array_equal(out.q_cmd, ref.q) and np.array_equal(out.qdd_cmd, ref.qdd)


def test_sim_executor_turns_refusals_into_outcomes():
    dmp = demo_dmp()
    limits = wide_limits()
    gen = ReferenceGenerator(dmp, Limits(limits.joint_names, limits.q_lower, limits.q_upper, limits.v_max,
                                         np.full(D, 6.0)))
    jobs = LearningRun(Learner(dmp, config(variance=1e6, n_rollouts=6)), ReachTask()).start_update()
    outs = SimExecutor(gen, CountingSim()).execute(jobs)
    refused = [o for o in outs if o.status == "refused"]
    assert refused and all("acceleration" in o.detail for o in refused) and gen.refused == len(refused)
    assert outs[-1].status == "ok"                       # the noise-free demonstration stays below 4.6 rad/s^2


def transformation_system(dmp, theta):
    """Eq. 1 integrated here with an adaptive ODE solver, on the forcing term of ``theta`` held first-order (linear
    between the grid's samples): positions, velocities and accelerations on the grid, from ``(y0, yd0)``."""
    from scipy.integrate import solve_ivp

    t, f = dmp.times(), dmp.forcing(theta)
    az, bz, tau, g = dmp.alpha_z, dmp.beta_z, dmp.tau, dmp.goal

    def force(s):
        return np.array([np.interp(s, t, f[:, j]) for j in range(dmp.n_dof)])

    def rhs(s, state):
        y, v = state[:dmp.n_dof], state[dmp.n_dof:]
        return np.concatenate([v, (az * (bz * (g - y) - tau * v) + force(s)) / tau**2])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([dmp.y0, dmp.yd0]), t_eval=t, max_step=dmp.dt / 2,
                    rtol=1e-10, atol=1e-12)
    y, v = sol.y[:dmp.n_dof].T, sol.y[dmp.n_dof:].T
    return y, v, (az * (bz * (g - y) - tau * v) + f) / tau**2


def test_dmp_executor_rolls_an_update_out_in_one_call(monkeypatch):
    dmp = demo_dmp()
    jobs = LearningRun(Learner(dmp, config(n_rollouts=6)), ReachTask()).start_update()
    calls = count_rollouts(monkeypatch)
    outs = DmpExecutor(dmp).execute(jobs)
    assert calls == [(7, D, dmp.n_basis)]
    # each outcome is its own job's motion (Eq. 1 solved here independently), executed as commanded
    for job, o in zip(jobs, outs):
        y, yd, ydd = transformation_system(dmp, job.theta)
        assert np.allclose(o.t, dmp.times())
        for executed, commanded, expected in ((o.q, o.q_cmd, y), (o.qd, o.qd_cmd, yd), (o.qdd, o.qdd_cmd, ydd)):
            scale = np.abs(expected).max()
            assert np.abs(executed - expected).max() < 1e-6 * scale
            assert np.abs(commanded - expected).max() < 1e-6 * scale
    assert np.abs(outs[0].q - outs[-1].q).max() > 1e-3                  # the noisy jobs differ from the noise-free


def dual_learned_dmp():
    """A model as a dual run leaves it: fitted with a second layer of 5 kernels, then that layer learned."""
    from dataclasses import replace
    t = np.linspace(0, 1.0, 101)
    y, _, _ = minimum_jerk(np.zeros(D), np.array([0.6, -0.4, 0.2]), t)
    fitted = Dmp.fit(t, y, n_basis=8, n_exc=5, joint_names=["a", "b", "c"])
    return replace(fitted, theta_e=np.full((D, 5), 50.0))


@pytest.mark.parametrize("strategy", ["standard", "relevant", "dual"])
@pytest.mark.parametrize("coordination", ["none", 2, "cmu"])
def test_every_executor_executes_the_model_s_own_second_layer(strategy, coordination):
    """A learned second layer stays in the movement under every strategy: the in-process executor, the
    generator (and the simulator executor through it) and the model's own rollout agree, job by job."""
    dmp = dual_learned_dmp()
    own = dmp.rollout(from_rest=True)[0]
    assert np.max(np.abs(own - dmp.rollout(theta_e=np.zeros((D, 5)), from_rest=True)[0])) > 1e-2
    # off_span=keep: the noise-free policy is the model itself for every coordination (project would give the
    # model's projection onto span(K_co) for r = 2)
    learner = Learner(dmp, config(strategy=strategy, coordination=coordination, off_span="keep", n_rollouts=3))
    jobs = LearningRun(learner, ReachTask()).start_update()
    if coordination == "none" and strategy != "dual":
        assert jobs[-1].theta_e is None                  # "the model's own second layer", as the generator reads it
    gen = ReferenceGenerator(dmp, wide_limits())
    in_process = DmpExecutor(learner.policy.dmp, from_rest=True).execute(jobs)
    through_sim = SimExecutor(gen, CountingSim()).execute(jobs)
    for job, a, b in zip(jobs, in_process, through_sim):
        # the job's weights on the model, its own second layer where the job carries none
        want = dmp.rollout(job.theta, dmp.theta_e if job.theta_e is None else job.theta_e, from_rest=True)[0]
        ref = gen.reference(job.theta, job.theta_e)
        np.testing.assert_allclose(a.q_cmd, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ref.q, want, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(b.q_cmd, ref.q)
    # the noise-free job is the model itself
    np.testing.assert_allclose(in_process[-1].q_cmd, own, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gen.reference(jobs[-1].theta, jobs[-1].theta_e).q, own, rtol=0, atol=1e-9)


def test_a_second_layer_of_another_size_than_a_learned_one_is_refused():
    dmp = dual_learned_dmp()
    with pytest.raises(Refused, match="theta_e has 12 values: n_exc must be the model's own 5"):
        ReferenceGenerator(dmp, wide_limits()).reference(dmp.theta, np.zeros((D, 4)))
    with pytest.raises(ValueError, match="n_exc must be the model's own 5"):
        DmpExecutor(dmp).execute([SimpleNamespace(theta=dmp.theta, theta_e=np.zeros((D, 4)))])


def test_generator_starts_from_rest_and_says_so():
    moving = demo_dmp(cut=30)
    assert np.max(np.abs(moving.yd0)) > 0.1
    gen = ReferenceGenerator(moving, wide_limits())
    ref = gen.reference(moving.theta)
    assert np.array_equal(ref.qd[0], np.zeros(D))
    assert np.allclose(ref.q, moving.rollout(from_rest=True)[0])
    j = int(np.argmax(np.abs(moving.yd0)))
    assert gen.start_note and "from rest" in gen.start_note and moving.joint_names[j] in gen.start_note
    assert "\n" not in gen.start_note
    assert ReferenceGenerator(demo_dmp(), wide_limits()).start_note is None


def test_references_refuse_malformed_weight_sets_one_by_one():
    dmp = demo_dmp()
    gen = ReferenceGenerator(dmp, wide_limits())
    bad = dmp.theta.copy()
    bad[0, 0] = np.nan
    out = gen.references([dmp.theta, np.zeros(5), bad, dmp.theta + 1.0])
    assert [type(r).__name__ for r in out] == ["Reference", "Refused", "Refused", "Reference"]
    assert "theta has 5 values" in str(out[1]) and "NaN" in str(out[2]) and gen.refused == 2
    with pytest.raises(Refused, match="theta has 5 values"):
        gen.reference(np.zeros(5))


def test_learn_config_defaults_are_the_learner_nodes():
    """The node declares its defaults from LearnConfig; the shipped params file must not contradict them."""
    from pathlib import Path
    params = yaml.safe_load((Path(__file__).parents[2] / "config" / "learner.yaml").read_text())
    params = params["/**"]["ros__parameters"]
    defaults = LearnConfig()
    compared = 0
    for key, value in params.items():
        if hasattr(defaults, key):
            expected = getattr(defaults, key)
            if key == "floor" and expected is None:
                expected = -1.0
            assert value == expected, f"{key}: learner.yaml says {value!r}, LearnConfig {expected!r}"
            compared += 1
    assert compared == 16                 # every field of LearnConfig


@pytest.mark.parametrize("strategy", ["standard", "dual"])
def test_a_resumed_cmu_run_keeps_what_its_drops_moved_into_the_offset(strategy):
    """With off_span=keep a CMU drop changes the policy's fixed part; a checkpoint carries it, so a run resumed
    after drops learns exactly what the uninterrupted one learns."""
    dmp = demo_dmp()

    def make():
        cfg = config(strategy=strategy, coordination="cmu", off_span="keep", eta=1.0, n_updates=4, n_rollouts=4)
        return LearningRun(Learner(dmp, cfg), ReachTask())

    whole = make().drive(DmpExecutor(dmp))
    first = make()
    for _ in range(2):                                   # two updates, then a checkpoint
        jobs = first.start_update()
        first.record_many(zip([j.id for j in jobs], DmpExecutor(dmp).execute(jobs)))
        first.finish_update()
    arrays, meta = first.state()
    assert first.learner.r < D and np.any(arrays["offset_e" if strategy == "dual" else "offset"])
    resumed = make()
    resumed.restore(arrays, meta)
    resumed.drive(DmpExecutor(dmp))
    assert resumed.noise_free_costs == whole.noise_free_costs
    np.testing.assert_array_equal(resumed.learner.mean, whole.learner.mean)
    for a, b in zip(resumed.learner.weights(), whole.learner.weights()):
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b))


def test_a_checkpoint_without_the_fixed_parts_rebuilds_them_from_the_model():
    """A checkpoint written before the fixed parts were stored: the stored latent weights of the main layer are
    kept, its fixed part comes from the model, the second layer is the model's own plus what was learned."""
    dmp = demo_dmp()
    for strategy in ("standard", "dual"):
        def make(strategy=strategy):
            return LearningRun(Learner(dmp, config(strategy=strategy, coordination="cmu", eta=1.0, n_updates=2)),
                               ReachTask())
        run = make().drive(DmpExecutor(dmp))
        arrays, meta = run.state()
        assert run.learner.r < D
        back = make()
        back.restore({k: v for k, v in arrays.items() if k not in ("theta0_e", "offset", "offset_e")}, meta)
        for a, b in zip(back.learner.weights(), run.learner.weights()):
            assert (a is None) == (b is None) and (a is None or np.allclose(a, b, rtol=0, atol=1e-9))
        assert np.max(np.abs(back.learner.weights()[0] - dmp.theta)) > 1e-3      # CMU has projected it
