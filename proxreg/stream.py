"""Projection of large point sets in bounded memory: chunked input, parallel chunks, streaming.

:func:`iter_project` projects the rows of an array, of a ``.npy`` file or of a CSV file chunk by
chunk and yields one :class:`~proxreg.BatchResult` per chunk, in input order;
:func:`project_file` writes the rows to a CSV or JSON-lines file as they come. Memory is bounded
by the chunk size times the number of chunks in flight (about ``2 × workers``), whatever the
number of rows. Chunks can be spread over joblib worker processes (``jobs=N``) or over a Dask
cluster (``scheduler="tcp://host:port"``, ``"local"`` or a ``distributed.Client``); the output is
the same, row for row, as :func:`~proxreg.project_batch` on the whole array.

Input files
    A ``.npy`` file (memory-mapped, shape ``(m, n)``; ``(m,)`` when ``n = 1``), or a text file with
    one point per line, numbers separated by commas. An optional header row (the first non-comment
    line, when it is not all numbers) is skipped, as are blank lines and lines starting with
    ``#``. Every entry must be finite.

Interruption
    :func:`project_file` writes whole chunks only, and a ``KeyboardInterrupt`` (Ctrl-C) never
    lands between the rows of a chunk: an interrupted run leaves a valid file holding exactly the
    first rows of the full run, and :exc:`StreamInterrupted` (a ``KeyboardInterrupt``) says how
    many.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import DimensionError, FormatError, InvalidPointError, OptionError
from .project import BatchResult, project, project_batch
from .result import Status
from .sets.base import Set

__all__ = ["iter_project", "project_file", "read_points", "StreamInterrupted", "StreamSummary",
           "FORMATS"]

FORMATS = ("csv", "jsonl")
"""Output formats of :func:`project_file`."""

_VECTOR_CHUNK = 65_536
_SEARCH_CHUNK = 256


class StreamInterrupted(KeyboardInterrupt):
    """A :func:`project_file` run was interrupted; ``rows`` were written before it stopped."""

    def __init__(self, rows: int, summary: StreamSummary):
        super().__init__(f"interrupted after {rows} rows")
        self.rows = rows
        self.summary = summary


@dataclass
class StreamSummary:
    """Tallies of a streamed run (updated as chunks are written)."""

    rows: int = 0
    seconds: float = 0.0
    statuses: dict = field(default_factory=dict)
    backends: dict = field(default_factory=dict)

    @property
    def certified(self) -> int:
        """Rows with status ``optimal``."""
        return self.statuses.get(Status.OPTIMAL.value, 0)

    def add(self, b: BatchResult) -> None:
        """Count the rows of one chunk."""
        self.rows += len(b)
        for s in b.status:
            self.statuses[s.value] = self.statuses.get(s.value, 0) + 1
        if b.backends is None:
            self.backends[b.backend] = self.backends.get(b.backend, 0) + len(b)
        else:
            for name in b.backends:
                self.backends[name] = self.backends.get(name, 0) + 1


# -- reading ---------------------------------------------------------------------------------
def _check_chunk(P: np.ndarray, dim: int, first_row: int, where: str) -> np.ndarray:
    if P.ndim == 1 and dim == 1:
        P = P.reshape(-1, 1)
    if P.ndim != 2 or P.shape[1] != dim:
        raise DimensionError(f"{where}: expected rows of {dim} numbers (the set's dimension), "
                             f"got an array of shape {P.shape}")
    bad = ~np.isfinite(P)
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        raise InvalidPointError(f"{where}: row {first_row + i + 1} must be finite, got "
                                f"{P[i].tolist()}")
    return P


def _array_chunks(X, dim: int, chunk: int, where: str) -> Iterator[np.ndarray]:
    m = X.shape[0]
    for start in range(0, m, chunk):
        try:
            P = np.asarray(X[start:start + chunk], dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidPointError(f"{where}: rows {start + 1}.. are not numbers ({exc})") from exc
        yield _check_chunk(P, dim, start, where)


def _npy_chunks(path: Path, dtype, shape, offset: int, dim: int,
                chunk: int) -> Iterator[np.ndarray]:
    m = shape[0]
    width = shape[1] if len(shape) == 2 else 1
    with open(path, "rb") as fh:
        fh.seek(offset)
        for start in range(0, m, chunk):
            k = min(chunk, m - start)
            flat = np.fromfile(fh, dtype=dtype, count=k * width)
            if flat.size != k * width:
                raise FormatError(f"{path}: the file ends after row {start + flat.size // width}"
                                  f" of {m}")
            P = flat.reshape(k, width).astype(float, copy=False)
            yield _check_chunk(P, dim, start, str(path))


def _parse_line(line: str, lineno: int, dim: int, where: str) -> list[float]:
    cells = next(csv.reader([line]))
    out = []
    for j, cell in enumerate(cells):
        text = cell.strip()
        try:
            v = float(text)
        except ValueError:
            raise FormatError(f"{where} line {lineno}: entry {j + 1} is not a number: "
                              f"{text!r}") from None
        if not math.isfinite(v):
            raise FormatError(f"{where} line {lineno}: entry {j + 1} must be finite, got {text!r}")
        out.append(v)
    if len(out) != dim:
        raise FormatError(f"{where} line {lineno}: expected {dim} numbers (the set's dimension), "
                          f"got {len(out)}")
    return out


def _is_header(line: str) -> bool:
    try:
        [float(c) for c in next(csv.reader([line]))]
    except ValueError:
        return True
    return False


def _parse_block(lines: list[str], numbers: list[int], dim: int, where: str) -> np.ndarray:
    try:
        P = np.loadtxt(lines, delimiter=",", dtype=float, ndmin=2, comments=None)
        if P.shape[1] == dim and np.isfinite(P).all():
            return P
    except ValueError:
        pass
    # the slow path names the first bad line exactly (and accepts what loadtxt does not)
    return np.array([_parse_line(t, k, dim, where) for t, k in zip(lines, numbers, strict=True)],
                    dtype=float).reshape(len(lines), dim)


def _text_chunks(fh, dim: int, chunk: int, where: str) -> Iterator[np.ndarray]:
    lines: list[str] = []
    numbers: list[int] = []
    seen_data = False
    for lineno, line in enumerate(fh, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        if not seen_data:
            seen_data = True
            if _is_header(text):
                continue
        lines.append(text)
        numbers.append(lineno)
        if len(lines) >= chunk:
            yield _parse_block(lines, numbers, dim, where)
            lines, numbers = [], []
    if lines:
        yield _parse_block(lines, numbers, dim, where)


def _count_rows(path: Path) -> int | None:
    """Count the data lines of a text file quickly (an upper bound by the header), for progress."""
    try:
        n = 0
        last = b"\n"
        with open(path, "rb") as fh:
            while block := fh.read(1 << 22):
                n += block.count(b"\n")
                last = block[-1:]
        return n + (last != b"\n")
    except OSError:
        return None


def read_points(points, dim: int, *, chunk_size: int = _VECTOR_CHUNK,
                name: str = "points") -> tuple[Iterator[np.ndarray], int | None]:
    """Read points in chunks.

    Parameters
    ----------
    points : array_like, path-like or file object
        An ``(m, n)`` array; the path of a ``.npy`` file (memory-mapped) or of a CSV text file
        (see the module docstring); ``"-"`` for standard input; or an open text file.
    dim : int
        The dimension ``n`` every row must have.
    chunk_size : int
        Rows per chunk.
    name : str
        How errors name the input (``"--points"`` for the command line).

    Returns
    -------
    chunks : iterator of numpy.ndarray
        Float arrays of shape ``(k, n)``, ``k <= chunk_size``, in input order.
    total : int or None
        The number of rows when known without reading the file (arrays, ``.npy``), otherwise an
        upper bound from the file's line count, or ``None``.

    Raises
    ------
    FormatError, InvalidPointError, DimensionError
        (while iterating) for a row that is not ``dim`` finite numbers, naming its line or row.

    """
    if isinstance(points, str | os.PathLike):
        if str(points) == "-":
            return _text_chunks(sys.stdin, dim, chunk_size, "<stdin>"), None
        path = Path(points)
        if path.is_dir():
            raise FormatError(f"{name}: {str(path)!r} is a directory, not a file of points")
        if not path.is_file():
            raise FormatError(f"{name}: no such file: {str(path)!r}")
        if path.suffix.lower() == ".npy":
            try:
                X = np.load(path, mmap_mode="r", allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise FormatError(f"{name}: cannot read {str(path)!r} as .npy: {exc}") from exc
            if X.ndim not in (1, 2) or (X.ndim == 1 and dim != 1):
                raise DimensionError(f"{name}: {str(path)!r} holds an array of shape {X.shape}; "
                                     f"expected (rows, {dim})")
            if (isinstance(X, np.memmap) and X.flags.c_contiguous and X.dtype.kind in "fiu"
                    and X.size):
                # plain reads, chunk by chunk: a memory map would keep every page it touched
                # resident (and counted in the process's memory) until the end
                return (_npy_chunks(path, X.dtype, X.shape, X.offset, dim, chunk_size),
                        int(X.shape[0]))
            return _array_chunks(X, dim, chunk_size, str(path)), int(X.shape[0])

        def lines():
            try:
                with open(path, encoding="utf-8", newline="") as fh:
                    yield from _text_chunks(fh, dim, chunk_size, str(path))
            except UnicodeDecodeError as exc:
                raise FormatError(f"{name}: {str(path)!r} is not UTF-8 text ({exc})") from exc
        return lines(), None
    if hasattr(points, "read"):
        return _text_chunks(points, dim, chunk_size, name), None
    X = points if isinstance(points, np.ndarray) else np.asarray(points, dtype=float)
    if X.ndim == 1 and dim == 1:
        X = X.reshape(-1, 1)
    if X.ndim != 2:
        raise DimensionError(f"`{name}` must have shape (m, {dim}), got {X.shape}")
    return _array_chunks(X, dim, chunk_size, f"`{name}`"), int(X.shape[0])


# -- one chunk -------------------------------------------------------------------------------
def _vectorised(K: Set, options: dict) -> bool:
    return options.get("metric") is None and all(pc.has_closed_form for pc in K.pieces)


def project_chunk(K: Set, P: np.ndarray, options: dict) -> BatchResult:
    """Project the rows of ``P``: :func:`~proxreg.project_batch`, with the backend of each row.

    Sets whose pieces all have a closed form go through :func:`~proxreg.project_batch`'s array
    formula; other sets through :func:`~proxreg.project` row by row (what
    :func:`~proxreg.project_batch` does for them), so that each row keeps its own backend.
    """
    t0 = time.perf_counter()
    if _vectorised(K, options) or len(P) == 0:
        return project_batch(K, P, **options)
    rows = [project(K, p, **options) for p in P]
    m = len(rows)
    backends = tuple(r.backend for r in rows)
    names = set(backends)
    return BatchResult(
        x=np.array([r.x for r in rows], dtype=float).reshape(m, K.dim),
        distance=np.array([r.distance for r in rows], dtype=float),
        lower_bound=np.array([r.lower_bound for r in rows], dtype=float),
        gap=np.array([r.gap for r in rows], dtype=float),
        status=[r.status for r in rows],
        success=np.array([r.success for r in rows], dtype=bool),
        piece=np.array([r.piece for r in rows], dtype=int),
        nodes=np.array([r.nodes for r in rows], dtype=int),
        qp_solves=np.array([r.qp_solves for r in rows], dtype=int),
        solve_time=time.perf_counter() - t0,
        backend=names.pop() if len(names) == 1 else "mixed",
        piece_label=[r.piece_label for r in rows],
        backends=backends,
        feas_tol=rows[0].feas_tol, abs_gap=rows[0].abs_gap,  # the same options for every row
    )


# -- executors -------------------------------------------------------------------------------
def _serial(K, chunks, options):
    for P in chunks:
        yield project_chunk(K, P, options)


def _bounded(submit, chunks, window):
    """Submit chunks with at most ``window`` in flight; yield their results in input order."""
    pending: deque = deque()
    try:
        for P in chunks:
            pending.append(submit(P))
            while len(pending) >= window:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        for fut in pending:
            fut.cancel()


def _joblib(K, chunks, options, jobs):
    # joblib's own process pool (loky), driven directly: Parallel(return_as="generator") keeps
    # dispatching while the consumer writes, so finished chunks would pile up in memory. The
    # pool is joblib's memmapping executor, the one joblib.Parallel reuses: loky's bare
    # reusable executor would be reused by a later Parallel(n_jobs>1) in the same process,
    # which then fails (it lacks joblib's temporary-folder manager)
    from joblib.executor import get_memmapping_executor

    executor = get_memmapping_executor(jobs)
    yield from _bounded(lambda P: executor.submit(project_chunk, K, P, options), chunks,
                        2 * jobs)


@contextlib.contextmanager
def _dask_client(scheduler, jobs):
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise OptionError("`scheduler` needs dask.distributed: pip install 'proxreg[dask]'") \
            from exc
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    if scheduler == "local":
        n = max(1, jobs if jobs > 1 else (os.cpu_count() or 1))
        with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster, \
                distributed.Client(cluster) as client:
            yield client
        return
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise OptionError("`scheduler` must be 'local', an address such as 'tcp://host:8786' "
                          f"or a distributed.Client, got {scheduler!r}")
    try:
        client = distributed.Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise OptionError(f"`scheduler`: cannot connect to {scheduler!r}: {exc}") from exc
    with client:
        yield client


def _dask(K, chunks, options, scheduler, jobs):
    with _dask_client(scheduler, jobs) as client:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        [K_remote] = client.scatter([K], broadcast=True, hash=False)  # a key of its own
        yield from _bounded(lambda P: client.submit(project_chunk, K_remote, P, options,
                                                    pure=False), chunks, 2 * workers)


def _check_options(K, chunk_size, jobs, options) -> int:
    if not isinstance(K, Set):
        raise OptionError(f"`K` must be a proxreg set, got {type(K).__name__}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise OptionError(f"`jobs` must be a positive integer, got {jobs!r}")
    if chunk_size is None:
        chunk_size = _VECTOR_CHUNK if _vectorised(K, options) else _SEARCH_CHUNK
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise OptionError(f"`chunk_size` must be a positive integer, got {chunk_size!r}")
    if K.pieces:
        project_batch(K, np.zeros((0, K.dim)), **options)  # validates the options, once
    return chunk_size


def _pairs(K, points, *, chunk_size, jobs, scheduler, progress, options):
    """Yield ``(P, result)`` per chunk, in input order."""
    chunk_size = _check_options(K, chunk_size, jobs, options)
    chunks, total = read_points(points, K.dim, chunk_size=chunk_size)
    if progress and total is None and isinstance(points, str | os.PathLike) and str(points) != "-":
        total = _count_rows(Path(points))
    inputs: deque = deque()

    def remembered():
        for P in chunks:
            inputs.append(P)  # deque.append is thread-safe: joblib may dispatch from a thread
            yield P

    if scheduler is not None:
        results = _dask(K, remembered(), options, scheduler, jobs)
    elif jobs > 1:
        results = _joblib(K, remembered(), options, jobs)
    else:
        results = _serial(K, remembered(), options)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="pt", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
    try:
        for b in results:
            P = inputs.popleft()
            if bar is not None:
                bar.update(len(b))
            yield P, b
        if bar is not None and bar.total != bar.n:  # the line count included a header or blanks
            bar.total = bar.n
            bar.refresh()
    finally:
        if bar is not None:
            bar.close()
        results.close()


def iter_project(K: Set, points, *, chunk_size: int | None = None, jobs: int = 1,
                 scheduler=None, progress: bool = False, **options) -> Iterator[BatchResult]:
    """Project many points chunk by chunk; yield one :class:`~proxreg.BatchResult` per chunk.

    Parameters
    ----------
    K : Set
        The set.
    points : array_like, path-like or file object
        What :func:`read_points` reads: an ``(m, n)`` array, a ``.npy`` or CSV file, ``"-"``.
    chunk_size : int, optional
        Rows per chunk; default 65 536 for sets whose pieces all have a closed form (projected
        with array operations), 256 otherwise.
    jobs : int
        Worker processes (joblib) for ``jobs > 1``; with ``scheduler="local"``, the number of
        Dask workers (default: the number of cores).
    scheduler : str or distributed.Client, optional
        Spread the chunks over a Dask cluster: ``"tcp://host:port"``, ``"local"`` (a
        ``LocalCluster`` started for this call) or a connected client.
    progress : bool
        Show a tqdm progress bar on standard error.
    **options
        The options of :func:`~proxreg.project` (``backend``, ``rel_gap``, ``time_limit``, ...).

    Yields
    ------
    BatchResult
        The results of each chunk, in input order: concatenated, the same rows as
        :func:`~proxreg.project_batch` on the whole array (per-row backends in ``backends``).

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> K = proxreg.Box([0, 0], [1, 1]) | proxreg.Box([3, 0], [4, 2])
    >>> X = np.random.default_rng(0).normal(size=(1000, 2))
    >>> [len(b) for b in proxreg.iter_project(K, X, chunk_size=300)]
    [300, 300, 300, 100]

    """
    for _, b in _pairs(K, points, chunk_size=chunk_size, jobs=jobs, scheduler=scheduler,
                       progress=progress, options=options):
        yield b


# -- writing ---------------------------------------------------------------------------------
def _csv_quote(text: str) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow([text])
    return buf.getvalue()


def _jnum(v: float):
    return v if math.isfinite(v) else None


def _g(v: float) -> str:
    return f"{v:.10g}"


_TABLE = (("#", 8), ("status", 13), ("distance", 16), ("lower_bound", 16), ("gap", 16),
          ("piece", 5), ("nodes", 7), ("projection", 0))


class _Writer:
    """Formats chunks as CSV, JSON lines or a fixed-width table.

    CSV and JSON lines are exact (floats written with ``repr``, which round-trips); the table
    rounds to 10 significant digits.
    """

    def __init__(self, K: Set, fmt: str):
        if fmt not in (*FORMATS, "table"):
            raise OptionError(f"`format` must be one of {', '.join(FORMATS)} or 'table', "
                              f"got {fmt!r}")
        self.fmt = fmt
        self.dim = K.dim
        self.labels = [pc.label for pc in K.pieces]
        self.qlabels = [_csv_quote(t) for t in self.labels]
        n = K.dim
        self.row_fmt = "%s,%r,%r,%r,%d,%s,%d,%d,%s" + ",%r" * (2 * n) + "\n"
        self.index = 0

    def header(self) -> str:
        if self.fmt == "csv":
            n = self.dim
            return ",".join(["status", "distance", "lower_bound", "gap", "piece", "piece_label",
                             "nodes", "qp_solves", "backend"] + [f"point_{j}" for j in range(n)]
                            + [f"x_{j}" for j in range(n)]) + "\n"
        if self.fmt == "table":
            return "  ".join(name.ljust(w) for name, w in _TABLE).rstrip() + "\n"
        return ""

    def footer(self, summary: StreamSummary) -> str:
        if self.fmt != "table":
            return ""
        names = ", ".join(f"{k} {v}" for k, v in sorted(summary.backends.items()))
        return (f"{summary.rows} points, {summary.certified} certified optimal, "
                f"backend {names or 'none'}, {summary.seconds * 1e3:.3f} ms\n")

    def _label(self, k: int, quoted: bool) -> str:
        table = self.qlabels if quoted else self.labels
        return table[k] if 0 <= k < len(table) else ""

    def rows(self, b: BatchResult, P: np.ndarray) -> str:
        m = len(b)
        status = [s.value for s in b.status]
        piece = b.piece.tolist()
        backends = list(b.backends) if b.backends is not None else [b.backend] * m
        if self.fmt == "csv":
            cols = [status, b.distance.tolist(), b.lower_bound.tolist(), b.gap.tolist(), piece,
                    [self._label(k, True) for k in piece], b.nodes.tolist(),
                    b.qp_solves.tolist(), backends]
            cols += [P[:, j].tolist() for j in range(self.dim)]
            cols += [b.x[:, j].tolist() for j in range(self.dim)]
            fmt = self.row_fmt
            return "".join([fmt % row for row in zip(*cols, strict=True)])
        X, Pl = b.x.tolist(), P.tolist()
        d, lb, g = b.distance.tolist(), b.lower_bound.tolist(), b.gap.tolist()
        nodes, qps = b.nodes.tolist(), b.qp_solves.tolist()
        out = []
        if self.fmt == "table":
            for i in range(m):
                cells = [str(self.index + i), status[i], _g(d[i]), _g(lb[i]), _g(g[i]),
                         str(piece[i]), str(nodes[i]),
                         "[" + ", ".join(_g(v) for v in X[i]) + "]"]
                out.append("  ".join(c.ljust(w) for c, (_, w) in zip(cells, _TABLE,
                                                                      strict=True)).rstrip())
            self.index += m
        else:
            for i in range(m):
                out.append(json.dumps({
                    "point": Pl[i], "status": status[i], "success": status[i] == "optimal",
                    "distance": _jnum(d[i]), "lower_bound": _jnum(lb[i]), "gap": _jnum(g[i]),
                    "x": [_jnum(v) for v in X[i]], "piece": piece[i],
                    "piece_label": self._label(piece[i], False), "nodes": nodes[i],
                    "qp_solves": qps[i], "backend": backends[i]}, allow_nan=False))
        return "\n".join(out) + "\n" if out else ""


class _DeferInterrupt:
    """Hold SIGINT while a chunk is written, then deliver it (main thread only)."""

    def __init__(self):
        self.pending = False
        self.old = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)
            if old is signal.default_int_handler:
                self.old = old
                signal.signal(signal.SIGINT, self._hold)
        return self

    def _hold(self, signum, frame):
        self.pending = True

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
        if self.pending and exc[0] is None:
            raise KeyboardInterrupt
        return False


def project_file(K: Set, points, output, *, format: str = "csv",  # noqa: A002 - the option name
                 chunk_size: int | None = None, jobs: int = 1, scheduler=None,
                 progress: bool = False, allow_empty: bool = True,
                 **options) -> StreamSummary:
    """Project every point of ``points`` and write the results to ``output`` as they come.

    Parameters
    ----------
    K : Set
        The set.
    points : array_like, path-like or file object
        What :func:`read_points` reads (``.npy``, CSV, an array).
    output : path-like or text file object
        Where the rows go. A path is written through ``<output>.part``, which replaces
        ``output`` when the run ends, also when it is interrupted (then holding the rows done);
        on an error the old file stays and the partial file is removed. The folder must exist.
    format : {"csv", "jsonl", "table"}
        CSV with a header row (``status, distance, lower_bound, gap, piece, piece_label, nodes,
        qp_solves, backend, point_0.., x_0..``; floats written exactly, with ``repr``), JSON
        lines (one object per point; non-finite numbers as ``null``), or a fixed-width table
        for reading, with a summary line.
    chunk_size, jobs, scheduler, progress, **options
        As in :func:`iter_project`.
    allow_empty : bool
        When false, an input without points raises :class:`~proxreg.FormatError` before
        anything is written.

    Returns
    -------
    StreamSummary
        Rows written, seconds, counts per status and per backend.

    Raises
    ------
    StreamInterrupted
        On Ctrl-C, after the rows done are flushed; ``.rows`` says how many.
    InvalidSetError
        When ``K`` is empty (a row comes back with status ``empty``; nothing of that chunk is
        written).

    """
    from .errors import InvalidSetError

    writer = _Writer(K, format)
    _check_options(K, chunk_size, jobs, options)
    summary = StreamSummary()
    t0 = time.perf_counter()
    own = not hasattr(output, "write")
    if own:
        target = Path(output)
        if target.is_dir():
            raise OptionError(f"`output`: {str(target)!r} is a directory")
        folder = target.parent
        if not folder.is_dir():
            raise OptionError(f"`output`: the folder {str(folder)!r} does not exist")
        part = target.with_name(target.name + ".part")
    if not K.pieces:
        raise InvalidSetError("the set is empty (its normal form has no pieces): there is "
                              "nothing to project onto")
    pairs = _pairs(K, points, chunk_size=chunk_size, jobs=jobs, scheduler=scheduler,
                   progress=progress, options=options)
    fh = open(part, "w", encoding="utf-8", newline="") if own else output
    finished = False
    started = False
    try:
        try:
            for P, b in pairs:
                if any(s is Status.EMPTY for s in b.status):
                    raise InvalidSetError("the set is empty (every piece of its normal form is "
                                          "proven infeasible): there is nothing to project onto")
                text = writer.rows(b, P)
                with _DeferInterrupt():
                    if not started:
                        fh.write(writer.header())
                        started = True
                    fh.write(text)
                    fh.flush()
                    summary.add(b)
        finally:
            pairs.close()
        if not started:
            if not allow_empty:
                raise FormatError(f"{_name(points)} holds no points")
            fh.write(writer.header())
        summary.seconds = time.perf_counter() - t0
        fh.write(writer.footer(summary))
        fh.flush()
        finished = True
    except KeyboardInterrupt as exc:
        summary.seconds = time.perf_counter() - t0
        if own:
            fh.close()
            os.replace(part, target)
        raise StreamInterrupted(summary.rows, summary) from exc
    finally:
        if own and not fh.closed:
            fh.close()
            if finished:
                os.replace(part, target)
            elif part.exists():
                part.unlink()
    return summary


def _name(points) -> str:
    if isinstance(points, str | os.PathLike):
        return repr(str(points))
    return "the input"
