r"""Where a chain's (or tower's) robots stop: at its tip, on the ledge's top or on its side; by reversal or recruited.

    python tools/chain_stops.py --F 10 --seeds 5 [--robots 100] [--model KEY=VALUE ...]
    python tools/chain_stops.py --scenario tower --F 25 --seeds 5

Builds the bundled ``chain`` scenario for seeds 0..K-1 and sorts every
joined robot by its stop reason and by where it joined: ``tip`` (its
center lower, by more than half a sphere radius, than every robot's before
it: it lengthened the chain), ``top`` (its center above the ledge's plane,
z = 0: the carpet behind the edge) or ``side`` (anywhere else: on the
hanging part, not below it). A robot stopped by reversal at the tip is the
chain growing as Algorithm 1 means it to; one stopped by reversal on the
top is a robot that found no way on toward the goal, 600 below the edge.
With ``--scenario tower`` the places are ``ground`` (a sphere on the
plane), ``apex`` (off the ground, its highest sphere above every sphere
before it by more than half a radius: it raised the tower) or ``flank``.
Prints one line per seed and the totals. Bad input: one line, exit 2.
"""
from __future__ import annotations

import time

from ..cli import Parser, die

PLACES = ("tip", "top", "side")
TOWER_PLACES = ("apex", "ground", "flank")


def place(z: float, lowest: float) -> str:
    """Where a robot with center height ``z`` joined, given the lowest center before it."""
    if z < lowest - 0.5:
        return "tip"
    return "top" if z > 0.0 else "side"


def tower_place(spheres, highest: float) -> str:
    """Where a tower robot with sphere centers ``spheres`` (3, 3) joined, given the highest sphere before it."""
    if float(spheres[:, 2].min()) < 1.05:
        return "ground"
    return "apex" if float(spheres[:, 2].max()) > highest + 0.5 else "flank"


def tally(structure_spheres, reasons, tower: bool = False) -> dict[str, int]:
    """Counts of ``{reason}_{place}`` over the robots in join order (spheres: robots x 3 x 3)."""
    counts: dict[str, int] = {}
    lowest, highest = float("inf"), float("-inf")
    for spheres, reason in zip(structure_spheres, reasons):
        z = float(spheres[:, 2].mean())
        kind = reason if reason in ("reversal", "recruited") else "other"
        key = f"{kind}_{tower_place(spheres, highest) if tower else place(z, lowest)}"
        counts[key] = counts.get(key, 0) + 1
        lowest, highest = min(lowest, z), max(highest, float(spheres[:, 2].max()))
    return counts


def line(counts: dict[str, int], places=PLACES) -> str:
    """One printable line for a tally: robots, and each reason's share by place."""
    n = sum(counts.values())
    parts = []
    for reason in ("reversal", "recruited", "other"):
        got = [f"{p} {counts.get(f'{reason}_{p}', 0)}" for p in places]
        total = sum(counts.get(f"{reason}_{p}", 0) for p in places)
        parts.append(f"{reason} {total} ({100.0 * total / max(n, 1):.0f}%: {', '.join(got)})")
    return f"{n} robots; " + "; ".join(parts)


def main(argv=None) -> int:
    """The command: build the seeds, print a line each and the totals."""
    ap = Parser(prog="tools/chain_stops.py", description="Where a chain's (or a tower's) robots stop, and why.")
    ap.add_argument("--scenario", choices=("chain", "tower"), default="chain", help="chain (default) or tower")
    ap.add_argument("--F", type=float, default=10.0, help="the threshold F (default 10)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..K-1 (default 5)")
    ap.add_argument("--robots", type=int, default=100, help="robots per structure (default 100)")
    ap.add_argument("--model", action="append", metavar="KEY=VALUE", help="a reading of the paper (repeatable)")
    args = ap.parse_args(argv)
    from ..core import config
    from ..sim import build

    try:
        if not 1 <= args.seeds <= 100:
            raise ValueError(f"--seeds {args.seeds}: give 1 to 100")
        sc = config.get(args.scenario).with_overrides(robots=args.robots, F=args.F,
                                                model=config.parse_readings(args.model))
    except (ValueError, TypeError) as e:
        die(" ".join(str(e).split()))
    total: dict[str, int] = {}
    t0 = time.perf_counter()
    tower = args.scenario == "tower"
    places = TOWER_PLACES if tower else PLACES
    print(f"{args.scenario}, F={sc.params.F:g}, {sc.robots} robots, model {sc.model.changed() or 'the defaults'}")
    for seed in range(args.seeds):
        res = build.run(sc.with_overrides(seed=seed))
        counts = tally(res.structure.spheres.reshape(-1, 3, 3), [r["stop_reason"] for r in res.rows], tower)
        for k, v in counts.items():
            total[k] = total.get(k, 0) + v
        print(f"seed {seed}: {line(counts, places)} ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"all: {line(total, places)}")
    return 0

