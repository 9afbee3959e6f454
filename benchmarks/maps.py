"""Map loading benchmark: make_map's wall time on grids of overlapping
1 m squares (0.5 m apart, clearance 0.1 m) and on round polygons of many
vertices, at the limits MAX_POLYGONS and MAX_VERTICES; and the time to
refuse a map past them.  Median of repeated runs; prints a table.

    python benchmarks/maps.py [--repeats N]
"""

import argparse

import numpy as np

from _timing import median_time
from ballbot_drake.planning.maps import (
    MAX_POLYGONS, MAX_VERTICES, MapError, make_map)


def grid(columns, rows):
    return [[[0.5 * i, 0.5 * j], [0.5 * i + 1, 0.5 * j],
             [0.5 * i + 1, 0.5 * j + 1], [0.5 * i, 0.5 * j + 1]]
            for i in range(columns) for j in range(rows)]


def circle(vertices, x=5.0):
    angles = np.linspace(0, 2 * np.pi, vertices, endpoint=False)
    return np.stack([x + 4 * np.cos(angles), 5 + 4 * np.sin(angles)],
                    axis=1).tolist()


def refused(polygons):
    try:
        make_map(polygons, 0.1)
    except MapError as e:
        return str(e)
    raise AssertionError("not refused")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cases = {
        "400 squares (20 x 20)": lambda: make_map(grid(20, 20), 0.1),
        f"{MAX_POLYGONS} squares (40 x 25)": lambda: make_map(
            grid(40, 25), 0.1),
        "two 1000-vertex polygons": lambda: make_map(
            [circle(1000), circle(1000, x=11.0)], 0.1),
        f"one {MAX_VERTICES}-vertex polygon": lambda: make_map(
            [circle(MAX_VERTICES)], 0.1),
        "one 100000-vertex polygon (refused)": lambda: refused(
            [circle(100_000)]),
    }
    print("| map | make_map [s] |\n|---|---|")
    for name, run in cases.items():
        seconds, _ = median_time(run, args.repeats)
        print(f"| {name} | {seconds:.3f} |")


if __name__ == "__main__":
    main()
