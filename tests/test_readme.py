"""The README's quickstart stays true: two commands, and CI runs exactly them."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _quickstart():
    text = (ROOT / "README.md").read_text()
    sec = text.split("## Quickstart", 1)[1]
    block = re.search(r"```bash\n(.*?)```", sec, re.S).group(1)
    return [ln.strip() for ln in block.splitlines() if ln.strip()]


def test_quickstart_is_two_commands():
    cmds = _quickstart()
    assert len(cmds) == 2
    assert cmds[0].startswith("pip install . && python -m rb_bullet.scenario ")
    assert cmds[1].startswith('pip install ".[test]" && python -m pytest')


def test_ci_runs_the_readme_commands():
    ci = (ROOT / ".ci" / "run").read_text()
    install, test = _quickstart()[1].split(" && ")
    assert install in ci
    assert any(ln.strip() == test for ln in ci.splitlines())
    assert "exit 5" in ci or '-eq 5' in ci  # "no tests" must fail


def test_readme_names_every_bundled_scenario():
    from rb_bullet.core.config import registry
    text = (ROOT / "README.md").read_text()
    for name in registry():
        assert f"| {name} |" in text


# The README's summary of docs/results.md: each figure it quotes, and the scorecard row that holds it.
# (README phrase, the start of a docs/results.md line, what that line must say)
PAPER_CLAIMS = [
    ("height grows as F^0.67", "| tower | final height ~ sqrt(F) |", ["F^0.67 (R^2"]),
    ("peak stress as F^0.92", "| tower | final peak stress ~ F |", ["F^0.92 (R^2", "**reproduces**"]),
    ("J=5 close to J=1000 (as in the paper)", "| tower | smaller J taller", ["**reproduces**"]),
    ("10 claims reproduce, 12 partly and 3 do not", "Verdicts: ", ["reproduces 10, partly 12, does not 3, not run 0"]),
    ("grows as d^1.96 from the top (median over F: d^2.21 at F = 1 to d^1.40 at F = 25", "| tower | spheres near",
     ["F=1: d^2.21 ", "F=25: d^1.40 ", "median p 1.96, mean R^2 0.873", "**partly**"]),
    ("each tower from its own top is a spire (d^0.80-1.21 for F = 2.5 to 25)", "| tower | spheres near",
     ["2.5: 1.21, 5: 0.97, 10: 0.85, 25: 0.80"]),
    ("grows more slowly than sqrt(N) (N^0.03-0.38)", "| tower | after N=25, height",
     ["F=1: N^0.03", "F=10: N^0.38", "**does not**"]),
    ("(R^2 0.74-0.91 for F = 2.5, 5 and 25", "| tower | after N=25, stress",
     ["F=2.5: N^0.31, R^2 0.740", "F=25: N^0.44, R^2 0.909", "F=1: N^0.12, R^2 0.148", "F=10: N^0.08, R^2 0.442",
      "**partly**"]),
    ("length grows as F^0.71 (paper: F^0.75), stress as F^0.71", "| chain | length ~ F^0.75 |",
     ["F^0.71 (R^2", "**reproduces**"]),
    ("stress as F^0.71 (paper: F)", "| chain | final stress ~ F |", ["F^0.71 (R^2", "**does not**"]),
    ("(the straight line in log N, R^2 0.76-0.995)", "| chain | after N=25, length",
     ["R^2 0.764", "R^2 0.995", "**reproduces**"]),
    ("grows as J falls (6 of 6 steps)", "| chain | smaller J longer", ["(6/6 steps", "**reproduces**"]),
    ("grows as d^1.50 from the tip (median; d^1.31-1.56 at every F", "| chain | shape ~",
     ["F=1: d^1.56 ", "F=5: d^1.31 ", "median p 1.50", "**partly**"]),
    ("tip d^0.46-0.68", "| chain | shape ~", ["2.5: 0.56, 5: 0.68, 10: 0.61, 25: 0.46"]),
    ("(N = 2, 2, 5 for F = 1, 2.5, 5; paper: about 5, 17, 20)", "| cantilever | lengthening stops",
     ["F=1: N=2 ", "F=2.5: N=2 ", "F=5: N=5 "]),
    ("at F = 10 and 25 it stalls too, later (N = 20 and 42 of 60 robots", "| cantilever | F = 10 and 25",
     ["F=10: stall N=20 of 60, F=25: stall N=42 of 60", "**does not**"]),
    ("a support structure grows behind the edge", "| cantilever | a support structure", ["**reproduces**"]),
    ("higher F, lower B and lower J cross more reliably", "| bridge | higher F more reliable", ["**reproduces**"]),
    ("higher F, lower B and lower J cross more reliably", "| bridge | lower B more reliable", ["**reproduces**"]),
    ("higher F, lower B and lower J cross more reliably", "| bridge | lower J more reliable", ["**reproduces**"]),
    ("9 of Table 1's 21 cells reproduce", "| bridge | Table 1 cells",
     ["9 of 21 cells run reproduce, 14 within 30 SR points"]),
    ("(medians 6.6 / 14.5 and 6.4 / 15.2 robots", "| 10 | 3 | 2 |", ["| 6.6 / ", "| 14.5 / ", "100% (10 of 10"]),
    ("(medians 6.6 / 14.5 and 6.4 / 15.2 robots", "| 10 | 1.5 | 5 |", ["| 6.4 / ", "| 15.2 / "]),
    ("F = 10 crosses in 6 of 10 runs within 100 robots", "| 10 | 3 | 5 |",
     ["60% (6 of 10 crossed, cap 100)", "| - / - / 0% (0 of 10 crossed, cap 100) | 49.0"]),
    ("at F = 5 the gap of 20 is crossed in 30%", "| 5 | 3 | 5 |", ["30% (3 of 10 crossed"]),
    ("(gaps 20 / 25 / 30: medians 6.0 / 7.4 / 8.5 robots", "| 25 | 3 | 5 |", ["| 6.0 / ", "| 7.4 / ", "| 8.5 / "]),
    ("the gap of 25 at F = 10 is crossed in 7 of 10", "| 10 | 3 | 5 |", ["70% (7 of 10 crossed, cap 100)"]),
    ("d^1.01-1.07 there", "| chain | shape ~", ["F=1: d^1.07 ", "F=2.5: d^1.01 "]),
    ("the scorecard gives 8 / 15 / 2, the same verdict for 20 of 25 claims, and 6 Table 1 cells", "Second set: ",
     ["reproduces 8, partly 15, does not 2, not run 0; the same verdict for 20 of 25 claims; "
      "Table 1 cells reproducing: 6 (first set 9)"]),
]


def test_readme_quotes_the_scorecard():
    """Every figure of the README's "Against the paper" is the one docs/results.md (the scorecard) gives."""
    readme = " ".join((ROOT / "README.md").read_text().split("### Against the paper", 1)[1]
                      .split("\n### ", 1)[0].split())
    assert "`docs/results.md`" in readme
    results = (ROOT / "docs" / "results.md").read_text().splitlines()
    for phrase, start, fragments in PAPER_CLAIMS:
        assert phrase in readme, f"the README no longer says {phrase!r}"
        lines = [ln for ln in results if ln.startswith(start)]
        assert lines, f"docs/results.md has no line starting {start!r}"
        assert any(all(f in ln for f in fragments) for ln in lines), \
            f"docs/results.md's {start!r} does not say {fragments} (README: {phrase!r})"


def test_tests_the_readme_names_exist():
    """A claim that names the test holding it names one that exists."""
    text = (ROOT / "README.md").read_text()
    files = set(re.findall(r"tests/(test_\w+\.py)", text))
    names = set(re.findall(r"`(?:tests/test_\w+\.py::)?(test_\w+)`", text)) - {f[:-3] for f in files}
    assert files and names
    sources = {p.name: p.read_text() for p in (ROOT / "tests").glob("test_*.py")}
    assert files <= set(sources), f"the README names missing test files {files - set(sources)}"
    defined = set(re.findall(r"^def (test_\w+)", "\n".join(sources.values()), flags=re.M))
    assert names <= defined, f"the README names tests that do not exist: {sorted(names - defined)}"
