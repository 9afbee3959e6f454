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
