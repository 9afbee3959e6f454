"""ballbot_drake: the CMU ballbot of Nagarajan, Kantor and Hollis (2009) in
Drake's systems framework.

Importing it runs numpy's BLAS (OpenBLAS) on one thread, unless the
environment sets OPENBLAS_NUM_THREADS: the package multiplies small
matrices, for which OpenBLAS's worker threads cost far more than they
give, above all on a small machine whose cores Drake, the Monte Carlo
pool or other processes keep busy (docs/benchmarks.md)."""

import os

import threadpoolctl

from ballbot_drake.model import (
    PAPER_MAX_LEAN, BallbotParameters, BallbotPlant, BallbotPlant3D,
    BallbotPlant_, BallbotState, PARAMETER_NAMES, build_ballbot_3d)
from ballbot_drake.planning import SechBodyTrajectory
from ballbot_drake.simulation import (
    build_closed_loop, build_loop, generate, load_run, simulate)
from ballbot_drake.analysis import sweep

if "OPENBLAS_NUM_THREADS" not in os.environ:  # numpy is loaded by now
    threadpoolctl.threadpool_limits(1, user_api="blas")

__all__ = [
    "PAPER_MAX_LEAN", "BallbotParameters", "PARAMETER_NAMES", "BallbotPlant",
    "BallbotPlant_", "BallbotPlant3D", "BallbotState", "build_ballbot_3d",
    "SechBodyTrajectory", "build_closed_loop", "build_loop", "generate",
    "simulate", "load_run", "sweep",
]
