"""The committed scorecards are what their own commands make of the stored records.

docs/results.md (100 a cell) and docs/results10.md (10 a cell): a clean clone regenerates both, line for line.
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _command(page: Path) -> list[str]:
    """The arguments of the command that the page says made it (its third line), without the program's name."""
    line = page.read_text().splitlines()[2]
    found = re.search(r"by `python tools/results.py ([^`]+)`", line)
    assert found, f"{page.name} does not say the command that made it: {line[:120]!r}"
    return shlex.split(found.group(1))


def _body(text: str) -> list[str]:
    """The page without its provenance line (date, command) and its figure links (relative to where it lies)."""
    lines = text.split("\n## Figures\n", 1)[0].splitlines()
    return lines[:2] + lines[3:]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["results10.md", "results.md"])
def test_the_committed_scorecard_is_what_its_command_makes(name, tmp_path, monkeypatch):
    from rb_bullet.experiments import scorecard

    page = ROOT / "docs" / name
    args = _command(page)
    assert "--out" in args and args[args.index("--out") + 1] == f"docs/{name}"
    args[args.index("--out") + 1] = str(tmp_path / name)
    args = [a for a in args if a != "--draw"]  # link the committed figures; do not draw over them
    monkeypatch.chdir(ROOT)
    assert scorecard.main(args) == 0
    made, committed = (tmp_path / name).read_text(), page.read_text()
    assert _body(made) == _body(committed), f"docs/{name} is not what its command makes: rerun it"
    figures = re.findall(r"!\[(\w+)\]", committed.split("\n## Figures\n", 1)[1])
    assert figures == re.findall(r"!\[(\w+)\]", made.split("\n## Figures\n", 1)[1]) and figures
