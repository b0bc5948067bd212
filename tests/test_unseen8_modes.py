"""The sixth sweep's call patterns and RL checks (``benchmarks/unseen.py --calls8`` and
``--rl8``) on small instances.

Arrays a set was built from, rewritten after construction, change nothing; the answer does not
alias the point or the batch; ``project_batch`` agrees with ``project`` row by row on a sixth-
sweep set; ``gymnasium.utils.env_checker.check_env`` accepts ``ProjectAction`` on a lens; a
``ProjectedOptimizer`` under ``StepLR`` keeps a model's weights in a 6-D lens minus a ball through
a checkpoint round trip; ``proxreg.torch.project``'s derivative on a lens and an ellipsoidal shell
matches central differences; a float32 action projected to a corner of ``K`` is executed in
``K`` exactly (it left ``K`` by float32 rounding before).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402

import proxreg as pr  # noqa: E402


def test_set_arrays_rewritten_after_construction_change_nothing():
    rng = np.random.default_rng(1)
    n = 3
    c, lo, hi = rng.uniform(-0.3, 0.3, n), -np.ones(n), np.ones(n)
    S = unseen.rotated_spd(rng, n, 0.3, 0.6)
    A = np.vstack([np.eye(n), -np.eye(n)])
    b = np.r_[np.full(n, 3.0), np.full(n, -2.0)]
    K = (pr.Box(lo, hi) - pr.Ball(c, 0.4) - pr.Ellipsoid(c + 0.5, S)) | pr.Polytope(A, b)
    x = c + 0.05
    r0, d0 = pr.project(K, x), K.to_dict()
    for arr in (c, lo, hi, S, A, b):
        arr += 0.37
    r1 = pr.project(K, x)
    assert r0.status is r1.status is pr.Status.OPTIMAL
    assert r1.distance == r0.distance and K.to_dict() == d0


def test_answers_do_not_alias_the_points():
    K = pr.Box(-np.ones(2), np.ones(2)) - pr.Ball(np.zeros(2), 0.5)
    x = np.array([0.9, 0.9])  # a member: the answer is the point itself
    r = pr.project(K, x)
    assert r.distance == 0.0
    x[:] = 5.0
    assert np.array_equal(r.x, [0.9, 0.9])
    X = np.array([[0.9, 0.9], [0.1, 0.0], [3.0, 0.0]])
    B = pr.project_batch(K, X)
    keep = np.array(B.x, copy=True)
    X[:] = 7.0
    assert np.array_equal(B.x, keep)


def test_project_batch_equals_project_on_a_sixth_sweep_set():
    c = next(c for c in unseen.make_cases(18, True, {"isolated corner of n+1 holes"})
             if "base" not in c)
    K = c["K"]
    X = unseen._points_around(np.random.default_rng(2), K, c["x"], 60)
    B = pr.project_batch(K, X)
    for i, x in enumerate(X):
        r = pr.project(K, x)
        assert r.status is B.status[i] is pr.Status.OPTIMAL
        assert abs(r.distance - B.distance[i]) <= 1e-9 * (1 + r.distance)


def test_gymnasium_checker_accepts_project_action_on_a_lens():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import proxreg_rl.envs  # noqa: F401 - registers the ids
    from proxreg_rl.wrappers import ProjectAction

    name, K = unseen._action_sets8(np.random.default_rng([8103, 82]))[0]
    env = ProjectAction(gymnasium.make("proxreg_rl/Bicycle-v0"), K, penalty=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.reset(seed=0)
    for a in np.random.default_rng(3).uniform(-12, 12, (20, 2)).astype(np.float32):
        y = env.action(a)
        assert bool(K.contains(y.astype(np.float64), tol=0.0))


def test_projected_optimizer_under_steplr_keeps_weights_in_a_lens_minus_a_ball():
    import torch

    from proxreg_rl.optim import ProjectedOptimizer

    rng = np.random.default_rng(4)
    n = 6
    c0 = rng.uniform(-0.5, 0.5, n)
    K = unseen._ball_lens(rng, n, 5, c0) - pr.Ball(c0, 0.2)
    torch.manual_seed(0)
    model = torch.nn.Linear(n, 1, bias=False).double()
    opt = ProjectedOptimizer(torch.optim.Adam(model.parameters(), lr=0.3), [model.weight], K)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=5, gamma=0.5)
    X = torch.tensor(rng.normal(size=(64, n)))
    y = X @ torch.tensor(c0 + 3.0 * unseen._unit(rng, n))
    moved = 0
    for it in range(12):
        opt.zero_grad()
        ((model(X).squeeze(-1) - y) ** 2).mean().backward()
        opt.step()
        sched.step()
        w = model.weight.detach().numpy().ravel()
        assert opt.last_result.status is pr.Status.OPTIMAL
        assert bool(K.contains(w, tol=opt.last_result.feas_tol))
        moved += opt.last_result.distance > 0
        if it == 5:
            opt2 = ProjectedOptimizer(torch.optim.Adam(model.parameters(), lr=0.3),
                                      [model.weight], K)
            opt2.load_state_dict(opt.state_dict())
            assert opt2.param_groups[0]["lr"] == opt.param_groups[0]["lr"] == 0.15
    assert moved >= 6  # the target is outside K: the projection works on most steps


@pytest.mark.parametrize("kind", ["lenses (intersections of balls)", "ellipsoidal shells"])
def test_torch_derivative_on_sixth_sweep_sets_matches_central_differences(kind):
    res = []
    unseen._torch_checks(18, np.random.default_rng(5), ((kind, 3),),
                         unseen._noter(res, lambda s: None))
    (name, ok, text), = res
    assert ok, text


def test_project_action_float32_at_corners_of_k_is_in_k():
    """At a corner of K (balls' spheres meeting at the projection, an ellipse's rim meeting a
    ball hole's) no float32 cell corner around the projection is in K: the executed action is
    still in K exactly, a member a few ulps away (it was the plain cast, outside by ~2e-8)."""
    import gymnasium

    import proxreg_rl.envs  # noqa: F401 - registers the ids
    from proxreg_rl.wrappers import ProjectAction

    sets = unseen._action_sets8(np.random.default_rng([8103, 82]))
    for (name, K), a in ((sets[1], [-0.22470949590206146, 2.35193133354187]),
                         (sets[3], [-0.3005715608596802, 2.3851823806762695])):
        env = ProjectAction(gymnasium.make("proxreg_rl/Bicycle-v0"), K)
        env.reset(seed=0)
        y = env.action(np.array(a, np.float32)).astype(np.float64)
        r = pr.project(K, np.array(a, np.float32).astype(np.float64))
        assert bool(K.contains(y, tol=0.0)), name
        assert np.abs(y - r.x).max() <= 1e-5 * (1 + np.abs(r.x).max()), name
