"""MCAP recordings of gyroviz runs: write while simulating, load bit-exact, list, recover, compare.

Recording API (the contract `gyroviz run` and `gyroviz simulate --record` use)
------------------------------------------------------------------------------
::

    from gyroviz.recording import Recorder

    with Recorder("recordings", name=None, preset="paper", params=params, model="cubic",
                  solver={"tau_end": 4e5, "samples_per_period": 32, "rtol": 1e-10, "atol": 1e-14},
                  config={...}) as recorder:
        run = simulate(params, 4e5, model="cubic", callback=recorder.on_samples)
        recorder.finish(run, envelope)          # envelope: slow-flow Envelope, or None
    print(recorder.path)                        # recordings/paper-20250101-120000.mcap

- ``Recorder(...)`` checks and reserves the name at once, before anything is simulated:
  an explicit ``name`` whose ``NAME.mcap`` or ``NAME.mcap.part`` exists raises
  `RecordingError`; a name made from the preset and a timestamp gets a ``-2``, ``-3``...
  suffix instead. ``recorder.path`` is the final ``NAME.mcap``, ``recorder.part_path`` the
  ``NAME.mcap.part`` being written.
- Entering the block creates ``NAME.mcap.part`` (exclusively) and writes the header, the
  Metadata record ``gyroviz`` (parameters as exact float reprs, preset, model, solver
  settings, gyroviz version), the ``config.json`` attachment and the mesh scene.
- ``recorder.on_samples(start, stop, tau, y)`` is the `simulate` callback: it writes the new columns
  ``y[:, start:stop]`` (rows phi, dphi, theta, dtheta) as they come; a chunk goes to disk as
  soon as it fills, with the decimated plot and /tf messages among those samples. `tau`
  and `y` are the run's whole arrays (the same length at every call: it sets the views'
  stride), kept by reference until written, so they must not be overwritten (simulate's
  output never is). It may be called from another thread (simulate's helper thread);
  closing waits for a call under way.
- ``recorder.finish(run, envelope=None)`` writes the last samples and views, the envelope
  channel (the caller's slow flow or harmonic envelope; ``envelope=None`` writes none: the
  recorder computes nothing), the closing Metadata record ``gyroviz.status``
  with ``status=complete`` and the solver statistics, the summary; fsyncs, and moves
  ``NAME.mcap.part`` to ``NAME.mcap`` without overwriting anything. It returns ``recorder.path``.
- ``rate=profile`` (a `RateProfile`, for a run simulated with it) stores the profile in the
  metadata and omega_z, its derivative and the substrate's yaw psi beside every sample as they
  come (/gyroviz/rate); /tf turns the substrate by psi. ``finish(run, envelope, sensor=trace)``
  adds the demodulated output (`gyroviz.core.sensor.SensorTrace`) on /gyroviz/sensor.
- ``exaggerate=K`` scales phi and theta in the /tf frames only (`gyroviz run` passes the
  viewer's factor); the samples are always exact.
- If the block exits with an exception (a `SimulationError`, Ctrl-C...), or without
  ``finish``, the samples written so far are closed as a valid MCAP file with the status
  ``failed`` (with the error message), ``interrupted`` (Ctrl-C, SIGTERM) or ``unfinished``; it stays
  ``NAME.mcap.part`` and is never renamed to ``NAME.mcap``. The exception propagates.
  ``gyroviz list`` shows it as incomplete, ``gyroviz recover`` turns it into a recording.
- A process killed outright (SIGKILL, power cut) leaves a truncated ``NAME.mcap.part``;
  `recover` rebuilds a valid ``NAME.mcap`` from it, marked incomplete, holding every
  complete chunk.
- While the file is open its writer holds an exclusive ``flock`` on it: `list`, `recover`,
  `load` and `clean` see it is live (and the writer's PID) and leave it alone.
- A run refused for its options before its first sample (a `ParameterError` from
  `simulate`) leaves no file; one whose nanosecond log times would overflow is refused by
  ``Recorder(...)`` itself, before any file exists.

Reading
-------
``load(path) -> Recording`` (also ``gyroviz.load``) validates every CRC and returns
``Recording(run, envelope, params, metadata, ...)``; ``run`` is a `gyroviz.Run` equal to
the simulated one bit for bit. Damaged, truncated, empty or non-MCAP files raise one
`RecordingError` naming the file and what is wrong.

See docs/recording.md for the channels and the file layout.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {
    "Recorder": "gyroviz.recording.writer",
    "default_name": "gyroviz.recording.writer",
    "load": "gyroviz.recording.reader",
    "Recording": "gyroviz.recording.reader",
    "read_info": "gyroviz.recording.reader",
    "recover": "gyroviz.recording.recovery",
    "list_recordings": "gyroviz.recording.listing",
    "RecordingInfo": "gyroviz.recording.listing",
    "export": "gyroviz.recording.export",
    "plan_clean": "gyroviz.recording.cleaning",
    "compare": "gyroviz.recording.comparison",
    "Comparison": "gyroviz.recording.comparison",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gyroviz.recording' has no attribute {name!r}")


__all__ = list(_LAZY)
