"""proxreg.fast: the compiled single-point projector agrees with project / project_batch."""

import numpy as np
import pytest

import proxreg
from proxreg.fast import compile_projector, has_closed_form

B, Ball, H = proxreg.Box, proxreg.Ball, proxreg.Halfspace
SETS = [
    B([-2.0], [-0.5]) | B([0.5], [2.0]),
    Ball([0.3], 0.4) | H([1.0], -1.0) | H([-2.0], -6.0) | ~Ball([10.0], 2.0),
    ~Ball([0.0], 1.0),
    B([-1, -1], [1, 1]) | Ball([3, 0], 1) | H([1, 1], -4),
    ~Ball([0, 0, 0], 1),
    ~B([-1, -1], [1, 1]),                                   # four half-spaces
    Ball([0, 0], 1) | ~Ball([0, 0], 2),
    proxreg.Union(*[B([i], [i + 0.5]) for i in range(20)]),  # one stacked group
    proxreg.Union(*[Ball([i, 0], 0.3) for i in range(9)] + [H([0, 1], -5)]),  # two groups
]


@pytest.mark.parametrize("K", SETS, ids=[str(i) for i in range(len(SETS))])
def test_compiled_projector_agrees_with_project_batch(K):
    proj = compile_projector(K)
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(size=(300, K.dim)) * 3,
                   rng.uniform(-12, 12, size=(100, K.dim))])
    ref = proxreg.project_batch(K, X)
    for i, x in enumerate(X):
        y, d, k = proj(x)
        np.testing.assert_allclose(y, ref.x[i], atol=1e-12)
        assert d == pytest.approx(ref.distance[i], abs=1e-12)
        assert k == ref.piece[i] or ref.distance[i] == 0   # inside: any containing piece
        assert K.contains(y, tol=1e-12)
        if K.dim == 1:
            ys, ds, ks = proj.scalar(float(x[0]))
            assert ys == pytest.approx(y[0], abs=1e-12) and ds == pytest.approx(d, abs=1e-12)
            assert ks == k
    r = proj.project(X[0])
    assert r.status is proxreg.Status.OPTIMAL and r.gap == 0.0
    assert r.piece_label == K.pieces[r.piece].label


def test_ties_go_to_the_first_piece_and_centres_to_the_first_axis():
    K = B([-2.0], [-1.0]) | B([1.0], [2.0])
    proj = compile_projector(K)
    assert proj(np.array([0.0]))[2] == 0 and proj.scalar(0.0) == (-1.0, 1.0, 0)
    hole = ~Ball([0.0, 0.0], 1.0)
    y, d, _ = compile_projector(hole)(np.zeros(2))
    np.testing.assert_array_equal(y, [1.0, 0.0])
    np.testing.assert_array_equal(y, proxreg.project(hole, [0.0, 0.0]).x)
    assert compile_projector(~Ball([0.0], 1.0)).scalar(0.0) == (1.0, 1.0, 0)


def test_refuses_sets_without_a_closed_form_and_bad_points():
    ring = Ball([0, 0], 2) - Ball([0, 0], 1)
    assert not has_closed_form(ring)
    with pytest.raises(proxreg.NotRepresentableError, match="use proxreg.project"):
        compile_projector(ring)
    with pytest.raises(TypeError, match="proxreg set"):
        has_closed_form("box")
    proj = compile_projector(B([0, 0], [1, 1]))
    with pytest.raises(proxreg.DimensionError, match=r"shape \(2,\)"):
        proj.project([1, 2, 3])
    with pytest.raises(proxreg.InvalidPointError, match="finite"):
        proj.project([np.nan, 0])
    with pytest.raises(ValueError, match="dimension 1"):
        proj.scalar(0.5)
