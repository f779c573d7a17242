"""The layers of the package: the core imports no engine, imports run downwards, no cycles.

Layers, lowest first: ``core`` (engine-free), ``sim`` (Bullet), ``media``,
``experiments``, and the commands (``scenario.py``, ``gait.py``); ``cli.py``
holds the argument types every command uses (the commands in
``experiments`` too) and imports only the core. The import graph is read
from the source (every import, also those inside functions, which are
dependencies too), so a lazy import cannot hide a cycle.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "rb_bullet"
ENGINE = ("pybullet", "pybullet_utils", "pybullet_data")

#: What each layer may import (besides the package's own ``__init__``).
ALLOWED = {
    "core": {"core"},
    "cli": {"core"},
    "sim": {"core", "sim"},
    "media": {"core", "sim", "media"},
    "experiments": {"core", "sim", "media", "experiments", "cli"},
    "commands": {"core", "sim", "media", "experiments", "cli", "commands"},
}

_BLOCK = f"""
import importlib, pkgutil, sys

class Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {ENGINE!r}:
            raise ImportError(name + " is blocked")

sys.meta_path.insert(0, Blocked())
"""


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if len(parts) == 1:
        return None                       # the package's __init__: imports nothing
    if parts[1] in ("core", "sim", "media", "experiments"):
        return parts[1]
    return "cli" if parts[1] == "cli" else "commands"


def _type_checking_only(tree: ast.AST) -> set[int]:
    """Ids of the import nodes under ``if TYPE_CHECKING:`` (no runtime dependency)."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            ids |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return ids


def _imports(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``module`` imports (at any depth of its code)."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_only(tree)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        out |= {n for n in names if n.split(".")[0] == "rb_bullet" and n in modules}
    return out - {module}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def test_every_core_module_imports_with_pybullet_blocked():
    core = sorted(m for m in _modules() if m.startswith("rb_bullet.core"))
    code = _BLOCK + f"""
for name in {core!r}:
    importlib.import_module(name)
print(sorted(m for m in sys.modules if m.startswith("rb_bullet.") and not m.startswith("rb_bullet.core")))
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["[]"]        # and nothing of the other layers came with it
    assert len(core) > 15


def test_imports_run_downwards():
    bad = [f"{m} ({_layer(m)}) imports {d} ({_layer(d)})" for m, deps in _graph().items() for d in sorted(deps)
           if _layer(m) is not None and _layer(d) is not None and _layer(d) not in ALLOWED[_layer(m)]]
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_the_sweep_module_imports_neither_engine_nor_numpy():
    """Its workers import them, not the driver that only schedules runs."""
    code = "import sys, rb_bullet.experiments.sweep; print('pybullet' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_the_architecture_page_names_every_module():
    """docs/architecture.md's layout names each module of the package (its ``*_study.py`` as a pattern)."""
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text().split("## Layout", 1)[1].split("```")[1]
    names = set(re.findall(r"[\w*]+\.py", text))
    missing = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                     if p.parent.name not in ("bench", "__pycache__") and p.name not in ("__init__.py", "__main__.py")
                     and p.name not in names and not (p.name.endswith("_study.py") and "*_study.py" in names))
    assert not missing, f"docs/architecture.md's layout does not name {missing}"
