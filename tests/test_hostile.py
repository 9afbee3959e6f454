"""Faults and hostile input: hangs time out, runs resume, no process
bombs, an unreachable cluster is reported quickly."""

import json
import os
import time

import numpy as np
import pytest

from ballbot_drake.analysis import ClusterLostError, montecarlo
from ballbot_drake.parallel import Failed, ordered_map


def _square_or_hang(x):
    """Test-only item function: hangs (for an hour) on 3, fails on 4."""
    if x == 3:
        time.sleep(3600)
    if x == 4:
        raise RuntimeError("bad sample")
    return x * x


def _pid(_):
    return os.getpid()


def test_hanging_item_times_out_is_retried_once_and_reported():
    """The item that would hang for an hour is stopped at each of its two
    attempts (so the test ends), then reported; the others' results are
    kept."""
    timeout = 1.0
    start = time.monotonic()
    calls = []
    results = ordered_map(_square_or_hang, [1, 2, 3, 4], workers=2,
                          timeout=timeout, on_result=lambda i, r:
                          calls.append(i))
    assert results[:2] == [1, 4]
    assert results[2] == Failed("timed out")
    assert results[3] == Failed("RuntimeError: bad sample")
    assert sorted(calls) == [0, 1, 2, 3]
    assert time.monotonic() - start >= 2 * timeout  # two attempts


_LOADED = []


def _load_slowly():
    if not _LOADED:  # once per process, as a module's import is
        time.sleep(2.0)
        _LOADED.append(True)
    return _SlowToLoad()


class _SlowToLoad:
    """An item function whose first unpickling in a worker takes 2 s, as
    a heavy import does."""

    def __reduce__(self):
        return _load_slowly, ()

    def __call__(self, x):
        return x


def test_a_timeout_counts_the_items_run_not_the_workers_start():
    """Workers that take 2 s to load the function do not time out the
    instant items under a 1 s timeout."""
    assert ordered_map(_SlowToLoad(), [1, 2, 3], workers=2,
                       timeout=1.0) == [1, 2, 3]


def test_never_more_workers_than_items():
    pids = ordered_map(_pid, [0, 1], workers=50)
    assert len(set(pids)) <= 2 and os.getpid() not in pids


def test_worker_cap():
    cap = 4 * os.cpu_count()
    with pytest.raises(ValueError, match=rf"workers = {cap + 1} is above "
                       r"4 x the .*force_workers"):
        montecarlo(samples=2, workers=cap + 1)
    with pytest.raises(ValueError, match="samples must be an integer"):
        montecarlo(samples=2.5)
    with pytest.raises(ValueError, match=r"sample_timeout must be in"):
        montecarlo(samples=2, sample_timeout=-1)


def test_unreachable_scheduler_fails_within_connect_timeout():
    pytest.importorskip("distributed")
    start = time.monotonic()
    with pytest.raises(ClusterLostError, match="cannot reach the Dask "
                       r"scheduler tcp://127.0.0.1:9 within 1 s"):
        montecarlo(samples=2, scheduler="tcp://127.0.0.1:9",
                   connect_timeout=1.0)
    assert time.monotonic() - start < 10


def _record_sample(args):
    plant, leans, seed, key = args
    return float(abs(leans[0])), bool(seed % 2)


def test_results_file_and_resume(tmp_path):
    path = tmp_path / "results.jsonl"
    first = montecarlo(samples=3, seed=7, results_file=path,
                       sample_function=_record_sample)
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [line["index"] for line in lines] == [0, 1, 2]
    # Drop the last line: resume runs only that sample again.
    path.write_text("\n".join(json.dumps(line) for line in lines[:2])
                    + "\n")
    ran = []

    def counting(args):
        ran.append(args[2])
        return _record_sample(args)

    second = montecarlo(samples=3, seed=7, results_file=path, resume=True,
                        sample_function=counting)
    assert len(ran) == 1
    np.testing.assert_array_equal(first["errors"], second["errors"])
    np.testing.assert_array_equal(first["fell"], second["fell"])
    assert len(path.read_text().splitlines()) == 3


def test_failed_samples_are_reported_not_missing(tmp_path):
    def failing(args):
        raise RuntimeError("diverged")

    out = montecarlo(samples=2, sample_function=failing,
                     results_file=tmp_path / "r.jsonl")
    assert out["failed"] == {0: "RuntimeError: diverged",
                             1: "RuntimeError: diverged"}
    assert out["success_rate"] == 0.0 and np.all(np.isnan(out["errors"]))


def _slow_record_sample(args):
    time.sleep(0.3)
    return _record_sample(args)


def _slow_square(x):
    time.sleep(0.3)
    return x * x


def test_interrupt_leaves_no_worker_and_keeps_finished_results(tmp_path):
    import multiprocessing
    path = tmp_path / "results.jsonl"

    def interrupt(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        montecarlo(samples=12, workers=2, seed=3, results_file=path,
                   sample_function=_slow_record_sample, progress=interrupt)
    assert multiprocessing.active_children() == []
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(lines) >= 2 and all("error_m" in line for line in lines)


def test_lost_dask_scheduler_raises_cluster_lost_with_completed():
    pytest.importorskip("distributed")
    import threading
    from distributed import Client, LocalCluster
    from ballbot_drake.parallel import ClusterLostError
    cluster = LocalCluster(n_workers=1, threads_per_worker=1,
                           processes=False, dashboard_address=":0")
    client = Client(cluster)
    seen = []
    try:
        def close_after_two(index, result):
            seen.append(index)
            if len(seen) == 2:
                threading.Thread(target=cluster.close).start()

        with pytest.raises(ClusterLostError, match="cluster was lost") as e:
            ordered_map(_slow_square, list(range(40)), scheduler=client,
                        on_result=close_after_two)
        assert len(e.value.completed) >= 2
        assert all(e.value.completed[i] == i * i for i in e.value.completed)
    finally:
        client.close()
        cluster.close()
