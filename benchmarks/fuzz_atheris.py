"""A short coverage-guided fuzz run (atheris) of ``from_dict`` and ``project``.

Each input (mutated from a few seed documents) is decoded as JSON into a set document and a
point; ``from_dict`` and ``project`` (time limit 1 s, 200 nodes) may only raise
``ProxregError`` subclasses, and a certified answer must be a member of the set. Anything
else is a finding: atheris stops and prints the input.

Run: ``pip install atheris`` (the ``fuzz`` extra; it builds here on CPython 3.11) then
``PYTHONPATH=. python benchmarks/fuzz_atheris.py -atheris_runs=20000`` (prints the counts).
"""

from __future__ import annotations

import atexit
import json
import sys

import atheris

with atheris.instrument_imports():
    import numpy as np

    import proxreg as pr

COUNTS = {"inputs": 0, "json": 0, "sets": 0, "projected": 0, "certified": 0, "errors": 0}


def one_input(data: bytes) -> None:
    COUNTS["inputs"] += 1
    text = data.decode("utf-8", errors="ignore")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        return
    COUNTS["json"] += 1
    if isinstance(doc, dict) and "x" in doc:
        x, doc = doc.pop("x"), doc.get("set", doc)
    else:
        x = [0.3, 0.1]
    try:
        K = pr.from_dict(doc)
        COUNTS["sets"] += 1
        r = pr.project(K, x if np.ndim(x) else [x], time_limit=1.0, max_nodes=200)
    except pr.ProxregError:
        COUNTS["errors"] += 1
        return
    except ValueError as exc:  # np.ndim of a ragged x: the harness's own conversion
        if "inhomogeneous" in str(exc):
            return
        raise
    COUNTS["projected"] += 1
    if r.status is pr.Status.OPTIMAL:
        COUNTS["certified"] += 1
        floor = 4 * float(np.spacing(np.abs(r.x).max(initial=0.0)))
        v = float(np.max(K.violation(r.x)))
        if not v <= max(1e-9, floor) * 1.01 + 1e-12:
            raise AssertionError(f"certified point outside the set (violation {v}): {doc}, {x}")


def _report():
    print("atheris counts:", COUNTS, file=sys.stderr)


SEEDS = [
    '{"type": "ball", "center": [0, 0], "radius": 1}',
    '{"set": {"type": "intersection", "sets": [{"type": "box", "lo": [-1, -1], "hi": [1, 1]}, '
    '{"type": "complement", "set": {"type": "ball", "center": [0, 0], "radius": 0.5}}]}, '
    '"x": [0.1, 0.0]}',
    '{"type": "union", "sets": [{"type": "ellipsoid", "center": [1, 0], "shape": [[1, 0], '
    '[0, 4]]}, {"type": "halfspace", "a": [1, 1], "b": -2}]}',
    '{"type": "intersection", "sets": [{"type": "polytope", "A": [[1, 0], [0, 1], [-1, -1]], '
    '"b": [1, 1, 0]}, {"type": "complement", "set": {"type": "quadratic", "Q": [[1, 0], [0, 0]], '
    '"q": [0, 0], "c": -0.25}}]}',
]


if __name__ == "__main__":
    import os
    import tempfile

    atexit.register(_report)
    corpus = tempfile.mkdtemp(prefix="proxreg-fuzz-")
    for i, seed in enumerate(SEEDS):
        with open(os.path.join(corpus, f"seed{i}.json"), "w") as fh:
            fh.write(seed)
    atheris.Setup(sys.argv + [corpus], one_input)
    atheris.Fuzz()
