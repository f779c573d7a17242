"""Sweep records kept in the repository: one gzipped JSON-lines file per sweep.

A sweep folder holds one small JSON file per run (``sweep.RecordStore``);
for the records behind ``docs/`` that is thousands of files. ``pack``
writes a folder's records (or any records) into one ``.jsonl.gz``, sorted
by run id and byte-for-byte reproducible (no timestamp in the gzip header);
``load`` reads sweep folders and such files alike, so the tools that read
records (``tools/results.py``, ``tools/figures.py``, ``tools/fidelity.py``)
take either. It runs no simulation.

    python -m rb_bullet.experiments.archive runs/sweeps/tower-F docs/records/tower-F.jsonl.gz

``unpack`` does the reverse, so that a sweep whose records were packed
resumes on another machine: it writes each record into a sweep folder's
``records/`` (as ``tools/sweep.py`` writes them; a record already there is
kept), and the sweep, run again with that ``--out``, skips them.

    python -m rb_bullet.experiments.archive --unpack docs/records/tower-F.jsonl.gz runs/sweeps/tower-F
"""
from __future__ import annotations

import gzip
import io
import json
import sys
from pathlib import Path

from ..core.atomic import atomic_write
from .sweep import RecordStore, collect

SUFFIX = ".jsonl.gz"


def pack(records: list[dict], dest: str | Path) -> int:
    """Write ``records`` (deduplicated by ``run_id``, the first kept) to ``dest``; returns how many."""
    by_id = {}
    for r in records:
        by_id.setdefault(r["run_id"], r)
    text = "".join(json.dumps(by_id[k], sort_keys=True, separators=(",", ":")) + "\n" for k in sorted(by_id))
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=9) as gz:
        gz.write(text.encode())
    atomic_write(dest, buf.getvalue())
    return len(by_id)


def unpack(src: str | Path, folder: str | Path) -> int:
    """Write the records of the packed file ``src`` into the sweep folder ``folder``; returns how many were new."""
    store = RecordStore(folder)
    return sum(store.write(r) for r in read(src))


def read(path: str | Path) -> list[dict]:
    """The records of one packed file."""
    with gzip.open(path, "rt") as f:
        return [json.loads(line) for line in f if line.strip()]


def load(*paths: str | Path) -> list[dict]:
    """Records from sweep folders and packed files, by run id (the first found kept), sorted by run id."""
    by_id: dict[str, dict] = {}
    for p in paths:
        p = Path(p)
        recs = read(p) if p.is_file() else collect(p)
        for r in recs:
            by_id.setdefault(r["run_id"], r)
    return [by_id[k] for k in sorted(by_id)]


def reading(rec: dict) -> str:
    """A record's reading of the paper as text: ``key=value`` of each choice not today's default, or ``default``.

    A record's ``model`` is relative to ``config.RECORD_BASE``; readings only a
    bridge uses do not count for other structures.
    """
    from ..core.config import BRIDGE_ONLY, DEFAULTS, RECORD_BASE

    m = {**RECORD_BASE, **(rec.get("model") or {})}
    bridge = rec.get("gap") is not None
    diff = {k: v for k, v in m.items() if v != DEFAULTS[k] and (bridge or k not in BRIDGE_ONLY)}
    return ", ".join(f"{k}={v}" for k, v in sorted(diff.items())) or "default"


def load_checked(paths, one_reading: bool = False) -> list[dict]:
    """``load`` for a command's ``--records``, every failure a ``ValueError`` with the one line to show.

    A path that is neither a folder nor a packed file, records that cannot
    be read, or (with ``one_reading``) records of several readings of the
    paper (``config.Model``), which a scorecard would pool, raise it.
    """
    for d in paths:
        if not (Path(d).is_dir() or (Path(d).is_file() and str(d).endswith(SUFFIX))):
            raise ValueError(f"--records {d}: not a folder or a packed {SUFFIX} file")
    try:
        records = load(*paths)
    except (OSError, EOFError, ValueError, KeyError) as e:  # a truncated .gz raises EOFError
        raise ValueError(f"cannot read the records: {' '.join(str(e).split()) or type(e).__name__}") from None
    readings = sorted({reading(r) for r in records})
    if one_reading and len(readings) > 1:
        raise ValueError(f"--records hold runs of {len(readings)} readings of the paper ({'; '.join(readings)}): "
                         "give one reading's records (tools/fidelity.py compares readings)")
    return records


def main(argv=None) -> int:
    """``SOURCE... DEST``: pack the records of the sweep folders (or packed files) SOURCE into DEST.

    ``--unpack PACKED FOLDER``: write a packed file's records into a sweep folder (to resume the sweep).
    """
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--unpack"]:
        if len(args) != 3 or not args[1].endswith(SUFFIX):
            print(f"usage: python -m rb_bullet.experiments.archive --unpack PACKED{SUFFIX} FOLDER", file=sys.stderr)
            return 2
        try:
            n = unpack(args[1], args[2])
        except (OSError, EOFError, ValueError, KeyError) as e:   # SweepFolderError is a ValueError
            print(f"error: cannot unpack the records: {' '.join(str(e).split()) or type(e).__name__}",
                  file=sys.stderr)
            return 2
        print(f"wrote {n} records into {Path(args[2]) / 'records'}")
        return 0
    if len(args) < 2 or not args[-1].endswith(SUFFIX):
        print(f"usage: python -m rb_bullet.experiments.archive SOURCE... DEST{SUFFIX}", file=sys.stderr)
        return 2
    try:
        n = pack(load(*args[:-1]), args[-1])
    except (OSError, EOFError, ValueError, KeyError) as e:
        print(f"error: cannot pack the records: {' '.join(str(e).split()) or type(e).__name__}", file=sys.stderr)
        return 2
    print(f"wrote {args[-1]}: {n} records")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
