"""A box with two balls cut out: reverse-convex constraints, solved by branch and bound.

"Outside a ball" is not convex, so no convex solver accepts it; a local method (DCCP, a
projected gradient) may return a point on the wrong side of a hole. proxreg returns the true
projection with a lower bound that proves it.
"""

import numpy as np

import proxreg

box = proxreg.Box([-2, -2], [2, 2])
holes = proxreg.Ball([-0.5, 0], 0.9) | proxreg.Ball([0.6, 0.2], 0.8)  # overlapping
K = box - holes
print("K = box minus two balls; pieces:", len(K.pieces), [p.kind for p in K.pieces])

for x in ([-0.5, 0.05], [0.1, 0.1], [0.6, 0.5], [3.0, 0.5], [1.8, 1.8]):
    r = proxreg.project(K, x)
    print(f"\nproject {x}:")
    print(f"  x* = {np.round(r.x, 4)}, distance {r.distance:.6f}, "
          f"lower bound {r.lower_bound:.6f}, gap {r.gap:.1e}")
    print(f"  status {r.status.value}, {r.nodes} nodes, {r.qp_solves} QPs, backend {r.backend}, "
          f"{r.solve_time * 1e3:.1f} ms")

# check one answer against brute force: no member of K on a fine grid is closer
x = np.array([0.1, 0.1])
r = proxreg.project(K, x)
g = np.linspace(-2, 2, 801)
G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
members = G[K.contains(G)]
best = np.linalg.norm(members - x, axis=1).min()
print(f"\nbrute force over {len(members)} grid members: nearest at {best:.4f} "
      f">= certified {r.distance:.4f} - grid spacing: {best >= r.distance - 0.005}")

# options: a coarser gap stops earlier, and the certificate says so
r = proxreg.project(K, x, rel_gap=1e-2)
print(f"rel_gap=1e-2: distance {r.distance:.6f}, gap {r.gap:.1e}, nodes {r.nodes}")
