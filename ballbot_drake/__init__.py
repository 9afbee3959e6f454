"""ballbot_drake: the CMU ballbot of Nagarajan, Kantor and Hollis (2009) in
Drake's systems framework.

Importing it runs BLAS (OpenBLAS) on one thread, unless the environment
sets OPENBLAS_NUM_THREADS: the package multiplies small matrices, for
which OpenBLAS's worker threads cost far more than they give, above all
on a small machine whose cores Drake, the Monte Carlo pool or other
processes keep busy (docs/benchmarks.md).  Where that variable is unset,
the import sets it to 1, so that an OpenBLAS loaded later (scipy's own)
and the processes started from here on start on one thread, and limits
numpy's OpenBLAS, if it was loaded before, to one thread.

The names below load their subpackage (and Drake) on first use, so that
``import ballbot_drake.parallel`` (what a process pool's worker imports
first) does not load Drake."""

import importlib
import os

if "OPENBLAS_NUM_THREADS" not in os.environ:
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    import numpy  # noqa: F401  (its OpenBLAS, if it was loaded before)
    import threadpoolctl
    threadpoolctl.threadpool_limits(1, user_api="blas")

#: Each exported name -> the subpackage that defines it.
_HOMES = {
    "PAPER_MAX_LEAN": "model", "BallbotParameters": "model",
    "BallbotPlant": "model", "BallbotPlant3D": "model",
    "BallbotPlant_": "model", "BallbotState": "model",
    "PARAMETER_NAMES": "model", "build_ballbot_3d": "model",
    "SechBodyTrajectory": "planning",
    "build_closed_loop": "simulation", "build_loop": "simulation",
    "generate": "simulation", "load_run": "simulation",
    "simulate": "simulation", "sweep": "analysis",
}

__all__ = list(_HOMES)


def __getattr__(name):
    if name in _HOMES:
        module = importlib.import_module(f"{__name__}.{_HOMES[name]}")
        value = getattr(module, name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as error:
        if error.name != f"{__name__}.{name}":
            raise
        raise AttributeError(
            f"module {__name__!r} has no attribute {name!r}") from None


#: The subpackages, which load on first use as attributes too.
_SUBPACKAGES = ("model", "planning", "control", "simulation", "analysis",
               "views")


def __dir__():
    return sorted(set(globals()) | set(_HOMES) | set(_SUBPACKAGES))
