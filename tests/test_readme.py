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
