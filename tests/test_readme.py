"""Every ```python block of the README runs as it stands, in a fresh interpreter."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"^```python\n(.*?)^```$", README, flags=re.S | re.M)


def _line(block: str) -> int:
    return README[:README.index(block)].count("\n") + 1


def test_the_readme_has_python_snippets():
    assert len(BLOCKS) >= 8
    # no indented (unfenced, hence unchecked) code blocks are left
    body = re.sub(r"^```.*?^```$", "", README, flags=re.S | re.M)
    indented = [m.group(0) for m in re.finditer(r"\n\n((?: {4}\S.*\n)+)", body)]
    assert not indented, indented[:2]


@pytest.mark.parametrize("block", BLOCKS, ids=[f"line{_line(b)}" for b in BLOCKS])
def test_snippet_runs(block, tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, f"README line {_line(block)}:\n{res.stderr[-3000:]}"


def test_nothing_outside_the_repository_is_referenced():
    for pattern in (r"DESIGN\.md", r"research note", r"\.\./", r"/work/", r"shared/"):
        assert not re.search(pattern, README), pattern
    for target in re.findall(r"\]\(([^)#]+)\)", README):  # relative links resolve
        if "://" not in target:
            assert (ROOT / target).exists(), target
    assert "pip install 'proxreg[" not in README  # not on PyPI: from a checkout, -e ".[...]"
