"""A mutation check of the definitions the results rest on: each mutant below must make its tests fail.

Every mutant is one realistic mistake in one place: a file of the package, an
exact piece of its source, and what that piece becomes. For each, the package
is copied to a temporary folder, the piece replaced (it must occur exactly
once), and the mutant's fast tests (``tests/test_definitions*.py``,
``tests/test_crowd_rules.py`` and a few other engine-free files) run in a
subprocess with the copy first on ``sys.path``; the tests must fail. The
unchanged copy must pass them, so a kill is the mutant's doing.

``EQUIVALENT`` lists the mutants considered and left out because no test can
tell them from the code (each with the reason); they are not run and not
counted, but their pieces must still be found, so the list keeps up with the
code. Run as a script (``python tests/test_mutants.py``) it prints every
mutant's fate, the score and the wall time.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "rb_bullet"

DEF = "tests/test_definitions.py"
ANA = "tests/test_definitions_analysis.py"
MEDIA = "tests/test_definitions_media.py"
REC = "tests/test_recruitment.py"
CROWD = "tests/test_crowd_rules.py"
CCORE = "tests/test_crowd_core.py"
#: The tests run against the mutants of each file.
TESTS = {
    "core/recruitment.py": (DEF, REC),
    "core/layout.py": (DEF,),
    "experiments/analysis.py": (ANA,),
    "experiments/table1.py": (ANA,),
    "media/gltf.py": (MEDIA,),
    "media/colors.py": (MEDIA,),
    "sim/loop.py": (CROWD,),
    "core/crowd.py": (CROWD, CCORE),
    "core/join.py": (DEF,),
}

#: (file under rb_bullet/, exact source piece, what it becomes).
MUTANTS = [
    # -- the recruit value
    ("core/recruitment.py", "out[mid] = np.minimum(np.floor(np.power(float(B), x[mid])), J)",
     "out[mid] = np.floor(np.power(float(B), x[mid]))"),                       # no cap in the middle band
    ("core/recruitment.py", "mid = (x >= 0.0) & ~above", "mid = (x > 0.0) & ~above"),   # 0 at F
    ("core/recruitment.py", "np.floor(np.power(", "np.round(np.power("),
    ("core/recruitment.py", "x = force / F - 1.0", "x = force / F"),
    ("core/recruitment.py", "out[above] = J", "out[above] = J - 1"),
    ("core/recruitment.py", "above = x > x_cap", "above = x > np.inf"),                # no overflow guard
    # -- propagation (Algorithm 2)
    ("core/recruitment.py", "new = np.unique(new[~assigned[new]])", "new = np.unique(new)"),
    ("core/recruitment.py", "for j in range(N_SPHERES) if i != j", "for j in range(N_SPHERES) if i < j"),
    ("core/recruitment.py", "src = np.concatenate([zone_bonds[:, 0], zone_bonds[:, 1], intra_src])",
     "src = np.concatenate([zone_bonds[:, 0], zone_bonds[:, 0], intra_src])"),   # bonds carry one way
    ("core/recruitment.py", "for lv in groups if lv <= level", "for lv in groups if lv < level"),
    ("core/recruitment.py", "r_zone = np.repeat(r, N_SPHERES)", "r_zone = np.tile(r, N_SPHERES)"),
    ("core/recruitment.py", "while level >= 1:", "while level >= 2:"),
    ("core/recruitment.py", "base = np.arange(n_robots, dtype=np.int64) * N_SPHERES",
     "base = np.arange(n_robots, dtype=np.int64)"),
    ("core/recruitment.py", "values[robot, sphere] >= 1 for", "values[robot, sphere] > 1 for"),
    ("core/recruitment.py", "np.nonzero(values >= 1)", "np.nonzero(values > 1)"),
    # -- the metrics
    ("core/layout.py", "return float(spheres.reshape(-1, 3)[:, 2].max())",
     "return float(spheres.mean(axis=1)[:, 2].max())"),                        # height of robot centers
    ("core/layout.py", "return float(spheres.reshape(-1, 3)[:, 2].max())",
     "return float(spheres.reshape(-1, 3)[:, 2].max() + robot.SPHERE_RADIUS)"),                  # the spheres' tops
    ("core/layout.py", "return float(max(0.0, -spheres.reshape(-1, 3)[:, 2].min()))",
     "return float(-spheres.reshape(-1, 3)[:, 2].min())"),
    ("core/layout.py", "return float(max(0.0, -spheres.reshape(-1, 3)[:, 2].min()))",
     "return float(max(0.0, -spheres.mean(axis=1)[:, 2].min()))"),
    ("core/layout.py", "return float(max(0.0, spheres.reshape(-1, 3)[:, 0].max() - lay.edges[0]))",
     "return float(spheres.reshape(-1, 3)[:, 0].max() - lay.edges[0])"),
    ("core/layout.py", "return float(max(0.0, spheres.reshape(-1, 3)[:, 0].max() - lay.edges[0]))",
     "return float(max(0.0, spheres.mean(axis=1)[:, 0].max() - lay.edges[0]))"),
    ("core/layout.py", "return float(max(0.0, spheres.reshape(-1, 3)[:, 0].max() - lay.edges[0]))",
     "return float(max(0.0, abs(spheres.reshape(-1, 3)[:, 0]).max() - lay.edges[0]))"),
    ("core/layout.py", "left, right = spheres[sides == 0].reshape(-1, 3), spheres[sides == 1].reshape(-1, 3)",
     "left, right = spheres[sides == 1].reshape(-1, 3), spheres[sides == 0].reshape(-1, 3)"),
    ("core/layout.py", "reach_r = lay.edges[1] - right[:, 0].min()", "reach_r = right[:, 0].min() - lay.edges[1]"),
    ("core/layout.py", "reach_l = left[:, 0].max() - lay.edges[0]", "reach_l = left[:, 0].max() - lay.edges[1]"),
    ("core/layout.py", "return float(max(0.0, reach_l, reach_r))", "return float(max(reach_l, reach_r))"),
    ("core/layout.py", "return float(max(0.0, reach_l, reach_r))", "return float(max(0.0, reach_l))"),
    ("core/layout.py", "sides = np.zeros(len(spheres), dtype=int) if sides is None",
     "sides = np.arange(len(spheres)) % 2 if sides is None"),
    # -- the join's row and recruitment
    ("core/join.py", 'metric_value(sc, lay, st.spheres, [r["side"] for r in res.robot_info])',
     "metric_value(sc, lay, st.spheres)"),                                      # bridge sides forgotten
    ("core/join.py", "res.fem.sensed_force / sc.model.weight_unit", "res.fem.sensed_force"),   # force unit forgotten
    ("core/join.py", "p.F, p.B, p.J)", "p.B, p.F, p.J)"),                      # F and B swapped
    ("core/join.py", "[(b.a, b.b) for b in st.robot_bonds()]", "[]"),
    # -- the bridge's crossing
    ("core/layout.py", "sign * point[0] > 0", "sign * point[0] >= 0"),
    ("core/layout.py", "sign * point[0] > 0 and point[2] >= -0.5 * lay.radius",
     "sign * point[0] > 0 and point[2] > -0.5 * lay.radius"),
    ("core/layout.py", "sign * point[0] > 0 and point[2] >= -0.5 * lay.radius",
     "sign * point[0] > 0 and point[2] >= -0.5"),
    ("core/layout.py", "sign = 1.0 if side == 0 else -1.0\n    for _, partner",
     "sign = -1.0 if side == 0 else 1.0\n    for _, partner"),
    ("core/layout.py", 'if partner == "env" and sign', "if sign"),
    # -- the stall and the support
    ("experiments/analysis.py", "future_max - v < tol", "future_max - v <= tol"),
    ("experiments/analysis.py", "future_max = np.maximum.accumulate(v[::-1])[::-1]",
     "future_max = np.maximum.accumulate(v)"),
    ("experiments/analysis.py", "future_max = np.maximum.accumulate(v[::-1])[::-1]",
     "future_max = np.full_like(v, v[-1])"),
    ("experiments/analysis.py", "return int(ok_[0]) + 1", "return int(ok_[0])"),
    ("experiments/analysis.py", "STALL_TOL = 2.0 ", "STALL_TOL = 1.0 "),
    ("experiments/analysis.py", "behind = pts[pts[:, 0] < 0.0]", "behind = pts[pts[:, 0] <= 0.0]"),
    ("experiments/analysis.py", "behind[:, 2].max() - ledge_top - 1.0", "behind[:, 2].max() - ledge_top"),
    ("experiments/analysis.py", "float(max(0.0, behind[:, 2].max() - ledge_top - 1.0))",
     "float(behind[:, 2].max() - ledge_top - 1.0)"),
    # -- the profile (the shape claims)
    ("experiments/analysis.py", "z = z[z <= z_limit] if not from_top", "z = z[z < z_limit] if not from_top"),
    ("experiments/analysis.py", "sign = 1.0 if from_top else -1.0", "sign = 1.0"),
    ("experiments/analysis.py", "tot = sum(np.sum(np.abs(z[None, :] - h[:, None]) <= band",
     "tot = sum(np.sum(np.abs(z[None, :] - h[:, None]) < band"),
    ("experiments/analysis.py", "per.append(np.sum(np.abs(z[None, :] - h[:, None]) <= band",
     "per.append(np.sum(np.abs(z[None, :] - h[:, None]) < band"),
    ("experiments/analysis.py", "ext, base = (max(tops), min(bottoms)) if from_top",
     "ext, base = (max(tops), max(bottoms)) if from_top"),
    ("experiments/analysis.py", "return np.arange(m) * step, tot, float(min(reach))",
     "return np.arange(m) * step, tot, float(max(reach))"),
    # -- the fits
    ("experiments/analysis.py", "keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)",
     "keep = np.isfinite(x) & np.isfinite(y)"),
    ("experiments/analysis.py", '"r2": r_squared(y, p * x + c)',
     '"r2": r_squared(np.exp(y), np.exp(p * x + c))'),                          # R^2 in linear space
    ("experiments/analysis.py", 'return {"a": float(np.exp(c)), "p"', 'return {"a": float(c), "p"'),
    ("experiments/analysis.py", "ss_tot = float(np.sum((y - np.mean(y)) ** 2))", "ss_tot = float(np.sum(y ** 2))"),
    ("experiments/analysis.py", "c = float(np.mean(ly - p * lx))", "c = float(np.median(ly - p * lx))"),
    ("experiments/analysis.py", "keep = np.isfinite(x) & np.isfinite(y)", "keep = np.isfinite(y)"),
    ("experiments/analysis.py", "keep = (d >= 1.0) & (d <= d_common)", "keep = (d > 0.0) & (d <= d_common)"),
    ("experiments/analysis.py", "keep = (d >= 1.0) & (d <= d_common)", "keep = (d >= 1.0) & (d < d_common)"),
    ("experiments/analysis.py", "if keep.sum() < 4:", "if keep.sum() < 3:"),
    ("experiments/analysis.py", "out[i, len(s):] = s[-1]", "out[i, len(s):] = np.nan"),
    ("experiments/analysis.py", "np.nanstd(a, axis=0, ddof=1)", "np.nanstd(a, axis=0, ddof=0)"),
    # -- Table 1's Weibull fit and success rate
    ("experiments/table1.py", "median = s * math.log(2.0) ** (1.0 / c)", "median = s * math.log(2.0) ** c"),
    ("experiments/table1.py", "gamma(1 + 1 / c) ** 2)", "gamma(1 + 1 / c))"),
    ("experiments/table1.py", "stats.CensoredData(uncensored=x, right=cens)",
     "stats.CensoredData(uncensored=np.concatenate([x, cens]))"),              # censored runs as crossings
    ("experiments/table1.py", "stats.CensoredData(uncensored=x, right=cens)",
     "stats.CensoredData(uncensored=x)"),                                        # censored runs dropped
    ("experiments/table1.py", "stats.weibull_min.fit(data, floc=0)", "stats.weibull_min.fit(data)"),
    ('experiments/table1.py', '"sd": float(math.sqrt(max(var, 0.0)))', '"sd": float(var)'),
    ("experiments/table1.py", 'r["robots_to_cross"] < SUCCESS_BELOW', 'r["robots_to_cross"] <= SUCCESS_BELOW'),
    ("experiments/table1.py", '"success_rate": success / n if n', '"success_rate": success / len(crossed) if n'),
    # -- colors
    ("media/gltf.py", "** 2.4)", "** 2.2)"),
    ("media/gltf.py", "c <= 0.04045", "c <= 0.04"),
    ("media/gltf.py", "c / 12.92", "c / 12.0"),
    ("media/gltf.py", "((c + 0.055) / 1.055)", "(c / 1.055)"),
    ("media/colors.py", "lut[int(round(t * 255))]", "lut[int(t * 255)]"),
    ("media/colors.py", "if not value > 0:", "if value < 0:"),
    ("media/colors.py", "min(float(value) / vmax, 1.0)", "float(value) / vmax"),
    # -- several robots at once
    ("sim/loop.py", "if a.waited <= self.crowd.wait_limit:", "if False:"),    # a blocked robot never waits
    ("sim/loop.py", "if a.waited <= self.crowd.wait_limit:", "if a.waited < self.crowd.wait_limit:"),
    ("sim/loop.py", "a.hold, a.planned = self.crowd.wait_steps,", "a.hold, a.planned = self.crowd.wait_steps - 1,"),
    ("sim/loop.py", "if a.waited == 0:", "if a.waited >= 0:"),
    ("sim/loop.py", "        a.waited = 0\n", ""),
    ("sim/loop.py", "if a.planned is not None and a.planned[1] == joined:", "if a.planned is not None:"),
    ("sim/loop.py", "        a.planned = None\n", ""),
    ("sim/loop.py", "a.hold = max(0, a.hold - 1)", "a.hold = a.hold - 1"),
    ("sim/loop.py", "touches_far(c.contacts(), self.lay, a.side)", "touches_far(c.contacts(), self.lay, 0)"),
    ("core/crowd.py", "closer = (d[1:] < clearance) & (d[1:] < d[:1] - 1e-9)", "closer = d[1:] < clearance"),
    ("core/crowd.py", "closer = (d[1:] < clearance)", "closer = (d[1:] <= clearance)"),
    ("core/crowd.py", "axis=-1).min(-1) - DIAM", "axis=-1).min(-1) - robot.SPHERE_RADIUS"),
    ("core/crowd.py", "share = weight / len(partners)", "share = weight"),
    ("core/crowd.py", "loads[p[0], p[1], 2] -= share", "loads[p[0], p[1], 2] += share"),
]

#: Mutants no test can tell from the code, with the reason; not run, not counted.
EQUIVALENT = [
    ("core/recruitment.py", "x_cap = math.log(J) / math.log(B) + 1.0", "x_cap = math.log(J) / math.log(B)",
     "past log_B(J) the middle band's min(., J) gives J too: the cut only keeps the power from overflowing. "
     "(At the one float x = log_B(J) itself B**x rounds just below J, 4.999999999999998 for B 3, J 5, so the "
     "code gives J - 1 where the mutant, and exact arithmetic, give J; no test pins a rounding error.)"),
    ("core/recruitment.py", "above = x > x_cap", "above = x >= x_cap",
     "at x = x_cap both branches give J (B**x_cap = B J > J)"),
    ("core/recruitment.py", "if n_zones == 0 or r.max() == 0:", "if n_zones == 0:",
     "with no source the level loop assigns nothing: all zeros either way (a shortcut)"),
    ("core/recruitment.py", "src = np.flatnonzero(r_zone > 0)", "src = np.flatnonzero(r_zone >= 0)",
     "level-0 sources are never reached: the level loop stops at 1"),
    ("core/recruitment.py", "for j in range(N_SPHERES) if i != j", "for j in range(N_SPHERES)",
     "a zone's edge to itself only reaches a zone already assigned"),
    ("experiments/analysis.py", "c = float(np.mean(ly - p * lx))", "c = float(np.mean(ly) - p * np.mean(lx))",
     "the same number (the mean is linear)"),
    ("core/join.py", '"max_recruit": int(np.max(zones))', '"max_recruit": int(np.max(rv))',
     "the largest zone value is the largest recruit value: values only fall from their source"),
]


def _copy(dest: Path) -> Path:
    """The package copied to ``dest/rb_bullet`` (the data folders linked beside it, as in a checkout)."""
    shutil.copytree(PKG, dest / "rb_bullet", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("urdf", "scenarios"):
        os.symlink(ROOT / name, dest / name)
    return dest


def _mutate(root: Path, file: str, old: str, new: str) -> None:
    path = root / "rb_bullet" / file
    text = path.read_text(encoding="utf-8")
    n = text.count(old)
    assert n == 1, f"{file}: {old!r} found {n} times, not once"
    path.write_text(text.replace(old, new), encoding="utf-8")


#: Runs pytest with the copy's package imported first; exit 3 when it would not be the copy's. ``-n 0``: in
#: this process, not in pytest-xdist's workers (the addopts' ``-n auto``), which would not import the copy.
_BOOT = """
import os, sys
root = sys.argv[1]
sys.path.insert(0, root)
import rb_bullet
if not os.path.realpath(rb_bullet.__file__).startswith(os.path.realpath(root) + os.sep):
    sys.exit(3)
import pytest
sys.exit(pytest.main(["-x", "-q", "-n", "0", "-p", "no:cacheprovider", *sys.argv[2:]]))
"""


def _run(root: Path, tests, timeout: float = 300.0) -> tuple[int, str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    try:
        p = subprocess.run([sys.executable, "-c", _BOOT, str(root), *tests], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "timed out"
    return p.returncode, p.stdout[-2000:] + p.stderr[-2000:]


def _fate(mutant) -> tuple[int, str]:
    file, old, new = mutant
    with tempfile.TemporaryDirectory(prefix="rb_mutant_") as d:
        root = _copy(Path(d))
        _mutate(root, file, old, new)
        return _run(root, TESTS[file])


def run_all(workers: int = 2) -> list[tuple[tuple, int, str]]:
    """Every mutant's (mutant, exit status, output tail); status 1 is killed (its tests failed)."""
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return [(m, rc, out) for m, (rc, out) in zip(MUTANTS, ex.map(_fate, MUTANTS))]


def test_every_piece_is_found_once():
    for file, old, *_ in MUTANTS + EQUIVALENT:
        assert file in TESTS, file
        n = (PKG / file).read_text(encoding="utf-8").count(old)
        assert n == 1, f"{file}: {old!r} found {n} times, not once (update the mutant)"
    assert len(set(MUTANTS)) == len(MUTANTS)


def test_unchanged_copy_passes_its_tests(tmp_path):
    root = _copy(tmp_path)
    tests = sorted({t for ts in TESTS.values() for t in ts})
    rc, out = _run(root, tests)
    assert rc == 0, out


@pytest.mark.slow
def test_every_mutant_is_killed():
    fates = run_all(workers=min(2, os.cpu_count() or 1))
    survivors = [f"{m[0]}: {m[1]!r} -> {m[2]!r}" for m, rc, _ in fates if rc == 0]
    odd = [f"{m[0]}: {m[1]!r} -> {m[2]!r} (exit {rc}): {out[-300:]}" for m, rc, out in fates if rc not in (0, 1)]
    killed = len(fates) - len(survivors)
    assert not odd, "mutants that broke the run rather than failing a test:\n" + "\n".join(odd)
    assert killed >= 0.95 * len(fates), f"{killed}/{len(fates)} killed; survivors:\n" + "\n".join(survivors)
    assert not survivors, "survivors (kill them, or list them in EQUIVALENT with the reason):\n" + "\n".join(
        survivors)


if __name__ == "__main__":
    t0 = time.perf_counter()
    fates = run_all(workers=int(sys.argv[1]) if len(sys.argv) > 1 else 2)
    wall = time.perf_counter() - t0
    for (file, old, new), rc, _ in fates:
        fate = {0: "SURVIVED", 1: "killed"}.get(rc, f"exit {rc}")
        print(f"{fate:9} {file}: {old.strip()!r} -> {new.strip()!r}")
    killed = sum(rc != 0 for _, rc, _ in fates)
    print(f"{killed}/{len(fates)} killed, {len(EQUIVALENT)} equivalent left out; {wall:.1f} s wall")
