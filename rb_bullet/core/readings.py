"""How the model reads the paper where it is silent: the readings (``Model``) and the gait's parameters.

``READINGS`` names each choice and its values; ``Model`` holds one value of
each (a scenario file's ``[model]``, ``--model KEY=VALUE``), its defaults in
``DEFAULTS`` (the adopted reading; ``docs/fidelity.md`` scores them) and the
stored records' baseline in ``RECORD_BASE``. ``GaitParams`` holds how a robot
chooses its flips (``core.policy``) and how they are predicted
(``core.flips``); ``Model.gait`` makes it from the model's policy, measure
and stop rule, so each reading is declared here once, with one default.
Lengths in sphere radii, angles in radians. Engine-free.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import robot
from .checks import choice, integer, number
from .envspec import ScenarioError
from .registry import POLICIES, RECRUITMENT_RULES, SENSED_AT, STOP_RULES

#: Pivot joints: both, or the hinge alone (roll locked).
JOINTS = ("2dof", "hinge")
MEASURES = ("center", "sphere")
#: Where the paper is silent, the readings the model can take (``Model``; docs/fidelity.md):
#: each choice's name and its values, the record baseline (``RECORD_BASE``) first.
READINGS = {
    "force_unit": ("sphere", "robot"),
    "moment_unit": ("radius", "diameter", "none"),
    "moment_about": ("center", "sphere"),
    "axial": ("magnitude", "signed"),
    "sensed_at": SENSED_AT,
    "reversal": STOP_RULES,
    "recruit_contacts": ("nearest", "all"),
    "bond_contacts": ("all", "nearest"),
    "policy": POLICIES,
    "measure": ("sphere", "center"),
    "gap_measure": ("faces", "axes"),
    "recruit_rule": RECRUITMENT_RULES,
    "hang": ("allowed", "forbidden"),
    "joints": JOINTS,
    "perch": ("allowed", "forbidden"),
    "env_nodes": ("surface", "inside"),
    "tet_orient": ("cube", "upright"),
}
#: Where the paper is silent on a number, the model's numeric parameters: each name's
#: ``(default, low, high, integral)``, the bounds inclusive (``Model``; docs/fidelity.md). A record names
#: one only when it differs from its default.
PARAMETERS = {
    "flip_budget": (200, 1, 100_000, True),
    "margin": (0.05, 0.0, 10.0, False),
    "tet_radius": (0.25, 0.01, 0.49, False),
    "lateral": (2.0, 0.0, 50.0, False),
}
#: Every key of ``[model]``: the readings, then the parameters.
KEYS = (*READINGS, *PARAMETERS)
#: What every stored record's ``model`` is relative to: a record (and its run id) names the readings off
#: these (the model's readings when records began), so a record keeps its meaning when a default changes.
RECORD_BASE = {**{k: v[0] for k, v in READINGS.items()}, **{k: v[0] for k, v in PARAMETERS.items()}}
#: The adopted readings (``Model``'s defaults; evidence in "How the model maps to the paper"): the bridge's
#: gap between the edge cylinders' axes (the paper measures "to sphere centers"), moments in weight x sphere
#: diameter and the literal reversal (a return to a visited pose): at 10 seeds a cell, 12 of the 28 claims
#: and 9 of Table 1's 21 cells reproduce, against 9 and 3 before (docs/fidelity.md).
DEFAULTS = {**RECORD_BASE, "gap_measure": "axes", "moment_unit": "diameter", "reversal": "undo"}
#: Readings only a bridge uses (left out of the records of other structures).
BRIDGE_ONLY = ("gap_measure",)
#: Sphere weights in one unit of ``force_unit``, and sphere radii in one unit of ``moment_unit`` (none: no bending).
WEIGHT_UNITS = {"sphere": 1.0, "robot": float(robot.N_SPHERES)}
LENGTH_UNITS = {"radius": 1.0, "diameter": 2.0, "none": float("inf")}


@dataclass(frozen=True)
class Model:
    """The model's reading of the paper where the paper is silent; the defaults are today's adopted ones.

    Each field is one choice, its values listed in ``READINGS``; a scenario
    file sets them in ``[model]``, the scenario command with ``--model
    KEY=VALUE``. ``docs/fidelity.md`` scores each reading against the
    paper's section 4, and ``docs/model.md`` ("The readings") gives the
    evidence for the defaults.

    Attributes:
        force_unit: the weight in which ``sensed_force`` is compared with
            F: ``sphere`` (one sphere's weight, the paper's FEM unit) or
            ``robot`` (a robot's: 3 sphere weights). ``sensed_force`` in the
            outputs stays in sphere weights.
        moment_unit: the length by which bending moments enter ``sensed_force``: ``radius`` (weight x
            sphere radius) or ``diameter``; ``none`` leaves bending out (an ablation, not a reading).
        moment_about: where an arm's bending moment is taken: at the
            robot's ``center`` or at the ``sphere``'s center.
        axial: ``magnitude`` (|axial|) or ``signed`` (tension positive; the
            mean floored at 0) in ``sensed_force``.
        sensed_at: which connections ``sensed_force`` averages: the
            robot's ``arms`` or its spheres' ``bonds`` (``core.sensing``).
        reversal: Algorithm 1's "the next step would reverse the last":
            ``progress`` (no flip gets closer to the goal than the robot's
            best by the margin, or the best returns to a pose it has been
            in) or ``undo`` (only the latter: the best next flip, closer or
            not, returns it to a pose it has been in). It applies to
            ``lookahead``, ``greedy`` and ``search`` (which also stops when
            its search reaches nothing closer), not ``naive``.
        recruit_contacts: which structure zones a climber asks for
            recruitment: the one each sphere touches most closely
            (``nearest``) or ``all`` it touches.
        bond_contacts: what a joining robot bonds to: ``all`` a sphere
            touches, or only the ``nearest``; a sphere's other contacts
            then rest unbonded and carry no load (the FEM has no contact).
        policy: the flip choice (``core.policy``).
        measure: the robot's distance to the goal: its ``sphere`` nearest
            the goal, or its ``center``.
        gap_measure: what a bridge's gap spans: the edge cylinders'
            ``axes`` (the default: the faces are then ``gap - 2 r`` apart;
            the paper measures "to sphere centers", and a sphere resting on
            an edge's top sits over its axis) or their facing ``faces``
            (the gap a robot must span; the default before 0.2).
        recruit_rule: the recruit value from the sensed force: ``paper`` (Algorithm 2) or a rule
            registered in ``core.registry.RECRUITMENT_RULES`` (the flip choice: ``POLICIES``).
        hang: whether a flip whose path touches nothing may end with the robot hanging from its
            pivot sphere (``allowed``), or every flip must end when another sphere touches
            something (``forbidden``: the paper's "until another sphere touches", read literally).
        joints: the pivot joints a robot uses: both per sphere (``2dof``, roll and hinge) or the
            hinge alone (``hinge``, roll locked: the firmware's one-joint robot).
        perch: whether a flip may end with the robot astride one sphere of the structure (two or
            more of its spheres touching that one sphere and nothing else: ``allowed``), or such
            a flip is not taken (``forbidden``; ``core.policy.candidates``).
        env_nodes: where an environment contact's node tetrahedron sits: at the contact point on
            the ``surface``, or ``inside`` the environment, one sphere radius below the surface
            (the sphere's center mirrored through the contact; the paper: "inside the
            environment at the location of each environmental contact").
        tet_orient: the one orientation all node tetrahedra share: on alternate corners of a
            world-aligned ``cube``, or ``upright`` (one vertex straight up, one edge of the
            base along x).
        flip_budget: the flip budget of one robot (``GaitParams.max_flips``); it stops with
            ``budget`` after that many flips.
        margin: the progress rule's margin, in sphere radii (``GaitParams.margin``): how much
            closer a flip must bring the robot to count as progress (the ``progress`` stop
            rule, and whether the look-ahead looks a second flip ahead).
        tet_radius: the node tetrahedra's circumradius, in sphere radii (``TrussParams``).
        lateral: half the width of a ledge's spawn band (a chain's, a cantilever's, a
            bridge's), in sphere radii: a robot starts at y ~ U(-lateral, lateral).
    """

    force_unit: str = DEFAULTS["force_unit"]
    moment_unit: str = DEFAULTS["moment_unit"]
    moment_about: str = DEFAULTS["moment_about"]
    axial: str = DEFAULTS["axial"]
    sensed_at: str = DEFAULTS["sensed_at"]
    reversal: str = DEFAULTS["reversal"]
    recruit_contacts: str = DEFAULTS["recruit_contacts"]
    bond_contacts: str = DEFAULTS["bond_contacts"]
    policy: str = DEFAULTS["policy"]
    measure: str = DEFAULTS["measure"]
    gap_measure: str = DEFAULTS["gap_measure"]
    recruit_rule: str = DEFAULTS["recruit_rule"]
    hang: str = DEFAULTS["hang"]
    joints: str = DEFAULTS["joints"]
    perch: str = DEFAULTS["perch"]
    env_nodes: str = DEFAULTS["env_nodes"]
    tet_orient: str = DEFAULTS["tet_orient"]
    flip_budget: int = DEFAULTS["flip_budget"]
    margin: float = DEFAULTS["margin"]
    tet_radius: float = DEFAULTS["tet_radius"]
    lateral: float = DEFAULTS["lateral"]

    def __post_init__(self):
        for name, allowed in READINGS.items():
            choice(getattr(self, name), allowed, f"model.{name}", error=ScenarioError)
        for name in PARAMETERS:
            object.__setattr__(self, name, parameter(name, getattr(self, name)))

    @property
    def weight_unit(self) -> float:
        """Sphere weights per unit of ``force_unit`` (what ``sensed_force`` is divided by before F)."""
        return WEIGHT_UNITS[self.force_unit]

    @property
    def length_unit(self) -> float:
        """Sphere radii per unit of ``moment_unit``."""
        return LENGTH_UNITS[self.moment_unit]

    def changed(self) -> dict[str, str]:
        """The readings that differ from the defaults, by name (empty for the defaults)."""
        return {k: getattr(self, k) for k in KEYS if getattr(self, k) != DEFAULTS[k]}

    def recorded(self, bridge: bool = True) -> dict[str, str]:
        """The readings a record names: those that differ from ``RECORD_BASE`` (a bridge's only if ``bridge``)."""
        return {k: getattr(self, k) for k in KEYS
                if getattr(self, k) != RECORD_BASE[k] and (bridge or k not in BRIDGE_ONLY)}

    def gait(self, **kw) -> "GaitParams":
        """``GaitParams`` with this model's climb readings and parameters (``kw`` sets the rest)."""
        return GaitParams(**{"policy": self.policy, "measure": self.measure, "reversal": self.reversal,
                             "hang": self.hang == "allowed", "perch": self.perch == "allowed",
                             "joints": self.joints, "max_flips": self.flip_budget, "margin": self.margin, **kw})


def parameter(name: str, value):
    """``value`` as model parameter ``name`` (``PARAMETERS``): an int or a float within its bounds.

    Raises:
        ScenarioError: not a number, or out of bounds (one line, naming the key).
    """
    _, lo, hi, integral = PARAMETERS[name]
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            pass
    if integral:
        return integer(value, f"model.{name}", lo=lo, hi=hi, error=ScenarioError)
    return number(value, f"model.{name}", lo=lo, hi=hi, error=ScenarioError)


def parse_readings(items) -> dict[str, str]:
    """``["KEY=VALUE", ...]`` (the command line's ``--model``) as a dict, checked (a parameter's as a number)."""
    out = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key, value = key.strip(), value.strip()
        if not sep or key not in KEYS:
            raise ScenarioError(f"--model takes KEY=VALUE with KEY one of {', '.join(KEYS)}, got {item!r}")
        if key in PARAMETERS:
            value = parameter(key, value)
        else:
            choice(value, READINGS[key], f"model.{key}", error=ScenarioError)
        if out.setdefault(key, value) != value:
            raise ScenarioError(f"--model {key} is given twice, as {out[key]} and {value}: give one")
    return out


@dataclass(frozen=True)
class GaitParams:
    """How a robot chooses its flips, and how they are predicted. Defaults are the adopted policy.

    Attributes:
        policy: ``lookahead``, ``greedy``, ``naive`` or ``search`` (``core.policy``).
        joints: ``2dof`` (roll and hinge) or ``hinge`` (roll locked: the 1-DOF baseline).
        directions: joint-space directions tried per pivot (2dof), integer >= 2.
        max_angle: longest flip, radians of joint-space travel.
        sample_angle: path sampling step, radians (the contact is bisected below it).
        margin: the progress rule's margin, in sphere radii (``policy.progresses``).
        contact_tol: gap that counts as touching, in sphere radii.
        beam: candidates given a second flip by the look-ahead.
        search_nodes: poses the ``search`` policy expands.
        hang: whether a path that touches nothing may end where the robot hangs.
        lazy: look a second flip ahead only when no single flip makes progress.
        measure: ``sphere`` (the sphere nearest the goal) or ``center``: the robot's distance.
        max_flips: the flip budget of one robot.
        perch: whether a flip may end with the robot astride one sphere of the structure
            (``Model.perch``; ``core.policy.candidates``).
        reversal: when a robot stops by reversal (``Model.reversal``, ``policy.choose``); the
            default is the model's, read once from ``DEFAULTS``.
    """

    policy: str = DEFAULTS["policy"]
    joints: str = DEFAULTS["joints"]
    directions: int = 16
    max_angle: float = 1.2 * np.pi
    sample_angle: float = np.radians(6.0)
    margin: float = DEFAULTS["margin"]
    contact_tol: float = 1e-3
    beam: int = 4
    search_nodes: int = 40
    hang: bool = DEFAULTS["hang"] == "allowed"
    perch: bool = DEFAULTS["perch"] == "allowed"
    lazy: bool = True
    measure: str = DEFAULTS["measure"]
    max_flips: int = DEFAULTS["flip_budget"]
    reversal: str = DEFAULTS["reversal"]

    def __post_init__(self):
        choice(self.policy, POLICIES, "policy")
        choice(self.reversal, READINGS["reversal"], "reversal")
        choice(self.joints, JOINTS, "joints")
        choice(self.measure, MEASURES, "measure")
        integer(self.directions, "directions", lo=2)
        for name in ("max_angle", "sample_angle", "margin", "contact_tol"):
            number(getattr(self, name), name, lo=0.0, lo_open=True)
        for name in ("beam", "search_nodes", "max_flips"):
            integer(getattr(self, name), name, lo=1)

    def joint_dirs(self) -> np.ndarray:
        """Candidate directions (m, 2) in (d roll, d hinge) (a read-only array, shared)."""
        return _joint_dirs(self.joints, int(self.directions))


@lru_cache(maxsize=None)
def _joint_dirs(joints: str, directions: int) -> np.ndarray:
    if joints == "hinge":
        out = np.array([[0.0, 1.0], [0.0, -1.0]])
    else:
        phi = 2 * np.pi * np.arange(directions) / directions
        out = np.stack([np.sin(phi), np.cos(phi)], axis=1)
    out.flags.writeable = False
    return out
