"""Pictures of sets and projections (needs matplotlib; ``import proxreg`` does not import it).

* :func:`plot_set` fills the points of a grid that lie in the set (``K.contains``) and draws
  the boundary (the zero level of ``K.violation``); for sets of dimension 3 or more it draws the
  2-D slice through ``slice_at``.
* :func:`plot_projections` draws points, their projections (:func:`proxreg.project_batch`)
  and an arrow from each point that moved to its projection.

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import proxreg
>>> from proxreg.plot import plot_set, plot_projections
>>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
>>> ax = plot_set(K, bounds=((-1.5, 1.5), (-1.5, 1.5)))
>>> ax, res = plot_projections(K, [[0.1, 0.2], [2.0, 0.0]], ax=ax)
>>> res.distance.round(3).tolist()
[0.276, 1.0]

"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import as_points
from .errors import DimensionError, OptionError
from .project import BatchResult, project_batch
from .sets.base import Set

__all__ = ["plot_set", "plot_projections", "grid_membership"]


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.figure().add_subplot()


def _check_dims(K: Set, dims: Any) -> tuple[int, int]:
    try:
        i, j = (int(d) for d in dims)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"`dims` must be two coordinate indices, got {dims!r}") from exc
    if not (0 <= i < K.dim and 0 <= j < K.dim) or i == j:
        raise OptionError(f"`dims` must be two different indices in [0, {K.dim}), got {dims!r}")
    return i, j


def _slice(K: Set, slice_at: Any) -> np.ndarray:
    if slice_at is None:
        if K.dim > 2:
            raise DimensionError(
                f"K has dimension {K.dim}: pass `slice_at` (a point of length {K.dim} fixing the "
                "other coordinates) to draw a 2-D slice"
            )
        return np.zeros(K.dim)
    p = np.array(slice_at, dtype=float).reshape(-1)
    if p.shape != (K.dim,) or not np.isfinite(p).all():
        raise DimensionError(f"`slice_at` must be a finite point of length {K.dim}, "
                             f"got shape {p.shape}")
    return p


def _default_bounds(K: Set, dims: tuple[int, int]) -> tuple[tuple[float, float], ...]:
    lo, hi = K.bounding_box()
    lo, hi = np.asarray(lo, float)[list(dims)], np.asarray(hi, float)[list(dims)]
    finite = np.isfinite(lo) & np.isfinite(hi)
    scale = float(np.max(hi[finite] - lo[finite])) if finite.any() else 2.0
    scale = max(scale, 1e-9)
    out = []
    for a, b in zip(lo, hi, strict=True):
        if not np.isfinite(a) and not np.isfinite(b):
            a, b = -scale, scale
        elif not np.isfinite(a):
            a = b - 2 * scale
        elif not np.isfinite(b):
            b = a + 2 * scale
        pad = 0.1 * max(b - a, 1e-9)
        out.append((a - pad, b + pad))
    return tuple(out)


def _check_bounds(bounds: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    try:
        (x0, x1), (y0, y1) = ((float(a), float(b)) for a, b in bounds)
    except (TypeError, ValueError) as exc:
        raise OptionError(f"`bounds` must be ((xmin, xmax), (ymin, ymax)), got {bounds!r}") from exc
    if not all(np.isfinite([x0, x1, y0, y1])) or not (x0 < x1 and y0 < y1):
        raise OptionError(f"`bounds` must be finite with min < max, got {bounds!r}")
    return (x0, x1), (y0, y1)


def grid_membership(K: Set, *, bounds: Any = None, resolution: int = 400,
                    slice_at: Any = None, dims: Any = (0, 1),
                    tol: float | None = None,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Evaluate ``K`` on a ``resolution × resolution`` grid of a 2-D slice.

    Parameters are those of :func:`plot_set`.

    Returns
    -------
    xs, ys : numpy.ndarray
        The grid coordinates along ``dims[0]`` and ``dims[1]`` (pixel centres).
    inside : numpy.ndarray of bool, shape (resolution, resolution)
        ``inside[r, c]`` is whether the point ``(xs[c], ys[r])`` lies in ``K``.
    violation : numpy.ndarray, shape (resolution, resolution)
        ``K.violation`` at the grid points (its zero level is the boundary).

    """
    if not isinstance(K, Set):
        raise OptionError(f"`K` must be a proxreg set, got {type(K).__name__}")
    if K.dim < 2:
        raise DimensionError(f"plot_set draws sets of dimension >= 2, got dimension {K.dim}")
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer) or \
            resolution < 2:
        raise OptionError(f"`resolution` must be an int >= 2, got {resolution!r}")
    i, j = _check_dims(K, dims)
    base = _slice(K, slice_at)
    (x0, x1), (y0, y1) = _check_bounds(_default_bounds(K, (i, j)) if bounds is None else bounds)
    # pixel centres, so that imshow's extent is exactly the bounds
    hx, hy = (x1 - x0) / resolution, (y1 - y0) / resolution
    xs = x0 + hx * (np.arange(resolution) + 0.5)
    ys = y0 + hy * (np.arange(resolution) + 0.5)
    X, Y = np.meshgrid(xs, ys)
    P = np.tile(base, (X.size, 1))
    P[:, i], P[:, j] = X.ravel(), Y.ravel()
    v = K.violation(P)
    inside = (v <= K._membership_tols(P, tol)).reshape(X.shape)  # K.contains' rule
    return xs, ys, inside, v.reshape(X.shape)


def plot_set(K: Set, ax: Any = None, *, bounds: Any = None, resolution: int = 400,
             slice_at: Any = None, dims: Any = (0, 1), color: Any = "C0", alpha: float = 0.35,
             edgecolor: Any = None, linewidth: float = 1.5, label: str | None = None,
             tol: float | None = None) -> Any:
    """Draw a 2-D set, or a 2-D slice of a higher-dimensional one.

    Parameters
    ----------
    K : proxreg.Set
        The set.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure's axes by default.
    bounds : ((xmin, xmax), (ymin, ymax)), optional
        The window; default: ``K``'s bounding box (along ``dims``) plus 10 %, with infinite
        sides replaced by twice the finite extent.
    resolution : int
        Grid points per axis (the membership image has ``resolution²`` pixels).
    slice_at : array_like, shape (K.dim,), optional
        For ``K.dim > 2`` (required then): the point whose other coordinates are held fixed.
    dims : (int, int)
        The two coordinates drawn on the x and y axes.
    color : color
        Fill colour (any matplotlib colour).
    alpha : float
        Fill opacity.
    edgecolor : color, optional
        Boundary colour, default ``color``.
    linewidth : float
        Boundary width in points.
    label : str, optional
        Legend entry for the set (picked up by a later ``ax.legend()``).
    tol : float, optional
        Membership tolerance passed to ``K.contains`` (default: its default, ``1e-9`` times
        the set's scale).

    Returns
    -------
    matplotlib.axes.Axes
        The axes. The fill is ``ax.images[-1]`` (an image whose array is the membership grid).

    Notes
    -----
    The fill is the membership of the pixel centres (``K.contains`` on the grid), drawn as an
    image, so its area is exact up to one pixel along the boundary; the boundary is the
    contour ``K.violation = 0``.

    """
    from matplotlib.colors import ListedColormap, to_rgba
    from matplotlib.patches import Polygon

    ax = _axes(ax)
    xs, ys, inside, viol = grid_membership(K, bounds=bounds, resolution=resolution,
                                           slice_at=slice_at, dims=dims, tol=tol)
    (x0, x1), (y0, y1) = _check_bounds(_default_bounds(K, _check_dims(K, dims))
                                       if bounds is None else bounds)
    fill = to_rgba(color, alpha)
    cmap = ListedColormap([(1.0, 1.0, 1.0, 0.0), fill])
    ax.imshow(inside.astype(float), origin="lower", extent=(x0, x1, y0, y1), cmap=cmap,
              vmin=0.0, vmax=1.0, interpolation="nearest", aspect="auto", zorder=0)
    if viol.min() < 0 < viol.max():
        ax.contour(xs, ys, viol, levels=[0.0], colors=[edgecolor or color],
                   linewidths=linewidth, zorder=1)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    i, j = _check_dims(K, dims)
    ax.set_xlabel(f"$y_{{{i}}}$")
    ax.set_ylabel(f"$y_{{{j}}}$")
    if label is not None:  # an empty patch: a legend entry that draws nothing
        ax.add_patch(Polygon(np.empty((0, 2)), closed=True, facecolor=fill,
                             edgecolor=edgecolor or color, label=label))
    return ax


def plot_projections(K: Set, points: Any, ax: Any = None, *, dims: Any = (0, 1),
                     color: Any = "C3", projection_color: Any = "k", marker_size: float = 18.0,
                     arrow_width: float = 0.004, result: BatchResult | None = None,
                     **project_options: Any) -> tuple[Any, BatchResult]:
    """Draw points, their projections onto ``K`` and an arrow from each point to its projection.

    Parameters
    ----------
    K : proxreg.Set
        The set.
    points : array_like, shape (m, K.dim)
        The points to project.
    ax : matplotlib.axes.Axes, optional
        Where to draw (typically the axes of :func:`plot_set`); a new one by default.
    dims : (int, int)
        The coordinates drawn (for ``K.dim > 2``).
    color : color
        Colour of the points and the arrows.
    projection_color : color
        Colour of the projected points.
    marker_size : float
        Scatter marker size.
    arrow_width : float
        Arrow shaft width, as a fraction of the axes width.
    result : proxreg.BatchResult, optional
        Projections already computed for ``points``; otherwise ``project_batch`` is called.
    **project_options
        Options of :func:`proxreg.project_batch`.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes; the arrows are one ``Quiver`` in ``ax.collections`` (``len(quiver.U)`` is the
        number of points that moved).
    result : proxreg.BatchResult
        The projections (``x``, ``distance``, ``piece``, ``status``...).

    """
    if not isinstance(K, Set):
        raise OptionError(f"`K` must be a proxreg set, got {type(K).__name__}")
    P, _ = as_points(points, K.dim)
    i, j = _check_dims(K, dims)
    res = project_batch(K, P, **project_options) if result is None else result
    if len(res) != P.shape[0]:
        raise DimensionError(f"`result` has {len(res)} rows but `points` has {P.shape[0]}")
    ax = _axes(ax)
    Y = res.x
    moved = np.isfinite(Y).all(axis=1) & (res.distance > 0)
    if moved.any():
        ax.quiver(P[moved, i], P[moved, j], Y[moved, i] - P[moved, i], Y[moved, j] - P[moved, j],
                  angles="xy", scale_units="xy", scale=1.0, color=color, width=arrow_width,
                  zorder=3)
    ax.scatter(P[:, i], P[:, j], s=marker_size, color=color, zorder=4, label="points")
    ok = np.isfinite(Y).all(axis=1)
    ax.scatter(Y[ok, i], Y[ok, j], s=marker_size, color=projection_color, marker="x", zorder=5,
               label="projections")
    return ax, res
