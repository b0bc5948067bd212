"""Sets to and from plain data: the interchange format (dicts, lists, numbers; JSON on disk).

Leaves::

    {"type": "ball", "center": [...], "radius": r}
    {"type": "box", "lo": [...], "hi": [...]}                  entries may be infinite
    {"type": "halfspace", "a": [...], "b": b}                  a·y <= b
    {"type": "ellipsoid", "center": [...], "shape": P}         (y - c)ᵀP(y - c) <= 1
    {"type": "polytope", "A": [[...], ...], "b": [...]}        A y <= b
    {"type": "quadratic", "Q": [[...], ...], "q": [...], "c": c}   yᵀQy + qᵀy + c <= 0

Nodes::

    {"type": "union", "sets": [...]}
    {"type": "intersection", "sets": [...]}
    {"type": "complement", "set": leaf}                        closure of the leaf's complement
    {"type": "difference", "sets": [a, b, ...]}                a minus b minus ... (read only)

Every key shown is required and no other key is allowed; a misspelt key is named, with the key
it probably meant (``unknown key 'centre' for a ball (did you mean 'center'?)``).
``from_dict(K.to_dict()) == K`` for every set ``K`` built from these leaves and nodes, and
``from_dict(d).to_dict() == d`` for every valid dict ``d`` without ``"difference"`` nodes written
with numeric values (integers come back as floats, which compare equal).

Differences
    :func:`~proxreg.Difference` is not a node of the set algebra but a shorthand:
    ``Difference(a, b)`` *is* ``Intersection(a, ~b)``, with ``~`` applying De Morgan's laws down
    to the leaves. A ``"difference"`` node is read the same way (``a ∩ ~b ∩ ~c ...``), so it may
    subtract any set, a union or an intersection included, and ``to_dict`` writes it back as
    that intersection (with complements of leaves only, which the format accepts). Reading a
    difference and writing it again therefore gives an ``"intersection"`` dict that reads back
    to an equal set.

Infinite box bounds
    ``Box.to_dict`` writes Python floats ``±inf``. :func:`json.dumps` writes them as the tokens
    ``Infinity`` / ``-Infinity`` (an extension to strict JSON that Python's :mod:`json` reads back),
    so ``from_json(K.to_json()) == K``. For consumers that need strict JSON, :func:`to_json` with
    ``strict=True`` writes the strings ``"inf"`` / ``"-inf"`` instead; :func:`from_dict` accepts
    both spellings (only in ``lo`` / ``hi`` of a box; every other number must be finite). JSON
    ``null`` is not accepted as a bound.

Complements
    ``"complement"`` takes a leaf, as the format says. A complement of a union, intersection or
    complement is rejected with a :class:`~proxreg.FormatError` (write it with De Morgan's laws,
    or build it in Python with ``~S``) so that every valid dict round-trips exactly.

Errors
    Malformed input raises :class:`~proxreg.FormatError` whose message starts with the path of the
    bad node, e.g. ``"sets[1].radius: expected a number >= 0, got 'abc'"`` (and, from
    :func:`from_json` on a file, with the file's name before it). Errors raised by the set
    constructors (:class:`~proxreg.InvalidSetError`, :class:`~proxreg.DimensionError`) are
    re-raised as :class:`~proxreg.FormatError` with the node's path prefixed. Documents nested
    deeper than :data:`MAX_DEPTH` nodes, and integers too large for a float (``10**400``), are
    refused with a :class:`~proxreg.FormatError` too, never a ``RecursionError`` or an
    ``OverflowError``.
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
import os
from pathlib import Path

import numpy as np

from .errors import FormatError, ProxregError
from .sets import (
    Ball,
    Box,
    Complement,
    ConvexSet,
    Difference,
    Ellipsoid,
    Halfspace,
    Intersection,
    Polytope,
    Quadratic,
    Set,
    Union,
)

__all__ = ["from_dict", "from_json", "to_json", "LEAF_TYPES", "NODE_TYPES", "MAX_DEPTH"]

MAX_DEPTH = 100
"""The deepest nesting of nodes :func:`from_dict` reads (the root is depth 1)."""

LEAF_TYPES: dict[str, tuple[str, ...]] = {
    "ball": ("center", "radius"),
    "box": ("lo", "hi"),
    "halfspace": ("a", "b"),
    "ellipsoid": ("center", "shape"),
    "polytope": ("A", "b"),
    "quadratic": ("Q", "q", "c"),
}
"""The leaf types of the format and their keys (besides ``"type"``)."""

NODE_TYPES: dict[str, tuple[str, ...]] = {
    "union": ("sets",),
    "intersection": ("sets",),
    "complement": ("set",),
    "difference": ("sets",),
}
"""The node types of the format and their keys (besides ``"type"``)."""

_ALL_TYPES = (*LEAF_TYPES, *NODE_TYPES)


# -- small helpers ---------------------------------------------------------------------------
def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _where(path: str) -> str:
    return path if path else "(root)"


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _jtype(value) -> str:
    """Describe the JSON type of a Python value, for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return f"the string {_show(value)}"
    if isinstance(value, numbers.Real):
        return f"the number {value!r}"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list | tuple):
        return "an array"
    return f"a {type(value).__name__}"


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _as_float(value, path: str) -> float:
    """``float(value)`` for a number; a FormatError for an integer too large for a float."""
    try:
        return float(value)
    except OverflowError:
        digits = int(int(value).bit_length() * math.log10(2)) + 1
        raise FormatError(f"{path}: expected a finite number, got an integer too large for a "
                          f"float (about {digits} digits)") from None


def _number(value, path: str, *, minimum: float | None = None) -> float:
    if not _is_number(value) or not math.isfinite(_as_float(value, path)):
        what = "a finite number" if minimum is None else f"a number >= {minimum:g}"
        raise FormatError(f"{path}: expected {what}, got {_show(value)}")
    v = float(value)
    if minimum is not None and v < minimum:
        raise FormatError(f"{path}: expected a number >= {minimum:g}, got {_show(value)}")
    return v


def _seq(value, path: str, what: str) -> list:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple):
        raise FormatError(f"{path}: expected {what}, got {_jtype(value)}")
    return list(value)


_INF_STRINGS = {"inf": math.inf, "+inf": math.inf, "-inf": -math.inf}


def _vector(value, path: str, *, allow_inf: bool = False) -> list[float]:
    items = _seq(value, path, "an array of numbers")
    if not items:
        raise FormatError(f"{path}: expected a non-empty array of numbers, got []")
    out = []
    for i, v in enumerate(items):
        if allow_inf and isinstance(v, str) and v.strip().lower() in _INF_STRINGS:
            out.append(_INF_STRINGS[v.strip().lower()])
            continue
        if _is_number(v):
            f = _as_float(v, f"{path}[{i}]")
            if math.isfinite(f) or (allow_inf and not math.isnan(f)):
                out.append(f)
                continue
        what = 'a number or "inf"/"-inf"' if allow_inf else "a finite number"
        raise FormatError(f"{path}[{i}]: expected {what}, got {_show(v)}")
    return out


def _matrix(value, path: str) -> list[list[float]]:
    rows = _seq(value, path, "an array of rows (arrays of numbers)")
    if not rows:
        raise FormatError(f"{path}: expected a non-empty array of rows, got []")
    out = [_vector(r, f"{path}[{i}]") for i, r in enumerate(rows)]
    width = len(out[0])
    for i, r in enumerate(out):
        if len(r) != width:
            raise FormatError(
                f"{path}[{i}]: expected a row of length {width} (like row 0), got length {len(r)}"
            )
    return out


def _length(path: str, got: int, want: int, ref: str) -> None:
    if got != want:
        raise FormatError(f"{path}: expected length {want} (to match {ref}), got {got}")


# -- leaves ----------------------------------------------------------------------------------
def _ball(d, path):
    center = _vector(d["center"], _join(path, "center"))
    radius = _number(d["radius"], _join(path, "radius"), minimum=0.0)
    return Ball(center, radius)


def _box(d, path):
    lo = _vector(d["lo"], _join(path, "lo"), allow_inf=True)
    hi = _vector(d["hi"], _join(path, "hi"), allow_inf=True)
    _length(_join(path, "hi"), len(hi), len(lo), "lo")
    return Box(lo, hi)


def _halfspace(d, path):
    return Halfspace(_vector(d["a"], _join(path, "a")), _number(d["b"], _join(path, "b")))


def _ellipsoid(d, path):
    center = _vector(d["center"], _join(path, "center"))
    shape = _matrix(d["shape"], _join(path, "shape"))
    n = len(center)
    if len(shape) != n or len(shape[0]) != n:
        raise FormatError(
            f"{_join(path, 'shape')}: expected a {n}x{n} matrix (to match center), "
            f"got {len(shape)}x{len(shape[0])}"
        )
    return Ellipsoid(center, shape)


def _polytope(d, path):
    A = _matrix(d["A"], _join(path, "A"))
    b = _vector(d["b"], _join(path, "b"))
    _length(_join(path, "b"), len(b), len(A), "the rows of A")
    return Polytope(A, b)


def _quadratic(d, path):
    Q = _matrix(d["Q"], _join(path, "Q"))
    n = len(Q)
    if len(Q[0]) != n:
        raise FormatError(f"{_join(path, 'Q')}: expected a square matrix, got {n}x{len(Q[0])}")
    q = _vector(d["q"], _join(path, "q"))
    _length(_join(path, "q"), len(q), n, "Q")
    return Quadratic(Q, q, _number(d["c"], _join(path, "c")))


_LEAF_BUILDERS = {
    "ball": _ball,
    "box": _box,
    "halfspace": _halfspace,
    "ellipsoid": _ellipsoid,
    "polytope": _polytope,
    "quadratic": _quadratic,
}


# -- the tree --------------------------------------------------------------------------------
def _suggest(key, keys) -> str:
    if not isinstance(key, str):
        return ""
    close = difflib.get_close_matches(key, keys, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _node(d, path: str, depth: int = 1) -> Set:
    where = _where(path)
    if depth > MAX_DEPTH:
        short = where if len(where) <= 80 else f"{where[:36]}...{where[-36:]}"
        raise FormatError(f"{short}: nested deeper than {MAX_DEPTH} nodes "
                          "(proxreg.io.MAX_DEPTH)")
    if not isinstance(d, dict):
        raise FormatError(f"{where}: expected an object with a \"type\" key, got {_jtype(d)}")
    if "type" not in d:
        near = next((k for k in d if _suggest(k, ["type"])), None)
        hint = f"; unknown key {near!r} (did you mean 'type'?)" if near is not None else ""
        raise FormatError(f"{where}: missing key \"type\" (one of {', '.join(_ALL_TYPES)})"
                          + hint)
    kind = d["type"]
    if not isinstance(kind, str) or kind not in _ALL_TYPES:
        raise FormatError(
            f"{_join(path, 'type')}: expected one of {', '.join(_ALL_TYPES)}, got {_show(kind)}"
            + _suggest(kind, _ALL_TYPES)
        )
    keys = LEAF_TYPES.get(kind) or NODE_TYPES[kind]
    expected = f"(expected keys: type, {', '.join(keys)})"
    extra = [k for k in d if k != "type" and k not in keys]
    missing = [k for k in keys if k not in d]
    if extra:
        unknown = "; ".join(f"{k!r}{_suggest(k, missing or keys)}" for k in extra)
        also = (f"; missing key(s) {', '.join(map(repr, missing))}" if missing else "")
        raise FormatError(f"{where}: unknown key(s) {unknown} for a {kind}{also} {expected}")
    if missing:
        raise FormatError(
            f"{where}: missing key(s) {', '.join(map(repr, missing))} for a {kind} {expected}"
        )
    if kind in LEAF_TYPES:
        try:
            return _LEAF_BUILDERS[kind](d, path)
        except FormatError:
            raise
        except ProxregError as exc:
            raise FormatError(f"{where}: {exc}") from exc
    if kind == "complement":
        inner_path = _join(path, "set")
        inner = d["set"]
        if (isinstance(inner, dict) and isinstance(inner.get("type"), str)
                and inner["type"] in NODE_TYPES):
            raise FormatError(
                f"{inner_path}: expected a leaf ({', '.join(LEAF_TYPES)}), got a "
                f"{inner['type']}; write the complement of a node with De Morgan's laws "
                "(or build it in Python with ~S)"
            )
        leaf = _node(inner, inner_path, depth + 1)
        assert isinstance(leaf, ConvexSet)
        try:
            return Complement(leaf)
        except ProxregError as exc:
            raise FormatError(f"{where}: {exc}") from exc
    sets_path = _join(path, "sets")
    items = _seq(d["sets"], sets_path, "an array of sets")
    if not items:
        raise FormatError(f"{sets_path}: expected a non-empty array of sets, got []")
    if kind == "difference" and len(items) < 2:
        raise FormatError(f"{sets_path}: expected at least two sets (a set, then the sets to "
                          f"remove from it), got {len(items)}")
    children = [_node(c, f"{sets_path}[{i}]", depth + 1) for i, c in enumerate(items)]
    for i, c in enumerate(children[1:], start=1):
        if c.dim != children[0].dim:
            raise FormatError(
                f"{sets_path}[{i}]: expected dimension {children[0].dim} (like "
                f"{sets_path}[0]), got dimension {c.dim}"
            )
    try:
        if kind == "difference":
            out = children[0]
            for c in children[1:]:
                out = Difference(out, c)
            return out
        cls = Union if kind == "union" else Intersection
        return cls(*children)
    except ProxregError as exc:
        raise FormatError(f"{where}: {exc}") from exc


def from_dict(d: dict) -> Set:
    """Build a set from its interchange-format dict.

    Parameters
    ----------
    d : dict
        A leaf or node in the interchange format (see the module docstring). Arrays may be lists,
        tuples or numpy arrays; numbers ints or floats (not booleans).

    Returns
    -------
    Set
        The set; ``from_dict(d).to_dict() == d``.

    Raises
    ------
    FormatError
        When ``d`` does not follow the format; the message starts with the path of the bad node
        (``"sets[1].radius: expected a number >= 0, got 'abc'"``).

    Examples
    --------
    >>> import proxreg
    >>> K = proxreg.from_dict({"type": "complement",
    ...                        "set": {"type": "ball", "center": [0, 0], "radius": 1}})
    >>> K.contains([2.0, 0.0])
    True

    """
    return _node(d, "")


def from_json(text_or_path: str | os.PathLike | bytes) -> Set:
    """Build a set from a JSON document, given as text or as the path of a file.

    Parameters
    ----------
    text_or_path : str, bytes or path-like
        A JSON document (a string whose first non-blank character is ``{``), or the path of a
        file holding one. ``Infinity`` / ``-Infinity`` tokens (what :func:`json.dumps` writes for
        infinite box bounds) are accepted, as are the strings ``"inf"`` / ``"-inf"``.

    Returns
    -------
    Set
        The set the document describes.

    Raises
    ------
    FormatError
        On invalid JSON (with line and column), a path that is not a file, or a document that does
        not follow the format. Read from a file, every message starts with the file's name.

    """
    if isinstance(text_or_path, bytes | bytearray):
        try:
            text = bytes(text_or_path).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FormatError(f"<bytes>: the document is not UTF-8 text ({exc})") from exc
        source = "<bytes>"
    elif isinstance(text_or_path, os.PathLike) or (
        isinstance(text_or_path, str) and not text_or_path.lstrip().startswith(("{", "["))
    ):
        p = Path(text_or_path)
        if p.is_dir():
            raise FormatError(f"{str(p)!r} is a directory, not a JSON file")
        if not p.is_file():
            raise FormatError(f"{str(p)!r} is neither a JSON document nor an existing file")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise FormatError(f"{p}: cannot read the file: {exc}") from exc
        source = str(p)
    elif isinstance(text_or_path, str):
        text = text_or_path
        source = "<string>"
    else:
        raise FormatError(
            f"expected JSON text or a file path, got {type(text_or_path).__name__}"
        )
    prefix = f"{source}: "
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{prefix}invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc
    except RecursionError:
        raise FormatError(f"{prefix}the JSON document is nested too deeply "
                          f"(more than {MAX_DEPTH} nodes are refused)") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise FormatError(f"{prefix}invalid JSON: {exc}") from exc
    try:
        return from_dict(data)
    except FormatError as exc:
        if source.startswith("<"):
            raise
        raise FormatError(f"{prefix}{exc}") from exc


def _strict(value):
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, list):
        return [_strict(v) for v in value]
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    return value


def _document_depth(d: dict) -> int:
    """Return how deep :func:`from_dict` counts a written set (a leaf: 1, a complement: 2)."""
    deepest, stack = 0, [(d, 1)]
    while stack:
        node, level = stack.pop()
        deepest = max(deepest, level)
        if node.get("type") in ("union", "intersection", "difference"):
            stack.extend((c, level + 1) for c in node["sets"])
        elif node.get("type") == "complement":
            stack.append((node["set"], level + 1))
    return deepest


def to_json(K: Set, *, strict: bool = False, **kwargs) -> str:
    """Write a set as a JSON document in the interchange format.

    Parameters
    ----------
    K : Set
        The set to write (every leaf except :class:`~proxreg.CvxpySet` can be written).
    strict : bool
        ``False`` (default) writes infinite box bounds as ``Infinity`` / ``-Infinity``, as
        :func:`json.dumps` does; ``True`` writes the strings ``"inf"`` / ``"-inf"`` so the
        document is strict JSON. :func:`from_json` reads both back to an equal set.
    **kwargs
        Passed to :func:`json.dumps` (``indent=2``, ...).

    """
    if not isinstance(K, Set):
        raise FormatError(f"expected a proxreg set, got {type(K).__name__}")
    d = K.to_dict()  # chains of one node type are written as one node (associativity)
    nest = _document_depth(d)
    if nest > MAX_DEPTH:  # from_json would refuse the document (and json.dumps recurses)
        raise FormatError(f"the set is nested {nest} nodes deep; the interchange format holds "
                          f"at most {MAX_DEPTH} (proxreg.io.MAX_DEPTH)")
    if strict:
        return json.dumps(_strict(d), allow_nan=False, **kwargs)
    return json.dumps(d, **kwargs)
