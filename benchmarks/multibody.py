"""Real-time factor of the 3D MultibodyPlant ballbot on the (1, 1) m move
(paper Fig. 7-10) with the paper's PID cascade through
build_closed_loop(plant="multibody"), at the plant's 1 ms step, against
the planar plants.

Prints a table: simulated time, wall and CPU time (the CPU time is this
process's, less sensitive to other jobs on a shared machine), the
real-time factors, the integrator's steps and the final error; then the
plant alone and the bare MultibodyPlant, each with its cost per 1 ms
step.

On this plant the cascade is digital (discrete at the plant's step,
simulation/digital.py), so the loop has no continuous state and a
Simulator takes only the 1 ms discrete steps (the integrator options do
nothing).  The rows split the cost of a step: the bare MultibodyPlant
(Drake's SAP step with the robot's one contact and one ball
constraint), the plant alone (with its drive and ball-body friction
system, signal chain and floor log), and the whole loop, with and
without simulate()'s per-step monitor ("bare Simulator").  On a shared
machine compare variants in lockstep, not run after run.

    python benchmarks/multibody.py [--repeats N]
"""

import argparse
import time

import numpy as np

from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig

from ballbot_drake.model import (
    BallbotMultibody, BallbotParameters, MultibodyParameters,
    PAPER_MAX_LEAN)
from ballbot_drake.model.multibody import register_geometry
from ballbot_drake.model.multibody_chain import add_contact_robot
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import build_loop, simulate

#: (label, closed-loop options, simulate options; None: bare Simulator)
CASES = (
    ("multibody mu=0.5 (default)", dict(plant="multibody"), {}),
    ("multibody mu=1", dict(plant="multibody", floor_friction=1.0), {}),
    ("multibody mu=0.5, logs 10 ms", dict(plant="multibody",
                                         log_period_s=0.01), {}),
    ("multibody mu=0.5, bare Simulator", dict(plant="multibody"), None),
    ("multibody, LQR (continuous), rk3", dict(
        plant="multibody", controller="lqr"),
     dict(simulator_config=SimulatorConfig(
         integration_scheme="runge_kutta3", accuracy=1e-3,
         max_step_size=1e-3))),
    ("planar, generated (default)", dict(plant="planar"), {}),
)


def run_case(plan, loop_options, simulate_options, settle=8.0):
    """(sim time, wall, cpu, steps, final error) of one run (s, m);
    simulate_options None: a bare Simulator's AdvanceTo."""
    loop = build_loop(plan, **loop_options)
    if simulate_options is None:
        return run_bare(loop, plan.tf + settle)
    cpu = time.process_time()
    wall = time.perf_counter()
    result = simulate(loop, settle_time=settle, **simulate_options)
    wall = time.perf_counter() - wall
    cpu = time.process_time() - cpu
    m = result.metrics
    error = float(np.hypot(m["final_position_m"][0] - 1.0,
                           m["final_position_m"][1] - 1.0))
    return m["sim_time_s"], wall, cpu, m["integrator_steps"], error


def run_bare(loop, t_final):
    """run_case of the loop in a bare Simulator (no monitor; one
    AdvanceTo without pydrake's per-step Ctrl-C check): the final error
    from the plant's ball-centre output."""
    simulator = Simulator(loop.diagram)
    simulator.Initialize()
    cpu, wall = time.process_time(), time.perf_counter()
    simulator.AdvanceTo(t_final, interruptible=False)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    plant = loop.plant("x")
    x, y = plant.GetOutputPort("position").Eval(
        plant.GetMyContextFromRoot(simulator.get_context()))[:2]
    return (t_final, wall, cpu,
            simulator.get_integrator().get_num_steps_taken(),
            float(np.hypot(x - 1.0, y - 1.0)))


def plant_alone(t_final=10.0):
    """(sim time, wall, cpu) of the contact plant alone, standing with zero
    torque (no controllers, no continuous state)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(BallbotMultibody(discrete_only=True))
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    for name in ("torque_x", "torque_y", "body_force_x", "body_force_y"):
        builder.Connect(zero.get_output_port(), plant.GetInputPort(name))
    simulator = Simulator(builder.Build())
    cpu, wall = time.process_time(), time.perf_counter()
    simulator.AdvanceTo(t_final, interruptible=False)
    return (t_final, time.perf_counter() - wall, time.process_time() - cpu)


def bare_multibody_plant(t_final=10.0):
    """(sim time, wall, cpu) of the robot's MultibodyPlant and SceneGraph
    alone (BallbotMultibody's ball, body, ball constraint and floor
    contact, the same MultibodyPlantConfig), standing, with no drive,
    ball-body friction, signal chain or log: the cost of Drake's SAP step
    itself, the floor under any loop on this model."""
    p, mp = BallbotParameters(), MultibodyParameters()
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=mp.time_step_s, contact_model="point",
        discrete_contact_approximation="lagged"), builder)
    add_contact_robot(plant, p, mp.body_yaw_inertia_kg_m2,
                      p.r - (p.m_ball + p.m_body) * p.g
                      / mp.contact_stiffness_N_per_m)
    register_geometry(plant, plant.GetBodyByName("ball"),
                      plant.GetBodyByName("body"), p, mp, contact=True)
    plant.Finalize()
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    cpu, wall = time.process_time(), time.perf_counter()
    simulator.AdvanceTo(t_final, interruptible=False)
    return (t_final, time.perf_counter() - wall, time.process_time() - cpu)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0),
                               max_lean=PAPER_MAX_LEAN)
    print(f"(1, 1) m move, plan tf = {plan.tf:.2f} s + 8 s settle")
    print(f"{'case':34s} {'sim s':>6s} {'wall s':>7s} {'cpu s':>6s} "
          f"{'RTF wall':>8s} {'RTF cpu':>7s} {'steps':>6s} {'error mm':>8s}")
    for label, loop_options, simulate_options in CASES:
        runs = [run_case(plan, loop_options, simulate_options)
                for _ in range(args.repeats)]
        sim, wall, cpu, steps, error = min(runs, key=lambda r: r[1])
        print(f"{label:34s} {sim:6.1f} {wall:7.2f} {cpu:6.2f} "
              f"{sim / wall:8.1f} {sim / cpu:7.1f} {steps:6d} "
              f"{1e3 * error:8.2f}", flush=True)
    for label, run in (("multibody plant alone, no torque", plant_alone),
                       ("bare MultibodyPlant (SAP step)",
                        bare_multibody_plant)):
        sim, wall, cpu = min((run() for _ in range(args.repeats)),
                             key=lambda r: r[1])
        print(f"{label:34s} {sim:6.1f} {wall:7.2f} {cpu:6.2f} "
              f"{sim / wall:8.1f} {sim / cpu:7.1f}  "
              f"({1e6 * wall / (sim / 1e-3):.0f} us per 1 ms step)")


if __name__ == "__main__":
    main()
