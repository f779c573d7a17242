r"""Bond strength against F: which (F, S) build without a failure, and what exceeding S costs.

    python tools/bonds.py run --scenario tower --robots 60 --F 1,2.5,5,10,25 --S 0,75,150,300 \
        --seeds 10 --out docs/records/bonds-tower.jsonl.gz [--workers 2]
    python tools/bonds.py figure docs/records/bonds-*.jsonl.gz --out docs/figures/bonds_FS.png
    python tools/bonds.py table docs/records/bonds-*.jsonl.gz       # the table of docs/bonds.md

``run`` runs every (F, S, seed) of the grid (S = 0: unbreakable, the paper's
bonds, whose peak stress is the reference) and packs one record per run
(``experiments.archive``): the summary's ``peak_stress``, metric,
``bonds_broken``, ``collapses``, ``robots_lost``, ``fall_penetration``,
joined and the largest bond stress and closest sphere centers of the final
structure. A rerun with the same output file adds only the missing runs.
``figure`` draws the F-S plane: each cell's share of runs without a break,
and the unbreakable runs' median peak stress against F (the boundary the
paper's "scale F to robot capability" predicts). It reads records only.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..cli import Parser, nonneg_int, pos_int


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    if not vals or not all(np.isfinite(v) and v >= 0 for v in vals):
        raise argparse.ArgumentTypeError(f"numbers >= 0 only, got {text!r}")
    return vals


def study_id(scenario: str, robots: int, gap, F: float, S: float, seed: int) -> str:
    """A run's id in the study's records: ``<scenario>-n<robots>-g<gap>-F<F>-S<S>-s<seed>`` (S = 0: unbreakable)."""
    return f"{scenario}-n{robots}-g{gap or 0:g}-F{F:g}-S{S:g}-s{seed}"


def study_record(rec: dict) -> dict:
    """A sweep record (``experiments.sweep.run_one``) as a row of the study: the fields docs/bonds.md reads."""
    S = rec.get("bond_strength") or 0.0
    return {"run_id": study_id(rec["scenario"], rec["robots"], rec["gap"], rec["F"], S, rec["seed"]),
            **{k: rec[k] for k in ("scenario", "robots", "F", "seed", "gap")}, "S": S,
            "added": rec["n_robots"], "joined": rec["joined"], "metric": rec["value"], "metric_name": rec["metric"],
            "peak_stress": rec["peak_stress"], "max_bond_stress": rec["max_bond_stress"],
            "min_center_distance": rec["min_center_distance"],
            "bonds_broken": rec.get("bonds_broken", 0), "collapses": rec.get("collapses", 0),
            "robots_lost": rec.get("robots_lost", 0), "fall_penetration": rec.get("fall_penetration", 0.0),
            "crossed": rec["crossed"], "robots_to_cross": rec["robots_to_cross"], "wall_s": rec["wall_s"]}


def cmd_run(args) -> int:
    """``run``: the (F, S, seed) grid not yet in the output file, through the sweep, packed as runs finish."""
    import tempfile

    from ..core.config import RECORD_BASE
    from . import archive
    from . import sweep as sw

    out = Path(args.out)
    have = {r["run_id"]: r for r in archive.read(out)} if out.exists() else {}
    # the readings the stored records were made under, the record base, so that a resumed or rerun grid
    # stays the grid of docs/bonds.md: moments in radii with the progress rule (the defaults before 0.3),
    # and the gap between the edge cylinders' faces (the default before 0.2)
    grid = sw.grid(args.scenario, range(args.seed_start, args.seed_start + args.seeds), robots=args.robots,
                   F=args.F, gap=args.gap, bond_strength=[S or None for S in args.S], model=dict(RECORD_BASE))
    specs = [s for s in grid
             if study_id(s.scenario, s.robots, s.gap, s.F, s.bond_strength or 0.0, s.seed) not in have]
    print(f"{len(specs)} runs to do, {len(have)} recorded", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        store = sw.RecordStore(Path(args.work) if args.work else Path(tmp))
        executor = sw.SerialExecutor() if args.workers == 1 else sw.local_executor(args.workers)
        wanted = {s.run_id for s in specs}

        def finished(_report) -> None:  # after every run: an interrupted sweep keeps what it did
            for rec in store.collect():
                if rec.get("error") is None and rec["run_id"] in wanted:
                    row = study_record(rec)
                    if row["run_id"] not in have:
                        have[row["run_id"]] = row
                        print(json.dumps({k: row[k] for k in ("run_id", "bonds_broken", "robots_lost", "metric")}),
                              file=sys.stderr)
            archive.pack(list(have.values()), out)

        try:
            sw.execute(specs, executor, store, progress=finished)
        finally:
            executor.shutdown()
    return 0


def cmd_figure(args) -> int:
    """``figure``: the F-S plane from the records (runs nothing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from . import archive

    recs = [r for p in args.records for r in archive.read(p)]
    kinds = sorted({(r["scenario"], r["gap"] or 0) for r in recs})
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.2 * len(kinds), 4.4), squeeze=False)
    for ax, (name, gap) in zip(axes[0], kinds):
        rs = [r for r in recs if r["scenario"] == name and (r["gap"] or 0) == gap]
        Fs = sorted({r["F"] for r in rs})
        peaks = [[r["peak_stress"] for r in rs if r["F"] == F and r["S"] == 0] or [np.nan] for F in Fs]
        ax.plot(Fs, [np.median(p) for p in peaks], "k--", lw=1, label="peak stress, unbreakable bonds (median)")
        ax.fill_between(Fs, [min(p) for p in peaks], [max(p) for p in peaks], color="0.85", zorder=0,
                        label="its range over the seeds")
        for F in Fs:
            for S in sorted({r["S"] for r in rs if r["S"] > 0}):
                cell = [r for r in rs if r["F"] == F and r["S"] == S]
                if not cell:
                    continue
                safe = np.mean([r["bonds_broken"] == 0 for r in cell])
                lost = np.mean([r["robots_lost"] / r["added"] for r in cell])
                ax.scatter([F], [S], s=60 + 400 * lost, c=[plt.cm.RdYlGn(safe)], edgecolors="k", zorder=3)
                ax.annotate(f"{100 * lost:.0f}%", (F, S), textcoords="offset points", xytext=(7, 5), fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        # every strength and peak in view, with room for the largest markers and their labels
        ys = [r["S"] for r in rs if r["S"] > 0] + [v for p in peaks for v in p if np.isfinite(v)]
        ax.set_ylim(min(ys) / 1.4, max(ys) * 1.4)
        ax.set_xlim(min(Fs) / 1.3, max(Fs) * 1.4)
        ax.set_xticks(Fs, [f"{F:g}" for F in Fs])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("threshold force F (sphere weights)")
        ax.set_ylabel("bond strength S (weight / radius$^2$)")
        n = rs[0]["robots"]
        ax.set_title(f"{name} ({n} robots{f', gap {gap:g}' if gap else ''}), {len({r['seed'] for r in rs})} seeds")
        ax.legend(loc="best", fontsize=7)
    fig.text(0.5, 0.005, "color: share of runs without a broken bond (green all, red none)\n"
             "size and label: robots lost, % of those added", ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def cmd_table(args) -> int:
    """A markdown table of the records, one row per (scenario, F, S)."""
    from . import archive

    recs = [r for p in args.records for r in archive.read(p)]
    print("| scenario | F | S | runs | with breaks | bonds broken (median) | robots lost (mean) | "
          "metric (median) | largest final bond stress | closest sphere centers | deepest overlap in a fall |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["scenario"], r["gap"] or 0, r["F"], r["S"]) for r in recs})
    for name, gap, F, S in keys:
        c = [r for r in recs if (r["scenario"], r["gap"] or 0, r["F"], r["S"]) == (name, gap, F, S)]
        label = f"{name} gap {gap:g}" if gap else name
        print(f"| {label} | {F:g} | {'unbreakable' if S == 0 else f'{S:g}'} | {len(c)} | "
              f"{sum(r['bonds_broken'] > 0 for r in c)} | {np.median([r['bonds_broken'] for r in c]):g} | "
              f"{np.mean([r['robots_lost'] for r in c]):.1f} of {np.mean([r['added'] for r in c]):.3g} | "
              f"{c[0]['metric_name']} {np.median([r['metric'] for r in c]):.1f} | "
              f"{max(r['max_bond_stress'] for r in c):.1f} | {min(r['min_center_distance'] or 9 for r in c):.3f} | "
              f"{max(r['fall_penetration'] for r in c):.3f} |")
    return 0


def main(argv=None) -> int:
    """The command: ``run``, ``figure`` or ``table``."""
    ap = Parser(prog="tools/bonds.py", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the grid and pack its records")
    r.add_argument("--scenario", default="tower", choices=("tower", "bridge"))
    r.add_argument("--robots", type=pos_int, default=60)
    r.add_argument("--gap", type=float, default=None)
    r.add_argument("--F", type=_floats, required=True)
    r.add_argument("--S", type=_floats, required=True, help="bond strengths; 0: unbreakable")
    r.add_argument("--seeds", type=pos_int, default=3)
    r.add_argument("--seed-start", type=nonneg_int, default=0)
    r.add_argument("--workers", type=pos_int, default=2)
    r.add_argument("--work", help="a sweep folder for the runs' own records (default: a temporary one)")
    r.add_argument("--out", required=True)
    f = sub.add_parser("figure", help="draw the F-S figure from packed records")
    f.add_argument("records", nargs="+")
    f.add_argument("--out", required=True)
    t = sub.add_parser("table", help="print a markdown table of packed records")
    t.add_argument("records", nargs="+")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "figure": cmd_figure, "table": cmd_table}[args.cmd](args)

