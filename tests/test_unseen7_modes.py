"""The fifth sweep's other modes of ``benchmarks/unseen.py`` on a small subset: ``--cones``
(``CvxpySet`` pieces of power, exponential, geometric-mean, rotated second-order and PSD cones,
alone and in a union, against one independent cvxpy solve per piece) and ``--rl7``
(``ProjectAction`` on float32 actions of the Bicycle env, ``proxreg.torch.project``'s
derivative against central differences, on fifth-sweep sets)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402

import proxreg as pr  # noqa: E402


@pytest.mark.parametrize("n", [2, 3])
def test_cvxpy_cone_pieces_and_their_union_match_cvxpy(n):
    rng = np.random.default_rng([11, n])
    pieces = unseen._cone_pieces(rng, n)
    sets = [(pr.CvxpySet(y, cons), y, cons) for _, y, cons, _ in pieces]
    names = [p[0] for p in pieces]
    assert len(names) == 4 + (n == 3)
    U = pr.Union(*[S for S, _, _ in sets])
    for x in (rng.normal(size=n) * 0.8, 6 * unseen._unit(rng, n)):
        refs = [unseen._cvx_project(y, cons, x)[1] for _, y, cons in sets]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for (S, y, cons), ref in zip(sets, refs, strict=True):
                r = pr.project(S, x)
                assert r.status is pr.Status.OPTIMAL, (r, x)
                assert abs(r.distance - ref) <= 1e-6 * (1 + ref)
                assert unseen._cvx_member(y, cons, r.x, 1e-7)
            r = pr.project(U, x)
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - min(refs)) <= 1e-6 * (1 + min(refs))
        assert any(unseen._cvx_member(y, cons, r.x, 1e-7) for _, y, cons in sets)


def test_project_action_on_a_fifth_sweep_action_set():
    gymnasium = pytest.importorskip("gymnasium")
    import proxreg_rl.envs  # noqa: F401
    from proxreg_rl.wrappers import ProjectAction

    rng = np.random.default_rng(5)
    for _, K in unseen._action_sets(rng):
        env = ProjectAction(gymnasium.make("proxreg_rl/Bicycle-v0"), K)
        env.reset(seed=0)
        for a in rng.uniform(-12, 12, (25, 2)).astype(np.float32):
            executed = env.action(a)
            assert K.contains(np.asarray(executed, np.float64))
            r = pr.project(K, np.asarray(a, np.float64))
            assert env.last_result.status is pr.Status.OPTIMAL
            assert abs(env.last_result.distance - r.distance) <= 1e-9 * (1 + r.distance)


@pytest.mark.parametrize("kind,n", [("(A − B) ∩ (C − D)", 3), ("quadratic leaves", 2),
                                    ("weighted: diagonal and dense W", 3)])
def test_torch_derivative_on_fifth_sweep_sets(kind, n):
    torch = pytest.importorskip("torch")
    import proxreg.torch as prt

    c = next(c for c in unseen.make_cases(9, True, {kind}) if c["kind"] == kind
             and c["K"].dim == n)
    K, W = c["K"], c["W"]
    kw = {} if W is None else {"metric": W}
    rng = np.random.default_rng(2)
    X = c["x"] + rng.normal(size=(6, n)) * 0.3
    xt = torch.tensor(X, dtype=torch.float64, requires_grad=True)
    v = rng.normal(size=n)
    (prt.project(K, xt, **kw) @ torch.tensor(v)).sum().backward()
    G = xt.grad.numpy()
    used = 0
    for i in range(X.shape[0]):
        h, J = 1e-6, np.zeros(n)
        rs = [(pr.project(K, X[i] + h * e, **kw), pr.project(K, X[i] - h * e, **kw))
              for e in np.eye(n)]
        if any(p.piece != m.piece for p, m in rs):
            continue  # near a tie: the two sides land on different pieces
        for j, (p, m) in enumerate(rs):
            J[j] = v @ (p.x - m.x) / (2 * h)
        used += 1
        assert np.abs(J - G[i]).max() <= 1e-4 * (1 + np.abs(J).max())
    assert used >= 4
