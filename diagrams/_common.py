"""Shared argument handling of the diagram scripts."""

import json
from pathlib import Path


def report(name, metrics, *, as_json=False):
    """Prints one run's summary (or its JSON)."""
    if as_json:
        print(json.dumps({"run": name, **metrics}))
        return
    keys = ("final_position", "final_velocity", "final_lean_deg",
            "peak_lean_deg", "peak_torque", "peak_friction_demand",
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
