"""The runner of a batch's tasks, in this process: order, the first failure as a serial loop raises it, refusals."""

import warnings

import pytest

from isu_bench.rig.cluster import Runner, Where, check_address
from isu_bench.rig.errors import DataError, IsuError

ran = []


def _task(k):
    ran.append(k)
    if k in (3, 5):
        raise DataError(f"file{k}.csv: no steady cycles (item {k})")
    if k == 1:
        warnings.warn("a note from item 1", UserWarning)
    return k * k


def test_the_results_come_in_the_items_order_and_the_first_failure_is_raised_as_a_serial_loop_raises_it():
    ran.clear()
    with Runner(Where(serial=True)) as runner:
        assert runner.map(_task, [2, 0, 4]) == [4, 0, 16]
        with pytest.raises(DataError) as caught:
            runner.map(_task, [0, 3, 5, 2])
    assert str(caught.value) == "file3.csv: no steady cycles (item 3)"  # the first in the items' order, not item 5
    assert ran == [2, 0, 4, 0, 3]  # nothing after the first failure ran
    with pytest.warns(UserWarning, match="a note from item 1"):  # a task's warning is shown here
        assert Runner(Where(serial=True)).map(_task, [1]) == [1]


@pytest.mark.parametrize("where, fact", [
    (dict(serial=True, workers=2), "--serial"),
    (dict(serial=True, scheduler="tcp://127.0.0.1:8786"), "--serial"),
    (dict(scheduler="tcp://127.0.0.1:8786", workers=2), "--workers"),
    (dict(workers=0), "0"),
])
def test_contradictory_or_impossible_places_are_refused_naming_the_flag(where, fact):
    with pytest.raises(IsuError, match=fact):
        Where(**where)


@pytest.mark.parametrize("text", ["localhost", "tcp://127.0.0.1", "tcp://127.0.0.1:http", "udp://127.0.0.1:8786",
                                  "tcp://:8786", "tcp://127.0.0.1:70000"])
def test_a_scheduler_address_without_a_host_and_port_is_refused_naming_it(text):
    with pytest.raises(IsuError, match="tcp://HOST:PORT") as caught:
        check_address(text, "--scheduler")
    assert repr(text) in str(caught.value)


def test_a_scheduler_address_is_read_from_the_flag_before_the_environment(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:9999")
    assert Where().address() == "tcp://127.0.0.1:9999"
    assert Where(scheduler="127.0.0.1:8786").address() == "tcp://127.0.0.1:8786"
    assert Where(serial=True).address() is None  # --serial never asks the environment
    assert Where(workers=2).address() is None  # nor does a local cluster asked for
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "nowhere")
    with pytest.raises(IsuError, match="DASK_SCHEDULER_ADDRESS"):
        Where().address()


def test_by_default_a_local_cluster_is_started_only_when_the_rest_of_the_batch_would_take_longer_here(monkeypatch):
    import isu_bench.rig.cluster as cluster

    monkeypatch.setattr(cluster, "local_workers", lambda asked: 2 if asked is None else asked)
    runner = Runner(Where())
    # the paper's campaign: 44 files, however slow each, stays here (a small batch never pays a start-up)
    assert not runner._worth_starting([0.9, 0.5, 0.5], 41)
    assert runner._worth_starting([0.9, 0.1, 0.1], 97) == (97 * 0.1 > cluster.LOCAL_WORTH_S)
    assert runner._worth_starting([0.3, 0.3, 0.3], 100)  # 30 s left: a cluster's start-up pays
    assert not runner._worth_starting([0.3, 0.3], 100)  # judged after the probe only
    assert not runner._worth_starting([5.0, 5.0, 5.0], 3)  # too few left to share between two workers
    assert not Runner(Where(serial=True))._worth_starting([0.3, 0.3, 0.3], 100)
    monkeypatch.setattr(cluster, "local_workers", lambda asked: 1 if asked is None else asked)
    assert not Runner(Where())._worth_starting([0.3, 0.3, 0.3], 100)  # one core: nothing to gain
