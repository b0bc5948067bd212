"""The ``proxreg`` command line: project points onto a set read from a JSON file.

``proxreg project --set K.json --point 1,2`` projects one point and prints the certificate;
``--points X.csv`` projects every row; ``proxreg info --set K.json`` prints the normal form.
Bad input ends with one line ``proxreg: error: ...`` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
from pathlib import Path

from ._cli_util import nonneg_float, positive_float, positive_int

__all__ = ["main", "build_parser"]

PROG = "proxreg"

# The defaults of proxreg.project (tests/test_cli.py checks they agree): written out here so
# that ``proxreg --help`` does not import numpy and the solvers.
DEFAULTS = {"rel_gap": 1e-7, "abs_gap": 1e-9, "max_nodes": 20_000}
_BACKENDS = ("daqp", "clarabel", "quadprog", "osqp")
DEFAULT_BACKEND = "daqp"

EXIT_OK, EXIT_EMPTY, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

_EPILOG = """\
examples:
  proxreg project --set examples/sets/seed_example1.json --point 0.1,1.9
  proxreg project --set K.json --point -1,0.5
  proxreg project --set K.json --points X.csv --format csv --output Y.csv
  proxreg project --set K.json --points X.npy --format csv --jobs 2 > Y.csv
  proxreg project --set K.json --points X.csv --format json --rel-gap 1e-9 --backend clarabel
  proxreg info --set examples/sets/box_minus_two_balls.json

The set file follows the interchange format of proxreg.from_json (see proxreg.io): leaves ball,
box, halfspace, ellipsoid, polytope, quadratic; nodes union, intersection, complement,
difference. A points file is a .npy array of shape (rows, n), or text with one point per line,
comma-separated, with an optional header row; blank lines and lines starting with '#' are
skipped. Results are written as they come, in input order; --output FILE goes through
FILE.part and needs an existing folder.

exit status: 0 done (check the status column: only "optimal" is certified), 1 the set is
empty, 2 bad input, 130 interrupted (Ctrl-C: the rows done are kept, and one line on stderr
says how many).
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
    installed = [b for b in _BACKENDS if importlib.util.find_spec(b) is not None]
    sub = parser.add_subparsers(dest="command", metavar="{project,info}")

    pp = sub.add_parser(
        "project", help="project points onto a set", epilog=_EPILOG,
        description="Project one point (--point) or every row of a CSV or .npy file (--points)\n"
                    "onto the set in a JSON file, and print each result with its certificate.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pp.add_argument("--set", required=True, metavar="K.json",
                    help="the set, as a JSON file in the interchange format ('-' reads stdin)")
    src = pp.add_mutually_exclusive_group(required=True)
    src.add_argument("--point", metavar="X1,X2,...",
                     help="one point, comma-separated, e.g. --point -1,2.5")
    src.add_argument("--points", metavar="FILE",
                     help="a .npy array (rows, n) or a CSV file with one point per row "
                          "(optional header row); '-' reads CSV from stdin")
    pp.add_argument("--format", choices=("table", "csv", "json"), default="table",
                    help="output format (default: table); with --points, json writes JSON "
                         "lines, one object per point")
    pp.add_argument("--output", metavar="FILE",
                    help="write the output to FILE instead of stdout (through FILE.part, "
                         "renamed at the end; the folder must exist)")
    pp.add_argument("--backend", metavar="NAME",
                    help=f"QP solver for the node problems (installed: {', '.join(installed)}; "
                         f"default: {DEFAULT_BACKEND})")
    pp.add_argument("--rel-gap", type=nonneg_float, default=DEFAULTS["rel_gap"], metavar="R",
                    help="relative optimality gap (default: %(default)g)")
    pp.add_argument("--abs-gap", type=nonneg_float, default=None, metavar="A",
                    help=f"absolute optimality gap (default: {DEFAULTS['abs_gap']:g} times the "
                         "set's scale, the power of two nearest its size)")
    pp.add_argument("--max-nodes", type=positive_int, default=DEFAULTS["max_nodes"], metavar="N",
                    help="branch-and-bound node limit (default: %(default)d)")
    pp.add_argument("--time-limit", type=positive_float, default=None, metavar="SECONDS",
                    help="time limit per point in seconds (default: proxreg.project's)")
    par = pp.add_argument_group("large point files (--points)")
    par.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                     help="worker processes for the chunks (joblib; default: 1); with "
                          "--scheduler local, the number of Dask workers")
    par.add_argument("--scheduler", metavar="ADDRESS",
                     help="spread the chunks over a Dask cluster: tcp://host:port, or 'local' "
                          "for a local cluster of --jobs workers (needs dask.distributed: "
                          "pip install -e '.[dask]')")
    par.add_argument("--chunk-size", type=positive_int, default=None, metavar="ROWS",
                     help="rows per chunk (default: 65536 for closed-form sets, 256 otherwise)")
    prog = par.add_mutually_exclusive_group()
    prog.add_argument("--progress", dest="progress", action="store_true", default=None,
                      help="show a progress bar on stderr (default: when stderr is a terminal)")
    prog.add_argument("--no-progress", dest="progress", action="store_false",
                      help="never show a progress bar")

    pi = sub.add_parser(
        "info", help="print the normal form of a set", epilog=_EPILOG,
        description="Print the set's dimension and its normal form: the pieces (convex core\n"
                    "plus reverse-convex constraints) with their labels and kinds.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pi.add_argument("--set", required=True, metavar="K.json",
                    help="the set, as a JSON file in the interchange format ('-' reads stdin)")
    pi.add_argument("--output", metavar="FILE", help="write to FILE instead of stdout")
    return parser


# -- input -----------------------------------------------------------------------------------
def _read_set(path: str):
    from .errors import FormatError
    from .io import from_json

    if path == "-":
        text = sys.stdin.read()
        if not text.lstrip().startswith("{"):
            raise CLIError("--set -: stdin does not hold a JSON object")
        try:
            return from_json(text)
        except FormatError as exc:
            raise CLIError(f"--set -: {exc}") from exc
    p = Path(path)
    if p.is_dir():
        raise CLIError(f"--set: {path!r} is a directory, not a JSON file")
    if not p.is_file():
        raise CLIError(f"--set: no such file: {path!r}")
    try:
        return from_json(p)
    except FormatError as exc:  # the message starts with the file name
        raise CLIError(f"--set {exc}") from exc


def _parse_numbers(cells: list[str], where: str) -> list[float]:
    import math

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


def _read_point(text: str, dim: int):
    import numpy as np

    cells = text.replace(";", ",").split(",")
    if len(cells) == 1 and len(text.split()) > 1:
        cells = text.split()
    x = _parse_numbers(cells, "--point")
    if len(x) != dim:
        raise CLIError(f"--point has {len(x)} entries but the set has dimension {dim}")
    return np.array(x)


# -- output of one point ---------------------------------------------------------------------
def _num(v: float) -> str:
    return f"{v:.10g}"


def _vec(x) -> str:
    return "[" + ", ".join(_num(float(v)) for v in x) + "]"


def _jnum(v):
    import math

    v = float(v)
    return v if math.isfinite(v) else None


def _record(K, p, r) -> dict:
    labels = [pc.label for pc in K.pieces]
    piece = int(r.piece)
    return {
        "point": [float(v) for v in p],
        "status": r.status.value,
        "success": bool(r.status.success),
        "distance": float(r.distance),
        "lower_bound": float(r.lower_bound),
        "gap": float(r.gap),
        "x": [float(v) for v in r.x],
        "piece": piece,
        "piece_label": labels[piece] if 0 <= piece < len(labels) else "",
        "nodes": int(r.nodes),
        "qp_solves": int(r.qp_solves),
        "backend": r.backend,
        "message": r.message,
        "feas_tol": float(r.feas_tol),  # the tolerances of the certificate (absolute)
        "abs_gap": float(r.abs_gap),
    }


def _format_one(rec: dict, total: float, fmt: str, dim: int) -> str:
    import json

    if fmt == "table":
        lines = [
            f"status       {rec['status']}" + ("" if rec["success"] else "  (not certified)"),
            f"distance     {_num(rec['distance'])}",
            f"lower bound  {_num(rec['lower_bound'])}",
            f"gap          {_num(rec['gap'])}",
            f"point        {_vec(rec['point'])}",
            f"projection   {_vec(rec['x'])}",
            f"piece        {rec['piece']}: {rec['piece_label']}",
            f"nodes        {rec['nodes']} ({rec['qp_solves']} QP solves)",
            f"backend      {rec['backend']}",
            f"tolerances   feas_tol {rec['feas_tol']:.3g}, abs_gap {rec['abs_gap']:.3g}",
            f"time         {total * 1e3:.3f} ms",
        ]
        if rec["message"]:
            lines.append(f"message      {rec['message']}")
        return "\n".join(lines) + "\n"
    if fmt == "csv":
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["status", "distance", "lower_bound", "gap", "piece", "piece_label", "nodes",
                    "qp_solves", "backend"] + [f"point_{j}" for j in range(dim)]
                   + [f"x_{j}" for j in range(dim)])
        w.writerow([rec["status"], repr(rec["distance"]), repr(rec["lower_bound"]),
                    repr(rec["gap"]), rec["piece"], rec["piece_label"], rec["nodes"],
                    rec["qp_solves"], rec["backend"]]
                   + [repr(v) for v in rec["point"]] + [repr(v) for v in rec["x"]])
        return buf.getvalue()
    clean = {k: ([_jnum(x) for x in v] if k in ("point", "x") else
                 _jnum(v) if k in ("distance", "lower_bound", "gap") else v)
             for k, v in rec.items()}
    return json.dumps({**clean, "solve_time": total}, indent=2, allow_nan=False) + "\n"


def _check_output(output: str | None) -> None:
    if output is None:
        return
    target = Path(output)
    if target.is_dir():
        raise CLIError(f"--output: {output!r} is a directory")
    folder = target.parent
    if not folder.is_dir():
        raise CLIError(f"--output: the folder {str(folder)!r} does not exist (proxreg does not "
                       "create folders)")


def _write(text: str, output: str | None) -> None:
    if output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    from ._files import atomic_write

    _check_output(output)
    atomic_write(Path(output), text)


def _info_text(K) -> str:
    pieces = K.pieces
    lines = [f"dimension    {K.dim}",
             f"convex       {'yes' if K.is_convex() else 'no (by construction rules)'}",
             f"pieces       {len(pieces)}" + ("  (the set is empty)" if not pieces else "")]
    for k, pc in enumerate(pieces):
        leaves = ", ".join(type(leaf).__name__ for leaf in pc.leaves) or "none (R^n)"
        rev = ", ".join(f"outside {type(rc.source).__name__}" for rc in pc.reverse) or "none"
        lines.append(f"  [{k}] kind={pc.kind}  label: {pc.label}")
        lines.append(f"      core: {leaves};  reverse-convex: {rev}")
    return "\n".join(lines) + "\n"


# -- commands --------------------------------------------------------------------------------
class _Empty(Exception):
    """The set is empty: one line on stderr, exit status 1."""


def _options(args) -> dict:
    opts = {"rel_gap": args.rel_gap, "max_nodes": args.max_nodes}
    if args.abs_gap is not None:  # else the set's default (1e-9 times its scale)
        opts["abs_gap"] = args.abs_gap
    if args.time_limit is not None:
        opts["time_limit"] = args.time_limit
    if args.backend is not None:
        opts["backend"] = args.backend
    return opts


def _cmd_project(args) -> int:
    if args.points is not None and args.points == "-" and args.set == "-":
        raise CLIError("--set - and --points - cannot both read stdin")
    if args.point is not None:
        for flag, value, default in (("--jobs", args.jobs, 1), ("--scheduler", args.scheduler,
                                                                None),
                                     ("--chunk-size", args.chunk_size, None)):
            if value != default:
                raise CLIError(f"{flag} applies to --points, not to --point")
    _check_output(args.output)
    K = _read_set(args.set)
    if not K.pieces:
        raise _Empty("the set is empty (its normal form has no pieces): there is nothing to "
                     "project onto")
    opts = _options(args)
    if args.point is not None:
        from .project import project
        from .result import Status

        p = _read_point(args.point, K.dim)
        r = project(K, p, **opts)
        if r.status is Status.EMPTY:
            raise _Empty("the set is empty (every piece of its normal form is proven "
                         "infeasible): there is nothing to project onto")
        _write(_format_one(_record(K, p, r), r.solve_time, args.format, K.dim), args.output)
        return EXIT_OK
    return _project_points(K, args, opts)


def _project_points(K, args, opts) -> int:
    from .errors import InvalidSetError
    from .stream import StreamInterrupted, project_file

    fmt = {"json": "jsonl"}.get(args.format, args.format)
    progress = args.progress if args.progress is not None else sys.stderr.isatty()
    output = args.output if args.output is not None else sys.stdout
    try:
        project_file(K, args.points, output, format=fmt, chunk_size=args.chunk_size,
                     jobs=args.jobs, scheduler=args.scheduler, progress=progress,
                     allow_empty=False, **opts)
    except StreamInterrupted as exc:
        where = f"written to {args.output}" if args.output else "written to stdout"
        print(f"{PROG}: interrupted: {exc.rows} points done, {where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except InvalidSetError as exc:
        if "empty" in str(exc):
            raise _Empty(str(exc)) from exc
        raise
    return EXIT_OK


def _cmd_info(args) -> int:
    _check_output(args.output)
    K = _read_set(args.set)
    _write(_info_text(K), args.output)
    return EXIT_OK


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
        0 on success, 1 when the set is empty, 2 on bad input (after one line
        ``proxreg: error: ...`` on stderr), 130 when interrupted (the rows done are kept).

    """
    from .errors import ProxregError

    parser = build_parser()
    try:
        try:
            argv = sys.argv[1:] if argv is None else list(argv)
            args = parser.parse_args(_join_negative_points(argv))
        except SystemExit as exc:  # --help and --version
            return int(exc.code or 0)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        if args.command == "project":
            return _cmd_project(args)
        return _cmd_info(args)
    except _Empty as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_EMPTY
    except (CLIError, ProxregError, OSError) as exc:
        if isinstance(exc, BrokenPipeError):
            return _broken_pipe()
        msg = " ".join(str(exc).split())
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _broken_pipe() -> int:
    """Stop quietly when the reader of stdout went away (``proxreg ... | head``)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a file descriptor
        pass
    return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
