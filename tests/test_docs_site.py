"""The documentation site: ``mkdocs build --strict`` passes, fails on a broken link, and its pages render.

The site is built once per module into a temporary folder (never into the
checkout). Its start page and one API reference page are opened from
file:// URLs in Debian's ``chromium-headless-shell`` (``.ci/run`` installs
it), as ``tests/test_view.py`` opens the viewer: skipped only where the
browser or MkDocs is missing and ``CI`` is not ``true``; under CI either
missing fails.
"""
from __future__ import annotations

import html
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
WINDOW = (1440, 900)  # wide enough for Material's navigation column


def _need(what: str, found: bool, install: str):
    if found:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI: {what} is missing; {install}")
    pytest.skip(f"{what} is missing ({install})")


def _mkdocs(config: Path, site: Path) -> subprocess.CompletedProcess:
    _need("MkDocs", importlib.util.find_spec("mkdocs") is not None, 'pip install ".[docs]"')
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


def _nav_pages(nav) -> list[str]:
    """Every page file the nav names, in order."""
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += _nav_pages(value) if isinstance(value, list) else [value]
    return out


def _html(page: str) -> str:
    """The built file of a page (``api/config.md`` -> ``api/config/index.html``)."""
    stem = page[:-3]
    return "index.html" if stem == "index" else f"{stem.removesuffix('/index')}/index.html"


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("docs") / "site"
    p = _mkdocs(REPO / "mkdocs.yml", out)
    assert p.returncode == 0, p.stderr[-4000:]
    return out


@pytest.fixture(scope="module")
def nav() -> list[str]:
    yaml = pytest.importorskip("yaml")
    return _nav_pages(yaml.safe_load((REPO / "mkdocs.yml").read_text())["nav"])


def test_every_nav_page_is_built(site, nav):
    assert "index.md" in nav and "api/config.md" in nav and "results.md" in nav
    missing = [page for page in nav if not (site / _html(page)).is_file()]
    assert not missing, f"pages in the nav that were not built: {missing}"
    assert not (REPO / "site").exists() or "site/" in (REPO / ".gitignore").read_text()


def test_config_is_strict():
    text = (REPO / "mkdocs.yml").read_text()
    assert "strict: true" in text
    for check in ("omitted_files", "absolute_links", "unrecognized_links", "anchors"):
        assert f"  {check}: warn" in text, f"mkdocs.yml: validation of {check} is off"


def _link_tree(src: Path, dst: Path, broken: dict[str, str]):
    """``dst`` mirrors ``src`` by symbolic links, but for the files in ``broken`` (relative paths: their text)."""
    dst.mkdir()
    for entry in src.iterdir():
        inside = {k.partition("/")[2]: v for k, v in broken.items() if k.startswith(entry.name + "/")}
        if entry.name in broken:
            (dst / entry.name).write_text(broken[entry.name])
        elif inside:
            _link_tree(entry, dst / entry.name, inside)
        else:
            (dst / entry.name).symlink_to(entry)


@pytest.mark.parametrize("page, line, says", [
    ("index.md", "[a page that is not there](no-such-page.md)", "no-such-page.md"),
    ("index.md", "[a missing section](model.md#no-such-section)", "no-such-section"),
    ("api/index.md", "::: rb_bullet.core.no_such_module", "no_such_module"),
])
def test_a_broken_reference_fails_the_build(tmp_path, page, line, says):
    """What CI's --strict guards against: the same config and pages, one page with one bad line added."""
    _link_tree(REPO / "docs", tmp_path / "docs", {page: (REPO / "docs" / page).read_text() + f"\n{line}\n"})
    config = tmp_path / "mkdocs.yml"
    text = (REPO / "mkdocs.yml").read_text()
    assert "\ndocs_dir: docs\n" in text
    config.write_text(text.replace("\ndocs_dir: docs\n", f"\ndocs_dir: {tmp_path / 'docs'}\n"))
    p = _mkdocs(config, tmp_path / "site")
    assert p.returncode != 0, "a broken reference built without an error"
    assert says in p.stderr, p.stderr[-3000:]


# ---- the built pages in a real browser ----

def _browser() -> str:
    path = next((shutil.which(name) for name in BROWSERS if shutil.which(name)), None)
    _need("a headless Chromium", path is not None, "apt-get install chromium-headless-shell")
    return path


def _chromium(url: str, *args: str) -> subprocess.CompletedProcess:
    browser = _browser()
    headless = [] if browser.endswith("chromium-headless-shell") else ["--headless"]
    cmd = [browser, *headless, "--no-sandbox", f"--window-size={WINDOW[0]},{WINDOW[1]}", "--hide-scrollbars",
           "--virtual-time-budget=5000", "--enable-logging=stderr", "--v=0", *args, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _console(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln or "Uncaught" in ln]


def _render(page: Path, png: Path) -> tuple[str, np.ndarray]:
    """The page's DOM after its scripts ran, and a screenshot of it."""
    dom = _chromium(page.as_uri(), "--dump-dom")
    assert dom.returncode == 0 and "</html>" in dom.stdout, dom.stderr[-2000:]
    assert not _console(dom.stderr), _console(dom.stderr)
    shot = _chromium(page.as_uri(), f"--screenshot={png}")
    assert png.is_file() and png.stat().st_size > 0, shot.stderr[-2000:]
    img = cv2.imread(str(png))
    assert img is not None and img.shape[:2] == (WINDOW[1], WINDOW[0])
    return dom.stdout, img


def _text(dom: str) -> str:
    """The page's text: its tags dropped (code is highlighted token by token), entities decoded."""
    return html.unescape(re.sub(r"<[^>]+>", "", dom))


def _drawn(img: np.ndarray) -> float:
    """The share of pixels that are not the page's background (its most common color)."""
    flat = img.reshape(-1, 3)
    colors, counts = np.unique(flat, axis=0, return_counts=True)
    background = colors[counts.argmax()]
    return float(np.any(np.abs(flat.astype(int) - background.astype(int)) > 24, axis=1).mean())


def test_start_page_renders_in_headless_chromium(site, tmp_path):
    dom, img = _render(site / "index.html", tmp_path / "start.png")
    assert "<title>rb_bullet</title>" in dom
    text = _text(dom)
    assert "Quickstart" in text and "pip install . && python -m rb_bullet.scenario tower" in text
    assert 'src="tower100.png"' in dom and (site / "tower100.png").is_file()
    assert 'href="api/"' in dom  # the navigation reaches the API reference
    assert _drawn(img) > 0.05  # text, the header bar and the picture, not a blank page


def test_api_page_renders_in_headless_chromium(site, tmp_path):
    dom, img = _render(site / "api" / "config" / "index.html", tmp_path / "api.png")
    assert "<title>rb_bullet.core.config - rb_bullet</title>" in dom
    for symbol in ("Scenario", "Scenario.with_overrides", "Params", "parse", "get", "load"):
        assert f'id="rb_bullet.core.config.{symbol}"' in dom, f"the API page has no entry for {symbol}"
    # the readings have a page of their own, as their module
    readings = (site / "api" / "readings" / "index.html").read_text()
    assert 'id="rb_bullet.core.readings.Model"' in readings and 'id="rb_bullet.core.readings.GaitParams"' in readings
    assert "A copy with command-line values applied" in _text(dom)  # Scenario.with_overrides's docstring
    assert _drawn(img) > 0.05
