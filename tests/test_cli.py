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


def test_project_one_point_table(set_file, capsys):
    code, out, err = run(["project", "--set", set_file, "--point=-0.8,0.3"], capsys)
    assert code == 0, err
    ref = proxreg.project(K_BALLS, [-0.8, 0.3])
    fields = dict(line.split(None, 1) for line in out.splitlines() if line.strip()
                  and not line.startswith(("lower", "piece", "message")))
    assert fields["status"].startswith("optimal")
    assert float(fields["distance"]) == pytest.approx(ref.distance, rel=1e-9)
    for key in ("status", "distance", "lower bound", "gap", "projection", "piece", "nodes",
                "backend", "time"):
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
    doc = json.loads(out)
    assert len(doc["results"]) == len(P)
    ref = proxreg.project_batch(K_BALLS, P)
    np.testing.assert_allclose([r["x"] for r in doc["results"]], ref.x, atol=1e-7)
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
     "directory does not exist"),
    (lambda d, s: ["frobnicate"], "invalid choice"),
])
def test_bad_input(tmp_path, set_file, capsys, make_args, fragment):
    (tmp_path / "bad.json").write_text('{"type": "ball", ')
    (tmp_path / "badset.json").write_text(
        json.dumps({"type": "ball", "center": [0, 0], "radius": -2}))
    (tmp_path / "wrongdim.csv").write_text("x,y\n1,2\n1,2,3\n")
    (tmp_path / "nan.csv").write_text("1,2\nnan,1\n")
    code, out, err = run(make_args(tmp_path, set_file), capsys)
    assert_one_line_error(code, out, err, fragment)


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
