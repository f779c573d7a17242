"""Sweeps, their records, the analysis, Table 1 and the tools that read them.

Stable grids and run ids, one record per run whatever the executor
(serial, local processes, a Dask cluster), resumable without rewriting, errors
recorded without losing other runs; the censored Weibull fit; figures from
records; one-line errors with exit status 2. Tiny runs (towers of 3 robots).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.core.config import ScenarioError
from rb_bullet.experiments import analysis as an
from rb_bullet.experiments import sweep, table1

ROOT = Path(__file__).resolve().parent.parent
# the tools import the package, installed with pip; from a checkout that is not, they find it here
TOOLS_ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))

TINY = dict(scenario="tower", seeds=2, robots=3, F=[1.0, 5.0])


def _strip(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k not in ("wall_s", "cpu_s")}   # the times differ run to run


def _by_id(records):
    return {r["run_id"]: _strip(r) for r in records}


@pytest.fixture(scope="module")
def serial_records(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    store = sweep.RecordStore(out)
    rep = sweep.execute(sweep.grid(**TINY), sweep.SerialExecutor(), store)
    assert (rep.ran, rep.errors, rep.lost) == (4, 0, 0)
    return store.collect()


# -- grids and ids ------------------------------------------------------------------------------------------

def test_grid_ids_are_stable_and_distinct():
    specs = sweep.grid(**TINY)
    assert [(s.seed, s.F) for s in specs] == [(0, 1.0), (0, 5.0), (1, 1.0), (1, 5.0)]  # seed-major
    assert [s.run_id for s in specs] == [s.run_id for s in sweep.grid(**TINY)]
    assert len({s.run_id for s in specs}) == 4
    # the id is a function of the spec's canonical form only: pinned, so stored sweeps stay resumable
    adopted = (("moment_unit", "diameter"), ("reversal", "undo"))   # the defaults beyond the record base
    assert specs[0].model == adopted and specs[0].run_id == "6c4ab78ca1ac"
    assert sweep.RunSpec("tower", 3, 0, 1, 3, 5, model=adopted).run_id == specs[0].run_id  # 1 == 1.0
    assert sweep.RunSpec("tower", 4, 0, 1.0, 3.0, 5, model=adopted).run_id != specs[0].run_id
    # a run of the record base keeps the id it had before the defaults changed
    assert sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5).run_id == "605dd581487e"


def test_active_runs_have_their_own_ids_and_fields(tmp_path):
    """``--active K`` cells: ids apart from the paper's loop (whose ids stay), records with the crowd's fields."""
    plain, = sweep.grid("tower", 1, robots=3)
    one, two = sweep.grid("tower", 1, robots=3, active=[1, 2])
    assert plain.active is None and plain.run_id == sweep.RunSpec("tower", 3, 0, 10.0, 3.0, 5, model=plain.model).run_id
    assert len({plain.run_id, one.run_id, two.run_id}) == 3 and (one.active, two.active) == (1, 2)
    recs = {r["active"]: r for r in map(sweep.run_one, (one, two))}
    old = sweep.run_one(plain)
    assert all(r["error"] is None and r["joined"] == 3 for r in (*recs.values(), old))
    assert "active" not in old and "sim_time" not in old
    assert recs[2]["sim_time"] > 0 and isinstance(recs[2]["waits"], int)
    # one robot at a time through the crowd loop: the paper's loop, step for step
    assert recs[1]["sim_steps"] == old["sim_steps"] and recs[1]["spheres"] == old["spheres"]
    assert recs[1]["sim_time"] == pytest.approx(old["sim_steps"] / 15.0)
    assert sweep.preset("tower-F", 1, active=4)[0].active == 4



def test_bond_strength_and_active_load_are_axes(tmp_path):
    """Bond strength and the active load as sweep axes: their own ids, the fall's fields, the old ids kept."""
    plain, = sweep.grid("tower", 1, robots=4)
    weak, strong = sweep.grid("tower", 1, robots=4, bond_strength=[1e-3, 1e9])
    assert (weak.bond_strength, strong.bond_strength) == (1e-3, 1e9) and plain.bond_strength is None
    assert len({plain.run_id, weak.run_id, strong.run_id}) == 3
    # an unset axis leaves the id as it was before the axis existed (pinned above)
    assert sweep.RunSpec("tower", 3, 0, 1.0, 3.0, 5, bond_strength=None, active_load=None).run_id == "605dd581487e"
    recs = [sweep.run_one(s) for s in (weak, strong, plain)]
    assert all(r["error"] is None for r in recs)
    w, s, p = recs
    # a bond weaker than any stress breaks at once: every robot falls; one too strong to break keeps the run
    assert w["bonds_broken"] > 0 and w["robots_lost"] == 4 and w["joined"] == 0
    assert s["bonds_broken"] == 0 and s["robots_lost"] == 0 and s["spheres"] == p["spheres"]
    assert s["max_bond_stress"] > 0 and "bonds_broken" not in p
    lo, hi = sweep.grid("tower", 1, robots=3, active=2, active_load=["contacts", "none"])
    assert lo.run_id != hi.run_id and (lo.active_load, hi.active_load) == ("contacts", "none")
    with pytest.raises(ValueError, match="active_load"):
        sweep.grid("tower", 1, robots=3, active=2, active_load="moon")

def test_grid_scale_and_presets():
    assert [s.F for s in sweep.grid("tower", 1, F=[2.0, 4.0], scale=2.5)] == [5.0, 10.0]
    t = sweep.preset("table1", 2)
    assert len(t) == 21 * 2 and all(s.scenario == "bridge" and s.robots == 200 for s in t)
    paper = {(r["F"], r["B"], r["J"]) for r in table1.read_paper()}
    assert paper == set(sweep.TABLE1_ROWS)
    # B and J families share their B=3 / J=5 cells with the F family: the same run ids
    assert {s.run_id for s in sweep.preset("tower-B", 1)} & {s.run_id for s in sweep.preset("tower-F", 1)}


@pytest.mark.parametrize("kw, match", [
    (dict(scenario="nope", seeds=1), "unknown scenario"),
    (dict(scenario="tower", seeds=1, F=[0.0]), "F must be > 0"),
    (dict(scenario="tower", seeds=1, B=[1.0]), "B must be > 1"),
    (dict(scenario="tower", seeds=1, J=[0]), "J must be"),
    (dict(scenario="tower", seeds=-1), "seeds must be >= 0"),
    (dict(scenario="tower", seeds=1, gap=[20.0]), "bridge only"),
])
def test_grid_rejects_bad_values(kw, match):
    with pytest.raises(ScenarioError, match=match):
        sweep.grid(**kw)


# -- records and executors ----------------------------------------------------------------------------------

def test_record_is_tidy(serial_records):
    r = serial_records[0]
    for k in ("run_id", "scenario", "seed", "robots", "F", "B", "J", "gap", "n_robots", "joined", "peak_stress",
              "max_sensed_force", "metric", "value", "height", "sim_steps", "wall_s", "version", "error"):
        assert k in r
    assert r["error"] is None and r["metric"] == "height" and r["value"] == r["height"]
    assert r["growth"]["n"] == [1, 2, 3] and len(r["growth"]["value"]) == 3 == len(r["growth"]["peak_stress"])
    assert np.asarray(r["spheres"]).shape == (3 * r["joined"], 3)
    assert max(p[2] for p in r["spheres"]) == pytest.approx(r["height"], abs=0.01)


def test_process_pool_gives_equal_records(serial_records, tmp_path):
    store = sweep.RecordStore(tmp_path)
    with sweep.local_executor(2) as ex:
        rep = sweep.execute(sweep.grid(**TINY), ex, store)
    assert rep.ran == 4
    assert _by_id(store.collect()) == _by_id(serial_records)


def test_dask_cluster_gives_equal_records(serial_records, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        store = sweep.RecordStore(tmp_path)
        rep = sweep.execute(sweep.grid(**TINY), sweep.dask_executor(client), store)
        env = client.run(lambda: os.environ.get("OPENBLAS_NUM_THREADS"))
    assert rep.ran == 4 and set(env.values()) == {"1"}
    assert _by_id(store.collect()) == _by_id(serial_records)


CALLS: list = []


def _counting(spec):
    CALLS.append(spec.run_id)
    return sweep.run_one(spec)


def test_rerun_skips_and_never_rewrites(tmp_path):
    store = sweep.RecordStore(tmp_path)
    CALLS.clear()
    sweep.execute(sweep.grid(**TINY), sweep.SerialExecutor(), store, task=_counting)
    assert len(CALLS) == 4
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in store.dir.glob("*.json")}
    CALLS.clear()
    rep = sweep.execute(sweep.grid(**TINY), sweep.SerialExecutor(), store, task=_counting)
    assert CALLS == [] and (rep.ran, rep.skipped) == (0, 4)
    more = sweep.grid(**{**TINY, "seeds": 3})
    rep = sweep.execute(more, sweep.SerialExecutor(), store, task=_counting)
    assert len(CALLS) == 2 and (rep.ran, rep.skipped) == (2, 4)
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in store.dir.glob("*.json")}
    assert all(after[k] == v for k, v in before.items())
    # even a direct write of a finished run id is refused
    assert store.write({**store.collect()[0], "value": -1.0}) is False
    assert not list(store.dir.glob("*.tmp"))


def _fail_on_F5(spec):
    if spec.F == 5.0 and spec.seed == 0:
        raise RuntimeError("worker went away")
    return sweep.run_one(spec)


def test_failing_run_is_recorded_and_others_complete(tmp_path):
    bad = sweep.RunSpec("tower", 3, 0, -1.0, 3.0, 5)          # bypasses grid validation: raises inside the run
    rec = sweep.run_one(bad)
    assert rec["error"].startswith("ScenarioError: ") and "\n" not in rec["error"] and rec["run_id"] == bad.run_id
    store = sweep.RecordStore(tmp_path)
    specs = [bad] + sweep.grid(**TINY)
    rep = sweep.execute(specs, sweep.SerialExecutor(), store, task=_fail_on_F5)
    # the simulation's error is a record; a task the executor lost is not (a rerun retries it)
    assert (rep.ran, rep.errors, rep.lost) == (4, 1, 1)
    recs = {r["run_id"]: r for r in store.collect()}
    assert recs[bad.run_id]["error"] and sum(r["error"] is None for r in recs.values()) == 3
    rep = sweep.execute(specs, sweep.SerialExecutor(), store)
    assert (rep.ran, rep.skipped) == (1, 4)


# -- Table 1's statistics -----------------------------------------------------------------------------------

def test_weibull_censored_fit_recovers_parameters():
    from scipy import stats

    rng = np.random.default_rng(1)
    c, s = 1.8, 30.0
    x = stats.weibull_min.rvs(c, scale=s, size=4000, random_state=rng)
    cap = 40.0                                      # about 30% right-censored
    fit = table1.weibull_fit(x[x < cap], np.full(int(np.sum(x >= cap)), cap))
    assert fit["shape"] == pytest.approx(c, rel=0.06) and fit["scale"] == pytest.approx(s, rel=0.04)
    assert fit["median"] == pytest.approx(s * np.log(2) ** (1 / c), rel=0.04)
    assert table1.weibull_fit([], [200, 200]) is None
    assert table1.weibull_fit([7, 7, 7], [])["median"] == 7


def test_table1_cell_stats_success_rate():
    recs = [{"crossed": True, "robots_to_cross": 12, "n_robots": 12}, {"crossed": True, "robots_to_cross": 150,
            "n_robots": 150}, {"crossed": False, "robots_to_cross": None, "n_robots": 200}]
    st = table1.cell_stats(recs)
    assert st["success_rate"] == pytest.approx(1 / 3) and st["crossed"] == 2 and st["censored_at"] == [200]


def test_analysis_fits_and_stall():
    F = np.array([1, 2.5, 5, 10, 25.0])
    fit = an.power_fit(F, 3 * F ** 0.5)
    assert fit["p"] == pytest.approx(0.5) and fit["r2"] == pytest.approx(1.0)
    assert an.stall_n([1, 5, 9, 10, 10.5, 10.5]) == 3
    assert an.stall_n([1, 2, 3, 4, 20]) == 5



def _column(top, spacing=1.0):
    """A record whose spheres form one vertical column from z = 1 to ``top``."""
    return {"spheres": [[0.0, 0.0, float(z)] for z in np.arange(1.0, top + 1e-9, spacing)]}


def test_profile_alignments_sum_structures_as_they_say():
    short, tall = _column(11.0), _column(21.0)
    # one structure: both alignments see the same profile
    for from_top in (True, False):
        a, b = an.profile([tall], from_top=from_top, align="common"), an.profile([tall], from_top=from_top,
                                                                                   align="own")
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2] == 20.0
    # own: each from its own top, the fit stops at the shorter's length; a column counts 3 (band 1) inside
    d, c, dfit = an.profile([short, tall], align="own")
    assert dfit == 10.0 and c[5] == 6 and c[15] == 3
    # common: both at the same heights from the taller's top, so only the tall one's top 9 radii count
    # there, and the fit reaches the base
    d, c, dfit = an.profile([short, tall], align="common")
    assert dfit == 20.0 and c[5] == 3 and c[15] == 6 and d[-1] == 20.0
    # a chain from its lowest tip, the part above z_limit ignored
    hang = [{"spheres": [[0.0, 0.0, -z] for z in np.arange(1.0, top + 1e-9)]} for top in (11.0, 21.0)]
    d, c, dfit = an.profile(hang, from_top=False, z_limit=-3.0, align="common")
    assert dfit == 18.0 and c[5] == 3 and c[15] == 6
    with pytest.raises(ValueError, match="align"):
        an.profile([tall], align="tops")

# -- figures and command lines ------------------------------------------------------------------------------

def _synthetic(F, seed, n=30):
    rng = np.random.default_rng(seed)
    h = np.sqrt(F) * np.sqrt(np.arange(1, n + 1)) * (1 + 0.05 * rng.standard_normal(n))
    top = float(h[-1])
    z = np.concatenate([np.linspace(1, top, 3 * n)])
    return {"run_id": f"s{F:g}-{seed}", "scenario": "tower", "structure": "tower", "seed": seed, "robots": n,
            "F": float(F), "B": 3.0, "J": 5, "gap": None, "metric": "height", "value": top, "height": top,
            "peak_stress": 20.0 * F, "error": None,
            "growth": {"n": list(range(1, n + 1)), "value": h.tolist(),
                       "peak_stress": (F * np.arange(1, n + 1)).tolist()},
            "spheres": [[0.0, 0.0, float(v)] for v in z]}


def test_figures_from_synthetic_records(tmp_path):
    store = sweep.RecordStore(tmp_path / "sw")
    for F in (1.0, 5.0, 25.0):
        for seed in range(3):
            store.write(_synthetic(F, seed))
    out = tmp_path / "fig"
    r = subprocess.run([sys.executable, "tools/figures.py", "--records", str(tmp_path / "sw"), "--out", str(out)],
                       cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == ["final_vs_F_tower.png", "growth_tower.png", "tower_profile.png"]
    from matplotlib import image
    size = {"final_vs_F_tower.png": (440, 1100), "growth_tower.png": (440, 1100), "tower_profile.png": (495, 1210)}
    for n in names:
        assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = image.imread(out / n)[..., :3]               # (height, width, rgb) in [0, 1]
        assert img.shape[:2] == size[n], f"{n}: {img.shape[:2]}"
        ink = (img.min(axis=2) < 0.9).mean()                 # anything not white: axes, text, data
        colored = ((img.max(axis=2) - img.min(axis=2)) > 0.3).sum()   # the data: colored lines and points
        assert ink > 0.01 and colored > 300, f"{n} looks blank: ink {ink:.3f}, {colored} colored pixels"


def test_results_from_synthetic_records(tmp_path):
    store = sweep.RecordStore(tmp_path / "sw")
    for F in (1.0, 2.5, 5.0, 10.0, 25.0):
        for seed in range(2):
            store.write(_synthetic(F, seed))
    store.write({"run_id": "bad", "scenario": "chain", "seed": 0, "robots": 100, "F": 10.0, "B": 3.0, "J": 5,
                 "gap": None, "structure": None, "error": "RuntimeError: boom"})
    out = tmp_path / "results.md"
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "sw"), "--out", str(out),
                        "--figures", ""], cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    # synthetic heights ~ sqrt(F) and stress ~ F: both laws reproduce; the chain's runs all raised
    assert "| tower | final height ~ sqrt(F) | ~F^0.5 (R^2 1.000) | F^0.50" in text
    # stress = F n: a straight line in N at every F, judged by its R^2 and slope ("grew linearly")
    row = next(ln for ln in text.splitlines() if ln.startswith("| tower | after N=25, stress ~ N |"))
    assert "(R^2 of the straight line in N)" in row and "**reproduces**" in row
    assert "**does not** (every run raised `RuntimeError: boom`" in text
    assert "summed at common heights: F=1: d^" in text and "(each from its own extreme: 1: " in text


def test_results_score_chain_B_and_J_trends(tmp_path):
    store = sweep.RecordStore(tmp_path / "sw")
    i = 0
    for F in (2.5, 5.0):
        cells = [(B, 5, 10 * F / B) for B in (1.5, 3.0, 6.0, 10.0)]           # length ~ 1/B
        cells += [(3.0, J, 10 * F / 3.0 * (1 + 1 / J) / 1.2) for J in (1, 2, 1000)]  # longer as J falls
        for B, J, v in cells:
            for seed in range(2):
                i += 1
                store.write({"run_id": f"c{i}", "scenario": "chain", "structure": "chain", "seed": seed,
                             "robots": 30, "F": F, "B": B, "J": J, "gap": None, "metric": "depth", "value": v,
                             "depth": v, "peak_stress": 2 * v, "error": None,
                             "growth": {"n": [1, 2], "value": [v / 2, v], "peak_stress": [v, 2 * v]},
                             "spheres": [[0.0, 0.0, -v]]})
    out = tmp_path / "results.md"
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "sw"), "--out", str(out),
                        "--figures", ""], cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = {line.split(" | ")[1]: line for line in out.read_text().splitlines() if line.startswith("| chain |")}
    assert "**reproduces**" in rows["length falls with B (as the tower, ~1/B)"]
    assert "**reproduces**" in rows["smaller J longer (as the tower, J=5 close to J=1000)"]


def test_shapes_tool_from_synthetic_towers(tmp_path):
    """tools/shapes.py: both profiles for every k; summed at common heights, towers of several heights steepen."""
    store = sweep.RecordStore(tmp_path / "sw")
    for seed, top in enumerate((11.0, 15.0, 21.0, 31.0)):
        rec = _synthetic(10.0, seed)
        rec["spheres"] = _column(top)["spheres"]
        store.write(rec)
    out, fig = tmp_path / "shapes.md", tmp_path / "k.png"
    r = subprocess.run([sys.executable, "tools/shapes.py", "--records", str(tmp_path / "sw"), "--out", str(out),
                        "--figure", str(fig), "--draws", "5"], cwd=ROOT, env=TOOLS_ENV, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = {tuple(c.strip() for c in ln.split("|")[1:4]): ln for ln in out.read_text().splitlines()
            if ln.startswith("| 10 |")}
    assert set(rows) == {("10", "4", "common"), ("10", "4", "own")}
    # one column counts 3 at almost every d (p about 0, the base's 2 bend it); four of different heights
    # summed at common heights do not
    cells = rows[("10", "4", "common")].split("|")[4:-1]
    assert abs(float(cells[0].split()[0])) < 0.1 and float(cells[-1].split()[0]) > 0.3
    assert abs(float(rows[("10", "4", "own")].split("|")[-2].split()[0])) < 0.1
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "(k.png)" in out.read_text()


@pytest.mark.parametrize("args, match", [
    (["tools/sweep.py", "--scenario", "nope", "--out", "OUT"], "unknown scenario"),
    (["tools/sweep.py", "--preset", "nope", "--out", "OUT"], "unknown preset"),
    (["tools/sweep.py", "--scenario", "tower", "--F", "1,0", "--out", "OUT"], "--F"),
    (["tools/sweep.py", "--scenario", "tower", "--B", "1", "--out", "OUT"], "--B"),
    (["tools/sweep.py", "--scenario", "tower", "--J", "0", "--out", "OUT"], "--J"),
    (["tools/sweep.py", "--scenario", "tower", "--seeds", "-2", "--out", "OUT"], "--seeds"),
    (["tools/sweep.py", "--scenario", "tower", "--active", "2,0", "--out", "OUT"], "--active"),
    (["tools/sweep.py", "--scenario", "tower", "--active", "1.5", "--out", "OUT"], "--active"),
    (["tools/sweep.py", "--scenario", "tower", "--active", "65", "--out", "OUT"], "active"),
    (["tools/sweep.py", "--scenario", "tower", "--out", "/nonexistent/dir/x"], "parent folder"),
    (["tools/figures.py", "--records", "/nonexistent", "--out", "OUT"], "not a folder"),
    (["tools/results.py", "--records", "/nonexistent"], "not a folder"),
    (["tools/results.py", "--records", "OUT", "--profile-align", "tops"], "--profile-align"),
    (["tools/results.py", "--records", "OUT", "--second", "/nonexistent"], "not a folder"),
    (["tools/shapes.py", "--records", "/nonexistent"], "not a folder"),
    (["tools/shapes.py", "--records", "OUT", "--draws", "0"], "--draws"),
    (["tools/shapes.py", "--records", "OUT", "--out", "/nonexistent/dir/x.md"], "parent folder"),
    (["tools/resolve.py", "--scenario", "nope"], "unknown scenario"),
    (["tools/resolve.py", "--scenario", "tower", "--truss", "gravity=1"], "--truss"),
    (["tools/resolve.py", "--scenario", "tower", "--truss", "tet_radius=0.7"], "tet_radius"),
    (["tools/resolve.py", "--scenario", "tower", "--seeds", "0"], "--seeds"),
    (["tools/resolve.py", "--scenario", "tower", "--F", "-1"], "F"),
    (["tools/resolve.py", "--scenario", "tower", "--out", "/nonexistent/dir/x.md"], "parent folder"),
])
def test_bad_input_one_line_exit_2(args, match, tmp_path):
    args = [a.replace("OUT", str(tmp_path / "o")) for a in args]
    r = subprocess.run([sys.executable, *args], cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_resolve_tool_moves_forces_only_when_the_reading_changes(tmp_path):
    """tools/resolve.py: the model's own tetrahedron size changes nothing; moments in radii raise forces.

    The model counts moments in diameters; a cantilever's sensed forces are bending-dominated, and only
    bending doubles in radii.
    """
    out = tmp_path / "resolve.md"
    r = subprocess.run([sys.executable, "tools/resolve.py", "--scenario", "cantilever", "--robots", "6", "--seeds", "1",
                        "--truss", "tet_radius=0.25", "--truss", "moment_unit=1", "--out", str(out)],
                       cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [line.split("|") for line in out.read_text().splitlines() if line.startswith("| cantilever")]
    assert [c[5].strip() for c in rows] == ["`tet_radius=0.25`", "`moment_unit=1`"]
    same, radius = rows
    assert same[6].strip() == "1.00 [1.00, 1.00]"
    build, change = (x.strip() for x in same[7].split("/"))
    assert build == change
    median = float(radius[6].split()[0])
    assert 1.1 < median <= 2.0


def test_sweep_command_runs_and_resumes(tmp_path):
    cmd = [sys.executable, "tools/sweep.py", "--scenario", "tower", "--F", "1", "--seeds", "1", "--robots", "2",
           "--out", str(tmp_path / "sw")]
    r = subprocess.run(cmd, cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "1 ran" in r.stdout, r.stderr
    r = subprocess.run(cmd, cwd=ROOT, env=TOOLS_ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "1 already done" in r.stdout and r.stderr == ""
    history = json.loads((tmp_path / "sw" / "sweep.json").read_text())["history"]
    assert len(history) == 2 and history[-1]["runs"] == 1 and history[-1]["argv"][:2] == ["--scenario", "tower"]


def test_progress_bar_only_on_a_terminal():
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    assert sweep.progress_bar(stream=io.StringIO()) is None
    assert sweep.progress_bar(quiet=True, stream=Terminal()) is None
    term = Terminal()
    show = sweep.progress_bar(stream=term)
    for ran in (1, 2):
        show(sweep.SweepReport(total=3, skipped=1, ran=ran))
    assert "2/2" in term.getvalue()


def test_results_score_a_second_set_of_seeds_beside_the_first(tmp_path):
    first, second = sweep.RecordStore(tmp_path / "a"), sweep.RecordStore(tmp_path / "b")
    for F in (1.0, 2.5, 5.0, 10.0, 25.0):
        for seed in range(2):
            first.write(_synthetic(F, seed))
            second.write(_synthetic(F, seed + 10))
    out = tmp_path / "r.md"
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "a"), "--second",
                        str(tmp_path / "b"), "--out", str(out), "--figures", ""], cwd=ROOT, env=TOOLS_ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "seeds 10-11, 2 a cell), beside" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| tower | final height ~ sqrt(F) | **"))
    assert row.count("**reproduces**") == 2
    # a second set drawn from the first (the larger sample against a smaller one) says so
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "a"), str(tmp_path / "b"),
                        "--second", str(tmp_path / "a"), "--out", str(out), "--figures", ""], cwd=ROOT,
                       env=TOOLS_ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "seeds 0-1, 2 a cell; they are a subset of the runs above" in out.read_text()
    # a second set whose every run raised is said so, not a traceback
    raised = sweep.RecordStore(tmp_path / "d")
    raised.write({**_synthetic(10.0, 4), "error": "RuntimeError: boom"})
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "a"), "--second",
                        str(tmp_path / "d"), "--out", str(out), "--figures", ""], cwd=ROOT, env=TOOLS_ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "No run of `--second` finished (all 1 raised)" in out.read_text()
    # another reading in --second is refused, in one line
    other = sweep.RecordStore(tmp_path / "c")
    other.write({**_synthetic(10.0, 3), "model": {"force_unit": "robot"}})
    r = subprocess.run([sys.executable, "tools/results.py", "--records", str(tmp_path / "a"), "--second",
                        str(tmp_path / "c"), "--out", str(tmp_path / "x.md")], cwd=ROOT, env=TOOLS_ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "another reading" in r.stderr and not (tmp_path / "x.md").exists()


def test_a_falling_line_does_not_grow_linearly():
    """'grew linearly' needs a rising straight line: a perfect but falling one does not reproduce it."""
    from rb_bullet.experiments import claims as results

    def family(sign):
        out = []
        for F in (2.5, 5.0):
            for seed in range(2):
                r = _synthetic(F, seed)
                stress = [1000.0 + sign * 5 * n for n in range(1, 31)]
                out.append({**r, "growth": {**r["growth"], "peak_stress": stress}})
        return results.late_growth(out, "tower", "peak_stress", 1.0, "linear", "0.870", "stress ~ N", 1.0)

    up, down = family(+1), family(-1)
    assert up["verdict"] == "reproduces" and down["verdict"] == "does not"
    assert "not rising at every F" in down["ours"]


def test_chain_stops_sorts_robots_by_where_they_joined(tmp_path):
    """experiments/chain_stops.py: a robot below every earlier one is at the tip; above the plane, on the top."""
    from rb_bullet.experiments import chain_stops

    def robot(z):
        return np.array([[0.0, 0.0, z]] * 3)

    spheres = [robot(-3.0), robot(-6.0), robot(1.0), robot(-5.9), robot(-9.0)]
    reasons = ["reversal", "reversal", "reversal", "recruited", "budget"]
    assert chain_stops.tally(spheres, reasons) == {"reversal_tip": 2, "reversal_top": 1, "recruited_side": 1,
                                                   "other_tip": 1}
    assert chain_stops.line({"reversal_tip": 1, "recruited_top": 1}).startswith("2 robots; reversal 1 (50%: tip 1,")
    # a tower: a sphere on the plane is the ground; off it, raising the highest sphere by over half a radius, the apex
    tower = [np.array([[0, 0, 1.0], [2, 0, 1.0], [1, 1.7, 1.0]]), np.array([[0, 0, 3.0], [2, 0, 3.0], [1, 1.7, 4.0]]),
             np.array([[4, 0, 1.0], [6, 0, 1.0], [5, 1.7, 2.0]]), np.array([[0, 0, 5.0], [2, 0, 4.0], [1, 1.7, 4.2]]),
             np.array([[0, 0, 3.0], [2, 0, 2.0], [1, 1.7, 2.0]])]
    assert chain_stops.tally(tower, ["recruited", "reversal", "reversal", "reversal", "recruited"], tower=True) == {
        "recruited_ground": 1, "reversal_apex": 2, "reversal_ground": 1, "recruited_flank": 1}
    assert "apex 2, ground 1, flank 0" in chain_stops.line({"reversal_apex": 2, "reversal_ground": 1},
                                                          chain_stops.TOWER_PLACES)
    for args, match in ((["--seeds", "0"], "--seeds 0"), (["--F", "0"], "F must be > 0"),
                        (["--model", "reversal=sideways"], "model.reversal must be one of"),
                        (["--scenario", "bridge"], "invalid choice")):
        r = subprocess.run([sys.executable, "tools/chain_stops.py", *args], cwd=ROOT, env=TOOLS_ENV,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and match in r.stderr and "Traceback" not in r.stderr


def test_bond_study_runs_through_the_sweep_and_reruns_a_stored_record(tmp_path):
    """The bond study's grid goes through the sweep API; a stored run with a break comes back field for field."""
    from rb_bullet.experiments import archive, bond_study

    stored = next(r for r in archive.read(ROOT / "docs" / "records" / "bonds-tower.jsonl.gz")
                  if r["run_id"] == "tower-n60-g0-F5-S100-s0")
    assert stored["bonds_broken"] > 0
    out = tmp_path / "b.jsonl.gz"
    assert bond_study.main(["run", "--scenario", "tower", "--robots", "60", "--F", "5", "--S", "100",
                            "--seeds", "1", "--workers", "1", "--work", str(tmp_path / "sweep"),
                            "--out", str(out)]) == 0
    got, = archive.read(out)
    assert (tmp_path / "sweep" / "records").is_dir()           # the sweep's own records, kept with --work
    # to 1e-6: the stored records predate solver changes that move the stress in its eleventh digit
    assert got["peak_stress"] == pytest.approx(stored["peak_stress"], rel=1e-6)
    assert {k: v for k, v in got.items() if k not in ("wall_s", "peak_stress")} == \
        {k: v for k, v in stored.items() if k not in ("wall_s", "peak_stress")}
    # a rerun finds it recorded and runs nothing
    bond_study.main(["run", "--scenario", "tower", "--robots", "60", "--F", "5", "--S", "100", "--seeds", "1",
                     "--workers", "1", "--out", str(out)])
    assert archive.read(out) == [got]


def test_crowd_study_runs_through_the_sweep_and_reruns_a_stored_record(tmp_path):
    """The K experiment's cells go through the sweep API; a stored run comes back field for field."""
    from rb_bullet.experiments import archive, crowd_study

    rid = "bridge20-K2-s7"
    stored = next(r for r in archive.read(ROOT / "docs" / "records" / "crowd.jsonl.gz") if r["run_id"] == rid)
    assert crowd_study.main(["run", "--out", str(tmp_path), "--seeds", "1", "--ks", "2", "--cells", "bridge20"]) == 0
    assert [r["run_id"] for r in crowd_study._load([tmp_path])] == ["bridge20-K2-s0"]
    # the stored seed: through the same cell specs the command runs
    spec, = crowd_study.cell_specs("bridge20", [2], [7])
    got = crowd_study.study_record(sweep.run_one(spec))
    assert got["run_id"] == rid and got["stop_reasons"] == stored["stop_reasons"]
    # to 1e-6: the stored records predate solver changes that move the stress in its ninth digit
    assert got["peak_stress"] == pytest.approx(stored["peak_stress"], rel=1e-6)
    skip = ("wall_s", "cpu_s", "version", "peak_stress")
    assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in stored.items() if k not in skip}


def test_environment_keys_are_an_axis():
    """[environment] keys as a sweep axis: their own ids (the file's environment keeps its ids), the record's."""
    from rb_bullet.sweeps import environments

    plain, = sweep.grid("bridge", 1, robots=3, gap=20.0)
    same, turned = sweep.grid("bridge", 1, robots=3, gap=20.0, environment=[{}, {"far_yaw": 15.0}])
    assert same == plain and same.environment == () and turned.environment == (("far_yaw", 15.0),)
    assert turned.run_id != plain.run_id
    rec = sweep.run_one(turned)
    assert rec["error"] is None and rec["environment"] == {"far_yaw": 15.0} and rec["joined"] == 3
    assert "environment" not in sweep.run_one(plain)
    with pytest.raises(ValueError, match="unknown environment key 'colour'"):
        sweep.grid("bridge", 1, environment={"colour": 1})
    with pytest.raises(ValueError, match="gap with gap \\(--gap\\)"):
        sweep.grid("bridge", 1, environment={"gap": 5.0})
    with pytest.raises(ValueError, match="far_yaw"):     # a gap bridge's key, not a tower's
        sweep.grid("tower", 1, environment={"far_yaw": 5.0})
    # the command's --environment: every combination of the keys' values
    assert environments(["far_yaw=0,15", "far_offset=1.2"]) == [{"far_yaw": 0.0, "far_offset": 1.2},
                                                                {"far_yaw": 15.0, "far_offset": 1.2}]
    with pytest.raises(ValueError, match="KEY=V1,V2"):
        environments(["far_yaw"])
