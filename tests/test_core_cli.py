"""Parameter sources, validation and the `simulate`/`presets` commands, run as a user would."""

import json

import pytest

from gyroviz import Device, ParameterError, Params
from gyroviz.config import resolve_params
from gyroviz.presets import PRESETS, preset


def test_paper_preset_has_the_section_5_values():
    p = preset("paper")
    assert (p.omega_z, p.f0, p.c1, p.c2, p.alpha1, p.alpha2) == (6.64e-5, 4.37e-7, 3.98e-5, 3.98e-5, 1, 1)
    assert (p.j1, p.j2, p.j3, p.j4, p.w, p.sigma) == (-1.6e-16, -1, 1, 0, 1, 0)
    assert p.y0.tolist() == [0, 0, 0, 0]
    assert preset("paper-small-damping").c1 == 2.2e-5 and preset("paper-large-damping").c2 == 4.0e-5
    assert 2 * 3.14159 * 1e3 < p.omega1 < 2 * 3.1416 * 1e4  # a few kHz


def test_device_to_params_follows_eq_8():
    d = Device(Ix=2.0, Iy=3.0, Iz=4.5, Jx=1.0, Jy=2.5, Jz=3.0, k11=12.0, k12=0.6, k21=10.0, k22=0.5,
               C1=0.03, C2=0.02, M0=0.001, P=2.1, Omega_z=0.01)
    p = d.to_params()
    w1 = 2.0  # sqrt(12 / 3)
    assert d.omega1 == pytest.approx(w1)
    assert p.c1 == pytest.approx(0.03 / (3 * w1)) and p.c2 == pytest.approx(0.02 / (2.5 * w1))
    assert p.alpha2 == pytest.approx(0.5 / (2.5 * w1**2)) and p.f0 == pytest.approx(0.001 / (3 * w1**2))
    assert (p.j1, p.j2, p.j3, p.j4) == pytest.approx(((4.5 + 3 - 3 - 2.5) / 3, (3 - 1 - 2.5) / 3, 0.2, 4 / 3))
    assert p.w == pytest.approx((10 / 2.5) ** 0.5 / w1) and p.sigma == pytest.approx(2.1 / w1 - 1)
    assert p.mu == pytest.approx(2.5 / 3)  # Jy / I0 = j4/2 - j2


def test_preset_then_file_then_sets(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("c1 = 1e-5\nc2 = 2e-5\n")
    p = resolve_params("paper-small-damping", f, ["c2=3e-5"])
    assert (p.c1, p.c2, p.f0) == (1e-5, 3e-5, 4.37e-7)


@pytest.mark.parametrize("sets, message", [
    (["foo=1"], "unknown parameter 'foo'"),
    (["c1=abc"], "c1='abc' is not a number"),
    (["f0=nan"], "f0='nan' is not finite"),
    (["c2=-1e-5"], "c2=-1e-05 is not allowed: damping must be >= 0"),
    (["w=0"], "w=0.0 is not allowed"),
    (["sigma=-1"], "sigma=-1.0 is not allowed"),
    (["c1"], "is not KEY=VALUE"),
])
def test_bad_parameters_are_refused_with_the_key_and_value(sets, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace("+", r"\+")):
        resolve_params("paper", None, sets)


def test_bad_config_files_are_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("c1 = \n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        resolve_params("paper", bad)
    bad.write_text('c1 = "x"\n')
    with pytest.raises(ParameterError, match="not a number"):
        resolve_params("paper", bad)
    with pytest.raises(ParameterError, match="does not exist"):
        resolve_params("paper", tmp_path / "missing.toml")
    with pytest.raises(ParameterError, match="unknown preset 'nope'"):
        resolve_params("nope")


def test_params_refuse_non_numbers_directly():
    with pytest.raises(ParameterError, match="not a number"):
        Params(c1="1")
    with pytest.raises(ParameterError, match="j2"):
        Params(j2=1.0)  # Jy/I0 = j4/2 - j2 would be negative
    with pytest.raises(ParameterError, match=r"j3=1.0 is not allowed with j2=-1.0, j4=0.4.*j3 = 0.8333"):
        Params(j4=0.4)  # no rigid plate has these ratios
    assert Params(j4=0.4, j3=1 - 0.4 / 2.4).rigid_j3 == pytest.approx(1 - 0.4 / 2.4)


def test_simulate_json_reports_the_steady_state_and_solver_statistics(cli):
    out = cli("simulate", "--set", "c1=0.02", "--set", "c2=0.02", "--tau-end", "3000", "--json", check_rc=0)
    s = json.loads(out.stdout)
    for key in ("a1", "a2", "psi1", "psi2", "settle_tau_phi", "settle_tau_theta", "steps", "nfev",
                "elapsed_s", "params"):
        assert key in s
    assert s["params"]["c1"] == 0.02
    assert 0 < s["settle_tau_phi"] < 3000 and s["nfev"] > 12 * s["steps"]
    # linear estimate of a1 at resonance with strong damping: f0 / c1 scaled by the coupling
    assert 0.5 * 4.37e-7 / 0.02 < s["a1"] < 1.5 * 4.37e-7 / 0.02


def test_simulate_human_summary_and_presets_listing(cli):
    out = cli("simulate", "--tau-end", "2000", check_rc=0).stdout
    assert "a1 =" in out and "RHS evaluations" in out
    listing = cli("presets", "--json", check_rc=0).stdout
    assert set(json.loads(listing)) == set(PRESETS)


@pytest.mark.parametrize("args, rc, message", [
    (["simulate", "--tau-end", "-5"], 2, "tau_end=-5.0 is not allowed"),
    (["simulate", "--set", "w=-1"], 2, "w=-1.0 is not allowed"),
    (["simulate", "--preset", "nope"], 2, "unknown preset 'nope'"),
    (["simulate", "--rtol", "0"], 2, "rtol=0.0 is not allowed"),
    (["simulate", "--samples-per-period", "2"], 2, "samples_per_period=2 is not allowed"),
    (["simulate", "--set", "f0=0.3", "--tau-end", "1000"], 1, "escaped over the softening barrier"),
])
def test_cli_errors_are_one_line_without_traceback(args, rc, message, cli):
    proc = cli(*args)   # in this process: any exception would fail the test, as a traceback would
    assert proc.returncode == rc
    assert message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_a_parameter_given_as_an_option_points_to_set(cli):
    proc = cli("simulate", "--c1", "2e-5")
    assert proc.returncode == 2 and "usage: gyroviz simulate" in proc.stderr
    assert "parameters are set with --set c1=VALUE" in proc.stderr


def test_a_run_shorter_than_one_period_has_no_steady_state_fit(cli):
    s = json.loads(cli("simulate", "--tau-end", "1", "--json", check_rc=0).stdout)
    assert s["a1"] is None and s["fit_periods"] == 0 and s["samples"] == 6


def test_an_initial_angle_past_the_barrier_is_named(cli):
    proc = cli("simulate", "--set", "phi0=2")
    assert proc.returncode == 1 and "the initial angle phi0=2 is already past the barrier top" in proc.stderr


@pytest.mark.slow
def test_a_run_stopped_on_its_overshoot_says_it_has_not_settled(cli, paper_steady):
    """tau = 5e4 ends near the drive's overshoot peak (a1 ~ 0.0048; the steady a1 is 0.0032)."""
    s = json.loads(cli("simulate", "--tau-end", "5e4", "--json", check_rc=0).stdout)
    assert s["settled_phi"] is False and s["settled_theta"] is False
    assert s["settle_tau_phi"] is None and s["drift_phi"] > 0.01
    # the same parameters run to steady state: a1 differs from the unsettled fit by far more than 1 %
    ss = paper_steady.steady_state()
    assert ss.settled and abs(s["a1"] / ss.a1 - 1) > 0.3
    text = cli("simulate", "--tau-end", "5e4", check_rc=0).stdout
    assert "NOT a steady state yet" in text and text.count("NOT settled") == 2 and "settled since" not in text


@pytest.mark.slow
def test_simulate_with_a_params_file_names_it_and_sizes_the_run_to_its_damping(tmp_path, gyroviz_cli):
    out = tmp_path / "device.toml"
    gyroviz_cli("device", "--params-out", str(out), check_rc=0)
    s = json.loads(gyroviz_cli("simulate", "--config", str(out), "--json", check_rc=0).stdout)
    c = min(s["params"]["c1"], s["params"]["c2"])
    assert s["tau_end"] == pytest.approx(20 / c, rel=1e-4)       # ten damping times, not the paper's 4e5
    assert s["settled_phi"] and s["settled_theta"]
    text = gyroviz_cli("simulate", "--config", str(out), "--tau-end", "3000", check_rc=0).stdout
    assert text.startswith(f"gyroviz simulate: config {out}, ") and "preset" not in text.splitlines()[0]


@pytest.mark.slow
def test_j1_of_the_paper_is_round_off_that_changes_nothing(cli):
    """j1 = -1.6e-16 (Sec. 5) against j1 = 0: bit-identical motion, as the presets listing says."""
    from gyroviz import simulate
    for model in ("cubic", "exact"):
        a = simulate(preset("paper"), 3000.0, model=model)
        b = simulate(preset("paper").replace(j1=0.0), 3000.0, model=model)
        assert (a.phi == b.phi).all() and (a.theta == b.theta).all(), model
    assert "round-off" in cli("presets", check_rc=0).stdout


def test_an_error_in_a_real_process_is_one_line_and_its_exit_code(gyroviz_cli):
    proc = gyroviz_cli("simulate", "--set", "w=-1")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == proc.stderr.strip().splitlines()[0] and "w=-1.0 is not allowed" in proc.stderr
