"""Checks shared by the tests of ``benchmarks/unseen.py``'s sweeps (``--new5``, ``--new6``)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402


def smallest_dim_subset(seed, kinds):
    """Per kind, the cases of its smallest dimension (with their moved copies)."""
    cases = unseen.make_cases(seed, True, set(kinds))
    out = []
    for kind in kinds:
        mine = [(i, c) for i, c in enumerate(cases) if c["kind"].startswith(kind)]
        n0 = min(c["K"].dim for _, c in mine)
        out += [(i, c) for i, c in mine if c["K"].dim == n0]
    return cases, out


def certify_subset(cases, sub, allow=None):
    """Run each case (no SCIP), its copies against their original; assert every row certified
    and unflagged (``SLOW`` aside, and the flags ``allow[kind]`` names for a kind, checked by
    the caller). Return the rows by case index."""
    allow = allow or {}
    rows = {}
    for i, c in sub:
        b = c.get("base")
        row = unseen.run_case(c, 0, False, 0, None, None if b is None else cases[b])
        if b is not None:
            row["flags"] += unseen.scale_flags(row, rows[b], c["scale"])
        rows[i] = row
        assert row["status"] == "optimal", (c["kind"], c["place"], row)
        ok = {"SLOW"} | set(allow.get(c["kind"].split(" ×")[0].split(" +")[0], ()))
        assert not set(row["flags"]) - ok, (c["kind"], c["place"], row["flags"])
    return rows


def check_against_scip(seed, kind, place, n):
    """The case ``kind`` / ``place`` in dimension ``n`` agrees with SCIP (20 s)."""
    c = next(c for c in unseen.make_cases(seed, True, {kind})
             if c["kind"] == kind and c["place"] == place and c["K"].dim == n)
    row = unseen.run_case(c, 20, False, 0, None)
    assert row["scip_status"] in ("optimal", "gaplimit"), row
    assert row["certified"] and row["match"], row
    assert not set(row["flags"]) - {"SLOW"}, row
