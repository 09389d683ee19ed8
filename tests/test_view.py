"""The preview and movie frames fit the screen and show the water; 3D frames and preview by GGUI.

The window tests start their own Xvfb at 1366 x 768 (a small laptop screen), run
``python -m taichi_mps ... --preview`` under it, and read what the screen really shows from the X
server (taichi_mps.output.screen.grab, XGetImage on the root window). With TAICHI_MPS_SCREENSHOTS
set to a folder, they save those screenshots there (docs/img/preview_*.png are made so).
"""

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from xtest import XTest

from taichi_mps import cli
from taichi_mps.output import screen
from taichi_mps.output.render import HEADER, FrameRenderer, drawn_box, fit_size

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCREEN = (1366, 768)


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _coloured(img, chroma=60):
    """Pixels of the colour map (the water): saturated, unlike the grey walls, white background
    and black text."""
    img = img.astype(np.int64)
    return (img.max(axis=2) - img.min(axis=2)) > chroma


def _vulkan_icd():
    dirs = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d")
    return any(os.path.isdir(d) and any(f.endswith(".json") for f in os.listdir(d)) for d in dirs)


# ------------------------------------------------------------------ sizes and region


def test_fit_size_keeps_the_aspect_and_fits():
    W, H = fit_size((0.76, 0.77), (1229, 691))
    assert H <= 691 and W <= 1229 and W % 2 == 0 and H % 2 == 0
    scale = min((W - 16) / 0.76, (H - HEADER - 16) / 0.77)
    assert abs((W - 16) / 0.76 - scale) < 2 / 0.76 or abs((H - HEADER - 16) / 0.77 - scale) < 2 / 0.77
    assert fit_size((1.1, 0.65), (640, 720))[0] == 640  # a wide domain: 640 wide, as before


def test_drawn_box_is_the_water_reach_below_the_wall_top():
    import taichi_mps as tm

    scene = tm.load_scene("slosh", {"D": 0.02})
    pos, _, kind = scene.particles.arrays()
    lo, hi = drawn_box(pos, kind, 0.02)
    water_top = pos[kind == tm.FLUID, 1].max()
    assert water_top < hi[1] < pos[:, 1].max()  # above the water, below the 1 m walls
    assert abs(hi[1] - (2 * water_top - pos[kind == tm.FLUID, 1].min() + 0.02)) < 1e-9
    lo_t, hi_t = drawn_box(pos, kind, 0.02, whole_tank=True)
    assert hi_t[1] == pytest.approx(pos[:, 1].max() + 0.02) and np.allclose(lo_t, lo)


def test_fluid_above_the_region_is_left_out_and_said_once():
    said = []
    r = FrameRenderer((0, 0), (1, 0.5), resolution=(200, 160), color="type", spacing=0.05, say=said.append)
    pos = np.array([[0.5, 0.2], [0.5, 0.9]])
    r.render(pos, np.zeros(2), None, t=0.1)
    r.render(pos, np.zeros(2), None, t=0.2)
    assert len(said) == 1 and "--view-region tank" in said[0] and r.fluid_above == 2


@pytest.mark.parametrize(
    "args, shown",
    [
        (["--preview-size", "640"], "--preview-size 640: write WxH"),
        (["--preview-size", "0x600"], "at least 100"),
        (["--preview-size=-640x480"], "--preview-size -640x480"),
        (["--movie-size", "big"], "--movie-size big: write WxH"),
        (["--movie-size", "640x-2"], "at least 100"),
    ],
)
def test_bad_sizes_one_line_exit_2(tmp_path, capfd, args, shown):
    out = str(tmp_path / "o")
    rc = cli.main(["slosh", "--set", "D=0.02", "--set", "end_time=0.01", "--quiet", "--out-dir", out] + args)
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and shown in lines[0] and "Traceback" not in err
    assert not os.path.exists(out)


# ------------------------------------------------------------------ under Xvfb


@pytest.fixture
def xvfb():
    """A fresh Xvfb at 1366 x 768 x 24 (-noreset: without, it resets, refusing connections a moment,
    each time its last client leaves); yields its DISPLAY name."""
    exe = shutil.which("Xvfb")
    if not sys.platform.startswith("linux") or exe is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    n, why = 100 + os.getpid() % 300, ""
    for _ in range(5):  # a display number another server holds: the next one
        while os.path.exists(f"/tmp/.X{n}-lock") or os.path.exists(f"/tmp/.X11-unix/X{n}"):
            n += 1
        display = f":{n}"
        server = subprocess.Popen(
            [exe, display, "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp", "-noreset"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.time() + 20
        while screen.screen_size(display) is None and server.poll() is None and time.time() < deadline:
            time.sleep(0.1)
        if screen.screen_size(display) is not None:
            break
        server.kill()
        why = (server.communicate()[1] or "").strip().splitlines()[-1:]
        n += 1
    else:
        pytest.skip(f"Xvfb did not start: {why}")
    try:
        yield display
    finally:
        server.terminate()
        server.wait(timeout=10)


def _xtest(display):
    try:
        return XTest(display)
    except OSError:
        return None


def _preview_screenshot(display, tmp_path, scene, sets, name, then=None, movie="none"):
    """Run ``scene --preview`` under ``display`` (in ``tmp_path``) until it has drawn a few frames,
    then quit it with q; return (the preview window's (x, y, w, h), the screen image, the run's
    stdout, and what ``then(xtest, window)`` returned, called after the screenshot while the run
    goes on). The run must end with exit code 0 and leave nothing behind in its working folder."""
    out = str(tmp_path / "pv")
    cmd = [sys.executable, "-m", "taichi_mps", scene, "--preview", "--movie", movie, "--out-dir", out]
    cmd += [a for s in sets for a in ("--set", s)] + ["--set", "end_time=60", "--frame-interval", "0.01"]
    p = subprocess.Popen(
        cmd, env=_env(DISPLAY=display), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    csv = os.path.join(out, "probes.csv")
    try:
        deadline = time.time() + 180
        while time.time() < deadline and p.poll() is None:
            if os.path.exists(csv) and sum(1 for _ in open(csv)) > 5:
                break
            time.sleep(0.3)
        assert p.poll() is None, p.communicate()[1]
        time.sleep(1.0)
        wins = [w for w in screen.windows(display) if w[2] * w[3] > 100]
        img = screen.grab(display)
        xt = _xtest(display)
        more = then(xt, max(wins, key=lambda g: g[2] * g[3])) if then is not None else None
        if xt is not None:
            xt.key("q")
            xt.close()
        else:
            p.terminate()
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert wins, f"no window on the screen; stderr:\n{stderr}"
    if xt is not None:  # quit with q: outputs written, exit 0
        assert p.returncode == 0 and "quit from the preview" in stdout, (p.returncode, stderr[-2000:])
    assert sorted(os.listdir(tmp_path)) == ["pv"]  # no imgui.ini from GGUI
    _save(img, name)
    return max(wins, key=lambda g: g[2] * g[3]), img, stdout, more


def _save(img, name):
    folder = os.environ.get("TAICHI_MPS_SCREENSHOTS")
    if folder:
        import imageio.v3 as iio

        iio.imwrite(os.path.join(folder, name), img)


def _water_in_window(win, img, top):
    """The share of the window's picture (below ``top`` px) in the colour map's colours, and the
    mean height of those pixels as a share of the picture (0 top, 1 bottom)."""
    x, y, w, h = win
    assert x >= 0 and y >= 0 and x + w <= img.shape[1] and y + h <= img.shape[0], "the window is off screen"
    picture = img[y + top : y + h, x : x + w]
    water = _coloured(picture)
    rows = np.nonzero(water)[0]
    return water.mean(), (rows.mean() / picture.shape[0]) if len(rows) else 0.0


def test_slosh_preview_fits_a_1366x768_screen_and_shows_the_water(xvfb, tmp_path):
    assert screen.screen_size(xvfb) == SCREEN
    win, img, stdout, _ = _preview_screenshot(xvfb, tmp_path, "slosh", ["D=0.02"], "preview_slosh_1366x768.png")
    assert win[3] <= 0.9 * SCREEN[1] + 1 and win[2] <= 0.9 * SCREEN[0] + 1, win
    share, depth = _water_in_window(win, img, HEADER)
    # the water fills about a third of the region drawn (0.36 m deep of 0.72 m + walls), in its lower half
    assert share > 0.2, share
    assert depth > 0.5, depth


def test_3d_preview_by_ggui_fits_and_shows_the_water(xvfb, tmp_path):
    if not _vulkan_icd():
        pytest.skip("no Vulkan driver (apt-get install mesa-vulkan-drivers gives lavapipe)")
    sets = ["D=0.02", "L=0.1"]

    def orbit(xt, win):
        """Pause (the picture stands still), drag across the window, read the screen again."""
        if xt is None:
            return None
        x, y, w, h = win
        xt.key("space", at=(x + w // 2, y + h // 2))
        time.sleep(1.0)
        before = screen.grab(xvfb)
        xt.drag((x + w // 3, y + h // 2), (x + 2 * w // 3, y + h // 2))
        time.sleep(1.0)
        return before, screen.grab(xvfb)

    name = "preview_3d_1366x768.png"
    movie = str(tmp_path / "pv" / "m.mp4")
    win, img, stdout, turned = _preview_screenshot(xvfb, tmp_path, "dam_break_3d", sets, name, orbit, movie)
    assert "preview: 3D view by GGUI" in stdout, stdout
    # one GGUI window a process (two crash Taichi 1.7.4): the preview has it, the movie the projection
    assert "movie: 3D frames as the orthographic side view (the 3D preview has" in stdout, stdout
    assert os.path.getsize(movie) > 0
    assert win[3] <= 0.9 * SCREEN[1] + 1 and win[2] <= 0.9 * SCREEN[0] + 1, win
    share, depth = _water_in_window(win, img, int(0.1 * win[3]))  # below the text panel
    assert share > 0.01, share
    if turned is not None:  # the drag turned the view: the paused picture changed, the water is still shown
        before, after = turned
        x, y, w, h = win
        top = y + int(0.15 * h)
        change = np.abs(after[top : y + h, x : x + w].astype(int) - before[top : y + h, x : x + w].astype(int))
        assert change.mean() > 1.0, change.mean()
        assert _water_in_window(win, after, int(0.1 * h))[0] > 0.01
        assert "preview: paused" in stdout


# ------------------------------------------------------------------ 3D movie frames


def _sim3d():
    import taichi_mps as tm

    return tm.Simulation(tm.load_scene("dam_break_3d", {"D": 0.02, "L": 0.1, "end_time": 0.05}), arch="cpu")


def test_3d_movie_frame_by_ggui_is_drawn_and_differs_from_the_projection(tmp_path):
    from taichi_mps.output.frames import movie_renderer
    from taichi_mps.output.view3d import GGUIFrames

    sim = _sim3d()
    for _ in range(20):
        sim.step()
    said = []
    ggui = movie_renderer(sim, say=said.append)
    if not isinstance(ggui, GGUIFrames):
        if _vulkan_icd():
            pytest.fail(f"a Vulkan driver is installed but GGUI did not draw: {said}")
        pytest.skip(f"no Vulkan here: {said}")
    assert "GGUI" in said[0]
    proj = movie_renderer(sim, view3d="projection", say=said.append)
    assert "orthographic" in said[1]
    snap = (sim.positions(case=0), sim.kinds(case=0), {"pressure": sim.pressures(case=0)}, sim.t)
    a, b = ggui.render(*snap), proj.render(*snap)
    ggui.close()
    _save(np.concatenate([a, b], axis=1), "movie_3d_ggui_and_projection.png")
    assert a.shape == b.shape == (proj.height, proj.width, 3) and a.dtype == np.uint8
    body = a[HEADER:]
    assert _coloured(body).mean() > 0.01  # the fluid's spheres, in the colour map
    assert (body.min(axis=2) < 200).mean() > 0.03  # and the tank's floor and edges: not blank
    assert np.abs(a[HEADER:].astype(int) - b[HEADER:].astype(int)).mean() > 5  # not the projection
    assert np.array_equal(a[:HEADER, :40], b[:HEADER, :40])  # the same header (time)


def test_orbit_fits_the_box_and_turns_and_zooms_within_limits():
    from taichi_mps.output.view3d import FOV, Orbit

    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.4, 0.1])
    orbit = Orbit(lo, hi, aspect=640 / 478)
    for az, el in ((35, 25), (0, 0), (90, 10), (200, -30), (300, 80)):
        orbit.azimuth, orbit.elevation = az, el
        orbit.distance = orbit.fitting_distance(margin=1.0)
        back, right, up = orbit._basis()
        corners = np.array([[x, y, z] for x in (0, 0.6) for y in (0, 0.4) for z in (0, 0.1)]) - orbit.eye()
        depth = -(corners @ back)
        tan_v = np.tan(np.radians(FOV) / 2)
        sx, sy = np.abs(corners @ right) / depth, np.abs(corners @ up) / depth
        assert (depth > 0).all() and sx.max() <= tan_v * 640 / 478 + 1e-9 and sy.max() <= tan_v + 1e-9
        assert max(sx.max() / (tan_v * 640 / 478), sy.max() / tan_v) > 0.999  # and no farther than that
    orbit.turn(0, 500)
    assert orbit.elevation == 89.0
    orbit.zoom(1e-6)
    assert orbit.distance == pytest.approx(0.05 * orbit.fit)
