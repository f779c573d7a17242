r"""Regenerate ``docs/fidelity.md``: the readings of the paper, side by side, from sweep records.

    python tools/fidelity.py --records docs/records/results-matrix.jsonl.gz docs/records/fidelity-*.jsonl.gz \\
        --before docs/records/before-d106fce/*.jsonl.gz --out docs/fidelity.md --note-file docs/fidelity_note.md

Records are grouped by the reading they ran under (their ``model`` field:
the ``config.Model`` choices that differ from the defaults). Two tables:

* the screen: four cells of the paper's matrix, a few seeds each, for every
  reading tried (the tower at F=10, the chain at F=10, the cantilever at
  F=5, the bridge over a gap of 25 at F=10);
* the scorecard of ``tools/results.py`` at the paper's own F (no scale
  factor) for the readings whose F cells were run (towers, chains and
  cantilevers at every F, Table 1's F rows).

Never runs the simulation. Bad input: one line, exit status 2.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..cli import Parser, check_new_file, die
from . import analysis as an
from . import table1 as t1
from .archive import reading
from .claims import cell_reproduces, fam, scorecard, shape_profile, tally

#: The screen's cells: (label, scenario, F, robots, gap).
SCREEN = (("tower", "tower", 10.0, 100, None), ("chain", "chain", 10.0, 100, None),
          ("cantilever", "cantilever", 5.0, 60, None), ("bridge", "bridge", 10.0, 60, 25.0))


def by_reading(records: list[dict]) -> dict[str, list[dict]]:
    """Finished records grouped by reading, the default first, then by name.

    A bridge-only reading (``config.BRIDGE_ONLY``: how the gap is measured)
    leaves towers, chains and cantilevers as they are, so each group of
    bridges is joined by the other structures' records of the same reading
    without it: today's default towers, say, count both for the default and
    for ``gap_measure=faces``.
    """
    from ..core.config import BRIDGE_ONLY

    def strip(name: str) -> str:
        kept = [kv for kv in name.split(", ") if kv.split("=")[0] not in BRIDGE_ONLY]
        return ", ".join(kept) if kept and kept != ["default"] else "default"

    bridges: dict[str, list[dict]] = {}
    others: dict[str, list[dict]] = {}
    for r in an.ok(records):
        (bridges if r.get("gap") is not None else others).setdefault(reading(r), []).append(r)
    out = {name: list(rs) for name, rs in others.items()}
    for name, rs in bridges.items():
        out[name] = out.get(name, []) + ([] if name in others else list(others.get(strip(name), []))) + rs
    return dict(sorted(out.items(), key=lambda kv: (kv[0] != "default", kv[0])))


def reversal_share(rs: list[dict]) -> float:
    """Percent of the robots added that stopped by reversal."""
    n = sum(r["n_robots"] for r in rs)
    return 100.0 * sum(r.get("stop_reversal", 0) for r in rs) / n if n else float("nan")


def gain_after_25(chains: list[dict]) -> float:
    """Mean depth the chains gained from N = 25 to their end (nan if they are not longer than 25)."""
    g = an.growth(chains)
    return float(np.mean(g[:, -1] - g[:, 24])) if g.shape[1] > 25 else float("nan")


def median_stall(cantilevers: list[dict]) -> float:
    """Median N at which the cantilevers stopped lengthening (``analysis.stall_n``)."""
    return float(np.median([an.stall_n(r["growth"]["value"]) for r in cantilevers]))


def shape(rs: list[dict], structure: str) -> float:
    """The profile exponent the scorecard fits (``claims.shape_profile``)."""
    return an.profile_fit(*shape_profile(rs, structure))["p"]


def screen_row(rs: list[dict]) -> list[str] | None:
    """One reading's row of the screen table (its cells' figures), or None without records."""
    cell = {}
    for label, scenario, F, robots, gap in SCREEN:
        if gap is None:
            cell[label] = an.select(rs, scenario=scenario, F=F, robots=robots, B=3.0, J=5)
        else:  # a bridge: the screen's budget, else the smallest larger one (crossed if within the screen's)
            runs = [r for r in an.ok(rs) if r["scenario"] == scenario and r["F"] == F and r.get("gap") == gap
                    and r["robots"] >= robots and r["B"] == 3.0 and r["J"] == 5]
            least = min((r["robots"] for r in runs), default=None)
            cell[label] = [r for r in runs if r["robots"] == least]
    if not all(cell.values()):
        return None
    t, ch, ca, b = (cell[k] for k in ("tower", "chain", "cantilever", "bridge"))
    grow = gain_after_25(ch)
    cap = SCREEN[-1][3]
    crossed = sorted(r["robots_to_cross"] for r in b if r.get("crossed") and r["robots_to_cross"] <= cap)
    return [f"{np.mean([r['value'] for r in t]):.1f}", f"{shape(t, 'tower'):.2f}", f"{reversal_share(t):.0f}",
            f"{np.mean([r['value'] for r in ch]):.1f}", f"{shape(ch, 'chain'):.2f}", f"{reversal_share(ch):.0f}",
            f"{grow:.1f}", f"{median_stall(ca):.0f}",
            f"{len(crossed)}/{len(b)}" + (f" (N {', '.join(map(str, crossed))})" if crossed else ""),
            str(min(len(v) for v in cell.values()))]


def score_row(rs: list[dict], paper_rows: list[dict]) -> list[str] | None:
    """One reading's row of the scorecard table (verdicts, Table 1 cells), or None without records."""
    fcells = {(r["scenario"], r["F"], r.get("gap")) for r in rs}
    if len(fcells) < 24:  # the F cells: 5 towers, 5 chains, 5 cantilevers, 9 bridges
        return None
    cards, rows = scorecard(rs, 1.0, paper_rows)
    v = {c["claim"]: c for c in cards}
    # the claims run, on every cell and on the F cells alone (B=3, J=5), which every reading here has
    count = tally(cards)
    fcount = tally(scorecard([r for r in rs if r["B"] == 3.0 and r["J"] == 5], 1.0, paper_rows)[0])
    claims = [f"{n['reproduces']} / {n['partly']} / {n['does not']} of {len(cards) - n['not run']}"
              for n in (count, fcount)]
    done = [r for r in rows if r["ours"]]
    good = sum(cell_reproduces(r) for r in done)
    fams = {s: fam(rs, s) for s in ("tower", "chain", "cantilever")}  # the scorecard's F families
    shapes = {s: [shape(f, s) for F, f in fams[s].items() if F > 1.0] for s in ("tower", "chain")}
    stall = [median_stall(f) for f in fams["cantilever"].values()]
    rev = [reversal_share([r for f in fams[s].values() for r in f]) for s in ("tower", "chain")]
    return [*claims,
            f"{good} of {len(done)}",
            ", ".join(f"{p:.2f}" for p in shapes["tower"]), ", ".join(f"{p:.2f}" for p in shapes["chain"]),
            ", ".join(f"{s:.0f}" for s in stall), f"{rev[0]:.0f} / {rev[1]:.0f}",
            v["F = 10 and 25 keep lengthening to the end of the run"]["verdict"],
            str(min(len(r) for r in an.cells(rs).values()))]


def by_f_rows(rs: list[dict]) -> list[list[str]] | None:
    """Per F (B=3, J=5): the F cells' figures that the readings move, or None without all 15 cells.

    Tower height and percent stopped by reversal; chain depth, reversal
    percent and depth gained after N = 25; the cantilever's median stall N
    and its mean reach; the gap-25 bridges crossed with fewer than 100 robots (where
    the reading has them).
    """
    fams = {s: fam(rs, s) for s in ("tower", "chain", "cantilever")}
    if any(len(f) < 5 for f in fams.values()):
        return None
    out = []
    for F in sorted(fams["tower"]):
        t, ch, ca = (fams[s][F] for s in ("tower", "chain", "cantilever"))
        gain = gain_after_25(ch)
        b = an.select(rs, structure="bridge", F=F, B=3.0, J=5, gap=25.0)
        crossed = sum(1 for r in b if r.get("crossed") and r["robots_to_cross"] < 100)
        out.append([f"{F:g}", f"{np.mean([r['value'] for r in t]):.1f}", f"{reversal_share(t):.0f}",
                    f"{np.mean([r['value'] for r in ch]):.1f}", f"{reversal_share(ch):.0f}", f"{gain:.1f}",
                    f"{median_stall(ca):.0f}", f"{np.mean([r['value'] for r in ca]):.1f}",
                    f"{crossed}/{len(b)}" if b else "-"])
    return out


def tables(groups: dict[str, list[dict]], paper_rows: list[dict], level: str = "##") -> list[str]:
    """The screen and the scorecard tables of one code version's records, grouped by reading."""
    L = [f"{level} The screen", "",
         "Four cells of the paper's matrix at its own F, for every reading tried: the tower (F=10, 100 robots), "
         "the chain (F=10, 100 robots), the cantilever (F=5, 60 robots) and the bridge (F=10, gap 25, within 60 "
         "robots: where no run had that budget, the runs of the smallest larger one, crossed if they crossed within "
         "60); B=3, J=5. Tower: mean height, shape exponent "
         "(spheres near a height against the distance from the top, summed at common heights as the scorecard "
         "does; the paper: 2), percent of robots stopped by reversal. Chain: mean depth, shape exponent from "
         "the tip, the part above z = -3 left out as the scorecard does (the paper: 1.75), reversal percent, "
         "mean depth gained after N=25. Cantilever: median stall N "
         "(the paper: about 20). Bridge: runs crossed, and at which N (the paper: 100% within 100, median 17.8).",
         "", "| reading | tower height | tower shape | tower rev % | chain depth | chain shape | chain rev % | "
         "chain gain after 25 | cantilever stall N | bridge crossed | seeds |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, rs in groups.items():
        row = screen_row(rs)
        if row:
            L.append(f"| {name} | " + " | ".join(row) + " |")
    L += ["", f"{level} The scorecard at the paper's F", "",
          "`tools/results.py`'s rules (see `docs/results.md`) on the F cells of the matrix: towers, chains "
          "and cantilevers at F = 1, 2.5, 5, 10, 25 (B=3, J=5; cantilevers of 60 robots) and Table 1's F rows "
          "(F = 5, 10, 25 over gaps 20, 25, 30, within 100 robots), with the B and J cells where a reading has "
          "them (claims without their cells read 'not run' and are not counted). "
          "Claims: reproduce / partly / do not, "
          "of the claims run; the same on the F cells alone (B=3, J=5), which every reading has. "
          "Shapes at F = 2.5, 5, 10, 25 (the paper: tower 2, chain 1.75); cantilever stall "
          "N at F = 1, 2.5, 5, 10, 25 (the paper: about 5, 17, 20, then still lengthening).", "",
          "| reading | claims | claims of the F cells | Table 1 cells | tower shape | chain shape | "
          "cantilever stall N | rev % tower / chain | F=10, 25 keep lengthening | seeds (fewest in a cell) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for name, rs in groups.items():
        row = score_row(rs, paper_rows)
        if row:
            L.append(f"| {name} | " + " | ".join(row) + " |")
    rows = {name: by_f_rows(rs) for name, rs in groups.items()}
    if any(rows.values()):
        L += ["", f"{level} The F cells, F by F", "",
              "For each reading with the F cells (B=3, J=5; means over the seeds unless said): tower height and "
              "percent of its robots stopped by reversal; chain depth, reversal percent and depth gained after "
              "N = 25; the cantilever's median stall N (the paper: about 5, 17, 20 for F = 1, 2.5, 5, still "
              "lengthening at 10 and 25) and mean reach; gap-25 bridges crossed with fewer than 100 robots (the paper: "
              "F = 5, 22%; F = 10 and 25, 100%).", "",
              "| reading | F | tower height | tower rev % | chain depth | chain rev % | chain gain after 25 | "
              "cantilever stall N | cantilever reach | bridge 25 crossed |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        for name, r in rows.items():
            for row in r or []:
                L.append(f"| {name} | " + " | ".join(row) + " |")
    return L


def render(records: list[dict], note: str | None, command: str, before: list[dict] | None = None) -> str:
    """The page of the readings side by side (markdown)."""
    paper_rows = t1.read_paper()
    n = len(records) + len(before or [])
    L = ["# Fidelity: the readings of the paper, side by side", "",
         f"Generated on {time.strftime('%Y-%m-%d')} from {n} sweep records by `{command}`. "
         "Do not edit the tables by hand: rerun the command.", ""]
    if note:
        L += [note, ""]
    if before:
        L += ["## On the current code", ""]
        L += tables(by_reading(records), paper_rows, "###")
        L += ["", "## On the code before d106fce", "",
              "The same tables from the records made before every joined sphere collided in Bullet (`--before`): "
              "they compare readings with each other, not with the current code's.", ""]
        L += tables(by_reading(before), paper_rows, "###")
    else:
        L += tables(by_reading(records), paper_rows)
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    """The fidelity command; its exit status."""
    ap = Parser(prog="tools/fidelity.py", description="Regenerate docs/fidelity.md from sweep records.")
    ap.add_argument("--records", nargs="+", required=True, metavar="PATH",
                    help="sweep folders or packed records (.jsonl.gz)")
    ap.add_argument("--out", default="docs/fidelity.md", help="the Markdown file to write")
    ap.add_argument("--before", nargs="+", metavar="PATH",
                    help="records of the code before d106fce, in tables of their own")
    ap.add_argument("--note-file", metavar="PATH", help="Markdown to include before the tables")
    args = ap.parse_args(argv)
    from ..core.atomic import atomic_write
    from .archive import check_records, load_checked

    out = Path(args.out)
    try:
        check_new_file(args.out, "--out")
        records = load_checked(args.records)
        before = load_checked(args.before) if args.before else None
        check_records(records)
        check_records(before or [], "--before")
    except (OSError, ValueError) as e:
        die(" ".join(str(e).split()))
    try:
        note = Path(args.note_file).read_text().strip() if args.note_file else None
    except (OSError, UnicodeDecodeError) as e:
        die(f"--note-file {args.note_file}: cannot read it: {getattr(e, 'strerror', None) or e}")
    if not an.ok(records):
        die(f"no finished records under {', '.join(args.records)}")
    command = "python tools/fidelity.py " + " ".join(sys.argv[1:] if argv is None else argv)
    try:
        atomic_write(out, render(records, note, command, before))
    except OSError as e:
        die(f"--out {out}: cannot write it: {e.strerror or e}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
