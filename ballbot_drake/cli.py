"""The ballbot-drake command line: plan and simulate moves of the ballbot.

Exit codes: 0 success (simulate: the goal was reached), 1 the run did not
succeed (simulate: missed the goal or fell; montecarlo: samples failed or
the cluster was lost), 2 bad input or an infeasible request (one line on
stderr), 130 interrupted.
"""

import argparse
import contextlib
import ctypes
import json
import logging
import math
import os
import signal
import sys
import time
import traceback

import numpy as np

from ballbot_drake import progress
from ballbot_drake.cli_navigate import add_navigate_parser, attach_points
from ballbot_drake.cli_checks import (
    CommandError, add_run_file_flags, bounded, quiet_stdout, torque_limit)
from ballbot_drake.cli_run import (
    RUN_DEFAULTS, compare_command, interrupted_message, load_parameters,
    montecarlo_command, simulate_command)
from ballbot_drake.cli_sweep import sweep_command
from ballbot_drake.model import body_tilt
from ballbot_drake.simulation import (
    FAST_SIMULATOR_CONFIG, INTEGRATORS, PATHS, PLANT_MODELS, Scenario)

#: The one default move (Scenario's field defaults: the paper's 1 m move).
DEFAULT = Scenario()


def _plan_result(args, p, planar, distance):
    """The plan command's JSON: the plan's summary in m, m/s and deg."""
    direction = math.atan2(args.y, args.x)
    result = planar.to_dict()
    for key in ("terminal_position_error_rad",
                "terminal_velocity_error_rad_per_s"):
        result.pop(key)
    peak = planar.peak_lean
    phi_x, phi_y = peak * math.cos(direction), peak * math.sin(direction)
    result.update({
        "profile": args.profile, "target_m": [args.x, args.y],
        "distance_m": distance, "direction_deg": math.degrees(direction),
        "peak_lean_deg": math.degrees(body_tilt(phi_x, phi_y)),
        "peak_plane_lean_deg": [abs(math.degrees(phi_x)),
                                abs(math.degrees(phi_y))],
        "terminal_position_error_m": p.r * planar.terminal_position_error,
        "terminal_velocity_error_m_per_s": (
            p.r * planar.terminal_velocity_error),
        "limits": {"max_lean_deg": args.max_lean_deg,
                   "max_torque_Nm": args.max_torque, "tf_s": args.tf},
    })
    return result


def _plan(args):
    from ballbot_drake.planning import plan_freeform_move, plan_static_move
    p = load_parameters("--params", args.params)
    if args.x == 0.0 and args.y == 0.0:
        raise CommandError("the target (--x, --y) is the start (0, 0): "
                           "nothing to plan")
    if args.profile == "free" and args.tf is not None:
        raise CommandError("--tf applies to --profile sech")
    if args.profile == "free" and args.method == "nelder-mead":
        raise CommandError("--method nelder-mead applies to --profile sech")
    method = args.method or ("snopt" if args.profile == "sech" else "ipopt")
    distance = float(np.hypot(args.x, args.y))
    limits = dict(max_lean=np.radians(args.max_lean_deg),
                  max_torque=args.max_torque, method=method)
    with progress.status(f"planning ({method})"), quiet_stdout():
        if args.profile == "sech":
            planar = plan_static_move(p, 0.0, distance / p.r, tf=args.tf,
                                      **limits)
        else:
            planar = plan_freeform_move(p, 0.0, distance / p.r, **limits)
    result = _plan_result(args, p, planar, distance)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.profile} move of {distance:.3f} m towards "
          f"{result['direction_deg']:.1f} deg: tf = {result['tf_s']:.3f} s,"
          f" peak lean {result['peak_lean_deg']:.4f} deg, peak torque "
          f"{result['peak_torque_Nm']:.3f} N m")
    print(f"terminal errors {result['terminal_position_error_m']:.2e} m, "
          f"{result['terminal_velocity_error_m_per_s']:.2e} m/s; {method} "
          f"{1e3 * result['solve_time_s']:.1f} ms")
    if args.profile == "sech":
        print(f"Eq. 9 shape: a1 = {result['a1_deg']:.4f} deg, a2 = "
              f"{result['a2_deg']:.4f} deg")
    return 0


def _scenarios(args):
    from ballbot_drake.simulation import load_scenarios
    try:
        scenarios = load_scenarios(args.file)
    except ValueError as e:
        raise CommandError(str(e)) from e
    for name, scenario in scenarios.items():
        print(f"{name}: {scenario.describe()}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit code 2)."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _add_target(command, what):
    command.add_argument("--x", type=bounded("target"), default=None
                         if what == "simulate" else DEFAULT.target_x_m,
                         help=f"goal x, m, |x| <= 1000 (default "
                         f"{DEFAULT.target_x_m:g})")
    command.add_argument("--y", type=bounded("target"), default=None
                         if what == "simulate" else DEFAULT.target_y_m,
                         help=f"goal y, m, |y| <= 1000 (default "
                         f"{DEFAULT.target_y_m:g})")


def _add_plan_command(sub):
    """The plan command's flags."""
    plan = sub.add_parser(
        "plan", help="plan a static-to-static move (paper Sec. IV)",
        description="Plans a static-to-static move from (0, 0) to (x, y) "
        "in the plane of motion: the shortest one under --max-lean-deg "
        "and --max-torque, or one of duration --tf under them.  Every "
        "limit holds in the plan, or the command fails (exit 2).")
    _add_target(plan, "plan")
    plan.add_argument("--tf", type=bounded("tf"), help="fixed duration, "
                      "s, in (0, 1000] (default: the shortest move)")
    plan.add_argument("--max-lean-deg", type=bounded("max_lean_deg"),
                      default=DEFAULT.max_lean_deg, help="lean limit, "
                      "deg, in (0, 90) (default %(default).2f, the "
                      "paper's)")
    plan.add_argument("--max-torque", type=bounded("max_torque"),
                      help="torque limit, N m, in (0, 1e5] (default none)")
    plan.add_argument("--method", choices=("snopt", "ipopt", "nelder-mead"),
                      default=None, help="solver (default snopt for sech, "
                      "ipopt for free)")
    plan.add_argument("--profile", choices=("sech", "free"), default="sech",
                      help="the lean profile: sech (Eq. 9, the paper's) "
                      "or free (free-form, minimum time) (default "
                      "%(default)s)")
    plan.add_argument("--params", help="YAML file of BallbotParameters "
                      "(default: Table I)")
    plan.add_argument("--json", action="store_true", help="one JSON "
                      "object on stdout, no progress")
    plan.set_defaults(run=_plan)


def _torque_limit_text(limit):
    """A torque limit as the flag reads it: "25 N m" or "none"."""
    return "none" if limit is None else f"{limit:g} N m"


def _add_move_flags(sim):
    """The flags that override a scenario's fields (default None: the
    --config's or scenario's, or Scenario's defaults, shown)."""
    _add_target(sim, "simulate")
    sim.add_argument("--controller", choices=("pid", "lqr", "dp"),
                     default=None, help=f"the controller: pid (the "
                     f"paper's cascade), lqr or dp (the dynamic-programming"
                     f" policy) (default {DEFAULT.controller})")
    sim.add_argument("--no-tracking", action="store_true", default=None,
                     help="pid only: drop the tracking loop, so nothing "
                     "feeds the ball position back; the balancing loop "
                     "follows the planned lean and the ball may stop "
                     "off the goal (default: tracking on)")
    sim.add_argument("--feedforward", action="store_true", default=None,
                     help="add the plan's Eq. 14 torque (default off)")
    sim.add_argument("--max-lean-deg", type=bounded("max_lean_deg"),
                     help=f"the plan's lean limit, deg, in (0, 90) "
                     f"(default {DEFAULT.max_lean_deg:.2f})")
    sim.add_argument("--profile", choices=("sech", "free"),
                     help="the lean profile: sech (Eq. 9) or free "
                     f"(free-form, minimum time) (default {DEFAULT.profile})")
    sim.add_argument("--torque-limit", type=torque_limit,
                     help=f"motor saturation, N m, in (0, 1e5], or none "
                     f"(the paper's unlimited drive: the default gains' "
                     f"2 deg recovery then needs a floor friction of 4.4, "
                     f"9x a rubber ball's 0.5) (default "
                     f"{_torque_limit_text(DEFAULT.torque_limit_Nm)})")
    sim.add_argument("--settle", type=bounded("settle"),
                     help=f"s simulated after the plan ends, in (0, 600] "
                     f"(default {DEFAULT.settle_s:g})")
    sim.add_argument("--plant", choices=PLANT_MODELS, help="the simulated "
                     "robot: planar (the paper's planes), stick_slip "
                     "(exact Coulomb), multibody (the 3D rigid body "
                     f"rolling on the floor) (default {DEFAULT.plant})")
    sim.add_argument("--floor-friction", type=bounded("floor_friction"),
                     help="ball-floor friction coefficient of the multibody "
                     f"plant, in (0, 10] (default {DEFAULT.floor_friction:g})")


def _run_options():
    """The run options simulate, montecarlo and sweep share (an argparse
    parent; cli_run.resolve_run reads them)."""
    run = argparse.ArgumentParser(add_help=False)
    _add_move_flags(run)
    run.add_argument("--goal-tolerance", type=bounded("goal_tolerance"),
                     help=f"success radius, m, in (0, 1000] (default "
                     f"{RUN_DEFAULTS['goal_tolerance']:g})")
    run.add_argument("--fall-limit-deg", type=bounded("fall_limit_deg"),
                     help="the run stops as fallen once either plane's "
                     "lean passes this, deg, in (0, 90) (default "
                     f"{RUN_DEFAULTS['fall_limit_deg']:g})")
    run.add_argument("--path", choices=PATHS, help="the loop's path: the "
                     "separate systems, their generated system (the planar "
                     "plant with Drake's controllers), or auto: generated "
                     "where the loop has that path (default "
                     f"{RUN_DEFAULTS['path']}; the JSON config names the "
                     "one run)")
    run.add_argument("--params", help="YAML BallbotParameters of the model "
                     "the planner and controllers use (default: Table I)")
    run.add_argument("--plant-params", help="YAML BallbotParameters of the "
                     "simulated robot, the scenario's plant_scale applied "
                     "to them (default: --params)")
    run.add_argument("--gains", help="YAML ControllerGains: the keys it "
                     "names override the scenario's gains (default: the "
                     "scenario's)")
    source = run.add_mutually_exclusive_group()
    source.add_argument("--scenario", help="a bundled scenario name "
                        "(`ballbot-drake scenarios`) or FILE.yaml[:NAME] "
                        "(default none: the defaults shown)")
    source.add_argument("--config", help="the \"config\" of a `simulate "
                        "--json` (JSON or YAML, the object or the whole "
                        "output) or a run `simulate --save` wrote (.npz, "
                        ".csv): that run again; explicit flags change it "
                        "(default none)")
    run.add_argument("--allow-unstable", action="store_true",
                     help="run gains that do not stabilize the upright "
                     "linearization (default: refused, naming the "
                     "eigenvalue)")
    run.add_argument("--json", action="store_true", help="one JSON "
                     "object on stdout, no progress")
    return run


def _simulation_options():
    """The options of one deterministic run (simulate and sweep): the
    integration, the initial lean and the goal's speed."""
    sim = argparse.ArgumentParser(add_help=False)
    sim.add_argument("--speed-tolerance", type=bounded("speed_tolerance"),
                     help="largest final speed of a reached goal, m/s, in "
                     f"(0, 100] (default {RUN_DEFAULTS['speed_tolerance']:g}"
                     ", above the friction stick-slip cycle)")
    sim.add_argument("--integrator", choices=INTEGRATORS,
                     help="Drake's integrator (default "
                     f"{RUN_DEFAULTS['integrator']})")
    sim.add_argument("--accuracy", type=bounded("accuracy"),
                     help="the integrator's target accuracy, in (0, 1] "
                     f"(default {RUN_DEFAULTS['accuracy']:g})")
    sim.add_argument("--max-step", type=bounded("max_step"),
                     help="the integrator's largest step, s, in [1e-6, "
                     f"10] (default {RUN_DEFAULTS['max_step']:g})")
    sim.add_argument("--fast", action="store_true", help="the fast "
                     "integration preset: "
                     f"{FAST_SIMULATOR_CONFIG.integration_scheme} at "
                     f"accuracy {FAST_SIMULATOR_CONFIG.accuracy:g}, max "
                     f"step {FAST_SIMULATOR_CONFIG.max_step_size:g} s "
                     "(replaces the three options above)")
    sim.add_argument("--initial-lean-deg", type=bounded("initial_lean_deg"),
                     help="start tilted by this much in the x plane, deg, "
                     "in [-30, 30] (default "
                     f"{RUN_DEFAULTS['initial_lean_deg']:g})")
    return sim


def _add_simulate_command(sub, parents):
    """The simulate command's flags."""
    sim = sub.add_parser(
        "simulate", parents=parents,
        help="plan a move and run it in closed loop",
        description="Plans a static-to-static move of the 3D robot from "
        "(0, 0) to (x, y) and simulates it in closed loop with Coulomb "
        "friction.  Values: defaults < --scenario or --config < explicit "
        "flags.  Exit 0 if the robot ends within --goal-tolerance of the "
        "goal, slower than --speed-tolerance, without falling; 1 "
        "otherwise.")
    sim.add_argument("--plots", help="directory for the figures "
                     "(default none)")
    sim.add_argument("--html", help="file for the Meshcat animation "
                     "(default none)")
    add_run_file_flags(sim)
    sim.set_defaults(run=simulate_command)


def _add_sweep_command(sub, parents):
    """The sweep command's flags."""
    sweep = sub.add_parser(
        "sweep", parents=parents,
        help="run simulate over a range of a gain or parameter",
        description="Runs the simulate command's move once per value of "
        "the --vary names (gains, angles in deg: compensation_limit_deg; "
        "or parameters of the simulated robot, the planner and "
        "controllers keeping --params), every combination of several, "
        "and prints one row per run: reached, goal error, the settling "
        "metrics (settle RMS, settled at: simulate's), peak lean, peak "
        "torque.  Unstable gains are rows that say so "
        "(--allow-unstable runs them).  Exit 1 if any row did not reach "
        "its goal.")
    sweep.add_argument("--vary", action="append", required=True,
                       metavar="NAME=START:STOP:N", help="N evenly spaced "
                       "values of NAME from START to STOP (repeatable)")
    sweep.add_argument("--workers", type=bounded("workers"), default=1,
                       help="local worker threads (default %(default)s)")
    sweep.add_argument("--plots", help="directory for the figure "
                       "sweep.png: each metric against the first --vary "
                       "(default none)")
    sweep.set_defaults(run=sweep_command)


def _add_montecarlo_command(sub, parents):
    """The montecarlo command's flags."""
    mc = sub.add_parser(
        "montecarlo", parents=parents,
        help="Monte Carlo of the 3D move under model error",
        description="Runs the simulate command's move (the same run "
        "options) with sampled plant parameters, initial lean and sensor "
        "noise (distributions: ballbot_drake.analysis.MonteCarloSpec) and "
        "reports the success rate and the final errors.  Exit 1 if any "
        "sample failed.")
    mc.add_argument("--samples", type=bounded("samples"), default=20,
                    help="number of sampled runs, in [1, 100000] (default "
                    "%(default)s)")
    mc.add_argument("--seed", type=bounded("seed"), default=0,
                    help="random seed, >= 0 (default %(default)s)")
    mc.add_argument("--workers", type=bounded("workers"), default=1,
                    help="local worker threads, at most the samples "
                    "and 4 x the CPUs unless --force (default "
                    "%(default)s)")
    mc.add_argument("--force", action="store_true",
                    help="allow more than 4 workers per CPU")
    mc.add_argument("--scheduler", help="Dask scheduler address tcp://... "
                    "(default: local worker threads)")
    mc.add_argument("--connect-timeout", type=bounded("connect_timeout"),
                    default=5.0, help="s to reach --scheduler (default "
                    "%(default)g)")
    mc.add_argument("--sample-timeout", type=bounded("sample_timeout"),
                    default=120.0, help="s per sample before it is "
                    "retried once, then failed (default %(default)g)")
    saved = mc.add_mutually_exclusive_group()
    saved.add_argument("--results", help="JSON-lines file, one line per "
                       "finished sample (default none)")
    saved.add_argument("--resume", help="a --results file to continue: "
                       "its samples are not run again (default none)")
    mc.add_argument("--no-sensor-noise", action="store_true",
                    help="sample model mismatch and initial leans only "
                    "(default: also sensor noise)")
    mc.add_argument("--histogram", help="PNG of the final errors "
                    "(default none)")
    mc.set_defaults(run=montecarlo_command)


def _add_compare_command(sub):
    compare = sub.add_parser(
        "compare", help="overlay saved runs and tabulate their metrics",
        description="Reads runs saved by simulate or navigate --save "
        "(.npz or .csv), prints their metrics side by side and, with "
        "--plots, overlays their Fig. 8-10 and torque, each run labelled "
        "by the config values that differ between them (or --labels).")
    compare.add_argument("runs", nargs="+", metavar="RUN",
                         help="a saved run, FILE.npz or FILE.csv")
    compare.add_argument("--labels", nargs="+", help="one legend label "
                         "per run (default: the config values that differ)")
    compare.add_argument("--plots", help="directory for the overlaid "
                         "figures (default none)")
    compare.add_argument("--json", action="store_true", help="one JSON "
                         "object on stdout: a row per run and the files")
    compare.set_defaults(run=compare_command)


def _add_scenarios_command(sub):
    scenarios = sub.add_parser(
        "scenarios", help="list the named scenarios, one line each",
        description="Lists the named scenarios (ballbot_drake/data/"
        "scenarios.yaml, or --file), one line each: the move, the "
        "controller, the plan and the changes; run one with simulate "
        "--scenario NAME.")
    scenarios.add_argument("--file", help="a scenario YAML file (default: "
                           "the bundled ones)")
    scenarios.set_defaults(run=_scenarios)


def build_parser():
    parser = _Parser(prog="ballbot-drake", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(
        dest="command", parser_class=_Parser,
        metavar="{plan,simulate,montecarlo,sweep,navigate,compare,scenarios}")
    _add_plan_command(sub)
    run, simulation = _run_options(), _simulation_options()
    _add_simulate_command(sub, [run, simulation])
    _add_montecarlo_command(sub, [run])
    _add_sweep_command(sub, [run, simulation])
    add_navigate_parser(sub)
    _add_compare_command(sub)
    _add_scenarios_command(sub)
    for command in sub.choices.values():
        command.add_argument("--quiet", action="store_true",
                             help="no progress on stderr (default: a "
                             "bar on a terminal, a line every "
                             f"{progress.PERIOD_S:g} s elsewhere)")
    return parser


@contextlib.contextmanager
def _quiet_and_interruptible():
    """Drake's warnings off (an infeasible request is one line) and
    SIGTERM raised as KeyboardInterrupt, while a command runs."""
    drake = logging.getLogger("drake")
    level = drake.level
    drake.setLevel(logging.ERROR)
    previous = None
    with contextlib.suppress(ValueError):  # not the main thread
        previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        yield
    finally:
        drake.setLevel(level)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def main(argv=None):
    """The command line (``argv``: the arguments, default sys.argv's, the
    command then run supervised: run_supervised)."""
    parser = build_parser()
    args = parser.parse_args(attach_points(
        sys.argv[1:] if argv is None else argv))
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    if argv is None and hasattr(os, "fork"):
        return run_supervised(args)
    return _command(args)


def _interrupted(args):
    print(f"ballbot-drake {args.command}: {interrupted_message(args)}",
          file=sys.stderr, flush=True)


def _command(args):
    """Runs a parsed command; its exit code (module docstring)."""
    from ballbot_drake.planning import PlanningError
    prefix = f"ballbot-drake {args.command}"
    try:
        with _quiet_and_interruptible(), progress.quiet(
                args.quiet or getattr(args, "json", False)):
            return args.run(args)
    except KeyboardInterrupt:
        _interrupted(args)
        return 130
    except BrokenPipeError:  # the reader (e.g. head) closed the output
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports it
    except (CommandError, PlanningError, ValueError, KeyError, OSError,
            RuntimeError) as e:
        if hasattr(e, "completed"):  # ClusterLostError
            print(f"{prefix}: {str(e).splitlines()[0]}; "
                  f"{interrupted_message(args)[len('interrupted; '):]}",
                  file=sys.stderr)
            return 1
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"{prefix}: error: {message}", file=sys.stderr)
        return 2


def _end_with(parent):
    """Where the system can (Linux's PR_SET_PDEATHSIG), this process is
    killed when ``parent`` ends, even by SIGKILL."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)
    if os.getppid() != parent:  # it ended before
        os._exit(137)


#: After a SIGINT or SIGTERM a supervised command has this long (s) to
#: end by its KeyboardInterrupt; then it is killed and exits 130 all the
#: same (a solve in C++ that holds Python's lock runs no signal handler).
INTERRUPT_GRACE_S = 0.3


def run_supervised(args):
    """_command(args) in a forked child, waited for here: its exit code;
    a SIGTERM, or a SIGINT sent to this process alone (a terminal's
    Ctrl-C reaches both), is passed on to it as SIGTERM, and if it has
    not ended INTERRUPT_GRACE_S after the first signal it is killed, the
    interrupted line printed and 130 returned."""
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    watched = {signal.SIGINT, signal.SIGTERM, signal.SIGCHLD}
    # Blocked before the fork, so that no signal meets the parent
    # between the fork and its wait; the child unblocks them at once.
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, watched)
    child = os.fork()
    if child == 0:
        code = 1
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            _end_with(parent)
            code = _command(args)
        except BaseException:  # an unexpected error: its traceback, 1
            traceback.print_exc()
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code)  # no finalizer of this copy of the parent
    try:
        return _wait_for(child, watched, args)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _wait_for(child, watched, args):
    """run_supervised's wait, with the ``watched`` signals blocked."""
    deadline = None
    while True:
        done, status = os.waitpid(child, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(status)
            return code if code >= 0 else 128 - code
        left = 1.0 if deadline is None else deadline - time.monotonic()
        if left <= 0:
            os.kill(child, signal.SIGKILL)
            os.waitpid(child, 0)
            _interrupted(args)
            return 130
        info = signal.sigtimedwait(watched, left)
        if info is None or info.si_signo == signal.SIGCHLD:
            continue
        deadline = deadline or time.monotonic() + INTERRUPT_GRACE_S
        if info.si_signo == signal.SIGTERM or info.si_pid:
            os.kill(child, signal.SIGTERM)


if __name__ == "__main__":
    sys.exit(main())
