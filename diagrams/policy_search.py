"""Policy search: the PID cascade's gains (or the LQR's weights) tuned by
CMA-ES (the cma package) over closed-loop simulations under the drive
limit, on the generated fast path: the largest recoverable lean and push
at rest, with the 1 m move's tracking no worse than the default gains'.
Prints each generation's best objective and the result as JSON, and
writes the searched gains as a --gains YAML file (--out: gains.yaml).

The search variables are log factors on the default gains (the six PID
gains and the compensation limit; or the five lqr_q and lqr_r), within
+-log(max_factor).  The objective, lower is better, sums over the
challenges (leans and pushes at rest, station keeping) the distance from
home at the end of the run (capped at CAP m; a fall costs FALL), and
adds PENALTY per mm by which the 1 m move's largest ball-tracking error
or final error exceeds the default gains'; gains whose linearized loop
is unstable cost UNSTABLE."""

import dataclasses
import json

import numpy as np

from ballbot_drake.control import ControllerGains, check_closed_loop_stable
from ballbot_drake.model import BallbotParameters, PAPER_MAX_LEAN
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import ClosedLoopConfig, build_loop, simulate

from _common import add_out_option, make_parser, number, out_dir, wrote

CAP, FALL, PENALTY, UNSTABLE = 2.0, 10.0, 1.0, 1e3
#: The challenges per controller, past what its default gains recover:
#: (initial lean deg, push impulse N s over 0.1 s, run s).
CHALLENGES = {
    "pid": ((18.0, 0.0, 30.0), (20.0, 0.0, 30.0), (0.0, 100.0, 30.0),
            (0.0, 150.0, 30.0)),
    "lqr": ((5.0, 0.0, 30.0), (8.0, 0.0, 30.0), (0.0, 40.0, 30.0),
            (0.0, 80.0, 30.0))}
#: The largest factor on a default gain (PID) or weight (LQR).
MAX_FACTOR = {"pid": 4.0, "lqr": 1000.0}
PID_FIELDS = ("balance_kp", "balance_ki", "balance_kd", "track_kp",
              "track_ki", "track_kd", "compensation_limit_deg")


def gains_of(x, controller):
    """ControllerGains of the search variables x (log factors)."""
    base = ControllerGains()
    factors = np.exp(np.asarray(x, dtype=float))
    if controller == "pid":
        return dataclasses.replace(base, **{
            name: getattr(base, name) * f
            for name, f in zip(PID_FIELDS, factors)})
    return dataclasses.replace(base, lqr_q=tuple(
        np.array(base.lqr_q) * factors[:5]), lqr_r=base.lqr_r * factors[5])


def run(gains, controller, challenge):
    """The cost of one challenge: the distance from home at the end (m,
    at most CAP), or for a fall FALL less what of the run it stood."""
    lean, impulse, t_final = challenge
    push = {"x": {"start_s": 1.0, "duration_s": 0.1,
                  "force_N": impulse / 0.1}} if impulse else {}
    loop = build_loop(None, controller=controller, gains=gains, push=push,
                      path="generated")
    m = simulate(loop, t_final=t_final, initial_states={
        "x": [0.0, np.radians(lean), 0.0, 0.0]}).metrics
    if m["fell"]:
        return FALL * (1.0 - m["fell_at_s"] / t_final)
    return min(abs(m["final_position_m"][0]), CAP)


def move(gains, controller, plan):
    """(largest ball-tracking error, final error) of the 1 m move, m."""
    loop = build_loop(plan, controller=controller, gains=gains,
                      path="generated")
    m = simulate(loop).metrics
    return m["max_ball_tracking_error_m"][0], abs(m["final_position_m"][0] - 1)


def objective(x, controller, plan, reference, challenges):
    """The module docstring's objective of the search variables x (plan
    None: the challenges only)."""
    gains = gains_of(x, controller)
    try:
        check_closed_loop_stable(gains, controller=controller)
    except ValueError:
        return UNSTABLE
    total = sum(run(gains, controller, c) for c in challenges)
    if plan is None:
        return total
    tracking = np.subtract(move(gains, controller, plan), reference)
    return total + PENALTY * 1e3 * float(np.sum(np.maximum(tracking, 0)))


def search(controller="pid", generations=12, population=8, sigma=0.3,
           max_factor=None, seed=0, challenges=None, tracking=True,
           log=print):
    """CMA-ES from the default gains (x = 0) on ``challenges`` (default
    CHALLENGES[controller]), with the 1 m move's constraint unless not
    ``tracking``; factors within max_factor (default MAX_FACTOR[...]).
    Returns (best x, its objective, the default's objective, the
    history of best values)."""
    import cma
    challenges = challenges or CHALLENGES[controller]
    max_factor = max_factor or MAX_FACTOR[controller]
    n = 7 if controller == "pid" else 6
    plan = reference = None
    if tracking:
        p = BallbotParameters()
        plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN)
        reference = move(gains_of(np.zeros(n), controller), controller,
                         plan)

    def f(x):
        return objective(x, controller, plan, reference, challenges)
    start = f(np.zeros(n))
    bound = float(np.log(max_factor))
    es = cma.CMAEvolutionStrategy(np.zeros(n), sigma, {
        "popsize": population, "seed": seed + 1, "verbose": -9,
        "bounds": [-bound, bound], "maxiter": generations})
    history = []
    while not es.stop():
        xs = es.ask()
        es.tell(xs, [f(x) for x in xs])
        history.append(float(es.result.fbest))
        log(f"generation {len(history)}: best {history[-1]:.4g} "
            f"(default gains {start:.4g})")
    best = es.result.xbest if es.result.fbest < start else np.zeros(n)
    return best, min(float(es.result.fbest), start), start, history


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--controller", choices=("pid", "lqr"),
                        default="pid", help="whose gains (default "
                        "%(default)s)")
    parser.add_argument("--generations", type=number(minimum=1,
                                                      integer=True),
                        default=12, metavar="N",
                        help="CMA-ES generations (default %(default)s)")
    parser.add_argument("--population", type=number(minimum=2,
                                                     integer=True),
                        default=8, metavar="N",
                        help="candidates per generation (default "
                        "%(default)s)")
    parser.add_argument("--seed", type=number(minimum=0, integer=True),
                        default=0, metavar="S",
                        help="the search's seed (default %(default)s)")
    add_out_option(parser, __file__)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    best, value, start, history = search(
        args.controller, args.generations, args.population,
        seed=args.seed)
    gains = gains_of(best, args.controller)
    path = out_dir(args.out) / f"gains_{args.controller}.yaml"
    gains.save_yaml(path)
    wrote(path)
    print(json.dumps({"controller": args.controller, "objective": value,
                      "default_objective": start, "history": history,
                      "torque_limit_Nm": ClosedLoopConfig.torque_limit_Nm,
                      "gains": gains.to_yaml_fields()}, indent=1))


if __name__ == "__main__":
    main()
