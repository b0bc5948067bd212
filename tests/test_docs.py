"""The Sphinx docs build with warnings as errors, cover the public API, and the tour runs."""

import importlib
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TOUR = sorted((DOCS / "tour").glob("*.rst"))


def _env(*paths):
    return {**os.environ, "MPLBACKEND": "Agg",
            "PYTHONPATH": os.pathsep.join([*map(str, paths), str(ROOT),
                                           os.environ.get("PYTHONPATH", "")])}


def _build(src: Path, out: Path, confdir: Path | None = None):
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html"]
    if confdir is not None:
        cmd += ["-c", str(confdir)]
    return subprocess.run(cmd + [str(src), str(out)], capture_output=True, text=True,
                          env=_env(src), timeout=900)


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    res = _build(DOCS, out)
    assert res.returncode == 0, res.stderr[-5000:]
    return out


def test_docs_build_with_warnings_as_errors(html):
    assert (html / "index.html").exists()
    for page in ("api/proxreg.html", "api/proxreg_rl.html", "cli.html", "format.html",
                 *[f"tour/{p.stem}.html" for p in TOUR]):
        assert (html / page).exists(), page


def _documented_ids(html: Path) -> set[str]:
    ids = set()
    for page in (html / "api").glob("*.html"):
        ids |= set(re.findall(r'<dt class="sig sig-object py" id="([^"]+)"', page.read_text()))
    ids |= set(re.findall(r'id="([^"]+)"', (html / "format.html").read_text()))
    return ids


@pytest.mark.parametrize("package, modules", [
    ("proxreg", ["proxreg", "proxreg.nvi", "proxreg.plot", "proxreg.stream", "proxreg.fast",
                 "proxreg.torch", "proxreg.io"]),
    ("proxreg_rl", ["proxreg_rl.systems", "proxreg_rl.policies", "proxreg_rl.rollout",
                    "proxreg_rl.enac", "proxreg_rl.constraints", "proxreg_rl.learners",
                    "proxreg_rl.envs", "proxreg_rl.wrappers", "proxreg_rl.plots"]),
])
def test_every_public_name_is_in_the_reference(html, package, modules):
    ids = _documented_ids(html)
    missing = []
    for name in modules:
        mod = importlib.import_module(name)
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if isinstance(obj, type(sys)):  # a submodule listed in __all__
                continue
            if not any(i == f"{name}.{attr}" or i.endswith(f".{attr}") for i in ids):
                missing.append(f"{name}.{attr}")
    assert not missing, missing


def test_a_broken_docstring_fails_the_build(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "broken_mod.py").write_text(textwrap.dedent('''
        def f(x):
            """Do something.

            Parameters
            ----------
            x : int
                  An unexpectedly
              indented description.

            ======  =====
            a       b
            ======  =====
            ``too long for its column``  1
            ======  =====
            """
    '''))
    (tmp_path / "src" / "index.rst").write_text("t\n=\n\n.. automodule:: broken_mod\n"
                                                "   :members:\n")
    res = _build(tmp_path / "src", tmp_path / "out", confdir=DOCS)
    assert res.returncode != 0
    assert "broken_mod" in res.stderr and ("ERROR" in res.stderr or "WARNING" in res.stderr)


def _python_blocks(text: str) -> list[str]:
    blocks = []
    for m in re.finditer(r"^\.\. code-block:: python\n\n((?:(?: {4}.*)?\n)+)", text, re.M):
        blocks.append(textwrap.dedent(m.group(1)))
    return blocks


def test_the_tour_has_pages():
    assert len(TOUR) >= 3
    for page in TOUR:
        assert _python_blocks(page.read_text()), page.name


@pytest.mark.parametrize("page", TOUR, ids=[p.stem for p in TOUR])
def test_tour_page_runs(page, tmp_path):
    code = "\n".join(_python_blocks(page.read_text()))
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, f"{page.name}:\n{res.stderr[-3000:]}"
