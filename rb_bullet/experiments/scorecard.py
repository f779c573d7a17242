"""Regenerate ``docs/results.md`` from sweep records: a scorecard of the paper's section 4 (the page and its command).

    rb-bullet results --records runs/sweeps --out docs/results.md [--figures docs/figures] [--scale S]

Every quantitative claim of section 4 gets the paper's value, ours, the runs
behind ours and a verdict (reproduces / partly / does not / not run), scored
at the paper's F. The scale of F (FireAnt3D-notes) is measured once, on one
reference (Table 1, F=10 B=3 J=5, gap 25: the paper's median 17.8 robots),
and reported; with ``--scale S`` the claims are scored again at F = S x the
paper's F, side by side, wherever records at those F exist. Never runs the
simulation. Bad input: one line, exit status 2. The claims themselves are
``experiments.claims``. ``rb-bullet results``, ``python -m rb_bullet.experiments.scorecard`` and
``python tools/results.py`` are this command.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ..cli import Parser, check_new_file, die, pos_float
from . import analysis as an
from . import claims
from . import table1 as t1
from .archive import check_records
from .claims import RULES, cell_reproduces, measure_scale, scorecard, set_profile_align, tally
from .sweep import PAPER_F

#: The checkout's root (paths in a sweep's history are shown relative to it).
REPO = Path(__file__).resolve().parent.parent.parent


KNOWN = {  # error text -> what is known of its cause (from reading the build loop and probing runs)
    "could not find a free start position": (
        "`layout.spawn_pose` gave up after 100 tries to place a new robot on the ledge top behind the structure: "
        "robots that stop on the ledge top short of the edge fill the spawn area (at code 9048da2 every chain "
        "run ended so, its robots stopping by reversal on the ledge top)"),
}


def annotate(cards: list[dict], records: list[dict], scale: float) -> None:
    """A claim with no finished runs whose runs all raised: verdict 'does not', why = the error (and its cause)."""
    for c in cards:
        bad = [r for r in records if r.get("error") and r.get("scenario") == c["section"]
               and any(np.isclose(r["F"], F * scale) for F in PAPER_F) and r["B"] == 3.0 and r["J"] == 5]
        if not bad:
            continue
        if c["verdict"] != "not run":
            c["runs"] += f" (and {len(bad)} that raised, left out)"
            continue
        msgs = sorted({r["error"] for r in bad})
        c["verdict"] = "does not"
        c["runs"] = f"{len(bad)} runs, all raised"
        why = f"every run raised `{msgs[0]}`" + (f" (and {len(msgs) - 1} other messages)" if len(msgs) > 1 else "")
        for key, cause in KNOWN.items():
            if key in msgs[0]:
                why += f": {cause}"
        c["why"] = why


def stops(rs: list[dict]) -> str:
    """Share of robots by stop reason over finished runs: recruited / reversal / other, in percent."""
    tot = {}
    for r in rs:
        for k, v in r.items():
            if k.startswith("stop_"):
                tot[k[5:]] = tot.get(k[5:], 0) + v
    n = sum(tot.values())
    if not n:
        return "-"
    rec, rev = tot.get("recruited", 0), tot.get("reversal", 0)
    return f"{100 * rec / n:.0f} / {100 * rev / n:.0f} / {100 * (n - rec - rev) / n:.0f}"


def provenance(roots: list[str]) -> list[str]:
    """The commands that made the sweep folders under ``roots``, one markdown line each (their histories)."""
    out = []
    for root in roots:
        for p in sorted(Path(root).glob("**/sweep.json")) or sorted(Path(root).glob("sweep.json")):
            try:
                meta = json.loads(p.read_text())
            except (OSError, ValueError):
                continue
            for m in meta.get("history", [meta]):
                argv = " ".join(m.get("argv", [])).replace(str(REPO) + "/", "")
                out.append(f"- `{p.parent.name}`: `python tools/sweep.py {argv}` "
                           f"(started {m.get('started', '?')}, code {m.get('code') or 'see the note above'})")
    return out


def errors_note(records) -> list[str]:
    """The runs that raised, grouped by structure and message, one markdown line each."""
    bad = [r for r in records if r.get("error")]
    out = []
    by = {}
    for r in bad:
        by.setdefault((r["scenario"], r["error"]), []).append(r)
    for (s, e), rs in sorted(by.items()):
        Fs = ", ".join(f"{F:g}" for F in sorted({r["F"] for r in rs}))
        out.append(f"- {s}: {len(rs)} runs raised `{e}` (F = {Fs})")
    return out


def second_set(cards, rows, second, paper_rows, first=()) -> list[str]:
    """The scorecard again on a second set of runs, claim by claim beside the first, with the verdicts that differ.

    The second set may be other seeds of the same cells, or a smaller sample drawn from ``first`` (the records
    above), which the page then says.
    """
    if not an.ok(second):
        return ["## A second set of seeds", "", f"No run of `--second` finished (all {len(second)} raised); "
                "there is nothing to score beside the one above.", ""]
    cards2, rows2 = scorecard(an.ok(second), 1.0, paper_rows)
    annotate(cards2, second, 1.0)
    by = {(c["section"], c["claim"]): c for c in cards2}
    seeds = sorted({r["seed"] for r in an.ok(second)})
    mine = {(key, r["seed"]) for key, rs in an.cells(an.ok(first)).items() for r in rs}
    theirs = {(key, r["seed"]) for key, rs in an.cells(an.ok(second)).items() for r in rs}
    per_cell = int(np.median([len(rs) for rs in an.cells(second).values()]))
    overlap = ("; they are a subset of the runs above" if theirs <= mine else
               "; some of them are runs above too" if theirs & mine else "")
    L = ["## A second set of seeds", "",
         f"The same scorecard on {len(second)} runs of the same cells (`--second`; seeds "
         f"{seeds[0]}-{seeds[-1]}, {per_cell} a cell{overlap}), beside the one above: whether the verdicts "
         "hold when the seeds or the sample change.", "",
         "| structure | claim | verdict | ours | second set: verdict | second set: ours |",
         "|---|---|---|---|---|---|"]
    same, moved = 0, []
    for c in cards:
        c2 = by.get((c["section"], c["claim"]))
        if c2 is None:
            continue
        if c2["verdict"] == c["verdict"]:
            same += 1
        else:
            moved.append((c, c2))
        L.append(f"| {c['section']} | {c['claim']} | **{c['verdict']}** | {c['ours']} | **{c2['verdict']}** | "
                 f"{c2['ours']} |")
    counts = tally(cards2)
    good = [sum(cell_reproduces(r) for r in rs if r["ours"]) for rs in (rows, rows2)]
    L += ["", "Second set: " + ", ".join(f"{v} {n}" for v, n in counts.items()) +
          f"; the same verdict for {same} of {len(cards)} claims; Table 1 cells reproducing: {good[1]} "
          f"(first set {good[0]}).", ""]
    if moved:
        L += ["Verdicts that differ (above, then the second set):", ""]
        L += [f"- {c['section']}, {c['claim']}: {c['verdict']}, then {c2['verdict']}" for c, c2 in moved]
        L.append("")
    L += ["Table 1 on the second set:", "", t1.markdown(rows2), ""]
    return L


def render(records, scale, figures: Path | None, out: Path, note: str | None, roots=(),
           command: str = "python tools/results.py", second=None, draws: int = 0) -> str:
    """The page (markdown) of the scorecard of ``records``; with ``figures``, the figures in that folder are linked.

    With ``draws`` > 0 every fitted figure gets its bootstrap interval (``experiments.intervals``,
    ``experiments.claim_intervals``).
    """
    recs = an.ok(records)
    paper_rows = t1.read_paper()
    cards, rows = scorecard(recs, 1.0, paper_rows)
    annotate(cards, records, 1.0)
    scaled = scorecard(recs, scale, paper_rows) if scale != 1.0 else None
    if scaled:
        annotate(scaled[0], records, scale)
    s_meas, s_txt = measure_scale(recs, paper_rows)
    L = ["# Results: the paper's section 4, scored", "",
         f"Generated on {time.strftime('%Y-%m-%d')} from {len(records)} sweep records "
         f"({len(records) - len(recs)} of them runs that raised) by `{command}`. "
         "Do not edit by hand: rerun the command.", ""]
    if note:
        L += [note, ""]
    L += ["## Tallies", "", "Per cell: runs, finished runs (the rest raised), mean final metric (tower height, chain "
          "depth, cantilever or bridge reach, sphere radii), mean final peak stress, and how the robots stopped "
          "(percent recruited / reversal / other: stuck, budget, crossed).", "",
          "| structure | F | B | J | gap | robots | runs | finished | mean metric | mean peak stress | stops % |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, rs in an.cells(records).items():
        fin = an.ok(rs)
        mm = f"{np.mean([r['value'] for r in fin]):.1f}" if fin else "-"
        ms = f"{np.mean([r['peak_stress'] for r in fin]):.0f}" if fin else "-"
        sc, robots, F, B, J, gap = key
        L.append(f"| {sc} | {F:g} | {B:g} | {J} | {'-' if gap is None else f'{gap:g}'} | {robots} | {len(rs)} | "
                 f"{len(fin)} | {mm} | {ms} | {stops(fin)} |")
    L += [""] + (["Runs that raised:", ""] + errors_note(records) + [""] if errors_note(records) else [])
    prov = provenance(list(roots))
    if prov:
        L += ["The sweeps behind it (rerun a command to resume or extend it; finished runs are skipped):",
              ""] + prov + [""]
    L += ["## Scorecard (at the paper's F)", "", RULES, "",
          "| structure | claim | paper | ours | runs | verdict |" + (f" at F x {scale:g} |" if scaled else ""),
          "|---|---|---|---|---|---|" + ("---|" if scaled else "")]
    for c in cards:
        why = f" ({c['why']})" if c["why"] else ""
        extra = ""
        if scaled:
            sc_ = next((x for x in scaled[0] if (x["section"], x["claim"]) == (c["section"], c["claim"])), None)
            extra = f" {sc_['verdict']}: {sc_['ours']} |" if sc_ and sc_["verdict"] != "not run" else " not run |"
        L.append(f"| {c['section']} | {c['claim']} | {c['paper']} | {c['ours']} | {c['runs']} | "
                 f"**{c['verdict']}**{why} |{extra}")
    counts = tally(cards)
    L += ["", "Verdicts: " + ", ".join(f"{v} {n}" for v, n in counts.items()), ""]
    L += ["## Table 1 (bridges), ours beside the paper's", "",
          "Ours: Weibull (loc 0) fit to the robots needed, runs that did not cross right-censored at the run's robot "
          "cap (`cap`; the paper's is 200); SR = crossed with fewer than 100 robots. '-': nothing crossed, no fit.",
          "", t1.markdown(rows), ""]
    if scaled:
        L += [f"At F x {scale:g}:", "", t1.markdown(scaled[1]), ""]
    if draws:
        from .claim_intervals import claim_intervals
        from .intervals import by_structure, law_intervals, markdown

        verdicts = {(c["section"], c["claim"]): c["verdict"] for c in cards}
        L += markdown(by_structure(law_intervals(recs, draws) + claim_intervals(recs, draws)), draws, verdicts)
    if second:
        L += second_set(cards, rows, second, paper_rows, records)
    L += ["## The scale of F", "",
          "Reference (one, for every scenario): Table 1, F=10, B=3, J=5, gap 25, the paper's Weibull median of 17.8 "
          "robots; the scale is our F at which our median is 17.8, divided by 10 (log-log interpolation between "
          "the F we ran).", "",
          f"Measured: {'%.2f' % s_meas if s_meas else 'not determined'} ({s_txt}).", ""]
    if figures is not None:
        from .figures import RECORD_FIGURES
        pngs = sorted(p for p in figures.glob("*.png") if RECORD_FIGURES.fullmatch(p.stem))
        if pngs:
            L += ["## Figures", ""]
            for p in pngs:
                try:
                    rel = p.resolve().relative_to(out.resolve().parent)
                except ValueError:
                    rel = p
                L.append(f"![{p.stem}]({rel.as_posix()})")
            L.append("")
    return "\n".join(L)


def draw(records: list[dict], folder: Path) -> list[Path]:
    """Every figure the records allow, into ``folder`` (created): ``figures.make_figures``'s and the shape against k."""
    from . import figures, shapes

    folder.mkdir(exist_ok=True)
    written = figures.make_figures(records, folder)
    tab = shapes.table(an.ok(records), shapes.DRAWS, shapes.SEED)
    if tab:
        shapes.figure(tab, folder / "shape_vs_k.png")
        written.append(folder / "shape_vs_k.png")
    return written


def main(argv=None) -> int:
    """The results command; its exit status."""
    ap = Parser(prog="tools/results.py", description="Regenerate docs/results.md from sweep records.")
    ap.add_argument("--records", nargs="+", required=True, metavar="DIR",
                    help="sweep folders or packed records (.jsonl.gz)")
    ap.add_argument("--out", default="docs/results.md", help="the Markdown file to write (default docs/results.md)")
    ap.add_argument("--figures", default="docs/figures", help="folder of the figures to link (default docs/figures)")
    ap.add_argument("--draw", action="store_true",
                    help="first draw the records' figures into --figures (growth, final values, profiles, the "
                         "shape against the number of structures summed), so one command makes the page and them")
    ap.add_argument("--scale", type=pos_float, default=1.0, help="also score at F = S x the paper's F")
    ap.add_argument("--intervals", type=int, default=0, metavar="N",
                    help="also give each claim's fitted figures a 95%% bootstrap interval over N resamples "
                         "of the structures")
    ap.add_argument("--second", nargs="+", metavar="DIR",
                    help="records of the same cells on other seeds: the scorecard again, beside the first")
    ap.add_argument("--profile-align", choices=an.PROFILE_ALIGNS, default=claims.PROFILE_ALIGN,
                    help="how the shape claims sum structures: at common heights from the highest top "
                         "(the paper's words; default) or each from its own top")
    ap.add_argument("--note", help="a paragraph to include (e.g. the code version the runs used)")
    ap.add_argument("--note-file", metavar="PATH", help="include this Markdown file's text (after --note)")
    args = ap.parse_args(argv)
    if not 0 <= args.intervals <= 100_000:
        die(f"--intervals must be a count of resamples in 0..100000, got {args.intervals}")
    set_profile_align(args.profile_align)
    from ..core.atomic import atomic_write
    from .archive import load_checked
    from .archive import reading as archive_reading

    out = Path(args.out)
    try:
        check_new_file(args.out, "--out")
    except ValueError as e:
        die(str(e))
    if args.draw and not args.figures:
        die("--draw needs a --figures folder to draw into")
    if args.draw and (Path(args.figures).exists() and not Path(args.figures).is_dir()
                      or not Path(args.figures).resolve().parent.is_dir()):
        die(f"--figures {args.figures}: not a folder, or its parent folder does not exist")
    try:
        records = load_checked(args.records, one_reading=True)
        second = load_checked(args.second, one_reading=True) if args.second else None
        check_records(records)
        check_records(second or [], "--second")
        if second and {archive_reading(r) for r in second} != {archive_reading(r) for r in records}:
            raise ValueError("--second holds another reading of the paper than --records")
    except ValueError as e:
        die(str(e))
    if not records:
        die(f"no records under {', '.join(args.records)}")
    note = [args.note] if args.note else []
    if args.note_file:
        try:
            note.append(Path(args.note_file).read_text().strip())
        except (OSError, UnicodeDecodeError) as e:
            die(f"--note-file {args.note_file}: cannot read it: {getattr(e, 'strerror', None) or e}")
    command = "python tools/results.py " + " ".join(
        a if " " not in a else repr(a) for a in (sys.argv[1:] if argv is None else argv))
    fig = Path(args.figures) if args.figures else None
    if args.draw:
        draw(records, fig)
    atomic_write(out, render(records, args.scale, fig if fig and fig.is_dir() else None, out,
                             "\n\n".join(note) or None, args.records, command, second, args.intervals) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
