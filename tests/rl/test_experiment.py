"""Tests of the protocol runner: batched rollouts, batch invariance, the CLI, the run store."""

import csv
import subprocess
import sys
import time

import numpy as np
import pytest

from proxreg_rl import systems
from proxreg_rl.cli import main
from proxreg_rl.experiment import (
    COLUMNS,
    Protocol,
    ProtocolError,
    RunKey,
    reproduce,
    run_group,
    task_setup,
)
from proxreg_rl.policies import LinearGaussianPolicy
from proxreg_rl.rollout import batched_rollout, draw_noise, rollout, rollout_path
from proxreg_rl.systems.arm import arm_derivative

TINY = ["--preset", "legacy-2026", "--jobs", "1", "--systems", "spring_mass,arm", "--tasks", "2",
        "--iterations", "3", "--trajectories", "5", "--horizon", "10", "--no-progress"]
N_ROWS = 2 * 3 * 2 * 3  # systems x methods x tasks x iterations


@pytest.mark.parametrize("name", systems.NAMES)
def test_batched_rollout_reproduces_rollout_for_one_task(name):
    setup = task_setup(name, [0, 1], seed=3)
    one = setup.system.select(1)
    policy = LinearGaussianPolicy.for_system(one)
    ref = rollout(one, policy, setup.theta0[[1]], setup.sigma[[1]], n_traj=6, horizon=40,
                  rng=np.random.default_rng(7))
    start, action = draw_noise([np.random.default_rng(7)], one, 6, 40)
    for path in ("generic", rollout_path(one)):
        got, n_clipped = batched_rollout(one, setup.theta0[[1]], setup.sigma[[1]], start,
                                         action, 0.9, path=path)
        np.testing.assert_allclose(got.psi, ref.psi, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got.returns, ref.returns, rtol=1e-9)
        np.testing.assert_allclose(got.reward, ref.average_reward, rtol=1e-9)
        np.testing.assert_array_equal(n_clipped, ref.n_clipped)


def test_fast_paths_match_the_systems_models():
    rng = np.random.default_rng(0)
    for name in systems.NAMES:
        s = task_setup(name, range(3), 0).system
        x = rng.normal(size=(3, 5, s.state_dim))
        u = rng.normal(size=(3, 5, s.action_dim))
        if rollout_path(s) == "linear":
            lin = (np.einsum("kij,kej->kei", s.params.A, x)
                   + np.einsum("kij,kej->kei", s.params.B, u))
            np.testing.assert_allclose(s.derivative(x, u), lin, rtol=1e-12, atol=1e-12)
        else:
            assert name == "arm" and rollout_path(s) == "arm"
            np.testing.assert_allclose(s.derivative(x, u), arm_derivative(x, u, s.params))


def test_run_metrics_do_not_depend_on_batch_composition():
    proto = Protocol(systems=("double_spring_mass",), tasks=3, iterations=4, trajectories=6,
                     horizon=12)
    keys = [RunKey("double_spring_mass", m, t) for m in proto.methods for t in range(3)]
    full = run_group(proto, "double_spring_mass", keys)
    for subset in ([keys[1], keys[5]], [keys[7]], [keys[2]]):
        part = run_group(proto, "double_spring_mass", subset)
        _same(part, full)


def _same(part, full):
    for k in part:
        for c in part[k]:
            if c != "projection_time":
                np.testing.assert_array_equal(part[k][c], full[k][c], err_msg=f"{k} {c}")


def _read(path, drop_time=True):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if drop_time:
        j = rows[0].index("projection_time")
        rows = [r[:j] + r[j + 1:] for r in rows]
    return rows


def test_reproduce_end_to_end(tmp_path, capsys):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert main(["reproduce", *TINY, "--out", str(a)]) == 0
    out = capsys.readouterr().out
    assert "initial" in out and "two_step" in out and "in set" in out
    rows = _read(a / "results.csv", drop_time=False)
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 1 + N_ROWS
    keys = [(r[0], r[1], r[2], r[3]) for r in rows[1:]]
    assert len(set(keys)) == N_ROWS
    assert (a / "figure3.png").stat().st_size > 10_000
    assert len(list((a / "runs").glob("*/*/task*/run.json"))) == 12
    # same seed -> same numbers; --jobs 2 -> same numbers
    assert main(["reproduce", *TINY, "--out", str(b)]) == 0
    assert main(["reproduce", *TINY, "--out", str(c), "--jobs", "2"]) == 0
    assert _read(a / "results.csv") == _read(b / "results.csv") == _read(c / "results.csv")
    # finished runs are skipped: a re-run rewrites nothing in the run folders
    stamp = (a / "runs/arm/pnac/task01/metrics.npz").stat().st_mtime_ns
    assert main(["reproduce", *TINY, "--out", str(a)]) == 0
    assert (a / "runs/arm/pnac/task01/metrics.npz").stat().st_mtime_ns == stamp
    capsys.readouterr()
    # a different protocol on the same store is an error
    assert main(["reproduce", *TINY[:-3], "--horizon", "11", "--out", str(a)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "horizon" in err and "Traceback" not in err
    # another seed gives other numbers
    assert main(["reproduce", *TINY, "--seed", "1", "--out", str(tmp_path / "d")]) == 0
    assert _read(tmp_path / "d" / "results.csv") != _read(a / "results.csv")
    # plot from the CSV
    png = tmp_path / "f.png"
    assert main(["plot", "--results", str(a / "results.csv"), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000


class _Crash(Exception):
    pass


def _crash_after(n):
    def hook(key, n_written):
        if n_written >= n:
            raise _Crash(f"simulated crash after {n_written} runs ({key})")
    return hook


def test_crash_and_resume_gives_identical_csv(tmp_path, capsys):
    ref, crash = tmp_path / "ref", tmp_path / "crash"
    assert main(["reproduce", *TINY, "--out", str(ref)]) == 0
    proto = Protocol(systems=("spring_mass", "arm"), tasks=2, iterations=3, trajectories=5,
                     horizon=10)
    with pytest.raises(_Crash):  # dies after writing 8 of 12 runs
        reproduce(proto, crash, progress=False, runs_per_unit=3, on_write=_crash_after(8))
    assert len(list((crash / "runs").glob("*/*/task*/run.json"))) == 8
    assert not (crash / "results.csv").exists()
    done = {p: p.stat().st_mtime_ns for p in (crash / "runs").glob("*/*/task*/metrics.npz")}
    time.sleep(0.01)
    capsys.readouterr()
    assert main(["reproduce", *TINY, "--out", str(crash)]) == 0
    assert "8 of 12 runs already finished" in capsys.readouterr().err
    for p, stamp in done.items():
        assert p.stat().st_mtime_ns == stamp  # finished runs were not redone
    rows = _read(crash / "results.csv")
    assert rows == _read(ref / "results.csv")
    assert len(rows) == 1 + N_ROWS
    assert len({tuple(r[:4]) for r in rows[1:]}) == N_ROWS


def test_kill_during_a_group_then_resume(tmp_path):
    out = tmp_path / "k"
    args = ["reproduce", "--preset", "legacy-2026", "--systems", "spring_mass,double_spring_mass",
            "--tasks", "2",
            "--iterations", "30", "--trajectories", "5", "--horizon", "10", "--no-progress",
            "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "proxreg_rl", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not list(out.glob("runs/*/*/task*/run.json")):
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    assert main(args) == 0
    rows = _read(out / "results.csv")
    assert len(rows) == 1 + 2 * 3 * 2 * 30
    assert len({tuple(r[:4]) for r in rows[1:]}) == len(rows) - 1
    assert main([*args[:-1], str(tmp_path / "fresh")]) == 0
    assert rows == _read(tmp_path / "fresh" / "results.csv")


@pytest.mark.parametrize(("argv", "needle"), [
    (["reproduce", "--systems", "moon"], "unknown system moon"),
    (["reproduce", "--methods", "sgd"], "unknown method sgd"),
    (["reproduce", "--iterations", "0"], "positive integer"),
    (["reproduce", "--jobs", "x"], "positive integer"),
    (["plot", "--results", "/nonexistent.csv", "--out", "x.png"], "cannot read"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_is_one_line_and_nonzero(argv, needle, capsys):
    with pytest.raises(SystemExit) as info:
        sys.exit(main(argv))
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_help_reads_well(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    for opt in ("--systems", "--methods", "--tasks", "--iterations", "--trajectories",
                "--horizon", "--seed", "--out", "--jobs", "--executor", "--preset", "--config",
                "--set"):
        assert opt in text
    # no default or name is split across lines: every system name appears whole
    flat = " ".join(text.split())
    for name in systems.NAMES:
        assert name in flat
    for line in text.splitlines():
        assert not line.rstrip().endswith(("_", "-")) or line.strip().startswith("-")


def test_protocol_validation():
    with pytest.raises(ProtocolError):
        Protocol(tasks=0)
    p = Protocol(systems=("arm", "spring_mass"), methods=("pnac", "mann"))
    assert p.systems == ("spring_mass", "arm") and p.methods == ("mann", "pnac")
    assert Protocol().iterations == 1000 and Protocol().trajectories == 50
    assert Protocol().horizon == 150 and Protocol().tasks == 10
    with pytest.raises(ProtocolError, match="gamma"):
        Protocol(gamma=1.5)
    with pytest.raises(ProtocolError, match="did you mean 'gamma'"):
        Protocol(per_system={"cartpole": {"gama": 0.9}})


def test_task_setup_is_independent_of_task_count():
    a = task_setup("cartpole", range(2), 5)
    b = task_setup("cartpole", range(6), 5)
    np.testing.assert_array_equal(a.theta0, b.theta0[:2])
    np.testing.assert_array_equal(a.system.start_mean, b.system.start_mean[:2])
    np.testing.assert_array_equal(a.k, b.k[:2])


def test_a_second_run_on_the_same_store_is_refused(tmp_path):
    """Two processes writing one run store at once would race; the second one is refused."""
    import fcntl

    out = tmp_path / "store"
    out.mkdir()
    with open(out / ".lock", "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running reproduce does
        proc = subprocess.run([sys.executable, "-m", "proxreg_rl", "reproduce", *TINY,
                               "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "another `proxreg-rl reproduce` is writing to" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert main(["reproduce", *TINY, "--out", str(out)]) == 0  # free again: it runs
