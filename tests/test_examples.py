"""Every example runs top to bottom (as a user would run it), quickly, and exits 0."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


def test_examples_are_present():
    assert len(EXAMPLES) >= 6


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(path, tmp_path):
    if "import torch" in path.read_text() and importlib.util.find_spec("torch") is None:
        pytest.skip("needs torch (pip install 'proxreg[torch]')")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (
        f"{path.name} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    assert proc.stdout.strip(), f"{path.name} printed nothing"
    # examples that draw save their picture in the working directory
    for png in tmp_path.glob("*.png"):
        assert png.stat().st_size > 10_000
