"""Convex leaves and the set algebra."""

from .algebra import Complement, Difference, Intersection, Union, complement
from .ball import Ball
from .base import DEFAULT_TOL, ConvexSet, Set
from .box import Box
from .cvxpy_set import CvxpySet
from .ellipsoid import Ellipsoid
from .halfspace import Halfspace
from .polytope import Polytope
from .quadratic import Quadratic
from .reverse import ReverseConstraint

__all__ = [
    "Set", "ConvexSet", "Ball", "Box", "Halfspace", "Polytope", "Ellipsoid", "Quadratic",
    "CvxpySet", "Union", "Intersection", "Complement", "Difference", "complement",
    "ReverseConstraint", "DEFAULT_TOL",
]
