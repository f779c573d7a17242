"""The K experiment: towers, chains and bridges built by K robots at once (``--active K``).

    python tools/crowd.py run --out runs/crowd [--seeds 10] [--ks 1,2,4,8] [--cells tower,chain,bridge20,bridge25]
        [--workers 2]
    python tools/crowd.py pack --out runs/crowd --dest docs/records/crowd.jsonl.gz
    python tools/crowd.py report --records docs/records/crowd.jsonl.gz --figure docs/figures/crowd.png

``run`` runs every (cell, K, seed) not yet recorded in ``OUT/records/``
(one JSON file per run, so a rerun resumes); ``pack`` keeps the records in
the repository (``experiments.archive``); ``report`` reads records only,
prints the table of ``docs/crowd.md`` and draws the figure: the speed-up in
sim time against K (each seed's K = 1 time over its K time, medians), and the
metric and peak stress against K.

Cells (the scenarios' own parameters, F = 10, B = 3, J = 5, unless named):
``tower`` and ``chain`` with 60 robots; ``bridge20`` and ``bridge25``, gaps
20 and 25 at F = 25 (a Table 1 row; at F = 10 a bridge seldom crosses within
the budget, see docs/results-summary.md, "Against the paper"), at most 100 robots; and, for
the active-load option, ``tower-noload`` and ``bridge20-noload`` (``active_load
= "none"``; name them in ``--cells``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..cli import FIGURE_SUFFIXES, Parser, check_new_dir, check_new_file, die, pos_int
from ..core.config import RECORD_BASE

#: The readings its records were made under, kept so that the stored records resume and rerun as they were
#: made: the record base (moments in radii with the progress rule, the defaults before 0.3, and for the
#: bridges the gap between the edge cylinders' faces, the default before 0.2).
MODEL = RECORD_BASE
CELLS = {
    "tower": {"scenario": "tower", "robots": 60, "model": MODEL},
    "chain": {"scenario": "chain", "robots": 60, "model": MODEL},
    "bridge20": {"scenario": "bridge", "robots": 100, "gap": 20.0, "F": 25.0, "model": MODEL},
    "bridge25": {"scenario": "bridge", "robots": 100, "gap": 25.0, "F": 25.0, "model": MODEL},
    # the active-load option's other value (K = 1 is the same run either way)
    "tower-noload": {"scenario": "tower", "robots": 60, "active_load": "none", "model": MODEL},
    "bridge20-noload": {"scenario": "bridge", "robots": 100, "gap": 20.0, "F": 25.0, "active_load": "none",
                        "model": MODEL},
}
#: The cells a plain ``run`` does.
MAIN_CELLS = ["tower", "chain", "bridge20", "bridge25"]


def run_id(cell: str, k: int, seed: int) -> str:
    """A run's id: ``<cell>-K<k>-s<seed>``."""
    return f"{cell}-K{k}-s{seed}"


def cell_specs(cell: str, ks, seeds) -> list:
    """The sweep's specs of one cell for each K and seed (``experiments.sweep.grid``)."""
    from . import sweep as sw

    spec = dict(CELLS[cell])
    return sw.grid(spec.pop("scenario"), seeds, robots=spec["robots"], F=spec.get("F"), gap=spec.get("gap"),
                   active=list(ks), active_load=spec.get("active_load"), model=dict(spec["model"]))


def cell_of(rec: dict) -> str:
    """The cell a sweep record belongs to (its scenario, budget, gap, F and active load)."""
    load = rec.get("active_load") or "contacts"
    for cell, spec in CELLS.items():
        if (spec["scenario"], spec["robots"], spec.get("gap"), spec.get("active_load", "contacts")) == \
                (rec["scenario"], rec["robots"], rec["gap"], load) and rec["F"] == spec.get("F", rec["F"]):
            return cell
    raise ValueError(f"record {rec['run_id']} is of no cell of the K experiment")


def study_record(rec: dict) -> dict:
    """A sweep record (``experiments.sweep.run_one``) as a row of the study: the fields docs/crowd.md reads."""
    cell, k = cell_of(rec), rec["active"]
    reasons = {key[5:]: v for key, v in rec.items() if key.startswith("stop_") and v}
    return {"run_id": run_id(cell, k, rec["seed"]), "cell": cell, "structure": rec["structure"], "K": k,
            "seed": rec["seed"], "robots": rec["robots"], "gap": rec["gap"], "F": rec["F"],
            "active_load": rec.get("active_load") or "contacts", "n_robots": rec["n_robots"],
            "joined": rec["joined"], "metric": rec["metric"], "value": rec["value"],
            "peak_stress": rec["peak_stress"], "sim_time": rec["sim_time"], "waits": rec["waits"],
            "stop_reasons": dict(sorted(reasons.items())), "crossed": rec["crossed"],
            "robots_to_cross": rec["robots_to_cross"], "sim_steps": rec["sim_steps"], "wall_s": rec["wall_s"],
            "cpu_s": rec["cpu_s"], "t": rec["growth"]["t"], "growth": rec["growth"]["value"],
            "version": rec["version"]}


def _run(args) -> int:
    from . import sweep as sw

    specs = []
    for cell in args.cells:
        specs += cell_specs(cell, args.ks, range(args.seeds))
    store = sw.RecordStore(Path(args.out))
    executor = sw.SerialExecutor() if args.workers == 1 else sw.local_executor(args.workers)

    def finished(report) -> None:
        print(f"[{report.skipped + report.ran}/{report.total}] runs done", file=sys.stderr)

    try:
        sw.execute(specs, executor, store, progress=finished)
    finally:
        executor.shutdown()
    return 0


def _load(paths) -> list[dict]:
    """The study's records: packed files as they are, sweep folders' records as study rows."""
    from . import archive
    from . import sweep as sw

    recs = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            recs += [study_record(r) for r in sw.RecordStore(p).collect() if r.get("error") is None]
        else:
            recs += archive.read(p)
    return recs


def _pack(args) -> int:
    from . import archive

    recs = _load([args.out])
    if not recs:
        raise ValueError(f"no records under {args.out}")
    n = archive.pack(recs, args.dest)
    print(f"packed {n} records into {args.dest}")
    return 0


def table(recs: list[dict]) -> tuple[list[str], dict]:
    """The report's rows (markdown) and, per cell, per K: medians of speed-up, metric and stress."""
    by = {}
    for r in recs:
        by.setdefault(r["cell"], {}).setdefault(r["K"], {})[r["seed"]] = r
    lines = ["| cell | K | runs | sim time (tau) | speed-up | metric | peak stress | waits | blocked stops "
             "| crossed | robots to cross | CPU s per robot |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fig = {}
    for cell in [c for c in CELLS if c in by]:
        # K = 1 is the same run whatever the active load: a -noload cell is measured against its cell's K = 1
        base = by[cell].get(1) or by.get(cell.replace("-noload", ""), {}).get(1, {})
        fig[cell] = {}
        for k in sorted(by[cell]):
            runs = by[cell][k]
            seeds = sorted(runs)
            speed = [base[s]["sim_time"] / runs[s]["sim_time"] for s in seeds if s in base and runs[s]["sim_time"]]
            def med(key, runs=runs, seeds=seeds):
                return float(np.median([runs[s][key] for s in seeds]))
            blocked = sum(runs[s]["stop_reasons"].get("blocked", 0) for s in seeds)
            joined = sum(runs[s]["joined"] for s in seeds)
            crossed = [runs[s]["crossed"] for s in seeds if runs[s]["crossed"] is not None]
            rtc = [runs[s]["robots_to_cross"] for s in seeds if runs[s]["crossed"]]
            cpu = float(np.median([runs[s]["cpu_s"] / max(1, runs[s]["joined"]) for s in seeds]))
            row = {"speedup": float(np.median(speed)) if speed else float("nan"), "metric": med("value"),
                   "stress": med("peak_stress"), "metric_q": np.percentile([runs[s]["value"] for s in seeds],
                                                                           [25, 75]).tolist()}
            fig[cell][k] = row
            lines.append(f"| {cell} | {k} | {len(seeds)} | {med('sim_time'):.0f} | {row['speedup']:.2f} | "
                         f"{runs[seeds[0]]['metric']} {row['metric']:.1f} | {row['stress']:.0f} | "
                         f"{med('waits'):.0f} | {blocked} of {joined} | "
                         + (f"{sum(crossed)}/{len(crossed)}" if crossed else "-") + " | "
                         + (f"{np.median(rtc):.1f}" if rtc else "-") + f" | {cpu:.2f} |")
    return lines, fig


def _report(args) -> int:
    recs = _load(args.records)
    lines, fig = table(recs)
    print("\n".join(lines))
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        f, ax = plt.subplots(1, 3, figsize=(12, 3.6))
        colors = {}
        for cell, rows in fig.items():
            ref = fig.get(cell.replace("-noload", ""), rows)
            if 1 not in ref:
                continue
            ks = sorted(rows)
            m1, s1 = ref[1]["metric"] or 1.0, ref[1]["stress"] or 1.0
            if cell.endswith("-noload"):     # the other active load, beside its cell, from K = 1
                ks, style, kw = [1] + ks, "s--", {"color": colors.get(cell.replace("-noload", ""))}
                rows = {1: ref[1], **rows}
            else:
                style, kw = "o-", {}
            line = ax[0].plot(ks, [rows[k]["speedup"] for k in ks], style, label=cell, **kw)[0]
            colors[cell] = line.get_color()
            ax[1].plot(ks, [rows[k]["metric"] / m1 for k in ks], style, color=line.get_color())
            ax[2].plot(ks, [rows[k]["stress"] / s1 for k in ks], style, color=line.get_color())
        kmax = max(max(r) for r in fig.values())
        ax[0].plot([1, kmax], [1, kmax], "k:", lw=0.8, label="ideal (K)")
        ax[0].set(xlabel="K (robots active at once)", ylabel="speed-up in sim time (median)", xscale="log",
                  yscale="log")
        ax[1].set(xlabel="K", ylabel="metric / its K=1 median", xscale="log")
        ax[2].set(xlabel="K", ylabel="peak stress / its K=1 median", xscale="log")
        from matplotlib.ticker import NullFormatter

        ax[0].set_yticks([1, 2, 4, 8])
        ax[0].set_yticklabels(["1", "2", "4", "8"])
        for a in ax:
            a.set_xticks([1, 2, 4, 8])
            a.set_xticklabels(["1", "2", "4", "8"])
            a.xaxis.set_minor_formatter(NullFormatter())
            a.yaxis.set_minor_formatter(NullFormatter())
            a.grid(alpha=0.3)
        ax[0].legend(fontsize=8)
        n = len({r["seed"] for r in recs})
        f.suptitle(f"ReactiveBuild with K robots at once (medians over {n} seeds)", fontsize=10)
        f.tight_layout()
        f.savefig(args.figure, dpi=110)
        print(f"wrote {args.figure}")
    return 0


def main(argv=None) -> int:
    """The command: ``run``, ``pack`` or ``report``."""
    ap = Parser(prog="python tools/crowd.py", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--out", required=True)
    r.add_argument("--seeds", type=pos_int, default=10)
    r.add_argument("--ks", type=lambda s: [int(x) for x in s.split(",")], default=[1, 2, 4, 8])
    r.add_argument("--cells", type=lambda s: s.split(","), default=MAIN_CELLS)
    r.add_argument("--workers", type=pos_int, default=1)
    p = sub.add_parser("pack")
    p.add_argument("--out", required=True)
    p.add_argument("--dest", required=True)
    q = sub.add_parser("report")
    q.add_argument("--records", nargs="+", required=True)
    q.add_argument("--figure")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        bad = [c for c in args.cells if c not in CELLS]
        if bad or args.seeds < 1 or args.workers < 1 or any(k < 1 for k in args.ks):
            print(f"error: cells are {', '.join(CELLS)}; seeds, workers and K at least 1", file=sys.stderr)
            return 2
        try:
            check_new_dir(args.out)
        except ValueError as e:
            die(str(e))
        return _run(args)
    try:   # reading and writing records: what goes wrong is the input's, in one line
        for path in getattr(args, "records", []):
            if not Path(path).exists():
                raise ValueError(f"--records {path}: no such sweep folder or packed file")
        if args.cmd == "pack":
            if not Path(args.out).is_dir():
                raise ValueError(f"--out {args.out}: not a sweep folder")
            check_new_file(args.dest, "--dest", ".gz")
        else:
            check_new_file(args.figure, "--figure", FIGURE_SUFFIXES)
        return {"pack": _pack, "report": _report}[args.cmd](args)
    except KeyError as e:
        die(f"a record lacks the field {e.args[0]!r}: not a record of this study")
    except (OSError, EOFError, ValueError) as e:   # archive errors are ValueErrors
        die(" ".join(str(e).split()) or type(e).__name__)

