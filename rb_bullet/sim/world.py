"""The Bullet world: one client, the static environment, the frozen robots, bonds as constraints.

Bonds are fixed constraints; the joined robots are frozen in place.

Units in Bullet are the project's own: lengths in sphere radii, one sphere has
mass 1, gravity is 1 (so a sphere weighs 1, as in the FEM), and time is in
``tau = sqrt(radius / g)``. A flip is quasi-static at the default speeds
(see ``climber.ExecParams``).

Joined robots are frozen: static (mass 0) compound bodies of sphere collision
shapes, up to ``CHUNK`` robots each, so a hundred of them cost little per
step; a separate collision-free visual body per robot carries its color.
Up to ``CELL_CHUNKS_FROM`` robots a body holds robots that joined one after
another; from there on it holds robots of one cubic cell of space, so that a
climber's bounding box meets only the bodies around it.
Because they never move, a bond to a frozen robot is a fixed constraint to
the world frame at the contact.
"""
from __future__ import annotations

import contextlib
import os
import signal

import numpy as np

from ..core import robot
from ..core.checks import number
from ..core.env import Box, Cylinder, Environment, Plane, Turned
from ..core.flips import Obstacles
from ..core.kinematics import Pose, matrix_to_quat, quat_to_matrix
from ..core.mesh import TriMesh


def _c_fflush() -> None:
    """Flush C stdio buffers (text Bullet printed must reach the silenced descriptors)."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


#: Signals held back while stdout and stderr are silenced.
_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _held_signals():
    """Hold SIGINT and SIGTERM back (recorded, not acted on) and replay them at the end.

    Only the main thread can set handlers; elsewhere nothing is held.
    """
    caught: list[int] = []
    old = {}
    try:
        for sig in _HELD:
            old[sig] = signal.signal(sig, lambda signum, frame: caught.append(signum))
    except ValueError:  # not the main thread
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(caught):  # each signal once, in the order it came
            signal.raise_signal(sig)


@contextlib.contextmanager
def _quiet_stdio():
    """Silence what Bullet's C code prints on import and connect (a build-time banner).

    SIGINT and SIGTERM are held back meanwhile and replayed once the
    descriptors are back: a Ctrl-C in between would otherwise print its one
    line into the void, or cut the restoring short and leave them silenced.
    """
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real file descriptors (embedded interpreters): print as is
        yield
        return
    with _held_signals():
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 1)
            os.dup2(null, 2)
            yield
        finally:
            _c_fflush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved + [null]:
                os.close(fd)


with _quiet_stdio():
    import pybullet as pb
    from pybullet_utils import bullet_client

ENV_COLOR = (0.72, 0.72, 0.70, 1.0)
FROZEN_COLOR = (0.55, 0.55, 0.60, 1.0)
#: Triangles of one body of a mesh environment (3 corners each for the flat-shaded visual, under Bullet's
#: 131,072 vertices a shape).
MESH_PART = 40_000
#: Shapes of one ``createCollisionShapeArray`` body that Bullet collides with; the rest it ignores
#: (PyBullet's compound limit, ``MAX_COMPOUND_COLLISION_SHAPES``; measured: a ball dropped onto the
#: 17th sphere of such a body falls through it).
MAX_SHAPES = 16
#: Frozen robots per merged collision body: every one of their spheres collides.
CHUNK = MAX_SHAPES // robot.N_SPHERES
#: Frozen robots from which collision bodies group robots by cell (``CHUNK_CELL``) instead of by join
#: order. Robots that join one after another may lie far apart (a tower's recruits spread over its
#: height), so a body of them spans much of the structure, and a climber's box meets many: with the
#: 1000 robots of a tower (seed 7) by join order a step of a climber beside it costs 145-161 us, by
#: cell 39-42 us (at 300 robots 49-52 against 22; at 100, 25-26 against 20). Grouping changes the
#: order of a climber's contacts, and so a run's trajectory (as another seed would); below this size
#: runs stay what they were, so every stored sweep record (at most 200 robots) reruns as recorded.
CELL_CHUNKS_FROM = 500
#: Edge of those cells, in sphere radii (a robot spans about 4.3).
CHUNK_CELL = 6.0
#: Default time step, in tau = sqrt(radius / g).
DT = 1.0 / 15.0


class World:
    """A Bullet client holding the environment and the frozen robots.

    Args:
        env: the static environment.
        gui: open Bullet's GUI instead of the headless DIRECT mode.
        dt: time step, in tau.
        gravity: gravity along -z, in radii / tau^2 (1 makes a sphere weigh 1).
        visual: give each frozen robot a visual body (for rendering); without, runs are faster.
    """

    def __init__(self, env: Environment, gui: bool = False, dt: float = DT, gravity: float = 1.0,
                 visual: bool = True):
        number(dt, "dt", lo=0.0, lo_open=True)
        self.env = env
        with _quiet_stdio():
            self.bc = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self.bc.setGravity(0, 0, -gravity)
        self.bc.setTimeStep(dt)
        self.bc.setPhysicsEngineParameter(numSolverIterations=30, deterministicOverlappingPairs=1, erp=0.9)
        self.dt = dt
        self.client_id = self.bc._client  # for the hot loop, which calls pybullet directly
        self.env_bodies = [self._add_primitive(prim) for prim in env.primitives]
        self.visual = visual
        self.frozen_bodies: list[int] = []   # visual bodies, one per frozen robot (visual=True)
        self.frozen_poses: list[Pose] = []
        self._frozen_c: list[np.ndarray] = []  # each frozen pose's sphere centers (3, 3), as it joined
        self._chunks: list = []              # [collision body, robot ids], up to CHUNK robots each
        self._open: dict = {}                # where the next robot goes: None, or its cell -> a chunk
        self._sphere_col = None
        self._obstacles: Obstacles | None = None
        self.sim_steps = 0

    # -- environment ------------------------------------------------------
    def _add_primitive(self, prim) -> int:
        bc = self.bc
        orn = (0, 0, 0, 1)
        yaw = 0.0
        if isinstance(prim, Turned):  # the inner shape, turned about the vertical through its center
            prim, yaw = prim.inner, prim.yaw
        if isinstance(prim, Plane):
            col = bc.createCollisionShape(pb.GEOM_PLANE)
            vis = bc.createVisualShape(pb.GEOM_BOX, halfExtents=[60, 60, 0.01], rgbaColor=ENV_COLOR,
                                       visualFramePosition=[0, 0, -0.01])
            pos = (0, 0, prim.height)
        elif isinstance(prim, Box):
            col = bc.createCollisionShape(pb.GEOM_BOX, halfExtents=list(prim.half))
            vis = bc.createVisualShape(pb.GEOM_BOX, halfExtents=list(prim.half), rgbaColor=ENV_COLOR)
            pos = prim.center
            if yaw != 0.0:
                orn = bc.getQuaternionFromEuler([0, 0, yaw])
        elif isinstance(prim, Cylinder):
            h = 2.0 * prim.half_length
            col = bc.createCollisionShape(pb.GEOM_CYLINDER, radius=prim.radius, height=h)
            vis = bc.createVisualShape(pb.GEOM_CYLINDER, radius=prim.radius, length=h, rgbaColor=ENV_COLOR)
            # Bullet's cylinder lies along its local z; turn it onto x or y
            orn = bc.getQuaternionFromEuler([np.pi / 2, 0, yaw] if prim.axis == "y" else [0, np.pi / 2, yaw])
            pos = prim.center
        elif isinstance(prim, TriMesh):
            return self._add_mesh(prim)
        else:  # pragma: no cover - Environment only holds these kinds
            raise TypeError(f"unknown primitive {prim!r}")
        return bc.createMultiBody(0, col, vis, basePosition=list(pos), baseOrientation=orn)

    def _add_mesh(self, mesh: TriMesh) -> int:
        """A static concave triangle mesh (Bullet's BVH triangle mesh shape), drawn as it is.

        Its collision margin is pybullet's default for such a shape, 0.001; a sphere 0.02 above
        a mesh face is reported 0.02 away (``getClosestPoints``), as the planner's distance says.
        """
        bc = self.bc
        first = None
        # Bullet takes at most 131,072 vertices a shape: a large mesh is several bodies of MESH_PART triangles
        for lo in range(0, mesh.n_triangles, MESH_PART):
            faces = mesh.faces[lo:lo + MESH_PART]
            used, local = np.unique(faces, return_inverse=True)
            verts = mesh.vertices[used].tolist() if len(faces) < mesh.n_triangles else mesh.vertices.tolist()
            idx = (local if len(faces) < mesh.n_triangles else faces).ravel().tolist()
            col = bc.createCollisionShape(pb.GEOM_MESH, vertices=verts, indices=idx,
                                          flags=pb.GEOM_FORCE_CONCAVE_TRIMESH)
            # drawn flat-shaded: each triangle its own three corners, with its face's normal
            flat = mesh.vertices[faces].reshape(-1, 3)
            vis = bc.createVisualShape(pb.GEOM_MESH, vertices=flat.tolist(), indices=list(range(len(flat))),
                                       normals=np.repeat(mesh.face_normals[lo:lo + MESH_PART], 3, axis=0).tolist(),
                                       rgbaColor=ENV_COLOR)
            body = bc.createMultiBody(0, col, vis)
            first = body if first is None else first
        return first

    # -- frozen robots ----------------------------------------------------
    def add_frozen(self, pose: Pose, color=FROZEN_COLOR) -> int | None:
        """Freeze a joined robot at ``pose``; returns its visual body id (None without visuals).

        Collision: the frozen spheres are merged into static bodies of up to
        ``CHUNK`` robots each (Bullet's cost per step grows with the number of
        bodies, even asleep, and a compound's own tree finds its spheres),
        rebuilt as robots join: robots that joined one after another, and
        from ``CELL_CHUNKS_FROM`` robots on robots of one cell (all chunks
        regrouped once then). Visuals (with ``visual=True``): one static,
        collision-free body per robot, so each can be recolored. Both are
        static rigid bodies (``useMaximalCoordinates``), not fixed-base
        multibodies: Bullet's cost per step of a static body is a third to
        a half of a multibody's (docs/speed.md), and the contacts a climber
        meets are the same.
        """
        self.frozen_poses.append(pose.copy())
        self._frozen_c.append(self.frozen_poses[-1].spheres())
        self._obstacles = None
        if len(self.frozen_poses) == CELL_CHUNKS_FROM:
            self._regroup()
        else:
            self._build(self._place(len(self.frozen_poses) - 1))
        if not self.visual:
            return None
        vis = self.bc.createVisualShapeArray(
            [pb.GEOM_SPHERE] * 4, radii=[robot.SPHERE_RADIUS] * 3 + [robot.CENTER_RADIUS * 2],
            visualFramePositions=[list(c) for c in robot.sphere_offsets()] + [[0, 0, 0]],
            rgbaColors=[list(color)] * 4)
        if self._sphere_col is None:
            self._sphere_col = self.bc.createCollisionShapeArray(
                [pb.GEOM_SPHERE] * 3, radii=[robot.SPHERE_RADIUS] * 3,
                collisionFramePositions=[list(c) for c in robot.sphere_offsets()])
        # the hardware (EGL) renderer draws only bodies with a collision object: give it one that collides
        # with nothing (the chunks do the colliding)
        body = self.bc.createMultiBody(0, self._sphere_col, vis, basePosition=list(pose.p),
                                       baseOrientation=matrix_to_quat(pose.R), useMaximalCoordinates=True)
        self.bc.setCollisionFilterGroupMask(body, -1, 0, 0)
        self.frozen_bodies.append(self._asleep(body))
        return body

    def _place(self, i: int) -> list:
        """Put frozen robot ``i`` into a chunk (the open one of its cell, or a new one); returns the chunk."""
        key = None
        if len(self.frozen_poses) >= CELL_CHUNKS_FROM:
            key = tuple(np.floor(self.frozen_poses[i].spheres().mean(axis=0) / CHUNK_CELL).astype(int).tolist())
        chunk = self._open.get(key)
        if chunk is None or len(chunk[1]) >= CHUNK:
            chunk = self._open[key] = [None, []]
            self._chunks.append(chunk)
        chunk[1].append(i)
        return chunk

    def _regroup(self) -> None:
        """Every frozen robot's collision by cell: the chunks rebuilt (once, at ``CELL_CHUNKS_FROM`` robots)."""
        for chunk in self._chunks:
            self.bc.removeBody(chunk[0])
        self._chunks, self._open = [], {}
        for i in range(len(self.frozen_poses)):
            self._place(i)
        for chunk in self._chunks:
            self._build(chunk)

    def _build(self, chunk: list) -> None:
        """(Re)make ``chunk``'s static collision body from its robots' spheres."""
        if chunk[0] is not None:
            self.bc.removeBody(chunk[0])
        centers = np.vstack([self.frozen_poses[i].spheres() for i in chunk[1]])
        col = self.bc.createCollisionShapeArray([pb.GEOM_SPHERE] * len(centers),
                                                radii=[robot.SPHERE_RADIUS] * len(centers),
                                                collisionFramePositions=[list(c) for c in centers])
        # a speck of invisible visual: the hardware (EGL) renderer draws nothing at all while a body
        # without any visual shape exists
        speck = self.bc.createVisualShape(pb.GEOM_SPHERE, radius=1e-3, rgbaColor=[1, 1, 1, 0],
                                          visualFramePosition=list(centers[0]))
        chunk[0] = self._asleep(self.bc.createMultiBody(0, col, speck, useMaximalCoordinates=True))

    def _asleep(self, body: int) -> int:
        """Put a static body to sleep: Bullet then skips its bounding box at every step (it never moves).

        A climber is awake, so its contacts with the body are found as before; a static body is never
        woken. With 1200 frozen robots (240 collision bodies by join order) a step costs 26-28 us of CPU against
        49-61 us awake, and with their 1200 visual bodies too 69 us against 306 (docs/speed.md).
        """
        self.bc.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_SLEEP)
        return body

    def set_frozen(self, poses) -> None:
        """Freeze exactly the robots at ``poses`` (robot i at ``poses[i]``), in place of all frozen before.

        After a collapse: the robots that fell are taken out while they fall, and put back where
        they came to rest; the lost ones are gone. They are merged ``CHUNK`` to a collision body,
        as joined robots are.
        """
        for chunk in self._chunks:
            self.bc.removeBody(chunk[0])
        for body in self.frozen_bodies:
            self.bc.removeBody(body)
        self._chunks, self.frozen_bodies, self.frozen_poses, self._obstacles = [], [], [], None
        self._frozen_c = []
        self._open = {}
        for pose in poses:
            self.add_frozen(pose)

    def set_robot_color(self, i: int, rgba) -> None:
        """Recolor frozen robot ``i`` (all its shapes)."""
        self.bc.changeVisualShape(self.frozen_bodies[i], -1, rgbaColor=list(rgba))

    def frozen_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Joined sphere centers (m, 3) and their (robot, sphere) owners (m, 2).

        The centers are each pose's, computed once as it joined (called at
        every join and spawn, this was some 10 ms a join at 1000 robots).
        """
        if not self.frozen_poses:
            return np.zeros((0, 3)), np.zeros((0, 2), dtype=int)
        n = len(self.frozen_poses)
        c = np.vstack(self._frozen_c)
        own = np.stack([np.repeat(np.arange(n), 3), np.tile(np.arange(3), n)], axis=1)
        return c, own

    def obstacles(self) -> Obstacles:
        """What flip prediction sees of everything static (rebuilt after a join)."""
        if self._obstacles is None:
            self._obstacles = Obstacles(self.env, *self.frozen_spheres())
        return self._obstacles

    # -- the climbing robot -----------------------------------------------
    def load_robot(self, pose: Pose) -> int:
        """Load a FireAnt3D multibody at ``pose``; returns its body id."""
        body = self.bc.loadURDF(str(robot.urdf_path()), list(pose.p), matrix_to_quat(pose.R),
                                flags=pb.URDF_USE_INERTIA_FROM_FILE)
        for j in range(6):
            self.bc.resetJointState(body, j, float(pose.q[j]))
            # continuous joints: no damping, no friction, motors off until driven
            self.bc.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, force=0)
        return body

    def read_pose(self, body: int) -> Pose:
        """The multibody's current pose, read back from Bullet."""
        p, q = self.bc.getBasePositionAndOrientation(body)
        joints = np.array([s[0] for s in self.bc.getJointStates(body, list(range(6)))])
        return Pose(np.array(p), quat_to_matrix(q), joints)

    def sphere_centers(self, body: int) -> np.ndarray:
        """World centers (3, 3) of the multibody's spheres."""
        ls = self.bc.getLinkStates(body, [robot.sphere_link(k) for k in range(3)])
        return np.array([s[0] for s in ls])

    def bond(self, body: int, k: int) -> int:
        """Fix sphere ``k`` of ``body`` where it is now; returns the constraint id."""
        ls = self.bc.getLinkState(body, robot.sphere_link(k))
        cid = self.bc.createConstraint(body, robot.sphere_link(k), -1, -1, pb.JOINT_FIXED, [0, 0, 0],
                                       [0, 0, 0], ls[0], [0, 0, 0, 1], ls[1])
        self.bc.changeConstraint(cid, maxForce=1e6)
        return cid

    def release(self, cid: int) -> None:
        """Remove the bond (constraint) ``cid``."""
        self.bc.removeConstraint(cid)

    def penetration(self, body: int) -> float:
        """Deepest penetration of the robot into anything (0 when none), from Bullet's contacts."""
        pts = self.bc.getContactPoints(bodyA=body)
        return max([0.0] + [-c[8] for c in pts])

    def close(self) -> None:
        """Disconnect the Bullet client (a second call does nothing)."""
        if self.bc is not None:
            try:
                self.bc.disconnect()
            except pb.error:
                pass
            self.bc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
