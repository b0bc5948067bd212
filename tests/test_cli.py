import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import proxreg
from proxreg.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "sets"
K_BALLS = proxreg.from_json(EXAMPLES / "box_minus_two_balls.json")


@pytest.fixture
def set_file(tmp_path):
    f = tmp_path / "K.json"
    f.write_text(K_BALLS.to_json())
    return f


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, out, err, fragment):
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("proxreg: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err


def test_project_one_point_json(set_file, capsys):
    code, out, err = run(["project", "--set", set_file, "--point", "-0.8,0.3",
                          "--format", "json"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    ref = proxreg.project(K_BALLS, [-0.8, 0.3])
    assert doc["status"] == ref.status.value == "optimal"
    np.testing.assert_allclose(doc["x"], ref.x, atol=1e-9)
    assert doc["distance"] == pytest.approx(ref.distance, abs=1e-9)
    assert doc["lower_bound"] <= doc["distance"] + 1e-12
    assert doc["piece_label"] == K_BALLS.pieces[ref.piece].label
    assert doc["point"] == [-0.8, 0.3]
    assert K_BALLS.contains(np.array(doc["x"]))
    # the tolerances of the certificate: the library's defaults for this set (1e-9 of its scale)
    assert (doc["feas_tol"], doc["abs_gap"]) == (ref.feas_tol, ref.abs_gap)
    assert doc["abs_gap"] == 1e-9 * proxreg.scale_of(K_BALLS)


def test_project_one_point_explicit_abs_gap_is_passed(set_file, capsys):
    code, out, err = run(["project", "--set", set_file, "--point", "-0.8,0.3",
                          "--format", "json", "--abs-gap", "1e-12"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["abs_gap"] == 1e-12
    assert doc["feas_tol"] == 1e-9 * proxreg.scale_of(K_BALLS)


def test_project_one_point_table(set_file, capsys):
    code, out, err = run(["project", "--set", set_file, "--point=-0.8,0.3"], capsys)
    assert code == 0, err
    ref = proxreg.project(K_BALLS, [-0.8, 0.3])
    fields = dict(line.split(None, 1) for line in out.splitlines() if line.strip()
                  and not line.startswith(("lower", "piece", "message")))
    assert fields["status"].startswith("optimal")
    assert float(fields["distance"]) == pytest.approx(ref.distance, rel=1e-9)
    for key in ("status", "distance", "lower bound", "gap", "projection", "piece", "nodes",
                "backend", "tolerances", "time"):
        assert any(line.startswith(key) for line in out.splitlines()), key


def _points_file(tmp_path, header=True):
    P = np.array([[-0.8, 0.3], [1.5, 0.4], [2.9, -2.9], [5.0, 5.0], [-1.0, 0.0]])
    f = tmp_path / "X.csv"
    body = "\n".join(",".join(str(float(v)) for v in p) for p in P)
    text = ("x,y\n" if header else "") + body + "\n"
    f.write_text(text)
    return f, P


@pytest.mark.parametrize("header", [True, False])
def test_project_points_csv_output(tmp_path, set_file, capsys, header):
    pts, P = _points_file(tmp_path, header)
    outfile = tmp_path / "out" / "Y.csv"
    outfile.parent.mkdir()
    code, out, err = run(["project", "--set", set_file, "--points", pts, "--format", "csv",
                          "--output", outfile], capsys)
    assert code == 0, err
    assert out == ""
    rows = list(csv.DictReader(io.StringIO(outfile.read_text())))
    assert len(rows) == len(P)
    assert list(outfile.parent.iterdir()) == [outfile]  # the temp file was replaced
    for row, p in zip(rows, P, strict=True):
        ref = proxreg.project(K_BALLS, p)
        assert row["status"] == ref.status.value
        assert float(row["distance"]) == pytest.approx(ref.distance, abs=1e-8)
        x = np.array([float(row["x_0"]), float(row["x_1"])])
        np.testing.assert_allclose(x, ref.x, atol=1e-7)
        np.testing.assert_allclose([float(row["point_0"]), float(row["point_1"])], p)


def test_project_points_json_and_table(tmp_path, set_file, capsys):
    pts, P = _points_file(tmp_path)
    code, out, err = run(["project", "--set", set_file, "--points", pts, "--format", "json",
                          "--rel-gap", "1e-9", "--max-nodes", "5000"], capsys)
    assert code == 0, err
    docs = [json.loads(line) for line in out.splitlines()]  # JSON lines, one per point
    assert len(docs) == len(P)
    ref = proxreg.project_batch(K_BALLS, P, rel_gap=1e-9, max_nodes=5000)
    np.testing.assert_array_equal([r["x"] for r in docs], ref.x)
    assert [r["point"] for r in docs] == P.tolist()
    code, out, err = run(["project", "--set", set_file, "--points", pts], capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1 + len(P) + 1  # header, rows, summary
    assert lines[-1].startswith(f"{len(P)} points, {len(P)} certified optimal")


def test_output_overwrites_atomically(tmp_path, set_file, capsys):
    target = tmp_path / "r.json"
    target.write_text("old")
    code, _, err = run(["project", "--set", set_file, "--point", "0,0", "--format", "json",
                        "--output", target], capsys)
    assert code == 0, err
    assert json.loads(target.read_text())["status"] == "optimal"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["K.json", "r.json"]


def test_backend_option(set_file, capsys):
    code, out, err = run(["project", "--set", set_file, "--point=-0.8,0.3", "--backend",
                          "clarabel", "--format", "json"], capsys)
    assert code == 0, err
    assert json.loads(out)["backend"] in ("clarabel", "closed-form")


def test_info(set_file, capsys):
    code, out, err = run(["info", "--set", set_file], capsys)
    assert code == 0, err
    assert "dimension    2" in out
    assert f"pieces       {len(K_BALLS.pieces)}" in out
    for pc in K_BALLS.pieces:
        assert pc.label in out and f"kind={pc.kind}" in out


def test_info_union_lists_every_piece(capsys):
    code, out, err = run(["info", "--set", EXAMPLES / "seed_example2.json"], capsys)
    assert code == 0, err
    assert "[0] kind=leaf" in out and "[1] kind=polyhedral" in out


@pytest.mark.parametrize("make_args, fragment", [
    (lambda d, s: ["project", "--set", d / "missing.json", "--point", "1,2"], "no such file"),
    (lambda d, s: ["project", "--set", d / "bad.json", "--point", "1,2"], "invalid JSON"),
    (lambda d, s: ["project", "--set", d / "badset.json", "--point", "1,2"],
     "radius: expected a number >= 0"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2,3"],
     "--point has 3 entries but the set has dimension 2"),
    (lambda d, s: ["project", "--set", s, "--point", "1,nan"], "must be finite"),
    (lambda d, s: ["project", "--set", s, "--point", "1,abc"], "is not a number: 'abc'"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--backend", "nosuch"],
     "unknown backend 'nosuch'"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--rel-gap", "-1"],
     "--rel-gap"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--max-nodes", "0"],
     "--max-nodes"),
    (lambda d, s: ["project", "--set", s], "one of the arguments --point --points is required"),
    (lambda d, s: ["project", "--set", s, "--points", d / "wrongdim.csv"],
     "line 3: expected 2 numbers"),
    (lambda d, s: ["project", "--set", s, "--points", d / "nan.csv"], "must be finite"),
    (lambda d, s: ["project", "--set", s, "--points", d / "missing.csv"], "no such file"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--output", d / "no" / "o.txt"],
     "/no' does not exist"),
    (lambda d, s: ["project", "--set", s, "--points", d / "nan.csv", "--output",
                   d / "no" / "o.txt"], "/no' does not exist"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--output", d], "is a directory"),
    (lambda d, s: ["project", "--set", d, "--point", "1,2"], "is a directory, not a JSON file"),
    (lambda d, s: ["info", "--set", d], "is a directory, not a JSON file"),
    (lambda d, s: ["project", "--set", d / "centre.json", "--point", "1,2"],
     "unknown key(s) 'centre' (did you mean 'center'?)"),
    (lambda d, s: ["project", "--set", s, "--points", d / "empty.csv"], "holds no points"),
    (lambda d, s: ["project", "--set", s, "--points", d / "X.npy"], "shape (3, 3)"),
    (lambda d, s: ["project", "--set", s, "--point", "1,2", "--jobs", "2"],
     "--jobs applies to --points"),
    (lambda d, s: ["project", "--set", s, "--points", d / "nan.csv", "--scheduler", "nowhere"],
     "`scheduler` must be 'local', an address"),
    (lambda d, s: ["project", "--set", s, "--points", d / "nan.csv", "--jobs", "0"], "--jobs"),
    (lambda d, s: ["frobnicate"], "invalid choice"),
])
def test_bad_input(tmp_path, set_file, capsys, make_args, fragment):
    (tmp_path / "bad.json").write_text('{"type": "ball", ')
    (tmp_path / "badset.json").write_text(
        json.dumps({"type": "ball", "center": [0, 0], "radius": -2}))
    (tmp_path / "wrongdim.csv").write_text("x,y\n1,2\n1,2,3\n")
    (tmp_path / "nan.csv").write_text("1,2\nnan,1\n")
    (tmp_path / "empty.csv").write_text("x,y\n# nothing\n\n")
    np.save(tmp_path / "X.npy", np.zeros((3, 3)))
    (tmp_path / "centre.json").write_text(
        json.dumps({"type": "ball", "centre": [0, 0], "radius": 1}))
    code, out, err = run(make_args(tmp_path, set_file), capsys)
    assert_one_line_error(code, out, err, fragment)
    assert not list(tmp_path.glob("*.part"))


def test_bad_set_file_is_named_once(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"type": "ball", ')
    code, out, err = run(["project", "--set", bad, "--point", "1,2"], capsys)
    assert_one_line_error(code, out, err, "invalid JSON")
    assert err.count("bad.json") == 1


EMPTY_SETS = {
    "certified": proxreg.Ball([0, 0], 1) & proxreg.Ball([5, 0], 1),  # EMPTY from the search
    "no pieces": proxreg.Box([-1, -1], [1, 1]) - proxreg.Box([-np.inf] * 2, [np.inf] * 2),
}


@pytest.mark.parametrize("name", list(EMPTY_SETS))
@pytest.mark.parametrize("mode", ["point", "points"])
def test_empty_set_exits_1_with_a_clear_message(tmp_path, capsys, name, mode):
    K = EMPTY_SETS[name]
    f = tmp_path / "E.json"
    f.write_text(K.to_json())
    if name == "certified":
        assert proxreg.project(K, [0.0, 0.0]).status is proxreg.Status.EMPTY
    else:
        assert len(K.pieces) == 0
    pts = tmp_path / "X.csv"
    pts.write_text("1,2\n3,4\n")
    target = tmp_path / "out.csv"
    src = ["--point", "1,2"] if mode == "point" else ["--points", pts]
    code, out, err = run(["project", "--set", f, *src, "--format", "csv", "--output", target],
                         capsys)
    assert code == 1
    assert out == ""
    assert err.strip().splitlines() == [err.strip()]
    assert err.startswith("proxreg: the set is empty") and "nothing to project onto" in err
    assert "infeasibility certificate" not in err
    assert not target.exists() and not list(tmp_path.glob("*.part"))


def test_info_says_an_empty_normal_form(tmp_path, capsys):
    f = tmp_path / "E.json"
    f.write_text(EMPTY_SETS["no pieces"].to_json())
    code, out, err = run(["info", "--set", f], capsys)
    assert code == 0, err
    assert "pieces       0  (the set is empty)" in out


def test_csv_backend_column_is_per_row(tmp_path, set_file, capsys):
    pts, P = _points_file(tmp_path)
    code, out, err = run(["project", "--set", set_file, "--points", pts, "--format", "csv"],
                         capsys)
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO(out)))
    for row, p in zip(rows, P, strict=True):
        assert row["backend"] == proxreg.project(K_BALLS, p).backend
    # (the active-set engine answers this set of balls and a box by closed forms only)
    assert {row["backend"] for row in rows} <= {"closed-form", "daqp"}


def test_npy_and_stdin_points(tmp_path, set_file, capsys, monkeypatch):
    _, P = _points_file(tmp_path)
    np.save(tmp_path / "X.npy", P)
    code, out_npy, err = run(["project", "--set", set_file, "--points", tmp_path / "X.npy",
                              "--format", "csv"], capsys)
    assert code == 0, err
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n".join(f"{a!r},{b!r}" for a, b in P.tolist())))
    code, out_stdin, err = run(["project", "--set", set_file, "--points", "-", "--format",
                                "csv"], capsys)
    assert code == 0, err
    assert out_npy == out_stdin
    rows = list(csv.DictReader(io.StringIO(out_npy)))
    ref = proxreg.project_batch(K_BALLS, P)
    assert [float(r["distance"]) for r in rows] == ref.distance.tolist()
    assert [[float(r["point_0"]), float(r["point_1"])] for r in rows] == P.tolist()


def test_cli_defaults_are_the_library_defaults():
    from proxreg.cli import DEFAULT_BACKEND, DEFAULTS
    from proxreg.project import DEFAULTS as LIB

    for key, value in DEFAULTS.items():
        assert LIB[key] == value, key
    from proxreg.backends import DEFAULT_BACKEND as LIB_BACKEND

    assert DEFAULT_BACKEND == LIB_BACKEND


def test_progress_bar_only_when_asked_or_on_a_terminal(tmp_path, set_file):
    pts, P = _points_file(tmp_path)
    base = [sys.executable, "-m", "proxreg", "project", "--set", str(set_file), "--points",
            str(pts), "--format", "csv", "--output", str(tmp_path / "o.csv")]
    quiet = subprocess.run(base, capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and quiet.stderr == ""  # stderr is a pipe: no bar
    loud = subprocess.run(base + ["--progress"], capture_output=True, text=True, timeout=120)
    assert loud.returncode == 0, loud.stderr
    assert f"{len(P)}/{len(P)}" in loud.stderr and "pt" in loud.stderr
    assert (tmp_path / "o.csv").read_text().count("\n") == len(P) + 1


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["project", "--help"]])
def test_light_commands_import_no_numerical_package(args):
    code = ("import sys, runpy; sys.argv = ['proxreg', *sys.argv[1:]]\n"
            "try:\n    runpy.run_module('proxreg', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "heavy = [m for m in ('numpy', 'scipy', 'cvxpy', 'clarabel', 'osqp', 'daqp', "
            "'matplotlib', 'joblib', 'tqdm') if m in sys.modules]\n"
            "print('HEAVY', heavy, file=sys.stderr)")
    res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         timeout=120)
    assert "HEAVY []" in res.stderr, res.stderr


def test_import_proxreg_is_light_and_complete():
    code = ("import sys, proxreg\n"
            "assert not [m for m in ('numpy', 'scipy', 'cvxpy', 'matplotlib', 'clarabel', "
            "'osqp') if m in sys.modules], sorted(sys.modules)\n"
            "import proxreg.project\n"
            "assert callable(proxreg.project) and proxreg.project.__module__ == 'proxreg.project'\n"
            "missing = [n for n in proxreg.__all__ if not hasattr(proxreg, n)]\n"
            "assert not missing, missing\n"
            "ns = {}\nexec('from proxreg import *', ns)\n"
            "assert set(proxreg.__all__) <= set(ns)\n"
            "print('ok')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_help_in_process(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "proxreg project" in out
    assert main(["project", "--help"]) == 0
    out = capsys.readouterr().out
    for opt in ("--set", "--point", "--points", "--format", "--output", "--backend",
                "--rel-gap", "--abs-gap", "--max-nodes", "--time-limit"):
        assert opt in out


def test_python_m_proxreg_help():
    res = subprocess.run([sys.executable, "-m", "proxreg", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("usage: proxreg")
    assert "examples:" in res.stdout
