"""Sweeps: the sweep file, the grid, the store (resume, merge), the paired summary, the CLI."""

import csv
import itertools
import math

import numpy as np
import pytest
from scipy import stats
from sweep_files import legacy_sweep

from proxreg_rl.cli import main
from proxreg_rl.experiment import Protocol, RunKey, reproduce, run_one
from proxreg_rl.experiment.sweep import (
    SweepError,
    load_sweep,
    parse_sweep,
    read_sweep_results,
    run_sweep,
    summarise,
)

SMALL = legacy_sweep(iterations=3, grid="step_size = [0.05, 0.1]\ncartpole.gamma = [0.9, 0.99]\n")
N_RUNS = 4 * 2 * 2 * 3 * 2  # settings x seeds x systems x methods x tasks


def _file(tmp_path, text, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The small sweep run serially, every run computed (the reference of the other tests)."""
    tmp = tmp_path_factory.mktemp("serial")
    path = run_sweep(_file(tmp, SMALL), tmp / "out", executor="serial", progress=False,
                     share_runs=False)
    return path


def test_grid_expands_to_the_product_with_dotted_keys_and_explicit_settings(tmp_path):
    sw = load_sweep(_file(tmp_path, SMALL))
    assert [s.id for s in sw.settings] == ["s00", "s01", "s02", "s03"]
    assert sw.columns == ("step_size", "cartpole.gamma")
    assert sw.seeds == (0, 1) and sw.tasks == 2 and sw.systems == ("spring_mass", "cartpole")
    got = [(s.protocol.step_size, s.protocol.settings("cartpole").gamma,
            s.protocol.settings("spring_mass").gamma) for s in sw.settings]
    assert got == [(0.05, 0.9, 0.9), (0.05, 0.99, 0.9), (0.1, 0.9, 0.9), (0.1, 0.99, 0.9)]
    assert len(sw.runs()) == N_RUNS == len(set(sw.runs()))
    # quoted dotted keys mean the same; [[settings]] entries are crossed with the grid
    text = SMALL.replace("cartpole.gamma", '"cartpole.gamma"') + """
[[settings]]
alpha = 0.5
[[settings]]
alpha = 0.7
rho = 0.8
"""
    sw2 = parse_sweep(__import__("tomllib").loads(text))
    assert len(sw2.settings) == 8
    assert sw2.columns == ("alpha", "rho", "step_size", "cartpole.gamma")
    assert {(s.values["alpha"], s.values["rho"]) for s in sw2.settings} == {(0.5, 0.9),
                                                                          (0.7, 0.8)}
    # every setting is what resolve gives for the same layers
    base = Protocol(systems=("spring_mass", "cartpole"), tasks=2, iterations=3, trajectories=5,
                    horizon=12)
    for s in sw2.settings:
        want = base.replace(alpha=s.values["alpha"], rho=s.values["rho"],
                            step_size=s.values["step_size"],
                            **{"cartpole.gamma": s.values["cartpole.gamma"]})
        assert s.protocol.resolved() == want.resolved()


@pytest.mark.parametrize("text, needle", [
    ("[grd]\nalpha = [1]\n", "unknown key 'grd' (did you mean 'grid'?)"),
    ("[grid]\nalpah = [0.5]\n", "grid.alpah: unknown setting (did you mean 'alpha'?)"),
    ("[grid]\nalpha = 0.5\n", "grid.alpha: expected a non-empty list"),
    ("[grid]\nalpha = []\n", "grid.alpha: expected a non-empty list"),
    ("[grid]\nalpha = [0.5, 0.5]\n", "grid.alpha: the value 0.5 is listed twice"),
    ("[grid]\nalpha = [0.5, 2.0]\n", "`alpha` must be a number in (0, 1], got 2.0"),
    ("[grid]\nseed = [0, 1]\n", "grid.seed: `seed` is an axis"),
    ("[grid]\nsystems = [['arm']]\n", "grid.systems: `systems` is an axis"),
    ("[grid]\ncartpole.tasks = [1]\n", "grid.cartpole.tasks: `tasks` is an axis"),
    ("[grid]\ncartpol.gamma = [0.9]\n", "grid.cartpol: a table is only allowed for a system"),
    ("[grid]\n\"cartpol.gamma\" = [0.9]\n", "unknown system 'cartpol' (did you mean"),
    ("[grid]\ncartpole.iterations = [3]\n", "unknown per-system setting 'iterations'"),
    ("[grid]\npreset = ['nope']\n", "unknown preset 'nope'"),
    ("seeds = [0, 0]\n", "`seeds` lists a seed twice"),
    ("seeds = 3\n", "`seeds` must be a non-empty list"),
    ("seeds = [-1]\n", "`seeds` must be a non-empty list of non-negative integers"),
    ("[base]\ngama = 0.9\n", "unknown setting 'gama' (did you mean 'gamma'?)"),
    ("base = 3\n", "`base` must be a table"),
    ("settings = {alpha = 0.5}\n", "`settings` must be an array of tables"),
    ("[[settings]]\nalpha = 0.5\n[[settings]]\nalpha = 0.5\n", "are the same protocol"),
    ("[grid\nalpha = [1]\n", "invalid TOML"),
])
def test_malformed_sweep_files_name_the_bad_key(tmp_path, text, needle):
    path = _file(tmp_path, text)
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    assert needle in str(err.value)
    assert main(["sweep", str(path), "--print-plan"]) == 2


def test_serial_and_loky_sweeps_write_identical_files(tmp_path, serial):
    """loky, sharing the runs the settings have in common, writes the serial bytes."""
    said = []
    path = run_sweep(_file(tmp_path, SMALL), tmp_path / "loky", executor="loky", jobs=2,
                     progress=False, figure=False, log=said.append)
    # cartpole.gamma leaves spring_mass alone: its runs are computed for 2 of the 4 settings
    assert f"; {N_RUNS // 4} of the {N_RUNS} to run repeat another setting's run" in said[-1]
    for name in ("results.csv", "summary.csv", "paired.csv", "summary.md"):
        assert (path.parent / name).read_bytes() == (serial.parent / name).read_bytes(), name
    assert len(_rows(serial)) == 1 + N_RUNS * 3
    # one unit per run instead of one per (setting, seed, system): the same bytes
    path1 = run_sweep(_file(tmp_path, SMALL), tmp_path / "one", executor="serial",
                      runs_per_unit=1, progress=False, figure=False)
    assert path1.read_bytes() == serial.read_bytes()


def test_sweep_rows_are_the_runs_of_reproduce_and_run_one(tmp_path, serial):
    """A setting's rows are those of `reproduce` of its protocol (an independent path)."""
    rows = _rows(serial)
    head = rows[0]
    assert head[:4] == ["setting", "step_size", "cartpole.gamma", "seed"]
    assert "projection_time" not in head  # a wall time: in timings.csv
    mine = [r[4:] for r in rows[1:] if r[0] == "s03" and r[3] == "1"]
    proto = Protocol(systems=("spring_mass", "cartpole"), tasks=2, iterations=3,
                     trajectories=5, horizon=12, step_size=0.1, seed=1,
                     per_system={"cartpole": {"gamma": 0.99}})
    ref = _rows(reproduce(proto, tmp_path / "rep", progress=False))
    j = ref[0].index("projection_time")
    ref = [r[:j] + r[j + 1:] for r in ref]
    assert ref[0] == head[4:]
    assert mine == ref[1:]
    one = run_one(proto, "cartpole", "two_step", 1)
    got = [r for r in rows[1:] if r[0] == "s03" and r[3] == "1" and r[4:7] == [
        "cartpole", "two_step", "1"]]
    assert [float(r[head.index("reward")]) for r in got] == list(one.metrics["reward"])
    timings = _rows(serial.parent / "timings.csv")
    assert len(timings) == len(rows) and timings[0][-1] == "projection_time"


def test_same_seed_means_common_random_numbers(serial):
    """cartpole.gamma does not touch spring_mass: its runs are equal across settings."""
    data = read_sweep_results(serial)
    sel = (data["system"] == "spring_mass") & (data["step_size"] == 0.05)
    a = sel & (data["setting"] == "s00")
    b = sel & (data["setting"] == "s01")
    np.testing.assert_array_equal(data["reward"][a], data["reward"][b])
    c = (data["system"] == "cartpole") & (data["step_size"] == 0.05)
    assert not np.array_equal(data["reward"][c & (data["setting"] == "s00")],
                              data["reward"][c & (data["setting"] == "s01")])
    s0, s1 = a & (data["seed"] == 0), a & (data["seed"] == 1)
    assert not np.array_equal(data["reward"][s0], data["reward"][s1])


def _exact_wilcoxon(d):
    """Two-sided exact signed-rank p-value by enumerating all 2^n sign patterns."""
    ranks = stats.rankdata(np.abs(d))
    obs = ranks[d > 0].sum()
    dist = np.array([sum(r for r, s in zip(ranks, signs, strict=True) if s)
                     for signs in itertools.product((0, 1), repeat=len(d))])
    return min(1.0, 2 * min(np.mean(dist <= obs + 1e-9), np.mean(dist >= obs - 1e-9)))


def test_paired_summary_against_a_direct_computation(serial):
    rows = _rows(serial)
    head = rows[0]
    col = {c: i for i, c in enumerate(head)}
    final = {}
    for r in rows[1:]:
        ident = (r[col["setting"]], r[col["system"]], r[col["method"]], int(r[col["seed"]]),
                 int(r[col["task"]]))
        it = int(r[col["iteration"]])
        if it >= final.get(ident, (-1, 0))[0]:
            final[ident] = (it, float(r[col["reward"]]))
    summary = summarise(read_sweep_results(serial))
    pairs = summary["paired"]
    assert len(pairs) == 4 * 2 * 3  # settings x systems x method pairs
    for p in pairs:
        keys = [(s, t) for s in (0, 1) for t in (0, 1)]
        xa = np.array([final[(p["setting"], p["system"], p["a"], *k)][1] for k in keys])
        xb = np.array([final[(p["setting"], p["system"], p["b"], *k)][1] for k in keys])
        d = xa - xb
        assert p["n"] == 4
        assert p["diff"] == pytest.approx(d.mean(), rel=1e-12, abs=1e-15)
        se = math.sqrt(np.sum((d - d.mean()) ** 2) / 3) / 2
        assert p["se"] == pytest.approx(se, rel=1e-10)
        t = d.mean() / se
        assert p["t"] == pytest.approx(t, rel=1e-9)
        assert p["p_t"] == pytest.approx(2 * stats.t.sf(abs(t), 3), rel=1e-9)
        assert p["p_wilcoxon"] == pytest.approx(_exact_wilcoxon(d), rel=1e-9)
        assert p["a_higher"] == int(np.sum(d > 0))
        assert p["step_size"] in (0.05, 0.1) and p["cartpole.gamma"] in (0.9, 0.99)
    for m in summary["methods"]:
        keys = [(s, t) for s in (0, 1) for t in (0, 1)]
        x = np.array([final[(m["setting"], m["system"], m["method"], *k)][1] for k in keys])
        assert m["mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert m["se"] == pytest.approx(x.std(ddof=1) / 2, rel=1e-10)
    md = (serial.parent / "summary.md").read_text()
    assert "| setting | step_size | cartpole.gamma | system | a | b |" in md
    assert (serial.parent / "sweep.png").stat().st_size > 10_000


class _Crash(Exception):
    pass


def test_interrupted_sweep_resumes_to_the_same_bytes(tmp_path, serial):
    path = _file(tmp_path, SMALL)
    out = tmp_path / "out"

    def crash(run, n):
        if n == 17:
            raise _Crash

    with pytest.raises(_Crash):
        run_sweep(path, out, executor="serial", runs_per_unit=2, progress=False,
                  on_write=crash, figure=False)
    seen = []
    run_sweep(path, out, executor="serial", progress=False, figure=False,
              on_write=lambda run, n: seen.append(run))
    assert len(seen) == N_RUNS - 17 == len(set(seen))
    assert (out / "results.csv").read_bytes() == serial.read_bytes()
    again = []
    run_sweep(path, out, executor="serial", progress=False, figure=False,
              on_write=lambda run, n: again.append(run))
    assert again == []


def test_a_changed_sweep_is_refused_or_merged_never_shrunk(tmp_path, serial):
    out = tmp_path / "out"
    first = _file(tmp_path, SMALL.replace("step_size = [0.05, 0.1]", "step_size = [0.05]"),
                  "a.toml")
    run_sweep(first, out, executor="serial", progress=False, figure=False)
    before = _rows(out / "results.csv")
    second = _file(tmp_path, SMALL.replace("step_size = [0.05, 0.1]", "step_size = [0.1]"),
                   "b.toml")
    with pytest.raises(SweepError) as err:
        run_sweep(second, out, executor="serial", progress=False)
    assert "new settings: s00 (step_size=0.1, cartpole.gamma=0.9)" in str(err.value)
    assert "--merge" in str(err.value)
    assert _rows(out / "results.csv") == before  # untouched
    assert main(["sweep", str(second), "--out", str(out), "--jobs", "1",
                 "--no-progress"]) == 2
    run_sweep(second, out, executor="serial", progress=False, merge=True, figure=False)
    after = _rows(out / "results.csv")
    assert after[0] == before[0]
    assert after[1:len(before)] == before[1:]  # the old settings' rows are kept, in order
    assert len(after) == len(serial.read_text().splitlines())
    # the merged store holds the whole grid, settings numbered in the order they were added
    # (here the one-shot sweep's order): the same file as the one-shot sweep
    assert after == _rows(serial)
    # both sweep files are recorded requests now: re-running either runs nothing
    runs = []
    for f in (first, second):
        run_sweep(f, out, executor="serial", progress=False, figure=False,
                  on_write=lambda run, n: runs.append(run))
    assert runs == []
    assert _rows(out / "results.csv") == after


def test_a_second_sweep_on_the_same_store_is_refused(tmp_path):
    from proxreg_rl.experiment.sweep import _sweep_lock

    out = tmp_path / "out"
    out.mkdir()
    with _sweep_lock(out), pytest.raises(SweepError, match="another `proxreg-rl sweep`"):
        run_sweep(_file(tmp_path, SMALL), out, executor="serial", progress=False)


def test_cli_sweep(tmp_path, capsys, serial):
    path = _file(tmp_path, SMALL)
    out = tmp_path / "cli"
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "Paired comparisons of the final reward" in text and "| s03 |" in text
    assert (out / "results.csv").read_bytes() == serial.read_bytes()
    assert main(["sweep", str(path), "--print-plan"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"4 settings x 2 seeds x 2 systems x 3 methods x 2 tasks = {N_RUNS}")
    assert main(["sweep", str(path), "--executor", "loky", "--scheduler", "local"]) == 2
    assert "--scheduler runs on Dask" in capsys.readouterr().err
    assert main(["sweep", str(path), "--scheduler", "nowhere"]) == 2
    assert "--scheduler must be 'local' or an address" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read the sweep file" in capsys.readouterr().err


def test_every_run_key_of_the_sweep_is_in_the_store(serial):
    data = read_sweep_results(serial)
    got = {(s, int(seed), RunKey(sy, m, int(t))) for s, seed, sy, m, t in zip(
        data["setting"], data["seed"], data["system"], data["method"], data["task"],
        strict=True)}
    assert len(got) == N_RUNS


def test_the_example_sweep_file_parses():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "sweep.toml"
    sw = load_sweep(path)
    assert sw.columns == ("step_size", "k_scale") and sw.seeds == (0, 1, 2)
    assert len(sw.runs()) == 4 * 3 * 6 * 3 * 4


def test_a_merge_of_sweeps_with_different_bases_adds_the_columns_that_tell_them_apart(
        tmp_path):
    out = tmp_path / "out"
    one = SMALL.replace("[grid]\nstep_size = [0.05, 0.1]\ncartpole.gamma = [0.9, 0.99]\n",
                        "[grid]\nstep_size = [0.05]\n").replace("seeds = [0, 1]", "seeds = [0]")
    run_sweep(_file(tmp_path, one, "a.toml"), out, executor="serial", progress=False,
              figure=False)
    two = one.replace("iterations = 3", "iterations = 2")
    run_sweep(_file(tmp_path, two, "b.toml"), out, executor="serial", progress=False,
              figure=False, merge=True)
    rows = _rows(out / "results.csv")
    assert rows[0][:4] == ["setting", "step_size", "iterations", "seed"]
    got = {(r[0], r[2]) for r in rows[1:]}
    assert got == {("s00", "3"), ("s01", "2")}
    assert sum(r[0] == "s01" for r in rows[1:]) == 2 * 3 * 2 * 2  # systems x methods x tasks x it
