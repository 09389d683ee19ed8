"""The display the preview opens on: its size in pixels, and what it shows (a screenshot).

Both go through libX11 with ctypes (no xdpyinfo, xwd or ImageMagick needed), so they work under any
X server, Xvfb included; off X11 (macOS, Windows) the size comes from tkinter when it is installed.
``screen_size()`` gives None where no display answers; the preview then uses ``FALLBACK_SIZE``.
"""

import ctypes
import ctypes.util
import os
import sys

import numpy as np

FALLBACK_SIZE = (1366, 768)  # the smallest common laptop screen: a window that fits it fits most
SCREEN_SHARE = 0.9  # the preview window takes at most this share of the screen's width and height
MIN_WINDOW = 200  # px: below this a window shows nothing useful, whatever the screen says


def _x11():
    try:
        x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    except OSError:
        return None
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    x11.XDefaultScreen.argtypes = [ctypes.c_void_p]
    for f in (x11.XDisplayWidth, x11.XDisplayHeight):
        f.argtypes = [ctypes.c_void_p, ctypes.c_int]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XGetImage.restype = ctypes.POINTER(_XImage)
    x11.XGetImage.argtypes = [ctypes.c_void_p, ctypes.c_ulong] + [ctypes.c_int] * 2 + [ctypes.c_uint] * 2
    x11.XGetImage.argtypes += [ctypes.c_ulong, ctypes.c_int]
    x11.XQueryTree.argtypes = [ctypes.c_void_p, ctypes.c_ulong] + [ctypes.POINTER(ctypes.c_ulong)] * 2
    x11.XQueryTree.argtypes += [ctypes.POINTER(ctypes.POINTER(ctypes.c_ulong)), ctypes.POINTER(ctypes.c_uint)]
    x11.XGetGeometry.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_ulong)]
    x11.XGetGeometry.argtypes += [ctypes.POINTER(ctypes.c_int)] * 2 + [ctypes.POINTER(ctypes.c_uint)] * 4
    x11.XFree.argtypes = [ctypes.c_void_p]
    return x11


class _XImage(ctypes.Structure):
    # the leading fields of Xlib's XImage (X11/Xlib.h); only these are read
    _fields_ = [
        ("width", ctypes.c_int),
        ("height", ctypes.c_int),
        ("xoffset", ctypes.c_int),
        ("format", ctypes.c_int),
        ("data", ctypes.POINTER(ctypes.c_ubyte)),
        ("byte_order", ctypes.c_int),
        ("bitmap_unit", ctypes.c_int),
        ("bitmap_bit_order", ctypes.c_int),
        ("bitmap_pad", ctypes.c_int),
        ("depth", ctypes.c_int),
        ("bytes_per_line", ctypes.c_int),
        ("bits_per_pixel", ctypes.c_int),
    ]


class _Display:
    def __init__(self, name=None):
        self.x11 = _x11()
        name = name if name is not None else os.environ.get("DISPLAY", "")
        self.handle = self.x11.XOpenDisplay(name.encode()) if (self.x11 and name) else None

    def __enter__(self):
        return self if self.handle else None

    def __exit__(self, *exc):
        if self.handle:
            self.x11.XCloseDisplay(self.handle)


def screen_size(display=None):
    """(width, height) in pixels of the screen windows open on, or None where none answers."""
    if sys.platform.startswith("linux") or os.environ.get("DISPLAY"):
        with _Display(display) as d:
            if d is None:
                return None
            s = d.x11.XDefaultScreen(d.handle)
            return int(d.x11.XDisplayWidth(d.handle, s)), int(d.x11.XDisplayHeight(d.handle, s))
    try:  # macOS, Windows: the desktop's own toolkit
        import tkinter

        root = tkinter.Tk()
        try:
            root.withdraw()
            return int(root.winfo_screenwidth()), int(root.winfo_screenheight())
        finally:
            root.destroy()
    except Exception:  # noqa: BLE001 - no tkinter, or no desktop session
        return None


def window_limit(display=None):
    """The largest preview window (width, height) for this screen: SCREEN_SHARE of it."""
    w, h = screen_size(display) or FALLBACK_SIZE
    return max(int(SCREEN_SHARE * w), MIN_WINDOW), max(int(SCREEN_SHARE * h), MIN_WINDOW)


def windows(display=None):
    """The top-level windows on an X display: a list of (x, y, width, height)."""
    out = []
    with _Display(display) as d:
        if d is None:
            return out
        x11, h = d.x11, d.handle
        root, parent = ctypes.c_ulong(), ctypes.c_ulong()
        children, n = ctypes.POINTER(ctypes.c_ulong)(), ctypes.c_uint()
        if not x11.XQueryTree(h, x11.XDefaultRootWindow(h), ctypes.byref(root), ctypes.byref(parent), children, n):
            return out
        for i in range(n.value):
            r = ctypes.c_ulong()
            x, y = ctypes.c_int(), ctypes.c_int()
            w, hh, bw, depth = (ctypes.c_uint() for _ in range(4))
            args = [ctypes.byref(v) for v in (r, x, y, w, hh, bw, depth)]
            if x11.XGetGeometry(h, children[i], *args):
                out.append((x.value, y.value, w.value, hh.value))
        if children:
            x11.XFree(children)
    return out


def grab(display=None):
    """What the X display shows now: an (H, W, 3) uint8 image of its root window (24/32-bit TrueColor,
    as Xvfb and desktops use), or None where no display answers."""
    with _Display(display) as d:
        if d is None:
            return None
        x11, h = d.x11, d.handle
        s = x11.XDefaultScreen(h)
        w, hh = x11.XDisplayWidth(h, s), x11.XDisplayHeight(h, s)
        all_planes, z_pixmap = 0xFFFFFFFF, 2
        img = x11.XGetImage(h, x11.XDefaultRootWindow(h), 0, 0, w, hh, all_planes, z_pixmap)
        if not img:
            return None
        try:
            im = img.contents
            if im.bits_per_pixel != 32:
                raise RuntimeError(f"screen grab: {im.bits_per_pixel}-bit pixels are not read (24/32-bit only)")
            raw = np.ctypeslib.as_array(im.data, shape=(im.height * im.bytes_per_line,))
            rows = raw.reshape(im.height, im.bytes_per_line)[:, : 4 * im.width].reshape(im.height, im.width, 4)
            return np.ascontiguousarray(rows[:, :, 2::-1])  # BGRX in memory (little-endian) -> RGB
        finally:
            # XDestroyImage is a macro: free the pixels, then the struct
            x11.XFree(img.contents.data)
            x11.XFree(img)
