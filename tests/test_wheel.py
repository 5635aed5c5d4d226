"""The built wheel, installed in a fresh venv outside the source tree, records the real meshes."""

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest
from mcap.reader import make_reader

from gyroviz.assets import BODIES, read_glb

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """Python of a new venv holding only the wheel; the test interpreter's packages give the
    dependencies through a path file (its .pth hooks, such as an editable gyroviz, stay off)."""
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    # built from a copy: setuptools writes build/ and *.egg-info next to the sources
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "recordings",
                                                             "__pycache__", ".pytest_cache"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q", "-w", str(tmp / "dist")],
                   check=True, env=env, cwd=tmp)
    (wheel,) = (tmp / "dist").glob("gyroviz-*.whl")
    venv.create(tmp / "venv", with_pip=False)
    py = tmp / "venv" / "bin" / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())
    (site / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    # the test interpreter's pip installs into the venv (its console script too)
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(wheel)],
                   check=True, env=env, cwd=tmp)
    return py, tmp, env


def test_wheel_ships_the_meshes_and_records_them(installed):
    py, tmp, env = installed
    where = subprocess.run([py, "-c", "import gyroviz; print(gyroviz.__file__)"], check=True, capture_output=True,
                           text=True, env=env, cwd=tmp).stdout.strip()
    assert Path(where).is_relative_to(tmp / "venv"), where       # the wheel's copy, not the source tree
    out = subprocess.run([py.parent / "gyroviz", "simulate", "--tau-end", "300", "--record", "--name", "w",
                          "--out", str(tmp / "rec")], capture_output=True, text=True, env=env, cwd=tmp)
    assert out.returncode == 0, out.stderr
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    with open(tmp / "rec" / "w.mcap", "rb") as f:
        scenes = [m for _, ch, m in make_reader(f).iter_messages() if ch.topic == "/gyroviz/scene"]
    assert len(scenes) == 1
    update = SceneUpdate.FromString(scenes[0].data)
    models = {e.id: e.models[0].data for e in update.entities}
    assert tuple(models) == BODIES
    for body in BODIES:
        # byte for byte the meshes of the source tree, which trimesh built from the geometry
        assert models[body] == (ROOT / "gyroviz" / "assets" / f"{body}.glb").read_bytes()
    names = {p.name for b in BODIES for p in read_glb(models[b])}
    assert names == {"substrate", "anchors", "gimbal", "plate", "proof_mass"}
    assert sum(len(p.faces) for p in read_glb(models["anchors"])) > 12 * 4   # not a few boxes
