"""A QP backend that injects faults, for the fault-injection tests.

It wraps a real backend (daqp) and, on a seeded random fraction of its calls, does one of:

* ``raise``: the solver raises inside the call (caught like a real backend catches its solver's
  errors: the call is ``FAILED``);
* ``nan``: returns NaN in the point and the multipliers, with status ``OPTIMAL``;
* ``multipliers``: returns wrong multipliers (scaled, shifted, sign-flipped at random);
* ``point``: returns an infeasible point (the solution moved off its active constraints);
* ``infeasible``: says ``INFEASIBLE`` with a random, non-certifying ray;
* ``sleep``: sleeps past the projection's time limit, then answers correctly.

Register it with :func:`install` (through :func:`proxreg.backends.register_backend`) and call
``proxreg.project(..., backend="faulty")``. Its counters say how many calls and faults there
were.
"""

from __future__ import annotations

import time

import numpy as np

from proxreg.backends import QPSolution, QPStatus, get_backend, register_backend

__all__ = ["FaultyBackend", "install", "KINDS"]

KINDS = ("raise", "nan", "multipliers", "point", "infeasible", "sleep")


class FaultyBackend:
    """A backend object (``NAME``, ``OPTIONS``, ``solve``) with seeded faults."""

    NAME = "faulty"
    OPTIONS = frozenset()

    def __init__(self, rng: np.random.Generator, rate: float = 0.3, kinds=KINDS,
                 sleep: float = 0.05, inner: str = "daqp"):
        self.rng = rng
        self.rate = rate
        self.kinds = tuple(kinds)
        self.sleep = sleep
        self.inner = inner
        self.calls = 0
        self.faults = dict.fromkeys(KINDS, 0)

    def reset(self, rng: np.random.Generator, rate: float | None = None, kinds=None) -> None:
        """Start a new run: new generator, optionally another rate or fault kinds."""
        self.rng = rng
        if rate is not None:
            self.rate = rate
        if kinds is not None:
            self.kinds = tuple(kinds)

    @property
    def injected(self) -> int:
        """Faults injected so far."""
        return sum(self.faults.values())

    def solve(self, H, f, G, h, A, b, **options) -> QPSolution:
        """Solve with the inner backend, then perhaps spoil the answer."""
        self.calls += 1
        kind = None
        if self.rng.random() < self.rate:
            kind = self.kinds[int(self.rng.integers(len(self.kinds)))]
            self.faults[kind] += 1
        if kind == "raise":
            try:
                raise ValueError("injected solver failure")
            except ValueError:  # what every real backend does with its solver's errors
                return QPSolution(QPStatus.FAILED, None, None, None, self.NAME)
        if kind == "sleep":
            time.sleep(self.sleep)
        sol = get_backend(self.inner).solve(H, f, G, h, A, b)
        sol = QPSolution(sol.status, sol.y, sol.lam, sol.nu, self.NAME)
        if kind == "nan":
            n = H.shape[0]
            return QPSolution(QPStatus.OPTIMAL, np.full(n, np.nan), np.full(G.shape[0], np.nan),
                              np.full(A.shape[0], np.nan), self.NAME)
        if kind == "infeasible":
            lam = self.rng.exponential(size=G.shape[0])
            return QPSolution(QPStatus.INFEASIBLE, None, lam, np.zeros(A.shape[0]), self.NAME)
        if sol.status is not QPStatus.OPTIMAL or sol.y is None:
            return sol
        if kind == "multipliers":
            lam = np.asarray(sol.lam, dtype=float)
            lam = lam * self.rng.uniform(0.0, 3.0, size=lam.shape) + self.rng.exponential(
                size=lam.shape) * self.rng.choice([0.0, 1.0])
            if self.rng.random() < 0.3:
                lam = -lam
            nu = np.asarray(sol.nu, dtype=float) * self.rng.uniform(-2, 2, size=np.shape(sol.nu))
            return QPSolution(QPStatus.OPTIMAL, sol.y, lam, nu, self.NAME)
        if kind == "point":
            scale = 1e-3 * (1.0 + float(np.abs(sol.y).max()))
            y = sol.y + scale * self.rng.standard_normal(sol.y.shape)
            return QPSolution(QPStatus.OPTIMAL, y, sol.lam, sol.nu, self.NAME)
        return sol


def install(rng: np.random.Generator | None = None, **kw) -> FaultyBackend:
    """Register a :class:`FaultyBackend` as ``"faulty"`` and return it."""
    fb = FaultyBackend(np.random.default_rng(0) if rng is None else rng, **kw)
    register_backend(fb)
    return fb
