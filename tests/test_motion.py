"""The 3D device: the strobe timeline, and bodies that never pass through each other.

The .rrd is read back with rerun.chunk.RrdReader; the clearance check here uses the logged
mesh vertices and quaternions with gyroviz.core.kinematics, not gyroviz.geometry.clearance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader

from gyroviz.core.kinematics import quat_to_matrix
from gyroviz.core.simulate import simulate
from gyroviz.core.strobe import advance_for, hermite, strobe, strobe_instants
from gyroviz.errors import ParameterError
from gyroviz.geometry import Geometry
from gyroviz.geometry.clearance import max_factor
from gyroviz.presets import get_preset
from gyroviz.viewer import entities as E
from gyroviz.viewer import log_run
from gyroviz.viewer.body_meshes import device_meshes
from gyroviz.viewer.motion import TIMELINE_STROBE

TAU_END = 3000.0


# strobe sampling: closed forms ---------------------------------------------------------------

def test_hermite_is_fourth_order_on_a_sine():
    errors = []
    for h in (0.2, 0.1):
        tau = np.arange(0.0, 20.0 + h / 2, h)
        at = tau[:-1] + 0.37 * h
        err = np.max(np.abs(hermite(tau, np.sin(tau), np.cos(tau), at) - np.sin(at)))
        assert err <= h ** 4 / 384 * 1.0001  # the Hermite remainder bound, max |sin''''| = 1
        errors.append(err)
    assert 12 < errors[0] / errors[1] < 20  # halving h divides the error by ~16


def test_one_instant_in_every_drive_period():
    T = 2 * math.pi / 1.0003
    tau, k = strobe_instants(0.0, 1000.5 * T, T, 0.0123)  # period 1000: its instant at 0.3 T
    assert np.array_equal(k, np.arange(1001)) and np.all(np.diff(tau) > 0)
    assert np.array_equal(np.floor(tau / T).astype(int), k)  # instant k lies in period k
    with pytest.raises(ParameterError, match=r"advance=1.5 is not allowed"):
        strobe_instants(0.0, 10.0, T, 1.5)
    with pytest.raises(ParameterError, match="must stay below half the drive frequency"):
        advance_for(2000.0, 3000.0)


def test_the_carrier_appears_at_the_apparent_rate():
    p, omega1, hz = 1.0002, 2 * math.pi * 3000.0, 2.0
    T = 2 * math.pi / p
    tau = np.arange(0.0, 4000.0 * T, T / 32)
    s = strobe(tau, np.cos(p * tau), -p * np.sin(p * tau), np.sin(p * tau), p * np.cos(p * tau),
               drive_period=T, omega1=omega1, apparent_hz=hz)
    t = s.tau / omega1
    # phi = cos(p tau) seen once per period at a sliding instant: cos(2 pi hz t) up to the slide
    assert s.apparent_hz == pytest.approx(hz)
    assert np.max(np.abs(s.phi - np.cos(2 * math.pi * s.advance * s.period))) < 1e-5
    assert np.max(np.abs(s.phi - np.cos(2 * math.pi * hz * t))) < 2 * math.pi * hz * T / omega1 + 1e-5


# the logged recording ------------------------------------------------------------------------

def _read(path):
    out: dict = {}
    for ch in RrdReader(path).store().stream():
        kind = "static" if ch.is_static else "temporal"
        out.setdefault(ch.entity_path, {"static": [], "temporal": []})[kind].append(ch.to_record_batch())
    return out


def _table(batches, timeline: str):
    import pyarrow as pa

    t = pa.concat_tables([pa.Table.from_batches([b]) for b in batches if timeline in b.schema.names])
    return t.take(np.argsort(t.column(timeline).cast("int64").to_numpy(), kind="stable"))


def _quats(batches, timeline: str) -> tuple[np.ndarray, np.ndarray]:
    t = _table(batches, timeline)
    q = np.asarray(t.column("Transform3D:quaternion").combine_chunks().flatten().flatten()
                   .to_numpy(zero_copy_only=False), float).reshape(-1, 4)
    return t.column(timeline).cast("int64").to_numpy(), q


def _vertices(data, path) -> np.ndarray:
    b = data["/" + path]["static"]
    col = next(x for x in b if "Mesh3D:vertex_positions" in x.schema.names).column("Mesh3D:vertex_positions")
    return np.asarray(col.flatten().flatten().to_numpy(zero_copy_only=False), float).reshape(-1, 3)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    params = get_preset("beating").params
    run = simulate(params, TAU_END, samples_per_period=32)
    path = tmp_path_factory.mktemp("motion") / "run.rrd"
    rec = rr.RecordingStream("gyroviz-test", recording_id="m")
    rec.save(path)
    info = log_run(run, recording=rec, name="motion")  # the default (automatic) factor
    rec.flush()
    rec.disconnect()
    return run, info, _read(path)


def test_strobe_timeline_has_one_pose_per_drive_period(logged):
    run, info, data = logged
    p = run.params
    T = p.drive_period
    periods = math.floor(run.tau[-1] / T) + 1
    for body in (E.GIMBAL, E.PLATE, E.SUBSTRATE):
        ns, q = _quats(data["/" + body]["temporal"], TIMELINE_STROBE)
        tau = ns / 1e9 * p.omega1
        k = np.floor(tau / T * (1 + 1e-12)).astype(int)
        in_run = tau <= run.tau[-1]
        assert len(ns) in (periods, periods - 1) and in_run.all(), body
        assert np.array_equal(k, np.arange(len(k))), body  # exactly one in each period, in order
    # the strobed angles are the run's at those instants (an independent spline of the samples)
    from scipy.interpolate import CubicSpline

    ns, q = _quats(data["/" + E.GIMBAL]["temporal"], TIMELINE_STROBE)
    tau = ns / 1e9 * p.omega1
    phi = 2 * np.arctan2(q[:, 0], q[:, 3]) / info.exaggerate
    assert np.max(np.abs(phi - CubicSpline(run.tau, run.phi)(tau))) < 2e-4 * np.max(np.abs(run.phi))
    # and the plots are on the strobe timeline too, at their t
    t = _table(data["/" + E.PHI + "/phi"]["temporal"], E.TIMELINE_T)
    assert np.array_equal(t.column(TIMELINE_STROBE).cast("int64").to_numpy(), t.column("t").cast("int64").to_numpy())


def _substrate_solid(v: np.ndarray):
    """(x, y extents, bottom, top, pit (half x, half y, floor) or None) from the substrate's vertices."""
    top, bottom = v[:, 2].max(), v[:, 2].min()
    mid = v[(v[:, 2] > bottom + 1e-9) & (v[:, 2] < top - 1e-9)]
    pit = None if not len(mid) else (np.abs(mid[:, 0]).max(), np.abs(mid[:, 1]).max(), mid[:, 2].min())
    return np.abs(v[:, 0]).max(), np.abs(v[:, 1]).max(), bottom, top, pit


def _inside_substrate(p: np.ndarray, solid) -> np.ndarray:
    hx, hy, bottom, top, pit = solid
    inside = (np.abs(p[..., 0]) < hx) & (np.abs(p[..., 1]) < hy) & (p[..., 2] > bottom) & (p[..., 2] < top - 1e-9)
    if pit is not None:
        px, py, floor = pit
        inside &= ~((np.abs(p[..., 0]) < px) & (np.abs(p[..., 1]) < py) & (p[..., 2] > floor + 1e-9))
    return inside


def _penetrations(sub_v, gimbal_v, plate_v, q_gimbal, q_plate) -> int:
    """Poses at which a vertex of the gimbal or the plate lies inside the substrate."""
    solid = _substrate_solid(sub_v)
    r1 = quat_to_matrix(q_gimbal)
    r2 = r1 @ quat_to_matrix(q_plate)
    bad = np.zeros(len(q_gimbal), bool)
    for r, v in ((r1, gimbal_v), (r2, plate_v)):
        for chunk in range(0, len(r), 2000):
            w = np.einsum("nij,vj->nvi", r[chunk:chunk + 2000], v)
            bad[chunk:chunk + 2000] |= _inside_substrate(w, solid).any(axis=1)
    return int(bad.sum())


def test_no_pose_at_the_default_factor_puts_a_body_through_another(logged):
    _run, info, data = logged
    assert info.exaggerate == 50  # the beating preset's automatic factor
    sub_v = _vertices(data, E.MESHES["substrate"])
    gimbal_v, plate_v = _vertices(data, E.MESHES["gimbal"]), _vertices(data, E.MESHES["plate"])
    def unique(v):
        return np.unique(np.round(v, 9), axis=0)
    sub_v, gimbal_v, plate_v = unique(sub_v), unique(gimbal_v), unique(plate_v)
    for timeline in (E.TIMELINE_SAMPLE, TIMELINE_STROBE):
        _, qg = _quats(data["/" + E.GIMBAL]["temporal"], timeline)
        _, qp = _quats(data["/" + E.PLATE]["temporal"], timeline)
        assert _penetrations(sub_v, gimbal_v, plate_v, qg, qp) == 0, timeline
        # the check can fail: the true 10 um gap would put the frame through the substrate at x50
        true_sub = unique(device_meshes()[0]["substrate"].positions * 1e3)
        assert _penetrations(true_sub, gimbal_v, plate_v, qg, qp) > 0, timeline
    # the plate stays inside the gimbal frame's opening (in the gimbal's frame: theta only)
    g = Geometry()
    _, qp = _quats(data["/" + E.PLATE]["temporal"], E.TIMELINE_SAMPLE)
    w = np.einsum("nij,vj->nvi", quat_to_matrix(qp[::7]), plate_v)
    assert np.all(np.abs(w[..., 0]) < g.frame_inner_x / 2e3) and np.all(np.abs(w[..., 1]) < g.frame_inner_y / 2e3)
    # the label says the gap is drawn deeper
    label = data["/" + E.LABEL]["static"][0].column("Points3D:labels").to_pylist()[0][0]
    assert "×50" in label and "gap drawn 100 µm" in label and "true 10 µm" in label


def test_the_limit_matches_the_closed_form_tilts():
    g = Geometry()
    h = g.thickness / 2
    # the frame's far edge (y = frame_outer_y / 2, z = -h) meets the substrate top (z = -h - gap)
    from scipy.optimize import brentq

    a_frame = brentq(lambda a: g.frame_outer_y / 2 * math.sin(a) + h * math.cos(a) - h - g.gap, 0, 0.5)
    a_plate = brentq(lambda a: g.plate_x / 2 * math.sin(a) + h * math.cos(a) - h - g.gap, 0, 0.5)
    assert max_factor(g, [1e-3], [0.0]).factor == pytest.approx(a_frame / 1e-3, rel=2e-3)
    assert max_factor(g, [0.0], [1e-3]).factor == pytest.approx(a_plate / 1e-3, rel=2e-3)


def test_the_per_body_overlap_test_agrees_with_the_general_box_test():
    """`_hits` arranges the separating-axis test per body (axes once per pose); the general
    oriented-box test `_overlap`, pair by pair, gives the same contacts on random poses,
    many of them touching."""
    from gyroviz.geometry.clearance import _hits, _overlap, _radial_overlap, _rot_x, _rot_y, body_boxes

    rng = np.random.default_rng(7)
    phi, theta = rng.uniform(-0.1, 0.1, 400), rng.uniform(-0.1, 0.1, 400)
    boxes = body_boxes(Geometry().replace(gap=20.0))
    got = _hits(boxes, phi, theta)
    r1 = _rot_x(phi)
    placed = {"frame": r1, "plate": r1 @ _rot_y(theta), "substrate": np.broadcast_to(np.eye(3), (400, 3, 3))}
    placed["anchors"] = placed["substrate"]
    want: dict = {}
    for a, b in (("frame", "substrate"), ("frame", "anchors"), ("plate", "substrate"), ("plate", "frame")):
        for bi in boxes[a]:
            for bj in boxes[b]:
                ca, ea, cb, eb = (np.array([v], float) for v in (bi.center, bi.half, bj.center, bj.half))
                if not _radial_overlap(ca, ea, cb, eb)[0, 0]:
                    continue
                hit = _overlap(placed[a] @ ca[0], placed[a], np.broadcast_to(ea[0], (400, 3)),
                               placed[b] @ cb[0], placed[b], np.broadcast_to(eb[0], (400, 3)))
                key = (bi.name, bj.name)
                want[key] = want.get(key, np.zeros(400, bool)) | hit
    assert set(got) == set(want)
    for key in want:
        assert np.array_equal(got[key], want[key]), key
    assert 0.1 < np.mean(np.any(list(want.values()), axis=0)) < 0.9  # both outcomes are tested


def test_a_requested_factor_that_breaks_the_clearance_is_said(tmp_path):
    run = simulate(get_preset("beating").params, 600.0, samples_per_period=16)
    rec = rr.RecordingStream("gyroviz-test", recording_id="o")
    rec.save(tmp_path / "o.rrd")
    log_run(run, exaggerate=1000, recording=rec)
    rec.flush()
    rec.disconnect()
    data = _read(tmp_path / "o.rrd")
    label = data["/" + E.LABEL]["static"][0].column("Points3D:labels").to_pylist()[0][0]
    assert "×1000 DRAWS" in label and "THROUGH" in label
    text = data["/" + E.SUMMARY]["static"][0].column("TextDocument:text").to_pylist()[0][0]
    assert "×1000 puts" in text and "largest factor that keeps the bodies apart" in text


def test_axes_are_named_lines_not_triads(logged):
    _, _, data = logged
    names = {c for d in data.values() for b in d["static"] for c in b.schema.names}
    assert not any(c.startswith("TransformAxes3D") for c in names)
    labels = [data[f"/{p}/name"]["static"][0].column("Points3D:labels").to_pylist()[0][0]
              for p in (E.SUBSTRATE + "/drive_axis", E.GIMBAL + "/sense_axis")]
    assert labels == ["drive axis x (φ)", "sense axis y (θ)"]
