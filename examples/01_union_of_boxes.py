"""Project points onto a union of boxes: the simplest non-convex set.

A union is non-convex as soon as its members are disjoint; its projection is the projection
onto the closest member. proxreg computes it exactly (closed form here, vectorised over many
points) and says which member the answer lies on.
"""

import numpy as np

import proxreg

left = proxreg.Box([0, 0], [1, 1])
right = proxreg.Box([3, 0], [4, 2])
K = left | right
print("K =", K)
print("pieces of the normal form:", [p.label for p in K.pieces])

# one point, with its certificate
r = proxreg.project(K, [2.2, 0.5])
print("\nproject (2.2, 0.5):", r)
print(f"  lands on piece {r.piece} ({r.piece_label}), distance {r.distance:.3f}, "
      f"certified: {r.success}")

# the midpoint between the boxes is equidistant: either answer is optimal
r = proxreg.project(K, [2.0, 0.5])
print(f"project (2.0, 0.5): x = {r.x}, distance {r.distance:.3f} (a tie between the boxes)")

# many points at once: closed-form pieces are projected with array operations
rng = np.random.default_rng(0)
X = rng.uniform([-1, -1], [5, 3], size=(100_000, 2))
res = proxreg.project_batch(K, X)
print(f"\nproject_batch of {len(res)} points: {res.solve_time * 1e3:.1f} ms "
      f"(backend {res.backend!r})")
print(f"  on the left box: {(res.piece == 0).sum()}, on the right box: {(res.piece == 1).sum()}")
print(f"  all inside K: {bool(K.contains(res.x).all())}, "
      f"mean distance {res.distance.mean():.3f}")

# brute-force check: the distance is the minimum over the members
d_left = np.linalg.norm(X - left.project(X), axis=1)
d_right = np.linalg.norm(X - right.project(X), axis=1)
assert np.allclose(res.distance, np.minimum(d_left, d_right))
print("  distance == min over members (brute force): True")
