"""Several robots active at once, engine-free: the options, swept paths, conflicts and loads.

The paper adds one robot at a time and names several active robots as its
first future work (section 5); it says nothing on how they share the
structure. The choices made here are named options (``CrowdParams``):

* a robot plans its flip against the joined structure alone (as with one
  robot), then checks the path that flip sweeps against the other active
  robots: their current bodies and, for those flipping, the whole path of
  their flip. A path that comes within ``clearance`` of them is blocked.
* a blocked flip waits ``wait_steps`` sim steps and is planned again; after
  ``wait_limit`` waits in a row it is replaced by the best unblocked
  candidate flip (to a pose not visited), or, with none, the robot stops
  where it is (``blocked``), which breaks every deadlock.
* at each truss solve, an active robot's weight (3 sphere weights) enters
  the FEM at its bonded contacts (``load = "contacts"``, shared equally
  among them; a share on the ground goes straight to it), or not at all
  (``load = "none"``).

Lengths in sphere radii, forces in sphere weights. Holds no engine and no
loop: the loop is ``sim.crowd``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import robot
from .checks import choice, integer, number
from .kinematics import Pose, flip_centers

#: Most robots active at once.
MAX_ACTIVE = 64
#: Where an active robot's weight goes at a truss solve, the default first.
ACTIVE_LOADS = ("contacts", "none")
DIAM = 2.0 * robot.SPHERE_RADIUS


def check_active(value, error: type[ValueError] = ValueError) -> int | None:
    """``active``: None (the paper's one-at-a-time loop, outputs as before) or an integer 1..MAX_ACTIVE."""
    if value is None:
        return None
    return integer(value, "active", lo=1, hi=MAX_ACTIVE, error=error)


@dataclass(frozen=True)
class CrowdParams:
    """How active robots share the structure (see the module's docstring).

    Attributes:
        wait_steps: sim steps a blocked robot holds before planning again.
        wait_limit: waits in a row before the flip is replaced (or the robot stops ``blocked``).
        clearance: least gap, in sphere radii, a planned path keeps from another active robot.
        sample_angle: the swept path's sampling step, radians of joint-space travel.
        load: ``contacts`` or ``none``: active robots' weight in the truss solve.
    """

    wait_steps: int = 8
    wait_limit: int = 6
    clearance: float = 0.1
    sample_angle: float = 0.1
    load: str = ACTIVE_LOADS[0]

    def __post_init__(self):
        integer(self.wait_steps, "wait_steps", lo=1)
        integer(self.wait_limit, "wait_limit", lo=0)
        number(self.clearance, "clearance", lo=0.0)
        number(self.sample_angle, "sample_angle", lo=0.0, lo_open=True)
        choice(self.load, ACTIVE_LOADS, "active_load")


def swept(pose: Pose, flip, sample_angle: float = 0.1) -> np.ndarray:
    """Sphere centers (ns, 3, 3) along ``flip`` from ``pose``, start and end included (sphere radii)."""
    ns = max(2, int(np.ceil(flip.angle / sample_angle)) + 1)
    s = np.linspace(0.0, float(flip.angle), ns)
    _, spheres = flip_centers(pose, flip.pivot, np.asarray(flip.dq, dtype=float)[None, :], s)
    return spheres[0]


def blocked(path: np.ndarray, others: np.ndarray, clearance: float) -> bool:
    """Whether a swept ``path`` (ns, 3, 3) comes too close to ``others`` (m, 3) sphere centers.

    Blocked: at some sample after the start, a sphere's gap to the nearest of
    ``others`` is below ``clearance`` and smaller than it was at the start (a
    robot already resting beside another may move away from it or along it,
    never into it).
    """
    others = np.asarray(others, dtype=float).reshape(-1, 3)
    pts = path.reshape(-1, 3)
    mid = 0.5 * (pts.max(0) + pts.min(0))
    reach = float(np.linalg.norm(pts - mid, axis=1).max()) + DIAM + clearance
    others = others[((others - mid) ** 2).sum(1) <= reach * reach]   # only those the path can come near
    if not len(others):
        return False
    d = np.linalg.norm(path[:, :, None, :] - others[None, None, :, :], axis=-1).min(-1) - DIAM   # (ns, 3)
    closer = (d[1:] < clearance) & (d[1:] < d[:1] - 1e-9)
    return bool(closer.any())


def contact_loads(n_robots: int, active_bonds, weight: float = float(robot.N_SPHERES)) -> np.ndarray:
    """Loads (n_robots, 3, 3) on the joined robots' spheres from the active robots resting on them.

    Args:
        n_robots: robots in the structure.
        active_bonds: per active robot, its bonded partners: ``"env"`` or
            ``(robot id, sphere)``; each gets an equal share of the robot's weight.
        weight: an active robot's weight, in sphere weights.

    Returns:
        Per [robot, sphere], the force (3,) along -z, in sphere weights.
    """
    loads = np.zeros((n_robots, robot.N_SPHERES, 3))
    for partners in active_bonds:
        partners = list(partners)
        if not partners:
            continue
        share = weight / len(partners)
        for p in partners:
            if p != "env" and 0 <= p[0] < n_robots:
                loads[p[0], p[1], 2] -= share
    return loads
