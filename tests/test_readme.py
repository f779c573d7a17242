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
    ("height grows as F^0.68", "| tower | final height ~ sqrt(F) |", ["F^0.68 (R^2"]),
    ("peak stress as F^0.86", "| tower | final peak stress ~ F |", ["F^0.86 (R^2"]),
    ("J=5 close to J=1000 (as in the paper)", "| tower | smaller J taller", ["**reproduces**"]),
    ("7 claims reproduce, 16 partly and 2 do not", "Verdicts: ", ["reproduces 7, partly 16, does not 2, not run 0"]),
    ("(median R^2 0.74) with a large intercept (a power law N^0.13-0.28)", "| tower | after N=25, stress",
     ["F=1: N^0.13", "F=5: N^0.28", "R^2 0.739 (R^2 of the straight line in N)", "**partly**"]),
    ("the scorecard gives 7 / 14 / 4, the same verdict for 21 of 25 claims and the same 3 Table 1 cells",
     "Second set: ", ["reproduces 7, partly 14, does not 4, not run 0; the same verdict for 21 of 25 claims; "
                      "Table 1 cells reproducing: 3 (first set 3)"]),
    ("its length law F^0.64 against F^0.70", "| chain | length ~ F^0.75 | **reproduces** | F^0.70",
     ["| **partly** | F^0.64 (R^2"]),
    ("grows as d^2.02 from the top (median over F: d^2.53 at F = 1 to d^1.56 at F = 25", "| tower | spheres near",
     ["F=1: d^2.53 ", "F=25: d^1.56 ", "median p 2.02, mean R^2 0.883", "**partly**"]),
    ("d^1.72 at F = 2.5 and 5, d^1.05-1.16 at F = 10 and 25", "| chain | shape ~",
     ["F=2.5: d^1.72 ", "F=5: d^1.72 ", "F=10: d^1.05 ", "F=25: d^1.16 ", "median p 1.44", "**partly**"]),
    ("length grows as F^0.70 (paper: F^0.75), stress as F^0.72", "| chain | length ~ F^0.75 |", ["F^0.70 (R^2"]),
    ("stress as F^0.72", "| chain | final stress ~ F |", ["F^0.72 (R^2", "**does not**"]),
    ("length grows as J falls in 5 of 6", "| chain | smaller J longer", ["(5/6 steps"]),
    ("(gap 20 / 25 / 30 at F=25: 100% / 100% / 90% within 100 robots", "| bridge | higher F more reliable",
     ["F=25 gap 20: 100%, F=25 gap 25: 100%, F=25 gap 30: 90%"]),
    ("medians 5.8 / 12.8 / 26.3 robots", "| 25 | 3 | 5 | 5.8 /",
     ["100% (10 of 10", "| 12.8 / ", "| 26.3 / "]),
    ("3 of Table 1's 21 cells reproduce", "| bridge | Table 1 cells",
     ["3 of 21 cells run reproduce, 12 within 30 SR points"]),
    ("at F = 10 crosses in 0 of 10 runs within 100 robots", "| 10 | 3 | 5 |",
     ["| - / - / 0% (0 of 10 crossed, cap 100) | 17.8"]),
    ("lower B and lower J cross more reliably", "| bridge | lower B more reliable", ["**reproduces**"]),
    ("lower B and lower J cross more reliably", "| bridge | lower J more reliable", ["**reproduces**"]),
    ("a support structure grows behind the edge", "| cantilever | a support structure", ["**reproduces**"]),
    ("(N = 1, 2, 6 for F = 1, 2.5, 5; paper: about 5, 17, 20)", "| cantilever | lengthening stops",
     ["F=1: N=1 ", "F=2.5: N=2 ", "F=5: N=6 "]),
    ("at F = 10 and 25 it stalls too, later (N = 12 and 42 of 60 robots", "| cantilever | F = 10 and 25",
     ["F=10: stall N=12 of 60, F=25: stall N=42 of 60", "**does not**"]),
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
