"""A split's children bounded by the parent's Lagrangian, all at once.

``_lag_split`` bounds every child of a split of a box ``Q`` along a hole's faces (child ``i``:
``Q`` on the closed other side of the faces before ``i``, beyond face ``i``) from per-coordinate
terms evaluated in one batch. Checked against ``_lag_child`` (the whole sum at each child box,
built here face by face as the search builds it) and against the exact minimum over the child
(the box programme over every hole, exhaustive over the candidates).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import proxreg as pr
from proxreg.engine import active_set as AS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import families  # noqa: E402
from test_active8_lagrangian import exact, form_of  # noqa: E402  (the same oracle)


def children(form, rows, qlo, qhi):
    """The split's child boxes (``None`` where empty), built face by face."""
    lo, hi, col, up, t, holes = form["dp"]
    clo, chi = qlo.copy(), qhi.copy()
    out = []
    for r in rows:
        j, tr = int(col[r]), float(t[r])
        nlo, nhi = clo.copy(), chi.copy()
        if up[r]:
            nhi[j] = min(nhi[j], tr)
        else:
            nlo[j] = max(nlo[j], tr)
        out.append((nlo, nhi) if nlo[j] <= nhi[j] else None)
        if up[r]:
            clo[j] = max(clo[j], tr)
        else:
            chi[j] = min(chi[j], tr)
        if clo[j] > chi[j]:
            break
    return out


def cases(seed, count, nmax=7):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(2, nmax))
        m = int(rng.integers(4, 11))
        K, _ = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.3, (0.2, 0.6))
        x = rng.normal(size=n) * 0.1
        pb, form = form_of(K)
        yield rng, x, form


def test_split_bounds_are_the_whole_sums_and_stay_below_the_minimum():
    checked = beyond = 0
    for rng, x, form in cases(10301, 40):
        lo, hi, col, up, t, holes = form["dp"]
        opt = exact(form, x, lo, hi)
        if not np.isfinite(opt):
            continue
        _, _, st = AS._lag_bound(form, x, lo, hi, opt, np.zeros(len(holes)), keep=True)
        if st is None:
            continue
        for _ in range(3):
            if rng.integers(2):  # multipliers off the optimum: any μ >= 0 is valid
                mu = st[0] + rng.uniform(0, 0.2, st[0].size)
                st = (mu, st[1], st[2], AS._lag_pen(mu, AS._lag_data(form)))
            rows = holes[int(rng.integers(len(holes)))]
            rows = rows[rng.permutation(rows.size)]
            got = AS._lag_split(form, st, x, lo, hi, col[rows], t[rows], up[rows])
            kids = children(form, rows, lo, hi)
            assert np.all(got[len(kids):] == -np.inf)
            parent = AS._lag_child(form, st, x, lo, hi)
            for i, box in enumerate(kids):
                if box is None:
                    assert got[i] == -np.inf
                    continue
                whole = AS._lag_child(form, st, x, *box)
                assert abs(got[i] - whole) <= 1e-12 * (1.0 + whole)
                e = exact(form, x, *box)
                assert got[i] <= e * (1 + 1e-12) + 1e-15 or not np.isfinite(e)
                beyond += got[i] > parent * (1 + 1e-9)  # the child's bound is its own
                checked += 1
    assert checked >= 200 and beyond >= 30


def test_later_children_see_the_earlier_faces():
    """Mutation check: the bounds of children past the first differ from those of ``Q``
    narrowed on their own face alone (the running box matters)."""
    differ = 0
    for _rng, x, form in cases(10302, 30):
        lo, hi, col, up, t, holes = form["dp"]
        opt = exact(form, x, lo, hi)
        if not np.isfinite(opt):
            continue
        _, _, st = AS._lag_bound(form, x, lo, hi, opt, np.zeros(len(holes)), keep=True)
        if st is None:
            continue
        rows = holes[0]
        got = AS._lag_split(form, st, x, lo, hi, col[rows], t[rows], up[rows])
        for i, r in enumerate(rows[1:], start=1):
            if got[i] == -np.inf:
                continue
            j, tr = int(col[r]), float(t[r])
            nlo, nhi = lo.copy(), hi.copy()
            if up[r]:
                nhi[j] = min(nhi[j], tr)
            else:
                nlo[j] = max(nlo[j], tr)
            differ += abs(got[i] - AS._lag_child(form, st, x, nlo, nhi)) > 1e-9
    assert differ >= 20
