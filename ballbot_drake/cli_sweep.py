"""The sweep command: simulate's run once per value of a gain or a
parameter (analysis.sweep), a table or JSON rows, and its figure."""

import json
from pathlib import Path

from ballbot_drake import progress
from ballbot_drake.cli_checks import CommandError, check_output_directory
from ballbot_drake.cli_run import resolve_run

#: The table's columns after the swept values: (row key, heading, format
#: of the value).
COLUMNS = (("reached_goal", "reached", lambda v: "yes" if v else "no"),
           ("goal_error_m", "goal error mm", lambda v: f"{1e3 * v:.2f}"),
           ("settle_rms_error_m", "settle RMS mm",
            lambda v: f"{1e3 * v:.2f}"),
           ("settled_at_s", "settled at s",
            lambda v: "-" if v is None else f"{v:.2f}"),
           ("peak_lean_deg", "peak lean deg", lambda v: f"{v:.3f}"),
           ("peak_torque_Nm", "peak torque N m", lambda v: f"{v:.2f}"))


def sweep_command(args):
    """Runs the sweep of parsed ``args``; exit 0 when every row reached
    its goal, else 1."""
    from ballbot_drake.analysis import parse_vary, sweep
    check_output_directory("--plots", args.plots)
    vary = {}
    try:
        for text in args.vary:
            name, values = parse_vary(text)
            if name in vary:
                raise ValueError(f"{name} is varied twice; give it once")
            vary[name] = values
    except ValueError as e:
        raise CommandError(f"--vary: {e}") from e
    run = resolve_run(args)
    total = 1
    for values in vary.values():
        total *= len(values)
    with progress.bar(total, "runs") as bar:
        rows = sweep(
            vary, scenario=run.scenario, gains=run.gains,
            parameters=run.parameters, plant_parameters=run.plant_parameters,
            simulator_config=run.simulator_config(),
            path=run.options["path"],
            fall_limit_deg=run.options["fall_limit_deg"],
            initial_lean_deg=run.options["initial_lean_deg"],
            goal_tolerance_m=run.options["goal_tolerance"],
            speed_tolerance_m_per_s=run.options["speed_tolerance"],
            allow_unstable=run.allow_unstable, workers=args.workers,
            progress=progress.counted(bar))
    files = [write_figure(args.plots, rows, list(vary), run)] \
        if args.plots else []
    if args.json:
        print(json.dumps({"rows": rows, "config": run.config(),
                          "files": files}))
    else:
        print_table(rows, list(vary))
        for f in files:
            print(f"wrote {f}")
    return 0 if all(row["reached_goal"] for row in rows) else 1


def title(names, run, rows):
    """What was swept, on which robot and controller, and how the rows
    ended."""
    limit = run.scenario.torque_limit_Nm
    files = "".join(f", {label} {run.files[dest]}" for dest, label in (
        ("gains", "gains"), ("params", "model"),
        ("plant_params", "robot")) if run.files[dest])
    ran = [row for row in rows if row["goal_error_m"] is not None]
    reached = sum(bool(row["reached_goal"]) for row in ran)
    return (f"sweep of {', '.join(names)}: {run.scenario.describe()}\n"
            f"{run.scenario.plant} plant, torque limit "
            f"{'none' if limit is None else f'{limit:g} N m'}{files}\n"
            f"{len(rows)} runs: {reached} reached the goal, "
            f"{len(ran) - reached} missed it, {len(rows) - len(ran)} not "
            f"run (unstable gains or failed)")


def write_figure(directory, rows, names, run):
    """DIR/sweep.png; its path."""
    from ballbot_drake.views import plot_sweep, save_figure
    return str(save_figure(plot_sweep(rows, names, title(names, run, rows)),
                           Path(directory) / "sweep.png"))


def print_table(rows, names):
    """One line per row: the swept values, then COLUMNS, or why the row
    did not run."""
    headings = list(names) + [heading for _, heading, _ in COLUMNS]
    widths = [max(len(h), 10) for h in headings]
    print("  ".join(h.rjust(w) for h, w in zip(headings, widths)))
    for row in rows:
        cells = [f"{row[name]:g}" for name in names]
        if row["goal_error_m"] is None:
            reason = "UNSTABLE, not run" if not row["stable"] else \
                f"FAILED: {row['error']}"
            print("  ".join(c.rjust(w) for c, w in zip(cells, widths))
                  + "  " + reason)
            continue
        cells += [fmt(row[key]) for key, _, fmt in COLUMNS]
        line = "  ".join(c.rjust(w) for c, w in zip(cells, widths))
        if row["fell"]:
            line += "  FELL"
        if not row["stable"]:
            line += "  (unstable gains)"
        print(line)
