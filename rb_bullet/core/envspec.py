"""A scenario's ``[environment]`` and ``[spawn]`` sections: ``EnvSpec`` and ``Spawn``, frozen and validated.

``EnvSpec`` is a built-in kind (``plane``, ``ledge``, ``gap``) or a
``mesh`` read from a file (``core.mesh``); ``Spawn`` says where new robots
start, by the structure's own rule or in a rectangle (``area``). The
geometry they describe is built by ``core.layout``. Lengths in sphere radii.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .checks import brief, choice, number

ENVIRONMENTS = ("plane", "ledge", "gap", "mesh")
MAX_GAP = 200.0
#: Coordinates (a mesh's offset, a spawn area's corners), in sphere radii: |x| <= MAX_COORD.
MAX_COORD = 1e6
#: A mesh's scale: 0 < scale <= MAX_SCALE.
MAX_SCALE = 1e4
#: A bridge's far ledge turns by at most this, in degrees: beyond it the turned ledge (60 wide) would cut
#: into the near one within 11 sphere radii of the goals' line at a gap of 20.
MAX_FAR_YAW = 60.0
#: A bridge's far ledge moves sideways by at most this, in sphere radii (half the ledges' width).
MAX_FAR_OFFSET = 30.0


class ScenarioError(ValueError):
    """A scenario file or value that cannot be used."""


def _point(value, n: int, name: str) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ScenarioError(f"{name} must be {n} numbers, got {brief(value)}")
    return tuple(number(x, name, lo=-MAX_COORD, hi=MAX_COORD, error=ScenarioError) for x in value)


@dataclass(frozen=True)
class EnvSpec:
    """The environment: a ``plane``, a ``ledge`` ending in a cylinder, a ``gap`` between two ledges, or a ``mesh``.

    Attributes:
        kind: one of ``ENVIRONMENTS``.
        cylinder_radius: the ledges' edge cylinder (ledge, gap; for a mesh bridge, where the edges are
            measured from, as for ``gap``).
        gap: the bridge's gap.
        path: the mesh file (OBJ, STL, PLY, glTF/GLB), kind ``mesh`` only; a scenario file's
            relative path is taken from the file's folder.
        scale: the mesh's vertices are multiplied by it (> 0), then ``offset`` is added.
        offset: (3,) the mesh's shift, in sphere radii.
        far_yaw: a bridge's far ledge (side 1's, at +x) turned about the vertical through its edge
            cylinder's axis at y = 0, in degrees (counterclockwise seen from above), kind ``gap`` only;
            0, the default, is the paper's bridge.
        far_offset: a bridge's far ledge moved along its own edge (sideways) before the turn, in sphere
            radii, kind ``gap`` only; 0 the default.
    """

    kind: str = "plane"
    cylinder_radius: float = 1.0
    gap: float = 25.0
    path: str | None = None
    scale: float = 1.0
    offset: tuple = (0.0, 0.0, 0.0)
    far_yaw: float = 0.0
    far_offset: float = 0.0

    def __post_init__(self):
        choice(self.kind, ENVIRONMENTS, "environment.kind", error=ScenarioError)
        object.__setattr__(self, "cylinder_radius", number(self.cylinder_radius, "environment.cylinder_radius",
                                                           lo=0.0, lo_open=True, hi=50.0, error=ScenarioError))
        object.__setattr__(self, "gap", number(self.gap, "gap", lo=0.0, lo_open=True, hi=MAX_GAP,
                                               error=ScenarioError))
        object.__setattr__(self, "scale", number(self.scale, "environment.scale", lo=0.0, lo_open=True,
                                                 hi=MAX_SCALE, error=ScenarioError))
        object.__setattr__(self, "offset", _point(self.offset, 3, "environment.offset"))
        object.__setattr__(self, "far_yaw", number(self.far_yaw, "environment.far_yaw", lo=-MAX_FAR_YAW,
                                                   hi=MAX_FAR_YAW, why="degrees", error=ScenarioError))
        object.__setattr__(self, "far_offset", number(self.far_offset, "environment.far_offset",
                                                      lo=-MAX_FAR_OFFSET, hi=MAX_FAR_OFFSET, why="sphere radii",
                                                      error=ScenarioError))
        if self.kind != "gap" and (self.far_yaw != 0.0 or self.far_offset != 0.0):
            raise ScenarioError(f"environment.far_yaw and far_offset apply to kind = 'gap' only, not {self.kind!r}")
        if self.kind != "mesh":
            if self.path is not None or self.scale != 1.0 or self.offset != (0.0, 0.0, 0.0):
                raise ScenarioError(f"environment.path, scale and offset apply to kind = 'mesh' only, "
                                    f"not {self.kind!r}")
            return
        if not isinstance(self.path, str) or not self.path:
            raise ScenarioError(f"environment.kind = 'mesh' needs environment.path (a mesh file), "
                                f"got {brief(self.path)}")
        self.mesh()  # read and checked now: a bad file is an error before anything runs

    def mesh(self):
        """The mesh (``core.mesh.TriMesh``), scaled and offset; read once per file version (cached).

        Raises:
            ScenarioError: the file is missing, unreadable, empty or has non-finite vertices.
        """
        from .mesh import MeshError, load_mesh

        try:
            return load_mesh(self.path, self.scale, self.offset)
        except MeshError as e:
            raise ScenarioError(str(e)) from None


def resolve_path(env: dict, source: str) -> dict:
    """``env`` (a parsed ``[environment]`` table) with a relative ``path`` taken from ``source``'s folder."""
    path = env.get("path")
    if isinstance(path, str) and path and not Path(path).is_absolute() and not source.startswith("<"):
        env = {**env, "path": str(Path(source).resolve().parent / path)}
    return env


@dataclass(frozen=True)
class Spawn:
    """Where new robots start.

    Attributes:
        min_distance, spread: the structure's own rule (a tower's ring, a ledge's line behind the
            structure): ``min_distance`` + U(0, ``spread``) outside the structure.
        area: ``((xmin, ymin), (xmax, ymax))``, or None for that rule: a new robot starts at a
            uniformly random point of the rectangle with a random yaw, lowered onto the
            environment's top surface, clear of the structure. A mesh needs one.
    """

    min_distance: float = 3.0
    spread: float = 5.0
    area: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "min_distance", number(self.min_distance, "spawn.min_distance", lo=0.0,
                                                        hi=100.0, error=ScenarioError))
        object.__setattr__(self, "spread", number(self.spread, "spawn.spread", lo=0.0, hi=100.0,
                                                  error=ScenarioError))
        if self.area is None:
            return
        a = self.area
        if not isinstance(a, (list, tuple)) or len(a) != 2:
            raise ScenarioError(f"spawn.area must be [[xmin, ymin], [xmax, ymax]], got {brief(a)}")
        lo, hi = _point(a[0], 2, "spawn.area"), _point(a[1], 2, "spawn.area")
        if not (lo[0] < hi[0] and lo[1] < hi[1]):
            raise ScenarioError(f"spawn.area must have xmin < xmax and ymin < ymax, got {brief(a)}")
        object.__setattr__(self, "area", (lo, hi))
