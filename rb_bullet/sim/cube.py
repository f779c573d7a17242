"""The lattice module in Bullet: frozen modules as static boxes, one Pivot under joint control, a run's replay.

One pivot (``execute_pivot``): the module's URDF (``urdf/cube.urdf``) is
loaded with its ``pivot`` base on the Pivot's edge and fixed there
(``useFixedBase``: what the module pivots on, a frozen neighbour or the
ground, is static, so a base fixed to the world is fixed to it), turned so
that the hinge lies along the edge and the cube fills the start cell. The
hinge is driven under position control with a torque limit along a cosine
ramp through the Pivot's angle, then held a few steps; Bullet steps the
cube against gravity, the frozen modules and the environment. Bullet then
says where the cube is: its center and orientation against the end cell's;
and whether it touched anything: a module's collision box keeps
``cube.CLEARANCE`` inside its cell on every side (the URDF's, and the frozen
boxes'), so a pivot the lattice allows passes everything it turns on, slides
past or lands on at that gap, and any contact (Bullet's, closer than
``CubeExec.touch_gap``) is something in the way. The multibody
is then removed: ``sim.cube_replay.replay`` puts the module, snapped to its
end cell, in the next pivot's multibody or, after its last pivot, in a
frozen static box (``add_frozen_cube``).

What it does not do: choose pivots (the engine-free lattice planner,
``core.lattice``, does), replay a run (``sim.cube_replay``) or draw frames
(``media.cube_video``).

Units: lengths in sphere radii, masses in sphere masses, gravity 1 and time
in tau, as in ``sim.world``; angles in radians.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import cube
from ..core.checks import integer, number
from ..core.kinematics import matrix_to_quat, quat_to_matrix, rot_axis
from .world import World, pb

#: Center of lattice cell (0, 0, 0), in sphere radii: cells of layer k = 0 rest on a floor at z = 0.
ORIGIN = (0.0, 0.0, 0.5 * cube.EDGE)
#: Color (RGBA) of a frozen module: the module's own, darkened, so the moving one stands out.
FROZEN_COLOR = tuple(0.7 * c for c in cube.COLOR) + (1.0,)
#: Corners of a module about its center (8, 3), axis-aligned, in sphere radii (what a camera frames).
CORNERS = 0.5 * cube.EDGE * np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
#: How far from lattice-exact a Pivot's geometry may be (rounding in the planner), in sphere radii.
GEOMETRY_TOL = 1e-6


@dataclass(frozen=True)
class CubeExec:
    """How a Pivot is executed in Bullet, and what counts as done.

    Attributes:
        rad_per_step: hinge travel per sim step at cruise, radians.
        max_accel: largest hinge acceleration of the ramp, radians per step^2.
        torque_limit: the hinge motor's torque limit, in weight x sphere radius (a module
            held level off its edge needs ``MASS * EDGE / 2`` = 3.7; 1/sqrt(2) of its edge's
            diagonal away, 5.3).
        position_gain: Bullet's position-control gain (the fraction of the angle's error corrected per step).
        settle_steps: steps held at the end angle before the landing is read.
        land_tol: largest distance of the cube's center from the end cell's, in sphere radii.
        turn_tol: largest angle between the cube's orientation and the turned start orientation, radians.
        touch_gap: a contact closer than this (sphere radii) is a touch; a pivot the lattice allows keeps
            ``cube.CLEARANCE`` (0.01) from the environment and twice that from a frozen module.
    """

    rad_per_step: float = 0.05
    max_accel: float = 0.003
    torque_limit: float = 20.0
    position_gain: float = 0.8
    settle_steps: int = 4
    land_tol: float = 0.02
    turn_tol: float = 0.01
    touch_gap: float = 0.5 * cube.CLEARANCE

    def __post_init__(self):
        for name in ("rad_per_step", "max_accel", "torque_limit", "position_gain", "land_tol", "turn_tol",
                     "touch_gap"):
            number(getattr(self, name), name, lo=0.0, lo_open=True)
        integer(self.settle_steps, "settle_steps", lo=0)


@dataclass(frozen=True)
class PivotResult:
    """What one executed Pivot did.

    Attributes:
        start, end: the Pivot's cells.
        center: the cube's center after the pivot, as Bullet has it (3,), sphere radii.
        target: the end cell's center (3,), sphere radii.
        position_error: ``|center - target|``, sphere radii.
        orientation: the cube link's rotation after the pivot (3, 3), as Bullet has it.
        turn_error: angle between ``orientation`` and the start frame turned by the Pivot, radians.
        hinge: the hinge's final angle, radians.
        steps: sim steps taken (the ramp and the settling).
        closest: the smallest gap between the cube's collision box and anything, at any step, sphere
            radii (negative: penetration; ``inf``: nothing within Bullet's contact distance).
        penetration: ``max(0, -closest)``, sphere radii.
        hits: Bullet body ids the cube touched (closer than ``touch_gap``) at any step, sorted. A pivot
            whose way is blocked stalls at the torque limit: its landing error says so too.
        peak_torque: the largest hinge motor torque applied, weight x sphere radius.
        ok: landed within ``land_tol`` and ``turn_tol``, and ``hits`` is empty.
    """

    start: tuple[int, int, int]
    end: tuple[int, int, int]
    center: tuple[float, float, float]
    target: tuple[float, float, float]
    position_error: float
    orientation: tuple
    turn_error: float
    hinge: float
    steps: int
    closest: float
    penetration: float
    hits: tuple[int, ...]
    peak_torque: float
    ok: bool


def cell_center(cell, origin=ORIGIN) -> np.ndarray:
    """Center (3,) of lattice ``cell`` (i, j, k): ``origin + EDGE * cell``, in sphere radii."""
    return np.asarray(origin, dtype=float) + cube.EDGE * np.asarray(cell, dtype=float)


def corners_of(center, rot=None) -> np.ndarray:
    """A module's eight corners (8, 3), sphere radii: ``center`` (3,) and its rotation (3, 3) (None: axis-aligned)."""
    return np.asarray(center, dtype=float) + (CORNERS if rot is None else CORNERS @ np.asarray(rot).T)


def _lattice_axis(v: np.ndarray) -> bool:
    return bool(np.allclose(v, np.round(v), atol=GEOMETRY_TOL) and np.isclose(np.abs(v).sum(), 1.0,
                                                                               atol=GEOMETRY_TOL))


def pivot_frame(pivot: cube.Pivot, origin=ORIGIN) -> tuple[np.ndarray, np.ndarray]:
    """Where the URDF's base goes for ``pivot``: its position (3,) and rotation (3, 3).

    The base sits on the pivot edge at the foot of the start cell's center;
    its x is the edge axis and its y, z are the lattice axes along which the
    cube lies from the edge (the cube's center is at ``(0, EDGE/2, EDGE/2)``
    in the base frame, as the URDF has it).

    Raises:
        ValueError: the edge axis is not a lattice axis, the edge is not an
            edge of the start cell, or the turn does not carry the start
            cell's center onto the end cell's (to ``GEOMETRY_TOL``).
    """
    x = np.asarray(pivot.edge_axis, dtype=float)
    if x.shape != (3,) or not _lattice_axis(x):
        raise ValueError(f"pivot edge_axis must be a unit lattice axis (+-x, +-y or +-z), got {pivot.edge_axis}")
    x = np.round(x)
    c = cell_center(pivot.start, origin)
    p = np.asarray(pivot.edge_point, dtype=float)
    e0 = p + ((c - p) @ x) * x
    v = (c - e0) / (0.5 * cube.EDGE)  # = y + z for the base's y and z
    w = np.cross(x, v)
    y, z = 0.5 * (v - w), 0.5 * (v + w)
    if not (_lattice_axis(y) and _lattice_axis(z)):
        raise ValueError(f"pivot edge through {pivot.edge_point} along {pivot.edge_axis} is not an edge of "
                         f"start cell {pivot.start} (its center {c.round(6).tolist()})")
    if tuple(pivot.start) == tuple(pivot.end):
        raise ValueError(f"pivot starts and ends in cell {pivot.start}")
    end = cell_center(pivot.end, origin)
    lands = e0 + rot_axis(x, pivot.angle) @ (c - e0)
    if np.linalg.norm(lands - end) > GEOMETRY_TOL * cube.EDGE:
        raise ValueError(f"pivot of {pivot.angle:.6g} rad about that edge carries cell {pivot.start} to "
                         f"{lands.round(6).tolist()}, not to end cell {pivot.end}'s center {end.round(6).tolist()}")
    return e0, np.column_stack([x, np.round(y), np.round(z)])


def ramp(angle: float, exe: CubeExec) -> np.ndarray:
    """Hinge targets (rad), one a step: a cosine ramp 0 -> ``angle``, at rest at both ends, then the hold.

    It cruises at ``rad_per_step`` and never accelerates harder than
    ``max_accel`` (a cosine ramp over n steps peaks at
    ``angle * (pi / n)^2 / 2`` per step^2).
    """
    a = abs(angle)
    n = max(8, int(np.ceil(a / exe.rad_per_step)), int(np.ceil(np.pi * np.sqrt(a / (2.0 * exe.max_accel)))))
    profile = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n + 1) / n)
    return angle * np.concatenate([profile, np.ones(exe.settle_steps)])


def add_frozen_cube(world: World, center, color=FROZEN_COLOR) -> int:
    """A frozen module centered at ``center`` (3,), axis-aligned: a static box; its body id.

    Its collision box keeps ``cube.CLEARANCE`` inside the cell, as the URDF's
    does; its visual box fills the cell. Static (mass 0, maximal coordinates)
    and asleep, like ``World``'s frozen robots: it costs almost nothing per
    step, and the moving cube collides with it.
    """
    bc, half = world.bc, 0.5 * cube.EDGE
    col = bc.createCollisionShape(pb.GEOM_BOX, halfExtents=[half - cube.CLEARANCE] * 3)
    vis = bc.createVisualShape(pb.GEOM_BOX, halfExtents=[half] * 3, rgbaColor=list(color))
    body = bc.createMultiBody(0, col, vis, basePosition=[float(v) for v in center], useMaximalCoordinates=True)
    bc.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_SLEEP)
    return body


def execute_pivot(world: World, pivot: cube.Pivot, origin=ORIGIN, exe: CubeExec | None = None,
                  on_step=None) -> PivotResult:
    """Execute one Pivot in ``world`` under joint control; Bullet says where the cube landed.

    Args:
        world: the Bullet world (its environment, and the frozen modules added with ``add_frozen_cube``).
        pivot: the step; checked against the lattice first (``pivot_frame``).
        origin: center of cell (0, 0, 0), sphere radii.
        exe: execution parameters (default ``CubeExec()``).
        on_step: ``on_step(body, i, n)`` after sim step ``i`` of ``n`` (the cube multibody is ``body``),
            e.g. to draw a frame; it must not step the simulation.

    Returns:
        The ``PivotResult``. The cube's multibody has been removed from the world.

    Raises:
        ValueError: the Pivot is not a lattice pivot (``pivot_frame``).
    """
    exe = exe or CubeExec()
    e0, frame = pivot_frame(pivot, origin)
    bc = world.bc
    body = bc.loadURDF(str(cube.urdf_path()), e0.tolist(), matrix_to_quat(frame), useFixedBase=True,
                       flags=pb.URDF_USE_INERTIA_FROM_FILE)
    targets = ramp(pivot.angle, exe)
    closest, peak, hits = np.inf, 0.0, set()
    try:
        for i, target in enumerate(targets):
            bc.setJointMotorControl2(body, cube.HINGE, pb.POSITION_CONTROL, targetPosition=float(target),
                                     force=exe.torque_limit, positionGain=exe.position_gain)
            bc.stepSimulation()
            world.sim_steps += 1
            peak = max(peak, abs(bc.getJointState(body, cube.HINGE)[3]))
            for c in bc.getContactPoints(bodyA=body):
                closest = min(closest, c[8])
                if c[8] < exe.touch_gap:
                    hits.add(int(c[2]))
            if on_step is not None:
                on_step(body, i, len(targets))
        st = bc.getLinkState(body, cube.HINGE, computeForwardKinematics=True)
        hinge = bc.getJointState(body, cube.HINGE)[0]
    finally:
        bc.removeBody(body)
    center, rot = np.array(st[0]), quat_to_matrix(st[1])
    target = cell_center(pivot.end, origin)
    expected = rot_axis(frame[:, 0], pivot.angle) @ frame
    cos = np.clip(0.5 * (np.trace(rot.T @ expected) - 1.0), -1.0, 1.0)
    pos_err, turn_err = float(np.linalg.norm(center - target)), float(np.arccos(cos))
    return PivotResult(
        tuple(int(v) for v in pivot.start), tuple(int(v) for v in pivot.end), tuple(center.tolist()),
        tuple(target.tolist()), pos_err, tuple(map(tuple, rot.tolist())), turn_err, float(hinge), len(targets),
        float(closest), float(max(0.0, -closest)), tuple(sorted(hits)), float(peak),
        pos_err <= exe.land_tol and turn_err <= exe.turn_tol and not hits)

