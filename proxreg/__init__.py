"""proxreg: exact, certified Euclidean projection onto non-convex sets.

Write a set as an algebra of convex pieces (unions, intersections, complements such as "outside
this ball") and get the true projection of any point, with a lower bound that proves it.
"""

from . import nvi
from .backends import available_backends
from .errors import (
    BackendError,
    DimensionError,
    FormatError,
    InvalidPointError,
    InvalidSetError,
    NotRepresentableError,
    OptionError,
    ProxregError,
    SolverError,
)
from .io import from_dict, from_json
from .project import BatchResult, project, project_batch
from .result import ProjectionResult, Status
from .sets import (
    Ball,
    Box,
    Complement,
    ConvexSet,
    CvxpySet,
    Difference,
    Ellipsoid,
    Halfspace,
    Intersection,
    Polytope,
    Quadratic,
    Set,
    Union,
)

__version__ = "0.1.0.dev0"

__all__ = [
    "Set", "ConvexSet", "Ball", "Box", "Halfspace", "Polytope", "Ellipsoid", "Quadratic",
    "CvxpySet", "Union", "Intersection", "Complement", "Difference",
    "project", "project_batch", "ProjectionResult", "BatchResult", "Status",
    "from_dict", "from_json", "available_backends", "nvi",
    "ProxregError", "InvalidSetError", "DimensionError", "InvalidPointError", "OptionError",
    "BackendError", "NotRepresentableError", "FormatError", "SolverError",
]
