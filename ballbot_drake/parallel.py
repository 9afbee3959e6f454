"""Local process pools for the embarrassingly parallel studies."""

import contextlib
import multiprocessing
import os

# Each worker runs one single-threaded solve or simulation at a time; BLAS
# or OpenMP threads inside the workers would only oversubscribe the cores
# (measured: 2 workers were slower than 1 without this).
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


def ordered_map(function, items, *, workers=1, scheduler=None,
                progress=None):
    """[function(item) for item in items], in order, computed in this
    process (workers = 1), on a local process pool or on a Dask cluster
    (``scheduler``: an address "tcp://..." or a distributed.Client).
    ``progress(done, total)`` is called as results arrive."""
    items = list(items)
    total = len(items)
    if scheduler is not None:
        return _dask_map(function, items, scheduler, progress)
    results = []
    if workers == 1:
        for item in items:
            results.append(function(item))
            if progress:
                progress(len(results), total)
        return results
    with process_pool(workers) as pool:
        for result in pool.imap(function, items):
            results.append(result)
            if progress:
                progress(len(results), total)
    return results


def _dask_map(function, items, scheduler, progress):
    """ordered_map on a Dask cluster."""
    try:
        from distributed import Client, as_completed
    except ImportError as e:
        raise ValueError("a Dask scheduler needs the 'distributed' "
                         "package (pip install 'ballbot_drake[dask]')"
                         ) from e
    total = len(items)
    client = scheduler if isinstance(scheduler, Client) else \
        Client(scheduler)
    try:
        futures = client.map(function, items, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        results = [None] * total
        for done, future in enumerate(as_completed(futures), start=1):
            results[index[future.key]] = future.result()
            if progress:
                progress(done, total)
        return results
    finally:
        if client is not scheduler:
            client.close()


def terminal_progress(done, total, stream=None):
    """A one-line progress bar, only on a terminal."""
    import sys
    stream = sys.stderr if stream is None else stream
    if not stream.isatty():
        return
    width = 30
    filled = int(width * done / total)
    stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] "
                 f"{done}/{total}")
    if done == total:
        stream.write("\n")
    stream.flush()
