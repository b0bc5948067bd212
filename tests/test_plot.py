"""proxreg.plot: the pictures reflect the sets (areas, slices, arrow counts), not just no error."""

import subprocess
import sys

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import proxreg  # noqa: E402
from proxreg.errors import DimensionError, OptionError  # noqa: E402
from proxreg.plot import grid_membership, plot_projections, plot_set  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _bare_axes():
    fig = plt.figure(figsize=(4, 4), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    return fig, ax


def _dark_fraction(fig, ax) -> float:
    """Fraction of dark pixels inside the axes' drawn window (the aspect may shrink it)."""
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float)
    box = ax.get_window_extent()
    height = rgb.shape[0]
    rows = slice(int(round(height - box.y1)) + 1, int(round(height - box.y0)) - 1)
    cols = slice(int(round(box.x0)) + 1, int(round(box.x1)) - 1)
    return float((rgb[rows, cols].mean(axis=-1) < 128).mean())


CASES = [
    # (set, bounds, analytic area fraction of the window)
    (proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5), ((-2, 2), (-2, 2)),
     (4 - np.pi / 4) / 16),
    (proxreg.Box([-2, -2], [2, np.inf]) - proxreg.Ball([0, 2], 2), ((-2, 2), (-2, 4)),
     (24 - 4 * np.pi) / 24),
    (proxreg.Box([0, 1], [2, 3]) | proxreg.Polytope([[1, 1], [1, -1], [-1, 1], [-1, -1]],
                                                    [7, 3, -1, -5]), ((0, 5), (0, 4)),
     (4 + 2) / 20),
]


@pytest.mark.parametrize("K, bounds, fraction", CASES)
def test_membership_image_area_matches_the_set(K, bounds, fraction):
    fig, ax = _bare_axes()
    plot_set(K, ax, bounds=bounds, resolution=300, color="black", alpha=1.0, linewidth=0.3)
    image = ax.images[-1].get_array()
    assert image.shape == (300, 300)
    assert image.mean() == pytest.approx(fraction, abs=0.01)
    # the rendered pixels: black where K is (the boundary line adds a little)
    assert _dark_fraction(fig, ax) == pytest.approx(fraction, abs=0.02)


def test_slice_of_a_3d_ball_is_the_disc_of_the_right_radius():
    K = proxreg.Ball([0, 0, 0], 1.0)
    _, _, inside, _ = grid_membership(K, bounds=((-1, 1), (-1, 1)), resolution=400,
                                      slice_at=[0, 0, 0.6])
    assert inside.mean() == pytest.approx(np.pi * 0.8**2 / 4, abs=0.005)
    # dims picks the drawn coordinates: slicing y = 0.6 over (x, z) gives the same disc
    _, _, inside2, _ = grid_membership(K, bounds=((-1, 1), (-1, 1)), resolution=400,
                                       slice_at=[0, 0.6, 0], dims=(0, 2))
    assert np.array_equal(inside, inside2)


def test_membership_grid_orientation():
    # the right half-plane x >= 0.5: only columns with x >= 0.5 are inside, every row alike
    K = proxreg.Halfspace([-1, 0], -0.5)
    xs, ys, inside, _ = grid_membership(K, bounds=((0, 1), (0, 2)), resolution=10)
    assert np.array_equal(inside, np.broadcast_to(xs >= 0.5, inside.shape))
    assert ys.min() > 0 and ys.max() < 2


def test_default_bounds_cover_an_unbounded_set():
    K = proxreg.Box([-2, -2], [2, np.inf]) - proxreg.Ball([0, 2], 2)
    ax = plot_set(K, resolution=50)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 < -2 and x1 > 2 and y0 < -2 and np.isfinite(y1) and y1 > 4


def test_projection_arrows_one_per_moved_point():
    K = proxreg.Box([0, 1], [2, 3]) | proxreg.Ball([4, 2], 1)
    points = np.array([[1, 2], [-1, 2], [4, 2], [6, 2], [3, 0.5], [1.5, 2.9], [2.5, 2]])
    ax = plot_set(K, bounds=((-2, 7), (-1, 4)), resolution=60)
    ax, res = plot_projections(K, points, ax)
    outside = ~K.contains(points)
    assert outside.sum() == 4
    (quiver,) = [c for c in ax.collections if isinstance(c, matplotlib.quiver.Quiver)]
    assert len(quiver.U) == outside.sum()
    np.testing.assert_allclose(quiver.U, (res.x - points)[outside, 0])
    np.testing.assert_allclose(quiver.V, (res.x - points)[outside, 1])
    assert K.contains(res.x, tol=1e-7).all()
    np.testing.assert_allclose(res.x[~outside], points[~outside])


def test_plot_projections_accepts_a_precomputed_result_and_slices():
    K = proxreg.Ball([0, 0, 0], 1.0) - proxreg.Ball([0, 0, 0], 0.5)
    points = np.array([[0.1, 0, 0], [2, 0, 0], [0, 0, 0.7]])
    res = proxreg.project_batch(K, points)
    ax = plot_set(K, slice_at=[0, 0, 0], bounds=((-1.5, 1.5), (-1.5, 1.5)), resolution=50)
    ax, res2 = plot_projections(K, points, ax, result=res, dims=(0, 2))
    assert res2 is res
    (quiver,) = [c for c in ax.collections if isinstance(c, matplotlib.quiver.Quiver)]
    assert len(quiver.U) == 2


def test_errors_name_the_argument():
    K3 = proxreg.Ball([0, 0, 0], 1.0)
    with pytest.raises(DimensionError, match="slice_at"):
        plot_set(K3)
    with pytest.raises(DimensionError, match="slice_at"):
        plot_set(K3, slice_at=[0, 0])
    with pytest.raises(OptionError, match="dims"):
        plot_set(K3, slice_at=[0, 0, 0], dims=(0, 0))
    with pytest.raises(OptionError, match="bounds"):
        plot_set(proxreg.Ball([0, 0], 1), bounds=((1, 0), (0, 1)))
    with pytest.raises(OptionError, match="resolution"):
        plot_set(proxreg.Ball([0, 0], 1), resolution=1)
    with pytest.raises(DimensionError, match="dimension >= 2"):
        plot_set(proxreg.Ball([0], 1))


def test_import_proxreg_does_not_import_matplotlib():
    code = "import sys, proxreg; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_rendered_image_is_not_flipped():
    # y >= 1.5 in the window [0, 2]²: the top quarter of the picture is filled, the rest is not
    fig, ax = _bare_axes()
    plot_set(proxreg.Halfspace([0, -1], -1.5), ax, bounds=((0, 2), (0, 2)), resolution=200,
             color="black", alpha=1.0, linewidth=0.3)
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float).mean(axis=-1)
    box = ax.get_window_extent()
    top, bottom = int(round(rgb.shape[0] - box.y1)), int(round(rgb.shape[0] - box.y0))
    quarter = (bottom - top) // 4
    assert (rgb[top + 2:top + quarter - 2] < 128).mean() > 0.95
    assert (rgb[top + quarter + 2:bottom - 2] < 128).mean() < 0.02
