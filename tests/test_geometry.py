"""Geometry of any shape (core/geometry.py, Scene.add_solid_box / add_wall_polygon / add_mesh /
add_fluid_polygon / add_fluid_region): particle counts, layers, and no gaps at corners and joints —
every fluid and wall particle below the surface's reach has the number density n0 of a full lattice
at t = 0, which a missing wall or dummy particle anywhere in its neighbourhood would lower (the hole
in the side walls of docs/hydrostatics.md). Still water stays still beside an obstacle and in a
sloped tank."""

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.core import geometry
from taichi_mps.core.scene import resolve_parameters
from taichi_mps.core.weight import hex_spacing

D = 0.02


def _params(**options):
    return resolve_parameters({"D": D, "dt": 1e-3, "nu": 1e-6, "end_time": 0.2}, options)


def _density(x, re, which):
    """Standard-weight number density (w = re/r - 1) of the particles ``which`` among all ``x``."""
    idx = np.nonzero(which)[0]
    n = np.zeros(len(idx))
    for s in range(0, len(idx), 400):
        r = np.sqrt(((x[idx[s : s + 400], None, :] - x[None, :, :]) ** 2).sum(-1))
        n[s : s + 400] = np.where((r > 1e-12) & (r < re), re / np.maximum(r, 1e-12) - 1, 0).sum(1)
    return n


def _n0(scene):
    sites = scene._sites(np.zeros(scene.dim), np.full(scene.dim, 8 * scene.re))
    centre = np.argmin(np.linalg.norm(sites - 4 * scene.re, axis=1))
    return _density(sites, scene.re, np.arange(len(sites)) == centre)[0]


def _assert_full_support(scene, level):
    """Every fluid and wall particle more than r_e + D below ``level`` (the still surface) has n = n0."""
    x, _, k = scene.particles.arrays()
    below = (k != tm.DUMMY) & (x[:, 1] < level - scene.re - D)
    n = _density(x, scene.re, below)
    assert below.sum() > 50
    worst = np.argmax(np.abs(n - _n0(scene)))
    assert np.allclose(n, _n0(scene), rtol=1e-12), f"n/n0 = {n[worst] / _n0(scene):.4f} at {x[below][worst]}"


def _no_duplicates(scene):
    x, _, _ = scene.particles.arrays()
    d, _ = geometry.nearest(x, x, 0.5 * D)  # each finds itself at 0: look for a second one
    keys = np.round(x / (0.25 * D)).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(x), "two particles on one site"
    return d


@pytest.mark.parametrize("lattice", ["hex", "square"])
def test_solid_boxes_on_the_floor(lattice):
    """Two obstacles side by side on the tank's floor: their sites filled, the floor under them and the
    face they share buried (dummy), no particle twice, full support everywhere below the surface."""
    s = tm.Scene("boxes", _params(lattice=lattice))
    s.add_tank((0, 0), (1.0, 0.6))
    walls, dummies = s.add_solid_box((0.4, 0.0), (0.56, 0.2))
    s.add_solid_box((0.56, 0.0), (0.62, 0.1))
    s.add_fluid_box((0, 0), (1.0, 0.4))
    s.validate()
    x, _, k = s.particles.arrays()
    step = s.lattice_step()
    # the first box: every site within r_e of its open faces filled, the core empty
    inside = ((x >= (0.4, 0.0)) & (x <= (0.56, 0.2))).all(1)
    sites = s._sites(np.array([0.4, 0.0]), np.array([0.56, 0.2]))
    depth = np.minimum(sites[:, 0] - 0.4, 0.2 - sites[:, 1])  # from the open upstream face and the top
    filled = geometry.nearest(sites, x[inside], 1e-9)[0] < 1
    assert inside.sum() == walls + dummies == filled.sum() < len(sites)
    assert filled[depth < s.re].all()
    # surface layer wall, one lattice step thick: the top row and the upstream column are walls
    top = inside & (x[:, 1] > 0.2 - step[1])
    left = inside & (x[:, 0] < 0.4 + step[0]) & (x[:, 1] > 0.1)
    assert (k[top] == tm.WALL).all() and (k[left] == tm.WALL).all()
    deep = inside & (x[:, 1] < 0.2 - 2 * step[1]) & (x[:, 0] > 0.4 + 2 * step[0]) & (x[:, 0] < 0.56 - 2 * step[0])
    assert deep.any() and (k[deep] == tm.DUMMY).all()
    # the tank's floor under the boxes is buried: no wall particle there any more
    under = (x[:, 1] < 0) & (x[:, 0] > 0.4 + 2 * step[0]) & (x[:, 0] < 0.62 - 2 * step[0])
    assert under.any() and (k[under] == tm.DUMMY).all()
    # fluid none inside the boxes; and no fluid particle next to a dummy
    fluid, dummy = x[k == tm.FLUID], x[k == tm.DUMMY]
    assert not ((fluid > (0.4, -1)) & (fluid < (0.62, 0.1))).all(1).any()
    d, _ = geometry.nearest(fluid, dummy, 1.5 * float(step.max()))
    assert not np.isfinite(d).any(), "fluid next to a dummy (a hole in the wall)"
    _no_duplicates(s)
    _assert_full_support(s, 0.4)


def test_polygon_tank_sloped_and_open_u():
    """A closed counter-clockwise polygon with a sloped floor is a tank (fluid box clipped to it), and
    an open polyline U a tank open at the top; both give every particle below the surface full support."""
    sloped = tm.Scene("slope", _params())
    walls, dummies = sloped.add_wall_polygon([(0, 0.15), (0.3, 0), (0.6, 0), (0.6, 0.5), (0, 0.5)])
    n_fluid = sloped.add_fluid_box((0, 0), (0.6, 0.3))
    sloped.validate()
    x, _, k = sloped.particles.arrays()
    fluid = x[k == tm.FLUID]
    below_slope = fluid[:, 1] < 0.15 - fluid[:, 0] / 2 + 1e-9
    assert not below_slope.any() and n_fluid == len(fluid)
    # the water's area: the box less the wedge under the slope, one particle per D^2 (to a row)
    area = 0.6 * 0.3 - 0.5 * 0.3 * 0.15
    assert abs(n_fluid * D * D - area) < 0.6 * hex_spacing(D)
    assert walls > 0 and dummies > walls
    _assert_full_support(sloped, 0.3)

    u = tm.Scene("u", _params())
    u.add_wall_polygon([(0, 0.5), (0, 0), (0.6, 0), (0.6, 0.5)], closed=False)
    u.add_fluid_box((0, 0), (0.6, 0.3))
    u.validate()
    x, _, k = u.particles.arrays()
    assert x[k != tm.FLUID, 1].max() < 0.5  # the sides end square at the top
    _assert_full_support(u, 0.3)
    # against add_tank: the same fluid, and the same layer count along the floor's rows
    box = tm.Scene("box", _params())
    box.add_tank((0, 0), (0.6, 0.5))
    assert box.add_fluid_box((0, 0), (0.6, 0.3)) == (k == tm.FLUID).sum()


def test_baffle_and_v_bottom():
    """A clockwise polygon is an obstacle (a baffle standing on the floor, joined to it), a V-bottom
    polygon a tank; a fluid polygon and a fluid region fill what is left of the space."""
    s = tm.Scene("baffle", _params())
    s.add_tank((0, 0), (0.6, 0.5))
    s.add_wall_polygon([(0.3, 0), (0.3, 0.15), (0.34, 0.15), (0.34, 0)])  # clockwise: solid inside
    n = s.add_fluid_polygon([(0, 0), (0.6, 0), (0.6, 0.3), (0, 0.3)])
    s.validate()
    x, _, k = s.particles.arrays()
    assert (
        n == (k == tm.FLUID).sum()
        and not ((x[k == tm.FLUID] > (0.3, 0)) & (x[k == tm.FLUID] < (0.34, 0.15))).all(1).any()
    )
    _assert_full_support(s, 0.3)

    v = tm.Scene("v", _params())
    v.add_wall_polygon([(0.3, 0), (0.6, 0.2), (0.6, 0.6), (0, 0.6), (0, 0.2)])
    m = v.add_fluid_region(lambda p: p[:, 1] < 0.35, (0, 0), (0.6, 0.35))
    v.validate()
    area = 0.6 * 0.35 - 0.6 * 0.2 / 2
    assert abs(m * D * D - area) < 0.6 * hex_spacing(D)
    _assert_full_support(v, 0.35)


def _cube_stl(path, lo, hi, drop_face=False):
    import meshio

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array(
        [
            [lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
            for i in range(8)
        ]
    )
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]  # outward
    tris = [t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    if drop_face:
        tris = tris[:-1]
    meshio.write(str(path), meshio.Mesh(corners, [("triangle", np.array(tris))]), binary=True)
    return str(path)


def _tank_3d():
    s = tm.Scene("t3", _params(), dim=3)
    s.add_tank((0, 0, 0), (0.4, 0.4, 0.2))
    return s


def test_mesh_cube_matches_solid_box(tmp_path):
    """An STL cube (meshio) gives exactly the particles of add_solid_box with the same corners, and
    every particle below the surface full support; an open mesh is refused."""
    lo, hi = (0.14, 0.0, 0.06), (0.26, 0.12, 0.14)
    a, b = _tank_3d(), _tank_3d()
    a.add_solid_box(lo, hi)
    b.add_mesh(_cube_stl(tmp_path / "cube.stl", lo, hi))
    for s in (a, b):
        s.add_fluid_box((0, 0, 0), (0.4, 0.2, 0.2))
        s.validate()
    xa, _, ka = a.particles.arrays()
    xb, _, kb = b.particles.arrays()
    oa, ob = np.lexsort(xa.T), np.lexsort(xb.T)
    np.testing.assert_allclose(xa[oa], xb[ob])
    np.testing.assert_array_equal(ka[oa], kb[ob])
    _assert_full_support(b, 0.2)
    with pytest.raises(tm.SceneError, match="not closed"):
        _tank_3d().add_mesh(_cube_stl(tmp_path / "open.stl", lo, hi, drop_face=True))
    with pytest.raises(tm.SceneError, match="not found"):
        _tank_3d().add_mesh(tmp_path / "nope.stl")


def test_polygon_checks():
    with pytest.raises(geometry.GeometryError, match="crosses itself"):
        geometry.check_polyline([(0, 0), (1, 1), (1, 0), (0, 1)], True, "wall polygon")
    with pytest.raises(geometry.GeometryError, match="repeats"):
        geometry.check_polyline([(0, 0), (1, 0), (1, 0), (0, 1)], True, "wall polygon")
    assert geometry.crossings([(0, 0), (1, 0), (1, 1), (0, 1)], True) == []
    w = geometry.winding_2d(np.array([[0.5, 0.5], [2.0, 0.5]]), [(0, 0), (1, 0), (1, 1), (0, 1)])
    np.testing.assert_allclose(w, [1.0, 0.0], atol=1e-12)


def _still(scenes, steps=200, average=50):
    """Per scene (batched in one Simulation): the largest fluid displacement [D] and the mean
    |P - rho g (y_top - y)| [rho g H] of the pressure averaged over the last ``average`` steps (fluid
    below the top two rows), after ``steps`` steps at rest."""
    sim = tm.Simulation(scenes)
    cases = range(len(scenes))
    fluid = [sim.kinds(c) == tm.FLUID for c in cases]
    x0 = [sim.positions(c)[f] for c, f in zip(cases, fluid)]
    sim.step(steps - average)
    pressures = [[] for _ in cases]
    for _ in range(average // 10):
        sim.step(10)
        for c in cases:
            pressures[c].append(sim.pressures(c)[fluid[c]])
    assert not sim.check(), "non-finite values"
    out = []
    for c in cases:
        top = x0[c][:, 1].max()  # P = 0 at the surface particles' centres
        deep = x0[c][:, 1] < top - 2 * sim.D
        rho_g = sim.rho * float(scenes[c].p.g)
        p = np.mean(pressures[c], axis=0)[deep]
        err = np.abs(p - rho_g * (top - x0[c][deep, 1])).mean() / (rho_g * top)
        drift = np.linalg.norm(sim.positions(c)[fluid[c]] - x0[c], axis=1).max() / sim.D
        out.append((float(drift), float(err)))
    return out


DRIFT_MAX_D = 0.25  # as tests/test_hydrostatic.py


def _tanks(**options):
    box = tm.Scene("box", _params(**options))
    box.add_tank((0, 0), (0.6, 0.4))
    box.add_fluid_box((0, 0), (0.6, 0.24))
    obstacle = tm.Scene("obstacle", _params(**options))
    obstacle.add_tank((0, 0), (0.6, 0.4))
    obstacle.add_solid_box((0.24, 0.0), (0.36, 0.1))
    obstacle.add_fluid_box((0, 0), (0.6, 0.24))
    slope = tm.Scene("slope", _params(**options))
    slope.add_wall_polygon([(0, 0.12), (0.24, 0), (0.6, 0), (0.6, 0.4), (0, 0.4)])
    slope.add_fluid_box((0, 0), (0.6, 0.24))
    return box.validate(), obstacle.validate(), slope.validate()


def test_still_water_beside_an_obstacle_and_in_a_sloped_tank():
    """0.2 s of still water beside a box on a tank's floor and in a closed polygon tank with a sloped
    floor. The default model (the hydrostatic part exact): no particle moves, the pressure exact. With
    pressure_split=False the PPE carries the whole pressure and the walls' number density matters:
    drift and pressure error as in the plain box tank (a gap in the walls would let the water in)."""
    for name, (drift, err) in zip(("obstacle", "slope"), _still(_tanks()[1:])):
        assert drift < DRIFT_MAX_D and err < 1e-3, f"{name}: drift {drift:.3f} D, pressure error {err:.4f}"
    # the hyperviscosity's former wall mode: with the unsplit PPE the neumann mode (the default) lets the
    # start-up transient beside the obstacle's corners grow (pressure error 0.055 against the box's 0.025
    # over these 0.2 s); this check is of the walls' number density, which the dirichlet mode shows alone
    former = dict(hyperviscosity_walls="dirichlet", surface_gradient="mps", hyperviscosity_time=0.0)
    (box_drift, box_err), *others = _still(_tanks(pressure_split=False, **former))
    for name, (drift, err) in zip(("obstacle", "slope"), others):
        assert drift < max(DRIFT_MAX_D, 1.25 * box_drift), f"{name}: drift {drift:.3f} D (box tank {box_drift:.3f})"
        assert err < box_err + 0.01, f"{name}: pressure error {err:.4f} (box tank {box_err:.4f})"


@pytest.mark.parametrize("lattice", ["hex", "square"])
def test_rectangle_polygon_has_the_tank_layers(lattice):
    """A counter-clockwise rectangle is the tank of add_tank: along its flat walls the same wall and
    dummy particles, layer for layer (tests/test_hydrostatic.py checks those: one wall, two dummies per
    row); the corners may differ: add_tank fills the whole corner square, the polygon what the fluid's
    reach needs."""
    W, H = 0.4, 0.5
    tank = tm.Scene("tank", _params(lattice=lattice))
    tank.add_tank((0, 0), (W, H))
    poly = tm.Scene("poly", _params(lattice=lattice))
    poly.add_wall_polygon([(0, 0), (W, 0), (W, H), (0, H)])

    def flat(scene):
        x, _, k = scene.particles.arrays()
        side = (x[:, 1] > 4 * D) & (x[:, 1] < H - 6 * D)
        floor = (x[:, 0] > 4 * D) & (x[:, 0] < W - 4 * D) & (x[:, 1] < 0)
        keep = (side | floor) & (k != tm.FLUID)
        order = np.lexsort(x[keep].T)
        return x[keep][order], k[keep][order]

    (xt, kt), (xp, kp) = flat(tank), flat(poly)
    np.testing.assert_allclose(xp, xt, atol=1e-12)
    np.testing.assert_array_equal(kp, kt)
    assert len(xt) > 100


def test_slosh_baffle():
    """The slosh scene's baffle (baffle_height): a plate at mid-tank, the water it displaces taken out."""
    plain = tm.load_scene("slosh", {"end_time": 0.02})
    baffled = tm.load_scene("slosh", {"end_time": 0.02, "baffle_height": 0.2})
    xp, _, kp = plain.particles.arrays()
    xb, _, kb = baffled.particles.arrays()
    removed = (kp == tm.FLUID).sum() - (kb == tm.FLUID).sum()
    assert abs(removed * 0.01**2 - 0.02 * 0.2) < 0.2 * 0.02 * 0.2 + 0.01 * 0.02
    plate = (np.abs(xb[:, 0] - 0.3) < 0.01) & (xb[:, 1] > 0) & (xb[:, 1] < 0.2)
    assert plate.any() and (kb[plate] == tm.WALL).all()
    _assert_full_support(baffled, 0.36)
    with pytest.raises(tm.SceneError, match="baffle_height"):
        tm.load_scene("slosh", {"baffle_height": 2.0})


def test_mesh_tank_obj_and_orientation(tmp_path):
    """A closed mesh with fluid_inside is a tank (here a cube written as OBJ): every particle below the
    surface has full support; a mesh with one face turned the other way is refused."""
    import meshio

    lo, hi = (0.0, 0.0, 0.0), (0.3, 0.3, 0.2)
    stl = _cube_stl(tmp_path / "tank.stl", lo, hi)
    mesh = meshio.read(stl)
    obj = str(tmp_path / "tank.obj")
    meshio.write(obj, mesh)
    s = tm.Scene("mesh tank", _params(), dim=3)
    walls, dummies = s.add_mesh(obj, fluid_inside=True)
    n = s.add_fluid_box((0, 0, 0), (0.3, 0.16, 0.2))
    s.validate()
    assert n == 15 * 8 * 10 and walls > 0 and dummies > walls
    _assert_full_support(s, 0.16)
    tris = mesh.cells_dict["triangle"].copy()
    tris[0] = tris[0][::-1]
    meshio.write(str(tmp_path / "flipped.stl"), meshio.Mesh(mesh.points, [("triangle", tris)]), binary=True)
    with pytest.raises(tm.SceneError, match="not oriented consistently"):
        tm.Scene("m", _params(), dim=3).add_mesh(tmp_path / "flipped.stl")
