"""The simulation layer: the closed-loop Diagram, its simulation with
Drake's Simulator, and the named scenarios."""

from ballbot_drake.simulation.closed_loop import (
    INTEGRATORS, ClosedLoop, PlanSource, SimulationResult,
    build_closed_loop, plane_trajectories, simulate)
from ballbot_drake.simulation.scenario_files import (
    Scenario, find_scenario, load_scenarios)
from ballbot_drake.simulation.scenarios import (
    run_arc, run_balance, run_move_1m, run_move_3d, run_open_loop,
    settle_time)

__all__ = [
    "INTEGRATORS", "ClosedLoop", "PlanSource", "SimulationResult",
    "build_closed_loop", "plane_trajectories", "simulate", "Scenario",
    "find_scenario", "load_scenarios", "run_arc", "run_balance",
    "run_move_1m", "run_move_3d", "run_open_loop", "settle_time",
]
