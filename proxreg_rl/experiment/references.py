"""Reference policies of a task: zero action, LQR, the best linear gain, the best gain in K.

All references are linear gains ``theta`` (``u = K^T x``, ``theta = K.reshape(-1)``) evaluated
with the protocol's own rollout and reward (:func:`evaluate`: the mean reward per step over
``n_traj`` episodes, with a fixed noise draw, i.e. common random numbers).

* **Zero action**: ``theta = 0``.
* **LQR**: the discrete-time LQR gain of the model the simulator integrates (for the Euler
  systems exactly ``x' = (I + dt A) x + dt B u``; for the arm the RK4 step of its
  linearisation at rest), for the quadratic surrogate ``sum x^T x + r u^T u`` of the reward
  ``-||x||`` (:func:`lqr_gain`).  ``r`` weighs the action, which the reward does not.
* **Best linear**: the better of the LQR gain and a direct search (a batched cross-entropy
  search from the LQR gain) of the gain for the actual reward ``-||x||``, on a fixed noise
  draw (:func:`task_references`).
* **Best in K**: the same search over ``K``: minimising ``f(P_K(theta))`` over all of
  ``R^n`` minimises ``f`` over ``K`` (``P_K`` the seed's decomposition projection, exact for
  this set: :func:`proxreg_rl.constraints.decomposition_project`), started from the
  projection of the best linear gain and of the start gain (and the LQR gain when it lies
  in ``K``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

from proxreg_rl.constraints import decomposition_project
from proxreg_rl.rollout import batched_rollout

__all__ = ["best_gain", "discrete_model", "evaluate", "lqr_gain"]


def discrete_model(system) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(Ad, Bd)`` per task: the map one simulator step applies near the origin.

    Euler systems with ``A``, ``B``: ``Ad = I + dt A``, ``Bd = dt B`` (exact).  The arm: the
    RK4 step (action held) of its linearisation at rest,
    ``Ad = sum_{k<=4} (dt A)^k / k!``, ``Bd = dt sum_{k<4} (dt A)^k / (k+1)! B``.
    """
    dt = system.dt
    if hasattr(system.params, "A"):
        a, b = system.params.A, system.params.B
    elif system.name == "arm":
        from proxreg_rl.systems.arm import arm_linearisation

        a, b = arm_linearisation(system.params)
    else:  # pragma: no cover - every system of the project has one
        raise ValueError(f"no linear model for {system.name}")
    n = a.shape[-1]
    eye = np.broadcast_to(np.eye(n), a.shape)
    if system.integrator == "euler":
        return eye + dt * a, dt * b
    ha = dt * a
    p1, p2 = ha, ha @ ha
    p3 = p2 @ ha
    p4 = p3 @ ha
    ad = eye + p1 + p2 / 2 + p3 / 6 + p4 / 24
    bd = dt * (eye + p1 / 2 + p2 / 6 + p3 / 24) @ b
    return ad, bd


def lqr_gain(system, r: float) -> np.ndarray:
    """Return the LQR gains ``theta (n_tasks, d)`` for ``Q = I``, ``R = r I`` on the model.

    ``u = -L x`` with ``L = (R + Bd^T P Bd)^{-1} Bd^T P Ad`` and ``P`` the stabilising solution
    of the discrete algebraic Riccati equation; ``K = -L^T``.
    """
    ad, bd = discrete_model(system)
    n, m = bd.shape[1:]
    out = []
    for a, b in zip(ad, bd, strict=True):
        p = scipy.linalg.solve_discrete_are(a, b, np.eye(n), r * np.eye(m))
        gain = np.linalg.solve(r * np.eye(m) + b.T @ p @ b, b.T @ p @ a)
        out.append((-gain.T).reshape(-1))
    return np.array(out)


def spectral_radius(system, theta: np.ndarray) -> np.ndarray:
    """Return the spectral radius of the closed-loop model ``Ad + Bd K^T`` per task."""
    ad, bd = discrete_model(system)
    k = theta.reshape(len(theta), ad.shape[-1], bd.shape[-1])
    return np.array([np.max(np.abs(np.linalg.eigvals(a + b @ g.T)))
                     for a, b, g in zip(ad, bd, k, strict=True)])


def evaluate(system, theta: np.ndarray, sigma: np.ndarray, start_noise: np.ndarray,
             action_noise: np.ndarray, *, episode: str, state_limit: float | None
             ) -> np.ndarray:
    """Return the mean reward per step of each row's gain on the given noise (``(m,)``)."""
    sample, _ = batched_rollout(system, np.atleast_2d(theta), sigma, start_noise, action_noise,
                                1.0, episode=episode, state_limit=state_limit)
    return sample.reward


def best_gain(f, x0s, *, max_evals: int = 1500, project=None) -> tuple[np.ndarray, float]:
    """Maximise ``f(theta)`` by Nelder-Mead from each start in ``x0s``; return the best.

    With ``project``, ``f(project(theta))`` is maximised and the projected point returned.
    """
    g = f if project is None else (lambda t: f(project(t)))
    best_x, best_v = None, -np.inf
    for x0 in x0s:
        x0 = np.asarray(x0, dtype=float)
        step = np.maximum(0.2 * np.abs(x0), 0.05)
        simplex = np.vstack([x0] + [x0 + np.eye(len(x0))[i] * step[i] for i in range(len(x0))])
        res = scipy.optimize.minimize(lambda t: -g(t), x0, method="Nelder-Mead",
                                      options={"maxfev": max_evals, "initial_simplex": simplex,
                                               "xatol": 1e-4, "fatol": 1e-7})
        x = res.x if project is None else project(res.x)
        v = g(res.x)
        if v > best_v:
            best_x, best_v = x, v
    return best_x, float(best_v)


def project_k(k: float):
    """Return the exact projection onto the seed's set ``K`` (closed form; module docstring)."""
    return lambda t: decomposition_project(t, k)


#: Columns of ``references.csv``.
REFERENCE_COLUMNS = ("system", "task", "k", "zero", "start", "start_in_k", "lqr", "lqr_in_k",
                     "best_linear", "best_in_k", "start_radius", "lqr_radius")


def _cem(ev, mu0: np.ndarray, rng: np.random.Generator, *, project=None, generations: int = 15,
         population: int = 12, elite: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Batched cross-entropy search: maximise ``ev(theta (T, P, d)) -> (T, P)`` per task."""
    t, d = mu0.shape
    mu = mu0.copy()
    sd = 0.3 * np.abs(mu) + 0.05
    best = mu0.copy() if project is None else project(mu0[:, None, :])[:, 0]
    best_v = ev(best[:, None, :])[:, 0]
    for _ in range(generations):
        cand = mu[:, None, :] + sd[:, None, :] * rng.standard_normal((t, population, d))
        if project is not None:
            cand = project(cand)
        v = ev(cand)
        order = np.argsort(-v, axis=1)[:, :elite]
        el = np.take_along_axis(cand, order[..., None], axis=1)
        mu, sd = el.mean(axis=1), el.std(axis=1) + 1e-3 * (np.abs(el.mean(axis=1)) + 1e-3)
        top = np.take_along_axis(v, order[:, :1], axis=1)[:, 0]
        better = top > best_v
        best[better] = el[better, 0]
        best_v = np.maximum(best_v, top)
    return best, best_v


def task_references(protocol, system: str, tasks) -> list[dict]:
    """Compute the reference rewards of ``tasks`` of ``system`` (module docstring).

    The searches use 10 episodes per candidate (common random numbers, stream ``(4, system,
    task)``); every reported value is a fresh evaluation with ``trajectories`` episodes (stream
    ``(3, system, task)``), the same for every reference, so they compare with each other.
    """
    from proxreg_rl import systems as systems_mod
    from proxreg_rl.experiment.runs import task_setup
    from proxreg_rl.rollout import draw_noise

    tasks = list(tasks)
    s = protocol.settings(system)
    setup = task_setup(system, tasks, protocol.seed, s)
    sys_idx = systems_mod.NAMES.index(system)
    limit = s.state_limit or None
    n_t, ds, da = len(tasks), setup.system.state_dim, setup.system.action_dim

    def noise(kind, n_traj):
        rngs = [np.random.default_rng(np.random.SeedSequence(
            protocol.seed, spawn_key=(kind, sys_idx, t))) for t in tasks]
        return draw_noise(rngs, setup.system, n_traj, s.horizon)

    def evaluator(start, action, n_traj):
        def ev(theta):  # theta (T, P, d) -> (T, P)
            p = theta.shape[1]
            rows = np.repeat(np.arange(n_t), p)
            sysm = setup.system.select(rows)
            st = np.repeat(start, p, axis=0)
            ac = np.repeat(action, p, axis=1)
            r = evaluate(sysm, theta.reshape(n_t * p, -1), setup.sigma[rows], st, ac,
                         episode=s.episode, state_limit=limit)
            return r.reshape(n_t, p)
        return ev

    ev_final = evaluator(*noise(3, s.trajectories), s.trajectories)
    ev_search = evaluator(*noise(4, 10), 10)

    def proj(theta):  # (T, P, d) onto each task's K
        return np.stack([decomposition_project(theta[i], float(setup.k[i]))
                         for i in range(n_t)])

    lqr = lqr_gain(setup.system, s.k_r)
    rng = np.random.default_rng(np.random.SeedSequence(protocol.seed, spawn_key=(5, sys_idx)))
    best_lin, _ = _cem(ev_search, lqr, rng)
    starts_k = [proj(best_lin[:, None, :])[:, 0], proj(setup.theta0[:, None, :])[:, 0]]
    best_k, best_k_v = _cem(ev_search, starts_k[0], rng, project=proj)
    alt_k, alt_v = _cem(ev_search, starts_k[1], rng, project=proj)
    best_k = np.where((alt_v > best_k_v)[:, None], alt_k, best_k)
    cands = np.stack([np.zeros_like(lqr), setup.theta0, starts_k[1], lqr, best_lin, best_k],
                     axis=1)
    v = ev_final(cands)
    from proxreg_rl.constraints import PaperConstraint

    out = []
    rad0 = spectral_radius(setup.system, setup.theta0)
    radl = spectral_radius(setup.system, lqr)
    for i, t in enumerate(tasks):
        in_k = bool(PaperConstraint(ds * da, float(setup.k[i])).contains(lqr[i][None])[0])
        out.append({"system": system, "task": t, "k": float(setup.k[i]),
                    "zero": float(v[i, 0]), "start": float(v[i, 1]),
                    "start_in_k": float(v[i, 2]), "lqr": float(v[i, 3]), "lqr_in_k": in_k,
                    "best_linear": float(max(v[i, 3], v[i, 4], v[i, 5])),
                    "best_in_k": float(max(v[i, 5], v[i, 3] if in_k else -np.inf)),
                    "start_radius": float(rad0[i]), "lqr_radius": float(radl[i])})
    return out
