"""Streaming projection of large point sets: chunks, workers, order, interruption, memory."""

import csv
import io
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import proxreg
from proxreg.stream import StreamInterrupted, iter_project, project_file, read_points

# closed-form pieces (vectorised) and branch and bound (one point at a time)
K_CLOSED = proxreg.Box([0, 0], [1, 1]) | proxreg.Box([3, 0], [4, 2]) | proxreg.Ball([-2, 2], 1)
K_SEARCH = (proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
            - proxreg.Ball([0.6, 0.6], 0.3))
FIELDS = ("x", "distance", "lower_bound", "gap", "piece", "nodes", "qp_solves", "success")


def points(m, seed=0, scale=2.0):
    return np.random.default_rng(seed).uniform(-scale, scale, size=(m, 2))


def concat(batches):
    out = {f: np.concatenate([getattr(b, f) for b in batches]) for f in FIELDS}
    out["status"] = [s for b in batches for s in b.status]
    out["backend"] = [b.row_backend(i) for b in batches for i in range(len(b))]
    return out


def assert_same_as_batch(batches, K, X):
    ref = proxreg.project_batch(K, X)
    got = concat(batches)
    for f in FIELDS:
        np.testing.assert_array_equal(got[f], getattr(ref, f), err_msg=f)
    assert got["status"] == ref.status
    if ref.backend != "mixed":
        assert set(got["backend"]) == {ref.backend}
    for i in range(0, len(X), 97):  # per-row backends are those of project() on that row
        assert got["backend"][i] == proxreg.project(K, X[i]).backend


@pytest.mark.parametrize("K, m, chunk", [(K_CLOSED, 10_001, 1_000), (K_SEARCH, 701, 64),
                                         (K_SEARCH, 5, 1)])
def test_chunks_equal_project_batch_on_the_whole_array(K, m, chunk):
    X = points(m)
    batches = list(iter_project(K, X, chunk_size=chunk))
    assert [len(b) for b in batches[:-1]] == [chunk] * (len(batches) - 1)
    assert sum(len(b) for b in batches) == m
    assert_same_as_batch(batches, K, X)


def test_files_in_equal_arrays_in(tmp_path):
    X = points(3000, seed=1)
    np.save(tmp_path / "X.npy", X)
    text = "a,b\n# a comment\n\n" + "\n".join(f"{a!r},{b!r}" for a, b in X.tolist()) + "\n"
    (tmp_path / "X.csv").write_text(text)
    ref = list(iter_project(K_CLOSED, X, chunk_size=700))
    for src in (tmp_path / "X.npy", str(tmp_path / "X.csv")):
        got = list(iter_project(K_CLOSED, src, chunk_size=700))
        np.testing.assert_array_equal(concat(got)["x"], concat(ref)["x"])
    chunks, total = read_points(tmp_path / "X.npy", 2, chunk_size=1000)
    assert total == 3000 and isinstance(np.load(tmp_path / "X.npy", mmap_mode="r"), np.memmap)
    np.testing.assert_array_equal(np.vstack(list(chunks)), X)


def _csv_rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def _check_csv_exact(text, K, X):
    rows = _csv_rows(text)
    ref = proxreg.project_batch(K, X)
    assert len(rows) == len(X)
    np.testing.assert_array_equal([[float(r["x_0"]), float(r["x_1"])] for r in rows], ref.x)
    np.testing.assert_array_equal([[float(r["point_0"]), float(r["point_1"])] for r in rows], X)
    np.testing.assert_array_equal([float(r["distance"]) for r in rows], ref.distance)
    np.testing.assert_array_equal([float(r["lower_bound"]) for r in rows], ref.lower_bound)
    assert [r["status"] for r in rows] == [s.value for s in ref.status]
    assert [int(r["piece"]) for r in rows] == ref.piece.tolist()
    labels = [pc.label for pc in K.pieces]
    assert [r["piece_label"] for r in rows] == [labels[k] for k in ref.piece]


@pytest.mark.parametrize("K, m", [(K_CLOSED, 2_345), (K_SEARCH, 300)])
def test_csv_output_is_exact_and_identical_serial_joblib_dask(tmp_path, K, m):
    distributed = pytest.importorskip("distributed")
    X = points(m, seed=2)
    np.save(tmp_path / "X.npy", X)
    chunk = 200 if K is K_CLOSED else 16
    serial = tmp_path / "serial.csv"
    project_file(K, tmp_path / "X.npy", serial, chunk_size=chunk)
    _check_csv_exact(serial.read_text(), K, X)
    joblib_out = tmp_path / "joblib.csv"
    project_file(K, tmp_path / "X.npy", joblib_out, chunk_size=chunk, jobs=2)
    assert joblib_out.read_bytes() == serial.read_bytes()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask_out = tmp_path / "dask.csv"
        project_file(K, tmp_path / "X.npy", dask_out, chunk_size=chunk, scheduler=client)
        assert dask_out.read_bytes() == serial.read_bytes()
        tcp_out = tmp_path / "tcp.csv"  # by address, as --scheduler tcp://... does
        project_file(K, tmp_path / "X.npy", tcp_out, chunk_size=chunk,
                     scheduler=cluster.scheduler_address)
        assert tcp_out.read_bytes() == serial.read_bytes()


def test_joblib_runs_after_a_parallel_stream_in_the_same_process(tmp_path):
    # a fresh process (the pool is global): the stream's pool first, then joblib.Parallel and
    # proxreg_rl's loky executor; loky's bare reusable executor made both fail
    # ("'_ReusablePoolExecutor' object has no attribute '_temp_folder_manager'")
    code = textwrap.dedent(f"""
        import numpy as np, joblib, proxreg as pr
        from proxreg_rl.experiment.executors import make_executor
        K = pr.Box([-1.0, -1.0], [1.0, 1.0]) - pr.Ball([0.0, 0.0], 0.5)
        X = np.random.default_rng(0).uniform(-2, 2, (40, 2))
        np.save({str(tmp_path / "X.npy")!r}, X)
        pr.project_file(K, {str(tmp_path / "X.npy")!r}, {str(tmp_path / "out.csv")!r},
                        chunk_size=8, jobs=2)
        out = joblib.Parallel(n_jobs=2)(joblib.delayed(abs)(-i) for i in range(4))
        assert out == [0, 1, 2, 3], out
        with make_executor("loky", jobs=2) as ex:
            got = sorted(ex.map_unordered(abs, [-3, -1, -2]))
        assert got == [1, 2, 3], got
        print("ok")
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "ok" in p.stdout
    with open(tmp_path / "out.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 41  # a header and every point


def test_order_is_kept_when_later_chunks_finish_first(tmp_path):
    # the first chunk is slow (branch and bound), the rest are points inside (instant)
    slow = points(64, seed=3, scale=1.0)
    fast = np.tile([[0.9, -0.9]], (64 * 7, 1))
    X = np.vstack([slow, fast])
    out = tmp_path / "o.jsonl"
    project_file(K_SEARCH, X, out, format="jsonl", chunk_size=64, jobs=2)
    import json

    docs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [d["point"] for d in docs] == X.tolist()


class InterruptingLines:
    """A text source that raises KeyboardInterrupt (like Ctrl-C) after ``n`` lines."""

    def __init__(self, X, n):
        self.lines = [f"{a!r},{b!r}\n" for a, b in X.tolist()]
        self.n = n

    def read(self, *args):  # marks it as a file object for read_points
        raise AssertionError("iterated, not read")

    def __iter__(self):
        for i, line in enumerate(self.lines):
            if i == self.n:
                raise KeyboardInterrupt
            yield line


@pytest.mark.parametrize("fmt", ["csv", "jsonl"])
def test_interrupted_run_leaves_a_valid_prefix(tmp_path, fmt):
    X = points(1000, seed=4)
    full = tmp_path / f"full.{fmt}"
    project_file(K_SEARCH, X, full, format=fmt, chunk_size=50)
    part = tmp_path / f"part.{fmt}"
    part.write_text("an old file\n")
    with pytest.raises(StreamInterrupted) as info:
        project_file(K_SEARCH, InterruptingLines(X, 437), part, format=fmt, chunk_size=50)
    assert isinstance(info.value, KeyboardInterrupt)
    assert info.value.rows == 400  # eight whole chunks, the ninth was not finished
    got, ref = part.read_text().splitlines(), full.read_text().splitlines()
    header = 1 if fmt == "csv" else 0
    assert got == ref[:header + 400]
    assert not list(tmp_path.glob("*.part"))


def test_error_mid_file_keeps_the_old_output(tmp_path):
    X = points(500, seed=5)
    lines = [f"{a!r},{b!r}" for a, b in X.tolist()]
    lines[321] = "1.0,oops"
    (tmp_path / "X.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "o.csv"
    out.write_text("old\n")
    with pytest.raises(proxreg.FormatError, match=r"X\.csv line 322: entry 2 is not a number"):
        project_file(K_CLOSED, tmp_path / "X.csv", out, chunk_size=100)
    assert out.read_text() == "old\n" and not list(tmp_path.glob("*.part"))


def _peak_bytes(tmp_path, m):
    np.save(tmp_path / f"X{m}.npy", points(m, seed=6))
    tracemalloc.start()
    try:
        project_file(K_CLOSED, tmp_path / f"X{m}.npy", tmp_path / "o.csv", chunk_size=2_000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert (tmp_path / "o.csv").read_text().count("\n") == m + 1
    return peak


def test_memory_is_bounded_by_the_chunk_not_the_rows(tmp_path):
    small, large = _peak_bytes(tmp_path, 20_000), _peak_bytes(tmp_path, 160_000)
    assert large < 1.25 * small, (small, large)  # 8x the rows, the same peak
    X = np.load(tmp_path / "X160000.npy")
    tracemalloc.start()
    try:
        proxreg.project_batch(K_CLOSED, X)  # the whole array at once
        whole = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert large < whole / 4, (large, whole)


def test_bad_options_are_typed_errors():
    X = points(10)
    for kw, fragment in [({"jobs": 0}, "`jobs`"), ({"chunk_size": 0}, "`chunk_size`"),
                         ({"rel_gap": -1}, "`rel_gap`"), ({"colour": 1}, "unknown option"),
                         ({"scheduler": "nowhere"}, "`scheduler`")]:
        with pytest.raises(proxreg.OptionError, match=fragment):
            list(iter_project(K_SEARCH, X, **kw))
    with pytest.raises(proxreg.DimensionError):
        list(iter_project(K_SEARCH, np.zeros((3, 3))))
    with pytest.raises(proxreg.InvalidPointError, match="row 2 must be finite"):
        list(iter_project(K_SEARCH, np.array([[0.0, 0.0], [np.nan, 1.0]])))


ROOT = Path(__file__).resolve().parents[1]


def _default_sigint():
    """In the child, SIGINT as at a terminal: a test runner started as a background job of a
    non-interactive shell ignores SIGINT, the child would inherit that and Ctrl-C never arrive."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_on_the_command_line(tmp_path, jobs):
    X = points(20_000, seed=7, scale=3.0)
    np.savetxt(tmp_path / "X.csv", X, delimiter=",", fmt="%.17g")
    set_file = ROOT / "examples" / "sets" / "box_minus_two_balls.json"
    out = tmp_path / "o.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "proxreg", "project", "--set", str(set_file), "--points",
         str(tmp_path / "X.csv"), "--format", "csv", "--output", str(out), "--chunk-size", "32",
         "--jobs", jobs], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_default_sigint)
    part = tmp_path / "o.csv.part"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if part.exists() and part.stat().st_size > 10_000:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    [line] = lines
    assert line.startswith("proxreg: interrupted: ") and f"written to {out}" in line
    done = int(line.split("interrupted: ")[1].split()[0])
    assert 0 < done < len(X)
    rows = _csv_rows(out.read_text())
    assert len(rows) == done
    K = proxreg.from_json(set_file)
    _check_csv_exact(out.read_text(), K, X[:done])
    assert not part.exists()


@pytest.mark.parametrize("X", [np.arange(14.0).reshape(7, 2),
                               np.arange(14, dtype=np.int32).reshape(7, 2),
                               np.asfortranarray(np.arange(14.0).reshape(7, 2)),
                               np.arange(14, dtype=np.float32).reshape(7, 2)],
                         ids=["float64", "int32", "fortran", "float32"])
def test_npy_files_of_every_layout(tmp_path, X):
    np.save(tmp_path / "X.npy", X)
    chunks, total = read_points(tmp_path / "X.npy", 2, chunk_size=3)
    got = list(chunks)
    assert total == 7 and [len(c) for c in got] == [3, 3, 1]
    np.testing.assert_array_equal(np.vstack(got), np.asarray(X, dtype=float))


def test_one_dimensional_npy_and_a_truncated_file(tmp_path):
    K1 = proxreg.Box([-1], [1]) | proxreg.Box([2], [3])
    x = np.linspace(-3, 4, 11)
    np.save(tmp_path / "x.npy", x)
    got = concat(list(iter_project(K1, tmp_path / "x.npy", chunk_size=4)))
    np.testing.assert_array_equal(got["x"], proxreg.project_batch(K1, x[:, None]).x)
    data = (tmp_path / "x.npy").read_bytes()
    (tmp_path / "cut.npy").write_bytes(data[:-20])
    with pytest.raises(proxreg.FormatError, match="cut.npy"):
        list(iter_project(K1, tmp_path / "cut.npy", chunk_size=4))
