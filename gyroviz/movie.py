"""A video of a run for slides: the 3D device (strobed, exaggerated, labelled) beside the
phi and theta envelopes with a moving cursor, rendered with matplotlib (Agg) and encoded to
MP4 by the ffmpeg binary that the imageio-ffmpeg wheel carries.

Rendering is kept cheap: the device is drawn from its boxes (the same boxes the clearance
check uses, plus the torsion bars: about 150 quadrilaterals) projected by hand onto a 2D
axes, so one frame is one numpy rotation, a depth sort and one `PolyCollection` update; the
plots, axes and texts are drawn once and each frame only redraws the moving artists over a
saved background (blitting). ffmpeg encodes in its own process, on the other core.

Time: the clip spans the run's true time [start, end] over `duration` seconds; frame j's
cursor is at true time t_j and its pose is the true pose at an instant in the drive period
containing t_j, sliding forward by `carrier_hz / fps` of a period per frame, so the carrier
appears at `carrier_hz` on screen while the envelope runs at its true pace.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gyroviz.core.strobe import hermite
from gyroviz.errors import ParameterError

CARRIER_HZ = 1.0        # the carrier's apparent rate on screen
MAX_SIDE = 3840
MAX_FPS = 120
MAX_DURATION_S = 600.0
VIEW = (1.05, -1.3, 0.95)  # eye direction, as the Rerun blueprint's camera
LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
BACKGROUND = "#16181e"
BODY_RGB = {"substrate": (58, 60, 66), "anchors": (112, 128, 144), "gimbal": (70, 120, 190),
            "plate": (235, 125, 30), "proof mass": (255, 200, 40)}


@dataclass(frozen=True)
class MovieSpec:
    """What to render.

    Attributes
    ----------
    width, height : int
        Frame size in pixels (even numbers: the H.264 colour format halves them).
    fps : float
        Frames per second.
    duration_s : float
        Length of the clip.
    start_s, end_s : float or None
        Span of the run's true time to show (default: all of it).
    carrier_hz : float
        Apparent carrier rate on screen.
    exaggerate : float or "auto"
        Factor on phi and theta in the 3D drawing.
    """

    width: int = 1280
    height: int = 720
    fps: float = 30.0
    duration_s: float = 10.0
    start_s: float | None = None
    end_s: float | None = None
    carrier_hz: float = CARRIER_HZ
    exaggerate: float | str = "auto"

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not (64 <= v <= MAX_SIDE) or v % 2:
                raise ParameterError(f"{name}={v!r} is not allowed: an even number of pixels from 64 to {MAX_SIDE}")
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and 1 <= self.fps <= MAX_FPS):
            raise ParameterError(f"fps={self.fps!r} is not allowed: a number from 1 to {MAX_FPS}")
        if not (isinstance(self.duration_s, (int, float)) and math.isfinite(self.duration_s)
                and 0 < self.duration_s <= MAX_DURATION_S and self.duration_s * self.fps >= 2):
            raise ParameterError(f"duration={self.duration_s!r} s is not allowed: more than 0, at most "
                                 f"{MAX_DURATION_S:g} s, and at least 2 frames at {self.fps:g} fps")
        if not (isinstance(self.carrier_hz, (int, float)) and math.isfinite(self.carrier_hz)
                and 0 <= self.carrier_hz < 0.5 * self.fps):
            raise ParameterError(f"carrier rate {self.carrier_hz!r} Hz is not allowed: from 0 to below half the "
                                 f"frame rate ({0.5 * self.fps:g} Hz)")

    @property
    def frames(self) -> int:
        return round(self.duration_s * self.fps)


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720)."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ParameterError(f"--size {text!r} is not allowed: WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    if not (64 <= w <= MAX_SIDE and 64 <= h <= MAX_SIDE and w % 2 == 0 and h % 2 == 0):
        raise ParameterError(f"--size {text!r} is not allowed: even sides from 64 to {MAX_SIDE} pixels, e.g. 1280x720")
    return w, h


@dataclass(frozen=True)
class FramePlan:
    """Per frame: the cursor's true time, the pose instant and the drawn angles (rad, true scale)."""

    t: np.ndarray
    tau_pose: np.ndarray
    phi: np.ndarray
    theta: np.ndarray


def plan_frames(run, spec: MovieSpec) -> FramePlan:
    """Cursor times and strobed poses of every frame (see the module docstring)."""
    p = run.params
    t_run = run.tau / p.omega1
    start = float(t_run[0]) if spec.start_s is None else float(spec.start_s)
    end = float(t_run[-1]) if spec.end_s is None else float(spec.end_s)
    if not (t_run[0] <= start < end <= t_run[-1] * (1 + 1e-12)):
        raise ParameterError(f"--start {start:g} s / --end {end:g} s are not allowed: start < end within the run's "
                             f"t = {t_run[0]:g} ... {t_run[-1]:g} s")
    n = spec.frames
    t = np.linspace(start, end, n)
    T = p.drive_period
    k = np.floor(t * p.omega1 / T)
    phase = np.mod(np.arange(n) * (spec.carrier_hz / spec.fps), 1.0)
    tau_pose = (k + phase) * T
    # past the run's end the instant moves one period back: the same carrier phase
    tau_pose = np.clip(np.where(tau_pose > run.tau[-1], tau_pose - T, tau_pose), run.tau[0], run.tau[-1])
    return FramePlan(t, tau_pose, hermite(run.tau, run.phi, run.dphi, tau_pose),
                     hermite(run.tau, run.theta, run.dtheta, tau_pose))


# the device as boxes ----------------------------------------------------------------------------

_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
# the 6 faces as corner indices (corner = 4 ix + 2 iy + iz), counter-clockwise seen from outside
_FACES = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])


def device_boxes(geometry) -> dict[str, list[tuple[np.ndarray, np.ndarray, tuple[int, int, int]]]]:
    """Boxes (centre, half sizes, colour) per body: "substrate", "anchors", "gimbal", "plate" (um)."""
    from gyroviz.geometry.clearance import body_boxes, box

    g = geometry
    b = body_boxes(g)
    h = 0.5 * g.thickness
    w_in, w_out = 0.5 * g.inner_bar_width, 0.5 * g.outer_bar_width
    bars_in = [box("bar", -w_in, w_in, s * 0.5 * g.plate_y, s * 0.5 * g.frame_inner_y, -h, h) for s in (-1, 1)]
    bars_out = [box("bar", s * 0.5 * g.frame_outer_x, s * g.pad_x0, -w_out, w_out, -h, h) for s in (-1, 1)]
    out: dict[str, list] = {"substrate": [], "anchors": [], "gimbal": [], "plate": []}
    for body, boxes in (("substrate", b["substrate"]), ("anchors", b["anchors"] + bars_out),
                        ("gimbal", b["frame"] + bars_in), ("plate", b["plate"])):
        for part in boxes:
            color = BODY_RGB["proof mass" if part.name == "proof mass" else body]
            out[body].append((np.array(part.center), np.array(part.half), color))
    return out


def _quads(boxes) -> tuple[np.ndarray, np.ndarray]:
    """(faces, 4, 3) vertices and (faces, 3) colours 0..1 of a list of boxes."""
    verts, colors = [], []
    for c, e, rgb in boxes:
        corners = c + _CORNERS * e
        verts.append(corners[_FACES])
        colors.append(np.tile(np.array(rgb, float) / 255.0, (6, 1)))
    return np.concatenate(verts), np.concatenate(colors)


class DeviceDrawing:
    """The device projected orthographically onto a 2D axes, one PolyCollection for all faces."""

    def __init__(self, ax, geometry, k: float):
        from matplotlib.collections import PolyCollection

        self.k = k
        boxes = device_boxes(geometry)
        self.fixed, self.fixed_rgb = _quads(boxes["substrate"])
        self.anchors, self.anchors_rgb = _quads(boxes["anchors"])
        self.gimbal, self.gimbal_rgb = _quads(boxes["gimbal"])
        self.plate, self.plate_rgb = _quads(boxes["plate"])
        d = np.array(VIEW, float)
        self.d = d / np.linalg.norm(d)
        right = np.cross([0.0, 0.0, 1.0], self.d)
        self.right = right / np.linalg.norm(right)
        self.up = np.cross(self.d, self.right)
        # the substrate is under everything: drawn first, in its own depth order
        sub2d, sub_rgb = self._visible(self.fixed, self.fixed_rgb)
        self.sub2d, self.sub_rgb = sub2d, sub_rgb
        self.poly = PolyCollection([], closed=True, linewidths=0.25, edgecolors=(0, 0, 0, 0.25))
        ax.add_collection(self.poly)
        allv = np.concatenate([self.fixed, self.anchors]).reshape(-1, 3)
        x, y = allv @ self.right, allv @ self.up
        pad = 0.06 * (x.max() - x.min())
        x0, x1, y0, y1 = x.min() - pad, x.max() + pad, y.min() - 2.5 * pad, y.max() + 2.5 * pad
        # equal scales on both axes: widen the range that is short for the axes' pixel shape
        bbox = ax.get_position()
        fig_w, fig_h = ax.figure.get_size_inches()
        shape = (bbox.height * fig_h) / (bbox.width * fig_w)
        if (y1 - y0) / (x1 - x0) < shape:
            grow = 0.5 * ((x1 - x0) * shape - (y1 - y0))
            y0, y1 = y0 - grow, y1 + grow
        else:
            grow = 0.5 * ((y1 - y0) / shape - (x1 - x0))
            x0, x1 = x0 - grow, x1 + grow
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_axis_off()

    def _visible(self, quads: np.ndarray, rgb: np.ndarray):
        """Front faces sorted far to near, projected, and their shaded colours."""
        n = np.cross(quads[:, 1] - quads[:, 0], quads[:, 2] - quads[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        front = n @ self.d > 1e-9
        q, n, c = quads[front], n[front], rgb[front]
        depth = (q.mean(axis=1) @ self.d)
        order = np.argsort(depth)
        q, n, c = q[order], n[order], c[order]
        shade = 0.45 + 0.55 * np.clip(n @ LIGHT, 0.0, 1.0)
        xy = np.stack([q @ self.right, q @ self.up], axis=-1)
        return xy, np.clip(c * shade[:, None], 0, 1)

    def update(self, phi: float, theta: float) -> None:
        from gyroviz.geometry.clearance import _rot_x, _rot_y

        r1 = _rot_x(np.array([self.k * phi]))[0]
        r2 = r1 @ _rot_y(np.array([self.k * theta]))[0]
        moving = np.concatenate([self.anchors, self.gimbal @ r1.T, self.plate @ r2.T])
        rgb = np.concatenate([self.anchors_rgb, self.gimbal_rgb, self.plate_rgb])
        xy, c = self._visible(moving, rgb)
        self.poly.set_verts(np.concatenate([self.sub2d, xy]))  # type: ignore[arg-type]  # arrays work
        self.poly.set_facecolor(np.concatenate([self.sub_rgb, c]))  # type: ignore[arg-type]


# the clip -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MovieResult:
    """A written clip: `path` (MP4), `gif` (or None), frame count and size, fps, render time."""

    path: Path
    gif: Path | None
    frames: int
    width: int
    height: int
    fps: float
    elapsed_s: float
    exaggerate: float
    label: str

    @property
    def render_fps(self) -> float:
        return self.frames / self.elapsed_s if self.elapsed_s > 0 else math.inf


def _check_out(path: Path, what: str) -> None:
    if path.exists():
        raise ParameterError(f"{what} {str(path)!r} exists: not overwritten; give another name or remove it")
    if not path.parent.is_dir():
        raise ParameterError(f"{what} {str(path)!r}: folder {str(path.parent)!r} does not exist")


def check_outputs(out: str | os.PathLike, gif: str | os.PathLike | None = None) -> None:
    """Refuse an output that is not .mp4 (.gif), that exists, or whose folder does not."""
    out = Path(out)
    if out.suffix.lower() != ".mp4":
        raise ParameterError(f"--out {str(out)!r} is not allowed: an .mp4 file")
    _check_out(out, "movie")
    if gif is not None:
        if Path(gif).suffix.lower() != ".gif":
            raise ParameterError(f"--gif {str(gif)!r} is not allowed: a .gif file")
        _check_out(Path(gif), "GIF")


def render_movie(run, out: str | os.PathLike, spec: MovieSpec = MovieSpec(), *, envelope=None, gif=None,
                 title: str = "", progress: Callable[[int, int], None] | None = None) -> MovieResult:
    """Render `run` to an MP4 at `out` (and a GIF at `gif`).

    Parameters
    ----------
    run : gyroviz.Run
    out : path
        The MP4 to write; it appears only when complete (written as ``out.part``). An existing
        file is refused.
    spec : MovieSpec
    envelope : Envelope or HarmonicEnvelope, optional
        Amplitudes a1, a2 (with tau) to plot; default the run's per-period harmonic fit.
    gif : path, optional
        Also write a GIF (at most 15 fps and 640 pixels wide).
    title : str
        Shown above the plots.
    progress : callable(done, total), optional
        Called after each frame.
    """
    import imageio_ffmpeg
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from gyroviz.geometry import Geometry
    from gyroviz.geometry.clearance import drawing
    from gyroviz.core.exaggeration import auto_exaggeration, nice_factor, parse_factor

    out = Path(out)
    gif_path = Path(gif) if gif is not None else None
    check_outputs(out, gif_path)
    t0 = time.perf_counter()
    plan = plan_frames(run, spec)
    p = run.params
    asked = spec.exaggerate not in (None, "auto")
    k = parse_factor(spec.exaggerate, auto_exaggeration(run)[0], "exaggerate")
    d = drawing(Geometry(), k, plan.phi, plan.theta)
    if d.overlap and not asked:
        k = nice_factor(d.limit.factor)
        d = drawing(Geometry(), k, plan.phi, plan.theta)
    drive_hz = p.omega1 / p.drive_period
    span = plan.t[-1] - plan.t[0]
    label = f"φ, θ ×{k:g} (1 = true scale) · seen from the substrate (its Ω_z turn not drawn)"
    if d.deepened:
        label += f" · gap drawn {d.limit.gap_um:g} µm (true {d.true_limit.gap_um:g} µm)"
    if d.overlap:
        label += f" · ×{k:g} DRAWS {d.limit.binding[0]} THROUGH {d.limit.binding[1]} (clear up to ×{d.limit.factor:.3g})"
    strobe_text = (f"strobe: carrier {drive_hz:.4g} Hz shown at {spec.carrier_hz:g} Hz · "
                   f"envelope unstrobed, {span / spec.duration_s:.3g} s of true time per second of clip")

    W, H, dpi = spec.width, spec.height, 100.0
    fs = max(7.0, 11.0 * min(W / 1280, H / 720))
    fig = Figure(figsize=(W / dpi, H / dpi), dpi=dpi, facecolor=BACKGROUND)
    canvas = FigureCanvasAgg(fig)
    ax3 = fig.add_axes((0.0, 0.0, 0.56, 1.0), facecolor=BACKGROUND)
    dev = DeviceDrawing(ax3, d.geometry, k)
    fig.text(0.01, 0.975, "device 3D", color="white", fontsize=1.25 * fs, va="top")
    fig.text(0.01, 0.06, label, color="#e6e6e6", fontsize=fs, va="bottom")
    fig.text(0.01, 0.02, strobe_text, color="#c8dca0", fontsize=fs, va="bottom")
    clock = fig.text(0.01, 0.92, "", color="white", fontsize=1.1 * fs, va="top", animated=True)

    env = envelope if envelope is not None else run.envelope()
    et = np.asarray(env.tau) / p.omega1
    inside = (et >= plan.t[0] - 1e-9) & (et <= plan.t[-1] + 1e-9)
    a1, a2, et = np.asarray(env.a1)[inside] * 1e3, np.asarray(env.a2)[inside] * 1e3, et[inside]
    top = 1.12 * max(float(np.max(a1, initial=0)), float(np.max(a2, initial=0)), 1e-12)
    axes, cursors, dots = [], [], []
    text_kw: dict[str, Any] = {"color": "#d0d0d0", "fontsize": fs}
    for i, (a, name, rgb, values) in enumerate(((a1, "φ drive", BODY_RGB["gimbal"], plan.phi),
                                                (a2, "θ sense", BODY_RGB["plate"], plan.theta))):
        ax = fig.add_axes((0.62, 0.56 - 0.45 * i, 0.36, 0.36), facecolor="#1e2028")
        c = np.array(rgb) / 255.0
        ax.fill_between(et, -a, a, color=c, alpha=0.45, linewidth=0)
        ax.plot(et, a, color="white", lw=1.4)
        ax.plot(et, -a, color="white", lw=1.4)
        ax.set_xlim(plan.t[0], plan.t[-1])
        ax.set_ylim(-top, top)  # one scale for both: a 7x difference shows as 7x
        ax.set_title(f"{name} angle (mrad) · ±a{i + 1} envelope", loc="left", **text_kw)
        ax.tick_params(colors="#b0b0b0", labelsize=0.9 * fs)
        for s in ax.spines.values():
            s.set_color("#505560")
        ax.grid(color="#3a3d46", lw=0.5)
        if i == 1:
            ax.set_xlabel("t (s, true time)", **text_kw)
        cursors.append(ax.axvline(plan.t[0], color="white", lw=1.2, animated=True))
        dots.append(ax.plot([plan.t[0]], [values[0] * 1e3], "o", color="white", ms=0.5 * fs, animated=True)[0])
        axes.append(ax)
    if title:
        fig.text(0.62, 0.975, title, color="white", fontsize=1.1 * fs, va="top")
    dev.poly.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    frames = spec.frames
    gif_frames = []
    gif_step = max(1, math.ceil(spec.fps / 15.0))
    gif_scale = max(1, math.ceil(W / 640))
    part = out.with_name(out.name + ".part")
    writer = imageio_ffmpeg.write_frames(str(part), (W, H), fps=spec.fps, codec="libx264", quality=7,
                                         macro_block_size=2, pix_fmt_out="yuv420p",
                                         output_params=["-f", "mp4", "-preset", "veryfast"],
                                         ffmpeg_log_level="error")
    try:
        writer.send(None)
        for j in range(frames):
            canvas.restore_region(background)
            dev.update(float(plan.phi[j]), float(plan.theta[j]))
            ax3.draw_artist(dev.poly)
            clock.set_text(f"t = {plan.t[j]:6.2f} s")
            fig.draw_artist(clock)
            for ax, cur, dot, values in zip(axes, cursors, dots, (plan.phi, plan.theta)):
                cur.set_xdata([plan.t[j], plan.t[j]])
                dot.set_data([plan.t[j]], [values[j] * 1e3])
                ax.draw_artist(cur)
                ax.draw_artist(dot)
            pixels = np.asarray(canvas.buffer_rgba())[:, :, :3]
            writer.send(np.ascontiguousarray(pixels))
            if gif_path is not None and j % gif_step == 0:
                gif_frames.append(pixels[::gif_scale, ::gif_scale].copy())
            if progress is not None:
                progress(j + 1, frames)
        writer.close()
        if gif_path is not None:
            import imageio.v3 as iio

            gpart = gif_path.with_name(gif_path.name + ".part")
            iio.imwrite(gpart, np.stack(gif_frames), extension=".gif", duration=1000.0 * gif_step / spec.fps, loop=0)
            os.replace(gpart, gif_path)
        os.replace(part, out)
    except BaseException:
        writer.close()
        part.unlink(missing_ok=True)
        if gif_path is not None:
            gif_path.with_name(gif_path.name + ".part").unlink(missing_ok=True)
        raise
    return MovieResult(out, gif_path, frames, W, H, spec.fps, time.perf_counter() - t0, k,
                       f"{label} · {strobe_text}")
