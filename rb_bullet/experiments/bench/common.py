"""The benchmarks' registry and helpers: ``@section(name)`` registers a section; timing and memory helpers."""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

SECTIONS: dict[str, Callable[[argparse.Namespace], dict]] = {}


def section(name: str):
    """Register a benchmark section under ``name``."""
    def register(fn):
        SECTIONS[name] = fn
        return fn
    return register


def median_time(fn, repeats: int) -> tuple[float, list[float]]:
    """The median of ``repeats`` timed calls of ``fn`` (seconds), and every time."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def maxrss() -> int | None:
    """Peak resident size of this process so far, in bytes (None where unknown)."""
    try:
        import resource
    except ImportError:
        return None
    scale = 1 if sys.platform == "darwin" else 1024  # macOS reports bytes, Linux KiB
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def children_cpu() -> float | None:
    """User + system CPU seconds of this process's exited children (None where unknown)."""
    try:
        import resource
    except ImportError:
        return None
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def write_json(path: Path, data: dict) -> None:
    """Write atomically: a temp file beside ``path``, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=2)
    os.replace(tmp, path)
