"""`compare` of two or more recordings: zero for a run with itself, envelope differences against
the slow flow, phase-aligned pointwise differences only at a shared drive frequency, every run
in its own colour in the saved viewer file."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gyroviz.core.comparison import common_grid, compare_runs
from gyroviz.core.simulate import simulate
from gyroviz.core.slowflow import slow_flow
from gyroviz.errors import ParameterError
from gyroviz.presets import get_preset
from gyroviz.recording import Recorder, load
from gyroviz.recording.comparison import compare

TAU_END = 1.2e4


def record(out, name, preset="paper", spp=32, tau_end=TAU_END, **changes):
    params = dataclasses.replace(get_preset(preset).params, **changes)
    with Recorder(out, name, params=params, preset=preset,
                  solver={"tau_end": tau_end, "samples_per_period": spp, "rtol": 1e-10, "atol": 1e-14}) as recorder:
        run = simulate(params, tau_end, samples_per_period=spp, callback=recorder.on_samples)
        recorder.finish(run, slow_flow(params, float(run.tau[-1])))
    return recorder.path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    return {"paper": record(out, "paper"), "small": record(out, "small", "paper-small-damping"),
            "beating": record(out, "beating", "beating"), "fine": record(out, "fine", spp=40),
            "s1": record(out, "s1", "paper-small-damping", spp=16, sigma=-1e-4),
            "s2": record(out, "s2", "paper-small-damping", spp=16, sigma=0.0),
            "s3": record(out, "s3", "paper-small-damping", spp=16, sigma=1e-4)}


def test_a_run_compared_with_itself_has_no_differences(files):
    a = load(files["paper"])
    c = compare(a, load(files["paper"]))
    d = c.differences[0]
    assert c.identical and d.params_differ == [] and c.labels == ("A", "B")
    assert np.all(d.d_a1 == 0) and np.all(d.d_a2 == 0) and d.d_steady_a1 == 0.0 and d.d_steady_a2 == 0.0
    assert d.pointwise is not None and d.pointwise.shift_Psi1 == 0.0
    assert d.pointwise.max_abs_dphi == 0.0 and len(d.pointwise.tau) == len(a.run)
    for v in (d.d_settle_tau_phi, d.d_settle_tau_theta):  # 0, or nan when the run has not settled
        assert v == 0.0 or math.isnan(v)


def test_two_presets_give_the_right_parameter_differences(files):
    a, b = load(files["paper"]), load(files["small"])
    d = compare(a, b).differences[0]
    assert d.params_differ == [("c1", 3.98e-5, 2.2e-5), ("c2", 3.98e-5, 2.2e-5)]
    beat = compare(a, load(files["beating"])).differences[0]
    assert [n for n, _, _ in beat.params_differ] == ["f0", "c1", "c2", "phi0"]
    assert {n: vb for n, _, vb in beat.params_differ} == {"f0": 0.0, "c1": 4e-6, "c2": 4e-6, "phi0": 5e-3}
    ssa, ssb = a.run.end_state(), b.run.end_state()
    assert d.d_steady_a1 == ssb.a1 - ssa.a1 and d.d_steady_a2 == ssb.a2 - ssa.a2


def test_envelope_differences_follow_the_slow_flow_of_a_known_sigma_change():
    """The runs' own harmonic envelopes (no slow flow given) differenced on the common grid agree
    with two slow flows differenced by hand: the full model and the slow flow agree to O(eps)."""
    p = get_preset("paper-small-damping").params
    tau_end = 3e4
    pa, pb = dataclasses.replace(p, sigma=-1e-4), dataclasses.replace(p, sigma=0.0)
    ra, rb = simulate(pa, tau_end, samples_per_period=16), simulate(pb, tau_end, samples_per_period=16)
    d = compare_runs([ra, rb]).differences[0]
    grid = compare_runs([ra, rb]).envelope_tau
    sa, sb = slow_flow(pa, tau_end), slow_flow(pb, tau_end)
    want1 = np.interp(grid, sb.tau, sb.a1) - np.interp(grid, sa.tau, sa.a1)
    want2 = np.interp(grid, sb.tau, sb.a2) - np.interp(grid, sa.tau, sa.a2)
    scale1, scale2 = np.max(np.abs(want1)), np.max(np.abs(want2))
    assert scale1 > 1e-4 and scale2 > 1e-4  # the change is visible
    assert np.max(np.abs(d.d_a1 - want1)) < 0.05 * scale1
    assert np.max(np.abs(d.d_a2 - want2)) < 0.05 * scale2
    # with the slow flows given, the difference is theirs exactly on the grid
    c_sf = compare_runs([ra, rb], [sa, sb])
    g = c_sf.envelope_tau
    assert g[0] == 0.0 and np.allclose(np.diff(g), max(pa.drive_period, pb.drive_period))  # the slower drive
    by_hand = np.interp(g, sb.tau, sb.a1) - np.interp(g, sa.tau, sa.a1)
    np.testing.assert_allclose(c_sf.differences[0].d_a1, by_hand, rtol=0, atol=1e-15)
    assert "drive frequencies differ" in d.pointwise_note and d.pointwise is None


def test_phase_aligned_difference_is_small_for_a_tiny_damping_change():
    """sigma = -1e-4, c x 1.01: the steady phase moves by ~2e-3 rad, the amplitude by ~1e-4
    relative. Unaligned, |phi_B - phi_A| at the end is ~a1 dPsi1; aligned, about |da1|."""
    p = dataclasses.replace(get_preset("paper").params, sigma=-1e-4)
    q = dataclasses.replace(p, c1=p.c1 * 1.01, c2=p.c2 * 1.01)
    ra, rb = simulate(p, 2e5, samples_per_period=16), simulate(q, 2e5, samples_per_period=16)
    d = compare_runs([ra, rb]).differences[0]
    pw = d.pointwise
    assert pw is not None and "shifted" in d.pointwise_note
    last = ra.tau >= ra.tau[-1] - 200 * p.drive_period
    raw_end = float(np.max(np.abs(rb.phi - ra.phi)[last]))  # same grid: the raw difference by hand
    ends = pw.end_figures()
    assert ends["end_raw_max_abs_dphi"] == raw_end
    ssa, ssb = ra.end_state(), rb.end_state()
    assert pw.shift_Psi1 == pytest.approx(ssb.Psi1 - ssa.Psi1, rel=0.02)
    assert ends["end_max_abs_dphi"] < 0.1 * raw_end
    assert ends["end_max_abs_dphi"] < 2 * abs(ssb.a1 - ssa.a1) + 1e-8


def test_different_grids_are_compared_on_the_coarser_one(files):
    """32 and 40 samples per period of the same run: at the shared points the runs agree exactly,
    elsewhere the difference is the cubic Hermite error of the finer run, at most
    h^4/384 max|d4phi/dtau4| ~ h^4 p^4 a1 / 384."""
    a, b = load(files["paper"]), load(files["fine"])
    tau, ca, cb, which = common_grid(a.run, b.run)
    assert which == "B" and len(tau) == len(a.run)
    np.testing.assert_array_equal(ca[0], a.run.phi)
    shared = np.arange(0, len(a.run), 4)
    np.testing.assert_array_equal(cb[0][shared], b.run.phi[::5][: len(shared)])
    h = b.params.drive_period / 40
    bound = h**4 / 384 * np.max(np.abs(a.run.phi)) * a.params.p**4
    err = float(np.max(np.abs(cb[0] - ca[0])))
    assert 0.05 * bound < err <= bound
    d = compare(a, b).differences[0]
    assert [n for n, _, _ in d.params_differ] == ["samples_per_period"]
    assert d.pointwise is not None and d.pointwise.max_abs_dphi <= 2 * bound


def test_compare_needs_two_runs(files):
    with pytest.raises(ParameterError, match="at least 2"):
        compare(load(files["paper"]))
    out = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["paper"]), "--no-view"],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 2 and "two or more" in out.stderr and "Traceback" not in out.stderr


def test_compare_cli_json_of_three_runs(files):
    out = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["s1"]), str(files["s2"]),
                          str(files["s3"]), "--json"], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["reference"] == "A" and [r["label"] for r in s["runs"]] == ["A", "B", "C"]
    assert [d["label"] for d in s["differences"]] == ["B", "C"]
    c = compare(*(load(files[k]) for k in ("s1", "s2", "s3")))
    for d, want in zip(s["differences"], c.differences):
        assert d["against"] == "A" and [p["name"] for p in d["params_differ"]] == ["sigma"]
        assert d["envelope"]["max_d_a1"] == want.max_d_a1 and d["steady"]["d_a2"] == want.d_steady_a2
        assert {"max_d_a2", "end_d_a1", "rms_d_a1"} <= set(d["envelope"])
        assert {"d_tau_phi", "d_s_theta"} <= set(d["settling"])
        assert d["pointwise"] is None and "drive frequencies differ" in d["pointwise_note"]
    assert s["identical"] is False
    same = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["paper"]), str(files["paper"]),
                           "--json"], capture_output=True, text=True, check=False)
    t = json.loads(same.stdout)
    assert t["identical"] is True and t["differences"][0]["pointwise"]["max_abs_dphi"] == 0.0
    text = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["s1"]), str(files["s2"]),
                           "--no-view"], capture_output=True, text=True, check=False).stdout
    assert "differences are against the first (A)" in text and "pointwise Δphi left out" in text


def _series_colors(rrd):
    from rerun.chunk import RrdReader

    colors = {}
    for chunk in RrdReader(rrd).store().stream().to_chunks():
        rb = chunk.to_record_batch()
        col = next((c for c in rb.schema.names if c.endswith("SeriesLines:colors")), None)
        if chunk.is_static and col is not None:
            colors.setdefault(str(chunk.entity_path), set()).update(rb.column(col).to_pylist()[0])
    return colors


def test_every_run_has_its_own_colour_in_every_series(files, tmp_path):
    """Read the saved viewer file back: each run's series are in its hue (bands translucent), and
    no series of one run shares a colour with the same series of another."""
    from gyroviz.viewer import entities as E
    from gyroviz.viewer.compare import BAND_ALPHA, RUN_COLORS

    rrd = tmp_path / "cmp.rrd"
    out = subprocess.run([sys.executable, "-m", "gyroviz", "compare", str(files["s1"]), str(files["s2"]),
                          str(files["s3"]), "--save", str(rrd)], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    colors = _series_colors(rrd)

    def rgba(c, alpha=255):
        return (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | alpha

    labels = ("A", "B", "C")
    for i, label in enumerate(labels):
        hue = RUN_COLORS[i]
        assert colors[f"/runs/{label}/{E.PHI}/phi"] == {rgba(hue, BAND_ALPHA)}
        assert colors[f"/runs/{label}/{E.THETA}/theta"] == {rgba(hue, BAND_ALPHA)}
        assert colors[f"/runs/{label}/{E.ENERGY}/drive"] == {rgba(hue)}
        assert colors[f"/vs/envelope/{label}/a1"] == {rgba(hue)} == colors[f"/vs/amplitude/{label}/a2"]
        # Rerun draws a plot's series in entity-path order: the envelopes come after every band
        assert f"/vs/envelope/{label}/a1" > max(p for p in colors if p.startswith("/runs/"))
        if i:
            assert colors[f"/vs/diff/{label}/d_a1"] == {rgba(hue)}
    run_paths = {p.split("/", 3)[3] for p in colors if p.startswith("/runs/")}
    assert {f"{E.PHI}/phi", f"{E.ENERGY_PARTS}/pot_sense", f"{E.PHI}/envelope"} <= run_paths
    for path in run_paths:
        per_run = [frozenset(colors[f"/runs/{label}/{path}"]) for label in labels]
        assert len(set(per_run)) == 3, path
        for a in range(3):
            for b in range(a + 1, 3):
                assert not per_run[a] & per_run[b], path
