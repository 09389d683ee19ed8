"""Fake key presses and mouse drags on an X display through libXtst (ctypes), as a user would make them:
the window tests of test_cli.py and test_view.py drive their previews with it under Xvfb."""

import ctypes
import time


class XTest:
    """Fake key presses and mouse drags on an X display (libXtst), as a user would make them."""

    def __init__(self, display):
        self.xtst = ctypes.CDLL("libXtst.so.6")  # OSError where it is not installed
        x11 = self.x11 = ctypes.CDLL("libX11.so.6")
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        x11.XStringToKeysym.restype = ctypes.c_ulong
        x11.XStringToKeysym.argtypes = [ctypes.c_char_p]
        x11.XKeysymToKeycode.restype = ctypes.c_ubyte
        x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
        x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        self.xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
        self.xtst.XTestFakeButtonEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
        self.xtst.XTestFakeMotionEvent.argtypes = [ctypes.c_void_p] + [ctypes.c_int] * 3 + [ctypes.c_ulong]
        self.d = x11.XOpenDisplay(display.encode())
        if not self.d:
            raise OSError(f"cannot open the X display {display}")

    def move(self, x, y):
        self.xtst.XTestFakeMotionEvent(self.d, -1, int(x), int(y), 0)
        self.x11.XFlush(self.d)

    def key(self, name, at=(60, 120)):
        self.move(*at)  # the pointer in the window: it gets the key
        code = self.x11.XKeysymToKeycode(self.d, self.x11.XStringToKeysym(name.encode()))
        self.xtst.XTestFakeKeyEvent(self.d, code, 1, 0)
        self.xtst.XTestFakeKeyEvent(self.d, code, 0, 0)
        self.x11.XFlush(self.d)

    def drag(self, start, end, steps=10, pause=0.1):
        """Left button held from ``start`` to ``end``, slowly enough for a preview at 20 redraws/s."""
        self.move(*start)
        self.xtst.XTestFakeButtonEvent(self.d, 1, 1, 0)
        self.x11.XFlush(self.d)
        for k in range(1, steps + 1):
            time.sleep(pause)
            self.move(start[0] + (end[0] - start[0]) * k / steps, start[1] + (end[1] - start[1]) * k / steps)
        time.sleep(pause)
        self.xtst.XTestFakeButtonEvent(self.d, 1, 0, 0)
        self.x11.XFlush(self.d)

    def close(self):
        self.x11.XCloseDisplay(self.d)
