"""Fixtures the test files share: the command line run two ways, and the long reference runs.

Marker ``slow`` (registered in pyproject.toml): tests that take more than a few seconds (a wheel build, full-model runs to
steady state, long sweeps). ``pytest -m "not slow"`` leaves them out.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class CliResult:
    """What one gyroviz command did: exit code, standard output and standard error."""

    rc: int
    stdout: str
    stderr: str

    @property
    def returncode(self) -> int:
        return self.rc


def _env() -> dict[str, str]:
    # the subprocess imports this source tree, whatever the working directory
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    return env


@pytest.fixture(scope="session")
def gyroviz_cli():
    """``gyroviz_cli(*args, check_rc=None, cwd=None)``: run ``python -m gyroviz ARGS`` in a new
    process (as a user would: real exit code, no state shared with the tests)."""

    def run(*args: str, check_rc: int | None = None, cwd: str | Path | None = None,
            timeout: float = 300) -> CliResult:
        proc = subprocess.run([sys.executable, "-m", "gyroviz", *map(str, args)], capture_output=True,
                              text=True, timeout=timeout, env=_env(), cwd=cwd)
        if check_rc is not None:
            assert proc.returncode == check_rc, proc.stderr
        return CliResult(proc.returncode, proc.stdout, proc.stderr)

    return run


@pytest.fixture
def cli(capsys):
    """``cli(*args)``: run ``gyroviz.cli.main(ARGS)`` in this process (fast; captures output)."""
    import signal

    from gyroviz.cli import main

    handler = signal.getsignal(signal.SIGTERM)    # main installs its own; give pytest its back

    def run(*args: str, check_rc: int | None = None) -> CliResult:
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:              # argparse's usage errors
            rc = exc.code if isinstance(exc.code, int) else 1
        out = capsys.readouterr()
        if check_rc is not None:
            assert rc == check_rc, out.err
        return CliResult(rc, out.out, out.err)

    yield run
    signal.signal(signal.SIGTERM, handler)


@pytest.fixture(scope="session")
def paper_steady():
    """The paper's Sec. 5 case from rest to steady state (tau 0..4e5, the preset's length)."""
    from gyroviz import preset, simulate

    return simulate(preset("paper"), 4e5)


@pytest.fixture(scope="session")
def paper_tau():
    """16 samples per drive period over tau 0..3e5."""
    return np.arange(0.0, 3.0e5, 2 * np.pi / 16)
