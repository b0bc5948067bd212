"""The seed paper's Figure 1: its two example sets, with exact projections of a grid of points.

Example 1: K = {x² + (y - 2)² >= 4, -2 <= x <= 2, y >= -2}, a box with a disc cut out.
Example 2: the union of the square with vertices (0, 1), (2, 1), (2, 3), (0, 3) and the rotated
square with vertices (4, 1), (5, 2), (4, 3), (3, 2).

Each panel fills the set, draws its boundary, and draws an arrow from every grid point outside
the set to its certified projection (proxreg.project_batch). The seed draws Example 1 as a 3-D
surface; the planar set itself is what is drawn here.

Run:  python examples/03_seed_figure1.py [output.png]   (default: figure1.png)
"""

import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import proxreg  # noqa: E402
from proxreg.plot import plot_projections, plot_set  # noqa: E402

# Example 1: the half-strip -2 <= x <= 2, y >= -2, outside the disc of radius 2 around (0, 2).
example1 = proxreg.Box([-2, -2], [2, np.inf]) - proxreg.Ball([0, 2], 2)
# Example 2: an axis-aligned square and a square rotated by 45 degrees (|x-4| + |y-2| <= 1).
square = proxreg.Box([0, 1], [2, 3])
diamond = proxreg.Polytope([[1, 1], [1, -1], [-1, 1], [-1, -1]], [7, 3, -1, -5])
example2 = square | diamond

panels = [
    ("Example 1: box minus a disc", example1, ((-3, 3), (-3, 5)),
     np.stack(np.meshgrid(np.linspace(-2.6, 2.6, 9), np.linspace(-2.6, 4.6, 9)), -1)),
    ("Example 2: union of two squares", example2, ((-0.5, 5.5), (0, 4)),
     np.stack(np.meshgrid(np.linspace(-0.3, 5.3, 12), np.linspace(0.2, 3.8, 8)), -1)),
]

fig, axes = plt.subplots(1, 2, figsize=(12, 6), constrained_layout=True)
for ax, (title, K, bounds, grid) in zip(axes, panels, strict=True):
    points = grid.reshape(-1, 2)
    t0 = time.perf_counter()
    plot_set(K, ax, bounds=bounds, label="K")
    ax, res = plot_projections(K, points, ax)
    elapsed = time.perf_counter() - t0
    moved = int((res.distance > 0).sum())
    ax.set_title(title)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.grid(alpha=0.3)
    print(f"{title}: {len(points)} points, {moved} outside K projected, "
          f"all certified: {bool(res.success.all())}, max distance {res.distance.max():.3f}, "
          f"pieces used {sorted(set(res.piece.tolist()))}, {elapsed:.2f} s")
    assert K.contains(res.x, tol=1e-7).all()

fig.suptitle("Seed paper, Figure 1: exact projections onto two prox-regular sets")
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=3)
out = sys.argv[1] if len(sys.argv) > 1 else "figure1.png"
fig.savefig(out, dpi=110)
print(f"saved {out}")
