"""`gyroviz response` and `gyroviz sweep` on the command line."""

import csv
import json

import numpy as np

from gyroviz.cli import main


def test_response_json_shape(capsys):
    assert main(["response", "--preset", "paper-small-damping", "--points", "61", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"points", "folds"} <= set(out)
    assert all(set(p) == {"sigma", "a1", "a2", "phase_lag1", "phase_lag2", "stable", "growth", "branch"}
               for p in out["points"])
    assert len({p["sigma"] for p in out["points"]}) == 61
    assert len(out["points"]) > 61  # multi-valued somewhere
    assert len(out["folds"]) == 4 and all(set(f) == {"sigma", "a1", "a2"} for f in out["folds"])


def test_response_single_sigma_and_csv(tmp_path, capsys):
    path = tmp_path / "r.csv"
    assert main(["response", "--sigma", "0", "--csv", str(path)]) == 0
    assert "the response is unique" in capsys.readouterr().out
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 1 and float(rows[0]["sigma"]) == 0.0 and rows[0]["stable"] == "1"
    assert not list(tmp_path.glob("*.part"))


def test_response_errors_are_one_line(capsys):
    assert main(["response", "--points", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--points" in err[0]
    assert main(["response", "--sigma", "0", "--csv", "/nonexistent/dir/x.csv"]) == 2
    assert "does not exist" in capsys.readouterr().err

    # one detuning or a range, not both; a range has two points at least
    for argv, says in ((["--sigma", "0", "--points", "5"], "--sigma with --points"),
                       (["--sigma", "1e-5", "--sigma-min", "-1e-4"], "--sigma with --sigma-min"),
                       (["--points", "1"], "at least 2"), (["--sigma-max", "inf"], "--sigma-max inf"),
                       (["--sigma-min", "2e-4", "--sigma-max", "1e-4"], "below the maximum")):
        assert main(["response", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0] and "not allowed" in err[0], argv
    assert main(["sweep", "--sigma", "0", "--points", "3"]) == 2
    assert "not both" in capsys.readouterr().err


def test_sweep_json(capsys):
    assert main(["sweep", "--preset", "paper-large-damping", "--points", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    pts = out["points"]
    assert len(pts) == 10 and {p["direction"] for p in pts} == {"up", "down"}
    assert {"sigma", "a1", "a2", "phase_lag1", "phase_lag2", "settled"} <= set(pts[0])


def test_negative_detunings_need_no_equals_sign(capsys):
    # argparse < 3.14 takes "-1e-4" for an option unless told otherwise
    assert main(["response", "--preset", "paper-small-damping", "--sigma-min", "-1.2e-4", "--sigma-max",
                 "-1E-4", "--points", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(sorted({p["sigma"] for p in out["points"]}), [-1.2e-4, -1.1e-4, -1e-4], rtol=1e-12)
    assert main(["sweep", "--sigma", "-.5e-4", "--direction", "up", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["points"][0]["sigma"] == -5e-5


def test_response_inside_the_multivalued_range_says_so(capsys):
    # one sigma with three states has no fold of its own, yet the response is multi-valued
    assert main(["response", "--preset", "paper-small-damping", "--sigma", "-1e-4"]) == 0
    out = capsys.readouterr().out
    assert "multi-valued for sigma in [" in out and "(up to 3 states here)" in out
    # between the fold and the Hopf point no steady state is stable
    assert main(["response", "--preset", "paper-small-damping", "--sigma", "-6e-5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["points"]) == 1 and not out["points"][0]["stable"] and out["multivalued"][0] < -1.3e-4
    assert main(["response", "--preset", "paper-small-damping", "--sigma", "-6e-5"]) == 0
    assert "no stable steady state at 1 sigma" in capsys.readouterr().out
