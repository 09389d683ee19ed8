"""Which renderer draws a run's movie frames and its preview window, and how large.

The region drawn is render.drawn_box (the water's reach, or the whole tank with ``region="tank"``).
The movie frame is ``size`` (W, H) or fits in render.MOVIE_MAX_SIZE; the preview window is
``size`` or fits in 90 % of the screen (screen.window_limit).

3D: with ``view3d="auto"`` the movie and the preview are drawn by GGUI (view3d.py) where it can open
a Vulkan window (lavapipe counts), else by the orthographic projection of render.py; the choice and
its reason are said once through ``say``. ``view3d="projection"`` asks for the projection.
"""

from .render import FrameRenderer, drawn_box

REGIONS = ("water", "tank")
VIEWS_3D = ("auto", "projection")
MIN_SIZE = 100  # px: room for the 50 px header and a picture


def _case0(sim):
    """Case 0's initial particles in its own coordinates (pos0 is in memory coordinates: each case
    shifted along x by its case_offset), as positions(case=0) gives them."""
    mine = sim.case0 == 0
    pos = sim.pos0[mine].astype(float)
    pos[:, 0] -= sim.case_offset[0]
    return pos, sim.kind0[mine]


def _renderer(sim, size, max_size, region, color, say):
    pos0, kind0 = _case0(sim)
    lo, hi = drawn_box(pos0, kind0, sim.D, whole_tank=region == "tank")
    return FrameRenderer(lo, hi, resolution=size, max_size=max_size, color=color, dim=sim.dim, spacing=sim.D, say=say)


def _tank(sim):
    pos0, _ = _case0(sim)
    return pos0.min(axis=0), pos0.max(axis=0)


def movie_renderer(sim, size=None, region="water", color="pressure", view3d="auto", say=print):
    """The renderer of the movie frames: ``render(pos, ptype, values, t)`` -> (H, W, 3) uint8."""
    frames = _renderer(sim, size, None, region, color, say)
    if sim.dim == 3:
        if view3d == "projection":
            say("movie: 3D frames as the orthographic side view (--view3d projection)")
            return frames
        from .view3d import GGUIFrames, OneWindowOnly

        try:
            ggui = GGUIFrames(frames, _tank(sim), len(sim.pos0))
        except OneWindowOnly:
            say("movie: 3D frames as the orthographic side view (the 3D preview has GGUI's one window)")
            return frames
        except Exception as e:  # noqa: BLE001 - no Vulkan here: ti.ui.Window raises RuntimeError
            say(f"movie: GGUI cannot draw here ({_first_line(e)}); 3D frames as the orthographic side view")
            return frames
        say("movie: 3D frames drawn by GGUI (Vulkan), a perspective view from the front right")
        return ggui
    return frames


def preview_window(sim, size=None, region="water", color="pressure", view3d="auto", say=print):
    """The preview window (preview.Preview, or preview.Preview3D for GGUI in 3D)."""
    from .preview import Preview
    from .screen import window_limit

    frames = _renderer(sim, size, window_limit(), region, color, say)
    if sim.dim == 3 and view3d != "projection":
        try:
            from .preview import Preview3D

            pv = Preview3D(frames, _tank(sim), len(sim.pos0), say=say)
        except Exception as e:  # noqa: BLE001 - no Vulkan here
            say(f"preview: GGUI cannot open a window here ({_first_line(e)}); the orthographic side view instead")
        else:
            say("preview: 3D view by GGUI (drag: orbit, right-drag or +/-: zoom, arrows: turn)")
            return pv
    return Preview(frames.width, frames.height, renderer=frames, say=say)


def _first_line(e):
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__


def parse_size(text, option):
    """``WxH`` -> (W, H), both whole numbers >= MIN_SIZE; ValueError with the line to print otherwise."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        w = h = -1
    if not (w >= MIN_SIZE and h >= MIN_SIZE):
        raise ValueError(f"{option} {text}: write WxH in pixels, both at least {MIN_SIZE}, e.g. 960x640")
    return w, h
