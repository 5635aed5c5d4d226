"""`Recorder`: writes a run to ``NAME.mcap`` while `simulate` produces it.

The samples are written in the callback, a chunk as soon as `channels.CHUNK_SAMPLES` of them
have come, straight from simulate's arrays (`mcapfile.McapWriter`: no copies), together with
the decimated views (plot samples, 3D frames) among them. `simulate` runs the callback on a
helper thread, so all this overlaps the integration; `finish` adds the envelope and the
closing records. See the package docstring for the contract and docs/recording.md for the
file layout.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import shutil
import threading
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gyroviz import filelock
from gyroviz.core.jsonable import jsonable
from gyroviz.core.params import PARAM_NAMES, Params
from gyroviz.core.settings import SolverSettings
from gyroviz.errors import ParameterError, RecordingError
from gyroviz.files import publish
from gyroviz.recording import channels, foxglove_scene
from gyroviz.recording.mcapfile import McapWriter, create_exclusive

SUFFIX, PART = ".mcap", ".mcap.part"
CLOSE_WAIT = 10.0  # seconds closing waits for samples being written on another thread
_NAME_OK = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+=-]*")
# NAME.mcap.part, NAME.rrd.part, NAME-replay.rrd.part, NAME-recovered.mcap.recovering: all
# within the 255 bytes a file name may have on common filesystems
MAX_NAME = 200


def default_name(preset: str | None, when: _dt.datetime | None = None) -> str:
    """``PRESET-YYYYMMDD-HHMMSS`` (local time): the name of a recording without ``--name``."""
    when = when or _dt.datetime.now()
    return f"{preset or 'run'}-{when:%Y%m%d-%H%M%S}"


COMPRESSIONS = ("", "zstd", "lz4")


def check_name(name) -> None:
    """Refuse a recording name that is not a plain, short file stem."""
    if name is None:
        return
    if not (isinstance(name, str) and _NAME_OK.fullmatch(name)):
        raise ParameterError(f"name={name!r} is not allowed: letters, digits and . _ + = - "
                             "(starting with a letter or digit), no path separators or spaces")
    if len(name.encode()) > MAX_NAME:
        raise ParameterError(f"name of {len(name.encode())} bytes is not allowed: at most {MAX_NAME}")


def open_writer(fd: int, compression: str = "") -> McapWriter:
    return McapWriter(fd, library=f"gyroviz {_version()}", compression=compression)


class Recorder:
    """Record a run to ``OUT_DIR/NAME.mcap`` while it is simulated.

    Parameters
    ----------
    out_dir : path, default "recordings"
        Folder of the recording; created if missing.
    name : str, optional
        File stem. Default: ``PRESET-YYYYMMDD-HHMMSS``, made unique with ``-2``, ``-3``...
        An explicit name that exists (as ``.mcap`` or ``.mcap.part``) raises `RecordingError`:
        recordings are never overwritten.
    params : Params
        Parameters of the run.
    preset : str, optional
        Preset the parameters came from (stored; shown by ``gyroviz list``).
    model : str, optional
        "cubic" or "exact" (default: the settings' model, else "cubic").
    solver : SolverSettings or mapping, optional
        The run's `gyroviz.core.settings.SolverSettings` (tau_end, samples_per_period, rtol,
        atol are stored as exact reprs); a mapping of some of those keys is stored as given.
    config : mapping, optional
        The full configuration (CLI options, config-file values...), stored with the rest
        as the JSON attachment ``config.json``.
    exaggerate : float, default 1
        Factor on phi and theta in the /tf frames only; the samples are always exact.
    max_frames : int, default 1024
        At most this many decimated samples on /gyroviz/plot and /tf.
    meshes : mapping of str to bytes, optional
        Body name -> GLB bytes; default ``assets/*.glb`` (or placeholder boxes).
    compression : {"", "zstd", "lz4"}
        MCAP chunk compression of the sample chunks (default none: see docs/recording.md
        for what each saves and costs).
    rate : RateProfile, optional
        The run's input-rate profile (`simulate(..., rate=...)`): its definition goes into the
        metadata (``rate.profile``, JSON with exact floats), and omega_z, its derivative and
        the substrate's yaw psi at every sample onto /gyroviz/rate as the samples come; the
        /tf substrate frame turns by psi.

    Attributes
    ----------
    path : Path
        The finished recording ``NAME.mcap`` (exists after `finish`).
    part_path : Path
        ``NAME.mcap.part``, the file being written.
    status : str
        "" while open; then "complete", "failed", "interrupted" or "unfinished".
    """

    def __init__(self, out_dir: str | os.PathLike = "recordings", name: str | None = None, *,
                 params: Params, preset: str | None = None, model: str | None = None,
                 solver: SolverSettings | Mapping[str, Any] | None = None, config: Mapping[str, Any] | None = None,
                 exaggerate: float = 1.0, max_frames: int = channels.MAX_FRAMES,
                 meshes: Mapping[str, bytes] | None = None, compression: str = "", rate=None) -> None:
        from gyroviz.core.rate import RateProfile

        if not isinstance(params, Params):
            raise ParameterError(f"params={params!r} is not allowed: a gyroviz Params is required")
        if isinstance(exaggerate, bool) or not (isinstance(exaggerate, (int, float)) and math.isfinite(exaggerate)
                                                and exaggerate > 0):
            raise ParameterError(f"exaggerate={exaggerate!r} is not allowed: a finite number > 0")
        if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
            raise ParameterError(f"max_frames={max_frames!r} is not allowed: an integer >= 2")
        if rate is not None and not isinstance(rate, RateProfile):
            raise ParameterError(f"rate={rate!r} is not allowed: a gyroviz RateProfile or None")
        self.rate = rate
        self._rate_carry: tuple | None = None  # the last recorded sample's (tau, omega_z, d omega_z, psi)
        check_name(name)
        record: Mapping[str, Any]
        self.settings: SolverSettings | None
        if isinstance(solver, SolverSettings):
            if model is not None and model != solver.model:
                raise ParameterError(f"model={model!r} is not allowed: the solver settings are for {solver.model!r}")
            self.settings, model, record = solver, solver.model, solver.record()
        else:
            self.settings, record = None, solver or {}
        model = model or "cubic"
        if "tau_end" in record:  # before any file exists: a run whose log times overflow is refused
            channels.check_time_span(record["tau_end"], params.omega1)
        if compression not in COMPRESSIONS:
            raise ParameterError(f"compression={compression!r} is not allowed: one of {', '.join(map(repr, COMPRESSIONS))}")
        self.compression = compression
        self.out_dir = Path(out_dir)
        self.params, self.preset, self.model = params, preset, model
        self.solver = dict(record)
        self.config = dict(config or {})
        self.exaggerate = float(exaggerate)
        self.max_frames = max_frames
        self.meshes = meshes
        self.created = _dt.datetime.now().astimezone()
        self._auto_name = name is None
        self.name = self._unique(name or default_name(preset, self.created.replace(tzinfo=None)))
        self.status = ""
        self._writer: McapWriter | None = None
        self._channels: channels.Channels | None = None
        self._tau: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._lock = threading.Lock()  # on_samples may come from simulate's helper thread
        self._stride: int | None = None  # of the decimated views, and the run's length: from the first samples
        self._n: int | None = None
        self._written = 0  # samples handed over, contiguous from 0
        self._flushed = 0  # of which written to the file
        self._viewed = 0  # of which the decimated views are written

    # Names --------------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self.out_dir / f"{self.name}{SUFFIX}"

    @property
    def part_path(self) -> Path:
        return self.out_dir / f"{self.name}{PART}"

    def _unique(self, name: str) -> str:
        def taken(stem):
            return any((self.out_dir / f"{stem}{s}").exists() for s in (SUFFIX, PART))

        if not taken(name):
            return name
        if not self._auto_name:
            which = next(self.out_dir / f"{name}{s}" for s in (SUFFIX, PART) if (self.out_dir / f"{name}{s}").exists())
            raise RecordingError(f"recording {str(which)!r} already exists; recordings are never "
                                 "overwritten: choose another --name or --out folder")
        k = 2
        while taken(f"{name}-{k}"):
            k += 1
        return f"{name}-{k}"

    # Context manager ------------------------------------------------------------------------
    def __enter__(self) -> Recorder:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        if not self.status:
            if exc_type is None:
                self.abort("unfinished", "the recording block ended without Recorder.finish()")
            elif issubclass(exc_type, KeyboardInterrupt):
                self.abort("interrupted", "Ctrl-C")
            elif issubclass(exc_type, SystemExit) and exc.code == 143:  # the command line's SIGTERM
                self.abort("interrupted", "SIGTERM")
            elif issubclass(exc_type, ParameterError) and self._written == 0:
                self.discard()  # refused before its first sample: nothing was recorded
            else:
                self.abort("failed", f"{exc_type.__name__}: {exc}")
        return False

    def open(self) -> Recorder:
        """Create ``NAME.mcap.part``; write the header, metadata, configuration and meshes."""
        if self._writer is not None:
            raise RecordingError(f"recording {str(self.part_path)!r} is already open")
        self._check_space()
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            while True:
                try:
                    fd = create_exclusive(self.part_path)
                    filelock.hold(fd)  # until the file is closed: readers see it is live
                    break
                except FileExistsError:
                    if not self._auto_name:
                        raise RecordingError(f"recording {str(self.part_path)!r} already exists; "
                                             "recordings are never overwritten") from None
                    self.name = self._unique(self.name)
        except OSError as exc:
            raise RecordingError(f"cannot create a recording in {str(self.out_dir)!r}: "
                                 f"{exc.strerror or exc}") from None
        w = None
        try:
            w = open_writer(fd, self.compression)
            config = json.dumps(self._configuration(), indent=2).encode()
            # The mcap reader skips attachment CRCs: keep one in the sealed metadata.
            w.add_metadata(channels.META_RUN, channels.sealed({**self._metadata(), "config_crc32": str(zlib.crc32(config))}))
            w.add_attachment(channels.CONFIG_ATTACHMENT, "application/json", config,
                             create_time=channels.ns(self.created.timestamp()))
            self._channels = channels.register(w, self.exaggerate, self._rate_json())
            glbs = dict(self.meshes) if self.meshes is not None else foxglove_scene.mesh_glbs()[0]
            channels.write_scene(w, self._channels, glbs)
        except BaseException as exc:
            # nothing recorded yet: leave no file behind
            try:
                if w is not None:
                    w.close()
                else:
                    os.close(fd)
            except OSError:
                pass
            self.part_path.unlink(missing_ok=True)
            if isinstance(exc, OSError):
                raise RecordingError(f"cannot write {str(self.part_path)!r}: {exc.strerror or exc}") from None
            raise
        self._writer = w
        return self

    def _check_space(self) -> None:
        """Refuse, before any file exists, a run whose recording would not fit on the disk."""
        if self.settings is None:
            return
        n = self.settings.samples(self.params.drive_period)
        need = channels.recording_bytes(n, self.rate is not None)
        folder = next((p for p in (self.out_dir, *self.out_dir.absolute().parents) if p.is_dir()), Path("."))
        try:
            free = shutil.disk_usage(folder).free
        except OSError:  # no answer: the writes will say what is wrong
            return
        if need > free:
            raise RecordingError(f"a recording of {n:,} samples needs about {need / 1e9:.3g} GB in "
                                 f"{str(self.out_dir)!r}, which has {free / 1e9:.3g} GB free; shorten the run "
                                 "(--tau-end), lower --samples-per-period or choose another --out folder")

    # Samples --------------------------------------------------------------------------------
    def on_samples(self, start: int, stop: int, tau: np.ndarray, y: np.ndarray) -> int:
        """`simulate` callback: record samples ``[start, stop)``; rows of `y`: phi, dphi, theta, dtheta.

        `tau` and `y` are the run's whole arrays, the same length at every call, as simulate
        passes them: their length sets the stride of the decimated views, which are written
        with the samples. They are kept by reference until the samples are written: pass
        arrays that are not overwritten afterwards (simulate's never are). Safe to call from
        another thread than the one that closes the recording (simulate calls it from its
        helper thread): closing waits for a call under way.

        Returns the index below which no sample is read again (a streamed `simulate` gives
        those back): samples from there on, less than one chunk, wait for the next call.
        """
        with self._lock:
            if self._writer is None or self.status:
                raise RecordingError(f"recording {str(self.part_path)!r} is not open: "
                                     "use it inside 'with Recorder(...)'")
            if start != self._written or stop <= start:
                raise ParameterError(f"samples {start}..{stop} are not allowed: they must follow on from {self._written}")
            if self._stride is None:
                self._n = len(tau)
                if self.settings is not None and self._n != self.settings.samples(self.params.drive_period):
                    raise RecordingError(f"tau of {len(tau)} samples is not allowed: the solver settings give "
                                         f"{self.settings.samples(self.params.drive_period)}")
                self._stride = channels.views_stride(tau, self.solver.get("samples_per_period"),
                                                   self.params.drive_period, self.max_frames)
            elif len(tau) != self._n:
                raise ParameterError(f"tau of {len(tau)} samples is not allowed: the first call's had {self._n}; "
                                     "pass the run's whole time grid at every call, as simulate does")
            self._tau, self._y, self._written = tau, y, stop
            full = stop - stop % channels.CHUNK_SAMPLES  # whole chunks only: a kill loses at most one
            if full > self._flushed:
                try:
                    self._flush(full)
                except OSError as exc:
                    self._fail(exc)
            return min(self._flushed, self._viewed)

    def _flush(self, stop: int) -> None:
        w, ch = self._writer, self._channels
        # samples come only after open() and the first on_samples, which set all four
        assert w is not None and ch is not None and self._tau is not None and self._y is not None
        assert self._stride is not None
        start = self._flushed
        psi = None
        if stop > start:
            rate = None
            if self.rate is not None:
                # the yaw is carried on from the last recorded sample: the views below take
                # it from these columns when they start where the samples do
                *rate, carry = self.rate.psi_columns(self._tau[start:stop], self._rate_carry)
                psi = rate[2]
            channels.write_samples(w, ch, start, stop, self._tau, self._y, self.params.omega1, rate)
            if self.rate is not None:
                self._rate_carry = carry
            self._flushed = stop  # before the views: if they fail, closing must not write these again
        if self.rate is not None and self._viewed != start:
            # views behind the samples (a views write that failed other than on the disk, then
            # closing): the carried yaw starts too late for them, so it is integrated from tau = 0
            psi = self.rate.psi(self._tau[:stop])[self._viewed:]
        channels.write_views(w, ch, self._tau, self._y, self._viewed, stop, self.params, self._stride, self.exaggerate,
                             psi)
        self._viewed = stop

    # Closing --------------------------------------------------------------------------------
    def finish(self, run, envelope=None, sensor=None) -> Path:
        """Write the last samples, the envelope and the closing status; move the file to ``NAME.mcap``.

        Parameters
        ----------
        run : Run or StreamedRun
            The result of the `simulate` call that fed `on_samples` (its length and
            statistics are used; a streamed run's samples are not needed).
        envelope : Envelope or HarmonicEnvelope, optional
            The envelope to store (anything with tau, a1, a2, Psi1, Psi2), computed by the
            caller: the recorder only writes what it is given. None: no envelope channel
            (readers then fall back to the run's own per-period harmonic envelope).
        sensor : SensorTrace, optional
            The demodulated output of a run under a rate profile
            (`gyroviz.core.sensor.sensor_trace`), written to /gyroviz/sensor.

        Returns
        -------
        Path
            `path`, the finished recording.
        """
        if self._writer is None or self.status:
            raise RecordingError(f"recording {str(self.part_path)!r} is not open")
        if len(run) != self._written:
            self.abort("failed", f"the run has {len(run)} samples but {self._written} were recorded")
            raise RecordingError(f"recording {str(self.part_path)!r}: the run has {len(run)} samples but "
                                 f"{self._written} were recorded; pass Recorder.on_samples as simulate's callback")
        if sensor is not None and self.rate is None:
            self.abort("failed", "a sensor output was given for a run without a rate profile")
            raise ParameterError("sensor= is not allowed for a run recorded without rate=: the demodulated "
                                 "output belongs to a run under a rate profile")
        if not self._close("complete", "", run.stats, None if envelope is None else (_kind(envelope), envelope),
                           sensor):
            raise RecordingError(f"recording {str(self.part_path)!r}: samples were still being written after "
                                 f"{CLOSE_WAIT:g} s; the file is left as it is ('gyroviz recover' rebuilds it)")
        publish(self.part_path, self.path)
        return self.path

    def discard(self) -> None:
        """Close and remove ``NAME.mcap.part`` of a run that was refused before its first
        sample (its options): nothing was recorded, and the name stays free."""
        if self._writer is not None and not self.status and self._written == 0:
            self.status = "discarded"
            try:
                self._writer.close()
            except OSError:
                pass
            self.part_path.unlink(missing_ok=True)

    def abort(self, status: str = "failed", message: str = "") -> None:
        """Close the file as a valid MCAP with `status`, left at ``NAME.mcap.part``."""
        if self._writer is not None and not self.status:
            self._close(status, message, None, None)

    def _close(self, status: str, message: str, stats, envelope, sensor=None) -> bool:
        """Close the file with `status`; False if a write under way held it too long."""
        # After a call of on_samples under way on another thread; one that hangs (a stuck
        # disk) gets CLOSE_WAIT seconds, then the file is left as it is, for `recover`.
        if not self._lock.acquire(timeout=CLOSE_WAIT):
            self.status = self.status or "failed"
            return False
        try:
            if not self.status:
                self._close_locked(status, message, stats, envelope, sensor)
        finally:
            self._lock.release()
        return True

    def _close_locked(self, status: str, message: str, stats, envelope, sensor=None) -> None:
        self.status = status
        w, ch = self._writer, self._channels
        assert w is not None and ch is not None  # closing comes after open()
        info = {"status": status, "message": message, "samples": str(self._written),
                "tau_last": repr(float(self._tau[self._written - 1])) if self._tau is not None and self._written else "nan",
                "finished": _dt.datetime.now().astimezone().isoformat()}
        if stats is not None:
            info.update({f"stats.{k}": repr(getattr(stats, k))
                         for k in ("steps", "rejected", "nfev", "elapsed_s", "rtol", "atol")})
        try:
            if self._written > self._viewed:
                self._flush(self._written)
            if self._written:
                info["stride"] = str(self._stride)
            if envelope is not None:
                kind, env = envelope
                channels.write_envelope(w, ch, kind, env, self.params.omega1)
            if sensor is not None:
                channels.write_sensor(w, ch, sensor, self.params.omega1)
            info["messages"] = json.dumps(w.counts_by_topic(), sort_keys=True)
            w.add_metadata(channels.META_STATUS, channels.sealed(info))
            w.finish()
        except OSError as exc:
            self._fail(exc)
        finally:
            w.close()

    def _fail(self, exc: OSError):
        self.status = self.status or "failed"
        try:
            if self._writer is not None:
                self._writer.close()
        except OSError:
            pass
        raise RecordingError(f"cannot write {str(self.part_path)!r}: {exc.strerror or exc}") from None

    # Records -----------------------------------------------------------------------------------
    def _metadata(self) -> dict[str, str]:
        meta = {"name": self.name, "created": self.created.isoformat(), "gyroviz_version": _version(),
                "schema_version": channels.SCHEMA_VERSION, "preset": self.preset or "", "model": self.model,
                "exaggerate": repr(self.exaggerate), "block_samples": str(channels.BLOCK),
                "channels": channels.promise(self.rate is not None)}
        profile = self._rate_json()
        if profile is not None:
            meta["rate.profile"] = profile
        # repr of a float is the shortest string that reads back to the same double
        meta.update({f"params.{k}": repr(getattr(self.params, k)) for k in PARAM_NAMES})
        meta.update({f"solver.{k}": repr(v) for k, v in self.solver.items()})
        return meta

    def _rate_json(self) -> str | None:
        """The profile's definition, nondimensional: JSON floats are written as their repr,
        so it reads back to the same doubles."""
        return None if self.rate is None else json.dumps(self.rate.to_dict(), sort_keys=True)

    def _configuration(self) -> dict:
        return {"name": self.name, "preset": self.preset, "model": self.model,
                "params": self.params.to_dict(), "solver": jsonable(self.solver, nonfinite="repr"),
                "config": jsonable(self.config, nonfinite="repr"), "exaggerate": self.exaggerate,
                "gyroviz_version": _version(), "created": self.created.isoformat()}


def _kind(envelope) -> str:
    """The envelope channel's kind: a slow flow, or a run's harmonic fit."""
    return "slowflow" if hasattr(envelope, "phase1") else "harmonic"


def _version() -> str:
    from gyroviz import __version__

    return __version__
