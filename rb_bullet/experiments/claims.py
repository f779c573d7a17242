"""The scorecard's claims: each quantitative claim of the paper's section 4, scored on sweep records.

Every claim gets the paper's value, ours, the runs behind ours and a verdict
(``VERDICTS``: reproduces / partly / does not / not run), by the rules in
``RULES``; ``scorecard`` scores them all at a scale of F (1: the paper's F).
Reads records only (``experiments.records``, ``experiments.archive``); never
runs the simulation. The page and the command are ``experiments.scorecard``
(``rb-bullet results``, ``tools/results.py``).
"""
from __future__ import annotations

import math

import numpy as np

from . import analysis as an
from . import table1 as t1
from .sweep import PAPER_F

RULES = """Verdicts. An exponent p (log-log least squares over cell means) **reproduces** when
|p - p_paper| <= 0.1 max(1, p_paper) and R^2 >= 0.9, is **partly** reproduced when
|p - p_paper| <= 0.25 max(1, p_paper) (whatever R^2), and otherwise **does not**. "After N=25" laws
are fitted to the mean growth curve over 25 <= N <= 100 at each F; the verdict uses the median
exponent and R^2 over F; a law the paper states as "grew linearly" (the tower's stress) or "~log N"
(the chain's) is judged as the log laws are, by the median R^2 of the straight line in N (or in log
N), an intercept allowed, rising at every F: reproduces from R^2 0.9, partly from 0.7. Profiles: spheres
within 1 of heights 1 apart, summed over a cell's final structures at the same heights ("a given
height across all final towers"), d from the highest top of them all (a chain: the lowest tip),
fitted over 1 <= d <= the distance to the base (`--profile-align common`, the default); the
exponent with each structure measured from its own extreme, fitted over 1 <= d <= the shortest
structure's length, is given beside it (`own`). Summed at common heights, the exponent grows
with the number of structures summed (the taller ones' tops thin the profile's top).
A trend (taller with smaller J, ...) reproduces when it holds for every pair of neighbouring
cells (J=1000 to J=5, which the paper calls close, also holds when within 10%), partly when for most; a trend with a law (~1/B) reproduces only if its exponent does at each F. "Skinnier as F rises": the mean over a cell's towers of the spheres' rms horizontal distance from their centroid axis (`analysis.width`), a trend over the F cells. A support structure has grown where the median height stacked behind the edge is at least 2 sphere radii (at every F: reproduces; at some: partly). "Stalls at N": per run, the first n after which the reach grows by
less than 2 sphere radii (one sphere diameter) over the rest of the run (`analysis.stall_n`);
the cell's median over runs; a stall N within max(5, 50%) of the paper's reproduces. A run that
is "still lengthening" has its stall N in the last 20% of its robots. Table 1 cells: SR within
15 points and median within 30% (or both '-') reproduces; SR within 30 points is partly."""  # noqa: E501 (Markdown text: one paragraph per line)


VERDICTS = ("reproduces", "partly", "does not", "not run")
#: A cantilever's support structure has grown: a median of this many sphere radii stacked behind the edge.
SUPPORT_GROWN = 2.0


def tally(cards) -> dict[str, int]:
    """How many claims got each verdict (``VERDICTS``)."""
    return {v: sum(c["verdict"] == v for c in cards) for v in VERDICTS}


def exp_verdict(p, r2, target) -> str:
    """The verdict of an exponent ``p`` with fit ``r2`` against the paper's ``target`` (``RULES``)."""
    if p is None or not np.isfinite(p):
        return "not run"
    tol = max(1.0, abs(target))
    if abs(p - target) <= 0.1 * tol and r2 >= 0.9:
        return "reproduces"
    if abs(p - target) <= 0.25 * tol:
        return "partly"
    return "does not"


def fam(recs, structure, scale=1.0, B=3.0, J=5, Fs=PAPER_F):
    """{paper F: records at F = scale x F} for one structure at B, J (largest budget only)."""
    out = {}
    for F in Fs:
        r = an.select(recs, structure=structure, F=F * scale, B=B, J=J)
        if r:
            budget = max(x["robots"] for x in r)
            out[F] = [x for x in r if x["robots"] == budget]
    return out


def _runs(f: dict) -> str:
    if not f:
        return "none"
    return f"{sum(len(v) for v in f.values())} runs: " + ", ".join(f"F={k:g}: {len(v)}" for k, v in f.items())


def _mean(rs, field):
    return float(np.mean([r[field] for r in rs]))


def claim(section, text, paper, ours, runs, verdict, why=""):
    """One scorecard row: the structure, the claim, the paper's value and ours, the runs, the verdict, why."""
    return {"section": section, "claim": text, "paper": paper, "ours": ours, "runs": runs, "verdict": verdict,
            "why": why}


def final_law(recs, structure, field, target, paper_r2, text, scale):
    """A final figure's power law in F over the F family of ``structure`` (at ``scale`` x the paper's F)."""
    f = fam(recs, structure, scale)
    if len(f) < 2:
        return claim(structure, text, f"~F^{target:g} (R^2 {paper_r2})", "-", _runs(f), "not run")
    F = np.array(list(f)) * scale
    fit = an.power_fit(F, [_mean(v, field) for v in f.values()])
    means = ", ".join(f"{_mean(v, field):.1f}" for v in f.values())
    return claim(structure, text, f"~F^{target:g} (R^2 {paper_r2})",
                 f"F^{fit['p']:.2f} (R^2 {fit['r2']:.3f}); means {means}", _runs(f),
                 exp_verdict(fit["p"], fit["r2"], target))


def late_growth(recs, structure, field, target, kind, paper_r2, text, scale, n0=25):
    """After N = n0: a power law (kind 'power'), a straight line ('linear') or linear in log N ('log').

    'power' is judged by its exponent against ``target``; "grew linearly" ('linear', an intercept
    allowed) and 'log' claims by the R^2 of the straight line and a rising slope; the power law's
    exponent is reported beside it.
    """
    f = fam(recs, structure, scale)
    if not f:
        return claim(structure, text, f"R^2 {paper_r2}", "-", "none", "not run")
    per = []
    for F, rs in f.items():
        m, _ = an.mean_sd(an.growth(rs, field))
        n = np.arange(1, len(m) + 1)
        keep = n >= n0
        if keep.sum() < 3:
            continue
        if kind == "power":
            fit = an.power_fit(n[keep], m[keep])
            per.append((F, fit["p"], fit["r2"], 1.0))
        else:
            lin = an.linear_fit(n[keep] if kind == "linear" else np.log(n[keep]), m[keep])
            per.append((F, an.power_fit(n[keep], m[keep])["p"], lin["r2"], lin["m"]))
    if not per:
        return claim(structure, text, f"R^2 {paper_r2}", "-", _runs(f), "not run", "runs shorter than N=25")
    ours = "; ".join(f"F={F:g}: N^{p:.2f}, R^2 {r2:.3f}" for F, p, r2, _ in per)
    p_med = float(np.median([p for _, p, _, _ in per]))
    r2_med = float(np.median([r for _, _, r, _ in per]))
    if kind == "power":
        verdict = exp_verdict(p_med, r2_med, target)
        paper = f"~N^{target:g} (R^2 {paper_r2})"
    else:
        rising = all(slope > 0 for *_, slope in per)
        verdict = ("reproduces" if r2_med >= 0.9 else "partly" if r2_med >= 0.7 else "does not") if rising \
            else "does not"
        paper = f"~{'N' if kind == 'linear' else 'log N'} (R^2 {paper_r2})"
        ours += f" (R^2 of the straight line in {'N' if kind == 'linear' else 'log N'}" + \
            ("" if rising else "; not rising at every F") + ")"
    return claim(structure, text, paper, ours, _runs(f), verdict)


PROFILE_ALIGN = "common"  # how the shape claims sum structures: analysis.PROFILE_ALIGNS (--profile-align)


def shape_profile(rs, structure, align=None):
    """The profile the shape claims fit: ``analysis.profile`` as the scorecard takes it.

    The tower from its top; the chain from its tip (its lowest center),
    ignoring the part near the edge (above z = -3). ``align`` (default
    ``PROFILE_ALIGN``): ``common`` sums every structure at the same height
    from the highest top (or lowest tip) of them all, the paper's words;
    ``own`` measures each from its own.
    """
    return an.shape_profile(rs, structure, align or PROFILE_ALIGN)


def cell_reproduces(row) -> bool:
    """A Table 1 cell reproduces: success rate within 15 points, median within 30% (or both '-')."""
    p, o = row["paper"], row["ours"]
    med_ok = (p["median"] is None and o["median"] is None) or (
        p["median"] is not None and o["median"] is not None and abs(o["median"] - p["median"]) <= 0.3 * p["median"])
    return abs(o["success_rate"] - p["success_rate"]) <= 0.15 and med_ok


def profile_claim(recs, structure, target, paper_r2, text, scale):
    """The shape claim: the spheres' profile from the top (tower) or tip (chain) as a power of the distance."""
    f = fam(recs, structure, scale)
    if not f:
        return claim(structure, text, f"~d^{target:g} (mean R^2 {paper_r2})", "-", "none", "not run")
    fits, other = [], []
    alt = next(a for a in an.PROFILE_ALIGNS if a != PROFILE_ALIGN)
    for F, rs in f.items():
        d, c, dc = shape_profile(rs, structure)
        fit = an.profile_fit(d, c, dc)
        if np.isfinite(fit["p"]):
            fits.append((F, fit["p"], fit["r2"], an.fixed_power_r2(d[(d >= 1) & (d <= dc)],
                                                                   c[(d >= 1) & (d <= dc)], target)))
        p_alt = an.profile_fit(*shape_profile(rs, structure, alt))["p"]
        if np.isfinite(p_alt):
            other.append(f"{F:g}: {p_alt:.2f}")
    if not fits:
        return claim(structure, text, f"~d^{target:g}", "-", _runs(f), "not run", "structures too short to fit")
    ours = "; ".join(f"F={F:g}: d^{p:.2f} (R^2 {r2:.3f}; R^2 at p={target:g}: {r2f:.3f})" for F, p, r2, r2f in fits)
    p_med = float(np.median([x[1] for x in fits]))
    r2_mean = float(np.mean([x[2] for x in fits]))
    how = {"common": "summed at common heights", "own": "each from its own extreme"}
    return claim(structure, text, f"~d^{target:g} (mean R^2 {paper_r2})",
                 f"{how[PROFILE_ALIGN]}: {ours}; median p {p_med:.2f}, mean R^2 {r2_mean:.3f}"
                 f" ({how[alt]}: " + (", ".join(other) or "too short") + ")", _runs(f),
                 exp_verdict(p_med, r2_mean, target))


def steps_holding(values, means, sign, close=None) -> tuple[int, int]:
    """Of the steps between neighbouring ``values``' means, how many go the paper's way, and how many there are.

    A step goes the paper's way when the mean moves in direction ``sign``
    (+1 rising, -1 falling); the step between the pair ``close`` also when
    its two means are within 10% of each other (``trend_claim``).
    """
    holds = pairs = 0
    for (va, a), (vb, b) in zip(zip(values, means), zip(values[1:], means[1:])):
        pairs += 1
        near = close is not None and (va, vb) == tuple(close) and abs(b - a) <= 0.1 * abs(a)
        holds += bool((b - a) * sign > 0 or near)
    return holds, pairs


def steps_verdict(holds: int, pairs: int) -> str:
    """A direction claim's verdict from its steps: every step the paper's way, at least half, or fewer."""
    return "reproduces" if holds == pairs else "partly" if holds >= pairs / 2 else "does not"


def trend_claim(recs, structure, key, values, F_values, field, sign, text, paper, scale, exponent=None,
                close=None):
    """``field`` moves with ``key`` in direction ``sign`` (+1 rising, -1 falling) at each F.

    With ``exponent`` the paper also claims a power law in ``key``: the trend
    reproduces only if each F's fitted exponent does too. ``close``: a pair of
    neighbouring values the paper calls close (J=1000 and J=5): that step
    holds when the two means are within 10% of each other, or it goes the
    paper's way.
    """
    pairs = holds = 0
    parts, nruns, fits, affine = [], 0, [], []
    for F in F_values:
        means = []
        for v in values:
            kw = {"B": 3.0, "J": 5}
            kw[key] = v
            rs = an.select(recs, structure=structure, F=F * scale, **kw)
            nruns += len(rs)
            means.append(_mean(rs, field) if rs else None)
        if any(m is None for m in means):
            continue
        part = f"F={F:g}: " + ", ".join(f"{key}={v:g}: {m:.1f}" for v, m in zip(values, means))
        if exponent is not None:
            fit = an.power_fit(values, means)
            fits.append(fit)
            aff = an.linear_fit(1.0 / np.asarray(values, float), means)
            affine.append(aff["r2"])
            part += f" (~{key}^{fit['p']:.2f}, R^2 {fit['r2']:.2f}; a + b/{key}: R^2 {aff['r2']:.2f})"
        parts.append(part)
        h, n = steps_holding(values, means, sign, close)
        holds, pairs = holds + h, pairs + n
    if not pairs:
        return claim(structure, text, paper, "-", f"{nruns} runs", "not run", "the B/J cells were not swept")
    verdict = steps_verdict(holds, pairs)
    if exponent is not None and verdict == "reproduces":
        # the paper's law, not only its direction: every F's exponent must reproduce too
        if any(exp_verdict(f["p"], f["r2"], exponent) != "reproduces" for f in fits):
            verdict = "partly"
    why = ""
    if exponent is not None and affine and min(affine) >= 0.95 and verdict != "reproduces":
        why = f"linear in 1/{key} with an intercept (R^2 >= 0.95 at every F), not proportional to it"
    return claim(structure, text, paper, "; ".join(parts) + f" ({holds}/{pairs} steps in the paper's direction)",
                 f"{nruns} runs", verdict, why)


def towers_with_spheres(recs, scale=1.0) -> dict:
    """``fam``'s towers that hold spheres, by F: a tower without spheres is left out, not its cell."""
    f = {F: [r for r in rs if r.get("spheres")] for F, rs in fam(recs, "tower", scale).items()}
    return {F: rs for F, rs in f.items() if rs}


def skinnier_claim(recs, scale):
    """The tower "taller, skinnier" as F rises: the mean width (``analysis.width``) falls at every step in F."""
    f = towers_with_spheres(recs, scale)
    text, paper = "skinnier as F rises", "skinnier as F rises (Fig. 5)"
    if len(f) < 2:
        return claim("tower", text, paper, "-", _runs(f), "not run")
    means = [float(np.mean([an.width(r) for r in rs])) for rs in f.values()]
    holds, pairs = steps_holding(list(f), means, -1)
    verdict = steps_verdict(holds, pairs)
    ours = "rms width " + ", ".join(f"F={F:g}: {m:.1f}" for F, m in zip(f, means))
    return claim("tower", text, paper, f"{ours} ({holds}/{pairs} steps in the paper's direction)", _runs(f), verdict)


def cantilever_claims(recs, scale):
    """The cantilever's claims: where lengthening stops for F = 1, 2.5, 5, and F = 10, 25 keep lengthening."""
    out = []
    f = fam(recs, "cantilever", scale)
    paper = {1.0: 5, 2.5: 17, 5.0: 20}
    if not f:
        return [claim("cantilever", "lengthening stops after about N = 5, 17, 20 for F = 1, 2.5, 5", "5, 17, 20",
                      "-", "none", "not run")]
    stall = {F: [an.stall_n(r["growth"]["value"]) for r in rs] for F, rs in f.items()}
    med = {F: float(np.median(v)) for F, v in stall.items()}
    budget = {F: rs[0]["robots"] for F, rs in f.items()}
    got = [F for F in paper if F in med]
    ok_ = [abs(med[F] - paper[F]) <= max(5, 0.5 * paper[F]) for F in got]
    out.append(claim("cantilever", "lengthening stops after about N = 5, 17, 20 for F = 1, 2.5, 5",
                     "N = 5, 17, 20", ", ".join(f"F={F:g}: N={med[F]:.0f} (IQR {np.percentile(stall[F], 25):.0f}-"
                                                f"{np.percentile(stall[F], 75):.0f}), reach {_mean(f[F], 'value'):.1f}"
                                                for F in got),
                     _runs({F: f[F] for F in got}),
                     "not run" if not got else "reproduces" if all(ok_) else "partly" if any(ok_) else "does not"))
    late = [F for F in (10.0, 25.0) if F in med]
    keeps = [med[F] >= 0.8 * budget[F] for F in late]
    out.append(claim("cantilever", "F = 10 and 25 keep lengthening to the end of the run", "still lengthening at N=100",
                     ", ".join(f"F={F:g}: stall N={med[F]:.0f} of {budget[F]}" for F in late),
                     _runs({F: f[F] for F in late}),
                     "not run" if not late else "reproduces" if all(keeps) else "partly" if any(keeps) else "does not"))
    sup = {F: float(np.median([an.support_height(r) for r in rs])) for F, rs in f.items()}
    grows = [F for F, h in sup.items() if h >= SUPPORT_GROWN]
    out.append(claim("cantilever", "a support structure grows behind the edge",
                     "yes (becomes the main area of construction)",
                     "median height of robots stacked behind the edge: " +
                     ", ".join(f"F={F:g}: {h:.1f}" for F, h in sup.items()), _runs(f),
                     "reproduces" if len(grows) == len(sup) else "partly" if grows else "does not"))
    return out


def bridge_claims(recs, scale, paper_rows):
    """Table 1's cells (the Weibull median and variance, the success rate) and the bridge's trends."""
    rows = t1.table(recs, paper_rows, scale)
    done = [r for r in rows if r["ours"]]
    out = []
    if not done:
        return [claim("bridge", "Table 1", "21 cells", "-", "none", "not run")], rows
    good = sum(cell_reproduces(r) for r in done)
    part = sum(abs(r["ours"]["success_rate"] - r["paper"]["success_rate"]) <= 0.30 for r in done)
    n = len(done)
    out.append(claim("bridge", "Table 1 cells (median, variance, SR)", f"{len(rows)} cells",
                     f"{good} of {n} cells run reproduce, {part} within 30 SR points",
                     f"{sum(r['ours']['runs'] for r in done)} runs in {n} cells",
                     "reproduces" if good == n else "partly" if part >= n / 2 else "does not"))
    # higher F more reliable over wider gaps (B=3, J=5)
    sr = {(r["paper"]["F"], r["paper"]["gap"]): r["ours"]["success_rate"] for r in done
          if r["paper"]["B"] == 3.0 and r["paper"]["J"] == 5}
    steps = [(sr[(a, g)], sr[(b, g)]) for g in (25.0, 30.0) for a, b in ((5.0, 10.0), (10.0, 25.0))
             if (a, g) in sr and (b, g) in sr]
    if steps:
        holds = sum(b >= a for a, b in steps)
        flat = all(a == b == 0 for a, b in steps)
        out.append(claim("bridge", "higher F more reliable over wider gaps (SR at gaps 25, 30)",
                         "SR rises with F",
                         ", ".join(f"F={k[0]:g} gap {k[1]:g}: {100 * v:.0f}%" for k, v in sr.items()),
                         f"{len(sr)} cells", "does not" if flat else "reproduces" if holds == len(steps) else "partly",
                         "no bridge crossed at all" if flat else ""))
    # lower B and lower J more reliable over wider gaps (F=10 rows of Table 1)
    for key, values, fixed in (("B", (1.5, 3.0, 6.0), {"J": 5}), ("J", (2, 5, 10), {"B": 3.0})):
        cell = {}
        for r in done:
            p = r["paper"]
            if p["F"] == 10.0 and all(p[k] == v for k, v in fixed.items()) and p[key] in values:
                cell[(p[key], p["gap"])] = r["ours"]["success_rate"]
        steps = [(cell[(a, g)], cell[(b, g)]) for g in (25.0, 30.0) for a, b in zip(values, values[1:])
                 if (a, g) in cell and (b, g) in cell]
        text = f"lower {key} more reliable over wider gaps (SR at gaps 25, 30, F=10)"
        if not steps:
            out.append(claim("bridge", text, f"SR falls as {key} rises", "-", "none", "not run",
                             f"the Table 1 {key} rows were not run"))
            continue
        holds = sum(a >= b for a, b in steps)
        flat = all(a == b == 0 for a, b in steps)
        ours = ", ".join(f"{key}={k[0]:g} gap {k[1]:g}: {100 * v:.0f}%" for k, v in sorted(cell.items())
                         if k[1] in (25.0, 30.0))
        out.append(claim("bridge", text, f"SR falls as {key} rises", ours, f"{len(cell)} cells",
                         "does not" if flat else "reproduces" if holds == len(steps) else
                         "partly" if holds >= len(steps) / 2 else "does not",
                         "no bridge crossed at all" if flat else ""))
    return out, rows


def measure_scale(recs, paper_rows) -> tuple[float | None, str]:
    """F_ours / F_paper at which our gap-25 (B=3, J=5) Weibull median equals the paper's at F=10 (17.8)."""
    ref = next(p for p in paper_rows if (p["F"], p["B"], p["J"], p["gap"]) == (10.0, 3.0, 5, 25.0))
    pts = []
    for F in sorted({r["F"] for r in recs if r.get("scenario") == "bridge"}):
        rs = an.select(recs, scenario="bridge", F=F, B=3.0, J=5, gap=25.0)
        if rs:
            s = t1.cell_stats(rs)
            pts.append((F, s["median"]))
    txt = ", ".join(f"F={F:g}: {'-' if m is None else f'{m:.1f}'}" for F, m in pts)
    fin = [(F, m) for F, m in pts if m is not None]
    target = ref["median"]
    for (f0, m0), (f1, m1) in zip(fin, fin[1:]):
        if (m0 - target) * (m1 - target) <= 0 and m0 != m1:  # log-log interpolation between bracketing F
            t = (math.log(target) - math.log(m0)) / (math.log(m1) - math.log(m0))
            F_star = math.exp(math.log(f0) + t * (math.log(f1) - math.log(f0)))
            return F_star / 10.0, f"our gap-25 medians {txt}; median {target} at F = {F_star:.1f}"
    if fin and fin[0][1] <= target:
        return None, (f"our gap-25 medians {txt}: already at or below {target} at our smallest F "
                      f"(scale < {fin[0][0] / 10:g})")
    top = max((F for F, _ in pts), default=None)
    return None, (f"our gap-25 medians {txt}: no F run reaches the paper's {target}"
                  + (f" (scale > {top / 10:g})" if top else ""))


def scorecard(recs, scale, paper_rows):
    """Every claim of section 4 on ``recs`` at ``scale`` x the paper's F; and Table 1's rows."""
    c = []
    c.append(final_law(recs, "tower", "value", 0.5, "1.000", "final height ~ sqrt(F)", scale))
    c.append(final_law(recs, "tower", "peak_stress", 1.0, "0.999", "final peak stress ~ F", scale))
    c.append(late_growth(recs, "tower", "peak_stress", 1.0, "linear", "0.870", "after N=25, stress ~ N", scale))
    c.append(late_growth(recs, "tower", "value", 0.5, "power", "0.983", "after N=25, height ~ sqrt(N)", scale))
    c.append(profile_claim(recs, "tower", 2.0, "0.992", "spheres near a height ~ (distance from top)^2", scale))
    c.append(skinnier_claim(recs, scale))
    for field, name in (("peak_stress", "stress"), ("value", "height")):
        c.append(trend_claim(recs, "tower", "B", (1.5, 3.0, 6.0, 10.0), (2.5, 5.0), field, -1,
                             f"{name} falls with B (~1/B)", "~1/B (R^2 0.993, 0.976)", scale, exponent=-1.0))
    c.append(trend_claim(recs, "tower", "J", (1000, 5, 2, 1), (2.5, 5.0), "value", +1,
                         "smaller J taller (J=5 close to J=1000)", "taller as J falls", scale, close=(1000, 5)))
    # "towers became taller and experienced higher stresses as J decreased"
    c.append(trend_claim(recs, "tower", "J", (1000, 5, 2, 1), (2.5, 5.0), "peak_stress", +1,
                         "smaller J more stressed (J=5 close to J=1000)", "more stressed as J falls", scale,
                         close=(1000, 5)))
    c.append(final_law(recs, "chain", "peak_stress", 1.0, "0.998", "final stress ~ F", scale))
    c.append(final_law(recs, "chain", "value", 0.75, "0.999", "length ~ F^0.75", scale))
    c.append(profile_claim(recs, "chain", 1.75, "0.992", "shape ~ (distance from tip)^1.75", scale))
    c.append(late_growth(recs, "chain", "peak_stress", 0, "log", "0.970", "after N=25, stress ~ log N", scale))
    c.append(late_growth(recs, "chain", "value", 0, "log", "0.901", "after N=25, length ~ log N", scale))
    # "B and J as the tower" (the paper, for the chain and the cantilever)
    for structure, name in (("chain", "length"), ("cantilever", "reach")):
        fields = (("peak_stress", "stress"), ("value", name)) if structure == "chain" else (("value", name),)
        for field, what in fields:
            c.append(trend_claim(recs, structure, "B", (1.5, 3.0, 6.0, 10.0), (2.5, 5.0), field, -1,
                                 f"{what} falls with B (as the tower, ~1/B)", "as the tower", scale, exponent=-1.0))
        c.append(trend_claim(recs, structure, "J", (1000, 5, 2, 1), (2.5, 5.0), "value", +1,
                             f"smaller J {'longer' if structure == 'chain' else 'reaches further'} (as the tower, "
                             "J=5 close to J=1000)", "as the tower", scale, close=(1000, 5)))
        if structure == "chain":  # "smaller values of J correspond to higher stresses and longer chains"
            c.append(trend_claim(recs, structure, "J", (1000, 5, 2, 1), (2.5, 5.0), "peak_stress", +1,
                                 "smaller J more stressed (as the tower, J=5 close to J=1000)", "as the tower",
                                 scale, close=(1000, 5)))
    c += cantilever_claims(recs, scale)
    b, rows = bridge_claims(recs, scale, paper_rows)
    return c + b, rows


def set_profile_align(align: str) -> None:
    """How the shape claims sum structures from now on (``analysis.PROFILE_ALIGNS``)."""
    global PROFILE_ALIGN
    PROFILE_ALIGN = align
