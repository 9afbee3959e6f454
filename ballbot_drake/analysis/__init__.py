"""The analysis layer: linear analysis of the wired closed loop, loop
margins, the friction describing function, region of attraction,
robustness studies and Monte Carlo."""

from ballbot_drake.analysis.linear import (
    LimitCycle, LinearModel, LyapunovCertificate, Margins, broken_loop,
    closed_loop_linearization, closed_loop_with_gain, loop_gain,
    lqr_lyapunov_certificate, margins, measure_limit_cycle,
    plant_linearization, predict_friction_limit_cycle, roa_grid)
from ballbot_drake.analysis.profiles import compare, matched_limits
from ballbot_drake.analysis.robustness import (
    MonteCarloSpec, max_push, mismatch_study, montecarlo)

__all__ = [
    "LimitCycle", "LinearModel", "LyapunovCertificate", "Margins",
    "broken_loop", "closed_loop_linearization", "closed_loop_with_gain",
    "loop_gain", "lqr_lyapunov_certificate", "margins",
    "measure_limit_cycle", "plant_linearization",
    "predict_friction_limit_cycle", "roa_grid", "compare",
    "matched_limits", "MonteCarloSpec", "max_push", "mismatch_study",
    "montecarlo",
]
