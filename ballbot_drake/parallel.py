"""Local process pools for the embarrassingly parallel studies."""

import concurrent.futures
import contextlib
import dataclasses
import functools
import multiprocessing
import os
import threading
import time

# Each worker runs one single-threaded solve or simulation at a time; BLAS
# or OpenMP threads inside the workers would only oversubscribe the cores.
_SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                  "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def process_pool(workers, initializer=None, initargs=()):
    """A spawn-context Pool whose workers run single-threaded numerics."""
    saved = {key: os.environ.get(key) for key in _SINGLE_THREAD}
    os.environ.update(_SINGLE_THREAD)
    try:
        context = multiprocessing.get_context("spawn")
        with context.Pool(workers, initializer=initializer,
                          initargs=initargs) as pool:
            yield pool
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class ClusterLostError(RuntimeError):
    """The Dask scheduler was lost (or never reached) during an
    ordered_map; ``completed`` holds {index: result} of what finished."""

    def __init__(self, message, completed=None):
        super().__init__(message)
        self.completed = dict(completed or {})


@dataclasses.dataclass(frozen=True)
class Failed:
    """In place of a result: the item failed ("timed out" after its
    retries, or the exception its function raised)."""
    reason: str


def ordered_map(function, items, *, workers=1, scheduler=None,
                progress=None, timeout=None, retries=1, on_result=None,
                connect_timeout=5.0, threads=False):
    """[function(item) for item in items], in order, computed in this
    process (workers = 1), on a local process pool (at most
    len(items) processes), on local threads (``threads``: for a function
    that releases the GIL, such as Drake's AdvanceTo without Python
    systems; called as function(item, stop=threading.Event)) or on a
    Dask cluster (``scheduler``: an address "tcp://..." or a
    distributed.Client).

    ``timeout`` (s, threads, pool and Dask only): an item running longer
    is stopped (its pool restarted; on Dask its future cancelled; on a
    thread its stop event set, its result ignored: the function should
    end soon after, as simulate(stop=...) does) and resubmitted up to
    ``retries`` times, then given as Failed("timed out").  An item whose
    function raises is Failed("<error>").
    ``on_result(index, result)`` and ``progress(done, total)`` are called
    as results arrive.  However it ends (an interrupt too), the pool's
    processes are terminated, the threads' stop events set and the
    threads waited for, before it returns or raises.  A Dask scheduler
    not reached within ``connect_timeout`` s, or lost during the run, is
    a ClusterLostError carrying what completed."""
    items = list(items)
    tracker = _Tracker(len(items), progress, on_result)
    if scheduler is not None:
        try:
            _run_scheduled(
                _DaskBackend(function, scheduler, connect_timeout), items,
                tracker, timeout, retries)
        except ClusterLostError as e:
            e.completed = dict(tracker.results)
            raise
    elif workers == 1 or len(items) <= 1:
        for index, item in enumerate(items):
            tracker.finish(index, _call(function, item))
    else:
        backend = _ThreadBackend if threads else _PoolBackend
        _run_scheduled(backend(function, min(workers, len(items))),
                       items, tracker, timeout, retries)
    return [tracker.results[i] for i in range(len(items))]


def _call(function, item):
    try:
        return function(item)
    except Exception as e:  # a failed item, reported in its place
        return Failed(f"{type(e).__name__}: {e}")


class _Tracker:
    """The results so far, with the callbacks."""

    def __init__(self, total, progress, on_result):
        self.total, self.results = total, {}
        self._progress, self._on_result = progress, on_result

    def finish(self, index, result):
        self.results[index] = result
        if self._on_result:
            self._on_result(index, result)
        if self._progress:
            self._progress(len(self.results), self.total)


def _run_scheduled(backend, items, tracker, timeout, retries):
    """Keeps at most backend.slots items in flight, times them out and
    resubmits them; ends the backend's processes however it exits."""
    queue = list(range(len(items)))
    attempts = dict.fromkeys(queue, 0)
    running = {}  # index -> (handle, start time)
    try:
        while queue or running:
            while queue and len(running) < backend.slots():
                index = queue.pop(0)
                attempts[index] += 1
                running[index] = (backend.submit(items[index]),
                                  time.monotonic())
            for index, outcome in backend.wait(running, 0.05):
                del running[index]
                tracker.finish(index, outcome)
            if timeout is None:
                continue
            now = time.monotonic()
            late = [i for i, (_, t) in running.items() if now - t > timeout]
            if not late:
                continue
            others = backend.stop(running, late)
            for index in late:
                del running[index]
                if attempts[index] > retries:
                    tracker.finish(index, Failed("timed out"))
                else:
                    queue.insert(0, index)
            for index in others:  # stopped with the pool, not their fault
                del running[index]
                attempts[index] -= 1
                queue.insert(0, index)
    finally:
        backend.close()


#: How long a pool's workers may take to start (spawn and import).
_START_UP_S = 120.0


def _loaded(ready, function):
    """A pool worker's initializer: ``function`` arrived with it (its
    module imported); tells the parent."""
    ready.release()


class _PoolBackend:
    """A spawn pool of single-threaded workers, opened at the first
    submit; stopping an item closes the pool (every running item is
    resubmitted, to a new pool)."""

    def __init__(self, function, workers):
        self._function, self._workers = function, workers
        self._stack = self._pool = None

    def _open(self):
        """A new pool, returned once every worker has unpickled the
        function (imported its module): an item's timeout counts its own
        run, not the workers' start-up."""
        self._stack = contextlib.ExitStack()
        ready = multiprocessing.get_context("spawn").Semaphore(0)
        try:
            pool = self._stack.enter_context(process_pool(
                self._workers, _loaded, (ready, self._function)))
            for _ in range(self._workers):
                if not ready.acquire(timeout=_START_UP_S):
                    raise RuntimeError(
                        f"the process pool's workers did not start "
                        f"(import {self._function!r}) within "
                        f"{_START_UP_S:g} s")
        except BaseException:
            self._stack.close()
            raise
        return pool

    def slots(self):
        return self._workers

    def submit(self, item):
        if self._pool is None:
            self._pool = self._open()
        return self._pool.apply_async(_call, (self._function, item))

    def wait(self, running, seconds):
        time.sleep(seconds)
        return [(i, h.get()) for i, (h, _) in list(running.items())
                if h.ready()]

    def stop(self, running, late):
        self.close()
        return [i for i in running if i not in late]

    def close(self):
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._stack.close()
            self._pool = None


#: How long (s) an ordered_map on threads waits at its end for the
#: threads still running (abandoned, or interrupted) to see their stop: a
#: thread left inside Drake's C++ when the interpreter exits aborts it.
THREAD_STOP_WAIT_S = 60.0


class _ThreadBackend:
    """Daemon threads of this process, one per item in flight, each
    calling function(item, stop=event): a late item's event is set (its
    result is dropped), and at the end (or an interrupt) every event is
    set and the threads are waited for, at most THREAD_STOP_WAIT_S."""

    def __init__(self, function, workers):
        self._function, self._workers = function, workers
        self._threads = {}  # future -> (thread, its stop event)

    def slots(self):
        return self._workers

    def submit(self, item):
        future, stop = concurrent.futures.Future(), threading.Event()
        function = functools.partial(self._function, stop=stop)

        def work():
            future.set_result(_call(function, item))
        thread = threading.Thread(target=work, daemon=True)
        self._threads[future] = (thread, stop)
        thread.start()
        return future

    def wait(self, running, seconds):
        futures = {h: i for i, (h, _) in running.items()}
        done, _ = concurrent.futures.wait(
            futures, timeout=seconds,
            return_when=concurrent.futures.FIRST_COMPLETED)
        return [(futures[f], f.result()) for f in done]

    def stop(self, running, late):
        for index in late:
            self._threads[running[index][0]][1].set()
        return []

    def close(self):
        for _, stop in self._threads.values():
            stop.set()
        deadline = time.monotonic() + THREAD_STOP_WAIT_S
        for thread, _ in self._threads.values():
            thread.join(max(0.0, deadline - time.monotonic()))


class _DaskBackend:
    """A Dask cluster; a timed-out future is cancelled and resubmitted
    under a new key."""

    def __init__(self, function, scheduler, connect_timeout):
        try:
            from distributed import Client
        except ImportError as e:
            raise ValueError("a Dask scheduler needs the 'distributed' "
                             "package (pip install 'ballbot_drake[dask]')"
                             ) from e
        self._function = function
        self._own = not isinstance(scheduler, Client)
        try:
            self._client = Client(scheduler, timeout=connect_timeout) \
                if self._own else scheduler
        except (OSError, TimeoutError) as e:
            raise ClusterLostError(
                f"cannot reach the Dask scheduler {scheduler} within "
                f"{connect_timeout:g} s") from e

    def _lost(self, error):
        return ClusterLostError(
            f"the Dask cluster was lost ({type(error).__name__})")

    def slots(self):
        try:
            return max(1, sum(self._client.nthreads().values()))
        except Exception as e:
            raise self._lost(e) from e

    def submit(self, item):
        return self._client.submit(_call, self._function, item, pure=False)

    def wait(self, running, seconds):
        from distributed import wait
        futures = [h for h, _ in running.values()]
        try:
            wait(futures, timeout=seconds, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        except Exception as e:
            raise self._lost(e) from e
        done = []
        for index, (future, _) in list(running.items()):
            if future.status == "finished":
                done.append((index, future.result()))
            elif future.status in ("cancelled", "lost", "error"):
                raise self._lost(RuntimeError(future.status))
        return done

    def stop(self, running, late):
        self._client.cancel([running[i][0] for i in late])
        return []

    def close(self):
        if self._own:
            self._client.close(timeout=2)

