"""The native Dask executor on a LocalCluster of worker processes: equal bytes, lost workers."""

import collections
import logging
import os
import time

import pytest

distributed = pytest.importorskip("distributed")

from sweep_files import legacy_sweep  # noqa: E402

from proxreg_rl.experiment import Protocol, ProtocolError, reproduce  # noqa: E402
from proxreg_rl.experiment.dask_executor import DaskExecutor  # noqa: E402
from proxreg_rl.experiment.executors import make_executor  # noqa: E402
from proxreg_rl.experiment.sweep import load_sweep, run_sweep  # noqa: E402

SWEEP = legacy_sweep(iterations=4)
N_RUNS = 2 * 2 * 2 * 3 * 2  # settings x seeds x systems x methods x tasks


@pytest.fixture(scope="module")
def cluster():
    """Three single-threaded worker processes on loopback (restarted by their nannies)."""
    with distributed.LocalCluster(n_workers=3, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=logging.ERROR) as c, \
            distributed.Client(c) as client:
        yield client


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "sweep.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def reference(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "out"
    return run_sweep(sweep_file, out, executor="serial", progress=False, figure=False)


def _set_allowed_failures(value, dask_scheduler=None):
    old = dask_scheduler.allowed_failures
    dask_scheduler.allowed_failures = value
    return old


def _die_soon():
    """Run on a worker: its process exits (os._exit) 50 ms later, mid-task or between."""
    import os
    import threading

    threading.Timer(0.05, os._exit, args=(1,)).start()


def test_dask_sweep_writes_the_serial_bytes(cluster, sweep_file, reference, tmp_path):
    ex = DaskExecutor(client=cluster)
    assert ex.default_runs_per_unit == 1
    path = run_sweep(sweep_file, tmp_path / "dask", executor=ex, progress=False, figure=False)
    for name in ("results.csv", "summary.csv", "paired.csv", "summary.md"):
        assert (path.parent / name).read_bytes() == (reference.parent / name).read_bytes()
    assert ex.resubmitted == 0 and cluster.status == "running"  # the given client stays open


@pytest.mark.parametrize("allowed_failures", [3, 0], ids=["scheduler-retries", "resubmitted"])
def test_killing_a_worker_mid_sweep_loses_nothing(cluster, sweep_file, reference, tmp_path,
                                                  allowed_failures):
    """A worker process killed with os._exit after some runs: every run once, same bytes.

    allowed_failures=3: the scheduler reschedules the lost worker's tasks itself; 0: it
    raises KilledWorker at once and the executor submits the unit again.
    """
    cluster.wait_for_workers(2, timeout=300)  # a survivor (nannies restart killed workers)
    old = cluster.run_on_scheduler(_set_allowed_failures, allowed_failures)
    writes = collections.Counter()
    killed = {}
    before = set(cluster.scheduler_info()["workers"])

    def hook(run, n):
        writes[run] += 1
        if n == 6:
            busy = {w: ks for w, ks in cluster.processing().items() if ks}
            victim = max(busy, key=lambda w: len(busy[w])) if busy else sorted(before)[0]
            killed.update(address=victim, processing=len(busy.get(victim, ())))
            cluster.run(_die_soon, workers=[victim])

    ex = DaskExecutor(client=cluster)
    try:
        path = run_sweep(sweep_file, tmp_path / "out", executor=ex, progress=False,
                         figure=False, on_write=hook)
    finally:
        cluster.run_on_scheduler(_set_allowed_failures, old)
    assert killed, "the hook never killed a worker"
    assert len(writes) == N_RUNS and set(writes.values()) == {1}
    assert path.read_bytes() == reference.read_bytes()
    deadline = time.monotonic() + 120
    while killed["address"] in cluster.scheduler_info()["workers"]:
        assert time.monotonic() < deadline, "the killed worker is still registered"
        time.sleep(0.1)


def test_a_unit_whose_worker_dies_is_resubmitted_and_yielded_once(cluster, tmp_path):
    """A unit that kills its own worker the first time: KilledWorker, resubmission, once."""
    marker = str(tmp_path / "died")

    def square(u):
        if u == 3 and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)
        return u * u

    cluster.wait_for_workers(2, timeout=300)
    old = cluster.run_on_scheduler(_set_allowed_failures, 0)
    try:
        with DaskExecutor(client=cluster, resubmit=2) as ex:
            got = list(ex.map_unordered(square, list(range(12))))
    finally:
        cluster.run_on_scheduler(_set_allowed_failures, old)
    assert sorted(got) == [u * u for u in range(12)]
    assert os.path.exists(marker) and ex.resubmitted >= 1


def test_a_failing_unit_raises_its_own_error(cluster):
    def fail(u):
        if u == 1:
            raise ValueError("unit 1 is broken")
        return u

    with DaskExecutor(client=cluster) as ex, pytest.raises(ValueError, match="unit 1 is broken"):
        list(ex.map_unordered(fail, [0, 1, 2]))
    assert ex.resubmitted == 0


def test_reproduce_on_dask_equals_serial(cluster, tmp_path):
    proto = Protocol(systems=("spring_mass",), tasks=2, iterations=3, trajectories=5,
                     horizon=10)
    a = reproduce(proto, tmp_path / "serial", executor="serial", progress=False)
    b = reproduce(proto, tmp_path / "dask", executor=DaskExecutor(client=cluster),
                  progress=False)

    def rows(p):  # projection_time is a wall time
        lines = [r.split(",") for r in p.read_text().splitlines()]
        j = lines[0].index("projection_time")
        return [r[:j] + r[j + 1:] for r in lines]

    assert rows(a) == rows(b) and len(rows(a)) == 1 + 3 * 2 * 3


def test_registry_and_bad_scheduler():
    assert isinstance(make_executor("dask", 2), DaskExecutor)
    with pytest.raises(ProtocolError, match="--scheduler must be 'local' or an address"):
        DaskExecutor(2, scheduler="localhost:8786")
    with pytest.raises(ProtocolError, match="needs `with executor:`"):
        list(DaskExecutor(2).map_unordered(abs, [1]))
    assert len(load_sweep.__doc__) > 0
