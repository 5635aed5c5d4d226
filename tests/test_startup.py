"""The command line starts light: only the module of the command run is imported, and the
`device` preset's parameters come from a cache that gives the computed values exactly."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("numba", "llvmlite", "scipy", "trimesh", "rerun", "mcap", "matplotlib")


def _run_cli(args, cache):
    """Run `gyroviz ARGS` in a fresh interpreter; (stdout, the heavy packages it imported)."""
    probe = ("import sys, contextlib, io\nfrom gyroviz.cli import main\nout = io.StringIO()\n"
             "with contextlib.redirect_stdout(out):\n    try:\n        main(sys.argv[1:])\n"
             "    except SystemExit:\n        pass\n"
             f"print(out.getvalue()); print('HEAVY:', *(m for m in {HEAVY!r} if m in sys.modules))")
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", probe, *args], env=env, capture_output=True, text=True,
                          timeout=300, check=True)
    text, heavy = proc.stdout.rstrip("\n").rsplit("\nHEAVY:", 1)
    return text, heavy.split()


def test_help_lists_every_command_without_importing_numba_trimesh_or_rerun(tmp_path):
    from gyroviz.cli import SUMMARIES

    text, heavy = _run_cli(["--help"], tmp_path)
    assert heavy == []
    for entries in SUMMARIES.values():
        for command, _ in entries:
            assert f"    {command}" in text


def test_presets_with_a_warm_cache_loads_no_geometry_and_prints_the_computed_device(tmp_path):
    from gyroviz.geometry import device_params

    first, heavy_first = _run_cli(["presets", "--json"], tmp_path)
    assert "trimesh" in heavy_first  # cold cache: computed from the meshes
    second, heavy = _run_cli(["presets", "--json"], tmp_path)
    assert "trimesh" not in heavy and "numba" not in heavy
    assert json.loads(second) == json.loads(first)
    assert json.loads(second)["device"]["params"] == device_params().to_dict()


def test_a_damaged_device_cache_file_is_computed_again(tmp_path, monkeypatch):
    from gyroviz import device_cache
    from gyroviz.geometry import device_params

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    device_cache.device_params()
    (path,) = (tmp_path / "gyroviz").glob("device-params-*.json")
    for damage in ('{"omega1": "x"', '{"nope": 1}', json.dumps({**device_params().to_dict(), "c1": -1.0})):
        path.write_text(damage)
        assert device_cache.device_params() == device_params()
    assert json.loads(path.read_text()) == device_params().to_dict()


def test_the_help_table_is_what_each_command_module_registers():
    import argparse

    from gyroviz.cli import COMMANDS, SUMMARIES, build_parser

    parser = build_parser()  # every module imported
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    real = {a.dest: a.help for a in sub._choices_actions}
    assert set(SUMMARIES) == set(COMMANDS)  # a module left out would be imported by every command
    listed = {command: text for name in COMMANDS for command, text in SUMMARIES.get(name, ())}
    assert listed == {command: real[command] for command in listed}


@pytest.mark.parametrize("argv", [["presets"], ["list", "--help"], ["--version"], []])
def test_the_lazy_parser_registers_the_named_command_in_full(argv):
    import argparse

    from gyroviz.cli import build_parser, command_word

    parser = build_parser(argv)
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    word = command_word(argv)
    for name, p in sub.choices.items():
        full = any(isinstance(a, argparse._HelpAction) for a in p._actions)
        assert full == (name == word), name


def test_a_first_run_says_once_that_it_compiles_and_how_long_it_took(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PYTHONPATH": str(ROOT)}
    args = [sys.executable, "-m", "gyroviz", "simulate", "--tau-end", "100"]
    cold, warm = (subprocess.run(args, env=env, capture_output=True, text=True, timeout=600, check=True)
                  for _ in range(2))
    lines = cold.stderr.splitlines()
    assert [line.split(";")[0] for line in lines] == ["gyroviz: compiling numba code (first run on this machine only",
                                                      lines[1].split(";")[0]], cold.stderr
    seconds = float(lines[1].removeprefix("gyroviz: compiling took ").split(" s;")[0])
    assert seconds > 0.5
    assert warm.stderr == ""
    assert warm.stdout.split("samples")[0] == cold.stdout.split("samples")[0]


def test_the_notice_waits_for_numba_to_be_imported_by_what_needs_it():
    probe = ("import sys\nfrom gyroviz.core import jit_notice\njit_notice.install()\n"
             "assert 'numba' not in sys.modules\nimport numba\n"
             "numba.njit(lambda x: x + 1)(1)\nnumba.njit(lambda x: x + 2)(1)\njit_notice.report()\njit_notice.report()")
    proc = subprocess.run([sys.executable, "-c", probe], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300, check=True)
    lines = proc.stderr.splitlines()
    assert len(lines) == 2 and "compiling numba code" in lines[0] and lines[1].startswith("gyroviz: compiling took")
