"""Bootstrap intervals of the scorecard's other claims (experiments.claim_intervals), on hand-made records."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rb_bullet.experiments import claim_intervals as ci
from rb_bullet.experiments import intervals as iv
from rb_bullet.experiments import table1 as t1

# A tower whose summed profile is exactly 3 d^2 (p = 2) or 3 d^3 (p = 3) for d = 1..6: n_j spheres at
# distance j from the top (j = 0..6) and the rest at 6.5 (counted at d = 6 only). The count within 1 of the
# height d below the top is n_{d-1} + n_d + n_{d+1}: 1+1+1 = 3, 1+1+10 = 12, 1+10+16 = 27, 10+16+22 = 48,
# 16+22+37 = 75, 22+37+49 = 108 (p = 2); 1+1+1, 1+1+22 = 24, 1+22+58 = 81, 22+58+112 = 192, 58+112+205 = 375,
# 112+205+331 = 648 (p = 3).
LEVELS = {2: [1, 1, 1, 10, 16, 22, 37, 49], 3: [1, 1, 1, 22, 58, 112, 205, 331]}


def tower(p, F=1.0, seed=0, top=20.0):
    z = [top - j for j in range(7)] + [top - 6.5]
    spheres = [[0.0, 0.0, h] for h, n in zip(z, LEVELS[p]) for _ in range(n)]
    return {"scenario": "tower", "structure": "tower", "F": F, "B": 3.0, "J": 5, "seed": seed, "robots": 100,
            "value": top, "peak_stress": 1.0, "spheres": spheres, "growth": {"n": [], "value": [], "peak_stress": []}}


def test_a_profile_made_to_be_d_squared_gives_exponent_2_and_no_width():
    cells = {F: ci._objects([np.array([s[2] for s in tower(2, F)["spheres"]])] * 3) for F in (1.0, 2.5)}
    fig, lo, hi = iv.bootstrap(cells, lambda c: ci.shape_statistic(c, "tower"), draws=50)
    assert fig == pytest.approx([2.0, 1.0, 2.0, 2.0], abs=1e-9)
    assert lo == pytest.approx(fig, abs=1e-9) and hi == pytest.approx(fig, abs=1e-9)


def test_a_cell_of_a_d2_and_a_d3_tower_spans_2_to_3():
    # resamples of 2 from {A, B}: AA (p = 2, a quarter of them), AB or BA (3 d^2 + 3 d^3), BB (p = 3, a quarter)
    recs = [tower(2, 1.0, 0), tower(3, 1.0, 1)]
    rows = ci.shape_intervals(recs, draws=400)
    med = next(r for r in rows if r["what"].startswith("median exponent"))
    d = np.arange(1, 7)
    p_mix = np.polyfit(np.log(d), np.log(3 * d ** 2 + 3 * d ** 3), 1)[0]
    assert med["figure"] == pytest.approx(p_mix, abs=1e-9) and 2 < p_mix < 3
    assert med["lo"] == pytest.approx(2.0, abs=1e-9) and med["hi"] == pytest.approx(3.0, abs=1e-9)
    assert med["paper"] == 2.0 and med["inside"] is True and "k = 2" in med["what"]


def test_trend_share_of_steps_and_exponent_in_B():
    Bs = (1.5, 3.0, 6.0, 10.0)
    exact = {(F, B): np.full(4, 30.0 / B) for F in (2.5, 5.0) for B in Bs}       # ~1/B exactly
    share, p1, p2 = ci.trend_statistic(exact, (2.5, 5.0), Bs, -1, exponent=True)
    assert (share, p1, p2) == (1.0, pytest.approx(-1.0), pytest.approx(-1.0))
    bumpy = {(2.5, B): np.array([m]) for B, m in zip(Bs, (10.0, 8.0, 9.0, 5.0))}  # down, up, down
    assert ci.trend_statistic(bumpy, (2.5,), Bs, -1)[0] == pytest.approx(2 / 3)
    Js = (1000, 5, 2, 1)
    near = {(2.5, J): np.array([m]) for J, m in zip(Js, (10.0, 9.5, 11.0, 12.0))}  # 9.5: within 10% of 10
    far = {(2.5, J): np.array([m]) for J, m in zip(Js, (10.0, 8.0, 11.0, 12.0))}   # 8: 20% below, the wrong way
    assert ci.trend_statistic(near, (2.5,), Js, +1, close=(1000, 5))[0] == 1.0
    assert ci.trend_statistic(far, (2.5,), Js, +1, close=(1000, 5))[0] == pytest.approx(2 / 3)


def cantilever(F, values, seed):
    return {"scenario": "cantilever", "structure": "cantilever", "F": F, "B": 3.0, "J": 5, "seed": seed,
            "robots": len(values), "value": values[-1], "peak_stress": 1.0, "spheres": [],
            "growth": {"n": list(range(1, len(values) + 1)), "value": values, "peak_stress": [1.0] * len(values)}}


def test_stall_n_intervals():
    early = [1.0, 2.0, 3.0, 4.0] + [5.0] * 16          # from n = 4 it grows by 1 < 2 more: stalls at 4
    steady = [float(k) for k in range(1, 21)]          # n = 19: 19 to 20, the first step left under 2
    recs = [cantilever(1.0, early, s) for s in range(6)] + \
        [cantilever(10.0, early if s < 5 else steady, s) for s in range(10)]
    rows = {r["what"].split(" (")[0]: r for r in ci.stall_intervals(recs, draws=400)}
    one, ten = rows["median stall N at F=1"], rows["median stall N at F=10"]
    assert (one["figure"], one["lo"], one["hi"], one["paper"], one["inside"]) == (4, 4, 4, 5, False)
    # 5 of each: the median 11.5; a resample's median is 4 (or 19) when 6 or more of its 10 are early
    # (or steady), 37.7% of resamples each, so both tails are those values
    assert (ten["figure"], ten["lo"], ten["hi"]) == (11.5, 4.0, 19.0)
    assert ten["paper"] == (16.0, 20.0) and ten["inside"] is True and ten["claim"] == ci.KEEPS_CLAIM


def test_weibull_median_is_scipys_fit():
    rng = np.random.default_rng(4)
    for _ in range(5):
        v = np.round(rng.weibull(1.4, 12) * 40) + 2
        x, cens = v[v < 100], [100.0] * int((v >= 100).sum())
        assert ci.weibull_median(x, cens) == pytest.approx(t1.weibull_fit(x, cens)["median"], rel=1e-4)
    assert ci.weibull_median([], [100, 100]) == math.inf
    assert ci.weibull_median([7, 7, 7], []) == 7.0


def bridge(gap, crossed_at, seed, F=10.0):
    return {"scenario": "bridge", "structure": "bridge", "F": F, "B": 3.0, "J": 5, "gap": gap, "seed": seed,
            "robots": 100, "crossed": crossed_at is not None, "robots_to_cross": crossed_at,
            "n_robots": 100 if crossed_at is None else crossed_at}


def test_table1_cells():
    recs = [bridge(20.0, 6, s) for s in range(5)] + [bridge(30.0, None, s) for s in range(5)] + \
        [bridge(25.0, 10 if s < 5 else None, s) for s in range(10)]
    rows = ci.table1_intervals(recs, draws=300)
    got = {(r["claim"], r["what"].split(" (")[0]): r for r in rows}
    med20 = got[("Table 1, F=10 B=3 J=5 gap 20", "Weibull median")]
    sr20 = got[("Table 1, F=10 B=3 J=5 gap 20", "success rate")]
    # all crossed at 6: median 6 (the paper's 6.6 outside a zero-width interval), SR 1 (the paper's 1 inside)
    assert (med20["figure"], med20["lo"], med20["hi"], med20["inside"]) == (6.0, 6.0, 6.0, False)
    assert (sr20["figure"], sr20["lo"], sr20["hi"], sr20["inside"]) == (1.0, 1.0, 1.0, True)
    assert med20["verdict"] == "reproduces"  # |6 - 6.6| <= 30% of 6.6, SR within 15 points
    med30 = got[("Table 1, F=10 B=3 J=5 gap 30", "Weibull median")]
    assert med30["figure"] == math.inf and med30["paper"] == 49.0 and med30["inside"] is False
    sr25 = got[("Table 1, F=10 B=3 J=5 gap 25", "success rate")]
    # half crossed: SR 0.5; a resample of 10 holds no crossing with chance 2^-10, so its SR spans about 0.2-0.8
    assert sr25["figure"] == 0.5 and 0.1 <= sr25["lo"] <= 0.3 and 0.7 <= sr25["hi"] <= 0.9 and not sr25["inside"]
    assert sr25["verdict"] == "does not"  # 0.5 against the paper's 1.0: more than 30 points


def test_percentiles_and_inside_with_no_fit():
    lo, hi = iv.percentiles(np.array([5.0] * 50 + [math.inf] * 50))
    assert (lo, hi) == (5.0, math.inf)
    assert iv.inside(math.inf, 5.0, math.inf) and not iv.inside(math.inf, 5.0, 9.0)
    assert iv.inside((48.0, 60.0), 24.0, 49.5) and not iv.inside((48.0, 60.0), 7.5, 37.0)
    assert iv.inside(None, 0.0, 1.0) is None


def test_the_same_seed_gives_the_same_vector_intervals():
    recs = [tower(2, 1.0, 0), tower(3, 1.0, 1), tower(2, 1.0, 2)]
    a = ci.shape_intervals(recs, draws=100, seed=3)
    assert a == ci.shape_intervals(recs, draws=100, seed=3)
    assert [r["lo"] for r in a] != [r["lo"] for r in ci.shape_intervals(recs, draws=100, seed=9)] or \
        [r["hi"] for r in a] != [r["hi"] for r in ci.shape_intervals(recs, draws=100, seed=9)]


def test_bridge_trend_share_of_steps():
    # gap 25 at B=3, J=5: F=5 all cross at 10 (SR 1), F=10 none (SR 0), F=25 all (SR 1): of the two steps
    # in F, 5 -> 10 goes against the paper (0 < 1), 10 -> 25 with it; every resample the same: 0.5 exactly
    recs = [bridge(25.0, 10, s, F=5.0) for s in range(4)] + [bridge(25.0, None, s, F=10.0) for s in range(4)] + \
        [bridge(25.0, 10, s, F=25.0) for s in range(4)]
    (row,) = ci.bridge_trend_intervals(recs, draws=100)
    assert row["claim"] == "higher F more reliable over wider gaps (SR at gaps 25, 30)"
    assert (row["figure"], row["lo"], row["hi"], row["paper"], row["inside"]) == (0.5, 0.5, 0.5, 1.0, False)
    assert "2 steps" in row["what"] and row["runs"] == 12


def test_every_trend_is_a_claim_of_the_scorecard():
    from rb_bullet.experiments import claims
    from rb_bullet.experiments.archive import load_checked

    recs = [r for r in load_checked(["docs/records/results-matrix.jsonl.gz"]) if not r.get("error")]
    names = {(c["section"], c["claim"]) for c in claims.scorecard(recs, 1.0, t1.read_paper())[0]}
    ours = {(t[0], t[-1]) for t in ci.TRENDS} | {("bridge", n) for n in ci.BRIDGE_TRENDS} | \
        {(s, n) for s, n in ci.SHAPE_CLAIMS.items()} | {("tower", ci.SKINNIER_CLAIM)} | \
        {("cantilever", ci.STALL_CLAIM), ("cantilever", ci.KEEPS_CLAIM)}
    assert ours <= names, ours - names


def test_the_j_stress_claims_read_the_stress_not_the_height():
    """The paper: towers taller *and* more stressed as J falls; chains too. Each is its own claim, on its field."""
    from rb_bullet.experiments import claims

    def rec(structure, F, J, value, stress, seed):
        n = list(range(1, 41))
        return {"scenario": structure, "structure": structure, "F": F, "B": 3.0, "J": J, "seed": seed,
                "robots": 40, "value": value, "peak_stress": stress, "error": None,
                "spheres": tower(2, F, seed)["spheres"],
                "growth": {"n": n, "value": [value * k / 40 for k in n], "peak_stress": [stress] * 40}}

    Js = (1000, 5, 2, 1)
    recs = [rec(s, F, J, 10.0 + i, 50.0 - 10 * i, seed) for s in ("tower", "chain") for F in (2.5, 5.0)
            for i, J in enumerate(Js) for seed in (0, 1)]
    cards = {(c["section"], c["claim"]): c for c in claims.scorecard(recs, 1.0, t1.read_paper())[0]}
    assert cards[("tower", "smaller J taller (J=5 close to J=1000)")]["verdict"] == "reproduces"
    stress = cards[("tower", "smaller J more stressed (J=5 close to J=1000)")]
    assert stress["verdict"] == "does not" and "0/6 steps" in stress["ours"]
    assert cards[("chain", "smaller J more stressed (as the tower, J=5 close to J=1000)")]["verdict"] == "does not"
    flipped = [dict(r, peak_stress=100.0 - r["peak_stress"]) for r in recs]
    cards = {(c["section"], c["claim"]): c for c in claims.scorecard(flipped, 1.0, t1.read_paper())[0]}
    assert cards[("tower", "smaller J more stressed (J=5 close to J=1000)")]["verdict"] == "reproduces"
    assert cards[("chain", "smaller J more stressed (as the tower, J=5 close to J=1000)")]["verdict"] == "reproduces"


def test_skinnier_reads_the_spheres_spread_about_the_axis():
    """Width = rms horizontal distance from the centroid axis; "skinnier as F rises" steps and their interval."""
    from rb_bullet.experiments import analysis as an
    from rb_bullet.experiments import claims

    def ring(r):
        angles = np.linspace(0, 2 * math.pi, 12, endpoint=False)
        return [[5.0 + r * math.cos(a), -2.0 + r * math.sin(a), 1.0] for a in angles]

    assert an.width({"spheres": ring(3.0)}) == pytest.approx(3.0)
    Fs = (1.0, 2.5, 5.0, 10.0, 25.0)
    widths = {1.0: 9.0, 2.5: 7.0, 5.0: 5.0, 10.0: 5.2, 25.0: 3.0}          # one step (5 -> 10) the wrong way
    recs = [dict(tower(2, F, seed), spheres=ring(widths[F] + 0.01 * seed)) for F in Fs for seed in range(4)]
    c = claims.skinnier_claim(recs, 1.0)
    assert c["verdict"] == "partly" and "3/4 steps" in c["ours"] and "F=10: 5.2" in c["ours"]
    rows = ci.skinnier_intervals(recs, draws=50)
    assert rows[0]["what"].startswith("share of steps") and rows[0]["figure"] == pytest.approx(0.75)
    assert [r["figure"] for r in rows[1:]] == pytest.approx([widths[F] + 0.015 for F in Fs])   # seeds' mean
    recs = [r for r in recs if r["F"] != 10.0]
    assert claims.skinnier_claim(recs, 1.0)["verdict"] == "reproduces"


def test_table1_count_and_the_support_structure_have_intervals():
    """The two claims whose figures had none: how many Table 1 cells reproduce, and the support's height."""
    recs = [bridge(20.0, 6, s) for s in range(5)] + [bridge(30.0, None, s) for s in range(5)] + \
        [bridge(25.0, 10 if s < 5 else None, s) for s in range(10)]
    (row,) = ci.table1_count_intervals(recs, draws=300)
    # gap 20 reproduces in every resample; gap 30 (none cross: the paper's SR 0.67) and gap 25 (SR 0.5) never
    assert (row["claim"], row["figure"], row["lo"], row["hi"], row["paper"]) == (ci.TABLE1_CLAIM, 1, 1, 1, None)
    assert row["what"] == "cells reproducing (of 3 run)" and row["inside"] is None
    # gap 25 with 18 of 20 across at 16-19 robots (SR 0.9, the paper's 1.0 and 17.8): it reproduces unless a
    # resample draws 4 or more of the 2 failures (SR <= 0.8), so the count is 2 and its interval 1 to 2
    recs = [bridge(20.0, 6, s) for s in range(5)] + [bridge(25.0, 16 + s % 4 if s < 18 else None, s)
                                                    for s in range(20)]
    (row,) = ci.table1_count_intervals(recs, draws=400)
    assert (row["figure"], row["lo"], row["hi"]) == (2, 1, 2)

    def cantilever(F, top, seed):
        return {"scenario": "cantilever", "structure": "cantilever", "F": F, "B": 3.0, "J": 5, "seed": seed,
                "robots": 60, "spheres": [[-2.0, 0.0, top], [3.0, 0.0, 9.0]]}

    recs = [cantilever(F, top + s, s) for F, top in ((1.0, 1.5), (5.0, 6.0)) for s in range(3)]
    rows = ci.support_intervals(recs, draws=200)
    assert [r["what"] for r in rows] == ["median height stacked behind the edge at F=1",
                                         "median height stacked behind the edge at F=5"]
    # heights top - 1: F=1 0.5, 1.5, 2.5 (median 1.5); F=5 5, 6, 7 (median 6); the rule's 2 or more
    assert [r["figure"] for r in rows] == [1.5, 6.0] and rows[0]["paper"] == (2.0, math.inf)
    assert rows[0]["lo"] == 0.5 and rows[0]["hi"] == 2.5 and rows[0]["inside"] is True
    assert rows[1]["lo"] >= 5.0 and rows[1]["inside"] is True
    assert ci.SUPPORT_CLAIM in {c["claim"] for c in claims_of_cantilevers(recs)}


def claims_of_cantilevers(recs):
    from rb_bullet.experiments import claims

    return [dict(c, section="cantilever") for c in claims.cantilever_claims(
        [dict(r, value=1.0, peak_stress=1.0, growth={"n": [1, 2], "value": [1.0, 1.0], "peak_stress": [1, 1]})
         for r in recs], 1.0)]


def test_the_table1_count_is_the_scorecards():
    """On the stored 10-seed matrix, the count the interval is about is the scorecard's own (9 of 21)."""
    from rb_bullet.experiments import claims
    from rb_bullet.experiments.archive import load_checked

    recs = [r for r in load_checked(["docs/records/results-matrix.jsonl.gz"]) if not r.get("error")]
    (row,) = ci.table1_count_intervals(recs, draws=20)
    card = next(c for c in claims.scorecard(recs, 1.0, t1.read_paper())[0] if c["claim"] == ci.TABLE1_CLAIM)
    assert card["ours"].startswith(f"{row['figure']:g} of 21 cells run reproduce") and row["lo"] <= row["hi"]
