"""Agreement of proxreg.torch's derivative with central differences, per leaf kind.

    python benchmarks/torch_gradients.py        # ~30 s

For each set, 40 random points (normal, scale 1.5; 0.6 for the outsides of leaves, so that
most fall in the hole) away from ties and kinks (same piece and
same active constraints within 1e-4 in every direction) are projected; the Jacobian of
:func:`proxreg.torch.jacobian` is compared with central differences of the (polished,
certified) forward projection, step 1e-6. Printed: the largest absolute error and the largest
error relative to max(1, |J|) over the points, and the time of one backward row.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import torch

import proxreg
import proxreg.torch as pt

SETS = {
    "box (faces)": proxreg.Box([-1, -1, -1], [1, 0.5, 2]),
    "ball (sphere)": proxreg.Ball([0.1, 0.2, 0.3], 0.8),
    "halfspace": proxreg.Halfspace([1, 2, -1], 0.5),
    "polytope (faces, edges, vertices)": proxreg.Polytope(
        [[1, 1, 0], [-1, 2, 0], [0, 0, 1], [0, -1, -1]], [1, 1, 1, 1]),
    "ellipsoid": proxreg.Ellipsoid([0, 0, 0], np.diag([1.0, 4.0, 9.0])),
    "quadratic (paraboloid)": proxreg.Quadratic(np.diag([1.0, 2.0, 0.0]), [0, 0, -1], -1),
    "outside a ball (hole)": ~proxreg.Ball([0, 0, 0], 1.0),
    "outside an ellipsoid": ~proxreg.Ellipsoid([0, 0, 0], np.diag([1.0, 4.0, 0.25])),
    "outside a box (half-spaces)": ~proxreg.Box([-1, -1, -1], [1, 1, 1]),
    "union box | ball": proxreg.Box([-2, -2, -2], [-0.5, 2, 2]) | proxreg.Ball([1, 0, 0], 0.8),
    "box minus ball": proxreg.Box([-1, -1, -1], [1, 1, 1]) - proxreg.Ball([0, 0, 0], 0.6),
    "ball minus ellipsoid": proxreg.Ball([0, 0, 0], 2.0) - proxreg.Ellipsoid(
        [0, 0, 0], np.diag([4.0, 1, 1])),
    "ball & halfspace": proxreg.Ball([0, 0, 0], 1.0) & proxreg.Halfspace([1, 1, 1], 0.3),
    "box minus two balls": proxreg.Box([-2, -2, -2], [2, 2, 2]) - (
        proxreg.Ball([-0.5, 0, 0], 0.7) | proxreg.Ball([0.6, 0.2, 0], 0.6)),
}
W = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])


def _proj(K, x, **opt):
    return pt.project(K, torch.tensor(x[None]), **opt).numpy()[0]


def _signature(K, x, **opt):
    y, res = pt.project(K, torch.tensor(x[None]), return_result=True, **opt)
    k = int(res.piece[0])
    if res.distance[0] == 0:
        return (k, -1)
    return (k, len(pt._constraints(K.pieces[k], y.numpy()[0], 1e-6)))


def _regular(K, x, **opt):
    base = _signature(K, x, **opt)
    for e in np.vstack([np.eye(K.dim), -np.eye(K.dim)]) * 1e-4:
        if _signature(K, x + e, **opt) != base:
            return False
    return True


def check(K, n_points=40, seed=0, scale=1.5, **opt):
    rng = np.random.default_rng(seed)
    worst_abs = worst_rel = 0.0
    times, inside, done = [], 0, 0
    while done < n_points:
        x = rng.normal(size=K.dim) * scale
        if not _regular(K, x, **opt):
            continue
        done += 1
        t0 = time.perf_counter()
        J = pt.jacobian(K, x, **opt)
        times.append(time.perf_counter() - t0)
        inside += bool(np.array_equal(J, np.eye(K.dim)))
        eps = 1e-6
        fd = np.column_stack([(_proj(K, x + eps * e, **opt) - _proj(K, x - eps * e, **opt))
                              / (2 * eps) for e in np.eye(K.dim)])
        err = float(np.abs(J - fd).max())
        worst_abs = max(worst_abs, err)
        worst_rel = max(worst_rel, err / max(1.0, float(np.abs(fd).max())))
    return worst_abs, worst_rel, inside, float(np.median(times))


def main() -> None:
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", pt.NonDifferentiableWarning)
    print(f"{'set':<36s} {'max abs err':>11s} {'max rel err':>11s} {'inside':>6s} "
          f"{'jac ms':>7s}")
    for name, K in SETS.items():
        a, r, inside, t = check(K, scale=0.6 if name.startswith("outside") else 1.5)
        print(f"{name:<36s} {a:11.1e} {r:11.1e} {inside:6d} {t * 1e3:7.2f}")
    for name in ("ball (sphere)", "box minus ball"):
        a, r, inside, t = check(SETS[name], n_points=15, metric=W)
        print(f"{name + ', metric W':<36s} {a:11.1e} {r:11.1e} {inside:6d} {t * 1e3:7.2f}")


if __name__ == "__main__":
    main()
