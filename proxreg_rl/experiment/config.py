"""The protocol configuration: one frozen object, named presets, TOML files and overrides.

A :class:`Protocol` says everything a ``proxreg-rl reproduce`` run does.  Its fields are of two
kinds:

* **run fields** (:data:`RUN_FIELDS`): which systems, methods and tasks, how many iterations,
  the root seed, the projection;
* **system fields** (:data:`SYSTEM_FIELDS`): the learning setting (discount, step rule, start,
  constraint scale, ...).  The flat field is the value for every system; ``per_system`` holds
  the values that differ for some systems (``{"cartpole": {"gamma": 0.99}}``), and
  :meth:`Protocol.settings` returns a system's resolved :class:`SystemSettings`.

A configuration is built in **layers** (:func:`resolve`): a named preset (:data:`PRESETS`),
then TOML files, then command-line overrides.  Within a layer, a top-level key sets the value
for every system *and drops the per-system values of that key from the earlier layers*;
a ``[system]`` table of the same layer then sets values for that system only.  So
``--set gamma=0.9`` means discount 0.9 everywhere, whatever the preset said per system, and
``--set cartpole.gamma=0.99`` changes the cart-pole only.

The TOML form (:meth:`Protocol.to_toml`, :meth:`Protocol.from_toml`) is the same layer
format, so a run store's ``config.toml`` can be passed back as ``--config``::

    preset = "legacy-2026"        # optional: the base layer (default: the caller's default)
    iterations = 200
    gamma = 0.9
    [cartpole]
    gamma = 0.99

The field defaults of :class:`Protocol` are the ``legacy-2026`` preset (the choices of the
first reproduction, kept to reproduce its numbers).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from proxreg_rl import systems as systems_mod
from proxreg_rl.constraints import PROJECTIONS
from proxreg_rl.learners import METHODS, STEPS

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "RUN_FIELDS",
    "SYSTEM_FIELDS",
    "Preset",
    "Protocol",
    "ProtocolError",
    "RunKey",
    "SystemSettings",
    "parse_assignment",
    "resolve",
]

#: Version of the run-store layout and of the recorded configuration.
FORMAT_VERSION = 3  # 3: per-system settings, presets, the store written by the client only


class ProtocolError(ValueError):
    """Bad protocol input or a run store that does not match the requested protocol."""


# -- field specifications -----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Spec:
    kind: type  # int, float, bool, str or tuple (of str)
    expected: str
    check: Callable[[Any], bool]
    help: str


def _choice(values: Sequence[str]) -> Callable[[Any], bool]:
    return lambda v: v in values


def _names_ok(valid: Sequence[str]) -> Callable[[Any], bool]:
    return lambda v: bool(v) and all(n in valid for n in v) and len(set(v)) == len(v)


#: Start rules of the policy gains (``gains``): ``uniform`` ``U[0, 1]`` (the seed's), ``lqr``
#: the LQR gain of the task's model for ``Q = I, R = gains_r I`` (a stabilising start).
GAIN_RULES = ("uniform", "lqr")
#: Rules for the constraint constant ``k`` (``k_rule``): ``initial_gains``
#: ``k = k_scale ||theta0_{1:n-1}||^2``; ``lqr``: ``k = k_scale max(||theta_r,1:n-1||^2,
#: theta_r,n^2)`` with ``theta_r`` the LQR gain for ``R = k_r I``, which then lies in ``K``
#: (for ``k_scale <= 1``).
K_RULES = ("initial_gains", "lqr")
#: Start-state rules (``start``): ``uniform``: means ``U[0, start_scale * start_high]``.
START_RULES = ("uniform",)
#: Episode handling (``episode``; :mod:`proxreg_rl.rollout`).
EPISODE_RULES = ("legacy", "terminate")
#: Learning-rate rules (``rate``): ``fixed`` (``step_size`` as given), ``kl_first`` (with
#: ``step = "raw"``: one rate per task, ``sqrt(2 step_size / w0^T F0 w0)``, so that the first
#: natural-gradient step from ``theta0`` has KL bound ``step_size``; then fixed).
RATE_RULES = ("fixed", "kl_first")

_SPECS: dict[str, _Spec] = {
    # run fields
    "systems": _Spec(tuple,
                     f"a non-empty list of distinct names from {', '.join(systems_mod.NAMES)}",
                     _names_ok(systems_mod.NAMES), "systems to run"),
    "methods": _Spec(tuple, f"a non-empty list of distinct names from {', '.join(METHODS)}",
                     _names_ok(tuple(METHODS)), "methods to run"),
    "tasks": _Spec(int, "a positive integer", lambda v: v >= 1, "tasks per system"),
    "iterations": _Spec(int, "a positive integer", lambda v: v >= 1, "policy updates per run"),
    "seed": _Spec(int, "a non-negative integer", lambda v: v >= 0, "root seed"),
    "projection": _Spec(str, f"one of {', '.join(PROJECTIONS)}", _choice(PROJECTIONS),
                        "projection of Mann and two-step"),
    "reuse_gradient": _Spec(bool, "true or false", lambda v: True,
                            "two-step reuses the eNAC estimate at theta for mu"),
    # system fields
    "trajectories": _Spec(int, "a positive integer", lambda v: v >= 1,
                          "episodes per eNAC estimate"),
    "horizon": _Spec(int, "a positive integer", lambda v: v >= 1, "steps per episode"),
    "gamma": _Spec(float, "a number in [0, 1]", lambda v: 0.0 <= v <= 1.0,
                   "discount of psi and the returns"),
    "step": _Spec(str, f"one of {', '.join(STEPS)}", _choice(STEPS),
                  "step rule of the natural gradient"),
    "step_size": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                       "step length (unit), KL bound (kl) or learning rate (raw)"),
    "k_scale": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                     "multiplier of the constraint constant k"),
    "k_rule": _Spec(str, f"one of {', '.join(K_RULES)}", _choice(K_RULES),
                    "how k is chosen per task"),
    "k_r": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                 "action weight R of the LQR gain that sets k (k_rule lqr)"),
    "gains": _Spec(str, f"one of {', '.join(GAIN_RULES)}", _choice(GAIN_RULES),
                   "start rule of the policy gains theta0"),
    "gains_r": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                     "action weight R of the LQR start gain (gains lqr)"),
    "start": _Spec(str, f"one of {', '.join(START_RULES)}", _choice(START_RULES),
                   "start-state rule"),
    "start_scale": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                         "start means U[0, start_scale * the system's start_high]"),
    "sigma_scale": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                         "multiplier of the exploration standard deviations sigma ~ U[0.1, 1]"),
    "episode": _Spec(str, f"one of {', '.join(EPISODE_RULES)}", _choice(EPISODE_RULES),
                     "episode handling of diverging states"),
    "state_limit": _Spec(float, "a non-negative number", lambda v: v >= 0 and math.isfinite(v),
                         "||x|| that ends an episode (episode terminate; 0: unset)"),
    "rate": _Spec(str, f"one of {', '.join(RATE_RULES)}", _choice(RATE_RULES),
                  "learning-rate rule"),
    "alpha": _Spec(float, "a number in (0, 1]", lambda v: 0.0 < v <= 1.0,
                   "Mann / two-step averaging weight"),
    "beta": _Spec(float, "a number in (0, 1]", lambda v: 0.0 < v <= 1.0,
                  "two-step's weight for mu"),
    "rho": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                 "Mann / two-step step multiplier"),
    "safeguard": _Spec(bool, "true or false", lambda v: True,
                       "re-project a combination that left K"),
    "pnac_step_scale": _Spec(float, "a positive number", lambda v: v > 0 and math.isfinite(v),
                             "PNAC's step multiplier"),
    "penalty": _Spec(float, "a non-negative number", lambda v: v >= 0 and math.isfinite(v),
                     "PNAC's penalty factor outside the non-convex part"),
}

#: Fields that are global to a run (one value for every system).
RUN_FIELDS = ("systems", "methods", "tasks", "iterations", "seed", "projection",
              "reuse_gradient")
#: Fields that may differ per system (``per_system``).
SYSTEM_FIELDS = tuple(k for k in _SPECS if k not in RUN_FIELDS)


def _coerce(name: str, value: Any, where: str = "") -> Any:
    """Check ``value`` for field ``name``; return it in the field's canonical type."""
    spec = _SPECS[name]
    label = f"{where}{name}"
    bad = ProtocolError(f"`{label}` must be {spec.expected}, got {value!r}")
    if spec.kind is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise bad
        value = bool(value)
    elif spec.kind is int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise bad
        value = int(value)
    elif spec.kind is float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)):
            raise bad
        value = float(value)
    elif spec.kind is str:
        if not isinstance(value, str):
            raise bad
    else:  # tuple of names
        if isinstance(value, str):
            value = tuple(n.strip() for n in value.split(",") if n.strip())
        if not isinstance(value, (list, tuple)) or not all(isinstance(n, str) for n in value):
            raise bad
        value = tuple(value)
    if not spec.check(value):
        raise bad
    return value


@dataclasses.dataclass(frozen=True)
class SystemSettings:
    """The resolved learning setting of one system (:meth:`Protocol.settings`).

    Attributes are the :data:`SYSTEM_FIELDS`; see :class:`Protocol` for their meaning.
    """

    trajectories: int
    horizon: int
    gamma: float
    step: str
    step_size: float
    k_scale: float
    k_rule: str
    k_r: float
    gains: str
    gains_r: float
    start: str
    start_scale: float
    sigma_scale: float
    episode: str
    state_limit: float
    rate: str
    alpha: float
    beta: float
    rho: float
    safeguard: bool
    pnac_step_scale: float
    penalty: float

    def learner_options(self, method: str, projection: str, reuse_gradient: bool
                        ) -> dict[str, Any]:
        """Options for :func:`proxreg_rl.learners.make_learner` of ``method``."""
        opts: dict[str, Any] = {"step": self.step, "step_size": self.step_size}
        if method == "pnac":
            opts.update(step_scale=self.pnac_step_scale, penalty=self.penalty)
            return opts
        if method == "enac":
            opts.update(step_scale=self.alpha * self.rho)
            return opts
        opts.update(projection=projection, alpha=self.alpha, rho=self.rho,
                    safeguard=self.safeguard)
        if method == "two_step":
            opts.update(beta=self.beta, reuse_gradient=reuse_gradient)
        return opts


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Everything a reproduce run does (field defaults: the ``legacy-2026`` preset).

    The run fields (:data:`RUN_FIELDS`) hold one value; the system fields
    (:data:`SYSTEM_FIELDS`, marked "per system" below) hold the value for every system, and
    ``per_system`` the values that differ for some systems (:meth:`settings` resolves them).

    Parameters
    ----------
    systems, methods : tuple of str
        Which systems (:data:`proxreg_rl.systems.NAMES`) and methods (``mann``, ``two_step``,
        ``pnac``, ``enac``: the unconstrained reference); kept in canonical order.
    tasks : int
        Tasks per system (10).  Task ``t`` is the same whatever ``tasks`` is.
    iterations : int
        Policy updates per run (1000).
    seed : int
        Root seed of the tasks and of every run's noise stream.
    projection : {"exact", "decomposition"}
        Projection of Mann and two-step.
    reuse_gradient : bool
        Two-step's cheap variant (one eNAC estimate per update).
    trajectories, horizon : int
        Per system: 50 episodes of 150 steps per eNAC estimate.
    gamma : float
        Per system: discount of ``psi`` and the returns (0.9).
    step, step_size, rate : str, float, str
        Per system: step rule of the learners (:func:`proxreg_rl.learners.normalised_step`):
        ``unit`` (``step_size * w / ||w||``), ``kl`` or ``raw`` (``rate * w``), and the rate
        rule (:data:`RATE_RULES`).
    k_scale, k_rule, k_r : float, str, float
        Per system: the constraint constant ``k`` per task (:data:`K_RULES`).
    gains, gains_r : str, float
        Per system: start gains (:data:`GAIN_RULES`).
    start, start_scale : str, float
        Per system: start states (:data:`START_RULES`).
    sigma_scale : float
        Per system: the exploration standard deviations are ``sigma_scale * U[0.1, 1]`` per
        task and action dimension (1).
    episode, state_limit : str, float
        Per system: episode handling (:mod:`proxreg_rl.rollout`; ``legacy``: the system's
        clip and wrap and the state bound; ``terminate``: episodes end at
        ``||x|| > state_limit``).
    alpha, beta, rho, safeguard : float, float, float, bool
        Per system: Mann / two-step (0.8, 0.8, 0.9, re-projection of combinations that leave
        K on).
    pnac_step_scale, penalty : float
        Per system: PNAC's step multiplier (0.72) and penalty factor (10).
    per_system : mapping
        ``{system: {field: value}}`` for values that differ from the flat field.

    """

    systems: tuple[str, ...] = systems_mod.NAMES
    methods: tuple[str, ...] = ("mann", "two_step", "pnac")
    tasks: int = 10
    iterations: int = 1000
    seed: int = 0
    projection: str = "exact"
    reuse_gradient: bool = False
    trajectories: int = 50
    horizon: int = 150
    gamma: float = 0.9
    step: str = "unit"
    step_size: float = 0.1
    k_scale: float = 1.0
    k_rule: str = "initial_gains"
    k_r: float = 1e-3
    gains: str = "uniform"
    gains_r: float = 1e3
    start: str = "uniform"
    start_scale: float = 1.0
    sigma_scale: float = 1.0
    episode: str = "legacy"
    state_limit: float = 0.0
    rate: str = "fixed"
    alpha: float = 0.8
    beta: float = 0.8
    rho: float = 0.9
    safeguard: bool = True
    pnac_step_scale: float = 0.72
    penalty: float = 10.0
    per_system: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in _SPECS:
            object.__setattr__(self, name, _coerce(name, getattr(self, name)))
        # canonical order, so that the CSV order does not depend on how they were listed
        object.__setattr__(self, "systems",
                           tuple(n for n in systems_mod.NAMES if n in self.systems))
        object.__setattr__(self, "methods", tuple(n for n in METHODS if n in self.methods))
        if not isinstance(self.per_system, Mapping):
            raise ProtocolError("`per_system` must map system names to tables of settings")
        clean: dict[str, dict[str, Any]] = {}
        for system in systems_mod.NAMES:  # canonical order; entries equal to the flat field
            table = self.per_system.get(system)  # are dropped, so equal settings compare equal
            if table is None:
                continue
            if not isinstance(table, Mapping):
                raise ProtocolError(f"`{system}` must be a table of settings, got {table!r}")
            row = {}
            for key, value in table.items():
                _check_key(key, SYSTEM_FIELDS, f"{system}.")
                value = _coerce(key, value, f"{system}.")
                if value != getattr(self, key):
                    row[key] = value
            if row:
                clean[system] = dict(sorted(row.items()))
        unknown = sorted(set(self.per_system) - set(systems_mod.NAMES))
        if unknown:
            raise ProtocolError(f"unknown system {unknown[0]!r} in per_system; valid: "
                                f"{', '.join(systems_mod.NAMES)}")
        object.__setattr__(self, "per_system", clean)

    __hash__ = None  # type: ignore[assignment]  # holds a dict

    # -- resolution ---------------------------------------------------------------------
    def settings(self, system: str) -> SystemSettings:
        """Return the resolved :class:`SystemSettings` of ``system``."""
        if system not in systems_mod.NAMES:
            raise ProtocolError(f"unknown system {system!r}; valid: {', '.join(systems_mod.NAMES)}")
        over = self.per_system.get(system, {})
        return SystemSettings(**{f: over.get(f, getattr(self, f)) for f in SYSTEM_FIELDS})

    def learner_options(self, method: str, system: str | None = None) -> dict[str, Any]:
        """Options for :func:`proxreg_rl.learners.make_learner` (``system``: its settings)."""
        s = self.settings(system or self.systems[0])
        return s.learner_options(method, self.projection, self.reuse_gradient)

    def replace(self, **changes: Any) -> Protocol:
        """Return a copy with ``changes`` applied as one override layer (:func:`resolve`)."""
        return _from_layers([self.layer(), changes], "replace")

    # -- dict, TOML, store forms -----------------------------------------------------------
    def layer(self) -> dict[str, Any]:
        """Return the configuration as one layer: flat fields and ``{system: {...}}`` tables."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _SPECS}
        for name in ("systems", "methods"):
            out[name] = list(out[name])
        for system, table in self.per_system.items():
            out[system] = dict(table)
        return out

    def to_toml(self, *, header: str = "") -> str:
        """Return the configuration as a TOML document (:meth:`from_toml` reads it back)."""
        lines = [f"# {line}" if line else "#" for line in header.splitlines()]
        layer = self.layer()
        for name in _SPECS:
            lines.append(f"{name} = {_toml_value(layer[name])}")
        for system, table in self.per_system.items():
            lines.append("")
            lines.append(f"[{system}]")
            for key, value in table.items():
                lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str) -> Protocol:
        """Read a TOML layer (:meth:`to_toml`) over its ``preset`` (or :data:`DEFAULT_PRESET`).

        :meth:`to_toml` writes every flat field, so the result does not depend on the preset
        it names.
        """
        try:
            layer = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ProtocolError(f"invalid TOML: {exc}") from None
        if "preset" in layer and not isinstance(layer["preset"], str):
            raise ProtocolError(f"`preset` must be a name, got {layer['preset']!r}")
        return resolve(preset=layer.pop("preset", None), layers=[layer])

    def resolved(self) -> dict[str, Any]:
        """Return every setting, every system resolved: what a run store records and compares.

        ``systems``, ``methods`` and ``tasks`` are not part of it: a store may hold runs of
        several selections of the same protocol (they are merged, never dropped).
        """
        out: dict[str, Any] = {name: getattr(self, name) for name in RUN_FIELDS
                               if name not in ("systems", "methods", "tasks")}
        out["system"] = {s: dataclasses.asdict(self.settings(s)) for s in systems_mod.NAMES}
        out["format"] = FORMAT_VERSION
        return json.loads(json.dumps(out))  # plain JSON types

    def store_config(self) -> dict[str, Any]:
        """Alias of :meth:`resolved` (the settings every run of a store must share)."""
        return self.resolved()


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ProtocolError(f"cannot write {value!r} to TOML")


def _check_key(key: Any, valid: Sequence[str], where: str = "") -> None:
    if key in valid:
        return
    hint = difflib.get_close_matches(str(key), list(valid) + list(systems_mod.NAMES), n=1)
    extra = f" (did you mean {hint[0]!r}?)" if hint else ""
    raise ProtocolError(f"unknown setting '{where}{key}'{extra}; valid settings: "
                        f"{', '.join(valid)}")


# -- presets ----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Preset:
    """A named base layer of settings and what it is for."""

    name: str
    description: str
    layer: Mapping[str, Any]


#: The named presets.
PRESETS: dict[str, Preset] = {
    "legacy-2026": Preset(
        "legacy-2026",
        "the choices of the first reproduction (gains U[0,1], k = ||theta0_{1:n-1}||^2, unit "
        "step 0.1, gamma 0.9, states clipped at 1e6); kept to reproduce its numbers",
        {}),
}

PRESETS["paper"] = Preset(
    "paper",
    "a protocol in which learning happens: LQR start gains (R = 1e3 I) that stabilise every "
    "task, k from the LQR gain of R = 1e-3 I (inside K), episodes that end at ||x|| > "
    "state_limit with the limit as cost, raw natural gradient with a per-task rate (first "
    "step KL 0.1), gamma 0.99, and the unconstrained eNAC learner as a reference",
    {"methods": ["mann", "two_step", "pnac", "enac"], "gains": "lqr", "gains_r": 1e3,
     "k_rule": "lqr", "k_r": 1e-3, "k_scale": 1.0, "episode": "terminate", "step": "raw",
     "rate": "kl_first", "step_size": 0.1, "gamma": 0.99,
     # state_limit = 10 x the largest start norm sqrt(n) * start_high (rounded)
     "spring_mass": {"state_limit": 28.3}, "double_spring_mass": {"state_limit": 100.0},
     "cartpole": {"state_limit": 10.5}, "bicycle": {"state_limit": 14.1},
     "arm": {"state_limit": 20.0},
     # the LQR start terminates about half the steps from U[0, 1]^6: start 10x closer;
     # its gains are 10^2-10^4 N/rad (light poles on a heavy cart), so the exploration must
     # be of the order of the actions (sigma ~ U[10, 100] N) for a KL-bounded step to move them
     "double_pendulum": {"state_limit": 24.5, "start_scale": 0.1, "sigma_scale": 100.0}})

#: The preset used when none is named.
DEFAULT_PRESET = "paper"


def _preset_layer(name: str) -> dict[str, Any]:
    preset = PRESETS.get(name) if isinstance(name, str) else None
    if preset is None:
        raise ProtocolError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    return json.loads(json.dumps(preset.layer))


def _apply(acc: dict[str, Any], layer: Mapping[str, Any], source: str) -> None:
    if not isinstance(layer, Mapping):
        raise ProtocolError(f"{source}: a configuration layer must be a table, got {layer!r}")
    layer = _nest(layer)
    flat = {k: v for k, v in layer.items() if not isinstance(v, Mapping)}
    tables = {k: v for k, v in layer.items() if isinstance(v, Mapping)}
    for key, value in flat.items():
        if key == "preset":
            raise ProtocolError(f"{source}: `preset` may only name the base layer")
        _check_key(key, tuple(_SPECS))
        acc[key] = value
        for table in acc["per_system"].values():
            table.pop(key, None)
    for system, table in tables.items():
        if system not in systems_mod.NAMES:
            hint = difflib.get_close_matches(str(system), systems_mod.NAMES, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise ProtocolError(f"{source}: unknown system table [{system}]{extra}; valid: "
                                f"{', '.join(systems_mod.NAMES)}")
        for key, value in table.items():
            _check_key(key, SYSTEM_FIELDS, f"{system}.")
            acc["per_system"].setdefault(system, {})[key] = value


def _nest(layer: Mapping[str, Any]) -> dict[str, Any]:
    """Turn dotted keys (``cartpole.gamma``) into ``{system: {field: value}}`` tables."""
    out: dict[str, Any] = {}
    for key, value in layer.items():
        if isinstance(key, str) and "." in key:
            system, field = key.split(".", 1)
            out.setdefault(system, {})
            if not isinstance(out[system], dict):
                raise ProtocolError(f"`{system}` is both a setting and a system table")
            out[system][field] = value
        elif isinstance(value, Mapping):
            out.setdefault(key, {}).update(value)
        else:
            out[key] = value
    return out


def _from_layers(layers: Sequence[Mapping[str, Any]], source: str) -> Protocol:
    acc: dict[str, Any] = {"per_system": {}}
    for i, layer in enumerate(layers):
        _apply(acc, layer, f"{source} layer {i}")
    return Protocol(**acc)


def resolve(preset: str | None = None, files: Sequence[str | Path] = (),
            overrides: Mapping[str, Any] | None = None,
            layers: Sequence[Mapping[str, Any]] = ()) -> Protocol:
    """Build a :class:`Protocol` from layers: preset, TOML files, ``layers``, ``overrides``.

    Each is a layer in the sense of the module docstring, applied in that order.

    Parameters
    ----------
    preset : str or None
        Name in :data:`PRESETS`.  ``None``: the first file's ``preset = ...`` if it has one,
        else :data:`DEFAULT_PRESET`.  Naming a preset here and a different one in the file is
        an error.
    files : sequence of path
        TOML files (:meth:`Protocol.to_toml` format).
    overrides : mapping, optional
        Flat keys (``gamma``) and dotted per-system keys (``cartpole.gamma``), e.g. from
        ``--set`` (:func:`parse_assignment`).
    layers : sequence of mapping
        Further layers in the nested form.

    Returns
    -------
    Protocol

    Raises
    ------
    ProtocolError
        Unknown preset, system or setting (with the closest valid name), a value of the wrong
        type, an unreadable file.

    """
    stack: list[tuple[Mapping[str, Any], str]] = []
    for i, f in enumerate(files):
        path = Path(f)
        try:
            layer = tomllib.loads(path.read_text())
        except (OSError, UnicodeDecodeError) as exc:
            raise ProtocolError(f"cannot read --config {path}: {exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ProtocolError(f"--config {path}: invalid TOML: {exc}") from None
        if "preset" in layer:
            named = layer.pop("preset")
            if i:
                raise ProtocolError(f"--config {path}: only the first file may name a preset")
            if preset is not None and named != preset:
                raise ProtocolError(f"--config {path} names preset {named!r} but preset "
                                    f"{preset!r} was asked for; drop one of them")
            preset = named
        stack.append((layer, str(path)))
    stack.extend((layer, "layer") for layer in layers)
    if overrides:
        stack.append((dict(overrides), "override"))
    acc: dict[str, Any] = {"per_system": {}}
    preset = DEFAULT_PRESET if preset is None else preset
    _apply(acc, _preset_layer(preset), f"preset {preset}")
    for layer, source in stack:
        _apply(acc, layer, source)
    try:
        return Protocol(**acc)
    except ProtocolError:
        raise
    except TypeError as exc:  # pragma: no cover - guarded by _check_key
        raise ProtocolError(str(exc)) from None


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE`` (``--set``): the value is read as a TOML value, else as a string.

    ``gamma=0.99``, ``cartpole.step_size=0.05``, ``safeguard=false``,
    ``systems=spring_mass,arm``.
    """
    if "=" not in text:
        raise ProtocolError(f"--set expects KEY=VALUE, got {text!r}")
    key, raw = (s.strip() for s in text.split("=", 1))
    field = key.split(".", 1)[-1]
    if not key or field not in _SPECS:
        _check_key(field, tuple(_SPECS))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


@dataclasses.dataclass(frozen=True, order=True)
class RunKey:
    """One run: (system, method, task)."""

    system: str
    method: str
    task: int

    def folder(self, out: Path) -> Path:
        """Return the run's folder in the store under ``out``."""
        return Path(out) / "runs" / self.system / self.method / f"task{self.task:02d}"

    def seed_sequence(self, seed: int) -> np.random.SeedSequence:
        """Return the seed of the run's own noise stream.

        ``SeedSequence(seed, spawn_key=(1, system, method, task))`` with the indices in
        :data:`~proxreg_rl.systems.NAMES` and :data:`~proxreg_rl.learners.METHODS`.
        """
        return np.random.SeedSequence(seed, spawn_key=(
            1, systems_mod.NAMES.index(self.system), list(METHODS).index(self.method), self.task))

    def sort_key(self) -> tuple[int, int, int]:
        """Canonical order: system, method, task."""
        return (systems_mod.NAMES.index(self.system), list(METHODS).index(self.method), self.task)


def field_help(name: str) -> str:
    """One-line description of a setting (for ``--help``)."""
    spec = _SPECS[name]
    return f"{spec.help} ({spec.expected})"
