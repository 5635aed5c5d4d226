"""The amplitude/phase results (Curve, Branches, Sweep, Envelope, HarmonicEnvelope): records,
to_dict and plot against the objects' own arrays, and Psi (phase lag) kept apart from psi."""

import json

import numpy as np
import pytest

from gyroviz import preset, simulate
from gyroviz.core.response import frequency_response
from gyroviz.core.results import AmplitudePhase
from gyroviz.core.slowflow import slow_flow
from gyroviz.core.study import CLASSES
from gyroviz.core.sweep import sweep

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
from matplotlib.figure import Figure

P = preset("paper-small-damping")
SIGMA = np.linspace(-3e-4, 1e-4, 21)


@pytest.fixture(scope="module")
def results():
    branches = frequency_response(P, SIGMA, backbone=False)
    return {
        "Branches": branches,
        "Curve": max(branches.curves, key=lambda c: len(c.sigma)),
        "Sweep": sweep(P, SIGMA, "up"),
        "Envelope": slow_flow(P, 2e5),
        "HarmonicEnvelope": simulate(preset("paper"), 3000.0).envelope(),
    }


NAMES = ("Branches", "Curve", "Sweep", "Envelope", "HarmonicEnvelope")


@pytest.mark.parametrize("name", NAMES)
def test_records_are_the_arrays_point_by_point_with_phase_lags_spelled_out(results, name):
    r = results[name]
    assert isinstance(r, AmplitudePhase) and type(r).__name__ == name
    rows = r.records()
    assert len(rows) == len(r) == len(r.a1) > 1
    for i in (0, len(rows) // 2, len(rows) - 1):
        row = rows[i]
        assert "psi1" not in row and "Psi1" not in row
        assert row["a1"] == r.a1[i] and row["a2"] == r.a2[i]
        assert row["phase_lag1"] == r.Psi1[i] and row["phase_lag2"] == r.Psi2[i]
        columns = {k: v for k, v in row.items() if k not in ("class", "a1_range", "a2_range")}  # Sweep's extras
        assert all(type(v) in (float, int, bool, str) for v in columns.values())
    x = "tau" if "Envelope" in name else "sigma"
    np.testing.assert_array_equal([row[x] for row in rows], getattr(r, x))


def test_the_envelope_records_hold_both_phases_apart(results):
    e = results["Envelope"]
    rows = e.records()
    tau = np.array([row["tau"] for row in rows])
    lag = np.array([row["phase_lag1"] for row in rows])
    phase = np.array([row["phase1"] for row in rows])
    # psi_1 = sigma tau - Psi_1 (eq. 25); the two differ but by the detuned carrier
    np.testing.assert_allclose(phase, P.sigma * tau - lag, rtol=0, atol=1e-12)
    assert np.ptp(phase - lag) > 1.0


def test_sweep_records_carry_the_direction_class_and_ranges(results):
    sw = results["Sweep"]
    rows = sw.records()
    assert {row["direction"] for row in rows} == {"up"}
    assert [row["a1_range"] for row in rows] == sw.a1_range.tolist()
    assert all(row["class"] is None or row["class"] in CLASSES for row in rows)


@pytest.mark.parametrize("name", NAMES)
def test_to_dict_is_json_and_holds_the_columns_and_settings(results, name):
    r = results[name]
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["kind"] == name
    np.testing.assert_array_equal(d["a1"], r.a1)
    np.testing.assert_array_equal(d["phase_lag2"], r.Psi2)
    for setting in type(r).SETTINGS:
        assert setting in d
    if hasattr(r, "params"):
        assert d["params"] == r.params.to_dict()


def test_to_dict_writes_nan_as_null():
    from gyroviz.core.steady import HarmonicEnvelope

    h = HarmonicEnvelope(np.array([0.0, 1.0]), np.array([np.nan, 2.0]), np.zeros(2), np.zeros(2), np.zeros(2))
    assert h.to_dict()["a1"] == [None, 2.0]


@pytest.mark.parametrize("name", NAMES)
def test_plot_draws_a1_and_a2_on_the_given_axes(results, name):
    r = results[name]
    ax = Figure().add_subplot()
    assert r.plot(ax) is ax
    x = np.asarray(r.tau if "Envelope" in name else r.sigma)
    drawn = [ln.get_xydata() for ln in ax.lines]
    if name == "Branches":  # stable states as dots, unstable ones as crosses
        stable = np.asarray(r.stable)
        expect = [(x[stable], r.a1[stable]), (x[~stable], r.a1[~stable]),
                  (x[stable], r.a2[stable]), (x[~stable], r.a2[~stable])]
    else:
        expect = [(x, r.a1), (x, r.a2)]
    assert len(drawn) == len(expect)
    for xy, (ex, ey) in zip(drawn, expect):
        np.testing.assert_array_equal(xy[:, 0], ex)
        np.testing.assert_array_equal(xy[:, 1], ey)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a1 (φ, drive)", "a2 (θ, sense)"]


def test_plot_without_axes_makes_a_figure(results):
    import matplotlib.pyplot as plt

    ax = results["Envelope"].plot()
    try:
        assert ax.get_xlabel() == "τ" and len(ax.lines) == 2
    finally:
        plt.close(ax.figure)


def test_the_old_psi_names_of_the_envelope_warn_and_give_the_phase(results):
    e = results["Envelope"]
    with pytest.warns(DeprecationWarning, match="use Envelope.phase1"):
        np.testing.assert_array_equal(e.psi1, e.phase1)
    with pytest.warns(DeprecationWarning, match="use Envelope.phase2"):
        np.testing.assert_array_equal(e.psi2, e.phase2)
