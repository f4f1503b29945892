from dmp_learning.runtime.dispatch import Dispatcher


def test_spreads_over_workers_up_to_max_in_flight():
    d = Dispatcher(timeout=10, max_in_flight=2)
    d.set_workers(["/a", "/b"])
    d.submit([f"j{i}" for i in range(5)])
    sent = d.assign(0.0)
    assert len(sent) == 4 and {w for _, w in sent} == {"/a", "/b"}
    assert [w for _, w in sent].count("/a") == 2 and list(d.queue) == ["j4"]
    assert d.complete("j0", dict(sent)["j0"]) and d.assign(1.0) == [("j4", dict(sent)["j0"])]


def test_timeout_retries_elsewhere_then_gives_up():
    d = Dispatcher(timeout=5, max_attempts=2, max_in_flight=1)
    d.set_workers(["/a", "/b"])
    d.submit(["j"])
    (jid, first), = d.assign(0.0)
    assert d.expire(6.0) == [("j", first, False)]
    (_, second), = d.assign(6.0)
    assert second != first                                   # retried on the other worker
    assert d.expire(12.0) == [("j", second, True)] and d.idle


def test_lost_worker_requeues_and_late_result_is_accepted():
    d = Dispatcher(timeout=100, max_attempts=3)
    d.set_workers(["/a"])
    d.submit(["j"])
    d.assign(0.0)
    back, gave_up = d.set_workers([])                        # /a disappears (or discovery flickers)
    assert back == ["j"] and not gave_up and list(d.queue) == ["j"]
    assert d.complete("j", "/a")                             # its result still arrives: accepted, not re-run
    assert d.idle and not d.complete("j", "/a")              # a duplicate is ignored


def test_lost_worker_counts_attempts():
    d = Dispatcher(timeout=100, max_attempts=1)
    d.set_workers(["/a"])
    d.submit(["j"])
    d.assign(0.0)
    assert d.set_workers([]) == ([], ["j"]) and d.idle


def test_a_paused_worker_keeps_its_rollouts_gets_no_new_one_and_a_given_back_one_costs_no_try():
    d = Dispatcher(timeout=100, max_attempts=2, max_in_flight=1)
    d.set_workers(["/a"])
    d.submit(["j", "k"])
    assert d.assign(0.0) == [("j", "/a")]
    assert d.set_workers([], paused=["/a"]) == ([], [])     # paused, not gone: nothing requeued or given up
    assert d.give_back("j", "/a") and list(d.queue) == ["j", "k"]
    assert d.assign(1.0) == [] and not d.idle               # no rollout for a paused worker
    d.set_workers(["/a"])                                     # active again
    assert d.assign(2.0) == [("j", "/a")]
    assert d.attempt("j") == 2                                # a new request id for the new send ...
    assert d.set_workers([]) == (["j"], [])                   # ... but one try counted: lost once, 1 left
    assert not d.give_back("k", "/a")                         # not in flight: nothing to give back
