"""Benchmarks: named sections that print their figures and write a JSON report.

    python tools/bench.py              # every registered section (rb-bullet bench the same)
    python tools/bench.py fem          # one section (several may be named)
    python tools/bench.py fem --report out.json

A section is a function ``(args) -> dict`` registered in ``common.SECTIONS``
with ``@section("name")`` (``fem``, ``climb``, ``media`` and ``runs`` register
theirs on import); it prints its figures and returns them for the report
(``bench_report.json`` in the current folder unless ``--report`` says
otherwise). Wall times are medians of repeated runs on this machine; compare
figures only between runs on the same machine.
"""
from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np

from ...cli import Parser, check_new_file
from . import climb, fem, media, runs  # noqa: F401  (each registers its sections)
from .common import SECTIONS, write_json


def main(argv: list[str] | None = None) -> int:
    """The command: run the named sections (default all), print their figures, write the report."""
    parser = Parser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", help=f"sections to run (default all: {', '.join(SECTIONS)})")
    parser.add_argument("--report", type=Path, default=Path("bench_report.json"), help="JSON report path")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per figure (median)")
    parser.add_argument("--fem-sizes", type=int, nargs="+", default=[100, 200, 500, 1000],
                        help="robot counts for the fem section")
    parser.add_argument("--fem-slope", type=float, default=0.5,
                        help="fem tower: radius lost per unit of height (smaller = taller, thinner)")
    parser.add_argument("--fem-direct", action="store_true",
                        help="fem: also time the direct solve (method='direct') on each size")
    parser.add_argument("--fem-grow", type=int, nargs="*", default=[100, 1000],
                        help="fem: growing-pile sizes, cold vs warm-started solves (none: skip)")
    parser.add_argument("--fem-grow-steps", type=int, default=20,
                        help="fem: robots that join one by one in the growing pile")
    parser.add_argument("--gait-walks", type=int, default=5, help="walks per world for the gait section")
    parser.add_argument("--gait-repeats", type=int, default=5,
                        help="gait: times the walks are run; the figure is the median of the runs' medians")
    parser.add_argument("--gait-pile", type=int, default=100, help="frozen robots in the gait section's pile")
    parser.add_argument("--mesh-repeats", type=int, default=3, help="timed runs per world in the mesh section")
    parser.add_argument("--tower-repeats", type=int, default=3, help="100-robot towers timed (seeds 0..)")
    parser.add_argument("--tower-max", type=int, default=200, help="robots in the growth-cost tower run")
    parser.add_argument("--crowd-seeds", type=int, default=3, help="seeds per K in the crowd section")
    parser.add_argument("--robots", type=int, default=None,
                        help="tower: one tower of this many robots instead (its wall time and cost per join)")
    parser.add_argument("--tower-seed", type=int, default=7, help="tower --robots: the seed")
    parser.add_argument("--video-repeats", type=int, default=3, help="runs per case in the video section")
    parser.add_argument("--render-robots", type=int, default=100, help="frozen robots for the render section")
    parser.add_argument("--render-size", type=int, nargs=2, default=[640, 480], metavar=("W", "H"),
                        help="frame size for the render section (even, for the video)")
    parser.add_argument("--sweep-runs", type=int, default=8, help="towers in the sweep section's grid")
    parser.add_argument("--sweep-robots", type=int, default=15, help="robots per tower in the sweep section")
    parser.add_argument("--sweep-workers", type=int, nargs="+", default=[1, 2], help="worker counts to time")
    parser.add_argument("--sweep-repeats", type=int, default=3, help="timed grids per worker count (median)")
    parser.add_argument("--run-repeats", type=int, default=3, help="runs: times each command is run (median)")
    parser.add_argument("--run-robots", type=int, default=100, help="runs: robots in the timed towers (seeds 0..)")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="runs: a checkout of other code, timed beside this code, command by command")
    args = parser.parse_args(argv)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        print(f"bench.py: unknown section(s) {unknown}; choose from {sorted(SECTIONS)}", file=sys.stderr)
        return 2
    if args.repeats < 1 or any(n < 1 for n in args.fem_sizes + args.fem_grow) or not args.fem_slope > 0 \
            or args.fem_grow_steps < 1:
        print("bench.py: --repeats, --fem-sizes, --fem-grow, --fem-grow-steps and --fem-slope "
              "must be positive", file=sys.stderr)
        return 2
    if args.robots is not None and args.robots < 1 or args.tower_seed < 0:
        print("bench.py: --robots must be positive and --tower-seed >= 0", file=sys.stderr)
        return 2
    if min(args.gait_walks, args.gait_repeats, args.gait_pile) < 1:
        print("bench.py: --gait-walks, --gait-repeats and --gait-pile must be positive", file=sys.stderr)
        return 2
    if min(args.sweep_runs, args.sweep_robots, args.sweep_repeats, *args.sweep_workers) < 1:
        print("bench.py: --sweep-runs, --sweep-robots, --sweep-workers and --sweep-repeats must be positive",
              file=sys.stderr)
        return 2
    if min(args.run_repeats, args.run_robots) < 1:
        print("bench.py: --run-repeats and --run-robots must be positive", file=sys.stderr)
        return 2
    if args.baseline is not None and not (args.baseline / "rb_bullet" / "__init__.py").is_file():
        print(f"bench.py: --baseline {args.baseline}: not a checkout (no rb_bullet/__init__.py)", file=sys.stderr)
        return 2
    if args.render_robots < 1 or min(args.render_size) < 2 or any(v % 2 for v in args.render_size):
        print("bench.py: --render-robots must be positive and --render-size even", file=sys.stderr)
        return 2
    counts = {"--mesh-repeats": args.mesh_repeats, "--tower-repeats": args.tower_repeats,
              "--tower-max": args.tower_max, "--crowd-seeds": args.crowd_seeds, "--video-repeats": args.video_repeats}
    bad = [f"{flag} {n}" for flag, n in counts.items() if n < 1]
    if bad:
        print(f"bench.py: {', '.join(bad)}: give a positive count", file=sys.stderr)
        return 2
    try:
        check_new_file(str(args.report), "--report")
    except ValueError as e:
        print(f"bench.py: {e}", file=sys.stderr)
        return 2
    report = {"machine": {"python": platform.python_version(), "platform": platform.platform(),
                          "cpus": os.cpu_count(), "numpy": np.__version__},
              "sections": {}}
    for name in args.sections or list(SECTIONS):
        print(f"== {name}")
        report["sections"][name] = SECTIONS[name](args)
    write_json(args.report, report)
    print(f"report: {args.report}")
    return 0
