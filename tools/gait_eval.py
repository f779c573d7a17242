"""Tally the gait over random starts: success and stop reasons per world and policy.

    python tools/gait_eval.py --worlds floor,wall,ceiling,edge,pile --seeds 20
    python tools/gait_eval.py --worlds pile --seeds 20 --policies lookahead,greedy,naive --joints 2dof,hinge

Prints one line per (world, policy, joints) and writes the rows as JSON with --out.
"""
from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

from rb_bullet.core.config import GaitParams
from rb_bullet.experiments.worlds import walk
from rb_bullet.sim.climber import ExecParams


def evaluate(world: str, seeds, policy: str = "lookahead", joints: str = "2dof", monitor: bool = False,
             measure: str = "center") -> dict:
    """Run one robot per seed in ``world``; return the tally."""
    ok, reasons, flips, worst_pen, worst_drift, wall = 0, Counter(), [], 0.0, 0.0, 0.0
    summit_reversal = 0
    for seed in seeds:
        t = time.perf_counter()
        c, gw = walk(world, seed, GaitParams(policy=policy, joints=joints, measure=measure),
                     ExecParams(monitor=monitor))
        wall += time.perf_counter() - t
        s = gw.success(c.pose)
        ok += s
        summit_reversal += s and c.stop_reason == "reversal"
        reasons[c.stop_reason] += 1
        flips.append(len(c.trace))
        worst_pen = max([worst_pen] + [tr.penetration for tr in c.trace])
        worst_drift = max([worst_drift] + [tr.drift for tr in c.trace])
        c.world.close()
    n = len(list(seeds))
    return {"world": world, "policy": policy, "joints": joints, "measure": measure, "runs": n, "success": ok,
            "success_by_reversal": summit_reversal, "reasons": dict(reasons),
            "mean_flips": sum(flips) / max(1, n), "max_penetration": worst_pen, "max_drift": worst_drift,
            "wall_s": wall}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="floor,wall,ceiling,edge,pile")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--policies", default="lookahead")
    ap.add_argument("--joints", default="2dof")
    ap.add_argument("--monitor", action="store_true")
    ap.add_argument("--measure", default="sphere")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    seeds = range(a.first_seed, a.first_seed + a.seeds)
    for world in a.worlds.split(","):
        for policy in a.policies.split(","):
            for joints in a.joints.split(","):
                r = evaluate(world, seeds, policy, joints, a.monitor, a.measure)
                rows.append(r)
                print(f"{world:8s} {policy:9s} {joints:5s} {a.measure:6s} success {r['success']:3d}/{r['runs']}  "
                      f"(by reversal {r['success_by_reversal']})  reasons {r['reasons']}  "
                      f"flips {r['mean_flips']:.1f}  pen {r['max_penetration']:.1e}  "
                      f"drift {r['max_drift']:.1e}  {r['wall_s']:.1f} s", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
