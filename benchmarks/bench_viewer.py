"""Cost of `log_run` against bare `rr.send_columns` of the same arrays (issue 5: ratio <= 1.5).

The baseline replays, into a fresh .rrd, exactly the `send_columns` calls that `log_run` made
(captured once), so both sides send the same bytes; `log_run` additionally computes the
poses, energies, decimation, residuals and response drawing, and logs the static parts.
Both are timed to the end of `flush()` (the data on disk). Default: the paper preset,
2 037 184 samples (`gyroviz run` with no arguments).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _setup(preset: str):
    from gyroviz.core.detuning import detuning_window
    from gyroviz.core.response import frequency_response
    from gyroviz.core.simulate import simulate
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.presets import get_preset

    pr = get_preset(preset)
    params = pr.params
    run = simulate(params, pr.tau_end)
    env = slow_flow(params, tau=np.arange(0.0, pr.tau_end, params.drive_period))
    branches = None
    if params.f0 > 0:
        lo, hi = detuning_window(params, float(env.a1.max()))
        branches = frequency_response(params, np.linspace(lo, hi, 401))
    return run, env, branches


def _stream(tmp: Path, tag: str):
    import rerun as rr

    path = tmp / f"{tag}.rrd"
    path.unlink(missing_ok=True)
    rec = rr.RecordingStream("gyroviz-bench", recording_id=tag)
    rec.save(path)
    return rec, path


def time_log_run(run, env, branches, tmp: Path, tag: str, fresh_energy: bool = False) -> tuple[float, float]:
    """(wall, CPU) seconds of log_run + flush; `fresh_energy` also recomputes Run.energy."""
    from gyroviz.viewer import log_run

    if fresh_energy:
        run.__dict__.pop("energy", None)
    else:
        run.energy  # noqa: B018 - a Run property, cached: data of the run, like phi
    rec, _ = _stream(tmp, tag)
    t0, c0 = time.perf_counter(), time.process_time()
    log_run(run, env, branches, recording=rec)
    rec.flush()
    elapsed = time.perf_counter() - t0, time.process_time() - c0
    rec.disconnect()
    return elapsed


def capture_calls(run, env, branches, tmp: Path) -> list:
    """The (entity, indexes, columns) of every send_columns call log_run makes."""
    import rerun as rr

    from gyroviz.viewer import log_run

    calls = []
    real = rr.send_columns

    def spy(entity_path, indexes, columns, **kw):
        indexes, columns = list(indexes), list(columns)
        calls.append((entity_path, indexes, columns))
        return real(entity_path, indexes=indexes, columns=columns, **kw)

    rr.send_columns = spy
    try:
        rec, _ = _stream(tmp, "capture")
        log_run(run, env, branches, recording=rec)
        rec.flush()
        rec.disconnect()
    finally:
        rr.send_columns = real
    return calls


def time_bare(calls, tmp: Path, tag: str) -> tuple[float, float]:
    import rerun as rr

    rec, _ = _stream(tmp, tag)
    t0, c0 = time.perf_counter(), time.process_time()
    for entity, indexes, columns in calls:
        rr.send_columns(entity, indexes=indexes, columns=columns, recording=rec)
    rec.flush()
    elapsed = time.perf_counter() - t0, time.process_time() - c0
    rec.disconnect()
    return elapsed


def main(preset: str = "paper", repeats: int = 5) -> float:
    with tempfile.TemporaryDirectory(prefix="gyroviz-bench-") as d:
        tmp = Path(d)
        t0 = time.perf_counter()
        run, env, branches = _setup(preset)
        print(f"bench_viewer: preset {preset}, {len(run):,} samples (setup {time.perf_counter() - t0:.1f} s)")
        calls = capture_calls(run, env, branches, tmp)
        print(f"  {len(calls)} send_columns calls")
        bare, full, fresh = [], [], []
        for i in range(repeats):  # interleaved, so load on the machine hits all alike
            bare.append(time_bare(calls, tmp, f"bare{i}"))
            full.append(time_log_run(run, env, branches, tmp, f"full{i}"))
            fresh.append(time_log_run(run, env, branches, tmp, f"fresh{i}", fresh_energy=True))
        size = os.path.getsize(tmp / f"full{repeats - 1}.rrd") / 1e6

        def med(rows, j):
            return statistics.median(r[j] for r in rows)

        for label, rows in (("bare rr.send_columns (same arrays)", bare), ("log_run", full),
                            ("log_run + Run.energy computed", fresh)):
            print(f"  {label:34s}: median wall {med(rows, 0):.3f} s, CPU {med(rows, 1):.3f} s  "
                  f"(wall {', '.join(f'{r[0]:.2f}' for r in rows)})")
        ratio = med(full, 0) / med(bare, 0)
        print(f"  ratio log_run / bare: wall {ratio:.2f}, CPU {med(full, 1) / med(bare, 1):.2f} (goal <= 1.5); "
              f"with Run.energy: wall {med(fresh, 0) / med(bare, 0):.2f}, CPU {med(fresh, 1) / med(bare, 1):.2f}; "
              f".rrd {size:.0f} MB")
        return ratio


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["paper"]))
