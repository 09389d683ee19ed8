"""The command line end to end, on short dam breaks (D = 0.02 m: 98 fluid particles):
movie (decodes to the expected frame count and size), VTU/.pvd (reads back with meshio with the
right point count and fields), .npz, summary.json, progress output, exit codes, Ctrl-C, and the
preview window (keys under a virtual X display where Xvfb is installed; a stand-in window always).
"""

import ctypes
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import imageio.v3 as iio
import meshio
import numpy as np
import pytest
from xtest import XTest

from taichi_mps import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DAM = os.path.join(ROOT, "scenes", "dam_break.py")
SMALL = ["--set", "D=0.02"]


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _cli(argv, timeout=240, **env):
    return subprocess.run(
        [sys.executable, "-m", "taichi_mps"] + argv, capture_output=True, text=True, env=_env(**env), timeout=timeout
    )


def _summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def _probes(out):
    return np.genfromtxt(os.path.join(out, "probes.csv"), delimiter=",", names=True, ndmin=1)


# ------------------------------------------------------------------ a short run with every output


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("short") / "out")
    r = _cli(
        [DAM]
        + SMALL
        + [
            "--set",
            "end_time=0.1",
            "--frame-interval",
            "0.01",
            "--resolution",
            "320x240",
            "--color",
            "speed",
            "--vtu",
            "2",
            "--npz",
            "5",
            "--out-dir",
            out,
        ]
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return out, r


def test_summary_records_backend_and_counts(short_run):
    out, r = short_run
    s = _summary(out)
    assert s["status"] == "completed" and s["steps"] == 100
    assert s["arch"] == "cpu" and s["precision"] == "f64"
    assert s["particles_lost"] == 0 and s["n_fluid"] == 98
    assert s["frames"] == 11
    assert 0 < s["max_courant"] < 0.5 and s["viscous_number"] < s["viscous_limit"]
    assert "backend        cpu (f64)" in r.stdout


def test_movie_decodes_to_expected_frames_and_size(short_run):
    out, _ = short_run
    frames = np.stack(list(iio.imiter(os.path.join(out, "dam_break.mp4"))))
    assert frames.shape == (11, 240, 320, 3)  # t = 0, 0.01, ..., 0.1
    assert frames.std() > 5  # not a blank movie


def test_vtu_reads_back_with_meshio(short_run):
    out, _ = short_run
    vtu = sorted(f for f in os.listdir(os.path.join(out, "vtu")) if f.endswith(".vtu"))
    assert len(vtu) == 6  # frames 0, 2, ..., 10
    s = _summary(out)
    m = meshio.read(os.path.join(out, "vtu", vtu[-1]))
    assert len(m.points) == s["n_particles"]
    for name in ("velocity", "pressure", "number_density", "type", "free_surface"):
        assert name in m.point_data, name
        assert len(m.point_data[name]) == s["n_particles"]
    assert (np.asarray(m.point_data["type"]) == 0).sum() == 98
    assert np.isfinite(m.points).all()
    pvd = [f for f in os.listdir(os.path.join(out, "vtu")) if f.endswith(".pvd")]
    assert len(pvd) == 1
    text = open(os.path.join(out, "vtu", pvd[0])).read()
    assert text.count("<DataSet") == 6


def test_npz_snapshots(short_run):
    out, _ = short_run
    files = sorted(os.listdir(os.path.join(out, "npz")))
    assert len(files) == 3  # frames 0, 5, 10
    with np.load(os.path.join(out, "npz", files[-1])) as z:
        assert z["position"].shape == (_summary(out)["n_particles"], 2)
        assert abs(float(z["t"]) - 0.1) < 1e-9


def test_plain_progress_lines_when_not_a_terminal(short_run):
    _, r = short_run
    lines = [ln for ln in r.stderr.splitlines() if "steps/s" in ln]
    assert 5 <= len(lines) <= 11 and "ETA" in lines[-1] and "step 100/100" in lines[-1]


def test_quiet_run_prints_nothing_but_taichi_banner(tmp_path):
    out = str(tmp_path / "q")
    r = _cli(
        [DAM]
        + SMALL
        + [
            "--set",
            "end_time=0.02",
            "--movie",
            os.path.join(out, "m.gif"),
            "--frame-interval",
            "0.01",
            "--quiet",
            "--out-dir",
            out,
        ]
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == ""
    assert all(ln.startswith("[Taichi]") for ln in r.stdout.splitlines())
    gif = iio.imread(os.path.join(out, "m.gif"))
    assert gif.shape[0] == 3  # GIF: t = 0, 0.01, 0.02


def test_tqdm_bar_on_a_terminal(monkeypatch):
    from taichi_mps.output.progress import Progress

    buf = io.StringIO()
    monkeypatch.setattr(sys, "stderr", buf)
    bar = Progress(None, 40, tty=True)
    bar.restart(1)
    for k in range(2, 41):
        bar.update(k, k * 0.001)
    bar.say("warning: a line above the bar")
    bar.close()
    text = buf.getvalue()
    assert "40/40" in text and "step/s" in text and "t=0.040s" in text
    assert "warning: a line above the bar" in text


# ------------------------------------------------------------------ Ctrl-C and exit codes


def test_ctrl_c_keeps_valid_outputs(tmp_path):
    out = str(tmp_path / "int")
    p = subprocess.Popen(
        [sys.executable, "-m", "taichi_mps", DAM]
        + SMALL
        + ["--set", "end_time=20", "--frame-interval", "0.01", "--out-dir", out, "--quiet"],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 120
        csv = os.path.join(out, "probes.csv")
        while time.time() < deadline:
            # header + 31 rows: > 30 rows even if Ctrl-C lands right after a row (the step ends, no new row)
            if os.path.exists(csv) and sum(1 for _ in open(csv)) > 31:
                break
            time.sleep(0.2)
        os.kill(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == cli.EXIT_INTERRUPTED, err
    assert "Ctrl-C" in err and "Traceback" not in err
    s = _summary(out)
    assert s["status"] == "interrupted" and s["steps"] > 0
    frames = list(iio.imiter(os.path.join(out, "dam_break.mp4")))
    assert len(frames) >= 3
    rows = _probes(out)
    assert np.isfinite(rows["front_x"]).all() and len(rows) > 30
    assert not [f for f in os.listdir(out) if f.startswith(".")]  # no temporary files left


# ------------------------------------------------------------------ preview


class _FakeGUI:
    """Stands in for ti.GUI: records the images and hands out queued key presses."""

    def __init__(self, keys):
        self.keys = list(keys)  # one list of keys per show()
        self.images = []
        self.running = True
        self.closed = False

    def set_image(self, img):
        self.images.append(np.array(img))

    def text(self, *a, **k):
        pass

    def show(self):
        pass

    def get_events(self, *_):
        batch = self.keys.pop(0) if self.keys else []

        class E:
            pass

        for key in batch:
            e = E()
            e.key = key
            yield e

    def close(self):
        self.closed = True


def test_preview_keys_with_a_stand_in_window():
    from taichi_mps.output.preview import Preview, PreviewQuit

    said = []
    gui = _FakeGUI([[], [" "], [], [" "], ["q"]])
    pv = Preview(4, 3, gui=gui, say=said.append)
    img = np.zeros((3, 4, 3), np.uint8)
    img[0, :, 0] = 255  # top row red
    pv.show(img)  # no key
    pv.show(img)  # space: paused, waits one poll, space: resumed
    assert said == ["preview: paused (space resumes, q quits)", "preview: resumed"]
    with pytest.raises(PreviewQuit):
        pv.show(img)
    # ti.GUI images are [x, y] with y up: the top row of the frame is y = H - 1
    assert gui.images[0].shape == (4, 3, 3) and (gui.images[0][:, 2, 0] == 255).all()
    assert pv.paused_seconds > 0


def test_preview_quit_from_runner_writes_outputs(tmp_path):
    import taichi_mps as tm
    from taichi_mps.output.preview import Preview
    from taichi_mps.output.runner import Runner

    sim = tm.Simulation(tm.load_scene(DAM, {"D": 0.02, "end_time": 1.0}), arch="cpu")
    gui = _FakeGUI([[]] * 5 + [["Escape"]])
    pv = Preview(10, 10, gui=gui, say=lambda s: None)
    out = str(tmp_path / "pv")
    s = Runner(sim, out, quiet=True, movie=os.path.join(out, "m.mp4"), frame_interval=0.01, preview=pv).run()[0]
    assert s["status"] == "stopped" and "preview" in s["message"]
    assert s["steps"] == 50 and s["frames"] == 6 and gui.closed
    assert len(list(iio.imiter(os.path.join(out, "m.mp4")))) == 6
    assert _summary(out)["status"] == "stopped"


def _xvfb():
    if not sys.platform.startswith("linux") or shutil.which("Xvfb") is None:
        return None, "Xvfb is not installed (apt-get install xvfb)"
    try:
        ctypes.CDLL("libXtst.so.6")
    except OSError:
        return None, "libXtst (to send key presses) is not installed"
    return shutil.which("Xvfb"), None


def _send_keys(display, keys):
    x = XTest(display)
    for key in keys:
        x.key(key, at=(40, 40))  # the pointer in the window: it gets the keys
    x.close()


def test_preview_window_pause_resume_quit_under_xvfb(tmp_path):
    xvfb, why = _xvfb()
    if xvfb is None:
        pytest.skip(why)
    display = f":{100 + os.getpid() % 400}"
    server = subprocess.Popen(
        [xvfb, display, "-screen", "0", "800x600x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    out = str(tmp_path / "pv")
    p = None
    try:
        time.sleep(1.0)
        p = subprocess.Popen(
            [sys.executable, "-m", "taichi_mps", DAM]
            + SMALL
            + ["--set", "end_time=30", "--frame-interval", "0.01", "--preview", "--out-dir", out],
            env=_env(DISPLAY=display),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        csv = os.path.join(out, "probes.csv")

        def rows():
            return sum(1 for _ in open(csv)) if os.path.exists(csv) else 0

        deadline = time.time() + 120
        while rows() < 20 and time.time() < deadline:
            time.sleep(0.2)
        _send_keys(display, ["space"])
        time.sleep(1.0)
        paused_at = rows()
        time.sleep(1.5)
        assert rows() - paused_at <= 1, "the run went on while paused"
        _send_keys(display, ["space"])
        time.sleep(1.5)
        assert rows() > paused_at + 2, "the run did not resume"
        _send_keys(display, ["q"])
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p is not None and p.poll() is None:
            p.kill()
        server.terminate()
        server.wait(timeout=10)
    assert p.returncode == 0, stderr
    assert "preview: paused" in stdout and "preview: resumed" in stdout and "quit from the preview" in stdout
    s = _summary(out)
    assert s["status"] == "stopped" and 0 < s["t_end"] < 30
    assert len(list(iio.imiter(os.path.join(out, "dam_break.mp4")))) == s["frames"]


def test_unexpected_error_is_recorded_in_the_summary_then_raised(tmp_path):
    import taichi_mps as tm
    from taichi_mps.output.runner import Runner

    class Boom(tm.Probe):
        columns = ("boom",)

        def measure(self):
            raise RuntimeError("probe broke")

    sc = tm.load_scene(DAM, {"D": 0.02, "end_time": 0.05})
    sc.probes.append(Boom())
    out = str(tmp_path / "err")
    with pytest.raises(RuntimeError, match="probe broke"):
        Runner(tm.Simulation(sc, arch="cpu"), out, quiet=True, movie=os.path.join(out, "m.mp4")).run()
    s = _summary(out)
    assert s["status"] == "error" and "probe broke" in s["message"]
    assert not os.path.exists(os.path.join(out, "m.mp4"))  # no frame yet: no movie file, no temp file
    assert not [f for f in os.listdir(out) if f.startswith(".")]
