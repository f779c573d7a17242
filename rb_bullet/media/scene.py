"""A finished run as a 3D scene, engine-free: robots with their values and colors, and the environment.

``read_run`` reads a run folder's ``structure.json`` and ``summary.json``
(checked: a missing or malformed file is a ``ValueError`` naming it);
``run_scene`` turns them into a ``Scene3D``, which both the glTF export
(``media.gltf``) and the viewer page (``media.page``) draw, so the two agree.
It renders nothing and imports no engine.

Coloring (``COLOR_BY``): ``recruit`` is a robot's recruit value (0..J,
scale 0..J); ``sensed`` its sensed force; ``stress`` the largest stress of
the bonds on its spheres (both scaled from 0 to the largest in the
structure). Colors are ``media.colors.color_for`` (0 is grey).

Units: positions in sphere radii, z up (the simulation's frame); forces in
sphere weights; colors RGBA in 0..1 (sRGB).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import robot
from ..core.config import EnvSpec, Scenario, ScenarioError, load, registry
from ..core.env import Box, Cylinder, Environment, Motion, Plane, Turned
from ..core.layout import layout
from ..core.mesh import TriMesh
from ..core.registry import STRUCTURE_KINDS
from .colors import NEUTRAL, color_for

#: The values a scene can be colored by, and their legend labels.
COLOR_BY = {"recruit": "recruit value", "stress": "bond stress", "sensed": "sensed force"}
#: Radius of a center body as drawn (the frames draw it so), in sphere radii.
CENTER_DRAWN = 2.0 * robot.CENTER_RADIUS
#: Environment drawn this far beyond the structure, in sphere radii (the ledges' far slabs are 1000 long).
MARGIN = 20.0
#: At most this many recruit values in a legend.
LEGEND_MAX = 11
#: What ``read_run`` accepts: robots (a run has at most ``config.MAX_ROBOTS``), bytes of structure.json,
#: |coordinate| (sphere radii), |force or stress| (sphere weights), recruit value, characters of a stop reason.
MAX_FILE = 64 << 20
COORD_MAX = 1e6
FORCE_MAX = 1e15
RECRUIT_MAX = 2**53
TEXT_MAX = 200


@dataclass(frozen=True)
class Scene3D:
    """What a viewer draws.

    Attributes:
        spheres: (n, 3, 3) sphere centers of each robot, in join order (robot id), z up.
        centers: (n, 3) robot centers.
        values: per coloring in ``COLOR_BY``, (n,) values.
        vmax: per coloring, the top of its color scale.
        robots: per robot, the extras a tool reads: ``id``, ``sensed_force``,
            ``recruit``, ``stop_reason``, ``stress`` (None where the run has none).
        environment: primitives as dicts, clipped to the structure: ``{"kind": "box",
            "center", "half"}`` or ``{"kind": "cylinder", "center", "radius",
            "half_length", "axis"}`` or ``{"kind": "mesh", "vertices", "faces"}`` (drawn whole).
        title: a caption, such as ``"tower, seed 6: 20 robots"``.
    """

    spheres: np.ndarray
    centers: np.ndarray
    values: dict
    vmax: dict
    robots: list
    environment: list
    title: str

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.centers)

    def colors(self, by: str) -> np.ndarray:
        """(n, 4) RGBA (0..1, sRGB) of each robot colored by ``by``."""
        _check_color(by)
        vmax = self.vmax[by]
        return np.array([color_for(v, vmax) for v in self.values[by]], dtype=float).reshape(-1, 4)

    def legend(self, by: str, steps: int = 5) -> list[tuple[float, tuple]]:
        """Swatches of the scale of ``by``: ``(value, rgba)`` from 0 to its vmax.

        For ``recruit``, the recruit values the robots hold and 0 (at most
        ``LEGEND_MAX``, evenly picked), colored on the scale 0..J.
        """
        _check_color(by)
        vmax = self.vmax[by]
        if by == "recruit":  # the values present (J may be huge), at most LEGEND_MAX of them
            present = sorted({0, *(int(v) for v in self.values[by])})
            if len(present) > LEGEND_MAX:
                present = [present[round(k * (len(present) - 1) / (LEGEND_MAX - 1))] for k in range(LEGEND_MAX)]
            vals = [float(v) for v in present]
        else:
            vals = [vmax * i / steps for i in range(steps + 1)]
        return [(v, color_for(v, vmax)) for v in vals]


def _check_color(by: str) -> None:
    if by not in COLOR_BY:
        raise ValueError(f"unknown --color {by!r}; choose from {', '.join(COLOR_BY)}")


def _read_json(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            if not path.is_file():
                raise ValueError(f"{path} is not a file")
            raw = f.read(MAX_FILE + 1)
        if len(raw) > MAX_FILE:
            raise ValueError(f"{path}: larger than {MAX_FILE >> 20} MiB: not a run's file")
        data = json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{path.parent}: no {path.name} (not a run folder)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"cannot read {path}: {e}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e.msg}, line {e.lineno})") from None
    except RecursionError:
        raise ValueError(f"{path}: nested too deep") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _is_int(v, lo: int, hi: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def _is_num(v, bound: float) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) <= bound


def _points_ok(v, shape: tuple) -> bool:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return False
    return a.shape == shape and bool(np.isfinite(a).all()) and bool((np.abs(a) <= COORD_MAX).all())


def _robot_error(r) -> str | None:
    """What is wrong with one robot of ``structure.json`` (None when it can be drawn)."""
    if not isinstance(r, dict):
        return f"must be an object, got {type(r).__name__}"
    if not (_points_ok(r.get("center"), (3,)) and _points_ok(r.get("spheres"), (robot.N_SPHERES, 3))):
        return (f"needs a center (3 numbers) and {robot.N_SPHERES} spheres (3 numbers each), "
                f"each within +-{COORD_MAX:g} sphere radii")
    if "id" in r and not _is_int(r["id"], 0, RECRUIT_MAX):
        return f"has id {str(r['id'])[:40]}: not an integer from 0 to {RECRUIT_MAX}"
    if r.get("recruit") is not None and not _is_int(r["recruit"], 0, RECRUIT_MAX):
        return f"has recruit {str(r['recruit'])[:40]}: not an integer from 0 to {RECRUIT_MAX}"
    if r.get("sensed_force") is not None and not _is_num(r["sensed_force"], FORCE_MAX):
        return f"has sensed_force {str(r['sensed_force'])[:40]}: not a number within +-{FORCE_MAX:g}"
    if r.get("stop_reason") is not None and not (isinstance(r["stop_reason"], str)
                                                 and len(r["stop_reason"]) <= TEXT_MAX):
        return f"has a stop_reason that is not text of at most {TEXT_MAX} characters"
    return None


def _bond_error(b, n: int) -> str | None:
    """What is wrong with one bond of ``structure.json`` (None when it can be read)."""
    if not isinstance(b, dict):
        return f"must be an object, got {type(b).__name__}"
    for end in ("a", "b"):
        e = b.get(end)
        if e != "env" and not (isinstance(e, list) and len(e) == 2 and _is_int(e[0], 0, n - 1)
                               and _is_int(e[1], 0, robot.N_SPHERES - 1)):
            return (f"has {end} = {str(e)[:40]}: not \"env\" nor [robot, sphere] (a robot below {n}, "
                    f"a sphere below {robot.N_SPHERES})")
    if b.get("stress") is not None and not _is_num(b["stress"], FORCE_MAX):
        return f"has stress {str(b['stress'])[:40]}: not a number within +-{FORCE_MAX:g}"
    return None


def read_run(run_dir: str | Path) -> tuple[dict, dict]:
    """``(structure, summary)`` of the run in ``run_dir``, checked enough to draw; bad files are ValueError.

    Every field drawn is checked for its type and range (``COORD_MAX``,
    ``FORCE_MAX``, ``RECRUIT_MAX``; at most ``config.MAX_ROBOTS`` robots).
    """
    from ..core.config import MAX_ROBOTS

    d = Path(run_dir)
    if not d.is_dir():
        raise ValueError(f"run folder {d} does not exist" if not d.exists() else f"{d} is not a folder")
    where = d / "structure.json"
    st = _read_json(where)
    robots = st.get("robots")
    if not isinstance(robots, list) or not isinstance(st.get("bonds", []), list):
        raise ValueError(f"{where}: needs a list of robots (and of bonds)")
    if len(robots) > MAX_ROBOTS:
        raise ValueError(f"{where}: {len(robots)} robots, more than a run has ({MAX_ROBOTS})")
    for i, r in enumerate(robots):
        why = _robot_error(r)
        if why:
            raise ValueError(f"{where}: robot {i} {why}")
    for i, b in enumerate(st.get("bonds", [])):
        why = _bond_error(b, len(robots))
        if why:
            raise ValueError(f"{where}: bond {i} {why}")
    summary = _read_json(d / "summary.json")
    if not isinstance(summary.get("params", {}), dict):
        raise ValueError(f"{d / 'summary.json'}: params must be a JSON object, got "
                         f"{type(summary['params']).__name__}")
    for key in ("scenario", "structure"):
        if key in summary and not (isinstance(summary[key], str) and len(summary[key]) <= TEXT_MAX):
            raise ValueError(f"{d / 'summary.json'}: {key} must be a name, got {str(summary[key])[:40]}")
    return st, summary


def run_environment(summary: dict) -> Environment:
    """The environment of the run a ``summary.json`` describes.

    A mesh run's summary names its mesh file (read again here). Otherwise the
    summary names the structure and the bridge's gap; the edge
    cylinders' radius is the bundled scenario's of the same name (a run of
    one's own scenario file with another radius is drawn with the default).
    """
    kind = summary.get("structure")
    mesh = summary.get("environment")
    if mesh is not None and not (isinstance(mesh, dict) and mesh.get("kind") == "mesh"):
        # only a mesh run's summary has an environment (core.output): anything else is not a run's
        raise ValueError(f"summary.json: environment is a mesh run's ({{\"kind\": \"mesh\", \"path\": ...}}), "
                         f"got {str(mesh)[:60]!r}")
    if mesh is not None:  # a mesh run names its mesh file
        try:
            return Environment((EnvSpec(kind="mesh", path=mesh.get("path"), scale=mesh.get("scale", 1.0),
                                        offset=tuple(mesh.get("offset", (0.0, 0.0, 0.0)))).mesh(),))
        except (TypeError, ScenarioError) as e:
            raise ValueError(f"summary.json: the run's mesh environment: {e}") from None
    try:
        name = summary.get("scenario", "run")
        base = registry().get(name)
        sc = load(base) if base is not None else None
        if sc is None or sc.structure != kind:
            sc = Scenario(name="run", structure=kind, environment=EnvSpec(
                kind=STRUCTURE_KINDS.get(kind).environment),
                goal=(0.0, 0.0, 65.0) if kind == "tower" else (5.0, 0.0, 1.0))
        params = summary.get("params") or {}
        gap = params.get("gap")
        if kind == "bridge" and gap is not None:
            sc = sc.with_overrides(gap=gap)
        if kind == "bridge" and (params.get("far_yaw") or params.get("far_offset")):  # the far ledge moved
            env = dataclasses.replace(sc.environment, far_yaw=params.get("far_yaw", 0.0),
                                      far_offset=params.get("far_offset", 0.0))
            sc = dataclasses.replace(sc, environment=env)
        return layout(sc).env
    except (KeyError, TypeError, ScenarioError):
        raise ValueError(f"summary.json: structure {kind!r} is not one of tower, chain, cantilever, bridge "
                         f"(or its parameters are invalid)") from None


def _robot_stress(structure: dict, n: int) -> np.ndarray:
    """(n,) the largest stress of the bonds on each robot's spheres (0 without any)."""
    out = np.zeros(n)
    for b in structure.get("bonds", []):
        s = b.get("stress") if isinstance(b, dict) else None
        if not isinstance(s, (int, float)) or not math.isfinite(s):
            continue
        for end in (b.get("a"), b.get("b")):
            if isinstance(end, list) and end and isinstance(end[0], int) and 0 <= end[0] < n:
                out[end[0]] = max(out[end[0]], float(s))
    return out


def _clip_environment(env: Environment, pts: np.ndarray) -> list[dict]:
    """The environment's primitives as dicts, boxes cut to ``MARGIN`` around ``pts`` (m, 3) in x and y."""
    lo = pts.min(axis=0) - MARGIN if len(pts) else np.full(3, -MARGIN)
    hi = pts.max(axis=0) + MARGIN if len(pts) else np.full(3, MARGIN)
    out = []
    for prim in env.primitives:
        if isinstance(prim, Plane):
            c, h = (lo + hi) / 2, (hi - lo) / 2
            out.append({"kind": "box", "center": [float(c[0]), float(c[1]), prim.height - 0.1],
                        "half": [float(h[0]), float(h[1]), 0.1]})
        elif isinstance(prim, Box):
            a = np.asarray(prim.center) - prim.half
            b = np.asarray(prim.center) + prim.half
            a[:2], b[:2] = np.maximum(a[:2], lo[:2]), np.minimum(b[:2], hi[:2])
            if np.all(b > a):
                out.append({"kind": "box", "center": ((a + b) / 2).tolist(), "half": ((b - a) / 2).tolist()})
        elif isinstance(prim, Cylinder):
            ax = 0 if prim.axis == "x" else 1
            half = min(prim.half_length, (hi[ax] - lo[ax]) / 2)
            c = [float(x) for x in prim.center]
            c[ax] = float(np.clip(c[ax], lo[ax] + half, hi[ax] - half))
            out.append({"kind": "cylinder", "center": c, "radius": prim.radius, "half_length": half,
                        "axis": prim.axis})
        elif isinstance(prim, Turned):  # a turned box or cylinder (a bridge's far ledge): as a mesh
            out.append(_turned_mesh(prim, lo, hi))
        elif isinstance(prim, TriMesh):  # drawn whole
            out.append({"kind": "mesh", "vertices": np.round(prim.vertices, 6).tolist(),
                        "faces": prim.faces.tolist()})
    return out


def _turned_mesh(prim: Turned, lo: np.ndarray, hi: np.ndarray, segments: int = 24) -> dict:
    """A turned box or cylinder as a mesh dict; a box is cut, in its own frame, to ``lo``-``hi`` seen from above."""
    inner = prim.inner
    c = np.asarray(inner.center)
    turn = Motion(prim.yaw)
    if isinstance(inner, Box):
        h = np.asarray(inner.half, dtype=float)
        # the cut's corners in the box's own frame: its extent there, met with the box's
        corners = np.array([[x, y, 0.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]) - c
        local = Motion(-prim.yaw).points(corners)
        a = np.maximum(-h[:2], local[:, :2].min(axis=0))
        b = np.minimum(h[:2], local[:, :2].max(axis=0))
        if np.any(b <= a):
            a, b = -h[:2], h[:2]
        box = [[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (-h[2], h[2])]
        verts = turn.points(np.array(box)) + c
        faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                 [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    else:
        ax = inner._ax
        ring = []
        for end in (-inner.half_length, inner.half_length):
            for k in range(segments):
                t = 2 * math.pi * k / segments
                p = np.zeros(3)
                p[ax] = end
                p[[i for i in range(3) if i != ax]] = inner.radius * np.array([math.cos(t), math.sin(t)])
                ring.append(p)
        verts = turn.points(np.array(ring)) + c
        faces = []
        for k in range(segments):
            j = (k + 1) % segments
            faces += [[k, j, segments + j], [k, segments + j, segments + k]]
    return {"kind": "mesh", "vertices": np.round(verts, 6).tolist(), "faces": faces}


def run_scene(structure: dict, summary: dict, env: Environment | None = None) -> Scene3D:
    """The scene of a run (its ``structure.json`` and ``summary.json`` data, as ``read_run`` gives them).

    Args:
        structure, summary: the run's data.
        env: its environment (default: ``run_environment(summary)``).
    """
    env = run_environment(summary) if env is None else env
    robots = structure.get("robots", [])
    n = len(robots)
    centers = np.array([r["center"] for r in robots], dtype=float).reshape(n, 3)
    spheres = np.array([r["spheres"] for r in robots], dtype=float).reshape(n, robot.N_SPHERES, 3)
    stress = _robot_stress(structure, n)

    def num(r, key):
        v = r.get(key)
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None

    extras = [{"id": int(r.get("id", i)), "sensed_force": num(r, "sensed_force"),
               "recruit": None if num(r, "recruit") is None else int(r["recruit"]),
               "stop_reason": r.get("stop_reason"), "stress": round(float(stress[i]), 6)}
              for i, r in enumerate(robots)]
    values = {"recruit": np.array([e["recruit"] or 0 for e in extras], dtype=float),
              "sensed": np.array([e["sensed_force"] or 0.0 for e in extras], dtype=float),
              "stress": stress}
    J = (summary.get("params") or {}).get("J")
    J = J if _is_int(J, 1, RECRUIT_MAX) else max(1, int(values["recruit"].max(initial=0)))
    vmax = {"recruit": float(J), "sensed": float(values["sensed"].max(initial=0.0)),
            "stress": float(stress.max(initial=0.0))}
    title = f"{summary.get('scenario', 'run')}, seed {summary.get('seed', '?')}: {n} robots"
    pts = spheres.reshape(-1, 3)
    return Scene3D(spheres, centers, values, vmax, extras, _clip_environment(env, pts), title)


__all__ = ["COLOR_BY", "CENTER_DRAWN", "NEUTRAL", "Scene3D", "read_run", "run_environment", "run_scene"]
