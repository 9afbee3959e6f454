"""The analysis layer: linear analysis of the wired closed loop, loop
margins, the friction describing function, region of attraction,
robustness studies and Monte Carlo."""

from ballbot_drake.analysis.linear import (
    LinearModel, closed_loop_linearization, plant_linearization)
from ballbot_drake.analysis.loop_margins import (
    Margins, broken_loop, closed_loop_with_gain, loop_gain, margins)
from ballbot_drake.analysis.friction import (
    LimitCycle, friction_loop, measure_limit_cycle,
    predict_friction_limit_cycle)
from ballbot_drake.analysis.roa import (
    LyapunovCertificate, lqr_lyapunov_certificate, roa_grid)
from ballbot_drake.analysis.profiles import compare, matched_limits
from ballbot_drake.analysis.robustness import max_push, mismatch_study
from ballbot_drake.analysis.monte_carlo import (
    ClusterLostError, MonteCarloSpec, montecarlo, read_results_file,
    sample_inputs)
from ballbot_drake.analysis.sample_runner import (
    NOISE_SETTINGS, QUIET_SETTINGS, SampleRunner, Study, sample_settings)
from ballbot_drake.analysis.sweep import SWEEP_NAMES, parse_vary, sweep

__all__ = [
    "LimitCycle", "LinearModel", "LyapunovCertificate", "Margins",
    "broken_loop", "closed_loop_linearization", "closed_loop_with_gain",
    "loop_gain", "lqr_lyapunov_certificate", "margins",
    "measure_limit_cycle", "plant_linearization",
    "predict_friction_limit_cycle", "roa_grid", "compare",
    "matched_limits", "MonteCarloSpec", "max_push", "mismatch_study",
    "montecarlo", "friction_loop", "sample_inputs", "ClusterLostError",
    "read_results_file", "NOISE_SETTINGS", "QUIET_SETTINGS",
    "SampleRunner", "sample_settings", "Study", "SWEEP_NAMES", "parse_vary",
    "sweep",
]
