"""proxreg: exact, certified Euclidean projection onto non-convex sets.

Write a set as an algebra of convex pieces (unions, intersections, complements such as "outside
this ball") and get the true projection of any point, with a lower bound that proves it.

``import proxreg`` is cheap: the public names below are imported from their modules the first
time they are used (PEP 562), so ``proxreg --version`` does not pay for numpy, scipy or the QP
solvers.
"""

from __future__ import annotations

import importlib
import sys
import types

__version__ = "0.1.0.dev0"

#: public name -> the submodule that defines it
_LAZY = {
    "Set": "sets", "ConvexSet": "sets", "Ball": "sets", "Box": "sets", "Halfspace": "sets",
    "Polytope": "sets", "Ellipsoid": "sets", "Quadratic": "sets", "CvxpySet": "sets",
    "Union": "sets", "Intersection": "sets", "Complement": "sets", "Difference": "sets",
    "project": "project", "project_batch": "project", "BatchResult": "project",
    "scale_of": "project",
    "ProjectionResult": "result", "Status": "result",
    "from_dict": "io", "from_json": "io",
    "project_file": "stream", "iter_project": "stream",
    "available_backends": "backends",
    "ProxregError": "errors", "InvalidSetError": "errors", "DimensionError": "errors",
    "InvalidPointError": "errors", "OptionError": "errors", "BackendError": "errors",
    "NotRepresentableError": "errors", "FormatError": "errors", "SolverError": "errors",
    "ToleranceWarning": "errors",
}

#: submodules reachable as attributes (``proxreg.nvi``) without an explicit import
_SUBMODULES = ("nvi", "sets", "io", "project", "result", "errors", "backends", "stream", "plot",
               "normal_form", "cli", "engine", "fast")

__all__ = [
    "Set", "ConvexSet", "Ball", "Box", "Halfspace", "Polytope", "Ellipsoid", "Quadratic",
    "CvxpySet", "Union", "Intersection", "Complement", "Difference",
    "project", "project_batch", "ProjectionResult", "BatchResult", "Status", "scale_of",
    "project_file", "iter_project",
    "from_dict", "from_json", "available_backends", "nvi",
    "ProxregError", "InvalidSetError", "DimensionError", "InvalidPointError", "OptionError",
    "BackendError", "NotRepresentableError", "FormatError", "SolverError", "ToleranceWarning",
]


class _Package(types.ModuleType):
    """The package's module type: ``proxreg.project`` stays the function.

    Importing the submodule ``proxreg.project`` would otherwise rebind the package attribute
    ``project`` to the module (the import system sets it); the module stays reachable as
    ``sys.modules["proxreg.project"]`` and through ``from proxreg.project import ...``.
    """

    def __setattr__(self, name, value):
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_SUBMODULES))
