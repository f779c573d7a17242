"""Sweep records on disk: one JSON file per finished run, ``records/<run_id>.json``.

Each record is written once, atomically (``core.atomic``: linked into place,
so two sweeps racing on one folder cannot rewrite it), by the sweep's
driver. A file that does not hold a whole record of its own run id (a
truncated write, a stray file) is not done: ``RecordStore.scan`` reports it,
a rerun runs it again and replaces it. Imports neither PyBullet nor numpy.
"""
from __future__ import annotations

import json
import logging
import stat
from pathlib import Path

from ..core.atomic import atomic_write

log = logging.getLogger(__name__)


class SweepFolderError(ValueError):
    """A sweep folder that cannot be used as it is (a damaged or foreign layout)."""


class RecordStore:
    """One JSON file per finished run under ``root/records``; a written record is never replaced.

    Raises SweepFolderError when ``root/records`` is not a folder (or cannot be made).
    """

    def __init__(self, root: str | Path):
        self.dir = Path(root) / "records"
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepFolderError(f"{self.dir} exists and is not a folder: this is not a sweep folder")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise SweepFolderError(f"cannot create {self.dir}: {e.strerror or e}") from None

    def path(self, rid: str) -> Path:
        """Where the record of run ``rid`` is (or goes)."""
        return self.dir / f"{rid}.json"

    def scan(self) -> tuple[dict[str, dict], list[str]]:
        """(records by run id, run ids whose file does not hold a whole record).

        A record file that does not parse, or holds something other than a
        record of its own run id (a truncated write, a stray file), is not
        done. Raises SweepFolderError for an entry that is not a file.
        """
        good, bad = {}, []
        for p in sorted(self.dir.glob("*.json")):
            try:
                mode = p.lstat().st_mode
            except FileNotFoundError:
                continue
            if not stat.S_ISREG(mode):
                raise SweepFolderError(f"{p} is not a file: move it out of {self.dir}")
            rec = _try_read(p)
            if isinstance(rec, dict) and rec.get("run_id") == p.stem:
                good[p.stem] = rec
            else:
                bad.append(p.stem)
        return good, bad

    def done(self) -> set[str]:
        """Run ids with a whole record."""
        return set(self.scan()[0])

    def failed(self) -> set[str]:
        """Run ids whose record holds an error."""
        return {rid for rid, r in self.scan()[0].items() if r.get("error")}

    def write(self, rec: dict, replace_error: bool = False, replace: bool = False) -> bool:
        """Write ``rec`` atomically (``core.atomic``: linked into place); False if one was already there.

        ``os.link`` fails when the target exists, so even two sweeps racing on
        one folder cannot rewrite a finished record. With ``replace_error`` a
        stored record whose ``error`` is set may be replaced (a retry); with
        ``replace`` a stored file that is no whole record (a corrupt one).
        """
        final = self.path(rec["run_id"])
        overwrite = False
        if final.exists():
            old = _try_read(final)
            whole = isinstance(old, dict) and old.get("run_id") == final.stem
            overwrite = (replace and not whole) or (replace_error and whole and bool(old.get("error")))
        return atomic_write(final, json.dumps(rec, separators=(",", ":")) + "\n", replace=overwrite)

    def collect(self) -> list[dict]:
        """Every record in this store (``collect``)."""
        return collect(self.dir.parent)


def _read(p: Path) -> dict:
    with open(p) as f:
        return json.load(f)


def _try_read(p: Path):
    """The parsed JSON of ``p``, or None when it cannot be read or parsed."""
    try:
        return _read(p)
    except (OSError, ValueError, RecursionError):
        return None


def collect(*roots: str | Path) -> list[dict]:
    """Every record under the given sweep folders (their ``records/*.json``, or below them), by run id.

    A folder may hold several sweeps (``runs/sweeps/*/records``); the same run
    id found twice is read once. A file that is no whole record is skipped
    with a warning (a rerun of its sweep runs it again).
    """
    recs = {}
    for root in roots:
        root = Path(root)
        files = sorted(root.glob("records/*.json")) or sorted(root.glob("**/records/*.json"))
        for p in files:
            recs.setdefault(p.stem, p)
    out = []
    for rid, p in sorted(recs.items()):
        rec = _try_read(p)
        if isinstance(rec, dict) and rec.get("run_id") == rid:
            out.append(rec)
        else:
            log.warning("skipping %s: not a whole record (rerun its sweep to run it again)", p)
    return out
