""":class:`ProjectedOptimizer`: a ``torch.optim.Optimizer`` that keeps parameters in a set.

Importing this module imports torch; :mod:`proxreg_rl.wrappers` re-exports the class lazily
(``from proxreg_rl.wrappers import ProjectedOptimizer``), so that gymnasium-only code does
not pay for torch.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch

import proxreg
from proxreg import ProjectionResult, Set
from proxreg_rl.wrappers import _check_options, _check_set, project_params

__all__ = ["ProjectedOptimizer"]


class ProjectedOptimizer(torch.optim.Optimizer):
    """Keep chosen parameters of a torch model in a proxreg set ``K`` while training.

    A :class:`torch.optim.Optimizer` wrapping another one: every ``step()`` takes the wrapped
    optimizer's step, then replaces the parameters in ``params`` (flattened and concatenated
    in the order given), under ``torch.no_grad()``, by their Euclidean projection onto ``K``.
    The parameters are also projected once at construction, so the constraint holds from
    the first forward pass.

    It shares the wrapped optimizer's ``param_groups``, ``state`` and ``defaults`` (the same
    objects), so learning-rate schedulers (``torch.optim.lr_scheduler.StepLR(opt, 10)``),
    ``state_dict()`` / ``load_state_dict()``, ``zero_grad()``, ``add_param_group()`` and
    AMP's ``torch.amp.GradScaler`` (``scaler.step(opt)``: unscale, skip on inf, else step and
    project) all work on it as on the wrapped optimizer. Its ``state_dict`` is the wrapped
    optimizer's: a checkpoint loads into either.

    Parameters
    ----------
    optimizer : torch.optim.Optimizer
        Any optimizer; it still owns the update rule and its state.
    params : iterable of torch.Tensor
        The constrained parameters (a subset of the optimizer's); their total number of
        entries must be ``K.dim``. Other parameters are left to the optimizer alone.
    K : proxreg.Set
        The constraint set.
    **project_options
        Options of :func:`proxreg.project` (``max_nodes``, ``rel_gap``, ``metric``, ...).

    Attributes
    ----------
    optimizer : torch.optim.Optimizer
        The wrapped optimizer.
    params : list of torch.Tensor
        The constrained parameters.
    K : proxreg.Set
        The constraint set.
    last_result : proxreg.ProjectionResult
        The certificate of the latest projection (``distance`` is how far it moved them).

    Notes
    -----
    The projection is computed in float64 and written back in the parameters' dtype: float32
    parameters satisfy ``K`` up to float32 rounding (about 1e-7 relative); use float64
    parameters when membership must hold to ``feas_tol``. A step skipped by a ``GradScaler``
    (inf or NaN gradients) changes nothing and projects nothing.

    Examples
    --------
    >>> import torch, proxreg
    >>> w = torch.nn.Parameter(torch.zeros(2, dtype=torch.float64))
    >>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)   # non-convex
    >>> opt = ProjectedOptimizer(torch.optim.SGD([w], lr=0.1), [w], K)
    >>> bool(K.contains(w.detach().numpy()))
    True
    >>> sched = torch.optim.lr_scheduler.StepLR(opt, step_size=10, gamma=0.5)

    """

    def __init__(self, optimizer: torch.optim.Optimizer, params: Iterable[torch.Tensor], K: Set,
                 **project_options: Any) -> None:
        if not isinstance(optimizer, torch.optim.Optimizer):
            raise TypeError(f"`optimizer` must be a torch.optim.Optimizer, "
                            f"got {type(optimizer).__name__}")
        if isinstance(optimizer, ProjectedOptimizer):
            raise TypeError("`optimizer` is already a ProjectedOptimizer; wrap its .optimizer "
                            "with one set that is the intersection of both")
        params = list(params)
        if not params:
            raise ValueError("`params` must contain at least one tensor")
        for i, p in enumerate(params):
            if not isinstance(p, torch.Tensor):
                raise TypeError(f"`params[{i}]` must be a torch.Tensor, got {type(p).__name__}")
        owned = {id(p) for g in optimizer.param_groups for p in g["params"]}
        if any(id(p) not in owned for p in params):
            raise ValueError("every tensor in `params` must be one of the optimizer's parameters")
        K = _check_set(K)
        total = sum(p.numel() for p in params)
        if total != K.dim:
            raise proxreg.DimensionError(
                f"`params` have {total} entries in total but `K` has dimension {K.dim}"
            )
        _check_options(K, project_options)
        # what torch.optim.Optimizer.__init__ sets, sharing the wrapped optimizer's objects
        self.optimizer = optimizer
        self.defaults = optimizer.defaults
        self._optimizer_step_pre_hooks = OrderedDict()
        self._optimizer_step_post_hooks = OrderedDict()
        self._optimizer_state_dict_pre_hooks = OrderedDict()
        self._optimizer_state_dict_post_hooks = OrderedDict()
        self._optimizer_load_state_dict_pre_hooks = OrderedDict()
        self._optimizer_load_state_dict_post_hooks = OrderedDict()
        self._patch_step_function()
        self._warned_capturable_if_run_uncaptured = True
        self.params = params
        self.K = K
        self.project_options = dict(project_options)
        self.last_result: ProjectionResult = self.project()

    # the wrapped optimizer's containers, always (load_state_dict rebinds them there)
    @property
    def param_groups(self) -> list[dict[str, Any]]:  # type: ignore[override]
        """The wrapped optimizer's ``param_groups`` (the same list)."""
        return self.optimizer.param_groups

    @param_groups.setter
    def param_groups(self, value: list[dict[str, Any]]) -> None:
        self.optimizer.param_groups = value

    @property
    def state(self) -> Any:  # type: ignore[override]
        """The wrapped optimizer's ``state`` (the same dict)."""
        return self.optimizer.state

    @state.setter
    def state(self, value: Any) -> None:
        self.optimizer.state = value

    def project(self) -> ProjectionResult:
        """Project the constrained parameters onto ``K`` now; return the certificate."""
        with torch.no_grad():
            theta = np.concatenate([p.detach().cpu().double().reshape(-1).numpy()
                                    for p in self.params])
            y, res = project_params(theta, self.K, **self.project_options)
            if res.distance > 0:
                start = 0
                for p in self.params:
                    n = p.numel()
                    p.copy_(torch.from_numpy(y[start:start + n]).reshape(p.shape))
                    start += n
        self.last_result = res
        return res

    def step(self, closure: Any = None) -> Any:  # type: ignore[override]
        """Take the wrapped optimizer's step, then project; return the closure's loss."""
        loss = self.optimizer.step() if closure is None else self.optimizer.step(closure)
        self.project()
        return loss

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Reset the gradients (the wrapped optimizer's ``zero_grad``)."""
        self.optimizer.zero_grad(set_to_none=set_to_none)

    def state_dict(self) -> dict[str, Any]:  # type: ignore[override]
        """Return the wrapped optimizer's ``state_dict()`` (the projection keeps no state)."""
        return self.optimizer.state_dict()

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:  # type: ignore[override]
        """Load into the wrapped optimizer (``param_groups`` and ``state`` follow it)."""
        self.optimizer.load_state_dict(state_dict)

    def add_param_group(self, param_group: dict[str, Any]) -> None:
        """Add a group to the wrapped optimizer (its parameters are not constrained)."""
        self.optimizer.add_param_group(param_group)

    def __getstate__(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def __repr__(self) -> str:
        return (f"ProjectedOptimizer({type(self.optimizer).__name__}, "
                f"{len(self.params)} tensor(s), K.dim={self.K.dim})")
