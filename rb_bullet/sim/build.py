"""The ReactiveBuild loop in Bullet, as one call: ``run`` a scenario to its end.

Each robot is spawned outside the structure (``core.layout``), climbs the
frozen structure under joint control until it stops (Algorithm 1,
``sim.climber``), is frozen in Bullet, and joins (``core.join``: its bonds,
the truss, recruitment by Algorithm 2, its metrics row; with a bond
strength, the bonds that break and the parts that fall, ``sim.fall``); the
caller's hooks record it (media, progress, interruption). One robot at a
time is the paper's protocol; ``Scenario.active`` = K climbs K at once. Both
are the one loop of ``sim.loop``. The scenario's robot kind (``core.robots``)
names the build: FireAnt3D's is that loop; the lattice module's is
``sim.cube_build``. What the loop records is the output
contract of ``docs/outputs.md``: a metrics row per robot, the final structure, and a
summary.
"""
from __future__ import annotations

from ..core import truss
from ..core.config import GaitParams, Scenario
from ..core.join import BuildResult
from ..core.registry import ROBOTS
from .climber import ExecParams
from .fall import FallParams


def run(sc: Scenario, gait: GaitParams | None = None, exe: ExecParams | None = None,
        fem: truss.TrussParams | None = None, on_robot=None, on_flip=None, on_end=None,
        progress=None, visual: bool = False, on_fall=None, fall_params: FallParams | None = None) -> BuildResult:
    """Run a scenario to its end.

    Args:
        sc: the scenario.
        gait, exe, fem: model parameters (defaults: the adopted ones, read as ``sc.model`` says;
            a ``gait`` or ``fem`` given here is used as it is, and ``sc.model``'s readings of
            policy, measure, reversal and moments do not apply to it).
        on_robot: called as ``on_robot(result, world)`` after each join.
        on_flip: called as ``on_flip(climber, result, world)`` after each flip.
        on_end: called as ``on_end(result, world)`` once the last robot has joined,
            while the world is still open (for a final still).
        progress: called as ``progress(done, total)`` after each robot.
        visual: give frozen robots visual bodies (needed to render; slower).
        on_fall: with a bond strength, called as ``on_fall(result, world, None)`` before a
            loose part falls (the world as it was when its bonds broke) and as
            ``on_fall(result, world, bodies)`` during the fall (``FallParams.frame_every``).
        fall_params: how falls are simulated (``sim.fall``).

    Returns:
        The run's ``BuildResult`` (``end`` says why it ended); for another robot than FireAnt3D,
        what its kind's build returns (``core.robots``; the cube's: ``core.lattice_build.LatticeResult``).
    """
    build = ROBOTS.get(sc.robot).builder()   # FireAnt3D's: sim.loop.run (core.robots)
    return build(sc, gait, exe, fem, on_robot=on_robot, on_flip=on_flip, on_end=on_end, progress=progress,
                 visual=visual, on_fall=on_fall, fall_params=fall_params)
