"""gyroviz.explore: the controls, the preview and the full run, and the notebook in a real browser.

The kernel side is checked against independent computations: the states the explorer puts in
view are saved as .rrd files and read back with `rerun.chunk.RrdReader`; their angles must be
those of a separate `simulate` call, their envelopes those of a separate `slow_flow`. The
browser test runs the example notebook in JupyterLab in headless Chromium (Debian's, driven by
Playwright), moves a slider and checks that the viewer redrew the frequency response.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ipywidgets", reason="ipywidgets is not installed: pip install -e '.[notebook]'")

import gyroviz
from gyroviz.errors import ParameterError
from gyroviz.explorer import CONTROLS, PREVIEW_POINTS, Explorer, control_bounds

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
SHORT = 4.0e4  # a tenth of the preset's run: seconds per state, not tens


class SavingViewer:
    """Stands in for the notebook viewer: every recording goes to DIR/ID.rrd; the switches are kept."""

    def __init__(self, directory: Path):
        self.directory = directory
        self.active: list[str] = []

    def add_recording(self, rec) -> None:
        rec.save(str(self.directory / f"{rec.get_recording_id()}.rrd"))

    def set_active_recording(self, recording_id: str) -> None:
        self.active.append(recording_id)


def _series(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sample index, value) of a scalar series in a saved recording, in sample order."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    tables = [pa.Table.from_batches([ch.to_record_batch()]) for ch in RrdReader(path).store().stream()
              if ch.entity_path == entity and not ch.is_static]
    t = pa.concat_tables([x for x in tables if "sample" in x.schema.names and "Scalars:scalars" in x.schema.names])
    idx = t.column("sample").cast("int64").to_numpy()
    val = np.array([v[0] for v in t.column("Scalars:scalars").to_pylist()], float)
    order = np.argsort(idx, kind="stable")
    return idx[order], val[order]


@pytest.fixture
def explorer(tmp_path):
    viewer = SavingViewer(tmp_path)
    e = Explorer("paper", tau_end=SHORT, viewer=viewer, out=tmp_path / "rec")
    yield e
    e.close()


def test_control_bounds_are_values_the_model_accepts_and_the_sliders_clamp_to_them(explorer):
    p = gyroviz.preset("paper")
    bounds = control_bounds(p, SHORT)
    for name in CONTROLS:
        for v in (bounds[name].lo, bounds[name].hi):
            assert getattr(p.replace(**{name: v}), name) == v  # accepted as it is
    # the lower ends are where the validation ends: just past them is refused
    for name, below in (("c1", -1e-12), ("c2", -1e-12)):
        assert bounds[name].lo == 0.0
        with pytest.raises(ParameterError, match=f"{name}=.* is not allowed: damping must be >= 0"):
            p.replace(**{name: below})
    assert bounds["sigma"].lo > -1 and bounds["w"].lo > 0 and bounds["f0"].lo > 0
    # a value typed past a bound ends at the bound, so no refused value reaches the model
    explorer.sliders["c1"].value = -1.0
    explorer.sliders["w"].value = -3.0
    explorer.sliders["sigma"].value = -5.0
    s = explorer.settings_from_controls()
    assert s.params.c1 == 0.0 and s.params.c2 == 0.0  # c1 = c2 by default: moved together
    assert s.params.w == bounds["w"].lo and s.params.sigma == bounds["sigma"].lo
    gyroviz.simulate(s.params, 100.0, progress=False)  # and the model runs with them


def test_a_control_change_shows_the_slow_flow_then_the_full_model_of_the_new_values(explorer, tmp_path):
    from gyroviz.core.slowflow import slow_flow
    from gyroviz.viewer import entities as E

    explorer.wait("full", 1)
    sigma = 2.0e-5
    gen = explorer.update(sigma=sigma)
    pre = explorer.wait("preview", gen)
    full = explorer.wait("full", gen)
    assert pre.kind == "preview" and full.kind == "full", (pre.message, full.message)
    assert full.run.params.sigma == pytest.approx(sigma, rel=0, abs=explorer.bounds["sigma"].step)
    params = full.run.params
    # the preview's envelope is the slow flow of the new parameters, one point per drive period
    _, a1 = _series(tmp_path / f"{pre.recording_id}.rrd", f"/{E.PHI}/envelope")
    ref = slow_flow(params, tau=np.arange(0.0, SHORT, params.drive_period))
    scale = 1e3  # mrad: a peak of a few mrad
    ref_a1 = ref.a1[::-(-len(ref.a1) // PREVIEW_POINTS)]  # drawn on at most PREVIEW_POINTS points
    assert len(a1) == len(ref_a1) <= PREVIEW_POINTS
    assert np.max(np.abs(a1 / scale - ref_a1)) < 1e-9 * np.max(ref_a1)
    # the full state's phi is a separate integration's phi at the logged samples
    run = gyroviz.simulate(params, SHORT, samples_per_period=explorer.samples_per_period, progress=False)
    idx, phi = _series(tmp_path / f"{full.recording_id}.rrd", f"/{E.PHI}/phi")
    assert len(idx) > 1000
    assert np.max(np.abs(phi / scale - run.phi[idx])) < 1e-12 + 1e-9 * np.max(np.abs(run.phi))
    # the preview's energies are the full run's, averaged over the last drive periods
    _, e_pre = _series(tmp_path / f"{pre.recording_id}.rrd", f"/{E.ENERGY}/drive")
    tail = slice(-200 * explorer.samples_per_period, None)
    e_run = np.mean(run.energy.kin_drive[tail] + run.energy.pot_drive[tail])
    e_scale = e_pre[-1] / e_run  # the panel's power of ten
    assert e_scale == pytest.approx(10 ** round(math.log10(e_scale)), rel=0.02)
    # and the old parameters' run differs there: the check can fail
    old = explorer.wait("full", 1).run
    common = idx[idx < len(old)]
    assert np.max(np.abs(old.phi[common] - run.phi[common])) > 1e-3 * np.max(np.abs(run.phi))
    # the view went preview -> full, generation after generation
    assert explorer.viewer.active[-2:] == [pre.recording_id, full.recording_id]


def test_a_newer_change_stops_the_run_under_way_and_only_the_newest_is_shown(tmp_path):
    viewer = SavingViewer(tmp_path)
    e = Explorer("paper", tau_end=4.0e5, viewer=viewer, out=tmp_path / "rec")
    try:
        e.wait("full", 1, timeout=300)
        g1 = e.update(sigma=1e-5)
        e.wait("preview", g1)
        time.sleep(0.05)  # its full run is being integrated now
        t = time.perf_counter()
        g2 = e.update(sigma=-1e-5)
        last = e.wait("full", g2, timeout=300)
        assert last.kind == "full"
        kinds = [(s.generation, s.kind) for s in e.history]
        assert (g1, "full") not in kinds  # stopped, never logged
        gens = [int(rid.split("-")[1]) for rid in viewer.active]
        assert gens == sorted(gens) and gens[-1] == g2  # the view never went back to an older state
        # the stopped run gave way at once: g2's answer did not wait for g1's integration
        assert last.done - t < 3 * (e.wait("full", 1).run.stats.elapsed_s + 5)
    finally:
        e.close()


def test_an_escape_over_the_barrier_is_a_message_not_a_traceback(explorer):
    explorer.wait("full", 1)
    gen = explorer.update(f0=0.3)
    shown = explorer.wait("full", gen)
    assert shown.kind == "error"
    assert "escaped over the softening barrier" in shown.message and "lower the drive f0" in shown.message
    assert "escaped over the softening barrier" in explorer.status.value
    assert "Traceback" not in explorer.status.value
    # the explorer keeps answering
    back = explorer.update(f0=gyroviz.preset("paper").f0)
    assert explorer.wait("full", back).kind == "full"


def test_record_button_writes_the_run_in_view_to_mcap(explorer):
    from gyroviz.recording import load

    shown = explorer.wait("full", 1)
    path = explorer.record("explore-test")
    rec = load(path)
    assert np.array_equal(rec.run.phi, shown.run.phi) and np.array_equal(rec.run.theta, shown.run.theta)
    assert rec.run.params == shown.run.params
    with pytest.raises(gyroviz.RecordingError, match="exists"):
        explorer.record("explore-test")


@pytest.mark.slow
def test_snapshot_button_renders_the_run_in_view(explorer, tmp_path):
    from PIL import Image

    from gyroviz.viewer.snapshot import vulkan_available

    ok, where = vulkan_available()
    if not ok:
        pytest.skip(f"no Vulkan driver for the headless viewer ({where})")
    explorer.wait("full", 1)
    png = explorer.snapshot(tmp_path / "snap.png", size=(1280, 720))
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[:2] == (720, 1280)
    assert explorer.picture.value == png.read_bytes()
    # the phi panel (middle column, top) holds the run's blue band: the gimbal's colour
    panel = img[80:230, 560:950].reshape(-1, 3).astype(int)
    blue = np.mean((panel[:, 2] > 180) & (panel[:, 0] < 120))
    assert blue > 0.05, f"{blue:.3f} of the phi panel is the run's blue"


def test_c1_and_c2_move_together_or_apart(explorer):
    c = explorer.bounds["c1"].hi / 2
    explorer.sliders["c1"].value = c
    assert explorer.sliders["c2"].value == c  # linked by default
    explorer.update(together=False, c2=c / 2)
    s = explorer.settings_from_controls()
    assert (s.params.c1, s.params.c2) == (c, c / 2)
    explorer.together.value = True  # linking again takes c1 for both
    s = explorer.settings_from_controls()
    assert s.params.c1 == s.params.c2 == c


def test_the_example_notebook_is_small_and_has_no_outputs():
    import json

    path = ROOT / "examples" / "explore.ipynb"
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(c["outputs"] == [] and c["execution_count"] is None for c in code)
    assert "gyroviz.explore(" in "".join(code[0]["source"])
    assert path.stat().st_size < 4000


@pytest.mark.slow
def test_desktop_viewer_follows_the_newest_state_and_keeps_only_a_few(tmp_path):
    from rerun.experimental import ViewerClient

    from gyroviz.explorer import DesktopViewer
    from gyroviz.viewer.sink import rerun_executable, stop_process
    from gyroviz.viewer.snapshot import vulkan_available

    ok, where = vulkan_available()
    if not ok:
        pytest.skip(f"no Vulkan driver for the headless viewer ({where})")
    port = _free_port()
    proc = subprocess.Popen([rerun_executable(), "--headless", "--port", str(port), "--hide-welcome-screen"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.3).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the headless viewer did not start"
                time.sleep(0.1)
        e = Explorer("paper", tau_end=SHORT, viewer=DesktopViewer(url, keep=2), out=tmp_path)
        try:
            e.wait("full", 1)
            last = e.wait("full", e.update(sigma=1e-5))
            assert last.kind == "full"
            state = ViewerClient(url).get_state()
            assert state.active_recording == f"Recording:gyroviz:{last.recording_id}"
            # the preview and the full run of the newest change; the three states before are closed
            assert sorted(r.store_id for r in state.recordings if "explore-" in r.store_id) == sorted(
                f"Recording:gyroviz:{s.recording_id}" for s in e.history[-2:])
        finally:
            e.close()
    finally:
        stop_process(proc)


def test_update_refuses_an_unknown_control(explorer):
    with pytest.raises(ParameterError, match="control 'alpha1' is not allowed; allowed: sigma"):
        explorer.update(alpha1=2.0)


# the notebook in a real browser ---------------------------------------------------------------

def _browser_missing() -> str:
    if not CHROMIUM.exists():
        return f"no browser: {CHROMIUM} is missing (apt-get install chromium)"
    for module, extra in (("playwright", "playwright"), ("jupyterlab", "jupyterlab"), ("rerun_notebook", "rerun-notebook")):
        if importlib.util.find_spec(module) is None:
            return f"{module} is not installed (pip install {extra}; the `notebook` extra)"
    return ""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _changed(a: np.ndarray, b: np.ndarray, box) -> float:
    """Fraction of pixels in box (x0, y0, x1, y1 as fractions) whose colour moved by > 24."""
    h, w = a.shape[:2]
    x0, y0, x1, y1 = (round(f * n) for f, n in zip(box, (w, h, w, h)))
    d = np.abs(a[y0:y1, x0:x1].astype(int) - b[y0:y1, x0:x1].astype(int)).max(axis=2)
    return float(np.mean(d > 24))


@pytest.mark.slow
@pytest.mark.skipif(bool(_browser_missing()), reason=_browser_missing() or "browser present")
def test_notebook_in_a_browser_redraws_the_viewer_when_a_slider_moves(tmp_path):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    work = tmp_path / "nb"
    work.mkdir()
    shutil.copy(ROOT / "examples" / "explore.ipynb", work / "explore.ipynb")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RERUN_NOTEBOOK_ASSET": "serve-local",  # no network here
           "JUPYTER_CONFIG_DIR": str(tmp_path / "cfg"), "JUPYTER_RUNTIME_DIR": str(tmp_path / "rt"),
           "JUPYTER_DATA_DIR": str(tmp_path / "data")}
    env.pop("JUPYTER_PATH", None)
    # no news prompt over the output
    settings = tmp_path / "cfg" / "lab" / "user-settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text('{"fetchNews": "false", "checkForUpdates": false}')
    with _jupyter_lab(work, env, tmp_path / "server.log") as (port, token), sync_playwright() as pw:
        # a fresh profile (--user-data-dir, which Playwright takes as this argument)
        browser = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=str(CHROMIUM), viewport={"width": 1500, "height": 1250},
            args=["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])  # WebGL on the CPU
        try:
            page = browser.pages[0] if browser.pages else browser.new_page()
            page.goto(f"http://127.0.0.1:{port}/lab/tree/explore.ipynb?token={token}")
            page.wait_for_function("window.jupyterapp && document.querySelector('.jp-Notebook .jp-Cell')",
                                   timeout=120_000)
            page.wait_for_function("document.querySelector('.jp-Notebook-ExecutionIndicator, #jp-main-statusbar')"
                                   " && document.body.innerText.includes('Idle')", timeout=120_000)
            page.evaluate("window.jupyterapp.commands.execute('application:toggle-left-area')")
            page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
            status = page.locator(".widget-html-content").first
            page.wait_for_function("[...document.querySelectorAll('.widget-html-content')]"
                                   ".some(e => e.innerText.includes('cubic model:'))", timeout=300_000)
            first_status = status.inner_text()
            viewer = page.locator(".jp-OutputArea-output canvas").last
            viewer.wait_for(timeout=300_000)
            before = _settled(page, viewer, tmp_path / "before.png")
            handle = page.locator(".widget-slider .noUi-handle").first  # σ
            handle.focus()
            for _ in range(40):
                page.keyboard.press("ArrowRight")
            page.wait_for_function(
                "t => [...document.querySelectorAll('.widget-html-content')].some(e => "
                "e.innerText.includes('cubic model:') && e.innerText !== t)", arg=first_status, timeout=300_000)
            after = _settled(page, viewer, tmp_path / "after.png")
            top = page.locator(".jp-OutputArea-output .widget-vbox").first.bounding_box()
            low = viewer.bounding_box()
            x0, y0 = min(top["x"], low["x"]), top["y"]
            page.screenshot(path=str(tmp_path / "explore.png"), clip={
                "x": x0, "y": y0, "width": max(top["x"] + top["width"], low["x"] + low["width"]) - x0,
                "height": low["y"] + low["height"] - y0})
        finally:
            browser.close()
    a = np.asarray(Image.open(before).convert("RGB"))
    b = np.asarray(Image.open(after).convert("RGB"))
    # the frequency response (right column, top) moved its operating point and curves ...
    response = _changed(a, b, (0.76, 0.08, 1.0, 0.55))
    # ... and the viewer's top bar stayed as it was: the redraw is the data's, not a reload's
    top_bar = _changed(a, b, (0.0, 0.0, 1.0, 0.035))
    assert response > 0.005, f"the response plot did not change ({response:.4f} of its pixels)"
    assert top_bar < 0.01, f"the viewer's top bar changed ({top_bar:.4f})"
    keep = os.environ.get("GYROVIZ_EXPLORE_PNG")
    if keep:  # the picture of the README: the controls and the viewer after the move
        Image.open(tmp_path / "explore.png").convert("RGB").save(keep, optimize=True)


@contextlib.contextmanager
def _jupyter_lab(work: Path, env: dict, log_path: Path):
    """A JupyterLab server on a free local port serving `work`; yields (port, token)."""
    port, token = _free_port(), secrets.token_hex(8)
    with open(log_path, "w") as log:
        server = subprocess.Popen(
            [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--allow-root", f"--ServerApp.port={port}",
             "--ServerApp.ip=127.0.0.1", f"--IdentityProvider.token={token}", "--LabApp.expose_app_in_browser=True",
             f"--ServerApp.root_dir={work}"],
            cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            deadline = time.monotonic() + 60
            while True:
                try:
                    urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=1)
                    break
                except OSError:
                    if time.monotonic() > deadline or server.poll() is not None:
                        pytest.fail(f"the Jupyter server did not start:\n{log_path.read_text()[-2000:]}")
                    time.sleep(0.3)
            yield port, token
        finally:
            os.killpg(server.pid, signal.SIGTERM)
            server.wait(timeout=30)


def _settled(page, viewer, path: Path, timeout: float = 120.0) -> Path:
    """A screenshot of the viewer once two taken a second apart agree (the software renderer
    takes seconds to draw a new recording)."""
    from PIL import Image

    deadline = time.monotonic() + timeout
    last = None
    while True:
        time.sleep(1.5)
        viewer.screenshot(path=str(path))
        img = np.asarray(Image.open(path).convert("RGB"))
        if last is not None and last.shape == img.shape and _changed(last, img, (0, 0, 1, 1)) < 0.002:
            return path
        if time.monotonic() > deadline:
            return path
        last = img

