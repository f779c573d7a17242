"""Bootstrap intervals of the scorecard's laws (experiments.intervals), on hand-made cells and through the command."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rb_bullet.experiments import intervals as iv

REPO = Path(__file__).resolve().parent.parent
FS = (1.0, 2.5, 5.0, 10.0, 25.0)


def test_identical_structures_give_the_exact_exponent_and_no_width():
    cells = {F: np.full(10, 3.0 * F ** 0.5) for F in FS}      # every structure alike: a resample is the sample
    fig, lo, hi = iv.interval(cells, "final", draws=200)
    assert fig == pytest.approx(0.5, abs=1e-12) and lo == pytest.approx(0.5, abs=1e-12) and hi == pytest.approx(0.5)


def test_more_structures_narrow_the_interval_around_the_true_exponent():
    rng = np.random.default_rng(3)

    def cells(n):
        return {F: 3.0 * F ** 0.7 * rng.lognormal(0.0, 0.3, n) for F in FS}

    _, lo10, hi10 = iv.interval(cells(10), "final", draws=400)
    fig, lo100, hi100 = iv.interval(cells(100), "final", draws=400)
    assert hi100 - lo100 < 0.6 * (hi10 - lo10)
    assert lo100 <= 0.7 <= hi100 and abs(fig - 0.7) < 0.05


def test_growth_laws_after_n25():
    n = np.arange(1, 101)
    rng = np.random.default_rng(0)
    curves = {F: 2.0 * n ** 0.5 * (1 + 0.02 * rng.standard_normal((20, 100))) for F in FS}
    fig, lo, hi = iv.interval(curves, "power", draws=200)
    assert lo <= fig <= hi and abs(fig - 0.5) < 0.02
    line = {F: 5.0 + 0.3 * n + rng.standard_normal((20, 100)) for F in FS}
    r2, lo, hi = iv.interval(line, "linear", draws=200)
    assert r2 > 0.99 and lo > 0.98


def test_the_same_seed_gives_the_same_interval():
    rng = np.random.default_rng(1)
    cells = {F: F * rng.lognormal(0, 0.5, 8) for F in FS}
    assert iv.interval(cells, "final", 300, seed=5) == iv.interval(cells, "final", 300, seed=5)
    assert iv.interval(cells, "final", 300, seed=5) != iv.interval(cells, "final", 300, seed=6)


def test_the_scorecard_command_gives_the_section(tmp_path):
    out = tmp_path / "r.md"
    p = subprocess.run([sys.executable, "tools/results.py", "--records", "docs/records/results-matrix.jsonl.gz",
                        "--out", str(out), "--intervals", "100"], cwd=REPO, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| chain | length ~ F^0.75 | exponent in F |"))
    cols = [c.strip() for c in row.split("|")]
    lo, hi = (float(x) for x in cols[5].split(" to "))
    assert lo <= float(cols[4]) <= hi and cols[6] == "0.75" and cols[7] == ("yes" if lo <= 0.75 <= hi else "no")
    # the other claims' figures, each beside its verdict by today's rule: the scorecard's own row
    card = text.split("## Scorecard")[1].split("## Table 1")[0].splitlines()
    verdict = {tuple(c.strip() for c in ln.split("|")[1:3]): ln.split("|")[6].strip().split(" (")[0].strip("*")
               for ln in card if ln.startswith("| ") and ln.count("|") >= 7}
    for head in ("| tower | spheres near a height ~ (distance from top)^2 | median exponent over F, summed over k = 10",
                 "| chain | smaller J longer (as the tower, J=5 close to J=1000) | share of steps the paper's way |",
                 "| tower | height falls with B (~1/B) | exponent in B at F=5 |",
                 "| cantilever | lengthening stops after about N = 5, 17, 20 for F = 1, 2.5, 5 | median stall N"):
        row = next(ln for ln in text.splitlines() if ln.startswith(head))
        cols = [c.strip() for c in row.split("|")]
        assert cols[8] == verdict[(cols[1], cols[2])]
    cell = [[c.strip() for c in ln.split("|")] for ln in text.splitlines()
            if ln.startswith("| bridge | Table 1, F=10 B=3 J=5 gap 20 |")]
    assert [c[3].split(" (")[0] for c in cell] == ["Weibull median", "success rate"] and cell[1][6] == "1"
    bad = subprocess.run([sys.executable, "tools/results.py", "--records", "docs/records/results-matrix.jsonl.gz",
                          "--out", str(tmp_path / "x.md"), "--intervals", "-1"], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--intervals" in bad.stderr and not (tmp_path / "x.md").exists()


def test_one_command_draws_the_figures_and_writes_the_page_that_links_them(tmp_path):
    figs, out = tmp_path / "figs", tmp_path / "r.md"
    figs.mkdir()
    (figs / "crowd.png").write_bytes(b"")      # another study's figure in the same folder: not the page's
    p = subprocess.run([sys.executable, "tools/results.py", "--records", "docs/records/m100-cantilever-F.jsonl.gz",
                        "docs/records/m100-chain-F.jsonl.gz", "--out", str(out), "--figures", str(figs), "--draw"],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    drawn = sorted(x.name for x in figs.glob("*.png"))
    assert {"growth_chain.png", "growth_cantilever.png", "final_vs_F_chain.png", "chain_profile.png",
            "shape_vs_k.png"} <= set(drawn) and "growth_tower.png" not in drawn   # no towers in these records
    text = out.read_text()
    assert all(name in text for name in drawn if name != "crowd.png") and "crowd" not in text
    # a --figures that is a file: one line, exit 2, nothing written
    (tmp_path / "a_file").write_text("x")
    bad = subprocess.run([sys.executable, "tools/results.py", "--records", "docs/records/m100-chain-F.jsonl.gz",
                          "--out", str(tmp_path / "x.md"), "--figures", str(tmp_path / "a_file"), "--draw"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--figures" in bad.stderr and not (tmp_path / "x.md").exists()
