"""The installed console script ``rb-bullet``: the scenario command, quiet while it imports.

A console script imports its module before calling it, so the entry point is
this small module: Ctrl-C during the scenario command's imports is one line
(``startup.quiet_start_up``), as with ``python -m rb_bullet.scenario``.
"""
from __future__ import annotations

from .startup import one_blas_thread, quiet_start_up


def scenario() -> int:
    """``rb-bullet``: ``python -m rb_bullet.scenario`` with the same arguments and exit statuses."""
    quiet_start_up()
    one_blas_thread()
    from .scenario import main

    return main()
