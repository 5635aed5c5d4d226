"""A run logged to Rerun while it is integrated: `ViewStream`, and `MinMaxStream` under it.

A run kept in memory is logged by `log_run` once it is complete. A streamed run
(``simulate(..., keep=False)``) keeps no samples, so what the viewer shows of it is kept as
the blocks pass, in memory bounded by the plotting and pose budgets whatever the run's
length:

- the plotted series (phi, theta, their rates, the mode energies) as the same min/max buckets
  `gyroviz.viewer.decimate.minmax_indices` keeps of the whole run (the bucket size depends on
  the run's length alone, known before it starts);
- the 3D poses on the t and sample timelines (every s-th sample), sent to the recording in
  batches as they come, and those of the strobe timeline (one per drive period, interpolated
  between the two samples around each instant);
- the angles of the poses, for the clearance of the 3D drawing.

At the end (`finish`) the static scene, the series in their panel units (chosen from their
peaks, which the buckets keep), the envelope and a summary are logged, and the layout is
sent: the view of `gyroviz run` without the response and residual panels. Every kept value is
the in-memory run's, value for value.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

from gyroviz.viewer import entities as E
from gyroviz.viewer.decimate import bucket_size, pose_stride

BATCH = 1 << 16  # poses per body gathered while the run streams, then sent (`send_poses` chunks them)


class _Columns:
    """Columns appended to in order, in arrays allocated once for the `capacity` known before
    the run, so that no block leaves small arrays behind."""

    def __init__(self, capacity: int, *dtypes) -> None:
        self._a = [np.empty(int(capacity), dtype) for dtype in dtypes]
        self.size = 0

    def append(self, *columns) -> None:
        k = len(columns[0])
        for a, c in zip(self._a, columns):
            a[self.size:self.size + k] = c
        self.size += k

    def arrays(self) -> list[np.ndarray]:
        return [a[:self.size] for a in self._a]


class MinMaxStream:
    """`minmax_indices(x, budget)` of a series of `n` samples that arrives block by block.

    `feed` takes each block's times and values; `finish` returns the kept sample indices,
    times and values: those of `minmax_indices` on the whole series. It holds at most one
    bucket of samples besides what it keeps.
    """

    def __init__(self, n: int, budget: int) -> None:
        self.n = int(n)
        self.everything = self.n <= budget
        self.k = bucket_size(self.n, budget)
        self.m = self.n // self.k  # whole buckets; the rest is the tail bucket
        self._pos = 0              # sample index of the carry's first sample
        self._carry_t = np.empty(0)
        self._carry_x = np.empty(0)
        self._done = 0             # whole buckets reduced
        self._last = -1            # the last kept index (repeats are dropped)
        self._kept = _Columns(self.n if self.everything else 2 * self.m + 4, np.int64, float, float)
        self._end: tuple[float, float] | None = None
        self.seen = 0

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        """The next block: times `t` and values `x` of samples seen .. seen + len(x)."""
        if not len(x):
            return
        first = self.seen
        self.seen += len(x)
        self._end = (float(t[-1]), float(x[-1]))
        if self.everything:
            self._keep(np.arange(first, self.seen), np.array(t), np.array(x))
            return
        if first == 0:
            self._keep(np.zeros(1, np.int64), np.array(t[:1]), np.array(x[:1]))
        ct, cx = np.concatenate([self._carry_t, t]), np.concatenate([self._carry_x, x])
        whole = min(len(cx) // self.k, self.m - self._done)
        if whole:
            k = self.k
            body = cx[:whole * k].reshape(whole, k)
            lo, hi = np.argmin(body, axis=1), np.argmax(body, axis=1)
            a, b = np.minimum(lo, hi), np.maximum(lo, hi)
            rows = np.arange(whole)
            cols = np.stack([a, b], axis=1).ravel()
            at = np.repeat(rows, 2) * k + cols
            self._keep(self._pos + at, ct[at], cx[at])
            ct, cx = ct[whole * k:], cx[whole * k:]
            self._pos += whole * k
            self._done += whole
        self._carry_t, self._carry_x = ct, cx

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(indices, times, values) kept of the whole series, in time order."""
        if self.seen != self.n:
            raise RuntimeError(f"{self.seen} of {self.n} samples seen")  # a caller's bug, not an input
        if not self.everything:
            cx, ct = self._carry_x, self._carry_t
            if len(cx):
                at = np.sort([int(np.argmin(cx)), int(np.argmax(cx))])
                self._keep(self._pos + at, ct[at], cx[at])
            assert self._end is not None
            self._keep(np.array([self.n - 1]), np.array([self._end[0]]), np.array([self._end[1]]))
        idx, t, x = self._kept.arrays()
        return idx, t, x

    def _keep(self, idx: np.ndarray, t: np.ndarray, x: np.ndarray) -> None:
        new = np.diff(np.concatenate([[self._last], idx])) > 0
        if new.any():
            self._kept.append(idx[new], t[new], x[new])
            self._last = int(idx[new][-1])


class PeakStream:
    """`gyroviz.core.beat.peak_envelope` of a run that arrives block by block: per whole drive
    period, the time of its middle sample and the largest |phi| and |theta| (one row per
    period kept, the samples of one period held)."""

    def __init__(self, n: int, samples_per_period: int, dtau: float) -> None:
        from gyroviz.core.periods import whole_periods

        self.spp, self.dtau = int(samples_per_period), float(dtau)
        self.m = whole_periods(int(n), self.spp)
        self._carry = np.empty((2, 0))
        self._done = 0
        self._rows = _Columns(self.m, float, float)

    def feed(self, phi: np.ndarray, theta: np.ndarray) -> None:
        buf = np.hstack([self._carry, np.vstack([phi, theta])])
        whole = min(buf.shape[1] // self.spp, self.m - self._done)
        if whole > 0:
            body = buf[:, :whole * self.spp].reshape(2, whole, self.spp)
            self._rows.append(np.abs(body[0]).max(axis=1), np.abs(body[1]).max(axis=1))
            self._done += whole
            buf = buf[:, whole * self.spp:]
        self._carry = buf if self._done < self.m else np.empty((2, 0))

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tau of each period's middle sample, max |phi|, max |theta|); tau is simulate's grid
        k dtau, value for value."""
        phi, theta = self._rows.arrays()
        return (np.arange(len(phi)) * self.spp + self.spp // 2) * self.dtau, phi, theta


class ViewStream:
    """``callback(start, stop, tau, y)`` of a streamed `simulate` that logs a bounded view of
    the run into the Rerun recording `rec` (see the module's doc).

    Parameters
    ----------
    rr : module
        `rerun`.
    rec : rerun.RecordingStream
    params : Params
    model : str
        "cubic" or "exact" (for the mode energies).
    n : int
        The run's sample count.
    samples_per_period : int
    k, kt : float
        3D factors on phi, theta and on the substrate's turn.
    max_points, max_transforms : int
        The budgets of `log_run`.
    then : callable, optional
        The callback it wraps (a recorder's ``on_samples``): called first; its release mark
        is returned (without it, the block's end: this stream needs no earlier sample again).
    """

    def __init__(self, rr, rec, params, model: str, n: int, samples_per_period: int, *, k: float, kt: float,
                 max_points: int, max_transforms: int, then: Callable | None = None) -> None:
        from gyroviz.core.strobe import advance_for, thinned_instants
        from gyroviz.viewer.motion import APPARENT_HZ, substrate_stride
        from gyroviz.viewer.plots import ripple_budget

        self.rr, self.rec, self.params, self.model = rr, rec, params, model
        self.n, self.spp = int(n), int(samples_per_period)
        self.k, self.kt = float(k), float(kt)
        self.max_points = int(max_points)
        self._then = then
        dtau = params.drive_period / self.spp
        self.s = pose_stride(self.n, max_transforms, self.spp)
        self.s_sub = substrate_stride(self.s, self.n, self.kt, params.omega_z, dtau)
        ripple = min(self.max_points, ripple_budget(self.n, self.spp))
        self.series = {f"{E.PHI}/phi": MinMaxStream(self.n, self.max_points),
                       f"{E.THETA}/theta": MinMaxStream(self.n, self.max_points),
                       **{path: MinMaxStream(self.n, ripple) for path in (
                           f"{E.RATES}/dphi", f"{E.RATES}/dtheta", f"{E.ENERGY}/drive", f"{E.ENERGY}/sense",
                           f"{E.ENERGY_PARTS}/kin_drive", f"{E.ENERGY_PARTS}/pot_drive",
                           f"{E.ENERGY_PARTS}/kin_sense", f"{E.ENERGY_PARTS}/pot_sense")}}
        # the strobe instants of the whole run, thinned as log_motion thins them
        self.drive_hz = params.omega1 / params.drive_period
        self.advance = advance_for(APPARENT_HZ, self.drive_hz)
        self._at = thinned_instants((self.n - 1) * dtau, params.drive_period, self.advance, max_transforms)
        self._next_at = 0
        self._peaks = PeakStream(self.n, self.spp, dtau)  # for the beat
        self._strobe = _Columns(len(self._at), float, float)  # phi, theta at the strobe instants
        self._strobe_pending: list[np.ndarray] = []  # rows tau, phi, theta not sent yet
        self._strobe_waiting = 0
        self._prev: np.ndarray | None = None  # the last sample (tau, phi, dphi, theta, dtheta)
        self._angles = _Columns(-(-self.n // self.s), float, float)  # phi, theta at the pose samples
        self._pending: dict[str, list] = {body: [] for body in ("substrate", "gimbal", "plate")}
        self._waiting = dict.fromkeys(self._pending, 0)
        self.points: dict[str, int] = {}
        self.samples = 0

    def __call__(self, start: int, stop: int, tau: np.ndarray, y: np.ndarray):
        from gyroviz.core.equations import energies

        if start != self.samples or not start < stop <= self.n:  # a caller's bug, before anything is written
            raise RuntimeError(f"samples {start}..{stop} of {self.n} do not follow on from {self.samples}")
        mark = self._then(start, stop, tau, y) if self._then is not None else None
        t = tau[start:stop]
        phi, dphi, theta, dtheta = (y[i, start:stop] for i in range(4))
        e = energies(self.model, self.params, phi, dphi, theta, dtheta)
        e["drive"], e["sense"] = np.add(e["kin_drive"], e["pot_drive"]), np.add(e["kin_sense"], e["pot_sense"])
        values = {f"{E.PHI}/phi": phi, f"{E.THETA}/theta": theta, f"{E.RATES}/dphi": dphi,
                  f"{E.RATES}/dtheta": dtheta, f"{E.ENERGY}/drive": e["drive"], f"{E.ENERGY}/sense": e["sense"],
                  **{f"{E.ENERGY_PARTS}/{name}": e[name] for name in ("kin_drive", "pot_drive", "kin_sense",
                                                                     "pot_sense")}}
        for path, stream in self.series.items():
            stream.feed(t, values[path])
        self._peaks.feed(phi, theta)
        self._poses(start, stop, tau, y)
        self._strobe_block(start, stop, tau, y)
        self.samples = stop
        return mark if self._then is not None else stop

    # the 3D poses ---------------------------------------------------------------------------
    def _poses(self, start: int, stop: int, tau: np.ndarray, y: np.ndarray) -> None:
        omega1, wz = self.params.omega1, self.params.omega_z
        for body, s in (("substrate", self.s_sub), ("gimbal", self.s), ("plate", self.s)):
            idx = np.arange(-(-start // s) * s, stop, s)
            if not idx.size:
                continue
            if body == "substrate":
                angle = self.kt * wz * tau[idx]
            elif body == "gimbal":
                angle = self.k * y[0, idx]
                self._angles.append(y[0, idx], y[2, idx])
            else:
                angle = self.k * y[2, idx]
            self._pending[body].append((idx, tau[idx] / omega1, angle))
            self._waiting[body] += idx.size
        self._send(final=False)

    def _send(self, *, final: bool) -> None:
        from gyroviz.viewer.motion import AXES, send_poses

        rr = self.rr
        for body, parts in self._pending.items():
            if not parts or not (final or self._waiting[body] >= BATCH):
                continue
            self._pending[body], self._waiting[body] = [], 0
            idx, t, angle = (np.concatenate(p) for p in zip(*parts))
            send_poses(rr, self.rec, E.join("/", E.BODIES[body]), angle, AXES[body], t=t, sample=idx)
            self.points[E.BODIES[body]] = self.points.get(E.BODIES[body], 0) + idx.size

    def _strobe_block(self, start: int, stop: int, tau: np.ndarray, y: np.ndarray) -> None:
        """The strobe poses whose instants lie in this block (and the gap before it): each
        from the two samples around it, as `hermite` picks them from the whole run."""
        from gyroviz.core.strobe import hermite

        block = np.vstack([tau[start:stop], y[0, start:stop], y[1, start:stop], y[2, start:stop], y[3, start:stop]])
        if self._prev is not None:
            block = np.hstack([self._prev, block])
        last = block[0, -1]
        # an instant on the block's last sample waits for the next block: hermite takes the
        # interval that begins there (or, at the run's end, `finish` the last one)
        end = np.searchsorted(self._at, last, side="left")
        at = self._at[self._next_at:end]
        if at.size:
            self._strobe_poses(at, hermite(block[0], block[1], block[2], at), hermite(block[0], block[3], block[4], at))
            self._next_at = end
        self._prev = block[:, -2:]  # hermite's interval at the run's end is its last one

    def _strobe_poses(self, at: np.ndarray, phi: np.ndarray, theta: np.ndarray, final: bool = False) -> None:
        """Keep the strobe angles (for the clearance) and send the poses in batches."""
        from gyroviz.viewer.motion import AXES, TIMELINE_STROBE, send_poses

        self._strobe.append(phi, theta)
        self._strobe_pending.append(np.vstack([at, phi, theta]))
        self._strobe_waiting += at.size
        if not (final or self._strobe_waiting >= BATCH) or not self._strobe_pending:
            return
        tau, phi, theta = np.hstack(self._strobe_pending)
        self._strobe_pending, self._strobe_waiting = [], 0
        rr, p = self.rr, self.params
        for body, angle in (("substrate", self.kt * p.omega_z * tau), ("gimbal", self.k * phi),
                            ("plate", self.k * theta)):
            send_poses(rr, self.rec, E.join("/", E.BODIES[body]), angle, AXES[body], strobe=tau / p.omega1)
        key = f"{TIMELINE_STROBE}:poses"
        self.points[key] = self.points.get(key, 0) + tau.size

    # the end ---------------------------------------------------------------------------------
    def finish(self, result, envelope=None, steady=None, harmonic=None, *, name: str | None = None,
               notes=()) -> dict:
        """Log the rest once `result` (the `StreamedRun`) is complete, send the layout and
        return the logged point counts by entity. `envelope` is the slow flow drawn over the
        angles (None: `harmonic`, the run's own harmonic fit, if given); `steady` the end state
        for the summary (`SteadyStream.end_state`, `envelope` and `harmonic` too)."""
        from gyroviz.core.strobe import hermite
        from gyroviz.geometry import Geometry
        from gyroviz.geometry.clearance import drawing
        from gyroviz.viewer import plots
        from gyroviz.viewer.blueprint import build_blueprint
        from gyroviz.viewer.body_meshes import COLORS
        from gyroviz.viewer.motion import _log_scene, drawn_meshes, scene_size, scene_texts

        rr, rec, p = self.rr, self.rec, self.params
        if result.samples != self.n or self.samples != self.n:
            raise RuntimeError(f"view stream of {self.n} samples saw {self.samples}")
        assert self._prev is not None
        prev, at = self._prev, self._at[self._next_at:]  # the instants at the very end of the run
        self._strobe_poses(at, hermite(prev[0], prev[1], prev[2], at), hermite(prev[0], prev[3], prev[4], at),
                           final=True)
        self._send(final=True)
        kept = {path: s.finish() for path, s in self.series.items()}
        st, angles = self._strobe.arrays(), self._angles.arrays()

        d = drawing(Geometry(), self.k, np.concatenate([angles[0], st[0]]), np.concatenate([angles[1], st[1]]))
        meshes, _source = drawn_meshes(d.limit.gap_um if d.deepened else None)
        size = scene_size()
        label, motion_notes, strobe_text, true_text = scene_texts(self.k, self.kt, d, "Ω_z·t", self.drive_hz,
                                                                  self.advance * self.drive_hz)
        _log_scene(rr, rec, lambda path: E.join("/", path), meshes, size, label, strobe_text, true_text)

        # the panels' units from the kept values: their peaks are the run's
        v = {path: kv[2] for path, kv in kept.items()}
        peaks = SimpleNamespace(phi=v[f"{E.PHI}/phi"], theta=v[f"{E.THETA}/theta"], dphi=v[f"{E.RATES}/dphi"],
                                dtheta=v[f"{E.RATES}/dtheta"],
                                energy=SimpleNamespace(drive=v[f"{E.ENERGY}/drive"], sense=v[f"{E.ENERGY}/sense"]))
        if envelope is None and harmonic is not None:
            h = harmonic
            env_tau, a1, a2, env_label = h.tau, h.a1, h.a2, "harmonic fit of the run"
        elif envelope is not None:
            env_tau, a1, a2, env_label = envelope.tau, envelope.a1, envelope.a2, "slow flow"
        else:
            env_tau = a1 = a2 = np.zeros(0)
            env_label = ""
        scales = plots.choose_scales([peaks], [envelope])  # as log_run: the slow flow's peak counts, a fit's not
        colors = {"gimbal": COLORS["gimbal"], "plate": COLORS["plate"], **{b: m.color for b, m in meshes.items()}}
        out = plots.SeriesLog(rr, rec, "/", np.zeros(0), {}, self.points)
        for path, (color, width, unit) in plots.series_styles(colors).items():
            idx, t, x = kept[path]
            out.style(path, color, width, E.SERIES[path][0])
            out.send(path, idx, t / p.omega1, x, getattr(scales, unit))
        if len(env_tau):
            plots.log_envelopes(out, env_tau, a1, a2, env_label, scales.angle, p, self.spp, self.max_points)
        from gyroviz.core.beat import measure_beat
        from gyroviz.viewer.log import decimation
        from gyroviz.viewer.summary import markdown

        notes = [*notes, *motion_notes, "streamed: logged while it ran, no whole run held in memory"]
        text = markdown(result, beat_info=measure_beat(*self._peaks.finish(), p),
                        steady=steady, slow=envelope,
                        exaggerate=self.k, exaggerate_turn=self.kt,
                        decimation=decimation(self.s, self.series[f"{E.PHI}/phi"].k), name=name, notes=notes)
        rr.log(E.join("/", E.SUMMARY), rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True,
               recording=rec)
        rec.send_blueprint(build_blueprint(exaggerate=self.k, exaggerate_turn=self.kt, response_plot=False,
                                           residuals=False, scales=scales, size=size),
                           make_active=True, make_default=True)
        return dict(self.points)
