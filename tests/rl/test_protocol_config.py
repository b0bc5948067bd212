"""The protocol configuration (presets, TOML, overrides), the run store's rules, the executors."""

import csv
import json

import numpy as np
import pytest

from proxreg_rl import systems
from proxreg_rl.cli import main
from proxreg_rl.experiment import (
    PRESETS,
    SYSTEM_FIELDS,
    Protocol,
    ProtocolError,
    RunKey,
    make_executor,
    parse_assignment,
    plan_units,
    reproduce,
    resolve,
    run_batch,
    run_one,
)

SMALL = dict(systems=("spring_mass", "cartpole"), tasks=2, iterations=3, trajectories=5,
             horizon=10)


def _rows(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    j = rows[0].index("projection_time")  # a wall time: the only column that varies
    return [r[:j] + r[j + 1:] for r in rows]


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_resolve_and_round_trip_through_toml(name):
    p = resolve(name)
    assert isinstance(p, Protocol)
    text = p.to_toml(header="test")
    q = Protocol.from_toml(text)
    assert q == p and q.resolved() == p.resolved()
    for s in systems.NAMES:
        assert q.settings(s) == p.settings(s)


def test_legacy_preset_is_the_field_defaults():
    assert resolve("legacy-2026") == Protocol()


def test_overrides_take_effect_in_layers(tmp_path):
    f = tmp_path / "a.toml"
    f.write_text('gamma = 0.95\nstep_size = 0.2\n[cartpole]\ngamma = 0.99\n')
    p = resolve("legacy-2026", files=[f])
    assert p.settings("cartpole").gamma == 0.99 and p.settings("arm").gamma == 0.95
    assert p.settings("arm").step_size == 0.2
    # a later flat key drops the earlier per-system values of that key ...
    q = resolve("legacy-2026", files=[f], overrides={"gamma": 0.9})
    assert {q.settings(s).gamma for s in systems.NAMES} == {0.9}
    # ... and a dotted key changes one system only
    r = resolve("legacy-2026", files=[f], overrides={"arm.step_size": 0.05})
    assert r.settings("arm").step_size == 0.05 and r.settings("cartpole").step_size == 0.2
    assert p.replace(gamma=0.8).settings("cartpole").gamma == 0.8


def test_every_system_field_can_be_overridden_per_system():
    base = Protocol()
    for field in SYSTEM_FIELDS:
        value = getattr(base, field)
        if isinstance(value, bool):
            new = not value
        elif isinstance(value, (int, float)):
            new = value / 2 if isinstance(value, float) else value + 1
        else:
            new = "raw" if field == "step" else value
        p = resolve("legacy-2026", overrides={f"bicycle.{field}": new})
        assert getattr(p.settings("bicycle"), field) == new
        assert getattr(p.settings("arm"), field) == value


@pytest.mark.parametrize(("text", "key", "value"), [
    ("gamma=0.99", "gamma", 0.99), ("cartpole.step_size=5e-2", "cartpole.step_size", 0.05),
    ("safeguard=false", "safeguard", False), ("systems=spring_mass,arm", "systems",
                                              "spring_mass,arm"),
    ("step=raw", "step", "raw"), ("tasks=3", "tasks", 3)])
def test_parse_assignment(text, key, value):
    assert parse_assignment(text) == (key, value)


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"preset": "papr"}, "unknown preset 'papr'"),
    ({"overrides": {"gama": 0.9}}, "did you mean 'gamma'"),
    ({"overrides": {"cartpol.gamma": 0.9}}, "did you mean 'cartpole'"),
    ({"overrides": {"gamma": "high"}}, "`gamma` must be a number in [0, 1]"),
    ({"overrides": {"arm.tasks": 3}}, "unknown setting 'arm.tasks'"),
    ({"overrides": {"tasks": 2.5}}, "`tasks` must be a positive integer"),
])
def test_bad_configuration_names_the_setting(kwargs, needle):
    with pytest.raises(ProtocolError) as info:
        resolve(**kwargs)
    assert needle in str(info.value)


def test_overrides_change_the_results_and_the_store_refuses_them(tmp_path, capsys):
    p = Protocol(**SMALL)
    a = run_one(p, "spring_mass", "mann", 1)
    b = run_one(p.replace(gamma=0.5), "spring_mass", "mann", 1)
    c = run_one(p.replace(**{"cartpole.gamma": 0.5}), "spring_mass", "mann", 1)
    assert not np.array_equal(a.metrics["reward"][1:], b.metrics["reward"][1:])
    np.testing.assert_array_equal(a.metrics["reward"], c.metrics["reward"])
    out = tmp_path / "s"
    argv = ["reproduce", "--preset", "legacy-2026", "--systems", "spring_mass", "--tasks", "1",
            "--iterations", "2", "--trajectories", "4", "--horizon", "5", "--jobs", "1",
            "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    assert main([*argv, "--set", "spring_mass.gamma=0.95"]) == 2
    err = capsys.readouterr().err
    assert "system.spring_mass.gamma: store has 0.9, requested 0.95" in err
    assert err.count("\n") == 1
    # the store's config.toml reproduces its configuration
    assert main(["reproduce", "--config", str(out / "config.toml"), "--jobs", "1",
                 "--no-progress", "--out", str(out)]) == 0


def test_run_one_is_bitwise_the_batched_run():
    p = Protocol(**SMALL)
    keys = [RunKey("cartpole", m, t) for m in p.methods for t in range(2)]
    batch = run_batch(p, keys)
    for r in batch[::2]:
        one = run_one(p, *r.key.__dict__.values())
        for c in one.metrics:
            if c != "projection_time":
                np.testing.assert_array_equal(one.metrics[c], r.metrics[c], err_msg=c)


def test_serial_and_joblib_executors_give_identical_results(tmp_path):
    p = Protocol(**SMALL)
    ref = _rows(reproduce(p, tmp_path / "serial", executor="serial", progress=False))
    for name, per_unit in (("loky", 1), ("threading", 4), ("loky", None)):
        path = reproduce(p, tmp_path / f"{name}{per_unit}", executor=name, jobs=2,
                         runs_per_unit=per_unit, progress=False)
        assert _rows(path) == ref, (name, per_unit)
    assert len(ref) == 1 + 2 * 3 * 2 * 3


def test_executor_names():
    assert make_executor("auto", 1).name == "serial"
    assert make_executor("auto", 2).name == "loky"
    with pytest.raises(ProtocolError, match="unknown executor 'ray'"):
        make_executor("ray", 2)


def test_plan_units_covers_every_run_once():
    keys = [RunKey(s, m, t) for s in ("arm", "spring_mass") for m in ("mann", "pnac")
            for t in range(5)]
    for size in (None, 1, 3, 100):
        units = plan_units(keys, size)
        flat = [k for u in units for k in u]
        assert sorted(flat) == sorted(keys) and len(flat) == len(set(flat))
        assert all(len({k.system for k in u}) == 1 for u in units)
        if size is not None:
            assert max(len(u) for u in units) <= size


def test_the_store_never_shrinks(tmp_path, capsys):
    out = tmp_path / "s"
    base = ["reproduce", "--preset", "legacy-2026", "--tasks", "2", "--iterations", "2",
            "--trajectories", "4", "--horizon", "5", "--jobs", "1", "--no-progress",
            "--out", str(out)]
    assert main([*base, "--systems", "spring_mass,arm"]) == 0
    full = _rows(out / "results.csv")
    png = (out / "figure3.png").stat().st_size
    capsys.readouterr()
    assert main([*base, "--systems", "arm", "--methods", "pnac", "--tasks", "1"]) == 0
    err = capsys.readouterr().err
    assert "results.csv holds all 12 runs of the store" in err
    assert _rows(out / "results.csv") == full
    assert abs((out / "figure3.png").stat().st_size - png) < png // 5
    # a larger selection adds to it
    assert main([*base, "--systems", "spring_mass,arm", "--tasks", "3"]) == 0
    rows = _rows(out / "results.csv")
    assert len(rows) == 1 + 2 * 3 * 3 * 2
    assert set(map(tuple, full)) <= set(map(tuple, rows))
    cfg = json.loads((out / "protocol.json").read_text())
    assert "systems" not in cfg and cfg["system"]["arm"]["gamma"] == 0.9


def test_print_config_round_trips(tmp_path, capsys):
    assert main(["reproduce", "--preset", "legacy-2026", "--set", "cartpole.gamma=0.99",
                 "--iterations", "7", "--print-config"]) == 0
    text = capsys.readouterr().out
    p = Protocol.from_toml(text)
    assert p.iterations == 7 and p.settings("cartpole").gamma == 0.99
    f = tmp_path / "c.toml"
    f.write_text(text)
    assert main(["reproduce", "--config", str(f), "--print-config"]) == 0
    assert capsys.readouterr().out == text


def test_renamed_backend_option_is_a_clear_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--backend", "loky"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--backend was renamed --executor" in err and err.count("\n") == 1


def test_plot_formats_follow_the_suffix(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["reproduce", "--preset", "legacy-2026", "--systems", "spring_mass", "--tasks", "1",
                 "--iterations", "2",
                 "--trajectories", "4", "--horizon", "5", "--jobs", "1", "--no-progress",
                 "--out", str(out)]) == 0
    results = str(out / "results.csv")
    pdf = tmp_path / "new" / "deeper" / "f.pdf"
    capsys.readouterr()
    assert main(["plot", "--results", results, "--out", str(pdf)]) == 0
    assert "created the folder" in capsys.readouterr().err
    assert pdf.read_bytes()[:5] == b"%PDF-"
    svg = tmp_path / "f.svg"
    assert main(["plot", "--results", results, "--out", str(svg)]) == 0
    assert b"<svg" in svg.read_bytes()[:2000]
    png = tmp_path / "f.PNG"
    assert main(["plot", "--results", results, "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", "--results", results, "--out", str(tmp_path / "f.jpgx")]) == 2
    err = capsys.readouterr().err
    assert "unknown figure format '.jpgx'" in err and ".pdf" in err
    assert not (tmp_path / "f.jpgx").exists()
