"""The 3D device in Rerun: static scene, body poses, the stroboscopic timeline, labels, factors.

Two presentations of one motion, each on its own timeline:

- ``t`` and ``sample``: the true motion, every (s-th) sample; the carrier (kHz) is there
  at its true rate, to be scrubbed.
- ``strobe`` (a duration timeline in true seconds, the default one): one pose per drive
  period, taken at an instant that slides forward by a small fraction of the period each
  time (`gyroviz.core.strobe`), so the carrier appears at `APPARENT_HZ` while the envelope
  keeps its true pace. Every plotted series carries the same time on ``strobe`` as on ``t``
  (`time_columns`), so the plots play along.

The angles are exaggerated by K in the drawing only. K never lets a body pass through
another: when the true 10 um gap is too shallow for K, the gap under the structure is drawn
deeper (`gyroviz.geometry.clearance`), and the label in the view says so.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from gyroviz.core.exaggeration import auto_exaggeration, auto_factors, nice_factor, parse_factor  # noqa: F401 (re-exported)
from gyroviz.core.kinematics import axis_quat
from gyroviz.viewer import entities as E
from gyroviz.viewer.body_meshes import COLORS, BodyMesh, device_meshes, flat
from gyroviz.viewer.chunks import ROWS, send_rows
from gyroviz.viewer.decimate import pose_stride, stride

MAX_TRANSFORMS = 1_000_000  # 3D poses per body on the t timeline, before striding (`pose_stride`)
# the local rotations of the scene graph (gyroviz.core.kinematics.orientations): the substrate
# about z, the gimbal about x, the plate about the gimbal's y
AXES = {"substrate": 2, "gimbal": 0, "plate": 1}
MM = 1e3                   # scene units per metre: the 3D view is in millimetres
TURN_STEP = 0.005          # rad: the substrate pose is logged about every TURN_STEP of its turn

TIMELINE_STROBE = "strobe"  # duration timeline (true seconds) of the stroboscopic poses
APPARENT_HZ = 2.0           # the carrier appears at 2 Hz of true time on the strobe timeline...
PLAYBACK_SPEED = 0.5        # ... and the default playback runs at half true speed: 1 Hz on screen
DRIVE_AXIS = f"{E.SUBSTRATE}/drive_axis"
SENSE_AXIS = f"{E.GIMBAL}/sense_axis"
STROBE_LABEL = f"{E.WORLD}/timeline_label"
# in front of the device and centred on screen for the blueprint's camera (eye at +x, -y, +z)
LABEL_AT = np.array([0.45, -0.55, -0.1])


def scene_size() -> float:
    """Largest extent of the device in scene units (mm): where the blueprint puts the camera."""
    return max((m.size for m in device_meshes()[0].values()), default=1e-3) * MM


def _rgb(c, scale: float = 1.0) -> tuple[int, ...]:
    return tuple(int(min(255, max(0, round(v * scale)))) for v in c[:3])


@functools.lru_cache(maxsize=4)
def drawn_meshes(gap_um: float | None = None) -> tuple[dict[str, BodyMesh], str]:
    """Meshes per body (metres) as `device_meshes`, with the gap under the structure drawn
    `gap_um` deep (None: the true geometry)."""
    if gap_um is None:
        return device_meshes()
    true, source = device_meshes()
    cached = _cached_drawn(gap_um, true)
    if cached is not None:
        return cached, f"{source}, gap drawn {gap_um:g} um"
    out = _build_drawn(gap_um, true)
    _store_drawn(gap_um, out)
    return out, f"{source}, gap drawn {gap_um:g} um"


_MESH_FIELDS = ("positions", "normals", "vertex_colors")


def _drawn_path(gap_um: float):
    from gyroviz.device_cache import _key, cache_dir

    return cache_dir() / f"drawn-meshes-{_key()}-gap{gap_um!r}.npz"


def _cached_drawn(gap_um: float, true: dict) -> dict[str, BodyMesh] | None:
    """The meshes drawn with the gap `gap_um` from the user's cache folder (None if absent
    or damaged): building them needs trimesh, most of a second; they depend only on the
    geometry code and data, which name the file (as `gyroviz.device_cache` does)."""
    try:
        with np.load(_drawn_path(gap_um)) as z:
            return {body: BodyMesh(body, z[f"{body}.positions"], z[f"{body}.normals"], m.color,
                                   z[f"{body}.vertex_colors"])
                    for body, m in true.items()}
    except Exception:
        return None


def _store_drawn(gap_um: float, meshes: dict[str, BodyMesh]) -> None:
    try:
        import os

        path = _drawn_path(gap_um)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp.npz")
        np.savez(tmp, **{f"{b}.{f}": getattr(m, f) for b, m in meshes.items() for f in _MESH_FIELDS})
        os.replace(tmp, path)
    except OSError:  # a folder that cannot be written only costs the time
        pass


def _build_drawn(gap_um: float, true: dict) -> dict[str, BodyMesh]:
    from gyroviz.geometry import COLORS as part_colors
    from gyroviz.geometry import Geometry, build_parts

    bodies: dict[str, list] = {}
    for part in build_parts(Geometry().replace(gap=gap_um)).values():
        bodies.setdefault(part.body, []).append(part)
    out = {}
    for body, parts in bodies.items():
        soups = [flat(p.name, p.mesh.vertices, p.mesh.faces, tuple(part_colors[p.name])[:3]) for p in parts]
        out[body] = BodyMesh(body, np.concatenate([m.positions for m in soups]),
                             np.concatenate([m.normals for m in soups]), true[body].color,
                             np.concatenate([np.tile(np.array(m.color, np.uint8), (len(m.positions), 1))
                                             for m in soups]))
    return out


@dataclass(frozen=True)
class Motion:
    """What `log_motion` drew.

    Attributes
    ----------
    exaggerate, exaggerate_turn : float
        Factors on phi, theta and on Omega_z t in the 3D view (1 = true scale).
    transform_stride : int
        Every `transform_stride`-th sample's pose is on the t timeline.
    strobe_poses : int
        Poses on the strobe timeline (one per drive period).
    apparent_hz : float
        Rate (Hz of true time) at which the carrier appears on the strobe timeline.
    limit, true_limit : float
        Largest factor that keeps the drawn bodies apart with the drawn gap, and with the true one.
    gap_um, true_gap_um : float
        The gap under the structure as drawn, and as it is.
    overlap : bool
        The factor was asked for and puts a body through another even with the deepest drawing.
    label : str
        The label in the 3D view (factors, gap).
    notes : list of str
        Sentences for the summary and the command line.
    colors : dict
        Body colours (the plots reuse them).
    mesh_source : str
    size : float
        Largest extent of the device in scene units (mm).
    points : dict
        Logged pose count per entity path.
    """

    exaggerate: float
    exaggerate_turn: float
    transform_stride: int
    strobe_poses: int
    apparent_hz: float
    limit: float
    true_limit: float
    gap_um: float
    true_gap_um: float
    overlap: bool
    label: str
    notes: list = field(default_factory=list)
    colors: dict = field(default_factory=dict)
    mesh_source: str = ""
    size: float = 1.4
    points: dict = field(default_factory=dict)


def time_columns(rr, t: np.ndarray, idx, sample: np.ndarray | None = None) -> list:
    """The timelines of the samples `idx`: t (seconds, ``t[idx]``), sample (`sample`, default
    `idx`), and strobe (the same seconds), so a plotted series shows on the strobe timeline too."""
    return [rr.TimeColumn(E.TIMELINE_T, duration=t[idx]),
            rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=idx if sample is None else sample),
            rr.TimeColumn(TIMELINE_STROBE, duration=t[idx])]


def _drawing(run, k: float, sel: np.ndarray, strobe_phi: np.ndarray, strobe_theta: np.ndarray):
    from gyroviz.geometry import Geometry
    from gyroviz.geometry.clearance import drawing

    angles_phi = np.concatenate([run.phi[sel], strobe_phi])
    angles_theta = np.concatenate([run.theta[sel], strobe_theta])
    return drawing(Geometry(), k, angles_phi, angles_theta)


def scene_texts(k: float, kt: float, d, turn: str, drive_hz: float, apparent_hz: float):
    """(label, notes, strobe text, t-timeline text) of the 3D view drawn at factors `k`, `kt`
    with the clearance `d` (`gyroviz.geometry.clearance.drawing`, or None)."""
    gap = d.limit.gap_um if d is not None else math.nan
    true_gap = d.true_limit.gap_um if d is not None else math.nan
    label = f"φ, θ ×{k:g} · {turn} ×{kt:g} (1 = true scale)"
    notes: list[str] = []
    if d is not None:
        if d.deepened:
            label += f"\ngap drawn {gap:g} µm (true {true_gap:g} µm): nothing touches"
            notes.append(f"3D: gap under the structure drawn {gap:g} µm (true {true_gap:g} µm): at ×{k:g} the "
                         f"true gap would let {' and '.join(d.true_limit.binding)} overlap above "
                         f"×{d.true_limit.factor:.3g}")
        if d.overlap:
            label += (f"\n×{k:g} DRAWS {d.limit.binding[0].upper()} THROUGH {d.limit.binding[1].upper()} "
                      f"(largest clear ×{d.limit.factor:.3g})")
            notes.append(f"3D: ×{k:g} puts {d.limit.binding[0]} through {d.limit.binding[1]} even with the gap "
                         f"drawn {gap:g} µm; the largest factor that keeps the bodies apart is "
                         f"×{d.limit.factor:.3g}")
    strobe_text = (f"strobe timeline: 1 pose per drive period\ncarrier {drive_hz:.4g} Hz shown at "
                   f"{apparent_hz:.3g} Hz ({apparent_hz * PLAYBACK_SPEED:.2g} Hz at {PLAYBACK_SPEED:g}× play)"
                   f"\nenvelope at its true pace, true time t")
    true_text = f"{E.TIMELINE_T} timeline: true motion\ncarrier at {drive_hz:.4g} Hz: scrub it,\nor Play the strobe timeline"
    return label, notes, strobe_text, true_text


def substrate_stride(s: int, n: int, kt: float, omega_z: float, dtau: float) -> int:
    """Stride of the substrate's poses: a multiple of the bodies' stride `s`, about one pose per
    `TURN_STEP` of its drawn turn (`n`, the first pose alone, for a substrate at rest)."""
    turn_per_sample = abs(kt * omega_z) * dtau
    return max(s, s * int(TURN_STEP / (turn_per_sample * s))) if turn_per_sample > 0 else n


def log_motion(rr, rec, P, run, *, exaggerate="auto", exaggerate_turn="auto", max_transforms: int = MAX_TRANSFORMS,
               scene: bool = True, apparent_hz: float = APPARENT_HZ, turn: str = "Ω_z·t") -> Motion:
    """Log the 3D device of `run`: the scene (if `scene`), the poses on t/sample and on strobe.

    Parameters
    ----------
    rr : module
        `rerun`.
    rec : rerun.RecordingStream or None
    P : callable
        Entity path under the run's prefix.
    run : gyroviz.Run
    exaggerate, exaggerate_turn : float or "auto"
        See `gyroviz.viewer.log_run`.
    max_transforms : int
        Pose budget per body on the t timeline, and on the strobe timeline (one pose per
        drive period up to that many periods, then every j-th period's).
    scene : bool
        Log the static scene and labels (off for a second run in the same space).
    apparent_hz : float
        Carrier rate on the strobe timeline (Hz of true time).
    turn : str
        How the label names the substrate's turn (the sensor view turns it by "ψ(t)").
    """
    from gyroviz.core.strobe import strobe

    params = run.params
    n = len(run)
    auto = exaggerate in (None, "auto") or exaggerate_turn in (None, "auto")
    k_auto, kt_auto = auto_exaggeration(run) if auto else (1.0, 1.0)  # a pass over the run: only if used
    asked = exaggerate not in (None, "auto")
    k = parse_factor(exaggerate, k_auto, "exaggerate")
    kt = parse_factor(exaggerate_turn, kt_auto, "exaggerate_turn")
    t = run.tau / params.omega1
    s = pose_stride(n, max_transforms, run.samples_per_period)
    sel = np.arange(0, n, s)
    st = strobe(run.tau, run.phi, run.dphi, run.theta, run.dtheta, drive_period=params.drive_period,
                omega1=params.omega1, apparent_hz=apparent_hz)
    js = stride(len(st), max_transforms)  # past max_transforms periods, every js-th period's pose
    if js > 1:
        st = dataclasses.replace(st, tau=st.tau[::js], period=st.period[::js], phi=st.phi[::js],
                                 theta=st.theta[::js])

    d = _drawing(run, k, sel, st.phi, st.theta)
    if d is not None and d.overlap and not asked:
        k = nice_factor(d.limit.factor)  # the automatic factor never puts a body through another
        d = _drawing(run, k, sel, st.phi, st.theta)
    gap = d.limit.gap_um if d is not None else math.nan
    true_gap = d.true_limit.gap_um if d is not None else math.nan
    meshes, mesh_source = drawn_meshes(gap if d is not None and d.deepened else None)
    colors = {"gimbal": COLORS["gimbal"], "plate": COLORS["plate"], **{b: m.color for b, m in meshes.items()}}
    size = scene_size()

    label, notes, strobe_text, true_text = scene_texts(k, kt, d, turn, params.omega1 / params.drive_period,
                                                       st.apparent_hz)

    if scene:
        _log_scene(rr, rec, P, meshes, size, label, strobe_text, true_text)

    # poses on t/sample: gimbal and plate every s-th sample; the slow substrate turn needs fewer
    sub = np.arange(0, n, substrate_stride(s, n, kt, params.omega_z, params.drive_period / run.samples_per_period))
    points: dict[str, int] = {}
    # each body's local rotation (`AXES`), without the world products
    for body, idx, angle in (("substrate", sub, kt * params.omega_z * run.tau[sub]),
                             ("gimbal", sel, k * run.phi[sel]), ("plate", sel, k * run.theta[sel])):
        send_poses(rr, rec, P(E.BODIES[body]), angle, AXES[body], t=t[idx], sample=idx)
        points[E.BODIES[body]] = len(idx)
    # the strobe timeline: its own chunks, without t or sample, so each timeline has one pose set
    strobe_s = st.tau / params.omega1
    for body, angle in (("substrate", kt * params.omega_z * st.tau), ("gimbal", k * st.phi), ("plate", k * st.theta)):
        send_poses(rr, rec, P(E.BODIES[body]), angle, AXES[body], strobe=strobe_s)
    points[f"{TIMELINE_STROBE}:poses"] = len(st)
    return Motion(k, kt, s, len(st), st.apparent_hz, d.limit.factor if d else math.inf,
                  d.true_limit.factor if d else math.inf, gap, true_gap, bool(d and d.overlap), label, notes,
                  colors, mesh_source, size, points)


def send_poses(rr, rec, path: str, angle: np.ndarray, axis: int, *, t=None, sample=None, strobe=None,
               rows: int = ROWS) -> None:
    """One body's rotations by `angle` (rad, as drawn) about coordinate `axis`, at the times
    `t` (seconds) and samples `sample` of the t and sample timelines, or at the times
    `strobe` of the strobe timeline. The quaternions are made chunk by chunk (`send_rows`)."""
    def columns(sl):
        index = ([rr.TimeColumn(TIMELINE_STROBE, duration=strobe[sl])] if strobe is not None else
                 [rr.TimeColumn(E.TIMELINE_T, duration=t[sl]), rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=sample[sl])])
        return index, rr.Transform3D.columns(quaternion=axis_quat(angle[sl], axis))
    send_rows(rr, path, len(angle), columns, rec, rows)


def _log_scene(rr, rec, P, meshes, size: float, label: str, strobe_text: str, true_text: str) -> None:
    rr.log(P(E.WORLD), rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=rec)
    for body, path in E.MESHES.items():
        m = meshes.get(body)
        if m is not None:
            rr.log(P(path), rr.Mesh3D(vertex_positions=m.positions * MM, vertex_normals=m.normals,
                                      vertex_colors=m.vertex_colors,
                                      albedo_factor=None if m.vertex_colors is not None else _rgb(m.color)),
                   static=True, recording=rec)
    # the two rotation axes, named at their ends, instead of unlabelled triads at the origin
    for path, end, color, text in ((DRIVE_AXIS, (0.5 * size, 0.0, 0.0), (120, 170, 255), "drive axis x (φ)"),
                                   (SENSE_AXIS, (0.0, 0.36 * size, 0.0), (255, 190, 90), "sense axis y (θ)")):
        e = np.array(end)
        rr.log(P(path), rr.LineStrips3D([[-e, e]], radii=0.002 * size, colors=color), static=True, recording=rec)
        rr.log(P(f"{path}/name"), rr.Points3D([1.08 * e], radii=0.0, colors=color, labels=[text], show_labels=True),
               static=True, recording=rec)
    rr.log(P(E.LABEL), rr.Points3D([LABEL_AT * size], radii=0.0, show_labels=True,
                                   labels=[label], colors=(230, 230, 230)), static=True, recording=rec)
    # what the 3D view shows depends on the timeline: one label per timeline, at its start
    rr.log(P(STROBE_LABEL), rr.Points3D([(LABEL_AT + np.array([0.0, 0.0, -0.14])) * size], radii=0.0, show_labels=True,
                                        colors=(200, 220, 160)), static=True, recording=rec)
    for index, text in (([rr.TimeColumn(TIMELINE_STROBE, duration=[0.0])], strobe_text),
                        ([rr.TimeColumn(E.TIMELINE_T, duration=[0.0]), rr.TimeColumn(E.TIMELINE_SAMPLE, sequence=[0])],
                         true_text)):
        rr.send_columns(P(STROBE_LABEL), indexes=index, columns=rr.Points3D.columns(labels=[text]), recording=rec)
