"""The paper's matrix at 100 seeds a cell (``docs/matrix100.md``): run it part by part, see where it stands, pack it.

    python tools/matrix100.py status --records runs/m100            # each part: runs, recorded, raised
    python tools/matrix100.py run --out runs/m100 [--code FROZEN_CHECKOUT] [--workers 2] [--low-priority]
    python tools/matrix100.py pack --records runs/m100 --into docs/records   # m100-<structure>-{F,BJ}.jsonl.gz

``run`` runs each part (a preset of ``tools/sweep.py``) in turn with the
matrix's settings (``PARTS``, ``SEEDS``, ``ROBOTS``, ``MODEL``), from the
checkout ``--code`` (default: this one), into one sweep folder; a stopped
run resumes, as every sweep does, from the records in that folder. With
``--low-priority`` each part runs in a session of its own at nice 19 and,
where Linux groups processes by session (``sched_autogroup``), with that
group lowered too; nice alone does not yield the cores there.

``pack`` writes the folder's records into one file per structure and
family: the F cells (B = 3, J = 5) and the B and J cells, Table 1's F rows
and its B and J rows. A file is rewritten only from the folder's records,
sorted, so packing again what was packed before gives the same bytes.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from ..cli import Parser, check_new_dir, die, pos_int
from . import archive, grid
from .records import RecordStore

#: The parts, in the order ``run`` takes them (the B and J families share their B = 3, J = 5 cells with F's).
PARTS = ("tower-F", "chain-F", "cantilever-F", "table1-F", "tower-B", "tower-J", "chain-B", "cantilever-B",
         "cantilever-J", "chain-J", "table1-BJ")
SEEDS = 100
ROBOTS = 100
#: The checkout this package runs from (its ``tools/sweep.py`` runs the parts unless ``--code`` names another).
CHECKOUT = Path(__file__).resolve().parents[2]
#: The readings the matrix ran under (the defaults from 0.3, named so that the records say them).
MODEL = {"moment_unit": "diameter", "reversal": "undo"}


def part_ids(part: str) -> list[str]:
    """The run ids of one part (a preset at the matrix's seeds, robots and model)."""
    return [s.run_id for s in grid.preset(part, seeds=SEEDS, robots=ROBOTS, model=dict(MODEL))]


def status(folder: str | Path) -> list[dict]:
    """Each part's own runs, how many are recorded and how many of those raised.

    A part's own runs are those no earlier part has: the shared B = 3, J = 5 cells count once.
    """
    good, _ = RecordStore(folder).scan()   # once: done() and failed() would each read every record
    done = set(good)
    failed = {rid for rid, r in good.items() if r.get("error")}
    rows, seen = [], set()
    for part in PARTS:
        ids = [i for i in part_ids(part) if i not in seen]
        seen.update(ids)
        rows.append({"part": part, "runs": len(ids), "recorded": sum(i in done for i in ids),
                     "raised": sum(i in failed for i in ids)})
    return rows


def pack_name(rec: dict) -> str:
    """The packed file a record belongs in: ``m100-<tower|chain|cantilever|table1>-<F|BJ>``."""
    family = "F" if (rec["B"], rec["J"]) == (3.0, 5) else "BJ"
    structure = "table1" if rec["scenario"] == "bridge" else rec["scenario"]
    return f"m100-{structure}-{family}"


def pack(folder: str | Path, into: str | Path) -> dict[str, int]:
    """Pack ``folder``'s records into ``into/<pack_name>.jsonl.gz``; {file name: records}."""
    by: dict[str, list[dict]] = {}
    for r in RecordStore(folder).collect():
        by.setdefault(pack_name(r), []).append(r)
    return {name: archive.pack(recs, Path(into) / f"{name}{archive.SUFFIX}") for name, recs in sorted(by.items())}


def sweep_command(part: str, out: str, code: Path, workers: int) -> list[str]:
    """The sweep command line of one part."""
    model = [a for k, v in MODEL.items() for a in ("--model", f"{k}={v}")]
    return [sys.executable, str(code / "tools" / "sweep.py"), "--preset", part, "--seeds", str(SEEDS),
            "--robots", str(ROBOTS), "--workers", str(workers), "--quiet", *model, "--out", out]


def _lower_priority() -> None:
    """In the child: a session (and so, under sched_autogroup, a scheduling group) of its own, lowered to 19."""
    os.setsid()
    os.nice(19)
    try:
        Path("/proc/self/autogroup").write_text("19")
    except OSError:
        pass   # no autogroups here (another OS, or the feature off): nice is enough


def run(out: str, code: Path, workers: int, parts=PARTS, low_priority: bool = False) -> int:
    """Run ``parts`` in turn; the first failing part's exit status, else 0. Ctrl-C stops the part under way."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(code), os.environ.get("PYTHONPATH", "")]))
    for part in parts:
        print(f"== {part}", flush=True)
        p = subprocess.Popen(sweep_command(part, out, code, workers), cwd=code, env=env,
                             preexec_fn=_lower_priority if low_priority else None)
        try:
            rc = p.wait()
        except KeyboardInterrupt:
            if low_priority:   # its own session: Ctrl-C did not reach it
                os.killpg(p.pid, signal.SIGINT)
            p.wait()
            return 130
        if rc:
            print(f"{part}: the sweep exited {rc}", file=sys.stderr)
            return rc
        done, ids = RecordStore(out).done(), part_ids(part)
        print(f"{part}: {sum(i in done for i in ids)} of {len(ids)} runs recorded", flush=True)
    return 0


def markdown(rows: list[dict]) -> str:
    """``status`` as a table."""
    lines = ["| part | runs | recorded | raised |", "|---|---|---|---|"]
    lines += [f"| {r['part']} | {r['runs']:,} | {r['recorded']:,} | {r['raised']} |" for r in rows]
    total = {k: sum(r[k] for r in rows) for k in ("runs", "recorded", "raised")}
    lines.append(f"| all | {total['runs']:,} | {total['recorded']:,} | {total['raised']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """The matrix command; its exit status."""
    ap = Parser(prog="tools/matrix100.py", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    st = sub.add_parser("status", help="each part's runs, recorded and raised")
    st.add_argument("--records", required=True, metavar="FOLDER", help="the matrix's sweep folder")
    ru = sub.add_parser("run", help="run the parts in turn (resumes from the folder's records)")
    ru.add_argument("--out", required=True, metavar="FOLDER", help="the sweep folder (made if missing)")
    ru.add_argument("--code", default=str(CHECKOUT), metavar="CHECKOUT", help="the checkout whose tools/sweep.py "
                    "runs (default: this package's; the matrix in docs/ ran on a frozen checkout of d72e499)")
    ru.add_argument("--workers", type=pos_int, default=2, help="sweep workers (default 2)")
    ru.add_argument("--parts", default=",".join(PARTS), help="comma-separated parts, in order (default: all)")
    ru.add_argument("--low-priority", action="store_true", help="each part at nice 19 in a group of its own")
    ru.add_argument("--dry-run", action="store_true", help="print the sweep commands and stop")
    pk = sub.add_parser("pack", help="pack the records by structure and family into FOLDER/m100-*.jsonl.gz")
    pk.add_argument("--records", required=True, metavar="FOLDER", help="the matrix's sweep folder")
    pk.add_argument("--into", required=True, metavar="FOLDER", help="where the packed files go (must exist)")
    a = ap.parse_args(argv)
    if a.cmd in ("status", "pack"):
        if not (Path(a.records) / "records").is_dir():
            die(f"--records {a.records}: not a sweep folder (no records/ in it)")
        if a.cmd == "pack" and not Path(a.into).is_dir():
            die(f"--into {a.into}: not a folder")
        try:   # a folder with a stray entry (SweepFolderError, a ValueError), a full disk
            if a.cmd == "status":
                print(markdown(status(a.records)))
            else:
                for name, n in pack(a.records, a.into).items():
                    print(f"{Path(a.into) / name}{archive.SUFFIX}: {n} records")
        except (OSError, ValueError) as e:
            die(f"--records {a.records}: {e}")
        return 0
    parts = [p for p in a.parts.split(",") if p]
    unknown = [p for p in parts if p not in PARTS]
    if unknown or not parts:
        die(f"--parts: unknown part(s) {', '.join(unknown) or '(none given)'}; choose from {', '.join(PARTS)}")
    code = Path(a.code).resolve()
    try:
        out = check_new_dir(a.out).resolve()   # the sweeps run from the checkout: a relative --out is the caller's
    except ValueError as e:
        die(str(e))
    if not (code / "tools" / "sweep.py").is_file():
        die(f"--code {a.code}: no tools/sweep.py there (not a checkout of rb_bullet)")
    if a.dry_run:
        for p in parts:
            print(" ".join(sweep_command(p, str(out), code, a.workers)))
        return 0
    return run(str(out), code, a.workers, parts, a.low_priority)


if __name__ == "__main__":
    raise SystemExit(main())
