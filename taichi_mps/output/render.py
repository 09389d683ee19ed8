"""Headless frame rendering of particle snapshots into RGB images.

Drawing is done with Taichi's software canvas ``ti.GUI(show_gui=False)``
(a C++ rasteriser: no display, no Vulkan, no ``ti.init`` needed -- it only
uses the Taichi core library, never launches a kernel, so it works whatever
arch the solver was initialised with, or before ``ti.init``). Text is drawn
with ``gui.text``; the colour bar is pasted into the image with numpy.

Rendering costs a few ms a frame, negligible next to the solver (docs/cli.md, "Movies").

Coordinates: 2-D uses (x, y) with y up. 3-D uses x horizontal, y vertical,
z depth; it is drawn as a front view projected onto x-y, viewer at +z.
In 3-D, wall/dummy particles nearer to the viewer than the front-most fluid
particle are cut away; the remaining walls are drawn first (a grey backdrop) and the fluid on
top of them, each group sorted far-to-near and shaded darker with depth.
"""

from __future__ import annotations

import os

import numpy as np

FLUID, WALL, DUMMY, LOST = 0, 1, 2, 3

_WALL_RGB = (150, 150, 150)
_DUMMY_RGB = (85, 85, 85)
_TYPE_FLUID_RGB = (40, 110, 200)
_BACKGROUND = 0xFFFFFF
_TEXT = 0x000000
_BOX_OUTLINE = 0xC8C8C8

_FIELDS = {
    "pressure": ("pressure [Pa]", "viridis"),
    "speed": ("speed [m/s]", "plasma"),
    "type": ("particle type", None),
}

HEADER = 50  # px strip on top: time, colour bar, labels
_MARGIN = 8  # px around the box
MOVIE_MAX_SIZE = (640, 720)  # default movie frame: 640 wide, at most 720 high (a 720p player's height)


def fit_size(ext, max_size):
    """(W, H) of the frame, header included, that shows a domain of extent ``ext`` (metres, x and y)
    at its true aspect ratio as large as fits in ``max_size``; both even (H.264 needs it)."""
    max_w, max_h = int(max_size[0]), int(max_size[1])
    scale = min((max_w - 2 * _MARGIN) / ext[0], (max_h - HEADER - 2 * _MARGIN) / ext[1])
    W = int(np.ceil(ext[0] * scale - 1e-6)) + 2 * _MARGIN
    H = int(np.ceil(ext[1] * scale - 1e-6)) + HEADER + 2 * _MARGIN
    return _even(W, max_w), _even(H, max_h)


def _even(v, cap):
    """``v`` made even (H.264 needs even sizes) without passing ``cap``."""
    v = min(v, cap)
    return v + 1 if v % 2 and v < cap else v - v % 2


def drawn_box(pos, kinds, spacing, whole_tank=False):
    """(box_min, box_max) of the region a frame shows: the whole tank in x (and z), and in y from the
    floor up to twice the water's initial height above its lowest particle, never above the walls:
    room for a wave as high again as the water, without the empty top of a tall tank (water that
    goes higher is left out, and said). ``whole_tank`` draws the walls' full height."""
    pos = np.asarray(pos, dtype=np.float64)
    lo, hi = pos.min(axis=0) - spacing, pos.max(axis=0) + spacing
    fluid = pos[np.asarray(kinds) == FLUID]
    if not whole_tank and len(fluid):
        y0, y1 = fluid[:, 1].min(), fluid[:, 1].max()
        hi[1] = min(hi[1], y1 + (y1 - y0) + spacing)
    return lo, hi


def _pack(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 -> 0xRRGGBB uint32."""
    rgb = rgb.astype(np.uint32)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def _unpack(c: np.ndarray) -> np.ndarray:
    c = c.astype(np.uint32)
    return np.stack([(c >> 16) & 255, (c >> 8) & 255, c & 255], axis=-1).astype(np.uint8)


def _lut(name: str) -> np.ndarray:
    """256x3 uint8 lookup table sampled once from a matplotlib colormap."""
    import matplotlib

    cmap = matplotlib.colormaps[name]
    return np.round(cmap(np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _text_width(s: str, size: float) -> float:
    """Rough width in px of ``gui.text`` output (proportional font, ~0.45 em)."""
    return 0.45 * size * len(s)


def estimate_spacing(pos: np.ndarray, sample: int = 128, seed: int = 0) -> float:
    """Median nearest-neighbour distance of a random sample of particles."""
    pos = np.asarray(pos, dtype=np.float64)
    n = len(pos)
    if n < 2:
        return 0.0
    rng = np.random.default_rng(seed)
    q = pos[rng.choice(n, size=min(sample, n), replace=False)]
    best = np.full(len(q), np.inf)
    chunk = max(1, 1_000_000 // len(q))
    for s in range(0, n, chunk):
        d2 = np.zeros((len(q), min(chunk, n - s)))
        for k in range(pos.shape[1]):
            d2 += np.subtract.outer(q[:, k], pos[s : s + chunk, k]) ** 2
        d2[d2 == 0.0] = np.inf  # the particle itself / coincident ones
        np.minimum(best, d2.min(axis=1), out=best)
    best = best[np.isfinite(best)]
    return float(np.sqrt(np.median(best))) if len(best) else 0.0


class FrameRenderer:
    """Render particle snapshots to ``(H, W, 3)`` uint8 images.

    ``box_min``/``box_max``: the domain drawn (its true aspect ratio is kept).
    ``resolution``: ``(W, H)`` of the whole image including the 50 px header
    (the domain centred in it); ``None``: the largest frame of the domain's
    aspect that fits in ``max_size`` (default MOVIE_MAX_SIZE). Particles above
    ``box_max`` are not drawn; the first frame with fluid there is told to
    ``say`` (if given). ``color``: ``"pressure"``, ``"speed"`` or ``"type"``.
    ``value_range``: fixed ``(lo, hi)`` for the colour map; ``None`` uses
    ``0 .. running max`` of the 99th percentile of the fluid values seen so far
    (monotone, so colours do not flicker). ``spacing``: particle spacing in
    metres (sets the disc radius); ``None`` estimates it once from the first
    frame. ``dim``: 2 or 3.
    """

    def __init__(
        self,
        box_min,
        box_max,
        resolution=None,
        color="pressure",
        value_range=None,
        dim=2,
        spacing=None,
        max_size=None,
        say=None,
    ):
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        if color not in _FIELDS:
            raise ValueError(f"color must be one of {', '.join(_FIELDS)}; got {color!r}")
        self.dim = dim
        self.color = color
        self.box_min = np.asarray(box_min, dtype=np.float64)[:dim]
        self.box_max = np.asarray(box_max, dtype=np.float64)[:dim]
        if self.box_min.shape != (dim,) or self.box_max.shape != (dim,):
            raise ValueError(f"box_min/box_max need {dim} components")
        ext = self.box_max[:2] - self.box_min[:2]
        if np.any(ext <= 0):
            raise ValueError("box_max must be greater than box_min in x and y")
        self.value_range = None if value_range is None else (float(value_range[0]), float(value_range[1]))
        self.spacing = None if spacing is None else float(spacing)
        self._auto_max = 0.0
        self._lut = _lut(_FIELDS[color][1]) if _FIELDS[color][1] else None
        self._lut_packed = _pack(self._lut) if self._lut is not None else None

        if resolution is None:
            W, H = fit_size(ext, max_size or MOVIE_MAX_SIZE)
        else:
            W, H = int(resolution[0]), int(resolution[1])
            if W < 16 or H < HEADER + 16:
                raise ValueError(f"resolution {resolution} too small (need H >= {HEADER + 16})")
        self.width, self.height = W, H
        avail_w = W - 2 * _MARGIN
        avail_h = H - HEADER - 2 * _MARGIN
        self.scale = float(min(avail_w / ext[0], avail_h / ext[1]))  # px per metre
        # pixel origin of box_min (x from left, y from bottom), box centred
        self._ox = (W - ext[0] * self.scale) / 2.0
        self._oy = _MARGIN + (avail_h - ext[1] * self.scale) / 2.0
        self._gui = None
        self.say = say
        self.fluid_above = 0  # frames in which fluid was above the drawn region

    # ------------------------------------------------------------------ utils
    def _get_gui(self):
        if self._gui is None:
            import taichi as ti

            # TI_GUI_SHOW=1 in the environment would force a window open.
            saved = os.environ.pop("TI_GUI_SHOW", None)
            try:
                self._gui = ti.GUI(
                    "taichi_mps", res=(self.width, self.height), background_color=_BACKGROUND, show_gui=False
                )
            finally:
                if saved is not None:
                    os.environ["TI_GUI_SHOW"] = saved
        return self._gui

    def close(self):
        """Release the Taichi canvas."""
        if self._gui is not None:
            self._gui.close()
            self._gui = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def to_pixels(self, pos) -> np.ndarray:
        """World (x, y) -> pixel (col, row) with row 0 at the image top."""
        pos = np.asarray(pos, dtype=np.float64)
        col = self._ox + (pos[:, 0] - self.box_min[0]) * self.scale
        row = self.height - (self._oy + (pos[:, 1] - self.box_min[1]) * self.scale)
        return np.stack([col, row], axis=1)

    def current_range(self):
        """The (lo, hi) the colour map currently uses."""
        if self.value_range is not None:
            return self.value_range
        return (0.0, self._auto_max if self._auto_max > 0 else 1.0)

    def _field_values(self, values, n):
        name = self.color
        v = None if values is None else values.get(name)
        if v is None and name == "speed" and values is not None and values.get("velocity") is not None:
            v = np.linalg.norm(np.asarray(values["velocity"], dtype=np.float64).reshape(n, -1), axis=1)
        if v is None:
            raise KeyError(f"FrameRenderer(color={name!r}) needs values[{name!r}] (an (N,) array)")
        v = np.asarray(v, dtype=np.float64).reshape(-1)
        if v.shape != (n,):
            raise ValueError(f"values[{name!r}] has shape {v.shape}, expected ({n},)")
        return v

    # ----------------------------------------------------------------- render
    def colours(self, pos, ptype=None, values=None):
        """The colour of each particle: ``(rgb (N, 3) uint8, keep (N,) bool, lo, hi)``, with ``keep``
        False for LOST and non-finite particles and ``(lo, hi)`` the colour map's range (None for
        ``color="type"``). Feeds the running maximum of the colour range."""
        pos = np.asarray(pos, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] < 2:
            raise ValueError(f"pos must be (N, {self.dim}), got shape {pos.shape}")
        n = len(pos)
        ptype = np.zeros(n, dtype=np.int64) if ptype is None else np.asarray(ptype).reshape(-1).astype(np.int64)
        if ptype.shape != (n,):
            raise ValueError(f"ptype has shape {ptype.shape}, expected ({n},)")
        keep = (ptype != LOST) & np.all(np.isfinite(pos), axis=1)
        fluid = keep & (ptype == FLUID)
        rgb = np.empty((n, 3), dtype=np.uint8)
        rgb[:] = _WALL_RGB
        rgb[ptype == DUMMY] = _DUMMY_RGB
        lo = hi = None
        if self.color == "type":
            rgb[ptype == FLUID] = _TYPE_FLUID_RGB
        else:
            v = self._field_values(values, n)
            fv = v[fluid]
            fv = fv[np.isfinite(fv)]
            if self.value_range is None and len(fv):
                self._auto_max = max(self._auto_max, float(np.percentile(fv, 99.0)))
            lo, hi = self.current_range()
            span = hi - lo if hi > lo else 1.0
            with np.errstate(invalid="ignore"):
                x = np.nan_to_num((v[fluid] - lo) / span, nan=0.0)
            idx = np.clip((x * 255.0 + 0.5).astype(np.int64), 0, 255)
            rgb[fluid] = self._lut[idx]
        return rgb, keep, lo, hi

    def _spacing_for(self, pos, keep):
        if self.spacing is None or self.spacing <= 0:
            est = estimate_spacing(pos[keep][:, : self.dim])
            self.spacing = est if est > 0 else float(np.min(self.box_max[:2] - self.box_min[:2])) / 50.0
        return self.spacing

    def _note_above(self, pos, ptype, keep, t):
        """Leave out what is above the drawn region; say so the first time fluid is there."""
        above = keep & (pos[:, 1] > self.box_max[1])
        if np.any(above & (ptype == FLUID)):
            self.fluid_above += 1
            if self.fluid_above == 1 and self.say is not None:
                self.say(
                    f"render: water above the drawn region at t = {float(t):.3g} s (not drawn); "
                    "--view-region tank draws the whole tank"
                )
        return keep & ~above

    def render(self, pos, ptype=None, values=None, t=0.0, spacing=None) -> np.ndarray:
        """Draw one snapshot; returns an ``(H, W, 3)`` uint8 image.

        ``pos``: (N, dim) positions; ``ptype``: (N,) type codes (None = all
        fluid; LOST and non-finite particles are skipped); ``values``: dict
        with ``'pressure'`` and/or ``'speed'`` (N,) arrays (``'speed'`` may be
        replaced by ``'velocity'`` (N, dim)); ``t``: time printed in the header.
        """
        pos = np.asarray(pos, dtype=np.float64)
        rgb, keep, lo, hi = self.colours(pos, ptype, values)
        n = len(pos)
        ptype = np.zeros(n, dtype=np.int64) if ptype is None else np.asarray(ptype).reshape(-1).astype(np.int64)
        if spacing is not None:
            self.spacing = float(spacing)
        radius = max(0.55 * self._spacing_for(pos, keep) * self.scale, 1.0)
        keep = self._note_above(pos, ptype, keep, t)
        fluid = keep & (ptype == FLUID)

        if self.dim == 3 and fluid.any():
            # cut away the near-side walls so the fluid is visible
            zmax = pos[fluid, 2].max() + 0.5 * self.spacing
            keep &= (ptype == FLUID) | (pos[:, 2] <= zmax)
        idx = np.nonzero(keep)[0]
        if self.dim == 3:
            z = pos[idx, 2]
            grp = np.where(ptype[idx] == FLUID, 1, 0)
            order = np.lexsort((z, grp))  # walls/dummies first, then far-to-near
            idx = idx[order]
            z0, z1 = self.box_min[2], self.box_max[2]
            depth = np.clip((pos[idx, 2] - z0) / (z1 - z0), 0.0, 1.0) if z1 > z0 else np.ones(len(idx))
            shade = (0.55 + 0.45 * depth)[:, None]
            cols = _pack(np.clip(rgb[idx] * shade + 0.5, 0, 255).astype(np.uint8))
        else:
            # dummy below wall below fluid
            rank = np.select([ptype[idx] == DUMMY, ptype[idx] == WALL], [0, 1], 2)
            idx = idx[np.argsort(rank, kind="stable")]
            cols = _pack(rgb[idx])

        gui = self._get_gui()
        gui.clear(_BACKGROUND)
        W, H = self.width, self.height
        ext = (self.box_max[:2] - self.box_min[:2]) * self.scale
        gui.rect(
            (self._ox / W, (self._oy + ext[1]) / H),
            ((self._ox + ext[0]) / W, self._oy / H),
            radius=1,
            color=_BOX_OUTLINE,
        )
        if len(idx):
            p = pos[idx, :2]
            uv = np.empty((len(idx), 2), dtype=np.float32)
            uv[:, 0] = (self._ox + (p[:, 0] - self.box_min[0]) * self.scale) / W
            uv[:, 1] = (self._oy + (p[:, 1] - self.box_min[1]) * self.scale) / H
            gui.circles(uv, radius=radius, color=cols)
        return self._finish(gui, lo, hi, t)

    def compose(self, body, lo, hi, t) -> np.ndarray:
        """A frame whose picture below the header is ``body`` ((H - 50, W, 3) uint8, e.g. a 3D view
        drawn elsewhere), with this renderer's header: the time and the colour bar."""
        gui = self._get_gui()
        full = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
        full[HEADER:] = body
        gui.set_image(full[::-1].transpose(1, 0, 2))
        return self._finish(gui, lo, hi, t)

    def _finish(self, gui, lo, hi, t):
        """Draw the header (time, colour bar, labels) and read the canvas back as (H, W, 3) uint8."""
        W, H = self.width, self.height
        # header text (gui.text anchors at the top-left corner, y up)
        gui.text(f"t = {float(t):.3f} s", (_MARGIN / W, 1.0 - 6 / H), font_size=17, color=_TEXT)
        bar_w = int(np.clip(0.45 * W, 80, 260))
        bx1 = W - 12
        bx0 = bx1 - bar_w
        label, _ = _FIELDS[self.color]
        swatches = []
        if self.color == "type":
            x = bx0
            for name, c in (("fluid", _TYPE_FLUID_RGB), ("wall", _WALL_RGB), ("dummy", _DUMMY_RGB)):
                swatches.append((x, c))
                gui.text(name, ((x + 16) / W, 1.0 - 19 / H), font_size=13, color=_TEXT)
                x += 16 + int(_text_width(name, 13)) + 12
        else:
            gui.text(label, (bx0 / W, 1.0 - 3 / H), font_size=13, color=_TEXT)
            gui.text(_fmt(lo), (bx0 / W, 1.0 - 34 / H), font_size=12, color=_TEXT)
            s_hi = _fmt(hi)
            gui.text(s_hi, (max(bx0, bx1 - _text_width(s_hi, 12)) / W, 1.0 - 34 / H), font_size=12, color=_TEXT)

        img = gui.get_image()  # (W, H, 4) float32, [x, y] with y=0 at the bottom
        np.multiply(img, 255.0, out=img)
        np.add(img, 0.5, out=img)
        out = np.ascontiguousarray(img[:, ::-1, :3].astype(np.uint8).transpose(1, 0, 2))

        if self.color == "type":
            for x, c in swatches:
                out[21:33, x : x + 12] = c
        else:
            ramp = self._lut[np.linspace(0, 255, bar_w).astype(np.int64)]
            out[20:33, bx0:bx1] = ramp[None, :, :]
            out[19, bx0 - 1 : bx1 + 1] = 0
            out[33, bx0 - 1 : bx1 + 1] = 0
            out[19:34, bx0 - 1] = 0
            out[19:34, bx1] = 0
        return out
