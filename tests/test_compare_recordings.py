"""`compare` of recordings: zero for a run with itself, the right parameter differences,
a common grid for different sample rates."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gyroviz.core.simulate import simulate
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, compare, load

TAU_END = 1.2e4


def record(out, name, preset="paper", spp=32, tau_end=TAU_END):
    params = get_preset(preset).params
    with Recorder(out, name, params=params, preset=preset,
                  solver={"tau_end": tau_end, "samples_per_period": spp, "rtol": 1e-10, "atol": 1e-14}) as recorder:
        recorder.finish(simulate(params, tau_end, samples_per_period=spp, callback=recorder.on_samples))
    return recorder.path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    return {"paper": record(out, "paper"), "small": record(out, "small", "paper-small-damping"),
            "beating": record(out, "beating", "beating"), "fine": record(out, "fine", spp=40)}


def test_a_run_compared_with_itself_has_no_differences(files):
    a = load(files["paper"])
    c = compare(a, load(files["paper"]))
    assert c.identical and c.param_diff == [] and c.interpolated == ""
    assert c.max_dphi == 0.0 and c.max_dtheta == 0.0 and c.d_a1 == 0.0 and c.d_a2 == 0.0
    assert len(c.tau) == len(a.run)
    for key in ("d_settle_phi", "d_settle_theta"):  # 0, or nan when the run has not settled
        v = getattr(c, key)
        assert v == 0.0 or math.isnan(v)


def test_two_presets_give_the_right_parameter_differences(files):
    a, b = load(files["paper"]), load(files["small"])
    c = compare(a, b)
    assert c.param_diff == [("c1", 3.98e-5, 2.2e-5), ("c2", 3.98e-5, 2.2e-5)]
    beat = compare(a, load(files["beating"]))
    assert [n for n, _, _ in beat.param_diff] == ["f0", "c1", "c2", "phi0"]
    assert dict((n, vb) for n, _, vb in beat.param_diff) == {"f0": 0.0, "c1": 4e-6, "c2": 4e-6, "phi0": 5e-3}
    # the summary figures are the differences of independently computed quantities
    assert c.max_dphi == float(np.max(np.abs(b.run.phi - a.run.phi)))
    ssa, ssb = a.run.steady_state(periods=200), b.run.steady_state(periods=200)
    assert c.d_a1 == ssb.a1 - ssa.a1 and c.d_a2 == ssb.a2 - ssa.a2
    assert not c.identical


def test_different_grids_are_compared_on_the_coarser_one(files):
    """32 and 40 samples per period of the same run. The integrator's steps do not depend on
    the output grid, so at the shared points (every 4th coarse sample) the runs agree exactly
    and elsewhere the difference is the cubic Hermite interpolation error of the finer run,
    at most h^4/384 max|d4phi/dtau4| ~ h^4 p^4 a1 / 384 with h its spacing."""
    a, b = load(files["paper"]), load(files["fine"])
    c = compare(a, b)
    assert c.interpolated == "B" and len(c.tau) == len(a.run)
    np.testing.assert_array_equal(c.phi_a, a.run.phi)
    shared = np.arange(0, len(a.run), 4)
    np.testing.assert_array_equal(c.phi_b[shared], b.run.phi[::5][: len(shared)])
    h = b.params.drive_period / 40
    bound = h**4 / 384 * np.max(np.abs(a.run.phi)) * a.params.p**4
    assert 0 < c.max_dphi <= bound
    assert c.max_dphi > 0.05 * bound  # the estimate is tight, so the interpolation really ran
    assert [n for n, _, _ in c.param_diff] == ["samples_per_period"]


def test_compare_cli_json(files):
    out = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["paper"]), str(files["small"]),
                          "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert {d["name"] for d in s["params_differ"]} == {"c1", "c2"} and s["identical"] is False
    assert s["max_abs_dphi"] > 0 and "d_a1" in s and "d_settle_tau_theta" in s
    same = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["paper"]), str(files["paper"]),
                           "--no-view"], capture_output=True, text=True)
    assert same.returncode == 0 and "identical" in same.stdout and "max |Δphi|   = 0 rad" in same.stdout


def test_compare_view_names_every_series_of_both_runs(files, tmp_path):
    """Each series of both runs, the energy parts included, is named with its run's label."""
    from rerun.chunk import RrdReader

    rrd = tmp_path / "cmp.rrd"
    out = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["paper"]), str(files["small"]),
                          "--save", str(rrd)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    names = {}
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        rb = chunk.to_record_batch()
        col = next((c for c in rb.schema.names if c.endswith("SeriesLines:names")), None)
        if chunk.is_static and col is not None:
            names.setdefault(str(chunk.entity_path), set()).add(rb.column(col).to_pylist()[0][0])
    # one style per series (a second static write would lose to the first in the viewer if
    # its chunk arrived earlier), named with the run's label
    from gyroviz.viewer import entities as E

    for label in ("A", "B"):
        for path in E.SERIES:
            if "residual" not in path:
                assert names[f"/runs/{label}/{path}"] == {f"{E.SERIES[path][0]} {label}"}, path
        for path in E.ENVELOPES:
            assert names[f"/runs/{label}/{path}"] == {f"{E.ENVELOPES[path][0]} (slow flow {label})"}, path
