"""proxreg.torch: the differentiable projection, against finite differences and closed forms."""

import warnings

import numpy as np
import pytest

import proxreg

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

import proxreg.torch as pt  # noqa: E402

LEAVES = {
    "box": proxreg.Box([-1, -1, -1], [1, 0.5, 2]),
    "ball": proxreg.Ball([0.1, 0.2, 0.3], 0.8),
    "halfspace": proxreg.Halfspace([1, 2, -1], 0.5),
    "polytope": proxreg.Polytope([[1, 1, 0], [-1, 2, 0], [0, 0, 1], [0, -1, -1]], [1, 1, 1, 1]),
    "ellipsoid": proxreg.Ellipsoid([0, 0, 0], np.diag([1.0, 4.0, 9.0])),
    "quadratic": proxreg.Quadratic(np.diag([1.0, 2.0, 0.0]), [0, 0, -1], -1),  # a paraboloid
    "outside_ball": ~proxreg.Ball([0, 0, 0], 1.0),
    "outside_ellipsoid": ~proxreg.Ellipsoid([0, 0, 0], np.diag([1.0, 4.0, 0.25])),
    "outside_box": ~proxreg.Box([-1, -1, -1], [1, 1, 1]),
}
COMPOUND = {
    "union": proxreg.Box([-2, -2, -2], [-0.5, 2, 2]) | proxreg.Ball([1, 0, 0], 0.8),
    "hole": proxreg.Box([-1, -1, -1], [1, 1, 1]) - proxreg.Ball([0, 0, 0], 0.6),
    "ring": proxreg.Ball([0, 0, 0], 2.0) - proxreg.Ellipsoid([0, 0, 0], np.diag([4.0, 1, 1])),
    "ball_and_halfspace": proxreg.Ball([0, 0, 0], 1.0) & proxreg.Halfspace([1, 1, 1], 0.3),
    "two_holes": proxreg.Box([-2, -2, -2], [2, 2, 2]) - (proxreg.Ball([-0.5, 0, 0], 0.7)
                                                          | proxreg.Ball([0.6, 0.2, 0], 0.6)),
}
ALL = {**LEAVES, **COMPOUND}


def _regular(K, x, delta=1e-4):
    """Whether x is away from ties and kinks: same piece and active set in a neighbourhood."""
    def signature(p):
        r = proxreg.project_batch(K, p[None])
        k = int(r.piece[0])
        if r.distance[0] == 0:
            return (k, "inside")
        cons = pt._constraints(K.pieces[k], pt._polish(K.pieces[k], p, r.x[0], None)
                               if not K.pieces[k].has_closed_form else r.x[0], 1e-6)
        return (k, len(cons))
    base = signature(x)
    for j in range(K.dim):
        for s in (-1, 1):
            e = np.zeros(K.dim)
            e[j] = s * delta
            if signature(x + e) != base:
                return False
    return True


def _points(K, m, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < m:
        x = rng.normal(size=K.dim) * 1.5
        if _regular(K, x):
            out.append(x)
    return np.array(out)


@pytest.mark.parametrize("name", list(ALL))
def test_gradcheck_on_every_leaf_and_on_unions_and_holes(name):
    K = ALL[name]
    X = torch.tensor(_points(K, 6, seed=1), dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: pt.project(K, x), (X,), eps=1e-6, atol=1e-6,
                                    rtol=1e-5)
    # and the projected rows are proxreg's certified answers
    y, res = pt.project(K, X, return_result=True)
    assert res.success.all()
    ref = proxreg.project_batch(K, X.detach().numpy())
    np.testing.assert_allclose(res.distance, ref.distance, rtol=1e-9, atol=1e-12)
    # polishing keeps the certificate: within the gap of the engine's proven lower bound
    assert (res.distance - ref.lower_bound <= np.maximum(1e-9, 1e-7 * res.distance)).all()
    assert (res.lower_bound == ref.lower_bound).all()
    assert K.contains(y.detach().numpy(), tol=1e-9).all()


def test_closed_form_jacobians():
    # a ball from outside and a hole from inside: (r/d)(I - uuᵀ)
    c, r = np.array([0.1, -0.2, 0.3]), 0.8
    for K, x in ((proxreg.Ball(c, r), c + np.array([1.2, 0.5, -0.4])),
                 (~proxreg.Ball(c, r), c + np.array([0.2, -0.1, 0.3]))):
        d = np.linalg.norm(x - c)
        u = (x - c) / d
        np.testing.assert_allclose(pt.jacobian(K, x), (r / d) * (np.eye(3) - np.outer(u, u)),
                                   atol=1e-12)
    # a box: the identity on the free coordinates, zero on the clamped ones
    B = proxreg.Box([-1, -1, -1], [1, 1, 1])
    np.testing.assert_allclose(pt.jacobian(B, np.array([2.0, 0.3, -5.0])),
                               np.diag([0.0, 1.0, 0.0]), atol=1e-15)
    # a half-space: the projection onto its tangent plane
    a = np.array([1.0, 2.0, -2.0])
    H = proxreg.Halfspace(a, 0.5)
    np.testing.assert_allclose(pt.jacobian(H, np.array([3.0, 1.0, 0.0])),
                               np.eye(3) - np.outer(a, a) / (a @ a), atol=1e-14)
    # inside: the identity
    np.testing.assert_array_equal(pt.jacobian(B, np.array([0.1, 0.2, 0.3])), np.eye(3))


def test_conventions_at_ties_and_kinks():
    # tie: the midpoint between two boxes; the derivative is the chosen piece's (piece 0)
    K = proxreg.Box([-2], [-1]) | proxreg.Box([1], [2])
    x = torch.tensor([[0.0]], dtype=torch.float64, requires_grad=True)
    y, res = pt.project(K, x, return_result=True)
    assert res.piece[0] == 0 and y.item() == -1.0
    y.sum().backward()
    assert x.grad.item() == 0.0  # the face x = -1 is active: y does not move with x
    # kink: on the boundary (zero multiplier) the constraint is inactive, as in torch.clamp
    B = proxreg.Box([-1, -1], [1, 1])
    xb = torch.tensor([[1.0, 0.5]], dtype=torch.float64, requires_grad=True)
    pt.project(B, xb).sum().backward()
    xc = torch.tensor([[1.0, 0.5]], dtype=torch.float64, requires_grad=True)
    torch.clamp(xc, -1, 1).sum().backward()
    assert torch.equal(xb.grad, xc.grad) and torch.equal(xb.grad, torch.ones(1, 2,
                                                                              dtype=torch.float64))
    # the centre of a hole: every point of the sphere is nearest; flagged, not silent
    hole = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
    x0 = torch.zeros(1, 2, dtype=torch.float64, requires_grad=True)
    y0 = pt.project(hole, x0)
    with pytest.warns(pt.NonDifferentiableWarning, match="not differentiable"):
        y0.sum().backward()


def test_metric_projection_gradients_match_finite_differences():
    W = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])
    for K in (proxreg.Ball([0, 0, 0], 1.0), COMPOUND["hole"]):
        X = torch.tensor(np.array([[1.5, 0.4, -0.3], [0.2, 0.1, 0.3]]), dtype=torch.float64,
                         requires_grad=True)
        assert torch.autograd.gradcheck(lambda x, K=K: pt.project(K, x, metric=W), (X,),
                                        eps=1e-6, atol=1e-6, rtol=1e-5)
        # jacobian() is ∂y/∂x itself (not its transpose: with a metric it is not symmetric)
        x0 = X.detach().numpy()[0]
        J = pt.jacobian(K, x0, metric=W)
        fd = np.column_stack([(pt.project(K, torch.tensor(x0 + 1e-6 * e)[None], metric=W)
                               - pt.project(K, torch.tensor(x0 - 1e-6 * e)[None], metric=W))
                              .numpy()[0] / 2e-6 for e in np.eye(3)])
        np.testing.assert_allclose(J, fd, atol=1e-6)
        assert not np.allclose(J, J.T)


def test_uncertified_rows_are_refused_or_flagged():
    hard = proxreg.Box([-3] * 3, [3] * 3) - (proxreg.Ball([0, 0, 0], 1) | proxreg.Ball([1, 0, 0], 1)
                                             | proxreg.Ball([0, 1, 0], 1))
    x = torch.tensor([[0.3, 0.4, 0.1], [2.9, 2.9, 2.9]], dtype=torch.float64)
    with pytest.raises(pt.UncertifiedProjectionError, match=r"not certified optimal \(row 0"):
        pt.project(hard, x, max_nodes=1, metric=np.eye(3))
    with pytest.warns(UserWarning, match="best points found are returned"):
        y, res = pt.project(hard, x, max_nodes=1, metric=np.eye(3), uncertified="warn",
                            return_result=True)
    assert not res.success[0] and res.success[1]
    assert hard.contains(y.numpy(), tol=1e-9).all()
    empty = proxreg.Box([0, 0], [1, 1]) & proxreg.Box([2, 2], [3, 3])
    with pytest.raises(pt.UncertifiedProjectionError, match="no feasible point"):
        pt.project(empty, torch.zeros(1, 2), uncertified="ignore")
    with pytest.raises(proxreg.OptionError, match="`uncertified` must be"):
        pt.project(hard, x, uncertified="maybe")
    with pytest.raises(proxreg.DimensionError, match=r"shape \(\.\.\., 3\)"):
        pt.project(hard, torch.zeros(2, 2))
    with pytest.raises(TypeError, match="floating-point"):
        pt.project(hard, torch.zeros(2, 3, dtype=torch.int64))


def test_shapes_dtypes_and_the_layer():
    K = COMPOUND["union"]
    layer = pt.ProjectionLayer(K)
    x = torch.randn(4, 5, 3, generator=torch.Generator().manual_seed(0))  # float32, (..., n)
    y = layer(x)
    assert y.shape == x.shape and y.dtype == torch.float32
    assert len(layer.last_result) == 20 and layer.last_result.success.all()
    np.testing.assert_allclose(y.reshape(-1, 3).numpy(), layer.last_result.x, atol=1e-6)
    with pytest.raises(proxreg.OptionError, match="unknown option"):
        pt.ProjectionLayer(K, max_node=3)
    assert "pieces=2" in repr(layer)


def test_cvxpy_leaf_boundary_has_no_derivative():
    cp = pytest.importorskip("cvxpy")
    v = cp.Variable(2)
    K = proxreg.CvxpySet(v, [cp.norm(v, 1) <= 1])
    x = torch.tensor([[2.0, 0.3]], dtype=torch.float64, requires_grad=True)
    y = pt.project(K, x)
    with pytest.raises(NotImplementedError, match="CvxpySet"):
        y.sum().backward()
    inside = torch.tensor([[0.1, 0.2]], dtype=torch.float64, requires_grad=True)
    pt.project(K, inside).sum().backward()   # inside: identity, no constraint needed
    assert torch.equal(inside.grad, torch.ones(1, 2, dtype=torch.float64))


def _fit(K, n_rows, steps, seed=0):
    gen = torch.Generator().manual_seed(seed)
    inputs = torch.randn(n_rows, 3, generator=gen, dtype=torch.float64)
    true = torch.randn(3, 2, generator=gen, dtype=torch.float64)
    targets = pt.project(K, inputs @ true * 2.0).detach()
    model = torch.nn.Sequential(torch.nn.Linear(3, 2, dtype=torch.float64),
                                pt.ProjectionLayer(K))
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    losses = []
    for _ in range(steps):
        opt.zero_grad()
        out = model(inputs)
        loss = ((out - targets) ** 2).sum(dim=1).mean()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        assert K.contains(out.detach().numpy(), tol=1e-9).all()   # every output in K
    return model, inputs, targets, losses


def test_end_to_end_training_through_the_layer():
    # a linear map followed by the projection onto a non-convex set (outside a disc, or a
    # far box) must fit targets in the set: training moves the pre-projection outputs
    K = ~proxreg.Ball([0, 0], 1.0) | proxreg.Box([3, 3], [4, 4])
    _, _, _, losses = _fit(K, 64, 150)
    assert losses[-1] < 0.02 * losses[0]


def test_gradient_of_a_loss_through_a_ring_matches_central_differences():
    # a ring is not closed form: branch and bound, polished, differentiated on its piece
    K = proxreg.Ball([0, 0], 2.0) - proxreg.Ball([0, 0], 1.0)
    model, inputs, targets, losses = _fit(K, 12, 25)
    assert losses[-1] < losses[0]
    w = model[0].weight
    with torch.no_grad():
        base = w.clone()
    g = torch.autograd.grad(((model(inputs) - targets) ** 2).sum(), w)[0]
    eps, fd = 1e-6, torch.zeros_like(w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pt.NonDifferentiableWarning)
        for idx in np.ndindex(*w.shape):
            with torch.no_grad():
                for s in (1, -1):
                    w.copy_(base)
                    w[idx] += s * eps
                    fd[idx] += s * ((model(inputs) - targets) ** 2).sum() / (2 * eps)
            with torch.no_grad():
                w.copy_(base)
    torch.testing.assert_close(g, fd, atol=1e-5, rtol=1e-5)
