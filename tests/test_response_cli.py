"""`gyroviz response` and `gyroviz sweep` on the command line."""

import csv
import json

from gyroviz.cli import main


def test_response_json_shape(capsys):
    assert main(["response", "--preset", "paper-small-damping", "--points", "61", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"points", "folds"} <= set(out)
    assert all(set(p) == {"sigma", "a1", "a2", "psi1", "psi2", "stable"} for p in out["points"])
    assert len({p["sigma"] for p in out["points"]}) == 61
    assert len(out["points"]) > 61  # multi-valued somewhere
    assert len(out["folds"]) == 4 and all(set(f) == {"sigma", "a1", "a2"} for f in out["folds"])


def test_response_single_sigma_and_csv(tmp_path, capsys):
    path = tmp_path / "r.csv"
    assert main(["response", "--sigma", "0", "--csv", str(path)]) == 0
    assert "unique response" in capsys.readouterr().out
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 1 and float(rows[0]["sigma"]) == 0.0 and rows[0]["stable"] == "1"
    assert not list(tmp_path.glob("*.part"))


def test_response_errors_are_one_line(capsys):
    assert main(["response", "--points", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--points" in err[0]
    assert main(["response", "--sigma", "0", "--csv", "/nonexistent/dir/x.csv"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_sweep_json(capsys):
    assert main(["sweep", "--preset", "paper-large-damping", "--points", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    pts = out["points"]
    assert len(pts) == 10 and {p["direction"] for p in pts} == {"up", "down"}
    assert {"sigma", "a1", "a2", "psi1", "psi2", "settled"} <= set(pts[0])
