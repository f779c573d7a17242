"""The installed console script ``rb-bullet``: one command with subcommands, quiet while it imports.

    rb-bullet run tower --robots 40        # python -m rb_bullet.scenario tower --robots 40
    rb-bullet tower --robots 40            # the same (no subcommand: a run)
    rb-bullet sweep --preset tower-F ...   # python -m rb_bullet.sweeps ... (tools/sweep.py)
    rb-bullet view runs/tower-s0           # python -m rb_bullet.view ...
    rb-bullet gait --world wall            # python -m rb_bullet.gait ...
    rb-bullet results --records DIR ...    # the scorecard (tools/results.py)
    rb-bullet bench fem                    # the benchmarks (tools/bench.py)

A console script imports its module before calling it, so the entry point is
this small module: Ctrl-C during a command's imports is one line
(``startup.quiet_start_up``), as with ``python -m``. ``python -m rb_bullet``
is the same command.
"""
from __future__ import annotations

import sys

from .startup import one_blas_thread, quiet_start_up

#: Subcommand -> (module whose ``main(argv)`` it is, what it does).
COMMANDS = {
    "run": ("rb_bullet.scenario", "run a scenario: a structure built robot by robot (the default)"),
    "sweep": ("rb_bullet.sweeps", "run a resumable grid of scenarios, or a preset of the paper's matrix"),
    "view": ("rb_bullet.view", "a finished run in the browser: structure.glb and view.html"),
    "gait": ("rb_bullet.gait", "walk one robot in a test world, headless or in Bullet's window"),
    "results": ("rb_bullet.experiments.scorecard", "the scorecard against the paper (docs/results.md) from records"),
    "figures": ("rb_bullet.experiments.figures", "the growth and F, B, J figures from sweep records"),
    "fidelity": ("rb_bullet.experiments.fidelity", "the readings of the paper side by side (docs/fidelity.md)"),
    "shapes": ("rb_bullet.experiments.shapes", "the shape exponent against the structures summed (docs/shapes.md)"),
    "bench": ("rb_bullet.experiments.bench.cli", "the benchmarks: named sections that print their figures"),
}


def usage() -> str:
    """The command's own help: its subcommands."""
    lines = ["usage: rb-bullet [run] SCENARIO [options] | rb-bullet SUBCOMMAND [options]", "",
             "subcommands (each takes -h):"]
    width = max(map(len, COMMANDS))
    lines += [f"  {name:{width}s}  {what}" for name, (_, what) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv=None) -> int:
    """``rb-bullet [SUBCOMMAND] ...``: the subcommand's ``main`` with the rest of the arguments."""
    quiet_start_up()
    one_blas_thread()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] in (["-h"], ["--help"]):
        print(usage())
        return 0
    name = argv.pop(0) if argv and argv[0] in COMMANDS else "run"
    import importlib

    return importlib.import_module(COMMANDS[name][0]).main(argv)


def scenario() -> int:
    """``python -m rb_bullet.scenario`` with the same arguments and exit statuses (the entry point before 0.4)."""
    quiet_start_up()
    one_blas_thread()
    from .scenario import main as run

    return run()
