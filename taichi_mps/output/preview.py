"""Live preview window (``--preview``): the frames of the movie renderer shown in a ti.GUI window.

Keys: space pauses and resumes, Escape or q quits (the run stops there and its outputs — probes,
summary, movie, snapshots — are written as for a completed run); closing the window quits too.
The window is refreshed at every frame interval of simulated time (``--frame-interval``).

A window needs a display: :func:`display_problem` says why none can be opened (no ``DISPLAY`` on
Linux, or an X server that does not answer), so the command line can refuse ``--preview`` with one
line before anything runs.
"""

import ctypes
import ctypes.util
import os
import sys
import time

import numpy as np


class PreviewQuit(Exception):
    """The user quit from the preview window."""


def display_problem():
    """None when a window can be opened here, else a short reason."""
    if not sys.platform.startswith("linux"):
        return None  # macOS and Windows always have a window system for a desktop session
    disp = os.environ.get("DISPLAY", "")
    if not disp:
        return "no display (DISPLAY is not set)"
    name = ctypes.util.find_library("X11") or "libX11.so.6"
    try:
        x11 = ctypes.CDLL(name)
    except OSError:
        return "libX11 is not installed"
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(disp.encode())
    if not handle:
        return f"cannot open display '{disp}'"
    x11.XCloseDisplay(handle)
    return None


class Preview:
    """``Preview(width, height)``; ``show(image, t)`` with an (H, W, 3) uint8 frame, or
    ``draw(pos, ptype, values, t)`` with a snapshot that ``renderer`` (a render.FrameRenderer) draws;
    raises PreviewQuit when the user quits. ``gui`` may be given (tests pass a stand-in)."""

    HELP = "space: pause/resume   q/Esc: quit"

    def __init__(self, width, height, title="taichi_mps preview", gui=None, say=print, renderer=None):
        if gui is None:
            import taichi as ti

            gui = ti.GUI(title, res=(int(width), int(height)), background_color=0xFFFFFF, show_gui=True)
        self.gui = gui
        self.renderer = renderer
        self.paused = False
        self.say = say
        self.last = None
        self.shown = 0
        self.paused_seconds = 0.0  # wall time spent paused (left out of the run's timings)

    def _draw(self, img, note):
        # the frame is (H, W, 3), row 0 at the top; ti.GUI wants [x, y] with y up
        self.gui.set_image(img[::-1].transpose(1, 0, 2))
        h = img.shape[0]
        self.gui.text(note, (0.01, 1.0 - 30.0 / h), font_size=13, color=0x444444)
        self.gui.show()
        self.shown += 1

    def _poll(self):
        from taichi.ui.gui import GUI

        for e in self.gui.get_events(GUI.PRESS):
            key = e.key
            if key in (GUI.ESCAPE, "q", "Q", GUI.EXIT):
                raise PreviewQuit()
            if key == GUI.SPACE:
                self.paused = not self.paused
                self.say("preview: paused (space resumes, q quits)" if self.paused else "preview: resumed")
        if not self.gui.running:
            raise PreviewQuit()

    def draw(self, pos, ptype=None, values=None, t=0.0):
        """Draw a snapshot with the preview's renderer and show it."""
        self.show(self.renderer.render(pos, ptype, values, t), t)

    def show(self, img, t=None):
        self.last = img
        self._draw(img, self.HELP)
        self._poll()
        t0 = time.perf_counter()
        try:
            while self.paused:
                time.sleep(0.05)
                self._draw(img, "PAUSED - " + self.HELP)
                self._poll()
        finally:
            self.paused_seconds += time.perf_counter() - t0

    def close(self):
        try:
            self.gui.close()
        except Exception:  # noqa: BLE001 - closing a window that the user closed already
            pass
        if self.renderer is not None:
            self.renderer.close()


class Preview3D(Preview):
    """The 3D preview: a GGUI window (view3d.GGUIView) that the mouse turns and zooms.

    Left-drag orbits the view around the drawn region, right-drag up/down (or +/-) zooms, the arrow
    keys turn it; space pauses (the view can still be turned), q/Esc quits. ``frames``: the
    FrameRenderer that gives the colour scale, region and window size; ``tank``: (lo, hi) of the walls."""

    HELP = "drag: orbit   right-drag or +/-: zoom   space: pause   q/Esc: quit"
    STEP = 5.0  # degrees an arrow key turns the view
    DRAG = 180.0  # degrees a drag across the whole window turns it

    def __init__(self, frames, tank, n, say=print):
        from .screen import FALLBACK_SIZE, screen_size
        from .view3d import GGUIView

        sw, sh = screen_size() or FALLBACK_SIZE
        corner = (max(0, (sw - frames.width) // 2), max(0, (sh - frames.height) // 2))  # centred: all on screen
        size = (frames.width, frames.height)
        self.view = GGUIView(frames, tank, size, n, show_window=True, title="the 3D preview", pos=corner)
        super().__init__(frames.width, frames.height, gui=self.view.window, say=say, renderer=frames)
        self.t = 0.0
        self._cursor = None

    def draw(self, pos, ptype=None, values=None, t=0.0):
        self.view.load(pos, ptype, values)
        self.show(None, t)

    def show(self, img, t=None):
        self.t = float(t or 0.0)
        super().show(img, t)

    def _draw(self, img, note):
        self._drag()
        self.view.draw()
        lo, hi = self.view.range
        label = f"t = {self.t:.3f} s" + ("" if lo is None else f"   {self.renderer.color} {lo:.4g} .. {hi:.4g}")
        with self.gui.get_gui().sub_window("taichi_mps", 0.01, 0.01, 0.98, 0.09) as w:
            w.text(label)
            w.text(note)
        self.gui.show()
        self.shown += 1

    def _drag(self):
        """Turn or zoom by the mouse moved since the last frame with a button held."""
        import taichi as ti

        win = self.gui
        x, y = win.get_cursor_pos()
        left, right = win.is_pressed(ti.ui.LMB), win.is_pressed(ti.ui.RMB)
        if self._cursor is not None and (left or right):
            dx, dy = x - self._cursor[0], y - self._cursor[1]
            if left:
                self.view.orbit.turn(-self.DRAG * dx, -self.DRAG * dy)
            else:
                self.view.orbit.zoom(float(np.exp(-2.0 * dy)))
        self._cursor = (x, y) if (left or right) else None

    def _poll(self):
        import taichi as ti

        orbit = self.view.orbit
        for e in self.gui.get_events(ti.ui.PRESS):
            key = e.key
            if key in (ti.ui.ESCAPE, "q", "Q"):
                raise PreviewQuit()
            if key == ti.ui.SPACE:
                self.paused = not self.paused
                self.say("preview: paused (space resumes, q quits)" if self.paused else "preview: resumed")
            turns = {ti.ui.LEFT: (-self.STEP, 0), ti.ui.RIGHT: (self.STEP, 0), ti.ui.UP: (0, self.STEP)}
            turns[ti.ui.DOWN] = (0, -self.STEP)
            if key in turns:
                orbit.turn(*turns[key])
            elif key in ("+", "="):
                orbit.zoom(1 / 1.15)
            elif key == "-":
                orbit.zoom(1.15)
        if not self.gui.running:
            raise PreviewQuit()

    def close(self):
        self.view.close()
        self.renderer.close()
