"""Sweep records kept in the repository: one gzipped JSON-lines file per sweep.

A sweep folder holds one small JSON file per run (``sweep.RecordStore``);
for the records behind ``docs/`` that is thousands of files. ``pack``
writes a folder's records (or any records) into one ``.jsonl.gz``, sorted
by run id and byte-for-byte reproducible (no timestamp in the gzip header);
``load`` reads sweep folders and such files alike, so the tools that read
records (``tools/results.py``, ``tools/figures.py``, ``tools/fidelity.py``)
take either. It runs no simulation.

    python -m rb_bullet.experiments.archive runs/tower-F docs/records/tower-F.jsonl.gz

``unpack`` does the reverse, so that a sweep whose records were packed
resumes on another machine: it writes each record into a sweep folder's
``records/`` (as ``tools/sweep.py`` writes them; a record already there is
kept), and the sweep, run again with that ``--out``, skips them.

    python -m rb_bullet.experiments.archive --unpack docs/records/tower-F.jsonl.gz runs/tower-F

Several packed files unpack into one folder in one command (``--unpack A B FOLDER``).
"""
from __future__ import annotations

import gzip
import io
import json
import math
import re
import sys
import zlib
from pathlib import Path

from ..core.atomic import atomic_write
from .sweep import RecordStore, collect

SUFFIX = ".jsonl.gz"
#: What reading or writing records may raise: a truncated gzip raises EOFError, a corrupt one zlib.error.
_FAILS = (OSError, EOFError, ValueError, KeyError, zlib.error, RecursionError)


def pack(records: list[dict], dest: str | Path) -> int:
    """Write ``records`` (deduplicated by ``run_id``, the first kept) to ``dest``; returns how many.

    Raises:
        ArchiveError: a record whose run id is not a safe file name (``check_id``), before anything is written.
    """
    by_id = {}
    for i, r in enumerate(records):
        by_id.setdefault(check_id(r.get("run_id") if isinstance(r, dict) else None, f"record {i}"), r)
    text = "".join(json.dumps(by_id[k], sort_keys=True, separators=(",", ":")) + "\n" for k in sorted(by_id))
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, compresslevel=9) as gz:
        gz.write(text.encode())
    atomic_write(dest, buf.getvalue())
    return len(by_id)


def unpack(src, folder: str | Path) -> int:
    """Write the records of the packed file ``src`` (or list of files) into the sweep folder ``folder``.

    Returns how many were new. Every line of every file is checked before anything is written.
    """
    srcs = [src] if isinstance(src, (str, Path)) else list(src)
    records = [r for s in srcs for r in read(s)]
    store = RecordStore(folder)
    return sum(store.write(r) for r in records)


#: What ``read`` accepts: a run id is a file name (``records/<run_id>.json``), so letters, digits, ``.``, ``_``
#: and ``-`` only, starting with a letter or digit, at most ``MAX_ID`` characters.
SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
MAX_ID = 128
#: At most this many bytes in one line (the records in ``docs/records`` are under 10 KB a line) ...
MAX_LINE = 1 << 20
#: ... and in a whole packed file once decompressed.
MAX_BYTES = 256 << 20


class ArchiveError(ValueError):
    """A packed file that is no list of records (the message names the file and the line)."""


def _lines(path: str | Path):
    """(line number, bytes) of each non-blank line of the gzipped ``path``, within ``MAX_LINE`` and ``MAX_BYTES``."""
    total, n, rest = 0, 0, b""
    with gzip.open(path, "rb") as f:
        while True:
            chunk = f.read(1 << 20)
            total += len(chunk)
            if total > MAX_BYTES:
                raise ArchiveError(f"{path}: more than {MAX_BYTES >> 20} MiB once decompressed: not a packed file "
                                   "of records")
            parts = (rest + chunk).split(b"\n")
            rest = parts.pop() if chunk else b""
            for part in parts:
                n += 1
                if len(part) > MAX_LINE:
                    raise ArchiveError(f"{path}: line {n} is longer than {MAX_LINE >> 20} MiB: not a record")
                if part.strip():
                    yield n, part
            if len(rest) > MAX_LINE:
                raise ArchiveError(f"{path}: line {n + 1} is longer than {MAX_LINE >> 20} MiB: not a record")
            if not chunk:
                return


def check_id(rid, where: str) -> str:
    """``rid`` when it is a run id that is a safe file name; else an ``ArchiveError`` naming ``where``."""
    if not isinstance(rid, str):
        raise ArchiveError(f"{where}: run_id must be a string, got {type(rid).__name__}")
    if len(rid) > MAX_ID or not SAFE_ID.fullmatch(rid):
        shown = rid if len(rid) <= 40 else rid[:40] + f"... ({len(rid)} characters)"
        raise ArchiveError(f"{where}: run_id {shown!r} is not a file name (letters, digits, '.', '_', '-', "
                           f"at most {MAX_ID})")
    return rid


def read(path: str | Path) -> list[dict]:
    """The records of one packed file: each line a JSON object whose ``run_id`` is a safe file name.

    Raises:
        ArchiveError: a line that is no such record (not JSON, not an object,
            nested too deep, a bad run id) or a file over ``MAX_LINE`` /
            ``MAX_BYTES``; nothing has been written then.
    """
    out = []
    for n, line in _lines(path):
        where = f"{path}: line {n}"
        try:
            rec = json.loads(line)
        except RecursionError:
            raise ArchiveError(f"{where}: nested too deep to be a record") from None
        except ValueError as e:  # JSONDecodeError and UnicodeDecodeError
            raise ArchiveError(f"{where}: not JSON ({getattr(e, 'msg', e)})") from None
        if not isinstance(rec, dict):
            raise ArchiveError(f"{where}: a record is a JSON object, got {type(rec).__name__}")
        check_id(rec.get("run_id"), where)
        out.append(rec)
    return out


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
    except _FAILS as e:  # a truncated .gz raises EOFError
        raise ValueError(f"cannot read the records: {' '.join(str(e).split()) or type(e).__name__}") from None
    readings = sorted({reading(r) for r in records})
    if one_reading and len(readings) > 1:
        raise ValueError(f"--records hold runs of {len(readings)} readings of the paper ({'; '.join(readings)}): "
                         "give one reading's records (tools/fidelity.py compares readings)")
    return records


_NUM = (int, float)
#: The fields the scorecard and the figures, shapes and fidelity commands read from a record that holds no
#: error, and their types (None: may be null).
FIELDS = {"scenario": (str,), "structure": (str,), "F": _NUM, "B": _NUM, "J": (int,), "seed": (int,),
          "robots": (int,), "value": _NUM, "peak_stress": _NUM, "growth": (dict,), "spheres": (list,)}
BRIDGE_FIELDS = {"gap": _NUM, "crossed": (bool,), "robots_to_cross": (int, type(None))}
GROWTH = ("n", "value", "peak_stress")


def _type_ok(v, types) -> bool:
    """``v`` is of ``types`` (a bool only where bool is named; a float only when finite: NaN is no measure)."""
    if isinstance(v, float) and not math.isfinite(v):
        return False
    return isinstance(v, types) and not (isinstance(v, bool) and bool not in types)


def _finite(x) -> bool:
    """A number that is a finite float (an integer too large for a float is not)."""
    try:
        return _type_ok(x, _NUM) and math.isfinite(x)
    except OverflowError:
        return False


def check_records(records: list[dict], flag: str = "--records") -> None:
    """Raise ValueError naming the first record and field the scorecard cannot read (missing, or of another type).

    Records of another version of the sweep may lack a field (``growth``) or hold another type in it.
    """
    for r in records:
        if r.get("error"):
            continue
        want = {**FIELDS, **(BRIDGE_FIELDS if r.get("scenario") == "bridge" else {})}
        for k, types in want.items():
            if k not in r:
                raise ValueError(f"{flag}: record {r['run_id']} has no {k!r} (a record of another version?)")
            if not _type_ok(r[k], types):
                what = "not a finite number" if isinstance(r[k], float) else \
                    f"not {' or '.join(t.__name__ for t in types)}"
                raise ValueError(f"{flag}: record {r['run_id']}: {k!r} is {type(r[k]).__name__} "
                                 f"{str(r[k])[:40]!r}, {what}")
        g = r["growth"]
        for k in GROWTH:
            series = g.get(k)
            if not isinstance(series, list) or not all(x is None or _type_ok(x, _NUM) for x in series):
                raise ValueError(f"{flag}: record {r['run_id']}: growth {k!r} is not a list of numbers")
        if len({len(g[k]) for k in GROWTH}) != 1:
            raise ValueError(f"{flag}: record {r['run_id']}: growth's series differ in length")
        if not all(isinstance(p, list) and len(p) == 3 and all(_finite(x) for x in p) for p in r["spheres"]):
            raise ValueError(f"{flag}: record {r['run_id']}: 'spheres' is not a list of [x, y, z] numbers")


def main(argv=None) -> int:
    """``SOURCE... DEST``: pack the records of the sweep folders (or packed files) SOURCE into DEST.

    ``--unpack PACKED... FOLDER``: write packed files' records into a sweep folder (to resume the sweep).
    """
    args = sys.argv[1:] if argv is None else argv
    if args[:1] in (["-h"], ["--help"]):
        print(f"usage: python -m rb_bullet.experiments.archive SOURCE... DEST{SUFFIX}\n"
              f"       python -m rb_bullet.experiments.archive --unpack PACKED{SUFFIX}... FOLDER\n\n"
              "Pack the records of sweep folders (or packed files) SOURCE into DEST; --unpack writes\n"
              "packed records into a sweep folder, to resume the sweep there.")
        return 0
    if args[:1] == ["--unpack"]:
        packed, folder = args[1:-1], args[-1:]
        if not packed or not folder or folder[0].endswith(SUFFIX) or not all(p.endswith(SUFFIX) for p in packed):
            print(f"usage: python -m rb_bullet.experiments.archive --unpack PACKED{SUFFIX}... FOLDER", file=sys.stderr)
            return 2
        try:
            n = unpack(packed, folder[0])
        except _FAILS as e:   # SweepFolderError is a ValueError
            print(f"error: cannot unpack the records: {' '.join(str(e).split()) or type(e).__name__}",
                  file=sys.stderr)
            return 2
        print(f"wrote {n} records into {Path(folder[0]) / 'records'}")
        return 0
    if len(args) < 2 or not args[-1].endswith(SUFFIX):
        print(f"usage: python -m rb_bullet.experiments.archive SOURCE... DEST{SUFFIX}", file=sys.stderr)
        return 2
    missing = [src for src in args[:-1] if not Path(src).exists()]
    if missing:
        print(f"error: no such sweep folder or packed file: {missing[0]}", file=sys.stderr)
        return 2
    try:
        records = load(*args[:-1])
        if not records:
            raise ValueError(f"no records under {', '.join(args[:-1])}")
        n = pack(records, args[-1])
    except _FAILS as e:
        print(f"error: cannot pack the records: {' '.join(str(e).split()) or type(e).__name__}", file=sys.stderr)
        return 2
    print(f"wrote {args[-1]}: {n} records")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
