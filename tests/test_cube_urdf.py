"""The lattice module's URDF: in step with ``core/cube.py``, valid, the same hinged cube in three engines.

As ``test_urdf.py`` does for FireAnt3D: the checked-in file equals
``cube.urdf_text()``; its masses and inertias are what the constants say
(a solid cube's m a^2 / 6, by hand); the joint is a hinge along one of the
box's edges; PyBullet, yourdfpy and MuJoCo read the same model; the README
section's snippets run and its table states the code's values.

Lengths in sphere radii, masses in sphere masses, angles in radians.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest
import yourdfpy
from pybullet_utils import bullet_client

from rb_bullet.core import cube

URDF = cube.urdf_path()
README = URDF.parent / "README.md"
SECTION = "# The lattice module's URDF"
#: By hand: edge 2.4, mass 3.1, so m a^2 / 6 = 3.1 * 5.76 / 6.
CUBE_INERTIA = 2.976
#: The collision box's edge, by hand: 2.4 less the clearance of 0.01 on both sides.
COLLISION_EDGE = 2.38
#: The box's center in the cube link's frame (the frame on the hinge edge): (0, a/2, a/2).
BOX_CENTER = (0.0, 1.2, 1.2)

pytestmark = pytest.mark.filterwarnings("ignore:.*Scene.dump.*:DeprecationWarning")


def rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _pose(client, pos, orn) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.array(client.getMatrixFromQuaternion(orn)).reshape(3, 3)
    t[:3, 3] = pos
    return t


def _corners(center, half: float) -> np.ndarray:
    return np.asarray(center) + half * np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])


@pytest.fixture
def client():
    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        yield c
    finally:
        c.disconnect()


def _load(client, pos=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), fixed=True) -> int:
    return client.loadURDF(str(URDF), basePosition=pos, baseOrientation=client.getQuaternionFromEuler(rpy),
                           useFixedBase=fixed, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)


# ---------------------------------------------------------------- the file

def test_checked_in_urdf_equals_generated():
    assert URDF.read_text() == cube.urdf_text(), (
        f"{URDF} differs from rb_bullet.core.cube.urdf_text(); regenerate it with `python -m rb_bullet.core.cube`")


def test_constants_by_hand():
    assert cube.EDGE == pytest.approx(2.4)      # FireAnt3D's flat step, 2 * 1.2
    assert cube.MASS == pytest.approx(3.1)      # three spheres of 1 and a center of 0.1
    assert cube.EDGE - 2 * cube.CLEARANCE == pytest.approx(COLLISION_EDGE)
    assert cube.cube_inertia(cube.MASS, cube.EDGE) == pytest.approx(CUBE_INERTIA)
    assert cube.cube_inertia(6.0, 1.0) == pytest.approx(1.0)


def test_xml_masses_inertias_geometry_and_hinge():
    root = ET.parse(URDF).getroot()
    assert root.tag == "robot" and root.get("name") == "cube"
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert sorted(links) == ["cube", "pivot"] and tuple(joints) == cube.JOINT_NAMES == ("hinge",)
    assert cube.LINK_NAMES == ("cube",)

    def inertial(name):
        el = links[name].find("inertial")
        a = {k: float(v) for k, v in el.find("inertia").attrib.items()}
        origin = [float(v) for v in el.find("origin").get("xyz").split()]
        return float(el.find("mass").get("value")), a, origin

    m, a, origin = inertial("cube")
    assert m == pytest.approx(3.1)
    assert (a["ixx"], a["iyy"], a["izz"]) == pytest.approx((CUBE_INERTIA,) * 3)
    assert (a["ixy"], a["ixz"], a["iyz"]) == (0.0, 0.0, 0.0)
    assert origin == pytest.approx(BOX_CENTER)
    m, a, origin = inertial("pivot")
    assert m == pytest.approx(cube.PIVOT_MASS) and m > 0
    assert (a["ixx"], a["iyy"], a["izz"]) == pytest.approx((cube.PIVOT_INERTIA,) * 3)
    assert links["pivot"].find("visual") is None and links["pivot"].find("collision") is None

    for kind, edge in (("collision", COLLISION_EDGE), ("visual", 2.4)):
        el = links["cube"].find(kind)
        size = [float(v) for v in el.find("geometry/box").get("size").split()]
        assert size == pytest.approx([edge] * 3)
        assert [float(v) for v in el.find("origin").get("xyz").split()] == pytest.approx(BOX_CENTER)
    color = root.find("material/color").get("rgba").split()
    assert [float(c) for c in color[:3]] == pytest.approx(cube.COLOR)

    j = joints["hinge"]
    assert j.get("type") == "continuous"
    assert (j.find("parent").get("link"), j.find("child").get("link")) == ("pivot", "cube")
    assert [float(v) for v in j.find("origin").get("xyz").split()] == [0.0, 0.0, 0.0]
    axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
    # the hinge's line (through the joint origin, along the axis) is an edge of the box: the box's
    # center lies a half edge off it along both other axes, and the axis is one of the box's
    np.testing.assert_array_equal(axis, [1, 0, 0])
    center = np.array(BOX_CENTER)
    off = center - (center @ axis) * axis
    assert np.abs(off).tolist() == pytest.approx([0.0, 1.2, 1.2])


# ---------------------------------------------------------------- PyBullet

def test_pybullet_loads_masses_inertias_geometry(client):
    free = _load(client, pos=(0.4, -0.3, 2.0), rpy=(0.3, -0.2, 0.7), fixed=False)
    assert client.getNumJoints(free) == 1
    assert client.getBodyInfo(free)[0].decode() == "pivot"
    info = client.getJointInfo(free, cube.HINGE)
    assert info[1].decode() == "hinge" and info[12].decode() == "cube" and info[2] == pybullet.JOINT_REVOLUTE
    np.testing.assert_allclose(info[13], [1, 0, 0])
    assert client.getDynamicsInfo(free, -1)[0] == pytest.approx(0.01)
    assert client.getDynamicsInfo(free, -1)[2] == pytest.approx((1e-5,) * 3)
    dyn = client.getDynamicsInfo(free, cube.HINGE)
    assert dyn[0] == pytest.approx(3.1)
    assert dyn[2] == pytest.approx((CUBE_INERTIA,) * 3)
    assert dyn[3] == pytest.approx(BOX_CENTER)
    (shape,) = client.getCollisionShapeData(free, cube.HINGE)
    assert shape[2] == pybullet.GEOM_BOX and shape[3] == pytest.approx((COLLISION_EDGE,) * 3)
    # the cube's center is its link's center of mass: (0, 1.2, 1.2) in the base frame
    base = _pose(client, *client.getBasePositionAndOrientation(free))
    center = client.getLinkState(free, cube.HINGE, computeForwardKinematics=True)[0]
    np.testing.assert_allclose(center, base[:3, :3] @ BOX_CENTER + base[:3, 3], atol=1e-9)


@pytest.mark.parametrize("command", [math.pi / 2, -math.pi / 2, math.pi])
def test_hinge_is_an_edge_and_its_sign(client, command):
    """Fixed base, no gravity: drive the hinge; the box turns by +command about +x through its edge."""
    client.setGravity(0, 0, 0)
    client.setTimeStep(1.0 / 15.0)
    pos, rpy = (1.0, -2.0, 0.5), (0.4, 0.2, -0.9)
    body = _load(client, pos=pos, rpy=rpy)
    base = _pose(client, *client.getBasePositionAndOrientation(body))
    for _ in range(400):
        client.setJointMotorControl2(body, cube.HINGE, pybullet.POSITION_CONTROL, targetPosition=command,
                                     force=100.0, positionGain=0.3)
        client.stepSimulation()
    assert client.getJointState(body, cube.HINGE)[0] == pytest.approx(command, abs=1e-4)
    st = client.getLinkState(body, cube.HINGE, computeForwardKinematics=True)
    link = _pose(client, st[4], st[5])
    # the box's corners, from its link frame, are the start corners turned about the base's x axis
    start = _corners(BOX_CENTER, 1.2)
    now = (link[:3, :3] @ start.T).T + link[:3, 3]
    expected = (base[:3, :3] @ (rotation_x(command) @ start.T)).T + base[:3, 3]
    np.testing.assert_allclose(now, expected, atol=1e-3)
    # the four corners on the edge (y = z = 0) have not moved
    on_edge = (start[:, 1] == 0) & (start[:, 2] == 0)
    assert on_edge.sum() == 2
    np.testing.assert_allclose(now[on_edge], (base[:3, :3] @ start[on_edge].T).T + base[:3, 3], atol=1e-5)
    # by hand: a quarter turn tips the center to the -y side of the edge, over the edge's line
    local_center = np.linalg.solve(base[:3, :3], np.array(st[0]) - base[:3, 3])
    hand = {math.pi / 2: (0, -1.2, 1.2), -math.pi / 2: (0, 1.2, -1.2), math.pi: (0, -1.2, -1.2)}[command]
    np.testing.assert_allclose(local_center, hand, atol=1e-3)


# ---------------------------------------------------------------- yourdfpy

def test_yourdfpy_validates_and_agrees_with_pybullet(client):
    model = yourdfpy.URDF.load(str(URDF), build_collision_scene_graph=True, load_meshes=False)
    assert model.validate()
    assert model.base_link == "pivot" and list(model.actuated_joint_names) == ["hinge"]
    body = _load(client, pos=(1.0, 2.0, 3.0), rpy=(0.5, 0.1, -1.2))
    base_inv = np.linalg.inv(_pose(client, *client.getBasePositionAndOrientation(body)))
    for q in (0.0, 0.7, -1.9, math.pi):
        model.update_cfg(np.array([q]))
        client.resetJointState(body, cube.HINGE, q)
        st = client.getLinkState(body, cube.HINGE, computeForwardKinematics=True)
        ours = base_inv @ _pose(client, st[4], st[5])
        theirs = model.get_transform("cube", "pivot")
        np.testing.assert_allclose(ours, theirs, atol=1e-6)
        np.testing.assert_allclose(theirs[:3, :3], rotation_x(q), atol=1e-12)


# ---------------------------------------------------------------- MuJoCo

def test_mujoco_compiles_unchanged_file():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(URDF))
    assert model.njnt == model.nq == model.nv == 1
    assert model.joint(0).name == "hinge" and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_HINGE
    np.testing.assert_allclose(model.jnt_axis[0], [1, 0, 0])
    np.testing.assert_allclose(model.jnt_pos[0], [0, 0, 0])
    # the welded root (pivot) is fused into the world: the hinge is to the world, the mass the cube's
    assert [model.body(i).name for i in range(model.nbody)] == ["world", "cube"]
    assert mujoco.mj_getTotalmass(model) == pytest.approx(3.1)
    np.testing.assert_allclose(model.body_inertia[1], [CUBE_INERTIA] * 3)
    np.testing.assert_allclose(model.body_ipos[1], BOX_CENTER)
    (g,) = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    np.testing.assert_allclose(model.geom_size[g], [COLLISION_EDGE / 2] * 3)  # MuJoCo keeps the collision box


def test_mujoco_hinge_swings_about_its_edge():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(URDF))
    data = mujoco.MjData(model)
    data.qpos[0] = 0.3  # off balance: the cube swings about the edge under gravity
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and abs(data.qpos[0] - 0.3) > 0.1
    mujoco.mj_kinematics(model, data)  # positions of the last step's qpos
    center = data.xipos[1]  # the cube's center of mass, world frame
    np.testing.assert_allclose(center, rotation_x(data.qpos[0]) @ BOX_CENTER, atol=1e-9)
    assert np.linalg.norm(center[1:]) == pytest.approx(1.2 * math.sqrt(2))  # a half diagonal from the edge


def test_mujoco_free_root_has_both_masses():
    mujoco = pytest.importorskip("mujoco")
    spec = mujoco.MjSpec.from_file(str(URDF))
    spec.body("pivot").add_freejoint()
    model = spec.compile()
    assert model.nq == 7 + 1 and model.nv == 6 + 1
    assert mujoco.mj_getTotalmass(model) == pytest.approx(3.1 + 0.01)


# ---------------------------------------------------------------- README

def _section() -> str:
    text = README.read_text()
    assert SECTION in text, f"urdf/README.md has no section {SECTION!r}"
    return text[text.index(SECTION):]


def test_readme_section_snippets_run():
    blocks = re.findall(r"```python\n(.*?)```", _section(), flags=re.S)
    assert len(blocks) >= 3, "the section should show loading in PyBullet, yourdfpy and MuJoCo"
    for block in blocks:
        exec(compile(block, str(README), "exec"), {"__name__": "readme"})


def test_readme_section_table_matches_code():
    section = _section()
    table = dict(re.findall(r"^\|[^|\n]*\|\s*`([A-Z_]+)`\s*\|\s*([^|\n]*?)\s*\|", section, flags=re.M))
    for name in ("EDGE", "MASS", "CLEARANCE", "PIVOT_MASS", "PIVOT_INERTIA"):
        assert name in table, f"the README section has no row for {name}"
        assert float(table[name]) == pytest.approx(getattr(cube, name)), name
    row = re.search(r"^\| module inertia \|[^|]*\|\s*([0-9.]+)\s*\|", section, flags=re.M)
    assert row and float(row.group(1)) == pytest.approx(CUBE_INERTIA)
