"""The six batch-native benchmark systems of the seed paper, behind :func:`make`.

Every system holds ``n_tasks`` parameter sets and steps states of shape
``(n_tasks, batch, state_dim)`` with the shared integrator in
:mod:`proxreg_rl.systems.integrate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proxreg_rl.systems.arm import Arm, ArmParams
from proxreg_rl.systems.base import System, TaskParams, check_n_tasks, check_rng
from proxreg_rl.systems.bicycle import Bicycle, BicycleParams
from proxreg_rl.systems.cartpole import CartPole, CartPoleParams
from proxreg_rl.systems.double_pendulum import DoublePendulum, DoublePendulumParams
from proxreg_rl.systems.double_spring_mass import DoubleSpringMass, DoubleSpringMassParams
from proxreg_rl.systems.spring_mass import SpringMass, SpringMassParams

__all__ = [
    "NAMES",
    "SYSTEMS",
    "Arm",
    "ArmParams",
    "Bicycle",
    "BicycleParams",
    "CartPole",
    "CartPoleParams",
    "DoublePendulum",
    "DoublePendulumParams",
    "DoubleSpringMass",
    "DoubleSpringMassParams",
    "SpringMass",
    "SpringMassParams",
    "System",
    "TaskParams",
    "make",
]

#: Registry name to system class, in the order of :data:`NAMES`.
SYSTEMS: dict[str, type[System]] = {
    cls.name: cls for cls in (SpringMass, DoubleSpringMass, CartPole, DoublePendulum, Bicycle, Arm)
}

#: The valid system names.
NAMES: tuple[str, ...] = tuple(SYSTEMS)


def make(name: str, n_tasks: int = 10, *, rng: np.random.Generator) -> System:
    """Create ``n_tasks`` tasks of the system called ``name``.

    Parameters
    ----------
    name : str
        One of :data:`NAMES`: ``spring_mass``, ``double_spring_mass``, ``cartpole``,
        ``double_pendulum``, ``bicycle``, ``arm``.
    n_tasks : int, optional
        Number of tasks (parameter sets), default 10.
    rng : numpy.random.Generator
        Source of randomness for the parameters and the start means.

    Returns
    -------
    System
        The system, holding ``n_tasks`` tasks.

    Raises
    ------
    ValueError
        If ``name`` is unknown or ``n_tasks`` is not a positive int.
    TypeError
        If ``rng`` is not a :class:`numpy.random.Generator`.

    """
    cls: Any = SYSTEMS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"unknown system {name!r}; valid names are {', '.join(NAMES)}")
    check_n_tasks(n_tasks)
    check_rng(rng)
    return cls.sample(n_tasks, rng=rng)
