"""Bad input on the command line: each case gives exactly one line on stderr ("error: ..."), naming
the problem and the fix, exit code 2, no traceback, and no output files (the output folder the
command would have created does not exist afterwards).

Most cases call ``cli.main`` in this process (fast); the ones that depend on the real process —
Taichi's own start-up messages, the environment — run ``python -m taichi_mps`` in a subprocess.
"""

import os
import subprocess
import sys
import textwrap

import pytest

from taichi_mps import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DAM = os.path.join(ROOT, "scenes", "dam_break.py")
FAST = ["--set", "D=0.02", "--set", "end_time=0.01", "--movie", "none", "--quiet"]
OPTS = ["--movie", "none", "--quiet"]  # for the scene files written here
PARAMS = 'PARAMETERS = {"D": 0.02, "dt": 0.001, "nu": 1e-6, "end_time": 0.01}\n'


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _one_error_line(err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("error: "), lines[0]
    assert "Traceback" not in err
    return lines[0]


def _main(argv, capfd):
    rc = cli.main(argv)
    out, err = capfd.readouterr()
    return rc, _one_error_line(err)


def _scene(tmp_path, body, name="case.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return str(path)


TANK = """
    import taichi_mps as tm
    PARAMETERS = {"D": 0.02, "dt": 0.001, "nu": 1e-6, "end_time": 0.01}
    def build(p):
        s = tm.Scene("case", p)
        %s
        return s
"""


def _bad(tmp_path, capfd, argv, *expect):
    out = tmp_path / "out"
    rc, line = _main(list(argv) + ["--out-dir", str(out)], capfd)
    assert rc == 2, line
    for word in expect:
        assert word in line, line
    assert not out.exists(), f"{out} left behind"
    return line


# ------------------------------------------------------------------ the scene file


def test_scene_missing(tmp_path, capfd):
    _bad(tmp_path, capfd, [str(tmp_path / "nope.py")] + FAST, "not found", "nope.py")


def test_scene_syntax_error(tmp_path, capfd):
    path = _scene(tmp_path, "def build(p):\n    return (\n")
    _bad(tmp_path, capfd, [path] + FAST, "syntax error", "line")


def test_scene_raises_on_import(tmp_path, capfd):
    path = _scene(tmp_path, "raise RuntimeError('broken on purpose')\n")
    _bad(tmp_path, capfd, [path] + FAST, "RuntimeError", "broken on purpose")


def test_scene_build_raises(tmp_path, capfd):
    path = _scene(tmp_path, PARAMS + "def build(p):\n    return 1 / 0\n")
    _bad(tmp_path, capfd, [path] + OPTS, "build(p) raised ZeroDivisionError")


def test_scene_without_build(tmp_path, capfd):
    path = _scene(tmp_path, PARAMS)
    _bad(tmp_path, capfd, [path] + OPTS, "does not define build(p)")


def test_scene_build_returns_no_scene(tmp_path, capfd):
    path = _scene(tmp_path, PARAMS + "def build(p):\n    return {'D': 1}\n")
    _bad(tmp_path, capfd, [path] + OPTS, "must return a taichi_mps.Scene", "dict")


# ------------------------------------------------------------------ parameters


def test_unknown_set_name_lists_valid_names(tmp_path, capfd):
    line = _bad(tmp_path, capfd, [DAM, "--set", "Dx=0.01"] + FAST, "unknown parameter 'Dx'", "valid names")
    for name in ("D", "dt", "nu", "end_time", "courant_stop"):
        assert f" {name}," in line or line.endswith(f" {name}"), name


@pytest.mark.parametrize(
    "item,expect",
    [
        ("D=abc", "expected a value of type float"),
        ("max_iter=1.5", "expected a value of type int"),
        ("collision=maybe", "expected a value of type bool"),
        ("solver=lu", "use one of cg, jacobi"),
        ("preconditioner=ilu", "use one of auto, jacobi, ssor, mic"),
        ("ssor_omega=2", "use 0 < ssor_omega < 2"),
        ("mic_tau=1.5", "use 0 <= mic_tau <= 1"),
        ("D", "write NAME=VALUE"),
    ],
)
def test_set_wrong_type(tmp_path, capfd, item, expect):
    _bad(tmp_path, capfd, [DAM] + FAST + ["--set", item], expect)  # the last --set wins


@pytest.mark.parametrize("name", ["D", "dt", "rho", "end_time"])
@pytest.mark.parametrize("value", ["0", "-1"])
def test_non_positive(tmp_path, capfd, name, value):
    argv = [DAM] + FAST + ["--set", f"{name}={value}"]  # the last --set wins
    _bad(tmp_path, capfd, argv, f"{name}=", "must be positive")


def test_influence_radius_below_spacing(tmp_path, capfd):
    _bad(tmp_path, capfd, [DAM, "--set", "re_over_D=0.8"] + FAST, "re_over_D=0.8", "must exceed D")


def test_viscous_number_above_limit(tmp_path, capfd):
    # nu dt / D^2 = 0.1 * 0.001 / 0.02^2 = 0.25 ... x4 -> above the explicit limit 0.514
    _bad(tmp_path, capfd, [DAM, "--set", "nu=1.0"] + FAST, "viscous number", "use dt <=")


# ------------------------------------------------------------------ geometry


def test_fluid_overlapping_walls(tmp_path, capfd):
    path = _scene(tmp_path, TANK % "s.add_tank((0, 0), (0.4, 0.4)); s.add_fluid_box((-0.04, 0), (0.2, 0.2))")
    _bad(tmp_path, capfd, [path] + OPTS, "overlap")


def test_fluid_outside_tank(tmp_path, capfd):
    path = _scene(tmp_path, TANK % "s.add_tank((0, 0), (0.4, 0.4)); s.add_fluid_box((1.0, 0), (1.2, 0.2))")
    _bad(tmp_path, capfd, [path] + OPTS, "outside the tank")


def test_no_fluid(tmp_path, capfd):
    path = _scene(tmp_path, TANK % "s.add_tank((0, 0), (0.4, 0.4))")
    _bad(tmp_path, capfd, [path] + OPTS, "no fluid")


# ------------------------------------------------------------------ options, backend, output folder


def test_unknown_arch(tmp_path, capfd):
    _bad(tmp_path, capfd, [DAM, "--arch", "metal"] + FAST, "--arch metal", "cpu, cuda, vulkan, gpu")


def test_bad_precision(tmp_path, capfd):
    _bad(tmp_path, capfd, [DAM, "--precision", "f16"] + FAST, "f32 or f64")


@pytest.mark.parametrize(
    "argv,expect",
    [
        (["--movie", "run.avi"], ".mp4 or .gif"),
        (["--resolution", "big"], "WxH"),
        (["--fps", "0"], "--fps"),
        (["--frame-interval", "-1"], "--frame-interval"),
        (["--colour", "speed"], "unrecognized arguments"),
    ],
)
def test_bad_options(tmp_path, capfd, argv, expect):
    _bad(tmp_path, capfd, [DAM] + FAST + argv, expect)


def test_extrapolated_surface_pressure_needs_a_depth(tmp_path, capfd):
    _bad(tmp_path, capfd, [DAM] + FAST + ["--set", "surface_pressure=extrapolated"], "surface_depth=0.5")


def test_unwritable_output_folder(tmp_path, capfd):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = blocker / "sub" / "out"  # a regular file as a parent: not writable even as root
    rc, line = _main([DAM] + FAST + ["--out-dir", str(out)], capfd)
    assert rc == 2 and "cannot be written" in line and "--out-dir" in line, line
    assert blocker.read_text() == ""


def test_unwritable_movie_folder_leaves_no_output_folder(tmp_path, capfd):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    argv = [DAM, "--set", "D=0.02", "--quiet", "--movie", str(blocker / "m.mp4")]
    _bad(tmp_path, capfd, argv, "movie folder", "cannot be written")


def test_output_folder_check_removes_what_it_created(tmp_path):
    target = tmp_path / "x" / "y" / "z"
    cli._check_writable(str(target))
    assert not (tmp_path / "x").exists()
    (tmp_path / "kept").mkdir()
    cli._check_writable(str(tmp_path / "kept"))
    assert (tmp_path / "kept").is_dir() and not any((tmp_path / "kept").iterdir())


def test_preview_without_display(tmp_path, capfd, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    _bad(tmp_path, capfd, [DAM, "--preview"] + FAST, "--preview", "DISPLAY is not set", "without --preview")


def test_preview_with_dead_display(tmp_path, capfd, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":97")  # no X server there
    monkeypatch.setattr(sys, "platform", "linux")
    from taichi_mps.output import preview

    if preview.display_problem() is None:
        pytest.skip("an X server answers on :97")
    _bad(tmp_path, capfd, [DAM, "--preview"] + FAST, "--preview", "cannot open display")


# ------------------------------------------------------------------ in a real process


def _run(argv, tmp_path, **env):
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "taichi_mps"] + argv + ["--out-dir", str(out)],
        capture_output=True,
        text=True,
        env=_env(**env),
        timeout=120,
        cwd=str(tmp_path),
    )
    return r, out


def test_process_missing_scene(tmp_path):
    r, out = _run(["missing.py"] + FAST, tmp_path)
    assert r.returncode == 2
    assert "not found" in _one_error_line(r.stderr)
    assert not out.exists()


def test_process_unavailable_vulkan(tmp_path):
    """No Vulkan driver (the loader is pointed at none): Taichi falls back to cpu with warnings of its
    own; the command line reports one line, exit 2, and leaves no output folder."""
    r, out = _run(
        [DAM, "--arch", "vulkan"] + FAST,
        tmp_path,
        VK_ICD_FILENAMES=str(tmp_path / "no_driver.json"),
        VK_DRIVER_FILES=str(tmp_path / "no_driver.json"),
    )
    assert r.returncode == 2, r.stderr
    line = _one_error_line(r.stderr)
    assert "--arch vulkan" in line and "not available" in line and "--arch cpu" in line
    assert not out.exists()


def test_process_unavailable_cuda(tmp_path):
    from taichi._lib import core as _ti_core

    if _ti_core.with_cuda() and os.path.exists("/dev/nvidia0"):
        pytest.skip("CUDA may be available on this machine")
    r, out = _run([DAM, "--arch", "cuda"] + FAST, tmp_path)
    assert r.returncode == 2, r.stderr
    assert "--arch cuda" in _one_error_line(r.stderr)
    assert not out.exists()


# ------------------------------------------------------------------ geometry (core/geometry.py)


def _cube(path, open_mesh=False):
    import meshio
    import numpy as np

    corners = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) * 0.1 + [0.1, 0.0, 0.05]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = [t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    meshio.write(
        str(path), meshio.Mesh(corners, [("triangle", np.array(tris[: -1 if open_mesh else None]))]), binary=True
    )
    return str(path)


TANK3 = TANK.replace('tm.Scene("case", p)', 'tm.Scene("case", p, dim=3)')


@pytest.mark.parametrize(
    "body,expect",
    [
        (
            "s.add_wall_polygon([(0, 0), (1, 1), (1, 0), (0, 1)])\n        s.add_fluid_box((0.4, 0.1), (0.6, 0.3))",
            ("wall polygon crosses itself", "reorder the points"),
        ),
        (
            "s.add_tank((0, 0), (1, 1))\n        s.add_solid_box((0.2, 0), (0.5, 0.3))\n"
            "        s.add_fluid_box((0.25, 0.05), (0.45, 0.25))",
            ("lies inside a solid", "move it"),
        ),
        (
            "s.add_tank((0, 0), (1, 1))\n        s.add_solid_box((0.8, 0), (1.2, 0.3))\n        s.add_fluid_box((0, 0), (0.4, 0.4))",
            ("solid box reaches outside the tank", "inside the tank's walls"),
        ),
        (
            "s.add_wall_polygon([(0, 0), (1, 0), (1, 1), (0, 1)])\n        s.add_wall_polygon([(0.9, 0), (0.9, 0.3), (1.3, 0.3), (1.3, 0)])\n"
            "        s.add_fluid_box((0, 0), (0.4, 0.4))",
            ("wall polygon reaches outside the tank",),
        ),
        (
            "s.add_tank((0, 0), (1, 1))\n        s.add_fluid_polygon([(0.1, 0.1), (0.5, 0.5), (0.5, 0.1), (0.1, 0.5)])",
            ("fluid polygon crosses itself", "reorder the points"),
        ),
        (
            "s.add_tank((0, 0), (1, 1))\n        s.add_fluid_region(lambda x: x[:, 2] > 0, (0, 0), (0.4, 0.4))",
            ("fluid region: inside(points) raised IndexError",),
        ),
    ],
)
def test_bad_geometry(tmp_path, capfd, body, expect):
    _bad(tmp_path, capfd, [_scene(tmp_path, TANK % body)] + OPTS, *expect)


def test_mesh_not_found(tmp_path, capfd):
    body = f"s.add_tank((0, 0, 0), (0.4, 0.4, 0.2))\n        s.add_mesh({str(tmp_path / 'box.stl')!r})"
    _bad(tmp_path, capfd, [_scene(tmp_path, TANK3 % body)] + OPTS, "mesh file", "box.stl", "not found")


def test_mesh_obstacle_outside_the_tank(tmp_path, capfd):
    path = _cube(tmp_path / "cube.stl")  # x from 0.1 to 0.2: the tank ends at 0.15
    body = f"s.add_tank((0, 0, 0), (0.15, 0.4, 0.4))\n        s.add_mesh({path!r})"
    _bad(
        tmp_path, capfd, [_scene(tmp_path, TANK3 % body)] + OPTS, "reaches outside the tank", "inside the tank's walls"
    )


def test_mesh_not_closed(tmp_path, capfd):
    path = _cube(tmp_path / "open.stl", open_mesh=True)
    body = f"s.add_tank((0, 0, 0), (0.4, 0.4, 0.2))\n        s.add_mesh({path!r})"
    _bad(tmp_path, capfd, [_scene(tmp_path, TANK3 % body)] + OPTS, "is not closed", "make it watertight")


# ------------------------------------------------------------------ motion files (core/forcing.py)

SLOSH = os.path.join(ROOT, "scenes", "slosh.py")
MOTION_FILES = [
    (None, ["no such file"]),
    ("t,x\n0,0\n0.01,0\n0.01,0\n0.03,0\n0.04,0\n", ["time does not increase", "t = 0.01"]),
    ("t\n0\n0.01\n0.02\n0.03\n", ["header t", "any of"]),
    ("x,theta\n0,0\n1,0\n2,0\n3,0\n", ["header x,theta", "give t"]),
    ("t,x,roll\n0,0,0\n1,0,0\n2,0,0\n3,0,0\n", ["header t,x,roll"]),
    ("t,x\n0,0\n0.001,0\n0.002,0\n0.003,0\n", ["covers t = 0..0.003", "end_time"]),
    ("t,x\n0,0\n1,oops\n2,0\n3,0\n", ["not numbers"]),
    ("t,x\n0,0\n1,0\n", ["at least 4 rows"]),
    ("t,x,theta\n0,0,0\n1,0\n2,0,0\n3,0,0\n", ["data row 2 has 2 values", "every column"]),
]


@pytest.mark.parametrize("text, expect", MOTION_FILES)
def test_bad_motion_file(tmp_path, capfd, text, expect):
    path = tmp_path / "motion.csv"
    if text is not None:
        path.write_text(text)
    argv = [SLOSH, "--set", "motion=file", "--set", f"motion_file={path}"] + FAST
    _bad(tmp_path, capfd, argv, "motion_file=", *expect)


def test_motion_file_not_given_and_unknown_motion(tmp_path, capfd):
    _bad(tmp_path, capfd, [SLOSH, "--set", "motion=file"] + FAST, "motion_file=PATH")
    _bad(tmp_path, capfd, [SLOSH, "--set", "motion=yaw"] + FAST, "motion=yaw", "sway, heave, roll, pitch, file")
