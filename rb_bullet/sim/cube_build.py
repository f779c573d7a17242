"""The lattice module's build, as ``sim.build.run`` calls a robot's: planned engine-free, replayable in Bullet.

A module's steps are moves on its lattice, so the whole build is planned in
the core (``core.lattice_build``: Algorithms 1 and 2 over cells, the truss of
corner nodes); Bullet is needed only to carry the pivots out, which
``sim.cube_replay.replay`` does afterwards, every pivot a driven hinge at its
edge (the scenario command does it for ``--video`` and ``--snapshot``). The
hooks are those of FireAnt3D's loop; those that need its world (``on_flip``,
``on_end``, ``on_fall``) have nothing to see here and are refused, as are
FireAnt3D's gait, executor and truss parameters.
"""
from __future__ import annotations

from ..core import lattice_build, lattice_pair
from ..core.config import Scenario, ScenarioError


def build(sc: Scenario, gait=None, exe=None, fem=None, on_robot=None, on_flip=None, on_end=None, progress=None,
          visual: bool = False, on_fall=None, fall_params=None) -> lattice_build.LatticeResult:
    """Build ``sc`` with cube modules; ``on_robot(result, None)`` and ``progress(done, total)`` after each join.

    Raises:
        ScenarioError: a FireAnt3D-only argument, or what the lattice loop does not take.
    """
    given = [name for name, v in (("gait", gait), ("exe", exe), ("fem", fem), ("on_flip", on_flip),
                                  ("on_end", on_end), ("on_fall", on_fall), ("fall_params", fall_params))
             if v is not None]
    if given:
        raise ScenarioError(f"the cube robot takes no {', '.join(given)} (FireAnt3D's); its readings are "
                            "core.lattice_build.LatticeParams")

    def on_join(res, row):
        if on_robot is not None:
            on_robot(res, None)
        if progress is not None:
            progress(len(res.rows), sc.robots)

    return lattice_pair.run(sc, on_join=on_join)   # lattice_build.run's, or a bridge's two lattices
