"""3D frames and the 3D preview drawn by Taichi's GGUI: the fluid as lit spheres coloured by the same
colour scale as the 2D renderer (render.FrameRenderer.colours), the tank as its edges and floor.

GGUI draws with Vulkan whatever arch the simulation runs on (on a machine without a GPU, Mesa's
lavapipe): the particles are copied into f32 fields of its own once a frame, never per step. Where
Vulkan is missing, ``ti.ui.Window`` raises and the caller (frames.py) falls back to the orthographic
projection of render.py.

One GGUI window at a time: with two alive in one process Taichi 1.7.4 crashes (a segmentation fault
when either is destroyed, or at exit; they share one ImGui context, taichi-dev/taichi#7784), so a second GGUIView raises OneWindowOnly while the first is
open, and the caller falls back to the projection for it.

The camera orbits the centre of the drawn region: azimuth from +z towards +x, elevation above the
horizon, and a distance that fits the region's bounding sphere in the view.
"""

import contextlib
import math
import os

import numpy as np

from .render import FLUID, HEADER

IMGUI_INI = "imgui.ini"
FOV = 45.0  # GGUI's default vertical field of view [degrees]
AZIMUTH, ELEVATION = 35.0, 25.0  # the movie's view: front-right, from above [degrees]
BACKGROUND = (1.0, 1.0, 1.0)
EDGE_RGB = (0.45, 0.45, 0.45)
FLOOR_RGB = (0.82, 0.82, 0.82)


class Orbit:
    """A camera on a sphere around the centre of the box ``lo``..``hi``: ``eye()`` from azimuth,
    elevation (degrees) and ``distance`` (metres), at first the nearest that shows the whole box in a
    view of ``aspect`` = width / height. ``turn``/``zoom`` change it by mouse drags or keys."""

    def __init__(self, lo, hi, aspect):
        self.lo, self.hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        self.centre = 0.5 * (self.lo + self.hi)
        self.azimuth, self.elevation = AZIMUTH, ELEVATION
        self.tan_v = math.tan(math.radians(FOV) / 2.0)
        self.tan_h = self.tan_v * aspect
        self.fit = self.distance = self.fitting_distance()

    def _basis(self):
        a, e = math.radians(self.azimuth), math.radians(self.elevation)
        back = np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])  # towards the eye
        right = np.cross([0.0, 1.0, 0.0], back)
        right /= np.linalg.norm(right)
        return back, right, np.cross(back, right)

    def fitting_distance(self, margin=1.08):
        """The nearest eye distance at which every corner of the box is inside the view."""
        back, right, up = self._basis()
        corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
        c = self.lo + corners * (self.hi - self.lo) - self.centre
        need = c @ back + np.maximum(np.abs(c @ right) / self.tan_h, np.abs(c @ up) / self.tan_v)
        return margin * float(need.max())

    def eye(self):
        return self.centre + self.distance * self._basis()[0]

    def turn(self, d_azimuth, d_elevation):
        self.azimuth = (self.azimuth + d_azimuth) % 360.0
        self.elevation = float(np.clip(self.elevation + d_elevation, -89.0, 89.0))

    def zoom(self, factor):
        self.distance = float(np.clip(self.distance * factor, 0.05 * self.fit, 20.0 * self.fit))


def _box_edges(lo, hi):
    """The 12 edges of a box as 24 line vertices."""
    c = [np.array([x, y, z]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    pairs = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    return np.array([c[k] for p in pairs for k in p], dtype=np.float32)


@contextlib.contextmanager
def _quiet(ti):
    """Taichi's log at errors only for the block, then back at its level."""
    level = next((v for v in ("trace", "debug", "info", "warn") if ti._logging.is_logging_effective(v)), "error")
    ti.set_logging_level(ti.ERROR)
    try:
        yield
    finally:
        ti.set_logging_level(level)


class OneWindowOnly(RuntimeError):
    """A GGUI window is open already in this process."""


_open_views = []  # the GGUIView whose window is open (at most one)


class GGUIView:
    """A GGUI window (``show_window=False``: off-screen) that draws particle snapshots.

    ``frames``: the FrameRenderer whose colour scale (and drawn region, ``box_min``/``box_max``)
    this view shares; ``tank``: (lo, hi) of the walls' particles; ``size``: (W, H) px; ``n``: the
    number of particles (the fields' size); ``pos``: the window's top-left corner on the screen.
    """

    def __init__(self, frames, tank, size, n, show_window=False, title="taichi_mps 3D", pos=(0, 0)):
        import taichi as ti

        if _open_views:
            raise OneWindowOnly(f"a GGUI window is open already ({_open_views[0].title}); Taichi takes one at a time")
        self.ti = ti
        self.frames = frames
        self.title = title
        self.size = (int(size[0]), int(size[1]))
        # GGUI's Dear ImGui saves its window layout to ./imgui.ini: removed again on close if it is new
        self._ini = None if os.path.exists(IMGUI_INI) else os.path.abspath(IMGUI_INI)
        self.window = ti.ui.Window(title, self.size, show_window=show_window, vsync=False, pos=tuple(pos))
        _open_views.append(self)
        self.scene = self.window.get_scene()
        self.canvas = self.window.get_canvas()
        self.camera = ti.ui.Camera()
        self.camera.fov(FOV)
        lo, hi = frames.box_min, frames.box_max
        t_lo, t_hi = np.asarray(tank[0], dtype=np.float64), np.asarray(tank[1], dtype=np.float64)
        t_hi = np.minimum(t_hi, hi)  # the edges of the drawn region, not of the full wall height
        self.orbit = Orbit(np.maximum(lo, t_lo), t_hi, self.size[0] / self.size[1])
        self.centres = ti.Vector.field(3, ti.f32, shape=max(int(n), 1))
        self.rgb = ti.Vector.field(3, ti.f32, shape=max(int(n), 1))
        self.edges = ti.Vector.field(3, ti.f32, shape=24)
        self.edges.from_numpy(_box_edges(t_lo, t_hi))
        y = t_lo[1]
        floor = np.array([[t_lo[0], y, t_lo[2]], [t_hi[0], y, t_lo[2]], [t_hi[0], y, t_hi[2]], [t_lo[0], y, t_hi[2]]])
        self.floor = ti.Vector.field(3, ti.f32, shape=4)
        self.floor.from_numpy(floor.astype(np.float32))
        self.floor_index = ti.field(ti.i32, shape=6)
        self.floor_index.from_numpy(np.array([0, 1, 2, 0, 2, 3], dtype=np.int32))
        self.count = 0
        self.range = (None, None)

    def load(self, pos, ptype=None, values=None):
        """Copy a snapshot's fluid particles and their colours into the view's fields."""
        rgb, keep, lo, hi = self.frames.colours(pos, ptype, values)
        pos = np.asarray(pos, dtype=np.float64)
        kinds = np.zeros(len(pos), np.int64) if ptype is None else np.asarray(ptype).reshape(-1)
        show = keep & (kinds == FLUID)
        m = int(show.sum())
        c = np.zeros((self.centres.shape[0], 3), dtype=np.float32)
        col = np.zeros_like(c)
        c[:m] = pos[show, :3]
        col[:m] = rgb[show] / 255.0
        with _quiet(self.ti):  # from_numpy's kernel warns of f64 -> f32 on an f32 backend
            self.centres.from_numpy(c)
            self.rgb.from_numpy(col)
        self.count = m
        self.range = (lo, hi)
        self.frames._spacing_for(pos, keep)

    def draw(self):
        """Render the loaded snapshot from the orbit's camera into the window's image."""
        with _quiet(self.ti):  # GGUI's own kernels warn of f64 -> f32 where the run is in f64
            self._draw()

    def _draw(self):
        eye = self.orbit.eye()
        self.camera.position(*eye)
        self.camera.lookat(*self.orbit.centre)
        self.camera.up(0.0, 1.0, 0.0)
        self.scene.set_camera(self.camera)
        self.scene.ambient_light((0.6, 0.6, 0.6))
        self.scene.point_light(pos=tuple(eye + np.array([0.0, 2.0 * self.orbit.distance, 0.0])), color=(0.5, 0.5, 0.5))
        self.scene.mesh(self.floor, indices=self.floor_index, color=FLOOR_RGB, two_sided=True)
        self.scene.lines(self.edges, width=2.0, color=EDGE_RGB)
        if self.count:
            radius = 0.5 * float(self.frames.spacing)
            self.scene.particles(self.centres, radius=radius, per_vertex_color=self.rgb, index_count=self.count)
        self.canvas.set_background_color(BACKGROUND)
        self.canvas.scene(self.scene)

    def image(self):
        """The window's image as (H, W, 3) uint8, row 0 at the top."""
        with _quiet(self.ti):  # GGUI logs a line for each image read back
            buf = self.window.get_image_buffer_as_numpy()  # (W, H, 4) float, [x, y] with y up
        rgb = np.clip(buf[:, ::-1, :3] * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(rgb.transpose(1, 0, 2))

    def close(self):
        if self not in _open_views:
            return
        _open_views.remove(self)
        try:
            self.window.destroy()
        except Exception:  # noqa: BLE001 - a window the user closed already
            pass
        if self._ini and os.path.exists(self._ini):
            os.remove(self._ini)


class GGUIFrames:
    """Movie frames of a 3D run drawn off-screen by GGUI, with the 2D renderer's header (time and
    colour bar) on top: ``render(pos, ptype, values, t)`` -> (H, W, 3) uint8, like FrameRenderer."""

    def __init__(self, frames, tank, n):
        self.frames = frames
        self.width, self.height = frames.width, frames.height
        self.view = GGUIView(
            frames, tank, (frames.width, frames.height - HEADER), n, show_window=False, title="the movie's frames"
        )

    def render(self, pos, ptype=None, values=None, t=0.0):
        self.view.load(pos, ptype, values)
        self.view.draw()
        lo, hi = self.view.range
        return self.frames.compose(self.view.image(), lo, hi, t)

    def close(self):
        self.view.close()
        self.frames.close()
