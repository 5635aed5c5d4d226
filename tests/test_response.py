"""Frequency response: completeness, closed forms (32)-(33), stability, folds, the full model."""

import numpy as np
import pytest

from gyroviz import preset, simulate
from gyroviz.core import modulation as mod
from gyroviz.core.continuation import Problem, newton
from gyroviz.core.response import frequency_response
from gyroviz.core.slowflow import settle
from gyroviz.errors import ParameterError

SIGMA = np.linspace(-3e-4, 3e-4, 401)


def general(j4=0.5, j2=-1.0, **kw):
    return preset("paper-small-damping").replace(j4=j4, j2=j2, j3=1 - j4 / (j4 - 2 * j2), **kw)


@pytest.fixture(scope="module")
def small():
    return frequency_response(preset("paper-small-damping"), SIGMA)


@pytest.fixture(scope="module")
def large():
    return frequency_response(preset("paper-large-damping"), SIGMA)


def closed_forms(p, b):
    """Relative residuals of the paper's (32) (with w2 -> omega_z, E17) and (33)."""
    a1, a2, s = b.a1, b.a2, b.sigma
    al1, al2, c1, c2, wz, f0 = p.alpha1, p.alpha2, p.c1, p.c2, p.omega_z, p.f0
    t32 = [9 * a2**6 * al2**2, 48 * a2**4 * al2 * s, a2**2 * (16 * c2**2 + 64 * s**2), -16 * a1**2 * wz**2]
    t33 = [9 * a1**8 * al1**2, 48 * a1**6 * al1 * s,
           2 * a1**4 * (8 * c1**2 - 9 * a2**4 * al1 * al2 - 24 * a2**2 * al1 * s + 32 * s**2),
           -16 * a1**2 * a2**2 * (s * (3 * a2**2 * al2 + 8 * s) - 2 * c1 * c2),
           a2**4 * (16 * c2**2 + (3 * a2**2 * al2 + 8 * s) ** 2), -16 * a1**2 * f0**2]
    return [np.abs(sum(t)) / sum(np.abs(x) for x in t) for t in (t32, t33)]


@pytest.mark.parametrize("name", ["paper-small-damping", "paper-large-damping"])
def test_states_satisfy_closed_forms_32_33(name, small, large):
    b = small if name == "paper-small-damping" else large
    r32, r33 = closed_forms(b.params, b)
    assert r32.max() < 1e-9 and r33.max() < 1e-9


def test_compact_form_of_33_is_the_paper_33():
    # docs/equations.md §5 rewrites (33) as [3 al1 a1^4 + 8 s a1^2 - 8 s a2^2 - 3 al2 a2^4]^2 + 16 (c1 a1^2 + c2 a2^2)^2 = 16 f0^2 a1^2
    rng = np.random.default_rng(2)
    a1, a2 = rng.uniform(1e-3, 2e-2, (2, 50))
    s, (c1, c2), (al1, al2) = rng.uniform(-3e-4, 3e-4, 50), rng.uniform(1e-5, 5e-5, (2, 50)), rng.uniform(0.5, 2, (2, 50))
    f0 = 4e-7
    paper = (9 * a1**8 * al1**2 + 48 * a1**6 * al1 * s + 2 * a1**4 * (8 * c1**2 - 9 * a2**4 * al1 * al2 - 24 * a2**2 * al1 * s
             + 32 * s**2) - 16 * a1**2 * a2**2 * (s * (3 * a2**2 * al2 + 8 * s) - 2 * c1 * c2)
             + a2**4 * (16 * c2**2 + (3 * a2**2 * al2 + 8 * s) ** 2) - 16 * a1**2 * f0**2)
    compact = ((3 * al1 * a1**4 + 8 * s * a1**2 - 8 * s * a2**2 - 3 * al2 * a2**4) ** 2
               + 16 * (c1 * a1**2 + c2 * a2**2) ** 2 - 16 * f0**2 * a1**2)
    assert np.allclose(paper, compact, rtol=1e-10, atol=1e-12 * np.abs(paper).max())


def test_continuation_agrees_with_polynomial(small):
    c = frequency_response(small.params, SIGMA, method="continuation")
    assert small.method == "polynomial" and c.method == "continuation"
    assert np.array_equal(small.count()[1], c.count()[1])
    assert np.allclose(c.a1, small.a1, rtol=1e-9) and np.allclose(c.a2, small.a2, rtol=1e-9)
    assert np.allclose(c.folds, small.folds, rtol=1e-8)


def test_uniqueness_at_large_damping(large):
    sig, counts = large.count()
    assert len(sig) == len(SIGMA) and np.all(counts == 1)
    assert len(large.folds) == 0 and large.multivalued() is None and large.stable.all()


def test_folds_bracket_the_multivalued_range(small):
    sig, counts = small.count()
    lo, hi = small.multivalued()
    assert counts.max() == 3
    assert np.all((sig[counts > 1] > lo) & (sig[counts > 1] < hi))
    assert np.all(counts[(sig < lo) | (sig > hi)] == 1)
    # the range is a property of the response, not of the sigma asked for
    one = frequency_response(small.params, [-1e-4], backbone=False)
    assert len(one) == 3 and len(one.folds) == 0 and np.allclose(one.multivalued(), (lo, hi), rtol=1e-9)
    # at each fold two states are born or die: the count changes by 2 across it
    for s_f in small.folds[:, 0]:
        eps = 1e-6 * abs(s_f) + 1e-10
        n = [len(frequency_response(small.params, [s], backbone=False)) for s in (s_f - eps, s_f + eps)]
        assert abs(n[0] - n[1]) == 2
    # and the fold is a double root: the Jacobian is singular there
    P = Problem.make(small.params)
    for c in small.curves:
        for i in c.fold:
            x = mod.from_polar(c.a1[i], c.a2[i], c.Psi1[i], c.Psi2[i])
            sv = np.linalg.svd(mod.jacobian(x, P.q(c.sigma[i])), compute_uv=False)
            assert sv[-1] < 1e-6 * sv[0]


def test_stability_agrees_with_perturbed_slow_flow(small):
    P = Problem.make(small.params)
    rng = np.random.default_rng(5)
    for s in (-1.2e-4, -6e-5, 0.0):
        sel = small.sigma == s
        for a1, a2, P1, P2, stable in zip(small.a1[sel], small.a2[sel], small.Psi1[sel], small.Psi2[sel],
                                          small.stable[sel]):
            x = mod.from_polar(a1, a2, P1, P2)
            d = rng.normal(size=4)
            d *= 1e-4 * np.linalg.norm(x) / np.linalg.norm(d)
            y = settle(P.q(s), x + d, 1.2e6)
            grew = np.linalg.norm(y - x) / np.linalg.norm(d)
            assert (grew < 0.1) if stable else (grew > 10)


def test_general_j_states_are_all_found():
    p = general()
    b = frequency_response(p, SIGMA[::8])
    assert b.method == "continuation"
    P = Problem.make(p)
    x = mod.from_polar(b.a1, b.a2, b.Psi1, b.Psi2)
    assert np.abs(mod.field_real(x, P.q(b.sigma))).max() < 1e-12 * p.f0
    # a dense multi-start at a few sigma finds nothing that the continuation missed
    mags = np.geomspace(0.02, 10, 7) * P.a_s
    ph = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    m1, m2, p1, p2 = (v.ravel() for v in np.meshgrid(mags, mags, ph, ph, indexing="ij"))
    starts = np.stack([m1 * np.cos(p1), m1 * np.sin(p1), m2 * np.cos(p2), m2 * np.sin(p2)], axis=-1)
    for s in b.sigma[::10]:
        found, ok = newton(P, starts, np.full(len(starts), s), iters=80)
        known = mod.from_polar(*(v[b.sigma == s] for v in (b.a1, b.a2, b.Psi1, b.Psi2)))
        d = np.linalg.norm(found[ok][:, None, :] - known[None, :, :], axis=-1).min(axis=1)
        assert d.max() < 1e-8 * P.a_s


def test_backbone_closed_form():
    # Sec. 5 case, alpha1 = alpha2: the free modes have a1 = a2 = a, sigma = -+wz/2 - 3/8 alpha a^2
    b = frequency_response(preset("paper"), [0.0])
    bb = b.backbone
    for m, sign in ((0, -1), (1, +1)):
        sel = bb.mode == m
        a = bb.a1[sel]
        assert np.allclose(bb.a2[sel], a, rtol=1e-8)
        assert np.allclose(bb.sigma[sel], sign * preset("paper").omega_z / 2 - 3 / 8 * a**2, rtol=1e-8, atol=1e-14)


def test_bad_arguments():
    with pytest.raises(ParameterError, match="sigma=nan is not allowed"):
        frequency_response(preset("paper"), [np.nan])
    with pytest.raises(ParameterError, match="method='polynomial' is not allowed with j4=0.5"):
        frequency_response(general(), [0.0], method="polynomial")
    with pytest.raises(ParameterError, match="f0=0.0 is not allowed"):
        frequency_response(preset("paper").replace(f0=0.0), [0.0])


def test_results_have_short_reprs(small):
    """A person can read them: sizes and ranges, not 100,000 characters of arrays."""
    text = repr(small)
    assert text.startswith("Branches(sigma=[") and len(text) < 1500
    assert f"[{len(small.sigma)}: " in text and f"{int(small.stable.sum())}/{len(small)} True" in text


# ---- the full equations of motion land on the predicted stable branches --------------------

def _initial(b, i):
    """Initial conditions (eq. 11) on steady state i of b, at its sigma: phi = a cos(p tau - Psi)."""
    p = 1 + b.sigma[i]
    return dict(phi0=b.a1[i] * np.cos(b.Psi1[i]), dphi0=p * b.a1[i] * np.sin(b.Psi1[i]),
                theta0=b.a2[i] * np.cos(b.Psi2[i]), dtheta0=p * b.a2[i] * np.sin(b.Psi2[i]))


def _landing(params, b, sigma, start, tau_end):
    run = simulate(params.replace(sigma=sigma, **start), tau_end, rtol=1e-8, samples_per_period=8)
    ss = run.steady_state(periods=200)
    sel = np.flatnonzero(b.sigma == sigma)
    d = np.hypot(b.a1[sel] - ss.a1, b.a2[sel] - ss.a2) / np.hypot(b.a1[sel], b.a2[sel])
    k = int(np.argmin(d))
    return sel[k], d[k], np.sort(d)


@pytest.mark.slow
@pytest.mark.parametrize("name,sigma", [("paper-small-damping", -1.2e-4), ("paper-small-damping", 0.0),
                                        ("paper-large-damping", -5e-5), ("paper-large-damping", 3e-5)])
def test_full_model_lands_on_a_predicted_stable_branch(name, sigma):
    params = preset(name)
    b = frequency_response(params, [sigma], backbone=False)
    stable = np.flatnonzero(b.stable)
    # from rest
    i, d, ds = _landing(params, b, sigma, {}, 6.5e5)
    assert b.stable[i] and d < 5e-3 and (len(ds) == 1 or ds[1] > 20 * d)
    # from near another stable state (or, if the response is unique, from far off it)
    others = [j for j in stable if j != i]
    j = others[0] if others else i
    start = {k: v * (1.05 if others else 2.5) for k, v in _initial(b, j).items()}
    i2, d2, ds2 = _landing(params, b, sigma, start, 4.0e5 if others else 6.5e5)
    assert i2 == j and d2 < 5e-3 and (len(ds2) == 1 or ds2[1] > 20 * d2)
    if others:
        assert len(stable) == 2  # two stable states coexist, and the full model holds either


def test_full_model_prefers_corrected_j4_terms():
    # with j4 != 0 the corrected modulation equations predict the cubic model; the printed
    # (26)-(27) do not (E13-E15)
    p = general(j4=0.8, j2=-0.7).replace(c1=4e-5, c2=4e-5)
    run = simulate(p, 5.0e5, rtol=1e-8, samples_per_period=8)
    ss = run.steady_state(periods=200)
    errs = {}
    for eq in ("corrected", "paper"):
        b = frequency_response(p, [0.0], equations=eq, backbone=False)
        errs[eq] = np.min(np.hypot(b.a1 - ss.a1, b.a2 - ss.a2)) / np.hypot(ss.a1, ss.a2)
    assert errs["corrected"] < 3e-3 and errs["paper"] > 5 * errs["corrected"]


@pytest.mark.slow
def test_no_stable_state_past_the_hopf_points_and_the_full_model_beats(small):
    # at c = 2.2e-5, sigma = -6e-5 the only steady state is unstable (a complex pair, Hopf):
    # the full equations never settle there, while at c = 4.0e-5 they do
    s = -6e-5
    b = frequency_response(small.params, [s], backbone=False)
    assert len(b) == 1 and not b.stable[0]
    assert len(small.hopf) == 2 and np.any((small.hopf[:, 0] < s)) and np.any(small.hopf[:, 0] > s)
    for name, modulated in (("paper-small-damping", True), ("paper-large-damping", False)):
        run = simulate(preset(name).replace(sigma=s), 8e5, rtol=1e-8, samples_per_period=8)
        env = run.envelope()
        late = env.a1[env.tau > 4e5]
        spread = (late.max() - late.min()) / late.mean()
        assert (spread > 0.1) if modulated else (spread < 0.01)


def test_continuation_finds_a_disconnected_curve():
    # without sense damping a second curve, not connected to the main one, appears; the
    # multi-start seeds must find it (the polynomial roots are the independent reference)
    p = preset("paper-small-damping").replace(c2=0.0)
    poly = frequency_response(p, SIGMA, backbone=False)
    cont = frequency_response(p, SIGMA, method="continuation", backbone=False)
    assert len(poly.curves) >= 2 and len(cont.curves) == len(poly.curves)
    assert np.array_equal(poly.count()[1], cont.count()[1])
    assert np.allclose(poly.a1, cont.a1, rtol=1e-8) and np.all(poly.branch >= 0)
