"""Faults and hostile input: hangs time out, runs resume, no process
bombs, an unreachable cluster is reported quickly."""

import json
import os
import re
import time

import numpy as np
import pytest

from ballbot_drake.analysis import ClusterLostError, MonteCarloSpec, montecarlo
from ballbot_drake.parallel import Failed, ordered_map
from ballbot_drake.control import ControllerGains
from pool_items import (
    SlowToLoad, pid, record_sample, slow_record_sample, slow_square,
    square_or_hang)


def test_hanging_item_times_out_is_retried_once_and_reported():
    """The item that would hang for an hour is stopped at each of its two
    attempts (so the test ends), then reported; the others' results are
    kept."""
    timeout = 1.0
    start = time.monotonic()
    calls = []
    results = ordered_map(square_or_hang, [1, 2, 3, 4], workers=2,
                          timeout=timeout, on_result=lambda i, r:
                          calls.append(i))
    assert results[:2] == [1, 4]
    assert results[2] == Failed("timed out")
    assert results[3] == Failed("RuntimeError: bad sample")
    assert sorted(calls) == [0, 1, 2, 3]
    assert time.monotonic() - start >= 2 * timeout  # two attempts


def test_a_timeout_counts_the_items_run_not_the_workers_start():
    """Workers that take 2 s to load the function do not time out the
    instant items under a 1 s timeout."""
    assert ordered_map(SlowToLoad(), [1, 2, 3], workers=2,
                       timeout=1.0) == [1, 2, 3]


def test_never_more_workers_than_items():
    pids = ordered_map(pid, [0, 1], workers=50)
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


def test_results_file_and_resume(tmp_path):
    path = tmp_path / "results.jsonl"
    first = montecarlo(samples=3, seed=7, results_file=path,
                       sample_function=record_sample)
    lines = path.read_text().splitlines()
    assert [json.loads(line).get("index") for line in lines] == [
        None, 0, 1, 2]  # the run record, then the rows
    # Drop the last line: resume runs only that sample again.
    path.write_text("\n".join(lines[:3]) + "\n")
    ran = []

    def counting(args):
        ran.append(args[2])
        return record_sample(args)

    second = montecarlo(samples=3, seed=7, results_file=path, resume=True,
                        sample_function=counting)
    assert len(ran) == 1
    np.testing.assert_array_equal(first["errors"], second["errors"])
    np.testing.assert_array_equal(first["fell"], second["fell"])
    assert path.read_text().splitlines()[:3] == lines[:3]
    assert len(path.read_text().splitlines()) == 4
    path.write_text(lines[0] + "\n")  # interrupted before any sample
    third = montecarlo(samples=3, seed=7, results_file=path, resume=True,
                       sample_function=record_sample)
    np.testing.assert_array_equal(first["errors"], third["errors"])
    assert path.read_text().splitlines() == lines
    with pytest.raises(ValueError, match="exists: resume it"):
        montecarlo(samples=3, seed=7, results_file=path,
                   sample_function=record_sample)


@pytest.mark.parametrize("change, message", [
    ({"seed": 8}, "seed = 7, this one has seed = 8"),
    ({"target": (2.0, 1.0)}, r"target_m = \[1.0, 0.0\], this one has "
     r"target_m = \[2.0, 1.0\]"),
    ({"gains": ControllerGains(balance_kp=8000.0)},
     r"gains.balance_kp = 8255.\d+, this one has gains.balance_kp = "
     r"8000.0"),
    ({"samples": 4}, "samples = 3, this one has samples = 4"),
    ({"spec": MonteCarloSpec(sensor_noise=False)},
     "sensor_noise = true, this one has sensor_noise = false"),
])
def test_resume_refuses_a_file_of_another_run(tmp_path, change, message):
    path = tmp_path / "r.jsonl"
    run = dict(samples=3, seed=7, sample_function=record_sample)
    montecarlo(results_file=path, **run)
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:1: "
                       rf"written by a run with {message}; resume with the "
                       rf"options that wrote it"):
        montecarlo(results_file=path, resume=True, **{**run, **change})


#: A row's hostile edit -> the refusal (file:2, the row of sample 0).
HOSTILE_ROWS = [
    ({"error_m": None}, "error_m must be float, got None"),
    ({"error_m": "0.1"}, "error_m must be float, got '0.1'"),
    ({"error_m": -5}, r"error_m must be a finite distance >= 0 m, got -5"),
    ({"error_m": float("nan")}, "error_m must be a finite distance"),
    ({"index": 1.7}, "index must be int, got 1.7"),
    ({"index": 3}, r"index must be an integer in \[0, 3\), got 3"),
    ({"index": -1}, r"index must be an integer in \[0, 3\), got -1"),
    ({"index": 1}, "parameters of sample 1 is .*, not the drawn"),
    ({"fell": None}, "fell must be bool"),
    ({"failed": "timed out"}, "a row holds error_m and fell, or failed"),
    ({"noise_seed": 1}, "noise_seed of sample 0 is 1, not the drawn"),
    ({"initial_lean_deg": [0.0, 0.0]}, "initial_lean_deg of sample 0"),
    ({"parameters": {"m_body": 1.0}}, "parameters of sample 0 is"),
    ({"extra": 1}, "expected an object of"),
]


@pytest.mark.parametrize("edit, message", HOSTILE_ROWS)
def test_resume_refuses_a_bad_row_naming_line_and_field(
        tmp_path, edit, message):
    path = tmp_path / "r.jsonl"
    montecarlo(samples=3, seed=7, results_file=path,
               sample_function=record_sample)
    lines = path.read_text().splitlines()
    row = {**json.loads(lines[1]), **edit}
    path.write_text("\n".join([lines[0], json.dumps(row)] + lines[2:]))
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:2(:1)?"
                       rf": .*{message}"):
        montecarlo(samples=3, seed=7, results_file=path, resume=True,
                   sample_function=record_sample)


def test_resume_refuses_a_repeated_row_or_no_run_record(tmp_path):
    path = tmp_path / "r.jsonl"
    montecarlo(samples=3, seed=7, results_file=path,
               sample_function=record_sample)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2] + lines[1:2]))
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:3: "
                       "index 0 appears twice"):
        montecarlo(samples=3, seed=7, results_file=path, resume=True,
                   sample_function=record_sample)
    path.write_text("\n".join(lines[1:]))
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:1: the "
                       "first line must be the run record"):
        montecarlo(samples=3, seed=7, results_file=path, resume=True,
                   sample_function=record_sample)


def test_failed_samples_are_reported_not_missing(tmp_path):
    def failing(args):
        raise RuntimeError("diverged")

    out = montecarlo(samples=2, sample_function=failing,
                     results_file=tmp_path / "r.jsonl")
    assert out["failed"] == {0: "RuntimeError: diverged",
                             1: "RuntimeError: diverged"}
    assert out["success_rate"] == 0.0 and np.all(np.isnan(out["errors"]))


def test_interrupt_leaves_no_worker_and_keeps_finished_results(tmp_path):
    import multiprocessing
    path = tmp_path / "results.jsonl"

    def interrupt(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        montecarlo(samples=12, workers=2, seed=3, results_file=path,
                   sample_function=slow_record_sample, progress=interrupt)
    assert multiprocessing.active_children() == []
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert "run" in lines[0]
    assert len(lines) >= 3 and all("error_m" in line for line in lines[1:])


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
            ordered_map(slow_square, list(range(40)), scheduler=client,
                        on_result=close_after_two)
        assert len(e.value.completed) >= 2
        assert all(e.value.completed[i] == i * i for i in e.value.completed)
    finally:
        client.close()
        cluster.close()


def test_a_summary_of_nothing_says_so(capsys):
    """Every sample failed: the text names no median (the JSON's are
    null)."""
    from ballbot_drake.cli import build_parser
    from ballbot_drake.cli_run import (
        montecarlo_summary, print_montecarlo, resolve_run)
    args = build_parser().parse_args(["montecarlo", "--samples", "2"])
    result = montecarlo(samples=2, sample_function=_failing_sample)
    summary = montecarlo_summary(args, result, 1, resolve_run(args))
    assert summary["final_error_m"]["median"] is None
    print_montecarlo(summary, MonteCarloSpec())
    out = capsys.readouterr().out
    assert "2 failed; no sample finished;" in out and "median" not in out


def _failing_sample(args):
    raise RuntimeError("diverged")


def test_the_route_planner_has_a_time_budget():
    from ballbot_drake.planning import PlanningError
    from ballbot_drake.planning.maps import load_map
    from ballbot_drake.planning.route import plan_route
    room = load_map("room_with_box")
    assert plan_route(room, (0.5, 2.0), (3.5, 1.6)).sources == [2, 0, 3]
    with pytest.raises(PlanningError, match=r"the route \(GCS\) \(4 "
                       r"regions\) exceeded its time budget "
                       r"max_solve_time_s = 1e-06 s"):
        plan_route(room, (0.5, 2.0), (3.5, 1.6), max_solve_time_s=1e-6)
    with pytest.raises(ValueError, match="max_solve_time_s must be > 0"):
        plan_route(room, (0.5, 2.0), (3.5, 1.6), max_solve_time_s=0.0)


def _command(*argv, **popen):
    """The command line in a subprocess (the real entry: supervised)."""
    import subprocess
    import sys
    return subprocess.Popen(
        [sys.executable, "-m", "ballbot_drake.cli", *argv],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


@pytest.mark.timeout(240)
def test_timed_out_thread_samples_end_without_an_abort(tmp_path):
    """Samples timed out at once (twice each) on two threads: reported
    failed, the text says no sample finished, and the process exits 1,
    not SIGABRT from a thread left inside Drake."""
    run = _command("montecarlo", "--samples", "2", "--workers", "2",
                   "--sample-timeout", "0.001", cwd=tmp_path)
    out, err = run.communicate(timeout=200)
    assert "terminate called" not in err
    assert run.returncode == 1, err
    assert "2 failed; no sample finished" in out


@pytest.mark.timeout(240)
def test_sigint_stops_threaded_montecarlo_with_what_was_saved(tmp_path):
    """SIGINT once a sample is saved (no race with start-up): one line
    naming the samples saved, exit 130, within a few seconds; the file
    resumes."""
    import signal
    results = tmp_path / "r.jsonl"
    run = _command("montecarlo", "--samples", "40", "--workers", "2",
                   "--results", str(results))
    deadline = time.monotonic() + 200
    while not (results.exists() and len(
            results.read_text().splitlines()) >= 2):
        assert run.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    sent = time.monotonic()
    run.send_signal(signal.SIGINT)
    out, err = run.communicate(timeout=60)
    elapsed = time.monotonic() - sent
    saved = len(results.read_text().splitlines()) - 1
    assert run.returncode == 130, err
    assert err.splitlines()[-1] == (f"ballbot-drake montecarlo: "
                                    f"interrupted; {saved} samples saved "
                                    f"in {results}")
    assert "terminate called" not in err and elapsed < 5.0
    from ballbot_drake.analysis import read_results_file
    assert len(read_results_file(results)) == saved


@pytest.mark.timeout(120)
def test_sigterm_ends_a_command_stuck_in_c(tmp_path):
    """A command inside C code that holds the GIL (as a long solver call
    does: no Python signal handler runs) ends on SIGTERM all the same:
    killed after INTERRUPT_GRACE_S, the interrupted line, exit 130."""
    import signal
    import subprocess
    import sys
    script = (
        "import re, sys\n"
        "from ballbot_drake import cli\n"
        "args = cli.build_parser().parse_args(['scenarios'])\n"
        "def stuck(args):\n"
        "    print('ready', flush=True)\n"
        "    re.match(r'(a+)+$', 'a' * 64 + 'b')  # hours, in C\n"
        "args.run = stuck\n"
        "sys.exit(cli.run_supervised(args))\n")
    run = subprocess.Popen([sys.executable, "-c", script], text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert run.stdout.readline() == "ready\n"
    time.sleep(0.2)
    sent = time.monotonic()
    run.send_signal(signal.SIGTERM)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 130
    assert err.splitlines() == [
        "ballbot-drake scenarios: interrupted; nothing saved"]
    assert time.monotonic() - sent < 5.0


def test_a_run_longer_than_its_step_budget_is_refused_up_front():
    """Where the step count is known before the run (t_final over the
    largest integrator step, or over a discrete plant's period) and
    exceeds max_steps, simulate refuses at once."""
    from pydrake.systems.analysis import SimulatorConfig
    from ballbot_drake.simulation import build_loop, simulate
    loop = build_loop(None, path="separate")
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"t_final = 600 s at max_step_size "
                       r"1e-06 s takes at least 6e\+08 steps, more than "
                       r"max_steps = 5000000"):
        simulate(loop, t_final=600.0, simulator_config=SimulatorConfig(
            max_step_size=1e-6))
    multibody = build_loop(None, path="separate", plant="multibody",
                           multibody={"time_step_s": 1e-5})
    with pytest.raises(ValueError, match=r"t_final = 600 s at the discrete "
                       r"update period 1e-05 s takes at least 6e\+07"):
        simulate(multibody, t_final=600.0)
    assert time.perf_counter() - start < 10.0
