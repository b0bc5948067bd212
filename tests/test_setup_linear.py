"""Set-up of large sets: one compilation shared by a set and its frame, linear work per atom.

- :func:`proxreg.engine.tree._row_ranges` (the range of every hyperplane over a box, two matrix
  products) equals the elementwise definition, infinite bounds included;
- :meth:`Compiled.mapped` is the compiled tree of the frame's rewritten set (same structure and
  normals, offsets and spheres within rounding, bit for bit for a power-of-two scaling), and a
  set compiled before its frame exists is not compiled a second time for the frame (nor the
  other way round); the projections are those of a fresh set;
- a complement of a box, half-space or polytope builds its half-spaces only when the normal
  form asks for them (a box minus 400 boxes in 50-D built 40 000 half-space objects before).
"""

from __future__ import annotations

import numpy as np
import pytest

import proxreg as pr
from proxreg._frame import _map, frame_of
from proxreg.engine import tree
from proxreg.errors import NotRepresentableError


def _ranges_reference(A, lo, hi):
    with np.errstate(invalid="ignore"):
        tlo = np.where(A > 0, A * lo, np.where(A < 0, A * hi, 0.0))
        thi = np.where(A > 0, A * hi, np.where(A < 0, A * lo, 0.0))
    return tlo.sum(axis=1), thi.sum(axis=1)


def test_row_ranges_match_the_elementwise_definition():
    rng = np.random.default_rng(5)
    for _ in range(300):
        n, m = int(rng.integers(1, 7)), int(rng.integers(1, 25))
        A = rng.normal(size=(m, n)) * (rng.random((m, n)) < 0.6)
        lo = rng.normal(size=n) - 1.0
        hi = lo + 3.0 * rng.random(n)
        lo[rng.random(n) < 0.3] = -np.inf
        hi[rng.random(n) < 0.3] = np.inf
        ref, got = _ranges_reference(A, lo, hi), tree._row_ranges(A, lo, hi)
        for r, g in zip(ref, got, strict=True):
            fin = np.isfinite(r)
            assert np.array_equal(fin, np.isfinite(g))
            assert np.array_equal(r[~fin], g[~fin])
            assert np.allclose(r[fin], g[fin], rtol=1e-12, atol=1e-12)


def _trees(rng):
    n = 3
    K1 = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for _ in range(4):
        c = rng.uniform(-2, 2, n)
        K1 = K1 - pr.Ball(c, rng.uniform(0.3, 0.8)) - pr.Box(c - 0.2, c + 0.3)
    K2 = (pr.Halfspace([1.0, 1.0, 0.0], 0.5) & pr.Ball([0.0, 0.0, 0.0], 2.0)) | (
        pr.Polytope(np.eye(3), np.ones(3)) - pr.Ball([0.5, 0.5, 0.5], 0.4))
    K3 = pr.Box([-1.0, -np.inf, -2.0], [1.0, 4.0, np.inf]) - pr.Ball([0.2, 0.0, 0.0], 0.5)
    return [K1, K2, K3]


def _struct(cp):
    return (cp.op, cp.kids, cp.ranges, cp.root, cp.mh, cp.ms, cp.paths, cp.distributed)


@pytest.mark.parametrize("o,s", [(0.0, 2.0 ** 10), (0.0, 2.0 ** -10), (1e3, 4.0), (-7.5, 0.5)])
def test_mapped_is_the_compiled_frame_set(o, s):
    rng = np.random.default_rng(1)
    for K in _trees(rng):
        ov = np.full(K.dim, o)
        cp = tree.Compiled(K)
        ref = tree.Compiled(_map(K, ov, s))
        got = cp.mapped(ov, s)
        assert _struct(got) == _struct(ref)
        assert np.array_equal(got.A, ref.A) and np.array_equal(got.lsgn, ref.lsgn)
        assert np.array_equal(got.ssgn, ref.ssgn)
        scale = 1.0 + np.abs(ov).max() / s
        for a, b in ((got.b, ref.b), (got.C, ref.C), (got.R, ref.R)):
            if o == 0.0:  # a power of two, no shift: exact
                assert np.array_equal(a, b)
            else:
                assert np.allclose(a, b, rtol=1e-13, atol=1e-13 * scale)
        # the problems are built afresh (their caches are per tree), on the mapped arrays
        assert got.problem() is not cp.problem()
        Y = rng.normal(size=(20, K.dim))
        assert np.allclose(got.problem().violation(Y), ref.problem().violation(Y),
                           rtol=1e-12, atol=1e-12 * scale)


def test_a_compiled_set_and_its_frame_share_one_compilation(monkeypatch):
    """The user's set and its frame's rewritten set: one :class:`Compiled` between them (the
    engine may compile sets of its own, e.g. parts of a tree; those are not counted)."""
    rng = np.random.default_rng(2)
    made = []
    init = tree.Compiled.__init__

    def counting(self, K):
        made.append(K)
        init(self, K)

    def copies(*sets):
        return sum(any(m is s for s in sets) for m in made)

    monkeypatch.setattr(tree.Compiled, "__init__", counting)
    for K0 in _trees(rng)[:2]:
        # scaled by 1e3 and moved far: a frame (scale 4096, centred), the point outside
        K = pr.from_dict(K0.to_dict())
        x = 1e5 + 1e3 * np.array([10.0, 0.0, 0.0])
        fresh = pr.project(_moved(K, 1e3, 1e5), x)
        Km = _moved(K, 1e3, 1e5)
        cp = tree.compile_set(Km)  # the user's coordinates first
        fr = frame_of(Km)
        assert fr is not None and fr.centred and fr.K.__dict__["_active_compiled"] is not None
        r = pr.project(Km, x)
        assert copies(Km, fr.K) == 1, "the frame compiled its set again"
        assert r.status is fresh.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(fresh.distance, rel=1e-12, abs=1e-9)
        assert r.nodes == fresh.nodes
        # the other way round: the frame first, then the user's coordinates
        Kn = _moved(K, 1e3, 1e5)
        pr.project(Kn, x)
        frn = frame_of(Kn)
        assert copies(Kn, frn.K) == 1
        cpn = tree.compile_set(Kn)
        assert copies(Kn, frn.K) == 1
        assert _struct(cpn) == _struct(cp) and np.array_equal(cpn.A, cp.A)
        assert np.allclose(cpn.b, cp.b, rtol=1e-13, atol=1e-9)
        assert np.allclose(cpn.C, cp.C, rtol=1e-13, atol=1e-9)


def _moved(K, s, t):
    from test_scale_defaults import moved

    return moved(K, s, t)


def test_polyhedral_complements_build_their_half_spaces_on_first_use():
    b = pr.Box(-np.ones(4), np.ones(4))
    c = pr.Complement(b)
    assert "parts" not in c.__dict__
    assert c.part_count() == 8 and "parts" not in c.__dict__
    half = pr.Complement(pr.Box([-1.0, -np.inf, 0.0], [np.inf, 2.0, 1.0]))
    assert half.part_count() == 4 == len(half.parts[1])
    assert pr.Complement(pr.Ball([0.0], 1.0)).part_count() == 1
    kind, parts = c.parts
    assert kind == "union" and len(parts) == 8
    assert c.parts is c.parts  # kept
    assert [(p.a.tolist(), p.b) for p in parts] == [
        (p.a.tolist(), p.b) for p in b.complement_parts()[1]]
    for leaf in (pr.Halfspace([1.0, 2.0], 0.5), pr.Polytope(np.eye(2), np.ones(2))):
        cc = pr.Complement(leaf)
        assert "parts" not in cc.__dict__
        k = cc.part_count()
        assert cc.parts[0] == "union" and len(cc.parts[1]) == k
    # curved leaves keep theirs from construction; an unrepresentable complement still raises
    assert "parts" in pr.Complement(pr.Ball([0.0, 0.0], 1.0)).__dict__
    with pytest.raises(AttributeError, match="immutable"):
        c.parts = None
    cvxpy = pytest.importorskip("cvxpy")
    y = cvxpy.Variable(2)
    with pytest.raises(NotRepresentableError):
        pr.Complement(pr.CvxpySet(y, [cvxpy.sum(y) <= 1]))
    # the normal form (the general engine) reads them: the same projection as before
    K = pr.Box([-2.0, -2.0], [2.0, 2.0]) - pr.Box([-0.5, -0.5], [0.5, 0.6])
    r = pr.project(K, np.array([0.1, 0.0]), metric=np.array([[2.0, 0.3], [0.3, 1.0]]))
    assert r.status is pr.Status.OPTIMAL and len(K.pieces) == 4


def test_evaluate_in_column_blocks_is_the_whole_evaluation(monkeypatch):
    """The formula evaluated block by block (bounded temporaries) equals one evaluation."""
    rng = np.random.default_rng(4)
    for K in _trees(rng):
        pb = tree.Compiled(K).problem()
        Y = rng.normal(size=(37, K.dim)) * 2.0
        vals = pb.violations(Y)
        whole = pb.evaluate(vals, all_nodes=True)[pb.root]
        monkeypatch.setattr(tree, "_EVAL_CHUNK", pb.n_atoms + pb.n_nodes + 3)  # 1-col blocks
        got = pb.evaluate(vals)
        monkeypatch.undo()
        assert np.array_equal(got, whole)
        assert np.array_equal(got, [pb.evaluate(vals[:, j]) for j in range(Y.shape[0])])


def test_the_tour_imports_no_solver_and_no_backend_package(tmp_path):
    """Cold start: the README tour set's first call needs numpy and proxreg's own modules only
    (no scipy, cvxpy, QP solver, not even proxreg's backend package)."""
    import os
    import subprocess
    import sys

    from proxreg.backends import DEFAULT_BACKEND
    from proxreg.engine import options

    assert options.DEFAULT_BACKEND == DEFAULT_BACKEND
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = (
        "import sys, proxreg\n"
        "K = proxreg.Box([-2, -2], [2, 2]) - (proxreg.Ball([-0.5, 0], 0.9) "
        "| proxreg.Ball([0.6, 0.2], 0.8))\n"
        "r = proxreg.project(K, [0.1, 0.1])\n"
        "assert r.success, r\n"
        "print(' '.join(sorted(sys.modules)))\n")
    env = dict(os.environ, PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout.split()
    assert "proxreg.project" in out
    heavy = [m for m in out if m.split(".")[0] in (
        "scipy", "cvxpy", "qpsolvers", "daqp", "clarabel", "osqp", "quadprog", "torch")
        or m.startswith("proxreg.backends") or m == "numpy.ma"]  # numpy.ma: ~9 ms to import
    assert heavy == []
