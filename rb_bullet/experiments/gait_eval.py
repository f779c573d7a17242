"""Tally the gait over random starts: success and stop reasons per world and row (policy, joints, lazy, measure).

Run as ``python tools/gait_eval.py`` (a thin script over ``main`` here):

    python tools/gait_eval.py --table --seeds 20 --monitor --out docs/gait_eval.json   # the climb's table
    python tools/gait_eval.py --worlds floor,wall,ceiling,edge,pile --seeds 20
    python tools/gait_eval.py --worlds pile --seeds 20 --policies lookahead,greedy,naive --joints 2dof,hinge
    python tools/gait_eval.py --worlds pile --lazy off --measures center,sphere

A row is one set of gait parameters (``GaitParams``: policy, joints, lazy,
measure); without ``--table`` the rows are every combination of
``--policies``, ``--joints``, ``--lazy`` and ``--measures``; with it, the
climb table's seven rows (``TABLE``, docs/results-summary.md). Prints one line
per (world, row) and writes a JSON report with ``--out``: the command's settings and, per (world, row),
the tally and every seed's outcome.

Penetration, the pivot's drift and the peak joint torque are measured only
with ``--monitor`` (at every sim step); without it they are reported as not
measured (``null`` in the JSON, ``n/a`` in the printout), never as 0.
"""
from __future__ import annotations

import json
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

from ..cli import Parser, check_new_file, nonneg_int
from ..core.atomic import atomic_write
from ..core.config import JOINTS, MEASURES, POLICIES, GaitParams
from ..core.version import __version__
from .worlds import WORLDS, study_gait, walk

#: The climb's table (docs/results-summary.md), in its order: the GaitParams fields each row sets (the rest:
#: ``worlds.study_gait``'s).
TABLE = (
    {"policy": "lookahead", "joints": "2dof"},
    {"policy": "lookahead", "joints": "2dof", "lazy": False},
    {"policy": "greedy", "joints": "2dof"},
    {"policy": "naive", "joints": "2dof"},
    {"policy": "lookahead", "joints": "hinge"},
    {"policy": "greedy", "joints": "hinge"},
    {"policy": "naive", "joints": "hinge"},
)

#: The fields of GaitParams that name a row in the report.
ROW_KEYS = ("policy", "joints", "lazy", "measure")


def _worst(values):
    """The largest of ``values``; None when any is None (not measured) or there are none."""
    values = list(values)
    if not values or any(v is None for v in values):
        return None
    return max(values)


def evaluate(world: str, seeds, gait: GaitParams | None = None, monitor: bool = False) -> dict:
    """Walk one robot per seed in ``world`` with ``gait``; return the tally.

    Args:
        world: a test world (``experiments.worlds.WORLDS``).
        seeds: the seeds to draw the world with, one walk each.
        gait: the gait parameters (default: the study's, ``worlds.study_gait()``).
        monitor: measure penetration, pivot drift and joint torque at every sim step.

    Returns:
        The row: the gait's ``ROW_KEYS``, ``runs``, ``success``,
        ``success_by_reversal``, ``reasons`` (counts), ``mean_flips``,
        ``penetration`` and ``drift`` (largest over every flip, in sphere
        radii), ``peak_torque`` (largest, weight x sphere radius) -- these
        three None unless ``monitor`` -- ``wall_s`` and ``walks``, one entry per
        seed (``seed``, ``success``, ``reason``, ``flips``).
    """
    from ..sim.climber import ExecParams  # the simulator, only when a walk runs

    gait = gait or study_gait()
    seeds = list(seeds)
    walks, pens, drifts, torques, wall = [], [], [], [], 0.0
    for seed in seeds:
        t = time.perf_counter()
        c, gw = walk(world, seed, gait, ExecParams(monitor=monitor))
        wall += time.perf_counter() - t
        try:
            walks.append({"seed": int(seed), "success": bool(gw.success(c.pose)), "reason": c.stop_reason,
                          "flips": len(c.trace)})
            if monitor:  # the climber's trace holds these only when it measured them
                pens += [tr.penetration for tr in c.trace]
                drifts += [tr.drift for tr in c.trace]
                torques += [tr.peak_torque for tr in c.trace]
        finally:
            c.world.close()
    n = len(walks)
    row = {k: getattr(gait, k) for k in ROW_KEYS}
    row.update({
        "world": world, "runs": n, "success": sum(w["success"] for w in walks),
        "success_by_reversal": sum(w["success"] and w["reason"] == "reversal" for w in walks),
        "reasons": dict(sorted(Counter(w["reason"] for w in walks).items())),
        "mean_flips": sum(w["flips"] for w in walks) / max(1, n),
        "penetration": _worst(pens) if monitor else None,
        "drift": _worst(drifts) if monitor else None,
        "peak_torque": _worst(torques) if monitor else None,
        "wall_s": round(wall, 3), "walks": walks})
    return row


def _fmt(v, spec: str = ".1e") -> str:
    return "n/a" if v is None else format(v, spec)


def line(r: dict) -> str:
    """One printable line for a row of ``evaluate``."""
    lazy = "lazy" if r["lazy"] else "eager"
    return (f"{r['world']:8s} {r['policy']:9s} {r['joints']:5s} {lazy:5s} {r['measure']:6s} "
            f"success {r['success']:3d}/{r['runs']}  (by reversal {r['success_by_reversal']})  "
            f"reasons {r['reasons']}  flips {r['mean_flips']:.1f}  pen {_fmt(r['penetration'])}  "
            f"drift {_fmt(r['drift'])}  torque {_fmt(r['peak_torque'], '.2f')}  {r['wall_s']:.1f} s")


def _bad(message: str):
    """Bad input: one line on stderr, exit status 2."""
    print(f"gait_eval.py: {message}", file=sys.stderr)
    raise SystemExit(2)


def _choices(text: str, allowed, what: str) -> list[str]:
    out = [v.strip() for v in text.split(",") if v.strip()]
    bad = [v for v in out if v not in allowed]
    if not out or bad:
        _bad(f"{what} must be a comma list of {', '.join(allowed)}, got {text!r}")
    return out


def rows_of(args) -> list[GaitParams]:
    """The rows to run: the climb's table, or every combination of the options."""
    if args.table:
        return [replace(study_gait(), **kw) for kw in TABLE]
    lazies = {"on": True, "off": False}
    return [study_gait(policy=p, joints=j, lazy=lazies[z], measure=m)
            for p in _choices(args.policies, POLICIES, "--policies")
            for j in _choices(args.joints, JOINTS, "--joints")
            for z in _choices(args.lazy, tuple(lazies), "--lazy")
            for m in _choices(args.measures, MEASURES, "--measures")]


def main(argv=None) -> int:
    """The command: run the rows over the worlds and seeds, print a line each, write the report."""
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="the climb table's seven rows (ignores the row options)")
    ap.add_argument("--worlds", default=",".join(WORLDS))
    ap.add_argument("--seeds", type=int, default=20, help="walks per world and row (seeds first-seed..)")
    ap.add_argument("--first-seed", type=nonneg_int, default=0)
    ap.add_argument("--policies", default="lookahead", help=f"comma list of {', '.join(POLICIES)}")
    ap.add_argument("--joints", default="2dof", help=f"comma list of {', '.join(JOINTS)}")
    ap.add_argument("--lazy", default="on", help="comma list of on, off: look two flips ahead only when "
                    "one flip makes no progress (on, the default) or always (off)")
    ap.add_argument("--measures", "--measure", default=GaitParams().measure,
                    help=f"comma list of {', '.join(MEASURES)} (default {GaitParams().measure})")
    ap.add_argument("--monitor", action="store_true", help="measure penetration, drift and torque at every step")
    ap.add_argument("--out", type=Path, help="write the report (JSON) here")
    a = ap.parse_args(argv)
    worlds = _choices(a.worlds, WORLDS, "--worlds")
    if a.seeds < 1 or a.first_seed < 0:
        _bad("--seeds must be >= 1 and --first-seed >= 0")
    try:
        check_new_file(None if a.out is None else str(a.out), "--out")
    except ValueError as e:
        _bad(str(e))
    gaits = rows_of(a)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    rows = []
    for gait in gaits:
        for world in worlds:
            r = evaluate(world, seeds, gait, a.monitor)
            rows.append(r)
            print(line(r), flush=True)
    if a.out is not None:
        report = {"command": "python tools/gait_eval.py " + " ".join(sys.argv[1:] if argv is None else argv),
                  "version": __version__, "worlds": worlds, "seeds": seeds, "monitor": a.monitor, "rows": rows}
        atomic_write(a.out, json.dumps(report, indent=1) + "\n")
    return 0


