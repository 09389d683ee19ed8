"""The same scene gives the same answer on every backend: a short dam break on cpu, on vulkan and (where
there is an NVIDIA GPU) on cuda.

Both runs use f32 (Vulkan's precision). The two backends differ only in the order of floating-point
operations (parallel reductions and atomics on Vulkan, serial loops on cpu), so the positions must
agree to f32 round-off. Stated tolerance, after 100 steps: 64 f32 ulps of the tank size,
64 · ε32 · L_tank = 64 · 1.19e-7 · 0.68 m ≈ 5.2e-6 m (2.6e-4 D), for every particle and for the
front. Measured here (lavapipe; cpu with the MIC(0), vulkan with the Jacobi preconditioner): 1.6e-7 m,
about the f32-vs-f64 difference on cpu (2.8e-7 m).
Over much longer runs the difference grows (the free-surface flow amplifies round-off, as f32 against
f64 on one backend does), which is why the check is a short one.

Vulkan runs where Taichi can start it (Mesa's lavapipe on CPU-only machines: CI installs
mesa-vulkan-drivers). Without any Vulkan driver the test is skipped and says so; where a driver is
installed but Vulkan does not start, or TAICHI_MPS_REQUIRE_VULKAN=1, it fails instead.
"""

import glob
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps import backend
from taichi_mps.core.particles import FLUID

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DAM = os.path.join(ROOT, "scenes", "dam_break.py")
EPS32 = float(np.finfo(np.float32).eps)
STEPS = 100


def _vulkan_drivers():
    dirs = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"]
    return [f for d in dirs for f in glob.glob(os.path.join(d, "*.json"))]


def _require_vulkan():
    try:
        backend.init("vulkan", "f32")
    except backend.BackendError as e:
        drivers = _vulkan_drivers()
        if os.environ.get("TAICHI_MPS_REQUIRE_VULKAN") == "1" or any("lvp" in os.path.basename(f) for f in drivers):
            pytest.fail(
                f"Vulkan driver installed ({', '.join(drivers) or 'required'}) but Taichi cannot start arch=vulkan: {e}"
            )
        pytest.skip(
            "no Vulkan driver on this machine (install mesa-vulkan-drivers for lavapipe): "
            "the cpu/vulkan comparison needs one"
        )


def _run(arch, precision):
    sim = tm.Simulation(tm.load_scene(DAM, {"D": 0.02}), arch=arch, precision=precision)
    assert (sim.arch, sim.precision) == (arch, precision)
    sim.step(STEPS)
    pos, kind = sim.positions(), sim.kinds()
    fluid = pos[kind == FLUID]
    return {
        "pos": fluid,
        "front": float(fluid[:, 0].max()),
        "lost": int(sim.lost().sum()),
        "tank": float(np.ptp(sim.pos0[:, 0])),
        "D": sim.D,
        "iters": int(sim.last_iterations[0]),
    }


@pytest.fixture(scope="module")
def runs():
    _require_vulkan()
    out = {"vulkan": _run("vulkan", "f32"), "cpu": _run("cpu", "f32"), "cpu64": _run("cpu", "f64")}
    return out


def _assert_agree(cpu, other, tol, label):
    """Every fluid particle and the front of two runs of ``_run`` within ``tol`` (m), none lost."""
    assert cpu["lost"] == other["lost"] == 0
    assert cpu["pos"].shape == other["pos"].shape
    dx = float(np.abs(cpu["pos"] - other["pos"]).max())
    print(
        f"\n{label}: max particle difference {dx:.3g} m (bound {tol:.3g} m), front {cpu['front']:.6f} / "
        f"{other['front']:.6f} m, last solve {cpu['iters']} / {other['iters']} iterations"
    )
    assert dx < tol, f"max particle difference {dx:.3g} m > {tol:.3g} m"
    assert abs(cpu["front"] - other["front"]) < tol
    # the flow did move: the comparison is not of two resting columns
    assert cpu["front"] > 0.16


def test_cpu_and_vulkan_agree_to_f32_round_off(runs):
    tol = 64 * EPS32 * runs["cpu"]["tank"]
    assert 3e-6 < tol < 1e-5
    _assert_agree(runs["cpu"], runs["vulkan"], tol, "cpu/vulkan f32")


def test_f32_round_off_scale_on_cpu(runs):
    """The reference scale: f32 against f64 on one backend differs by the round-off that the flow
    amplifies over the 100 steps (measured 7.7e-5 m = 0.004 D with the default model, 2.8e-7 m with the
    model before it): far below the particle spacing, and above the backends' disagreement in f32."""
    dx = np.abs(runs["cpu"]["pos"] - runs["cpu64"]["pos"]).max()
    assert dx < 0.02 * runs["cpu"]["D"]


def test_cli_vulkan_records_backend(tmp_path):
    _require_vulkan()
    out = tmp_path / "vk"
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "taichi_mps",
            DAM,
            "--set",
            "D=0.02",
            "--set",
            "end_time=0.02",
            "--arch",
            "vulkan",
            "--movie",
            "none",
            "--out-dir",
            str(out),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert (s["arch"], s["precision"], s["status"]) == ("vulkan", "f32", "completed")
    assert "on vulkan (f32)" in r.stdout


def test_f64_request_on_vulkan_is_checked():
    """f64 on Vulkan works on lavapipe; where a driver lacks it, init raises BackendError (one line)."""
    _require_vulkan()
    try:
        used = backend.init("vulkan", "f64")
    except backend.BackendError as e:
        assert "f64" in str(e) and "f32" in str(e)
    else:
        assert used == ("vulkan", "f64")


def _require_cuda():
    """CUDA where Taichi can start it (an NVIDIA GPU and its driver); skipped elsewhere (CI has none),
    failed instead when TAICHI_MPS_REQUIRE_CUDA=1 (scripts/device_check.sh sets it on a GPU machine)."""
    try:
        backend.init("cuda", "f32")
    except backend.BackendError as e:
        if os.environ.get("TAICHI_MPS_REQUIRE_CUDA") == "1":
            pytest.fail(f"TAICHI_MPS_REQUIRE_CUDA=1 but Taichi cannot start arch=cuda: {e}")
        pytest.skip("no CUDA device on this machine: the cpu/cuda comparison needs one")


@pytest.fixture(scope="module")
def cuda_runs():
    _require_cuda()
    return {
        "cuda": _run("cuda", "f32"),
        "cuda64": _run("cuda", "f64"),
        "cpu": _run("cpu", "f32"),
        "cpu64": _run("cpu", "f64"),
    }


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_cpu_and_cuda_agree(cuda_runs, precision):
    """As cpu against vulkan: the same 100 steps on cuda (parallel loops, atomics, the Jacobi-PCG)
    and on cpu (serial, MIC(0)-PCG) agree within 64 f32 ulps of the tank size in f32, and within a
    thousandth of that in f64, where what differs is two pressure solves to the same tolerance. The
    same comparison with vulkan (lavapipe, the same non-serial code path) in place of cuda measured
    1.3-2.4e-7 m in f32 (three runs: lavapipe's atomics vary the order) and 2.2e-10 m in f64, against
    bounds of 5.3e-6 and 5.3e-9 m."""
    suffix = "" if precision == "f32" else "64"
    cpu, gpu = cuda_runs["cpu" + suffix], cuda_runs["cuda" + suffix]
    tol = 64 * EPS32 * cpu["tank"] * (1.0 if precision == "f32" else 1e-3)
    _assert_agree(cpu, gpu, tol, f"cpu/cuda {precision}")


def test_a_compile_error_names_the_kernels_file_and_line():
    """backend.init shortens the tracer's source positions (backend._short_source_positions); a
    compile error still names the file, the line and the kernel."""
    import taichi as ti

    backend.init("cpu")
    f = ti.field(ti.f64, 4)

    @ti.kernel
    def broken():
        for i in range(4):
            f[i] = not_defined_anywhere + 1  # noqa: F821

    with pytest.raises(ti.TaichiNameError, match=r'test_backends\.py", line \d+, in broken') as err:
        broken()
    assert "^" not in str(err.value)  # Taichi's caret line under the source is left out

    backend.init("cpu", debug=True)  # Taichi's full form back
    g = ti.field(ti.f64, 4)

    @ti.kernel
    def broken_in_debug():
        for i in range(4):
            g[i] = not_defined_anywhere + 1  # noqa: F821

    with pytest.raises(ti.TaichiNameError, match=r"line \d+, in broken_in_debug") as err:
        broken_in_debug()
    assert "^" in str(err.value)
    backend.init("cpu")


def test_template_keys_are_taichis_own():
    """backend._fast_template_keys gives a data-oriented object its key without Taichi's isinstance
    tests: the same key (a weak reference to it) as Taichi's own path, and every other argument the
    key Taichi's own path gives."""
    import taichi as ti
    from taichi.lang import kernel_impl

    backend.init("cpu")
    mapper = kernel_impl.TaichiCallableTemplateMapper
    assert mapper.extract_arg is not mapper._slow_extract_arg

    @ti.data_oriented
    class Owner:
        def __init__(self):
            self.x = ti.field(ti.f64, 4)

        @ti.kernel
        def fill(self, value: ti.f64):
            for i in self.x:
                self.x[i] = value

    owner = Owner()
    anno = ti.template()
    fast, slow = mapper.extract_arg(owner, anno, "self"), mapper._slow_extract_arg(owner, anno, "self")
    assert fast == slow and fast() is owner
    for other in (3, 2.5, (1, owner)):
        assert mapper.extract_arg(other, anno, "a") == mapper._slow_extract_arg(other, anno, "a")
    owner.fill(1.5)
    assert owner.x.to_numpy().tolist() == [1.5] * 4
