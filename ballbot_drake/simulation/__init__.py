"""The simulation layer: the plan as sources, the closed-loop Diagram
(ClosedLoopConfig, build_closed_loop) and its generated path (generate),
its simulation with Drake's Simulator, and the named scenarios."""

from ballbot_drake.simulation.builder import (
    CONTROLLER_INPUTS, CONTROLLER_OUTPUT, ClosedLoop, PlantPorts,
    add_plants, build_closed_loop)
from ballbot_drake.simulation.config import (
    CONTROLLERS, LOOP_BREAKS, PLANT_MODELS, ClosedLoopConfig)
from ballbot_drake.simulation.generated import (
    PATHS, build_loop, generate, generation_refusal)
from ballbot_drake.simulation.scenarios import (
    GOAL_TOLERANCE, PROFILES, SPEED_TOLERANCE, Scenario, goal_verdict,
    find_scenario, load_scenarios,
    run_arc, run_balance, run_move_1m, run_move_3d, run_open_loop, run_plan,
    run_scenario, settle_time)
from ballbot_drake.simulation.simulator import (
    DEFAULT_SIMULATOR_CONFIG, FAST_SIMULATOR_CONFIG, INTEGRATORS, MAX_STEPS,
    MAX_WALL_S, advance, simulate)
from ballbot_drake.simulation.runs import (
    SimulationResult, load_run, run_labels, settling_metrics)
from ballbot_drake.simulation.sources import (
    plan_source, plane_trajectories, stacked_plan)

from ballbot_drake.simulation.navigation import (
    executed_path, run_arc_corridor, run_navigation)

__all__ = [
    "ClosedLoop", "SimulationResult", "build_closed_loop", "generate",
    "generation_refusal", "build_loop", "PATHS",
    "plane_trajectories", "simulate", "Scenario",
    "find_scenario", "load_scenarios", "run_arc", "run_balance",
    "run_move_1m", "run_move_3d", "run_open_loop", "settle_time",
    "CONTROLLER_INPUTS", "CONTROLLER_OUTPUT", "PlantPorts", "add_plants",
    "CONTROLLERS", "LOOP_BREAKS", "PLANT_MODELS", "ClosedLoopConfig",
    "PROFILES", "GOAL_TOLERANCE", "SPEED_TOLERANCE", "goal_verdict",
    "run_plan", "run_scenario", "DEFAULT_SIMULATOR_CONFIG",
    "FAST_SIMULATOR_CONFIG", "plan_source",
    "executed_path", "run_arc_corridor", "run_navigation",
    "stacked_plan", "advance", "MAX_STEPS", "INTEGRATORS", "MAX_WALL_S",
    "load_run", "run_labels", "settling_metrics",
]
