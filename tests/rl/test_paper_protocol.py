"""The paper preset: learning happens, references are right, episodes end honestly.

Also: the legacy-2026 preset reproduces the numbers of the first reproduction.
"""

import csv
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from proxreg_rl import systems
from proxreg_rl.cli import main
from proxreg_rl.experiment import Protocol, RunKey, resolve, run_batch
from proxreg_rl.experiment.analysis import compare, verdict
from proxreg_rl.experiment.references import discrete_model, lqr_gain, spectral_radius
from proxreg_rl.experiment.runs import task_setup
from proxreg_rl.learners import row_quadratic_form
from proxreg_rl.rollout import batched_rollout, draw_noise
from proxreg_rl.systems.integrate import rk4_step

DATA = Path(__file__).parent / "data"


def test_legacy_preset_reproduces_the_first_reproduction(tmp_path):
    """legacy_2026_small.csv was written by the code before the protocol split (seed 0)."""
    out = tmp_path / "legacy"
    assert main(["reproduce", "--preset", "legacy-2026", "--systems", "spring_mass,cartpole,arm",
                 "--tasks", "2", "--iterations", "20", "--trajectories", "10", "--horizon", "30",
                 "--jobs", "1", "--no-progress", "--out", str(out)]) == 0
    with open(DATA / "legacy_2026_small.csv", newline="") as fh:
        ref = list(csv.reader(fh))
    with open(out / "results.csv", newline="") as fh:
        got = list(csv.reader(fh))
    assert got[0] == ref[0] and len(got) == len(ref)
    head = ref[0]
    # The projection engine certifies a distance to within its gap (abs 1e-9, rel 1e-7), not
    # the last digits of the point: another certified answer may lie up to ~sqrt(2·d·gap) from
    # it along the boundary (d ≈ 0.1 here). So distances are compared to twice that gap and the
    # natural residual ‖θ − P(θ + ρw̃)‖ (a distance to a projected point) to the point bound;
    # counts and flags exactly. Rewards to 1e-7: a change of the engine's frame (same sets, same
    # certificates) moved one 20-iteration reward by 1.2e-9 relative through such a point.
    tol = {"projection_distance": (2e-7, 2e-9), "residual": (0.0, 2 * (2 * 0.1 * 1e-9) ** 0.5),
           "reward": (1e-7, 1e-12), "learner_reward": (1e-7, 1e-12)}
    for a, b in zip(ref[1:], got[1:], strict=True):
        assert a[:4] == b[:4]
        for i in range(4, len(head)):
            if head[i] == "projection_time":
                continue
            rtol, atol = tol.get(head[i], (1e-9, 1e-12))
            np.testing.assert_allclose(float(b[i]), float(a[i]), rtol=rtol, atol=atol,
                                       err_msg=f"{head[i]} of {a[:4]}")


def test_paper_preset_settings():
    p = resolve("paper")
    assert "enac" in p.methods
    for name in systems.NAMES:
        s = p.settings(name)
        assert s.episode == "terminate" and s.state_limit > 0
        assert (s.gains, s.k_rule, s.step, s.rate) == ("lqr", "lqr", "raw", "kl_first")
    assert p.settings("double_pendulum").start_scale == 0.1
    assert p.settings("double_pendulum").sigma_scale == 100.0
    assert all(p.settings(n).sigma_scale == 1.0 for n in systems.NAMES if n != "double_pendulum")


@pytest.mark.parametrize("name", ["spring_mass", "bicycle"])
def test_paper_runs_are_bitwise_batch_invariant(name):
    """A run's every column (but its wall time) is the same alone and in a batch of others.

    spring_mass (d = 2) caught the per-task rate's quadratic form, whose ``einsum`` summed in
    a batch-size-dependent order.
    """
    p = resolve("paper", overrides={"iterations": 5, "trajectories": 8, "horizon": 20})
    keys = [RunKey(name, m, t) for m in p.methods for t in range(2)]
    full = {r.key: r.metrics for r in run_batch(p, keys)}
    for k in keys:
        alone = run_batch(p, [k])[0].metrics
        for c, v in alone.items():
            if c != "projection_time":
                np.testing.assert_array_equal(v, full[k][c], err_msg=f"{k} {c}")


def test_row_quadratic_form_matches_einsum_and_is_batch_invariant():
    rng = np.random.default_rng(3)
    for d in (2, 3, 8):
        w, f = rng.standard_normal((5, d)), rng.standard_normal((5, d, d))
        q = row_quadratic_form(w, f)
        np.testing.assert_allclose(q, np.einsum("mi,mij,mj->m", w, f, w), rtol=1e-12)
        for r in range(5):
            assert row_quadratic_form(w[r:r + 1], f[r:r + 1])[0] == q[r]


@pytest.mark.parametrize("name", systems.NAMES)
def test_start_gains_stabilise_and_k_contains_the_lqr_gain(name):
    p = resolve("paper")
    setup = task_setup(name, range(4), 0, p.settings(name))
    assert np.all(spectral_radius(setup.system, setup.theta0) < 1.0)
    ref = setup.theta_ref
    assert np.all(spectral_radius(setup.system, ref) < 1.0)
    from proxreg_rl.constraints import PaperConstraint

    for r, k in zip(ref, setup.k, strict=True):
        assert PaperConstraint(len(r), float(k)).contains(r[None])[0]


@pytest.mark.parametrize("name", ["spring_mass", "cartpole", "bicycle"])
def test_lqr_gain_is_optimal_for_the_quadratic_cost(name):
    """Oracle: the infinite-horizon cost tr(P) from the Lyapunov equation of any gain."""
    setup = task_setup(name, range(2), 0, resolve("paper").settings(name))
    r = 0.1
    theta = lqr_gain(setup.system, r)
    ad, bd = discrete_model(setup.system)
    rng = np.random.default_rng(0)

    def cost(a, b, k):  # sum_t x^T (I + r K K^T) x from x0 ~ N(0, I), closed loop a + b k^T
        acl = a + b @ k.T
        if np.max(np.abs(np.linalg.eigvals(acl))) >= 1:
            return np.inf
        q = np.eye(len(a)) + r * k @ k.T
        return np.trace(scipy.linalg.solve_discrete_lyapunov(acl.T, q))

    for i in range(2):
        k = theta[i].reshape(setup.system.state_dim, setup.system.action_dim)
        best = cost(ad[i], bd[i], k)
        for _ in range(50):
            assert cost(ad[i], bd[i], k + 0.05 * np.abs(k).max() * rng.normal(size=k.shape)) \
                >= best * (1 - 1e-9)


def test_arm_model_is_the_jacobian_of_its_rk4_step():
    setup = task_setup("arm", range(2), 0)
    ad, bd = discrete_model(setup.system)
    s = setup.system
    eps = 1e-6
    x0 = np.zeros((2, 1, 4))
    u0 = np.zeros((2, 1, 2))

    def step(x, u):
        return rk4_step(s.derivative, x, u, s.dt)

    for j in range(4):
        dx = np.zeros(4)
        dx[j] = eps
        col = (step(x0 + dx, u0) - step(x0 - dx, u0))[:, 0] / (2 * eps)
        np.testing.assert_allclose(col, ad[:, :, j], atol=1e-7)
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        col = (step(x0, u0 + du) - step(x0, u0 - du))[:, 0] / (2 * eps)
        np.testing.assert_allclose(col, bd[:, :, j], atol=1e-7)


def test_terminated_episodes_cost_the_limit_and_add_no_score():
    """Oracle: a plain per-step loop over one episode with the termination rule."""
    setup = task_setup("cartpole", [0], 3)
    system = setup.system
    theta = np.array([[2.0, 1.0, 3.0, 1.0]])  # destabilising: the episodes terminate
    sigma = setup.sigma
    start, action = draw_noise([np.random.default_rng(5)], system, 4, 60)
    limit, gamma = 3.0, 0.95
    sample, n_end = batched_rollout(system, theta, sigma, start, action, gamma,
                                    episode="terminate", state_limit=limit)
    a, b, dt = system.params.A[0], system.params.B[0], system.dt
    k = theta[0].reshape(4, 1)
    total_dead = 0
    for e in range(4):
        x = system.start_mean[0] + 1e-2 * start[0, e]
        ret, psi, alive = 0.0, np.zeros(4), True
        for t in range(60):
            if alive and np.linalg.norm(x) > limit:
                alive = False
            if not alive:
                ret -= gamma**t * limit
                total_dead += 1
                continue
            eps = action[t, 0, e]
            u = k.T @ x + sigma[0] * eps
            ret -= gamma**t * np.linalg.norm(x)
            psi += gamma**t * x * (eps / sigma[0])
            x = x + dt * (a @ x + b @ u)
        np.testing.assert_allclose(sample.returns[0, e], ret, rtol=1e-10)
        np.testing.assert_allclose(sample.psi[0, e], psi, rtol=1e-9, atol=1e-12)
    assert n_end[0] == total_dead > 0
    assert -sample.reward[0] <= limit


def test_learning_is_visible_on_a_linear_system():
    """Unconstrained eNAC under the paper preset improves on the zero action and its start
    and moves towards the LQR reward (spring-mass, two tasks, 200 iterations)."""
    p = resolve("paper", overrides={"systems": "spring_mass", "tasks": 2, "iterations": 200})
    res = run_batch(p, [RunKey("spring_mass", "enac", t) for t in range(2)])
    setup = task_setup("spring_mass", range(2), 0, p.settings("spring_mass"))
    s = p.settings("spring_mass")
    start, action = draw_noise([np.random.default_rng(11 + t) for t in range(2)], setup.system,
                               200, s.horizon)

    def value(theta):
        sample, _ = batched_rollout(setup.system, theta, setup.sigma, start, action, 1.0,
                                    episode=s.episode, state_limit=s.state_limit)
        return sample.reward

    zero, lqr = value(np.zeros_like(setup.theta0)), value(lqr_gain(setup.system, s.k_r))
    first = np.array([r.metrics["reward"][:10].mean() for r in res])
    last = np.array([r.metrics["reward"][-20:].mean() for r in res])
    # episode rewards are averages over 50 noisy episodes: the margins are many s.e. wide
    assert np.all(last > zero + 0.2) and np.all(last > first + 0.2)
    # at 200 of 1000 iterations a fifth of the way to the LQR reward (0.29 and 0.53 here)
    assert np.all((last - first) / (lqr - first) > 0.2)


def test_compare_matches_scipy():
    from scipy import stats

    rng = np.random.default_rng(0)
    a = {t: float(v) for t, v in enumerate(rng.normal(1.0, 1.0, 10))}
    b = {t: float(v) for t, v in enumerate(rng.normal(0.0, 1.0, 10))}
    c = compare(a, b)
    d = np.array([a[t] - b[t] for t in range(10)])
    assert c["diff"] == pytest.approx(d.mean())
    assert c["se"] == pytest.approx(d.std(ddof=1) / np.sqrt(10))
    assert c["t_p"] == pytest.approx(stats.ttest_rel(list(a.values()), list(b.values())).pvalue)
    assert c["wins"] == int((d > 0).sum())


def test_verdict_on_constructed_results():
    rows = []
    for method, level in (("mann", -1.0), ("two_step", -1.1), ("pnac", -3.0)):
        for task in range(6):
            for it in range(30):
                r = level + 0.01 * task + 0.001 * it
                rows.append((method, task, it, r, r - (20 if method == "pnac" else 0)))
    data = {"system": np.array(["spring_mass"] * len(rows)),
            "method": np.array([r[0] for r in rows]),
            "task": np.array([r[1] for r in rows], float),
            "iteration": np.array([r[2] for r in rows], float),
            "reward": np.array([r[3] for r in rows]),
            "learner_reward": np.array([r[4] for r in rows])}
    v = {r["pnac_reward"]: r["claim"] for r in verdict(data)}
    assert v == {"reward": "holds", "learner_reward": "holds"}
    data["reward"] = np.where(data["method"] == "pnac", 0.0, data["reward"])
    v = {r["pnac_reward"]: r["claim"] for r in verdict(data)}
    assert v["reward"] == "contradicted"


def test_paper_store_has_references_and_both_figures(tmp_path):
    out = tmp_path / "p"
    assert main(["reproduce", "--systems", "spring_mass", "--tasks", "2", "--iterations", "3",
                 "--trajectories", "6", "--horizon", "20", "--jobs", "1", "--no-progress",
                 "--out", str(out)]) == 0
    with open(out / "references.csv", newline="") as fh:
        refs = list(csv.DictReader(fh))
    assert [int(r["task"]) for r in refs] == [0, 1]
    for r in refs:
        assert float(r["best_linear"]) >= float(r["lqr"]) - 1e-12
        assert float(r["best_linear"]) >= float(r["best_in_k"]) - 0.05 * abs(float(r["lqr"]))
        assert float(r["lqr"]) > float(r["zero"])
    assert (out / "figure3.png").stat().st_size > 10_000
    assert (out / "figure3_penalised.png").stat().st_size > 10_000
    with open(out / "results.csv", newline="") as fh:
        methods = {r["method"] for r in csv.DictReader(fh)}
    assert methods == {"mann", "two_step", "pnac", "enac"}
    assert Protocol.from_toml((out / "config.toml").read_text()) == resolve(
        "paper", overrides={"systems": "spring_mass", "tasks": 2, "iterations": 3,
                            "trajectories": 6, "horizon": 20})


def test_paired_comparison_of_a_constant_difference_is_exact():
    """The same nonzero difference on every task: p = 0 (|t| infinite), no precision warning;
    otherwise the paired t-test's own p-value."""
    import warnings

    from scipy import stats

    a = {0: 1.0, 1: 2.0, 2: 3.0, 3: -0.7}
    b = {t: v - 0.1 for t, v in a.items()}  # 0.1 up to rounding on every task
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = compare(a, b)
    assert out["t_p"] == 0.0 and out["wins"] == 4 and out["diff"] == pytest.approx(0.1)
    b[3] = -1.0
    out = compare(a, b)
    ref = stats.ttest_rel([a[t] for t in range(4)], [b[t] for t in range(4)]).pvalue
    assert out["t_p"] == pytest.approx(ref, rel=1e-12) and 0 < out["t_p"] < 1
