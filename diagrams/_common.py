"""Shared argument handling of the diagram scripts: the parser (the
module docstring as its description), checked number types, the common
--json and --html options, the summary printout and the output folder."""

import argparse
import json
import math
import operator
from pathlib import Path

from ballbot_drake import progress


def report(name, metrics, *, as_json=False):
    """Prints one run's summary (or its JSON)."""
    if as_json:
        print(json.dumps({"run": name, **metrics}))
        return
    keys = ("final_position_m", "final_velocity_m_per_s", "final_lean_deg",
            "peak_lean_deg", "peak_torque_Nm", "peak_friction_demand",
            "peak_compensation_deg", "fell",
            "settle_time_s", "final_error_m", "max_path_deviation_m",
            "sim_time_s", "wall_time_s")
    print(f"== {name}")
    for key in keys:
        if key in metrics:
            value = metrics[key]
            if isinstance(value, list):
                value = "[" + ", ".join(f"{v:.5g}" for v in value) + "]"
            elif isinstance(value, float):
                value = f"{value:.5g}"
            print(f"  {key:24s} {value}")


def default_out(script_file):
    """out/<script name>/: where a diagrams/ script writes by default."""
    return Path("out") / Path(script_file).stem


def out_dir(path):
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def wrote(*paths):
    """Prints the files a script wrote (one per line); returns them."""
    flat = []
    for path in paths:
        flat.extend(path if isinstance(path, (list, tuple)) else [path])
    for path in flat:
        print(f"wrote {path}")
    return flat


class _Quiet(argparse.Action):
    """--quiet: no progress on stderr (ballbot_drake.progress)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=False,
                         **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        progress.set_quiet(True)
        setattr(namespace, self.dest, True)


def make_parser(doc):
    """The script's ArgumentParser: its module docstring, line breaks
    kept, as the description (the first paragraph says what the script
    runs, prints and writes), with --quiet."""
    parser = argparse.ArgumentParser(
        description=doc,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quiet", action=_Quiet, help="no progress on "
                        "stderr (default: a status line on a terminal, "
                        "a plain line every few seconds elsewhere)")
    return parser


def number(*, minimum=None, above=None, maximum=None, integer=False):
    """An argparse type: a finite number (an integer if ``integer``)
    >= minimum, > above, <= maximum; anything else is refused with a
    one-line error that argparse prefixes with the flag (exit 2)."""
    kind = "an integer" if integer else "a number"

    def parse(text):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {kind}: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        for bound, relation, holds in ((minimum, ">=", operator.ge),
                                       (above, ">", operator.gt),
                                       (maximum, "<=", operator.le)):
            if bound is not None and not holds(value, bound):
                raise argparse.ArgumentTypeError(
                    f"must be {relation} {bound:g}, got {text!r}")
        return value
    parse.__name__ = "integer" if integer else "number"
    return parse


def add_json_flag(parser):
    parser.add_argument("--json", action="store_true",
                        help="print each run's summary as one JSON line "
                        "instead of the indented list")


def add_out_option(parser, script_file):
    """--out DIR, default out/<script name> (default_out)."""
    parser.add_argument("--out", default=str(default_out(script_file)),
                        metavar="DIR",
                        help="output folder (default: %(default)s)")


def add_html_option(parser):
    parser.add_argument("--html", metavar="FILE",
                        help="also write the Meshcat replay to this HTML "
                        "file (default: none written)")
