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
