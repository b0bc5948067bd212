"""The ``proxreg`` command line: project points onto a set read from a JSON file.

``proxreg project --set K.json --point 1,2`` projects one point and prints the certificate;
``--points X.csv`` projects every row; ``proxreg info --set K.json`` prints the normal form.
Bad input ends with one line ``proxreg: error: ...`` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

from ._cli_util import nonneg_float, positive_float, positive_int
from ._files import atomic_write
from .backends import DEFAULT_BACKEND, available_backends
from .errors import ProxregError
from .io import from_json
from .project import DEFAULTS, project, project_batch
from .sets.base import Set

__all__ = ["main", "build_parser"]

PROG = "proxreg"

_EPILOG = """\
examples:
  proxreg project --set examples/sets/seed_example1.json --point 0.1,1.9
  proxreg project --set K.json --point -1,0.5
  proxreg project --set K.json --points X.csv --format csv --output Y.csv
  proxreg project --set K.json --points X.csv --format json --rel-gap 1e-9 --backend clarabel
  proxreg info --set examples/sets/box_minus_two_balls.json

The set file follows the interchange format of proxreg.from_json (see proxreg.io): leaves ball,
box, halfspace, ellipsoid, polytope, quadratic; nodes union, intersection, complement.
A points file has one point per row, comma-separated, with an optional header row; blank lines
and lines starting with '#' are skipped. Exit status: 0 on success (check the status column:
only "optimal" is certified), 2 on bad input.
"""


class CLIError(Exception):
    """Bad command-line input: reported as one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line ``proxreg: error: ...`` (status 2)."""

    def error(self, message: str):  # noqa: D102 - argparse hook
        raise CLIError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``proxreg`` command."""
    parser = _Parser(
        prog=PROG,
        description="Exact, certified Euclidean projection onto non-convex sets.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="{project,info}")

    pp = sub.add_parser(
        "project", help="project points onto a set", epilog=_EPILOG,
        description="Project one point (--point) or every row of a CSV file (--points) onto the "
                    "set in a JSON file, and print each result with its certificate.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pp.add_argument("--set", required=True, metavar="K.json",
                    help="the set, as a JSON file in the interchange format ('-' reads stdin)")
    src = pp.add_mutually_exclusive_group(required=True)
    src.add_argument("--point", metavar="X1,X2,...",
                     help="one point, comma-separated, e.g. --point -1,2.5")
    src.add_argument("--points", metavar="FILE.csv",
                     help="a CSV file with one point per row (optional header row)")
    pp.add_argument("--format", choices=("table", "csv", "json"), default="table",
                    help="output format (default: table)")
    pp.add_argument("--output", metavar="FILE",
                    help="write the output to FILE (atomically) instead of stdout")
    pp.add_argument("--backend", metavar="NAME",
                    help=f"QP backend (installed: {', '.join(available_backends())}; "
                         f"default: {DEFAULT_BACKEND})")
    pp.add_argument("--rel-gap", type=nonneg_float, default=DEFAULTS["rel_gap"], metavar="R",
                    help="relative optimality gap (default: %(default)g)")
    pp.add_argument("--abs-gap", type=nonneg_float, default=DEFAULTS["abs_gap"], metavar="A",
                    help="absolute optimality gap (default: %(default)g)")
    pp.add_argument("--max-nodes", type=positive_int, default=DEFAULTS["max_nodes"], metavar="N",
                    help="branch-and-bound node limit (default: %(default)d)")
    pp.add_argument("--time-limit", type=positive_float, default=None, metavar="SECONDS",
                    help="time limit per point in seconds (default: none)")

    pi = sub.add_parser(
        "info", help="print the normal form of a set", epilog=_EPILOG,
        description="Print the set's dimension and its normal form: the pieces (convex core "
                    "plus reverse-convex constraints) with their labels and kinds.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pi.add_argument("--set", required=True, metavar="K.json",
                    help="the set, as a JSON file in the interchange format ('-' reads stdin)")
    pi.add_argument("--output", metavar="FILE", help="write to FILE instead of stdout")
    return parser


# -- input -----------------------------------------------------------------------------------
def _read_set(path: str) -> Set:
    if path == "-":
        text = sys.stdin.read()
        if not text.lstrip().startswith("{"):
            raise CLIError("--set -: stdin does not hold a JSON object")
        return from_json(text)
    p = Path(path)
    if not p.is_file():
        raise CLIError(f"--set: no such file: {path!r}")
    try:
        return from_json(p)
    except ProxregError as exc:
        raise CLIError(f"--set {path}: {exc}") from exc


def _parse_numbers(cells: list[str], where: str) -> list[float]:
    out = []
    for j, cell in enumerate(cells):
        text = cell.strip()
        try:
            v = float(text)
        except ValueError:
            raise CLIError(f"{where}: entry {j + 1} is not a number: {text!r}") from None
        if not math.isfinite(v):
            raise CLIError(f"{where}: entry {j + 1} must be finite, got {text!r}")
        out.append(v)
    return out


def _read_point(text: str, dim: int) -> np.ndarray:
    cells = text.replace(";", ",").split(",")
    if len(cells) == 1 and len(text.split()) > 1:
        cells = text.split()
    x = _parse_numbers(cells, "--point")
    if len(x) != dim:
        raise CLIError(f"--point has {len(x)} entries but the set has dimension {dim}")
    return np.array(x)


def _read_points(path: str, dim: int) -> np.ndarray:
    p = Path(path)
    if not p.is_file():
        raise CLIError(f"--points: no such file: {path!r}")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CLIError(f"--points: cannot read {path!r}: {exc}") from exc
    rows = []
    first = True
    for lineno, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        where = f"{path} line {lineno}"
        if first:
            first = False
            try:
                [float(c) for c in row]
            except ValueError:
                continue  # a header row
        x = _parse_numbers(row, where)
        if len(x) != dim:
            raise CLIError(f"{where}: expected {dim} numbers (the set's dimension), got {len(x)}")
        rows.append(x)
    if not rows:
        raise CLIError(f"--points: {path!r} holds no points")
    return np.array(rows, dtype=float).reshape(len(rows), dim)


# -- output ----------------------------------------------------------------------------------
def _num(v: float) -> str:
    return f"{v:.10g}"


def _vec(x) -> str:
    return "[" + ", ".join(_num(float(v)) for v in np.asarray(x)) + "]"


def _jnum(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _records(K: Set, P: np.ndarray, single: bool, opts: dict) -> tuple[list[dict], float]:
    labels = [pc.label for pc in K.pieces]
    if single:
        r = project(K, P[0], **opts)
        rows = [(P[0], r.x, r.status, r.distance, r.lower_bound, r.gap, r.piece, r.nodes,
                 r.qp_solves, r.backend, r.message)]
        total = r.solve_time
    else:
        b = project_batch(K, P, **opts)
        rows = [(P[i], b.x[i], b.status[i], b.distance[i], b.lower_bound[i], b.gap[i],
                 b.piece[i], b.nodes[i], b.qp_solves[i], b.backend, "") for i in range(len(b))]
        total = b.solve_time
    out = []
    for point, x, status, dist, lb, gap, piece, nodes, qps, backend, msg in rows:
        piece = int(piece)
        out.append({
            "point": [float(v) for v in point],
            "status": status.value,
            "success": bool(status.success),
            "distance": float(dist),
            "lower_bound": float(lb),
            "gap": float(gap),
            "x": [float(v) for v in x],
            "piece": piece,
            "piece_label": labels[piece] if 0 <= piece < len(labels) else "",
            "nodes": int(nodes),
            "qp_solves": int(qps),
            "backend": backend,
            "message": msg,
        })
    return out, total


def _format_table(recs: list[dict], total: float, single: bool) -> str:
    if single:
        r = recs[0]
        lines = [
            f"status       {r['status']}" + ("" if r["success"] else "  (not certified)"),
            f"distance     {_num(r['distance'])}",
            f"lower bound  {_num(r['lower_bound'])}",
            f"gap          {_num(r['gap'])}",
            f"point        {_vec(r['point'])}",
            f"projection   {_vec(r['x'])}",
            f"piece        {r['piece']}: {r['piece_label']}",
            f"nodes        {r['nodes']} ({r['qp_solves']} QP solves)",
            f"backend      {r['backend']}",
            f"time         {total * 1e3:.3f} ms",
        ]
        if r["message"]:
            lines.append(f"message      {r['message']}")
        return "\n".join(lines) + "\n"
    head = ["#", "status", "distance", "lower_bound", "gap", "piece", "nodes", "projection"]
    body = [[str(i), r["status"], _num(r["distance"]), _num(r["lower_bound"]), _num(r["gap"]),
             str(r["piece"]), str(r["nodes"]), _vec(r["x"])] for i, r in enumerate(recs)]
    widths = [max(len(c[j]) for c in [head, *body]) for j in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [head, *body]]
    ok = sum(r["success"] for r in recs)
    backend = recs[0]["backend"] if recs else ""
    lines.append(f"{len(recs)} points, {ok} certified optimal, backend {backend}, "
                 f"{total * 1e3:.3f} ms")
    return "\n".join(lines) + "\n"


def _format_csv(recs: list[dict], dim: int) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["status", "distance", "lower_bound", "gap", "piece", "piece_label", "nodes",
                "qp_solves", "backend"] + [f"point_{j}" for j in range(dim)]
               + [f"x_{j}" for j in range(dim)])
    for r in recs:
        w.writerow([r["status"], repr(r["distance"]), repr(r["lower_bound"]), repr(r["gap"]),
                    r["piece"], r["piece_label"], r["nodes"], r["qp_solves"], r["backend"]]
                   + [repr(v) for v in r["point"]] + [repr(v) for v in r["x"]])
    return buf.getvalue()


def _format_json(recs: list[dict], total: float, single: bool) -> str:
    clean = [{k: ([_jnum(x) for x in v] if k in ("point", "x") else
                  _jnum(v) if k in ("distance", "lower_bound", "gap") else v)
              for k, v in r.items()} for r in recs]
    if single:
        doc = {**clean[0], "solve_time": total}
    else:
        doc = {"results": clean, "solve_time": total}
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def _write(text: str, output: str | None) -> None:
    if output is None:
        sys.stdout.write(text)
        return
    target = Path(output)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise CLIError(f"--output: directory does not exist: {str(directory)!r}")
    atomic_write(target, text)


def _info_text(K: Set) -> str:
    pieces = K.pieces
    lines = [f"dimension    {K.dim}",
             f"convex       {'yes' if K.is_convex() else 'no (by construction rules)'}",
             f"pieces       {len(pieces)}"]
    for k, pc in enumerate(pieces):
        leaves = ", ".join(type(leaf).__name__ for leaf in pc.leaves) or "none (R^n)"
        rev = ", ".join(f"outside {type(rc.source).__name__}" for rc in pc.reverse) or "none"
        lines.append(f"  [{k}] kind={pc.kind}  label: {pc.label}")
        lines.append(f"      core: {leaves};  reverse-convex: {rev}")
    return "\n".join(lines) + "\n"


# -- commands --------------------------------------------------------------------------------
def _cmd_project(args) -> int:
    K = _read_set(args.set)
    single = args.point is not None
    P = (_read_point(args.point, K.dim).reshape(1, -1) if single
         else _read_points(args.points, K.dim))
    opts = {"rel_gap": args.rel_gap, "abs_gap": args.abs_gap, "max_nodes": args.max_nodes,
            "time_limit": args.time_limit}
    if args.backend is not None:
        opts["backend"] = args.backend
    recs, total = _records(K, P, single, opts)
    if args.format == "table":
        text = _format_table(recs, total, single)
    elif args.format == "csv":
        text = _format_csv(recs, K.dim)
    else:
        text = _format_json(recs, total, single)
    _write(text, args.output)
    return 0


def _cmd_info(args) -> int:
    K = _read_set(args.set)
    _write(_info_text(K), args.output)
    return 0


_NEGATIVE_POINT = re.compile(r"-[0-9.][0-9.,;eE+\- ]*")


def _join_negative_points(argv: list[str]) -> list[str]:
    """Turn ``--point -1,2`` into ``--point=-1,2`` (argparse would take ``-1,2`` for an option)."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] == "--point" and i + 1 < len(argv) and _NEGATIVE_POINT.fullmatch(argv[i + 1]):
            out.append(f"--point={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the ``proxreg`` command line and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (without the program name); ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success, 2 on bad input (after one line ``proxreg: error: ...`` on stderr).

    """
    parser = build_parser()
    try:
        try:
            argv = sys.argv[1:] if argv is None else list(argv)
            args = parser.parse_args(_join_negative_points(argv))
        except SystemExit as exc:  # --help and --version
            return int(exc.code or 0)
        if args.command is None:
            parser.print_help(sys.stderr)
            return 2
        if args.command == "project":
            return _cmd_project(args)
        return _cmd_info(args)
    except (CLIError, ProxregError, OSError) as exc:
        msg = " ".join(str(exc).split())
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
